"""Estimation (docs/method.md M10) from Python: round trips, force models, prior,
sensor mask, bad input, the tracker and the noise study.

The reference of every round trip is the forward solve that produced the
measurements: noise-free, the estimator must return its force and shape. Its
outer iteration stops when a step falls below 1e-8 (1 + |p|) or the cost stops
falling, from a cost that is quadratic in the force error, so 1e-6 N and
1e-6 m are loose bounds on what is left.
"""

from __future__ import annotations

import re
import threading

import numpy as np
import pytest

import rdsr
from conftest import cantilever_toml
from rdsr.paper import CONFIGURATIONS
from rdsr.study import AXES, noise_study, solve_local_force

S3 = CONFIGURATIONS["S3"]
S5 = CONFIGURATIONS["S5"]
S6 = CONFIGURATIONS["S6"]
S7 = CONFIGURATIONS["S7"]
MASKED = (2, 7, 13)


def simulate(
    model: rdsr.Model, rods: tuple[float, ...], loads: list[rdsr.PointForce]
) -> rdsr.StaticSolution:
    return model.solve(model.actuation_from_rod_lengths(rods), loads)


@pytest.fixture(scope="module")
def s7_tip(paper: rdsr.Model) -> tuple[np.ndarray, rdsr.StaticSolution]:
    force = np.array([0.5, -1.0, 1.5])
    return force, simulate(paper, S7, [rdsr.PointForce("tip", force)])


# ------------------------------------------------------------ round trips ----


