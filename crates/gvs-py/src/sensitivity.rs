//! Bindings of `gvs_core::sensitivity` (sensitivity ellipsoids, strain
//! sensitivity dS and its sweeps; docs/method.md section 6) and of
//! `gvs_core::inverse::command_for_position` (rod commands for a tip position).
//!
//! As in the rest of the crate, this only converts and maps errors. A
//! `StaticSolution` keeps the point loads it was solved with, so the
//! sensitivity entry points take the solution alone and pass its loads to
//! `SensitivityAnalysis::new`. Variant and frame names are parsed by the core
//! (`"paper"`, `"locked"`, `"exact"`; `"local"`, `"global"`), whose errors name
//! the argument and the allowed values.
//!
//! The `PyModel` methods that call into this module live in `lib.rs` (one
//! `#[pymethods]` block per class); they delegate to the functions here.

use std::sync::Arc;

use gvs_core::inverse::{command_for_position, InverseOptions};
use gvs_core::sensitivity::{Frame, Sensitivity, SensitivityAnalysis, SensitivityVariant, StrainSweep};
use gvs_core::{Error as CoreError, LoadSpec};
use nalgebra::{DMatrix, Matrix3, Vector3};
use numpy::ndarray::{Array1, Array2};
use numpy::{IntoPyArray, PyArray1, PyArray2};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;

use crate::{guard, guard_core, map_error, point_loads, vector, vector3, ModelHandle, PyStaticSolution};

/// Registers the sensitivity classes in `rdsr._core`.
pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PySensitivity>()?;
    Ok(())
}

// ------------------------------------------------------------- conversions ----

fn mat3<'py>(py: Python<'py>, m: &Matrix3<f64>) -> Bound<'py, PyArray2<f64>> {
    Array2::from_shape_fn((3, 3), |(r, c)| m[(r, c)]).into_pyarray(py)
}

fn dmat<'py>(py: Python<'py>, m: &DMatrix<f64>) -> Bound<'py, PyArray2<f64>> {
    Array2::from_shape_fn((m.nrows(), m.ncols()), |(r, c)| m[(r, c)]).into_pyarray(py)
}

fn vec3<'py>(py: Python<'py>, v: &Vector3<f64>) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_slice(py, v.as_slice())
}

fn parse_variant(py: Python<'_>, name: &str) -> PyResult<SensitivityVariant> {
    name.parse().map_err(|e| map_error(py, e))
}

fn parse_frame(py: Python<'_>, name: &str) -> PyResult<Frame> {
    name.parse().map_err(|e| map_error(py, e))
}

/// Maps the result of a core call made without the GIL.
fn finish<T>(py: Python<'_>, r: Result<Result<T, CoreError>, String>) -> PyResult<T> {
    match r {
        Ok(Ok(v)) => Ok(v),
        Ok(Err(e)) => Err(map_error(py, e)),
        Err(what) => Err(PyRuntimeError::new_err(format!("internal error in gvs-core: {what}"))),
    }
}

// ---------------------------------------------------------------- analysis ----

/// Errors unless `sol` can be a solution of `model`: the same model object,
/// or one with the same name, coordinates, stiffness, actuators and sensors
/// (a robot file loaded twice). The equilibrium check of the core then
/// catches what this does not (e.g. a different density).
fn check_solution(model: &Arc<ModelHandle>, sol: &PyStaticSolution) -> PyResult<()> {
    if Arc::ptr_eq(model, &sol.model) {
        return Ok(());
    }
    let (a, b) = (&**model, &*sol.model);
    let same = a.name == b.name
        && a.n_dof == b.n_dof
        && a.actuators.len() == b.actuators.len()
        && a.sensors.len() == b.sensors.len()
        && a.length == b.length
        && a.stiffness == b.stiffness;
    if same {
        return Ok(());
    }
    let what =
        if a.name == b.name && a.n_dof == b.n_dof { " (same name and coordinates, different parameters)" } else { "" };
    Err(PyValueError::new_err(format!(
        "invalid argument `solution`: a solution of model {:?} ({} coordinates, {} actuators, {} sensors) \
         cannot be analysed on model {:?} ({} coordinates, {} actuators, {} sensors){what}",
        b.name,
        b.n_dof,
        b.actuators.len(),
        b.sensors.len(),
        a.name,
        a.n_dof,
        a.actuators.len(),
        a.sensors.len()
    )))
}

