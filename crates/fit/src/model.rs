//! The models a fit calibrates, their parameters, and their homogeneous responses:
//! closed forms for the incompressible material, and the material crate's own models with
//! the traction-free lateral stretch root-found for a compressible one.

use crate::{FitError, Mode};
use nalgebra::Matrix3;
use serde::{Deserialize, Serialize};
use tetfem_material::{vec_index, Compressibility, Lame, Material, MooneyRivlin, NeoHookean, Ogden, Yeoh};

/// Which strain energy is fitted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ModelKind {
    /// W = μ/2 (Ī₁ − 3); one constant, the shear modulus μ.
    Neohookean,
    /// W = C₁₀ (Ī₁ − 3) + C₀₁ (Ī₂ − 3).
    MooneyRivlin,
    /// W = C₁₀ (Ī₁ − 3) + C₂₀ (Ī₁ − 3)² + C₃₀ (Ī₁ − 3)³.
    Yeoh,
    /// Ogden with two terms, W = Σ 2μₚ/αₚ² (λ̄₁^αₚ + λ̄₂^αₚ + λ̄₃^αₚ − 3).
    Ogden2,
    /// Ogden with three terms.
    Ogden3,
}

impl ModelKind {
    /// Every model, in the order `--compare` lists them.
    pub const ALL: [ModelKind; 5] =
        [ModelKind::Neohookean, ModelKind::MooneyRivlin, ModelKind::Yeoh, ModelKind::Ogden2, ModelKind::Ogden3];

    /// The name the command line spells it with.
    pub fn key(self) -> &'static str {
        match self {
            ModelKind::Neohookean => "neohookean",
            ModelKind::MooneyRivlin => "mooney_rivlin",
            ModelKind::Yeoh => "yeoh",
            ModelKind::Ogden2 => "ogden2",
            ModelKind::Ogden3 => "ogden3",
        }
    }

    /// The model a key names, if any.
    pub fn from_key(key: &str) -> Option<ModelKind> {
        ModelKind::ALL.into_iter().find(|m| m.key() == key)
    }

    /// The number of Ogden terms (0 for the invariant models).
    pub fn ogden_terms(self) -> usize {
        match self {
            ModelKind::Ogden2 => 2,
            ModelKind::Ogden3 => 3,
            _ => 0,
        }
    }

    /// The fitted constants' names, in the order of a parameter vector: `mu` for
    /// Neo-Hookean; `c10`, `c01`; `c10`, `c20`, `c30`; for Ogden `mu[0]`, `mu[1]`, …
    /// then `alpha[0]`, `alpha[1]`, … (the scene's arrays, term by term).
    pub fn parameter_names(self) -> Vec<String> {
        match self {
            ModelKind::Neohookean => vec!["mu".into()],
            ModelKind::MooneyRivlin => vec!["c10".into(), "c01".into()],
            ModelKind::Yeoh => vec!["c10".into(), "c20".into(), "c30".into()],
            ModelKind::Ogden2 | ModelKind::Ogden3 => {
                let n = self.ogden_terms();
                (0..n).map(|i| format!("mu[{i}]")).chain((0..n).map(|i| format!("alpha[{i}]"))).collect()
            }
        }
    }

    /// How many constants the model has.
    pub fn parameter_count(self) -> usize {
        self.parameter_names().len()
    }

    /// Whether parameter `i` is a modulus (Pa) rather than a dimensionless exponent.
    pub fn is_modulus(self, i: usize) -> bool {
        let n = self.ogden_terms();
        n == 0 || i < n
    }

    /// The initial shear modulus μ₀ of parameters `p`.
    pub fn initial_shear_modulus(self, p: &[f64]) -> f64 {
        match self {
            ModelKind::Neohookean => p[0],
            ModelKind::MooneyRivlin => 2.0 * (p[0] + p[1]),
            ModelKind::Yeoh => 2.0 * p[0],
            ModelKind::Ogden2 | ModelKind::Ogden3 => p[..self.ogden_terms()].iter().sum(),
        }
    }
}

