use crate::{tetmesh::six_volume, TetMesh};
use nalgebra::Vector3;

/// The six edges of a tet as local vertex pairs. The midpoint of edge `e` gets the local
/// number `4 + e`, after the four corners `0..4`.
const LOCAL_EDGES: [[usize; 2]; 6] = [[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]];

/// The corner children: each corner with the midpoints of its three edges. Each is the
/// parent shrunk by 1/2 about that corner, so it keeps the parent's orientation.
const CORNER_CHILDREN: [[usize; 4]; 4] = [[0, 4, 5, 6], [4, 1, 7, 8], [5, 7, 2, 9], [6, 8, 9, 3]];

/// The three diagonals of the inner octahedron (midpoints of opposite edges, which share no
/// corner), each with the other four midpoints in their cyclic order around it: neighbours
/// in the cycle are midpoints of edges that share a corner, so they span an octahedron edge.
const DIAGONALS: [([usize; 2], [usize; 4]); 3] = [
    ([4, 9], [5, 6, 8, 7]), // m01–m23 around m02, m03, m13, m12
    ([5, 8], [4, 6, 9, 7]), // m02–m13 around m01, m03, m23, m12
    ([6, 7], [4, 5, 9, 8]), // m03–m12 around m01, m02, m23, m13
];

/// The result of [`TetMesh::refine_uniform`]: the refined mesh and where its pieces came from.
///
/// Vertex numbering: the parent's vertices keep their indices `0..n` (unreferenced ones
/// included), and the midpoint of the parent's edge [`edges`](Refinement::edges)`()[e]` is
/// vertex `n + e`. Tet numbering: the children of parent tet `t` are tets `8t..8t + 8`, first
/// the corner children at the parent's local vertices 0, 1, 2, 3 in that order, then the four
/// tets of the inner octahedron.
#[derive(Debug, Clone, PartialEq)]
pub struct Refinement {
    /// The refined mesh, positively oriented and, when the parent is, conforming.
    pub mesh: TetMesh,
    /// For each tet of [`mesh`](Refinement::mesh), the parent tet it was cut from.
    pub parent_of_tet: Vec<usize>,
    /// Number of new vertices, one at the midpoint of each edge of the parent mesh: the
    /// refined mesh has `n + edge_midpoints` vertices.
    pub edge_midpoints: usize,
    /// The parent's edges `[min, max]`, sorted; kept private so that look-ups by binary
    /// search stay valid whatever the caller does with the public fields.
    edges: Vec<[usize; 2]>,
    /// Number of vertices of the parent mesh.
    parent_vertices: usize,
}

/// A face given to [`Refinement::refine_faces`] that cannot be split: one of its sides is not
/// an edge of the refined mesh's parent (an index out of range, a repeated vertex, or
/// vertices that no tet joins).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("face {face} {vertices:?} has the side {edge:?}, which is not an edge of the mesh that was refined")]
pub struct UnknownEdge {
    /// Index of the face in the given list (0-based).
    pub face: usize,
    /// Its vertices, as given.
    pub vertices: [usize; 3],
    /// The side that is not an edge of the mesh, in the face's order.
    pub edge: [usize; 2],
}

impl Refinement {
    /// The parent mesh's edges as `[min, max]` vertex pairs, sorted; the midpoint of edge `e`
    /// is vertex `n + e` of the refined mesh, with `n` the parent's number of vertices.
    ///
    /// A nodal field is carried to the refined mesh by keeping its values at `0..n` and
    /// averaging the two ends of each edge for the midpoints.
    pub fn edges(&self) -> &[[usize; 2]] {
        &self.edges
    }

    /// The refined mesh's vertex at the midpoint of the parent's edge `a`–`b` (either order),
    /// or `None` if `a`–`b` is not an edge of the parent.
    pub fn midpoint(&self, a: usize, b: usize) -> Option<usize> {
        let key = if a < b { [a, b] } else { [b, a] };
        self.edges.binary_search(&key).ok().map(|e| self.parent_vertices + e)
    }

