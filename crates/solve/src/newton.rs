//! Newton's method over a [`Problem`] with any [`SymmetricSolver`]: a backtracking line
//! search on the potential, rejection of inadmissible trial states, a diagonal shift for
//! indefinite tangents, and load stepping.

use crate::driver::{dot, norm, Driver};
use crate::linear::SymmetricSolver;
use crate::outcome::{Failure, IterationLog, Note, StaticSolution, Status, StepRecord};
use crate::problem::Problem;
use crate::{PathPoint, SolveError};
use tetfem_assembly::AssemblyError;

/// Settings of Newton's method.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NewtonOptions {
    /// Converged when ‖r‖ ≤ rtol·max(‖f_ext‖, ‖r₀‖) on the free DOFs, r₀ the residual at
    /// the start of the load step (which carries prescribed displacements).
    pub rtol: f64,
    /// Newton iterations allowed per load step.
    pub max_iterations: usize,
    /// The load (forces and prescribed displacements) is applied in this many equal
    /// increments, each solved to equilibrium; a step that fails is cut back, and the
    /// steps after it grow back to this size when they come easily.
    pub load_steps: usize,
    /// The smallest increment a cutback may reach, as a fraction of the full load.
    pub min_load_increment: f64,
    /// How the free DOFs start a step that moves prescribed displacements.
    pub predictor: Predictor,
    /// Armijo constant of the sufficient-decrease test.
    pub armijo: f64,
    /// Step halvings allowed in one line search.
    pub max_halvings: usize,
    /// Count the negative eigenvalues of the tangent at each converged state (one LDLᵀ
    /// factorization per load step, with a direct solver), so that a loss of stability
    /// along the load path is reported ([`StepRecord::negative_eigenvalues`],
    /// [`Note::StabilityChanged`]).
    pub stability: bool,
    /// Inexact Newton: an iterative linear solver stops each system at Eisenstat and
    /// Walker's forcing term, looser than its own tolerance while the residual is large
    /// (fewer linear iterations, often a few more Newton iterations). `false` solves every
    /// system to the solver's tolerance: Newton then takes the direct solver's iterations.
    /// A direct solver is exact either way.
    pub inexact: bool,
}

impl Default for NewtonOptions {
    fn default() -> Self {
        NewtonOptions {
            rtol: 1e-9,
            max_iterations: 50,
            load_steps: 1,
            min_load_increment: 1e-4,
            predictor: Predictor::Tangent,
            armijo: 1e-4,
            max_halvings: 40,
            stability: false,
            inexact: true,
        }
    }
}

/// Where the free DOFs start a load step that moves prescribed displacements.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum Predictor {
    /// Where they were: only the prescribed DOFs move, and the elements next to them take
    /// the whole increment (a compression can fold them before Newton starts).
    None,
    /// The linear response of the current tangent to the prescribed motion:
    /// K_ff Δu_f = −K_fp Δu_p, one extra solve with the factorization at hand.
    #[default]
    Tangent,
    /// The previous step's increment, scaled to this one's (the tangent's response on the
    /// first step).
    Extrapolation,
}

