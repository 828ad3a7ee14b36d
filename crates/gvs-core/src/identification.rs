//! Model identification: the robot-file parameters that enter the equilibrium
//! (stiffness factors, rod moduli, densities, masses, rod nominal lengths), the
//! model they give, and per experiment sample the predicted measurements
//! (positions of body points, sensor length changes) with their exact
//! derivatives with respect to those parameters.
//!
//! The derivatives come from the implicit function theorem on the forward
//! problem `F(z, p) = 0`, `z = [q; u_L]`, `F = [K(p) q + B(q) u - Q_e(q, p);
//! y_L(q) - (reading - nominal_length(p))]`:
//! `dz/dp = -(dF/dz)^-1 dF/dp`, with `dF/dz` the solver's exact Jacobian at the
//! solution and `dF/dp` analytic, since every parameter enters linearly:
//!
//! - a stiffness factor or a rod modulus: `dF/dp = (dK/dp) q`, `dK/dp` the
//!   stiffness of the link's (or rod's) unit section ([`Model::stiffness_with`]);
//! - a density or a mass: `dF/dp = -Q_e^unit(q)`, the generalised gravity force
//!   of the unit masses the parameter scales (same kinematics, same quadrature);
//! - a rod's nominal length: `dF/dp = +1` in the row of its length target.
//!
//! A point's position is `p(X) = g(X).p`, `dp/dp_k = R(X) J_lin(X) dq/dp_k`
//! (`J_lin` the body-frame linear rows of the geometric Jacobian); a sensor's
//! length change `y_s`, `dy_s/dp_k = (dy_s/dq) dq/dp_k`.
//!
//! Measurement-side parameters (sensor gains and offsets, the pose of the
//! measuring device) do not enter the equilibrium and live with the fit
//! (the Python package `rdsr.identify`).

use crate::error::{Error, Result};
use crate::kinematics::{external_forces, forward, frame_at, jacobian_at, ChainBuffer};
use crate::linalg::DenseLu;
use crate::model::{ChainPoint, Control, LinkKind, MassPoint, Model};
use crate::robot_file::{ArcLength, RobotSpec};
use crate::solution::{LoadSpec, StaticSolution};
use crate::solver::{evaluate_system, SolveOptions, StaticsInput};
use crate::statics::sensor_jacobian;
use crate::workspace::Workspace;
use nalgebra::{DMatrix, Vector3};

/// A group of section-stiffness components scaled by one factor.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StiffnessGroup {
    /// `GJ`.
    Torsion,
    /// `EIy`, `EIz`.
    Bending,
    /// `EA`.
    Axial,
    /// `GAy`, `GAz`.
    Shear,
}

impl StiffnessGroup {
    /// Components `[GJ, EIy, EIz, EA, GAy, GAz]` of the group.
    pub fn components(self) -> &'static [usize] {
        match self {
            Self::Torsion => &[0],
            Self::Bending => &[1, 2],
            Self::Axial => &[3],
            Self::Shear => &[4, 5],
        }
    }

    /// The key in `stiffness_scale` (`"torsion"`, `"bending"`, `"axial"`, `"shear"`).
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Torsion => "torsion",
            Self::Bending => "bending",
            Self::Axial => "axial",
            Self::Shear => "shear",
        }
    }
}

/// One robot-file value a parameter sets.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Target {
    /// `links[link].stiffness_scale.<group>` (dimensionless, default 1).
    StiffnessScale {
        /// Soft link index.
        link: usize,
        /// Component group.
        group: StiffnessGroup,
    },
    /// `links[link].section.density` (kg/m^3), or `links[link].mass_per_length`
    /// (kg/m) of a link given by `stiffness`.
    Density {
        /// Soft link index.
        link: usize,
    },
    /// `links[link].mass` of a rigid link, kg.
    RigidMass {
        /// Rigid link index.
        link: usize,
    },
    /// `masses[index].mass`, kg.
    PointMass {
        /// Index into the file's `[[masses]]`.
        index: usize,
    },
    /// `actuators[actuator].rod.youngs_modulus`, Pa.
    RodModulus {
        /// Actuator index.
        actuator: usize,
    },
    /// `actuators[actuator].nominal_length`, m (the rod's zero offset).
    NominalLength {
        /// Length-controlled actuator index.
        actuator: usize,
    },
}

