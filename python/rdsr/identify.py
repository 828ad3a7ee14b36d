"""Model identification: fit a robot file's parameters to experiments.

An experiment sample is a configuration (rod length readings), the known loads on
the arm (weights or forces at stated arc lengths, global frame) and what was
measured: positions of body points (tip, or any arc length) in the measuring
device's frame (an RGB-D camera, a tracker), and optionally the sensor length
changes. :func:`identify` fits the selected parameters by Levenberg-Marquardt:

- model parameters (they enter the equilibrium; names as in the robot file, see
  :data:`MODEL_KINDS`): stiffness factors ``bending``, ``torsion``, ``axial``,
  ``shear`` (``.LINK``), ``density`` (``.LINK``), ``mass.LINK`` (rigid link),
  ``point_mass.N``, ``rod_modulus`` (``.ACTUATOR``), ``nominal_length.ACTUATOR``
  (a rod's zero offset). Their derivatives are exact: the implicit function
  theorem on the forward solution, ``dz/dp = -(dF/dz)^-1 dF/dp``, with the
  solver's analytic Jacobian and analytic ``dF/dp`` (the Rust core,
  ``gvs_core::identification``);
- measurement parameters: ``camera`` (the rigid transform measuring frame ->
  base, six values ``camera.rx/ry/rz`` (rad, rotation vector relative to the
  start rotation) and ``camera.x/y/z`` (m); ``camera.rotation`` and
  ``camera.translation`` give three each), ``sensor_gain.S`` and
  ``sensor_offset.S`` (m) (``sensor_gain`` / ``sensor_offset`` alone: one per
  sensor). Measured sensor length = gain x model length + offset. Their
  derivatives are analytic and direct.

Every parameter may carry a Gaussian prior (mean, std). Residuals are weighted
by the stated noise (``position_noise``, ``sensor_noise``, m) and passed through a
robust loss (``"linear"``, ``"huber"``, ``"cauchy"``, on each point's 3-vector and
each sensor value, scale in noise units). The result has the fitted values,
their covariance (scaled by the reduced chi-square), an identifiability report
(singular values of the column-normalised Jacobian, the combinations the data do
not determine), errors before and after on the fit and held-out test samples,
and writes the calibrated robot file (:meth:`IdentificationResult.robot_text`).

Units: SI (m, N, kg, Pa, rad) unless a name says otherwise (``_mm``, ``_deg``, ``gf``).
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rdsr import _core

__all__ = [
    "MEASUREMENT_KINDS",
    "MODEL_KINDS",
    "Identifiability",
    "IdentificationData",
    "IdentificationResult",
    "identify",
    "simulate",
]

#: Parameter kinds that enter the equilibrium (fitted through the Rust core).
MODEL_KINDS: tuple[str, ...] = (
    "bending",
    "torsion",
    "axial",
    "shear",
    "density",
    "mass",
    "point_mass",
    "rod_modulus",
    "nominal_length",
)
#: Parameter kinds of the measurement side.
MEASUREMENT_KINDS: tuple[str, ...] = (
    "camera",
    "sensor_gain",
    "sensor_offset",
    "sensor_a",
    "sensor_b",
    "sensor_c",
    "sensor_r0",
)
_SENSOR_KINDS = MEASUREMENT_KINDS[1:]
_CAL_KINDS = ("sensor_a", "sensor_b", "sensor_c", "sensor_r0")

_CAMERA = ("rx", "ry", "rz", "x", "y", "z")
G0 = 9.80665
Loss = Literal["linear", "huber", "cauchy"]


# ------------------------------------------------------------------ data ----


@dataclass
class IdentificationData:
    """Experiment samples.

    Attributes:
        readings: (N, n_actuators) absolute rod length readings, m (tensions, N, of
            force-controlled actuators).
        loads: per sample a list of ``(at_m, force (3,))`` known point loads, N, global
            (robot) frame; a weight of ``m`` kg at the tip is ``(L, m * g_vector)``.
        points_at: (P,) arc lengths of the measured points, m.
        positions: (N, P, 3) measured positions in the measuring frame, m (NaN: not measured).
        sensors: (N, n_sensors) measured sensor length changes, m (NaN: missing), or None.
        resistances: (N, n_sensors) measured sensor resistances, ohm (NaN: missing), or None
            (instead of ``sensors``): turned into length changes by the robot file's
            calibration, whose coefficients can then be fitted (``sensor_a/b/c/r0``).
        load_gf: (N,) a label per sample for the per-load tables (default: the total
            load magnitude in gram-force, rounded).
    """

    readings: NDArray[np.float64]
    loads: list[list[tuple[float, NDArray[np.float64]]]]
    points_at: NDArray[np.float64]
    positions: NDArray[np.float64]
    sensors: NDArray[np.float64] | None = None
    load_gf: NDArray[np.float64] | None = None
    resistances: NDArray[np.float64] | None = None

    def __post_init__(self) -> None:
        self.readings = np.asarray(self.readings, dtype=float)
        if self.readings.ndim != 2:
            raise ValueError(
                f"readings: expected shape (N, n_actuators), got {self.readings.shape}"
            )
        n = self.readings.shape[0]
        if not np.all(np.isfinite(self.readings)):
            raise ValueError("readings: must be finite (drop samples with a missing reading)")
        if len(self.loads) != n:
            raise ValueError(f"loads: expected {n} lists (one per sample), got {len(self.loads)}")
        self.loads = [
            [(float(a), np.asarray(f, dtype=float).reshape(3)) for a, f in ls] for ls in self.loads
        ]
        self.points_at = np.atleast_1d(np.asarray(self.points_at, dtype=float))
        self.positions = np.asarray(self.positions, dtype=float)
        p = self.points_at.shape[0]
        if self.positions.shape != (n, p, 3):
            raise ValueError(f"positions: expected shape ({n}, {p}, 3), got {self.positions.shape}")
        if self.sensors is not None:
            self.sensors = np.asarray(self.sensors, dtype=float)
            if self.sensors.ndim != 2 or self.sensors.shape[0] != n:
                raise ValueError(
                    f"sensors: expected shape ({n}, n_sensors), got {self.sensors.shape}"
                )
        if self.resistances is not None:
            if self.sensors is not None:
                raise ValueError("give sensors (length changes) or resistances, not both")
            self.resistances = np.asarray(self.resistances, dtype=float)
            if self.resistances.ndim != 2 or self.resistances.shape[0] != n:
                raise ValueError(
                    f"resistances: expected shape ({n}, n_sensors), got {self.resistances.shape}"
                )
        if self.load_gf is None:
            self.load_gf = np.array(
                [
                    round(sum(float(np.linalg.norm(f)) for _, f in ls) / G0 * 1000.0)
                    for ls in self.loads
                ],
                dtype=float,
            )
        else:
            self.load_gf = np.asarray(self.load_gf, dtype=float).reshape(n)

    def __len__(self) -> int:
        return int(self.readings.shape[0])

    def subset(self, idx: NDArray[np.int64]) -> IdentificationData:
        """The samples ``idx``."""
        return IdentificationData(
            readings=self.readings[idx],
            loads=[self.loads[i] for i in idx],
            points_at=self.points_at,
            positions=self.positions[idx],
            sensors=None if self.sensors is None else self.sensors[idx],
            load_gf=None if self.load_gf is None else self.load_gf[idx],
            resistances=None if self.resistances is None else self.resistances[idx],
        )

    @property
    def has_sensors(self) -> bool:
        """Whether sensor readings (lengths or resistances) are given."""
        return self.sensors is not None or self.resistances is not None


# -------------------------------------------------------------- rotations ----


def _hat(w: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def rotation(w: ArrayLike) -> NDArray[np.float64]:
    """``exp(hat(w))`` of a rotation vector ``w`` (rad)."""
    w = np.asarray(w, dtype=float)
    th = float(np.linalg.norm(w))
    k = _hat(w)
    if th < 1e-8:
        return np.eye(3) + k + 0.5 * k @ k
    return np.eye(3) + math.sin(th) / th * k + (1.0 - math.cos(th)) / th**2 * k @ k


def _right_jacobian(w: NDArray[np.float64]) -> NDArray[np.float64]:
    """``J_r(w)``: ``exp(hat(w + d)) = exp(hat(w)) exp(hat(J_r d))`` to first order."""
    th = float(np.linalg.norm(w))
    k = _hat(w)
    if th < 1e-6:
        return np.eye(3) - 0.5 * k + k @ k / 6.0
    return np.eye(3) - (1.0 - math.cos(th)) / th**2 * k + (th - math.sin(th)) / th**3 * k @ k


# ------------------------------------------------------------- parameters ----


@dataclass(frozen=True)
class _Layout:
    """Where each parameter lives: the core's model parameters first, then the measurement side."""

    names: list[str]
    units: list[str]
    n_model: int
    keys: list[list[str]]
    camera: list[int]  # index in theta of rx, ry, rz, x, y, z (-1: not fitted)
    gain: list[int]  # per sensor, index or -1
    offset: list[int]
    cal: dict[str, list[int]] = field(default_factory=dict)  # sensor_a/b/c/r0: per sensor


