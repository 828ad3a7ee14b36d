"""Figures: the robot's 3-D shape with sensitivity ellipsoids, and dS sweep curves.

Everything is drawn with matplotlib's Agg renderer on :class:`matplotlib.figure.Figure`
objects (no ``pyplot``, no display, no global state) and saved as PNG with
:func:`save_png`. Requires matplotlib (the ``plot`` extra, ``pip install 'rdsr[plot]'``);
without it importing this module raises :class:`rdsr.plot_support.PlotsUnavailable`.

The shape figure (the paper's Figs. 4, 5 and 10) draws the backbone, every
actuator rod and every sensor piece at its offset ``p(X) + R(X) d(X)`` from the
backbone (frames of the solution, offsets of the robot file), thin rings at
the sensor radius, and at chosen body points the sensitivity ellipsoid of
docs/method.md section 6: semi-axes ``sqrt(lambda_i)`` (m/N, sensor-length change
per newton) along ``nu_i``, in the global frame, multiplied by a scale ``k``
(N) so that it is visible: a semi-axis of 1 mm/N is drawn ``k`` mm long. The
legend states ``k``. Lengths are drawn in mm.

>>> import rdsr, rdsr.plots
>>> model = rdsr.Model.paper()
>>> sol = model.solve(model.actuation_from_rod_lengths([0.15, 0.16, 0.16, 0.29, 0.32, 0.29]))
>>> fig = rdsr.plots.shape_figure(model, sol, at=("tip", 0.16), variant="exact")
>>> rdsr.plots.save_png(fig, "s1.png")  # doctest: +SKIP
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rdsr._atomic import atomic_write
from rdsr._core import Sensitivity, StaticSolution
from rdsr.model import ArcLength, Model, Variant
from rdsr.plot_support import PlotsUnavailable, plots_unavailable_message

try:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch
    from mpl_toolkits.mplot3d import Axes3D  # noqa: F401  (registers the 3-D projection)
except ImportError as _e:  # matplotlib is the optional ``plot`` extra
    raise PlotsUnavailable(plots_unavailable_message(_e)) from _e

#: Colours of the principal axes nu_1 (least sensitive), nu_2, nu_3 (most sensitive).
AXIS_COLOURS = ("tab:blue", "tab:green", "tab:red")
#: Colours of the ellipsoids at successive points.
ELLIPSOID_COLOURS = ("tab:orange", "tab:purple", "tab:cyan", "tab:olive", "tab:pink")

MM = 1e3  # drawn units per m


def new_figure(width: float = 7.0, height: float = 6.0, dpi: int = 110) -> Figure:
    """A figure (inches, dots per inch) bound to the Agg canvas."""
    fig = Figure(figsize=(width, height), dpi=dpi)
    FigureCanvasAgg(fig)
    return fig


def save_png(fig: Figure, path: str | os.PathLike[str]) -> Path:
    """Writes ``fig`` as a PNG file (parent directories created; atomically, a failed
    write leaves an existing file as it was); returns the path."""
    out = Path(path)
    if out.suffix.lower() != ".png":
        raise ValueError(f"path: expected a .png file name, got {os.fspath(path)!r}")
    out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_write(out, "wb") as f:
        fig.savefig(f, format="png")
    return out


# --------------------------------------------------------------- geometry ----


def _path(
    solution: StaticSolution, xs: NDArray[np.float64], offsets: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Global points ``p(X) + R(X) d(X)``, m, shape (k, 3)."""
    g = solution.frames(xs)
    return g[:, :3, 3] + np.einsum("kij,kj->ki", g[:, :3, :3], offsets)


