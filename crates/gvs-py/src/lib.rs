//! `rdsr._core`: the Python extension module over `gvs-core`.
//!
//! This crate only converts and maps errors; every computation lives in
//! `gvs-core`. Conventions at the boundary:
//!
//! - every array argument is checked for shape and finiteness here, with a
//!   `ValueError` that names the argument and the expected shape;
//! - `gvs_core::Error` is mapped once ([`map_error`]): `RobotFile` ->
//!   `RobotFileError` (a `ValueError`), `InvalidArgument` -> `ValueError`,
//!   `NotConverged` -> `ConvergenceError` (a `RuntimeError`) with diagnostics;
//! - no panic reaches Python: every entry point runs inside [`guard`], which
//!   turns a panic into `RuntimeError("internal error in gvs-core: ...")`;
//! - solves and estimates release the GIL (`Python::detach`).
//!
//! Estimation (`Estimator`, `Tracker`, `Estimate`) lives in [`estimation`];
//! sensitivity ellipsoids, strain sensitivity and rod commands for a tip
//! position (`Sensitivity`, `Model.sensitivities`, `Model.command_for_position`)
//! in [`sensitivity`].
//!
//! Units are SI (m, N, N m, m/s^2, s) throughout; frames are global unless a
//! name or doc says otherwise.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::PathBuf;
use std::sync::{Arc, Mutex, TryLockError};

use gvs_core::kinematics::PointLoad;
use gvs_core::model::{Control, LinkKind, Routing};
use gvs_core::{Error as CoreError, LoadSpec, SolveOptions, Workspace};
use nalgebra::Vector3;
use numpy::ndarray::{Array2, Array3};
use numpy::{AllowTypeChange, IntoPyArray, PyArray1, PyArray2, PyArray3, PyArrayLikeDyn, PyUntypedArrayMethods};
use pyo3::create_exception;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple, PyWeakrefReference};

mod estimation;
mod identification;
mod pickling;
mod planning;
mod sensitivity;

create_exception!(
    rdsr._core,
    RobotFileError,
    PyValueError,
    "The robot file is invalid. Attributes: key (key path, e.g. 'links[0].length'), line (int or None)."
);
create_exception!(
    rdsr._core,
    ConvergenceError,
    PyRuntimeError,
    "The solver did not converge. Attributes: reason (str), iterations (int), residual_norm (float), \
     q (numpy (n,), last iterate), u (numpy (n_actuators,), N, last iterate), elapsed_s (float)."
);
create_exception!(
    rdsr._core,
    UnreachableError,
    PyValueError,
    "A planning target cannot be met inside the bounds. Attributes: reason (str), coordinates (list of str: \
     the coordinates left off, with the miss), active_bounds (list of str: the bounds holding the nearest \
     command), error (float, m), actuation (numpy (n_actuators,), nearest command), position (numpy (3,), m)."
);

// ------------------------------------------------------------------ guards ----

/// Runs `f`, turning a panic into a Python `RuntimeError`.
pub(crate) fn guard<T>(f: impl FnOnce() -> PyResult<T>) -> PyResult<T> {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(r) => r,
        Err(payload) => {
            let what = if let Some(s) = payload.downcast_ref::<&str>() {
                (*s).to_string()
            } else if let Some(s) = payload.downcast_ref::<String>() {
                s.clone()
            } else {
                "unknown panic payload".to_string()
            };
            Err(PyRuntimeError::new_err(format!("internal error in gvs-core: {what}")))
        }
    }
}

/// Maps a `gvs_core::Error` to its Python exception (the one place this is done).
pub(crate) fn map_error(py: Python<'_>, e: CoreError) -> PyErr {
    let message = e.to_string();
    match e {
        CoreError::RobotFile { key, line, .. } => {
            let err = RobotFileError::new_err(message);
            let v = err.value(py);
            let _ = v.setattr("key", key);
            let _ = v.setattr("line", line);
            err
        }
        CoreError::InvalidArgument { .. } => PyValueError::new_err(message),
        CoreError::NotConverged(f) => {
            let err = ConvergenceError::new_err(message);
            let v = err.value(py);
            let _ = v.setattr("reason", f.reason.clone());
            let _ = v.setattr("iterations", f.iterations);
            let _ = v.setattr("residual_norm", f.residual_norm);
            let _ = v.setattr("elapsed_s", f.elapsed_s);
            let _ = v.setattr("q", PyArray1::from_vec(py, f.q));
            let _ = v.setattr("u", PyArray1::from_vec(py, f.u));
            err
        }
        CoreError::EstimateNotConverged { reason, estimate } => {
            // The estimation bindings attach the estimate as a Python object; a
            // path that reaches here still raises ConvergenceError with diagnostics.
            let err = ConvergenceError::new_err(message);
            let v = err.value(py);
            let _ = v.setattr("reason", reason);
            let _ = v.setattr("iterations", estimate.iterations);
            let _ = v.setattr("residual_norm", f64::NAN);
            let _ = v.setattr("elapsed_s", estimate.elapsed_s);
            let _ = v.setattr("q", PyArray1::from_vec(py, estimate.q.clone()));
            let _ = v.setattr("u", PyArray1::from_vec(py, estimate.u.clone()));
            err
        }
        CoreError::Unreachable(u) => {
            let err = UnreachableError::new_err(message);
            let v = err.value(py);
            let _ = v.setattr("reason", u.reason.clone());
            let _ = v.setattr("coordinates", u.coordinates.clone());
            let _ = v.setattr("active_bounds", u.active_bounds.clone());
            let _ = v.setattr("error", u.error);
            let _ = v.setattr("actuation", PyArray1::from_vec(py, u.actuation.clone()));
            let _ = v.setattr("position", PyArray1::from_slice(py, u.position.as_slice()));
            err
        }
        // `Error` is non-exhaustive: a future variant is still a Python error.
        _ => PyRuntimeError::new_err(message),
    }
}

// ------------------------------------------------------------- conversions ----