/// A fitted parameter: one value written to one or more targets (tied).
#[derive(Clone, Debug, PartialEq)]
pub struct Parameter {
    /// Name as given (`bending`, `bending.module1`, `density`, `nominal_length.rod1`, ...).
    pub name: String,
    /// The robot-file values it sets.
    pub targets: Vec<Target>,
    /// Unit of the value (`"1"`, `"kg/m^3"`, `"kg/m"`, `"kg"`, `"Pa"`, `"m"`).
    pub unit: &'static str,
}

impl Target {
    /// The key path of the target in the robot file (`links[0].stiffness_scale.bending`, ...).
    pub fn key(&self, spec: &RobotSpec) -> String {
        match *self {
            Target::StiffnessScale { link, group } => format!("links[{link}].stiffness_scale.{}", group.as_str()),
            Target::Density { link } => {
                if spec.links[link].section.is_some() {
                    format!("links[{link}].section.density")
                } else {
                    format!("links[{link}].mass_per_length")
                }
            }
            Target::RigidMass { link } => format!("links[{link}].mass"),
            Target::PointMass { index } => format!("masses[{index}].mass"),
            Target::RodModulus { actuator } => format!("actuators[{actuator}].rod.youngs_modulus"),
            Target::NominalLength { actuator } => format!("actuators[{actuator}].nominal_length"),
        }
    }

    /// The target's value in `spec` (with the file's defaults).
    pub fn get(&self, spec: &RobotSpec) -> f64 {
        match *self {
            Target::StiffnessScale { link, group } => {
                let s = spec.links[link].stiffness_scale.unwrap_or_default();
                match group {
                    StiffnessGroup::Torsion => s.torsion,
                    StiffnessGroup::Bending => s.bending,
                    StiffnessGroup::Axial => s.axial,
                    StiffnessGroup::Shear => s.shear,
                }
                .unwrap_or(1.0)
            }
            Target::Density { link } => {
                let l = &spec.links[link];
                match &l.section {
                    Some(s) => s.density.unwrap_or(0.0),
                    None => l.mass_per_length.unwrap_or(0.0),
                }
            }
            Target::RigidMass { link } => spec.links[link].mass.unwrap_or(0.0),
            Target::PointMass { index } => spec.masses[index].mass,
            Target::RodModulus { actuator } => spec.actuators[actuator].rod.as_ref().map_or(0.0, |r| r.youngs_modulus),
            Target::NominalLength { actuator } => {
                let a = &spec.actuators[actuator];
                a.nominal_length.unwrap_or(a.end - a.start.unwrap_or(0.0))
            }
        }
    }

    /// Sets the target's value in `spec`.
    pub fn set(&self, spec: &mut RobotSpec, v: f64) {
        match *self {
            Target::StiffnessScale { link, group } => {
                let s = spec.links[link].stiffness_scale.get_or_insert_with(Default::default);
                let slot = match group {
                    StiffnessGroup::Torsion => &mut s.torsion,
                    StiffnessGroup::Bending => &mut s.bending,
                    StiffnessGroup::Axial => &mut s.axial,
                    StiffnessGroup::Shear => &mut s.shear,
                };
                *slot = Some(v);
            }
            Target::Density { link } => {
                let l = &mut spec.links[link];
                match &mut l.section {
                    Some(s) => s.density = Some(v),
                    None => l.mass_per_length = Some(v),
                }
            }
            Target::RigidMass { link } => spec.links[link].mass = Some(v),
            Target::PointMass { index } => spec.masses[index].mass = v,
            Target::RodModulus { actuator } => {
                if let Some(r) = spec.actuators[actuator].rod.as_mut() {
                    r.youngs_modulus = v;
                }
            }
            Target::NominalLength { actuator } => spec.actuators[actuator].nominal_length = Some(v),
        }
    }
}

