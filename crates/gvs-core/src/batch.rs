//! Many forward solves or estimates at once, on every core (feature `parallel`).
//!
//! Each rayon worker holds its own [`Workspace`] (forward solves) or its own
//! [`Estimator`], forgotten before every sample ([`Estimator::forget`]), so that
//! every result is exactly the one-at-a-time call's: [`Model::solve`] with no
//! start for a forward problem, [`Estimator::estimate`] of a newly built
//! estimator with no start for a sample (a fresh estimator has no last good
//! estimate to restart from, which keeps each sample independent of the others
//! and of their order). Results come
//! back in input order, each with its own `Result`: one failed problem does not
//! stop the others.

use nalgebra::Vector3;
use rayon::prelude::*;

use crate::estimation::{Estimate, Estimator, EstimatorSettings};
use crate::{LoadSpec, Model, Result, SolveOptions, StaticSolution, Workspace};

/// One forward problem of a batch.
#[derive(Clone, Copy, Debug)]
pub struct SolveJob<'a> {
    /// Per actuator: length change (m) or tension (N), as [`Model::solve`].
    pub actuation: &'a [f64],
    /// Point loads, global frame.
    pub loads: &'a [LoadSpec],
    /// Gravity, m/s^2, global frame (`None`: the model's).
    pub gravity: Option<Vector3<f64>>,
}

impl Model {
    /// Solves every job from the straight arm (as [`Model::solve`] with no start),
    /// in parallel on rayon's pool; results in job order.
    pub fn solve_many(&self, jobs: &[SolveJob<'_>], opts: &SolveOptions) -> Vec<Result<StaticSolution>> {
        jobs.par_iter()
            .map_init(
                || Workspace::new(self),
                |ws, job| self.solve_with(ws, job.actuation, job.loads, job.gravity, None, opts),
            )
            .collect()
    }
}

/// Estimates every sample `(actuator lengths, sensor lengths)` (m) as a newly built
/// estimator with `settings` would, with no start, in parallel on rayon's pool;
/// results in sample order. A bad `settings` is the error of every sample.
pub fn estimate_many(
    model: &Model,
    settings: &EstimatorSettings,
    samples: &[(&[f64], &[f64])],
) -> Vec<Result<Estimate>> {
    samples
        .par_iter()
        .map_init(
            // One estimator per worker, forgotten before each sample: the same result
            // as a new estimator per sample, without rebuilding one for every sample.
            // Settings that an estimator refuses give each sample that error.
            || Estimator::new(model, settings.clone()).ok(),
            |est, &(a, s)| match est {
                Some(e) => {
                    e.forget();
                    e.estimate(a, s, None)
                }
                None => Estimator::new(model, settings.clone()).and_then(|mut e| e.estimate(a, s, None)),
            },
        )
        .collect()
}
