//! Static equilibrium of an elastic body: one linear solve, or Newton with a line search
//! on the total potential energy ([`newton`](crate::newton) over a
//! [`StaticProblem`](crate::StaticProblem)).

use crate::cholesky::Ordering;
use crate::driver::{norm, Driver};
use crate::iterative::CgOptions;
use crate::linear::{LinearSolver, SymmetricSolver};
use crate::newton::{NewtonOptions, Predictor};
use crate::outcome::{Failure, IterationLog, Note, StaticSolution, Status};
use crate::problem::{FollowerLoad, Problem, StaticProblem};
use crate::SolveError;
use tetfem_assembly::{Assembler, DofMap};

/// Settings of a static solve: Newton's settings and the linear solver.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StaticOptions {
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
    /// factorization per load step, direct solver only).
    pub stability: bool,
    /// Inexact Newton ([`NewtonOptions::inexact`]).
    pub inexact: bool,
    /// How each linear system (K u = r) is solved, with that solver's settings.
    pub solver: LinearSolver,
}

impl Default for StaticOptions {
    fn default() -> Self {
        let n = NewtonOptions::default();
        StaticOptions {
            rtol: n.rtol,
            max_iterations: n.max_iterations,
            load_steps: n.load_steps,
            min_load_increment: n.min_load_increment,
            predictor: n.predictor,
            armijo: n.armijo,
            max_halvings: n.max_halvings,
            stability: n.stability,
            inexact: n.inexact,
            solver: LinearSolver::default(),
        }
    }
}

impl StaticOptions {
    /// Newton's part of the settings.
    pub fn newton(&self) -> NewtonOptions {
        NewtonOptions {
            rtol: self.rtol,
            max_iterations: self.max_iterations,
            load_steps: self.load_steps,
            min_load_increment: self.min_load_increment,
            predictor: self.predictor,
            armijo: self.armijo,
            max_halvings: self.max_halvings,
            stability: self.stability,
            inexact: self.inexact,
        }
    }

    /// These settings with the direct solver and the given ordering.
    pub fn with_ordering(self, ordering: Ordering) -> Self {
        StaticOptions { solver: LinearSolver::Direct { ordering }, ..self }
    }

    /// These settings with the conjugate-gradient solver.
    pub fn with_cg(self, cg: CgOptions) -> Self {
        StaticOptions { solver: LinearSolver::ConjugateGradient(cg), ..self }
    }
}

/// Linear statics: one assembly of K at the rest state and one solve, u_f = K_ff⁻¹ r with
/// r = f_ext + f_int(X + u_prescribed) on the free DOFs, which for a linear material is
/// f_ext − K u_prescribed: prescribed displacements move to the right-hand side.
///
/// # Errors
/// [`SolveError::NotPositiveDefinite`] if K is singular on the free DOFs (the body can move
/// rigidly, or a part of it is not held), and errors of the assembly.
pub fn solve_linear(
    asm: &Assembler,
    dofs: &DofMap,
    f_ext: &[f64],
    options: &StaticOptions,
) -> Result<StaticSolution, SolveError> {
    solve_linear_using(asm, dofs, f_ext, options, options.solver.build().as_mut())
}

/// [`solve_linear`] with a solver of the caller's (a [`MemoryGuard`](crate::memory::MemoryGuard)
/// around the one `options` names, say) instead of `options.solver`.
///
/// # Errors
/// As [`solve_linear`], and the solver's own.
pub fn solve_linear_using(
    asm: &Assembler,
    dofs: &DofMap,
    f_ext: &[f64],
    options: &StaticOptions,
    solver: &mut dyn SymmetricSolver,
) -> Result<StaticSolution, SolveError> {
    let mut problem = StaticProblem::new(asm, dofs, f_ext)?;
    linear_solve(&mut problem, solver, options.rtol)
}

/// Correction solves after the first, at most, when its residual misses the tolerance.
const REFINEMENTS: usize = 2;

