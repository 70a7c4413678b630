//! The linear solvers behind Newton: one trait for every way of solving K u = r.
//!
//! Newton, load stepping and (later) time stepping see a linear solver only through
//! [`SymmetricSolver`]: analyze a sparsity pattern once, prepare for each new set of
//! values (a numeric factorization, or a preconditioner set-up), solve. A new solver
//! (multigrid, a distributed one) is added by implementing the trait; nothing in Newton
//! changes. [`LinearSolver`] names the built-in ones with their own settings.

use crate::amg::NearNullSpace;
use crate::cholesky::{Cholesky, Inertia, Ordering};
use crate::iterative::{CgOptions, Pcg};
use crate::SolveError;
use sprs::CsMat;

/// A solver for the symmetric systems (A + shift·I) x = b of one sparsity pattern.
///
/// Matrices are `sprs` CSR with both triangles stored. The pattern handed to
/// [`analyze`](Self::analyze) is the one every later call sees; the solver may borrow it
/// from each call instead of keeping a copy.
pub trait SymmetricSolver: Send {
    /// Symbolic work that depends only on the pattern of `a` (ordering, elimination tree);
    /// called once, before the first [`factor`](Self::factor).
    ///
    /// # Errors
    /// [`SolveError::InvalidMatrix`] for a matrix the solver cannot take, or the
    /// solver's own failure (ordering, memory).
    fn analyze(&mut self, a: &CsMat<f64>) -> Result<(), SolveError>;

    /// Prepares to solve with `a + shift·I` for `a`'s current values.
    ///
    /// # Errors
    /// [`SolveError::NotPositiveDefinite`] if the matrix is found indefinite here (a
    /// direct solver always finds it here; an iterative one may only find it while
    /// solving).
    fn factor(&mut self, a: &CsMat<f64>, shift: f64) -> Result<(), SolveError>;

    /// Overwrites `rhs` with the solution of (a + shift·I) x = rhs, for the `a` and shift
    /// of the last [`factor`](Self::factor), and says how the solve went.
    ///
    /// # Errors
    /// [`SolveError::NotPositiveDefinite`] if an iterative solver meets a direction of
    /// non-positive curvature; [`SolveError::InvalidMatrix`] before a factorization.
    fn solve(&mut self, a: &CsMat<f64>, rhs: &mut [f64]) -> Result<SolveReport, SolveError>;

    /// Lets the next solves stop at relative residual `rtol` where that is looser than
    /// the solver's own tolerance (`None`: the solver's own): Newton's forcing term, which
    /// asks an iterative solver for no more accuracy than the iteration can use. A direct
    /// solver ignores it (the default).
    fn set_forcing(&mut self, rtol: Option<f64>) {
        let _ = rtol;
    }

    /// As [`factor`](Self::factor), for a caller that needs `a` no more (a one-shot
    /// solve): a solver that keeps what it needs (a factorization) drops `a` as early as
    /// it can, so the peak memory is not the factor's plus the matrix's. Returns `a`
    /// back if [`solve`](Self::solve) needs it, as the default does; `None` means later
    /// solves go through [`solve_factored`](Self::solve_factored).
    ///
    /// # Errors
    /// As [`factor`](Self::factor).
    fn factor_owned(&mut self, a: CsMat<f64>, shift: f64) -> Result<Option<CsMat<f64>>, SolveError> {
        self.factor(&a, shift)?;
        Ok(Some(a))
    }

    /// Solves without the matrix, after a [`factor_owned`](Self::factor_owned) that kept
    /// none.
    ///
    /// # Errors
    /// [`SolveError::InvalidMatrix`] for a solver that needs the matrix (the default).
    fn solve_factored(&mut self, rhs: &mut [f64]) -> Result<SolveReport, SolveError> {
        let _ = rhs;
        Err(SolveError::InvalidMatrix { reason: "this solver needs the matrix to solve".into() })
    }