def robot_paths(
    model: Model, solution: StaticSolution, points_per_m: float = 400.0
) -> dict[str, Any]:
    """The drawable geometry of ``solution`` (all m, global frame).

    Returns:
        ``backbone`` (k, 3); ``rods``: one (k, 3) path per actuator;
        ``sensors``: one (k, 3) path per sensor piece; ``rings``: (k, 3)
        circles at the sensor radius at stations along the soft links;
        ``links``: (name, kind, start, length) as :attr:`rdsr.Model.links`.
    """
    length = model.length
    xs = np.linspace(0.0, length, max(int(points_per_m * length), 20) + 1)
    out: dict[str, Any] = {"backbone": solution.positions(xs), "links": model.links}
    rods = []
    for i, (a, b) in enumerate(model.actuator_spans):
        x = np.linspace(a, b, max(int(points_per_m * (b - a)), 8) + 1)
        rods.append(_path(solution, x, model.actuator_offsets(i, x)))
    sensors = []
    radius = 0.0
    for i, (a, b) in enumerate(model.sensor_spans):
        x = np.linspace(a, b, max(int(points_per_m * (b - a)), 6) + 1)
        d = model.sensor_offsets(i, x)
        radius = max(radius, float(np.max(np.linalg.norm(d, axis=1))))
        sensors.append(_path(solution, x, d))
    if radius == 0.0 and len(model.actuator_spans):
        a, _ = model.actuator_spans[0]
        radius = float(np.linalg.norm(model.actuator_offsets(0, [a])[0]))
    rings = []
    if radius > 0.0:
        t = np.linspace(0.0, 2.0 * math.pi, 33)
        circle = np.stack([np.zeros_like(t), radius * np.cos(t), radius * np.sin(t)], axis=1)
        for _, kind, start, link_length in model.links:
            if kind != "soft":
                continue
            n = max(round(link_length / 0.02), 1)
            for x in np.linspace(start, start + link_length, n + 1):
                rings.append(_path(solution, np.full(len(t), x), circle))
    out["rods"], out["sensors"], out["rings"] = rods, sensors, rings
    return out