/// Nonlinear equilibrium of `problem` by Newton's method with its tangent and a
/// backtracking (Armijo) line search on its potential Π, each linear system solved by
/// `solver`, under adaptive load control.
///
/// - Load control: the load (forces and prescribed displacements) starts in
///   `load_steps` equal increments. A step that fails (iteration limit, line-search
///   failure, a tangent that stays indefinite, an inadmissible state, non-finite
///   numbers) is retried from the last converged state with half the increment, down to
///   `min_load_increment`; a step that converges in a few iterations lets the next one
///   grow again, up to the increment asked for. [`StaticSolution::steps`] records every attempt.
/// - Predictor: a step that moves prescribed displacements also moves the free DOFs, by
///   the tangent's linear response to that motion ([`Predictor::Tangent`]) or by the
///   previous step's increment ([`Predictor::Extrapolation`]), so that a compression
///   does not fold the first layer of elements before Newton starts.
/// - A trial step into an inadmissible state (min J ≤ 0, or infinite energy) is halved.
/// - Near the solution the energy change drops below the roundoff of Π itself (or the
///   decrease the Newton step predicts, −r·d, does); there a step is accepted if it lowers
///   ‖r‖, so tight tolerances are reached instead of stalling on energy noise.
/// - If the tangent is not positive definite, a diagonal shift, grown tenfold until the
///   factorization (or, for an iterative solver, the solve) succeeds, gives a descent
///   direction; the log says so.
/// - Converged when ‖r‖ ≤ max(rtol·max(‖f_ext‖, ‖r₀‖), floor), with a roundoff floor
///   relative to K·L: the same scene converges the same way in any units.
/// - Non-conservative forces ([`Problem::add_nonconservative`]) are frozen at the current
///   iterate within each line search, which then accepts a step that satisfies the Armijo
///   test on the potential plus the frozen forces' work, or that lowers the true residual
///   norm by the Armijo ratio.
///
/// A run that cannot reach the full load returns `Ok` with [`Status::NotConverged`]
/// ([`Failure::LoadNotReached`]), the last converged state as its positions and the load
/// factor that state is in equilibrium with as [`StaticSolution::load_factor`] (0: the
/// rest state).
///
/// # Errors
/// [`SolveError::NotPositiveDefinite`] if the unloaded tangent is singular at the rest
/// state (the body can move rigidly), [`SolveError::NothingFree`] if every DOF is fixed,
/// and assembly errors other than inverted elements.
pub fn newton(
    problem: &mut dyn Problem,
    solver: &mut dyn SymmetricSolver,
    options: &NewtonOptions,
) -> Result<StaticSolution, SolveError> {
    newton_observed(problem, solver, options, &mut |_, _| {})
}

/// [`newton`], calling `observe` with the rest state (step 0, load factor 0) and then
/// with every converged load step and its positions (all DOFs), in order: the
/// load–displacement path under load control. Failed attempts are not observed.
///
/// # Errors
/// As [`newton`].
pub fn newton_observed(
    problem: &mut dyn Problem,
    solver: &mut dyn SymmetricSolver,
    options: &NewtonOptions,
    observe: &mut dyn FnMut(&PathPoint, &[f64]),
) -> Result<StaticSolution, SolveError> {
    let result = load_steps(problem, solver, options, observe);
    // Later solves with this solver (a linear one, a prediction) get its own tolerance.
    solver.set_forcing(None);
    result
}

