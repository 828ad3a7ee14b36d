"""Several logs at once, one worker process per log (every core).

:func:`estimate_logs` runs :func:`rdsr.batch.estimate_log` on each log in a pool of
worker processes (by default one per core; any :class:`concurrent.futures.Executor`,
e.g. a Dask ``Client.get_executor()``, may be given instead). Each worker has its own
:class:`rdsr.Tracker`, so every log is estimated exactly as a run of its own would
estimate it: the outputs are identical, row for row, to one-at-a-time runs.

A log is a path (``.csv``, ``.mcap``) or a zero-argument callable that opens it in
the worker (for example ``functools.partial(rdsr.logs.read_rosbag2, folder, model,
...)``; it must be picklable). Ctrl-C stops every worker: each log that was being
estimated keeps its rows so far in its partial output (as :func:`estimate_log`
does), logs not started are not written, and :class:`LogsInterrupted` says which is
which. A log that fails (bad input, an output error) does not stop the others: its
:class:`LogResult` carries the error.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
from collections.abc import Callable, Sequence
from concurrent.futures import Executor, Future, ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Union

from rdsr.batch import BatchSummary, EstimateInterrupted, estimate_log
from rdsr.logs import LogReader
from rdsr.model import Model

PathLike = Union[str, "os.PathLike[str]"]
#: A log: a path, or a picklable zero-argument callable returning a LogReader.
LogSource = Union[PathLike, Callable[[], LogReader]]

__all__ = ["LogResult", "LogsInterrupted", "default_jobs", "estimate_logs", "output_path"]


@dataclass(frozen=True)
class LogResult:
    """What happened to one log of :func:`estimate_logs`.

    Attributes:
        log: the log as given (its path, or ``repr`` of a callable source).
        out: the output path.
        summary: the run's :class:`rdsr.batch.BatchSummary`, or ``None`` when it failed
            or was interrupted.
        error: the exception that stopped this log (``None`` on success); an
            :class:`rdsr.batch.EstimateInterrupted` when Ctrl-C stopped it (its
            ``partial`` and ``rows`` say what was kept).
        started: whether a worker started on the log (``False``: cancelled by Ctrl-C
            before it began; nothing was written).
    """

    log: str
    out: str
    summary: BatchSummary | None
    error: BaseException | None = None
    started: bool = True

    @property
    def ok(self) -> bool:
        """The log was estimated to the end (its rows may still include failures)."""
        return self.summary is not None


class LogsInterrupted(KeyboardInterrupt):
    """Ctrl-C stopped :func:`estimate_logs`; ``results`` says what each log kept.

    Attributes:
        results: one :class:`LogResult` per log, in input order.
    """

    def __init__(self, results: Sequence[LogResult]) -> None:
        self.results = list(results)
        done = sum(r.ok for r in self.results)
        partial = [r for r in self.results if isinstance(r.error, EstimateInterrupted)]
        rows = sum(r.error.rows for r in partial if isinstance(r.error, EstimateInterrupted))
        untouched = sum(not r.started for r in self.results)
        super().__init__(
            f"interrupted; {done} of {len(self.results)} logs complete, {len(partial)} partial "
            f"({rows} rows kept in their .partial outputs), {untouched} not started"
        )

    def __reduce__(self) -> tuple[Any, ...]:
        return (LogsInterrupted, (self.results,))


def default_jobs() -> int:
    """Worker processes by default: the cores this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def output_path(log: PathLike, out_dir: PathLike, suffix: str = ".csv") -> Path:
    """The output of ``log`` in ``out_dir``: ``<stem>.estimate<suffix>``.

    Args:
        log: input log path (a file, or a rosbag2 folder).
        out_dir: output folder.
        suffix: ``".csv"`` or ``".mcap"``.
    """
    if suffix not in (".csv", ".mcap"):
        raise ValueError(f"suffix: expected '.csv' or '.mcap', got {suffix!r}")
    name = Path(os.fspath(log).rstrip("/\\")).name
    stem = name.rsplit(".", 1)[0] if "." in name else name
    return Path(out_dir) / f"{stem}.estimate{suffix}"


def _label(log: LogSource) -> str:
    return repr(log) if callable(log) else os.fspath(log)


# SIGINT in a worker only sets a flag, and only while a log is being estimated;
# estimate_log asks for it before every row and stops there as on Ctrl-C (keeping its
# partial output). No exception is raised asynchronously, wherever the worker is (in
# the pool's queue reads, in the extension, in a file write), so nothing is lost or
# printed, and a repeated Ctrl-C is harmless. The parent's event (set on its own
# Ctrl-C) is asked in the same place, for a SIGINT that reached the parent alone.
_worker: dict[str, Any] = {"in_task": False, "stop": False, "stopping": None}


class _NotStarted(Exception):
    """A log a worker took from the queue after Ctrl-C: not estimated, nothing written."""


def _on_sigint(signum: int, frame: object) -> None:
    if _worker["in_task"]:
        _worker["stop"] = True


def _stop_requested() -> bool:
    stopping = _worker["stopping"]
    return bool(_worker["stop"] or (stopping is not None and stopping.is_set()))


def _init_worker(stopping: Any) -> None:
    _worker["stopping"] = stopping  # set by the parent on Ctrl-C
    signal.signal(signal.SIGINT, _on_sigint)


