"""The drawable 3-D scene of a solution: backbone, sensor strips, force points and arrows.

Shared by the Foxglove messages of MCAP estimates (:mod:`rdsr.logs.foxglove`) and the
HTML view (:mod:`rdsr.view`). Everything in m, N and the robot's global frame.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rdsr._core import StaticSolution
from rdsr.model import Model


def point_arc_length(label: float | str, model: Model) -> float:
    """Arc length, m, of a force point given as ``"tip"``, a number or its label text."""
    if isinstance(label, str):
        return model.length if label == "tip" else float(label)
    return float(label)


@dataclass(frozen=True, eq=False)
class RobotShape:
    """The drawable geometry of one solution.

    Attributes:
        backbone: backbone points, m, shape (k, 3).
        strips: one path per sensor piece (``p(X) + R(X) d(X)``), m, each (k_i, 3).
        point_frames: poses of the force points, shape (n_points, 4, 4) (rotation and
            position, m).
    """

    backbone: NDArray[np.float64]
    strips: list[NDArray[np.float64]]
    point_frames: NDArray[np.float64]


def robot_shape(
    model: Model,
    solution: StaticSolution,
    force_points: Sequence[float],
    points_per_m: float = 200.0,
) -> RobotShape:
    """The :class:`RobotShape` of ``solution`` with frames at ``force_points`` (m)."""
    xs = np.linspace(0.0, model.length, max(int(points_per_m * model.length), 20) + 1)
    # One frames() call for every station of every strip and the force points.
    xs_strips = [
        np.linspace(a, b, max(int(points_per_m * (b - a)), 4) + 1) for a, b in model.sensor_spans
    ]
    at = np.asarray(force_points, dtype=np.float64).reshape(-1)
    g = solution.frames(np.concatenate([*xs_strips, at]))
    strips, k = [], 0
    for i, x in enumerate(xs_strips):
        gi = g[k : k + len(x)]
        k += len(x)
        d = model.sensor_offsets(i, x)
        strips.append(gi[:, :3, 3] + np.einsum("kij,kj->ki", gi[:, :3, :3], d))
    return RobotShape(solution.positions(xs), strips, g[k:])


def quaternion_of(rotation: ArrayLike) -> tuple[float, float, float, float]:
    """Unit quaternion ``(x, y, z, w)`` of a rotation matrix (3, 3)."""
    r = np.asarray(rotation, dtype=np.float64)
    tr = r[0, 0] + r[1, 1] + r[2, 2]
    if tr > 0.0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q = ((r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s, s / 4)
    elif r[0, 0] > r[1, 1] and r[0, 0] > r[2, 2]:
        s = 2.0 * math.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2])
        q = (s / 4, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s, (r[2, 1] - r[1, 2]) / s)
    elif r[1, 1] > r[2, 2]:
        s = 2.0 * math.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2])
        q = ((r[0, 1] + r[1, 0]) / s, s / 4, (r[1, 2] + r[2, 1]) / s, (r[0, 2] - r[2, 0]) / s)
    else:
        s = 2.0 * math.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1])
        q = ((r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, s / 4, (r[1, 0] - r[0, 1]) / s)
    n = math.sqrt(sum(c * c for c in q))
    x, y, z, w = (float(c) / n for c in q)
    return (x, y, z, w) if w >= 0.0 else (-x, -y, -z, -w)


def quaternion_x_to(direction: ArrayLike) -> tuple[float, float, float, float]:
    """Unit quaternion ``(x, y, z, w)`` turning the +x axis onto ``direction`` (3,).

    A zero direction gives the identity.
    """
    v = np.asarray(direction, dtype=np.float64)
    n = float(np.linalg.norm(v))
    if n == 0.0 or not math.isfinite(n):
        return (0.0, 0.0, 0.0, 1.0)
    v = v / n
    # Half-way quaternion between e_x and v: (e_x x v, 1 + e_x . v), normalised.
    w = 1.0 + float(v[0])
    if w < 1e-12:  # v = -e_x: half a turn about z
        return (0.0, 0.0, 1.0, 0.0)
    q = np.array([0.0, -float(v[2]), float(v[1]), w])
    q /= np.linalg.norm(q)
    return (float(q[0]), float(q[1]), float(q[2]), float(q[3]))
