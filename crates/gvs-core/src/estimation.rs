//! Shape and 3-D force estimation (docs/method.md section 5, M10) from measured
//! actuator and sensor length changes.
//!
//! Unknowns: the coordinates `q`, all actuator forces `u`, and a force vector
//! (global frame, moments zero) at each known force point. The constraint is
//! the equilibrium (M8). We solve (M10) in its *reduced* (null-space) form:
//! the forward problem is solved exactly for the current force estimate, with
//! every actuator held at its measured length (plus, with a finite actuator
//! sigma, an estimated length error `delta`), so (M8) holds at every iterate;
//! the parameters `p = (forces, delta)` are then updated by Levenberg-Marquardt
//! on the weighted length residuals, with the exact reduced Jacobian from the
//! implicit-function theorem (`dz/dp = -J^-1 dres/dp` on the forward problem's
//! factorised Jacobian). The linearised posterior covariance of the forces is
//! the inverse of the Gauss-Newton normal matrix of the reduced problem.
//!
//! Options: noise sigmas, a Gaussian prior per force (unobservable directions
//! fall back to it), the "force orthogonal to the backbone" model of earlier
//! work (each force in the plane spanned by the point's local y and z axes),
//! and a sensor mask (a broken sensor is left out, not faked).
//!
//! Trust: every estimate carries an [`EstimateStatus`]. `converged` means a
//! verified minimum: before an estimate is reported converged, first-order
//! optimality is checked on the exact reduced Jacobian at the final point
//! (never a stale one, see [`EstimatorSettings::gradient_tolerance`]). The fit
//! is tested against its chi-square distribution ([`Estimate::p_value`]); an
//! implausible fit is [`EstimateStatus::Misfit`] and names the worst sensors.
//! Force directions that the used sensors cannot observe are found before
//! iterating ([`EstimatorSettings::observability_threshold`]): without a prior
//! they are an [`Error::InvalidArgument`] naming them, with a prior they fall
//! back to it and the estimate is [`EstimateStatus::Unobservable`]. Every call
//! is bounded in wall time ([`EstimatorSettings::max_time_s`]); an estimate
//! that does not reach a verified minimum is [`Error::EstimateNotConverged`]
//! carrying the last iterate.

use crate::error::{Error, Result};
use crate::kinematics::{forward, frame_at, jacobian_at, ChainBuffer, PointLoad};
use crate::lengths::length_change;
use crate::model::{ChainPoint, Control, Model};
use crate::solver::{evaluate_system, solve_statics, SolveOptions, SolveReport, StaticsInput};
use crate::statics::sensor_jacobian;
use crate::workspace::Workspace;
use nalgebra::{DMatrix, DVector, Matrix3, SymmetricEigen, Vector3};
use std::time::Instant;

/// How the unknown forces are modelled.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ForceModel {
    /// A free 3-D force at each point.
    Free,
    /// Each force orthogonal to the local backbone tangent (earlier work's assumption).
    Orthogonal,
}

impl ForceModel {
    /// Parses `"free"` or `"orthogonal"`.
    pub fn parse(s: &str) -> Result<Self> {
        match s {
            "free" => Ok(Self::Free),
            "orthogonal" => Ok(Self::Orthogonal),
            other => Err(Error::arg("force_model", format!("expected \"free\" or \"orthogonal\", got {other:?}"))),
        }
    }
    fn dims(self) -> usize {
        match self {
            Self::Free => 3,
            Self::Orthogonal => 2,
        }
    }
}

/// Settings of an [`Estimator`], with documented defaults.
#[derive(Clone, Debug, PartialEq)]
pub struct EstimatorSettings {
    /// Arc lengths of the force points, m (default: the tip).
    pub force_points: Vec<f64>,
    /// Standard deviation of each sensor length change, m (default 5e-4).
    pub sensor_sigma: f64,
    /// Standard deviation of each actuator length; `None` = exact (default).
    pub actuator_sigma: Option<f64>,
    /// Prior standard deviation of each force component, N; `None` = no prior.
    pub force_prior_sigma: Option<f64>,
    /// Force model (default free).
    pub force_model: ForceModel,
    /// Sensors used (default all); a `false` entry leaves that sensor out.
    pub sensor_mask: Option<Vec<bool>>,
    /// Bound `|f| <= max_force` (N) on each force (a second-order cone), or none.
    /// Bounds need the `constrained` feature (default on).
    pub max_force: Option<f64>,
    /// Box `min <= u_k <= max` (N, tension positive) on every actuator force, or none.
    pub actuator_force_limits: Option<(f64, f64)>,
    /// Outer iterations (default 40).
    pub max_iterations: usize,
    /// Convergence: parameter step below this times `1 + |p|` (default 1e-8), or a
    /// relative cost decrease below 1e-12.
    pub step_tolerance: f64,
    /// Wall-time bound of one whole estimate (all iterations and restarts), s
    /// (default 0.5). Each inner forward solve gets the remaining time as its cap
    /// (or `forward.max_time_s` if that is smaller). Over it:
    /// [`Error::EstimateNotConverged`] with the last iterate.
    pub max_time_s: f64,
    /// First-order optimality, checked on the exact reduced Jacobian `G` at the
    /// final point before an estimate is reported converged: the Gauss-Newton
    /// step `d` from there (under the bounds, if any) must satisfy
    /// `|G d| <= gradient_tolerance` (default 1e-3). `|G d|` is the distance to
    /// the minimum of the local model in posterior standard deviations (for no
    /// bounds, `sqrt(g^T (G^T G)^-1 g)` with the gradient `g = G^T W r`), and
    /// `|G d|^2 / 2` the cost decrease still to be had. A point where no step
    /// lowers the cost from the exact `G` is stationary to working precision and
    /// also counts as converged (the noise floor of the forward solves).
    pub gradient_tolerance: f64,
    /// An estimate whose chi-square p-value ([`Estimate::p_value`]) is below this is
    /// [`EstimateStatus::Misfit`] (default 1e-6: at 15 degrees of freedom,
    /// `chi2 > 55`). Must lie in `[0, 1)`; 0 switches the test off.
    pub misfit_p_value: f64,
    /// A force direction is unobservable when the measurements' information along
    /// it (an eigenvalue of the data normal matrix of the forces, with any
    /// actuator length errors eliminated) is at most this times the largest
    /// eigenvalue (default 1e-8: its standard deviation 1e4 times the best
    /// observed direction's, or more). Checked at the start of every estimate
    /// (without a prior: an error) and at its end (with a prior: the status).
    pub observability_threshold: f64,
    /// Gross misfit: when even the linearised best fit from a run's start leaves
    /// `chi2` above this (default 1e6: one reading about 1000 sigma off, e.g. a 5 m
    /// reading on a 43 mm piece, or a misplaced decimal point), the run does not
    /// iterate (it would chase the reading to absurd forces until the time bound)
    /// and the estimate is [`EstimateStatus::Misfit`] with `converged == false`.
    pub gross_misfit_chi2: f64,
    /// Settings of the inner forward solves.
    pub forward: SolveOptions,
}

impl Default for EstimatorSettings {
    fn default() -> Self {
        Self {
            force_points: Vec::new(),
            sensor_sigma: 5e-4,
            actuator_sigma: None,
            force_prior_sigma: None,
            force_model: ForceModel::Free,
            sensor_mask: None,
            max_force: None,
            actuator_force_limits: None,
            max_iterations: 40,
            step_tolerance: 1e-8,
            max_time_s: 0.5,
            gradient_tolerance: 1e-3,
            misfit_p_value: 1e-6,
            observability_threshold: 1e-8,
            gross_misfit_chi2: 1e6,
            forward: SolveOptions::default(),
        }
    }
}

