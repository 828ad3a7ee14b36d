"""The tip sensitivity ellipsoid of the paper robot at S1 without load.

Configuration S1 of the bundled two-module robot (gravity on, no external load),
the paper's variant (M11: rod forces held fixed, elastic stiffness only), in the
tip's local frame (x = backbone tangent). ``S = Jh^T Jh`` maps a force at the tip to
the sensors' response; prints its eigenvalues (m^2/N^2, ascending) and eigenvectors
(the principal axes nu_1, nu_2, nu_3, one per line, local frame).

Run: ``python examples/python/sensitivity_ellipsoid.py``
"""

import sys

import numpy as np

import rdsr

S1_RODS = [0.15, 0.16, 0.16, 0.29, 0.32, 0.29]  # m, absolute rod lengths 1..6


def main() -> int:
    model = rdsr.Model.paper()
    sol = model.solve(model.actuation_from_rod_lengths(S1_RODS))
    s = model.sensitivity(sol, at="tip", variant="paper", frame="local")
    np.set_printoptions(precision=9, suppress=False, linewidth=200)
    print(f"eigenvalues [m^2/N^2]: {s.eigenvalues}")
    for i in range(3):
        print(f"nu_{i + 1} (local frame): {s.axes[:, i]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
