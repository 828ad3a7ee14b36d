"""``rdsr identify``: fit a robot file's parameters to an experiment log (docs/identification.md).

Reads the robot file and an identification CSV log (:mod:`rdsr.logs.identification`),
fits the parameters named by ``--fit`` (:mod:`rdsr.identify`), writes the calibrated
robot file (``--out``, atomically, refusing to replace a file without ``--force`` or
to overwrite an input) and prints the report (also to ``--report`` if given).
Exit status as ``rdsr``: 0 converged, 1 not converged (the files are still written,
marked NOT CONVERGED), 2 bad arguments or input.
"""

from __future__ import annotations

import argparse
import os
from typing import Any, Callable


def add_parser(
    sub: Any,
    input_file: Callable[[str], str],
    positive: Callable[[str], float],
    add_force: Callable[[argparse.ArgumentParser], None],
) -> None:
    """Adds the ``identify`` sub-command to ``sub`` (the CLI's sub-parsers)."""
    p = sub.add_parser(
        "identify",
        help="fit robot-file parameters (stiffness, density, offsets, camera, sensor gains) "
        "to a log",
    )
    p.add_argument(
        "--robot",
        required=True,
        type=input_file,
        metavar="FILE",
        help="robot file (TOML): the start values",
    )
    p.add_argument(
        "--log",
        required=True,
        type=input_file,
        metavar="LOG",
        help="experiments, identification layout, .csv or .mcap (docs/identification.md)",
    )
    p.add_argument(
        "--fit",
        required=True,
        nargs="+",
        metavar="PARAM",
        help="parameters: bending[.LINK] torsion axial shear density[.LINK] mass.LINK point_mass.N "
        "rod_modulus[.ROD] nominal_length.ROD camera[.rotation|.translation|.rx..z] "
        "sensor_gain[.S] sensor_offset[.S]",
    )
    p.add_argument("--out", required=True, metavar="FILE.toml", help="the calibrated robot file")
    p.add_argument("--report", metavar="FILE.txt", help="also write the report here")
    p.add_argument(
        "--figure", metavar="FILE.png", help="figure of the residuals before and after (matplotlib)"
    )
    p.add_argument(
        "--prior",
        action="append",
        default=[],
        metavar="NAME=MEAN,STD",
        help="Gaussian prior on a fitted parameter (repeatable)",
    )
    p.add_argument(
        "--position-noise",
        type=positive,
        default=1e-3,
        metavar="M",
        help="std of a measured position coordinate, m (default 1e-3)",
    )
    p.add_argument(
        "--sensor-noise",
        type=positive,
        default=1e-4,
        metavar="M",
        help="std of a measured sensor length change, m (default 1e-4)",
    )
    p.add_argument("--no-sensors", action="store_true", help="fit the positions only")
    p.add_argument(
        "--loss",
        choices=("linear", "huber", "cauchy"),
        default="huber",
        help="robust loss (default huber)",
    )
    p.add_argument(
        "--loss-scale", type=positive, default=3.0, metavar="K", help="in noise stds (default 3)"
    )
    p.add_argument(
        "--test-fraction", type=float, default=0.2, metavar="F", help="held-out share (default 0.2)"
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the test split (default 0)")
    p.add_argument(
        "--max-iterations", type=int, default=50, metavar="N", help="LM iterations (default 50)"
    )
    add_force(p)
    p.set_defaults(func=run)


def _priors(items: list[str]) -> dict[str, tuple[float, float]]:
    out: dict[str, tuple[float, float]] = {}
    for it in items:
        name, _, rest = it.partition("=")
        parts = rest.split(",")
        try:
            mean, std = float(parts[0]), float(parts[1])
        except (ValueError, IndexError):
            raise ValueError(f"--prior {it!r}: expected NAME=MEAN,STD") from None
        out[name] = (mean, std)
    return out


def run(args: argparse.Namespace) -> int:
    """Runs ``rdsr identify``; returns the exit status."""
    from rdsr._atomic import atomic_write, check_output
    from rdsr.identify import identify
    from rdsr.logs.identification import read_identification
    from rdsr.model import Model

    if args.max_iterations < 1:
        raise ValueError(f"--max-iterations: expected an integer >= 1, got {args.max_iterations}")
    if not (0.0 <= args.test_fraction < 1.0):
        raise ValueError(f"--test-fraction: expected 0 <= F < 1, got {args.test_fraction}")
    if not args.out.lower().endswith(".toml"):
        raise ValueError(f"--out {args.out}: expected a .toml file")
    check_output(args.out, inputs=[args.robot, args.log], force=args.force, flag="--out")
    if args.figure and not args.figure.lower().endswith(".png"):
        raise ValueError(f"--figure {args.figure}: expected a .png file")
    if args.figure:
        check_output(
            args.figure, inputs=[args.robot, args.log, args.out], force=args.force, flag="--figure"
        )
    if args.report:
        check_output(
            args.report, inputs=[args.robot, args.log, args.out], force=args.force, flag="--report"
        )
    model = Model.from_toml(args.robot)
    data = read_identification(args.log, model)
    res = identify(
        args.robot,
        data,
        args.fit,
        priors=_priors(args.prior),
        position_noise=args.position_noise,
        sensor_noise=args.sensor_noise,
        use_sensors=not args.no_sensors,
        loss=args.loss,
        loss_scale=args.loss_scale,
        test_fraction=args.test_fraction,
        seed=args.seed,
        max_iterations=args.max_iterations,
        source=f"{os.path.basename(args.log)} ({len(data)} samples)",
    )
    text = res.robot_text()
    Model.from_toml_str(text)  # the calibrated file must load
    with atomic_write(args.out, "w", encoding="utf-8") as f:
        f.write(text)
    report = res.report()
    if args.report:
        with atomic_write(args.report, "w", encoding="utf-8") as f:
            f.write(report + "\n")
    print(report)
    print(f"wrote {args.out}")
    if args.figure:
        from rdsr.plot_support import PlotsUnavailable, load_plots

        try:
            print(f"wrote {load_plots().identification_residuals(res, data, args.figure)}")
        except PlotsUnavailable as e:
            print(f"rdsr: {e}")
    return 0 if res.converged else 1
