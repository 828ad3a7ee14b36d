//! The analytic tangent of the external loads, `dQ_e/dq` by the second-order
//! recursion of `kinematics::external_forces_tangent`, against the dual-number
//! reference `statics::tangent_stiffness_dual` (to 1e-10 relative: max abs error
//! over max abs entry) and against central finite differences of `Q_e`, on the
//! paper robot and on a model with all six strains, a rigid link, a rotated base
//! and point masses; both branches (series and closed form) of `T(Omega)`.

use gvs_core::kinematics::{external_forces, forward, ChainBuffer, PointLoad};
use gvs_core::statics::{tangent_stiffness, tangent_stiffness_dual, StaticsBuffer};
use gvs_core::{solve_statics, Model, SolveOptions, StaticsInput, Workspace};
use nalgebra::{DMatrix, Vector3};

use crate::common;
use crate::common::general_model;

fn paper() -> Model {
    Model::from_toml_str(common::PAPER).unwrap()
}

fn test_q(n: usize, s: f64) -> Vec<f64> {
    (0..n).map(|i| s * 0.8 * ((i as f64 * 1.7 + 0.3).sin()) * if i % 3 == 0 { 0.3 } else { 2.0 }).collect()
}

/// Largest rotation angle of a Magnus step (segment or a load point's partial step).
fn max_step_angle(model: &Model, q: &[f64]) -> f64 {
    let mut buf = ChainBuffer::new(model);
    forward(model, &mut buf, q);
    buf.omega.iter().map(|o| o.fixed_rows::<3>(0).norm()).fold(0.0, f64::max)
}

/// (analytic, dual) tangents `K + sum u dB/dq - dQ_e/dq` and the Q_e each left in the buffer.
fn both(
    model: &Model,
    q: &[f64],
    u: &[f64],
    gravity: &Vector3<f64>,
    loads: &[PointLoad],
) -> (DMatrix<f64>, DMatrix<f64>, Vec<f64>, Vec<f64>) {
    let n = model.n_dof;
    let mut buf = StaticsBuffer::new(model);
    let mut fast = DMatrix::zeros(n, n);
    let mut dual = DMatrix::zeros(n, n);
    tangent_stiffness(model, &mut buf, q, u, gravity, loads, &mut fast);
    let qe_fast = buf.qe.clone();
    tangent_stiffness_dual(model, &mut buf, q, u, gravity, loads, &mut dual);
    (fast, dual, qe_fast, buf.qe.clone())
}

/// Relative error (max abs error over max abs entry) of the analytic `dQ_e/dq`
/// against the dual one, with the actuator forces `u`; also checks `Q_e` and the
/// full tangent.
fn check(model: &Model, q: &[f64], u: &[f64], gravity: &Vector3<f64>, loads: &[PointLoad], label: &str) -> f64 {
    let n = model.n_dof;
    // dQ_e/dq alone: u = 0, minus K.
    let zero = vec![0.0; model.actuators.len()];
    let (fast, dual, qe_fast, qe_dual) = both(model, q, &zero, gravity, loads);
    let dqe_fast = &model.stiffness - &fast;
    let dqe_dual = &model.stiffness - &dual;
    let scale = dqe_dual.abs().max();
    assert!(scale > 0.0, "{label}: no external-load tangent");
    let err = (&dqe_fast - &dqe_dual).abs().max() / scale;
    println!("{label}: dQe/dq max |entry| {scale:.3e}, relative error vs dual {err:.2e}");
    assert!(err < 1e-10, "{label}: analytic dQe/dq differs from the dual one by {err:.3e} relative");
    let qe_scale = qe_dual.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    for i in 0..n {
        assert!((qe_fast[i] - qe_dual[i]).abs() <= 1e-13 * qe_scale, "{label}: Q_e[{i}]");
    }
    // The full tangent with actuator forces.
    let (fast, dual, _, _) = both(model, q, u, gravity, loads);
    let full = (&fast - &dual).abs().max() / dual.abs().max();
    assert!(full < 1e-12, "{label}: full tangent differs by {full:.3e} relative");
    err
}

/// Central finite differences of `Q_e` against the analytic tangent (a check of
/// the reference itself).
fn check_fd(model: &Model, q: &[f64], gravity: &Vector3<f64>, loads: &[PointLoad], label: &str) {
    let n = model.n_dof;
    let qe = |q: &[f64]| {
        let mut buf = ChainBuffer::new(model);
        forward(model, &mut buf, q);
        let mut out = vec![0.0; n];
        external_forces(model, &buf, q, gravity, loads, &mut out);
        out
    };
    let zero = vec![0.0; model.actuators.len()];
    let (fast, _, _, _) = both(model, q, &zero, gravity, loads);
    let dqe = &model.stiffness - &fast;
    let scale = dqe.abs().max();
    let eps = 1e-6;
    let mut worst = 0.0f64;
    for c in 0..n {
        let (mut qp, mut qm) = (q.to_vec(), q.to_vec());
        qp[c] += eps;
        qm[c] -= eps;
        let (a, b) = (qe(&qp), qe(&qm));
        for r in 0..n {
            worst = worst.max(((a[r] - b[r]) / (2.0 * eps) - dqe[(r, c)]).abs() / scale);
        }
    }
    println!("{label}: finite differences, worst relative error {worst:.2e}");
    assert!(worst < 1e-6, "{label}: FD relative error {worst:.3e}");
}

