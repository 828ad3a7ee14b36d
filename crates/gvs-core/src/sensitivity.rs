//! Sensitivity ellipsoids and strain sensitivity (docs/method.md section 6, M11-M12).
//!
//! At a converged forward solution and a body point at arc length `X`, the
//! *sensitivity Jacobian* `Jh` (n_sensors x 3, m/N) maps a small force at the
//! point to the change of the sensor length changes. Three linearisations are
//! offered, named after what they hold fixed ([`SensitivityVariant`]):
//!
//! - `Paper` (M11): actuator forces fixed, `dJ/dq` and every geometric
//!   stiffness neglected: `K dq = J_lin^T df_b`, `Jh = B_s^T K^-1 J_lin^T`;
//! - `Locked`: length-controlled actuators held at their lengths
//!   (`B_a^T dq = 0`, their forces free), elastic `K` only:
//!   `Jh = B_s^T C J_lin^T` with `C = K^-1 - K^-1 B_a (B_a^T K^-1 B_a)^-1 B_a^T K^-1`;
//! - `Exact`: the implicit-function derivative of the whole forward problem,
//!   from its full Jacobian `[[K + d(B u - Q_e)/dq, B_L], [B_L^T, 0]]` at the
//!   solution (geometric stiffness of the rod forces, of gravity and of the
//!   other loads included).
//!
//! `J_lin` is the linear (last three) rows of the geometric Jacobian at the
//! point, in the point's body frame, and `B_s^T` the sensor Jacobian (M9).
//! `Jh` is given in the point's body frame ([`Frame::Local`]: the force
//! components along the point's local axes, x = backbone tangent) or in the
//! global frame ([`Frame::Global`], `Jh_global = Jh_local R^T` with `R` the
//! point's rotation).
//!
//! The ellipsoid matrix is `S = Jh^T Jh` (m^2/N^2): its eigenvalues
//! `lambda_1 <= lambda_2 <= lambda_3` and eigenvectors `nu_i` are the squared
//! sensor response per newton and its principal directions; the paper's
//! `M = S^-1` is reported beside it ([`Sensitivity`]).
//!
//! The strain sensitivity `dS` (M12) comes from two nonlinear forward solves,
//! with and without an extra force at the point ([`SensitivityAnalysis::strain_sensitivity`]
//! and the two sweeps).
//!
//! ```
//! use gvs_core::sensitivity::{Frame, SensitivityAnalysis, SensitivityVariant};
//! use gvs_core::{Model, SolveOptions};
//! use nalgebra::Vector3;
//!
//! let model = Model::from_toml_str(include_str!("../robots/rdsr_2module.toml"))?;
//! let act = model.actuation_from_rod_lengths(&[0.146, 0.144, 0.144, 0.269, 0.273, 0.269])?; // S4
//! let sol = model.solve(&act, &[], None, None, &SolveOptions::default())?;
//! // The loads the solution was solved with (none here) are passed again.
//! let mut analysis = SensitivityAnalysis::new(&model, &sol, &[])?;
//! let tip = analysis.sensitivity(model.length, SensitivityVariant::Exact, Frame::Local)?;
//! // S4's tangent lies near its least sensitive axis nu_1 (docs/method.md section 7).
//! assert!(tip.tangent_axis_angles()[0].to_degrees() < 20.0);
//! let ds = analysis.strain_sensitivity(model.length, &Vector3::new(2.0, 0.0, 0.0), Frame::Local)?;
//! assert!(ds > 0.0 && ds < 2e-3); // m, for 2 N along the local tangent
//! # Ok::<(), gvs_core::Error>(())
//! ```

use crate::error::{Error, Result};
use crate::kinematics::{forward, frame_at, jacobian_at, ChainBuffer, PointLoad};
use crate::linalg::DenseLu;
use crate::model::{Control, Model};
use crate::solution::{LoadSpec, StaticSolution};
use crate::solver::{evaluate_system, sensor_lengths_with, solve_statics, SolveOptions, StaticsInput};
use crate::statics::{actuation_matrix, sensor_jacobian};
use crate::workspace::Workspace;
use nalgebra::{DMatrix, Matrix3, SymmetricEigen, Vector3};
use std::fmt;
use std::str::FromStr;

/// Which linearisation of the forward problem gives the sensitivity Jacobian
/// (docs/method.md section 6).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum SensitivityVariant {
    /// The paper's (M11): actuator forces fixed, elastic stiffness `K` only,
    /// `Jh = B_s^T K^-1 J_lin^T`.
    Paper,
    /// Length-controlled actuators locked at their lengths (their forces free),
    /// elastic stiffness `K` only: `Jh = B_s^T C J_lin^T`.
    Locked,
    /// The exact derivative of the forward problem (implicit function theorem
    /// on its full Jacobian at the solution).
    Exact,
}

