//! The bundled robots: the paper's two-module rod-driven arm, its first module
//! alone, and a three-tendon arm.
//!
//! The robot files are shipped with the crate (`robots/*.toml`; the text is
//! available as constants, with the `robot-file` feature parsed by
//! [`Model::from_toml_str`](crate::Model::from_toml_str)). The two rod-driven
//! robots are also built here in code, as [`RobotSpec`]s equal to their files
//! (a test parses each file and compares), so that [`Model::paper`] and
//! [`Model::paper_1module`] need no TOML parser: a controller built with
//! `default-features = false` gets them too. The files carry the comments:
//! every number's source and every assumption.
//!
//! [`Model::paper`]: crate::Model::paper
//! [`Model::paper_1module`]: crate::Model::paper_1module

use crate::robot_file::{
    ActuatorSpec, BaseSpec, CalibrationSpec, DiscretizationSpec, LinkSpec, RobotSpec, RodSpec, SectionSpec, SensorSpec,
};
use std::collections::BTreeMap;

/// Text of `robots/rdsr_2module.toml`: the two-module arm of the paper.
pub const RDSR_2MODULE_TOML: &str = include_str!("../robots/rdsr_2module.toml");
/// Text of `robots/rdsr_1module.toml`: module 1 of the paper's arm alone.
pub const RDSR_1MODULE_TOML: &str = include_str!("../robots/rdsr_1module.toml");
/// Text of `robots/tendon_3.toml`: a three-tendon arm with tension-controlled tendons.
pub const TENDON_3_TOML: &str = include_str!("../robots/tendon_3.toml");

/// The paper's calibration table `strain = a x^2 + b x + c`, sensors S1..S18.
const CALIBRATION: [(f64, f64, f64); 18] = [
    (-11.09, 3.6, -0.005),
    (-7.89, 2.91, -0.001),
    (-14.42, 3.34, -0.004),
    (-6.34, 4.46, -0.001),
    (-15.65, 3.84, 0.012),
    (-20.79, 4.08, 0.001),
    (-52.47, 5.85, -0.007),
    (-10.68, 3.79, -0.003),
    (-18.81, 3.77, 0.001),
    (-14.18, 5.02, -0.004),
    (55.24, 1.42, -0.098),
    (-9.43, 4.18, -0.005),
    (-9.77, 3.16, -0.002),
    (-5.45, 2.88, -0.006),
    (-8.28, 4.22, -0.006),
    (-10.91, 3.49, -0.004),
    (-2.34, 3.2, -0.006),
    (-2.05, 2.89, -0.006),
];

/// Rod angles (deg, from local y towards local z), rods 1..6.
const ROD_ANGLES: [f64; 6] = [90.0, 210.0, 330.0, 150.0, 270.0, 30.0];

/// The three pieces of each sensor (within-link arc lengths, m): the paper's
/// published placement of rod 1's pieces on module 1 (its section VII-B:
/// [3, 47], [50, 90], [107, 140] mm), used at the same offsets on every module.
pub const SENSOR_PIECES: [(f64, f64); 3] = [(0.003, 0.047), (0.05, 0.09), (0.107, 0.14)];

fn module(name: &str) -> LinkSpec {
    let strain: BTreeMap<String, usize> =
        [("bend_y", 3), ("bend_z", 3), ("elongation", 0)].into_iter().map(|(k, v)| (k.to_string(), v)).collect();
    LinkSpec {
        name: name.into(),
        kind: "soft".into(),
        length: 0.16,
        strain: Some(strain),
        section: Some(SectionSpec {
            outer_radius: 0.021,
            inner_radius: Some(0.0125),
            youngs_modulus: 110e3,
            poisson_ratio: Some(0.5),
            shear_modulus: None,
            shear_coefficient: None,
            density: Some(1070.0),
        }),
        stiffness: None,
        mass_per_length: None,
        intervals: None,
        mass: None,
        stiffness_scale: None,
    }
}