def ellipsoid_surface(
    sensitivity: Sensitivity, scale: float, resolution: int = 24
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """The ellipsoid ``{c + scale A diag(sqrt(lambda)) u : |u| = 1}`` of a
    sensitivity (global frame; ``A`` the axes, ``c`` the point), m; three
    (resolution, resolution) grids X, Y, Z for ``plot_surface``. ``scale`` in N."""
    s = sensitivity.in_frame("global")
    u = np.linspace(0.0, 2.0 * math.pi, resolution)
    v = np.linspace(0.0, math.pi, resolution)
    sphere = np.stack(
        [
            np.outer(np.cos(u), np.sin(v)),
            np.outer(np.sin(u), np.sin(v)),
            np.outer(np.ones_like(u), np.cos(v)),
        ]
    )
    m = s.axes * (scale * s.semi_axes)
    pts = np.einsum("ij,jkl->ikl", m, sphere) + s.position[:, None, None]
    return pts[0], pts[1], pts[2]


def nice_scale(sensitivities: Sequence[Sensitivity], target_length: float) -> float:
    """A round scale (1, 2 or 5 x 10^k, N) drawing the largest semi-axis
    ``sqrt(lambda_3)`` (m/N) of ``sensitivities`` at most ``target_length`` (m) long."""
    largest = max((float(s.semi_axes[2]) for s in sensitivities), default=0.0)
    if not largest > 0.0:
        return 1.0
    raw = target_length / largest
    k = math.floor(math.log10(raw))
    for m in (5.0, 2.0, 1.0):
        if m * 10.0**k <= raw:
            return m * 10.0**k
    return 10.0**k


def _scale_text(scale: float) -> str:
    return f"1 mm/N drawn as {scale:g} mm"


# ------------------------------------------------------------------ shape ----


def draw_robot(ax: Any, model: Model, solution: StaticSolution, *, label: bool = True) -> None:
    """Draws backbone, rods, sensor pieces and rings of ``solution`` on a 3-D axes (mm)."""
    geo = robot_paths(model, solution)
    for ring in geo["rings"]:
        ax.plot(*(ring.T * MM), color="0.82", lw=0.6, zorder=1)
    for i, rod in enumerate(geo["rods"]):
        ax.plot(*(rod.T * MM), color="0.45" if i < 3 else "0.25", lw=0.9, zorder=2)
    n_sensors = len(geo["sensors"])
    for i, piece in enumerate(geo["sensors"]):
        colour = _sensor_colour(i, n_sensors)
        ax.plot(*(piece.T * MM), color=colour, lw=3.0, solid_capstyle="butt", zorder=3)
    ax.plot(*(geo["backbone"].T * MM), color="black", lw=2.0, zorder=4)
    base = geo["backbone"][0] * MM
    ax.scatter([base[0]], [base[1]], [base[2]], color="black", marker="s", s=30)


def _sensor_colour(i: int, n: int) -> Any:
    from matplotlib import colormaps

    cmap = colormaps["viridis"]
    return cmap(0.1 + 0.8 * i / max(n - 1, 1))


def draw_ellipsoid(
    ax: Any,
    sensitivity: Sensitivity,
    scale: float,
    *,
    colour: str = ELLIPSOID_COLOURS[0],
    alpha: float = 0.45,
    axes: bool = True,
    tangent: bool = True,
) -> None:
    """Draws the ellipsoid of ``sensitivity`` (scaled by ``scale`` N, see
    :func:`ellipsoid_surface`) with its principal axes (nu_1 blue, nu_2
    green, nu_3 red) and the local backbone tangent (black arrow)."""
    x, y, z = ellipsoid_surface(sensitivity, scale)
    ax.plot_surface(x * MM, y * MM, z * MM, color=colour, alpha=alpha, linewidth=0, shade=True)
    s = sensitivity.in_frame("global")
    c = s.position
    if axes:
        for i in range(3):
            half = s.axes[:, i] * scale * s.semi_axes[i]
            seg = np.stack([c - half, c + half]) * MM
            ax.plot(*seg.T, color=AXIS_COLOURS[i], lw=1.6, zorder=5)
    if tangent:
        t = s.tangent * max(0.7 * scale * float(s.semi_axes[2]), 0.015) * MM
        ax.quiver(*(c * MM), *t, color="black", lw=1.2, arrow_length_ratio=0.15)


def _equal_axes(ax: Any, points: NDArray[np.float64]) -> None:
    lo, hi = points.min(axis=0), points.max(axis=0)
    centre, half = (lo + hi) / 2.0, max(float((hi - lo).max()) / 2.0, 1.0) * 1.05
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)
    ax.set_box_aspect((1.0, 1.0, 1.0))


def view_azimuth(backbones: Sequence[NDArray[np.float64]], slant_deg: float = 30.0) -> float:
    """The azimuth (deg, about the vertical x axis) that shows the plane of the
    largest lateral (y, z) excursion of the backbones (points in m) face on,
    turned by ``slant_deg`` for depth; ``slant_deg`` alone for a straight arm."""
    lateral = np.concatenate([b[:, 1:3] for b in backbones])
    if not len(lateral) or float(np.max(np.linalg.norm(lateral, axis=1))) < 1e-3:
        return slant_deg
    w, v = np.linalg.eigh(lateral.T @ lateral)
    y, z = v[:, int(np.argmax(w))]
    return (math.degrees(math.atan2(y, z)) + slant_deg) % 360.0


