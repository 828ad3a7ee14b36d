//! The mutable [`Workspace`]: every buffer a solve writes, sized once for a model.

use crate::kinematics::PointLoad;
use crate::linalg::DenseLu;
use crate::model::{Control, Model};
use crate::solver::StaticsInput;
use crate::stability::StabilityBuffer;
use crate::statics::{actuation_matrix, StaticsBuffer};
use nalgebra::{DMatrix, Matrix3, Vector3};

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
    /// All actuator forces (N, tension positive) of the current iterate.
    pub u: Vec<f64>,
    pub(crate) loads: Vec<PointLoad>,
    /// Indices of the length-controlled actuators, in model order.
    pub length_idx: Vec<usize>,
    /// Scaled residual of the last evaluation.
    pub residual_norm: f64,
    /// The scale of the equilibrium rows' convergence test at the last
    /// evaluation (largest generalised force, plus the floor).
    pub(crate) residual_scale: f64,
    pub(crate) k_max: f64,
    /// Whether `lu` holds the factorised Jacobian of a recent iterate (used for chord steps).
    pub(crate) jacobian_factored: bool,
    pub(crate) length_row_scale: f64,
    /// Inputs of the state in `z` when it is a solution (the start of a
    /// continuation from a warm start): actuation, loads, gravity.
    pub(crate) prev_actuation: Vec<f64>,
    pub(crate) prev_loads: Vec<PointLoad>,
    pub(crate) prev_gravity: Vector3<f64>,
    /// Whether `prev_*` hold the inputs `z` is in equilibrium with.
    pub(crate) has_prev_input: bool,
    /// The blended inputs of the current evaluation (continuation parameter lambda).
    pub(crate) cur_actuation: Vec<f64>,
    pub(crate) cur_gravity: Vector3<f64>,
    /// Residual offset of the Newton homotopy `r(z) - (1 - lambda) r(z_start)`,
    /// used for warm starts whose inputs are unknown.
    pub(crate) offset: Vec<f64>,
    pub(crate) offset_weight: f64,
    /// Whether the current solve follows the Newton homotopy (inputs of the start unknown).
    pub(crate) offset_mode: bool,

    /// Rotations of the chain nodes at the previous accepted iterate and at the
    /// last continuation point.
    pub(crate) prev_rot: Vec<Matrix3<f64>>,
    pub(crate) anchor_rot: Vec<Matrix3<f64>>,
    /// Continuation tangent `dz/dlambda`.
    pub(crate) tangent: Vec<f64>,
    /// Scratch of the continuation tangent: the load change (new loads and the
    /// start's loads negated) and its generalised forces.
    pub(crate) load_change: Vec<PointLoad>,
    pub(crate) load_change_forces: Vec<f64>,
    /// Turn (rad) of the direct attempt's first step when that step was a full
    /// Newton step on the tangent at the start and turned too far (else NaN):
    /// the continuation's first predictor to the end would repeat it.
    pub(crate) direct_turn: f64,
    /// Scaled norm of the last accepted step.
    pub(crate) last_step: f64,
    /// Largest rotation of any section by one accepted step of the last solve, rad.
    pub(crate) max_step_turn: f64,
    /// Turn of the last measured step, rad.
    pub(crate) last_turn: f64,
    /// Counter of Newton attempts (inputs and load fraction fixed within one),
    /// and the attempt `jac` was assembled in.
    pub(crate) ctx: u64,
    pub(crate) jac_ctx: u64,
    /// The unknowns at which `jac` was assembled.
    pub(crate) jac_z: Vec<f64>,
    /// Stability of the Jacobian held in `jac` (None: not yet computed for it).
    pub(crate) jac_stability: Option<(bool, f64, f64)>,
    /// Buffers of the projected-stiffness stability test.
    pub(crate) stability: StabilityBuffer,
    /// Broyden steps of the current chord sequence and their scaled squared norms.
    pub(crate) broyden_s: Vec<Vec<f64>>,
    pub(crate) broyden_norm2: Vec<f64>,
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
            u: vec![0.0; model.actuators.len()],
            loads: Vec::with_capacity(8),
            length_idx,
            residual_norm: f64::INFINITY,
            residual_scale: 0.0,
            k_max,
            length_row_scale,
            jacobian_factored: false,
            prev_actuation: vec![0.0; model.actuators.len()],
            prev_loads: Vec::with_capacity(8),
            prev_gravity: Vector3::zeros(),
            has_prev_input: false,
            cur_actuation: vec![0.0; model.actuators.len()],
            cur_gravity: Vector3::zeros(),
            offset: vec![0.0; m],
            offset_weight: 0.0,
            offset_mode: false,

            prev_rot: vec![Matrix3::identity(); model.segments.len() + 1],
            anchor_rot: vec![Matrix3::identity(); model.segments.len() + 1],
            tangent: vec![0.0; m],
            load_change: Vec::with_capacity(16),
            load_change_forces: vec![0.0; n],
            direct_turn: f64::NAN,
            last_step: 0.0,
            max_step_turn: 0.0,
            last_turn: 0.0,
            ctx: 0,
            jac_ctx: u64::MAX,
            jac_z: vec![f64::NAN; m],
            jac_stability: None,
            stability: StabilityBuffer::new(n, m - n),
            broyden_s: vec![vec![0.0; m]; crate::solver::MAX_BROYDEN_STEPS],
            broyden_norm2: vec![0.0; crate::solver::MAX_BROYDEN_STEPS],
        }
    }

    /// Generalised coordinates of the current state.
    pub fn q(&self) -> &[f64] {
        &self.z[..self.statics.qe.len()]
    }

    /// Sets the state (warm start): coordinates and all actuator forces. The
    /// inputs this state is in equilibrium with are not known, so a solve from
    /// it that needs continuation follows the Newton homotopy
    /// `r(z) - (1 - lambda) r(z_start)` from it; prefer
    /// [`Workspace::set_state_with_input`] when the inputs are known.
    pub fn set_state(&mut self, model: &Model, q: &[f64], u: &[f64]) {
        let n = model.n_dof;
        self.z[..n].copy_from_slice(q);
        for (l, &k) in self.length_idx.iter().enumerate() {
            self.z[n + l] = u[k];
        }
        self.has_prev_input = false;
    }

    /// Sets the state (warm start) of a solution of `input` (coordinates and all
    /// actuator forces): a solve from it that needs continuation ramps the
    /// actuation, the loads and gravity from `input` to the new inputs, starting
    /// from this state.
    pub fn set_state_with_input(&mut self, model: &Model, q: &[f64], u: &[f64], input: &StaticsInput<'_>) {
        self.set_state(model, q, u);
        self.record_input(input);
    }

    /// Records `input` as the inputs of the current state.
    pub(crate) fn record_input(&mut self, input: &StaticsInput<'_>) {
        self.prev_actuation.copy_from_slice(input.actuation);
        self.prev_loads.clear();
        self.prev_loads.extend_from_slice(input.loads);
        self.prev_gravity = input.gravity;
        self.has_prev_input = true;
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

    /// Fills `u`: unknowns for length-controlled actuators, the current
    /// (blended) commanded tensions for the others.
    pub(crate) fn expand_u_current(&mut self, model: &Model) {
        for (k, a) in model.actuators.iter().enumerate() {
            if a.control == Control::Force {
                self.u[k] = self.cur_actuation[k];
            }
        }
        self.expand_u(model);
    }
}
