//! Forward statics returns only stable equilibria connected to their start
//! (issue: rich bases with torsion/shear active have unstable and unreachable
//! branches that a direct full-load Newton solve can land on).
//!
//! Reference: a 20-step ramp of actuation, loads and gravity from the straight
//! arm, each step a plain Newton solve (no section-turn bound, no
//! continuation) warm-started from the previous step.

use crate::common::{tip_frame, CONFIGURATIONS, PAPER};
use gvs_core::kinematics::PointLoad;
use gvs_core::{solve_statics, Error, Model, SolveOptions, SolveReport, StaticsInput, Workspace};
use nalgebra::Vector3;

/// The paper robot with its strain basis replaced (all six strains at `order`,
/// or torsion added to the paper basis) and `intervals` per soft link.
pub fn paper_with_basis(strain: &str, intervals: usize) -> Model {
    let text = PAPER
        .replace("strain = { bend_y = 3, bend_z = 3, elongation = 0 }", &format!("strain = {{ {strain} }}"))
        .replace("intervals = 8 ", &format!("intervals = {intervals} "));
    assert!(text.contains(strain));
    Model::from_toml_str(&text).unwrap()
}

pub fn all_six(order: usize) -> String {
    format!("torsion = {o}, bend_y = {o}, bend_z = {o}, elongation = {o}, shear_y = {o}, shear_z = {o}", o = order)
}

fn plain() -> SolveOptions {
    SolveOptions { max_section_turn: f64::INFINITY, continuation: false, accept_unstable: true, ..Default::default() }
}

/// Tip position by the 20-step ramp reference, and whether its end is stable
/// (None when a ramp step does not converge: the ramp passed a limit point).
fn ramp_tip(model: &Model, act: &[f64], loads: &[PointLoad], steps: usize) -> Option<(Vector3<f64>, bool)> {
    let mut ws = Workspace::new(model);
    let opts = plain();
    for k in 1..=steps {
        let l = k as f64 / steps as f64;
        let a: Vec<f64> = act.iter().map(|v| v * l).collect();
        let ld: Vec<PointLoad> =
            loads.iter().map(|p| PointLoad { force: p.force * l, moment: p.moment * l, ..*p }).collect();
        let input = StaticsInput { actuation: &a, loads: &ld, gravity: model.gravity * l };
        let r = solve_statics(model, &mut ws, &input, k > 1, &opts).ok()?;
        if k == steps {
            return Some((tip_frame(model, ws.q()).p, r.stable));
        }
    }
    None
}

/// Tip and report of the default solve (cold or warm).
fn solve(
    model: &Model,
    ws: &mut Workspace,
    act: &[f64],
    loads: &[PointLoad],
    warm: bool,
) -> Result<(Vector3<f64>, SolveReport), Error> {
    let input = StaticsInput { actuation: act, loads, gravity: model.gravity };
    let r = solve_statics(model, ws, &input, warm, &SolveOptions::default())?;
    Ok((tip_frame(model, ws.q()).p, r))
}

fn tip_load(model: &Model, f: Vector3<f64>) -> Vec<PointLoad> {
    vec![PointLoad::at(model, model.length, f, Vector3::zeros()).unwrap()]
}

/// The invariant on one case: a returned solution is stable, made of steps
/// within the turn bound, and equals the ramp's end when that end is stable;
/// when the ramp ends on an unstable equilibrium, the solve refuses or ends on
/// a stable branch past the bifurcation, never on the ramp's unstable state.
/// Returns (agreed, refused or switched, ramp failed).
fn check_case(model: &Model, act: &[f64], loads: &[PointLoad], label: &str) -> (usize, usize, usize) {
    let reference = ramp_tip(model, act, loads, 20);
    let mut ws = Workspace::new(model);
    let got = solve(model, &mut ws, act, loads, false);
    match (&got, reference) {
        (Ok((tip, r)), Some((want, true))) => {
            assert!(r.stable && r.min_projected_eigenvalue > 0.0, "{label}: {r:?}");
            assert!(r.max_step_turn <= 0.5 + 1e-12, "{label}: turn {}", r.max_step_turn);
            let err = (tip - want).norm();
            assert!(err < 1e-7, "{label}: tip {err:.3e} m from the ramp");
            (1, 0, 0)
        }
        (Ok((_, r)), Some((_, false))) => {
            // The plain ramp ended on an unstable (symmetric) branch; the solver
            // followed verified stable points (each step within the turn bound)
            // onto a stable branch past the bifurcation: stable, never the ramp's state.
            assert!(r.stable && r.min_projected_eigenvalue > 0.0, "{label}: {r:?}");
            assert!(r.continuation_steps >= 1, "{label}: {r:?}");
            (0, 1, 0)
        }
        (Err(Error::NotConverged(f)), Some((_, false))) => {
            assert!(f.reason.contains("no stable equilibrium"), "{label}: {}", f.reason);
            (0, 1, 0)
        }
        (Ok((_, r)), None) => {
            // The plain ramp passed a limit point; the answer must still be stable.
            assert!(r.stable && r.min_projected_eigenvalue > 0.0, "{label}: {r:?}");
            (0, 0, 1)
        }
        (Err(_), None) => (0, 0, 1),
        (got, reference) => panic!("{label}: solve {:?} but ramp {:?}", got.as_ref().map(|g| g.1), reference),
    }
}