    /// Splits each triangle of the parent mesh into its four children in the refined mesh,
    /// carrying its marker over (boundary markers, say, to keep boundary conditions).
    ///
    /// Triangle `i`, `[a, b, c]`, gives entries `4i..4i + 4`: `[a, ab, ca]`, `[ab, b, bc]`,
    /// `[ca, bc, c]` and the middle `[ab, bc, ca]`, with `ab` the midpoint of `a`–`b` and so
    /// on. Every child has the orientation of its parent, so outward boundary faces give
    /// outward boundary faces, and the children of a face of the parent mesh are exactly its
    /// faces in the refined mesh. A marker-less list can pass `()` as markers.
    ///
    /// # Errors
    /// [`UnknownEdge`] for the first triangle with a side that is not an edge of the parent.
    ///
    /// # Example
    /// ```
    /// use tetfem_mesh::{box_mesh, BoxSplit};
    /// let mesh = box_mesh([2, 2, 2], 1.0, BoxSplit::Conforming).unwrap();
    /// let refinement = mesh.refine_uniform();
    /// // Marker 1 on the bottom (z = 0) faces, 0 elsewhere.
    /// let bottom = |f: &[usize; 3]| f.iter().all(|&v| mesh.vertices()[v].z == 0.0);
    /// let faces: Vec<_> = mesh.boundary_faces().into_iter().map(|f| (f, bottom(&f) as i64)).collect();
    /// let refined = refinement.refine_faces(&faces).unwrap();
    /// assert_eq!(refined.len(), 4 * faces.len());
    /// assert_eq!(refined.len(), refinement.mesh.boundary_faces().len());
    /// let on_bottom = refined.iter().filter(|(_, m)| *m == 1).count();
    /// assert_eq!(on_bottom, 8); // 2 triangles of the bottom square, 4 children each
    /// ```
    pub fn refine_faces<M: Clone>(&self, faces: &[([usize; 3], M)]) -> Result<Vec<([usize; 3], M)>, UnknownEdge> {
        let mut refined = Vec::with_capacity(4 * faces.len());
        for (face, (vertices, marker)) in faces.iter().enumerate() {
            let [a, b, c] = *vertices;
            let mid = |p, q| self.midpoint(p, q).ok_or(UnknownEdge { face, vertices: *vertices, edge: [p, q] });
            let (ab, bc, ca) = (mid(a, b)?, mid(b, c)?, mid(c, a)?);
            for child in [[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]] {
                refined.push((child, marker.clone()));
            }
        }
        Ok(refined)
    }
}

