//! What a solve reports: its status and why it stopped short ([`Failure`]), the log of
//! every iterate with what happened there ([`Note`]), the load steps it attempted,
//! timings, and the solution itself.

use crate::linear::{SolveReport, SolverInfo};
use std::fmt;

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
    /// counted ([`NewtonOptions::stability`](crate::NewtonOptions::stability), and always along an arc-length path): 0 is a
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
                } else if cause.is_retryable() && increment.is_finite() {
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
    /// The entry of an iterate of load step `load_step` at load factor `load_factor`: its
    /// residual, relative to `reference` (0 where that is 0), energy and min J; no step
    /// taken from it yet, no shift, no notes.
    pub(crate) fn at(
        load_step: usize,
        load_factor: f64,
        iteration: usize,
        residual: f64,
        reference: f64,
        energy: f64,
        min_j: f64,
    ) -> Self {
        IterationLog {
            load_step,
            load_factor,
            iteration,
            residual,
            relative_residual: if reference > 0.0 { residual / reference } else { 0.0 },
            energy,
            min_j,
            step: 0.0,
            shift: 0.0,
            notes: Vec::new(),
        }
    }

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
    pub(crate) fn add(&mut self, report: &SolveReport) {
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

impl Failure {
    /// Whether a smaller load increment can cure a failed step. A linear solver that stops
    /// short or fails is not cured by a smaller load, only by other solver settings.
    pub(crate) fn is_retryable(&self) -> bool {
        matches!(
            self,
            Failure::IterationLimit { .. }
                | Failure::Unstable { .. }
                | Failure::Diverged { .. }
                | Failure::LineSearchFailed { .. }
                | Failure::IndefiniteTangent { .. }
                | Failure::InadmissibleState { .. }
                | Failure::NonFinite { .. }
        )
    }
}