/// The core's analysis of `sol` on `model` with the loads `sol` was solved
/// with. A `loads` error of the core (loads off the backbone, or no
/// equilibrium with them) can only mean the solution is not one of this
/// model: it is reported as a `solution` error.
fn analysis<'a>(
    py: Python<'_>,
    model: &'a Arc<ModelHandle>,
    sol: &'a PyStaticSolution,
) -> PyResult<SensitivityAnalysis<'a>> {
    check_solution(model, sol)?;
    SensitivityAnalysis::new(model, &sol.solution, &sol.loads).map_err(|e| match e {
        CoreError::InvalidArgument { argument, message } if argument == "loads" => PyValueError::new_err(format!(
            "invalid argument `solution`: it is not in equilibrium on model {:?} with the loads it was solved \
                 with (a solution of another model?): {message}",
            model.name
        )),
        other => map_error(py, other),
    })
}

/// The sensitivity ellipsoids of `variant` at the arc lengths `at` (m) in `frame`.
pub(crate) fn sensitivities(
    py: Python<'_>,
    model: &Arc<ModelHandle>,
    solution: &PyStaticSolution,
    at: &Bound<'_, PyAny>,
    variant: &str,
    frame: &str,
) -> PyResult<Vec<PySensitivity>> {
    guard(|| {
        let ats = vector("at", at, None)?;
        let variant = parse_variant(py, variant)?;
        let frame = parse_frame(py, frame)?;
        let mut an = analysis(py, model, solution)?;
        let mut out = Vec::with_capacity(ats.len());
        for &x in &ats {
            let inner = an.sensitivity(x, variant, frame).map_err(|e| map_error(py, e))?;
            let position = solution.solution.frames(model, &[x]).map_err(|e| map_error(py, e))?[0].p;
            out.push(PySensitivity { inner, position });
        }
        Ok(out)
    })
}

/// dS (M12, m) of an extra `force` (N, in `frame`) at arc length `at` (m).
pub(crate) fn strain_sensitivity(
    py: Python<'_>,
    model: &Arc<ModelHandle>,
    solution: &PyStaticSolution,
    at: f64,
    force: &Bound<'_, PyAny>,
    frame: &str,
) -> PyResult<f64> {
    guard(|| {
        let force = vector3("force", force)?;
        let frame = parse_frame(py, frame)?;
        let mut an = analysis(py, model, solution)?;
        finish(py, py.detach(|| guard_core(|| an.strain_sensitivity(at, &force, frame))))
    })
}

/// What a sweep returns to Python: samples, forces (N, in the sweep's frame), dS (m), iterations.
pub(crate) type SweepOut<'py> =
    (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray2<f64>>, Bound<'py, PyArray1<f64>>, usize);

fn sweep_out(py: Python<'_>, s: StrainSweep) -> SweepOut<'_> {
    let n = s.samples.len();
    let forces = Array2::from_shape_fn((n, 3), |(k, c)| s.forces[k][c]).into_pyarray(py);
    (Array1::from_vec(s.samples).into_pyarray(py), forces, Array1::from_vec(s.ds).into_pyarray(py), s.iterations)
}

/// `SensitivityAnalysis::sweep_direction`.
#[allow(clippy::too_many_arguments)]
pub(crate) fn sweep_direction<'py>(
    py: Python<'py>,
    model: &Arc<ModelHandle>,
    solution: &PyStaticSolution,
    at: f64,
    e1: &Bound<'py, PyAny>,
    e2: &Bound<'py, PyAny>,
    magnitude: f64,
    n: usize,
    frame: &str,
) -> PyResult<SweepOut<'py>> {
    guard(|| {
        let plane = [vector3("plane[0]", e1)?, vector3("plane[1]", e2)?];
        let frame = parse_frame(py, frame)?;
        let mut an = analysis(py, model, solution)?;
        let s = finish(py, py.detach(|| guard_core(|| an.sweep_direction(at, frame, plane, magnitude, n))))?;
        Ok(sweep_out(py, s))
    })
}

