//! The robot file: a TOML description of a continuum robot, deserialised into
//! [`RobotSpec`] (unknown keys rejected) and validated into a
//! [`Model`](crate::model::Model) by [`Model::from_spec`](crate::model::Model::from_spec).
//!
//! All quantities are SI (m, Pa, kg, N); angles are in degrees where the key
//! says `_deg`. Arc lengths `start`/`end` of actuators are measured along the
//! whole backbone from the base; those of sensors are measured within their
//! link.
//!
//! ```toml
//! name = "example"
//! gravity = [9.81, 0.0, 0.0]        # m/s^2 in the global (base) frame
//!
//! [base]                            # optional; identity when absent
//! position = [0.0, 0.0, 0.0]        # m
//! rotation = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]  # rows of R
//!
//! [discretization]                  # optional
//! intervals = 8                     # Magnus intervals per soft link
//! length_points = 3                 # Gauss points per actuator/sensor piece
//! magnus_order = 4                  # 4 (two Gauss points per interval) or 6 (three)
//!
//! [[links]]
//! name = "module1"
//! type = "soft"
//! length = 0.16
//! strain = { bend_y = 3, bend_z = 3, elongation = 0 }  # orders; absent = inactive
//! section = { outer_radius = 0.021, inner_radius = 0.0125, youngs_modulus = 110e3,
//!             poisson_ratio = 0.5, density = 1070.0 }
//! # or: stiffness = { GJ = .., EIy = .., EIz = .., EA = .., GAy = .., GAz = .. } and
//! #     mass_per_length = ..
//! # optional factors on that stiffness (e.g. fitted by `rdsr identify`), each default 1:
//! # stiffness_scale = { bending = 1.0, torsion = 1.0, axial = 1.0, shear = 1.0 }
//!
//! [[links]]
//! name = "connector"
//! type = "rigid"
//! length = 0.018
//! mass = 0.0                        # kg, lumped at the link's middle
//!
//! [[actuators]]
//! name = "rod1"
//! control = "length"                # or "force" (tendon tension commanded)
//! radius = 0.016
//! angle_deg = 90.0                  # from local y towards local z
//! start = 0.0
//! end = 0.16
//! nominal_length = 0.16             # absolute reading of the straight arm, m
//! rod = { youngs_modulus = 10e9, radius = 0.00065 }  # adds E_r I_r to bending
//! # helix_turns_per_m = 0.0         # optional helical routing
//!
//! [[sensors]]
//! name = "S1"
//! link = "module1"
//! start = 0.003
//! end = 0.047
//! radius = 0.021
//! angle_deg = 90.0
//! calibration = { a = -11.09, b = 3.6, c = -0.005 }  # strain = a x^2 + b x + c
//!
//! [[masses]]
//! at = 0.338                        # arc length, m, or "tip"
//! mass = 0.3                        # kg
//! ```

#[cfg(feature = "robot-file")]
use serde::Deserialize;
use std::collections::BTreeMap;

/// A whole robot file.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "robot-file", derive(Deserialize))]
#[cfg_attr(feature = "robot-file", serde(deny_unknown_fields))]
pub struct RobotSpec {
    /// Robot name.
    #[cfg_attr(feature = "robot-file", serde(default))]
    pub name: Option<String>,
    /// Free-form description.
    #[cfg_attr(feature = "robot-file", serde(default))]
    pub description: Option<String>,
    /// Gravitational acceleration in the global frame, m/s^2 (default zero).
    #[cfg_attr(feature = "robot-file", serde(default))]
    pub gravity: Option<[f64; 3]>,
    /// Base pose.
    #[cfg_attr(feature = "robot-file", serde(default))]
    pub base: Option<BaseSpec>,
    /// Discretisation settings.
    #[cfg_attr(feature = "robot-file", serde(default))]
    pub discretization: Option<DiscretizationSpec>,
    /// Links from base to tip.
    #[cfg_attr(feature = "robot-file", serde(default))]
    pub links: Vec<LinkSpec>,
    /// Actuators (rods or tendons).
    #[cfg_attr(feature = "robot-file", serde(default))]
    pub actuators: Vec<ActuatorSpec>,
    /// Stretch sensors.
    #[cfg_attr(feature = "robot-file", serde(default))]
    pub sensors: Vec<SensorSpec>,
    /// Point masses.
    #[cfg_attr(feature = "robot-file", serde(default))]
    pub masses: Vec<MassSpec>,
}

