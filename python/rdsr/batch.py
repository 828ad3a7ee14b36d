"""Batch estimation over a whole log: every input row yields one output row.

:func:`estimate_log` reads a CSV or MCAP log chunk by chunk (:mod:`rdsr.logs`),
turns rod readings into length changes (the robot's nominal lengths) and sensor
resistances into length changes (a :class:`rdsr.calibration.Calibration`), and
estimates each row with a warm-started :class:`rdsr.Tracker`. A row with a
missing actuator value is not estimated but kept, with its status; a row with
missing sensor values is estimated without them (a tracker per set of missing
sensors); a row whose estimate fails keeps its status message and the tracker
starts again on the next row. Nothing is dropped or reordered.

Output columns (CSV; the MCAP ``/rdsr/estimate`` channel carries the numeric
ones), per force point ``p`` (``tip`` or the arc length in m):

- ``fx_p, fy_p, fz_p``: force, N, global frame;
- ``fxl_p, fyl_p, fzl_p``: the same force in the point's local frame, N;
- ``sxl_p, syl_p, szl_p``: posterior standard deviation along the local axes, N;

then ``tip_x, tip_y, tip_z`` (m, global), ``converged`` (integer 1/0),
``iterations`` (integer), ``cost``, ``p_value`` (chi-square p-value of the fit) and
``status_code`` (integer, the index of the status in :data:`STATUSES`); in CSV also
``status`` (one of :data:`STATUSES`) and ``detail`` (missing or worst sensors, the
error message, corrupt cells). The CSV output is plain CSV (``pandas.read_csv``
reads it, ``converged``/``iterations``/``status_code`` as integers); its metadata
file ``<out>-metadata.json`` (:mod:`rdsr.logs.csv_log`) gives every column's unit,
the estimator settings and ``complete`` (false in a partial output).

``status`` is ``ok`` only when the row's estimate is ``ok``
(:attr:`rdsr.Estimate.status`); a row without an estimate is ``not_estimated``
(missing actuator values, no sensor value) or ``error`` (bad input, unobservable
force directions), one that reached no verified minimum ``not_converged``. A row a
lenient reader flagged ``BAD_TIME`` (no usable time: a comment or quoted line, a
duplicate or earlier timestamp) is ``error`` and not estimated; the MCAP output,
whose rows live on a time axis, leaves such rows out (:attr:`BatchSummary.unplaced`).

The output is written to a temporary file and put in place when complete (an output
that is the input is refused). Ctrl-C (:class:`KeyboardInterrupt`) keeps the rows
estimated so far in :func:`rdsr._atomic.partial_path` (``est.partial.csv``), marked
``complete: false`` (CSV metadata file; MCAP metadata record ``rdsr.run``), and raises
:class:`EstimateInterrupted`; the output file itself is left as it was.
"""

from __future__ import annotations

import contextlib
import csv
import json
import math
import os
import signal
import sys
import threading
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Union

import numpy as np
from numpy.typing import NDArray

from rdsr._atomic import AtomicFile, OutputError, partial_path, same_file
from rdsr._core import ConvergenceError
from rdsr.calibration import Calibration
from rdsr.estimation import Estimator, Tracker
from rdsr.logs import LogData, LogReader, McapLogWriter, RowStatus, read_log
from rdsr.logs.csv_log import csv_metadata, write_metadata
from rdsr.logs.formats import recorded_start
from rdsr.logs.schema import FORMAT
from rdsr.model import Model

PathLike = Union[str, "os.PathLike[str]"]

__all__ = [
    "STATUSES",
    "BatchSummary",
    "EstimateInterrupted",
    "estimate_log",
    "log_rows",
    "output_fields",
    "point_label",
]

#: Row statuses: the estimate's own (:attr:`rdsr.Estimate.status`) and two for rows
#: without an estimate. ``status_code`` is the index in this tuple.
STATUSES = (
    "ok",
    "misfit",
    "unobservable",
    "bound_active",
    "not_converged",
    "not_estimated",
    "error",
)


def point_label(at: float | str, model: Model) -> str:
    """Column label of a force point: ``tip`` or its arc length in m (``0.16``)."""
    if isinstance(at, str):
        return at
    if abs(float(at) - model.length) < 1e-12:
        return "tip"
    return f"{float(at):g}"