impl TetMesh {
    /// Refines every tet into eight (red refinement, as in Bey's algorithm), halving every edge.
    ///
    /// Each tet is cut into its four corner tets, copies of it at half the size, and an inner
    /// octahedron, which is split into four tets around its shortest diagonal: that choice
    /// keeps the dihedral angles of repeated refinements bounded away from 0° and 180° (on a
    /// box they settle at 35.26° and 125.26° from the first refinement on). All eight children
    /// have 1/8 of the parent's volume. A face shared by two tets is split the same
    /// way from both sides (its children depend only on its own midpoints), so a conforming
    /// mesh stays conforming and boundary faces split into four each (see
    /// [`Refinement::refine_faces`]). Numbering is deterministic; see [`Refinement`].
    ///
    /// # Example
    /// ```
    /// use tetfem_mesh::{box_mesh, BoxSplit};
    /// let mesh = box_mesh([2, 2, 2], 1.0, BoxSplit::Conforming).unwrap();
    /// let refinement = mesh.refine_uniform();
    /// // The edges of a cube's 5 tets: the cube's 12 edges and a diagonal on each of its 6 faces.
    /// assert_eq!(refinement.edge_midpoints, 18);
    /// assert_eq!(refinement.mesh.num_vertices(), 8 + 18);
    /// assert_eq!(refinement.mesh.num_tets(), 8 * 5);
    /// assert!((refinement.mesh.total_volume() - 1.0).abs() < 1e-14);
    /// ```
    pub fn refine_uniform(&self) -> Refinement {
        let n = self.num_vertices();
        let parents = self.tets();
        // Sorting (edge, slot) pairs numbers the edges by (min, max) and tells every tet its
        // midpoints in one pass, without a hash map or a look-up that could miss.
        let mut slots: Vec<([usize; 2], usize)> = Vec::with_capacity(6 * parents.len());
        for (t, tet) in parents.iter().enumerate() {
            for (e, &[i, j]) in LOCAL_EDGES.iter().enumerate() {
                let (a, b) = (tet[i], tet[j]);
                slots.push((if a < b { [a, b] } else { [b, a] }, 6 * t + e));
            }
        }
        slots.sort_unstable();
        let mut edges: Vec<[usize; 2]> = Vec::new();
        let mut midpoint_of_slot = vec![0; slots.len()];
        for &(edge, slot) in &slots {
            if edges.last() != Some(&edge) {
                edges.push(edge);
            }
            midpoint_of_slot[slot] = n + edges.len() - 1;
        }
        drop(slots);

        let old = self.vertices();
        let mut vertices = Vec::with_capacity(n + edges.len());
        vertices.extend_from_slice(old);
        // Halving before adding cannot overflow, whatever the coordinates' size.
        vertices.extend(edges.iter().map(|&[a, b]| old[a] * 0.5 + old[b] * 0.5));

        let octahedra = DIAGONALS.map(octahedron_children);
        let mut tets = Vec::with_capacity(8 * parents.len());
        for (t, tet) in parents.iter().enumerate() {
            let mut local = [0; 10];
            local[..4].copy_from_slice(tet);
            local[4..].copy_from_slice(&midpoint_of_slot[6 * t..6 * t + 6]);
            let diagonal_length = |[p, q]: [usize; 2]| (vertices[local[p]] - vertices[local[q]]).norm_squared();
            // Exact ties (a regular or right-corner tet) go to the first diagonal, deterministically.
            let mut shortest = 0;
            for d in 1..3 {
                if diagonal_length(DIAGONALS[d].0) < diagonal_length(DIAGONALS[shortest].0) {
                    shortest = d;
                }
            }
            for child in CORNER_CHILDREN.iter().chain(&octahedra[shortest]) {
                tets.push(child.map(|c| local[c]));
            }
        }
        let parent_of_tet = (0..tets.len()).map(|c| c / 8).collect();
        Refinement {
            mesh: TetMesh::from_parts_unchecked(vertices, tets),
            parent_of_tet,
            edge_midpoints: edges.len(),
            edges,
            parent_vertices: n,
        }
    }
}

