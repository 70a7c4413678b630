//! Newton's method over a [`Problem`] with any [`SymmetricSolver`]: a backtracking line
//! search on the potential, rejection of inadmissible trial states, a diagonal shift for
//! indefinite tangents, and load stepping.

use crate::cholesky::Inertia;
use crate::linear::{SolveReport, SolverInfo, SymmetricSolver};
use crate::problem::Problem;
use crate::SolveError;
use sprs::CsMat;
use std::fmt;
use std::time::Instant;
use tetfem_assembly::{AssemblyError, ReducedMatrix, StiffnessMatrix};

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

/// One attempted load step.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct StepRecord {
    /// The load factor it started from (that of the last converged state).
    pub load_factor_start: f64,
    /// The load factor it aimed at.
    pub load_factor: f64,
    /// Newton iterations it took.
    pub iterations: usize,
    /// Whether a predictor moved the free DOFs before Newton started.
    pub predicted: bool,
    /// Why it failed (and was cut back, or ended the run); `None` if it converged.
    pub failure: Option<Failure>,
    /// Negative eigenvalues of the tangent at the converged state, where they were
    /// counted ([`NewtonOptions::stability`], and always along an arc-length path): 0 is a
    /// stable equilibrium, more an unstable one (past a limit or bifurcation point).
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub negative_eigenvalues: Option<usize>,
    /// The arc length of the step, for arc-length continuation (in metres: the norm of the
    /// free DOFs' increment).
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub arc_length: Option<f64>,
}

/// How a solve ended.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
#[cfg_attr(feature = "serde", serde(tag = "status", content = "reason", rename_all = "snake_case"))]
pub enum Status {
    /// The residual met the tolerance.
    Converged,
    /// The iteration stopped before the tolerance was met; the positions are the last
    /// iterate, not a solution.
    NotConverged(Failure),
}

impl Status {
    /// Whether the solve converged.
    pub fn is_converged(&self) -> bool {
        matches!(self, Status::Converged)
    }

    /// Why the solve stopped short, if it did.
    pub fn failure(&self) -> Option<&Failure> {
        match self {
            Status::Converged => None,
            Status::NotConverged(f) => Some(f),
        }
    }
}

