"""Reading a log by its file's format, and reading a whole log at once."""

from __future__ import annotations

import os
from typing import Any

from rdsr.logs.csv_log import read_csv
from rdsr.logs.data import LogData
from rdsr.logs.mcap_log import read_mcap
from rdsr.logs.reader import LogReader
from rdsr.logs.schema import PathLike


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