impl std::fmt::Display for ModelKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.key())
    }
}

/// How the fitted material changes volume.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Volume {
    /// Exactly incompressible: the closed-form responses, J = 1.
    Incompressible,
    /// Compressible with this small-strain Poisson ratio (−1 < ν < 0.5), as the scene's
    /// `poisson` key sets it: the material crate's model, lateral stretches root-found.
    Poisson(f64),
}

/// The Poisson ratio a scene is given for a material fitted as incompressible: the
/// solver needs a finite bulk modulus, and ν = 0.4999 gives κ = 5000 μ₀, whose homogeneous
/// responses differ from the incompressible ones by about μ₀/κ = 2e-4.
pub const INCOMPRESSIBLE_SCENE_POISSON: f64 = 0.4999;

/// A model and its volume behaviour: what a fit calibrates.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Model {
    /// The strain energy.
    pub kind: ModelKind,
    /// Incompressible, or the Poisson ratio of a compressible fit.
    pub volume: Volume,
}

impl Model {
    /// The material crate's model with constants `p`: the one a scene builds from the
    /// fit's `[[material]]` snippet (ν = [`INCOMPRESSIBLE_SCENE_POISSON`] for an
    /// incompressible fit).
    ///
    /// # Errors
    /// [`FitError::Material`] for constants the model refuses (μ₀ ≤ 0, αₚ = 0, …).
    pub fn material(&self, p: &[f64]) -> Result<Box<dyn Material>, FitError> {
        let nu = match self.volume {
            Volume::Incompressible => INCOMPRESSIBLE_SCENE_POISSON,
            Volume::Poisson(nu) => nu,
        };
        check_length(self.kind, p)?;
        let c = Compressibility::Poisson(nu);
        Ok(match self.kind {
            ModelKind::Neohookean => {
                if !(p[0].is_finite() && p[0] > 0.0) {
                    return Err(FitError::InvalidParameters(format!(
                        "neohookean: mu = {} must be positive and finite",
                        p[0]
                    )));
                }
                Box::new(NeoHookean::new(Lame::from_youngs_poisson(2.0 * p[0] * (1.0 + nu), nu)?))
            }
            ModelKind::MooneyRivlin => Box::new(MooneyRivlin::new(p[0], p[1], c)?),
            ModelKind::Yeoh => Box::new(Yeoh::new(p[0], p[1], p[2], c)?),
            ModelKind::Ogden2 | ModelKind::Ogden3 => {
                let n = self.kind.ogden_terms();
                Box::new(Ogden::new(&p[..n], &p[n..], c)?)
            }
        })
    }

    /// The nominal stress P₁₁ of the homogeneous test `mode` at stretch `stretch`.
    ///
    /// # Errors
    /// [`FitError::Material`] or [`FitError::InvalidParameters`] for constants the model
    /// refuses; [`FitError::NoTractionFreeState`] where a compressible model has no
    /// traction-free lateral stretch.
    pub fn nominal_stress(&self, p: &[f64], mode: Mode, stretch: f64) -> Result<f64, FitError> {
        match self.volume {
            Volume::Incompressible => {
                self.material(p)?;
                Ok(incompressible_stress(self.kind, p, mode, stretch, None))
            }
            Volume::Poisson(_) => Ok(compressible_stress(self.material(p)?.as_ref(), mode, stretch)?.0),
        }
    }
}

fn check_length(kind: ModelKind, p: &[f64]) -> Result<(), FitError> {
    if p.len() == kind.parameter_count() {
        Ok(())
    } else {
        Err(FitError::InvalidParameters(format!("{kind} takes {} constants, got {}", kind.parameter_count(), p.len())))
    }
}

