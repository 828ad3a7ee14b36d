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
use crate::kinematics::{forward, frame_at, jacobian_at_into, ChainBuffer, PointLoad};
use crate::lengths::{add_gradient_with, length_change, length_change_with};
use crate::linalg::{DenseCholesky, DenseLeastSquares, DenseLu, DenseSymmetricEigen};
use crate::model::{ChainPoint, Control, Model};
use crate::solver::{evaluate_system, solve_statics, SolveOptions, SolveReport, StaticsInput};
use crate::workspace::Workspace;
use nalgebra::{DMatrix, DVector, DVectorView, Matrix3, Matrix6xX, Vector3};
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
///
/// `clone_from` reuses the storage of the target (no allocation between
/// estimates of one estimator); [`Estimate::default`] is an empty placeholder
/// for [`Estimator::estimate_into`] and [`Tracker::update_into`] (status
/// `NotConverged`, NaN cost: it never passes for a result).
#[derive(Debug, PartialEq)]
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

/// Copies `src` into `dst`, reusing `dst`'s storage when the shapes agree.
fn copy_matrix(dst: &mut DMatrix<f64>, src: &DMatrix<f64>) {
    if dst.shape() == src.shape() {
        dst.copy_from(src);
    } else {
        *dst = src.clone();
    }
}

impl Clone for Estimate {
    fn clone(&self) -> Self {
        let mut e = Self::default();
        e.clone_from(self);
        e
    }

    fn clone_from(&mut self, o: &Self) {
        self.status = o.status;
        self.forces.clone_from(&o.forces);
        self.forces_local.clone_from(&o.forces_local);
        copy_matrix(&mut self.force_covariance, &o.force_covariance);
        self.force_std_local.clone_from(&o.force_std_local);
        self.information_local.clone_from(&o.information_local);
        self.observability.clone_from(&o.observability);
        self.q.clone_from(&o.q);
        self.u.clone_from(&o.u);
        self.actuator_length_errors.clone_from(&o.actuator_length_errors);
        self.sensor_residuals.clone_from(&o.sensor_residuals);
        self.cost = o.cost;
        self.chi2 = o.chi2;
        self.degrees_of_freedom = o.degrees_of_freedom;
        self.p_value = o.p_value;
        self.normalized_residuals.clone_from(&o.normalized_residuals);
        self.worst_sensors.clone_from(&o.worst_sensors);
        self.unobservable_directions.clone_from(&o.unobservable_directions);
        self.optimality = o.optimality;
        self.start = o.start;
        self.elapsed_s = o.elapsed_s;
        self.converged = o.converged;
        self.iterations = o.iterations;
        self.forward_report = o.forward_report;
        self.parameters.clone_from(&o.parameters);
        self.jacobian_fresh = o.jacobian_fresh;
    }
}

impl Default for Estimate {
    fn default() -> Self {
        Self {
            status: EstimateStatus::NotConverged,
            forces: Vec::new(),
            forces_local: Vec::new(),
            force_covariance: DMatrix::zeros(0, 0),
            force_std_local: Vec::new(),
            information_local: Vec::new(),
            observability: None,
            q: Vec::new(),
            u: Vec::new(),
            actuator_length_errors: Vec::new(),
            sensor_residuals: Vec::new(),
            cost: f64::NAN,
            chi2: f64::NAN,
            degrees_of_freedom: 0,
            p_value: f64::NAN,
            normalized_residuals: Vec::new(),
            worst_sensors: Vec::new(),
            unobservable_directions: Vec::new(),
            optimality: f64::NAN,
            start: StartPoint::ZeroForce,
            elapsed_s: 0.0,
            converged: false,
            iterations: 0,
            forward_report: SolveReport {
                iterations: 0,
                residual_norm: f64::NAN,
                continuation_steps: 0,
                elapsed_s: 0.0,
                stable: false,
                min_projected_eigenvalue: f64::NAN,
                max_projected_eigenvalue: f64::NAN,
                stability_inherited: false,
                max_step_turn: f64::NAN,
                stability_checked: false,
            },
            parameters: Vec::new(),
            jacobian_fresh: false,
        }
    }
}

/// A reusable estimator for one model and one set of settings.
///
/// Allocation: all working storage is sized in [`Estimator::new`]; an estimate
/// into a reused [`Estimate`] ([`Estimator::estimate_into`],
/// [`Tracker::update_into`]) without bounds (`max_force`,
/// `actuator_force_limits`: the conic subproblems allocate) allocates nothing
/// once the target has been filled once (tests/no_alloc.rs). Errors, a run that
/// stops without a verified minimum and a list of unobservable directions longer
/// than the last one may allocate; [`Estimator::estimate`] and
/// [`Tracker::update`] allocate only the estimate they return.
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
    /// Reduced Jacobian of the last estimate, `du/dp` there and the parameters
    /// they belong to (valid when `has_last_g`): a warm start from that estimate
    /// reuses them for its first step.
    last_g: DMatrix<f64>,
    last_du: DMatrix<f64>,
    last_p: Vec<f64>,
    has_last_g: bool,
    /// `du/dp` (n_actuators x n_params) at the point of the last reduced Jacobian.
    du: DMatrix<f64>,
    /// Start and wall-time bound of the call in progress.
    clock: Option<(Instant, f64)>,
    /// The last estimate this estimator returned whose status feeds a warm start
    /// (a restart point when a fit is implausible), valid when `has_previous`.
    previous: Estimate,
    has_previous: bool,
    /// The bordered Jacobian (exact tangent) of the forward state of the last
    /// reduced Jacobian, valid when `stability_jac_valid`: the inner forward
    /// solves skip their own stability test, and the estimate is tested once, on
    /// this tangent, only when it is the final one ([`Estimator::final_stability`];
    /// an estimate takes several reduced Jacobians, and the test of a 90-coordinate
    /// projected stiffness costs a third of one).
    stability_jac: DMatrix<f64>,
    stability_jac_valid: bool,
    /// (stable, smallest projected eigenvalue) of `stability_jac`, once tested.
    last_stability: Option<(bool, f64)>,
    /// Working storage (taken out for the duration of a call).
    buffers: Option<Box<Buffers>>,
}

