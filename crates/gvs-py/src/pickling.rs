//! Pickling of `Model`, `StaticSolution`, `Estimator` and `Estimate`, so that they
//! cross process boundaries (`multiprocessing`, `concurrent.futures`, Dask).
//!
//! Each class has a `__reduce__` that returns one of the module functions below
//! and its state: a model travels as its robot file text and size limits (rebuilt
//! by the same parser, hence bitwise the same model); a solution, estimator or
//! estimate as its model and a dict of its fields (floats and ints, exact in
//! pickle). Unpickled objects compare equal field by field to the originals. A
//! state of another format version, or with a missing or mistyped field, is a
//! `ValueError` naming the field.
//!
//! An unpickled `Estimator` is a fresh estimator with the same settings: the
//! memory of its last good estimate (the restart point of a later call) is not
//! carried, as for any newly made estimator.

use std::sync::{Arc, Mutex, OnceLock};

use gvs_core::estimation::{Estimate, EstimateStatus, Estimator, EstimatorSettings, ForceModel, StartPoint};
use gvs_core::kinematics::PointLoad;
use gvs_core::{LoadSpec, SolveOptions, SolveReport, StaticSolution};
use nalgebra::{DMatrix, Vector3};
use pyo3::conversion::FromPyObjectOwned;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString, PyTuple};

use crate::estimation::{PyEstimate, PyEstimator};
use crate::{guard, map_error, ModelHandle, PyModel, PyStaticSolution};

/// Format version of every pickled state; a state of another version is refused.
const FORMAT: u32 = 1;

/// Registers the unpickling functions in `rdsr._core`.
pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(_model_from_state, m)?)?;
    m.add_function(wrap_pyfunction!(_solution_from_state, m)?)?;
    m.add_function(wrap_pyfunction!(_estimator_from_state, m)?)?;
    m.add_function(wrap_pyfunction!(_estimate_from_state, m)?)?;
    Ok(())
}

// ------------------------------------------------------------------ reading ----

/// A state dict being read: every getter names the class and the field on error.
struct Reader<'a, 'py> {
    dict: &'a Bound<'py, PyDict>,
    what: &'static str,
}

impl<'py> Reader<'_, 'py> {
    fn new<'a>(dict: &'a Bound<'py, PyDict>, what: &'static str) -> PyResult<Reader<'a, 'py>> {
        let r = Reader { dict, what };
        let format: u32 = r.get("format")?;
        if format != FORMAT {
            return Err(PyValueError::new_err(format!(
                "unpickling {what}: state format {format}, this rdsr reads format {FORMAT}"
            )));
        }
        Ok(r)
    }

    fn get<T: FromPyObjectOwned<'py>>(&self, key: &str) -> PyResult<T> {
        let item = self
            .dict
            .get_item(key)?
            .ok_or_else(|| PyValueError::new_err(format!("unpickling {}: state has no field {key:?}", self.what)))?;
        item.extract::<T>().map_err(|e| {
            let e: PyErr = e.into();
            PyValueError::new_err(format!("unpickling {}: field {key:?}: {e}", self.what))
        })
    }

    fn vec3s(&self, key: &str) -> PyResult<Vec<Vector3<f64>>> {
        Ok(self.get::<Vec<[f64; 3]>>(key)?.into_iter().map(Vector3::from).collect())
    }

    fn vec3(&self, key: &str) -> PyResult<Vector3<f64>> {
        Ok(Vector3::from(self.get::<[f64; 3]>(key)?))
    }

    fn invalid(&self, key: &str, value: impl std::fmt::Display) -> PyErr {
        PyValueError::new_err(format!("unpickling {}: field {key:?}: invalid value {value}", self.what))
    }
}

fn new_state<'py>(py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("format", FORMAT)?;
    Ok(d)
}

fn arr3(v: &Vector3<f64>) -> [f64; 3] {
    [v[0], v[1], v[2]]
}

fn arr3s(v: &[Vector3<f64>]) -> Vec<[f64; 3]> {
    v.iter().map(arr3).collect()
}

// ------------------------------------------------------------------- model ----

/// Rebuilds a model from its robot file text and size limits (`Model.__reduce__`).
#[pyfunction]
fn _model_from_state<'py>(py: Python<'py>, text: &str, limits: &Bound<'_, PyDict>) -> PyResult<Bound<'py, PyModel>> {
    PyModel::from_toml_text(py, text, Some(limits))
}