def output_fields(labels: Sequence[str]) -> list[str]:
    """Numeric output fields for force points with the given labels."""
    fields: list[str] = []
    for p in labels:
        fields += [f"fx_{p}", f"fy_{p}", f"fz_{p}"]
        fields += [f"fxl_{p}", f"fyl_{p}", f"fzl_{p}"]
        fields += [f"sxl_{p}", f"syl_{p}", f"szl_{p}"]
    return [
        *fields,
        "tip_x",
        "tip_y",
        "tip_z",
        "converged",
        "iterations",
        "cost",
        "p_value",
        "status_code",
    ]


@dataclass(frozen=True)
class BatchSummary:
    """What :func:`estimate_log` did.

    Attributes:
        rows: input rows = output rows.
        failures: rows without a converged estimate (``not_estimated``, ``error``,
            ``not_converged``).
        seconds: wall time of the whole run, s.
        rows_per_second: ``rows / seconds``.
        force_rmse: RMS of the force error over ``ok`` rows with truth, N (all
            points and components), or ``None`` without truth columns.
        truth_rows: rows that entered ``force_rmse``.
        status_counts: rows per status (every entry of :data:`STATUSES`).
        unplaced: rows without a usable time, left out of an MCAP output (0 for CSV).
    """

    rows: int
    failures: int
    seconds: float
    rows_per_second: float
    force_rmse: float | None
    truth_rows: int
    status_counts: dict[str, int] = field(default_factory=dict)
    unplaced: int = 0

    def __str__(self) -> str:
        rmse = "n/a (no truth columns)" if self.force_rmse is None else f"{self.force_rmse:.4f} N"
        counts = ", ".join(f"{k} {self.status_counts.get(k, 0)}" for k in STATUSES)
        return (
            f"rows {self.rows}, failures {self.failures}, {self.seconds:.2f} s "
            f"({self.rows_per_second:.0f} rows/s), force RMSE {rmse} over {self.truth_rows} rows"
            f"; status: {counts}"
            + (
                f"; {self.unplaced} rows without a usable time not in the MCAP output"
                if self.unplaced
                else ""
            )
        )


class EstimateInterrupted(KeyboardInterrupt):
    """:func:`estimate_log` was interrupted (Ctrl-C); the rows estimated so far are kept.

    Attributes:
        partial: the partial output (:func:`rdsr._atomic.partial_path` of ``out``), or
            ``None`` if no row was estimated.
        rows: rows in the partial output.
    """

    def __init__(self, partial: os.PathLike[str] | None, rows: int) -> None:
        where = f"{rows} rows estimated so far kept in {partial}" if partial else "no row kept"
        super().__init__(f"interrupted; {where}")
        self.partial = partial
        self.rows = rows

    def __reduce__(self) -> tuple[Any, ...]:
        # pickles (a worker process reports it to rdsr.parallel_logs) with its fields
        return (EstimateInterrupted, (self.partial, self.rows))


#: Unit (``""``: none, ``"1"``: dimensionless) and meaning of an output column by prefix.
_OUTPUT_UNITS = {
    "f": ("N", "force, global frame"),
    "s": ("N", "posterior standard deviation along the local axis"),
    "tip": ("m", "tip position, global frame"),
}
_OUTPUT_TEXT = {
    "t": ("s", "time of the input row"),
    "converged": ("", "1 if the estimate converged, else 0 (integer)"),
    "iterations": ("", "estimator iterations (integer)"),
    "cost": ("1", "weighted least-squares cost"),
    "p_value": ("1", "chi-square p-value of the fit"),
    "status_code": ("", "index of status in " + ",".join(STATUSES)),
    "status": ("", "row status: " + ", ".join(STATUSES)),
    "detail": ("", "why a row is not ok (missing, worst or corrupt cells, errors)"),
}


def _output_column(name: str) -> tuple[str, str, str]:
    if name in _OUTPUT_TEXT:
        return (name, *_OUTPUT_TEXT[name])
    if name.startswith("tip_"):
        unit, text = _OUTPUT_UNITS["tip"]
        return name, unit, f"{text}, {name[4]}"
    head, _, point = name.partition("_")
    unit, text = _OUTPUT_UNITS[head[0]]
    if head.endswith("l") and head[0] == "f":
        text = "force, local frame of the point"
    return name, unit, f"{text}, axis {head[1]}, point {point}"