/// [`newton`]'s load steps.
fn load_steps(
    problem: &mut dyn Problem,
    solver: &mut dyn SymmetricSolver,
    options: &NewtonOptions,
    observe: &mut dyn FnMut(&PathPoint, &[f64]),
) -> Result<StaticSolution, SolveError> {
    let steps = options.load_steps.max(1);
    let mut p = Driver::new(problem, solver)?;
    let rest = p.problem.rest_positions().to_vec();
    let first = 1.0 / steps as f64;
    // The rest-state tangent of a held body is positive definite. A load stiffness can
    // make the loaded one indefinite (a follower pressure larger than the body carries);
    // that is a loss of stability for the shift to handle, so only a tangent that is
    // singular unloaded too means rigid motion.
    let mut tangent_current = match p.factor(&rest, first, 0.0) {
        Ok(()) => true,
        Err(SolveError::NotPositiveDefinite { .. }) => {
            p.factor(&rest, 0.0, 0.0)?;
            false
        }
        Err(e) => return Err(e),
    };
    let moves_prescribed = p.problem.dofs().prescribed().iter().any(|&u| u != 0.0);
    let mut run = Run {
        f_norm: p.problem.load_norm(),
        floor: p.residual_floor(),
        log: Vec::new(),
        newton: 0,
        residual: 0.0,
        frozen_force: vec![0.0; rest.len()],
    };
    let min_increment = options.min_load_increment.clamp(f64::MIN_POSITIVE, 1.0).min(first);
    let mut records = Vec::new();
    let (mut t_done, mut x_done) = (0.0, rest.clone());
    let mut previous: Option<(f64, Vec<f64>)> = None;
    let mut increment = first;
    let mut converged_steps = 0;
    let mut negative_before = Some(0);
    // Unloaded, a held body is stable (the count at rest that `negative_before` assumes).
    observe(&PathPoint { step: 0, load_factor: 0.0, negative_eigenvalues: options.stability.then_some(0) }, &rest);
    while t_done < 1.0 {
        // The last step lands exactly on 1, and a remainder below the smallest increment
        // is merged into the step before it.
        let t = if 1.0 - (t_done + increment) < 0.5 * min_increment {
            1.0
        } else {
            // Sums of increments drift by roundoff; the requested steps' factors k/steps
            // are kept exact.
            let t = t_done + increment;
            let k = (t * steps as f64).round();
            if (t * steps as f64 - k).abs() < 1e-9 {
                k / steps as f64
            } else {
                t
            }
        };
        let step = converged_steps + 1;
        let mut x = x_done.clone();
        // A prediction solves to the solver's own tolerance.
        p.set_forcing(None);
        let predicted =
            predict(&mut p, options.predictor, &rest, &mut x, t_done, t, previous.as_ref(), moves_prescribed);
        if moves_prescribed {
            tangent_current = false;
        }
        let before = run.newton;
        let outcome = equilibrate(&mut p, &mut run, &mut x, t, step, steps, options, &mut tangent_current)?;
        let iterations = run.newton - before;
        match outcome {
            None => {
                let negative_eigenvalues = if options.stability {
                    let counted = count_negative(&mut p, &mut run, &x, t, &mut negative_before);
                    // The factor now belongs to the converged state, not the last iterate.
                    tangent_current = false;
                    counted
                } else {
                    None
                };
                records.push(StepRecord {
                    load_factor_start: t_done,
                    load_factor: t,
                    iterations,
                    predicted,
                    failure: None,
                    negative_eigenvalues,
                    arc_length: None,
                });
                previous = Some((t - t_done, x.iter().zip(&x_done).map(|(a, b)| a - b).collect()));
                converged_steps += 1;
                observe(&PathPoint { step: converged_steps, load_factor: t, negative_eigenvalues }, &x);
                let taken = t - t_done;
                t_done = t;
                x_done = x;
                // After a cutback, easy steps grow the increment back, up to the one asked
                // for: a run that needs no cutback takes exactly the steps requested (a
                // user who asks for 40 steps gets 40 states on the path).
                if iterations <= EASY_STEP_ITERATIONS {
                    increment = (taken * 2.0).min(first);
                } else {
                    increment = taken.min(first);
                }
            }
            Some(failure) => {
                let cutback = failure.is_retryable() && 0.5 * (t - t_done) >= min_increment * (1.0 - 1e-12);
                records.push(StepRecord {
                    load_factor_start: t_done,
                    load_factor: t,
                    iterations,
                    predicted,
                    failure: Some(failure.clone()),
                    negative_eigenvalues: None,
                    arc_length: None,
                });
                if cutback {
                    increment = 0.5 * (t - t_done);
                    // The tangent last factored belongs to the failed attempt.
                    tangent_current = false;
                    continue;
                }
                return Ok(run.give_up(p, x_done, records, (t_done, t, t - t_done), failure));
            }
        }
    }
    let residual = run.residual;
    Ok(p.finish(x_done, Status::Converged, run.log, residual, run.newton, 1.0, records))
}

/// The negative eigenvalues of the tangent at the converged state `x`, `t` (`None` where
/// the solver cannot count them), with a note on the log's last entry where the count
/// differs from `before`, which it then becomes.
pub(crate) fn count_negative(
    p: &mut Driver<'_, '_>,
    run: &mut Run,
    x: &[f64],
    t: f64,
    before: &mut Option<usize>,
) -> Option<usize> {
    // A zero pivot (the state is singular, which the next state's count will tell) or a
    // solver that cannot count: no count here.
    let Ok(inertia) = p.factor_indefinite(x, t) else { return None };
    let now = inertia.negative;
    if let Some(b) = *before {
        if b != now {
            if let Some(entry) = run.log.last_mut() {
                entry.notes.push(Note::StabilityChanged { before: b, now });
            }
        }
    }
    *before = Some(now);
    Some(now)
}