def _panel(
    ax: Any,
    model: Model,
    solution: StaticSolution,
    sensitivities: Sequence[Sensitivity],
    scale: float,
    title: str | None,
    azimuth: float = 30.0,
) -> list[Any]:
    """Draws one shape panel; returns the legend handles."""
    draw_robot(ax, model, solution)
    pts = [robot_paths(model, solution, 50.0)["backbone"] * MM]
    for k, s in enumerate(sensitivities):
        colour = ELLIPSOID_COLOURS[k % len(ELLIPSOID_COLOURS)]
        draw_ellipsoid(ax, s, scale, colour=colour)
        x, y, z = ellipsoid_surface(s, scale, 8)
        pts.append(np.stack([x.ravel(), y.ravel(), z.ravel()], axis=1) * MM)
    _equal_axes(ax, np.concatenate(pts))
    # The arm hangs along +x (gravity): x is drawn vertical, pointing down;
    # the view looks across the plane in which the arm bends most, at a slant.
    ax.invert_xaxis()
    ax.view_init(elev=15.0, azim=azimuth, vertical_axis="x")
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    ax.set_zlabel("z [mm]")
    ax.tick_params(labelsize=7)
    if title:
        ax.set_title(title, fontsize=10)
    handles: list[Any] = [
        Line2D([], [], color="black", lw=2.0, label="backbone"),
        Line2D([], [], color="0.35", lw=0.9, label="rods (at their offsets)"),
        Line2D([], [], color=_sensor_colour(0, 2), lw=3.0, label="sensor pieces"),
    ]
    for k, s in enumerate(sensitivities):
        colour = ELLIPSOID_COLOURS[k % len(ELLIPSOID_COLOURS)]
        handles.append(
            Patch(
                color=colour,
                alpha=0.5,
                label=f"ellipsoid at X = {s.at * MM:.0f} mm ({s.variant})",
            )
        )
    if sensitivities:
        handles += [
            Line2D([], [], color=AXIS_COLOURS[i], lw=1.6, label=f"$\\nu_{i + 1}$") for i in range(3)
        ]
        handles.append(Line2D([], [], color="black", lw=1.2, label="tangent $x_l$"))
    return handles


def shape_figure(
    model: Model,
    solution: StaticSolution,
    at: Sequence[ArcLength] = ("tip",),
    variant: Variant = "exact",
    *,
    scale: float | None = None,
    title: str | None = None,
) -> Figure:
    """The 3-D shape of ``solution`` with sensitivity ellipsoids of ``variant``
    at the points ``at`` (m or ``"tip"``; empty for none).

    ``scale`` (N): drawn semi-axis (m) = scale x sqrt(lambda_i) (m/N); ``None``
    picks a round value drawing the largest semi-axis at most 25 % of the
    backbone length. The legend states it.
    """
    return shapes_figure(model, [(title or "", solution)], at, variant, scale=scale, ncols=1)


def shapes_figure(
    model: Model,
    solutions: Sequence[tuple[str, StaticSolution]],
    at: Sequence[ArcLength] = ("tip",),
    variant: Variant = "exact",
    *,
    scale: float | None = None,
    ncols: int = 3,
    panel_size: float = 4.6,
    azimuth: float | str = "each",
) -> Figure:
    """Several shapes (``(title, solution)`` pairs) in panels with ellipsoids
    at ``at``, all drawn with one ``scale`` (N; ``None``: chosen as in
    :func:`shape_figure` over all panels) so they compare directly.

    ``azimuth`` (deg, about the vertical x axis): ``"each"`` turns every panel
    to face its own bending plane (:func:`view_azimuth`), ``"shared"`` uses
    one view for all panels (the plane of the largest excursion over all),
    a number fixes it.
    """
    if not solutions:
        raise ValueError("solutions: expected at least one (title, solution) pair")
    points = [at] if isinstance(at, (str, int, float)) else list(at)
    per_panel = [
        model.sensitivities(sol, points, variant, "global") if points else []
        for _, sol in solutions
    ]
    if scale is None:
        scale = nice_scale([s for ss in per_panel for s in ss], 0.25 * model.length)
    elif not (math.isfinite(scale) and scale > 0.0):
        raise ValueError(f"scale: expected a finite scale > 0 N, got {scale}")
    ncols = max(1, min(int(ncols), len(solutions)))
    nrows = math.ceil(len(solutions) / ncols)
    legend_height = 0.9
    fig = new_figure(max(panel_size * ncols, 6.5), panel_size * nrows + legend_height)
    handles: list[Any] = []
    xs = np.linspace(0.0, model.length, 41)
    backbones = [sol.positions(xs) for _, sol in solutions]
    if azimuth == "each":
        azimuths = [view_azimuth([b]) for b in backbones]
    elif azimuth == "shared":
        azimuths = [view_azimuth(backbones)] * len(backbones)
    elif isinstance(azimuth, (int, float)) and math.isfinite(azimuth):
        azimuths = [float(azimuth)] * len(backbones)
    else:
        raise ValueError(f"azimuth: expected 'each', 'shared' or an angle in deg, got {azimuth!r}")
    for k, ((title, sol), sens) in enumerate(zip(solutions, per_panel)):
        ax = fig.add_subplot(nrows, ncols, k + 1, projection="3d")
        h = _panel(ax, model, sol, sens, scale, title or None, azimuths[k])
        handles = handles or h
    scale_note = (
        f"ellipsoids: semi-axes $\\sqrt{{\\lambda_i}}$ (sensor-length change per N) along "
        f"$\\nu_i$, drawn x {scale:g} N ({_scale_text(scale)})"
        if any(per_panel)
        else None
    )
    fig.legend(
        handles=handles,
        loc="lower center",
        ncol=min(len(handles), 4),
        fontsize=7,
        title=scale_note,
        title_fontsize=8,
        frameon=False,
    )
    height = panel_size * nrows + legend_height
    fig.tight_layout(rect=(0.0, legend_height / height, 1.0, 1.0 - 0.15 / height))
    return fig


