//! SE(3) and se(3): hat/vee, exponential and logarithm, adjoint maps and the
//! tangent operator `T(Omega)` (the differential of the exponential).
//!
//! Conventions (docs/method.md section 2): twists are angular first, `xi = [w; v]`;
//! wrenches are moment first, `[m; f]`. `hat(xi) = [[skew(w), v], [0, 0]]`,
//! `ad_xi = [[skew(w), 0], [skew(v), skew(w)]]`, `Ad_g = [[R, 0], [skew(p) R, R]]`.
//!
//! Every closed form is written in terms of `theta^2 = |w|^2` with a Taylor
//! branch below `theta = 0.5`, so values and dual-number derivatives stay exact
//! near (and at) zero rotation.

// Series coefficients are written to 17 significant digits, as computed.
#![allow(clippy::excessive_precision)]

use crate::scalar::Real;
use nalgebra::{Matrix3, Matrix4, Matrix6, Vector3, Vector6};

/// `skew(a) b = a x b`.
#[inline]
pub fn skew<T: Real>(a: &Vector3<T>) -> Matrix3<T> {
    let z = T::zero();
    Matrix3::new(z, -a[2], a[1], a[2], z, -a[0], -a[1], a[0], z)
}

/// Angular part of a twist or moment part of a wrench.
#[inline]
pub fn ang<T: Real>(x: &Vector6<T>) -> Vector3<T> {
    Vector3::new(x[0], x[1], x[2])
}

/// Linear part of a twist or force part of a wrench.
#[inline]
pub fn lin<T: Real>(x: &Vector6<T>) -> Vector3<T> {
    Vector3::new(x[3], x[4], x[5])
}

/// Stacks an angular (moment) and a linear (force) part.
#[inline]
pub fn join<T: Real>(a: &Vector3<T>, b: &Vector3<T>) -> Vector6<T> {
    Vector6::new(a[0], a[1], a[2], b[0], b[1], b[2])
}

/// `hat(xi)` in se(3) as a 4x4 matrix.
pub fn hat<T: Real>(xi: &Vector6<T>) -> Matrix4<T> {
    let w = skew(&ang(xi));
    let mut m = Matrix4::zeros();
    m.fixed_view_mut::<3, 3>(0, 0).copy_from(&w);
    m[(0, 3)] = xi[3];
    m[(1, 3)] = xi[4];
    m[(2, 3)] = xi[5];
    m
}

/// Inverse of [`hat`].
pub fn vee<T: Real>(m: &Matrix4<T>) -> Vector6<T> {
    Vector6::new(m[(2, 1)], m[(0, 2)], m[(1, 0)], m[(0, 3)], m[(1, 3)], m[(2, 3)])
}

/// The adjoint `ad_xi` (6x6) of se(3).
pub fn ad<T: Real>(xi: &Vector6<T>) -> Matrix6<T> {
    let w = skew(&ang(xi));
    let v = skew(&lin(xi));
    let mut m = Matrix6::zeros();
    m.fixed_view_mut::<3, 3>(0, 0).copy_from(&w);
    m.fixed_view_mut::<3, 3>(3, 3).copy_from(&w);
    m.fixed_view_mut::<3, 3>(3, 0).copy_from(&v);
    m
}

/// `ad_xi y` without forming the matrix (the Lie bracket `[xi, y]`).
#[inline]
pub fn ad_apply<T: Real>(xi: &Vector6<T>, y: &Vector6<T>) -> Vector6<T> {
    let (w, v) = (ang(xi), lin(xi));
    let (ya, yl) = (ang(y), lin(y));
    join(&w.cross(&ya), &(v.cross(&ya) + w.cross(&yl)))
}

/// `ad_xi^T y` without forming the matrix.
#[inline]
pub fn ad_t_apply<T: Real>(xi: &Vector6<T>, y: &Vector6<T>) -> Vector6<T> {
    let (w, v) = (ang(xi), lin(xi));
    let (ya, yl) = (ang(y), lin(y));
    join(&-(w.cross(&ya) + v.cross(&yl)), &-w.cross(&yl))
}

/// The coadjoint `ad*_xi = -ad_xi^T` (acts on wrenches).
pub fn coad<T: Real>(xi: &Vector6<T>) -> Matrix6<T> {
    -ad(xi).transpose()
}

/// Horner evaluation of a power series in `x` with coefficients `c`.
#[inline]
fn series<T: Real>(c: &[f64], x: T) -> T {
    let mut acc = T::c(c[c.len() - 1]);
    for &ck in c[..c.len() - 1].iter().rev() {
        acc = acc * x + ck;
    }
    acc
}

