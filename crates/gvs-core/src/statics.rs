//! Statics (M5)-(M8): the equilibrium residual `K q + B(q) u - Q_e(q)` and its
//! exact tangent `K + sum_k u_k dB_k/dq - dQ_e/dq`, analytic for the actuators
//! and for the external loads (a second-order recursion,
//! [`external_forces_tangent`]); the forward-mode dual-number tangent
//! [`tangent_stiffness_dual`] is kept as a reference.

use crate::kinematics::{
    external_forces, external_forces_tangent, forward, ChainBuffer, ExternalTangentBuffer, PointLoad,
};
use crate::lengths::{add_gradient, add_gradient_with, add_hessians_by_slot, slot_strains};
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
    /// [`add_hessians_by_slot`]).
    pub slot_hessians: Vec<Matrix6<f64>>,
}

impl StaticsBuffer {
    /// Buffers for `model`.
    pub fn new(model: &Model) -> Self {
        let n = model.n_dof;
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
        }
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
    forward(model, &mut buf.chain, q);
    buf.base_wrench = external_forces(model, &buf.chain, q, gravity, loads, &mut buf.qe);
    for v in buf.bu.iter_mut() {
        *v = 0.0;
    }
    slot_strains(model, q, &mut buf.slot_strains);
    for (k, a) in model.actuators.iter().enumerate() {
        if u[k] != 0.0 {
            add_gradient_with(model, &a.path, q, Some(&buf.slot_strains), u[k], &mut buf.bu);
        }
    }
    let n = model.n_dof;
    for (i, o) in out.iter_mut().enumerate().take(n) {
        let mut kq = 0.0;
        for (j, qj) in q.iter().enumerate() {
            kq += model.stiffness[(i, j)] * qj;
        }
        *o = kq + buf.bu[i] - buf.qe[i];
    }
}

/// Writes the tangent `K + sum_k u_k dB_k/dq - dQ_e/dq` into the top-left n x n
/// block of `out`, and `Q_e` into `buf.qe`. `dQ_e/dq` is exact and analytic
/// ([`external_forces_tangent`]); it equals [`tangent_stiffness_dual`] to rounding.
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
        let StaticsBuffer { chain, external_tangent, qe, .. } = buf;
        forward(model, chain, q);
        external_forces_tangent(model, chain, q, gravity, loads, external_tangent, qe, -1.0, out);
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
    for j in 0..n {
        for i in 0..n {
            out[(i, j)] = model.stiffness[(i, j)];
        }
    }
    slot_strains(model, q, &mut buf.slot_strains);
    let paths = model.actuators.iter().zip(u).map(|(a, &uk)| (&a.path, uk));
    add_hessians_by_slot(model, paths, &buf.slot_strains, &mut buf.slot_hessians, out);
    let has_external = gravity.norm_squared() > 0.0 && !model.mass_points.is_empty() || !loads.is_empty();
    if !has_external {
        for v in buf.qe.iter_mut() {
            *v = 0.0;
        }
    }
    has_external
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
