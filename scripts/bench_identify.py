"""Benchmark of rdsr.identify: the study's 27-parameter fit of N samples, all fitted.

    .venv/bin/python scripts/bench_identify.py [--samples 2000] [--repeat 3]

Prints the wall time of each fit and the median, with the iterations and batch
evaluations; say whether the machine was loaded when quoting the numbers.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from identify_study import (
    GAINS,
    POSITION_NOISE,
    SENSOR_NOISE,
    camera_truth,
    experiment,
    truth_robot,
)
from rdsr.identify import IdentificationData, identify, simulate
from rdsr.model import Model, paper_robot_text


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=2000, help="samples (a multiple of 4)")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    text = paper_robot_text()
    model = Model.from_toml_str(text)
    readings, loads, labels = experiment(model, args.samples // 4, seed=0)
    r, t = camera_truth()
    gains = np.array([GAINS.get(s, 1.0) for s in model.sensor_names])
    clean, ok = simulate(
        truth_robot(text), readings, loads, [model.length], camera=(r, t), sensor_gain=gains
    )
    rng = np.random.default_rng(1)
    assert clean.sensors is not None
    data = IdentificationData(
        clean.readings,
        clean.loads,
        clean.points_at,
        clean.positions + rng.normal(0.0, POSITION_NOISE, clean.positions.shape),
        clean.sensors + rng.normal(0.0, SENSOR_NOISE, clean.sensors.shape),
        labels[ok],
    )
    fit = ["bending", "rod_modulus", "density", "camera", "sensor_gain"]
    times = []
    for k in range(args.repeat):
        t0 = time.perf_counter()
        res = identify(
            text,
            data,
            fit,
            position_noise=POSITION_NOISE,
            sensor_noise=SENSOR_NOISE,
            test_fraction=0.0,
        )
        times.append(time.perf_counter() - t0)
        print(
            f"run {k + 1}: {len(res.fit_index)} samples, {len(res.names)} parameters, "
            f"{res.iterations} iterations, {res.evaluations} evaluations, {times[-1]:.1f} s, "
            f"converged={res.converged}"
        )
    print(
        f"median {statistics.median(times):.1f} s over {args.repeat} runs "
        f"(os.cpu_count() = {os.cpu_count()})"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
