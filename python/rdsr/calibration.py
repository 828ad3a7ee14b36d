"""Stretch-sensor calibration: resistance to strain to length change.

The paper's model (Wang, Feliu-Talegon et al., T-RO 2026; docs/method.md section 7),
per sensor piece::

    x      = (R - R0) / R0                   relative resistance change (dimensionless)
    strain = a x^2 + b x + c                 sensor strain (dimensionless)
    dl     = strain * rest_length            sensor length change, m

``R`` and ``R0`` are in ohm; ``rest_length`` is the sensor's length on the
straight (reference) arm, m: for the straight sensor pieces of a robot file it is
``end - start`` within its link.

A :class:`Calibration` is an ordered table of :class:`SensorCalibration` entries,
one per sensor name. Build it from a robot file (:meth:`Calibration.from_model`,
the bundled paper robot gives the paper's 18 coefficient sets), fit it to data
(:meth:`Calibration.fit`, :func:`fit_sensor`), save and load it as TOML
(:meth:`Calibration.to_toml`, :meth:`Calibration.from_toml`), turn raw
resistances into length changes (:meth:`Calibration.apply`) and back
(:meth:`Calibration.inverse`, to simulate raw data).

Only ``numpy`` and the standard library are needed (``tomllib``; ``tomli`` on
Python < 3.11); nothing here calls the Rust core.
"""

from __future__ import annotations

import dataclasses
import math
import os
import sys
import warnings
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from importlib import resources
from typing import Any, Literal, Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rdsr._core import RobotFileError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised only on Python 3.9/3.10
    import tomli as tomllib

__all__ = [
    "Calibration",
    "CalibrationFit",
    "CalibrationWarning",
    "SensorCalibration",
    "SensorFit",
    "fit_sensor",
    "robot_sensor_rest_lengths",
]

#: ``format`` key of a calibration TOML file written by :meth:`Calibration.to_toml`.
TOML_FORMAT = "rdsr-calibration"
#: Version of that format.
TOML_VERSION = 1

PathLike = Union[str, "os.PathLike[str]"]
#: Per-sensor values: one number for all sensors, a sequence in table order, or a mapping by name.
PerSensor = Union[float, Sequence[float], Mapping[str, float], NDArray[np.float64], None]


class CalibrationWarning(UserWarning):
    """A calibration is usable but suspicious (e.g. not monotonic over its fitted range)."""


# ----------------------------------------------------------------- one sensor ----