#[test]
fn paper_basis_solves_are_stable_within_the_turn_bound_and_match_the_ramp() {
    let model = Model::from_toml_str(PAPER).unwrap();
    let mut agreed = 0;
    for (name, rods) in CONFIGURATIONS {
        for f in
            [Vector3::zeros(), Vector3::new(0.0, 0.0, 2.0), Vector3::new(0.0, 2.0, 0.0), Vector3::new(0.0, 0.0, 3.0)]
        {
            let act = model.actuation_from_rod_lengths(&rods).unwrap();
            let (a, refused, _) = check_case(&model, &act, &tip_load(&model, f), &format!("paper {name} {f:?}"));
            assert_eq!(refused, 0, "the paper basis has no unstable branch here");
            agreed += a;
        }
    }
    assert_eq!(agreed, 28);
}

#[test]
fn all_six_strains_never_return_an_unstable_equilibrium() {
    let model = paper_with_basis(&all_six(3), 8);
    let (mut agreed, mut refused) = (0, 0);
    for (name, rods) in [CONFIGURATIONS[0], CONFIGURATIONS[2], CONFIGURATIONS[5], CONFIGURATIONS[6]] {
        for f in [Vector3::new(0.0, 0.0, 2.0), Vector3::new(0.0, 2.0, 0.0)] {
            let act = model.actuation_from_rod_lengths(&rods).unwrap();
            let loads = tip_load(&model, f);
            let (a, r, _) = check_case(&model, &act, &loads, &format!("all six {name} {f:?}"));
            agreed += a;
            refused += r;
            if r == 1 {
                // The equilibrium a plain Newton solve lands on there is genuinely
                // unstable: negative projected stiffness.
                let mut ws = Workspace::new(&model);
                let input = StaticsInput { actuation: &act, loads: &loads, gravity: model.gravity };
                let rep = solve_statics(&model, &mut ws, &input, false, &plain()).unwrap();
                assert!(!rep.stable && rep.min_projected_eigenvalue < 0.0, "{name}: {rep:?}");
            }
        }
    }
    // Both outcomes occur on this basis: the test exercises both branches.
    assert!(agreed >= 3 && refused >= 1, "agreed {agreed}, refused {refused}");
}

#[test]
fn torsion_only_variant_agrees_with_the_ramp() {
    let model = paper_with_basis("torsion = 2, bend_y = 3, bend_z = 3, elongation = 0", 8);
    for (name, rods) in [CONFIGURATIONS[0], CONFIGURATIONS[2], CONFIGURATIONS[4]] {
        for f in [Vector3::zeros(), Vector3::new(0.0, 2.0, 0.0), Vector3::new(0.0, 0.0, 2.0)] {
            let act = model.actuation_from_rod_lengths(&rods).unwrap();
            check_case(&model, &act, &tip_load(&model, f), &format!("torsion {name} {f:?}"));
        }
    }
}

