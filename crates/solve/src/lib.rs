#![doc = include_str!("../README.md")]
#![deny(missing_docs)]

mod amg;
mod arclength;
mod cholesky;
mod driver;
mod dynamics;
mod iterative;
mod linear;
mod lu;
pub mod memory;
mod newton;
mod outcome;
mod problem;
mod rigid;
mod statics;

pub use amg::{Multigrid, MultigridOptions, NearNullSpace};
pub use arclength::{arc_length, ArcLengthOptions, PathPoint};
pub use cholesky::{Cholesky, Inertia, Ordering, AUTO_NESTED_DISSECTION_MIN};
pub use dynamics::{FactorReuse, Integrator, Loads, Mass, MotionState, StableStep, TimeStepper};
pub use iterative::{CgOptions, CgReport, Pcg, Preconditioner};
pub use linear::{CgSolver, DirectSolver, LinearSolver, SolveReport, SolverInfo, SymmetricSolver};
pub use lu::LuSolver;
pub use newton::{newton, newton_observed, NewtonOptions, Predictor};
pub use outcome::{Failure, IterationLog, LinearSolveStats, Note, StaticSolution, Status, StepRecord, Timings};
pub use problem::{residual_difference, FollowerLoad, Problem, StaticLoads, StaticProblem};
pub use rigid::{unrestrained_parts, RigidMotion, Unrestrained};
pub use statics::{
    linear_solve, solve_arc_length_using, solve_linear, solve_linear_using, solve_newton, solve_newton_observed_using,
    solve_newton_using, solve_newton_with, StaticOptions,
};

use tetfem_assembly::AssemblyError;

/// Why a solve could not be carried out.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SolveError {
    /// The matrix is not positive definite: at the rest state this means the body (or a
    /// part of it) can move rigidly, because it is not held enough.
    #[error(
        "the stiffness matrix is not positive definite (pivot of free unknown {unknown}); \
             is the body held against rigid motion, and is every part of it connected to a fix?"
    )]
    NotPositiveDefinite {
        /// The free unknown (index among the free DOFs) whose pivot failed.
        unknown: usize,
    },
    /// A pivot of an LDLᵀ factorization is exactly zero: the matrix is singular there (a
    /// limit or bifurcation point of a path, or a part held by nothing).
    #[error(
        "the stiffness matrix is singular (zero pivot at free unknown {unknown}): the state is a \
             limit or bifurcation point, or a part is not held"
    )]
    SingularPivot {
        /// The free unknown (index among the free DOFs) whose pivot is zero.
        unknown: usize,
    },
    /// The solver cannot do what was asked of it.
    #[error("{reason}")]
    Unsupported {
        /// What, and what can.
        reason: String,
    },
    /// The matrix handed to the factorization is malformed.
    #[error("invalid matrix: {reason}")]
    InvalidMatrix {
        /// What is wrong, in words.
        reason: String,
    },
    /// An external solver library (PETSc) reported a failure.
    #[error("the {library} solver failed: {reason}")]
    External {
        /// The library.
        library: String,
        /// Its message, with where it failed.
        reason: String,
    },
    /// The fill-reducing ordering failed.
    #[error("ordering failed: {reason}")]
    Ordering {
        /// What is wrong, in words.
        reason: String,
    },
    /// Memory for the factorization could not be had.
    #[error("out of memory in {what}")]
    OutOfMemory {
        /// Which stage.
        what: String,
    },
    /// An allocation would need more memory than is available, so it was not attempted
    /// (see [`memory::MemoryGuard`]).
    #[error("{what} needs about {} of memory, more than the {} available ({available_from})", memory::human_bytes(*.needed), memory::human_bytes(*.available))]
    MemoryExceeded {
        /// What would have been allocated, in words.
        what: String,
        /// Bytes it needs.
        needed: u64,
        /// Bytes available when it was asked.
        available: u64,
        /// What said how much was available.
        available_from: String,
    },
    /// An explicit time step beyond the stable one: the motion would grow without bound.
    #[error(
        "time step dt = {dt:.4e} s exceeds central differences' stable step {stable_dt:.4e} s (2/ω_max with \
         damping, ω_max = {omega_max:.4e} rad/s the body's highest frequency): take dt ≤ {stable_dt:.4e} s \
         (0.9 of it leaves a margin for stiffening), or an implicit integrator, stable at any dt"
    )]
    UnstableTimeStep {
        /// The step asked for, s.
        dt: f64,
        /// The largest stable step, s.
        stable_dt: f64,
        /// The highest frequency, rad/s.
        omega_max: f64,
    },
    /// Every DOF is fixed: there is nothing to solve for.
    #[error("every degree of freedom is fixed: nothing to solve")]
    NothingFree,
    /// The state at the start of a load step is inadmissible.
    #[error("load step {load_step}: the starting state is inadmissible: {source}")]
    InitialState {
        /// Load step, from 1.
        load_step: usize,
        /// What the assembly reported.
        source: AssemblyError,
    },
    /// Assembly failed.
    #[error(transparent)]
    Assembly(#[from] AssemblyError),
}
