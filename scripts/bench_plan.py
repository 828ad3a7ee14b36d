"""Planner timings on the paper robot (rdsr.planning over gvs_core::planning).

- one bounded inverse solve: the tip to each of the paper trajectory's 30 targets
  (300 gf at the tip, rods inside the paper's range 0.14-0.18 / 0.26-0.35 m), each a
  fresh ``plan_point`` from the straight arm (target: at most 5 ms each), and the
  same solves warm-started along the path (``plan_path`` without an objective);
- a 30-point optimised trajectory: ``plan_path`` over the same line, maximising (and
  minimising) lambda_e along the weight, step between points <= 10 mm, for the
  "paper" and "exact" variants (target: at most 2 s).

Prints the median (and min) wall time of ``--repeat`` runs. Timings depend on the
machine's load: say whether other work ran beside it. Run with
``.venv/bin/python scripts/bench_plan.py [--repeat N]`` after ``scripts/setup.sh``
(release build). Not part of the test command.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

import rdsr
from rdsr import planning


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=5, help="repetitions (default 5)")
    args = ap.parse_args()
    model = rdsr.Model.paper()
    w = 0.3 * np.asarray(model.gravity)
    loads = [rdsr.PointForce("tip", w)]
    targets = planning.line_targets((0.19, 0.11), (0.32, -0.11), 30)
    times = []
    for _ in range(args.repeat):
        for t in targets:
            t0 = time.perf_counter()
            planning.plan_point(model, t, loads, bounds=planning.PAPER_ROD_BOUNDS)
            times.append(time.perf_counter() - t0)
    print(
        f"bounded inverse solve (30 targets x {args.repeat}): median "
        f"{statistics.median(times) * 1e3:.2f} ms, min {min(times) * 1e3:.2f} ms, "
        f"max {max(times) * 1e3:.2f} ms (target <= 5 ms)"
    )
    warm = []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        p = planning.plan_path(model, targets, loads, bounds=planning.PAPER_ROD_BOUNDS)
        warm.append((time.perf_counter() - t0) / len(targets))
    print(
        f"bounded inverse along the path (warm-started, per point): median "
        f"{statistics.median(warm) * 1e3:.2f} ms, min {min(warm) * 1e3:.2f} ms; "
        f"reached {int(p.reached.sum())}/30"
    )
    for variant in ("paper", "exact"):
        for sense in ("max", "min"):
            runs = []
            for _ in range(args.repeat):
                t0 = time.perf_counter()
                p = planning.plan_path(
                    model,
                    targets,
                    loads,
                    bounds=planning.PAPER_ROD_BOUNDS,
                    objective=sense,
                    direction=w,
                    variant=variant,
                    max_step=0.01,
                    starts=4,
                    max_opt_iterations=30,
                )
                runs.append(time.perf_counter() - t0)
            st = {s: p.status.count(s) for s in sorted(set(p.status))}
            print(
                f"30-point trajectory, {sense} lambda_e ({variant}): median "
                f"{statistics.median(runs):.2f} s, min {min(runs):.2f} s (target <= 2 s); "
                f"reached {int(p.reached.sum())}/30, status {st}"
            )


if __name__ == "__main__":
    main()
