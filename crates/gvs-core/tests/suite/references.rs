//! The statics against independent references, each with a tolerance near the
//! method's error:
//!
//! - pure torsion: twist `M L / (G J)` under a tip moment about the tangent
//!   (exact for any angle: the axis does not move);
//! - pure stretch: `delta = F L / (E A)` under an axial tip force, exact in the
//!   GVS strain model for any load (linear constitutive law on `v_x - 1`), small
//!   and 40 % stretch; the stretched lengths of an offset sensor;
//! - a horizontal cantilever under its own weight against beam theory
//!   `w = q L^4 / (8 E I)` (this sees where the lumped mass points sit: moved
//!   to the interval midpoints the tip is off by 2.6e-3 relative with 8
//!   intervals, see the test), and the base reaction against the analytic weight;
//! - a helical tendon under tension on a single soft link against the
//!   pointwise Cosserat strong form solved by `common::cosserat`;
//! - the paper robot (S1, S3, S7 hanging under gravity, docs/method.md section 7)
//!   with all six strains active (converged basis) against the shooting
//!   solution of the Cosserat rod equations on the same physical model.

use crate::common::cosserat::Cosserat;
use crate::common::*;
use gvs_core::kinematics::PointLoad;
use gvs_core::model::LinkKind;
use gvs_core::{Model, SolveOptions};
use nalgebra::{Matrix3, Rotation3, Vector3};

fn tight() -> SolveOptions {
    SolveOptions { tolerance: 1e-13, length_tolerance: 1e-14, ..SolveOptions::default() }
}

fn solve(model: &Model, act: &[f64], loads: &[PointLoad], gravity: Vector3<f64>) -> gvs_core::Workspace {
    let mut ws = gvs_core::Workspace::new(model);
    let input = gvs_core::StaticsInput { actuation: act, loads, gravity };
    gvs_core::solve_statics(model, &mut ws, &input, false, &tight()).expect("converges");
    ws
}

#[test]
fn pure_torsion_twists_by_ml_over_gj() {
    // All six strains active: torsion must stay decoupled on the straight axis.
    let (l, ei, ga, ea) = (0.3, 0.02, 40.0, 200.0);
    let model =
        cantilever(l, ei, ga, ea, "torsion = 2, bend_y = 2, bend_z = 2, elongation = 1, shear_y = 1, shear_z = 1", 4);
    let gj = ei / 1.3;
    for m in [1e-4, 0.05] {
        let load = PointLoad::at(&model, l, Vector3::zeros(), Vector3::new(m, 0.0, 0.0)).unwrap();
        let ws = solve(&model, &[], &[load], Vector3::zeros());
        let g = tip_frame(&model, ws.q());
        let angle = m * l / gj;
        let expect = Rotation3::from_axis_angle(&Vector3::x_axis(), angle).into_inner();
        let err = (g.r - expect).abs().max();
        println!(
            "torsion M = {m}: twist {angle:.6} rad, rotation error {err:.2e}, position error {:.2e}",
            (g.p - Vector3::new(l, 0.0, 0.0)).norm()
        );
        assert!(err < 1e-11, "M = {m}: rotation error {err:.3e}");
        assert!((g.p - Vector3::new(l, 0.0, 0.0)).norm() < 1e-12 * l);
    }
}

#[test]
fn pure_stretch_is_fl_over_ea_exactly() {
    let (l, ei, ga, ea) = (0.25, 0.02, 40.0, 80.0);
    let text = format!(
        r#"
[discretization]
intervals = 3
[[links]]
name = "beam"
type = "soft"
length = {l}
strain = {{ torsion = 1, bend_y = 2, bend_z = 2, elongation = 2, shear_y = 1, shear_z = 1 }}
stiffness = {{ GJ = 0.01, EIy = {ei}, EIz = {ei}, EA = {ea}, GAy = {ga}, GAz = {ga} }}
[[sensors]]
name = "s"
link = "beam"
start = 0.03
end = 0.2
radius = 0.01
angle_deg = 75.0
"#
    );
    let model = Model::from_toml_str(&text).unwrap();
    for f in [1e-3, 32.0] {
        // 32 N: 40 % stretch.
        let load = PointLoad::at(&model, l, Vector3::new(f, 0.0, 0.0), Vector3::zeros()).unwrap();
        let ws = solve(&model, &[], &[load], Vector3::zeros());
        let tip = tip_frame(&model, ws.q()).p;
        let delta = f * l / ea;
        let rel = (tip.x - l - delta).abs() / delta;
        println!("stretch F = {f} N: delta {:.9e} m vs F L / EA = {delta:.9e} m, relative error {rel:.2e}", tip.x - l);
        assert!(rel < 1e-10, "F = {f}: relative error {rel:.3e}");
        assert!(tip.yz().norm() < 1e-12 * l);
        let mut y = vec![0.0];
        gvs_core::solver::sensor_lengths(&model, ws.q(), &mut y);
        let expect = f / ea * 0.17;
        assert!((y[0] - expect).abs() < 1e-10 * expect, "sensor {} vs {expect}", y[0]);
    }
}