/// The parameter kinds accepted by [`Parameter::parse`].
pub const PARAMETER_KINDS: [&str; 9] =
    ["bending", "torsion", "axial", "shear", "density", "mass", "point_mass", "rod_modulus", "nominal_length"];

fn bad(name: &str, message: impl Into<String>) -> Error {
    Error::arg("fit", format!("parameter {name:?}: {}", message.into()))
}

impl Parameter {
    /// Parses a parameter name `KIND` or `KIND.TARGET` against `spec` (its
    /// model `model`, for the active strain components):
    ///
    /// - `bending`, `torsion`, `axial`, `shear` (`.LINK`): stiffness factor of one
    ///   soft link, or of all soft links whose basis has the group active, tied;
    /// - `density` (`.LINK`): section density (kg/m^3) or mass per length (kg/m);
    ///   untied only if the links' start values are equal;
    /// - `mass.LINK`: mass of a rigid link (kg); `point_mass.N`: `masses[N]` (kg);
    /// - `rod_modulus` (`.ACTUATOR`): Young's modulus of a rod (Pa), tied over all
    ///   rods with a `rod` table when no actuator is named;
    /// - `nominal_length.ACTUATOR`: a length-controlled rod's straight-arm reading (m).
    ///
    /// Errors ([`Error::InvalidArgument`] for `fit`): unknown kind or target, a
    /// target the kind does not apply to, a stiffness group no link has active
    /// (the data could not determine it), tied targets with different values.
    pub fn parse(spec: &RobotSpec, model: &Model, name: &str) -> Result<Self> {
        let (kind, target) = match name.split_once('.') {
            Some((k, t)) => (k, Some(t)),
            None => (name, None),
        };
        let link_index = |t: &str| -> Result<usize> {
            spec.links.iter().position(|l| l.name == t).ok_or_else(|| {
                let names: Vec<&str> = spec.links.iter().map(|l| l.name.as_str()).collect();
                bad(name, format!("no link {t:?}; links are {names:?}"))
            })
        };
        let actuator_index = |t: &str| -> Result<usize> {
            spec.actuators.iter().position(|a| a.name == t).ok_or_else(|| {
                let names: Vec<&str> = spec.actuators.iter().map(|a| a.name.as_str()).collect();
                bad(name, format!("no actuator {t:?}; actuators are {names:?}"))
            })
        };
        let soft_links: Vec<usize> = (0..spec.links.len()).filter(|&i| model.soft(i).is_some()).collect();
        let (targets, unit) = match kind {
            "bending" | "torsion" | "axial" | "shear" => {
                let group = match kind {
                    "bending" => StiffnessGroup::Bending,
                    "torsion" => StiffnessGroup::Torsion,
                    "axial" => StiffnessGroup::Axial,
                    _ => StiffnessGroup::Shear,
                };
                let active = |li: usize| {
                    model.soft(li).is_some_and(|s| group.components().iter().any(|&c| s.basis.orders[c].is_some()))
                };
                let links = match target {
                    Some(t) => {
                        let li = link_index(t)?;
                        if model.soft(li).is_none() {
                            return Err(bad(name, format!("link {t:?} is rigid: it has no section stiffness")));
                        }
                        if !active(li) {
                            return Err(bad(
                                name,
                                format!(
                                    "link {t:?} has no active {kind} strain in its basis: its {kind} stiffness \
                                     does not enter the model, so no data can determine it"
                                ),
                            ));
                        }
                        vec![li]
                    }
                    None => {
                        let ls: Vec<usize> = soft_links.iter().copied().filter(|&li| active(li)).collect();
                        if ls.is_empty() {
                            return Err(bad(
                                name,
                                format!(
                                    "no soft link has an active {kind} strain: the {kind} stiffness does not \
                                     enter the model, so no data can determine it"
                                ),
                            ));
                        }
                        ls
                    }
                };
                (links.into_iter().map(|link| Target::StiffnessScale { link, group }).collect::<Vec<_>>(), "1")
            }
            "density" => {
                let links = match target {
                    Some(t) => {
                        let li = link_index(t)?;
                        if model.soft(li).is_none() {
                            return Err(bad(name, format!("link {t:?} is rigid: fit its `mass` with mass.{t}")));
                        }
                        vec![li]
                    }
                    None => soft_links.clone(),
                };
                let by_section = spec.links[links[0]].section.is_some();
                if links.iter().any(|&l| spec.links[l].section.is_some() != by_section) {
                    return Err(bad(
                        name,
                        "some links give a section density (kg/m^3), others a mass_per_length (kg/m): \
                         name one link (density.LINK)",
                    ));
                }
                (
                    links.into_iter().map(|link| Target::Density { link }).collect(),
                    if by_section { "kg/m^3" } else { "kg/m" },
                )
            }
            "mass" => {
                let t = target.ok_or_else(|| bad(name, "name the rigid link: mass.LINK"))?;
                let li = link_index(t)?;
                if model.soft(li).is_some() {
                    return Err(bad(name, format!("link {t:?} is soft: fit its density with density.{t}")));
                }
                (vec![Target::RigidMass { link: li }], "kg")
            }
            "point_mass" => {
                let t = target.ok_or_else(|| bad(name, "name the mass by its index: point_mass.N"))?;
                let index: usize = t.parse().ok().filter(|&i| i < spec.masses.len()).ok_or_else(|| {
                    bad(name, format!("the file has {} [[masses]]; got index {t:?}", spec.masses.len()))
                })?;
                (vec![Target::PointMass { index }], "kg")
            }
            "rod_modulus" => {
                let acts = match target {
                    Some(t) => {
                        let k = actuator_index(t)?;
                        if spec.actuators[k].rod.is_none() {
                            return Err(bad(name, format!("actuator {t:?} has no `rod` table (no rod stiffness)")));
                        }
                        vec![k]
                    }
                    None => {
                        let ks: Vec<usize> =
                            (0..spec.actuators.len()).filter(|&k| spec.actuators[k].rod.is_some()).collect();
                        if ks.is_empty() {
                            return Err(bad(name, "no actuator has a `rod` table (no rod stiffness)"));
                        }
                        ks
                    }
                };
                (acts.into_iter().map(|actuator| Target::RodModulus { actuator }).collect(), "Pa")
            }
            "nominal_length" => {
                let t = target.ok_or_else(|| {
                    bad(name, "name the rod: nominal_length.ACTUATOR (nominal lengths differ, so they are not tied)")
                })?;
                let k = actuator_index(t)?;
                if model.actuators[k].control != Control::Length {
                    return Err(bad(name, format!("actuator {t:?} is force-controlled: it has no length reading")));
                }
                (vec![Target::NominalLength { actuator: k }], "m")
            }
            other => {
                return Err(bad(name, format!("unknown kind {other:?}; expected one of {PARAMETER_KINDS:?}")));
            }
        };
        let v0 = targets[0].get(spec);
        if let Some(t) = targets.iter().find(|t| t.get(spec) != v0) {
            return Err(bad(
                name,
                format!(
                    "tied targets start at different values ({} = {v0}, {} = {}): name one target",
                    targets[0].key(spec),
                    t.key(spec),
                    t.get(spec)
                ),
            ));
        }
        Ok(Parameter { name: name.to_string(), targets, unit })
    }
}

