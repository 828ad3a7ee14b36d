"""Logs of actuator and sensor readings: CSV and MCAP, read in chunks.

A log is a table of rows in strictly increasing time. Its columns, for a robot
with actuators ``rod1..rod6`` and sensors ``S1..S18`` (the robot file's names):

==================  ==========================================================
column              content
==================  ==========================================================
``t``               time, s (finite, strictly increasing)
``rod1`` ...        per actuator: its absolute reading, m (``actuators=absolute``)
                    or its length change from the straight arm, m
                    (``actuators=length_change``)
``S1`` ...          per sensor: resistance, ohm (``sensors=resistance``), strain
                    (``sensors=strain``, dimensionless) or length change, m
                    (``sensors=length_change``)
``fx_tip`` ...      optional force truth, N, global frame: the three columns
                    ``fx_<point>, fy_<point>, fz_<point>`` per point, ``<point>``
                    ``tip`` or an arc length in m (``fx_0.16``)
==================  ==========================================================

**CSV** (``write_csv``, ``read_csv``): comment lines first, then a header row of
column names, then one row per sample. The first comment line declares the log::

    # rdsr-log v1 actuators=absolute sensors=resistance robot=rdsr_2module
    # units: t s; actuators m; sensors ohm; forces N (global frame)
    t,rod1,rod2,rod3,rod4,rod5,rod6,S1,...,S18,fx_tip,fy_tip,fz_tip
    0.0,0.16,0.16,0.16,0.32,0.32,0.32,101.2,...,0.0,0.0,0.0

The reader's ``actuators=``/``sensors=`` arguments override the declaration. Columns
may come in any order (they are matched by name); floats are written with ``repr``
(exact round trip); an empty cell (or ``nan``) is a missing reading.

**MCAP** (``write_mcap``, ``read_mcap``; the ``mcap`` package, a dependency of
rdsr): JSON messages with JSON-schema channels ``/rdsr/actuators``
(``{"t": s, "rod1": m, ...}``), ``/rdsr/sensors`` (``{"t": s, "S1": ..., ...}``),
``/rdsr/force_truth`` (``{"t": s, "fx_tip": N, ...}``, optional) and
``/rdsr/estimate`` (estimation results, :meth:`McapLogWriter.write_estimate`). The
messages of one row share ``log_time = round(t * 1e9)`` ns; ``t`` in the message
keeps the exact float. Channel metadata carries ``format = "rdsr-log v1"``,
``robot``, ``kind``, ``unit``, ``names`` (and ``points`` for the force truth); all
channels are registered before the first message. A missing reading is ``null``.

**ROS 2** (``read_ros2_mcap``; ``mcap-ros2-support``, a dependency): ``std_msgs/msg/
Float64MultiArray`` messages on named topics, one topic for the actuators, one for
the sensors, optionally one per force point (3 values); time is ``log_time``.

**One reader** serves all three: each source yields blocks of rows and a shared
:class:`LogReader` checks them (timestamps strictly increasing and finite, no
infinite values) and cuts them into :class:`LogData` chunks of ``chunk_rows`` rows,
so a log larger than memory is processed chunk by chunk; :func:`read_all` joins
them. Nothing is dropped or reordered: a missing reading is kept as NaN and flagged
in :attr:`LogData.status` (:class:`RowStatus`), so batch estimation can keep every
row. Bad input raises :class:`LogError` (a ``ValueError``) naming the file, the
line or message, and the column.
"""

from __future__ import annotations

import abc
import csv
import enum
import itertools
import json
import math
import os
import re
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import IO, Any, Callable, Literal, Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rdsr.calibration import Calibration, _RobotText

__all__ = [
    "ACTUATOR_KINDS",
    "SENSOR_KINDS",
    "TOPIC_ACTUATORS",
    "TOPIC_ESTIMATE",
    "TOPIC_FORCE_TRUTH",
    "TOPIC_SENSORS",
    "CsvLogWriter",
    "EstimateLog",
    "LogData",
    "LogError",
    "LogReader",
    "LogSchema",
    "McapLogWriter",
    "RowStatus",
    "read_all",
    "read_csv",
    "read_log",
    "read_mcap",
    "read_mcap_estimates",
    "read_ros2_mcap",
    "write_csv",
    "write_mcap",
]

PathLike = Union[str, "os.PathLike[str]"]
ActuatorKind = Literal["absolute", "length_change"]
SensorKind = Literal["resistance", "strain", "length_change"]

#: Allowed ``actuators=`` declarations.
ACTUATOR_KINDS: tuple[str, ...] = ("absolute", "length_change")
#: Allowed ``sensors=`` declarations.
SENSOR_KINDS: tuple[str, ...] = ("resistance", "strain", "length_change")
_UNITS = {"absolute": "m", "length_change": "m", "resistance": "ohm", "strain": "1"}

#: Format tag of the CSV declaration line and of the MCAP channel metadata.
FORMAT = "rdsr-log v1"
TOPIC_ACTUATORS = "/rdsr/actuators"
TOPIC_SENSORS = "/rdsr/sensors"
TOPIC_FORCE_TRUTH = "/rdsr/force_truth"
TOPIC_ESTIMATE = "/rdsr/estimate"
_DATA_TOPICS = (TOPIC_ACTUATORS, TOPIC_SENSORS, TOPIC_FORCE_TRUTH)
_FLOAT64_MULTIARRAY = "std_msgs/msg/Float64MultiArray"

_POINT_RE = re.compile(r"^[A-Za-z0-9_.+-]+$")
_FORCE_COL_RE = re.compile(r"^f([xyz])_(.+)$")
_BAD_NAME_CHARS = re.compile(r"[,\"'\s#=]")


class LogError(ValueError):
    """A log file is malformed or does not fit the robot; the message says what and where."""


class RowStatus(enum.IntFlag):
    """Per-row flags of :attr:`LogData.status`: which groups of columns hold a NaN."""

    COMPLETE = 0
    ACTUATOR_NAN = 1
    SENSOR_NAN = 2
    FORCE_NAN = 4


# ----------------------------------------------------------------- schema ----