def _split(
    fit: Sequence[str], sensor_names: Sequence[str]
) -> tuple[list[str], list[tuple[str, str, int]]]:
    """Model names (for the core) and measurement entries (kind, name, index)."""
    model: list[str] = []
    meas: list[tuple[str, str, int]] = []
    for name in fit:
        kind, _, target = name.partition(".")
        if kind == "camera":
            comps = {"": _CAMERA, "rotation": _CAMERA[:3], "translation": _CAMERA[3:]}.get(target)
            if comps is None:
                comps = (target,) if target in _CAMERA else None
            if comps is None:
                raise ValueError(
                    f"fit: parameter {name!r}: expected camera, camera.rotation, "
                    f"camera.translation "
                    f"or camera.<one of {list(_CAMERA)}>"
                )
            meas.extend(("camera", f"camera.{c}", _CAMERA.index(c)) for c in comps)
        elif kind in _SENSOR_KINDS:
            if target == "":
                meas.extend((kind, f"{kind}.{s}", i) for i, s in enumerate(sensor_names))
            elif target in sensor_names:
                meas.append((kind, name, list(sensor_names).index(target)))
            else:
                raise ValueError(
                    f"fit: parameter {name!r}: no sensor {target!r}; sensors are "
                    f"{list(sensor_names)}"
                )
        else:
            model.append(name)
    seen: set[str] = set()
    for _, n, _ in meas:
        if n in seen:
            raise ValueError(f"fit: parameter {n!r} is given twice")
        seen.add(n)
    return model, meas


# ------------------------------------------------------------------ loss ----


