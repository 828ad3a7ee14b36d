"""Estimate the tip force of the paper robot from its rod and sensor lengths.

Simulates the measurements of ``forward_statics.py`` (configuration S1, 2 N at the
tip along the base's -z axis, gravity on): the rod length changes and the 18 sensor
length changes of the forward solve. Then estimates the tip force from them alone
(``rdsr.Estimator``, sensor sigma 0.5 mm) and prints the estimated force (N, base
frame), its 1-sigma (N, from the linearised posterior covariance) and the estimate's
status. Exits 1 if the status is not "ok" or the force is off by more than 1e-6 N.

Run: ``python examples/python/estimate_forces.py``
"""

import sys

import numpy as np

import rdsr

S1_RODS = [0.15, 0.16, 0.16, 0.29, 0.32, 0.29]  # m, absolute rod lengths 1..6
TIP_FORCE = np.array([0.0, 0.0, -2.0])  # N, base frame
TOLERANCE_N = 1e-6


def main() -> int:
    model = rdsr.Model.paper()
    actuation = model.actuation_from_rod_lengths(S1_RODS)
    truth = model.solve(actuation, loads=[rdsr.PointForce("tip", TIP_FORCE)])
    rods, sensors = truth.actuator_lengths, truth.sensor_lengths  # the "measurements", m

    estimator = rdsr.Estimator(model, force_points=("tip",), sensor_sigma=5e-4)
    e = estimator.estimate(rods, sensors)
    force = e.forces[0]
    sigma = np.sqrt(np.diag(e.force_covariance))
    error = float(np.max(np.abs(force - TIP_FORCE)))
    np.set_printoptions(precision=9, suppress=True, linewidth=200)
    print(f"estimated tip force [N]: {force}")
    print(f"1-sigma [N]: {sigma}")
    print(f"status: {e.status}, iterations: {e.iterations}")
    print(f"largest error [N]: {error:.3e}")
    return 0 if e.status == "ok" and error <= TOLERANCE_N else 1


if __name__ == "__main__":
    sys.exit(main())
