//! Mass matrices: consistent (exact quadrature) and lumped (row sums for 4-node tets, HRZ
//! diagonal scaling for 10-node tets), for dynamics.

use super::{Assembler, StiffnessMatrix, Topology};
use crate::{linear_pressure, quadratic};

/// Mass matrices, for dynamics (a static analysis builds none).
impl Assembler {
    /// The consistent mass matrix M = Σ_e ρ_e ∫ N_a N_b dV ⊗ I₃, with `density_of_element`
    /// the rest density (kg/m³) of each element, in the assembler's pattern (as
    /// [`new_stiffness`](Self::new_stiffness) makes it). Exact: ∫ N_a N_b is integrated
    /// with a rule of degree 5 (the products are of degree 2 and 4).
    ///
    /// Each entry sums its elements in the fixed order of the stiffness assembly, so the
    /// bits do not depend on the thread count.
    ///
    /// # Panics
    /// If `density_of_element` does not have one entry per element.
    #[track_caller]
    pub fn mass_matrix(&self, density_of_element: &[f64]) -> StiffnessMatrix {
        assert_eq!(density_of_element.len(), self.tets.len(), "one density per element");
        let mut m = self.new_stiffness();
        let values = m.matrix.data_mut();
        let result = match &self.topology {
            Topology::Linear(pattern) => pattern.assemble_matrix(&self.tets, values, |e, me| {
                scatter(&LINEAR_MASS, density_of_element[e] * self.rest[e].volume, me);
                Ok::<(), ()>(())
            }),
            Topology::Quadratic { elements, pattern } => {
                let fractions = quadratic_mass();
                pattern.assemble_matrix(elements, values, |e, me| {
                    scatter(&fractions, density_of_element[e] * self.rest[e].volume, me);
                    Ok::<(), ()>(())
                })
            }
        };
        result.expect("mass kernels do not fail");
        m
    }

    /// Lumped (diagonal) masses, one per node (the same for its three components), kg:
    /// the row sums of the consistent mass for 4-node tets (ρV/4 per corner); for 10-node
    /// tets the HRZ lumping, the consistent diagonal scaled to the element's mass (ρV/36
    /// per corner, 4ρV/27 per edge node), since row sums give the corners negative masses
    /// (−ρV/20) there. Summed per node in increasing element order.
    ///
    /// # Panics
    /// If `density_of_element` does not have one entry per element.
    #[track_caller]
    pub fn lumped_masses(&self, density_of_element: &[f64]) -> Vec<f64> {
        assert_eq!(density_of_element.len(), self.tets.len(), "one density per element");
        let fractions: Vec<f64> = match &self.topology {
            Topology::Linear(_) => vec![0.25; 4],
            Topology::Quadratic { .. } => {
                let m = quadratic_mass();
                let diagonal: Vec<f64> = (0..quadratic::NODES).map(|a| m[a][a]).collect();
                let total: f64 = diagonal.iter().sum();
                diagonal.iter().map(|d| d / total).collect()
            }
        };
        let width = 3 * self.nodes_per_element();
        let mut per_element = vec![0.0; width * self.tets.len()];
        for (e, dst) in per_element.chunks_mut(width).enumerate() {
            let mass = density_of_element[e] * self.rest[e].volume;
            for (a, node) in dst.chunks_mut(3).enumerate() {
                node.fill(mass * fractions[a]);
            }
        }
        let mut per_dof = vec![0.0; self.num_dofs()];
        self.gather_element_vectors(&per_element, &mut per_dof);
        per_dof.into_iter().step_by(3).collect()
    }
}

/// ∫ N_a N_b dV / V for the 4-node tet: (1 + δ_ab)/20.
const LINEAR_MASS: [[f64; 4]; 4] = {
    let mut m = [[0.05; 4]; 4];
    let mut a = 0;
    while a < 4 {
        m[a][a] = 0.1;
        a += 1;
    }
    m
};

/// ∫ N_a N_b dV / V for the 10-node tet, by the degree-5 rule (exact: the products have
/// degree 4).
fn quadratic_mass() -> [[f64; quadratic::NODES]; quadratic::NODES] {
    let mut m = [[0.0; quadratic::NODES]; quadratic::NODES];
    for (l, w) in linear_pressure::rule() {
        let n = quadratic::shape_functions(&l);
        for a in 0..quadratic::NODES {
            for b in 0..quadratic::NODES {
                m[a][b] += w * n[a] * n[b];
            }
        }
    }
    m
}

/// The element matrix mass · fractions ⊗ I₃, row-major, into `out`.
fn scatter<const N: usize>(fractions: &[[f64; N]; N], mass: f64, out: &mut [f64]) {
    let width = 3 * N;
    out.fill(0.0);
    for a in 0..N {
        for b in 0..N {
            let v = mass * fractions[a][b];
            for c in 0..3 {
                out[(3 * a + c) * width + 3 * b + c] = v;
            }
        }
    }
}
