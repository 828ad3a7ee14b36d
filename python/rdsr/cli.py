"""The ``rdsr`` command.

    rdsr demo
    rdsr simulate --robot FILE --rod-lengths a,b,c,... [--tip-force fx,fy,fz] [--json]
    rdsr noise-study [--trials N] [--seed S] [--json]

Exit status: 0 on success, 1 when a solve did not converge, 2 on bad input
(arguments or robot file).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence

import numpy as np

from rdsr import ConvergenceError, Model, PointForce, RobotFileError, StaticSolution, study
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
    print("Configurations S1..S7 (METHOD.md section 7), no external load.")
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
    if args.json:
        json.dump(result, sys.stdout, indent=2)
        print()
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


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``rdsr`` command."""
    parser = argparse.ArgumentParser(
        prog="rdsr", description="Statics of rod-driven continuum robots (GVS Cosserat model)."
    )
    sub = parser.add_subparsers(dest="command", required=True)
    demo = sub.add_parser("demo", help="solve the paper's configurations S1..S7 on the paper robot")
    demo.set_defaults(func=_demo)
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
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``rdsr`` console script; returns the exit status."""
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args))
    except ConvergenceError as e:
        print(f"rdsr: {e}", file=sys.stderr)
        return EXIT_NOT_CONVERGED
    except (RobotFileError, ValueError, OSError) as e:
        print(f"rdsr: error: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT


if __name__ == "__main__":
    sys.exit(main())
