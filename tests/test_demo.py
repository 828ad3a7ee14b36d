"""The demo pipeline (rdsr.demo): inverse statics along the paper's trajectory,
calibrated resistances, an MCAP log written and read back, batch estimation."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rdsr import demo


def test_noise_free_demo_recovers_the_weight(tmp_path: Path) -> None:
    r = demo.run(tmp_path, plots=False, noise_m=0.0)
    assert r["rows"] == demo.N_POINTS and r["failures"] == 0
    # Without noise every row is estimated exactly, even where the weight's
    # direction is nearly unobservable (readings out of calibration range are left out).
    assert r["force_rmse"] < 1e-4, r["force_rmse"]
    assert np.all(r["dS"] > 0) and np.all(r["lambda_weight"] >= 0)
    assert all(Path(f).exists() for f in r["files"])


def test_noisy_demo_shows_errors_where_sensitivity_vanishes(tmp_path: Path) -> None:
    r = demo.run(tmp_path, plots=False)
    est = r["estimates"]
    err = np.abs(est["fx_tip"] - demo.WEIGHT_KG * 9.81)
    worst = int(np.argmax(err))
    # The largest error sits where the ellipsoid is flattest along the weight.
    assert r["lambda_weight"][worst] < 0.1 * np.max(r["lambda_weight"])
