//! Identification derivatives: the implicit-function derivatives of the
//! predicted point positions and sensor lengths with respect to every kind of
//! model parameter, against central finite differences of full forward solves.

use gvs_core::identification::{Identification, Sample, Target};
use gvs_core::robot_file::{ArcLength, MassSpec};
use gvs_core::{LoadSpec, SolveOptions, Workspace};
use nalgebra::Vector3;

fn tight() -> SolveOptions {
    SolveOptions { tolerance: 1e-14, length_tolerance: 1e-15, ..SolveOptions::default() }
}

/// Central differences of every parameter's predictions against the analytic derivatives.
fn check_against_fd(id: &Identification, sample: &Sample<'_>) {
    let v0 = id.initial_values();
    let pm = id.model_at(&v0).unwrap();
    let mut ws = Workspace::new(&pm.model);
    let base = pm.predict(&mut ws, sample, None, &tight(), true).unwrap();
    let np = id.parameters().len();
    assert_eq!(base.point_derivatives.shape(), (3 * sample.points.len(), np));
    assert_eq!(base.sensor_derivatives.shape(), (pm.model.sensors.len(), np));
    for (j, par) in id.parameters().iter().enumerate() {
        let name = &par.name;
        let h = 1e-5 * v0[j].abs().max(1e-3);
        let eval = |v: f64| {
            let mut vals = v0.clone();
            vals[j] = v;
            let pm = id.model_at(&vals).unwrap();
            let mut ws = Workspace::new(&pm.model);
            pm.predict(&mut ws, sample, Some(&base.solution), &tight(), false).unwrap()
        };
        let (p, m) = (eval(v0[j] + h), eval(v0[j] - h));
        let mut fd_points = Vec::new();
        for i in 0..sample.points.len() {
            fd_points.extend(((p.points[i] - m.points[i]) / (2.0 * h)).iter().copied());
        }
        let fd_sensors: Vec<f64> =
            p.sensor_lengths.iter().zip(&m.sensor_lengths).map(|(a, b)| (a - b) / (2.0 * h)).collect();
        for (what, fd, ana) in [
            ("points", fd_points, base.point_derivatives.column(j).iter().copied().collect::<Vec<_>>()),
            ("sensors", fd_sensors, base.sensor_derivatives.column(j).iter().copied().collect::<Vec<_>>()),
        ] {
            let scale = fd.iter().fold(0.0f64, |a, v| a.max(v.abs()));
            assert!(scale > 0.0, "{name}: {what} do not depend on the parameter");
            let err = fd.iter().zip(&ana).fold(0.0f64, |a, (f, x)| a.max((f - x).abs()));
            // Central differences: O(h^2) truncation plus solver tolerance / h; 1e-6 of the block.
            assert!(err <= 1e-6 * scale, "{name} {what}: |analytic - FD| = {err:e}, block scale {scale:e}");
        }
    }
}

#[test]
fn all_strains_force_control_and_stiffness_tables() {
    // tendon_3: all six strains active, tendons (force control), `stiffness` + `mass_per_length`, a tip mass.
    let spec = gvs_core::RobotSpec::from_toml_str(include_str!("../../robots/tendon_3.toml")).unwrap();
    let fit: Vec<String> =
        ["torsion", "bending", "axial", "shear", "density", "point_mass.0"].iter().map(|s| s.to_string()).collect();
    let id = Identification::new(spec, &fit).unwrap();
    assert_eq!(id.parameters()[4].unit, "kg/m");
    let tensions = [2.0, 0.5, 1.0];
    let loads = [LoadSpec { at: 0.2, force: Vector3::new(0.5, 0.8, -0.4), moment: Vector3::new(0.02, 0.0, 0.01) }];
    let points = [0.07, 0.2];
    check_against_fd(&id, &Sample { readings: &tensions, loads: &loads, points: &points });
}