/// Taylor branch below this `theta^2`.
const SMALL_THETA2: f64 = 0.25;

// Taylor coefficients in theta^2 (from the series of each closed form, to theta^20).
const SINC: [f64; 11] = [
    1.0,
    -1.666_666_666_666_666_6e-1,
    8.333_333_333_333_333e-3,
    -1.984_126_984_126_984_1e-4,
    2.755_731_922_398_589_3e-6,
    -2.505_210_838_544_172e-8,
    1.605_904_383_682_161_3e-10,
    -7.647_163_731_819_816e-13,
    2.811_457_254_345_520_6e-15,
    -8.220_635_246_624_329e-18,
    1.957_294_106_339_126_3e-20,
];
const COSC: [f64; 11] = [
    0.5,
    -4.166_666_666_666_666_4e-2,
    1.388_888_888_888_889e-3,
    -2.480_158_730_158_730_2e-5,
    2.755_731_922_398_588_8e-7,
    -2.087_675_698_786_81e-9,
    1.147_074_559_772_972_5e-11,
    -4.779_477_332_387_385e-14,
    1.561_920_696_858_622_5e-16,
    -4.110_317_623_312_165e-19,
    8.896_791_392_450_574e-22,
];
const SINC3: [f64; 11] = [
    1.666_666_666_666_666_6e-1,
    -8.333_333_333_333_333e-3,
    1.984_126_984_126_984_1e-4,
    -2.755_731_922_398_589_3e-6,
    2.505_210_838_544_172e-8,
    -1.605_904_383_682_161_3e-10,
    7.647_163_731_819_816e-13,
    -2.811_457_254_345_520_6e-15,
    8.220_635_246_624_329e-18,
    -1.957_294_106_339_126_3e-20,
    3.868_170_170_630_684e-23,
];
const TA1: [f64; 11] = [
    0.5,
    0.0,
    -1.388_888_888_888_889e-3,
    4.960_317_460_317_46e-5,
    -8.267_195_767_195_768e-7,
    8.350_702_795_147_24e-9,
    -5.735_372_798_864_862e-11,
    2.867_686_399_432_431e-13,
    -1.093_344_487_801_036e-15,
    3.288_254_098_649_732e-18,
    -8.007_112_253_205_516e-21,
];
const TA2: [f64; 11] = [
    1.666_666_666_666_666_6e-1,
    0.0,
    -1.984_126_984_126_984_1e-4,
    5.511_463_844_797_178e-6,
    -7.515_632_515_632_516e-8,
    6.423_617_534_728_645e-10,
    -3.823_581_865_909_908e-12,
    1.686_874_352_607_312_5e-14,
    -5.754_444_672_637_03e-17,
    1.565_835_285_071_301e-19,
    -3.481_353_153_567_615_6e-22,
];
const TA3: [f64; 11] = [
    4.166_666_666_666_666_4e-2,
    -2.777_777_777_777_778e-3,
    7.440_476_190_476_191e-5,
    -1.102_292_768_959_435_5e-6,
    1.043_837_849_393_405e-8,
    -6.882_447_358_637_835e-11,
    3.345_634_132_671_17e-13,
    -1.249_536_557_486_898e-15,
    3.699_285_860_980_948_5e-18,
    -8.896_791_392_450_573e-21,
    1.772_911_328_205_730_1e-23,
];
const TA4: [f64; 11] = [
    8.333_333_333_333_333e-3,
    -3.968_253_968_253_968e-4,
    8.267_195_767_195_768e-6,
    -1.002_084_335_417_668_8e-7,
    8.029_521_918_410_807e-10,
    -4.588_298_239_091_89e-12,
    1.968_020_078_041_864_5e-14,
    -6.576_508_197_299_464e-17,
    1.761_564_695_705_213_6e-19,
    -3.868_170_170_630_684e-22,
    7.091_645_312_822_921e-25,
];

/// `(sin t / t, (1 - cos t) / t^2, (t - sin t) / t^3)` from `t^2`.
#[inline]
pub fn exp_coefficients<T: Real>(t2: T) -> (T, T, T) {
    if t2.re() < SMALL_THETA2 {
        (series(&SINC, t2), series(&COSC, t2), series(&SINC3, t2))
    } else {
        let t = t2.sqrt();
        let (s, c) = (t.sin(), t.cos());
        (s / t, (T::one() - c) / t2, (t - s) / (t2 * t))
    }
}

