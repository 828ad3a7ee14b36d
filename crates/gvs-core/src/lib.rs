#![doc = include_str!("../README.md")]
#![warn(missing_docs)]

pub mod basis;
#[cfg(feature = "parallel")]
pub mod batch;
pub mod error;
pub mod estimation;
pub mod identification;
pub mod inverse;
pub mod kinematics;
pub mod lengths;
pub mod lie;
pub mod limits;
pub mod linalg;
pub mod model;
#[cfg(feature = "constrained")]
pub mod planning;
pub mod quadrature;
pub mod robot_file;
pub mod robots;
pub mod scalar;
pub mod sensitivity;
pub mod solution;
pub mod solver;
pub mod stability;
pub mod statics;
pub mod workspace;

/// The linear-algebra crate of the public API (vectors, matrices, rotations), so
/// that a user's code names the very version gvs-core was built with.
pub use nalgebra;

pub use error::{ConvergenceFailure, Error, Result};
pub use limits::Limits;
pub use model::Model;
pub use robot_file::RobotSpec;
pub use solution::{LoadSpec, StaticSolution};
pub use solver::{solve_statics, SolveOptions, SolveReport, StaticsInput};
pub use workspace::Workspace;