/// `SensitivityAnalysis::sweep_magnitude`.
#[allow(clippy::too_many_arguments)]
pub(crate) fn sweep_magnitude<'py>(
    py: Python<'py>,
    model: &Arc<ModelHandle>,
    solution: &PyStaticSolution,
    at: f64,
    direction: &Bound<'py, PyAny>,
    max_force: f64,
    n: usize,
    frame: &str,
) -> PyResult<SweepOut<'py>> {
    guard(|| {
        let direction = vector3("direction", direction)?;
        let frame = parse_frame(py, frame)?;
        let mut an = analysis(py, model, solution)?;
        let s = finish(py, py.detach(|| guard_core(|| an.sweep_magnitude(at, frame, &direction, max_force, n))))?;
        Ok(sweep_out(py, s))
    })
}

/// What `command_for_position` returns to Python: actuation, reached position
/// (m, global), error (m), iterations, converged.
pub(crate) type CommandOut<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>, f64, usize, bool);

/// `gvs_core::inverse::command_for_position` at arc length `at` (m).
#[allow(clippy::too_many_arguments)]
pub(crate) fn command<'py>(
    py: Python<'py>,
    model: &Arc<ModelHandle>,
    at: f64,
    target: &Bound<'py, PyAny>,
    loads: &[LoadSpec],
    gravity: Option<&Bound<'py, PyAny>>,
    start: Option<&Bound<'py, PyAny>>,
    tolerance: Option<f64>,
    max_iterations: Option<usize>,
) -> PyResult<CommandOut<'py>> {
    guard(|| {
        let target = vector3("target", target)?;
        let gravity = match gravity {
            Some(g) => vector3("gravity", g)?,
            None => model.gravity,
        };
        let na = model.actuators.len();
        let a_ref = match start {
            Some(s) => vector("start", s, Some(na))?,
            None => vec![0.0; na],
        };
        let resolved = point_loads(model, loads)?;
        let mut opts = InverseOptions::default();
        if let Some(t) = tolerance {
            if !(t.is_finite() && t > 0.0) {
                return Err(PyValueError::new_err(format!("tolerance: must be a finite number > 0 m, got {t}")));
            }
            opts.tolerance = t;
        }
        if let Some(n) = max_iterations {
            if n == 0 {
                return Err(PyValueError::new_err("max_iterations: must be >= 1, got 0"));
            }
            opts.max_iterations = n;
        }
        let r = finish(
            py,
            py.detach(|| guard_core(|| command_for_position(model, at, target, &resolved, gravity, &a_ref, &opts))),
        )?;
        Ok((PyArray1::from_vec(py, r.actuation), vec3(py, &r.position), r.error, r.iterations, r.converged))
    })
}

// ------------------------------------------------------------- Sensitivity ----

/// The sensitivity ellipsoid at one body point (docs/method.md section 6): `S =
/// Jh^T Jh` with `Jh` (n_sensors x 3, m/N) the change of the sensor length
/// changes per newton of force at the point. Arrays are in `frame` ("local":
/// the point's body frame, x = backbone tangent; "global").
#[pyclass(module = "rdsr._core", name = "Sensitivity", frozen)]
pub(crate) struct PySensitivity {
    inner: Sensitivity,
    /// Position of the point at the solution, m, global.
    position: Vector3<f64>,
}