_INTEGER_FIELDS = frozenset({"converged", "iterations", "status_code"})


@contextlib.contextmanager
def _ctrl_c_deferred() -> Iterator[None]:
    """Holds a Ctrl-C (SIGINT) that arrives inside the block until the block ends, so
    that a chunk's rows are written and counted as one: an interrupt in the middle of
    a write would leave rows in the output that its row count (the partial output's
    metadata) does not include. Only the main thread receives signals; elsewhere the
    block runs as it is."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    held: list[Any] = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: held.append(frame))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
        if held and callable(previous):
            previous(signal.SIGINT, held[0])


class _Output:
    """CSV or MCAP output of estimate rows, put in place (or kept as partial) at the end."""

    def __init__(
        self,
        path: PathLike,
        fields: list[str],
        schema: Any,
        about: dict[str, Any],
        offset_ns: int = 0,
        scene: Any = None,
    ) -> None:
        self.fields = fields
        self.path = os.fspath(path)
        self.about = about
        self.rows = 0
        self.unplaced = 0
        self.mcap = self.path.endswith(".mcap")
        if self.mcap:
            self._w: Any = McapLogWriter(
                path, schema, estimate_fields=fields, time_offset_ns=offset_ns, scene=scene
            )
        else:
            self._out = AtomicFile(path, "w", encoding="utf-8", newline="")
            self._w = csv.writer(self._out.file)
            self._w.writerow(["t", *fields, "status", "detail"])

    def write(
        self,
        chunk: LogData,
        rows: list[tuple[float, dict[str, float], str, str]],
        estimates: list[Any] | None = None,
    ) -> None:
        with _ctrl_c_deferred():
            self._write(chunk, rows, estimates)

    def _write(
        self,
        chunk: LogData,
        rows: list[tuple[float, dict[str, float], str, str]],
        estimates: list[Any] | None,
    ) -> None:
        if self.mcap:
            ests = estimates if estimates is not None else [None] * len(rows)
            placed = (chunk.reading_flags & int(RowStatus.BAD_TIME)) == 0
            if not placed.all():
                chunk = chunk.select(placed)
                rows = [r for r, ok in zip(rows, placed) if ok]
                ests = [e for e, ok in zip(ests, placed) if ok]
                self.unplaced += int((~placed).sum())
            self._w.write(chunk)
            for (t, values, status, _), est in zip(rows, ests):
                self._w.write_estimate(t, values, est, status)
        else:
            fmt = [
                (lambda v: str(int(v))) if f in _INTEGER_FIELDS else (lambda v: repr(float(v)))
                for f in self.fields
            ]
            self._w.writerows(
                [repr(t), *(g(values[f]) for g, f in zip(fmt, self.fields)), status, detail]
                for t, values, status, detail in rows
            )
        self.rows += len(rows)

    def close(self, complete: bool = True) -> str:
        """Puts the output in place (``complete``) or at its partial path; returns the path."""
        target = self.path if complete else os.fspath(partial_path(self.path))
        run = {"complete": complete, "rows": self.rows}
        if self.mcap:
            self._w._out.target = Path(target)
            self._w.add_metadata("rdsr.run", {k: json.dumps(v) for k, v in run.items()})
            self._w.close()
        else:
            self._out.target = Path(target)
            self._out.commit()
            cols = [_output_column(c) for c in ["t", *self.fields, "status", "detail"]]
            rdsr = {"format": FORMAT + " estimate", **run, **self.about}
            write_metadata(target, csv_metadata(target, cols, rdsr))
        return target

    def abort(self) -> None:
        if self.mcap:
            self._w.abort()
        else:
            self._out.discard()


def log_rows(path: PathLike) -> int | None:
    """The number of rows of a log, cheaply (for a progress total), or ``None`` if unknown:
    a CSV file's data lines (lines after the header, blank lines included), an MCAP
    file's ``/rdsr/actuators`` message count from its summary."""
    p = os.fspath(path)
    try:
        if p.endswith(".csv"):
            with open(p, "rb") as f:
                lines = header = 0
                for block in iter(lambda: f.read(1 << 20), b""):
                    lines += block.count(b"\n")
                    if not header:
                        f_head = block.split(b"\n")
                        for k, line in enumerate(f_head[:-1]):
                            if line.strip() and not line.lstrip().startswith(b"#"):
                                header = k + 1
                                break
            return max(0, lines - header)
        if p.endswith(".mcap"):
            from mcap.reader import make_reader

            from rdsr.logs import TOPIC_ACTUATORS

            with open(p, "rb") as f:
                summary = make_reader(f).get_summary()
            if summary is None or summary.statistics is None:
                return None
            counts = summary.statistics.channel_message_counts
            for cid, ch in summary.channels.items():
                if ch.topic == TOPIC_ACTUATORS:
                    return int(counts.get(cid, 0))
    except Exception:  # a progress total is a nicety: the reader reports real errors
        return None
    return None


