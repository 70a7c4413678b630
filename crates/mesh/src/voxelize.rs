//! Triangle surfaces to voxel occupancy grids: [`voxelize`] and its helpers.

mod closed;
mod rays;
#[cfg(test)]
mod tests;

use crate::{check_grid_geometry, MeshError, VoxelGrid};
use closed::ClosedSurface;
use nalgebra::Vector3;
use rayon::prelude::*;
use rays::{RowBins, Scratch};

/// The most voxels [`voxelize`] allocates (`2³¹`, 2 GiB of occupancy).
pub const MAX_VOXELS: usize = 1 << 31;

/// How fine a voxelization is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum VoxelResolution {
    /// Voxel edge length, in the surface's units.
    Size(f64),
    /// Number of voxels along the longest side of the surface's bounding box.
    AlongLongest(usize),
}

/// A surface turned into voxels by [`voxelize`].
#[derive(Debug, Clone, PartialEq)]
pub struct Voxelization {
    /// The occupancy grid. It covers the surface's bounding box, centred, with at least one
    /// empty layer of voxels on every side (so the solid never touches the grid's border).
    pub grid: VoxelGrid,
    /// Volume enclosed by the surface after orientation repair and with its holes capped
    /// (see [`voxelize`]), taken positive. For a closed, consistently oriented
    /// surface this is `|enclosed_volume(vertices, triangles)|` ([`enclosed_volume`](crate::enclosed_volume)).
    pub surface_volume: f64,
    /// Occupied voxels times the voxel volume.
    pub voxel_volume: f64,
    /// `(voxel_volume − surface_volume) / surface_volume`.
    pub relative_volume_error: f64,
    /// Number of input triangles whose orientation was reversed to agree with their
    /// neighbours.
    pub reoriented_triangles: usize,
    /// Number of boundary loops (holes) that were capped; 0 for a closed surface.
    pub holes: usize,
}

/// Voxelizes the solid bounded by a triangle surface: a voxel is occupied when its centre is
/// inside (`|w| > 0.5`, see *Method* for how holes and flipped triangles are handled).
///
/// The grid is centred on the surface's bounding box. Along each axis it has
/// `⌈extent / voxel size⌉` voxels plus one empty padding voxel on each side; with
/// [`VoxelResolution::AlongLongest`]`(n)` the longest axis thus has `n + 2` voxels.
///
/// # Errors
/// - [`MeshError::EmptySurface`] if there are no triangles;
/// - [`MeshError::TriangleIndexOutOfRange`] if a triangle refers to a missing vertex;
/// - [`MeshError::NonFiniteCoordinate`] if a vertex used by a triangle is NaN or infinite;
/// - [`MeshError::DegenerateBoundingBox`] if the surface is flat (zero extent along an axis);
/// - [`MeshError::InvalidResolution`] for a voxel size that is not positive and finite or a
///   voxel count of 0;
/// - [`MeshError::TooManyVoxels`] if the grid would exceed [`MAX_VOXELS`];
/// - [`MeshError::InvalidGrid`] if the grid fails [`check_grid_geometry`] (coordinates so
///   large or small that the voxels' volumes overflow or underflow);
/// - [`MeshError::NoEnclosedVolume`] if the capped surface encloses no volume (an open sheet).
///
/// # Method
/// A voxel is occupied when the generalized winding number `w` of the surface (Jacobson et
/// al. 2013) at its centre satisfies `|w| > 0.5`. The absolute value makes globally inverted
/// surfaces (all normals inward) voxelize like outward ones.
///
/// Evaluating `w` triangle by triangle at every centre costs `centres × triangles` solid
/// angles (3·10⁹ for the 5856-triangle `spot` model at 100 voxels), so this function computes the same
/// number another way:
///
/// 1. Vertices are welded by exact position and triangles with a repeated vertex dropped, so
///    triangle soups and STL files behave like indexed meshes.
/// 2. Orientation is repaired: triangles are made consistent across edges shared by exactly
///    two triangles, and each connected patch keeps the orientation of the majority of its
///    input triangles. A flipped triangle would otherwise subtract its own solid angle twice
///    and carve a lens-shaped pocket out of the solid next to it (where it subtends more than
///    a quarter of the sphere).
/// 3. Holes are closed: the boundary of the surface (edges whose uses do not cancel) splits
///    into closed loops, and each loop gets a cap, a fan of triangles from the loop's vertex
///    mean. The surface `S` plus caps `C` is a closed surface, whose winding number `n` is an
///    integer that signed ray crossings give exactly, and by linearity `w_S = n − w_C`.
/// 4. `n` comes from one ray per `(i, j)` column of voxel centres along `z`: the crossings with
///    every triangle over the column, sorted by height, summed below each centre. Triangles are
///    binned by the rows they overlap; rows run in parallel, each writing its own slab of the
///    grid, so the result does not depend on the number of threads.
/// 5. `w_C` is evaluated exactly (solid angles of the cap triangles) only at centres close to
///    a cap; elsewhere a bound on each cap's solid angle shows that it cannot change the
///    decision. Closed surfaces have no caps and cost nothing here.
///
/// Ray-triangle tests use exact 2-D orientation predicates (a floating-point filter with an
/// exact fallback, after Shewchuk) and a symbolic perturbation of the ray, so a ray through a
/// shared edge or vertex is counted exactly once and the crossing count is exact.
///
/// # Example
/// ```
/// use tetfem_mesh::{voxelize, Vector3, VoxelResolution};
/// // The corner tetrahedron of the unit cube, triangles counter-clockwise seen from outside.
/// let vertices = [Vector3::zeros(), Vector3::x(), Vector3::y(), Vector3::z()];
/// let triangles = [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]];
/// let vox = voxelize(&vertices, &triangles, VoxelResolution::AlongLongest(40)).unwrap();
/// assert_eq!(vox.grid.dims, [42, 42, 42]); // 40 voxels plus one of padding on each side
/// assert!((vox.surface_volume - 1.0 / 6.0).abs() < 1e-15);
/// // Centres ((i, j, k) + ½) / 40 with i + j + k ≤ 38 are inside: C(41, 3) of them.
/// assert_eq!(vox.grid.count_occupied(), 10_660);
/// assert!(vox.relative_volume_error.abs() < 1e-3);
/// ```
pub fn voxelize(
    vertices: &[Vector3<f64>],
    triangles: &[[usize; 3]],
    resolution: VoxelResolution,
) -> Result<Voxelization, MeshError> {
    let (lo, hi) = bounding_box(vertices, triangles)?;
    let extent = hi - lo;
    if extent.iter().any(|e| *e <= 0.0 || !e.is_finite()) {
        return Err(MeshError::DegenerateBoundingBox { min: lo.into(), max: hi.into() });
    }
    let h = voxel_size(&extent, resolution)?;
    let dims = grid_dims(&extent, h)?;
    let half_span = Vector3::new(dims[0] as f64, dims[1] as f64, dims[2] as f64) * (h / 2.0);
    let origin = (lo + hi) / 2.0 - half_span;
    // The grid's tets must be ones tetfem computes with: a surface scaled by 1e300 gives
    // voxels whose volume overflows.
    check_grid_geometry(origin, h, dims)?;

    let closed = ClosedSurface::new(vertices, triangles, &origin, h)?;
    let reference = half_span / h;
    let volume_in_voxels = closed.signed_volume(&reference);
    let box_in_voxels = extent.product() / h.powi(3);
    // Roundoff of a zero-volume sum is ~1e-16 of the box; anything this small is a sheet.
    if !volume_in_voxels.is_finite() || volume_in_voxels.abs() <= 1e-12 * box_in_voxels {
        return Err(MeshError::NoEnclosedVolume { volume: volume_in_voxels * h.powi(3) });
    }

    let mut grid = VoxelGrid::new(origin, h, dims);
    let bins = RowBins::new(&closed, dims[0]);
    let [_, ny, nz] = dims;
    grid.occupied.par_chunks_mut(ny * nz).enumerate().for_each_init(Scratch::default, |scratch, (i, row)| {
        closed.fill_row(i, row, &bins, [ny, nz], scratch);
    });

    let surface_volume = volume_in_voxels.abs() * h.powi(3);
    let voxel_volume = grid.count_occupied() as f64 * h.powi(3);
    Ok(Voxelization {
        grid,
        surface_volume,
        voxel_volume,
        relative_volume_error: (voxel_volume - surface_volume) / surface_volume,
        reoriented_triangles: closed.reoriented,
        holes: closed.caps.len(),
    })
}

