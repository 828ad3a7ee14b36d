"""Type stub of the private extension module ``rdsr._core`` (Rust, crates/gvs-py).

Use the public ``rdsr`` package. Units are SI (m, N, N m, m/s^2, s); frames
are global unless a name or doc says otherwise.
"""

from collections.abc import Sequence
from os import PathLike
from typing import Any, Literal, final

import numpy as np
from numpy.typing import ArrayLike, NDArray

__version__: str

class RobotFileError(ValueError):
    """The robot file is invalid; the message names the key path, value and line."""

    key: str
    """Key path, e.g. ``links[0].length``."""
    line: int | None
    """Line in the TOML text, where known."""

class UnreachableError(ValueError):
    """A planning target cannot be met inside the bounds (rdsr.planning)."""

    reason: str
    coordinates: list[str]
    """The coordinates left off, with the miss."""
    active_bounds: list[str]
    """The bounds that hold the nearest command."""
    error: float
    """|position - target| at the nearest command, m."""
    actuation: NDArray[np.float64]
    position: NDArray[np.float64]

class ConvergenceError(RuntimeError):
    """The solver did not converge; carries its diagnostics."""

    reason: str
    iterations: int
    residual_norm: float
    """Scaled residual norm of a forward solve; for an estimate, |W r| (dimensionless)."""
    elapsed_s: float
    q: NDArray[np.float64]
    """Last iterate of the generalised coordinates, shape (n_dof,)."""
    u: NDArray[np.float64]
    """Last iterate of the actuator forces, N, shape (n_actuators,)."""
    estimate: Estimate
    """Only when an estimator's outer iteration hit its limit: the unconverged estimate."""
    command: Any
    """Only from ``rdsr.Model.rod_commands_for_tip(strict=True)``: the nearest
    command reached (an ``rdsr.model.TipCommand``)."""

@final
class StaticSolution:
    """The converged result of a forward solve."""

    @property
    def basis(self) -> str:
        """The strain basis of its model, in words (see Model.basis)."""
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
    def stable(self) -> bool:
        """True: the projected tangent stiffness is positive definite."""
    @property
    def min_projected_eigenvalue(self) -> float:
        """Smallest eigenvalue of the tangent stiffness on the constraint null space (K units)."""
    @property
    def max_step_turn(self) -> float:
        """Largest rotation of any section by one accepted solver step, rad."""
    @property
    def solve_time_s(self) -> float:
        """Wall time of the solve inside gvs-core, s."""
    @property
    def model_name(self) -> str:
        """Name of the model the solution belongs to."""
    @property
    def loads(self) -> list[tuple[float, NDArray[np.float64], NDArray[np.float64]]]:
        """The point loads it was solved with: (at_m, force (3,) N, moment (3,) N m), global.
        For an estimate's solution: the estimated forces at the force points."""
    @property
    def actuation(self) -> NDArray[np.float64]:
        """The actuation it was solved with, shape (n_actuators,): m (length) or N (force)."""
    def positions(self, X: ArrayLike) -> NDArray[np.float64]:
        """Backbone positions, m, global, at arc lengths ``X`` (m, shape (k,)); shape (k, 3)."""
    def frames(self, X: ArrayLike) -> NDArray[np.float64]:
        """Homogeneous frames, global, at arc lengths ``X`` (m, shape (k,)); shape (k, 4, 4)."""
    def jacobian(self, x: float) -> NDArray[np.float64]:
        """Body-frame Jacobian [angular; linear] at arc length ``x`` (m); shape (6, n_dof)."""
    @property
    def tip_position(self) -> NDArray[np.float64]:
        """Tip position, m, global; shape (3,)."""