def test_noise_free_round_trip_on_s7_recovers_force_and_shape(
    paper: rdsr.Model, s7_tip: tuple[np.ndarray, rdsr.StaticSolution]
) -> None:
    force, truth = s7_tip
    est = rdsr.Estimator(paper, force_points=("tip",))
    e = est.estimate(truth.actuator_lengths, truth.sensor_lengths)
    assert isinstance(e, rdsr.Estimate)
    assert e.converged is True
    assert isinstance(e.iterations, int) and 1 <= e.iterations <= 40
    np.testing.assert_allclose(e.forces, [force], rtol=0, atol=1e-6)
    # The local force is the global one in the tip frame of the (estimated) shape.
    tip_frame = truth.frames([paper.length])[0, :3, :3]
    np.testing.assert_allclose(e.forces_local, [tip_frame.T @ force], rtol=0, atol=1e-6)
    # Shape: the backbone of the estimate is the simulated one.
    xs = np.linspace(0.0, paper.length, 21)
    sol = e.solution
    assert isinstance(sol, rdsr.StaticSolution)
    np.testing.assert_allclose(sol.positions(xs), truth.positions(xs), rtol=0, atol=1e-6)
    np.testing.assert_allclose(sol.tip_position, truth.tip_position, rtol=0, atol=1e-6)
    np.testing.assert_allclose(sol.frames(xs), truth.frames(xs), rtol=0, atol=1e-6)
    np.testing.assert_allclose(sol.q, e.q, rtol=0, atol=0)
    np.testing.assert_allclose(e.u, truth.u, rtol=0, atol=1e-5)
    np.testing.assert_allclose(sol.u, e.u, rtol=0, atol=0)
    np.testing.assert_allclose(sol.actuator_lengths, truth.actuator_lengths, rtol=0, atol=1e-10)
    np.testing.assert_allclose(sol.sensor_lengths, truth.sensor_lengths, rtol=0, atol=1e-9)
    np.testing.assert_allclose(e.sensor_residuals, 0.0, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(e.actuator_length_errors, np.zeros(6))
    assert e.cost < 1e-10


def test_estimate_outputs_have_documented_shapes(
    paper: rdsr.Model, s7_tip: tuple[np.ndarray, rdsr.StaticSolution]
) -> None:
    _, truth = s7_tip
    e = rdsr.Estimator(paper, force_points=("tip", 0.16)).estimate(
        truth.actuator_lengths, truth.sensor_lengths
    )
    for name, shape in [
        ("forces", (2, 3)),
        ("forces_local", (2, 3)),
        ("force_covariance", (6, 6)),
        ("force_std_local", (2, 3)),
        ("information_local", (2, 3)),
        ("q", (18,)),
        ("u", (6,)),
        ("actuator_length_errors", (6,)),
        ("sensor_residuals", (18,)),
        ("force_points", (2,)),
    ]:
        value = getattr(e, name)
        assert isinstance(value, np.ndarray), name
        assert value.shape == shape, name
        assert value.dtype == np.float64, name
    assert e.observability is None
    np.testing.assert_array_equal(e.force_points, [paper.length, 0.16])
    assert e.force_model == "free"
    assert e.model_name == "rdsr_2module"
    assert isinstance(e.cost, float) and isinstance(e.estimate_time_s, float)
    assert e.estimate_time_s > 0.0
    # The covariance is symmetric positive definite, and its per-point blocks in
    # the local frames have the reported standard deviations on their diagonals.
    c = e.force_covariance
    np.testing.assert_allclose(c, c.T, rtol=0, atol=1e-12 * np.abs(c).max())
    assert np.all(np.linalg.eigvalsh(c) > 0.0)
    frames = e.solution.frames(e.force_points)[:, :3, :3]
    for k, r in enumerate(frames):
        local = r.T @ c[3 * k : 3 * k + 3, 3 * k : 3 * k + 3] @ r
        np.testing.assert_allclose(e.force_std_local[k], np.sqrt(np.diag(local)), rtol=1e-9)
    assert np.all(e.information_local > 0.0)
    assert "rdsr_2module" in repr(e) and "Estimator(" in repr(rdsr.Estimator(paper))


def test_round_trip_with_two_force_points(paper: rdsr.Model) -> None:
    f_tip, f_mid = np.array([0.4, 0.5, 1.0]), np.array([-0.2, -1.0, 0.6])
    truth = simulate(paper, S7, [rdsr.PointForce("tip", f_tip), rdsr.PointForce(0.16, f_mid)])
    e = rdsr.Estimator(paper, force_points=["tip", 0.16]).estimate(
        truth.actuator_lengths, truth.sensor_lengths
    )
    np.testing.assert_allclose(e.forces, [f_tip, f_mid], rtol=0, atol=1e-6)


def test_warm_start_gives_the_same_estimate(
    paper: rdsr.Model, s7_tip: tuple[np.ndarray, rdsr.StaticSolution]
) -> None:
    force, truth = s7_tip
    est = rdsr.Estimator(paper)
    cold = est.estimate(truth.actuator_lengths, truth.sensor_lengths)
    again = est.estimate(truth.actuator_lengths, truth.sensor_lengths, start=cold)
    assert again.iterations <= cold.iterations
    np.testing.assert_allclose(again.forces, [force], rtol=0, atol=1e-6)
    # An estimate of another estimator with the same model and settings may start it too.
    other = rdsr.Estimator(paper).estimate(truth.actuator_lengths, truth.sensor_lengths, cold)
    np.testing.assert_allclose(other.forces, [force], rtol=0, atol=1e-6)


# -------------------------------------------------------- force models ----


def test_orthogonal_model_recovers_a_force_orthogonal_to_the_loaded_tangent(
    paper: rdsr.Model,
) -> None:
    # A force with no x_l component in the tip frame of the loaded shape.
    actuation = paper.actuation_from_rod_lengths(S7)
    truth, force = solve_local_force(paper, actuation, [0.0, 0.8, -1.2])
    tangent = truth.frames([paper.length])[0, :3, 0]
    assert abs(force @ tangent) < 1e-9
    est = rdsr.Estimator(paper, force_model="orthogonal")
    assert est.force_model == "orthogonal"
    e = est.estimate(truth.actuator_lengths, truth.sensor_lengths)
    assert e.force_model == "orthogonal"
    np.testing.assert_allclose(e.forces, [force], rtol=0, atol=1e-6)
    np.testing.assert_allclose(e.forces_local, [[0.0, 0.8, -1.2]], rtol=0, atol=1e-6)
    # The model has no tangential freedom: no posterior spread along x_l.
    assert e.force_std_local[0, 0] < 1e-6 * e.force_std_local[0, 1:].min()


def test_orthogonal_model_is_biased_by_a_tangential_component(paper: rdsr.Model) -> None:
    truth, force = solve_local_force(paper, paper.actuation_from_rod_lengths(S7), [1.0, 0.8, -1.2])
    biased = rdsr.Estimator(paper, force_model="orthogonal").estimate(
        truth.actuator_lengths, truth.sensor_lengths
    )
    free = rdsr.Estimator(paper).estimate(truth.actuator_lengths, truth.sensor_lengths)
    np.testing.assert_allclose(free.forces, [force], rtol=0, atol=1e-6)
    # The orthogonal fit cannot explain the data: a biased force, a residual left.
    assert np.linalg.norm(biased.forces[0] - force) > 0.3
    assert biased.cost > 1e-6


# ------------------------------------------------------------------ prior ----


def test_prior_holds_the_unobservable_tangent_of_the_straight_arm(paper: rdsr.Model) -> None:
    # Straight S6: a tip force along the backbone is carried by the length-locked
    # rods, so the sensors barely see it (gravity leaves a weak observability).
    f_true = np.array([0.0, 0.8, -0.6])
    truth = simulate(paper, S6, [rdsr.PointForce("tip", f_true)])
    sigma = 2.0
    est = rdsr.Estimator(paper, force_prior_sigma=sigma)
    assert est.force_prior_sigma == sigma
    e = est.estimate(truth.actuator_lengths, truth.sensor_lengths)
    obs = e.observability
    assert obs is not None and obs.shape == (1, 3)
    # Tangential: posterior std near the prior's, observability near 0.
    assert e.force_std_local[0, 0] == pytest.approx(sigma, rel=0.1)
    assert obs[0, 0] < 0.15
    assert abs(e.forces_local[0, 0]) < 0.1 * sigma
    # Lateral: observed; the prior shrinks them by about posterior/prior variance.
    assert np.all(obs[0, 1:] > 0.98)
    np.testing.assert_allclose(e.forces_local[0, 1:], f_true[1:], rtol=0, atol=0.03)
    # Definition: observability = 1 - posterior variance / prior variance.
    np.testing.assert_allclose(obs, 1.0 - e.force_std_local**2 / sigma**2, rtol=0, atol=1e-12)


# ------------------------------------------------------ bounds and cones ----


def test_force_cone_and_rod_force_box_are_respected(
    paper: rdsr.Model, s7_tip: tuple[np.ndarray, rdsr.StaticSolution]
) -> None:
    force, truth = s7_tip  # |force| = 1.87 N
    fmax = 1.2
    est = rdsr.Estimator(paper, max_force=fmax)
    assert est.max_force == fmax
    e = est.estimate(truth.actuator_lengths, truth.sensor_lengths)
    # The cone is active: the fit lies on it (the core's cone solver meets it to 1e-6 N).
    assert np.linalg.norm(e.forces[0]) == pytest.approx(fmax, abs=1e-6)
    assert e.cost > 1e-6
    # A loose cone changes nothing.
    loose = rdsr.Estimator(paper, max_force=10.0).estimate(
        truth.actuator_lengths, truth.sensor_lengths
    )
    np.testing.assert_allclose(loose.forces, [force], rtol=0, atol=1e-6)
    # Rod forces boxed tighter than the true ones stay inside the box.
    lim = 0.8 * float(np.abs(truth.u).max())
    boxed = rdsr.Estimator(paper, actuator_force_limits=(-lim, lim))
    assert boxed.actuator_force_limits == (-lim, lim)
    u = boxed.estimate(truth.actuator_lengths, truth.sensor_lengths).u
    assert np.all(np.abs(u) <= lim * (1 + 1e-4)), u


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"max_force": -1.0}, "max_force`: must be a positive number of N or None"),
        ({"max_force": np.inf}, "max_force`: must be a positive number of N or None"),
        ({"actuator_force_limits": (1.0, -1.0)}, "actuator_force_limits`: must be finite"),
        ({"actuator_force_limits": (1.0,)}, "actuator_force_limits: expected (min, max) in N"),
        ({"actuator_force_limits": "ab"}, "actuator_force_limits: expected (min, max) in N"),
    ],
)
def test_bad_bounds(paper: rdsr.Model, kwargs: dict[str, object], message: str) -> None:
    with pytest.raises(ValueError, match=re.escape(message)):
        rdsr.Estimator(paper, **kwargs)  # type: ignore[arg-type]


