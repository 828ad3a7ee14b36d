"""Basis convergence study: which strain basis a robot needs.

Every candidate basis solves the same cases (actuations, each unloaded and with
a tip force in several directions) as a much richer reference basis; the
study reports, per candidate, the largest tip-position difference (m), the
largest sensor-length difference (m) and the median cold-solve time (s). The
converged basis is the candidate with the fewest coordinates (then the fewest
Gauss points per link, intervals times the points of its Magnus step: the cost
of the kinematics) that stays within both tolerances on every case the
reference can solve. A case the reference cannot solve (no stable equilibrium connected to
the straight arm: the arm would snap) is left out and listed; a case the
reference solves but a candidate does not disqualifies the candidate.

Solves run in the given ``concurrent.futures.Executor`` (a process pool, or a
Dask ``Client``'s executor) or serially. Units: m, N, s.
"""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from concurrent.futures import Executor
from dataclasses import dataclass, field

import numpy as np

from rdsr.model import BASES, Basis, ConvergenceError, Model, PointForce, all_strains
from rdsr.paper import CONFIGURATIONS

#: The reference of :func:`run`: all six strains at order 10, 64 sixth-order
#: intervals per link.
REFERENCE: Basis = all_strains(10, 64, magnus_order=6)
#: Tolerances of "converged" (m): tip position and every sensor length.
TIP_TOLERANCE = 1e-6
SENSOR_TOLERANCE = 1e-6
#: Wall-time bound of each solve of the study, s (far above any solve's need).
SOLVE_TIME_LIMIT = 600.0
#: Tip force of the loaded cases, N, along +-y and +-z of the global frame.
TIP_FORCE = 2.0
_DIRECTIONS: tuple[tuple[str, tuple[float, float, float]], ...] = (
    ("none", (0.0, 0.0, 0.0)),
    ("+y", (0.0, 1.0, 0.0)),
    ("-y", (0.0, -1.0, 0.0)),
    ("+z", (0.0, 0.0, 1.0)),
    ("-z", (0.0, 0.0, -1.0)),
)


@dataclass(frozen=True)
class Case:
    """One forward problem: a label, the actuation (per actuator: m or N) and a tip force (N)."""

    label: str
    actuation: tuple[float, ...]
    tip_force: tuple[float, float, float]


@dataclass(frozen=True)
class Outcome:
    """One case solved on one basis: tip position (m), sensor lengths (m), time (s),
    or the reason it failed."""

    tip: tuple[float, ...] | None
    sensors: tuple[float, ...] | None
    seconds: float
    error: str | None = None


@dataclass(frozen=True)
class BasisRow:
    """A candidate's agreement with the reference.

    Attributes:
        name: the candidate's name.
        basis: the candidate.
        n_dof: its generalised coordinates on this robot.
        tip_error: largest tip-position difference from the reference, m.
        sensor_error: largest sensor-length difference from the reference, m.
        solve_time: median cold-solve time over the cases, s.
        failed: labels of cases the reference solves and the candidate does not.
    """

    name: str
    basis: Basis
    n_dof: int
    tip_error: float
    sensor_error: float
    solve_time: float
    failed: tuple[str, ...]

    def within(self, tip_tolerance: float, sensor_tolerance: float) -> bool:
        """Whether the candidate meets both tolerances on every compared case."""
        return (
            not self.failed
            and self.tip_error <= tip_tolerance
            and self.sensor_error <= sensor_tolerance
        )


@dataclass(frozen=True)
class BasisStudy:
    """The study's result: one row per candidate, in the order given."""

    robot: str
    reference: Basis
    reference_dof: int
    reference_time: float
    rows: tuple[BasisRow, ...]
    compared: tuple[str, ...]
    left_out: tuple[tuple[str, str], ...]
    tip_tolerance: float = TIP_TOLERANCE
    sensor_tolerance: float = SENSOR_TOLERANCE
    cases: tuple[Case, ...] = field(default=(), repr=False)

    def converged(self) -> BasisRow | None:
        """The candidate with the fewest coordinates, then the fewest intervals,
        within both tolerances; None when no candidate is."""
        good = [r for r in self.rows if r.within(self.tip_tolerance, self.sensor_tolerance)]
        if not good:
            return None
        return min(good, key=lambda r: (r.n_dof, gauss_points(r.basis), r.solve_time))

    def table(self) -> str:
        """The convergence table as text (errors in m, times in ms)."""
        best = self.converged()
        lines = [
            f"robot {self.robot}: {len(self.compared)} cases compared with the reference "
            f"({self.reference.label}, {self.reference_dof} DOF, median solve "
            f"{1e3 * self.reference_time:.1f} ms); tolerances tip {self.tip_tolerance:g} m, "
            f"sensors {self.sensor_tolerance:g} m",
            f"{'basis':<12} {'DOF':>4} {'intervals':>9} {'step':>4} {'tip error m':>12} "
            f"{'sensor error m':>15} {'solve ms':>9}  verdict",
        ]
        for r in self.rows:
            verdict = "within" if r.within(self.tip_tolerance, self.sensor_tolerance) else "off"
            if r.failed:
                verdict = f"failed {len(r.failed)} case(s): {', '.join(r.failed[:3])}"
            if best is not None and r is best:
                verdict += "  <- converged"
            lines.append(
                f"{r.name:<12} {r.n_dof:>4} {r.basis.intervals:>9} {r.basis.magnus_order:>4} "
                f"{r.tip_error:>12.3e} "
                f"{r.sensor_error:>15.3e} {1e3 * r.solve_time:>9.2f}  {verdict}"
            )
        for label, why in self.left_out:
            lines.append(f"left out {label}: the reference has no solution ({why})")
        if best is None:
            lines.append("no candidate is within both tolerances: add richer candidates")
        return "\n".join(lines)


