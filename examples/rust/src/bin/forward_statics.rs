//! Forward statics of the paper's two-module robot: configuration S1 (rods
//! 0.15, 0.16, 0.16, 0.29, 0.32, 0.29 m), gravity on, a 2 N tip force along the
//! base -z axis. Prints the tip position (m), the rod forces (N) and the
//! converged and stable flags.
//!
//! Run: `cargo run --release -p rdsr-examples --bin forward_statics`

use gvs_core::nalgebra::Vector3;
use gvs_core::{LoadSpec, Model, SolveOptions};

fn main() -> gvs_core::Result<()> {
    let model = Model::paper();
    // Absolute rod lengths (m) -> length changes from the straight arm.
    let act = model.actuation_from_rod_lengths(&[0.15, 0.16, 0.16, 0.29, 0.32, 0.29])?;
    let tip_force = LoadSpec { at: model.length, force: Vector3::new(0.0, 0.0, -2.0), moment: Vector3::zeros() };
    // Gravity `None`: the robot file's (9.81 m/s^2 along the hanging arm).
    let sol = model.solve(&act, &[tip_force], None, None, &SolveOptions::default())?;
    let tip = sol.tip_position(&model)?;
    println!("tip position (m): [{:.6}, {:.6}, {:.6}]", tip[0], tip[1], tip[2]);
    let forces: Vec<String> = sol.u.iter().map(|u| format!("{u:.4}")).collect();
    println!("rod forces (N): [{}]", forces.join(", "));
    // A solve returns only a converged, stable equilibrium (otherwise an error).
    println!("converged: true, stable: {}", sol.report.stable);
    Ok(())
}