/// The four tets of the inner octahedron around one diagonal, in local numbers, positively
/// oriented.
///
/// Orientation is settled once on a reference tet (last two vertices swapped where needed):
/// every parent is its affine image with a positive determinant, which keeps every child's
/// orientation. The reference coordinates are 0, 1/2 and 1, so the signs are exact.
fn octahedron_children(([p, q], ring): ([usize; 2], [usize; 4])) -> [[usize; 4]; 4] {
    let corners = [Vector3::zeros(), Vector3::x(), Vector3::y(), Vector3::z()];
    let point = |l: usize| if l < 4 { corners[l] } else { LOCAL_EDGES[l - 4].map(|c| corners[c] * 0.5).iter().sum() };
    std::array::from_fn(|k| {
        let mut child = [p, q, ring[k], ring[(k + 1) % 4]];
        let [a, b, c, d] = child.map(point);
        if six_volume(&a, &b, &c, &d) < 0.0 {
            child.swap(2, 3);
        }
        child
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{box_mesh, BoxSplit, MeshReport};
    use std::collections::BTreeSet;

    fn single(vertices: [[f64; 3]; 4]) -> TetMesh {
        TetMesh::new(vertices.iter().map(|p| Vector3::from(*p)).collect(), vec![[0, 1, 2, 3]]).unwrap().0
    }

    /// A face as its rotation starting at its smallest vertex: equal for the same oriented
    /// triangle, different for the reversed one.
    fn canonical([a, b, c]: [usize; 3]) -> [usize; 3] {
        if a < b && a < c {
            [a, b, c]
        } else if b < c {
            [b, c, a]
        } else {
            [c, a, b]
        }
    }

    #[test]
    fn reference_templates_are_positive_and_fill_the_tet() {
        let reference = single([[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]);
        for (d, children) in DIAGONALS.map(octahedron_children).iter().enumerate() {
            let all: Vec<_> = CORNER_CHILDREN.iter().chain(children).collect();
            // Every child uses its diagonal and two ring neighbours, both ends of the diagonal.
            for child in &children[..] {
                assert_eq!(&child[..2], &DIAGONALS[d].0[..]);
            }
            let corners = reference.vertices();
            let mut local = corners.to_vec();
            local.extend(LOCAL_EDGES.iter().map(|&[i, j]| (corners[i] + corners[j]) / 2.0));
            let volumes: Vec<f64> =
                all.iter().map(|t| six_volume(&local[t[0]], &local[t[1]], &local[t[2]], &local[t[3]])).collect();
            for v in &volumes {
                // 6 V of the reference tet is 1, of each child 1/8, exactly.
                assert_eq!(*v, 0.125, "diagonal {d}: {volumes:?}");
            }
        }
    }

    /// `box_mesh([4, 4, 4], 1.0)` with its 8 interior vertices moved by up to ±0.2 along each
    /// axis (a fixed hash, so the test is reproducible).
    fn perturbed_box() -> TetMesh {
        let mesh = box_mesh([4, 4, 4], 1.0, BoxSplit::Conforming).unwrap();
        let jitter = |v: usize, axis: usize| {
            let h = (v * 3 + axis).wrapping_mul(2_654_435_761) % 1000;
            (h as f64 / 999.0 - 0.5) * 0.4
        };
        let vertices = mesh
            .vertices()
            .iter()
            .enumerate()
            .map(|(v, p)| {
                let interior = p.iter().all(|&c| c > 0.0 && c < 3.0);
                if interior {
                    p + Vector3::new(jitter(v, 0), jitter(v, 1), jitter(v, 2))
                } else {
                    *p
                }
            })
            .collect();
        let (mesh, report) = TetMesh::new(vertices, mesh.tets().to_vec()).unwrap();
        assert_eq!(report.reoriented, 0);
        mesh
    }

    /// Barycentric coordinates of `p` in tet `t`.
    fn barycentric(mesh: &TetMesh, t: usize, p: &Vector3<f64>) -> [f64; 4] {
        let corners = mesh.tets()[t].map(|v| mesh.vertices()[v]);
        let whole = six_volume(&corners[0], &corners[1], &corners[2], &corners[3]);
        std::array::from_fn(|i| {
            let mut c = corners;
            c[i] = *p;
            six_volume(&c[0], &c[1], &c[2], &c[3]) / whole
        })
    }

    /// Euler characteristic `V − E + F − T`; 1 for a mesh of a ball.
    fn euler_characteristic(mesh: &TetMesh) -> i64 {
        let usage = mesh.face_usage();
        let faces = usage.boundary.len() + usage.interior;
        let edges = mesh.refine_uniform().edge_midpoints;
        mesh.num_vertices() as i64 - edges as i64 + faces as i64 - mesh.num_tets() as i64
    }

    #[test]
    fn every_child_has_an_eighth_of_the_volume() {
        let tets = [
            // Regular, edge 2√2, volume 8/3.
            [[1.0, 1.0, 1.0], [1.0, -1.0, -1.0], [-1.0, 1.0, -1.0], [-1.0, -1.0, 1.0]],
            // The box's corner tet, volume 1/6.
            [[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            // A skewed one away from the origin, with all three octahedron diagonals different.
            [[10.0, -3.0, 2.0], [14.0, -2.5, 2.2], [11.0, 0.5, 1.7], [12.5, -1.0, 3.9]],
        ];
        for corners in tets {
            let parent = single(corners);
            let volume = parent.tet_volume(0);
            let refinement = parent.refine_uniform();
            let children = &refinement.mesh;
            assert_eq!(children.num_tets(), 8);
            assert_eq!(children.num_vertices(), 10);
            assert!((children.total_volume() - volume).abs() <= 1e-14 * volume, "{corners:?}");
            for c in 0..8 {
                let v = children.tet_volume(c);
                assert!((v - volume / 8.0).abs() <= 1e-14 * volume, "{corners:?} child {c}: {v} vs {volume}");
            }
        }
        let regular = single(tets[0]);
        assert!((regular.tet_volume(0) - 8.0 / 3.0).abs() < 1e-15);
        // The regular tet's corner children are regular tets of half the edge.
        let refined = regular.refine_uniform().mesh;
        for c in 0..4 {
            for angle in refined.dihedral_angles(c) {
                assert!((angle - (1.0f64 / 3.0).acos()).abs() < 1e-12, "child {c}");
            }
        }
    }

    #[test]
    fn the_inner_octahedron_is_split_along_its_shortest_diagonal() {
        let corners = [[10.0, -3.0, 2.0], [14.0, -2.5, 2.2], [11.0, 0.5, 1.7], [12.5, -1.0, 3.9]];
        let mut templates_used = BTreeSet::new();
        // Relabelling the corners moves the shortest diagonal between the three templates.
        for order in [[0, 1, 2, 3], [1, 2, 0, 3], [2, 0, 1, 3], [0, 3, 1, 2]] {
            let vertices = order.iter().map(|&c| Vector3::from(corners[c])).collect();
            let refinement = TetMesh::new(vertices, vec![[0, 1, 2, 3]]).unwrap().0.refine_uniform();
            // Corner child k holds the parent's local vertex k at position k.
            let [a, b, c, d] = [0, 1, 2, 3].map(|k| refinement.mesh.tets()[k][k]);
            let p = refinement.mesh.vertices();
            let mid = |u, v| refinement.midpoint(u, v).unwrap();
            let diagonals = [[mid(a, b), mid(c, d)], [mid(a, c), mid(b, d)], [mid(a, d), mid(b, c)]];
            let mut lengths = diagonals.map(|[u, v]| (p[u] - p[v]).norm());
            let shortest = (0..3).min_by(|&i, &j| lengths[i].total_cmp(&lengths[j])).unwrap();
            templates_used.insert(shortest);
            for child in &refinement.mesh.tets()[4..] {
                assert!(diagonals[shortest].iter().all(|v| child.contains(v)), "{order:?}: {child:?}");
            }
            // No near tie: the diagonals are 1.89, 2.61 and 3.04 long, in some order.
            lengths.sort_unstable_by(f64::total_cmp);
            assert!((lengths[0] - 1.887).abs() < 1e-3 && (lengths[1] - 2.608).abs() < 1e-3, "{lengths:?}");
        }
        assert_eq!(templates_used.len(), 3);
    }

    #[test]
    fn numbering_keeps_old_vertices_and_puts_midpoints_after_them() {
        let mesh = box_mesh([3, 3, 3], 0.5, BoxSplit::Conforming).unwrap();
        let refinement = mesh.refine_uniform();
        let n = mesh.num_vertices();
        let p = refinement.mesh.vertices();
        assert_eq!(&p[..n], mesh.vertices());
        // 54 axis edges (3 directions × 2 × 3 × 3) and one diagonal on each of the 36 squares.
        assert_eq!(refinement.edge_midpoints, 90);
        assert_eq!(refinement.edges().len(), 90);
        assert_eq!(refinement.mesh.num_vertices(), n + 90);
        assert!(refinement.edges().windows(2).all(|w| w[0] < w[1]));
        for (e, &[a, b]) in refinement.edges().iter().enumerate() {
            assert!(a < b);
            assert_eq!(p[n + e], (p[a] + p[b]) / 2.0);
            assert_eq!(refinement.midpoint(a, b), Some(n + e));
            assert_eq!(refinement.midpoint(b, a), Some(n + e));
        }
        // Vertices 0 and 26 are opposite corners of the box; no tet joins them.
        assert_eq!(refinement.midpoint(0, 26), None);
        assert_eq!(refinement.midpoint(0, 0), None);
        // Refining is deterministic.
        assert_eq!(mesh.refine_uniform(), refinement);
    }

    #[test]
    fn unreferenced_vertices_keep_their_index() {
        let mut vertices =
            vec![Vector3::zeros(), Vector3::x(), Vector3::new(9.0, 9.0, 9.0), Vector3::y(), Vector3::z()];
        vertices.push(Vector3::new(-1.0, 0.0, 0.0));
        let (mesh, report) = TetMesh::new(vertices, vec![[0, 1, 3, 4], [0, 5, 4, 3]]).unwrap();
        assert_eq!(report.unreferenced, vec![2]);
        let refinement = mesh.refine_uniform();
        assert_eq!(refinement.mesh.vertices()[2], Vector3::new(9.0, 9.0, 9.0));
        // 6 + 6 edges, sharing 3–4, 0–3 and 0–4.
        assert_eq!(refinement.edge_midpoints, 9);
        assert_eq!(refinement.midpoint(0, 1), Some(6));
        let (_, report) = TetMesh::new(refinement.mesh.vertices().to_vec(), refinement.mesh.tets().to_vec()).unwrap();
        assert_eq!(report.unreferenced, vec![2]);
    }

    #[test]
    fn refined_box_is_conforming() {
        let mesh = box_mesh([3, 3, 3], 1.0, BoxSplit::Conforming).unwrap();
        let old = mesh.face_usage();
        let refined = mesh.refine_uniform().mesh;
        let usage = refined.face_usage();
        assert_eq!(refined.num_tets(), 8 * 40);
        assert_eq!(usage.nonmanifold, 0);
        assert_eq!(usage.inconsistent, 0);
        // 2 × 2 × 6 outer squares, two triangles each, each split into four.
        assert_eq!(old.boundary.len(), 48);
        assert_eq!(usage.boundary.len(), 4 * 48);
        assert_eq!(4 * refined.num_tets(), usage.boundary.len() + 2 * usage.interior);
        assert!((refined.total_volume() - 8.0).abs() < 1e-13);
        // Both are meshes of a ball, with no holes or cavities.
        assert_eq!(euler_characteristic(&mesh), 1);
        assert_eq!(euler_characteristic(&refined), 1);
    }

    #[test]
    fn children_lie_inside_their_parent() {
        for mesh in [box_mesh([3, 2, 2], 1.0, BoxSplit::Conforming).unwrap(), perturbed_box()] {
            let refinement = mesh.refine_uniform();
            assert_eq!(refinement.parent_of_tet.len(), 8 * mesh.num_tets());
            let mut children = vec![0; mesh.num_tets()];
            for (c, &parent) in refinement.parent_of_tet.iter().enumerate() {
                children[parent] += 1;
                let child = refinement.mesh.tets()[c].map(|v| refinement.mesh.vertices()[v]);
                let centroid = child.iter().sum::<Vector3<f64>>() / 4.0;
                let weights = barycentric(&mesh, parent, &centroid);
                // In barycentric terms a corner child's centroid is (5/8, 1/8, 1/8, 1/8) and an
                // inner child's (3/8, 1/8, 1/4, 1/4), in some order: never closer than 1/8 to a face.
                for w in weights {
                    assert!(
                        w > 0.125 - 1e-12 && (8.0 * w - (8.0 * w).round()).abs() < 1e-12,
                        "{c} in {parent}: {weights:?}"
                    );
                }
                assert!((weights.iter().sum::<f64>() - 1.0).abs() < 1e-12);
            }
            assert!(children.iter().all(|&k| k == 8));
        }
    }

    #[test]
    fn refining_twice_keeps_quality_bounded() {
        // The box's tets are right-corner tets (54.74° minimum) and regular ones; their
        // children from the first refinement on have 35.26° = arctan(1/√2) at the worst, and
        // further refinements give the same few shapes again.
        let box_min = (0.5f64).sqrt().atan().to_degrees();
        let mesh = box_mesh([3, 3, 3], 1.0, BoxSplit::Conforming).unwrap();
        let once = mesh.refine_uniform().mesh;
        let twice = once.refine_uniform().mesh;
        for m in [&once, &twice] {
            let q = m.quality();
            assert!((q.min_dihedral_deg - box_min).abs() < 1e-9, "{q:?}");
            // Opposite it, 90° + 35.26° = 125.26°.
            assert!((q.max_dihedral_deg - (90.0 + box_min)).abs() < 1e-9, "{q:?}");
        }
        // On the perturbed box the smallest angle drops at the first refinement and then stays
        // put after two and three (the shortest diagonal brings back the shapes of the first
        // refinement). The angles are this mesh's own, recorded from a run; the tolerance
        // only covers roundoff.
        let mesh = perturbed_box();
        assert!((mesh.quality().min_dihedral_deg - 27.166).abs() < 1e-3);
        let once = mesh.refine_uniform().mesh.quality().min_dihedral_deg;
        let twice = mesh.refine_uniform().mesh.refine_uniform().mesh.quality().min_dihedral_deg;
        assert!((once - 17.686).abs() < 1e-3, "{once}");
        assert!(twice > 17.686 && (twice - once).abs() < 1e-9, "{twice} vs {once}");
    }

    #[test]
    fn refined_faces_are_the_refined_boundary_with_markers_and_orientation() {
        for mesh in [box_mesh([3, 3, 3], 1.0, BoxSplit::Conforming).unwrap(), perturbed_box()] {
            let (lo, hi) = mesh.bounding_box();
            // Markers 1..=6 for the sides x = min, x = max, y = min, …, found from the
            // vertices of each face in the mesh it belongs to.
            let side = |m: &TetMesh, f: &[usize; 3]| -> i64 {
                let p = f.map(|v| m.vertices()[v]);
                for axis in 0..3 {
                    for (k, bound) in [lo[axis], hi[axis]].into_iter().enumerate() {
                        if p.iter().all(|q| q[axis] == bound) {
                            return (2 * axis + k + 1) as i64;
                        }
                    }
                }
                0
            };
            let faces: Vec<_> = mesh.boundary_faces().into_iter().map(|f| (f, side(&mesh, &f))).collect();
            assert!(faces.iter().all(|(_, m)| *m > 0));
            let refinement = mesh.refine_uniform();
            let refined = refinement.refine_faces(&faces).unwrap();
            assert_eq!(refined.len(), 4 * faces.len());
            for (i, (child, marker)) in refined.iter().enumerate() {
                assert_eq!(*marker, faces[i / 4].1);
                assert_eq!(*marker, side(&refinement.mesh, child), "child {i} {child:?}");
            }
            // Same oriented triangles: outward, exactly the refined mesh's boundary.
            let ours: BTreeSet<_> = refined.iter().map(|(f, _)| canonical(*f)).collect();
            let theirs: BTreeSet<_> = refinement.mesh.boundary_faces().into_iter().map(canonical).collect();
            assert_eq!(ours.len(), refined.len());
            assert_eq!(ours, theirs);
            // Without markers too.
            let bare: Vec<_> = faces.iter().map(|(f, _)| (*f, ())).collect();
            let bare = refinement.refine_faces(&bare).unwrap();
            assert!(bare.iter().zip(&refined).all(|(a, b)| a.0 == b.0));
        }
    }

    #[test]
    fn faces_off_the_mesh_are_errors() {
        let mesh = box_mesh([3, 3, 3], 1.0, BoxSplit::Conforming).unwrap();
        let refinement = mesh.refine_uniform();
        let good = mesh.boundary_faces()[0];
        let cases = [
            ([good[0], good[1], 26], [good[1], 26]),
            ([good[0], good[0], good[1]], [good[0], good[0]]),
            ([good[0], good[1], 1000], [good[1], 1000]),
        ];
        for (face, edge) in cases {
            let err = refinement.refine_faces(&[(good, 7i64), (face, 3)]).unwrap_err();
            assert_eq!(err, UnknownEdge { face: 1, vertices: face, edge }, "{face:?}");
            assert!(err.to_string().contains("face 1"), "{err}");
        }
        assert_eq!(refinement.refine_faces::<i64>(&[]), Ok(vec![]));
    }

    #[test]
    fn refined_perturbed_mesh_validates_as_is() {
        let mesh = perturbed_box();
        let refined = mesh.refine_uniform().mesh;
        let (validated, report) = TetMesh::new(refined.vertices().to_vec(), refined.tets().to_vec()).unwrap();
        assert_eq!(report, MeshReport::default());
        assert_eq!(validated, refined);
        assert!((refined.total_volume() - 27.0).abs() < 1e-12);
        let usage = refined.face_usage();
        assert_eq!((usage.nonmanifold, usage.inconsistent), (0, 0));
        assert_eq!(usage.boundary.len(), 4 * mesh.boundary_faces().len());
    }
}
