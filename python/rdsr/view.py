"""An interactive 3-D view of an estimated log as one self-contained HTML page.

:func:`write_view` reads an MCAP estimate (``rdsr estimate --out OUT.mcap``: the input
rows and the ``/rdsr/estimate`` channel), re-solves the shape of each shown row with
its actuator values and estimated forces (the re-solved tip must match the estimate's
``tip_x, tip_y, tip_z`` within 1e-6 m, else the row is shown as not reproduced), and
writes a page with, per row: the backbone, the sensor strips, one arrow per force point
(``force_scale`` m per N) and the sensitivity ellipsoid at each force point
(docs/method.md section 6: semi-axes ``sqrt(lambda_i)`` m/N times ``ellipsoid_scale``
N, drawn as its three principal ellipses). A slider walks over the rows; drag to
rotate, wheel to zoom.

The page needs no network and no app: the drawing code is a small hand-written
canvas 2-D renderer (orthographic projection; template ``view_page.html`` beside this
module) inlined in the page with the data. It exposes what it drew:
``window.rdsrView.drawn`` (``{"backbone", "strips", "arrows", "ellipsoids"}`` counts of
the current row) and the same JSON in the canvas' ``data-drawn`` attribute;
``window.rdsrView.show(i)`` selects row ``i``.
"""

from __future__ import annotations

import html
import json
import math
import os
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np

from rdsr.batch import STATUSES
from rdsr.logs import read_all, read_mcap, read_mcap_estimates
from rdsr.model import Model, PointForce
from rdsr.scene import point_arc_length, robot_shape

#: Statuses whose rows have an estimate to draw.
DRAWN_STATUSES = ("ok", "misfit", "unobservable", "bound_active")
_TIP_TOLERANCE_M = 1e-6
#: The page template: ``@TITLE@`` and ``@DATA@`` (the JSON of :func:`view_data`).
_PAGE = Path(__file__).with_name("view_page.html")


def _round(a: Any, digits: int = 5) -> Any:
    return np.round(np.asarray(a, dtype=np.float64), digits).tolist()


