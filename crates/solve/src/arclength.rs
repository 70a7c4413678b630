//! Arc-length continuation: equilibrium paths followed through limit points, where the
//! load has a maximum and load control can only jump (snap-through) or stop.
//!
//! The load factor λ joins the displacements as an unknown, and each step moves a fixed
//! distance Δl along the path: Crisfield's cylindrical constraint ‖Δu‖ = Δl on the free
//! DOFs' increment from the last converged state. Each corrector iteration solves the
//! tangent twice (for the residual and for the load vector) with one factorization, which
//! is LDLᵀ: past a limit point the tangent is indefinite, and its negative eigenvalues are
//! counted at every converged state.

use crate::driver::{dot, norm, Driver};
use crate::linear::SymmetricSolver;
use crate::newton::{count_negative, Run};
use crate::outcome::{Failure, IterationLog, Note, StaticSolution, Status, StepRecord};
use crate::problem::Problem;
use crate::SolveError;
use tetfem_assembly::AssemblyError;

/// Settings of arc-length continuation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArcLengthOptions {
    /// Converged when ‖r‖ ≤ rtol·‖q‖ on the free DOFs, q the load vector at full load
    /// (or a roundoff floor relative to K·L, whichever is larger).
    pub rtol: f64,
    /// Corrector iterations allowed per step; a step that needs more is retried with half
    /// the arc length.
    pub max_iterations: usize,
    /// The load factor increment of the first step (its arc length is the tangent
    /// displacement of that much load).
    pub initial_increment: f64,
    /// The arc length is scaled after each step by √(target / iterations taken), so that
    /// steps take about this many corrector iterations.
    pub target_iterations: usize,
    /// Steps (converged path points) allowed before the path is given up.
    pub max_steps: usize,
    /// The smallest arc length a cutback may reach, as a fraction of the first.
    pub min_arc_fraction: f64,
    /// The largest arc length, as a multiple of the first. The first is the tangent's
    /// response to `initial_increment` of the load, which for a structure that softens
    /// (a column near buckling) is small against the displacements to come.
    pub max_arc_multiple: f64,
}

impl Default for ArcLengthOptions {
    fn default() -> Self {
        ArcLengthOptions {
            rtol: 1e-9,
            max_iterations: 25,
            initial_increment: 0.1,
            target_iterations: 5,
            max_steps: 500,
            min_arc_fraction: 1e-4,
            max_arc_multiple: 100.0,
        }
    }
}

/// A converged point of an arc-length path, as handed to the caller's observer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathPoint {
    /// Step number, from 1 (0: the rest state).
    pub step: usize,
    /// The load factor λ (1: the full load).
    pub load_factor: f64,
    /// Negative eigenvalues of the tangent here (0: stable).
    pub negative_eigenvalues: Option<usize>,
}

