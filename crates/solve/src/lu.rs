//! Sparse LU with partial pivoting (faer's), for tangents that are not symmetric: the exact
//! tangent of a follower pressure on a surface with free edges.

use crate::linear::{SolveReport, SolverInfo, SymmetricSolver};
use crate::SolveError;
use faer::linalg::solvers::SolveCore;
use faer::sparse::linalg::solvers::{Lu, SymbolicLu};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, MatMut};
use sprs::CsMat;

/// faer's sparse LU with partial pivoting behind the [`SymmetricSolver`] interface, for
/// tangents that need not be symmetric ([`SymmetricSolver::takes_nonsymmetric`]): with it,
/// a problem gives its exact tangent (a follower pressure's full load stiffness) and
/// Newton converges quadratically where the symmetric part alone leaves it linear.
///
/// It factors any nonsingular matrix, so it does not report indefiniteness: Newton's
/// diagonal shift (and its line search's descent guarantee) do not apply, and a loss of
/// stability shows as a step that does not converge. Its factor is larger and slower to
/// compute than Cholesky's (no symmetry to exploit, pivoting); it is the solver of choice
/// only where the tangent is not symmetric.
///
/// Threads: faer's kernels may block by thread count; solutions can differ between thread
/// counts at roundoff level, as for [`Cholesky`](crate::Cholesky).
#[derive(Debug, Default)]
pub struct LuSolver {
    symbolic: Option<SymbolicLu<usize>>,
    numeric: Option<Lu<usize, f64>>,
    /// Row starts and column indices of the analyzed pattern (CSR of A, read as CSC of Aᵀ).
    pattern: Option<(Vec<usize>, Vec<usize>)>,
}

impl LuSolver {
    /// A sparse LU solver, ready for [`SymmetricSolver::analyze`].
    pub fn new() -> Self {
        LuSolver::default()
    }
}

impl SymmetricSolver for LuSolver {
    fn analyze(&mut self, a: &CsMat<f64>) -> Result<(), SolveError> {
        let n = a.rows();
        if a.cols() != n || !a.is_csr() {
            return Err(SolveError::InvalidMatrix {
                reason: format!("expected a square CSR matrix, got {:?}", a.shape()),
            });
        }
        let indptr = a.indptr().to_proper().into_owned();
        let indices = a.indices().to_vec();
        // The rows of A are the columns of Aᵀ: faer factors Aᵀ, and solves with A by
        // its transpose solve.
        let symbolic = SymbolicSparseColMatRef::new_checked(n, n, &indptr, None, &indices);
        let lu = SymbolicLu::try_new(symbolic)
            .map_err(|_| SolveError::OutOfMemory { what: "symbolic LU analysis".into() })?;
        self.symbolic = Some(lu);
        self.pattern = Some((indptr, indices));
        Ok(())
    }

    fn factor(&mut self, a: &CsMat<f64>, shift: f64) -> Result<(), SolveError> {
        self.numeric = None;
        let (Some(symbolic), Some((indptr, indices))) = (&self.symbolic, &self.pattern) else {
            return Err(SolveError::InvalidMatrix { reason: "factor before analyze".into() });
        };
        let n = a.rows();
        if a.nnz() != indices.len() || a.rows() + 1 != indptr.len() {
            return Err(SolveError::InvalidMatrix { reason: "matrix pattern differs from the analyzed one".into() });
        }
        // The matrix's own values unless a shift is to be added to its diagonal.
        let mut values = std::borrow::Cow::Borrowed(a.data());
        if shift != 0.0 {
            let shifted = values.to_mut();
            for r in 0..n {
                if let Ok(k) = indices[indptr[r]..indptr[r + 1]].binary_search(&r) {
                    shifted[indptr[r] + k] += shift;
                }
            }
        }
        let mat = SparseColMatRef::new(SymbolicSparseColMatRef::new_checked(n, n, indptr, None, indices), &values);
        match Lu::try_new_with_symbolic(symbolic.clone(), mat) {
            Ok(lu) => {
                self.numeric = Some(lu);
                Ok(())
            }
            Err(faer::sparse::linalg::LuError::SymbolicSingular { index }) => {
                Err(SolveError::SingularPivot { unknown: index })
            }
            Err(faer::sparse::linalg::LuError::Generic(_)) => {
                Err(SolveError::OutOfMemory { what: format!("the LU factor of {n} unknowns") })
            }
        }
    }

    fn solve(&mut self, _a: &CsMat<f64>, rhs: &mut [f64]) -> Result<SolveReport, SolveError> {
        self.solve_factored(rhs)
    }

    fn solve_factored(&mut self, rhs: &mut [f64]) -> Result<SolveReport, SolveError> {
        let Some(lu) = &self.numeric else {
            return Err(SolveError::InvalidMatrix { reason: "solve before a successful factorization".into() });
        };
        let n = rhs.len();
        // The factor is of Aᵀ (see analyze): (Aᵀ)ᵀ x = b.
        lu.solve_transpose_in_place_with_conj(Conj::No, MatMut::from_column_major_slice_mut(rhs, n, 1));
        if rhs.iter().all(|v| v.is_finite()) {
            Ok(SolveReport::exact())
        } else {
            Err(SolveError::SingularPivot { unknown: rhs.iter().position(|v| !v.is_finite()).unwrap_or(0) })
        }
    }

    fn factor_owned(&mut self, a: CsMat<f64>, shift: f64) -> Result<Option<CsMat<f64>>, SolveError> {
        self.factor(&a, shift).map(|()| None)
    }

    fn takes_nonsymmetric(&self) -> bool {
        true
    }

    fn info(&self) -> SolverInfo {
        SolverInfo { name: "lu".into(), ordering: None, stored_values: 0 }
    }
}
