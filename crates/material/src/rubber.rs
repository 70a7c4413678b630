//! What the rubber models ([`MooneyRivlin`](crate::MooneyRivlin), [`Yeoh`](crate::Yeoh),
//! [`Ogden`](crate::Ogden)) share: the bulk modulus from κ or ν, the volumetric energy
//! U(J) and the volume measures of F, each evaluated without cancellation near rest.

use crate::{vec_index, Lame, LinearElastic, MaterialError, Matrix9};
use nalgebra::Matrix3;

/// How a rubber model resists a change of volume: through its bulk modulus κ directly, or
/// through the small-strain Poisson ratio ν that, with the model's initial shear modulus
/// μ₀, gives κ = 2μ₀(1 + ν) / (3(1 − 2ν)).
///
/// The volumetric energy is U(J) = κ/2 ((J² − 1)/2 − ln J) in every model.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize), serde(rename_all = "snake_case"))]
pub enum Compressibility {
    /// The bulk modulus κ, in Pa: positive and finite.
    Bulk(f64),
    /// Poisson's ratio ν at small strain, −1 < ν < 0.5 (silicone: 0.49 to 0.4999).
    Poisson(f64),
}

impl Compressibility {
    /// κ for a model whose initial shear modulus is `mu0` (already checked positive).
    pub(crate) fn bulk_modulus(self, model: &'static str, mu0: f64) -> Result<f64, MaterialError> {
        match self {
            Compressibility::Bulk(kappa) => {
                if kappa.is_finite() && kappa > 0.0 {
                    Ok(kappa)
                } else {
                    Err(invalid(model, "bulk", kappa, "the bulk modulus must be positive and finite (Pa)"))
                }
            }
            Compressibility::Poisson(nu) => {
                if nu.is_finite() && nu > -1.0 && nu < 0.5 {
                    Ok(2.0 * mu0 * (1.0 + nu) / (3.0 * (1.0 - 2.0 * nu)))
                } else {
                    Err(invalid(
                        model,
                        "poisson",
                        nu,
                        "Poisson's ratio must satisfy -1 < nu < 0.5 (0.5 is incompressible, which \
                         needs a finite bulk modulus here; 0.4999 gives kappa = 5000 mu0)",
                    ))
                }
            }
        }
    }
}

/// The error for constant `name` of `model`.
pub(crate) fn invalid(
    model: &'static str,
    name: impl Into<String>,
    value: f64,
    allowed: impl Into<String>,
) -> MaterialError {
    MaterialError::InvalidConstant { model, name: name.into(), value, allowed: allowed.into() }
}

/// Checks that every constant is finite.
pub(crate) fn require_finite(model: &'static str, constants: &[(&str, f64)]) -> Result<(), MaterialError> {
    for &(name, value) in constants {
        if !value.is_finite() {
            return Err(invalid(model, name, value, "must be a finite number (Pa)"));
        }
    }
    Ok(())
}

/// Checks that the initial shear modulus, `mu0 = formula`, is positive.
pub(crate) fn require_positive_shear(model: &'static str, formula: &str, mu0: f64) -> Result<(), MaterialError> {
    if mu0 > 0.0 && mu0.is_finite() {
        Ok(())
    } else {
        Err(invalid(
            model,
            format!("initial shear modulus {formula}"),
            mu0,
            "must be positive: with mu0 <= 0 the solid has no stiffness against shear at rest",
        ))
    }
}

/// The small-strain model with shear modulus μ₀ and bulk modulus κ.
pub(crate) fn linearized(mu0: f64, kappa: f64) -> LinearElastic {
    LinearElastic::new(Lame { mu: mu0, lambda: kappa - 2.0 * mu0 / 3.0 })
}

/// The measures of F a rubber model needs, each without cancellation near rest.
///
/// They are written in E = C − I = G + Gᵀ + GᵀG (G = F − I) rather than in G: E is zero
/// under a rigid rotation, so a rotated body at small strain keeps its digits too. F carries
/// rounding of order ε, so E is known to ε absolutely, and an energy of second order in E
/// (the forms below) is then known to about ε |E| μ, of the order of |P| ε: what
/// [`Material::energy_density_roundoff`](crate::Material::energy_density_roundoff)'s
/// default allows.
pub(crate) struct Kinematics {
    /// F.
    pub f: Matrix3<f64>,
    /// E = C − I.
    pub e: Matrix3<f64>,
    /// |E|².
    e_norm_squared: f64,
    /// I₂(E) = ½ (tr²E − tr E²).
    i2_e: f64,
    /// det E.
    det_e: f64,
    /// J = det F.
    pub j: f64,
    /// J² − 1.
    pub j2m1: f64,
    /// ln J.
    pub ln_j: f64,
}