impl SensitivityVariant {
    /// All variants, in the order paper, locked, exact.
    pub const ALL: [SensitivityVariant; 3] = [Self::Paper, Self::Locked, Self::Exact];

    /// The name accepted by [`FromStr`]: `"paper"`, `"locked"` or `"exact"`.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Paper => "paper",
            Self::Locked => "locked",
            Self::Exact => "exact",
        }
    }
}

impl fmt::Display for SensitivityVariant {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.pad(self.as_str())
    }
}

impl FromStr for SensitivityVariant {
    type Err = Error;

    /// Parses `"paper"`, `"locked"` or `"exact"`; anything else is
    /// [`Error::InvalidArgument`] for argument `variant`.
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "paper" => Ok(Self::Paper),
            "locked" => Ok(Self::Locked),
            "exact" => Ok(Self::Exact),
            other => Err(Error::arg(
                "variant",
                format!("unknown sensitivity variant {other:?}; expected one of \"paper\", \"locked\", \"exact\""),
            )),
        }
    }
}

/// The frame in which forces, `Jh`, `S` and its axes are expressed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Frame {
    /// The body frame of the force point (x = backbone tangent, y and z span the cross-section).
    Local,
    /// The global frame.
    Global,
}

impl Frame {
    /// The name accepted by [`FromStr`]: `"local"` or `"global"`.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Local => "local",
            Self::Global => "global",
        }
    }
}

impl fmt::Display for Frame {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.pad(self.as_str())
    }
}

impl FromStr for Frame {
    type Err = Error;

    /// Parses `"local"` or `"global"`; anything else is
    /// [`Error::InvalidArgument`] for argument `frame`.
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "local" => Ok(Self::Local),
            "global" => Ok(Self::Global),
            other => {
                Err(Error::arg("frame", format!("unknown frame {other:?}; expected one of \"local\", \"global\"")))
            }
        }
    }
}

/// The sensitivity ellipsoid at one body point.
#[derive(Clone, Debug, PartialEq)]
pub struct Sensitivity {
    /// `Jh` (n_sensors x 3), m/N: sensor length change per newton of force at
    /// the point, force components in [`Sensitivity::frame`].
    pub jacobian: DMatrix<f64>,
    /// `S = Jh^T Jh` (3 x 3, symmetric), m^2/N^2, in [`Sensitivity::frame`].
    pub matrix: Matrix3<f64>,
    /// Eigenvalues of `S`, ascending (`lambda_1 <= lambda_2 <= lambda_3`),
    /// m^2/N^2; `sqrt(lambda_i)` is the sensor-length change (m, 2-norm over
    /// the sensors) per newton along `nu_i`.
    pub eigenvalues: Vector3<f64>,
    /// Orthonormal eigenvectors `nu_i` of `S` as columns, in the order of
    /// [`Sensitivity::eigenvalues`], in [`Sensitivity::frame`]. Each is signed
    /// so that its largest-magnitude component is positive.
    pub axes: Matrix3<f64>,
    /// `lambda_xl = t^T S t` along the unit backbone tangent `t` at the point
    /// (the local x axis; `R e_x` in the global frame), m^2/N^2.
    pub lambda_tangent: f64,
    /// The paper's "percentage change" `100 |lambda_xl - lambda_1| / lambda_1`, %
    /// (infinite or NaN when `lambda_1` is 0).
    pub tangent_percent: f64,
    /// The paper's `M = S^-1` (N^2/m^2) in [`Sensitivity::frame`]; `None` when
    /// `S` is singular (`lambda_1 <= 1e-12 lambda_3`, e.g. at the base or with
    /// fewer than three independent sensor responses).
    pub paper_m: Option<Matrix3<f64>>,
    /// The linearisation used.
    pub variant: SensitivityVariant,
    /// The frame of `jacobian`, `matrix`, `axes` and `tangent`.
    pub frame: Frame,
    /// Arc length of the force point along the backbone, m.
    pub at: f64,
    /// Rotation `R` of the point's body frame in the global frame (columns: the
    /// local axes in global coordinates).
    pub rotation: Matrix3<f64>,
    /// The unit backbone tangent at the point in [`Sensitivity::frame`]
    /// (`[1, 0, 0]` in the local frame).
    pub tangent: Vector3<f64>,
}

