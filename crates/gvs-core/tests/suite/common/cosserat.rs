//! An independent reference for the statics: a shooting solution of the
//! Cosserat rod equations, written for the tests and sharing no algorithm with
//! the library (no strain basis, no Magnus step, no Galerkin projection, no
//! library Jacobian). Only the physical data are read from the `Model`: link
//! lengths and kinds, the section stiffness `Sigma(X)` (bare section plus rods),
//! mass per length, rigid-link twists and masses, actuator routings and spans,
//! the base pose.
//!
//! The strong form of (M8) at every section `X` of a soft link, with all six
//! strains free (true Cosserat rod):
//!
//! `Sigma (xi - xi*) + sum_k u_k [d_k x t_k; t_k] = W(X)`,
//!
//! where `W(X) = [R^T m; R^T n]` is the body-frame wrench of the external loads
//! beyond `X`: in the global frame `n(X)` is the sum of the forces beyond `X`
//! and `m(X)` their moment about `p(X)`, so `n' = -rho A a_g`, `m' = -p' x n`
//! with `n(L) = F_tip`, `m(L) = M_tip`; `t_k` is the unit path tangent (M6).
//! The frames follow `R' = R skew(w)`, `p' = R v`; a length-controlled rod's
//! length change is `int (|t~_k| - |t~_k(xi*)|) dX` (M9). At every integration
//! point the 6x6 nonlinear constitutive equation is solved for `xi` by Newton.
//! Integration from the base by classical RK4 (own constants) with `steps`
//! steps per soft link; rigid links jump `g -> g exp(xi_r)` (pure translation
//! here) and carry `n`, `m` (moment shifted to the new point, the link's mass
//! at its middle). Shooting unknowns: the base moment `m(0)` (3) and the forces
//! of the length-controlled actuators; `n(0) = F_tip + total weight` is known.
//! Equations: `m(L) = M_tip` and the length targets; Newton with a
//! central-difference Jacobian and backtracking.

use gvs_core::model::{Control, LinkKind, Routing};
use gvs_core::Model;
use nalgebra::{DMatrix, DVector, Matrix3, Matrix6, Vector3, Vector6};

/// Result of a shooting solve.
#[derive(Clone, Debug)]
pub struct Shot {
    /// Tip position (global), m.
    pub tip: Vector3<f64>,
    /// Tip rotation (global).
    pub tip_r: Matrix3<f64>,
    /// All actuator forces, N (tension positive).
    pub u: Vec<f64>,
    /// Final residual norm of the shooting equations.
    pub residual: f64,
}

fn skew(a: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -a.z, a.y, a.z, 0.0, -a.x, -a.y, a.x, 0.0)
}

/// Offset `d` and `d'` of a routing at arc length `x` (written out here).
fn offset(r: &Routing, x: f64) -> (Vector3<f64>, Vector3<f64>) {
    match *r {
        Routing::Straight { radius, angle } => {
            (Vector3::new(0.0, radius * angle.cos(), radius * angle.sin()), Vector3::zeros())
        }
        Routing::Helical { radius, angle, turns_per_m } => {
            let k = 2.0 * std::f64::consts::PI * turns_per_m;
            let th = angle + k * x;
            (
                Vector3::new(0.0, radius * th.cos(), radius * th.sin()),
                Vector3::new(0.0, -radius * k * th.sin(), radius * k * th.cos()),
            )
        }
    }
}

/// The rod problem read from a model.
pub struct Cosserat<'a> {
    model: &'a Model,
    /// RK4 steps per soft link.
    pub steps: usize,
}

struct State {
    r: Matrix3<f64>,
    p: Vector3<f64>,
    m: Vector3<f64>,
    n: Vector3<f64>,
    y: Vec<f64>,
}

impl<'a> Cosserat<'a> {
    /// The rod of `model`, `steps` RK4 steps per soft link.
    pub fn new(model: &'a Model, steps: usize) -> Self {
        Self { model, steps }
    }

    /// Whether actuator `a` runs through arc length `x` (already inside its link).
    fn spans(a: &gvs_core::model::Actuator, x: f64) -> bool {
        a.start <= x && x <= a.end
    }

    /// `x` moved 1e-12 m inside soft link `li`: an RK stage at a link end then
    /// sees that link's section and actuators (as the library's quadrature
    /// points, which lie strictly inside), not the neighbour's.
    fn inside(&self, li: usize, x: f64) -> f64 {
        let l = &self.model.links[li];
        x.clamp(l.start + 1e-12, l.start + l.length - 1e-12)
    }