pub(crate) fn shape_str(shape: &[usize]) -> String {
    match shape {
        [n] => format!("({n},)"),
        _ => format!("({})", shape.iter().map(|d| d.to_string()).collect::<Vec<_>>().join(", ")),
    }
}

/// Extracts a float vector of exactly `expected` entries (`None`: any length),
/// finite, from anything numpy can turn into a 1-D float array.
pub(crate) fn vector(name: &str, obj: &Bound<'_, PyAny>, expected: Option<usize>) -> PyResult<Vec<f64>> {
    let want = match expected {
        Some(n) => format!("({n},)"),
        None => "(k,)".to_string(),
    };
    let arr: PyArrayLikeDyn<'_, f64, AllowTypeChange> = obj.extract().map_err(|e: PyErr| {
        PyValueError::new_err(format!("{name}: expected an array of floats of shape {want}: {e}"))
    })?;
    let shape = arr.shape();
    if shape.len() != 1 || expected.is_some_and(|n| shape[0] != n) {
        return Err(PyValueError::new_err(format!("{name}: expected shape {want}, got {}", shape_str(shape))));
    }
    let v: Vec<f64> = arr.as_array().iter().copied().collect();
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        return Err(PyValueError::new_err(format!("{name}: entry {i} is not finite ({})", v[i])));
    }
    Ok(v)
}

pub(crate) fn vector3(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<Vector3<f64>> {
    let v = vector(name, obj, Some(3))?;
    Ok(Vector3::new(v[0], v[1], v[2]))
}

/// Rows of a float array of shape `(k, ncols)`; with `finite`, every entry must be
/// finite (else the error names the row and column).
pub(crate) fn matrix_rows(name: &str, obj: &Bound<'_, PyAny>, ncols: usize, finite: bool) -> PyResult<Vec<Vec<f64>>> {
    let arr: PyArrayLikeDyn<'_, f64, AllowTypeChange> = obj.extract().map_err(|e: PyErr| {
        PyValueError::new_err(format!("{name}: expected an array of floats of shape (k, {ncols}): {e}"))
    })?;
    let shape = arr.shape();
    if shape.len() != 2 || shape[1] != ncols {
        return Err(PyValueError::new_err(format!("{name}: expected shape (k, {ncols}), got {}", shape_str(shape))));
    }
    let a = arr.as_array();
    let rows: Vec<Vec<f64>> = a.outer_iter().map(|r| r.iter().copied().collect()).collect();
    if finite {
        for (i, r) in rows.iter().enumerate() {
            if let Some(j) = r.iter().position(|x| !x.is_finite()) {
                return Err(PyValueError::new_err(format!("{name}[{i}, {j}]: not finite ({})", r[j])));
            }
        }
    }
    Ok(rows)
}

/// The solver options of `solve` and `solve_many`, each checked.
fn solve_options(
    max_iterations: Option<usize>,
    max_time_s: Option<f64>,
    max_section_turn: Option<f64>,
) -> PyResult<SolveOptions> {
    let mut opts = SolveOptions::default();
    if let Some(n) = max_iterations {
        if n == 0 {
            return Err(PyValueError::new_err("max_iterations: must be >= 1, got 0"));
        }
        opts.max_iterations = n;
    }
    if let Some(t) = max_time_s {
        if !(t.is_finite() && t > 0.0) {
            return Err(PyValueError::new_err(format!("max_time_s: must be a finite number > 0, got {t}")));
        }
        opts.max_time_s = t;
    }
    if let Some(t) = max_section_turn {
        if t.is_nan() || t <= 0.0 {
            return Err(PyValueError::new_err(format!(
                "max_section_turn: must be an angle > 0 in rad (or inf), got {t}"
            )));
        }
        opts.max_section_turn = t;
    }
    Ok(opts)
}

/// A batch entry: the result, or its error as an exception object with
/// `row` set (with `return_errors`), or the first error raised.
pub(crate) fn batch_entry(
    py: Python<'_>,
    row: usize,
    result: PyResult<Py<PyAny>>,
    return_errors: bool,
) -> PyResult<Py<PyAny>> {
    match result {
        Ok(v) => Ok(v),
        Err(err) => {
            let _ = err.value(py).setattr("row", row);
            if return_errors {
                Ok(err.into_value(py).into_any())
            } else {
                Err(err)
            }
        }
    }
}

fn finite_scalar(name: &str, v: f64) -> PyResult<f64> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(PyValueError::new_err(format!("{name}: must be a finite number, got {v}")))
    }
}

/// Point loads given as (at_m, force (3,), moment (3,)) tuples, global frame.
pub(crate) fn load_specs(loads: &[Bound<'_, PyAny>]) -> PyResult<Vec<LoadSpec>> {
    let mut specs = Vec::with_capacity(loads.len());
    for (i, l) in loads.iter().enumerate() {
        let (at, force, moment): (f64, Bound<'_, PyAny>, Bound<'_, PyAny>) = l.extract().map_err(|e: PyErr| {
            PyValueError::new_err(format!("loads[{i}]: expected a tuple (at_m, force (3,), moment (3,)): {e}"))
        })?;
        let at = finite_scalar(&format!("loads[{i}].at"), at)?;
        let force = vector3(&format!("loads[{i}].force"), &force)?;
        let moment = vector3(&format!("loads[{i}].moment"), &moment)?;
        specs.push(LoadSpec { at, force, moment });
    }
    Ok(specs)
}

/// The loads' points on the model's backbone (`loads[i].at` outside it is a
/// `ValueError` naming the entry).
pub(crate) fn point_loads(model: &gvs_core::Model, loads: &[LoadSpec]) -> PyResult<Vec<PointLoad>> {
    loads
        .iter()
        .enumerate()
        .map(|(i, l)| {
            PointLoad::at(model, l.at, l.force, l.moment).map_err(|_| {
                PyValueError::new_err(format!(
                    "loads[{i}].at: arc length {} m lies outside the backbone [0, {}] m",
                    l.at, model.length
                ))
            })
        })
        .collect()
}

/// `k x 3` rows as a numpy array.
fn rows<'py>(py: Python<'py>, v: &[[f64; 3]]) -> Bound<'py, PyArray2<f64>> {
    let data: Vec<f64> = v.iter().flatten().copied().collect();
    Array2::from_shape_vec((v.len(), 3), data).expect("k x 3").into_pyarray(py)
}