/// Base pose of the robot in the global frame.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "robot-file", derive(Deserialize))]
#[cfg_attr(feature = "robot-file", serde(deny_unknown_fields))]
pub struct BaseSpec {
    /// Origin, m.
    #[cfg_attr(feature = "robot-file", serde(default))]
    pub position: Option<[f64; 3]>,
    /// Rotation matrix, given by rows.
    #[cfg_attr(feature = "robot-file", serde(default))]
    pub rotation: Option<[[f64; 3]; 3]>,
}

/// Discretisation of the kinematics and of the length integrals.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "robot-file", derive(Deserialize))]
#[cfg_attr(feature = "robot-file", serde(deny_unknown_fields))]
pub struct DiscretizationSpec {
    /// Magnus intervals per soft link (default 8).
    #[cfg_attr(feature = "robot-file", serde(default))]
    pub intervals: Option<usize>,
    /// Gauss points per actuator or sensor piece within a link (default 3).
    #[cfg_attr(feature = "robot-file", serde(default))]
    pub length_points: Option<usize>,
    /// Order of the Magnus step of every soft interval: 4 (two Gauss points,
    /// the default) or 6 (three Gauss points).
    #[cfg_attr(feature = "robot-file", serde(default))]
    pub magnus_order: Option<usize>,
}

/// One link of the chain.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "robot-file", derive(Deserialize))]
#[cfg_attr(feature = "robot-file", serde(deny_unknown_fields))]
pub struct LinkSpec {
    /// Link name (unique).
    pub name: String,
    /// `"soft"` or `"rigid"`.
    #[cfg_attr(feature = "robot-file", serde(rename = "type"))]
    pub kind: String,
    /// Arc length, m.
    pub length: f64,
    /// Soft: strain orders per component name.
    #[cfg_attr(feature = "robot-file", serde(default))]
    pub strain: Option<BTreeMap<String, usize>>,
    /// Soft: cross-section geometry and material.
    #[cfg_attr(feature = "robot-file", serde(default))]
    pub section: Option<SectionSpec>,
    /// Soft: explicit stiffness instead of `section`.
    #[cfg_attr(feature = "robot-file", serde(default))]
    pub stiffness: Option<StiffnessSpec>,
    /// Soft with explicit stiffness: mass per unit length, kg/m.
    #[cfg_attr(feature = "robot-file", serde(default))]
    pub mass_per_length: Option<f64>,
    /// Soft: Magnus intervals of this link (overrides the default).
    #[cfg_attr(feature = "robot-file", serde(default))]
    pub intervals: Option<usize>,
    /// Rigid: mass, kg, lumped at the middle.
    #[cfg_attr(feature = "robot-file", serde(default))]
    pub mass: Option<f64>,
    /// Soft: factors on the section stiffness (from `section` or `stiffness`),
    /// e.g. fitted by identification; absent = all 1.
    #[cfg_attr(feature = "robot-file", serde(default))]
    pub stiffness_scale: Option<StiffnessScaleSpec>,
}

/// Dimensionless factors on a soft link's section stiffness, per group of
/// components (each default 1): they multiply the stiffness the `section` or
/// `stiffness` table gives, not the rods' contribution.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "robot-file", derive(Deserialize))]
#[cfg_attr(feature = "robot-file", serde(deny_unknown_fields))]
pub struct StiffnessScaleSpec {
    /// Factor on `GJ` (torsion).
    #[cfg_attr(feature = "robot-file", serde(default))]
    pub torsion: Option<f64>,
    /// Factor on `EIy` and `EIz` (bending).
    #[cfg_attr(feature = "robot-file", serde(default))]
    pub bending: Option<f64>,
    /// Factor on `EA` (elongation).
    #[cfg_attr(feature = "robot-file", serde(default))]
    pub axial: Option<f64>,
    /// Factor on `GAy` and `GAz` (shear).
    #[cfg_attr(feature = "robot-file", serde(default))]
    pub shear: Option<f64>,
}

