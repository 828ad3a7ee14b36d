//! Newton's quadratic convergence on cold solves, with a Newton loop written
//! here (full steps, nalgebra LU) on `solver::evaluate_system`'s exact residual
//! and Jacobian, independent of the library solver's step control. A wrong
//! tangent (a missing or scaled block) turns the convergence linear: the ratio
//! `r_{k+1} / r_k^2` then grows without bound as `r_k` falls, and the iteration
//! count rises; the tests assert both on the exact tangent, and show on a
//! deliberately wrong tangent that the same assertions fail.

use crate::common::*;
use gvs_core::kinematics::PointLoad;
use gvs_core::solver::evaluate_system;
use gvs_core::{Model, StaticsInput, Workspace};
use nalgebra::{DMatrix, DVector, Vector3};

/// Which tangent the test Newton loop uses.
#[derive(Clone, Copy, PartialEq)]
enum Tangent {
    Exact,
    /// The exact Jacobian with the nonlinear part of the top-left block
    /// (`G - dQ_e/dq`) scaled by `1 + delta`.
    Perturbed(f64),
}

/// Residual norm with the length rows scaled by `max K_ii / max |B|` (N / m
/// against N: both rows in force units), relative to `max |K_ii|` x 1 m.
fn norm(model: &Model, ws: &Workspace, row_scale: f64) -> f64 {
    let n = model.n_dof;
    let s: f64 = ws.residual.iter().enumerate().map(|(i, r)| if i < n { r * r } else { (r * row_scale).powi(2) }).sum();
    s.sqrt()
}

/// Full Newton steps from the straight arm; returns the residual norms.
fn newton(model: &Model, input: &StaticsInput<'_>, tangent: Tangent, max_it: usize) -> Vec<f64> {
    let n = model.n_dof;
    let mut ws = Workspace::new(model);
    ws.z.iter_mut().for_each(|v| *v = 0.0);
    let kmax = (0..n).map(|i| model.stiffness[(i, i)]).fold(0.0, f64::max);
    let b = gvs_core::statics::actuation_matrix(model, &vec![0.0; n]);
    let bmax = b.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    let row_scale = if bmax > 0.0 { kmax / bmax } else { 1.0 };
    let mut res = Vec::new();
    for _ in 0..max_it {
        evaluate_system(model, &mut ws, input, true).unwrap();
        let r = norm(model, &ws, row_scale);
        res.push(r);
        if r < 1e-13 * kmax || !r.is_finite() {
            break;
        }
        let mut jac: DMatrix<f64> = ws.jac.clone();
        if let Tangent::Perturbed(delta) = tangent {
            for j in 0..n {
                for i in 0..n {
                    jac[(i, j)] += delta * (jac[(i, j)] - model.stiffness[(i, j)]);
                }
            }
        }
        let rhs = DVector::from_column_slice(&ws.residual);
        let dz = jac.lu().solve(&rhs).expect("nonsingular Jacobian");
        for (z, d) in ws.z.iter_mut().zip(dz.iter()) {
            *z -= d;
        }
    }
    res
}

/// Largest `r_{k+1} / r_k^2` over the steps whose result is above the rounding
/// level (`r_{k+1} > 10 floor`, `floor` = 1e-13 max K_ii: a residual evaluation
/// rounds at about 1e-14 max K_ii).
fn max_quadratic_ratio(res: &[f64], floor: f64) -> f64 {
    res.windows(2).filter(|w| w[1] > 10.0 * floor).map(|w| w[1] / (w[0] * w[0])).fold(0.0, f64::max)
}

/// Relative error put into the nonlinear part of the tangent to show the
/// assertions can see a wrong tangent.
const DELTA: f64 = 1e-3;

/// Residuals as `[1.234e-5, ...]`.
fn fmt(r: &[f64]) -> String {
    let v: Vec<String> = r.iter().map(|x| format!("{x:.3e}")).collect();
    format!("[{}]", v.join(", "))
}

/// Bound on `r_k+1 / r_k^2` for S7, 1/(N m): about 10 times the measured
/// 0.012-0.017.
const S7_BOUND: f64 = 0.2;

fn s7() -> (Model, Vec<f64>) {
    let model = Model::from_toml_str(PAPER).unwrap();
    let act = model.actuation_from_rod_lengths(&CONFIGURATIONS[6].1).unwrap();
    (model, act)
}