# ------------------------------------------------------------ sensor mask ----


def test_masked_sensors_may_hold_nan(
    paper: rdsr.Model, s7_tip: tuple[np.ndarray, rdsr.StaticSolution]
) -> None:
    force, truth = s7_tip
    mask = np.ones(18, dtype=bool)
    mask[list(MASKED)] = False
    est = rdsr.Estimator(paper, sensor_mask=mask)
    np.testing.assert_array_equal(est.sensor_mask, mask)
    ys = truth.sensor_lengths.copy()
    ys[list(MASKED)] = np.nan  # broken sensors
    e = est.estimate(truth.actuator_lengths, ys)
    np.testing.assert_allclose(e.forces, [force], rtol=0, atol=1e-6)
    assert np.array_equal(np.isnan(e.sensor_residuals), ~mask)
    # Fewer sensors, less information: the posterior is wider than with all 18.
    full = rdsr.Estimator(paper).estimate(truth.actuator_lengths, truth.sensor_lengths)
    assert np.all(e.force_std_local >= full.force_std_local * (1 - 1e-9))
    # A NaN in a sensor that is not masked is still an error, naming it.
    ys[3] = np.nan
    with pytest.raises(ValueError, match=re.escape("entries [3] are not finite")):
        est.estimate(truth.actuator_lengths, ys)


