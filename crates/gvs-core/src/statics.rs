//! Statics (M5)-(M8): the equilibrium residual `K q + B(q) u - Q_e(q)` and its
//! exact tangent `K + sum_k u_k dB_k/dq - dQ_e/dq`, analytic for the actuators
//! and for the external loads (a second-order recursion,
//! [`external_forces_tangent`](crate::kinematics::external_forces_tangent)); the forward-mode dual-number tangent
//! [`tangent_stiffness_dual`] is kept as a reference.

use crate::kinematics::{
    external_forces, external_forces_record, forward, load_tangent, ChainBuffer, ExternalTangentBuffer, PointLoad,
};
use crate::lengths::{
    add_gradient, add_gradient_from_tangents, add_hessians_from_tangents, load_per_tension, path_tangents, slot_strains,
};
use crate::model::{LengthPath, Model};
use crate::scalar::Dual;
use nalgebra::{DMatrix, Matrix6, Vector3, Vector6};

/// Dual directions per pass of [`tangent_stiffness_dual`].
pub const CHUNK: usize = 6;

/// Buffers of the statics evaluations (part of a [`Workspace`](crate::workspace::Workspace)).
#[derive(Clone, Debug)]
pub struct StaticsBuffer {
    /// f64 chain.
    pub chain: ChainBuffer<f64>,
    /// Scratch of the analytic external-load tangent.
    pub external_tangent: ExternalTangentBuffer,
    /// Dual chain for [`tangent_stiffness_dual`].
    pub chain_dual: ChainBuffer<Dual<CHUNK>>,
    /// Dual coordinates.
    pub q_dual: Vec<Dual<CHUNK>>,
    /// Dual `Q_e`.
    pub qe_dual: Vec<Dual<CHUNK>>,
    /// `Q_e` (n).
    pub qe: Vec<f64>,
    /// `B u` (n).
    pub bu: Vec<f64>,
    /// Total external wrench at the base node (base frame, moment first).
    pub base_wrench: Vector6<f64>,
    /// Strains at the length-quadrature slots of the last evaluation.
    pub slot_strains: Vec<Vector6<f64>>,
    /// Per length slot: the summed 6x6 actuator-force tangents (scratch of
    /// [`add_hessians_from_tangents`]).
    pub slot_hessians: Vec<Matrix6<f64>>,
    /// Unit tangent and `1/|t~|` of every actuator path point at the recorded
    /// iterate (actuator `k`'s points from `act_start[k]`).
    act_tangents: Vec<(Vector3<f64>, f64)>,
    act_start: Vec<usize>,
    /// Length change of every actuator at the recorded iterate, m.
    pub act_lengths: Vec<f64>,
    /// `B = dy/dq` of every actuator at the recorded iterate (n x n_actuators,
    /// column-major).
    pub act_gradients: Vec<f64>,
    /// Whether `act_gradients` belong to the recorded iterate (they are made
    /// on demand, for a Jacobian: a residual needs only `B u`).
    act_gradients_valid: bool,
    /// Per length slot: the summed actuator loads `sum u_k w psi` (scratch of `B u`).
    slot_forces: Vec<Vector6<f64>>,
    /// Link-block scratch of [`add_hessians_from_tangents`].
    hessian_scratch: Vec<f64>,
    /// The iterate, gravity and loads the recorded quantities belong to.
    rec_q: Vec<f64>,
    rec_gravity: Vector3<f64>,
    rec_loads: Vec<PointLoad>,
    rec_valid: bool,
}

impl StaticsBuffer {
    /// Buffers for `model`.
    pub fn new(model: &Model) -> Self {
        let n = model.n_dof;
        let nl = (0..model.links.len()).filter_map(|li| model.soft(li)).map(|s| s.basis.n_dof()).max().unwrap_or(0);
        Self {
            chain: ChainBuffer::new(model),
            external_tangent: ExternalTangentBuffer::new(model),
            chain_dual: ChainBuffer::new(model),
            q_dual: vec![Dual::constant(0.0); n],
            qe_dual: vec![Dual::constant(0.0); n],
            qe: vec![0.0; n],
            bu: vec![0.0; n],
            base_wrench: Vector6::zeros(),
            slot_strains: vec![Vector6::zeros(); model.length_slots.len()],
            slot_hessians: vec![Matrix6::zeros(); model.length_slots.len()],
            act_tangents: vec![(Vector3::zeros(), 0.0); model.actuators.iter().map(|a| a.path.points.len()).sum()],
            act_start: model
                .actuators
                .iter()
                .scan(0, |acc, a| {
                    let start = *acc;
                    *acc += a.path.points.len();
                    Some(start)
                })
                .collect(),
            act_lengths: vec![0.0; model.actuators.len()],
            act_gradients: vec![0.0; n * model.actuators.len()],
            act_gradients_valid: false,
            slot_forces: vec![Vector6::zeros(); model.length_slots.len()],
            hessian_scratch: vec![0.0; nl * nl],
            rec_q: vec![f64::NAN; n],
            rec_gravity: Vector3::zeros(),
            rec_loads: Vec::with_capacity(8),
            rec_valid: false,
        }
    }

