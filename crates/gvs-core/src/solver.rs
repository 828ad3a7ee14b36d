//! The forward statics solver: unknowns `(q, u_L)` (coordinates and the forces
//! of the length-controlled actuators), equations (M8) and the length targets
//! `y_L(q) = y_L^target`, solved by Newton's method on the exact Jacobian
//! `[[K + d(Bu - Q_e)/dq, B_L], [B_L^T, 0]]` with a backtracking line search,
//! a Levenberg-Marquardt fallback where the Newton step fails, and load
//! continuation when the direct solve does not converge.

use crate::error::{ConvergenceFailure, Error, Result};
use crate::kinematics::PointLoad;
use crate::lengths::{add_gradient_with, length_change, length_change_with};
use crate::model::{Control, Model};
use crate::statics::{equilibrium_residual, tangent_stiffness};
use crate::workspace::Workspace;
use nalgebra::Vector3;
use std::time::Instant;

/// Settings of the forward solver, with documented defaults.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SolveOptions {
    /// Newton iterations per attempt (default 60).
    pub max_iterations: usize,
    /// Relative tolerance on the equilibrium residual, against the largest of
    /// `|K q|`, `|B u|`, `|Q_e|` (default 1e-10).
    pub tolerance: f64,
    /// Absolute tolerance on the length targets, m (default 1e-12).
    pub length_tolerance: f64,
    /// Wall-time cap of one solve, s (default 2).
    pub max_time_s: f64,
    /// Retry with load continuation when the direct solve fails (default true).
    pub continuation: bool,
    /// Largest number of continuation steps (default 200).
    pub max_continuation_steps: usize,
    /// Chord steps with the previous factorised Jacobian before full Newton on
    /// a warm start (default 8; 0 = always refresh the Jacobian).
    pub chord_steps: usize,
}

impl Default for SolveOptions {
    fn default() -> Self {
        Self {
            max_iterations: 60,
            tolerance: 1e-10,
            length_tolerance: 1e-12,
            max_time_s: 2.0,
            continuation: true,
            max_continuation_steps: 200,
            chord_steps: 8,
        }
    }
}

/// The inputs of a forward solve.
#[derive(Clone, Copy, Debug)]
pub struct StaticsInput<'a> {
    /// One value per actuator in model order: the length change (m) of a
    /// length-controlled actuator, the tension (N) of a force-controlled one.
    pub actuation: &'a [f64],
    /// Point loads (global frame).
    pub loads: &'a [PointLoad],
    /// Gravity in the global frame, m/s^2.
    pub gravity: Vector3<f64>,
}

/// Diagnostics of a converged solve.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SolveReport {
    /// Newton/LM iterations over all attempts and continuation steps.
    pub iterations: usize,
    /// Final scaled residual (max of the relative equilibrium residual and the
    /// length residual over the backbone length).
    pub residual_norm: f64,
    /// Continuation steps taken (0 when the direct solve converged).
    pub continuation_steps: usize,
    /// Wall time, s.
    pub elapsed_s: f64,
}