    /// Prepares to solve with `a + shift·I` for a symmetric `a` that may be indefinite
    /// (the tangent of a structure past a limit point, as arc-length continuation meets
    /// it), and returns the inertia of `a + shift·I`.
    ///
    /// # Errors
    /// [`SolveError::Unsupported`] for a solver without an indefinite factorization (the
    /// default), [`SolveError::SingularPivot`] for an exactly singular matrix.
    fn factor_indefinite(&mut self, a: &CsMat<f64>, shift: f64) -> Result<Inertia, SolveError> {
        let _ = (a, shift);
        Err(SolveError::Unsupported {
            reason: format!("the {} solver cannot factor an indefinite matrix; the direct one can", self.info().name),
        })
    }

    /// The inertia of `a` (how many eigenvalues are negative, zero, positive), leaving
    /// what is factored as it was; `None` for a solver that cannot count them.
    fn inertia(&mut self, a: &CsMat<f64>) -> Option<Result<Inertia, SolveError>> {
        let _ = a;
        None
    }

    /// Whether the solver builds on the near-null space of the matrix (multigrid): the
    /// caller then hands it over with [`set_near_null_space`](Self::set_near_null_space)
    /// before [`analyze`](Self::analyze).
    fn uses_near_null_space(&self) -> bool {
        false
    }

    /// The near-null space of the matrices to come, in their unknowns' order (ignored by
    /// solvers that do not use it).
    fn set_near_null_space(&mut self, near_null: NearNullSpace) {
        let _ = near_null;
    }

    /// Whether the solver takes matrices that are not symmetric (an LU), so that a problem
    /// may hand it its exact tangent rather than the symmetric part.
    fn takes_nonsymmetric(&self) -> bool {
        false
    }

    /// What the solver is and holds, for reports.
    fn info(&self) -> SolverInfo;
}

/// How one linear solve went.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct SolveReport {
    /// Iterations of an iterative solver (0 for a direct one).
    pub iterations: usize,
    /// ‖b − A x‖ / ‖b‖ where the solver measured it (iterative solvers), `None` for a
    /// direct solve, which is exact to roundoff.
    pub relative_residual: Option<f64>,
    /// Whether the solve met its tolerance (always true for a direct solve).
    pub converged: bool,
}

impl SolveReport {
    /// The report of an exact (direct) solve.
    pub fn exact() -> Self {
        SolveReport { iterations: 0, relative_residual: None, converged: true }
    }
}

/// What a linear solver is and what it stores.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct SolverInfo {
    /// Short name, as in a report ("direct", "conjugate_gradient").
    pub name: String,
    /// The fill-reducing ordering, for a factorization (never `Auto` once analyzed).
    pub ordering: Option<Ordering>,
    /// Stored values of the factor or preconditioner (8 bytes each).
    pub stored_values: usize,
}

/// The built-in linear solvers, each with its own settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LinearSolver {
    /// Sparse Cholesky ([`Cholesky`]): exact to roundoff, memory nnz(L).
    Direct {
        /// Fill-reducing ordering.
        ordering: Ordering,
    },
    /// Preconditioned conjugate gradients ([`Pcg`]): memory O(nnz(K)), accurate to its
    /// tolerance, time set by the conditioning.
    ConjugateGradient(CgOptions),
    /// Sparse LU with partial pivoting ([`LuSolver`](crate::LuSolver)): takes the exact, non-symmetric
    /// tangent of a follower pressure on an open surface.
    Lu,
}

impl Default for LinearSolver {
    fn default() -> Self {
        LinearSolver::Direct { ordering: Ordering::Auto }
    }
}

impl LinearSolver {
    /// A solver of this kind, ready for [`SymmetricSolver::analyze`].
    pub fn build(&self) -> Box<dyn SymmetricSolver> {
        match *self {
            LinearSolver::Direct { ordering } => Box::new(DirectSolver::new(ordering)),
            LinearSolver::ConjugateGradient(options) => Box::new(CgSolver::new(options)),
            LinearSolver::Lu => Box::new(crate::lu::LuSolver::new()),
        }
    }

