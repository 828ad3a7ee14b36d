//! Every derivative against central finite differences: the kinematic
//! Jacobian J(X), the actuation matrix B = (dy/dq)^T for straight and helical
//! routing, and the full residual Jacobian of the forward problem.

use crate::common::*;
use gvs_core::kinematics::PointLoad;
use gvs_core::lengths::{add_gradient, length_change};
use gvs_core::lie::vee;
use gvs_core::solver::evaluate_system;
use gvs_core::{StaticsInput, Workspace};
use nalgebra::Vector3;

fn test_q(n: usize) -> Vec<f64> {
    (0..n).map(|i| 0.8 * ((i as f64 * 1.7 + 0.3).sin()) * if i % 3 == 0 { 0.3 } else { 2.0 }).collect()
}

#[test]
fn kinematic_jacobian_matches_finite_differences() {
    // Both Magnus steps: the fourth-order one and the sixth-order one (three
    // Gauss points per step, its dOmega/dxi in closed form).
    let sixth = GENERAL_TOML.replacen("[discretization]\n", "[discretization]\nmagnus_order = 6\n", 1);
    let sixth = gvs_core::Model::from_toml_str(&sixth).unwrap();
    assert_eq!(sixth.magnus_order(), gvs_core::model::MagnusOrder::Sixth);
    for model in [general_model(), sixth] {
        kinematic_jacobian_of(&model);
    }
}

fn kinematic_jacobian_of(model: &gvs_core::Model) {
    let q = test_q(model.n_dof);
    let eps = 1e-6;
    for x in [0.0, 0.013, 0.1, 0.2, 0.215, 0.23, 0.31, model.length] {
        let sol_j = {
            let mut buf = gvs_core::kinematics::ChainBuffer::new(model);
            gvs_core::kinematics::forward(model, &mut buf, &q);
            gvs_core::kinematics::jacobian_at(model, &buf, &q, &model.locate(x).unwrap())
        };
        let (g, j) = sol_j;
        let g0 = frame_at_x(model, &q, x);
        assert!((g.matrix() - g0.matrix()).abs().max() < 1e-14);
        let mut max_err: f64 = 0.0;
        let scale = j.abs().max().max(1e-3);
        for c in 0..model.n_dof {
            let (mut qp, mut qm) = (q.clone(), q.clone());
            qp[c] += eps;
            qm[c] -= eps;
            let dg = (frame_at_x(model, &qp, x).matrix() - frame_at_x(model, &qm, x).matrix()) / (2.0 * eps);
            let fd = vee(&(g0.inverse().matrix() * dg));
            max_err = max_err.max((fd - j.column(c)).abs().max());
        }
        assert!(max_err < 1e-6 * scale, "x = {x}: max error {max_err:.3e} (scale {scale:.3e})");
    }
}

#[test]
fn actuation_matrix_is_the_length_gradient() {
    let model = general_model();
    let q = test_q(model.n_dof);
    let eps = 1e-6;
    let paths: Vec<_> = model.actuators.iter().map(|a| &a.path).chain(model.sensors.iter().map(|s| &s.path)).collect();
    for path in paths {
        let mut b = vec![0.0; model.n_dof];
        add_gradient(&model, path, &q, 1.0, &mut b);
        let scale = b.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        assert!(scale > 1e-4);
        for c in 0..model.n_dof {
            let (mut qp, mut qm) = (q.clone(), q.clone());
            qp[c] += eps;
            qm[c] -= eps;
            let fd = (length_change(&model, path, &qp) - length_change(&model, path, &qm)) / (2.0 * eps);
            assert!((fd - b[c]).abs() < 1e-6 * scale, "column {c}: fd {fd} vs B {}", b[c]);
        }
    }
}

#[test]
fn residual_jacobian_matches_finite_differences() {
    let model = general_model();
    let n = model.n_dof;
    let load = PointLoad::at(&model, 0.3, Vector3::new(0.3, -0.5, 0.2), Vector3::new(0.01, 0.02, -0.03)).unwrap();
    let loads = [load];
    let actuation = [0.002, 1.5];
    let input = StaticsInput { actuation: &actuation, loads: &loads, gravity: model.gravity };
    let mut ws = Workspace::new(&model);
    let q = test_q(n);
    let m = ws.z.len();
    ws.z[..n].copy_from_slice(&q);
    ws.z[n] = -0.7; // rod force, N
    evaluate_system(&model, &mut ws, &input, true).unwrap();
    let jac = ws.jac.clone();
    let z0 = ws.z.clone();
    let eps = 1e-6;
    let scale = jac.abs().max();
    let mut worst: f64 = 0.0;
    for c in 0..m {
        ws.z.copy_from_slice(&z0);
        ws.z[c] += eps;
        evaluate_system(&model, &mut ws, &input, false).unwrap();
        let rp = ws.residual.clone();
        ws.z.copy_from_slice(&z0);
        ws.z[c] -= eps;
        evaluate_system(&model, &mut ws, &input, false).unwrap();
        for r in 0..m {
            let fd = (rp[r] - ws.residual[r]) / (2.0 * eps);
            let err = (fd - jac[(r, c)]).abs();
            worst = worst.max(err / scale);
            assert!(err < 1e-6 * scale, "entry ({r}, {c}): fd {fd:.9e} vs exact {:.9e}", jac[(r, c)]);
        }
    }
    println!("residual Jacobian: worst error {worst:.2e} relative to max |J| = {scale:.3e}");
}
