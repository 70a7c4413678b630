//! The drawing surface behind [`draw_surface`](super::draw_surface): triangles filled
//! through a depth buffer, lines, at [`SUPERSAMPLE`] times the picture's resolution.

use super::{channel, viridis, Camera, RgbImage, NO_VALUE};
use nalgebra::Vector3;
use rayon::prelude::*;
use std::ops::Range;

/// Samples per pixel along each axis; their mean is the pixel's colour, which smooths the
/// triangles' edges without an anti-aliasing rule of their own.
pub(super) const SUPERSAMPLE: u32 = 2;

/// Dihedral angles above this (between the outward normals of two faces sharing an edge)
/// make the edge part of the rest shape's outline: the edges of a box, not those of its
/// flat faces' triangulation.
const FEATURE_ANGLE_COS: f64 = 0.94; // about 20°

/// Rows of the supersampled buffer per parallel band. Each band draws every triangle and
/// line clipped to its rows, in the same order, so each sample sees the same writes in
/// the same order as one pass over the whole buffer would make: the same picture.
const BAND_ROWS: usize = 64;

/// A supersampled colour and depth buffer.
pub(super) struct Canvas {
    width: u32,
    height: u32,
    colour: Vec<[u8; 3]>,
    depth: Vec<f64>,
}

impl Canvas {
    /// A white canvas for a `width` × `height` picture.
    pub(super) fn new(width: u32, height: u32) -> Self {
        let n = (width * SUPERSAMPLE) as usize * (height * SUPERSAMPLE) as usize;
        Canvas { width, height, colour: vec![[255; 3]; n], depth: vec![f64::INFINITY; n] }
    }

    fn size(&self) -> (usize, usize) {
        ((self.width * SUPERSAMPLE) as usize, (self.height * SUPERSAMPLE) as usize)
    }