    /// Whether this is an iterative solver (its answers are accurate to a tolerance).
    pub fn is_iterative(&self) -> bool {
        matches!(self, LinearSolver::ConjugateGradient(_))
    }
}

/// [`Cholesky`] as a [`SymmetricSolver`].
#[derive(Debug)]
pub struct DirectSolver {
    ordering: Ordering,
    factor: Option<Cholesky>,
}

impl DirectSolver {
    /// A direct solver that will order with `ordering`.
    pub fn new(ordering: Ordering) -> Self {
        DirectSolver { ordering, factor: None }
    }
}

impl SymmetricSolver for DirectSolver {
    fn analyze(&mut self, a: &CsMat<f64>) -> Result<(), SolveError> {
        self.factor = Some(Cholesky::analyze(a, self.ordering)?);
        Ok(())
    }

    fn factor(&mut self, a: &CsMat<f64>, shift: f64) -> Result<(), SolveError> {
        match &mut self.factor {
            Some(chol) => chol.factor_shifted(a, shift),
            None => Err(SolveError::InvalidMatrix { reason: "factor before analyze".into() }),
        }
    }

    fn solve(&mut self, _a: &CsMat<f64>, rhs: &mut [f64]) -> Result<SolveReport, SolveError> {
        self.solve_factored(rhs)
    }

    fn factor_owned(&mut self, a: CsMat<f64>, shift: f64) -> Result<Option<CsMat<f64>>, SolveError> {
        match &mut self.factor {
            Some(chol) => chol.factor_owned(a, shift).map(|()| None),
            None => Err(SolveError::InvalidMatrix { reason: "factor before analyze".into() }),
        }
    }

    fn solve_factored(&mut self, rhs: &mut [f64]) -> Result<SolveReport, SolveError> {
        match &self.factor {
            Some(chol) if chol.is_factored() && chol.dim() == rhs.len() => {
                chol.solve_in_place(rhs);
                Ok(SolveReport::exact())
            }
            _ => Err(SolveError::InvalidMatrix { reason: "solve before a successful factorization".into() }),
        }
    }

    fn factor_indefinite(&mut self, a: &CsMat<f64>, shift: f64) -> Result<Inertia, SolveError> {
        match &mut self.factor {
            Some(chol) => chol.factor_indefinite(a, shift),
            None => Err(SolveError::InvalidMatrix { reason: "factor before analyze".into() }),
        }
    }

    fn inertia(&mut self, a: &CsMat<f64>) -> Option<Result<Inertia, SolveError>> {
        self.factor.as_ref().map(|chol| chol.inertia(a))
    }

    fn info(&self) -> SolverInfo {
        SolverInfo {
            name: "direct".into(),
            ordering: Some(self.factor.as_ref().map_or(self.ordering, Cholesky::ordering)),
            stored_values: self.factor.as_ref().map_or(0, Cholesky::factor_len),
        }
    }
}

/// [`Pcg`] as a [`SymmetricSolver`]: every solve starts from zero.
///
/// With multigrid, a new tangent of the same pattern (Newton's next iterate) keeps the
/// coarse levels of the hierarchy and refreshes only the finest level's smoother (its
/// diagonal and spectral bound): the coarse levels of a nearby tangent still precondition
/// it well, and their Galerkin products are most of a setup's cost. The whole hierarchy
/// is refreshed when a solve needs more than 1.5 times the iterations per decade of
/// residual reduction of the first solve after the last refresh, and whenever a shift is
/// applied or removed.
#[derive(Debug)]
pub struct CgSolver {
    options: CgOptions,
    pcg: Option<Pcg>,
    near_null: Option<NearNullSpace>,
    /// Newton's forcing term for the next solves, if looser than `options.rtol`.
    forcing: Option<f64>,
    /// Multigrid: iterations per decade of residual reduction of the first solve after
    /// the last full refresh and of the last solve, and the shift of the last set-up.
    reference_rate: Option<f64>,
    last_rate: f64,
    last_shift: Option<f64>,
    /// Set-ups that kept the coarse levels, and those that rebuilt or refreshed them all.
    partial_refreshes: usize,
    full_refreshes: usize,
}