enum Attempt {
    Converged,
    Failed(&'static str),
}

/// Checks the inputs against the model.
pub fn check_input(model: &Model, input: &StaticsInput<'_>) -> Result<()> {
    if input.actuation.len() != model.actuators.len() {
        return Err(Error::arg(
            "actuation",
            format!("expected {} values (one per actuator), got {}", model.actuators.len(), input.actuation.len()),
        ));
    }
    if let Some(i) = input.actuation.iter().position(|v| !v.is_finite()) {
        return Err(Error::arg("actuation", format!("entry {i} is not finite: {}", input.actuation[i])));
    }
    if input.gravity.iter().any(|v| !v.is_finite()) {
        return Err(Error::arg("gravity", format!("must be finite, got {:?}", input.gravity.as_slice())));
    }
    for (i, l) in input.loads.iter().enumerate() {
        if l.force.iter().chain(l.moment.iter()).any(|v| !v.is_finite()) {
            return Err(Error::arg("loads", format!("load {i} has a non-finite force or moment")));
        }
    }
    Ok(())
}

/// Solves the forward statics into `ws` (read the result with
/// [`Workspace::q`] and [`Workspace::u`]). Starts from `ws`'s current state when
/// `warm` is true (a previous solution), else from the straight arm.
/// After the first call with a given number of loads, this allocates nothing
/// unless it fails.
pub fn solve_statics(
    model: &Model,
    ws: &mut Workspace,
    input: &StaticsInput<'_>,
    warm: bool,
    opts: &SolveOptions,
) -> Result<SolveReport> {
    check_input(model, input)?;
    let t0 = Instant::now();
    let mut iterations = 0;
    if !warm {
        ws.z.iter_mut().for_each(|v| *v = 0.0);
        ws.jacobian_factored = false;
    }
    ws.z_start.copy_from_slice(&ws.z);
    match newton(model, ws, input, 1.0, opts, &mut iterations, t0) {
        Attempt::Converged => {
            return Ok(SolveReport {
                iterations,
                residual_norm: ws.residual_norm,
                continuation_steps: 0,
                elapsed_s: t0.elapsed().as_secs_f64(),
            })
        }
        Attempt::Failed(reason) if !opts.continuation => return Err(failure(model, ws, reason, iterations, t0)),
        Attempt::Failed(_) => {}
    }
    // Load continuation from the straight, unloaded arm (the exact solution at lambda = 0).
    ws.z.iter_mut().for_each(|v| *v = 0.0);
    ws.jacobian_factored = false;
    let (mut lambda, mut dl) = (0.0f64, 0.25f64);
    let mut steps = 0;
    while lambda < 1.0 {
        if steps >= opts.max_continuation_steps {
            return Err(failure(model, ws, "continuation step limit reached", iterations, t0));
        }
        if t0.elapsed().as_secs_f64() > opts.max_time_s {
            return Err(failure(model, ws, "time limit reached", iterations, t0));
        }
        let target = (lambda + dl).min(1.0);
        ws.z_start.copy_from_slice(&ws.z);
        steps += 1;
        match newton(model, ws, input, target, opts, &mut iterations, t0) {
            Attempt::Converged => {
                lambda = target;
                dl = (dl * 1.5).min(0.5);
            }
            Attempt::Failed(reason) => {
                ws.z.copy_from_slice(&ws.z_start);
                dl *= 0.5;
                if dl < 1e-4 {
                    return Err(failure(model, ws, reason, iterations, t0));
                }
            }
        }
    }
    Ok(SolveReport {
        iterations,
        residual_norm: ws.residual_norm,
        continuation_steps: steps,
        elapsed_s: t0.elapsed().as_secs_f64(),
    })
}

fn failure(model: &Model, ws: &mut Workspace, reason: &str, iterations: usize, t0: Instant) -> Error {
    ws.expand_u(model);
    Error::NotConverged(Box::new(ConvergenceFailure {
        reason: reason.to_string(),
        iterations,
        residual_norm: ws.residual_norm,
        q: ws.z[..model.n_dof].to_vec(),
        u: ws.u.clone(),
        elapsed_s: t0.elapsed().as_secs_f64(),
    }))
}

/// Scaled loads for continuation parameter `lambda`.
fn scale_loads(ws: &mut Workspace, loads: &[PointLoad], lambda: f64) {
    ws.loads.clear();
    ws.loads.extend(loads.iter().map(|l| PointLoad {
        point: l.point,
        force: l.force * lambda,
        moment: l.moment * lambda,
    }));
}

/// Evaluates the residual at `ws.z` into `ws.residual`; returns (merit, converged).
fn evaluate(
    model: &Model,
    ws: &mut Workspace,
    input: &StaticsInput<'_>,
    lambda: f64,
    opts: &SolveOptions,
) -> (f64, bool) {
    let n = model.n_dof;
    ws.expand_u_scaled(model, input.actuation, lambda);
    let gravity = input.gravity * lambda;
    let (z, res, loads, buf, u) = (&ws.z, &mut ws.residual, &ws.loads, &mut ws.statics, &ws.u);
    equilibrium_residual(model, buf, &z[..n], u, &gravity, loads, &mut res[..n]);
    let mut scale = 0.0f64;
    for i in 0..n {
        scale = scale.max(buf.qe[i].abs()).max(buf.bu[i].abs()).max((res[i] - buf.bu[i] + buf.qe[i]).abs());
    }
    let mut eq_max = 0.0f64;
    for r in &res[..n] {
        eq_max = eq_max.max(r.abs());
    }
    let mut len_max = 0.0f64;
    for (l, &k) in ws.length_idx.iter().enumerate() {
        let r = length_change_with(model, &model.actuators[k].path, &z[..n], Some(&buf.slot_strains))
            - input.actuation[k] * lambda;
        res[n + l] = r;
        len_max = len_max.max(r.abs());
    }
    let floor = 1e-14 * ws.k_max;
    let rel = eq_max / (scale + floor);
    ws.residual_norm = rel.max(len_max / model.length);
    let converged = eq_max <= opts.tolerance * scale + floor && len_max <= opts.length_tolerance;
    let mut merit = 0.0;
    for r in &res[..n] {
        merit += r * r;
    }
    for r in &res[n..] {
        merit += (r * ws.length_row_scale).powi(2);
    }
    (merit, converged && rel.is_finite())
}

/// Assembles the full Jacobian at `ws.z` (after [`evaluate`] at the same point).
fn assemble_jacobian(model: &Model, ws: &mut Workspace, input: &StaticsInput<'_>, lambda: f64) {
    let n = model.n_dof;
    let gravity = input.gravity * lambda;
    let m = ws.z.len();
    for j in 0..m {
        for i in 0..m {
            ws.jac[(i, j)] = 0.0;
        }
    }
    tangent_stiffness(model, &mut ws.statics, &ws.z[..n], &ws.u, &gravity, &ws.loads, &mut ws.jac);
    for (l, &k) in ws.length_idx.iter().enumerate() {
        ws.col.iter_mut().for_each(|v| *v = 0.0);
        add_gradient_with(
            model,
            &model.actuators[k].path,
            &ws.z[..n],
            Some(&ws.statics.slot_strains),
            1.0,
            &mut ws.col,
        );
        for i in 0..n {
            ws.jac[(i, n + l)] = ws.col[i];
            ws.jac[(n + l, i)] = ws.col[i];
        }
    }
}

fn newton(
    model: &Model,
    ws: &mut Workspace,
    input: &StaticsInput<'_>,
    lambda: f64,
    opts: &SolveOptions,
    iterations: &mut usize,
    t0: Instant,
) -> Attempt {
    scale_loads(ws, input.loads, lambda);
    let m = ws.z.len();
    let (mut merit, mut converged) = evaluate(model, ws, input, lambda, opts);
    let mut lm_mu = 0.0f64;
    // Chord (modified Newton) steps with the factorised Jacobian of the previous
    // solve: a warm start near it converges in a few residual evaluations. Each
    // step must cut the merit by 4 or the chord is abandoned for full Newton.
    if ws.jacobian_factored && opts.chord_steps > 0 && !converged {
        let mut chord = 0;
        while !converged && chord < opts.chord_steps {
            *iterations += 1;
            chord += 1;
            for i in 0..m {
                ws.dz[i] = -ws.residual[i];
            }
            ws.lu.solve_in_place(&mut ws.dz);
            ws.z_trial.copy_from_slice(&ws.z);
            for i in 0..m {
                ws.z[i] += ws.dz[i];
            }
            let (mt, ct) = evaluate(model, ws, input, lambda, opts);
            if !(mt.is_finite() && (ct || mt <= 0.0625 * merit)) {
                std::mem::swap(&mut ws.z, &mut ws.z_trial);
                let (m0, c0) = evaluate(model, ws, input, lambda, opts);
                merit = m0;
                converged = c0;
                break;
            }
            merit = mt;
            converged = ct;
        }
    }
    for _ in 0..opts.max_iterations {
        if converged {
            return Attempt::Converged;
        }
        if !merit.is_finite() {
            return Attempt::Failed("residual is not finite");
        }
        if t0.elapsed().as_secs_f64() > opts.max_time_s {
            return Attempt::Failed("time limit reached");
        }
        *iterations += 1;
        assemble_jacobian(model, ws, input, lambda);
        // Newton step, then LM if the Newton step is unusable or does not descend.
        let mut accepted = false;
        ws.jacobian_factored = ws.lu.factor(&ws.jac);
        if ws.jacobian_factored {
            for i in 0..m {
                ws.dz[i] = -ws.residual[i];
            }
            ws.lu.solve_in_place(&mut ws.dz);
            let mut alpha = 1.0;
            for _ in 0..12 {
                for i in 0..m {
                    ws.z_trial[i] = ws.z[i] + alpha * ws.dz[i];
                }
                std::mem::swap(&mut ws.z, &mut ws.z_trial);
                let (mt, ct) = evaluate(model, ws, input, lambda, opts);
                if mt.is_finite() && (mt <= (1.0 - 1e-4 * alpha) * merit || ct) {
                    merit = mt;
                    converged = ct;
                    accepted = true;
                    break;
                }
                std::mem::swap(&mut ws.z, &mut ws.z_trial);
                alpha *= 0.5;
            }
        }
        if !accepted {
            // Levenberg-Marquardt on the row-scaled system (its factorisation replaces the Jacobian's).
            ws.jacobian_factored = false;
            evaluate(model, ws, input, lambda, opts);
            let n = model.n_dof;
            for i in 0..m {
                let s = if i < n { 1.0 } else { ws.length_row_scale };
                ws.rs[i] = s;
            }
            for j in 0..m {
                for i in 0..m {
                    let mut acc = 0.0;
                    for k in 0..m {
                        acc += ws.jac[(k, i)] * ws.jac[(k, j)] * ws.rs[k] * ws.rs[k];
                    }
                    ws.jtj[(i, j)] = acc;
                }
            }
            let mut dmax = 0.0f64;
            for i in 0..m {
                dmax = dmax.max(ws.jtj[(i, i)]);
            }
            if lm_mu == 0.0 {
                lm_mu = 1e-6;
            }
            let mut ok = false;
            for _ in 0..20 {
                for i in 0..m {
                    let mut g = 0.0;
                    for k in 0..m {
                        g += ws.jac[(k, i)] * ws.residual[k] * ws.rs[k] * ws.rs[k];
                    }
                    ws.dz[i] = -g;
                }
                for j in 0..m {
                    for i in 0..m {
                        ws.jtj_damped[(i, j)] = ws.jtj[(i, j)];
                    }
                    ws.jtj_damped[(j, j)] += lm_mu * (ws.jtj[(j, j)] + 1e-12 * dmax);
                }
                if ws.lu.factor(&ws.jtj_damped) {
                    ws.lu.solve_in_place(&mut ws.dz);
                    for i in 0..m {
                        ws.z_trial[i] = ws.z[i] + ws.dz[i];
                    }
                    std::mem::swap(&mut ws.z, &mut ws.z_trial);
                    let (mt, ct) = evaluate(model, ws, input, lambda, opts);
                    if mt.is_finite() && mt < merit {
                        merit = mt;
                        converged = ct;
                        lm_mu = (lm_mu * 0.3).max(1e-12);
                        ok = true;
                        break;
                    }
                    std::mem::swap(&mut ws.z, &mut ws.z_trial);
                }
                lm_mu *= 10.0;
                if lm_mu > 1e12 {
                    break;
                }
            }
            if !ok {
                evaluate(model, ws, input, lambda, opts);
                return Attempt::Failed("no descent step (Newton and Levenberg-Marquardt both failed)");
            }
        }
    }
    if converged {
        Attempt::Converged
    } else {
        Attempt::Failed("iteration limit reached")
    }
}

/// Length changes of all actuators (m) at coordinates `q`.
pub fn actuator_lengths(model: &Model, q: &[f64], out: &mut [f64]) {
    for (k, a) in model.actuators.iter().enumerate() {
        out[k] = length_change(model, &a.path, q);
    }
}

/// Length changes of all sensors (m) at coordinates `q`.
pub fn sensor_lengths(model: &Model, q: &[f64], out: &mut [f64]) {
    for (k, s) in model.sensors.iter().enumerate() {
        out[k] = length_change(model, &s.path, q);
    }
}

/// Whether actuator `k` is length-controlled.
pub fn is_length_controlled(model: &Model, k: usize) -> bool {
    model.actuators[k].control == Control::Length
}

/// Evaluates the full residual at the current `ws.z` (into `ws.residual`) and,
/// when `jacobian` is true, its exact Jacobian (into `ws.jac`), for the
/// unscaled inputs. Returns the scaled residual norm. Used by tests,
/// benchmarks and the estimators built on the forward problem.
pub fn evaluate_system(model: &Model, ws: &mut Workspace, input: &StaticsInput<'_>, jacobian: bool) -> Result<f64> {
    check_input(model, input)?;
    scale_loads(ws, input.loads, 1.0);
    evaluate(model, ws, input, 1.0, &SolveOptions::default());
    if jacobian {
        assemble_jacobian(model, ws, input, 1.0);
    }
    Ok(ws.residual_norm)
}