@dataclass(frozen=True)
class LogSchema:
    """The columns of a log and what they hold.

    Attributes:
        robot: robot name (the robot file's ``name``).
        actuator_names: actuator columns, robot order.
        sensor_names: sensor columns, robot order.
        actuators: ``"absolute"`` (readings, m) or ``"length_change"`` (m).
        sensors: ``"resistance"`` (ohm), ``"strain"`` (1) or ``"length_change"`` (m).
        force_points: labels of the force-truth points (``"tip"`` or an arc length in m
            as text), each giving columns ``fx_<p>, fy_<p>, fz_<p>`` (N, global frame).
    """

    robot: str
    actuator_names: tuple[str, ...]
    sensor_names: tuple[str, ...]
    actuators: ActuatorKind = "absolute"
    sensors: SensorKind = "resistance"
    force_points: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "actuator_names", tuple(self.actuator_names))
        object.__setattr__(self, "sensor_names", tuple(self.sensor_names))
        object.__setattr__(self, "force_points", tuple(self.force_points))
        if not isinstance(self.robot, str) or re.search(r"\s", self.robot):
            raise ValueError(f"LogSchema.robot: expected a name without spaces, got {self.robot!r}")
        if self.actuators not in ACTUATOR_KINDS:
            raise ValueError(
                f"LogSchema.actuators: expected one of {ACTUATOR_KINDS}, got {self.actuators!r}"
            )
        if self.sensors not in SENSOR_KINDS:
            raise ValueError(
                f"LogSchema.sensors: expected one of {SENSOR_KINDS}, got {self.sensors!r}"
            )
        for p in self.force_points:
            if not isinstance(p, str) or not _POINT_RE.match(p):
                raise ValueError(
                    f"LogSchema.force_points: {p!r} is not a valid point label "
                    "(letters, digits, '_', '.', '+', '-')"
                )
        for n in (*self.actuator_names, *self.sensor_names):
            if not n or _BAD_NAME_CHARS.search(n) or n == "t" or _FORCE_COL_RE.match(n):
                raise ValueError(f"LogSchema: {n!r} cannot be a column name")
        cols = self.columns
        dup = sorted({c for c in cols if cols.count(c) > 1})
        if dup:
            raise ValueError(f"LogSchema: duplicate columns {dup}")

    @classmethod
    def from_robot(
        cls,
        robot: Any,
        actuators: ActuatorKind = "absolute",
        sensors: SensorKind = "resistance",
        force_points: Sequence[str] = (),
    ) -> LogSchema:
        """The schema of ``robot`` (an :class:`rdsr.Model` or a robot file path)."""
        name, act, sen = _robot_names(robot)
        return cls(name, tuple(act), tuple(sen), actuators, sensors, tuple(force_points))

    @property
    def force_columns(self) -> tuple[str, ...]:
        """``fx_<p>, fy_<p>, fz_<p>`` per force point."""
        return tuple(f"f{ax}_{p}" for p in self.force_points for ax in "xyz")

    @property
    def data_columns(self) -> tuple[str, ...]:
        """All columns but ``t``, in canonical order: actuators, sensors, forces."""
        return (*self.actuator_names, *self.sensor_names, *self.force_columns)

    @property
    def columns(self) -> tuple[str, ...]:
        """All columns in canonical order: ``t``, actuators, sensors, forces."""
        return ("t", *self.data_columns)

    @property
    def units(self) -> dict[str, str]:
        """Unit per column (``"1"`` = dimensionless)."""
        out = {"t": "s"}
        out.update({n: _UNITS[self.actuators] for n in self.actuator_names})
        out.update({n: _UNITS[self.sensors] for n in self.sensor_names})
        out.update({n: "N" for n in self.force_columns})
        return out

    def declaration(self) -> str:
        """The CSV declaration line, e.g. ``# rdsr-log v1 actuators=absolute ...``."""
        return f"# {FORMAT} actuators={self.actuators} sensors={self.sensors} robot={self.robot}"

    def replace(self, **changes: Any) -> LogSchema:
        """A copy with some fields changed."""
        fields = {
            "robot": self.robot,
            "actuator_names": self.actuator_names,
            "sensor_names": self.sensor_names,
            "actuators": self.actuators,
            "sensors": self.sensors,
            "force_points": self.force_points,
        }
        fields.update(changes)
        return LogSchema(**fields)


# ------------------------------------------------------------------- data ----


