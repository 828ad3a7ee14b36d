//! How many Magnus intervals does a rich basis need with the fourth-order and
//! with the sixth-order step?
//!
//! The strain field of a solved configuration of the bundled robot with the
//! "converged" basis (all six strains, order 7) is integrated along the
//! backbone with a fourth-order two-point Gauss-Legendre Magnus step and with
//! the sixth-order three-point one (Blanes, Casas and Ros; the library's
//! `magnus_order = 6`), written out here independently of the library's
//! kinematics, over 1..128 intervals per soft link, against a 2048-interval
//! sixth-order reference. It prints the tip position error and the observed
//! order of each. This measures the kinematic discretisation alone (the strain
//! field is held fixed): the reason the preset uses the sixth-order step.
//!
//! `cargo run --release -p gvs-core --example magnus_order [-- S7|S1|... FORCE_N]`

use gvs_core::lie::{ad_apply, exp, Se3};
use gvs_core::model::LinkKind;
use gvs_core::robot_file::{with_basis, BasisChoice};
use gvs_core::robots::RDSR_2MODULE_TOML;
use gvs_core::{basis::BasisPoint, LoadSpec, Model, SolveOptions};
use nalgebra::{Vector3, Vector6};

/// The paper's configurations (rod lengths, m) used here.
fn rods(name: &str) -> [f64; 6] {
    match name {
        "S1" => [0.149, 0.151, 0.151, 0.298, 0.302, 0.302],
        "S4" => [0.150, 0.163, 0.163, 0.319, 0.313, 0.319],
        _ => [0.160, 0.147, 0.173, 0.280, 0.335, 0.326],
    }
}

/// Fourth-order step from the strains at the two Gauss points.
fn magnus4(xi: &dyn Fn(f64) -> Vector6<f64>, x0: f64, h: f64) -> Vector6<f64> {
    let g = 0.288_675_134_594_812_9;
    let (a, b) = (xi(x0 + (0.5 - g) * h), xi(x0 + (0.5 + g) * h));
    (a + b) * (0.5 * h) + ad_apply(&a, &b) * (3f64.sqrt() / 12.0 * h * h)
}

/// Sixth-order step from the strains at the three Gauss points (with the
/// commutator convention of `magnus4`: `[A, B] = -ad_A B` for `g' = g hat(xi)`).
fn magnus6(xi: &dyn Fn(f64) -> Vector6<f64>, x0: f64, h: f64) -> Vector6<f64> {
    let c = 15f64.sqrt() / 10.0;
    let (k1, k2, k3) = (xi(x0 + (0.5 - c) * h), xi(x0 + 0.5 * h), xi(x0 + (0.5 + c) * h));
    let br = |a: &Vector6<f64>, b: &Vector6<f64>| -ad_apply(a, b);
    let a1 = k2 * h;
    let a2 = (k3 - k1) * (15f64.sqrt() * h / 3.0);
    let a3 = (k3 - k2 * 2.0 + k1) * (10.0 * h / 3.0);
    let c1 = br(&a1, &a2);
    let c2 = br(&a1, &(a3 * 2.0 + c1)) * (-1.0 / 60.0);
    a1 + a3 / 12.0 + br(&(a1 * -20.0 - a3 + c1), &(a2 + c2)) / 240.0
}

/// Tip frame of the backbone with `intervals` steps per soft link.
fn tip(model: &Model, q: &[f64], intervals: usize, sixth: bool) -> Se3<f64> {
    let mut g = model.base;
    for link in &model.links {
        match &link.kind {
            LinkKind::Rigid(r) => g = g.compose(&exp(&r.twist)),
            LinkKind::Soft(s) => {
                let qs = &q[s.dof_offset..s.dof_offset + s.basis.n_dof()];
                let xi = |x: f64| s.basis.strain(&BasisPoint::at((x / link.length).clamp(0.0, 1.0)), qs);
                let h = link.length / intervals as f64;
                for i in 0..intervals {
                    let om = if sixth { magnus6(&xi, i as f64 * h, h) } else { magnus4(&xi, i as f64 * h, h) };
                    g = g.compose(&exp(&om));
                }
            }
        }
    }
    g
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let config = args.get(1).map_or("S7", String::as_str);
    let force: f64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(2.0);
    let text = with_basis(RDSR_2MODULE_TOML, &BasisChoice::bundled_converged()).expect("basis");
    let model = Model::from_toml_str(&text).expect("model");
    let act = model.actuation_from_rod_lengths(&rods(config)).expect("rods");
    let loads = [LoadSpec { at: model.length, force: Vector3::new(0.0, force, 0.0), moment: Vector3::zeros() }];
    let sol = model.solve(&act, &loads, None, None, &SolveOptions::default()).expect("solve");
    let reference = tip(&model, &sol.q, 2048, true);
    println!(
        "{config}, {force} N along +y at the tip, converged basis ({} DOF); tip error against 2048 sixth-order steps",
        model.n_dof
    );
    println!("{:>9} | {:>12} {:>6} | {:>12} {:>6}", "intervals", "4th order", "order", "6th order", "order");
    let mut prev: Option<(f64, f64)> = None;
    for n in [1usize, 2, 4, 8, 16, 32, 64, 128] {
        let e4 = (tip(&model, &sol.q, n, false).p - reference.p).norm();
        let e6 = (tip(&model, &sol.q, n, true).p - reference.p).norm();
        let (o4, o6) = prev.map_or((f64::NAN, f64::NAN), |(p4, p6)| ((p4 / e4).log2(), (p6 / e6).log2()));
        println!("{n:>9} | {e4:>12.3e} {o4:>6.2} | {e6:>12.3e} {o6:>6.2}");
        prev = Some((e4, e6));
    }
}