@final
class Model:
    """A robot model built from a robot file (TOML)."""

    @staticmethod
    def from_toml_str(text: str, limits: dict[str, int] | None = None) -> Model: ...
    @staticmethod
    def from_toml(path: str | PathLike[str], limits: dict[str, int] | None = None) -> Model: ...
    def __reduce__(self) -> tuple[object, tuple[str, dict[str, int]]]:
        """Pickles as its robot file text and size limits."""
    @property
    def name(self) -> str: ...
    @property
    def n_dof(self) -> int: ...
    @property
    def basis(self) -> str:
        """The strain basis in words (components, orders, intervals per soft link; DOF)."""
    @property
    def strain_orders(self) -> list[tuple[str, dict[str, int], int]]:
        """Per soft link: (name, {component: order}, intervals)."""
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
        max_section_turn: float | None = None,
    ) -> StaticSolution:
        """Forward statics (stable equilibria connected to the start only); loads are
        (at_m, force (3,) N, moment (3,) N m), global."""
    def solve_many(
        self,
        actuations: ArrayLike,
        loads: Sequence[Sequence[tuple[float, ArrayLike, ArrayLike]]],
        gravity: ArrayLike | None = None,
        max_iterations: int | None = None,
        max_time_s: float | None = None,
        max_section_turn: float | None = None,
        return_errors: bool = False,
    ) -> list[StaticSolution | Exception]:
        """Rows of actuations (k, n_actuators), one load list per row, on every core."""
    @property
    def links(self) -> list[tuple[str, str, float, float]]:
        """(name, "soft" or "rigid", start m, length m) per link, in chain order."""
    @property
    def actuator_spans(self) -> NDArray[np.float64]:
        """Start and end arc lengths of the actuators, m, shape (n_actuators, 2)."""
    @property
    def sensor_spans(self) -> NDArray[np.float64]:
        """Start and end arc lengths of the sensor pieces, m, shape (n_sensors, 2)."""
    def actuator_offsets(self, index: int, X: ArrayLike) -> NDArray[np.float64]:
        """Local offsets d(X), m, body frame, at arc lengths X (m, (k,)); shape (k, 3)."""
    def sensor_offsets(self, index: int, X: ArrayLike) -> NDArray[np.float64]:
        """Local offsets d(X), m, body frame, at arc lengths X (m, (k,)); shape (k, 3)."""
    def sensitivities(
        self,
        solution: StaticSolution,
        at: ArrayLike,
        variant: str,
        frame: str,
    ) -> list[Sensitivity]:
        """Ellipsoids at arc lengths ``at`` (m, (k,)); variant "paper"/"locked"/"exact",
        frame "local"/"global"; the solution's own loads and gravity are used."""
    def strain_sensitivity(
        self, solution: StaticSolution, at: float, force: ArrayLike, frame: str
    ) -> float:
        """dS (M12), m, of adding ``force`` (N, (3,), in ``frame``) at ``at`` (m)."""
    def sweep_direction(
        self,
        solution: StaticSolution,
        at: float,
        e1: ArrayLike,
        e2: ArrayLike,
        magnitude: float,
        n: int,
        frame: str,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], int]:
        """(angles rad (n,), forces N (n, 3), dS m (n,), iterations)."""
    def sweep_magnitude(
        self,
        solution: StaticSolution,
        at: float,
        direction: ArrayLike,
        max_force: float,
        n: int,
        frame: str,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], int]:
        """(magnitudes N (n,), forces N (n, 3), dS m (n,), iterations)."""
    def command_for_position(
        self,
        at: float,
        target: ArrayLike,
        loads: Sequence[tuple[float, ArrayLike, ArrayLike]],
        gravity: ArrayLike | None = None,
        start: ArrayLike | None = None,
        tolerance: float | None = None,
        max_iterations: int | None = None,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], float, int, bool]:
        """(actuation (n_actuators,), reached position m (3,), error m, iterations, converged)."""
    def plan_path(
        self,
        targets: ArrayLike,
        loads: Sequence[tuple[float, ArrayLike, ArrayLike]],
        options: dict[str, Any],
        gravity: ArrayLike | None = None,
        start: ArrayLike | None = None,
    ) -> list[dict[str, Any]]:
        """gvs_core::planning::plan_path: one dict per target (rdsr.planning.plan_path)."""

