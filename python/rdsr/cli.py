"""The ``rdsr`` command.

    rdsr demo [--out DIR] [--force] [--quiet]
    rdsr configurations
    rdsr estimate --robot FILE --log IN.csv|IN.mcap --out OUT.csv|OUT.mcap [--calibration FILE]
                  [--force-points tip,0.16] [--sensor-sigma M] [--actuator-sigma M]
                  [--prior-sigma N] [--force-model free|orthogonal] [--chunk-rows N]
                  [--force] [--quiet]
    rdsr estimate --log IN1 IN2 ... --out-dir DIR [--out-format csv|mcap] [--jobs N]
                  [options as above]   (several logs, one worker process per log)
    rdsr calibrate --data CAL.csv --out TABLE.toml [--robot FILE] [--kind strain|length]
                   [--r0 OHM] [--force]
    rdsr simulate --robot FILE --rod-lengths a,b,c,... [--tip-force fx,fy,fz] [--json]
    rdsr noise-study [--trials N] [--seed S] [--json] [--quiet]
    rdsr sensitivity (--config NAME | --rod-lengths a,b,...) [--at X,...] [--variant V]
                     [--frame F] [--tip-force fx,fy,fz] [--robot FILE] [--json]
    rdsr plot (--config NAME | --rod-lengths a,b,...) --output FILE.png [--at X,...]
              [--variant V] [--scale K] [--tip-force fx,fy,fz] [--robot FILE] [--force]
    rdsr reproduce [--output-dir DIR] [--no-figures] [--force] [--quiet]
    rdsr view --log EST.mcap --out VIEW.html [--robot FILE] [--max-rows N] [--variant V]
              [--force-scale M_PER_N] [--ellipsoid-scale N] [--force]
    rdsr basis-study [ROBOT] [--orders 2,3,...] [--intervals 8,16,...] [--magnus-orders 4,6]
                     [--workers N] [--json FILE]
    rdsr plan (--targets T.csv | --line X0,Z0,X1,Z1 [--count N] | --paper-trajectory) [--out DIR]
              [--tip-force fx,fy,fz | --weight-g G] [--objective max|min|none] [--paper-bounds]
              [--max-step M] [--sensor-ranges] [--force]   (rdsr.plan_cli; rdsr plan --help)
    rdsr --version

ROS 2 bags (an .mcap file or a rosbag2 folder) for ``rdsr estimate``: --ros-actuators
TOPIC --ros-sensors TOPIC [--ros-forces POINT=TOPIC,...] [--ros-joints NAME=JOINT,...]
[--ros-sync exact|hold] [--actuators KIND] [--sensors KIND]; MCAP output times:
[--start-time ISO|SECONDS]; Foxglove scenes in MCAP output: [--no-foxglove]
[--arrow-scale M_PER_N].

Commands that write files refuse an output that is one of their inputs (also through
a link) and, unless ``--force``, one that exists; every file is written to a
temporary file beside it and renamed into place when complete (:mod:`rdsr._atomic`).
Long work shows a progress bar on a terminal (``--quiet`` turns it off).
NaN/infinity is never printed, as JSON or text. Exit status: see :data:`EXIT_STATUS`.

Figures need matplotlib (``pip install 'rdsr[plot]'``). Without it ``rdsr demo``
and ``rdsr reproduce`` do everything else, print one line on stderr saying how to
get the plots and exit as they would otherwise (0 on success); ``rdsr plot``, whose
only output is the figure, solves the configuration, prints that line and exits 1.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import sys
import time
from collections.abc import Iterable, Sequence
from typing import Callable

import numpy as np

from rdsr import (
    FRAMES,
    VARIANTS,
    ConvergenceError,
    Model,
    PointForce,
    RobotFileError,
    StaticSolution,
    __version__,
    study,
)
from rdsr._atomic import OutputError, atomic_write, check_output
from rdsr.model import ArcLength
from rdsr.paper import CONFIGURATIONS

EXIT_OK, EXIT_NOT_CONVERGED, EXIT_BAD_INPUT = 0, 1, 2
#: Ctrl-C (128 + SIGINT) and a closed standard output (128 + SIGPIPE), as a shell reports.
EXIT_INTERRUPTED, EXIT_CLOSED_PIPE = 130, 141
#: The exit statuses (``rdsr --help`` shows them; the README's "Command line" section).
EXIT_STATUS = """exit status:
  0    success
  1    the work failed: a solve did not converge or gave a non-finite result, a log
       row could not be estimated, or an input/output error while reading or writing
  2    bad arguments or input: an invalid option value, a missing, unreadable or
       malformed input file, an output that exists (without --force) or is an input
  130  interrupted (Ctrl-C): one line on stderr; rdsr estimate keeps the rows
       estimated so far in OUT.partial.csv / OUT.partial.mcap, marked partial
  141  standard output closed early (e.g. piped into head): the rest is not printed"""


# ------------------------------------------------------ argument types ----
# Every numeric option is checked here, so a bad value is a usage error (exit 2)
# naming the option before any work starts.


def _number(text: str, what: str, ok: Callable[[float], bool] = math.isfinite) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
    if not (math.isfinite(v) and ok(v)):
        raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}")
    return v


def _positive(text: str) -> float:
    """A finite number > 0."""
    return _number(text, "a finite number > 0", lambda v: v > 0.0)


def _finite(text: str) -> float:
    """A finite number."""
    return _number(text, "a finite number")


def _integer(minimum: int) -> Callable[[str], int]:
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"expected an integer >= {minimum}, got {text!r}"
            ) from None
        if v < minimum:
            raise argparse.ArgumentTypeError(f"expected an integer >= {minimum}, got {text!r}")
        return v

    parse.__name__ = f"integer >= {minimum}"
    return parse


def _floats(text: str) -> list[float]:
    try:
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected comma-separated numbers, got {text!r}"
        ) from None
    if not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"expected finite numbers, got {text!r}")
    return values


def _input_file(text: str) -> str:
    """An existing file (a missing input is a usage error, found before any work)."""
    if not os.path.isfile(text):
        what = "is a folder" if os.path.isdir(text) else "no such file"
        raise argparse.ArgumentTypeError(f"{text}: {what}")
    return text


def _input_log(text: str) -> str:
    """An existing log: a ``.csv`` or ``.mcap`` file, or a folder (a rosbag2 bag: its
    reader checks ``metadata.yaml``)."""
    if os.path.isdir(text):
        return text
    if os.path.splitext(text)[1].lower() not in (".csv", ".mcap"):
        raise argparse.ArgumentTypeError(
            f"{text}: expected a .csv or .mcap log or a rosbag2 folder"
        )
    return _input_file(text)


def _output_file(*suffixes: str) -> Callable[[str], str]:
    def parse(text: str) -> str:
        if os.path.splitext(text)[1].lower() not in suffixes:
            raise argparse.ArgumentTypeError(f"{text}: expected a {' or '.join(suffixes)} file")
        return text

    parse.__name__ = "output file"
    return parse


# ---------------------------------------------------- output protection ----


def _check_outputs(
    args: argparse.Namespace,
    outputs: Iterable[tuple[str, str | os.PathLike[str]]],
    inputs: Iterable[str | None] = (),
) -> None:
    """Refuses (OutputError, exit 2) outputs that are inputs or exist without --force.

    Args:
        outputs: (flag, path) of every file the command will write.
        inputs: files the command reads.
    """
    ins = [i for i in inputs if i is not None]
    for flag, path in outputs:
        check_output(path, inputs=ins, force=getattr(args, "force", False), flag=flag)


def _with_metadata(path: str) -> list[str]:
    """A CSV output and its metadata file (:mod:`rdsr.logs.csv_log`)."""
    from rdsr.logs.csv_log import metadata_path

    return [path, os.fspath(metadata_path(path))] if path.lower().endswith(".csv") else [path]


# ------------------------------------------------ API errors as CLI flags ----

#: How a message of the Python API names a setting, and the command line's name for it.
_API_NAMES: tuple[tuple[str, str], ...] = (
    (
        r"set it with with_r0\(\.\.\.\) or Calibration\.from_model\(\.\.\., r0=\.\.\.\)",
        "pass --r0 OHM or a --calibration table with r0",
    ),
    (r"set it with with_r0\b(\(\.\.\.\))?", "pass --r0 OHM or a --calibration table with r0"),
    (
        r"set it with with_rest_lengths\(\.\.\.\)",
        "give rest_length in the --calibration table or use a --robot file that has them",
    ),
    (r"\bwith_r0\(\.\.\.\)|\bwith_r0\b", "--r0"),
    (r"\bforce_prior_sigma\b", "--prior-sigma"),
    (r"\bsensor_sigma\b", "--sensor-sigma"),
    (r"\bactuator_sigma\b", "--actuator-sigma"),
    (r"\bforce_points\b", "--force-points"),
    (r"\bforce_model\b", "--force-model"),
    (r"\bchunk_rows\b", "--chunk-rows"),
    (r"\brod_lengths\b", "--rod-lengths"),
    (r"^lengths:", "--rod-lengths:"),  # Model.actuation_from_rod_lengths(lengths)
    (r"^at:", "--at:"),
    (r"^out ", "--out "),  # estimate_log(out=...)
    (r"\bactuation\b(?=:)", "--actuation"),
)


def _cli_message(message: str) -> str:
    """An API error message with the API's names for settings replaced by the flags."""
    for pattern, flag in _API_NAMES:
        message = re.sub(pattern, flag, message)
    return message


