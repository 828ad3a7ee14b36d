//! gvs-core's integration tests, one test binary with a module per subject
//! (one binary links faer, clarabel and nalgebra once instead of once per
//! file, which saves most of the suite's build time and disk). The allocation
//! test (`tests/no_alloc.rs`) stays a binary of its own: it installs a
//! counting global allocator.

mod common;

mod basis_choice;
#[cfg(feature = "parallel")]
mod batch;
mod derivative_blocks;
mod derivatives;
mod estimation;
mod estimation_status;
mod identification;
mod inverse;
mod newton_convergence;
mod paper_reference;
mod paper_robot;
mod physics;
mod planning;
mod quadrature_constants;
mod references;
mod robot_file;
mod robot_file_fuzz;
mod robot_file_limits;
mod sensitivity;
mod stable_branch;
mod tangent;
