//! Actuator commands for a desired tip position (inverse statics): the length
//! changes of the length-controlled actuators that bring a body point to a
//! target position under the given loads, by damped (Levenberg-Marquardt)
//! Gauss-Newton on the position error with the exact derivative
//! `dp/da = R J_lin(X) dq/da` (`dq/da` from the forward problem's Jacobian,
//! implicit-function theorem); in the redundant rod space each step also moves
//! towards `a_ref` (e.g. the previous command of a path) in the null space of
//! the task, so a path gets smooth commands with the least change.

use crate::error::{Error, Result};
use crate::kinematics::{forward, frame_at, jacobian_at, ChainBuffer, PointLoad};
use crate::model::{Control, Model};
use crate::solver::{evaluate_system, solve_statics, SolveOptions, StaticsInput};
use crate::workspace::Workspace;
use nalgebra::{DMatrix, DVector, Vector3};

/// Settings of [`command_for_position`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct InverseOptions {
    /// Position tolerance, m (default 1e-7).
    pub tolerance: f64,
    /// Iterations (default 50).
    pub max_iterations: usize,
    /// Forward-solve settings.
    pub forward: SolveOptions,
}

impl Default for InverseOptions {
    fn default() -> Self {
        Self { tolerance: 1e-7, max_iterations: 50, forward: SolveOptions::default() }
    }
}

/// The result of an inverse solve.
#[derive(Clone, Debug, PartialEq)]
pub struct InverseSolution {
    /// Actuation per actuator (force-controlled entries as given in `a_ref`).
    pub actuation: Vec<f64>,
    /// Reached position of the point, m (global).
    pub position: Vector3<f64>,
    /// `|position - target|`, m.
    pub error: f64,
    /// Iterations.
    pub iterations: usize,
    /// Whether `error <= tolerance` (a target outside the workspace ends at the nearest reachable point).
    pub converged: bool,
}

/// Length-controlled actuation that brings the point at arc length `x` to
/// `target` (global, m) under `loads` and `gravity`, starting from and
/// regularised towards `a_ref` (one value per actuator).
pub fn command_for_position(
    model: &Model,
    x: f64,
    target: Vector3<f64>,
    loads: &[PointLoad],
    gravity: Vector3<f64>,
    a_ref: &[f64],
    opts: &InverseOptions,
) -> Result<InverseSolution> {
    if a_ref.len() != model.actuators.len() {
        return Err(Error::arg("a_ref", format!("expected {} values, got {}", model.actuators.len(), a_ref.len())));
    }
    if target.iter().any(|v| !v.is_finite()) {
        return Err(Error::arg("target", format!("must be finite, got {:?}", target.as_slice())));
    }
    let point = model.locate(x)?;
    let free: Vec<usize> =
        model.actuators.iter().enumerate().filter(|(_, a)| a.control == Control::Length).map(|(i, _)| i).collect();
    if free.is_empty() {
        return Err(Error::arg("model", "no length-controlled actuator to command"));
    }
    let n = model.n_dof;
    let mut ws = Workspace::new(model);
    let mut chain = ChainBuffer::new(model);
    let mut a = a_ref.to_vec();
    let solve = |ws: &mut Workspace, a: &[f64], warm: bool| {
        let input = StaticsInput { actuation: a, loads, gravity };
        solve_statics(model, ws, &input, warm, &opts.forward)
    };
    let tip = |ws: &Workspace, chain: &mut ChainBuffer<f64>| {
        let q = ws.q().to_vec();
        forward(model, chain, &q);
        frame_at(model, chain, &q, &point).p
    };
    solve(&mut ws, &a, false)?;
    let mut pos = tip(&ws, &mut chain);
    let mu = 1e-12;
    let mut iterations = 0;
    while iterations < opts.max_iterations && (pos - target).norm() > opts.tolerance {
        iterations += 1;
        // dp/da_k = R J_lin dq/da_k with dq/da_k from Jac dz = e_{n + l}.
        let input = StaticsInput { actuation: &a, loads, gravity };
        evaluate_system(model, &mut ws, &input, true)?;
        if !ws.lu.factor(&ws.jac) {
            return Err(Error::arg("target", "the forward problem is singular on the way to this target"));
        }
        let q = ws.q().to_vec();
        forward(model, &mut chain, &q);
        let (g, j) = jacobian_at(model, &chain, &q, &point);
        let m = free.len();
        let mut jp = DMatrix::zeros(3, m);
        let mut rhs = vec![0.0; ws.z.len()];
        for (c_i, &k) in free.iter().enumerate() {
            let l = ws.length_idx.iter().position(|&i| i == k).expect("length-controlled");
            rhs.iter_mut().for_each(|v| *v = 0.0);
            rhs[n + l] = 1.0;
            ws.lu.solve_in_place(&mut rhs);
            let mut vb = Vector3::zeros();
            for i in 0..n {
                vb += Vector3::new(j[(3, i)], j[(4, i)], j[(5, i)]) * rhs[i];
            }
            let vg = g.r * vb;
            for r in 0..3 {
                jp[(r, c_i)] = vg[r];
            }
        }
        // Task step with the minimum change from a_ref in the null space:
        // da = J+ e + (I - J+ J)(a_ref - a), J+ = J^T (J J^T + mu I)^-1.
        let jt3 = jp.rows(0, 3).into_owned();
        let e = target - pos;
        let z_backup = ws.z.clone();
        let mut accepted = false;
        let jjt = &jt3 * jt3.transpose() + DMatrix::<f64>::identity(3, 3) * mu;
        let Some(inv) = jjt.try_inverse() else {
            break;
        };
        let pinv = jt3.transpose() * inv;
        let mut back = DVector::zeros(m);
        for (c_i, &k) in free.iter().enumerate() {
            back[c_i] = a_ref[k] - a[k];
        }
        let ev = DVector::from_column_slice(e.as_slice());
        let task = &pinv * &ev;
        let null = (DMatrix::<f64>::identity(m, m) - &pinv * &jt3) * back;
        // Full task step with the null-space pull, then without it, then shorter steps.
        for (alpha, beta) in [(1.0, 1.0), (1.0, 0.5), (1.0, 0.0), (0.5, 0.0), (0.25, 0.0), (0.125, 0.0), (0.0625, 0.0)]
        {
            let da = &task * alpha + &null * beta;
            let mut a_trial = a.clone();
            for (c_i, &k) in free.iter().enumerate() {
                a_trial[k] += da[c_i];
            }
            if solve(&mut ws, &a_trial, true).is_ok() {
                let p_trial = tip(&ws, &mut chain);
                if (p_trial - target).norm() < (pos - target).norm() {
                    a = a_trial;
                    pos = p_trial;
                    accepted = true;
                    break;
                }
            }
            ws.z.copy_from_slice(&z_backup);
        }
        if !accepted {
            break;
        }
    }
    let error = (pos - target).norm();
    Ok(InverseSolution { actuation: a, position: pos, error, iterations, converged: error <= opts.tolerance })
}
