//! The immutable robot model: links, strain bases, stiffness, actuator and
//! sensor paths, quadrature, built once from a [`RobotSpec`] and validated.

use crate::basis::{BasisPoint, StrainBasis, COMPONENT_NAMES};
use crate::error::{Error, Result};
use crate::lie::Se3;
use crate::limits::{fmt_bytes, Limits};
use crate::quadrature::gauss_legendre_unit;
use crate::robot_file::{ArcLength, CalibrationSpec, RobotSpec};
use nalgebra::{DMatrix, Matrix3, Vector3, Vector6};
use std::collections::{BTreeMap, HashMap, HashSet};

/// Largest number of Magnus intervals per soft link.
pub const MAX_INTERVALS: usize = 4096;

/// Gauss points of a fourth-order Magnus step, relative to its width: `1/2 -+ sqrt(3)/6`.
pub const GAUSS2: [f64; 2] = [0.5 - 0.288_675_134_594_812_9, 0.5 + 0.288_675_134_594_812_9];

/// Gauss points of a sixth-order Magnus step, relative to its width:
/// `1/2 - sqrt(15)/10, 1/2, 1/2 + sqrt(15)/10`.
pub const GAUSS3: [f64; 3] = [0.5 - 0.387_298_334_620_741_7, 0.5, 0.5 + 0.387_298_334_620_741_7];

/// Largest number of Gauss points of a Magnus step.
pub const MAX_GAUSS: usize = 3;

/// The Magnus step of a soft link's intervals: the order of the kinematics'
/// discretisation and the Gauss points (and the lumped masses) of each interval.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum MagnusOrder {
    /// Fourth order, two Gauss points per interval (the step of the GVS papers).
    #[default]
    Fourth,
    /// Sixth order, three Gauss points per interval (the Blanes-Casas-Ros step):
    /// for a smooth strain field it needs far fewer intervals for the same error.
    Sixth,
}

impl MagnusOrder {
    /// The step of order `order` (4 or 6), if there is one.
    pub fn from_order(order: usize) -> Option<Self> {
        match order {
            4 => Some(Self::Fourth),
            6 => Some(Self::Sixth),
            _ => None,
        }
    }

    /// The order of the step's local error minus one (4 or 6).
    pub fn order(self) -> usize {
        match self {
            Self::Fourth => 4,
            Self::Sixth => 6,
        }
    }

    /// Gauss points relative to the step's width.
    pub fn nodes(self) -> &'static [f64] {
        match self {
            Self::Fourth => &GAUSS2,
            Self::Sixth => &GAUSS3,
        }
    }

    /// Gauss weights relative to the step's width (sum 1).
    pub fn weights(self) -> &'static [f64] {
        const W2: [f64; 2] = [0.5, 0.5];
        const W3: [f64; 3] = [5.0 / 18.0, 8.0 / 18.0, 5.0 / 18.0];
        match self {
            Self::Fourth => &W2,
            Self::Sixth => &W3,
        }
    }

    /// Number of Gauss points (2 or 3).
    pub fn points(self) -> usize {
        self.nodes().len()
    }
}

/// The basis at the Gauss points of `magnus` through `at` (relative position in
/// the step to basis values); unused trailing entries repeat the last point.
fn gauss_points(magnus: MagnusOrder, at: impl Fn(f64) -> BasisPoint) -> [BasisPoint; MAX_GAUSS] {
    let nodes = magnus.nodes();
    std::array::from_fn(|i| at(nodes[i.min(nodes.len() - 1)]))
}

/// A soft (deformable) link.
#[derive(Clone, Debug)]
pub struct SoftLink {
    /// Strain basis.
    pub basis: StrainBasis,
    /// First generalised coordinate of the link in the global `q`.
    pub dof_offset: usize,
    /// `Sigma = diag(GJ, EIy, EIz, EA, GAy, GAz)` of the bare section (N m^2, N).
    pub section_stiffness: [f64; 6],
    /// Mass per unit length, kg/m.
    pub mass_per_length: f64,
    /// Number of Magnus intervals.
    pub intervals: usize,
    /// The Magnus step of every interval.
    pub magnus: MagnusOrder,
}

/// A rigid link: `g_end = g_start exp(hat(twist))`.
#[derive(Clone, Debug)]
pub struct RigidLink {
    /// Constant twist over the whole link (`[0,0,0, L,0,0]` for a straight connector).
    pub twist: Vector6<f64>,
    /// Mass, kg, lumped at the middle.
    pub mass: f64,
}

/// Link kinds.
#[derive(Clone, Debug)]
pub enum LinkKind {
    /// Deformable, with strain coordinates.
    Soft(SoftLink),
    /// Rigid connector.
    Rigid(RigidLink),
}

/// One link of the serial chain.
#[derive(Clone, Debug)]
pub struct Link {
    /// Name from the robot file.
    pub name: String,
    /// Arc length of the link's start along the backbone, m.
    pub start: f64,
    /// Arc length of the link, m.
    pub length: f64,
    /// Soft or rigid.
    pub kind: LinkKind,
}

/// How an actuator or sensor is routed: its local offset `d(X)` from the backbone.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Routing {
    /// Constant offset `[0, r cos(theta), r sin(theta)]`.
    Straight {
        /// Radius, m.
        radius: f64,
        /// Angle from local y towards local z, rad.
        angle: f64,
    },
    /// Helix: the angle grows by `2 pi turns_per_m` per metre of arc length.
    Helical {
        /// Radius, m.
        radius: f64,
        /// Angle at arc length 0, rad.
        angle: f64,
        /// Turns per metre of arc length.
        turns_per_m: f64,
    },
}

impl Routing {
    /// Offset `d(X)` and its derivative `d'(X)` at backbone arc length `x`.
    pub fn offset(&self, x: f64) -> (Vector3<f64>, Vector3<f64>) {
        match *self {
            Routing::Straight { radius, angle } => {
                (Vector3::new(0.0, radius * angle.cos(), radius * angle.sin()), Vector3::zeros())
            }
            Routing::Helical { radius, angle, turns_per_m } => {
                let rate = 2.0 * std::f64::consts::PI * turns_per_m;
                let th = angle + rate * x;
                (
                    Vector3::new(0.0, radius * th.cos(), radius * th.sin()),
                    Vector3::new(0.0, -radius * rate * th.sin(), radius * rate * th.cos()),
                )
            }
        }
    }
}

/// A quadrature point of a length integral (M9).
#[derive(Clone, Copy, Debug)]
pub struct LengthPoint {
    /// Index of the soft link.
    pub link: usize,
    /// Basis values at the point.
    pub basis: BasisPoint,
    /// Quadrature weight, m.
    pub weight: f64,
    /// Local offset `d`, m.
    pub d: Vector3<f64>,
    /// `d'(X)`.
    pub d_prime: Vector3<f64>,
    /// `|t~(xi*)|` at the point.
    pub reference_norm: f64,
    /// Index into [`Model::length_slots`]: points of different paths at the same
    /// arc length share one strain evaluation.
    pub slot: usize,
}

/// A distinct quadrature location of the length integrals: (soft link, arc length, basis values).
#[derive(Clone, Copy, Debug)]
pub struct LengthSlot {
    /// Soft link index.
    pub link: usize,
    /// Arc length along the backbone, m.
    pub x: f64,
    /// Basis values there.
    pub basis: BasisPoint,
}

/// The quadrature of one actuator's or sensor's length integral.
#[derive(Clone, Debug, Default)]
pub struct LengthPath {
    /// Quadrature points over the span (only on soft links: rigid links do not stretch).
    pub points: Vec<LengthPoint>,
}

/// Whether an actuator's length or its tension is commanded.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Control {
    /// Length-controlled (push-pull rod): the length change is the input, the force an unknown.
    Length,
    /// Force-controlled (tendon): the tension is the input.
    Force,
}

/// An actuator.
#[derive(Clone, Debug)]
pub struct Actuator {
    /// Name.
    pub name: String,
    /// Length- or force-controlled.
    pub control: Control,
    /// Routing.
    pub routing: Routing,
    /// Start arc length, m.
    pub start: f64,
    /// End arc length, m.
    pub end: f64,
    /// Absolute length reading of the straight arm, m.
    pub nominal_length: f64,
    /// Bending stiffness `E_r I_r` the rod adds to the soft links it passes, N m^2.
    pub rod_bending_stiffness: f64,
    /// Length quadrature.
    pub path: LengthPath,
}

