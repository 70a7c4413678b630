use crate::boxmesh::{check_grid_geometry, corner_of, cube_template};
use crate::{MeshError, TetMesh};
use nalgebra::Vector3;

/// A boolean occupancy grid of cubic voxels.
///
/// Voxel `(i, j, k)` spans `origin + [i, i+1]·voxel_size × …` and is stored at
/// `(i·ny + j)·nz + k`.
#[derive(Debug, Clone, PartialEq)]
pub struct VoxelGrid {
    /// Lowest corner of voxel `(0, 0, 0)`.
    pub origin: Vector3<f64>,
    /// Edge length of a voxel.
    pub voxel_size: f64,
    /// Number of voxels along x, y, z.
    pub dims: [usize; 3],
    /// Occupancy, `dims[0]·dims[1]·dims[2]` entries, `k` fastest.
    pub occupied: Vec<bool>,
}

impl VoxelGrid {
    /// An empty grid of the given size.
    pub fn new(origin: Vector3<f64>, voxel_size: f64, dims: [usize; 3]) -> Self {
        VoxelGrid { origin, voxel_size, dims, occupied: vec![false; dims[0] * dims[1] * dims[2]] }
    }

    /// Linear index of voxel `(i, j, k)`.
    pub fn index(&self, i: usize, j: usize, k: usize) -> usize {
        (i * self.dims[1] + j) * self.dims[2] + k
    }

    /// Whether voxel `(i, j, k)` is occupied.
    ///
    /// # Panics
    /// If the voxel is outside the grid.
    #[track_caller]
    pub fn get(&self, i: usize, j: usize, k: usize) -> bool {
        self.occupied[self.index(i, j, k)]
    }

    /// Marks voxel `(i, j, k)` occupied or empty.
    ///
    /// # Panics
    /// If the voxel is outside the grid.
    #[track_caller]
    pub fn set(&mut self, i: usize, j: usize, k: usize, value: bool) {
        let n = self.index(i, j, k);
        self.occupied[n] = value;
    }

    /// Number of occupied voxels.
    pub fn count_occupied(&self) -> usize {
        self.occupied.iter().filter(|&&o| o).count()
    }
}

