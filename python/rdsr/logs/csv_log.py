"""CSV logs: a header row and one row per sample, described by a JSON metadata file.

A log ``run.csv`` is plain CSV (``pandas.read_csv("run.csv")`` reads it as it is):
a header row of column names, then one row per sample, an empty cell for a missing
reading. What the columns hold (the robot, the actuator and sensor kinds, the unit
of every column) is in the companion file ``run.csv-metadata.json``, named and laid
out as a W3C "CSV on the Web" metadata file: ``tableSchema.columns`` lists every
column with its ``schema:unitText``, and the ``rdsr`` object holds the declaration
(``format``, ``robot``, ``actuators``, ``sensors``). Older logs that declare
themselves in a first comment line (``# rdsr-log v1 actuators=... sensors=...
robot=...``) are read as before.
"""

from __future__ import annotations

import csv
import itertools
import json
import math
import os
import re
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path
from typing import IO, Any, Literal

import numpy as np
from numpy.typing import NDArray

from rdsr._atomic import AtomicFile, AtomicWriter
from rdsr.logs.data import LogData, _write_all
from rdsr.logs.reader import LogReader, _Block, _check_for_writing, _chunk_rows, _Source
from rdsr.logs.schema import (
    _FORCE_COL_RE,
    _POINT_RE,
    ACTUATOR_KINDS,
    FORMAT,
    SENSOR_KINDS,
    ActuatorKind,
    LogError,
    LogSchema,
    PathLike,
    RowStatus,
    SensorKind,
    _kind,
    _robot_names,
)

#: Suffix of the metadata file beside a CSV file (CSV on the Web's naming).
METADATA_SUFFIX = "-metadata.json"


def metadata_path(path: PathLike) -> Path:
    """The metadata file of a CSV file: ``run.csv`` -> ``run.csv-metadata.json``."""
    p = Path(path)
    return p.with_name(p.name + METADATA_SUFFIX)


def csv_metadata(
    path: PathLike,
    columns: Sequence[tuple[str, str, str]],
    rdsr: dict[str, Any],
) -> dict[str, Any]:
    """The metadata document of a CSV file: ``columns`` as (name, unit, description)
    (unit ``"1"``: dimensionless, ``""``: none), ``rdsr`` the rdsr-specific entries."""
    return {
        "@context": "http://www.w3.org/ns/csvw",
        "url": Path(path).name,
        "dc:conformsTo": rdsr.get("format", FORMAT),
        "rdsr": rdsr,
        "tableSchema": {
            "columns": [
                {
                    "name": name,
                    "titles": name,
                    **({"schema:unitText": unit} if unit else {}),
                    "dc:description": text,
                }
                for name, unit, text in columns
            ]
        },
    }


def write_metadata(path: PathLike, doc: dict[str, Any]) -> Path:
    """Writes ``doc`` as the metadata file of the CSV file ``path`` (atomically)."""
    target = metadata_path(path)
    with AtomicFile(target, "w", newline="\n") as a:
        json.dump(doc, a.file, indent=1, allow_nan=False)
        a.file.write("\n")
    return target