/// The voxel size a resolution gives for a bounding box of `extent`.
pub(crate) fn voxel_size(extent: &Vector3<f64>, resolution: VoxelResolution) -> Result<f64, MeshError> {
    match resolution {
        VoxelResolution::Size(size) if size > 0.0 && size.is_finite() => Ok(size),
        VoxelResolution::AlongLongest(n) if n > 0 => Ok(extent.max() / n as f64),
        _ => Err(MeshError::InvalidResolution { resolution }),
    }
}

/// Validates indices and coordinates and returns the bounding box of the used vertices.
pub(crate) fn bounding_box(
    vertices: &[Vector3<f64>],
    triangles: &[[usize; 3]],
) -> Result<(Vector3<f64>, Vector3<f64>), MeshError> {
    if triangles.is_empty() {
        return Err(MeshError::EmptySurface { vertices: vertices.len(), triangles: 0 });
    }
    let mut lo = Vector3::repeat(f64::INFINITY);
    let mut hi = Vector3::repeat(f64::NEG_INFINITY);
    for (t, tri) in triangles.iter().enumerate() {
        for &v in tri {
            let Some(p) = vertices.get(v) else {
                return Err(MeshError::TriangleIndexOutOfRange { triangle: t, index: v, num_vertices: vertices.len() });
            };
            if !p.iter().all(|c| c.is_finite()) {
                return Err(MeshError::NonFiniteCoordinate { vertex: v, x: p.x, y: p.y, z: p.z });
            }
            lo = lo.inf(p);
            hi = hi.sup(p);
        }
    }
    Ok((lo, hi))
}

/// Voxels per axis: enough to cover `extent`, plus one padding voxel on each side.
pub(crate) fn grid_dims(extent: &Vector3<f64>, h: f64) -> Result<[usize; 3], MeshError> {
    // The factor absorbs the roundoff of `extent / (extent / n)`, which must give n voxels,
    // not n + 1; the padding covers the at most 1e-12 voxels this can leave uncovered.
    let cells = extent.map(|e| ((e / h) * (1.0 - 1e-12)).ceil().max(1.0) + 2.0);
    let requested = cells.product();
    if requested.is_nan() || requested > MAX_VOXELS as f64 {
        return Err(MeshError::TooManyVoxels { requested, limit: MAX_VOXELS });
    }
    Ok([cells.x as usize, cells.y as usize, cells.z as usize])
}