def estimate_log(
    model: Model,
    log: PathLike | LogReader,
    out: PathLike,
    *,
    calibration: Calibration | None = None,
    force_points: Sequence[float | str] = ("tip",),
    sensor_sigma: float = 5e-4,
    actuator_sigma: float | None = None,
    force_prior_sigma: float | None = None,
    force_model: str = "free",
    chunk_rows: int = 1000,
    actuators: str | None = None,
    sensors: str | None = None,
    progress: Callable[[int, int], None] | None = None,
    start_time: float | None = None,
    foxglove: bool = True,
    force_scale: float = 0.02,
    stop: Callable[[], bool] | None = None,
) -> BatchSummary:
    """Estimates every row of a log and writes one output row per input row.

    Args:
        model: the robot.
        log: input log, ``.csv`` or ``.mcap`` (:func:`rdsr.logs.read_log`), or a
            :class:`rdsr.logs.LogReader` (e.g. a ROS 2 bag: :func:`rdsr.logs.read_rosbag2`).
        out: output file, ``.csv`` or ``.mcap`` (then the input rows are copied too,
            and with ``foxglove`` the shape and forces as Foxglove scenes,
            :mod:`rdsr.logs.foxglove`); replaced when the run completes (the command
            line asks for ``--force``).
        calibration: resistance-to-length calibration; needed for resistance logs.
        force_points: arc lengths in m or ``"tip"``.
        sensor_sigma, actuator_sigma, force_prior_sigma, force_model: as for
            :class:`rdsr.Estimator`.
        chunk_rows: rows read at a time (memory bound for logs larger than memory).
        actuators, sensors: override the log's declared column kinds.
            (``chunk_rows``, ``actuators`` and ``sensors`` are the reader's own when
            ``log`` is a :class:`rdsr.logs.LogReader`.)
        progress: called as ``progress(rows_done, failures)`` after every chunk.
        start_time: wall-clock time of ``t = 0``, s since the Unix epoch, for the MCAP
            output's log times (default: a CSV log's ``# start:`` comment, else the log's
            own times, as for ROS 2 bags, whose ``t`` is already epoch time); rounded to
            the microsecond.
        foxglove: in MCAP output, also the ``foxglove.SceneUpdate`` and
            ``foxglove.FrameTransforms`` channels.
        force_scale: their force arrows' length per newton, m/N.
        stop: asked before every row; ``True`` stops the run as Ctrl-C does (the rows
            so far kept in the partial output, :class:`EstimateInterrupted`). A worker
            process sets it from its SIGINT handler (:mod:`rdsr.parallel_logs`).

    Returns:
        The :class:`BatchSummary`.

    Raises:
        OutputError: ``out`` (or its partial path) is the log itself (also through a link).
        EstimateInterrupted: on Ctrl-C, after keeping the rows estimated so far.
    """
    log_path = log.path if isinstance(log, LogReader) else log
    for target in (out, partial_path(out)):
        if same_file(target, log_path):
            raise OutputError(
                f"out {os.fspath(out)}: {os.fspath(target)} is the input log "
                f"{os.fspath(log_path)}; writing it would destroy the input"
            )
    t0 = time.perf_counter()
    labels = [point_label(p, model) for p in force_points]
    fields = output_fields(labels)
    settings = {
        "force_points": tuple(force_points),
        "sensor_sigma": sensor_sigma,
        "actuator_sigma": actuator_sigma,
        "force_prior_sigma": force_prior_sigma,
        "force_model": force_model,
    }
    trackers: dict[tuple[int, ...], Tracker] = {}

    def tracker_for(missing: tuple[int, ...]) -> Tracker:
        if missing not in trackers:
            mask = None
            if missing:
                mask = np.ones(len(model.sensor_names), dtype=bool)
                mask[list(missing)] = False
            trackers[missing] = Tracker(Estimator(model, sensor_mask=mask, **settings))
        return trackers[missing]

    tracker_for(())  # bad settings (force points, sigmas) raise here, before any output
    rows = failures = truth_rows = 0
    counts = dict.fromkeys(STATUSES, 0)
    sq_err = 0.0
    n_err = 0
    if isinstance(log, LogReader):
        reader = log
    else:
        lenient = {"bad_cells": "nan"} if os.fspath(log).endswith(".csv") else {}
        reader = read_log(
            log, model, chunk_rows=chunk_rows, actuators=actuators, sensors=sensors, **lenient
        )
    row0 = 0
    about = {
        "robot": model.name,
        "basis": model.basis,
        "log": os.path.basename(os.fspath(log_path)),
        "force_points": labels,
        "sensor_sigma_m": sensor_sigma,
        "actuator_sigma_m": actuator_sigma,
        "force_prior_sigma_N": force_prior_sigma,
        "force_model": force_model,
    }
    try:
        if start_time is None and not isinstance(log, LogReader):
            start_time = recorded_start(log)
        offset_ns = _offset_ns(start_time)
        scene = None
        if foxglove and os.fspath(out).endswith(".mcap"):
            from rdsr.logs.foxglove import FoxgloveScene

            scene = FoxgloveScene(model, labels, force_scale)
        output = _Output(out, fields, reader.schema, about, offset_ns, scene)
    except BaseException:
        reader.close()
        raise
    out_rows: list[tuple[float, dict[str, float], str, str]] = []
    estimates: list[Any] = []
    chunk: LogData | None = None
    try:
        for chunk in reader:
            out_rows = []
            estimates = []
            ya_all = chunk.actuator_length_changes(model)
            ys_all = chunk.sensor_length_changes(calibration)
            truth = _truth(chunk, labels)
            flags = chunk.reading_flags
            for i in range(len(chunk)):
                if stop is not None and stop():
                    raise KeyboardInterrupt
                e = None
                values = dict.fromkeys(fields, math.nan)
                values["converged"] = 0.0
                values["iterations"] = 0.0
                ya, ys = ya_all[i], ys_all[i]
                bad_a = [model.actuator_names[k] for k in np.flatnonzero(~np.isfinite(ya))]
                missing = tuple(int(k) for k in np.flatnonzero(~np.isfinite(ys)))
                corrupt = reader.bad_cells.get(row0 + i)
                notes: list[str] = []
                if flags[i] & RowStatus.BAD_TIME:
                    status = "error"
                    notes.append("bad row, not estimated")
                elif bad_a:
                    status = "not_estimated"
                    notes.append("missing actuator values " + ",".join(bad_a))
                elif len(missing) == len(ys):
                    status = "not_estimated"
                    notes.append("no sensor value")
                else:
                    if missing:
                        names = ",".join(model.sensor_names[k] for k in missing)
                        notes.append("without sensors " + names)
                    try:
                        e = tracker_for(missing).update(ya, np.where(np.isfinite(ys), ys, 0.0))
                        _fill(values, e, labels)
                        status = e.status
                        if status != "ok":
                            notes.append(_explain(e))
                    except ConvergenceError as err:
                        status = "not_converged"
                        e = getattr(err, "estimate", None)
                        if e is not None:
                            _fill(values, e, labels)
                        notes.append(f"{type(err).__name__}: {err}")
                    except (ValueError, RuntimeError) as err:
                        status = "error"
                        notes.append(f"{type(err).__name__}: {err}")
                if corrupt:
                    notes.append("corrupt row: " + "; ".join(corrupt))
                counts[status] += 1
                values["status_code"] = float(STATUSES.index(status))
                if status in ("not_estimated", "error", "not_converged"):
                    failures += 1
                elif status == "ok" and truth is not None and np.all(np.isfinite(truth[i])):
                    est = np.array([[values[f"f{c}_{p}"] for c in "xyz"] for p in labels])
                    sq_err += float(np.sum((est - truth[i]) ** 2))
                    n_err += est.size
                    truth_rows += 1
                detail = "; ".join(notes).replace("\n", " ")
                out_rows.append((float(chunk.t[i]), values, status, detail))
                estimates.append(None if status in _NO_ESTIMATE else e)
            done, out_rows = out_rows, []
            output.write(chunk, done, estimates)
            rows += len(chunk)
            row0 += len(chunk)
            if progress is not None:
                progress(rows, failures)
    except KeyboardInterrupt:
        reader.close()
        kept: str | None = None
        try:
            if out_rows and chunk is not None:  # the estimated rows of the current chunk
                output.write(chunk.select(slice(0, len(out_rows))), out_rows, estimates)
            if output.rows:
                kept = output.close(complete=False)
            else:
                output.abort()
        except BaseException:
            output.abort()
            raise EstimateInterrupted(None, 0) from None
        raise EstimateInterrupted(None if kept is None else Path(kept), output.rows) from None
    except BaseException:
        reader.close()
        output.abort()
        raise
    reader.close()
    output.close()
    seconds = time.perf_counter() - t0
    rmse = math.sqrt(sq_err / n_err) if n_err else None
    rate = rows / seconds if seconds > 0 else 0.0
    return BatchSummary(rows, failures, seconds, rate, rmse, truth_rows, counts, output.unplaced)