/// Why a solve stopped before its tolerance was met.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
#[cfg_attr(feature = "serde", serde(tag = "kind", rename_all = "snake_case"))]
#[non_exhaustive]
pub enum Failure {
    /// The iteration limit of a load step was reached.
    IterationLimit {
        /// Load step, from 1.
        load_step: usize,
        /// Load steps in all.
        load_steps: usize,
        /// The limit.
        iterations: usize,
        /// ‖r‖ reached, in newtons.
        residual: f64,
        /// ‖r‖ needed, in newtons.
        tolerance: f64,
    },
    /// The iterations of a load step ran into indefinite tangents (shifted to be
    /// factored) and did not converge: the held body lost stability within the step.
    Unstable {
        /// Load step, from 1.
        load_step: usize,
        /// Iterations taken.
        iterations: usize,
        /// How many of them had an indefinite tangent.
        indefinite: usize,
    },
    /// The residual grew beyond any use (a millionfold of the step's reference): the
    /// iteration left the neighbourhood of an equilibrium.
    Diverged {
        /// Load step, from 1.
        load_step: usize,
        /// Iteration within the load step.
        iteration: usize,
        /// ‖r‖ reached, in newtons.
        residual: f64,
        /// The step's reference ‖r‖, in newtons.
        reference: f64,
    },
    /// No step along the Newton direction was acceptable.
    LineSearchFailed {
        /// Load step, from 1.
        load_step: usize,
        /// Load steps in all.
        load_steps: usize,
        /// Iteration within the load step.
        iteration: usize,
        /// ‖r‖ at the iterate, in newtons.
        residual: f64,
    },
    /// The tangent stayed indefinite however much it was shifted.
    IndefiniteTangent {
        /// Load step, from 1.
        load_step: usize,
        /// Iteration within the load step.
        iteration: usize,
        /// The largest diagonal shift tried.
        shift: f64,
    },
    /// An accepted state turned out inadmissible (an element inverted).
    InadmissibleState {
        /// Load step, from 1.
        load_step: usize,
        /// The element.
        element: usize,
        /// Its det F.
        j: f64,
    },
    /// The residual, the energy or the positions are not finite numbers (a load or a
    /// prescribed displacement beyond what floating point can carry).
    NonFinite {
        /// Load step, from 1.
        load_step: usize,
        /// Iteration within the load step.
        iteration: usize,
    },
    /// The linear solver stopped before its tolerance.
    LinearSolverStopped {
        /// Its report of the solve.
        report: SolveReport,
    },
    /// The full load was not reached: a step failed at the smallest increment allowed
    /// (or for a reason a smaller one cannot cure). The positions are the last converged
    /// state.
    LoadNotReached {
        /// The load factor of the last converged state (0: the rest state).
        load_factor: f64,
        /// The load factor the last attempt aimed at.
        attempted: f64,
        /// Its increment (NaN on an arc-length path, whose steps are arcs).
        increment: f64,
        /// Why it failed.
        cause: Box<Failure>,
    },
    /// An arc-length path took its allowed number of steps without reaching the full
    /// load (it may have turned back).
    PathStepLimit {
        /// The steps taken.
        steps: usize,
    },
    /// The arc-length constraint had no real root: the step's sphere misses the path.
    NoArcLengthRoot {
        /// Step, from 1.
        load_step: usize,
        /// Corrector iteration.
        iteration: usize,
    },
    /// The linear solver failed.
    LinearSolverError {
        /// Load step, from 1.
        load_step: usize,
        /// What it reported, in words.
        error: String,
    },
    /// After a linear solve the residual is still above the tolerance: K is
    /// ill-conditioned.
    InaccurateLinearSolve {
        /// ‖r‖ after the solve, in newtons.
        residual: f64,
        /// ‖r‖ needed, in newtons.
        tolerance: f64,
    },
}

impl fmt::Display for Failure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Failure::IterationLimit { load_step, load_steps, iterations, residual, tolerance } => {
                write!(f, "load step {load_step}")?;
                // Arc-length paths have no set number of steps, and after cutbacks a run
                // takes more than it was asked for.
                if *load_steps > 0 && load_step <= load_steps {
                    write!(f, "/{load_steps}")?;
                }
                write!(
                    f,
                    ": {iterations} Newton iterations without reaching the tolerance (residual {residual:e} N, \
                     needed {tolerance:e} N)"
                )
            }
            Failure::Unstable { load_step, iterations, indefinite } => write!(
                f,
                "load step {load_step}: no equilibrium in {iterations} Newton iterations, {indefinite} of them with an \
                 indefinite tangent: the held body loses stability in this step (it buckles or snaps through, or a \
                 follower load exceeds what it can carry); control = \"arc_length\" follows the path past a limit point"
            ),
            Failure::Diverged { load_step, iteration, residual, reference } => write!(
                f,
                "load step {load_step}, iteration {iteration}: the residual grew to {residual:.3e} N from \
                 {reference:.3e} N: Newton diverged"
            ),
            Failure::PathStepLimit { steps } => write!(
                f,
                "the arc-length path took {steps} steps without reaching the full load (it may turn back before it, \
                 or need more steps: arc_length_max_steps)"
            ),
            Failure::NoArcLengthRoot { load_step, iteration } => write!(
                f,
                "step {load_step}, iteration {iteration}: the arc-length constraint has no real root (the step is \
                 too long for the path's curvature)"
            ),
            Failure::LineSearchFailed { load_step, load_steps, iteration, residual } => write!(
                f,
                "load step {load_step}/{load_steps}, iteration {iteration}: the line search found no acceptable step \
                 (residual {residual:e} N); try more load steps"
            ),
            Failure::IndefiniteTangent { load_step, iteration, shift } => write!(
                f,
                "load step {load_step}, iteration {iteration}: the tangent is not positive definite even shifted by \
                 {shift:.2e}: the held body has lost stability there (it buckles or snaps through, or a follower \
                 load exceeds what it can carry)"
            ),
            Failure::InadmissibleState { load_step, element, j } => {
                write!(f, "load step {load_step}: element {element} is inverted (det F = {j:e})")
            }
            Failure::NonFinite { load_step, iteration } => write!(
                f,
                "load step {load_step}, iteration {iteration}: the residual or energy is not a finite number; \
                 are the loads and prescribed displacements within range?"
            ),
            Failure::LinearSolverStopped { report } => {
                write!(f, "the linear solver stopped after {} iterations", report.iterations)?;
                if let Some(r) = report.relative_residual {
                    write!(f, " at relative residual {r:.2e}")?;
                }
                write!(f, "; allow more iterations (cg_max_iterations) or use the direct solver")
            }
            Failure::LoadNotReached { load_factor, attempted, increment, cause } => {
                write!(f, "reached {:.4} % of the load: ", 100.0 * load_factor)?;
                if attempted.is_finite() {
                    write!(f, "the step to {:.4} % failed ({cause})", 100.0 * attempted)?;
                } else {
                    write!(f, "the next step failed ({cause})")?;
                }
                // An arc-length path has no load increment (NaN): its arc was cut instead.
                if matches!(**cause, Failure::Unstable { .. }) && increment.is_finite() {
                    write!(
                        f,
                        "; cut back to an increment of {increment:.1e} of the load, the smallest allowed \
                         (min_load_increment), it found no stable state beyond {:.4} %",
                        100.0 * load_factor
                    )?;
                } else if retryable(cause) && increment.is_finite() {
                    write!(
                        f,
                        "; it was cut back to an increment of {increment:.1e} of the load, the smallest allowed \
                         (min_load_increment): allow smaller increments, or reduce the load or the prescribed motion"
                    )?;
                }
                Ok(())
            }
            Failure::LinearSolverError { load_step, error } => write!(f, "load step {load_step}: {error}"),
            Failure::InaccurateLinearSolve { residual, tolerance } => {
                write!(f, "residual {residual:e} after the linear solve exceeds {tolerance:e}: K is ill-conditioned")
            }
        }
    }
}