/// `(_model_from_state, (text, limits))` of a model.
pub(crate) fn reduce_model<'py>(py: Python<'py>, model: &ModelHandle) -> PyResult<Bound<'py, PyTuple>> {
    let limits = PyDict::new(py);
    for name in gvs_core::Limits::FIELD_NAMES {
        limits.set_item(name, model.limits.get(name).unwrap_or(0))?;
    }
    let f = py.import("rdsr._core")?.getattr("_model_from_state")?;
    let text = PyString::new(py, &model.text);
    PyTuple::new(py, [f, PyTuple::new(py, [text.into_any(), limits.into_any()])?.into_any()])
}

/// The model object to pickle beside a solution or estimate: the live `Model`
/// over the same core model, so that one pickle holds each model once and the
/// unpickled objects share one model again.
fn model_object<'py>(py: Python<'py>, model: &Arc<ModelHandle>) -> PyResult<Bound<'py, PyModel>> {
    PyModel::object(py, model)
}

// ----------------------------------------------------------- solve report ----

fn report_state<'py>(py: Python<'py>, r: &SolveReport) -> PyResult<Bound<'py, PyDict>> {
    let d = new_state(py)?;
    d.set_item("iterations", r.iterations)?;
    d.set_item("residual_norm", r.residual_norm)?;
    d.set_item("continuation_steps", r.continuation_steps)?;
    d.set_item("elapsed_s", r.elapsed_s)?;
    d.set_item("stable", r.stable)?;
    d.set_item("min_projected_eigenvalue", r.min_projected_eigenvalue)?;
    d.set_item("max_projected_eigenvalue", r.max_projected_eigenvalue)?;
    d.set_item("stability_inherited", r.stability_inherited)?;
    d.set_item("max_step_turn", r.max_step_turn)?;
    d.set_item("stability_checked", r.stability_checked)?;
    Ok(d)
}

fn report_from(d: &Bound<'_, PyDict>) -> PyResult<SolveReport> {
    let r = Reader::new(d, "SolveReport")?;
    Ok(SolveReport {
        iterations: r.get("iterations")?,
        residual_norm: r.get("residual_norm")?,
        continuation_steps: r.get("continuation_steps")?,
        elapsed_s: r.get("elapsed_s")?,
        stable: r.get("stable")?,
        min_projected_eigenvalue: r.get("min_projected_eigenvalue")?,
        max_projected_eigenvalue: r.get("max_projected_eigenvalue")?,
        stability_inherited: r.get("stability_inherited")?,
        max_step_turn: r.get("max_step_turn")?,
        stability_checked: r.get("stability_checked")?,
    })
}

// -------------------------------------------------------- static solution ----

fn loads_state(loads: &[LoadSpec]) -> Vec<(f64, [f64; 3], [f64; 3])> {
    loads.iter().map(|l| (l.at, arr3(&l.force), arr3(&l.moment))).collect()
}

fn loads_from(v: Vec<(f64, [f64; 3], [f64; 3])>) -> Vec<LoadSpec> {
    v.into_iter().map(|(at, f, m)| LoadSpec { at, force: Vector3::from(f), moment: Vector3::from(m) }).collect()
}

/// A static solution's fields; its point loads as (arc length, force, moment),
/// their chain points being rebuilt from the model.
fn solution_state<'py>(py: Python<'py>, s: &StaticSolution) -> PyResult<Bound<'py, PyDict>> {
    let d = new_state(py)?;
    d.set_item("q", &s.q)?;
    d.set_item("u", &s.u)?;
    d.set_item("actuator_lengths", &s.actuator_lengths)?;
    d.set_item("sensor_lengths", &s.sensor_lengths)?;
    d.set_item("report", report_state(py, &s.report)?)?;
    d.set_item("gravity", arr3(&s.gravity))?;
    d.set_item("model_name", &s.model_name)?;
    d.set_item("model_n_dof", s.model_n_dof)?;
    d.set_item("actuation", &s.actuation)?;
    let loads: Vec<(f64, [f64; 3], [f64; 3])> =
        s.loads.iter().map(|l| (l.point.x, arr3(&l.force), arr3(&l.moment))).collect();
    d.set_item("loads", loads)?;
    Ok(d)
}

