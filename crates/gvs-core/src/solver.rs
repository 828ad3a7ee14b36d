//! The forward statics solver: unknowns `(q, u_L)` (coordinates and the forces
//! of the length-controlled actuators), equations (M8) and the length targets
//! `y_L(q) = y_L^target`, solved by Newton's method on the exact Jacobian
//! `[[K + d(Bu - Q_e)/dq, B_L], [B_L^T, 0]]` with a backtracking line search
//! and a Levenberg-Marquardt fallback.
//!
//! An answer is returned only when it is a *stable* equilibrium *connected to
//! its start*:
//! - stable: the tangent stiffness is positive definite on the null space of
//!   the length constraints ([`crate::stability`]), tested on the exact tangent
//!   at the solution, or carried over from the tangent of the same attempt's
//!   last Newton iterate when that last step was small (below 1e-3 of the
//!   state), its a-posteriori contraction factor `theta = |J^-1 r(z_end)| /
//!   |last step|` (Deuflhard's monitor of affine-covariant Newton methods) is at
//!   most a quarter and the smallest eigenvalue there has a margin (above 1e-6
//!   of the largest). A warm start that converged by chord steps on an older
//!   tangent is always tested on the tangent at its solution (which also serves
//!   the next warm start's chord steps);
//! - connected: no Newton step may turn any section of the arm by more than
//!   [`SolveOptions::max_section_turn`]; a direct solve that does, that ends
//!   on an unstable equilibrium, or that stalls (four damped iterations in a
//!   row that did not halve the residual), is abandoned for a continuation in load and
//!   actuation from its start (the straight unloaded arm for a cold solve, the
//!   warm-start state and its inputs otherwise), with a tangent predictor and
//!   steps that turn no section by more than that bound and end stable.

use crate::error::{ConvergenceFailure, Error, Result};
use crate::kinematics::{external_forces, PointLoad};
use crate::lengths::length_change_with;
use crate::lie::Se3;
use crate::model::{Control, Model};
use crate::stability::projected_stiffness;
use crate::statics::{equilibrium_residual, tangent_stiffness};
use crate::workspace::Workspace;
use nalgebra::{Matrix3, Vector3, Vector6};
use std::time::Instant;

/// Largest number of Broyden-updated chord steps of one attempt (the steps
/// stored in the [`Workspace`]).
pub const MAX_BROYDEN_STEPS: usize = 16;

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
    /// With it, an attempt (the direct solve or a continuation corrector) is
    /// also given up after four damped iterations in a row that did not halve
    /// the residual; without it, attempts run to `max_iterations`.
    pub continuation: bool,
    /// Largest number of continuation steps (default 200).
    pub max_continuation_steps: usize,
    /// Chord steps (Broyden-updated, at most [`MAX_BROYDEN_STEPS`]) with the
    /// previous factorised Jacobian before full Newton on a warm start
    /// (default 8; 0 = always refresh the Jacobian).
    pub chord_steps: usize,
    /// Largest rotation of any section by one step, rad (default 0.5): a direct
    /// solve with a larger step continues in load from its start instead, and
    /// continuation steps are cut to it. `f64::INFINITY` turns the bound off.
    pub max_section_turn: f64,
    /// Return an unstable equilibrium (with [`SolveReport::stable`] false)
    /// instead of continuing or failing (default false; for studies of
    /// unstable branches only).
    pub accept_unstable: bool,
    /// Test the stability of the solution (default true). `false` skips the
    /// test (then [`SolveReport::stability_checked`] is false and `stable`
    /// says nothing): only for callers that test the final state themselves,
    /// as the estimator does on its exact reduced Jacobian.
    pub check_stability: bool,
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
            max_section_turn: 0.5,
            accept_unstable: false,
            check_stability: true,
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
    /// Whether the equilibrium is stable: the tangent stiffness is positive
    /// definite on the null space of the length constraints. Always true
    /// unless [`SolveOptions::accept_unstable`] is set.
    pub stable: bool,
    /// Smallest eigenvalue of that projected tangent stiffness (units of `K`),
    /// at the solution, or at the nearby iterate it was carried over from
    /// (see [`SolveReport::stability_inherited`]).
    pub min_projected_eigenvalue: f64,
    /// Largest eigenvalue magnitude of the projected tangent stiffness (its scale).
    pub max_projected_eigenvalue: f64,
    /// True when the stability test was carried over from the factorised
    /// tangent of the last iterate by the contraction bound (module docs);
    /// false when it was made on the tangent at the solution.
    pub stability_inherited: bool,
    /// Largest rotation of any section by one accepted step, rad.
    pub max_step_turn: f64,
    /// Whether the stability was tested ([`SolveOptions::check_stability`]).
    pub stability_checked: bool,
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

fn check_options(opts: &SolveOptions) -> Result<()> {
    if opts.max_section_turn.is_nan() || opts.max_section_turn <= 0.0 {
        return Err(Error::arg(
            "max_section_turn",
            format!("must be a positive angle in rad (or infinity), got {}", opts.max_section_turn),
        ));
    }
    if opts.tolerance.is_nan()
        || opts.tolerance <= 0.0
        || opts.length_tolerance.is_nan()
        || opts.length_tolerance <= 0.0
    {
        return Err(Error::arg(
            "tolerance",
            format!("tolerances must be positive, got {} and {}", opts.tolerance, opts.length_tolerance),
        ));
    }
    if opts.max_time_s.is_nan() || opts.max_time_s <= 0.0 {
        return Err(Error::arg("max_time_s", format!("must be a positive number of s, got {}", opts.max_time_s)));
    }
    Ok(())
}