/// A load step whose residual grows past this multiple of its reference is given up
/// (and cut back): the iteration has left every equilibrium near the step's start.
const DIVERGENCE_RATIO: f64 = 1e6;

/// A step that converges in this many Newton iterations or fewer doubles the next
/// increment.
const EASY_STEP_ITERATIONS: usize = 4;

/// What one Newton run keeps across load steps.
pub(crate) struct Run {
    pub f_norm: f64,
    pub floor: f64,
    pub log: Vec<IterationLog>,
    pub newton: usize,
    pub residual: f64,
    pub frozen_force: Vec<f64>,
}

impl Run {
    /// The result of a run that stops short of the full load: the last converged state
    /// `x_done` at its load factor, with [`Failure::LoadNotReached`] made of
    /// (load factor reached, attempted, increment) and the failure that ended it.
    pub fn give_up(
        self,
        p: Driver<'_, '_>,
        x_done: Vec<f64>,
        records: Vec<StepRecord>,
        (load_factor, attempted, increment): (f64, f64, f64),
        cause: Failure,
    ) -> StaticSolution {
        let failure = Failure::LoadNotReached { load_factor, attempted, increment, cause: Box::new(cause) };
        p.finish(x_done, Status::NotConverged(failure), self.log, self.residual, self.newton, load_factor, records)
    }
}

/// Moves `x` (the last converged state, at load factor `t_done`) to the starting point
/// of the step to `t`: prescribed DOFs to their values at `t`, free DOFs by `predictor`.
/// Returns whether the free DOFs moved.
#[allow(clippy::too_many_arguments)]
fn predict(
    p: &mut Driver<'_, '_>,
    predictor: Predictor,
    rest: &[f64],
    x: &mut [f64],
    t_done: f64,
    t: f64,
    previous: Option<&(f64, Vec<f64>)>,
    moves_prescribed: bool,
) -> bool {
    let dofs = p.problem.dofs();
    let mut delta_fixed = vec![0.0; x.len()];
    for (d, xd) in x.iter_mut().enumerate() {
        if dofs.is_fixed(d) {
            let target = rest[d] + t * dofs.prescribed()[d];
            delta_fixed[d] = target - *xd;
            *xd = target;
        }
    }
    if !moves_prescribed {
        return false;
    }
    let correction: Option<Vec<f64>> = match (predictor, previous) {
        (Predictor::None, _) => None,
        (Predictor::Extrapolation, Some((dt, dx))) => {
            let scale = (t - t_done) / dt;
            Some(dofs.free_dofs().iter().map(|&d| scale * dx[d]).collect())
        }
        // With no previous step, extrapolation has nothing to go on: the tangent's
        // response is the only prediction.
        (Predictor::Extrapolation, None) | (Predictor::Tangent, _) => p.tangent_response(&delta_fixed).ok(),
    };
    let Some(d) = correction else { return false };
    // The prediction is a guess, linear in a motion that may be large: where it folds an
    // element, or lands higher in energy than moving the prescribed DOFs alone (a
    // near-incompressible part stretched threefold, whose linear response flattens its
    // elements), less of it is taken, and none where even a small part does not help.
    let start = x.to_vec();
    let (pi_start, _) = p.potential(&start, t);
    let mut alpha = 1.0;
    for _ in 0..8 {
        x.copy_from_slice(&start);
        p.problem.dofs().add_free(x, &d, alpha);
        if p.problem.min_jacobian(x).0 > 0.0 {
            let (pi, _) = p.potential(x, t);
            // NaN and +∞ (inadmissible) starts compare false on the left only.
            if pi < pi_start || (pi.is_finite() && !pi_start.is_finite()) {
                return true;
            }
        }
        alpha *= 0.5;
    }
    x.copy_from_slice(&start);
    false
}