/// What happened at one iterate, for the log.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
#[cfg_attr(feature = "serde", serde(tag = "event", rename_all = "snake_case"))]
#[non_exhaustive]
pub enum Note {
    /// The rest state of a linear solve.
    RestState,
    /// The state after a linear solve.
    LinearSolve,
    /// The tolerance is met here.
    Converged,
    /// The iteration limit is reached here.
    IterationLimit,
    /// The tangent was shifted by this much to make it positive definite.
    TangentShifted {
        /// The shift.
        shift: f64,
    },
    /// The tangent could not be factored (with the solver's message).
    TangentNotFactored {
        /// The solver's message.
        error: String,
    },
    /// This many trial steps inverted an element and were halved.
    InvertedTrials {
        /// How many.
        count: usize,
    },
    /// The step was accepted because the true residual dropped enough (a follower load
    /// makes the frozen-load merit only a model).
    AcceptedOnResidualDecreaseFollower,
    /// The energy change was within roundoff; the step was accepted because ‖r‖ dropped.
    AcceptedOnResidualDecreaseRoundoff,
    /// The step was shortened for sufficient decrease.
    Shortened,
    /// No acceptable step was found.
    LineSearchFailed,
    /// The residual grew a millionfold: the step is given up.
    Diverged,
    /// The step's starting state folds this element (the increment of prescribed motion
    /// is too large for it).
    InadmissibleStart {
        /// The element.
        element: usize,
    },
    /// The arc-length constraint has no real root from this iterate.
    NoArcLengthRoot,
    /// The number of negative eigenvalues of the tangent changed between this converged
    /// state and the one before: the path crossed a limit point (snap-through) or a
    /// bifurcation (buckling) in between.
    StabilityChanged {
        /// Negative eigenvalues at the previous converged state.
        before: usize,
        /// Negative eigenvalues here.
        now: usize,
    },
}