/// Seeded random rod configurations inside the paper's range and random tip
/// and mid-body forces up to 3 N in any direction, on a rich basis (the full
/// campaign is `cargo run --release -p gvs-core --example stable_branch`).
#[test]
fn seeded_random_cases_keep_the_invariant() {
    let model = paper_with_basis(&all_six(3), 8);
    let mut seed = 2026u64;
    let mut rnd = move || {
        seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut totals = (0, 0, 0);
    for case in 0..12 {
        let rods: Vec<f64> = (0..6).map(|k| if k < 3 { 0.14 + 0.04 * rnd() } else { 0.26 + 0.09 * rnd() }).collect();
        let act = model.actuation_from_rod_lengths(&rods).unwrap();
        let mut loads = Vec::new();
        for x in [model.length, 0.5 * model.length] {
            let d = Vector3::new(rnd() - 0.5, rnd() - 0.5, rnd() - 0.5).normalize();
            loads.push(PointLoad::at(&model, x, d * (3.0 * rnd()), Vector3::zeros()).unwrap());
        }
        let (a, r, f) = check_case(&model, &act, &loads, &format!("random case {case}"));
        totals = (totals.0 + a, totals.1 + r, totals.2 + f);
    }
    assert!(totals.0 >= 4, "agreed/refused/ramp failed: {totals:?}");
}

#[test]
fn a_warm_start_continues_from_its_own_state() {
    // From S7 unloaded to S1 with 2 N lateral: the turn bound forces a
    // continuation, which must start at S7 (not at the straight arm) and end
    // where a plain ramp from S7's inputs ends.
    let model = Model::from_toml_str(PAPER).unwrap();
    let a7 = model.actuation_from_rod_lengths(&CONFIGURATIONS[6].1).unwrap();
    let a1 = model.actuation_from_rod_lengths(&CONFIGURATIONS[0].1).unwrap();
    let loads = tip_load(&model, Vector3::new(0.0, 2.0, 0.0));
    let mut ws = Workspace::new(&model);
    solve(&model, &mut ws, &a7, &[], false).unwrap();
    let (tip, r) = solve(&model, &mut ws, &a1, &loads, true).unwrap();
    assert!(r.continuation_steps >= 1 && r.stable, "{r:?}");
    // Reference: ramp inputs from (S7, no load) to (S1, load) with plain warm Newton steps.
    let mut wr = Workspace::new(&model);
    solve(&model, &mut wr, &a7, &[], false).unwrap();
    for k in 1..=20 {
        let l = k as f64 / 20.0;
        let a: Vec<f64> = a7.iter().zip(&a1).map(|(x, y)| (1.0 - l) * x + l * y).collect();
        let ld: Vec<PointLoad> = loads.iter().map(|p| PointLoad { force: p.force * l, ..*p }).collect();
        let input = StaticsInput { actuation: &a, loads: &ld, gravity: model.gravity };
        solve_statics(&model, &mut wr, &input, true, &plain()).unwrap();
    }
    let want = tip_frame(&model, wr.q()).p;
    assert!((tip - want).norm() < 1e-7, "{:.3e}", (tip - want).norm());
}

#[test]
fn invalid_turn_bound_is_a_typed_error() {
    let model = Model::from_toml_str(PAPER).unwrap();
    let act = vec![0.0; 6];
    let input = StaticsInput { actuation: &act, loads: &[], gravity: model.gravity };
    let opts = SolveOptions { max_section_turn: -1.0, ..Default::default() };
    let err = solve_statics(&model, &mut Workspace::new(&model), &input, false, &opts).unwrap_err();
    assert!(matches!(err, Error::InvalidArgument { ref argument, .. } if argument == "max_section_turn"), "{err}");
}

#[test]
fn a_stalling_newton_attempt_hands_over_to_the_continuation() {
    // On the converged basis (all six strains, order 7, 8 sixth-order
    // intervals) a configuration close to a soft mode (smallest projected
    // eigenvalue 1e-4 of 5.2): a 0.5 N tip force from there sends the direct
    // Newton attempt, and corrector steps of half the load, crawling with
    // damped steps at a residual of 7e-4 until the iteration limit (258
    // iterations, 0.5 s, before the stall rule). Given up after a few such
    // steps, the continuation reaches the same stable state in a tenth of them.
    use gvs_core::robot_file::{with_basis, BasisChoice};
    let model = Model::from_toml_str(&with_basis(PAPER, &BasisChoice::bundled_converged()).unwrap()).unwrap();
    let act = [
        -0.00945215325071419,
        -0.0009208531449445279,
        -0.0018361059042552308,
        -0.03193388945788589,
        0.0012530809568011003,
        -0.02834897769088912,
    ];
    let force = Vector3::new(0.0847948191674259, 0.04459746465665959, -0.49073506578250714);
    let opts = SolveOptions::default();
    let mut ws = Workspace::new(&model);
    let base = StaticsInput { actuation: &act, loads: &[], gravity: model.gravity };
    let base_report = solve_statics(&model, &mut ws, &base, false, &opts).unwrap();
    let z_base = ws.z.clone();
    let u_base = ws.u().to_vec();
    let loads = [PointLoad::at(&model, model.length, force, Vector3::zeros()).unwrap()];
    let input = StaticsInput { actuation: &act, loads: &loads, gravity: model.gravity };
    let report = solve_statics(&model, &mut ws, &input, true, &opts).unwrap();
    println!(
        "base: smallest projected eigenvalue {:.3e} of {:.3e}; probe: {} iterations, {} continuation steps, {:.1} ms",
        base_report.min_projected_eigenvalue,
        base_report.max_projected_eigenvalue,
        report.iterations,
        report.continuation_steps,
        report.elapsed_s * 1e3
    );
    assert!(report.stable && report.continuation_steps > 0);
    assert!(report.iterations <= 60, "{} iterations: the stalled attempts ran on", report.iterations);
    // Reference: the load ramped from the base state in 16 plain Newton steps.
    let mut reference = Workspace::new(&model);
    reference.set_state_with_input(&model, &z_base[..model.n_dof], &u_base, &base);
    for k in 1..=16 {
        let f = force * (k as f64 / 16.0);
        let ld = [PointLoad::at(&model, model.length, f, Vector3::zeros()).unwrap()];
        let step = StaticsInput { actuation: &act, loads: &ld, gravity: model.gravity };
        solve_statics(&model, &mut reference, &step, true, &plain()).unwrap();
    }
    let dq = ws.q().iter().zip(reference.q()).fold(0.0f64, |a, (x, y)| a.max((x - y).abs()));
    let q_max = reference.q().iter().fold(0.0f64, |a, v| a.max(v.abs()));
    let dtip = (tip_frame(&model, ws.q()).p - tip_frame(&model, reference.q()).p).norm();
    println!("against the 16-step ramp: max |dq| {dq:.2e} (of {q_max:.2e}), tip {dtip:.2e} m");
    assert!(dq <= 1e-8 * q_max && dtip < 1e-9, "not the ramp's equilibrium: |dq| {dq:.3e}, tip {dtip:.3e} m");
}
