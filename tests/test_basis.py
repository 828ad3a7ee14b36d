"""Strain bases: presets, replacing a file's basis, and the basis convergence study.

References: the "converged" preset must meet its own definition (tip within
1 um, every sensor length within 1e-3 mm of the much richer reference basis,
all six strains at order 10 with 64 intervals) on cases of the study; the
paper's basis must be off by more than a millimetre there (the reason the
preset exists: the silicone is soft in torsion and shear).
"""

from __future__ import annotations

import pickle
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

import rdsr
from rdsr import basis_study
from rdsr.model import BASES, Basis, all_strains
from rdsr.paper import CONFIGURATIONS

ROBOT = Path(rdsr.__file__).parent / "robots" / "rdsr_2module.toml"


def test_presets_and_descriptions() -> None:
    paper = rdsr.Model.paper()
    assert paper.n_dof == 18
    assert paper.basis == (
        "module1: bend_y 3, bend_z 3, elongation 0, 8 intervals; "
        "module2: bend_y 3, bend_z 3, elongation 0, 8 intervals; 18 DOF"
    )
    conv = rdsr.Model.paper(basis="converged")
    b = BASES["converged"]
    assert conv.n_dof == 2 * sum(o + 1 for o in b.strain.values())
    for _, orders, intervals in conv.strain_orders:
        assert orders == dict(b.strain) and intervals == b.intervals
    assert b.magnus_order == 6 and f"{b.intervals} sixth-order intervals" in conv.basis
    sol = conv.solve(conv.actuation_from_rod_lengths(CONFIGURATIONS["S1"]))
    assert sol.basis == conv.basis
    est = rdsr.Estimator(conv, sensor_sigma=1e-4).estimate(
        sol.actuator_lengths, sol.sensor_lengths
    )
    assert est.basis == conv.basis


def test_basis_arguments() -> None:
    text = ROBOT.read_text(encoding="utf-8")
    a = rdsr.Model.from_toml(ROBOT, basis=all_strains(2, 4))
    b = rdsr.Model.from_toml_str(text, basis={"strain": dict(all_strains(2, 4).strain),
                                              "intervals": 4})
    assert a.n_dof == b.n_dof == 2 * 6 * 3
    assert a.basis == b.basis
    # A model with a replaced basis pickles as itself.
    c = pickle.loads(pickle.dumps(a))
    assert c.basis == a.basis
    with pytest.raises(ValueError, match=r"basis: expected one of 'paper', 'converged'"):
        rdsr.Model.paper(basis="rich")
    with pytest.raises(ValueError, match=r"basis.strain: unknown component 'warp'"):
        rdsr.Model.paper(basis=Basis({"warp": 2}, 8))
    with pytest.raises(ValueError, match=r"basis.strain\['torsion'\]: expected an order"):
        rdsr.Model.paper(basis=Basis({"torsion": -1}, 8))
    with pytest.raises(ValueError, match=r"basis.intervals: expected an int >= 1, got 0"):
        rdsr.Model.paper(basis=Basis({"torsion": 1}, 0))
    with pytest.raises(TypeError, match=r"basis: expected None, a name, a Basis"):
        rdsr.Model.paper(basis=3)  # type: ignore[arg-type]
    # The Magnus step's order: as a field, in a mapping, and refused when neither 4 nor 6.
    six = rdsr.Model.from_toml_str(text, basis=all_strains(2, 4, magnus_order=6))
    also = rdsr.Model.from_toml_str(
        text, basis={"strain": dict(all_strains(2, 4).strain), "intervals": 4, "magnus_order": 6}
    )
    assert six.basis == also.basis != a.basis and "4 sixth-order intervals" in six.basis
    assert all_strains(2, 4, 6).label.endswith("4 sixth-order intervals")
    with pytest.raises(ValueError, match=r"basis.magnus_order: expected 4 or 6, got 5"):
        rdsr.Model.paper(basis=all_strains(2, 4, magnus_order=5))
    bad_file = text.replace("[discretization]\n", "[discretization]\nmagnus_order = 8\n", 1)
    with pytest.raises(
        rdsr.RobotFileError, match=r"discretization.magnus_order: must be 4 or 6, got 8"
    ):
        rdsr.Model.from_toml_str(bad_file)