    /// Gradient `B_k` of actuator `k` at the recorded iterate (n entries),
    /// made on first use.
    pub fn act_gradient(&mut self, model: &Model, k: usize) -> &[f64] {
        let n = model.n_dof;
        if !self.act_gradients_valid {
            self.act_gradients.fill(0.0);
            for (k, a) in model.actuators.iter().enumerate() {
                let start = self.act_start[k];
                let tangents = &self.act_tangents[start..start + a.path.points.len()];
                add_gradient_from_tangents(model, &a.path, tangents, 1.0, &mut self.act_gradients[k * n..(k + 1) * n]);
            }
            self.act_gradients_valid = true;
        }
        &self.act_gradients[k * n..(k + 1) * n]
    }

    /// The strains at every length slot when the last evaluation was at `q`
    /// (for lengths and length gradients of the same state without
    /// re-evaluating the basis), else `None`.
    pub fn strains_at(&self, q: &[f64]) -> Option<&[Vector6<f64>]> {
        (self.rec_valid && self.rec_q == q).then_some(&self.slot_strains[..])
    }

    /// Whether the recorded quantities belong to `(q, gravity, loads)`.
    fn recorded_for(&self, q: &[f64], gravity: &Vector3<f64>, loads: &[PointLoad]) -> bool {
        self.rec_valid && self.rec_q == q && self.rec_gravity == *gravity && self.rec_loads == loads
    }

    /// Everything of one iterate that the residual and its tangent share: the
    /// chain, `Q_e` with the external tangent's record, the slot strains, and
    /// every actuator's point tangents and length change.
    fn record(&mut self, model: &Model, q: &[f64], gravity: &Vector3<f64>, loads: &[PointLoad]) {
        forward(model, &mut self.chain, q);
        self.base_wrench =
            external_forces_record(model, &self.chain, q, gravity, loads, &mut self.external_tangent, &mut self.qe);
        slot_strains(model, q, &mut self.slot_strains);
        for (k, a) in model.actuators.iter().enumerate() {
            let start = self.act_start[k];
            let tangents = &mut self.act_tangents[start..start + a.path.points.len()];
            self.act_lengths[k] = path_tangents(&a.path, &self.slot_strains, tangents);
        }
        self.act_gradients_valid = false;
        self.rec_q.copy_from_slice(q);
        self.rec_gravity = *gravity;
        self.rec_loads.clear();
        self.rec_loads.extend_from_slice(loads);
        self.rec_valid = q.iter().all(|v| v.is_finite());
    }
}

/// `out = K q + B(q) u - Q_e(q)` for all actuator forces `u` (tension positive, N).
pub fn equilibrium_residual(
    model: &Model,
    buf: &mut StaticsBuffer,
    q: &[f64],
    u: &[f64],
    gravity: &Vector3<f64>,
    loads: &[PointLoad],
    out: &mut [f64],
) {
    // A state evaluated again (a solve's check at its converged state, a
    // Jacobian asked for right after a solve) keeps its record.
    if !buf.recorded_for(q, gravity, loads) {
        buf.record(model, q, gravity, loads);
    }
    let n = model.n_dof;
    // B u = sum over slots of Phi^T (sum of the slot's actuator loads u_k w psi).
    buf.slot_forces.fill(Vector6::zeros());
    for (k, (a, &uk)) in model.actuators.iter().zip(u).enumerate() {
        if uk != 0.0 {
            let start = buf.act_start[k];
            for (p, (t, _)) in a.path.points.iter().zip(&buf.act_tangents[start..]) {
                buf.slot_forces[p.slot] += load_per_tension(p, t) * (p.weight * uk);
            }
        }
    }
    buf.bu.fill(0.0);
    for (slot, f) in model.length_slots.iter().zip(&buf.slot_forces) {
        let s = model.soft(slot.link).expect("length slots lie on soft links");
        s.basis.add_transpose(&slot.basis, f, &mut buf.bu[s.dof_offset..]);
    }
    // K q column by column (contiguous columns of the column-major K, so the
    // updates vectorise; a row-wise dot product would stride through K).
    for ((o, b), e) in out[..n].iter_mut().zip(&buf.bu).zip(&buf.qe) {
        *o = b - e;
    }
    for (col, &qj) in model.stiffness.as_slice().chunks_exact(n).zip(q) {
        if qj != 0.0 {
            for (o, k) in out[..n].iter_mut().zip(col) {
                *o += k * qj;
            }
        }
    }
}