    /// Fills the rest shape's silhouette with `fill` and draws its outline (feature and
    /// silhouette edges, where the shape itself does not hide them) in `edge`. It leaves
    /// the depth buffer empty, so the deformed shape covers it wherever the two overlap.
    pub(super) fn draw_rest(
        &mut self,
        camera: &Camera,
        rest: &[Vector3<f64>],
        faces: &[[usize; 3]],
        fill: [u8; 3],
        edge: [u8; 3],
    ) {
        let (w, h) = self.size();
        let screen: Vec<[f64; 3]> = rest.par_iter().map(|p| camera.project(p)).collect();
        let (lo, hi) = screen
            .iter()
            .filter(|s| s[2].is_finite())
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), s| (a.min(s[2]), b.max(s[2])));
        // An edge on the visible surface lies at the surface's depth up to the depth
        // buffer's sampling; one behind it lies deeper by the part's thickness.
        let tolerance = 0.02 * (hi - lo).max(0.0) + f64::MIN_POSITIVE;
        let radius = 0.6 * SUPERSAMPLE as f64;
        let edges = outline(rest, faces, &camera.forward);
        self.colour.par_chunks_mut(BAND_ROWS * w).enumerate().for_each(|(band, colour)| {
            let rows = band * BAND_ROWS..(band * BAND_ROWS + colour.len() / w).min(h);
            let first = rows.start * w;
            let mut depth = vec![f64::INFINITY; colour.len()];
            for f in faces {
                let tri = f.map(|v| screen[v]);
                cover(w, h, rows.clone(), tri, |i, b| {
                    let z = b[0] * tri[0][2] + b[1] * tri[1][2] + b[2] * tri[2][2];
                    if z < depth[i - first] {
                        depth[i - first] = z;
                        colour[i - first] = fill;
                    }
                });
            }
            for &[a, b] in &edges {
                line(w, h, rows.clone(), screen[a], screen[b], radius, |i, z| {
                    if z <= depth[i - first] + tolerance {
                        colour[i - first] = edge;
                    }
                });
            }
        });
    }

    /// Fills `faces` at `positions` through the depth buffer, coloured by `values` on
    /// the viridis map between `range`'s ends and shaded by a light from the camera's side
    /// (`ambient` is what a face turned away from it keeps).
    pub(super) fn draw_surface(
        &mut self,
        camera: &Camera,
        positions: &[Vector3<f64>],
        faces: &[[usize; 3]],
        values: &[f64],
        range: (f64, f64),
        ambient: f64,
    ) {
        let (w, h) = self.size();
        let screen: Vec<[f64; 3]> = positions.par_iter().map(|p| camera.project(p)).collect();
        // From above and a little to the right of the viewer: faces towards the camera are
        // lit, the top brighter than the sides, and no side in view falls into the ambient.
        let light = (-camera.forward + 0.5 * camera.up + 0.25 * camera.right).normalize();
        let (lo, span) = (range.0, range.1 - range.0);
        // Each face's shade, or none for a face without area.
        let shades: Vec<Option<f64>> = faces
            .par_iter()
            .map(|f| {
                let [a, b, c] = f.map(|v| positions[v]);
                let mut n = (b - a).cross(&(c - a)).try_normalize(0.0)?;
                if n.dot(&camera.forward) > 0.0 {
                    n = -n;
                }
                Some(ambient + (1.0 - ambient) * n.dot(&light).max(0.0))
            })
            .collect();
        let (colours, depths) = (self.colour.par_chunks_mut(BAND_ROWS * w), self.depth.par_chunks_mut(BAND_ROWS * w));
        colours.zip(depths).enumerate().for_each(|(band, (colour, depth))| {
            let rows = band * BAND_ROWS..(band * BAND_ROWS + colour.len() / w).min(h);
            let first = rows.start * w;
            for (f, shade) in faces.iter().zip(&shades) {
                let Some(shade) = *shade else { continue };
                let tri = f.map(|v| screen[v]);
                let vals = f.map(|v| values[v]);
                cover(w, h, rows.clone(), tri, |i, bary| {
                    let z = bary[0] * tri[0][2] + bary[1] * tri[1][2] + bary[2] * tri[2][2];
                    if z < depth[i - first] {
                        depth[i - first] = z;
                        let v = bary[0] * vals[0] + bary[1] * vals[1] + bary[2] * vals[2];
                        colour[i - first] = if v.is_finite() {
                            viridis((v - lo) / span).map(|c| channel(c as f64 * shade))
                        } else {
                            NO_VALUE
                        };
                    }
                });
            }
        });
    }

    /// The picture: each pixel the mean of its samples; rows in parallel.
    pub(super) fn finish(self) -> RgbImage {
        let (w, _) = self.size();
        let s = SUPERSAMPLE as usize;
        let mut image = RgbImage::new(self.width, self.height, [255; 3]);
        let row_bytes = 3 * self.width as usize;
        image.pixels_mut().par_chunks_mut(row_bytes).enumerate().for_each(|(y, row)| {
            for (x, pixel) in row.chunks_exact_mut(3).enumerate() {
                let mut sum = [0u32; 3];
                for dy in 0..s {
                    for dx in 0..s {
                        let c = self.colour[(y * s + dy) * w + x * s + dx];
                        for k in 0..3 {
                            sum[k] += c[k] as u32;
                        }
                    }
                }
                let n = (s * s) as u32;
                pixel.copy_from_slice(&sum.map(|v| ((v + n / 2) / n) as u8));
            }
        });
        image
    }
}

/// The edges of the outline of `faces` seen along `forward`: where the surface folds
/// (see [`FEATURE_ANGLE_COS`]), where it turns away from the camera (the silhouette), and
/// where it ends (an edge of one face only); sorted, each once.
fn outline(positions: &[Vector3<f64>], faces: &[[usize; 3]], forward: &Vector3<f64>) -> Vec<[usize; 2]> {
    let normal = |f: &[usize; 3]| {
        let [a, b, c] = f.map(|v| positions[v]);
        (b - a).cross(&(c - a)).try_normalize(0.0).unwrap_or_else(Vector3::zeros)
    };
    let mut sides: Vec<([usize; 2], usize)> = faces
        .iter()
        .enumerate()
        .flat_map(|(i, f)| [[f[0], f[1]], [f[1], f[2]], [f[2], f[0]]].map(|[a, b]| ([a.min(b), a.max(b)], i)))
        .collect();
    sides.sort_unstable();
    let mut out = Vec::new();
    for group in sides.chunk_by(|a, b| a.0 == b.0) {
        let keep = match group {
            [(_, f), (_, g)] => {
                let (n, m) = (normal(&faces[*f]), normal(&faces[*g]));
                n.dot(&m) < FEATURE_ANGLE_COS || (n.dot(forward) > 0.0) != (m.dot(forward) > 0.0)
            }
            _ => true,
        };
        if keep {
            out.push(group[0].0);
        }
    }
    out
}

