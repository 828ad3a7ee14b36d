"""The public :class:`Model` and :class:`PointForce` over the Rust core.

A thin layer: it resolves ``"tip"`` to an arc length, turns :class:`PointForce`
objects into the ``(at_m, force, moment)`` tuples ``rdsr._core`` takes, and
forwards everything else. Shapes and finiteness are checked again in the core,
which raises ``ValueError`` naming the argument and the expected shape.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from importlib import resources
from typing import Literal, Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rdsr import _core

#: File name of the bundled robot of the paper (Wang, Feliu-Talegon et al., T-RO 2026).
PAPER_ROBOT = "rdsr_2module.toml"

ArcLength = Union[float, Literal["tip"]]


def _vector3(name: str, value: ArrayLike) -> NDArray[np.float64]:
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{name}: expected an array of floats of shape (3,): {e}") from None
    if arr.shape != (3,):
        raise ValueError(f"{name}: expected shape (3,), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: entries must be finite, got {arr.tolist()}")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False, init=False)
class PointForce:
    """A point load on the backbone.

    Attributes:
        at: arc length of the load point from the base, m, or ``"tip"``.
        force: force, N, global frame, shape (3,).
        moment: moment, N m, global frame, shape (3,); ``None`` means zero.
    """

    at: ArcLength
    force: NDArray[np.float64]
    moment: NDArray[np.float64]

    def __init__(self, at: ArcLength, force: ArrayLike, moment: ArrayLike | None = None) -> None:
        if isinstance(at, str):
            if at != "tip":
                raise ValueError(f"PointForce.at: expected an arc length in m or 'tip', got {at!r}")
        else:
            try:
                at = float(at)
            except (TypeError, ValueError):
                raise ValueError(
                    f"PointForce.at: expected an arc length in m or 'tip', got {at!r}"
                ) from None
            if not math.isfinite(at):
                raise ValueError(f"PointForce.at: must be a finite arc length in m, got {at}")
        object.__setattr__(self, "at", at)
        object.__setattr__(self, "force", _vector3("PointForce.force", force))
        object.__setattr__(
            self, "moment", _vector3("PointForce.moment", np.zeros(3) if moment is None else moment)
        )

    def arc_length(self, model: Model) -> float:
        """Arc length of the load point on ``model``, m."""
        return model.length if self.at == "tip" else float(self.at)

    def __repr__(self) -> str:
        return (
            f"PointForce(at={self.at!r}, force={self.force.tolist()}, "
            f"moment={self.moment.tolist()})"
        )


class Model:
    """A continuum-robot model built from a robot file (TOML).

    Immutable and safe to share between threads; a solve releases the GIL.
    Build one with :meth:`paper`, :meth:`from_toml` or :meth:`from_toml_str`.
    """

    __slots__ = ("_core",)

    def __init__(self, core: _core.Model) -> None:
        if not isinstance(core, _core.Model):
            raise TypeError(
                "Model(...) wraps an rdsr._core.Model; use Model.paper(), "
                "Model.from_toml(path) or Model.from_toml_str(text)"
            )
        self._core = core

    # ------------------------------------------------------------ loading ----

    @classmethod
    def paper(cls) -> Model:
        """The two-module rod-driven arm of the paper (bundled ``robots/rdsr_2module.toml``).

        Its unpublished parameters (rod angles, sensor placement, density) are
        assumptions stated in the file.
        """
        text = resources.files("rdsr").joinpath("robots", PAPER_ROBOT).read_text(encoding="utf-8")
        return cls(_core.Model.from_toml_str(text))

    @classmethod
    def from_toml(cls, path: str | os.PathLike[str]) -> Model:
        """Reads a robot file. Raises :class:`rdsr.RobotFileError` if it is invalid."""
        return cls(_core.Model.from_toml(os.fspath(path)))

    @classmethod
    def from_toml_str(cls, text: str) -> Model:
        """Parses a robot file given as text. Raises :class:`rdsr.RobotFileError`."""
        return cls(_core.Model.from_toml_str(text))

    # --------------------------------------------------------- properties ----

    @property
    def name(self) -> str:
        """Robot name."""
        return self._core.name

    @property
    def n_dof(self) -> int:
        """Number of generalised (strain) coordinates."""
        return self._core.n_dof

    @property
    def n_actuators(self) -> int:
        """Number of actuators."""
        return len(self._core.actuator_names)

    @property
    def actuator_names(self) -> list[str]:
        """Actuator names, in model order."""
        return self._core.actuator_names

    @property
    def sensor_names(self) -> list[str]:
        """Sensor names, in model order."""
        return self._core.sensor_names

    @property
    def actuator_controls(self) -> list[str]:
        """Per actuator ``"length"`` (actuation in m) or ``"force"`` (actuation in N)."""
        return self._core.actuator_controls

    @property
    def actuator_nominal_lengths(self) -> NDArray[np.float64]:
        """Absolute actuator readings of the straight arm, m, shape (n_actuators,)."""
        return self._core.actuator_nominal_lengths

    @property
    def length(self) -> float:
        """Backbone arc length, m."""
        return self._core.length

    @property
    def gravity(self) -> NDArray[np.float64]:
        """Gravity of the robot file, m/s^2, global frame, shape (3,)."""
        return self._core.gravity

    # ---------------------------------------------------------- algorithms ----

    def actuation_from_rod_lengths(self, lengths: ArrayLike) -> NDArray[np.float64]:
        """Absolute rod readings (m, shape (n_actuators,)) to length changes (m)."""
        return self._core.actuation_from_rod_lengths(lengths)

    def solve(
        self,
        actuation: ArrayLike,
        loads: Iterable[PointForce] = (),
        gravity: ArrayLike | None = None,
        start: _core.StaticSolution | None = None,
        *,
        max_iterations: int | None = None,
        max_time_s: float | None = None,
    ) -> _core.StaticSolution:
        """Forward statics: the equilibrium shape, actuator forces and sensor lengths.

        Args:
            actuation: shape (n_actuators,): per actuator its length change, m
                (``"length"`` control), or its tension, N (``"force"`` control).
            loads: point loads, :class:`PointForce` (global frame).
            gravity: m/s^2, global frame, shape (3,); ``None`` uses the robot file's.
            start: a previous solution of this model to warm-start from.
            max_iterations: Newton iterations per attempt (core default 60).
            max_time_s: wall-time cap of the solve, s (core default 2).

        Raises:
            ValueError: a malformed argument (the message names it and the expected shape).
            rdsr.ConvergenceError: the solver did not converge (carries ``reason``,
                ``iterations``, ``residual_norm``, ``q``, ``u``).
        """
        prepared: list[tuple[float, NDArray[np.float64], NDArray[np.float64]]] = []
        for i, load in enumerate(_as_sequence(loads)):
            if not isinstance(load, PointForce):
                raise TypeError(f"loads[{i}]: expected rdsr.PointForce, got {type(load).__name__}")
            prepared.append((load.arc_length(self), load.force, load.moment))
        return self._core.solve(
            actuation,
            prepared,
            gravity=gravity,
            start=start,
            max_iterations=max_iterations,
            max_time_s=max_time_s,
        )

    def __repr__(self) -> str:
        return repr(self._core)


def _as_sequence(loads: Iterable[PointForce]) -> Sequence[PointForce]:
    if isinstance(loads, PointForce):
        return (loads,)
    return loads if isinstance(loads, Sequence) else tuple(loads)
