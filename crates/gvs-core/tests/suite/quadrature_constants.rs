//! Every quadrature and integrator constant against an independent
//! computation:
//!
//! - `quadrature::gauss_legendre_unit` and the Magnus Gauss points
//!   `model::GAUSS2` (`1/2 -+ sqrt(3)/6`) against a Golub-Welsch eigenvalue
//!   computation done here (`common::gauss`), and against exact integrals of
//!   monomials up to the rule's degree `2n - 1` (and not beyond);
//! - where the library places its quadrature points (Magnus steps, mass
//!   points, length paths) against those nodes;
//! - the Magnus step (M2)-(M3) and its private commutator constant
//!   `sqrt(3)/12` against a Magnus step coded here with its own constants and
//!   nalgebra's matrix exponential, to rounding, on a single step, on many
//!   steps and on a partial step;
//! - its order against a classical RK4 integration of `g' = g hat(xi)` with
//!   its own constants (1/2, 1/6, 1/3), not the library's.
//!
//! A typo in a node constant (0.288675 -> 0.288657) keeps the Magnus step
//! fourth order up to a small second-order term, so a convergence test alone
//! misses it; the direct comparisons here see it at 1e-5 against 1e-14.

use crate::common;
use crate::common::golub_welsch;
use gvs_core::model::{LinkKind, GAUSS2};
use gvs_core::quadrature::gauss_legendre_unit;
use gvs_core::Model;
use nalgebra::{Matrix4, Vector6};

#[test]
fn gauss_legendre_rule_matches_golub_welsch() {
    for n in 1..=24 {
        let (x, w) = gauss_legendre_unit(n);
        let (xr, wr) = golub_welsch(n);
        for i in 0..n {
            assert!((x[i] - xr[i]).abs() < 4e-15, "n {n} node {i}: {} vs {}", x[i], xr[i]);
            assert!((w[i] - wr[i]).abs() < 4e-15, "n {n} weight {i}: {} vs {}", w[i], wr[i]);
        }
        // Exact for degree 2n - 1, not for degree 2n (so it really is the n-point rule).
        let quad = |deg: i32| x.iter().zip(&w).map(|(x, w)| w * x.powi(deg)).sum::<f64>();
        for deg in 0..(2 * n as i32) {
            let exact = 1.0 / (deg as f64 + 1.0);
            assert!((quad(deg) - exact).abs() < 2e-15, "n {n}: x^{deg} integrates to {}", quad(deg));
        }
        let deg = 2 * n as i32;
        // Error of the n-point rule on x^(2n) over [0, 1]: (n!)^4 / ((2n+1) ((2n)!)^3) (2n)! / 1.
        let fact = |k: usize| (1..=k).fold(1.0f64, |a, i| a * i as f64);
        let err = fact(n).powi(4) / ((2 * n + 1) as f64 * fact(2 * n).powi(2));
        let got = 1.0 / (deg as f64 + 1.0) - quad(deg);
        assert!((got - err).abs() < 1e-12 + 1e-9 * err, "n {n}: x^{deg} error {got:.6e} vs theory {err:.6e}");
    }
}

#[test]
fn magnus_gauss_points_are_the_two_point_rule() {
    let (xr, _) = golub_welsch(2);
    let exact = [0.5 - 3f64.sqrt() / 6.0, 0.5 + 3f64.sqrt() / 6.0];
    for i in 0..2 {
        assert!((GAUSS2[i] - xr[i]).abs() < 1e-15, "GAUSS2[{i}] = {} vs Golub-Welsch {}", GAUSS2[i], xr[i]);
        assert!((GAUSS2[i] - exact[i]).abs() <= 1.2e-16, "GAUSS2[{i}] = {:.17} vs {:.17}", GAUSS2[i], exact[i]);
    }
}

/// A single soft link with all six strains of order 2, `intervals` Magnus
/// intervals, `length_points` length-quadrature points, distributed mass.
fn link(intervals: usize, length_points: usize) -> Model {
    Model::from_toml_str(&format!(
        r#"
[discretization]
intervals = {intervals}
length_points = {length_points}
[[links]]
name = "l"
type = "soft"
length = 0.7
strain = {{ torsion = 2, bend_y = 2, bend_z = 2, elongation = 2, shear_y = 2, shear_z = 2 }}
stiffness = {{ GJ = 1.0, EIy = 1.0, EIz = 1.0, EA = 10.0, GAy = 10.0, GAz = 10.0 }}
mass_per_length = 0.3
[[sensors]]
name = "s"
link = "l"
start = 0.05
end = 0.61
radius = 0.01
angle_deg = 10.0
"#
    ))
    .unwrap()
}

/// Coordinates of [`link`]: 3 per component (P0, P1, P2).
fn coords() -> Vec<f64> {
    let c =
        [[1.5, -2.0, 1.2], [3.0, 2.5, -1.8], [-2.0, 1.0, 2.2], [0.1, -0.08, 0.05], [0.2, 0.1, -0.15], [-0.1, 0.2, 0.1]];
    c.iter().flatten().copied().collect()
}

/// The strain of [`link`] at arc length `x`, with the shifted Legendre
/// polynomials written out (P0 = 1, P1 = t, P2 = (3 t^2 - 1)/2, t = 2x/L - 1).
fn strain(x: f64) -> Vector6<f64> {
    let q = coords();
    let t = 2.0 * x / 0.7 - 1.0;
    let p = [1.0, t, 0.5 * (3.0 * t * t - 1.0)];
    let mut xi = Vector6::new(0.0, 0.0, 0.0, 1.0, 0.0, 0.0);
    for c in 0..6 {
        for k in 0..3 {
            xi[c] += q[3 * c + k] * p[k];
        }
    }
    xi
}

