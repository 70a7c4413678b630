//! Closed and open triangle surfaces: [`TriangleSurface`], with exact vertex welding
//! ([`VertexWelder`]), orientation checks and repair, enclosed volume, generalized winding
//! number and exact self-intersection tests.

mod intersect;
pub(crate) mod predicates;
#[cfg(test)]
mod tests;

use crate::MeshError;
use nalgebra::Vector3;
use std::collections::HashMap;

/// Merges points at exactly equal positions into one vertex, numbered in the order first seen.
///
/// Positions weld only when their coordinates are equal as numbers: `-0.0` and `0.0` weld, two
/// positions one unit in the last place apart do not. There is no tolerance, so welding never
/// merges distinct vertices of a fine mesh, and an STL file's facets weld into the indexed
/// surface they were written from.
#[derive(Debug, Clone, Default)]
pub struct VertexWelder {
    index: HashMap<[u64; 3], usize>,
    vertices: Vec<Vector3<f64>>,
}

impl VertexWelder {
    /// An empty welder.
    pub fn new() -> Self {
        Self::default()
    }

    /// The index of the vertex at `p`, a new one if no vertex is there yet.
    pub fn insert(&mut self, p: Vector3<f64>) -> usize {
        // Adding 0.0 turns -0.0 into +0.0, so the two zeros (equal positions with different bits) weld.
        let key = [p.x + 0.0, p.y + 0.0, p.z + 0.0].map(f64::to_bits);
        let vertices = &mut self.vertices;
        *self.index.entry(key).or_insert_with(|| {
            vertices.push(p);
            vertices.len() - 1
        })
    }

    /// The distinct positions so far.
    pub fn vertices(&self) -> &[Vector3<f64>] {
        &self.vertices
    }

    /// The distinct positions, in the order first seen.
    pub fn into_vertices(self) -> Vec<Vector3<f64>> {
        self.vertices
    }
}

/// What keeps a triangle surface from being a closed, consistently oriented, non-self-intersecting
/// surface. Vertices are named by the caller's (first) vertex index at their position, triangles by
/// their index in the caller's list.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SurfaceDefect {
    /// Edges used by one triangle only.
    #[error(
        "the surface is open: {} belong to one triangle only, e.g. edge ({}, {}) of triangle {triangle}",
        edges_count(*count), edge[0], edge[1]
    )]
    Open {
        /// How many such edges.
        count: usize,
        /// The first one.
        edge: [usize; 2],
        /// Its triangle.
        triangle: usize,
    },
    /// Edges used by more than two triangles.
    #[error(
        "the surface is not manifold: {} shared by more than two triangles, e.g. edge ({}, {}) by triangles {}",
        edges_count(*count), edge[0], edge[1], list(triangles)
    )]
    NonManifold {
        /// How many such edges.
        count: usize,
        /// The first one.
        edge: [usize; 2],
        /// The triangles sharing it.
        triangles: Vec<usize>,
    },
    /// Edges along which both triangles run the same way: one of them is flipped.
    #[error(
        "the surface is inconsistently oriented: along {} both triangles run the same way, e.g. triangles {} \
         along edge ({}, {}) (a flipped facet, or a self-overlapping surface)",
        edges_count(*count), list(triangles), edge[0], edge[1]
    )]
    Inconsistent {
        /// How many such edges.
        count: usize,
        /// The first one.
        edge: [usize; 2],
        /// Its two triangles.
        triangles: [usize; 2],
    },
    /// A triangle whose corners are collinear (exactly).
    #[error("triangle {triangle} is degenerate: its corners (vertices {}, {}, {}) are collinear", vertices[0], vertices[1], vertices[2])]
    Degenerate {
        /// The first such triangle.
        triangle: usize,
        /// Its corners.
        vertices: [usize; 3],
    },
    /// Two triangles that meet other than along their shared edge or at their shared vertex.
    #[error(
        "the surface intersects itself: triangles {} and {} cross or touch ({pairs} such pairs in all)",
        triangles[0], triangles[1]
    )]
    SelfIntersecting {
        /// The first such pair, lower index first.
        triangles: [usize; 2],
        /// How many such pairs.
        pairs: usize,
    },
}

/// "1 edge", "3 edges".
fn edges_count(n: usize) -> String {
    format!("{n} edge{}", if n == 1 { "" } else { "s" })
}

fn list(items: &[usize]) -> String {
    items.iter().map(usize::to_string).collect::<Vec<_>>().join(", ")
}

