//! External loads as flat full-DOF vectors (`3·num_nodes` values, DOF `3·n + c`), and
//! the support reactions of an equilibrium state.
//!
//! A load vector holds the forces the outside world applies to the nodes, so equilibrium
//! reads f_int(x) + f_ext(x) = 0 with f_int from [`Assembler::force`]. Every load function
//! *adds* into its output, so several loads accumulate in one vector.
//!
//! Surface loads take triangles `[a, b, c]` oriented outward (the right-hand normal
//! (b − a) × (c − a) points out of the body, as [`TetMesh::boundary_faces`] gives them) and
//! positions of their own: rest positions for a dead load, current positions for a
//! follower load. They loop over the faces in order, which fixes the summation order; a
//! surface has far fewer faces than the volume has elements, so this costs little.
//!
//! [`TetMesh::boundary_faces`]: tetfem_mesh::TetMesh::boundary_faces

use crate::{Assembler, AssemblyError, DofMap};
use nalgebra::{Matrix3, Vector3};
use rayon::prelude::*;

#[inline]
fn vertex(positions: &[f64], v: usize) -> Vector3<f64> {
    Vector3::new(positions[3 * v], positions[3 * v + 1], positions[3 * v + 2])
}

#[inline]
fn add_at(out: &mut [f64], v: usize, f: &Vector3<f64>) {
    for c in 0..3 {
        out[3 * v + c] += f[c];
    }
}

/// Checked before anything is written, so a bad face never leaves `out` half updated.
#[track_caller]
fn check_faces<const N: usize>(positions: &[f64], faces: &[[usize; N]]) {
    assert_eq!(positions.len() % 3, 0, "position vector length {} is not a multiple of 3", positions.len());
    let n = positions.len() / 3;
    if let Some((f, face)) = faces.iter().enumerate().find(|(_, face)| face.iter().any(|&v| v >= n)) {
        panic!("face {f} {face:?} names a vertex beyond the {n} vertices of the positions");
    }
}

#[track_caller]
fn check_out(positions: &[f64], out: &[f64]) {
    assert_eq!(out.len(), positions.len(), "load vector length must match the positions");
}

/// Twice the area vector (b − a) × (c − a) of a face.
#[inline]
fn double_area_vector(positions: &[f64], face: &[usize; 3]) -> Vector3<f64> {
    let [a, b, c] = face.map(|v| vertex(positions, v));
    (b - a).cross(&(c - a))
}

/// Adds the consistent nodal loads of a constant traction `traction` (force per area, Pa)
/// on the triangles `faces` into `out`: each vertex of a triangle of area A gets
/// `traction·A/3`, exact for P1 elements (the load does work ∫ t·u dA on any piecewise
/// linear displacement u).
///
/// The areas are measured at `positions` (flat, `3·v + c`): rest positions give a dead load
/// of fixed total force, current positions a load per current area.
///
/// # Panics
/// If `positions.len()` is not a multiple of 3, `out.len() != positions.len()`, or a face
/// names a vertex beyond the positions. `out` is not touched then.
#[track_caller]
pub fn surface_traction_load(positions: &[f64], faces: &[[usize; 3]], traction: Vector3<f64>, out: &mut [f64]) {
    check_faces(positions, faces);
    check_out(positions, out);
    for face in faces {
        let share = traction * (double_area_vector(positions, face).norm() / 6.0);
        for &v in face {
            add_at(out, v, &share);
        }
    }
}

/// Total area of the triangles `faces` at `positions` (flat, `3·v + c`), summed in face
/// order.
///
/// # Panics
/// If `positions.len()` is not a multiple of 3 or a face names a vertex beyond the positions.
#[track_caller]
pub fn surface_area(positions: &[f64], faces: &[[usize; 3]]) -> f64 {
    check_faces(positions, faces);
    faces.iter().map(|face| 0.5 * double_area_vector(positions, face).norm()).fold(0.0, |s, t| s + t)
}