/// Solves the forward statics into `ws` (read the result with
/// [`Workspace::q`] and [`Workspace::u`]). Starts from `ws`'s current state when
/// `warm` is true (a previous solution), else from the straight arm. Returns
/// only a stable equilibrium connected to the start (module docs); otherwise
/// [`Error::NotConverged`] with the reason and the last iterate.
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
    check_options(opts)?;
    let t0 = Instant::now();
    let mut iterations = 0;
    if !warm {
        ws.z.iter_mut().for_each(|v| *v = 0.0);
        ws.jacobian_factored = false;
        // The straight arm is the exact solution of zero actuation, no loads, no gravity.
        ws.prev_actuation.iter_mut().for_each(|v| *v = 0.0);
        ws.prev_loads.clear();
        ws.prev_gravity = Vector3::zeros();
        ws.has_prev_input = true;
    }
    ws.offset_mode = !ws.has_prev_input;
    ws.z_start.copy_from_slice(&ws.z);
    ws.max_step_turn = 0.0;
    ws.last_step = 0.0;
    ws.direct_turn = f64::NAN;
    let mut direct_failure = match newton(model, ws, input, 1.0, opts, &mut iterations, t0, true) {
        Attempt::Converged if !opts.check_stability => match check_finite(ws) {
            Ok(()) => return Ok(finish(model, ws, input, iterations, 0, t0, UNCHECKED)),
            Err(reason) => reason,
        },
        Attempt::Converged => match verify(model, ws, input, 1.0) {
            Ok(stab) if stab.0 || opts.accept_unstable => {
                return Ok(finish(model, ws, input, iterations, 0, t0, stab));
            }
            Ok(_) => "the direct solve ended on an unstable equilibrium",
            Err(reason) => reason,
        },
        Attempt::Failed(reason) => reason,
    };
    if !opts.continuation {
        if direct_failure == TURN_EXCEEDED {
            direct_failure = "a step turned a section by more than max_section_turn (continuation is off)";
        }
        return Err(failure(model, ws, direct_failure, iterations, t0));
    }
    continuation(model, ws, input, opts, &mut iterations, t0)
}

const TURN_EXCEEDED: &str = "a step turned a section by more than max_section_turn";
const STALLED: &str = "Newton stalled (damped steps that did not halve the residual, several in a row)";
/// Damped iterations in a row without halving the residual after which an
/// attempt that a continuation can replace is given up.
const STALL_ITERATIONS: usize = 4;

