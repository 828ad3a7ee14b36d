//! GVS kinematics by fourth-order Magnus (Zanna) collocation (M2)-(M4), or by
//! the sixth-order three-point Magnus step where a robot file asks for it:
//! frames along the chain, partial steps to points inside an interval,
//! geometric Jacobians, and the generalised external forces `Q_e` (M8) by a
//! backward wrench recursion that uses the same Jacobian structure.
//!
//! The exact tangent `dQ_e/dq` comes from a second-order (analytic) recursion,
//! [`external_forces_tangent`]. The value code is generic over [`Real`], so the
//! same `Q_e` code run on dual numbers gives a reference tangent
//! (`statics::tangent_stiffness_dual`).

use crate::basis::{BasisPoint, StrainBasis};
use crate::lie::{
    ad, ad_apply, ad_t_apply, ang, exp, join, lin, skew, tangent, tangent_coefficients, tangent_t_apply, Se3,
};
use crate::model::{ChainPoint, LinkKind, MagnusOrder, Model, Segment, MAX_GAUSS};
use crate::scalar::{Dual, Real};
use nalgebra::{DMatrix, Matrix3, Matrix6, Matrix6xX, Vector3, Vector6};

const SQRT3_12: f64 = 0.144_337_567_297_406_43; // sqrt(3) / 12
const SQRT15_3: f64 = 1.290_994_448_735_805_6; // sqrt(15) / 3

/// Coefficients of the sixth-order step, with `[X, Y] = ad_X Y` and the
/// moments `B1 = h xi2`, `B2 = sqrt(15) h / 3 (xi3 - xi1)`,
/// `B3 = 10 h / 3 (xi1 - 2 xi2 + xi3)` of the strains at the three Gauss points:
/// `Omega = B1 + B3 / 12 + a1 [B1, B2] + a2 [B2, B3] + a3 [B1, [B1, B3]]
///  + a4 [B2, [B1, B2]] + a5 [B1, [B1, [B1, B2]]]`. (Blanes, Casas and Ros give
/// the step for `Y' = A Y`; for `g' = g hat(xi)` the terms of even degree change sign.)
const M6: [f64; 5] = [1.0 / 12.0, -1.0 / 240.0, 1.0 / 360.0, -1.0 / 240.0, -1.0 / 720.0];

/// `d B_s / d xi_g` (row `s` of the moments, column `g` of the Gauss points),
/// per unit step width: `B = h m xi` component-wise.
const M6_MOMENTS: [[f64; 3]; 3] = [[0.0, 1.0, 0.0], [-SQRT15_3, 0.0, SQRT15_3], [10.0 / 3.0, -20.0 / 3.0, 10.0 / 3.0]];

/// A point load: force and moment in the global frame at a chain point.
#[derive(Clone, Copy, Debug, PartialEq)]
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
    /// Strains at the Gauss points of each segment (the first
    /// [`MagnusOrder::points`] of its link's step).
    pub xi: Vec<[Vector6<T>; MAX_GAUSS]>,
}

impl<T: Real> ChainBuffer<T> {
    /// Buffers sized for `model`.
    pub fn new(model: &Model) -> Self {
        let n = model.segments.len();
        Self {
            nodes: vec![Se3::identity(); n + 1],
            omega: vec![Vector6::zeros(); n],
            step: vec![Se3::identity(); n],
            xi: vec![[Vector6::zeros(); MAX_GAUSS]; n],
        }
    }
}

/// The fourth-order step `Omega` over width `h` from the strains at its two Gauss points.
#[inline]
fn magnus4<T: Real>(xi1: Vector6<T>, xi2: Vector6<T>, h: f64) -> Vector6<T> {
    (xi1 + xi2) * T::c(0.5 * h) + ad_apply(&xi1, &xi2) * T::c(SQRT3_12 * h * h)
}

/// One Magnus step `Omega` of order `m` over width `h` from the Gauss-point strains.
#[inline]
fn magnus<T: Real>(xi: &[Vector6<T>; MAX_GAUSS], h: f64, m: MagnusOrder) -> Vector6<T> {
    match m {
        MagnusOrder::Fourth => magnus4(xi[0], xi[1], h),
        MagnusOrder::Sixth => Sixth::new(xi, h).omega(),
    }
}

/// The moments and nested commutators of a sixth-order step (see [`M6`]):
/// `B1, B2, B3`, `C = [B1, B2]`, `D = [B1, C]`, `E = [B1, B3]`.
struct Sixth<T: Real> {
    b: [Vector6<T>; 3],
    c: Vector6<T>,
    d: Vector6<T>,
    e: Vector6<T>,
}

impl<T: Real> Sixth<T> {
    fn new(xi: &[Vector6<T>; MAX_GAUSS], h: f64) -> Self {
        let b: [Vector6<T>; 3] = std::array::from_fn(|s| {
            let m = &M6_MOMENTS[s];
            xi[0] * T::c(m[0] * h) + xi[1] * T::c(m[1] * h) + xi[2] * T::c(m[2] * h)
        });
        let c = ad_apply(&b[0], &b[1]);
        let d = ad_apply(&b[0], &c);
        let e = ad_apply(&b[0], &b[2]);
        Self { b, c, d, e }
    }

    fn omega(&self) -> Vector6<T> {
        let [b1, b2, b3] = &self.b;
        *b1 + *b3 * T::c(1.0 / 12.0)
            + self.c * T::c(M6[0])
            + ad_apply(b2, b3) * T::c(M6[1])
            + ad_apply(b1, &self.e) * T::c(M6[2])
            + ad_apply(b2, &self.c) * T::c(M6[3])
            + ad_apply(b1, &self.d) * T::c(M6[4])
    }

    /// `(dOmega/dB_s)^T y` for the three moments.
    fn d_transpose(&self, y: &Vector6<T>) -> [Vector6<T>; 3] {
        let [b1, b2, b3] = &self.b;
        let a = M6.map(T::c);
        let w1 = ad_t_apply(b1, y);
        let w11 = ad_t_apply(b1, &w1);
        let w2 = ad_t_apply(b2, y);
        let t1 = *y
            - (w2 * a[0]
                + (ad_t_apply(&self.e, y) + ad_t_apply(b3, &w1)) * a[2]
                + ad_t_apply(b2, &w2) * a[3]
                + (ad_t_apply(&self.d, y) + ad_t_apply(&self.c, &w1) + ad_t_apply(b2, &w11)) * a[4]);
        let t2 = w1 * a[0] - ad_t_apply(b3, y) * a[1]
            + (ad_t_apply(b1, &w2) - ad_t_apply(&self.c, y)) * a[3]
            + ad_t_apply(b1, &w11) * a[4];
        let t3 = *y * T::c(1.0 / 12.0) + w2 * a[1] + w11 * a[2];
        [t1, t2, t3]
    }