def _tip_and_sensors(model: rdsr.Model, rods: list[float], force: list[float]):
    loads = [rdsr.PointForce("tip", force)] if any(force) else []
    sol = model.solve(model.actuation_from_rod_lengths(rods), loads=loads)
    return np.asarray(sol.tip_position), np.asarray(sol.sensor_lengths)


@pytest.mark.parametrize(
    ("config", "force"), [("S1", [0.0, 0.0, 0.0]), ("S3", [0.0, 2.0, 0.0])]
)
def test_converged_preset_meets_its_definition(config: str, force: list[float]) -> None:
    ref = rdsr.Model.paper(basis=basis_study.REFERENCE)
    conv = rdsr.Model.paper(basis="converged")
    paper = rdsr.Model.paper()
    rods = list(CONFIGURATIONS[config])
    t_ref, s_ref = _tip_and_sensors(ref, rods, force)
    t_conv, s_conv = _tip_and_sensors(conv, rods, force)
    t_pap, _ = _tip_and_sensors(paper, rods, force)
    assert np.linalg.norm(t_conv - t_ref) <= basis_study.TIP_TOLERANCE
    assert np.max(np.abs(s_conv - s_ref)) <= basis_study.SENSOR_TOLERANCE
    assert np.linalg.norm(t_pap - t_ref) > 1e-3


def _small_study(executor=None) -> basis_study.BasisStudy:
    text = ROBOT.read_text(encoding="utf-8")
    model = rdsr.Model.from_toml_str(text)
    act = lambda name: tuple(model.actuation_from_rod_lengths(CONFIGURATIONS[name]))  # noqa: E731
    cases = [
        basis_study.Case("S1 none", act("S1"), (0.0, 0.0, 0.0)),
        basis_study.Case("S7 +y", act("S7"), (0.0, 2.0, 0.0)),
        # The straight arm with 2 N along +z loses stability with all six strains.
        basis_study.Case("S6 +z", act("S6"), (0.0, 0.0, 2.0)),
    ]
    candidates = [("paper", BASES["paper"]), ("o3", all_strains(3, 8)), ("o5", all_strains(5, 16))]
    return basis_study.run(
        text, candidates, all_strains(6, 32), cases, executor=executor,
        tip_tolerance=1e-4, sensor_tolerance=1e-5,
    )


def test_study_mechanics() -> None:
    study = _small_study()
    assert study.compared == ("S1 none", "S7 +y")
    assert [c for c, _ in study.left_out] == ["S6 +z"]
    assert "no stable equilibrium" in study.left_out[0][1]
    rows = {r.name: r for r in study.rows}
    assert rows["paper"].n_dof == 18 and rows["o3"].n_dof == 48 and rows["o5"].n_dof == 72
    # Errors fall as the basis grows, and the paper basis is the worst by far.
    assert rows["paper"].tip_error > 10 * rows["o3"].tip_error > 10 * rows["o5"].tip_error
    best = study.converged()
    assert best is not None and best.within(1e-4, 1e-5)
    assert all(
        not r.within(1e-4, 1e-5) for r in study.rows if r.n_dof < best.n_dof
    )
    table = study.table()
    assert "<- converged" in table and "left out S6 +z" in table
    # The same study in an executor gives the same numbers (the times aside).
    with ThreadPoolExecutor(max_workers=2) as pool:
        again = _small_study(pool)
    for r, s in zip(study.rows, again.rows):
        assert (r.tip_error, r.sensor_error, r.failed) == (s.tip_error, s.sensor_error, s.failed)


def test_study_cli() -> None:
    cmd = [sys.executable, "-m", "rdsr", "basis-study", "--orders", "3", "--intervals", "8",
           "--reference-order", "4", "--reference-intervals", "16", "--tip-tol", "1e-2",
           "--sensor-tol", "1e-2"]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    assert "all6-o3" in out.stdout and "<- converged" in out.stdout
    bad = subprocess.run([*cmd[:4], "--orders", "x"], capture_output=True, text=True)
    assert bad.returncode == 2 and "--orders" in bad.stderr
    bad = subprocess.run([*cmd, "--magnus-orders", "4,5"], capture_output=True, text=True)
    assert bad.returncode != 0 and "--magnus-orders: expected 4 or 6, got [4, 5]" in bad.stderr