@dataclass(frozen=True)
class SensorCalibration:
    """The calibration of one sensor piece: ``strain = a x^2 + b x + c``, ``x = (R - R0) / R0``.

    Attributes:
        name: sensor name (as in the robot file).
        a, b, c: coefficients (dimensionless: ``x`` and strain are both dimensionless).
        r0: rest resistance R0, ohm, > 0; ``None`` if unknown (the paper does not
            publish it; :meth:`Calibration.apply` then refuses resistances).
        rest_length: sensor length on the straight arm, m, > 0; ``None`` if unknown.
        x_range: ``(x_min, x_max)`` of the data the coefficients were fitted on; ``None``
            if unknown (e.g. the paper's table).
        r_squared: coefficient of determination of that fit; ``None`` if unknown.
    """

    name: str
    a: float
    b: float
    c: float
    r0: float | None = None
    rest_length: float | None = None
    x_range: tuple[float, float] | None = None
    r_squared: float | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"sensor name: expected a non-empty string, got {self.name!r}")
        for key in ("a", "b", "c"):
            object.__setattr__(self, key, _finite(f"{self.name}.{key}", getattr(self, key)))
        if self.a == 0.0 and self.b == 0.0:
            raise ValueError(f"{self.name}: a = b = 0: strain does not depend on resistance")
        for key in ("r0", "rest_length"):
            value = getattr(self, key)
            if value is not None:
                value = _finite(f"{self.name}.{key}", value)
                if value <= 0.0:
                    unit = "ohm" if key == "r0" else "m"
                    raise ValueError(f"{self.name}.{key}: must be > 0 {unit}, got {value}")
                object.__setattr__(self, key, value)
        if self.x_range is not None:
            try:
                lo, hi = (float(v) for v in self.x_range)
            except (TypeError, ValueError):
                raise ValueError(
                    f"{self.name}.x_range: expected (x_min, x_max), got {self.x_range!r}"
                ) from None
            if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
                raise ValueError(
                    f"{self.name}.x_range: expected finite x_min <= x_max, got {self.x_range!r}"
                )
            object.__setattr__(self, "x_range", (lo, hi))
        if self.r_squared is not None:
            object.__setattr__(self, "r_squared", _finite(f"{self.name}.r_squared", self.r_squared))

    # ------------------------------------------------------------ shape ----

    @property
    def vertex_x(self) -> float | None:
        """``x`` where ``d strain / dx = 0`` (``-b / 2a``); ``None`` when ``a = 0``."""
        return None if self.a == 0.0 else -self.b / (2.0 * self.a)

    @property
    def branch(self) -> Literal[-1, 1]:
        """The monotonic branch :meth:`x_from_strain` inverts on.

        ``+1``: ``x >= vertex_x``; ``-1``: ``x <= vertex_x`` (irrelevant when ``a = 0``).
        It is the branch holding the reference ``x_ref``: ``x = 0`` (rest) when the fitted
        range is unknown or contains 0, else the middle of the fitted range.
        """
        xv = self.vertex_x
        if xv is None:
            return 1
        if self.x_range is None or self.x_range[0] <= 0.0 <= self.x_range[1]:
            x_ref = 0.0
        else:
            x_ref = 0.5 * (self.x_range[0] + self.x_range[1])
        if x_ref == xv and self.x_range is not None:
            x_ref = 0.5 * (self.x_range[0] + self.x_range[1])
        return -1 if x_ref < xv else 1

    @property
    def monotonic_interval(self) -> tuple[float, float]:
        """The ``x`` interval of :attr:`branch` on which the quadratic is monotonic."""
        xv = self.vertex_x
        if xv is None:
            return (-math.inf, math.inf)
        return (xv, math.inf) if self.branch == 1 else (-math.inf, xv)

    @property
    def valid_strain_range(self) -> tuple[float, float]:
        """The strains (dimensionless) this calibration can be inverted for: the image
        of its monotonic :attr:`branch`, cut at ``x > -1`` (a positive resistance).
        A strain outside has no resistance on the branch (e.g. the paper's S11
        bottoms out at -10.7 % strain)."""
        lo_x, hi_x = self.monotonic_interval
        lo_x = max(lo_x, -1.0)
        ends = []
        for x in (lo_x, hi_x):
            if math.isinf(x):
                slope = 2.0 * self.a * x + self.b if self.a != 0.0 else self.b
                ends.append(math.copysign(math.inf, slope if x > 0 else -slope))
            else:
                ends.append(float(self.strain_from_x(x)))
        return (min(ends), max(ends))

    def valid_length_range(self) -> tuple[float, float]:
        """:attr:`valid_strain_range` as sensor length changes, m (needs ``rest_length``).

        Raises:
            ValueError: no rest length (named).
        """
        if self.rest_length is None:
            raise ValueError(f"{self.name}: no rest length: set it to get a length range")
        lo, hi = self.valid_strain_range
        return (lo * self.rest_length, hi * self.rest_length)

    def is_monotonic_on(self, x_min: float, x_max: float) -> bool:
        """Whether ``a x^2 + b x + c`` is strictly monotonic on ``[x_min, x_max]``."""
        xv = self.vertex_x
        return xv is None or not (x_min < xv < x_max)

    # ------------------------------------------------------ evaluation ----

    def strain_from_x(self, x: ArrayLike) -> NDArray[np.float64]:
        """Strain (dimensionless) from ``x = (R - R0) / R0``; NaN stays NaN."""
        x = np.asarray(x, dtype=np.float64)
        return (self.a * x + self.b) * x + self.c

    def x_from_strain(self, strain: ArrayLike) -> NDArray[np.float64]:
        """``x`` giving ``strain`` on the monotonic :attr:`branch`; NaN stays NaN.

        Raises:
            ValueError: a strain beyond the quadratic's extreme value (no real root),
                naming the sensor and the value.
        """
        s = np.asarray(strain, dtype=np.float64)
        a, b = self.a, self.b
        k = self.c - s  # a x^2 + b x + k = 0
        if a == 0.0:
            return -k / b
        disc = b * b - 4.0 * a * k
        bad = disc < 0.0
        if np.any(bad):
            value = float(np.ravel(s)[np.flatnonzero(np.ravel(bad))[0]])
            extreme = self.c - b * b / (4.0 * a)
            side = "above the maximum" if a < 0.0 else "below the minimum"
            raise ValueError(
                f"{self.name}: strain {value!r} is {side} strain {extreme!r} the calibration "
                f"a={a!r}, b={b!r}, c={self.c!r} can give: no resistance produces it"
            )
        root = np.sqrt(disc)
        sigma = float(self.branch) * math.copysign(1.0, a)  # x = (-b + sigma sqrt(disc)) / 2a
        with np.errstate(divide="ignore", invalid="ignore"):
            if sigma * b <= 0.0:  # -b and sigma*root share a sign: no cancellation
                x = (-b + sigma * root) / (2.0 * a)
            else:  # the same root from the product of the roots, without cancellation
                x = 2.0 * k / (-b - sigma * root)
        return np.asarray(x, dtype=np.float64)

    def replace(self, **changes: Any) -> SensorCalibration:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)


# ---------------------------------------------------------------- fitting ----


@dataclass(frozen=True, eq=False)
class SensorFit:
    """The least-squares fit of one sensor (from :func:`fit_sensor`).

    Attributes:
        calibration: the fitted :class:`SensorCalibration` (with ``x_range`` and ``r_squared``).
        kind: ``"strain"`` or ``"length"``: what the fitted values were.
        residuals: measured minus fitted value per sample, in the unit of ``kind``
            (dimensionless strain, or m), shape (n_samples,).
        r_squared: ``1 - SS_res / SS_tot`` (dimensionless; the same for either kind).
        rmse: root-mean-square residual, unit of ``kind``.
        coefficient_std: standard errors of (a, b, c) from ``s^2 (A^T A)^-1`` with
            ``s^2 = SS_res / (n - 3)`` (strain units); NaN for n = 3.
        monotonic: whether the quadratic is monotonic over the fitted ``x`` range.
    """

    calibration: SensorCalibration
    kind: Literal["strain", "length"]
    residuals: NDArray[np.float64]
    r_squared: float
    rmse: float
    coefficient_std: NDArray[np.float64]
    monotonic: bool