/// Adds the nodal loads of a uniform pressure `pressure` (Pa) on the outward-oriented
/// triangles `faces` into `out`: each vertex of a face gets −p·n·A/3 with n its unit
/// outward normal and A its area at `positions`, i.e. −p (b − a) × (c − a) / 6.
///
/// Positive pressure pushes into the body. With current positions this is a follower
/// load (it turns with the surface); its derivative is [`pressure_load_jacobian`]. On a
/// closed surface, or one whose boundary edges do not move, it is conservative, with the
/// potential of [`pressure_potential`].
///
/// # Panics
/// If `positions.len()` is not a multiple of 3, `out.len() != positions.len()`, or a face
/// names a vertex beyond the positions. `out` is not touched then.
///
/// # Example
/// ```
/// use tetfem_assembly::pressure_load;
/// // One triangle in the z = 0 plane, normal +z, area 1/2.
/// let x = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0];
/// let mut f = [0.0; 9];
/// pressure_load(&x, &[[0, 1, 2]], 6.0, &mut f);
/// assert_eq!(f, [0.0, 0.0, -1.0, 0.0, 0.0, -1.0, 0.0, 0.0, -1.0]);
/// ```
#[track_caller]
pub fn pressure_load(positions: &[f64], faces: &[[usize; 3]], pressure: f64, out: &mut [f64]) {
    check_faces(positions, faces);
    check_out(positions, out);
    for face in faces {
        let share = double_area_vector(positions, face) * (-pressure / 6.0);
        for &v in face {
            add_at(out, v, &share);
        }
    }
}

/// The cross-product matrix [w]×, with [w]× v = w × v.
#[inline]
fn skew(w: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -w.z, w.y, w.z, 0.0, -w.x, -w.y, w.x, 0.0)
}

/// Jacobian ∂f/∂x of the follower [`pressure_load`] f(x), as triplets
/// `(row DOF, column DOF, value)`, to be summed where they repeat.
///
/// With n = (b − a) × (c − a), ∂n/∂a = [c − b]×, ∂n/∂b = [a − c]×, ∂n/∂c = [b − a]×
/// (\[w\]× the cross-product matrix), and every vertex of the face carries −p n / 6: the
/// 3×3 block of vertex i against vertex j is −p/6 \[e_j\]×. The structural zeros on the
/// diagonals of those blocks are left out, so each face gives 54 triplets, in face order.
///
/// The matrix is not symmetric in general; summed over a closed surface it is (it is then
/// −∂²W/∂x² of [`pressure_potential`]). Note the sign: this is the derivative of the load
/// itself, so Newton on f_int(x) + f_ext(x) = 0 uses the tangent K − ∂f_ext/∂x, with
/// K = −∂f_int/∂x from [`Assembler::stiffness`].
///
/// # Panics
/// If `positions.len()` is not a multiple of 3 or a face names a vertex beyond the positions.
#[track_caller]
pub fn pressure_load_jacobian(positions: &[f64], faces: &[[usize; 3]], pressure: f64) -> Vec<(usize, usize, f64)> {
    check_faces(positions, faces);
    let mut triplets = Vec::with_capacity(54 * faces.len());
    for face in faces {
        let [a, b, c] = face.map(|v| vertex(positions, v));
        let blocks = [c - b, a - c, b - a].map(|e| skew(&e) * (-pressure / 6.0));
        for &row in face {
            for (&col, block) in face.iter().zip(&blocks) {
                for r in 0..3 {
                    for s in (0..3).filter(|&s| s != r) {
                        triplets.push((3 * row + r, 3 * col + s, block[(r, s)]));
                    }
                }
            }
        }
    }
    triplets
}

