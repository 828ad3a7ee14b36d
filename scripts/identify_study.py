"""Synthetic identification study of the bundled paper robot (docs/identification.md).

The truth is the bundled robot file perturbed (silicone bending stiffness x1.3,
rod modulus x0.7, density x1.1, sensor gains S2 x1.1 and S14 x0.9, the camera 2 deg
and 5 mm off); random rod configurations x tip weights 0, 100, 200, 300 gf are
simulated with 1 mm camera noise per coordinate and sensor noise; the fit starts
from the unperturbed file. Prints the identification table (truth, start, fitted,
std, within 3 std?), the errors before and after on the fit and test sets (against
the noisy measurements and against the noise-free truth), the identifiability of
the fitted set and that of the paper's experiment design (tip positions from a
camera, sensors read, 500 configurations x 4 weights) for a wider parameter set.

    .venv/bin/python scripts/identify_study.py [--configs 500] [--seed 0] [--out-dir DIR]

With ``--out-dir`` it also writes the truth robot file, the log (identification CSV
layout) and the calibrated file, and runs the same fit through ``rdsr identify``.
"""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
import time

import numpy as np
import tomlkit

from rdsr.identify import IdentificationData, identify, rotation, simulate
from rdsr.logs.identification import write_identification_csv
from rdsr.model import Model, paper_robot_text

WEIGHTS_GF = (0.0, 100.0, 200.0, 300.0)
SENSOR_NOISE = 5e-5  # m
POSITION_NOISE = 1e-3  # m per coordinate
GAINS = {"S2": 1.1, "S14": 0.9}


def truth_robot(text: str) -> str:
    """The perturbed robot file."""
    doc = tomlkit.parse(text)
    for link in doc["links"]:
        if link["type"] == "soft":
            sc = tomlkit.inline_table()
            sc["bending"] = 1.3
            link["stiffness_scale"] = sc
            link["section"]["density"] = 1070.0 * 1.1
    for act in doc["actuators"]:
        act["rod"]["youngs_modulus"] = 10e9 * 0.7
    return tomlkit.dumps(doc)


def camera_truth() -> tuple[np.ndarray, np.ndarray]:
    """Measuring frame -> base: 2 deg about a skew axis, 5 mm off."""
    axis = np.array([1.0, 2.0, -1.0]) / math.sqrt(6.0)
    r = rotation(axis * math.radians(2.0))
    t = np.array([3.0, -4.0, 0.0]) * 1e-3  # |t| = 5 mm
    return r, t


def configurations(model: Model, n: int, rng: np.random.Generator) -> np.ndarray:
    """Random rod readings: length changes of up to 10 mm (rods 1-3) and 15 mm (rods 4-6)."""
    nominal = model.actuator_nominal_lengths
    span = np.where(nominal > 0.2, 0.015, 0.010)
    return nominal + rng.uniform(-1.0, 1.0, (n, len(nominal))) * span


