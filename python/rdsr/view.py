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
canvas 2-D renderer (orthographic projection) inlined in the page with the data. It
exposes what it drew: ``window.rdsrView.drawn`` (``{"backbone", "strips", "arrows",
"ellipsoids"}`` counts of the current row) and the same JSON in the canvas'
``data-drawn`` attribute; ``window.rdsrView.show(i)`` selects row ``i``.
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
    return _PAGE.replace("@TITLE@", html.escape(title)).replace("@DATA@", payload)


_PAGE = r"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<title>@TITLE@</title>
<style>
body{font:14px system-ui,sans-serif;margin:0;background:#fafafa;color:#222}
header{padding:8px 12px;background:#fff;border-bottom:1px solid #ddd}
#controls{display:flex;gap:12px;align-items:center;padding:6px 12px}
#row{flex:1}
canvas{display:block;background:#fff;border-top:1px solid #eee;border-bottom:1px solid #eee;cursor:grab}
#info{padding:6px 12px;white-space:pre-wrap;font-family:ui-monospace,monospace;font-size:12px}
.key span{display:inline-block;width:18px;height:3px;vertical-align:middle;margin:0 4px 0 10px}
</style></head><body>
<header><b>@TITLE@</b> <span id="summary"></span>
<div class="key"><span style="background:#2659d9"></span>backbone<span style="background:#f29a1a"></span>sensor strips<span style="background:#d91a1a"></span>force (grey: status not ok)<span style="background:#8c3fbf"></span>sensitivity ellipsoid</div></header>
<div id="controls"><label for="row">row</label><input id="row" type="range" min="0" value="0" step="1"><span id="label"></span></div>
<canvas id="view" width="900" height="600" data-drawn="{}"></canvas>
<div id="info"></div>
<script>
"use strict";
(function () {
  const D = @DATA@;
  const canvas = document.getElementById("view");
  const ctx = canvas.getContext("2d");
  const slider = document.getElementById("row");
  const state = { yaw: -0.6, pitch: 0.45, zoom: 1.0, index: 0 };
  const view = { data: D, drawn: {}, index: 0, show: null };
  window.rdsrView = view;
  slider.max = String(Math.max(D.rows.length - 1, 0));
  document.getElementById("summary").textContent =
    D.robot + ", " + D.rows.length + " of " + D.rows_in_log + " rows shown" +
    (D.start_utc ? ", log starts " + D.start_utc : "") +
    "; arrows " + (D.force_scale_m_per_N * 1000).toPrecision(3) + " mm/N, ellipsoids sqrt(lambda) x " +
    D.ellipsoid_scale_N.toPrecision(3) + " N (" + D.variant + ")";
  // Bounding sphere of everything drawn in any row: a fixed camera over the slider.
  let c = [0, 0, 0], r = D.length_m, count = 0;
  for (const row of D.rows) for (const p of row.backbone || []) { c[0] += p[0]; c[1] += p[1]; c[2] += p[2]; count++; }
  if (count) c = c.map(v => v / count);
  function project(p) {
    const x = p[0] - c[0], y = p[1] - c[1], z = p[2] - c[2];
    const cy = Math.cos(state.yaw), sy = Math.sin(state.yaw), cp = Math.cos(state.pitch), sp = Math.sin(state.pitch);
    const x1 = cy * x - sy * y, y1 = sy * x + cy * y;           // about global z
    const up = cp * z - sp * y1, depth = sp * z + cp * y1;       // tilt
    const s = state.zoom * Math.min(canvas.width, canvas.height) / (2.4 * r);
    return [canvas.width / 2 + s * x1, canvas.height / 2 - s * up, depth];
  }
  function polyline(points, color, width) {
    if (points.length < 2) return false;
    ctx.strokeStyle = color; ctx.lineWidth = width; ctx.beginPath();
    points.forEach((p, k) => { const q = project(p); if (k) ctx.lineTo(q[0], q[1]); else ctx.moveTo(q[0], q[1]); });
    ctx.stroke();
    return true;
  }
  function add(a, b, s) { return [a[0] + s * b[0], a[1] + s * b[1], a[2] + s * b[2]]; }
  function arrow(at, force, color) {
    const tip = add(at, force, D.force_scale_m_per_N);
    if (!polyline([at, tip], color, 3)) return false;
    const a = project(at), b = project(tip), dx = b[0] - a[0], dy = b[1] - a[1], L = Math.hypot(dx, dy);
    if (L > 1) {
      const ux = dx / L, uy = dy / L, h = Math.min(12, 0.4 * L);
      ctx.fillStyle = color; ctx.beginPath(); ctx.moveTo(b[0], b[1]);
      ctx.lineTo(b[0] - h * ux + 0.5 * h * uy, b[1] - h * uy - 0.5 * h * ux);
      ctx.lineTo(b[0] - h * ux - 0.5 * h * uy, b[1] - h * uy + 0.5 * h * ux); ctx.fill();
    }
    return true;
  }
  function ellipsoid(e) {
    const A = e.axes;  // rows: scaled semi-axis vectors, m
    const rings = [[0, 1], [1, 2], [0, 2]];
    let ok = true;
    for (const [i, j] of rings) {
      const pts = [];
      for (let k = 0; k <= 48; k++) {
        const t = 2 * Math.PI * k / 48;
        pts.push(add(add(e.at, A[i], Math.cos(t)), A[j], Math.sin(t)));
      }
      ok = polyline(pts, "rgba(140,63,191,0.85)", 1.2) && ok;
    }
    return ok;
  }
  function axes() {
    const o = [c[0] - 0.6 * r, c[1] - 0.6 * r, c[2] - 0.6 * r], L = 0.15 * r;
    polyline([o, add(o, [1, 0, 0], L)], "#c33", 1); polyline([o, add(o, [0, 1, 0], L)], "#3a3", 1);
    polyline([o, add(o, [0, 0, 1], L)], "#33c", 1);
  }
  function draw() {
    const row = D.rows[state.index];
    ctx.clearRect(0, 0, canvas.width, canvas.height);
    axes();
    const drawn = { backbone: 0, strips: 0, arrows: 0, ellipsoids: 0 };
    if (row && row.backbone) {
      for (const s of row.strips) if (polyline(s, "#f29a1a", 1.5)) drawn.strips++;
      if (polyline(row.backbone, "#2659d9", 3)) drawn.backbone++;
      for (const e of row.ellipsoids) if (ellipsoid(e)) drawn.ellipsoids++;
      const color = row.status === "ok" ? "#d91a1a" : "#888";
      for (const a of row.arrows) if (arrow(a.at, a.force, color)) drawn.arrows++;
    }
    view.drawn = drawn; view.index = state.index;
    canvas.dataset.drawn = JSON.stringify(drawn);
    canvas.dataset.row = String(state.index);
    const t = row ? row.t : NaN;
    document.getElementById("label").textContent = row
      ? "row " + row.row + ", t = " + t.toFixed(3) + " s, status " + row.status : "no rows";
    let info = "";
    if (row && row.note) info += row.note + "\n";
    if (row && !row.backbone && !row.note) info += "no estimate to draw (status " + row.status + ")\n";
    for (const a of (row && row.arrows) || [])
      info += "force at " + a.label + ": [" + a.force.map(v => v.toFixed(3)).join(", ") + "] N\n";
    document.getElementById("info").textContent = info;
  }
  view.show = function (i) { state.index = Math.max(0, Math.min(D.rows.length - 1, i | 0)); slider.value = String(state.index); draw(); };
  slider.addEventListener("input", () => view.show(Number(slider.value)));
  let drag = null;
  canvas.addEventListener("mousedown", ev => { drag = [ev.clientX, ev.clientY, state.yaw, state.pitch]; });
  window.addEventListener("mouseup", () => { drag = null; });
  window.addEventListener("mousemove", ev => {
    if (!drag) return;
    state.yaw = drag[2] + 0.01 * (ev.clientX - drag[0]);
    state.pitch = Math.max(-1.5, Math.min(1.5, drag[3] + 0.01 * (ev.clientY - drag[1])));
    draw();
  });
  canvas.addEventListener("wheel", ev => { ev.preventDefault(); state.zoom *= Math.exp(-0.001 * ev.deltaY); draw(); }, { passive: false });
  view.show(0);
})();
</script></body></html>
"""
