"""Nothing a user owns is lost: refused outputs, atomic writes, Ctrl-C, lenient CSV
reading, exit codes, closed pipes, and CSV files that pandas reads as they are.

Each data-loss case runs the real code (the console script in a subprocess where the
command line is the subject) and checks the bytes of the files afterwards.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

import rdsr
from rdsr import logs
from rdsr._atomic import AtomicFile, OutputError, atomic_write, check_output
from rdsr.batch import STATUSES, EstimateInterrupted, _Output, estimate_log
from rdsr.logs import LogData, LogError, RowStatus
from rdsr.logs.csv_log import metadata_path
from synthetic_logs import synthetic_log
from test_cli import rdsr_command, run

R0 = "100"  # ohm: the synthetic logs' rest resistance

pytestmark = pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals and pipes")


@pytest.fixture(scope="module")
def log12() -> tuple[LogData, rdsr.calibration.Calibration]:
    return synthetic_log(rdsr.Model.paper(), 12)


def _write_log(path: Path, data: LogData) -> Path:
    logs.write_csv(path, data)
    return path


def _tiled(data: LogData, n: int) -> LogData:
    """``data``'s rows repeated to ``n`` rows, 10 ms apart."""
    idx = np.arange(n) % len(data)
    return LogData(
        data.schema, np.arange(n) * 0.01, data.actuators[idx], data.sensors[idx], data.forces[idx]
    )


def _no_temp_files(folder: Path) -> bool:
    return not [p for p in folder.iterdir() if p.name.startswith(".") and p.suffix == ".tmp"]


def _estimate_args(log: Path, out: Path, *extra: str) -> list[str]:
    return ["estimate", "--log", str(log), "--out", str(out), "--r0", R0, "--quiet", *extra]


# ------------------------------------------------- outputs that are inputs ----


def test_estimate_refuses_an_output_that_is_the_input(tmp_path: Path, log12) -> None:  # type: ignore[no-untyped-def]
    data, cal = log12
    log = _write_log(tmp_path / "log.csv", data)
    before = log.read_bytes()
    proc = run(*_estimate_args(log, log, "--force"))  # --force never allows it
    assert proc.returncode == 2, proc.stderr
    assert "--out" in proc.stderr and "is the input" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and "Traceback" not in proc.stderr
    assert log.read_bytes() == before
    # The same file through a symbolic link, and through the Python API.
    link = tmp_path / "link.csv"
    link.symlink_to(log)
    proc = run(*_estimate_args(log, link, "--force"))
    assert proc.returncode == 2 and "is the input" in proc.stderr
    with pytest.raises(OutputError, match="is the input log"):
        estimate_log(rdsr.Model.paper(), log, link, calibration=cal)
    assert log.read_bytes() == before
    # An output whose partial file (kept on Ctrl-C) would be the input.
    partial = tmp_path / "est.partial.csv"
    _write_log(partial, data)
    before = partial.read_bytes()
    with pytest.raises(OutputError, match=r"est\.partial\.csv is the input log"):
        estimate_log(rdsr.Model.paper(), partial, tmp_path / "est.csv", calibration=cal)
    proc = run(*_estimate_args(partial, tmp_path / "est.csv"))
    assert proc.returncode == 2 and "rdsr: error: --out " in proc.stderr, proc.stderr
    assert partial.read_bytes() == before and not (tmp_path / "est.csv").exists()
    assert _no_temp_files(tmp_path)


