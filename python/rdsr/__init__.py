"""rdsr: shape and 3-D force estimation for rod-driven continuum robots.

A geometric variable-strain (GVS) Cosserat-rod model of soft continuum robots,
computed by the Rust engine gvs-core (``rdsr._core``). SI units throughout:
m, N, N m, m/s^2, s; positions and forces are in the global (base) frame unless
a name says otherwise.

>>> import rdsr
>>> model = rdsr.Model.paper()
>>> lengths = [0.15, 0.16, 0.16, 0.29, 0.32, 0.29]          # rod readings, m
>>> sol = model.solve(model.actuation_from_rod_lengths(lengths),
...                   loads=[rdsr.PointForce("tip", [0.0, 0.0, -1.0])])
>>> sol.tip_position()                                        # m, global  # doctest: +SKIP
"""

from __future__ import annotations

from rdsr._core import ConvergenceError, RobotFileError, StaticSolution
from rdsr._core import __version__ as _core_version
from rdsr.model import Model, PointForce

__version__ = _core_version

__all__ = [
    "ConvergenceError",
    "Model",
    "PointForce",
    "RobotFileError",
    "StaticSolution",
    "__version__",
]
