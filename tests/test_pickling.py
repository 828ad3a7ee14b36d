"""Models, solutions, estimators and estimates survive pickling bitwise.

References: an unpickled object must equal the original field by field (exact
float equality: pickle stores IEEE doubles exactly), and computations on the
unpickled objects must give bitwise the results of the originals, in this
process and in a worker process (`concurrent.futures.ProcessPoolExecutor`).
Tested on the paper's basis and on a basis with all six strains active.
"""

from __future__ import annotations

import multiprocessing
import pickle
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import pytest

import rdsr
from rdsr import _core

ROBOT = Path(rdsr.__file__).parent / "robots" / "rdsr_2module.toml"
PAPER_STRAIN = "strain = { bend_y = 3, bend_z = 3, elongation = 0 }"
ALL_SIX = (
    "strain = { torsion = 3, bend_y = 3, bend_z = 3, elongation = 3, shear_y = 3, shear_z = 3 }"
)
S7 = [0.15, 0.163, 0.163, 0.319, 0.313, 0.319]
SOLUTION_FIELDS = (
    "q",
    "u",
    "actuator_lengths",
    "sensor_lengths",
    "gravity",
    "converged",
    "iterations",
    "residual_norm",
    "continuation_steps",
    "stable",
    "min_projected_eigenvalue",
    "max_step_turn",
)
ESTIMATE_FIELDS = (
    "forces",
    "forces_local",
    "force_covariance",
    "force_std_local",
    "information_local",
    "observability",
    "q",
    "u",
    "actuator_length_errors",
    "sensor_residuals",
    "converged",
    "status",
    "chi2",
    "degrees_of_freedom",
    "p_value",
    "normalized_residuals",
    "worst_sensors",
    "worst_sensor_names",
    "unobservable_directions",
    "optimality",
    "start",
    "iterations",
    "jacobian_fresh",
    "cost",
)


def _model(basis: str) -> rdsr.Model:
    text = ROBOT.read_text(encoding="utf-8")
    assert PAPER_STRAIN in text
    if basis == "all_six":
        text = text.replace(PAPER_STRAIN, ALL_SIX)
    return rdsr.Model.from_toml_str(text)


def _same(a: object, b: object, name: str) -> None:
    if a is None or b is None:
        assert a is None and b is None, name
    elif isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        a, b = np.asarray(a), np.asarray(b)
        assert a.shape == b.shape, name
        # Bitwise: equal values and equal NaN positions.
        assert np.array_equal(a, b, equal_nan=True), name
    else:
        assert a == b, name


def _load() -> list[rdsr.PointForce]:
    return [rdsr.PointForce("tip", [0.0, 0.8, -0.5]), rdsr.PointForce(0.1, [0.3, 0.0, 0.2])]


@pytest.fixture(params=["paper", "all_six"])
def model(request: pytest.FixtureRequest) -> rdsr.Model:
    return _model(request.param)


def test_model_round_trip(model: rdsr.Model) -> None:
    other = pickle.loads(pickle.dumps(model))
    assert isinstance(other, rdsr.Model)
    for name in ("name", "n_dof", "actuator_names", "sensor_names", "length"):
        assert getattr(other, name) == getattr(model, name), name
    _same(other.gravity, model.gravity, "gravity")
    act = model.actuation_from_rod_lengths(S7)
    a, b = model.solve(act, loads=_load()), other.solve(act, loads=_load())
    for name in SOLUTION_FIELDS[:5]:
        _same(getattr(b, name), getattr(a, name), name)


def test_model_keeps_its_limits() -> None:
    text = ROBOT.read_text(encoding="utf-8")
    limits = dict(_core.default_limits())
    key = next(iter(limits))
    limits[key] = limits[key] + 7
    model = rdsr.Model.from_toml_str(text, limits=limits)
    other = pickle.loads(pickle.dumps(model))
    assert other._core.__reduce__()[1][1] == model._core.__reduce__()[1][1]
    assert other._core.__reduce__()[1][1][key] == limits[key]
    # A model read from a file carries the file's text.
    from_file = rdsr.Model.from_toml(ROBOT)
    assert from_file._core.__reduce__()[1][0] == text


