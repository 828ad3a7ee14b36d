"""Contact localisation study (docs/contact.md): round trips, a noise table, the
model comparison, a sliding contact followed by the tracker, and timings.

Usage: .venv/bin/python scripts/contact_study.py [--quick] [--seed N] [--trials N]

Every force is 3-D (global frame, N) and acts at one point of the paper robot's
backbone in configuration S1 (rod readings from the paper). Sensor noise is
Gaussian with the stated standard deviation on each of the 18 sensor length
changes; the estimator is told the same sigma. Timings are wall times of this
process on whatever machine runs it (state its load when quoting them).
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections import Counter

import numpy as np

import rdsr
from rdsr.paper import CONFIGURATIONS

LO = 0.10  # the contact range: LO to the tip, m
RODS = CONFIGURATIONS["S1"]


def simulate(
    model: rdsr.Model, loads: list[tuple[float, np.ndarray]]
) -> tuple[np.ndarray, np.ndarray]:
    """Actuator and sensor length changes (m) of the forward solution under point forces."""
    sol = model.solve(
        model.actuation_from_rod_lengths(RODS),
        loads=[rdsr.PointForce(at, f) for at, f in loads],
    )
    return sol.actuator_lengths, sol.sensor_lengths


def random_force(rng: np.random.Generator) -> np.ndarray:
    """A force of 0.5 to 1.5 N in a uniformly random direction, N."""
    d = rng.normal(size=3)
    return rng.uniform(0.5, 1.5) * d / np.linalg.norm(d)


def counts(statuses: list[str]) -> str:
    return ", ".join(f"{k} {v}" for k, v in sorted(Counter(statuses).items()))


def within(errs: list[float], stds: list[float], statuses: list[str], k: float) -> str:
    """How many "ok" results lie within k of their own standard deviations of the truth."""
    ok = [abs(e) <= k * d for e, d, st in zip(errs, stds, statuses) if st == "ok"]
    return f"{sum(ok)}/{len(ok)}"


def round_trips(model: rdsr.Model, n: int, rng: np.random.Generator, label: str) -> list[float]:
    length = model.length
    est = rdsr.ContactEstimator(model, [rdsr.Contact(between=(LO, length))], sensor_sigma=5e-4)
    errs_s, errs_f, statuses, times = [], [], [], []
    for _ in range(n):
        s = float(rng.uniform(LO + 0.005, length - 0.005))
        f = random_force(rng)
        ya, ys = simulate(model, [(s, f)])
        t = time.perf_counter()
        r = est.estimate(ya, ys)
        times.append(time.perf_counter() - t)
        errs_s.append(abs(r.locations[0] - s))
        errs_f.append(float(np.abs(r.forces[0] - f).max()))
        statuses.append(r.status)
    print(f"\n## Round trips, noise-free, {label}: {n} random contacts in [{LO}, {length:.3f}] m")
    print("random 3-D forces of 0.5 to 1.5 N; sensor_sigma 0.5 mm (it sets the statuses only)")
    print(f"max |s error| = {max(errs_s):.2e} m, median {statistics.median(errs_s):.2e} m")
    print(f"max |f error| = {max(errs_f):.2e} N (largest component)")
    print(f"statuses: {counts(statuses)}")
    print(f"time per localisation: median {statistics.median(times) * 1e3:.0f} ms")
    return times


def noise_table(model: rdsr.Model, trials: int, rng: np.random.Generator) -> None:
    length = model.length
    positions = [0.13, 0.20, 0.24, 0.29, length]
    force = np.array([1.2, -1.0, 1.2])
    print(f"\n## Location and force error against sensor noise ({trials} trials per cell)")
    print(
        f"force {force.tolist()} N (|f| = {np.linalg.norm(force):.2f} N), configuration S1, "
        f"contact range [{LO}, {length:.3f}] m; errors: estimate - truth"
    )
    print(
        "| noise (mm) | s (m) | RMS s err (mm) | median abs s err (mm) | median std_s (mm) "
        "| RMS abs f err (N) | median abs f err (N) | ok within 2 / 3 std | statuses |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for sigma in (2e-4, 5e-4, 1e-3):
        est = rdsr.ContactEstimator(model, [rdsr.Contact(between=(LO, length))], sensor_sigma=sigma)
        for s in positions:
            ya, ys = simulate(model, [(s, force)])
            es, ef, sds, st = [], [], [], []
            for _ in range(trials):
                r = est.estimate(ya, ys + rng.normal(scale=sigma, size=ys.shape))
                es.append(r.locations[0] - s)
                ef.append(float(np.linalg.norm(r.forces[0] - force)))
                sds.append(r.location_std[0])
                st.append(r.status)
            print(
                f"| {sigma * 1e3:.1f} | {s:.3f} | {np.sqrt(np.mean(np.square(es))) * 1e3:.1f} | "
                f"{np.median(np.abs(es)) * 1e3:.1f} | {np.median(sds) * 1e3:.1f} | "
                f"{np.sqrt(np.mean(np.square(ef))):.3f} | {np.median(ef):.3f} | "
                f"{within(es, sds, st, 2)} / {within(es, sds, st, 3)} | {counts(st)} |"
            )


def comparison(model: rdsr.Model, rng: np.random.Generator, trials: int) -> None:
    length = model.length
    sigma = 2e-4
    cases = {
        "tip": [(length, np.array([0.5, -0.6, 0.4]))],
        "contact": [(0.21, np.array([0.6, 0.5, -0.5]))],
        "two_contacts": [(0.14, np.array([0.0, 0.8, 0.3])), (0.29, np.array([-0.5, 0.0, 0.6]))],
    }
    print(f"\n## Model comparison (BIC), noise {sigma * 1e3:.1f} mm, {trials} samples per truth")
    hyps = rdsr.contact.default_hypotheses(model)
    print("hypotheses: " + "; ".join(f"{k} = {v}" for k, v in hyps.items()))
    for truth, loads in cases.items():
        ya, ys = simulate(model, loads)
        picks: list[str] = []
        for t in range(trials):
            noisy = ys + rng.normal(scale=sigma, size=ys.shape)
            c = rdsr.compare_contact_models(model, ya, noisy, sensor_sigma=sigma)
            picks.append(c.preferred)
            if t == 0:
                where = ", ".join(f"{s:.3f} m" for s, _ in loads)
                print(f"\ndata from {truth} ({where}), first sample:")
                print(c.table())
        print(f"preferred over {trials} samples: {counts(picks)}")


def sliding(model: rdsr.Model, rng: np.random.Generator) -> None:
    length = model.length
    force = np.array([1.0, 1.2, -0.8])
    path = np.linspace(0.19, 0.33, 15)
    print(
        f"\n## Tracker: a contact sliding from 0.19 to 0.33 m in 10 mm steps, force "
        f"{force.tolist()} N"
    )
    for sigma in (0.0, 2e-4):
        est = rdsr.ContactEstimator(
            model, [rdsr.Contact(between=(LO, length))], sensor_sigma=max(sigma, 2e-4)
        )
        tracker = rdsr.ContactTracker(est)
        errs, stds, st, searches, times = [], [], [], [], []
        for s in path:
            ya, ys = simulate(model, [(float(s), force)])
            noisy = ys + (rng.normal(scale=sigma, size=ys.shape) if sigma else 0.0)
            t = time.perf_counter()
            r = tracker.update(ya, noisy)
            times.append(time.perf_counter() - t)
            errs.append(r.locations[0] - s)
            stds.append(r.location_std[0])
            st.append(r.status)
            searches.append(r.search)
        label = f"noise {sigma * 1e3:.1f} mm" if sigma else "noise-free"
        print(f"\n{label}: per sample error (mm) / std (mm) / search:")
        print(
            "  "
            + "; ".join(
                f"{s:.2f}: {e * 1e3:+.2g}/{d * 1e3:.2g}/{q[0]}"
                for s, e, d, q in zip(path, errs, stds, searches)
            )
        )
        print(
            f"max |error| {np.max(np.abs(errs)):.2e} m, RMS {np.sqrt(np.mean(np.square(errs))):.2e}"
            f" m; statuses: {counts(st)}; median update {statistics.median(times) * 1e3:.0f} ms"
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer samples")
    ap.add_argument("--seed", type=int, default=12)
    ap.add_argument("--trials", type=int, default=None, help="noisy trials per table cell")
    ap.add_argument(
        "--only",
        choices=["round_trips", "noise", "comparison", "sliding"],
        default=None,
        help="run one section (each section draws from its own seeded generator)",
    )
    args = ap.parse_args()
    trials = args.trials or (5 if args.quick else 30)
    paper = rdsr.Model.paper()

    def rng(section: int) -> np.random.Generator:
        return np.random.default_rng([args.seed, section])

    if args.only in (None, "round_trips"):
        round_trips(paper, 5 if args.quick else 20, rng(1), "paper basis")
        converged = rdsr.Model.paper(basis="converged")
        round_trips(converged, 2 if args.quick else 4, rng(2), "converged basis")
    if args.only in (None, "noise"):
        noise_table(paper, trials, rng(3))
    if args.only in (None, "comparison"):
        comparison(paper, rng(4), 3 if args.quick else 10)
    if args.only in (None, "sliding"):
        sliding(paper, rng(5))


if __name__ == "__main__":
    main()
