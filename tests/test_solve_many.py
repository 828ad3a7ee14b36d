"""Batch API: ``Model.solve_many`` and ``Estimator.estimate_many``.

Reference: the one-at-a-time calls. Row i of a batch must equal, bitwise,
``model.solve(actuations[i], loads_i)`` (no start) and a newly made estimator's
``estimate(actuator_lengths[i], sensor_lengths[i])``; rows come back in order,
and a failed row is its own error. Paper basis and all six strains active.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import rdsr
from rdsr.paper import CONFIGURATIONS

ROBOT = Path(rdsr.__file__).parent / "robots" / "rdsr_2module.toml"
PAPER_STRAIN = "strain = { bend_y = 3, bend_z = 3, elongation = 0 }"
ALL_SIX = (
    "strain = { torsion = 3, bend_y = 3, bend_z = 3, elongation = 3, shear_y = 3, shear_z = 3 }"
)


@pytest.fixture(params=["paper", "all_six"], scope="module")
def model(request: pytest.FixtureRequest) -> rdsr.Model:
    text = ROBOT.read_text(encoding="utf-8")
    if request.param == "all_six":
        text = text.replace(PAPER_STRAIN, ALL_SIX)
    return rdsr.Model.from_toml_str(text)


def _acts(model: rdsr.Model) -> np.ndarray:
    return np.array([model.actuation_from_rod_lengths(r) for r in CONFIGURATIONS.values()])


def test_solve_many_equals_solve(model: rdsr.Model) -> None:
    acts = _acts(model)
    shared = [rdsr.PointForce("tip", [0.0, 0.7, -0.3])]
    many = model.solve_many(acts, loads=shared)
    assert len(many) == len(acts)
    for a, got in zip(acts, many):
        one = model.solve(a, loads=shared)
        for name in ("q", "u", "sensor_lengths", "tip_position"):
            assert np.array_equal(getattr(got, name), getattr(one, name)), name
        assert got.iterations == one.iterations and got.stable == one.stable
    # Per-row loads.
    per_row = [[rdsr.PointForce("tip", [0.0, 0.1 * i, 0.0])] for i in range(len(acts))]
    many = model.solve_many(acts, loads=per_row)
    for a, loads, got in zip(acts, per_row, many):
        assert np.array_equal(got.q, model.solve(a, loads=loads).q)


def test_failed_rows_are_their_own_errors() -> None:
    text = ROBOT.read_text(encoding="utf-8").replace(PAPER_STRAIN, ALL_SIX)
    model = rdsr.Model.from_toml_str(text)
    acts = _acts(model)
    # 2 N along +z at the tip: with all six strains some configurations snap.
    load = [rdsr.PointForce("tip", [0.0, 0.0, 2.0])]
    entries = model.solve_many(acts, loads=load, return_errors=True)
    failed = [i for i, e in enumerate(entries) if isinstance(e, Exception)]
    assert failed, "expected at least one configuration without a stable equilibrium"
    for i, e in enumerate(entries):
        if i in failed:
            assert isinstance(e, rdsr.ConvergenceError) and e.row == i
            with pytest.raises(rdsr.ConvergenceError):
                model.solve(acts[i], loads=load)
        else:
            assert np.array_equal(e.q, model.solve(acts[i], loads=load).q)
    with pytest.raises(rdsr.ConvergenceError) as info:
        model.solve_many(acts, loads=load)
    assert info.value.row == failed[0]


def test_estimate_many_equals_fresh_estimators(model: rdsr.Model) -> None:
    acts = _acts(model)
    rng = np.random.default_rng(11)
    ya, ys = [], []
    for a in acts:
        sol = model.solve(a, loads=[rdsr.PointForce("tip", rng.uniform(-0.5, 0.5, 3))])
        ya.append(sol.actuator_lengths)
        ys.append(sol.sensor_lengths + rng.normal(0.0, 1e-4, sol.sensor_lengths.shape))
    estimator = rdsr.Estimator(model, sensor_sigma=1e-4)
    many = estimator.estimate_many(np.array(ya), np.array(ys), return_errors=True)
    good = 0
    for i, (a, s, got) in enumerate(zip(ya, ys, many)):
        try:
            one = rdsr.Estimator(model, sensor_sigma=1e-4).estimate(a, s)
        except (ValueError, rdsr.ConvergenceError) as e:
            # The straight S6 cannot observe a tangential tip force on every basis.
            assert type(got) is type(e) and str(got) == str(e) and got.row == i
            continue
        good += 1
        for name in ("forces", "q", "force_covariance", "chi2"):
            assert np.array_equal(getattr(got, name), getattr(one, name)), name
        assert got.status == one.status and got.iterations == one.iterations
    assert good >= 6


def test_bad_batches_name_the_argument() -> None:
    model = rdsr.Model.paper()
    with pytest.raises(ValueError, match=r"actuations: expected shape \(k, 6\)"):
        model.solve_many(np.zeros(6))
    with pytest.raises(ValueError, match=r"actuations: expected shape \(k, 6\), got \(2, 5\)"):
        model.solve_many(np.zeros((2, 5)))
    with pytest.raises(ValueError, match=r"actuations\[1, 2\]: not finite"):
        bad = np.zeros((2, 6))
        bad[1, 2] = np.nan
        model.solve_many(bad)
    with pytest.raises(ValueError, match=r"loads: expected one list of PointForce for all rows"):
        model.solve_many(np.zeros((2, 6)), loads=[[], [], []])
    est = rdsr.Estimator(model)
    with pytest.raises(ValueError, match=r"sensor_lengths: expected 2 rows"):
        est.estimate_many(np.zeros((2, 6)), np.zeros((3, 18)))
    with pytest.raises(ValueError, match=r"sensor_lengths: expected shape \(k, 18\)"):
        est.estimate_many(np.zeros((2, 6)), np.zeros((2, 17)))