/// Hollow (or solid, `inner_radius = 0`) circular section of an isotropic material.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "robot-file", derive(Deserialize))]
#[cfg_attr(feature = "robot-file", serde(deny_unknown_fields))]
pub struct SectionSpec {
    /// Outer radius, m.
    pub outer_radius: f64,
    /// Inner radius, m (default 0).
    #[cfg_attr(feature = "robot-file", serde(default))]
    pub inner_radius: Option<f64>,
    /// Young's modulus, Pa.
    pub youngs_modulus: f64,
    /// Poisson ratio (default 0.5, incompressible silicone).
    #[cfg_attr(feature = "robot-file", serde(default))]
    pub poisson_ratio: Option<f64>,
    /// Shear modulus, Pa (default E / (2 (1 + nu))).
    #[cfg_attr(feature = "robot-file", serde(default))]
    pub shear_modulus: Option<f64>,
    /// Timoshenko shear coefficient (default: Cowper's value for the annulus).
    #[cfg_attr(feature = "robot-file", serde(default))]
    pub shear_coefficient: Option<f64>,
    /// Density, kg/m^3 (default 0).
    #[cfg_attr(feature = "robot-file", serde(default))]
    pub density: Option<f64>,
}

/// Explicit diagonal stiffness `Sigma = diag(GJ, EIy, EIz, EA, GAy, GAz)`.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "robot-file", derive(Deserialize))]
#[cfg_attr(feature = "robot-file", serde(deny_unknown_fields))]
#[allow(non_snake_case)]
pub struct StiffnessSpec {
    /// Torsional stiffness, N m^2.
    pub GJ: f64,
    /// Bending stiffness about local y, N m^2.
    pub EIy: f64,
    /// Bending stiffness about local z, N m^2.
    pub EIz: f64,
    /// Axial stiffness, N.
    pub EA: f64,
    /// Shear stiffness along local y, N.
    pub GAy: f64,
    /// Shear stiffness along local z, N.
    pub GAz: f64,
}

/// An actuator: a push-pull rod or a tendon.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "robot-file", derive(Deserialize))]
#[cfg_attr(feature = "robot-file", serde(deny_unknown_fields))]
pub struct ActuatorSpec {
    /// Name (unique among actuators and sensors).
    pub name: String,
    /// `"length"` (length-controlled) or `"force"` (tension-controlled).
    pub control: String,
    /// Offset radius from the backbone, m.
    pub radius: f64,
    /// Offset angle from local y towards local z, degrees.
    pub angle_deg: f64,
    /// Start arc length along the backbone, m (default 0).
    #[cfg_attr(feature = "robot-file", serde(default))]
    pub start: Option<f64>,
    /// End arc length along the backbone, m.
    pub end: f64,
    /// Absolute length reading of the straight arm, m (default `end - start`).
    #[cfg_attr(feature = "robot-file", serde(default))]
    pub nominal_length: Option<f64>,
    /// Embedded rod stiffness added to the links it passes.
    #[cfg_attr(feature = "robot-file", serde(default))]
    pub rod: Option<RodSpec>,
    /// Helical routing: turns per metre of arc length (default 0 = straight).
    #[cfg_attr(feature = "robot-file", serde(default))]
    pub helix_turns_per_m: Option<f64>,
}

/// Bending stiffness of an embedded rod.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "robot-file", derive(Deserialize))]
#[cfg_attr(feature = "robot-file", serde(deny_unknown_fields))]
pub struct RodSpec {
    /// Young's modulus, Pa.
    pub youngs_modulus: f64,
    /// Rod radius, m.
    pub radius: f64,
}

/// A stretch sensor piece.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "robot-file", derive(Deserialize))]
#[cfg_attr(feature = "robot-file", serde(deny_unknown_fields))]
pub struct SensorSpec {
    /// Name (unique).
    pub name: String,
    /// Name of the soft link it lies on.
    pub link: String,
    /// Start arc length within the link, m.
    pub start: f64,
    /// End arc length within the link, m.
    pub end: f64,
    /// Offset radius, m.
    pub radius: f64,
    /// Offset angle from local y towards local z, degrees.
    pub angle_deg: f64,
    /// Calibration `strain = a x^2 + b x + c`, `x = (R - R0) / R0`.
    #[cfg_attr(feature = "robot-file", serde(default))]
    pub calibration: Option<CalibrationSpec>,
}

/// Quadratic resistance-to-strain calibration of a sensor.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "robot-file", derive(Deserialize))]
#[cfg_attr(feature = "robot-file", serde(deny_unknown_fields))]
pub struct CalibrationSpec {
    /// Quadratic coefficient.
    pub a: f64,
    /// Linear coefficient.
    pub b: f64,
    /// Constant.
    pub c: f64,
    /// Rest resistance R0, ohm (optional).
    #[cfg_attr(feature = "robot-file", serde(default))]
    pub r0: Option<f64>,
}

