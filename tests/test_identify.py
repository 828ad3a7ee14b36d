"""Model identification (rdsr.identify): derivatives against finite differences, a
synthetic round trip (perturbed paper robot, noisy data, fit from the unperturbed
file), the calibrated robot file, robust loss, the CLI and bad input."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import tomlkit

from rdsr import _core
from rdsr.cli import main
from rdsr.identify import (
    IdentificationData,
    _Layout,
    _Problem,
    _split,
    identify,
    rotation,
    simulate,
)
from rdsr.logs.identification import (
    read_identification,
    read_identification_csv,
    write_identification_csv,
    write_identification_mcap,
)
from rdsr.logs.schema import LogError
from rdsr.model import Model, paper_robot_text

TEXT = paper_robot_text()
MODEL = Model.from_toml_str(TEXT)
GAINS = {"S2": 1.1, "S14": 0.9}


def _truth_text() -> str:
    doc = tomlkit.parse(TEXT)
    for link in doc["links"]:
        if link["type"] == "soft":
            sc = tomlkit.inline_table()
            sc["bending"] = 1.3
            link["stiffness_scale"] = sc
            link["section"]["density"] = 1070.0 * 1.1
    for act in doc["actuators"]:
        act["rod"]["youngs_modulus"] = 7e9
    return tomlkit.dumps(doc)


def _experiment(n_configs: int, seed: int) -> tuple[np.ndarray, list, np.ndarray]:
    rng = np.random.default_rng(seed)
    nominal = MODEL.actuator_nominal_lengths
    span = np.where(nominal > 0.2, 0.015, 0.010)
    readings, loads, labels = [], [], []
    for _ in range(n_configs):
        c = nominal + rng.uniform(-1.0, 1.0, nominal.shape) * span
        for w in (0.0, 100.0, 200.0, 300.0):
            readings.append(c)
            loads.append([(MODEL.length, MODEL.gravity * w * 1e-3)] if w else [])
            labels.append(w)
    return np.array(readings), loads, np.array(labels)


CAM_R = rotation(np.array([1.0, 2.0, -1.0]) / math.sqrt(6.0) * math.radians(2.0))
CAM_T = np.array([3e-3, -4e-3, 0.0])


def _problem(fit: list[str], data: IdentificationData) -> tuple[_Problem, np.ndarray]:
    names, meas = _split(fit, MODEL.sensor_names)
    core = _core.Identification(TEXT, names)
    ns = len(MODEL.sensor_names)
    cam, gain, off = [-1] * 6, [-1] * ns, [-1] * ns
    all_names = list(core.names)
    theta = list(core.initial_values())
    for kind, nm, i in meas:
        j = len(all_names)
        all_names.append(nm)
        if kind == "camera":
            cam[i] = j
            theta.append(0.01 * (i + 1))  # away from the identity: a general rotation
        elif kind == "sensor_gain":
            gain[i] = j
            theta.append(1.05)
        else:
            off[i] = j
            theta.append(1e-4)
    lay = _Layout(all_names, [], len(core.names), list(core.keys), cam, gain, off)
    prob = _Problem(core, lay, data, CAM_R, CAM_T, 1e-3, 1e-4, True, "linear", 3.0, {})
    return prob, np.array(theta)


def test_every_derivative_matches_central_differences() -> None:
    readings, loads, _ = _experiment(2, seed=3)
    data, ok = simulate(
        TEXT, readings[[1, 3, 6]], [loads[i] for i in (1, 3, 6)], [0.2, MODEL.length]
    )
    assert ok.all()
    fit = [
        "bending",
        "density",
        "rod_modulus",
        "nominal_length.rod4",
        "camera",
        "sensor_gain.S3",
        "sensor_offset.S7",
    ]
    prob, theta = _problem(fit, data)
    base = prob.predict(theta, True, warm=False)
    for j, name in enumerate(prob.layout.names):
        h = 1e-6 * max(abs(theta[j]), 1e-2)
        tp, tm = theta.copy(), theta.copy()
        tp[j] += h
        tm[j] -= h
        p, m = prob.predict(tp, False, warm=False), prob.predict(tm, False, warm=False)
        for key, dkey in (("positions", "d_positions"), ("sensors", "d_sensors")):
            fd = (p[key] - m[key]) / (2 * h)
            ana = base[dkey][..., j]
            scale = np.max(np.abs(fd))
            if scale == 0.0:  # e.g. a camera parameter and the sensors: exactly independent
                assert np.max(np.abs(ana)) == 0.0, (name, key)
                continue
            err = np.max(np.abs(fd - ana))
            # central differences of converged solves: truncation O(h^2) + tolerance / h
            assert err <= 1e-5 * scale, (
                f"{name} {key}: |analytic - FD| = {err:.3e}, scale {scale:.3e}"
            )


def _noisy(clean: IdentificationData, labels: np.ndarray, seed: int) -> IdentificationData:
    rng = np.random.default_rng(seed)
    assert clean.sensors is not None
    return IdentificationData(
        readings=clean.readings,
        loads=clean.loads,
        points_at=clean.points_at,
        positions=clean.positions + rng.normal(0.0, 1e-3, clean.positions.shape),
        sensors=clean.sensors + rng.normal(0.0, 5e-5, clean.sensors.shape),
        load_gf=labels,
    )


@pytest.fixture(scope="module")
def synthetic() -> tuple[IdentificationData, IdentificationData]:
    readings, loads, labels = _experiment(30, seed=11)
    gains = np.array([GAINS.get(s, 1.0) for s in MODEL.sensor_names])
    clean, ok = simulate(
        _truth_text(), readings, loads, [MODEL.length], camera=(CAM_R, CAM_T), sensor_gain=gains
    )
    assert ok.all()
    return clean, _noisy(clean, labels, seed=12)


FIT = [
    "bending",
    "rod_modulus",
    "density",
    "camera",
    "sensor_gain.S2",
    "sensor_gain.S14",
    "sensor_gain.S5",
]


def test_synthetic_round_trip(
    synthetic: tuple[IdentificationData, IdentificationData], tmp_path: Path
) -> None:
    clean, noisy = synthetic
    res = identify(TEXT, noisy, FIT, position_noise=1e-3, sensor_noise=5e-5, loss="linear")
    assert res.converged, res.message
    w = CAM_R  # truth of the camera rotation vector: log of R
    th = math.acos((np.trace(w) - 1) / 2)
    wv = (
        np.array([w[2, 1] - w[1, 2], w[0, 2] - w[2, 0], w[1, 0] - w[0, 1]])
        / (2 * math.sin(th))
        * th
    )
    truth = dict(
        zip(
            ["camera.rx", "camera.ry", "camera.rz", "camera.x", "camera.y", "camera.z"],
            [*wv, *CAM_T],
        )
    )
    truth.update({"bending": 1.3, "rod_modulus": 7e9, "density": 1177.0})
    truth.update({"sensor_gain.S2": 1.1, "sensor_gain.S14": 0.9, "sensor_gain.S5": 1.0})
    z = np.array([abs(res.values[i] - truth[n]) / res.std[i] for i, n in enumerate(res.names)])
    assert np.all(z <= 3.0), res.table(truth)
    # The stds are meaningful: small against the perturbations they resolve.
    i_b, i_r = res.names.index("bending"), res.names.index("rod_modulus")
    assert res.std[i_b] < 0.03 and res.std[i_r] < 1e9
    assert 0.8 < res.chi2_reduced < 1.2
    # Test set: at the noise floor of the measurement, and close to the noise-free truth.
    floor = 1e-3 * math.sqrt(8 / math.pi) * 1e3  # mean |3-D N(0, 1 mm^2 I)|, mm
    after = res.errors["test"]["after"]
    assert abs(after.tip_mean_mm - floor) < 0.35, res.error_table()
    assert res.errors["test"]["before"].tip_mean_mm > 5.0
    assert res.error_stats(clean.subset(res.test_index)).tip_mean_mm < 0.6
    # The calibrated robot file: fitted values set, comments kept, gains folded in the calibration.
    text = res.robot_text()
    assert "ASSUMPTION: connector mass 0" in text and "CALIBRATED by rdsr identify" in text
    lines = text.split("\n")
    at = [i for i, ln in enumerate(lines) if ln.startswith("stiffness_scale = ")]
    assert len(at) == 2 and all(lines[i - 1].startswith("section = ") for i in at)
    cal = _core.Identification(text, ["bending", "rod_modulus", "density"])
    np.testing.assert_allclose(cal.initial_values(), res.values[:3], rtol=1e-12)
    doc = tomlkit.parse(text)
    s2 = next(s for s in doc["sensors"] if s["name"] == "S2")["calibration"]
    g = res.values[res.names.index("sensor_gain.S2")]
    assert float(s2["b"]) == pytest.approx(2.91 / g, rel=1e-12)
    Model.from_toml_str(text)


def test_robust_loss_resists_outliers(
    synthetic: tuple[IdentificationData, IdentificationData],
) -> None:
    _, noisy = synthetic
    pos = noisy.positions.copy()
    bad = np.arange(0, len(noisy), 12)  # 10 of 120 samples 40 mm off
    pos[bad, :, 1] += 0.04
    out = IdentificationData(
        noisy.readings, noisy.loads, noisy.points_at, pos, noisy.sensors, noisy.load_gf
    )
    fit = ["bending", "camera.translation"]
    kw = {"use_sensors": False, "test_fraction": 0.0}
    lin = identify(_truth_text(), out, fit, loss="linear", camera=(CAM_R, np.zeros(3)), **kw)
    hub = identify(_truth_text(), out, fit, loss="cauchy", camera=(CAM_R, np.zeros(3)), **kw)
    j = lin.names.index("camera.y")
    # least squares is pulled by 10/120 x 40 mm = 3.3 mm; the robust fit stays within 0.5 mm
    assert abs(lin.values[j] - CAM_T[1]) > 2e-3
    assert abs(hub.values[j] - CAM_T[1]) < 5e-4


def test_prior_pins_a_parameter(synthetic: tuple[IdentificationData, IdentificationData]) -> None:
    _, noisy = synthetic
    sub = noisy.subset(np.arange(40))
    res = identify(
        TEXT,
        sub,
        ["bending", "density", "camera"],
        priors={"density": (1000.0, 1e-3)},
        use_sensors=False,
    )
    assert res.values[1] == pytest.approx(1000.0, abs=0.01)
    assert res.std[1] < 1.5e-3  # the prior std, the data add little


def test_identifiability_flags_what_the_data_cannot_determine(
    synthetic: tuple[IdentificationData, IdentificationData],
) -> None:
    _, noisy = synthetic
    sub = noisy.subset(np.arange(40))
    # axial stiffness: the length-controlled rods set the elongation, so EA does not enter
    res = identify(
        _truth_text(),
        sub,
        ["bending", "axial"],
        camera=(CAM_R, CAM_T),
        use_sensors=False,
        max_iterations=5,
    )
    flagged = [c for _, c in res.identifiability.undetermined]
    assert any(abs(c.get("axial", 0.0)) > 0.99 for c in flagged), res.identifiability.report()
    assert not any("bending" in c and abs(c["bending"]) > 0.5 for c in flagged)
    # held at its start (a step along it would follow rounding noise), with an infinite std
    i = res.names.index("axial")
    assert res.values[i] == 1.0 and res.std[i] == math.inf
    assert math.isfinite(res.std[res.names.index("bending")])


def test_cli_identify(
    synthetic: tuple[IdentificationData, IdentificationData], tmp_path: Path
) -> None:
    _, noisy = synthetic
    robot = tmp_path / "start.toml"
    robot.write_text(TEXT, encoding="utf-8")
    log = tmp_path / "exp.csv"
    write_identification_csv(log, MODEL, noisy)
    back = read_identification_csv(log, MODEL)
    np.testing.assert_array_equal(back.positions, noisy.positions)
    np.testing.assert_array_equal(back.readings, noisy.readings)
    assert back.loads[3][0][0] == MODEL.length and np.allclose(
        back.loads[3][0][1], noisy.loads[3][0][1]
    )
    mc = tmp_path / "exp.mcap"
    write_identification_mcap(mc, MODEL, noisy)
    back_m = read_identification(mc, MODEL)
    np.testing.assert_array_equal(back_m.positions, noisy.positions)
    assert back_m.sensors is not None and noisy.sensors is not None
    np.testing.assert_array_equal(back_m.sensors, noisy.sensors)
    np.testing.assert_array_equal(back_m.load_gf, noisy.load_gf)
    bad = tmp_path / "bad.csv"
    bad.write_text("rod1,px_tip\n0.16,0.0\n", encoding="utf-8")
    with pytest.raises(LogError, match="missing actuator columns"):
        read_identification(bad, MODEL)
    bad.write_text(
        ",".join([*MODEL.actuator_names, "px_tip", "py_tip", "pz_tip", "qq"]) + "\n",
        encoding="utf-8",
    )
    with pytest.raises(LogError, match="unknown column 'qq'"):
        read_identification(bad, MODEL)
    out = tmp_path / "cal.toml"
    argv = [
        "identify",
        "--robot",
        str(robot),
        "--log",
        str(log),
        "--fit",
        *FIT,
        "--out",
        str(out),
        "--sensor-noise",
        "5e-5",
        "--loss",
        "linear",
    ]
    fig = tmp_path / "residuals.png"
    assert main([*argv, "--figure", str(fig)]) == 0
    assert fig.stat().st_size > 10_000
    first = identify(TEXT, noisy, FIT, sensor_noise=5e-5, loss="linear")
    cal = _core.Identification(
        out.read_text(encoding="utf-8"), ["bending", "rod_modulus", "density"]
    )
    np.testing.assert_allclose(cal.initial_values(), first.values[:3], rtol=1e-9)
    # an iteration limit is not convergence: exit 1, the file says so
    short = tmp_path / "short.toml"
    assert main([*argv[:-6], "--out", str(short), "--max-iterations", "1"]) == 1
    assert "NOT CONVERGED: iteration limit reached" in short.read_text(encoding="utf-8")
    assert main(argv) == 2  # exists, no --force
    assert main([*argv, "--force"]) == 0
    assert (
        main(
            [
                "identify",
                "--robot",
                str(robot),
                "--log",
                str(log),
                "--fit",
                "stiffness",
                "--out",
                str(tmp_path / "x.toml"),
            ]
        )
        == 2
    )


def test_bad_input_is_named() -> None:
    readings, loads, _ = _experiment(1, seed=0)
    data, _ = simulate(TEXT, readings, loads, [MODEL.length])
    with pytest.raises(ValueError, match="has an active shear strain"):
        identify(TEXT, data, ["shear"])
    with pytest.raises(ValueError, match="no sensor 'S99'"):
        identify(TEXT, data, ["sensor_gain.S99"])
    with pytest.raises(ValueError, match="priors: 'density' is not a fitted parameter"):
        identify(TEXT, data, ["bending"], priors={"density": (1.0, 1.0)})
    with pytest.raises(ValueError, match="positions: expected shape"):
        IdentificationData(data.readings, data.loads, data.points_at, data.positions[:, :, :2])


def _with_r0(text: str, r0: float, changes: dict[str, dict[str, float]] | None = None) -> str:
    doc = tomlkit.parse(text)
    for sensor in doc["sensors"]:
        cal = sensor["calibration"]
        cal["r0"] = r0
        for k, v in (changes or {}).get(str(sensor["name"]), {}).items():
            cal[k] = v
    return tomlkit.dumps(doc)


def test_resistance_calibration_round_trip(tmp_path: Path) -> None:
    # S11's published a = 55.24 cannot give the shortest lengths of these configurations
    mild = {"S11": {"a": -9.0, "b": 3.0, "c": -0.005}}
    start = _with_r0(TEXT, 1000.0, mild)
    changes = {"S3": {"b": 3.34 * 1.1}, "S5": {"r0": 1020.0}, "S10": {"c": -0.002}, **mild}
    truth = _with_r0(_truth_text(), 1000.0, changes)
    readings, loads, labels = _experiment(20, seed=5)
    clean, ok = simulate(truth, readings, loads, [MODEL.length], resistances=True)
    assert ok.all() and clean.resistances is not None and clean.sensors is None
    rng = np.random.default_rng(6)
    data = IdentificationData(
        clean.readings,
        clean.loads,
        clean.points_at,
        clean.positions + rng.normal(0.0, 1e-3, clean.positions.shape),
        resistances=clean.resistances,
        load_gf=labels,
    )
    fit = ["bending", "rod_modulus", "density", "sensor_b.S3", "sensor_r0.S5", "sensor_c.S10"]
    fit.append("sensor_a.S7")
    # measured-side derivatives against central differences
    res0 = identify(start, data, fit, sensor_noise=1e-5, loss="linear", max_iterations=1)
    prob = _Problem(
        _core.Identification(start, ["bending", "rod_modulus", "density"]),
        res0._layout(),
        data.subset(np.arange(8)),
        **res0._problem_args,
    )
    theta = res0.start.copy()
    _, dy = prob.measured(theta, True)
    assert dy is not None
    for j in range(3, len(theta)):
        h = 1e-6 * max(abs(theta[j]), 1e-2)
        tp, tm = theta.copy(), theta.copy()
        tp[j] += h
        tm[j] -= h
        yp, _ = prob.measured(tp, False)
        ym, _ = prob.measured(tm, False)
        fd = (yp - ym) / (2 * h)
        assert np.max(np.abs(fd - dy[..., j])) <= 1e-6 * np.max(np.abs(fd)), res0.names[j]
    res = identify(start, data, fit, sensor_noise=1e-5, loss="linear")
    assert res.converged, res.message
    truth_v = {"bending": 1.3, "rod_modulus": 7e9, "density": 1177.0, "sensor_b.S3": 3.674}
    truth_v.update({"sensor_r0.S5": 1020.0, "sensor_c.S10": -0.002})
    truth_v["sensor_a.S7"] = -52.47  # unperturbed
    for i, n in enumerate(res.names):
        assert abs(res.values[i] - truth_v[n]) <= 3 * res.std[i], res.table(truth_v)
    log = tmp_path / "ohm.csv"
    write_identification_csv(log, MODEL, data)
    back = read_identification_csv(log, MODEL)
    assert back.sensors is None and back.resistances is not None
    np.testing.assert_array_equal(back.resistances, data.resistances)
    text = res.robot_text()
    doc = tomlkit.parse(text)
    s5 = next(s for s in doc["sensors"] if s["name"] == "S5")["calibration"]
    assert float(s5["r0"]) == pytest.approx(res.values[res.names.index("sensor_r0.S5")], rel=1e-12)
    with pytest.raises(ValueError, match=r"calibration coefficients need data\.resistances"):
        identify(
            start,
            clean.subset(np.arange(4)).__class__(
                clean.readings[:4], clean.loads[:4], clean.points_at, clean.positions[:4]
            ),
            ["sensor_b.S3"],
        )
