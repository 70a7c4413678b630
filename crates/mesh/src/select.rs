use crate::QuadraticNodes;
use crate::{MeshError, TetMesh};
use nalgebra::Vector3;

/// Geometric tests accept points this far outside a region, as a fraction of the
/// bounding-box diagonal, so that regions drawn exactly through grid nodes (`x ≤ h/2`,
/// a box face) pick those nodes despite roundoff in their coordinates.
const RELATIVE_TOLERANCE: f64 = 1e-9;

/// A face of a mesh's bounding box.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Side {
    /// The face of smallest x.
    XMin,
    /// The face of largest x.
    XMax,
    /// The face of smallest y.
    YMin,
    /// The face of largest y.
    YMax,
    /// The face of smallest z.
    ZMin,
    /// The face of largest z.
    ZMax,
}

impl Side {
    /// The axis (0, 1, 2 for x, y, z) and whether this is its upper face.
    fn axis(self) -> (usize, bool) {
        match self {
            Side::XMin => (0, false),
            Side::XMax => (0, true),
            Side::YMin => (1, false),
            Side::YMax => (1, true),
            Side::ZMin => (2, false),
            Side::ZMax => (2, true),
        }
    }
}

/// A named selection of part of a mesh, for [`TetMesh::select_nodes`],
/// [`TetMesh::select_boundary_faces`] and [`TetMesh::select_tets`].
///
/// The bounding box that [`Region::RelativeBox`] and [`Region::Side`] refer to is that of
/// the vertices some tet uses (the same as [`TetMesh::bounding_box`] unless the mesh has
/// unreferenced vertices). Every geometric test also accepts points up to
/// `tol = 1e-9 × (bounding-box diagonal)` outside the region, so boundaries are inclusive.
#[derive(Debug, Clone, PartialEq)]
pub enum Region {
    /// The whole mesh.
    All,
    /// Points with `min ≤ p ≤ max` componentwise.
    Box {
        /// Lower corner.
        min: Vector3<f64>,
        /// Upper corner; no component may be below `min`'s.
        max: Vector3<f64>,
    },
    /// A box given in coordinates relative to the bounding box: `(0, 0, 0)` is its lower
    /// corner and `(1, 1, 1)` its upper one (values outside `[0, 1]` reach beyond it).
    RelativeBox {
        /// Lower corner, relative.
        min: Vector3<f64>,
        /// Upper corner, relative; no component may be below `min`'s.
        max: Vector3<f64>,
    },
    /// Points within `tolerance` of the plane through `point` with normal `normal`.
    Plane {
        /// A point on the plane.
        point: Vector3<f64>,
        /// The plane's normal; any nonzero length.
        normal: Vector3<f64>,
        /// Largest distance from the plane (at least 0), on top of `tol`.
        tolerance: f64,
    },
    /// Points with `(p − point) · normal ≤ 0`: the side of the plane opposite the normal.
    HalfSpace {
        /// A point on the bounding plane.
        point: Vector3<f64>,
        /// The normal, pointing away from the selected side; any nonzero length.
        normal: Vector3<f64>,
    },
    /// Points with `|p − center| ≤ radius`.
    Sphere {
        /// Centre of the ball.
        center: Vector3<f64>,
        /// Its radius (at least 0).
        radius: f64,
    },
    /// Points on one face of the bounding box (within `tol`).
    Side(Side),
    /// An explicit list of vertex indices (0-based; order and repeats do not matter).
    Nodes(Vec<usize>),
}

/// A validated region in absolute coordinates, tolerance included.
enum Resolved {
    All,
    Aabb { min: Vector3<f64>, max: Vector3<f64> },
    Slab { point: Vector3<f64>, normal: Vector3<f64>, half_width: f64 },
    HalfSpace { point: Vector3<f64>, normal: Vector3<f64>, slack: f64 },
    Ball { center: Vector3<f64>, radius: f64 },
    Nodes(Vec<bool>),
}