/// A triangle surface with vertices at equal positions merged ([`VertexWelder`]) and vertices no
/// triangle uses left out.
///
/// # Example
/// ```
/// use tetfem_mesh::{TriangleSurface, Vector3};
/// // The corner tetrahedron of the unit cube as a triangle soup, triangles facing outward.
/// let [o, x, y, z] = [Vector3::zeros(), Vector3::x(), Vector3::y(), Vector3::z()];
/// let soup = [[o, y, x], [o, x, z], [o, z, y], [x, y, z]];
/// let mut surface = TriangleSurface::from_soup(&soup);
/// assert_eq!(surface.vertices().len(), 4);
/// assert_eq!(surface.check_closed_consistent(), Ok(()));
/// assert_eq!(surface.enclosed_volume(), 1.0 / 6.0);
/// assert!((surface.winding_number(&Vector3::repeat(0.1)) - 1.0).abs() < 1e-12);
/// // Flip one triangle: the check names it, the repair turns it back.
/// surface.flip_triangle(3);
/// assert!(surface.check_closed_consistent().is_err());
/// assert_eq!(surface.orient_consistently(), 1);
/// assert_eq!(surface.enclosed_volume(), 1.0 / 6.0);
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct TriangleSurface {
    vertices: Vec<Vector3<f64>>,
    /// For each vertex, the caller's first vertex index at its position (for messages).
    original: Vec<usize>,
    triangles: Vec<[usize; 3]>,
}

impl TriangleSurface {
    /// Welds the vertices that `triangles` use by exact position, numbering them in the order the
    /// triangles first use them. Every triangle is kept, in order, including those whose corners
    /// weld together ([`Self::collapsed_triangles`]).
    ///
    /// # Errors
    /// [`MeshError::EmptySurface`] without triangles, [`MeshError::TriangleIndexOutOfRange`] for an
    /// index past `vertices`.
    pub fn weld(vertices: &[Vector3<f64>], triangles: &[[usize; 3]]) -> Result<Self, MeshError> {
        if triangles.is_empty() {
            return Err(MeshError::EmptySurface { vertices: vertices.len(), triangles: 0 });
        }
        let n = vertices.len();
        for (t, triangle) in triangles.iter().enumerate() {
            if let Some(&index) = triangle.iter().find(|&&v| v >= n) {
                return Err(MeshError::TriangleIndexOutOfRange { triangle: t, index, num_vertices: n });
            }
        }
        let mut welder = VertexWelder::new();
        let mut welded = vec![usize::MAX; n];
        let mut original = Vec::new();
        let triangles = triangles
            .iter()
            .map(|triangle| {
                triangle.map(|v| {
                    if welded[v] == usize::MAX {
                        welded[v] = welder.insert(vertices[v]);
                        if welded[v] == original.len() {
                            original.push(v);
                        }
                    }
                    welded[v]
                })
            })
            .collect();
        Ok(TriangleSurface { vertices: welder.into_vertices(), original, triangles })
    }

    /// Welds a triangle soup, three corner positions per triangle.
    pub fn from_soup(soup: &[[Vector3<f64>; 3]]) -> Self {
        let vertices: Vec<Vector3<f64>> = soup.iter().flatten().copied().collect();
        let triangles: Vec<[usize; 3]> = (0..soup.len()).map(|t| [3 * t, 3 * t + 1, 3 * t + 2]).collect();
        match Self::weld(&vertices, &triangles) {
            Ok(surface) => surface,
            // Only an empty soup fails, and it welds into an empty surface.
            Err(_) => TriangleSurface { vertices: Vec::new(), original: Vec::new(), triangles: Vec::new() },
        }
    }

    /// The distinct vertex positions.
    pub fn vertices(&self) -> &[Vector3<f64>] {
        &self.vertices
    }

    /// The triangles, indexing [`Self::vertices`].
    pub fn triangles(&self) -> &[[usize; 3]] {
        &self.triangles
    }

    /// The caller's first vertex index at the position of vertex `v`.
    ///
    /// # Panics
    /// If `v` is not a vertex of the surface.
    pub fn original_vertex(&self, v: usize) -> usize {
        self.original[v]
    }

    /// Vertices and triangles.
    pub fn into_parts(self) -> (Vec<Vector3<f64>>, Vec<[usize; 3]>) {
        (self.vertices, self.triangles)
    }

    /// Moves every vertex by `f` (a change of units or coordinates); the caller keeps distinct
    /// positions distinct.
    pub fn map_vertices(&mut self, f: impl Fn(&Vector3<f64>) -> Vector3<f64>) {
        for p in &mut self.vertices {
            *p = f(p);
        }
    }

