//! GVS kinematics by fourth-order Magnus (Zanna) collocation (M2)-(M4):
//! frames along the chain, partial steps to points inside an interval,
//! geometric Jacobians, and the generalised external forces `Q_e` (M8) by a
//! backward wrench recursion that uses the same Jacobian structure.
//!
//! Everything here is generic over [`Real`] so the tangent stiffness
//! `dQ_e/dq` comes from the same code run on dual numbers.

use crate::basis::{BasisPoint, StrainBasis};
use crate::lie::{ad_apply, ad_t_apply, exp, join, tangent, tangent_t_apply, Se3};
use crate::model::{ChainPoint, LinkKind, Model, Segment};
use crate::scalar::Real;
use nalgebra::{Matrix6xX, Vector3, Vector6};

const SQRT3_12: f64 = 0.144_337_567_297_406_43; // sqrt(3) / 12

/// A point load: force and moment in the global frame at a chain point.
#[derive(Clone, Copy, Debug)]
pub struct PointLoad {
    /// Where it acts.
    pub point: ChainPoint,
    /// Force in the global frame, N.
    pub force: Vector3<f64>,
    /// Moment in the global frame, N m.
    pub moment: Vector3<f64>,
}

impl PointLoad {
    /// A load at backbone arc length `x` (m): force (N) and moment (N m) in the global frame.
    pub fn at(model: &Model, x: f64, force: Vector3<f64>, moment: Vector3<f64>) -> crate::Result<Self> {
        Ok(Self { point: model.locate(x)?, force, moment })
    }
}

/// Frames and Magnus data of one evaluation of the chain.
#[derive(Clone, Debug)]
pub struct ChainBuffer<T: Real> {
    /// `g` at every node (segment starts, then the tip): `segments + 1` frames.
    pub nodes: Vec<Se3<T>>,
    /// Magnus exponent `Omega` of each segment.
    pub omega: Vec<Vector6<T>>,
    /// `exp(Omega)` of each segment.
    pub step: Vec<Se3<T>>,
    /// Strains at the two Gauss points of each segment.
    pub xi: Vec<[Vector6<T>; 2]>,
}

impl<T: Real> ChainBuffer<T> {
    /// Buffers sized for `model`.
    pub fn new(model: &Model) -> Self {
        let n = model.segments.len();
        Self {
            nodes: vec![Se3::identity(); n + 1],
            omega: vec![Vector6::zeros(); n],
            step: vec![Se3::identity(); n],
            xi: vec![[Vector6::zeros(); 2]; n],
        }
    }
}

/// One Magnus step: `(Omega, [xi1, xi2])` over width `h` from the Gauss-point strains.
#[inline]
fn magnus<T: Real>(xi1: Vector6<T>, xi2: Vector6<T>, h: f64) -> Vector6<T> {
    (xi1 + xi2) * T::c(0.5 * h) + ad_apply(&xi1, &xi2) * T::c(SQRT3_12 * h * h)
}

/// Strains at two basis points of a soft link.
#[inline]
fn strains<T: Real>(basis: &StrainBasis, b: &[BasisPoint; 2], q: &[T]) -> [Vector6<T>; 2] {
    [basis.strain(&b[0], q), basis.strain(&b[1], q)]
}

/// Forward pass: fills every node frame of `buf` for coordinates `q`.
pub fn forward<T: Real>(model: &Model, buf: &mut ChainBuffer<T>, q: &[T]) {
    buf.nodes[0] = model.base.cast();
    for (si, seg) in model.segments.iter().enumerate() {
        let (om, xi) = segment_step(model, si, seg, q);
        let e = exp(&om);
        buf.omega[si] = om;
        buf.step[si] = e;
        buf.xi[si] = xi;
        buf.nodes[si + 1] = buf.nodes[si].compose(&e);
    }
}

fn segment_step<T: Real>(model: &Model, si: usize, seg: &Segment, q: &[T]) -> (Vector6<T>, [Vector6<T>; 2]) {
    match &model.links[seg.link].kind {
        LinkKind::Soft(s) => {
            let xi = strains(&s.basis, &model.segment_basis[si], &q[s.dof_offset..]);
            (magnus(xi[0], xi[1], seg.h), xi)
        }
        LinkKind::Rigid(r) => {
            let tw = r.twist.map(T::c);
            (tw, [tw * T::c(1.0 / seg.h); 2])
        }
    }
}

/// The partial step from a point's segment start to the point: `(Omega_p, [xi1, xi2])`.
pub fn partial_step<T: Real>(model: &Model, p: &ChainPoint, q: &[T]) -> (Vector6<T>, [Vector6<T>; 2]) {
    let seg = &model.segments[p.segment];
    match &model.links[seg.link].kind {
        LinkKind::Soft(s) => {
            let xi = strains(&s.basis, &p.b, &q[s.dof_offset..]);
            (magnus(xi[0], xi[1], p.a), xi)
        }
        LinkKind::Rigid(r) => {
            let tw = r.twist.map(T::c);
            (tw * T::c(p.a / seg.h), [tw * T::c(1.0 / seg.h); 2])
        }
    }
}