/// `e / |e|`, or an error for argument `name` when `e` is zero or not finite.
fn unit(e: &Vector3<f64>, name: &str) -> Result<Vector3<f64>> {
    let n = e.norm();
    if !n.is_finite() || e.iter().any(|v| !v.is_finite()) {
        return Err(Error::arg(name, format!("must be a finite vector, got {:?}", e.as_slice())));
    }
    if n == 0.0 {
        return Err(Error::arg(name, "must be a non-zero vector, got [0, 0, 0]"));
    }
    Ok(e / n)
}

impl Sensitivity {
    /// The ellipsoid of a given `Jh` (n_sensors x 3, m/N) in `frame`, for a
    /// point with body rotation `rotation` (global) at arc length `at` (m).
    pub fn from_jacobian(
        jacobian: DMatrix<f64>,
        rotation: Matrix3<f64>,
        variant: SensitivityVariant,
        frame: Frame,
        at: f64,
    ) -> Result<Self> {
        if jacobian.ncols() != 3 {
            return Err(Error::arg("jacobian", format!("expected 3 columns, got {}", jacobian.ncols())));
        }
        if jacobian.iter().any(|v| !v.is_finite()) {
            return Err(Error::arg("jacobian", "has non-finite entries"));
        }
        let jtj = jacobian.transpose() * &jacobian;
        let mut s = Matrix3::from_fn(|i, j| jtj[(i, j)]);
        s = (s + s.transpose()) * 0.5;
        let eig = SymmetricEigen::new(s);
        let mut order = [0usize, 1, 2];
        order.sort_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
        let mut eigenvalues = Vector3::zeros();
        let mut axes = Matrix3::zeros();
        for (k, &i) in order.iter().enumerate() {
            // S is positive semi-definite: clip rounding below zero.
            eigenvalues[k] = eig.eigenvalues[i].max(0.0);
            let mut v: Vector3<f64> = eig.eigenvectors.column(i).into_owned();
            v /= v.norm();
            let imax = v.iamax();
            if v[imax] < 0.0 {
                v = -v;
            }
            axes.set_column(k, &v);
        }
        let tangent = match frame {
            Frame::Local => Vector3::x(),
            Frame::Global => rotation.column(0).into_owned(),
        };
        let lambda_tangent = (tangent.transpose() * s * tangent)[0];
        let tangent_percent = 100.0 * (lambda_tangent - eigenvalues[0]).abs() / eigenvalues[0];
        let paper_m = if eigenvalues[0] > 1e-12 * eigenvalues[2] && eigenvalues[0] > 0.0 {
            let inv = Matrix3::from_diagonal(&eigenvalues.map(|l| 1.0 / l));
            Some(axes * inv * axes.transpose())
        } else {
            None
        };
        Ok(Self {
            jacobian,
            matrix: s,
            eigenvalues,
            axes,
            lambda_tangent,
            tangent_percent,
            paper_m,
            variant,
            frame,
            at,
            rotation,
            tangent,
        })
    }

    /// `lambda_e = e^T S e` along the unit vector of `direction` (given in
    /// [`Sensitivity::frame`]; normalised here), m^2/N^2. Errors for a zero or
    /// non-finite direction (argument `direction`).
    pub fn value_along(&self, direction: &Vector3<f64>) -> Result<f64> {
        let e = unit(direction, "direction")?;
        Ok((e.transpose() * self.matrix * e)[0])
    }

    /// The unit principal axis `nu_i` (`i` = 0, 1, 2 for `lambda_1..3`) in [`Sensitivity::frame`].
    pub fn axis(&self, i: usize) -> Vector3<f64> {
        self.axes.column(i).into_owned()
    }

    /// The angle (rad, in `[0, pi/2]`: axes have no sign) between `direction`
    /// (in [`Sensitivity::frame`]) and the principal axis `nu_i`.
    pub fn angle_to_axis(&self, direction: &Vector3<f64>, i: usize) -> Result<f64> {
        if i > 2 {
            return Err(Error::arg("i", format!("axis index must be 0, 1 or 2, got {i}")));
        }
        let e = unit(direction, "direction")?;
        Ok(e.dot(&self.axis(i)).abs().min(1.0).acos())
    }

    /// The angles (rad, in `[0, pi/2]`) between the backbone tangent and `nu_1`, `nu_2`, `nu_3`.
    pub fn tangent_axis_angles(&self) -> [f64; 3] {
        [0, 1, 2].map(|i| self.tangent.dot(&self.axis(i)).abs().min(1.0).acos())
    }

