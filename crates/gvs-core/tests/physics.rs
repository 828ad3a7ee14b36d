//! Physics against independent references: beam theory, the elastica,
//! constant-curvature tendon bending, global equilibrium.

mod common;
use common::*;
use gvs_core::kinematics::PointLoad;
use nalgebra::Vector3;

#[test]
fn small_tip_load_matches_timoshenko_beam() {
    // delta = F L^3 / (3 EI) + F L / (GA); F small so geometric nonlinearity is ~1e-6.
    let (l, ei, ga, ea) = (0.5, 2.0, 50.0, 1e4);
    let model = cantilever(l, ei, ga, ea, "bend_z = 3, shear_y = 3, elongation = 2", 4);
    let f = 1e-4;
    let load = PointLoad::at(&model, l, Vector3::new(0.0, f, 0.0), Vector3::zeros()).unwrap();
    let (_, tip) = solve_tip(&model, &[], &[load], Vector3::zeros());
    let expect = f * l.powi(3) / (3.0 * ei) + f * l / ga;
    let rel = (tip[1] - expect).abs() / expect;
    println!("Timoshenko tip deflection {:.6e} m vs {:.6e} m, relative error {rel:.2e}", tip[1], expect);
    assert!(rel < 5e-3, "relative error {rel}");
}