    /// `(dOmega/dB_s) x` for the three moments.
    fn d_apply(&self, x: &Vector6<T>) -> [Vector6<T>; 3] {
        let [b1, b2, b3] = &self.b;
        let a = M6.map(T::c);
        let x1 = ad_apply(b1, x);
        let x11 = ad_apply(b1, &x1);
        let x2 = ad_apply(b2, x);
        let d1 = *x
            - (x2 * a[0]
                + (ad_apply(&self.e, x) + ad_apply(b1, &ad_apply(b3, x))) * a[2]
                + ad_apply(b2, &x2) * a[3]
                + (ad_apply(&self.d, x) + ad_apply(b1, &ad_apply(&self.c, x)) + ad_apply(b1, &ad_apply(b1, &x2)))
                    * a[4]);
        let d2 = x1 * a[0] - ad_apply(b3, x) * a[1]
            + (ad_apply(b2, &x1) - ad_apply(&self.c, x)) * a[3]
            + ad_apply(b1, &x11) * a[4];
        let d3 = *x * T::c(1.0 / 12.0) + x2 * a[1] + x11 * a[2];
        [d1, d2, d3]
    }
}

/// Per-moment values `v_s` mapped to the Gauss points: `sum_s h M6_MOMENTS[s][g] v_s`.
#[inline]
fn moments_to_points<T: Real>(v: &[Vector6<T>; 3], h: f64) -> [Vector6<T>; 3] {
    std::array::from_fn(|g| {
        v[0] * T::c(M6_MOMENTS[0][g] * h) + v[1] * T::c(M6_MOMENTS[1][g] * h) + v[2] * T::c(M6_MOMENTS[2][g] * h)
    })
}

/// Strains at the Gauss points of a soft link's step into `xi` (`m.points()`
/// of them; the rest keep their values). Written in place: the strains are
/// kept in the chain's record, and moving the array by value costs a copy.
#[inline(always)]
fn strains_into<T: Real>(
    basis: &StrainBasis,
    b: &[BasisPoint; MAX_GAUSS],
    q: &[T],
    m: MagnusOrder,
    xi: &mut [Vector6<T>; MAX_GAUSS],
) {
    xi[0] = basis.strain(&b[0], q);
    xi[1] = basis.strain(&b[1], q);
    if m == MagnusOrder::Sixth {
        xi[2] = basis.strain(&b[2], q);
    }
}

/// Forward pass: fills every node frame of `buf` for coordinates `q`.
pub fn forward<T: Real>(model: &Model, buf: &mut ChainBuffer<T>, q: &[T]) {
    buf.nodes[0] = model.base.cast();
    for (si, seg) in model.segments.iter().enumerate() {
        let om = segment_step(model, si, seg, q, &mut buf.xi[si]);
        let e = exp(&om);
        buf.omega[si] = om;
        buf.step[si] = e;
        buf.nodes[si + 1] = buf.nodes[si].compose(&e);
    }
}

/// The step `Omega` of segment `si`, its Gauss-point strains into `xi`.
fn segment_step<T: Real>(
    model: &Model,
    si: usize,
    seg: &Segment,
    q: &[T],
    xi: &mut [Vector6<T>; MAX_GAUSS],
) -> Vector6<T> {
    match &model.links[seg.link].kind {
        LinkKind::Soft(s) => {
            strains_into(&s.basis, &model.segment_basis[si], &q[s.dof_offset..], s.magnus, xi);
            magnus(xi, seg.h, s.magnus)
        }
        LinkKind::Rigid(r) => {
            let tw = r.twist.map(T::c);
            *xi = [tw * T::c(1.0 / seg.h); MAX_GAUSS];
            tw
        }
    }
}

/// The partial step from a point's segment start to the point: `Omega_p` and
/// the strains at its Gauss points.
pub fn partial_step<T: Real>(model: &Model, p: &ChainPoint, q: &[T]) -> (Vector6<T>, [Vector6<T>; MAX_GAUSS]) {
    let mut xi = [Vector6::zeros(); MAX_GAUSS];
    let om = partial_step_into(model, p, q, &mut xi);
    (om, xi)
}

/// [`partial_step`] writing the Gauss-point strains into `xi`; returns `Omega_p`.
#[inline]
fn partial_step_into<T: Real>(model: &Model, p: &ChainPoint, q: &[T], xi: &mut [Vector6<T>; MAX_GAUSS]) -> Vector6<T> {
    let seg = &model.segments[p.segment];
    match &model.links[seg.link].kind {
        LinkKind::Soft(s) => {
            strains_into(&s.basis, &p.b, &q[s.dof_offset..], s.magnus, xi);
            magnus(xi, p.a, s.magnus)
        }
        LinkKind::Rigid(r) => {
            let tw = r.twist.map(T::c);
            *xi = [tw * T::c(1.0 / seg.h); MAX_GAUSS];
            tw * T::c(p.a / seg.h)
        }
    }
}

/// The frame at a chain point (after [`forward`]).
pub fn frame_at<T: Real>(model: &Model, buf: &ChainBuffer<T>, q: &[T], p: &ChainPoint) -> Se3<T> {
    let (om, _) = partial_step(model, p, q);
    buf.nodes[p.segment].compose(&exp(&om))
}

/// `out += S^T y` for a (partial) Magnus step of width `h` and order `m` of a
/// soft link, `S = dOmega/dq = sum_g (dOmega/dxi_g) Phi_g`. Fourth order:
/// `S = h/2 (Phi1 + Phi2) + c (ad_xi1 Phi2 - ad_xi2 Phi1)`, `c = sqrt(3) h^2 / 12`.
#[inline]
fn add_s_transpose<T: Real>(
    basis: &StrainBasis,
    b: &[BasisPoint; MAX_GAUSS],
    xi: &[Vector6<T>; MAX_GAUSS],
    h: f64,
    m: MagnusOrder,
    y: &Vector6<T>,
    out: &mut [T],
) {
    match m {
        MagnusOrder::Fourth => {
            let c = SQRT3_12 * h * h;
            let (hh, c) = (T::c(0.5 * h), T::c(c));
            let y1 = *y * hh - ad_t_apply(&xi[1], y) * c;
            let y2 = *y * hh + ad_t_apply(&xi[0], y) * c;
            basis.add_transpose(&b[0], &y1, out);
            basis.add_transpose(&b[1], &y2, out);
        }
        MagnusOrder::Sixth => {
            let yg = moments_to_points(&Sixth::new(xi, h).d_transpose(y), h);
            for (bg, yg) in b.iter().zip(&yg) {
                basis.add_transpose(bg, yg, out);
            }
        }
    }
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
    external_forces_recorded(model, buf, q, gravity, loads, out, None)
}

