//! Bindings of `gvs_core::identification`: the model-side parameters of a
//! robot file and the batch prediction of experiment samples with their exact
//! parameter derivatives. The fit itself (Levenberg-Marquardt, the
//! measurement-side parameters, robust loss, priors) is `rdsr.identify`.

use gvs_core::identification::{Identification, ParameterModel, Sample};
use gvs_core::{LoadSpec, SolveOptions, StaticSolution};
use numpy::ndarray::{Array1, Array2, Array3, Array4};
use numpy::{IntoPyArray, PyArray1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::{guard, load_specs, map_error, matrix_rows, vector};

/// Registers `Identification` in `rdsr._core`.
pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyIdentification>()?;
    Ok(())
}

/// The model side of an identification: a robot file (TOML text) and the
/// parameters fitted in it (names as `gvs_core::identification::Parameter::parse`).
/// Keeps, per sample, the last accepted forward solution as the start of the
/// next evaluation (`commit`).
#[pyclass(name = "Identification", module = "rdsr._core")]
pub(crate) struct PyIdentification {
    id: Identification,
    cached: Option<(Vec<f64>, ParameterModel)>,
    starts: Vec<Option<StaticSolution>>,
    last: Vec<Option<StaticSolution>>,
}

#[pymethods]
impl PyIdentification {
    /// Parses `text` (a robot file) and the parameter names `fit`.
    #[new]
    fn new(py: Python<'_>, text: &str, fit: Vec<String>) -> PyResult<Self> {
        guard(|| {
            let spec = gvs_core::RobotSpec::from_toml_str(text).map_err(|e| map_error(py, e))?;
            let id = Identification::new(spec, &fit).map_err(|e| map_error(py, e))?;
            Ok(Self { id, cached: None, starts: Vec::new(), last: Vec::new() })
        })
    }

    /// Parameter names, fit order.
    #[getter]
    fn names(&self) -> Vec<String> {
        self.id.parameters().iter().map(|p| p.name.clone()).collect()
    }

    /// Units of the values (`"1"`, `"kg/m^3"`, `"kg/m"`, `"kg"`, `"Pa"`, `"m"`).
    #[getter]
    fn units(&self) -> Vec<String> {
        self.id.parameters().iter().map(|p| p.unit.to_string()).collect()
    }

    /// Per parameter, the robot-file key paths it sets (e.g. `links[0].stiffness_scale.bending`).
    #[getter]
    fn keys(&self) -> Vec<Vec<String>> {
        let spec = self.id.spec();
        self.id.parameters().iter().map(|p| p.targets.iter().map(|t| t.key(spec)).collect()).collect()
    }