/// Local offsets `d(X)` (m, k x 3) of a routing at the arc lengths `X`.
fn offsets<'py>(py: Python<'py>, routing: &Routing, xs: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let xs = vector("X", xs, None)?;
    let d: Vec<[f64; 3]> = xs
        .iter()
        .map(|&x| {
            let (d, _) = routing.offset(x);
            [d[0], d[1], d[2]]
        })
        .collect();
    Ok(rows(py, &d))
}

fn spans<'py>(py: Python<'py>, v: impl Iterator<Item = (f64, f64)>) -> Bound<'py, PyArray2<f64>> {
    let v: Vec<(f64, f64)> = v.collect();
    Array2::from_shape_fn((v.len(), 2), |(k, c)| if c == 0 { v[k].0 } else { v[k].1 }).into_pyarray(py)
}

fn index(name: &str, i: i64, n: usize) -> PyResult<usize> {
    if i < 0 || i as usize >= n {
        return Err(PyValueError::new_err(format!("{name}: expected an index in [0, {n}), got {i}")));
    }
    Ok(i as usize)
}

// ------------------------------------------------------------------- Model ----

/// `gvs_core::Limits` from a dict of field name to int (missing fields keep their defaults).
fn model_limits(d: Option<&Bound<'_, PyDict>>) -> PyResult<gvs_core::Limits> {
    let mut limits = gvs_core::Limits::default();
    for (k, v) in d.into_iter().flat_map(|d| d.iter()) {
        let name: String =
            k.extract().map_err(|_| PyValueError::new_err(format!("limits: keys must be str, got {k}")))?;
        let value: usize = v
            .extract()
            .map_err(|_| PyValueError::new_err(format!("limits[{name:?}]: expected an int >= 0, got {v}")))?;
        if !limits.set(&name, value) {
            return Err(PyValueError::new_err(format!(
                "limits: unknown key {name:?}; expected one of {:?}",
                gvs_core::Limits::FIELD_NAMES
            )));
        }
    }
    Ok(limits)
}

/// The basis of a model in words: per soft link its active strain components
/// with their orders and its Magnus intervals (with the step's order when it
/// is the sixth-order one), then the number of coordinates, e.g.
/// `"module1: bend_y 3, bend_z 3, elongation 0, 8 intervals; ...; 18 DOF"` or
/// `"module1: torsion 7, ..., 12 sixth-order intervals; ...; 96 DOF"`.
pub(crate) fn basis_description(model: &gvs_core::Model) -> String {
    let mut parts = Vec::new();
    let step = match model.magnus_order() {
        gvs_core::model::MagnusOrder::Fourth => "",
        gvs_core::model::MagnusOrder::Sixth => " sixth-order",
    };
    for (name, orders, intervals) in strain_orders(model) {
        let comps: Vec<String> = orders.iter().map(|(c, o)| format!("{c} {o}")).collect();
        parts.push(format!("{name}: {}, {intervals}{step} intervals", comps.join(", ")));
    }
    parts.push(format!("{} DOF", model.n_dof));
    parts.join("; ")
}

