"""Forward solves: beam theory, output shapes and types, warm starts."""

from __future__ import annotations

import numpy as np
import pytest

import rdsr
from conftest import S1_RODS, cantilever_toml


def test_small_tip_force_matches_euler_bernoulli() -> None:
    # Reference: a cantilever's tip deflection under a tip force, F L^3 / (3 EI).
    # The basis (bending about z only, cubic) holds the exact linear curvature
    # and the beam is inextensible and unshearable, so what is left is the
    # geometric nonlinearity, of relative order (F L^2 / EI)^2 ~ 1e-9, and the
    # fourth-order Magnus error. Measured: tip 1.5e-8, along the beam up to
    # 7.8e-5 (the points inside intervals, reached by partial Magnus steps).
    length, ei, f = 0.5, 2.0, 1e-4
    model = rdsr.Model.from_toml_str(cantilever_toml(length, ei))
    sol = model.solve([], [rdsr.PointForce("tip", [0.0, f, 0.0])])
    expected = f * length**3 / (3 * ei)
    tip = sol.tip_position
    assert tip[1] == pytest.approx(expected, rel=1e-7)
    assert tip[0] == pytest.approx(length, rel=1e-6)
    assert abs(tip[2]) < 1e-12
    # Linear theory also holds along the beam: w(X) = F X^2 (3 L - X) / (6 EI).
    xs = np.linspace(0.0, length, 6)
    w = f * xs**2 * (3 * length - xs) / (6 * ei)
    np.testing.assert_allclose(sol.positions(xs)[:, 1], w, rtol=3e-4, atol=1e-12)


def test_load_given_at_arc_length_equals_tip(cantilever: rdsr.Model) -> None:
    a = cantilever.solve([], [rdsr.PointForce("tip", [0.0, 1e-3, 0.0])])
    b = cantilever.solve([], [rdsr.PointForce(cantilever.length, [0.0, 1e-3, 0.0])])
    np.testing.assert_allclose(a.q, b.q, rtol=0, atol=1e-14)


def test_solution_outputs_have_documented_shapes_and_types(paper: rdsr.Model) -> None:
    actuation = paper.actuation_from_rod_lengths(S1_RODS)
    sol = paper.solve(actuation, [rdsr.PointForce("tip", [0.0, 0.0, -1.0])])
    assert isinstance(sol, rdsr.StaticSolution)
    for name, shape in [
        ("q", (18,)),
        ("u", (6,)),
        ("actuator_lengths", (6,)),
        ("sensor_lengths", (18,)),
        ("gravity", (3,)),
    ]:
        value = getattr(sol, name)
        assert isinstance(value, np.ndarray), name
        assert value.shape == shape, name
        assert value.dtype == np.float64, name
        assert np.all(np.isfinite(value)), name
    assert sol.converged is True
    assert isinstance(sol.iterations, int) and sol.iterations >= 1
    assert isinstance(sol.continuation_steps, int) and sol.continuation_steps >= 0
    assert isinstance(sol.residual_norm, float) and 0.0 <= sol.residual_norm < 1e-6
    assert isinstance(sol.solve_time_s, float) and sol.solve_time_s > 0.0
    assert sol.model_name == "rdsr_2module"
    # Length-controlled rods reach their targets (the solver's length tolerance is 1e-12 m).
    np.testing.assert_allclose(sol.actuator_lengths, actuation, rtol=0, atol=1e-10)
    np.testing.assert_array_equal(sol.gravity, paper.gravity)

    xs = np.linspace(0.0, paper.length, 7)
    p = sol.positions(xs)
    assert p.shape == (7, 3) and p.dtype == np.float64
    np.testing.assert_allclose(p[0], [0.0, 0.0, 0.0], atol=1e-15)  # identity base
    tip = sol.tip_position  # a read-only attribute, not a method
    assert isinstance(tip, np.ndarray) and tip.shape == (3,) and tip.dtype == np.float64
    np.testing.assert_allclose(p[-1], tip, atol=1e-15)
    with pytest.raises(AttributeError):
        sol.tip_position = np.zeros(3)  # type: ignore[misc]
    assert sol.positions([0.1]).shape == (1, 3)
    assert sol.positions(np.array([], dtype=float)).shape == (0, 3)

    g = sol.frames(xs)
    assert g.shape == (7, 4, 4) and g.dtype == np.float64
    np.testing.assert_allclose(g[:, :3, 3], p, atol=1e-15)
    np.testing.assert_allclose(g[:, 3, :], np.tile([0.0, 0.0, 0.0, 1.0], (7, 1)))
    for r in g[:, :3, :3]:
        np.testing.assert_allclose(r.T @ r, np.eye(3), atol=1e-12)
        assert np.linalg.det(r) == pytest.approx(1.0, abs=1e-12)

    j = sol.jacobian(paper.length)
    assert j.shape == (6, 18) and j.dtype == np.float64
    assert np.all(np.isfinite(j))
    # At the base nothing moves.
    np.testing.assert_array_equal(sol.jacobian(0.0), np.zeros((6, 18)))
    # Outputs are copies: mutating one does not change the solution.
    q = sol.q
    q[:] = 0.0
    assert np.any(sol.q != 0.0)
    assert "rdsr_2module" in repr(sol)