/// A stretch sensor piece.
#[derive(Clone, Debug)]
pub struct Sensor {
    /// Name.
    pub name: String,
    /// Soft link index.
    pub link: usize,
    /// Start arc length along the backbone, m.
    pub start: f64,
    /// End arc length along the backbone, m.
    pub end: f64,
    /// Routing.
    pub routing: Routing,
    /// Rest length of the sensor path, m.
    pub rest_length: f64,
    /// Calibration, if given.
    pub calibration: Option<CalibrationSpec>,
    /// Length quadrature.
    pub path: LengthPath,
}

/// A kinematic segment between two consecutive nodes of the chain.
#[derive(Clone, Copy, Debug)]
pub struct Segment {
    /// Link index.
    pub link: usize,
    /// Arc length at the segment start, m.
    pub x0: f64,
    /// Width, m.
    pub h: f64,
}

/// Where a point lies on the chain and how to reach it from its segment's start.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ChainPoint {
    /// Arc length, m.
    pub x: f64,
    /// Segment index.
    pub segment: usize,
    /// Offset from the segment start, m.
    pub a: f64,
    /// Basis values at the Gauss points of the partial step (soft segments;
    /// the first [`MagnusOrder::points`] of the link's step are used).
    pub b: [BasisPoint; MAX_GAUSS],
}

/// A lumped mass at a chain point.
#[derive(Clone, Copy, Debug)]
pub struct MassPoint {
    /// The point.
    pub point: ChainPoint,
    /// Mass, kg.
    pub mass: f64,
}

/// The immutable model. Build once; share between threads; pass with a
/// [`Workspace`](crate::workspace::Workspace) to the algorithms.
#[derive(Clone, Debug)]
pub struct Model {
    /// Robot name.
    pub name: String,
    /// Links from base to tip.
    pub links: Vec<Link>,
    /// Base pose in the global frame.
    pub base: Se3<f64>,
    /// Gravitational acceleration in the global frame, m/s^2.
    pub gravity: Vector3<f64>,
    /// Actuators in file order.
    pub actuators: Vec<Actuator>,
    /// Sensors in file order.
    pub sensors: Vec<Sensor>,
    /// Total number of generalised coordinates.
    pub n_dof: usize,
    /// Backbone arc length, m.
    pub length: f64,
    /// Generalised stiffness `K` (M5), n x n.
    pub stiffness: DMatrix<f64>,
    /// Kinematic segments in chain order.
    pub segments: Vec<Segment>,
    /// Basis values at the two Gauss points of every segment (soft segments).
    pub segment_basis: Vec<[BasisPoint; MAX_GAUSS]>,
    /// Distributed and lumped masses as point masses (soft-link Gauss points,
    /// rigid links, point masses), sorted by segment.
    pub mass_points: Vec<MassPoint>,
    /// For each segment, the range of `mass_points` on it.
    pub mass_ranges: Vec<(usize, usize)>,
    /// Distinct quadrature locations of all actuator and sensor paths.
    pub length_slots: Vec<LengthSlot>,
}

fn finite(key: &str, v: f64) -> Result<f64> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(Error::robot(key, format!("must be a finite number, got {v}")))
    }
}

fn positive(key: &str, v: f64) -> Result<f64> {
    finite(key, v)?;
    if v > 0.0 {
        Ok(v)
    } else {
        Err(Error::robot(key, format!("must be > 0, got {v}")))
    }
}

fn non_negative(key: &str, v: f64) -> Result<f64> {
    finite(key, v)?;
    if v >= 0.0 {
        Ok(v)
    } else {
        Err(Error::robot(key, format!("must be >= 0, got {v}")))
    }
}

/// Cowper's shear coefficient of a hollow circular section.
fn cowper_annulus(nu: f64, ri: f64, ro: f64) -> f64 {
    let m = ri / ro;
    let m2 = m * m;
    let a = (1.0 + m2) * (1.0 + m2);
    6.0 * (1.0 + nu) * a / ((7.0 + 6.0 * nu) * a + (20.0 + 12.0 * nu) * m2)
}

/// Largest magnitude of a derived quantity the solver multiplies further
/// (stiffness, gravity-load scale, offset radii and their squares): the solver
/// squares Jacobian entries (`J^T J`), so they must stay below `sqrt(f64::MAX)`
/// with room for sums over coordinates.
pub const SCALE_MAX: f64 = 1e150;

/// Smallest stiffness `K_ii` the solver can invert without underflow in `J^T J`.
pub const SCALE_MIN: f64 = 1e-150;

