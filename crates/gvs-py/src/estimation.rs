//! Bindings of `gvs_core::estimation`: `Estimator`, `Tracker` and `Estimate`.
//!
//! As in the rest of the crate, this only converts and maps errors. Shapes are
//! checked here (a `ValueError` naming the argument and the expected shape);
//! finiteness of the measurements is checked by the core, which knows the
//! sensor mask (masked sensors may hold NaN) and names every bad index.
//!
//! Status: every returned `Estimate` carries `status` ("ok", "misfit",
//! "unobservable", "bound_active"); check it before trusting the numbers. An
//! estimate that reaches no verified minimum (outer iteration limit, wall-time
//! limit `max_time_s`) arrives as the core's `EstimateNotConverged` and is
//! raised here as `ConvergenceError` with the unconverged estimate attached as
//! `estimate` (its status "not_converged"); a forward solve that fails inside
//! the estimator arrives as the core's `NotConverged` (mapped to
//! `ConvergenceError` as everywhere, without an estimate). Unobservable force
//! directions without a prior raise `ValueError` naming them.

use std::sync::{Arc, Mutex, MutexGuard, OnceLock};

use gvs_core::estimation::{Estimate, Estimator, EstimatorSettings, ForceModel, Tracker};
use gvs_core::model::Control;
use gvs_core::solver::{actuator_lengths, sensor_lengths};
use gvs_core::{Error as CoreError, LoadSpec};
use nalgebra::{DMatrix, Vector3};
use numpy::ndarray::{Array2, Array3};
use numpy::{AllowTypeChange, IntoPyArray, PyArray1, PyArray2, PyArray3, PyArrayLikeDyn, PyUntypedArrayMethods};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyTuple;

use crate::{
    batch_entry, guard, guard_core, map_error, matrix_rows, shape_str, vector, ConvergenceError, ModelHandle, PyModel,
    PyStaticSolution,
};

/// Registers the estimation classes in `rdsr._core`.
pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyEstimator>()?;
    m.add_class::<PyTracker>()?;
    m.add_class::<PyEstimate>()?;
    Ok(())
}

// ------------------------------------------------------------- conversions ----

/// A float vector of exactly `expected` entries; non-finite entries are kept
/// (the core checks them against the sensor mask and names the indices).
fn measurements(name: &str, obj: &Bound<'_, PyAny>, expected: usize) -> PyResult<Vec<f64>> {
    let arr: PyArrayLikeDyn<'_, f64, AllowTypeChange> = obj.extract().map_err(|e: PyErr| {
        PyValueError::new_err(format!("{name}: expected an array of floats of shape ({expected},): {e}"))
    })?;
    let shape = arr.shape();
    if shape.len() != 1 || shape[0] != expected {
        return Err(PyValueError::new_err(format!("{name}: expected shape ({expected},), got {}", shape_str(shape))));
    }
    Ok(arr.as_array().iter().copied().collect())
}

fn rows3<'py>(py: Python<'py>, v: &[Vector3<f64>]) -> Bound<'py, PyArray2<f64>> {
    let data: Vec<f64> = v.iter().flat_map(|x| [x[0], x[1], x[2]]).collect();
    Array2::from_shape_vec((v.len(), 3), data).expect("k x 3").into_pyarray(py)
}

fn matrix<'py>(py: Python<'py>, m: &DMatrix<f64>) -> Bound<'py, PyArray2<f64>> {
    Array2::from_shape_fn((m.nrows(), m.ncols()), |(r, c)| m[(r, c)]).into_pyarray(py)
}

fn force_model_name(m: ForceModel) -> &'static str {
    match m {
        ForceModel::Free => "free",
        ForceModel::Orthogonal => "orthogonal",
    }
}

/// Whether estimates of `a` can warm-start `b`: the same reduced parameters
/// (force points, force model, whether actuator length errors are estimated).
/// Sigmas, prior, mask and iteration limits may differ.
/// `moved_points`: the force points may lie elsewhere (the same number of them),
/// for a warm start of a located contact from a nearby location.
fn same_parameters(a: &EstimatorSettings, b: &EstimatorSettings, moved_points: bool) -> bool {
    let points =
        if moved_points { a.force_points.len() == b.force_points.len() } else { a.force_points == b.force_points };
    points && a.force_model == b.force_model && a.actuator_sigma.is_some() == b.actuator_sigma.is_some()
}

