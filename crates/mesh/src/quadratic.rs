//! Second-order (10-node) tetrahedra on a linear mesh: one extra node at the midpoint of
//! every edge.

use crate::TetMesh;
use nalgebra::Vector3;

/// A triangle that is not a face of any tet of the mesh, so it has no 6-node face: its
/// edge nodes may not exist, and those that do share no element with the opposite corner.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("triangle {face:?} (number {index} in the list, 0-based) is not a face of the mesh's tets, so 10-node tets cannot load it")]
pub struct NotATetFace {
    /// Its position in the list given.
    pub index: usize,
    /// Its corners.
    pub face: [usize; 3],
}

/// The local edges of a tet, in the node order of the 10-node element: node `4 + k` lies
/// on the edge between corners `TET_EDGES[k]` (VTK's quadratic tetra, cell type 24, and
/// Gmsh's 10-node tet up to its last two nodes).
pub const TET_EDGES: [[usize; 2]; 6] = [[0, 1], [1, 2], [0, 2], [0, 3], [1, 3], [2, 3]];

/// The nodes of 10-node tets on a [`TetMesh`]: the mesh's vertices (same indices), then
/// one node per edge, numbered in the order of the sorted edge list.
///
/// The edges stay straight, so the geometry is the linear mesh's; only the displacement
/// field is quadratic.
///
/// # Example
/// ```
/// use tetfem_mesh::{box_mesh, BoxSplit, QuadraticNodes};
/// let mesh = box_mesh([2, 2, 2], 1.0, BoxSplit::Conforming).unwrap();
/// let q = QuadraticNodes::new(&mesh);
/// // A cube split into five tets has 12 + 6 = 18 edges (its faces' diagonals included).
/// assert_eq!(q.num_nodes(), 8 + 18);
/// let mid = q.midpoint(0, 1).unwrap();
/// assert_eq!(q.positions(&mesh)[mid], (mesh.vertices()[0] + mesh.vertices()[1]) / 2.0);
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct QuadraticNodes {
    num_vertices: usize,
    /// Sorted, unique edges `[a, b]` with `a < b`; edge `k` is node `num_vertices + k`.
    edges: Vec<[usize; 2]>,
    elements: Vec<[usize; 10]>,
}

impl QuadraticNodes {
    /// The edge nodes and 10-node elements of `mesh` (element `t` on tet `t`).
    pub fn new(mesh: &TetMesh) -> Self {
        let mut edges: Vec<[usize; 2]> =
            mesh.tets().iter().flat_map(|t| TET_EDGES.map(|[i, j]| [t[i].min(t[j]), t[i].max(t[j])])).collect();
        edges.sort_unstable();
        edges.dedup();
        let nv = mesh.num_vertices();
        let find = |a: usize, b: usize| nv + edges.binary_search(&[a.min(b), a.max(b)]).expect("edge of a tet");
        let elements = mesh
            .tets()
            .iter()
            .map(|t| {
                let mut e = [0usize; 10];
                e[..4].copy_from_slice(t);
                for (k, [i, j]) in TET_EDGES.iter().enumerate() {
                    e[4 + k] = find(t[*i], t[*j]);
                }
                e
            })
            .collect();
        QuadraticNodes { num_vertices: nv, edges, elements }
    }

    /// Vertices plus edge nodes.
    pub fn num_nodes(&self) -> usize {
        self.num_vertices + self.edges.len()
    }

    /// Vertices of the underlying mesh (nodes `0..num_vertices`).
    pub fn num_vertices(&self) -> usize {
        self.num_vertices
    }

    /// The edges, `[a, b]` with `a < b`; edge `k` carries node `num_vertices() + k`.
    pub fn edges(&self) -> &[[usize; 2]] {
        &self.edges
    }

    /// The 10-node elements: corners as in the mesh's tet, then the nodes of [`TET_EDGES`].
    pub fn elements(&self) -> &[[usize; 10]] {
        &self.elements
    }

    /// The node on the edge between vertices `a` and `b`, if the mesh has that edge.
    pub fn midpoint(&self, a: usize, b: usize) -> Option<usize> {
        self.edges.binary_search(&[a.min(b), a.max(b)]).ok().map(|k| self.num_vertices + k)
    }

    /// Rest positions of all nodes.
    pub fn positions(&self, mesh: &TetMesh) -> Vec<Vector3<f64>> {
        let v = mesh.vertices();
        v.iter().copied().chain(self.edges.iter().map(|[a, b]| (v[*a] + v[*b]) / 2.0)).collect()
    }

    /// The six nodes of a boundary triangle `[a, b, c]`: its corners, then the nodes on
    /// `ab`, `bc` and `ca`; `None` if an edge is not in the mesh.
    pub fn face_nodes(&self, face: [usize; 3]) -> Option<[usize; 6]> {
        let [a, b, c] = face;
        Some([a, b, c, self.midpoint(a, b)?, self.midpoint(b, c)?, self.midpoint(c, a)?])
    }