/// A number for messages: plain when moderate, scientific when tiny or huge.
fn num(v: f64) -> String {
    if v != 0.0 && v.is_finite() && !(1e-4..1e15).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// `Ok(v)` if derived quantity `v` is finite and within `[lo, SCALE_MAX]` in magnitude;
/// else a robot-file error at `key` naming `what` and `inputs`.
fn derived(key: &str, what: &str, v: f64, lo: f64, inputs: &str) -> Result<f64> {
    if v.is_finite() && v.abs() <= SCALE_MAX && (lo == 0.0 || v.abs() >= lo) {
        return Ok(v);
    }
    let range = if lo == 0.0 { format!("|x| <= {SCALE_MAX:e}") } else { format!("{lo:e} <= x <= {SCALE_MAX:e}") };
    let why = if !v.is_finite() {
        "overflows"
    } else if v.abs() > SCALE_MAX {
        "is too large for the solver"
    } else {
        "underflows"
    };
    Err(Error::robot(key, format!("{inputs}: derived {what} = {} {why} (allowed {range})", num(v))))
}

impl Model {
    /// The two-module rod-driven arm of the paper (the bundled robot file
    /// `robots/rdsr_2module.toml`: 18 DOF, 6 rods, 18 sensor pieces, hanging under
    /// gravity), built from [`crate::robots::rdsr_2module`] without parsing (so
    /// also without the `robot-file` feature; a test proves it equal to the file).
    pub fn paper() -> Self {
        Self::from_spec(&crate::robots::rdsr_2module()).expect("the bundled paper robot is valid")
    }

    /// Module 1 of the paper's arm alone (the bundled `robots/rdsr_1module.toml`:
    /// 9 DOF, rods 1-3, sensors S1-S9), built from [`crate::robots::rdsr_1module`].
    pub fn paper_1module() -> Self {
        Self::from_spec(&crate::robots::rdsr_1module()).expect("the bundled one-module robot is valid")
    }

    /// Parses and validates a robot file with the default [`Limits`].
    #[cfg(feature = "robot-file")]
    pub fn from_toml_str(text: &str) -> Result<Self> {
        Self::from_toml_str_with_limits(text, &Limits::default())
    }

    /// Parses and validates a robot file given as bytes read from `source`
    /// (a file name for messages): text that is not UTF-8 is a
    /// [`Error::RobotFile`] naming `source`, the byte offset and the line.
    #[cfg(feature = "robot-file")]
    pub fn from_toml_bytes_with_limits(bytes: &[u8], source: &str, limits: &Limits) -> Result<Self> {
        let text = std::str::from_utf8(bytes).map_err(|e| {
            let at = e.valid_up_to();
            let line = bytes[..at].iter().filter(|&&b| b == b'\n').count() + 1;
            Error::RobotFile {
                key: "<file>".into(),
                message: format!("{source}: not UTF-8 text: invalid byte 0x{:02x} at byte offset {at}", bytes[at]),
                line: Some(line),
            }
        })?;
        Self::from_toml_str_with_limits(text, limits)
    }

    /// Parses and validates a robot file, refusing one whose model would
    /// exceed `limits` (see [`crate::limits`]) before allocating it.
    #[cfg(feature = "robot-file")]
    pub fn from_toml_str_with_limits(text: &str, limits: &Limits) -> Result<Self> {
        let spec = RobotSpec::from_toml_str(text)?;
        Self::from_spec_with_limits(&spec, limits).map_err(|e| match e {
            Error::RobotFile { key, message, line: None } => {
                let line = line_of_key(text, &key);
                Error::RobotFile { key, message, line }
            }
            other => other,
        })
    }

    /// Validates a deserialised robot description and precomputes everything
    /// that does not depend on `q`, with the default [`Limits`].
    pub fn from_spec(spec: &RobotSpec) -> Result<Self> {
        Self::from_spec_with_limits(spec, &Limits::default())
    }

    /// [`Model::from_spec`] refusing a model that would exceed `limits`: the
    /// sizes are checked before `K`, the segments or the length quadrature are
    /// allocated. Every derived quantity (section properties, stiffness, masses,
    /// lengths, offsets, quadrature weights, rest lengths) is checked finite
    /// and, where the solver multiplies it further, within [`SCALE_MAX`].
    pub fn from_spec_with_limits(spec: &RobotSpec, limits: &Limits) -> Result<Self> {
        let disc = spec.discretization.clone();
        let default_intervals = disc.as_ref().and_then(|d| d.intervals).unwrap_or(8);
        let length_points = disc.as_ref().and_then(|d| d.length_points).unwrap_or(3);
        let magnus_order = disc.as_ref().and_then(|d| d.magnus_order).unwrap_or(4);
        let magnus = MagnusOrder::from_order(magnus_order).ok_or_else(|| {
            Error::robot("discretization.magnus_order", format!("must be 4 or 6, got {magnus_order}"))
        })?;
        if default_intervals == 0 || default_intervals > MAX_INTERVALS {
            return Err(Error::robot(
                "discretization.intervals",
                format!("must be in 1..={MAX_INTERVALS}, got {default_intervals}"),
            ));
        }
        if length_points == 0 || length_points > 32 {
            return Err(Error::robot(
                "discretization.length_points",
                format!("must be in 1..=32, got {length_points}"),
            ));
        }
        if spec.links.is_empty() {
            return Err(Error::robot("links", "the chain is empty: at least one link is required"));
        }
        let gravity = match spec.gravity {
            Some(g) => {
                for (i, v) in g.iter().enumerate() {
                    finite(&format!("gravity[{i}]"), *v)?;
                }
                Vector3::from(g)
            }
            None => Vector3::zeros(),
        };
        let base = match &spec.base {
            None => Se3::identity(),
            Some(b) => {
                let p = b.position.unwrap_or([0.0; 3]);
                for (i, v) in p.iter().enumerate() {
                    finite(&format!("base.position[{i}]"), *v)?;
                }
                let r = match b.rotation {
                    None => Matrix3::identity(),
                    Some(rows) => {
                        for (i, row) in rows.iter().enumerate() {
                            for (j, v) in row.iter().enumerate() {
                                finite(&format!("base.rotation[{i}][{j}]"), *v)?;
                            }
                        }
                        Matrix3::from_fn(|i, j| rows[i][j])
                    }
                };
                let orth = (r.transpose() * r - Matrix3::identity()).abs().max();
                let det = r.determinant();
                if orth > 1e-5 || det < 0.0 {
                    return Err(Error::robot(
                        "base.rotation",
                        format!(
                            "must be a rotation matrix (R^T R = I, det R = +1); got |R^T R - I| = {orth:.3e}, det R = {det:.6}"
                        ),
                    ));
                }
                // Rounded input: use the nearest rotation (polar factor).
                let r = if orth > 1e-12 {
                    nalgebra::Rotation3::from_matrix_eps(&r, 1e-15, 100, nalgebra::Rotation3::identity()).into_inner()
                } else {
                    r
                };
                Se3 { r, p: Vector3::from(p) }
            }
        };

        // Links.
        let mut links = Vec::with_capacity(spec.links.len());
        let mut link_index: HashMap<&str, usize> = HashMap::with_capacity(spec.links.len());
        let mut start = 0.0;
        let mut n_dof = 0usize;
        let mut n_segments = 0usize;
        // Lumped and distributed masses by source key, for the gravity-scale check.
        let mut mass_sources: Vec<(String, f64)> = Vec::new();
        for (i, ls) in spec.links.iter().enumerate() {
            let key = format!("links[{i}]");
            if link_index.insert(ls.name.as_str(), i).is_some() {
                return Err(Error::robot(format!("{key}.name"), format!("duplicate link name {:?}", ls.name)));
            }
            let length = positive(&format!("{key}.length"), ls.length)?;
            let kind = match ls.kind.as_str() {
                "soft" => {
                    for (field, set) in [("mass", ls.mass.is_some())] {
                        if set {
                            return Err(Error::robot(
                                format!("{key}.{field}"),
                                "only rigid links take `mass`; use section.density or mass_per_length",
                            ));
                        }
                    }
                    let mut orders = [None; 6];
                    let strain = ls.strain.as_ref().ok_or_else(|| {
                        Error::robot(format!("{key}.strain"), "a soft link needs strain orders, e.g. { bend_y = 3 }")
                    })?;
                    for (name, &order) in strain {
                        let c = COMPONENT_NAMES.iter().position(|n| n == name).ok_or_else(|| {
                            Error::robot(
                                format!("{key}.strain.{name}"),
                                format!("unknown strain component {name:?}; expected one of {COMPONENT_NAMES:?}"),
                            )
                        })?;
                        if order > crate::basis::MAX_ORDER {
                            return Err(Error::robot(
                                format!("{key}.strain.{name}"),
                                format!("order {order} above the maximum {}", crate::basis::MAX_ORDER),
                            ));
                        }
                        orders[c] = Some(order);
                    }
                    let basis = StrainBasis::new(orders);
                    if basis.n_dof() == 0 {
                        return Err(Error::robot(format!("{key}.strain"), "no active strain component"));
                    }
                    let (section_stiffness, mass_per_length) = match (&ls.section, &ls.stiffness) {
                        (Some(_), Some(_)) => {
                            return Err(Error::robot(
                                format!("{key}.stiffness"),
                                "give either `section` or `stiffness`, not both",
                            ))
                        }
                        (None, None) => {
                            return Err(Error::robot(
                                format!("{key}.section"),
                                "a soft link needs `section` (geometry + material) or `stiffness`",
                            ))
                        }
                        (Some(s), None) => {
                            let k = format!("{key}.section");
                            let ro = positive(&format!("{k}.outer_radius"), s.outer_radius)?;
                            let ri = non_negative(&format!("{k}.inner_radius"), s.inner_radius.unwrap_or(0.0))?;
                            if ri >= ro {
                                return Err(Error::robot(
                                    format!("{k}.inner_radius"),
                                    format!("must be below outer_radius {ro}, got {ri}"),
                                ));
                            }
                            let e = positive(&format!("{k}.youngs_modulus"), s.youngs_modulus)?;
                            let nu = finite(&format!("{k}.poisson_ratio"), s.poisson_ratio.unwrap_or(0.5))?;
                            if !(-1.0 < nu && nu <= 0.5) {
                                return Err(Error::robot(
                                    format!("{k}.poisson_ratio"),
                                    format!("must be in (-1, 0.5], got {nu}"),
                                ));
                            }
                            let g = match s.shear_modulus {
                                Some(g) => positive(&format!("{k}.shear_modulus"), g)?,
                                None => e / (2.0 * (1.0 + nu)),
                            };
                            let kappa = match s.shear_coefficient {
                                Some(kp) => positive(&format!("{k}.shear_coefficient"), kp)?,
                                None => cowper_annulus(nu, ri, ro),
                            };
                            let rho = non_negative(&format!("{k}.density"), s.density.unwrap_or(0.0))?;
                            let area = std::f64::consts::PI * (ro * ro - ri * ri);
                            let inertia = std::f64::consts::PI * (ro.powi(4) - ri.powi(4)) / 4.0;
                            let geom = format!("outer_radius = {}, inner_radius = {}", num(ro), num(ri));
                            let rk = format!("{k}.outer_radius");
                            derived(&rk, "area pi (r_o^2 - r_i^2)", area, f64::MIN_POSITIVE, &geom)?;
                            derived(&rk, "second moment pi (r_o^4 - r_i^4) / 4", inertia, f64::MIN_POSITIVE, &geom)?;
                            let sig = [
                                g * 2.0 * inertia,
                                e * inertia,
                                e * inertia,
                                e * area,
                                kappa * g * area,
                                kappa * g * area,
                            ];
                            let mat = format!(
                                "{geom}, youngs_modulus = {}, shear modulus G = {}, shear coefficient = {}",
                                num(e),
                                num(g),
                                num(kappa)
                            );
                            let mk = if s.shear_modulus.is_some() {
                                format!("{k}.shear_modulus")
                            } else {
                                format!("{k}.youngs_modulus")
                            };
                            for (c, (v, name)) in sig.iter().zip(["GJ", "EIy", "EIz", "EA", "GAy", "GAz"]).enumerate() {
                                let which =
                                    if c == 1 || c == 2 || c == 3 { format!("{k}.youngs_modulus") } else { mk.clone() };
                                derived(&which, &format!("section stiffness {name}"), *v, SCALE_MIN, &mat)?;
                            }
                            let mpl = derived(
                                &format!("{k}.density"),
                                "mass per length rho A",
                                rho * area,
                                0.0,
                                &format!("density = {}, {geom}", num(rho)),
                            )?;
                            (sig, mpl)
                        }
                        (None, Some(st)) => {
                            let k = format!("{key}.stiffness");
                            let vals = [
                                positive(&format!("{k}.GJ"), st.GJ)?,
                                positive(&format!("{k}.EIy"), st.EIy)?,
                                positive(&format!("{k}.EIz"), st.EIz)?,
                                positive(&format!("{k}.EA"), st.EA)?,
                                positive(&format!("{k}.GAy"), st.GAy)?,
                                positive(&format!("{k}.GAz"), st.GAz)?,
                            ];
                            for (v, name) in vals.iter().zip(["GJ", "EIy", "EIz", "EA", "GAy", "GAz"]) {
                                let sk = format!("{k}.{name}");
                                derived(
                                    &sk,
                                    &format!("section stiffness {name}"),
                                    *v,
                                    SCALE_MIN,
                                    &format!("{name} = {}", num(*v)),
                                )?;
                            }
                            let m = non_negative(&format!("{key}.mass_per_length"), ls.mass_per_length.unwrap_or(0.0))?;
                            (vals, m)
                        }
                    };
                    let mut section_stiffness = section_stiffness;
                    if let Some(sc) = &ls.stiffness_scale {
                        let k = format!("{key}.stiffness_scale");
                        let groups = [
                            ("torsion", sc.torsion, &[0usize][..]),
                            ("bending", sc.bending, &[1, 2][..]),
                            ("axial", sc.axial, &[3][..]),
                            ("shear", sc.shear, &[4, 5][..]),
                        ];
                        for (name, factor, comps) in groups {
                            let Some(f) = factor else { continue };
                            let f = positive(&format!("{k}.{name}"), f)?;
                            for &c in comps {
                                section_stiffness[c] = derived(
                                    &format!("{k}.{name}"),
                                    &format!(
                                        "scaled section stiffness {}",
                                        ["GJ", "EIy", "EIz", "EA", "GAy", "GAz"][c]
                                    ),
                                    section_stiffness[c] * f,
                                    SCALE_MIN,
                                    &format!("{name} = {}", num(f)),
                                )?;
                            }
                        }
                    }
                    if ls.section.is_some() && ls.mass_per_length.is_some() {
                        return Err(Error::robot(
                            format!("{key}.mass_per_length"),
                            "with `section`, the mass comes from section.density",
                        ));
                    }
                    let intervals = ls.intervals.unwrap_or(default_intervals);
                    if intervals == 0 || intervals > MAX_INTERVALS {
                        return Err(Error::robot(
                            format!("{key}.intervals"),
                            format!("must be in 1..={MAX_INTERVALS}, got {intervals}"),
                        ));
                    }
                    let mass_key = if ls.section.is_some() {
                        format!("{key}.section.density")
                    } else {
                        format!("{key}.mass_per_length")
                    };
                    let link_mass = derived(
                        &mass_key,
                        "link mass",
                        mass_per_length * length,
                        0.0,
                        &format!("mass per length = {} kg/m, length = {} m", num(mass_per_length), num(length)),
                    )?;
                    mass_sources.push((mass_key, link_mass));
                    let soft =
                        SoftLink { basis, dof_offset: n_dof, section_stiffness, mass_per_length, intervals, magnus };
                    n_dof += soft.basis.n_dof();
                    n_segments += intervals;
                    LinkKind::Soft(soft)
                }
                "rigid" => {
                    for (field, set) in [
                        ("strain", ls.strain.is_some()),
                        ("section", ls.section.is_some()),
                        ("stiffness", ls.stiffness.is_some()),
                        ("mass_per_length", ls.mass_per_length.is_some()),
                        ("intervals", ls.intervals.is_some()),
                        ("stiffness_scale", ls.stiffness_scale.is_some()),
                    ] {
                        if set {
                            return Err(Error::robot(format!("{key}.{field}"), "not allowed on a rigid link"));
                        }
                    }
                    let mass = non_negative(&format!("{key}.mass"), ls.mass.unwrap_or(0.0))?;
                    mass_sources.push((format!("{key}.mass"), mass));
                    n_segments += 1;
                    LinkKind::Rigid(RigidLink { twist: Vector6::new(0.0, 0.0, 0.0, length, 0.0, 0.0), mass })
                }
                other => {
                    return Err(Error::robot(
                        format!("{key}.type"),
                        format!("unknown link type {other:?}; expected \"soft\" or \"rigid\""),
                    ))
                }
            };
            links.push(Link { name: ls.name.clone(), start, length, kind });
            start += length;
            derived(
                &format!("{key}.length"),
                "backbone length to the link's end",
                start,
                0.0,
                &format!("length = {}", num(length)),
            )?;
            // The kinematic Jacobian of a point scales with L^2.
            derived(
                &format!("{key}.length"),
                "kinematic Jacobian scale L^2 (backbone length to the link's end, squared)",
                start * start,
                0.0,
                &format!("length = {}", num(length)),
            )?;
        }
        let total_length = start;
        if n_dof == 0 {
            return Err(Error::robot("links", "the chain has no soft link: nothing can deform"));
        }

        // Sizes, before anything of size n^2, segments or quadrature is allocated.
        check_dense_size(spec, n_dof, n_segments, limits)?;

        // Actuators and sensors: validated first, their quadrature sized and
        // checked against the limits, then built.
        let index = PathIndex::new(&links, total_length);
        let mut actuators: Vec<Actuator> = Vec::with_capacity(spec.actuators.len());
        let mut path_names: HashSet<&str> = HashSet::with_capacity(spec.actuators.len() + spec.sensors.len());
        let mut n_points = 0usize;
        for (i, a) in spec.actuators.iter().enumerate() {
            let key = format!("actuators[{i}]");
            if !path_names.insert(a.name.as_str()) {
                return Err(Error::robot(format!("{key}.name"), format!("duplicate actuator name {:?}", a.name)));
            }
            let control = match a.control.as_str() {
                "length" => Control::Length,
                "force" => Control::Force,
                other => {
                    return Err(Error::robot(
                        format!("{key}.control"),
                        format!("unknown control {other:?}; expected \"length\" or \"force\""),
                    ))
                }
            };
            let radius = non_negative(&format!("{key}.radius"), a.radius)?;
            let angle = finite(&format!("{key}.angle_deg"), a.angle_deg)?.to_radians();
            let s = non_negative(&format!("{key}.start"), a.start.unwrap_or(0.0))?;
            let e = finite(&format!("{key}.end"), a.end)?;
            if e <= s {
                return Err(Error::robot(format!("{key}.end"), format!("must be above start {s}, got {e}")));
            }
            if e > total_length * (1.0 + 1e-12) {
                return Err(Error::robot(
                    format!("{key}.end"),
                    format!("ends beyond the robot: {e} m > backbone length {} m", fmt_len(total_length)),
                ));
            }
            let e = e.min(total_length);
            let routing = match a.helix_turns_per_m {
                None => Routing::Straight { radius, angle },
                Some(t) => {
                    Routing::Helical { radius, angle, turns_per_m: finite(&format!("{key}.helix_turns_per_m"), t)? }
                }
            };
            check_routing(&key, &routing)?;
            let rod_bending_stiffness = match &a.rod {
                None => 0.0,
                Some(r) => {
                    let er = positive(&format!("{key}.rod.youngs_modulus"), r.youngs_modulus)?;
                    let rr = positive(&format!("{key}.rod.radius"), r.radius)?;
                    derived(
                        &format!("{key}.rod.youngs_modulus"),
                        "rod bending stiffness E_r pi r_r^4 / 4",
                        er * std::f64::consts::PI * rr.powi(4) / 4.0,
                        0.0,
                        &format!("youngs_modulus = {}, radius = {}", num(er), num(rr)),
                    )?
                }
            };
            let count = index.count_points(s, e, length_points);
            if count == 0 {
                return Err(rigid_only(&key, s, e));
            }
            n_points = n_points.saturating_add(count);
            let nominal_length = match a.nominal_length {
                Some(v) => positive(&format!("{key}.nominal_length"), v)?,
                None => e - s,
            };
            actuators.push(Actuator {
                name: a.name.clone(),
                control,
                routing,
                start: s,
                end: e,
                nominal_length,
                rod_bending_stiffness,
                path: LengthPath::default(),
            });
        }
        // Rods add to the bending stiffness of the links they pass (bounded
        // here by the sum over all rods).
        let rods: f64 = actuators.iter().map(|a| a.rod_bending_stiffness).sum();
        for (li, link) in links.iter().enumerate() {
            let LinkKind::Soft(soft) = &link.kind else { continue };
            derived(
                &format!("links[{li}]"),
                "bending stiffness of the section plus all rods",
                soft.section_stiffness[1].max(soft.section_stiffness[2]) + rods,
                0.0,
                &format!("section {} N m^2, rods {} N m^2", num(soft.section_stiffness[1]), num(rods)),
            )?;
        }

        let mut pending_sensors = Vec::with_capacity(spec.sensors.len());
        for (i, sp) in spec.sensors.iter().enumerate() {
            let key = format!("sensors[{i}]");
            if !path_names.insert(sp.name.as_str()) {
                return Err(Error::robot(format!("{key}.name"), format!("duplicate name {:?}", sp.name)));
            }
            let li = *link_index
                .get(sp.link.as_str())
                .ok_or_else(|| Error::robot(format!("{key}.link"), format!("no link named {:?}", sp.link)))?;
            let link = &links[li];
            if !matches!(link.kind, LinkKind::Soft(_)) {
                return Err(Error::robot(
                    format!("{key}.link"),
                    format!("link {:?} is rigid: sensors go on soft links", sp.link),
                ));
            }
            let s = non_negative(&format!("{key}.start"), sp.start)?;
            let e = finite(&format!("{key}.end"), sp.end)?;
            if e <= s {
                return Err(Error::robot(format!("{key}.end"), format!("must be above start {s}, got {e}")));
            }
            if e > link.length * (1.0 + 1e-12) {
                return Err(Error::robot(
                    format!("{key}.end"),
                    format!("interval [{s}, {e}] m lies outside link {:?} of length {} m", sp.link, link.length),
                ));
            }
            let radius = non_negative(&format!("{key}.radius"), sp.radius)?;
            let angle = finite(&format!("{key}.angle_deg"), sp.angle_deg)?.to_radians();
            let routing = Routing::Straight { radius, angle };
            check_routing(&key, &routing)?;
            if let Some(c) = &sp.calibration {
                finite(&format!("{key}.calibration.a"), c.a)?;
                finite(&format!("{key}.calibration.b"), c.b)?;
                finite(&format!("{key}.calibration.c"), c.c)?;
                if let Some(r0) = c.r0 {
                    positive(&format!("{key}.calibration.r0"), r0)?;
                }
            }
            let (gs, ge) = (link.start + s, link.start + e.min(link.length));
            n_points = n_points.saturating_add(index.count_points(gs, ge, length_points));
            pending_sensors.push((key, li, gs, ge, routing));
        }
        check_total_size(spec, n_dof, n_segments, n_points, limits)?;

        let mut slots = SlotTable::default();
        for (i, a) in actuators.iter_mut().enumerate() {
            a.path = length_path(&links, &index, a.routing, a.start, a.end, length_points, &mut slots);
            let key = format!("actuators[{i}]");
            if a.path.points.is_empty() {
                return Err(rigid_only(&key, a.start, a.end));
            }
            check_path(&key, &a.path)?;
        }
        let mut sensors: Vec<Sensor> = Vec::with_capacity(spec.sensors.len());
        for ((key, li, gs, ge, routing), sp) in pending_sensors.into_iter().zip(&spec.sensors) {
            let path = length_path(&links, &index, routing, gs, ge, length_points, &mut slots);
            check_path(&key, &path)?;
            let rest_length: f64 = path.points.iter().map(|p| p.weight * p.reference_norm).sum();
            derived(
                &format!("{key}.end"),
                "rest length",
                rest_length,
                f64::MIN_POSITIVE,
                &format!("span [{}, {}] m", num(gs), num(ge)),
            )?;
            sensors.push(Sensor {
                name: sp.name.clone(),
                link: li,
                start: gs,
                end: ge,
                routing,
                rest_length,
                calibration: sp.calibration,
                path,
            });
        }
        let length_slots = slots.slots;
        // Segments.
        let mut segments = Vec::new();
        let mut segment_basis = Vec::new();
        for (li, link) in links.iter().enumerate() {
            match &link.kind {
                LinkKind::Soft(s) => {
                    let h = link.length / s.intervals as f64;
                    for j in 0..s.intervals {
                        let x0 = link.start + j as f64 * h;
                        segments.push(Segment { link: li, x0, h });
                        let sl = |f: f64| BasisPoint::at((j as f64 + f) / s.intervals as f64);
                        segment_basis.push(gauss_points(s.magnus, sl));
                    }
                }
                LinkKind::Rigid(_) => {
                    segments.push(Segment { link: li, x0: link.start, h: link.length });
                    segment_basis.push([BasisPoint::at(0.0); MAX_GAUSS]);
                }
            }
        }

        let mut model = Model {
            name: spec.name.clone().unwrap_or_else(|| "robot".into()),
            links,
            base,
            gravity,
            actuators,
            sensors,
            n_dof,
            length: total_length,
            stiffness: DMatrix::zeros(n_dof, n_dof),
            segments,
            segment_basis,
            mass_points: Vec::new(),
            mass_ranges: Vec::new(),
            length_slots,
        };
        model.stiffness = model.assemble_stiffness();
        model.check_stiffness()?;

        // Mass points: the Gauss points of every soft segment, the middle of rigid links, point masses.
        let mut masses = Vec::new();
        for (si, seg) in model.segments.iter().enumerate() {
            match &model.links[seg.link].kind {
                LinkKind::Soft(s) => {
                    if s.mass_per_length > 0.0 {
                        masses.extend(model.segment_mass_points(si, s.mass_per_length));
                    }
                }
                LinkKind::Rigid(r) => {
                    if r.mass > 0.0 {
                        let point = model.locate_in_segment(si, seg.x0 + 0.5 * seg.h);
                        masses.push(MassPoint { point, mass: r.mass });
                    }
                }
            }
        }
        // Segment ends, running maximum: the first segment whose end reaches x
        // is the first whose running maximum does (what `locate` scans for).
        let mut reach = Vec::with_capacity(if spec.masses.is_empty() { 0 } else { model.segments.len() });
        if !spec.masses.is_empty() {
            let mut m = f64::NEG_INFINITY;
            for sg in &model.segments {
                m = m.max(sg.x0 + sg.h);
                reach.push(m);
            }
        }
        for (i, m) in spec.masses.iter().enumerate() {
            let key = format!("masses[{i}]");
            let mass = non_negative(&format!("{key}.mass"), m.mass)?;
            mass_sources.push((format!("{key}.mass"), mass));
            let x = match &m.at {
                ArcLength::Metres(x) => *x,
                ArcLength::Named(n) if n == "tip" => total_length,
                ArcLength::Named(n) => {
                    return Err(Error::robot(
                        format!("{key}.at"),
                        format!("expected an arc length in m or \"tip\", got {n:?}"),
                    ))
                }
            };
            let point = model.locate_sorted(&reach, x).ok_or_else(|| {
                Error::robot(
                    format!("{key}.at"),
                    format!("{x} m lies outside the backbone [0, {}] m", fmt_len(total_length)),
                )
            })?;
            masses.push(MassPoint { point, mass });
        }
        check_gravity_scale(&mass_sources, &model.gravity, total_length)?;
        masses.sort_by_key(|m| m.point.segment);
        let mut ranges = vec![(0, 0); model.segments.len()];
        let mut k = 0;
        for (si, r) in ranges.iter_mut().enumerate() {
            let s = k;
            while k < masses.len() && masses[k].point.segment == si {
                k += 1;
            }
            *r = (s, k);
        }
        model.mass_points = masses;
        model.mass_ranges = ranges;
        Ok(model)
    }

    /// [`Model::locate`] by bisection over `reach`, the running maximum of the
    /// segment ends; `None` off the backbone.
    fn locate_sorted(&self, reach: &[f64], x: f64) -> Option<ChainPoint> {
        let tol = 1e-12 * self.length.max(1.0);
        if !x.is_finite() || x < -tol || x > self.length + tol {
            return None;
        }
        let x = x.clamp(0.0, self.length);
        let si = reach.partition_point(|&r| x > r).min(self.segments.len() - 1);
        Some(self.locate_in_segment(si, x))
    }

    /// Every entry of `K` finite and its diagonal within [`SCALE_MIN`, `SCALE_MAX`].
    fn check_stiffness(&self) -> Result<()> {
        for (li, link) in self.links.iter().enumerate() {
            let LinkKind::Soft(s) = &link.kind else { continue };
            let n = s.basis.n_dof();
            let o = s.dof_offset;
            let inputs = format!(
                "length = {} m, section stiffness [GJ, EIy, EIz, EA, GAy, GAz] = [{}]",
                num(link.length),
                s.section_stiffness.iter().map(|v| num(*v)).collect::<Vec<_>>().join(", ")
            );
            for i in 0..n {
                derived(
                    &format!("links[{li}]"),
                    &format!("generalised stiffness K[{}][{}]", o + i, o + i),
                    self.stiffness[(o + i, o + i)],
                    SCALE_MIN,
                    &inputs,
                )?;
                for j in 0..n {
                    let v = self.stiffness[(o + i, o + j)];
                    if !v.is_finite() {
                        derived(&format!("links[{li}]"), &format!("K[{}][{}]", o + i, o + j), v, 0.0, &inputs)?;
                    }
                }
            }
        }
        Ok(())
    }

    /// Bending stiffness added by rods to soft link `li` at arc length `x`.
    fn rod_stiffness_at(&self, x: f64) -> f64 {
        self.actuators.iter().filter(|a| a.start <= x && x <= a.end).map(|a| a.rod_bending_stiffness).sum()
    }

    /// `Sigma(X)` of soft link `li` at arc length `x` (bare section + rods passing there).
    pub fn section_stiffness_at(&self, li: usize, x: f64) -> [f64; 6] {
        let LinkKind::Soft(s) = &self.links[li].kind else { return [0.0; 6] };
        let mut k = s.section_stiffness;
        let r = self.rod_stiffness_at(x);
        k[1] += r;
        k[2] += r;
        k
    }

    fn assemble_stiffness(&self) -> DMatrix<f64> {
        self.stiffness_with(
            |li| match &self.links[li].kind {
                LinkKind::Soft(s) => s.section_stiffness,
                LinkKind::Rigid(_) => [0.0; 6],
            },
            |k| self.actuators[k].rod_bending_stiffness,
        )
    }

    /// The generalised stiffness `K` (n x n) this model's bases and quadrature
    /// give for other section stiffnesses `section(link index)` (`[GJ, EIy,
    /// EIz, EA, GAy, GAz]`, N m^2 and N; asked for soft links only) and rod
    /// bending stiffnesses `rod(actuator index)` (N m^2). `K` is linear in
    /// both: with one entry set to 1 and all others 0 this is the derivative
    /// of `K` with respect to that entry (identification uses it).
    pub fn stiffness_with(&self, section: impl Fn(usize) -> [f64; 6], rod: impl Fn(usize) -> f64) -> DMatrix<f64> {
        let mut kmat = DMatrix::zeros(self.n_dof, self.n_dof);
        let rod_values: Vec<f64> = (0..self.actuators.len()).map(&rod).collect();
        let rods: Vec<(&Actuator, f64)> = self.actuators.iter().zip(rod_values).filter(|(_, r)| *r != 0.0).collect();
        for (li, link) in self.links.iter().enumerate() {
            let LinkKind::Soft(s) = &link.kind else { continue };
            let section_stiffness = section(li);
            // Split at rod ends inside the link so Sigma is constant on each piece.
            let mut cuts = vec![link.start, link.start + link.length];
            for a in &self.actuators {
                for c in [a.start, a.end] {
                    if c > link.start && c < link.start + link.length {
                        cuts.push(c);
                    }
                }
            }
            cuts.sort_by(|a, b| a.partial_cmp(b).unwrap());
            cuts.dedup_by(|a, b| (*a - *b).abs() < 1e-15);
            let max_order = s.basis.orders.iter().flatten().copied().max().unwrap_or(0);
            let (nodes, weights) = gauss_legendre_unit(max_order + 1);
            let n = s.basis.n_dof();
            // Columns grouped by strain component: only pairs of one component meet in Sigma.
            let mut groups: [Vec<usize>; 6] = Default::default();
            let probe = BasisPoint::at(0.5);
            for i in 0..n {
                groups[s.basis.column_entry(&probe, i).0].push(i);
            }
            let mut entries = vec![(0usize, 0.0f64); n];
            for piece in cuts.windows(2) {
                let (a, b) = (piece[0], piece[1]);
                // `section_stiffness_at` over the rods only (zero terms do not change the sum).
                let mid = 0.5 * (a + b);
                let r: f64 = rods.iter().filter(|(a, _)| a.start <= mid && mid <= a.end).map(|(_, r)| r).sum();
                let mut sig = section_stiffness;
                sig[1] += r;
                sig[2] += r;
                for (t, w) in nodes.iter().zip(&weights) {
                    let x = a + t * (b - a);
                    let bp = BasisPoint::at((x - link.start) / link.length);
                    for (i, e) in entries.iter_mut().enumerate() {
                        *e = s.basis.column_entry(&bp, i);
                    }
                    for g in &groups {
                        for &i in g {
                            let (ci, vi) = entries[i];
                            for &j in g {
                                let (_, vj) = entries[j];
                                kmat[(s.dof_offset + i, s.dof_offset + j)] += w * (b - a) * sig[ci] * vi * vj;
                            }
                        }
                    }
                }
            }
        }
        kmat
    }

    /// Finds the chain point at backbone arc length `x` (m).
    pub fn locate(&self, x: f64) -> Result<ChainPoint> {
        let tol = 1e-12 * self.length.max(1.0);
        if !x.is_finite() || x < -tol || x > self.length + tol {
            return Err(Error::arg(
                "at",
                format!("arc length {x} m lies outside the backbone [0, {}] m", fmt_len(self.length)),
            ));
        }
        let x = x.clamp(0.0, self.length);
        let mut si = self.segments.len() - 1;
        for (i, s) in self.segments.iter().enumerate() {
            if x <= s.x0 + s.h {
                si = i;
                break;
            }
        }
        Ok(self.locate_in_segment(si, x))
    }

    /// The chain point at `x` inside segment `si`.
    pub fn locate_in_segment(&self, si: usize, x: f64) -> ChainPoint {
        let seg = self.segments[si];
        let a = (x - seg.x0).clamp(0.0, seg.h);
        let link = &self.links[seg.link];
        let b = match &link.kind {
            LinkKind::Soft(s) => {
                gauss_points(s.magnus, |g: f64| BasisPoint::at(((seg.x0 + g * a) - link.start) / link.length))
            }
            LinkKind::Rigid(_) => [BasisPoint::at(0.0); MAX_GAUSS],
        };
        ChainPoint { x, segment: si, a, b }
    }

    /// The lumped masses of soft segment `si` for a distributed mass of
    /// `per_length` (kg/m, or any density per length): one at each Gauss point
    /// of the link's Magnus step, weighted by the Gauss weights.
    pub fn segment_mass_points(&self, si: usize, per_length: f64) -> Vec<MassPoint> {
        let seg = self.segments[si];
        let magnus = self.soft(seg.link).map_or(MagnusOrder::Fourth, |s| s.magnus);
        magnus
            .nodes()
            .iter()
            .zip(magnus.weights())
            .map(|(f, w)| MassPoint {
                point: self.locate_in_segment(si, seg.x0 + f * seg.h),
                mass: per_length * seg.h * w,
            })
            .collect()
    }

    /// The Magnus step of the model's soft links (one for all of them; the
    /// fourth-order step when there are none).
    pub fn magnus_order(&self) -> MagnusOrder {
        self.links
            .iter()
            .find_map(|l| match &l.kind {
                LinkKind::Soft(s) => Some(s.magnus),
                LinkKind::Rigid(_) => None,
            })
            .unwrap_or_default()
    }

    /// The soft link and its basis, if link `li` is soft.
    pub fn soft(&self, li: usize) -> Option<&SoftLink> {
        match &self.links[li].kind {
            LinkKind::Soft(s) => Some(s),
            LinkKind::Rigid(_) => None,
        }
    }

    /// Indices of the length-controlled actuators.
    pub fn length_controlled(&self) -> impl Iterator<Item = usize> + '_ {
        self.actuators.iter().enumerate().filter(|(_, a)| a.control == Control::Length).map(|(i, _)| i)
    }

    /// Number of length-controlled actuators.
    pub fn n_length_controlled(&self) -> usize {
        self.length_controlled().count()
    }

    /// Total mass of the robot, kg.
    pub fn total_mass(&self) -> f64 {
        self.mass_points.iter().map(|m| m.mass).sum()
    }
}