fn parameter_layout(s: &EstimatorSettings) -> String {
    format!(
        "force points {:?} m, force model {:?}, {}",
        s.force_points,
        force_model_name(s.force_model),
        if s.actuator_sigma.is_some() { "actuator length errors estimated" } else { "exact actuator lengths" }
    )
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    // A panic inside the core is caught by the guard while the lock is held:
    // the state it leaves is a workspace mid-solve, which the next call
    // re-initialises (cold start or `set_state`), so the poison is cleared.
    m.lock().unwrap_or_else(|p| p.into_inner())
}

/// What a call of the core estimator or tracker returned, before conversion.
type CoreOutcome = Result<Result<Estimate, CoreError>, String>;

/// Shared by `Estimator.estimate` and `Tracker.update`: maps errors; an
/// estimate without a verified minimum raises `ConvergenceError` with the
/// estimate attached.
fn finish(
    py: Python<'_>,
    outcome: CoreOutcome,
    model: &Arc<ModelHandle>,
    settings: &Arc<EstimatorSettings>,
) -> PyResult<PyEstimate> {
    let wrap = |estimate: Estimate| PyEstimate {
        model: Arc::clone(model),
        settings: Arc::clone(settings),
        estimate,
        solution: OnceLock::new(),
    };
    let (reason, estimate) = match outcome {
        Ok(Ok(e)) => return Ok(wrap(e)),
        Ok(Err(CoreError::EstimateNotConverged { reason, estimate })) => (reason, *estimate),
        Ok(Err(e)) => return Err(map_error(py, e)),
        Err(what) => return Err(PyRuntimeError::new_err(format!("internal error in gvs-core: {what}"))),
    };
    let residual_norm = (2.0 * estimate.cost).sqrt();
    let elapsed_s = estimate.elapsed_s;
    let message = format!(
        "solver did not converge: estimator: {reason} (weighted residual norm {residual_norm:.3e}, {elapsed_s:.3} s)"
    );
    let err = ConvergenceError::new_err(message);
    let v = err.value(py);
    let _ = v.setattr("reason", format!("estimator: {reason}"));
    let _ = v.setattr("iterations", estimate.iterations);
    let _ = v.setattr("residual_norm", residual_norm);
    let _ = v.setattr("elapsed_s", elapsed_s);
    let _ = v.setattr("q", PyArray1::from_slice(py, &estimate.q));
    let _ = v.setattr("u", PyArray1::from_slice(py, &estimate.u));
    let _ = v.setattr("estimate", Py::new(py, wrap(estimate))?);
    Err(err)
}

// --------------------------------------------------------------- Estimator ----

/// Shape and 3-D force estimation (docs/method.md section 5, M10) for one model and
/// one set of settings. Keeps its workspace between calls; calls on one
/// estimator from several threads are serialised.
#[pyclass(module = "rdsr._core", name = "Estimator", frozen)]
pub(crate) struct PyEstimator {
    pub(crate) model: Arc<ModelHandle>,
    pub(crate) settings: Arc<EstimatorSettings>,
    pub(crate) estimator: Mutex<Estimator>,
}

