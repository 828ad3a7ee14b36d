"""Contact localisation: force points at unknown arc lengths (docs/contact.md).

A :class:`Contact` is a force point whose arc length is unknown within a range.
:class:`ContactEstimator` estimates each such location jointly with the forces
and the shape: the located arc lengths are the minimisers of the *profiled*
chi-square ``chi2(s) = min over forces and shape of chi2``, whose every value
is an exact estimate of :class:`rdsr.Estimator` at fixed points. The outer
problem in ``s`` (one coordinate per contact, boxed by its range) is solved by
a projected Gauss-Newton iteration with a trust region on the profiled
weighted residual vector ``r*(s)`` (variable projection) from several starts
over the ranges.

Its derivative ``dr*/ds`` is taken by central differences of inner estimates
(warm-started from the centre one). It only steers the iteration and gives the
curvature: at the located point the profiled residual is exact, so a
noise-free contact is found to the precision of the inner solves. The
posterior standard deviation of a location is that of the profile curvature,
``cov(s) = (J^T J)^-1`` with ``J = dr*/ds`` (the Schur complement of the joint
Gauss-Newton information, so it accounts for the correlation with the
forces); the forces' covariance adds ``B cov(s) B^T`` with ``B = df*/ds``.

:func:`compare_contact_models` fits several load hypotheses (a tip load, a
contact, two contacts, ...) to one sample and ranks them by the Bayesian
information criterion (or AIC). :class:`ContactTracker` follows a contact that
slides: each sample refines the previous sample's locations.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rdsr import _core
from rdsr._core import ConvergenceError, Estimate
from rdsr.estimation import Estimator
from rdsr.model import ArcLength, Model

__all__ = [
    "Contact",
    "ContactComparison",
    "ContactEstimate",
    "ContactEstimator",
    "ContactTracker",
    "compare_contact_models",
]


class Contact:
    """A force point at an unknown arc length within ``between = (lo, hi)``, m.

    Args:
        between: the arc-length range from the base, m, ``0 <= lo < hi``
            (``hi`` at most the backbone length, checked by the estimator).

    Raises:
        ValueError: a range that is not two finite numbers with ``0 <= lo < hi``.
    """

    __slots__ = ("between",)
    between: tuple[float, float]

    def __init__(self, between: tuple[float, float]) -> None:
        try:
            lo, hi = (float(v) for v in between)
        except (TypeError, ValueError):
            raise ValueError(
                f"Contact.between: expected (lo, hi) arc lengths in m, got {between!r}"
            ) from None
        if not (math.isfinite(lo) and math.isfinite(hi)):
            raise ValueError(f"Contact.between: must be finite arc lengths in m, got ({lo}, {hi})")
        if lo < 0.0:
            raise ValueError(f"Contact.between: lo must be >= 0 m, got ({lo}, {hi})")
        if not lo < hi:
            raise ValueError(
                f"Contact.between: expected lo < hi (a reversed or empty range), got ({lo}, {hi})"
            )
        object.__setattr__(self, "between", (lo, hi))

    def __setattr__(self, name: str, value: object) -> None:
        raise AttributeError("Contact is immutable")

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Contact) and other.between == self.between

    def __hash__(self) -> int:
        return hash(("Contact", self.between))

    def __repr__(self) -> str:
        return f"Contact(between=({self.between[0]!r}, {self.between[1]!r}))"

    def __reduce__(self) -> tuple[Any, ...]:
        return (Contact, (self.between,))


ContactPoint = Union[ArcLength, Contact]

#: Statuses of a :class:`ContactEstimate`, the first that applies in this order.
STATUSES = (
    "flat",
    "not_converged",
    "misfit",
    "ambiguous",
    "at_boundary",
    "search_incomplete",
    "unobservable",
    "bound_active",
    "ok",
)


@dataclass(frozen=True, eq=False)
class ContactEstimate:
    """The result of one localisation; read :attr:`status` before the numbers.

    Attributes:
        status: ``"ok"`` (a verified minimum inside every range, a plausible fit,
            every force and location determined, no other minimum as good) or the
            first that applies of: ``"flat"`` (a location's standard deviation
            exceeds half its range, or the profile has no curvature: the data do
            not locate it), ``"not_converged"`` (the location iteration or the
            inner estimate at the final point failed; see ``reason``),
            ``"misfit"`` (chi-square p-value below the estimator's
            ``misfit_p_value``: the hypothesis does not explain the data),
            ``"ambiguous"`` (a location more than 2 standard deviations away
            fits within ``ambiguity_chi2``: another minimum, see
            ``alternatives``, or a start of the grid),
            ``"at_boundary"`` (a located point sits on its range end with the
            profile still falling outwards: the best location may lie outside the
            range), ``"search_incomplete"`` (some starts failed), and the inner
            estimate's ``"unobservable"`` / ``"bound_active"``.
        reason: a sentence explaining a status other than ``"ok"`` (else ``""``).
        force_points: arc lengths of all force points, m, shape (k,): the located
            ones and the fixed ones.
        located: which force points were located, bool, shape (k,).
        location_std: posterior standard deviation of each arc length, m, shape
            (k,) (0 for fixed points), marginal over the forces and shape.
        forces: forces, N, global frame, shape (k, 3).
        force_covariance: their covariance, N^2, shape (3k, 3k), including the
            uncertainty of the locations.
        covariance: the joint covariance of ``[forces.ravel(), located arc
            lengths]``, shape (3k + m, 3k + m), N and m.
        estimate: the inner :class:`rdsr.Estimate` at the located points (the
            shape: ``estimate.solution``; its covariance is at fixed points).
        chi2: the fit statistic (weighted residual norm squared).
        degrees_of_freedom: weighted rows minus estimated parameters (locations
            included).
        p_value: P(X >= chi2) for X chi-square with ``degrees_of_freedom``.
        n_observations: weighted rows (used sensors, actuator rows, prior rows).
        n_parameters: estimated parameters (forces, locations, actuator errors).
        aic: ``chi2 + 2 n_parameters``.
        bic: ``chi2 + n_parameters ln(n_observations)``.
        alternatives: other distinct local minima found, best first: a list of
            (arc lengths of the located points, m, chi2).
        search: ``"global"`` (starts over the ranges) or ``"local"`` (refined
            from a given start, e.g. by :class:`ContactTracker`; other minima
            were not looked for).
        starts: number of starts evaluated; failed_starts: how many failed.
        profile_points: the start locations, m, shape (n_starts, m);
            profile_chi2: their profiled chi-square (inf where the solve failed).
        iterations: location iterations of the returned refinement.
        evaluations: inner estimates computed in all.
        elapsed_s: wall time, s.
    """

    status: str
    reason: str
    force_points: NDArray[np.float64]
    located: NDArray[np.bool_]
    location_std: NDArray[np.float64]
    forces: NDArray[np.float64]
    force_covariance: NDArray[np.float64]
    covariance: NDArray[np.float64]
    estimate: Estimate
    chi2: float
    degrees_of_freedom: int
    p_value: float
    n_observations: int
    n_parameters: int
    aic: float
    bic: float
    alternatives: list[tuple[NDArray[np.float64], float]] = field(default_factory=list)
    search: str = "global"
    starts: int = 0
    failed_starts: int = 0
    profile_points: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 0)))
    profile_chi2: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    iterations: int = 0
    evaluations: int = 0
    elapsed_s: float = 0.0

    @property
    def force_std(self) -> NDArray[np.float64]:
        """Standard deviation of each force component, N, global frame, shape (k, 3)."""
        return np.sqrt(np.clip(np.diag(self.force_covariance), 0.0, None)).reshape(-1, 3)

    @property
    def locations(self) -> NDArray[np.float64]:
        """Arc lengths of the located points only, m, shape (m,)."""
        return self.force_points[self.located]

    def __repr__(self) -> str:
        pts = ", ".join(
            f"{s:.6f}+-{d:.2e}" if loc else f"{s:.6f}"
            for s, d, loc in zip(self.force_points, self.location_std, self.located)
        )
        return (
            f"ContactEstimate(status={self.status!r}, force_points=[{pts}] m, "
            f"chi2={self.chi2:.4g}, dof={self.degrees_of_freedom}, bic={self.bic:.4g})"
        )


def chi2_sf(x: float, dof: int) -> float:
    """P(X >= x) for X chi-square with an integer number of degrees of freedom.

    The closed forms for integer ``dof`` (a finite Poisson sum, with erfc for odd
    ``dof``); NaN for ``dof <= 0``.
    """
    if dof <= 0 or math.isnan(x):
        return math.nan
    if x <= 0.0:
        return 1.0
    if not math.isfinite(x):
        return 0.0
    h = 0.5 * x
    if dof % 2 == 0:
        term, total = 1.0, 1.0
        for i in range(1, dof // 2):
            term *= h / i
            total += term
        return min(1.0, math.exp(-h) * total) if h < 745.0 else 0.0
    total = math.erfc(math.sqrt(h))
    term = math.sqrt(h / math.pi) * 2.0  # (h^(1/2) / Gamma(3/2)) = 2 sqrt(h / pi)
    acc = term
    for i in range(1, (dof - 1) // 2):
        term *= h / (i + 0.5)
        acc += term
    if dof > 1:
        total += math.exp(-h) * acc if h < 745.0 else 0.0
    return min(1.0, total)


def _std(jr: NDArray[np.float64]) -> NDArray[np.float64]:
    """Standard deviations from the Gauss-Newton information ``jr^T jr`` (inf if singular)."""
    jtj = jr.T @ jr
    try:
        if np.linalg.cond(jtj) > 1e14:
            raise np.linalg.LinAlgError
        return np.sqrt(np.clip(np.diag(np.linalg.inv(jtj)), 0.0, None))
    except np.linalg.LinAlgError:
        return np.full(jr.shape[1], np.inf)


def _is_inner_failure(err: ValueError) -> bool:
    text = str(err)
    return "not observable" in text or "singular" in text


@dataclass
class _Eval:
    points: NDArray[np.float64]
    est: Estimate | None
    r: NDArray[np.float64]
    chi2: float
    error: str = ""

    @property
    def ok(self) -> bool:
        return self.est is not None and self.est.converged and math.isfinite(self.chi2)

    @property
    def grid_chi2(self) -> float:
        """The profile value for the start grid: the converged chi2, or for a gross
        misfit (the inner estimator does not iterate on one) its finite chi2, an
        upper bound of the profile there; inf for a failed solve."""
        if self.ok:
            return self.chi2
        if self.est is not None and self.est.status == "misfit" and self.r.size:
            bound = float(self.r @ self.r)
            return bound if math.isfinite(bound) else math.inf
        return math.inf


class ContactEstimator:
    """Estimates forces, shape and the arc lengths of contacts from measured lengths.

    Args:
        model: the robot (:class:`rdsr.Model`).
        force_points: a sequence of fixed arc lengths (m or ``"tip"``) and
            :class:`Contact` ranges; contact ranges must lie in ``[0, length]``,
            must not overlap each other and must not contain a fixed point.
        starts: starts per contact over its range (default 10 for one contact,
            4 per contact for two or more: a grid of profiled chi-square values);
            the grid's local minima, then its next best points, are refined,
            ``refinements`` of them, and the best result kept.
        refinements: how many starts are refined (default 3).
        ambiguity_chi2: a location more than 2 standard deviations from the
            located one (another refined minimum or a grid start) whose profiled
            chi-square is within this of the minimum's makes the result
            ``"ambiguous"`` (default 4.0: about the 95 % profile-likelihood
            region, which the linearised std puts within 2 std).
        location_tolerance: the iteration stops when the Gauss-Newton step of
            every location is below this, m (default 1e-10).
        optimality_tolerance: ... or when the distance to the minimum of the
            local Gauss-Newton model is below this many standard deviations of
            the locations (default 1e-3, as rdsr.Estimator's; up to 8 more
            Gauss-Newton steps are then taken while they lower the cost). A
            refinement where no step lowers the profiled chi-square counts as
            converged when that distance is below 10 times this (the noise floor
            of the inner solves).
        max_location_iterations: iterations of each refinement (default 40).
        difference_step: the step of the central differences in ``s``, m
            (default 1e-5).
        gradient_tolerance: the inner estimates' optimality tolerance
            (default 1e-7, tighter than :class:`rdsr.Estimator`'s 1e-3, so
            that profiled residuals are exact to working precision).
        **settings: the other settings of :class:`rdsr.Estimator`
            (``sensor_sigma``, ``actuator_sigma``, ``force_prior_sigma``,
            ``force_model``, ``max_force``, ``sensor_mask``,
            ``actuator_force_limits``, ``max_iterations``, ``max_time_s``,
            ``misfit_p_value``, ``observability_threshold``).

    Raises:
        ValueError: a malformed force point or range, naming the entry and value.
    """

    def __init__(
        self,
        model: Model,
        force_points: Sequence[ContactPoint] | ContactPoint,
        *,
        starts: int | None = None,
        refinements: int = 3,
        ambiguity_chi2: float = 4.0,
        location_tolerance: float = 1e-10,
        optimality_tolerance: float = 1e-3,
        max_location_iterations: int = 40,
        difference_step: float = 1e-5,
        gradient_tolerance: float = 1e-7,
        **settings: Any,
    ) -> None:
        if not isinstance(model, Model):
            raise TypeError(f"model: expected rdsr.Model, got {type(model).__name__}")
        self._model = model
        length = model.length
        if isinstance(force_points, (str, int, float, Contact)):
            force_points = [force_points]
        points = list(force_points)
        if not points:
            raise ValueError("force_points: expected at least one arc length, 'tip' or Contact")
        self._ranges: list[tuple[float, float] | None] = []
        initial: list[ArcLength] = []
        for i, p in enumerate(points):
            if isinstance(p, Contact):
                lo, hi = p.between
                if length < hi <= length * (1 + 1e-9):
                    hi = length  # "0.338" for a backbone of 0.33799999999999997 m
                if hi > length or lo >= hi:
                    raise ValueError(
                        f"force_points[{i}]: Contact.between = ({lo}, {hi}) m lies outside the "
                        f"backbone [0, {length}] m"
                    )
                self._ranges.append((lo, hi))
                initial.append(0.5 * (lo + hi))
            elif isinstance(p, (tuple, list)):
                raise ValueError(
                    f"force_points[{i}]: expected an arc length in m, 'tip' or "
                    f"rdsr.Contact(between=(lo, hi)), got {p!r}"
                )
            else:
                initial.append(p)
                self._ranges.append(None)
        # Fixed points are checked by the inner estimator (finite, on the backbone).
        self._inner = Estimator(model, initial, gradient_tolerance=gradient_tolerance, **settings)
        fixed_at = self._inner.force_points
        contacts = [(i, r) for i, r in enumerate(self._ranges) if r is not None]
        for a, (i, ri) in enumerate(contacts):
            for j, rj in contacts[a + 1 :]:
                if ri[0] < rj[1] and rj[0] < ri[1]:
                    raise ValueError(
                        f"force_points[{j}]: Contact.between = {rj} m overlaps "
                        f"force_points[{i}] = Contact(between={ri}) m; ranges must be disjoint"
                    )
            for j, r in enumerate(self._ranges):
                if r is None and ri[0] <= fixed_at[j] <= ri[1]:
                    raise ValueError(
                        f"force_points[{j}]: the fixed point {fixed_at[j]} m lies inside "
                        f"force_points[{i}] = Contact(between={ri}) m"
                    )
        self._located = np.array([r is not None for r in self._ranges], dtype=bool)
        self._fixed = np.array(fixed_at, dtype=float)
        m = int(self._located.sum())
        if starts is None:
            starts = 10 if m <= 1 else 4
        for name, v, least in [
            ("starts", starts, 1),
            ("refinements", refinements, 1),
            ("max_location_iterations", max_location_iterations, 1),
        ]:
            if isinstance(v, bool) or not isinstance(v, int) or v < least:
                raise ValueError(f"{name}: expected an integer >= {least}, got {v!r}")
        for name, x in [
            ("ambiguity_chi2", ambiguity_chi2),
            ("location_tolerance", location_tolerance),
            ("optimality_tolerance", optimality_tolerance),
            ("difference_step", difference_step),
        ]:
            if not (isinstance(x, (int, float)) and math.isfinite(x) and x > 0):
                raise ValueError(f"{name}: expected a finite number > 0, got {x!r}")
        self.starts = starts
        self.refinements = refinements
        self.ambiguity_chi2 = float(ambiguity_chi2)
        self.location_tolerance = float(location_tolerance)
        self.optimality_tolerance = float(optimality_tolerance)
        self.max_location_iterations = max_location_iterations
        self.difference_step = float(difference_step)
        self._lo = np.array([r[0] for r in self._ranges if r is not None])
        self._hi = np.array([r[1] for r in self._ranges if r is not None])
        self._mask = np.asarray(self._inner.sensor_mask, dtype=bool)
        self._cache: dict[tuple[float, ...], _Eval] = {}
        self._evaluations = 0

    # ------------------------------------------------------------ properties --

    @property
    def model(self) -> Model:
        """The robot."""
        return self._model

    @property
    def ranges(self) -> list[tuple[float, float] | None]:
        """Per force point: its ``(lo, hi)`` range, m, or ``None`` for a fixed point."""
        return list(self._ranges)

    @property
    def estimator(self) -> Estimator:
        """The inner estimator (its force points are the ranges' midpoints)."""
        return self._inner

    def __repr__(self) -> str:
        pts = [
            f"Contact(between={r})" if r is not None else f"{s}"
            for s, r in zip(self._fixed, self._ranges)
        ]
        return f"ContactEstimator(model={self._model.name!r}, force_points=[{', '.join(pts)}])"

    # -------------------------------------------------------------- internals --

    def _all_points(self, s: NDArray[np.float64]) -> NDArray[np.float64]:
        pts = self._fixed.copy()
        pts[self._located] = s
        return pts

    def _residual(self, e: Estimate) -> NDArray[np.float64]:
        inner = self._inner
        parts = [e.sensor_residuals[self._mask] / inner.sensor_sigma]
        if inner.actuator_sigma is not None:
            parts.append(e.actuator_length_errors / inner.actuator_sigma)
        if inner.force_prior_sigma is not None:
            parts.append(e.forces.ravel() / inner.force_prior_sigma)
        return np.concatenate(parts)

    def _solve(
        self,
        s: NDArray[np.float64],
        ya: NDArray[np.float64],
        ys: NDArray[np.float64],
        start: Estimate | None,
    ) -> _Eval:
        key = tuple(float(v) for v in s)
        hit = self._cache.get(key)
        if hit is not None:
            return hit
        pts = self._all_points(np.asarray(s, dtype=float))
        core = self._inner._core.with_force_points(pts)
        ev = self._run(core, pts, ya, ys, start)
        if not ev.ok and start is not None:
            # A warm start from elsewhere can fail where a cold one succeeds (the
            # observability check at the start, an unstable branch): retry cold.
            cold = self._run(core, pts, ya, ys, None)
            if cold.ok or ev.est is None:
                ev = cold
        self._cache[key] = ev
        return ev

    def _run(
        self,
        core: _core.Estimator,
        pts: NDArray[np.float64],
        ya: NDArray[np.float64],
        ys: NDArray[np.float64],
        start: Estimate | None,
    ) -> _Eval:
        self._evaluations += 1
        try:
            e = core.estimate(ya, ys, start, moved_points=start is not None)
        except ConvergenceError as err:
            return _Eval(pts, None, np.zeros(0), math.inf, f"inner estimate at {pts} m: {err}")
        except ValueError as err:
            if not _is_inner_failure(err):
                raise
            return _Eval(pts, None, np.zeros(0), math.inf, f"inner estimate at {pts} m: {err}")
        r = self._residual(e)
        chi2 = float(r @ r) if e.converged else math.inf
        return _Eval(pts, e, r, chi2, "" if e.converged else "inner estimate not converged")

    def _jacobian(
        self,
        s: NDArray[np.float64],
        centre: _Eval,
        ya: NDArray[np.float64],
        ys: NDArray[np.float64],
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]] | None:
        """Central differences of the profiled residual and forces in each located s."""
        h = self.difference_step
        length = self._model.length
        assert centre.est is not None
        f0 = centre.est.forces.ravel()
        jr = np.zeros((centre.r.size, s.size))
        jf = np.zeros((f0.size, s.size))
        for j in range(s.size):

            def at(d: float, j: int = j) -> _Eval | None:
                t = s.copy()
                t[j] += d
                ev = self._solve(t, ya, ys, centre.est)
                return ev if ev.ok else None

            if s[j] + h <= length and s[j] - h >= 0.0:
                a, b = at(h), at(-h)
                if a is None or b is None:
                    return None
                assert a.est is not None and b.est is not None
                jr[:, j] = (a.r - b.r) / (2 * h)
                jf[:, j] = (a.est.forces.ravel() - b.est.forces.ravel()) / (2 * h)
            else:
                sign = -1.0 if s[j] + h > length else 1.0
                a, b = at(sign * h), at(sign * 2 * h)
                if a is None or b is None:
                    return None
                assert a.est is not None and b.est is not None
                jr[:, j] = sign * (-3 * centre.r + 4 * a.r - b.r) / (2 * h)
                fa, fb = a.est.forces.ravel(), b.est.forces.ravel()
                jf[:, j] = sign * (-3 * f0 + 4 * fa - fb) / (2 * h)
        return jr, jf

    def _refine(
        self,
        s0: NDArray[np.float64],
        start: Estimate | None,
        ya: NDArray[np.float64],
        ys: NDArray[np.float64],
    ) -> dict[str, Any]:
        """Projected Gauss-Newton with a trust region on the profiled residual from ``s0``."""
        lo, hi = self._lo, self._hi
        s = np.clip(s0, lo, hi)
        cur = self._solve(s, ya, ys, start)
        out: dict[str, Any] = {"s": s, "eval": cur, "converged": False, "iterations": 0}
        if not cur.ok:
            out["reason"] = cur.error or "inner estimate failed at the start"
            return out
        tol = self.location_tolerance
        width = self._hi - self._lo
        radius = width / self.starts  # trust region per location, m
        for it in range(1, self.max_location_iterations + 1):
            out["iterations"] = it
            jac = self._jacobian(s, cur, ya, ys)
            if jac is None:
                out["reason"] = f"an inner estimate next to s = {s} m failed"
                return out
            jr, jf = jac
            g = jr.T @ cur.r
            d_all = -np.linalg.lstsq(jr, cur.r, rcond=1e-12)[0]
            sd = _std(jr)
            # A bound is active when the minimum of the local model lies beyond it
            # by more than the tolerance (not for a minimum on the range end itself).
            beyond = tol + 1e-3 * np.where(np.isfinite(sd), sd, 0.0)
            at_lo = (s <= lo) & (g > 0) & (d_all < -beyond)
            at_hi = (s >= hi) & (g < 0) & (d_all > beyond)
            free = ~(at_lo | at_hi)
            out.update(jr=jr, jf=jf, free=free, active=~free)
            if not free.any():
                out["converged"] = True
                return out
            d_gn = -np.linalg.lstsq(jr[:, free], cur.r, rcond=1e-12)[0]
            optimality = float(np.linalg.norm(jr[:, free] @ d_gn))
            out["optimality"] = optimality
            if optimality < self.optimality_tolerance or np.all(np.abs(d_gn) <= tol):
                out["converged"] = True
                # Further Gauss-Newton steps while they lower the cost (at most 8):
                # for a zero residual each squares the error, so a noise-free
                # contact is located to the precision of the inner solves; for a
                # noisy one the first step lost in the solves' noise ends it.
                for _ in range(8):
                    if np.all(np.abs(d_gn) <= tol):
                        break
                    trial = s.copy()
                    trial[free] = np.clip(s[free] + d_gn, lo[free], hi[free])
                    if np.array_equal(trial, s):
                        break
                    ev = self._solve(trial, ya, ys, cur.est)
                    if not (ev.ok and ev.chi2 < cur.chi2):
                        break
                    nxt = self._jacobian(trial, ev, ya, ys)
                    if nxt is None:
                        break
                    s, cur = trial, ev
                    out.update(s=s, eval=cur, jr=nxt[0], jf=nxt[1])
                    d_gn = -np.linalg.lstsq(nxt[0][:, free], cur.r, rcond=1e-12)[0]
                return out
            accepted = False
            while np.any(radius[free] > tol):
                # The Gauss-Newton step, cut back to the trust region.
                d = d_gn * min(1.0, float(np.min(radius[free] / np.maximum(np.abs(d_gn), 1e-300))))
                trial = s.copy()
                trial[free] = np.clip(s[free] + d, lo[free], hi[free])
                if np.array_equal(trial, s):
                    break
                ev = self._solve(trial, ya, ys, cur.est)
                if ev.ok and ev.chi2 <= cur.chi2 * (1 + 1e-12) + 1e-14:
                    step = np.abs(trial - s)
                    s, cur = trial, ev
                    radius = np.minimum(np.maximum(radius, 2 * step), width)
                    accepted = True
                    break
                radius = radius / 4
            out["s"], out["eval"] = s, cur
            if not accepted:
                # No step lowers the cost from here: stationary to the precision of
                # the inner solves if the local model is already nearly at its minimum.
                if optimality < 10 * self.optimality_tolerance:
                    out["converged"] = True
                else:
                    out["reason"] = f"no step from s = {s} m lowers the profiled chi-square"
                return out
        out["reason"] = (
            f"no verified minimum within max_location_iterations = {self.max_location_iterations}"
        )
        return out

    def _grid(self) -> NDArray[np.float64]:
        axes = [
            lo + (np.arange(self.starts) + 0.5) * (hi - lo) / self.starts
            for lo, hi in zip(self._lo, self._hi)
        ]
        mesh = np.meshgrid(*axes, indexing="ij")
        return np.stack([g.ravel() for g in mesh], axis=1)

    # ---------------------------------------------------------------- public --

    def estimate(
        self,
        actuator_lengths: ArrayLike,
        sensor_lengths: ArrayLike,
        start: ContactEstimate | None = None,
        *,
        check: bool = True,
    ) -> ContactEstimate:
        """Locates the contacts and estimates forces and shape from one sample.

        Args:
            actuator_lengths: measured actuator length changes, m, shape (n_actuators,).
            sensor_lengths: measured sensor length changes, m, shape (n_sensors,).
            start: an earlier :class:`ContactEstimate` of this estimator: a local
                refinement from its locations, warm-started from its inner
                estimate (``search == "local"``); ``None``: starts over the
                ranges (``search == "global"``).
            check: with ``start``: also evaluate the profile on the start grid;
                if a grid point fits better than the local minimum (the contact
                jumped, or the start was a wrong minimum), the full search runs
                instead (``search == "global"``). False: the local refinement
                only (cheaper; a wrong local minimum then goes unnoticed).

        Returns:
            A :class:`ContactEstimate`; check its ``status``.

        Raises:
            ValueError: malformed measurements (shape, non-finite; named).
            rdsr.ConvergenceError: every start failed.
        """
        t0 = time.perf_counter()
        ya = np.asarray(actuator_lengths, dtype=float)
        ys = np.asarray(sensor_lengths, dtype=float)
        self._cache = {}
        self._evaluations = 0
        m = int(self._located.sum())
        if m == 0:
            ev = self._solve(np.zeros(0), ya, ys, None)
            if not ev.ok:
                raise ConvergenceError(f"solver did not converge: {ev.error}")
            return self._result(
                {
                    "s": np.zeros(0),
                    "eval": ev,
                    "converged": True,
                    "iterations": 0,
                    "jr": np.zeros((ev.r.size, 0)),
                    "jf": np.zeros((ev.est.forces.size, 0)),
                    "free": np.zeros(0, bool),
                    "active": np.zeros(0, bool),
                },
                [],
                "global",
                np.zeros((0, 0)),
                np.zeros(0),
                0,
                t0,
            )
        if start is not None:
            if (
                not isinstance(start, ContactEstimate)
                or start.located.shape != self._located.shape
                or not np.array_equal(start.located, self._located)
            ):
                raise ValueError(
                    "start: expected a ContactEstimate of an estimator with the same force points"
                )
            run = self._refine(start.locations, start.estimate, ya, ys)
            if not check:
                if not run["eval"].ok:
                    raise ConvergenceError(f"solver did not converge: {run.get('reason', '')}")
                return self._result(run, [], "local", np.zeros((0, m)), np.zeros(0), 0, t0)
            grid, evals, chi = self._profile_grid(ya, ys, run["eval"].est)
            failed = int(np.sum(~np.isfinite(chi)))
            if run["eval"].ok and not np.any(chi < run["eval"].chi2 * (1 - 1e-9) - 1e-12):
                return self._result(run, [], "local", grid, chi, failed, t0)
        else:
            grid, evals, chi = self._profile_grid(ya, ys, None)
        failed = int(np.sum(~np.isfinite(chi)))
        if failed == len(evals):
            raise ConvergenceError(
                f"solver did not converge: every one of {len(evals)} contact starts failed; "
                f"the first: {evals[0].error}"
            )
        shape = (self.starts,) * m
        cube = chi.reshape(shape)
        minima = []
        for idx in np.ndindex(*shape):
            v = cube[idx]
            if not math.isfinite(v):
                continue
            is_min = True
            for ax in range(m):
                for step in (-1, 1):
                    nb = list(idx)
                    nb[ax] += step
                    if 0 <= nb[ax] < self.starts and cube[tuple(nb)] < v:
                        is_min = False
            if is_min:
                minima.append((v, int(np.ravel_multi_index(idx, shape))))
        minima.sort()
        # Grid minima first, then the next best starts (a coarse grid can hide a
        # narrow minimum next to a flat stretch).
        chosen = [flat for _, flat in minima]
        chosen += [int(i) for i in np.argsort(chi) if np.isfinite(chi[i]) and int(i) not in chosen]
        runs = []
        for flat in chosen[: self.refinements]:
            runs.append(self._refine(grid[flat], evals[flat].est, ya, ys))
        good = [r for r in runs if r["eval"].ok]
        if not good:
            raise ConvergenceError(
                f"solver did not converge: no refinement succeeded: {runs[0].get('reason', '')}"
            )
        # The lowest chi-square wins; if that refinement did not converge, the
        # status says so (a converged but worse minimum is not passed off instead).
        good.sort(key=lambda r: (r["eval"].chi2, not r["converged"]))
        best = good[0]
        return self._result(best, good[1:], "global", grid, chi, failed, t0)

    def _profile_grid(
        self, ya: NDArray[np.float64], ys: NDArray[np.float64], first: Estimate | None
    ) -> tuple[NDArray[np.float64], list[_Eval], NDArray[np.float64]]:
        """The profiled chi-square on the start grid, each solve warm from the last."""
        grid = self._grid()
        evals: list[_Eval] = []
        prev = first
        for row in grid:
            ev = self._solve(row, ya, ys, prev)
            evals.append(ev)
            if ev.ok:
                prev = ev.est
        return grid, evals, np.array([e.grid_chi2 for e in evals])

    def _result(
        self,
        run: dict[str, Any],
        others: list[dict[str, Any]],
        search: str,
        grid: NDArray[np.float64],
        chi: NDArray[np.float64],
        failed: int,
        t0: float,
    ) -> ContactEstimate:
        ev: _Eval = run["eval"]
        e = ev.est
        assert e is not None
        s = np.asarray(run["s"], dtype=float)
        m = s.size
        k = e.forces.shape[0]
        jr = run.get("jr")
        jf = run.get("jf")
        reason = "" if run["converged"] else run.get("reason", "not converged")
        cov_s = np.full((m, m), np.nan)
        status_flat = bool(run.get("singular", False))
        if jr is not None and jf is not None and m > 0:
            # The curvature of the profile at the located point (for a point held
            # on its range end too: the status says so).
            if np.all(np.isfinite(_std(jr))):
                cov_s = np.linalg.inv(jr.T @ jr)
            else:
                status_flat = True
                cov_s = np.full((m, m), np.inf)
            jf_use = jf
        else:
            jf_use = np.zeros((3 * k, m))
        cov_f_fixed = np.asarray(e.force_covariance, dtype=float)
        if m and np.all(np.isfinite(cov_s)):
            cov_f = cov_f_fixed + jf_use @ cov_s @ jf_use.T
            cov_fs = jf_use @ cov_s
        else:
            cov_f = cov_f_fixed.copy() if not m else np.full_like(cov_f_fixed, np.nan)
            cov_fs = np.full((3 * k, m), np.nan)
        covariance = np.block([[cov_f, cov_fs], [cov_fs.T, cov_s]]) if m else cov_f
        loc_std = np.zeros(k)
        loc_std[self._located] = np.sqrt(np.clip(np.diag(cov_s), 0.0, None)) if m else 0.0
        chi2 = ev.chi2
        n_obs = int(ev.r.size)
        dof = int(e.degrees_of_freedom) - m
        n_par = n_obs - dof
        p = chi2_sf(chi2, dof)
        # Distinct alternatives: converged refinements farther than 1e-5 m (a hundred
        # times their convergence precision at least) in some location.
        alternatives: list[tuple[NDArray[np.float64], float]] = []
        for o in sorted(others, key=lambda r: r["eval"].chi2):
            so = np.asarray(o["s"], dtype=float)
            if not o["converged"]:
                continue
            if np.all(np.abs(so - s) <= 1e-5):
                continue
            if any(np.all(np.abs(so - a) <= 1e-5) for a, _ in alternatives):
                continue
            alternatives.append((so, float(o["eval"].chi2)))
        # A location more than 2 std away (a refined minimum or a grid start) that
        # fits within ambiguity_chi2: the profile is not the quadratic its std
        # describes, and the data allow a location elsewhere.
        rival: tuple[NDArray[np.float64], float, str] | None = None
        if m:
            sd_l = loc_std[self._located]
            cands = [(a, c, "another minimum") for a, c in alternatives]
            cands += [(g, float(c), "a start") for g, c in zip(grid, chi) if np.isfinite(c)]
            for pt, c, what in sorted(cands, key=lambda t: t[1]):
                far = np.any(np.abs(np.asarray(pt) - s) > 2 * sd_l + 1e-5)
                if c - chi2 < self.ambiguity_chi2 and far:
                    rival = (np.asarray(pt), c, what)
                    break
        status = "ok"
        wide = m > 0 and bool(np.any(loc_std[self._located] > 0.5 * (self._hi - self._lo)))
        if m and (status_flat or wide):
            status = "flat"
            reason = (
                f"location std {loc_std[self._located]} m against ranges of "
                f"{self._hi - self._lo} m: the data do not locate the contact (e.g. no force "
                "acts, or the sensors do not see the range)"
            )
        elif not run["converged"]:
            status = "not_converged"
        elif not math.isnan(p) and p < self._inner._core.misfit_p_value:
            status = "misfit"
            reason = (
                f"chi2 = {chi2:.4g} at {dof} degrees of freedom (p = {p:.3g} < misfit_p_value = "
                f"{self._inner._core.misfit_p_value:g}): the hypothesis does not explain the data"
            )
        elif rival is not None:
            status = "ambiguous"
            reason = (
                f"the profiled chi-square at {rival[0]} m ({rival[1]:.4g}, {rival[2]}) is within "
                f"ambiguity_chi2 = {self.ambiguity_chi2} of the minimum's {chi2:.4g} although more "
                "than 2 standard deviations away: the data allow a location elsewhere"
            )
        elif m and bool(np.any(run.get("active", np.zeros(m, bool)))):
            status = "at_boundary"
            act = run["active"]
            reason = (
                f"located point(s) {s[act]} m on their range end with the profiled chi-square "
                "still falling outwards: the best location may lie outside the range"
            )
        elif failed:
            status = "search_incomplete"
            reason = f"{failed} of {len(chi)} starts failed"
        elif e.status in ("unobservable", "bound_active"):
            status = e.status
            reason = f"the inner estimate is {e.status!r}"
        return ContactEstimate(
            status=status,
            reason=reason,
            force_points=self._all_points(s),
            located=self._located.copy(),
            location_std=loc_std,
            forces=np.asarray(e.forces, dtype=float),
            force_covariance=cov_f,
            covariance=covariance,
            estimate=e,
            chi2=chi2,
            degrees_of_freedom=dof,
            p_value=p,
            n_observations=n_obs,
            n_parameters=n_par,
            aic=chi2 + 2 * n_par,
            bic=chi2 + n_par * math.log(n_obs) if n_obs > 0 else math.nan,
            alternatives=alternatives,
            search=search,
            starts=int(chi.size),
            failed_starts=failed,
            profile_points=grid,
            profile_chi2=chi,
            iterations=int(run["iterations"]),
            evaluations=self._evaluations,
            elapsed_s=time.perf_counter() - t0,
        )


