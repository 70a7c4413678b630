//! The surface a voxelization works on: welded, orientation-repaired and with its holes capped,
//! so that its winding number at a voxel centre is an integer ray crossings give exactly.

use super::rays::{centre_range, crossing, Crossing, RowBins, Scratch};
use crate::surface::{orient_consistently, sorted_edges, volume_about, winding_number};
use crate::{MeshError, TriangleSurface};
use nalgebra::Vector3;
use std::collections::HashMap;
use std::ops::Range;

/// One boundary loop's cap: a fan of triangles from an apex.
#[derive(Debug)]
pub(super) struct Cap {
    /// The cap's triangles in [`ClosedSurface::triangles`].
    pub(super) triangles: Range<usize>,
    pub(super) apex: Vector3<f64>,
    /// Beyond this distance from the apex the cap's winding number is at most
    /// `0.25 / caps` in magnitude, so all far caps together change `w` by at most 0.25.
    pub(super) reach: f64,
}

/// A welded, orientation-repaired surface with its holes capped, in grid coordinates
/// (`(p − origin) / h`, so voxel centres sit at half-integers).
#[derive(Debug)]
pub(super) struct ClosedSurface {
    pub(super) positions: Vec<Vector3<f64>>,
    /// Surface triangles first, then the caps' triangles (contiguous, one range per cap).
    pub(super) triangles: Vec<[usize; 3]>,
    pub(super) num_surface: usize,
    pub(super) caps: Vec<Cap>,
    pub(super) reoriented: usize,
}

impl ClosedSurface {
    pub(super) fn new(
        vertices: &[Vector3<f64>],
        triangles: &[[usize; 3]],
        origin: &Vector3<f64>,
        h: f64,
    ) -> Result<Self, MeshError> {
        let mut welded = TriangleSurface::weld(vertices, triangles)?;
        // A triangle with a repeated vertex has no area and cancels out of every edge sum.
        welded.remove_collapsed();
        welded.map_vertices(|p| (p - origin) / h);
        let (positions, mut tris) = welded.into_parts();
        let reoriented = orient_consistently(&mut tris);
        let num_surface = tris.len();
        let mut surface = ClosedSurface { positions, triangles: tris, num_surface, caps: Vec::new(), reoriented };
        surface.cap_holes();
        Ok(surface)
    }

    /// Closes every boundary loop with a fan from the mean of its vertices.
    pub(super) fn cap_holes(&mut self) {
        let edges = sorted_edges(&self.triangles);
        // Net use of each edge: a closed surface uses every edge as often in each direction.
        let mut boundary: Vec<(usize, usize, usize)> = Vec::new();
        for group in edges.chunk_by(|a, b| (a.low, a.high) == (b.low, b.high)) {
            let net: i64 = group.iter().map(|e| if e.forward { 1 } else { -1 }).sum();
            let (u, v) = (group[0].low, group[0].high);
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
    pub(super) fn signed_volume(&self, reference: &Vector3<f64>) -> f64 {
        volume_about(&self.positions, &self.triangles, reference, 1.0)
    }

    /// Winding number at `p` of the triangles `range`.
    pub(super) fn winding(&self, range: Range<usize>, p: &Vector3<f64>) -> f64 {
        winding_number(&self.positions, &self.triangles[range], p)
    }

    /// Fills row `i` (all voxels with that x index, `ny × nz`, `k` fastest).
    pub(super) fn fill_row(
        &self,
        i: usize,
        row: &mut [bool],
        bins: &RowBins,
        [ny, nz]: [usize; 2],
        scratch: &mut Scratch,
    ) {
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
    pub(super) fn correct_near_caps(&self, [x, y]: [f64; 2], column: &mut [bool], scratch: &mut Scratch) {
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

pub(super) fn find(parent: &mut [usize], mut v: usize) -> usize {
    while parent[v] != v {
        parent[v] = parent[parent[v]];
        v = parent[v];
    }
    v
}
