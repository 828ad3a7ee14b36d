//! Shared test helpers.
#![allow(dead_code)]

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

/// The bundled paper robot (METHOD.md section 7).
pub const PAPER: &str = include_str!("../../../../python/rdsr/robots/rdsr_2module.toml");

/// Rod readings of METHOD.md section 7's configurations S1..S7 (m, rods 1..6).
pub const CONFIGURATIONS: [(&str, [f64; 6]); 7] = [
    ("S1", [0.15, 0.16, 0.16, 0.29, 0.32, 0.29]),
    ("S2", [0.15, 0.145, 0.145, 0.31, 0.32, 0.31]),
    ("S3", [0.145, 0.17, 0.14, 0.315, 0.325, 0.31]),
    ("S4", [0.146, 0.144, 0.144, 0.269, 0.273, 0.269]),
    ("S5", [0.145, 0.16, 0.16, 0.33, 0.295, 0.33]),
    ("S6", [0.16, 0.16, 0.16, 0.32, 0.32, 0.32]),
    ("S7", [0.15, 0.163, 0.163, 0.319, 0.313, 0.319]),
];
