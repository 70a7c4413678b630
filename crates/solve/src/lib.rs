//! Solvers for tetfem: sparse Cholesky, conjugate gradients, linear statics and Newton.
//!
//! Two traits carry the design, so that each new capability plugs in rather than being
//! written into Newton:
//! - [`Problem`]: what Newton minimizes: a potential, its residual and tangent into a
//!   fixed sparsity pattern, and the admissibility of a state (min det F).
//!   [`StaticProblem`] is static elasticity (elastic energy, dead loads, prescribed
//!   displacements) with optional [`FollowerLoad`] parts such as follower pressure.
//! - [`SymmetricSolver`]: a linear solver for the tangent: analyze a pattern once,
//!   factor (or set up a preconditioner) for new values with a diagonal shift, reporting
//!   indefiniteness as [`SolveError::NotPositiveDefinite`], solve with a per-solve
//!   [`SolveReport`]. [`LinearSolver`] names the built-in ones with their own settings:
//!   - [`Cholesky`] ([`DirectSolver`]): faer's supernodal sparse LLᵀ (chosen over sprs's
//!     own LDLᵀ for its supernodal kernels, which are an order of magnitude faster on 3D
//!     stiffness matrices), with METIS nested dissection as fill-reducing ordering for 3D
//!     meshes and AMD for small systems ([`Ordering`]). The symbolic analysis is done
//!     once per pattern; each refactorization takes the values of a matrix with that
//!     pattern.
//!   - [`Pcg`] ([`CgSolver`]): preconditioned conjugate gradients (incomplete Cholesky or
//!     Jacobi): memory O(nnz(K)) instead of nnz(L), an answer to its tolerance, time set
//!     by the conditioning. Written here rather than taken from a crate because it must
//!     share the Newton safeguards (indefinite directions trigger the same diagonal shift)
//!     and sum in a fixed order.
//!
//! The solvers:
//! - [`newton`]: Newton over any problem with any linear solver: an Armijo line search on
//!   the potential, rejection of inadmissible trial states, a diagonal-shift safeguard for
//!   indefinite tangents, and load stepping ([`NewtonOptions`]).
//! - [`linear_solve`]: one factorization and one solve about the rest state.
//! - [`solve_linear`], [`solve_newton`], [`solve_newton_with`]: the same for static
//!   elasticity of an [`Assembler`](tetfem_assembly::Assembler), with the solver named
//!   by [`StaticOptions`].
//! - [`unrestrained_parts`]: which rigid motions the fixes leave free, per connected part,
//!   so a person hears "free to slide along y" instead of "factorization failed".
//!
//! Results ([`StaticSolution`]) carry the per-iteration log with typed [`Note`]s, timings
//! per stage, the linear solver's [`SolverInfo`] and summed reports, and a [`Status`]: a
//! run that does not converge says why ([`Failure`]) and is never passed off as a
//! solution.
//!
//! # Example
//! ```
//! use std::sync::Arc;
//! use tetfem_assembly::{Assembler, DofMap};
//! use tetfem_material::{Lame, NeoHookean};
//! use tetfem_mesh::{box_mesh, BoxSplit};
//! use tetfem_solve::{solve_newton, StaticOptions};
//!
//! // A 1 m bar of rubber, clamped at x = 0, pulled by 1 kN at x = 1.
//! let mesh = box_mesh([6, 2, 2], 0.2, BoxSplit::Conforming).unwrap();
//! let lame = Lame::from_youngs_poisson(1e6, 0.3).unwrap();
//! let asm = Assembler::new(&mesh, Arc::new(NeoHookean::new(lame)));
//! let x0 = asm.rest_positions();
//! let fixed = (0..asm.num_dofs()).filter(|&d| x0[d - d % 3] < 1e-9).map(|d| (d, 0.0));
//! let dofs = DofMap::new(asm.num_dofs(), fixed).unwrap();
//! let mut f = vec![0.0; asm.num_dofs()];
//! for v in 0..mesh.num_vertices() {
//!     if x0[3 * v] > 0.99 { f[3 * v] = 250.0; }
//! }
//! let sol = solve_newton(&asm, &dofs, &f, &StaticOptions::default()).unwrap();
//! assert!(sol.status.is_converged());
//! assert!(sol.positions[3 * (mesh.num_vertices() - 1)] > 1.0);
//! ```
#![deny(missing_docs)]

mod cholesky;
mod iterative;
mod linear;
mod newton;
mod problem;
mod rigid;
mod statics;

pub use cholesky::{Cholesky, Ordering, AUTO_NESTED_DISSECTION_MIN};
pub use iterative::{CgOptions, CgReport, Pcg, Preconditioner};
pub use linear::{CgSolver, DirectSolver, LinearSolver, SolveReport, SolverInfo, SymmetricSolver};
pub use newton::{
    newton, Failure, IterationLog, LinearSolveStats, NewtonOptions, Note, StaticSolution, Status, Timings,
};
pub use problem::{FollowerLoad, Problem, StaticProblem};
pub use rigid::{unrestrained_parts, RigidMotion, Unrestrained};
pub use statics::{linear_solve, solve_linear, solve_newton, solve_newton_with, StaticOptions};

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
    /// The matrix handed to the factorization is malformed.
    #[error("invalid matrix: {reason}")]
    InvalidMatrix {
        /// What is wrong, in words.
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
