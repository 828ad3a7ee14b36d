"""Seeded fuzz of estimator inputs: every call returns an estimate with a status
or raises a typed error (ValueError, rdsr.ConvergenceError), within the time
bound; an "ok" estimate of an uncorrupted sample agrees with the truth within
its own covariance."""

from __future__ import annotations

import time

import numpy as np

import rdsr

S7 = (0.15, 0.163, 0.163, 0.319, 0.313, 0.319)


def test_fuzzed_inputs_give_a_status_or_a_typed_error() -> None:
    paper = rdsr.Model.paper()
    rng = np.random.default_rng(20240608)
    actuation = paper.actuation_from_rod_lengths(list(S7))
    truths = []
    for _ in range(3):
        f = rng.uniform(-1.5, 1.5, 3)
        truths.append((f, paper.solve(actuation, [rdsr.PointForce("tip", f)])))
    counts = dict.fromkeys(["tried", "typed error", "status", "crash", "hang", "silent wrong"], 0)
    statuses: dict[str, int] = {}
    t_end = time.perf_counter() + 20.0
    while counts["tried"] < 150 and time.perf_counter() < t_end:
        f, truth = truths[rng.integers(len(truths))]
        ya = np.array(truth.actuator_lengths, dtype=float)
        ys = np.array(truth.sensor_lengths, dtype=float)
        kwargs: dict[str, object] = {"sensor_sigma": float(10 ** rng.uniform(-5, -2))}
        kind = rng.integers(9)
        corrupted = True
        if kind == 0:
            ys[rng.integers(18)] = rng.choice([np.nan, np.inf, -np.inf])
        elif kind == 1:
            ys[rng.integers(18)] = rng.choice([1e300, -1e300, 5.0, -5.0, 1e6])
        elif kind == 2:
            ya[rng.integers(6)] = rng.choice([np.nan, 1e300, -0.5])
        elif kind == 3:
            ys = ys[: rng.integers(18)]  # wrong shape
        elif kind == 4:
            mask = rng.random(18) < 0.3
            kwargs["sensor_mask"] = mask
            ys[~mask] = np.nan
            corrupted = False
        elif kind == 5:
            kwargs["sensor_sigma"] = float(rng.choice([0.0, -1e-3, np.nan, np.inf]))
        elif kind == 6:
            kwargs["force_prior_sigma"] = float(10 ** rng.uniform(-2, 1))
            ys = ys + rng.normal(0, 1e-3, 18)
        elif kind == 7:
            ys = ys * rng.choice([-1.0, 1e3, 1e-3])
        else:
            # Noise at the stated sigma, small enough (<= 0.5 mm) for the linearised
            # covariance to hold.
            kwargs["sensor_sigma"] = float(10 ** rng.uniform(-5, -3.3))
            ys = ys + rng.normal(0, kwargs["sensor_sigma"], 18)  # type: ignore[arg-type]
            corrupted = False
        counts["tried"] += 1
        t0 = time.perf_counter()
        try:
            e = rdsr.Estimator(paper, **kwargs).estimate(ya, ys)  # type: ignore[arg-type]
        except (ValueError, rdsr.ConvergenceError):
            counts["typed error"] += 1
            continue
        except Exception:
            counts["crash"] += 1
            continue
        finally:
            if time.perf_counter() - t0 > 0.5 + 0.5:
                counts["hang"] += 1
        counts["status"] += 1
        statuses[e.status] = statuses.get(e.status, 0) + 1
        assert e.status in ("ok", "misfit", "unobservable", "bound_active")
        if e.status == "ok":
            # Silent wrong: an "ok" fit of a grossly corrupted sample, or an "ok"
            # estimate off the truth by more than 6 posterior standard deviations.
            d = e.forces[0] - f
            m2 = float(d @ np.linalg.solve(e.force_covariance, d))
            if (kind == 1 and abs(ys).max() >= 5.0) or (not corrupted and m2 > 36.0):
                counts["silent wrong"] += 1
    print(counts, statuses)
    assert counts["tried"] >= 100
    assert counts["crash"] == counts["hang"] == counts["silent wrong"] == 0
    assert counts["typed error"] + counts["status"] == counts["tried"]
