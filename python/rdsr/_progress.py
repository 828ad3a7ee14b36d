"""Progress bars for long work (tqdm): on a terminal only, with total, rate and ETA."""

from __future__ import annotations

from typing import Any

from tqdm import tqdm


def bar(total: int | None, desc: str, unit: str, enabled: bool = True) -> Any:
    """A :class:`tqdm.tqdm` bar on stderr: shown only when stderr is a terminal and
    ``enabled`` (``--quiet`` turns it off); ``total=None`` shows the rate without ETA.
    Use as a context manager; ``bar.update(n)`` counts ``n`` more units done."""
    return tqdm(
        total=total,
        desc=desc,
        unit=unit,
        disable=None if enabled else True,  # None: off unless a terminal
        dynamic_ncols=True,
        leave=False,
    )
