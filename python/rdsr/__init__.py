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
>>> s = model.sensitivity(sol, at="tip", variant="exact", frame="local")
>>> s.eigenvalues, s.axes, s.lambda_tangent                   # m^2/N^2, (3, 3)  # doctest: +SKIP

Plots (matplotlib, Agg backend, PNG files) are in :mod:`rdsr.plots`, imported
on demand.
"""

from __future__ import annotations

from rdsr import study
from rdsr._core import ConvergenceError, Estimate, RobotFileError, Sensitivity, StaticSolution
from rdsr._core import __version__ as _core_version
from rdsr.contact import (
    Contact,
    ContactComparison,
    ContactEstimate,
    ContactEstimator,
    ContactTracker,
    compare_contact_models,
)
from rdsr.estimation import Estimator, Tracker
from rdsr.model import BASES, FRAMES, VARIANTS, Basis, Model, PointForce, TipCommand

__version__ = _core_version

__all__ = [
    "BASES",
    "FRAMES",
    "VARIANTS",
    "Basis",
    "Contact",
    "ContactComparison",
    "ContactEstimate",
    "ContactEstimator",
    "ContactTracker",
    "ConvergenceError",
    "Estimate",
    "Estimator",
    "Model",
    "PointForce",
    "RobotFileError",
    "Sensitivity",
    "StaticSolution",
    "TipCommand",
    "Tracker",
    "__version__",
    "compare_contact_models",
    "study",
]
