#![doc = include_str!("../README.md")]
#![deny(missing_docs)]

mod options;
mod process;
#[cfg(test)]
mod tests;

pub use options::TetgenOptions;

use nalgebra::Vector3;
use options::bad_options;
use process::run_tetgen;
use tetfem_mesh::{MeshError, SurfaceDefect, TetMesh, TriangleSurface};

/// The largest ratio of enclosed volume to maximum tet volume accepted. TetGen makes roughly two tets
/// per maximum volume, so this allows some 2·10⁸ tets: within TetGen's 32-bit indices, and already more
/// memory than most machines have.
const MAX_VOLUME_RATIO: f64 = 1e8;

/// Meshes the volume enclosed by a closed triangle surface into tets with TetGen.
///
/// `triangles` index `vertices`; vertices at exactly the same position are merged first (as in an
/// STL file's facets), and vertices that no triangle uses are ignored. The triangles may face all
/// outward or all inward. The mesh has the surface's vertices (plus TetGen's Steiner points, on the
/// surface and inside), and its boundary is the surface, refined. A surface made of nested shells is
/// meshed solid, cavities included.
///
/// TetGen is AGPL-3.0: a binary that links this crate is covered by the AGPL-3.0 as a whole (see
/// the crate's licence note).
///
/// # Bad input: what TetGen does
/// tritet runs TetGen's C++ in the calling process, and TetGen reacts to bad input in three ways:
/// - It gives up, on open surfaces, self-intersecting ones and duplicate facets: it throws, tritet
///   catches that, prints `status = N` on standard output and reports success with an empty mesh.
/// - It crashes the process: an infinite coordinate fails one of its `assert`s (SIGABRT), and so can a
///   perfectly valid surface with a feature near TetGen's relative tolerance of 1e-8 (a disk 7e-9 as
///   thick as it is wide fails an `assert` or segfaults, depending on the options).
/// - It never ends: on a NaN coordinate, a radius-edge bound of 1.05 or less, or a maximum volume that
///   tritet rounds to zero (it prints it with 15 decimals); and refining thin features takes so long and
///   makes so many tets that it might as well not end (a disk 10⁻⁶ as thick as wide did not finish).
///
/// # What this function does about it
/// Before calling TetGen, it checks in Rust that
/// - every coordinate is finite, every index in range, no triangle degenerate (collinear corners);
/// - the surface is closed and manifold: every edge is shared by exactly two triangles, which run
///   along it in opposite directions (a consistent orientation, inward or outward);
/// - no two triangles intersect or touch except along their shared edge or at their shared vertex,
///   decided exactly with robust orientation predicates (a uniform grid of the triangles' bounding boxes
///   keeps this near linear in the number of triangles);
/// - the options are in range ([`TetgenOptions`]) and the maximum volume asks for at most about
///   10⁸ tets,
///
/// and returns [`MeshError::InvalidSurface`] or [`MeshError::InvalidTetgenOptions`] otherwise; an
/// empty mesh from TetGen also becomes [`MeshError::InvalidSurface`]. The checks are stricter than
/// TetGen, which also meshes some non-manifold or inconsistently oriented surfaces. Every error
/// message about the surface suggests meshing it by voxels instead.
///
/// The checks cannot foresee TetGen's crashes on valid surfaces, so on Unix TetGen runs in a forked
/// child process that sends its mesh back through a pipe: when it crashes, this function returns
/// [`MeshError::TetgenFailed`] naming the signal and the caller carries on (memory exhaustion too
/// normally ends the child, the largest process). On other systems TetGen runs in process and a crash
/// takes the process along. What no check or child prevents is a TetGen that runs without end: the
/// call then never returns (there is no time limit), though on Linux the child dies with the
/// calling process, so interrupting the program stops it. The child allocates between `fork` and its
/// `_exit`, which glibc's `malloc` allows in a child of a threaded process; on another C library, or
/// with another global allocator, that allocator must allow it too.
///
/// Calls are serialized by a process-wide lock, so concurrent calls wait for each other: TetGen keeps
/// global state for its geometric predicates and is not thread-safe in process, and one child at a time
/// keeps memory use in bounds. TetGen may print diagnostics on standard output.
///
/// # Errors
/// - [`MeshError::EmptySurface`] without triangles, [`MeshError::TriangleIndexOutOfRange`] for an
///   index past the vertices;
/// - [`MeshError::InvalidSurface`] for fewer than 4 triangles, a non-finite coordinate, a degenerate
///   triangle, an open, non-manifold, inconsistently oriented or self-intersecting surface, or one
///   that TetGen meshes into nothing; its message suggests meshing by voxels instead;
/// - [`MeshError::InvalidTetgenOptions`] for options out of range (see [`TetgenOptions`]);
/// - [`MeshError::TetgenFailed`] for an error tritet reports, or a TetGen crash (on Unix);
///   also when TetGen's mesh fails [`TetMesh::new`]'s checks (degenerate tets on surfaces with features
///   near TetGen's tolerance).
///
/// # Example
/// ```
/// use tetfem_mesh::Vector3;
/// use tetfem_tetgen::{tetrahedralize, TetgenOptions};
/// // A regular tetrahedron's surface, faces outward.
/// let v = [[1.0, 1.0, 1.0], [1.0, -1.0, -1.0], [-1.0, 1.0, -1.0], [-1.0, -1.0, 1.0]].map(Vector3::from);
/// let faces = [[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]];
/// let options = TetgenOptions::parse_switches("pq1.414a0.05").unwrap();
/// let mesh = tetrahedralize(&v, &faces, &options).unwrap();
/// assert!((mesh.total_volume() - 8.0 / 3.0).abs() < 1e-12);
/// assert!(mesh.num_tets() as f64 > 8.0 / 3.0 / 0.05);
/// ```
pub fn tetrahedralize(
    vertices: &[Vector3<f64>],
    triangles: &[[usize; 3]],
    options: &TetgenOptions,
) -> Result<TetMesh, MeshError> {
    options.check()?;
    let mut surface = weld(vertices, triangles)?;
    surface.check_closed_consistent().map_err(defect)?;
    let Some((lo, hi)) = surface.bounding_box() else {
        return Err(MeshError::EmptySurface { vertices: vertices.len(), triangles: triangles.len() });
    };
    let longest = (hi - lo).amax();
    // Scaling by a power of two is exact both ways, and TetGen's tolerances are relative to the
    // bounding box, so it meshes the same at any such scale; a scale near 1 keeps TetGen's products
    // from under- or overflowing (a unit cube at 1e-200 is "a trivial point set" to TetGen itself).
    let size_exponent = if longest.is_finite() && longest > 0.0 { exponent_of(longest) } else { i32::MAX };
    if !(-1000..=1000).contains(&size_exponent) {
        return Err(bad_surface(format!("the surface's size {longest:e} is too small or too large to mesh")));
    }
    let centre = (lo + hi) / 2.0;
    let unit = pow2(-size_exponent);
    let volume_normalized = surface.enclosed_volume_about(&centre, unit).abs();
    // The maximum volume in the same units; a bound of the whole volume or more cannot split any tet.
    let max_volume_normalized = options.max_volume.map(|a| a * unit * unit * unit).filter(|&a| a < volume_normalized);
    let mut exponent = -size_exponent;
    if let Some(a) = max_volume_normalized {
        let ratio = volume_normalized / a;
        if ratio.is_nan() || ratio > MAX_VOLUME_RATIO {
            return Err(bad_options(format!(
                "the maximum tet volume {} would split the {:e} the surface encloses into more than \
                 {MAX_VOLUME_RATIO:e} tets, beyond TetGen's 32-bit indices and the memory of most machines",
                options.max_volume.unwrap_or(f64::NAN),
                volume_normalized / (unit * unit * unit),
            )));
        }
        // tritet prints the bound with 15 decimals: scaled into [1, 8) it keeps all its digits.
        exponent -= (exponent_of(a) as f64 / 3.0).floor() as i32;
    }
    let scale = pow2(exponent);
    surface.map_vertices(|p| p * scale);
    if surface.vertices().iter().any(|p| !p.iter().all(|c| c.is_finite())) {
        return Err(bad_surface("the surface is too small for its distance from the origin".to_string()));
    }
    surface.check_simple().map_err(defect)?;
    let max_volume = options.max_volume.filter(|_| max_volume_normalized.is_some()).map(|a| a * scale * scale * scale);
    let (mut out_points, tets) = run_tetgen(surface.vertices(), surface.triangles(), options.quality, max_volume)?;
    let inverse = pow2(-exponent);
    for p in &mut out_points {
        *p *= inverse;
    }
    // TetMesh::new's own errors would puzzle whoever gave a surface: say that TetGen's mesh is at
    // fault, unless the surface's own scale is (its tets' volumes leave the range of f64 tetfem uses).
    TetMesh::new(out_points, tets).map(|(mesh, _)| mesh).map_err(|e| match e {
        MeshError::VolumeOutOfRange { .. } | MeshError::ScaleOutOfRange { .. } => e,
        _ => MeshError::TetgenFailed { message: format!("its mesh is unusable ({e})") },
    })
}