/// The identification problem's model side: a robot file and the parameters fitted in it.
#[derive(Clone, Debug)]
pub struct Identification {
    spec: RobotSpec,
    parameters: Vec<Parameter>,
}

/// How one target's parameter enters `F`.
#[derive(Clone, Debug)]
enum Entry {
    /// `dF_q = dK q`.
    Stiffness(DMatrix<f64>),
    /// `dF_q = -Q_e(q)` of these unit masses (a model with the same kinematics).
    Masses(Box<Model>),
    /// `dF = +1` in the length row of actuator `k`.
    Constraint(usize),
}

/// A model at given parameter values, with what the derivatives need.
#[derive(Clone, Debug)]
pub struct ParameterModel {
    /// The model built from the robot file with the values set.
    pub model: Model,
    entries: Vec<Vec<Entry>>,
}

/// One experiment sample: inputs and where positions are measured.
#[derive(Clone, Copy, Debug)]
pub struct Sample<'a> {
    /// Per actuator in model order: the absolute length reading (m) of a
    /// length-controlled actuator (the length change is reading minus the
    /// model's nominal length), the tension (N) of a force-controlled one.
    pub readings: &'a [f64],
    /// Known loads (global frame).
    pub loads: &'a [LoadSpec],
    /// Arc lengths (m) of the measured body points.
    pub points: &'a [f64],
}