/// Writes the tangent `K + sum_k u_k dB_k/dq - dQ_e/dq` into the top-left n x n
/// block of `out`, and `Q_e` into `buf.qe`. `dQ_e/dq` is exact and analytic
/// ([`external_forces_tangent`](crate::kinematics::external_forces_tangent));
/// it equals [`tangent_stiffness_dual`] to rounding. After
/// [`equilibrium_residual`] at the same `q`, gravity and loads, what that
/// evaluation computed (chain, load record, path tangents) is reused.
pub fn tangent_stiffness(
    model: &Model,
    buf: &mut StaticsBuffer,
    q: &[f64],
    u: &[f64],
    gravity: &Vector3<f64>,
    loads: &[PointLoad],
    out: &mut DMatrix<f64>,
) {
    if stiffness_and_actuators(model, buf, q, u, gravity, loads, out) {
        let StaticsBuffer { chain, external_tangent, .. } = buf;
        // Gravity and dead forces: the whole tangent is symmetric (K, the
        // actuators' sum_k u_k d^2 y_k/dq^2 and the loads' potential Hessian).
        // Its lower half is made, then mirrored; moments make it unsymmetric.
        let lower = loads.iter().all(|l| l.moment == Vector3::zeros());
        load_tangent(model, chain, gravity, loads, external_tangent, -1.0, lower, out);
        if lower {
            let n = model.n_dof;
            out.view_mut((0, 0), (n, n)).fill_upper_triangle_with_lower_triangle();
        }
    }
}

/// [`tangent_stiffness`] with `dQ_e/dq` from the generic `Q_e` code run on
/// forward-mode dual numbers (`ceil(n / CHUNK)` passes): slower, kept as the
/// reference the analytic tangent is tested against.
pub fn tangent_stiffness_dual(
    model: &Model,
    buf: &mut StaticsBuffer,
    q: &[f64],
    u: &[f64],
    gravity: &Vector3<f64>,
    loads: &[PointLoad],
    out: &mut DMatrix<f64>,
) {
    if !stiffness_and_actuators(model, buf, q, u, gravity, loads, out) {
        return;
    }
    let n = model.n_dof;
    let mut c0 = 0;
    while c0 < n {
        for (i, qd) in buf.q_dual.iter_mut().enumerate() {
            *qd = Dual::constant(q[i]);
            if i >= c0 && i < c0 + CHUNK {
                qd.eps[i - c0] = 1.0;
            }
        }
        forward(model, &mut buf.chain_dual, &buf.q_dual);
        external_forces(model, &buf.chain_dual, &buf.q_dual, gravity, loads, &mut buf.qe_dual);
        for i in 0..n {
            let d = &buf.qe_dual[i];
            buf.qe[i] = d.re;
            for k in 0..CHUNK.min(n - c0) {
                out[(i, c0 + k)] -= d.eps[k];
            }
        }
        c0 += CHUNK;
    }
}

/// `out = K + sum_k u_k dB_k/dq` (top-left n x n). Returns whether there are
/// external loads; if not, zeroes `buf.qe`.
fn stiffness_and_actuators(
    model: &Model,
    buf: &mut StaticsBuffer,
    q: &[f64],
    u: &[f64],
    gravity: &Vector3<f64>,
    loads: &[PointLoad],
    out: &mut DMatrix<f64>,
) -> bool {
    let n = model.n_dof;
    if !buf.recorded_for(q, gravity, loads) {
        buf.record(model, q, gravity, loads);
    }
    out.view_mut((0, 0), (n, n)).copy_from(&model.stiffness);
    let StaticsBuffer { act_tangents, act_start, slot_hessians, hessian_scratch, .. } = buf;
    let paths = model.actuators.iter().enumerate().map(|(k, a)| {
        let start = act_start[k];
        (&a.path, &act_tangents[start..start + a.path.points.len()], u[k])
    });
    add_hessians_from_tangents(model, paths, slot_hessians, hessian_scratch, out);
    gravity.norm_squared() > 0.0 && !model.mass_points.is_empty() || !loads.is_empty()
}

/// Length gradients `dy/dq` of `paths` as the columns of an n x len(paths) matrix.
fn path_gradients<'a>(model: &Model, paths: impl ExactSizeIterator<Item = &'a LengthPath>, q: &[f64]) -> DMatrix<f64> {
    let n = model.n_dof;
    let mut b = DMatrix::zeros(n, paths.len());
    for (k, path) in paths.enumerate() {
        // Column-major storage: column k is one contiguous run of n entries.
        add_gradient(model, path, q, 1.0, &mut b.as_mut_slice()[k * n..(k + 1) * n]);
    }
    b
}

/// The actuation matrix `B(q)` (n x n_actuators), column k = `dy_k/dq`.
pub fn actuation_matrix(model: &Model, q: &[f64]) -> DMatrix<f64> {
    path_gradients(model, model.actuators.iter().map(|a| &a.path), q)
}

/// The sensor Jacobian `B_s(q)^T` (n_sensors x n): row s = `dy_s/dq`.
pub fn sensor_jacobian(model: &Model, q: &[f64]) -> DMatrix<f64> {
    path_gradients(model, model.sensors.iter().map(|s| &s.path), q).transpose()
}
