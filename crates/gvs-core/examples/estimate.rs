//! Shape and tip-force estimation on the paper robot from Rust: simulate a
//! measurement (a 1.5 N tip force on configuration S7), estimate it back from
//! the rod and sensor length changes, print the force, its standard
//! deviations along the tip's local axes and the rod commands for a tip target.
//!
//! Run: `cargo run --release -p gvs-core --example estimate`

use gvs_core::estimation::{Estimator, EstimatorSettings};
use gvs_core::inverse::{command_for_position, InverseOptions};
use gvs_core::{LoadSpec, Model, SolveOptions};
use nalgebra::Vector3;

fn main() -> gvs_core::Result<()> {
    let model = Model::paper();
    let act = model.actuation_from_rod_lengths(&[0.15, 0.163, 0.163, 0.319, 0.313, 0.319])?;
    let f_true = Vector3::new(0.3, -0.9, 1.2);
    let load = [LoadSpec { at: model.length, force: f_true, moment: Vector3::zeros() }];
    let truth = model.solve(&act, &load, None, None, &SolveOptions::default())?;

    let settings = EstimatorSettings { force_points: vec![model.length], sensor_sigma: 5e-4, ..Default::default() };
    let mut est = Estimator::new(&model, settings)?;
    let e = est.estimate(&truth.actuator_lengths, &truth.sensor_lengths, None)?;
    println!("true force      {:?} N", f_true.as_slice());
    println!("estimated force {:?} N ({} iterations)", e.forces[0].as_slice(), e.iterations);
    println!("std along local x, y, z: {:?} N (sensor sigma 0.5 mm)", e.force_std_local[0].as_slice());

    let target = Vector3::new(0.25, 0.0, 0.05);
    let sol = command_for_position(
        &model,
        model.length,
        target,
        &[],
        model.gravity,
        &vec![0.0; model.actuators.len()],
        &InverseOptions::default(),
    )?;
    println!(
        "rod length changes for tip {:?} m: {:?} mm ({} iterations, error {:.1e} m)",
        target.as_slice(),
        sol.actuation.iter().map(|a| (a * 1e4).round() / 10.0).collect::<Vec<_>>(),
        sol.iterations,
        sol.error
    );
    Ok(())
}