@dataclass(frozen=True, eq=False)
class LogData:
    """Rows of a log (a whole log or one chunk of it): numpy arrays in schema order.

    Attributes:
        schema: the columns and their kinds.
        t: time, s, shape (n,).
        actuators: shape (n, n_actuators), m (absolute readings or length changes).
        sensors: shape (n, n_sensors), ohm / strain / m (see ``schema.sensors``).
        forces: force truth, N, global frame, shape (n, n_points, 3) (n_points may be 0).
        first_row: index of this chunk's first row in the whole log (0-based).
    """

    schema: LogSchema
    t: NDArray[np.float64]
    actuators: NDArray[np.float64]
    sensors: NDArray[np.float64]
    forces: NDArray[np.float64] | None = None
    first_row: int = 0

    def __post_init__(self) -> None:
        s = self.schema
        t = np.asarray(self.t, dtype=np.float64)
        if t.ndim != 1:
            raise ValueError(f"LogData.t: expected shape (n,), got {t.shape}")
        n = t.shape[0]
        act = np.asarray(self.actuators, dtype=np.float64)
        sen = np.asarray(self.sensors, dtype=np.float64)
        if act.shape != (n, len(s.actuator_names)):
            raise ValueError(
                f"LogData.actuators: expected shape ({n}, {len(s.actuator_names)}), got {act.shape}"
            )
        if sen.shape != (n, len(s.sensor_names)):
            raise ValueError(
                f"LogData.sensors: expected shape ({n}, {len(s.sensor_names)}), got {sen.shape}"
            )
        k = len(s.force_points)
        if self.forces is None:
            if k:
                raise ValueError(f"LogData.forces: the schema has force points {s.force_points}")
            forces = np.zeros((n, 0, 3))
        else:
            forces = np.asarray(self.forces, dtype=np.float64)
            if forces.shape != (n, k, 3):
                raise ValueError(
                    f"LogData.forces: expected shape ({n}, {k}, 3), got {forces.shape}"
                )
        for name, arr in (("t", t), ("actuators", act), ("sensors", sen), ("forces", forces)):
            object.__setattr__(self, name, arr)

    @classmethod
    def from_columns(cls, schema: LogSchema, columns: ArrayLike, first_row: int = 0) -> LogData:
        """From a (n, len(schema.columns)) array in canonical column order (``t`` first)."""
        cols = np.asarray(columns, dtype=np.float64)
        nc = len(schema.columns)
        if cols.ndim != 2 or cols.shape[1] != nc:
            raise ValueError(f"LogData.from_columns: expected shape (n, {nc}), got {cols.shape}")
        na, ns = len(schema.actuator_names), len(schema.sensor_names)
        forces = cols[:, 1 + na + ns :].reshape(cols.shape[0], len(schema.force_points), 3)
        return cls(
            schema,
            cols[:, 0],
            cols[:, 1 : 1 + na],
            cols[:, 1 + na : 1 + na + ns],
            forces if schema.force_points else None,
            first_row,
        )

    @classmethod
    def empty(cls, schema: LogSchema) -> LogData:
        """A log with no rows."""
        return cls.from_columns(schema, np.zeros((0, len(schema.columns))))

    @classmethod
    def concatenate(cls, parts: Iterable[LogData], schema: LogSchema | None = None) -> LogData:
        """Joins chunks of one log (same schema) in order; ``schema`` is needed if empty."""
        parts = list(parts)
        if not parts:
            if schema is None:
                raise ValueError("LogData.concatenate: no chunks and no schema")
            return cls.empty(schema)
        schema = parts[0].schema if schema is None else schema
        for i, p in enumerate(parts):
            if p.schema != schema:
                raise ValueError(f"LogData.concatenate: chunk {i} has a different schema")
        return cls(
            schema,
            np.concatenate([p.t for p in parts]),
            np.concatenate([p.actuators for p in parts]),
            np.concatenate([p.sensors for p in parts]),
            np.concatenate([p.forces for p in parts]) if schema.force_points else None,
            parts[0].first_row,
        )

    def __len__(self) -> int:
        return int(self.t.shape[0])

    @property
    def n_rows(self) -> int:
        """Number of rows."""
        return len(self)

    @property
    def forces_flat(self) -> NDArray[np.float64]:
        """The force truth as columns ``fx_p, fy_p, fz_p, ...``, N, shape (n, 3 n_points)."""
        return self.forces.reshape(len(self), 3 * len(self.schema.force_points))  # type: ignore[union-attr]

    def columns(self) -> NDArray[np.float64]:
        """All values, shape (n, len(schema.columns)), canonical column order (``t`` first)."""
        return np.column_stack([self.t, self.actuators, self.sensors, self.forces_flat])

    def column(self, name: str) -> NDArray[np.float64]:
        """One column by name, shape (n,)."""
        cols = self.schema.columns
        if name not in cols:
            raise KeyError(f"no column {name!r}; columns: {list(cols)}")
        return self.columns()[:, cols.index(name)]

    @property
    def status(self) -> NDArray[np.uint8]:
        """:class:`RowStatus` flags per row, shape (n,): 0 where the row is complete."""
        st = np.zeros(len(self), dtype=np.uint8)
        st[np.isnan(self.actuators).any(axis=1)] |= int(RowStatus.ACTUATOR_NAN)
        st[np.isnan(self.sensors).any(axis=1)] |= int(RowStatus.SENSOR_NAN)
        st[np.isnan(self.forces_flat).any(axis=1)] |= int(RowStatus.FORCE_NAN)
        return st

    @property
    def complete(self) -> NDArray[np.bool_]:
        """Rows without any NaN, shape (n,)."""
        return self.status == 0

    def missing_columns(self, row: int) -> list[str]:
        """Names of the columns holding NaN in ``row`` (0-based within this chunk)."""
        values = self.columns()[row]
        return [c for c, v in zip(self.schema.columns, values) if math.isnan(v)]

    def actuator_length_changes(self, nominal_lengths: Any) -> NDArray[np.float64]:
        """Actuator length changes, m, shape (n, n_actuators).

        Args:
            nominal_lengths: the straight arm's readings, m: an :class:`rdsr.Model` (its
                ``actuator_nominal_lengths``) or an array of shape (n_actuators,); used
                only when ``schema.actuators == "absolute"``.
        """
        if self.schema.actuators == "length_change":
            return self.actuators.copy()
        nominal = getattr(nominal_lengths, "actuator_nominal_lengths", nominal_lengths)
        nominal = np.asarray(nominal, dtype=np.float64)
        if nominal.shape != (len(self.schema.actuator_names),):
            raise ValueError(
                f"nominal_lengths: expected shape ({len(self.schema.actuator_names)},), "
                f"got {nominal.shape}"
            )
        return self.actuators - nominal

    def sensor_length_changes(self, calibration: Calibration | None = None) -> NDArray[np.float64]:
        """Sensor length changes, m, shape (n, n_sensors).

        Args:
            calibration: needed for ``sensors="resistance"`` (R0, a, b, c, rest lengths)
                and ``"strain"`` (rest lengths); checked against and ordered by the
                log's sensor names.
        """
        if self.schema.sensors == "length_change":
            return self.sensors.copy()
        if calibration is None:
            raise ValueError(
                f"sensor_length_changes: a log of sensors={self.schema.sensors} needs a Calibration"
            )
        cal = calibration.for_robot(list(self.schema.sensor_names))
        if self.schema.sensors == "strain":
            return self.sensors * cal.rest_lengths
        return cal.apply(self.sensors)


# ------------------------------------------------------ the one reader ----


@dataclass(frozen=True, eq=False)
class _Block:
    """Rows from a source: times (k,), values (k, n_data_columns), where(i) for messages."""

    t: NDArray[np.float64]
    values: NDArray[np.float64]
    where: Callable[[int], str]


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
        """Cells a lenient reader (``bad_cells="nan"``) read as NaN, by row index from 0:
        each a text naming the column, the cell and the line. Empty for strict readers."""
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
        pending: list[tuple[NDArray[np.float64], NDArray[np.float64]]] = []
        n_pending = 0
        row = 0
        prev: tuple[float, str] | None = None
        try:
            for block in self._source.blocks():
                prev = _check_block(block, columns, prev)
                pending.append((block.t, block.values))
                n_pending += block.t.shape[0]
                if n_pending >= self._chunk_rows:
                    t = np.concatenate([p[0] for p in pending])
                    v = np.concatenate([p[1] for p in pending])
                    k, start = self._chunk_rows, 0
                    while n_pending - start >= k:
                        yield _make_chunk(schema, t[start : start + k], v[start : start + k], row)
                        start += k
                        row += k
                    pending = [(t[start:], v[start:])] if start < n_pending else []
                    n_pending -= start
            if n_pending:
                t = np.concatenate([p[0] for p in pending])
                v = np.concatenate([p[1] for p in pending])
                yield _make_chunk(schema, t, v, row)
        finally:
            self._source.close()


def _chunk_rows(chunk_rows: Any) -> int:
    if isinstance(chunk_rows, bool) or not isinstance(chunk_rows, int) or chunk_rows < 1:
        raise ValueError(f"chunk_rows: expected a positive integer, got {chunk_rows!r}")
    return chunk_rows


def _make_chunk(
    schema: LogSchema, t: NDArray[np.float64], values: NDArray[np.float64], first_row: int
) -> LogData:
    return LogData.from_columns(schema, np.column_stack([t, values]), first_row)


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


# -------------------------------------------------------------------- CSV ----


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