    /// The same ellipsoid expressed in `frame`: `Jh_global = Jh_local R^T`,
    /// `S_global = R S_local R^T`, axes rotated by `R` (and the inverse).
    /// Eigenvalues, `lambda_tangent` and the percentage do not change.
    pub fn in_frame(&self, frame: Frame) -> Sensitivity {
        if frame == self.frame {
            return self.clone();
        }
        let r = match frame {
            Frame::Global => self.rotation,
            Frame::Local => self.rotation.transpose(),
        };
        let mut out = self.clone();
        out.frame = frame;
        out.jacobian = &self.jacobian * DMatrix::from_fn(3, 3, |i, j| r[(j, i)]);
        out.matrix = r * self.matrix * r.transpose();
        out.axes = r * self.axes;
        out.tangent = r * self.tangent;
        out.paper_m = self.paper_m.map(|m| r * m * r.transpose());
        out
    }
}

/// The result of a strain-sensitivity sweep: one entry per sample, plain arrays.
#[derive(Clone, Debug, PartialEq)]
pub struct StrainSweep {
    /// The swept parameter: the angle (rad) in the plane for
    /// [`SensitivityAnalysis::sweep_direction`], the force magnitude (N) for
    /// [`SensitivityAnalysis::sweep_magnitude`].
    pub samples: Vec<f64>,
    /// The extra force of each sample, N, in the frame the sweep was asked in.
    pub forces: Vec<Vector3<f64>>,
    /// `dS` (M12) of each sample, m.
    pub ds: Vec<f64>,
    /// Newton/LM iterations over all samples' forward solves.
    pub iterations: usize,
}

/// Cached factors of the locked variant: `Y = K^-1 B_a` and the LU of `B_a^T K^-1 B_a`.
#[derive(Debug)]
struct LockedFactors {
    k_inv_ba: DMatrix<f64>,
    ba: DMatrix<f64>,
    schur: DenseLu,
}

/// Sensitivity analysis at one forward solution: validates the solution and
/// its loads once, caches the factorisations each variant needs (elastic `K`,
/// the locked Schur complement, the full forward Jacobian) and keeps the
/// buffers of the nonlinear forward solves of `dS`, so that many points,
/// variants and sweeps can be evaluated cheaply.
#[derive(Debug)]
pub struct SensitivityAnalysis<'a> {
    model: &'a Model,
    solution: &'a StaticSolution,
    /// The solution's loads resolved on the chain, global frame.
    loads: Vec<PointLoad>,
    /// The solution's loads plus one slot for the probing force.
    trial_loads: Vec<PointLoad>,
    /// One entry per actuator: target length change (m, length-controlled) or tension (N).
    actuation: Vec<f64>,
    ws: Workspace,
    chain: ChainBuffer<f64>,
    /// `B_s^T` (n_sensors x n) at the solution.
    sensor_jac: DMatrix<f64>,
    k_lu: Option<DenseLu>,
    locked: Option<LockedFactors>,
    exact_lu: Option<DenseLu>,
    col: Vec<f64>,
    lengths: Vec<f64>,
    opts: SolveOptions,
    residual_norm: f64,
}

/// Largest scaled equilibrium residual accepted for a solution and its loads
/// (solutions converge to 1e-10 by default; a missing or wrong load shows at
/// the percent level).
const EQUILIBRIUM_TOLERANCE: f64 = 1e-6;