/// The uniaxial, equibiaxial or pure-shear nominal stress of the incompressible model,
/// P₁₁ = (τ₁ − τ₃)/λ₁ (direction 3 is free in every mode), with its derivative with
/// respect to each parameter written into `grad` when given.
///
/// Invariant models: τ₁ − τ₃ = 2(λ₁² − λ₃²)(W₁ + λ₂² W₂), Wᵢ = ∂W/∂Iᵢ. Ogden:
/// τ₁ − τ₃ = Σ 2μₚ/αₚ (λ₁^αₚ − λ₃^αₚ). Both differences are formed without cancellation
/// near λ = 1.
pub(crate) fn incompressible_stress(kind: ModelKind, p: &[f64], mode: Mode, l: f64, grad: Option<&mut [f64]>) -> f64 {
    let [l1, l2, l3] = mode.incompressible_stretches(l);
    let ln1 = l.ln();
    let ln3 = l3.ln();
    // λ₁² − λ₃² = λ₃² expm1(2 ln(λ₁/λ₃)): exact near rest, where both are near 1.
    let a = 2.0 * l3 * l3 * (2.0 * (ln1 - ln3)).exp_m1() / l1;
    // Ī₁ − 3 in each mode, factored so it carries its digits near λ = 1.
    let x = match mode {
        Mode::Uniaxial => (l - 1.0).powi(2) * (l + 2.0) / l,
        Mode::Equibiaxial => (l * l - 1.0).powi(2) * (2.0 * l * l + 1.0) / l.powi(4),
        Mode::PureShear => (l - l.recip()).powi(2),
    };
    match kind {
        ModelKind::Neohookean => {
            if let Some(g) = grad {
                g[0] = 0.5 * a;
            }
            0.5 * a * p[0]
        }
        ModelKind::MooneyRivlin => {
            let l22 = l2 * l2;
            if let Some(g) = grad {
                g[0] = a;
                g[1] = a * l22;
            }
            a * (p[0] + l22 * p[1])
        }
        ModelKind::Yeoh => {
            if let Some(g) = grad {
                g[0] = a;
                g[1] = 2.0 * a * x;
                g[2] = 3.0 * a * x * x;
            }
            a * (p[0] + 2.0 * p[1] * x + 3.0 * p[2] * x * x)
        }
        ModelKind::Ogden2 | ModelKind::Ogden3 => {
            let n = kind.ogden_terms();
            let mut s = 0.0;
            let mut grad = grad;
            for i in 0..n {
                let (mu, al) = (p[i], p[n + i]);
                let p3 = (al * ln3).exp();
                // λ₁^α − λ₃^α and its α-derivative λ₁^α ln λ₁ − λ₃^α ln λ₃.
                let d = p3 * (al * (ln1 - ln3)).exp_m1();
                let dd = (al * ln1).exp() * ln1 - p3 * ln3;
                s += 2.0 * mu / al * d / l1;
                if let Some(g) = grad.as_deref_mut() {
                    g[i] = 2.0 / al * d / l1;
                    g[n + i] = (-2.0 * mu / (al * al) * d + 2.0 * mu / al * dd) / l1;
                }
            }
            s
        }
    }
}

/// The deformation gradient of test `mode` at stretch `l` with lateral stretch `t` along
/// the free direction(s).
pub(crate) fn test_deformation(mode: Mode, l: f64, t: f64) -> Matrix3<f64> {
    match mode {
        Mode::Uniaxial => Matrix3::from_diagonal(&nalgebra::Vector3::new(l, t, t)),
        Mode::Equibiaxial => Matrix3::from_diagonal(&nalgebra::Vector3::new(l, l, t)),
        Mode::PureShear => Matrix3::from_diagonal(&nalgebra::Vector3::new(l, 1.0, t)),
    }
}