def _kind(
    key: str, given: str | None, declared: str | None, allowed: Sequence[str], where: str
) -> Any:
    """The argument if given (it overrides), else the log's declaration (``where``)."""
    if given is not None:
        if given not in allowed:
            raise ValueError(f"{key}: expected one of {tuple(allowed)}, got {given!r}")
        return given
    if declared is None:
        raise LogError(
            f"{where}: the log does not declare {key}=; pass {key}= to the reader "
            f"(one of {tuple(allowed)})"
        )
    if declared not in allowed:
        raise LogError(f"{where}: {key}={declared} is not one of {tuple(allowed)}")
    return declared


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


# ------------------------------------------------------------------- MCAP ----


def _mcap() -> Any:
    try:
        import mcap.writer
    except ImportError:  # pragma: no cover - depends on the environment
        raise ImportError(
            "MCAP logs need the 'mcap' package (a dependency of rdsr): pip install 'mcap>=1.1'"
        ) from None
    return mcap


def _records(f: IO[bytes], path: str) -> Iterator[Any]:
    """The records of an MCAP stream in file order; bad bytes raise LogError."""
    _mcap()
    from mcap.records import Message
    from mcap.stream_reader import StreamReader

    it = iter(StreamReader(f, validate_crcs=True).records)
    n = 0
    while True:
        try:
            rec = next(it)
        except StopIteration:
            return
        except Exception as e:  # the mcap package raises many types on bad bytes
            raise LogError(
                f"{path}: truncated or corrupt MCAP file (after {n} messages, near byte "
                f"{_tell(f)}): {type(e).__name__}: {e}"
            ) from e
        if isinstance(rec, Message):
            n += 1
        yield rec


def _tell(f: IO[bytes]) -> str:
    try:
        return str(f.tell())
    except (OSError, ValueError):
        return "?"


@dataclass
class _Msg:
    index: int  # 1-based message number in the file
    topic: str
    log_time: int  # ns
    channel: Any
    schema: Any
    data: bytes


class _McapMessages:
    """Messages of chosen topics in file order, with the channels seen before the first."""

    def __init__(self, path: PathLike, topics: Sequence[str]) -> None:
        self.path = os.fspath(path)
        self._topics = set(topics)
        self._f: IO[bytes] = open(self.path, "rb")  # noqa: SIM115 (kept open)
        self._schemas: dict[int, Any] = {}
        self.channels: dict[int, Any] = {}
        self._it = self._iter()
        self.first: _Msg | None = None
        try:
            self.first = next(self._it, None)
        except BaseException:
            self._f.close()
            raise
        self.channels_at_first = dict(self.channels)

    def _iter(self) -> Iterator[_Msg]:
        from mcap.records import Channel, Message, Schema

        n = 0
        for rec in _records(self._f, self.path):
            if isinstance(rec, Schema):
                self._schemas[rec.id] = rec
            elif isinstance(rec, Channel):
                self.channels[rec.id] = rec
            elif isinstance(rec, Message):
                n += 1
                ch = self.channels.get(rec.channel_id)
                if ch is None:
                    raise LogError(
                        f"{self.path}: message {n} refers to channel {rec.channel_id}, which "
                        "has no Channel record before it (corrupt MCAP)"
                    )
                if ch.topic in self._topics:
                    yield _Msg(
                        n, ch.topic, rec.log_time, ch, self._schemas.get(ch.schema_id), rec.data
                    )

    def __iter__(self) -> Iterator[_Msg]:
        if self.first is not None:
            first, self.first = self.first, None
            yield first
        yield from self._it

    def topics_seen(self) -> list[str]:
        return sorted({c.topic for c in self.channels.values()})

    def close(self) -> None:
        self._f.close()


class _RowGrouper:
    """Groups messages with the same log_time into rows; checks their order."""

    def __init__(self, path: str, slots: Mapping[str, slice], n_values: int) -> None:
        self.path = path
        self.slots = slots
        self.n_values = n_values
        self.time: int | None = None
        self.t: float | None = None
        self.filled: set[str] = set()
        self.values = np.full(n_values, np.nan)
        self.where = ""

    def add(self, msg: _Msg, values: NDArray[np.float64], t: float | None) -> tuple | None:
        """Adds a message; returns the finished previous row (t, values, where) if any."""
        done = None
        if self.time is not None and msg.log_time < self.time:
            raise LogError(
                f"{self.path}: message {msg.index} on {msg.topic}: timestamps not sorted: "
                f"log_time {msg.log_time} ns comes after {self.time} ns"
            )
        if self.time is None or msg.log_time > self.time:
            done = self.finish()
            self.time = msg.log_time
            self.where = f"{self.path}: row at log_time {msg.log_time} ns (message {msg.index})"
        elif msg.topic in self.filled:
            raise LogError(
                f"{self.path}: message {msg.index} on {msg.topic}: duplicate timestamp: a "
                f"second message at log_time {msg.log_time} ns"
            )
        if t is not None:
            if self.t is not None and t != self.t:
                raise LogError(
                    f"{self.path}: message {msg.index} on {msg.topic}: its t = {t!r} s differs "
                    f"from t = {self.t!r} s of the other messages at log_time {msg.log_time} ns"
                )
            self.t = t
        self.values[self.slots[msg.topic]] = values
        self.filled.add(msg.topic)
        return done

    def finish(self) -> tuple | None:
        if self.time is None:
            return None
        t = self.t if self.t is not None else self.time * 1e-9
        out = (t, self.values, self.where)
        self.time, self.t, self.filled = None, None, set()
        self.values = np.full(self.n_values, np.nan)
        return out


def _rows_to_blocks(rows: Iterator[tuple], size: int = 4096) -> Iterator[_Block]:
    buf: list[tuple] = []
    for row in rows:
        buf.append(row)
        if len(buf) == size:
            yield _rows_block(buf)
            buf = []
    if buf:
        yield _rows_block(buf)


def _rows_block(buf: list[tuple]) -> _Block:
    wheres = [r[2] for r in buf]
    return _Block(
        np.array([r[0] for r in buf], dtype=np.float64),
        np.array([r[1] for r in buf], dtype=np.float64),
        lambda i: wheres[i],
    )


def _slots(
    schema: LogSchema, actuator_topic: str, sensor_topic: str, force_topics: Mapping[str, str]
) -> dict[str, slice]:
    """Slice of the data columns each topic fills; ``force_topics`` maps point -> topic."""
    na, ns = len(schema.actuator_names), len(schema.sensor_names)
    out = {actuator_topic: slice(0, na), sensor_topic: slice(na, na + ns)}
    for k, p in enumerate(schema.force_points):
        out[force_topics[p]] = slice(na + ns + 3 * k, na + ns + 3 * k + 3)
    return out