def fit_sensor(
    name: str,
    resistance: ArrayLike,
    values: ArrayLike,
    r0: float | None = None,
    kind: Literal["strain", "length"] = "strain",
    rest_length: float | None = None,
) -> SensorFit:
    """Least-squares fit of ``strain = a x^2 + b x + c`` for one sensor.

    Args:
        name: sensor name.
        resistance: measured resistances R, ohm, shape (n_samples,), n_samples >= 3 with
            at least 3 distinct values.
        values: the reference per sample: strain (dimensionless) for ``kind="strain"``,
            length change (m) for ``kind="length"``; shape (n_samples,).
        r0: rest resistance R0, ohm. ``None`` takes the resistance of the sample whose
            value is closest to zero (the first such). R0 is a convention: any R0 gives
            the same resistance-to-strain map, only a, b, c change.
        kind: what ``values`` are.
        rest_length: the sensor's rest length, m; required for ``kind="length"``
            (strain = length change / rest_length), stored in the result otherwise.

    Returns:
        a :class:`SensorFit`. Warns :class:`CalibrationWarning` if the fitted quadratic is
        not monotonic over the fitted ``x`` range.

    Raises:
        ValueError: shapes, non-finite data, non-positive R0 or rest length, fewer than 3
            distinct resistances, constant values (each message names the sensor).
    """
    if kind not in ("strain", "length"):
        raise ValueError(f"{name}: kind must be 'strain' or 'length', got {kind!r}")
    r = _vector(f"{name}: resistance", resistance)
    v = _vector(f"{name}: values", values)
    if r.shape != v.shape:
        raise ValueError(f"{name}: resistance has shape {r.shape} but values have shape {v.shape}")
    for label, arr in (("resistance", r), ("values", v)):
        bad = np.flatnonzero(~np.isfinite(arr))
        if bad.size:
            raise ValueError(
                f"{name}: {label}[{bad[0]}] = {float(arr[bad[0]])!r} is not finite "
                f"(fitting needs complete data)"
            )
    if np.any(r <= 0.0):
        i = int(np.flatnonzero(r <= 0.0)[0])
        raise ValueError(f"{name}: resistance[{i}] = {float(r[i])!r} ohm is not positive")
    if rest_length is not None:
        rest_length = _finite(f"{name}: rest_length", rest_length)
        if rest_length <= 0.0:
            raise ValueError(f"{name}: rest_length must be > 0 m, got {rest_length}")
    if kind == "length":
        if rest_length is None:
            raise ValueError(f"{name}: kind='length' needs rest_length (m)")
        strain = v / rest_length
    else:
        strain = v
    if r0 is None:
        r0 = float(r[int(np.argmin(np.abs(v)))])
    else:
        r0 = _finite(f"{name}: r0", r0)
        if r0 <= 0.0:
            raise ValueError(f"{name}: r0 must be > 0 ohm, got {r0}")
    x = r / r0 - 1.0
    if np.unique(x).size < 3:
        raise ValueError(
            f"{name}: a quadratic fit needs at least 3 distinct resistances, got "
            f"{np.unique(x).size} among {x.size} samples"
        )
    if np.all(strain == strain[0]):
        raise ValueError(f"{name}: all values equal {float(v[0])!r}: nothing to fit")

    design = np.column_stack([x * x, x, np.ones_like(x)])
    scale = np.max(np.abs(design), axis=0)  # column scaling for conditioning
    coef_scaled, *_ = np.linalg.lstsq(design / scale, strain, rcond=None)
    coef = coef_scaled / scale
    fitted = design @ coef
    res_strain = strain - fitted
    ss_res = float(res_strain @ res_strain)
    centred = strain - strain.mean()
    ss_tot = float(centred @ centred)
    r_squared = 1.0 - ss_res / ss_tot
    n = x.size
    if n > 3:
        cov = ss_res / (n - 3) * np.linalg.inv(design.T @ design)
        coef_std = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    else:
        coef_std = np.full(3, np.nan)
    unit_scale = rest_length if kind == "length" else 1.0
    assert unit_scale is not None
    residuals = res_strain * unit_scale
    x_range = (float(x.min()), float(x.max()))
    cal = SensorCalibration(
        name=name,
        a=float(coef[0]),
        b=float(coef[1]),
        c=float(coef[2]),
        r0=r0,
        rest_length=rest_length,
        x_range=x_range,
        r_squared=r_squared,
    )
    monotonic = cal.is_monotonic_on(*x_range)
    if not monotonic:
        _warn_not_monotonic(cal, stacklevel=3)
    return SensorFit(
        calibration=cal,
        kind=kind,
        residuals=residuals,
        r_squared=r_squared,
        rmse=math.sqrt(ss_res / n) * unit_scale,
        coefficient_std=coef_std,
        monotonic=monotonic,
    )


@dataclass(frozen=True, eq=False)
class CalibrationFit:
    """The fit of several sensors (from :meth:`Calibration.fit`).

    Attributes:
        calibration: the fitted table.
        sensor_fits: one :class:`SensorFit` per sensor, in table order.
    """

    calibration: Calibration
    sensor_fits: tuple[SensorFit, ...]

    @property
    def r_squared(self) -> NDArray[np.float64]:
        """R^2 per sensor, shape (n_sensors,)."""
        return np.array([f.r_squared for f in self.sensor_fits])

    @property
    def residuals(self) -> NDArray[np.float64]:
        """Residuals, unit of the fitted kind (strain or m), shape (n_samples, n_sensors)."""
        return np.column_stack([f.residuals for f in self.sensor_fits])

    def __getitem__(self, name: str) -> SensorFit:
        for f in self.sensor_fits:
            if f.calibration.name == name:
                return f
        raise KeyError(f"no sensor {name!r} in this fit; sensors: {self.calibration.sensor_names}")


# ------------------------------------------------------------------ table ----