impl<'a> SensitivityAnalysis<'a> {
    /// Prepares the analysis of `solution` (a converged forward solution of
    /// `model`) solved with the point loads `loads` (global frame; the
    /// solution does not store them) and the solution's own gravity. The
    /// actuator inputs are taken from the solution: the length changes of the
    /// length-controlled actuators and the tensions of the force-controlled ones.
    ///
    /// Errors ([`Error::InvalidArgument`]): `solution` from another model or
    /// with wrongly sized vectors; `loads` outside the backbone, non-finite,
    /// or not the loads the solution is in equilibrium with (scaled residual
    /// above `max(1e-6, 10 x the solution's reported residual)`).
    pub fn new(model: &'a Model, solution: &'a StaticSolution, loads: &[LoadSpec]) -> Result<Self> {
        solution.check_model(model)?;
        let (na, ns) = (model.actuators.len(), model.sensors.len());
        if solution.u.len() != na || solution.actuator_lengths.len() != na || solution.sensor_lengths.len() != ns {
            return Err(Error::arg(
                "solution",
                format!(
                    "expected {na} actuator forces, {na} actuator lengths and {ns} sensor lengths, got {}, {} and {}",
                    solution.u.len(),
                    solution.actuator_lengths.len(),
                    solution.sensor_lengths.len()
                ),
            ));
        }
        if solution.q.iter().chain(&solution.u).any(|v| !v.is_finite()) {
            return Err(Error::arg("solution", "has non-finite coordinates or actuator forces"));
        }
        let resolved = loads
            .iter()
            .enumerate()
            .map(|(i, l)| {
                PointLoad::at(model, l.at, l.force, l.moment).map_err(|_| {
                    Error::arg(
                        "loads",
                        format!("load {i} at {} m lies outside the backbone [0, {}] m", l.at, model.length),
                    )
                })
            })
            .collect::<Result<Vec<_>>>()?;
        let actuation: Vec<f64> = model
            .actuators
            .iter()
            .enumerate()
            .map(|(k, a)| match a.control {
                Control::Length => solution.actuator_lengths[k],
                Control::Force => solution.u[k],
            })
            .collect();
        let mut ws = Workspace::new(model);
        ws.set_state(model, &solution.q, &solution.u);
        let input = StaticsInput { actuation: &actuation, loads: &resolved, gravity: solution.gravity };
        let residual_norm = evaluate_system(model, &mut ws, &input, false)?;
        let limit = EQUILIBRIUM_TOLERANCE.max(10.0 * solution.report.residual_norm);
        if residual_norm.is_nan() || residual_norm > limit {
            return Err(Error::arg(
                "loads",
                format!(
                    "the solution is not in equilibrium with these loads and its gravity (scaled residual \
                     {residual_norm:.3e} > {limit:.1e}): pass the loads it was solved with"
                ),
            ));
        }
        let mut chain = ChainBuffer::new(model);
        forward(model, &mut chain, &solution.q);
        let mut trial_loads = Vec::with_capacity(resolved.len() + 1);
        trial_loads.extend_from_slice(&resolved);
        Ok(Self {
            model,
            solution,
            loads: resolved,
            trial_loads,
            actuation,
            col: vec![0.0; ws.z.len()],
            ws,
            chain,
            sensor_jac: sensor_jacobian(model, &solution.q),
            k_lu: None,
            locked: None,
            exact_lu: None,
            lengths: vec![0.0; ns],
            opts: SolveOptions::default(),
            residual_norm,
        })
    }

    /// Uses `opts` for the nonlinear forward solves of `dS` and the sweeps
    /// (default: [`SolveOptions::default`]).
    pub fn with_options(mut self, opts: SolveOptions) -> Self {
        self.opts = opts;
        self
    }

    /// The scaled equilibrium residual of the solution with its loads (checked at construction).
    pub fn residual_norm(&self) -> f64 {
        self.residual_norm
    }

    /// The geometric Jacobian's linear rows at arc length `at` (m), transposed
    /// (`J_lin^T`, n x 3, body frame), and the point's rotation (global).
    fn point_jacobian(&self, at: f64) -> Result<(DMatrix<f64>, Matrix3<f64>)> {
        let p = self.model.locate(at)?;
        let (g, j) = jacobian_at(self.model, &self.chain, &self.solution.q, &p);
        let n = self.model.n_dof;
        Ok((DMatrix::from_fn(n, 3, |i, c| j[(3 + c, i)]), g.r))
    }

    fn k_factor(&mut self) -> Result<&mut DenseLu> {
        if self.k_lu.is_none() {
            let mut lu = DenseLu::new(self.model.n_dof);
            if !lu.factor(&self.model.stiffness) {
                return Err(Error::arg("model", "the generalised stiffness K is singular"));
            }
            self.k_lu = Some(lu);
        }
        Ok(self.k_lu.as_mut().expect("factored above"))
    }

    /// `K^-1 A` column by column.
    fn k_solve(&mut self, a: &DMatrix<f64>) -> Result<DMatrix<f64>> {
        let n = self.model.n_dof;
        let mut col = vec![0.0; n];
        let mut out = DMatrix::zeros(n, a.ncols());
        let lu = self.k_factor()?;
        for c in 0..a.ncols() {
            col.copy_from_slice(a.column(c).as_slice());
            lu.solve_in_place(&mut col);
            out.column_mut(c).copy_from_slice(&col);
        }
        Ok(out)
    }

    fn locked_factors(&mut self) -> Result<()> {
        if self.locked.is_some() {
            return Ok(());
        }
        let b = actuation_matrix(self.model, &self.solution.q);
        let idx: Vec<usize> = self.model.length_controlled().collect();
        let ba = DMatrix::from_fn(self.model.n_dof, idx.len(), |i, l| b[(i, idx[l])]);
        let k_inv_ba = self.k_solve(&ba)?;
        let schur_m = ba.transpose() * &k_inv_ba;
        let mut schur = DenseLu::new(idx.len());
        if !idx.is_empty() && !schur.factor(&schur_m) {
            return Err(Error::arg(
                "variant",
                "\"locked\": B_a^T K^-1 B_a is singular (the length-controlled actuators are not independent)",
            ));
        }
        self.locked = Some(LockedFactors { k_inv_ba, ba, schur });
        Ok(())
    }

