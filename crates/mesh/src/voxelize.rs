//! Triangle surfaces to voxel occupancy grids: [`voxelize`] and its helpers.

use crate::{MeshError, VoxelGrid};
use nalgebra::Vector3;
use rayon::prelude::*;
use std::collections::HashMap;
use std::ops::Range;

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
    /// surface this is `|enclosed_volume(vertices, triangles)|`.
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

/// Signed volume enclosed by a triangle surface, `Σ a·(b × c) / 6` over its triangles
/// `[a, b, c]` (divergence theorem).
///
/// Positive for a closed surface whose triangles are ordered counter-clockwise seen from
/// outside (outward normals), negative when all are inverted. For an open surface the sum
/// depends on where the coordinate origin is. A triangle that refers to a missing vertex makes
/// the result NaN (this function does not panic; [`voxelize`] reports such input as an error).
pub fn enclosed_volume(vertices: &[Vector3<f64>], triangles: &[[usize; 3]]) -> f64 {
    triangles
        .iter()
        .map(|t| match t.map(|v| vertices.get(v)) {
            [Some(a), Some(b), Some(c)] => a.dot(&b.cross(c)) / 6.0,
            _ => f64::NAN,
        })
        .sum()
}

/// Generalized winding number of a triangle surface at `point`: the signed solid angle of
/// all triangles seen from `point`, divided by `4π`.
///
/// It is 1 inside and 0 outside a closed, outward-oriented surface, and varies smoothly
/// across holes. This is the brute-force sum over all triangles (what [`voxelize`] computes
/// faster). A triangle that refers to a missing vertex makes the result NaN.
pub fn winding_number(vertices: &[Vector3<f64>], triangles: &[[usize; 3]], point: &Vector3<f64>) -> f64 {
    let sum: f64 = triangles
        .iter()
        .map(|t| match t.map(|v| vertices.get(v)) {
            [Some(a), Some(b), Some(c)] => solid_angle(&(a - point), &(b - point), &(c - point)),
            _ => f64::NAN,
        })
        .sum();
    sum / (4.0 * std::f64::consts::PI)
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
    let h = match resolution {
        VoxelResolution::Size(size) if size > 0.0 && size.is_finite() => size,
        VoxelResolution::AlongLongest(n) if n > 0 => extent.max() / n as f64,
        _ => return Err(MeshError::InvalidResolution { resolution }),
    };
    let dims = grid_dims(&extent, h)?;
    let half_span = Vector3::new(dims[0] as f64, dims[1] as f64, dims[2] as f64) * (h / 2.0);
    let origin = (lo + hi) / 2.0 - half_span;

    let closed = ClosedSurface::new(vertices, triangles, &origin, h);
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

/// Validates indices and coordinates and returns the bounding box of the used vertices.
fn bounding_box(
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
fn grid_dims(extent: &Vector3<f64>, h: f64) -> Result<[usize; 3], MeshError> {
    // The factor absorbs the roundoff of `extent / (extent / n)`, which must give n voxels,
    // not n + 1; the padding covers the at most 1e-12 voxels this can leave uncovered.
    let cells = extent.map(|e| ((e / h) * (1.0 - 1e-12)).ceil().max(1.0) + 2.0);
    let requested = cells.product();
    if requested.is_nan() || requested > MAX_VOXELS as f64 {
        return Err(MeshError::TooManyVoxels { requested, limit: MAX_VOXELS });
    }
    Ok([cells.x as usize, cells.y as usize, cells.z as usize])
}

/// One boundary loop's cap: a fan of triangles from an apex.
#[derive(Debug)]
struct Cap {
    /// The cap's triangles in [`ClosedSurface::triangles`].
    triangles: Range<usize>,
    apex: Vector3<f64>,
    /// Beyond this distance from the apex the cap's winding number is at most
    /// `0.25 / caps` in magnitude, so all far caps together change `w` by at most 0.25.
    reach: f64,
}

/// A welded, orientation-repaired surface with its holes capped, in grid coordinates
/// (`(p − origin) / h`, so voxel centres sit at half-integers).
#[derive(Debug)]
struct ClosedSurface {
    positions: Vec<Vector3<f64>>,
    /// Surface triangles first, then the caps' triangles (contiguous, one range per cap).
    triangles: Vec<[usize; 3]>,
    num_surface: usize,
    caps: Vec<Cap>,
    reoriented: usize,
}

impl ClosedSurface {
    fn new(vertices: &[Vector3<f64>], triangles: &[[usize; 3]], origin: &Vector3<f64>, h: f64) -> Self {
        let mut welded = vec![usize::MAX; vertices.len()];
        let mut by_position: HashMap<[u64; 3], usize> = HashMap::new();
        let mut positions = Vec::new();
        let mut tris = Vec::with_capacity(triangles.len());
        for tri in triangles {
            let mut w = [0; 3];
            for (slot, &v) in w.iter_mut().zip(tri) {
                if welded[v] == usize::MAX {
                    let p = vertices[v];
                    // Adding 0.0 turns −0.0 into +0.0, so both weld.
                    let key = [p.x + 0.0, p.y + 0.0, p.z + 0.0].map(f64::to_bits);
                    welded[v] = *by_position.entry(key).or_insert_with(|| {
                        positions.push((p - origin) / h);
                        positions.len() - 1
                    });
                }
                *slot = welded[v];
            }
            // A triangle with a repeated vertex has no area and cancels out of every edge sum.
            if w[0] != w[1] && w[1] != w[2] && w[2] != w[0] {
                tris.push(w);
            }
        }
        let reoriented = orient_consistently(&mut tris);
        let num_surface = tris.len();
        let mut surface = ClosedSurface { positions, triangles: tris, num_surface, caps: Vec::new(), reoriented };
        surface.cap_holes();
        surface
    }

    /// Closes every boundary loop with a fan from the mean of its vertices.
    fn cap_holes(&mut self) {
        let mut edges = directed_edges(&self.triangles);
        edges.sort_unstable();
        // Net use of each edge: a closed surface uses every edge as often in each direction.
        let mut boundary: Vec<(usize, usize, usize)> = Vec::new();
        for group in edges.chunk_by(|a, b| (a.0, a.1) == (b.0, b.1)) {
            let net: i64 = group.iter().map(|e| if e.3 { 1 } else { -1 }).sum();
            let (u, v) = (group[0].0, group[0].1);
            match net {
                0 => {}
                n if n > 0 => boundary.push((u, v, n as usize)),
                n => boundary.push((v, u, n.unsigned_abs() as usize)),
            }
        }
        if boundary.is_empty() {
            return;
        }
        // The boundary of a surface is a closed chain, so each connected piece of it is a
        // closed chain too and its fan cap closes exactly that piece.
        let mut parent: Vec<usize> = (0..self.positions.len()).collect();
        for &(u, v, _) in &boundary {
            let (ru, rv) = (find(&mut parent, u), find(&mut parent, v));
            parent[ru.max(rv)] = ru.min(rv);
        }
        let mut loop_of_root = HashMap::new();
        let mut loops: Vec<Vec<(usize, usize, usize)>> = Vec::new();
        for &edge in &boundary {
            let root = find(&mut parent, edge.0);
            let l = *loop_of_root.entry(root).or_insert_with(|| {
                loops.push(Vec::new());
                loops.len() - 1
            });
            loops[l].push(edge);
        }
        let tolerance = 0.25 / loops.len() as f64;
        for edges in loops {
            let mut corners: Vec<usize> = edges.iter().flat_map(|e| [e.0, e.1]).collect();
            corners.sort_unstable();
            corners.dedup();
            let apex = corners.iter().map(|&v| self.positions[v]).sum::<Vector3<f64>>() / corners.len() as f64;
            let radius = corners.iter().map(|&v| (self.positions[v] - apex).norm()).fold(0.0, f64::max);
            let a = self.positions.len();
            self.positions.push(apex);
            let start = self.triangles.len();
            let mut area = 0.0;
            for (u, v, multiplicity) in edges {
                area +=
                    multiplicity as f64 * (self.positions[v] - apex).cross(&(self.positions[u] - apex)).norm() / 2.0;
                for _ in 0..multiplicity {
                    self.triangles.push([a, v, u]);
                }
            }
            // A flat piece of area A at distance ≥ d subtends at most A / d², so beyond `reach`
            // the cap's |w| ≤ A / (4π (reach − radius)²) = tolerance.
            let reach = radius + (area / (4.0 * std::f64::consts::PI * tolerance)).sqrt();
            self.caps.push(Cap { triangles: start..self.triangles.len(), apex, reach });
        }
    }

    /// Signed volume of the closed surface, in voxels, summed about `reference` for accuracy.
    fn signed_volume(&self, reference: &Vector3<f64>) -> f64 {
        let p = |v: usize| self.positions[v] - reference;
        self.triangles.iter().map(|&[a, b, c]| p(a).dot(&p(b).cross(&p(c)))).sum::<f64>() / 6.0
    }

    /// Winding number at `p` of the triangles `range`.
    fn winding(&self, range: Range<usize>, p: &Vector3<f64>) -> f64 {
        let sum: f64 = self.triangles[range]
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|v| self.positions[v] - p);
                solid_angle(&a, &b, &c)
            })
            .sum();
        sum / (4.0 * std::f64::consts::PI)
    }

    /// Fills row `i` (all voxels with that x index, `ny × nz`, `k` fastest).
    fn fill_row(&self, i: usize, row: &mut [bool], bins: &RowBins, [ny, nz]: [usize; 2], scratch: &mut Scratch) {
        let x = i as f64 + 0.5;
        let crossings = &mut scratch.crossings;
        crossings.clear();
        for &t in bins.row(i) {
            let [a, b, c] = self.triangles[t].map(|v| self.positions[v]);
            let Some(columns) = centre_range(a.y.min(b.y).min(c.y), a.y.max(b.y).max(c.y), ny) else { continue };
            for j in columns {
                if let Some((z, sign)) = crossing(&a, &b, &c, [x, j as f64 + 0.5]) {
                    crossings.push(Crossing { column: j, z, sign });
                }
            }
        }
        crossings.sort_unstable_by(|p, q| p.column.cmp(&q.column).then(p.z.total_cmp(&q.z)));
        scratch.near_caps.clear();
        scratch
            .near_caps
            .extend((0..self.caps.len()).filter(|&c| (self.caps[c].apex.x - x).abs() < self.caps[c].reach));
        scratch.winding.resize(nz, 0);
        scratch.near.resize(nz, None);

        let mut next = 0;
        for (j, column) in row.chunks_exact_mut(nz).enumerate() {
            let start = next;
            while next < scratch.crossings.len() && scratch.crossings[next].column == j {
                next += 1;
            }
            let hits = &scratch.crossings[start..next];
            debug_assert_eq!(hits.iter().map(|h| i32::from(h.sign)).sum::<i32>(), 0, "crossings of a closed surface");
            // Crossing a face that points down (sign −1) from below enters the solid.
            let (mut n, mut h) = (0i32, 0);
            for (k, cell) in column.iter_mut().enumerate() {
                let zc = k as f64 + 0.5;
                while h < hits.len() && hits[h].z < zc {
                    n -= i32::from(hits[h].sign);
                    h += 1;
                }
                scratch.winding[k] = n;
                *cell = n != 0;
            }
            if !scratch.near_caps.is_empty() {
                self.correct_near_caps([x, j as f64 + 0.5], column, scratch);
            }
        }
    }

    /// Subtracts the caps' winding numbers at the centres of one column that are near a cap.
    fn correct_near_caps(&self, [x, y]: [f64; 2], column: &mut [bool], scratch: &mut Scratch) {
        let nz = column.len();
        scratch.touched.clear();
        for &c in &scratch.near_caps {
            let cap = &self.caps[c];
            let (dx, dy) = (x - cap.apex.x, y - cap.apex.y);
            let remaining = cap.reach * cap.reach - dx * dx - dy * dy;
            if remaining <= 0.0 {
                continue;
            }
            let s = remaining.sqrt();
            let Some(ks) = centre_range(cap.apex.z - s, cap.apex.z + s, nz) else { continue };
            for k in ks {
                let w = self.winding(cap.triangles.clone(), &Vector3::new(x, y, k as f64 + 0.5));
                match &mut scratch.near[k] {
                    Some(sum) => *sum += w,
                    slot => {
                        *slot = Some(w);
                        scratch.touched.push(k);
                    }
                }
            }
        }
        for &k in &scratch.touched {
            let near = scratch.near[k].take().unwrap_or(0.0);
            let n = f64::from(scratch.winding[k]);
            let v = (n - near).abs();
            // The far caps change |w| by at most 0.25; only when that could cross 0.5 are all
            // caps summed exactly.
            column[k] = if (v - 0.5).abs() > 0.25 {
                v > 0.5
            } else {
                let p = Vector3::new(x, y, k as f64 + 0.5);
                (n - self.winding(self.num_surface..self.triangles.len(), &p)).abs() > 0.5
            };
        }
    }
}