impl fmt::Display for Note {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Note::RestState => f.write_str("rest state"),
            Note::LinearSolve => f.write_str("linear solve"),
            Note::Converged => f.write_str("converged"),
            Note::IterationLimit => f.write_str("iteration limit"),
            Note::TangentShifted { shift } => write!(f, "tangent not positive definite: shifted by {shift:.2e}"),
            Note::TangentNotFactored { error } => write!(f, "tangent could not be factored: {error}"),
            Note::InvertedTrials { count } => write!(f, "{count} trial step(s) inverted an element: halved"),
            Note::AcceptedOnResidualDecreaseFollower => f.write_str("accepted on residual decrease (follower load)"),
            Note::AcceptedOnResidualDecreaseRoundoff => {
                f.write_str("energy change within roundoff: accepted on residual decrease")
            }
            Note::Shortened => f.write_str("step shortened for sufficient decrease"),
            Note::LineSearchFailed => f.write_str("line search failed"),
            Note::Diverged => f.write_str("diverged: residual a millionfold the step's start"),
            Note::InadmissibleStart { element } => write!(f, "the starting state inverts element {element}"),
            Note::NoArcLengthRoot => f.write_str("the arc-length constraint has no real root"),
            Note::StabilityChanged { before, now } => write!(
                f,
                "the tangent's negative eigenvalues went from {before} to {now}: a limit point (snap-through) or \
                 a bifurcation (buckling) lies in the last step{}",
                if *now > *before { "; this state is unstable" } else { "" }
            ),
        }
    }
}

/// One Newton iterate: its residual and energy, and the step taken from it.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct IterationLog {
    /// Load step, from 1 (the step after this many converged ones, less one).
    pub load_step: usize,
    /// The load factor the step aims at (a cut-back attempt repeats `load_step` with a
    /// smaller one).
    pub load_factor: f64,
    /// Iteration within the load step, from 0 (the start of the step).
    pub iteration: usize,
    /// ‖r‖ on the free DOFs, in newtons.
    pub residual: f64,
    /// ‖r‖ divided by the convergence reference.
    pub relative_residual: f64,
    /// Total potential energy E(x) − f_ext·(x − X), in joules.
    pub energy: f64,
    /// Smallest det F over the elements.
    pub min_j: f64,
    /// Line-search step length taken from this iterate (0 for the last one).
    pub step: f64,
    /// Diagonal shift that made the tangent factorizable (0 when none was needed).
    pub shift: f64,
    /// What happened, in order.
    pub notes: Vec<Note>,
}

impl IterationLog {
    /// The notes in words, joined by "; ".
    pub fn note_text(&self) -> String {
        self.notes.iter().map(ToString::to_string).collect::<Vec<_>>().join("; ")
    }
}

/// Wall time spent in each stage, in seconds.
#[derive(Debug, Clone, Default, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct Timings {
    /// Tangent assembly (and reduction to free DOFs).
    pub assembly: f64,
    /// Residual and energy evaluations.
    pub residual: f64,
    /// Symbolic analysis and ordering.
    pub analysis: f64,
    /// Numeric factorizations (or preconditioner setups).
    pub factorization: f64,
    /// Triangular solves (or conjugate-gradient iterations).
    pub solve: f64,
}

/// The linear solves of one nonlinear or linear solve, summed from the solver's reports.
#[derive(Debug, Clone, Default, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct LinearSolveStats {
    /// Linear solves.
    pub solves: usize,
    /// Iterations of the iterative solver in all (0 for a direct solver).
    pub iterations: usize,
    /// The largest relative residual any solve ended with, where the solver measured it.
    pub max_relative_residual: Option<f64>,
}

impl LinearSolveStats {
    fn add(&mut self, report: &SolveReport) {
        self.solves += 1;
        self.iterations += report.iterations;
        if let Some(r) = report.relative_residual {
            self.max_relative_residual = Some(self.max_relative_residual.map_or(r, |m| m.max(r)));
        }
    }
}

