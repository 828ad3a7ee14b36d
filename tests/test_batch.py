"""Batch estimation over logs (rdsr.batch): every input row yields an output row.

Synthetic logs of the paper robot: rods moving slowly around S7 with a tip force,
sensor resistances from the paper's calibration table (R0 = 100 ohm assumed), so
the reference is the simulated force itself.
"""

from __future__ import annotations

import csv
import time
from pathlib import Path

import numpy as np
import pytest

import rdsr
from rdsr.batch import STATUSES, estimate_log
from rdsr.logs import read_mcap_estimates, write_csv, write_mcap
from synthetic_logs import synthetic_log


def _rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_batch_recovers_the_simulated_forces(tmp_path: Path) -> None:
    model = rdsr.Model.paper()
    data, cal = synthetic_log(model, 12)
    log = tmp_path / "log.csv"
    write_csv(log, data)
    out = tmp_path / "est.csv"
    summary = estimate_log(model, log, out, calibration=cal)
    rows = _rows(out)
    assert summary.rows == len(rows) == 12
    assert summary.failures == 0
    est = np.array([[float(r[f"f{c}_tip"]) for c in "xyz"] for r in rows])
    assert np.max(np.abs(est - data.forces[:, 0, :])) < 1e-5
    assert summary.force_rmse is not None and summary.force_rmse < 1e-5
    assert [r["status"] for r in rows] == ["ok"] * 12
    assert np.allclose([float(r["t"]) for r in rows], data.t, atol=0, rtol=0)
    # MCAP in, MCAP out: the same estimates on the /rdsr/estimate channel.
    pytest.importorskip("mcap")
    mlog = tmp_path / "log.mcap"
    write_mcap(mlog, data)
    mout = tmp_path / "est.mcap"
    s2 = estimate_log(model, mlog, mout, calibration=cal)
    back = read_mcap_estimates(mout)
    assert s2.rows == 12 and back.values.shape[0] == 12
    assert np.max(np.abs(back["fz_tip"] - est[:, 2])) < 1e-9


def test_nan_missing_and_corrupt_rows_are_kept_with_their_status(tmp_path: Path) -> None:
    model = rdsr.Model.paper()
    data, cal = synthetic_log(model, 12)
    log = tmp_path / "log.csv"
    write_csv(log, data)
    lines = log.read_text().splitlines()
    header_at = next(i for i, ln in enumerate(lines) if ln.startswith("t,"))
    header = lines[header_at].split(",")

    def edit(row: int, column: str, text: str) -> None:
        cells = lines[header_at + 1 + row].split(",")
        cells[header.index(column)] = text
        lines[header_at + 1 + row] = ",".join(cells)

    edit(3, "rod2", "")  # a missing actuator value
    edit(5, "S4", "nan")  # a missing sensor value
    edit(8, "S7", "abc")  # a corrupt cell
    lines[header_at + 1 + 10] = ",".join(lines[header_at + 1 + 10].split(",")[:-5])  # truncated
    log.write_text("\n".join(lines) + "\n")
    out = tmp_path / "est.csv"
    summary = estimate_log(model, log, out, calibration=cal)
    rows = _rows(out)
    assert summary.rows == len(rows) == 12
    status = [r["status"] for r in rows]
    detail = [r["detail"] for r in rows]
    assert status[3] == "not_estimated" and detail[3] == "missing actuator values rod2"
    assert np.isnan(float(rows[3]["fx_tip"]))
    assert status[5] == "ok" and detail[5] == "without sensors S4"
    assert status[8] == "ok"
    assert detail[8].startswith("without sensors S7; corrupt row: column 'S7': 'abc'")
    assert "cells, expected" in detail[10]
    assert summary.failures == 1
    assert summary.status_counts["not_estimated"] == 1 and summary.status_counts["ok"] == 11
    assert [float(r["status_code"]) for r in rows].count(0.0) == 11
    for i in (5, 8):
        est = np.array([float(rows[i][f"f{c}_tip"]) for c in "xyz"])
        assert np.max(np.abs(est - data.forces[i, 0])) < 1e-5, (i, status[i])


@pytest.mark.filterwarnings("ignore:overflow encountered")
def test_implausible_rows_are_kept_as_misfits_and_counted(tmp_path: Path) -> None:
    # A misplaced decimal point (one resistance x 1000) and a 1e300 reading: every
    # row is kept, the implausible one is "misfit" naming its sensor, the rows
    # around it stay "ok" with the right forces, and the summary counts them.
    model = rdsr.Model.paper()
    data, cal = synthetic_log(model, 8)
    log = tmp_path / "log.csv"
    write_csv(log, data)
    lines = log.read_text().splitlines()
    header_at = next(i for i, ln in enumerate(lines) if ln.startswith("t,"))
    header = lines[header_at].split(",")
    for row, value in ((2, lambda v: repr(float(v) * 1e3)), (5, lambda v: "1e300")):
        cells = lines[header_at + 1 + row].split(",")
        k = header.index("S7")
        cells[k] = value(cells[k])
        lines[header_at + 1 + row] = ",".join(cells)
    log.write_text("\n".join(lines) + "\n")
    out = tmp_path / "est.csv"
    t0 = time.perf_counter()
    summary = estimate_log(model, log, out, calibration=cal)
    seconds = time.perf_counter() - t0
    rows = _rows(out)
    status = [r["status"] for r in rows]
    print(summary, f"({seconds:.2f} s)")
    assert summary.rows == len(rows) == 8
    assert status[2] == "misfit" and "worst sensors S7" in rows[2]["detail"]
    # 1e300 ohm overflows the calibration to inf: a missing value, estimated without it.
    assert status[5] == "ok" and rows[5]["detail"] == "without sensors S7"
    assert summary.status_counts == {**dict.fromkeys(STATUSES, 0), "ok": 7, "misfit": 1}
    assert "status: ok 7, misfit 1" in str(summary)
    for i in (0, 1, 3, 4, 5, 6, 7):
        assert status[i] == "ok"
        est = np.array([float(rows[i][f"f{c}_tip"]) for c in "xyz"])
        assert np.max(np.abs(est - data.forces[i, 0])) < 1e-5, i
    # The time bound holds per row (0.5 s each by default), so the batch cannot stall.
    assert seconds < 8 * 0.5
