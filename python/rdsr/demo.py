"""The main job: the paper's trajectory experiment, simulated end to end.

On the bundled paper robot (docs/method.md section 7): the tip follows the line from
(x, z) = (0.19, 0.11) m to (0.32, -0.11) m in 30 points with a 300 gf weight
hanging from it; rod commands for each point come from inverse statics (warm
started along the path, so they are smooth); a forward solve per point gives the
true shape and sensor length changes; the paper's calibration table turns them
into sensor resistances (R0 = 100 ohm assumed: the paper does not publish R0)
with uniform sensor noise of +-0.2 mm; everything is written as an MCAP log,
read back, and estimated row by row (``rdsr.batch.estimate_log``). It prints the
force RMSE against the truth, the sensitivity along the weight's direction and
dS of the weight per point, and writes plots (with matplotlib, the ``plot``
extra; without it the rest runs and ``plots_skipped`` says how to get them).
"""

from __future__ import annotations

import contextlib
import os
import sys
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np

from rdsr.batch import estimate_log
from rdsr.calibration import Calibration
from rdsr.logs import LogData, LogSchema, read_mcap_estimates, write_mcap
from rdsr.model import Model, PointForce
from rdsr.plot_support import PlotsUnavailable, load_plots

#: Demo settings (docs/method.md section 7, trajectory experiment).
N_POINTS = 30
START_XZ = (0.19, 0.11)
END_XZ = (0.32, -0.11)
WEIGHT_KG = 0.3
NOISE_M = 0.2e-3
R0_OHM = 100.0
#: The files :func:`run` writes into its folder (replacing them); the PNGs with plots.
OUTPUT_FILES = ("trajectory_log.mcap", "trajectory_estimates.mcap")
PLOT_FILES = ("shape_first_point.png", "shape_last_point.png", "trajectory_forces.png")


