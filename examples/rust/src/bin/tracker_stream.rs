//! Streaming estimation on the paper's robot: 20 samples at configuration S1
//! (gravity on) in which the tip force ramps from 0 to 2 N along the base -z
//! axis, tracked sample by sample (each warm-started from the last, into one
//! reused estimate: no allocation per sample). Prints the last estimate and the
//! largest force error over the stream.
//!
//! Run: `cargo run --release -p rdsr-examples --bin tracker_stream`

use gvs_core::estimation::{Estimate, EstimateStatus, Estimator, EstimatorSettings, Tracker};
use gvs_core::nalgebra::Vector3;
use gvs_core::{LoadSpec, Model, SolveOptions};
use std::process::ExitCode;

fn main() -> Result<ExitCode, gvs_core::Error> {
    let model = Model::paper();
    let act = model.actuation_from_rod_lengths(&[0.15, 0.16, 0.16, 0.29, 0.32, 0.29])?;
    let settings = EstimatorSettings { force_points: vec![model.length], ..Default::default() };
    let mut tracker = Tracker::new(Estimator::new(&model, settings)?);
    let mut estimate = Estimate::default();
    let n = 20;
    let mut worst = 0.0f64;
    let mut all_ok = true;
    for i in 0..n {
        // The measurement of sample i (a simulation here; a sensor stream on the robot).
        let f_true = Vector3::new(0.0, 0.0, -2.0 * i as f64 / (n - 1) as f64);
        let load = LoadSpec { at: model.length, force: f_true, moment: Vector3::zeros() };
        let m = model.solve(&act, &[load], None, None, &SolveOptions::default())?;
        tracker.update_into(&m.actuator_lengths, &m.sensor_lengths, &mut estimate)?;
        worst = worst.max((estimate.forces[0] - f_true).norm());
        all_ok &= estimate.status == EstimateStatus::Ok;
    }
    let f = estimate.forces[0];
    println!(
        "last estimate (N): [{:.6}, {:.6}, {:.6}], status {}, {} iterations",
        f[0],
        f[1],
        f[2],
        estimate.status.as_str(),
        estimate.iterations
    );
    println!("largest force error over {n} samples (N): {worst:.3e}");
    if !all_ok || worst > 1e-6 {
        eprintln!("tracking off: largest error {worst:.3e} N, every status ok: {all_ok}");
        return Ok(ExitCode::FAILURE);
    }
    Ok(ExitCode::SUCCESS)
}