/// [`external_forces`], also recording for every segment `j` the wrench
/// `v_j = Ad_{exp Omega_j}^-T w_{j+1}` of the loads beyond its end, in the frame
/// of its start node (the wrench its `T(Omega_j)^T` acts on).
fn external_forces_recorded<T: Real>(
    model: &Model,
    buf: &ChainBuffer<T>,
    q: &[T],
    gravity: &Vector3<f64>,
    loads: &[PointLoad],
    out: &mut [T],
    mut record: Option<(&mut [Vector6<T>], &mut PointSteps<T>)>,
) -> Vector6<T> {
    if let Some((_, steps)) = record.as_mut() {
        steps.loads.clear();
        steps.loads.resize(loads.len(), PointStep::identity());
    }
    for o in out.iter_mut() {
        *o = T::zero();
    }
    let ag = gravity.map(T::c);
    let mut w_next = Vector6::<T>::zeros();
    let mut scratch = PointStep::identity();
    for si in (0..model.segments.len()).rev() {
        let seg = &model.segments[si];
        let soft = match &model.links[seg.link].kind {
            LinkKind::Soft(s) => Some(s),
            LinkKind::Rigid(_) => None,
        };
        let v = buf.step[si].coad_inv_t_apply(&w_next);
        if let Some((r, _)) = record.as_mut() {
            r[si] = v;
        }
        if let Some(s) = soft {
            let y = tangent_t_apply(&buf.omega[si], &v);
            add_s_transpose(
                &s.basis,
                &model.segment_basis[si],
                &buf.xi[si],
                seg.h,
                s.magnus,
                &y,
                &mut out[s.dof_offset..],
            );
        }
        let mut w = v;
        let node_rt = buf.nodes[si].r.transpose();
        // Forces in the node frame; each point rotates them once more (mat-vec, not mat-mat).
        // Each point's partial step is computed into `step`: its record slot, or a
        // scratch one when nothing is recorded.
        let add_point = |p: &ChainPoint,
                         force_n: Vector3<T>,
                         moment_n: Vector3<T>,
                         w: &mut Vector6<T>,
                         out: &mut [T],
                         step: &mut PointStep<T>| {
            step.om = partial_step_into(model, p, q, &mut step.xi);
            step.g = exp(&step.om);
            let gt = step.g.r.transpose();
            let wp = join(&(gt * moment_n), &(gt * force_n));
            let wt = step.g.coad_inv_t_apply(&wp);
            if let Some(s) = soft {
                let y = tangent_t_apply(&step.om, &wt);
                add_s_transpose(&s.basis, &p.b, &step.xi, p.a, s.magnus, &y, &mut out[s.dof_offset..]);
            }
            *w += wt;
        };
        if gravity.norm_squared() > 0.0 {
            let (a, b) = model.mass_ranges[si];
            let ag_n = node_rt * ag;
            for (i, mp) in model.mass_points[a..b].iter().enumerate() {
                let step = match record.as_mut() {
                    Some((_, steps)) => &mut steps.mass[a + i],
                    None => &mut scratch,
                };
                add_point(&mp.point, ag_n * T::c(mp.mass), Vector3::zeros(), &mut w, out, step);
            }
        }
        for (i, l) in loads.iter().enumerate().filter(|(_, l)| l.point.segment == si) {
            let step = match record.as_mut() {
                Some((_, steps)) => &mut steps.loads[i],
                None => &mut scratch,
            };
            add_point(&l.point, node_rt * l.force.map(T::c), node_rt * l.moment.map(T::c), &mut w, out, step);
        }
        w_next = w;
    }
    w_next
}

/// The partial step from a point's segment start to the point, as the
/// residual pass computed it: Magnus exponent, Gauss-point strains and frame.
#[derive(Clone, Copy, Debug)]
pub struct PointStep<T: Real> {
    /// `Omega_p`.
    pub om: Vector6<T>,
    /// Strains at the partial step's Gauss points.
    pub xi: [Vector6<T>; MAX_GAUSS],
    /// `exp(Omega_p)`.
    pub g: Se3<T>,
}

impl<T: Real> PointStep<T> {
    fn identity() -> Self {
        Self { om: Vector6::zeros(), xi: [Vector6::zeros(); MAX_GAUSS], g: Se3::identity() }
    }
}

/// The partial steps of every mass point and point load of one evaluation.
#[derive(Clone, Debug)]
pub struct PointSteps<T: Real> {
    /// Per [`Model::mass_points`] entry.
    pub mass: Vec<PointStep<T>>,
    /// Per point load, in the order of the loads.
    pub loads: Vec<PointStep<T>>,
}

impl<T: Real> PointSteps<T> {
    /// Buffers sized for `model` (loads grow on first use).
    pub fn new(model: &Model) -> Self {
        Self { mass: vec![PointStep::identity(); model.mass_points.len()], loads: Vec::with_capacity(8) }
    }
}

/// Largest number of atoms of a step's `S` (one per Gauss point and active strain component).
const MAX_ATOMS: usize = 6 * MAX_GAUSS;
/// Largest number of coordinates of a link.
const MAX_LINK_DOF: usize = 6 * (crate::basis::MAX_ORDER + 1);

/// Scratch of [`external_forces_tangent`], sized once for a model (no allocation per call).
#[derive(Clone, Debug)]
pub struct ExternalTangentBuffer {
    /// `v_j` of every segment (see the backward recursion).
    seg_wrench: Vec<Vector6<f64>>,
    /// Columns of the body Jacobian `J` at the current node (n).
    jac: Vec<Vector6<f64>>,
    /// Per column: `U = sum_p h_p K_p` of the current segment's points (n).
    u: Vec<Vector3<f64>>,
    /// Columns of `T(Omega) S` of the current segment step (largest link basis).
    ts_seg: Vec<Vector6<f64>>,
    /// Per link column `a`: `P^T (T S)_a` summed over the current segment's steps,
    /// so that the rows of `sum_k (T_k S_k)^T P_k J` are `l_a . J_c`.
    l: Vec<Vector6<f64>>,
    /// Partial steps of the points, recorded with `seg_wrench`.
    steps: PointSteps<f64>,
    /// Component-major copies of `l` (6 x nl) or of `J`'s angular rows (3 x n).
    soa: Vec<f64>,
}

impl ExternalTangentBuffer {
    /// Buffers sized for `model`.
    pub fn new(model: &Model) -> Self {
        let n = model.n_dof;
        let nl = model
            .links
            .iter()
            .filter_map(|l| match &l.kind {
                LinkKind::Soft(s) => Some(s.basis.n_dof()),
                LinkKind::Rigid(_) => None,
            })
            .max()
            .unwrap_or(0);
        Self {
            seg_wrench: vec![Vector6::zeros(); model.segments.len()],
            jac: vec![Vector6::zeros(); n],
            u: vec![Vector3::zeros(); n],
            ts_seg: vec![Vector6::zeros(); nl],
            l: vec![Vector6::zeros(); nl],
            steps: PointSteps::new(model),
            soa: vec![0.0; (6 * nl).max(3 * n)],
        }
    }
}

/// `Lambda(y)` with `ad_delta^T y = Lambda(y) delta`: `[[skew(y_a), skew(y_l)], [skew(y_l), 0]]`.
#[inline]
fn lambda_matrix(y: &Vector6<f64>) -> Matrix6<f64> {
    let (a, l) = (skew(&ang(y)), skew(&lin(y)));
    let mut m = Matrix6::zeros();
    m.fixed_view_mut::<3, 3>(0, 0).copy_from(&a);
    m.fixed_view_mut::<3, 3>(0, 3).copy_from(&l);
    m.fixed_view_mut::<3, 3>(3, 0).copy_from(&l);
    m
}

/// For a step `Omega` and a fixed wrench `v`, what is needed to apply `T(Omega)`
/// and `Z = d(T(Omega)^T v)/dOmega` to vectors, and `y = T(Omega)^T v`.
///
/// With `T = I + sum_i a_i(theta^2) ad^i` (`theta^2 = |w|^2`), `u_i = (ad^T)^i v` and
/// `d u_i = Lambda(u_{i-1}) dOmega + ad^T d u_{i-1}`:
/// `Z = Lambda(m_0) + ad^T (Lambda(m_1) + ad^T (Lambda(m_2) + ad^T Lambda(m_3)))`
/// with `m_k = sum_{i>k} a_i u_{i-1-k}`, plus `2 (sum_i a_i' u_i) w^T` on the
/// angular columns (`a_i' = da_i/d theta^2`, exact: the same closed form or series
/// as `a_i`, differentiated).
struct StepTangent {
    om: Vector6<f64>,
    a: [f64; 4],
    m: [Vector6<f64>; 4],
    g: Vector6<f64>,
    y: Vector6<f64>,
}

