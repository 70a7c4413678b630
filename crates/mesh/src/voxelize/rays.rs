//! Vertical rays through voxel centres: which triangles each row of centres may meet, and where
//! and which way a ray crosses a triangle, decided with exact orientation predicates.

use super::closed::ClosedSurface;
use crate::surface::predicates::orient2d;
use nalgebra::Vector3;

/// Triangles of the closed surface, bucketed by the rows `i` whose centre line `x = i + ½`
/// they may overlap.
pub(super) struct RowBins {
    pub(super) start: Vec<usize>,
    pub(super) triangles: Vec<usize>,
}

impl RowBins {
    pub(super) fn new(surface: &ClosedSurface, nx: usize) -> Self {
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

    pub(super) fn row(&self, i: usize) -> &[usize] {
        &self.triangles[self.start[i]..self.start[i + 1]]
    }
}

/// Indices `m < n` whose centre `m + ½` may lie in `[lo, hi]`, widened by one so that
/// roundoff in `lo − ½` cannot drop one; the exact tests decide.
pub(super) fn centre_range(lo: f64, hi: f64, n: usize) -> Option<std::ops::RangeInclusive<usize>> {
    let first = (lo - 0.5).floor().max(0.0);
    let last = (hi - 0.5).ceil().min(n as f64 - 1.0);
    (first <= last).then_some(first as usize..=last as usize)
}

#[derive(Debug, Clone, Copy)]
pub(super) struct Crossing {
    pub(super) column: usize,
    pub(super) z: f64,
    /// +1 where the triangle's normal points up (+z), −1 where it points down.
    pub(super) sign: i8,
}

/// Per-thread buffers of [`ClosedSurface::fill_row`].
#[derive(Default)]
pub(super) struct Scratch {
    pub(super) crossings: Vec<Crossing>,
    pub(super) winding: Vec<i32>,
    pub(super) near: Vec<Option<f64>>,
    pub(super) touched: Vec<usize>,
    pub(super) near_caps: Vec<usize>,
}

/// Where the vertical ray through `q` crosses triangle `abc`: the height and the sign of the
/// triangle's normal along z, or `None`.
///
/// The ray is perturbed symbolically to `q + (ε, ε²)`, so it never passes exactly through an
/// edge or vertex: of triangles sharing an edge the ray hits, exactly one counts it.
pub(super) fn crossing(a: &Vector3<f64>, b: &Vector3<f64>, c: &Vector3<f64>, q: [f64; 2]) -> Option<(f64, i8)> {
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
pub(super) fn side(a: [f64; 2], b: [f64; 2], q: [f64; 2]) -> i8 {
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