def test_every_writing_command_refuses_to_overwrite_without_force(tmp_path: Path, log12) -> None:  # type: ignore[no-untyped-def]
    data, _ = log12
    log = _write_log(tmp_path / "log.csv", data)
    out = tmp_path / "est.csv"
    out.write_bytes(b"mine\n")
    table = tmp_path / "table.toml"
    table.write_bytes(b"# mine\n")
    png = tmp_path / "s1.png"
    png.write_bytes(b"mine")
    cal_csv = tmp_path / "cal.csv"
    cal_csv.write_text(
        "sensor,resistance,strain\n"
        + "".join(f"S1,{100 * (1 + x):.6f},{x * 1.1:.6f}\n" for x in np.linspace(0, 0.05, 8))
    )
    demo_dir = tmp_path / "demo"
    demo_dir.mkdir()
    (demo_dir / "trajectory_forces.png").write_bytes(b"mine")
    rep_dir = tmp_path / "rep"
    rep_dir.mkdir()
    (rep_dir / "reproduction.md").write_bytes(b"mine")
    cases = {
        "estimate": _estimate_args(log, out),
        "calibrate": ["calibrate", "--data", str(cal_csv), "--out", str(table)],
        "plot": ["plot", "--config", "S1", "--output", str(png)],
        "demo": ["demo", "--out", str(demo_dir), "--quiet"],
        "reproduce": ["reproduce", "--output-dir", str(rep_dir), "--no-figures"],
    }
    for name, args in cases.items():
        proc = run(*args)
        assert proc.returncode == 2, (name, proc.stderr)
        assert "exists; pass --force to replace it" in proc.stderr, (name, proc.stderr)
        assert "Traceback" not in proc.stderr
    assert out.read_bytes() == b"mine\n" and table.read_bytes() == b"# mine\n"
    assert png.read_bytes() == b"mine"
    assert (demo_dir / "trajectory_forces.png").read_bytes() == b"mine"
    assert (rep_dir / "reproduction.md").read_bytes() == b"mine"
    # With --force the file is replaced by a complete output.
    proc = run(*_estimate_args(log, out, "--force"))
    assert proc.returncode == 0, proc.stderr
    assert out.read_text().startswith("t,fx_tip,")
    proc = run(*cases["calibrate"], "--force")
    assert proc.returncode == 0, proc.stderr
    assert 'format = "rdsr-calibration"' in table.read_text()


def test_check_output_rules(tmp_path: Path) -> None:
    a = tmp_path / "a.csv"
    a.write_text("x")
    check_output(tmp_path / "new.csv", inputs=[a])
    check_output(a, force=True)
    with pytest.raises(OutputError, match=r"--out .*a\.csv: exists; pass --force"):
        check_output(a)
    with pytest.raises(OutputError, match="is the input"):
        check_output(a, inputs=[None, a], force=True)
    with pytest.raises(OutputError, match="is a folder"):
        check_output(tmp_path, force=True)


# ------------------------------------------------------ failed writes ----


def _raise_no_space(*args: object) -> None:
    raise OSError(28, "No space left on device (simulated)")


def _fail_on_second_call(monkeypatch: pytest.MonkeyPatch, owner: object, name: str) -> None:
    original = getattr(owner, name)
    calls = {"n": 0}

    def failing(*args: object, **kwargs: object) -> object:
        calls["n"] += 1
        if calls["n"] == 2:
            raise OSError(28, "No space left on device (simulated)")
        return original(*args, **kwargs)

    monkeypatch.setattr(owner, name, failing)


@pytest.mark.parametrize("suffix", [".csv", ".mcap"])
def test_a_batch_write_failing_midway_leaves_the_old_output(
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    log12,
    suffix: str,  # type: ignore[no-untyped-def]
) -> None:
    data, cal = log12
    log = _write_log(tmp_path / "log.csv", data)
    out = tmp_path / f"est{suffix}"
    out.write_bytes(b"the previous output\n")
    _fail_on_second_call(monkeypatch, _Output, "write")  # the second chunk of 4 rows
    with pytest.raises(OSError, match="No space left"):
        estimate_log(rdsr.Model.paper(), log, out, calibration=cal, chunk_rows=4)
    assert out.read_bytes() == b"the previous output\n"
    assert not metadata_path(out).exists()
    assert _no_temp_files(tmp_path)


