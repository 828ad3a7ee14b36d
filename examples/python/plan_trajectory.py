"""Planned rod commands for the first three points of the paper's trajectory.

The bundled two-module robot with a 300 gf weight at the tip: rods bounded to the
range of the paper's configurations (rods 1-3 in 0.14-0.18 m, rods 4-6 in
0.26-0.35 m), the commands that maximise the projected eigenvalue lambda_e along the
weight (paper variant, M11), at most 10 mm of change per rod between points. Prints,
per point, the rod lengths (m), the tip's miss (m) and lambda_e (m^2/N^2).

Run: ``python examples/python/plan_trajectory.py``
"""

import sys

import numpy as np

import rdsr
from rdsr import planning


def main() -> int:
    model = rdsr.Model.paper()
    weight = 0.3 * np.asarray(model.gravity)  # N, global
    loads = [rdsr.PointForce("tip", weight)]
    targets = planning.line_targets((0.19, 0.11), (0.32, -0.11), 30)[:3]
    plan = planning.plan_path(
        model,
        targets,
        loads,
        bounds=planning.PAPER_ROD_BOUNDS,
        objective="max",
        direction=weight,
        variant="paper",
        max_step=0.01,
    )
    np.set_printoptions(precision=9, suppress=False, linewidth=200)
    for i in range(len(targets)):
        if not plan.reached[i]:
            print(f"point {i + 1}: unreachable: {plan.failures}")
            return 1
        print(f"point {i + 1} rods [m]: {plan.commands[i]}")
        print(f"point {i + 1} error [m]: {plan.error[i]:.3e}")
        print(f"point {i + 1} lambda_e [m^2/N^2]: {plan.lam[i]:.9e}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