/// A horizontal cantilever under its own weight (small deflection).
fn gravity_beam(intervals: usize) -> Model {
    Model::from_toml_str(&format!(
        r#"
gravity = [0.0, -9.81, 0.0]
[discretization]
intervals = {intervals}
[[links]]
name = "beam"
type = "soft"
length = 0.4
strain = {{ bend_z = 3, bend_y = 1, elongation = 1 }}
stiffness = {{ GJ = 1.0, EIy = 2.0, EIz = 2.0, EA = 1e5, GAy = 1e4, GAz = 1e4 }}
mass_per_length = 2e-4
"#
    ))
    .unwrap()
}

#[test]
fn cantilever_under_its_own_weight_matches_beam_theory() {
    // q = rho A g, w_tip = q L^4 / (8 E I), tip slope q L^3 / (6 E I). The
    // exact curvature q (L - X)^2 / (2 E I) is quadratic, so the cubic basis
    // holds it and the only errors are geometric nonlinearity (slope 1e-5:
    // ~1e-11 relative), the Magnus kinematics (fourth order in the intervals)
    // and the lumped-mass quadrature (two mass points per interval at the
    // Gauss nodes: fourth order). Lumped at the interval midpoints instead
    // (measured by applying that change to model.rs), the quadrature is second
    // order only: with 8 intervals the tip deflection is off by 2.6e-3 and the
    // tip slope by 3.9e-3 relative, against tolerances of 1e-7 and 1e-9.
    let (l, ei, rho_a, g): (f64, f64, f64, f64) = (0.4, 2.0, 2e-4, 9.81);
    let q = rho_a * g;
    let w_ref = q * l.powi(4) / (8.0 * ei);
    let slope_ref = q * l.powi(3) / (6.0 * ei);
    // Measured: tip 4.4e-6, 1.9e-8, 6.3e-11 relative (4, 8, 16 intervals: the
    // Magnus kinematics' error), slope 1.8e-11 at every count.
    for (intervals, tol) in [(4usize, 1e-5), (8, 1e-7), (16, 1e-9)] {
        let model = gravity_beam(intervals);
        assert!((model.total_mass() - rho_a * l).abs() < 1e-15);
        let ws = solve(&model, &[], &[], model.gravity);
        let tip = tip_frame(&model, ws.q());
        let rel = (-tip.p.y - w_ref).abs() / w_ref;
        let slope = -tip.r[(1, 0)];
        let rel_slope = (slope - slope_ref).abs() / slope_ref;
        println!("{intervals} intervals: tip deflection {:.9e} m vs q L^4/(8EI) = {w_ref:.9e} m ({rel:.2e}), slope error {rel_slope:.2e}", -tip.p.y);
        assert!(rel < tol, "{intervals} intervals: tip deflection relative error {rel:.3e}");
        assert!(rel_slope < 1e-9, "{intervals} intervals: tip slope relative error {rel_slope:.3e}");
        // Base reaction: the whole weight, and its moment q L^2 / 2 about the base.
        let b = ws.statics.base_wrench;
        assert!((b[4] + q * l).abs() < 1e-12 * q * l, "base force {:?}", b);
        let m_base = q * l * l / 2.0;
        assert!((b[2] + m_base).abs() < 1e-9 * m_base, "base moment {} vs {m_base}", b[2]);
    }
}

/// One soft link (all six strains of `order`, `intervals` Magnus steps of
/// `magnus_order`) with a helical force-controlled tendon along the whole link.
fn helical_link(order: usize, intervals: usize, magnus_order: usize) -> Model {
    Model::from_toml_str(&format!(
        r#"
[discretization]
intervals = {intervals}
length_points = 4
magnus_order = {magnus_order}
[[links]]
name = "l"
type = "soft"
length = 0.2
strain = {{ torsion = {order}, bend_y = {order}, bend_z = {order}, elongation = {order}, shear_y = {order}, shear_z = {order} }}
stiffness = {{ GJ = 0.0128, EIy = 0.0192, EIz = 0.0192, EA = 49.0, GAy = 14.7, GAz = 14.7 }}
[[actuators]]
name = "helix"
control = "force"
radius = 0.01
angle_deg = 30.0
start = 0.0
end = 0.2
helix_turns_per_m = 3.0
"#
    ))
    .unwrap()
}