def test_solution_round_trip_and_reuse(model: rdsr.Model) -> None:
    act = model.actuation_from_rod_lengths(S7)
    sol = model.solve(act, loads=_load())
    model2, sol2 = pickle.loads(pickle.dumps((model, sol)))
    for name in SOLUTION_FIELDS:
        _same(getattr(sol2, name), getattr(sol, name), name)
    _same(sol2.tip_position, sol.tip_position, "tip_position")
    # One model in the pickle: the solution's model is the unpickled model.
    assert sol2.__reduce__()[1][0] is model2._core
    # The unpickled solution is a valid warm start with its recorded inputs:
    # the same next solve as from the original. (Both on models with fresh
    # workspaces: a workspace that just solved may take chord steps on its
    # cached factorisation, which changes the last bits.)
    act2 = model.actuation_from_rod_lengths([0.152, 0.161, 0.165, 0.318, 0.315, 0.317])
    warm = pickle.loads(pickle.dumps(model)).solve(act2, loads=_load(), start=sol)
    warm2 = model2.solve(act2, loads=_load(), start=sol2)
    for name in ("q", "u", "iterations", "continuation_steps"):
        _same(getattr(warm2, name), getattr(warm, name), name)
    # Sensitivities of the unpickled solution equal the original's.
    (s,), (s2,) = model.sensitivities(sol), model2.sensitivities(sol2)
    _same(s2.eigenvalues, s.eigenvalues, "eigenvalues")


def _estimator(model: rdsr.Model) -> rdsr.Estimator:
    return rdsr.Estimator(model, force_points=("tip",), sensor_sigma=1e-4)


def test_estimator_and_estimate_round_trip(model: rdsr.Model) -> None:
    act = model.actuation_from_rod_lengths(S7)
    truth = model.solve(act, loads=[rdsr.PointForce("tip", [0.0, 0.6, -0.4])])
    rng = np.random.default_rng(3)
    sensors = truth.sensor_lengths + rng.normal(0.0, 1e-4, truth.sensor_lengths.shape)
    estimator = _estimator(model)
    fresh = pickle.loads(pickle.dumps(estimator))
    assert repr(fresh._core) == repr(estimator._core)
    est = estimator.estimate(truth.actuator_lengths, sensors)
    est_fresh = fresh.estimate(truth.actuator_lengths, sensors)
    est2 = pickle.loads(pickle.dumps(est))
    for name in ESTIMATE_FIELDS:
        _same(getattr(est2, name), getattr(est, name), name)
        # A pickled estimator is a fresh estimator: its first estimate equals
        # the original's first one.
        _same(getattr(est_fresh, name), getattr(est, name), name)
    assert est2.status == est.status
    _same(est2.solution.q, est.solution.q, "solution.q")
    # The unpickled estimate warm-starts an estimate exactly as the original.
    again = estimator.estimate(truth.actuator_lengths, sensors, start=est)
    again2 = estimator.estimate(truth.actuator_lengths, sensors, start=est2)
    _same(again2.forces, again.forces, "warm forces")
    _same(again2.iterations, again.iterations, "warm iterations")


def _solve_in_worker(args: tuple[rdsr.Model, list[float]]) -> rdsr.StaticSolution:
    model, rods = args
    return model.solve(model.actuation_from_rod_lengths(rods), loads=_load())


def test_process_pool_gives_identical_results() -> None:
    model = _model("all_six")
    rods = [S7, [0.152, 0.161, 0.165, 0.318, 0.315, 0.317]]
    local = [_solve_in_worker((model, r)) for r in rods]
    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=2, mp_context=ctx) as pool:
        remote = list(pool.map(_solve_in_worker, [(model, r) for r in rods]))
    for a, b in zip(local, remote):
        for name in ("q", "u", "sensor_lengths", "iterations"):
            _same(getattr(b, name), getattr(a, name), name)


def test_bad_states_are_named_errors() -> None:
    model = rdsr.Model.paper()
    sol = model.solve(model.actuation_from_rod_lengths(S7))
    fn, (core_model, state) = sol.__reduce__()
    with pytest.raises(ValueError, match=r"state format 99"):
        fn(core_model, {**state, "format": 99})
    broken = dict(state)
    del broken["sensor_lengths"]
    with pytest.raises(ValueError, match=r'StaticSolution: state has no field "sensor_lengths"'):
        fn(core_model, broken)
    with pytest.raises(ValueError, match=r'field "q"'):
        fn(core_model, {**state, "q": "not a list"})
    est = _estimator(model).estimate(sol.actuator_lengths, sol.sensor_lengths)
    efn, (m, settings, estate) = est.__reduce__()
    with pytest.raises(ValueError, match=r'field "status": invalid value bogus'):
        efn(m, settings, {**estate, "status": "bogus"})
    with pytest.raises(TypeError):
        pickle.dumps(rdsr.Tracker(_estimator(model)))