impl StepTangent {
    fn new(om: &Vector6<f64>, v: &Vector6<f64>) -> Self {
        let w = ang(om);
        let c = tangent_coefficients(Dual::<1>::variable(w.dot(&w), 0));
        let a = [c[0].re, c[1].re, c[2].re, c[3].re];
        let da = [c[0].eps[0], c[1].eps[0], c[2].eps[0], c[3].eps[0]];
        let u1 = ad_t_apply(om, v);
        let u2 = ad_t_apply(om, &u1);
        let u3 = ad_t_apply(om, &u2);
        let u4 = ad_t_apply(om, &u3);
        let y = v + u1 * a[0] + u2 * a[1] + u3 * a[2] + u4 * a[3];
        let m = [
            v * a[0] + u1 * a[1] + u2 * a[2] + u3 * a[3],
            v * a[1] + u1 * a[2] + u2 * a[3],
            v * a[2] + u1 * a[3],
            v * a[3],
        ];
        let g = (u1 * da[0] + u2 * da[1] + u3 * da[2] + u4 * da[3]) * 2.0;
        Self { om: *om, a, m, g, y }
    }

    /// `T(Omega) = I + ad (a1 I + ad (a2 I + ad (a3 I + a4 ad)))`, column by column.
    fn t_matrix(&self) -> Matrix6<f64> {
        let a = &self.a;
        let adm = ad(&self.om);
        let mut x = adm * a[3];
        for &ak in [a[2], a[1], a[0]].iter() {
            for i in 0..6 {
                x[(i, i)] += ak;
            }
            for c in 0..6 {
                let col = ad_apply(&self.om, &x.column(c).into_owned());
                x.set_column(c, &col);
            }
        }
        for i in 0..6 {
            x[(i, i)] += 1.0;
        }
        x
    }

    /// `Z`, column by column (`Lambda(m) e_k` is a column of `Lambda(m)`).
    fn z_matrix(&self) -> Matrix6<f64> {
        let mut x = lambda_matrix(&self.m[3]);
        for m in [&self.m[2], &self.m[1], &self.m[0]] {
            let lm = lambda_matrix(m);
            for c in 0..6 {
                let col = ad_t_apply(&self.om, &x.column(c).into_owned()) + lm.column(c);
                x.set_column(c, &col);
            }
        }
        let w = ang(&self.om);
        for j in 0..3 {
            for i in 0..6 {
                x[(i, j)] += self.g[i] * w[j];
            }
        }
        x
    }
}

impl Sixth<f64> {
    /// Second derivatives of `y . Omega` with respect to the moments: block
    /// `[s][t]` (6 x 6) is `d^2 (y . Omega) / dB_s dB_t` (block `[2][2]` is zero).
    ///
    /// With `w . [X, Y] = X^T P(w) Y`, `P(w) = -Lambda(w)`, `w1 = ad_B1^T y`,
    /// `w11 = ad_B1^T w1`, `w2 = ad_B2^T y`, the blocks over the moments are
    /// `H11 = a3 (M3 + M3^T) + a5 (M5 + M5^T)` with `M3 = -P ad_B3`,
    /// `M5 = -(P ad_C + P ad_B1 ad_B2 + P(w1) ad_B2)`;
    /// `H12 = a1 P + a4 (P(w2) - (P ad_B2)^T) + a5 (P ad_B1^2 + P(w1) ad_B1 + P(w11))`;
    /// `H13 = a3 (P ad_B1 + P(w1))`, `H22 = a4 (P ad_B1 + (P ad_B1)^T)`,
    /// `H23 = a2 P`, `H33 = 0` (`Omega` is linear in `B3`). The moments are linear
    /// in the strains (`M6_MOMENTS`), so [`SoftStep`] works on them directly.
    fn hessian_moments(&self, y: &Vector6<f64>) -> [[Matrix6<f64>; 3]; 3] {
        let [b1, b2, b3] = &self.b;
        let a = M6;
        let pm = |w: &Vector6<f64>| -lambda_matrix(w);
        let p = pm(y);
        let w1 = ad_t_apply(b1, y);
        let w11 = ad_t_apply(b1, &w1);
        let w2 = ad_t_apply(b2, y);
        let (p1, p11, p2) = (pm(&w1), pm(&w11), pm(&w2));
        let (ad1, ad2) = (ad(b1), ad(b2));
        let pad1 = p * ad1;
        let m3 = -(p * ad(b3));
        let m5 = -(p * ad(&self.c) + (pad1 + p1) * ad2);
        let h11 = (m3 + m3.transpose()) * a[2] + (m5 + m5.transpose()) * a[4];
        let h12 = p * a[0] + (p2 - (p * ad2).transpose()) * a[3] + ((pad1 + p1) * ad1 + p11) * a[4];
        let h13 = (pad1 + p1) * a[2];
        let h22 = (pad1 + pad1.transpose()) * a[3];
        let h23 = p * a[1];
        [[h11, h12, h13], [h12.transpose(), h22, h23], [h13.transpose(), h23.transpose(), Matrix6::zeros()]]
    }
}

/// One soft step (a segment or a point's partial step) in "atom" form, for a
/// Magnus step with `G` Gauss points. Column `j` of `S = sum_g (dOmega/dxi_g) Phi_g`
/// is `sum_g Phi_g,j A_{G i + g}` for its component `comp_i` (the i-th active
/// one), with the atoms `A_{G i + g} = (dOmega/dxi_g) e_comp`. Fourth order
/// (`G = 2`): `A_{2i} = (h/2 - c ad_xi2) e_comp`, `A_{2i+1} = (h/2 + c ad_xi1) e_comp`,
/// `c = sqrt(3) h^2 / 12`. Sixth order (`G = 3`): the atoms are taken on the
/// moments instead of the Gauss points, `A_{3i+s} = (dOmega/dB_s) e_comp`
/// ([`Sixth::d_apply`]) with `Phi_s = h sum_g M6_MOMENTS[s][g] Phi_g` (the moments'
/// own basis values), so the second derivatives of the step are used on the
/// moments as [`Sixth::hessian_moments`] gives them, without a change of
/// variables per step. So `T S`
/// and the own-link block `S^T M S` are computed on the (at most 18) atoms,
/// not on the columns.
struct SoftStep<const G: usize> {
    /// Number of atoms.
    na: usize,
    /// Strain component of each group of `G` atoms.
    comp: [usize; 6],
    /// `T(Omega) A_k`.
    ta: [Vector6<f64>; MAX_ATOMS],
    /// The own-link block on the atoms, `G` (`g[k][l]`, `na x na`): the block is
    /// `C^T G C` with `S = A C`, `C` holding each column's `Phi` values.
    g: [[f64; MAX_ATOMS]; MAX_ATOMS],
    /// Link columns `[start, end)` of each atom group's component.
    range: [(usize, usize); 6],
    /// `Phi` at the step's Gauss points (sixth order: of its moments), per link column.
    phi: [[f64; MAX_LINK_DOF]; G],
    /// First atom of each link column.
    atom: [usize; MAX_LINK_DOF],
}

