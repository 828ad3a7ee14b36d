"""A log's layout: its columns, kinds and units, and the errors and row flags of reading it."""

from __future__ import annotations

import enum
import os
import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal, Union

from rdsr.calibration import _RobotText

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
    """Per-row flags of :attr:`LogData.status`.

    ``ACTUATOR_NAN``, ``SENSOR_NAN``, ``FORCE_NAN``: a column of that group holds NaN (a
    missing reading). A lenient reader (``bad_cells="nan"``) adds ``BAD_CELL`` (a cell
    that was not a finite number, or not UTF-8, was read as NaN) and ``BAD_TIME`` (the
    row has no usable time: missing, not a number, not finite, a duplicate or earlier
    than the row before it, a comment line or a quoted line in the data); the reason of
    each is in :attr:`LogReader.bad_cells`.
    """

    COMPLETE = 0
    ACTUATOR_NAN = 1
    SENSOR_NAN = 2
    FORCE_NAN = 4
    BAD_CELL = 8
    BAD_TIME = 16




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