/// The pointwise Cosserat solution of [`helical_link`] under `tension` N, with
/// `steps` RK4 steps.
fn helical_reference(tension: f64, steps: usize) -> crate::common::cosserat::Shot {
    let zero = Vector3::zeros();
    Cosserat::new(&helical_link(0, 1, 4), steps).solve(&[tension], &zero, &zero, &zero)
}

#[test]
fn helical_tendon_matches_the_pointwise_cosserat_solution() {
    // One soft link, all six strains, a helical force-controlled tendon along
    // the whole link (no external load): the strong form is pointwise,
    // Sigma (xi - xi*) + u C t(xi) = 0, solved at every RK4 point by
    // common::cosserat; the library's Galerkin solution converges to it with
    // the order.
    let tension = 2.0;
    let shot = helical_reference(tension, 2000);
    let fine = helical_reference(tension, 1000);
    let ref_err = (shot.tip - fine.tip).norm();
    println!("helix reference tip {:?} m (step-halving change {ref_err:.2e} m)", shot.tip.as_slice());
    assert!(ref_err < 1e-12);
    // The tendon twists, bends and shortens the link: all nonzero.
    assert!(shot.tip.yz().norm() > 5e-3 && (shot.tip_r - Matrix3::identity()).abs().max() > 0.05);
    // The basis order is not the limit here (order 6 and 8 agree to 1e-11 m
    // at 40 intervals); the Magnus kinematics is, fourth order in the
    // intervals: measured 9.5e-8, 5.9e-9, 3.7e-10 m for 10, 20, 40 intervals.
    let mut errs = Vec::new();
    for intervals in [10usize, 20, 40] {
        let model = helical_link(6, intervals, 4);
        let ws = solve(&model, &[tension], &[], Vector3::zeros());
        let g = tip_frame(&model, ws.q());
        let (ep, er) = ((g.p - shot.tip).norm(), (g.r - shot.tip_r).abs().max());
        println!("order 6, {intervals} intervals: tip position error {ep:.3e} m, rotation error {er:.3e}");
        errs.push(ep.max(er * 0.2));
    }
    assert!(errs.windows(2).all(|w| w[1] < w[0] / 12.0), "not fourth order in the intervals: {errs:?}");
    assert!(errs[2] < 1e-9, "GVS off the Cosserat solution by {:.3e} m", errs[2]);
}

#[test]
fn sixth_order_step_converges_to_the_pointwise_cosserat_solution_at_sixth_order() {
    // The helical-tendon link of the test above with the sixth-order Magnus
    // step (three Gauss points per interval, the masses and the step's
    // tangent with it), against the same pointwise Cosserat solution.
    let tension = 2.0;
    let shot = helical_reference(tension, 2000);
    let mut errs = Vec::new();
    for intervals in [4usize, 8, 16] {
        let model = helical_link(8, intervals, 6);
        let ws = solve(&model, &[tension], &[], Vector3::zeros());
        let g = tip_frame(&model, ws.q());
        let (ep, er) = ((g.p - shot.tip).norm(), (g.r - shot.tip_r).abs().max());
        println!("order 8, {intervals} sixth-order intervals: tip position error {ep:.3e} m, rotation error {er:.3e}");
        errs.push(ep.max(er * 0.2));
    }
    let orders: Vec<f64> = errs.windows(2).map(|w| (w[0] / w[1]).log2()).collect();
    println!("observed orders {orders:?}");
    assert!(orders[0] > 5.5 && orders[0] < 7.0, "not sixth order in the intervals: {errs:?}");
    assert!(errs[2] < 1e-11, "GVS off the Cosserat solution by {:.3e} m", errs[2]);
}

/// The paper robot with all six strains of order `p` and `intervals` per module.
pub fn paper_all_strains(p: usize, intervals: usize, length_points: usize) -> Model {
    let strain = format!(
        "strain = {{ torsion = {p}, bend_y = {p}, bend_z = {p}, elongation = {p}, shear_y = {p}, shear_z = {p} }}"
    );
    let text = PAPER
        .replace("strain = { bend_y = 3, bend_z = 3, elongation = 0 }", &strain)
        .replace("intervals = 8 ", &format!("intervals = {intervals} "))
        .replace("length_points = 3 ", &format!("length_points = {length_points} "));
    assert!(text.contains(&format!("intervals = {intervals} ")));
    Model::from_toml_str(&text).unwrap()
}