fn solution_from(py: Python<'_>, model: &gvs_core::Model, d: &Bound<'_, PyDict>) -> PyResult<StaticSolution> {
    let r = Reader::new(d, "StaticSolution")?;
    let mut loads = Vec::new();
    for (x, f, m) in r.get::<Vec<(f64, [f64; 3], [f64; 3])>>("loads")? {
        loads.push(PointLoad::at(model, x, Vector3::from(f), Vector3::from(m)).map_err(|e| map_error(py, e))?);
    }
    let report: Bound<'_, PyDict> = r.get("report")?;
    Ok(StaticSolution {
        q: r.get("q")?,
        u: r.get("u")?,
        actuator_lengths: r.get("actuator_lengths")?,
        sensor_lengths: r.get("sensor_lengths")?,
        report: report_from(&report)?,
        gravity: r.vec3("gravity")?,
        model_name: r.get("model_name")?,
        model_n_dof: r.get("model_n_dof")?,
        actuation: r.get("actuation")?,
        loads,
    })
}

/// `StaticSolution.__reduce__`.
pub(crate) fn reduce_solution<'py>(py: Python<'py>, s: &PyStaticSolution) -> PyResult<Bound<'py, PyTuple>> {
    let d = solution_state(py, &s.solution)?;
    d.set_item("load_specs", loads_state(&s.loads))?;
    d.set_item("input_actuation", &s.actuation)?;
    let f = py.import("rdsr._core")?.getattr("_solution_from_state")?;
    PyTuple::new(py, [f, PyTuple::new(py, [model_object(py, &s.model)?.into_any(), d.into_any()])?.into_any()])
}

/// Rebuilds a static solution of `model` from its state (`StaticSolution.__reduce__`).
#[pyfunction]
fn _solution_from_state(
    py: Python<'_>,
    model: &Bound<'_, PyModel>,
    state: &Bound<'_, PyDict>,
) -> PyResult<PyStaticSolution> {
    guard(|| {
        let handle = &model.get().model;
        let solution = solution_from(py, handle, state)?;
        let r = Reader::new(state, "StaticSolution")?;
        let loads = loads_from(r.get("load_specs")?);
        Ok(PyStaticSolution::new(handle, solution, loads, r.get("input_actuation")?))
    })
}

// ---------------------------------------------------------------- settings ----

fn options_state<'py>(py: Python<'py>, o: &SolveOptions) -> PyResult<Bound<'py, PyDict>> {
    let d = new_state(py)?;
    d.set_item("max_iterations", o.max_iterations)?;
    d.set_item("tolerance", o.tolerance)?;
    d.set_item("length_tolerance", o.length_tolerance)?;
    d.set_item("max_time_s", o.max_time_s)?;
    d.set_item("continuation", o.continuation)?;
    d.set_item("max_continuation_steps", o.max_continuation_steps)?;
    d.set_item("chord_steps", o.chord_steps)?;
    d.set_item("max_section_turn", o.max_section_turn)?;
    d.set_item("accept_unstable", o.accept_unstable)?;
    d.set_item("check_stability", o.check_stability)?;
    Ok(d)
}

fn options_from(d: &Bound<'_, PyDict>) -> PyResult<SolveOptions> {
    let r = Reader::new(d, "SolveOptions")?;
    Ok(SolveOptions {
        max_iterations: r.get("max_iterations")?,
        tolerance: r.get("tolerance")?,
        length_tolerance: r.get("length_tolerance")?,
        max_time_s: r.get("max_time_s")?,
        continuation: r.get("continuation")?,
        max_continuation_steps: r.get("max_continuation_steps")?,
        chord_steps: r.get("chord_steps")?,
        max_section_turn: r.get("max_section_turn")?,
        accept_unstable: r.get("accept_unstable")?,
        check_stability: r.get("check_stability")?,
    })
}

fn force_model_str(m: ForceModel) -> &'static str {
    match m {
        ForceModel::Free => "free",
        ForceModel::Orthogonal => "orthogonal",
    }
}

fn settings_state<'py>(py: Python<'py>, s: &EstimatorSettings) -> PyResult<Bound<'py, PyDict>> {
    let d = new_state(py)?;
    d.set_item("force_points", &s.force_points)?;
    d.set_item("sensor_sigma", s.sensor_sigma)?;
    d.set_item("actuator_sigma", s.actuator_sigma)?;
    d.set_item("force_prior_sigma", s.force_prior_sigma)?;
    d.set_item("force_model", force_model_str(s.force_model))?;
    d.set_item("sensor_mask", s.sensor_mask.clone())?;
    d.set_item("max_force", s.max_force)?;
    d.set_item("actuator_force_limits", s.actuator_force_limits)?;
    d.set_item("max_iterations", s.max_iterations)?;
    d.set_item("step_tolerance", s.step_tolerance)?;
    d.set_item("max_time_s", s.max_time_s)?;
    d.set_item("gradient_tolerance", s.gradient_tolerance)?;
    d.set_item("misfit_p_value", s.misfit_p_value)?;
    d.set_item("observability_threshold", s.observability_threshold)?;
    d.set_item("gross_misfit_chi2", s.gross_misfit_chi2)?;
    d.set_item("forward", options_state(py, &s.forward)?)?;
    Ok(d)
}