/// How far an estimate can be trusted. When several apply, the first in this
/// order is reported: `NotConverged`, `Misfit`, `Unobservable`, `BoundActive`, `Ok`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum EstimateStatus {
    /// A verified minimum whose fit is plausible at the stated sigmas, every force
    /// direction observed, no bound active.
    Ok,
    /// The fit is implausible at the stated sigmas: chi-square p-value below
    /// [`EstimatorSettings::misfit_p_value`], or a cost that is not finite (then
    /// `converged` is false). See [`Estimate::worst_sensors`].
    Misfit,
    /// With a force prior: some force directions are not observed by the sensors
    /// and fall back to the prior ([`Estimate::unobservable_directions`]).
    Unobservable,
    /// A bound (`max_force` or `actuator_force_limits`) is active at the estimate:
    /// the data would put the estimate beyond it.
    BoundActive,
    /// No verified minimum (iteration or time limit); only inside
    /// [`Error::EstimateNotConverged`].
    NotConverged,
}

impl EstimateStatus {
    /// `"ok"`, `"misfit"`, `"unobservable"`, `"bound_active"` or `"not_converged"`.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Ok => "ok",
            Self::Misfit => "misfit",
            Self::Unobservable => "unobservable",
            Self::BoundActive => "bound_active",
            Self::NotConverged => "not_converged",
        }
    }

    /// Whether an estimate with this status may warm-start the next sample.
    pub fn feeds_warm_start(self) -> bool {
        matches!(self, Self::Ok | Self::Unobservable | Self::BoundActive)
    }
}

/// Where the iteration of the returned estimate started.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum StartPoint {
    /// The given start estimate (a [`Tracker`]: its last good estimate).
    Warm,
    /// The zero-force solution of the measured actuator lengths.
    ZeroForce,
    /// The last good estimate this estimator returned (a restart when the first
    /// start ended in an implausible fit).
    Previous,
}

impl StartPoint {
    /// `"warm"`, `"zero_force"` or `"previous"`.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Warm => "warm",
            Self::ZeroForce => "zero_force",
            Self::Previous => "previous",
        }
    }
}

/// The result of one estimation.
#[derive(Clone, Debug, PartialEq)]
pub struct Estimate {
    /// How far the estimate can be trusted (see [`EstimateStatus`]).
    pub status: EstimateStatus,
    /// Forces at the force points, N, global frame (k x 3).
    pub forces: Vec<Vector3<f64>>,
    /// The same forces in the local (body) frame of each point.
    pub forces_local: Vec<Vector3<f64>>,
    /// Linearised posterior covariance of the forces (3k x 3k, global frame, N^2).
    pub force_covariance: DMatrix<f64>,
    /// Posterior standard deviations along each point's local axes (k x 3), N.
    pub force_std_local: Vec<Vector3<f64>>,
    /// Information along the local axes, `1 / variance` without the prior (k x 3), N^-2.
    pub information_local: Vec<Vector3<f64>>,
    /// With a prior: `1 - posterior variance / prior variance` along the local axes (k x 3).
    pub observability: Option<Vec<Vector3<f64>>>,
    /// Generalised coordinates.
    pub q: Vec<f64>,
    /// All actuator forces, N.
    pub u: Vec<f64>,
    /// Estimated actuator length errors, m (zero when actuator lengths are exact).
    pub actuator_length_errors: Vec<f64>,
    /// Sensor residuals `y_s(q) - y_s^m`, m (NaN for masked sensors).
    pub sensor_residuals: Vec<f64>,
    /// Final cost `1/2 |W r|^2` (dimensionless).
    pub cost: f64,
    /// Fit statistic `chi2 = 2 cost = |W r|^2` over all weighted rows (used sensors,
    /// actuator length rows when `actuator_sigma` is set, prior rows when
    /// `force_prior_sigma` is set).
    pub chi2: f64,
    /// Degrees of freedom of `chi2`: weighted rows minus estimated parameters. The
    /// prior rows count as measurements (3 per force point) and each actuator length
    /// row is matched by its estimated length error, so this is
    /// `used sensors + 3 k (with a prior) - force parameters`.
    pub degrees_of_freedom: usize,
    /// `P(X >= chi2)` for `X` chi-square with `degrees_of_freedom`; NaN when there are
    /// no degrees of freedom (no test possible), 0 for a cost that is not finite.
    pub p_value: f64,
    /// Sensor residuals over `sensor_sigma` (NaN for masked sensors).
    pub normalized_residuals: Vec<f64>,
    /// Up to three used sensors with the largest `|normalized_residuals|`, largest first.
    pub worst_sensors: Vec<usize>,
    /// With a prior: force directions the sensors do not observe, each as one unit
    /// vector over all force points (k global 3-vectors); empty when all are observed.
    pub unobservable_directions: Vec<Vec<Vector3<f64>>>,
    /// The optimality measure `|G d|` at the final point (see
    /// [`EstimatorSettings::gradient_tolerance`]).
    pub optimality: f64,
    /// Where the returned iteration started.
    pub start: StartPoint,
    /// Wall time of the whole call, s.
    pub elapsed_s: f64,
    /// Whether the outer iteration stopped at a verified minimum (first-order
    /// optimality on the exact reduced Jacobian) with a finite cost.
    pub converged: bool,
    /// Outer iterations.
    pub iterations: usize,
    /// Report of the final forward solve.
    pub forward_report: SolveReport,
    /// Reduced parameters (forces, length errors) for warm starts.
    pub parameters: Vec<f64>,
    /// Whether the covariance comes from the exact reduced Jacobian at the final
    /// point (always true for a converged estimate).
    pub jacobian_fresh: bool,
}

/// A reusable estimator for one model and one set of settings.
#[derive(Debug)]
pub struct Estimator {
    model: Model,
    settings: EstimatorSettings,
    points: Vec<ChainPoint>,
    mask: Vec<bool>,
    ws: Workspace,
    chain: ChainBuffer<f64>,
    /// Orthogonal model: per point the basis (global) of the force plane.
    bases: Vec<[Vector3<f64>; 2]>,
    /// Reduced Jacobian of the last estimate and the parameters it belongs to:
    /// a warm start from that estimate reuses it for its first step.
    last_g: Option<(Vec<f64>, DMatrix<f64>, DMatrix<f64>)>,
    /// `du/dp` (n_actuators x n_params) at the point of the last reduced Jacobian.
    du: DMatrix<f64>,
    /// Start and wall-time bound of the call in progress.
    clock: Option<(Instant, f64)>,
    /// The last estimate this estimator returned whose status feeds a warm start
    /// (a restart point when a fit is implausible).
    previous: Option<Estimate>,
    /// Stability of the forward state of the last reduced Jacobian (its exact
    /// tangent): (stable, smallest projected eigenvalue). The inner forward
    /// solves skip their own test; the estimate is tested once, here.
    last_stability: (bool, f64),
}

/// One run of the outer iteration from one start, before its status is set.
struct Run {
    est: Estimate,
    /// Why it stopped without a verified minimum.
    stop: Option<String>,
    g: DMatrix<f64>,
    p: Vec<f64>,
    /// `du/dp` belonging to `g`.
    du: DMatrix<f64>,
}

