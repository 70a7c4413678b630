//! A picture of a surface as a bitmap: a software rasterizer over the boundary triangles,
//! with a depth buffer, Lambert shading and a colour bar.
//!
//! Hand-written rather than `tiny-skia`: a 2D vector library has no depth buffer, so the
//! hidden-surface part (the bulk of the work) would be ours anyway, and the triangle fill
//! that remains is a few dozen lines. No GPU, display or font is involved: text is returned
//! as [`Label`]s for the caller to draw with the font it has.
//!
//! The camera and colour conventions are those of [`write_svg_surface`](crate::write_svg_surface):
//! orthographic, the same default view direction, a viridis colour map.

mod canvas;
mod colour_bar;

use crate::IoError;
use canvas::{Canvas, SUPERSAMPLE};
pub use colour_bar::ColourBar;
use nalgebra::Vector3;
use std::io::Write;

/// Why a surface picture could not be drawn.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum RasterError {
    /// The per-vertex values do not match the vertices.
    #[error("{values} values for {vertices} vertices: the picture needs one value per vertex")]
    ValueCount {
        /// Values given.
        values: usize,
        /// Vertices of the deformed surface.
        vertices: usize,
    },
    /// The rest shape has another number of vertices than the deformed one.
    #[error("the rest shape has {rest} vertices and the deformed shape {deformed}: they must be the same vertices")]
    RestCount {
        /// Vertices of the rest shape.
        rest: usize,
        /// Vertices of the deformed shape.
        deformed: usize,
    },
    /// A face names a vertex that does not exist.
    #[error("face {face} ({corners:?}) refers to a vertex beyond the {vertices} vertices")]
    MissingVertex {
        /// 0-based face number.
        face: usize,
        /// Its corners.
        corners: [usize; 3],
        /// Vertices there are.
        vertices: usize,
    },
    /// No vertex has finite coordinates (a diverged solve), so there is nothing to frame.
    #[error("no vertex has finite coordinates: nothing to draw")]
    NothingToFrame,
    /// The picture's size is outside what is drawn.
    #[error(
        "a picture {width} pixels wide with {views} views: the width must be {min} to {max} pixels, with 1 to 3 views"
    )]
    Size {
        /// The width asked for.
        width: u32,
        /// The views asked for.
        views: usize,
        /// The narrowest picture drawn.
        min: u32,
        /// The widest picture drawn.
        max: u32,
    },
}

/// A direction to look at the surface from.
#[derive(Debug, Clone, PartialEq)]
pub struct View {
    /// Direction the camera looks along (need not be normalized).
    pub look: Vector3<f64>,
    /// Which way is up on the picture (need not be normalized nor orthogonal to `look`,
    /// only not parallel to it).
    pub up: Vector3<f64>,
    /// Caption under the view (empty: none).
    pub caption: String,
}

impl View {
    /// From above the front left corner, z up: the view of [`SvgView`](crate::SvgView)'s default.
    pub fn oblique() -> Self {
        View { look: Vector3::new(-0.55, 1.0, -0.45), up: Vector3::z(), caption: "oblique".into() }
    }

    /// Along +y, z up: the x–z plane, where a beam along x bends under a load along z.
    pub fn front() -> Self {
        View { look: Vector3::y(), up: Vector3::z(), caption: "front (x-z)".into() }
    }

    /// Down along −z, y up: the x–y plane.
    pub fn top() -> Self {
        View { look: -Vector3::z(), up: Vector3::y(), caption: "top (x-y)".into() }
    }
}

/// What to draw: a surface in its deformed and (optionally) rest positions, coloured by
/// a value per vertex.
#[derive(Debug, Clone, Copy)]
pub struct Surface<'a> {
    /// Deformed vertex positions.
    pub deformed: &'a [Vector3<f64>],
    /// Rest positions of the same vertices, drawn as a faint grey shape with its outline
    /// behind the deformed one; `None` draws none.
    pub rest: Option<&'a [Vector3<f64>]>,
    /// Triangles, counter-clockwise seen from outside (the shading does not depend on it).
    pub faces: &'a [[usize; 3]],
    /// The coloured value per vertex; non-finite values are drawn grey.
    pub values: &'a [f64],
}

/// How to lay out a surface picture.
#[derive(Debug, Clone, PartialEq)]
pub struct PictureLayout {
    /// Width in pixels (the height follows the surface's shape), from
    /// [`PictureLayout::MIN_WIDTH`] to [`PictureLayout::MAX_WIDTH`].
    pub width: u32,
    /// The views, side by side with a common scale (1 to 3).
    pub views: Vec<View>,
    /// The title, above the views.
    pub title: String,
    /// The colour bar's quantity and unit.
    pub colour_bar: ColourBar,
}