    /// The 6-node faces ([`face_nodes`](Self::face_nodes)) of triangles of `mesh`, in order.
    ///
    /// # Errors
    /// [`NotATetFace`] for the first triangle that is not a face of one of the mesh's tets
    /// (a TetGen `.face` entry no tet has, say), whatever its edges.
    pub fn six_node_faces(&self, mesh: &TetMesh, faces: &[[usize; 3]]) -> Result<Vec<[usize; 6]>, NotATetFace> {
        let sorted = |f: [usize; 3]| {
            let mut k = f;
            k.sort_unstable();
            k
        };
        let mut tet_faces: Vec<[usize; 3]> = mesh
            .tets()
            .iter()
            .flat_map(|t| [[t[0], t[1], t[2]], [t[0], t[1], t[3]], [t[0], t[2], t[3]], [t[1], t[2], t[3]]])
            .map(sorted)
            .collect();
        tet_faces.sort_unstable();
        faces
            .iter()
            .enumerate()
            .map(|(index, &face)| {
                let six = tet_faces.binary_search(&sorted(face)).ok().and_then(|_| self.face_nodes(face));
                six.ok_or(NotATetFace { index, face })
            })
            .collect()
    }

    /// A vertex selection extended to the edge nodes whose two ends are both selected
    /// (sorted): a fixed face of vertices holds its edge nodes too.
    pub fn extend_selection(&self, vertices: &[usize]) -> Vec<usize> {
        let mut selected = vec![false; self.num_vertices];
        for &v in vertices {
            if v < self.num_vertices {
                selected[v] = true;
            }
        }
        let mut out: Vec<usize> = (0..self.num_vertices).filter(|&v| selected[v]).collect();
        out.extend(
            self.edges
                .iter()
                .enumerate()
                .filter(|(_, [a, b])| selected[*a] && selected[*b])
                .map(|(k, _)| self.num_vertices + k),
        );
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{box_mesh, BoxSplit};

    /// Euler's formula for a tet mesh of a ball: V − E + F − T = 1; every tet edge appears
    /// once, and every element's edge nodes sit at the midpoints of its corners.
    #[test]
    fn edges_are_unique_and_at_midpoints() {
        let mesh = box_mesh([4, 3, 3], 0.5, BoxSplit::Conforming).unwrap();
        let q = QuadraticNodes::new(&mesh);
        let usage = mesh.face_usage();
        let faces = usage.interior + usage.boundary.len();
        let (v, e, t) = (mesh.num_vertices() as i64, q.edges().len() as i64, mesh.num_tets() as i64);
        assert_eq!(v - e + faces as i64 - t, 1);
        let p = q.positions(&mesh);
        for el in q.elements() {
            for (k, [i, j]) in TET_EDGES.iter().enumerate() {
                assert!((p[el[4 + k]] - (p[el[*i]] + p[el[*j]]) / 2.0).norm() < 1e-15);
            }
        }
        // Extending the x = 0 face: its vertices and the nodes of its edges, nothing else.
        let face: Vec<usize> = (0..mesh.num_vertices()).filter(|&v| mesh.vertices()[v].x == 0.0).collect();
        let ext = q.extend_selection(&face);
        assert!(ext.iter().all(|&n| p[n].x == 0.0));
        assert_eq!(ext.len(), p.iter().filter(|x| x.x == 0.0).count());
        let f = mesh.boundary_faces()[0];
        let six = q.face_nodes(f).unwrap();
        assert_eq!(six[3], q.midpoint(f[0], f[1]).unwrap());
        assert!(q.midpoint(0, mesh.num_vertices() - 1).is_none());
    }

    /// Boundary faces get their corners then the midpoints of ab, bc, ca; a triangle whose
    /// three edges are all mesh edges but which bounds no tet is refused by its index.
    #[test]
    fn six_node_faces_of_tet_faces_only() {
        let mesh = box_mesh([3, 2, 2], 1.0, BoxSplit::Conforming).unwrap();
        let q = QuadraticNodes::new(&mesh);
        let faces = mesh.boundary_faces();
        let six = q.six_node_faces(&mesh, &faces).unwrap();
        let p = q.positions(&mesh);
        for (f, s) in faces.iter().zip(&six) {
            assert_eq!(s[..3], f[..]);
            for (k, (a, b)) in [(0, 1), (1, 2), (2, 0)].into_iter().enumerate() {
                assert_eq!(p[s[3 + k]], (p[f[a]] + p[f[b]]) / 2.0);
            }
        }
        // Three tets around the edge 0–1: the triangle of their far corners has all three
        // edges in the mesh but bounds no tet.
        let v = |x: f64, y: f64, z: f64| Vector3::new(x, y, z);
        let vertices =
            vec![v(0.0, 0.0, 0.0), v(0.0, 0.0, 1.0), v(1.0, 0.0, 0.5), v(-0.5, 0.9, 0.5), v(-0.5, -0.9, 0.5)];
        let (fan, _) = TetMesh::new(vertices, vec![[0, 1, 2, 3], [0, 1, 3, 4], [0, 1, 4, 2]]).unwrap();
        let qf = QuadraticNodes::new(&fan);
        let ghost = [2, 3, 4];
        assert!(qf.face_nodes(ghost).is_some(), "its edges exist");
        let err = qf.six_node_faces(&fan, &[[0, 1, 2], ghost]).unwrap_err();
        assert_eq!(err, NotATetFace { index: 1, face: ghost });
        assert!(err.to_string().contains("[2, 3, 4]"), "{err}");
        // A triangle with a missing edge is refused the same way.
        let far = [0, 1, mesh.num_vertices() - 1];
        assert_eq!(q.six_node_faces(&mesh, &[far]).unwrap_err().index, 0);
    }
}