class _McapSource(_Source):
    def __init__(
        self, path: PathLike, robot: Any, actuators: str | None, sensors: str | None
    ) -> None:
        self.path = os.fspath(path)
        self._msgs = _McapMessages(path, _DATA_TOPICS)
        try:
            self._open(robot, actuators, sensors)
        except BaseException:
            self._msgs.close()
            raise

    def _open(self, robot: Any, actuators: str | None, sensors: str | None) -> None:
        name, act_names, sen_names = _robot_names(robot)
        by_topic: dict[str, Any] = {}
        for ch in self._msgs.channels_at_first.values():
            if ch.topic in _DATA_TOPICS:
                if ch.topic in by_topic:
                    raise LogError(f"{self.path}: two channels for topic {ch.topic}")
                by_topic[ch.topic] = ch
        for topic in (TOPIC_ACTUATORS, TOPIC_SENSORS):
            if topic not in by_topic:
                raise LogError(
                    f"{self.path}: not an rdsr MCAP log: no {topic} channel before the first "
                    f"message; channels found: {self._msgs.topics_seen()}"
                )
        for topic, ch in by_topic.items():
            md = dict(ch.metadata)
            where = f"{self.path}: channel {topic}"
            if md.get("format") != FORMAT:
                raise LogError(f"{where}: metadata format = {md.get('format')!r}, not {FORMAT!r}")
            if ch.message_encoding != "json":
                raise LogError(f"{where}: message encoding {ch.message_encoding!r}, not 'json'")
            if md.get("robot") != name:
                raise LogError(f"{where}: the log is for robot {md.get('robot')!r}, not {name!r}")
        act_ch, sen_ch = by_topic[TOPIC_ACTUATORS], by_topic[TOPIC_SENSORS]
        _check_names(self.path, TOPIC_ACTUATORS, act_ch.metadata, act_names, name)
        _check_names(self.path, TOPIC_SENSORS, sen_ch.metadata, sen_names, name)
        act_kind = _kind(
            "actuators",
            actuators,
            act_ch.metadata.get("kind"),
            ACTUATOR_KINDS,
            f"{self.path}: channel {TOPIC_ACTUATORS} metadata 'kind'",
        )
        sen_kind = _kind(
            "sensors",
            sensors,
            sen_ch.metadata.get("kind"),
            SENSOR_KINDS,
            f"{self.path}: channel {TOPIC_SENSORS} metadata 'kind'",
        )
        points: tuple[str, ...] = ()
        if TOPIC_FORCE_TRUTH in by_topic:
            try:
                points = tuple(json.loads(by_topic[TOPIC_FORCE_TRUTH].metadata.get("points", "")))
            except (TypeError, ValueError):
                raise LogError(
                    f"{self.path}: channel {TOPIC_FORCE_TRUTH}: metadata 'points' is not a "
                    "JSON list of point labels"
                ) from None
        try:
            self.schema = LogSchema(
                name, tuple(act_names), tuple(sen_names), act_kind, sen_kind, points
            )
        except ValueError as e:
            raise LogError(f"{self.path}: {e}") from None
        self._fields = {
            TOPIC_ACTUATORS: list(self.schema.actuator_names),
            TOPIC_SENSORS: list(self.schema.sensor_names),
            TOPIC_FORCE_TRUTH: list(self.schema.force_columns),
        }
        self._known_ids = {ch.id for ch in by_topic.values()}

    def close(self) -> None:
        self._msgs.close()

    def blocks(self) -> Iterator[_Block]:
        na, ns = len(self.schema.actuator_names), len(self.schema.sensor_names)
        slots = {
            TOPIC_ACTUATORS: slice(0, na),
            TOPIC_SENSORS: slice(na, na + ns),
            TOPIC_FORCE_TRUTH: slice(na + ns, len(self.schema.data_columns)),
        }
        grouper = _RowGrouper(self.path, slots, len(self.schema.data_columns))

        def rows() -> Iterator[tuple]:
            for msg in self._msgs:
                if msg.channel.id not in self._known_ids:
                    raise LogError(
                        f"{self.path}: message {msg.index}: channel for {msg.topic} registered "
                        "after the first message (rdsr-log v1 registers every channel first)"
                    )
                t, values = _decode_json_row(self.path, msg, self._fields[msg.topic])
                done = grouper.add(msg, values, t)
                if done is not None:
                    yield done
            done = grouper.finish()
            if done is not None:
                yield done

        yield from _rows_to_blocks(rows())


def _check_names(
    path: str, topic: str, metadata: Mapping[str, str], expected: Sequence[str], robot: str
) -> None:
    try:
        found = json.loads(metadata.get("names", ""))
    except (TypeError, ValueError):
        raise LogError(f"{path}: channel {topic}: metadata 'names' is not a JSON list") from None
    if list(found) != list(expected):
        raise LogError(
            f"{path}: channel {topic}: names do not fit robot {robot!r}: expected "
            f"{list(expected)}, found {found}"
        )


_NUMBER_TYPES = frozenset({float, int, type(None)})


def _decode_json_row(
    path: str, msg: _Msg, fields: Sequence[str]
) -> tuple[float | None, NDArray[np.float64]]:
    """(t or None, values in ``fields`` order; null -> NaN) of one JSON message."""
    try:
        obj = json.loads(msg.data)
    except (UnicodeDecodeError, ValueError) as e:
        raise LogError(f"{_msg_where(path, msg)}: not JSON: {e}") from None
    if not isinstance(obj, dict):
        raise LogError(f"{_msg_where(path, msg)}: expected a JSON object, got {type(obj).__name__}")
    t = obj.pop("t", None)
    if obj.keys() != set(fields):
        missing = [f for f in fields if f not in obj]
        unexpected = sorted(set(obj) - set(fields))
        raise LogError(
            f"{_msg_where(path, msg)}: fields do not fit: missing {missing}, unexpected "
            f"{unexpected}; expected t and {list(fields)}"
        )
    raw = [obj[f] for f in fields]
    if not set(map(type, raw)) <= _NUMBER_TYPES:  # bool, str, list, dict: name the first
        for f, v in zip(fields, raw):
            if type(v) not in _NUMBER_TYPES:
                raise LogError(f"{_msg_where(path, msg)}, column {f!r}: {v!r} is not a number")
    if type(t) not in _NUMBER_TYPES:
        raise LogError(f"{_msg_where(path, msg)}, column 't': {t!r} is not a number")
    values = np.array(raw, dtype=np.float64)  # None -> NaN
    return (None if t is None else float(t)), values


