//! Memory an analysis will need, estimated before it is allocated, and a linear solver
//! that refuses a factorization that would not fit.
//!
//! Two moments allow an estimate: once the mesh is known (its counts give the unknowns and
//! the stiffness pattern's nonzeros, hence everything but the factor), and once the
//! symbolic analysis of the pattern is done (it gives `nnz(L)` exactly, at a small
//! fraction of the numeric factorization's cost). [`SystemEstimate`] is the first,
//! [`MemoryGuard`] acts on the second.

use crate::linear::{SolveReport, SolverInfo, SymmetricSolver};
use crate::SolveError;
use sprs::CsMat;
use tetfem_assembly::ElementOrder;

/// The linear systems of an analysis on a mesh, estimated from the mesh's counts, and the
/// bytes it allocates before its factorization.
///
/// Edges come from Euler's formula for a tet mesh, `E = V + T + F_b/2 − χ`, without its
/// boundary term (a few percent of `E` for meshes of 10⁴ tets and up). The stiffness
/// pattern couples every node to the nodes it shares an element with: `V + 2E` node pairs
/// for 4-node tets; for 10-node tets, about `N + 40 T` (measured: 38 to 42 on box meshes and
/// the TetGen `spot` mesh), each a 3×3 block.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SystemEstimate {
    /// Nodes: the vertices, and for 10-node tets one per edge.
    pub nodes: u64,
    /// Unknowns, 3 per node (fixed ones included).
    pub dofs: u64,
    /// Nonzeros of the full stiffness matrix.
    pub matrix_nonzeros: u64,
    /// Bytes allocated from the setup to the factorization, the factor excluded: the
    /// assembler and its pattern, the full and the reduced stiffness matrix (both alive
    /// while the reduced one is filled), the ordering's graph, and the solver's vectors.
    pub bytes: u64,
}

impl SystemEstimate {
    /// The estimate for a mesh of `vertices` vertices and `tets` tets with elements of
    /// `order`.
    pub fn new(vertices: u64, tets: u64, order: ElementOrder) -> Self {
        let (v, t) = (vertices, tets);
        let edges = v.saturating_add(t);
        let (nodes, adjacency, per_element) = match order {
            ElementOrder::Tet4 => (v, v.saturating_add(edges.saturating_mul(2)), 4u64),
            ElementOrder::Tet10 => {
                let nodes = v.saturating_add(edges);
                (nodes, nodes.saturating_add(t.saturating_mul(40)), 10)
            }
        };
        let dofs = nodes.saturating_mul(3);
        let matrix_nonzeros = adjacency.saturating_mul(9);
        let k2 = per_element * per_element;
        // Per tet: its corners (32), rest data (80), material (4), node incidence (8 per
        // node), the pattern's positions of each element block (4 k²) and the temporary
        // neighbour lists they are sorted from (4 k²); 10-node tets also keep their nodes
        // (80) and sort six edges a tet (96) to number them.
        let per_tet = 116 + 8 * per_element + 8 * k2 + if order == ElementOrder::Tet10 { 176 } else { 0 };
        // Per nonzero: the full matrix (index and value, 16), the reduced one (index, value
        // and source, 24), the ordering's graph (4).
        let per_nonzero = 44;
        // Per node: positions (24), pattern offsets (16) and neighbour list headers (24),
        // components (32); per unknown: the DOF map (21), loads and positions (24), the
        // solver's vectors (80).
        let bytes = t
            .saturating_mul(per_tet)
            .saturating_add(matrix_nonzeros.saturating_mul(per_nonzero))
            .saturating_add(nodes.saturating_mul(96))
            .saturating_add(dofs.saturating_mul(125));
        SystemEstimate { nodes, dofs, matrix_nonzeros, bytes }
    }
}

/// Bytes the numeric factorization allocates for a factor of `factor_values` stored values
/// (what the symbolic analysis gives, [`Cholesky::factor_len`](crate::Cholesky::factor_len)):
/// 8 bytes each.
pub fn factor_bytes(factor_values: usize) -> u64 {
    (factor_values as u64).saturating_mul(8)
}

/// How many bytes may still be allocated, and what says so (for messages), asked at the
/// moment it matters; `None` where it is not known (nothing is then refused).
pub type AvailableMemory = Box<dyn Fn() -> Option<(u64, String)> + Send>;

/// A [`SymmetricSolver`] that, after its symbolic analysis, refuses to go on with a
/// factorization (or preconditioner) whose stored values need more memory than is
/// available then, instead of failing, or being killed, in the middle of allocating it.
pub struct MemoryGuard {
    inner: Box<dyn SymmetricSolver>,
    available: AvailableMemory,
}

