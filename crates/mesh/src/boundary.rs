use crate::TetMesh;
use rayon::prelude::*;

/// The four faces of a positively oriented tet `[a, b, c, d]`, each ordered so that its
/// right-hand normal points out of the tet.
pub(crate) const OUTWARD_FACES: [[usize; 3]; 4] = [[1, 2, 3], [0, 3, 2], [0, 1, 3], [0, 2, 1]];

/// A face in its bucket: the two larger vertices of its sorted key, and the face as its
/// tet orders it.
type FaceEntry = ([usize; 2], [usize; 3]);

/// How the triangles of a mesh are shared between its tets.
#[derive(Debug, Clone, PartialEq)]
pub struct FaceUsage {
    /// Faces used by exactly one tet, oriented outward, in a deterministic order
    /// (sorted by their sorted vertex triple).
    pub boundary: Vec<[usize; 3]>,
    /// Number of distinct faces used by exactly two tets.
    pub interior: usize,
    /// Number of distinct faces used by three or more tets (a non-manifold mesh).
    pub nonmanifold: usize,
    /// Number of faces shared by two tets that both see it with the same orientation
    /// (a sign of overlapping tets or inconsistent input).
    pub inconsistent: usize,
}

impl TetMesh {
    /// Classifies every triangle of the mesh by how many tets use it.
    pub fn face_usage(&self) -> FaceUsage {
        // Faces bucketed by their smallest vertex (a counting sort), each bucket sorted by
        // the other two and the oriented face: the order of one sort of all (key, face)
        // pairs, deterministic and hash-free, in linear time and with buckets in parallel
        // (one sort of 12 M faces took 1.6 s at 1.9 M unknowns).
        let n = self.num_vertices();
        let mut start = vec![0usize; n + 1];
        for tet in self.tets() {
            for local in OUTWARD_FACES {
                start[local.iter().map(|&i| tet[i]).min().expect("three corners") + 1] += 1;
            }
        }
        for v in 0..n {
            start[v + 1] += start[v];
        }
        let mut fill = start.clone();
        let mut entries = vec![([0usize; 2], [0usize; 3]); 4 * self.num_tets()];
        for tet in self.tets() {
            for local in OUTWARD_FACES {
                let face = local.map(|i| tet[i]);
                let mut key = face;
                key.sort_unstable();
                entries[fill[key[0]]] = ([key[1], key[2]], face);
                fill[key[0]] += 1;
            }
        }
        // Fixed ranges of vertices, so the parts do not depend on the thread count.
        const VERTICES_PER_TASK: usize = 4096;
        let mut parts: Vec<(&mut [FaceEntry], &[usize])> = Vec::new();
        let mut rest: &mut [FaceEntry] = &mut entries;
        for first in (0..n).step_by(VERTICES_PER_TASK) {
            let last = (first + VERTICES_PER_TASK).min(n);
            let (head, tail) = rest.split_at_mut(start[last] - start[first]);
            parts.push((head, &start[first..=last]));
            rest = tail;
        }
        let parts: Vec<FaceUsage> = parts
            .into_par_iter()
            .map(|(faces, bounds)| {
                let mut usage = FaceUsage { boundary: Vec::new(), interior: 0, nonmanifold: 0, inconsistent: 0 };
                let offset = bounds[0];
                for w in bounds.windows(2) {
                    let bucket = &mut faces[w[0] - offset..w[1] - offset];
                    bucket.sort_unstable();
                    let mut i = 0;
                    while i < bucket.len() {
                        let mut j = i + 1;
                        while j < bucket.len() && bucket[j].0 == bucket[i].0 {
                            j += 1;
                        }
                        match j - i {
                            1 => usage.boundary.push(bucket[i].1),
                            2 => {
                                usage.interior += 1;
                                if same_orientation(bucket[i].1, bucket[i + 1].1) {
                                    usage.inconsistent += 1;
                                }
                            }
                            _ => usage.nonmanifold += 1,
                        }
                        i = j;
                    }
                }
                usage
            })
            .collect();
        let mut usage = FaceUsage { boundary: Vec::new(), interior: 0, nonmanifold: 0, inconsistent: 0 };
        for part in parts {
            usage.boundary.extend(part.boundary);
            usage.interior += part.interior;
            usage.nonmanifold += part.nonmanifold;
            usage.inconsistent += part.inconsistent;
        }
        usage
    }

    /// The boundary surface: faces used by exactly one tet, oriented outward.
    pub fn boundary_faces(&self) -> Vec<[usize; 3]> {
        self.face_usage().boundary
    }
}

/// Whether two triangles on the same three vertices have the same cyclic order.
fn same_orientation(a: [usize; 3], b: [usize; 3]) -> bool {
    (0..3).any(|r| [b[r], b[(r + 1) % 3], b[(r + 2) % 3]] == a)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    /// The bucketed classification is the one of a single sort of all (key, face) pairs,
    /// in the same order, on a box with tets of every orientation of its split.
    #[test]
    fn bucketed_faces_match_one_sort_of_all_faces() {
        let mesh = crate::box_mesh([9, 5, 4], 0.1, crate::BoxSplit::Conforming).unwrap();
        let mut faces: Vec<([usize; 3], [usize; 3])> = Vec::new();
        for tet in mesh.tets() {
            for local in OUTWARD_FACES {
                let face = local.map(|i| tet[i]);
                let mut key = face;
                key.sort_unstable();
                faces.push((key, face));
            }
        }
        faces.sort_unstable();
        let (mut boundary, mut interior) = (Vec::new(), 0);
        for (i, f) in faces.iter().enumerate() {
            let shared = (i > 0 && faces[i - 1].0 == f.0) || (i + 1 < faces.len() && faces[i + 1].0 == f.0);
            if !shared {
                boundary.push(f.1);
            } else if i + 1 < faces.len() && faces[i + 1].0 == f.0 {
                interior += 1;
            }
        }
        let usage = mesh.face_usage();
        assert_eq!(usage.boundary, boundary);
        assert_eq!((usage.interior, usage.nonmanifold, usage.inconsistent), (interior, 0, 0));
        // Two triangles per boundary square of the 8 × 4 × 3 cells.
        assert_eq!(boundary.len(), 2 * 2 * (8 * 4 + 8 * 3 + 4 * 3));
    }

    #[test]
    fn single_tet_faces_point_outward() {
        let v = vec![Vector3::zeros(), Vector3::x(), Vector3::y(), Vector3::z()];
        let (mesh, _) = TetMesh::new(v.clone(), vec![[0, 1, 2, 3]]).unwrap();
        let faces = mesh.boundary_faces();
        assert_eq!(faces.len(), 4);
        let centroid = (v[0] + v[1] + v[2] + v[3]) / 4.0;
        for f in faces {
            let [a, b, c] = f.map(|i| v[i]);
            let n = (b - a).cross(&(c - a));
            assert!(n.dot(&((a + b + c) / 3.0 - centroid)) > 0.0);
        }
    }
}