# -------------------------------------------------------------- bad input ----


@pytest.mark.parametrize(
    ("actuator_lengths", "sensor_lengths", "message"),
    [
        (np.zeros(5), np.zeros(18), "actuator_lengths: expected shape (6,), got (5,)"),
        (np.zeros((2, 3)), np.zeros(18), "actuator_lengths: expected shape (6,), got (2, 3)"),
        (np.zeros(6), np.zeros(17), "sensor_lengths: expected shape (18,), got (17,)"),
        (np.zeros(6), np.zeros((2, 9)), "sensor_lengths: expected shape (18,), got (2, 9)"),
        (np.zeros(6), 0.0, "sensor_lengths: expected shape (18,), got ()"),
        (np.zeros(6), ["a"] * 18, "sensor_lengths: expected an array of floats"),
        ([0, np.nan, 0, np.inf, 0, 0], np.zeros(18), "`actuator_lengths`: entries [1, 3]"),
        (
            np.zeros(6),
            [0.0] * 4 + [np.inf] + [0.0] * 6 + [np.nan] + [0.0] * 6,
            "`sensor_lengths`: entries [4, 11] are not finite",
        ),
    ],
)
def test_bad_measurements(
    paper: rdsr.Model, actuator_lengths: object, sensor_lengths: object, message: str
) -> None:
    est = rdsr.Estimator(paper)
    with pytest.raises(ValueError, match=re.escape(message)):
        est.estimate(actuator_lengths, sensor_lengths)
    tracker = rdsr.Tracker(est)
    with pytest.raises(ValueError, match=re.escape(message)):
        tracker.update(actuator_lengths, sensor_lengths)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"force_points": [0.5]}, "force_points`: 0.5 m lies outside the backbone [0, 0.33"),
        ({"force_points": [-0.01]}, "force_points`: -0.01 m lies outside the backbone"),
        ({"force_points": ["tip", 0.4]}, "force_points`: 0.4 m lies outside the backbone"),
        ({"force_points": ["middle"]}, "force_points[0]: expected an arc length in m or 'tip'"),
        ({"force_points": [0.1, None]}, "force_points[1]: expected an arc length in m or 'tip'"),
        ({"force_points": [np.nan]}, "force_points[0]: must be a finite arc length"),
        ({"force_points": []}, "force_points: expected at least one"),
        ({"sensor_sigma": 0.0}, "sensor_sigma`: must be a positive number of m, got 0"),
        ({"sensor_sigma": np.nan}, "sensor_sigma`: must be a positive number of m"),
        ({"actuator_sigma": -1e-4}, "actuator_sigma`: must be a positive number of m or None"),
        ({"force_prior_sigma": 0.0}, "force_prior_sigma`: must be a positive number of N"),
        ({"force_model": "normal"}, 'force_model`: expected "free" or "orthogonal"'),
        ({"sensor_mask": np.ones(17, dtype=bool)}, "sensor_mask: expected shape (18,), got (17,)"),
        ({"sensor_mask": np.ones(18, dtype=int)}, "sensor_mask: expected booleans"),
        ({"max_iterations": 0}, "max_iterations: must be >= 1"),
        ({"max_time_s": -1.0}, "max_time_s: must be a finite number > 0"),
    ],
)
def test_bad_settings(paper: rdsr.Model, kwargs: dict[str, object], message: str) -> None:
    with pytest.raises(ValueError, match=re.escape(message)):
        rdsr.Estimator(paper, **kwargs)  # type: ignore[arg-type]