impl Resolved {
    /// Whether the point `p` is in a geometric region; `Nodes` contains no point.
    fn contains(&self, p: &Vector3<f64>) -> bool {
        match self {
            Resolved::All => true,
            Resolved::Aabb { min, max } => (0..3).all(|i| min[i] <= p[i] && p[i] <= max[i]),
            Resolved::Slab { point, normal, half_width } => (p - point).dot(normal).abs() <= *half_width,
            Resolved::HalfSpace { point, normal, slack } => (p - point).dot(normal) <= *slack,
            Resolved::Ball { center, radius } => (p - center).norm() <= *radius,
            Resolved::Nodes(_) => false,
        }
    }
}

impl TetMesh {
    /// The vertices in `region`, sorted, leaving out vertices that no tet uses.
    ///
    /// An empty selection is not an error: the caller knows what the selection is for and
    /// can name it in its own error.
    ///
    /// # Errors
    /// [`MeshError::InvalidRegion`] if a box has `min > max` along some axis, a sphere a
    /// negative radius, a plane a zero normal or negative tolerance, a parameter is not
    /// finite, or a [`Region::Nodes`] index is not a vertex of the mesh (the error names it).
    pub fn select_nodes(&self, region: &Region) -> Result<Vec<usize>, MeshError> {
        let mask = self.node_mask(region)?;
        Ok((0..mask.len()).filter(|&v| mask[v]).collect())
    }

    /// The outward boundary faces (see [`TetMesh::boundary_faces`], in its order) whose
    /// three vertices are all in [`TetMesh::select_nodes`]`(region)`.
    ///
    /// An empty selection is not an error (see [`TetMesh::select_nodes`]).
    ///
    /// # Errors
    /// As [`TetMesh::select_nodes`].
    pub fn select_boundary_faces(&self, region: &Region) -> Result<Vec<[usize; 3]>, MeshError> {
        let mask = self.node_mask(region)?;
        Ok(self.boundary_faces().into_iter().filter(|f| f.iter().all(|&v| mask[v])).collect())
    }

    /// The tets whose centroid is in `region`, sorted; for [`Region::Nodes`], the tets all
    /// four of whose vertices are in the list.
    ///
    /// A centroid never lies on the bounding box, so [`Region::Side`] selects no tets, and
    /// a [`Region::Plane`] only those whose centroid is within its tolerance. An empty
    /// selection is not an error (see [`TetMesh::select_nodes`]).
    ///
    /// # Errors
    /// As [`TetMesh::select_nodes`].
    pub fn select_tets(&self, region: &Region) -> Result<Vec<usize>, MeshError> {
        let (resolved, _) = self.resolve(region)?;
        let tets = self.tets().iter().enumerate();
        Ok(match &resolved {
            Resolved::Nodes(listed) => tets.filter(|(_, t)| t.iter().all(|&v| listed[v])).map(|(i, _)| i).collect(),
            _ => tets
                .filter(|(_, t)| {
                    let [a, b, c, d] = t.map(|v| self.vertices()[v]);
                    resolved.contains(&((a + b + c + d) / 4.0))
                })
                .map(|(i, _)| i)
                .collect(),
        })
    }

    /// The nodes of 10-node tets ([`QuadraticNodes`] of this mesh) in `region`, sorted:
    /// [`select_nodes`](Self::select_nodes)'s vertices, and the edge nodes whose midpoint
    /// lies in a geometric region, or (for [`Region::Nodes`]) whose two ends are listed.
    ///
    /// # Errors
    /// As [`TetMesh::select_nodes`].
    pub fn select_quadratic_nodes(&self, nodes: &QuadraticNodes, region: &Region) -> Result<Vec<usize>, MeshError> {
        let vertices = self.select_nodes(region)?;
        let (resolved, _) = self.resolve(region)?;
        Ok(match resolved {
            Resolved::Nodes(_) => nodes.extend_selection(&vertices),
            _ => {
                let nv = self.num_vertices();
                let edge_nodes = nodes.edges().iter().enumerate().filter_map(|(k, [a, b])| {
                    resolved.contains(&((self.vertices()[*a] + self.vertices()[*b]) / 2.0)).then_some(nv + k)
                });
                vertices.into_iter().chain(edge_nodes).collect()
            }
        })
    }

