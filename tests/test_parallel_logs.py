"""Several logs at once (rdsr.parallel_logs, ``rdsr estimate --log A B --out-dir D``):
outputs identical to one-at-a-time runs, every log's failure its own, Ctrl-C keeps
every running log's rows, bad arguments refused before any work."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import rdsr
from rdsr import logs
from rdsr.batch import EstimateInterrupted, estimate_log
from rdsr.logs import LogData
from rdsr.logs.csv_log import metadata_path
from rdsr.parallel_logs import LogsInterrupted, estimate_logs, output_path
from synthetic_logs import synthetic_log
from test_cli import rdsr_command, run

R0 = "100"  # ohm: the synthetic logs' rest resistance


@pytest.fixture(scope="module")
def three_logs(tmp_path_factory: pytest.TempPathFactory) -> tuple[list[Path], object]:
    """Three different synthetic resistance logs (12, 9 and 15 rows) and their calibration."""
    folder = tmp_path_factory.mktemp("logs")
    model = rdsr.Model.paper()
    data, cal = synthetic_log(model, 15)
    paths = []
    for name, rows in (("a", slice(0, 12)), ("b", slice(6, 15)), ("c", slice(0, 15))):
        path = folder / f"{name}.csv"
        logs.write_csv(path, data.select(rows))
        paths.append(path)
    return paths, cal


def _tiled(data: LogData, n: int) -> LogData:
    idx = np.arange(n) % len(data)
    return LogData(
        data.schema, np.arange(n) * 0.01, data.actuators[idx], data.sensors[idx], data.forces[idx]
    )


def test_several_logs_in_parallel_equal_one_at_a_time_runs(tmp_path: Path, three_logs) -> None:  # type: ignore[no-untyped-def]
    paths, cal = three_logs
    model = rdsr.Model.paper()
    serial = []
    for p in paths:
        out = tmp_path / f"serial_{p.stem}.csv"
        serial.append(estimate_log(model, p, out, calibration=cal))
    outs = [output_path(p, tmp_path) for p in paths]
    finished: list[str] = []
    results = estimate_logs(
        model, paths, outs, jobs=2, calibration=cal, on_done=lambda r: finished.append(r.log)
    )
    assert [r.log for r in results] == [str(p) for p in paths]  # input order
    assert sorted(finished) == sorted(str(p) for p in paths)
    for p, r, s in zip(paths, results, serial):
        assert r.ok and r.error is None and r.summary is not None
        assert r.summary.rows == s.rows and r.summary.status_counts == s.status_counts
        assert r.summary.force_rmse == s.force_rmse  # same estimates, bit for bit
        assert Path(r.out).read_bytes() == (tmp_path / f"serial_{p.stem}.csv").read_bytes()
    assert all(s.status_counts["ok"] == s.rows for s in serial)


def test_one_failing_log_does_not_stop_the_others(tmp_path: Path, three_logs) -> None:  # type: ignore[no-untyped-def]
    paths, cal = three_logs
    bad = tmp_path / "bad.csv"
    bad.write_text("t,nothing\n0,1\n")
    logs_in = [paths[0], bad, paths[1]]
    outs = [tmp_path / "0.csv", tmp_path / "1.csv", tmp_path / "2.csv"]
    results = estimate_logs(rdsr.Model.paper(), logs_in, outs, jobs=2, calibration=cal)
    assert [r.ok for r in results] == [True, False, True]
    assert isinstance(results[1].error, logs.LogError), results[1].error
    assert not outs[1].exists() and outs[0].exists() and outs[2].exists()


def test_bad_arguments_are_refused_before_any_work(tmp_path: Path, three_logs) -> None:  # type: ignore[no-untyped-def]
    paths, _ = three_logs
    model = rdsr.Model.paper()
    with pytest.raises(ValueError, match="logs: expected at least one"):
        estimate_logs(model, [], [])
    with pytest.raises(ValueError, match=r"outs: expected one output per log \(3\), got 2"):
        estimate_logs(model, paths, [tmp_path / "x.csv", tmp_path / "y.csv"])
    with pytest.raises(ValueError, match="would both be written to"):
        estimate_logs(model, paths[:2], [tmp_path / "x.csv", tmp_path / "x.csv"])
    with pytest.raises(ValueError, match="jobs: expected an integer >= 1, got 0"):
        estimate_logs(model, paths[:1], [tmp_path / "x.csv"], jobs=0)
    with pytest.raises(ValueError, match="progress: not available"):
        estimate_logs(model, paths[:1], [tmp_path / "x.csv"], progress=print)
    with pytest.raises(ValueError, match="suffix"):
        output_path(paths[0], tmp_path, ".txt")
    assert list(tmp_path.iterdir()) == []


def test_cli_several_logs_into_a_folder(tmp_path: Path, three_logs) -> None:  # type: ignore[no-untyped-def]
    paths, _ = three_logs
    out_dir = tmp_path / "est"
    out_dir.mkdir()
    args = ["estimate", "--log", *map(str, paths), "--out-dir", str(out_dir), "--r0", R0]
    proc = run(*args, "--quiet", "--jobs", "2")
    assert proc.returncode == 0, proc.stderr
    for p in paths:
        out = out_dir / f"{p.stem}.estimate.csv"
        assert f"{p} -> {out}" in proc.stdout
        single = tmp_path / f"{p.stem}.csv"
        one = run("estimate", "--log", str(p), "--out", str(single), "--r0", R0, "--quiet")
        assert one.returncode == 0, one.stderr
        assert out.read_bytes() == single.read_bytes()
    # The outputs exist now: without --force nothing is replaced (exit 2), with it all are.
    again = run(*args, "--quiet")
    assert again.returncode == 2 and "pass --force" in again.stderr, again.stderr
    assert run(*args, "--quiet", "--force").returncode == 0


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--out", "x.csv"], "--out x.csv: 2 logs need an output each; use --out-dir DIR"),
        ([], "--out or --out-dir: name the output"),
        (["--out-dir", "missing"], "--out-dir missing: not an existing folder"),
        (["--out-dir", ".", "--jobs", "0"], "argument --jobs"),
    ],
)
def test_cli_bad_multi_log_arguments_exit_2(
    tmp_path: Path,
    three_logs,  # type: ignore[no-untyped-def]
    extra: list[str],
    message: str,
) -> None:
    paths, _ = three_logs
    proc = subprocess.run(
        [*rdsr_command(), "estimate", "--log", *map(str, paths[:2]), "--r0", R0, *extra],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=120,
    )
    assert proc.returncode == 2, proc.stderr
    assert message in proc.stderr and "Traceback" not in proc.stderr
    assert list(tmp_path.iterdir()) == []


def test_cli_two_logs_with_one_name_exit_2(tmp_path: Path, three_logs) -> None:  # type: ignore[no-untyped-def]
    paths, _ = three_logs
    twin = tmp_path / "twin"
    twin.mkdir()
    copy = twin / paths[0].name
    copy.write_bytes(paths[0].read_bytes())
    out_dir = tmp_path / "est"
    out_dir.mkdir()
    proc = run(
        "estimate", "--log", str(paths[0]), str(copy), "--out-dir", str(out_dir), "--r0", R0
    )
    assert proc.returncode == 2 and "would both be written to" in proc.stderr, proc.stderr
    assert list(out_dir.iterdir()) == []


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")
@pytest.mark.parametrize("to_group", [True, False], ids=["terminal", "parent-only"])
def test_ctrl_c_keeps_every_running_logs_rows(tmp_path: Path, to_group: bool) -> None:
    """Ctrl-C at a terminal reaches the whole process group; a SIGINT sent to the
    parent alone (kill -INT) must stop the workers too."""
    model = rdsr.Model.paper()
    data, _ = synthetic_log(model, 12)
    big = []
    for name in ("x", "y", "z"):  # two workers: z waits in the queue
        p = tmp_path / f"{name}.csv"
        logs.write_csv(p, _tiled(data, 40_000))
        big.append(p)
    out_dir = tmp_path / "est"
    out_dir.mkdir()
    proc = subprocess.Popen(
        [
            *rdsr_command(),
            "estimate",
            "--log",
            *map(str, big),
            "--out-dir",
            str(out_dir),
            "--r0",
            R0,
            "--quiet",
            "--jobs",
            "2",
            "--chunk-rows",
            "20",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,  # a process group of its own, as a terminal's job
    )
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        temps = [p for p in out_dir.glob(".*.tmp") if p.stat().st_size > 2000]
        if len(temps) == 2:  # both workers are writing (z is not started)
            break
        time.sleep(0.05)
    assert proc.poll() is None, "the run ended before it could be interrupted"
    if to_group:
        os.killpg(proc.pid, signal.SIGINT)
    else:
        proc.send_signal(signal.SIGINT)
    _, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stderr
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("rdsr: interrupted;"), stderr
    assert "0 of 3 logs complete, 2 partial" in lines[0] and "Traceback" not in stderr
    assert lines[0].endswith("1 not started")
    queued = big.pop()  # the two running logs kept partial outputs, the queued one nothing
    assert not list(out_dir.glob(f"{queued.stem}.*")), list(out_dir.iterdir())
    kept = 0
    for p in big:
        partial = out_dir / f"{p.stem}.estimate.partial.csv"
        meta = json.loads(metadata_path(partial).read_text())
        assert meta["rdsr"]["complete"] is False
        rows = meta["rdsr"]["rows"]
        assert 20 <= rows < 40_000
        pd = pytest.importorskip("pandas")
        kept_rows = pd.read_csv(partial)
        assert len(kept_rows) == rows, partial.read_text()[:3000]
        assert (kept_rows["status"] == "ok").all()
        assert not (out_dir / f"{p.stem}.estimate.csv").exists()
        kept += rows
    assert f"({kept} rows kept" in lines[0]
    assert not [p for p in out_dir.iterdir() if p.suffix == ".tmp"]


def test_interrupt_in_the_serial_path_reports_every_log(
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    three_logs,  # type: ignore[no-untyped-def]
) -> None:
    """jobs=1 runs in this process: a KeyboardInterrupt in the second log keeps the
    first log's complete output, the second's partial rows, and leaves the third alone."""
    paths, cal = three_logs
    original = rdsr.Tracker.update
    calls = {"n": 0}

    def update(self, *args, **kwargs):  # type: ignore[no-untyped-def]
        calls["n"] += 1
        if calls["n"] == 12 + 5:  # the fifth row of the second log
            raise KeyboardInterrupt
        return original(self, *args, **kwargs)

    monkeypatch.setattr(rdsr.batch.Tracker, "update", update)
    outs = [tmp_path / f"{p.stem}.csv" for p in paths]
    with pytest.raises(LogsInterrupted) as info:
        estimate_logs(rdsr.Model.paper(), paths, outs, jobs=1, calibration=cal, chunk_rows=3)
    results = info.value.results
    assert results[0].ok and outs[0].exists()
    assert isinstance(results[1].error, EstimateInterrupted) and results[1].error.rows == 4
    assert not results[2].started and not outs[2].exists()
    assert "1 of 3 logs complete, 1 partial (4 rows kept" in str(info.value)


def test_interruptions_pickle_with_their_fields() -> None:
    """A worker process reports EstimateInterrupted through a pickle."""
    import pickle

    e = pickle.loads(pickle.dumps(EstimateInterrupted(Path("x.partial.csv"), 7)))
    assert isinstance(e, EstimateInterrupted) and e.partial == Path("x.partial.csv")
    assert e.rows == 7 and str(e) == "interrupted; 7 rows estimated so far kept in x.partial.csv"
