//! Point location: which tet holds a point, with its barycentric coordinates, or how far
//! outside the mesh the point is.

use crate::TetMesh;
use nalgebra::{Matrix3, Vector3};

/// Where a point lies relative to a mesh.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PointLocation {
    /// Inside (or on the boundary of) tet `tet`, at barycentric coordinates `barycentric`
    /// (one per corner, in the tet's order, summing to 1, each ≥ 0 up to roundoff).
    Inside {
        /// The tet.
        tet: usize,
        /// The point's barycentric coordinates in it.
        barycentric: [f64; 4],
    },
    /// Outside every tet: `distance` (same unit as the mesh) to the nearest boundary
    /// point, `nearest`.
    Outside {
        /// Distance to the boundary.
        distance: f64,
        /// The nearest point of the boundary.
        nearest: Vector3<f64>,
    },
}

/// Barycentric coordinates of `p` in the tet with corners `x`; `None` for a flat tet.
fn barycentric(x: [Vector3<f64>; 4], p: &Vector3<f64>) -> Option<[f64; 4]> {
    let m = Matrix3::from_columns(&[x[1] - x[0], x[2] - x[0], x[3] - x[0]]);
    let l = m.try_inverse()? * (p - x[0]);
    Some([1.0 - l.x - l.y - l.z, l.x, l.y, l.z])
}

/// The point of triangle `t` nearest to `p` (Ericson, Real-Time Collision Detection, 5.1.5).
fn nearest_on_triangle(p: &Vector3<f64>, [a, b, c]: [Vector3<f64>; 3]) -> Vector3<f64> {
    let (ab, ac, ap) = (b - a, c - a, p - a);
    let (d1, d2) = (ab.dot(&ap), ac.dot(&ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return a;
    }
    let bp = p - b;
    let (d3, d4) = (ab.dot(&bp), ac.dot(&bp));
    if d3 >= 0.0 && d4 <= d3 {
        return b;
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        return a + ab * (d1 / (d1 - d3));
    }
    let cp = p - c;
    let (d5, d6) = (ab.dot(&cp), ac.dot(&cp));
    if d6 >= 0.0 && d5 <= d6 {
        return c;
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        return a + ac * (d2 / (d2 - d6));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
    }
    let denom = 1.0 / (va + vb + vc);
    a + ab * (vb * denom) + ac * (vc * denom)
}

impl TetMesh {
    /// Locates `p`: the tet that holds it (of several, on a shared face or edge, the one
    /// in which its smallest barycentric coordinate is largest, then the lowest index), or
    /// its distance to the boundary. A point within 1e-9 of a tet's size outside it counts
    /// as inside, so points on the boundary are found.
    ///
    /// Visits every tet: for a few probe points, not for many.
    ///
    /// # Example
    /// ```
    /// use tetfem_mesh::{box_mesh, BoxSplit, PointLocation, Vector3};
    /// let mesh = box_mesh([2, 2, 2], 1.0, BoxSplit::Conforming).unwrap();
    /// assert!(matches!(mesh.locate(&Vector3::new(0.5, 0.5, 0.5)), PointLocation::Inside { .. }));
    /// match mesh.locate(&Vector3::new(0.5, 0.5, 3.0)) {
    ///     PointLocation::Outside { distance, .. } => assert!((distance - 2.0).abs() < 1e-12),
    ///     inside => panic!("{inside:?}"),
    /// }
    /// ```
    pub fn locate(&self, p: &Vector3<f64>) -> PointLocation {
        let v = self.vertices();
        let mut best: Option<(usize, [f64; 4], f64)> = None;
        for (t, tet) in self.tets().iter().enumerate() {
            let Some(l) = barycentric(tet.map(|i| v[i]), p) else { continue };
            let worst = l.iter().copied().fold(f64::INFINITY, f64::min);
            if best.is_none_or(|(_, _, w)| worst > w) {
                best = Some((t, l, worst));
            }
        }
        if let Some((tet, barycentric, worst)) = best {
            if worst >= -1e-9 {
                return PointLocation::Inside { tet, barycentric };
            }
        }
        let (distance, nearest) = self
            .boundary_faces()
            .iter()
            .map(|f| {
                let q = nearest_on_triangle(p, f.map(|i| v[i]));
                ((q - p).norm(), q)
            })
            .fold((f64::INFINITY, *p), |a, b| if b.0 < a.0 { b } else { a });
        PointLocation::Outside { distance, nearest }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{box_mesh, BoxSplit};

    #[test]
    fn points_inside_are_found_with_their_barycentric_coordinates() {
        let mesh = box_mesh([4, 3, 3], 0.5, BoxSplit::Conforming).unwrap();
        for p in [Vector3::new(0.3, 0.2, 0.7), Vector3::new(1.5, 1.0, 1.0), Vector3::new(0.0, 0.0, 0.0)] {
            let PointLocation::Inside { tet, barycentric } = mesh.locate(&p) else { panic!("{p:?} not found") };
            let x = mesh.tets()[tet].map(|i| mesh.vertices()[i]);
            let back = x.iter().zip(barycentric).fold(Vector3::zeros(), |s, (x, l)| s + x * l);
            assert!((back - p).norm() < 1e-12, "{p:?}: {back:?}");
            assert!(barycentric.iter().all(|&l| l >= -1e-9));
            assert!((barycentric.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        }
    }

    #[test]
    fn points_outside_report_the_nearest_boundary_point() {
        let mesh = box_mesh([3, 3, 3], 0.5, BoxSplit::Conforming).unwrap();
        // Off a face, off an edge, off a corner.
        for (p, d, q) in [
            (Vector3::new(0.5, 0.4, 1.3), 0.3, Vector3::new(0.5, 0.4, 1.0)),
            (Vector3::new(1.3, 0.5, 1.4), 0.5, Vector3::new(1.0, 0.5, 1.0)),
            (Vector3::new(-1.0, -2.0, -2.0), 3.0, Vector3::zeros()),
        ] {
            match mesh.locate(&p) {
                PointLocation::Outside { distance, nearest } => {
                    assert!((distance - d).abs() < 1e-12, "{p:?}: {distance}");
                    assert!((nearest - q).norm() < 1e-12, "{p:?}: {nearest:?}");
                }
                inside => panic!("{p:?}: {inside:?}"),
            }
        }
    }
}