    /// Solves `Sigma (xi - xi*) + sum u_k C_k t_k(xi) = w` for `xi` by Newton from `guess`.
    fn strain(&self, li: usize, x: f64, u: &[f64], w: &Vector6<f64>, guess: &mut Vector6<f64>) -> Vector6<f64> {
        let x = self.inside(li, x);
        let sig = self.model.section_stiffness_at(li, x);
        let star = Vector6::new(0.0, 0.0, 0.0, 1.0, 0.0, 0.0);
        let mut xi = *guess;
        for it in 0..50 {
            let mut f = Vector6::zeros();
            let mut jm = Matrix6::zeros();
            for c in 0..6 {
                f[c] = sig[c] * (xi[c] - star[c]) - w[c];
                jm[(c, c)] = sig[c];
            }
            for (k, a) in self.model.actuators.iter().enumerate() {
                if u[k] == 0.0 || !Self::spans(a, x) {
                    continue;
                }
                let (d, dp) = offset(&a.routing, x);
                let om = Vector3::new(xi[0], xi[1], xi[2]);
                let tt = Vector3::new(xi[3], xi[4], xi[5]) + om.cross(&d) + dp;
                let nt = tt.norm();
                let t = tt / nt;
                let dt = d.cross(&t);
                for c in 0..3 {
                    f[c] += u[k] * dt[c];
                    f[3 + c] += u[k] * t[c];
                }
                // d(C t)/dxi = C P C^T / |t~|, C = [skew(d); I], P = I - t t^T.
                let pm = (Matrix3::identity() - t * t.transpose()) / nt;
                let sd = skew(&d);
                let blocks = [[sd * pm * sd.transpose(), sd * pm], [pm * sd.transpose(), pm]];
                for (bi, row) in blocks.iter().enumerate() {
                    for (bj, b) in row.iter().enumerate() {
                        for i in 0..3 {
                            for j in 0..3 {
                                jm[(3 * bi + i, 3 * bj + j)] += u[k] * b[(i, j)];
                            }
                        }
                    }
                }
            }
            let dx = jm.lu().solve(&f).expect("constitutive Jacobian nonsingular");
            xi -= dx;
            if dx.norm() < 1e-15 * (1.0 + xi.norm()) || it == 49 {
                break;
            }
        }
        *guess = xi;
        xi
    }

    /// Derivatives of the state at `x` on soft link `li`.
    #[allow(clippy::too_many_arguments)]
    fn rhs(&self, li: usize, x: f64, s: &State, u: &[f64], gravity: &Vector3<f64>, guess: &mut Vector6<f64>) -> State {
        let LinkKind::Soft(soft) = &self.model.links[li].kind else { unreachable!() };
        let rt = s.r.transpose();
        let (mb, nb) = (rt * s.m, rt * s.n);
        let w = Vector6::new(mb.x, mb.y, mb.z, nb.x, nb.y, nb.z);
        let xi = self.strain(li, x, u, &w, guess);
        let om = Vector3::new(xi[0], xi[1], xi[2]);
        let v = Vector3::new(xi[3], xi[4], xi[5]);
        let dp = s.r * v;
        let mut y = vec![0.0; s.y.len()];
        let xin = self.inside(li, x);
        for (k, a) in self.model.actuators.iter().enumerate() {
            if Self::spans(a, xin) {
                let (d, dd) = offset(&a.routing, x);
                y[k] = (v + om.cross(&d) + dd).norm() - (Vector3::x() + dd).norm();
            }
        }
        State { r: s.r * skew(&om), p: dp, m: -dp.cross(&s.n), n: -gravity * soft.mass_per_length, y }
    }

