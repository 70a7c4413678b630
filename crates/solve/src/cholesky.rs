//! Sparse Cholesky factorization of symmetric positive definite matrices: faer's
//! supernodal LLᵀ behind a fill-reducing ordering chosen for 3D meshes, and its LDLᵀ for
//! the symmetric indefinite tangents of a structure past a limit point, with their
//! inertia.

use crate::SolveError;
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::ldlt::factor::LdltRegularization;
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::sparse::linalg::amd;
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, CholeskySymbolicParams, LdltRef, LltRef, SymbolicCholesky, SymbolicCholeskyRaw,
    SymmetricOrdering,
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

/// How many eigenvalues of a symmetric matrix are negative, zero and positive.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct Inertia {
    /// Negative eigenvalues: directions in which the energy decreases (an unstable
    /// state has at least one).
    pub negative: usize,
    /// Zero eigenvalues (exactly singular pivots).
    pub zero: usize,
    /// Positive eigenvalues.
    pub positive: usize,
    /// Whether the count covers every eigenvalue (false if a zero pivot stopped it).
    pub complete: bool,
}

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
/// Matrices are `sprs` CSR with both triangles stored; being symmetric they are read as
/// CSC. Each factorization first gathers the lower triangle of the permuted matrix
/// P A Pᵀ (adding any diagonal shift on the way): faer factors that copy as it is, so the
/// only copy of A besides the caller's is this one, half its size.
/// [`factor_owned`](Self::factor_owned) drops the caller's matrix before the factor is
/// allocated, so a one-shot solve peaks at the factor plus half a matrix.
///
/// Threads: the numeric factorization uses rayon's pool through faer's dense kernels, whose
/// blocking may depend on the thread count, so solutions can differ between thread counts
/// at roundoff level (tested); assembly itself is bitwise deterministic.
#[derive(Debug)]
pub struct Cholesky {
    /// Of the permuted lower triangle, analyzed in its own (identity) order.
    symbolic: SymbolicCholesky<usize>,
    n: usize,
    nnz: usize,
    /// Row `i` of P A Pᵀ is row `perm[i]` of A; `perm_inv` is the inverse.
    perm: Vec<usize>,
    perm_inv: Vec<usize>,
    /// Column starts of the lower triangle of P A Pᵀ.
    lower_col_ptr: Vec<usize>,
    ordering: Ordering,
    values: Vec<f64>,
    /// Which factorization `values` holds, if the last one succeeded.
    factored: Option<FactorKind>,
}

