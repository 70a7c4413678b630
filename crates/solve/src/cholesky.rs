//! Sparse Cholesky factorization of symmetric positive definite matrices: faer's
//! supernodal LLᵀ behind a fill-reducing ordering chosen for 3D meshes.

use crate::SolveError;
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::perm::PermRef;
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, CholeskySymbolicParams, LltRef, SymbolicCholesky, SymmetricOrdering,
};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, Par, Side, Spec};
use sprs::CsMat;

/// Below this many unknowns, AMD is used by [`Ordering::Auto`]. On the 20×8×8 reference
/// beam of `data/scenes/beam.toml` (a few thousand unknowns) the two orderings fill alike;
/// from the 40×16×16 grid on, nested dissection's factor is smaller and faster, and its lead
/// grows with the mesh. The README's speed section (`bench/beam.sh`) has the fill, time and
/// memory of both.
pub const AUTO_NESTED_DISSECTION_MIN: usize = 5000;

/// Fill-reducing ordering of the unknowns before factorization.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum Ordering {
    /// Nested dissection from [`AUTO_NESTED_DISSECTION_MIN`] unknowns on, AMD below.
    #[default]
    Auto,
    /// METIS nested dissection (`METIS_NodeND`): far less fill on 3D meshes.
    NestedDissection,
    /// faer's approximate minimum degree.
    Amd,
}

/// A sparse Cholesky factorization whose symbolic analysis (ordering, elimination tree,
/// supernodes) is done once for a sparsity pattern and reused by every
/// [`factor`](Self::factor) of matrices with that pattern, as Newton needs.
///
/// Matrices are `sprs` CSR with both triangles stored; being symmetric they are handed to
/// faer as CSC and only the lower triangle is read.
///
/// Threads: the numeric factorization uses rayon's pool through faer's dense kernels, whose
/// blocking may depend on the thread count, so solutions can differ between thread counts
/// at roundoff level (tested); assembly itself is bitwise deterministic.
#[derive(Debug)]
pub struct Cholesky {
    symbolic: SymbolicCholesky<usize>,
    n: usize,
    nnz: usize,
    diag_pos: Vec<usize>,
    ordering: Ordering,
    values: Vec<f64>,
    factored: bool,
    shifted: Vec<f64>,
}

impl Cholesky {
    /// Symbolic analysis of the pattern of `a` (square, both triangles, diagonal present).
    ///
    /// # Errors
    /// [`SolveError::InvalidMatrix`] if `a` is not square or lacks a diagonal entry,
    /// [`SolveError::Ordering`] or [`SolveError::OutOfMemory`] if the analysis fails.
    pub fn analyze(a: &CsMat<f64>, ordering: Ordering) -> Result<Self, SolveError> {
        let n = a.rows();
        if a.cols() != n || !a.is_csr() {
            return Err(SolveError::InvalidMatrix {
                reason: format!("expected a square CSR matrix, got {:?}", a.shape()),
            });
        }
        let indptr = a.indptr();
        let col_ptr = indptr.to_proper();
        let row_idx = a.indices();
        let mut diag_pos = Vec::with_capacity(n);
        for c in 0..n {
            let col = &row_idx[col_ptr[c]..col_ptr[c + 1]];
            match col.binary_search(&c) {
                Ok(p) => diag_pos.push(col_ptr[c] + p),
                Err(_) => {
                    return Err(SolveError::InvalidMatrix { reason: format!("row {c} has no diagonal entry") });
                }
            }
        }
        let ordering = match ordering {
            Ordering::Auto if n >= AUTO_NESTED_DISSECTION_MIN => Ordering::NestedDissection,
            Ordering::Auto => Ordering::Amd,
            other => other,
        };
        let sym = SymbolicSparseColMatRef::new_checked(n, n, &col_ptr, None, row_idx);
        let symbolic = match ordering {
            Ordering::NestedDissection => {
                let (fwd, inv) = nested_dissection(n, &col_ptr, row_idx)?;
                let perm = PermRef::new_checked(&fwd, &inv, n);
                factorize_symbolic_cholesky(sym, Side::Lower, SymmetricOrdering::Custom(perm), Default::default())
            }
            _ => {
                factorize_symbolic_cholesky(sym, Side::Lower, SymmetricOrdering::Amd, CholeskySymbolicParams::default())
            }
        }
        .map_err(|_| SolveError::OutOfMemory { what: "symbolic Cholesky analysis".into() })?;
        Ok(Cholesky {
            symbolic,
            n,
            nnz: row_idx.len(),
            diag_pos,
            ordering,
            values: Vec::new(),
            factored: false,
            shifted: Vec::new(),
        })
    }