class Calibration:
    """An ordered table of sensor calibrations, one per sensor name.

    The order is the column order of :meth:`apply` and :meth:`inverse`; use
    :meth:`for_robot` to put a table in a robot's sensor order (and check it).

    Args:
        sensors: the entries; names must be unique.
        robot: name of the robot the table belongs to, if known.
    """

    __slots__ = ("_robot", "_sensors")

    def __init__(self, sensors: Iterable[SensorCalibration], robot: str | None = None) -> None:
        entries = tuple(sensors)
        seen: set[str] = set()
        for entry in entries:
            if not isinstance(entry, SensorCalibration):
                raise TypeError(
                    f"Calibration: expected SensorCalibration entries, got {type(entry).__name__}"
                )
            if entry.name in seen:
                raise ValueError(f"Calibration: sensor {entry.name!r} is listed twice")
            seen.add(entry.name)
        if not entries:
            raise ValueError("Calibration: the table lists no sensor")
        self._sensors = entries
        self._robot = robot

    # ----------------------------------------------------------- access ----

    @property
    def robot(self) -> str | None:
        """Name of the robot the table belongs to, if known."""
        return self._robot

    @property
    def sensors(self) -> tuple[SensorCalibration, ...]:
        """The entries, in table order."""
        return self._sensors

    @property
    def sensor_names(self) -> list[str]:
        """Sensor names, in table order."""
        return [s.name for s in self._sensors]

    @property
    def coefficients(self) -> NDArray[np.float64]:
        """Columns (a, b, c) per sensor, shape (n_sensors, 3)."""
        return np.array([[s.a, s.b, s.c] for s in self._sensors])

    @property
    def r0(self) -> NDArray[np.float64]:
        """Rest resistances R0, ohm, shape (n_sensors,); NaN where unknown."""
        return np.array([np.nan if s.r0 is None else s.r0 for s in self._sensors])

    @property
    def rest_lengths(self) -> NDArray[np.float64]:
        """Sensor rest lengths, m, shape (n_sensors,); NaN where unknown."""
        return np.array([np.nan if s.rest_length is None else s.rest_length for s in self._sensors])

    def __len__(self) -> int:
        return len(self._sensors)

    def __iter__(self) -> Iterator[SensorCalibration]:
        return iter(self._sensors)

    def __contains__(self, name: object) -> bool:
        return any(s.name == name for s in self._sensors)

    def __getitem__(self, name: str) -> SensorCalibration:
        for s in self._sensors:
            if s.name == name:
                return s
        raise KeyError(f"no sensor {name!r} in the calibration table; sensors: {self.sensor_names}")

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Calibration):
            return NotImplemented
        return self._sensors == other._sensors and self._robot == other._robot

    def __hash__(self) -> int:
        return hash((self._sensors, self._robot))

    def __repr__(self) -> str:
        return f"Calibration(robot={self._robot!r}, sensors={self.sensor_names})"

    # --------------------------------------------------------- building ----

    def replace(self, *sensors: SensorCalibration) -> Calibration:
        """A copy with the named entries replaced (same order); unknown names raise ValueError."""
        new = {s.name: s for s in sensors}
        unknown = [n for n in new if n not in self]
        if unknown:
            raise ValueError(
                f"replace: sensors {unknown} are not in the table; sensors: {self.sensor_names}"
            )
        return Calibration((new.get(s.name, s) for s in self._sensors), robot=self._robot)

    def with_r0(self, r0: PerSensor) -> Calibration:
        """A copy with rest resistances R0 (ohm): one value, one per sensor, or by name."""
        values = _per_sensor("r0", r0, self.sensor_names)
        return Calibration(
            (s if v is None else s.replace(r0=v) for s, v in zip(self._sensors, values)),
            robot=self._robot,
        )

    def with_rest_lengths(self, rest_lengths: PerSensor) -> Calibration:
        """A copy with sensor rest lengths (m): one value, one per sensor, or by name."""
        values = _per_sensor("rest_length", rest_lengths, self.sensor_names)
        return Calibration(
            (s if v is None else s.replace(rest_length=v) for s, v in zip(self._sensors, values)),
            robot=self._robot,
        )

    def for_robot(self, robot: Any) -> Calibration:
        """This table in ``robot``'s sensor order, checked against it.

        Args:
            robot: an :class:`rdsr.Model` (or anything with ``sensor_names``), a path to a
                robot file, or a sequence of sensor names.

        Raises:
            ValueError: the table lists sensors the robot does not have, or misses some of
                the robot's sensors (both listed), or the table's robot name differs.
        """
        name, names = _robot_sensor_names(robot)
        if name is not None and self._robot is not None and name != self._robot:
            raise ValueError(f"calibration table is for robot {self._robot!r}, not {name!r}")
        extra = [n for n in self.sensor_names if n not in names]
        missing = [n for n in names if n not in self]
        if extra or missing:
            parts = []
            if extra:
                parts.append(f"lists sensors the robot does not have: {extra}")
            if missing:
                parts.append(f"has no entry for the robot's sensors {missing}")
            raise ValueError(
                f"calibration table {' and '.join(parts)} (robot {name or '?'} sensors: {names})"
            )
        return Calibration((self[n] for n in names), robot=self._robot or name)

    @classmethod
    def fit(
        cls,
        resistance: ArrayLike,
        values: ArrayLike,
        sensors: Sequence[str] | Any,
        r0: PerSensor = None,
        kind: Literal["strain", "length"] = "strain",
        rest_length: PerSensor = None,
        robot: str | None = None,
    ) -> CalibrationFit:
        """Least-squares fit of every sensor (see :func:`fit_sensor`).

        Args:
            resistance: ohm, shape (n_samples, n_sensors) (or (n_samples,) for one sensor).
            values: strain or length change (m), the same shape.
            sensors: sensor names in column order, or a model (its ``sensor_names``).
            r0: rest resistances, ohm: ``None`` (per sensor, the resistance at the value
                closest to 0), one value, one per sensor, or a mapping by name.
            kind: ``"strain"`` or ``"length"`` (then ``rest_length`` is required).
            rest_length: sensor rest lengths, m (same forms as ``r0``).
            robot: robot name stored in the table (default: ``sensors.name`` for a model).
        """
        if robot is None and hasattr(sensors, "sensor_names"):
            robot = getattr(sensors, "name", None)
        names = list(sensors.sensor_names) if hasattr(sensors, "sensor_names") else list(sensors)
        r = np.asarray(resistance, dtype=np.float64)
        v = np.asarray(values, dtype=np.float64)
        if r.ndim == 1 and len(names) == 1:
            r, v = r[:, None], v.reshape(-1, 1) if v.ndim == 1 else v
        if r.ndim != 2 or r.shape[1] != len(names):
            raise ValueError(
                f"fit: resistance: expected shape (n_samples, {len(names)}), got {r.shape}"
            )
        if v.shape != r.shape:
            raise ValueError(f"fit: values: expected shape {r.shape}, got {v.shape}")
        r0s = _per_sensor("r0", r0, names)
        rests = _per_sensor("rest_length", rest_length, names)
        fits = tuple(
            fit_sensor(n, r[:, j], v[:, j], r0=r0s[j], kind=kind, rest_length=rests[j])
            for j, n in enumerate(names)
        )
        return CalibrationFit(cls((f.calibration for f in fits), robot=robot), fits)

    @classmethod
    def from_model(
        cls,
        model_or_robot_file: Any,
        r0: PerSensor = None,
        rest_lengths: PerSensor = None,
    ) -> Calibration:
        """The calibration table of a robot file (its sensors' ``calibration = {a, b, c}``).

        For the bundled paper robot (``rdsr.Model.paper()``) this is the paper's table of
        18 coefficient sets (docs/method.md section 7), with rest lengths from the sensor
        pieces' ``end - start`` (m) and no R0 (unpublished: pass ``r0`` to apply it to
        resistances).

        Args:
            model_or_robot_file: a path to a robot file, or an :class:`rdsr.Model` built from
                a bundled robot file (the core does not expose calibrations, so a model is
                matched to the bundled file of its name and checked by its sensor names).
            r0: rest resistances, ohm (one value, one per sensor, or by name); default: the
                robot file's ``calibration.r0`` where given, else unknown.
            rest_lengths: override of the rest lengths, m (same forms).

        Raises:
            ValueError: a sensor without ``calibration``, a model that matches no bundled
                robot file, or invalid values (naming the sensor).
        """
        info = _RobotText.load(model_or_robot_file)
        missing = [s.name for s in info.sensors if s.calibration is None]
        if missing:
            raise ValueError(
                f"robot {info.name!r} ({info.source}): sensors {missing} have no "
                "`calibration = { a, b, c }`"
            )
        entries = []
        for s in info.sensors:
            a, b, c, file_r0 = s.calibration  # type: ignore[misc]
            entries.append(
                SensorCalibration(s.name, a, b, c, r0=file_r0, rest_length=s.rest_length)
            )
        table = cls(entries, robot=info.name)
        if r0 is not None:
            table = table.with_r0(r0)
        if rest_lengths is not None:
            table = table.with_rest_lengths(rest_lengths)
        return table

    # -------------------------------------------------------------- TOML ----

    def to_toml(self, path: PathLike) -> None:
        """Writes the table as TOML (format ``rdsr-calibration`` version 1); exact floats.

        Atomic: written to a temporary file beside ``path``, renamed onto it when complete.
        """
        lines = [
            "# rdsr sensor calibration table (rdsr.calibration), format version 1.",
            "# strain = a x^2 + b x + c with x = (R - R0) / R0 (R, R0 in ohm);",
            "# length change (m) = strain * rest_length (m). Missing r0/rest_length = unknown.",
            f'format = "{TOML_FORMAT}"',
            f"version = {TOML_VERSION}",
        ]
        if self._robot is not None:
            lines.append(f"robot = {_toml_str(self._robot)}")
        for s in self._sensors:
            lines += ["", "[[sensors]]", f"name = {_toml_str(s.name)}"]
            lines += [f"a = {_toml_float(s.a)}", f"b = {_toml_float(s.b)}"]
            lines.append(f"c = {_toml_float(s.c)}")
            if s.r0 is not None:
                lines.append(f"r0 = {_toml_float(s.r0)}  # ohm")
            if s.rest_length is not None:
                lines.append(f"rest_length = {_toml_float(s.rest_length)}  # m")
            if s.x_range is not None:
                lo, hi = s.x_range
                lines.append(f"x_range = [{_toml_float(lo)}, {_toml_float(hi)}]  # fitted x")
            if s.r_squared is not None:
                lines.append(f"r_squared = {_toml_float(s.r_squared)}")
        from rdsr._atomic import atomic_write

        with atomic_write(path, "w", encoding="utf-8", newline="\n") as f:
            f.write("\n".join(lines) + "\n")

    @classmethod
    def from_toml(cls, path: PathLike, robot: Any = None) -> Calibration:
        """Reads a table written by :meth:`to_toml` (or by hand in that format).

        Args:
            path: the TOML file.
            robot: optional model / robot file / sensor names to check the table against
                and order it by (see :meth:`for_robot`).

        Raises:
            ValueError: malformed file (naming the key and sensor), unknown keys, non-positive
                R0, or a table that does not fit ``robot``. Warns :class:`CalibrationWarning`
                for entries not monotonic over their ``x_range``.
        """
        where = os.fspath(path)
        try:
            with open(where, "rb") as f:
                doc = tomllib.load(f)
        except tomllib.TOMLDecodeError as e:
            raise ValueError(f"{where}: not valid TOML: {e}") from None
        except UnicodeDecodeError as e:
            raise ValueError(f"{where}: not UTF-8 text: {e}") from None
        known = {"format", "version", "robot", "sensors"}
        unknown = sorted(set(doc) - known)
        if unknown:
            raise ValueError(f"{where}: unknown top-level keys {unknown}; expected {sorted(known)}")
        if doc.get("format", TOML_FORMAT) != TOML_FORMAT:
            raise ValueError(f"{where}: format = {doc['format']!r}, expected {TOML_FORMAT!r}")
        if doc.get("version", TOML_VERSION) != TOML_VERSION:
            raise ValueError(f"{where}: version = {doc['version']!r}, expected {TOML_VERSION}")
        robot_name = doc.get("robot")
        if robot_name is not None and not isinstance(robot_name, str):
            raise ValueError(f"{where}: robot: expected a string, got {robot_name!r}")
        raw = doc.get("sensors")
        if not isinstance(raw, list) or not raw:
            raise ValueError(f"{where}: expected a non-empty [[sensors]] array of tables")
        keys = {"name", "a", "b", "c", "r0", "rest_length", "x_range", "r_squared"}
        entries = []
        for i, item in enumerate(raw):
            label = f"{where}: sensors[{i}]"
            if not isinstance(item, dict):
                raise ValueError(f"{label}: expected a table, got {item!r}")
            name = item.get("name")
            if isinstance(name, str):
                label = f"{label} ({name})"
            bad = sorted(set(item) - keys)
            if bad:
                raise ValueError(f"{label}: unknown keys {bad}; expected {sorted(keys)}")
            for key in ("name", "a", "b", "c"):
                if key not in item:
                    raise ValueError(f"{label}: missing key {key!r}")
            for key in ("a", "b", "c", "r0", "rest_length", "r_squared"):
                value = item.get(key)
                if value is not None and (
                    isinstance(value, bool) or not isinstance(value, (int, float))
                ):
                    raise ValueError(f"{label}.{key}: expected a number, got {value!r}")
            try:
                entry = SensorCalibration(
                    name=item["name"],
                    a=item["a"],
                    b=item["b"],
                    c=item["c"],
                    r0=item.get("r0"),
                    rest_length=item.get("rest_length"),
                    x_range=None if item.get("x_range") is None else tuple(item["x_range"]),
                    r_squared=item.get("r_squared"),
                )
            except (TypeError, ValueError) as e:
                raise ValueError(f"{label}: {e}") from None
            if entry.x_range is not None and not entry.is_monotonic_on(*entry.x_range):
                _warn_not_monotonic(entry, stacklevel=2)
            entries.append(entry)
        try:
            table = cls(entries, robot=robot_name)
        except ValueError as e:
            raise ValueError(f"{where}: {e}") from None
        return table if robot is None else table.for_robot(robot)

    # -------------------------------------------------------- evaluation ----

    def x(self, resistances: ArrayLike) -> NDArray[np.float64]:
        """``x = (R - R0) / R0`` per sensor from resistances (ohm), same shape.

        Raises:
            ValueError: wrong shape, or a sensor without R0 (named).
        """
        r = self._columns("resistances", resistances)
        no_r0 = [s.name for s in self._sensors if s.r0 is None]
        if no_r0:
            raise ValueError(
                f"sensors {no_r0} have no rest resistance R0: set it with with_r0(...) or "
                "Calibration.from_model(..., r0=...)"
            )
        return r / self.r0 - 1.0

    def strain(self, resistances: ArrayLike) -> NDArray[np.float64]:
        """Strain (dimensionless) from resistances (ohm); shape (n_sensors,) or (n, n_sensors)."""
        x = self.x(resistances)
        coef = self.coefficients
        return (coef[:, 0] * x + coef[:, 1]) * x + coef[:, 2]

    def apply(self, resistances: ArrayLike) -> NDArray[np.float64]:
        """Sensor length changes, m, from resistances (ohm), vectorised.

        Args:
            resistances: ohm, shape (n_samples, n_sensors) or (n_sensors,), columns in table
                order. NaN stays NaN (a missing reading).

        Returns:
            length changes, m, the same shape.

        Raises:
            ValueError: wrong shape, or a sensor without R0 or rest length (named).
        """
        strain = self.strain(resistances)
        return strain * self._rest_lengths_checked()

    def strain_from_length_changes(self, length_changes: ArrayLike) -> NDArray[np.float64]:
        """Strain (dimensionless) from length changes (m): ``dl / rest_length``."""
        dl = self._columns("length_changes", length_changes)
        return dl / self._rest_lengths_checked()

    def inverse(self, length_changes: ArrayLike) -> NDArray[np.float64]:
        """Resistances (ohm) that give these length changes (m): to simulate raw data.

        Per sensor the root on its monotonic :attr:`SensorCalibration.branch` (the branch
        of x = 0, or of the fitted range) is taken; NaN stays NaN.

        Args:
            length_changes: m, shape (n_samples, n_sensors) or (n_sensors,), table order.

        Raises:
            ValueError: wrong shape; a sensor without R0 or rest length; a length change no
                resistance gives (beyond the quadratic's extreme) or one that needs R <= 0;
                each naming the sensor and the value.
        """
        strain = self.strain_from_length_changes(length_changes)
        no_r0 = [s.name for s in self._sensors if s.r0 is None]
        if no_r0:
            raise ValueError(f"sensors {no_r0} have no rest resistance R0: set it with with_r0")
        dl_all = np.asarray(length_changes, dtype=np.float64)
        out = np.empty_like(strain)
        for j, s in enumerate(self._sensors):
            col = strain[..., j]
            dl = np.ravel(dl_all[..., j])
            if s.a != 0.0:
                extreme = s.c - s.b * s.b / (4.0 * s.a)  # the strain at the vertex
                beyond = np.ravel(col > extreme if s.a < 0.0 else col < extreme)
                if np.any(beyond):
                    i = int(np.flatnonzero(beyond)[0])
                    limit = extreme * float(s.rest_length)  # type: ignore[arg-type]
                    side = "above the largest" if s.a < 0.0 else "below the smallest"
                    raise ValueError(
                        f"{s.name}: length change {float(dl[i])!r} m is {side} length change "
                        f"{limit!r} m the calibration can give (strain {float(np.ravel(col)[i])!r}"
                        f" vs extreme {extreme!r}): no resistance produces it"
                    )
            x = s.x_from_strain(col)
            assert s.r0 is not None
            r = s.r0 * (1.0 + x)
            bad = np.flatnonzero(np.ravel(r <= 0.0))
            if bad.size:
                raise ValueError(
                    f"{s.name}: length change {float(dl[bad[0]])!r} m needs "
                    f"x = {float(np.ravel(x)[bad[0]])!r} <= -1, i.e. a non-positive resistance"
                )
            out[..., j] = r
        return out

    # ------------------------------------------------------- validity ----

    def valid_length_ranges(self, margin: float = 0.0) -> NDArray[np.float64]:
        """Per sensor the length changes (m) its calibration can be inverted for,
        shape (n_sensors, 2): ``[lower, upper]`` (:meth:`SensorCalibration.valid_length_range`),
        each end moved inwards by ``margin`` (m, >= 0). Pass ``(r[:, 0], r[:, 1])`` as a
        planner's ``sensor_limits`` to keep every sensor inside its range (a margin
        of 1e-7 m keeps the planner's linearised steps clear of the ends)."""
        if not (math.isfinite(margin) and margin >= 0.0):
            raise ValueError(f"margin: expected a finite number >= 0 m, got {margin!r}")
        self._rest_lengths_checked()
        r = np.array([s.valid_length_range() for s in self._sensors], dtype=np.float64)
        return r + np.array([margin, -margin])

    def out_of_range(self, length_changes: ArrayLike) -> NDArray[np.bool_]:
        """Where sensor length changes (m, shape (n_sensors,) or (n, n_sensors)) lie
        outside their calibration's valid range (NaN is not flagged)."""
        dl = self._columns("length_changes", length_changes)
        r = self.valid_length_ranges()
        with np.errstate(invalid="ignore"):
            return np.asarray((dl < r[:, 0]) | (dl > r[:, 1]), dtype=bool)

    def out_of_range_report(self, length_changes: ArrayLike) -> dict[str, list[int]]:
        """The out-of-range readings by sensor name: ``{name: [row indices]}`` (only
        sensors with at least one; a single row is row 0)."""
        mask = np.atleast_2d(self.out_of_range(length_changes))
        return {
            s.name: np.flatnonzero(mask[:, j]).tolist()
            for j, s in enumerate(self._sensors)
            if np.any(mask[:, j])
        }

    def check_length_changes(self, length_changes: ArrayLike) -> None:
        """Refuses length changes outside their sensors' valid ranges.

        Raises:
            ValueError: naming every sensor out of range, its first offending value
                and its valid range, m.
        """
        dl = np.atleast_2d(self._columns("length_changes", length_changes))
        mask = np.atleast_2d(self.out_of_range(dl))
        if not np.any(mask):
            return
        r = self.valid_length_ranges()
        parts = []
        for j, s in enumerate(self._sensors):
            rows = np.flatnonzero(mask[:, j])
            if rows.size:
                parts.append(
                    f"{s.name} ({rows.size} reading(s), first {float(dl[rows[0], j]):.4e} m in row "
                    f"{int(rows[0])}; valid [{r[j, 0]:.4e}, {r[j, 1]:.4e}] m)"
                )
        raise ValueError(
            "length changes outside the calibration's valid range: " + "; ".join(parts)
        )

    # ----------------------------------------------------------- helpers ----

    def _columns(self, label: str, values: ArrayLike) -> NDArray[np.float64]:
        try:
            arr = np.asarray(values, dtype=np.float64)
        except (TypeError, ValueError) as e:
            raise ValueError(f"{label}: expected an array of floats: {e}") from None
        n = len(self._sensors)
        if arr.ndim not in (1, 2) or arr.shape[-1] != n:
            raise ValueError(
                f"{label}: expected shape (n_samples, {n}) or ({n},) (columns "
                f"{self.sensor_names[0]}..{self.sensor_names[-1]}), got {arr.shape}"
            )
        return arr

    def _rest_lengths_checked(self) -> NDArray[np.float64]:
        missing = [s.name for s in self._sensors if s.rest_length is None]
        if missing:
            raise ValueError(
                f"sensors {missing} have no rest length: set it with with_rest_lengths(...)"
            )
        return self.rest_lengths