/// A soft link's name, its active strain components with their orders, its intervals.
type LinkBasis = (String, Vec<(&'static str, usize)>, usize);

/// Per soft link: its name, (component, order) of each active strain component
/// in the order torsion, bend_y, bend_z, elongation, shear_y, shear_z, and its
/// Magnus intervals.
fn strain_orders(model: &gvs_core::Model) -> Vec<LinkBasis> {
    model
        .links
        .iter()
        .filter_map(|l| match &l.kind {
            LinkKind::Soft(soft) => {
                let orders = gvs_core::basis::COMPONENT_NAMES
                    .iter()
                    .zip(soft.basis.orders)
                    .filter_map(|(c, o)| o.map(|o| (*c, o)))
                    .collect();
                Some((l.name.clone(), orders, soft.intervals))
            }
            LinkKind::Rigid(_) => None,
        })
        .collect()
}

/// The robot file `text` (TOML) with the basis of every soft link replaced:
/// `strain` maps component names (torsion, bend_y, bend_z, elongation,
/// shear_y, shear_z) to polynomial orders (absent = inactive), `intervals` is
/// the number of Magnus intervals per soft link and `magnus_order` the order
/// of their Magnus step (4 or 6). Everything else is kept; the result has no
/// comments. Component names and the order are checked when a model is built.
#[pyfunction]
#[pyo3(signature = (text, strain, intervals, magnus_order = 4))]
fn robot_file_with_basis(
    py: Python<'_>,
    text: &str,
    strain: std::collections::BTreeMap<String, usize>,
    intervals: usize,
    magnus_order: usize,
) -> PyResult<String> {
    guard(|| {
        let basis = gvs_core::robot_file::BasisChoice { strain, intervals, magnus_order };
        gvs_core::robot_file::with_basis(text, &basis).map_err(|e| map_error(py, e))
    })
}

/// The default size limits of a model (`gvs_core::Limits`): dict of field name to int.
#[pyfunction]
fn default_limits() -> Vec<(&'static str, usize)> {
    let d = gvs_core::Limits::default();
    gvs_core::Limits::FIELD_NAMES.iter().map(|n| (*n, d.get(n).unwrap_or(0))).collect()
}

/// A robot model built from a robot file (TOML; schema in
/// crates/gvs-core/src/robot_file.rs). Immutable; safe to share between threads.
/// A model with the robot file it was built from, kept so that the model can be
/// pickled (rebuilt from the same text and limits, hence bitwise the same model).
pub(crate) struct ModelHandle {
    /// The model.
    pub(crate) core: gvs_core::Model,
    /// The robot file text (TOML).
    pub(crate) text: String,
    /// The size limits it was parsed with.
    pub(crate) limits: gvs_core::Limits,
    /// A weak reference to the live Python `Model` over this handle, if any:
    /// solutions and estimates pickle that one object (see [`PyModel::object`]).
    object: Mutex<Option<Py<PyWeakrefReference>>>,
}

impl std::ops::Deref for ModelHandle {
    type Target = gvs_core::Model;
    fn deref(&self) -> &gvs_core::Model {
        &self.core
    }
}

#[pyclass(module = "rdsr._core", name = "Model", frozen, weakref)]
pub(crate) struct PyModel {
    pub(crate) model: Arc<ModelHandle>,
    /// A reusable solver workspace; a concurrent solve that finds it busy uses a fresh one.
    workspace: Mutex<Workspace>,
}

impl PyModel {
    /// A new Python model over `model` (built from `text` with `limits`).
    fn wrap<'py>(
        py: Python<'py>,
        model: gvs_core::Model,
        text: String,
        limits: gvs_core::Limits,
    ) -> PyResult<Bound<'py, Self>> {
        let handle = Arc::new(ModelHandle { core: model, text, limits, object: Mutex::new(None) });
        Self::object(py, &handle)
    }

    /// The live Python model over `handle`, or a new one (registered as the
    /// handle's live model) when there is none.
    pub(crate) fn object<'py>(py: Python<'py>, handle: &Arc<ModelHandle>) -> PyResult<Bound<'py, Self>> {
        let mut slot = handle.object.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(obj) = slot.as_ref().and_then(|w| w.bind(py).upgrade()) {
            if let Ok(model) = obj.cast_into::<Self>() {
                return Ok(model);
            }
        }
        let workspace = Mutex::new(Workspace::new(&handle.core));
        let model = Bound::new(py, Self { model: Arc::clone(handle), workspace })?;
        *slot = Some(PyWeakrefReference::new(model.as_any())?.unbind());
        Ok(model)
    }

    /// Parses `text` with `limits` (a dict or None) into a new Python model.
    pub(crate) fn from_toml_text<'py>(
        py: Python<'py>,
        text: &str,
        limits: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Bound<'py, Self>> {
        let limits = model_limits(limits)?;
        let model = guard(|| gvs_core::Model::from_toml_str_with_limits(text, &limits).map_err(|e| map_error(py, e)))?;
        Self::wrap(py, model, text.to_owned(), limits)
    }
}

