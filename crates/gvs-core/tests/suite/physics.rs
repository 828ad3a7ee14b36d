//! Physics against independent references: beam theory, the elastica,
//! constant-curvature tendon bending, global equilibrium.

use crate::common::*;
use gvs_core::kinematics::PointLoad;
use nalgebra::Vector3;

#[test]
fn small_tip_load_matches_timoshenko_beam() {
    // The exact curvature (linear) and shear (constant) lie in the basis: the
    // error is the Magnus kinematics' (fourth order in the intervals; measured
    // 2.7e-6 with 4 intervals, 3.5e-11 with 16) plus geometric nonlinearity
    // (slope 1e-5: 1e-10).
    let (l, ei, ga, ea) = (0.5, 2.0, 50.0, 1e4);
    for (intervals, tol) in [(4, 1e-5), (16, 1e-9)] {
        let model = cantilever(l, ei, ga, ea, "bend_z = 3, shear_y = 3, elongation = 2", intervals);
        let f = 1e-4;
        let load = PointLoad::at(&model, l, Vector3::new(0.0, f, 0.0), Vector3::zeros()).unwrap();
        let (_, tip) = solve_tip(&model, &[], &[load], Vector3::zeros());
        let expect = f * l.powi(3) / (3.0 * ei) + f * l / ga;
        let rel = (tip[1] - expect).abs() / expect;
        println!(
            "Timoshenko, {intervals} intervals: tip deflection {:.9e} m vs {:.9e} m, relative error {rel:.2e}",
            tip[1], expect
        );
        assert!(rel < tol, "{intervals} intervals: relative error {rel}");
    }
}