/// Every triangle edge as `(low vertex, high vertex, triangle, runs low → high)`.
fn directed_edges(triangles: &[[usize; 3]]) -> Vec<(usize, usize, usize, bool)> {
    let mut edges = Vec::with_capacity(3 * triangles.len());
    for (t, tri) in triangles.iter().enumerate() {
        for e in 0..3 {
            let (u, v) = (tri[e], tri[(e + 1) % 3]);
            edges.push((u.min(v), u.max(v), t, u < v));
        }
    }
    edges
}

fn find(parent: &mut [usize], mut v: usize) -> usize {
    while parent[v] != v {
        parent[v] = parent[parent[v]];
        v = parent[v];
    }
    v
}

/// Makes triangles agree across edges shared by exactly two triangles (non-manifold edges
/// are not crossed), keeping in each connected patch the orientation most input triangles
/// have. Returns how many triangles were reversed.
fn orient_consistently(triangles: &mut [[usize; 3]]) -> usize {
    let mut edges = directed_edges(triangles);
    edges.sort_unstable();
    // Up to three neighbours per triangle, with whether the shared edge runs the same way
    // in both (then exactly one of the two must be reversed).
    let mut neighbours = vec![[(usize::MAX, false); 3]; triangles.len()];
    let mut count = vec![0u8; triangles.len()];
    for group in edges.chunk_by(|a, b| (a.0, a.1) == (b.0, b.1)) {
        if let [(_, _, s, ds), (_, _, t, dt)] = *group {
            let same = ds == dt;
            neighbours[s][usize::from(count[s])] = (t, same);
            neighbours[t][usize::from(count[t])] = (s, same);
            count[s] += 1;
            count[t] += 1;
        }
    }
    let mut flip: Vec<Option<bool>> = vec![None; triangles.len()];
    let mut patch = Vec::new();
    let mut reoriented = 0;
    for seed in 0..triangles.len() {
        if flip[seed].is_some() {
            continue;
        }
        flip[seed] = Some(false);
        patch.clear();
        patch.push(seed);
        let mut next = 0;
        while next < patch.len() {
            let t = patch[next];
            next += 1;
            let ft = flip[t] == Some(true);
            for &(n, same) in &neighbours[t][..usize::from(count[t])] {
                // A non-orientable patch (a Möbius strip) gets the first choice made.
                if flip[n].is_none() {
                    flip[n] = Some(ft ^ same);
                    patch.push(n);
                }
            }
        }
        let flipped = patch.iter().filter(|&&t| flip[t] == Some(true)).count();
        let invert = 2 * flipped > patch.len();
        for &t in &patch {
            if (flip[t] == Some(true)) != invert {
                triangles[t].swap(1, 2);
                reoriented += 1;
            }
        }
    }
    reoriented
}