impl PictureLayout {
    /// The narrowest picture drawn, in pixels.
    pub const MIN_WIDTH: u32 = 400;
    /// The widest picture drawn, in pixels.
    pub const MAX_WIDTH: u32 = 8000;
}

/// How text is placed horizontally on its anchor point.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Align {
    /// The text starts at the anchor.
    Left,
    /// The text is centred on the anchor.
    Centre,
}

/// A piece of text for the caller to draw: vertically centred on `(x, y)`, in pixels from
/// the top left corner.
#[derive(Debug, Clone, PartialEq)]
pub struct Label {
    /// The text (the characters of the colour bar's quantity and unit, digits, `.`, `-`, `e`).
    pub text: String,
    /// Anchor, pixels from the left.
    pub x: f64,
    /// Anchor, pixels from the top.
    pub y: f64,
    /// Font size (em height) in pixels.
    pub size: f64,
    /// Horizontal placement on the anchor.
    pub align: Align,
}

/// An RGB image, 8 bits per channel, rows top to bottom.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RgbImage {
    width: u32,
    height: u32,
    pixels: Vec<u8>,
}

impl RgbImage {
    /// A `width` × `height` image filled with `colour`.
    pub fn new(width: u32, height: u32, colour: [u8; 3]) -> Self {
        let n = width as usize * height as usize;
        RgbImage { width, height, pixels: colour.iter().copied().cycle().take(3 * n).collect() }
    }

    /// Width in pixels.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// The colour at column `x`, row `y` (`None` outside the image).
    pub fn pixel(&self, x: u32, y: u32) -> Option<[u8; 3]> {
        (x < self.width && y < self.height).then(|| {
            let i = 3 * (y as usize * self.width as usize + x as usize);
            [self.pixels[i], self.pixels[i + 1], self.pixels[i + 2]]
        })
    }

    /// Sets the colour at column `x`, row `y`; outside the image, nothing.
    pub fn set_pixel(&mut self, x: u32, y: u32, colour: [u8; 3]) {
        if x < self.width && y < self.height {
            let i = 3 * (y as usize * self.width as usize + x as usize);
            self.pixels[i..i + 3].copy_from_slice(&colour);
        }
    }

    /// The pixels, `[r, g, b]` row by row.
    pub fn pixels(&self) -> &[u8] {
        &self.pixels
    }

    /// The pixels to draw on (text, say), `[r, g, b]` row by row.
    pub fn pixels_mut(&mut self) -> &mut [u8] {
        &mut self.pixels
    }

    /// Writes the image as PNG (8-bit RGB, fixed compression settings: the same image
    /// gives the same bytes).
    ///
    /// # Errors
    /// Write errors of `w`.
    pub fn write_png<W: Write>(&self, w: W) -> std::io::Result<()> {
        let mut enc = png::Encoder::new(w, self.width, self.height);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        enc.set_compression(png::Compression::Default);
        enc.set_filter(png::FilterType::Paeth);
        let mut writer = enc.write_header().map_err(png_error)?;
        writer.write_image_data(&self.pixels).map_err(png_error)?;
        writer.finish().map_err(png_error)
    }

    /// Writes the image as PNG to `path`, atomically (see [`write_atomic`](crate::write_atomic)).
    ///
    /// # Errors
    /// [`IoError::Io`] naming the file.
    pub fn save_png(&self, path: &std::path::Path) -> Result<(), IoError> {
        crate::write_atomic(path, |w| self.write_png(w))
    }
}

fn png_error(e: png::EncodingError) -> std::io::Error {
    match e {
        png::EncodingError::IoError(e) => e,
        other => std::io::Error::other(other),
    }
}

/// A drawn surface picture: the image and the text to draw on it.
#[derive(Debug, Clone, PartialEq)]
pub struct Picture {
    /// The image, without text.
    pub image: RgbImage,
    /// The title, the colour bar's quantity and tick labels, the views' captions.
    pub labels: Vec<Label>,
    /// Where the colour bar's gradient lies: `[left, top, right, bottom]` pixels,
    /// inclusive; its top row has the colour of the largest value, its bottom row that of
    /// the smallest.
    pub colour_bar: [u32; 4],
    /// The values the colour bar's ends stand for (smallest, largest), in the values' unit.
    pub range: (f64, f64),
}