class ContactTracker:
    """Follows contacts that slide: each sample refines the last good locations.

    The first sample (and any after a sample whose local refinement fails or
    ends in a status other than ``"ok"``, ``"ambiguous"``, ``"unobservable"``
    or ``"bound_active"``) runs the full search over the ranges (``search ==
    "global"``); the others refine the last locations (``search == "local"``),
    and with ``check`` (default) also evaluate the profile on the start grid:
    a grid point that fits better than the refined location sends the sample
    to the full search, and a grid point that fits nearly as well far away
    makes it ``"ambiguous"`` (as in the full search; other minima are not
    refined). With ``check=False`` neither is looked at.

    Args:
        estimator: the :class:`ContactEstimator` (ranges and settings).
        check: the grid check of every local result (``starts`` inner estimates
            per sample more; False: cheaper, but a wrong local minimum is kept).
    """

    _GOOD = ("ok", "ambiguous", "unobservable", "bound_active")

    def __init__(self, estimator: ContactEstimator, *, check: bool = True) -> None:
        if not isinstance(estimator, ContactEstimator):
            raise TypeError(
                f"estimator: expected rdsr.ContactEstimator, got {type(estimator).__name__}"
            )
        self._estimator = estimator
        self.check = bool(check)
        self._last: ContactEstimate | None = None

    def update(self, actuator_lengths: ArrayLike, sensor_lengths: ArrayLike) -> ContactEstimate:
        """Estimates one sample (length changes in m, as :meth:`ContactEstimator.estimate`)."""
        est = self._estimator
        result: ContactEstimate | None = None
        if self._last is not None:
            try:
                result = est.estimate(
                    actuator_lengths, sensor_lengths, start=self._last, check=self.check
                )
            except ConvergenceError:
                result = None
            if result is not None and result.status not in self._GOOD:
                result = None
        if result is None:
            self._last = None
            result = est.estimate(actuator_lengths, sensor_lengths)
        self._last = result if result.status in self._GOOD else None
        return result

    def reset(self) -> None:
        """Forgets the last estimate: the next sample searches the whole ranges."""
        self._last = None

    @property
    def estimator(self) -> ContactEstimator:
        """The contact estimator."""
        return self._estimator


