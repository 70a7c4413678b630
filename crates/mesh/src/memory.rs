//! What meshes cost in memory, known before they are built, so that a program can refuse a
//! size that would not fit instead of failing in the middle of an allocation.
//!
//! Sizes are in bytes, saturating at `u64::MAX` (a count that overflows is too big
//! anyway). They count what the functions named allocate at their peak, from the layouts
//! of this crate's types: 24 bytes per vertex (three `f64`), 32 per tet (four `usize`).

use crate::voxelize::grid_dims;
use crate::{MeshError, TetMesh, VoxelResolution};
use nalgebra::Vector3;
use rayon::prelude::*;

/// Bytes of one vertex of a [`TetMesh`].
pub const VERTEX_BYTES: u64 = 24;
/// Bytes of one tet of a [`TetMesh`].
pub const TET_BYTES: u64 = 32;

/// Bytes a [`TetMesh`] of `vertices` vertices and `tets` tets holds.
pub fn tet_mesh_bytes(vertices: u64, tets: u64) -> u64 {
    vertices.saturating_mul(VERTEX_BYTES).saturating_add(tets.saturating_mul(TET_BYTES))
}

/// Vertices and tets of [`box_mesh`](crate::box_mesh)`(dims, …)`: `nx·ny·nz` vertices, five
/// tets per cube.
pub fn box_mesh_counts(dims: [usize; 3]) -> (u64, u64) {
    let [nx, ny, nz] = dims.map(|n| n as u64);
    let vertices = nx.saturating_mul(ny).saturating_mul(nz);
    let cubes = nx.saturating_sub(1).saturating_mul(ny.saturating_sub(1)).saturating_mul(nz.saturating_sub(1));
    (vertices, cubes.saturating_mul(5))
}

/// Peak bytes of [`box_mesh`](crate::box_mesh)`(dims, …)`: the mesh it returns, allocated
/// once.
pub fn box_mesh_bytes(dims: [usize; 3]) -> u64 {
    let (vertices, tets) = box_mesh_counts(dims);
    tet_mesh_bytes(vertices, tets)
}

/// Peak bytes of [`voxel_mesh`](crate::voxel_mesh) on a grid of `dims` voxels of which
/// `occupied` are occupied: the tets (five per voxel, exact), an index of every lattice
/// vertex (8 bytes each, exact) and the vertices kept, estimated as those of a cube of as
/// many voxels (`n + 6 n^⅔` for `n` voxels, at most the whole lattice): solids with more
/// surface have a few more, and tets dominate anyway (160 bytes a voxel against 24 a
/// vertex).
pub fn voxel_mesh_bytes(dims: [usize; 3], occupied: u64) -> u64 {
    let [nx, ny, nz] = dims.map(|n| n as u64 + 1);
    let lattice = nx.saturating_mul(ny).saturating_mul(nz);
    let surface = 6.0 * (occupied as f64).powf(2.0 / 3.0);
    let vertices = lattice.min(occupied.saturating_add(surface as u64));
    tet_mesh_bytes(vertices, occupied.saturating_mul(5)).saturating_add(lattice.saturating_mul(8))
}

/// Bytes of the occupancy grid [`voxelize`](crate::voxelize) fills: one per voxel.
pub fn voxel_grid_bytes(dims: [usize; 3]) -> u64 {
    dims.iter().fold(1u64, |n, &d| n.saturating_mul(d as u64))
}

/// The dimensions and voxel size of the grid that [`voxelize`](crate::voxelize) would fill
/// for this surface and resolution, found without allocating it (padding included).
///
/// # Errors
/// As [`voxelize`](crate::voxelize) for an empty surface, an index out of range, a
/// non-finite coordinate, a flat bounding box, an unusable resolution or too many voxels.
pub fn voxel_grid_size(
    vertices: &[Vector3<f64>],
    triangles: &[[usize; 3]],
    resolution: VoxelResolution,
) -> Result<([usize; 3], f64), MeshError> {
    let (lo, hi) = crate::voxelize::bounding_box(vertices, triangles)?;
    let extent = hi - lo;
    if extent.iter().any(|e| *e <= 0.0 || !e.is_finite()) {
        return Err(MeshError::DegenerateBoundingBox { min: lo.into(), max: hi.into() });
    }
    let h = crate::voxelize::voxel_size(&extent, resolution)?;
    Ok((grid_dims(&extent, h)?, h))
}