#[test]
fn cold_newton_is_quadratic_on_the_paper_robot_s7_with_a_tip_force() {
    let (model, act) = s7();
    let kmax = (0..model.n_dof).map(|i| model.stiffness[(i, i)]).fold(0.0, f64::max);
    let floor = 1e-13 * kmax;
    for (label, force) in
        [("S7, 1 N lateral tip force", Vector3::new(0.0, 0.0, 1.0)), ("S7, 1 N oblique", Vector3::new(0.5, 0.6, -0.62))]
    {
        let loads = [PointLoad::at(&model, model.length, force, Vector3::zeros()).unwrap()];
        let input = StaticsInput { actuation: &act, loads: &loads, gravity: model.gravity };
        let res = newton(&model, &input, Tangent::Exact, 30);
        let ratio = max_quadratic_ratio(&res, floor);
        println!("{label}: residuals {}, max r_k+1/r_k^2 = {ratio:.3e} (1/(N m))", fmt(&res));
        assert!(*res.last().unwrap() < floor, "{label}: no convergence: {}", fmt(&res));
        assert!(res.len() - 1 <= 6, "{label}: {} Newton steps: {}", res.len() - 1, fmt(&res));
        assert!(ratio < S7_BOUND, "{label}: convergence not quadratic, r_k+1/r_k^2 up to {ratio:.3e}: {}", fmt(&res));
        // A 0.1 % error in the nonlinear part of the tangent (here G - dQ_e/dq)
        // makes the same loop linear: the ratio and the step count both fail.
        let bad = newton(&model, &input, Tangent::Perturbed(DELTA), 30);
        let bad_ratio = max_quadratic_ratio(&bad, floor);
        println!("{label}, 0.1 % tangent error: residuals {}, max ratio {bad_ratio:.3e}", fmt(&bad));
        assert!(bad_ratio > S7_BOUND || bad.len() - 1 > 6, "{label}: the test cannot see a wrong tangent");
    }
}

#[test]
fn cold_newton_is_quadratic_with_force_controlled_and_helical_tendons() {
    // tendon_3: force-controlled tendons, torsion and shear active (nonzero
    // geometric stiffness), gravity and a tip load; general: a rod, a helix,
    // a rigid link, a rotated base.
    let tendon3 = Model::from_toml_str(include_str!("../../robots/tendon_3.toml")).unwrap();
    let general = general_model();
    // Bounds on r_k+1 / r_k^2: about 10 times the measured value (0.15 and 1.8).
    let cases: [(&str, &Model, Vec<f64>, f64, f64); 2] =
        [("tendon_3", &tendon3, vec![3.0, 0.5, 1.0], 0.2, 1.5), ("general", &general, vec![0.002, 1.5], 0.38, 20.0)];
    for (label, model, act, x_load, bound) in cases {
        let kmax = (0..model.n_dof).map(|i| model.stiffness[(i, i)]).fold(0.0, f64::max);
        let floor = 1e-13 * kmax;
        let loads = [PointLoad::at(model, x_load, Vector3::new(0.1, 0.3, -0.2), Vector3::new(0.0, 0.01, 0.0)).unwrap()];
        let input = StaticsInput { actuation: &act, loads: &loads, gravity: model.gravity };
        let res = newton(model, &input, Tangent::Exact, 30);
        let ratio = max_quadratic_ratio(&res, floor);
        println!("{label}: residuals {}, max r_k+1/r_k^2 = {ratio:.3e}", fmt(&res));
        assert!(*res.last().unwrap() < floor, "{label}: no convergence: {}", fmt(&res));
        assert!(res.len() - 1 <= 6, "{label}: {} Newton steps", res.len() - 1);
        assert!(ratio < bound, "{label}: not quadratic: {}", fmt(&res));
        let bad = newton(model, &input, Tangent::Perturbed(DELTA), 30);
        let bad_ratio = max_quadratic_ratio(&bad, floor);
        println!("{label}, 0.1 % tangent error: residuals {}, max ratio {bad_ratio:.3e}", fmt(&bad));
        assert!(bad_ratio > bound || bad.len() - 1 > 6, "{label}: the test cannot see a wrong tangent");
    }
}

#[test]
fn library_solver_converges_within_a_generous_bound() {
    // Only a loose bound on solve_statics' own count (its step control is not
    // this test's subject): a quadratic Newton needs far fewer than 20.
    let (model, act) = s7();
    let loads = [PointLoad::at(&model, model.length, Vector3::new(0.0, 0.0, 1.0), Vector3::zeros()).unwrap()];
    let mut ws = Workspace::new(&model);
    let input = StaticsInput { actuation: &act, loads: &loads, gravity: model.gravity };
    let rep = gvs_core::solve_statics(&model, &mut ws, &input, false, &gvs_core::SolveOptions::default()).unwrap();
    assert!(rep.iterations <= 20, "{} iterations", rep.iterations);
    // The library's solution solves the same system as the test Newton loop.
    evaluate_system(&model, &mut ws, &input, false).unwrap();
    let kmax = (0..model.n_dof).map(|i| model.stiffness[(i, i)]).fold(0.0, f64::max);
    let eq = ws.residual[..model.n_dof].iter().fold(0.0f64, |a, v| a.max(v.abs()));
    assert!(eq < 1e-9 * kmax, "equilibrium residual {eq:.3e}");
}
