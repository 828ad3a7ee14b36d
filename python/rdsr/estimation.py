"""Shape and 3-D force estimation (docs/method.md section 5, M10) over the Rust core.

:class:`Estimator` fits the forces at known backbone points (moments assumed
zero) and the shape to measured actuator and sensor length changes, under the
equilibrium (M8). The result, :class:`rdsr.Estimate`, carries the forces (N,
global and local frame), their linearised posterior covariance, what the
sensors can observe, and the estimated shape as a :class:`rdsr.StaticSolution`.
:class:`Tracker` runs the estimator on a stream of samples, each warm-started
from the last.

Lengths are length changes in m (reading minus nominal), as
:attr:`rdsr.StaticSolution.actuator_lengths` and ``sensor_lengths`` return them.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rdsr import _core
from rdsr._core import Estimate
from rdsr.model import ArcLength, Model

ForcePoints = Union[ArcLength, Sequence[ArcLength]]


def _core_model(model: Model | _core.Model) -> _core.Model:
    if isinstance(model, Model):
        return model._core
    if isinstance(model, _core.Model):
        return model
    raise TypeError(f"model: expected rdsr.Model, got {type(model).__name__}")


def _arc_lengths(force_points: ForcePoints, length: float) -> list[float]:
    """Resolves ``"tip"`` and checks each point is a finite number (m)."""
    from rdsr.contact import Contact  # here: rdsr.contact imports this module

    points = (
        [force_points] if isinstance(force_points, (str, int, float, Contact)) else force_points
    )
    out: list[float] = []
    for i, p in enumerate(points):
        if isinstance(p, Contact):
            raise ValueError(
                f"force_points[{i}]: {p!r} is a force point at an unknown arc length; "
                "locate it with rdsr.ContactEstimator (docs/contact.md)"
            )
        if isinstance(p, str):
            if p != "tip":
                raise ValueError(
                    f"force_points[{i}]: expected an arc length in m or 'tip', got {p!r}"
                )
            out.append(length)
            continue
        try:
            x = float(p)
        except (TypeError, ValueError):
            raise ValueError(
                f"force_points[{i}]: expected an arc length in m or 'tip', got {p!r}"
            ) from None
        if not math.isfinite(x):
            raise ValueError(f"force_points[{i}]: must be a finite arc length in m, got {x}")
        out.append(x)
    if not out:
        raise ValueError("force_points: expected at least one arc length in m or 'tip'")
    return out


def _mask(sensor_mask: ArrayLike | None, n_sensors: int) -> list[bool] | None:
    if sensor_mask is None:
        return None
    arr = np.asarray(sensor_mask)
    if arr.dtype != np.bool_:
        raise ValueError(
            f"sensor_mask: expected booleans (False = sensor left out), got dtype {arr.dtype}"
        )
    if arr.shape != (n_sensors,):
        raise ValueError(f"sensor_mask: expected shape ({n_sensors},), got {arr.shape}")
    return [bool(v) for v in arr]


def _limits(limits: tuple[float, float] | None) -> tuple[float, float] | None:
    if limits is None:
        return None
    try:
        lo, hi = (float(v) for v in limits)
    except (TypeError, ValueError):
        raise ValueError(
            f"actuator_force_limits: expected (min, max) in N or None, got {limits!r}"
        ) from None
    return lo, hi


class Estimator:
    """Estimates shape and point forces from measured length changes.

    Unknowns: the coordinates ``q``, all actuator forces ``u`` and a 3-D force
    (global frame, N; moments zero) at each force point. Every actuator is
    treated as length-measured. The problem (M10) is solved in reduced form
    (the forward statics is solved exactly at every iterate) by
    Levenberg-Marquardt with the exact implicit-function Jacobian, started
    from the zero-force solution of the measured actuator lengths.

    Args:
        model: the robot (:class:`rdsr.Model`).
        force_points: arc lengths of the force points, m, or ``"tip"``; one
            value or a sequence of them.
        sensor_sigma: standard deviation of each sensor length change, m.
        actuator_sigma: standard deviation of each actuator length, m;
            ``None`` holds the actuators exactly at their measured lengths.
        force_prior_sigma: standard deviation of a zero-mean Gaussian prior on
            each force component, N; ``None`` = no prior. With a prior,
            directions the sensors cannot see fall back to it (see
            :attr:`rdsr.Estimate.observability`) instead of making the problem
            singular.
        force_model: ``"free"`` (a 3-D force per point) or ``"orthogonal"``
            (each force orthogonal to the local backbone tangent, the
            assumption of earlier work).
        max_force: bound ``|f| <= max_force`` on each force, N (a second-order
            cone in each step's subproblem); ``None`` = unbounded.
        sensor_mask: one bool per sensor, shape (n_sensors,); ``False`` leaves
            that sensor out (its measurement may then be NaN).
        actuator_force_limits: ``(min, max)`` box on every actuator force, N,
            tension positive (a pushing rod is negative); ``None`` = unbounded.
        max_iterations: outer iterations (core default 40).
        max_time_s: wall-time bound of each whole estimate, s (core default 0.5);
            the inner forward solves get the time left. Over it:
            :class:`rdsr.ConvergenceError` with the unconverged ``estimate``.
        misfit_p_value: chi-square p-value below which an estimate's fit is
            ``"misfit"`` (core default 1e-6; 0 = off).
        observability_threshold: relative information below which a force
            direction counts as unobservable (core default 1e-8).
        gradient_tolerance: first-order optimality required before an estimate
            is converged: the distance to the minimum of the local Gauss-Newton
            model, in posterior standard deviations (core default 1e-3).

    Every returned :class:`rdsr.Estimate` carries ``status`` (``"ok"``,
    ``"misfit"``, ``"unobservable"``, ``"bound_active"``): read it before
    trusting the numbers.

    Raises:
        ValueError: a malformed setting (the message names it), or a force
            point outside the backbone.
    """

    __slots__ = ("_core", "_model")

    def __init__(
        self,
        model: Model,
        force_points: ForcePoints = ("tip",),
        sensor_sigma: float = 5e-4,
        actuator_sigma: float | None = None,
        force_prior_sigma: float | None = None,
        force_model: str = "free",
        max_force: float | None = None,
        sensor_mask: ArrayLike | None = None,
        *,
        actuator_force_limits: tuple[float, float] | None = None,
        max_iterations: int | None = None,
        max_time_s: float | None = None,
        misfit_p_value: float | None = None,
        observability_threshold: float | None = None,
        gradient_tolerance: float | None = None,
    ) -> None:
        core_model = _core_model(model)
        self._model = model if isinstance(model, Model) else Model(core_model)
        self._core = _core.Estimator(
            core_model,
            _arc_lengths(force_points, core_model.length),
            sensor_sigma=float(sensor_sigma),
            actuator_sigma=None if actuator_sigma is None else float(actuator_sigma),
            force_prior_sigma=None if force_prior_sigma is None else float(force_prior_sigma),
            force_model=force_model,
            max_force=None if max_force is None else float(max_force),
            sensor_mask=_mask(sensor_mask, len(core_model.sensor_names)),
            actuator_force_limits=_limits(actuator_force_limits),
            max_iterations=max_iterations,
            max_time_s=max_time_s,
            misfit_p_value=misfit_p_value,
            observability_threshold=observability_threshold,
            gradient_tolerance=gradient_tolerance,
        )

    def estimate(
        self,
        actuator_lengths: ArrayLike,
        sensor_lengths: ArrayLike,
        start: Estimate | None = None,
    ) -> Estimate:
        """Estimates shape and forces from one set of measurements.

        Args:
            actuator_lengths: measured actuator length changes, m, shape (n_actuators,).
            sensor_lengths: measured sensor length changes, m, shape (n_sensors,);
                masked sensors may hold NaN.
            start: an earlier estimate to warm-start from, of this estimator or
                of one with the same model, force points, force model and use of
                ``actuator_sigma`` (the other settings may differ); ``None``
                starts from the zero-force solution of ``actuator_lengths``.

        Raises:
            ValueError: a wrong shape, a non-finite measurement (the message
                lists the indices), or force directions that the measurements
                cannot observe (use ``force_prior_sigma`` or more sensors).
            rdsr.ConvergenceError: an inner forward solve or the outer iteration
                did not converge (the latter carries the unconverged ``estimate``).
        """
        return self._core.estimate(actuator_lengths, sensor_lengths, start)

    def estimate_many(
        self,
        actuator_lengths: ArrayLike,
        sensor_lengths: ArrayLike,
        *,
        return_errors: bool = False,
    ) -> list[Estimate | Exception]:
        """Estimates many samples at once, on every core.

        Row ``i`` gives bitwise what a newly made estimator with these settings
        returns for ``estimate(actuator_lengths[i], sensor_lengths[i])``: rows are
        independent of each other and of their order (this estimator's memory of
        its last good estimate, its restart point, is neither used nor changed).
        The GIL is released once for the whole batch.

        Args:
            actuator_lengths: shape (k, n_actuators), m.
            sensor_lengths: shape (k, n_sensors), m; masked sensors may hold NaN.
            return_errors: False: the first failed row's error is raised (its
                ``row`` attribute set); True: a failed row's entry is its exception
                (a :class:`rdsr.ConvergenceError` carries the unconverged ``estimate``).

        Returns:
            k entries in row order: an :class:`Estimate` (check its ``status``), or
            the row's exception with ``return_errors``.
        """
        return self._core.estimate_many(
            actuator_lengths, sensor_lengths, return_errors=return_errors
        )

    @property
    def model(self) -> Model:
        """The robot."""
        return self._model

    @property
    def force_points(self) -> NDArray[np.float64]:
        """Arc lengths of the force points, m, shape (k,)."""
        return self._core.force_points

    @property
    def sensor_sigma(self) -> float:
        """Sensor length-change standard deviation, m."""
        return self._core.sensor_sigma

    @property
    def actuator_sigma(self) -> float | None:
        """Actuator length standard deviation, m, or ``None`` (exact)."""
        return self._core.actuator_sigma

    @property
    def force_prior_sigma(self) -> float | None:
        """Prior standard deviation per force component, N, or ``None``."""
        return self._core.force_prior_sigma

    @property
    def force_model(self) -> str:
        """``"free"`` or ``"orthogonal"``."""
        return self._core.force_model

    @property
    def max_force(self) -> float | None:
        """Bound on the norm of each force, N, or ``None``."""
        return self._core.max_force

    @property
    def actuator_force_limits(self) -> tuple[float, float] | None:
        """``(min, max)`` box on every actuator force, N, or ``None``."""
        return self._core.actuator_force_limits

    @property
    def sensor_mask(self) -> NDArray[np.bool_]:
        """One bool per sensor (``False`` = left out), shape (n_sensors,)."""
        return np.array(self._core.sensor_mask, dtype=bool)

    def __repr__(self) -> str:
        return repr(self._core)


class Tracker:
    """Streaming estimation for a control loop.

    Each :meth:`update` warm-starts from the last good estimate. A sample that
    fails raises (as :meth:`Estimator.estimate`) and the next sample starts
    again from the zero-force solution, so one bad sample does not poison the
    stream. The tracker keeps its own copy of the estimator (same model and
    settings); the estimator passed in stays usable on its own.

    A warm sample may keep the previous sample's reduced Jacobian for its
    steps (a chord Gauss-Newton, while each step cuts the cost at least
    tenfold); the covariance then comes from that Jacobian, which
    :attr:`rdsr.Estimate.jacobian_fresh` reports. ``refresh_every`` (core
    default 10; 0 = every sample) bounds how many samples in a row may do so.
    """

    __slots__ = ("_core", "_estimator")

    def __init__(self, estimator: Estimator, *, refresh_every: int | None = None) -> None:
        if not isinstance(estimator, Estimator):
            raise TypeError(f"estimator: expected rdsr.Estimator, got {type(estimator).__name__}")
        valid = isinstance(refresh_every, int) and not isinstance(refresh_every, bool)
        if refresh_every is not None and not (valid and refresh_every >= 0):
            raise ValueError(f"refresh_every: expected an integer >= 0, got {refresh_every!r}")
        self._estimator = estimator
        self._core = _core.Tracker(estimator._core, refresh_every=refresh_every)

    def update(self, actuator_lengths: ArrayLike, sensor_lengths: ArrayLike) -> Estimate:
        """Estimates one sample: length changes in m, shapes (n_actuators,) and (n_sensors,)."""
        return self._core.update(actuator_lengths, sensor_lengths)

    def reset(self) -> None:
        """Forgets the last estimate: the next sample starts from the zero-force solution."""
        self._core.reset()

    @property
    def refresh_every(self) -> int:
        """Samples in a row that may reuse the reduced Jacobian (0 = none)."""
        return self._core.refresh_every

    @property
    def estimator(self) -> Estimator:
        """The estimator whose model and settings the tracker uses."""
        return self._estimator

    def __repr__(self) -> str:
        return repr(self._core)