    /// Which vertices are both used by a tet and in `region`.
    fn node_mask(&self, region: &Region) -> Result<Vec<bool>, MeshError> {
        let (resolved, mut mask) = self.resolve(region)?;
        for (v, selected) in mask.iter_mut().enumerate() {
            *selected = *selected
                && match &resolved {
                    Resolved::Nodes(listed) => listed[v],
                    _ => resolved.contains(&self.vertices()[v]),
                };
        }
        Ok(mask)
    }

    /// Validates `region` and turns it into absolute coordinates with the tolerance
    /// applied; also returns which vertices some tet uses.
    fn resolve(&self, region: &Region) -> Result<(Resolved, Vec<bool>), MeshError> {
        let mut used = vec![false; self.num_vertices()];
        for tet in self.tets() {
            for &v in tet {
                used[v] = true;
            }
        }
        let mut points = self.vertices().iter().zip(&used).filter(|(_, &u)| u).map(|(p, _)| p);
        let first = points.next().copied().unwrap_or_else(Vector3::zeros);
        let (lo, hi) = points.fold((first, first), |(lo, hi), p| (lo.inf(p), hi.sup(p)));
        let tol = RELATIVE_TOLERANCE * (hi - lo).norm();
        let grow = Vector3::repeat(tol);
        let resolved = match region {
            Region::All => Resolved::All,
            Region::Box { min, max } => {
                check_box("box", min, max)?;
                Resolved::Aabb { min: min - grow, max: max + grow }
            }
            Region::RelativeBox { min, max } => {
                check_box("relative box", min, max)?;
                let size = hi - lo;
                Resolved::Aabb { min: lo + min.component_mul(&size) - grow, max: lo + max.component_mul(&size) + grow }
            }
            Region::Plane { point, normal, tolerance } => {
                check_finite("plane point", point)?;
                if !(tolerance.is_finite() && *tolerance >= 0.0) {
                    return Err(invalid(format!("plane tolerance must be finite and at least 0, got {tolerance}")));
                }
                Resolved::Slab { point: *point, normal: unit_normal("plane", normal)?, half_width: tolerance + tol }
            }
            Region::HalfSpace { point, normal } => {
                check_finite("half-space point", point)?;
                Resolved::HalfSpace { point: *point, normal: unit_normal("half-space", normal)?, slack: tol }
            }
            Region::Sphere { center, radius } => {
                check_finite("sphere centre", center)?;
                if !(radius.is_finite() && *radius >= 0.0) {
                    return Err(invalid(format!("sphere radius must be finite and at least 0, got {radius}")));
                }
                Resolved::Ball { center: *center, radius: radius + tol }
            }
            Region::Side(side) => {
                let (axis, upper) = side.axis();
                let at = if upper { hi[axis] } else { lo[axis] };
                let mut min = Vector3::repeat(f64::NEG_INFINITY);
                let mut max = Vector3::repeat(f64::INFINITY);
                min[axis] = at - tol;
                max[axis] = at + tol;
                Resolved::Aabb { min, max }
            }
            Region::Nodes(list) => {
                let n = self.num_vertices();
                let mut listed = vec![false; n];
                for (entry, &v) in list.iter().enumerate() {
                    if v >= n {
                        return Err(invalid(format!(
                            "node {v} (entry {entry} of the list) is out of range: the mesh has {n} vertices \
                             (0-based indices)"
                        )));
                    }
                    listed[v] = true;
                }
                Resolved::Nodes(listed)
            }
        };
        Ok((resolved, used))
    }
}

fn invalid(reason: String) -> MeshError {
    MeshError::InvalidRegion { reason }
}

fn show(v: &Vector3<f64>) -> String {
    format!("({}, {}, {})", v.x, v.y, v.z)
}

fn check_finite(what: &str, v: &Vector3<f64>) -> Result<(), MeshError> {
    if v.iter().all(|c| c.is_finite()) {
        Ok(())
    } else {
        Err(invalid(format!("{what} {} is not finite", show(v))))
    }
}

fn check_box(what: &str, min: &Vector3<f64>, max: &Vector3<f64>) -> Result<(), MeshError> {
    check_finite(&format!("{what} min"), min)?;
    check_finite(&format!("{what} max"), max)?;
    match (0..3).find(|&i| min[i] > max[i]) {
        Some(i) => {
            Err(invalid(format!("{what} min {} exceeds max {} along {}", show(min), show(max), ["x", "y", "z"][i])))
        }
        None => Ok(()),
    }
}

