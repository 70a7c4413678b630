//! The study's picture: estimated error against wall time, log–log, one curve per knob,
//! written as SVG (for papers and browsers) and PNG (for viewers and reports that take no SVG).
//!
//! Both come from one drawing routine, generic over the plotters backend. The PNG's text
//! is drawn with a DejaVu Sans subset compiled into the binary (`assets/`, licence beside
//! it), because a bitmap needs real glyphs and a fresh machine may have no system font.

use anyhow::{anyhow, Result};
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;
use std::sync::Once;

mod study_chart;

/// One curve: its label and its `(x, y)` points.
pub type Series = (String, Vec<(f64, f64)>);

/// One knob of a study: its label and its `(wall time [s], relative error, level)` points.
pub type LevelSeries = (String, Vec<(f64, f64, usize)>);

/// Size of the SVG in its own units; the PNG is drawn at `PNG_SCALE` times this in pixels.
const SIZE: (u32, u32) = (800, 520);
const PNG_SCALE: f64 = 1.5;

static FONT: Once = Once::new();

/// Makes the embedded font plotters' "sans-serif", once per process.
pub fn register_font() {
    FONT.call_once(|| {
        let bytes: &'static [u8] = include_bytes!("../assets/DejaVuSans-subset.ttf");
        // The file is compiled in and parsed in a test, so failure here is a build defect.
        if plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).is_err() {
            panic!("the embedded DejaVu Sans subset does not parse");
        }
    });
}

/// A chart that can be drawn on any plotters backend; `k` scales fonts, margins and
/// strokes (1 for the SVG, [`PNG_SCALE`] for the PNG).
trait Chart {
    /// Draws the chart on `root`.
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, k: f64) -> Result<()>
    where
        DB::ErrorType: 'static;
}

/// Writes `chart` as SVG to `svg` and as PNG to `png` (each atomically).
fn write_chart(svg: &Path, png: &Path, chart: &impl Chart) -> Result<()> {
    register_font();
    let mut text = String::new();
    {
        let root = SVGBackend::with_string(&mut text, SIZE).into_drawing_area();
        chart.draw(&root, 1.0)?;
        root.present().map_err(|e| anyhow!("plot: {e}"))?;
    }
    tetfem_io::write_atomic(svg, |w| w.write_all(text.as_bytes()))?;

    let (w, h) = ((SIZE.0 as f64 * PNG_SCALE) as u32, (SIZE.1 as f64 * PNG_SCALE) as u32);
    let mut rgb = vec![0u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
        chart.draw(&root, PNG_SCALE)?;
        root.present().map_err(|e| anyhow!("plot: {e}"))?;
    }
    tetfem_io::write_atomic(png, |out| {
        let mut enc = png::Encoder::new(out, w, h);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut writer = enc.write_header().map_err(std::io::Error::other)?;
        writer.write_image_data(&rgb).map_err(std::io::Error::other)?;
        writer.finish().map_err(std::io::Error::other)
    })?;
    Ok(())
}

/// Writes the study's plot of `series` as SVG to `svg` and as PNG to `png` (each atomically).
pub fn error_vs_time(svg: &Path, png: &Path, series: &[LevelSeries]) -> Result<()> {
    write_chart(svg, png, &ErrorVsTime(series))
}

/// One point of a load path: displacement (m), load factor, and whether the state is
/// unstable (the tangent has a negative eigenvalue there).
pub type PathSample = (f64, f64, bool);

/// Writes the load–displacement curve of an arc-length path (or of load steps) as SVG
/// and PNG: the load factor against `x_label`'s displacement, unstable states in red.
pub fn load_path(svg: &Path, png: &Path, title: &str, x_label: &str, points: &[PathSample]) -> Result<()> {
    write_chart(svg, png, &LoadPath { title, x_label, points })
}