def test_bad_types(paper: rdsr.Model, cantilever: rdsr.Model) -> None:
    with pytest.raises(TypeError, match=r"model: expected rdsr\.Model"):
        rdsr.Estimator("paper")  # type: ignore[arg-type]
    with pytest.raises(TypeError, match=r"estimator: expected rdsr\.Estimator"):
        rdsr.Tracker(paper)  # type: ignore[arg-type]
    est = rdsr.Estimator(paper)
    with pytest.raises(TypeError, match="start"):
        est.estimate(np.zeros(6), np.zeros(18), start="not an estimate")  # type: ignore[arg-type]


def test_start_must_share_the_parameter_layout(
    paper: rdsr.Model, cantilever: rdsr.Model, s7_tip: tuple[np.ndarray, rdsr.StaticSolution]
) -> None:
    force, truth = s7_tip
    tip = rdsr.Estimator(paper).estimate(truth.actuator_lengths, truth.sensor_lengths)
    # Other sigmas or iteration limits: the same parameters, a valid start.
    e = rdsr.Estimator(paper, sensor_sigma=1e-4, max_iterations=10).estimate(
        truth.actuator_lengths, truth.sensor_lengths, start=tip
    )
    np.testing.assert_allclose(e.forces, [force], rtol=0, atol=1e-6)
    for other in [
        rdsr.Estimator(paper, force_model="orthogonal"),
        rdsr.Estimator(paper, force_points=[0.2]),
        rdsr.Estimator(paper, actuator_sigma=1e-4),
    ]:
        with pytest.raises(ValueError, match=r"start: an estimate of model .*force points"):
            other.estimate(truth.actuator_lengths, truth.sensor_lengths, start=tip)
    # Another model (the sensorless cantilever, with a prior to be observable).
    with pytest.raises(ValueError, match='start: an estimate of model "rdsr_2module"'):
        rdsr.Estimator(cantilever, force_prior_sigma=1.0).estimate([], [], start=tip)


@pytest.mark.parametrize("kwargs", [{"force_points": [0.0]}, {"sensor_mask": np.zeros(18, bool)}])
def test_unobservable_problem_raises_value_error(
    paper: rdsr.Model, s7_tip: tuple[np.ndarray, rdsr.StaticSolution], kwargs: dict[str, object]
) -> None:
    # A force at the clamped base moves nothing; with every sensor masked nothing
    # is measured. Either way no direction is observed (3 of 3), found before iterating,
    # and the error names the argument at fault and the cure.
    _, truth = s7_tip
    ys = truth.sensor_lengths if "sensor_mask" not in kwargs else np.full(18, np.nan)
    with pytest.raises(ValueError, match="force directions are not observable") as info:
        rdsr.Estimator(paper, **kwargs).estimate(truth.actuator_lengths, ys)  # type: ignore[arg-type]
    msg = str(info.value)
    assert f"`{next(iter(kwargs))}`" in msg and "(3 of 3" in msg and "force_prior_sigma" in msg


