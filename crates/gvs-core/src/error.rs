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
