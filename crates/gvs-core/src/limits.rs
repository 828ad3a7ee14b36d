//! Size limits of a robot model, checked while a robot file is loaded and
//! before anything large is allocated.
//!
//! A robot file is a few kilobytes of text, but what it asks for grows fast:
//! the generalised stiffness `K` and the solver's dense matrices are quadratic
//! in the number of coordinates `n`, the kinematic buffers linear in the number
//! of Magnus intervals, the length quadrature linear in intervals x
//! `length_points` x paths. [`Model::from_toml_str_with_limits`](crate::Model::from_toml_str_with_limits)
//! refuses a file whose model would exceed a [`Limits`] with
//! [`Error::RobotFile`](crate::Error::RobotFile) stating what it would need.
//!
//! The defaults ([`Limits::default`]) admit every bundled robot at the finest
//! documented discretisation (`intervals = 4096`, `length_points = 32`) and
//! keep a model with its solver workspace under about 1 GiB.

/// Upper bounds on the size of a model (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Limits {
    /// Largest number of generalised coordinates `n` (default [`Limits::DEFAULT_MAX_DOF`] = 1024).
    pub max_dof: usize,
    /// Largest number of unknowns of the solver, `n + n_L` (coordinates plus
    /// forces of the length-controlled actuators): each Newton step factorises a
    /// dense (n + n_L)^2 matrix (default [`Limits::DEFAULT_MAX_UNKNOWNS`] = 1024).
    pub max_unknowns: usize,
    /// Largest number of kinematic segments: Magnus intervals of all soft links
    /// plus one per rigid link (default [`Limits::DEFAULT_MAX_SEGMENTS`] = 262 144).
    pub max_segments: usize,
    /// Largest number of length-quadrature points over all actuator and sensor
    /// paths; it also bounds the number of quadrature slots
    /// (default [`Limits::DEFAULT_MAX_LENGTH_POINTS`] = 4 194 304).
    pub max_length_points: usize,
    /// Largest size in bytes of the dense matrices of a model and its solver
    /// workspace: `K` (n x n), the Jacobian, normal matrix, damped copy and LU
    /// factor of the solver (four (n + n_L)^2, n_L the length-controlled
    /// actuators) and the actuator and sensor path gradients (n x (actuators +
    /// sensors)) (default [`Limits::DEFAULT_MAX_DENSE_BYTES`] = 128 MiB).
    pub max_dense_bytes: usize,
    /// Largest estimated size in bytes of the whole model and one solver
    /// workspace: the dense matrices plus the per-segment buffers (frames,
    /// strains, dual-number chain, mass points) and the length quadrature
    /// (default [`Limits::DEFAULT_MAX_BYTES`] = 1 GiB).
    pub max_bytes: usize,
}

impl Limits {
    /// Default of [`Limits::max_dof`].
    pub const DEFAULT_MAX_DOF: usize = 1024;
    /// Default of [`Limits::max_unknowns`].
    pub const DEFAULT_MAX_UNKNOWNS: usize = 1024;
    /// Default of [`Limits::max_segments`].
    pub const DEFAULT_MAX_SEGMENTS: usize = 1 << 18;
    /// Default of [`Limits::max_length_points`].
    pub const DEFAULT_MAX_LENGTH_POINTS: usize = 1 << 22;
    /// Default of [`Limits::max_dense_bytes`].
    pub const DEFAULT_MAX_DENSE_BYTES: usize = 128 << 20;
    /// Default of [`Limits::max_bytes`].
    pub const DEFAULT_MAX_BYTES: usize = 1 << 30;

    /// No limit at all (every field `usize::MAX`): for callers that size-check themselves.
    pub const UNLIMITED: Limits = Limits {
        max_dof: usize::MAX,
        max_unknowns: usize::MAX,
        max_segments: usize::MAX,
        max_length_points: usize::MAX,
        max_dense_bytes: usize::MAX,
        max_bytes: usize::MAX,
    };

    /// The names of the fields, as used by the Python binding's `limits` dictionary.
    pub const FIELD_NAMES: [&'static str; 6] =
        ["max_dof", "max_unknowns", "max_segments", "max_length_points", "max_dense_bytes", "max_bytes"];

    /// The value of field `name` (one of [`Limits::FIELD_NAMES`]).
    pub fn get(&self, name: &str) -> Option<usize> {
        Some(match name {
            "max_dof" => self.max_dof,
            "max_unknowns" => self.max_unknowns,
            "max_segments" => self.max_segments,
            "max_length_points" => self.max_length_points,
            "max_dense_bytes" => self.max_dense_bytes,
            "max_bytes" => self.max_bytes,
            _ => return None,
        })
    }

    /// Sets field `name` (one of [`Limits::FIELD_NAMES`]); `false` if there is no such field.
    pub fn set(&mut self, name: &str, value: usize) -> bool {
        match name {
            "max_dof" => self.max_dof = value,
            "max_unknowns" => self.max_unknowns = value,
            "max_segments" => self.max_segments = value,
            "max_length_points" => self.max_length_points = value,
            "max_dense_bytes" => self.max_dense_bytes = value,
            "max_bytes" => self.max_bytes = value,
            _ => return false,
        }
        true
    }
}

impl Default for Limits {
    fn default() -> Self {
        Self {
            max_dof: Self::DEFAULT_MAX_DOF,
            max_unknowns: Self::DEFAULT_MAX_UNKNOWNS,
            max_segments: Self::DEFAULT_MAX_SEGMENTS,
            max_length_points: Self::DEFAULT_MAX_LENGTH_POINTS,
            max_dense_bytes: Self::DEFAULT_MAX_DENSE_BYTES,
            max_bytes: Self::DEFAULT_MAX_BYTES,
        }
    }
}

/// A byte count for messages: `"2.95 GB (2949672960 bytes)"`.
pub(crate) fn fmt_bytes(b: u128) -> String {
    let (v, unit) = if b >= 1 << 30 {
        (b as f64 / (1u64 << 30) as f64, "GiB")
    } else if b >= 1 << 20 {
        (b as f64 / (1u64 << 20) as f64, "MiB")
    } else if b >= 1 << 10 {
        (b as f64 / 1024.0, "KiB")
    } else {
        return format!("{b} bytes");
    };
    format!("{v:.2} {unit} ({b} bytes)")
}