/// Follows the equilibrium path of `problem` from its rest state by arc-length
/// continuation until the load factor reaches 1 (the full load), on the same path the
/// structure takes through limit points (snap-through, snap-back), calling `observe` at
/// every converged point with its positions (all DOFs).
///
/// - Predictor: along the tangent, δu_t = K⁻¹ q with q = ∂r/∂λ the load vector, in the
///   direction that continues forward: the sign of Δu_prev·δu_t (the path's direction
///   does not reverse at a limit point in λ, where load control's would).
/// - Corrector: Newton on r(u, λ) = 0 with the constraint ‖Δu‖ = Δl; of the constraint's
///   two roots the one whose increment keeps the smaller angle with the current one.
/// - Arc length: after a step in n iterations, Δl ← Δl·√(target/n), within
///   [½, 2]·Δl and at most `max_arc_multiple` times the first; a step that fails (no
///   real root, iteration limit, an inverted element, non-finite numbers) is retried with
///   half, down to `min_arc_fraction` of the first.
/// - The last step that crosses λ = 1 is followed by Newton at λ = 1 from the point on
///   the chord, so the path ends exactly at the full load.
/// - Every converged point's tangent is factored by LDLᵀ, whose inertia gives
///   [`StepRecord::negative_eigenvalues`]; a change is noted ([`Note::StabilityChanged`]).
///
/// Returns the final state: converged at λ = 1, or, when the full load is not reached
/// within `max_steps` (a path that turns back for good) or a step fails at the smallest
/// arc length, [`Failure::LoadNotReached`] with the last converged point and its λ.
///
/// # Errors
/// [`SolveError::Unsupported`] if the problem prescribes displacements (continuation
/// follows force loads; prescribe motion under load control instead) or the solver has no
/// indefinite factorization; [`SolveError::NotPositiveDefinite`] if the rest state's
/// tangent is singular (rigid motion); assembly errors other than inverted elements.
pub fn arc_length(
    problem: &mut dyn Problem,
    solver: &mut dyn SymmetricSolver,
    options: &ArcLengthOptions,
    observe: &mut dyn FnMut(&PathPoint, &[f64]),
) -> Result<StaticSolution, SolveError> {
    if problem.dofs().prescribed().iter().any(|&u| u != 0.0) {
        return Err(SolveError::Unsupported {
            reason: "arc-length continuation follows force loads; this problem prescribes displacements \
                     (follow those under load control)"
                .into(),
        });
    }
    let mut p = Driver::new(problem, solver)?;
    let rest = p.problem.rest_positions().to_vec();
    // A held body's rest tangent is positive definite; LLᵀ says where it is not.
    p.factor(&rest, 0.0, 0.0)?;
    let q_rest = load_vector(&mut p, &rest)?;
    let q_norm = norm(&q_rest);
    let mut run = Run {
        f_norm: q_norm,
        floor: p.residual_floor(),
        log: Vec::new(),
        newton: 0,
        residual: 0.0,
        frozen_force: Vec::new(),
    };
    let tol = (options.rtol * q_norm).max(run.floor);
    let mut records: Vec<StepRecord> = Vec::new();
    let mut negative = Some(p.factor_indefinite(&rest, 0.0)?.negative);
    observe(&PathPoint { step: 0, load_factor: 0.0, negative_eigenvalues: negative }, &rest);
    if q_norm == 0.0 {
        return Ok(p.finish(rest, Status::Converged, run.log, 0.0, 0, 1.0, records));
    }
    let mut dut = q_rest;
    p.solve(&mut dut)?;
    let first_arc = options.initial_increment.abs().max(f64::MIN_POSITIVE) * norm(&dut);
    let (min_arc, max_arc) = (first_arc * options.min_arc_fraction, first_arc * options.max_arc_multiple);
    let mut arc = first_arc;
    let (mut x_done, mut lam_done) = (rest.clone(), 0.0);
    let mut previous: Option<Vec<f64>> = None;
    let mut steps = 0;
    loop {
        if steps >= options.max_steps {
            let cause = Failure::PathStepLimit { steps };
            return Ok(run.give_up(p, x_done, records, (lam_done, 1.0, f64::NAN), cause));
        }
        let step = steps + 1;
        let before = run.newton;
        let attempt = corrector(&mut p, &mut run, &x_done, lam_done, previous.as_deref(), arc, tol, step, options)?;
        let iterations = run.newton - before;
        let (x, lam, du) = match attempt {
            Ok(point) => point,
            Err(failure) => {
                records.push(record(lam_done, f64::NAN, iterations, Some(failure.clone()), None, arc));
                // What a smaller load increment cures, a shorter arc does, and a missed sphere too.
                let curable = failure.is_retryable() || matches!(failure, Failure::NoArcLengthRoot { .. });
                if 0.5 * arc >= min_arc && curable {
                    arc *= 0.5;
                    continue;
                }
                return Ok(run.give_up(p, x_done, records, (lam_done, f64::NAN, f64::NAN), failure));
            }
        };
        // Crossing the full load: land on it exactly, by Newton at λ = 1 from the chord.
        if lam >= 1.0 && lam_done < 1.0 {
            let s = (1.0 - lam_done) / (lam - lam_done);
            let mut x_end: Vec<f64> = x_done.iter().zip(&x).map(|(a, b)| a + s * (b - a)).collect();
            match fixed_load_newton(&mut p, &mut run, &mut x_end, 1.0, tol, step, options.max_iterations)? {
                None => {
                    let counted = count_negative(&mut p, &mut run, &x_end, 1.0, &mut negative);
                    let arc_end = norm_free(&p, &x_end, &x_done);
                    records.push(record(lam_done, 1.0, run.newton - before, None, counted, arc_end));
                    observe(&PathPoint { step, load_factor: 1.0, negative_eigenvalues: counted }, &x_end);
                    let residual = run.residual;
                    return Ok(p.finish(x_end, Status::Converged, run.log, residual, run.newton, 1.0, records));
                }
                Some(failure) => {
                    records.push(record(lam_done, 1.0, run.newton - before, Some(failure.clone()), None, arc));
                    if 0.5 * arc >= min_arc {
                        arc *= 0.5;
                        continue;
                    }
                    return Ok(run.give_up(p, x_done, records, (lam_done, 1.0, f64::NAN), failure));
                }
            }
        }
        steps += 1;
        let counted = count_negative(&mut p, &mut run, &x, lam, &mut negative);
        records.push(record(lam_done, lam, iterations, None, counted, arc));
        observe(&PathPoint { step, load_factor: lam, negative_eigenvalues: counted }, &x);
        let taken = iterations.max(1) as f64;
        let scale = (options.target_iterations.max(1) as f64 / taken).sqrt().clamp(0.5, 2.0);
        arc = (arc * scale).min(max_arc);
        previous = Some(du);
        x_done = x;
        lam_done = lam;
    }
}