def test_outer_iteration_limit_raises_convergence_error(
    paper: rdsr.Model, s7_tip: tuple[np.ndarray, rdsr.StaticSolution]
) -> None:
    _, truth = s7_tip
    noisy = truth.sensor_lengths + np.random.default_rng(1).uniform(-1e-3, 1e-3, 18)
    est = rdsr.Estimator(paper, max_iterations=1)
    with pytest.raises(rdsr.ConvergenceError, match="max_iterations = 1") as info:
        est.estimate(truth.actuator_lengths, noisy)
    e = info.value
    assert isinstance(e, RuntimeError)
    assert e.iterations == 1
    assert e.reason in str(e)
    assert e.residual_norm == pytest.approx(np.sqrt(2.0 * e.estimate.cost))
    assert e.estimate.converged is False
    assert e.q.shape == (18,) and e.u.shape == (6,)


def test_unreachable_rod_lengths_raise_convergence_error(paper: rdsr.Model) -> None:
    # Rod 4 at half and rod 5 at 1.5 times its nominal length (see test_errors):
    # the forward solve inside the estimator fails.
    actuation = paper.actuation_from_rod_lengths([0.16, 0.16, 0.16, 0.16, 0.48, 0.32])
    est = rdsr.Estimator(paper, max_time_s=0.2)
    with pytest.raises(rdsr.ConvergenceError) as info:
        est.estimate(actuation, np.zeros(18))
    assert info.value.reason and info.value.iterations > 0


# ---------------------------------------------------------------- tracker ----


def test_tracker_follows_a_slow_trajectory_and_recovers_after_bad_samples(
    paper: rdsr.Model,
) -> None:
    tracker = rdsr.Tracker(rdsr.Estimator(paper, max_time_s=0.5))
    unreachable = paper.actuation_from_rod_lengths([0.16, 0.16, 0.16, 0.16, 0.48, 0.32])
    last = None
    for i in range(6):
        rods = list(S7)
        rods[0] += 2e-4 * i
        force = np.array([0.2, -0.5 + 0.05 * i, 1.0])
        truth = simulate(paper, tuple(rods), [rdsr.PointForce("tip", force)])
        if i == 2:
            with pytest.raises(ValueError, match="sensor_lengths"):
                tracker.update(truth.actuator_lengths, np.full(18, np.nan))
        if i == 4:
            with pytest.raises(rdsr.ConvergenceError):
                tracker.update(unreachable, truth.sensor_lengths)
        e = tracker.update(truth.actuator_lengths, truth.sensor_lengths)
        np.testing.assert_allclose(e.forces, [force], rtol=0, atol=1e-6, err_msg=f"sample {i}")
        last = e
    assert last is not None
    tracker.reset()
    again = tracker.update(truth.actuator_lengths, truth.sensor_lengths)
    np.testing.assert_allclose(again.forces, last.forces, rtol=0, atol=1e-6)
    assert isinstance(tracker.estimator, rdsr.Estimator)


def test_tracker_jacobian_refresh(paper: rdsr.Model) -> None:
    # A slow trajectory: with refresh_every=0 every step recomputes the reduced
    # Jacobian; by default warm samples take chord steps with the previous one.
    # Either way every converged estimate is verified on, and its covariance
    # comes from, the exact Jacobian at its final point, so the two agree.
    samples = []
    for i in range(12):
        rods = list(S7)
        rods[1] += 5e-5 * i
        force = np.array([0.2, -0.5 + 0.01 * i, 1.0])
        truth = simulate(paper, tuple(rods), [rdsr.PointForce("tip", force)])
        samples.append((truth.actuator_lengths, truth.sensor_lengths, force))
    est = rdsr.Estimator(paper)
    always = rdsr.Tracker(est, refresh_every=0)
    default = rdsr.Tracker(est)
    assert always.refresh_every == 0 and default.refresh_every >= 1
    fresh = []
    for ya, ys, force in samples:
        a, d = always.update(ya, ys), default.update(ya, ys)
        assert a.jacobian_fresh and d.jacobian_fresh
        assert a.status == d.status == "ok" and a.converged and d.converged
        fresh.append(d.jacobian_fresh)
        np.testing.assert_allclose(a.forces, [force], rtol=0, atol=1e-6)
        np.testing.assert_allclose(d.forces, [force], rtol=0, atol=1e-6)
        np.testing.assert_allclose(d.force_covariance, a.force_covariance, rtol=1e-6)
    assert est.estimate(*samples[0][:2]).jacobian_fresh
    with pytest.raises(ValueError, match="refresh_every"):
        rdsr.Tracker(est, refresh_every=-1)