@dataclass(frozen=True)
class ContactComparison:
    """Load hypotheses fitted to one sample, ranked by an information criterion.

    Attributes:
        results: each hypothesis' :class:`ContactEstimate`, by name.
        criterion: ``"bic"`` or ``"aic"``.
        preferred: the name with the lowest criterion.
        weights: ``exp(-delta/2)`` normalised over the hypotheses (delta: the
            criterion minus the lowest; with BIC an approximation of the
            posterior probability of each hypothesis under equal priors).
    """

    results: dict[str, ContactEstimate]
    criterion: str
    preferred: str
    weights: dict[str, float]

    def table(self) -> str:
        """A plain-text table: name, status, chi2, dof, parameters, AIC, BIC, weight."""
        lines = [
            f"{'hypothesis':<14} {'status':<16} {'chi2':>10} {'dof':>4} {'k':>3} "
            f"{'AIC':>10} {'BIC':>10} {'weight':>8}  points (m)"
        ]
        for name, r in self.results.items():
            pts = ", ".join(f"{s:.4f}" for s in r.force_points)
            w = self.weights[name]
            lines.append(
                f"{name:<14} {r.status:<16} {r.chi2:>10.4g} {r.degrees_of_freedom:>4} "
                f"{r.n_parameters:>3} {r.aic:>10.4g} {r.bic:>10.4g} {w:>8.3f}  {pts}"
            )
        return "\n".join(lines)