def plot_shape(
    model: Model,
    solution: StaticSolution,
    path: str | os.PathLike[str],
    at: Sequence[ArcLength] = ("tip",),
    variant: Variant = "exact",
    *,
    scale: float | None = None,
    title: str | None = None,
) -> Path:
    """:func:`shape_figure` written to the PNG file ``path``; returns the path."""
    return save_png(shape_figure(model, solution, at, variant, scale=scale, title=title), path)


# ----------------------------------------------------------------- sweeps ----


def direction_sweep_figure(
    curves: Sequence[tuple[str, NDArray[np.float64], NDArray[np.float64]]],
    *,
    title: str | None = None,
    zero_label: str = "$\\nu_1$",
    quarter_label: str = "$\\nu_3$",
) -> Figure:
    """dS (mm) against the force direction on a polar axes, one curve per
    ``(label, angles rad, dS m)`` (:func:`rdsr.study.direction_sweep`); the
    0 and 90 degree directions are labelled ``zero_label`` and ``quarter_label``."""
    fig = new_figure(6.0, 5.6)
    ax = fig.add_subplot(1, 1, 1, projection="polar")
    for label, angles, ds in curves:
        a = np.append(angles, angles[:1] + 2.0 * math.pi)
        d = np.append(ds, ds[:1]) * MM
        ax.plot(a, d, lw=1.8, marker="o", ms=2.5, label=label)
    ax.set_xticks(np.radians([0, 90, 180, 270]))
    ax.set_xticklabels([zero_label, quarter_label, "-" + zero_label, "-" + quarter_label])
    ax.set_rlabel_position(135)
    ax.set_ylabel("dS [mm]", labelpad=24)
    ax.legend(loc="lower left", bbox_to_anchor=(-0.12, -0.12), fontsize=8)
    if title:
        ax.set_title(title, fontsize=10)
    fig.tight_layout()
    return fig


