//! The quadratic (10-node) tetrahedron with straight edges: kernels for energy, force and
//! stiffness, integrated with the 4-point Gauss rule.
//!
//! The geometry is the corner tet's, so the barycentric gradients ∇λ_i are constant (the
//! P1 gradients) and the shape function gradients are linear in λ:
//! ∇N_i = (4λ_i − 1)∇λ_i at corner i, ∇N_ij = 4(λ_i∇λ_j + λ_j∇λ_i) at the node of edge ij.
//! F = Σ_a x_a ⊗ ∇N_a is then linear in λ, and the 4-point rule (degree 2) integrates the
//! linear-elastic stiffness exactly; for Neo-Hookean it is the usual C3D10 rule. Energy,
//! force and stiffness use the same points, so f = −∂E/∂x and K = −∂f/∂x hold exactly for
//! the discrete energy.

use crate::element::TetRest;
use nalgebra::{Matrix3, Vector3};
use tetfem_material::{vec_index, Material, MaterialError};
use tetfem_mesh::TET_EDGES;

/// Nodes of the element.
pub(crate) const NODES: usize = 10;

const QA: f64 = 0.585_410_196_624_968_5;
const QB: f64 = 0.138_196_601_125_010_5;

/// Barycentric coordinates of the 4-point rule; each point weighs a quarter of the volume.
pub(crate) const POINTS: [[f64; 4]; 4] = [[QA, QB, QB, QB], [QB, QA, QB, QB], [QB, QB, QA, QB], [QB, QB, QB, QA]];

/// The element's centroid, where stresses are reported.
const CENTROID: [f64; 4] = [0.25; 4];

/// The ten shape functions at barycentric point `l`: λ_i(2λ_i − 1) at corner i, 4λ_iλ_j
/// at the node of edge ij.
pub(crate) fn shape_functions(l: &[f64; 4]) -> [f64; NODES] {
    let mut out = [0.0; NODES];
    for i in 0..4 {
        out[i] = l[i] * (2.0 * l[i] - 1.0);
    }
    for (k, [i, j]) in TET_EDGES.iter().enumerate() {
        out[4 + k] = 4.0 * l[*i] * l[*j];
    }
    out
}

/// Gradients of the ten shape functions at barycentric point `l`.
#[inline]
pub(crate) fn grads(rest: &TetRest, l: &[f64; 4]) -> [Vector3<f64>; NODES] {
    let g = rest.grads();
    let mut out = [Vector3::zeros(); NODES];
    for i in 0..4 {
        out[i] = (4.0 * l[i] - 1.0) * g[i];
    }
    for (k, [i, j]) in TET_EDGES.iter().enumerate() {
        out[4 + k] = 4.0 * (l[*i] * g[*j] + l[*j] * g[*i]);
    }
    out
}

/// F = Σ_a x_a ⊗ ∇N_a.
#[inline]
pub(crate) fn deformation_gradient_at(g: &[Vector3<f64>; NODES], x: &[Vector3<f64>; NODES]) -> Matrix3<f64> {
    let mut f = Matrix3::zeros();
    for a in 0..NODES {
        f += x[a] * g[a].transpose();
    }
    f
}

/// F at the centroid.
pub(crate) fn centroid_deformation_gradient(rest: &TetRest, x: &[Vector3<f64>; NODES]) -> Matrix3<f64> {
    deformation_gradient_at(&grads(rest, &CENTROID), x)
}

/// The smallest det F over the quadrature points.
pub(crate) fn min_jacobian(rest: &TetRest, x: &[Vector3<f64>; NODES]) -> f64 {
    POINTS.iter().map(|l| deformation_gradient_at(&grads(rest, l), x).determinant()).fold(f64::INFINITY, f64::min)
}

/// Σ_q (V/4) Ψ(F_q), infinite where the material is undefined, and the same sum of what
/// `density` returns second (its roundoff bound); `density` maps (material, F) to both.
pub(crate) fn element_energy(
    rest: &TetRest,
    material: &dyn Material,
    x: &[Vector3<f64>; NODES],
    density: impl Fn(&dyn Material, &Matrix3<f64>) -> (f64, f64),
) -> (f64, f64) {
    let w = rest.volume / 4.0;
    POINTS
        .iter()
        .map(|l| density(material, &deformation_gradient_at(&grads(rest, l), x)))
        .fold((0.0, 0.0), |s, t| (s.0 + w * t.0, s.1 + w * t.1))
}

/// Elastic force f_a = −Σ_q (V/4) P(F_q) ∇N_a, as 30 values.
pub(crate) fn element_force(
    rest: &TetRest,
    material: &dyn Material,
    x: &[Vector3<f64>; NODES],
    out: &mut [f64],
) -> Result<(), MaterialError> {
    out.fill(0.0);
    let w = rest.volume / 4.0;
    for l in &POINTS {
        let g = grads(rest, l);
        let p = material.first_piola(&deformation_gradient_at(&g, x))?;
        for a in 0..NODES {
            let fa = -w * (p * g[a]);
            for c in 0..3 {
                out[3 * a + c] += fa[c];
            }
        }
    }
    Ok(())
}

/// Tangent stiffness Σ_q (V/4) Dᵀ (∂P/∂F) D, 30×30 row-major, with D as for the P1 tet.
pub(crate) fn element_stiffness(
    rest: &TetRest,
    material: &dyn Material,
    x: &[Vector3<f64>; NODES],
    out: &mut [f64],
) -> Result<(), MaterialError> {
    out.fill(0.0);
    let w = rest.volume / 4.0;
    for l in &POINTS {
        let g = grads(rest, l);
        let c = material.first_piola_derivative(&deformation_gradient_at(&g, x))?;
        add_point_stiffness(&g, &c, w, out);
    }
    Ok(())
}

/// Adds w Dᵀ C D at one quadrature point with shape gradients `g` (at most 11 nodes: the
/// ten of the element and a bubble) to the row-major (3·len)² `out`.
pub(crate) fn add_point_stiffness(g: &[Vector3<f64>], c: &tetfem_material::Matrix9, w: f64, out: &mut [f64]) {
    let m = 3 * g.len();
    debug_assert!(g.len() <= NODES + 1 && out.len() == m * m);
    // cd[r][3b + k] = Σ_l C[r, vec(k, l)] g_b,l
    let mut cd = [[0.0f64; 3 * (NODES + 1)]; 9];
    for (r, row) in cd.iter_mut().enumerate() {
        for (b, gb) in g.iter().enumerate() {
            for k in 0..3 {
                row[3 * b + k] = (0..3).map(|l| c[(r, vec_index(k, l))] * gb[l]).fold(0.0, |s, t| s + t);
            }
        }
    }
    for (a, ga) in g.iter().enumerate() {
        for i in 0..3 {
            let dst = &mut out[(3 * a + i) * m..(3 * a + i + 1) * m];
            for (col, d) in dst.iter_mut().enumerate() {
                *d += w * (0..3).map(|j| cd[vec_index(i, j)][col] * ga[j]).fold(0.0, |s, t| s + t);
            }
        }
    }
}

/// Consistent nodal weights of a constant body force over the element, as fractions of
/// its volume: ∫N_a dV / V is −1/20 at a corner and 1/5 at an edge node.
pub(crate) const BODY_FORCE_WEIGHTS: [f64; NODES] = [-0.05, -0.05, -0.05, -0.05, 0.2, 0.2, 0.2, 0.2, 0.2, 0.2];