#[pymethods]
impl PyEstimator {
    /// model: an rdsr._core.Model. force_points: arc lengths of the force
    /// points, m, shape (k,), k >= 1. sensor_sigma: sensor length-change std,
    /// m. actuator_sigma: actuator length std, m (None = exact).
    /// force_prior_sigma: zero-mean prior std per force component, N (None =
    /// no prior). force_model: "free" or "orthogonal". max_force: bound
    /// |f| <= max_force on each force, N (None = none). sensor_mask: one bool
    /// per sensor (False = left out), None = all. actuator_force_limits: (min, max) box on
    /// every actuator force, N, tension positive (None = none). max_iterations: outer
    /// iterations (core default 40). max_time_s: wall-time bound of each whole
    /// estimate, s (core default 0.5; the inner forward solves get the time left).
    /// misfit_p_value: chi-square p-value below which a fit is "misfit" (core
    /// default 1e-6; 0 = off). observability_threshold: relative information below
    /// which a force direction is unobservable (core default 1e-8).
    /// gradient_tolerance: first-order optimality required before an estimate is
    /// converged, in posterior standard deviations (core default 1e-3).
    #[new]
    #[pyo3(signature = (model, force_points, sensor_sigma=5e-4, actuator_sigma=None, force_prior_sigma=None,
                        force_model="free", max_force=None, sensor_mask=None, actuator_force_limits=None,
                        max_iterations=None, max_time_s=None, misfit_p_value=None,
                        observability_threshold=None, gradient_tolerance=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        model: &Bound<'_, PyModel>,
        force_points: &Bound<'_, PyAny>,
        sensor_sigma: f64,
        actuator_sigma: Option<f64>,
        force_prior_sigma: Option<f64>,
        force_model: &str,
        max_force: Option<f64>,
        sensor_mask: Option<Vec<bool>>,
        actuator_force_limits: Option<(f64, f64)>,
        max_iterations: Option<usize>,
        max_time_s: Option<f64>,
        misfit_p_value: Option<f64>,
        observability_threshold: Option<f64>,
        gradient_tolerance: Option<f64>,
    ) -> PyResult<Self> {
        guard(|| {
            let model = Arc::clone(&model.get().model);
            let force_points = vector("force_points", force_points, None)?;
            if force_points.is_empty() {
                return Err(PyValueError::new_err(
                    "force_points: expected at least one arc length (m), got shape (0,)",
                ));
            }
            let ns = model.sensors.len();
            if let Some(m) = &sensor_mask {
                if m.len() != ns {
                    return Err(PyValueError::new_err(format!(
                        "sensor_mask: expected shape ({ns},) (one bool per sensor), got ({},)",
                        m.len()
                    )));
                }
            }
            let mut settings = EstimatorSettings {
                force_points,
                sensor_sigma,
                actuator_sigma,
                force_prior_sigma,
                force_model: ForceModel::parse(force_model).map_err(|e| map_error(py, e))?,
                sensor_mask,
                max_force,
                actuator_force_limits,
                ..Default::default()
            };
            if let Some(n) = max_iterations {
                if n == 0 {
                    return Err(PyValueError::new_err("max_iterations: must be >= 1, got 0"));
                }
                settings.max_iterations = n;
            }
            if let Some(t) = max_time_s {
                if !(t.is_finite() && t > 0.0) {
                    return Err(PyValueError::new_err(format!("max_time_s: must be a finite number > 0, got {t}")));
                }
                settings.max_time_s = t;
            }
            if let Some(pv) = misfit_p_value {
                settings.misfit_p_value = pv;
            }
            if let Some(t) = observability_threshold {
                settings.observability_threshold = t;
            }
            if let Some(t) = gradient_tolerance {
                if !(t.is_finite() && t > 0.0) {
                    return Err(PyValueError::new_err(format!(
                        "gradient_tolerance: must be a finite number > 0, got {t}"
                    )));
                }
                settings.gradient_tolerance = t;
            }
            let estimator = Estimator::new(&model, settings.clone()).map_err(|e| map_error(py, e))?;
            let settings = Arc::new(estimator.settings().clone());
            Ok(Self { model, settings, estimator: Mutex::new(estimator) })
        })
    }

    /// Estimates shape and forces from measured length changes, m: actuator
    /// lengths (n_actuators,) and sensor lengths (n_sensors,); masked sensors
    /// may hold NaN. Starts from the zero-force solution of the measured
    /// actuator lengths, or from `start` (an Estimate of an estimator of the
    /// same model, force points, force model and actuator-sigma use). Returns an
    /// Estimate with its status; raises ValueError on bad input or unobservable
    /// force directions (named), ConvergenceError (with `estimate`) when no
    /// verified minimum is reached within max_iterations or max_time_s.
    /// moved_points: the start may come from an estimator whose force points lie
    /// elsewhere (the same number of them; its forces and shape are the guess).
    #[pyo3(signature = (actuator_lengths, sensor_lengths, start=None, moved_points=false))]
    fn estimate(
        &self,
        py: Python<'_>,
        actuator_lengths: &Bound<'_, PyAny>,
        sensor_lengths: &Bound<'_, PyAny>,
        start: Option<Bound<'_, PyEstimate>>,
        moved_points: bool,
    ) -> PyResult<PyEstimate> {
        guard(|| {
            let ya = measurements("actuator_lengths", actuator_lengths, self.model.actuators.len())?;
            let ys = measurements("sensor_lengths", sensor_lengths, self.model.sensors.len())?;
            let start_est = match &start {
                Some(s) => {
                    let s = s.get();
                    if s.model.name != self.model.name
                        || s.model.n_dof != self.model.n_dof
                        || !same_parameters(&s.settings, &self.settings, moved_points)
                    {
                        return Err(PyValueError::new_err(format!(
                            "start: an estimate of model {:?} ({}) cannot start this estimator of model {:?} ({})",
                            s.model.name,
                            parameter_layout(&s.settings),
                            self.model.name,
                            parameter_layout(&self.settings)
                        )));
                    }
                    Some(&s.estimate)
                }
                None => None,
            };
            let estimator = &self.estimator;
            let outcome = py.detach(|| guard_core(|| lock(estimator).estimate(&ya, &ys, start_est)));
            finish(py, outcome, &self.model, &self.settings)
        })
    }

    /// Estimates many samples at once, on every core, the GIL released once for
    /// the batch. Each row is estimated as a newly made estimator with these
    /// settings would estimate it with no start (`Estimator(same settings)
    /// .estimate(actuator_lengths[i], sensor_lengths[i])`, bitwise the same): rows
    /// are independent of each other and of their order (this estimator's memory
    /// of its last good estimate is neither used nor changed). actuator_lengths:
    /// (k, n_actuators), sensor_lengths: (k, n_sensors), m (masked sensors may
    /// hold NaN). Returns k entries in row order: an Estimate, or with
    /// return_errors=True the row's exception (`row` set; a ConvergenceError
    /// carries `estimate`); without it the first failed row's error is raised.
    #[pyo3(signature = (actuator_lengths, sensor_lengths, return_errors=false))]
    fn estimate_many(
        &self,
        py: Python<'_>,
        actuator_lengths: &Bound<'_, PyAny>,
        sensor_lengths: &Bound<'_, PyAny>,
        return_errors: bool,
    ) -> PyResult<Vec<Py<PyAny>>> {
        guard(|| {
            let ya = matrix_rows("actuator_lengths", actuator_lengths, self.model.actuators.len(), false)?;
            let ys = matrix_rows("sensor_lengths", sensor_lengths, self.model.sensors.len(), false)?;
            if ya.len() != ys.len() {
                return Err(PyValueError::new_err(format!(
                    "sensor_lengths: expected {} rows (one per row of actuator_lengths), got {}",
                    ya.len(),
                    ys.len()
                )));
            }
            let samples: Vec<(&[f64], &[f64])> =
                ya.iter().zip(&ys).map(|(a, s)| (a.as_slice(), s.as_slice())).collect();
            let core: &gvs_core::Model = &self.model;
            let settings: &EstimatorSettings = &self.settings;
            let results = py
                .detach(|| guard_core(|| gvs_core::batch::estimate_many(core, settings, &samples)))
                .map_err(|what| PyRuntimeError::new_err(format!("internal error in gvs-core: {what}")))?;
            results
                .into_iter()
                .enumerate()
                .map(|(i, r)| {
                    let r = finish(py, Ok(r), &self.model, &self.settings).and_then(|e| Ok(Py::new(py, e)?.into_any()));
                    batch_entry(py, i, r, return_errors)
                })
                .collect()
        })
    }

    /// A new estimator with the same model and settings and these force points
    /// (arc lengths, m, shape (k,), k >= 1); ValueError for a point outside the backbone.
    fn with_force_points(&self, py: Python<'_>, force_points: &Bound<'_, PyAny>) -> PyResult<Self> {
        guard(|| {
            let force_points = vector("force_points", force_points, None)?;
            if force_points.is_empty() {
                return Err(PyValueError::new_err(
                    "force_points: expected at least one arc length (m), got shape (0,)",
                ));
            }
            let settings = EstimatorSettings { force_points, ..(*self.settings).clone() };
            let estimator = Estimator::new(&self.model, settings).map_err(|e| map_error(py, e))?;
            let settings = Arc::new(estimator.settings().clone());
            Ok(Self { model: Arc::clone(&self.model), settings, estimator: Mutex::new(estimator) })
        })
    }

    /// Arc lengths of the force points, m, shape (k,).
    #[getter]
    fn force_points<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.settings.force_points)
    }

    /// First-order optimality required for convergence, posterior standard deviations.
    #[getter]
    fn gradient_tolerance(&self) -> f64 {
        self.settings.gradient_tolerance
    }

    /// Sensor length-change standard deviation, m.
    #[getter]
    fn sensor_sigma(&self) -> f64 {
        self.settings.sensor_sigma
    }

    /// Actuator length standard deviation, m, or None (exact).
    #[getter]
    fn actuator_sigma(&self) -> Option<f64> {
        self.settings.actuator_sigma
    }

    /// Prior standard deviation per force component, N, or None.
    #[getter]
    fn force_prior_sigma(&self) -> Option<f64> {
        self.settings.force_prior_sigma
    }

    /// "free" or "orthogonal".
    #[getter]
    fn force_model(&self) -> &'static str {
        force_model_name(self.settings.force_model)
    }

    /// One bool per sensor (False = left out).
    #[getter]
    fn sensor_mask(&self) -> Vec<bool> {
        match &self.settings.sensor_mask {
            Some(m) => m.clone(),
            None => vec![true; self.model.sensors.len()],
        }
    }

    /// Bound on the norm of each force, N, or None.
    #[getter]
    fn max_force(&self) -> Option<f64> {
        self.settings.max_force
    }

    /// (min, max) box on every actuator force, N, tension positive, or None.
    #[getter]
    fn actuator_force_limits(&self) -> Option<(f64, f64)> {
        self.settings.actuator_force_limits
    }

    /// Outer iteration limit.
    #[getter]
    fn max_iterations(&self) -> usize {
        self.settings.max_iterations
    }

    /// Wall-time bound of one estimate, s.
    #[getter]
    fn max_time_s(&self) -> f64 {
        self.settings.max_time_s
    }

    /// Chi-square p-value below which a fit is "misfit".
    #[getter]
    fn misfit_p_value(&self) -> f64 {
        self.settings.misfit_p_value
    }

    /// Pickling: the model and the settings; the unpickled estimator is a fresh
    /// one (see `pickling`).
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        crate::pickling::reduce_estimator(py, &self.model, &self.settings)
    }

    fn __repr__(&self) -> String {
        let s = &self.settings;
        format!(
            "Estimator(model={:?}, force_points={:?}, sensor_sigma={}, actuator_sigma={:?}, \
             force_prior_sigma={:?}, force_model={:?}, masked_sensors={}, max_force={:?}, \
             actuator_force_limits={:?})",
            self.model.name,
            s.force_points,
            s.sensor_sigma,
            s.actuator_sigma,
            s.force_prior_sigma,
            force_model_name(s.force_model),
            s.sensor_mask.as_ref().map_or(0, |m| m.iter().filter(|b| !**b).count()),
            s.max_force,
            s.actuator_force_limits
        )
    }
}