/// The result of a solve.
#[derive(Debug, Clone, PartialEq)]
pub struct StaticSolution {
    /// Final positions, flat, all DOFs.
    pub positions: Vec<f64>,
    /// Whether it converged.
    pub status: Status,
    /// Per-iterate log (for a linear solve: the rest state and the solution).
    pub iterations: Vec<IterationLog>,
    /// Final ‖r‖ on the free DOFs.
    pub residual: f64,
    /// Time per stage.
    pub timings: Timings,
    /// Newton iterations in all (0 for a linear solve).
    pub newton_iterations: usize,
    /// The linear solver and what it stored.
    pub solver: SolverInfo,
    /// The linear solves, from the solver's reports.
    pub linear: LinearSolveStats,
    /// The load factor the positions are in equilibrium with: 1 when converged, less
    /// when the full load was not reached (0: the rest state).
    pub load_factor: f64,
    /// Every load step attempted, in order (empty for a linear solve).
    pub steps: Vec<StepRecord>,
}

impl StaticSolution {
    /// Displacement u = x − X.
    pub fn displacement(&self, rest: &[f64]) -> Vec<f64> {
        self.positions.iter().zip(rest).map(|(x, x0)| x - x0).collect()
    }
}

/// ‖v‖₂, scaled by max |vᵢ| so that the squares neither underflow nor overflow: residuals
/// of 1e-160 N (a scene in tiny units) are not zero, nor those of 1e160 N infinite. NaN if
/// any entry is NaN.
pub(crate) fn norm(v: &[f64]) -> f64 {
    let mut scale = 0.0f64;
    for &x in v {
        if x.is_nan() {
            return f64::NAN;
        }
        scale = scale.max(x.abs());
    }
    if scale == 0.0 || scale.is_infinite() {
        return scale;
    }
    scale * v.iter().map(|x| (x / scale) * (x / scale)).sum::<f64>().sqrt()
}

pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// A problem, its tangent in full and reduced form, a linear solver, and the clocks.
pub(crate) struct Driver<'p, 's> {
    pub problem: &'p mut dyn Problem,
    solver: &'s mut dyn SymmetricSolver,
    k_full: Option<StiffnessMatrix>,
    /// Whether the tangent is kept for later refills (Newton), or, for one linear solve,
    /// dropped once reduced and the reduced one handed to the solver, so that the
    /// factorization's peak memory holds neither.
    keep_full: bool,
    k_red: Option<ReducedMatrix>,
    /// The reduced tangent a one-shot solver handed back because its solves need it.
    k_kept: Option<CsMat<f64>>,
    /// Mean |K_ii| of the last reduced tangent, kept for after it is handed away.
    mean_diag: f64,
    analyzed: bool,
    pub timings: Timings,
    pub linear: LinearSolveStats,
    pub stopped: Option<SolveReport>,
    full: Vec<f64>,
}

impl<'p, 's> Driver<'p, 's> {
    pub fn new(problem: &'p mut dyn Problem, solver: &'s mut dyn SymmetricSolver) -> Result<Self, SolveError> {
        if problem.dofs().num_free() == 0 {
            return Err(SolveError::NothingFree);
        }
        let n = problem.dofs().num_dofs();
        if problem.rest_positions().len() != n {
            return Err(SolveError::InvalidMatrix {
                reason: format!("{} rest positions for {n} DOFs", problem.rest_positions().len()),
            });
        }
        // A solver that takes non-symmetric matrices gets the problem's exact tangent.
        problem.set_nonsymmetric_tangent(solver.takes_nonsymmetric());
        if solver.uses_near_null_space() {
            solver.set_near_null_space(crate::NearNullSpace::rigid_body(
                problem.rest_positions(),
                problem.dofs().free_dofs(),
            ));
        }
        let k_full = problem.new_tangent();
        Ok(Driver {
            problem,
            solver,
            k_full: Some(k_full),
            keep_full: true,
            k_red: None,
            k_kept: None,
            mean_diag: 0.0,
            analyzed: false,
            timings: Timings::default(),
            linear: LinearSolveStats::default(),
            stopped: None,
            full: vec![0.0; n],
        })
    }

    /// For a solve that assembles and factors once: the full tangent is dropped once
    /// reduced, and the reduced one is given to the solver's
    /// [`factor_owned`](SymmetricSolver::factor_owned). A second [`factor`](Self::factor)
    /// is an error.
    pub fn assemble_once(&mut self) {
        self.keep_full = false;
    }

