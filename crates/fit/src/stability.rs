//! Drucker stability of a fitted model along the three test paths.

use crate::model::log_strain_hessian;
use crate::{FitError, Mode, ModelKind};
use serde::{Deserialize, Serialize};

/// Where a model stops being Drucker stable along one test path.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModeStability {
    /// The test path.
    pub mode: Mode,
    /// The smallest stretch above 1 (up to the range's end) where the model is unstable.
    pub first_unstable_tension: Option<f64>,
    /// The largest stretch below 1 (down to the range's start) where it is unstable.
    pub first_unstable_compression: Option<f64>,
}

/// The Drucker stability check of a model over a stretch range, in all three modes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Stability {
    /// The stretches checked, `[min, max]`, min ≤ 1 ≤ max.
    pub range: [f64; 2],
    /// The result per mode.
    pub modes: Vec<ModeStability>,
    /// Whether the model is stable everywhere checked.
    pub stable: bool,
}

/// The default stretch range checked: 0.3 to 5.
pub const DEFAULT_STABILITY_RANGE: [f64; 2] = [0.3, 5.0];

/// Largest step in ln λ between the states checked: features narrower than this (0.2 %
/// in stretch) could be missed; the boundary itself is then found by bisection.
const LOG_STEP: f64 = 2e-3;

/// The model's Drucker stability along the incompressible uniaxial, equibiaxial and
/// pure-shear paths over `range`: at each state the tangent D = ∂²W̃/∂ε² of the energy
/// in the logarithmic strains ε₁, ε₂ (ε₃ = −ε₁ − ε₂) must be positive definite, so that
/// dτ : dε > 0 for every isochoric increment, not just the one of the test. The paths are
/// walked outward from λ = 1 in steps of 0.002 in ln λ and the first failure bisected to
/// 1e-10. A compressible fit is checked on its isochoric energy: the volumetric term only
/// adds stiffness to volume change.
///
/// # Errors
/// [`FitError::InvalidInput`] unless 0 < min ≤ 1 ≤ max and both are finite.
pub fn drucker_stability(kind: ModelKind, p: &[f64], range: [f64; 2]) -> Result<Stability, FitError> {
    let [lo, hi] = range;
    if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && lo <= 1.0 && hi >= 1.0) {
        return Err(FitError::InvalidInput(format!("stability range {lo}..{hi}: it must satisfy 0 < min <= 1 <= max")));
    }
    let modes: Vec<ModeStability> = Mode::ALL
        .into_iter()
        .map(|mode| ModeStability {
            mode,
            first_unstable_tension: first_unstable(kind, p, mode, hi),
            first_unstable_compression: first_unstable(kind, p, mode, lo),
        })
        .collect();
    let stable = modes.iter().all(|m| m.first_unstable_tension.is_none() && m.first_unstable_compression.is_none());
    Ok(Stability { range, modes, stable })
}

/// Whether the model is Drucker stable at stretch `l` of `mode`.
pub fn is_drucker_stable(kind: ModelKind, p: &[f64], mode: Mode, l: f64) -> bool {
    let e = l.ln();
    let (e1, e2) = match mode {
        Mode::Uniaxial => (e, -0.5 * e),
        Mode::Equibiaxial => (e, e),
        Mode::PureShear => (e, 0.0),
    };
    let d = log_strain_hessian(kind, p, e1, e2);
    d[0][0] > 0.0 && d[1][1] > 0.0 && d[0][0] * d[1][1] - d[0][1] * d[1][0] > 0.0
}