#[pymethods]
impl PySensitivity {
    /// `Jh`, m/N, shape (n_sensors, 3): sensor length change per newton, force components in `frame`.
    #[getter]
    fn jacobian<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        dmat(py, &self.inner.jacobian)
    }

    /// `S = Jh^T Jh`, m^2/N^2, shape (3, 3), symmetric, in `frame`.
    #[getter]
    fn matrix<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        mat3(py, &self.inner.matrix)
    }

    /// Eigenvalues `lambda_1 <= lambda_2 <= lambda_3` of `S`, m^2/N^2, shape (3,).
    #[getter]
    fn eigenvalues<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vec3(py, &self.inner.eigenvalues)
    }

    /// `sqrt(lambda_i)`, m/N, shape (3,): sensor-length change (2-norm over the
    /// sensors) per newton along `nu_i`; the ellipsoid's semi-axes.
    #[getter]
    fn semi_axes<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vec3(py, &self.inner.eigenvalues.map(f64::sqrt))
    }

    /// Orthonormal eigenvectors `nu_i` as columns (in the order of
    /// `eigenvalues`), shape (3, 3), in `frame`; each signed so that its
    /// largest-magnitude component is positive.
    #[getter]
    fn axes<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        mat3(py, &self.inner.axes)
    }

    /// `lambda_xl = t^T S t` along the unit backbone tangent `t`, m^2/N^2.
    #[getter]
    fn lambda_tangent(&self) -> f64 {
        self.inner.lambda_tangent
    }

    /// The paper's percentage change `100 |lambda_xl - lambda_1| / lambda_1`, %.
    #[getter]
    fn tangent_percent(&self) -> f64 {
        self.inner.tangent_percent
    }

    /// The paper's `M = S^-1`, N^2/m^2, shape (3, 3), in `frame`; None when `S`
    /// is singular (`lambda_1 <= 1e-12 lambda_3`).
    #[getter]
    fn paper_m<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray2<f64>>> {
        self.inner.paper_m.as_ref().map(|m| mat3(py, m))
    }

    /// "paper", "locked" or "exact".
    #[getter]
    fn variant(&self) -> &'static str {
        self.inner.variant.as_str()
    }

    /// "local" or "global".
    #[getter]
    fn frame(&self) -> &'static str {
        self.inner.frame.as_str()
    }

    /// Arc length of the point, m.
    #[getter]
    fn at(&self) -> f64 {
        self.inner.at
    }

    /// Rotation of the point's body frame in the global frame (columns: the
    /// local axes in global coordinates), shape (3, 3).
    #[getter]
    fn rotation<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        mat3(py, &self.inner.rotation)
    }

    /// Position of the point at the solution, m, global frame, shape (3,).
    #[getter]
    fn position<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vec3(py, &self.position)
    }

    /// The unit backbone tangent at the point in `frame`, shape (3,).
    #[getter]
    fn tangent<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vec3(py, &self.inner.tangent)
    }

    /// `lambda_e = e^T S e` along the unit vector of `direction` (shape (3,),
    /// in `frame`; normalised here), m^2/N^2. ValueError for a zero or
    /// non-finite direction.
    fn along(&self, py: Python<'_>, direction: &Bound<'_, PyAny>) -> PyResult<f64> {
        guard(|| {
            let d = vector3("direction", direction)?;
            self.inner.value_along(&d).map_err(|e| map_error(py, e))
        })
    }

    /// The angle, rad in [0, pi/2], between `direction` (in `frame`) and
    /// `nu_i` (i = 0, 1, 2 for lambda_1..3).
    fn angle_to_axis(&self, py: Python<'_>, direction: &Bound<'_, PyAny>, i: i64) -> PyResult<f64> {
        guard(|| {
            let d = vector3("direction", direction)?;
            if !(0..=2).contains(&i) {
                return Err(PyValueError::new_err(format!("i: axis index must be 0, 1 or 2, got {i}")));
            }
            self.inner.angle_to_axis(&d, i as usize).map_err(|e| map_error(py, e))
        })
    }

    /// The angles, rad in [0, pi/2], between the backbone tangent and `nu_1`,
    /// `nu_2`, `nu_3`, shape (3,).
    fn tangent_axis_angles<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.inner.tangent_axis_angles())
    }

    /// The same ellipsoid in `frame` ("local" or "global"): `S_global = R
    /// S_local R^T`, axes rotated by `R`; eigenvalues unchanged.
    fn in_frame(&self, py: Python<'_>, frame: &str) -> PyResult<PySensitivity> {
        guard(|| {
            let frame = parse_frame(py, frame)?;
            Ok(PySensitivity { inner: self.inner.in_frame(frame), position: self.position })
        })
    }

    fn __repr__(&self) -> String {
        let e = self.inner.eigenvalues * 1e6;
        format!(
            "Sensitivity(variant={:?}, frame={:?}, at={} m, eigenvalues=[{:.4}, {:.4}, {:.4}] mm^2/N^2, \
             lambda_tangent={:.4} mm^2/N^2)",
            self.inner.variant.as_str(),
            self.inner.frame.as_str(),
            self.inner.at,
            e[0],
            e[1],
            e[2],
            self.inner.lambda_tangent * 1e6
        )
    }
}
