//! Dirichlet conditions: which DOFs are free, and the reduced (free–free) matrix.

use crate::pattern::split_at_starts;
use crate::{AssemblyError, StiffnessMatrix};
use rayon::prelude::*;
use sprs::CsMat;

const FIXED: u32 = u32::MAX;

/// Split of the full DOF vector (3 per node, DOF `3·node + component`) into free DOFs
/// and fixed ones with prescribed displacements.
#[derive(Debug, Clone, PartialEq)]
pub struct DofMap {
    full_to_free: Vec<u32>,
    free: Vec<usize>,
    prescribed: Vec<f64>,
}

impl DofMap {
    /// All `num_dofs` DOFs free.
    pub fn all_free(num_dofs: usize) -> Self {
        DofMap {
            full_to_free: (0..num_dofs as u32).collect(),
            free: (0..num_dofs).collect(),
            prescribed: vec![0.0; num_dofs],
        }
    }

    /// `num_dofs` DOFs of which the listed ones are fixed at the given displacement.
    /// A DOF listed twice keeps the last value.
    ///
    /// # Errors
    /// [`AssemblyError::DofOutOfRange`] for a DOF index ≥ `num_dofs`, and
    /// [`AssemblyError::InvalidPrescribed`] for a non-finite value.
    pub fn new(num_dofs: usize, fixed: impl IntoIterator<Item = (usize, f64)>) -> Result<Self, AssemblyError> {
        if num_dofs >= FIXED as usize {
            return Err(AssemblyError::DofOutOfRange { dof: num_dofs, num_dofs: FIXED as usize - 1 });
        }
        let mut is_fixed = vec![false; num_dofs];
        let mut prescribed = vec![0.0; num_dofs];
        for (dof, value) in fixed {
            if dof >= num_dofs {
                return Err(AssemblyError::DofOutOfRange { dof, num_dofs });
            }
            if !value.is_finite() {
                return Err(AssemblyError::InvalidPrescribed { dof, value });
            }
            is_fixed[dof] = true;
            prescribed[dof] = value;
        }
        let mut full_to_free = vec![FIXED; num_dofs];
        let mut free = Vec::new();
        for d in 0..num_dofs {
            if !is_fixed[d] {
                full_to_free[d] = free.len() as u32;
                free.push(d);
            }
        }
        Ok(DofMap { full_to_free, free, prescribed })
    }

    /// Number of DOFs in the full vector.
    pub fn num_dofs(&self) -> usize {
        self.full_to_free.len()
    }

    /// Number of free DOFs.
    pub fn num_free(&self) -> usize {
        self.free.len()
    }

    /// The free DOFs, in increasing order; free DOF `r` is full DOF `free_dofs()[r]`.
    pub fn free_dofs(&self) -> &[usize] {
        &self.free
    }

    /// Position of full DOF `dof` among the free DOFs, or `None` if it is fixed.
    pub fn free_index(&self, dof: usize) -> Option<usize> {
        let r = self.full_to_free[dof];
        (r != FIXED).then_some(r as usize)
    }

    /// Whether full DOF `dof` is fixed.
    pub fn is_fixed(&self, dof: usize) -> bool {
        self.full_to_free[dof] == FIXED
    }

    /// Prescribed displacement of every DOF (0 for free ones).
    pub fn prescribed(&self) -> &[f64] {
        &self.prescribed
    }

    /// The free entries of a full vector.
    ///
    /// # Panics
    /// If `full` is not of length [`num_dofs`](Self::num_dofs).
    #[track_caller]
    pub fn restrict(&self, full: &[f64]) -> Vec<f64> {
        assert_eq!(full.len(), self.num_dofs());
        self.free.iter().map(|&d| full[d]).collect()
    }

    /// Adds `scale·free` to the free entries of `full`.
    ///
    /// # Panics
    /// If the lengths do not match this map.
    #[track_caller]
    pub fn add_free(&self, full: &mut [f64], free: &[f64], scale: f64) {
        assert_eq!(full.len(), self.num_dofs());
        assert_eq!(free.len(), self.num_free());
        for (r, &d) in self.free.iter().enumerate() {
            full[d] += scale * free[r];
        }
    }

    /// Current positions with the prescribed displacements applied: `rest + prescribed` on
    /// fixed DOFs, `rest` elsewhere.
    pub fn prescribed_positions(&self, rest: &[f64]) -> Vec<f64> {
        rest.iter().zip(&self.prescribed).map(|(x, u)| x + u).collect()
    }
}