/// One run of the outer iteration from one start, before its status is set.
#[derive(Debug)]
struct Run {
    est: Estimate,
    /// Why it stopped without a verified minimum.
    stop: Option<String>,
    /// The reduced Jacobian of the final iterate (exact or not, see `est.jacobian_fresh`).
    g: DMatrix<f64>,
    /// The final parameters.
    p: Vec<f64>,
    /// `du/dp` belonging to `g`.
    du: DMatrix<f64>,
}

impl Run {
    fn new(rows: usize, np: usize, na: usize) -> Self {
        Self {
            est: Estimate::default(),
            stop: None,
            g: DMatrix::zeros(rows, np),
            p: vec![0.0; np],
            du: DMatrix::zeros(na, np),
        }
    }
}

/// Dense linear algebra of the outer iteration, preallocated.
#[derive(Debug)]
struct Linear {
    /// `G^T G` and the damped normal matrix (np x np).
    jtj: DMatrix<f64>,
    a: DMatrix<f64>,
    /// `G^T W r` and a step (np).
    grad: DVector<f64>,
    dp: Vec<f64>,
    chol: DenseCholesky,
    /// Data normal matrix and its force block with length errors eliminated.
    info: DMatrix<f64>,
    iff: DMatrix<f64>,
    /// Actuator length-error block (np - nf) and its coupling to the forces.
    idd: DMatrix<f64>,
    idf: DMatrix<f64>,
    chol_d: DenseCholesky,
    col: Vec<f64>,
    eig: DenseSymmetricEigen,
    /// Unobservable directions found by the last test (`n_dirs` of them, each k vectors).
    dirs: Vec<Vec<Vector3<f64>>>,
    n_dirs: usize,
    lsq: DenseLeastSquares,
    /// Covariance: LU of the normal matrix, the parameter and force covariances.
    lu: DenseLu,
    cov_p: DMatrix<f64>,
    t: DMatrix<f64>,
    tc: DMatrix<f64>,
}

/// Working storage of an [`Estimator`].
#[derive(Debug)]
struct Buffers {
    lin: Linear,
    /// Weighted residuals at the current and at the trial point.
    r: Vec<f64>,
    rt: Vec<f64>,
    p_trial: Vec<f64>,
    z_backup: Vec<f64>,
    loads: Vec<PointLoad>,
    act: Vec<f64>,
    forces: Vec<Vector3<f64>>,
    q: Vec<f64>,
    rhs: Vec<f64>,
    dq: DMatrix<f64>,
    /// Sensor length gradients as columns (n x n_sensors).
    bs_t: DMatrix<f64>,
    j: Matrix6xX<f64>,
    jtmp: Matrix6xX<f64>,
    /// The best run so far and the run in progress.
    best: Run,
    cand: Run,
}

impl Buffers {
    fn new(e: &Estimator) -> Self {
        let (n, m) = (e.model.n_dof, e.ws.z.len());
        let (na, ns, k) = (e.model.actuators.len(), e.model.sensors.len(), e.points.len());
        let (np, nf) = (e.n_params(), e.n_force_params());
        let rows = e.n_rows();
        let nd = np - nf;
        Self {
            lin: Linear {
                jtj: DMatrix::zeros(np, np),
                a: DMatrix::zeros(np, np),
                grad: DVector::zeros(np),
                dp: vec![0.0; np],
                chol: DenseCholesky::new(np),
                info: DMatrix::zeros(np, np),
                iff: DMatrix::zeros(nf, nf),
                idd: DMatrix::zeros(nd, nd),
                idf: DMatrix::zeros(nd, nf),
                chol_d: DenseCholesky::new(nd),
                col: vec![0.0; nd.max(np)],
                eig: DenseSymmetricEigen::new(nf),
                dirs: vec![Vec::with_capacity(k); nf],
                n_dirs: 0,
                lsq: DenseLeastSquares::new(rows, np),
                lu: DenseLu::new(np),
                cov_p: DMatrix::zeros(np, np),
                t: DMatrix::zeros(3 * k, nf),
                tc: DMatrix::zeros(3 * k, nf),
            },
            r: Vec::with_capacity(rows),
            rt: Vec::with_capacity(rows),
            p_trial: vec![0.0; np],
            z_backup: vec![0.0; m],
            loads: Vec::with_capacity(k),
            act: Vec::with_capacity(na),
            forces: Vec::with_capacity(k),
            q: vec![0.0; n],
            rhs: vec![0.0; m],
            dq: DMatrix::zeros(n, np),
            bs_t: DMatrix::zeros(n, ns),
            j: Matrix6xX::zeros(n),
            jtmp: Matrix6xX::zeros(n),
            best: Run::new(rows, np, na),
            cand: Run::new(rows, np, na),
        }
    }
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
            for (name, set) in [
                ("max_force", settings.max_force.is_some()),
                ("actuator_force_limits", settings.actuator_force_limits.is_some()),
            ] {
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
        let mut est = Self {
            model: em,
            settings,
            points,
            mask,
            ws,
            chain,
            bases,
            last_g: DMatrix::zeros(0, 0),
            last_du: DMatrix::zeros(0, 0),
            last_p: Vec::new(),
            has_last_g: false,
            du: DMatrix::zeros(0, 0),
            clock: None,
            previous: Estimate::default(),
            has_previous: false,
            stability_jac: DMatrix::zeros(0, 0),
            stability_jac_valid: false,
            last_stability: None,
            buffers: None,
        };
        let (rows, np, na) = (est.n_rows(), est.n_params(), est.model.actuators.len());
        est.last_g = DMatrix::zeros(rows, np);
        est.last_du = DMatrix::zeros(na, np);
        est.last_p = vec![0.0; np];
        est.du = DMatrix::zeros(na, np);
        est.stability_jac = DMatrix::zeros(est.ws.jac.nrows(), est.ws.jac.ncols());
        est.buffers = Some(Box::new(Buffers::new(&est)));
        Ok(est)
    }

    /// The settings in use.
    pub fn settings(&self) -> &EstimatorSettings {
        &self.settings
    }

    /// Forgets every earlier estimate (the last good one, its reduced Jacobian and
    /// stability): the next estimate is exactly what a newly built estimator with
    /// the same settings returns, without rebuilding the model and the buffers
    /// (the batch API runs many independent samples on one estimator per worker).
    pub fn forget(&mut self) {
        self.has_last_g = false;
        self.has_previous = false;
        self.stability_jac_valid = false;
        self.last_stability = None;
    }