/// The frame at a chain point (after [`forward`]).
pub fn frame_at<T: Real>(model: &Model, buf: &ChainBuffer<T>, q: &[T], p: &ChainPoint) -> Se3<T> {
    let (om, _) = partial_step(model, p, q);
    buf.nodes[p.segment].compose(&exp(&om))
}

/// `out += S^T y` for a (partial) Magnus step of width `h` of a soft link, where
/// `S = dOmega/dq = h/2 (Phi1 + Phi2) + c (ad_xi1 Phi2 - ad_xi2 Phi1)`, `c = sqrt(3) h^2 / 12`.
#[inline]
fn add_s_transpose<T: Real>(
    basis: &StrainBasis,
    b: &[BasisPoint; 2],
    xi: &[Vector6<T>; 2],
    h: f64,
    y: &Vector6<T>,
    out: &mut [T],
) {
    let c = SQRT3_12 * h * h;
    let (hh, c) = (T::c(0.5 * h), T::c(c));
    let y1 = *y * hh - ad_t_apply(&xi[1], y) * c;
    let y2 = *y * hh + ad_t_apply(&xi[0], y) * c;
    basis.add_transpose(&b[0], &y1, out);
    basis.add_transpose(&b[1], &y2, out);
}

/// Column `j` (of the link's own coordinates) of `S`.
fn s_column(basis: &StrainBasis, b: &[BasisPoint; 2], xi: &[Vector6<f64>; 2], h: f64, j: usize) -> Vector6<f64> {
    let c = SQRT3_12 * h * h;
    let (comp, v1) = basis.column_entry(&b[0], j);
    let (_, v2) = basis.column_entry(&b[1], j);
    let mut e = Vector6::zeros();
    e[comp] = 1.0;
    e * (0.5 * h * (v1 + v2)) + (ad_apply(&xi[0], &e) * v2 - ad_apply(&xi[1], &e) * v1) * c
}

/// Generalised external forces `Q_e(q)` (M8) of gravity `a_g` (global, m/s^2)
/// on every mass point and of the point loads, written into `out` (length n).
/// Needs [`forward`] on `buf` first. Returns the total external wrench
/// transported to the base node, in the base frame (moment first).
pub fn external_forces<T: Real>(
    model: &Model,
    buf: &ChainBuffer<T>,
    q: &[T],
    gravity: &Vector3<f64>,
    loads: &[PointLoad],
    out: &mut [T],
) -> Vector6<T> {
    for o in out.iter_mut() {
        *o = T::zero();
    }
    let ag = gravity.map(T::c);
    let mut w_next = Vector6::<T>::zeros();
    for si in (0..model.segments.len()).rev() {
        let seg = &model.segments[si];
        let soft = match &model.links[seg.link].kind {
            LinkKind::Soft(s) => Some(s),
            LinkKind::Rigid(_) => None,
        };
        let v = buf.step[si].coad_inv_t_apply(&w_next);
        if let Some(s) = soft {
            let y = tangent_t_apply(&buf.omega[si], &v);
            add_s_transpose(&s.basis, &model.segment_basis[si], &buf.xi[si], seg.h, &y, &mut out[s.dof_offset..]);
        }
        let mut w = v;
        let node_rt = buf.nodes[si].r.transpose();
        // Forces in the node frame; each point rotates them once more (mat-vec, not mat-mat).
        let add_point =
            |p: &ChainPoint, force_n: Vector3<T>, moment_n: Vector3<T>, w: &mut Vector6<T>, out: &mut [T]| {
                let (om, xi) = partial_step(model, p, q);
                let gp = exp(&om);
                let gt = gp.r.transpose();
                let wp = join(&(gt * moment_n), &(gt * force_n));
                let wt = gp.coad_inv_t_apply(&wp);
                if let Some(s) = soft {
                    let y = tangent_t_apply(&om, &wt);
                    add_s_transpose(&s.basis, &p.b, &xi, p.a, &y, &mut out[s.dof_offset..]);
                }
                *w += wt;
            };
        if gravity.norm_squared() > 0.0 {
            let (a, b) = model.mass_ranges[si];
            let ag_n = node_rt * ag;
            for mp in &model.mass_points[a..b] {
                add_point(&mp.point, ag_n * T::c(mp.mass), Vector3::zeros(), &mut w, out);
            }
        }
        for l in loads.iter().filter(|l| l.point.segment == si) {
            add_point(&l.point, node_rt * l.force.map(T::c), node_rt * l.moment.map(T::c), &mut w, out);
        }
        w_next = w;
    }
    w_next
}