def _loss(
    z: NDArray[np.float64], loss: Loss, k: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``rho(z)`` and ``rho'(z)`` of squared normalised residual norms ``z``."""
    if loss == "linear":
        return z, np.ones_like(z)
    if loss == "huber":
        r = np.sqrt(z)
        inner = r <= k
        rho = np.where(inner, z, 2.0 * k * r - k * k)
        w = np.where(inner, 1.0, k / np.maximum(r, 1e-300))
        return rho, w
    if loss == "cauchy":
        return k * k * np.log1p(z / (k * k)), 1.0 / (1.0 + z / (k * k))
    raise ValueError(f"loss: expected 'linear', 'huber' or 'cauchy', got {loss!r}")


# ---------------------------------------------------------------- result ----


@dataclass
class Identifiability:
    """What the data determine.

    The Jacobian of the weighted residuals is scaled by each parameter's typical
    magnitude (10 mm for lengths, else its start value, or 0.1 rad, 100 g where that
    is 0): a
    combination ``v_k`` (a right singular vector) then has the standard deviation
    ``sqrt(chi2_reduced) / s_k`` in units of those magnitudes.

    Attributes:
        singular_values: of the scaled Jacobian, descending.
        condition: largest over smallest singular value.
        directions: (n_params, n_params) right singular vectors as columns, same order.
        undetermined: the combinations whose std exceeds ``rtol`` (relative), each
            ``(std, {name: coefficient})`` (coefficients above 0.1 in magnitude).
        names: parameter names.
        rtol: the relative std above which a combination counts as not determined.
        scales: the typical magnitudes used.
    """

    singular_values: NDArray[np.float64]
    condition: float
    directions: NDArray[np.float64]
    undetermined: list[tuple[float, dict[str, float]]]
    names: list[str]
    rtol: float
    scales: NDArray[np.float64]

    def report(self) -> str:
        """A text report."""
        lines = [
            f"singular values of the scaled Jacobian ({len(self.names)} parameters): "
            + ", ".join(f"{s:.3g}" for s in self.singular_values),
            f"condition number: {self.condition:.3g}",
        ]
        if not self.undetermined:
            lines.append(
                f"every parameter combination is determined (each std <= {self.rtol:g} of "
                f"the parameters' scales)"
            )
        for s, combo in self.undetermined:
            terms = " ".join(
                f"{c:+.2f} {n}" for n, c in sorted(combo.items(), key=lambda t: -abs(t[1]))
            )
            lines.append(f"NOT determined (relative std {s:.2g}): {terms}")
        return "\n".join(lines)


@dataclass
class ErrorStats:
    """Tip (last measured point) and sensor errors of a set of samples, mm."""

    tip_mean_mm: float
    tip_max_mm: float
    sensor_mean_mm: float
    sensor_max_mm: float
    per_load: dict[float, tuple[float, float]]  # load label (gf) -> (mean, max) tip error, mm
    n: int


@dataclass
class IdentificationResult:
    """The outcome of :func:`identify`.

    Attributes:
        names, units: parameter names and units.
        start, values, std: start values, fitted values and their standard deviations.
        covariance: (n, n) parameter covariance (scaled by ``chi2_reduced``).
        converged: whether the LM met its convergence test (``message`` says which).
        iterations, evaluations: LM iterations and batch evaluations.
        chi2_reduced: robust cost over (residuals - parameters).
        identifiability: :class:`Identifiability` at the solution.
        fit_index, test_index: sample indices of the fit and held-out test sets.
        errors: ``{"fit"|"test": {"before"|"after": ErrorStats}}``.
        failed: indices of samples whose forward solve failed at the start (excluded).
        camera_rotation, camera_translation: measuring frame -> base: p_base = R p + t.
        elapsed_s: wall time of the fit.
    """

    names: list[str]
    units: list[str]
    start: NDArray[np.float64]
    values: NDArray[np.float64]
    std: NDArray[np.float64]
    covariance: NDArray[np.float64]
    converged: bool
    message: str
    iterations: int
    evaluations: int
    chi2_reduced: float
    identifiability: Identifiability
    fit_index: NDArray[np.int64]
    test_index: NDArray[np.int64]
    errors: dict[str, dict[str, ErrorStats]]
    failed: list[int]
    camera_rotation: NDArray[np.float64]
    camera_translation: NDArray[np.float64]
    elapsed_s: float
    source: str = ""
    _robot_text: str = ""
    _keys: list[list[str]] = field(default_factory=list)
    _n_model: int = 0
    _sensor_names: list[str] = field(default_factory=list)
    _rest_lengths: NDArray[np.float64] | None = None
    _model_names: list[str] = field(default_factory=list)
    _problem_args: dict[str, Any] = field(default_factory=dict)
    _layout_obj: _Layout | None = None

    def predict(self, data: IdentificationData, *, fitted: bool = True) -> dict[str, Any]:
        """Predictions for ``data`` at the fitted (or, ``fitted=False``, the start) values:
        ``ok`` (N,), ``positions`` (N, P, 3) m in the measuring frame, ``sensors`` (N, n_sensors) m
        (gains and offsets applied)."""
        core = _core.Identification(self._robot_text, self._model_names)
        prob = _Problem(core, self._layout(), data, **self._problem_args)
        return prob.predict(self.values if fitted else self.start, False, warm=False)

    def error_stats(self, data: IdentificationData, *, fitted: bool = True) -> ErrorStats:
        """Tip and sensor errors (mm) of the fitted (or start) model on ``data``."""
        return _stats(self.predict(data, fitted=fitted), data, data.has_sensors)

    def _layout(self) -> _Layout:
        assert self._layout_obj is not None
        return self._layout_obj

    def table(self, truth: Mapping[str, float] | None = None) -> str:
        """The parameter table (with a truth column and a within-3-std check if given)."""
        head = f"{'parameter':<24} {'unit':<7} "
        if truth is not None:
            head += f"{'truth':>13} "
        head += f"{'start':>13} {'fitted':>13} {'std':>11}"
        if truth is not None:
            head += "  |fit-truth|/std  within 3 std?"
        lines = [head]
        for i, n in enumerate(self.names):
            row = f"{n:<24} {self.units[i]:<7} "
            if truth is not None:
                row += f"{truth[n]:>13.6g} "
            row += f"{self.start[i]:>13.6g} {self.values[i]:>13.6g} {self.std[i]:>11.3g}"
            if truth is not None:
                if not math.isfinite(self.std[i]):
                    row += f"  {'-':>15}  not determined"
                else:
                    z = abs(self.values[i] - truth[n]) / self.std[i]
                    row += f"  {z:>15.2f}  {'yes' if z <= 3.0 else 'NO'}"
            lines.append(row)
        return "\n".join(lines)

    def error_table(self) -> str:
        """Tip and sensor errors before and after, on the fit and test sets (mm)."""
        lines = [
            f"{'set':<5} {'when':<7} {'n':>5} {'tip mean':>9} {'tip max':>9} "
            f"{'sens mean':>10} {'sens max':>9}  "
            "per load (gf: tip mean/max)"
        ]
        for s in ("fit", "test"):
            for w in ("before", "after"):
                e = self.errors[s][w]
                per = "  ".join(
                    f"{g:g}: {a:.2f}/{b:.2f}" for g, (a, b) in sorted(e.per_load.items())
                )
                lines.append(
                    f"{s:<5} {w:<7} {e.n:>5} {e.tip_mean_mm:>9.3f} {e.tip_max_mm:>9.3f} "
                    f"{e.sensor_mean_mm:>10.4f} {e.sensor_max_mm:>9.4f}  {per}"
                )
        return "\n".join(lines)

    def report(self, truth: Mapping[str, float] | None = None) -> str:
        """The whole text report: status, parameters, errors, identifiability."""
        status = "converged" if self.converged else "NOT CONVERGED"
        return "\n".join(
            [
                f"identification {status}: {self.message}; {self.iterations} iterations, "
                f"{self.evaluations} evaluations, {self.elapsed_s:.1f} s; reduced "
                f"chi-square {self.chi2_reduced:.3f}; "
                f"{len(self.fit_index)} fit samples, {len(self.test_index)} test samples, "
                f"{len(self.failed)} excluded (forward solve failed at the start)",
                "",
                self.table(truth),
                "",
                "errors (mm; tip = last measured point, distance; sensors = |length change "
                "error|):",
                self.error_table(),
                "",
                "identifiability:",
                self.identifiability.report(),
                "",
                "measuring frame -> base (p_base = R p + t): R = "
                + np.array2string(self.camera_rotation, precision=6, separator=", ").replace(
                    "\n", ""
                )
                + ", t = "
                + np.array2string(self.camera_translation, precision=6, separator=", "),
            ]
        )

    def robot_text(self) -> str:
        """The calibrated robot file: the fitted model values set in the start file
        (comments and everything else unchanged), sensor gains and offsets folded
        into the sensors' calibration coefficients, and a comment block at the top
        with every fitted value, its std, the measuring-frame transform and the data."""
        return _calibrated_text(self)


# ------------------------------------------------------------------- fit ----


class _Problem:
    """Residuals and Jacobians of a data set at parameter values."""

    def __init__(
        self,
        core: Any,
        layout: _Layout,
        data: IdentificationData,
        r0: NDArray[np.float64],
        t0: NDArray[np.float64],
        position_noise: float,
        sensor_noise: float,
        use_sensors: bool,
        loss: Loss,
        loss_scale: float,
        priors: Mapping[str, tuple[float, float]],
        calibration: Mapping[str, NDArray[np.float64]] | None = None,
    ) -> None:
        self.core = core
        self.cal = calibration
        self.layout = layout
        self.data = data
        self.r0 = r0
        self.t0 = t0
        self.sp = position_noise
        self.ss = sensor_noise
        self.use_sensors = use_sensors and data.has_sensors
        if data.resistances is not None and calibration is None:
            raise ValueError(
                "data.resistances: the robot file's calibration (a, b, c, r0) is needed"
            )
        self.loss = loss
        self.k = loss_scale
        self.loads = [[(a, f, np.zeros(3)) for a, f in ls] for ls in data.loads]
        self.priors = [(layout.names.index(n), m, s) for n, (m, s) in priors.items()]
        self.evaluations = 0

    def camera(
        self, theta: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """(w, R, t) of the measuring frame -> base transform."""
        c = np.array([theta[i] if i >= 0 else 0.0 for i in self.layout.camera])
        w, t = c[:3], self.t0 + c[3:]
        return w, self.r0 @ rotation(w), t

    def measured(
        self, theta: NDArray[np.float64], derivatives: bool
    ) -> tuple[NDArray[np.float64] | None, NDArray[np.float64] | None]:
        """Measured sensor length changes (m) at ``theta`` and their derivatives
        (N, n_sensors, n_params): from ``data.resistances`` through the calibration
        ``(a x^2 + b x + c) rest``, ``x = (R - R0) / R0``, or ``data.sensors`` as given."""
        d = self.data
        if d.resistances is None:
            return d.sensors, None
        assert self.cal is not None
        lay = self.layout
        vals = {}
        for kind, key in zip(_CAL_KINDS, ("a", "b", "c", "r0")):
            v = np.array(self.cal[key], dtype=float)
            for si, j in enumerate(lay.cal.get(kind, [])):
                if j >= 0:
                    v[si] = theta[j]
            vals[key] = v
        a, b, c, r0 = vals["a"], vals["b"], vals["c"], vals["r0"]
        rest = self.cal["rest"]
        res = d.resistances
        x = (res - r0) / r0
        y = (a * x * x + b * x + c) * rest
        if not derivatives:
            return y, None
        dy = np.zeros((*y.shape, len(theta)))
        parts = {
            "sensor_a": x * x * rest,
            "sensor_b": x * rest,
            "sensor_c": np.broadcast_to(rest, y.shape),
            "sensor_r0": (2.0 * a * x + b) * (-res / (r0 * r0)) * rest,
        }
        for kind, col in parts.items():
            for si, j in enumerate(lay.cal.get(kind, [])):
                if j >= 0:
                    dy[:, si, j] = col[:, si]
        return y, dy

    def predict(
        self, theta: NDArray[np.float64], derivatives: bool, warm: bool = True
    ) -> dict[str, Any]:
        """Predicted measurements (measuring frame) and their derivatives."""
        lay = self.layout
        self.evaluations += 1
        out = self.core.evaluate(
            theta[: lay.n_model],
            self.data.readings,
            self.loads,
            self.data.points_at,
            derivatives,
            warm,
        )
        ok = np.asarray(out["ok"], dtype=bool)
        w, rot, t = self.camera(theta)
        pg = out["points"]  # (N, P, 3) global
        rel = pg - t
        # p_m = exp(-hat w) R0^T (p_g - t) = R^T (p_g - t)
        pm = rel @ rot  # row vectors: (R^T v)^T = v^T R
        res: dict[str, Any] = {"ok": ok, "errors": out["errors"], "positions": pm}
        sens = out["sensors"]
        gains = np.array([theta[i] if i >= 0 else 1.0 for i in lay.gain])
        offs = np.array([theta[i] if i >= 0 else 0.0 for i in lay.offset])
        res["sensors"] = sens * gains + offs
        meas, dmeas = self.measured(theta, derivatives)
        res["measured_sensors"] = meas
        if not derivatives:
            return res
        res["d_measured"] = dmeas
        n_all = len(theta)
        N, P = pm.shape[:2]
        dpos = np.zeros((N, P, 3, n_all))
        # model parameters through R^T
        dpos[..., : lay.n_model] = np.einsum("ji,npjk->npik", rot, out["d_points"])
        jr = _right_jacobian(w)
        for c in range(3):  # rotation: d(R^T v)/dw = hat(R^T v) J_r(w)
            j = lay.camera[c]
            if j >= 0:
                col = np.cross(pm, jr[:, c])  # hat(p) x = p x x
                dpos[..., j] = col
        for c in range(3):  # translation: d/dt = -R^T
            j = lay.camera[3 + c]
            if j >= 0:
                dpos[..., j] = -rot[c, :]
        res["d_positions"] = dpos
        ns = sens.shape[1]
        dsen = np.zeros((N, ns, n_all))
        dsen[..., : lay.n_model] = out["d_sensors"] * gains[None, :, None]
        for s in range(ns):
            if lay.gain[s] >= 0:
                dsen[:, s, lay.gain[s]] = sens[:, s]
            if lay.offset[s] >= 0:
                dsen[:, s, lay.offset[s]] = 1.0
        res["d_sensors"] = dsen
        return res

    def residuals(
        self, theta: NDArray[np.float64], pred: dict[str, Any], jacobian: bool
    ) -> tuple[float, NDArray[np.float64], NDArray[np.float64] | None, int]:
        """Robust cost, IRLS-weighted residuals and Jacobian, number of residuals."""
        d = self.data
        ep = (pred["positions"] - d.positions) / self.sp  # (N, P, 3)
        zp = np.sum(ep * ep, axis=2)  # (N, P)
        mp = np.isfinite(zp)
        zp0 = np.where(mp, zp, 0.0)
        rho_p, w_p = _loss(zp0, self.loss, self.k)
        cost = float(np.sum(rho_p[mp]))
        sw_p = np.sqrt(np.where(mp, w_p, 0.0))
        blocks_r = [(np.where(mp[..., None], ep, 0.0) * sw_p[..., None]).reshape(-1)]
        blocks_j = []
        if jacobian:
            jp = pred["d_positions"] / self.sp * sw_p[..., None, None]
            jp = np.where(mp[..., None, None], jp, 0.0)
            blocks_j.append(jp.reshape(-1, len(theta)))
        n_res = int(3 * np.count_nonzero(mp))
        if self.use_sensors:
            es = (pred["sensors"] - pred["measured_sensors"]) / self.ss
            ms = np.isfinite(es)
            es0 = np.where(ms, es, 0.0)
            rho_s, w_s = _loss(es0 * es0, self.loss, self.k)
            cost += float(np.sum(rho_s[ms]))
            sw_s = np.sqrt(np.where(ms, w_s, 0.0))
            blocks_r.append((es0 * sw_s).reshape(-1))
            if jacobian:
                dsen = pred["d_sensors"]
                if pred.get("d_measured") is not None:
                    dsen = dsen - pred["d_measured"]
                js = dsen / self.ss * sw_s[..., None]
                blocks_j.append(np.where(ms[..., None], js, 0.0).reshape(-1, len(theta)))
            n_res += int(np.count_nonzero(ms))
        for i, m, s in self.priors:
            e = (theta[i] - m) / s
            cost += e * e
            blocks_r.append(np.array([e]))
            if jacobian:
                row = np.zeros((1, len(theta)))
                row[0, i] = 1.0 / s
                blocks_j.append(row)
            n_res += 1
        r = np.concatenate(blocks_r)
        jac = np.concatenate(blocks_j) if jacobian else None
        return cost, r, jac, n_res


def _stats(pred: dict[str, Any], data: IdentificationData, use_sensors: bool) -> ErrorStats:
    ok = pred["ok"]
    e = np.linalg.norm(pred["positions"][:, -1, :] - data.positions[:, -1, :], axis=1) * 1e3
    good = ok & np.isfinite(e)
    per: dict[float, tuple[float, float]] = {}
    assert data.load_gf is not None
    for g in np.unique(data.load_gf):
        m = good & (data.load_gf == g)
        if np.any(m):
            per[float(g)] = (float(np.mean(e[m])), float(np.max(e[m])))
    sm = sx = float("nan")
    meas = pred.get("measured_sensors")
    if use_sensors and meas is not None:
        es = np.abs(pred["sensors"][good] - meas[good]) * 1e3
        es = es[np.isfinite(es)]
        if es.size:
            sm, sx = float(np.mean(es)), float(np.max(es))
    eg = e[good]
    return ErrorStats(
        tip_mean_mm=float(np.mean(eg)) if eg.size else float("nan"),
        tip_max_mm=float(np.max(eg)) if eg.size else float("nan"),
        sensor_mean_mm=sm,
        sensor_max_mm=sx,
        per_load=per,
        n=int(np.count_nonzero(good)),
    )


_UNIT_SCALE = {"rad": 0.1, "m": 0.01, "kg": 0.1, "1": 1.0}


def _scales(theta0: NDArray[np.float64], units: list[str]) -> NDArray[np.float64]:
    """Typical magnitude of each parameter: 10 mm for a length (a nominal length, an offset,
    a translation: what matters is a change of mm, not the value), else its start value, or a
    unit default when that is 0 (0.1 rad, 100 g)."""
    return np.array(
        [
            0.01 if u == "m" else abs(v) if v != 0.0 else _UNIT_SCALE.get(u, 1.0)
            for v, u in zip(theta0, units)
        ]
    )


def _covariance(a: NDArray[np.float64]) -> NDArray[np.float64]:
    """``a^-1`` of the (scaled) normal matrix; a parameter that takes part in a direction
    the data do not determine (eigenvalue below 1e-14 of the largest) gets an infinite
    variance (never the zero a pseudo-inverse would claim)."""
    w, v = np.linalg.eigh(a)
    w_max = float(np.max(w)) if w.size else 0.0
    null = w <= 1e-14 * max(w_max, 1e-300)
    keep = ~null
    cov = (v[:, keep] / w[keep]) @ v[:, keep].T
    if np.any(null):
        involved = np.any(np.abs(v[:, null]) > 1e-6, axis=1)
        cov[involved, :] = np.inf
        cov[:, involved] = np.inf
    return cov


def _identifiability(
    jac: NDArray[np.float64],
    names: list[str],
    scales: NDArray[np.float64],
    chi2: float,
    rtol: float,
) -> Identifiability:
    js = jac * scales[None, :]
    _, s, vt = np.linalg.svd(js, full_matrices=False)
    und: list[tuple[float, dict[str, float]]] = []
    for k, sv in enumerate(s):
        # std of the combination v_k (in units of the parameters' scales)
        std_k = math.sqrt(max(chi2, 1e-300)) / sv if sv > 0 else float("inf")
        if std_k > rtol:
            v = vt[k]
            und.append(
                (std_k, {names[i]: float(v[i]) for i in range(len(names)) if abs(v[i]) > 0.1})
            )
    cond = float(s[0] / s[-1]) if s.size and s[-1] > 0 else float("inf")
    return Identifiability(s, cond, vt.T, und, names, rtol, scales)


def _calibration_arrays(text: str, sensor_names: Sequence[str]) -> dict[str, NDArray[np.float64]]:
    """Per sensor ``a, b, c, r0`` and the rest length (m) of the robot file's calibrations."""
    from rdsr.calibration import _RobotText

    info = _RobotText.parse(text, "robot file")
    missing = [s.name for s in info.sensors if s.calibration is None or s.calibration[3] is None]
    if missing:
        raise ValueError(
            f"data.resistances: sensors {missing} have no `calibration = {{ a, b, c, r0 }}` "
            "with a rest resistance r0 in the robot file"
        )
    by = {s.name: s for s in info.sensors}
    out: dict[str, list[float]] = {"a": [], "b": [], "c": [], "r0": [], "rest": []}
    for n in sensor_names:
        cal = by[n].calibration
        assert cal is not None and cal[3] is not None
        for k, v in zip(("a", "b", "c", "r0"), cal):
            out[k].append(float(v))  # type: ignore[arg-type]
        out["rest"].append(by[n].rest_length)
    return {k: np.array(v) for k, v in out.items()}


def _robot_text_of(robot: str | Any) -> tuple[str, str]:
    """(text, source description) of a robot given as a path or a TOML text."""
    import os

    if isinstance(robot, (str, os.PathLike)) and os.path.exists(os.fspath(robot)):
        with open(os.fspath(robot), encoding="utf-8") as f:
            return f.read(), os.path.basename(os.fspath(robot))
    if isinstance(robot, str) and "\n" in robot:
        return robot, "<text>"
    raise ValueError(f"robot: expected a robot file path or its TOML text, got {robot!r}")


def identify(
    robot: str | Any,
    data: IdentificationData,
    fit: Sequence[str],
    *,
    priors: Mapping[str, tuple[float, float]] | None = None,
    camera: tuple[ArrayLike, ArrayLike] | None = None,
    position_noise: float = 1e-3,
    sensor_noise: float = 1e-4,
    use_sensors: bool = True,
    loss: Loss = "huber",
    loss_scale: float = 3.0,
    test_fraction: float = 0.2,
    seed: int = 0,
    max_iterations: int = 50,
    tolerance: float = 1e-10,
    rtol_identifiable: float = 0.1,
    source: str = "",
) -> IdentificationResult:
    """Fits the parameters ``fit`` of ``robot`` to ``data`` (module docs).

    Args:
        robot: a robot file path or its TOML text (the start values).
        data: the samples (:class:`IdentificationData`).
        fit: parameter names (module docs); at least one.
        priors: ``{name: (mean, std)}`` Gaussian priors, parameter units.
        camera: start ``(R (3, 3), t (3,))`` of measuring frame -> base
            (``p_base = R p + t``); default identity and zero.
        position_noise: std of each measured position coordinate, m.
        sensor_noise: std of each measured sensor length change, m.
        use_sensors: fit the sensor readings too (if ``data.sensors`` is given).
        loss: robust loss on each point's 3-vector and each sensor value.
        loss_scale: where the robust loss departs from least squares, in noise stds.
        test_fraction: share of the samples held out (random, ``seed``) for the test errors.
        max_iterations: LM iterations.
        tolerance: convergence on the relative cost decrease and on the step (in stds).
        rtol_identifiable: a parameter combination whose std exceeds this share of
            the parameters' typical magnitudes counts as not determined (:class:`Identifiability`).
        source: a description of the data for the calibrated file's comments.

    Raises:
        ValueError: a bad parameter name, prior, shape or option (the message names it).
        rdsr.RobotFileError: the robot file is invalid.
    """
    t_start = time.perf_counter()
    text, _ = _robot_text_of(robot)
    if not fit:
        raise ValueError("fit: name at least one parameter")
    if len(set(fit)) != len(fit):
        raise ValueError(f"fit: a parameter is given twice in {list(fit)}")
    if not (0.0 <= test_fraction < 1.0):
        raise ValueError(f"test_fraction: expected 0 <= value < 1, got {test_fraction}")
    for nm, v in (
        ("position_noise", position_noise),
        ("sensor_noise", sensor_noise),
        ("loss_scale", loss_scale),
    ):
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"{nm}: expected a finite number > 0, got {v}")
    _loss(np.zeros(1), loss, loss_scale)
    from rdsr.calibration import robot_sensor_rest_lengths
    from rdsr.model import Model

    model = Model.from_toml_str(text)
    sensor_names = model.sensor_names
    if data.readings.shape[1] != model.n_actuators:
        raise ValueError(
            f"data.readings: expected {model.n_actuators} columns (one per actuator), got "
            f"{data.readings.shape[1]}"
        )
    if data.sensors is not None and data.sensors.shape[1] != len(sensor_names):
        raise ValueError(
            f"data.sensors: expected {len(sensor_names)} columns (one per sensor), got "
            f"{data.sensors.shape[1]}"
        )
    if data.resistances is not None and data.resistances.shape[1] != len(sensor_names):
        raise ValueError(
            f"data.resistances: expected {len(sensor_names)} columns (one per sensor), got "
            f"{data.resistances.shape[1]}"
        )
    calibration = _calibration_arrays(text, sensor_names) if data.resistances is not None else None
    model_names, meas = _split(fit, sensor_names)
    core = _core.Identification(text, model_names)
    names = list(core.names)
    units = list(core.units)
    cam = [-1] * 6
    gain = [-1] * len(sensor_names)
    off = [-1] * len(sensor_names)
    cal_idx = {k: [-1] * len(sensor_names) for k in _CAL_KINDS}
    start_meas: list[float] = []
    for kind, nm, i in meas:
        j = len(names)
        names.append(nm)
        if kind == "camera":
            cam[i] = j
            units.append("rad" if i < 3 else "m")
            start_meas.append(0.0)
        elif kind == "sensor_gain":
            gain[i] = j
            units.append("1")
            start_meas.append(1.0)
        elif kind in _CAL_KINDS:
            if calibration is None:
                raise ValueError(
                    f"fit: parameter {nm!r}: calibration coefficients need data.resistances "
                    "(sensor readings in ohm)"
                )
            cal_idx[kind][i] = j
            units.append("ohm" if kind == "sensor_r0" else "1")
            start_meas.append(float(calibration[kind.split("_")[1]][i]))
        else:
            off[i] = j
            units.append("m")
            start_meas.append(0.0)
    if (any(g >= 0 for g in gain) or any(o >= 0 for o in off)) and (
        not data.has_sensors or not use_sensors
    ):
        raise ValueError(
            "fit: sensor gains or offsets need sensor readings (data.sensors or data.resistances) "
            "and use_sensors=True"
        )
    layout = _Layout(names, units, len(core.names), list(core.keys), cam, gain, off, cal_idx)
    theta0 = np.concatenate([np.asarray(core.initial_values(), dtype=float), start_meas])
    prior_map = dict(priors or {})
    for nm, (m, s) in prior_map.items():
        if nm not in names:
            raise ValueError(f"priors: {nm!r} is not a fitted parameter; fitted are {names}")
        if not (math.isfinite(m) and math.isfinite(s) and s > 0):
            raise ValueError(f"priors[{nm!r}]: expected (finite mean, std > 0), got ({m}, {s})")
    if camera is None:
        r0, t0 = np.eye(3), np.zeros(3)
    else:
        r0 = np.asarray(camera[0], dtype=float).reshape(3, 3)
        t0 = np.asarray(camera[1], dtype=float).reshape(3)
    rng = np.random.default_rng(seed)
    order = rng.permutation(len(data))
    n_test = round(test_fraction * len(data))
    test_idx = np.sort(order[:n_test])
    fit_idx = np.sort(order[n_test:])
    fit_data = data.subset(fit_idx)
    test_data = data.subset(test_idx)

    def problem(d: IdentificationData, core_obj: Any) -> _Problem:
        return _Problem(
            core_obj,
            layout,
            d,
            r0,
            t0,
            position_noise,
            sensor_noise,
            use_sensors,
            loss,
            loss_scale,
            prior_map,
            calibration,
        )

    prob = problem(fit_data, core)
    pred = prob.predict(theta0, True, warm=False)
    failed = [int(fit_idx[i]) for i in np.flatnonzero(~pred["ok"])]
    if failed:
        keep = np.flatnonzero(pred["ok"])
        fit_idx = fit_idx[keep]
        fit_data = data.subset(fit_idx)
        prob = problem(fit_data, core)
        core.reset()
        pred = prob.predict(theta0, True, warm=False)
    if len(fit_idx) == 0:
        raise ValueError(
            "data: no sample could be solved at the start values (see the robot file and readings)"
        )
    before_fit = _stats(pred, fit_data, prob.use_sensors)
    core.commit()
    theta = theta0.copy()
    cost, r, jac, n_res = prob.residuals(theta, pred, True)
    assert jac is not None
    # LM in scaled coordinates theta / sc (moduli in Pa and offsets in m side by side).
    sc = _scales(theta0, units)
    lam = 1e-3
    converged = False
    message = "iteration limit reached"
    it = 0
    for it in range(1, max_iterations + 1):  # noqa: B007 - `it` is reported
        js = jac * sc[None, :]
        a = js.T @ js
        g = js.T @ r
        # A parameter the residuals do not depend on (to rounding) is held where it is:
        # a step along it would be driven by rounding noise alone.
        frozen = np.diag(a) <= 1e-20 * max(float(np.max(np.diag(a))), 1e-300)
        a[frozen, :] = 0.0
        a[:, frozen] = 0.0
        a[frozen, frozen] = 1.0
        g[frozen] = 0.0
        dg = np.maximum(np.diag(a), 1e-12 * max(float(np.max(np.diag(a))), 1e-300))
        stepped = False
        last_failure = ""
        while lam < 1e10:
            try:
                delta_s = np.linalg.solve(a + lam * np.diag(dg), -g)
            except np.linalg.LinAlgError:
                lam *= 10.0
                continue
            delta = delta_s * sc
            predicted = -(2.0 * g @ delta_s + delta_s @ a @ delta_s)
            if predicted <= tolerance * max(cost, 1.0) and lam <= 1e-2:
                converged = True
                message = "predicted cost decrease below tolerance"
                break
            trial = theta + delta
            try:
                tp = prob.predict(trial, True)
            except ValueError as e:  # RobotFileError: the values leave the file's valid range
                last_failure = f"the trial values are invalid ({e})"
                lam *= 10.0
                continue
            if not np.all(tp["ok"]):
                bad = int(np.count_nonzero(~tp["ok"]))
                first = next(x for x in tp["errors"] if x is not None)
                last_failure = f"{bad} samples fail to solve at the trial values (first: {first})"
                lam *= 10.0
                continue
            last_failure = ""
            c_t, r_t, j_t, _ = prob.residuals(trial, tp, True)
            if c_t < cost:
                core.commit()
                decrease = cost - c_t
                theta, cost, r, jac, pred = trial, c_t, r_t, j_t, tp
                assert jac is not None
                lam = max(lam / 3.0, 1e-12)
                stepped = True
                cov_diag = np.diag(np.linalg.pinv(a))
                step_std = np.max(np.abs(delta_s) / np.sqrt(np.maximum(cov_diag, 1e-300)))
                if decrease <= tolerance * max(cost, 1.0) or step_std < 1e-6 or predicted <= 0:
                    converged = True
                    message = "cost decrease and step below tolerance"
                break
            lam *= 4.0
        if converged:
            break
        if not stepped:
            if last_failure:
                message = f"no step could be taken: {last_failure}"
            else:
                converged = True
                message = "no step decreases the cost (at a minimum to working precision)"
            break
        if converged:
            break
    js = jac * sc[None, :]
    a = js.T @ js
    n_par = len(theta)
    dof = max(n_res - n_par, 1)
    chi2 = cost / dof
    cov_s = _covariance(a) * chi2
    cov = cov_s * np.outer(sc, sc)
    std = np.sqrt(np.maximum(np.diag(cov), 0.0))
    ident = _identifiability(
        jac[: jac.shape[0] - len(prob.priors)],
        names,
        _scales(theta0, units),
        chi2,
        rtol_identifiable,
    )
    after_fit = _stats(pred, fit_data, prob.use_sensors)
    errors: dict[str, dict[str, ErrorStats]] = {"fit": {"before": before_fit, "after": after_fit}}
    if len(test_idx):
        tcore = _core.Identification(text, model_names)
        tprob = problem(test_data, tcore)
        errors["test"] = {
            "before": _stats(tprob.predict(theta0, False, warm=False), test_data, prob.use_sensors),
            "after": _stats(tprob.predict(theta, False, warm=False), test_data, prob.use_sensors),
        }
    else:
        nan = ErrorStats(float("nan"), float("nan"), float("nan"), float("nan"), {}, 0)
        errors["test"] = {"before": nan, "after": nan}
    _, rot, t = prob.camera(theta)
    rest = robot_sensor_rest_lengths(model)
    result = IdentificationResult(
        names=names,
        units=units,
        start=theta0,
        values=theta,
        std=std,
        covariance=cov,
        converged=converged,
        message=message,
        iterations=it,
        evaluations=prob.evaluations,
        chi2_reduced=chi2,
        identifiability=ident,
        fit_index=fit_idx,
        test_index=test_idx,
        errors=errors,
        failed=failed,
        camera_rotation=rot,
        camera_translation=t,
        elapsed_s=time.perf_counter() - t_start,
        source=source or f"{len(data)} samples",
        _robot_text=text,
        _keys=layout.keys,
        _n_model=layout.n_model,
        _sensor_names=list(sensor_names),
        _rest_lengths=np.array([rest[s] for s in sensor_names]),
        _model_names=model_names,
        _problem_args={
            "r0": r0,
            "t0": t0,
            "position_noise": position_noise,
            "sensor_noise": sensor_noise,
            "use_sensors": use_sensors,
            "loss": loss,
            "loss_scale": loss_scale,
            "priors": prior_map,
            "calibration": calibration,
        },
        _layout_obj=layout,
    )
    return result


# ------------------------------------------------------- calibrated file ----


def _insert_key(table: Any, key: str, value: Any) -> None:
    """Adds ``key`` to a link's table right after its ``section`` or ``stiffness`` key
    (so that it does not land after the comments that end the table), else at the end."""
    anchor = next((k for k in ("stiffness", "section") if k in table), None)
    container = getattr(table, "value", None)
    if anchor is not None and hasattr(container, "_insert_at"):
        try:
            keys = [None if k is None else k.key for k, _ in container.body]
            container._insert_at(keys.index(anchor) + 1, key, value)
            return
        except Exception:
            pass
    table[key] = value


def _calibrated_text(res: IdentificationResult) -> str:
    import re

    import tomlkit

    doc = tomlkit.parse(res._robot_text)
    stamp = time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime())
    key_re = re.compile(r"^([a-z_]+)\[(\d+)\]\.(.+)$")
    for j in range(res._n_model):
        v, s = float(res.values[j]), float(res.std[j])
        for key in res._keys[j]:
            m = key_re.match(key)
            assert m is not None, key
            table = doc[m.group(1)][int(m.group(2))]
            path = m.group(3).split(".")
            for p in path[:-1]:
                if p not in table:
                    _insert_key(table, p, tomlkit.inline_table())
                table = table[p]
            table[path[-1]] = v
        # A comment on the table row holding the value (inline tables take none inside).
        top = key_re.match(res._keys[j][0])
        assert top is not None
        owner = doc[top.group(1)][int(top.group(2))]
        first = top.group(3).split(".")[0]
        item = owner[first]
        note = f"fitted {res.names[j]} = {v:.6g} +- {s:.2g} ({res.units[j]})"
        try:
            old = item.trivia.comment.lstrip("# ") if hasattr(item, "trivia") else ""
            item.comment(f"{note}; {old}" if old and not old.startswith("fitted") else note)
        except Exception:
            pass
    # Sensor gains and offsets folded into the calibration: y_true = (y_meas - o) / g.
    folded: list[str] = []
    unfolded: list[str] = []
    assert res._rest_lengths is not None
    for i, sname in enumerate(res._sensor_names):

        def fitted(kind: str, name: str = sname) -> float | None:
            key = f"{kind}.{name}"
            return float(res.values[res.names.index(key)]) if key in res.names else None

        g, o = fitted("sensor_gain"), fitted("sensor_offset")
        coef = {k: fitted(f"sensor_{k}") for k in ("a", "b", "c", "r0")}
        if g is None and o is None and all(v is None for v in coef.values()):
            continue
        sensor = next(t for t in doc["sensors"] if t["name"] == sname)
        if "calibration" not in sensor:
            unfolded.append(sname)
            continue
        cal = sensor["calibration"]
        was = ", ".join(f"{k}={cal[k]}" for k in ("a", "b", "c", "r0") if k in cal)
        a, b, c = (coef[k] if coef[k] is not None else float(cal[k]) for k in ("a", "b", "c"))
        if coef["r0"] is not None:
            cal["r0"] = coef["r0"]
        # y_true = (y_meas - o) / g: strain coefficients a/g, b/g, (c - o/rest)/g
        gg, oo = (1.0 if g is None else g), (0.0 if o is None else o)
        cal["a"] = a / gg
        cal["b"] = b / gg
        cal["c"] = (c - oo / float(res._rest_lengths[i])) / gg
        parts = [f"{k} {v:.6g}" for k, v in coef.items() if v is not None]
        if g is not None:
            parts.append(f"gain {g:.6g}")
        if o is not None:
            parts.append(f"offset {o:.3e} m")
        cal.comment(f"fitted {', '.join(parts)} folded in (was {was})")
        folded.append(sname)
    lines = [
        f"CALIBRATED by rdsr identify on {stamp} from {res.source}",
        f"({len(res.fit_index)} fit samples, {len(res.test_index)} test samples; "
        f"{'converged' if res.converged else 'NOT CONVERGED'}: {res.message}; reduced "
        f"chi-square {res.chi2_reduced:.3f}).",
        "Fitted values (std from the covariance scaled by the reduced chi-square):",
    ]
    for j, n in enumerate(res.names):
        lines.append(
            f"  {n} = {res.values[j]:.8g} +- {res.std[j]:.3g} {res.units[j]} (start "
            f"{res.start[j]:.8g})"
        )
    e = res.errors
    lines.append(
        f"Tip error, test set: mean {e['test']['before'].tip_mean_mm:.3f} -> "
        f"{e['test']['after'].tip_mean_mm:.3f} mm, "
        f"max {e['test']['before'].tip_max_mm:.3f} -> {e['test']['after'].tip_max_mm:.3f} mm."
    )
    if folded:
        lines.append(f"Fitted sensor calibrations written for: {', '.join(folded)}.")
    if unfolded:
        lines.append(
            "Sensors without a calibration table (gain/offset NOT applied here): "
            f"{', '.join(unfolded)}."
        )
    if any(n.startswith("camera.") for n in res.names):
        r = res.camera_rotation
        t = res.camera_translation
        lines.append("Measuring frame -> base (p_base = R p + t), not a robot-file key:")
        lines.append("  R = " + "; ".join(" ".join(f"{x:.9f}" for x in row) for row in r))
        lines.append("  t = " + " ".join(f"{x:.9f}" for x in t) + " m")
    header = "".join(f"# {ln}\n" for ln in lines) + "#\n"
    return header + tomlkit.dumps(doc)