    fn exact_factor(&mut self) -> Result<()> {
        if self.exact_lu.is_some() {
            return Ok(());
        }
        self.ws.set_state(self.model, &self.solution.q, &self.solution.u);
        let input = StaticsInput { actuation: &self.actuation, loads: &self.loads, gravity: self.solution.gravity };
        evaluate_system(self.model, &mut self.ws, &input, true)?;
        let mut lu = DenseLu::new(self.ws.z.len());
        if !lu.factor(&self.ws.jac) {
            return Err(Error::arg(
                "solution",
                "\"exact\": the forward Jacobian is singular at this solution (a limit or bifurcation point)",
            ));
        }
        self.exact_lu = Some(lu);
        Ok(())
    }

    /// The sensitivity Jacobian `Jh` (n_sensors x 3, m/N) of `variant` at arc
    /// length `at` (m), for force components in `frame`, and the point's body
    /// rotation `R` (global). `Jh_global = Jh_local R^T`.
    ///
    /// Errors: `at` outside the backbone ([`Error::InvalidArgument`] `at`).
    pub fn jacobian(
        &mut self,
        at: f64,
        variant: SensitivityVariant,
        frame: Frame,
    ) -> Result<(DMatrix<f64>, Matrix3<f64>)> {
        let (jt, r) = self.point_jacobian(at)?;
        let n = self.model.n_dof;
        // dq per newton of body-frame force (n x 3).
        let dq = match variant {
            SensitivityVariant::Paper => self.k_solve(&jt)?,
            SensitivityVariant::Locked => {
                let x = self.k_solve(&jt)?;
                self.locked_factors()?;
                let lf = self.locked.as_mut().expect("factored above");
                let mut w = lf.ba.transpose() * &x;
                let mut col = vec![0.0; w.nrows()];
                for c in 0..3 {
                    col.copy_from_slice(w.column(c).as_slice());
                    lf.schur.solve_in_place(&mut col);
                    w.column_mut(c).copy_from_slice(&col);
                }
                x - &lf.k_inv_ba * w
            }
            SensitivityVariant::Exact => {
                self.exact_factor()?;
                let lu = self.exact_lu.as_mut().expect("factored above");
                let mut dq = DMatrix::zeros(n, 3);
                for c in 0..3 {
                    self.col.iter_mut().for_each(|v| *v = 0.0);
                    self.col[..n].copy_from_slice(jt.column(c).as_slice());
                    lu.solve_in_place(&mut self.col);
                    dq.column_mut(c).copy_from_slice(&self.col[..n]);
                }
                dq
            }
        };
        let jh = &self.sensor_jac * dq;
        Ok(match frame {
            Frame::Local => (jh, r),
            Frame::Global => (jh * DMatrix::from_fn(3, 3, |i, j| r[(j, i)]), r),
        })
    }

    /// The sensitivity ellipsoid of `variant` at arc length `at` (m) in `frame`.
    pub fn sensitivity(&mut self, at: f64, variant: SensitivityVariant, frame: Frame) -> Result<Sensitivity> {
        let (jh, r) = self.jacobian(at, variant, frame)?;
        Sensitivity::from_jacobian(jh, r, variant, frame, at)
    }

    /// `force` (N, in `frame` at the point of `at`) as a global force: a local
    /// force is turned by the point's rotation at the solution, then held
    /// fixed in the global frame (a dead load, like every load of the engine).
    fn global_force(&self, at: f64, force: &Vector3<f64>, frame: Frame) -> Result<(PointLoad, Vector3<f64>)> {
        if force.iter().any(|v| !v.is_finite()) {
            return Err(Error::arg("force", format!("must be finite, got {:?}", force.as_slice())));
        }
        let p = self.model.locate(at)?;
        let f = match frame {
            Frame::Global => *force,
            Frame::Local => frame_at(self.model, &self.chain, &self.solution.q, &p).r * force,
        };
        Ok((PointLoad { point: p, force: f, moment: Vector3::zeros() }, f))
    }

    /// Solves the forward problem with the solution's loads plus `extra`,
    /// warm-started from the solution, and returns `dS` against the solution's
    /// sensor lengths.
    fn solve_ds(&mut self, extra: PointLoad, iterations: &mut usize) -> Result<f64> {
        // Every probe starts from the factorised Jacobian at the solution (none
        // when it is singular): the answer does not depend on earlier probes.
        let _ = self.exact_factor();
        let Self { model, solution, loads, actuation, opts, ws, trial_loads, lengths, exact_lu, .. } = self;
        let base = exact_lu.as_ref();
        let (ds, it) = probe_ds(model, solution, loads, actuation, opts, base, extra, ws, trial_loads, lengths)?;
        *iterations += it;
        Ok(ds)
    }