impl Kinematics {
    /// The measures of `f`, or the reason it is inadmissible (J ≤ 0, or not finite).
    pub fn of(f: &Matrix3<f64>) -> Result<Self, MaterialError> {
        let j = f.determinant();
        if !(j > 0.0 && j.is_finite() && f.iter().all(|v| v.is_finite())) {
            return Err(MaterialError::Inverted { j });
        }
        let g = f - Matrix3::identity();
        let gt = g.transpose();
        let e = g + gt + gt * g;
        let tr = e.trace();
        let i2_e = 0.5 * (tr * tr - (e * e).trace());
        let det_e = e.determinant();
        // det C = det(I + E) = 1 + tr E + I₂(E) + det E exactly: J² − 1 from it keeps its
        // digits where det F rounds to 1. Far from rest J itself is the accurate one (the
        // terms in E grow like |E|³ and cancel).
        let e_norm_squared = e.norm_squared();
        let y = tr + i2_e + det_e;
        let (j2m1, ln_j) =
            if e_norm_squared <= 1.0 && y.abs() < 0.5 { (y, 0.5 * y.ln_1p()) } else { (j * j - 1.0, j.ln()) };
        Ok(Kinematics { f: *f, e, e_norm_squared, i2_e, det_e, j, j2m1, ln_j })
    }

    /// Whether |E| ≤ 1, where the forms in E are the accurate ones. Beyond, F's own
    /// invariants are: a small F (E ≈ −I) would have terms of order 1 in E cancel to leave
    /// tr C ≪ 1.
    pub fn near_rest(&self) -> bool {
        self.e_norm_squared <= 1.0
    }

    /// J^(2p) − 1 − p (J² − 1), of second order in J² − 1, without cancellation.
    fn pow_minus_linear(&self, p: f64, series: &[f64; SERIES_TERMS]) -> f64 {
        pow1p_minus_linear(self.j2m1, 2.0 * self.ln_j, p, series)
    }

    /// Ī₁ − 3, where Ī₁ = J^(−2/3) tr C.
    ///
    /// Ī₁ and 3 agree to O(|E|²), so near rest the difference is written in E:
    /// tr C − 3 J^(2/3) = −I₂(E) − det E − 3 ((J²)^(1/3) − 1 − ⅓ (J² − 1)), every term of
    /// second order.
    pub fn i1_bar_minus_3(&self) -> f64 {
        if !self.near_rest() {
            return (-2.0 / 3.0 * self.ln_j).exp() * self.f.norm_squared() - 3.0;
        }
        let diff = -self.i2_e - self.det_e - 3.0 * self.pow_minus_linear(1.0 / 3.0, &THIRD_SERIES);
        (-2.0 / 3.0 * self.ln_j).exp() * diff
    }

    /// Ī₂ − 3, where Ī₂ = J^(−4/3) ½ ((tr C)² − tr C²).
    ///
    /// Near rest: I₂(C) − 3 J^(4/3) = −I₂(E) − 2 det E − 3 ((J²)^(2/3) − 1 − ⅔ (J² − 1)),
    /// every term of second order.
    pub fn i2_bar_minus_3(&self) -> f64 {
        if !self.near_rest() {
            let c = self.f.transpose() * self.f;
            let i1 = c.trace();
            return (-4.0 / 3.0 * self.ln_j).exp() * 0.5 * (i1 * i1 - c.norm_squared()) - 3.0;
        }
        let diff = -self.i2_e - 2.0 * self.det_e - 3.0 * self.pow_minus_linear(2.0 / 3.0, &TWO_THIRDS_SERIES);
        (-4.0 / 3.0 * self.ln_j).exp() * diff
    }
}

/// (1 + x)^p − 1 − p x, given ln(1 + x) too and the series coefficients of p
/// ([`binomial_series`]): its Taylor series near 0, where the direct form loses the digits
/// of a second-order quantity.
fn pow1p_minus_linear(x: f64, ln_1p_x: f64, p: f64, series: &[f64; SERIES_TERMS]) -> f64 {
    if x.abs() < 1e-3 {
        // The terms to x⁸ reach ε relative to the first.
        x * x * series.iter().rev().fold(0.0, |acc, &cn| acc * x + cn)
    } else {
        (p * ln_1p_x).exp_m1() - p * x
    }
}

/// The series of (1 + x)^(1/3), computed at compile time.
const THIRD_SERIES: [f64; SERIES_TERMS] = binomial_series(1.0 / 3.0);
/// The series of (1 + x)^(2/3).
const TWO_THIRDS_SERIES: [f64; SERIES_TERMS] = binomial_series(2.0 / 3.0);

/// How many terms of (1 + x)^p − 1 − p x [`pow1p_minus_linear`] sums, from x² on.
const SERIES_TERMS: usize = 7;

/// binom(p, n) for n = 2, 3, …: the coefficients of (1 + x)^p − 1 − p x.
const fn binomial_series(p: f64) -> [f64; SERIES_TERMS] {
    let mut out = [0.0; SERIES_TERMS];
    let mut coeff = p * (p - 1.0) / 2.0;
    let mut n = 0;
    while n < SERIES_TERMS {
        out[n] = coeff;
        let k = (n + 2) as f64;
        coeff *= (p - k) / (k + 1.0);
        n += 1;
    }
    out
}

