//! Exact tests of whether the triangles of a surface meet, with a uniform grid of their bounding
//! boxes to find the candidate pairs.

use super::predicates::{orient2d, orient3d, project, sign};
use super::SurfaceDefect;
use nalgebra::Vector3;

/// The axis whose dropping leaves triangle `abc`'s projection the largest; `None` when its
/// corners are collinear (every projection is degenerate).
pub(super) fn projection_axis(a: &Vector3<f64>, b: &Vector3<f64>, c: &Vector3<f64>) -> Option<usize> {
    let areas = [0, 1, 2].map(|axis| orient2d(project(a, axis), project(b, axis), project(c, axis)).abs());
    let axis = (0..3).max_by(|&i, &j| areas[i].total_cmp(&areas[j])).unwrap_or(0);
    (areas[axis] != 0.0).then_some(axis)
}

/// Rejects pairs of triangles that meet anywhere but along their shared edge or at their shared
/// vertex (`axes`: each triangle's [`projection_axis`]).
pub(super) fn check_intersections(
    points: &[Vector3<f64>],
    triangles: &[[usize; 3]],
    axes: &[usize],
) -> Result<(), SurfaceDefect> {
    let mut found: Option<[usize; 2]> = None;
    let mut pairs = 0usize;
    for_each_meeting_pair(points, triangles, axes, |i, j| {
        pairs += 1;
        let pair = [i.min(j), i.max(j)];
        if found.is_none_or(|f| pair < f) {
            found = Some(pair);
        }
    });
    match found {
        None => Ok(()),
        Some(triangles) => Err(SurfaceDefect::SelfIntersecting { triangles, pairs }),
    }
}

/// Calls `f(i, j)` once for each pair of triangles that meet other than along a shared edge or at
/// a shared vertex.
pub(super) fn for_each_meeting_pair(
    points: &[Vector3<f64>],
    triangles: &[[usize; 3]],
    axes: &[usize],
    mut f: impl FnMut(usize, usize),
) {
    if triangles.is_empty() {
        return;
    }
    let boxes: Vec<(Vector3<f64>, Vector3<f64>)> = triangles
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| points[i]);
            (a.inf(&b).inf(&c), a.sup(&b).sup(&c))
        })
        .collect();
    Grid::new(&boxes).for_each_candidate_pair(&boxes, |i, j| {
        if triangles_meet(points, triangles[i], triangles[j], axes[i], axes[j]) {
            f(i, j);
        }
    });
}

/// Whether triangles `i` and `j` meet other than along a shared edge or at a shared vertex,
/// testing the pair directly (for cross-checks of the grid).
#[cfg(test)]
pub(super) fn pair_meets(
    points: &[Vector3<f64>],
    triangles: &[[usize; 3]],
    axes: &[usize],
    i: usize,
    j: usize,
) -> bool {
    triangles_meet(points, triangles[i], triangles[j], axes[i], axes[j])
}

/// A uniform grid over triangle bounding boxes, to find the pairs whose boxes overlap.
struct Grid {
    lo: Vector3<f64>,
    cell: f64,
    dims: [usize; 3],
    /// Triangles listed in each cell (compressed rows: `starts[c]..starts[c + 1]` of `entries`).
    starts: Vec<usize>,
    entries: Vec<usize>,
}