/// Load and actuation continuation from `ws.z_start` (whose inputs are
/// `ws.prev_*`, or, in offset mode, the Newton homotopy from it).
fn continuation(
    model: &Model,
    ws: &mut Workspace,
    input: &StaticsInput<'_>,
    opts: &SolveOptions,
    iterations: &mut usize,
    t0: Instant,
) -> Result<SolveReport> {
    ws.z.copy_from_slice(&ws.z_start);
    // The factorisation of the direct attempt serves the first predictor when it
    // was made at the start (any nearby tangent does for a predictor).
    ws.jacobian_factored = ws.jacobian_factored && ws.jac_z == ws.z_start;
    if !ws.offset_mode {
        // The start must be an equilibrium of its recorded inputs; otherwise
        // (a state set by hand, a state moved after its solve) use the Newton
        // homotopy from it.
        prepare(ws, input, 0.0);
        let (_, ok) = evaluate(model, ws, &loose(opts));
        if !ok {
            ws.offset_mode = true;
        }
    }
    if ws.offset_mode {
        prepare(ws, input, 1.0);
        evaluate(model, ws, opts);
        ws.offset.copy_from_slice(&ws.residual);
    }
    let mut lambda = 0.0f64;
    // The first predictor to the end is the direct attempt's first Newton step
    // (the same tangent, the same load change): when that step turned too far,
    // the first predictor is cut in proportion to its turn at once.
    let mut dl = if ws.direct_turn.is_finite() && ws.direct_turn > opts.max_section_turn {
        (0.7 * opts.max_section_turn / ws.direct_turn).min(0.5)
    } else {
        1.0f64
    };
    let mut steps = 0;
    let mut have_tangent = false;
    let mut last_stab = (true, f64::NAN, f64::NAN, false);
    let mut last_reason: &'static str = "continuation did not start";
    while lambda < 1.0 {
        if steps >= opts.max_continuation_steps {
            return Err(failure(model, ws, "continuation step limit reached", *iterations, t0));
        }
        if t0.elapsed().as_secs_f64() > opts.max_time_s {
            return Err(failure(model, ws, "time limit reached", *iterations, t0));
        }
        if !have_tangent {
            continuation_tangent(model, ws, input, lambda);
            have_tangent = true;
            ws.z_start.copy_from_slice(&ws.z);
            ws.anchor_rot.copy_from_slice(&ws.prev_rot);
        }
        let target = (lambda + dl).min(1.0);
        // Tangent predictor, then Newton corrector at the new load fraction.
        for i in 0..ws.z.len() {
            ws.z[i] = ws.z_start[i] + (target - lambda) * ws.tangent[i];
        }
        ws.prev_rot.copy_from_slice(&ws.anchor_rot);
        steps += 1;
        ws.last_step = 0.0;
        // Points before the end need only lie in the basin of the path: looser
        // tolerances there; the end is solved to the requested ones.
        let step_opts = if target < 1.0 { intermediate(opts) } else { *opts };
        let ok = match newton(model, ws, input, target, &step_opts, iterations, t0, false) {
            Attempt::Converged => {
                let turn = max_turn(&ws.statics.chain.nodes, &ws.anchor_rot);
                if turn > opts.max_section_turn {
                    last_reason = TURN_EXCEEDED;
                    ws.last_turn = turn;
                    false
                } else {
                    let check = if !opts.check_stability {
                        check_finite(ws).map(|()| UNCHECKED)
                    } else if target < 1.0 {
                        verify_intermediate(model, ws, input, target)
                    } else {
                        verify(model, ws, input, target)
                    };
                    match check {
                        Ok(stab) if stab.0 || !opts.check_stability => {
                            last_stab = stab;
                            ws.max_step_turn = ws.max_step_turn.max(turn);
                            // Grow the step while the turn stays well inside the bound.
                            let grow = if turn > 0.0 { (0.7 * opts.max_section_turn / turn).min(2.0) } else { 2.0 };
                            dl = ((target - lambda) * grow.max(1.0)).max(dl.min(target - lambda));
                            lambda = target;
                            have_tangent = false;
                            true
                        }
                        Ok(_) => {
                            last_reason = "no stable equilibrium is connected to the start beyond this load fraction (a limit or bifurcation point: the arm would snap)";
                            false
                        }
                        Err(reason) => {
                            last_reason = reason;
                            false
                        }
                    }
                }
            }
            Attempt::Failed(reason) => {
                last_reason = reason;
                false
            }
        };
        if !ok {
            ws.z.copy_from_slice(&ws.z_start);
            // The factorisation made at the anchor (for its tangent) still serves
            // the next attempt's chord steps; one from the failed attempt does not.
            ws.jacobian_factored = ws.jacobian_factored && ws.jac_z == ws.z_start;
            // A predictor or step that turned too far is cut in proportion to its turn.
            let cut = if last_reason == TURN_EXCEEDED && ws.last_turn.is_finite() && ws.last_turn > 0.0 {
                (0.7 * opts.max_section_turn / ws.last_turn).min(0.5)
            } else {
                0.5
            };
            dl = dl.min(cut * (target - lambda));
            if dl < 1e-4 {
                let fail = failure(model, ws, last_reason, *iterations, t0);
                if let Error::NotConverged(mut f) = fail {
                    f.reason = format!("{} (reached load fraction {lambda:.4})", f.reason);
                    return Err(Error::NotConverged(f));
                }
                return Err(fail);
            }
        }
    }
    Ok(finish(model, ws, input, *iterations, steps, t0, last_stab))
}

/// Tolerances of the intermediate points of a continuation.
fn intermediate(opts: &SolveOptions) -> SolveOptions {
    SolveOptions { tolerance: opts.tolerance.max(1e-4), length_tolerance: opts.length_tolerance.max(1e-7), ..*opts }
}

/// Looser tolerances for checking that a continuation start is an equilibrium.
fn loose(opts: &SolveOptions) -> SolveOptions {
    SolveOptions { tolerance: opts.tolerance * 1e3, length_tolerance: opts.length_tolerance * 1e3, ..*opts }
}

/// `ws.tangent = dz/dlambda = -J^-1 dr/dlambda` at the current state. The
/// residual is affine in lambda at fixed z: `dr/dlambda` is, on the equilibrium
/// rows, the change of the commanded tensions through `B` less the generalised
/// forces of the load change (`Q_e` is linear in gravity and the loads: one
/// pass over the chain already made, with the new loads and the start's
/// negated), and on the length rows the change of the length targets negated;
/// in offset mode it is the offset. Leaves the residual and the rotations of
/// `ws` at `(z, lambda)`.
fn continuation_tangent(model: &Model, ws: &mut Workspace, input: &StaticsInput<'_>, lambda: f64) {
    let n = model.n_dof;
    prepare(ws, input, lambda);
    evaluate(model, ws, &SolveOptions::default());
    store_rotations(ws);
    // -dr/dlambda into the tangent, solved in place below.
    if ws.offset_mode {
        for (t, o) in ws.tangent.iter_mut().zip(&ws.offset) {
            *t = -o;
        }
    } else {
        let dg = input.gravity - ws.prev_gravity;
        ws.load_change.clear();
        ws.load_change.extend_from_slice(input.loads);
        ws.load_change.extend(ws.prev_loads.iter().map(|l| PointLoad {
            point: l.point,
            force: -l.force,
            moment: -l.moment,
        }));
        let q = &ws.z[..n];
        external_forces(model, &ws.statics.chain, q, &dg, &ws.load_change, &mut ws.load_change_forces);
        ws.tangent[..n].copy_from_slice(&ws.load_change_forces);
        for (k, a) in model.actuators.iter().enumerate() {
            let da = input.actuation[k] - ws.prev_actuation[k];
            if a.control == Control::Force && da != 0.0 {
                let col = ws.statics.act_gradient(model, k);
                for i in 0..n {
                    ws.tangent[i] -= da * col[i];
                }
            }
        }
        for (l, &k) in ws.length_idx.iter().enumerate() {
            ws.tangent[n + l] = input.actuation[k] - ws.prev_actuation[k];
        }
    }
    if !ws.jacobian_factored {
        assemble_jacobian(model, ws);
        ws.jacobian_factored = ws.lu.factor(&ws.jac);
    }
    if ws.jacobian_factored && ws.tangent.iter().all(|v| v.is_finite()) {
        ws.lu.solve_in_place(&mut ws.tangent);
        if ws.tangent.iter().all(|v| v.is_finite()) {
            return;
        }
    }
    ws.tangent.iter_mut().for_each(|v| *v = 0.0);
}

