//! Planned rod commands for the first three points of the paper's trajectory
//! (the Rust half of examples/python/plan_trajectory.py).
//!
//! The bundled two-module robot with a 300 gf weight at the tip: rods bounded to
//! the range of the paper's configurations (rods 1-3 in 0.14-0.18 m, rods 4-6 in
//! 0.26-0.35 m), the commands that maximise the projected eigenvalue lambda_e
//! along the weight (paper variant, M11), at most 10 mm of change per rod
//! between points. Prints, per point, the rod lengths (m), the tip's miss (m)
//! and lambda_e (m^2/N^2).

use gvs_core::kinematics::PointLoad;
use gvs_core::nalgebra::Vector3;
use gvs_core::planning::{plan_path, PathPoint, PlanSettings, Sense, SensitivityObjective};
use gvs_core::sensitivity::SensitivityVariant;
use gvs_core::Model;

fn main() -> Result<(), gvs_core::Error> {
    let model = Model::paper();
    let weight = model.gravity * 0.3; // N, global
    let loads = [PointLoad::at(&model, model.length, weight, Vector3::zeros())?];
    let mut s = PlanSettings::new(&model);
    // Length changes from the nominal 0.16 / 0.32 m: rods 1-3 in 0.14-0.18 m, 4-6 in 0.26-0.35 m.
    s.lower = vec![-0.02, -0.02, -0.02, -0.06, -0.06, -0.06];
    s.upper = vec![0.02, 0.02, 0.02, 0.03, 0.03, 0.03];
    s.objective = Some(SensitivityObjective {
        at: model.length,
        direction: weight,
        variant: SensitivityVariant::Paper,
        sense: Sense::Maximize,
    });
    s.max_step = Some(0.01);
    let targets: Vec<Vector3<f64>> = (0..3)
        .map(|i| {
            let t = i as f64 / 29.0;
            Vector3::new(0.19 + t * (0.32 - 0.19), 0.0, 0.11 + t * (-0.11 - 0.11))
        })
        .collect();
    for (i, point) in plan_path(&model, &targets, &loads, model.gravity, &[0.0; 6], &s)?.iter().enumerate() {
        match point {
            PathPoint::Reached(p) => {
                let rods: Vec<f64> =
                    p.actuation.iter().zip(&model.actuators).map(|(a, act)| act.nominal_length + a).collect();
                println!("point {} rods [m]: {:?}", i + 1, rods);
                println!("point {} error [m]: {:.3e}", i + 1, p.error);
                let lambda = p.metrics.map(|m| m.lambda).unwrap_or(f64::NAN);
                println!("point {} lambda_e [m^2/N^2]: {lambda:.9e}", i + 1);
            }
            PathPoint::Unreachable(u) => {
                println!("point {}: unreachable: {u:?}", i + 1);
                std::process::exit(1);
            }
        }
    }
    Ok(())
}