def run(
    out_dir: str | os.PathLike[str] = "out/demo",
    seed: int = 0,
    plots: bool = True,
    noise_m: float = NOISE_M,
    progress: Callable[[int], None] | None = None,
) -> dict[str, Any]:
    """Runs the demo, writes its files into ``out_dir`` and returns its figures.

    ``progress(1)`` is called after each of the ``N_POINTS`` trajectory points.

    Returns a dict with ``force_rmse`` (N), ``rows``, ``failures``,
    ``lambda_weight`` (m^2/N^2, per point), ``lambda_tangent`` (m^2/N^2),
    ``dS`` (m, per point), ``files``, ``plots_skipped`` (``None``, or the one-line
    message saying why no plot was written: matplotlib missing) and ``seconds``.
    """
    t0 = time.perf_counter()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    model = Model.paper()
    g = np.asarray(model.gravity)
    weight = WEIGHT_KG * g  # N, along gravity (global +x: the arm hangs)
    loads = [PointForce("tip", weight)]
    cal = Calibration.from_model(model, r0=R0_OHM)
    rng = np.random.default_rng(seed)

    s = np.linspace(0.0, 1.0, N_POINTS)
    targets = np.stack(
        [
            START_XZ[0] + s * (END_XZ[0] - START_XZ[0]),
            0 * s,
            START_XZ[1] + s * (END_XZ[1] - START_XZ[1]),
        ],
        axis=1,
    )
    rods = np.empty((N_POINTS, len(model.actuator_names)))
    resistances = np.empty((N_POINTS, len(model.sensor_names)))
    truth = np.empty((N_POINTS, 1, 3))
    lam_w = np.empty(N_POINTS)
    lam_t = np.empty(N_POINTS)
    ds = np.empty(N_POINTS)
    solutions = []
    command = None
    sol = None
    weight_dir = weight / np.linalg.norm(weight)
    for i, target in enumerate(targets):
        command = model.rod_commands_for_tip(target, loads=loads, start=command)
        sol = model.solve(command.actuation, loads=loads, start=sol)
        solutions.append(sol)
        noisy = sol.sensor_lengths + rng.uniform(-noise_m, noise_m, size=sol.sensor_lengths.shape)
        resistances[i] = _resistances(cal, noisy)
        rods[i] = model.actuator_nominal_lengths + command.actuation
        truth[i, 0] = weight
        sens = model.sensitivity(sol, at="tip", variant="exact", frame="global")
        lam_w[i] = sens.along(weight_dir)
        lam_t[i] = sens.lambda_tangent
        ds[i] = model.strain_sensitivity(command.actuation, weight, at="tip")
        if progress is not None:
            progress(1)

    schema = LogSchema.from_robot(model, "absolute", "resistance", force_points=("tip",))
    log = out / "trajectory_log.mcap"
    write_mcap(log, LogData(schema, np.arange(N_POINTS) * 0.1, rods, resistances, truth))
    est_path = out / "trajectory_estimates.mcap"
    sigma = max(noise_m, 1e-6) / np.sqrt(3.0)  # uniform noise in [-d, d] has sigma d / sqrt(3)
    summary = estimate_log(model, log, est_path, calibration=cal, sensor_sigma=sigma)
    est = read_mcap_estimates(est_path)
    files = [log, est_path]
    plots_skipped = None
    if plots:
        try:
            files += _plots(model, solutions, targets, truth, est, lam_w, ds, out)
        except PlotsUnavailable as e:
            plots_skipped = str(e)
    missing = np.isnan(resistances)
    return {
        "out_of_range": int(np.sum(missing)),
        "out_of_range_by_sensor": {
            name: np.flatnonzero(missing[:, j]).tolist()
            for j, name in enumerate(model.sensor_names)
            if np.any(missing[:, j])
        },
        "force_rmse": summary.force_rmse,
        "rows": summary.rows,
        "failures": summary.failures,
        "lambda_weight": lam_w,
        "lambda_tangent": lam_t,
        "dS": ds,
        "targets": targets,
        "estimates": est,
        "files": files,
        "plots_skipped": plots_skipped,
        "seconds": time.perf_counter() - t0,
    }


def _resistances(cal: Calibration, length_changes: np.ndarray) -> np.ndarray:
    """Resistances (ohm) per sensor; NaN (a missing reading) where the calibration's
    quadratic cannot produce the length change (the sensor is out of its range)."""
    out = np.full(len(length_changes), np.nan)
    for j, sensor in enumerate(cal):
        with contextlib.suppress(ValueError):  # out of range: the reading stays missing
            out[j] = Calibration([sensor]).inverse(length_changes[j : j + 1])[0]
    return out


def _plots(
    model: Model,
    solutions: list[Any],
    targets: np.ndarray,
    truth: np.ndarray,
    est: Any,
    lam_w: np.ndarray,
    ds: np.ndarray,
    out: Path,
) -> list[Path]:
    plots = load_plots()
    files = [
        plots.plot_shape(
            model, solutions[0], out / "shape_first_point.png", at=("tip",), title="point 1 of 30"
        ),
        plots.plot_shape(
            model, solutions[-1], out / "shape_last_point.png", at=("tip",), title="point 30 of 30"
        ),
    ]
    fig = plots.new_figure(8.0, 6.0)
    ax1 = fig.add_subplot(2, 1, 1)
    k = np.arange(1, len(targets) + 1)
    for c, axis in enumerate("xyz"):
        ax1.plot(k, est[f"f{axis}_tip"], "o-", ms=3, label=f"estimated f{axis}")
        ax1.plot(k, truth[:, 0, c], "k--", lw=0.8)
    ax1.set_ylabel("tip force, N (global)")
    ax1.set_title("300 gf weight along the trajectory (dashed: truth)")
    ax1.legend(fontsize=7, ncol=3)
    ax2 = fig.add_subplot(2, 1, 2)
    ax2.plot(k, lam_w * 1e6, "s-", ms=3, label="lambda along the weight, mm^2/N^2")
    ax2.plot(k, ds * 1e3, "^-", ms=3, label="dS of the weight, mm")
    ax2.set_xlabel("trajectory point")
    ax2.legend(fontsize=7)
    files.append(plots.save_png(fig, out / "trajectory_forces.png"))
    return files