fn rod(k: usize) -> ActuatorSpec {
    let (end, nominal) = if k < 3 { (0.16, 0.16) } else { (0.338, 0.32) };
    ActuatorSpec {
        name: format!("rod{}", k + 1),
        control: "length".into(),
        radius: 0.016,
        angle_deg: ROD_ANGLES[k],
        start: Some(0.0),
        end,
        nominal_length: Some(nominal),
        rod: Some(RodSpec { youngs_modulus: 10e9, radius: 0.00065 }),
        helix_turns_per_m: None,
    }
}

/// The sensors of rods `0..rods`: three pieces per rod, S1.. in order.
fn sensors(rods: usize) -> Vec<SensorSpec> {
    (0..3 * rods)
        .map(|i| {
            let (k, piece) = (i / 3, i % 3);
            let (a, b, c) = CALIBRATION[i];
            SensorSpec {
                name: format!("S{}", i + 1),
                link: if k < 3 { "module1" } else { "module2" }.into(),
                start: SENSOR_PIECES[piece].0,
                end: SENSOR_PIECES[piece].1,
                radius: 0.021,
                angle_deg: ROD_ANGLES[k],
                calibration: Some(CalibrationSpec { a, b, c, r0: None }),
            }
        })
        .collect()
}

fn discretization() -> Option<DiscretizationSpec> {
    Some(DiscretizationSpec { intervals: Some(8), length_points: Some(3), magnus_order: None })
}

/// The two-module rod-driven soft arm of Wang, Feliu-Talegon et al. (T-RO 2026)
/// as in `robots/rdsr_2module.toml` (docs/method.md section 7): two 160 mm
/// silicone modules and an 18 mm rigid connector, six NiTi rods, 18 sensor
/// pieces with the paper's calibration, gravity 9.81 m/s^2 along the hanging arm.
pub fn rdsr_2module() -> RobotSpec {
    let identity = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    RobotSpec {
        name: Some("rdsr_2module".into()),
        description: Some(
            "Two-module rod-driven soft arm with 18 stretch-sensor pieces (Wang, Feliu-Talegon et al., T-RO 2026); \
             docs/method.md section 7"
                .into(),
        ),
        gravity: Some([9.81, 0.0, 0.0]),
        base: Some(BaseSpec { position: Some([0.0; 3]), rotation: Some(identity) }),
        discretization: discretization(),
        links: vec![
            module("module1"),
            LinkSpec {
                name: "connector".into(),
                kind: "rigid".into(),
                length: 0.018,
                strain: None,
                section: None,
                stiffness: None,
                mass_per_length: None,
                intervals: None,
                mass: Some(0.0),
                stiffness_scale: None,
            },
            module("module2"),
        ],
        actuators: (0..6).map(rod).collect(),
        sensors: sensors(6),
        masses: Vec::new(),
    }
}

/// Module 1 of the paper's arm alone, as in `robots/rdsr_1module.toml`: one
/// 160 mm module, rods 1-3, sensors S1-S9.
pub fn rdsr_1module() -> RobotSpec {
    RobotSpec {
        name: Some("rdsr_1module".into()),
        description: Some(
            "Module 1 of the two-module rod-driven soft arm: rods 1-3, sensors S1-S9 (docs/method.md section 7)".into(),
        ),
        gravity: Some([9.81, 0.0, 0.0]),
        base: None,
        discretization: discretization(),
        links: vec![module("module1")],
        actuators: (0..3).map(rod).collect(),
        sensors: sensors(3),
        masses: Vec::new(),
    }
}

#[cfg(all(test, feature = "robot-file"))]
mod tests {
    use super::*;

    #[test]
    fn the_code_built_robots_equal_their_files() {
        assert_eq!(RobotSpec::from_toml_str(RDSR_2MODULE_TOML).unwrap(), rdsr_2module());
        assert_eq!(RobotSpec::from_toml_str(RDSR_1MODULE_TOML).unwrap(), rdsr_1module());
    }
}