pub(crate) fn bad_surface(reason: String) -> MeshError {
    MeshError::InvalidSurface { reason }
}

fn defect(defect: SurfaceDefect) -> MeshError {
    bad_surface(defect.to_string())
}

/// Checks indices and coordinates and welds vertices at exactly equal positions, refusing triangles
/// that weld into a point or a segment.
fn weld(vertices: &[Vector3<f64>], triangles: &[[usize; 3]]) -> Result<TriangleSurface, MeshError> {
    if triangles.is_empty() {
        return Err(MeshError::EmptySurface { vertices: vertices.len(), triangles: 0 });
    }
    if triangles.len() < 4 {
        return Err(bad_surface(format!(
            "the surface has only {} triangles; a closed surface has at least 4",
            triangles.len()
        )));
    }
    let surface = TriangleSurface::weld(vertices, triangles)?;
    // Checked for all vertices, not only used ones: a NaN anywhere says the data is broken.
    if let Some((v, p)) = vertices.iter().enumerate().find(|(_, p)| !p.iter().all(|c| c.is_finite())) {
        return Err(bad_surface(format!("vertex {v} has a non-finite coordinate ({}, {}, {})", p.x, p.y, p.z)));
    }
    if let Some(t) = surface.collapsed_triangles().next() {
        let (corners, triangle) = (surface.triangles()[t], triangles[t]);
        if let Some((a, b)) = [(0, 1), (1, 2), (0, 2)].into_iter().find(|&(a, b)| corners[a] == corners[b]) {
            let (va, vb) = (triangle[a], triangle[b]);
            return Err(bad_surface(if va == vb {
                format!("triangle {t} uses vertex {va} twice")
            } else {
                format!("triangle {t} has two corners at the same position (vertices {va} and {vb})")
            }));
        }
    }
    Ok(surface)
}

/// `k` such that `x = m·2^k` with `m` in [1, 2), for positive finite `x`.
fn exponent_of(x: f64) -> i32 {
    x.log2().floor() as i32
}

/// `2^k` for `k` in [-1022, 1023], exactly.
fn pow2(k: i32) -> f64 {
    2f64.powi(k)
}
