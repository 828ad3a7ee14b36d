"""Whether figures can be drawn: matplotlib is the optional ``plot`` extra.

``pip install rdsr`` brings everything the estimation and log tools need;
figures (:mod:`rdsr.plots`) need matplotlib, installed by
``pip install 'rdsr[plot]'``. Without it, importing :mod:`rdsr.plots` raises
:class:`PlotsUnavailable` (an :class:`ImportError`) whose one-line message says
how to get them, and the commands that also plot (``rdsr demo``,
``rdsr reproduce``) do the rest of their job and print that line.

This module imports nothing heavy: it can be imported without matplotlib.
"""

from __future__ import annotations

from types import ModuleType

#: The command that installs the plotting dependencies.
PLOT_INSTALL_HINT = "pip install 'rdsr[plot]'"


class PlotsUnavailable(ImportError):
    """matplotlib (the ``plot`` extra) cannot be imported, so no figure can be drawn."""


def plots_unavailable_message(cause: ImportError) -> str:
    """The one-line message for a failed matplotlib import ``cause``."""
    missing = (cause.name or "").split(".")[0]
    what = (
        "matplotlib is not installed"
        if missing in ("matplotlib", "mpl_toolkits")
        else f"matplotlib cannot be imported ({cause})"
    )
    return f"plots need matplotlib: {what}; {PLOT_INSTALL_HINT} to get them"


def load_plots() -> ModuleType:
    """:mod:`rdsr.plots`, or :class:`PlotsUnavailable` with the one-line message."""
    from rdsr import plots  # raises PlotsUnavailable without matplotlib

    return plots


def plots_missing() -> str | None:
    """``None`` when figures can be drawn, else the one-line message saying how to get them."""
    try:
        load_plots()
    except PlotsUnavailable as e:
        return str(e)
    return None