    /// Indices of the triangles with two corners on one vertex (no area, no edges).
    pub fn collapsed_triangles(&self) -> impl Iterator<Item = usize> + '_ {
        self.triangles.iter().enumerate().filter(|(_, &[a, b, c])| a == b || b == c || c == a).map(|(t, _)| t)
    }

    /// Drops the collapsed triangles ([`Self::collapsed_triangles`]), keeping the others in order;
    /// returns how many were dropped.
    pub fn remove_collapsed(&mut self) -> usize {
        let before = self.triangles.len();
        self.triangles.retain(|&[a, b, c]| a != b && b != c && c != a);
        before - self.triangles.len()
    }

    /// Reverses triangle `t` (swaps its last two corners).
    ///
    /// # Panics
    /// If `t` is not a triangle of the surface.
    pub fn flip_triangle(&mut self, t: usize) {
        self.triangles[t].swap(1, 2);
    }

    /// The lowest and highest corner of the vertices' bounding box; `None` without vertices.
    pub fn bounding_box(&self) -> Option<(Vector3<f64>, Vector3<f64>)> {
        let first = *self.vertices.first()?;
        Some(self.vertices.iter().fold((first, first), |(lo, hi), p| (lo.inf(p), hi.sup(p))))
    }

    /// Signed enclosed volume, as [`enclosed_volume`]: positive for outward triangles.
    pub fn enclosed_volume(&self) -> f64 {
        enclosed_volume(&self.vertices, &self.triangles)
    }

    /// Signed enclosed volume of the surface with each vertex `p` moved to `(p − centre)·scale`:
    /// a `centre` near the surface keeps roundoff small, and a power-of-two `scale` keeps the
    /// products clear of underflow and overflow for surfaces of any size.
    pub fn enclosed_volume_about(&self, centre: &Vector3<f64>, scale: f64) -> f64 {
        volume_about(&self.vertices, &self.triangles, centre, scale)
    }

    /// Generalized winding number at `point`, as [`winding_number`].
    pub fn winding_number(&self, point: &Vector3<f64>) -> f64 {
        winding_number(&self.vertices, &self.triangles, point)
    }

    /// Checks that every edge is shared by exactly two triangles that run along it in opposite
    /// directions: a closed, manifold, consistently oriented surface (outward or inward).
    /// Collapsed triangles count with their edges; drop them first if they are to be ignored.
    ///
    /// # Errors
    /// The first of [`SurfaceDefect::Open`], [`SurfaceDefect::NonManifold`] and
    /// [`SurfaceDefect::Inconsistent`] found, in that order of precedence.
    pub fn check_closed_consistent(&self) -> Result<(), SurfaceDefect> {
        let edges = sorted_edges(&self.triangles);
        let (mut open, mut nonmanifold, mut flipped) = (Vec::new(), Vec::new(), Vec::new());
        for group in edges.chunk_by(|x, y| (x.low, x.high) == (y.low, y.high)) {
            match group {
                [_] => open.push(group),
                [x, y] if x.forward == y.forward => flipped.push(group),
                [_, _] => {}
                _ => nonmanifold.push(group),
            }
        }
        let edge = |g: &[Edge]| [self.original[g[0].low], self.original[g[0].high]];
        if let Some(g) = open.first() {
            return Err(SurfaceDefect::Open { count: open.len(), edge: edge(g), triangle: g[0].triangle });
        }
        if let Some(g) = nonmanifold.first() {
            let triangles = g.iter().map(|e| e.triangle).collect();
            return Err(SurfaceDefect::NonManifold { count: nonmanifold.len(), edge: edge(g), triangles });
        }
        if let Some(g) = flipped.first() {
            let triangles = [g[0].triangle, g[1].triangle];
            return Err(SurfaceDefect::Inconsistent { count: flipped.len(), edge: edge(g), triangles });
        }
        Ok(())
    }

    /// Makes triangles agree across edges shared by exactly two triangles (non-manifold edges
    /// are not crossed), keeping in each connected patch the orientation most of its triangles
    /// have (the first triangle's on a tie). Returns how many triangles were reversed.
    pub fn orient_consistently(&mut self) -> usize {
        orient_consistently(&mut self.triangles)
    }

    /// Checks that no triangle is degenerate (collinear corners) and that no two triangles meet
    /// anywhere but along their shared edge or at their shared vertex, exactly (robust orientation
    /// predicates; a uniform grid of the triangles' bounding boxes keeps this near linear in the
    /// number of triangles). Collapsed triangles count as degenerate.
    ///
    /// # Errors
    /// [`SurfaceDefect::Degenerate`] for the first degenerate triangle, otherwise
    /// [`SurfaceDefect::SelfIntersecting`] for the first intersecting pair.
    pub fn check_simple(&self) -> Result<(), SurfaceDefect> {
        let axes = self.projection_axes()?;
        intersect::check_intersections(&self.vertices, &self.triangles, &axes)
    }

    /// For each triangle, the coordinate axis whose dropping leaves its projection the largest
    /// (non-degenerate), for the coplanar tests.
    fn projection_axes(&self) -> Result<Vec<usize>, SurfaceDefect> {
        self.triangles
            .iter()
            .enumerate()
            .map(|(t, tri)| {
                let [a, b, c] = tri.map(|i| self.vertices[i]);
                intersect::projection_axis(&a, &b, &c)
                    .ok_or_else(|| SurfaceDefect::Degenerate { triangle: t, vertices: tri.map(|i| self.original[i]) })
            })
            .collect()
    }
}