/// A point mass on the backbone.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "robot-file", derive(Deserialize))]
#[cfg_attr(feature = "robot-file", serde(deny_unknown_fields))]
pub struct MassSpec {
    /// Arc length, m, or the string "tip".
    pub at: ArcLength,
    /// Mass, kg.
    pub mass: f64,
}

/// An arc length given as metres or as `"tip"`.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "robot-file", derive(Deserialize))]
#[cfg_attr(feature = "robot-file", serde(untagged))]
pub enum ArcLength {
    /// Metres from the base.
    Metres(f64),
    /// A named point: only `"tip"` is known.
    Named(String),
}

/// A strain basis for every soft link of a robot file: the polynomial order of
/// each active strain component (absent = inactive, held at its reference
/// value), the Magnus intervals per link and the order of the Magnus step.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct BasisChoice {
    /// Order per component name (`torsion`, `bend_y`, `bend_z`, `elongation`,
    /// `shear_y`, `shear_z`).
    pub strain: BTreeMap<String, usize>,
    /// Magnus intervals per soft link.
    pub intervals: usize,
    /// Order of the Magnus step (4 or 6; see [`crate::model::MagnusOrder`]).
    pub magnus_order: usize,
}

impl BasisChoice {
    /// All six strain components at polynomial `order`, `intervals`
    /// fourth-order Magnus intervals per soft link.
    pub fn all_strains(order: usize, intervals: usize) -> Self {
        let strain = ["torsion", "bend_y", "bend_z", "elongation", "shear_y", "shear_z"]
            .iter()
            .map(|c| (c.to_string(), order))
            .collect();
        Self { strain, intervals, magnus_order: 4 }
    }

    /// The same basis with Magnus steps of order `magnus_order` (4 or 6).
    pub fn with_magnus_order(mut self, magnus_order: usize) -> Self {
        self.magnus_order = magnus_order;
        self
    }

    /// The "converged" preset of the bundled two-module robot: all six strains
    /// at order 7 with 8 sixth-order Magnus intervals per link, the smallest
    /// and cheapest basis that keeps the tip within 1 um and every sensor length
    /// within 1e-3 mm of a much richer one over the paper's configurations
    /// (chosen by `rdsr basis-study`; see docs/basis.md). Python's
    /// `rdsr.BASES["converged"]` is the same basis.
    pub fn bundled_converged() -> Self {
        Self::all_strains(7, 8).with_magnus_order(6)
    }
}

/// The robot file `text` with its basis replaced by `basis`: every soft link's
/// `strain` table set to `basis.strain` and its own `intervals` removed, and
/// `discretization.intervals` and `discretization.magnus_order` set to
/// `basis.intervals` and `basis.magnus_order`; everything else (links,
/// actuators, sensors, materials) unchanged. The result is TOML text (without
/// the original comments). Component names and orders are checked when a model
/// is built from it; a text that is not a TOML table is a
/// [`crate::Error::RobotFile`].
#[cfg(feature = "robot-file")]
pub fn with_basis(text: &str, basis: &BasisChoice) -> crate::Result<String> {
    let mut doc: toml::Table = text.parse().map_err(|e: toml::de::Error| crate::Error::robot("<file>", e.message()))?;
    let strain: toml::Table = basis.strain.iter().map(|(k, &v)| (k.clone(), toml::Value::Integer(v as i64))).collect();
    if let Some(toml::Value::Array(links)) = doc.get_mut("links") {
        for link in links.iter_mut() {
            if let toml::Value::Table(t) = link {
                if t.get("type").and_then(toml::Value::as_str) == Some("soft") {
                    t.insert("strain".into(), toml::Value::Table(strain.clone()));
                    t.remove("intervals");
                }
            }
        }
    }
    let disc = doc.entry("discretization").or_insert_with(|| toml::Value::Table(toml::Table::new()));
    let toml::Value::Table(disc) = disc else {
        return Err(crate::Error::robot("discretization", "expected a table"));
    };
    disc.insert("intervals".into(), toml::Value::Integer(basis.intervals as i64));
    disc.insert("magnus_order".into(), toml::Value::Integer(basis.magnus_order as i64));
    toml::to_string(&doc).map_err(|e| crate::Error::robot("<file>", e.to_string()))
}