def main(out_dir: str = "out/demo", progress: bool = False, paper_trajectory: bool = True) -> int:
    """Runs :func:`run` and prints its report (a progress bar on a terminal with
    ``progress``), then, with ``paper_trajectory``, the paper's experiment with
    planned commands, both sets (:mod:`rdsr.paper_trajectory`, 5 noisy trials per
    point; ``rdsr plan --paper-trajectory`` runs it alone with its options and files);
    returns the exit code: 0 when every row was estimated and every target reached
    (also when the plots were skipped for want of matplotlib: one line on stderr says
    so and how to get them), 1 otherwise."""
    from rdsr._progress import bar

    with bar(N_POINTS, "demo trajectory", "point", enabled=progress) as b:
        r = run(out_dir, progress=b.update)
    print("rdsr demo: the paper's trajectory experiment (simulated), bundled paper robot")
    print(
        f"  {N_POINTS} tip targets from (x, z) = {START_XZ} m to {END_XZ} m, "
        f"{WEIGHT_KG * 1e3:.0f} gf at the tip, sensor noise uniform +-{NOISE_M * 1e3:.1f} mm, "
        f"R0 = {R0_OHM:.0f} ohm (assumed)"
    )
    print(
        f"  rows {r['rows']}, failures {r['failures']}, sensor readings outside their "
        f"calibration range (left out of the estimate): {r['out_of_range']} of "
        f"{r['rows'] * 18}"
    )
    by_sensor = r["out_of_range_by_sensor"]
    if by_sensor:
        names = ", ".join(f"{k} at {len(v)} point(s)" for k, v in by_sensor.items())
        print(f"  out of range by sensor: {names}")
    rmse = r["force_rmse"]
    print(f"  force RMSE against the truth: {rmse:.3f} N" if rmse is not None else "  no RMSE")
    lw, ds = r["lambda_weight"] * 1e6, r["dS"] * 1e3
    print(
        f"  sensitivity along the weight (exact variant): {lw.min():.3f} .. {lw.max():.3f} "
        f"mm^2/N^2; dS of the weight {ds.min():.2f} .. {ds.max():.2f} mm"
    )
    print("  point  target x, z (mm)   est. force (N)            lambda_w (mm^2/N^2)  dS (mm)")
    est = r["estimates"]
    for i in range(0, N_POINTS, 5):
        x, _, z = r["targets"][i] * 1e3
        f = [est[f"f{a}_tip"][i] for a in "xyz"]
        print(
            f"  {i + 1:5d}  {x:7.1f} {z:7.1f}   {f[0]:6.3f} {f[1]:6.3f} {f[2]:6.3f}"
            f"       {lw[i]:8.4f}        {ds[i]:6.2f}"
        )
    print(f"  wrote: {', '.join(str(p) for p in r['files'])}")
    if r["plots_skipped"]:
        print(f"rdsr demo: no plots written: {r['plots_skipped']}", file=sys.stderr)
    print(f"  finished in {r['seconds']:.1f} s")
    code = 0 if r["failures"] == 0 else 1
    if paper_trajectory:
        from rdsr import paper_trajectory as pt

        print()
        # A lighter run than `rdsr plan --paper-trajectory` (its defaults: 20 trials,
        # 4 starts, 30 optimisation iterations per point), to keep the demo short.
        p = pt.run(trials=5, sensor_ranges=True, starts=2, max_opt_iterations=15)
        pt.print_report(p, per_point=False)
        if not all(bool(np.all(d["plan"].reached)) for d in p["sets"].values()):
            code = 1
    return code
