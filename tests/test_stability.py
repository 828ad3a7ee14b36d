"""Forward solves return only stable equilibria connected to their start."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import rdsr

PAPER_STRAIN = "strain = { bend_y = 3, bend_z = 3, elongation = 0 }"
ALL_SIX = (
    "strain = { torsion = 3, bend_y = 3, bend_z = 3, elongation = 3, shear_y = 3, shear_z = 3 }"
)
S6 = [0.16, 0.16, 0.16, 0.32, 0.32, 0.32]
S7 = [0.15, 0.163, 0.163, 0.319, 0.313, 0.319]


def _rich_model() -> rdsr.Model:
    text = (Path(rdsr.__file__).parent / "robots" / "rdsr_2module.toml").read_text(encoding="utf-8")
    assert PAPER_STRAIN in text
    return rdsr.Model.from_toml_str(text.replace(PAPER_STRAIN, ALL_SIX))


def test_paper_solution_reports_its_stability() -> None:
    model = rdsr.Model.paper()
    act = model.actuation_from_rod_lengths(S7)
    sol = model.solve(act, loads=[rdsr.PointForce("tip", [0.0, 0.0, 2.0])])
    assert sol.stable is True
    assert sol.min_projected_eigenvalue > 0.0
    assert 0.0 < sol.max_step_turn <= 0.5 + 1e-12


def test_unstable_branch_raises_with_reason() -> None:
    # All six strains active: a 2 N force along global z at the tip of the
    # straight S6 arm loses stability on the way (the compressed rods drive a
    # twisting mode); no stable equilibrium is connected to the straight arm.
    model = _rich_model()
    act = model.actuation_from_rod_lengths(S6)
    with pytest.raises(rdsr.ConvergenceError) as info:
        model.solve(act, loads=[rdsr.PointForce("tip", [0.0, 0.0, 2.0])])
    assert "no stable equilibrium" in str(info.value)
    # Half the force keeps it stable; so does 2 N along y on S7 (continued in load).
    sol = model.solve(act, loads=[rdsr.PointForce("tip", [0.0, 0.0, 1.0])])
    assert sol.stable and sol.min_projected_eigenvalue > 0.0
    sol = model.solve(
        model.actuation_from_rod_lengths(S7), loads=[rdsr.PointForce("tip", [0.0, 2.0, 0.0])]
    )
    assert sol.stable and sol.min_projected_eigenvalue > 0.0 and sol.continuation_steps >= 1


def test_warm_start_matches_cold_solve() -> None:
    model = rdsr.Model.paper()
    a7 = model.actuation_from_rod_lengths(S7)
    a6 = model.actuation_from_rod_lengths(S6)
    loads = [rdsr.PointForce("tip", [0.0, 1.0, 0.0])]
    start = model.solve(a6)
    warm = model.solve(a7, loads=loads, start=start)
    cold = model.solve(a7, loads=loads)
    np.testing.assert_allclose(warm.tip_position, cold.tip_position, atol=1e-9)


@pytest.mark.parametrize("bad", [0.0, -0.5, float("nan")])
def test_bad_turn_bound_is_a_value_error(bad: float) -> None:
    model = rdsr.Model.paper()
    with pytest.raises(ValueError, match="max_section_turn"):
        model.solve(np.zeros(6), max_section_turn=bad)
