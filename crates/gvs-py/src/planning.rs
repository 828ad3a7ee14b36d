//! Configuration planning (`gvs_core::planning`): a path of targets, each
//! point a dict of plain values and numpy arrays (rdsr.planning builds the
//! public API on it).

use std::sync::Arc;

use gvs_core::planning::{plan_path, PathPoint, PlanSettings, Sense, SensitivityObjective};
use gvs_core::sensitivity::SensitivityVariant;
use gvs_core::{Error as CoreError, LoadSpec};
use nalgebra::Vector3;
use numpy::PyArray1;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::{guard, guard_core, map_error, matrix_rows, point_loads, vector, vector3, ModelHandle};

fn opt_f64(d: &Bound<'_, PyDict>, key: &str) -> PyResult<Option<f64>> {
    match d.get_item(key)? {
        Some(v) if !v.is_none() => {
            let x: f64 =
                v.extract().map_err(|_| PyValueError::new_err(format!("{key}: expected a number, got {v}")))?;
            Ok(Some(x))
        }
        _ => Ok(None),
    }
}

fn opt_usize(d: &Bound<'_, PyDict>, key: &str) -> PyResult<Option<usize>> {
    match d.get_item(key)? {
        Some(v) if !v.is_none() => {
            let x: usize =
                v.extract().map_err(|_| PyValueError::new_err(format!("{key}: expected an int >= 0, got {v}")))?;
            Ok(Some(x))
        }
        _ => Ok(None),
    }
}

/// Bounds vector of `n` entries; +-inf allowed, NaN refused.
fn bounds(name: &str, obj: &Bound<'_, PyAny>, n: usize) -> PyResult<Vec<f64>> {
    let rows = matrix_rows(
        name,
        &obj.call_method1("reshape", (1, n))
            .map_err(|_| PyValueError::new_err(format!("{name}: expected an array of {n} floats")))?,
        n,
        false,
    )?;
    let v = rows.into_iter().next().unwrap_or_default();
    if let Some(i) = v.iter().position(|x| x.is_nan()) {
        return Err(PyValueError::new_err(format!("{name}: entry {i} is NaN")));
    }
    Ok(v)
}

fn pair(d: &Bound<'_, PyDict>, key: &str, n: usize) -> PyResult<Option<(Vec<f64>, Vec<f64>)>> {
    match d.get_item(key)? {
        Some(v) if !v.is_none() => {
            let lo = bounds(&format!("{key}[0]"), &v.get_item(0)?, n)?;
            let hi = bounds(&format!("{key}[1]"), &v.get_item(1)?, n)?;
            Ok(Some((lo, hi)))
        }
        _ => Ok(None),
    }
}

fn settings(model: &gvs_core::Model, d: &Bound<'_, PyDict>) -> PyResult<PlanSettings> {
    let na = model.actuators.len();
    let mut s = PlanSettings::new(model);
    if let Some(v) = opt_f64(d, "at")? {
        s.at = v;
    }
    if let Some(v) = d.get_item("tangent")? {
        if !v.is_none() {
            s.tangent = Some(vector3("tangent", &v)?);
        }
    }
    if let Some(v) = d.get_item("lower")? {
        if !v.is_none() {
            s.lower = bounds("lower", &v, na)?;
        }
    }
    if let Some(v) = d.get_item("upper")? {
        if !v.is_none() {
            s.upper = bounds("upper", &v, na)?;
        }
    }
    s.force_limits = pair(d, "force_limits", na)?;
    s.sensor_limits = pair(d, "sensor_limits", model.sensors.len())?;
    if let Some(o) = d.get_item("objective")? {
        if !o.is_none() {
            let o = o.cast_into::<PyDict>().map_err(|_| PyValueError::new_err("objective: expected a dict"))?;
            let at = opt_f64(&o, "at")?.unwrap_or(model.length);
            let direction = match o.get_item("direction")? {
                Some(v) => vector3("objective.direction", &v)?,
                None => return Err(PyValueError::new_err("objective.direction: missing")),
            };
            let variant: String = o.get_item("variant")?.map(|v| v.extract()).transpose()?.unwrap_or("exact".into());
            let sense: String = o.get_item("sense")?.map(|v| v.extract()).transpose()?.unwrap_or("max".into());
            let variant: SensitivityVariant = variant.parse().map_err(|e| PyValueError::new_err(format!("{e}")))?;
            let sense = Sense::parse(&sense).map_err(|e| PyValueError::new_err(format!("{e}")))?;
            s.objective = Some(SensitivityObjective { at, direction, variant, sense });
        }
    }
    if let Some(v) = opt_f64(d, "energy_weight")? {
        s.energy_weight = v;
    }
    if let Some(v) = opt_f64(d, "compliance_weight")? {
        s.compliance_weight = v;
    }
    if let Some(v) = opt_f64(d, "change_weight")? {
        s.change_weight = v;
    }
    s.max_energy = opt_f64(d, "max_energy")?;
    s.max_compliance = opt_f64(d, "max_compliance")?;
    s.max_step = opt_f64(d, "max_step")?;
    if let Some(v) = opt_f64(d, "tolerance")? {
        s.tolerance = v;
    }
    if let Some(v) = opt_f64(d, "tangent_tolerance")? {
        s.tangent_tolerance = v;
    }
    if let Some(v) = opt_f64(d, "optimality_tolerance")? {
        s.optimality_tolerance = v;
    }
    if let Some(v) = opt_f64(d, "trust_radius")? {
        s.trust_radius = v;
    }
    if let Some(v) = opt_usize(d, "max_iterations")? {
        s.max_iterations = v;
    }
    if let Some(v) = opt_usize(d, "max_opt_iterations")? {
        s.max_opt_iterations = v;
    }
    if let Some(v) = opt_usize(d, "starts")? {
        s.starts = v;
    }
    let known = [
        "at",
        "tangent",
        "lower",
        "upper",
        "force_limits",
        "sensor_limits",
        "objective",
        "energy_weight",
        "compliance_weight",
        "change_weight",
        "max_energy",
        "max_compliance",
        "max_step",
        "tolerance",
        "tangent_tolerance",
        "optimality_tolerance",
        "trust_radius",
        "max_iterations",
        "max_opt_iterations",
        "starts",
    ];
    for k in d.keys() {
        let k: String = k.extract()?;
        if !known.contains(&k.as_str()) {
            return Err(PyValueError::new_err(format!("settings: unknown key {k:?}")));
        }
    }
    Ok(s)
}