impl MemoryGuard {
    /// `inner`, checked against what `available` says once its analysis is done.
    pub fn new(inner: Box<dyn SymmetricSolver>, available: AvailableMemory) -> Self {
        MemoryGuard { inner, available }
    }
}

impl std::fmt::Debug for MemoryGuard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MemoryGuard").field("inner", &self.inner.info()).finish()
    }
}

impl SymmetricSolver for MemoryGuard {
    /// The inner solver's analysis, then the check.
    ///
    /// # Errors
    /// The inner solver's, and [`SolveError::MemoryExceeded`] if its stored values need
    /// more than the available memory.
    fn analyze(&mut self, a: &CsMat<f64>) -> Result<(), SolveError> {
        self.inner.analyze(a)?;
        let info = self.inner.info();
        let needed = factor_bytes(info.stored_values);
        match (self.available)() {
            Some((available, source)) if needed > available => Err(SolveError::MemoryExceeded {
                what: format!(
                    "the {} solver's factor ({} stored values for {} unknowns)",
                    info.name,
                    info.stored_values,
                    a.rows()
                ),
                needed,
                available,
                available_from: source,
            }),
            _ => Ok(()),
        }
    }

    fn factor(&mut self, a: &CsMat<f64>, shift: f64) -> Result<(), SolveError> {
        self.inner.factor(a, shift)
    }

    fn solve(&mut self, a: &CsMat<f64>, rhs: &mut [f64]) -> Result<SolveReport, SolveError> {
        self.inner.solve(a, rhs)
    }

    fn set_forcing(&mut self, rtol: Option<f64>) {
        self.inner.set_forcing(rtol)
    }

    // Forwarded, not left to the defaults: a one-shot solve through the guard must still
    // let a direct solver drop the matrix before allocating its factor.
    fn factor_owned(&mut self, a: CsMat<f64>, shift: f64) -> Result<Option<CsMat<f64>>, SolveError> {
        self.inner.factor_owned(a, shift)
    }

    fn solve_factored(&mut self, rhs: &mut [f64]) -> Result<SolveReport, SolveError> {
        self.inner.solve_factored(rhs)
    }

    fn factor_indefinite(&mut self, a: &CsMat<f64>, shift: f64) -> Result<crate::Inertia, SolveError> {
        self.inner.factor_indefinite(a, shift)
    }

    fn inertia(&mut self, a: &CsMat<f64>) -> Option<Result<crate::Inertia, SolveError>> {
        self.inner.inertia(a)
    }

    fn takes_nonsymmetric(&self) -> bool {
        self.inner.takes_nonsymmetric()
    }

    fn uses_near_null_space(&self) -> bool {
        self.inner.uses_near_null_space()
    }

    fn set_near_null_space(&mut self, near_null: crate::NearNullSpace) {
        self.inner.set_near_null_space(near_null);
    }

    fn info(&self) -> SolverInfo {
        self.inner.info()
    }
}