/// Potential W = p·V of the pressure load, with V = Σ_faces a·(b × c)/6 over the faces
/// `[a, b, c]` at `positions`, summed in face order.
///
/// For a closed, outward-oriented surface V is the enclosed volume and the follower
/// [`pressure_load`] is exactly f = −∂W/∂x: the pressure's potential energy grows with the
/// volume it is pushed back by, so the total potential of a pressurised body is E(x) + p V.
/// For an open surface the load differs from −∂W/∂x at the vertices on its boundary edges,
/// f_a + ∂W/∂a = −p/6 a × Σ(b − c) over the faces `[a, b, c]` at vertex a (a sum that
/// vanishes where the faces close around a), and W depends on the origin; the load is
/// conservative then only if those boundary vertices are fixed.
///
/// # Panics
/// If `positions.len()` is not a multiple of 3 or a face names a vertex beyond the positions.
#[track_caller]
pub fn pressure_potential(positions: &[f64], faces: &[[usize; 3]], pressure: f64) -> f64 {
    check_faces(positions, faces);
    let volume = faces
        .iter()
        .map(|face| {
            let [a, b, c] = face.map(|v| vertex(positions, v));
            a.dot(&b.cross(&c)) / 6.0
        })
        .fold(0.0, |s, t| s + t);
    pressure * volume
}

/// Adds the consistent nodal loads of a constant traction on flat 6-node triangles
/// `[a, b, c, ab, bc, ca]` (the faces of quadratic tets, edge nodes at the midpoints) into
/// `out`: ∫N_a dA is 0 at the corners and A/3 at each edge node, so the edge nodes carry
/// the whole `traction·A`.
///
/// # Panics
/// As [`surface_traction_load`].
#[track_caller]
pub fn quadratic_surface_traction_load(
    positions: &[f64],
    faces: &[[usize; 6]],
    traction: Vector3<f64>,
    out: &mut [f64],
) {
    check_faces(positions, faces);
    check_out(positions, out);
    for face in faces {
        let corners = [face[0], face[1], face[2]];
        let share = traction * (double_area_vector(positions, &corners).norm() / 6.0);
        for &v in &face[3..] {
            add_at(out, v, &share);
        }
    }
}

/// Dunavant's 6-point rule on the unit triangle (degree 4): barycentric point, weight
/// (weights sum to 1; multiply by the reference area 1/2).
const TRI6: [([f64; 3], f64); 6] = {
    const A1: f64 = 0.445_948_490_915_965;
    const W1: f64 = 0.223_381_589_678_011;
    const A2: f64 = 0.091_576_213_509_771;
    const W2: f64 = 0.109_951_743_655_322;
    [
        ([A1, A1, 1.0 - 2.0 * A1], W1),
        ([A1, 1.0 - 2.0 * A1, A1], W1),
        ([1.0 - 2.0 * A1, A1, A1], W1),
        ([A2, A2, 1.0 - 2.0 * A2], W2),
        ([A2, 1.0 - 2.0 * A2, A2], W2),
        ([1.0 - 2.0 * A2, A2, A2], W2),
    ]
};

/// The 6-node triangle at barycentric `l` = (1 − ξ − η, ξ, η): N, ∂N/∂ξ and ∂N/∂η of its
/// corners and then its edge nodes (ab, bc, ca).
#[inline]
fn tri6_shape(l: &[f64; 3]) -> ([f64; 6], [f64; 6], [f64; 6]) {
    let n = [
        l[0] * (2.0 * l[0] - 1.0),
        l[1] * (2.0 * l[1] - 1.0),
        l[2] * (2.0 * l[2] - 1.0),
        4.0 * l[0] * l[1],
        4.0 * l[1] * l[2],
        4.0 * l[2] * l[0],
    ];
    let dxi = [1.0 - 4.0 * l[0], 4.0 * l[1] - 1.0, 0.0, 4.0 * (l[0] - l[1]), 4.0 * l[2], -4.0 * l[2]];
    let deta = [1.0 - 4.0 * l[0], 0.0, 4.0 * l[2] - 1.0, -4.0 * l[1], 4.0 * l[1], 4.0 * (l[0] - l[2])];
    (n, dxi, deta)
}

