"""CSV logs: a declaration comment, a header row, one row per sample."""

from __future__ import annotations

import csv
import itertools
import os
from collections.abc import Iterable, Iterator, Sequence
from typing import IO, Any, Literal

import numpy as np
from numpy.typing import NDArray

from rdsr.logs.data import LogData, _write_all
from rdsr.logs.reader import LogReader, _Block, _check_for_writing, _chunk_rows, _Source
from rdsr.logs.schema import (
    _FORCE_COL_RE,
    _POINT_RE,
    _UNITS,
    ACTUATOR_KINDS,
    FORMAT,
    SENSOR_KINDS,
    ActuatorKind,
    LogError,
    LogSchema,
    PathLike,
    SensorKind,
    _kind,
    _robot_names,
)


class _CsvSource(_Source):
    def __init__(
        self,
        path: PathLike,
        robot: Any,
        actuators: str | None,
        sensors: str | None,
        chunk_rows: int,
        bad_cells: str = "raise",
    ) -> None:
        if bad_cells not in ("raise", "nan"):
            raise ValueError(f"bad_cells: expected 'raise' or 'nan', got {bad_cells!r}")
        self.path = os.fspath(path)
        self._lenient = bad_cells == "nan"
        self.bad_cells: dict[int, list[str]] = {}
        self._rows_done = 0
        self._block_rows = max(1, min(int(chunk_rows), 65536))
        self._f: IO[str] = open(self.path, encoding="utf-8", newline="")  # noqa: SIM115 (kept open)
        try:
            self._open(robot, actuators, sensors)
        except BaseException:
            self._f.close()
            raise

    def _open(self, robot: Any, actuators: str | None, sensors: str | None) -> None:
        name, act_names, sen_names = _robot_names(robot)
        declared: dict[str, str] = {}
        line_no = 0
        header_line: str | None = None
        decl_line = 0
        while True:
            line = self._f.readline()
            if not line:
                break
            line_no += 1
            stripped = line.strip()
            if not stripped:
                continue
            if stripped.startswith("#"):
                body = stripped[1:].strip()
                if body.startswith("rdsr-log"):
                    if decl_line:
                        raise LogError(
                            f"{self.path}: line {line_no}: a second 'rdsr-log' declaration "
                            f"(the first is on line {decl_line})"
                        )
                    decl_line = line_no
                    declared = _parse_declaration(body, f"{self.path}: line {line_no}")
                continue
            header_line = line
            break
        if header_line is None:
            raise LogError(f"{self.path}: no header row (expected columns t, actuators, sensors)")
        self._header_no = line_no
        where = f"{self.path}: line {line_no}"
        log_robot = declared.get("robot")
        if log_robot is not None and log_robot != name:
            raise LogError(
                f"{self.path}: line {decl_line}: the log is for robot {log_robot!r}, not {name!r}"
            )
        decl_where = (
            f"{self.path}: line {decl_line}"
            if decl_line
            else f"{self.path} (no '# {FORMAT} ...' declaration line)"
        )
        act_kind = _kind(
            "actuators", actuators, declared.get("actuators"), ACTUATOR_KINDS, decl_where
        )
        sen_kind = _kind("sensors", sensors, declared.get("sensors"), SENSOR_KINDS, decl_where)
        header = [c.strip() for c in next(csv.reader([header_line]))]
        points = _force_points_of(header, where)
        self.schema = LogSchema(
            name, tuple(act_names), tuple(sen_names), act_kind, sen_kind, points
        )
        _check_columns(header, self.schema, where)
        self._ncols = len(header)
        self._perm = np.array([header.index(c) for c in self.schema.data_columns], dtype=np.intp)
        self._t_col = header.index("t")
        self._header = header

    def close(self) -> None:
        self._f.close()

    def blocks(self) -> Iterator[_Block]:
        reader = csv.reader(self._f)
        base = self._header_no
        rows: list[list[str]] = []
        lines: list[int] = []
        for cells in reader:
            line = base + reader.line_num
            if not cells:
                continue  # a blank line holds no data
            if len(cells) != self._ncols:
                if not self._lenient:
                    raise LogError(
                        f"{self.path}: line {line}: {len(cells)} cells, expected {self._ncols} "
                        f"(columns {','.join(self._header)})"
                    )
                row = self._rows_done + len(rows)
                self.bad_cells.setdefault(row, []).append(
                    f"line {line} has {len(cells)} cells, expected {self._ncols}"
                )
                cells = (cells + [""] * self._ncols)[: self._ncols]
                if not cells[self._t_col].strip():
                    raise LogError(f"{self.path}: line {line}: a truncated row without its time")
            rows.append(cells)
            lines.append(line)
            if len(rows) == self._block_rows:
                yield self._block(rows, lines)
                rows, lines = [], []
        if rows:
            yield self._block(rows, lines)

    def _block(self, rows: list[list[str]], lines: list[int]) -> _Block:
        first = self._rows_done
        self._rows_done += len(rows)
        cells = itertools.chain.from_iterable(rows)
        try:  # fast path; the slow one finds the bad cell
            values = np.fromiter(
                map(float, (c or "nan" for c in cells)), np.float64, count=len(rows) * self._ncols
            ).reshape(len(rows), self._ncols)
        except ValueError:
            values = self._parse_slow(rows, lines, first)
        path = self.path
        return _Block(
            values[:, self._t_col].copy(),
            values[:, self._perm],
            lambda i: f"{path}: line {lines[i]}",
        )

    def _parse_slow(
        self, rows: list[list[str]], lines: list[int], first: int
    ) -> NDArray[np.float64]:
        out = np.empty((len(rows), self._ncols))
        for i, cells in enumerate(rows):
            for j, cell in enumerate(cells):
                s = cell.strip()
                if not s:
                    out[i, j] = np.nan
                    continue
                try:
                    out[i, j] = float(s)
                except ValueError:
                    if self._lenient and j != self._t_col:
                        out[i, j] = np.nan
                        self.bad_cells.setdefault(first + i, []).append(
                            f"column {self._header[j]!r}: {cell!r} is not a number "
                            f"(line {lines[i]})"
                        )
                        continue
                    raise LogError(
                        f"{self.path}: line {lines[i]}, column {self._header[j]!r}: "
                        f"{cell!r} is not a number"
                    ) from None
        return out


