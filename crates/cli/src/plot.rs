//! The study's picture: estimated error against wall time, log–log, one curve per knob,
//! written as SVG (for papers and browsers) and PNG (for viewers and reports that take no SVG).
//!
//! Both come from one drawing routine, generic over the plotters backend. The PNG's text
//! is drawn with a DejaVu Sans subset compiled into the binary (`assets/`, licence beside
//! it), because a bitmap needs real glyphs and a fresh machine may have no system font.

use anyhow::{anyhow, Result};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;
use std::sync::Once;

/// One curve: its label and its `(wall time [s], relative error)` points.
pub type Series = (String, Vec<(f64, f64)>);

/// Size of the SVG in its own units; the PNG is drawn at `PNG_SCALE` times this in pixels.
const SIZE: (u32, u32) = (800, 520);
const PNG_SCALE: f64 = 1.5;

static FONT: Once = Once::new();

/// Makes the embedded font plotters' "sans-serif", once per process.
fn register_font() {
    FONT.call_once(|| {
        let bytes: &'static [u8] = include_bytes!("../assets/DejaVuSans-subset.ttf");
        // The file is compiled in and parsed in a test, so failure here is a build defect.
        if plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).is_err() {
            panic!("the embedded DejaVu Sans subset does not parse");
        }
    });
}

/// Writes the plot of `series` as SVG to `svg` and as PNG to `png` (each atomically).
pub fn error_vs_time(svg: &Path, png: &Path, series: &[Series]) -> Result<()> {
    register_font();
    let mut text = String::new();
    {
        let root = SVGBackend::with_string(&mut text, SIZE).into_drawing_area();
        draw(&root, series, 1.0)?;
        root.present().map_err(|e| anyhow!("plot: {e}"))?;
    }
    tetfem_io::write_atomic(svg, |w| w.write_all(text.as_bytes()))?;

    let (w, h) = ((SIZE.0 as f64 * PNG_SCALE) as u32, (SIZE.1 as f64 * PNG_SCALE) as u32);
    let mut rgb = vec![0u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
        draw(&root, series, PNG_SCALE)?;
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

/// Draws the chart on any backend; `k` scales fonts, margins and strokes.
fn draw<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, series: &[Series], k: f64) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let px = |v: f64| (v * k).round() as u32;
    let font = |v: f64| ("sans-serif", v * k);
    let points: Vec<(f64, f64)> =
        series.iter().flat_map(|s| s.1.iter().copied()).filter(|p| p.0 > 0.0 && p.1 > 0.0).collect();
    root.fill(&WHITE).map_err(|e| anyhow!("plot: {e}"))?;
    if points.is_empty() {
        root.titled("no error estimates yet: run at least 3 levels", font(20.0)).map_err(|e| anyhow!("plot: {e}"))?;
        return Ok(());
    }
    let (tmin, tmax) = points.iter().fold((f64::INFINITY, 0.0f64), |(a, b), p| (a.min(p.0), b.max(p.0)));
    let (emin, emax) = points.iter().fold((f64::INFINITY, 0.0f64), |(a, b), p| (a.min(p.1), b.max(p.1)));
    let mut chart = ChartBuilder::on(root)
        .caption("tetfem study: estimated error against wall time", font(22.0))
        .margin(px(15.0))
        .x_label_area_size(px(45.0))
        .y_label_area_size(px(70.0))
        .build_cartesian_2d((tmin / 2.0..tmax * 2.0).log_scale(), (emin / 2.0..emax * 2.0).log_scale())
        .map_err(|e| anyhow!("plot: {e}"))?;
    chart
        .configure_mesh()
        .label_style(font(12.0))
        .axis_desc_style(font(14.0))
        .x_desc("wall time of the run [s]")
        .y_desc("relative error of the quantity of interest")
        .x_label_formatter(&|v| tick(*v))
        .y_label_formatter(&|v| tick(*v))
        .draw()
        .map_err(|e| anyhow!("plot: {e}"))?;
    for (i, (name, pts)) in series.iter().enumerate() {
        let color = Palette99::pick(i).to_rgba();
        let pts: Vec<(f64, f64)> = pts.iter().copied().filter(|p| p.0 > 0.0 && p.1 > 0.0).collect();
        let stroke = px(2.0);
        let legend_len = px(20.0) as i32;
        chart
            .draw_series(LineSeries::new(pts.clone(), color.stroke_width(stroke)))
            .map_err(|e| anyhow!("plot: {e}"))?
            .label(name.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + legend_len, y)], color.stroke_width(stroke)));
        chart
            .draw_series(pts.iter().map(|&p| Circle::new(p, px(4.0), color.filled())))
            .map_err(|e| anyhow!("plot: {e}"))?;
    }
    chart
        .configure_series_labels()
        .label_font(font(13.0))
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(|e| anyhow!("plot: {e}"))?;
    Ok(())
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
            ("linear".to_string(), vec![(0.04, 3.7e-2), (0.55, 6.2e-4)]),
            ("nonlinear".to_string(), vec![(0.22, 2.7e-2), (3.1, 9.0e-3), (55.0, 1.8e-3)]),
        ];
        error_vs_time(&svg, &png_path, &series).unwrap();
        let text = std::fs::read_to_string(&svg).unwrap();
        assert!(text.contains("nonlinear") && text.contains("wall time"));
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