/// Writes curves of quantities against time (s), linear axes, as SVG and PNG: a motion's
/// energies, or a probe's displacement.
pub fn over_time(svg: &Path, png: &Path, title: &str, y_label: &str, curves: &[Series]) -> Result<()> {
    write_chart(svg, png, &OverTime { title, y_label, curves })
}

/// One curve of a fit's chart: its legend label, points `(stretch, stress)`, colour
/// index, and whether it is drawn as data markers, a solid (fitted) or a dashed
/// (predicted) line.
pub struct FitCurve {
    /// Legend label.
    pub label: String,
    /// `(stretch, stress in the chart's unit)`.
    pub points: Vec<(f64, f64)>,
    /// Index into the palette (one colour per test mode).
    pub color: usize,
    /// How it is drawn.
    pub style: FitCurveStyle,
}

/// How a [`FitCurve`] is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FitCurveStyle {
    /// Measured points: markers.
    Data,
    /// The model in a mode it was fitted to: a solid line.
    Fitted,
    /// The model in a mode without data: a dashed line.
    Predicted,
}

/// Writes a fit's chart, nominal stress against stretch for every mode, as SVG and PNG.
pub fn fit_curves(svg: &Path, png: &Path, title: &str, y_label: &str, curves: &[FitCurve]) -> Result<()> {
    write_chart(svg, png, &FitChart { title, y_label, curves })
}

struct FitChart<'a> {
    title: &'a str,
    y_label: &'a str,
    curves: &'a [FitCurve],
}

impl Chart for FitChart<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, k: f64) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let px = |v: f64| (v * k).round() as u32;
        let font = |v: f64| ("sans-serif", v * k);
        let err = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("plot: {e}");
        let finite = |p: &&(f64, f64)| p.0.is_finite() && p.1.is_finite();
        let all: Vec<(f64, f64)> = self.curves.iter().flat_map(|c| c.points.iter().filter(finite).copied()).collect();
        let mut chart = linear_axes(root, self.title, ("stretch", self.y_label), &all, k)?;
        for c in self.curves {
            let color = Palette99::pick(c.color).to_rgba();
            let pts: Vec<(f64, f64)> = c.points.iter().filter(finite).copied().collect();
            let stroke = px(2.0);
            let legend_len = px(20.0) as i32;
            match c.style {
                FitCurveStyle::Data => {
                    chart
                        .draw_series(pts.iter().map(|&p| Circle::new(p, px(3.5), color.filled())))
                        .map_err(err)?
                        .label(c.label.as_str())
                        .legend(move |(x, y)| Circle::new((x + legend_len / 2, y), 4, color.filled()));
                }
                FitCurveStyle::Fitted => {
                    chart
                        .draw_series(LineSeries::new(pts, color.stroke_width(stroke)))
                        .map_err(err)?
                        .label(c.label.as_str())
                        .legend(move |(x, y)| {
                            PathElement::new(vec![(x, y), (x + legend_len, y)], color.stroke_width(2))
                        });
                }
                FitCurveStyle::Predicted => {
                    chart
                        .draw_series(DashedLineSeries::new(pts, px(8.0), px(5.0), color.stroke_width(stroke)))
                        .map_err(err)?
                        .label(c.label.as_str())
                        .legend(move |(x, y)| {
                            PathElement::new(vec![(x, y), (x + legend_len / 3, y)], color.stroke_width(2))
                        });
                }
            }
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .label_font(font(13.0))
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(err)?;
        Ok(())
    }
}

struct OverTime<'a> {
    title: &'a str,
    y_label: &'a str,
    curves: &'a [Series],
}