def test_log_writers_failing_midway_leave_the_old_file(
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    log12,  # type: ignore[no-untyped-def]
) -> None:
    data, _ = log12
    chunks = [data.select(slice(0, 6)), data.select(slice(6, 12))]
    for name, writer, write in (
        ("log.csv", logs.CsvLogWriter, logs.write_csv),
        ("log.mcap", logs.McapLogWriter, logs.write_mcap),
    ):
        path = tmp_path / name
        write(path, data)
        before = path.read_bytes()
        meta_before = metadata_path(path).read_bytes() if name.endswith(".csv") else None
        with monkeypatch.context() as m:
            _fail_on_second_call(m, writer, "write")
            with pytest.raises(OSError, match="No space left"):
                write(path, iter(chunks))
        assert path.read_bytes() == before, name
        if meta_before is not None:
            assert metadata_path(path).read_bytes() == meta_before
        assert _no_temp_files(tmp_path)


def test_toml_png_and_report_writes_failing_midway_leave_the_old_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from rdsr import calibration, reproduce

    model = rdsr.Model.paper()
    table = tmp_path / "t.toml"
    table.write_bytes(b"old table")
    cal = calibration.Calibration.from_model(model, r0=100.0)
    with monkeypatch.context() as m:  # the disk fills up: the data never reaches the disk
        m.setattr(os, "fsync", _raise_no_space)
        with pytest.raises(OSError, match="No space left"):
            cal.to_toml(table)
    assert table.read_bytes() == b"old table"
    cal.to_toml(table)  # and a write that ends well replaces it
    assert calibration.Calibration.from_toml(table).r0.tolist() == [100.0] * 18

    plots = pytest.importorskip("rdsr.plots")
    png = tmp_path / "s.png"
    png.write_bytes(b"old png")
    fig = plots.new_figure()
    fig.add_subplot(1, 1, 1).plot([0, 1], [0, 1])

    def half_then_fail(f: object, **kwargs: object) -> None:
        f.write(b"\x89PNG half")  # type: ignore[attr-defined]
        raise RuntimeError("renderer failed (simulated)")

    monkeypatch.setattr(fig, "savefig", half_then_fail)
    with pytest.raises(RuntimeError, match="simulated"):
        plots.save_png(fig, png)
    assert png.read_bytes() == b"old png"

    report = tmp_path / "reproduction.md"
    report.write_bytes(b"old report")
    with monkeypatch.context() as m:
        m.setattr(reproduce, "reproduce_paper", lambda *a, **k: "new report\n")
        reproduce.write_report(tmp_path, write_figures=False)
        assert report.read_text() == "new report\n"
        report.write_bytes(b"old report")
        m.setattr(os, "fsync", _raise_no_space)
        with pytest.raises(OSError, match="No space left"):
            reproduce.write_report(tmp_path, write_figures=False)
    assert report.read_bytes() == b"old report"
    assert _no_temp_files(tmp_path)


def test_atomic_file_keeps_the_mode_of_a_replaced_file(tmp_path: Path) -> None:
    path = tmp_path / "f.txt"
    path.write_text("old")
    path.chmod(0o640)
    with atomic_write(path) as f:
        f.write("new")
    assert path.read_text() == "new" and (path.stat().st_mode & 0o777) == 0o640
    a = AtomicFile(tmp_path / "g.txt")
    a.file.write("x")
    a.discard()
    assert not (tmp_path / "g.txt").exists() and _no_temp_files(tmp_path)


# ---------------------------------------------------------------- Ctrl-C ----