/// Soft links in chain order with their ends and interval counts, to find the
/// Magnus intervals a span `[s, e]` crosses without scanning the whole chain.
struct PathIndex {
    /// Indices of the soft links.
    soft: Vec<usize>,
    /// Start and end arc lengths of each soft link.
    starts: Vec<f64>,
    ends: Vec<f64>,
    /// Number of intervals and width of one.
    intervals: Vec<usize>,
    widths: Vec<f64>,
    /// `prefix[k]`: intervals of the soft links before the k-th.
    prefix: Vec<usize>,
    /// Slack covering the rounding of interval bounds, m.
    tol: f64,
}

impl PathIndex {
    fn new(links: &[Link], total_length: f64) -> Self {
        let mut ix = PathIndex {
            soft: Vec::new(),
            starts: Vec::new(),
            ends: Vec::new(),
            intervals: Vec::new(),
            widths: Vec::new(),
            prefix: vec![0],
            tol: 1e-12 * total_length.max(1.0),
        };
        for (li, link) in links.iter().enumerate() {
            let LinkKind::Soft(s) = &link.kind else { continue };
            ix.soft.push(li);
            ix.starts.push(link.start);
            ix.ends.push(link.start + link.length);
            ix.intervals.push(s.intervals);
            ix.widths.push(link.length / s.intervals as f64);
            ix.prefix.push(ix.prefix.last().unwrap() + s.intervals);
        }
        ix
    }