    /// Number of unknowns.
    pub fn dim(&self) -> usize {
        self.n
    }

    /// The ordering in use (never `Auto`).
    pub fn ordering(&self) -> Ordering {
        self.ordering
    }

    /// Whether the last factorization succeeded (so [`solve_in_place`](Self::solve_in_place)
    /// may be called).
    pub fn is_factored(&self) -> bool {
        self.factored
    }

    /// Number of stored values of the factor L (its memory is 8 bytes each).
    pub fn factor_len(&self) -> usize {
        self.symbolic.len_val()
    }

    /// Numeric factorization of `a`, which must have the analyzed pattern.
    ///
    /// # Errors
    /// [`SolveError::NotPositiveDefinite`] with the failing unknown (in the caller's
    /// numbering) if a pivot is not positive.
    ///
    /// # Panics
    /// If `a`'s pattern differs from the analyzed one.
    #[track_caller]
    pub fn factor(&mut self, a: &CsMat<f64>) -> Result<(), SolveError> {
        self.factor_shifted(a, 0.0)
    }

    /// Numeric factorization of `a + shift·I`.
    ///
    /// # Errors
    /// As [`factor`](Self::factor).
    ///
    /// # Panics
    /// If `a`'s pattern differs from the analyzed one.
    #[track_caller]
    pub fn factor_shifted(&mut self, a: &CsMat<f64>, shift: f64) -> Result<(), SolveError> {
        // The pattern is the caller's: only its size is checked here, the structure once
        // in debug builds, so a refactorization costs the numeric work alone.
        assert!(
            a.rows() == self.n && a.cols() == self.n && a.nnz() == self.nnz,
            "matrix pattern differs from the analyzed one"
        );
        debug_assert!(
            self.diag_pos.iter().enumerate().all(|(c, &p)| a.indices().get(p) == Some(&c)),
            "matrix pattern differs from the analyzed one"
        );
        let indptr = a.indptr();
        let col_ptr = indptr.to_proper();
        let data: &[f64] = if shift == 0.0 {
            a.data()
        } else {
            self.shifted.clear();
            self.shifted.extend_from_slice(a.data());
            for &p in &self.diag_pos {
                self.shifted[p] += shift;
            }
            &self.shifted
        };
        let mat = SparseColMatRef::new(
            SymbolicSparseColMatRef::new_checked(self.n, self.n, &col_ptr, None, a.indices()),
            data,
        );
        self.factored = false;
        if self.values.len() != self.symbolic.len_val() {
            self.values = vec![0.0; self.symbolic.len_val()];
        }
        let par = Par::rayon(0);
        let req = self.symbolic.factorize_numeric_llt_scratch::<f64>(par, Spec::default());
        let mut mem =
            MemBuffer::try_new(req).map_err(|_| SolveError::OutOfMemory { what: "Cholesky workspace".into() })?;
        let result = self.symbolic.factorize_numeric_llt::<f64>(
            &mut self.values,
            mat,
            Side::Lower,
            LltRegularization::default(),
            par,
            MemStack::new(&mut mem),
            Spec::default(),
        );
        match result {
            Ok(_) => {
                self.factored = true;
                Ok(())
            }
            Err(err) => {
                let permuted = match err {
                    faer::linalg::cholesky::llt::factor::LltError::NonPositivePivot { index } => index,
                };
                let unknown = match self.symbolic.perm() {
                    Some(p) => p.arrays().0.get(permuted).copied().unwrap_or(permuted),
                    None => permuted,
                };
                Err(SolveError::NotPositiveDefinite { unknown })
            }
        }
    }