/// x − ln(1 + x) ≥ 0, given ln(1 + x) too.
pub(crate) fn x_minus_ln_1p(x: f64, ln_1p_x: f64) -> f64 {
    if x.abs() < 1e-3 {
        // x²/2 − x³/3 + …, truncated where the next term is below ε relative to the first.
        x * x * (0.5 - x * (1.0 / 3.0 - x * (0.25 - x * (0.2 - x * (1.0 / 6.0 - x / 7.0)))))
    } else {
        x - ln_1p_x
    }
}

/// eʸ − 1 − y ≥ 0, of second order in y, without cancellation.
pub(crate) fn expm1_minus_x(y: f64) -> f64 {
    if y.abs() < 1e-2 {
        // y²/2! + y³/3! + …: eleven terms reach ε relative to the first at |y| < 1e-2.
        let mut term = y * y / 2.0;
        let mut sum = 0.0;
        for n in 3..14 {
            sum += term;
            term *= y / n as f64;
        }
        sum
    } else {
        y.exp_m1() - y
    }
}

/// The volumetric energy U(J) = κ/2 ((J² − 1)/2 − ln J): convex, zero with zero slope at
/// J = 1, infinite as J → 0⁺, with U'' (1) = κ.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Volumetric {
    pub kappa: f64,
}

impl Volumetric {
    /// U(J) = κ/4 ((J² − 1) − ln J²), of second order in J² − 1 and evaluated as such.
    pub fn energy(&self, k: &Kinematics) -> f64 {
        0.25 * self.kappa * x_minus_ln_1p(k.j2m1, 2.0 * k.ln_j)
    }

    /// J U'(J) = κ/2 (J² − 1), the Kirchhoff pressure: P_vol = J U'(J) F⁻ᵀ.
    pub fn kirchhoff_pressure(&self, k: &Kinematics) -> f64 {
        0.5 * self.kappa * k.j2m1
    }

    /// Adds ∂P_vol/∂F = κ J² F⁻ᵀ ⊗ F⁻ᵀ − J U'(J) ∂F⁻ᵀ/∂F to `c`, `h` being F⁻ᵀ.
    pub fn add_tangent(&self, k: &Kinematics, h: &Matrix3<f64>, c: &mut Matrix9) {
        add_inverse_terms(c, h, self.kappa * (1.0 + k.j2m1), -self.kirchhoff_pressure(k));
    }
}

/// Adds `hh` H ⊗ H + `t` 𝕋 to `c`, where H = F⁻ᵀ and 𝕋_ijkl = H_il H_kj = −∂H_ij/∂F_kl.
pub(crate) fn add_inverse_terms(c: &mut Matrix9, h: &Matrix3<f64>, hh: f64, t: f64) {
    for l in 0..3 {
        for k in 0..3 {
            let col = vec_index(k, l);
            for j in 0..3 {
                for i in 0..3 {
                    c[(vec_index(i, j), col)] += hh * h[(i, j)] * h[(k, l)] + t * h[(i, l)] * h[(k, j)];
                }
            }
        }
    }
}

/// F⁻ᵀ, for F with J > 0.
pub(crate) fn inverse_transpose(f: &Matrix3<f64>, j: f64) -> Result<Matrix3<f64>, MaterialError> {
    Ok(f.try_inverse().ok_or(MaterialError::Inverted { j })?.transpose())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each series agrees with the direct form where both are accurate (|x| ≈ 1e-3, where
    /// the direct form's cancellation costs ε/|x| ≈ 1e-13 relative), and keeps the exact
    /// leading term where the direct form has no digits left.
    #[test]
    fn series_agree_with_the_direct_forms() {
        for x in [9.9e-4, -9.9e-4, 5e-4, -3e-4] {
            let l = f64::ln_1p(x);
            for (p, series) in [(1.0 / 3.0, &THIRD_SERIES), (2.0 / 3.0, &TWO_THIRDS_SERIES)] {
                let direct = (p * l).exp_m1() - p * x;
                let s = pow1p_minus_linear(x, l, p, series);
                assert!((s - direct).abs() <= 1e-11 * direct.abs(), "p {p}, x {x}: {s:e} against {direct:e}");
            }
            assert!((x_minus_ln_1p(x, l) - (x - l)).abs() <= 1e-11 * (x - l));
            let e = x.exp_m1() - x;
            assert!((expm1_minus_x(x) - e).abs() <= 1e-11 * e);
        }
        let x = 1e-9;
        let l = f64::ln_1p(x);
        assert!((pow1p_minus_linear(x, l, 1.0 / 3.0, &THIRD_SERIES) - (-x * x / 9.0)).abs() <= 1e-8 * x * x / 9.0);
        assert!((pow1p_minus_linear(x, l, 2.0 / 3.0, &TWO_THIRDS_SERIES) - (-x * x / 9.0)).abs() <= 1e-8 * x * x / 9.0);
        assert!((x_minus_ln_1p(x, l) - x * x / 2.0).abs() <= 1e-8 * x * x / 2.0);
        assert!((expm1_minus_x(x) - x * x / 2.0).abs() <= 1e-8 * x * x / 2.0);
    }
}