fn point_dict<'py>(py: Python<'py>, p: &PathPoint) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let v3 = |v: &Vector3<f64>| PyArray1::from_slice(py, v.as_slice());
    match p {
        PathPoint::Reached(p) => {
            d.set_item("reached", true)?;
            d.set_item("actuation", PyArray1::from_slice(py, &p.actuation))?;
            d.set_item("position", v3(&p.position))?;
            d.set_item("tangent", v3(&p.tangent))?;
            d.set_item("error", p.error)?;
            d.set_item("tangent_error", p.tangent_error)?;
            d.set_item("forces", PyArray1::from_slice(py, &p.forces))?;
            d.set_item("sensor_lengths", PyArray1::from_slice(py, &p.sensor_lengths))?;
            d.set_item("q", PyArray1::from_slice(py, &p.q))?;
            if let Some(m) = &p.metrics {
                d.set_item("lambda", m.lambda)?;
                d.set_item("eigenvalues", v3(&m.eigenvalues))?;
                d.set_item("percent_above_min", m.percent_above_min)?;
                d.set_item("compliance", m.compliance)?;
                d.set_item("energy", m.energy)?;
            }
            d.set_item("objective", p.objective)?;
            d.set_item("status", p.status.as_str())?;
            d.set_item("gn_iterations", p.iterations.0)?;
            d.set_item("opt_iterations", p.iterations.1)?;
            d.set_item("starts", p.starts.0)?;
            d.set_item("starts_reached", p.starts.1)?;
            d.set_item("stationarity", p.stationarity)?;
        }
        PathPoint::Unreachable(u) => {
            d.set_item("reached", false)?;
            d.set_item("reason", &u.reason)?;
            d.set_item("coordinates", u.coordinates.clone())?;
            d.set_item("active_bounds", u.active_bounds.clone())?;
            d.set_item("error", u.error)?;
            d.set_item("actuation", PyArray1::from_slice(py, &u.actuation))?;
            d.set_item("position", v3(&u.position))?;
        }
    }
    Ok(d)
}

/// `gvs_core::planning::plan_path` over `targets` (k, 3) m global.
pub(crate) fn path<'py>(
    py: Python<'py>,
    model: &Arc<ModelHandle>,
    targets: &Bound<'py, PyAny>,
    loads: &[LoadSpec],
    gravity: Option<&Bound<'py, PyAny>>,
    start: Option<&Bound<'py, PyAny>>,
    options: &Bound<'py, PyDict>,
) -> PyResult<Vec<Bound<'py, PyDict>>> {
    guard(|| {
        let rows = matrix_rows("targets", targets, 3, true)?;
        let targets: Vec<Vector3<f64>> = rows.iter().map(|r| Vector3::new(r[0], r[1], r[2])).collect();
        let gravity = match gravity {
            Some(g) => vector3("gravity", g)?,
            None => model.gravity,
        };
        let na = model.actuators.len();
        let start = match start {
            Some(s) => vector("start", s, Some(na))?,
            None => vec![0.0; na],
        };
        let resolved = point_loads(model, loads)?;
        let s = settings(model, options)?;
        let r: Result<Result<Vec<PathPoint>, CoreError>, String> =
            py.detach(|| guard_core(|| plan_path(model, &targets, &resolved, gravity, &start, &s)));
        let points = match r {
            Ok(Ok(v)) => v,
            Ok(Err(e)) => return Err(map_error(py, e)),
            Err(what) => return Err(PyRuntimeError::new_err(format!("internal error in gvs-core: {what}"))),
        };
        points.iter().map(|p| point_dict(py, p)).collect()
    })
}
