"""rdsr: shape and 3-D force estimation for rod-driven continuum robots.

A geometric variable-strain (GVS) Cosserat-rod model of soft continuum robots,
computed by the Rust engine gvs-core (``rdsr._core``). SI units throughout:
m, N, N m, m/s^2, s; positions and forces are in the global (base) frame unless
a name says otherwise (``forces_local``: the local frame of the force point).

>>> import rdsr
>>> model = rdsr.Model.paper()
>>> lengths = [0.15, 0.16, 0.16, 0.29, 0.32, 0.29]          # rod readings, m
>>> sol = model.solve(model.actuation_from_rod_lengths(lengths),
...                   loads=[rdsr.PointForce("tip", [0.0, 0.0, -1.0])])
>>> sol.tip_position                                          # m, global  # doctest: +SKIP
>>> est = rdsr.Estimator(model, force_points=("tip",))
>>> e = est.estimate(sol.actuator_lengths, sol.sensor_lengths)
>>> e.forces                                                  # N, global, (1, 3)  # doctest: +SKIP
"""

from __future__ import annotations

from rdsr import study
from rdsr._core import ConvergenceError, Estimate, RobotFileError, StaticSolution
from rdsr._core import __version__ as _core_version
from rdsr.estimation import Estimator, Tracker
from rdsr.model import Model, PointForce

__version__ = _core_version

__all__ = [
    "ConvergenceError",
    "Estimate",
    "Estimator",
    "Model",
    "PointForce",
    "RobotFileError",
    "StaticSolution",
    "Tracker",
    "__version__",
    "study",
]