def gauss_points(basis: Basis) -> int:
    """Gauss points of the kinematics per soft link: intervals times the points
    of the Magnus step (2 for order 4, 3 for order 6)."""
    return basis.intervals * (3 if basis.magnus_order == 6 else 2)


def default_candidates(
    orders: Sequence[int] = (2, 3, 4, 5, 6, 7, 8),
    intervals: Sequence[int] = (8, 16, 32),
    magnus_orders: Sequence[int] = (4, 6),
) -> list[tuple[str, Basis]]:
    """The paper's basis, then all six strains at each of ``orders`` with each
    of ``intervals`` and each Magnus step of ``magnus_orders``."""
    out: list[tuple[str, Basis]] = [("paper", BASES["paper"])]
    for order in orders:
        for m in magnus_orders:
            for n in intervals:
                out.append((f"all6-o{order}", all_strains(order, n, m)))
    return out


def default_cases(model: Model, tip_force: float = TIP_FORCE) -> list[Case]:
    """The paper's configurations S1..S7 (for a robot with the paper's rods
    ``rod1..rod6``), each unloaded and with ``tip_force`` N along +-y and +-z.
    For another robot: seven seeded random actuations (length changes up to
    +-10 mm, or tensions 0..2 N), each with the same loads."""
    if list(model.actuator_names) == [f"rod{i}" for i in range(1, 7)]:
        acts = {
            name: tuple(float(a) for a in model.actuation_from_rod_lengths(rods))
            for name, rods in CONFIGURATIONS.items()
        }
    else:
        rng = np.random.default_rng(7)
        acts = {}
        for k in range(7):
            a = [
                float(rng.uniform(0.0, 2.0)) if c == "force" else float(rng.uniform(-0.01, 0.01))
                for c in model.actuator_controls
            ]
            acts[f"R{k + 1}"] = tuple(a)
    return [
        Case(f"{name} {d}", act, tuple(tip_force * c for c in u))  # type: ignore[arg-type]
        for name, act in acts.items()
        for d, u in _DIRECTIONS
    ]


def _model(text: str, basis: Basis) -> Model:
    """The model of ``text`` on ``basis``, built once per process and basis."""
    strain = tuple(sorted(basis.strain.items()))
    return _cached_model(text, strain, basis.intervals, basis.magnus_order)


@functools.lru_cache(maxsize=8)
def _cached_model(
    text: str, strain: tuple[tuple[str, int], ...], intervals: int, magnus_order: int
) -> Model:
    return Model.from_toml_str(text, basis=Basis(dict(strain), intervals, magnus_order))


def _solve(text: str, basis: Basis, case: Case) -> Outcome:
    """One case on one basis (runs in a worker; the model is cached per process)."""
    model = _model(text, basis)
    loads = [PointForce("tip", case.tip_force)] if any(case.tip_force) else []
    start = time.perf_counter()
    try:
        # No wall-time bound that a loaded machine could hit: a time limit would
        # change which cases are compared, never the answers.
        sol = model.solve(np.asarray(case.actuation), loads=loads, max_time_s=SOLVE_TIME_LIMIT)
    except ConvergenceError as e:
        return Outcome(None, None, time.perf_counter() - start, str(e).splitlines()[0])
    seconds = time.perf_counter() - start
    return Outcome(tuple(sol.tip_position), tuple(sol.sensor_lengths), seconds)


def _star(args: tuple[str, Basis, Case]) -> Outcome:
    return _solve(*args)