impl Grid {
    fn new(boxes: &[(Vector3<f64>, Vector3<f64>)]) -> Self {
        let (mut lo, mut hi) = boxes[0];
        for (a, b) in boxes {
            lo = lo.inf(a);
            hi = hi.sup(b);
        }
        let extent = hi - lo;
        let n = boxes.len() as f64;
        // A cell about the size of a typical triangle puts a few triangles in each.
        let mut cell = boxes.iter().map(|(a, b)| (b - a).amax()).sum::<f64>() / n;
        if !(cell > 0.0 && cell.is_finite()) {
            cell = extent.amax().max(f64::MIN_POSITIVE);
        }
        loop {
            let dims = extent.map(|e| ((e / cell).floor() + 1.0).min(1e7)); // +1: a face on `hi` gets a cell
            let cells = dims.x * dims.y * dims.z;
            // Few cells per triangle, and few entries per triangle even with large triangles among small.
            let entries: f64 = boxes
                .iter()
                .map(|(a, b)| {
                    let span = |k: usize| ((b[k] - lo[k]) / cell).floor() - ((a[k] - lo[k]) / cell).floor() + 1.0;
                    span(0) * span(1) * span(2)
                })
                .sum();
            if cells > 8.0 * n + 8.0 || entries > 64.0 * n {
                cell *= 2.0;
                continue;
            }
            let dims = [dims.x as usize, dims.y as usize, dims.z as usize];
            let mut grid =
                Grid { lo, cell, dims, starts: vec![0; dims[0] * dims[1] * dims[2] + 1], entries: Vec::new() };
            for pass in 0..2 {
                for (t, (a, b)) in boxes.iter().enumerate() {
                    let (from, to) = (grid.cell_of(a), grid.cell_of(b));
                    for i in from[0]..=to[0] {
                        for j in from[1]..=to[1] {
                            for k in from[2]..=to[2] {
                                let c = grid.index(i, j, k);
                                if pass == 0 {
                                    grid.starts[c + 1] += 1;
                                } else {
                                    grid.entries[grid.starts[c]] = t;
                                    grid.starts[c] += 1;
                                }
                            }
                        }
                    }
                }
                if pass == 0 {
                    for c in 1..grid.starts.len() {
                        grid.starts[c] += grid.starts[c - 1];
                    }
                    grid.entries = vec![0; grid.starts[grid.starts.len() - 1]];
                } else {
                    // Filling advanced each start to the next cell's; shift them back.
                    grid.starts.rotate_right(1);
                    grid.starts[0] = 0;
                }
            }
            return grid;
        }
    }

    fn cell_of(&self, p: &Vector3<f64>) -> [usize; 3] {
        // Monotone in p, so every point of an overlap of two boxes falls in a cell both boxes cover.
        std::array::from_fn(|k| (((p[k] - self.lo[k]) / self.cell).floor().max(0.0) as usize).min(self.dims[k] - 1))
    }

    fn index(&self, i: usize, j: usize, k: usize) -> usize {
        (i * self.dims[1] + j) * self.dims[2] + k
    }

    /// Calls `f(i, j)` once for each pair of triangles whose closed boxes overlap.
    fn for_each_candidate_pair(&self, boxes: &[(Vector3<f64>, Vector3<f64>)], mut f: impl FnMut(usize, usize)) {
        for i in 0..self.dims[0] {
            for j in 0..self.dims[1] {
                for k in 0..self.dims[2] {
                    let c = self.index(i, j, k);
                    let list = &self.entries[self.starts[c]..self.starts[c + 1]];
                    for (m, &s) in list.iter().enumerate() {
                        for &t in &list[m + 1..] {
                            let (a, b) = (&boxes[s], &boxes[t]);
                            let overlap_lo = a.0.sup(&b.0);
                            if (0..3).any(|d| overlap_lo[d] > a.1[d].min(b.1[d])) {
                                continue;
                            }
                            // Each overlapping pair is tested only in the cell of its overlap's low corner.
                            if self.cell_of(&overlap_lo) == [i, j, k] {
                                f(s, t);
                            }
                        }
                    }
                }
            }
        }
    }
}

