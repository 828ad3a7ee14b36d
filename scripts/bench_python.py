"""Binding overhead of ``rdsr.Model.solve`` on the paper robot.

Solves configuration S1 (docs/method.md section 7) with a 3 N tip load (global -z,
lateral to the hanging arm), warm-started from the neighbouring solution with
a 2.9 N load, many times, and prints in microseconds the median Python wall
time of a call, the median Rust-side ``solve_time_s`` and their difference
(the binding overhead: argument conversion and checks, the GIL hand-off,
building the result). The same is measured for the raw ``rdsr._core`` call
(no Python wrapper).

Run with ``.venv/bin/python scripts/bench_python.py [--calls N]`` after
``scripts/setup.sh`` (which builds the extension in release mode).
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable

import numpy as np

import rdsr
from rdsr.paper import CONFIGURATIONS


def measure(call: Callable[[], rdsr.StaticSolution], calls: int) -> tuple[float, float]:
    """Median wall time and median Rust-side solve time of ``call``, both in s."""
    for _ in range(min(50, calls)):
        call()
    wall, rust = [], []
    for _ in range(calls):
        t0 = time.perf_counter_ns()
        sol = call()
        wall.append((time.perf_counter_ns() - t0) * 1e-9)
        rust.append(sol.solve_time_s)
    return statistics.median(wall), statistics.median(rust)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=2000, help="timed calls (default 2000)")
    args = parser.parse_args()

    model = rdsr.Model.paper()
    actuation = model.actuation_from_rod_lengths(CONFIGURATIONS["S1"])
    start = model.solve(actuation, [rdsr.PointForce("tip", [0.0, 0.0, -2.9])])
    loads = [rdsr.PointForce("tip", [0.0, 0.0, -3.0])]
    sol = model.solve(actuation, loads, start=start)
    raw_loads = [(model.length, np.array([0.0, 0.0, -3.0]), np.zeros(3))]

    print(
        f"{model.name}: S1, 3 N tip load, warm start from the 2.9 N solution "
        f"({sol.iterations} iterations per solve), {args.calls} calls"
    )
    print(f"{'call':28} {'wall [us]':>10} {'rust [us]':>10} {'overhead [us]':>14}")
    cases: list[tuple[str, Callable[[], rdsr.StaticSolution]]] = [
        ("rdsr.Model.solve", lambda: model.solve(actuation, loads, start=start)),
        (
            "rdsr._core.Model.solve",
            lambda: model._core.solve(actuation, raw_loads, start=start),
        ),
    ]
    for name, call in cases:
        wall, rust = measure(call, args.calls)
        print(f"{name:28} {wall * 1e6:10.1f} {rust * 1e6:10.1f} {(wall - rust) * 1e6:14.1f}")


if __name__ == "__main__":
    main()