/// The free–free block of a full stiffness matrix, with a precomputed map so that every
/// refill is a plain gather.
#[derive(Debug, Clone)]
pub struct ReducedMatrix {
    matrix: CsMat<f64>,
    source: Vec<usize>,
    full_nnz: usize,
}

impl ReducedMatrix {
    /// The pattern of `full` restricted to the free DOFs of `dofs`, values filled in, with
    /// the map that [`refill`](Self::refill) gathers through.
    ///
    /// # Panics
    /// If `full` does not have `dofs.num_dofs()` rows.
    #[track_caller]
    pub fn new(full: &StiffnessMatrix, dofs: &DofMap) -> Self {
        Self::build(full, dofs, true)
    }

    /// As [`new`](Self::new) for a matrix that is reduced once: no refill map is kept,
    /// which would cost as much memory as the matrix's column indices.
    ///
    /// # Panics
    /// If `full` does not have `dofs.num_dofs()` rows.
    #[track_caller]
    pub fn once(full: &StiffnessMatrix, dofs: &DofMap) -> Self {
        Self::build(full, dofs, false)
    }

    #[track_caller]
    fn build(full: &StiffnessMatrix, dofs: &DofMap, keep_map: bool) -> Self {
        /// Free rows per parallel task.
        const ROWS: usize = 2048;
        let k = full.as_csmat();
        assert_eq!(k.rows(), dofs.num_dofs());
        let (ptr, cols, values) = (k.proper_indptr(), k.indices(), k.data());
        let free = dofs.free_dofs();
        let kept = |d: usize| cols[ptr[d]..ptr[d + 1]].iter().filter(|&&c| dofs.free_index(c).is_some()).count();
        // Counted first so that the arrays are allocated once, at their size (they are
        // the largest allocations of a linear solve before the factor's), and each task
        // fills its own rows' range of them.
        let counts: Vec<usize> = free.par_iter().map(|&d| kept(d)).collect();
        let mut indptr = Vec::with_capacity(free.len() + 1);
        indptr.push(0);
        for c in &counts {
            indptr.push(indptr[indptr.len() - 1] + c);
        }
        let nnz = indptr[free.len()];
        let mut indices = vec![0usize; nnz];
        let mut data = vec![0.0; nnz];
        let mut source = if keep_map { vec![0usize; nnz] } else { Vec::new() };
        // Each task's rows and its ranges of the three arrays.
        let firsts: Vec<usize> = (0..free.len()).step_by(ROWS).collect();
        let starts: Vec<usize> = firsts.iter().map(|&f| indptr[f]).collect();
        let tasks = firsts
            .iter()
            .map(|&f| f..(f + ROWS).min(free.len()))
            .zip(split_at_starts(&mut indices, &starts))
            .zip(split_at_starts(&mut data, &starts))
            // Without a map, `source` is empty and every task's part of it too.
            .zip(split_at_starts(&mut source, &starts))
            .map(|(((rows, i), d), s)| (rows, i, d, s))
            .collect::<Vec<_>>();
        tasks.into_par_iter().for_each(|(rows, i, d, s)| {
            let mut at = 0;
            for &row in &free[rows] {
                for p in ptr[row]..ptr[row + 1] {
                    if let Some(rc) = dofs.free_index(cols[p]) {
                        i[at] = rc;
                        d[at] = values[p];
                        if keep_map {
                            s[at] = p;
                        }
                        at += 1;
                    }
                }
            }
        });
        let n = dofs.num_free();
        let matrix = CsMat::new((n, n), indptr, indices, data);
        ReducedMatrix { matrix, source, full_nnz: k.nnz() }
    }

    /// Copies the free–free values of `full` (same pattern as at construction).
    ///
    /// # Panics
    /// If `full` has a different number of stored entries than at construction, or the
    /// matrix was made by [`once`](Self::once).
    #[track_caller]
    pub fn refill(&mut self, full: &StiffnessMatrix) {
        let src = full.as_csmat().data();
        assert_eq!(src.len(), self.full_nnz, "stiffness pattern changed");
        assert!(
            self.source.len() == self.matrix.nnz(),
            "a reduced matrix made by ReducedMatrix::once has no refill map"
        );
        let source = &self.source;
        self.matrix.data_mut().par_iter_mut().zip(source.par_iter()).for_each(|(d, &s)| *d = src[s]);
    }

    /// The reduced matrix (CSR, symmetric, both triangles stored).
    pub fn as_csmat(&self) -> &CsMat<f64> {
        &self.matrix
    }

    /// The reduced matrix, without the map that refills it.
    pub fn into_csmat(self) -> CsMat<f64> {
        self.matrix
    }
}
