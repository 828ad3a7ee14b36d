"""A chunk of a log in memory (:class:`LogData`) and the writing loop shared by the formats."""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rdsr.calibration import Calibration
from rdsr.logs.schema import LogSchema, PathLike, RowStatus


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
        flags: reading flags per row (:class:`RowStatus` ``BAD_CELL``/``BAD_TIME`` set by
            a lenient reader), shape (n,) uint8, or ``None`` (none); part of :attr:`status`.
    """

    schema: LogSchema
    t: NDArray[np.float64]
    actuators: NDArray[np.float64]
    sensors: NDArray[np.float64]
    forces: NDArray[np.float64] | None = None
    first_row: int = 0
    flags: NDArray[np.uint8] | None = None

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
        if self.flags is not None:
            flags = np.asarray(self.flags, dtype=np.uint8)
            if flags.shape != (n,):
                raise ValueError(f"LogData.flags: expected shape ({n},), got {flags.shape}")
            object.__setattr__(self, "flags", flags)

    @classmethod
    def from_columns(
        cls,
        schema: LogSchema,
        columns: ArrayLike,
        first_row: int = 0,
        flags: NDArray[np.uint8] | None = None,
    ) -> LogData:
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
            flags,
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
            None
            if all(p.flags is None for p in parts)
            else np.concatenate([p.reading_flags for p in parts]),
        )

    def select(self, rows: Any) -> LogData:
        """The rows picked by ``rows`` (a slice, a boolean mask or indices), in order;
        ``first_row`` is kept (the chunk's, not the picked rows' own)."""
        forces = self.forces[rows] if self.schema.force_points else None  # type: ignore[index]
        flags = None if self.flags is None else self.flags[rows]
        return LogData(
            self.schema,
            self.t[rows],
            self.actuators[rows],
            self.sensors[rows],
            forces,
            self.first_row,
            flags,
        )

    @property
    def reading_flags(self) -> NDArray[np.uint8]:
        """The reader's flags per row (``BAD_CELL``, ``BAD_TIME``; zeros if none), (n,)."""
        return np.zeros(len(self), dtype=np.uint8) if self.flags is None else self.flags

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
        st = self.reading_flags.copy()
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