impl<const G: usize> SoftStep<G> {
    fn empty() -> Self {
        Self {
            na: 0,
            comp: [0; 6],
            ta: [Vector6::zeros(); MAX_ATOMS],
            g: [[0.0; MAX_ATOMS]; MAX_ATOMS],
            range: [(0, 0); 6],
            phi: [[0.0; MAX_LINK_DOF]; G],
            atom: [0; MAX_LINK_DOF],
        }
    }

    /// Atoms, `T A` and the block of `d(S^T T(Omega)^T v)/dq` at fixed `v`:
    /// `S^T Z S + sum_{g,k} Phi_g^T d^2(y . Omega)/dxi_g dxi_k Phi_k`, `y = T^T v`
    /// (fourth order: `c (Phi2^T Lambda(y) Phi1 - Phi1^T Lambda(y) Phi2)`).
    /// With `lower`, only the atom blocks that [`SoftStep::expand`] reads for
    /// the lower half are made (row group at or after the column group).
    #[allow(clippy::too_many_arguments)]
    fn fill(
        &mut self,
        basis: &StrainBasis,
        b: &[BasisPoint; MAX_GAUSS],
        xi: &[Vector6<f64>; MAX_GAUSS],
        om: &Vector6<f64>,
        h: f64,
        v: &Vector6<f64>,
        lower: bool,
    ) {
        let st = StepTangent::new(om, v);
        let mut atoms = [Vector6::zeros(); MAX_ATOMS];
        let sixth = (G == 3).then(|| Sixth::new(xi, h));
        let c = SQRT3_12 * h * h;
        let (ad1, ad2) = if G == 2 { (ad(&xi[0]), ad(&xi[1])) } else { (Matrix6::zeros(), Matrix6::zeros()) };
        // Columns are ordered by component, then degree (basis.rs).
        self.na = 0;
        let mut j = 0;
        for (comp, order) in basis.orders.iter().enumerate() {
            let Some(p) = *order else { continue };
            let k = self.na;
            if let Some(six) = &sixth {
                let mut e = Vector6::zeros();
                e[comp] = 1.0;
                atoms[k..k + 3].copy_from_slice(&six.d_apply(&e));
            } else {
                let mut a1 = ad2.column(comp) * -c;
                let mut a2 = ad1.column(comp) * c;
                a1[comp] += 0.5 * h;
                a2[comp] += 0.5 * h;
                atoms[k] = a1;
                atoms[k + 1] = a2;
            }
            self.comp[k / G] = comp;
            self.na += G;
            self.range[k / G] = (j, j + p + 1);
            for d in 0..=p {
                self.atom[j] = k;
                if G == 3 {
                    let pg = [b[0].p[d], b[1].p[d], b[2].p[d]];
                    for (row, m) in self.phi.iter_mut().zip(&M6_MOMENTS) {
                        row[j] = h * (m[0] * pg[0] + m[1] * pg[1] + m[2] * pg[2]);
                    }
                } else {
                    for g in 0..G {
                        self.phi[g][j] = b[g].p[d];
                    }
                }
                j += 1;
            }
        }
        let na = self.na;
        let (t, z) = (st.t_matrix(), st.z_matrix());
        for l in 0..na {
            self.ta[l] = t * atoms[l];
            let za = z * atoms[l];
            let k0 = if lower { l - l % G } else { 0 };
            for k in k0..na {
                self.g[k][l] = atoms[k].dot(&za);
            }
        }
        if let Some(six) = &sixth {
            let hm = six.hessian_moments(&st.y);
            for ki in 0..na / 3 {
                for kj in 0..if lower { ki + 1 } else { na / 3 } {
                    let (ci, cj) = (self.comp[ki], self.comp[kj]);
                    for (s, row) in hm.iter().enumerate() {
                        for (t, blk) in row.iter().enumerate().take(if s == 2 { 2 } else { 3 }) {
                            self.g[3 * ki + s][3 * kj + t] += blk[(ci, cj)];
                        }
                    }
                }
            }
        } else {
            // c (Phi2^T Lambda Phi1 - Phi1^T Lambda Phi2): rows of the second atom of a
            // pair against columns of the first, and the opposite.
            let lam = lambda_matrix(&st.y);
            for ki in 0..na / 2 {
                for kj in 0..if lower { ki + 1 } else { na / 2 } {
                    let x = c * lam[(self.comp[ki], self.comp[kj])];
                    self.g[2 * ki + 1][2 * kj] += x;
                    self.g[2 * ki][2 * kj + 1] -= x;
                }
            }
        }
    }

    /// `sum_g x_{k+g} Phi_g,j` for link column `j` (first atom `k`): column `j`
    /// of `X C` for per-atom values `x` (e.g. `x = T A` gives `T S`).
    #[inline]
    fn combine<V>(&self, x: &[V], j: usize) -> V
    where
        V: Copy + core::ops::Mul<f64, Output = V> + core::ops::Add<Output = V>,
    {
        let k = self.atom[j];
        let mut r = x[k] * self.phi[0][j];
        for g in 1..G {
            r = r + x[k + g] * self.phi[g][j];
        }
        r
    }

    /// `out[offset.., offset..] += scale S^T G S` (the link's own block of a
    /// column-major matrix with `nr` rows), by blocks of component pairs; with
    /// `lower`, only the entries on and below the diagonal.
    fn expand(&self, out: &mut [f64], nr: usize, offset: usize, scale: f64, lower: bool) {
        let groups = self.na / G;
        for pj in 0..groups {
            let (j0, j1) = self.range[pj];
            // Columns are ordered by component: the blocks of later components
            // (pi > pj) lie below the diagonal, those of earlier ones above it.
            let first = if lower { pj } else { 0 };
            for pi in first..groups {
                let (i0, i1) = self.range[pi];
                let gc: [[f64; G]; G] =
                    std::array::from_fn(|a| std::array::from_fn(|b| self.g[G * pi + a][G * pj + b] * scale));
                for j in j0..j1 {
                    // Rows from the diagonal on, in a diagonal block of the lower half.
                    let r0 = if lower && pi == pj { j } else { i0 };
                    // coef_a = sum_b G_ab Phi_b,j; column j gets sum_a coef_a Phi_a.
                    let coef: [f64; G] = std::array::from_fn(|a| (0..G).map(|b| gc[a][b] * self.phi[b][j]).sum());
                    let c0 = (offset + j) * nr + offset;
                    let col = &mut out[c0 + r0..c0 + i1];
                    if G == 2 {
                        let (p1, p2) = (&self.phi[0][r0..i1], &self.phi[1][r0..i1]);
                        for ((o, x1), x2) in col.iter_mut().zip(p1).zip(p2) {
                            *o += coef[0] * x1 + coef[1] * x2;
                        }
                    } else {
                        // (A slice, not the array: `phi[2]` must not be indexed when G = 2.)
                        let phi: &[[f64; MAX_LINK_DOF]] = &self.phi;
                        let (p1, p2, p3) = (&phi[0][r0..i1], &phi[1][r0..i1], &phi[2][r0..i1]);
                        let c = [coef[0], coef[1], coef[G - 1]];
                        for (((o, x1), x2), x3) in col.iter_mut().zip(p1).zip(p2).zip(p3) {
                            *o += c[0] * x1 + c[1] * x2 + c[2] * x3;
                        }
                    }
                }
            }
        }
    }
}