def _msg_where(path: str, msg: _Msg) -> str:
    return f"{path}: message {msg.index} on {msg.topic} (log_time {msg.log_time} ns)"


def _json_schema(title: str, fields: Sequence[str], unit: str) -> bytes:
    props: dict[str, Any] = {"t": {"type": "number", "description": "time, s"}}
    for f in fields:
        props[f] = {"type": ["number", "null"], "description": f"{unit}; null = missing"}
    doc = {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": title,
        "type": "object",
        "properties": props,
        "required": ["t", *fields],
        "additionalProperties": False,
    }
    return json.dumps(doc).encode()


def _json_row(t: float, fields: Sequence[str], values: Sequence[float]) -> bytes:
    obj: dict[str, float | None] = {"t": t}
    for f, v in zip(fields, values):
        obj[f] = None if v != v else v
    return json.dumps(obj, allow_nan=False).encode()


def _ns(t: float, where: str) -> int:
    if t < 0.0:
        raise LogError(f"{where}: t = {t!r} s is negative; MCAP log times are unsigned ns")
    return round(t * 1e9)


class McapLogWriter:
    """Writes an MCAP log chunk by chunk (see the module doc for the layout).

    Args:
        path: the file (overwritten).
        schema: the log's columns and kinds.
        estimate_fields: names of the numeric fields of ``/rdsr/estimate`` messages (e.g.
            ``("fx_tip", "fy_tip", "fz_tip")``, N, global); empty = no estimate channel.
        compression: ``"lz4"`` or ``"none"``.
    """

    def __init__(
        self,
        path: PathLike,
        schema: LogSchema,
        estimate_fields: Sequence[str] = (),
        compression: Literal["lz4", "none"] = "lz4",
    ) -> None:
        mc = _mcap()
        self.path = os.fspath(path)
        self.schema = schema
        self.estimate_fields = tuple(estimate_fields)
        if "t" in self.estimate_fields or len(set(self.estimate_fields)) != len(
            self.estimate_fields
        ):
            raise ValueError(f"estimate_fields: must be unique and not 't': {estimate_fields}")
        types = {"lz4": mc.writer.CompressionType.LZ4, "none": mc.writer.CompressionType.NONE}
        if compression not in types:
            raise ValueError(f"compression: expected 'lz4' or 'none', got {compression!r}")
        self._prev: tuple[float, str] | None = None
        self._prev_ns = -1
        self._rows = 0
        self._est_prev: float | None = None
        self._f: IO[bytes] = open(self.path, "wb")  # noqa: SIM115 (kept open)
        self._w = mc.writer.Writer(self._f, compression=types[compression])
        self._w.start(profile="", library="rdsr.logs")
        base = {"format": FORMAT, "robot": schema.robot}
        self._ch: dict[str, int] = {}

        def channel(
            topic: str, title: str, fields: Sequence[str], unit: str, meta: dict[str, str]
        ) -> None:
            sid = self._w.register_schema(title, "jsonschema", _json_schema(title, fields, unit))
            self._ch[topic] = self._w.register_channel(
                topic, "json", sid, metadata={**base, "unit": unit, **meta}
            )

        channel(
            TOPIC_ACTUATORS,
            "rdsr.Actuators",
            schema.actuator_names,
            _UNITS[schema.actuators],
            {"kind": schema.actuators, "names": json.dumps(list(schema.actuator_names))},
        )
        channel(
            TOPIC_SENSORS,
            "rdsr.Sensors",
            schema.sensor_names,
            _UNITS[schema.sensors],
            {"kind": schema.sensors, "names": json.dumps(list(schema.sensor_names))},
        )
        if schema.force_points:
            channel(
                TOPIC_FORCE_TRUTH,
                "rdsr.ForceTruth",
                schema.force_columns,
                "N",
                {
                    "kind": "force",
                    "frame": "global",
                    "points": json.dumps(list(schema.force_points)),
                    "names": json.dumps(list(schema.force_columns)),
                },
            )
        if self.estimate_fields:
            channel(
                TOPIC_ESTIMATE,
                "rdsr.Estimate",
                self.estimate_fields,
                "see names",
                {"kind": "estimate", "names": json.dumps(list(self.estimate_fields))},
            )

    def write(self, data: LogData) -> None:
        """Appends the rows of ``data`` (same schema; times after the rows written so far)."""
        _check_for_writing(self, data)
        s = self.schema
        act, sen = data.actuators.tolist(), data.sensors.tolist()
        forces = data.forces_flat.tolist()
        for i, t in enumerate(data.t.tolist()):
            where = f"row {self._rows + i}"
            ns = _ns(t, where)
            if ns <= self._prev_ns:
                raise LogError(
                    f"{where}: t = {t!r} s rounds to {ns} ns, not after the previous row's "
                    f"{self._prev_ns} ns (MCAP times are whole ns)"
                )
            self._prev_ns = ns
            self._add(TOPIC_ACTUATORS, ns, _json_row(t, s.actuator_names, act[i]))
            self._add(TOPIC_SENSORS, ns, _json_row(t, s.sensor_names, sen[i]))
            if s.force_points:
                self._add(TOPIC_FORCE_TRUTH, ns, _json_row(t, s.force_columns, forces[i]))
        self._rows += len(data)

    def write_estimate(self, t: float, values: Mapping[str, float]) -> None:
        """Appends one ``/rdsr/estimate`` message at time ``t`` (s).

        Args:
            t: time, s (strictly increasing over estimate messages).
            values: one number per ``estimate_fields`` name (NaN/None = missing).
        """
        if not self.estimate_fields:
            raise ValueError("write_estimate: the writer was made without estimate_fields")
        if set(values) != set(self.estimate_fields):
            raise ValueError(
                f"write_estimate: expected fields {list(self.estimate_fields)}, got {list(values)}"
            )
        t = float(t)
        if not math.isfinite(t) or (self._est_prev is not None and t <= self._est_prev):
            raise LogError(
                f"write_estimate: t = {t!r} s must be finite and after {self._est_prev!r} s"
            )
        self._est_prev = t
        row = [
            float("nan") if values[f] is None else float(values[f]) for f in self.estimate_fields
        ]
        self._add(TOPIC_ESTIMATE, _ns(t, "estimate"), _json_row(t, self.estimate_fields, row))

    def _add(self, topic: str, ns: int, payload: bytes) -> None:
        self._w.add_message(self._ch[topic], log_time=ns, data=payload, publish_time=ns)

    def close(self) -> None:
        """Writes the summary and closes the file."""
        if not self._f.closed:
            try:
                self._w.finish()
            finally:
                self._f.close()

    def __enter__(self) -> McapLogWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


