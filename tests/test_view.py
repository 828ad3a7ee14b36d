"""rdsr view: the self-contained HTML page of an MCAP estimate, checked in Python (its
data: re-solved shapes that match the estimate) and in a real headless browser
(Debian's chromium driven by Selenium; scripts/setup.sh installs both): the page
renders without console errors and draws the expected objects for each row."""

from __future__ import annotations

import json
import os
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

import rdsr
from rdsr import cli
from rdsr.batch import estimate_log
from rdsr.logs import read_mcap_estimates, write_csv
from rdsr.view import view_data
from synthetic_logs import synthetic_log

N_ROWS = 6
NOT_ESTIMATED_ROW = 2


@pytest.fixture(scope="module")
def estimated(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, rdsr.Model]:
    model = rdsr.Model.paper()
    data, cal = synthetic_log(model, N_ROWS)
    folder = tmp_path_factory.mktemp("view")
    log = folder / "log.csv"
    write_csv(log, data)
    lines = log.read_text().splitlines(keepends=True)
    header = next(i for i, ln in enumerate(lines) if ln.startswith("t,"))
    cells = lines[header + 1 + NOT_ESTIMATED_ROW].split(",")
    cells[1] = ""  # no rod1 reading: not estimated, nothing to draw
    lines[header + 1 + NOT_ESTIMATED_ROW] = ",".join(cells)
    log.write_text("".join(lines))
    out = folder / "est.mcap"
    estimate_log(model, log, out, calibration=cal, force_points=("tip", 0.16))
    return out, model


def test_view_data_re_solves_the_estimated_shapes(estimated) -> None:  # type: ignore[no-untyped-def]
    out, model = estimated
    data = view_data(model, out)
    est = read_mcap_estimates(out)
    assert [r["row"] for r in data["rows"]] == list(range(N_ROWS))
    for i, row in enumerate(data["rows"]):
        if i == NOT_ESTIMATED_ROW:
            assert row["status"] == "not_estimated" and "backbone" not in row
            continue
        assert row["status"] == "ok" and "note" not in row
        tip = np.array([est["tip_x"][i], est["tip_y"][i], est["tip_z"][i]])
        # The backbone's last point is the estimated tip (rounded to 1e-5 m for the page).
        assert np.max(np.abs(np.array(row["backbone"][-1]) - tip)) <= 5e-6
        assert len(row["strips"]) == len(model.sensor_names)
        assert [a["label"] for a in row["arrows"]] == ["tip", "0.16"]
        assert len(row["ellipsoids"]) == 2
    # Ellipsoids: rows of "axes" are the principal semi-axes sqrt(lambda_i) nu_i times the
    # scale, so they are mutually orthogonal, and by default the longest one over the
    # log is a fifth of the robot (up to the page's 1e-6 rounding).
    longest = 0.0
    for row in data["rows"]:
        for e in row.get("ellipsoids", []):
            a = np.array(e["axes"])
            gram = a @ a.T
            off = gram - np.diag(np.diag(gram))
            assert np.max(np.abs(off)) <= 1e-4 * np.max(np.diag(gram))
            longest = max(longest, float(np.max(np.linalg.norm(a, axis=1))))
    assert abs(longest - model.length / 5) <= 2e-6
    # At most max_rows rows, first and last kept.
    assert [r["row"] for r in view_data(model, out, max_rows=3)["rows"]] == [0, 2, 5]
    with pytest.raises(ValueError, match="max_rows: expected a positive integer"):
        view_data(model, out, max_rows=0)


def _browser_or_skip() -> tuple[str, str]:
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    driver = shutil.which("chromedriver")
    if chromium and driver:
        return chromium, driver
    if shutil.which("apt-get"):
        pytest.fail(
            "chromium/chromedriver are missing: run scripts/setup.sh, which installs Debian's "
            "chromium and chromium-driver with apt-get"
        )
    pytest.skip(
        "!!! BROWSER TEST SKIPPED: no chromium/chromedriver and no apt-get to install them "
        "on this machine; the HTML view is untested in a browser here !!!"
    )


def test_page_renders_in_headless_chromium(estimated, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    out, model = estimated
    page = tmp_path / "view.html"
    assert cli.main(["view", "--log", str(out), "--out", str(page)]) == 0
    text = page.read_text(encoding="utf-8")
    assert not re.search(r"<script[^>]+src=|<link[^>]+href=|https?://", text)  # no network
    webdriver = pytest.importorskip("selenium.webdriver")
    from selenium.webdriver.chrome.options import Options
    from selenium.webdriver.chrome.service import Service
    from selenium.webdriver.common.by import By
    from selenium.webdriver.common.keys import Keys

    chromium, driver_path = _browser_or_skip()
    opts = Options()
    opts.binary_location = chromium
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage"):
        opts.add_argument(arg)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    browser = webdriver.Chrome(service=Service(driver_path), options=opts)
    try:
        browser.get(page.as_uri())
        drawn = browser.execute_script("return window.rdsrView.drawn")
        n_strips = len(model.sensor_names)
        full = {"backbone": 1, "strips": n_strips, "arrows": 2, "ellipsoids": 2}
        assert drawn == full
        canvas = browser.find_element(By.ID, "view")
        assert json.loads(canvas.get_attribute("data-drawn")) == full
        # Pixels of the backbone's colour (#2659d9) are on the canvas: it really drew.
        blue = browser.execute_script(
            """const c = document.getElementById('view'), d = c.getContext('2d')
                 .getImageData(0, 0, c.width, c.height).data; let n = 0;
               for (let i = 0; i < d.length; i += 4)
                 if (Math.abs(d[i] - 0x26) < 12 && Math.abs(d[i + 1] - 0x59) < 12 &&
                     Math.abs(d[i + 2] - 0xd9) < 12) n++;
               return n;"""
        )
        assert blue > 200
        # The slider walks the rows: keyboard on the range input, as a user would.
        slider = browser.find_element(By.ID, "row")
        seen = []
        for _ in range(N_ROWS - 1):
            slider.send_keys(Keys.ARROW_RIGHT)
            seen.append(
                browser.execute_script("return [window.rdsrView.index, window.rdsrView.drawn]")
            )
        assert [s[0] for s in seen] == list(range(1, N_ROWS))
        empty = {"backbone": 0, "strips": 0, "arrows": 0, "ellipsoids": 0}
        for index, got in seen:
            assert got == (empty if index == NOT_ESTIMATED_ROW else full), index
        browser.execute_script(f"window.rdsrView.show({NOT_ESTIMATED_ROW})")
        assert "status not_estimated" in browser.find_element(By.ID, "label").text
        logs = browser.get_log("browser")
        assert [e for e in logs if e["level"] in ("SEVERE", "WARNING")] == []
    finally:
        browser.quit()
    assert os.path.getsize(page) < 2_000_000