/// The elastica of a cantilever with a transverse dead load at the tip
/// (inextensible, unshearable): with theta0 the tip angle and alpha = F L^2/EI,
/// sqrt(2 alpha) = int_0^theta0 dth / sqrt(sin th0 - sin th) and
/// y_tip / L = (1/sqrt(2 alpha)) int_0^theta0 sin th dth / sqrt(sin th0 - sin th).
/// Integrals by Gauss-Legendre after th = th0 (1 - v^2), which removes the
/// endpoint singularity.
fn elastica_reference(alpha: f64) -> (f64, f64) {
    let (v, w) = gvs_core::quadrature::gauss_legendre_unit(200);
    let integrals = |t0: f64| {
        let (mut i0, mut i1) = (0.0, 0.0);
        for (vi, wi) in v.iter().zip(&w) {
            let th = t0 * (1.0 - vi * vi);
            let jac = 2.0 * t0 * vi;
            let den = (t0.sin() - th.sin()).sqrt();
            i0 += wi * jac / den;
            i1 += wi * jac * th.sin() / den;
        }
        (i0, i1)
    };
    let target = (2.0 * alpha).sqrt();
    let (mut lo, mut hi) = (1e-9, std::f64::consts::FRAC_PI_2 - 1e-12);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if integrals(mid).0 < target {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let t0 = 0.5 * (lo + hi);
    let (_, i1) = integrals(t0);
    let x_ratio = (2.0 * t0.sin() / alpha).sqrt();
    (i1 / target, x_ratio)
}

#[test]
fn large_deflection_matches_the_elastica() {
    let (l, ei) = (1.0, 1.0);
    let model = cantilever(l, ei, 1.0, 1.0, "bend_z = 9", 16);
    println!("alpha   y/L (GVS)   y/L (elastica)   rel.err   x/L (GVS)   x/L (elastica)");
    for (alpha, quoted) in [(1.0, 0.3017), (2.0, 0.4935), (5.0, 0.7132), (10.0, 0.8106)] {
        let f = alpha * ei / (l * l);
        let load = PointLoad::at(&model, l, Vector3::new(0.0, f, 0.0), Vector3::zeros()).unwrap();
        let (_, tip) = solve_tip(&model, &[], &[load], Vector3::zeros());
        let (y_ref, x_ref) = elastica_reference(alpha);
        assert!((y_ref - quoted).abs() < 6e-4, "reference {y_ref} vs quoted {quoted}");
        let rel = (tip[1] / l - y_ref).abs() / y_ref;
        let relx = (tip[0] / l - x_ref).abs() / x_ref;
        println!(
            "{alpha:5.1}   {:.6}    {:.6}         {rel:.2e}  {:.6}    {:.6}",
            tip[1] / l,
            y_ref,
            tip[0] / l,
            x_ref
        );
        // Measured 0.9-1.3e-5 (y) and below 1e-5 (x).
        assert!(rel < 3e-5 && relx < 3e-5, "alpha {alpha}: y error {rel:.2e}, x error {relx:.2e}");
    }
}

#[test]
fn one_tendon_gives_constant_curvature_towards_it() {
    // tau r / EI curvature, uniform; EA strain -tau / EA; both exact for polynomial bases.
    let text = r#"
[discretization]
intervals = 4
[[links]]
name = "rod"
type = "soft"
length = 0.25
strain = { bend_y = 2, bend_z = 2, elongation = 2, torsion = 1 }
stiffness = { GJ = 0.02, EIy = 0.03, EIz = 0.03, EA = 40.0, GAy = 10.0, GAz = 10.0 }
[[actuators]]
name = "t"
control = "force"
radius = 0.01
angle_deg = 0.0
end = 0.25
"#;
    let model = gvs_core::Model::from_toml_str(text).unwrap();
    let tau = 2.0;
    let (ws, tip) = solve_tip(&model, &[tau], &[], Vector3::zeros());
    let q = ws.q();
    let s = model.soft(0).unwrap();
    let expect_k = tau * 0.01 / 0.03;
    for x in [0.0, 0.3, 0.77, 1.0] {
        let b = gvs_core::basis::BasisPoint::at(x);
        let xi = s.basis.strain(&b, q);
        assert!((xi[2] - expect_k).abs() < 1e-9 * expect_k, "curvature {} vs {expect_k}", xi[2]);
        assert!(xi[1].abs() < 1e-12 && xi[0].abs() < 1e-12);
        assert!((xi[3] - (1.0 - tau / 40.0)).abs() < 1e-9);
    }
    // Tendon on local +y: the tip moves towards +y; a pushing rod (u < 0) bends away.
    assert!(tip[1] > 0.0);
    let (_, tip_push) = solve_tip(&model, &[-tau], &[], Vector3::zeros());
    assert!(tip_push[1] < 0.0);
    // A circular arc: angle k L, stretch v_x = 1 - tau/EA, tip = v_x (sin(k L), 1 - cos(k L)) / k.
    let (kl, vx) = (expect_k * 0.25, 1.0 - tau / 40.0);
    let exact = Vector3::new(kl.sin(), 1.0 - kl.cos(), 0.0) * (vx / expect_k);
    assert!((tip - exact).norm() < 1e-9, "tip {tip:?} vs arc {exact:?}");
}

const THREE_TENDONS: &str = r#"
name = "three"
gravity = [0.0, -9.81, 0.0]
[[links]]
name = "m"
type = "soft"
length = 0.2
strain = { bend_y = 3, bend_z = 3, elongation = 1, torsion = 1 }
section = { outer_radius = 0.012, inner_radius = 0.004, youngs_modulus = 1.5e6, density = 1100.0 }
[[actuators]]
name = "t1"
control = "CONTROL"
radius = 0.009
angle_deg = 0.0
end = 0.2
[[actuators]]
name = "t2"
control = "CONTROL"
radius = 0.009
angle_deg = 120.0
end = 0.2
[[actuators]]
name = "t3"
control = "CONTROL"
radius = 0.009
angle_deg = 240.0
end = 0.12
"#;

#[test]
fn length_control_reproduces_the_tensions_of_force_control() {
    let force_model = gvs_core::Model::from_toml_str(&THREE_TENDONS.replace("CONTROL", "force")).unwrap();
    let length_model = gvs_core::Model::from_toml_str(&THREE_TENDONS.replace("CONTROL", "length")).unwrap();
    let tensions = [1.5, 0.4, 2.2];
    let load = [PointLoad::at(&force_model, 0.2, Vector3::new(0.1, 0.0, 0.3), Vector3::zeros()).unwrap()];
    let (ws_f, tip_f) = solve_tip(&force_model, &tensions, &load, force_model.gravity);
    let mut lengths = vec![0.0; 3];
    gvs_core::solver::actuator_lengths(&force_model, ws_f.q(), &mut lengths);
    let (ws_l, tip_l) = solve_tip(&length_model, &lengths, &load, length_model.gravity);
    for k in 0..3 {
        assert!((ws_l.u()[k] - tensions[k]).abs() < 1e-8, "tendon {k}: {} vs {}", ws_l.u()[k], tensions[k]);
    }
    assert!((tip_f - tip_l).norm() < 1e-10);
    println!("lengths {lengths:?} -> tensions {:?}", ws_l.u());
}

#[test]
fn base_wrench_balances_the_external_loads() {
    // Global equilibrium: the backbone's internal wrench at the base plus the actuator
    // forces there equals every external load transported to the base. The weak form
    // meets it pointwise only as the basis grows (with the interval count growing with
    // the order, docs/method.md section 7); the error must fall with the order.
    let mut errors = Vec::new();
    for order in [2usize, 4, 6] {
        // All tendons end at the tip here: a termination inside the link makes the strain
        // jump there, and a polynomial basis then converges slowly at the base.
        let text = THREE_TENDONS
            .replace("CONTROL", "force")
            .replace("end = 0.12", "end = 0.2")
            .replace("strain = { bend_y = 3, bend_z = 3, elongation = 1, torsion = 1 }",
                     &format!("strain = {{ bend_y = {order}, bend_z = {order}, elongation = {order}, torsion = {order}, shear_y = {order}, shear_z = {order} }}\nintervals = {}", 4 * order));
        let model = gvs_core::Model::from_toml_str(&text).unwrap();
        // Load at the tip: a load inside the link would make the shear and axial strain jump.
        let load = [PointLoad::at(&model, 0.2, Vector3::new(0.2, 0.1, -0.3), Vector3::new(0.0, 0.01, 0.0)).unwrap()];
        let (ws, _) = solve_tip(&model, &[1.0, 0.5, 0.8], &load, model.gravity);
        let q = ws.q();
        let s = model.soft(0).unwrap();
        let b0 = gvs_core::basis::BasisPoint::at(0.0);
        let xi = s.basis.strain(&b0, q) - gvs_core::basis::reference_strain::<f64>();
        let sig = model.section_stiffness_at(0, 0.0);
        let mut internal = nalgebra::Vector6::from_fn(|i, _| sig[i] * xi[i]);
        for (k, a) in model.actuators.iter().enumerate() {
            let (d, dp) = a.routing.offset(0.0);
            let tt = nalgebra::Vector3::new(xi[3] + 1.0, xi[4], xi[5])
                + nalgebra::Vector3::new(xi[0], xi[1], xi[2]).cross(&d)
                + dp;
            let t = tt / tt.norm();
            let m = d.cross(&t);
            internal += nalgebra::Vector6::new(m[0], m[1], m[2], t[0], t[1], t[2]) * ws.u()[k];
        }
        let external = ws.statics.base_wrench;
        let err = (internal - external).norm() / external.norm();
        errors.push(err);
    }
    println!("base wrench relative mismatch by order 2, 4, 6 (intervals 8, 16, 24): {errors:?}");
    assert!(errors[1] < errors[0] / 10.0 && errors[2] < errors[1], "{errors:?}");
    // Measured 2.3e-2, 5.3e-4, 1.1e-4.
    assert!(errors[1] < 1e-3 && errors[2] < 2e-4, "{errors:?}");
}

#[test]
fn tip_converges_with_order_and_intervals() {
    // A cantilever with all strains active under gravity and a lateral tip force.
    let tip_for = |order: usize, intervals: usize| {
        let text = format!(
            r#"
gravity = [0.0, 0.0, -9.81]
[[links]]
name = "m"
type = "soft"
length = 0.3
intervals = {intervals}
strain = {{ torsion = {order}, bend_y = {order}, bend_z = {order}, elongation = {order}, shear_y = {order}, shear_z = {order} }}
section = {{ outer_radius = 0.02, inner_radius = 0.01, youngs_modulus = 1e6, density = 1000.0 }}
"#
        );
        let model = gvs_core::Model::from_toml_str(&text).unwrap();
        let load = [PointLoad::at(&model, 0.3, Vector3::new(0.0, 1.0, 0.0), Vector3::zeros()).unwrap()];
        solve_tip(&model, &[], &load, model.gravity).1
    };
    let reference = tip_for(10, 24);
    println!("order intervals  |tip - reference| (m)");
    let mut errs = Vec::new();
    for (order, intervals) in [(1, 2), (2, 4), (3, 6), (4, 8), (6, 12)] {
        let e = (tip_for(order, intervals) - reference).norm();
        println!("{order:5} {intervals:9}  {e:.3e}");
        errs.push(e);
    }
    assert!(errs.windows(2).all(|w| w[1] < w[0]), "{errs:?}");
    // Measured 1.7e-4, 5.8e-6, 1.4e-6, 4.5e-7, 1.1e-7 m.
    assert!(errs[4] < 3e-7 && errs[1] < 1e-5, "{errs:?}");
}

#[test]
fn load_continuation_reaches_the_direct_solution() {
    // With a 3-iteration budget per attempt the direct Newton solve of a large
    // elastica load (alpha = 10) fails; continuation from the unloaded arm must
    // reach the unrestricted solution.
    let model = cantilever(1.0, 1.0, 1.0, 1.0, "bend_z = 9", 16);
    let load = [PointLoad::at(&model, 1.0, Vector3::new(0.0, 10.0, 0.0), Vector3::zeros()).unwrap()];
    let input = gvs_core::StaticsInput { actuation: &[], loads: &load, gravity: Vector3::zeros() };
    let mut ws = gvs_core::Workspace::new(&model);
    let direct = gvs_core::solve_statics(&model, &mut ws, &input, false, &gvs_core::SolveOptions::default()).unwrap();
    let reference = ws.q().to_vec();
    let tight = gvs_core::SolveOptions { max_iterations: 3, continuation: false, ..Default::default() };
    assert!(gvs_core::solve_statics(&model, &mut ws, &input, false, &tight).is_err());
    let stepped = gvs_core::SolveOptions { max_iterations: 3, ..Default::default() };
    let report = gvs_core::solve_statics(&model, &mut ws, &input, false, &stepped).unwrap();
    println!(
        "direct: {} iterations; continuation: {} steps, {} iterations",
        direct.iterations, report.continuation_steps, report.iterations
    );
    assert!(report.continuation_steps >= 2);
    let d = ws.q().iter().zip(&reference).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    assert!(d < 1e-8, "continuation and direct solutions differ by {d}");
}