/// Adds the nodal loads of a uniform follower pressure on 6-node triangles
/// `[a, b, c, ab, bc, ca]` at `positions` (which may curve them) into `out`:
/// f_a = −p ∫ N_a (x_ξ × x_η) dξ dη, integrated exactly (degree 4) by a 6-point rule.
/// On a flat face this is −p n A/3 at each edge node and nothing at the corners.
///
/// # Panics
/// As [`pressure_load`].
#[track_caller]
pub fn quadratic_pressure_load(positions: &[f64], faces: &[[usize; 6]], pressure: f64, out: &mut [f64]) {
    check_faces(positions, faces);
    check_out(positions, out);
    for face in faces {
        let x = face.map(|v| vertex(positions, v));
        let mut f = [Vector3::zeros(); 6];
        for (l, w) in &TRI6 {
            let (n, dxi, deta) = tri6_shape(l);
            let (mut x_xi, mut x_eta) = (Vector3::zeros(), Vector3::zeros());
            for a in 0..6 {
                x_xi += x[a] * dxi[a];
                x_eta += x[a] * deta[a];
            }
            let area_vector = x_xi.cross(&x_eta) * (0.5 * w);
            for a in 0..6 {
                f[a] -= area_vector * (pressure * n[a]);
            }
        }
        for (v, fa) in face.iter().zip(&f) {
            add_at(out, *v, fa);
        }
    }
}

/// Jacobian ∂f/∂x of the follower [`quadratic_pressure_load`] f(x), as triplets
/// `(row DOF, column DOF, value)` to be summed where they repeat: with n = x_ξ × x_η,
/// ∂n/∂x_b = (∂N_b/∂η) \[x_ξ\]× − (∂N_b/∂ξ) \[x_η\]×, and f_a = −p ∫ N_a n, integrated by the
/// same 6-point rule (exactly: the integrand is of degree 4). 324 triplets per face.
///
/// # Panics
/// As [`pressure_load_jacobian`].
#[track_caller]
pub fn quadratic_pressure_load_jacobian(
    positions: &[f64],
    faces: &[[usize; 6]],
    pressure: f64,
) -> Vec<(usize, usize, f64)> {
    check_faces(positions, faces);
    let mut triplets = Vec::with_capacity(324 * faces.len());
    for face in faces {
        let x = face.map(|v| vertex(positions, v));
        let mut blocks = [[Matrix3::zeros(); 6]; 6];
        for (l, w) in &TRI6 {
            let (n, dxi, deta) = tri6_shape(l);
            let (mut x_xi, mut x_eta) = (Vector3::zeros(), Vector3::zeros());
            for a in 0..6 {
                x_xi += x[a] * dxi[a];
                x_eta += x[a] * deta[a];
            }
            let (s_xi, s_eta) = (skew(&x_xi), skew(&x_eta));
            for b in 0..6 {
                let dn = s_xi * deta[b] - s_eta * dxi[b];
                for a in 0..6 {
                    blocks[a][b] -= dn * (pressure * n[a] * 0.5 * w);
                }
            }
        }
        for (a, &row) in face.iter().enumerate() {
            for (b, &col) in face.iter().enumerate() {
                for r in 0..3 {
                    for c in 0..3 {
                        triplets.push((3 * row + r, 3 * col + c, blocks[a][b][(r, c)]));
                    }
                }
            }
        }
    }
    triplets
}