@final
class Sensitivity:
    """The sensitivity ellipsoid S = Jh^T Jh at one body point (docs/method.md section 6).

    Arrays are in ``frame`` ("local": the point's body frame, x = tangent; "global").
    """

    @property
    def jacobian(self) -> NDArray[np.float64]:
        """Jh, m/N, shape (n_sensors, 3)."""
    @property
    def matrix(self) -> NDArray[np.float64]:
        """S = Jh^T Jh, m^2/N^2, shape (3, 3)."""
    @property
    def eigenvalues(self) -> NDArray[np.float64]:
        """lambda_1 <= lambda_2 <= lambda_3, m^2/N^2, shape (3,)."""
    @property
    def semi_axes(self) -> NDArray[np.float64]:
        """sqrt(lambda_i), m/N, shape (3,)."""
    @property
    def axes(self) -> NDArray[np.float64]:
        """Unit eigenvectors nu_i as columns, shape (3, 3)."""
    @property
    def lambda_tangent(self) -> float:
        """lambda_xl = t^T S t along the backbone tangent, m^2/N^2."""
    @property
    def tangent_percent(self) -> float:
        """100 |lambda_xl - lambda_1| / lambda_1, %."""
    @property
    def paper_m(self) -> NDArray[np.float64] | None:
        """The paper's M = S^-1, N^2/m^2, shape (3, 3); None if S is singular."""
    @property
    def variant(self) -> Literal["paper", "locked", "exact"]: ...
    @property
    def frame(self) -> Literal["local", "global"]: ...
    @property
    def at(self) -> float:
        """Arc length of the point, m."""
    @property
    def rotation(self) -> NDArray[np.float64]:
        """Body rotation of the point (columns: local axes, global), shape (3, 3)."""
    @property
    def position(self) -> NDArray[np.float64]:
        """Position of the point, m, global, shape (3,)."""
    @property
    def tangent(self) -> NDArray[np.float64]:
        """Unit backbone tangent in ``frame``, shape (3,)."""
    def along(self, direction: ArrayLike) -> float:
        """e^T S e along the unit vector of ``direction`` (in ``frame``), m^2/N^2."""
    def angle_to_axis(self, direction: ArrayLike, i: int) -> float:
        """Angle (rad, [0, pi/2]) between ``direction`` and nu_i (i = 0, 1, 2)."""
    def tangent_axis_angles(self) -> NDArray[np.float64]:
        """Angles (rad) between the tangent and nu_1, nu_2, nu_3, shape (3,)."""
    def in_frame(self, frame: str) -> Sensitivity:
        """The same ellipsoid in ``frame`` ("local" or "global")."""

@final
class Estimate:
    """The result of one estimation, with its status (check ``status`` first)."""

    @property
    def basis(self) -> str:
        """The strain basis of its model, in words (see Model.basis)."""
    @property
    def status(self) -> str:
        """ "ok", "misfit", "unobservable", "bound_active" or "not_converged"."""
    @property
    def chi2(self) -> float: ...
    @property
    def degrees_of_freedom(self) -> int: ...
    @property
    def p_value(self) -> float: ...
    @property
    def normalized_residuals(self) -> NDArray[np.float64]: ...
    @property
    def worst_sensors(self) -> list[int]: ...
    @property
    def worst_sensor_names(self) -> list[str]: ...
    @property
    def unobservable_directions(self) -> NDArray[np.float64]:
        """Shape (m, k, 3), unit directions over all force points, global."""
    @property
    def optimality(self) -> float: ...
    @property
    def start(self) -> str:
        """ "warm", "zero_force" or "previous"."""

    @property
    def forces(self) -> NDArray[np.float64]:
        """Estimated forces at the force points, N, global frame, shape (k, 3)."""
    @property
    def forces_local(self) -> NDArray[np.float64]:
        """The forces in each point's local frame at the estimated shape, N, shape (k, 3)."""
    @property
    def force_covariance(self) -> NDArray[np.float64]:
        """Linearised posterior covariance of the forces, N^2, global, shape (3k, 3k)."""
    @property
    def force_std_local(self) -> NDArray[np.float64]:
        """Posterior standard deviations along each point's local axes, N, shape (k, 3)."""
    @property
    def information_local(self) -> NDArray[np.float64]:
        """Information of the measurements (no prior) along the local axes, N^-2, shape (k, 3)."""
    @property
    def observability(self) -> NDArray[np.float64] | None:
        """With a prior: 1 - posterior/prior variance along the local axes, shape (k, 3)."""
    @property
    def solution(self) -> StaticSolution:
        """The estimated shape (q, u, lengths, positions(), frames(), tip_position)."""
    @property
    def q(self) -> NDArray[np.float64]:
        """Generalised coordinates of the estimated shape, shape (n_dof,)."""
    @property
    def u(self) -> NDArray[np.float64]:
        """Estimated actuator forces, N, tension positive, shape (n_actuators,)."""
    @property
    def actuator_length_errors(self) -> NDArray[np.float64]:
        """Estimated actuator length errors, m, shape (n_actuators,) (zeros if exact)."""
    @property
    def sensor_residuals(self) -> NDArray[np.float64]:
        """y_s(q) - measured, m, shape (n_sensors,); NaN for masked sensors."""
    @property
    def converged(self) -> bool:
        """True for every returned estimate (see ConvergenceError.estimate)."""
    @property
    def iterations(self) -> int:
        """Outer (Levenberg-Marquardt) iterations."""
    @property
    def jacobian_fresh(self) -> bool:
        """Whether the covariance comes from this sample's reduced Jacobian (see Tracker)."""
    @property
    def cost(self) -> float:
        """Final cost 1/2 |W r|^2 (dimensionless, prior included)."""
    @property
    def force_points(self) -> NDArray[np.float64]:
        """Arc lengths of the force points, m, shape (k,)."""
    @property
    def force_model(self) -> Literal["free", "orthogonal"]: ...
    @property
    def estimate_time_s(self) -> float:
        """Wall time of the core call, s."""
    @property
    def model_name(self) -> str: ...