#[test]
fn paper_robot_converged_basis_matches_the_shooting_solution() {
    // S1, S3, S7 hanging under gravity, no external load. Reference: the
    // Cosserat shooting solution (own RK4, 400 steps per module; halving the
    // steps changes it by < 1e-11 m) on the same physical model. Library: all
    // six strains of order 6 with 16 and 32 intervals per module. With this
    // many intervals the error is the Magnus kinematics' (fourth order); for
    // S1 measured 2.8e-8 m / 7.5e-7 N (16) and 1.2e-9 m / 3.3e-8 N (32), S3
    // 1.2e-7 m / 3.0e-6 N and 8.3e-9 m / 2.2e-7 N (the bound below), and
    // 7.8e-11 m / 2.2e-9 N with order 8 and 64 intervals. (Raising the order
    // at a fixed interval count makes it worse: the interval count must grow
    // with the order, docs/method.md section 7.)
    let physical = Model::from_toml_str(PAPER).unwrap();
    // The reference handles distributed mass and rigid-link masses only.
    let distributed: f64 = physical
        .links
        .iter()
        .map(|l| match &l.kind {
            LinkKind::Soft(s) => s.mass_per_length * l.length,
            LinkKind::Rigid(r) => r.mass,
        })
        .sum();
    assert!((physical.total_mass() - distributed).abs() < 1e-15);
    let models = [paper_all_strains(6, 16, 3), paper_all_strains(6, 32, 3)];
    let preset = Model::from_toml_str(
        &gvs_core::robot_file::with_basis(PAPER, &gvs_core::robot_file::BasisChoice::bundled_converged()).unwrap(),
    )
    .unwrap();
    for (name, rods) in [CONFIGURATIONS[0], CONFIGURATIONS[2], CONFIGURATIONS[6]] {
        let act = physical.actuation_from_rod_lengths(&rods).unwrap();
        let shot = Cosserat::new(&physical, 400).solve(&act, &physical.gravity, &Vector3::zeros(), &Vector3::zeros());
        let coarse = Cosserat::new(&physical, 200).solve(&act, &physical.gravity, &Vector3::zeros(), &Vector3::zeros());
        assert!(shot.residual < 1e-11, "{name}: shooting residual {:.3e}", shot.residual);
        let step_err = (shot.tip - coarse.tip).norm();
        println!(
            "{name}: shooting tip {:?} m, rods {:?} N (step halving {step_err:.1e} m)",
            shot.tip.as_slice(),
            shot.u
        );
        assert!(step_err < 1e-10, "{name}: shooting not converged in steps: {step_err:.3e}");
        let mut errs = Vec::new();
        for model in &models {
            let ws = solve(model, &act, &[], model.gravity);
            let tip = tip_frame(model, ws.q()).p;
            let e_tip = (tip - shot.tip).norm();
            let e_u = ws.u().iter().zip(&shot.u).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
            println!("  GVS all six strains, order 6: tip error {e_tip:.2e} m, rod force error {e_u:.2e} N");
            errs.push((e_tip, e_u));
        }
        assert!(errs[1].0 < errs[0].0 / 8.0 && errs[1].1 < errs[0].1 / 8.0, "{name}: no convergence: {errs:?}");
        assert!(errs[1].0 < 2e-8, "{name}: tip off the shooting solution by {:.3e} m", errs[1].0);
        assert!(errs[1].1 < 6e-7, "{name}: rod forces off the shooting solution by {:.3e} N", errs[1].1);
        // The "converged" preset (order 7, 8 sixth-order intervals per module),
        // with a quarter of the intervals, is as close as 32 fourth-order ones.
        let ws = solve(&preset, &act, &[], preset.gravity);
        let e_tip = (tip_frame(&preset, ws.q()).p - shot.tip).norm();
        let e_u = ws.u().iter().zip(&shot.u).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        println!("  the converged preset: tip error {e_tip:.2e} m, rod force error {e_u:.2e} N");
        assert!(e_tip < 1e-8 && e_u < 1e-7, "{name}: preset off the shooting solution: {e_tip:.3e} m, {e_u:.3e} N");
    }
}
