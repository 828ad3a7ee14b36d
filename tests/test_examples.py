"""The runnable examples (examples/python/*.py): each is run as a user runs it (a
subprocess of this interpreter, in an empty folder) and the numbers it prints are
checked against the library called here and against the cases' known answers.

The cases (examples/python, mirrored by examples/rust): the bundled paper robot at S1
with gravity, a 2 N tip force along the base's -z axis. Printed numbers carry 9
decimals (or 9 significant digits), so agreement with this process's own solve is
asserted to 1e-8 of the quantity's scale; the estimates are asserted to the examples'
own 1e-6 N bound, which the noise-free round trip meets with orders of magnitude to
spare (README: force error <= 3.3e-10 N).
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import rdsr

EXAMPLES = Path(__file__).resolve().parents[1] / "examples" / "python"
S1_RODS = (0.15, 0.16, 0.16, 0.29, 0.32, 0.29)
TIP_FORCE = np.array([0.0, 0.0, -2.0])
NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")


def run_example(name: str, tmp_path: Path) -> tuple[int, str]:
    """Runs ``examples/python/<name>.py`` in ``tmp_path``; returns (exit status, stdout)."""
    proc = subprocess.run(
        [sys.executable, str(EXAMPLES / f"{name}.py")],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.stderr == "", proc.stderr
    return proc.returncode, proc.stdout


def line(stdout: str, label: str) -> str:
    """The rest of the one output line that starts with ``label``."""
    found = [ln[len(label) :] for ln in stdout.splitlines() if ln.startswith(label)]
    assert len(found) == 1, f"expected one line starting {label!r} in:\n{stdout}"
    return found[0]


def numbers(text: str) -> np.ndarray:
    """The numbers in ``text`` (plain or scientific notation), in order."""
    return np.array([float(v) for v in NUMBER.findall(text)])


def bracketed(text: str) -> np.ndarray:
    """The numbers of the first ``[...]`` array printed in ``text``."""
    m = re.search(r"\[([^\]]*)\]", text)
    assert m, text
    return numbers(m.group(1))


def flag(stdout: str, name: str) -> bool:
    m = re.search(rf"\b{name}: (True|False)\b", stdout)
    assert m, f"no '{name}: True/False' in:\n{stdout}"
    return m.group(1) == "True"


@pytest.fixture(scope="module")
def s1_loaded(paper: rdsr.Model) -> rdsr.StaticSolution:
    act = paper.actuation_from_rod_lengths(S1_RODS)
    return paper.solve(act, loads=[rdsr.PointForce("tip", TIP_FORCE)])


def test_every_example_is_tested() -> None:
    assert sorted(p.stem for p in EXAMPLES.glob("*.py")) == [
        "estimate_forces",
        "forward_statics",
        "plan_trajectory",
        "sensitivity_ellipsoid",
        "tracker_stream",
    ]


def test_forward_statics(tmp_path: Path, s1_loaded: rdsr.StaticSolution) -> None:
    code, out = run_example("forward_statics", tmp_path)
    assert code == 0, out
    tip = bracketed(line(out, "tip position [m]:"))
    rods = bracketed(line(out, "rod forces [N]:"))
    np.testing.assert_allclose(tip, s1_loaded.tip_position, rtol=0, atol=1e-8)
    np.testing.assert_allclose(rods, s1_loaded.u, rtol=0, atol=1e-8 * np.max(np.abs(s1_loaded.u)))
    assert flag(out, "converged") and flag(out, "stable")
    # The load moved the tip: the printed tip is not the unloaded one (S1 unloaded:
    # README table, tip z = 132.91 mm).
    assert abs(tip[2] - 0.13291) > 1e-3


def test_estimate_forces(tmp_path: Path, paper: rdsr.Model, s1_loaded: rdsr.StaticSolution) -> None:
    code, out = run_example("estimate_forces", tmp_path)
    assert code == 0, out
    force = bracketed(line(out, "estimated tip force [N]:"))
    sigma = bracketed(line(out, "1-sigma [N]:"))
    np.testing.assert_allclose(force, TIP_FORCE, rtol=0, atol=1e-6)
    assert line(out, "status:").split(",")[0].strip() == "ok"
    assert float(line(out, "largest error [N]:")) <= 1e-6
    # The 1-sigma is the posterior's at this estimate (sensor sigma 0.5 mm).
    e = rdsr.Estimator(paper, force_points=("tip",), sensor_sigma=5e-4).estimate(
        s1_loaded.actuator_lengths, s1_loaded.sensor_lengths
    )
    np.testing.assert_allclose(sigma, np.sqrt(np.diag(e.force_covariance)), rtol=1e-6)
    assert np.all(sigma > 0)


def test_sensitivity_ellipsoid(tmp_path: Path, paper: rdsr.Model) -> None:
    code, out = run_example("sensitivity_ellipsoid", tmp_path)
    assert code == 0, out
    eig = bracketed(line(out, "eigenvalues [m^2/N^2]:"))
    axes = np.stack([bracketed(line(out, f"nu_{i + 1} (local frame):")) for i in range(3)], axis=1)
    sol = paper.solve(paper.actuation_from_rod_lengths(S1_RODS))
    s = paper.sensitivity(sol, at="tip", variant="paper", frame="local")
    np.testing.assert_allclose(eig, s.eigenvalues, rtol=1e-8)
    assert np.all(np.diff(eig) > 0) and eig[0] > 0
    # Unit eigenvectors, each S nu = lambda nu (to the 9 printed decimals); the sign of
    # an eigenvector is arbitrary.
    np.testing.assert_allclose(axes.T @ axes, np.eye(3), atol=1e-8)
    np.testing.assert_allclose(s.matrix @ axes, axes * eig, atol=1e-8 * eig[-1])
    np.testing.assert_allclose(np.abs(np.sum(axes * s.axes, axis=0)), 1.0, atol=1e-8)


def test_tracker_stream(tmp_path: Path) -> None:
    code, out = run_example("tracker_stream", tmp_path)
    assert code == 0, out
    assert line(out, "samples:").split(",")[0].strip() == "20"
    assert flag(out, "all ok")
    last = bracketed(line(out, "last estimated tip force [N]:"))
    np.testing.assert_allclose(last, TIP_FORCE, rtol=0, atol=1e-6)
    assert "(status ok)" in out
    assert float(line(out, "largest error over the stream [N]:")) <= 1e-6


def test_plan_trajectory(tmp_path: Path, paper: rdsr.Model) -> None:
    code, out = run_example("plan_trajectory", tmp_path)
    assert code == 0, out
    weight = 0.3 * np.asarray(paper.gravity)
    loads = [rdsr.PointForce("tip", weight)]
    lo, hi = rdsr.planning.PAPER_ROD_BOUNDS
    targets = rdsr.planning.line_targets((0.19, 0.11), (0.32, -0.11), 30)[:3]
    for i, target in enumerate(targets):
        rods = bracketed(line(out, f"point {i + 1} rods [m]:"))
        assert np.all(rods >= lo - 1e-9) and np.all(rods <= hi + 1e-9), rods
        assert numbers(line(out, f"point {i + 1} error [m]:"))[0] <= 1e-10
        # Independent check: the printed rods (9 decimals) put the tip on the target
        # to the rounding's effect, and lambda_e is the library's at that solution.
        sol = paper.solve(paper.actuation_from_rod_lengths(rods), loads=loads)
        assert np.linalg.norm(sol.tip_position - target) < 1e-8
        s = paper.sensitivity(sol, at="tip", variant="paper", frame="global")
        lam = numbers(line(out, f"point {i + 1} lambda_e [m^2/N^2]:"))[0]
        assert lam == pytest.approx(s.along(weight), rel=1e-6)