# ----------------------------------------------------- robot files (TOML) ----


@dataclass(frozen=True)
class _SensorText:
    name: str
    rest_length: float  # m
    calibration: tuple[float, float, float, float | None] | None  # a, b, c, r0


@dataclass(frozen=True)
class _RobotText:
    """What the Python side reads from a robot file's text (no core needed)."""

    source: str
    name: str
    actuator_names: tuple[str, ...]
    actuator_nominal_lengths: tuple[float, ...]
    sensors: tuple[_SensorText, ...]

    @property
    def sensor_names(self) -> list[str]:
        return [s.name for s in self.sensors]

    @classmethod
    def parse(cls, text: str, source: str) -> _RobotText:
        try:
            doc = tomllib.loads(text)
        except tomllib.TOMLDecodeError as e:
            raise ValueError(f"{source}: not valid TOML: {e}") from None
        name = doc.get("name", "")
        actuators = []
        nominal = []
        for i, act in enumerate(doc.get("actuators", [])):
            try:
                actuators.append(str(act["name"]))
                start = float(act.get("start", 0.0))
                nominal.append(float(act.get("nominal_length", float(act["end"]) - start)))
            except (KeyError, TypeError, ValueError) as e:
                raise ValueError(f"{source}: actuators[{i}]: {e!r}") from None
        sensors = []
        for i, sen in enumerate(doc.get("sensors", [])):
            try:
                sname = str(sen["name"])
                rest = float(sen["end"]) - float(sen["start"])
                cal = sen.get("calibration")
                cal_t = None
                if cal is not None:
                    r0 = cal.get("r0")
                    cal_t = (
                        float(cal["a"]),
                        float(cal["b"]),
                        float(cal["c"]),
                        None if r0 is None else float(r0),
                    )
            except (KeyError, TypeError, ValueError, AttributeError) as e:
                raise ValueError(f"{source}: sensors[{i}]: {e!r}") from None
            if not rest > 0.0:
                raise ValueError(
                    f"{source}: sensors[{i}] ({sname}): end - start = {rest!r} m is not positive"
                )
            sensors.append(_SensorText(sname, rest, cal_t))
        return cls(source, str(name), tuple(actuators), tuple(nominal), tuple(sensors))

    @classmethod
    def load(cls, robot: Any) -> _RobotText:
        """From a path, or from a model matched to the bundled robot file of its name."""
        if isinstance(robot, (str, os.PathLike)):
            path = os.fspath(robot)
            with open(path, "rb") as f:
                raw = f.read()
            try:
                text = raw.decode("utf-8")
            except UnicodeDecodeError as e:
                line = raw[: e.start].count(b"\n") + 1
                err = RobotFileError(
                    f"robot file: <file>: {path}: not UTF-8 text: invalid byte "
                    f"0x{raw[e.start]:02x} at byte offset {e.start} (line {line})"
                )
                err.key = "<file>"
                err.line = line
                raise err from None
            return cls.parse(text, path)
        name = getattr(robot, "name", None)
        if isinstance(name, str) and hasattr(robot, "sensor_names"):
            bundled = resources.files("rdsr").joinpath("robots", f"{name}.toml")
            if bundled.is_file():
                info = cls.parse(bundled.read_text(encoding="utf-8"), f"robots/{name}.toml")
                if (
                    info.sensor_names == list(robot.sensor_names)
                    and list(info.actuator_names) == list(robot.actuator_names)
                    and info.name == name
                ):
                    return info
            raise ValueError(
                f"model {name!r} matches no bundled robot file with its sensor and actuator "
                "names; pass the robot file's path instead"
            )
        raise TypeError(f"expected an rdsr.Model or a robot file path, got {type(robot).__name__}")


