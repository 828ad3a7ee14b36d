"""Forward statics of the paper robot: configuration S1 with a 2 N tip force.

The bundled two-module robot (``rdsr_2module``, gravity on, as in its robot file)
at configuration S1: rod readings (0.15, 0.16, 0.16, 0.29, 0.32, 0.29) m (absolute
lengths of rods 1..6), a 2 N force at the tip along the base's -z axis. Prints the
tip position (m, base frame), the rod forces (N, tension positive) and whether the
solve converged to a stable equilibrium; exits 1 if it did not.

Run: ``python examples/python/forward_statics.py``
"""

import sys

import numpy as np

import rdsr

S1_RODS = [0.15, 0.16, 0.16, 0.29, 0.32, 0.29]  # m, absolute rod lengths 1..6
TIP_FORCE = [0.0, 0.0, -2.0]  # N, base frame


def main() -> int:
    model = rdsr.Model.paper()
    actuation = model.actuation_from_rod_lengths(S1_RODS)  # length changes, m
    sol = model.solve(actuation, loads=[rdsr.PointForce("tip", TIP_FORCE)])
    np.set_printoptions(precision=9, suppress=True, linewidth=200)
    print(f"robot: {model.name}, {model.n_dof} DOF, gravity {model.gravity} m/s^2")
    print(f"tip position [m]: {sol.tip_position}")
    print(f"rod forces [N]: {sol.u}")
    print(f"converged: {sol.converged}, stable: {sol.stable}, iterations: {sol.iterations}")
    return 0 if sol.converged and sol.stable else 1


if __name__ == "__main__":
    sys.exit(main())
