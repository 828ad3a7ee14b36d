#![doc = include_str!("../README.md")]
#![warn(missing_docs)]

pub mod basis;
pub mod error;
pub mod kinematics;
pub mod lengths;
pub mod lie;
pub mod model;
pub mod quadrature;
pub mod robot_file;
pub mod scalar;

pub use error::{ConvergenceFailure, Error, Result};
pub use model::Model;