    /// (stable, smallest projected eigenvalue) of the forward state of the last
    /// reduced Jacobian, tested on its exact tangent at the first call after it;
    /// `(true, NaN)` before any.
    fn final_stability(&mut self) -> (bool, f64) {
        if let Some(s) = self.last_stability {
            return s;
        }
        if !self.stability_jac_valid {
            return (true, f64::NAN);
        }
        let (stable, lo, _) = crate::stability::projected_stiffness(&self.stability_jac, &mut self.ws.stability);
        self.last_stability = Some((stable, lo));
        (stable, lo)
    }

    fn n_force_params(&self) -> usize {
        self.points.len() * self.settings.force_model.dims()
    }

    fn n_params(&self) -> usize {
        self.n_force_params() + if self.settings.actuator_sigma.is_some() { self.model.actuators.len() } else { 0 }
    }

    /// Weighted rows: used sensors, actuator length rows, prior rows.
    fn n_rows(&self) -> usize {
        self.mask.iter().filter(|&&b| b).count()
            + if self.settings.actuator_sigma.is_some() { self.model.actuators.len() } else { 0 }
            + if self.settings.force_prior_sigma.is_some() { 3 * self.points.len() } else { 0 }
    }

    /// Force at point `k` from the parameters (global frame).
    fn force(&self, p: &[f64], k: usize) -> Vector3<f64> {
        match self.settings.force_model {
            ForceModel::Free => Vector3::new(p[3 * k], p[3 * k + 1], p[3 * k + 2]),
            ForceModel::Orthogonal => self.bases[k][0] * p[2 * k] + self.bases[k][1] * p[2 * k + 1],
        }
    }