#[test]
fn paper_robot_bent_loaded_matches_dual() {
    let model = paper();
    // A bent, out-of-plane configuration (S3) solved under gravity, a 2 N tip
    // force with a moment, and a middle load; then the tangent at the solution.
    let loads = [
        PointLoad::at(&model, model.length, Vector3::new(0.5, -1.2, 1.6), Vector3::new(0.02, -0.01, 0.03)).unwrap(),
        PointLoad::at(&model, 0.12, Vector3::new(-0.3, 0.8, 0.4), Vector3::new(-0.015, 0.025, 0.01)).unwrap(),
    ];
    let act = model.actuation_from_rod_lengths(&[0.145, 0.17, 0.14, 0.315, 0.325, 0.31]).unwrap();
    let mut ws = Workspace::new(&model);
    let input = StaticsInput { actuation: &act, loads: &loads, gravity: model.gravity };
    solve_statics(&model, &mut ws, &input, false, &SolveOptions::default()).unwrap();
    let q = ws.q().to_vec();
    let u = ws.u().to_vec();
    let tip = gvs_core::kinematics::frame_at(
        &model,
        &{
            let mut b = ChainBuffer::new(&model);
            forward(&model, &mut b, &q);
            b
        },
        &q,
        &model.locate(model.length).unwrap(),
    );
    println!("paper robot: tip at {:?} m, max step angle {:.3} rad", tip.p.as_slice(), max_step_angle(&model, &q));
    assert!(tip.p.x < 0.33 && tip.p.yz().norm() > 0.05, "configuration not bent: tip {:?}", tip.p);
    check(&model, &q, &u, &model.gravity, &loads, "paper robot (solved S3, loaded)");
    // Gravity alone, loads alone, and a load on the rigid connector.
    check(&model, &q, &u, &model.gravity, &[], "paper robot, gravity only");
    check(&model, &q, &u, &Vector3::zeros(), &loads, "paper robot, loads only");
    let on_connector =
        [PointLoad::at(&model, 0.17, Vector3::new(0.2, 0.3, -0.4), Vector3::new(0.01, 0.0, -0.02)).unwrap()];
    check(&model, &q, &u, &model.gravity, &on_connector, "paper robot, load on the connector");
    check_fd(&model, &q, &model.gravity, &loads, "paper robot");
}

#[test]
fn general_model_matches_dual_on_both_tangent_branches() {
    let model = general_model();
    let n = model.n_dof;
    let loads = [
        PointLoad::at(&model, 0.3, Vector3::new(0.3, -0.5, 0.2), Vector3::new(0.01, 0.02, -0.03)).unwrap(),
        PointLoad::at(&model, 0.215, Vector3::new(-0.4, 0.1, 0.6), Vector3::new(-0.02, 0.01, 0.015)).unwrap(),
        PointLoad::at(&model, model.length, Vector3::new(0.0, 0.7, -0.2), Vector3::new(0.0, -0.01, 0.02)).unwrap(),
        PointLoad::at(&model, 0.0, Vector3::new(0.1, 0.2, 0.3), Vector3::new(0.01, 0.01, 0.01)).unwrap(),
    ];
    let u = [-0.7, 1.5];
    // Small steps (series branch of T), then large ones (closed form, theta > 0.5).
    for (s, label) in [(1.0, "general model"), (6.0, "general model, large rotations")] {
        let q = test_q(n, s);
        let theta = max_step_angle(&model, &q);
        println!("{label}: max step angle {theta:.3} rad");
        if s > 1.0 {
            assert!(theta > 0.5, "closed-form branch not reached: {theta}");
        }
        check(&model, &q, &u, &model.gravity, &loads, label);
        check_fd(&model, &q, &model.gravity, &loads, label);
    }
    // The straight arm (zero rotation everywhere) and pure moments.
    let q = vec![0.0; n];
    check(&model, &q, &u, &model.gravity, &loads, "general model, straight");
    let moments: Vec<PointLoad> =
        loads.iter().map(|l| PointLoad { point: l.point, force: Vector3::zeros(), moment: l.moment }).collect();
    check(&model, &test_q(n, 1.0), &u, &Vector3::zeros(), &moments, "general model, moments only");
}

/// A robot file with the sixth-order Magnus step.
fn sixth_order(text: &str) -> Model {
    let text = text.replacen("[discretization]\n", "[discretization]\nmagnus_order = 6\n", 1);
    let model = Model::from_toml_str(&text).unwrap();
    assert_eq!(model.magnus_order(), gvs_core::model::MagnusOrder::Sixth);
    model
}