/// The largest forcing term: an iterative solve reduces the residual of Newton's linear
/// system at least tenfold. Measured against a hundredfold on the Neo-Hookean beam with
/// multigrid: at 80×32×32 the same 7 Newton iterations with 94 CG iterations instead of
/// 113 (16.6 s against 18.3 s, medians of two), at 40×16×16 7 instead of 8 with 89
/// instead of 116 (1.70 s against 1.87 s, one run); the converged states agree to 3e-12.
const FORCING_MAX: f64 = 1e-1;

/// Eisenstat and Walker's forcing term (their choice 2, γ = 0.9, with its safeguard) for
/// an iterate of residual norm `residual` after one of `previous` (norm, forcing), capped
/// at [`FORCING_MAX`], and never tighter than reaching the tolerance `tol` needs (half
/// of it left over, up to 0.1): an iterative solver then spends its iterations where
/// Newton can use them, and a direct one ignores it. Far from the solution the linear
/// system is only a model; near it the term falls as the residual squared, which keeps
/// Newton's convergence superlinear.
fn forcing(residual: f64, previous: Option<(f64, f64)>, tol: f64) -> f64 {
    const GAMMA: f64 = 0.9;
    let eta = match previous {
        None => FORCING_MAX,
        Some((r_prev, eta_prev)) => {
            let eta = GAMMA * (residual / r_prev).powi(2);
            let safeguard = GAMMA * eta_prev * eta_prev;
            if safeguard > 0.1 {
                eta.max(safeguard)
            } else {
                eta
            }
        }
    };
    let needed = (0.5 * tol / residual).min(0.1);
    eta.min(FORCING_MAX).max(needed)
}