    /// Free-DOF residual at x and load factor t.
    pub fn residual(&mut self, x: &[f64], t: f64) -> Result<Vec<f64>, AssemblyError> {
        let start = Instant::now();
        self.problem.residual(x, t, &mut self.full)?;
        let r = self.problem.dofs().free_dofs().iter().map(|&d| self.full[d]).collect();
        self.timings.residual += start.elapsed().as_secs_f64();
        Ok(r)
    }

    /// Potential and its roundoff.
    pub fn potential(&mut self, x: &[f64], t: f64) -> (f64, f64) {
        let start = Instant::now();
        let p = self.problem.potential(x, t);
        self.timings.residual += start.elapsed().as_secs_f64();
        p
    }

    /// Assembles the tangent at `x` and load factor `t` and reduces it to the free DOFs.
    fn assemble(&mut self, x: &[f64], t: f64) -> Result<(), SolveError> {
        let start = Instant::now();
        let Some(k_full) = self.k_full.as_mut() else {
            return Err(SolveError::InvalidMatrix {
                reason: "a solve that assembles once was asked to factor a second time".into(),
            });
        };
        self.problem.tangent(x, t, k_full)?;
        match &mut self.k_red {
            Some(k) => k.refill(k_full),
            None => self.k_red = Some(ReducedMatrix::new(k_full, self.problem.dofs())),
        }
        if !self.keep_full {
            self.k_full = None;
        }
        let k = self.k_red.as_ref().expect("assembled above").as_csmat();
        let s: f64 = k.diag_iter().map(|v| v.map_or(0.0, |v| v.abs())).sum();
        self.mean_diag = s / k.rows() as f64;
        self.timings.assembly += start.elapsed().as_secs_f64();
        Ok(())
    }

    /// The solver's symbolic analysis, the first time a tangent is at hand.
    fn analyze(&mut self) -> Result<(), SolveError> {
        if !self.analyzed {
            let k = self.k_red.as_ref().expect("assembled before analysis").as_csmat();
            let start = Instant::now();
            self.solver.analyze(k)?;
            self.analyzed = true;
            self.timings.analysis += start.elapsed().as_secs_f64();
        }
        Ok(())
    }

    /// Assembles (unless only the shift changed) and factors the tangent + shift·I,
    /// analyzing the pattern the first time.
    pub fn factor(&mut self, x: &[f64], t: f64, shift: f64) -> Result<(), SolveError> {
        if shift == 0.0 || self.k_red.is_none() {
            self.assemble(x, t)?;
        }
        self.analyze()?;
        let start = Instant::now();
        let result = if self.keep_full {
            let k = self.k_red.as_ref().expect("assembled above").as_csmat();
            self.solver.factor(k, shift)
        } else {
            let k = self.k_red.take().expect("assembled above").into_csmat();
            self.solver.factor_owned(k, shift).map(|kept| self.k_kept = kept)
        };
        self.timings.factorization += start.elapsed().as_secs_f64();
        result
    }

    /// Assembles the tangent at `x`, `t` and factors it whether or not it is definite
    /// (LDLᵀ), for solves past a limit point; returns its inertia.
    ///
    /// # Errors
    /// [`SolveError::Unsupported`] for a solver without an indefinite factorization,
    /// [`SolveError::SingularPivot`], and assembly errors.
    pub fn factor_indefinite(&mut self, x: &[f64], t: f64) -> Result<Inertia, SolveError> {
        self.assemble(x, t)?;
        self.analyze()?;
        let start = Instant::now();
        let k = self.k_red.as_ref().expect("assembled above").as_csmat();
        let result = self.solver.factor_indefinite(k, 0.0);
        self.timings.factorization += start.elapsed().as_secs_f64();
        result
    }