def test_one_estimator_from_several_threads(
    paper: rdsr.Model, s7_tip: tuple[np.ndarray, rdsr.StaticSolution]
) -> None:
    force, truth = s7_tip
    est = rdsr.Estimator(paper)
    results: list[np.ndarray] = []

    def run() -> None:
        for _ in range(2):
            results.append(est.estimate(truth.actuator_lengths, truth.sensor_lengths).forces)

    threads = [threading.Thread(target=run) for _ in range(3)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(results) == 6
    for r in results:
        np.testing.assert_allclose(r, [force], rtol=0, atol=1e-6)


# ------------------------------------------------------------ noise study ----


def test_solve_local_force_keeps_the_requested_local_force(paper: rdsr.Model) -> None:
    # S3 bends out of plane, so the tip frame turns under the load and the
    # fixed point has work to do. Reference: the loaded tip frame itself.
    local = np.array([0.5, 1.0, -1.5])
    sol, force = solve_local_force(paper, paper.actuation_from_rod_lengths(S3), local)
    r = sol.frames([paper.length])[0, :3, :3]
    np.testing.assert_allclose(r.T @ force, local, rtol=0, atol=1e-9)
    unloaded = paper.solve(paper.actuation_from_rod_lengths(S3)).frames([paper.length])[0, :3, :3]
    assert np.linalg.norm(unloaded.T @ force - local) > 1e-6


def test_noise_study_table(paper: rdsr.Model) -> None:
    ds = (0.2e-3, 0.6e-3, 1.0e-3)
    rows = noise_study(paper, S5, [0.0, 0.0, 2.0], at="tip", ds=ds, trials=4, seed=3)
    assert [r["ds"] for r in rows] == list(ds)
    keys = {"ds", "trials", "failures", "rms_error"}
    for prefix in ("mean_error_", "std_", "predicted_std_"):
        keys |= {prefix + a for a in AXES}
    for r in rows:
        assert set(r) == keys
        assert r["trials"] == 4 and r["failures"] == 0
        assert all(np.isfinite(float(r[k])) for k in keys)
    # The same noise draw scaled by ds (common random numbers): near the linear
    # regime the spread grows with ds on every axis.
    for a in AXES:
        stds = [r["std_" + a] for r in rows]
        assert stds[0] < stds[1] < stds[2], (a, stds)
        # The linearised covariance scales with sensor_sigma = ds / sqrt(3) exactly.
        predicted = [r["predicted_std_" + a] for r in rows]
        np.testing.assert_allclose(np.array(predicted) / predicted[0], [1.0, 3.0, 5.0], rtol=1e-6)
    # Seeded: the same call gives the same table.
    assert noise_study(paper, S5, [0.0, 0.0, 2.0], ds=ds[:1], trials=4, seed=3) == rows[:1]


def test_noise_study_rejects_bad_arguments(paper: rdsr.Model) -> None:
    with pytest.raises(ValueError, match="trials"):
        noise_study(paper, S5, [2.0, 0.0, 0.0], trials=0)
    with pytest.raises(ValueError, match=re.escape("ds[1]")):
        noise_study(paper, S5, [2.0, 0.0, 0.0], ds=(1e-4, -1e-4), trials=1)
    with pytest.raises(ValueError, match="force_local"):
        noise_study(paper, S5, [2.0, 0.0], trials=1)
    with pytest.raises(ValueError, match="at: arc length 1"):
        noise_study(paper, S5, [2.0, 0.0, 0.0], at=1.0, trials=1)


def test_cantilever_toml_helper_still_builds() -> None:
    # The cantilever of conftest has no sensors: an estimator needs a prior there.
    model = rdsr.Model.from_toml_str(cantilever_toml())
    est = rdsr.Estimator(model, force_prior_sigma=1.0)
    e = est.estimate([], [])
    np.testing.assert_allclose(e.forces, [[0.0, 0.0, 0.0]], atol=1e-12)
    np.testing.assert_allclose(e.observability, 0.0, atol=1e-12)