/// Signed volume enclosed by a triangle surface, `Σ a·(b × c) / 6` over its triangles
/// `[a, b, c]` (divergence theorem).
///
/// Positive for a closed surface whose triangles are ordered counter-clockwise seen from
/// outside (outward normals), negative when all are inverted. For an open surface the sum
/// depends on where the coordinate origin is. A triangle that refers to a missing vertex makes
/// the result NaN (this function does not panic).
pub fn enclosed_volume(vertices: &[Vector3<f64>], triangles: &[[usize; 3]]) -> f64 {
    let sum: f64 = triangles
        .iter()
        .map(|t| match t.map(|v| vertices.get(v)) {
            [Some(a), Some(b), Some(c)] => a.dot(&b.cross(c)),
            _ => f64::NAN,
        })
        .sum();
    sum / 6.0
}

/// [`TriangleSurface::enclosed_volume_about`] of indexed triangles (indices in range).
pub(crate) fn volume_about(
    vertices: &[Vector3<f64>],
    triangles: &[[usize; 3]],
    centre: &Vector3<f64>,
    scale: f64,
) -> f64 {
    let p = |v: usize| (vertices[v] - centre) * scale;
    triangles.iter().map(|&[a, b, c]| p(a).dot(&p(b).cross(&p(c)))).sum::<f64>() / 6.0
}

/// Generalized winding number of a triangle surface at `point`: the signed solid angle of
/// all triangles seen from `point`, divided by `4π` (Jacobson et al. 2013).
///
/// It is 1 inside and 0 outside a closed, outward-oriented surface, and varies smoothly
/// across holes. This is the brute-force sum over all triangles (what [`voxelize`](crate::voxelize)
/// computes faster). A triangle that refers to a missing vertex makes the result NaN.
pub fn winding_number(vertices: &[Vector3<f64>], triangles: &[[usize; 3]], point: &Vector3<f64>) -> f64 {
    let sum: f64 = triangles
        .iter()
        .map(|t| match t.map(|v| vertices.get(v)) {
            [Some(a), Some(b), Some(c)] => predicates::solid_angle(&(a - point), &(b - point), &(c - point)),
            _ => f64::NAN,
        })
        .sum();
    sum / (4.0 * std::f64::consts::PI)
}

/// One use of an edge by a triangle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub(crate) struct Edge {
    /// The lower vertex index.
    pub(crate) low: usize,
    /// The higher vertex index.
    pub(crate) high: usize,
    /// Whether the triangle runs along it from `low` to `high`.
    pub(crate) forward: bool,
    /// The triangle.
    pub(crate) triangle: usize,
}

/// Every triangle edge, sorted so that the uses of one edge are adjacent.
pub(crate) fn sorted_edges(triangles: &[[usize; 3]]) -> Vec<Edge> {
    let mut edges = Vec::with_capacity(3 * triangles.len());
    for (t, &[a, b, c]) in triangles.iter().enumerate() {
        for (u, w) in [(a, b), (b, c), (c, a)] {
            edges.push(Edge { low: u.min(w), high: u.max(w), forward: u < w, triangle: t });
        }
    }
    edges.sort_unstable();
    edges
}

/// [`TriangleSurface::orient_consistently`] on bare triangles.
pub(crate) fn orient_consistently(triangles: &mut [[usize; 3]]) -> usize {
    let edges = sorted_edges(triangles);
    // Up to three neighbours per triangle, with whether the shared edge runs the same way
    // in both (then exactly one of the two must be reversed).
    let mut neighbours = vec![[(usize::MAX, false); 3]; triangles.len()];
    let mut count = vec![0u8; triangles.len()];
    for group in edges.chunk_by(|a, b| (a.low, a.high) == (b.low, b.high)) {
        if let [e, f] = *group {
            let (s, t, same) = (e.triangle, f.triangle, e.forward == f.forward);
            if usize::from(count[s]) < 3 && usize::from(count[t]) < 3 {
                neighbours[s][usize::from(count[s])] = (t, same);
                neighbours[t][usize::from(count[t])] = (s, same);
                count[s] += 1;
                count[t] += 1;
            }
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
