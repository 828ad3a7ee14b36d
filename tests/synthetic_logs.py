"""Synthetic logs shared by the batch and CLI tests: a slowly varying S7
trajectory with a known tip force, simulated by the forward model and turned
into sensor resistances by the paper's calibration.

A plain module (not a test file, not conftest) so that both ``pytest tests``
and ``python -m pytest tests`` import it the same way: pytest puts this
directory on ``sys.path`` for the test files in it.
"""

from __future__ import annotations

import numpy as np

import rdsr
from rdsr.calibration import Calibration
from rdsr.logs import LogData, LogSchema

#: Paper configuration S7 (docs/method.md section 7): rod readings, m.
S7 = np.array([0.15, 0.163, 0.163, 0.319, 0.313, 0.319])


def synthetic_log(model: rdsr.Model, n: int) -> tuple[LogData, Calibration]:
    """``n`` samples 10 ms apart: rods near S7 (m), resistances (ohm), tip forces (N)."""
    cal = Calibration.from_model(model, r0=100.0)
    rods = np.empty((n, 6))
    res = np.empty((n, 18))
    forces = np.empty((n, 1, 3))
    start = None
    for i in range(n):
        rods[i] = S7 + 2e-4 * np.sin(0.3 * i) * np.array([1, -1, 0, 0.5, 0, -0.5])
        f = np.array([0.3, -0.8 + 0.05 * i, 1.0])
        sol = model.solve(
            model.actuation_from_rod_lengths(rods[i]),
            loads=[rdsr.PointForce("tip", f)],
            start=start,
        )
        start = sol
        res[i] = cal.inverse(sol.sensor_lengths)
        forces[i, 0] = f
    schema = LogSchema.from_robot(model, "absolute", "resistance", force_points=("tip",))
    return LogData(schema, np.arange(n) * 0.01, rods, res, forces), cal