    /// Soft links (positions in `soft`) that may hold a piece of `[s, e]`:
    /// a superset of those where an interval overlaps the span.
    fn links_for(&self, s: f64, e: f64) -> std::ops::Range<usize> {
        let first = self.ends.partition_point(|&end| end + self.tol < s);
        let last = self.starts.partition_point(|&st| st - self.tol <= e);
        first..last.max(first)
    }

    /// Intervals `j` of soft link `k` that may overlap `[s, e]` (a superset,
    /// widened by one interval and the rounding slack on each side).
    fn intervals_for(&self, k: usize, s: f64, e: f64) -> std::ops::Range<usize> {
        let (st, h, n) = (self.starts[k], self.widths[k], self.intervals[k]);
        let lo = ((s - self.tol - st) / h).floor() - 1.0;
        let hi = ((e + self.tol - st) / h).floor() + 2.0;
        let clamp = |v: f64| {
            if v <= 0.0 {
                0
            } else if v >= n as f64 {
                n
            } else {
                v as usize
            }
        };
        let (lo, hi) = (clamp(lo), clamp(hi));
        lo..hi.max(lo)
    }

    /// An upper bound of the quadrature points of a path over `[s, e]` with
    /// `n` points per interval, in O(log links).
    fn count_points(&self, s: f64, e: f64, n: usize) -> usize {
        let r = self.links_for(s, e);
        let intervals = match r.len() {
            0 => 0,
            1 => self.intervals_for(r.start, s, e).len(),
            _ => {
                let (a, b) = (r.start, r.end - 1);
                self.intervals_for(a, s, e).len()
                    + self.intervals_for(b, s, e).len()
                    + (self.prefix[b] - self.prefix[a + 1])
            }
        };
        intervals.saturating_mul(n)
    }
}

