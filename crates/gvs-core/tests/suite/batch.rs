//! `Model::solve_many` and `batch::estimate_many` give exactly the one-at-a-time
//! results (bitwise), in input order, each with its own error, on the paper
//! basis and on a basis with all six strains active.

use crate::common::{CONFIGURATIONS, PAPER};
use gvs_core::batch::{estimate_many, SolveJob};
use gvs_core::estimation::{Estimator, EstimatorSettings};
use gvs_core::{Error, LoadSpec, Model, SolveOptions};
use nalgebra::Vector3;

fn models() -> Vec<Model> {
    let rich = PAPER.replace(
        "strain = { bend_y = 3, bend_z = 3, elongation = 0 }",
        "strain = { torsion = 3, bend_y = 3, bend_z = 3, elongation = 3, shear_y = 3, shear_z = 3 }",
    );
    vec![Model::from_toml_str(PAPER).unwrap(), Model::from_toml_str(&rich).unwrap()]
}

/// The seven configurations, each unloaded and with 2 N at the tip along +z
/// (on the rich basis some of those have no stable equilibrium: errors).
fn jobs(model: &Model) -> Vec<(Vec<f64>, Vec<LoadSpec>)> {
    let mut out = Vec::new();
    for (_, rods) in CONFIGURATIONS {
        let act = model.actuation_from_rod_lengths(&rods).unwrap();
        out.push((act.clone(), vec![]));
        let f = LoadSpec { at: model.length, force: Vector3::new(0.0, 0.0, 2.0), moment: Vector3::zeros() };
        out.push((act, vec![f]));
    }
    out
}

fn same_error(a: &Error, b: &Error) -> bool {
    a.to_string().split(" after ").next() == b.to_string().split(" after ").next()
}

#[test]
fn solve_many_equals_one_at_a_time() {
    let opts = SolveOptions::default();
    let mut failures = 0;
    for model in models() {
        let owned = jobs(&model);
        let batch: Vec<SolveJob<'_>> =
            owned.iter().map(|(a, l)| SolveJob { actuation: a, loads: l, gravity: None }).collect();
        let many = model.solve_many(&batch, &opts);
        assert_eq!(many.len(), owned.len());
        for ((a, l), got) in owned.iter().zip(&many) {
            let one = model.solve(a, l, None, None, &opts);
            match (one, got) {
                (Ok(x), Ok(y)) => {
                    assert_eq!(x.q, y.q);
                    assert_eq!(x.u, y.u);
                    assert_eq!(x.sensor_lengths, y.sensor_lengths);
                    assert_eq!(x.report.iterations, y.report.iterations);
                    assert_eq!(x.report.stable, y.report.stable);
                }
                (Err(x), Err(y)) => {
                    failures += 1;
                    assert!(same_error(&x, y), "{x} vs {y}");
                }
                (x, y) => panic!("one-at-a-time {:?} vs batch {:?}", x.is_ok(), y.is_ok()),
            }
        }
    }
    // The rich basis refuses some loaded cases (they snap): the batch must carry those errors.
    assert!(failures >= 1);
}

#[test]
fn estimate_many_equals_fresh_estimators() {
    for model in models() {
        let settings = EstimatorSettings { sensor_sigma: 1e-4, ..Default::default() };
        let mut samples = Vec::new();
        for (k, (_, rods)) in CONFIGURATIONS.iter().enumerate() {
            let act = model.actuation_from_rod_lengths(rods).unwrap();
            let f = LoadSpec {
                at: model.length,
                force: Vector3::new(0.0, 0.3 * k as f64 - 0.6, -0.5),
                moment: Vector3::zeros(),
            };
            if let Ok(sol) = model.solve(&act, &[f], None, None, &SolveOptions::default()) {
                samples.push((sol.actuator_lengths.clone(), sol.sensor_lengths.clone()));
            }
        }
        assert!(samples.len() >= 5);
        // A bad sample (wrong length) gets its own error and does not stop the others.
        samples.push((vec![0.0; 2], vec![0.0; 18]));
        let refs: Vec<(&[f64], &[f64])> = samples.iter().map(|(a, s)| (a.as_slice(), s.as_slice())).collect();
        let many = estimate_many(&model, &settings, &refs);
        assert_eq!(many.len(), samples.len());
        for ((a, s), got) in samples.iter().zip(&many) {
            let one = Estimator::new(&model, settings.clone()).and_then(|mut e| e.estimate(a, s, None));
            match (one, got) {
                (Ok(x), Ok(y)) => {
                    assert_eq!(x.forces, y.forces);
                    assert_eq!(x.q, y.q);
                    assert_eq!(x.status, y.status);
                    assert_eq!(x.iterations, y.iterations);
                }
                (Err(x), Err(y)) => assert!(same_error(&x, y), "{x} vs {y}"),
                (x, y) => panic!("one-at-a-time {:?} vs batch {:?}", x.is_ok(), y.is_ok()),
            }
        }
        assert!(many.last().unwrap().is_err());
    }
}