/// The coefficients `a1..a4` of `T(Omega) = I + a1 ad + a2 ad^2 + a3 ad^3 + a4 ad^4`.
#[inline]
pub fn tangent_coefficients<T: Real>(t2: T) -> [T; 4] {
    if t2.re() < SMALL_THETA2 {
        [series(&TA1, t2), series(&TA2, t2), series(&TA3, t2), series(&TA4, t2)]
    } else {
        let t = t2.sqrt();
        let (s, c) = (t.sin(), t.cos());
        let t3 = t2 * t;
        let t4 = t2 * t2;
        let t5 = t4 * t;
        let two = T::c(2.0);
        [
            (T::c(4.0) - c * 4.0 - t * s) / (t2 * two),
            (t * 4.0 - s * 5.0 + t * c) / (t3 * two),
            (two - c * 2.0 - t * s) / (t4 * two),
            (t * 2.0 - s * 3.0 + t * c) / (t5 * two),
        ]
    }
}

/// A rigid transformation `g = (R, p)` of SE(3).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Se3<T: Real> {
    /// Rotation (columns: the frame's axes in the parent frame).
    pub r: Matrix3<T>,
    /// Translation (the frame's origin in the parent frame), m.
    pub p: Vector3<T>,
}

impl<T: Real> Se3<T> {
    /// The identity.
    pub fn identity() -> Self {
        Self { r: Matrix3::identity(), p: Vector3::zeros() }
    }

    /// `self * other`.
    #[inline]
    pub fn compose(&self, o: &Self) -> Self {
        Self { r: self.r * o.r, p: self.r * o.p + self.p }
    }

    /// The inverse transformation.
    pub fn inverse(&self) -> Self {
        let rt = self.r.transpose();
        Self { r: rt, p: -(rt * self.p) }
    }

    /// The 4x4 homogeneous matrix.
    pub fn matrix(&self) -> Matrix4<T> {
        let mut m = Matrix4::identity();
        m.fixed_view_mut::<3, 3>(0, 0).copy_from(&self.r);
        m.fixed_view_mut::<3, 1>(0, 3).copy_from(&self.p);
        m
    }

    /// `Ad_g` (6x6).
    pub fn adjoint(&self) -> Matrix6<T> {
        let mut m = Matrix6::zeros();
        m.fixed_view_mut::<3, 3>(0, 0).copy_from(&self.r);
        m.fixed_view_mut::<3, 3>(3, 3).copy_from(&self.r);
        m.fixed_view_mut::<3, 3>(3, 0).copy_from(&(skew(&self.p) * self.r));
        m
    }

    /// `Ad_g^-1 = Ad_{g^-1}` (6x6).
    pub fn adjoint_inv(&self) -> Matrix6<T> {
        self.inverse().adjoint()
    }

    /// `Ad_g^-1 xi` (a twist expressed in the child frame).
    #[inline]
    pub fn ad_inv_apply(&self, xi: &Vector6<T>) -> Vector6<T> {
        let rt = self.r.transpose();
        let w = ang(xi);
        let v = lin(xi);
        join(&(rt * w), &(rt * (v - self.p.cross(&w))))
    }

    /// `Ad_g^-T w`: a wrench given in the child frame, expressed in the parent
    /// frame about the parent's origin.
    #[inline]
    pub fn coad_inv_t_apply(&self, w: &Vector6<T>) -> Vector6<T> {
        let f = self.r * lin(w);
        let m = self.r * ang(w) + self.p.cross(&f);
        join(&m, &f)
    }
}

impl Se3<f64> {
    /// Converts the value to another scalar type (constant derivatives).
    pub fn cast<T: Real>(&self) -> Se3<T> {
        Se3 { r: self.r.map(T::c), p: self.p.map(T::c) }
    }
}

impl<T: Real> Se3<T> {
    /// The value part, as f64.
    pub fn re(&self) -> Se3<f64> {
        Se3 { r: self.r.map(|x| x.re()), p: self.p.map(|x| x.re()) }
    }
}

