"""The ``rdsr`` command.

    rdsr demo [--out DIR]
    rdsr configurations
    rdsr estimate --robot FILE --log IN.csv|IN.mcap --out OUT.csv|OUT.mcap [--calibration FILE]
                  [--force-points tip,0.16] [--sensor-sigma M] [--actuator-sigma M]
                  [--prior-sigma N] [--force-model free|orthogonal] [--chunk-rows N] [--quiet]
    rdsr calibrate --data CAL.csv --out TABLE.toml [--robot FILE] [--kind strain|length]
                   [--r0 OHM]
    rdsr simulate --robot FILE --rod-lengths a,b,c,... [--tip-force fx,fy,fz] [--json]
    rdsr noise-study [--trials N] [--seed S] [--json]
    rdsr sensitivity (--config NAME | --rod-lengths a,b,...) [--at X,...] [--variant V]
                     [--frame F] [--tip-force fx,fy,fz] [--robot FILE] [--json]
    rdsr plot (--config NAME | --rod-lengths a,b,...) --output FILE.png [--at X,...]
              [--variant V] [--scale K] [--tip-force fx,fy,fz] [--robot FILE]
    rdsr reproduce [--output-dir DIR] [--no-figures]

Exit status: 0 on success, 1 when a solve did not converge or gave a non-finite
result (NaN/infinity is never printed, as JSON or text), 2 on bad input
(arguments or robot file).

Figures need matplotlib (``pip install 'rdsr[plot]'``). Without it ``rdsr demo``
and ``rdsr reproduce`` do everything else, print one line on stderr saying how to
get the plots and exit as they would otherwise (0 on success); ``rdsr plot``, whose
only output is the figure, solves the configuration, prints that line and exits 1.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Sequence

import numpy as np

from rdsr import (
    FRAMES,
    VARIANTS,
    ConvergenceError,
    Model,
    PointForce,
    RobotFileError,
    StaticSolution,
    study,
)
from rdsr.model import ArcLength
from rdsr.paper import CONFIGURATIONS

EXIT_OK, EXIT_NOT_CONVERGED, EXIT_BAD_INPUT = 0, 1, 2


def _floats(text: str) -> list[float]:
    try:
        return [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected comma-separated numbers, got {text!r}"
        ) from None


def _demo(args: argparse.Namespace) -> int:
    model = Model.paper()
    g = model.gravity
    print(
        f"{model.name}: {model.n_dof} DOF, {model.n_actuators} rods, "
        f"{len(model.sensor_names)} sensor pieces, backbone {model.length * 1e3:.1f} mm, "
        f"gravity ({g[0]:g}, {g[1]:g}, {g[2]:g}) m/s^2"
    )
    print("Configurations S1..S7 (docs/method.md section 7), no external load.")
    rods = " ".join(f"{'u' + str(k + 1):>7}" for k in range(model.n_actuators))
    header = f"{'':4} {'tip x':>8} {'tip y':>8} {'tip z':>8} |{rods} | {'iter':>4} {'time':>9}"
    newtons = " ".join(f"{'[N]':>7}" for _ in range(model.n_actuators))
    units = f"{'':4} {'[mm]':>8} {'[mm]':>8} {'[mm]':>8} |{newtons} | {'':4} {'[ms]':>9}"
    print(header)
    print(units)
    failed = 0
    for name, lengths in CONFIGURATIONS.items():
        actuation = model.actuation_from_rod_lengths(lengths)
        try:
            sol = model.solve(actuation)
        except ConvergenceError as e:
            failed += 1
            print(f"{name:4} FAILED: {e}")
            continue
        tip = sol.tip_position * 1e3
        forces = " ".join(f"{u:7.3f}" for u in sol.u)
        print(
            f"{name:4} {tip[0]:8.2f} {tip[1]:8.2f} {tip[2]:8.2f} |{forces} | "
            f"{sol.iterations:4d} {sol.solve_time_s * 1e3:9.2f}"
        )
    print("Rod forces are tension positive (a pushing rod is negative).")
    if failed:
        print(
            f"{failed} of {len(CONFIGURATIONS)} configurations failed to converge", file=sys.stderr
        )
        return EXIT_NOT_CONVERGED
    return EXIT_OK


def _demo_all(args: argparse.Namespace) -> int:
    """The main job: the configurations table, then the simulated trajectory experiment."""
    code = _demo(args)
    print()
    from rdsr import demo

    return max(code, demo.main(args.out))


def _model_from(path: str | None) -> Model:
    return Model.paper() if path is None else Model.from_toml(path)


def _estimate(args: argparse.Namespace) -> int:
    from rdsr.batch import estimate_log, print_progress
    from rdsr.calibration import Calibration

    model = _model_from(args.robot)
    if args.calibration:
        cal = Calibration.from_toml(args.calibration, robot=model)
    else:
        cal = Calibration.from_model(args.robot or model, r0=args.r0)
    points: list[ArcLength] = list(args.force_points)
    summary = estimate_log(
        model,
        args.log,
        args.out,
        calibration=cal,
        force_points=points,
        sensor_sigma=args.sensor_sigma,
        actuator_sigma=args.actuator_sigma,
        force_prior_sigma=args.prior_sigma,
        force_model=args.force_model,
        chunk_rows=args.chunk_rows,
        progress=None if args.quiet else print_progress(),
    )
    if not args.quiet:
        sys.stderr.write("\n")
    print(f"rdsr estimate: {args.log} -> {args.out}")
    print(f"  {summary}")
    return EXIT_OK if summary.failures == 0 else EXIT_NOT_CONVERGED


def _calibrate(args: argparse.Namespace) -> int:
    import csv
    import warnings

    from rdsr.calibration import Calibration, fit_sensor, robot_sensor_rest_lengths

    rest = robot_sensor_rest_lengths(args.robot or Model.paper())
    samples: dict[str, tuple[list[float], list[float]]] = {}
    with open(args.data, newline="") as f:
        reader = csv.DictReader(f)
        value_col = "strain" if args.kind == "strain" else "length"
        need = {"sensor", "resistance", value_col}
        found = set(reader.fieldnames or [])
        if not need <= found:
            raise ValueError(f"{args.data}: expected columns {sorted(need)}, found {sorted(found)}")
        for line, row in enumerate(reader, start=2):
            try:
                r, v = float(row["resistance"]), float(row[value_col])
            except ValueError:
                raise ValueError(
                    f"{args.data}: line {line}: resistance {row['resistance']!r} or "
                    f"{value_col} {row[value_col]!r} is not a number"
                ) from None
            samples.setdefault(row["sensor"], ([], []))
            samples[row["sensor"]][0].append(r)
            samples[row["sensor"]][1].append(v)
    unknown = sorted(set(samples) - set(rest))
    if unknown:
        raise ValueError(f"{args.data}: sensors {unknown} are not sensors of the robot")
    fits = []
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        for name, (r, v) in samples.items():
            fits.append(fit_sensor(name, r, v, r0=args.r0, kind=args.kind, rest_length=rest[name]))
    table = Calibration([f.calibration for f in fits])
    table.to_toml(args.out)
    print(f"rdsr calibrate: {len(fits)} sensors from {args.data} -> {args.out}")
    print("  sensor          a           b           c      R0 (ohm)    R^2   monotonic")
    for fit in fits:
        c = fit.calibration
        print(
            f"  {c.name:8} {c.a:10.4f} {c.b:10.4f} {c.c:10.5f} {c.r0:10.3f} "
            f"{fit.r_squared:7.4f}   {'yes' if fit.monotonic else 'NO'}"
        )
    for w in caught:
        print(f"  warning: {w.message}", file=sys.stderr)
    return EXIT_OK


class NonFiniteResult(RuntimeError):
    """A result holds NaN or infinity: it is reported as an error, never printed."""


def _non_finite(value: object, path: str) -> str | None:
    """The key path of the first non-finite number in ``value`` (dicts, lists, floats)."""
    if isinstance(value, float):
        return None if math.isfinite(value) else f"{path} = {value}"
    if isinstance(value, dict):
        for k, v in value.items():
            found = _non_finite(v, f"{path}.{k}" if path else str(k))
            if found:
                return found
    if isinstance(value, (list, tuple)):
        for i, v in enumerate(value):
            found = _non_finite(v, f"{path}[{i}]")
            if found:
                return found
    return None


def _require_finite(result: dict[str, object], what: str) -> None:
    """Raises :class:`NonFiniteResult` naming the first non-finite entry of ``result``."""
    found = _non_finite(result, "")
    if found:
        raise NonFiniteResult(f"{what}: non-finite result {found}")


def _dump_json(result: dict[str, object]) -> None:
    """Strict JSON (no NaN/Infinity) on stdout."""
    json.dump(result, sys.stdout, indent=2, allow_nan=False)
    print()


def _solution_dict(model: Model, sol: StaticSolution, wall_s: float) -> dict[str, object]:
    return {
        "robot": model.name,
        "converged": sol.converged,
        "iterations": sol.iterations,
        "residual_norm": sol.residual_norm,
        "continuation_steps": sol.continuation_steps,
        "solve_time_s": sol.solve_time_s,
        "wall_time_s": wall_s,
        "tip_position_m": sol.tip_position.tolist(),
        "actuator_names": model.actuator_names,
        "actuator_forces_N": sol.u.tolist(),
        "actuator_length_changes_m": sol.actuator_lengths.tolist(),
        "sensor_names": model.sensor_names,
        "sensor_length_changes_m": sol.sensor_lengths.tolist(),
        "q": sol.q.tolist(),
    }


def _simulate(args: argparse.Namespace) -> int:
    model = Model.from_toml(args.robot) if args.robot else Model.paper()
    if args.rod_lengths is not None:
        actuation = model.actuation_from_rod_lengths(args.rod_lengths)
    else:
        actuation = np.asarray(args.actuation, dtype=float)
    loads = [PointForce("tip", args.tip_force)] if args.tip_force is not None else []
    t0 = time.perf_counter()
    sol = model.solve(actuation, loads)
    wall_s = time.perf_counter() - t0
    result = _solution_dict(model, sol, wall_s)
    _require_finite(result, "simulate")
    if args.json:
        _dump_json(result)
        return EXIT_OK
    tip = sol.tip_position * 1e3
    print(f"robot: {model.name} ({model.n_dof} DOF)")
    print(f"tip position [mm]: {tip[0]:.3f} {tip[1]:.3f} {tip[2]:.3f}")
    for name, control, u, dl in zip(
        model.actuator_names, model.actuator_controls, sol.u, sol.actuator_lengths
    ):
        print(f"  {name:10} ({control:6}) force {u:9.4f} N   length change {dl * 1e3:9.4f} mm")
    if model.sensor_names:
        values = " ".join(f"{v * 1e3:.3f}" for v in sol.sensor_lengths)
        print(f"sensor length changes [mm]: {values}")
    print(
        f"converged in {sol.iterations} iterations "
        f"({sol.continuation_steps} continuation steps), residual {sol.residual_norm:.2e}, "
        f"solve {sol.solve_time_s * 1e3:.2f} ms"
    )
    return EXIT_OK


def _noise_study(args: argparse.Namespace) -> int:
    if args.trials < 1:
        raise ValueError(f"--trials: expected an integer >= 1, got {args.trials}")
    t0 = time.perf_counter()
    rows = study.paper_noise_study(trials=args.trials, seed=args.seed)
    wall_s = time.perf_counter() - t0
    if args.json:
        # Strict JSON: a statistic without enough successful trials (NaN) becomes null.
        clean = [
            {k: None if isinstance(v, float) and v != v else v for k, v in r.items()} for r in rows
        ]
        json.dump({"seed": args.seed, "wall_time_s": wall_s, "rows": clean}, sys.stdout, indent=2)
        print()
        return EXIT_OK
    print(study.format_paper_noise_study(rows))
    print(f"seed {args.seed}, {wall_s:.1f} s")
    return EXIT_OK


def _points(text: str) -> list[ArcLength]:
    out: list[ArcLength] = []
    for v in text.split(","):
        v = v.strip()
        if not v:
            continue
        if v == "tip":
            out.append("tip")
            continue
        try:
            out.append(float(v))
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"expected comma-separated arc lengths in m or 'tip', got {text!r}"
            ) from None
    return out


def _configured_solution(args: argparse.Namespace) -> tuple[Model, StaticSolution, str]:
    """The model and solution of --robot/--config/--rod-lengths/--tip-force, and a label."""
    model = Model.from_toml(args.robot) if args.robot else Model.paper()
    if args.config is not None:
        if args.config not in CONFIGURATIONS:
            raise ValueError(
                f"--config: expected one of {', '.join(CONFIGURATIONS)}, got {args.config!r}"
            )
        rods = CONFIGURATIONS[args.config]
        label = args.config
    else:
        rods = tuple(args.rod_lengths)
        label = "rods " + " ".join(f"{v:g}" for v in rods) + " m"
    loads = [PointForce("tip", args.tip_force)] if args.tip_force is not None else []
    sol = model.solve(model.actuation_from_rod_lengths(rods), loads)
    if loads:
        label += f", tip force {list(args.tip_force)} N"
    return model, sol, label


def _sensitivity(args: argparse.Namespace) -> int:
    model, sol, label = _configured_solution(args)
    variants = list(VARIANTS) if args.variant == "all" else [args.variant]
    result = []
    for v in variants:
        for s in model.sensitivities(sol, args.at, v, args.frame):
            result.append(s)
    if args.json:
        out = {
            "robot": model.name,
            "configuration": label,
            "tip_position_m": sol.tip_position.tolist(),
            "ellipsoids": [
                {
                    "variant": s.variant,
                    "frame": s.frame,
                    "at_m": s.at,
                    "position_m": s.position.tolist(),
                    "eigenvalues_m2_per_N2": s.eigenvalues.tolist(),
                    "axes_columns": s.axes.tolist(),
                    "matrix_m2_per_N2": s.matrix.tolist(),
                    "lambda_tangent_m2_per_N2": s.lambda_tangent,
                    "tangent_percent": s.tangent_percent,
                    "tangent_axis_angles_deg": np.degrees(s.tangent_axis_angles()).tolist(),
                    "paper_m_N2_per_m2": None if s.paper_m is None else s.paper_m.tolist(),
                }
                for s in result
            ],
        }
        _require_finite(out, "sensitivity")
        _dump_json(out)
        return EXIT_OK
    tip = sol.tip_position * 1e3
    print(f"robot: {model.name} ({model.n_dof} DOF), {label}")
    print(f"tip position [mm]: {tip[0]:.3f} {tip[1]:.3f} {tip[2]:.3f}")
    print(
        "Sensitivity ellipsoid S = Jh^T Jh (docs/method.md section 6); eigenvalues in mm^2/N^2 "
        "(sqrt: mm of sensor-length change per N),"
    )
    print(f"axes nu_1 nu_2 nu_3 as columns, {args.frame} frame [x y z].")
    for s in result:
        e = s.eigenvalues * 1e6
        a = np.degrees(s.tangent_axis_angles())
        print(f"\n{s.variant} at X = {s.at * 1e3:.1f} mm:")
        print(f"  lambda_1..3 [mm^2/N^2]: {e[0]:10.4f} {e[1]:10.4f} {e[2]:10.4f}")
        print(
            f"  sqrt [mm/N]:            {math.sqrt(e[0]):10.4f} {math.sqrt(e[1]):10.4f} "
            f"{math.sqrt(e[2]):10.4f}"
        )
        for i in range(3):
            nu = " ".join(f"{c:8.4f}" for c in s.axes[:, i])
            print(f"  nu_{i + 1}: [{nu}]   angle to tangent {a[i]:5.1f} deg")
        print(
            f"  lambda_xl (tangent) {s.lambda_tangent * 1e6:.4f} mm^2/N^2, "
            f"percentage change {s.tangent_percent:.1f} %"
        )
        if s.paper_m is not None:
            m = np.sort(np.linalg.eigvalsh(s.paper_m)) * 1e-6
            print(f"  paper's M = S^-1 eigenvalues [N^2/mm^2]: {m[0]:.5f} {m[1]:.5f} {m[2]:.5f}")
    return EXIT_OK


def _plot(args: argparse.Namespace) -> int:
    from rdsr.plot_support import PlotsUnavailable, load_plots

    model, sol, label = _configured_solution(args)
    if args.scale is not None and not (math.isfinite(args.scale) and args.scale > 0):
        raise ValueError(f"--scale: expected a number > 0 (N), got {args.scale}")
    try:
        plots = load_plots()
    except PlotsUnavailable as e:
        print(f"rdsr plot: {args.output} not written: {e}", file=sys.stderr)
        return 1  # the one requested output was not written
    path = plots.plot_shape(
        model, sol, args.output, args.at, args.variant, scale=args.scale, title=label
    )
    print(f"wrote {path}")
    return EXIT_OK


def _reproduce(args: argparse.Namespace) -> int:
    from rdsr.plot_support import plots_missing
    from rdsr.reproduce import write_report

    t0 = time.perf_counter()
    missing = None if args.no_figures else plots_missing()
    path = write_report(args.output_dir, write_figures=not args.no_figures and missing is None)
    print(path.read_text(encoding="utf-8"))
    print(f"wrote {path} in {time.perf_counter() - t0:.1f} s")
    if missing:
        print(f"rdsr reproduce: no figures written: {missing}", file=sys.stderr)
    return EXIT_OK


def _add_configuration(p: argparse.ArgumentParser) -> None:
    p.add_argument("--robot", metavar="FILE", help="robot file (TOML); default: the paper robot")
    which = p.add_mutually_exclusive_group(required=True)
    which.add_argument("--config", metavar="NAME", help="paper configuration S1..S7")
    which.add_argument(
        "--rod-lengths",
        type=_floats,
        metavar="a,b,c,...",
        help="absolute actuator readings, m, one per actuator",
    )
    p.add_argument(
        "--tip-force", type=_floats, metavar="fx,fy,fz", help="tip force, N, global frame"
    )
    p.add_argument(
        "--at",
        type=_points,
        default=["tip"],
        metavar="X,...",
        help="body points: arc lengths in m or 'tip' (default tip)",
    )


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``rdsr`` command."""
    parser = argparse.ArgumentParser(
        prog="rdsr", description="Statics of rod-driven continuum robots (GVS Cosserat model)."
    )
    sub = parser.add_subparsers(dest="command", required=True)
    demo = sub.add_parser(
        "demo",
        help="the main job: configurations S1..S7, then the simulated trajectory experiment",
    )
    demo.add_argument(
        "--out", default="out/demo", metavar="DIR", help="output folder (default out/demo)"
    )
    demo.set_defaults(func=_demo_all)
    conf = sub.add_parser("configurations", help="solve the paper's configurations S1..S7")
    conf.set_defaults(func=_demo)
    est = sub.add_parser("estimate", help="estimate shape and forces for every row of a log")
    est.add_argument("--robot", metavar="FILE", help="robot file (TOML); default: the paper robot")
    est.add_argument("--log", required=True, metavar="IN", help="input log (.csv or .mcap)")
    est.add_argument("--out", required=True, metavar="OUT", help="output (.csv or .mcap)")
    est.add_argument(
        "--calibration", metavar="FILE", help="calibration table (TOML; default: the robot's)"
    )
    est.add_argument(
        "--r0",
        type=float,
        default=None,
        metavar="OHM",
        help="rest resistance for the robot's table",
    )
    est.add_argument(
        "--force-points",
        type=_points,
        default=["tip"],
        metavar="X,...",
        help="force points: arc lengths in m or 'tip' (default tip)",
    )
    est.add_argument("--sensor-sigma", type=float, default=5e-4, metavar="M", help="m (5e-4)")
    est.add_argument("--actuator-sigma", type=float, default=None, metavar="M", help="m (exact)")
    est.add_argument("--prior-sigma", type=float, default=None, metavar="N", help="force prior")
    est.add_argument("--force-model", choices=["free", "orthogonal"], default="free")
    est.add_argument("--chunk-rows", type=int, default=1000, metavar="N", help="rows per chunk")
    est.add_argument("--quiet", action="store_true", help="no progress line")
    est.set_defaults(func=_estimate)
    cal = sub.add_parser("calibrate", help="fit sensor calibrations and save the table")
    cal.add_argument(
        "--data",
        required=True,
        metavar="CAL.csv",
        help="columns sensor, resistance (ohm) and strain (or length, m)",
    )
    cal.add_argument("--out", required=True, metavar="TABLE.toml", help="calibration table")
    cal.add_argument("--robot", metavar="FILE", help="robot file (TOML); default: the paper robot")
    cal.add_argument("--kind", choices=["strain", "length"], default="strain")
    cal.add_argument("--r0", type=float, default=None, metavar="OHM", help="rest resistance")
    cal.set_defaults(func=_calibrate)
    sim = sub.add_parser("simulate", help="forward statics of one configuration")
    sim.add_argument("--robot", metavar="FILE", help="robot file (TOML); default: the paper robot")
    act = sim.add_mutually_exclusive_group(required=True)
    act.add_argument(
        "--rod-lengths",
        type=_floats,
        metavar="a,b,c,...",
        help="absolute actuator readings, m, one per actuator",
    )
    act.add_argument(
        "--actuation",
        type=_floats,
        metavar="a,b,c,...",
        help="raw actuation, one per actuator: length change in m or tension in N",
    )
    sim.add_argument(
        "--tip-force", type=_floats, metavar="fx,fy,fz", help="tip force, N, global frame"
    )
    sim.add_argument("--json", action="store_true", help="print the result as JSON (SI units)")
    sim.set_defaults(func=_simulate)
    noise = sub.add_parser(
        "noise-study",
        help="the paper's simulated noise study (S4, S5; 2 N along x_l and z_l at the tip)",
    )
    noise.add_argument(
        "--trials", type=int, default=100, help="noisy estimates per row (default 100)"
    )
    noise.add_argument("--seed", type=int, default=0, help="numpy default_rng seed (default 0)")
    noise.add_argument("--json", action="store_true", help="print the rows as JSON (SI units)")
    noise.set_defaults(func=_noise_study)
    sens = sub.add_parser(
        "sensitivity", help="sensitivity ellipsoid(s) of a configuration (docs/method.md section 6)"
    )
    _add_configuration(sens)
    sens.add_argument(
        "--variant",
        choices=[*VARIANTS, "all"],
        default="exact",
        help="linearisation (default exact; 'all' prints the three)",
    )
    sens.add_argument("--frame", choices=FRAMES, default="local", help="frame (default local)")
    sens.add_argument("--json", action="store_true", help="print the result as JSON (SI units)")
    sens.set_defaults(func=_sensitivity)
    plot = sub.add_parser(
        "plot", help="PNG of the 3-D shape with sensitivity ellipsoids at the given points"
    )
    _add_configuration(plot)
    plot.add_argument("--output", "-o", required=True, metavar="FILE.png", help="PNG file")
    plot.add_argument(
        "--variant", choices=VARIANTS, default="exact", help="ellipsoid variant (default exact)"
    )
    plot.add_argument(
        "--scale",
        type=float,
        default=None,
        metavar="K",
        help="draw semi-axes as K N x sqrt(lambda) (default: chosen, stated in the legend)",
    )
    plot.set_defaults(func=_plot)
    rep = sub.add_parser(
        "reproduce",
        help="the paper's Table II, tangential study and S4/S5 check, with figures",
    )
    rep.add_argument(
        "--output-dir",
        default="docs",
        metavar="DIR",
        help="writes DIR/reproduction.md and DIR/figures/*.png (default docs)",
    )
    rep.add_argument("--no-figures", action="store_true", help="skip the figures")
    rep.set_defaults(func=_reproduce)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``rdsr`` console script; returns the exit status."""
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args))
    except (ConvergenceError, NonFiniteResult) as e:
        print(f"rdsr: {e}", file=sys.stderr)
        return EXIT_NOT_CONVERGED
    except (RobotFileError, ValueError, OSError) as e:
        print(f"rdsr: error: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT


if __name__ == "__main__":
    sys.exit(main())