/// Whether triangles `s` and `t` (non-degenerate, `axis_s`/`axis_t` their projection axes) meet
/// anywhere but along a shared edge or at a shared vertex. Exact for the given coordinates.
fn triangles_meet(points: &[Vector3<f64>], s: [usize; 3], t: [usize; 3], axis_s: usize, axis_t: usize) -> bool {
    let shared: Vec<usize> = s.iter().copied().filter(|v| t.contains(v)).collect();
    let own = |tri: [usize; 3]| tri.into_iter().filter(|v| !shared.contains(v)).collect::<Vec<_>>();
    let (only_s, only_t) = (own(s), own(t));
    let p = |i: usize| &points[i];
    let corners = |tri: [usize; 3]| tri.map(|i| points[i]);
    match shared.len() {
        0 => {
            let (cs, ct) = (corners(s), corners(t));
            (0..3).any(|e| segment_meets_triangle(&cs[e], &cs[(e + 1) % 3], &ct, axis_t))
                || (0..3).any(|e| segment_meets_triangle(&ct[e], &ct[(e + 1) % 3], &cs, axis_s))
        }
        // Any point shared beyond the common vertex shows on an opposite edge (walk out from the vertex
        // through it: the nearer exit lies on one triangle's opposite edge and inside the other).
        1 => {
            segment_meets_triangle(p(only_s[0]), p(only_s[1]), &corners(t), axis_t)
                || segment_meets_triangle(p(only_t[0]), p(only_t[1]), &corners(s), axis_s)
        }
        // Triangles on a common edge meet elsewhere only folded onto each other: coplanar, same side.
        2 => {
            let (u, w, a, b) = (p(shared[0]), p(shared[1]), p(only_s[0]), p(only_t[0]));
            orient3d(u, w, a, b) == 0.0 && {
                let side = |x: &Vector3<f64>| orient2d(project(u, axis_s), project(w, axis_s), project(x, axis_s));
                sign(side(a)) == sign(side(b))
            }
        }
        _ => true,
    }
}

/// Whether the closed segment `ab` meets the closed triangle `tri` (`axis`: its projection axis).
fn segment_meets_triangle(a: &Vector3<f64>, b: &Vector3<f64>, tri: &[Vector3<f64>; 3], axis: usize) -> bool {
    let [p, q, r] = tri;
    let (oa, ob) = (sign(orient3d(p, q, r, a)), sign(orient3d(p, q, r, b)));
    if oa * ob > 0 {
        return false;
    }
    if oa == 0 && ob == 0 {
        // All coplanar: dropping a coordinate that keeps the triangle non-degenerate keeps every incidence.
        let [a, b, p, q, r] = [a, b, p, q, r].map(|x| project(x, axis));
        return point_in_triangle_2d(a, p, q, r)
            || point_in_triangle_2d(b, p, q, r)
            || segments_meet_2d(a, b, p, q)
            || segments_meet_2d(a, b, q, r)
            || segments_meet_2d(a, b, r, p);
    }
    // The segment reaches the plane at one point; the line through it passes through the closed
    // triangle iff it passes on the same side of (or through) all three edges.
    let s = [sign(orient3d(a, b, p, q)), sign(orient3d(a, b, q, r)), sign(orient3d(a, b, r, p))];
    s.iter().all(|&x| x >= 0) || s.iter().all(|&x| x <= 0)
}

fn point_in_triangle_2d(x: [f64; 2], p: [f64; 2], q: [f64; 2], r: [f64; 2]) -> bool {
    let s = [sign(orient2d(p, q, x)), sign(orient2d(q, r, x)), sign(orient2d(r, p, x))];
    s.iter().all(|&v| v >= 0) || s.iter().all(|&v| v <= 0)
}

/// Whether the closed segments `ab` and `cd` (each of positive length) meet.
fn segments_meet_2d(a: [f64; 2], b: [f64; 2], c: [f64; 2], d: [f64; 2]) -> bool {
    let (d1, d2) = (sign(orient2d(c, d, a)), sign(orient2d(c, d, b)));
    let (d3, d4) = (sign(orient2d(a, b, c)), sign(orient2d(a, b, d)));
    if d1 * d2 < 0 && d3 * d4 < 0 {
        return true;
    }
    // Collinear endpoints meet the other segment iff they lie within its coordinate range.
    let within =
        |u: [f64; 2], w: [f64; 2], x: [f64; 2]| (0..2).all(|k| u[k].min(w[k]) <= x[k] && x[k] <= u[k].max(w[k]));
    (d1 == 0 && within(c, d, a))
        || (d2 == 0 && within(c, d, b))
        || (d3 == 0 && within(a, b, c))
        || (d4 == 0 && within(a, b, d))
}
