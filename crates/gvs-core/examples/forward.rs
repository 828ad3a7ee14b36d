//! Forward statics of the bundled paper robot from Rust: solve S7 with a 3 N
//! tip load, then track a slow rod motion with warm starts into one workspace
//! (no allocation per solve), as a controller would.
//!
//! Run: `cargo run --release -p gvs-core --example forward`

use gvs_core::kinematics::{forward, frame_at, ChainBuffer, PointLoad};
use gvs_core::{solve_statics, Model, SolveOptions, StaticsInput, Workspace};
use nalgebra::Vector3;

fn main() -> gvs_core::Result<()> {
    let model = Model::paper();
    let mut ws = Workspace::new(&model);
    let mut chain = ChainBuffer::new(&model);
    let tip = model.locate(model.length)?;
    let loads = [PointLoad::at(&model, model.length, Vector3::new(0.0, 0.0, 3.0), Vector3::zeros())?];
    let mut act = model.actuation_from_rod_lengths(&[0.15, 0.163, 0.163, 0.319, 0.313, 0.319])?;
    let opts = SolveOptions::default();
    let mut warm = false;
    for step in 0..10 {
        act[0] += 2e-4; // rod 1 lengthens by 0.2 mm per step
        let input = StaticsInput { actuation: &act, loads: &loads, gravity: model.gravity };
        let report = solve_statics(&model, &mut ws, &input, warm, &opts)?;
        warm = true;
        forward(&model, &mut chain, ws.q());
        let p = frame_at(&model, &chain, ws.q(), &tip).p * 1e3;
        println!(
            "step {step}: tip ({:7.2}, {:7.2}, {:7.2}) mm, rod forces {:?} N, {} iterations, {:.0} us",
            p[0],
            p[1],
            p[2],
            ws.u().iter().map(|u| (u * 1e3).round() / 1e3).collect::<Vec<_>>(),
            report.iterations,
            report.elapsed_s * 1e6
        );
    }
    Ok(())
}
