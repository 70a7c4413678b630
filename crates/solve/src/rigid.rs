//! Which rigid motions the fixed DOFs leave free, found before any factorization fails.

use nalgebra::{SMatrix, SymmetricEigen, Vector3};
use tetfem_assembly::DofMap;

/// A rigid motion of one connected part of a mesh.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum RigidMotion {
    /// Sliding along x.
    TranslationX,
    /// Sliding along y.
    TranslationY,
    /// Sliding along z.
    TranslationZ,
    /// Turning about an axis parallel to x.
    RotationX,
    /// Turning about an axis parallel to y.
    RotationY,
    /// Turning about an axis parallel to z.
    RotationZ,
    /// A combination of translations and rotations (for example a turn about a skew axis).
    Combined,
}

/// A connected part of the mesh that the fixes do not hold.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct Unrestrained {
    /// Index of the connected component.
    pub component: usize,
    /// Its number of vertices.
    pub vertices: usize,
    /// One motion per free rigid mode (up to six).
    pub motions: Vec<RigidMotion>,
}

/// The rigid motions each connected component can make without moving a fixed DOF.
///
/// `component_of_vertex[v]` is the component of vertex `v` (`usize::MAX` for vertices no
/// tet uses, which are skipped). A component is held when the fixed DOFs' values of its
/// six rigid modes (three translations, three rotations about its centroid) span all six:
/// the smallest eigenvalue of their 6×6 Gram matrix, with rotations scaled by the
/// component's size, is compared with the largest.
///
/// # Panics
/// If the lengths of `positions`, `component_of_vertex` and `dofs` disagree.
#[track_caller]
pub fn unrestrained_parts(positions: &[f64], component_of_vertex: &[usize], dofs: &DofMap) -> Vec<Unrestrained> {
    assert_eq!(positions.len(), 3 * component_of_vertex.len());
    assert_eq!(dofs.num_dofs(), positions.len());
    let count = component_of_vertex.iter().filter(|&&c| c != usize::MAX).map(|&c| c + 1).max().unwrap_or(0);
    let p = |v: usize| Vector3::new(positions[3 * v], positions[3 * v + 1], positions[3 * v + 2]);
    let mut centroid = vec![Vector3::zeros(); count];
    let mut size = vec![0usize; count];
    for (v, &c) in component_of_vertex.iter().enumerate() {
        if c != usize::MAX {
            centroid[c] += p(v);
            size[c] += 1;
        }
    }
    for c in 0..count {
        centroid[c] /= size[c].max(1) as f64;
    }
    let mut radius = vec![0.0f64; count];
    for (v, &c) in component_of_vertex.iter().enumerate() {
        if c != usize::MAX {
            radius[c] = radius[c].max((p(v) - centroid[c]).norm());
        }
    }
    let mut gram = vec![SMatrix::<f64, 6, 6>::zeros(); count];
    for (v, &c) in component_of_vertex.iter().enumerate() {
        if c == usize::MAX {
            continue;
        }
        let r = (p(v) - centroid[c]) / radius[c].max(f64::MIN_POSITIVE);
        for k in 0..3 {
            if !dofs.is_fixed(3 * v + k) {
                continue;
            }
            // Component k of each rigid mode at this vertex: translations e_m, rotations e_m × r.
            let mut row = SMatrix::<f64, 6, 1>::zeros();
            row[k] = 1.0;
            for m in 0..3 {
                row[3 + m] = Vector3::ith(m, 1.0).cross(&r)[k];
            }
            gram[c] += row * row.transpose();
        }
    }
    let names = [
        RigidMotion::TranslationX,
        RigidMotion::TranslationY,
        RigidMotion::TranslationZ,
        RigidMotion::RotationX,
        RigidMotion::RotationY,
        RigidMotion::RotationZ,
    ];
    let mut out = Vec::new();
    for c in 0..count {
        let eig = SymmetricEigen::new(gram[c]);
        let largest = eig.eigenvalues.iter().fold(0.0f64, |m, &e| m.max(e));
        let mut motions = Vec::new();
        for (i, &e) in eig.eigenvalues.iter().enumerate() {
            if e <= 1e-10 * largest.max(1.0) {
                let mode = eig.eigenvectors.column(i);
                let (m, weight) =
                    mode.iter()
                        .enumerate()
                        .fold((0, 0.0f64), |b, (m, &w)| if w.abs() > b.1 { (m, w.abs()) } else { b });
                motions.push(if weight > 0.999 { names[m] } else { RigidMotion::Combined });
            }
        }
        if !motions.is_empty() {
            motions.sort_by_key(|m| *m as u8);
            out.push(Unrestrained { component: c, vertices: size[c], motions });
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cube_positions() -> Vec<f64> {
        (0..8).flat_map(|v| [(v & 1) as f64, ((v >> 1) & 1) as f64, ((v >> 2) & 1) as f64]).collect()
    }

    #[test]
    fn clamped_face_holds_everything() {
        let x = cube_positions();
        // Vertices 0, 2, 4, 6 are the face x = 0.
        let dofs = DofMap::new(24, [0, 2, 4, 6].iter().flat_map(|&v| (0..3).map(move |c| (3 * v + c, 0.0)))).unwrap();
        assert!(unrestrained_parts(&x, &[0; 8], &dofs).is_empty());
    }

    #[test]
    fn names_what_is_free() {
        let x = cube_positions();
        let none = DofMap::new(24, []).unwrap();
        let free = unrestrained_parts(&x, &[0; 8], &none);
        assert_eq!(free.len(), 1);
        assert_eq!(free[0].motions.len(), 6);
        // x held on the face x = 0: free to slide in y, z and turn about x.
        let x_only = DofMap::new(24, [0, 2, 4, 6].map(|v| (3 * v, 0.0))).unwrap();
        let free = unrestrained_parts(&x, &[0; 8], &x_only);
        assert_eq!(free[0].motions, vec![RigidMotion::TranslationY, RigidMotion::TranslationZ, RigidMotion::RotationX]);
        // A second, unheld component is reported on its own.
        let all_first =
            DofMap::new(24, [0, 2, 4, 6].iter().flat_map(|&v| (0..3).map(move |c| (3 * v + c, 0.0)))).unwrap();
        let split = [0, 1, 0, 1, 0, 1, 0, 1];
        let free = unrestrained_parts(&x, &split, &all_first);
        assert_eq!(free.len(), 1);
        assert_eq!(free[0].component, 1);
        assert_eq!(free[0].vertices, 4);
    }
}
