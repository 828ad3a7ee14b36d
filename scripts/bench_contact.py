"""Wall time of one contact localisation (``rdsr.ContactEstimator.estimate``).

On the paper robot in configuration S1, noise-free samples with a 1 N force at
``--samples`` random arc lengths in [0.12, 0.33] m: a global search for one contact in
[0.10, 0.338] m, a global search for two contacts (in [0.10, 0.21] and [0.21, 0.338] m,
the second force at 0.30 m), a local refinement from the previous location (the
tracker's step, a contact moved by 5 mm), and the fixed-point ``rdsr.Estimator``
for scale. Prints the median and 90th percentile wall times and the median number of
inner estimates per call (that count does not depend on the machine's load). Quote
timings with the machine's load.

Run with ``.venv/bin/python scripts/bench_contact.py [--samples N]`` after
``scripts/setup.sh`` (release build). Not part of the test command.
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable

import numpy as np

import rdsr
from rdsr.paper import CONFIGURATIONS


def measure(model: rdsr.Model, loads: list[tuple[float, np.ndarray]]) -> tuple[np.ndarray, ...]:
    sol = model.solve(
        model.actuation_from_rod_lengths(CONFIGURATIONS["S1"]),
        loads=[rdsr.PointForce(s, f) for s, f in loads],
    )
    return sol.actuator_lengths, sol.sensor_lengths


def report(name: str, calls: list[Callable[[], int]]) -> None:
    times, evals = [], []
    for call in calls:
        t = time.perf_counter()
        evals.append(call())
        times.append(time.perf_counter() - t)
    times.sort()
    p90 = times[min(len(times) - 1, int(0.9 * len(times)))]
    print(
        f"{name:<34} median {statistics.median(times) * 1e3:7.1f} ms   p90 {p90 * 1e3:7.1f} ms"
        f"   inner estimates per call: median {statistics.median(evals):.0f}"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    model = rdsr.Model.paper()
    length = model.length
    one = rdsr.ContactEstimator(model, [rdsr.Contact(between=(0.10, length))], sensor_sigma=2e-4)
    two = rdsr.ContactEstimator(
        model,
        [rdsr.Contact(between=(0.10, 0.21)), rdsr.Contact(between=(0.21, length))],
        sensor_sigma=2e-4,
    )
    fixed = rdsr.Estimator(model, [0.2], sensor_sigma=2e-4)
    samples = []
    for _ in range(args.samples):
        s = float(rng.uniform(0.12, 0.33))
        d = rng.normal(size=3)
        f = d / np.linalg.norm(d)
        samples.append(
            (s, f, measure(model, [(s, f)]), measure(model, [(min(s + 0.005, length), f)]))
        )
    pairs = [
        measure(model, [(float(rng.uniform(0.11, 0.20)), f), (0.30, np.array([0.0, 0.6, 0.4]))])
        for _, f, _, _ in samples
    ]

    def run_one(m: tuple[np.ndarray, ...]) -> Callable[[], int]:
        return lambda: one.estimate(*m).evaluations

    def run_local(m0: tuple[np.ndarray, ...], m1: tuple[np.ndarray, ...]) -> Callable[[], int]:
        first = one.estimate(*m0)
        return lambda: one.estimate(*m1, start=first).evaluations

    def run_two(m: tuple[np.ndarray, ...]) -> Callable[[], int]:
        return lambda: two.estimate(*m).evaluations

    def run_fixed(m: tuple[np.ndarray, ...]) -> Callable[[], int]:
        return lambda: (fixed.estimate(*m), 1)[1]

    print(f"paper robot, S1, {args.samples} samples per row")
    report("one contact, global search", [run_one(m) for _, _, m, _ in samples])
    report("one contact, local (moved 5 mm)", [run_local(m0, m1) for _, _, m0, m1 in samples])
    report("two contacts, global search", [run_two(m) for m in pairs])
    report("fixed point (rdsr.Estimator)", [run_fixed(m) for _, _, m, _ in samples])


if __name__ == "__main__":
    main()