/// The vertex couplings of a tet mesh, counted without building a stiffness pattern: the
/// one-ring (vertices that share a tet) and the two-ring (vertices at most two edges
/// apart), which is the pattern of a formulation that averages over each vertex's patch of
/// tets (the averaged nodal volume tet of tetfem-assembly's mixed formulation).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct VertexCouplings {
    /// Ordered pairs `(v, w)` of vertices that share a tet, `(v, v)` included.
    pub one_ring_pairs: u64,
    /// Ordered pairs `(v, w)` at most two edges apart, `(v, v)` included.
    pub two_ring_pairs: u64,
    /// Σ over vertices of the square of its one-ring's size (itself included): the pairs a
    /// two-ring pattern collects, with repeats, before sorting them out.
    pub patch_products: u64,
}

/// Bytes [`vertex_couplings`] allocates at its peak for a mesh of `vertices` vertices and
/// `tets` tets, on `threads` threads: the tets of each vertex (16 per tet and 8 per vertex),
/// the one-ring of each vertex (4 bytes a pair, at most 12 pairs a tet plus one a vertex,
/// and 8 a vertex) and a marker per thread (4 per vertex).
pub fn vertex_couplings_bytes(vertices: u64, tets: u64, threads: u64) -> u64 {
    let one_ring_bound = tets.saturating_mul(12).saturating_add(vertices);
    tets.saturating_mul(16)
        .saturating_add(vertices.saturating_mul(16))
        .saturating_add(one_ring_bound.saturating_mul(4))
        .saturating_add(vertices.saturating_mul(4).saturating_mul(threads.max(1)))
}