#: Statuses whose row has no estimate to draw (a not-converged one is not drawn either).
_NO_ESTIMATE = ("not_converged", "not_estimated", "error")


def _offset_ns(start_time: float | None) -> int:
    """``start_time`` (s since the epoch) as ns, rounded to the microsecond (a float of
    ~1.8e9 s resolves 0.24 us, so finer digits would be noise); 0 for None."""
    if start_time is None:
        return 0
    if isinstance(start_time, bool) or not isinstance(start_time, (int, float)):
        raise TypeError(f"start_time: expected seconds since the epoch, got {start_time!r}")
    if not (math.isfinite(start_time) and start_time >= 0.0):
        raise ValueError(f"start_time: expected finite seconds >= 0 since 1970, got {start_time}")
    return round(start_time * 1e6) * 1000


def _truth(chunk: LogData, labels: list[str]) -> NDArray[np.float64] | None:
    """Truth forces (n, k, 3) for the estimated points, or None if the log has none."""
    if chunk.forces is None:
        return None
    points = list(chunk.schema.force_points)
    if not all(p in points for p in labels):
        return None
    idx = [points.index(p) for p in labels]
    return np.asarray(chunk.forces)[:, idx, :]


def _explain(e: Any) -> str:
    """Why an estimate is not ``ok``, for the ``detail`` column."""
    if e.status == "misfit":
        worst = ", ".join(
            f"{n} ({e.normalized_residuals[k]:.3g} sigma)"
            for n, k in zip(e.worst_sensor_names, e.worst_sensors)
        )
        return f"misfit: chi2 {e.chi2:.4g} on {e.degrees_of_freedom} dof, worst sensors {worst}"
    if e.status == "unobservable":
        return f"{len(e.unobservable_directions)} force direction(s) from the prior only"
    return str(e.status)


def _fill(values: dict[str, float], e: Any, labels: list[str]) -> None:
    for k, p in enumerate(labels):
        for c, axis in enumerate("xyz"):
            values[f"f{axis}_{p}"] = float(e.forces[k][c])
            values[f"f{axis}l_{p}"] = float(e.forces_local[k][c])
            values[f"s{axis}l_{p}"] = float(e.force_std_local[k][c])
    tip = e.solution.tip_position
    values["tip_x"], values["tip_y"], values["tip_z"] = (float(v) for v in tip)
    values["converged"] = 1.0 if e.converged else 0.0
    values["iterations"] = float(e.iterations)
    values["cost"] = float(e.cost)
    values["p_value"] = float(e.p_value)


def print_progress(total: int | None = None) -> Callable[[int, int], None]:
    """A progress callback printing ``rows [/ total], failures`` on one stderr line."""

    def report(done: int, failures: int) -> None:
        of = f"/{total}" if total else ""
        sys.stderr.write(f"\r  {done}{of} rows, {failures} failures")
        sys.stderr.flush()

    return report