/// The two factorizations a [`Cholesky`] can hold.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum FactorKind {
    /// L Lᵀ of a positive definite matrix.
    Llt,
    /// L D Lᵀ (unit L, diagonal D) of a symmetric, possibly indefinite, one.
    Ldlt,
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
        for c in 0..n {
            if row_idx[col_ptr[c]..col_ptr[c + 1]].binary_search(&c).is_err() {
                return Err(SolveError::InvalidMatrix { reason: format!("row {c} has no diagonal entry") });
            }
        }
        let ordering = match ordering {
            Ordering::Auto if n >= AUTO_NESTED_DISSECTION_MIN => Ordering::NestedDissection,
            Ordering::Auto => Ordering::Amd,
            other => other,
        };
        let (perm, perm_inv) = match ordering {
            Ordering::NestedDissection => nested_dissection(n, &col_ptr, row_idx)?,
            _ => approximate_minimum_degree(n, &col_ptr, row_idx)?,
        };
        // faer's symbolic analysis in the identity ordering reads the upper triangle (as
        // CSC, rows sorted); the numeric one reads the lower triangle. Only the lower
        // triangle's column starts are kept.
        let mut lower_col_ptr = Vec::with_capacity(n + 1);
        lower_col_ptr.push(0);
        let mut upper_col_ptr = Vec::with_capacity(n + 1);
        upper_col_ptr.push(0);
        let mut upper_rows = Vec::with_capacity((row_idx.len() + n) / 2);
        let mut lower_len = 0;
        for (jp, &c) in perm.iter().enumerate() {
            let start = upper_rows.len();
            for &r in &row_idx[col_ptr[c]..col_ptr[c + 1]] {
                let ip = perm_inv[r];
                if ip <= jp {
                    upper_rows.push(ip);
                }
                if ip >= jp {
                    lower_len += 1;
                }
            }
            upper_rows[start..].sort_unstable();
            upper_col_ptr.push(upper_rows.len());
            lower_col_ptr.push(lower_len);
        }
        let sym = SymbolicSparseColMatRef::new_checked(n, n, &upper_col_ptr, None, &upper_rows);
        let symbolic = factorize_symbolic_cholesky(
            sym,
            Side::Upper,
            SymmetricOrdering::Identity,
            CholeskySymbolicParams::default(),
        )
        .map_err(|_| SolveError::OutOfMemory { what: "symbolic Cholesky analysis".into() })?;
        Ok(Cholesky {
            symbolic,
            n,
            nnz: row_idx.len(),
            perm,
            perm_inv,
            lower_col_ptr,
            ordering,
            values: Vec::new(),
            factored: None,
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
        self.factored.is_some()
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
        let (rows, vals) = self.permuted_lower(a, shift);
        self.factor_permuted(&rows, &vals)
    }

    /// As [`factor_shifted`](Self::factor_shifted), taking `a` and dropping it before the
    /// factor is allocated: for a caller that needs `a` no more, this lowers the peak
    /// memory by the size of `a`.
    ///
    /// # Errors
    /// As [`factor`](Self::factor).
    ///
    /// # Panics
    /// If `a`'s pattern differs from the analyzed one.
    #[track_caller]
    pub fn factor_owned(&mut self, a: CsMat<f64>, shift: f64) -> Result<(), SolveError> {
        let (rows, vals) = self.permuted_lower(&a, shift);
        drop(a);
        self.factor_permuted(&rows, &vals)
    }

    /// Row indices and values of the lower triangle of P (A + shift·I) Pᵀ, column by
    /// column in the order of `lower_col_ptr` (rows unsorted within a column, which faer's
    /// numeric factorization accepts).
    #[track_caller]
    fn permuted_lower(&self, a: &CsMat<f64>, shift: f64) -> (Vec<usize>, Vec<f64>) {
        // Only the counts are checked, column by column: a refactorization costs the
        // numeric work alone, yet a matrix of another pattern cannot slip through.
        assert!(
            a.rows() == self.n && a.cols() == self.n && a.nnz() == self.nnz && a.is_csr(),
            "matrix pattern differs from the analyzed one"
        );
        let len = self.lower_col_ptr[self.n];
        let mut rows = Vec::with_capacity(len);
        let mut vals = Vec::with_capacity(len);
        let indptr = a.indptr();
        let (indices, data) = (a.indices(), a.data());
        for (jp, &c) in self.perm.iter().enumerate() {
            let range = indptr.outer_inds_sz(c);
            for (&r, &v) in indices[range.clone()].iter().zip(&data[range]) {
                let ip = self.perm_inv[r];
                if ip >= jp {
                    rows.push(ip);
                    vals.push(if ip == jp { v + shift } else { v });
                }
            }
            assert_eq!(rows.len(), self.lower_col_ptr[jp + 1], "matrix pattern differs from the analyzed one");
        }
        (rows, vals)
    }

    fn factor_permuted(&mut self, rows: &[usize], vals: &[f64]) -> Result<(), SolveError> {
        self.factored = None;
        let mat = SparseColMatRef::new(
            SymbolicSparseColMatRef::new_unsorted_checked(self.n, self.n, &self.lower_col_ptr, None, rows),
            vals,
        );
        let len = self.symbolic.len_val();
        if self.values.len() != len {
            self.values = Vec::new();
            self.values
                .try_reserve_exact(len)
                .map_err(|_| SolveError::OutOfMemory { what: format!("the Cholesky factor ({len} values)") })?;
            self.values.resize(len, 0.0);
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
                self.factored = Some(FactorKind::Llt);
                Ok(())
            }
            Err(faer::linalg::cholesky::llt::factor::LltError::NonPositivePivot { index }) => {
                Err(SolveError::NotPositiveDefinite { unknown: self.perm.get(index).copied().unwrap_or(index) })
            }
        }
    }

    /// Numeric LDLᵀ factorization of `a + shift·I` (the analyzed pattern), for a symmetric
    /// matrix that may be indefinite, such as the tangent of a structure past a limit
    /// point; later solves use it. Returns the inertia of the matrix (Sylvester's law:
    /// A = L D Lᵀ is a congruence, so the signs of D count A's eigenvalues by sign).
    ///
    /// The factorization does not pivot: it exists unless a pivot is exactly zero, and its
    /// accuracy is that of LLᵀ where the matrix is definite. Near a singular point (few
    /// small pivots of either sign, the case of continuation methods) that is the accuracy
    /// the solution needs; a matrix with many negative eigenvalues of mixed scales is no
    /// use case of this solver.
    ///
    /// # Errors
    /// [`SolveError::SingularPivot`] if a pivot is exactly zero,
    /// [`SolveError::OutOfMemory`] if the factor does not fit.
    ///
    /// # Panics
    /// If `a` does not have the analyzed pattern.
    #[track_caller]
    pub fn factor_indefinite(&mut self, a: &CsMat<f64>, shift: f64) -> Result<Inertia, SolveError> {
        self.factored = None;
        let (rows, vals) = self.permuted_lower(a, shift);
        let mut values = std::mem::take(&mut self.values);
        let result = self.ldlt_numeric(&rows, &vals, &mut values);
        self.values = values;
        let inertia = result?;
        if !inertia.complete {
            let unknown = inertia.negative + inertia.positive;
            return Err(SolveError::SingularPivot { unknown: self.perm.get(unknown).copied().unwrap_or(unknown) });
        }
        self.factored = Some(FactorKind::Ldlt);
        Ok(inertia)
    }

    /// The inertia of `a` (same pattern as analyzed): how many of its eigenvalues are
    /// negative, zero and positive, from the signs of D in an LDLᵀ factorization. The
    /// factor held (for solves) is left as it was; the LDLᵀ factor, as large, is allocated
    /// for the call and dropped.
    ///
    /// Without pivoting, LDLᵀ of an indefinite matrix exists unless a pivot is exactly
    /// zero (a singular leading block): that is reported as one zero eigenvalue there, and
    /// the count stops; the numbers are then lower bounds (`complete` is false).
    ///
    /// # Errors
    /// [`SolveError::OutOfMemory`] if the factor does not fit.
    ///
    /// # Panics
    /// If `a` does not have the analyzed pattern.
    #[track_caller]
    pub fn inertia(&self, a: &CsMat<f64>) -> Result<Inertia, SolveError> {
        let (rows, vals) = self.permuted_lower(a, 0.0);
        let mut values = Vec::new();
        self.ldlt_numeric(&rows, &vals, &mut values)
    }

    /// LDLᵀ of the permuted lower triangle `rows`, `vals` into `values` (resized to the
    /// factor's length), and the inertia read off D.
    fn ldlt_numeric(&self, rows: &[usize], vals: &[f64], values: &mut Vec<f64>) -> Result<Inertia, SolveError> {
        let mat = SparseColMatRef::new(
            SymbolicSparseColMatRef::new_unsorted_checked(self.n, self.n, &self.lower_col_ptr, None, rows),
            vals,
        );
        let len = self.symbolic.len_val();
        if values.len() != len {
            *values = Vec::new();
            values
                .try_reserve_exact(len)
                .map_err(|_| SolveError::OutOfMemory { what: format!("the LDLᵀ factor ({len} values)") })?;
            values.resize(len, 0.0);
        }
        let par = Par::rayon(0);
        let req = self.symbolic.factorize_numeric_ldlt_scratch::<f64>(par, Spec::default());
        let mut mem =
            MemBuffer::try_new(req).map_err(|_| SolveError::OutOfMemory { what: "LDLᵀ workspace".into() })?;
        let result = self.symbolic.factorize_numeric_ldlt::<f64>(
            values,
            mat,
            Side::Lower,
            LdltRegularization::default(),
            par,
            MemStack::new(&mut mem),
            Spec::default(),
        );
        let limit = match result {
            Ok(_) => self.n,
            Err(faer::linalg::cholesky::ldlt::factor::LdltError::ZeroPivot { index }) => index,
        };
        let mut inertia = Inertia { negative: 0, zero: 0, positive: 0, complete: limit == self.n };
        let mut count = |d: f64| {
            if d < 0.0 {
                inertia.negative += 1;
            } else if d > 0.0 {
                inertia.positive += 1;
            } else {
                inertia.zero += 1;
            }
        };
        // D sits on the factor's diagonal (L's own is the implied 1).
        match self.symbolic.raw() {
            SymbolicCholeskyRaw::Simplicial(s) => {
                let col_ptr = s.col_ptr();
                for j in 0..limit {
                    count(values[col_ptr[j]]);
                }
            }
            SymbolicCholeskyRaw::Supernodal(s) => {
                let begin = s.supernode_begin();
                let end = s.supernode_end();
                let val_ptr = s.col_ptr_for_val();
                for k in 0..s.n_supernodes() {
                    let (start, ncols) = (begin[k], end[k] - begin[k]);
                    let nrows = (val_ptr[k + 1] - val_ptr[k]) / ncols;
                    for c in 0..ncols {
                        if start + c < limit {
                            count(values[val_ptr[k] + c * nrows + c]);
                        }
                    }
                }
            }
        }
        if !inertia.complete {
            inertia.zero += 1;
        }
        Ok(inertia)
    }

    /// Solves `A x = rhs` in place with the last successful factorization.
    ///
    /// # Panics
    /// If nothing has been factored, or `rhs` has the wrong length.
    #[track_caller]
    pub fn solve_in_place(&self, rhs: &mut [f64]) {
        let kind = self.factored.expect("solve before a successful factorization");
        assert_eq!(rhs.len(), self.n);
        let mut permuted: Vec<f64> = self.perm.iter().map(|&i| rhs[i]).collect();
        let par = Par::rayon(0);
        let req = self.symbolic.solve_in_place_scratch::<f64>(1, par);
        let mut mem = MemBuffer::new(req);
        let n = self.n;
        let rhs_mat = MatMut::from_column_major_slice_mut(&mut permuted, n, 1);
        match kind {
            FactorKind::Llt => LltRef::new(&self.symbolic, &self.values).solve_in_place_with_conj(
                Conj::No,
                rhs_mat,
                par,
                MemStack::new(&mut mem),
            ),
            FactorKind::Ldlt => LdltRef::new(&self.symbolic, &self.values).solve_in_place_with_conj(
                Conj::No,
                rhs_mat,
                par,
                MemStack::new(&mut mem),
            ),
        }
        for (&i, &x) in self.perm.iter().zip(&permuted) {
            rhs[i] = x;
        }
    }
}

