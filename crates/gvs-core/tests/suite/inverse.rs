//! Rod commands for a tip position on the paper robot: the forward solve of
//! the returned commands reaches the target, and a 30-point path (the paper's
//! trajectory experiment, 300 gf at the tip) gives smooth commands.

use gvs_core::inverse::{command_for_position, InverseOptions};
use gvs_core::kinematics::PointLoad;
use gvs_core::{LoadSpec, Model, SolveOptions};
use nalgebra::Vector3;

#[test]
fn commands_reach_targets_on_the_paper_trajectory() {
    let model = Model::from_toml_str(include_str!("../../robots/rdsr_2module.toml")).unwrap();
    let weight = Vector3::new(0.3 * 9.81, 0.0, 0.0); // 300 gf hanging from the tip (gravity along +x)
    let loads = [PointLoad::at(&model, model.length, weight, Vector3::zeros()).unwrap()];
    let mut a = vec![0.0; 6];
    let opts = InverseOptions::default();
    let mut prev: Option<Vec<f64>> = None;
    let mut max_jump: f64 = 0.0;
    for i in 0..30 {
        let s = i as f64 / 29.0;
        let target = Vector3::new(0.19 + s * (0.32 - 0.19), 0.0, 0.11 + s * (-0.11 - 0.11));
        let sol = command_for_position(&model, model.length, target, &loads, model.gravity, &a, &opts).unwrap();
        assert!(sol.converged, "point {i}: error {:.3e} m after {} iterations", sol.error, sol.iterations);
        // Independent check: a fresh forward solve of the commands reaches the target.
        let f = model
            .solve(
                &sol.actuation,
                &[LoadSpec { at: model.length, force: weight, moment: Vector3::zeros() }],
                None,
                None,
                &SolveOptions::default(),
            )
            .unwrap();
        let tip = f.tip_position(&model).unwrap();
        assert!((tip - target).norm() < 1e-6, "point {i}: forward tip {tip:?} vs {target:?}");
        if let Some(p) = &prev {
            max_jump = max_jump.max(p.iter().zip(&sol.actuation).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max));
        }
        if i % 10 == 0 {
            println!(
                "point {i:2}: target ({:.3}, {:.3}) m, rods {:?} mm, {} iterations",
                target[0],
                target[2],
                sol.actuation.iter().map(|v| (v * 1e4).round() / 10.0).collect::<Vec<_>>(),
                sol.iterations
            );
        }
        prev = Some(sol.actuation.clone());
        a = sol.actuation;
    }
    // Smooth: no rod moves more between neighbours than the tip does (path step 8.8 mm).
    let step = (0.13f64.powi(2) + 0.22f64.powi(2)).sqrt() / 29.0;
    println!(
        "largest rod change between neighbouring points: {:.2} mm (tip step {:.2} mm)",
        max_jump * 1e3,
        step * 1e3
    );
    assert!(max_jump < step, "commands jump by {max_jump} m");
}