/// Packs the report of a solve that ended well and records its inputs.
fn finish(
    model: &Model,
    ws: &mut Workspace,
    input: &StaticsInput<'_>,
    iterations: usize,
    continuation_steps: usize,
    t0: Instant,
    stab: (bool, f64, f64, bool),
) -> SolveReport {
    ws.expand_u(model);
    ws.record_input(input);
    ws.offset_mode = false;
    SolveReport {
        iterations,
        residual_norm: ws.residual_norm,
        continuation_steps,
        elapsed_s: t0.elapsed().as_secs_f64(),
        stable: stab.0,
        min_projected_eigenvalue: stab.1,
        max_projected_eigenvalue: stab.2,
        stability_inherited: stab.3,
        max_step_turn: ws.max_step_turn,
        stability_checked: !stab.1.is_nan() || stab.0,
    }
}

fn failure(model: &Model, ws: &mut Workspace, reason: &str, iterations: usize, t0: Instant) -> Error {
    ws.expand_u(model);
    ws.has_prev_input = false;
    ws.offset_mode = false;
    Error::NotConverged(Box::new(ConvergenceFailure {
        reason: reason.to_string(),
        iterations,
        residual_norm: ws.residual_norm,
        q: ws.z[..model.n_dof].to_vec(),
        u: ws.u.clone(),
        elapsed_s: t0.elapsed().as_secs_f64(),
    }))
}

/// Fills the blended inputs of load fraction `lambda`: `(1 - lambda)` of the
/// start's inputs plus `lambda` of the new ones (or, in offset mode, the new
/// inputs with the residual offset weighted by `1 - lambda`).
fn prepare(ws: &mut Workspace, input: &StaticsInput<'_>, lambda: f64) {
    ws.loads.clear();
    if ws.offset_mode || lambda >= 1.0 {
        ws.cur_actuation.copy_from_slice(input.actuation);
        ws.cur_gravity = input.gravity;
        ws.loads.extend_from_slice(input.loads);
        ws.offset_weight = if ws.offset_mode { 1.0 - lambda.min(1.0) } else { 0.0 };
        return;
    }
    let w0 = 1.0 - lambda;
    for (c, (p, a)) in ws.cur_actuation.iter_mut().zip(ws.prev_actuation.iter().zip(input.actuation)) {
        *c = w0 * p + lambda * a;
    }
    ws.cur_gravity = ws.prev_gravity * w0 + input.gravity * lambda;
    for l in &ws.prev_loads {
        ws.loads.push(PointLoad { point: l.point, force: l.force * w0, moment: l.moment * w0 });
    }
    for l in input.loads {
        ws.loads.push(PointLoad { point: l.point, force: l.force * lambda, moment: l.moment * lambda });
    }
    ws.offset_weight = 0.0;
}

/// Evaluates the residual at `ws.z` into `ws.residual` for the inputs set by
/// [`prepare`]; returns (merit, converged).
fn evaluate(model: &Model, ws: &mut Workspace, opts: &SolveOptions) -> (f64, bool) {
    let n = model.n_dof;
    ws.expand_u_current(model);
    let gravity = ws.cur_gravity;
    let (z, res, loads, buf, u) = (&ws.z, &mut ws.residual, &ws.loads, &mut ws.statics, &ws.u);
    equilibrium_residual(model, buf, &z[..n], u, &gravity, loads, &mut res[..n]);
    let mut scale = 0.0f64;
    for i in 0..n {
        scale = scale.max(buf.qe[i].abs()).max(buf.bu[i].abs()).max((res[i] - buf.bu[i] + buf.qe[i]).abs());
    }
    for (l, &k) in ws.length_idx.iter().enumerate() {
        res[n + l] = buf.act_lengths[k] - ws.cur_actuation[k];
    }
    if ws.offset_weight != 0.0 {
        for (r, o) in res.iter_mut().zip(&ws.offset) {
            *r -= ws.offset_weight * o;
        }
    }
    let mut eq_max = 0.0f64;
    for r in &res[..n] {
        eq_max = eq_max.max(r.abs());
    }
    let mut len_max = 0.0f64;
    for r in &res[n..] {
        len_max = len_max.max(r.abs());
    }
    let floor = 1e-14 * ws.k_max;
    let rel = eq_max / (scale + floor);
    ws.residual_norm = rel.max(len_max / model.length);
    ws.residual_scale = scale + floor;
    let converged = eq_max <= opts.tolerance * scale + floor && len_max <= opts.length_tolerance;
    let mut merit = 0.0;
    for r in &res[..n] {
        merit += r * r;
    }
    for r in &res[n..] {
        merit += (r * ws.length_row_scale).powi(2);
    }
    let finite = rel.is_finite() && merit.is_finite();
    (if finite { merit } else { f64::INFINITY }, converged && finite)
}