def _parse_declaration(body: str, where: str) -> dict[str, str]:
    tokens = body.split()
    if len(tokens) < 2 or tokens[0] != "rdsr-log" or tokens[1] != "v1":
        raise LogError(
            f"{where}: unsupported declaration {body!r}; expected "
            "'# rdsr-log v1 actuators=... sensors=... robot=...'"
        )
    out: dict[str, str] = {}
    for tok in tokens[2:]:
        key, sep, value = tok.partition("=")
        if not sep or key not in ("actuators", "sensors", "robot") or not value:
            raise LogError(
                f"{where}: unknown declaration item {tok!r}; expected actuators=..., "
                "sensors=..., robot=..."
            )
        if key in out:
            raise LogError(f"{where}: {key}= is declared twice")
        out[key] = value
    return out


def _force_points_of(header: Sequence[str], where: str) -> tuple[str, ...]:
    axes: dict[str, set[str]] = {}
    order: list[str] = []
    for c in header:
        m = _FORCE_COL_RE.match(c)
        if m:
            p = m.group(2)
            if p not in axes:
                axes[p] = set()
                order.append(p)
            axes[p].add(m.group(1))
    for p in order:
        if axes[p] != {"x", "y", "z"}:
            missing = [f"f{a}_{p}" for a in "xyz" if a not in axes[p]]
            raise LogError(f"{where}: force point {p!r} lacks columns {missing}")
        if not _POINT_RE.match(p):
            raise LogError(f"{where}: {p!r} is not a valid force point label")
    return tuple(order)