fn settings_from(py: Python<'_>, d: &Bound<'_, PyDict>) -> PyResult<EstimatorSettings> {
    let r = Reader::new(d, "EstimatorSettings")?;
    let force_model: String = r.get("force_model")?;
    let forward: Bound<'_, PyDict> = r.get("forward")?;
    Ok(EstimatorSettings {
        force_points: r.get("force_points")?,
        sensor_sigma: r.get("sensor_sigma")?,
        actuator_sigma: r.get("actuator_sigma")?,
        force_prior_sigma: r.get("force_prior_sigma")?,
        force_model: ForceModel::parse(&force_model).map_err(|e| map_error(py, e))?,
        sensor_mask: r.get("sensor_mask")?,
        max_force: r.get("max_force")?,
        actuator_force_limits: r.get("actuator_force_limits")?,
        max_iterations: r.get("max_iterations")?,
        step_tolerance: r.get("step_tolerance")?,
        max_time_s: r.get("max_time_s")?,
        gradient_tolerance: r.get("gradient_tolerance")?,
        misfit_p_value: r.get("misfit_p_value")?,
        observability_threshold: r.get("observability_threshold")?,
        gross_misfit_chi2: r.get("gross_misfit_chi2")?,
        forward: options_from(&forward)?,
    })
}

// --------------------------------------------------------------- estimator ----

/// `Estimator.__reduce__`.
pub(crate) fn reduce_estimator<'py>(
    py: Python<'py>,
    model: &Arc<ModelHandle>,
    settings: &EstimatorSettings,
) -> PyResult<Bound<'py, PyTuple>> {
    let f = py.import("rdsr._core")?.getattr("_estimator_from_state")?;
    let args = PyTuple::new(py, [model_object(py, model)?.into_any(), settings_state(py, settings)?.into_any()])?;
    PyTuple::new(py, [f, args.into_any()])
}

/// Rebuilds an estimator of `model` from its settings (`Estimator.__reduce__`).
#[pyfunction]
fn _estimator_from_state(
    py: Python<'_>,
    model: &Bound<'_, PyModel>,
    state: &Bound<'_, PyDict>,
) -> PyResult<PyEstimator> {
    guard(|| {
        let handle = Arc::clone(&model.get().model);
        let settings = settings_from(py, state)?;
        let estimator = Estimator::new(&handle, settings).map_err(|e| map_error(py, e))?;
        let settings = Arc::new(estimator.settings().clone());
        Ok(PyEstimator { model: handle, settings, estimator: Mutex::new(estimator) })
    })
}

// ---------------------------------------------------------------- estimate ----

fn status_from(r: &Reader<'_, '_>) -> PyResult<EstimateStatus> {
    let s: String = r.get("status")?;
    [
        EstimateStatus::Ok,
        EstimateStatus::Misfit,
        EstimateStatus::Unobservable,
        EstimateStatus::BoundActive,
        EstimateStatus::NotConverged,
    ]
    .into_iter()
    .find(|v| v.as_str() == s)
    .ok_or_else(|| r.invalid("status", &s))
}

fn start_from(r: &Reader<'_, '_>) -> PyResult<StartPoint> {
    let s: String = r.get("start")?;
    [StartPoint::Warm, StartPoint::ZeroForce, StartPoint::Previous]
        .into_iter()
        .find(|v| v.as_str() == s)
        .ok_or_else(|| r.invalid("start", &s))
}

