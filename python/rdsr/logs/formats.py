"""Reading a log by its file's format, and reading a whole log at once."""

from __future__ import annotations

import json
import math
import os
from datetime import datetime
from typing import Any

from rdsr.logs.csv_log import metadata_path, read_csv
from rdsr.logs.data import LogData
from rdsr.logs.mcap_log import read_mcap
from rdsr.logs.reader import LogReader
from rdsr.logs.schema import LogError, PathLike


def read_log(path: PathLike, robot: Any, chunk_rows: int = 10_000, **kwargs: Any) -> LogReader:
    """:func:`read_csv` for ``*.csv``, :func:`read_mcap` for ``*.mcap``."""
    ext = os.path.splitext(os.fspath(path))[1].lower()
    if ext == ".csv":
        return read_csv(path, robot, chunk_rows=chunk_rows, **kwargs)
    if ext == ".mcap":
        return read_mcap(path, robot, chunk_rows=chunk_rows, **kwargs)
    raise ValueError(f"{os.fspath(path)}: unknown log type {ext!r}; expected .csv or .mcap")


def read_all(source: LogReader | PathLike, robot: Any = None, **kwargs: Any) -> LogData:
    """A whole log as one :class:`LogData`: from a reader, or a path (and robot)."""
    if isinstance(source, LogReader):
        with source:
            return source.read_all()
    if robot is None:
        raise ValueError("read_all: reading a path needs the robot (model or robot file)")
    with read_log(source, robot, **kwargs) as reader:
        return reader.read_all()


def parse_start_time(text: str, where: str = "start time") -> float:
    """Seconds since the Unix epoch of ``text``: ISO 8601 with a time zone
    (``2026-12-15T06:00:00.25Z``, ``...+01:00``) or a number of seconds."""
    text = text.strip()
    try:
        value = float(text)
    except ValueError:
        value = None
    if value is None:
        try:
            when = datetime.fromisoformat(text[:-1] + "+00:00" if text.endswith("Z") else text)
        except ValueError:
            raise LogError(
                f"{where}: {text!r} is neither ISO 8601 (2026-12-15T06:00:00Z) nor seconds "
                "since 1970"
            ) from None
        if when.tzinfo is None:
            raise LogError(f"{where}: {text!r} has no time zone (add Z for UTC)")
        value = when.timestamp()
    if not (math.isfinite(value) and value >= 0.0):
        raise LogError(f"{where}: {text!r} is not a time after 1970")
    return value


def recorded_start(path: PathLike) -> float | None:
    """The ``# start: <time>`` comment of a CSV log (before its header), else the
    ``"start"`` entry of its metadata file's ``"rdsr"`` object, s since the epoch.

    A CSV log with relative times (``t`` from 0) records the wall-clock time of
    ``t = 0`` this way; ``None`` for other files or without the comment.
    """
    path = os.fspath(path)
    if not path.lower().endswith(".csv"):
        return None
    with open(path, encoding="utf-8", errors="replace") as f:
        for n, line in enumerate(f, start=1):
            body = line.strip()
            if not body:
                continue
            if not body.startswith("#"):
                break
            key, sep, value = body[1:].partition(":")
            if sep and key.strip().lower() == "start":
                return parse_start_time(value, f"{path}: line {n}: '# start:'")
    # Else the log's metadata file (rdsr.logs.csv_log): its "rdsr" entry "start".
    meta = metadata_path(path)
    if meta.is_file():
        try:
            start = json.loads(meta.read_bytes()).get("rdsr", {}).get("start")
        except (OSError, ValueError, AttributeError):
            return None  # the reader reports a broken metadata file by name
        if start is not None:
            return parse_start_time(str(start), f"{meta}: rdsr.start")
    return None