def magnitude_sweep_figure(
    curves: Sequence[tuple[str, NDArray[np.float64], NDArray[np.float64]]],
    *,
    title: str | None = None,
    xlabel: str = "force [N]",
    references: Sequence[tuple[str, float]] = (),
) -> Figure:
    """dS (mm) against force magnitude (N), one curve per ``(label,
    magnitudes N, dS m)`` (:func:`rdsr.study.magnitude_sweep`);
    ``references`` adds dashed horizontal lines ``(label, dS m)``."""
    fig = new_figure(6.4, 4.4)
    ax = fig.add_subplot(1, 1, 1)
    for label, magnitudes, ds in curves:
        ax.plot(magnitudes, ds * MM, lw=1.8, marker="o", ms=3, label=label)
    for label, value in references:
        ax.axhline(value * MM, color="0.4", ls="--", lw=1.0)
        ax.annotate(
            label,
            (0.02, value * MM),
            xycoords=("axes fraction", "data"),
            fontsize=7,
            va="bottom",
            color="0.3",
        )
    ax.set_xlabel(xlabel)
    ax.set_ylabel("dS [mm]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    if title:
        ax.set_title(title, fontsize=10)
    fig.tight_layout()
    return fig


# --------------------------------------------------------- identification ----


def identification_residuals(result: Any, data: Any, path: str | os.PathLike[str]) -> Path:
    """Figure of an identification's residuals (:func:`rdsr.identify.identify`): tip
    error histograms before and after on the fit and test sets, the tip error after
    per load, and each sensor's mean error before and after; writes a PNG to ``path``.

    Args:
        result: the :class:`rdsr.identify.IdentificationResult`.
        data: the :class:`rdsr.identify.IdentificationData` it was fitted to (all samples).
    """
    fig = new_figure(11.0, 7.5)
    axes = fig.subplots(2, 2)
    sets = {"fit": result.fit_index, "test": result.test_index}
    preds = {}
    for name, idx in sets.items():
        if len(idx) == 0:
            continue
        sub = data.subset(idx)
        before = result.predict(sub, fitted=False)
        after = result.predict(sub, fitted=True)
        preds[name] = (sub, before, after)
    ax = axes[0, 0]
    edges = None
    for name, (sub, before, after) in preds.items():
        for when, pr, style in (("before", before, ":"), ("after", after, "-")):
            e = np.linalg.norm(pr["positions"][:, -1] - sub.positions[:, -1], axis=1) * 1e3
            e = e[np.isfinite(e)]
            if edges is None:
                edges = np.linspace(0.0, max(float(np.max(e)), 1.0) * 1.05, 40)
            ax.hist(e, bins=edges, histtype="step", linestyle=style, label=f"{name} {when}")
    ax.set_xlabel("tip error, mm")
    ax.set_ylabel("samples")
    ax.set_title("tip error (last measured point)")
    ax.legend(fontsize=8)
    ax = axes[0, 1]
    for name, (sub, _, after) in preds.items():
        e = np.linalg.norm(after["positions"][:, -1] - sub.positions[:, -1], axis=1) * 1e3
        jitter = (np.arange(len(e)) % 7 - 3) * 2.0
        ax.plot(sub.load_gf + jitter + (0 if name == "fit" else 10), e, ".", ms=3, label=name)
    ax.set_xlabel("load, gf")
    ax.set_ylabel("tip error after, mm")
    ax.set_title("tip error after the fit, per load")
    ax.legend(fontsize=8)
    ax = axes[1, 0]
    if "fit" in preds and preds["fit"][0].sensors is not None:
        sub, before, after = preds["fit"]
        ns = sub.sensors.shape[1]
        x = np.arange(ns)
        mb = np.nanmean(np.abs(before["sensors"] - sub.sensors), axis=0) * 1e3
        ma = np.nanmean(np.abs(after["sensors"] - sub.sensors), axis=0) * 1e3
        ax.bar(x - 0.2, mb, width=0.4, label="before")
        ax.bar(x + 0.2, ma, width=0.4, label="after")
        ax.set_xticks(x)
        ax.set_xticklabels(
            [n.split(".")[-1] for n in result._sensor_names], fontsize=7, rotation=90
        )
        ax.legend(fontsize=8)
    ax.set_ylabel("mean |sensor error|, mm")
    ax.set_title("sensor errors (fit set)")
    ax = axes[1, 1]
    if "fit" in preds:
        sub, _, after = preds["fit"]
        r = (after["positions"][:, -1] - sub.positions[:, -1]) * 1e3
        for c, lab in enumerate("xyz"):
            ax.hist(r[:, c][np.isfinite(r[:, c])], bins=40, histtype="step", label=lab)
    ax.set_xlabel("tip residual after, mm (measuring frame)")
    ax.set_title("tip residual components (fit set)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    return save_png(fig, path)