def view_data(
    model: Model,
    estimated: str | os.PathLike[str],
    max_rows: int = 300,
    force_scale: float | None = None,
    ellipsoid_scale: float | None = None,
    variant: str = "exact",
) -> dict[str, Any]:
    """The page's data: rows (at most ``max_rows``, evenly spread) with their geometry.

    Args:
        model: the robot of the estimate.
        estimated: an MCAP estimate written by :func:`rdsr.batch.estimate_log`.
        max_rows: rows shown at most (evenly chosen over the log, first and last kept).
        force_scale: arrow length per newton, m/N (default: the largest force is drawn
            as long as a third of the robot).
        ellipsoid_scale: ellipsoid semi-axes ``sqrt(lambda)`` (m/N) times this (N)
            (default: the largest semi-axis a fifth of the robot's length).
        variant: sensitivity linearisation (``paper``, ``locked``, ``exact``).

    Raises:
        LogError: the file is not an MCAP estimate of this robot.
        ValueError: bad arguments (named).
    """
    if isinstance(max_rows, bool) or not isinstance(max_rows, int) or max_rows < 1:
        raise ValueError(f"max_rows: expected a positive integer, got {max_rows!r}")
    for name, v in (("force_scale", force_scale), ("ellipsoid_scale", ellipsoid_scale)):
        if v is not None and not (math.isfinite(v) and v > 0.0):
            raise ValueError(f"{name}: expected a number > 0, got {v!r}")
    if not os.fspath(estimated).lower().endswith(".mcap"):
        raise ValueError(
            f"{os.fspath(estimated)}: the view reads an MCAP estimate "
            "(rdsr estimate --out EST.mcap)"
        )
    est = read_mcap_estimates(estimated)
    if not est.fields or "status_code" not in est.fields:
        raise ValueError(f"{os.fspath(estimated)}: no /rdsr/estimate channel (not an estimate)")
    data = read_all(read_mcap(estimated, model))
    labels = [f[3:] for f in est.fields if f.startswith("fx_")]
    arcs = [point_arc_length(p, model) for p in labels]
    n = len(est.t)
    if len(data) != n or not np.array_equal(data.t, est.t):
        raise ValueError(
            f"{os.fspath(estimated)}: {len(data)} input rows and {n} estimate rows do not "
            "share their times (not one estimate per row)"
        )
    idx = np.unique(np.linspace(0, n - 1, min(n, max_rows)).round().astype(int)) if n else []
    ya_all = data.actuator_length_changes(model)
    rows: list[dict[str, Any]] = []
    start = None
    max_force = 0.0
    max_axis = 0.0
    for i in idx:
        code = int(est["status_code"][i])
        status = STATUSES[code] if 0 <= code < len(STATUSES) else f"code {code}"
        forces = np.array([[est[f"f{c}_{p}"][i] for c in "xyz"] for p in labels])
        row: dict[str, Any] = {"t": float(est.t[i]), "status": status, "row": int(i)}
        rows.append(row)
        if status not in DRAWN_STATUSES or not np.all(np.isfinite(forces)):
            continue
        loads = [PointForce(a, f) for a, f in zip(arcs, forces)]
        try:
            sol = model.solve(ya_all[i], loads, start=start)
        except Exception as e:  # a failed re-solve: the row is shown as not reproduced
            row["note"] = f"shape not reproduced: {type(e).__name__}: {e}"
            continue
        tip = np.array([est["tip_x"][i], est["tip_y"][i], est["tip_z"][i]])
        gap = float(np.linalg.norm(sol.tip_position - tip))
        if not gap <= _TIP_TOLERANCE_M:
            row["note"] = f"shape not reproduced: re-solved tip {gap:.3g} m from the estimate's"
            continue
        start = sol
        shape = robot_shape(model, sol, arcs, points_per_m=150.0)
        sens = model.sensitivities(sol, arcs, variant, "global")  # type: ignore[arg-type]
        row["backbone"] = _round(shape.backbone)
        row["strips"] = [_round(s) for s in shape.strips]
        row["arrows"] = [
            {"at": _round(g[:3, 3]), "force": _round(f, 6), "label": p}
            for g, f, p in zip(shape.point_frames, forces, labels)
        ]
        row["ellipsoids"] = [
            {"at": _round(s.position), "axes": np.asarray(s.axes * s.semi_axes).T.tolist()}
            for s in sens
        ]
        max_force = max(max_force, float(np.max(np.linalg.norm(forces, axis=1))))
        max_axis = max(max_axis, max(float(np.max(s.semi_axes)) for s in sens))
    if force_scale is None:
        force_scale = (model.length / 3.0) / max_force if max_force > 0.0 else 0.02
    if ellipsoid_scale is None:
        ellipsoid_scale = (model.length / 5.0) / max_axis if max_axis > 0.0 else 1.0
    for row in rows:
        for e in row.get("ellipsoids", []):
            e["axes"] = _round(np.asarray(e["axes"]) * ellipsoid_scale, 6)
    if n and est.t[0] >= 1e9:  # epoch times (a recorded log): show the date
        start_text = datetime.fromtimestamp(float(est.t[0]), timezone.utc).isoformat()
    else:
        start_text = None
    return {
        "robot": model.name,
        "file": os.path.basename(os.fspath(estimated)),
        "rows_in_log": n,
        "force_points": labels,
        "force_scale_m_per_N": force_scale,
        "ellipsoid_scale_N": ellipsoid_scale,
        "variant": variant,
        "start_utc": start_text,
        "length_m": model.length,
        "rows": rows,
    }


def write_view(
    model: Model,
    estimated: str | os.PathLike[str],
    out: str | os.PathLike[str],
    max_rows: int = 300,
    force_scale: float | None = None,
    ellipsoid_scale: float | None = None,
    variant: str = "exact",
    title: str | None = None,
) -> Path:
    """Writes the HTML view of an MCAP estimate (arguments as :func:`view_data`)."""
    out = Path(out)
    if out.suffix.lower() not in (".html", ".htm"):
        raise ValueError(f"out: expected a .html file name, got {os.fspath(out)!r}")
    data = view_data(model, estimated, max_rows, force_scale, ellipsoid_scale, variant)
    page = render_html(data, title or f"rdsr view: {data['file']}")
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.name}.tmp{os.getpid()}")
    try:
        tmp.write_text(page, encoding="utf-8")
        os.replace(tmp, out)
    finally:
        if tmp.exists():
            tmp.unlink()
    return out


def render_html(data: dict[str, Any], title: str) -> str:
    """The self-contained page of :func:`view_data`'s data."""
    payload = json.dumps(data, allow_nan=False, separators=(",", ":")).replace("</", "<\\/")
    page = _PAGE.read_text(encoding="utf-8")
    return page.replace("@TITLE@", html.escape(title)).replace("@DATA@", payload)
