//! The linear (4-node) tetrahedron: reference data and per-element kernels.

use nalgebra::{Matrix3, Vector3};
use tetfem_material::{vec_index, Material, MaterialError};

/// Rest-state data of one P1 tet, computed once.
#[derive(Debug, Clone, Copy)]
pub(crate) struct TetRest {
    /// Dm⁻¹, with Dm = [X1 − X0, X2 − X0, X3 − X0].
    pub dm_inv: Matrix3<f64>,
    /// Rest volume |det Dm| / 6.
    pub volume: f64,
}

impl TetRest {
    pub fn new(x: [Vector3<f64>; 4]) -> Option<Self> {
        let dm = Matrix3::from_columns(&[x[1] - x[0], x[2] - x[0], x[3] - x[0]]);
        let volume = dm.determinant().abs() / 6.0;
        Some(TetRest { dm_inv: dm.try_inverse()?, volume })
    }

    /// Gradients of the four shape functions: rows of Dm⁻¹ for nodes 1–3, minus their sum
    /// for node 0.
    #[inline]
    pub fn grads(&self) -> [Vector3<f64>; 4] {
        let g1 = self.dm_inv.row(0).transpose();
        let g2 = self.dm_inv.row(1).transpose();
        let g3 = self.dm_inv.row(2).transpose();
        [-(g1 + g2 + g3), g1, g2, g3]
    }
}

/// F = Ds·Dm⁻¹ from the current positions of the tet's nodes.
#[inline]
pub(crate) fn deformation_gradient(rest: &TetRest, x: [Vector3<f64>; 4]) -> Matrix3<f64> {
    Matrix3::from_columns(&[x[1] - x[0], x[2] - x[0], x[3] - x[0]]) * rest.dm_inv
}

/// Elastic force on the four nodes, f_a = −V P g_a, as 12 values.
#[inline]
pub(crate) fn element_force(
    rest: &TetRest,
    material: &dyn Material,
    f: &Matrix3<f64>,
    out: &mut [f64],
) -> Result<(), MaterialError> {
    let p = material.first_piola(f)?;
    for (a, g) in rest.grads().iter().enumerate() {
        let fa = -rest.volume * (p * g);
        out[3 * a..3 * a + 3].copy_from_slice(fa.as_slice());
    }
    Ok(())
}

/// Tangent stiffness K_e = V Dᵀ (∂P/∂F) D, 12×12 row-major, where D = ∂vec(F)/∂x has
/// entries D[(i + 3j), (3b + k)] = δik g_b,j.
#[inline]
pub(crate) fn element_stiffness(
    rest: &TetRest,
    material: &dyn Material,
    f: &Matrix3<f64>,
    out: &mut [f64],
) -> Result<(), MaterialError> {
    let c = material.first_piola_derivative(f)?;
    stiffness_from_tangent(rest, &c, out);
    Ok(())
}

/// K_e = V Dᵀ C D for a tangent `c` (9×9, vec(F) convention), 12×12 row-major.
#[inline]
pub(crate) fn stiffness_from_tangent(rest: &TetRest, c: &tetfem_material::Matrix9, out: &mut [f64]) {
    let g = rest.grads();
    // cd[r][3b + k] = Σ_l C[r, vec(k, l)] g_b,l
    let mut cd = [[0.0f64; 12]; 9];
    for (r, row) in cd.iter_mut().enumerate() {
        for b in 0..4 {
            for k in 0..3 {
                row[3 * b + k] = (0..3).map(|l| c[(r, vec_index(k, l))] * g[b][l]).fold(0.0, |s, t| s + t);
            }
        }
    }
    for a in 0..4 {
        for i in 0..3 {
            let dst = &mut out[(3 * a + i) * 12..(3 * a + i + 1) * 12];
            for (col, d) in dst.iter_mut().enumerate() {
                let s = (0..3).map(|j| cd[vec_index(i, j)][col] * g[a][j]).fold(0.0, |s, t| s + t);
                *d = rest.volume * s;
            }
        }
    }
}