impl CgSolver {
    /// A conjugate-gradient solver with these settings.
    pub fn new(options: CgOptions) -> Self {
        CgSolver {
            options,
            pcg: None,
            near_null: None,
            forcing: None,
            reference_rate: None,
            last_rate: 0.0,
            last_shift: None,
            partial_refreshes: 0,
            full_refreshes: 0,
        }
    }

    /// Multigrid set-ups that kept the coarse levels (refreshing the finest smoother
    /// only), and those that built or refreshed the whole hierarchy.
    pub fn refresh_counts(&self) -> (usize, usize) {
        (self.partial_refreshes, self.full_refreshes)
    }

    /// The multigrid hierarchy of the last set-up, when multigrid preconditions.
    pub fn multigrid(&self) -> Option<&crate::Multigrid> {
        self.pcg.as_ref().and_then(Pcg::multigrid)
    }
}

impl SymmetricSolver for CgSolver {
    fn analyze(&mut self, a: &CsMat<f64>) -> Result<(), SolveError> {
        let mut pcg = Pcg::new(a, &self.options)?;
        if let Some(near_null) = self.near_null.take() {
            pcg.set_near_null_space(near_null);
        }
        self.pcg = Some(pcg);
        Ok(())
    }

    fn uses_near_null_space(&self) -> bool {
        self.options.preconditioner == crate::Preconditioner::Multigrid
    }

    fn set_near_null_space(&mut self, near_null: NearNullSpace) {
        match &mut self.pcg {
            Some(pcg) => pcg.set_near_null_space(near_null),
            None => self.near_null = Some(near_null),
        }
    }

    fn factor(&mut self, a: &CsMat<f64>, shift: f64) -> Result<(), SolveError> {
        let Some(pcg) = &mut self.pcg else {
            return Err(SolveError::InvalidMatrix { reason: "set-up before analyze".into() });
        };
        let multigrid = self.options.preconditioner == crate::Preconditioner::Multigrid;
        let keep_coarse = multigrid
            && shift == 0.0
            && self.last_shift == Some(0.0)
            && self.reference_rate.is_some_and(|first| self.last_rate <= 1.5 * first);
        self.last_shift = Some(shift);
        if keep_coarse && pcg.refresh_finest(a)? {
            self.partial_refreshes += 1;
            return Ok(());
        }
        pcg.setup(a, shift)?;
        if multigrid {
            self.full_refreshes += 1;
            self.reference_rate = None;
        }
        Ok(())
    }

    fn set_forcing(&mut self, rtol: Option<f64>) {
        self.forcing = rtol;
    }

    fn solve(&mut self, a: &CsMat<f64>, rhs: &mut [f64]) -> Result<SolveReport, SolveError> {
        let Some(pcg) = &self.pcg else {
            return Err(SolveError::InvalidMatrix { reason: "solve before analyze".into() });
        };
        let mut x = vec![0.0; rhs.len()];
        let rtol = self.forcing.map_or(self.options.rtol, |f| f.max(self.options.rtol));
        let report = pcg.solve_to(a, rhs, &mut x, rtol)?;
        // The hierarchy's quality: iterations per decade the residual fell, comparable
        // between loose and tight solves.
        let decades = (-report.relative_residual.max(f64::MIN_POSITIVE).log10()).max(1.0);
        self.last_rate = report.iterations as f64 / decades;
        self.reference_rate.get_or_insert(self.last_rate);
        rhs.copy_from_slice(&x);
        Ok(SolveReport {
            iterations: report.iterations,
            relative_residual: Some(report.relative_residual),
            converged: report.converged,
        })
    }

    fn info(&self) -> SolverInfo {
        SolverInfo {
            name: if self.options.preconditioner == crate::Preconditioner::Multigrid {
                "multigrid_cg".into()
            } else {
                "conjugate_gradient".into()
            },
            ordering: None,
            stored_values: self.pcg.as_ref().map_or(0, Pcg::preconditioner_len),
        }
    }
}
