//! The mutable [`Workspace`]: every buffer a solve writes, sized once for a model.

use crate::kinematics::PointLoad;
use crate::linalg::DenseLu;
use crate::model::{Control, Model};
use crate::statics::{actuation_matrix, StaticsBuffer};
use nalgebra::DMatrix;

/// Buffers of the forward solver. One per thread; reuse it across solves.
#[derive(Debug)]
pub struct Workspace {
    /// Statics buffers (frames, `Q_e`, `B u`).
    pub statics: StaticsBuffer,
    /// Unknowns `[q; u_L]`.
    pub z: Vec<f64>,
    pub(crate) z_start: Vec<f64>,
    pub(crate) z_trial: Vec<f64>,
    pub(crate) dz: Vec<f64>,
    /// Residual `[K q + B u - Q_e; y_L - target]`.
    pub residual: Vec<f64>,
    /// Full Jacobian of the residual.
    pub jac: DMatrix<f64>,
    pub(crate) jtj: DMatrix<f64>,
    pub(crate) jtj_damped: DMatrix<f64>,
    pub(crate) rs: Vec<f64>,
    pub(crate) lu: DenseLu,
    pub(crate) col: Vec<f64>,
    /// All actuator forces (N, tension positive) of the current iterate.
    pub u: Vec<f64>,
    pub(crate) loads: Vec<PointLoad>,
    /// Indices of the length-controlled actuators, in model order.
    pub length_idx: Vec<usize>,
    /// Scaled residual of the last evaluation.
    pub residual_norm: f64,
    pub(crate) k_max: f64,
    /// Whether `lu` holds the factorised Jacobian of a recent iterate (used for chord steps).
    pub(crate) jacobian_factored: bool,
    pub(crate) length_row_scale: f64,
}

impl Workspace {
    /// Buffers for `model`.
    pub fn new(model: &Model) -> Self {
        let n = model.n_dof;
        let length_idx: Vec<usize> = model.length_controlled().collect();
        let m = n + length_idx.len();
        let k_max = (0..n).map(|i| model.stiffness[(i, i)]).fold(0.0, f64::max);
        let b = actuation_matrix(model, &vec![0.0; n]);
        let b_max = b.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        let length_row_scale = if b_max > 0.0 { k_max / b_max } else { 1.0 };
        Self {
            statics: StaticsBuffer::new(model),
            z: vec![0.0; m],
            z_start: vec![0.0; m],
            z_trial: vec![0.0; m],
            dz: vec![0.0; m],
            residual: vec![0.0; m],
            jac: DMatrix::zeros(m, m),
            jtj: DMatrix::zeros(m, m),
            jtj_damped: DMatrix::zeros(m, m),
            rs: vec![1.0; m],
            lu: DenseLu::new(m),
            col: vec![0.0; n],
            u: vec![0.0; model.actuators.len()],
            loads: Vec::with_capacity(8),
            length_idx,
            residual_norm: f64::INFINITY,
            k_max,
            length_row_scale,
            jacobian_factored: false,
        }
    }

    /// Generalised coordinates of the current state.
    pub fn q(&self) -> &[f64] {
        &self.z[..self.statics.qe.len()]
    }

    /// Sets the state (warm start): coordinates and all actuator forces.
    pub fn set_state(&mut self, model: &Model, q: &[f64], u: &[f64]) {
        let n = model.n_dof;
        self.z[..n].copy_from_slice(q);
        for (l, &k) in self.length_idx.iter().enumerate() {
            self.z[n + l] = u[k];
        }
    }

    /// All actuator forces of the current state, N.
    pub fn u(&self) -> &[f64] {
        &self.u
    }

    /// Fills `u` from the unknowns, force-controlled entries left as they are.
    pub(crate) fn expand_u(&mut self, model: &Model) {
        let n = model.n_dof;
        for (l, &k) in self.length_idx.iter().enumerate() {
            self.u[k] = self.z[n + l];
        }
    }

    /// Fills `u`: unknowns for length-controlled actuators, scaled commanded tensions for the others.
    pub(crate) fn expand_u_scaled(&mut self, model: &Model, actuation: &[f64], lambda: f64) {
        for (k, a) in model.actuators.iter().enumerate() {
            if a.control == Control::Force {
                self.u[k] = actuation[k] * lambda;
            }
        }
        self.expand_u(model);
    }
}