def robot_sensor_rest_lengths(model_or_robot_file: Any) -> dict[str, float]:
    """Sensor rest lengths (m, ``end - start`` of each straight piece) by sensor name.

    Args:
        model_or_robot_file: a robot file path, or a model built from a bundled robot file.
    """
    info = _RobotText.load(model_or_robot_file)
    return {s.name: s.rest_length for s in info.sensors}


def _robot_sensor_names(robot: Any) -> tuple[str | None, list[str]]:
    if isinstance(robot, (str, os.PathLike)):
        info = _RobotText.load(robot)
        return info.name, info.sensor_names
    if hasattr(robot, "sensor_names"):
        return getattr(robot, "name", None), list(robot.sensor_names)
    return None, [str(n) for n in robot]


# ------------------------------------------------------------- utilities ----


def _finite(label: str, value: Any) -> float:
    if isinstance(value, bool):
        raise ValueError(f"{label}: expected a number, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{label}: expected a number, got {value!r}") from None
    if not math.isfinite(v):
        raise ValueError(f"{label}: must be finite, got {v!r}")
    return v


def _vector(label: str, values: ArrayLike) -> NDArray[np.float64]:
    try:
        arr = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{label}: expected an array of floats: {e}") from None
    if arr.ndim != 1:
        raise ValueError(f"{label}: expected shape (n_samples,), got {arr.shape}")
    return arr