// ----------------------------------------------------------------- Tracker ----

/// Streaming estimation: each sample warm-starts from the last good estimate
/// (status ok, unobservable or bound_active; a misfit is returned but does not
/// warm-start the next sample); a failed sample raises and the next one starts
/// again from the zero-force solution. Holds its own copy of the estimator
/// (same model and settings). A warm sample may take its steps with the
/// previous sample's reduced Jacobian (chord Gauss-Newton); convergence is
/// always verified on the exact one, and it is recomputed at least every
/// `refresh_every` samples (0 = every sample).
#[pyclass(module = "rdsr._core", name = "Tracker", frozen)]
pub(crate) struct PyTracker {
    model: Arc<ModelHandle>,
    settings: Arc<EstimatorSettings>,
    tracker: Mutex<Tracker>,
}

#[pymethods]
impl PyTracker {
    #[new]
    #[pyo3(signature = (estimator, refresh_every=None))]
    fn new(py: Python<'_>, estimator: &Bound<'_, PyEstimator>, refresh_every: Option<usize>) -> PyResult<Self> {
        guard(|| {
            let e = estimator.get();
            let copy = Estimator::new(&e.model, (*e.settings).clone()).map_err(|err| map_error(py, err))?;
            let mut tracker = Tracker::new(copy);
            if let Some(n) = refresh_every {
                tracker.refresh_every = n;
            }
            Ok(Self { model: Arc::clone(&e.model), settings: Arc::clone(&e.settings), tracker: Mutex::new(tracker) })
        })
    }