/// Triangles of the closed surface, bucketed by the rows `i` whose centre line `x = i + ½`
/// they may overlap.
struct RowBins {
    start: Vec<usize>,
    triangles: Vec<usize>,
}

impl RowBins {
    fn new(surface: &ClosedSurface, nx: usize) -> Self {
        let range = |t: &[usize; 3]| {
            let [a, b, c] = t.map(|v| surface.positions[v].x);
            centre_range(a.min(b).min(c), a.max(b).max(c), nx)
        };
        let mut start = vec![0; nx + 1];
        for t in &surface.triangles {
            for i in range(t).into_iter().flatten() {
                start[i + 1] += 1;
            }
        }
        for i in 0..nx {
            start[i + 1] += start[i];
        }
        let mut fill = start.clone();
        let mut triangles = vec![0; start[nx]];
        for (n, t) in surface.triangles.iter().enumerate() {
            for i in range(t).into_iter().flatten() {
                triangles[fill[i]] = n;
                fill[i] += 1;
            }
        }
        RowBins { start, triangles }
    }

    fn row(&self, i: usize) -> &[usize] {
        &self.triangles[self.start[i]..self.start[i + 1]]
    }
}

/// Indices `m < n` whose centre `m + ½` may lie in `[lo, hi]`, widened by one so that
/// roundoff in `lo − ½` cannot drop one; the exact tests decide.
fn centre_range(lo: f64, hi: f64, n: usize) -> Option<std::ops::RangeInclusive<usize>> {
    let first = (lo - 0.5).floor().max(0.0);
    let last = (hi - 0.5).ceil().min(n as f64 - 1.0);
    (first <= last).then_some(first as usize..=last as usize)
}

#[derive(Debug, Clone, Copy)]
struct Crossing {
    column: usize,
    z: f64,
    /// +1 where the triangle's normal points up (+z), −1 where it points down.
    sign: i8,
}

/// Per-thread buffers of [`ClosedSurface::fill_row`].
#[derive(Default)]
struct Scratch {
    crossings: Vec<Crossing>,
    winding: Vec<i32>,
    near: Vec<Option<f64>>,
    touched: Vec<usize>,
    near_caps: Vec<usize>,
}