def _check_columns(found: Sequence[str], schema: LogSchema, where: str) -> None:
    expected = list(schema.columns)
    dup = sorted({c for c in found if list(found).count(c) > 1})
    missing = [c for c in expected if c not in found]
    unexpected = [c for c in found if c not in expected]
    if dup or missing or unexpected:
        parts = []
        if missing:
            parts.append(f"missing {missing}")
        if unexpected:
            parts.append(f"unexpected {unexpected}")
        if dup:
            parts.append(f"duplicated {dup}")
        raise LogError(
            f"{where}: columns do not fit robot {schema.robot!r}: {'; '.join(parts)}. "
            f"Expected t, actuators {list(schema.actuator_names)}, sensors "
            f"{list(schema.sensor_names)} and optional fx_<point>, fy_<point>, fz_<point>; "
            f"found {list(found)}"
        )


class CsvLogWriter:
    """Writes a CSV log chunk by chunk (see the module doc for the layout).

    Args:
        path: the file (overwritten).
        schema: the log's columns and kinds.
    """

    def __init__(self, path: PathLike, schema: LogSchema) -> None:
        self.path = os.fspath(path)
        self.schema = schema
        self._prev: tuple[float, str] | None = None
        self._rows = 0
        self._f: IO[str] = open(self.path, "w", encoding="utf-8", newline="")  # noqa: SIM115
        act_u, sen_u = _UNITS[schema.actuators], _UNITS[schema.sensors]
        self._f.write(schema.declaration() + "\n")
        self._f.write(
            f"# units: t s; actuators {act_u}; sensors {sen_u}; forces N (global frame); "
            "empty cell = missing reading\n"
        )
        self._f.write(",".join(schema.columns) + "\n")

    def write(self, data: LogData) -> None:
        """Appends the rows of ``data`` (same schema; times after the rows written so far)."""
        _check_for_writing(self, data)
        lines = []
        for row in data.columns().tolist():
            lines.append(",".join("" if v != v else repr(v) for v in row))
        if lines:
            self._f.write("\n".join(lines) + "\n")
        self._rows += len(data)

    def close(self) -> None:
        """Flushes and closes the file."""
        self._f.close()

    def __enter__(self) -> CsvLogWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def write_csv(
    path: PathLike, data: LogData | Iterable[LogData], schema: LogSchema | None = None
) -> None:
    """Writes a log (one :class:`LogData` or an iterable of chunks, e.g. a reader) as CSV."""
    _write_all(CsvLogWriter, path, data, schema)


def read_csv(
    path: PathLike,
    robot: Any,
    chunk_rows: int = 10_000,
    actuators: ActuatorKind | None = None,
    sensors: SensorKind | None = None,
    bad_cells: Literal["raise", "nan"] = "raise",
) -> LogReader:
    """Reads a CSV log in chunks of ``chunk_rows`` rows.

    Args:
        path: the CSV file.
        robot: an :class:`rdsr.Model` or a robot file path: gives the expected robot name
            and the actuator and sensor column names.
        chunk_rows: rows per chunk.
        actuators, sensors: override the file's declaration.
        bad_cells: ``"raise"`` (default): a non-numeric data cell or a row with the wrong
            number of cells is a :class:`LogError`; ``"nan"``: it is read as NaN (missing
            cells too) and listed in :attr:`LogReader.bad_cells`, so batch estimation keeps
            the row with its status. A bad time cell is always an error.

    Raises:
        LogError: on opening (declaration, robot, columns) or while iterating (cells,
            timestamps), naming the line and column.
    """
    chunk_rows = _chunk_rows(chunk_rows)
    return LogReader(_CsvSource(path, robot, actuators, sensors, chunk_rows, bad_cells), chunk_rows)