def test_ctrl_c_exits_130_and_keeps_a_marked_partial_output(tmp_path: Path, log12) -> None:  # type: ignore[no-untyped-def]
    data, _ = log12
    log = _write_log(tmp_path / "log.csv", _tiled(data, 40_000))
    out = tmp_path / "est.csv"
    out.write_bytes(b"the previous output\n")
    proc = subprocess.Popen(
        [*rdsr_command(), *_estimate_args(log, out, "--force", "--chunk-rows", "20")],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    # Interrupt once estimated rows are on their way to the (temporary) output file.
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and proc.poll() is None:
        temps = [p for p in tmp_path.glob(".est.csv.*.tmp") if p.stat().st_size > 2000]
        if temps:
            break
        time.sleep(0.02)
    assert proc.poll() is None, "the run ended before it could be interrupted"
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    # stdout says how many rows a run that was not interrupted estimated.
    assert proc.returncode == 130, f"exit {proc.returncode}; stderr {stderr!r}; stdout {stdout!r}"
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("rdsr: interrupted"), stderr
    assert "est.partial.csv" in lines[0] and "Traceback" not in stderr
    assert out.read_bytes() == b"the previous output\n"  # the old output is untouched
    partial = tmp_path / "est.partial.csv"
    meta = json.loads(metadata_path(partial).read_text())
    assert meta["rdsr"]["complete"] is False
    pd = pytest.importorskip("pandas")
    kept = pd.read_csv(partial)
    assert 20 <= len(kept) == meta["rdsr"]["rows"] < 40_000
    assert f"{len(kept)} rows estimated so far" in lines[0]
    assert (kept["status"] == "ok").all()
    assert np.array_equal(kept["t"].to_numpy(), np.arange(len(kept)) * 0.01)
    assert _no_temp_files(tmp_path)


def test_interrupt_in_the_api_keeps_the_rows_done(
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    log12,  # type: ignore[no-untyped-def]
) -> None:
    """KeyboardInterrupt in the middle of a chunk: the rows estimated so far (also of that
    chunk) are in the partial MCAP output, marked, and EstimateInterrupted says where."""
    pytest.importorskip("mcap")
    from mcap.reader import make_reader

    data, cal = log12
    log = _write_log(tmp_path / "log.csv", data)
    out = tmp_path / "est.mcap"
    original = rdsr.Tracker.update
    calls = {"n": 0}

    def update(self, *args, **kwargs):  # type: ignore[no-untyped-def]
        calls["n"] += 1
        if calls["n"] == 7:
            raise KeyboardInterrupt
        return original(self, *args, **kwargs)

    monkeypatch.setattr(rdsr.batch.Tracker, "update", update)
    with pytest.raises(EstimateInterrupted) as info:
        estimate_log(rdsr.Model.paper(), log, out, calibration=cal, chunk_rows=4)
    assert info.value.rows == 6 and info.value.partial == tmp_path / "est.partial.mcap"
    assert not out.exists()
    est = logs.read_mcap_estimates(info.value.partial)
    assert len(est.t) == 6 and np.array_equal(est.t, data.t[:6])
    assert len(logs.read_all(info.value.partial, rdsr.Model.paper())) == 6
    with open(info.value.partial, "rb") as f:
        records = {m.name: m.metadata for m in make_reader(f).iter_metadata()}
    assert records["rdsr.run"] == {"complete": "false", "rows": "6"}


# ----------------------------------------------------- lenient CSV reading ----


def _edited(path: Path, edit: Callable[[list[bytes]], None]) -> Path:
    lines = path.read_bytes().split(b"\n")
    edit(lines)
    path.write_bytes(b"\n".join(lines))
    return path


def _set_cell(row: int, col: int, value: bytes) -> Callable[[list[bytes]], None]:
    def edit(lines: list[bytes]) -> None:
        cells = lines[1 + row].split(b",")
        cells[col] = value
        lines[1 + row] = b",".join(cells)

    return edit


def _quote_row(row: int) -> Callable[[list[bytes]], None]:
    def edit(lines: list[bytes]) -> None:
        lines[1 + row] = b'"' + lines[1 + row] + b'"'

    return edit


def _comment_row(row: int) -> Callable[[list[bytes]], None]:
    def edit(lines: list[bytes]) -> None:
        lines.insert(1 + row, b"# operator note: sensor S4 touched")

    return edit


def _time(row: int, t: bytes) -> Callable[[list[bytes]], None]:
    return _set_cell(row, 0, t)


# S3 is data column 1 + 6 + 2 = 9 of the CSV (t, rod1..rod6, S1..S18, fx..fz).
LENIENT_CASES = {
    "inf": (_set_cell(4, 9, b"inf"), "ok", r"column 'S3': 'inf' is not finite", RowStatus.BAD_CELL),
    "1e999": (
        _set_cell(4, 9, b"1e999"),
        "ok",
        r"column 'S3': '1e999' is not finite",
        RowStatus.BAD_CELL,
    ),
    "non-UTF-8 byte": (
        _set_cell(4, 9, b"101.\xff3"),
        "ok",
        r"column 'S3': '101.\xff3' is not UTF-8",
        RowStatus.BAD_CELL,
    ),
    "fully quoted row": (
        _quote_row(4),
        "error",
        r"the whole row is one quoted cell, expected 28 cells",
        RowStatus.BAD_TIME,
    ),
    "# line after the header": (
        _comment_row(4),
        "error",
        r"a comment line after the header",
        RowStatus.BAD_TIME,
    ),
    "duplicate timestamp": (
        _time(4, b"0.03"),
        "error",
        r"duplicate timestamp: t = 0.03 s is not after t = 0.03 s",
        RowStatus.BAD_TIME,
    ),
    "unsorted timestamp": (
        _time(4, b"0.025"),
        "error",
        r"timestamps not sorted: t = 0.025 s is not after t = 0.03 s",
        RowStatus.BAD_TIME,
    ),
}


@pytest.mark.parametrize("case", list(LENIENT_CASES))
def test_lenient_csv_keeps_every_row_with_its_reason(
    tmp_path: Path,
    log12,
    case: str,  # type: ignore[no-untyped-def]
) -> None:
    edit, status, reason, flag = LENIENT_CASES[case]
    data, cal = log12
    model = rdsr.Model.paper()
    log = _edited(_write_log(tmp_path / "log.csv", data), edit)
    n_in = len(data) + (1 if case == "# line after the header" else 0)
    # The reader flags the row and says why; every row is read.
    reader = logs.read_csv(log, model, bad_cells="nan")
    back = reader.read_all()
    assert len(back) == n_in
    assert back.status[4] & flag, back.status
    assert np.count_nonzero(back.reading_flags) == 1
    assert any(reason in r for r in reader.bad_cells[4]), reader.bad_cells
    # The strict reader still refuses the file with a LogError (no other exception).
    with pytest.raises(LogError):
        logs.read_all(log, model)
    # Batch estimation outputs every row; the bad one with its status and reason.
    out = tmp_path / "est.csv"
    summary = estimate_log(model, log, out, calibration=cal, chunk_rows=5)
    pd = pytest.importorskip("pandas")
    rows = pd.read_csv(out)
    rows["detail"] = rows["detail"].fillna("")
    assert summary.rows == len(rows) == n_in
    assert rows["status"][4] == status, rows["detail"][4]
    assert reason in rows["detail"][4] and "corrupt row" in rows["detail"][4]
    others = rows.drop(index=4)
    assert (others["status"] == "ok").all(), others["detail"].tolist()
    # The good rows are estimated as without the bad one: the forces of the truth.
    truth = data.forces[:, 0, :]
    good = [i for i in range(n_in) if i != 4]
    src = [i if i < 4 or case != "# line after the header" else i - 1 for i in good]
    est = others[["fx_tip", "fy_tip", "fz_tip"]].to_numpy(dtype=float)
    assert np.max(np.abs(est - truth[src])) < 1e-5
    if status == "ok":  # a bad sensor cell: estimated from the other 17 sensors
        assert "without sensors S3" in rows["detail"][4]
        f4 = rows.loc[4, ["fx_tip", "fy_tip", "fz_tip"]].to_numpy(dtype=float)
        assert np.max(np.abs(f4 - truth[4])) < 1e-4


def test_a_stray_quote_spoils_only_its_own_row(tmp_path: Path, log12) -> None:  # type: ignore[no-untyped-def]
    """An unterminated quote in a cell: CSV quoting would swallow the lines after it; a
    log row is one line, so the rows after it are read and estimated as usual."""
    data, cal = log12
    log = _edited(_write_log(tmp_path / "log.csv", data), _set_cell(4, 9, b'"101.3'))
    reader = logs.read_csv(log, rdsr.Model.paper(), bad_cells="nan")
    assert len(reader.read_all()) == 12
    assert any("10 cells, expected 28" in r for r in reader.bad_cells[4])
    out = tmp_path / "est.csv"
    summary = estimate_log(rdsr.Model.paper(), log, out, calibration=cal)
    pd = pytest.importorskip("pandas")
    rows = pd.read_csv(out)
    assert summary.rows == len(rows) == 12
    assert "corrupt row: line 6: 10 cells, expected 28" in rows["detail"][4]
    assert "without sensors S3,S4," in rows["detail"][4]  # S3 garbled, S4..S18 cut off
    assert (rows.drop(index=4)["status"] == "ok").all()
    est = rows[["fx_tip", "fy_tip", "fz_tip"]].to_numpy()
    assert (
        np.max(np.abs(np.delete(est, 4, axis=0) - np.delete(data.forces[:, 0], 4, axis=0))) < 1e-5
    )


def test_a_bad_time_row_has_no_place_in_an_mcap_output(tmp_path: Path, log12) -> None:  # type: ignore[no-untyped-def]
    pytest.importorskip("mcap")
    data, cal = log12
    log = _edited(_write_log(tmp_path / "log.csv", data), _time(4, b"0.03"))
    out = tmp_path / "est.mcap"
    summary = estimate_log(rdsr.Model.paper(), log, out, calibration=cal)
    assert summary.rows == 12 and summary.unplaced == 1
    assert "1 rows without a usable time" in str(summary)
    est = logs.read_mcap_estimates(out)
    assert np.array_equal(est.t, np.delete(data.t, 4))


def test_mcap_over_range_numbers_are_log_errors(tmp_path: Path, log12) -> None:  # type: ignore[no-untyped-def]
    pytest.importorskip("mcap")
    data, _ = log12
    s = data.schema
    for bad in ("1e999", "1" * 400, "-1e400"):
        path = tmp_path / "big.mcap"
        with logs.McapLogWriter(path, s) as w:
            w.write(data.select(slice(0, 2)))
            values = ", ".join(f'"{n}": {bad if n == "rod3" else "0.16"}' for n in s.actuator_names)
            w._add(logs.TOPIC_ACTUATORS, 30_000_000, f'{{"t": 0.03, {values}}}'.encode())
            sensors = ", ".join(f'"{n}": 100.0' for n in s.sensor_names)
            w._add(logs.TOPIC_SENSORS, 30_000_000, f'{{"t": 0.03, {sensors}}}'.encode())
            forces = ", ".join(f'"{n}": 0.0' for n in s.force_columns)
            w._add(logs.TOPIC_FORCE_TRUTH, 30_000_000, f'{{"t": 0.03, {forces}}}'.encode())
        with pytest.raises(LogError, match=r"message 7 on /rdsr/actuators.*'rod3'.*out of range"):
            logs.read_all(path, rdsr.Model.paper())


# ----------------------------------------------------------- exit codes ----


@pytest.mark.parametrize(
    ("args", "flag"),
    [
        (["--sensor-sigma", "-1"], "--sensor-sigma"),
        (["--sensor-sigma", "nan"], "--sensor-sigma"),
        (["--actuator-sigma", "0"], "--actuator-sigma"),
        (["--prior-sigma", "inf"], "--prior-sigma"),
        (["--chunk-rows", "0"], "--chunk-rows"),
        (["--r0", "-100"], "--r0"),
        (["--force-model", "stiff"], "--force-model"),
    ],
)
def test_bad_estimate_options_exit_2_naming_the_option(
    tmp_path: Path,
    log12,
    args: list[str],
    flag: str,  # type: ignore[no-untyped-def]
) -> None:
    log = _write_log(tmp_path / "log.csv", log12[0])
    base = ["estimate", "--log", str(log), "--out", str(tmp_path / "e.csv")]
    proc = run(*base, *args)
    assert proc.returncode == 2, proc.stderr
    assert f"argument {flag}" in proc.stderr and "Traceback" not in proc.stderr
    assert not (tmp_path / "e.csv").exists()


@pytest.mark.parametrize(
    "args",
    [
        ["noise-study", "--trials", "0"],
        ["noise-study", "--seed", "-1"],
        ["simulate", "--rod-lengths", "0.16,0.16,nan,0.32,0.32,0.32"],
        ["plot", "--config", "S1", "--output", "x.png", "--scale", "-2"],
        ["sensitivity", "--config", "S1", "--tip-force", "0,inf,0"],
        ["sensitivity", "--config", "S1", "--at", "tip,nan"],
        ["estimate", "--log", "missing.csv", "--out", "e.csv"],
        ["calibrate", "--data", "cal.csv", "--out", "t.json"],
    ],
)
def test_bad_arguments_exit_2(tmp_path: Path, args: list[str]) -> None:
    proc = subprocess.run(
        [*rdsr_command(), *args], capture_output=True, text=True, cwd=tmp_path, timeout=120
    )
    assert proc.returncode == 2, proc.stderr
    assert "error: argument" in proc.stderr and "Traceback" not in proc.stderr
    assert list(tmp_path.iterdir()) == []


def test_api_errors_name_the_cli_flags(tmp_path: Path, log12) -> None:  # type: ignore[no-untyped-def]
    """A resistance log without a rest resistance: the message says --r0, not with_r0()."""
    log = _write_log(tmp_path / "log.csv", log12[0])
    out = tmp_path / "e.csv"
    proc = run("estimate", "--log", str(log), "--out", str(out), "--quiet")
    assert proc.returncode == 2, proc.stderr
    assert "--r0" in proc.stderr and "with_r0" not in proc.stderr
    assert "from_model" not in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    assert not out.exists() and _no_temp_files(tmp_path)


@pytest.mark.parametrize(
    ("args", "flag", "api"),
    [
        (["simulate", "--rod-lengths", "0.16,0.16"], "--rod-lengths:", "lengths:"),
        (["sensitivity", "--config", "S1", "--at", "5"], "--at:", "at:"),
        (["estimate", "--force-points", "5"], "`--force-points`", "force_points"),
    ],
)
def test_settings_the_api_rejects_are_named_by_their_flags(
    tmp_path: Path,
    log12,  # type: ignore[no-untyped-def]
    args: list[str],
    flag: str,
    api: str,
) -> None:
    if args[0] == "estimate":
        log = _write_log(tmp_path / "log.csv", log12[0])
        args = [*args, "--log", str(log), "--out", str(tmp_path / "e.csv"), "--r0", R0]
    proc = run(*args)
    assert proc.returncode == 2, proc.stderr
    message = proc.stderr.strip()
    assert len(message.splitlines()) == 1 and message.startswith("rdsr: error: ")
    assert flag in message and f"error: {api}" not in message
    assert not (tmp_path / "e.csv").exists()  # refused before any output


def test_failed_rows_exit_1(tmp_path: Path, log12) -> None:  # type: ignore[no-untyped-def]
    data, _ = log12
    act = data.actuators.copy()
    act[3, 2] = np.nan  # a row that cannot be estimated
    log = _write_log(
        tmp_path / "log.csv", LogData(data.schema, data.t, act, data.sensors, data.forces)
    )
    proc = run(*_estimate_args(log, tmp_path / "e.csv"))
    assert proc.returncode == 1, proc.stderr
    assert "failures 1" in proc.stdout


def test_version_and_help_document_the_exit_codes() -> None:
    proc = run("--version")
    assert proc.returncode == 0 and proc.stdout.strip() == f"rdsr {rdsr.__version__}"
    helped = run("--help")
    assert helped.returncode == 0
    for code in ("0", "1", "2", "130", "141"):
        assert f"\n  {code} " in helped.stdout
    assert "--force" in run("estimate", "--help").stdout


def test_a_closed_pipe_is_quiet() -> None:
    """The reader goes away before rdsr prints (``rdsr configurations | head -0``)."""
    proc = subprocess.Popen(
        [*rdsr_command(), "configurations"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    assert proc.stdout is not None and proc.stderr is not None
    proc.stdout.close()
    err = proc.stderr.read()
    proc.wait(timeout=120)
    assert err == b"", err.decode()
    assert proc.returncode == 141
    # Through a shell pipe into head, as a user types it.
    shell = subprocess.run(
        f"{' '.join(rdsr_command())} configurations | head -1",
        shell=True,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert shell.returncode == 0 and shell.stderr == "" and len(shell.stdout.splitlines()) == 1


# ------------------------------------------------------------- pandas ----


def test_pandas_reads_a_log_and_a_batch_output_as_they_are(tmp_path: Path, log12) -> None:  # type: ignore[no-untyped-def]
    pd = pytest.importorskip("pandas")
    data, cal = log12
    log = _write_log(tmp_path / "log.csv", data)
    frame = pd.read_csv(log)
    assert list(frame.columns) == list(data.schema.columns)
    np.testing.assert_allclose(frame.to_numpy(dtype=float), data.columns(), rtol=1e-15, atol=0)
    out = tmp_path / "est.csv"
    estimate_log(rdsr.Model.paper(), log, out, calibration=cal)
    est = pd.read_csv(out)
    assert len(est) == 12
    for col in ("converged", "iterations", "status_code"):
        assert est[col].dtype == np.int64, (col, est[col].dtype)
    assert (est["converged"] == 1).all() and (est["iterations"] >= 1).all()
    assert (est["status_code"] == STATUSES.index("ok")).all()
    assert np.max(np.abs(est[["fx_tip", "fy_tip", "fz_tip"]].to_numpy() - data.forces[:, 0])) < 1e-5
    meta = json.loads(metadata_path(out).read_text())
    units = {c["name"]: c.get("schema:unitText") for c in meta["tableSchema"]["columns"]}
    assert list(units) == list(est.columns)
    assert units["t"] == "s" and units["fx_tip"] == "N" and units["tip_x"] == "m"
    assert units["sxl_tip"] == "N" and units["converged"] is None
    assert meta["rdsr"]["complete"] is True and meta["rdsr"]["rows"] == 12
    assert meta["rdsr"]["sensor_sigma_m"] == 5e-4


def test_logs_with_the_old_declaration_line_are_still_read(tmp_path: Path, log12) -> None:  # type: ignore[no-untyped-def]
    data, _ = log12
    path = _write_log(tmp_path / "log.csv", data)
    metadata_path(path).unlink()
    old = data.schema.declaration() + "\n# units: t s; actuators m; sensors ohm\n"
    path.write_text(old + path.read_text())
    back = logs.read_all(path, rdsr.Model.paper())
    assert np.array_equal(back.columns(), data.columns())
    # Without either, the reader asks for the kinds and names the metadata file.
    path.write_text(path.read_text().split("\n", 2)[2])
    with pytest.raises(LogError, match=r"log.csv-metadata.json.*actuators="):
        logs.read_csv(path, rdsr.Model.paper())
    assert (
        len(logs.read_all(path, rdsr.Model.paper(), actuators="absolute", sensors="resistance"))
        == 12
    )


def test_progress_total_is_the_row_count(tmp_path: Path, log12) -> None:  # type: ignore[no-untyped-def]
    from rdsr.batch import log_rows

    data, _ = log12
    log = _write_log(tmp_path / "log.csv", data)
    assert log_rows(log) == 12
    old = tmp_path / "old.csv"
    old.write_text(data.schema.declaration() + "\n# units: ...\n" + log.read_text())
    assert log_rows(old) == 12
    pytest.importorskip("mcap")
    logs.write_mcap(tmp_path / "log.mcap", data)
    assert log_rows(tmp_path / "log.mcap") == 12
    assert log_rows(tmp_path / "missing.csv") is None
