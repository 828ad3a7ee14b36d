"""Figures (rdsr.plots) judged by what they plot: the data arrays of the
matplotlib artists against the solution, the robot file and the sensitivity
they are meant to show (test_plots.py checks that the PNG files are drawings).
All drawn coordinates are in mm (``plots.MM`` = 1e3 per m).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import rdsr
from rdsr.paper import CONFIGURATIONS

plots = pytest.importorskip("rdsr.plots")
colors = pytest.importorskip("matplotlib.colors")

#: Rod angles of the bundled robot file (deg, rods 1..6) and radii (m).
ROD_ANGLES = (90.0, 210.0, 330.0, 150.0, 270.0, 30.0)
ROD_RADIUS, SENSOR_RADIUS = 0.016, 0.021


@pytest.fixture(scope="module")
def s1(paper: rdsr.Model) -> rdsr.StaticSolution:
    return paper.solve(paper.actuation_from_rod_lengths(CONFIGURATIONS["S1"]))


def lines_3d(ax: object, colour: str, lw: float) -> list[np.ndarray]:
    """(k, 3) data (m) of the 3-D lines of one colour and width."""
    want = colors.to_rgba(colour)
    out = []
    for line in ax.get_lines():  # type: ignore[attr-defined]
        if colors.to_rgba(line.get_color()) == want and line.get_linewidth() == lw:
            out.append(np.stack(line.get_data_3d(), axis=1) / plots.MM)
    return out


def test_shape_figure_plots_the_solution(paper: rdsr.Model, s1: rdsr.StaticSolution) -> None:
    fig = plots.shape_figure(paper, s1, at=("tip",), variant="exact", scale=20.0)
    ax = fig.axes[0]
    # Backbone: one black line, points p(X) at evenly spaced arc lengths.
    (backbone,) = lines_3d(ax, "black", 2.0)
    xs = np.linspace(0.0, paper.length, len(backbone))
    np.testing.assert_allclose(backbone, s1.positions(xs), rtol=0, atol=1e-12)
    np.testing.assert_allclose(backbone[-1], s1.tip_position, rtol=0, atol=1e-12)
    # Rods: p + R d with d = r [0, cos, sin] of the robot file's angle, over their spans.
    rods = lines_3d(ax, "0.45", 0.9) + lines_3d(ax, "0.25", 0.9)
    assert len(rods) == 6
    for i, path in enumerate(rods):
        a, b = paper.actuator_spans[i]
        x = np.linspace(a, b, len(path))
        g = s1.frames(x)
        th = math.radians(ROD_ANGLES[i])
        d = ROD_RADIUS * np.array([0.0, math.cos(th), math.sin(th)])
        np.testing.assert_allclose(path, g[:, :3, 3] + g[:, :3, :3] @ d, rtol=0, atol=1e-12)
    # Sensor pieces: 18 lines at the sensor radius over their spans (rod 1's sensor first).
    pieces = [
        np.stack(line.get_data_3d(), axis=1) / plots.MM
        for line in ax.get_lines()
        if line.get_linewidth() == 3.0
    ]
    assert len(pieces) == 18
    for i in (0, 17):
        a, b = paper.sensor_spans[i]
        x = np.linspace(a, b, len(pieces[i]))
        g = s1.frames(x)
        th = math.radians(ROD_ANGLES[i // 3])
        d = SENSOR_RADIUS * np.array([0.0, math.cos(th), math.sin(th)])
        np.testing.assert_allclose(pieces[i], g[:, :3, 3] + g[:, :3, :3] @ d, rtol=0, atol=1e-12)
    # Ellipsoid principal axes: segments c -+ scale sqrt(lambda_i) nu_i (global frame).
    s = paper.sensitivity(s1, "tip", "exact", "global")
    for i, colour in enumerate(plots.AXIS_COLOURS):
        (seg,) = lines_3d(ax, colour, 1.6)
        half = s.axes[:, i] * 20.0 * math.sqrt(s.eigenvalues[i])
        np.testing.assert_allclose(seg, [s.position - half, s.position + half], rtol=0, atol=1e-12)
    np.testing.assert_allclose(s.position, s1.tip_position, atol=1e-12)
    # One ellipsoid surface in the first ellipsoid colour (shading scales each
    # face's RGB, so compare the colour normalised by its largest channel).
    surfaces = [c for c in ax.collections if type(c).__name__ == "Poly3DCollection"]
    assert len(surfaces) == 1
    fc = surfaces[0].get_facecolor()[:, :3]
    hue = fc / fc.max(axis=1, keepdims=True)
    np.testing.assert_allclose(hue, np.tile(colors.to_rgb("tab:orange"), (len(fc), 1)), atol=0.02)


def test_sweep_figures_plot_the_sweeps(paper: rdsr.Model, s1: rdsr.StaticSolution) -> None:
    a, ds = rdsr.study.direction_sweep(paper, s1, "tip", None, 1.0, 12)
    fig = plots.direction_sweep_figure([("S1", a, ds)])
    (line,) = fig.axes[0].get_lines()
    theta, r = line.get_data()
    # Closed curve: the first point repeated after a full turn; dS in mm.
    np.testing.assert_allclose(theta, np.append(a, a[0] + 2.0 * math.pi), rtol=0, atol=1e-15)
    np.testing.assert_allclose(r, np.append(ds, ds[0]) * 1e3, rtol=1e-15)
    assert line.get_label() == "S1"
    m, dm = rdsr.study.magnitude_sweep(paper, s1, "tip", None, 1.0, 4)
    fig = plots.magnitude_sweep_figure([("S1", m, dm)], references=[("ref", 5e-4)])
    curve, ref = fig.axes[0].get_lines()
    x, y = curve.get_data()
    np.testing.assert_allclose(x, m, rtol=0, atol=0)
    np.testing.assert_allclose(y, dm * 1e3, rtol=1e-15)
    np.testing.assert_allclose(ref.get_ydata(), [0.5, 0.5])
    assert fig.axes[0].get_ylabel() == "dS [mm]"