/// Calls `visit(pixel, barycentric)` for every pixel of a `w` × `h` buffer, in the rows
/// `rows`, whose centre lies in `tri` (x, y in pixels; the third coordinate is ignored). A centre on an edge
/// shared by two triangles belongs to exactly one of them, so no pixel is drawn twice and
/// none is missed along a seam. Triangles with a non-finite corner or no area draw nothing.
pub(super) fn cover(
    w: usize,
    h: usize,
    rows: Range<usize>,
    tri: [[f64; 3]; 3],
    mut visit: impl FnMut(usize, [f64; 3]),
) {
    if tri.iter().any(|p| !(p[0].is_finite() && p[1].is_finite())) {
        return;
    }
    let edge = |a: [f64; 3], b: [f64; 3], x: f64, y: f64| (b[0] - a[0]) * (y - a[1]) - (b[1] - a[1]) * (x - a[0]);
    // Counter-clockwise on the screen (y down) after this, with `order` mapping back to
    // the corners as given.
    let (mut order, mut t) = ([0, 1, 2], tri);
    let mut area = edge(t[0], t[1], t[2][0], t[2][1]);
    if area < 0.0 {
        order.swap(1, 2);
        t.swap(1, 2);
        area = -area;
    }
    if area <= 0.0 || !area.is_finite() {
        return;
    }
    // The top-left rule: a centre exactly on an edge counts for the triangle on one side
    // of it, which sees the edge run the other way.
    let owns = |a: [f64; 3], b: [f64; 3]| {
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        dy > 0.0 || (dy == 0.0 && dx < 0.0)
    };
    let sides = [(t[1], t[2]), (t[2], t[0]), (t[0], t[1])];
    let own = sides.map(|(a, b)| owns(a, b));
    let lo = |k: usize| t.iter().map(|p| p[k]).fold(f64::INFINITY, f64::min);
    let hi = |k: usize| t.iter().map(|p| p[k]).fold(f64::NEG_INFINITY, f64::max);
    let range = |k: usize, n: usize| {
        let first = (lo(k) - 0.5).ceil().max(0.0);
        let last = (hi(k) - 0.5).floor().min(n as f64 - 1.0);
        (first <= last).then_some(first as usize..=last as usize)
    };
    let (Some(xs), Some(ys)) = (range(0, w), range(1, h)) else { return };
    for y in (*ys.start()).max(rows.start)..(*ys.end() + 1).min(rows.end) {
        let py = y as f64 + 0.5;
        for x in xs.clone() {
            let px = x as f64 + 0.5;
            let e = sides.map(|(a, b)| edge(a, b, px, py));
            if (0..3).all(|k| e[k] > 0.0 || (e[k] == 0.0 && own[k])) {
                let mut bary = [0.0; 3];
                for k in 0..3 {
                    bary[order[k]] = e[k] / area;
                }
                visit(y * w + x, bary);
            }
        }
    }
}

/// Calls `visit(pixel, depth)` for the pixels in the rows `rows` within `radius` (a
/// square) of the segment from `a` to `b` (x, y in pixels, depth interpolated), some more
/// than once.
fn line(
    w: usize,
    h: usize,
    rows: Range<usize>,
    a: [f64; 3],
    b: [f64; 3],
    radius: f64,
    mut visit: impl FnMut(usize, f64),
) {
    if a.iter().chain(&b).any(|c| !c.is_finite()) {
        return;
    }
    let length = (b[0] - a[0]).hypot(b[1] - a[1]);
    // Half-pixel steps leave no gaps; a segment across the screen has a few thousand.
    let steps = (2.0 * length).ceil().clamp(1.0, 1e6) as usize;
    for s in 0..=steps {
        let t = s as f64 / steps as f64;
        let (x, y, z) = (a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]), a[2] + t * (b[2] - a[2]));
        let bound = |v: f64, n: usize| (v.floor() as isize).clamp(-1, n as isize);
        let (x_lo, x_hi) = (bound(x - radius, w).max(0), bound(x + radius, w).min(w as isize - 1));
        let (y_lo, y_hi) = (bound(y - radius, h).max(0), bound(y + radius, h).min(h as isize - 1));
        let (y_lo, y_hi) = (y_lo.max(rows.start as isize), y_hi.min(rows.end as isize - 1));
        for py in y_lo..=y_hi {
            for px in x_lo..=x_hi {
                if (py as f64 + 0.5 - y).abs() <= radius && (px as f64 + 0.5 - x).abs() <= radius {
                    visit(py as usize * w + px as usize, z);
                }
            }
        }
    }
}