/// Assembles the full Jacobian at `ws.z` (after [`evaluate`] at the same point
/// and inputs) and forgets the stability of the previous one.
fn assemble_jacobian(model: &Model, ws: &mut Workspace) {
    let n = model.n_dof;
    let gravity = ws.cur_gravity;
    let m = ws.z.len();
    // The top-left n x n block (the tangent) and the couplings are overwritten
    // below; only the trailing block of the length rows stays zero.
    for j in n..m {
        for i in n..m {
            ws.jac[(i, j)] = 0.0;
        }
    }
    tangent_stiffness(model, &mut ws.statics, &ws.z[..n], &ws.u, &gravity, &ws.loads, &mut ws.jac);
    for (l, &k) in ws.length_idx.iter().enumerate() {
        let col = ws.statics.act_gradient(model, k);
        for i in 0..n {
            ws.jac[(i, n + l)] = col[i];
            ws.jac[(n + l, i)] = col[i];
        }
    }
    ws.jac_stability = None;
    ws.jac_z.copy_from_slice(&ws.z);
    ws.jac_ctx = ws.ctx;
}

/// Scaled norm of a step or correction in the unknowns: coordinates as they
/// are, forces of the length-controlled actuators divided by the length-row
/// scale (so that both are in units of `q`).
fn scaled_norm(ws: &Workspace, n: usize, v: &[f64]) -> f64 {
    let mut acc = 0.0;
    for (i, x) in v.iter().enumerate() {
        let y = if i < n { *x } else { x / ws.length_row_scale };
        acc += y * y;
    }
    acc.sqrt()
}

/// Largest rotation angle (rad) between the node frames and the stored rotations.
fn max_turn(nodes: &[Se3<f64>], rot: &[Matrix3<f64>]) -> f64 {
    let mut worst = 0.0f64;
    for (g, r) in nodes.iter().zip(rot) {
        let tr = g.r.component_mul(r).sum();
        let c = ((tr - 1.0) * 0.5).clamp(-1.0, 1.0);
        let a = c.acos();
        if a.is_nan() {
            return f64::INFINITY;
        }
        worst = worst.max(a);
    }
    worst
}

fn store_rotations(ws: &mut Workspace) {
    for (r, g) in ws.prev_rot.iter_mut().zip(&ws.statics.chain.nodes) {
        *r = g.r;
    }
}

/// After an accepted step: its turn, checked against the bound.
fn step_turn_ok(ws: &mut Workspace, opts: &SolveOptions) -> bool {
    let turn = max_turn(&ws.statics.chain.nodes, &ws.prev_rot);
    ws.last_turn = turn;
    if turn > opts.max_section_turn {
        return false;
    }
    ws.max_step_turn = ws.max_step_turn.max(turn);
    store_rotations(ws);
    true
}

/// The stability tuple of a solve that skipped the test.
const UNCHECKED: (bool, f64, f64, bool) = (false, f64::NAN, f64::NAN, false);

fn check_finite(ws: &Workspace) -> core::result::Result<(), &'static str> {
    let nodes_finite =
        ws.statics.chain.nodes.iter().all(|g| g.p.iter().all(|v| v.is_finite()) && g.r.iter().all(|v| v.is_finite()));
    if !nodes_finite || ws.z.iter().any(|v| !v.is_finite()) {
        return Err("the solution is not finite");
    }
    Ok(())
}

/// The stability of the converged state `ws.z` at load fraction `lambda`:
/// `(stable, min eigenvalue, max |eigenvalue|, inherited)`, or why the state
/// cannot be returned (not finite).
fn verify(
    model: &Model,
    ws: &mut Workspace,
    input: &StaticsInput<'_>,
    lambda: f64,
) -> core::result::Result<(bool, f64, f64, bool), &'static str> {
    check_finite(ws)?;
    let n = model.n_dof;
    // Carry-over only from the tangent of this attempt's last Newton iteration
    // (same inputs), after a small final step: a tangent from an earlier solve
    // or load fraction can miss an eigenvalue crossing in a direction the
    // residual never excites (a symmetry-breaking mode), so it is not used.
    let z_norm = scaled_norm(ws, n, &ws.z);
    let small_step = ws.last_step > 0.0 && ws.last_step <= 1e-3 * z_norm.max(1.0);
    if ws.jacobian_factored && ws.jac_ctx == ws.ctx && small_step {
        let (stable, lo, hi) = match ws.jac_stability {
            Some(s) => s,
            None => {
                let s = projected_stiffness(&ws.jac, &mut ws.stability);
                ws.jac_stability = Some(s);
                s
            }
        };
        if stable {
            ws.dz.copy_from_slice(&ws.residual);
            ws.lu.solve_in_place(&mut ws.dz);
            let theta = scaled_norm(ws, n, &ws.dz) / ws.last_step;
            if theta <= 0.25 && lo > 1e-6 * hi {
                return Ok((stable, lo, hi, true));
            }
        }
    }
    // The tangent at the solution itself.
    prepare(ws, input, lambda);
    evaluate(model, ws, &SolveOptions::default());
    assemble_jacobian(model, ws);
    ws.jacobian_factored = ws.lu.factor(&ws.jac);
    let s = projected_stiffness(&ws.jac, &mut ws.stability);
    ws.jac_stability = Some(s);
    Ok((s.0, s.1, s.2, false))
}

