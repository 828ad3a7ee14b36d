"""The public :class:`Model` and :class:`PointForce` over the Rust core.

A thin layer: it resolves ``"tip"`` to an arc length, turns :class:`PointForce`
objects into the ``(at_m, force, moment)`` tuples ``rdsr._core`` takes, and
forwards everything else. Shapes and finiteness are checked again in the core,
which raises ``ValueError`` naming the argument and the expected shape.

Besides forward statics (:meth:`Model.solve`) the model offers the sensitivity
analysis of docs/method.md section 6 (:meth:`Model.sensitivity`,
:meth:`Model.strain_sensitivity`) and inverse statics
(:meth:`Model.rod_commands_for_tip`).
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from importlib import resources
from typing import Literal, NamedTuple, Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rdsr import _core
from rdsr._core import ConvergenceError, Sensitivity, StaticSolution

#: File name of the bundled robot of the paper (Wang, Feliu-Talegon et al., T-RO 2026).
PAPER_ROBOT = "rdsr_2module.toml"

ArcLength = Union[float, Literal["tip"]]


def paper_robot_text() -> str:
    """The bundled paper robot file (``robots/rdsr_2module.toml``), as text."""
    return resources.files("rdsr").joinpath("robots", PAPER_ROBOT).read_text(encoding="utf-8")

#: Default size limits of a robot model (``gvs_core::Limits``, crates/gvs-core/src/limits.rs):
#: ``max_dof`` (generalised coordinates), ``max_unknowns`` (coordinates plus
#: length-controlled actuator forces, the solver's dense system), ``max_segments``
#: (Magnus intervals plus rigid links), ``max_length_points`` (length-quadrature
#: points of all actuator and sensor paths), ``max_dense_bytes`` (K, the solver's four
#: (n + n_L)^2 matrices and the path gradients, bytes), ``max_bytes`` (estimate of the
#: whole model and a workspace, bytes). A file exceeding one is refused before
#: anything large is allocated.
DEFAULT_LIMITS: Mapping[str, int] = dict(_core.default_limits())


def _limits(limits: Mapping[str, int] | None) -> dict[str, int] | None:
    """``limits`` checked to be a mapping of known keys to ints >= 0 (None: defaults)."""
    if limits is None:
        return None
    if not isinstance(limits, Mapping):
        raise TypeError(f"limits: expected a mapping of str to int, got {type(limits).__name__}")
    out: dict[str, int] = {}
    for k, v in limits.items():
        if k not in DEFAULT_LIMITS:
            raise ValueError(f"limits: unknown key {k!r}; expected one of {sorted(DEFAULT_LIMITS)}")
        if isinstance(v, bool) or not isinstance(v, int) or v < 0:
            raise ValueError(f"limits[{k!r}]: expected an int >= 0, got {v!r}")
        out[k] = v
    return out


class Basis(NamedTuple):
    """A strain basis for every soft link of a robot.

    Attributes:
        strain: polynomial order per active strain component (``torsion``,
            ``bend_y``, ``bend_z``, ``elongation``, ``shear_y``, ``shear_z``);
            an absent component is inactive (held at its straight, unstretched value).
        intervals: Magnus intervals per soft link.
        magnus_order: order of the Magnus step of every interval: 4 (two Gauss
            points, the GVS papers' step) or 6 (three Gauss points; a smooth
            strain field needs far fewer intervals for the same error).
    """

    strain: Mapping[str, int]
    intervals: int
    magnus_order: int = 4

    @property
    def label(self) -> str:
        """E.g. ``"torsion 4, bend_y 4, ..., 16 intervals"`` (``"... 8 sixth-order
        intervals"`` with the sixth-order step)."""
        comps = ", ".join(f"{c} {o}" for c, o in self.strain.items())
        step = " sixth-order" if self.magnus_order == 6 else ""
        return f"{comps}, {self.intervals}{step} intervals"


STRAIN_COMPONENTS: tuple[str, ...] = (
    "torsion",
    "bend_y",
    "bend_z",
    "elongation",
    "shear_y",
    "shear_z",
)


def all_strains(order: int, intervals: int, magnus_order: int = 4) -> Basis:
    """The basis with all six strain components at ``order`` and ``intervals``
    per link, Magnus steps of order ``magnus_order`` (4 or 6)."""
    return Basis({c: order for c in STRAIN_COMPONENTS}, intervals, magnus_order)


#: Named bases (``basis=`` of :meth:`Model.paper`, :meth:`Model.from_toml` and
#: :meth:`Model.from_toml_str`). ``"paper"``: the paper's, bending and elongation
#: only (18 coordinates on the bundled robot); it is off by up to about a
#: centimetre at the tip of the bundled soft arm because that silicone is soft in
#: torsion and shear. ``"converged"`` (all six strains at order 7, 8 sixth-order
#: Magnus intervals per link: 96 coordinates): the smallest and cheapest basis that
#: keeps the bundled robot's tip within 1 um and every sensor length within 1e-3 mm
#: of a much richer basis over the paper's configurations S1..S7, unloaded and with
#: 2 N tip forces (chosen by :func:`rdsr.basis_study.run`, ``rdsr basis-study``;
#: see docs/basis.md). For another robot, run that study on its file.
BASES: Mapping[str, Basis] = {
    "paper": Basis({"bend_y": 3, "bend_z": 3, "elongation": 0}, 8),
    "converged": all_strains(7, 8, magnus_order=6),
}

BasisArg = Union[None, str, Basis, Mapping[str, object]]


def _basis(basis: BasisArg) -> Basis | None:
    """``basis`` resolved to a :class:`Basis` (None: keep the file's own)."""
    if basis is None:
        return None
    if isinstance(basis, str):
        if basis not in BASES:
            choices = ", ".join(repr(b) for b in BASES)
            raise ValueError(f"basis: expected one of {choices} or a Basis, got {basis!r}")
        return BASES[basis]
    if isinstance(basis, Basis):
        b = basis
    elif isinstance(basis, Mapping) and (
        {"strain", "intervals"} <= set(basis) <= {"strain", "intervals", "magnus_order"}
    ):
        b = Basis(
            basis["strain"],  # type: ignore[arg-type]
            basis["intervals"],  # type: ignore[arg-type]
            basis.get("magnus_order", 4),  # type: ignore[arg-type]
        )
    else:
        raise TypeError(
            "basis: expected None, a name, a Basis or a mapping with keys 'strain', "
            f"'intervals' (and optionally 'magnus_order'), got {basis!r}"
        )
    if not isinstance(b.strain, Mapping) or not b.strain:
        raise ValueError(
            f"basis.strain: expected a non-empty mapping of component to order, got {b.strain!r}"
        )
    for c, o in b.strain.items():
        if c not in STRAIN_COMPONENTS:
            raise ValueError(
                f"basis.strain: unknown component {c!r}; expected one of {STRAIN_COMPONENTS}"
            )
        if isinstance(o, bool) or not isinstance(o, int) or o < 0:
            raise ValueError(f"basis.strain[{c!r}]: expected an order (int >= 0), got {o!r}")
    if isinstance(b.intervals, bool) or not isinstance(b.intervals, int) or b.intervals < 1:
        raise ValueError(f"basis.intervals: expected an int >= 1, got {b.intervals!r}")
    if isinstance(b.magnus_order, bool) or b.magnus_order not in (4, 6):
        raise ValueError(f"basis.magnus_order: expected 4 or 6, got {b.magnus_order!r}")
    return Basis(dict(b.strain), b.intervals, b.magnus_order)


def with_basis(text: str, basis: BasisArg) -> str:
    """The robot file ``text`` with every soft link's basis replaced by ``basis``
    (a name of :data:`BASES`, a :class:`Basis`, or None for the text unchanged).
    Everything else is kept; the result has no comments."""
    b = _basis(basis)
    if b is None:
        return text
    return _core.robot_file_with_basis(text, dict(b.strain), b.intervals, b.magnus_order)


#: Linearisations of the sensitivity ellipsoid (docs/method.md section 6): the
#: paper's (M11, actuator forces fixed), actuators locked at their lengths, and
#: the exact derivative of the forward problem.
VARIANTS: tuple[str, ...] = ("paper", "locked", "exact")
#: Frames of forces and ellipsoids: the point's body frame (x = backbone tangent) or global.
FRAMES: tuple[str, ...] = ("local", "global")

Variant = Literal["paper", "locked", "exact"]
FrameName = Literal["local", "global"]


def _name(argument: str, value: object, allowed: tuple[str, ...]) -> str:
    """``value`` if it is one of ``allowed``; else ValueError naming ``argument`` and choices."""
    if not isinstance(value, str) or value not in allowed:
        choices = ", ".join(repr(a) for a in allowed)
        raise ValueError(f"{argument}: expected one of {choices}, got {value!r}")
    return value


class TipCommand(NamedTuple):
    """Rod commands for a tip position (:meth:`Model.rod_commands_for_tip`).

    Attributes:
        actuation: shape (n_actuators,): the commanded length changes, m
            (force-controlled entries are passed through from ``start``, N).
        position: the reached position of the point, m, global frame, shape (3,).
        error: ``|position - target|``, m.
        iterations: Gauss-Newton iterations.
        converged: whether ``error`` is within the tolerance.
    """

    actuation: NDArray[np.float64]
    position: NDArray[np.float64]
    error: float
    iterations: int
    converged: bool


def _vector3(name: str, value: ArrayLike) -> NDArray[np.float64]:
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{name}: expected an array of floats of shape (3,): {e}") from None
    if arr.shape != (3,):
        raise ValueError(f"{name}: expected shape (3,), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: entries must be finite, got {arr.tolist()}")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False, init=False)
