//! Shape and 3-D force estimation (METHOD.md section 5, M10) from measured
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

use crate::error::{Error, Result};
use crate::kinematics::{forward, frame_at, jacobian_at, ChainBuffer, PointLoad};
use crate::lengths::length_change;
use crate::model::{ChainPoint, Control, Model};
use crate::solver::{evaluate_system, solve_statics, SolveOptions, SolveReport, StaticsInput};
use crate::statics::sensor_jacobian;
use crate::workspace::Workspace;
use nalgebra::{DMatrix, DVector, Matrix3, Vector3};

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
    pub max_force: Option<f64>,
    /// Box `min <= u_k <= max` (N, tension positive) on every actuator force, or none.
    pub actuator_force_limits: Option<(f64, f64)>,
    /// Outer iterations (default 40).
    pub max_iterations: usize,
    /// Convergence: parameter step below this times `1 + |p|` (default 1e-8), or a
    /// relative cost decrease below 1e-12.
    pub step_tolerance: f64,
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
            forward: SolveOptions::default(),
        }
    }
}

/// The result of one estimation.
#[derive(Clone, Debug, PartialEq)]
pub struct Estimate {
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
    /// Whether the outer iteration met its tolerance.
    pub converged: bool,
    /// Outer iterations.
    pub iterations: usize,
    /// Report of the final forward solve.
    pub forward_report: SolveReport,
    /// Reduced parameters (forces, length errors) for warm starts.
    pub parameters: Vec<f64>,
    /// Whether the covariance comes from the reduced Jacobian of this sample
    /// (always for [`Estimator::estimate`]; a [`Tracker`] may reuse the previous one).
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
        Ok(Self { model: em, settings, points, mask, ws, chain, bases, last_g: None, du: DMatrix::zeros(0, 0) })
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
        solve_statics(&self.model, &mut self.ws, &input, warm, &self.settings.forward)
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
    /// `start` (a previous estimate of this estimator) when given.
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
    /// tenfold; the covariance then comes from that Jacobian and the estimate says so.
    fn estimate_inner(
        &mut self,
        actuator_lengths: &[f64],
        sensor_lengths: &[f64],
        start: Option<&Estimate>,
        allow_stale: bool,
    ) -> Result<Estimate> {
        self.check_measurements(actuator_lengths, sensor_lengths)?;
        let np = self.n_params();
        let mut p = vec![0.0; np];
        let mut loads = Vec::with_capacity(self.points.len());
        let mut act = Vec::with_capacity(self.model.actuators.len());
        let warm = match start {
            Some(s) if s.parameters.len() == np && s.q.len() == self.model.n_dof => {
                p.copy_from_slice(&s.parameters);
                self.ws.set_state(&self.model, &s.q, &s.u);
                true
            }
            Some(_) => return Err(Error::arg("start", "estimate from another estimator or model")),
            None => false,
        };
        let mut report = self.forward_solve(&p, actuator_lengths, warm, &mut loads, &mut act)?;
        self.update_bases();
        if self.settings.force_model == ForceModel::Orthogonal && warm {
            if let Some(s) = start {
                for k in 0..self.points.len() {
                    p[2 * k] = s.forces[k].dot(&self.bases[k][0]);
                    p[2 * k + 1] = s.forces[k].dot(&self.bases[k][1]);
                }
                report = self.forward_solve(&p, actuator_lengths, true, &mut loads, &mut act)?;
            }
        }
        let mut r = Vec::new();
        let mut cost = self.residuals(&p, sensor_lengths, &mut r);
        let mut mu = 1e-9;
        let mut converged = false;
        let mut iterations = 0;
        let reuse = match (&self.last_g, start) {
            (Some((pl, g, du)), Some(s)) if warm && *pl == s.parameters && g.ncols() == np => {
                Some((g.clone(), du.clone()))
            }
            _ => None,
        };
        let mut fresh = reuse.is_none();
        let mut g = match reuse {
            Some((g, du)) => {
                self.du = du;
                g
            }
            None => self.reduced_jacobian(&loads, &act)?,
        };
        let mut z_backup = vec![0.0; self.ws.z.len()];
        while iterations < self.settings.max_iterations {
            iterations += 1;
            let cost_before = cost;
            let gt = g.transpose();
            let jtj = &gt * &g;
            let grad = &gt * DVector::from_column_slice(&r);
            let scale = (0..np).map(|i| jtj[(i, i)]).fold(0.0, f64::max).max(1e-300);
            let mut accepted = false;
            let mut qp_failures = 0;
            for _ in 0..30 {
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
                let trial = self.forward_solve(&p_trial, actuator_lengths, true, &mut loads, &mut act);
                let ok = match trial {
                    Ok(rep) => {
                        let mut rt = Vec::new();
                        let ct = self.residuals(&p_trial, sensor_lengths, &mut rt);
                        if ct.is_finite() && ct <= cost {
                            let pn = p.iter().map(|v| v * v).sum::<f64>().sqrt();
                            let step = dp.norm();
                            converged =
                                step <= self.settings.step_tolerance * (1.0 + pn) || (cost - ct) <= 1e-12 * cost;
                            p = p_trial;
                            r = rt;
                            cost = ct;
                            report = rep;
                            true
                        } else {
                            false
                        }
                    }
                    Err(_) => false,
                };
                if ok {
                    mu = (mu * 0.2).max(1e-12);
                    accepted = true;
                    break;
                }
                self.ws.z.copy_from_slice(&z_backup);
                mu *= 10.0;
            }
            if !accepted {
                // No step lowers the cost: a stationary point to working precision, unless
                // every bounded subproblem failed (infeasible bounds), which is not convergence.
                self.ws.z.copy_from_slice(&z_backup);
                let _ = self.forward_solve(&p, actuator_lengths, true, &mut loads, &mut act)?;
                converged = !(self.constrained() && qp_failures >= 30);
                if !converged {
                    break;
                }
            }
            if self.settings.force_model == ForceModel::Orthogonal {
                // Keep each force in the plane normal to the current tangent.
                let forces: Vec<Vector3<f64>> = (0..self.points.len()).map(|k| self.force(&p, k)).collect();
                self.update_bases();
                for (k, f) in forces.iter().enumerate() {
                    p[2 * k] = f.dot(&self.bases[k][0]);
                    p[2 * k + 1] = f.dot(&self.bases[k][1]);
                }
                report = self.forward_solve(&p, actuator_lengths, true, &mut loads, &mut act)?;
                cost = self.residuals(&p, sensor_lengths, &mut r);
            }
            if converged {
                // The last step was below tolerance: G of the point before it is G here
                // to first order in that step, so it serves for the covariance.
                break;
            }
            if allow_stale && !fresh && accepted && cost <= 0.1 * cost_before {
                continue;
            }
            g = self.reduced_jacobian(&loads, &act)?;
            fresh = true;
        }
        let mut est = self.pack(&p, &g, sensor_lengths, cost, converged, iterations, report)?;
        est.jacobian_fresh = fresh;
        self.last_g = Some((p, g, self.du.clone()));
        Ok(est)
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
        Ok(Estimate {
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

/// A streaming estimator for a control loop: each sample warm-starts from the
/// last good estimate; a failed sample reports its error and the next sample
/// starts again from the zero-force solution.
#[derive(Debug)]
pub struct Tracker {
    estimator: Estimator,
    last: Option<Estimate>,
    /// Samples since the reduced Jacobian was last recomputed.
    stale_samples: usize,
    /// Recompute the reduced Jacobian at least every this many samples (default 10; 0 = every sample).
    pub refresh_every: usize,
}

impl Tracker {
    /// Wraps an estimator.
    pub fn new(estimator: Estimator) -> Self {
        Self { estimator, last: None, stale_samples: 0, refresh_every: 10 }
    }

    /// Estimates one sample.
    pub fn update(&mut self, actuator_lengths: &[f64], sensor_lengths: &[f64]) -> Result<Estimate> {
        let start = self.last.take();
        let allow_stale = self.stale_samples < self.refresh_every;
        match self.estimator.estimate_inner(actuator_lengths, sensor_lengths, start.as_ref(), allow_stale) {
            Ok(e) => {
                self.stale_samples = if e.jacobian_fresh { 0 } else { self.stale_samples + 1 };
                self.last = Some(e.clone());
                Ok(e)
            }
            Err(e) => {
                self.last = None;
                Err(e)
            }
        }
    }

    /// Forgets the last estimate.
    pub fn reset(&mut self) {
        self.last = None;
        self.stale_samples = 0;
    }
}