def default_hypotheses(model: Model, lo: float | None = None) -> dict[str, list[ContactPoint]]:
    """``tip`` (a tip load), ``contact`` (one contact in ``[lo, length]``) and
    ``two_contacts`` (one in each half of ``[lo, length]``); ``lo`` defaults to a
    quarter of the length (m)."""
    length = model.length
    a = 0.25 * length if lo is None else float(lo)
    mid = 0.5 * (a + length)
    return {
        "tip": ["tip"],
        "contact": [Contact(between=(a, length))],
        "two_contacts": [Contact(between=(a, mid)), Contact(between=(mid, length))],
    }


def compare_contact_models(
    model: Model,
    actuator_lengths: ArrayLike,
    sensor_lengths: ArrayLike,
    hypotheses: Mapping[str, Sequence[ContactPoint]] | None = None,
    *,
    criterion: str = "bic",
    **settings: Any,
) -> ContactComparison:
    """Fits each load hypothesis to one sample and ranks them.

    Args:
        model: the robot.
        actuator_lengths, sensor_lengths: one sample of length changes, m.
        hypotheses: name -> force points (fixed arc lengths, ``"tip"`` and
            :class:`Contact` ranges); default :func:`default_hypotheses`.
        criterion: ``"bic"`` (default: ``chi2 + k ln n``) or ``"aic"``
            (``chi2 + 2 k``), k estimated parameters, n weighted rows.
        **settings: settings of :class:`ContactEstimator` (and so of
            :class:`rdsr.Estimator`), the same for every hypothesis.

    Returns:
        A :class:`ContactComparison`. A hypothesis whose estimate fails is left
        out (an error if all fail).
    """
    if criterion not in ("bic", "aic"):
        raise ValueError(f"criterion: expected 'bic' or 'aic', got {criterion!r}")
    hyps = default_hypotheses(model) if hypotheses is None else dict(hypotheses)
    if not hyps:
        raise ValueError("hypotheses: expected at least one hypothesis")
    results: dict[str, ContactEstimate] = {}
    errors: dict[str, str] = {}
    for name, points in hyps.items():
        try:
            results[name] = ContactEstimator(model, points, **settings).estimate(
                actuator_lengths, sensor_lengths
            )
        except ConvergenceError as err:
            errors[name] = str(err)
    if not results:
        raise ConvergenceError(f"solver did not converge: every hypothesis failed: {errors}")
    values = {n: (r.bic if criterion == "bic" else r.aic) for n, r in results.items()}
    best = min(values, key=lambda n: values[n])
    w = {n: math.exp(-0.5 * (v - values[best])) for n, v in values.items()}
    total = sum(w.values())
    return ContactComparison(
        results=results,
        criterion=criterion,
        preferred=best,
        weights={n: v / total for n, v in w.items()},
    )