/// Meshes the occupied voxels of `grid` with five tets each.
///
/// The split alternates with the parity of `i + j + k`, so voxels sharing a face share its
/// diagonal and the mesh is conforming. Vertices shared by voxels are merged, vertices of
/// no occupied voxel are left out; vertices are numbered in lattice order (`k` fastest).
///
/// # Errors
/// [`MeshError::InvalidGrid`] if the occupancy length does not match the dimensions or the
/// grid fails [`check_grid_geometry`](crate::check_grid_geometry) (a voxel size that is not
/// positive and finite, coordinates that overflow, tet volumes out of range),
/// [`MeshError::Empty`] if no voxel is occupied.
pub fn voxel_mesh(grid: &VoxelGrid) -> Result<TetMesh, MeshError> {
    let [nx, ny, nz] = grid.dims;
    if grid.occupied.len() != nx * ny * nz {
        return Err(MeshError::InvalidGrid {
            reason: format!("occupancy has {} entries for {nx} × {ny} × {nz} voxels", grid.occupied.len()),
        });
    }
    check_grid_geometry(grid.origin, grid.voxel_size, grid.dims)?;
    let (lx, ly, lz) = (nx + 1, ny + 1, nz + 1);
    let lattice = |[i, j, k]: [usize; 3]| (i * ly + j) * lz + k;
    let templates = [cube_template(false), cube_template(true)];
    let mut tets = Vec::with_capacity(5 * grid.count_occupied());
    for i in 0..nx {
        for j in 0..ny {
            for k in 0..nz {
                if grid.get(i, j, k) {
                    for t in &templates[(i + j + k) % 2] {
                        tets.push(t.map(|c| lattice(corner_of(c, i, j, k))));
                    }
                }
            }
        }
    }
    if tets.is_empty() {
        return Err(MeshError::Empty { vertices: 0, tets: 0 });
    }
    let mut new_index = vec![usize::MAX; lx * ly * lz];
    for t in &tets {
        for &v in t {
            new_index[v] = 0;
        }
    }
    let mut vertices = Vec::new();
    for i in 0..lx {
        for j in 0..ly {
            for k in 0..lz {
                let n = lattice([i, j, k]);
                if new_index[n] == 0 {
                    new_index[n] = vertices.len();
                    let offset = Vector3::new(i as f64, j as f64, k as f64) * grid.voxel_size;
                    vertices.push(grid.origin + offset);
                }
            }
        }
    }
    for t in &mut tets {
        *t = t.map(|v| new_index[v]);
    }
    Ok(TetMesh::from_parts_unchecked(vertices, tets))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{box_mesh, BoxSplit};

    #[test]
    fn full_grid_equals_box_mesh() {
        let mut grid = VoxelGrid::new(Vector3::zeros(), 0.5, [3, 2, 4]);
        grid.occupied.fill(true);
        let voxels = voxel_mesh(&grid).unwrap();
        let boxed = box_mesh([4, 3, 5], 0.5, BoxSplit::Conforming).unwrap();
        assert_eq!(voxels, boxed);
    }

    #[test]
    fn l_shape_is_conforming_and_compact() {
        let mut grid = VoxelGrid::new(Vector3::new(1.0, 2.0, 3.0), 0.1, [3, 3, 2]);
        for (i, j, k) in [(0, 0, 0), (1, 0, 0), (2, 0, 0), (0, 1, 0), (0, 2, 0), (0, 2, 1)] {
            grid.set(i, j, k, true);
        }
        let mesh = voxel_mesh(&grid).unwrap();
        assert_eq!(mesh.num_tets(), 30);
        let usage = mesh.face_usage();
        assert_eq!(usage.nonmanifold + usage.inconsistent, 0);
        // 6 cubes, 5 shared squares: 6·6 − 2·5 = 26 outer squares.
        assert_eq!(usage.boundary.len(), 2 * 26);
        let (_, report) = TetMesh::new(mesh.vertices().to_vec(), mesh.tets().to_vec()).unwrap();
        assert!(report.unreferenced.is_empty());
        assert_eq!(report.reoriented, 0);
        assert!((mesh.total_volume() - 6e-3).abs() < 1e-15);
    }

    #[test]
    fn grids_whose_coordinates_or_volumes_leave_f64_are_refused() {
        let grid = |origin: Vector3<f64>, size: f64| {
            let mut g = VoxelGrid::new(origin, size, [2, 2, 2]);
            g.occupied.fill(true);
            g
        };
        let reason = |g: &VoxelGrid| match voxel_mesh(g) {
            Err(MeshError::InvalidGrid { reason }) => reason,
            other => panic!("{other:?}"),
        };
        // Corners at 2e308 overflow; a voxel of 1e-320 (subnormal) has no volume to speak of.
        assert!(reason(&grid(Vector3::zeros(), 1e308)).contains("overflows to inf"));
        assert!(reason(&grid(Vector3::zeros(), 1e-320)).contains("the spacing is too small"));
        assert!(reason(&grid(Vector3::zeros(), 1e100)).contains("the spacing is too large"));
        // A voxel far smaller than its distance from the origin: the corners round together.
        assert!(reason(&grid(Vector3::repeat(1e6), 1e-10)).contains("would round together"));
        assert!(reason(&grid(Vector3::new(f64::NAN, 0.0, 0.0), 1.0)).contains("origin must be finite"));
        // Small and large but sound grids mesh, with finite positive volumes.
        for (origin, size) in [(Vector3::zeros(), 1e-90), (Vector3::repeat(-1e90), 1e90), (Vector3::repeat(1e3), 1e-5)]
        {
            let mesh = voxel_mesh(&grid(origin, size)).unwrap();
            let volume = mesh.total_volume();
            // Vertices at 1e3 rounded to 1e-13 place 1e-5 voxels to about 1e-8 of their size.
            assert!((volume / (8.0 * size * size * size) - 1.0).abs() < 1e-7, "{size}: {volume}");
        }
    }

    #[test]
    fn empty_grid_is_an_error() {
        let grid = VoxelGrid::new(Vector3::zeros(), 1.0, [2, 2, 2]);
        assert!(matches!(voxel_mesh(&grid), Err(MeshError::Empty { .. })));
    }
}
