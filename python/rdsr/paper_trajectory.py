"""The paper's trajectory experiment with planned commands, both sets (docs/planning.md).

The paper (section VII-E, Figs. 11-13) moves the tip of its two-module arm along a
30-point line from (x, z) = (0.19, 0.11) m to (0.32, -0.11) m with a 300 gf weight
hanging from the tip, twice: with a "smooth" command set and with a set chosen for
high sensitivity along the weight, and reports a force RMSE of 1.5 N against
0.32 N. It chose its commands by hand; here :func:`rdsr.planning.plan_path` chooses
them inside the rod range of the paper's own configurations (rods 1-3 in
0.14-0.18 m, rods 4-6 in 0.26-0.35 m), one set minimising and one maximising the
projected eigenvalue along the weight, and :func:`rdsr.planning.evaluate_plan`
estimates the weight from noisy sensor readings at every point.

The paper never states the frame of its line: it is a parameter here (an offset
and a rotation about the global x axis, the hanging axis), printed with the results.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from rdsr.calibration import Calibration
from rdsr.model import Model, PointForce
from rdsr.planning import PAPER_ROD_BOUNDS, PathPlan, evaluate_plan, line_targets, plan_path

N_POINTS = 30
START_XZ = (0.19, 0.11)
END_XZ = (0.32, -0.11)
WEIGHT_KG = 0.3
NOISE_M = 0.2e-3
#: The paper's force RMSE of its two sets, N (section VII-E).
PAPER_RMSE = {"min": 1.5, "max": 0.32}
SET_NAMES = {
    "min": "smooth / low sensitivity (minimise lambda_e)",
    "max": "high sensitivity (maximise lambda_e)",
}


def run(
    *,
    variant: str = "exact",
    trials: int = 20,
    noise_m: float = NOISE_M,
    seed: int = 0,
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0),
    rotation_deg: float = 0.0,
    starts: int = 4,
    max_step: float = 0.01,
    max_opt_iterations: int = 30,
    sensor_ranges: bool = False,
    n_points: int = N_POINTS,
) -> dict[str, Any]:
    """Plans and evaluates both sets; returns ``{"sets": {"min": ..., "max": ...},
    "frame": ..., "settings": ..., "seconds": ...}``, each set a dict with ``plan``
    (:class:`rdsr.planning.PathPlan`), ``report`` (:func:`rdsr.planning.evaluate_plan`),
    ``summary`` (ranges and totals, plain floats) and ``sensors_out_of_range``
    (``{sensor name: [point indices]}`` against the paper calibration's valid ranges).

    ``sensor_ranges`` makes those ranges a constraint of the planner."""
    t0 = time.perf_counter()
    model = Model.paper()
    weight = WEIGHT_KG * np.asarray(model.gravity)  # N, along gravity (global +x)
    loads = [PointForce("tip", weight)]
    targets = line_targets(START_XZ, END_XZ, n_points, offset=offset, rotation_deg=rotation_deg)
    cal = Calibration.from_model(model, r0=100.0)
    ranges = cal.valid_length_ranges(margin=1e-7)
    sets: dict[str, Any] = {}
    for sense in ("min", "max"):
        plan = plan_path(
            model,
            targets,
            loads,
            bounds=PAPER_ROD_BOUNDS,
            objective=sense,
            direction=weight,
            variant=variant,
            starts=starts,
            max_step=max_step,
            max_opt_iterations=max_opt_iterations,
            sensor_limits=(ranges[:, 0], ranges[:, 1]) if sensor_ranges else None,
        )
        report = evaluate_plan(
            model, plan, loads, weight, noise_m=noise_m, trials=trials, seed=seed
        )
        out = cal.out_of_range_report(
            np.where(np.isnan(plan.sensor_lengths), 0.0, plan.sensor_lengths)
        )
        sets[sense] = {
            "plan": plan,
            "report": report,
            "summary": _summary(plan, report),
            "sensors_out_of_range": out,
        }
    return {
        "sets": sets,
        "frame": {"offset_m": list(offset), "rotation_deg": rotation_deg},
        "settings": {
            "variant": variant,
            "trials": trials,
            "noise_m": noise_m,
            "seed": seed,
            "starts": starts,
            "max_step_m": max_step,
            "sensor_ranges": sensor_ranges,
        },
        "targets": targets,
        "seconds": time.perf_counter() - t0,
    }


def _range(v: np.ndarray) -> list[float]:
    f = v[np.isfinite(v)]
    return [float(f.min()), float(f.max())] if f.size else [math.nan, math.nan]


def _summary(plan: PathPlan, report: dict[str, Any]) -> dict[str, Any]:
    return {
        "reached": int(plan.reached.sum()),
        "points": len(plan.reached),
        "force_rmse_N": report["force_rmse"],
        "force_spread_N": report["force_spread"],
        "percent_above_min": _range(plan.percent_above_min),
        "lambda_mm2_per_N2": [v * 1e6 for v in _range(plan.lam)],
        "dS_mm": [v * 1e3 for v in _range(np.asarray(report["dS"]))],
        "rod_min_m": np.nanmin(plan.commands, axis=0).tolist(),
        "rod_max_m": np.nanmax(plan.commands, axis=0).tolist(),
        "max_step_mm": plan.max_step * 1e3,
        "status": {s: plan.status.count(s) for s in sorted(set(plan.status))},
    }


def print_report(r: dict[str, Any], per_point: bool = True) -> None:
    """Prints both sets' tables and the comparison with the paper."""
    s = r["settings"]
    f = r["frame"]
    print("rdsr: the paper's trajectory experiment with planned commands (bundled paper robot)")
    print(
        f"  {len(r['targets'])} tip targets from (x, z) = {START_XZ} m to {END_XZ} m, line frame: "
        f"offset {f['offset_m']} m, rotation {f['rotation_deg']} deg about global x; "
        f"{WEIGHT_KG * 1e3:.0f} gf at the tip"
    )
    print(
        f"  rods bounded to 0.14-0.18 m (1-3) and 0.26-0.35 m (4-6); lambda_e variant "
        f"{s['variant']}; step between points <= {s['max_step_m'] * 1e3:.0f} mm; "
        f"{s['starts']} starts "
        f"at point 1; sensor ranges {'kept' if s['sensor_ranges'] else 'reported'}"
    )
    print(
        f"  estimator: {s['trials']} trials per point, uniform sensor noise "
        f"+-{s['noise_m'] * 1e3:.2f} mm"
    )
    for sense, data in r["sets"].items():
        sm = data["summary"]
        plan = data["plan"]
        rep = data["report"]
        print()
        print(f"  set {sense!r}: {SET_NAMES[sense]}")
        print(
            f"    reached {sm['reached']} of {sm['points']}; status {sm['status']}; "
            f"largest step {sm['max_step_mm']:.2f} mm"
        )
        print(
            f"    force RMSE {sm['force_rmse_N']:.3f} N (paper {PAPER_RMSE[sense]} N), spread "
            f"{sm['force_spread_N']:.3f} N"
        )
        pa, la, ds = sm["percent_above_min"], sm["lambda_mm2_per_N2"], sm["dS_mm"]
        print(
            f"    lambda_e {la[0]:.4f} .. {la[1]:.4f} mm^2/N^2, {pa[0]:.1f} .. {pa[1]:.1f} % above "
            f"lambda_1; dS of the weight {ds[0]:.3f} .. {ds[1]:.3f} mm"
        )
        lo = ", ".join(f"{v:.4f}" for v in sm["rod_min_m"])
        hi = ", ".join(f"{v:.4f}" for v in sm["rod_max_m"])
        print(f"    rods min [{lo}] m, max [{hi}] m")
        oor = data["sensors_out_of_range"]
        if oor:
            names = ", ".join(f"{k} at {len(v)} point(s)" for k, v in oor.items())
            print(f"    sensors outside their calibration range: {names}")
        else:
            print("    every sensor inside its calibration range at every point")
        for fl in plan.failures:
            print(
                f"    point {fl['index'] + 1} unreachable: {fl['reason']}; coordinates off "
                f"{', '.join(fl['coordinates'])}; active bounds {', '.join(fl['active_bounds'])}"
            )
        if per_point:
            print(
                "    pt   x mm   z mm  rods mm                                    err m    "
                "lam_e   %>l1   dS mm  C mm/N  RMSE N  spr N"
            )
            for i in range(len(plan.targets)):
                x, _, z = plan.targets[i] * 1e3
                rods = " ".join(f"{v * 1e3:5.1f}" for v in plan.commands[i])
                print(
                    f"    {i + 1:2d} {x:6.1f} {z:6.1f}  {rods}  {plan.error[i]:.1e} "
                    f"{plan.lam[i] * 1e6:7.4f} {plan.percent_above_min[i]:6.1f} "
                    f"{rep['dS'][i] * 1e3:6.3f} {plan.compliance[i] * 1e3:7.3f} "
                    f"{rep['rmse'][i]:6.3f} {rep['spread'][i]:6.3f}"
                )
    print(f"\n  finished in {r['seconds']:.1f} s")