def _quiet_stdout() -> None:
    """After a closed pipe: send what is left for stdout to /dev/null (no second error)."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass


def _orders(text: str) -> list[int]:
    try:
        values = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected comma-separated integers, got {text!r}"
        ) from None
    if not values or any(v < 0 for v in values):
        raise argparse.ArgumentTypeError(f"expected integers >= 0, got {text!r}")
    return values


def _basis_study(args: argparse.Namespace) -> int:
    from concurrent.futures import ProcessPoolExecutor

    from rdsr import basis_study
    from rdsr.model import all_strains, paper_robot_text

    if args.robot is None:
        text = paper_robot_text()
    else:
        Model.from_toml(args.robot)  # a bad file is a named error before any work
        with open(args.robot, encoding="utf-8") as f:
            text = f.read()
    if any(i < 1 for i in args.intervals):
        raise ValueError(f"--intervals: expected integers >= 1, got {args.intervals}")
    for flag, orders in (
        ("--magnus-orders", args.magnus_orders),
        ("--reference-magnus-order", [args.reference_magnus_order]),
    ):
        if any(m not in (4, 6) for m in orders):
            raise ValueError(f"{flag}: expected 4 or 6, got {orders}")
    candidates = basis_study.default_candidates(args.orders, args.intervals, args.magnus_orders)
    reference = all_strains(
        args.reference_order, args.reference_intervals, args.reference_magnus_order
    )
    if args.json:
        _check_outputs(args, [("--json", args.json)], [args.robot])
    t0 = time.perf_counter()
    if args.workers > 1:
        with ProcessPoolExecutor(max_workers=args.workers) as pool:
            study = basis_study.run(
                text,
                candidates,
                reference,
                executor=pool,
                tip_tolerance=args.tip_tol,
                sensor_tolerance=args.sensor_tol,
            )
    else:
        study = basis_study.run(
            text,
            candidates,
            reference,
            tip_tolerance=args.tip_tol,
            sensor_tolerance=args.sensor_tol,
        )
    print(study.table())
    print(f"({time.perf_counter() - t0:.1f} s)")
    if args.json:
        with atomic_write(args.json, encoding="utf-8") as f:
            json.dump(basis_study.summary(study), f, indent=2)
    return 0 if study.converged() is not None else 1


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
    from rdsr import demo

    names = [*demo.OUTPUT_FILES, *demo.PLOT_FILES]
    _check_outputs(args, [("--out", os.path.join(args.out, n)) for n in names])
    code = _demo(args)
    print()
    sys.stdout.flush()  # the table before the progress bar
    return max(code, demo.main(args.out, progress=not args.quiet))


def _model_from(path: str | None) -> Model:
    return Model.paper() if path is None else Model.from_toml(path)


def _estimate(args: argparse.Namespace) -> int:
    from rdsr.calibration import Calibration

    logs: list[str] = args.log
    if args.out is None and args.out_dir is None:
        raise ValueError("--out or --out-dir: name the output (one log) or folder (several)")
    if args.out is not None and args.out_dir is not None:
        raise ValueError("--out and --out-dir: give one of them, not both")
    if args.out is not None and len(logs) > 1:
        raise ValueError(
            f"--out {args.out}: {len(logs)} logs need an output each; use --out-dir DIR"
        )
    if args.out_dir is not None and not os.path.isdir(args.out_dir):
        raise ValueError(f"--out-dir {args.out_dir}: not an existing folder")
    if args.out is not None:
        outs = [args.out]
    else:
        from rdsr.parallel_logs import output_path

        outs = [os.fspath(output_path(log, args.out_dir, "." + args.out_format)) for log in logs]
    inputs = [*logs, args.robot, args.calibration]
    _check_outputs(
        args, [("--out" if args.out else "--out-dir", p) for o in outs for p in _with_metadata(o)],
        inputs,
    )
    model = _model_from(args.robot)
    if args.calibration:
        cal = Calibration.from_toml(args.calibration, robot=model)
    else:
        cal = Calibration.from_model(args.robot or model, r0=args.r0)
    options: dict[str, object] = {
        "calibration": cal,
        "force_points": list(args.force_points),
        "sensor_sigma": args.sensor_sigma,
        "actuator_sigma": args.actuator_sigma,
        "force_prior_sigma": args.prior_sigma,
        "force_model": args.force_model,
        "chunk_rows": args.chunk_rows,
        **_log_options(args),
    }
    if len(logs) == 1:
        return _estimate_one_log(args, model, logs[0], outs[0], options)
    return _estimate_many_logs(args, model, logs, outs, options)


def _estimate_one_log(
    args: argparse.Namespace, model: Model, log: str, out: str, options: dict[str, object]
) -> int:
    from rdsr._progress import bar
    from rdsr.batch import estimate_log, log_rows

    with bar(log_rows(log), "rdsr estimate", "row", enabled=not args.quiet) as b:

        def progress(done: int, failures: int) -> None:
            b.update(done - b.n)
            b.set_postfix(failures=failures, refresh=False)

        summary = estimate_log(
            model, _log_source(args, model, log), out, progress=progress, **options
        )
    print(f"rdsr estimate: {log} -> {out}")
    print(f"  {summary}")
    return EXIT_OK if summary.failures == 0 else EXIT_NOT_CONVERGED


def _estimate_many_logs(
    args: argparse.Namespace,
    model: Model,
    logs: list[str],
    outs: list[str],
    options: dict[str, object],
) -> int:
    from rdsr._progress import bar
    from rdsr.parallel_logs import LogResult, estimate_logs

    sources = [_log_source(args, model, log, opener=True) for log in logs]
    with bar(len(logs), "rdsr estimate", "log", enabled=not args.quiet) as b:

        def done(r: LogResult) -> None:
            b.update(1)

        results = estimate_logs(model, sources, outs, jobs=args.jobs, on_done=done, **options)
    code = EXIT_OK
    for log, r in zip(logs, results):
        if r.summary is not None:
            print(f"rdsr estimate: {log} -> {r.out}")
            print(f"  {r.summary}")
            if r.summary.failures:
                code = EXIT_NOT_CONVERGED
        else:
            err = r.error
            print(f"rdsr estimate: {log}: failed: {type(err).__name__}: {err}", file=sys.stderr)
            code = EXIT_NOT_CONVERGED
    return code


def _calibrate(args: argparse.Namespace) -> int:
    import csv
    import warnings

    from rdsr.calibration import Calibration, fit_sensor, robot_sensor_rest_lengths

    _check_outputs(args, [("--out", args.out)], [args.data, args.robot])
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
    from rdsr._progress import bar

    t0 = time.perf_counter()
    total = study.paper_noise_study_trials(args.trials)
    with bar(total, "noise study", "trial", enabled=not args.quiet) as b:
        rows = study.paper_noise_study(trials=args.trials, seed=args.seed, progress=b.update)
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
            x = float(v)
        except ValueError:
            x = math.nan
        if not math.isfinite(x):
            raise argparse.ArgumentTypeError(
                f"expected comma-separated arc lengths in m or 'tip', got {text!r}"
            )
        out.append(x)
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

    _check_outputs(args, [("--output", args.output)], [args.robot])
    model, sol, label = _configured_solution(args)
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
    from rdsr._progress import bar
    from rdsr.plot_support import plots_missing
    from rdsr.reproduce import report_files, reproduce_steps, write_report

    figures = not args.no_figures
    traj = not args.no_trajectory
    _check_outputs(
        args, [("--output-dir", p) for p in report_files(args.output_dir, figures, traj)]
    )
    t0 = time.perf_counter()
    missing = None if args.no_figures else plots_missing()
    figures = figures and missing is None
    with bar(reproduce_steps(figures, traj), "rdsr reproduce", "step", enabled=not args.quiet) as b:

        def progress(name: str) -> None:
            b.set_postfix_str(name, refresh=False)
            b.update(1)

        path = write_report(
            args.output_dir,
            write_figures=figures,
            progress=progress,
            trials=args.trials,
            trajectory=traj,
        )
    print(path.read_text(encoding="utf-8"))
    print(f"wrote {path} in {time.perf_counter() - t0:.1f} s")
    if missing:
        print(f"rdsr reproduce: no figures written: {missing}", file=sys.stderr)
    return EXIT_OK


def _add_force(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--force", action="store_true", help="replace existing output files (never an input)"
    )


def _add_quiet(p: argparse.ArgumentParser) -> None:
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def _add_robot(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--robot",
        type=_input_file,
        metavar="FILE",
        help="robot file (TOML); default: the paper robot",
    )


def _add_configuration(p: argparse.ArgumentParser) -> None:
    _add_robot(p)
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


# ---- ROS 2 bags, MCAP times and Foxglove scenes (estimate), and the HTML view ----


def _pairs(text: str) -> dict[str, str]:
    out: dict[str, str] = {}
    for item in text.split(","):
        key, sep, value = item.strip().partition("=")
        if not sep or not key.strip() or not value.strip():
            raise argparse.ArgumentTypeError(f"expected NAME=VALUE,... pairs, got {text!r}")
        out[key.strip()] = value.strip()
    return out


def _add_log_options(est: argparse.ArgumentParser) -> None:
    g = est.add_argument_group("ROS 2 bags (--log BAG.mcap or a rosbag2 folder)")
    g.add_argument("--ros-actuators", metavar="TOPIC", help="Float64MultiArray/JointState topic")
    g.add_argument("--ros-sensors", metavar="TOPIC", help="Float64MultiArray/JointState topic")
    g.add_argument(
        "--ros-forces", type=_pairs, default={}, metavar="POINT=TOPIC,...", help="force truth"
    )
    g.add_argument(
        "--ros-joints",
        type=_pairs,
        default={},
        metavar="NAME=JOINT,...",
        help="JointState joint name of a robot actuator/sensor (default: the same name)",
    )
    g.add_argument("--ros-sync", choices=["exact", "hold"], default="exact", help="row grouping")
    g.add_argument("--actuators", choices=["absolute", "length_change"], help="value kind")
    g.add_argument(
        "--sensors", choices=["resistance", "strain", "length_change"], help="value kind"
    )
    g = est.add_argument_group("MCAP output")
    g.add_argument(
        "--start-time",
        metavar="TIME",
        help="wall-clock time of t = 0 (ISO 8601 with zone, or s since 1970) for logs with "
        "relative times (default: the CSV's '# start:' comment, else t itself)",
    )
    g.add_argument("--no-foxglove", action="store_true", help="no Foxglove scene channels")
    g.add_argument(
        "--arrow-scale", type=float, default=0.02, metavar="M_PER_N", help="force arrows (0.02)"
    )


def _log_source(
    args: argparse.Namespace, model: Model, log: str, *, opener: bool = False
) -> object:
    """A ``--log`` as a path, or a ROS 2 bag reader with the ``--ros-*`` topics (with
    ``opener``, a picklable callable that opens it, for a worker process)."""
    import functools

    from rdsr.logs import read_rosbag2

    if args.ros_actuators is None and args.ros_sensors is None:
        if os.path.isdir(log):
            raise ValueError(
                f"--log: {log} is a folder (a rosbag2 bag?): name its topics with "
                "--ros-actuators and --ros-sensors"
            )
        return log
    if args.ros_actuators is None or args.ros_sensors is None:
        raise ValueError("--ros-actuators and --ros-sensors: a ROS 2 bag needs both topics")
    open_bag = functools.partial(
        read_rosbag2,
        log,
        model,
        args.ros_actuators,
        args.ros_sensors,
        force_topics=args.ros_forces,
        actuators=args.actuators or "absolute",
        sensors=args.sensors or "resistance",
        sync=args.ros_sync,
        chunk_rows=args.chunk_rows,
        joint_names=args.ros_joints,
    )
    return open_bag if opener else open_bag()


def _log_options(args: argparse.Namespace) -> dict[str, object]:
    from rdsr.logs.formats import parse_start_time

    if not (math.isfinite(args.arrow_scale) and args.arrow_scale > 0):
        raise ValueError(f"--arrow-scale: expected a number > 0 (m/N), got {args.arrow_scale}")
    ros = args.ros_actuators is not None
    return {
        "actuators": None if ros else args.actuators,
        "sensors": None if ros else args.sensors,
        "start_time": None
        if args.start_time is None
        else parse_start_time(args.start_time, "--start-time"),
        "foxglove": not args.no_foxglove,
        "force_scale": args.arrow_scale,
    }


def _add_view(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    view = sub.add_parser(
        "view", help="self-contained HTML page: 3-D shape and forces over an MCAP estimate"
    )
    _add_robot(view)
    view.add_argument(
        "--log", required=True, type=_input_file, metavar="EST.mcap", help="rdsr estimate output"
    )
    view.add_argument(
        "--out", required=True, type=_output_file(".html"), metavar="VIEW.html", help="the page"
    )
    view.add_argument(
        "--max-rows", type=_integer(1), default=300, metavar="N", help="rows shown (300)"
    )
    view.add_argument("--variant", choices=VARIANTS, default="exact", help="ellipsoid variant")
    view.add_argument("--force-scale", type=_positive, default=None, metavar="M_PER_N")
    view.add_argument("--ellipsoid-scale", type=_positive, default=None, metavar="N")
    _add_force(view)
    view.set_defaults(func=_view)


def _view(args: argparse.Namespace) -> int:
    from rdsr.view import write_view

    _check_outputs(args, [("--out", args.out)], [args.log, args.robot])
    path = write_view(
        _model_from(args.robot),
        args.log,
        args.out,
        max_rows=args.max_rows,
        force_scale=args.force_scale,
        ellipsoid_scale=args.ellipsoid_scale,
        variant=args.variant,
    )
    print(f"wrote {path}")
    return EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``rdsr`` command."""
    parser = argparse.ArgumentParser(
        prog="rdsr",
        description="Statics of rod-driven continuum robots (GVS Cosserat model).",
        epilog=EXIT_STATUS,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"rdsr {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    demo = sub.add_parser(
        "demo",
        help="the main job: configurations S1..S7, then the simulated trajectory experiment",
    )
    demo.add_argument(
        "--out", default="out/demo", metavar="DIR", help="output folder (default out/demo)"
    )
    _add_force(demo)
    _add_quiet(demo)
    demo.set_defaults(func=_demo_all)
    bst = sub.add_parser(
        "basis-study",
        help="which strain basis a robot needs: candidates against a much richer reference",
    )
    bst.add_argument(
        "robot", nargs="?", type=_input_file, help="robot file (TOML); default: the paper robot"
    )
    bst.add_argument(
        "--orders",
        type=_orders,
        default=[2, 3, 4, 5, 6, 7, 8],
        metavar="2,3,...",
        help="orders of the all-six-strain candidates (default 2..8)",
    )
    bst.add_argument(
        "--intervals",
        type=_orders,
        default=[8, 16, 32],
        metavar="8,16,...",
        help="Magnus intervals of the candidates (default 8,16,32)",
    )
    bst.add_argument(
        "--magnus-orders",
        type=_orders,
        default=[4, 6],
        metavar="4,6",
        help="Magnus step orders of the candidates, 4 and/or 6 (default 4,6)",
    )
    bst.add_argument(
        "--reference-order",
        type=_integer(0),
        default=10,
        metavar="N",
        help="order of the all-six-strain reference (default 10)",
    )
    bst.add_argument(
        "--reference-intervals",
        type=_integer(1),
        default=64,
        metavar="N",
        help="intervals of the reference (default 64)",
    )
    bst.add_argument(
        "--reference-magnus-order",
        type=_integer(4),
        default=6,
        metavar="N",
        help="Magnus step order of the reference, 4 or 6 (default 6)",
    )
    bst.add_argument(
        "--tip-tol",
        type=_positive,
        default=1e-6,
        metavar="M",
        help="tip tolerance of 'converged', m (default 1e-6)",
    )
    bst.add_argument(
        "--sensor-tol",
        type=_positive,
        default=1e-6,
        metavar="M",
        help="sensor-length tolerance of 'converged', m (default 1e-6)",
    )
    bst.add_argument(
        "--workers", type=_integer(1), default=1, metavar="N", help="worker processes (default 1)"
    )
    bst.add_argument(
        "--json", type=_output_file(".json"), metavar="FILE", help="also write the table as JSON"
    )
    _add_force(bst)
    bst.set_defaults(func=_basis_study)
    conf = sub.add_parser("configurations", help="solve the paper's configurations S1..S7")
    conf.set_defaults(func=_demo)
    est = sub.add_parser("estimate", help="estimate shape and forces for every row of a log")
    _add_robot(est)
    est.add_argument(
        "--log",
        required=True,
        nargs="+",
        type=_input_log,
        metavar="IN",
        help="input log(s) (.csv, .mcap or a rosbag2 folder); several logs run in parallel, "
        "one worker process per log (--jobs)",
    )
    est.add_argument(
        "--out",
        type=_output_file(".csv", ".mcap"),
        metavar="OUT",
        help="output of one log (.csv or .mcap)",
    )
    est.add_argument(
        "--out-dir",
        metavar="DIR",
        help="output folder for several logs: DIR/<log name>.estimate.<--out-format>",
    )
    est.add_argument(
        "--out-format", choices=["csv", "mcap"], default="csv", help="with --out-dir (csv)"
    )
    est.add_argument(
        "--jobs",
        type=_integer(1),
        default=None,
        metavar="N",
        help="worker processes for several logs (default: every core)",
    )
    est.add_argument(
        "--calibration",
        type=_input_file,
        metavar="FILE",
        help="calibration table (TOML; default: the robot's)",
    )
    est.add_argument(
        "--r0",
        type=_positive,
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
    est.add_argument("--sensor-sigma", type=_positive, default=5e-4, metavar="M", help="m (5e-4)")
    est.add_argument(
        "--actuator-sigma", type=_positive, default=None, metavar="M", help="m (exact)"
    )
    est.add_argument("--prior-sigma", type=_positive, default=None, metavar="N", help="force prior")
    est.add_argument("--force-model", choices=["free", "orthogonal"], default="free")
    est.add_argument(
        "--chunk-rows", type=_integer(1), default=1000, metavar="N", help="rows per chunk"
    )
    _add_force(est)
    _add_quiet(est)
    _add_log_options(est)
    est.set_defaults(func=_estimate)
    cal = sub.add_parser("calibrate", help="fit sensor calibrations and save the table")
    cal.add_argument(
        "--data",
        required=True,
        type=_input_file,
        metavar="CAL.csv",
        help="columns sensor, resistance (ohm) and strain (or length, m)",
    )
    cal.add_argument(
        "--out",
        required=True,
        type=_output_file(".toml"),
        metavar="TABLE.toml",
        help="calibration table",
    )
    _add_robot(cal)
    cal.add_argument("--kind", choices=["strain", "length"], default="strain")
    cal.add_argument("--r0", type=_positive, default=None, metavar="OHM", help="rest resistance")
    _add_force(cal)
    cal.set_defaults(func=_calibrate)
    sim = sub.add_parser("simulate", help="forward statics of one configuration")
    _add_robot(sim)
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
        "--trials", type=_integer(1), default=100, help="noisy estimates per row (default 100)"
    )
    noise.add_argument(
        "--seed", type=_integer(0), default=0, help="numpy default_rng seed (default 0)"
    )
    noise.add_argument("--json", action="store_true", help="print the rows as JSON (SI units)")
    _add_quiet(noise)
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
    plot.add_argument(
        "--output",
        "-o",
        required=True,
        type=_output_file(".png"),
        metavar="FILE.png",
        help="PNG file",
    )
    plot.add_argument(
        "--variant", choices=VARIANTS, default="exact", help="ellipsoid variant (default exact)"
    )
    plot.add_argument(
        "--scale",
        type=_positive,
        default=None,
        metavar="K",
        help="draw semi-axes as K N x sqrt(lambda) (default: chosen, stated in the legend)",
    )
    _add_force(plot)
    plot.set_defaults(func=_plot)
    rep = sub.add_parser(
        "reproduce",
        help="the paper's Tables II and IV, the studies of Figs. 4(d), 5, 9, 10(c, d) "
        "and 13, with figures",
    )
    rep.add_argument(
        "--output-dir",
        default="docs",
        metavar="DIR",
        help="writes DIR/reproduction.md and DIR/figures/*.png (default docs)",
    )
    rep.add_argument("--no-figures", action="store_true", help="skip the figures")
    rep.add_argument(
        "--trials",
        type=_integer(2),
        default=40,
        metavar="N",
        help="noisy trials per case of the estimation studies, Figs. 9 and 10(c, d) (default 40)",
    )
    rep.add_argument(
        "--no-trajectory",
        action="store_true",
        help="skip the trajectory experiment behind Fig. 13 (about 6 s)",
    )
    _add_force(rep)
    _add_quiet(rep)
    rep.set_defaults(func=_reproduce)
    _add_view(sub)
    from rdsr import plan_cli

    plan_cli.add_parser(sub, _finite, _positive, _floats, _integer, _input_file)

    from rdsr.contact_cli import add_parser as _add_locate_contact

    _add_locate_contact(sub)
    from rdsr.cli_identify import add_parser as _add_identify

    _add_identify(sub, _input_file, _positive, _add_force)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``rdsr`` console script; returns the exit status."""
    try:
        args = build_parser().parse_args(argv)
        code = int(args.func(args))
        sys.stdout.flush()  # a closed pipe shows here, inside the handlers below
        return code
    except KeyboardInterrupt as e:
        from rdsr.batch import EstimateInterrupted
        from rdsr.parallel_logs import LogsInterrupted

        what = str(e) if isinstance(e, (EstimateInterrupted, LogsInterrupted)) else "interrupted"
        print(f"rdsr: {what}", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        _quiet_stdout()
        return EXIT_CLOSED_PIPE
    except (ConvergenceError, NonFiniteResult) as e:
        print(f"rdsr: {_cli_message(str(e))}", file=sys.stderr)
        return EXIT_NOT_CONVERGED
    except (OutputError, RobotFileError, ValueError) as e:
        print(f"rdsr: error: {_one_line(_cli_message(str(e)))}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except (FileNotFoundError, IsADirectoryError, NotADirectoryError, PermissionError) as e:
        print(f"rdsr: error: {_one_line(str(e))}", file=sys.stderr)
        return EXIT_BAD_INPUT  # a path given on the command line that cannot be used
    except OSError as e:
        print(f"rdsr: error: {_one_line(str(e))}", file=sys.stderr)
        return EXIT_NOT_CONVERGED  # an I/O failure while working (disk full, ...)


def _one_line(text: str) -> str:
    return " ".join(text.split("\n"))


if __name__ == "__main__":
    sys.exit(main())