/// The viridis colour map (perceptually uniform, readable in grey and by most colour-blind
/// readers) at `t` in [0, 1]: dark blue at 0, yellow at 1; `t` outside is clamped, NaN is 0.
pub fn viridis(t: f64) -> [u8; 3] {
    // viridis at 0, 1/8, …, 1 (matplotlib's table, as R's viridisLite gives 9 colours).
    const STOPS: [[u8; 3]; 9] = [
        [0x44, 0x01, 0x54],
        [0x47, 0x2d, 0x7b],
        [0x3b, 0x52, 0x8b],
        [0x2c, 0x72, 0x8e],
        [0x21, 0x90, 0x8c],
        [0x27, 0xad, 0x81],
        [0x5d, 0xc8, 0x63],
        [0xaa, 0xdc, 0x32],
        [0xfd, 0xe7, 0x25],
    ];
    let t = if t.is_nan() { 0.0 } else { t.clamp(0.0, 1.0) } * 8.0;
    let i = (t.floor() as usize).min(7);
    let s = t - i as f64;
    [0, 1, 2].map(|c| channel(STOPS[i][c] as f64 * (1.0 - s) + STOPS[i + 1][c] as f64 * s))
}

/// Rounds a colour channel value in [0, 255] to the nearest integer, halves away from
/// zero, as `f64::round` does (which is a library call on baseline x86-64).
#[inline]
fn channel(x: f64) -> u8 {
    let t = x as u32;
    // x − t is exact (t ≤ x < t + 1): the fraction, compared with one half.
    (if x - t as f64 >= 0.5 { t + 1 } else { t }).min(255) as u8
}

/// Colour of a value that is not finite.
const NO_VALUE: [u8; 3] = [150, 150, 150];
/// The rest shape's fill and outline.
const REST_FILL: [u8; 3] = [236, 236, 236];
const REST_EDGE: [u8; 3] = [170, 170, 170];
/// Fraction of the colour a face turned away from the light keeps.
const AMBIENT: f64 = 0.4;

/// Pixels around the views.
const MARGIN: f64 = 20.0;
/// The title strip above the views.
const TITLE_HEIGHT: f64 = 46.0;
/// The strip under the views for their captions (three views only).
const CAPTION_HEIGHT: f64 = 26.0;
/// The column on the right for the colour bar and its labels.
const BAR_COLUMN: f64 = 220.0;

/// Draws `surface` as `layout` says.
///
/// The camera is orthographic and frames every finite vertex of the rest and deformed
/// shapes, with the same scale in every view. Faces are filled by a depth buffer at twice
/// the resolution (averaged down, which smooths the edges), coloured by the value
/// interpolated across them on the [`viridis`] map between its smallest and largest
/// finite value, and shaded by a light from the camera's side.
///
/// # Errors
/// A [`RasterError`] if the values, rest shape or faces do not match the vertices, no
/// vertex is finite, or the size is out of range.
pub fn draw_surface(surface: &Surface, layout: &PictureLayout) -> Result<Picture, RasterError> {
    let n = surface.deformed.len();
    if surface.values.len() != n {
        return Err(RasterError::ValueCount { values: surface.values.len(), vertices: n });
    }
    if let Some(rest) = surface.rest.filter(|r| r.len() != n) {
        return Err(RasterError::RestCount { rest: rest.len(), deformed: n });
    }
    if let Some((i, f)) = surface.faces.iter().enumerate().find(|(_, f)| f.iter().any(|&v| v >= n)) {
        return Err(RasterError::MissingVertex { face: i, corners: *f, vertices: n });
    }
    let views = layout.views.len();
    if !(PictureLayout::MIN_WIDTH..=PictureLayout::MAX_WIDTH).contains(&layout.width) || !(1..=3).contains(&views) {
        return Err(RasterError::Size {
            width: layout.width,
            views,
            min: PictureLayout::MIN_WIDTH,
            max: PictureLayout::MAX_WIDTH,
        });
    }
    let points: Vec<Vector3<f64>> = surface
        .deformed
        .iter()
        .chain(surface.rest.unwrap_or(&[]))
        .filter(|p| p.iter().all(|c| c.is_finite()))
        .copied()
        .collect();
    if points.is_empty() {
        return Err(RasterError::NothingToFrame);
    }
    let cameras: Vec<Camera> = layout.views.iter().map(Camera::looking).collect();
    let extents: Vec<[f64; 4]> = cameras.iter().map(|c| c.extent(&points)).collect();
    // One scale for all views: the widest view fills its panel, or the tallest fills a
    // picture at most as tall as it is wide.
    let width = layout.width as f64;
    let panel_w = (width - BAR_COLUMN - MARGIN * (views as f64 + 1.0)) / views as f64;
    let caption_h = if views > 1 { CAPTION_HEIGHT } else { 0.0 };
    let span = |e: &[f64; 4], k: usize| (e[k + 2] - e[k]).max(f64::MIN_POSITIVE);
    let max_w = extents.iter().map(|e| span(e, 0)).fold(0.0, f64::max);
    let max_h = extents.iter().map(|e| span(e, 1)).fold(0.0, f64::max);
    let tallest = (width - TITLE_HEIGHT - caption_h - 2.0 * MARGIN).max(100.0);
    let scale = (panel_w / max_w).min(tallest / max_h);
    // Tall enough for a readable colour bar even for a flat view.
    let panel_h = (max_h * scale).max(260.0);
    let height = (TITLE_HEIGHT + panel_h + caption_h + MARGIN).ceil() as u32;

    let mut canvas = Canvas::new(layout.width, height);
    let range = value_range(surface.values);
    let mut labels =
        vec![Label { text: layout.title.clone(), x: width / 2.0, y: 22.0, size: 20.0, align: Align::Centre }];
    for (v, (camera, e)) in cameras.iter().zip(&extents).enumerate() {
        // Centred in its panel.
        let left = MARGIN + v as f64 * (panel_w + MARGIN);
        let ox = left + 0.5 * (panel_w - span(e, 0) * scale) - e[0] * scale;
        let oy = TITLE_HEIGHT + 0.5 * (panel_h - span(e, 1) * scale) - e[1] * scale;
        let placed = camera.placed(scale * SUPERSAMPLE as f64, [ox * SUPERSAMPLE as f64, oy * SUPERSAMPLE as f64]);
        if let Some(rest) = surface.rest {
            canvas.draw_rest(&placed, rest, surface.faces, REST_FILL, REST_EDGE);
        }
        canvas.draw_surface(&placed, surface.deformed, surface.faces, surface.values, range, AMBIENT);
        if views > 1 && !layout.views[v].caption.is_empty() {
            labels.push(Label {
                text: layout.views[v].caption.clone(),
                x: left + 0.5 * panel_w,
                y: TITLE_HEIGHT + panel_h + 0.5 * CAPTION_HEIGHT,
                size: 14.0,
                align: Align::Centre,
            });
        }
    }
    let mut image = canvas.finish();
    let bar = [
        (width - BAR_COLUMN + 50.0) as u32,
        (TITLE_HEIGHT + 30.0) as u32,
        (width - BAR_COLUMN + 73.0) as u32,
        (TITLE_HEIGHT + panel_h - 20.0) as u32,
    ];
    labels.extend(layout.colour_bar.draw(&mut image, bar, range, width - 0.5 * BAR_COLUMN));
    Ok(Picture { image, labels, colour_bar: bar, range })
}

