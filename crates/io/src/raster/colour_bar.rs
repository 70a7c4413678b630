//! The colour bar of a surface picture: the map's gradient, ticks at round values and
//! their labels, in a unit with an SI prefix that keeps the numbers short.

use super::{viridis, Align, Label, RgbImage};

/// What the colours of a picture stand for.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct ColourBar {
    /// The quantity, as the label above the bar names it: `displacement |u|`.
    pub quantity: String,
    /// Its unit (`m`, `Pa`); empty for a pure number.
    pub unit: String,
    /// Whether the unit may take an SI prefix (`mm`, `MPa`) chosen so that the labels have
    /// at most three digits before the point; otherwise labels outside 0.001 to 10⁵ are
    /// written with an exponent.
    pub si_prefix: bool,
}

/// Frame and tick marks.
const INK: [u8; 3] = [60, 60, 60];
/// Ticks on a bar: at most this many (and, with steps of 1, 2 and 5, at least 3).
const TICKS: f64 = 8.0;

impl ColourBar {
    /// Draws the bar over `rect` (`[left, top, right, bottom]`, inclusive) of `image` for
    /// values from `range.0` (bottom row) to `range.1` (top row), a frame around it and
    /// tick marks on its right; returns the labels: the quantity above it (centred on
    /// `label_x`), the ticks' values beside them.
    pub(super) fn draw(&self, image: &mut RgbImage, rect: [u32; 4], range: (f64, f64), label_x: f64) -> Vec<Label> {
        let [left, top, right, bottom] = rect;
        let rows = (bottom - top).max(1) as f64;
        for y in top..=bottom {
            let c = viridis((bottom - y) as f64 / rows);
            for x in left..=right {
                image.set_pixel(x, y, c);
            }
        }
        for x in left - 1..=right + 1 {
            image.set_pixel(x, top - 1, INK);
            image.set_pixel(x, bottom + 1, INK);
        }
        for y in top - 1..=bottom + 1 {
            image.set_pixel(left - 1, y, INK);
            image.set_pixel(right + 1, y, INK);
        }
        let (factor, unit) = self.display_unit(range);
        let name = if unit.is_empty() { self.quantity.clone() } else { format!("{} [{unit}]", self.quantity) };
        let mut labels = vec![Label { text: name, x: label_x, y: top as f64 - 18.0, size: 13.0, align: Align::Centre }];
        let (lo, hi) = (range.0 * factor, range.1 * factor);
        for (value, text) in ticks(lo, hi, !self.si_prefix) {
            let y = (bottom as f64 - (value - lo) / (hi - lo) * rows).round() as u32;
            for x in right + 2..right + 8 {
                image.set_pixel(x, y, INK);
            }
            labels.push(Label { text, x: right as f64 + 12.0, y: y as f64, size: 13.0, align: Align::Left });
        }
        labels
    }

    /// The factor from the values' unit to the one the labels use, and that unit's name.
    pub(super) fn display_unit(&self, range: (f64, f64)) -> (f64, String) {
        let largest = range.0.abs().max(range.1.abs());
        if !self.si_prefix || self.unit.is_empty() || !(largest > 0.0 && largest.is_finite()) {
            return (1.0, self.unit.clone());
        }
        const PREFIXES: [&str; 7] = ["n", "µ", "m", "", "k", "M", "G"];
        let power = ((largest.log10() / 3.0).floor() as i32).clamp(-3, 3);
        (10f64.powi(-3 * power), format!("{}{}", PREFIXES[(power + 3) as usize], self.unit))
    }
}

/// Round values from `lo` to `hi` (steps of 1, 2 or 5 times a power of ten, the smallest
/// that gives at most [`TICKS`] of them) with their labels: as many decimals as the step needs, or with an
/// exponent where `exponent` allows and the values are below 0.001 or from 10⁵ on.
pub(super) fn ticks(lo: f64, hi: f64, exponent: bool) -> Vec<(f64, String)> {
    if !(lo.is_finite() && hi.is_finite() && hi > lo) {
        return Vec::new();
    }
    let raw = (hi - lo) / (TICKS - 1.0);
    let power = raw.log10().floor();
    let base = 10f64.powf(power);
    let step = [1.0, 2.0, 5.0, 10.0].into_iter().map(|m| m * base).find(|&s| s >= raw).unwrap_or(10.0 * base);
    let largest = lo.abs().max(hi.abs());
    let scientific = exponent && !(1e-3..1e5).contains(&largest);
    let decimals = (-(step.log10().floor())).max(0.0) as usize;
    let first = (lo / step).ceil() as i64;
    let last = (hi / step + 1e-9).floor() as i64;
    (first..=last)
        .map(|k| {
            let v = k as f64 * step;
            let text = if k == 0 {
                "0".to_string()
            } else if scientific {
                // Enough digits for the step: 2.5e-4 against a step of 5e-5.
                let digits = (largest.log10().floor() - step.log10().floor()).max(0.0) as usize;
                format!("{v:.digits$e}")
            } else {
                format!("{v:.decimals$}")
            };
            (v, text)
        })
        .collect()
}