    /// `dS` of every probing load in `extras`, each as [`Self::solve_ds`] (the
    /// same result, whatever the order or the thread): on every core with the
    /// `parallel` feature (one workspace per worker). The first failure in
    /// sample order is the error.
    fn solve_ds_many(&mut self, extras: &[PointLoad], iterations: &mut usize) -> Result<Vec<f64>> {
        #[cfg(feature = "parallel")]
        {
            use rayon::prelude::*;
            let _ = self.exact_factor();
            let Self { model, solution, loads, actuation, opts, exact_lu, .. } = self;
            let (model, solution, loads, actuation, opts) = (*model, *solution, &loads[..], &actuation[..], *opts);
            let base = exact_lu.as_ref();
            // One task per sample: their costs differ by orders of magnitude (a
            // probe that needs a load continuation takes 100x one that does not),
            // so equal halves would leave one core idle.
            let results: Vec<Result<(f64, usize)>> = extras
                .par_iter()
                .with_max_len(1)
                .map_init(
                    || (Workspace::new(model), Vec::with_capacity(loads.len() + 1), vec![0.0; model.sensors.len()]),
                    |(ws, trial, lengths), extra| {
                        probe_ds(model, solution, loads, actuation, &opts, base, *extra, ws, trial, lengths)
                    },
                )
                .collect();
            let mut out = Vec::with_capacity(extras.len());
            for r in results {
                let (ds, it) = r?;
                *iterations += it;
                out.push(ds);
            }
            Ok(out)
        }
        #[cfg(not(feature = "parallel"))]
        {
            extras.iter().map(|e| self.solve_ds(*e, iterations)).collect()
        }
    }

    /// The strain sensitivity `dS` (M12), m: the 2-norm over the sensor pieces
    /// of the change of their length changes when `force` (N, in `frame`;
    /// a local force is turned into the global frame with the point's rotation
    /// at the solution and then held fixed) is added at arc length `at` (m),
    /// by a nonlinear forward solve warm-started from the solution, with the
    /// same actuator inputs, loads and gravity. The force-free reference is
    /// the solution itself.
    pub fn strain_sensitivity(&mut self, at: f64, force: &Vector3<f64>, frame: Frame) -> Result<f64> {
        let (extra, _) = self.global_force(at, force, frame)?;
        let mut it = 0;
        self.solve_ds(extra, &mut it)
    }

    /// `dS` (M12) for a force of fixed `magnitude` (N) rotating in the plane of
    /// the two directions `plane` (in `frame`; the second is orthogonalised
    /// against the first, e.g. two eigenvectors of a [`Sensitivity`] in the
    /// same frame): samples at the angles `2 pi k / n`, k = 0..n-1, force
    /// `magnitude (cos a e1 + sin a e2)`. Each sample is the
    /// [`Self::strain_sensitivity`] of its force (warm-started from the
    /// solution), so samples are independent and, with the `parallel`
    /// feature, solved on every core, with the same results.
    pub fn sweep_direction(
        &mut self,
        at: f64,
        frame: Frame,
        plane: [Vector3<f64>; 2],
        magnitude: f64,
        n: usize,
    ) -> Result<StrainSweep> {
        let e1 = unit(&plane[0], "plane")?;
        let b = unit(&plane[1], "plane")?;
        let b = b - e1 * e1.dot(&b);
        if b.norm() < 1e-9 {
            return Err(Error::arg("plane", "the two directions are parallel: they span no plane"));
        }
        let e2 = b / b.norm();
        if !magnitude.is_finite() || magnitude < 0.0 {
            return Err(Error::arg("magnitude", format!("must be finite and >= 0 N, got {magnitude}")));
        }
        if n == 0 {
            return Err(Error::arg("n", "at least one sample is needed, got 0"));
        }
        self.model.locate(at)?;
        let mut out = StrainSweep {
            samples: Vec::with_capacity(n),
            forces: Vec::with_capacity(n),
            ds: Vec::with_capacity(n),
            iterations: 0,
        };
        let mut extras = Vec::with_capacity(n);
        for k in 0..n {
            let a = 2.0 * std::f64::consts::PI * k as f64 / n as f64;
            let f = (e1 * a.cos() + e2 * a.sin()) * magnitude;
            extras.push(self.global_force(at, &f, frame)?.0);
            out.samples.push(a);
            out.forces.push(f);
        }
        out.ds = self.solve_ds_many(&extras, &mut out.iterations)?;
        Ok(out)
    }