def _read_metadata(path: Path) -> dict[str, str]:
    """The declaration (actuators, sensors, robot) of a log's metadata file."""
    try:
        doc = json.loads(path.read_bytes())
        rdsr = doc["rdsr"]
        fmt = rdsr["format"]
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise LogError(f"{path}: not an rdsr metadata file ({type(e).__name__}: {e})") from None
    if fmt != FORMAT:
        raise LogError(f"{path}: format {fmt!r}, expected {FORMAT!r}")
    return {k: str(rdsr[k]) for k in ("actuators", "sensors", "robot") if k in rdsr}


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
        self.lenient = self._lenient  # read by LogReader: flag bad times, never raise
        self.bad_cells: dict[int, list[str]] = {}
        self._rows_done = 0
        self._block_rows = max(1, min(int(chunk_rows), 65536))
        # surrogateescape: a byte that is not UTF-8 reaches the cell (and is reported there)
        self._f: IO[str] = open(  # noqa: SIM115 (kept open)
            self.path, encoding="utf-8", errors="surrogateescape", newline=""
        )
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
        if _NOT_UTF8.search(header_line):
            raise LogError(f"{self.path}: line {line_no}: the header row is not UTF-8")
        companion = metadata_path(self.path)
        if companion.exists():
            meta = _read_metadata(companion)
            if declared and meta != declared:
                raise LogError(
                    f"{self.path}: line {decl_line} declares {declared}, its metadata file "
                    f"{companion} {meta}"
                )
            if not declared:
                declared, decl_line = meta, 0
        self._header_no = line_no
        where = f"{self.path}: line {line_no}"
        if decl_line:
            decl_where = f"{self.path}: line {decl_line}"
        elif declared:
            decl_where = f"{companion}"
        else:
            decl_where = f"{self.path} (no metadata file {companion.name}, no '# {FORMAT}' line)"
        log_robot = declared.get("robot")
        if log_robot is not None and log_robot != name:
            raise LogError(f"{decl_where}: the log is for robot {log_robot!r}, not {name!r}")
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
        # One physical line is one row: a stray quote cannot swallow the lines after it
        # (the numeric cells of a log never hold a line break).
        line = self._header_no
        rows: list[list[str]] = []
        lines: list[int] = []
        bad: list[int] = []  # indices in ``rows`` of rows without a usable time
        for text in self._f:
            line += 1
            body = text.rstrip("\r\n")
            if not body.strip():
                continue  # a blank line holds no data
            cells = next(csv.reader([body])) if '"' in body else body.split(",")
            why = _row_problem(cells, self._ncols, self._t_col)
            if why is not None:
                if not self._lenient:
                    raise LogError(
                        f"{self.path}: line {line}: {why} (columns {','.join(self._header)})"
                    )
                row = self._rows_done + len(rows)
                self.bad_cells.setdefault(row, []).append(f"line {line}: {why}")
                if len(cells) == 1 or cells[0].lstrip().startswith("#"):
                    bad.append(len(rows))  # nothing of it is a reading
                    cells = [""] * self._ncols
                else:
                    cells = (cells + [""] * self._ncols)[: self._ncols]
                    if not cells[self._t_col].strip():
                        bad.append(len(rows))
            rows.append(cells)
            lines.append(line)
            if len(rows) == self._block_rows:
                yield self._block(rows, lines, bad)
                rows, lines, bad = [], [], []
        if rows:
            yield self._block(rows, lines, bad)

    def _block(self, rows: list[list[str]], lines: list[int], bad: list[int]) -> _Block:
        first = self._rows_done
        self._rows_done += len(rows)
        cells = itertools.chain.from_iterable(rows)
        try:  # fast path; the slow one finds the bad cell
            values = np.fromiter(
                map(float, (c or "nan" for c in cells)), np.float64, count=len(rows) * self._ncols
            ).reshape(len(rows), self._ncols)
            slow = False
        except ValueError:
            values = self._parse_slow(rows, lines, first)
            slow = True
        flags = np.zeros(len(rows), dtype=np.uint8)
        if self._lenient:
            if bad:
                flags[bad] |= int(RowStatus.BAD_TIME)
            inf = np.isinf(values)
            inf[:, self._t_col] = False  # a time is checked (and reported) by the reader
            if inf.any() and not slow:
                for i, j in zip(*np.nonzero(inf)):
                    self._note(first + int(i), lines[int(i)], j, rows[int(i)][j], "is not finite")
            if inf.any():
                values[inf] = np.nan
                flags[inf.any(axis=1)] |= int(RowStatus.BAD_CELL)
            if self.bad_cells:
                noted = [i for i in range(len(rows)) if first + i in self.bad_cells]
                flags[noted] |= int(RowStatus.BAD_CELL)
        path = self.path
        return _Block(
            values[:, self._t_col].copy(),
            values[:, self._perm],
            lambda i: f"{path}: line {lines[i]}",
            flags if flags.any() else None,
        )

    def _note(self, row: int, line: int, j: int, cell: str, what: str) -> None:
        self.bad_cells.setdefault(row, []).append(
            f"column {self._header[j]!r}: {_shown(cell)} {what} (line {line})"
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
                    what = "is not UTF-8" if _NOT_UTF8.search(s) else "is not a number"
                    if self._lenient:
                        out[i, j] = np.nan
                        self._note(first + i, lines[i], j, cell, what)
                        continue
                    raise LogError(
                        f"{self.path}: line {lines[i]}, column {self._header[j]!r}: "
                        f"{_shown(cell)} {what}"
                    ) from None
                if self._lenient and j != self._t_col and math.isinf(out[i, j]):
                    self._note(first + i, lines[i], j, cell, "is not finite")
        return out


#: A byte that was not UTF-8, as ``errors="surrogateescape"`` decodes it.
_NOT_UTF8 = re.compile("[\udc80-\udcff]")


def _shown(cell: str) -> str:
    """A cell for a message: its repr, a byte that is not UTF-8 shown as ``\\xNN``."""
    return "'" + cell.encode("utf-8", "surrogateescape").decode("utf-8", "backslashreplace") + "'"


def _row_problem(cells: list[str], ncols: int, t_col: int) -> str | None:
    """Why a row of cells is not a data row (a comment, one quoted cell, a wrong count)."""
    if cells[0].lstrip().startswith("#"):
        return "a comment line after the header"
    if len(cells) == ncols:
        return None
    if len(cells) == 1 and "," in cells[0]:
        return f"the whole row is one quoted cell, expected {ncols} cells"
    return f"{len(cells)} cells, expected {ncols}"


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


class CsvLogWriter(AtomicWriter):
    """Writes a CSV log chunk by chunk and its metadata file (see the module doc).

    The rows go to a temporary file beside ``path``; :meth:`close` renames it onto
    ``path`` (replacing a file there) and writes ``path``'s metadata file. Leaving a
    ``with`` block by an exception (or :meth:`abort`) leaves both as they were.

    Args:
        path: the file.
        schema: the log's columns and kinds.
    """

    def __init__(self, path: PathLike, schema: LogSchema) -> None:
        self.path = os.fspath(path)
        self.schema = schema
        self._prev: tuple[float, str] | None = None
        self._rows = 0
        self._out = AtomicFile(self.path, "w", encoding="utf-8", newline="")
        self._f: IO[str] = self._out.file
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
        """Puts the file in place (with its metadata file). Idempotent."""
        if not self._out.done:
            self._out.commit()
            write_metadata(self.path, log_metadata(self.path, self.schema))


def log_metadata(path: PathLike, schema: LogSchema) -> dict[str, Any]:
    """The metadata document of a CSV log (see the module doc)."""
    units = schema.units
    text = {"t": "time"}
    kind = {"absolute": "reading", "length_change": "length change"}[schema.actuators]
    text.update({n: f"actuator {n}: {kind}" for n in schema.actuator_names})
    text.update({n: f"sensor {n}: {schema.sensors}" for n in schema.sensor_names})
    text.update({n: f"force truth {n[1]} at {n[3:]}, global frame" for n in schema.force_columns})
    rdsr = {
        "format": FORMAT,
        "robot": schema.robot,
        "actuators": schema.actuators,
        "sensors": schema.sensors,
        "force_points": list(schema.force_points),
        "missing": "an empty cell is a missing reading",
    }
    cols = [(c, units[c], text[c]) for c in schema.columns]
    return csv_metadata(path, cols, rdsr)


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
        bad_cells: ``"raise"`` (default): a non-numeric, infinite or non-UTF-8 cell, a row
            with the wrong number of cells, a comment line after the header or a bad
            timestamp is a :class:`LogError`. ``"nan"`` (lenient; it never raises on a
            row): a bad cell is read as NaN and its row flagged ``BAD_CELL``; a row without
            a usable time (a missing, non-numeric, infinite, duplicate or earlier time, a
            comment line, a fully quoted row) is kept, flagged ``BAD_TIME``; the reason of
            each is in :attr:`LogReader.bad_cells`, so batch estimation keeps the row with
            its status.

    Raises:
        LogError: on opening (declaration, robot, columns) or while iterating (cells,
            timestamps), naming the line and column.
    """
    chunk_rows = _chunk_rows(chunk_rows)
    return LogReader(_CsvSource(path, robot, actuators, sensors, chunk_rows, bad_cells), chunk_rows)
