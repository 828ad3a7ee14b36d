"""Track a ramping tip force on a stream of measurements, sample by sample.

Configuration S1 of the bundled two-module robot (gravity on). A 20-sample stream
in which the tip force ramps linearly from 0 to 2 N along the base's -z axis; the
measurements (rod and sensor length changes) of each sample come from a forward
solve (warm-started from the previous sample). ``rdsr.Tracker`` estimates each
sample warm-started from the last. Prints the last estimate and the largest force
error over the stream; exits 1 if any estimate is not "ok" or the largest error
exceeds 1e-6 N.

Run: ``python examples/python/tracker_stream.py``
"""

import sys

import numpy as np

import rdsr

S1_RODS = [0.15, 0.16, 0.16, 0.29, 0.32, 0.29]  # m, absolute rod lengths 1..6
SAMPLES = 20
FINAL_FORCE = np.array([0.0, 0.0, -2.0])  # N, base frame
TOLERANCE_N = 1e-6


def main() -> int:
    model = rdsr.Model.paper()
    actuation = model.actuation_from_rod_lengths(S1_RODS)
    tracker = rdsr.Tracker(rdsr.Estimator(model, force_points=("tip",), sensor_sigma=5e-4))
    worst, all_ok, sol, e = 0.0, True, None, None
    for k in range(SAMPLES):
        force = FINAL_FORCE * k / (SAMPLES - 1)
        sol = model.solve(actuation, loads=[rdsr.PointForce("tip", force)], start=sol)
        e = tracker.update(sol.actuator_lengths, sol.sensor_lengths)
        worst = max(worst, float(np.max(np.abs(e.forces[0] - force))))
        all_ok = all_ok and e.status == "ok"
    assert e is not None
    np.set_printoptions(precision=9, suppress=True, linewidth=200)
    print(f"samples: {SAMPLES}, all ok: {all_ok}")
    print(f"last estimated tip force [N]: {e.forces[0]} (status {e.status})")
    print(f"largest error over the stream [N]: {worst:.3e}")
    return 0 if all_ok and worst <= TOLERANCE_N else 1


if __name__ == "__main__":
    sys.exit(main())