/// `exp(hat(omega))` in closed form.
pub fn exp<T: Real>(omega: &Vector6<T>) -> Se3<T> {
    let w = ang(omega);
    let v = lin(omega);
    let t2 = w.dot(&w);
    let (a, b, c) = exp_coefficients(t2);
    // skew(w)^2 = w w^T - |w|^2 I; V v = v + b (w x v) + c w x (w x v).
    let z = T::zero();
    let mut r = Matrix3::new(z, -w[2] * a, w[1] * a, w[2] * a, z, -w[0] * a, -w[1] * a, w[0] * a, z);
    for i in 0..3 {
        for j in 0..3 {
            r[(i, j)] += w[i] * w[j] * b;
        }
        r[(i, i)] += T::one() - t2 * b;
    }
    let wv = w.cross(&v);
    let p = v + wv * b + w.cross(&wv) * c;
    Se3 { r, p }
}

/// `log(g)`: the twist `Omega` with `exp(hat(Omega)) = g`, rotation angle in [0, pi).
pub fn log(g: &Se3<f64>) -> Vector6<f64> {
    let r = &g.r;
    let cos_t = ((r.trace() - 1.0) * 0.5).clamp(-1.0, 1.0);
    let axis_sin = Vector3::new(r[(2, 1)] - r[(1, 2)], r[(0, 2)] - r[(2, 0)], r[(1, 0)] - r[(0, 1)]) * 0.5;
    let sin_t = axis_sin.norm();
    let t = sin_t.atan2(cos_t);
    let w = if t < 1e-6 {
        // sin t / t ~ 1 - t^2/6.
        axis_sin * (1.0 + t * t / 6.0)
    } else if t < std::f64::consts::PI - 1e-6 {
        axis_sin * (t / sin_t)
    } else {
        // Near pi: axis from the symmetric part.
        let s = (r + r.transpose()) * 0.5 - Matrix3::identity() * cos_t;
        let mut k = 0;
        for j in 1..3 {
            if s[(j, j)] > s[(k, k)] {
                k = j;
            }
        }
        let mut axis = s.column(k).into_owned();
        axis /= axis.norm();
        if axis.dot(&axis_sin) < 0.0 {
            axis = -axis;
        }
        axis * t
    };
    let t2 = w.dot(&w);
    // V^-1 = I - 1/2 W + (1/t^2)(1 - (t sin t)/(2(1 - cos t))) W^2.
    let wx = skew(&w);
    let coef = if t2 < 1e-8 {
        1.0 / 12.0 + t2 / 720.0
    } else {
        let t = t2.sqrt();
        (1.0 - t * t.sin() / (2.0 * (1.0 - t.cos()))) / t2
    };
    let vinv = Matrix3::identity() - wx * 0.5 + wx * wx * coef;
    join(&w, &(vinv * g.p))
}

/// The tangent operator `T(Omega) = sum_k ad_Omega^k / (k+1)!` in closed form,
/// so that for `g = g0 exp(Omega(q))` the body twist is
/// `Ad_{exp Omega}^-1 (eta0 + T(Omega) dOmega)`.
pub fn tangent<T: Real>(omega: &Vector6<T>) -> Matrix6<T> {
    let w = ang(omega);
    let [a1, a2, a3, a4] = tangent_coefficients(w.dot(&w));
    let a = ad(omega);
    let a_2 = a * a;
    let a_3 = a_2 * a;
    let a_4 = a_2 * a_2;
    Matrix6::identity() + a * a1 + a_2 * a2 + a_3 * a3 + a_4 * a4
}