/// The geometric Jacobian `J(X)` (6 x n, body frame of the point) and the frame
/// at a chain point, by the recursion (M4). `buf` must hold [`forward`] of `q`.
pub fn jacobian_at(model: &Model, buf: &ChainBuffer<f64>, q: &[f64], p: &ChainPoint) -> (Se3<f64>, Matrix6xX<f64>) {
    let n = model.n_dof;
    let mut j = Matrix6xX::<f64>::zeros(n);
    let mut tmp = Matrix6xX::<f64>::zeros(n);
    for si in 0..p.segment {
        let seg = &model.segments[si];
        step_jacobian(
            model,
            seg.link,
            &model.segment_basis[si],
            &buf.xi[si],
            &buf.omega[si],
            &buf.step[si],
            seg.h,
            &mut j,
            &mut tmp,
        );
    }
    let (om, xi) = partial_step(model, p, q);
    let gp = exp(&om);
    let seg = &model.segments[p.segment];
    step_jacobian(model, seg.link, &p.b, &xi, &om, &gp, p.a, &mut j, &mut tmp);
    (buf.nodes[p.segment].compose(&gp), j)
}

#[allow(clippy::too_many_arguments)]
fn step_jacobian(
    model: &Model,
    link: usize,
    b: &[BasisPoint; 2],
    xi: &[Vector6<f64>; 2],
    om: &Vector6<f64>,
    g: &Se3<f64>,
    h: f64,
    j: &mut Matrix6xX<f64>,
    tmp: &mut Matrix6xX<f64>,
) {
    let adinv = g.adjoint_inv();
    tmp.copy_from(j);
    if let LinkKind::Soft(s) = &model.links[link].kind {
        let t = tangent(om);
        for c in 0..s.basis.n_dof() {
            let col = t * s_column(&s.basis, b, xi, h, c);
            for r in 0..6 {
                tmp[(r, s.dof_offset + c)] += col[r];
            }
        }
    }
    j.gemm(1.0, &adinv, tmp, 0.0);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lie::hat;
    use nalgebra::Matrix4;

    /// g' = g hat(xi(X)) by classical RK4 with `n` steps from identity.
    fn rk4(xi: impl Fn(f64) -> Vector6<f64>, l: f64, n: usize) -> Matrix4<f64> {
        let h = l / n as f64;
        let mut g = Matrix4::identity();
        let f = |x: f64, g: &Matrix4<f64>| g * hat(&xi(x));
        for i in 0..n {
            let x = i as f64 * h;
            let k1 = f(x, &g);
            let k2 = f(x + 0.5 * h, &(g + k1 * (0.5 * h)));
            let k3 = f(x + 0.5 * h, &(g + k2 * (0.5 * h)));
            let k4 = f(x + h, &(g + k3 * h));
            g += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
        }
        g
    }

    #[test]
    fn magnus_step_is_fourth_order() {
        // A strongly varying strain field with all six components.
        let xi = |x: f64| {
            Vector6::new(2.0 * x, 3.0 - 8.0 * x * x, 1.5 * (3.0 * x).sin(), 1.0 + 0.2 * x, 0.3 * x, -0.1 + 0.4 * x * x)
        };
        let l = 1.0;
        let reference = rk4(xi, l, 20000);
        let mut errs = Vec::new();
        for n in [4usize, 8, 16, 32] {
            let h = l / n as f64;
            let mut g = Se3::<f64>::identity();
            for i in 0..n {
                let x0 = i as f64 * h;
                let om =
                    magnus(xi(x0 + super::super::model::GAUSS2[0] * h), xi(x0 + super::super::model::GAUSS2[1] * h), h);
                g = g.compose(&exp(&om));
            }
            errs.push((g.matrix() - reference).abs().max());
        }
        println!("Magnus errors for n = 4, 8, 16, 32 intervals: {errs:?}");
        for w in errs.windows(2) {
            let order = (w[0] / w[1]).log2();
            assert!(order > 3.8 && order < 4.3, "observed order {order} (errors {errs:?})");
        }
        // The opposite sign of the commutator is only second order: guard the convention.
        let n = 16;
        let h = l / n as f64;
        let mut g = Se3::<f64>::identity();
        for i in 0..n {
            let x0 = i as f64 * h;
            let (a, b) = (xi(x0 + super::super::model::GAUSS2[0] * h), xi(x0 + super::super::model::GAUSS2[1] * h));
            let om = (a + b) * (0.5 * h) - ad_apply(&a, &b) * (SQRT3_12 * h * h);
            g = g.compose(&exp(&om));
        }
        assert!((g.matrix() - reference).abs().max() > 100.0 * errs[2]);
    }
}