/// The predicted measurements of a sample and their parameter derivatives.
#[derive(Clone, Debug)]
pub struct Prediction {
    /// The forward solution.
    pub solution: StaticSolution,
    /// Global positions of the measured points, m.
    pub points: Vec<Vector3<f64>>,
    /// Sensor length changes, m.
    pub sensor_lengths: Vec<f64>,
    /// `d(point positions)/d(parameters)`, `(3 points) x parameters`, row `3 i + c`
    /// = component c of point i (parameter units); empty without derivatives.
    pub point_derivatives: DMatrix<f64>,
    /// `d(sensor lengths)/d(parameters)`, `sensors x parameters`; empty without derivatives.
    pub sensor_derivatives: DMatrix<f64>,
}

impl Identification {
    /// Parses every name of `fit` ([`Parameter::parse`]); the same name twice,
    /// or two parameters setting one target, is an error.
    pub fn new(spec: RobotSpec, fit: &[String]) -> Result<Self> {
        let model = Model::from_spec(&spec)?;
        let mut parameters: Vec<Parameter> = Vec::with_capacity(fit.len());
        for name in fit {
            let p = Parameter::parse(&spec, &model, name)?;
            for q in &parameters {
                if let Some(t) = p.targets.iter().find(|t| q.targets.contains(t)) {
                    return Err(bad(name, format!("{} is already set by parameter {:?}", t.key(&spec), q.name)));
                }
            }
            parameters.push(p);
        }
        Ok(Self { spec, parameters })
    }

    /// The robot file the values are set in.
    pub fn spec(&self) -> &RobotSpec {
        &self.spec
    }

    /// The parameters in fit order.
    pub fn parameters(&self) -> &[Parameter] {
        &self.parameters
    }

    /// The parameters' values in the robot file.
    pub fn initial_values(&self) -> Vec<f64> {
        self.parameters.iter().map(|p| p.targets[0].get(&self.spec)).collect()
    }

    /// The robot file with the parameters set to `values`.
    pub fn spec_at(&self, values: &[f64]) -> Result<RobotSpec> {
        if values.len() != self.parameters.len() {
            return Err(Error::arg(
                "values",
                format!("expected {} values (one per parameter), got {}", self.parameters.len(), values.len()),
            ));
        }
        let mut spec = self.spec.clone();
        for (p, &v) in self.parameters.iter().zip(values) {
            if !v.is_finite() {
                return Err(Error::arg("values", format!("parameter {:?} is not finite: {v}", p.name)));
            }
            for t in &p.targets {
                t.set(&mut spec, v);
            }
        }
        Ok(spec)
    }

    /// The model at `values`, with the data of the parameter derivatives.
    /// Values the robot file refuses (a negative density, a zero stiffness
    /// factor, ...) are its [`Error::RobotFile`] naming the key.
    pub fn model_at(&self, values: &[f64]) -> Result<ParameterModel> {
        let spec = self.spec_at(values)?;
        let model = Model::from_spec(&spec)?;
        let entries = self
            .parameters
            .iter()
            .map(|p| p.targets.iter().map(|t| entry(&spec, &model, t)).collect::<Result<Vec<_>>>())
            .collect::<Result<Vec<_>>>()?;
        Ok(ParameterModel { model, entries })
    }
}

