"""Type stub of the private extension module ``rdsr._core`` (Rust, crates/gvs-py).

Use the public ``rdsr`` package. Units are SI (m, N, N m, m/s^2, s); frames
are global unless a name or doc says otherwise.
"""

from collections.abc import Sequence
from os import PathLike
from typing import Literal, final

import numpy as np
from numpy.typing import ArrayLike, NDArray

__version__: str

class RobotFileError(ValueError):
    """The robot file is invalid; the message names the key path, value and line."""

    key: str
    """Key path, e.g. ``links[0].length``."""
    line: int | None
    """Line in the TOML text, where known."""

class ConvergenceError(RuntimeError):
    """The solver did not converge; carries its diagnostics."""

    reason: str
    iterations: int
    residual_norm: float
    elapsed_s: float
    q: NDArray[np.float64]
    """Last iterate of the generalised coordinates, shape (n_dof,)."""
    u: NDArray[np.float64]
    """Last iterate of the actuator forces, N, shape (n_actuators,)."""

@final
class StaticSolution:
    """The converged result of a forward solve."""

    @property
    def q(self) -> NDArray[np.float64]:
        """Generalised coordinates, shape (n_dof,)."""
    @property
    def u(self) -> NDArray[np.float64]:
        """Actuator forces, N, tension positive, shape (n_actuators,)."""
    @property
    def actuator_lengths(self) -> NDArray[np.float64]:
        """Actuator length changes, m, shape (n_actuators,)."""
    @property
    def sensor_lengths(self) -> NDArray[np.float64]:
        """Sensor length changes, m, shape (n_sensors,)."""
    @property
    def gravity(self) -> NDArray[np.float64]:
        """Gravity used, m/s^2, global frame, shape (3,)."""
    @property
    def converged(self) -> Literal[True]:
        """Always True (a failed solve raises ConvergenceError)."""
    @property
    def iterations(self) -> int:
        """Newton/LM iterations over all attempts and continuation steps."""
    @property
    def residual_norm(self) -> float:
        """Final scaled residual norm."""
    @property
    def continuation_steps(self) -> int:
        """Load-continuation steps (0 when the direct solve converged)."""
    @property
    def solve_time_s(self) -> float:
        """Wall time of the solve inside gvs-core, s."""
    @property
    def model_name(self) -> str:
        """Name of the model the solution belongs to."""
    def positions(self, X: ArrayLike) -> NDArray[np.float64]:
        """Backbone positions, m, global, at arc lengths ``X`` (m, shape (k,)); shape (k, 3)."""
    def frames(self, X: ArrayLike) -> NDArray[np.float64]:
        """Homogeneous frames, global, at arc lengths ``X`` (m, shape (k,)); shape (k, 4, 4)."""
    def jacobian(self, x: float) -> NDArray[np.float64]:
        """Body-frame Jacobian [angular; linear] at arc length ``x`` (m); shape (6, n_dof)."""
    def tip_position(self) -> NDArray[np.float64]:
        """Tip position, m, global; shape (3,)."""

@final
class Model:
    """A robot model built from a robot file (TOML)."""

    @staticmethod
    def from_toml_str(text: str) -> Model: ...
    @staticmethod
    def from_toml(path: str | PathLike[str]) -> Model: ...
    @property
    def name(self) -> str: ...
    @property
    def n_dof(self) -> int: ...
    @property
    def actuator_names(self) -> list[str]: ...
    @property
    def sensor_names(self) -> list[str]: ...
    @property
    def actuator_controls(self) -> list[str]:
        """Per actuator ``"length"`` or ``"force"``."""
    @property
    def actuator_nominal_lengths(self) -> NDArray[np.float64]:
        """Straight-arm absolute actuator readings, m, shape (n_actuators,)."""
    @property
    def length(self) -> float:
        """Backbone arc length, m."""
    @property
    def gravity(self) -> NDArray[np.float64]:
        """Gravity of the robot file, m/s^2, global, shape (3,)."""
    def actuation_from_rod_lengths(self, lengths: ArrayLike) -> NDArray[np.float64]:
        """Absolute rod readings (m) to length changes (m)."""
    def solve(
        self,
        actuation: ArrayLike,
        loads: Sequence[tuple[float, ArrayLike, ArrayLike]],
        gravity: ArrayLike | None = None,
        start: StaticSolution | None = None,
        max_iterations: int | None = None,
        max_time_s: float | None = None,
    ) -> StaticSolution:
        """Forward statics; loads are (at_m, force (3,) N, moment (3,) N m), global."""

def _panic_for_test() -> None:
    """Panics inside the Rust guard (raises RuntimeError); for tests only."""
