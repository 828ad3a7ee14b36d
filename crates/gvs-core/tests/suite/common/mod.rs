//! Shared test helpers.
#![allow(dead_code)]

pub mod cosserat;
pub mod gauss;
#[allow(unused_imports)]
pub use gauss::golub_welsch;

use gvs_core::kinematics::{forward, frame_at, ChainBuffer, PointLoad};
use gvs_core::{solve_statics, Model, SolveOptions, StaticsInput, Workspace};
use nalgebra::Vector3;

/// A straight cantilever with explicit stiffness, the given strain orders and intervals.
pub fn cantilever(l: f64, ei: f64, ga: f64, ea: f64, strain: &str, intervals: usize) -> Model {
    let text = format!(
        r#"
name = "cantilever"
[discretization]
intervals = {intervals}
[[links]]
name = "beam"
type = "soft"
length = {l}
strain = {{ {strain} }}
stiffness = {{ GJ = {gj}, EIy = {ei}, EIz = {ei}, EA = {ea}, GAy = {ga}, GAz = {ga} }}
"#,
        gj = ei / 1.3
    );
    Model::from_toml_str(&text).expect("valid cantilever")
}

/// Solves and returns (workspace, tip position).
pub fn solve_tip(
    model: &Model,
    actuation: &[f64],
    loads: &[PointLoad],
    gravity: Vector3<f64>,
) -> (Workspace, Vector3<f64>) {
    let mut ws = Workspace::new(model);
    let input = StaticsInput { actuation, loads, gravity };
    solve_statics(model, &mut ws, &input, false, &SolveOptions::default()).expect("converges");
    let tip = tip_frame(model, ws.q()).p;
    (ws, tip)
}

/// Frame at the tip for coordinates q.
pub fn tip_frame(model: &Model, q: &[f64]) -> gvs_core::lie::Se3<f64> {
    frame_at_x(model, q, model.length)
}

/// Frame at arc length x.
pub fn frame_at_x(model: &Model, q: &[f64], x: f64) -> gvs_core::lie::Se3<f64> {
    let mut buf = ChainBuffer::new(model);
    forward(model, &mut buf, q);
    frame_at(model, &buf, q, &model.locate(x).unwrap())
}

/// The bundled paper robot (docs/method.md section 7).
pub const PAPER: &str = include_str!("../../../robots/rdsr_2module.toml");

/// Rod readings of docs/method.md section 7's configurations S1..S7 (m, rods 1..6).
pub const CONFIGURATIONS: [(&str, [f64; 6]); 7] = [
    ("S1", [0.15, 0.16, 0.16, 0.29, 0.32, 0.29]),
    ("S2", [0.15, 0.145, 0.145, 0.31, 0.32, 0.31]),
    ("S3", [0.145, 0.17, 0.14, 0.315, 0.325, 0.31]),
    ("S4", [0.146, 0.144, 0.144, 0.269, 0.273, 0.269]),
    ("S5", [0.145, 0.16, 0.16, 0.33, 0.295, 0.33]),
    ("S6", [0.16, 0.16, 0.16, 0.32, 0.32, 0.32]),
    ("S7", [0.15, 0.163, 0.163, 0.319, 0.313, 0.319]),
];

/// Two soft links with all six strains active and a rigid connector,
/// a straight rod, a helical tendon, a sensor, masses and gravity.
pub fn general_model() -> Model {
    Model::from_toml_str(GENERAL_TOML).unwrap()
}

/// The robot file of [`general_model`].
pub const GENERAL_TOML: &str = r#"
name = "general"
gravity = [1.0, -9.81, 2.0]
[base]
position = [0.1, 0.0, -0.2]
rotation = [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]
[discretization]
intervals = 3
length_points = 4
[[links]]
name = "a"
type = "soft"
length = 0.2
strain = { torsion = 1, bend_y = 2, bend_z = 2, elongation = 1, shear_y = 1, shear_z = 0 }
section = { outer_radius = 0.02, inner_radius = 0.01, youngs_modulus = 2e5, density = 1100.0 }
[[links]]
name = "c"
type = "rigid"
length = 0.03
mass = 0.02
[[links]]
name = "b"
type = "soft"
length = 0.15
intervals = 2
strain = { torsion = 0, bend_y = 3, bend_z = 1, elongation = 0, shear_y = 0, shear_z = 1 }
stiffness = { GJ = 0.05, EIy = 0.08, EIz = 0.07, EA = 60.0, GAy = 20.0, GAz = 25.0 }
mass_per_length = 0.5
[[actuators]]
name = "rod"
control = "length"
radius = 0.012
angle_deg = 40.0
end = 0.38
rod = { youngs_modulus = 1e9, radius = 0.0005 }
[[actuators]]
name = "helix"
control = "force"
radius = 0.015
angle_deg = 200.0
start = 0.05
end = 0.3
helix_turns_per_m = 3.0
[[sensors]]
name = "s"
link = "b"
start = 0.01
end = 0.12
radius = 0.02
angle_deg = -30.0
[[masses]]
at = "tip"
mass = 0.05
"#;