#[test]
fn derivatives_match_central_differences() {
    let mut spec = gvs_core::robots::rdsr_2module();
    spec.masses.push(MassSpec { at: ArcLength::Metres(0.25), mass: 0.02 });
    spec.links[1].mass = Some(0.01);
    let fit: Vec<String> = [
        "bending.module1",
        // (axial stiffness does not enter the paper robot: its length-controlled rods set the elongation)
        "bending.module2",
        "density.module1",
        "density.module2",
        "mass.connector",
        "point_mass.0",
        "rod_modulus",
        "nominal_length.rod2",
        "nominal_length.rod5",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    let id = Identification::new(spec, &fit).unwrap();
    let v0 = id.initial_values();
    assert_eq!(v0, vec![1.0, 1.0, 1070.0, 1070.0, 0.01, 0.02, 10e9, 0.16, 0.32]);
    // The tied rod modulus sets all six rods.
    assert_eq!(id.parameters()[6].targets.len(), 6);
    assert!(matches!(id.parameters()[7].targets[0], Target::NominalLength { actuator: 1 }));

    let readings = [0.155, 0.163, 0.162, 0.31, 0.325, 0.322];
    let loads = [
        LoadSpec { at: 0.338, force: Vector3::new(1.5, 0.3, -0.2), moment: Vector3::zeros() },
        LoadSpec { at: 0.2, force: Vector3::new(0.5, 0.0, 0.1), moment: Vector3::zeros() },
    ];
    let points = [0.1, 0.25, 0.338];
    let sample = Sample { readings: &readings, loads: &loads, points: &points };
    check_against_fd(&id, &sample);
}

#[test]
fn parameter_names_are_checked() {
    let spec = gvs_core::robots::rdsr_2module();
    let err = |names: &[&str]| {
        let fit: Vec<String> = names.iter().map(|s| s.to_string()).collect();
        Identification::new(spec.clone(), &fit).unwrap_err().to_string()
    };
    // The paper basis has no shear or torsion strain: their stiffness is not in the model.
    assert!(err(&["shear"]).contains("no soft link has an active shear strain"), "{}", err(&["shear"]));
    assert!(err(&["torsion.module1"]).contains("no active torsion strain"));
    assert!(err(&["bending.connector"]).contains("rigid"));
    assert!(err(&["nominal_length"]).contains("name the rod"));
    assert!(err(&["nominal_length.rod9"]).contains("no actuator \"rod9\""));
    assert!(err(&["stiffness"]).contains("unknown kind"));
    assert!(err(&["bending", "bending.module1"]).contains("already set"));
    assert!(err(&["point_mass.0"]).contains("has 0 [[masses]]"));
    // A value the robot file refuses is the robot file's error.
    let id = Identification::new(spec, &["bending".to_string()]).unwrap();
    let e = id.model_at(&[-1.0]).unwrap_err().to_string();
    assert!(e.contains("stiffness_scale.bending"), "{e}");
}

#[test]
fn stiffness_scale_key_is_validated() {
    use gvs_core::robot_file::StiffnessScaleSpec;
    let mut spec = gvs_core::robots::rdsr_2module();
    spec.links[1].stiffness_scale = Some(StiffnessScaleSpec { bending: Some(2.0), ..Default::default() });
    let e = gvs_core::Model::from_spec(&spec).unwrap_err().to_string();
    assert!(e.contains("links[1].stiffness_scale") && e.contains("not allowed on a rigid link"), "{e}");
    let mut spec = gvs_core::robots::rdsr_2module();
    spec.links[0].stiffness_scale = Some(StiffnessScaleSpec { axial: Some(0.0), ..Default::default() });
    let e = gvs_core::Model::from_spec(&spec).unwrap_err().to_string();
    assert!(e.contains("links[0].stiffness_scale.axial") && e.contains("must be > 0"), "{e}");
    // A factor scales the section's share of K exactly: K(2) - K(1) = K(1) - K(0 rods, bare bending only).
    let base = gvs_core::robots::rdsr_2module();
    let mut two = base.clone();
    for l in [0, 2] {
        two.links[l].stiffness_scale = Some(StiffnessScaleSpec { bending: Some(2.0), ..Default::default() });
    }
    let (k1, k2) = (gvs_core::Model::from_spec(&base).unwrap(), gvs_core::Model::from_spec(&two).unwrap());
    let bare = k1.stiffness_with(
        |li| match k1.soft(li) {
            Some(s) => [0.0, s.section_stiffness[1], s.section_stiffness[2], 0.0, 0.0, 0.0],
            None => [0.0; 6],
        },
        |_| 0.0,
    );
    let d = (&k2.stiffness - &k1.stiffness - &bare).abs().max();
    assert!(d <= 1e-12 * k1.stiffness.abs().max(), "{d:e}");
}