class PointForce:
    """A point load on the backbone.

    Attributes:
        at: arc length of the load point from the base, m, or ``"tip"``.
        force: force, N, global frame, shape (3,).
        moment: moment, N m, global frame, shape (3,); ``None`` means zero.
    """

    at: ArcLength
    force: NDArray[np.float64]
    moment: NDArray[np.float64]

    def __init__(self, at: ArcLength, force: ArrayLike, moment: ArrayLike | None = None) -> None:
        if isinstance(at, str):
            if at != "tip":
                raise ValueError(f"PointForce.at: expected an arc length in m or 'tip', got {at!r}")
        else:
            try:
                at = float(at)
            except (TypeError, ValueError):
                raise ValueError(
                    f"PointForce.at: expected an arc length in m or 'tip', got {at!r}"
                ) from None
            if not math.isfinite(at):
                raise ValueError(f"PointForce.at: must be a finite arc length in m, got {at}")
        object.__setattr__(self, "at", at)
        object.__setattr__(self, "force", _vector3("PointForce.force", force))
        object.__setattr__(
            self, "moment", _vector3("PointForce.moment", np.zeros(3) if moment is None else moment)
        )

    def arc_length(self, model: Model) -> float:
        """Arc length of the load point on ``model``, m."""
        return model.length if self.at == "tip" else float(self.at)

    def __repr__(self) -> str:
        return (
            f"PointForce(at={self.at!r}, force={self.force.tolist()}, "
            f"moment={self.moment.tolist()})"
        )