    /// Samples between recomputations of the reduced Jacobian (0 = every sample).
    #[getter]
    fn refresh_every(&self) -> usize {
        lock(&self.tracker).refresh_every
    }

    /// Estimates one sample of measured length changes, m (as Estimator.estimate).
    fn update(
        &self,
        py: Python<'_>,
        actuator_lengths: &Bound<'_, PyAny>,
        sensor_lengths: &Bound<'_, PyAny>,
    ) -> PyResult<PyEstimate> {
        guard(|| {
            let ya = measurements("actuator_lengths", actuator_lengths, self.model.actuators.len())?;
            let ys = measurements("sensor_lengths", sensor_lengths, self.model.sensors.len())?;
            let tracker = &self.tracker;
            let outcome = py.detach(|| guard_core(|| lock(tracker).update(&ya, &ys)));
            // A panic may leave a half-updated last estimate behind.
            let outcome = outcome.inspect_err(|_| lock(tracker).reset());
            finish(py, outcome, &self.model, &self.settings)
        })
    }

    /// Forgets the last estimate: the next sample starts from the zero-force solution.
    fn reset(&self) {
        lock(&self.tracker).reset();
    }

    fn __repr__(&self) -> String {
        format!("Tracker(model={:?}, force_points={:?})", self.model.name, self.settings.force_points)
    }
}

