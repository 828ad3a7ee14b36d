"""The data-pipeline commands as subprocesses: rdsr calibrate, rdsr estimate, rdsr demo."""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

import numpy as np

import rdsr
from rdsr.calibration import Calibration
from rdsr.logs import write_csv
from synthetic_logs import synthetic_log


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    exe = Path(sys.executable).parent / "rdsr"
    return subprocess.run(
        [str(exe), *args], capture_output=True, text=True, timeout=300, check=False
    )


def test_calibrate_recovers_the_table(tmp_path: Path) -> None:
    model = rdsr.Model.paper()
    cal = Calibration.from_model(model, r0=100.0)
    data = tmp_path / "cal.csv"
    with open(data, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["sensor", "resistance", "strain"])
        for s in list(cal)[:4]:
            for x in np.linspace(-0.01, 0.03, 9):
                w.writerow(
                    [s.name, repr(float(100.0 * (1 + x))), repr(float(s.a * x * x + s.b * x + s.c))]
                )
    out = tmp_path / "table.toml"
    proc = _run("calibrate", "--data", str(data), "--out", str(out), "--r0", "100")
    assert proc.returncode == 0, proc.stderr
    assert "S1" in proc.stdout and "R^2" in proc.stdout
    back = Calibration.from_toml(out)
    for s in list(cal)[:4]:
        got = back[s.name]
        assert abs(got.a - s.a) < 1e-8 and abs(got.b - s.b) < 1e-9 and abs(got.c - s.c) < 1e-10
    # A sensor the robot does not have is an error naming it.
    with open(data, "a", newline="") as f:
        csv.writer(f).writerow(["S99", "100.0", "0.0"])
    bad = _run("calibrate", "--data", str(data), "--out", str(out), "--r0", "100", "--force")
    assert bad.returncode == 2 and "S99" in bad.stderr


def test_estimate_command_writes_every_row(tmp_path: Path) -> None:
    model = rdsr.Model.paper()
    data, cal = synthetic_log(model, 6)
    log = tmp_path / "log.csv"
    write_csv(log, data)
    table = tmp_path / "table.toml"
    cal.to_toml(table)
    out = tmp_path / "est.csv"
    proc = _run("estimate", "--log", str(log), "--out", str(out), "--calibration", str(table))
    assert proc.returncode == 0, proc.stderr
    assert "rows 6, failures 0" in proc.stdout and "force RMSE" in proc.stdout
    with open(out, newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 6
    assert "status: ok 6" in proc.stdout
    assert [r["status"] for r in rows] == ["ok"] * 6
    est = np.array([[float(r[f"f{c}_tip"]) for c in "xyz"] for r in rows])
    assert np.max(np.abs(est - data.forces[:, 0])) < 1e-5
    missing = _run("estimate", "--log", str(tmp_path / "nope.csv"), "--out", str(out))
    assert missing.returncode == 2 and "nope.csv" in missing.stderr


def test_demo_runs_the_trajectory_experiment(tmp_path: Path) -> None:
    proc = _run("demo", "--out", str(tmp_path))
    assert proc.returncode == 0, proc.stderr
    assert "S7" in proc.stdout and "force RMSE against the truth" in proc.stdout
    assert (tmp_path / "trajectory_log.mcap").stat().st_size > 1000
    assert (tmp_path / "trajectory_forces.png").stat().st_size > 10_000