/// The nominal stress P₁₁ of `material` in test `mode` at stretch `l`, and the lateral
/// stretch that makes the free direction(s) traction-free, found by Newton's method on
/// P₂₂ (uniaxial, where λ₂ = λ₃ by symmetry) or P₃₃, safeguarded by bisection in a
/// bracket: U(J) → ∞ as J → 0 makes the free stress negative for small lateral stretch,
/// and it is positive for large.
///
/// # Errors
/// [`FitError::NoTractionFreeState`] if no sign change is found, or the material fails
/// to evaluate in the bracket.
pub fn compressible_stress(material: &dyn Material, mode: Mode, l: f64) -> Result<(f64, f64), FitError> {
    let none = || FitError::NoTractionFreeState { mode, stretch: l };
    let free = |t: f64| -> Result<(f64, f64), FitError> {
        let (p, c) = material.stress_and_tangent(&test_deformation(mode, l, t)).map_err(|_| none())?;
        Ok(match mode {
            Mode::Uniaxial => {
                (p[(1, 1)], c[(vec_index(1, 1), vec_index(1, 1))] + c[(vec_index(1, 1), vec_index(2, 2))])
            }
            Mode::Equibiaxial | Mode::PureShear => (p[(2, 2)], c[(vec_index(2, 2), vec_index(2, 2))]),
        })
    };
    let t0 = mode.incompressible_stretches(l)[2];
    let (mut lo, mut hi) = (t0, t0);
    let mut tries = 0;
    while free(lo)?.0 >= 0.0 {
        lo *= 0.5;
        tries += 1;
        if tries > 80 {
            return Err(none());
        }
    }
    while free(hi)?.0 <= 0.0 {
        hi *= 2.0;
        tries += 1;
        if tries > 160 {
            return Err(none());
        }
    }
    let mut t = t0.clamp(lo, hi);
    for _ in 0..200 {
        let (g, dg) = free(t)?;
        if g == 0.0 {
            break;
        }
        if g < 0.0 {
            lo = t;
        } else {
            hi = t;
        }
        let newton = t - g / dg;
        let next = if dg > 0.0 && newton > lo && newton < hi { newton } else { 0.5 * (lo + hi) };
        let done = (next - t).abs() <= 4.0 * f64::EPSILON * t || hi - lo <= 4.0 * f64::EPSILON * t;
        t = next;
        if done {
            break;
        }
    }
    let p = material.first_piola(&test_deformation(mode, l, t)).map_err(|_| none())?;
    Ok((p[(0, 0)], t))
}