#[pymethods]
impl PyModel {
    /// Parses and validates a robot file given as TOML text. `limits`: size
    /// limits overriding `default_limits()` (dict of field name to int).
    #[staticmethod]
    #[pyo3(signature = (text, limits = None))]
    fn from_toml_str<'py>(
        py: Python<'py>,
        text: &str,
        limits: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Bound<'py, Self>> {
        Self::from_toml_text(py, text, limits)
    }

    /// Reads, parses and validates a robot file (TOML) at `path`; text that is
    /// not UTF-8 is a `RobotFileError` naming the file. `limits` as in `from_toml_str`.
    #[staticmethod]
    #[pyo3(signature = (path, limits = None))]
    fn from_toml<'py>(
        py: Python<'py>,
        path: PathBuf,
        limits: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Bound<'py, Self>> {
        let limits = model_limits(limits)?;
        let (model, text) = guard(|| {
            let bytes = std::fs::read(&path)?;
            let model = gvs_core::Model::from_toml_bytes_with_limits(&bytes, &path.display().to_string(), &limits)
                .map_err(|e| map_error(py, e))?;
            // The core accepted the file, so it is UTF-8.
            Ok((model, String::from_utf8_lossy(&bytes).into_owned()))
        })?;
        Self::wrap(py, model, text, limits)
    }

    /// Pickling: the robot file text and size limits (see `pickling`).
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        pickling::reduce_model(py, &self.model)
    }

    /// Robot name.
    #[getter]
    fn name(&self) -> String {
        self.model.name.clone()
    }

    /// Number of generalised (strain) coordinates.
    #[getter]
    fn n_dof(&self) -> usize {
        self.model.n_dof
    }

    /// Actuator names, in model order.
    #[getter]
    fn actuator_names(&self) -> Vec<String> {
        self.model.actuators.iter().map(|a| a.name.clone()).collect()
    }

    /// Sensor names, in model order.
    #[getter]
    fn sensor_names(&self) -> Vec<String> {
        self.model.sensors.iter().map(|s| s.name.clone()).collect()
    }

    /// For each actuator, "length" (length-controlled: actuation is a length
    /// change in m) or "force" (force-controlled: actuation is a tension in N).
    #[getter]
    fn actuator_controls(&self) -> Vec<&'static str> {
        self.model
            .actuators
            .iter()
            .map(|a| match a.control {
                Control::Length => "length",
                Control::Force => "force",
            })
            .collect()
    }

    /// Nominal (straight-arm) absolute actuator length readings, m.
    #[getter]
    fn actuator_nominal_lengths<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, self.model.actuators.iter().map(|a| a.nominal_length).collect())
    }

    /// Backbone arc length, m.
    #[getter]
    fn length(&self) -> f64 {
        self.model.length
    }

    /// Gravitational acceleration from the robot file, m/s^2, global frame, shape (3,).
    #[getter]
    fn gravity<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.model.gravity.as_slice())
    }

    /// Absolute rod readings (m, one per actuator) to length changes (m):
    /// reading minus nominal length.
    fn actuation_from_rod_lengths<'py>(
        &self,
        py: Python<'py>,
        lengths: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        guard(|| {
            let l = vector("lengths", lengths, Some(self.model.actuators.len()))?;
            let a = self.model.actuation_from_rod_lengths(&l).map_err(|e| map_error(py, e))?;
            Ok(PyArray1::from_vec(py, a))
        })
    }

    /// Forward statics.
    ///
    /// actuation: (n_actuators,), per actuator the length change (m) of a
    /// length-controlled one or the tension (N) of a force-controlled one.
    /// loads: list of (at_m, force (3,) N, moment (3,) N m), global frame.
    /// gravity: (3,) m/s^2 global, None = the robot file's.
    /// start: a StaticSolution of this model to warm-start from.
    /// max_iterations: Newton iterations per attempt (default 60).
    /// max_time_s: wall-time cap, s (default 2).
    /// max_section_turn: largest rotation of any section by one solver step, rad
    /// (default 0.5); a larger step makes the solver continue in load from its start.
    /// Raises ConvergenceError (with diagnostics) if the solver does not find a
    /// stable equilibrium connected to its start.
    #[pyo3(signature = (actuation, loads, gravity=None, start=None, max_iterations=None, max_time_s=None, max_section_turn=None))]
    #[allow(clippy::too_many_arguments)]
    fn solve<'py>(
        &self,
        py: Python<'py>,
        actuation: &Bound<'py, PyAny>,
        loads: Vec<Bound<'py, PyAny>>,
        gravity: Option<&Bound<'py, PyAny>>,
        start: Option<Bound<'py, PyStaticSolution>>,
        max_iterations: Option<usize>,
        max_time_s: Option<f64>,
        max_section_turn: Option<f64>,
    ) -> PyResult<PyStaticSolution> {
        guard(|| {
            let model = &self.model;
            let actuation = vector("actuation", actuation, Some(model.actuators.len()))?;
            let specs = load_specs(&loads)?;
            let gravity = gravity.map(|g| vector3("gravity", g)).transpose()?;
            let opts = solve_options(max_iterations, max_time_s, max_section_turn)?;
            let start_sol = start.as_ref().map(|s| &s.get().solution);
            if let Some(s) = start_sol {
                if s.model_name != model.name || s.q.len() != model.n_dof {
                    return Err(PyValueError::new_err(format!(
                        "start: a solution of model {:?} with {} coordinates cannot start a solve of {:?} with {}",
                        s.model_name,
                        s.q.len(),
                        model.name,
                        model.n_dof
                    )));
                }
            }
            let workspace = &self.workspace;
            let result = py.detach(|| {
                guard_core(|| match workspace.try_lock() {
                    Ok(mut ws) => model.solve_with(&mut ws, &actuation, &specs, gravity, start_sol, &opts),
                    Err(TryLockError::WouldBlock) | Err(TryLockError::Poisoned(_)) => {
                        model.solve(&actuation, &specs, gravity, start_sol, &opts)
                    }
                })
            });
            match result {
                Ok(Ok(solution)) => Ok(PyStaticSolution::new(model, solution, specs, actuation)),
                Ok(Err(e)) => Err(map_error(py, e)),
                Err(what) => Err(PyRuntimeError::new_err(format!("internal error in gvs-core: {what}"))),
            }
        })
    }

    /// Forward statics of many problems at once, on every core, the GIL released
    /// once for the batch. Each row is solved from the straight arm exactly as
    /// `solve(actuations[i], loads[i], gravity)` without a start (bitwise the same
    /// result). actuations: (k, n_actuators). loads: k lists of (at_m, force (3,) N,
    /// moment (3,) N m), global frame. gravity, max_iterations, max_time_s (per
    /// row), max_section_turn: as in `solve`. Returns k entries in row order: a
    /// StaticSolution, or with return_errors=True the row's exception (its `row`
    /// attribute set); without it the first failed row's error is raised (with `row`).
    #[pyo3(signature = (actuations, loads, gravity=None, max_iterations=None, max_time_s=None,
                        max_section_turn=None, return_errors=false))]
    #[allow(clippy::too_many_arguments)]
    fn solve_many<'py>(
        &self,
        py: Python<'py>,
        actuations: &Bound<'py, PyAny>,
        loads: Vec<Vec<Bound<'py, PyAny>>>,
        gravity: Option<&Bound<'py, PyAny>>,
        max_iterations: Option<usize>,
        max_time_s: Option<f64>,
        max_section_turn: Option<f64>,
        return_errors: bool,
    ) -> PyResult<Vec<Py<PyAny>>> {
        guard(|| {
            let model = &self.model;
            let acts = matrix_rows("actuations", actuations, model.actuators.len(), true)?;
            if loads.len() != acts.len() {
                return Err(PyValueError::new_err(format!(
                    "loads: expected {} lists (one per row of actuations), got {}",
                    acts.len(),
                    loads.len()
                )));
            }
            let specs = loads
                .iter()
                .enumerate()
                .map(|(i, l)| load_specs(l).map_err(|e| PyValueError::new_err(format!("loads[{i}]: {}", e.value(py)))))
                .collect::<PyResult<Vec<_>>>()?;
            let gravity = gravity.map(|g| vector3("gravity", g)).transpose()?;
            let opts = solve_options(max_iterations, max_time_s, max_section_turn)?;
            let jobs: Vec<gvs_core::batch::SolveJob<'_>> = acts
                .iter()
                .zip(&specs)
                .map(|(a, l)| gvs_core::batch::SolveJob { actuation: a, loads: l, gravity })
                .collect();
            let core: &gvs_core::Model = model;
            let results = py
                .detach(|| guard_core(|| core.solve_many(&jobs, &opts)))
                .map_err(|what| PyRuntimeError::new_err(format!("internal error in gvs-core: {what}")))?;
            results
                .into_iter()
                .zip(specs.into_iter().zip(acts))
                .enumerate()
                .map(|(i, (r, (l, a)))| {
                    let r = r
                        .map_err(|e| map_error(py, e))
                        .and_then(|sol| Ok(Py::new(py, PyStaticSolution::new(model, sol, l, a))?.into_any()));
                    batch_entry(py, i, r, return_errors)
                })
                .collect()
        })
    }

    // ------------------------------------------------------ geometry ----

    /// The links in chain order: (name, "soft" or "rigid", start arc length m, length m).
    #[getter]
    fn links(&self) -> Vec<(String, &'static str, f64, f64)> {
        self.model
            .links
            .iter()
            .map(|l| {
                let kind = match l.kind {
                    LinkKind::Soft(_) => "soft",
                    LinkKind::Rigid(_) => "rigid",
                };
                (l.name.clone(), kind, l.start, l.length)
            })
            .collect()
    }

    /// The strain basis in words (per soft link: components, orders,
    /// intervals; then the number of coordinates).
    #[getter]
    fn basis(&self) -> String {
        basis_description(&self.model)
    }

    /// Per soft link: (name, {component: order} of the active strain
    /// components, Magnus intervals).
    #[getter]
    fn strain_orders(&self) -> Vec<(String, std::collections::BTreeMap<&'static str, usize>, usize)> {
        strain_orders(&self.model).into_iter().map(|(n, o, i)| (n, o.into_iter().collect(), i)).collect()
    }

    /// Start and end arc lengths of each actuator along the backbone, m, shape (n_actuators, 2).
    #[getter]
    fn actuator_spans<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        spans(py, self.model.actuators.iter().map(|a| (a.start, a.end)))
    }

    /// Start and end arc lengths of each sensor piece along the backbone, m, shape (n_sensors, 2).
    #[getter]
    fn sensor_spans<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        spans(py, self.model.sensors.iter().map(|s| (s.start, s.end)))
    }

    /// Local offset d(X) = [0, r cos(theta), r sin(theta)] (m, body frame) of
    /// actuator `index` at the backbone arc lengths `X` (m, shape (k,)); shape (k, 3).
    #[allow(non_snake_case)]
    fn actuator_offsets<'py>(
        &self,
        py: Python<'py>,
        index: i64,
        X: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        guard(|| {
            let i = crate::index("index", index, self.model.actuators.len())?;
            offsets(py, &self.model.actuators[i].routing, X)
        })
    }

    /// Local offset d(X) (m, body frame) of sensor piece `index` at the arc
    /// lengths `X` (m, shape (k,)); shape (k, 3).
    #[allow(non_snake_case)]
    fn sensor_offsets<'py>(
        &self,
        py: Python<'py>,
        index: i64,
        X: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        guard(|| {
            let i = crate::index("index", index, self.model.sensors.len())?;
            offsets(py, &self.model.sensors[i].routing, X)
        })
    }

    // --------------------------------------------------- sensitivity ----

    /// Sensitivity ellipsoids (docs/method.md section 6) of `solution` (a
    /// StaticSolution of this model; its own loads and gravity are used) at
    /// the arc lengths `at` (m, shape (k,)), for `variant` ("paper", "locked",
    /// "exact") in `frame` ("local", "global"); a list of k Sensitivity.
    fn sensitivities(
        &self,
        py: Python<'_>,
        solution: &Bound<'_, PyStaticSolution>,
        at: &Bound<'_, PyAny>,
        variant: &str,
        frame: &str,
    ) -> PyResult<Vec<sensitivity::PySensitivity>> {
        sensitivity::sensitivities(py, &self.model, solution.get(), at, variant, frame)
    }

    /// Strain sensitivity dS (M12), m: the 2-norm of the change of the sensor
    /// length changes when `force` (N, shape (3,), in `frame`; a local force is
    /// turned into the global frame at the solution and then held fixed) is
    /// added at arc length `at` (m) to `solution`'s loads, by a nonlinear
    /// forward solve warm-started from `solution`.
    fn strain_sensitivity(
        &self,
        py: Python<'_>,
        solution: &Bound<'_, PyStaticSolution>,
        at: f64,
        force: &Bound<'_, PyAny>,
        frame: &str,
    ) -> PyResult<f64> {
        sensitivity::strain_sensitivity(py, &self.model, solution.get(), at, force, frame)
    }

    /// dS (m) for a force of `magnitude` (N) turning in the plane of `e1`, `e2`
    /// (shape (3,) each, in `frame`) at arc length `at` (m), at the angles
    /// 2 pi k / n: (angles rad (n,), forces N (n, 3), dS m (n,), iterations).
    #[allow(clippy::too_many_arguments)]
    fn sweep_direction<'py>(
        &self,
        py: Python<'py>,
        solution: &Bound<'py, PyStaticSolution>,
        at: f64,
        e1: &Bound<'py, PyAny>,
        e2: &Bound<'py, PyAny>,
        magnitude: f64,
        n: usize,
        frame: &str,
    ) -> PyResult<sensitivity::SweepOut<'py>> {
        sensitivity::sweep_direction(py, &self.model, solution.get(), at, e1, e2, magnitude, n, frame)
    }

    /// dS (m) for a force along `direction` (shape (3,), in `frame`) growing
    /// from 0 to `max_force` (N) in n >= 2 steps at arc length `at` (m):
    /// (magnitudes N (n,), forces N (n, 3), dS m (n,), iterations).
    #[allow(clippy::too_many_arguments)]
    fn sweep_magnitude<'py>(
        &self,
        py: Python<'py>,
        solution: &Bound<'py, PyStaticSolution>,
        at: f64,
        direction: &Bound<'py, PyAny>,
        max_force: f64,
        n: usize,
        frame: &str,
    ) -> PyResult<sensitivity::SweepOut<'py>> {
        sensitivity::sweep_magnitude(py, &self.model, solution.get(), at, direction, max_force, n, frame)
    }

    /// Inverse statics: the length-controlled actuation that brings the point
    /// at arc length `at` (m) to `target` (m, global, shape (3,)) under
    /// `loads` ((at_m, force N, moment N m) tuples, global) and `gravity`
    /// (None = the robot file's), starting from and pulled towards `start`
    /// (one value per actuator; None = zeros). Returns (actuation (n_actuators,),
    /// reached position m (3,), error m, iterations, converged).
    #[pyo3(signature = (at, target, loads, gravity=None, start=None, tolerance=None, max_iterations=None))]
    #[allow(clippy::too_many_arguments)]
    fn command_for_position<'py>(
        &self,
        py: Python<'py>,
        at: f64,
        target: &Bound<'py, PyAny>,
        loads: Vec<Bound<'py, PyAny>>,
        gravity: Option<&Bound<'py, PyAny>>,
        start: Option<&Bound<'py, PyAny>>,
        tolerance: Option<f64>,
        max_iterations: Option<usize>,
    ) -> PyResult<sensitivity::CommandOut<'py>> {
        let specs = guard(|| load_specs(&loads))?;
        sensitivity::command(py, &self.model, at, target, &specs, gravity, start, tolerance, max_iterations)
    }

    /// Configuration planning over `targets` ((k, 3), m, global): one dict per
    /// point (`reached`, `actuation`, `position`, metrics, `status`; or
    /// `reason`, `coordinates`, `active_bounds` when not reached). `options`
    /// holds the `gvs_core::planning::PlanSettings` fields by name (bounds as
    /// arrays, `objective` a dict with at, direction, variant, sense).
    #[pyo3(signature = (targets, loads, options, gravity=None, start=None))]
    fn plan_path<'py>(
        &self,
        py: Python<'py>,
        targets: &Bound<'py, PyAny>,
        loads: Vec<Bound<'py, PyAny>>,
        options: &Bound<'py, PyDict>,
        gravity: Option<&Bound<'py, PyAny>>,
        start: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Vec<Bound<'py, PyDict>>> {
        let specs = guard(|| load_specs(&loads))?;
        planning::path(py, &self.model, targets, &specs, gravity, start, options)
    }

    fn __repr__(&self) -> String {
        format!(
            "Model(name={:?}, n_dof={}, actuators={}, sensors={}, length={} m)",
            self.model.name,
            self.model.n_dof,
            self.model.actuators.len(),
            self.model.sensors.len(),
            self.model.length
        )
    }
}

