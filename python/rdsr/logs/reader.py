"""The one reader of every format: checks blocks of rows and cuts them into chunks."""

from __future__ import annotations

import abc
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Callable

import numpy as np
from numpy.typing import NDArray

from rdsr.logs.data import LogData
from rdsr.logs.schema import LogError, LogSchema, RowStatus

if TYPE_CHECKING:
    from rdsr.logs.csv_log import CsvLogWriter
    from rdsr.logs.mcap_log import McapLogWriter


@dataclass(frozen=True, eq=False)
class _Block:
    """Rows from a source: times (k,), values (k, n_data_columns), where(i) for messages,
    and the source's :class:`RowStatus` flags per row (k,) (``None``: none)."""

    t: NDArray[np.float64]
    values: NDArray[np.float64]
    where: Callable[[int], str]
    flags: NDArray[np.uint8] | None = None


class _Source(abc.ABC):
    """A log source (CSV, MCAP, ROS 2 MCAP): its schema, and blocks of rows in file order."""

    schema: LogSchema
    path: str

    @abc.abstractmethod
    def blocks(self) -> Iterator[_Block]:
        """Blocks of rows in file order."""

    @abc.abstractmethod
    def close(self) -> None:
        """Closes the file."""


class LogReader:
    """An iterator over the :class:`LogData` chunks of one log (CSV, MCAP or ROS 2 MCAP).

    Made by :func:`read_csv`, :func:`read_mcap`, :func:`read_ros2_mcap` or
    :func:`read_log`. Every chunk has ``chunk_rows`` rows but the last. Iterate once;
    use as a context manager to close the file early.

    Attributes:
        schema: the log's :class:`LogSchema` (known once the reader is made).
        path: the file.
    """

    @property
    def bad_cells(self) -> dict[int, list[str]]:
        """Why a lenient reader (``bad_cells="nan"``) flagged a row (:class:`RowStatus`
        ``BAD_CELL``, ``BAD_TIME``), by row index from 0: texts naming the line, the
        column and the cell, or the timestamp. Empty for strict readers."""
        return getattr(self._source, "bad_cells", {})

    def __init__(self, source: _Source, chunk_rows: int) -> None:
        self._source = source
        self._chunk_rows = chunk_rows
        self._iter: Iterator[LogData] | None = None
        self.schema: LogSchema = source.schema
        self.path: str = source.path

    def __iter__(self) -> Iterator[LogData]:
        if self._iter is None:
            self._iter = self._chunks()
        return self._iter

    def __next__(self) -> LogData:
        return next(iter(self))

    def __enter__(self) -> LogReader:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Closes the file."""
        if self._iter is not None:
            self._iter.close()  # type: ignore[attr-defined]
        self._source.close()

    def read_all(self) -> LogData:
        """All remaining rows as one :class:`LogData`."""
        return LogData.concatenate(list(self), schema=self.schema)

    def _chunks(self) -> Iterator[LogData]:
        schema = self.schema
        columns = schema.data_columns
        lenient = bool(getattr(self._source, "lenient", False))
        pending: list[tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.uint8]]] = []
        n_pending = 0
        row = 0
        seen = 0  # rows of the blocks so far
        prev: tuple[float, str] | None = None
        try:
            for block in self._source.blocks():
                k_rows = block.t.shape[0]
                flags = (
                    np.zeros(k_rows, dtype=np.uint8) if block.flags is None else block.flags.copy()
                )
                if lenient:
                    prev = _check_block_lenient(block, columns, flags, prev, self._note(seen))
                else:
                    prev = _check_block(block, columns, prev)
                seen += k_rows
                pending.append((block.t, block.values, flags))
                n_pending += k_rows
                if n_pending >= self._chunk_rows:
                    t, v, f = (np.concatenate([p[j] for p in pending]) for j in range(3))
                    k, start = self._chunk_rows, 0
                    while n_pending - start >= k:
                        part = slice(start, start + k)
                        yield _make_chunk(schema, t[part], v[part], row, f[part])
                        start += k
                        row += k
                    pending = [(t[start:], v[start:], f[start:])] if start < n_pending else []
                    n_pending -= start
            if n_pending:
                t, v, f = (np.concatenate([p[j] for p in pending]) for j in range(3))
                yield _make_chunk(schema, t, v, row, f)
        finally:
            self._source.close()

    def _note(self, first: int) -> Callable[[int, str], None]:
        """Records a lenient reader's reason for row ``first + i`` of the log."""
        cells: dict[int, list[str]] = self._source.bad_cells  # type: ignore[attr-defined]

        def note(i: int, reason: str) -> None:
            cells.setdefault(first + i, []).append(reason)

        return note