    /// `dS` (M12) for a force along `direction` (in `frame`, normalised here)
    /// growing from 0 to `max_force` (N) in `n >= 2` equal steps
    /// (`max_force k / (n - 1)`, k = 0..n-1), each sample as in
    /// [`Self::sweep_direction`].
    pub fn sweep_magnitude(
        &mut self,
        at: f64,
        frame: Frame,
        direction: &Vector3<f64>,
        max_force: f64,
        n: usize,
    ) -> Result<StrainSweep> {
        let e = unit(direction, "direction")?;
        if !max_force.is_finite() || max_force < 0.0 {
            return Err(Error::arg("max_force", format!("must be finite and >= 0 N, got {max_force}")));
        }
        if n < 2 {
            return Err(Error::arg("n", format!("at least two samples (0 and max_force) are needed, got {n}")));
        }
        self.model.locate(at)?;
        let mut out = StrainSweep {
            samples: Vec::with_capacity(n),
            forces: Vec::with_capacity(n),
            ds: Vec::with_capacity(n),
            iterations: 0,
        };
        let mut extras = Vec::with_capacity(n - 1);
        for k in 0..n {
            let m = max_force * k as f64 / (n - 1) as f64;
            let f = e * m;
            if k > 0 {
                extras.push(self.global_force(at, &f, frame)?.0);
            }
            out.samples.push(m);
            out.forces.push(f);
        }
        out.ds.push(0.0);
        out.ds.extend(self.solve_ds_many(&extras, &mut out.iterations)?);
        Ok(out)
    }
}

/// `dS` (M12) of the probing load `extra`: the forward problem with the
/// solution's `loads` plus `extra`, warm-started from the solution with its
/// inputs recorded (a continuation, when one is needed, ramps `extra` in from
/// the solution), and the 2-norm of the change of the sensor length changes.
/// The solve starts from `base_lu`, the factorised forward Jacobian at the
/// solution (none: from a fresh Jacobian), whatever `ws` held before.
/// Returns `(dS, iterations)`.
#[allow(clippy::too_many_arguments)]
fn probe_ds(
    model: &Model,
    solution: &StaticSolution,
    loads: &[PointLoad],
    actuation: &[f64],
    opts: &SolveOptions,
    base_lu: Option<&DenseLu>,
    extra: PointLoad,
    ws: &mut Workspace,
    trial: &mut Vec<PointLoad>,
    lengths: &mut [f64],
) -> Result<(f64, usize)> {
    let base = StaticsInput { actuation, loads, gravity: solution.gravity };
    ws.set_state_with_input(model, &solution.q, &solution.u, &base);
    match base_lu {
        Some(lu) => {
            ws.lu.copy_from(lu);
            ws.jacobian_factored = true;
            ws.jac_z.copy_from_slice(&ws.z);
        }
        None => ws.jacobian_factored = false,
    }
    trial.clear();
    trial.extend_from_slice(loads);
    trial.push(extra);
    let input = StaticsInput { actuation, loads: trial, gravity: solution.gravity };
    let report = solve_statics(model, ws, &input, true, opts)?;
    sensor_lengths_with(model, ws.q(), ws.statics.strains_at(ws.q()), lengths);
    let ds = lengths.iter().zip(&solution.sensor_lengths).map(|(a, b)| (a - b) * (a - b)).sum::<f64>().sqrt();
    Ok((ds, report.iterations))
}

impl StaticSolution {
    /// The sensitivity ellipsoid of `variant` at arc length `at` (m) in
    /// `frame`, for this solution of `model` solved with the point loads
    /// `loads` (see [`SensitivityAnalysis::new`] for the checks). For several
    /// points or variants build one [`SensitivityAnalysis`] instead.
    pub fn sensitivity(
        &self,
        model: &Model,
        loads: &[LoadSpec],
        at: f64,
        variant: SensitivityVariant,
        frame: Frame,
    ) -> Result<Sensitivity> {
        SensitivityAnalysis::new(model, self, loads)?.sensitivity(at, variant, frame)
    }

    /// The strain sensitivity `dS` (M12, m) of an extra `force` (N, in
    /// `frame`) at arc length `at` (m); see [`SensitivityAnalysis::strain_sensitivity`].
    pub fn strain_sensitivity(
        &self,
        model: &Model,
        loads: &[LoadSpec],
        at: f64,
        force: &Vector3<f64>,
        frame: Frame,
    ) -> Result<f64> {
        SensitivityAnalysis::new(model, self, loads)?.strain_sensitivity(at, force, frame)
    }
}