/// Where the vertical ray through `q` crosses triangle `abc`: the height and the sign of the
/// triangle's normal along z, or `None`.
///
/// The ray is perturbed symbolically to `q + (ε, ε²)`, so it never passes exactly through an
/// edge or vertex: of triangles sharing an edge the ray hits, exactly one counts it.
fn crossing(a: &Vector3<f64>, b: &Vector3<f64>, c: &Vector3<f64>, q: [f64; 2]) -> Option<(f64, i8)> {
    let (a2, b2, c2) = ([a.x, a.y], [b.x, b.y], [c.x, c.y]);
    let s = side(a2, b2, q);
    if s == 0 || side(b2, c2, q) != s || side(c2, a2, q) != s {
        return None;
    }
    let cross = |u: [f64; 2], v: [f64; 2]| (u[0] - q[0]) * (v[1] - q[1]) - (u[1] - q[1]) * (v[0] - q[0]);
    let (wa, wb, wc) = (cross(b2, c2), cross(c2, a2), cross(a2, b2));
    let sum = wa + wb + wc;
    let (low, high) = (a.z.min(b.z).min(c.z), a.z.max(b.z).max(c.z));
    let z = (wa * a.z + wb * b.z + wc * c.z) / sum;
    // Near-degenerate projections make the interpolation unreliable; any height on the
    // triangle is then as good (the ray grazes it).
    let z = if z.is_finite() { z.max(low).min(high) } else { (a.z + b.z + c.z) / 3.0 };
    Some((z, s))
}

/// Which side of the directed line `a → b` the perturbed point `q + (ε, ε²)` lies on:
/// +1 left, −1 right, 0 only when `a = b`.
fn side(a: [f64; 2], b: [f64; 2], q: [f64; 2]) -> i8 {
    let d = orient2d(a, b, q);
    // orient2d(a, b, q + δ) = orient2d(a, b, q) + δx (a.y − b.y) + δy (b.x − a.x).
    let tie = if d != 0.0 {
        d
    } else if a[1] != b[1] {
        a[1] - b[1]
    } else {
        b[0] - a[0]
    };
    if tie > 0.0 {
        1
    } else if tie < 0.0 {
        -1
    } else {
        0
    }
}