def run(
    text: str,
    candidates: Sequence[tuple[str, Basis]] | None = None,
    reference: Basis = REFERENCE,
    cases: Sequence[Case] | None = None,
    *,
    executor: Executor | None = None,
    tip_tolerance: float = TIP_TOLERANCE,
    sensor_tolerance: float = SENSOR_TOLERANCE,
    progress: Callable[[Iterable[Outcome], int], Iterable[Outcome]] | None = None,
) -> BasisStudy:
    """Runs the study on the robot file ``text``.

    Args:
        text: the robot file (TOML).
        candidates: (name, basis) pairs; default :func:`default_candidates`.
        reference: the much richer basis the candidates are compared with.
        cases: the forward problems; default :func:`default_cases`.
        executor: where the solves run (results do not depend on it); None: here.
        tip_tolerance, sensor_tolerance: the tolerances of "converged", m.
        progress: wraps the stream of outcomes (e.g. a tqdm with ``total``).

    Returns:
        The :class:`BasisStudy`; ``.converged()`` is the chosen basis.
    """
    for name, value in (("tip_tolerance", tip_tolerance), ("sensor_tolerance", sensor_tolerance)):
        if not (math.isfinite(value) and value > 0.0):
            raise ValueError(f"{name}: expected a finite tolerance > 0 m, got {value}")
    cands = list(default_candidates() if candidates is None else candidates)
    if not cands:
        raise ValueError("candidates: expected at least one (name, Basis)")
    base = Model.from_toml_str(text)
    case_list = list(default_cases(base) if cases is None else cases)
    if not case_list:
        raise ValueError("cases: expected at least one case")
    bases = [reference] + [b for _, b in cands]
    # Validate every basis here (a bad one is a named error, not a worker's traceback).
    dofs = [_model(text, b).n_dof for b in bases]
    tasks = [(text, b, c) for b in bases for c in case_list]
    stream: Iterable[Outcome] = (
        map(_star, tasks) if executor is None else executor.map(_star, tasks)
    )
    if progress is not None:
        stream = progress(stream, len(tasks))
    outcomes = list(stream)
    n = len(case_list)
    ref = outcomes[:n]
    compared = [i for i, o in enumerate(ref) if o.error is None]
    left_out = tuple((case_list[i].label, o.error or "") for i, o in enumerate(ref) if o.error)
    rows = []
    for k, (name, basis) in enumerate(cands):
        mine = outcomes[(k + 1) * n : (k + 2) * n]
        tip_err = sensor_err = 0.0
        failed = []
        for i in compared:
            o, r = mine[i], ref[i]
            if o.error is not None:
                failed.append(case_list[i].label)
                continue
            tip_err = max(tip_err, float(np.linalg.norm(np.subtract(o.tip, r.tip))))
            sensor_err = max(sensor_err, float(np.max(np.abs(np.subtract(o.sensors, r.sensors)))))
        times = [mine[i].seconds for i in range(n)]
        rows.append(
            BasisRow(
                name,
                Basis(dict(basis.strain), basis.intervals, basis.magnus_order),
                dofs[k + 1],
                tip_err,
                sensor_err,
                float(np.median(times)),
                tuple(failed),
            )
        )
    return BasisStudy(
        robot=base.name,
        reference=reference,
        reference_dof=dofs[0],
        reference_time=float(np.median([o.seconds for o in ref])),
        rows=tuple(rows),
        compared=tuple(case_list[i].label for i in compared),
        left_out=left_out,
        tip_tolerance=tip_tolerance,
        sensor_tolerance=sensor_tolerance,
        cases=tuple(case_list),
    )


def summary(study: BasisStudy) -> Mapping[str, object]:
    """The study as plain data (JSON-ready)."""
    best = study.converged()
    return {
        "robot": study.robot,
        "reference": {
            "strain": dict(study.reference.strain),
            "intervals": study.reference.intervals,
            "magnus_order": study.reference.magnus_order,
            "n_dof": study.reference_dof,
        },
        "tip_tolerance_m": study.tip_tolerance,
        "sensor_tolerance_m": study.sensor_tolerance,
        "compared": list(study.compared),
        "left_out": [{"case": c, "reason": r} for c, r in study.left_out],
        "rows": [
            {
                "name": r.name,
                "strain": dict(r.basis.strain),
                "intervals": r.basis.intervals,
                "magnus_order": r.basis.magnus_order,
                "n_dof": r.n_dof,
                "tip_error_m": r.tip_error,
                "sensor_error_m": r.sensor_error,
                "median_solve_s": r.solve_time,
                "failed": list(r.failed),
                "within": r.within(study.tip_tolerance, study.sensor_tolerance),
            }
            for r in study.rows
        ],
        "converged": None if best is None else f"{best.name} ({best.basis.label})",
    }