class Model:
    """A continuum-robot model built from a robot file (TOML).

    Immutable and safe to share between threads; a solve releases the GIL.
    Build one with :meth:`paper`, :meth:`from_toml` or :meth:`from_toml_str`.

    Picklable (for ``multiprocessing``, ``concurrent.futures`` and Dask): a model
    travels as its robot file text and size limits and is rebuilt bitwise the
    same. Its :class:`StaticSolution`, :class:`Estimator` and :class:`Estimate`
    objects pickle too, each with its fields exact; objects pickled together share
    one model again after unpickling. An unpickled estimator is a fresh one (it does
    not carry the memory of its last good estimate); a :class:`Tracker` (a stream's
    state) does not pickle.
    """

    __slots__ = ("_core",)

    def __init__(self, core: _core.Model) -> None:
        if not isinstance(core, _core.Model):
            raise TypeError(
                "Model(...) wraps an rdsr._core.Model; use Model.paper(), "
                "Model.from_toml(path) or Model.from_toml_str(text)"
            )
        self._core = core

    # ------------------------------------------------------------ loading ----

    @classmethod
    def paper(cls, basis: BasisArg = "paper") -> Model:
        """The two-module rod-driven arm of the paper (bundled ``robots/rdsr_2module.toml``).

        Its unpublished parameters (rod angles, sensor placement, density) are
        assumptions stated in the file.

        Args:
            basis: ``"paper"`` (the paper's 18-coordinate basis, bending and
                elongation only, as in the file), ``"converged"`` (all six strains,
                converged for this soft material; see :data:`BASES`) or a :class:`Basis`.
        """
        return cls.from_toml_str(paper_robot_text(), basis=basis)

    @classmethod
    def from_toml(
        cls,
        path: str | os.PathLike[str],
        *,
        limits: Mapping[str, int] | None = None,
        basis: BasisArg = None,
    ) -> Model:
        """Reads a robot file.

        Args:
            path: the TOML file (UTF-8).
            limits: size limits overriding :data:`DEFAULT_LIMITS` (any subset of its
                keys: ``max_dof``, ``max_unknowns``, ``max_segments``, ``max_length_points``,
                ``max_dense_bytes``, ``max_bytes``; bytes in bytes).
            basis: None (the file's own basis), a name of :data:`BASES` or a
                :class:`Basis` replacing the basis of every soft link.

        Raises:
            rdsr.RobotFileError: the file is invalid, not UTF-8 (the message names
                the file), or its model would exceed ``limits`` (the message states
                the sizes it would need).
            OSError: the file cannot be read.
        """
        b = _basis(basis)
        model = cls(_core.Model.from_toml(os.fspath(path), _limits(limits)))
        if b is None:
            return model
        # The file is valid UTF-8 TOML (the core read it): replace its basis.
        with open(os.fspath(path), encoding="utf-8") as f:
            text = f.read()
        return cls.from_toml_str(text, limits=limits, basis=b)

    @classmethod
    def from_toml_str(
        cls, text: str, *, limits: Mapping[str, int] | None = None, basis: BasisArg = None
    ) -> Model:
        """Parses a robot file given as text; ``limits`` and ``basis`` as in
        :meth:`from_toml`. Raises :class:`rdsr.RobotFileError`."""
        return cls(_core.Model.from_toml_str(with_basis(text, basis), _limits(limits)))

    # --------------------------------------------------------- properties ----

    @property
    def name(self) -> str:
        """Robot name."""
        return self._core.name

    @property
    def n_dof(self) -> int:
        """Number of generalised (strain) coordinates."""
        return self._core.n_dof

    @property
    def basis(self) -> str:
        """The strain basis in words: per soft link its active components with
        their orders and its Magnus intervals, then the number of coordinates
        (solutions and estimates carry the same text as ``.basis``)."""
        return self._core.basis

    @property
    def strain_orders(self) -> list[tuple[str, dict[str, int], int]]:
        """Per soft link: (name, {component: order} of the active strain
        components, Magnus intervals)."""
        return self._core.strain_orders

    @property
    def n_actuators(self) -> int:
        """Number of actuators."""
        return len(self._core.actuator_names)

    @property
    def actuator_names(self) -> list[str]:
        """Actuator names, in model order."""
        return self._core.actuator_names

    @property
    def sensor_names(self) -> list[str]:
        """Sensor names, in model order."""
        return self._core.sensor_names

    @property
    def actuator_controls(self) -> list[str]:
        """Per actuator ``"length"`` (actuation in m) or ``"force"`` (actuation in N)."""
        return self._core.actuator_controls

    @property
    def actuator_nominal_lengths(self) -> NDArray[np.float64]:
        """Absolute actuator readings of the straight arm, m, shape (n_actuators,)."""
        return self._core.actuator_nominal_lengths

    @property
    def length(self) -> float:
        """Backbone arc length, m."""
        return self._core.length

    @property
    def gravity(self) -> NDArray[np.float64]:
        """Gravity of the robot file, m/s^2, global frame, shape (3,)."""
        return self._core.gravity

    # ---------------------------------------------------------- algorithms ----

    def actuation_from_rod_lengths(self, lengths: ArrayLike) -> NDArray[np.float64]:
        """Absolute rod readings (m, shape (n_actuators,)) to length changes (m)."""
        return self._core.actuation_from_rod_lengths(lengths)

    def solve(
        self,
        actuation: ArrayLike,
        loads: Iterable[PointForce] = (),
        gravity: ArrayLike | None = None,
        start: StaticSolution | None = None,
        *,
        max_iterations: int | None = None,
        max_time_s: float | None = None,
        max_section_turn: float | None = None,
    ) -> StaticSolution:
        """Forward statics: the stable equilibrium shape, actuator forces and sensor lengths.

        Args:
            actuation: shape (n_actuators,): per actuator its length change, m
                (``"length"`` control), or its tension, N (``"force"`` control).
            loads: point loads, :class:`PointForce` (global frame).
            gravity: m/s^2, global frame, shape (3,); ``None`` uses the robot file's.
            start: a previous solution of this model to warm-start from.
            max_iterations: Newton iterations per attempt (core default 60).
            max_time_s: wall-time cap of the solve, s (core default 2).
            max_section_turn: largest rotation of any section by one solver step,
                rad (core default 0.5). A direct solve with a larger step, or
                one that ends on an unstable equilibrium, continues in load and
                actuation from its start (the straight arm, or ``start`` and
                its inputs), so that the answer is the stable equilibrium
                connected to the start (``solution.stable``,
                ``solution.min_projected_eigenvalue``).

        The solution keeps ``loads`` (as ``(at_m, force, moment)`` tuples,
        ``solution.loads``) and ``actuation`` (``solution.actuation``) for
        the sensitivity analysis.

        Raises:
            ValueError: a malformed argument (the message names it and the expected shape).
            rdsr.ConvergenceError: the solver found no stable equilibrium connected
                to its start, or did not converge (carries ``reason``,
                ``iterations``, ``residual_norm``, ``q``, ``u``).
        """
        return self._core.solve(
            actuation,
            self._load_tuples(loads),
            gravity=gravity,
            start=start,
            max_iterations=max_iterations,
            max_time_s=max_time_s,
            max_section_turn=max_section_turn,
        )

    def solve_many(
        self,
        actuations: ArrayLike,
        loads: Iterable[PointForce] | Sequence[Iterable[PointForce]] = (),
        gravity: ArrayLike | None = None,
        *,
        max_iterations: int | None = None,
        max_time_s: float | None = None,
        max_section_turn: float | None = None,
        return_errors: bool = False,
    ) -> list[StaticSolution | Exception]:
        """Forward statics of many problems at once, on every core.

        Row ``i`` gives bitwise the result of ``solve(actuations[i], loads_i,
        gravity)`` (no warm start); the GIL is released once for the whole batch.

        Args:
            actuations: shape (k, n_actuators), per row as ``actuation`` of :meth:`solve`.
            loads: one list of :class:`PointForce` for every row, or k lists (one per row).
            gravity, max_iterations, max_time_s, max_section_turn: as in :meth:`solve`
                (``max_time_s`` bounds each row).
            return_errors: False: the first failed row's error is raised (its ``row``
                attribute set); True: a failed row's entry is its exception.

        Returns:
            k entries in row order: a :class:`StaticSolution` per row (or the row's
            exception with ``return_errors``).
        """
        acts = np.asarray(actuations, dtype=float)
        if acts.ndim != 2:
            raise ValueError(
                f"actuations: expected shape (k, {self.n_actuators}), got {acts.shape}"
            )
        rows = list(loads)
        if rows and not isinstance(rows[0], PointForce):
            if len(rows) != acts.shape[0]:
                raise ValueError(
                    f"loads: expected one list of PointForce for all rows or {acts.shape[0]} "
                    f"lists (one per row), got {len(rows)} lists"
                )
            per_row = [self._load_tuples(r) for r in rows]
        else:
            shared = self._load_tuples(rows)
            per_row = [shared] * acts.shape[0]
        return self._core.solve_many(
            acts,
            per_row,
            gravity=gravity,
            max_iterations=max_iterations,
            max_time_s=max_time_s,
            max_section_turn=max_section_turn,
            return_errors=return_errors,
        )

    # ----------------------------------------------------------- geometry ----

    def arc_length(self, at: ArcLength, argument: str = "at") -> float:
        """``at`` as an arc length, m: ``"tip"`` is :attr:`length`; a number is
        checked to be finite and on the backbone ``[0, length]``.

        Raises:
            ValueError: naming ``argument``.
        """
        if isinstance(at, str):
            if at != "tip":
                raise ValueError(f"{argument}: expected an arc length in m or 'tip', got {at!r}")
            return self.length
        try:
            x = float(at)
        except (TypeError, ValueError):
            raise ValueError(
                f"{argument}: expected an arc length in m or 'tip', got {at!r}"
            ) from None
        tol = 1e-12 * max(self.length, 1.0)
        if not (math.isfinite(x) and -tol <= x <= self.length + tol):
            raise ValueError(
                f"{argument}: arc length {x} m lies outside the backbone [0, {self.length}] m"
            )
        return x

    @property
    def links(self) -> list[tuple[str, str, float, float]]:
        """The links in chain order: ``(name, "soft" or "rigid", start m, length m)``."""
        return self._core.links

    @property
    def actuator_spans(self) -> NDArray[np.float64]:
        """Start and end arc lengths of the actuators, m, shape (n_actuators, 2)."""
        return self._core.actuator_spans

    @property
    def sensor_spans(self) -> NDArray[np.float64]:
        """Start and end arc lengths of the sensor pieces, m, shape (n_sensors, 2)."""
        return self._core.sensor_spans

    def actuator_offsets(self, index: int, X: ArrayLike) -> NDArray[np.float64]:
        """Local offset ``d(X)`` of actuator ``index`` (m, body frame) at arc lengths ``X``
        (m, shape (k,)); shape (k, 3). The actuator's global path is ``p(X) + R(X) d(X)``."""
        return self._core.actuator_offsets(int(index), X)

    def sensor_offsets(self, index: int, X: ArrayLike) -> NDArray[np.float64]:
        """Local offset ``d(X)`` of sensor piece ``index`` (m, body frame) at arc lengths
        ``X`` (m, shape (k,)); shape (k, 3)."""
        return self._core.sensor_offsets(int(index), X)

    # -------------------------------------------------------- sensitivity ----

    def _solution(self, solution: object) -> StaticSolution:
        if isinstance(solution, _core.Estimate):
            return solution.solution
        if not isinstance(solution, StaticSolution):
            raise TypeError(
                f"solution: expected rdsr.StaticSolution (or rdsr.Estimate), "
                f"got {type(solution).__name__}"
            )
        return solution

    def sensitivity(
        self,
        solution: StaticSolution,
        at: ArcLength = "tip",
        variant: Variant = "paper",
        frame: FrameName = "global",
    ) -> Sensitivity:
        """The sensitivity ellipsoid (docs/method.md section 6) at one body point.

        ``Jh`` (n_sensors x 3, m/N) maps a small force at the point to the
        change of the sensor length changes; ``S = Jh^T Jh`` (m^2/N^2) has the
        eigenvalues ``lambda_1 <= lambda_2 <= lambda_3`` and the eigenvectors
        ``nu_i`` (columns of ``axes``); ``sqrt(lambda_i)`` is the sensor-length
        change per newton along ``nu_i``. The paper's ``M = S^-1`` is
        ``paper_m``.

        Args:
            solution: a solution of this model (:meth:`solve`, or an
                estimate's ``solution``); the loads, actuation and gravity it
                was solved with are used, so they are not passed again.
            at: arc length of the force point, m, or ``"tip"``.
            variant: ``"paper"`` (M11: actuator forces fixed, elastic K only),
                ``"locked"`` (length-controlled actuators held at their
                lengths, elastic K only) or ``"exact"`` (the implicit-function
                derivative of the whole forward problem, geometric stiffness of
                rod forces, gravity and loads included).
            frame: ``"global"`` or ``"local"`` (the point's body frame, x =
                backbone tangent) for the force components, ``jacobian``,
                ``matrix`` and ``axes``.

        Raises:
            ValueError: ``at`` off the backbone, an unknown ``variant`` or
                ``frame``, or a ``solution`` of another model (each message
                names the argument and the allowed values).
        """
        return self.sensitivities(solution, (at,), variant, frame)[0]

    def sensitivities(
        self,
        solution: StaticSolution,
        at: ArcLength | Sequence[ArcLength] = ("tip",),
        variant: Variant = "paper",
        frame: FrameName = "global",
    ) -> list[Sensitivity]:
        """:meth:`sensitivity` at several points ``at`` (m or ``"tip"``) of one
        solution, sharing one analysis (factorisations computed once)."""
        sol = self._solution(solution)
        points = [at] if isinstance(at, (str, int, float)) else list(at)
        if not points:
            raise ValueError("at: expected at least one arc length in m or 'tip'")
        names = [f"at[{i}]" for i in range(len(points))] if len(points) > 1 else ["at"]
        xs = [self.arc_length(a, name) for a, name in zip(points, names)]
        return self._core.sensitivities(
            sol, xs, _name("variant", variant, VARIANTS), _name("frame", frame, FRAMES)
        )

    def strain_sensitivity(
        self,
        actuation: ArrayLike,
        force: ArrayLike,
        at: ArcLength = "tip",
        gravity: ArrayLike | None = None,
    ) -> float:
        """The strain sensitivity dS (docs/method.md M12, paper eq. 23), m.

        Two nonlinear forward solves with the same ``actuation`` (as
        :meth:`solve`) and ``gravity`` (m/s^2, global; ``None`` = the robot
        file's): without load, and with ``force`` (N, global frame, shape (3,))
        at ``at`` (m or ``"tip"``), warm-started from the first.
        ``dS = sqrt(sum_i (s_i|F - s_i|0)^2)`` over the sensor length changes
        ``s_i`` (m). For a small force ``dS ~ |Jh e| |F|`` with the ``"exact"``
        ``Jh`` (:meth:`sensitivity`).

        Raises:
            ValueError: bad ``at`` or ``force`` (named).
            rdsr.ConvergenceError: a forward solve did not converge.
        """
        x = self.arc_length(at)
        f = _vector3("force", force)
        base = self.solve(actuation, gravity=gravity)
        return self._core.strain_sensitivity(base, x, f, "global")

    def strain_sensitivity_at(
        self,
        solution: StaticSolution,
        force: ArrayLike,
        at: ArcLength = "tip",
        frame: FrameName = "global",
    ) -> float:
        """dS (M12, m) of adding ``force`` (N, shape (3,), in ``frame``) at ``at``
        to a given ``solution`` (which keeps its own loads, actuation and
        gravity). A ``"local"`` force is turned into the global frame with the
        point's rotation at ``solution`` and then held fixed (a dead load)."""
        sol = self._solution(solution)
        x = self.arc_length(at)
        f = _vector3("force", force)
        return self._core.strain_sensitivity(sol, x, f, _name("frame", frame, FRAMES))

    # ----------------------------------------------------- inverse statics ----

    def rod_commands_for_tip(
        self,
        target: ArrayLike,
        loads: Iterable[PointForce] = (),
        start: ArrayLike | TipCommand | StaticSolution | None = None,
        *,
        at: ArcLength = "tip",
        gravity: ArrayLike | None = None,
        tolerance: float | None = None,
        max_iterations: int | None = None,
        strict: bool = True,
    ) -> TipCommand:
        """Rod commands (length changes of the length-controlled actuators) that
        bring the point ``at`` (default the tip) to ``target`` (m, global,
        shape (3,)) under ``loads`` and ``gravity`` (inverse statics by damped
        Gauss-Newton with the exact derivative; ``gvs_core::inverse``).

        The redundant rods are pulled towards ``start`` (the previous command
        of a path, a :class:`TipCommand`, or a solution's ``actuation``; ``None``
        = zeros) in the null space of the task, so a path of targets gets
        smooth commands.

        Args:
            target: desired position, m, global frame, shape (3,).
            loads: point loads (:class:`PointForce`, global frame) held during the solve.
            start: starting and reference actuation, shape (n_actuators,).
            at: arc length of the commanded point, m, or ``"tip"``.
            gravity: m/s^2, global; ``None`` = the robot file's.
            tolerance: position tolerance, m (core default 1e-7).
            max_iterations: Gauss-Newton iterations (core default 50).
            strict: raise :class:`rdsr.ConvergenceError` (with the nearest
                command attached as ``command``) when the target is not reached
                within ``tolerance``; ``False`` returns it with ``converged=False``.

        Returns:
            :class:`TipCommand` ``(actuation, position, error, iterations, converged)``.
        """
        x = self.arc_length(at)
        t = _vector3("target", target)
        if isinstance(start, (TipCommand, StaticSolution)):
            start = start.actuation
        actuation, position, error, iterations, converged = self._core.command_for_position(
            x,
            t,
            self._load_tuples(loads),
            gravity=gravity,
            start=start,
            tolerance=tolerance,
            max_iterations=max_iterations,
        )
        command = TipCommand(actuation, position, float(error), int(iterations), bool(converged))
        if strict and not command.converged:
            err = ConvergenceError(
                f"rod_commands_for_tip: target {t.tolist()} m not reached: nearest position "
                f"{position.tolist()} m, error {error:.3e} m after {iterations} iterations"
            )
            err.reason = "target not reached (outside the workspace or a singular path)"
            err.iterations = int(iterations)
            err.residual_norm = float(error)
            err.command = command
            raise err
        return command

    def _load_tuples(
        self, loads: Iterable[PointForce]
    ) -> list[tuple[float, NDArray[np.float64], NDArray[np.float64]]]:
        prepared: list[tuple[float, NDArray[np.float64], NDArray[np.float64]]] = []
        for i, load in enumerate(_as_sequence(loads)):
            if not isinstance(load, PointForce):
                raise TypeError(f"loads[{i}]: expected rdsr.PointForce, got {type(load).__name__}")
            prepared.append((load.arc_length(self), load.force, load.moment))
        return prepared

    def __repr__(self) -> str:
        return repr(self._core)


def _as_sequence(loads: Iterable[PointForce]) -> Sequence[PointForce]:
    if isinstance(loads, PointForce):
        return (loads,)
    return loads if isinstance(loads, Sequence) else tuple(loads)