/// As [`guard`] for code that runs without the GIL: returns the panic message.
pub(crate) fn guard_core<T>(f: impl FnOnce() -> T) -> Result<T, String> {
    catch_unwind(AssertUnwindSafe(f)).map_err(|payload| {
        if let Some(s) = payload.downcast_ref::<&str>() {
            (*s).to_string()
        } else if let Some(s) = payload.downcast_ref::<String>() {
            s.clone()
        } else {
            "unknown panic payload".to_string()
        }
    })
}

// ---------------------------------------------------------- StaticSolution ----

/// The converged result of a forward solve (a failed solve raises
/// ConvergenceError instead). Keeps the point loads and the actuation it was
/// solved with, so that sensitivity analyses need not be given them again.
#[pyclass(module = "rdsr._core", name = "StaticSolution", frozen)]
pub(crate) struct PyStaticSolution {
    pub(crate) model: Arc<ModelHandle>,
    pub(crate) solution: gvs_core::StaticSolution,
    /// The point loads (global frame) the solution is in equilibrium with.
    pub(crate) loads: Vec<LoadSpec>,
    /// One value per actuator: the length change (m) of a length-controlled
    /// actuator, the tension (N) of a force-controlled one.
    pub(crate) actuation: Vec<f64>,
}

impl PyStaticSolution {
    pub(crate) fn new(
        model: &Arc<ModelHandle>,
        solution: gvs_core::StaticSolution,
        loads: Vec<LoadSpec>,
        actuation: Vec<f64>,
    ) -> Self {
        Self { model: Arc::clone(model), solution, loads, actuation }
    }