def test_jacobian_predicts_the_tip_motion_between_nearby_solutions(paper: rdsr.Model) -> None:
    # J(x) maps qdot to the body twist [w; v] at x, so to first order the tip
    # moves by R(x) J_v(x) dq between two nearby equilibria. Reference: the
    # difference of the two solved tip positions; the neglected term is
    # second order in dq (relative size ~ |dq|; measured 4.2e-5), bound 2e-4.
    actuation = paper.actuation_from_rod_lengths(S1_RODS)
    a = paper.solve(actuation, [rdsr.PointForce("tip", [0.0, 0.0, -1.0])])
    b = paper.solve(actuation, [rdsr.PointForce("tip", [0.0, 0.0, -1.001])], start=a)
    x = paper.length
    rotation = a.frames([x])[0, :3, :3]
    predicted = rotation @ (a.jacobian(x)[3:] @ (b.q - a.q))
    moved = b.tip_position - a.tip_position
    assert np.linalg.norm(moved) > 1e-7
    np.testing.assert_allclose(predicted, moved, rtol=0, atol=2e-4 * np.linalg.norm(moved))


def test_warm_start_same_answer_in_fewer_or_equal_iterations(paper: rdsr.Model) -> None:
    actuation = paper.actuation_from_rod_lengths(S1_RODS)
    base = paper.solve(actuation)
    loads = [rdsr.PointForce("tip", [0.0, 0.0, -3.0])]
    cold = paper.solve(actuation, loads)
    warm = paper.solve(actuation, loads, start=base)
    assert warm.iterations <= cold.iterations
    # Both converged to the solver tolerance (relative residual 1e-10): the
    # same equilibrium to far better than a micrometre.
    np.testing.assert_allclose(warm.q, cold.q, rtol=0, atol=1e-7)
    np.testing.assert_allclose(warm.tip_position, cold.tip_position, rtol=0, atol=1e-9)
    np.testing.assert_allclose(warm.u, cold.u, rtol=0, atol=1e-6)
    # Restarting from the answer itself takes at most one iteration.
    again = paper.solve(actuation, loads, start=cold)
    assert again.iterations <= 1
    np.testing.assert_allclose(again.q, cold.q, rtol=0, atol=1e-9)


def test_gravity_override(paper: rdsr.Model) -> None:
    actuation = paper.actuation_from_rod_lengths(S1_RODS)
    with_file = paper.solve(actuation)
    explicit = paper.solve(actuation, gravity=paper.gravity)
    weightless = paper.solve(actuation, gravity=[0.0, 0.0, 0.0])
    np.testing.assert_allclose(explicit.q, with_file.q, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(weightless.gravity, np.zeros(3))
    assert np.linalg.norm(weightless.tip_position - with_file.tip_position) > 1e-4


def test_list_and_integer_inputs_are_accepted(paper: rdsr.Model) -> None:
    a = paper.solve([0, 0, 0, 0, 0, 0], [rdsr.PointForce(0.2, (0, 0, 1))])
    b = paper.solve(np.zeros(6), [rdsr.PointForce(0.2, np.array([0.0, 0.0, 1.0]))])
    np.testing.assert_array_equal(a.q, b.q)


def test_solves_run_in_threads(paper: rdsr.Model) -> None:
    # The GIL is released during a solve and the model is shared: concurrent
    # solves must give the same answers as serial ones.
    from concurrent.futures import ThreadPoolExecutor

    forces = [(0.0, 0.0, -0.5 * k) for k in range(8)]
    actuation = paper.actuation_from_rod_lengths(S1_RODS)

    def run(f: tuple[float, float, float]) -> np.ndarray:
        return paper.solve(actuation, [rdsr.PointForce("tip", f)]).tip_position

    serial = [run(f) for f in forces]
    with ThreadPoolExecutor(max_workers=4) as pool:
        threaded = list(pool.map(run, forces))
    for s, t in zip(serial, threaded):
        np.testing.assert_allclose(t, s, rtol=0, atol=1e-12)