# -------------------------------------------------------------- simulate ----


def simulate(
    robot: str,
    readings: ArrayLike,
    loads: list[list[tuple[float, NDArray[np.float64]]]],
    points_at: ArrayLike,
    *,
    camera: tuple[ArrayLike, ArrayLike] | None = None,
    sensor_gain: ArrayLike | None = None,
    sensor_offset: ArrayLike | None = None,
    position_noise: float = 0.0,
    sensor_noise: float = 0.0,
    seed: int = 0,
    resistances: bool = False,
) -> tuple[IdentificationData, NDArray[np.bool_]]:
    """Synthetic experiments from ``robot`` (path or TOML text, the truth): forward
    solves of every configuration, positions mapped into the measuring frame
    (``p = R^T (p_base - t)`` with ``camera = (R, t)``), sensor readings
    ``gain x length + offset``, Gaussian noise of the given stds (m); with
    ``resistances``, the sensor readings are resistances (ohm) through the robot file's
    calibration (its ``a, b, c, r0``). Returns the data and a mask of the samples whose
    forward solve converged (the others are dropped)."""
    text, _ = _robot_text_of(robot)
    core = _core.Identification(text, [])
    readings = np.asarray(readings, dtype=float)
    lt = [[(a, np.asarray(f, dtype=float), np.zeros(3)) for a, f in ls] for ls in loads]
    pts = np.atleast_1d(np.asarray(points_at, dtype=float))
    out = core.evaluate(np.zeros(0), readings, lt, pts, False, False)
    ok = np.asarray(out["ok"], dtype=bool)
    r, t = (
        (np.eye(3), np.zeros(3))
        if camera is None
        else (np.asarray(camera[0], float), np.asarray(camera[1], float))
    )
    rng = np.random.default_rng(seed)
    pm = (out["points"] - t) @ r
    pm = pm + rng.normal(0.0, position_noise, pm.shape) if position_noise > 0 else pm
    s = out["sensors"]
    ns = s.shape[1]
    g = np.ones(ns) if sensor_gain is None else np.asarray(sensor_gain, float).reshape(ns)
    o = np.zeros(ns) if sensor_offset is None else np.asarray(sensor_offset, float).reshape(ns)
    s = s * g + o
    s = s + rng.normal(0.0, sensor_noise, s.shape) if sensor_noise > 0 else s
    idx = np.flatnonzero(ok)
    ohm = None
    if resistances:
        from rdsr.calibration import Calibration, SensorCalibration

        arr = _calibration_arrays(text, [n for n in _sensor_names_of(text)])
        table = Calibration(
            SensorCalibration(
                n,
                arr["a"][j],
                arr["b"][j],
                arr["c"][j],
                r0=arr["r0"][j],
                rest_length=arr["rest"][j],
            )
            for j, n in enumerate(_sensor_names_of(text))
        )
        ohm = table.inverse(s[idx])
    data = IdentificationData(
        readings=readings[idx],
        loads=[loads[i] for i in idx],
        points_at=pts,
        positions=pm[idx],
        sensors=None if resistances else s[idx],
        resistances=ohm,
    )
    return data, ok


def _sensor_names_of(text: str) -> list[str]:
    from rdsr.calibration import _RobotText

    return _RobotText.parse(text, "robot file").sensor_names