def experiment(model: Model, n_configs: int, seed: int) -> tuple[np.ndarray, list, np.ndarray]:
    rng = np.random.default_rng(seed)
    conf = configurations(model, n_configs, rng)
    g = model.gravity
    readings, loads, labels = [], [], []
    for c in conf:
        for w in WEIGHTS_GF:
            readings.append(c)
            loads.append([(model.length, g * w * 1e-3)] if w > 0 else [])
            labels.append(w)
    return np.array(readings), loads, np.array(labels)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--configs", type=int, default=500, help="random configurations (x 4 weights)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out-dir", default=None, help="write files and run the CLI on them")
    ap.add_argument(
        "--skip-design", action="store_true", help="skip the paper-design identifiability"
    )
    args = ap.parse_args()

    start_text = paper_robot_text()
    true_text = truth_robot(start_text)
    model = Model.from_toml_str(start_text)
    readings, loads, labels = experiment(model, args.configs, args.seed)
    r_cam, t_cam = camera_truth()
    gains = np.array([GAINS.get(s, 1.0) for s in model.sensor_names])
    clean, ok = simulate(
        true_text, readings, loads, [model.length], camera=(r_cam, t_cam), sensor_gain=gains
    )
    rng = np.random.default_rng(args.seed + 1)
    noisy = IdentificationData(
        readings=clean.readings,
        loads=clean.loads,
        points_at=clean.points_at,
        positions=clean.positions + rng.normal(0.0, POSITION_NOISE, clean.positions.shape),
        sensors=clean.sensors + rng.normal(0.0, SENSOR_NOISE, clean.sensors.shape),
        load_gf=labels[ok],
    )
    print(
        f"simulated {len(noisy)} samples ({int(np.count_nonzero(~ok))} configurations "
        f"failed to solve and were dropped)"
    )
    print(
        f"noise: camera {POSITION_NOISE * 1e3:g} mm per coordinate, "
        f"sensors {SENSOR_NOISE * 1e3:g} mm"
    )
    print(
        "machine: 2 cores shared with other agents' builds and tests (loaded); timings are "
        "wall times\n"
    )

    fit = ["bending", "rod_modulus", "density", "camera", "sensor_gain"]
    t0 = time.perf_counter()
    res = identify(
        start_text,
        noisy,
        fit,
        position_noise=POSITION_NOISE,
        sensor_noise=SENSOR_NOISE,
        source="identify_study.py synthetic data",
    )
    wall = time.perf_counter() - t0
    # Truth in parameter coordinates: camera rotation vector relative to identity.
    w_true = _log_so3(r_cam)
    truth = {"bending": 1.3, "rod_modulus": 7e9, "density": 1070.0 * 1.1}
    for i, c in enumerate(("rx", "ry", "rz")):
        truth[f"camera.{c}"] = float(w_true[i])
    for i, c in enumerate(("x", "y", "z")):
        truth[f"camera.{c}"] = float(t_cam[i])
    for s, g in zip(model.sensor_names, gains):
        truth[f"sensor_gain.{s}"] = float(g)
    print(res.report(truth))
    n_in = sum(abs(res.values[i] - truth[n]) <= 3 * res.std[i] for i, n in enumerate(res.names))
    print(f"\n{n_in} of {len(res.names)} parameters within 3 std of the truth")
    print(
        f"fit of {len(res.fit_index)} samples ({len(res.names)} parameters): {wall:.1f} s "
        f"wall (loaded machine)"
    )
    clean_test = clean.subset(res.test_index)
    e_clean = res.error_stats(clean_test)
    e_clean0 = res.error_stats(clean_test, fitted=False)
    expected = POSITION_NOISE * math.sqrt(8.0 / math.pi) * 1e3
    print(
        f"test set against the noise-free truth: tip error mean {e_clean0.tip_mean_mm:.3f} "
        f"-> {e_clean.tip_mean_mm:.3f} mm, "
        f"max {e_clean0.tip_max_mm:.3f} -> {e_clean.tip_max_mm:.3f} mm"
    )
    print(
        f"noise floor of the measured tip error (mean of |3-D N(0, {POSITION_NOISE * 1e3:g} "
        f"mm^2 I)|) = {expected:.3f} mm; "
        f"test set after: {res.errors['test']['after'].tip_mean_mm:.3f} mm"
    )

    if not args.skip_design:
        print(
            "\n--- identifiability of the paper's experiment design (tip from an RGB-D "
            "camera, sensors read) ---"
        )
        wide = [
            "bending",
            "axial",
            "density",
            "rod_modulus",
            "mass.connector",
            *[f"nominal_length.{a}" for a in model.actuator_names],
            "camera",
            "sensor_gain",
            "sensor_offset",
        ]
        d = identify(
            start_text,
            noisy,
            wide,
            position_noise=POSITION_NOISE,
            sensor_noise=SENSOR_NOISE,
            max_iterations=30,
        )
        # std over the parameter's typical magnitude (10 mm for lengths, else the start value)
        rel = d.std / d.identifiability.scales
        print(f"{'parameter':<24} {'value':>12} {'std':>10} {'std/scale':>9}")
        for i, n in enumerate(d.names):
            print(f"{n:<24} {d.values[i]:>12.6g} {d.std[i]:>10.3g} {rel[i]:>9.2e}")
        print(d.identifiability.report())
        print("\n--- the same design without sensor readings (camera only) ---")
        d2 = identify(
            start_text,
            noisy,
            [
                "bending",
                "axial",
                "density",
                "rod_modulus",
                "mass.connector",
                *[f"nominal_length.{a}" for a in model.actuator_names],
                "camera",
            ],
            position_noise=POSITION_NOISE,
            use_sensors=False,
            max_iterations=30,
        )
        for i, n in enumerate(d2.names):
            print(f"{n:<24} {d2.values[i]:>12.6g} {d2.std[i]:>10.3g}")
        print(d2.identifiability.report())

    if args.out_dir:
        os.makedirs(args.out_dir, exist_ok=True)
        truth_path = os.path.join(args.out_dir, "truth.toml")
        with open(truth_path, "w", encoding="utf-8") as f:
            f.write(true_text)
        start_path = os.path.join(args.out_dir, "start.toml")
        with open(start_path, "w", encoding="utf-8") as f:
            f.write(start_text)
        log = os.path.join(args.out_dir, "experiment.csv")
        write_identification_csv(log, model, noisy, force=True)
        out = os.path.join(args.out_dir, "calibrated.toml")
        cmd = [
            sys.executable,
            "-m",
            "rdsr",
            "identify",
            "--robot",
            start_path,
            "--log",
            log,
            "--fit",
            *fit,
            "--out",
            out,
            "--force",
            "--position-noise",
            str(POSITION_NOISE),
            "--sensor-noise",
            str(SENSOR_NOISE),
        ]
        print(
            "\n$ rdsr identify --robot start.toml --log experiment.csv --fit "
            + " ".join(fit)
            + " --out calibrated.toml ..."
        )
        t1 = time.perf_counter()
        rc = subprocess.call(cmd)
        print(f"rdsr identify exit code {rc}, {time.perf_counter() - t1:.1f} s wall")
        cal = Model.from_toml(out)
        print(f"calibrated file {out} loads: {cal.name}, {cal.n_dof} DOF")
    return 0


def _log_so3(r: np.ndarray) -> np.ndarray:
    c = (np.trace(r) - 1.0) / 2.0
    th = math.acos(max(-1.0, min(1.0, c)))
    if th < 1e-12:
        return np.zeros(3)
    w = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]]) / (2.0 * math.sin(th))
    return w * th


if __name__ == "__main__":
    raise SystemExit(main())
