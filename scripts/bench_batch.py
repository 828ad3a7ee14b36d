"""Benchmark: `rdsr estimate` end to end on a 10,000-row synthetic log of the paper robot.

Builds the log (rods moving slowly around S7, a slowly turning 1.5 N tip force,
resistances from the paper's calibration table with R0 = 100 ohm), writes it as
CSV, then runs the `rdsr estimate` command on it as a subprocess and reports rows
per second (target >= 1,000). Not part of the test command.

    .venv/bin/python scripts/bench_batch.py [--rows 10000]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import rdsr
from rdsr.calibration import Calibration
from rdsr.logs import LogData, LogSchema, write_csv

S7 = np.array([0.15, 0.163, 0.163, 0.319, 0.313, 0.319])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", type=int, default=10_000)
    n = ap.parse_args().rows
    model = rdsr.Model.paper()
    cal = Calibration.from_model(model, r0=100.0)
    t0 = time.perf_counter()
    rods = np.empty((n, 6))
    lengths = np.empty((n, 18))
    forces = np.empty((n, 1, 3))
    sol = None
    for i in range(n):
        ph = 2 * np.pi * i / n
        rods[i] = S7 + 1e-3 * np.sin(3 * ph) * np.array([1, -1, 0, 0.5, 0, -0.5])
        f = 1.5 * np.array([0.2, np.cos(5 * ph), np.sin(5 * ph)])
        sol = model.solve(
            model.actuation_from_rod_lengths(rods[i]), [rdsr.PointForce("tip", f)], start=sol
        )
        lengths[i] = sol.sensor_lengths
        forces[i, 0] = f
    schema = LogSchema.from_robot(model, "absolute", "resistance", force_points=("tip",))
    with tempfile.TemporaryDirectory() as d:
        log, out, table = Path(d) / "log.csv", Path(d) / "est.csv", Path(d) / "cal.toml"
        write_csv(log, LogData(schema, np.arange(n) * 1e-3, rods, cal.inverse(lengths), forces))
        cal.to_toml(table)
        print(f"built a {n}-row log in {time.perf_counter() - t0:.1f} s")
        exe = Path(sys.executable).parent / "rdsr"
        cmd = [str(exe), "estimate", "--log", str(log), "--out", str(out)]
        t1 = time.perf_counter()
        proc = subprocess.run(
            [*cmd, "--calibration", str(table), "--quiet"], capture_output=True, text=True
        )
        wall = time.perf_counter() - t1
        print(proc.stdout.strip())
        if proc.returncode != 0:
            print(proc.stderr, file=sys.stderr)
            return proc.returncode
        print(
            f"end to end (start, read, estimate, write): {n / wall:.0f} rows/s, {wall:.2f} s"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