    /// Integrates from the base with base moment `m0`, all actuator forces `u`.
    fn integrate(&self, m0: &Vector3<f64>, u: &[f64], gravity: &Vector3<f64>, f_tip: &Vector3<f64>) -> State {
        let model = self.model;
        let weight: Vector3<f64> = gravity * model.total_mass();
        let mut s = State { r: model.base.r, p: model.base.p, m: *m0, n: f_tip + weight, y: vec![0.0; u.len()] };
        let mut guess = Vector6::new(0.0, 0.0, 0.0, 1.0, 0.0, 0.0);
        for (li, link) in model.links.iter().enumerate() {
            match &link.kind {
                LinkKind::Rigid(r) => {
                    // Mass at the middle: n drops by its weight there.
                    let tw = r.twist;
                    assert!(tw.fixed_rows::<3>(0).norm() == 0.0, "reference handles translating connectors");
                    let half = s.r * tw.fixed_rows::<3>(3).into_owned() * 0.5;
                    s.m -= half.cross(&s.n);
                    s.p += half;
                    s.n -= gravity * r.mass;
                    s.m -= half.cross(&s.n);
                    s.p += half;
                }
                LinkKind::Soft(_) => {
                    let h = link.length / self.steps as f64;
                    for i in 0..self.steps {
                        let x = link.start + i as f64 * h;
                        let add = |s: &State, k: &State, c: f64| State {
                            r: s.r + k.r * c,
                            p: s.p + k.p * c,
                            m: s.m + k.m * c,
                            n: s.n + k.n * c,
                            y: s.y.iter().zip(&k.y).map(|(a, b)| a + b * c).collect(),
                        };
                        let k1 = self.rhs(li, x, &s, u, gravity, &mut guess);
                        let k2 = self.rhs(li, x + h / 2.0, &add(&s, &k1, h / 2.0), u, gravity, &mut guess);
                        let k3 = self.rhs(li, x + h / 2.0, &add(&s, &k2, h / 2.0), u, gravity, &mut guess);
                        let k4 = self.rhs(li, x + h, &add(&s, &k3, h), u, gravity, &mut guess);
                        let mut sum = add(&k1, &k2, 2.0);
                        sum = add(&sum, &k3, 2.0);
                        sum = add(&sum, &k4, 1.0);
                        s = add(&s, &sum, h / 6.0);
                    }
                }
            }
        }
        s
    }

    /// Solves the statics: `actuation` as for the library (length change of a
    /// length-controlled actuator, tension of a force-controlled one), gravity
    /// and a tip force and moment (global).
    pub fn solve(&self, actuation: &[f64], gravity: &Vector3<f64>, f_tip: &Vector3<f64>, m_tip: &Vector3<f64>) -> Shot {
        let model = self.model;
        let lc: Vec<usize> =
            (0..model.actuators.len()).filter(|&k| model.actuators[k].control == Control::Length).collect();
        let nz = 3 + lc.len();
        let unpack = |z: &DVector<f64>| {
            let mut u = actuation.to_vec();
            for (l, &k) in lc.iter().enumerate() {
                u[k] = z[3 + l];
            }
            (Vector3::new(z[0], z[1], z[2]), u)
        };
        let resid = |z: &DVector<f64>| {
            let (m0, u) = unpack(z);
            let s = self.integrate(&m0, &u, gravity, f_tip);
            let mut r = DVector::zeros(nz);
            let dm = s.m - m_tip;
            for c in 0..3 {
                r[c] = dm[c];
            }
            // Length rows in N m per m of error (x 10 N: rod forces are a few N).
            for (l, &k) in lc.iter().enumerate() {
                r[3 + l] = (s.y[k] - actuation[k]) * 10.0;
            }
            (r, s)
        };
        let mut z = DVector::zeros(nz);
        let (mut r, mut s) = resid(&z);
        for _ in 0..40 {
            if r.norm() < 1e-13 {
                break;
            }
            let mut jm = DMatrix::zeros(nz, nz);
            for c in 0..nz {
                let e = 1e-6 * (1.0 + z[c].abs());
                let (mut zp, mut zm) = (z.clone(), z.clone());
                zp[c] += e;
                zm[c] -= e;
                let col = (resid(&zp).0 - resid(&zm).0) / (2.0 * e);
                jm.set_column(c, &col);
            }
            let dz = jm.lu().solve(&r).expect("shooting Jacobian nonsingular");
            let mut alpha = 1.0;
            loop {
                let zt = &z - &dz * alpha;
                let (rt, st) = resid(&zt);
                if rt.norm() < r.norm() || alpha < 1e-3 {
                    z = zt;
                    r = rt;
                    s = st;
                    break;
                }
                alpha *= 0.5;
            }
        }
        let (_, u) = unpack(&z);
        Shot { tip: s.p, tip_r: s.r, u, residual: r.norm() }
    }

    /// The strain at `x` of soft link `li` for a given body wrench and forces
    /// (for single-link references with no external load: `w = 0`).
    pub fn local_strain(&self, li: usize, x: f64, u: &[f64], w: &Vector6<f64>) -> Vector6<f64> {
        let mut guess = Vector6::new(0.0, 0.0, 0.0, 1.0, 0.0, 0.0);
        self.strain(li, x, u, w, &mut guess)
    }
}