def _per_sensor(label: str, value: PerSensor, names: Sequence[str]) -> list[float | None]:
    """One value per sensor (None = not given) from a scalar, sequence or mapping."""
    if value is None:
        return [None] * len(names)
    if isinstance(value, Mapping):
        unknown = [k for k in value if k not in names]
        if unknown:
            raise ValueError(f"{label}: sensors {unknown} are not in the table {list(names)}")
        return [None if value.get(n) is None else float(value[n]) for n in names]
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim == 0:
        return [float(arr)] * len(names)
    if arr.shape != (len(names),):
        raise ValueError(f"{label}: expected one value or shape ({len(names)},), got {arr.shape}")
    return [float(v) for v in arr]


def _warn_not_monotonic(cal: SensorCalibration, stacklevel: int) -> None:
    assert cal.x_range is not None and cal.vertex_x is not None
    lo, hi = cal.x_range
    side = ">=" if cal.branch == 1 else "<="
    warnings.warn(
        f"{cal.name}: strain = {cal.a:.6g} x^2 + {cal.b:.6g} x + {cal.c:.6g} is not monotonic "
        f"over the fitted range x in [{lo:.6g}, {hi:.6g}]: its extremum is at "
        f"x = {cal.vertex_x:.6g}, so two resistances give the same strain there; "
        f"inverse() uses the branch x {side} {cal.vertex_x:.6g}",
        CalibrationWarning,
        stacklevel=stacklevel + 1,
    )


def _toml_float(v: float) -> str:
    """``repr``: the shortest exact round trip, and valid TOML for a finite float."""
    return repr(float(v))


def _toml_str(s: str) -> str:
    """A TOML basic string (quote, backslash and control characters escaped)."""
    out = []
    for ch in s:
        if ch in ('"', "\\"):
            out.append("\\" + ch)
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04X}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'
