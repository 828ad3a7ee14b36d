"""Output files that never destroy what a user owns.

Every file rdsr writes (CSV, MCAP, PNG, JSON, TOML, Markdown) goes through
:class:`AtomicFile`: the bytes go to a hidden temporary file in the target's own
folder (same file system), which is flushed, synced and renamed onto the target
(:func:`os.replace`, atomic on POSIX and Windows) only when the writer finished.
A write that fails or is interrupted (Ctrl-C) removes the temporary file and
leaves an existing target byte for byte as it was.

:func:`check_output` is the guard the command line applies before any work: an
output that is one of the inputs (the same file, also through links) is always
refused, an existing file unless overwriting was asked for (``--force``).
"""

from __future__ import annotations

import abc
import contextlib
import os
import secrets
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import IO, Any, TypeVar, Union

PathLike = Union[str, "os.PathLike[str]"]

__all__ = [
    "AtomicFile",
    "OutputError",
    "atomic_write",
    "check_output",
    "partial_path",
    "same_file",
]


class OutputError(ValueError):
    """An output path is refused: it is an input, or it exists and overwriting was not asked."""


def same_file(a: PathLike, b: PathLike) -> bool:
    """Whether ``a`` and ``b`` name the same file (after links; False if either is absent)."""
    try:
        return os.path.samefile(a, b)
    except OSError:
        return os.path.realpath(a) == os.path.realpath(b)


def check_output(
    path: PathLike,
    *,
    inputs: Iterable[PathLike | None] = (),
    force: bool = False,
    flag: str = "--out",
) -> None:
    """Refuses an output that would destroy a file the user owns.

    Args:
        path: the output file.
        inputs: files the same run reads (``None`` entries are skipped).
        force: allow replacing an existing file (never an input).
        flag: the command-line option the path came from, for the message.

    Raises:
        OutputError: ``path`` is one of ``inputs``, a folder, or exists and not ``force``.
    """
    p = os.fspath(path)
    for i in inputs:
        if i is not None and same_file(p, i):
            raise OutputError(
                f"{flag} {p}: is the input {os.fspath(i)}; writing it would destroy the input"
            )
    if os.path.isdir(p):
        raise OutputError(f"{flag} {p}: is a folder, expected a file name")
    if os.path.lexists(p) and not force:
        raise OutputError(f"{flag} {p}: exists; pass --force to replace it")


def partial_path(path: PathLike) -> Path:
    """Where an interrupted run keeps its rows: ``est.csv`` -> ``est.partial.csv``."""
    p = Path(path)
    return p.with_name(f"{p.stem}.partial{p.suffix}")


class AtomicFile:
    """A temporary file beside ``path`` that replaces ``path`` on :meth:`commit`.

    Args:
        path: the target file; its folder must exist.
        mode: ``"w"`` (text) or ``"wb"`` (binary).
        encoding, newline: as for :func:`open` (text mode).

    Use as a context manager (commit on success, discard on any exception, Ctrl-C
    included) or call :meth:`commit` / :meth:`discard`. :attr:`target` may be changed
    before committing (an interrupted run commits to :func:`partial_path`). A new file
    gets the usual permissions (0666 less the umask); a replaced file keeps its mode.
    """

    def __init__(
        self,
        path: PathLike,
        mode: str = "w",
        *,
        encoding: str | None = None,
        newline: str | None = None,
    ) -> None:
        if mode not in ("w", "wb"):
            raise ValueError(f"mode: expected 'w' or 'wb', got {mode!r}")
        self.target = Path(path)
        folder = self.target.parent
        if not folder.is_dir():
            raise FileNotFoundError(f"{folder}: no such folder (for {self.target})")
        flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0)
        for _ in range(100):
            tmp = folder / f".{self.target.name}.{secrets.token_hex(4)}.tmp"
            try:
                fd = os.open(tmp, flags, 0o666)
                break
            except FileExistsError:
                continue
        else:  # pragma: no cover - 100 collisions of 32 random bits
            raise FileExistsError(f"{folder}: cannot create a temporary file")
        self.temp = tmp
        try:
            if mode == "wb":
                self.file: IO[Any] = os.fdopen(fd, "wb")
            else:
                self.file = os.fdopen(fd, "w", encoding=encoding or "utf-8", newline=newline)
        except BaseException:
            os.close(fd)
            tmp.unlink(missing_ok=True)
            raise
        self._done = False

    def commit(self) -> Path:
        """Flushes, syncs and renames the temporary file onto :attr:`target`; returns it."""
        if self._done:
            raise ValueError(f"{self.target}: already committed or discarded")
        try:
            self.file.flush()
            os.fsync(self.file.fileno())
            self.file.close()
            with contextlib.suppress(OSError):  # keep the mode of a file being replaced
                os.chmod(self.temp, os.stat(self.target).st_mode & 0o7777)
            os.replace(self.temp, self.target)
        except BaseException:
            self.discard()
            raise
        self._done = True
        return self.target

    def discard(self) -> None:
        """Removes the temporary file; the target stays as it was. Idempotent."""
        self._done = True
        with contextlib.suppress(OSError):
            self.file.close()
        with contextlib.suppress(OSError):
            self.temp.unlink(missing_ok=True)

    @property
    def done(self) -> bool:
        """Committed or discarded."""
        return self._done

    def __enter__(self) -> AtomicFile:
        return self

    def __exit__(self, exc_type: object, *exc: object) -> None:
        if exc_type is None and not self._done:
            self.commit()
        else:
            self.discard()


@contextlib.contextmanager
def atomic_write(
    path: PathLike, mode: str = "w", *, encoding: str | None = None, newline: str | None = None
) -> Iterator[IO[Any]]:
    """``with atomic_write(path) as f:`` writes ``f`` to ``path`` only if the block ends well."""
    with AtomicFile(path, mode, encoding=encoding, newline=newline) as a:
        yield a.file


_W = TypeVar("_W", bound="AtomicWriter")


class AtomicWriter(abc.ABC):
    """A writer over an :class:`AtomicFile` (``self._out``): :meth:`close` puts the
    file in place, :meth:`abort` drops it; as a context manager it closes when the
    block ends well and aborts when it raises, so the old file survives a failure."""

    _out: AtomicFile

    @abc.abstractmethod
    def close(self) -> None:
        """Finishes the file and puts it in place."""

    def abort(self) -> None:
        """Drops what was written; the file stays as it was."""
        self._out.discard()

    def __enter__(self: _W) -> _W:
        return self

    def __exit__(self, exc_type: object, *exc: object) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()