/// Newton iterations at load factor `t` from `x` to equilibrium. `None` when converged
/// (`x` is then the solution), else why not (`x` is the last iterate).
#[allow(clippy::too_many_arguments)]
fn equilibrate(
    p: &mut Driver<'_, '_>,
    run: &mut Run,
    x: &mut Vec<f64>,
    t: f64,
    step: usize,
    steps: usize,
    options: &NewtonOptions,
    tangent_current: &mut bool,
) -> Result<Option<Failure>, SolveError> {
    let entry_at = |iteration, residual, reference, energy, min_j| {
        IterationLog::at(step, t, iteration, residual, reference, energy, min_j)
    };
    let mut r = match p.residual(x, t) {
        Ok(r) => r,
        Err(AssemblyError::Inverted { element, j }) => {
            let mut entry = entry_at(0, f64::NAN, 0.0, f64::INFINITY, j);
            entry.notes.push(Note::InadmissibleStart { element });
            run.log.push(entry);
            return Ok(Some(Failure::InadmissibleState { load_step: step, element, j }));
        }
        Err(e) => return Err(SolveError::InitialState { load_step: step, source: e }),
    };
    let reference = (t * run.f_norm).max(norm(&r));
    let tol = (options.rtol * reference).max(run.floor);
    let (mut pi, mut pi_roundoff) = p.potential(x, t);
    let mut iteration = 0;
    // The last iterate's ‖r‖ and forcing term.
    let mut previous: Option<(f64, f64)> = None;
    // Iterations whose tangent was not positive definite, and the last shift.
    let mut indefinite = 0;
    let mut last_shift: f64 = 0.0;
    // The line search already measured min J of the step it accepted.
    let mut min_j_known: Option<f64> = None;
    loop {
        let residual = norm(&r);
        run.residual = residual;
        let min_j = min_j_known.take().unwrap_or_else(|| p.problem.min_jacobian(x).0);
        let mut entry = entry_at(iteration, residual, reference, pi, min_j);
        if !residual.is_finite() || !reference.is_finite() {
            run.log.push(entry);
            return Ok(Some(Failure::NonFinite { load_step: step, iteration }));
        }
        if residual <= tol {
            entry.notes.push(Note::Converged);
            run.log.push(entry);
            return Ok(None);
        }
        if iteration >= options.max_iterations {
            entry.notes.push(Note::IterationLimit);
            run.log.push(entry);
            // A step that spent most of its iterations on indefinite tangents did not
            // run out of iterations: it has no stable equilibrium to go to.
            if 2 * indefinite >= iteration.max(1) {
                return Ok(Some(Failure::Unstable { load_step: step, iterations: iteration, indefinite }));
            }
            return Ok(Some(Failure::IterationLimit {
                load_step: step,
                load_steps: steps,
                iterations: options.max_iterations,
                residual,
                tolerance: tol,
            }));
        }
        // A residual a millionfold the step's reference is no path to an equilibrium
        // nearby; a smaller increment is (the line search bounds the energy, not ‖r‖).
        if iteration > 0 && residual > DIVERGENCE_RATIO * reference {
            entry.notes.push(Note::Diverged);
            run.log.push(entry);
            // Diverging on indefinite tangents is the loss of stability, not a bad guess.
            if indefinite > 0 {
                return Ok(Some(Failure::Unstable { load_step: step, iterations: iteration, indefinite }));
            }
            return Ok(Some(Failure::Diverged { load_step: step, iteration, residual, reference }));
        }
        // Tangent, shifted if it is not positive definite. An iterative solver finds
        // indefiniteness while solving, so the solve is part of the retry; a direct
        // solver finds it while factoring.
        let mut shift = 0.0;
        let mut d = r.clone();
        if !p.problem.is_linear() && options.inexact {
            let eta = forcing(residual, previous, tol);
            p.set_forcing(Some(eta));
            previous = Some((residual, eta));
        }
        let mut factored = if std::mem::take(tangent_current) { Ok(()) } else { p.factor(x, t, 0.0) };
        factored = factored.and_then(|()| p.solve(&mut d));
        let mut tries = 0;
        while let Err(SolveError::NotPositiveDefinite { .. }) = factored {
            // The shift that worked last in this step, a hundredth of it, is where the
            // search resumes: it shrinks as the iterate nears a stable state, and each
            // tenfold try costs a factorization.
            shift = match (shift, last_shift) {
                (0.0, 0.0) => 1e-8 * p.mean_diagonal(),
                (0.0, last) => (0.01 * last).max(1e-8 * p.mean_diagonal()),
                (s, _) => s * 10.0,
            };
            tries += 1;
            if tries > 30 {
                break;
            }
            d.copy_from_slice(&r);
            factored = p.factor(x, t, shift).and_then(|()| p.solve(&mut d));
        }
        if shift > 0.0 {
            indefinite += 1;
        }
        last_shift = shift;
        if let Err(e) = factored {
            entry.notes.push(Note::TangentNotFactored { error: e.to_string() });
            run.log.push(entry);
            return Ok(Some(match e {
                SolveError::NotPositiveDefinite { .. } => {
                    Failure::IndefiniteTangent { load_step: step, iteration, shift }
                }
                SolveError::Assembly(AssemblyError::Inverted { element, j }) => {
                    Failure::InadmissibleState { load_step: step, element, j }
                }
                other => Failure::LinearSolverError { load_step: step, error: other.to_string() },
            }));
        }
        entry.shift = shift;
        // ∇Π = −r, so the directional derivative along d is −r·d (< 0 for a PD tangent).
        let slope = -dot(&r, &d);
        let mut alpha = 1.0;
        let mut notes = Vec::new();
        if shift > 0.0 {
            notes.push(Note::TangentShifted { shift });
        }
        // Non-conservative forces have no potential; within one line search they are
        // frozen at the current iterate, which keeps the merit's slope at α = 0 equal
        // to −r·d.
        run.frozen_force.fill(0.0);
        let nonconservative = p.problem.add_nonconservative(x, t, &mut run.frozen_force);
        let energy_blind = -slope <= pi_roundoff;
        let mut accepted = None;
        let mut inverted = 0;
        let mut x_trial = x.clone();
        for _ in 0..=options.max_halvings {
            x_trial.copy_from_slice(x);
            p.problem.dofs().add_free(&mut x_trial, &d, alpha);
            let (mut pi_trial, roundoff) = p.potential(&x_trial, t);
            if nonconservative {
                pi_trial -=
                    run.frozen_force.iter().zip(&x_trial).zip(x.iter()).map(|((f, a), b)| f * (a - b)).sum::<f64>();
            }
            let min_j_trial = if pi_trial.is_finite() { p.problem.min_jacobian(&x_trial).0 } else { f64::NEG_INFINITY };
            if min_j_trial <= 0.0 {
                inverted += 1;
                alpha *= 0.5;
                continue;
            }
            if pi_trial <= pi + options.armijo * alpha * slope {
                accepted = Some((pi_trial, roundoff, None, min_j_trial));
                break;
            }
            // The frozen non-conservative force is only a model of the true one, so a
            // step that lowers the true residual enough is good too.
            if nonconservative {
                if let Ok(r_trial) = p.residual(&x_trial, t) {
                    if norm(&r_trial) <= (1.0 - options.armijo * alpha) * residual {
                        notes.push(Note::AcceptedOnResidualDecreaseFollower);
                        accepted = Some((pi_trial, roundoff, Some(r_trial), min_j_trial));
                        break;
                    }
                }
            }
            // Where the decrease Newton predicts is itself below the potential's
            // roundoff, energy comparisons are noise (the terms of Ψ cancel to a few
            // digits at small strain), so the residual decides.
            if (pi_trial - pi).abs() <= pi_roundoff.max(roundoff) || energy_blind {
                if let Ok(r_trial) = p.residual(&x_trial, t) {
                    if norm(&r_trial) < residual {
                        notes.push(Note::AcceptedOnResidualDecreaseRoundoff);
                        accepted = Some((pi_trial, roundoff, Some(r_trial), min_j_trial));
                        break;
                    }
                }
            }
            alpha *= 0.5;
        }
        if inverted > 0 {
            notes.push(Note::InvertedTrials { count: inverted });
        }
        let Some((pi_new, roundoff_new, r_new, min_j_new)) = accepted else {
            notes.push(Note::LineSearchFailed);
            entry.notes = notes;
            run.log.push(entry);
            return Ok(Some(Failure::LineSearchFailed { load_step: step, load_steps: steps, iteration, residual }));
        };
        if alpha < 1.0 && notes.is_empty() {
            notes.push(Note::Shortened);
        }
        entry.step = alpha;
        entry.notes = notes;
        run.log.push(entry);
        std::mem::swap(x, &mut x_trial);
        min_j_known = Some(min_j_new);
        // With a non-conservative force, the merit of the next line search starts
        // afresh.
        pi = if nonconservative { p.potential(x, t).0 } else { pi_new };
        pi_roundoff = roundoff_new;
        r = match r_new {
            Some(r) => r,
            None => match p.residual(x, t) {
                Ok(r) => r,
                Err(AssemblyError::Inverted { element, j }) => {
                    return Ok(Some(Failure::InadmissibleState { load_step: step, element, j }));
                }
                Err(e) => return Err(SolveError::InitialState { load_step: step, source: e }),
            },
        };
        iteration += 1;
        run.newton += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::{forcing, FORCING_MAX};

    /// The first solve of a step stops at the cap; then the term follows the square of
    /// the residual's ratio (Eisenstat–Walker, γ = 0.9), keeps its safeguard against a
    /// sudden drop, and never asks for more than reaching the tolerance needs.
    #[test]
    fn forcing_terms_follow_eisenstat_and_walker() {
        assert_eq!(forcing(1.0, None, 1e-9), FORCING_MAX);
        // ‖r‖ fell tenfold: 0.9 · 0.01 = 0.009 (the safeguard, 0.9 · 0.1², is below 0.1).
        assert!((forcing(0.1, Some((1.0, FORCING_MAX)), 1e-9) - 0.009).abs() < 1e-15);
        // Fell a millionfold: 0.9e-12, far below what the tolerance needs (0.5 · 1e-9 / 1e-6).
        assert!((forcing(1e-6, Some((1.0, 1e-3)), 1e-9) - 5e-4).abs() < 1e-15);
        // Barely fell: capped.
        assert_eq!(forcing(0.99, Some((1.0, FORCING_MAX)), 1e-9), FORCING_MAX);
        // Next to the tolerance: a tenfold reduction is enough.
        assert_eq!(forcing(2e-9, Some((1e-4, 1e-3)), 1e-9), 0.1);
    }
}