/// Adds `scale * dQ_e/dq` (n x n, top-left block of `out`) of gravity and the
/// point loads, exactly, and writes `Q_e` into `qe` ([`external_forces`]).
/// Needs [`forward`] on `buf` for `q` first. Returns the base wrench as
/// [`external_forces`] does.
///
/// Analytic second-order recursion. With `k` over the segment steps and the
/// points' partial steps, `g_k` the node a step starts from, `J_k` the body
/// Jacobian there, `S_k = dOmega_k/dq` and `C_k` the spatial wrench (about the
/// global origin) of the dead loads beyond the step's end, the backward
/// recursion computes `Q_e = sum_k S_k^T T_k^T v_k`, `v_k = Ad_{g_k}^T C_k`.
/// Differentiating, `d Ad_g^T C = ad_delta^T v + Ad_g^T dC` with
/// `delta = J_k dq` and `ad_delta^T v = Lambda(v) delta`, and `dC_k` is the
/// moment of the dead forces about the moving points, `sum_p [dP_p x F_p; 0]`;
/// since `sum_{k before p} S_k^T T_k^T Ad_{g_k}^T = J_p^T Ad_{g_p}^T` those
/// terms gather per point:
///
/// `dQ_e/dq = sum_k [ d(S_k^T T_k^T v)/dq|_v + (T_k S_k)^T Lambda(v_k) J_k ] + sum_p K_p^T H_p K_p`
///
/// with, in the frame of the point's segment start node, `K_p = J_node + T_p S_p`,
/// `H_p = [[skew(F) skew(r), -skew(F)], [0, 0]]`, `F` the point's force and `r`
/// its position. One forward sweep carries `J`; each segment adds its rows
/// (`L J`), its points' `J_ang^T U` and the own-link blocks. Cost
/// O(segments n^2 + points n_link^2), no dual numbers.
#[allow(clippy::too_many_arguments)]
pub fn external_forces_tangent(
    model: &Model,
    buf: &ChainBuffer<f64>,
    q: &[f64],
    gravity: &Vector3<f64>,
    loads: &[PointLoad],
    sb: &mut ExternalTangentBuffer,
    qe: &mut [f64],
    scale: f64,
    out: &mut DMatrix<f64>,
) -> Vector6<f64> {
    let base_wrench = external_forces_record(model, buf, q, gravity, loads, sb, qe);
    external_forces_tangent_recorded(model, buf, gravity, loads, sb, scale, out);
    base_wrench
}

/// [`external_forces`] that also records, in `sb`, what
/// [`external_forces_tangent_recorded`] needs: the wrench each segment step
/// acts on and the partial step of every mass point and point load.
pub fn external_forces_record(
    model: &Model,
    buf: &ChainBuffer<f64>,
    q: &[f64],
    gravity: &Vector3<f64>,
    loads: &[PointLoad],
    sb: &mut ExternalTangentBuffer,
    qe: &mut [f64],
) -> Vector6<f64> {
    let ExternalTangentBuffer { seg_wrench, steps, .. } = sb;
    external_forces_recorded(model, buf, q, gravity, loads, qe, Some((seg_wrench, steps)))
}

/// Adds `scale * dQ_e/dq` as [`external_forces_tangent`] does, from what
/// [`external_forces_record`] recorded in `sb` for the same chain `buf`,
/// gravity and loads (the residual pass of the same iterate): nothing of the
/// residual is computed twice.
pub fn external_forces_tangent_recorded(
    model: &Model,
    buf: &ChainBuffer<f64>,
    gravity: &Vector3<f64>,
    loads: &[PointLoad],
    sb: &mut ExternalTangentBuffer,
    scale: f64,
    out: &mut DMatrix<f64>,
) {
    load_tangent(model, buf, gravity, loads, sb, scale, false, out)
}

/// [`external_forces_tangent_recorded`], or with `lower` (loads without
/// moments: gravity and dead forces, whose `dQ_e/dq` is symmetric, the Hessian
/// of the loads' potential) only the entries on and below the diagonal of the
/// n x n block, in about two thirds of the work; the caller then mirrors the
/// block once everything symmetric is in it.
#[allow(clippy::too_many_arguments)]
pub(crate) fn load_tangent(
    model: &Model,
    buf: &ChainBuffer<f64>,
    gravity: &Vector3<f64>,
    loads: &[PointLoad],
    sb: &mut ExternalTangentBuffer,
    scale: f64,
    lower: bool,
    out: &mut DMatrix<f64>,
) {
    debug_assert!(!lower || loads.iter().all(|l| l.moment == Vector3::zeros()), "moments make dQe/dq unsymmetric");
    match model.magnus_order() {
        MagnusOrder::Fourth => tangent_recorded::<2>(model, buf, gravity, loads, sb, scale, lower, out),
        MagnusOrder::Sixth => tangent_recorded::<3>(model, buf, gravity, loads, sb, scale, lower, out),
    }
}