/// The first unstable stretch walking from 1 to `end`.
fn first_unstable(kind: ModelKind, p: &[f64], mode: Mode, end: f64) -> Option<f64> {
    let span = end.ln();
    if span == 0.0 {
        return (!is_drucker_stable(kind, p, mode, 1.0)).then_some(1.0);
    }
    let steps = (span.abs() / LOG_STEP).ceil() as usize;
    let at = |i: usize| (span * i as f64 / steps as f64).exp();
    if !is_drucker_stable(kind, p, mode, 1.0) {
        return Some(1.0);
    }
    for i in 1..=steps {
        if !is_drucker_stable(kind, p, mode, at(i)) {
            let (mut good, mut bad) = (at(i - 1).ln(), at(i).ln());
            while (bad - good).abs() > 1e-10 {
                let mid = 0.5 * (good + bad);
                if is_drucker_stable(kind, p, mode, mid.exp()) {
                    good = mid;
                } else {
                    bad = mid;
                }
            }
            return Some(bad.exp());
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Mooney–Rivlin with a strongly negative C₀₁ is stable near rest and unstable in
    /// equibiaxial and pure-shear tension. The boundary is checked against an independent
    /// computation: the energy written from the stretches, its log-strain Hessian by
    /// second differences, and its leading minors, bisected from a fine scan.
    #[test]
    fn negative_c01_mooney_rivlin_is_flagged_where_the_energy_loses_convexity() {
        let p = [0.5e6, -0.2e6];
        let s = drucker_stability(ModelKind::MooneyRivlin, &p, DEFAULT_STABILITY_RANGE).unwrap();
        assert!(!s.stable);
        let energy = |e1: f64, e2: f64| {
            let l = [e1.exp(), e2.exp(), (-(e1 + e2)).exp()];
            let i1: f64 = l.iter().map(|v| v * v).sum();
            let i2: f64 = l.iter().map(|v| v.powi(-2)).sum();
            p[0] * (i1 - 3.0) + p[1] * (i2 - 3.0)
        };
        let stable_by_differences = |mode: Mode, l: f64| {
            let e = l.ln();
            let (e1, e2) = match mode {
                Mode::Uniaxial => (e, -0.5 * e),
                Mode::Equibiaxial => (e, e),
                Mode::PureShear => (e, 0.0),
            };
            let h = 1e-4;
            let w = |a: f64, b: f64| energy(e1 + a, e2 + b);
            let d11 = (w(h, 0.0) - 2.0 * w(0.0, 0.0) + w(-h, 0.0)) / (h * h);
            let d22 = (w(0.0, h) - 2.0 * w(0.0, 0.0) + w(0.0, -h)) / (h * h);
            let d12 = (w(h, h) - w(h, -h) - w(-h, h) + w(-h, -h)) / (4.0 * h * h);
            d11 > 0.0 && d22 > 0.0 && d11 * d22 > d12 * d12
        };
        let mut flagged = 0;
        for m in &s.modes {
            for (end, found) in [(5.0, m.first_unstable_tension), (0.3, m.first_unstable_compression)] {
                // Independent scan: 20000 stretches linearly from 1 to the end.
                let expected = (1..=20000)
                    .map(|i| 1.0 + (end - 1.0) * i as f64 / 20000.0)
                    .find(|&l| !stable_by_differences(m.mode, l));
                match (expected, found) {
                    (None, None) => {}
                    (Some(e), Some(f)) => {
                        flagged += 1;
                        assert!((e - f).abs() < 3e-4, "{} towards {end}: scan {e}, check {f}", m.mode);
                    }
                    _ => panic!("{} towards {end}: scan {expected:?}, check {found:?}", m.mode),
                }
            }
        }
        assert!(flagged >= 2, "{s:?}");
        // Unstable in equibiaxial tension (where the C₀₁ term dominates).
        let eb = s.modes.iter().find(|m| m.mode == Mode::Equibiaxial).unwrap();
        assert!(eb.first_unstable_tension.is_some(), "{s:?}");
    }

    /// Yeoh with C₂₀ < 0: W₁ = C₁₀ + 2C₂₀(Ī₁ − 3) vanishes at Ī₁ − 3 = C₁₀/(−2C₂₀); in
    /// uniaxial tension the tangent fails before that, and it is stable below.
    #[test]
    fn negative_c20_yeoh_is_unstable_in_tension_only() {
        let p = [0.2e6, -0.01e6, 0.0];
        let s = drucker_stability(ModelKind::Yeoh, &p, DEFAULT_STABILITY_RANGE).unwrap();
        assert!(!s.stable);
        let uni = &s.modes[0];
        let l = uni.first_unstable_tension.expect("unstable in uniaxial tension");
        // W₁ = 0 at λ² + 2/λ − 3 = 10: the loss of stability comes no later than that.
        let x_zero = |l: f64| l * l + 2.0 / l - 3.0 - 10.0;
        let (mut a, mut b) = (1.0, 5.0);
        for _ in 0..100 {
            let m = 0.5 * (a + b);
            if x_zero(m) < 0.0 {
                a = m
            } else {
                b = m
            }
        }
        assert!(l > 1.5 && l < a, "first unstable {l}, W1 = 0 at {a}");
        assert!(is_drucker_stable(ModelKind::Yeoh, &p, Mode::Uniaxial, 0.999 * l));
        assert!(!is_drucker_stable(ModelKind::Yeoh, &p, Mode::Uniaxial, 1.001 * l));
    }

    #[test]
    fn positive_constants_are_stable_and_bad_ranges_refused() {
        let s = drucker_stability(ModelKind::MooneyRivlin, &[0.3e6, 0.05e6], DEFAULT_STABILITY_RANGE).unwrap();
        assert!(s.stable, "{s:?}");
        assert!(drucker_stability(ModelKind::Neohookean, &[1e5], [1.2, 5.0]).is_err());
        assert!(drucker_stability(ModelKind::Neohookean, &[1e5], [0.0, 5.0]).is_err());
    }
}