/// faer's approximate minimum degree ordering of a symmetric pattern (both triangles),
/// as (forward, inverse) permutation arrays.
fn approximate_minimum_degree(
    n: usize,
    col_ptr: &[usize],
    row_idx: &[usize],
) -> Result<(Vec<usize>, Vec<usize>), SolveError> {
    let mut fwd = vec![0usize; n];
    let mut inv = vec![0usize; n];
    let req = amd::order_maybe_unsorted_scratch::<usize>(n, row_idx.len());
    let mut mem = MemBuffer::try_new(req).map_err(|_| SolveError::OutOfMemory { what: "AMD ordering".into() })?;
    let pattern = SymbolicSparseColMatRef::new_checked(n, n, col_ptr, None, row_idx);
    amd::order_maybe_unsorted(&mut fwd, &mut inv, pattern, amd::Control::default(), MemStack::new(&mut mem))
        .map_err(|_| SolveError::OutOfMemory { what: "AMD ordering".into() })?;
    Ok((fwd, inv))
}

/// METIS nested dissection of the graph of a symmetric pattern, as faer's
/// (forward, inverse) permutation arrays.
///
/// The whole graph of unknowns goes to METIS, which merges the unknowns of equal rows (a
/// node's DOFs) itself. Handing it the node graph instead, each node weighted by its free
/// DOFs, was measured on the 80×32×32 course beam (242,688 DOFs): the analysis took
/// 1.19–1.29 s instead of 1.80–2.05 s, but the factor held 205.8 M entries instead of
/// 183.6 M (peak 1.94 GB instead of 1.76 GB) and factored no faster; at 40×16×16, 9.73 M
/// instead of 9.05 M (10.55 M unweighted).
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