/// [`external_forces_tangent_recorded`] for Magnus steps with `G` Gauss points;
/// with `lower`, the entries on and below the diagonal only.
#[allow(clippy::too_many_arguments)]
fn tangent_recorded<const G: usize>(
    model: &Model,
    buf: &ChainBuffer<f64>,
    gravity: &Vector3<f64>,
    loads: &[PointLoad],
    sb: &mut ExternalTangentBuffer,
    scale: f64,
    lower: bool,
    out: &mut DMatrix<f64>,
) {
    let n = model.n_dof;
    for c in 0..n {
        sb.jac[c] = Vector6::zeros();
        sb.u[c] = Vector3::zeros();
    }
    let with_gravity = gravity.norm_squared() > 0.0;
    let nr = out.nrows();
    let mut step = SoftStep::<G>::empty();
    // Columns [0, ncols) of J may be nonzero at the current node.
    let mut ncols = 0;
    for (si, seg) in model.segments.iter().enumerate() {
        let soft = match &model.links[seg.link].kind {
            LinkKind::Soft(s) => Some(s),
            LinkKind::Rigid(_) => None,
        };
        let (offset, nl) = soft.map_or((0, 0), |s| (s.dof_offset, s.basis.n_dof()));
        let ncols_next = if soft.is_some() { ncols.max(offset + nl) } else { ncols };
        let ExternalTangentBuffer { jac, u, ts_seg, l, seg_wrench, steps: point_steps, soa } = &mut *sb;
        // The segment step: its own-link block and L = (T S)^T Lambda(v).
        if let Some(s) = soft {
            let v = seg_wrench[si];
            step.fill(&s.basis, &model.segment_basis[si], &buf.xi[si], &buf.omega[si], seg.h, &v, lower);
            step.expand(out.as_mut_slice(), nr, offset, scale, lower);
            let lt = lambda_matrix(&v).transpose();
            let mut la = [Vector6::zeros(); MAX_ATOMS];
            for k in 0..step.na {
                la[k] = lt * step.ta[k];
            }
            for a in 0..nl {
                ts_seg[a] = step.combine(&step.ta, a);
                l[a] = step.combine(&la, a);
            }
        }
        // The points, in the node frame: force F, moment m, position r; with
        // K_p = J + T_p S_p, their terms (T_p S_p)^T Lambda(v_p) J + K_p^T H_p K_p go to
        // L (with P_p = Lambda(v_p) + H_p = [[skew(m) + skew(r) skew(F), 0], [skew(F), 0]],
        // P_p^T x = [H_p x - m x x_a; 0]), to U (H_p K_p, for J^T H_p K_p) and to the
        // own block ((T S)^T H_p (T S)). Only the top rows of H_p are nonzero:
        // H_p x = F x (r x x_a - x_l).
        let node_rt = buf.nodes[si].r.transpose();
        let mut n_sum = Matrix3::<f64>::zeros();
        let mut f_sum = Vector3::<f64>::zeros();
        let mut has_points = false;
        let mut point = |p: &ChainPoint, ps: &PointStep<f64>, force: Vector3<f64>, moment: Vector3<f64>| {
            has_points = true;
            let (om, xi) = (ps.om, ps.xi);
            let (f, m, r) = (node_rt * force, node_rt * moment, ps.g.p);
            n_sum += skew(&f) * skew(&r);
            f_sum += f;
            if let Some(s) = soft {
                let vp = join(&(m + r.cross(&f)), &f);
                step.fill(&s.basis, &p.b, &xi, &om, p.a, &vp, lower);
                let (mut ha, mut pa) = ([Vector3::zeros(); MAX_ATOMS], [Vector3::zeros(); MAX_ATOMS]);
                for k in 0..step.na {
                    let x = step.ta[k];
                    let xa = ang(&x);
                    ha[k] = f.cross(&(r.cross(&xa) - lin(&x)));
                    pa[k] = ha[k] - m.cross(&xa);
                }
                // (T S)^T H (T S).
                for k in 0..step.na {
                    let xa = ang(&step.ta[k]);
                    for j in 0..if lower { k - k % G + G } else { step.na } {
                        step.g[k][j] += xa.dot(&ha[j]);
                    }
                }
                step.expand(out.as_mut_slice(), nr, offset, scale, lower);
                for a in 0..nl {
                    u[offset + a] += step.combine(&ha, a);
                    l[a] += join(&step.combine(&pa, a), &Vector3::zeros());
                }
            }
        };
        if with_gravity {
            let (a, b) = model.mass_ranges[si];
            for (mp, ps) in model.mass_points[a..b].iter().zip(&point_steps.mass[a..b]) {
                point(&mp.point, ps, gravity * mp.mass, Vector3::zeros());
            }
        }
        for (ld, ps) in loads.iter().zip(&point_steps.loads).filter(|(ld, _)| ld.point.segment == si) {
            point(&ld.point, ps, ld.force, ld.moment);
        }
        let od = out.as_mut_slice();
        // Rows of L J: with L's six components as contiguous rows (`soa`), each
        // column of the block is six multiply-adds over contiguous entries.
        if ncols > 0 && nl > 0 {
            for (k, row) in soa.chunks_exact_mut(nl).take(6).enumerate() {
                for (x, la) in row.iter_mut().zip(&l[..nl]) {
                    *x = la[k];
                }
            }
            let (l0, rest) = soa.split_at(nl);
            let (l1, rest) = rest.split_at(nl);
            let (l2, rest) = rest.split_at(nl);
            let (l3, rest) = rest.split_at(nl);
            let (l4, rest) = rest.split_at(nl);
            let l5 = &rest[..nl];
            for c in 0..ncols {
                // The rows from the diagonal on, for the lower half.
                let r0 = if lower { c.saturating_sub(offset).min(nl) } else { 0 };
                let jc = jac[c] * scale;
                let col = &mut od[c * nr + offset + r0..c * nr + offset + nl];
                let (c0, c1, c2, c3, c4, c5) = (jc[0], jc[1], jc[2], jc[3], jc[4], jc[5]);
                let rows = l0[r0..].iter().zip(&l1[r0..]).zip(&l2[r0..]).zip(&l3[r0..]).zip(&l4[r0..]).zip(&l5[r0..]);
                for (o, (((((a0, a1), a2), a3), a4), a5)) in col.iter_mut().zip(rows) {
                    *o += a0 * c0 + a1 * c1 + a2 * c2 + a3 * c3 + a4 * c4 + a5 * c5;
                }
            }
        }
        // U += (sum_p h_p) J, then J_ang^T U over rows [0, ncols), columns [0, ncols_next)
        // (J's angular rows made contiguous, as above).
        if has_points {
            for c in 0..ncols {
                let x = jac[c];
                u[c] += n_sum * ang(&x) - f_sum.cross(&lin(&x));
            }
            let (j0, rest) = soa.split_at_mut(ncols);
            let (j1, rest) = rest.split_at_mut(ncols);
            let j2 = &mut rest[..ncols];
            for (r, x) in jac[..ncols].iter().enumerate() {
                (j0[r], j1[r], j2[r]) = (x[0], x[1], x[2]);
            }
            for c in 0..ncols_next {
                let r0 = if lower { c.min(ncols) } else { 0 };
                let uc = u[c] * scale;
                let col = &mut od[c * nr + r0..c * nr + ncols];
                let (u0, u1, u2) = (uc[0], uc[1], uc[2]);
                let rows = j0[r0..].iter().zip(&j1[r0..]).zip(&j2[r0..]);
                for (o, ((a0, a1), a2)) in col.iter_mut().zip(rows) {
                    *o += a0 * u0 + a1 * u1 + a2 * u2;
                }
                u[c] = Vector3::zeros();
            }
        }
        // Advance J to the next node: Ad_E^-1 (J + T S).
        for a in 0..nl {
            jac[offset + a] += ts_seg[a];
        }
        let e = &buf.step[si];
        for x in jac[..ncols_next].iter_mut() {
            *x = e.ad_inv_apply(x);
        }
        ncols = ncols_next;
    }
}

/// The geometric Jacobian `J(X)` (6 x n, body frame of the point) and the frame
/// at a chain point, by the recursion (M4). `buf` must hold [`forward`] of `q`.
pub fn jacobian_at(model: &Model, buf: &ChainBuffer<f64>, q: &[f64], p: &ChainPoint) -> (Se3<f64>, Matrix6xX<f64>) {
    let n = model.n_dof;
    let mut j = Matrix6xX::<f64>::zeros(n);
    let mut tmp = Matrix6xX::<f64>::zeros(n);
    let g = jacobian_at_into(model, buf, q, p, &mut j, &mut tmp);
    (g, j)
}

/// [`jacobian_at`] into preallocated storage (no allocation): the Jacobian goes
/// to `j`, `tmp` is scratch; both must be 6 x n. Returns the frame at the point.
pub fn jacobian_at_into(
    model: &Model,
    buf: &ChainBuffer<f64>,
    q: &[f64],
    p: &ChainPoint,
    j: &mut Matrix6xX<f64>,
    tmp: &mut Matrix6xX<f64>,
) -> Se3<f64> {
    j.fill(0.0);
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
            j,
            tmp,
        );
    }
    let (om, xi) = partial_step(model, p, q);
    let gp = exp(&om);
    let seg = &model.segments[p.segment];
    step_jacobian(model, seg.link, &p.b, &xi, &om, &gp, p.a, j, tmp);
    buf.nodes[p.segment].compose(&gp)
}

