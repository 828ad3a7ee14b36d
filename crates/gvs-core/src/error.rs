//! Typed errors of the engine.

use thiserror::Error;

/// Diagnostics of a solve that did not converge.
#[derive(Clone, Debug, PartialEq)]
pub struct ConvergenceFailure {
    /// Why the solver stopped.
    pub reason: String,
    /// Newton/LM iterations taken (all continuation steps together).
    pub iterations: usize,
    /// Scaled residual norm of the last iterate.
    pub residual_norm: f64,
    /// Last iterate of the generalised coordinates.
    pub q: Vec<f64>,
    /// Last iterate of all actuator forces, N (tension positive).
    pub u: Vec<f64>,
    /// Wall time spent, s.
    pub elapsed_s: f64,
}

/// Every error gvs-core returns.
#[derive(Clone, Debug, Error, PartialEq)]
#[non_exhaustive]
pub enum Error {
    /// The robot description is invalid.
    #[error("robot file: {key}: {message}{}", line.map(|l| format!(" (line {l})")).unwrap_or_default())]
    RobotFile {
        /// Key path, e.g. `links[0].length`.
        key: String,
        /// What is wrong, with the offending value.
        message: String,
        /// Line in the TOML text, where known.
        line: Option<usize>,
    },
    /// An argument of a call is invalid.
    #[error("invalid argument `{argument}`: {message}")]
    InvalidArgument {
        /// Argument name.
        argument: String,
        /// What is wrong, with the expected shape or range and the value.
        message: String,
    },
    /// The solver did not converge.
    #[error("solver did not converge: {} after {} iterations (residual {:.3e}, {:.3} s)", .0.reason, .0.iterations, .0.residual_norm, .0.elapsed_s)]
    NotConverged(Box<ConvergenceFailure>),
    /// An estimate did not reach a verified minimum (iteration limit, wall-time
    /// limit `max_time_s`, or no feasible step under the bounds); carries the last
    /// iterate as an estimate with status
    /// [`EstimateStatus::NotConverged`](crate::estimation::EstimateStatus::NotConverged).
    #[error(
        "estimator did not converge: {reason} after {} iterations (cost {:.3e}, {:.3} s)",
        .estimate.iterations, .estimate.cost, .estimate.elapsed_s
    )]
    EstimateNotConverged {
        /// Why the estimator stopped.
        reason: String,
        /// The last iterate (forces, shape, cost, diagnostics).
        estimate: Box<crate::estimation::Estimate>,
    },
    /// A planning target cannot be met inside the bounds
    /// ([`planning`](crate::planning)): the coordinates left off and the bounds
    /// that hold the nearest command.
    #[error(
        "target not reachable inside the bounds: {}; coordinates off: {}; active bounds: {} (error {:.3e} m)",
        .0.reason,
        if .0.coordinates.is_empty() { "none".to_string() } else { .0.coordinates.join(", ") },
        if .0.active_bounds.is_empty() { "none".to_string() } else { .0.active_bounds.join(", ") },
        .0.error
    )]
    Unreachable(Box<Unreachable>),
}

/// Why a planning target cannot be met (carried by [`Error::Unreachable`]).
#[derive(Clone, Debug, PartialEq)]
pub struct Unreachable {
    /// What stopped the solve.
    pub reason: String,
    /// The coordinates left off by more than the tolerance, with the miss
    /// (e.g. `"z (-3.1e-3 m)"`, `"tangent y (2.0e-2)"`).
    pub coordinates: Vec<String>,
    /// The bounds active at the nearest command, e.g. `"rod4 upper bound (length change 0.04 m)"`.
    pub active_bounds: Vec<String>,
    /// `|position - target|` at the nearest command, m.
    pub error: f64,
    /// The nearest command found (one per actuator).
    pub actuation: Vec<f64>,
    /// The position it reaches, m (global).
    pub position: nalgebra::Vector3<f64>,
}

impl Error {
    pub(crate) fn robot(key: impl Into<String>, message: impl Into<String>) -> Self {
        Error::RobotFile { key: key.into(), message: message.into(), line: None }
    }
    pub(crate) fn arg(argument: impl Into<String>, message: impl Into<String>) -> Self {
        Error::InvalidArgument { argument: argument.into(), message: message.into() }
    }
}

/// Result alias.
pub type Result<T, E = Error> = core::result::Result<T, E>;