fn estimate_state<'py>(py: Python<'py>, e: &Estimate) -> PyResult<Bound<'py, PyDict>> {
    let d = new_state(py)?;
    d.set_item("status", e.status.as_str())?;
    d.set_item("forces", arr3s(&e.forces))?;
    d.set_item("forces_local", arr3s(&e.forces_local))?;
    let c = &e.force_covariance;
    d.set_item("force_covariance", (c.nrows(), c.ncols(), c.as_slice().to_vec()))?;
    d.set_item("force_std_local", arr3s(&e.force_std_local))?;
    d.set_item("information_local", arr3s(&e.information_local))?;
    d.set_item("observability", e.observability.as_deref().map(arr3s))?;
    d.set_item("q", &e.q)?;
    d.set_item("u", &e.u)?;
    d.set_item("actuator_length_errors", &e.actuator_length_errors)?;
    d.set_item("sensor_residuals", &e.sensor_residuals)?;
    d.set_item("cost", e.cost)?;
    d.set_item("chi2", e.chi2)?;
    d.set_item("degrees_of_freedom", e.degrees_of_freedom)?;
    d.set_item("p_value", e.p_value)?;
    d.set_item("normalized_residuals", &e.normalized_residuals)?;
    d.set_item("worst_sensors", &e.worst_sensors)?;
    let dirs: Vec<Vec<[f64; 3]>> = e.unobservable_directions.iter().map(|v| arr3s(v)).collect();
    d.set_item("unobservable_directions", dirs)?;
    d.set_item("optimality", e.optimality)?;
    d.set_item("start", e.start.as_str())?;
    d.set_item("elapsed_s", e.elapsed_s)?;
    d.set_item("converged", e.converged)?;
    d.set_item("iterations", e.iterations)?;
    d.set_item("forward_report", report_state(py, &e.forward_report)?)?;
    d.set_item("parameters", &e.parameters)?;
    d.set_item("jacobian_fresh", e.jacobian_fresh)?;
    Ok(d)
}

fn estimate_from(d: &Bound<'_, PyDict>) -> PyResult<Estimate> {
    let r = Reader::new(d, "Estimate")?;
    let (nrows, ncols, data): (usize, usize, Vec<f64>) = r.get("force_covariance")?;
    if data.len() != nrows * ncols {
        return Err(r.invalid("force_covariance", format!("{nrows} x {ncols} with {} entries", data.len())));
    }
    let observability: Option<Vec<[f64; 3]>> = r.get("observability")?;
    let dirs: Vec<Vec<[f64; 3]>> = r.get("unobservable_directions")?;
    let report: Bound<'_, PyDict> = r.get("forward_report")?;
    Ok(Estimate {
        status: status_from(&r)?,
        forces: r.vec3s("forces")?,
        forces_local: r.vec3s("forces_local")?,
        force_covariance: DMatrix::from_vec(nrows, ncols, data),
        force_std_local: r.vec3s("force_std_local")?,
        information_local: r.vec3s("information_local")?,
        observability: observability.map(|v| v.into_iter().map(Vector3::from).collect()),
        q: r.get("q")?,
        u: r.get("u")?,
        actuator_length_errors: r.get("actuator_length_errors")?,
        sensor_residuals: r.get("sensor_residuals")?,
        cost: r.get("cost")?,
        chi2: r.get("chi2")?,
        degrees_of_freedom: r.get("degrees_of_freedom")?,
        p_value: r.get("p_value")?,
        normalized_residuals: r.get("normalized_residuals")?,
        worst_sensors: r.get("worst_sensors")?,
        unobservable_directions: dirs.into_iter().map(|v| v.into_iter().map(Vector3::from).collect()).collect(),
        optimality: r.get("optimality")?,
        start: start_from(&r)?,
        elapsed_s: r.get("elapsed_s")?,
        converged: r.get("converged")?,
        iterations: r.get("iterations")?,
        forward_report: report_from(&report)?,
        parameters: r.get("parameters")?,
        jacobian_fresh: r.get("jacobian_fresh")?,
    })
}

/// `Estimate.__reduce__`.
pub(crate) fn reduce_estimate<'py>(
    py: Python<'py>,
    model: &Arc<ModelHandle>,
    settings: &EstimatorSettings,
    estimate: &Estimate,
) -> PyResult<Bound<'py, PyTuple>> {
    let f = py.import("rdsr._core")?.getattr("_estimate_from_state")?;
    let args = PyTuple::new(
        py,
        [
            model_object(py, model)?.into_any(),
            settings_state(py, settings)?.into_any(),
            estimate_state(py, estimate)?.into_any(),
        ],
    )?;
    PyTuple::new(py, [f, args.into_any()])
}

/// Rebuilds an estimate of `model` from its estimator's settings and its fields
/// (`Estimate.__reduce__`).
#[pyfunction]
fn _estimate_from_state(
    py: Python<'_>,
    model: &Bound<'_, PyModel>,
    settings: &Bound<'_, PyDict>,
    state: &Bound<'_, PyDict>,
) -> PyResult<PyEstimate> {
    guard(|| {
        let handle = Arc::clone(&model.get().model);
        let settings = Arc::new(settings_from(py, settings)?);
        let estimate = estimate_from(state)?;
        Ok(PyEstimate { model: handle, settings, estimate, solution: OnceLock::new() })
    })
}