/// The model with `masses` as its only mass points (same kinematics).
fn with_masses(model: &Model, mut masses: Vec<MassPoint>) -> Model {
    let mut m = model.clone();
    masses.sort_by_key(|p| p.point.segment);
    let mut ranges = vec![(0, 0); m.segments.len()];
    let mut k = 0;
    for (si, r) in ranges.iter_mut().enumerate() {
        let s = k;
        while k < masses.len() && masses[k].point.segment == si {
            k += 1;
        }
        *r = (s, k);
    }
    m.mass_points = masses;
    m.mass_ranges = ranges;
    m
}

fn point_in_link(model: &Model, li: usize, x: f64) -> ChainPoint {
    let si = model.segments.iter().position(|s| s.link == li && x <= s.x0 + s.h + 1e-15).unwrap_or(0);
    model.locate_in_segment(si, x)
}

fn entry(spec: &RobotSpec, model: &Model, t: &Target) -> Result<Entry> {
    Ok(match *t {
        Target::StiffnessScale { link, group } => {
            let s = model.soft(link).expect("checked soft at parse");
            let scale = t.get(spec);
            let mut unit = [0.0; 6];
            for &c in group.components() {
                unit[c] = s.section_stiffness[c] / scale;
            }
            Entry::Stiffness(model.stiffness_with(|li| if li == link { unit } else { [0.0; 6] }, |_| 0.0))
        }
        Target::RodModulus { actuator } => {
            let r = spec.actuators[actuator].rod.as_ref().expect("checked rod at parse").radius;
            let per_modulus = std::f64::consts::PI * r.powi(4) / 4.0;
            Entry::Stiffness(model.stiffness_with(|_| [0.0; 6], |k| if k == actuator { per_modulus } else { 0.0 }))
        }
        Target::Density { link } => {
            let l = &spec.links[link];
            let per_value = match &l.section {
                Some(s) => {
                    let (ro, ri) = (s.outer_radius, s.inner_radius.unwrap_or(0.0));
                    std::f64::consts::PI * (ro * ro - ri * ri)
                }
                None => 1.0,
            };
            let mut masses = Vec::new();
            for (si, seg) in model.segments.iter().enumerate() {
                if seg.link == link {
                    masses.extend(model.segment_mass_points(si, per_value));
                }
            }
            Entry::Masses(Box::new(with_masses(model, masses)))
        }
        Target::RigidMass { link } => {
            let l = &model.links[link];
            debug_assert!(matches!(l.kind, LinkKind::Rigid(_)));
            let point = point_in_link(model, link, l.start + 0.5 * l.length);
            Entry::Masses(Box::new(with_masses(model, vec![MassPoint { point, mass: 1.0 }])))
        }
        Target::PointMass { index } => {
            let x = match &spec.masses[index].at {
                ArcLength::Metres(x) => *x,
                ArcLength::Named(_) => model.length,
            };
            let point = model.locate(x)?;
            Entry::Masses(Box::new(with_masses(model, vec![MassPoint { point, mass: 1.0 }])))
        }
        Target::NominalLength { actuator } => Entry::Constraint(actuator),
    })
}