fn unit_normal(what: &str, normal: &Vector3<f64>) -> Result<Vector3<f64>, MeshError> {
    check_finite(&format!("{what} normal"), normal)?;
    // Dividing by the largest component first keeps tiny normals from underflowing to zero
    // length when squared.
    let largest = normal.amax();
    if largest == 0.0 {
        return Err(invalid(format!("{what} normal is zero")));
    }
    Ok((normal / largest).normalize())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{box_mesh, BoxSplit};
    use proptest::prelude::*;

    fn v(x: f64, y: f64, z: f64) -> Vector3<f64> {
        Vector3::new(x, y, z)
    }

    /// Index of grid vertex `(i, j, k)` of a box with `ny × nz` vertices per x-layer.
    fn at(dims: [usize; 3], i: usize, j: usize, k: usize) -> usize {
        i * dims[1] * dims[2] + j * dims[2] + k
    }

    #[test]
    fn sides_pick_exact_layers_and_faces() {
        let dims = [4, 3, 2];
        let mesh = box_mesh(dims, 0.5, BoxSplit::Conforming).unwrap();
        // (side, nodes on it, triangles: two per square of that face). XMin: 3 × 2 nodes,
        // 2 × 1 squares; YMin: 4 × 2 nodes, 3 × 1 squares; ZMin: 4 × 3 nodes, 3 × 2 squares.
        let expected = [
            (Side::XMin, 6, 4),
            (Side::XMax, 6, 4),
            (Side::YMin, 8, 6),
            (Side::YMax, 8, 6),
            (Side::ZMin, 12, 12),
            (Side::ZMax, 12, 12),
        ];
        let mut total_faces = 0;
        for (side, nodes, faces) in expected {
            let selected = mesh.select_nodes(&Region::Side(side)).unwrap();
            assert_eq!(selected.len(), nodes, "{side:?}");
            let selected_faces = mesh.select_boundary_faces(&Region::Side(side)).unwrap();
            assert_eq!(selected_faces.len(), faces, "{side:?}");
            total_faces += faces;
        }
        assert_eq!(total_faces, mesh.boundary_faces().len());
        assert_eq!(mesh.select_nodes(&Region::Side(Side::XMin)).unwrap(), (0..6).collect::<Vec<_>>());
        assert_eq!(mesh.select_nodes(&Region::Side(Side::XMax)).unwrap(), (18..24).collect::<Vec<_>>());
        let zmax: Vec<usize> = (0..12).map(|n| 2 * n + 1).collect();
        assert_eq!(mesh.select_nodes(&Region::Side(Side::ZMax)).unwrap(), zmax);
        // XMin faces lie in x = 0 and point towards −x.
        for f in mesh.select_boundary_faces(&Region::Side(Side::XMin)).unwrap() {
            let [a, b, c] = f.map(|i| mesh.vertices()[i]);
            assert!([a, b, c].iter().all(|p| p.x == 0.0));
            assert!((b - a).cross(&(c - a)).x < 0.0);
        }
    }

    #[test]
    fn relative_box_picks_first_x_layers() {
        let dims = [5, 2, 2];
        let mesh = box_mesh(dims, 0.1, BoxSplit::Conforming).unwrap();
        let region = Region::RelativeBox { min: v(0.0, 0.0, 0.0), max: v(0.5, 1.0, 1.0) };
        // x = 0.5 · 0.4 lands on layer 2 only up to roundoff; the tolerance keeps it.
        assert_eq!(mesh.select_nodes(&region).unwrap(), (0..12).collect::<Vec<_>>());
        let whole = Region::RelativeBox { min: v(0.0, 0.0, 0.0), max: v(1.0, 1.0, 1.0) };
        assert_eq!(mesh.select_nodes(&whole).unwrap().len(), 20);
        // On a box of length 1.0, relative 0.3 is 0.3 but layer 3 sits at 0.30000000000000004.
        let mesh = box_mesh([11, 2, 2], 0.1, BoxSplit::Conforming).unwrap();
        let region = Region::RelativeBox { min: v(0.0, 0.0, 0.0), max: v(0.3, 1.0, 1.0) };
        assert_eq!(mesh.select_nodes(&region).unwrap(), (0..16).collect::<Vec<_>>());
    }

    #[test]
    fn plane_picks_one_layer() {
        let dims = [15, 3, 2];
        let mesh = box_mesh(dims, 0.1, BoxSplit::Conforming).unwrap();
        let plane = Region::Plane { point: v(1.0, 0.0, 0.0), normal: v(2.0, 0.0, 0.0), tolerance: 0.0 };
        let want: Vec<usize> = (0..6).map(|n| at(dims, 10, 0, 0) + n).collect();
        assert_eq!(mesh.select_nodes(&plane).unwrap(), want);
        // A slab of half-width 0.15 reaches one layer either side.
        let slab = Region::Plane { point: v(1.0, 0.0, 0.0), normal: v(-1.0, 0.0, 0.0), tolerance: 0.15 };
        assert_eq!(mesh.select_nodes(&slab).unwrap(), (at(dims, 9, 0, 0)..at(dims, 12, 0, 0)).collect::<Vec<_>>());
        // A diagonal plane x + y = 0.2 through grid nodes (0.2, 0), (0.1, 0.1), (0, 0.2), each with 2 z values.
        let diagonal = Region::Plane { point: v(0.2, 0.0, 0.0), normal: v(1.0, 1.0, 0.0), tolerance: 0.0 };
        let want = vec![at(dims, 0, 2, 0), at(dims, 0, 2, 1), at(dims, 1, 1, 0), at(dims, 1, 1, 1)];
        let mut want = want;
        want.extend([at(dims, 2, 0, 0), at(dims, 2, 0, 1)]);
        assert_eq!(mesh.select_nodes(&diagonal).unwrap(), want);
    }

    #[test]
    fn sphere_around_a_corner_takes_axis_neighbours_only() {
        let dims = [4, 4, 4];
        let h = 0.25;
        let mesh = box_mesh(dims, h, BoxSplit::Conforming).unwrap();
        let sphere = Region::Sphere { center: Vector3::zeros(), radius: 1.01 * h };
        let want = vec![at(dims, 0, 0, 0), at(dims, 0, 0, 1), at(dims, 0, 1, 0), at(dims, 1, 0, 0)];
        assert_eq!(mesh.select_nodes(&sphere).unwrap(), want);
        // The face-diagonal neighbour at h√2 joins only once the radius reaches it.
        let wider = Region::Sphere { center: Vector3::zeros(), radius: h * 2f64.sqrt() };
        assert_eq!(mesh.select_nodes(&wider).unwrap().len(), 4 + 3);
    }

    #[test]
    fn half_spaces_split_at_a_layer() {
        let dims = [5, 3, 3];
        let mesh = box_mesh(dims, 0.25, BoxSplit::Conforming).unwrap();
        let below = Region::HalfSpace { point: v(0.5, 0.0, 0.0), normal: v(1.0, 0.0, 0.0) };
        let above = Region::HalfSpace { point: v(0.5, 7.0, -3.0), normal: v(-1e-200, 0.0, 0.0) };
        let below = mesh.select_nodes(&below).unwrap();
        let above = mesh.select_nodes(&above).unwrap();
        assert_eq!(below, (0..27).collect::<Vec<_>>());
        assert_eq!(above, (18..45).collect::<Vec<_>>());
        // Both include the layer x = 0.5 itself.
        let shared: Vec<usize> = below.iter().copied().filter(|n| above.contains(n)).collect();
        assert_eq!(shared, (18..27).collect::<Vec<_>>());
    }

    #[test]
    fn box_boundary_is_inclusive_despite_roundoff() {
        let dims = [6, 2, 2];
        let mesh = box_mesh(dims, 0.1, BoxSplit::Conforming).unwrap();
        // Layer 3 sits at 3 · 0.1 = 0.30000000000000004 > 0.3.
        assert!(mesh.vertices()[at(dims, 3, 0, 0)].x > 0.3);
        let region = Region::Box { min: v(-1.0, -1.0, -1.0), max: v(0.3, 1.0, 1.0) };
        assert_eq!(mesh.select_nodes(&region).unwrap(), (0..16).collect::<Vec<_>>());
        // A flat box selects a plane of nodes too.
        let flat = Region::Box { min: v(0.3, 0.0, 0.0), max: v(0.3, 0.1, 0.1) };
        assert_eq!(mesh.select_nodes(&flat).unwrap(), (12..16).collect::<Vec<_>>());
    }

    #[test]
    fn tets_of_half_a_box() {
        let dims = [5, 3, 3];
        let mesh = box_mesh(dims, 1.0, BoxSplit::Conforming).unwrap();
        assert_eq!(mesh.num_tets(), 80);
        // Cubes i = 0, 1 of 4: 2 · 2 · 2 cubes, five tets each, the first 40 tets.
        let half: Vec<usize> = (0..40).collect();
        let region = Region::Box { min: v(0.0, 0.0, 0.0), max: v(2.0, 2.0, 2.0) };
        assert_eq!(mesh.select_tets(&region).unwrap(), half);
        let below = Region::HalfSpace { point: v(2.0, 0.0, 0.0), normal: v(1.0, 0.0, 0.0) };
        assert_eq!(mesh.select_tets(&below).unwrap(), half);
        // Nodes of layers 0..=2: tets of cubes i = 2 also touch layer 3, so they drop out.
        let nodes = mesh.select_nodes(&region).unwrap();
        assert_eq!(nodes.len(), 27);
        assert_eq!(mesh.select_tets(&Region::Nodes(nodes)).unwrap(), half);
        assert_eq!(mesh.select_tets(&Region::All).unwrap().len(), 80);
        assert!(mesh.select_tets(&Region::Side(Side::XMin)).unwrap().is_empty());
    }

    #[test]
    fn node_lists_are_sorted_deduplicated_and_referenced_only() {
        let mut vertices = vec![Vector3::zeros(), Vector3::x(), Vector3::y(), Vector3::z()];
        vertices.insert(2, v(9.0, 9.0, 9.0)); // unreferenced vertex 2
        let (mesh, report) = TetMesh::new(vertices, vec![[0, 1, 3, 4]]).unwrap();
        assert_eq!(report.unreferenced, vec![2]);
        assert_eq!(mesh.select_nodes(&Region::Nodes(vec![4, 2, 0, 4])).unwrap(), vec![0, 4]);
        assert_eq!(mesh.select_nodes(&Region::All).unwrap(), vec![0, 1, 3, 4]);
        // The unreferenced vertex does not stretch the bounding box that sides refer to.
        assert_eq!(mesh.select_nodes(&Region::Side(Side::XMax)).unwrap(), vec![1]);
        assert_eq!(mesh.select_tets(&Region::Nodes(vec![0, 1, 3])).unwrap(), Vec::<usize>::new());
        assert_eq!(mesh.select_tets(&Region::Nodes(vec![4, 3, 1, 0])).unwrap(), vec![0]);
    }

    #[test]
    fn empty_selections_are_not_errors() {
        let mesh = box_mesh([3, 3, 3], 1.0, BoxSplit::Conforming).unwrap();
        let far = Region::Sphere { center: v(10.0, 10.0, 10.0), radius: 1.0 };
        assert_eq!(mesh.select_nodes(&far).unwrap(), Vec::<usize>::new());
        assert_eq!(mesh.select_boundary_faces(&far).unwrap(), Vec::<[usize; 3]>::new());
        assert_eq!(mesh.select_tets(&far).unwrap(), Vec::<usize>::new());
        assert!(mesh.select_nodes(&Region::Nodes(vec![])).unwrap().is_empty());
    }

    #[test]
    fn bad_regions_are_typed_errors() {
        let mesh = box_mesh([3, 3, 3], 1.0, BoxSplit::Conforming).unwrap();
        let reason = |region: Region| match mesh.select_nodes(&region) {
            Err(MeshError::InvalidRegion { reason }) => reason,
            other => panic!("{region:?} gave {other:?}"),
        };
        let r = reason(Region::Box { min: v(0.0, 2.0, 0.0), max: v(1.0, 1.0, 1.0) });
        assert!(r.contains("exceeds max") && r.contains("along y"), "{r}");
        let r = reason(Region::RelativeBox { min: v(0.0, 0.0, 0.7), max: v(1.0, 1.0, 0.6) });
        assert!(r.contains("along z"), "{r}");
        assert!(reason(Region::Sphere { center: Vector3::zeros(), radius: -0.1 }).contains("radius"));
        assert!(reason(Region::Plane { point: Vector3::zeros(), normal: Vector3::zeros(), tolerance: 0.1 })
            .contains("normal is zero"));
        assert!(reason(Region::Plane { point: Vector3::zeros(), normal: Vector3::x(), tolerance: -1.0 })
            .contains("tolerance"));
        assert!(reason(Region::HalfSpace { point: Vector3::zeros(), normal: Vector3::zeros() }).contains("zero"));
        let nan_point = Region::HalfSpace { point: v(f64::NAN, 0.0, 0.0), normal: Vector3::x() };
        assert!(reason(nan_point).contains("not finite"));
        let r = reason(Region::Nodes(vec![0, 5, 27, 3]));
        assert!(r.contains("node 27") && r.contains("entry 2") && r.contains("27 vertices"), "{r}");
        let err = mesh.select_tets(&Region::Nodes(vec![99])).unwrap_err();
        assert!(err.to_string().starts_with("invalid region: node 99"), "{err}");
        assert!(mesh.select_boundary_faces(&Region::Sphere { center: Vector3::zeros(), radius: f64::NAN }).is_err());
    }

    fn region_strategy() -> impl Strategy<Value = Region> {
        let unit = || 0.0..1.0f64;
        let corner = || (unit(), unit(), unit()).prop_map(|(x, y, z)| Vector3::new(x, y, z));
        prop_oneof![
            (corner(), corner()).prop_map(|(a, b)| Region::RelativeBox { min: a.inf(&b), max: a.sup(&b) }),
            (corner(), corner()).prop_map(|(a, b)| Region::Box {
                min: a.inf(&b).add_scalar(-0.2) * 4.0,
                max: a.sup(&b).add_scalar(-0.2) * 4.0
            }),
            (corner(), 0.0..0.8f64).prop_map(|(c, r)| Region::Sphere { center: c * 3.0, radius: r * 3.0 }),
            (corner(), corner()).prop_map(|(p, n)| Region::HalfSpace { point: p * 2.0, normal: n.add_scalar(-0.5) }),
            (0..6usize).prop_map(|s| {
                Region::Side([Side::XMin, Side::XMax, Side::YMin, Side::YMax, Side::ZMin, Side::ZMax][s])
            }),
        ]
    }

    proptest! {
        #[test]
        fn selected_faces_are_boundary_faces_on_selected_nodes(
            nx in 2..6usize, ny in 2..6usize, nz in 2..6usize, h in 0.05..1.0f64,
            legacy in any::<bool>(), region in region_strategy(),
        ) {
            let split = if legacy { BoxSplit::Legacy5 } else { BoxSplit::Conforming };
            let mesh = box_mesh([nx, ny, nz], h, split).unwrap();
            let region = match region {
                Region::Sphere { center, radius } => Region::Sphere { center: center * h, radius: radius * h },
                Region::HalfSpace { point, normal } if normal == Vector3::zeros() => {
                    Region::HalfSpace { point, normal: Vector3::x() }
                }
                other => other,
            };
            let nodes = mesh.select_nodes(&region).unwrap();
            prop_assert!(nodes.windows(2).all(|w| w[0] < w[1]));
            let boundary = mesh.boundary_faces();
            let faces = mesh.select_boundary_faces(&region).unwrap();
            for f in &faces {
                prop_assert!(boundary.contains(f), "{f:?} is not a boundary face");
                prop_assert!(f.iter().all(|v| nodes.binary_search(v).is_ok()), "{f:?} leaves the selection");
            }
            // And nothing is missed: exactly the boundary faces on selected nodes, in order.
            let expected: Vec<[usize; 3]> =
                boundary.into_iter().filter(|f| f.iter().all(|v| nodes.binary_search(v).is_ok())).collect();
            prop_assert_eq!(faces, expected);
            if let Region::Side(_) = region {
                prop_assert!(!nodes.is_empty());
            }
        }
    }
}
