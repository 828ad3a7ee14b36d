//! Tip-force estimation on the paper's robot: simulate the rod and sensor
//! length changes of configuration S1 with gravity and a 2 N tip force along
//! the base -z axis, then estimate the force back from those lengths. Prints
//! the estimated force (N), its 1-sigma (N, local axes) and the status; exits
//! non-zero when the force is off by more than 1e-6 N.
//!
//! Run: `cargo run --release -p rdsr-examples --bin estimate_forces`

use gvs_core::estimation::{EstimateStatus, Estimator, EstimatorSettings};
use gvs_core::nalgebra::Vector3;
use gvs_core::{LoadSpec, Model, SolveOptions};
use std::process::ExitCode;

fn main() -> Result<ExitCode, gvs_core::Error> {
    let model = Model::paper();
    let act = model.actuation_from_rod_lengths(&[0.15, 0.16, 0.16, 0.29, 0.32, 0.29])?;
    let f_true = Vector3::new(0.0, 0.0, -2.0);
    let load = LoadSpec { at: model.length, force: f_true, moment: Vector3::zeros() };
    // The measurement: length changes of the rods and of the 18 sensor pieces (m).
    let truth = model.solve(&act, &[load], None, None, &SolveOptions::default())?;

    // One unknown force at the tip; sensor noise 0.5 mm (1 sigma).
    let settings = EstimatorSettings { force_points: vec![model.length], sensor_sigma: 5e-4, ..Default::default() };
    let mut estimator = Estimator::new(&model, settings)?;
    let e = estimator.estimate(&truth.actuator_lengths, &truth.sensor_lengths, None)?;
    let f = e.forces[0];
    let sd = e.force_std_local[0];
    println!("estimated force (N): [{:.6}, {:.6}, {:.6}]", f[0], f[1], f[2]);
    println!("1-sigma along the tip's local x, y, z (N): [{:.4}, {:.4}, {:.4}]", sd[0], sd[1], sd[2]);
    println!("status: {}", e.status.as_str());
    let error = (f - f_true).norm();
    println!("error (N): {error:.3e}");
    if e.status != EstimateStatus::Ok || error > 1e-6 {
        eprintln!("estimate off: status {}, error {error:.3e} N", e.status.as_str());
        return Ok(ExitCode::FAILURE);
    }
    Ok(ExitCode::SUCCESS)
}