/// Bytes as a person reads them: `1.84e11` is `184 GB`, in decimal units as `tetfem check`
/// prints them.
pub fn human_bytes(bytes: u64) -> String {
    let b = bytes as f64;
    match b {
        _ if b >= 1e12 => format!("{:.1} TB", b / 1e12),
        _ if b >= 1e9 => format!("{:.1} GB", b / 1e9),
        _ if b >= 1e6 => format!("{:.0} MB", b / 1e6),
        _ => format!("{:.0} kB", b / 1e3),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{DirectSolver, Ordering};
    use tetfem_assembly::{Assembler, DofMap, ReducedMatrix};
    use tetfem_material::{Lame, LinearElastic};
    use tetfem_mesh::{box_mesh, BoxSplit, QuadraticNodes};

    /// The reduced stiffness of a box clamped at x = 0, and its mesh's counts.
    fn clamped_box(dims: [usize; 3]) -> (CsMat<f64>, u64, u64) {
        let mesh = box_mesh(dims, 0.1, BoxSplit::Conforming).unwrap();
        let lame = Lame::from_youngs_poisson(1e6, 0.3).unwrap();
        let asm = Assembler::new(&mesh, std::sync::Arc::new(LinearElastic::new(lame)));
        let fixed = (0..mesh.num_vertices())
            .filter(|&v| mesh.vertices()[v].x == 0.0)
            .flat_map(|v| (0..3).map(move |c| (3 * v + c, 0.0)));
        let dofs = DofMap::new(asm.num_dofs(), fixed).unwrap();
        let mut k = asm.new_stiffness();
        asm.stiffness(asm.rest_positions(), &mut k).unwrap();
        (ReducedMatrix::new(&k, &dofs).as_csmat().clone(), mesh.num_vertices() as u64, mesh.num_tets() as u64)
    }

    #[test]
    fn system_estimate_counts_the_pattern() {
        // 4-node tets: nnz = 9 (V + 2E), with E from Euler's formula less its boundary term.
        let mesh = box_mesh([12, 12, 12], 1.0, BoxSplit::Conforming).unwrap();
        let (v, t) = (mesh.num_vertices() as u64, mesh.num_tets() as u64);
        let est = SystemEstimate::new(v, t, ElementOrder::Tet4);
        assert_eq!((est.nodes, est.dofs), (1728, 5184));
        // The exact pattern has 19 944 node pairs (9108 edges); the estimate's 8383 edges
        // undercount by the boundary term F_b/2 = 726.
        assert_eq!(est.matrix_nonzeros, 9 * (1728 + 2 * 8383));
        let q = QuadraticNodes::new(&mesh);
        let est2 = SystemEstimate::new(v, t, ElementOrder::Tet10);
        let exact_nodes = q.num_nodes() as u64;
        assert!(est2.nodes <= exact_nodes && est2.nodes * 100 >= exact_nodes * 92, "{} vs {exact_nodes}", est2.nodes);
        // Exactly 273 846 node pairs for 10-node tets on this mesh (counted once, here).
        let exact = 9 * 273_846u64;
        assert!(est2.matrix_nonzeros.abs_diff(exact) * 10 < exact, "{} vs {exact}", est2.matrix_nonzeros);
        assert!(est2.bytes > 5 * est.bytes);
        // Saturates rather than wraps.
        assert_eq!(SystemEstimate::new(u64::MAX, u64::MAX, ElementOrder::Tet10).bytes, u64::MAX);
    }

    #[test]
    fn guard_refuses_a_factor_larger_than_what_is_available() {
        let (k, _, _) = clamped_box([8, 4, 4]);
        let mut direct = DirectSolver::new(Ordering::Amd);
        direct.analyze(&k).unwrap();
        let needed = factor_bytes(direct.info().stored_values);
        assert!(needed > 8 * k.nnz() as u64 / 2, "the factor is at least the lower triangle");

        let tight = move || Some((needed - 1, "a test".to_string()));
        let mut tight = MemoryGuard::new(Box::new(DirectSolver::new(Ordering::Amd)), Box::new(tight));
        let err = tight.analyze(&k).unwrap_err();
        match &err {
            SolveError::MemoryExceeded { needed: n, available, what, available_from } => {
                assert_eq!((*n, *available, available_from.as_str()), (needed, needed - 1, "a test"));
                assert!(what.contains("direct solver's factor"), "{what}");
            }
            other => panic!("{other:?}"),
        }
        assert!(err.to_string().ends_with(" available (a test)"), "{err}");
        // Enough memory, or none known: the guarded solver solves as the plain one does.
        for available in [Some(needed), None] {
            let available = move || available.map(|b| (b, "a test".to_string()));
            let mut guarded = MemoryGuard::new(Box::new(DirectSolver::new(Ordering::Amd)), Box::new(available));
            guarded.analyze(&k).unwrap();
            guarded.factor(&k, 0.0).unwrap();
            let mut rhs = vec![1.0; k.rows()];
            guarded.solve(&k, &mut rhs).unwrap();
            let mut plain = DirectSolver::new(Ordering::Amd);
            plain.analyze(&k).unwrap();
            plain.factor(&k, 0.0).unwrap();
            let mut expected = vec![1.0; k.rows()];
            plain.solve(&k, &mut expected).unwrap();
            assert_eq!(rhs, expected);
            assert_eq!(guarded.info(), plain.info());
            // A one-shot solve through the guard still hands the matrix to the direct
            // solver, which keeps none of it and solves from its factor alone.
            assert!(guarded.factor_owned(k.clone(), 0.0).unwrap().is_none());
            let mut rhs = vec![1.0; k.rows()];
            guarded.solve_factored(&mut rhs).unwrap();
            assert_eq!(rhs, expected);
        }
    }

    #[test]
    fn bytes_read_as_a_person_says_them() {
        assert_eq!(human_bytes(184_000_000_000), "184.0 GB");
        assert_eq!(human_bytes(28_700_000_000), "28.7 GB");
        assert_eq!(human_bytes(3_500_000), "4 MB");
        assert_eq!(human_bytes(2_000_000_000_000), "2.0 TB");
        assert_eq!(human_bytes(1500), "2 kB");
    }
}