    /// The values in the robot file, numpy (n_params,).
    fn initial_values<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, self.id.initial_values())
    }

    /// Forgets the stored starts (the next evaluation starts every sample from the straight arm).
    fn reset(&mut self) {
        self.starts.clear();
        self.last.clear();
    }

    /// Makes the solutions of the last evaluation the starts of the next one.
    fn commit(&mut self) {
        self.starts = std::mem::take(&mut self.last);
    }

    /// Predicts every sample at parameter `values`, in parallel.
    ///
    /// `readings` (N, n_actuators): absolute lengths (m) of length-controlled
    /// actuators, tensions (N) of force-controlled ones; `loads`: per sample a
    /// list of `(at_m, force (3,), moment (3,))` in the global frame;
    /// `points_at` (P,): arc lengths (m) of the measured points. With `warm`,
    /// sample i starts from its committed solution (if any).
    ///
    /// Returns a dict: `ok` (N,) bool, `errors` (list of str or None),
    /// `points` (N, P, 3) m global, `sensors` (N, n_sensors) m, and with
    /// `derivatives` `d_points` (N, P, 3, n_params) and `d_sensors`
    /// (N, n_sensors, n_params) in m per parameter unit. Rows of failed samples are NaN.
    /// A robot-file error at `values` raises `RobotFileError`.
    #[pyo3(signature = (values, readings, loads, points_at, derivatives = true, warm = true, max_time_s = None))]
    #[allow(clippy::too_many_arguments)]
    fn evaluate<'py>(
        &mut self,
        py: Python<'py>,
        values: &Bound<'py, PyAny>,
        readings: &Bound<'py, PyAny>,
        loads: Vec<Vec<Bound<'py, PyAny>>>,
        points_at: &Bound<'py, PyAny>,
        derivatives: bool,
        warm: bool,
        max_time_s: Option<f64>,
    ) -> PyResult<Bound<'py, PyDict>> {
        guard(|| {
            let np = self.id.parameters().len();
            let values = vector("values", values, Some(np))?;
            let na = self.id.spec().actuators.len();
            let rows = matrix_rows("readings", readings, na, true)?;
            if loads.len() != rows.len() {
                return Err(PyValueError::new_err(format!(
                    "loads: expected {} lists (one per row of readings), got {}",
                    rows.len(),
                    loads.len()
                )));
            }
            let specs: Vec<Vec<LoadSpec>> = loads
                .iter()
                .enumerate()
                .map(|(i, l)| load_specs(l).map_err(|e| PyValueError::new_err(format!("loads[{i}]: {}", e.value(py)))))
                .collect::<PyResult<_>>()?;
            let points = vector("points_at", points_at, None)?;
            let mut opts = SolveOptions::default();
            if let Some(t) = max_time_s {
                if !(t.is_finite() && t > 0.0) {
                    return Err(PyValueError::new_err(format!("max_time_s: must be a finite number > 0, got {t}")));
                }
                opts.max_time_s = t;
            }
            let stale = !matches!(&self.cached, Some((v, _)) if *v == values);
            if stale {
                let pm = self.id.model_at(&values).map_err(|e| map_error(py, e))?;
                self.cached = Some((values.clone(), pm));
            }
            let pm = &self.cached.as_ref().expect("cached above").1;
            let samples: Vec<Sample<'_>> =
                rows.iter().zip(&specs).map(|(r, l)| Sample { readings: r, loads: l, points: &points }).collect();
            if !warm || self.starts.len() != samples.len() {
                self.starts = vec![None; samples.len()];
            }
            let starts = &self.starts;
            let results = py.detach(|| pm.predict_many(&samples, starts, &opts, derivatives));
            let (n, p, ns) = (samples.len(), points.len(), pm.model.sensors.len());
            let mut ok = Array1::from_elem(n, false);
            let mut pts = Array3::from_elem((n, p, 3), f64::NAN);
            let mut sens = Array2::from_elem((n, ns), f64::NAN);
            let (dn, dpn) = if derivatives { (n, np) } else { (0, 0) };
            let mut dpts = Array4::from_elem((dn, p, 3, dpn), f64::NAN);
            let mut dsens = Array3::from_elem((dn, ns, dpn), f64::NAN);
            let mut errors: Vec<Option<String>> = Vec::with_capacity(n);
            self.last = vec![None; n];
            for (i, r) in results.into_iter().enumerate() {
                match r {
                    Ok(pred) => {
                        ok[i] = true;
                        for (k, x) in pred.points.iter().enumerate() {
                            for c in 0..3 {
                                pts[(i, k, c)] = x[c];
                            }
                        }
                        for (s, v) in pred.sensor_lengths.iter().enumerate() {
                            sens[(i, s)] = *v;
                        }
                        if derivatives {
                            for k in 0..p {
                                for c in 0..3 {
                                    for j in 0..np {
                                        dpts[(i, k, c, j)] = pred.point_derivatives[(3 * k + c, j)];
                                    }
                                }
                            }
                            for s in 0..ns {
                                for j in 0..np {
                                    dsens[(i, s, j)] = pred.sensor_derivatives[(s, j)];
                                }
                            }
                        }
                        self.last[i] = Some(pred.solution);
                        errors.push(None);
                    }
                    Err(e) => errors.push(Some(e.to_string())),
                }
            }
            let d = PyDict::new(py);
            d.set_item("ok", ok.into_pyarray(py))?;
            d.set_item("errors", errors)?;
            d.set_item("points", pts.into_pyarray(py))?;
            d.set_item("sensors", sens.into_pyarray(py))?;
            if derivatives {
                d.set_item("d_points", dpts.into_pyarray(py))?;
                d.set_item("d_sensors", dsens.into_pyarray(py))?;
            }
            Ok(d)
        })
    }

    fn __repr__(&self) -> String {
        format!("Identification(parameters={:?})", self.names())
    }
}
