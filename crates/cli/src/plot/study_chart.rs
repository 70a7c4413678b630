//! The study's chart: estimated error against wall time, both on log axes drawn by hand
//! (plotters' log axes label too few decades and grid them unevenly): a line and label at
//! every decade, each knob's levels joined in order and numbered, the 1 % and 0.1 %
//! targets as dashed lines, and the legend beside the data, not on it.

use super::{tick, LevelSeries};
use anyhow::{anyhow, Result};
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;

/// Colours of the curves, in order (matplotlib's "tab10": distinct on white, none pale).
const COLOURS: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// The targets drawn as reference lines: relative errors of 1 % and 0.1 %.
const TARGETS: [(f64, &str); 2] = [(1e-2, "1 %"), (1e-3, "0.1 %")];

/// Whole decades (as powers of ten) that hold `lo` to `hi` with a little room on both
/// sides, at least one decade.
pub(super) fn decades(lo: f64, hi: f64) -> (f64, f64) {
    let (a, b) = ((lo / 1.25).log10().floor(), (hi * 1.25).log10().ceil());
    (a, b.max(a + 1.0))
}

/// Draws the chart of `series` on `root`; `k` scales fonts, margins and strokes.
pub(super) fn draw<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, series: &[LevelSeries], k: f64) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let px = |v: f64| (v * k).round() as i32;
    let font = |v: f64| ("sans-serif", v * k);
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("plot: {e}");
    let positive = |p: &&(f64, f64, usize)| p.0 > 0.0 && p.1 > 0.0 && p.0.is_finite() && p.1.is_finite();
    let points: Vec<&(f64, f64, usize)> = series.iter().flat_map(|s| s.1.iter().filter(positive)).collect();
    root.fill(&WHITE).map_err(err)?;
    if points.is_empty() {
        root.titled("no error estimates yet: run at least 2 levels", font(20.0)).map_err(err)?;
        return Ok(());
    }
    let fold = |f: fn(&(f64, f64, usize)) -> f64| {
        points.iter().fold((f64::INFINITY, 0.0f64), |(a, b), p| (a.min(f(p)), b.max(f(p))))
    };
    let (tmin, tmax) = fold(|p| p.0);
    let (emin, emax) = fold(|p| p.1);
    let (x0, x1) = decades(tmin, tmax);
    // Both targets in view, wherever the points lie.
    let (y0, y1) = decades(emin.min(TARGETS[1].0), emax.max(TARGETS[0].0));
    let legend_width = 270.0;
    let mut chart = ChartBuilder::on(root)
        .caption("tetfem study: estimated error against wall time", font(22.0))
        .margin(px(15.0) as u32)
        .margin_right(px(legend_width) as u32)
        .x_label_area_size(px(45.0) as u32)
        .y_label_area_size(px(70.0) as u32)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(err)?;
    // Labels at the whole decades only (key points of an integer range with one more
    // label than decades are the integers), one grid line at each.
    let decade_label = |v: &f64| tick(10f64.powf(v.round()));
    chart
        .configure_mesh()
        .x_labels((x1 - x0) as usize + 1)
        .y_labels((y1 - y0) as usize + 1)
        .max_light_lines(0)
        .bold_line_style(RGBColor(215, 215, 215))
        .label_style(font(12.0))
        .axis_desc_style(font(14.0))
        .x_desc("wall time of the run [s]")
        .y_desc("relative error of the quantity of interest")
        .x_label_formatter(&decade_label)
        .y_label_formatter(&decade_label)
        .draw()
        .map_err(err)?;
    let grey = RGBColor(110, 110, 110);
    for (value, name) in TARGETS {
        let y = value.log10();
        let dash = DashedLineSeries::new([(x0, y), (x1, y)], px(8.0), px(5.0), grey.stroke_width(px(1.5) as u32));
        chart.draw_series(dash).map_err(err)?;
        let label =
            EmptyElement::at((x1, y)) + Text::new(name, (-px(42.0), -px(16.0)), font(12.0).into_font().color(&grey));
        chart.plotting_area().draw(&label).map_err(err)?;
    }
    for (i, (_, pts)) in series.iter().enumerate() {
        let colour = COLOURS[i % COLOURS.len()];
        let mut pts: Vec<&(f64, f64, usize)> = pts.iter().filter(positive).collect();
        pts.sort_by_key(|p| p.2);
        let log = |p: &&(f64, f64, usize)| (p.0.log10(), p.1.log10());
        chart.draw_series(LineSeries::new(pts.iter().map(log), colour.stroke_width(px(2.0) as u32))).map_err(err)?;
        let marker = |p: &&(f64, f64, usize)| {
            EmptyElement::at(log(p))
                + Circle::new((0, 0), px(4.5), colour.filled())
                + Text::new(p.2.to_string(), (px(6.0), -px(17.0)), font(12.0).into_font().color(&colour))
        };
        chart.draw_series(pts.iter().map(marker)).map_err(err)?;
    }
    // The legend, right of the plotting area.
    let (xs, ys) = chart.plotting_area().get_pixel_range();
    let (left, mut y) = (xs.end + px(18.0), ys.start + px(10.0));
    for (i, (name, _)) in series.iter().enumerate() {
        let colour = COLOURS[i % COLOURS.len()];
        root.draw(&PathElement::new(vec![(left, y), (left + px(22.0), y)], colour.stroke_width(px(2.0) as u32)))
            .map_err(err)?;
        root.draw(&Circle::new((left + px(11.0), y), px(4.0), colour.filled())).map_err(err)?;
        root.draw(&Text::new(name.clone(), (left + px(30.0), y - px(8.0)), font(13.0))).map_err(err)?;
        y += px(22.0);
    }
    let dash = DashedPathElement::new(
        vec![(left, y), (left + px(22.0), y)],
        px(6.0),
        px(4.0),
        grey.stroke_width(px(1.5) as u32),
    );
    root.draw(&dash).map_err(err)?;
    root.draw(&Text::new("targets: 1 % and 0.1 %", (left + px(30.0), y - px(8.0)), font(13.0))).map_err(err)?;
    y += px(22.0);
    root.draw(&Text::new("numbers: the level of each point", (left, y - px(8.0)), font(12.0))).map_err(err)?;
    Ok(())
}