/// The stability at an intermediate continuation point: the tangent of the
/// corrector's last Newton iteration serves (else the tangent at the point is
/// assembled); the end point is tested by [`verify`].
fn verify_intermediate(
    model: &Model,
    ws: &mut Workspace,
    input: &StaticsInput<'_>,
    lambda: f64,
) -> core::result::Result<(bool, f64, f64, bool), &'static str> {
    // Only a tangent of this attempt will do: the one left by a failed attempt
    // (possibly at an unstable state) or by the previous point is not used.
    if ws.jac_ctx != ws.ctx {
        return verify(model, ws, input, lambda);
    }
    if ws.z.iter().any(|v| !v.is_finite()) {
        return Err("the solution is not finite");
    }
    let s = match ws.jac_stability {
        Some(s) => s,
        None => {
            let s = projected_stiffness(&ws.jac, &mut ws.stability);
            ws.jac_stability = Some(s);
            s
        }
    };
    Ok((s.0, s.1, s.2, true))
}

#[allow(clippy::too_many_arguments)]
fn newton(
    model: &Model,
    ws: &mut Workspace,
    input: &StaticsInput<'_>,
    lambda: f64,
    opts: &SolveOptions,
    iterations: &mut usize,
    t0: Instant,
    initial: bool,
) -> Attempt {
    prepare(ws, input, lambda);
    ws.ctx = ws.ctx.wrapping_add(1);
    let m = ws.z.len();
    let n = model.n_dof;
    let (mut merit, mut converged) = evaluate(model, ws, opts);
    if initial {
        store_rotations(ws);
    } else if !step_turn_ok(ws, opts) {
        return Attempt::Failed(TURN_EXCEEDED);
    }
    let mut lm_mu = 0.0f64;
    // Chord steps with the factorised Jacobian of a previous iterate, improved by
    // Broyden's ("good") rank-one updates of its inverse (Sherman-Morrison, in
    // Kelley's limited-memory form: only the steps are stored, nothing is
    // refactorised): a warm start near it converges superlinearly in a few
    // residual evaluations. Each step must cut the merit (the squared residual)
    // by 16, or the chord is abandoned for full Newton.
    //
    // The answer is verified with an exact tangent at (or, after a small final
    // Newton step, next to) the solution, so a Jacobian is assembled anyway:
    // once the residual is small enough that one Newton step should converge
    // (its contraction estimated as the chord's, times how far the iterate
    // still is from the solution relative to where the chord began), the chord
    // hands over to Newton, whose tangent then serves the verification (only
    // when the stability is checked: otherwise no tangent is needed at the end).
    if ws.jacobian_factored && opts.chord_steps > 0 && !converged {
        let mut chord = 0;
        let start_norm = ws.residual_norm;
        while !converged && chord < opts.chord_steps {
            for i in 0..m {
                ws.dz[i] = -ws.residual[i];
            }
            ws.lu.solve_in_place(&mut ws.dz);
            if !broyden_step(ws, n, chord) {
                break;
            }
            *iterations += 1;
            chord += 1;
            ws.z_trial.copy_from_slice(&ws.z);
            for i in 0..m {
                ws.z[i] += ws.dz[i];
            }
            let (mt, ct) = evaluate(model, ws, opts);
            if !(mt.is_finite() && (ct || mt <= 0.0625 * merit)) {
                std::mem::swap(&mut ws.z, &mut ws.z_trial);
                let (m0, c0) = evaluate(model, ws, opts);
                merit = m0;
                converged = c0;
                break;
            }
            ws.last_step = scaled_norm(ws, n, &ws.dz);
            if !step_turn_ok(ws, opts) {
                return Attempt::Failed(TURN_EXCEEDED);
            }
            let contraction = (mt / merit).sqrt();
            merit = mt;
            converged = ct;
            if !converged
                && opts.check_stability
                && newton_should_converge(ws, n, opts, contraction * ws.residual_norm / start_norm)
            {
                break;
            }
        }
    }
    // Whether the next Newton step is the attempt's first, from its start.
    let mut first_newton = ws.z == ws.z_start;
    // Iterations in a row that were damped (a line-search step below one, or
    // Levenberg-Marquardt) without halving the residual: Newton crawling along
    // a valley of the merit (near a fold of the load path, on a soft basis)
    // rather than converging. When a continuation can take over, the attempt
    // is given up after STALL_ITERATIONS of them instead of running to the
    // iteration limit.
    let mut poor_run = 0usize;
    for _ in 0..opts.max_iterations {
        if converged {
            return Attempt::Converged;
        }
        if opts.continuation && poor_run >= STALL_ITERATIONS {
            return Attempt::Failed(STALLED);
        }
        let merit_before = merit;
        if !merit.is_finite() {
            return Attempt::Failed("residual is not finite");
        }
        if t0.elapsed().as_secs_f64() > opts.max_time_s {
            return Attempt::Failed("time limit reached");
        }
        *iterations += 1;
        assemble_jacobian(model, ws);
        // Newton step, then LM if the Newton step is unusable or does not descend.
        let mut accepted = false;
        ws.jacobian_factored = ws.lu.factor(&ws.jac);
        let first_newton = std::mem::replace(&mut first_newton, false);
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
                let (mt, ct) = evaluate(model, ws, opts);
                if mt.is_finite() && (mt <= (1.0 - 1e-4 * alpha) * merit || ct) {
                    merit = mt;
                    converged = ct;
                    accepted = true;
                    // A damped last step says nothing about the contraction: no carry-over.
                    ws.last_step = if alpha == 1.0 { scaled_norm(ws, n, &ws.dz) } else { 0.0 };
                    poor_run = if alpha < 1.0 && mt > 0.25 * merit_before { poor_run + 1 } else { 0 };
                    break;
                }
                std::mem::swap(&mut ws.z, &mut ws.z_trial);
                alpha *= 0.5;
            }
            if accepted && !step_turn_ok(ws, opts) {
                if initial && first_newton && alpha == 1.0 {
                    ws.direct_turn = ws.last_turn;
                }
                return Attempt::Failed(TURN_EXCEEDED);
            }
        }
        if !accepted {
            // Levenberg-Marquardt on the row-scaled system (its factorisation replaces the Jacobian's).
            ws.jacobian_factored = false;
            evaluate(model, ws, opts);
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
                    let (mt, ct) = evaluate(model, ws, opts);
                    if mt.is_finite() && mt < merit {
                        poor_run = if mt > 0.25 * merit { poor_run + 1 } else { 0 };
                        merit = mt;
                        converged = ct;
                        lm_mu = (lm_mu * 0.3).max(1e-12);
                        ok = true;
                        ws.last_step = 0.0;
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
                evaluate(model, ws, opts);
                return Attempt::Failed("no descent step (Newton and Levenberg-Marquardt both failed)");
            }
            if !step_turn_ok(ws, opts) {
                return Attempt::Failed(TURN_EXCEEDED);
            }
        }
    }
    if converged {
        Attempt::Converged
    } else {
        Attempt::Failed("iteration limit reached")
    }
}