/// `T(Omega)^T y` without forming the matrix.
#[inline]
pub fn tangent_t_apply<T: Real>(omega: &Vector6<T>, y: &Vector6<T>) -> Vector6<T> {
    let w = ang(omega);
    let [a1, a2, a3, a4] = tangent_coefficients(w.dot(&w));
    let y1 = ad_t_apply(omega, y);
    let y2 = ad_t_apply(omega, &y1);
    let y3 = ad_t_apply(omega, &y2);
    let y4 = ad_t_apply(omega, &y3);
    y + y1 * a1 + y2 * a2 + y3 * a3 + y4 * a4
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scalar::Dual;

    fn twist(s: f64) -> Vector6<f64> {
        Vector6::new(0.3, -0.7, 0.5, 0.2, 0.1, -0.4) * s
    }

    fn series_exp(omega: &Vector6<f64>) -> Matrix4<f64> {
        let h = hat(omega);
        let mut term = Matrix4::identity();
        let mut sum = Matrix4::identity();
        for k in 1..40 {
            term = term * h / k as f64;
            sum += term;
        }
        sum
    }

    fn series_tangent(omega: &Vector6<f64>) -> Matrix6<f64> {
        let a = ad(omega);
        let mut term = Matrix6::identity();
        let mut sum = Matrix6::identity();
        for k in 1..40 {
            term = term * a / (k + 1) as f64;
            sum += term;
        }
        sum
    }

    #[test]
    fn exp_matches_matrix_series_at_all_scales() {
        // Scales on both sides of the Taylor switch and near zero.
        for s in [0.0, 1e-9, 1e-4, 0.3, 0.5, 0.55, 1.0, 2.5, 4.0] {
            let om = twist(s);
            let e = exp(&om).matrix();
            let err = (e - series_exp(&om)).abs().max();
            assert!(err < 1e-13, "scale {s}: {err}");
        }
    }

    #[test]
    fn log_inverts_exp() {
        for s in [0.0, 1e-8, 1e-3, 0.5, 1.0, 3.0, 3.4] {
            let om = twist(s);
            let back = log(&exp(&om));
            let err = (back - om).abs().max();
            assert!(err < 1e-10, "scale {s}: {err}");
        }
    }

    #[test]
    fn tangent_matches_series_and_minimal_polynomial() {
        for s in [0.0, 1e-6, 0.2, 0.49, 0.51, 1.0, 2.0, 3.0] {
            let om = twist(s);
            let err = (tangent(&om) - series_tangent(&om)).abs().max();
            assert!(err < 1e-13, "scale {s}: {err}");
            let y = Vector6::new(1.0, -2.0, 0.5, 0.3, 0.9, -1.1);
            let e2 = (tangent(&om).transpose() * y - tangent_t_apply(&om, &y)).abs().max();
            assert!(e2 < 1e-13);
        }
    }

    #[test]
    fn tangent_is_differential_of_exp() {
        // exp(Omega)^-1 d/de exp(Omega + e dOmega) = hat(Ad^-1 T(Omega) dOmega), central FD.
        for s in [0.0, 0.3, 1.2] {
            let om = twist(s);
            let d = Vector6::new(-0.2, 0.4, 0.1, 0.7, -0.3, 0.2);
            let e = 1e-6;
            let gp = exp(&(om + d * e)).matrix();
            let gm = exp(&(om - d * e)).matrix();
            let g = exp(&om);
            let fd = g.inverse().matrix() * (gp - gm) / (2.0 * e);
            let fd = vee(&fd);
            let an = g.ad_inv_apply(&(tangent(&om) * d));
            let err = (fd - an).abs().max();
            assert!(err < 1e-8, "scale {s}: {err}");
        }
    }

    #[test]
    fn adjoint_identities() {
        let g = exp(&twist(1.3));
        let h = exp(&Vector6::new(0.1, 0.2, -0.9, 0.4, -0.5, 0.6));
        let xi = Vector6::new(0.5, -0.1, 0.3, 1.0, 2.0, -0.5);
        // Ad_g hat(xi) = g hat(xi) g^-1.
        let lhs = hat(&(g.adjoint() * xi));
        let rhs = g.matrix() * hat(&xi) * g.inverse().matrix();
        assert!((lhs - rhs).abs().max() < 1e-13);
        // Ad_{gh} = Ad_g Ad_h, Ad_g^-1 = Ad_{g^-1}.
        assert!(((g.compose(&h)).adjoint() - g.adjoint() * h.adjoint()).abs().max() < 1e-13);
        assert!((g.adjoint_inv() * g.adjoint() - Matrix6::identity()).abs().max() < 1e-13);
        // ad_xi y = [hat xi, hat y]; ad* = -ad^T; applied forms equal matrices.
        let y = Vector6::new(-0.3, 0.8, 0.2, 0.1, -0.7, 0.4);
        let br = hat(&xi) * hat(&y) - hat(&y) * hat(&xi);
        assert!((vee(&br) - ad(&xi) * y).abs().max() < 1e-13);
        assert!((ad_apply(&xi, &y) - ad(&xi) * y).abs().max() < 1e-13);
        assert!((ad_t_apply(&xi, &y) - ad(&xi).transpose() * y).abs().max() < 1e-13);
        assert!((coad(&xi) + ad(&xi).transpose()).abs().max() == 0.0);
        assert!((g.ad_inv_apply(&y) - g.adjoint_inv() * y).abs().max() < 1e-13);
        assert!((g.coad_inv_t_apply(&y) - g.adjoint_inv().transpose() * y).abs().max() < 1e-13);
        // Ad_{exp xi} = exp(ad_xi) (matrix series).
        let mut term = Matrix6::identity();
        let mut sum = Matrix6::identity();
        for k in 1..40 {
            term = term * ad(&xi) / k as f64;
            sum += term;
        }
        assert!((exp(&xi).adjoint() - sum).abs().max() < 1e-12);
    }

    #[test]
    fn dual_derivatives_through_exp_near_zero() {
        // d/ds exp(s * om) at s = 0 is hat(om); must hold on the Taylor branch.
        let om = twist(1.0);
        let omd: Vector6<Dual<1>> = om.map(|x| Dual::variable(0.0, 0) * x);
        let g = exp(&omd);
        let d = Matrix4::from_fn(|i, j| g.matrix()[(i, j)].eps[0]);
        assert!((d - hat(&om)).abs().max() < 1e-15);
        let gv = exp(&om.map(|x| Dual::<1>::variable(0.4, 0) * x));
        let fd = (exp(&(om * (0.4 + 1e-6))).matrix() - exp(&(om * (0.4 - 1e-6))).matrix()) / 2e-6;
        let dd = Matrix4::from_fn(|i, j| gv.matrix()[(i, j)].eps[0]);
        assert!((dd - fd).abs().max() < 1e-8);
    }

    /// `1 / n!` in floating point.
    fn inv_factorial(n: usize) -> f64 {
        (1..=n).fold(1.0, |acc, k| acc / k as f64)
    }

    /// `(-1)^k`.
    fn sign(k: usize) -> f64 {
        if k % 2 == 0 {
            1.0
        } else {
            -1.0
        }
    }

    /// Coefficient of `t^(2k)` in `cos t`, and of `t^(2k+1)` in `sin t`.
    fn cos_c(k: usize) -> f64 {
        sign(k) * inv_factorial(2 * k)
    }
    fn sin_c(k: usize) -> f64 {
        sign(k) * inv_factorial(2 * k + 1)
    }

    fn assert_table(name: &str, table: &[f64; 11], want: impl Fn(usize) -> f64) {
        for (j, &got) in table.iter().enumerate() {
            let w = want(j);
            // relative to the coefficient itself (an exact 0 within 1e-30)
            assert!((got - w).abs() <= 4e-16 * w.abs() + 1e-30, "{name}[{j}] = {got:e}, its series gives {w:e}");
        }
    }

    /// Every Taylor coefficient table against the series of its closed form, derived
    /// here from the series of sin and cos (not from the tables): a digit or sign
    /// changed in any coefficient fails, also where its term is too small to show
    /// in the functions' values.
    #[test]
    fn taylor_tables_match_the_series_of_their_closed_forms() {
        assert_table("SINC", &SINC, sin_c); // sin t / t
        assert_table("COSC", &COSC, |j| -cos_c(j + 1)); // (1 - cos t) / t^2
        assert_table("SINC3", &SINC3, |j| -sin_c(j + 1)); // (t - sin t) / t^3
                                                          // a1 = (4 - 4 cos t - t sin t) / (2 t^2): the t^(2k) coefficient of the
                                                          // numerator is -4 cos_k - sin_(k-1) for k >= 1 (the constant cancels).
        let even = |k: usize, a: f64| -a * cos_c(k) - sin_c(k - 1);
        assert_table("TA1", &TA1, |j| even(j + 1, 4.0) / 2.0);
        // a3 = (2 - 2 cos t - t sin t) / (2 t^4)
        assert_table("TA3", &TA3, |j| even(j + 2, 2.0) / 2.0);
        // a2 = (4 t - 5 sin t + t cos t) / (2 t^3): the t^(2k+1) coefficient of the
        // numerator is -5 sin_k + cos_k for k >= 1.
        let odd = |k: usize, b: f64| -b * sin_c(k) + cos_c(k);
        assert_table("TA2", &TA2, |j| odd(j + 1, 5.0) / 2.0);
        // a4 = (2 t - 3 sin t + t cos t) / (2 t^5)
        assert_table("TA4", &TA4, |j| odd(j + 2, 3.0) / 2.0);
        // The orders below each denominator cancel (the closed forms are finite at 0):
        // a1: t^0; a2: t^1; a3: t^0 and t^2; a4: t^1 and t^3.
        let low = [
            4.0 - 4.0 * cos_c(0),
            4.0 - 5.0 * sin_c(0) + cos_c(0),
            2.0 - 2.0 * cos_c(0),
            even(1, 2.0),
            2.0 - 3.0 * sin_c(0) + cos_c(0),
            odd(1, 3.0),
        ];
        assert!(low.iter().all(|v| v.abs() < 1e-15), "{low:?}");
    }
}