/// The distinct quadrature locations, with an ordered index for finding the
/// first slot of a link within 1e-14 m of a point.
#[derive(Default)]
struct SlotTable {
    slots: Vec<LengthSlot>,
    index: BTreeMap<(usize, u64), usize>,
}

/// An order-preserving map of finite `f64` to `u64`.
fn ordered_bits(x: f64) -> u64 {
    let b = x.to_bits();
    if b >> 63 == 1 {
        !b
    } else {
        b | (1 << 63)
    }
}

impl SlotTable {
    /// The first-made slot of link `li` within 1e-14 m of `x`, made if there is none.
    fn slot(&mut self, li: usize, x: f64, basis: BasisPoint) -> usize {
        // Slots of a link lie more than 1e-14 m apart, so the window holds a few.
        let lo = (li, ordered_bits(x - 2e-14));
        let hi = (li, ordered_bits(x + 2e-14));
        let found = self.index.range(lo..=hi).map(|(_, &i)| i).filter(|&i| (self.slots[i].x - x).abs() <= 1e-14).min();
        match found {
            Some(i) => i,
            None => {
                self.slots.push(LengthSlot { link: li, x, basis });
                self.index.insert((li, ordered_bits(x)), self.slots.len() - 1);
                self.slots.len() - 1
            }
        }
    }
}