/// The Hessian of W̃(ε₁, ε₂) = W(e^ε₁, e^ε₂, e^−(ε₁+ε₂)), the incompressible energy in the
/// logarithmic strains of directions 1 and 2: the tangent D of dτ : dε = dεᵀ D dε for
/// isochoric increments (the pressure does no work on them). Drucker stability at a
/// state is D positive definite.
///
/// Invariant models: with aⱼ = ∂I₁/∂εⱼ = 2(λⱼ² − λ₃²) and bⱼ = ∂I₂/∂εⱼ = 2(λ₃⁻² − λⱼ⁻²),
/// Dᵢⱼ = Σ W_IJ (∂I/∂εᵢ)(∂J/∂εⱼ) + W₁ (4λᵢ²δᵢⱼ + 4λ₃²) + W₂ (4λᵢ⁻²δᵢⱼ + 4λ₃⁻²).
/// Ogden: Dᵢⱼ = Σₚ 2μₚ (λᵢ^αₚ δᵢⱼ + λ₃^αₚ).
pub(crate) fn log_strain_hessian(kind: ModelKind, p: &[f64], e1: f64, e2: f64) -> [[f64; 2]; 2] {
    let l = [e1.exp(), e2.exp()];
    let l3 = (-(e1 + e2)).exp();
    let mut d = [[0.0; 2]; 2];
    let n = kind.ogden_terms();
    if n > 0 {
        for k in 0..n {
            let (mu, al) = (p[k], p[n + k]);
            let p3 = l3.powf(al);
            for i in 0..2 {
                for j in 0..2 {
                    d[i][j] += 2.0 * mu * (if i == j { l[i].powf(al) } else { 0.0 } + p3);
                }
            }
        }
        return d;
    }
    let i1 = l[0] * l[0] + l[1] * l[1] + l3 * l3;
    let x = i1 - 3.0;
    let (w1, w2, w11) = match kind {
        ModelKind::Neohookean => (0.5 * p[0], 0.0, 0.0),
        ModelKind::MooneyRivlin => (p[0], p[1], 0.0),
        ModelKind::Yeoh => (p[0] + 2.0 * p[1] * x + 3.0 * p[2] * x * x, 0.0, 2.0 * p[1] + 6.0 * p[2] * x),
        ModelKind::Ogden2 | ModelKind::Ogden3 => unreachable!("handled above"),
    };
    let a = [2.0 * (l[0] * l[0] - l3 * l3), 2.0 * (l[1] * l[1] - l3 * l3)];
    for i in 0..2 {
        for j in 0..2 {
            let delta = if i == j { 1.0 } else { 0.0 };
            d[i][j] = w11 * a[i] * a[j]
                + w1 * (4.0 * l[i] * l[i] * delta + 4.0 * l3 * l3)
                + w2 * (4.0 * delta / (l[i] * l[i]) + 4.0 / (l3 * l3));
        }
    }
    d
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params(kind: ModelKind) -> Vec<f64> {
        match kind {
            ModelKind::Neohookean => vec![0.4e6],
            ModelKind::MooneyRivlin => vec![0.15e6, 0.03e6],
            ModelKind::Yeoh => vec![0.18e6, -2e3, 60.0],
            ModelKind::Ogden2 => vec![0.35e6, 2e3, 1.6, 4.5],
            ModelKind::Ogden3 => vec![0.4e6, 3e3, -8e3, 1.3, 5.0, -2.0],
        }
    }

    const STRETCHES: [f64; 6] = [0.45, 0.8, 0.999, 1.001, 1.7, 3.5];

    /// The analytic parameter derivatives against central differences of the stress.
    #[test]
    fn parameter_gradient_matches_differences() {
        for kind in ModelKind::ALL {
            let p = params(kind);
            for mode in Mode::ALL {
                for l in STRETCHES {
                    let mut g = vec![0.0; p.len()];
                    let s = incompressible_stress(kind, &p, mode, l, Some(&mut g));
                    for j in 0..p.len() {
                        let h = 1e-5 * p[j].abs();
                        let (mut pp, mut pm) = (p.clone(), p.clone());
                        pp[j] += h;
                        pm[j] -= h;
                        let fd = (incompressible_stress(kind, &pp, mode, l, None)
                            - incompressible_stress(kind, &pm, mode, l, None))
                            / (2.0 * h);
                        // Truncation (h² terms) plus the rounding of s carried by 1/h.
                        let allowed = 1e-7 * g[j].abs() + 64.0 * f64::EPSILON * s.abs() / h;
                        assert!(
                            (g[j] - fd).abs() <= allowed,
                            "{kind} {mode} λ={l} d/d{}: {} vs {fd}",
                            kind.parameter_names()[j],
                            g[j]
                        );
                    }
                }
            }
        }
    }

    /// The closed forms against the material crate's compressible model at κ/μ₀ = 1e6,
    /// its lateral stretch root-found: they agree to the compressibility error, of order
    /// μ₀/κ.
    #[test]
    fn closed_forms_match_the_material_crate_nearly_incompressible() {
        // κ = 2μ₀(1 + ν)/(3(1 − 2ν)) = 1e6 μ₀.
        let nu = (1.5e6 - 1.0) / (3e6 + 1.0);
        for kind in ModelKind::ALL {
            let p = params(kind);
            let model = Model { kind, volume: Volume::Poisson(nu) };
            let mu0 = kind.initial_shear_modulus(&p);
            for mode in Mode::ALL {
                for l in STRETCHES {
                    let closed = incompressible_stress(kind, &p, mode, l, None);
                    let (p11, t) = compressible_stress(model.material(&p).unwrap().as_ref(), mode, l).unwrap();
                    let t_inc = mode.incompressible_stretches(l)[2];
                    assert!((t - t_inc).abs() < 1e-4 * t_inc, "{kind} {mode} λ={l}: lateral {t} vs {t_inc}");
                    // The volume change, and with it the error, is of order |P|/κ.
                    let kappa = 1e6 * mu0;
                    let tol = (2e-5 + 5.0 * closed.abs() / kappa) * closed.abs().max(mu0 * (l - 1.0).abs());
                    assert!((p11 - closed).abs() <= tol, "{kind} {mode} λ={l}: material {p11} vs closed form {closed}");
                }
            }
        }
    }

    /// A compressible material's traction-free state: the free stress vanishes there and
    /// the volume changes (ν = 0.3 is far from incompressible).
    #[test]
    fn compressible_lateral_stretch_is_traction_free() {
        let model = Model { kind: ModelKind::MooneyRivlin, volume: Volume::Poisson(0.3) };
        let m = model.material(&[0.2e6, 0.05e6]).unwrap();
        for mode in Mode::ALL {
            for l in [0.6, 1.4, 2.5] {
                let (_, t) = compressible_stress(m.as_ref(), mode, l).unwrap();
                let p = m.first_piola(&test_deformation(mode, l, t)).unwrap();
                let free = if mode == Mode::Uniaxial { p[(1, 1)] } else { p[(2, 2)] };
                assert!(free.abs() < 1e-8 * 0.5e6, "{mode} λ={l}: free stress {free}");
                let j = test_deformation(mode, l, t).determinant();
                assert!((j - 1.0).abs() > 1e-2, "{mode} λ={l}: J = {j} should differ from 1 at ν = 0.3");
            }
        }
    }

    /// The analytic log-strain Hessian against second differences of the energy written
    /// from the stretches.
    #[test]
    fn log_strain_hessian_matches_energy_differences() {
        fn energy(kind: ModelKind, p: &[f64], e1: f64, e2: f64) -> f64 {
            let l = [e1.exp(), e2.exp(), (-(e1 + e2)).exp()];
            let i1: f64 = l.iter().map(|v| v * v).sum();
            let i2: f64 = l.iter().map(|v| v.powi(-2)).sum();
            match kind {
                ModelKind::Neohookean => 0.5 * p[0] * (i1 - 3.0),
                ModelKind::MooneyRivlin => p[0] * (i1 - 3.0) + p[1] * (i2 - 3.0),
                ModelKind::Yeoh => p[0] * (i1 - 3.0) + p[1] * (i1 - 3.0).powi(2) + p[2] * (i1 - 3.0).powi(3),
                _ => {
                    let n = kind.ogden_terms();
                    (0..n)
                        .map(|k| {
                            2.0 * p[k] / p[n + k].powi(2) * (l.iter().map(|v| v.powf(p[n + k])).sum::<f64>() - 3.0)
                        })
                        .sum()
                }
            }
        }
        for kind in ModelKind::ALL {
            let p = params(kind);
            for (e1, e2) in [(0.3, -0.15), (-0.4, 0.2), (0.5, 0.5), (0.7, 0.0), (0.1, -0.6)] {
                let d = log_strain_hessian(kind, &p, e1, e2);
                let h = 1e-4;
                let w = |a: f64, b: f64| energy(kind, &p, e1 + a, e2 + b);
                let fd = [
                    [
                        (w(h, 0.0) - 2.0 * w(0.0, 0.0) + w(-h, 0.0)) / (h * h),
                        (w(h, h) - w(h, -h) - w(-h, h) + w(-h, -h)) / (4.0 * h * h),
                    ],
                    [0.0, (w(0.0, h) - 2.0 * w(0.0, 0.0) + w(0.0, -h)) / (h * h)],
                ];
                let scale = d[0][0].abs() + d[1][1].abs();
                for (i, j) in [(0, 0), (0, 1), (1, 1)] {
                    assert!(
                        (d[i][j] - fd[i][j]).abs() < 1e-5 * scale,
                        "{kind} ({e1},{e2}) D{i}{j}: {} vs {}",
                        d[i][j],
                        fd[i][j]
                    );
                }
                assert_eq!(d[0][1], d[1][0]);
            }
        }
    }
}