fn record(
    start: f64,
    end: f64,
    iterations: usize,
    failure: Option<Failure>,
    negative: Option<usize>,
    arc: f64,
) -> StepRecord {
    StepRecord {
        load_factor_start: start,
        load_factor: end,
        iterations,
        predicted: true,
        failure,
        negative_eigenvalues: negative,
        arc_length: Some(arc),
    }
}

/// ‖x − y‖ on the free DOFs.
fn norm_free(p: &Driver<'_, '_>, x: &[f64], y: &[f64]) -> f64 {
    let d: Vec<f64> = p.problem.dofs().free_dofs().iter().map(|&d| x[d] - y[d]).collect();
    norm(&d)
}

/// q = ∂r/∂λ at `x` on the free DOFs.
fn load_vector(p: &mut Driver<'_, '_>, x: &[f64]) -> Result<Vec<f64>, AssemblyError> {
    let mut full = vec![0.0; x.len()];
    p.problem.load_vector(x, &mut full)?;
    Ok(p.problem.dofs().free_dofs().iter().map(|&d| full[d]).collect())
}

/// A converged point: positions (all DOFs), load factor, and the free DOFs' increment
/// from the point before.
type Converged = (Vec<f64>, f64, Vec<f64>);

/// One arc-length step from the converged point (`x_done`, `lam_done`): the new point and
/// the free DOFs' increment, or why the step failed.
#[allow(clippy::too_many_arguments)]
fn corrector(
    p: &mut Driver<'_, '_>,
    run: &mut Run,
    x_done: &[f64],
    lam_done: f64,
    previous: Option<&[f64]>,
    arc: f64,
    tol: f64,
    step: usize,
    options: &ArcLengthOptions,
) -> Result<Result<Converged, Failure>, SolveError> {
    // The factor at hand is the converged point's (LDLᵀ, counted there).
    let mut dut = match load_vector(p, x_done) {
        Ok(q) => q,
        Err(e) => return Err(SolveError::InitialState { load_step: step, source: e }),
    };
    p.solve(&mut dut)?;
    let sign = match previous {
        Some(prev) if dot(prev, &dut) < 0.0 => -1.0,
        _ => 1.0,
    };
    let tangent_norm = norm(&dut);
    if !(tangent_norm.is_finite() && tangent_norm > 0.0) {
        return Ok(Err(Failure::NonFinite { load_step: step, iteration: 0 }));
    }
    let dlam0 = sign * arc / tangent_norm;
    let mut du: Vec<f64> = dut.iter().map(|v| dlam0 * v).collect();
    let mut lam = lam_done + dlam0;
    let mut x = x_done.to_vec();
    p.problem.dofs().add_free(&mut x, &du, 1.0);
    let mut iteration = 0;
    loop {
        let min_j = p.problem.min_jacobian(&x).0;
        let f_norm = run.f_norm;
        let entry = |residual: f64, energy: f64, notes: Vec<Note>| IterationLog {
            step: 1.0,
            notes,
            ..IterationLog::at(step, lam, iteration, residual, f_norm, energy, min_j)
        };
        let r = match p.residual(&x, lam) {
            Ok(r) => r,
            Err(AssemblyError::Inverted { element, j }) => {
                run.log.push(entry(f64::NAN, f64::INFINITY, vec![Note::InadmissibleStart { element }]));
                return Ok(Err(Failure::InadmissibleState { load_step: step, element, j }));
            }
            Err(e) => return Err(SolveError::InitialState { load_step: step, source: e }),
        };
        let residual = norm(&r);
        run.residual = residual;
        // The potential is for the log only: evaluated where the step ends, not at every
        // iterate (an energy assembly each).
        let energy = if residual <= tol { p.potential(&x, lam).0 } else { f64::NAN };
        if !residual.is_finite() || !lam.is_finite() {
            run.log.push(entry(residual, energy, Vec::new()));
            return Ok(Err(Failure::NonFinite { load_step: step, iteration }));
        }
        if residual <= tol {
            run.log.push(entry(residual, energy, vec![Note::Converged]));
            return Ok(Ok((x, lam, du)));
        }
        if iteration >= options.max_iterations {
            run.log.push(entry(residual, energy, vec![Note::IterationLimit]));
            return Ok(Err(Failure::IterationLimit {
                load_step: step,
                load_steps: 0,
                iterations: options.max_iterations,
                residual,
                tolerance: tol,
            }));
        }
        match p.factor_indefinite(&x, lam) {
            Ok(_) => {}
            Err(SolveError::Assembly(AssemblyError::Inverted { element, j })) => {
                run.log.push(entry(residual, energy, vec![Note::InadmissibleStart { element }]));
                return Ok(Err(Failure::InadmissibleState { load_step: step, element, j }));
            }
            Err(e @ SolveError::SingularPivot { .. }) => {
                run.log.push(entry(residual, energy, vec![Note::TangentNotFactored { error: e.to_string() }]));
                return Ok(Err(Failure::LinearSolverError { load_step: step, error: e.to_string() }));
            }
            Err(e) => return Err(e),
        }
        let mut dur = r;
        p.solve(&mut dur)?;
        let mut dut = match load_vector(p, &x) {
            Ok(q) => q,
            Err(e) => return Err(SolveError::InitialState { load_step: step, source: e }),
        };
        p.solve(&mut dut)?;
        // ‖Δu + δu_r + δλ δu_t‖² = Δl²: a δλ² + b δλ + c = 0.
        let base: Vec<f64> = du.iter().zip(&dur).map(|(a, b)| a + b).collect();
        let a = dot(&dut, &dut);
        let b = 2.0 * dot(&dut, &base);
        let c = dot(&base, &base) - arc * arc;
        let disc = b * b - 4.0 * a * c;
        if disc.is_nan() || disc < 0.0 || a == 0.0 {
            run.log.push(entry(residual, energy, vec![Note::NoArcLengthRoot]));
            return Ok(Err(Failure::NoArcLengthRoot { load_step: step, iteration }));
        }
        // The two roots without cancellation.
        let qq = -0.5 * (b + b.signum() * disc.sqrt());
        let roots = if qq == 0.0 { [0.0, 0.0] } else { [qq / a, c / qq] };
        let forward = |dl: f64| du.iter().zip(&base).zip(&dut).map(|((d, s), t)| d * (s + dl * t)).sum::<f64>();
        let dl = if forward(roots[0]) >= forward(roots[1]) { roots[0] } else { roots[1] };
        run.log.push(entry(residual, energy, Vec::new()));
        for ((d, s), t) in du.iter_mut().zip(&base).zip(&dut) {
            *d = s + dl * t;
        }
        lam += dl;
        x.copy_from_slice(x_done);
        p.problem.dofs().add_free(&mut x, &du, 1.0);
        iteration += 1;
        run.newton += 1;
    }
}