/// Quadrature of a length integral over backbone arc `[s, e]`: on every soft
/// link it crosses, `n` Gauss points on each of that link's Magnus intervals
/// within the span. Only the intervals near the span are visited; the points
/// are those of a scan over all intervals of all links.
fn length_path(
    links: &[Link],
    index: &PathIndex,
    routing: Routing,
    s: f64,
    e: f64,
    n: usize,
    slots: &mut SlotTable,
) -> LengthPath {
    let (nodes, weights) = gauss_legendre_unit(n);
    let mut points = Vec::with_capacity(index.count_points(s, e, n));
    for k in index.links_for(s, e) {
        let li = index.soft[k];
        let link = &links[li];
        let LinkKind::Soft(soft) = &link.kind else { continue };
        let h = link.length / soft.intervals as f64;
        for j in index.intervals_for(k, s, e) {
            let a = (link.start + j as f64 * h).max(s);
            let b = (link.start + (j + 1) as f64 * h).min(e);
            if b - a <= 1e-15 {
                continue;
            }
            for (t, w) in nodes.iter().zip(&weights) {
                let x = a + t * (b - a);
                let (d, d_prime) = routing.offset(x);
                let reference_norm = (Vector3::x() + d_prime).norm();
                let basis = BasisPoint::at((x - link.start) / link.length);
                let slot = slots.slot(li, x, basis);
                points.push(LengthPoint { link: li, slot, basis, weight: w * (b - a), d, d_prime, reference_norm });
            }
        }
    }
    LengthPath { points }
}

/// The error of an actuator whose span `[s, e]` holds no soft link.
fn rigid_only(key: &str, s: f64, e: f64) -> Error {
    Error::robot(
        format!("{key}.end"),
        format!("span [{s}, {e}] m lies on rigid links only: the actuator can neither stretch nor load the arm"),
    )
}

/// Offsets the solver multiplies: `r` and `r^2` (load per unit tension and its
/// geometric stiffness), and a helix's `d'` within [`SCALE_MAX`].
fn check_routing(key: &str, routing: &Routing) -> Result<()> {
    let (radius, rate) = match *routing {
        Routing::Straight { radius, .. } => (radius, 0.0),
        Routing::Helical { radius, turns_per_m, .. } => (radius, 2.0 * std::f64::consts::PI * turns_per_m),
    };
    let rk = format!("{key}.radius");
    let inputs = format!("radius = {}", num(radius));
    derived(&rk, "offset radius squared r^2 (geometric stiffness per unit tension)", radius * radius, 0.0, &inputs)?;
    if rate != 0.0 {
        let hk = format!("{key}.helix_turns_per_m");
        let inputs =
            format!("radius = {}, helix_turns_per_m = {}", num(radius), num(rate / (2.0 * std::f64::consts::PI)));
        derived(&hk, "helix rate 2 pi turns_per_m", rate, 0.0, &inputs)?;
        let dp = radius * rate;
        derived(&hk, "path slope |d'| = r 2 pi turns_per_m", dp, 0.0, &inputs)?;
        derived(&hk, "squared path slope |d'|^2", dp * dp, 0.0, &inputs)?;
    }
    Ok(())
}

/// Every quadrature weight, offset and reference norm of a path finite.
fn check_path(key: &str, path: &LengthPath) -> Result<()> {
    for (i, p) in path.points.iter().enumerate() {
        let ok = p.weight.is_finite()
            && p.weight >= 0.0
            && p.reference_norm.is_finite()
            && p.d.iter().chain(p.d_prime.iter()).all(|v| v.is_finite());
        if !ok {
            return Err(Error::robot(
                key,
                format!(
                    "derived quadrature point {i} is not finite: weight {}, offset [{}, {}, {}], |t*| {}",
                    num(p.weight),
                    num(p.d[0]),
                    num(p.d[1]),
                    num(p.d[2]),
                    num(p.reference_norm)
                ),
            ));
        }
    }
    Ok(())
}

/// The gravity load scale `m |g| L^2` (the Jacobian of a gravity load with
/// respect to the curvature coordinates) of every mass and of the total
/// within [`SCALE_MAX`].
fn check_gravity_scale(sources: &[(String, f64)], gravity: &Vector3<f64>, length: f64) -> Result<()> {
    let g = gravity.norm();
    let mut total = 0.0;
    for (key, m) in sources {
        total += m;
        let inputs = format!("mass {} kg, |gravity| {} m/s^2, backbone length {} m", num(*m), num(g), num(length));
        derived(key, "mass", *m, 0.0, &inputs)?;
        derived(key, "gravity load scale m |g| L^2", m * g * length * length, 0.0, &inputs)?;
    }
    let inputs = format!("total mass {} kg, |gravity| {} m/s^2, backbone length {} m", num(total), num(g), num(length));
    derived("gravity", "total mass", total, 0.0, &inputs)?;
    derived("gravity", "gravity load scale M |g| L^2 of the whole robot", total * g * length * length, 0.0, &inputs)?;
    Ok(())
}