    /// Overwrites `rhs` with the solution for the last factored tangent; records the
    /// solver's report, and a solve that stopped short of its tolerance.
    pub fn solve(&mut self, rhs: &mut [f64]) -> Result<(), SolveError> {
        let start = Instant::now();
        let k = self.k_red.as_ref().map(ReducedMatrix::as_csmat).or(self.k_kept.as_ref());
        let result = match k {
            Some(k) => self.solver.solve(k, rhs),
            None => self.solver.solve_factored(rhs),
        }
        .map(|report| {
            self.linear.add(&report);
            if !report.converged {
                self.stopped = Some(report);
            }
        });
        self.timings.solve += start.elapsed().as_secs_f64();
        result
    }

    /// Mean |K_ii| of the reduced tangent: the scale of diagonal shifts.
    pub fn mean_diagonal(&self) -> f64 {
        self.mean_diag
    }

    /// A force below which a residual is roundoff: ε-level relative to K·L.
    pub fn residual_floor(&self) -> f64 {
        let k = self.mean_diag;
        let x0 = self.problem.rest_positions();
        let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
        for (d, &x) in x0.iter().enumerate() {
            lo[d % 3] = lo[d % 3].min(x);
            hi[d % 3] = hi[d % 3].max(x);
        }
        let diag = (0..3).map(|c| (hi[c] - lo[c]).powi(2)).sum::<f64>().sqrt();
        f64::EPSILON * k * diag * (self.problem.dofs().num_free() as f64).sqrt()
    }

    #[allow(clippy::too_many_arguments)]
    pub fn finish(
        self,
        positions: Vec<f64>,
        status: Status,
        iterations: Vec<IterationLog>,
        residual: f64,
        newton: usize,
        load_factor: f64,
        steps: Vec<StepRecord>,
    ) -> StaticSolution {
        StaticSolution {
            positions,
            status,
            iterations,
            residual,
            timings: self.timings,
            newton_iterations: newton,
            solver: self.solver.info(),
            linear: self.linear,
            load_factor,
            steps,
        }
    }

    /// The free DOFs' linear response to moving the fixed ones by `delta` (full length,
    /// zero on free DOFs), with the tangent last factored: Δu_f = −K_ff⁻¹ K_fp Δu_p.
    pub fn tangent_response(&mut self, delta: &[f64]) -> Result<Vec<f64>, SolveError> {
        let Some(k) = self.k_full.as_ref() else {
            return Err(SolveError::InvalidMatrix { reason: "no tangent kept for a prediction".into() });
        };
        let k = k.as_csmat();
        let dofs = self.problem.dofs();
        let mut rhs: Vec<f64> = dofs
            .free_dofs()
            .iter()
            .map(|&d| {
                let row = k.outer_view(d).expect("row of the full tangent");
                -row.iter().filter(|&(c, _)| dofs.is_fixed(c)).map(|(c, v)| v * delta[c]).sum::<f64>()
            })
            .collect();
        self.solve(&mut rhs)?;
        Ok(rhs)
    }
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
                let cutback = retryable(&failure) && 0.5 * (t - t_done) >= min_increment * (1.0 - 1e-12);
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
    let now = match p.factor_indefinite(x, t) {
        Ok(inertia) => inertia.negative,
        // A zero pivot: the state is singular, which the next state's count will tell.
        Err(SolveError::SingularPivot { .. }) => return None,
        Err(_) => return None,
    };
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

/// Whether a smaller load increment can cure a failed step. A linear solver that stops
/// short or fails is not cured by a smaller load, only by other solver settings.
fn retryable(failure: &Failure) -> bool {
    matches!(
        failure,
        Failure::IterationLimit { .. }
            | Failure::Unstable { .. }
            | Failure::Diverged { .. }
            | Failure::LineSearchFailed { .. }
            | Failure::IndefiniteTangent { .. }
            | Failure::InadmissibleState { .. }
            | Failure::NonFinite { .. }
    )
}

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
    let entry_at = |iteration, residual, reference: f64, energy, min_j| IterationLog {
        load_step: step,
        load_factor: t,
        iteration,
        residual,
        relative_residual: if reference > 0.0 { residual / reference } else { 0.0 },
        energy,
        min_j,
        step: 0.0,
        shift: 0.0,
        notes: Vec::new(),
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