@dataclass(frozen=True, eq=False)
class EstimateLog:
    """Estimate rows: ``t`` (s, shape (n,)) and ``values`` (shape (n, len(fields)))."""

    fields: tuple[str, ...]
    t: NDArray[np.float64]
    values: NDArray[np.float64]

    def __getitem__(self, field: str) -> NDArray[np.float64]:
        return self.values[:, self.fields.index(field)]


def write_mcap(
    path: PathLike,
    data: LogData | Iterable[LogData],
    schema: LogSchema | None = None,
    estimates: EstimateLog | None = None,
    compression: Literal["lz4", "none"] = "lz4",
) -> None:
    """Writes a log (one :class:`LogData` or an iterable of chunks) as MCAP, and estimates."""
    fields = () if estimates is None else estimates.fields

    def make(p: PathLike, s: LogSchema) -> McapLogWriter:
        return McapLogWriter(p, s, estimate_fields=fields, compression=compression)

    def after(w: McapLogWriter) -> None:
        if estimates is not None:
            for t, row in zip(estimates.t.tolist(), estimates.values.tolist()):
                w.write_estimate(t, dict(zip(estimates.fields, row)))

    _write_all(make, path, data, schema, after)


def read_mcap(
    path: PathLike,
    robot: Any,
    chunk_rows: int = 10_000,
    actuators: ActuatorKind | None = None,
    sensors: SensorKind | None = None,
) -> LogReader:
    """Reads an rdsr MCAP log (written by :func:`write_mcap`) in chunks of ``chunk_rows``.

    Arguments as :func:`read_csv`. Messages on other topics (e.g. ``/rdsr/estimate``) are
    not rows; read estimates with :func:`read_mcap_estimates`.

    Raises:
        LogError: not an rdsr log, another robot, wrong names, bad JSON, unsorted or
            duplicate timestamps, a truncated or corrupt file (naming the message).
    """
    chunk_rows = _chunk_rows(chunk_rows)
    return LogReader(_McapSource(path, robot, actuators, sensors), chunk_rows)


def read_mcap_estimates(path: PathLike) -> EstimateLog:
    """The ``/rdsr/estimate`` messages of an MCAP log (all in memory)."""
    msgs = _McapMessages(path, (TOPIC_ESTIMATE,))
    try:
        fields: list[str] | None = None
        ts: list[float] = []
        rows: list[NDArray[np.float64]] = []
        for msg in msgs:
            if fields is None:
                fields = json.loads(msg.channel.metadata.get("names", "[]"))
            t, values = _decode_json_row(msgs.path, msg, fields)
            t = msg.log_time * 1e-9 if t is None else t
            if ts and t <= ts[-1]:
                raise LogError(
                    f"{msgs.path}: message {msg.index} on {TOPIC_ESTIMATE}: t = {t!r} s is not "
                    f"after {ts[-1]!r} s"
                )
            ts.append(t)
            rows.append(values)
        if fields is None:
            for ch in msgs.channels.values():
                if ch.topic == TOPIC_ESTIMATE:
                    fields = json.loads(ch.metadata.get("names", "[]"))
        fields = fields or []
        values_arr = np.array(rows) if rows else np.zeros((0, len(fields)))
        return EstimateLog(tuple(fields), np.array(ts, dtype=np.float64), values_arr)
    finally:
        msgs.close()


# ------------------------------------------------------------- ROS 2 MCAP ----


class _Ros2Source(_Source):
    def __init__(
        self,
        path: PathLike,
        robot: Any,
        actuator_topic: str,
        sensor_topic: str,
        force_topics: Mapping[str, str],
        actuators: str,
        sensors: str,
        sync: str,
    ) -> None:
        try:
            from mcap_ros2.decoder import DecoderFactory
        except ImportError:  # pragma: no cover - depends on the environment
            raise ImportError(
                "ROS 2 logs need 'mcap-ros2-support' (a dependency of rdsr): "
                "pip install 'mcap-ros2-support>=0.5'"
            ) from None
        if sync not in ("exact", "hold"):
            raise ValueError(f"sync: expected 'exact' or 'hold', got {sync!r}")
        self.path = os.fspath(path)
        name, act_names, sen_names = _robot_names(robot)
        self.schema = LogSchema(
            name,
            tuple(act_names),
            tuple(sen_names),
            actuators,  # type: ignore[arg-type]
            sensors,
            tuple(force_topics),  # type: ignore[arg-type]
        )
        self._slots = _slots(self.schema, actuator_topic, sensor_topic, force_topics)
        self._sensor_topic = sensor_topic
        topic_list = [actuator_topic, sensor_topic, *force_topics.values()]
        if len(set(topic_list)) != len(topic_list):
            raise ValueError(f"topics must differ: {topic_list}")
        self._topic_list = topic_list
        self._sizes = {actuator_topic: len(act_names), sensor_topic: len(sen_names)}
        self._sizes.update({tp: 3 for tp in force_topics.values()})
        self._sync = sync
        self._factory = DecoderFactory()
        self._decoders: dict[int, Any] = {}
        self._msgs = _McapMessages(path, topic_list)
        self._check_topics_in_summary()

    def _check_topics_in_summary(self) -> None:
        from mcap.reader import make_reader

        try:
            with open(self.path, "rb") as f:
                summary = make_reader(f).get_summary()
        except Exception:  # no usable summary (e.g. truncated): checked while reading
            return
        if summary is None:
            return
        found = sorted({c.topic for c in summary.channels.values()})
        missing = [tp for tp in self._topic_list if tp not in found]
        if missing:
            self._msgs.close()
            raise LogError(f"{self.path}: topics {missing} are not in the log; topics: {found}")

    def close(self) -> None:
        self._msgs.close()

    def _decode(self, msg: _Msg) -> NDArray[np.float64]:
        where = f"{self.path}: message {msg.index} on {msg.topic} (log_time {msg.log_time} ns)"
        dec = self._decoders.get(msg.channel.id)
        if dec is None:
            if msg.schema is None or msg.schema.name != _FLOAT64_MULTIARRAY:
                got = None if msg.schema is None else msg.schema.name
                raise LogError(f"{where}: message type {got!r}, expected {_FLOAT64_MULTIARRAY}")
            try:
                dec = self._factory.decoder_for(msg.channel.message_encoding, msg.schema)
            except Exception as e:
                raise LogError(f"{where}: cannot parse the ros2msg schema: {e}") from e
            if dec is None:
                raise LogError(
                    f"{where}: encoding {msg.channel.message_encoding!r} / "
                    f"{msg.schema.encoding!r} is not CDR / ros2msg"
                )
            self._decoders[msg.channel.id] = dec
        try:
            decoded = dec(msg.data)
            data = np.asarray(decoded.data, dtype=np.float64)
            offset = int(decoded.layout.data_offset)  # leading padding elements
        except Exception as e:
            raise LogError(f"{where}: cannot decode the CDR message: {e}") from e
        data = data[offset:]
        n = self._sizes[msg.topic]
        if data.shape != (n,):
            raise LogError(f"{where}: {data.size} values, expected {n}")
        return data

    def blocks(self) -> Iterator[_Block]:
        slots = self._slots
        n_values = len(self.schema.data_columns)
        seen: set[str] = set()
        sensor_topic = self._sensor_topic

        def exact() -> Iterator[tuple]:
            grouper = _RowGrouper(self.path, slots, n_values)
            for msg in self._msgs:
                seen.add(msg.topic)
                done = grouper.add(msg, self._decode(msg), None)
                if done is not None:
                    yield done
            done = grouper.finish()
            if done is not None:
                yield done

        def hold() -> Iterator[tuple]:
            held = np.full(n_values, np.nan)
            last_time: dict[str, int] = {}
            prev_time = -1
            pending: tuple | None = None
            for msg in self._msgs:
                seen.add(msg.topic)
                if msg.log_time < prev_time:
                    raise LogError(
                        f"{self.path}: message {msg.index} on {msg.topic}: timestamps not "
                        f"sorted: log_time {msg.log_time} ns comes after {prev_time} ns"
                    )
                if last_time.get(msg.topic) == msg.log_time:
                    raise LogError(
                        f"{self.path}: message {msg.index} on {msg.topic}: duplicate timestamp "
                        f"{msg.log_time} ns"
                    )
                if pending is not None and msg.log_time > pending[0]:
                    yield self._held_row(pending, held, slots[sensor_topic])
                    pending = None
                prev_time = last_time[msg.topic] = msg.log_time
                values = self._decode(msg)
                if msg.topic == sensor_topic:
                    pending = (msg.log_time, values, msg.index)
                else:
                    held[slots[msg.topic]] = values
            if pending is not None:
                yield self._held_row(pending, held, slots[sensor_topic])

        yield from _rows_to_blocks(exact() if self._sync == "exact" else hold())
        missing = [tp for tp in self._topic_list if tp not in seen]
        if missing:
            raise LogError(
                f"{self.path}: topics {missing} have no message; topics: {self._msgs.topics_seen()}"
            )

    def _held_row(self, pending: tuple, held: NDArray[np.float64], sl: slice) -> tuple:
        ns, values, index = pending
        row = held.copy()
        row[sl] = values
        return (ns * 1e-9, row, f"{self.path}: row at log_time {ns} ns (message {index})")


