"""``rdsr locate-contact``: contact localisation of one sample (docs/contact.md).

Kept out of :mod:`rdsr.cli`, which only registers it (:func:`add_parser`).
"""

from __future__ import annotations

import argparse
import math
from typing import Any

import numpy as np


def _range(text: str) -> tuple[float, float]:
    """``lo,hi`` arc lengths, m (checked by :class:`rdsr.Contact`)."""
    parts = [v for v in text.split(",") if v.strip()]
    try:
        lo, hi = (float(v) for v in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected lo,hi arc lengths in m, got {text!r}") from None
    return lo, hi


def add_parser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Registers ``locate-contact`` on the subcommand parsers of ``rdsr``."""
    from rdsr.cli import _add_robot, _floats, _positive

    p = sub.add_parser(
        "locate-contact",
        help="locate contacts (force points at unknown arc lengths) in one sample",
        description=(
            "Estimates each contact's arc length within its range jointly with the forces "
            "and the shape (docs/contact.md); --compare ranks a tip load, one contact and "
            "two contacts by BIC."
        ),
    )
    _add_robot(p)
    p.add_argument(
        "--rod-lengths",
        type=_floats,
        required=True,
        metavar="a,b,c,...",
        help="absolute actuator readings, m, one per actuator (length-controlled)",
    )
    p.add_argument(
        "--sensor-lengths",
        type=_floats,
        required=True,
        metavar="s1,s2,...",
        help="sensor length changes, m, one per sensor",
    )
    p.add_argument(
        "--between",
        type=_range,
        action="append",
        metavar="LO,HI",
        help="a contact's arc-length range, m (repeat for several; default 0.1,tip)",
    )
    p.add_argument(
        "--sensor-sigma", type=_positive, default=5e-4, metavar="M", help="sensor std (5e-4 m)"
    )
    p.add_argument(
        "--compare", action="store_true", help="also rank tip / contact / two contacts (BIC)"
    )
    p.add_argument("--json", action="store_true", help="print the result as JSON (SI units)")
    p.set_defaults(func=run)


def _result_dict(r: Any) -> dict[str, object]:
    return {
        "status": r.status,
        "reason": r.reason,
        "force_points_m": r.force_points.tolist(),
        "located": r.located.tolist(),
        "location_std_m": r.location_std.tolist(),
        "forces_n": r.forces.tolist(),
        "force_std_n": r.force_std.tolist(),
        "chi2": r.chi2,
        "degrees_of_freedom": r.degrees_of_freedom,
        "p_value": r.p_value if math.isfinite(r.p_value) else None,
        "aic": r.aic,
        "bic": r.bic,
        "search": r.search,
        "starts": r.starts,
        "failed_starts": r.failed_starts,
        "evaluations": r.evaluations,
        "elapsed_s": r.elapsed_s,
    }


def run(args: argparse.Namespace) -> int:
    """Runs ``rdsr locate-contact``; returns the exit status."""
    import rdsr
    from rdsr.cli import EXIT_OK, _dump_json

    model = rdsr.Model.from_toml(args.robot) if args.robot else rdsr.Model.paper()
    if len(args.rod_lengths) != model.n_actuators:
        raise ValueError(
            f"--rod-lengths: expected {model.n_actuators} values, got {len(args.rod_lengths)}"
        )
    if any(c != "length" for c in model.actuator_controls):
        raise ValueError("--rod-lengths: every actuator must be length-controlled")
    ya = np.asarray(model.actuation_from_rod_lengths(args.rod_lengths), dtype=float)
    ys = np.asarray(args.sensor_lengths, dtype=float)
    ranges = args.between or [(0.1, model.length)]
    contacts = []
    for i, (lo, hi) in enumerate(ranges):
        try:
            contacts.append(rdsr.Contact(between=(lo, hi)))
        except ValueError as e:
            raise ValueError(f"--between[{i}]: {e}") from None
    try:
        est = rdsr.ContactEstimator(model, contacts, sensor_sigma=args.sensor_sigma)
    except ValueError as e:
        raise ValueError(str(e).replace("force_points[", "--between[")) from None
    r = est.estimate(ya, ys)
    result: dict[str, object] = {"robot": model.name, "contact": _result_dict(r)}
    comparison = None
    if args.compare:
        comparison = rdsr.compare_contact_models(model, ya, ys, sensor_sigma=args.sensor_sigma)
        result["comparison"] = {
            "criterion": comparison.criterion,
            "preferred": comparison.preferred,
            "weights": comparison.weights,
            "hypotheses": {n: _result_dict(h) for n, h in comparison.results.items()},
        }
    if args.json:
        _dump_json(result)
        return EXIT_OK
    print(f"robot: {model.name}; status: {r.status}" + (f" ({r.reason})" if r.reason else ""))
    for s, sd, loc, f in zip(r.force_points, r.location_std, r.located, r.forces):
        where = f"{s:.4f} +- {sd:.4f} m" if loc else f"{s:.4f} m (fixed)"
        print(f"  force at {where}: [{f[0]:.3f}, {f[1]:.3f}, {f[2]:.3f}] N")
    print(f"chi2 {r.chi2:.4g} at {r.degrees_of_freedom} dof, BIC {r.bic:.4g}")
    if comparison is not None:
        print(comparison.table())
        print(f"preferred ({comparison.criterion}): {comparison.preferred}")
    return EXIT_OK