// ---------------------------------------------------------------- Estimate ----

/// The result of one estimation, with its status (see `status`).
#[pyclass(module = "rdsr._core", name = "Estimate", frozen)]
pub(crate) struct PyEstimate {
    pub(crate) model: Arc<ModelHandle>,
    pub(crate) settings: Arc<EstimatorSettings>,
    pub(crate) estimate: Estimate,
    pub(crate) solution: OnceLock<gvs_core::StaticSolution>,
}

impl PyEstimate {
    fn static_solution(&self) -> &gvs_core::StaticSolution {
        self.solution.get_or_init(|| {
            let m = &self.model;
            let e = &self.estimate;
            let mut a = vec![0.0; m.actuators.len()];
            let mut s = vec![0.0; m.sensors.len()];
            actuator_lengths(m, &e.q, &mut a);
            sensor_lengths(m, &e.q, &mut s);
            gvs_core::StaticSolution {
                q: e.q.clone(),
                u: e.u.clone(),
                actuator_lengths: a,
                sensor_lengths: s,
                report: e.forward_report,
                gravity: m.gravity,
                model_name: m.name.clone(),
                model_n_dof: m.n_dof,
                // The estimate's inputs are not a forward problem's: a warm start
                // from this solution starts from its state alone.
                actuation: Vec::new(),
                loads: Vec::new(),
            }
        })
    }
}