/// Bytes of the dense matrices of a model with `n` coordinates and of its solver workspace.
fn dense_bytes(spec: &RobotSpec, n: usize) -> (u128, u128, u128, u128) {
    let n = n as u128;
    let n_length = spec.actuators.iter().filter(|a| a.control == "length").count() as u128;
    let paths = (spec.actuators.len() + spec.sensors.len()) as u128;
    let f = std::mem::size_of::<f64>() as u128;
    let m = n + n_length;
    let k = n * n * f;
    let solver = 4 * m * m * f;
    let gradients = n * paths * f;
    (k, solver, gradients, k + solver + gradients)
}

/// Bytes per kinematic segment: the segment and its basis values, up to two
/// mass points, the f64 and dual-number chain buffers and the load tangent.
fn segment_bytes() -> u128 {
    use crate::scalar::Dual;
    use std::mem::size_of;
    let chain = |se3: usize, v6: usize| 2 * se3 + 3 * v6;
    (size_of::<Segment>()
        + size_of::<[BasisPoint; 2]>()
        + 2 * size_of::<MassPoint>()
        + size_of::<(usize, usize)>()
        + chain(size_of::<Se3<f64>>(), size_of::<Vector6<f64>>())
        + chain(
            size_of::<Se3<Dual<{ crate::statics::CHUNK }>>>(),
            size_of::<Vector6<Dual<{ crate::statics::CHUNK }>>>(),
        )
        + size_of::<Vector6<f64>>()) as u128
}

/// Bytes per length-quadrature point, counting one slot (strain cache and index) per point.
fn point_bytes() -> u128 {
    use std::mem::size_of;
    (size_of::<LengthPoint>() + size_of::<LengthSlot>() + size_of::<Vector6<f64>>() + 48) as u128
}

/// Coordinates, segments and dense matrices within `limits`.
fn check_dense_size(spec: &RobotSpec, n: usize, segments: usize, limits: &Limits) -> Result<()> {
    let (k, solver, gradients, dense) = dense_bytes(spec, n);
    let what = || {
        format!(
            "the model needs {n} generalised coordinates: K {}, solver Jacobian and workspace matrices {}, path gradients {}",
            fmt_bytes(k),
            fmt_bytes(solver),
            fmt_bytes(gradients)
        )
    };
    if n > limits.max_dof {
        return Err(Error::robot("links", format!("{} (limit max_dof = {})", what(), limits.max_dof)));
    }
    let n_length = spec.actuators.iter().filter(|a| a.control == "length").count();
    if n.saturating_add(n_length) > limits.max_unknowns {
        return Err(Error::robot(
            "actuators",
            format!(
                "the solver needs {} unknowns ({n} coordinates + {n_length} length-controlled actuator forces), {} of Jacobian and workspace matrices (limit max_unknowns = {})",
                n + n_length,
                fmt_bytes(solver),
                limits.max_unknowns
            ),
        ));
    }
    if dense > limits.max_dense_bytes as u128 {
        return Err(Error::robot(
            "links",
            format!(
                "{}, dense total {} (limit max_dense_bytes = {})",
                what(),
                fmt_bytes(dense),
                limits.max_dense_bytes
            ),
        ));
    }
    if segments > limits.max_segments {
        return Err(Error::robot(
            "discretization.intervals",
            format!(
                "the chain needs {segments} kinematic segments (Magnus intervals plus rigid links), {} of buffers (limit max_segments = {})",
                fmt_bytes(segments as u128 * segment_bytes()),
                limits.max_segments
            ),
        ));
    }
    Ok(())
}

/// Length quadrature and the total estimate within `limits`.
fn check_total_size(spec: &RobotSpec, n: usize, segments: usize, points: usize, limits: &Limits) -> Result<()> {
    let quad = points as u128 * point_bytes();
    if points > limits.max_length_points {
        return Err(Error::robot(
            "discretization",
            format!(
                "the actuator and sensor paths need up to {points} length-quadrature points and slots ({}) (limit max_length_points = {})",
                fmt_bytes(quad),
                limits.max_length_points
            ),
        ));
    }
    let (_, _, _, dense) = dense_bytes(spec, n);
    let seg = segments as u128 * segment_bytes();
    let total = dense + seg + quad;
    if total > limits.max_bytes as u128 {
        return Err(Error::robot(
            "discretization",
            format!(
                "the model and its workspace need about {}: dense matrices {} ({n} coordinates), {segments} segments {}, up to {points} quadrature points {} (limit max_bytes = {})",
                fmt_bytes(total),
                fmt_bytes(dense),
                fmt_bytes(seg),
                fmt_bytes(quad),
                limits.max_bytes
            ),
        ));
    }
    Ok(())
}

/// The line (1-based) where key path `key` (e.g. `links[2].section.outer_radius`)
/// is written in `text`, found by scanning array-of-table headers and keys.
#[cfg(feature = "robot-file")]
fn line_of_key(text: &str, key: &str) -> Option<usize> {
    let mut parts = key.split('.');
    let first = parts.next()?;
    let rest: Vec<&str> = parts.collect();
    let (table, index) = match first.split_once('[') {
        Some((t, i)) => (t, i.trim_end_matches(']').split(']').next()?.parse::<usize>().ok()?),
        None => {
            // A top-level key or a plain table such as `base.rotation`.
            let (head, leaf) = match rest.last() {
                Some(l) => (Some(first), *l),
                None => (None, first),
            };
            let mut in_table = head.is_none();
            for (i, line) in text.lines().enumerate() {
                let t = line.trim_start();
                if t.starts_with('[') {
                    in_table = head.is_some_and(|h| t.trim_start_matches('[').starts_with(h));
                    continue;
                }
                let name = leaf.split('[').next().unwrap_or(leaf);
                if in_table && t.starts_with(name) && t[name.len()..].trim_start().starts_with('=') {
                    return Some(i + 1);
                }
                if let Some(h) = head {
                    if t.starts_with(h) && t.contains(name) {
                        return Some(i + 1);
                    }
                }
            }
            return None;
        }
    };
    let header = format!("[[{table}]]");
    let mut count = 0usize;
    let mut start = None;
    for (i, line) in text.lines().enumerate() {
        if line.trim() == header {
            if count == index {
                start = Some(i);
                break;
            }
            count += 1;
        }
    }
    let start = start?;
    let leaf = rest.first().map(|l| l.split('[').next().unwrap_or(l));
    for (i, line) in text.lines().enumerate().skip(start + 1) {
        let t = line.trim_start();
        if t.starts_with("[[") || (t.starts_with('[') && !t.starts_with(&format!("[{table}."))) {
            break;
        }
        match leaf {
            Some(l) if t.starts_with(l) && t[l.len()..].trim_start().starts_with(['=', '.']) => return Some(i + 1),
            Some(_) => {}
            None => return Some(start + 1),
        }
    }
    Some(start + 1)
}

/// A length for messages: rounded to 1e-9 m so sums print without float noise.
pub(crate) fn fmt_len(x: f64) -> f64 {
    (x * 1e9).round() / 1e9
}

#[cfg(feature = "robot-file")]
impl RobotSpec {
    /// Parses a robot file (TOML, unknown keys rejected) without validating it:
    /// a syntax or type error is an [`Error::RobotFile`] naming the key path and
    /// the line. [`Model::from_spec`] validates the result.
    pub fn from_toml_str(text: &str) -> Result<Self> {
        let de = toml::Deserializer::parse(text).map_err(|e| toml_error(text, "", &e))?;
        serde_path_to_error::deserialize(de).map_err(|e| {
            let mut key = e.path().to_string();
            let msg = e.inner().message();
            if let Some(field) = msg.strip_prefix("missing field `").and_then(|r| r.split('`').next()) {
                key = if key.is_empty() || key == "." { field.to_string() } else { format!("{key}.{field}") };
            }
            toml_error(text, &key, e.inner())
        })
    }
}

#[cfg(feature = "robot-file")]
fn toml_error(text: &str, key: &str, e: &toml::de::Error) -> Error {
    let line = e.span().map(|sp| text[..sp.start.min(text.len())].matches('\n').count() + 1);
    let key = if key.is_empty() || key == "." { "<file>".to_string() } else { key.to_string() };
    Error::RobotFile { key, message: e.message().to_string(), line }
}