/// One linear solve of `problem` about its rest state: u_f = K_ff⁻¹ r(X + u_prescribed),
/// K the tangent at rest. Exact for a linear problem; for a nonlinear one, its
/// linearization.
///
/// # Errors
/// [`SolveError::NotPositiveDefinite`] if K is singular on the free DOFs, errors of the
/// assembly.
pub fn linear_solve(
    problem: &mut dyn Problem,
    solver: &mut dyn SymmetricSolver,
    rtol: f64,
) -> Result<StaticSolution, SolveError> {
    let mut p = Driver::new(problem, solver)?;
    p.assemble_once();
    let rest = p.problem.rest_positions().to_vec();
    let mut x = p.problem.dofs().prescribed_positions(&rest);
    p.factor(&rest, 1.0, 0.0)?;
    let mut u = p.residual(&x, 1.0)?;
    let r0 = norm(&u);
    let reference = p.problem.load_norm().max(r0);
    p.solve(&mut u)?;
    p.problem.dofs().add_free(&mut x, &u, 1.0);
    let mut r = p.residual(&x, 1.0)?;
    let mut residual = norm(&r);
    let tol = (rtol * reference).max(p.residual_floor());
    // Iterative refinement with the same factor: near incompressibility (κ/μ in the
    // thousands) one triangular solve can leave a residual just above the tolerance; a
    // correction solve recovers the digits at the cost of a back-substitution.
    for _ in 0..REFINEMENTS {
        let accurate = residual.is_nan() || residual <= tol.max(1e-6 * reference);
        if accurate || p.stopped.is_some() {
            break;
        }
        let mut refined = x.clone();
        p.solve(&mut r)?;
        p.problem.dofs().add_free(&mut refined, &r, 1.0);
        let next = p.residual(&refined, 1.0)?;
        let next_norm = norm(&next);
        if next_norm.is_nan() || next_norm >= residual {
            // No gain (an ill-posed system): keep the first solution and its residual.
            break;
        }
        (x, r, residual) = (refined, next, next_norm);
    }
    let (min_j, _) = p.problem.min_jacobian(&x);
    let log = |iteration, residual: f64, min_j, step, note: Note| IterationLog {
        step,
        notes: vec![note],
        ..IterationLog::at(1, 1.0, iteration, residual, reference, f64::NAN, min_j)
    };
    let iterations = vec![log(0, r0, 1.0, 1.0, Note::RestState), log(1, residual, min_j, 0.0, Note::LinearSolve)];
    let status = if let Some(report) = p.stopped {
        Status::NotConverged(Failure::LinearSolverStopped { report })
    } else if !residual.is_finite() || !reference.is_finite() {
        Status::NotConverged(Failure::NonFinite { load_step: 1, iteration: 1 })
    } else if residual <= tol.max(1e-6 * reference) {
        Status::Converged
    } else {
        Status::NotConverged(Failure::InaccurateLinearSolve { residual, tolerance: tol })
    };
    let load_factor = if status.is_converged() { 1.0 } else { 0.0 };
    Ok(p.finish(x, status, iterations, residual, 0, load_factor, Vec::new()))
}

/// Nonlinear statics by Newton's method with the true tangent and a backtracking
/// (Armijo) line search on the total potential energy Π(x) = E(x) − f_ext·(x − X).
///
/// - A trial step where any element has J ≤ 0 (infinite energy) is halved.
/// - Near the solution the energy change drops below the roundoff of Π itself; there a
///   step is accepted if it lowers ‖r‖, so tight tolerances are reached instead of
///   stalling.
/// - If the tangent is not positive definite, a diagonal shift, grown tenfold until the
///   factorization succeeds, gives a descent direction; the log says so.
/// - Converged when ‖r‖ ≤ max(rtol·max(‖f_ext‖, ‖r₀‖), floor), with a roundoff floor
///   relative to K·L: the same scene converges the same way in any units.
///
/// See [`newton`](crate::newton) for the safeguards. A run that stops early returns `Ok` with [`Status::NotConverged`] and its last iterate.
///
/// # Errors
/// [`SolveError::NotPositiveDefinite`] if K is singular at the rest state (the body can
/// move rigidly), [`SolveError::InitialState`] if the starting state is inadmissible.
pub fn solve_newton(
    asm: &Assembler,
    dofs: &DofMap,
    f_ext: &[f64],
    options: &StaticOptions,
) -> Result<StaticSolution, SolveError> {
    solve_newton_with(asm, dofs, f_ext, None, options)
}

