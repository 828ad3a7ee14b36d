"""Streaming estimation rate of ``rdsr.Tracker`` on the paper robot.

A synthetic 1 kHz stream of the paper robot around configuration S7 (docs/method.md
section 7): every rod moves sinusoidally by up to 1 mm (period 5 s, a phase per
rod) and a tip force of about 1 N turns slowly (periods 7, 9 and 11 s). The
measurements (actuator and sensor length changes) of every sample are
precomputed by warm-started forward solves; the timed loop is only
``tracker.update`` over all samples, one estimate per sample (tip force, free
model, no prior). Prints samples per second (target: at least 1000), the
iterations per sample and the worst force error against the simulated force.

Run with ``.venv/bin/python scripts/bench_tracker.py [--samples N]`` after
``scripts/setup.sh`` (release build). Not part of the test command.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import rdsr
from rdsr.paper import CONFIGURATIONS

RATE_HZ = 1000.0


def trajectory(model: rdsr.Model, samples: int) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """(actuator length changes m, sensor length changes m, tip force N global) per sample."""
    base = model.actuation_from_rod_lengths(CONFIGURATIONS["S7"])
    phase = 1.1 * np.arange(model.n_actuators)
    out = []
    sol = None
    for i in range(samples):
        t = i / RATE_HZ
        actuation = base + 1e-3 * np.sin(2 * np.pi * t / 5.0 + phase)
        force = np.array(
            [
                0.3 * np.sin(2 * np.pi * t / 7.0),
                1.0 * np.cos(2 * np.pi * t / 9.0),
                0.5 + 0.5 * np.sin(2 * np.pi * t / 11.0),
            ]
        )
        sol = model.solve(actuation, [rdsr.PointForce("tip", force)], start=sol)
        out.append((sol.actuator_lengths, sol.sensor_lengths, force))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=10_000, help="samples (default 10000)")
    args = parser.parse_args()

    model = rdsr.Model.paper()
    t0 = time.perf_counter()
    stream = trajectory(model, args.samples)
    t_pre = time.perf_counter() - t0
    tracker = rdsr.Tracker(rdsr.Estimator(model, force_points=("tip",)))
    iterations = np.empty(len(stream), dtype=int)
    worst = 0.0
    t0 = time.perf_counter()
    for i, (ya, ys, force) in enumerate(stream):
        e = tracker.update(ya, ys)
        iterations[i] = e.iterations
        worst = max(worst, float(np.linalg.norm(e.forces[0] - force)))
    wall = time.perf_counter() - t0
    print(
        f"{model.name}: {len(stream)} samples at {RATE_HZ:g} Hz around S7 "
        f"(precomputed by forward solves in {t_pre:.1f} s)"
    )
    print(
        f"tracker: {len(stream) / wall:.0f} samples/s ({wall / len(stream) * 1e6:.0f} us per "
        f"sample), iterations per sample mean {iterations.mean():.2f}, max {iterations.max()}, "
        f"worst force error {worst:.1e} N"
    )


if __name__ == "__main__":
    main()