impl Estimator {
    /// Builds an estimator. Every actuator is treated as length-measured.
    pub fn new(model: &Model, settings: EstimatorSettings) -> Result<Self> {
        let mut settings = settings;
        if settings.force_points.is_empty() {
            settings.force_points.push(model.length);
        }
        let points = settings
            .force_points
            .iter()
            .map(|&x| {
                model.locate(x).map_err(|_| {
                    Error::arg(
                        "force_points",
                        format!("{x} m lies outside the backbone [0, {}] m", crate::model::fmt_len(model.length)),
                    )
                })
            })
            .collect::<Result<Vec<_>>>()?;
        if !(settings.sensor_sigma.is_finite() && settings.sensor_sigma > 0.0) {
            return Err(Error::arg(
                "sensor_sigma",
                format!("must be a positive number of m, got {}", settings.sensor_sigma),
            ));
        }
        if let Some(s) = settings.actuator_sigma {
            if !(s.is_finite() && s > 0.0) {
                return Err(Error::arg("actuator_sigma", format!("must be a positive number of m or None, got {s}")));
            }
        }
        if let Some(s) = settings.force_prior_sigma {
            if !(s.is_finite() && s > 0.0) {
                return Err(Error::arg(
                    "force_prior_sigma",
                    format!("must be a positive number of N or None, got {s}"),
                ));
            }
        }
        if !cfg!(feature = "constrained") {
            for (name, set) in
                [("max_force", settings.max_force.is_some()), ("actuator_force_limits", settings.actuator_force_limits.is_some())]
            {
                if set {
                    return Err(Error::arg(
                        name,
                        "bounds need gvs-core's `constrained` feature (the clarabel conic solver), which this build leaves out",
                    ));
                }
            }
        }
        if let Some(fm) = settings.max_force {
            if !(fm.is_finite() && fm > 0.0) {
                return Err(Error::arg("max_force", format!("must be a positive number of N or None, got {fm}")));
            }
        }
        if let Some((lo, hi)) = settings.actuator_force_limits {
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                return Err(Error::arg(
                    "actuator_force_limits",
                    format!("must be finite (min, max) with min < max, N; got ({lo}, {hi})"),
                ));
            }
        }
        if !(settings.max_time_s.is_finite() && settings.max_time_s > 0.0) {
            return Err(Error::arg(
                "max_time_s",
                format!("must be a positive number of s, got {}", settings.max_time_s),
            ));
        }
        if !(settings.gradient_tolerance.is_finite() && settings.gradient_tolerance > 0.0) {
            return Err(Error::arg(
                "gradient_tolerance",
                format!("must be a positive number, got {}", settings.gradient_tolerance),
            ));
        }
        if !(0.0..1.0).contains(&settings.misfit_p_value) {
            return Err(Error::arg("misfit_p_value", format!("must lie in [0, 1), got {}", settings.misfit_p_value)));
        }
        if !(0.0..1.0).contains(&settings.observability_threshold) {
            return Err(Error::arg(
                "observability_threshold",
                format!("must lie in [0, 1), got {}", settings.observability_threshold),
            ));
        }
        if settings.gross_misfit_chi2.is_nan() || settings.gross_misfit_chi2 <= 0.0 {
            return Err(Error::arg(
                "gross_misfit_chi2",
                format!("must be a positive number (or infinity), got {}", settings.gross_misfit_chi2),
            ));
        }
        if settings.max_iterations == 0 {
            return Err(Error::arg("max_iterations", "must be >= 1, got 0"));
        }
        let mask = match &settings.sensor_mask {
            None => vec![true; model.sensors.len()],
            Some(m) if m.len() == model.sensors.len() => m.clone(),
            Some(m) => {
                return Err(Error::arg(
                    "sensor_mask",
                    format!("expected {} entries (one per sensor), got {}", model.sensors.len(), m.len()),
                ))
            }
        };
        let mut em = model.clone();
        for a in em.actuators.iter_mut() {
            a.control = Control::Length;
        }
        let ws = Workspace::new(&em);
        let chain = ChainBuffer::new(&em);
        let bases = vec![[Vector3::y(), Vector3::z()]; points.len()];
        Ok(Self {
            model: em,
            settings,
            points,
            mask,
            ws,
            chain,
            bases,
            last_g: None,
            du: DMatrix::zeros(0, 0),
            clock: None,
            previous: None,
            last_stability: (true, f64::NAN),
        })
    }

    /// The settings in use.
    pub fn settings(&self) -> &EstimatorSettings {
        &self.settings
    }

    fn n_force_params(&self) -> usize {
        self.points.len() * self.settings.force_model.dims()
    }

    fn n_params(&self) -> usize {
        self.n_force_params() + if self.settings.actuator_sigma.is_some() { self.model.actuators.len() } else { 0 }
    }

    /// Force at point `k` from the parameters (global frame).
    fn force(&self, p: &[f64], k: usize) -> Vector3<f64> {
        match self.settings.force_model {
            ForceModel::Free => Vector3::new(p[3 * k], p[3 * k + 1], p[3 * k + 2]),
            ForceModel::Orthogonal => self.bases[k][0] * p[2 * k] + self.bases[k][1] * p[2 * k + 1],
        }
    }

    /// d(force_k)/d(its parameters), 3 x d.
    fn force_basis(&self, k: usize) -> Vec<Vector3<f64>> {
        match self.settings.force_model {
            ForceModel::Free => vec![Vector3::x(), Vector3::y(), Vector3::z()],
            ForceModel::Orthogonal => self.bases[k].to_vec(),
        }
    }

    fn check_measurements(&self, ya: &[f64], ys: &[f64]) -> Result<()> {
        let (na, ns) = (self.model.actuators.len(), self.model.sensors.len());
        if ya.len() != na {
            return Err(Error::arg("actuator_lengths", format!("expected shape ({na},), got ({},)", ya.len())));
        }
        if ys.len() != ns {
            return Err(Error::arg("sensor_lengths", format!("expected shape ({ns},), got ({},)", ys.len())));
        }
        let bad: Vec<usize> = (0..na).filter(|&i| !ya[i].is_finite()).collect();
        if !bad.is_empty() {
            return Err(Error::arg("actuator_lengths", format!("entries {bad:?} are not finite")));
        }
        let bad: Vec<usize> = (0..ns).filter(|&i| self.mask[i] && !ys[i].is_finite()).collect();
        if !bad.is_empty() {
            return Err(Error::arg(
                "sensor_lengths",
                format!("entries {bad:?} are not finite (mask them with sensor_mask to estimate without them)"),
            ));
        }
        Ok(())
    }

    /// Forward solve for parameters `p`: loads and targets; returns the report.
    fn forward_solve(
        &mut self,
        p: &[f64],
        ya: &[f64],
        warm: bool,
        trial: bool,
        loads: &mut Vec<PointLoad>,
        act: &mut Vec<f64>,
    ) -> Result<SolveReport> {
        loads.clear();
        for k in 0..self.points.len() {
            loads.push(PointLoad { point: self.points[k], force: self.force(p, k), moment: Vector3::zeros() });
        }
        act.clear();
        act.extend_from_slice(ya);
        if self.settings.actuator_sigma.is_some() {
            let off = self.n_force_params();
            for (a, d) in act.iter_mut().zip(&p[off..]) {
                *a += d;
            }
        }
        let input = StaticsInput { actuation: act, loads, gravity: self.model.gravity };
        let mut opts = self.settings.forward;
        // The stability of the estimated state is tested once on the exact
        // tangent of its reduced Jacobian (`last_stability`), not in every trial.
        opts.check_stability = false;
        // A trial step whose forward solve does not converge directly from the current
        // state is rejected (the damping grows and the step shrinks): no load
        // continuation for trials, which would spend the time budget on a rejected step.
        opts.continuation &= !trial;
        let remaining = self.remaining_s();
        if remaining <= 0.0 {
            return Err(Error::NotConverged(Box::new(crate::error::ConvergenceFailure {
                reason: "estimator time limit reached".into(),
                iterations: 0,
                residual_norm: f64::NAN,
                q: self.ws.q().to_vec(),
                u: self.ws.u().to_vec(),
                elapsed_s: self.clock.map_or(0.0, |(t0, _)| t0.elapsed().as_secs_f64()),
            })));
        }
        opts.max_time_s = opts.max_time_s.min(remaining);
        solve_statics(&self.model, &mut self.ws, &input, warm, &opts)
    }

    /// Wall time left of the call in progress, s (infinite outside a call).
    fn remaining_s(&self) -> f64 {
        match self.clock {
            Some((t0, limit)) => limit - t0.elapsed().as_secs_f64(),
            None => f64::INFINITY,
        }
    }

    /// Weighted residuals and cost at the current forward state.
    fn residuals(&self, p: &[f64], ys: &[f64], r: &mut Vec<f64>) -> f64 {
        r.clear();
        let q = self.ws.q();
        let ss = self.settings.sensor_sigma;
        for (i, s) in self.model.sensors.iter().enumerate() {
            if self.mask[i] {
                r.push((length_change(&self.model, &s.path, q) - ys[i]) / ss);
            }
        }
        if let Some(sa) = self.settings.actuator_sigma {
            for d in &p[self.n_force_params()..] {
                r.push(d / sa);
            }
        }
        if let Some(sf) = self.settings.force_prior_sigma {
            for k in 0..self.points.len() {
                let f = self.force(p, k);
                r.extend_from_slice(&[f[0] / sf, f[1] / sf, f[2] / sf]);
            }
        }
        0.5 * r.iter().map(|v| v * v).sum::<f64>()
    }

    /// Reduced Jacobian G = d(weighted residual)/dp at the current forward state.
    fn reduced_jacobian(&mut self, loads: &[PointLoad], act: &[f64]) -> Result<DMatrix<f64>> {
        let model = &self.model;
        let n = model.n_dof;
        let input = StaticsInput { actuation: act, loads, gravity: model.gravity };
        evaluate_system(model, &mut self.ws, &input, true)?;
        let (stable, lo, _) = crate::stability::projected_stiffness(&self.ws.jac, &mut self.ws.stability);
        self.last_stability = (stable, lo);
        if !self.ws.lu.factor(&self.ws.jac) {
            return Err(Error::arg("actuator_lengths", "the forward problem is singular at this configuration"));
        }
        self.ws.jacobian_factored = true;
        let m = self.ws.z.len();
        let q = self.ws.z[..n].to_vec();
        forward(model, &mut self.chain, &q);
        let np = self.n_params();
        let mut dq = DMatrix::zeros(n, np);
        let mut du = DMatrix::zeros(model.actuators.len(), np);
        let length_idx = self.ws.length_idx.clone();
        let mut rhs = vec![0.0; m];
        let mut col = 0;
        for k in 0..self.points.len() {
            let (g, j) = jacobian_at(model, &self.chain, &q, &self.points[k]);
            for e in self.force_basis(k) {
                // dres/dF = -J_lin^T R^T e (equilibrium rows only); dz = -Jac^-1 dres.
                let fb = g.r.transpose() * e;
                rhs.iter_mut().for_each(|v| *v = 0.0);
                for i in 0..n {
                    rhs[i] = j[(3, i)] * fb[0] + j[(4, i)] * fb[1] + j[(5, i)] * fb[2];
                }
                self.ws.lu.solve_in_place(&mut rhs);
                dq.column_mut(col).copy_from_slice(&rhs[..n]);
                for (l, &a) in length_idx.iter().enumerate() {
                    du[(a, col)] = rhs[n + l];
                }
                col += 1;
            }
        }
        if self.settings.actuator_sigma.is_some() {
            // dres/d(delta_a) = -e_{n + a} on the length rows.
            for a in 0..model.actuators.len() {
                rhs.iter_mut().for_each(|v| *v = 0.0);
                let l = self.ws.length_idx.iter().position(|&i| i == a).expect("all actuators length-controlled");
                rhs[n + l] = 1.0;
                self.ws.lu.solve_in_place(&mut rhs);
                dq.column_mut(col).copy_from_slice(&rhs[..n]);
                for (l, &a) in length_idx.iter().enumerate() {
                    du[(a, col)] = rhs[n + l];
                }
                col += 1;
            }
        }
        self.du = du;
        let bs = sensor_jacobian(model, &q);
        let ss = self.settings.sensor_sigma;
        let rows_s: Vec<usize> = (0..model.sensors.len()).filter(|&i| self.mask[i]).collect();
        let n_rows = rows_s.len()
            + if self.settings.actuator_sigma.is_some() { model.actuators.len() } else { 0 }
            + if self.settings.force_prior_sigma.is_some() { 3 * self.points.len() } else { 0 };
        let mut g = DMatrix::zeros(n_rows, np);
        for (r, &i) in rows_s.iter().enumerate() {
            for c in 0..np {
                let mut acc = 0.0;
                for j in 0..n {
                    acc += bs[(i, j)] * dq[(j, c)];
                }
                g[(r, c)] = acc / ss;
            }
        }
        let mut r0 = rows_s.len();
        if let Some(sa) = self.settings.actuator_sigma {
            let off = self.n_force_params();
            for a in 0..model.actuators.len() {
                g[(r0 + a, off + a)] = 1.0 / sa;
            }
            r0 += model.actuators.len();
        }
        if let Some(sf) = self.settings.force_prior_sigma {
            let d = self.settings.force_model.dims();
            for k in 0..self.points.len() {
                for (c, e) in self.force_basis(k).iter().enumerate() {
                    for i in 0..3 {
                        g[(r0 + 3 * k + i, d * k + c)] = e[i] / sf;
                    }
                }
            }
        }
        Ok(g)
    }

    fn constrained(&self) -> bool {
        self.settings.max_force.is_some() || self.settings.actuator_force_limits.is_some()
    }

    /// The damped Gauss-Newton step under the bounds, as a conic QP solved by
    /// clarabel: `min 1/2 dp^T A dp + grad^T dp` subject to `|f_k + T_k dp| <= F_max`
    /// (second-order cones) and `min <= u + du/dp dp <= max` (linearised box).
    #[cfg(feature = "constrained")]
    fn constrained_step(&self, a: &DMatrix<f64>, grad: &DVector<f64>, p: &[f64], u: &[f64]) -> Option<DVector<f64>> {
        use clarabel::algebra::CscMatrix;
        use clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
        let np = p.len();
        let d = self.settings.force_model.dims();
        let mut rows: Vec<Vec<f64>> = Vec::new();
        let mut b = Vec::new();
        let mut cones = Vec::new();
        if let Some(fmax) = self.settings.max_force {
            for k in 0..self.points.len() {
                // s = [F_max; f_k + T_k dp] in the cone: rows [0; -T_k].
                rows.push(vec![0.0; np]);
                b.push(fmax);
                let f = self.force(p, k);
                let basis = self.force_basis(k);
                for i in 0..3 {
                    let mut row = vec![0.0; np];
                    for (c, e) in basis.iter().enumerate() {
                        row[d * k + c] = -e[i];
                    }
                    rows.push(row);
                    b.push(f[i]);
                }
                cones.push(SupportedConeT::SecondOrderConeT(4));
            }
        }
        if let Some((lo, hi)) = self.settings.actuator_force_limits {
            let na = self.model.actuators.len();
            for k in 0..na {
                rows.push((0..np).map(|c| self.du[(k, c)]).collect());
                b.push(hi - u[k]);
                rows.push((0..np).map(|c| -self.du[(k, c)]).collect());
                b.push(u[k] - lo);
            }
            cones.push(SupportedConeT::NonnegativeConeT(2 * na));
        }
        let pm: Vec<Vec<f64>> =
            (0..np).map(|i| (0..np).map(|j| if j >= i { a[(i, j)] } else { 0.0 }).collect()).collect();
        let pcsc = CscMatrix::from(&pm);
        let acsc = CscMatrix::from(&rows);
        let q: Vec<f64> = grad.iter().copied().collect();
        let settings = DefaultSettingsBuilder::default().verbose(false).max_iter(100).build().ok()?;
        let mut solver = DefaultSolver::new(&pcsc, &q, &acsc, &b, &cones, settings).ok()?;
        solver.solve();
        match solver.solution.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => Some(DVector::from_vec(solver.solution.x.clone())),
            _ => None,
        }
    }

    /// Without the `constrained` feature no bound can be set ([`Estimator::new`]
    /// refuses them), so this is never called.
    #[cfg(not(feature = "constrained"))]
    fn constrained_step(&self, _: &DMatrix<f64>, _: &DVector<f64>, _: &[f64], _: &[f64]) -> Option<DVector<f64>> {
        None
    }

    fn update_bases(&mut self) {
        if self.settings.force_model != ForceModel::Orthogonal {
            return;
        }
        let q = self.ws.q().to_vec();
        forward(&self.model, &mut self.chain, &q);
        for (k, pt) in self.points.iter().enumerate() {
            let g = frame_at(&self.model, &self.chain, &q, pt);
            self.bases[k] = [g.r.column(1).into_owned(), g.r.column(2).into_owned()];
        }
    }

    /// Estimates shape and forces from measured length changes (m): one per
    /// actuator and one per sensor (masked sensors may hold NaN). Starts from
    /// the zero-force solution of the measured actuator lengths, or from
    /// `start` (a previous estimate of this estimator) when given; when that run
    /// ends in an implausible fit or without a verified minimum, restarts from the
    /// zero-force solution and from the last good estimate and keeps the best
    /// ([`Estimate::start`]).
    ///
    /// Returns an estimate with its [`Estimate::status`] (ok, misfit, unobservable,
    /// bound active). Errors: [`Error::InvalidArgument`] for bad measurements or,
    /// naming them, force directions the used sensors cannot observe (argument
    /// `sensor_mask` when sensors are masked, else `force_points`; never with a
    /// force prior); [`Error::NotConverged`] when the first forward solve fails;
    /// [`Error::EstimateNotConverged`] (with the last iterate) at the iteration or
    /// wall-time limit.
    pub fn estimate(
        &mut self,
        actuator_lengths: &[f64],
        sensor_lengths: &[f64],
        start: Option<&Estimate>,
    ) -> Result<Estimate> {
        self.estimate_inner(actuator_lengths, sensor_lengths, start, false)
    }

    /// `allow_stale`: a warm start may keep the previous sample's reduced Jacobian
    /// for its steps (a chord Gauss-Newton) while each step cuts the cost at least
    /// tenfold. Convergence is only ever claimed after first-order optimality holds
    /// on the exact reduced Jacobian at the final point.
    fn estimate_inner(
        &mut self,
        actuator_lengths: &[f64],
        sensor_lengths: &[f64],
        start: Option<&Estimate>,
        allow_stale: bool,
    ) -> Result<Estimate> {
        let t0 = Instant::now();
        self.check_measurements(actuator_lengths, sensor_lengths)?;
        if let Some(s) = start {
            if s.parameters.len() != self.n_params() || s.q.len() != self.model.n_dof {
                return Err(Error::arg("start", "estimate from another estimator or model"));
            }
        }
        self.clock = Some((t0, self.settings.max_time_s));
        let result = self.estimate_restarts(actuator_lengths, sensor_lengths, start, allow_stale);
        self.clock = None;
        let Run { mut est, stop, g, p, du } = result?;
        est.elapsed_s = t0.elapsed().as_secs_f64();
        self.last_g = Some((p, g, du));
        match stop {
            Some(reason) => {
                est.status = EstimateStatus::NotConverged;
                Err(Error::EstimateNotConverged { reason, estimate: Box::new(est) })
            }
            None => {
                if est.status.feeds_warm_start() {
                    self.previous = Some(est.clone());
                }
                Ok(est)
            }
        }
    }

    /// Runs from the first start; when that ends without a verified minimum or in an
    /// implausible fit, restarts from the zero-force solution and from the previous
    /// good estimate (within the time bound) and keeps the best run.
    fn estimate_restarts(
        &mut self,
        ya: &[f64],
        ys: &[f64],
        start: Option<&Estimate>,
        allow_stale: bool,
    ) -> Result<Run> {
        let first = if start.is_some() { StartPoint::Warm } else { StartPoint::ZeroForce };
        let mut best = self.run(ya, ys, start, first, allow_stale)?;
        if !self.needs_restart(&best) {
            return Ok(best);
        }
        let mut candidates: Vec<(Option<Estimate>, StartPoint)> = Vec::new();
        if start.is_some() {
            candidates.push((None, StartPoint::ZeroForce));
        }
        if let Some(prev) = &self.previous {
            if start.map_or(true, |s| s.parameters != prev.parameters) {
                candidates.push((Some(prev.clone()), StartPoint::Previous));
            }
        }
        for (s, kind) in candidates {
            if self.remaining_s() <= 0.0 {
                break;
            }
            // A restart that fails (its forward solve, the time bound) leaves the best run.
            if let Ok(r) = self.run(ya, ys, s.as_ref(), kind, false) {
                let better = match (r.stop.is_none(), best.stop.is_none()) {
                    (true, false) => true,
                    (false, true) => false,
                    _ => r.est.cost < best.est.cost,
                };
                if better {
                    best = r;
                }
            }
            if !self.needs_restart(&best) {
                break;
            }
        }
        Ok(best)
    }

    /// A run ended without a verified minimum (not for lack of time), or its fit is
    /// implausible at a finite cost.
    fn needs_restart(&self, r: &Run) -> bool {
        r.est.cost.is_finite()
            && self.remaining_s() > 0.0
            && (r.stop.is_some() || r.est.status == EstimateStatus::Misfit)
    }

    /// One run of the outer iteration from one start.
    fn run(
        &mut self,
        actuator_lengths: &[f64],
        sensor_lengths: &[f64],
        start: Option<&Estimate>,
        kind: StartPoint,
        allow_stale: bool,
    ) -> Result<Run> {
        let np = self.n_params();
        let mut p = vec![0.0; np];
        let mut loads = Vec::with_capacity(self.points.len());
        let mut act = Vec::with_capacity(self.model.actuators.len());
        let warm = match start {
            Some(s) => {
                p.copy_from_slice(&s.parameters);
                self.ws.set_state(&self.model, &s.q, &s.u);
                true
            }
            None => false,
        };
        let mut report = self.forward_solve(&p, actuator_lengths, warm, false, &mut loads, &mut act)?;
        self.update_bases();
        if self.settings.force_model == ForceModel::Orthogonal && warm {
            if let Some(s) = start {
                for k in 0..self.points.len() {
                    p[2 * k] = s.forces[k].dot(&self.bases[k][0]);
                    p[2 * k + 1] = s.forces[k].dot(&self.bases[k][1]);
                }
                report = self.forward_solve(&p, actuator_lengths, true, false, &mut loads, &mut act)?;
            }
        }
        let mut r = Vec::new();
        let mut cost = self.residuals(&p, sensor_lengths, &mut r);
        let mut mu = 1e-9;
        let mut iterations = 0;
        let reuse = match (&self.last_g, start) {
            (Some((pl, g, du)), Some(s)) if warm && *pl == s.parameters && g.ncols() == np => {
                Some((g.clone(), du.clone()))
            }
            _ => None,
        };
        // `fresh`: a reduced Jacobian of this sample was computed; `exact`: `g` is the
        // reduced Jacobian at the current `p` (not a previous sample's, not an earlier point's).
        let mut fresh = reuse.is_none();
        let mut exact = fresh;
        let mut g = match reuse {
            Some((g, du)) => {
                self.du = du;
                g
            }
            None => self.reduced_jacobian(&loads, &act)?,
        };
        // Observability before iterating: without a prior an unobserved direction is an error.
        if self.settings.force_prior_sigma.is_none() {
            let dirs = self.unobservable_directions(&g);
            if !dirs.is_empty() {
                return Err(self.unobservable_error(&dirs));
            }
        }
        let mut stop: Option<String> = None;
        let mut converged = false;
        let mut optimality = f64::NAN;
        let mut stale_ok = allow_stale;
        let mut z_backup = vec![0.0; self.ws.z.len()];
        let time_limit = |s: &Self| format!("time limit max_time_s = {} s reached", s.settings.max_time_s);
        // A cost that is not finite (a reading like 1e300 m) cannot be minimised, a
        // gross misfit is not worth chasing: no iteration, status misfit, not converged.
        // Checked again at every exact Jacobian: a linearisation far from the data may
        // promise a good fit the next iterate does not deliver.
        let gross_misfit =
            |s: &Self, g: &DMatrix<f64>, r: &[f64]| linearised_min_chi2(g, r) > s.settings.gross_misfit_chi2;
        let mut gross = cost.is_finite() && gross_misfit(self, &g, &r);
        while cost.is_finite() && !gross {
            if self.remaining_s() <= 0.0 {
                stop = Some(time_limit(self));
                break;
            }
            if iterations >= self.settings.max_iterations {
                stop = Some(format!(
                    "no verified minimum within max_iterations = {} outer iterations",
                    self.settings.max_iterations
                ));
                break;
            }
            iterations += 1;
            let exact_at_start = exact;
            let cost_before = cost;
            let gt = g.transpose();
            let jtj = &gt * &g;
            let grad = &gt * DVector::from_column_slice(&r);
            let scale = (0..np).map(|i| jtj[(i, i)]).fold(0.0, f64::max).max(1e-300);
            let mut accepted = false;
            let mut claimed = false;
            let (mut trials, mut qp_failures, mut forward_failures) = (0, 0, 0);
            for _ in 0..30 {
                // On a stale Jacobian two failed trials are enough: verify on a fresh one.
                if self.remaining_s() <= 0.0 || (!exact_at_start && trials >= 2) {
                    break;
                }
                trials += 1;
                let mut a = jtj.clone();
                for i in 0..np {
                    a[(i, i)] += mu * (jtj[(i, i)] + 1e-12 * scale);
                }
                let dp = if self.constrained() {
                    let u_now = self.ws.u().to_vec();
                    match self.constrained_step(&a, &grad, &p, &u_now) {
                        Some(dp) => dp,
                        None => {
                            qp_failures += 1;
                            mu *= 10.0;
                            continue;
                        }
                    }
                } else {
                    let Some(chol) = a.cholesky() else {
                        mu *= 10.0;
                        continue;
                    };
                    chol.solve(&(-&grad))
                };
                let p_trial: Vec<f64> = p.iter().zip(dp.iter()).map(|(a, b)| a + b).collect();
                z_backup.copy_from_slice(&self.ws.z);
                let trial = self.forward_solve(&p_trial, actuator_lengths, true, true, &mut loads, &mut act);
                let ok = match trial {
                    Ok(rep) => {
                        let mut rt = Vec::new();
                        let ct = self.residuals(&p_trial, sensor_lengths, &mut rt);
                        // Strictly lower: a step below the forward solves' resolution
                        // leaves the cost unchanged and must not count as progress.
                        if ct.is_finite() && ct < cost {
                            let pn = p.iter().map(|v| v * v).sum::<f64>().sqrt();
                            let step = dp.norm();
                            claimed = step <= self.settings.step_tolerance * (1.0 + pn) || (cost - ct) <= 1e-12 * cost;
                            p = p_trial;
                            r = rt;
                            cost = ct;
                            report = rep;
                            true
                        } else {
                            false
                        }
                    }
                    Err(_) => {
                        forward_failures += 1;
                        false
                    }
                };
                if ok {
                    mu = (mu * 0.2).max(1e-12);
                    accepted = true;
                    break;
                }
                self.ws.z.copy_from_slice(&z_backup);
                mu *= 10.0;
            }
            if accepted {
                exact = false;
            } else {
                // Back to the state at `p` (the workspace and the load vectors).
                self.ws.z.copy_from_slice(&z_backup);
                if self.remaining_s() <= 0.0 {
                    stop = Some(time_limit(self));
                    break;
                }
                if exact_at_start && trials > 0 && self.constrained() && qp_failures == trials {
                    stop = Some("no feasible step under the bounds (every subproblem failed)".into());
                    break;
                }
                if exact_at_start && trials > 0 && forward_failures == trials {
                    stop = Some("no trial step's forward solve converged".into());
                    break;
                }
                match self.forward_solve(&p, actuator_lengths, true, false, &mut loads, &mut act) {
                    Ok(rep) => report = rep,
                    Err(e) => {
                        stop = Some(format!("forward solve at the current iterate failed: {e}"));
                        break;
                    }
                }
                // No step lowers the cost: a stationary point to working precision if
                // `g` is exact here, to be verified otherwise.
                claimed = true;
            }
            if self.settings.force_model == ForceModel::Orthogonal {
                // Keep each force in the plane normal to the current tangent.
                let forces: Vec<Vector3<f64>> = (0..self.points.len()).map(|k| self.force(&p, k)).collect();
                self.update_bases();
                for (k, f) in forces.iter().enumerate() {
                    p[2 * k] = f.dot(&self.bases[k][0]);
                    p[2 * k + 1] = f.dot(&self.bases[k][1]);
                }
                report = self.forward_solve(&p, actuator_lengths, true, false, &mut loads, &mut act)?;
                cost = self.residuals(&p, sensor_lengths, &mut r);
                exact = false;
            }
            if claimed {
                // Verify on the exact reduced Jacobian at this point.
                if !exact {
                    g = self.reduced_jacobian(&loads, &act)?;
                    exact = true;
                    fresh = true;
                }
                optimality = self.optimality(&g, &r, &p);
                if optimality <= self.settings.gradient_tolerance || (!accepted && exact_at_start) {
                    converged = true;
                    break;
                }
                // A false stop (e.g. chord steps on a stale Jacobian): go on with exact
                // ones, undamped again (the failed trials have driven the damping up).
                stale_ok = false;
                mu = 1e-9;
                continue;
            }
            if stale_ok && !fresh && cost <= 0.1 * cost_before {
                continue;
            }
            g = self.reduced_jacobian(&loads, &act)?;
            fresh = true;
            exact = true;
            gross = gross_misfit(self, &g, &r);
        }
        if converged && self.settings.force_prior_sigma.is_none() {
            let dirs = self.unobservable_directions(&g);
            if !dirs.is_empty() {
                return Err(self.unobservable_error(&dirs));
            }
        }
        let mut est = self.pack(&p, &g, sensor_lengths, cost, converged, iterations, report)?;
        est.jacobian_fresh = exact;
        est.optimality = optimality;
        est.start = kind;
        est.status = self.classify(&est);
        if converged && exact && stop.is_none() && !self.last_stability.0 {
            stop = Some(format!(
                "the estimated shape is an unstable equilibrium (smallest projected stiffness eigenvalue {:.3e}): \
                 not a state the arm can hold",
                self.last_stability.1
            ));
        }
        Ok(Run { est, stop, g, p, du: self.du.clone() })
    }

    /// The optimality measure `|G d|` of [`EstimatorSettings::gradient_tolerance`]
    /// (infinite when the Gauss-Newton step cannot be formed).
    fn optimality(&self, g: &DMatrix<f64>, r: &[f64], p: &[f64]) -> f64 {
        let np = p.len();
        let gt = g.transpose();
        let mut a = &gt * g;
        let grad = &gt * DVector::from_column_slice(r);
        let scale = (0..np).map(|i| a[(i, i)]).fold(0.0, f64::max).max(1e-300);
        for i in 0..np {
            a[(i, i)] += 1e-12 * scale;
        }
        let d = if self.constrained() {
            self.constrained_step(&a, &grad, p, self.ws.u())
        } else {
            a.cholesky().map(|c| c.solve(&(-&grad)))
        };
        match d {
            Some(d) => (g * d).norm(),
            None => f64::INFINITY,
        }
    }

    /// Force directions (unit, over all points, global) whose data information is at
    /// most `observability_threshold` times the largest (see its doc).
    fn unobservable_directions(&self, g: &DMatrix<f64>) -> Vec<Vec<Vector3<f64>>> {
        let k = self.points.len();
        let nf = self.n_force_params();
        let np = g.ncols();
        let n_prior = if self.settings.force_prior_sigma.is_some() { 3 * k } else { 0 };
        let g_data = g.rows(0, g.nrows() - n_prior);
        let info = g_data.transpose() * g_data;
        let mut iff: DMatrix<f64> = info.view((0, 0), (nf, nf)).into_owned();
        if np > nf {
            // Eliminate the actuator length errors (their rows make that block definite).
            let idd = info.view((nf, nf), (np - nf, np - nf)).into_owned();
            let idf = info.view((nf, 0), (np - nf, nf)).into_owned();
            if let Some(c) = idd.cholesky() {
                iff -= idf.transpose() * c.solve(&idf);
            }
        }
        if iff.iter().any(|v| !v.is_finite()) {
            return Vec::new();
        }
        let eig = SymmetricEigen::new(iff);
        let lmax = eig.eigenvalues.iter().fold(0.0f64, |a, &b| a.max(b));
        let d = self.settings.force_model.dims();
        let mut dirs = Vec::new();
        for (i, &l) in eig.eigenvalues.iter().enumerate() {
            if lmax > 0.0 && l > self.settings.observability_threshold * lmax {
                continue;
            }
            let v = eig.eigenvectors.column(i);
            let mut dir: Vec<Vector3<f64>> = (0..k)
                .map(|kk| {
                    self.force_basis(kk).iter().enumerate().fold(Vector3::zeros(), |a, (c, e)| a + e * v[d * kk + c])
                })
                .collect();
            let n = dir.iter().map(|x| x.norm_squared()).sum::<f64>().sqrt();
            if n > 0.0 {
                dir.iter_mut().for_each(|x| *x /= n);
            }
            dirs.push(dir);
        }
        dirs
    }

    /// The error for unobservable force directions (no prior), naming them.
    fn unobservable_error(&self, dirs: &[Vec<Vector3<f64>>]) -> Error {
        let used = self.mask.iter().filter(|b| **b).count();
        let text: Vec<String> = dirs
            .iter()
            .map(|dir| {
                let parts: Vec<String> = dir
                    .iter()
                    .enumerate()
                    .filter(|(_, f)| f.norm() > 1e-6)
                    .map(|(kk, f)| {
                        let u = f / f.norm();
                        format!(
                            "point {kk} ({} m) along [{:.3}, {:.3}, {:.3}] (global)",
                            self.settings.force_points[kk], u[0], u[1], u[2]
                        )
                    })
                    .collect();
                parts.join(" with ")
            })
            .collect();
        let masked = used < self.mask.len();
        Error::arg(
            if masked { "sensor_mask" } else { "force_points" },
            format!(
                "force directions are not observable from the {used} used sensor(s) ({} of {}; \
                 information at most observability_threshold = {:e} times the best observed): {}; \
                 set force_prior_sigma, use more sensors or fewer force points",
                dirs.len(),
                self.n_force_params(),
                self.settings.observability_threshold,
                text.join("; ")
            ),
        )
    }

    /// The status of a run (before `NotConverged`, which the caller sets).
    fn classify(&self, e: &Estimate) -> EstimateStatus {
        // Not converged without a stop reason: a cost that is not finite or a gross misfit.
        if !e.converged || !e.cost.is_finite() || e.p_value < self.settings.misfit_p_value {
            return EstimateStatus::Misfit;
        }
        if !e.unobservable_directions.is_empty() {
            return EstimateStatus::Unobservable;
        }
        if let Some(fmax) = self.settings.max_force {
            if e.forces.iter().any(|f| f.norm() >= fmax * (1.0 - 1e-6)) {
                return EstimateStatus::BoundActive;
            }
        }
        if let Some((lo, hi)) = self.settings.actuator_force_limits {
            let tol = 1e-4 * lo.abs().max(hi.abs());
            if e.u.iter().any(|&u| u <= lo + tol || u >= hi - tol) {
                return EstimateStatus::BoundActive;
            }
        }
        EstimateStatus::Ok
    }

    #[allow(clippy::too_many_arguments)]
    fn pack(
        &mut self,
        p: &[f64],
        g: &DMatrix<f64>,
        ys: &[f64],
        cost: f64,
        converged: bool,
        iterations: usize,
        report: SolveReport,
    ) -> Result<Estimate> {
        let model = &self.model;
        let k = self.points.len();
        let nf = self.n_force_params();
        let d = self.settings.force_model.dims();
        let info = g.transpose() * g;
        let cov_p = info.clone().try_inverse().filter(|c| c.iter().all(|v| v.is_finite()));
        let Some(cov_p) = cov_p else {
            return Err(Error::arg(
                "sensor_lengths",
                "the force directions are not observable from these measurements (singular normal matrix): set force_prior_sigma or use more sensors",
            ));
        };
        // Map parameter covariance to global force covariance: F = T p_f.
        let mut t = DMatrix::zeros(3 * k, nf);
        for kk in 0..k {
            for (c, e) in self.force_basis(kk).iter().enumerate() {
                for i in 0..3 {
                    t[(3 * kk + i, d * kk + c)] = e[i];
                }
            }
        }
        let cov_f = &t * cov_p.view((0, 0), (nf, nf)) * t.transpose();
        // Information without the prior rows.
        let n_prior = if self.settings.force_prior_sigma.is_some() { 3 * k } else { 0 };
        let g_data = g.rows(0, g.nrows() - n_prior);
        let info_data = g_data.transpose() * g_data;
        let q = self.ws.q().to_vec();
        forward(model, &mut self.chain, &q);
        let mut forces = Vec::with_capacity(k);
        let mut forces_local = Vec::with_capacity(k);
        let mut std_local = Vec::with_capacity(k);
        let mut information_local = Vec::with_capacity(k);
        let mut observability = Vec::with_capacity(k);
        for kk in 0..k {
            let fr = frame_at(model, &self.chain, &q, &self.points[kk]);
            let f = self.force(p, kk);
            forces.push(f);
            forces_local.push(fr.r.transpose() * f);
            let ck: Matrix3<f64> = cov_f.fixed_view::<3, 3>(3 * kk, 3 * kk).into_owned();
            let cl = fr.r.transpose() * ck * fr.r;
            std_local.push(Vector3::new(
                cl[(0, 0)].max(0.0).sqrt(),
                cl[(1, 1)].max(0.0).sqrt(),
                cl[(2, 2)].max(0.0).sqrt(),
            ));
            // Information along each local axis: e^T T^T ... projected; for the free
            // model it is the local-frame diagonal of the data normal matrix block.
            let mut il = Vector3::zeros();
            for ax in 0..3 {
                let e = fr.r.column(ax).into_owned();
                let coeffs: Vec<f64> = self.force_basis(kk).iter().map(|b| b.dot(&e)).collect();
                let mut acc = 0.0;
                for (a, ca) in coeffs.iter().enumerate() {
                    for (b, cb) in coeffs.iter().enumerate() {
                        acc += ca * cb * info_data[(d * kk + a, d * kk + b)];
                    }
                }
                il[ax] = acc;
            }
            information_local.push(il);
            if let Some(sf) = self.settings.force_prior_sigma {
                let v = Vector3::new(cl[(0, 0)], cl[(1, 1)], cl[(2, 2)]);
                observability.push(v.map(|x| 1.0 - x / (sf * sf)));
            }
        }
        let mut sensor_residuals = vec![f64::NAN; model.sensors.len()];
        for (i, s) in model.sensors.iter().enumerate() {
            if self.mask[i] {
                sensor_residuals[i] = length_change(model, &s.path, &q) - ys[i];
            }
        }
        let actuator_length_errors =
            if self.settings.actuator_sigma.is_some() { p[nf..].to_vec() } else { vec![0.0; model.actuators.len()] };
        // Fit statistic: every weighted row against every estimated parameter.
        let chi2 = 2.0 * cost;
        let dof = g.nrows().saturating_sub(g.ncols());
        let p_value = chi_square_sf(chi2, dof);
        let ss = self.settings.sensor_sigma;
        let normalized_residuals: Vec<f64> = sensor_residuals.iter().map(|v| v / ss).collect();
        let mut order: Vec<usize> = (0..model.sensors.len()).filter(|&i| self.mask[i]).collect();
        let key = |i: usize| {
            let v = normalized_residuals[i].abs();
            if v.is_nan() {
                f64::INFINITY
            } else {
                v
            }
        };
        order.sort_by(|&a, &b| key(b).total_cmp(&key(a)));
        order.truncate(3);
        let unobservable_directions =
            if self.settings.force_prior_sigma.is_some() { self.unobservable_directions(g) } else { Vec::new() };
        Ok(Estimate {
            status: EstimateStatus::Ok,
            chi2,
            degrees_of_freedom: dof,
            p_value,
            normalized_residuals,
            worst_sensors: order,
            unobservable_directions,
            optimality: f64::NAN,
            start: StartPoint::ZeroForce,
            elapsed_s: 0.0,
            forces,
            forces_local,
            force_covariance: cov_f,
            force_std_local: std_local,
            information_local,
            observability: self.settings.force_prior_sigma.map(|_| observability),
            q,
            u: self.ws.u().to_vec(),
            actuator_length_errors,
            sensor_residuals,
            cost,
            converged,
            iterations,
            forward_report: report,
            parameters: p.to_vec(),
            jacobian_fresh: true,
        })
    }
}