def read_ros2_mcap(
    path: PathLike,
    robot: Any,
    actuator_topic: str,
    sensor_topic: str,
    force_topics: Mapping[str, str] | None = None,
    actuators: ActuatorKind = "absolute",
    sensors: SensorKind = "resistance",
    sync: Literal["exact", "hold"] = "exact",
    chunk_rows: int = 10_000,
) -> LogReader:
    """Reads a ROS 2 MCAP log of ``std_msgs/msg/Float64MultiArray`` messages in chunks.

    Args:
        path: the MCAP file (profile ros2, CDR messages, ros2msg schemas).
        robot: an :class:`rdsr.Model` or a robot file path (names and order of the values).
        actuator_topic: topic whose ``data`` holds one value per actuator (robot order).
        sensor_topic: topic whose ``data`` holds one value per sensor (robot order).
        force_topics: optional ``{point: topic}`` with 3 values (fx, fy, fz; N, global).
        actuators, sensors: what the values are (ROS 2 logs carry no declaration).
        sync: ``"exact"``: a row is the messages sharing one log_time (a topic without a
            message there gives NaN, flagged in the status); ``"hold"``: a row per sensor
            message, with the latest actuator/force message at or before it (NaN before the
            first; superseded actuator/force messages are not rows of their own).
        chunk_rows: rows per chunk.

    ``t`` is ``log_time * 1e-9`` s (ns since the epoch for a recorded bag).
    """
    chunk_rows = _chunk_rows(chunk_rows)
    source = _Ros2Source(
        path,
        robot,
        actuator_topic,
        sensor_topic,
        dict(force_topics or {}),
        actuators,
        sensors,
        sync,
    )
    return LogReader(source, chunk_rows)


# ----------------------------------------------------------- convenience ----


def read_log(path: PathLike, robot: Any, chunk_rows: int = 10_000, **kwargs: Any) -> LogReader:
    """:func:`read_csv` for ``*.csv``, :func:`read_mcap` for ``*.mcap``."""
    ext = os.path.splitext(os.fspath(path))[1].lower()
    if ext == ".csv":
        return read_csv(path, robot, chunk_rows=chunk_rows, **kwargs)
    if ext == ".mcap":
        return read_mcap(path, robot, chunk_rows=chunk_rows, **kwargs)
    raise ValueError(f"{os.fspath(path)}: unknown log type {ext!r}; expected .csv or .mcap")


def read_all(source: LogReader | PathLike, robot: Any = None, **kwargs: Any) -> LogData:
    """A whole log as one :class:`LogData`: from a reader, or a path (and robot)."""
    if isinstance(source, LogReader):
        with source:
            return source.read_all()
    if robot is None:
        raise ValueError("read_all: reading a path needs the robot (model or robot file)")
    with read_log(source, robot, **kwargs) as reader:
        return reader.read_all()


def _write_all(
    make: Callable[[PathLike, LogSchema], Any],
    path: PathLike,
    data: LogData | Iterable[LogData],
    schema: LogSchema | None,
    after: Callable[[Any], None] | None = None,
) -> None:
    chunks: Iterator[LogData] = iter([data]) if isinstance(data, LogData) else iter(data)
    first = next(chunks, None)
    if first is None and schema is None:
        raise ValueError("write: no data and no schema")
    writer = make(path, schema if schema is not None else first.schema)  # type: ignore[union-attr]
    with writer:
        if first is not None:
            writer.write(first)
        for chunk in chunks:
            writer.write(chunk)
        if after is not None:
            after(writer)


def _robot_names(robot: Any) -> tuple[str, list[str], list[str]]:
    """(name, actuator names, sensor names) of a model or a robot file path."""
    if isinstance(robot, (str, os.PathLike)):
        info = _RobotText.load(robot)
        return info.name, list(info.actuator_names), info.sensor_names
    try:
        return str(robot.name), list(robot.actuator_names), list(robot.sensor_names)
    except AttributeError:
        raise TypeError(
            f"robot: expected an rdsr.Model or a robot file path, got {type(robot).__name__}"
        ) from None