def _estimate_one(model: Model, log: LogSource, out: str, options: dict[str, Any]) -> BatchSummary:
    if _stop_requested():
        raise _NotStarted(out)
    _worker["stop"] = False
    _worker["in_task"] = True
    try:
        source = log() if callable(log) else log
        return estimate_log(model, source, out, stop=_stop_requested, **options)
    finally:
        _worker["in_task"] = False


def estimate_logs(
    model: Model,
    logs: Sequence[LogSource],
    outs: Sequence[PathLike],
    *,
    jobs: int | None = None,
    executor: Executor | None = None,
    on_done: Callable[[LogResult], None] | None = None,
    **options: Any,
) -> list[LogResult]:
    """Estimates every row of several logs, one log per worker process.

    Args:
        model: the robot (pickled to each worker).
        logs: the logs: paths (``.csv``, ``.mcap``) or picklable zero-argument callables
            returning a :class:`rdsr.logs.LogReader` (opened in the worker).
        outs: one output path per log (``.csv`` or ``.mcap``), all different.
        jobs: worker processes (default :func:`default_jobs`, never more than the logs);
            ``1`` runs the logs one after another in this process.
        executor: run the logs on this executor instead (e.g. a Dask
            ``Client.get_executor()``); ``jobs`` is then ignored and Ctrl-C handling is
            the executor's.
        on_done: called with each :class:`LogResult` as its log finishes (in completion
            order), e.g. to advance a progress bar.
        **options: the keyword arguments of :func:`rdsr.batch.estimate_log`
            (``calibration``, ``force_points``, ``sensor_sigma``, ...; not ``progress``).

    Returns:
        One :class:`LogResult` per log, in input order.

    Raises:
        ValueError: no logs, ``outs`` of another length, two logs with one output, or a
            bad ``jobs``; nothing is started.
        LogsInterrupted: on Ctrl-C, after every worker stopped (partial outputs kept).
    """
    if not logs:
        raise ValueError("logs: expected at least one log, got none")
    if len(outs) != len(logs):
        raise ValueError(f"outs: expected one output per log ({len(logs)}), got {len(outs)}")
    resolved = [os.path.realpath(os.fspath(o)) for o in outs]
    for i, o in enumerate(resolved):
        if o in resolved[:i]:
            j = resolved.index(o)
            raise ValueError(
                f"outs: logs {_label(logs[j])} and {_label(logs[i])} would both be written "
                f"to {os.fspath(outs[i])}"
            )
    for name in ("progress", "stop"):
        if name in options:
            raise ValueError(f"{name}: not available for several logs; use on_done")
    if jobs is not None and (isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1):
        raise ValueError(f"jobs: expected an integer >= 1, got {jobs!r}")
    n_jobs = min(len(logs), default_jobs() if jobs is None else jobs)
    outs_s = [os.fspath(o) for o in outs]

    def finish(i: int, summary: BatchSummary | None, error: BaseException | None) -> LogResult:
        r = LogResult(_label(logs[i]), outs_s[i], summary, error)
        if on_done is not None:
            on_done(r)
        return r

    if executor is None and n_jobs == 1:
        results: list[LogResult] = []
        for i, log in enumerate(logs):
            try:
                summary = _estimate_one(model, log, outs_s[i], options)
            except KeyboardInterrupt as e:
                results.append(LogResult(_label(logs[i]), outs_s[i], None, e))
                results += [
                    LogResult(_label(lg), outs_s[k], None, None, started=False)
                    for k, lg in enumerate(logs[i + 1 :], start=i + 1)
                ]
                raise LogsInterrupted(results) from None
            except Exception as e:
                results.append(finish(i, None, e))
            else:
                results.append(finish(i, summary, None))
        return results

    own = executor is None
    # spawn, not fork: the parent may hold rayon's worker threads (Model.solve_many)
    context = multiprocessing.get_context("spawn")
    stopping = context.Event() if own else None
    pool: Executor = executor or ProcessPoolExecutor(
        max_workers=n_jobs, mp_context=context, initializer=_init_worker, initargs=(stopping,)
    )
    futures: list[Future[BatchSummary]] = []
    out: list[LogResult | None] = [None] * len(logs)
    try:
        futures = [
            pool.submit(_estimate_one, model, log, outs_s[i], options) for i, log in enumerate(logs)
        ]
        index = {id(f): i for i, f in enumerate(futures)}
        for f in as_completed(futures):
            i = index[id(f)]
            err = f.exception()
            out[i] = finish(i, None if err is not None else f.result(), err)
    except KeyboardInterrupt:
        if not own:
            raise
        # The event stops every running log at its next row (it writes its partial
        # output and returns EstimateInterrupted), also when the SIGINT reached this
        # process alone, and keeps a log already queued to a worker from starting.
        if stopping is not None:
            stopping.set()
        for f in futures:
            f.cancel()
        pool.shutdown(wait=True, cancel_futures=True)
        for i, f in enumerate(futures):
            if out[i] is not None:
                continue
            if f.cancelled() or isinstance(f.exception(), _NotStarted):
                out[i] = LogResult(_label(logs[i]), outs_s[i], None, None, started=False)
            else:
                err = f.exception()
                out[i] = LogResult(
                    _label(logs[i]), outs_s[i], None if err is not None else f.result(), err
                )
        for i in range(len(logs)):  # never submitted
            if out[i] is None:
                out[i] = LogResult(_label(logs[i]), outs_s[i], None, None, started=False)
        raise LogsInterrupted([r for r in out if r is not None]) from None
    finally:
        if own:
            pool.shutdown(wait=True)
    return [r for r in out if r is not None]