/// Adds the body force of a constant acceleration field `acceleration` (e.g. gravity,
/// m/s²) into `out`: the consistent nodal loads ρ_e g ∫N_a dV, with ρ_e =
/// `density_of_element[e]` the rest (mass per rest volume) density: ρ_e V_e g / 4 at each
/// vertex of a linear tet; −ρ_e V_e g / 20 at each corner and ρ_e V_e g / 5 at each edge
/// node of a quadratic one. It is a dead load: it does not depend on the positions.
///
/// Element vectors are computed in parallel and summed per node in increasing element
/// order, so the bits do not depend on the thread count.
///
/// # Panics
/// If `density_of_element` does not have one entry per element or `out` is not of length
/// [`Assembler::num_dofs`].
#[track_caller]
pub fn body_force_load(asm: &Assembler, density_of_element: &[f64], acceleration: Vector3<f64>, out: &mut [f64]) {
    assert_eq!(density_of_element.len(), asm.num_elements(), "one density per element");
    assert_eq!(out.len(), asm.num_dofs(), "load vector length");
    let width = 3 * asm.nodes_per_element();
    let quadratic = asm.order() == crate::ElementOrder::Tet10;
    let mut per_element = vec![0.0; width * asm.num_elements()];
    per_element.par_chunks_mut(width).enumerate().for_each(|(e, dst)| {
        let mass = density_of_element[e] * asm.rest_volume(e);
        for (a, node) in dst.chunks_mut(3).enumerate() {
            let weight = if quadratic { crate::quadratic::BODY_FORCE_WEIGHTS[a] } else { 0.25 };
            node.copy_from_slice((acceleration * (mass * weight)).as_slice());
        }
    });
    let mut load = vec![0.0; asm.num_dofs()];
    asm.gather_element_vectors(&per_element, &mut load);
    for (o, l) in out.iter_mut().zip(&load) {
        *o += l;
    }
}

/// Adds the share of a constant acceleration field's body force that falls on the
/// elements' interior DOFs into `per_element` (one entry per element; an empty vector is
/// filled with zeros first): ρ_e V_e g · 32/105, the mean of the bubble
/// ([`bubble_shape`](crate::bubble_shape)) times the element's weight, for elements that
/// have interior DOFs ([`Assembler::has_interior_dofs`]), and nothing otherwise. Give the
/// sum of all body forces' shares to [`Assembler::set_interior_loads`], next to the nodal
/// loads of [`body_force_load`].
///
/// # Panics
/// If `density_of_element` or a non-empty `per_element` does not have one entry per
/// element.
#[track_caller]
pub fn interior_body_force_load(
    asm: &Assembler,
    density_of_element: &[f64],
    acceleration: Vector3<f64>,
    per_element: &mut Vec<Vector3<f64>>,
) {
    assert_eq!(density_of_element.len(), asm.num_elements(), "one density per element");
    if per_element.is_empty() {
        per_element.resize(asm.num_elements(), Vector3::zeros());
    }
    assert_eq!(per_element.len(), asm.num_elements(), "one interior load per element");
    if !asm.has_interior_dofs() {
        return;
    }
    for (e, load) in per_element.iter_mut().enumerate() {
        *load += acceleration * (density_of_element[e] * asm.rest_volume(e) * crate::linear_pressure::BUBBLE_MEAN);
    }
}

/// Reaction forces at the fixed DOFs of an equilibrium state `positions` under the external
/// load `f_ext`: −(f_int(x) + f_ext) on fixed DOFs, the force the supports must provide, and
/// 0 on free DOFs.
///
/// The result only means support forces where the free DOFs are in equilibrium; the free
/// residual is not reported here.
///
/// # Errors
/// Those of [`Assembler::force`]: [`AssemblyError::Inverted`] naming the first inverted
/// element where the material is undefined there.
///
/// # Panics
/// If `dofs`, `positions` or `f_ext` does not have [`Assembler::num_dofs`] entries.
#[track_caller]
pub fn reactions(asm: &Assembler, dofs: &DofMap, positions: &[f64], f_ext: &[f64]) -> Result<Vec<f64>, AssemblyError> {
    assert_eq!(dofs.num_dofs(), asm.num_dofs(), "DOF map size");
    assert_eq!(f_ext.len(), asm.num_dofs(), "external load length");
    let mut r = vec![0.0; asm.num_dofs()];
    asm.force(positions, &mut r)?;
    for (d, (r, f)) in r.iter_mut().zip(f_ext).enumerate() {
        *r = if dofs.is_fixed(d) { -(*r + f) } else { 0.0 };
    }
    Ok(r)
}

#[cfg(test)]
mod tests;