#[allow(clippy::too_many_arguments)]
fn step_jacobian(
    model: &Model,
    link: usize,
    b: &[BasisPoint; MAX_GAUSS],
    xi: &[Vector6<f64>; MAX_GAUSS],
    om: &Vector6<f64>,
    g: &Se3<f64>,
    h: f64,
    j: &mut Matrix6xX<f64>,
    tmp: &mut Matrix6xX<f64>,
) {
    let adinv = g.adjoint_inv();
    tmp.copy_from(j);
    if let LinkKind::Soft(s) = &model.links[link].kind {
        // Column j of T S is sum_g Phi_g,j (T A_g) over the Gauss points, with the
        // atoms A_g = (dOmega/dxi_g) e_comp of its strain component: the atoms
        // are made once per component, not once per column.
        let t = tangent(om);
        let sixth = (s.magnus == MagnusOrder::Sixth).then(|| Sixth::new(xi, h));
        let c4 = SQRT3_12 * h * h;
        for (comp, order) in s.basis.orders.iter().enumerate() {
            let Some(p) = *order else { continue };
            let mut e = Vector6::zeros();
            e[comp] = 1.0;
            let mut ta = [Vector6::zeros(); MAX_GAUSS];
            let points = match &sixth {
                Some(six) => {
                    for (x, a) in ta.iter_mut().zip(moments_to_points(&six.d_apply(&e), h)) {
                        *x = t * a;
                    }
                    3
                }
                None => {
                    ta[0] = t * (e * (0.5 * h) - ad_apply(&xi[1], &e) * c4);
                    ta[1] = t * (e * (0.5 * h) + ad_apply(&xi[0], &e) * c4);
                    2
                }
            };
            let first = s.dof_offset + s.basis.column(comp, 0).expect("active component");
            for d in 0..=p {
                let mut col = ta[0] * b[0].p[d];
                for (x, bg) in ta.iter().zip(b).take(points).skip(1) {
                    col += x * bg.p[d];
                }
                let mut dst = tmp.fixed_view_mut::<6, 1>(0, first + d);
                dst += col;
            }
        }
    }
    // j = Ad^-1 tmp, column by column with fixed-size products (no packing buffer).
    for c in 0..j.ncols() {
        let col = adinv * tmp.fixed_view::<6, 1>(0, c);
        j.fixed_view_mut::<6, 1>(0, c).copy_from(&col);
    }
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
                let om = magnus4(
                    xi(x0 + super::super::model::GAUSS2[0] * h),
                    xi(x0 + super::super::model::GAUSS2[1] * h),
                    h,
                );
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

    /// Integrates `xi` over `[0, l]` with `n` sixth-order steps (`flip`: the
    /// even-degree terms with the sign of the `Y' = A Y` form).
    fn sixth_order_tip(xi: impl Fn(f64) -> Vector6<f64>, l: f64, n: usize) -> Se3<f64> {
        let h = l / n as f64;
        let mut g = Se3::<f64>::identity();
        for i in 0..n {
            let x0 = i as f64 * h;
            let x = crate::model::GAUSS3.map(|f| xi(x0 + f * h));
            g = g.compose(&exp(&magnus(&x, h, MagnusOrder::Sixth)));
        }
        g
    }

    fn rich_field(x: f64) -> Vector6<f64> {
        Vector6::new(2.0 * x, 3.0 - 8.0 * x * x, 1.5 * (3.0 * x).sin(), 1.0 + 0.2 * x, 0.3 * x, -0.1 + 0.4 * x * x)
    }

    #[test]
    fn magnus_step_is_sixth_order() {
        let reference = rk4(rich_field, 1.0, 20000);
        let errs: Vec<f64> = [2usize, 4, 8, 16]
            .iter()
            .map(|&n| (sixth_order_tip(rich_field, 1.0, n).matrix() - reference).abs().max())
            .collect();
        println!("sixth-order Magnus errors for n = 2, 4, 8, 16 intervals: {errs:?}");
        for w in errs.windows(2).skip(1) {
            let order = (w[0] / w[1]).log2();
            assert!(order > 5.7 && order < 6.5, "observed order {order} (errors {errs:?})");
        }
    }

    /// The moments' derivatives and second derivatives of the sixth-order step
    /// against dual numbers and central differences.
    #[test]
    fn sixth_order_step_derivatives() {
        let h = 0.05;
        let xi: [Vector6<f64>; 3] = [0.1, 0.5, 0.9].map(|s| rich_field(s) * 8.0);
        let y = Vector6::new(0.3, -1.1, 0.7, 2.0, -0.4, 0.9);
        let six = Sixth::new(&xi, h);
        // dOmega/dxi_g by forward-mode duals, one strain component at a time.
        for g in 0..3 {
            for c in 0..6 {
                let xd: [Vector6<Dual<1>>; 3] = std::array::from_fn(|k| {
                    Vector6::from_fn(|i, _| {
                        if k == g && i == c {
                            Dual::variable(xi[k][i], 0)
                        } else {
                            Dual::constant(xi[k][i])
                        }
                    })
                });
                let col = Sixth::new(&xd, h).omega().map(|d| d.eps[0]);
                let mut e = Vector6::zeros();
                e[c] = 1.0;
                let atom = moments_to_points(&six.d_apply(&e), h)[g];
                assert!((atom - col).norm() <= 1e-14 * col.norm().max(h), "d_apply g={g} c={c}: {atom} vs {col}");
                let yt = moments_to_points(&six.d_transpose(&y), h)[g];
                assert!((yt[c] - col.dot(&y)).abs() <= 1e-14 * y.norm() * col.norm().max(h), "d_transpose g={g} c={c}");
            }
        }
        // d^2 (y . Omega) by central differences of the transposed first derivative.
        // On the Gauss points: d^2/dxi_g dxi_k = sum_st h^2 M[s][g] M[t][k] d^2/dB_s dB_t.
        let hm = six.hessian_moments(&y);
        let hp: [[Matrix6<f64>; 3]; 3] = std::array::from_fn(|g| {
            std::array::from_fn(|k| {
                let mut x = Matrix6::zeros();
                for (s, row) in hm.iter().enumerate() {
                    for (t, blk) in row.iter().enumerate() {
                        x += blk * (M6_MOMENTS[s][g] * M6_MOMENTS[t][k] * h * h);
                    }
                }
                x
            })
        });
        let scale = hp.iter().flatten().map(|m| m.abs().max()).fold(0.0, f64::max);
        let eps = 1e-6;
        for k in 0..3 {
            for d in 0..6 {
                let at = |sign: f64| {
                    let mut x = xi;
                    x[k][d] += sign * eps;
                    moments_to_points(&Sixth::new(&x, h).d_transpose(&y), h)
                };
                let (p, m) = (at(1.0), at(-1.0));
                for g in 0..3 {
                    let fd = (p[g] - m[g]) / (2.0 * eps);
                    let an = hp[g][k].column(d).into_owned();
                    assert!((fd - an).norm() <= 1e-7 * scale, "hessian [{g}][{k}] column {d}: {an} vs {fd}");
                }
            }
        }
        assert!(scale > 0.0);
    }
}