def _chunk_rows(chunk_rows: Any) -> int:
    if isinstance(chunk_rows, bool) or not isinstance(chunk_rows, int) or chunk_rows < 1:
        raise ValueError(f"chunk_rows: expected a positive integer, got {chunk_rows!r}")
    return chunk_rows


def _make_chunk(
    schema: LogSchema,
    t: NDArray[np.float64],
    values: NDArray[np.float64],
    first_row: int,
    flags: NDArray[np.uint8] | None = None,
) -> LogData:
    if flags is not None and not flags.any():
        flags = None
    return LogData.from_columns(schema, np.column_stack([t, values]), first_row, flags)


def _check_block_lenient(
    block: _Block,
    columns: Sequence[str],
    flags: NDArray[np.uint8],
    prev: tuple[float, str] | None,
    note: Callable[[int, str], None],
) -> tuple[float, str] | None:
    """:func:`_check_block` that flags instead of raising: a row whose time is not finite
    or not after the last good row's gets ``BAD_TIME`` (its values are kept), an infinite
    value becomes NaN with ``BAD_CELL``. Returns the last good row's (t, where)."""
    t, v = block.t, block.values
    if t.shape[0] == 0:
        return prev
    inf = np.isinf(v)
    if inf.any():
        for i, j in zip(*np.nonzero(inf)):
            note(int(i), f"column {columns[j]!r}: {float(v[i, j])!r} is not finite")
        v[inf] = np.nan
        flags[inf.any(axis=1)] |= int(RowStatus.BAD_CELL)
    t_all = t if prev is None else np.concatenate([[prev[0]], t])
    if np.all(np.isfinite(t)) and np.all(np.diff(t_all) > 0.0):
        last = t.shape[0] - 1
        return float(t[last]), block.where(last)
    for i, ti in enumerate(t.tolist()):
        if flags[i] & RowStatus.BAD_TIME:
            continue  # the source already said why
        if not np.isfinite(ti):
            flags[i] |= int(RowStatus.BAD_TIME)
            note(i, f"time {ti!r} is not a finite number (s)")
        elif prev is not None and ti <= prev[0]:
            flags[i] |= int(RowStatus.BAD_TIME)
            what = "duplicate timestamp" if ti == prev[0] else "timestamps not sorted"
            note(i, f"{what}: t = {ti!r} s is not after t = {prev[0]!r} s ({prev[1]})")
        else:
            prev = (float(ti), block.where(i))
    return prev


def _check_block(
    block: _Block, columns: Sequence[str], prev: tuple[float, str] | None
) -> tuple[float, str] | None:
    """Timestamps finite and strictly increasing (also across blocks); no infinite value."""
    t, v = block.t, block.values
    if t.shape[0] == 0:
        return prev
    bad = np.flatnonzero(~np.isfinite(t))
    if bad.size:
        i = int(bad[0])
        raise LogError(
            f"{block.where(i)}, column 't': time {float(t[i])!r} is not a finite number (s)"
        )
    offset = 0 if prev is None else 1
    t_all = t if prev is None else np.concatenate([[prev[0]], t])
    bad = np.flatnonzero(np.diff(t_all) <= 0.0)
    if bad.size:
        j = int(bad[0])  # t_all[j + 1] is not after t_all[j]
        i = j + 1 - offset  # the later row's index in the block
        cur, before = float(t_all[j + 1]), float(t_all[j])
        where_before = block.where(i - 1) if i >= 1 else prev[1]  # type: ignore[index]
        what = "duplicate timestamp" if cur == before else "timestamps not sorted"
        raise LogError(
            f"{block.where(i)}, column 't': {what}: t = {cur!r} s is not after "
            f"t = {before!r} s ({where_before}); times must be strictly increasing"
        )
    inf = np.isinf(v)
    if inf.any():
        i, j = (int(a[0]) for a in np.nonzero(inf))
        raise LogError(f"{block.where(i)}, column {columns[j]!r}: {float(v[i, j])!r} is not finite")
    last = t.shape[0] - 1
    return float(t[last]), block.where(last)


def _check_for_writing(writer: CsvLogWriter | McapLogWriter, data: LogData) -> None:
    if not isinstance(data, LogData):
        raise TypeError(f"write: expected LogData, got {type(data).__name__}")
    if data.schema != writer.schema:
        raise ValueError(
            f"write: the data's schema {data.schema} differs from the writer's {writer.schema}"
        )
    base = writer._rows
    block = _Block(data.t, data.columns()[:, 1:], lambda i: f"row {base + i}")
    writer._prev = _check_block(block, writer.schema.data_columns, writer._prev)