/// Whether the current residual, scaled by `factor` (a predicted Newton
/// contraction), would pass the convergence test of [`evaluate`] ten times over.
fn newton_should_converge(ws: &Workspace, n: usize, opts: &SolveOptions, factor: f64) -> bool {
    if !(factor.is_finite() && factor < 1.0) {
        return false;
    }
    let eq_max = ws.residual[..n].iter().fold(0.0f64, |a, r| a.max(r.abs()));
    let len_max = ws.residual[n..].iter().fold(0.0f64, |a, r| a.max(r.abs()));
    eq_max * factor <= 0.1 * opts.tolerance * ws.residual_scale && len_max * factor <= 0.1 * opts.length_tolerance
}

/// Turns the chord correction `ws.dz = -J0^-1 r` of chord step `k` into the
/// Broyden step (Kelley's brsol with `H0 = J0^-1`: `z += s_{j+1} <s_j, z> /
/// |s_j|^2` over the stored steps, then `s_k = z / (1 - <s_{k-1}, z> /
/// |s_{k-1}|^2)`), in the scaled inner product of [`scaled_norm`], and stores
/// it. Returns false when the update breaks down (the chord is then left for
/// Newton) or the step store is full.
fn broyden_step(ws: &mut Workspace, n: usize, k: usize) -> bool {
    if k >= ws.broyden_s.len() {
        return false;
    }
    let dot = |a: &[f64], b: &[f64], scale: f64| {
        a.iter().zip(b).enumerate().map(|(i, (x, y))| if i < n { x * y } else { x * y / (scale * scale) }).sum::<f64>()
    };
    let scale = ws.length_row_scale;
    if k > 0 {
        for j in 0..k - 1 {
            let c = dot(&ws.broyden_s[j], &ws.dz, scale) / ws.broyden_norm2[j];
            for (z, s1) in ws.dz.iter_mut().zip(&ws.broyden_s[j + 1]) {
                *z += c * s1;
            }
        }
        let denom = 1.0 - dot(&ws.broyden_s[k - 1], &ws.dz, scale) / ws.broyden_norm2[k - 1];
        if !denom.is_finite() || denom.abs() <= 1e-8 {
            return false;
        }
        ws.dz.iter_mut().for_each(|z| *z /= denom);
    }
    let norm2 = dot(&ws.dz, &ws.dz, scale);
    if !(norm2 > 0.0 && norm2.is_finite()) {
        return false;
    }
    ws.broyden_s[k].copy_from_slice(&ws.dz);
    ws.broyden_norm2[k] = norm2;
    true
}

/// Length changes of all actuators (m) at coordinates `q`.
pub fn actuator_lengths(model: &Model, q: &[f64], out: &mut [f64]) {
    actuator_lengths_with(model, q, None, out)
}