/// `|r - G x|^2` minimised over `x`: the chi-square left by the linearised best fit.
fn linearised_min_chi2(g: &DMatrix<f64>, r: &[f64]) -> f64 {
    let rv = DVector::from_column_slice(r);
    let x = g.clone().svd(true, true).solve(&rv, 1e-12).unwrap_or_else(|_| DVector::zeros(g.ncols()));
    (rv - g * x).norm_squared()
}

/// `P(X >= chi2)` for `X` chi-square with `dof` degrees of freedom: the regularised
/// upper incomplete gamma function `Q(dof/2, chi2/2)`. NaN for `dof == 0`, 0 for a
/// `chi2` that is not finite.
pub fn chi_square_sf(chi2: f64, dof: usize) -> f64 {
    if dof == 0 {
        return f64::NAN;
    }
    if !chi2.is_finite() {
        return 0.0;
    }
    if chi2 <= 0.0 {
        return 1.0;
    }
    puruspe::gammq(0.5 * dof as f64, 0.5 * chi2)
}

/// A streaming estimator for a control loop: each sample warm-starts from the
/// last good estimate (status ok, unobservable or bound active; a misfit is
/// returned but never warm-starts the next sample); a failed sample reports its
/// error and the next sample starts again from the zero-force solution.
#[derive(Debug)]
pub struct Tracker {
    estimator: Estimator,
    last: Option<Estimate>,
    /// Samples in a row that were allowed chord steps.
    stale_samples: usize,
    /// Samples in a row that may take their steps with the previous sample's final
    /// reduced Jacobian (chord Gauss-Newton) before one that recomputes it at every
    /// step (default 10; 0 = never). Either way a converged estimate is verified on,
    /// and its covariance computed from, the exact Jacobian at its final point.
    pub refresh_every: usize,
}

