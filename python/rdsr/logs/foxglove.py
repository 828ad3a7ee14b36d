"""Estimates as Foxglove scenes: ``foxglove.SceneUpdate`` and ``foxglove.FrameTransforms``.

An MCAP estimate written with a :class:`FoxgloveScene` carries, beside the rdsr
channels, two JSON channels in Foxglove's well-known schemas, at the log time of each
estimated row, so that Foxglove's 3D panel shows the robot moving with its forces:

- ``/rdsr/scene`` (``foxglove.SceneUpdate``): one entity ``rdsr/robot`` in frame
  ``rdsr_base`` (the robot's global frame) with the backbone as a line strip, one line
  strip per sensor piece, and one arrow per force point (length ``force_scale`` m per
  N, from the point along the estimated force; red for status ``ok``, grey for
  ``misfit``, ``unobservable``, ``bound_active``) and the entity's metadata (status,
  ``t``, forces). A row without an estimate deletes the entity (no stale shape).
- ``/rdsr/transforms`` (``foxglove.FrameTransforms``): ``world`` -> ``rdsr_base``
  (identity) and ``rdsr_base`` -> ``rdsr_<point>`` (the force points' frames, e.g.
  ``rdsr_tip``) of the estimated shape.

The channels' schemas are the JSON schemas in ``foxglove_schemas/`` (generated from
Foxglove's official protobuf definitions by ``scripts/foxglove_jsonschema.py``; see
``foxglove_schemas/NOTICE.md``).
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from rdsr.model import Model
from rdsr.scene import point_arc_length, quaternion_of, quaternion_x_to, robot_shape

TOPIC_SCENE = "/rdsr/scene"
TOPIC_TRANSFORMS = "/rdsr/transforms"
FRAME_WORLD = "world"
FRAME_BASE = "rdsr_base"
ENTITY_ID = "rdsr/robot"
_SCHEMA_DIR = Path(__file__).with_name("foxglove_schemas")

_BACKBONE = {"r": 0.15, "g": 0.35, "b": 0.85, "a": 1.0}
_STRIP = {"r": 0.95, "g": 0.6, "b": 0.1, "a": 1.0}
_ARROW = {"r": 0.85, "g": 0.1, "b": 0.1, "a": 1.0}
_ARROW_NOT_OK = {"r": 0.55, "g": 0.55, "b": 0.55, "a": 1.0}  # status other than ok


def schema_bytes(name: str) -> bytes:
    """The JSON schema of ``foxglove.<name>`` (``SceneUpdate``, ``FrameTransforms``)."""
    return (_SCHEMA_DIR / f"{name}.json").read_bytes()


def _time(ns: int) -> dict[str, int]:
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def _vec(p: Any) -> dict[str, float]:
    """A point or vector, m, rounded to 1e-7 m (shorter JSON; far below model accuracy)."""
    return {"x": round(float(p[0]), 7), "y": round(float(p[1]), 7), "z": round(float(p[2]), 7)}


def _pose(position: Any, quat: Sequence[float]) -> dict[str, Any]:
    x, y, z, w = quat
    return {"position": _vec(position), "orientation": {"x": x, "y": y, "z": z, "w": w}}


_IDENTITY = (0.0, 0.0, 0.0, 1.0)


def _line(points: Any, thickness: float, color: dict[str, float]) -> dict[str, Any]:
    return {
        "type": 0,  # LINE_STRIP
        "pose": _pose((0.0, 0.0, 0.0), _IDENTITY),
        "thickness": thickness,
        "scale_invariant": False,
        "points": [_vec(p) for p in np.asarray(points).tolist()],
        "color": color,
        "colors": [],
        "indices": [],
    }


def _entity_lists() -> dict[str, list[Any]]:
    names = ("metadata", "arrows", "cubes", "spheres", "cylinders", "lines", "triangles")
    return {k: [] for k in (*names, "texts", "models")}


class FoxgloveScene:
    """Builds the Foxglove messages of estimated rows (see the module doc).

    Args:
        model: the robot.
        force_points: the estimate's force points: arc lengths in m or ``"tip"``.
        force_scale: arrow length per newton, m/N (default 0.02: 2 cm per N).
    """

    def __init__(
        self, model: Model, force_points: Sequence[float | str], force_scale: float = 0.02
    ) -> None:
        if not (math.isfinite(force_scale) and force_scale > 0.0):
            raise ValueError(f"force_scale: expected a number > 0 (m/N), got {force_scale!r}")
        self.model = model
        self.labels = [p if isinstance(p, str) else f"{float(p):g}" for p in force_points]
        self.arcs = [point_arc_length(p, model) for p in force_points]
        self.force_scale = float(force_scale)
        self.thickness = 0.01 * model.length

    #: ``(topic, schema name, JSON schema file name)`` of the channels written.
    channels = (
        (TOPIC_SCENE, "foxglove.SceneUpdate", "SceneUpdate"),
        (TOPIC_TRANSFORMS, "foxglove.FrameTransforms", "FrameTransforms"),
    )

    def messages(self, ns: int, estimate: Any | None, status: str) -> list[tuple[str, bytes]]:
        """``(topic, JSON payload)`` of one row at log time ``ns``; ``estimate`` may be None."""
        stamp = _time(ns)
        if estimate is None:
            deletion = {"timestamp": stamp, "type": 0, "id": ENTITY_ID}  # MATCHING_ID
            return [(TOPIC_SCENE, _dump({"deletions": [deletion], "entities": []}))]
        shape = robot_shape(self.model, estimate.solution, self.arcs, points_per_m=100.0)
        forces = np.asarray(estimate.forces, dtype=np.float64)
        ent = {
            "timestamp": stamp,
            "frame_id": FRAME_BASE,
            "id": ENTITY_ID,
            "lifetime": {"sec": 0, "nsec": 0},
            "frame_locked": False,
            **_entity_lists(),
        }
        ent["metadata"] = [
            {"key": "status", "value": status},
            *(
                {"key": f"force_{p}_N", "value": json.dumps([float(c) for c in f])}
                for p, f in zip(self.labels, forces)
            ),
        ]
        ent["lines"] = [_line(shape.backbone, self.thickness, _BACKBONE)]
        ent["lines"] += [_line(s, 0.4 * self.thickness, _STRIP) for s in shape.strips]
        for g, f in zip(shape.point_frames, forces):
            length = self.force_scale * float(np.linalg.norm(f))
            head = min(0.3 * length, 4.0 * self.thickness)
            ent["arrows"].append(
                {
                    "pose": _pose(g[:3, 3], quaternion_x_to(f)),
                    "shaft_length": length - head,
                    "shaft_diameter": 0.8 * self.thickness,
                    "head_length": head,
                    "head_diameter": 2.0 * self.thickness,
                    "color": _ARROW if status == "ok" else _ARROW_NOT_OK,
                }
            )
        transforms = [
            {
                "timestamp": stamp,
                "parent_frame_id": FRAME_WORLD,
                "child_frame_id": FRAME_BASE,
                "translation": _vec((0.0, 0.0, 0.0)),
                "rotation": dict(zip("xyzw", _IDENTITY)),
            }
        ]
        for p, g in zip(self.labels, shape.point_frames):
            transforms.append(
                {
                    "timestamp": stamp,
                    "parent_frame_id": FRAME_BASE,
                    "child_frame_id": f"rdsr_{p}",
                    "translation": _vec(g[:3, 3]),
                    "rotation": dict(zip("xyzw", quaternion_of(g[:3, :3]))),
                }
            )
        return [
            (TOPIC_SCENE, _dump({"deletions": [], "entities": [ent]})),
            (TOPIC_TRANSFORMS, _dump({"transforms": transforms})),
        ]


def _dump(obj: Any) -> bytes:
    return json.dumps(obj, allow_nan=False, separators=(",", ":")).encode()