impl ParameterModel {
    /// Solves `sample` (from `start` when given, else from the straight arm)
    /// and returns the predicted measurements, with their parameter
    /// derivatives when `derivatives` is set. A forward solve that does not
    /// converge is its [`Error::NotConverged`]; a singular Jacobian at the
    /// solution (a limit point) is an [`Error::InvalidArgument`] for `sample`.
    pub fn predict(
        &self,
        ws: &mut Workspace,
        sample: &Sample<'_>,
        start: Option<&StaticSolution>,
        opts: &SolveOptions,
        derivatives: bool,
    ) -> Result<Prediction> {
        let model = &self.model;
        if sample.readings.len() != model.actuators.len() {
            return Err(Error::arg(
                "readings",
                format!("expected {} values (one per actuator), got {}", model.actuators.len(), sample.readings.len()),
            ));
        }
        let actuation: Vec<f64> = model
            .actuators
            .iter()
            .zip(sample.readings)
            .map(|(a, &r)| if a.control == Control::Length { r - a.nominal_length } else { r })
            .collect();
        let mut chain = ChainBuffer::new(model);
        let located: Vec<ChainPoint> = sample.points.iter().map(|&x| model.locate(x)).collect::<Result<_>>()?;
        let solution = model.solve_with(ws, &actuation, sample.loads, None, start, opts)?;
        let q = &solution.q;
        forward(model, &mut chain, q);
        let points: Vec<Vector3<f64>> = located.iter().map(|p| frame_at(model, &chain, q, p).p).collect();
        let sensor_lengths = solution.sensor_lengths.clone();
        let np = self.entries.len();
        if !derivatives {
            return Ok(Prediction {
                solution,
                points,
                sensor_lengths,
                point_derivatives: DMatrix::zeros(0, 0),
                sensor_derivatives: DMatrix::zeros(0, 0),
            });
        }
        // The exact Jacobian of F at the solution (already the workspace's state).
        let resolved = solution.loads.clone();
        let input = StaticsInput { actuation: &actuation, loads: &resolved, gravity: solution.gravity };
        evaluate_system(model, ws, &input, true)?;
        let n = model.n_dof;
        let m = ws.z.len();
        let mut lu = DenseLu::new(m);
        if !lu.factor(&ws.jac) {
            return Err(Error::arg(
                "sample",
                "the forward Jacobian is singular at the solution (a limit or bifurcation point): no derivatives",
            ));
        }
        let mut dq = DMatrix::zeros(n, np);
        let mut col = vec![0.0; m];
        let mut qe = vec![0.0; n];
        for (j, entries) in self.entries.iter().enumerate() {
            col.iter_mut().for_each(|v| *v = 0.0);
            for e in entries {
                match e {
                    Entry::Stiffness(dk) => {
                        for (i, c) in col.iter_mut().enumerate().take(n) {
                            let mut s = 0.0;
                            for (k, qk) in q.iter().enumerate() {
                                s += dk[(i, k)] * qk;
                            }
                            *c += s;
                        }
                    }
                    Entry::Masses(unit) => {
                        external_forces(unit, &chain, q, &solution.gravity, &[], &mut qe);
                        for i in 0..n {
                            col[i] -= qe[i];
                        }
                    }
                    Entry::Constraint(k) => {
                        let l = ws.length_idx.iter().position(|i| i == k).expect("length-controlled");
                        col[n + l] += 1.0;
                    }
                }
            }
            // dz/dp = -J^-1 dF/dp.
            lu.solve_in_place(&mut col);
            for i in 0..n {
                dq[(i, j)] = -col[i];
            }
        }
        let mut point_derivatives = DMatrix::zeros(3 * located.len(), np);
        for (i, p) in located.iter().enumerate() {
            let (g, jac) = jacobian_at(model, &chain, q, p);
            let lin = g.r * jac.rows(3, 3);
            let d = lin * &dq;
            point_derivatives.rows_mut(3 * i, 3).copy_from(&d);
        }
        let sensor_derivatives = sensor_jacobian(model, q) * &dq;
        Ok(Prediction { solution, points, sensor_lengths, point_derivatives, sensor_derivatives })
    }

    /// [`ParameterModel::predict`] of every sample on rayon's pool (one
    /// workspace per worker), `starts[i]` the start of sample `i` (`starts`
    /// empty: all from the straight arm); results in sample order.
    #[cfg(feature = "parallel")]
    pub fn predict_many(
        &self,
        samples: &[Sample<'_>],
        starts: &[Option<StaticSolution>],
        opts: &SolveOptions,
        derivatives: bool,
    ) -> Vec<Result<Prediction>> {
        use rayon::prelude::*;
        samples
            .par_iter()
            .enumerate()
            .map_init(
                || Workspace::new(&self.model),
                |ws, (i, s)| {
                    let start = starts.get(i).and_then(|s| s.as_ref());
                    self.predict(ws, s, start, opts, derivatives)
                },
            )
            .collect()
    }
}