/// [`actuator_lengths`] with the slot strains of `q` when given
/// ([`crate::statics::StaticsBuffer::strains_at`]).
pub fn actuator_lengths_with(model: &Model, q: &[f64], cache: Option<&[Vector6<f64>]>, out: &mut [f64]) {
    for (k, a) in model.actuators.iter().enumerate() {
        out[k] = length_change_with(model, &a.path, q, cache);
    }
}

/// Length changes of all sensors (m) at coordinates `q`.
pub fn sensor_lengths(model: &Model, q: &[f64], out: &mut [f64]) {
    sensor_lengths_with(model, q, None, out)
}

/// [`sensor_lengths`] with the slot strains of `q` when given
/// ([`crate::statics::StaticsBuffer::strains_at`]).
pub fn sensor_lengths_with(model: &Model, q: &[f64], cache: Option<&[Vector6<f64>]>, out: &mut [f64]) {
    for (k, s) in model.sensors.iter().enumerate() {
        out[k] = length_change_with(model, &s.path, q, cache);
    }
}

/// Evaluates the full residual at the current `ws.z` (into `ws.residual`) and,
/// when `jacobian` is true, its exact Jacobian (into `ws.jac`), for the
/// unscaled inputs. Returns the scaled residual norm. Used by tests,
/// benchmarks and the estimators built on the forward problem.
pub fn evaluate_system(model: &Model, ws: &mut Workspace, input: &StaticsInput<'_>, jacobian: bool) -> Result<f64> {
    check_input(model, input)?;
    prepare(ws, input, 1.0);
    evaluate(model, ws, &SolveOptions::default());
    if jacobian {
        assemble_jacobian(model, ws);
    }
    Ok(ws.residual_norm)
}

#[cfg(all(test, feature = "robot-file"))]
mod tests {
    use super::*;
    use crate::robots::TENDON_3_TOML;

    /// The continuation tangent from the analytic `dr/dlambda` against the
    /// difference of two full residual evaluations, `r(z, 1) - r(z, 0)`, for
    /// a change of tendon tensions (force-controlled), of gravity and of the
    /// loads (with moments), at a bent state; and in offset mode.
    #[test]
    fn continuation_tangent_matches_the_residual_difference() {
        let model = Model::from_toml_str(TENDON_3_TOML).unwrap();
        let n = model.n_dof;
        let mut ws = Workspace::new(&model);
        let na = model.actuators.len();
        let prev_act: Vec<f64> = (0..na).map(|k| 0.5 + 0.3 * k as f64).collect();
        let act: Vec<f64> = (0..na).map(|k| 1.2 - 0.2 * k as f64).collect();
        let prev_loads =
            [PointLoad::at(&model, 0.6 * model.length, Vector3::new(0.1, -0.2, 0.3), Vector3::new(0.0, 0.01, 0.0))
                .unwrap()];
        let loads = [
            PointLoad::at(&model, model.length, Vector3::new(-0.3, 0.4, 0.2), Vector3::new(0.02, 0.0, -0.01)).unwrap(),
            PointLoad::at(&model, 0.3 * model.length, Vector3::new(0.2, 0.1, -0.1), Vector3::zeros()).unwrap(),
        ];
        let prev = StaticsInput { actuation: &prev_act, loads: &prev_loads, gravity: Vector3::new(0.0, 0.0, -9.81) };
        let input = StaticsInput { actuation: &act, loads: &loads, gravity: Vector3::new(-9.81, 0.0, 0.0) };
        solve_statics(&model, &mut ws, &prev, false, &SolveOptions::default()).unwrap();
        // Move the state off the solution, so that the residual at lambda is not zero.
        for (i, v) in ws.z.iter_mut().enumerate().take(n) {
            *v += 1e-3 * ((i as f64) * 0.7).sin();
        }
        for offset_mode in [false, true] {
            ws.offset_mode = offset_mode;
            if offset_mode {
                prepare(&mut ws, &input, 1.0);
                evaluate(&model, &mut ws, &SolveOptions::default());
                ws.offset.copy_from_slice(&ws.residual);
            }
            let opts = SolveOptions::default();
            prepare(&mut ws, &input, 1.0);
            evaluate(&model, &mut ws, &opts);
            let r1 = ws.residual.clone();
            prepare(&mut ws, &input, 0.0);
            evaluate(&model, &mut ws, &opts);
            let r0 = ws.residual.clone();
            ws.jacobian_factored = false;
            continuation_tangent(&model, &mut ws, &input, 0.3);
            // J t = -(r1 - r0), with the Jacobian the tangent was solved with.
            let m = ws.z.len();
            let mut worst = 0.0f64;
            let scale = r1.iter().zip(&r0).fold(0.0f64, |a, (x, y)| a.max((x - y).abs()));
            for i in 0..m {
                let jt: f64 = (0..m).map(|j| ws.jac[(i, j)] * ws.tangent[j]).sum();
                worst = worst.max((jt + r1[i] - r0[i]).abs());
            }
            println!("offset mode {offset_mode}: |J t + dr/dlambda| {worst:.2e} of {scale:.2e}");
            assert!(scale > 1e-3, "the inputs must change the residual");
            assert!(
                worst <= 1e-11 * scale,
                "offset mode {offset_mode}: tangent off by {worst:.3e} (scale {scale:.3e})"
            );
        }
    }
}