    /// Solves `A x = rhs` in place with the last successful factorization.
    ///
    /// # Panics
    /// If nothing has been factored, or `rhs` has the wrong length.
    #[track_caller]
    pub fn solve_in_place(&self, rhs: &mut [f64]) {
        assert!(self.factored, "solve before a successful factorization");
        assert_eq!(rhs.len(), self.n);
        let llt = LltRef::new(&self.symbolic, &self.values);
        let par = Par::rayon(0);
        let req = self.symbolic.solve_in_place_scratch::<f64>(1, par);
        let mut mem = MemBuffer::new(req);
        let n = self.n;
        llt.solve_in_place_with_conj(
            Conj::No,
            MatMut::from_column_major_slice_mut(rhs, n, 1),
            par,
            MemStack::new(&mut mem),
        );
    }
}

/// METIS nested dissection of the graph of a symmetric pattern, as faer's
/// (forward, inverse) permutation arrays.
fn nested_dissection(n: usize, col_ptr: &[usize], row_idx: &[usize]) -> Result<(Vec<usize>, Vec<usize>), SolveError> {
    let too_big = || SolveError::Ordering { reason: format!("{n} unknowns exceed METIS's 32-bit indices") };
    // METIS wants the adjacency without self loops.
    let mut xadj: Vec<i32> = Vec::with_capacity(n + 1);
    let mut adjncy: Vec<i32> = Vec::with_capacity(row_idx.len().saturating_sub(n));
    xadj.push(0);
    for c in 0..n {
        for &r in &row_idx[col_ptr[c]..col_ptr[c + 1]] {
            if r != c {
                adjncy.push(i32::try_from(r).map_err(|_| too_big())?);
            }
        }
        xadj.push(i32::try_from(adjncy.len()).map_err(|_| too_big())?);
    }
    if n == 0 {
        return Ok((Vec::new(), Vec::new()));
    }
    let mut nvtxs = i32::try_from(n).map_err(|_| too_big())?;
    let mut perm = vec![0i32; n];
    let mut iperm = vec![0i32; n];
    let mut options = [0i32; metis_sys::METIS_NOPTIONS as usize];
    // SAFETY: METIS_SetDefaultOptions writes exactly METIS_NOPTIONS entries.
    unsafe { metis_sys::METIS_SetDefaultOptions(options.as_mut_ptr()) };
    options[metis_sys::moptions_et_METIS_OPTION_NUMBERING as usize] = 0;
    // SAFETY: the arrays have the lengths METIS_NodeND documents (n + 1, nnz, n, n), and
    // METIS reads only within them; a null vertex-weight pointer means unit weights.
    let status = unsafe {
        metis_sys::METIS_NodeND(
            &mut nvtxs,
            xadj.as_mut_ptr(),
            adjncy.as_mut_ptr(),
            std::ptr::null_mut(),
            options.as_mut_ptr(),
            perm.as_mut_ptr(),
            iperm.as_mut_ptr(),
        )
    };
    if status != metis_sys::rstatus_et_METIS_OK {
        return Err(SolveError::Ordering { reason: format!("METIS_NodeND returned status {status}") });
    }
    // METIS: row i of the permuted matrix is row perm[i] of the original, which is
    // faer's forward array; iperm is its inverse.
    Ok((perm.into_iter().map(|p| p as usize).collect(), iperm.into_iter().map(|p| p as usize).collect()))
}