impl Tracker {
    /// Wraps an estimator.
    pub fn new(estimator: Estimator) -> Self {
        Self { estimator, last: None, stale_samples: 0, refresh_every: 10 }
    }

    /// Estimates one sample. An estimate whose status does not feed a warm start
    /// ([`EstimateStatus::feeds_warm_start`], e.g. a misfit) is returned but the next
    /// sample starts from the last good one; an error makes the next sample start
    /// from the zero-force solution.
    pub fn update(&mut self, actuator_lengths: &[f64], sensor_lengths: &[f64]) -> Result<Estimate> {
        let allow_stale = self.stale_samples < self.refresh_every;
        let start = self.last.take();
        let out = self.estimator.estimate_inner(actuator_lengths, sensor_lengths, start.as_ref(), allow_stale);
        match out {
            Ok(e) => {
                if e.status.feeds_warm_start() {
                    self.stale_samples = if allow_stale { self.stale_samples + 1 } else { 0 };
                    self.last = Some(e.clone());
                } else {
                    self.last = start;
                }
                Ok(e)
            }
            Err(e) => {
                self.last = None;
                Err(e)
            }
        }
    }

    /// The estimator the tracker runs.
    pub fn estimator(&self) -> &Estimator {
        &self.estimator
    }

    /// Forgets the last estimate.
    pub fn reset(&mut self) {
        self.last = None;
        self.stale_samples = 0;
    }
}
