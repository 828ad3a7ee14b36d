//! The paper's robot (docs/method.md section 7): S1-S7 converge from the straight
//! start, S6 is straight, and the tip positions and rod forces are printed.

use gvs_core::{LoadSpec, Model, SolveOptions};
use nalgebra::Vector3;

use crate::common::{CONFIGURATIONS, PAPER};

#[test]
fn configurations_s1_to_s7_converge_from_straight() {
    let model = Model::from_toml_str(PAPER).unwrap();
    assert_eq!(model.n_dof, 18);
    let opts = SolveOptions::default();
    println!("config  tip x, y, z (mm)              rod forces u1..u6 (N)                       iters");
    let mut tips = Vec::new();
    for (name, rods) in CONFIGURATIONS {
        let act = model.actuation_from_rod_lengths(&rods).unwrap();
        let sol = model.solve(&act, &[], None, None, &opts).unwrap_or_else(|e| panic!("{name}: {e}"));
        let tip = sol.tip_position(&model).unwrap();
        // Targets met: every rod's length change equals its command.
        for k in 0..6 {
            assert!((sol.actuator_lengths[k] - act[k]).abs() < 1e-11, "{name} rod {k}");
        }
        println!(
            "{name}     {:7.2} {:7.2} {:7.2}    {}   {}",
            tip[0] * 1e3,
            tip[1] * 1e3,
            tip[2] * 1e3,
            sol.u.iter().map(|u| format!("{u:7.3}")).collect::<Vec<_>>().join(" "),
            sol.report.iterations
        );
        tips.push((name, tip, sol));
    }
    // S6 (all rods at nominal) is straight: hanging along +x, no lateral offset.
    let (_, tip6, s6) = &tips[5];
    assert!(tip6[1].abs() < 1e-12 && tip6[2].abs() < 1e-12, "S6 tip {tip6:?}");
    // Rods locked at their nominal lengths keep the hanging arm from stretching: the tip
    // stays at the backbone length and the rods carry the weight in tension. With the
    // constant elongation basis each rod group carries the generalised force of its span:
    // rods 4-6 together half the weight of module 2 (int rho A g s ds over L = W2 / 2).
    assert!((tip6[0] - model.length).abs() < 1e-12, "S6 tip {}", tip6[0]);
    let w2 = model.total_mass() / 2.0 * 9.81;
    let u456: f64 = s6.u[3..].iter().sum();
    assert!((u456 - w2 / 2.0).abs() < 1e-9 * w2, "rods 4-6 carry {u456} N, expected {} N", w2 / 2.0);
    assert!(s6.u.iter().all(|u| *u > 0.0));
    for x in [0.05, 0.16, 0.25] {
        let f = s6.frames(&model, &[x]).unwrap()[0];
        assert!(f.p[1].abs() < 1e-12 && f.p[2].abs() < 1e-12);
    }
    // S1 and S2 are in-plane in x-z (docs/method.md section 7, the 60-degree layout).
    for i in [0usize, 1] {
        let (name, tip, _) = &tips[i];
        assert!(tip[1].abs() < 1e-9, "{name} leaves the x-z plane: {tip:?}");
    }
}

#[test]
fn a_tip_load_and_warm_start() {
    let model = Model::from_toml_str(PAPER).unwrap();
    let opts = SolveOptions::default();
    let act = model.actuation_from_rod_lengths(&CONFIGURATIONS[6].1).unwrap();
    let load = [LoadSpec { at: model.length, force: Vector3::new(0.0, 0.0, 3.0), moment: Vector3::zeros() }];
    let cold = model.solve(&act, &load, None, None, &opts).unwrap();
    let warm = model.solve(&act, &load, None, Some(&cold), &opts).unwrap();
    assert!(warm.report.iterations <= 1);
    let mut near = act.clone();
    near[0] += 1e-3;
    let moved = model.solve(&near, &load, None, Some(&cold), &opts).unwrap();
    let fresh = model.solve(&near, &load, None, None, &opts).unwrap();
    println!(
        "3 N tip load on S7: cold {} iterations, neighbour warm {} iterations, cold {}",
        cold.report.iterations, moved.report.iterations, fresh.report.iterations
    );
    assert!(moved.report.iterations < fresh.report.iterations);
    let d: f64 = moved.q.iter().zip(&fresh.q).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    assert!(d < 1e-9, "warm and cold solutions differ by {d}");
}

#[test]
fn unreachable_targets_fail_with_diagnostics() {
    let model = Model::from_toml_str(PAPER).unwrap();
    let act = model.actuation_from_rod_lengths(&[0.08, 0.24, 0.16, 0.32, 0.16, 0.48]).unwrap();
    let t0 = std::time::Instant::now();
    match model.solve(&act, &[], None, None, &SolveOptions::default()) {
        Err(gvs_core::Error::NotConverged(f)) => {
            println!(
                "50 % rod changes: {} after {} iterations, residual {:.3e}",
                f.reason, f.iterations, f.residual_norm
            );
            assert_eq!(f.q.len(), 18);
            assert_eq!(f.u.len(), 6);
            assert!(f.iterations > 0);
        }
        Ok(s) => panic!("a 50 % rod change should not be reachable, got tip {:?}", s.tip_position(&model)),
        Err(e) => panic!("unexpected error {e}"),
    }
    assert!(t0.elapsed().as_secs_f64() < 10.0);
}