#[pymethods]
impl PyEstimate {
    /// Estimated forces at the force points, N, global frame, shape (k, 3).
    #[getter]
    fn forces<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        rows3(py, &self.estimate.forces)
    }

    /// The same forces in the local (body) frame of each force point at the
    /// estimated shape, N, shape (k, 3).
    #[getter]
    fn forces_local<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        rows3(py, &self.estimate.forces_local)
    }

    /// Linearised posterior covariance of the forces, N^2, global frame,
    /// shape (3k, 3k) (rows 3i..3i+3 belong to force point i).
    #[getter]
    fn force_covariance<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        matrix(py, &self.estimate.force_covariance)
    }

    /// Posterior standard deviations along each point's local axes, N, shape (k, 3).
    #[getter]
    fn force_std_local<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        rows3(py, &self.estimate.force_std_local)
    }

    /// Information from the measurements alone (without the prior) along each
    /// point's local axes, N^-2, shape (k, 3).
    #[getter]
    fn information_local<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        rows3(py, &self.estimate.information_local)
    }

    /// With a prior: 1 - posterior variance / prior variance along each
    /// point's local axes (1 = fully observed, 0 = prior only), shape (k, 3);
    /// None without a prior.
    #[getter]
    fn observability<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray2<f64>>> {
        self.estimate.observability.as_ref().map(|o| rows3(py, o))
    }

    /// The estimated shape as a StaticSolution (q, u, actuator and sensor
    /// length changes, positions(), frames(), tip_position). Its `loads` are
    /// the estimated forces at the force points (moments zero) and its
    /// `actuation` the estimated actuator length changes (m; tensions, N, for
    /// force-controlled actuators), so it can be analysed like a forward solution.
    #[getter]
    fn solution(&self) -> PyStaticSolution {
        let solution = self.static_solution().clone();
        let loads = self
            .settings
            .force_points
            .iter()
            .zip(&self.estimate.forces)
            .map(|(&at, f)| LoadSpec { at, force: *f, moment: Vector3::zeros() })
            .collect();
        let actuation = self
            .model
            .actuators
            .iter()
            .enumerate()
            .map(|(k, a)| match a.control {
                Control::Length => solution.actuator_lengths[k],
                Control::Force => solution.u[k],
            })
            .collect();
        PyStaticSolution::new(&self.model, solution, loads, actuation)
    }

    /// Generalised coordinates of the estimated shape, shape (n_dof,).
    #[getter]
    fn q<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.estimate.q)
    }

    /// Estimated actuator forces, N, tension positive, shape (n_actuators,).
    #[getter]
    fn u<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.estimate.u)
    }

    /// Estimated actuator length errors, m, shape (n_actuators,) (zeros when
    /// actuator_sigma is None).
    #[getter]
    fn actuator_length_errors<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.estimate.actuator_length_errors)
    }

    /// Sensor residuals y_s(q) - y_s^measured, m, shape (n_sensors,); NaN for
    /// masked sensors.
    #[getter]
    fn sensor_residuals<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.estimate.sensor_residuals)
    }

    /// Whether the outer iteration stopped at a verified minimum (first-order
    /// optimality on the exact reduced Jacobian) with a finite cost. False only on
    /// the estimate attached to a ConvergenceError and for a "misfit" whose cost is
    /// not finite (e.g. a sensor reading of 1e300 m).
    #[getter]
    fn converged(&self) -> bool {
        self.estimate.converged
    }

    /// How far the estimate can be trusted: "ok" (verified minimum, plausible
    /// fit, all force directions observed, no bound active), "misfit" (the fit is
    /// implausible at the stated sigmas: p_value below misfit_p_value, see
    /// worst_sensor_names), "unobservable" (with a prior: some force directions
    /// fall back to it, see unobservable_directions), "bound_active" (max_force
    /// or actuator_force_limits active), "not_converged" (only on the estimate of
    /// a ConvergenceError). The first that applies in this order: not_converged,
    /// misfit, unobservable, bound_active, ok.
    #[getter]
    fn status(&self) -> &'static str {
        self.estimate.status.as_str()
    }

    /// Fit statistic chi2 = 2 cost = |W r|^2 over all weighted rows (used
    /// sensors, actuator rows with actuator_sigma, prior rows with a prior).
    #[getter]
    fn chi2(&self) -> f64 {
        self.estimate.chi2
    }

    /// Degrees of freedom of chi2: weighted rows minus estimated parameters (prior
    /// rows count as measurements; actuator rows cancel their length errors).
    #[getter]
    fn degrees_of_freedom(&self) -> usize {
        self.estimate.degrees_of_freedom
    }

    /// P(X >= chi2), X chi-square with degrees_of_freedom; NaN without degrees of
    /// freedom, 0 for a cost that is not finite.
    #[getter]
    fn p_value(&self) -> f64 {
        self.estimate.p_value
    }

    /// Sensor residuals over sensor_sigma, shape (n_sensors,); NaN for masked sensors.
    #[getter]
    fn normalized_residuals<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.estimate.normalized_residuals)
    }

    /// Indices of up to three used sensors with the largest |normalized residual|,
    /// largest first.
    #[getter]
    fn worst_sensors(&self) -> Vec<usize> {
        self.estimate.worst_sensors.clone()
    }

    /// Names of `worst_sensors`.
    #[getter]
    fn worst_sensor_names(&self) -> Vec<String> {
        self.estimate.worst_sensors.iter().map(|&i| self.model.sensors[i].name.clone()).collect()
    }

    /// With a prior: force directions the sensors do not observe, shape (m, k, 3)
    /// (each a unit vector over all k force points, global frame); m = 0 when all
    /// are observed.
    #[getter]
    fn unobservable_directions<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray3<f64>> {
        let d = &self.estimate.unobservable_directions;
        let k = self.estimate.forces.len();
        Array3::from_shape_fn((d.len(), k, 3), |(i, j, c)| d[i][j][c]).into_pyarray(py)
    }

    /// Optimality at the final point: distance to the minimum of the local
    /// Gauss-Newton model in posterior standard deviations (NaN if not checked).
    #[getter]
    fn optimality(&self) -> f64 {
        self.estimate.optimality
    }

    /// Where the returned iteration started: "warm" (the start estimate or the
    /// tracker's last good one), "zero_force", or "previous" (the estimator's last
    /// good estimate, a restart after an implausible fit).
    #[getter]
    fn start(&self) -> &'static str {
        self.estimate.start.as_str()
    }

    /// Outer (Levenberg-Marquardt) iterations.
    #[getter]
    fn iterations(&self) -> usize {
        self.estimate.iterations
    }

    /// Whether the covariance (and information, observability) come from the
    /// exact reduced Jacobian at the final point (always for a converged estimate).
    #[getter]
    fn jacobian_fresh(&self) -> bool {
        self.estimate.jacobian_fresh
    }

    /// Final cost 1/2 |W r|^2 (dimensionless; r weighted by the sigmas, prior included).
    #[getter]
    fn cost(&self) -> f64 {
        self.estimate.cost
    }

    /// Arc lengths of the force points, m, shape (k,).
    #[getter]
    fn force_points<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.settings.force_points)
    }

    /// "free" or "orthogonal".
    #[getter]
    fn force_model(&self) -> &'static str {
        force_model_name(self.settings.force_model)
    }

    /// Wall time of the estimate (core call, GIL released), s.
    #[getter]
    fn estimate_time_s(&self) -> f64 {
        self.estimate.elapsed_s
    }

    /// Name of the model.
    #[getter]
    fn model_name(&self) -> String {
        self.model.name.clone()
    }

    /// The strain basis of the model it was estimated on, in words (see `Model.basis`).
    #[getter]
    fn basis(&self) -> String {
        crate::basis_description(&self.model)
    }

    /// Pickling: the model, the estimator's settings and every field (see `pickling`).
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        crate::pickling::reduce_estimate(py, &self.model, &self.settings, &self.estimate)
    }

    fn __repr__(&self) -> String {
        let f: Vec<String> =
            self.estimate.forces.iter().map(|f| format!("[{:.4}, {:.4}, {:.4}]", f[0], f[1], f[2])).collect();
        format!(
            "Estimate(model={:?}, status={:?}, forces={} N, converged={}, iterations={}, cost={:.3e})",
            self.model.name,
            self.estimate.status.as_str(),
            f.join(", "),
            self.estimate.converged,
            self.estimate.iterations,
            self.estimate.cost
        )
    }
}