impl Chart for OverTime<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, k: f64) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let px = |v: f64| (v * k).round() as u32;
        let font = |v: f64| ("sans-serif", v * k);
        let err = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("plot: {e}");
        let finite = |p: &&(f64, f64)| p.0.is_finite() && p.1.is_finite();
        let all: Vec<(f64, f64)> = self.curves.iter().flat_map(|c| c.1.iter().filter(finite).copied()).collect();
        let mut chart = linear_axes(root, self.title, ("time [s]", self.y_label), &all, k)?;
        for (i, (name, points)) in self.curves.iter().enumerate() {
            let color = Palette99::pick(i).to_rgba();
            chart
                .draw_series(LineSeries::new(points.iter().filter(finite).copied(), color.stroke_width(px(2.0))))
                .map_err(err)?
                .label(name.as_str())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
        }
        chart
            .configure_series_labels()
            .label_font(font(13.0))
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(err)?;
        Ok(())
    }
}

/// A white chart with linear axes spanning `points` (and 0) with 5 % padding, its title and
/// axis labels drawn.
fn linear_axes<'a, DB: DrawingBackend>(
    root: &'a DrawingArea<DB, Shift>,
    title: &str,
    (x_label, y_label): (&str, &str),
    points: &[(f64, f64)],
    k: f64,
) -> Result<ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>>
where
    DB::ErrorType: 'static,
{
    let px = |v: f64| (v * k).round() as u32;
    let font = |v: f64| ("sans-serif", v * k);
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("plot: {e}");
    root.fill(&WHITE).map_err(err)?;
    let span = |f: fn(&(f64, f64)) -> f64| {
        let (lo, hi) = points.iter().map(f).fold((0.0f64, 0.0f64), |(a, b), v| (a.min(v), b.max(v)));
        let pad = 0.05 * (hi - lo).max(f64::MIN_POSITIVE);
        (lo - pad)..(hi + pad)
    };
    let mut chart = ChartBuilder::on(root)
        .caption(title, font(20.0))
        .margin(px(15.0))
        .x_label_area_size(px(45.0))
        .y_label_area_size(px(70.0))
        .build_cartesian_2d(span(|p| p.0), span(|p| p.1))
        .map_err(err)?;
    chart
        .configure_mesh()
        .label_style(font(12.0))
        .axis_desc_style(font(14.0))
        .x_desc(x_label)
        .y_desc(y_label)
        .draw()
        .map_err(err)?;
    Ok(chart)
}

struct ErrorVsTime<'a>(&'a [LevelSeries]);

impl Chart for ErrorVsTime<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, k: f64) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        study_chart::draw(root, self.0, k)
    }
}

struct LoadPath<'a> {
    title: &'a str,
    x_label: &'a str,
    points: &'a [PathSample],
}

impl Chart for LoadPath<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, k: f64) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let px = |v: f64| (v * k).round() as u32;
        let font = |v: f64| ("sans-serif", v * k);
        let err = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("plot: {e}");
        let pts: Vec<(f64, f64)> =
            self.points.iter().filter(|p| p.0.is_finite() && p.1.is_finite()).map(|p| (p.0, p.1)).collect();
        let mut chart = linear_axes(root, self.title, (self.x_label, "load factor (1 = the full load)"), &pts, k)?;
        let blue = RGBColor(31, 119, 180);
        let red = RGBColor(214, 39, 40);
        chart.draw_series(LineSeries::new(pts.clone(), blue.stroke_width(px(2.0)))).map_err(err)?;
        let marker = |p: &PathSample| {
            let color = if p.2 { red } else { blue };
            Circle::new((p.0, p.1), px(3.5), color.filled())
        };
        chart
            .draw_series(self.points.iter().filter(|p| p.0.is_finite() && p.1.is_finite()).map(marker))
            .map_err(err)?;
        let legend = [("stable", blue), ("unstable (negative eigenvalue)", red)];
        // Load steps without stability counts have no unstable points to explain.
        let shown = if self.points.iter().any(|p| p.2) { 2 } else { 1 };
        for (i, (name, color)) in legend.iter().take(shown).enumerate() {
            // Top right, under the title: the path starts at the origin, bottom left or
            // right, and rises.
            let y = px(55.0 + 20.0 * i as f64) as i32;
            let x = px(SIZE.0 as f64 - 260.0) as i32;
            root.draw(&Circle::new((x, y), px(4.0), color.filled())).map_err(err)?;
            root.draw(&Text::new(name.to_string(), (x + px(10.0) as i32, y - px(7.0) as i32), font(13.0)))
                .map_err(err)?;
        }
        Ok(())
    }
}