@final
class Estimator:
    """Shape and force estimator (docs/method.md M10) for one model and settings."""

    def __init__(
        self,
        model: Model,
        force_points: ArrayLike,
        sensor_sigma: float = 5e-4,
        actuator_sigma: float | None = None,
        force_prior_sigma: float | None = None,
        force_model: str = "free",
        max_force: float | None = None,
        sensor_mask: Sequence[bool] | None = None,
        actuator_force_limits: tuple[float, float] | None = None,
        max_iterations: int | None = None,
        max_time_s: float | None = None,
        misfit_p_value: float | None = None,
        observability_threshold: float | None = None,
        gradient_tolerance: float | None = None,
    ) -> None:
        """force_points: arc lengths, m; sigmas in m (sensors, actuators) and N (prior);
        max_force (|f| bound per point) and actuator_force_limits ((min, max)) in N."""
    def estimate(
        self,
        actuator_lengths: ArrayLike,
        sensor_lengths: ArrayLike,
        start: Estimate | None = None,
        moved_points: bool = False,
    ) -> Estimate:
        """Length changes in m, shapes (n_actuators,) and (n_sensors,); moved_points: the
        start may come from an estimator with as many force points placed elsewhere."""
    def with_force_points(self, force_points: ArrayLike) -> Estimator:
        """The same model and settings with these force points (arc lengths, m)."""
    @property
    def gradient_tolerance(self) -> float: ...
    def estimate_many(
        self,
        actuator_lengths: ArrayLike,
        sensor_lengths: ArrayLike,
        return_errors: bool = False,
    ) -> list[Estimate | Exception]:
        """Rows (k, n_actuators) and (k, n_sensors), m, each as a fresh estimator, on every core."""
    @property
    def force_points(self) -> NDArray[np.float64]: ...
    @property
    def sensor_sigma(self) -> float: ...
    @property
    def actuator_sigma(self) -> float | None: ...
    @property
    def force_prior_sigma(self) -> float | None: ...
    @property
    def force_model(self) -> Literal["free", "orthogonal"]: ...
    @property
    def max_force(self) -> float | None: ...
    @property
    def actuator_force_limits(self) -> tuple[float, float] | None: ...
    @property
    def sensor_mask(self) -> list[bool]: ...
    @property
    def max_iterations(self) -> int: ...

@final
class Tracker:
    """Streaming estimation with its own copy of an estimator."""

    def __init__(self, estimator: Estimator, refresh_every: int | None = None) -> None: ...
    @property
    def refresh_every(self) -> int:
        """Samples in a row that may reuse the reduced Jacobian (0 = every sample refreshes)."""
    def update(self, actuator_lengths: ArrayLike, sensor_lengths: ArrayLike) -> Estimate:
        """Length changes in m; warm-starts from the last good estimate."""
    def reset(self) -> None:
        """The next sample starts from the zero-force solution."""

@final
class Identification:
    """The model side of an identification (rdsr.identify): a robot file and the
    parameters fitted in it, with batch predictions and exact parameter derivatives."""

    def __init__(self, text: str, fit: list[str]) -> None: ...
    @property
    def names(self) -> list[str]:
        """Parameter names, fit order."""
    @property
    def units(self) -> list[str]:
        """Units of the values."""
    @property
    def keys(self) -> list[list[str]]:
        """Per parameter, the robot-file key paths it sets."""
    def initial_values(self) -> NDArray[np.float64]:
        """The values in the robot file, (n_params,)."""
    def reset(self) -> None:
        """Forget the stored starts."""
    def commit(self) -> None:
        """The last evaluation's solutions become the next evaluation's starts."""
    def evaluate(
        self,
        values: ArrayLike,
        readings: ArrayLike,
        loads: list[list[tuple[float, ArrayLike, ArrayLike]]],
        points_at: ArrayLike,
        derivatives: bool = True,
        warm: bool = True,
        max_time_s: float | None = None,
    ) -> dict[str, Any]:
        """Predictions (points (N, P, 3) m global, sensors (N, ns) m) and, with
        derivatives, d_points (N, P, 3, n_params) and d_sensors (N, ns, n_params)."""

def robot_file_with_basis(
    text: str, strain: dict[str, int], intervals: int, magnus_order: int = 4
) -> str:
    """The robot file with every soft link's basis replaced (no comments kept)."""
def _panic_for_test() -> None:
    """Panics inside the Rust guard (raises RuntimeError); for tests only."""
