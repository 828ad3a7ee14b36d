"""Simulation studies of the estimator (METHOD.md section 7).

:func:`noise_study` is the paper's noise protocol: a known force, given in the
local frame of its point at the loaded shape, is applied in a forward solve;
the sensor length changes get uniform errors in ``[-ds, ds]``; the estimator,
started from the zero-force solution, recovers the force; the spread of the
estimates per local axis is the result. :func:`paper_noise_study` runs it for
the paper's cases (2 N along x_l and z_l at the tip of S4 and S5) and
:func:`format_paper_noise_study` prints it beside the paper's figures.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rdsr._core import ConvergenceError, StaticSolution
from rdsr.estimation import Estimator
from rdsr.model import ArcLength, Model, PointForce
from rdsr.paper import (
    CONFIGURATIONS,
    NOISE_STUDY_DS,
    NOISE_STUDY_FORCE,
    NOISE_STUDY_REPORTED,
)

#: Local axes in the order of every (3,) local vector.
AXES = ("xl", "yl", "zl")

Row = dict[str, Union[float, int, str]]


def _arc_length(model: Model, at: ArcLength) -> float:
    if at == "tip":
        return model.length
    if isinstance(at, str):
        raise ValueError(f"at: expected an arc length in m or 'tip', got {at!r}")
    x = float(at)
    if not (math.isfinite(x) and 0.0 <= x <= model.length):
        raise ValueError(f"at: arc length {x} m lies outside the backbone [0, {model.length}] m")
    return x


def _local3(name: str, value: ArrayLike) -> NDArray[np.float64]:
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: expected 3 finite numbers (N, local frame), got {value!r}")
    return arr


def solve_local_force(
    model: Model,
    actuation: ArrayLike,
    force_local: ArrayLike,
    at: ArcLength = "tip",
    *,
    max_iterations: int = 30,
    tolerance: float = 1e-12,
) -> tuple[StaticSolution, NDArray[np.float64]]:
    """Forward statics with a force given in the local frame of its point *at the loaded shape*.

    The global direction is found by fixed-point iteration: solve with the
    force rotated by the point's current frame, re-read the frame, repeat
    until the applied global force changes by less than
    ``tolerance * (1 + |force_local|)`` N (each solve warm-starts from the last).

    Args:
        model: the robot.
        actuation: as :meth:`rdsr.Model.solve` (length changes in m / tensions in N).
        force_local: the force in the local frame (x_l tangent), N, shape (3,).
        at: arc length of the force point, m, or ``"tip"``.
        max_iterations: fixed-point iterations.
        tolerance: relative tolerance on the applied force.

    Returns:
        The loaded solution and the applied force, N, global frame, shape (3,).

    Raises:
        rdsr.ConvergenceError: a forward solve failed, or the direction did not
            settle within ``max_iterations``.
    """
    x = _arc_length(model, at)
    fl = _local3("force_local", force_local)
    sol = model.solve(actuation)
    force = sol.frames([x])[0, :3, :3] @ fl
    change = math.inf
    for _ in range(max_iterations):
        sol = model.solve(actuation, [PointForce(x, force)], start=sol)
        new = sol.frames([x])[0, :3, :3] @ fl
        change = float(np.linalg.norm(new - force))
        if change <= tolerance * (1.0 + float(np.linalg.norm(fl))):
            return sol, force
        force = new
    err = ConvergenceError(
        f"solve_local_force: the force direction did not settle in {max_iterations} "
        f"iterations (last change {change:.3e} N)"
    )
    err.reason = "force direction did not settle"
    err.iterations = max_iterations
    err.residual_norm = change
    raise err


def noise_study(
    model: Model,
    rod_lengths: ArrayLike,
    force_local: ArrayLike,
    at: ArcLength = "tip",
    ds: Sequence[float] = NOISE_STUDY_DS,
    trials: int = 200,
    seed: int = 0,
) -> list[Row]:
    """The paper's simulated noise study (METHOD.md section 7) for one configuration and force.

    1. Forward-solve ``model`` at the absolute rod readings ``rod_lengths`` (m)
       with ``force_local`` (N) at ``at``, given in the local frame of that
       point at the loaded shape (:func:`solve_local_force`).
    2. Per error bound ``d`` in ``ds`` (m) and per trial: add independent
       uniform errors in ``[-d, d]`` to the sensor length changes (actuator
       lengths stay exact) and estimate the force at ``at`` from the
       zero-force solution (no warm start), with the free force model, no
       prior and ``sensor_sigma = d / sqrt(3)`` (the standard deviation of that
       uniform error; with equal weights it changes only the reported
       covariance, not the estimate).
    3. Express each estimate in the true loaded local frame and compare it
       with ``force_local``.

    Noise comes from ``numpy.random.default_rng(seed)``: one draw ``u`` of
    shape (trials, n_sensors), uniform in [-1, 1], scaled by each bound ``d``
    (common random numbers: the rows differ by ``d`` alone). A trial whose
    estimate raises ``ValueError`` or :class:`rdsr.ConvergenceError` counts as
    a failure and is left out of the statistics.

    Returns:
        One dict per bound, in the order of ``ds``, with keys ``ds`` (m),
        ``trials``, ``failures``, ``mean_error_xl``/``_yl``/``_zl`` (mean of
        estimate minus truth, N), ``std_xl``/``_yl``/``_zl`` (sample standard
        deviation of the estimates, N), ``rms_error`` (root mean square of the
        error norm, N) and ``predicted_std_xl``/``_yl``/``_zl`` (the
        estimator's linearised posterior std at the noise-free measurements
        for this ``sensor_sigma``, N). Statistics with too few successful
        trials are NaN.
    """
    if isinstance(trials, bool) or not isinstance(trials, (int, np.integer)) or trials < 1:
        raise ValueError(f"trials: expected an integer >= 1, got {trials!r}")
    bounds = [float(d) for d in ds]
    for i, d in enumerate(bounds):
        if not (math.isfinite(d) and d > 0.0):
            raise ValueError(f"ds[{i}]: expected a positive error bound in m, got {d}")
    x = _arc_length(model, at)
    fl = _local3("force_local", force_local)
    truth, _ = solve_local_force(model, model.actuation_from_rod_lengths(rod_lengths), fl, x)
    r_true = truth.frames([x])[0, :3, :3]
    ya, ys = truth.actuator_lengths, truth.sensor_lengths
    unit = np.random.default_rng(seed).uniform(-1.0, 1.0, size=(int(trials), ys.shape[0]))
    rows: list[Row] = []
    for d in bounds:
        estimator = Estimator(model, force_points=[x], sensor_sigma=d / math.sqrt(3.0))
        try:
            predicted = estimator.estimate(ya, ys).force_std_local[0]
        except (ValueError, ConvergenceError):
            predicted = np.full(3, np.nan)
        errors = []
        failures = 0
        for u in unit:
            noisy = ys + d * u
            try:
                e = estimator.estimate(ya, noisy)
            except (ValueError, ConvergenceError):
                failures += 1
                continue
            errors.append(r_true.T @ e.forces[0] - fl)
        err = np.array(errors).reshape(-1, 3)
        n = len(err)
        mean = err.mean(axis=0) if n else np.full(3, np.nan)
        std = err.std(axis=0, ddof=1) if n > 1 else np.full(3, np.nan)
        rms = math.sqrt(float(np.mean(np.sum(err**2, axis=1)))) if n else math.nan
        row: Row = {"ds": d, "trials": int(trials), "failures": failures}
        row.update({f"mean_error_{a}": float(v) for a, v in zip(AXES, mean)})
        row.update({f"std_{a}": float(v) for a, v in zip(AXES, std)})
        row["rms_error"] = rms
        row.update({f"predicted_std_{a}": float(v) for a, v in zip(AXES, predicted)})
        rows.append(row)
    return rows


def paper_noise_study(trials: int = 200, seed: int = 0, model: Model | None = None) -> list[Row]:
    """:func:`noise_study` for the paper's four cases: 2 N along x_l and along
    z_l at the tip of S4 and of S5, ds = 0.2, 0.6, 1.0 mm (bundled paper robot
    unless ``model`` is given). Each row also has ``configuration`` and
    ``axis`` (``"x_l"`` or ``"z_l"``, the loaded axis)."""
    model = Model.paper() if model is None else model
    out: list[Row] = []
    for config, axis in NOISE_STUDY_REPORTED:
        force = np.zeros(3)
        force[0 if axis == "x_l" else 2] = NOISE_STUDY_FORCE
        rows = noise_study(
            model, CONFIGURATIONS[config], force, "tip", NOISE_STUDY_DS, trials, seed
        )
        out.extend({"configuration": config, "axis": axis, **row} for row in rows)
    return out


def format_paper_noise_study(rows: Sequence[dict[str, Any]]) -> str:
    """The rows of :func:`paper_noise_study` as a text table beside the paper's figures.

    The paper reports one sigma per case without saying of which component;
    it is printed beside our per-axis standard deviations and the root mean
    square of the error norm.
    """
    trials = rows[0]["trials"] if rows else 0
    xyz = f"{'x_l':>6} {'y_l':>6} {'z_l':>6}"
    lines = [
        f"Noise study (METHOD.md section 7): {NOISE_STUDY_FORCE:g} N at the tip along the "
        "loaded local axis (case), uniform sensor error in [-ds, ds],",
        f"{trials} trials per row, estimator (free model, no prior) started from the "
        "zero-force solution. Errors in the true loaded tip frame, N.",
        "",
        f"{'case':10} {'ds':>4} | {'mean error':^20} | {'std':^20} | {'predicted std':^20} |"
        f" {'rms':>6} | {'fail':>4} | paper",
        f"{'':10} {'[mm]':>4} | {xyz} | {xyz} | {xyz} | {'|e|':>6} | {'':4} | sigma",
    ]

    def cells(prefix: str, r: dict[str, Any]) -> str:
        return " ".join(f"{r[prefix + a]:6.3f}" for a in AXES)

    for r in rows:
        case = f"{r['configuration']} {r['axis']}"
        qualifier, value = NOISE_STUDY_REPORTED[(r["configuration"], r["axis"])]
        lines.append(
            f"{case:10} {r['ds'] * 1e3:4.1f} | {cells('mean_error_', r)} | {cells('std_', r)} | "
            f"{cells('predicted_std_', r)} | {r['rms_error']:6.3f} | {r['failures']:4d} | "
            f"{qualifier} {value:g} N"
        )
    return "\n".join(lines)