    fn arc_lengths(&self, name: &str, xs: &Bound<'_, PyAny>) -> PyResult<Vec<f64>> {
        let xs = vector(name, xs, None)?;
        for (i, &x) in xs.iter().enumerate() {
            self.check_arc_length(&format!("{name}[{i}]"), x)?;
        }
        Ok(xs)
    }

    fn check_arc_length(&self, name: &str, x: f64) -> PyResult<()> {
        let l = self.model.length;
        let tol = 1e-12 * l.max(1.0);
        if !x.is_finite() || x < -tol || x > l + tol {
            return Err(PyValueError::new_err(format!(
                "{name}: arc length {x} m lies outside the backbone [0, {l}] m"
            )));
        }
        Ok(())
    }
}

#[pymethods]
impl PyStaticSolution {
    /// Generalised coordinates, shape (n_dof,).
    #[getter]
    fn q<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.solution.q)
    }

    /// Actuator forces, N, tension positive (a pushing rod is negative), shape (n_actuators,).
    #[getter]
    fn u<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.solution.u)
    }

    /// Actuator length changes, m, shape (n_actuators,).
    #[getter]
    fn actuator_lengths<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.solution.actuator_lengths)
    }

    /// Sensor length changes, m, shape (n_sensors,).
    #[getter]
    fn sensor_lengths<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.solution.sensor_lengths)
    }

    /// Gravity used, m/s^2, global frame, shape (3,).
    #[getter]
    fn gravity<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.solution.gravity.as_slice())
    }

    /// The strain basis of the model it was solved on, in words (see `Model.basis`).
    #[getter]
    fn basis(&self) -> String {
        basis_description(&self.model)
    }

    /// Always True: a solve that does not converge raises ConvergenceError.
    #[getter]
    fn converged(&self) -> bool {
        true
    }

    /// Newton/LM iterations over all attempts and continuation steps.
    #[getter]
    fn iterations(&self) -> usize {
        self.solution.report.iterations
    }

    /// Final scaled residual norm.
    #[getter]
    fn residual_norm(&self) -> f64 {
        self.solution.report.residual_norm
    }

    /// Load-continuation steps taken (0 when the direct solve converged).
    #[getter]
    fn continuation_steps(&self) -> usize {
        self.solution.report.continuation_steps
    }

    /// Always True for a returned solution: the tangent stiffness is positive
    /// definite on the null space of the length constraints (a solve that finds
    /// no stable equilibrium connected to its start raises ConvergenceError).
    #[getter]
    fn stable(&self) -> bool {
        self.solution.report.stable
    }

    /// Smallest eigenvalue of the tangent stiffness projected on the null space
    /// of the length constraints (units of the generalised stiffness K).
    #[getter]
    fn min_projected_eigenvalue(&self) -> f64 {
        self.solution.report.min_projected_eigenvalue
    }

    /// Largest rotation of any section by one accepted solver step, rad.
    #[getter]
    fn max_step_turn(&self) -> f64 {
        self.solution.report.max_step_turn
    }

    /// Wall time of the solve measured inside gvs-core, s.
    #[getter]
    fn solve_time_s(&self) -> f64 {
        self.solution.report.elapsed_s
    }

    /// Name of the model this solution belongs to.
    #[getter]
    fn model_name(&self) -> String {
        self.solution.model_name.clone()
    }

    /// The point loads the solution was solved with (for an estimate's
    /// solution: the estimated forces at its force points), as
    /// (at_m, force (3,) N, moment (3,) N m), global frame.
    #[getter]
    #[allow(clippy::type_complexity)]
    fn loads<'py>(&self, py: Python<'py>) -> Vec<(f64, Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>)> {
        self.loads
            .iter()
            .map(|l| {
                (l.at, PyArray1::from_slice(py, l.force.as_slice()), PyArray1::from_slice(py, l.moment.as_slice()))
            })
            .collect()
    }

    /// The actuation the solution was solved with, shape (n_actuators,): per
    /// actuator the length change (m, length-controlled) or the tension (N,
    /// force-controlled).
    #[getter]
    fn actuation<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.actuation)
    }

    /// Backbone positions, m, global frame, at arc lengths `X` (m, shape (k,)); shape (k, 3).
    #[allow(non_snake_case)]
    fn positions<'py>(&self, py: Python<'py>, X: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        guard(|| {
            let xs = self.arc_lengths("X", X)?;
            let frames = self.solution.frames(&self.model, &xs).map_err(|e| map_error(py, e))?;
            let data: Vec<f64> = frames.iter().flat_map(|g| [g.p[0], g.p[1], g.p[2]]).collect();
            let arr = Array2::from_shape_vec((xs.len(), 3), data).expect("k x 3 positions");
            Ok(arr.into_pyarray(py))
        })
    }

    /// Homogeneous frames (4 x 4: rotation columns are the local axes, last
    /// column the position in m), global frame, at arc lengths `X` (m, shape
    /// (k,)); shape (k, 4, 4).
    #[allow(non_snake_case)]
    fn frames<'py>(&self, py: Python<'py>, X: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArray3<f64>>> {
        guard(|| {
            let xs = self.arc_lengths("X", X)?;
            let frames = self.solution.frames(&self.model, &xs).map_err(|e| map_error(py, e))?;
            let mut arr = Array3::<f64>::zeros((xs.len(), 4, 4));
            for (k, g) in frames.iter().enumerate() {
                for i in 0..3 {
                    for j in 0..3 {
                        arr[(k, i, j)] = g.r[(i, j)];
                    }
                    arr[(k, i, 3)] = g.p[i];
                }
                arr[(k, 3, 3)] = 1.0;
            }
            Ok(arr.into_pyarray(py))
        })
    }

    /// Geometric Jacobian at arc length `x` (m): maps qdot to the body twist
    /// [angular; linear] in the local frame at `x`; shape (6, n_dof).
    fn jacobian<'py>(&self, py: Python<'py>, x: f64) -> PyResult<Bound<'py, PyArray2<f64>>> {
        guard(|| {
            self.check_arc_length("x", x)?;
            let (_, j) = self.solution.jacobian(&self.model, x).map_err(|e| map_error(py, e))?;
            let arr = Array2::from_shape_fn((6, j.ncols()), |(r, c)| j[(r, c)]);
            Ok(arr.into_pyarray(py))
        })
    }

    /// Tip position, m, global frame; shape (3,).
    #[getter]
    fn tip_position<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        guard(|| {
            let p = self.solution.tip_position(&self.model).map_err(|e| map_error(py, e))?;
            Ok(PyArray1::from_slice(py, p.as_slice()))
        })
    }

    /// Pickling: the model and every field (see `pickling`).
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        pickling::reduce_solution(py, self)
    }

    fn __repr__(&self) -> String {
        format!(
            "StaticSolution(model={:?}, iterations={}, residual_norm={:.3e}, continuation_steps={}, solve_time_s={:.3e})",
            self.solution.model_name,
            self.solution.report.iterations,
            self.solution.report.residual_norm,
            self.solution.report.continuation_steps,
            self.solution.report.elapsed_s
        )
    }
}

// ------------------------------------------------------------------ module ----

/// Panics on purpose, inside the same guard as every other entry point, so a
/// test can prove that a panic arrives in Python as RuntimeError.
#[pyfunction]
fn _panic_for_test() -> PyResult<()> {
    guard(|| -> PyResult<()> { panic!("deliberate panic from rdsr._core._panic_for_test") })
}

/// The private extension module of rdsr (use the public `rdsr` package).
#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add_class::<PyModel>()?;
    m.add_class::<PyStaticSolution>()?;
    m.add("RobotFileError", py.get_type::<RobotFileError>())?;
    m.add_function(wrap_pyfunction!(default_limits, m)?)?;
    m.add_function(wrap_pyfunction!(robot_file_with_basis, m)?)?;
    m.add("ConvergenceError", py.get_type::<ConvergenceError>())?;
    m.add("UnreachableError", py.get_type::<UnreachableError>())?;
    estimation::register(m)?;
    identification::register(m)?;
    sensitivity::register(m)?;
    pickling::register(m)?;
    m.add_function(wrap_pyfunction!(_panic_for_test, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
