//! Runs every example program and checks its exit status and what it prints,
//! so that `cargo test --workspace` keeps them from rotting.

use gvs_core::nalgebra::Vector3;
use gvs_core::sensitivity::{Frame, SensitivityAnalysis, SensitivityVariant};
use gvs_core::{LoadSpec, Model, SolveOptions, StaticSolution};
use std::process::Command;

/// Configuration S1 of the paper's robot with gravity and the given tip force.
fn s1(model: &Model, f: Vector3<f64>) -> StaticSolution {
    let act = model.actuation_from_rod_lengths(&[0.15, 0.16, 0.16, 0.29, 0.32, 0.29]).unwrap();
    let loads: Vec<LoadSpec> = if f == Vector3::zeros() {
        vec![]
    } else {
        vec![LoadSpec { at: model.length, force: f, moment: Vector3::zeros() }]
    };
    model.solve(&act, &loads, None, None, &SolveOptions::default()).unwrap()
}

fn run(exe: &str) -> String {
    let out = Command::new(exe).output().expect("the example runs");
    let stdout = String::from_utf8(out.stdout).expect("UTF-8 output");
    assert!(out.status.success(), "{exe} failed ({}):\n{stdout}\n{}", out.status, String::from_utf8_lossy(&out.stderr));
    stdout
}

/// The numbers of the line starting with `label`, e.g. `[a, b, c]` after it.
fn numbers(stdout: &str, label: &str) -> Vec<f64> {
    let line = stdout.lines().find(|l| l.starts_with(label)).unwrap_or_else(|| panic!("no {label:?} in\n{stdout}"));
    let rest = &line[label.len()..];
    let inner = &rest[rest.find('[').expect("a list") + 1..rest.find(']').expect("a list")];
    inner.split(',').map(|v| v.trim().parse().expect("a number")).collect()
}

#[test]
fn forward_statics() {
    let out = run(env!("CARGO_BIN_EXE_forward_statics"));
    // The printed numbers are the library's, to the printed digits.
    let model = Model::paper();
    let sol = s1(&model, Vector3::new(0.0, 0.0, -2.0));
    let want = sol.tip_position(&model).unwrap();
    let tip = numbers(&out, "tip position (m):");
    assert_eq!(tip.len(), 3);
    for i in 0..3 {
        assert!((tip[i] - want[i]).abs() <= 5e-7, "{tip:?} vs {want:?}");
    }
    // Hanging arm (gravity along +x): the tip within the backbone length of 0.338 m.
    assert!(tip[0] > 0.0 && tip.iter().map(|v| v * v).sum::<f64>().sqrt() < 0.338, "{tip:?}");
    let u = numbers(&out, "rod forces (N):");
    assert_eq!(u.len(), 6);
    for k in 0..6 {
        assert!((u[k] - sol.u[k]).abs() <= 5e-5, "{u:?} vs {:?}", sol.u);
    }
    assert!(out.contains("converged: true, stable: true"), "{out}");
}

#[test]
fn estimate_forces() {
    // The program itself exits non-zero when the force is off by more than 1e-6 N.
    let out = run(env!("CARGO_BIN_EXE_estimate_forces"));
    let f = numbers(&out, "estimated force (N):");
    assert!(f[0].abs() < 1e-5 && f[1].abs() < 1e-5 && (f[2] + 2.0).abs() < 1e-5, "{f:?}");
    assert!(numbers(&out, "1-sigma along").iter().all(|s| *s > 0.0 && s.is_finite()));
    assert!(out.contains("status: ok"), "{out}");
}

#[test]
fn sensitivity_ellipsoid() {
    let out = run(env!("CARGO_BIN_EXE_sensitivity_ellipsoid"));
    let values: Vec<f64> = out
        .lines()
        .filter(|l| l.starts_with("eigenvalue"))
        .map(|l| l.split(':').nth(1).unwrap().split(',').next().unwrap().trim().parse().unwrap())
        .collect();
    assert_eq!(values.len(), 3, "{out}");
    assert!(values[0] > 0.0 && values[0] <= values[1] && values[1] <= values[2], "{values:?}");
    let model = Model::paper();
    let sol = s1(&model, Vector3::zeros());
    let s = SensitivityAnalysis::new(&model, &sol, &[])
        .unwrap()
        .sensitivity(model.length, SensitivityVariant::Paper, Frame::Local)
        .unwrap();
    for i in 0..3 {
        // Printed with 7 significant digits.
        assert!((values[i] - s.eigenvalues[i]).abs() <= 1e-6 * s.eigenvalues[i], "{values:?} vs {}", s.eigenvalues);
    }
    // Unit eigenvectors.
    for l in out.lines().filter(|l| l.starts_with("eigenvalue")) {
        let v = numbers(l, &l[..l.find("eigenvector:").unwrap() + "eigenvector:".len()]);
        assert!((v.iter().map(|x| x * x).sum::<f64>() - 1.0).abs() < 1e-5, "{l}");
    }
}

#[test]
fn tracker_stream() {
    // The program exits non-zero when a sample is not ok or off by more than 1e-6 N.
    let out = run(env!("CARGO_BIN_EXE_tracker_stream"));
    let f = numbers(&out, "last estimate (N):");
    assert!((f[2] + 2.0).abs() < 1e-5 && f[0].abs() < 1e-5, "{f:?}");
    assert!(out.contains("status ok"), "{out}");
}

#[test]
fn plan_trajectory() {
    let out = run(env!("CARGO_BIN_EXE_plan_trajectory"));
    let model = Model::paper();
    let weight = model.gravity * 0.3;
    let loads = [LoadSpec { at: model.length, force: weight, moment: Vector3::zeros() }];
    let (lo, hi) = ([0.14, 0.14, 0.14, 0.26, 0.26, 0.26], [0.18, 0.18, 0.18, 0.35, 0.35, 0.35]);
    for i in 0..3 {
        let t = i as f64 / 29.0;
        let target = Vector3::new(0.19 + t * 0.13, 0.0, 0.11 - t * 0.22);
        let rods = numbers(&out, &format!("point {} rods [m]:", i + 1));
        assert!((0..6).all(|k| rods[k] >= lo[k] - 1e-12 && rods[k] <= hi[k] + 1e-12), "{rods:?}");
        let label = format!("point {} error [m]:", i + 1);
        let line = out.lines().find(|l| l.starts_with(&label)).expect("an error line");
        let error: f64 = line[label.len()..].trim().parse().expect("a number");
        assert!(error <= 1e-10, "{error}");
        // Independent check: a fresh forward solve of the printed rods reaches the target.
        let act = model.actuation_from_rod_lengths(&rods).unwrap();
        let sol = model.solve(&act, &loads, None, None, &SolveOptions::default()).unwrap();
        assert!((sol.tip_position(&model).unwrap() - target).norm() < 1e-9);
    }
}