/// [`solve_newton`] with an additional follower load (see [`StaticProblem`] for its
/// tangent and [`newton`](crate::newton) for its line search). A load without a Jacobian leaves the
/// tangent elastic: Newton then converges linearly, at a rate set by the load's stiffness
/// relative to the body's, and may stall where that ratio nears 1.
///
/// # Errors
/// As [`solve_newton`].
pub fn solve_newton_with(
    asm: &Assembler,
    dofs: &DofMap,
    f_ext: &[f64],
    follower: Option<&dyn FollowerLoad>,
    options: &StaticOptions,
) -> Result<StaticSolution, SolveError> {
    solve_newton_using(asm, dofs, f_ext, follower, options, options.solver.build().as_mut())
}

/// [`solve_newton_with`] with a solver of the caller's (a
/// [`MemoryGuard`](crate::memory::MemoryGuard) around the one `options` names, say) instead
/// of `options.solver`.
///
/// # Errors
/// As [`solve_newton`], and the solver's own.
pub fn solve_newton_using(
    asm: &Assembler,
    dofs: &DofMap,
    f_ext: &[f64],
    follower: Option<&dyn FollowerLoad>,
    options: &StaticOptions,
    solver: &mut dyn SymmetricSolver,
) -> Result<StaticSolution, SolveError> {
    solve_newton_observed_using(asm, dofs, f_ext, follower, options, solver, &mut |_, _| {})
}

/// [`solve_newton_using`], calling `observe` with the rest state and every converged load
/// step (see [`newton_observed`](crate::newton_observed)).
///
/// # Errors
/// As [`solve_newton`], and the solver's own.
pub fn solve_newton_observed_using(
    asm: &Assembler,
    dofs: &DofMap,
    f_ext: &[f64],
    follower: Option<&dyn FollowerLoad>,
    options: &StaticOptions,
    solver: &mut dyn SymmetricSolver,
    observe: &mut dyn FnMut(&crate::PathPoint, &[f64]),
) -> Result<StaticSolution, SolveError> {
    let mut problem = StaticProblem::new(asm, dofs, f_ext)?;
    if let Some(load) = follower {
        problem = problem.with_follower(load);
    }
    crate::newton_observed(&mut problem, solver, &options.newton(), observe)
}

/// Arc-length continuation ([`arc_length`](crate::arc_length)) of static elasticity: the
/// assembler's elements under the dead load `f_ext` and an optional follower load, both
/// scaled by the path's load factor, from rest to the full load; `observe` sees every
/// converged point with its positions.
///
/// # Errors
/// As [`arc_length`](crate::arc_length), and [`StaticProblem::new`]'s.
pub fn solve_arc_length_using(
    asm: &Assembler,
    dofs: &DofMap,
    f_ext: &[f64],
    follower: Option<&dyn FollowerLoad>,
    options: &crate::ArcLengthOptions,
    solver: &mut dyn SymmetricSolver,
    observe: &mut dyn FnMut(&crate::PathPoint, &[f64]),
) -> Result<StaticSolution, SolveError> {
    let mut problem = StaticProblem::new(asm, dofs, f_ext)?;
    if let Some(load) = follower {
        problem = problem.with_follower(load);
    }
    crate::arc_length(&mut problem, solver, options, observe)
}