/// A value with the exact sign of `(b − a) × (c − a)` (positive when `a, b, c` turn
/// counter-clockwise), after Shewchuk's adaptive `orient2d`.
fn orient2d(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> f64 {
    const EPS: f64 = f64::EPSILON / 2.0;
    const ERROR_BOUND: f64 = (3.0 + 16.0 * EPS) * EPS;
    let left = (a[0] - c[0]) * (b[1] - c[1]);
    let right = (a[1] - c[1]) * (b[0] - c[0]);
    let det = left - right;
    let magnitude = if left > 0.0 && right > 0.0 {
        left + right
    } else if left < 0.0 && right < 0.0 {
        -left - right
    } else {
        // Opposite signs or a zero product: the subtraction cannot change the sign.
        return det;
    };
    if det.abs() >= ERROR_BOUND * magnitude {
        return det;
    }
    // Exactly: a × b + b × c + c × a, as twelve exactly represented products' parts.
    let mut terms = [0.0; 12];
    let products = [(a[0], b[1]), (b[0], c[1]), (c[0], a[1]), (-a[1], b[0]), (-b[1], c[0]), (-c[1], a[0])];
    for (n, (x, y)) in products.into_iter().enumerate() {
        let p = x * y;
        terms[2 * n] = p;
        terms[2 * n + 1] = x.mul_add(y, -p);
    }
    exact_sum_sign(&terms)
}

/// A value with the exact sign of the sum of `terms`, via an error-free expansion
/// (Shewchuk's grow-expansion with zero elimination; the largest component has the sign).
fn exact_sum_sign(terms: &[f64; 12]) -> f64 {
    let mut expansion = [0.0; 12];
    let mut len = 0;
    for &term in terms {
        let mut q = term;
        let mut kept = 0;
        for i in 0..len {
            let sum = q + expansion[i];
            let virtual_q = sum - expansion[i];
            let error = (expansion[i] - (sum - virtual_q)) + (q - virtual_q);
            q = sum;
            if error != 0.0 {
                expansion[kept] = error;
                kept += 1;
            }
        }
        if q != 0.0 {
            expansion[kept] = q;
            kept += 1;
        }
        len = kept;
    }
    if len == 0 {
        0.0
    } else {
        expansion[len - 1]
    }
}

/// Signed solid angle of triangle `abc` seen from the origin (Van Oosterom & Strackee 1983).
fn solid_angle(a: &Vector3<f64>, b: &Vector3<f64>, c: &Vector3<f64>) -> f64 {
    let (la, lb, lc) = (a.norm(), b.norm(), c.norm());
    let det = a.dot(&b.cross(c));
    let denominator = la * lb * lc + a.dot(b) * lc + b.dot(c) * la + c.dot(a) * lb;
    2.0 * det.atan2(denominator)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::path::PathBuf;
    use std::time::Instant;

    type Surface = (Vec<Vector3<f64>>, Vec<[usize; 3]>);

    /// The unit cube `[0, 1]³`, outward, two triangles per face.
    fn cube() -> Surface {
        let vertices = (0..8).map(|v| Vector3::new((v & 1) as f64, ((v >> 1) & 1) as f64, (v >> 2) as f64)).collect();
        let triangles = vec![
            [0, 2, 3],
            [0, 3, 1],
            [4, 5, 7],
            [4, 7, 6],
            [0, 1, 5],
            [0, 5, 4],
            [2, 6, 7],
            [2, 7, 3],
            [0, 4, 6],
            [0, 6, 2],
            [1, 3, 7],
            [1, 7, 5],
        ];
        (vertices, triangles)
    }

    /// The unit sphere as an icosahedron subdivided `levels` times (20·4^levels triangles).
    fn icosphere(levels: usize) -> Surface {
        let t = (1.0 + 5f64.sqrt()) / 2.0;
        let mut vertices: Vec<Vector3<f64>> = [
            [-1.0, t, 0.0],
            [1.0, t, 0.0],
            [-1.0, -t, 0.0],
            [1.0, -t, 0.0],
            [0.0, -1.0, t],
            [0.0, 1.0, t],
            [0.0, -1.0, -t],
            [0.0, 1.0, -t],
            [t, 0.0, -1.0],
            [t, 0.0, 1.0],
            [-t, 0.0, -1.0],
            [-t, 0.0, 1.0],
        ]
        .iter()
        .map(|p| Vector3::from(*p).normalize())
        .collect();
        let mut triangles = vec![
            [0, 11, 5],
            [0, 5, 1],
            [0, 1, 7],
            [0, 7, 10],
            [0, 10, 11],
            [1, 5, 9],
            [5, 11, 4],
            [11, 10, 2],
            [10, 7, 6],
            [7, 1, 8],
            [3, 9, 4],
            [3, 4, 2],
            [3, 2, 6],
            [3, 6, 8],
            [3, 8, 9],
            [4, 9, 5],
            [2, 4, 11],
            [6, 2, 10],
            [8, 6, 7],
            [9, 8, 1],
        ];
        for _ in 0..levels {
            let mut midpoint = HashMap::new();
            let mut split = |a: usize, b: usize, vertices: &mut Vec<Vector3<f64>>| {
                *midpoint.entry((a.min(b), a.max(b))).or_insert_with(|| {
                    vertices.push(((vertices[a] + vertices[b]) / 2.0).normalize());
                    vertices.len() - 1
                })
            };
            let mut finer = Vec::with_capacity(4 * triangles.len());
            for [a, b, c] in triangles {
                let (ab, bc, ca) = (split(a, b, &mut vertices), split(b, c, &mut vertices), split(c, a, &mut vertices));
                finer.extend([[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
            }
            triangles = finer;
        }
        (vertices, triangles)
    }

    /// Centres of `grid` at which `inside` holds, counted independently of the voxelizer.
    fn count_centres(grid: &VoxelGrid, inside: impl Fn(&Vector3<f64>) -> bool) -> usize {
        let [nx, ny, nz] = grid.dims;
        let mut n = 0;
        for i in 0..nx {
            for j in 0..ny {
                for k in 0..nz {
                    let p =
                        grid.origin + Vector3::new(i as f64 + 0.5, j as f64 + 0.5, k as f64 + 0.5) * grid.voxel_size;
                    n += usize::from(inside(&p));
                }
            }
        }
        n
    }

    fn in_unit_cube(p: &Vector3<f64>) -> bool {
        p.iter().all(|&c| c > 0.0 && c < 1.0)
    }

    #[test]
    fn enclosed_volume_of_cube_and_sphere() {
        let (v, t) = cube();
        assert!((enclosed_volume(&v, &t) - 1.0).abs() < 1e-15);
        let inverted: Vec<_> = t.iter().map(|&[a, b, c]| [a, c, b]).collect();
        assert!((enclosed_volume(&v, &inverted) + 1.0).abs() < 1e-15);
        // Translation does not change the volume of a closed surface.
        let shifted: Vec<_> = v.iter().map(|p| p + Vector3::new(10.0, -20.0, 30.0)).collect();
        assert!((enclosed_volume(&shifted, &t) - 1.0).abs() < 1e-12);
        // An icosphere's volume approaches 4π/3 from below.
        let (v, t) = icosphere(4);
        let volume = enclosed_volume(&v, &t);
        assert!(volume < 4.0 * std::f64::consts::PI / 3.0 && volume > 0.995 * 4.0 * std::f64::consts::PI / 3.0);
        assert!(enclosed_volume(&v, &[[0, 1, 99_999]]).is_nan());
    }

    #[test]
    fn winding_number_of_cube() {
        let (v, t) = cube();
        assert!((winding_number(&v, &t, &Vector3::new(0.3, 0.6, 0.2)) - 1.0).abs() < 1e-12);
        assert!(winding_number(&v, &t, &Vector3::new(1.3, 0.6, 0.2)).abs() < 1e-12);
        // Half of the bottom face seen from just below its centre, from the side its normal
        // points to: half a hemisphere, negative.
        let w = winding_number(&v, &t[..1], &Vector3::new(0.5, 0.5, -1e-9));
        assert!((w + 0.25).abs() < 1e-6, "{w}");
    }

    #[test]
    fn unit_cube_gives_exact_voxel_counts() {
        let (v, t) = cube();
        for (resolution, dims, count) in [
            (VoxelResolution::Size(0.25), [6, 6, 6], 64),
            (VoxelResolution::Size(0.3), [6, 6, 6], 64),
            (VoxelResolution::Size(0.4), [5, 5, 5], 27),
            (VoxelResolution::Size(0.1), [12, 12, 12], 1000),
            (VoxelResolution::Size(2.0), [3, 3, 3], 1),
            (VoxelResolution::AlongLongest(7), [9, 9, 9], 343),
            (VoxelResolution::AlongLongest(40), [42, 42, 42], 64_000),
            (VoxelResolution::Size(1.0 / 48.0), [50, 50, 50], 110_592),
            (VoxelResolution::Size(0.0377), [29, 29, 29], 19_683),
        ] {
            let vox = voxelize(&v, &t, resolution).unwrap();
            assert_eq!(vox.grid.dims, dims, "{resolution:?}");
            assert_eq!(vox.grid.count_occupied(), count, "{resolution:?}");
            assert_eq!(count_centres(&vox.grid, in_unit_cube), count, "{resolution:?}");
            assert_eq!((vox.holes, vox.reoriented_triangles), (0, 0));
            assert!((vox.surface_volume - 1.0).abs() < 1e-12);
            let h = vox.grid.voxel_size;
            assert!((vox.voxel_volume - count as f64 * h * h * h).abs() < 1e-12);
            assert!((vox.relative_volume_error - (vox.voxel_volume - 1.0)).abs() < 1e-12);
            // The outer layer is padding.
            let [nx, ny, nz] = vox.grid.dims;
            for i in 0..nx {
                for j in 0..ny {
                    for k in 0..nz {
                        if [i, j, k].iter().zip(vox.grid.dims).any(|(&m, n)| m == 0 || m == n - 1) {
                            assert!(!vox.grid.get(i, j, k));
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn box_off_the_origin_with_odd_extents() {
        let (v, t) = cube();
        let (scale, shift) = (Vector3::new(2.0, 1.0, 1.5), Vector3::new(1.0, 0.0, -1.0));
        let moved: Vec<_> = v.iter().map(|p| p.component_mul(&scale) + shift).collect();
        let vox = voxelize(&moved, &t, VoxelResolution::Size(0.25)).unwrap();
        assert_eq!(vox.grid.dims, [10, 6, 8]);
        assert_eq!(vox.grid.count_occupied(), 8 * 4 * 6);
        assert!((vox.grid.origin - Vector3::new(0.75, -0.25, -1.25)).norm() < 1e-12);
        assert!((vox.surface_volume - 3.0).abs() < 1e-12);
    }

    #[test]
    fn sphere_volume_converges() {
        let (v, t) = icosphere(4);
        let coarse = voxelize(&v, &t, VoxelResolution::AlongLongest(40)).unwrap();
        let fine = voxelize(&v, &t, VoxelResolution::AlongLongest(80)).unwrap();
        let exact = enclosed_volume(&v, &t);
        assert!((coarse.surface_volume - exact).abs() < 1e-12);
        eprintln!("sphere: error {:e} at 40, {:e} at 80", coarse.relative_volume_error, fine.relative_volume_error);
        assert!(coarse.relative_volume_error.abs() < 0.02);
        assert!(fine.relative_volume_error.abs() < coarse.relative_volume_error.abs());
        // Every centre agrees with the brute-force winding number.
        let brute = count_centres(&coarse.grid, |p| winding_number(&v, &t, p).abs() > 0.5);
        assert_eq!(coarse.grid.count_occupied(), brute);
    }

    #[test]
    fn holes_flips_and_inversion_keep_the_solid() {
        let (v, t) = cube();
        let resolution = VoxelResolution::AlongLongest(20);
        let closed = voxelize(&v, &t, resolution).unwrap().grid;
        assert_eq!(closed.count_occupied(), 8000);

        let mut holed = t.clone();
        holed.remove(5);
        let vox = voxelize(&v, &holed, resolution).unwrap();
        assert_eq!((vox.holes, vox.reoriented_triangles), (1, 0));
        assert!(vox.grid.count_occupied() as f64 >= 0.99 * 8000.0);
        assert_eq!(vox.grid, closed);
        assert!((vox.surface_volume - 1.0).abs() < 1e-12, "the cap fills the missing triangle");

        // A whole face missing leaves an open box; the cap closes it.
        let open_box: Vec<_> = t[2..].to_vec();
        let vox = voxelize(&v, &open_box, resolution).unwrap();
        assert_eq!(vox.holes, 1);
        assert_eq!(vox.grid, closed);

        for flipped in [0, 3, 11] {
            let mut bad = t.clone();
            bad[flipped].swap(0, 1);
            let vox = voxelize(&v, &bad, resolution).unwrap();
            assert_eq!((vox.holes, vox.reoriented_triangles), (0, 1), "triangle {flipped}");
            assert_eq!(vox.grid, closed);
            assert!((vox.surface_volume - 1.0).abs() < 1e-12);
        }

        let inverted: Vec<_> = t.iter().map(|&[a, b, c]| [a, c, b]).collect();
        let vox = voxelize(&v, &inverted, resolution).unwrap();
        assert_eq!((vox.holes, vox.reoriented_triangles), (0, 0));
        assert_eq!(vox.grid, closed);
        assert!((vox.surface_volume - 1.0).abs() < 1e-12);

        // A hole and a flip together.
        let mut both = holed.clone();
        both[7].swap(1, 2);
        let vox = voxelize(&v, &both, resolution).unwrap();
        assert_eq!((vox.holes, vox.reoriented_triangles), (1, 1));
        assert_eq!(vox.grid, closed);
    }

    #[test]
    fn holed_flipped_sphere_matches_brute_force_winding_number() {
        let (v, t) = icosphere(2);
        let holed: Vec<_> = t.iter().enumerate().filter(|(n, _)| ![7, 101, 250].contains(n)).map(|(_, t)| *t).collect();
        let mut flipped = holed.clone();
        for n in [3, 40, 41, 42, 200] {
            flipped[n].swap(0, 2);
        }
        let vox = voxelize(&v, &flipped, VoxelResolution::AlongLongest(24)).unwrap();
        assert_eq!((vox.holes, vox.reoriented_triangles), (3, 5));
        let g = &vox.grid;
        let mut near_half = 0;
        for i in 0..g.dims[0] {
            for j in 0..g.dims[1] {
                for k in 0..g.dims[2] {
                    let p = g.origin + Vector3::new(i as f64 + 0.5, j as f64 + 0.5, k as f64 + 0.5) * g.voxel_size;
                    let w = winding_number(&v, &holed, &p);
                    if (w.abs() - 0.5).abs() < 1e-9 {
                        near_half += 1;
                    } else {
                        assert_eq!(g.get(i, j, k), w.abs() > 0.5, "voxel ({i}, {j}, {k}), w = {w}");
                    }
                }
            }
        }
        assert_eq!(near_half, 0);
        assert!(vox.relative_volume_error.abs() < 0.05, "{}", vox.relative_volume_error);
    }

    #[test]
    fn triangle_soup_welds_like_an_indexed_mesh() {
        let (v, t) = icosphere(2);
        let soup_vertices: Vec<_> = t.iter().flat_map(|tri| tri.map(|i| v[i])).collect();
        let soup: Vec<_> = (0..t.len()).map(|n| [3 * n, 3 * n + 1, 3 * n + 2]).collect();
        let resolution = VoxelResolution::AlongLongest(30);
        let indexed = voxelize(&v, &t, resolution).unwrap();
        let welded = voxelize(&soup_vertices, &soup, resolution).unwrap();
        assert_eq!(welded, indexed);
        assert_eq!(welded.holes, 0);
    }

    #[test]
    fn result_does_not_depend_on_thread_count() {
        let (v, t) = icosphere(3);
        let mut holed = t.clone();
        holed.truncate(t.len() - 2);
        let resolution = VoxelResolution::AlongLongest(50);
        let parallel = voxelize(&v, &holed, resolution).unwrap();
        let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
        let serial = pool.install(|| voxelize(&v, &holed, resolution)).unwrap();
        assert_eq!(parallel, serial);
        assert!(parallel.holes >= 1);
    }

    #[test]
    fn degenerate_input_gives_typed_errors() {
        let (v, t) = cube();
        let res = VoxelResolution::Size(0.1);
        assert_eq!(voxelize(&v, &[], res).unwrap_err(), MeshError::EmptySurface { vertices: 8, triangles: 0 });
        let mut bad = t.clone();
        bad[4][2] = 8;
        assert_eq!(
            voxelize(&v, &bad, res).unwrap_err(),
            MeshError::TriangleIndexOutOfRange { triangle: 4, index: 8, num_vertices: 8 }
        );
        let mut nan = v.clone();
        nan[6].z = f64::NAN;
        assert!(matches!(voxelize(&nan, &t, res), Err(MeshError::NonFiniteCoordinate { vertex: 6, .. })));
        let mut inf = v.clone();
        inf[1].x = f64::INFINITY;
        assert!(matches!(voxelize(&inf, &t, res), Err(MeshError::NonFiniteCoordinate { vertex: 1, .. })));
        // A flat square (both sides) has a zero-height bounding box.
        let flat = [[0, 1, 3], [0, 3, 2], [0, 3, 1], [0, 2, 3]];
        let err = voxelize(&v, &flat, res).unwrap_err();
        assert_eq!(err, MeshError::DegenerateBoundingBox { min: [0.0; 3], max: [1.0, 1.0, 0.0] });
        assert!(err.to_string().contains("zero or non-finite size"), "{err}");
        let huge = [Vector3::repeat(-1e308), Vector3::new(1e308, 0.0, 0.0), Vector3::new(0.0, 1e308, 1e308)];
        assert!(matches!(voxelize(&huge, &[[0, 1, 2]], res), Err(MeshError::DegenerateBoundingBox { .. })));
        for resolution in [
            VoxelResolution::Size(0.0),
            VoxelResolution::Size(-1.0),
            VoxelResolution::Size(f64::NAN),
            VoxelResolution::Size(f64::INFINITY),
            VoxelResolution::AlongLongest(0),
        ] {
            let err = voxelize(&v, &t, resolution).unwrap_err();
            assert!(matches!(err, MeshError::InvalidResolution { .. }), "{resolution:?}");
            assert!(err.to_string().contains("invalid voxel resolution"), "{err}");
        }
        // 1292³ voxels is just over 2³¹. `.err()`: a grid this large must not be printed.
        for resolution in [VoxelResolution::Size(1.0 / 1290.0), VoxelResolution::AlongLongest(usize::MAX)] {
            let err = voxelize(&v, &t, resolution).err();
            assert!(matches!(err, Some(MeshError::TooManyVoxels { limit: MAX_VOXELS, .. })), "{err:?}");
        }
        let err = voxelize(&v, &t, VoxelResolution::Size(f64::MIN_POSITIVE)).err();
        assert!(matches!(err, Some(MeshError::TooManyVoxels { requested, .. }) if requested.is_infinite()), "{err:?}");
        // One tilted triangle: capping it closes nothing.
        let sheet = [Vector3::zeros(), Vector3::new(1.0, 0.0, 0.5), Vector3::new(0.0, 1.0, 0.7)];
        let err = voxelize(&sheet, &[[0, 1, 2]], res).unwrap_err();
        assert!(matches!(err, MeshError::NoEnclosedVolume { .. }), "{err:?}");
        // Degenerate triangles are dropped, not fatal.
        let mut with_slivers = t.clone();
        with_slivers.extend([[0, 0, 1], [2, 5, 2]]);
        assert_eq!(voxelize(&v, &with_slivers, res).unwrap().grid.count_occupied(), 1000);
        let mut only_degenerate = v.clone();
        only_degenerate.push(v[0]);
        let err = voxelize(&only_degenerate, &[[0, 8, 1], [3, 7, 7]], res).unwrap_err();
        assert!(matches!(err, MeshError::NoEnclosedVolume { volume } if volume == 0.0), "{err:?}");
    }

    #[test]
    fn exact_orientation_breaks_near_ties() {
        // Points on a line far from the origin: the naive determinant has the wrong sign or 0.
        let a = [0.5, 0.5];
        let b = [12.0, 12.0];
        let c = [24.0, 24.0];
        assert_eq!(orient2d(a, b, c), 0.0);
        // One ulp off the line y = x; the naive determinant rounds to 0 here.
        let left = [0.5, 0.5 + f64::EPSILON / 2.0];
        let right = [0.5 + f64::EPSILON / 2.0, 0.5];
        assert_eq!((left[0] - c[0]) * (b[1] - c[1]) - (left[1] - c[1]) * (b[0] - c[0]), 0.0);
        assert!(orient2d(left, b, c) > 0.0);
        assert!(orient2d(right, b, c) < 0.0);
        assert!(orient2d(b, c, left) > 0.0 && orient2d(c, left, b) > 0.0);
        assert_eq!(exact_sum_sign(&[1e300, 1.0, -1e300, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -0.5]), 0.5);
        // On an edge the perturbation puts the point on exactly one side.
        assert_eq!(side([0.0, 0.0], [1.0, 1.0], [0.5, 0.5]), -side([1.0, 1.0], [0.0, 0.0], [0.5, 0.5]));
        assert_eq!(side([0.0, 0.0], [0.0, 0.0], [0.5, 0.5]), 0);
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(48))]
        /// Noisy (self-intersecting) spheres with holes: every centre agrees with the
        /// brute-force generalized winding number.
        #[test]
        fn matches_brute_force_on_noisy_holed_spheres(
            noise in proptest::collection::vec(-0.35f64..0.35, 42 * 3),
            removed in proptest::collection::btree_set(0usize..80, 0..4),
            n in 6usize..14,
        ) {
            let (mut v, t) = icosphere(1);
            for (p, d) in v.iter_mut().zip(noise.chunks_exact(3)) {
                *p += Vector3::new(d[0], d[1], d[2]);
            }
            let holed: Vec<_> = t.iter().enumerate().filter(|(m, _)| !removed.contains(m)).map(|(_, t)| *t).collect();
            let vox = voxelize(&v, &holed, VoxelResolution::AlongLongest(n)).unwrap();
            prop_assert_eq!(vox.reoriented_triangles, 0);
            let g = &vox.grid;
            for i in 0..g.dims[0] {
                for j in 0..g.dims[1] {
                    for k in 0..g.dims[2] {
                        let p = g.origin + Vector3::new(i as f64 + 0.5, j as f64 + 0.5, k as f64 + 0.5) * g.voxel_size;
                        let w = winding_number(&v, &holed, &p);
                        if (w.abs() - 0.5).abs() > 1e-9 {
                            prop_assert_eq!(g.get(i, j, k), w.abs() > 0.5, "voxel ({}, {}, {}), w = {}", i, j, k, w);
                        }
                    }
                }
            }
        }
    }

    /// The repository's `data/meshes`; a checkout without it fails rather than passing untested.
    fn test_meshes() -> PathBuf {
        let dir = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../data/meshes"));
        assert!(dir.is_dir(), "test data missing: {}", dir.display());
        dir
    }

    /// Reads a binary or ASCII STL file and welds vertices by exact position.
    fn read_stl(path: &std::path::Path) -> Surface {
        let bytes = std::fs::read(path).unwrap();
        let mut corners: Vec<[f64; 3]> = Vec::new();
        let count = bytes.get(80..84).map(|c| u32::from_le_bytes(c.try_into().unwrap()) as usize);
        if count.is_some_and(|n| bytes.len() == 84 + 50 * n) {
            for record in bytes[84..].chunks_exact(50) {
                for corner in record[12..48].chunks_exact(12) {
                    let c = |o: usize| f64::from(f32::from_le_bytes(corner[o..o + 4].try_into().unwrap()));
                    corners.push([c(0), c(4), c(8)]);
                }
            }
        } else {
            for line in std::str::from_utf8(&bytes).unwrap().lines() {
                let mut words = line.split_whitespace();
                if words.next() == Some("vertex") {
                    let xyz: Vec<f64> = words.map(|w| w.parse().unwrap()).collect();
                    corners.push([xyz[0], xyz[1], xyz[2]]);
                }
            }
        }
        assert_eq!(corners.len() % 3, 0);
        let mut index = HashMap::new();
        let mut vertices = Vec::new();
        let ids: Vec<usize> = corners
            .iter()
            .map(|c| {
                *index.entry(c.map(f64::to_bits)).or_insert_with(|| {
                    vertices.push(Vector3::from(*c));
                    vertices.len() - 1
                })
            })
            .collect();
        let triangles = ids.chunks_exact(3).map(|t| [t[0], t[1], t[2]]).collect();
        (vertices, triangles)
    }

    #[test]
    fn real_stl_volumes() {
        let data = test_meshes();
        for (name, triangles, volume) in [
            ("spot", 5856, 141.67079),
            ("bunny", 13828, 72404.824),
            ("frame", 96, 3136.0),
            ("rect_hole", 144, 1.2878553),
            ("cube", 12, 42031452.0),
        ] {
            let (v, t) = read_stl(&data.join(format!("stl/{name}.stl")));
            assert_eq!(t.len(), triangles, "{name}");
            let found = enclosed_volume(&v, &t);
            assert!(((found - volume) / volume).abs() < 1e-5, "{name}: {found}");
        }
    }

    #[test]
    fn real_stl_voxelizations() {
        let data = test_meshes();
        let (v, t) = read_stl(&data.join("stl/spot.stl"));
        let coarse = voxelize(&v, &t, VoxelResolution::AlongLongest(64)).unwrap();
        let fine = voxelize(&v, &t, VoxelResolution::AlongLongest(128)).unwrap();
        eprintln!("spot: error {:e} at 64, {:e} at 128", coarse.relative_volume_error, fine.relative_volume_error);
        assert_eq!((coarse.holes, coarse.reoriented_triangles), (0, 0));
        assert!(((coarse.surface_volume - 141.67079) / 141.67079).abs() < 1e-5);
        assert_eq!(coarse.grid.dims[2], 66, "z is spot's longest side");
        assert!(fine.relative_volume_error.abs() < coarse.relative_volume_error.abs());
        assert!(coarse.relative_volume_error.abs() < 3e-3);
        // frame.stl is axis-aligned with integer corners, 26 wide: 1-unit voxels are exact.
        for (name, n, tolerance) in
            [("bunny", 64, 5e-3), ("frame", 26, 1e-12), ("rect_hole", 100, 5e-3), ("cube", 40, 1e-3)]
        {
            let (v, t) = read_stl(&data.join(format!("stl/{name}.stl")));
            let vox = voxelize(&v, &t, VoxelResolution::AlongLongest(n)).unwrap();
            eprintln!("{name}: dims {:?}, error {:e}", vox.grid.dims, vox.relative_volume_error);
            assert_eq!((vox.holes, vox.reoriented_triangles), (0, 0), "{name}");
            assert!(vox.relative_volume_error.abs() < tolerance, "{name}: {}", vox.relative_volume_error);
        }
    }

    /// Wall time of voxelizing the real models; run with
    /// `cargo test -p tetfem-mesh --release -- --ignored timing_report --nocapture`.
    #[test]
    #[ignore = "timing report, run by hand in release mode"]
    fn timing_report() {
        let data = test_meshes();
        for name in ["spot", "bunny"] {
            let (v, t) = read_stl(&data.join(format!("stl/{name}.stl")));
            for n in [100, 200] {
                let start = Instant::now();
                let vox = voxelize(&v, &t, VoxelResolution::AlongLongest(n)).unwrap();
                let seconds = start.elapsed().as_secs_f64();
                eprintln!(
                    "{name} ({} triangles) at {n}: {:?} = {} centres, {} occupied, error {:+.3e}, {:.1} ms on {} threads",
                    t.len(),
                    vox.grid.dims,
                    vox.grid.occupied.len(),
                    vox.grid.count_occupied(),
                    vox.relative_volume_error,
                    seconds * 1e3,
                    rayon::current_num_threads()
                );
            }
        }
    }
}