fn hat(xi: &Vector6<f64>) -> Matrix4<f64> {
    Matrix4::new(0.0, -xi[2], xi[1], xi[3], xi[2], 0.0, -xi[0], xi[4], -xi[1], xi[0], 0.0, xi[5], 0.0, 0.0, 0.0, 0.0)
}

/// Magnus step (M2)-(M3) over [a, a + h] with our own constants: nodes
/// `1/2 -+ 1/(2 sqrt 3)`, commutator `sqrt(3) h^2 / 12 [xi1, xi2]`, and
/// nalgebra's Pade matrix exponential.
fn own_magnus(a: f64, h: f64) -> Matrix4<f64> {
    let d = 0.5 / 3f64.sqrt();
    let (x1, x2) = (strain(a + (0.5 - d) * h), strain(a + (0.5 + d) * h));
    let (h1, h2) = (hat(&x1), hat(&x2));
    let om = (h1 + h2) * (0.5 * h) + (h1 * h2 - h2 * h1) * (3f64.sqrt() * h * h / 12.0);
    om.exp()
}

/// `g' = g hat(xi)` by classical RK4, `n` steps, own constants.
fn rk4(l: f64, n: usize) -> Matrix4<f64> {
    let h = l / n as f64;
    let mut g = Matrix4::identity();
    for i in 0..n {
        let x = i as f64 * h;
        let k1 = g * hat(&strain(x));
        let k2 = (g + k1 * (h / 2.0)) * hat(&strain(x + h / 2.0));
        let k3 = (g + k2 * (h / 2.0)) * hat(&strain(x + h / 2.0));
        let k4 = (g + k3 * h) * hat(&strain(x + h));
        g += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
    }
    g
}

#[test]
fn library_magnus_equals_an_independently_coded_magnus_step() {
    let q = coords();
    for intervals in [1usize, 3, 8] {
        let model = link(intervals, 3);
        let h = 0.7 / intervals as f64;
        let mut g = Matrix4::identity();
        for j in 0..intervals {
            g *= own_magnus(j as f64 * h, h);
        }
        let tip = common::tip_frame(&model, &q).matrix();
        let err = (tip - g).abs().max();
        println!("{intervals} intervals: |library - own Magnus| = {err:.2e}");
        assert!(err < 1e-14, "{intervals} intervals: library Magnus differs from the own step by {err:.3e}");
        // A partial step to a point inside an interval.
        let x = (intervals as f64 - 0.37) * h;
        let mut g = Matrix4::identity();
        for j in 0..intervals - 1 {
            g *= own_magnus(j as f64 * h, h);
        }
        g *= own_magnus((intervals - 1) as f64 * h, x - (intervals - 1) as f64 * h);
        let err = (common::frame_at_x(&model, &q, x).matrix() - g).abs().max();
        assert!(err < 1e-14, "partial step: {err:.3e}");
    }
}

#[test]
fn magnus_is_fourth_order_against_an_own_rk4() {
    let q = coords();
    let reference = rk4(0.7, 20_000);
    let mut errs = Vec::new();
    for n in [2usize, 4, 8, 16, 32] {
        let model = link(n, 3);
        errs.push((common::tip_frame(&model, &q).matrix() - reference).abs().max());
    }
    println!("Magnus tip errors vs own RK4, 2..32 intervals: {errs:?}");
    for w in errs.windows(2).skip(1) {
        let order = (w[0] / w[1]).log2();
        assert!((3.85..4.15).contains(&order), "observed order {order:.3} (errors {errs:?})");
    }
    // The RK4 reference itself is converged far below the errors measured.
    assert!((rk4(0.7, 10_000) - reference).abs().max() < 1e-3 * errs[4]);
}

#[test]
fn quadrature_points_sit_on_the_gauss_nodes() {
    let model = link(5, 4);
    let LinkKind::Soft(s) = &model.links[0].kind else { panic!() };
    let h = 0.7 / s.intervals as f64;
    let (x2, _) = golub_welsch(2);
    // Mass points: two per interval at the Gauss nodes, each half the interval's mass.
    assert_eq!(model.mass_points.len(), 2 * s.intervals);
    for (k, mp) in model.mass_points.iter().enumerate() {
        let expect = (k / 2) as f64 * h + x2[k % 2] * h;
        assert!((mp.point.x - expect).abs() < 1e-15, "mass point {k} at {} vs {expect}", mp.point.x);
        assert!((mp.mass - 0.3 * h / 2.0).abs() < 1e-16);
    }
    assert!((model.total_mass() - 0.3 * 0.7).abs() < 1e-15);
    // Length path of the sensor: 4 Gauss points on each interval piece of [0.05, 0.61].
    let (x4, w4) = golub_welsch(4);
    let pts = &model.sensors[0].path.points;
    let mut k = 0;
    for j in 0..s.intervals {
        let (a, b) = ((j as f64 * h).max(0.05), ((j + 1) as f64 * h).min(0.61));
        if b <= a {
            continue;
        }
        for i in 0..4 {
            let p = &pts[k];
            let x = a + x4[i] * (b - a);
            assert!((p.basis.p[1] - (2.0 * x / 0.7 - 1.0)).abs() < 1e-14, "point {k}");
            assert!((p.weight - w4[i] * (b - a)).abs() < 1e-15, "weight {k}");
            k += 1;
        }
    }
    assert_eq!(k, pts.len());
    // Rest length: the sensor's arc length of the straight arm.
    assert!((model.sensors[0].rest_length - 0.56).abs() < 1e-14);
}