    /// d(force_k)/d(its parameters): the first `d` of the returned columns.
    fn force_basis(&self, k: usize) -> ([Vector3<f64>; 3], usize) {
        match self.settings.force_model {
            ForceModel::Free => ([Vector3::x(), Vector3::y(), Vector3::z()], 3),
            ForceModel::Orthogonal => ([self.bases[k][0], self.bases[k][1], Vector3::zeros()], 2),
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
        // tangent of its final reduced Jacobian (`final_stability`), not in every trial.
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
        let cache = self.ws.statics.strains_at(q);
        let ss = self.settings.sensor_sigma;
        for (i, s) in self.model.sensors.iter().enumerate() {
            if self.mask[i] {
                r.push((length_change_with(&self.model, &s.path, q, cache) - ys[i]) / ss);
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

    /// Reduced Jacobian G = d(weighted residual)/dp at the current forward state
    /// (the inputs in `w.loads`, `w.act`), into `g`; `du/dp` into `self.du`.
    fn reduced_jacobian(&mut self, w: &mut Buffers, g: &mut DMatrix<f64>) -> Result<()> {
        let model = &self.model;
        let n = model.n_dof;
        let input = StaticsInput { actuation: &w.act, loads: &w.loads, gravity: model.gravity };
        evaluate_system(model, &mut self.ws, &input, true)?;
        self.stability_jac.copy_from(&self.ws.jac);
        self.stability_jac_valid = true;
        self.last_stability = None;
        if !self.ws.lu.factor(&self.ws.jac) {
            return Err(Error::arg("actuator_lengths", "the forward problem is singular at this configuration"));
        }
        self.ws.jacobian_factored = true;
        w.q.copy_from_slice(&self.ws.z[..n]);
        let np = self.n_params();
        self.du.fill(0.0);
        let mut col = 0;
        for k in 0..self.points.len() {
            // The evaluation above left the chain of this state in the workspace.
            let chain = &self.ws.statics.chain;
            let gk = jacobian_at_into(model, chain, &w.q, &self.points[k], &mut w.j, &mut w.jtmp);
            let (basis, d) = self.force_basis(k);
            for e in &basis[..d] {
                // dres/dF = -J_lin^T R^T e (equilibrium rows only); dz = -Jac^-1 dres.
                let fb = gk.r.transpose() * e;
                w.rhs.iter_mut().for_each(|v| *v = 0.0);
                for i in 0..n {
                    w.rhs[i] = w.j[(3, i)] * fb[0] + w.j[(4, i)] * fb[1] + w.j[(5, i)] * fb[2];
                }
                self.ws.lu.solve_in_place(&mut w.rhs);
                w.dq.column_mut(col).copy_from_slice(&w.rhs[..n]);
                for (l, &a) in self.ws.length_idx.iter().enumerate() {
                    self.du[(a, col)] = w.rhs[n + l];
                }
                col += 1;
            }
        }
        if self.settings.actuator_sigma.is_some() {
            // dres/d(delta_a) = -e_{n + a} on the length rows.
            for a in 0..model.actuators.len() {
                w.rhs.iter_mut().for_each(|v| *v = 0.0);
                let l = self.ws.length_idx.iter().position(|&i| i == a).expect("all actuators length-controlled");
                w.rhs[n + l] = 1.0;
                self.ws.lu.solve_in_place(&mut w.rhs);
                w.dq.column_mut(col).copy_from_slice(&w.rhs[..n]);
                for (l, &a) in self.ws.length_idx.iter().enumerate() {
                    self.du[(a, col)] = w.rhs[n + l];
                }
                col += 1;
            }
        }
        // Sensor length gradients (column i = dy_i/dq) of the used sensors.
        let ss = self.settings.sensor_sigma;
        g.fill(0.0);
        let mut row = 0;
        for (i, sensor) in model.sensors.iter().enumerate() {
            if !self.mask[i] {
                continue;
            }
            let bcol = &mut w.bs_t.as_mut_slice()[i * n..(i + 1) * n];
            bcol.iter_mut().for_each(|v| *v = 0.0);
            add_gradient_with(model, &sensor.path, &w.q, self.ws.statics.strains_at(&w.q), 1.0, bcol);
            for c in 0..np {
                let mut acc = 0.0;
                for j in 0..n {
                    acc += w.bs_t[(j, i)] * w.dq[(j, c)];
                }
                g[(row, c)] = acc / ss;
            }
            row += 1;
        }
        let mut r0 = row;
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
                let (basis, nb) = self.force_basis(k);
                for (c, e) in basis[..nb].iter().enumerate() {
                    for i in 0..3 {
                        g[(r0 + 3 * k + i, d * k + c)] = e[i] / sf;
                    }
                }
            }
        }
        Ok(())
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
                let (basis, nb) = self.force_basis(k);
                for i in 0..3 {
                    let mut row = vec![0.0; np];
                    for (c, e) in basis[..nb].iter().enumerate() {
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
        forward(&self.model, &mut self.chain, self.ws.q());
        for (k, pt) in self.points.iter().enumerate() {
            let g = frame_at(&self.model, &self.chain, self.ws.q(), pt);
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
        let mut out = Estimate::default();
        self.estimate_inner(actuator_lengths, sensor_lengths, start, false, &mut out)?;
        Ok(out)
    }

    /// [`Estimator::estimate`] into `out`, reusing its storage: without bounds
    /// this allocates nothing once `out` has held an estimate of this estimator
    /// (see [`Estimator`]). On an error `out` is unspecified (the error carries
    /// what there is to report).
    pub fn estimate_into(
        &mut self,
        actuator_lengths: &[f64],
        sensor_lengths: &[f64],
        start: Option<&Estimate>,
        out: &mut Estimate,
    ) -> Result<()> {
        self.estimate_inner(actuator_lengths, sensor_lengths, start, false, out)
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
        out: &mut Estimate,
    ) -> Result<()> {
        let t0 = Instant::now();
        self.check_measurements(actuator_lengths, sensor_lengths)?;
        if let Some(s) = start {
            if s.parameters.len() != self.n_params() || s.q.len() != self.model.n_dof {
                return Err(Error::arg("start", "estimate from another estimator or model"));
            }
        }
        // The working storage, taken out for the call (rebuilt if a panic lost it).
        let mut w = match self.buffers.take() {
            Some(w) => w,
            None => Box::new(Buffers::new(self)),
        };
        self.clock = Some((t0, self.settings.max_time_s));
        let result = self.estimate_restarts(&mut w, actuator_lengths, sensor_lengths, start, allow_stale);
        self.clock = None;
        let outcome = result.and_then(|()| {
            let best = &mut w.best;
            best.est.elapsed_s = t0.elapsed().as_secs_f64();
            copy_matrix(&mut self.last_g, &best.g);
            copy_matrix(&mut self.last_du, &best.du);
            self.last_p.clone_from(&best.p);
            self.has_last_g = true;
            match best.stop.take() {
                Some(reason) => {
                    best.est.status = EstimateStatus::NotConverged;
                    Err(Error::EstimateNotConverged { reason, estimate: Box::new(best.est.clone()) })
                }
                None => {
                    if best.est.status.feeds_warm_start() {
                        self.previous.clone_from(&best.est);
                        self.has_previous = true;
                    }
                    out.clone_from(&best.est);
                    Ok(())
                }
            }
        });
        self.buffers = Some(w);
        outcome
    }

    /// Runs from the first start into `w.best`; when that ends without a verified
    /// minimum or in an implausible fit, restarts from the zero-force solution and
    /// from the previous good estimate (within the time bound) and keeps the best run.
    fn estimate_restarts(
        &mut self,
        w: &mut Buffers,
        ya: &[f64],
        ys: &[f64],
        start: Option<&Estimate>,
        allow_stale: bool,
    ) -> Result<()> {
        let first = if start.is_some() { StartPoint::Warm } else { StartPoint::ZeroForce };
        let mut best = std::mem::replace(&mut w.best, Run::new(0, 0, 0));
        let result = self.run(w, &mut best, ya, ys, start, first, allow_stale);
        if result.is_ok() && self.needs_restart(&best) {
            self.restart(w, &mut best, ya, ys, start);
        }
        w.best = best;
        result
    }

    /// The restarts of [`Estimator::estimate_restarts`]: from the zero-force
    /// solution (after a warm start) and from the previous good estimate, each
    /// replacing `best` when it is better.
    fn restart(&mut self, w: &mut Buffers, best: &mut Run, ya: &[f64], ys: &[f64], start: Option<&Estimate>) {
        let zero_force = start.is_some();
        let from_previous = self.has_previous && start.map_or(true, |s| s.parameters != self.previous.parameters);
        let mut cand = std::mem::replace(&mut w.cand, Run::new(0, 0, 0));
        let prev = std::mem::take(&mut self.previous);
        for (use_prev, kind) in [(false, StartPoint::ZeroForce), (true, StartPoint::Previous)] {
            if (use_prev && !from_previous) || (!use_prev && !zero_force) {
                continue;
            }
            if self.remaining_s() <= 0.0 {
                break;
            }
            // A restart that fails (its forward solve, the time bound) leaves the best run.
            let s = if use_prev { Some(&prev) } else { None };
            if self.run(w, &mut cand, ya, ys, s, kind, false).is_ok() {
                let better = match (cand.stop.is_none(), best.stop.is_none()) {
                    (true, false) => true,
                    (false, true) => false,
                    _ => cand.est.cost < best.est.cost,
                };
                if better {
                    std::mem::swap(best, &mut cand);
                }
            }
            if !self.needs_restart(best) {
                break;
            }
        }
        self.previous = prev;
        w.cand = cand;
    }

    /// A run ended without a verified minimum (not for lack of time), or its fit is
    /// implausible at a finite cost.
    fn needs_restart(&self, r: &Run) -> bool {
        r.est.cost.is_finite()
            && self.remaining_s() > 0.0
            && (r.stop.is_some() || r.est.status == EstimateStatus::Misfit)
    }

    /// Whether the linearised best fit from the current point leaves `chi2` above
    /// [`EstimatorSettings::gross_misfit_chi2`].
    fn gross_misfit(&self, lsq: &mut DenseLeastSquares, g: &DMatrix<f64>, r: &[f64]) -> bool {
        lsq.min_residual_squared(g, r, 1e-12) > self.settings.gross_misfit_chi2
    }

    /// One run of the outer iteration from one start, into `run`.
    #[allow(clippy::too_many_arguments)]
    fn run(
        &mut self,
        w: &mut Buffers,
        run: &mut Run,
        actuator_lengths: &[f64],
        sensor_lengths: &[f64],
        start: Option<&Estimate>,
        kind: StartPoint,
        allow_stale: bool,
    ) -> Result<()> {
        let np = self.n_params();
        let p = &mut run.p;
        p.iter_mut().for_each(|v| *v = 0.0);
        let warm = match start {
            Some(s) => {
                p.copy_from_slice(&s.parameters);
                self.ws.set_state(&self.model, &s.q, &s.u);
                true
            }
            None => false,
        };
        let mut report = self.forward_solve(p, actuator_lengths, warm, false, &mut w.loads, &mut w.act)?;
        self.update_bases();
        if self.settings.force_model == ForceModel::Orthogonal && warm {
            if let Some(s) = start {
                for k in 0..self.points.len() {
                    p[2 * k] = s.forces[k].dot(&self.bases[k][0]);
                    p[2 * k + 1] = s.forces[k].dot(&self.bases[k][1]);
                }
                report = self.forward_solve(p, actuator_lengths, true, false, &mut w.loads, &mut w.act)?;
            }
        }
        let mut cost = self.residuals(p, sensor_lengths, &mut w.r);
        let mut mu = 1e-9;
        let mut iterations = 0;
        let reuse = matches!(start, Some(s) if warm && self.has_last_g && self.last_p == s.parameters);
        // `fresh`: a reduced Jacobian of this sample was computed; `exact`: `g` is the
        // reduced Jacobian at the current `p` (not a previous sample's, not an earlier point's).
        let mut fresh = !reuse;
        let mut exact = fresh;
        if reuse {
            run.g.copy_from(&self.last_g);
            self.du.copy_from(&self.last_du);
        } else {
            self.reduced_jacobian(w, &mut run.g)?;
        }
        // Observability before iterating: without a prior an unobserved direction is an error.
        if self.settings.force_prior_sigma.is_none() && self.unobservable_directions(&mut w.lin, &run.g) > 0 {
            return Err(self.unobservable_error(&w.lin));
        }
        let mut stop: Option<String> = None;
        let mut converged = false;
        let mut optimality = f64::NAN;
        let mut stale_ok = allow_stale;
        let time_limit = |s: &Self| format!("time limit max_time_s = {} s reached", s.settings.max_time_s);
        // A cost that is not finite (a reading like 1e300 m) cannot be minimised, a
        // gross misfit is not worth chasing: no iteration, status misfit, not converged.
        // Checked again at every exact Jacobian: a linearisation far from the data may
        // promise a good fit the next iterate does not deliver.
        let mut gross = cost.is_finite() && self.gross_misfit(&mut w.lin.lsq, &run.g, &w.r);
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
            // At a point already verified optimal on the exact `G` (the criterion of
            // convergence), a step that fails twice is below the forward solves'
            // resolution: more damping (up to 30 forward solves) would only confirm it.
            // On a stale `G` whose Gauss-Newton step from here is already below the
            // step tolerance (a step that would be taken and then claimed as the
            // stop), the point is verified on the exact `G` without that step's
            // forward solve.
            // (With bounds on a stale `G` neither test applies, and the measure would
            // cost a conic program: it is not computed.)
            let opt_start = if exact_at_start || !self.constrained() {
                self.optimality(&mut w.lin, &run.g, &w.r, &run.p)
            } else {
                f64::INFINITY
            };
            let verified = exact_at_start && opt_start <= self.settings.gradient_tolerance;
            let early = !exact_at_start && !self.constrained() && opt_start.is_finite() && {
                let pn = run.p.iter().map(|v| v * v).sum::<f64>().sqrt();
                let step = w.lin.dp.iter().map(|v| v * v).sum::<f64>().sqrt();
                step <= self.settings.step_tolerance * (1.0 + pn)
            };
            let lin = &mut w.lin;
            run.g.tr_mul_to(&run.g, &mut lin.jtj);
            lin.grad.gemv_tr(1.0, &run.g, &DVectorView::from_slice(&w.r, w.r.len()), 0.0);
            let scale = (0..np).map(|i| lin.jtj[(i, i)]).fold(0.0, f64::max).max(1e-300);
            let mut accepted = false;
            let mut claimed = false;
            let (mut trials, mut qp_failures, mut forward_failures) = (0, 0, 0);
            for _ in 0..30 {
                // On a stale Jacobian two failed trials are enough: verify on a fresh one.
                if early || self.remaining_s() <= 0.0 || ((!exact_at_start || verified) && trials >= 2) {
                    break;
                }
                trials += 1;
                let lin = &mut w.lin;
                lin.a.copy_from(&lin.jtj);
                for i in 0..np {
                    lin.a[(i, i)] += mu * (lin.jtj[(i, i)] + 1e-12 * scale);
                }
                if self.constrained() {
                    let u_now = self.ws.u().to_vec();
                    match self.constrained_step(&lin.a, &lin.grad, &run.p, &u_now) {
                        Some(dp) => lin.dp.copy_from_slice(dp.as_slice()),
                        None => {
                            qp_failures += 1;
                            mu *= 10.0;
                            continue;
                        }
                    }
                } else {
                    if !lin.chol.factor(lin.a.as_view()) {
                        mu *= 10.0;
                        continue;
                    }
                    for (d, g) in lin.dp.iter_mut().zip(lin.grad.iter()) {
                        *d = -g;
                    }
                    lin.chol.solve_in_place(&mut lin.dp);
                }
                for ((t, a), b) in w.p_trial.iter_mut().zip(&run.p).zip(&w.lin.dp) {
                    *t = a + b;
                }
                w.z_backup.copy_from_slice(&self.ws.z);
                let trial = self.forward_solve(&w.p_trial, actuator_lengths, true, true, &mut w.loads, &mut w.act);
                let ok = match trial {
                    Ok(rep) => {
                        let ct = self.residuals(&w.p_trial, sensor_lengths, &mut w.rt);
                        // Strictly lower: a step below the forward solves' resolution
                        // leaves the cost unchanged and must not count as progress.
                        if ct.is_finite() && ct < cost {
                            let pn = run.p.iter().map(|v| v * v).sum::<f64>().sqrt();
                            let step = w.lin.dp.iter().map(|v| v * v).sum::<f64>().sqrt();
                            claimed = step <= self.settings.step_tolerance * (1.0 + pn) || (cost - ct) <= 1e-12 * cost;
                            run.p.copy_from_slice(&w.p_trial);
                            std::mem::swap(&mut w.r, &mut w.rt);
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
                self.ws.z.copy_from_slice(&w.z_backup);
                mu *= 10.0;
            }
            if early {
                // The state is the one at `p` (no trial moved it): verify below.
                claimed = true;
            } else if accepted {
                exact = false;
            } else {
                // Back to the state at `p` (the workspace and the load vectors).
                self.ws.z.copy_from_slice(&w.z_backup);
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
                match self.forward_solve(&run.p, actuator_lengths, true, false, &mut w.loads, &mut w.act) {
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
                w.forces.clear();
                for k in 0..self.points.len() {
                    w.forces.push(self.force(&run.p, k));
                }
                self.update_bases();
                for (k, f) in w.forces.iter().enumerate() {
                    run.p[2 * k] = f.dot(&self.bases[k][0]);
                    run.p[2 * k + 1] = f.dot(&self.bases[k][1]);
                }
                report = self.forward_solve(&run.p, actuator_lengths, true, false, &mut w.loads, &mut w.act)?;
                cost = self.residuals(&run.p, sensor_lengths, &mut w.r);
                exact = false;
            }
            if claimed {
                // Verify on the exact reduced Jacobian at this point.
                if !exact {
                    self.reduced_jacobian(w, &mut run.g)?;
                    exact = true;
                    fresh = true;
                }
                optimality = self.optimality(&mut w.lin, &run.g, &w.r, &run.p);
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
            self.reduced_jacobian(w, &mut run.g)?;
            fresh = true;
            exact = true;
            gross = self.gross_misfit(&mut w.lin.lsq, &run.g, &w.r);
        }
        if converged
            && self.settings.force_prior_sigma.is_none()
            && self.unobservable_directions(&mut w.lin, &run.g) > 0
        {
            return Err(self.unobservable_error(&w.lin));
        }
        self.pack(w, &run.p, &run.g, sensor_lengths, cost, converged, iterations, report, &mut run.est)?;
        let est = &mut run.est;
        est.jacobian_fresh = exact;
        est.optimality = optimality;
        est.start = kind;
        est.status = self.classify(est);
        if converged && exact && stop.is_none() {
            let (stable, lo) = self.final_stability();
            if !stable {
                stop = Some(format!(
                    "the estimated shape is an unstable equilibrium (smallest projected stiffness eigenvalue {lo:.3e}): \
                     not a state the arm can hold"
                ));
            }
        }
        run.stop = stop;
        run.du.copy_from(&self.du);
        Ok(())
    }

    /// The optimality measure `|G d|` of [`EstimatorSettings::gradient_tolerance`]
    /// (infinite when the Gauss-Newton step cannot be formed).
    fn optimality(&self, lin: &mut Linear, g: &DMatrix<f64>, r: &[f64], p: &[f64]) -> f64 {
        let np = p.len();
        g.tr_mul_to(g, &mut lin.a);
        lin.grad.gemv_tr(1.0, g, &DVectorView::from_slice(r, r.len()), 0.0);
        let scale = (0..np).map(|i| lin.a[(i, i)]).fold(0.0, f64::max).max(1e-300);
        for i in 0..np {
            lin.a[(i, i)] += 1e-12 * scale;
        }
        if self.constrained() {
            return match self.constrained_step(&lin.a, &lin.grad, p, self.ws.u()) {
                Some(d) => (g * d).norm(),
                None => f64::INFINITY,
            };
        }
        if !lin.chol.factor(lin.a.as_view()) {
            return f64::INFINITY;
        }
        for (d, gr) in lin.dp.iter_mut().zip(lin.grad.iter()) {
            *d = -gr;
        }
        lin.chol.solve_in_place(&mut lin.dp);
        let mut gd2 = 0.0;
        for i in 0..g.nrows() {
            let v: f64 = (0..np).map(|c| g[(i, c)] * lin.dp[c]).sum();
            gd2 += v * v;
        }
        gd2.sqrt()
    }

    /// Force directions (unit, over all points, global) whose data information is at
    /// most `observability_threshold` times the largest (see its doc), into
    /// `lin.dirs[..n]`; returns `n`.
    fn unobservable_directions(&self, lin: &mut Linear, g: &DMatrix<f64>) -> usize {
        lin.n_dirs = 0;
        let k = self.points.len();
        let nf = self.n_force_params();
        let np = g.ncols();
        let n_prior = if self.settings.force_prior_sigma.is_some() { 3 * k } else { 0 };
        let g_data = g.rows(0, g.nrows() - n_prior);
        g_data.tr_mul_to(&g_data, &mut lin.info);
        lin.iff.copy_from(&lin.info.view((0, 0), (nf, nf)));
        if np > nf {
            // Eliminate the actuator length errors (their rows make that block definite).
            let nd = np - nf;
            lin.idd.copy_from(&lin.info.view((nf, nf), (nd, nd)));
            lin.idf.copy_from(&lin.info.view((nf, 0), (nd, nf)));
            if lin.chol_d.factor(lin.idd.as_view()) {
                // iff -= idf^T idd^-1 idf, column by column.
                for c in 0..nf {
                    let x = &mut lin.col[..nd];
                    x.copy_from_slice(lin.idf.column(c).as_slice());
                    lin.chol_d.solve_in_place(x);
                    for r in 0..nf {
                        let v: f64 = (0..nd).map(|i| lin.idf[(i, r)] * x[i]).sum();
                        lin.iff[(r, c)] -= v;
                    }
                }
            }
        }
        if lin.iff.iter().any(|v| !v.is_finite()) || !lin.eig.compute(lin.iff.as_view()) {
            return 0;
        }
        let lmax = (0..nf).map(|i| lin.eig.eigenvalue(i)).fold(0.0f64, f64::max);
        let d = self.settings.force_model.dims();
        for i in 0..nf {
            let l = lin.eig.eigenvalue(i);
            if lmax > 0.0 && l > self.settings.observability_threshold * lmax {
                continue;
            }
            if lin.n_dirs == lin.dirs.len() {
                lin.dirs.push(Vec::with_capacity(k));
            }
            let dir = &mut lin.dirs[lin.n_dirs];
            dir.clear();
            for kk in 0..k {
                let (basis, nb) = self.force_basis(kk);
                let v = basis[..nb]
                    .iter()
                    .enumerate()
                    .fold(Vector3::zeros(), |a, (c, e)| a + e * lin.eig.eigenvector(i, d * kk + c));
                dir.push(v);
            }
            let n = dir.iter().map(|x| x.norm_squared()).sum::<f64>().sqrt();
            if n > 0.0 {
                dir.iter_mut().for_each(|x| *x /= n);
            }
            lin.n_dirs += 1;
        }
        lin.n_dirs
    }

    /// The error for the unobservable force directions in `lin.dirs` (no prior), naming them.
    fn unobservable_error(&self, lin: &Linear) -> Error {
        let dirs = &lin.dirs[..lin.n_dirs];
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

    /// Fills `e` (all but status, optimality, start, elapsed time and
    /// `jacobian_fresh`) from the run's final state, reusing its storage.
    #[allow(clippy::too_many_arguments)]
    fn pack(
        &mut self,
        w: &mut Buffers,
        p: &[f64],
        g: &DMatrix<f64>,
        ys: &[f64],
        cost: f64,
        converged: bool,
        iterations: usize,
        report: SolveReport,
        e: &mut Estimate,
    ) -> Result<()> {
        let k = self.points.len();
        let nf = self.n_force_params();
        let np = g.ncols();
        let d = self.settings.force_model.dims();
        let lin = &mut w.lin;
        // Parameter covariance: the inverse of the normal matrix, by LU (the solve
        // of a singular matrix gives entries that are not finite).
        g.tr_mul_to(g, &mut lin.info);
        lin.lu.factor(&lin.info);
        for c in 0..np {
            let x = &mut lin.col[..np];
            x.iter_mut().enumerate().for_each(|(i, v)| *v = if i == c { 1.0 } else { 0.0 });
            lin.lu.solve_in_place(x);
            lin.cov_p.column_mut(c).copy_from_slice(x);
        }
        if lin.cov_p.iter().any(|v| !v.is_finite()) {
            return Err(Error::arg(
                "sensor_lengths",
                "the force directions are not observable from these measurements (singular normal matrix): set force_prior_sigma or use more sensors",
            ));
        }
        // Map parameter covariance to global force covariance: F = T p_f.
        lin.t.fill(0.0);
        for kk in 0..k {
            let (basis, nb) = self.force_basis(kk);
            for (c, b) in basis[..nb].iter().enumerate() {
                for i in 0..3 {
                    lin.t[(3 * kk + i, d * kk + c)] = b[i];
                }
            }
        }
        // tc = T cov_p[:nf, :nf], cov_f = tc T^T.
        for r in 0..3 * k {
            for c in 0..nf {
                lin.tc[(r, c)] = (0..nf).map(|j| lin.t[(r, j)] * lin.cov_p[(j, c)]).sum();
            }
        }
        if e.force_covariance.shape() != (3 * k, 3 * k) {
            e.force_covariance = DMatrix::zeros(3 * k, 3 * k);
        }
        for c in 0..3 * k {
            for r in 0..3 * k {
                e.force_covariance[(r, c)] = (0..nf).map(|j| lin.tc[(r, j)] * lin.t[(c, j)]).sum();
            }
        }
        // Information without the prior rows.
        let n_prior = if self.settings.force_prior_sigma.is_some() { 3 * k } else { 0 };
        let g_data = g.rows(0, g.nrows() - n_prior);
        g_data.tr_mul_to(&g_data, &mut lin.info);
        let model = &self.model;
        e.q.clear();
        e.q.extend_from_slice(self.ws.q());
        forward(model, &mut self.chain, &e.q);
        e.forces.clear();
        e.forces_local.clear();
        e.force_std_local.clear();
        e.information_local.clear();
        match self.settings.force_prior_sigma {
            Some(_) => e.observability.get_or_insert_with(Vec::new).clear(),
            None => e.observability = None,
        }
        for kk in 0..k {
            let fr = frame_at(model, &self.chain, &e.q, &self.points[kk]);
            let f = self.force(p, kk);
            e.forces.push(f);
            e.forces_local.push(fr.r.transpose() * f);
            let ck: Matrix3<f64> = e.force_covariance.fixed_view::<3, 3>(3 * kk, 3 * kk).into_owned();
            let cl = fr.r.transpose() * ck * fr.r;
            e.force_std_local.push(Vector3::new(
                cl[(0, 0)].max(0.0).sqrt(),
                cl[(1, 1)].max(0.0).sqrt(),
                cl[(2, 2)].max(0.0).sqrt(),
            ));
            // Information along each local axis: e^T T^T ... projected; for the free
            // model it is the local-frame diagonal of the data normal matrix block.
            let (basis, nb) = self.force_basis(kk);
            let mut il = Vector3::zeros();
            for ax in 0..3 {
                let axis = fr.r.column(ax).into_owned();
                let mut coeffs = [0.0; 3];
                for (c, b) in basis[..nb].iter().enumerate() {
                    coeffs[c] = b.dot(&axis);
                }
                let mut acc = 0.0;
                for (a, ca) in coeffs[..nb].iter().enumerate() {
                    for (b, cb) in coeffs[..nb].iter().enumerate() {
                        acc += ca * cb * lin.info[(d * kk + a, d * kk + b)];
                    }
                }
                il[ax] = acc;
            }
            e.information_local.push(il);
            if let (Some(sf), Some(o)) = (self.settings.force_prior_sigma, e.observability.as_mut()) {
                let v = Vector3::new(cl[(0, 0)], cl[(1, 1)], cl[(2, 2)]);
                o.push(v.map(|x| 1.0 - x / (sf * sf)));
            }
        }
        let ns = model.sensors.len();
        e.sensor_residuals.clear();
        e.sensor_residuals.resize(ns, f64::NAN);
        for (i, s) in model.sensors.iter().enumerate() {
            if self.mask[i] {
                e.sensor_residuals[i] = length_change(model, &s.path, &e.q) - ys[i];
            }
        }
        e.actuator_length_errors.clear();
        if self.settings.actuator_sigma.is_some() {
            e.actuator_length_errors.extend_from_slice(&p[nf..]);
        } else {
            e.actuator_length_errors.resize(model.actuators.len(), 0.0);
        }
        // Fit statistic: every weighted row against every estimated parameter.
        e.chi2 = 2.0 * cost;
        e.degrees_of_freedom = g.nrows().saturating_sub(g.ncols());
        e.p_value = chi_square_sf(e.chi2, e.degrees_of_freedom);
        let ss = self.settings.sensor_sigma;
        e.normalized_residuals.clear();
        e.normalized_residuals.extend(e.sensor_residuals.iter().map(|v| v / ss));
        // The three used sensors with the largest |normalised residual| (NaN first),
        // ties in sensor order: a stable sort's first three, without its buffer.
        let key = |v: f64| if v.is_nan() { f64::INFINITY } else { v.abs() };
        e.worst_sensors.clear();
        for i in (0..ns).filter(|&i| self.mask[i]) {
            let ki = key(e.normalized_residuals[i]);
            let at = e
                .worst_sensors
                .iter()
                .position(|&j| key(e.normalized_residuals[j]).total_cmp(&ki) == std::cmp::Ordering::Less)
                .unwrap_or(e.worst_sensors.len());
            if at < 3 {
                if e.worst_sensors.len() == 3 {
                    e.worst_sensors.pop();
                }
                e.worst_sensors.insert(at, i);
            }
        }
        if self.settings.force_prior_sigma.is_some() {
            let n = self.unobservable_directions(&mut w.lin, g);
            let out = &mut e.unobservable_directions;
            out.truncate(n);
            for (i, dir) in w.lin.dirs[..n].iter().enumerate() {
                if i < out.len() {
                    out[i].clone_from(dir);
                } else {
                    out.push(dir.clone());
                }
            }
        } else {
            e.unobservable_directions.clear();
        }
        e.status = EstimateStatus::Ok;
        e.optimality = f64::NAN;
        e.start = StartPoint::ZeroForce;
        e.elapsed_s = 0.0;
        e.u.clear();
        e.u.extend_from_slice(self.ws.u());
        e.cost = cost;
        e.converged = converged;
        e.iterations = iterations;
        e.forward_report = report;
        e.parameters.clear();
        e.parameters.extend_from_slice(p);
        e.jacobian_fresh = true;
        Ok(())
    }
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
/// [`Tracker::update_into`] allocates nothing per sample (see [`Estimator`]).
#[derive(Debug)]
pub struct Tracker {
    estimator: Estimator,
    /// The last good estimate (valid when `has_last`).
    last: Estimate,
    has_last: bool,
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
        Self { estimator, last: Estimate::default(), has_last: false, stale_samples: 0, refresh_every: 10 }
    }

    /// Estimates one sample. An estimate whose status does not feed a warm start
    /// ([`EstimateStatus::feeds_warm_start`], e.g. a misfit) is returned but the next
    /// sample starts from the last good one; an error makes the next sample start
    /// from the zero-force solution.
    pub fn update(&mut self, actuator_lengths: &[f64], sensor_lengths: &[f64]) -> Result<Estimate> {
        let mut out = Estimate::default();
        self.update_into(actuator_lengths, sensor_lengths, &mut out)?;
        Ok(out)
    }

    /// [`Tracker::update`] into `out`, reusing its storage: a control loop that
    /// keeps one `Estimate` allocates nothing per sample (without bounds; see
    /// [`Estimator`]). On an error `out` is unspecified.
    pub fn update_into(&mut self, actuator_lengths: &[f64], sensor_lengths: &[f64], out: &mut Estimate) -> Result<()> {
        let allow_stale = self.stale_samples < self.refresh_every;
        let start = if self.has_last { Some(&self.last) } else { None };
        match self.estimator.estimate_inner(actuator_lengths, sensor_lengths, start, allow_stale, out) {
            Ok(()) => {
                if out.status.feeds_warm_start() {
                    self.stale_samples = if allow_stale { self.stale_samples + 1 } else { 0 };
                    self.last.clone_from(out);
                    self.has_last = true;
                }
                Ok(())
            }
            Err(e) => {
                self.has_last = false;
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
        self.has_last = false;
        self.stale_samples = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::solver::evaluate_system;
    use crate::stability::{projected_stiffness, StabilityBuffer};
    use crate::{LoadSpec, Workspace};

    /// The stability an estimate is judged by is that of its final state: the
    /// same as a projected-stiffness test on the tangent assembled afresh there.
    #[test]
    fn final_stability_is_that_of_the_final_state() {
        let model = Model::paper();
        let act = model.actuation_from_rod_lengths(&[0.15, 0.163, 0.163, 0.319, 0.313, 0.319]).unwrap();
        let load = [LoadSpec { at: model.length, force: Vector3::new(0.5, -1.0, 1.5), moment: Vector3::zeros() }];
        let truth = model.solve(&act, &load, None, None, &SolveOptions::default()).unwrap();
        let settings = EstimatorSettings { force_points: vec![model.length], ..Default::default() };
        let mut est = Estimator::new(&model, settings).unwrap();
        assert!(est.final_stability().1.is_nan(), "no estimate yet: nothing tested");
        let e = est.estimate(&truth.actuator_lengths, &truth.sensor_lengths, None).unwrap();
        assert_eq!(e.status, EstimateStatus::Ok);
        let (stable, lo) = est.final_stability();

        let mut ws = Workspace::new(&model);
        ws.set_state(&model, &e.q, &e.u);
        let loads = [PointLoad::at(&model, model.length, e.forces[0], Vector3::zeros()).unwrap()];
        let input = StaticsInput { actuation: &truth.actuator_lengths, loads: &loads, gravity: model.gravity };
        evaluate_system(&model, &mut ws, &input, true).unwrap();
        let n = model.n_dof;
        let mut buf = StabilityBuffer::new(n, ws.jac.nrows() - n);
        let (want_stable, want_lo, hi) = projected_stiffness(&ws.jac, &mut buf);
        assert!(stable && want_stable);
        assert!((lo - want_lo).abs() <= 1e-10 * hi, "{lo} vs {want_lo} (largest {hi})");

        est.forget();
        assert!(est.final_stability().1.is_nan(), "a forgotten estimator has tested nothing");
    }
}