/// The smallest and largest finite value, widened where they coincide so that the map
/// has a range (a constant field shows the colour of the middle).
fn value_range(values: &[f64]) -> (f64, f64) {
    let (lo, hi) = values
        .iter()
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
    if !lo.is_finite() {
        (0.0, 1.0)
    } else if hi > lo {
        (lo, hi)
    } else {
        let d = if lo == 0.0 { 1.0 } else { 0.01 * lo.abs() };
        (lo - d, hi + d)
    }
}

/// An orthographic camera: screen x along `right`, screen y down along −`up`, depth
/// along `forward` (larger is farther), then scaled and shifted into pixels.
#[derive(Debug, Clone, Copy)]
struct Camera {
    right: Vector3<f64>,
    up: Vector3<f64>,
    forward: Vector3<f64>,
    scale: f64,
    offset: [f64; 2],
}

impl Camera {
    /// The camera of `view`, unscaled; an `up` parallel to `look` is replaced by another
    /// axis.
    fn looking(view: &View) -> Self {
        let forward = view.look.try_normalize(f64::MIN_POSITIVE).unwrap_or(Vector3::y());
        let mut right = forward.cross(&view.up);
        for axis in [Vector3::z(), Vector3::y(), Vector3::x()] {
            if right.norm() > 1e-9 {
                break;
            }
            right = forward.cross(&axis);
        }
        let right = right.normalize();
        Camera { right, up: right.cross(&forward), forward, scale: 1.0, offset: [0.0; 2] }
    }

    /// This camera with `scale` pixels per metre and the origin at `offset` pixels.
    fn placed(&self, scale: f64, offset: [f64; 2]) -> Self {
        Camera { scale, offset, ..*self }
    }

    /// `p` in pixels (x right, y down) and its depth (metres, larger is farther).
    fn project(&self, p: &Vector3<f64>) -> [f64; 3] {
        [
            self.offset[0] + self.scale * p.dot(&self.right),
            self.offset[1] - self.scale * p.dot(&self.up),
            p.dot(&self.forward),
        ]
    }

    /// `[min x, min y, max x, max y]` of `points` on the unscaled screen.
    fn extent(&self, points: &[Vector3<f64>]) -> [f64; 4] {
        points.iter().fold([f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY], |e, p| {
            let [x, y, _] = self.project(p);
            [e[0].min(x), e[1].min(y), e[2].max(x), e[3].max(y)]
        })
    }
}

#[cfg(test)]
mod tests;