/// Newton at a fixed load factor with the indefinite factorization (no line search: the
/// start is on the path's chord, close to the point), `None` once converged.
fn fixed_load_newton(
    p: &mut Driver<'_, '_>,
    run: &mut Run,
    x: &mut [f64],
    lam: f64,
    tol: f64,
    step: usize,
    max_iterations: usize,
) -> Result<Option<Failure>, SolveError> {
    for iteration in 0..=max_iterations {
        let min_j = p.problem.min_jacobian(x).0;
        // Residual and energy are filled in once known (NaN in the entry of a state whose
        // residual cannot be evaluated).
        let mut entry = IterationLog {
            step: 1.0,
            relative_residual: f64::NAN,
            ..IterationLog::at(step, lam, iteration, f64::NAN, run.f_norm, f64::NAN, min_j)
        };
        let r = match p.residual(x, lam) {
            Ok(r) => r,
            Err(AssemblyError::Inverted { element, j }) => {
                entry.notes.push(Note::InadmissibleStart { element });
                run.log.push(entry);
                return Ok(Some(Failure::InadmissibleState { load_step: step, element, j }));
            }
            Err(e) => return Err(SolveError::InitialState { load_step: step, source: e }),
        };
        let residual = norm(&r);
        run.residual = residual;
        entry.residual = residual;
        entry.relative_residual = if run.f_norm > 0.0 { residual / run.f_norm } else { 0.0 };
        if residual <= tol {
            entry.energy = p.potential(x, lam).0;
        }
        if !residual.is_finite() {
            run.log.push(entry);
            return Ok(Some(Failure::NonFinite { load_step: step, iteration }));
        }
        if residual <= tol {
            entry.notes.push(Note::Converged);
            run.log.push(entry);
            return Ok(None);
        }
        if iteration == max_iterations {
            entry.notes.push(Note::IterationLimit);
            run.log.push(entry);
            break;
        }
        match p.factor_indefinite(x, lam) {
            Ok(_) => {}
            Err(SolveError::Assembly(AssemblyError::Inverted { element, j })) => {
                run.log.push(entry);
                return Ok(Some(Failure::InadmissibleState { load_step: step, element, j }));
            }
            Err(e @ SolveError::SingularPivot { .. }) => {
                run.log.push(entry);
                return Ok(Some(Failure::LinearSolverError { load_step: step, error: e.to_string() }));
            }
            Err(e) => return Err(e),
        }
        let mut d = r;
        p.solve(&mut d)?;
        run.log.push(entry);
        p.problem.dofs().add_free(x, &d, 1.0);
        run.newton += 1;
    }
    Ok(Some(Failure::IterationLimit {
        load_step: step,
        load_steps: 0,
        iterations: max_iterations,
        residual: run.residual,
        tolerance: tol,
    }))
}
