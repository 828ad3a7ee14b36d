"""The ``rdsr`` command, run as a subprocess."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

import rdsr
from conftest import S1_RODS
from rdsr.paper import CONFIGURATIONS

PAPER_TOML = str(resources.files("rdsr").joinpath("robots", "rdsr_2module.toml"))


def rdsr_command() -> list[str]:
    """The installed console script next to this interpreter, else ``python -m rdsr.cli``."""
    script = Path(sys.executable).parent / "rdsr"
    if script.is_file():
        return [str(script)]
    found = shutil.which("rdsr")
    return [found] if found else [sys.executable, "-m", "rdsr.cli"]


def run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [*rdsr_command(), *args], capture_output=True, text=True, timeout=120, check=False
    )


def test_console_script_is_installed() -> None:
    assert (Path(sys.executable).parent / "rdsr").is_file()


def test_demo_prints_every_configuration(paper: rdsr.Model, tmp_path: Path) -> None:
    proc = run("demo", "--out", str(tmp_path))
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    assert "tip x" in proc.stdout and "[mm]" in proc.stdout and "[N]" in proc.stdout
    rows = {line.split()[0]: line for line in lines if line[:2] in {f"S{k}" for k in range(8)}}
    assert set(rows) == set(CONFIGURATIONS)
    # The printed tip of S1 is the library's, in mm.
    sol = paper.solve(paper.actuation_from_rod_lengths(CONFIGURATIONS["S1"]))
    tip_mm = [float(v) for v in rows["S1"].split()[1:4]]
    np.testing.assert_allclose(tip_mm, sol.tip_position * 1e3, atol=0.006)
    # ... and so are its rod forces (N) and the iteration count.
    cells = rows["S1"].split("|")
    np.testing.assert_allclose([float(v) for v in cells[1].split()], sol.u, atol=6e-4)
    assert int(cells[2].split()[0]) == sol.iterations
    # S6 is the straight arm: the tip hangs at (338, 0, 0) mm.
    assert [float(v) for v in rows["S6"].split()[1:4]] == pytest.approx([338.0, 0.0, 0.0], abs=0.01)


def test_simulate_json_matches_the_library(paper: rdsr.Model) -> None:
    rods = ",".join(str(v) for v in S1_RODS)
    proc = run(
        "simulate", "--robot", PAPER_TOML, "--rod-lengths", rods, "--tip-force", "0,0,-1", "--json"
    )
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    sol = paper.solve(
        paper.actuation_from_rod_lengths(S1_RODS), [rdsr.PointForce("tip", [0.0, 0.0, -1.0])]
    )
    assert out["robot"] == "rdsr_2module"
    assert out["converged"] is True
    assert out["iterations"] == sol.iterations
    np.testing.assert_allclose(out["tip_position_m"], sol.tip_position, rtol=0, atol=1e-12)
    np.testing.assert_allclose(out["actuator_forces_N"], sol.u, rtol=0, atol=1e-9)
    np.testing.assert_allclose(out["sensor_length_changes_m"], sol.sensor_lengths, atol=1e-12)
    assert len(out["q"]) == 18
    assert out["actuator_names"] == paper.actuator_names


def test_simulate_text_output() -> None:
    rods = ",".join(str(v) for v in S1_RODS)
    proc = run("simulate", "--robot", PAPER_TOML, "--rod-lengths", rods)
    assert proc.returncode == 0, proc.stderr
    assert "tip position [mm]:" in proc.stdout
    assert proc.stdout.count(" N ") >= 6
    assert "converged in" in proc.stdout


def test_simulate_force_controlled_robot() -> None:
    path = resources.files("rdsr").joinpath("robots", "tendon_3.toml")
    if not path.is_file():
        pytest.skip("tendon_3.toml not bundled yet")
    proc = run("simulate", "--robot", str(path), "--actuation", "1.0,0,0", "--json")
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    np.testing.assert_allclose(out["actuator_forces_N"], [1.0, 0.0, 0.0])


def test_simulate_wrong_number_of_rod_lengths() -> None:
    proc = run("simulate", "--robot", PAPER_TOML, "--rod-lengths", "0.16,0.16")
    assert proc.returncode == 2
    assert "lengths: expected shape (6,), got (2,)" in proc.stderr


def test_simulate_bad_robot_file(tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x"\nwheels = 4\n')
    proc = run("simulate", "--robot", str(bad), "--rod-lengths", "0.1")
    assert proc.returncode == 2
    assert "wheels" in proc.stderr and "line 2" in proc.stderr


def test_simulate_unreachable_target_exits_1() -> None:
    proc = run("simulate", "--robot", PAPER_TOML, "--rod-lengths", "0.16,0.16,0.16,0.16,0.48,0.32")
    assert proc.returncode == 1
    assert "did not converge" in proc.stderr


def test_simulate_rejects_malformed_numbers() -> None:
    proc = run("simulate", "--rod-lengths", "0.16,abc")
    assert proc.returncode == 2
    assert "comma-separated numbers" in proc.stderr


def test_noise_study_prints_the_paper_cases() -> None:
    proc = run("noise-study", "--trials", "2", "--seed", "1")
    assert proc.returncode == 0, proc.stderr
    rows = [line for line in proc.stdout.splitlines() if line[:2] in {"S4", "S5"}]
    assert len(rows) == 12  # S4, S5 x (x_l, z_l) x 3 error bounds
    for case, paper in [("S4 x_l", "up to 2 N"), ("S4 z_l", "about 0.6 N")]:
        assert sum(r.startswith(case) and r.endswith(paper) for r in rows) == 3
    assert "2 trials per row" in proc.stdout


def test_noise_study_json_matches_the_library() -> None:
    proc = run("noise-study", "--trials", "2", "--json")
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out["seed"] == 0 and len(out["rows"]) == 12
    first = out["rows"][0]
    assert (first["configuration"], first["axis"], first["ds"]) == ("S4", "x_l", 0.2e-3)
    expected = rdsr.study.noise_study(
        rdsr.Model.paper(), CONFIGURATIONS["S4"], [2.0, 0.0, 0.0], ds=(0.2e-3,), trials=2
    )[0]
    for key, value in expected.items():
        assert first[key] == pytest.approx(value, rel=1e-12), key


def test_noise_study_rejects_zero_trials() -> None:
    proc = run("noise-study", "--trials", "0")
    assert proc.returncode == 2
    assert "--trials" in proc.stderr