#[test]
fn sixth_order_step_tangent_matches_dual_and_differences() {
    // The general model (all six strains, both tangent branches, every load kind).
    let model = sixth_order(common::GENERAL_TOML);
    let n = model.n_dof;
    // Three lumped masses per soft interval (the Gauss points), the rigid link's and the tip's.
    let soft_intervals: usize = model.links.iter().filter_map(model_intervals).sum();
    assert_eq!(model.mass_points.len(), 3 * soft_intervals + 2);
    let loads = [
        PointLoad::at(&model, 0.3, Vector3::new(0.3, -0.5, 0.2), Vector3::new(0.01, 0.02, -0.03)).unwrap(),
        PointLoad::at(&model, 0.215, Vector3::new(-0.4, 0.1, 0.6), Vector3::new(-0.02, 0.01, 0.015)).unwrap(),
        PointLoad::at(&model, model.length, Vector3::new(0.0, 0.7, -0.2), Vector3::new(0.0, -0.01, 0.02)).unwrap(),
    ];
    let u = [-0.7, 1.5];
    for (s, label) in [(1.0, "sixth order, general model"), (6.0, "sixth order, general model, large rotations")] {
        let q = test_q(n, s);
        check(&model, &q, &u, &model.gravity, &loads, label);
        check_fd(&model, &q, &model.gravity, &loads, label);
    }
    check(&model, &vec![0.0; n], &u, &model.gravity, &loads, "sixth order, general model, straight");
    // The paper robot, solved bent (S3) under loads.
    let model = sixth_order(common::PAPER);
    let loads =
        [PointLoad::at(&model, model.length, Vector3::new(0.5, -1.2, 1.6), Vector3::new(0.02, -0.01, 0.03)).unwrap()];
    let act = model.actuation_from_rod_lengths(&[0.145, 0.17, 0.14, 0.315, 0.325, 0.31]).unwrap();
    let mut ws = Workspace::new(&model);
    let input = StaticsInput { actuation: &act, loads: &loads, gravity: model.gravity };
    solve_statics(&model, &mut ws, &input, false, &SolveOptions::default()).unwrap();
    let (q, u) = (ws.q().to_vec(), ws.u().to_vec());
    check(&model, &q, &u, &model.gravity, &loads, "sixth order, paper robot (solved S3, loaded)");
    check_fd(&model, &q, &model.gravity, &loads, "sixth order, paper robot");
}

fn model_intervals(l: &gvs_core::model::Link) -> Option<usize> {
    match &l.kind {
        gvs_core::model::LinkKind::Soft(s) => Some(s.intervals),
        gvs_core::model::LinkKind::Rigid(_) => None,
    }
}

/// Largest `|A - A^T|` entry over the largest `|A|` entry.
fn asymmetry(a: &DMatrix<f64>) -> f64 {
    (a - a.transpose()).abs().max() / a.abs().max()
}

#[test]
fn dead_forces_give_a_symmetric_tangent_made_from_its_lower_half() {
    // With gravity and forces only, the tangent is the Hessian of the total
    // potential and the analytic one is made from its lower half (mirrored):
    // the dual reference, made whole, must be symmetric too, and both must
    // agree. Moments make it unsymmetric, and the whole tangent is made.
    let forces_only = |loads: &[PointLoad]| -> Vec<PointLoad> {
        loads.iter().map(|l| PointLoad { point: l.point, force: l.force, moment: Vector3::zeros() }).collect()
    };
    let general = general_model();
    let general_loads = [
        PointLoad::at(&general, 0.3, Vector3::new(0.3, -0.5, 0.2), Vector3::new(0.01, 0.02, -0.03)).unwrap(),
        PointLoad::at(&general, 0.215, Vector3::new(-0.4, 0.1, 0.6), Vector3::new(-0.02, 0.01, 0.015)).unwrap(),
        PointLoad::at(&general, general.length, Vector3::new(0.0, 0.7, -0.2), Vector3::new(0.0, -0.01, 0.02)).unwrap(),
    ];
    let sixth = sixth_order(common::GENERAL_TOML);
    for (model, name) in [(&general, "general model"), (&sixth, "sixth order, general model")] {
        let n = model.n_dof;
        let u = [-0.7, 1.5];
        let loads = forces_only(&general_loads);
        for s in [1.0, 6.0] {
            let q = test_q(n, s);
            let label = format!("{name}, forces only, scale {s}");
            let (fast, dual, _, _) = both(model, &q, &u, &model.gravity, &loads);
            let (a_fast, a_dual) = (asymmetry(&fast), asymmetry(&dual));
            println!("{label}: asymmetry analytic {a_fast:.1e}, dual {a_dual:.2e}");
            assert_eq!(a_fast, 0.0, "{label}: the mirrored tangent is not exactly symmetric");
            assert!(a_dual < 1e-12, "{label}: the dual tangent is not symmetric ({a_dual:.3e})");
            check(model, &q, &u, &model.gravity, &loads, &label);
            check_fd(model, &q, &model.gravity, &loads, &label);
        }
        // With the moments back, the tangent is unsymmetric well beyond rounding.
        let q = test_q(n, 1.0);
        let (fast, _, _, _) = both(model, &q, &u, &model.gravity, &general_loads);
        let a = asymmetry(&fast);
        println!("{name}, with moments: asymmetry {a:.2e}");
        assert!(a > 1e-6, "{name}: moments should make the tangent unsymmetric, asymmetry {a:.3e}");
    }
}