/// A log-axis tick label: plain decimals from 0.001 to 10⁴ (0.01, 0.5, 20), else `1e-5`.
fn tick(v: f64) -> String {
    if (1e-3..1e4).contains(&v.abs()) {
        let s = format!("{v:.3}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        format!("{v:.0e}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decades_hold_the_values_with_room() {
        assert_eq!(study_chart::decades(0.04, 55.0), (-2.0, 2.0));
        assert_eq!(study_chart::decades(0.1, 0.1), (-2.0, 0.0));
        assert_eq!(study_chart::decades(0.3, 0.5), (-1.0, 0.0));
    }

    #[test]
    fn tick_labels() {
        assert_eq!(tick(0.1), "0.1");
        assert_eq!(tick(1.0), "1");
        assert_eq!(tick(20.0), "20");
        assert_eq!(tick(0.005), "0.005");
        assert_eq!(tick(1e-5), "1e-5");
        assert_eq!(tick(1e5), "1e5");
    }

    /// The PNG decodes to the promised size and has dark pixels (text, axes) on white; the
    /// SVG carries the curve labels as text.
    #[test]
    fn writes_svg_and_png() {
        let dir = std::env::temp_dir().join(format!("tetfem-plot-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let (svg, png_path) = (dir.join("p.svg"), dir.join("p.png"));
        let series = vec![
            ("linear".to_string(), vec![(0.04, 3.7e-2, 0), (0.55, 6.2e-4, 1)]),
            ("nonlinear".to_string(), vec![(0.22, 2.7e-2, 0), (3.1, 9.0e-3, 1), (55.0, 1.8e-5, 2)]),
        ];
        error_vs_time(&svg, &png_path, &series).unwrap();
        let text = std::fs::read_to_string(&svg).unwrap();
        assert!(text.contains("nonlinear") && text.contains("wall time"));
        let texts = |attribute: &str| -> Vec<String> {
            text.split("<text")
                .skip(1)
                .filter(|t| t.contains(attribute))
                .map(|t| {
                    let inner = &t[t.find('>').unwrap() + 1..t.find("</text>").unwrap()];
                    inner.trim().to_string()
                })
                .collect()
        };
        // The y axis (its labels right-aligned): every decade from 1e-5 to 0.1 (the
        // points and both targets), each once, and nothing else.
        let mut y = texts("text-anchor=\"end\"");
        y.sort();
        assert_eq!(y, ["0.001", "0.01", "0.1", "1e-4", "1e-5"]);
        // The x axis: the decades of time from 0.01 s to 100 s; the targets; the levels.
        let all = texts("");
        for label in ["0.01", "0.1", "1", "10", "100", "1 %", "0.1 %", "2"] {
            assert!(all.iter().any(|t| t == label), "{label} in {all:?}");
        }
        let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&png_path).unwrap()));
        let mut reader = decoder.read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size()];
        let info = reader.next_frame(&mut buf).unwrap();
        assert_eq!((info.width, info.height), (1200, 780));
        let px = &buf[..info.buffer_size()];
        let dark = px.chunks(3).filter(|c| c.iter().all(|&v| v < 80)).count();
        let white = px.chunks(3).filter(|c| c.iter().all(|&v| v == 255)).count();
        // Glyphs, axes and ticks are a small share of the pixels and the white background most
        // of them: loose bounds that catch a missing part without pinning the layout.
        assert!(dark > 2_000, "too few dark pixels ({dark}): text or axes missing");
        assert!(white > px.len() / 3 / 2, "background not white");
        std::fs::remove_dir_all(&dir).ok();
    }
}