/// Counts the one-ring and two-ring vertex pairs of `mesh` (see [`VertexCouplings`]), in
/// O(Σ two-ring) time and [`vertex_couplings_bytes`] of memory.
pub fn vertex_couplings(mesh: &TetMesh) -> VertexCouplings {
    let n = mesh.num_vertices();
    let tets = mesh.tets();
    let mut inc_ptr = vec![0usize; n + 1];
    for t in tets {
        for &v in t {
            inc_ptr[v + 1] += 1;
        }
    }
    for v in 0..n {
        inc_ptr[v + 1] += inc_ptr[v];
    }
    let mut fill = inc_ptr.clone();
    let mut incidence = vec![0u32; inc_ptr[n]];
    for (e, t) in tets.iter().enumerate() {
        for &v in t {
            incidence[fill[v]] = e as u32;
            fill[v] += 1;
        }
    }
    drop(fill);
    // The one-ring of each vertex, itself included, by marking: no sort, no temporary lists.
    let mut ring_ptr = Vec::with_capacity(n + 1);
    ring_ptr.push(0usize);
    let mut ring: Vec<u32> = Vec::new();
    let mut mark = vec![u32::MAX; n];
    for v in 0..n {
        mark[v] = v as u32;
        ring.push(v as u32);
        for &e in &incidence[inc_ptr[v]..inc_ptr[v + 1]] {
            for &w in &tets[e as usize] {
                if mark[w] != v as u32 {
                    mark[w] = v as u32;
                    ring.push(w as u32);
                }
            }
        }
        ring_ptr.push(ring.len());
    }
    drop(incidence);
    drop(inc_ptr);
    drop(mark);
    let one_ring = |v: usize| &ring[ring_ptr[v]..ring_ptr[v + 1]];
    let patch_products = (0..n).map(|v| (one_ring(v).len() as u64).pow(2)).sum();
    // The two-ring in parallel, one marker per range of vertices.
    let ranges = rayon::current_num_threads().max(1);
    let per = n.div_ceil(ranges).max(1);
    let two_ring_pairs = (0..n)
        .step_by(per)
        .collect::<Vec<_>>()
        .into_par_iter()
        .map(|start| {
            let mut mark = vec![u32::MAX; n];
            let mut count = 0u64;
            for v in start..(start + per).min(n) {
                for &a in one_ring(v) {
                    for &w in one_ring(a as usize) {
                        if mark[w as usize] != v as u32 {
                            mark[w as usize] = v as u32;
                            count += 1;
                        }
                    }
                }
            }
            count
        })
        .sum();
    VertexCouplings { one_ring_pairs: ring.len() as u64, two_ring_pairs, patch_products }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{box_mesh, voxel_mesh, voxelize, BoxSplit, VoxelGrid};

    /// Ordered pairs of vertices at most `rings` edges apart, by brute force over the edge graph.
    fn pairs_within(mesh: &TetMesh, rings: usize) -> u64 {
        let n = mesh.num_vertices();
        let mut near = vec![vec![false; n]; n];
        for v in 0..n {
            near[v][v] = true;
        }
        for t in mesh.tets() {
            for &a in t {
                for &b in t {
                    near[a][b] = true;
                }
            }
        }
        let one = near.clone();
        for _ in 1..rings {
            let prev = near.clone();
            for v in 0..n {
                for a in 0..n {
                    if prev[v][a] {
                        for w in 0..n {
                            near[v][w] |= one[a][w];
                        }
                    }
                }
            }
        }
        near.iter().flatten().filter(|&&b| b).count() as u64
    }

    #[test]
    fn couplings_are_the_one_and_two_rings() {
        // One tet: every vertex sees every other, in one ring as in two.
        let (single, _) =
            TetMesh::new(vec![Vector3::zeros(), Vector3::x(), Vector3::y(), Vector3::z()], vec![[0, 1, 2, 3]]).unwrap();
        assert_eq!(
            vertex_couplings(&single),
            VertexCouplings { one_ring_pairs: 16, two_ring_pairs: 16, patch_products: 64 }
        );
        for (dims, split) in [([4, 3, 3], BoxSplit::Conforming), ([3, 3, 5], BoxSplit::Legacy5)] {
            let mesh = box_mesh(dims, 1.0, split).unwrap();
            let c = vertex_couplings(&mesh);
            assert_eq!(c.one_ring_pairs, pairs_within(&mesh, 1), "{dims:?}");
            assert_eq!(c.two_ring_pairs, pairs_within(&mesh, 2), "{dims:?}");
            assert!(c.two_ring_pairs > 2 * c.one_ring_pairs, "{dims:?}: {c:?}");
        }
    }

    #[test]
    fn box_estimate_is_the_mesh_it_builds() {
        let mesh = box_mesh([5, 4, 3], 1.0, BoxSplit::Conforming).unwrap();
        assert_eq!(box_mesh_counts([5, 4, 3]), (mesh.num_vertices() as u64, mesh.num_tets() as u64));
        assert_eq!(box_mesh_bytes([5, 4, 3]), 60 * 24 + 120 * 32);
        // The box: a billion vertices, five billion tets, 184 GB before anything else.
        assert_eq!(box_mesh_bytes([1000; 3]), 1_000_000_000 * 24 + 5 * 999u64.pow(3) * 32);
        assert_eq!(box_mesh_bytes([usize::MAX; 3]), u64::MAX);
    }

    #[test]
    fn voxel_estimates_bound_what_is_built() {
        // A 2 × 2 × 1 block of voxels in a 4 × 3 × 2 grid.
        let mut grid = VoxelGrid::new(Vector3::zeros(), 1.0, [4, 3, 2]);
        for (i, j) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
            grid.set(i, j, 0, true);
        }
        let mesh = voxel_mesh(&grid).unwrap();
        let built = tet_mesh_bytes(mesh.num_vertices() as u64, mesh.num_tets() as u64);
        // The estimate adds the lattice index (5·4·3 entries) to the mesh; its vertices are
        // those of a cube of 4 voxels: 4 + 6·4^⅔ = 19 (the block has 18).
        assert_eq!(mesh.num_vertices(), 18);
        assert_eq!(voxel_mesh_bytes(grid.dims, 4), tet_mesh_bytes(19, 20) + 60 * 8);
        assert!(voxel_mesh_bytes(grid.dims, 4) >= built);
        // A full cube of voxels: the estimate's vertices are the cube's, and no more than the lattice.
        let mut full = VoxelGrid::new(Vector3::zeros(), 1.0, [10, 10, 10]);
        full.occupied.fill(true);
        let mesh = voxel_mesh(&full).unwrap();
        let built = tet_mesh_bytes(mesh.num_vertices() as u64, mesh.num_tets() as u64);
        assert_eq!(mesh.num_vertices(), 1331);
        assert_eq!(voxel_mesh_bytes(full.dims, 1000), tet_mesh_bytes(1331, 5000) + 1331 * 8);
        assert!(voxel_mesh_bytes(full.dims, 1000) >= built);
        assert_eq!(voxel_grid_bytes([1002; 3]), 1002u64.pow(3));
    }

    #[test]
    fn grid_size_is_the_one_voxelize_fills() {
        let (v, t) = crate::test_shapes::cube();
        for resolution in [VoxelResolution::AlongLongest(7), VoxelResolution::Size(0.3)] {
            let (dims, h) = voxel_grid_size(&v, &t, resolution).unwrap();
            let vox = voxelize(&v, &t, resolution).unwrap();
            assert_eq!((dims, h), (vox.grid.dims, vox.grid.voxel_size), "{resolution:?}");
        }
        assert!(matches!(voxel_grid_size(&v, &[], VoxelResolution::Size(0.1)), Err(MeshError::EmptySurface { .. })));
    }
}
