//! The Ogden model, written in the principal stretches.

use crate::rubber::{self, expm1_minus_x, inverse_transpose, Compressibility, Kinematics, Volumetric};
use crate::{vec_index, LinearElastic, Material, MaterialError, Matrix9};
use nalgebra::{Matrix3, SVector, SymmetricEigen, Vector3};

/// Ogden rubber with N ≤ 6 terms in the deviatoric principal stretches, plus the
/// volumetric part:
///
/// W = Σₚ 2μₚ/αₚ² (λ̄₁^αₚ + λ̄₂^αₚ + λ̄₃^αₚ − 3) + κ/2 ((J² − 1)/2 − ln J),
///
/// with λ̄ᵢ = J^(−1/3) λᵢ, λᵢ² the eigenvalues of C = FᵀF and J = det F. This is the
/// normalization of Abaqus and most fitting tools: the initial shear modulus is
/// μ₀ = Σₚ μₚ whatever the exponents. (Ogden's own form, Σ μₚ'/αₚ (…), has μₚ' = 2μₚ/αₚ.)
///
/// μₚ in Pa, αₚ dimensionless and non-zero. Single μₚ may be negative, as fits often are;
/// only μ₀ > 0 is checked, not stability at large strain (μₚ αₚ > 0 for every term is
/// Ogden's sufficient condition in his normalization; here it reads μₚ > 0).
///
/// The stretches come from a symmetric eigen-decomposition of C − I near rest (where it
/// keeps the digits of small strains, rotated or not) and of C elsewhere.
/// The tangent needs the divided differences (f(c_a) − f(c_b)) / (c_a − c_b) of powers of the
/// eigenvalues, which are written as c_a^(γ−1) expm1(γ t) / expm1(t) with t = ln(c_b / c_a):
/// no difference of nearly equal stretches is ever divided by their gap, so the tangent is
/// exact where stretches coincide (F = I, uniaxial and equibiaxial states) and as accurate
/// where they nearly do. The energy is evaluated without cancellation near rest.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ogden {
    mu: [f64; Ogden::MAX_TERMS],
    alpha: [f64; Ogden::MAX_TERMS],
    terms: usize,
    volumetric: Volumetric,
}

/// The principal values of C = FᵀF and their deviatoric logarithms.
struct Principal {
    /// The eigenvectors Nₐ (columns).
    n: Matrix3<f64>,
    /// cₐ = λₐ².
    c: [f64; 3],
    /// ln cₐ.
    ln_c: [f64; 3],
    /// ln λ̄ₐ = ½ ln cₐ − ⅓ ln J, summing to zero.
    ell: [f64; 3],
}

impl Principal {
    fn of(k: &Kinematics) -> Result<Self, MaterialError> {
        // Near rest C − I keeps the digits of the small strains; far from it (a small F
        // among them, where C − I ≈ −I) C itself does.
        let m = if k.near_rest() { k.e } else { k.f.transpose() * k.f };
        // A 3×3 matrix converges in a few sweeps; the cap only guards against a state the
        // finiteness check let through.
        let eig = SymmetricEigen::try_new(m, f64::EPSILON, 1000).ok_or(MaterialError::Inverted { j: k.j })?;
        let mut c = [0.0; 3];
        let mut ln_c = [0.0; 3];
        for a in 0..3 {
            let v = eig.eigenvalues[a];
            (c[a], ln_c[a]) = if k.near_rest() { (1.0 + v, v.ln_1p()) } else { (v, v.ln()) };
            // A squashed direction whose λ² rounds to zero or below is as flat as J ≤ 0.
            if c[a].is_nan() || c[a] <= 0.0 {
                return Err(MaterialError::Inverted { j: k.j });
            }
        }
        let ln_j3 = (ln_c[0] + ln_c[1] + ln_c[2]) / 6.0;
        let ell = [0.5 * ln_c[0] - ln_j3, 0.5 * ln_c[1] - ln_j3, 0.5 * ln_c[2] - ln_j3];
        Ok(Principal { n: eig.eigenvectors, c, ln_c, ell })
    }
}

impl Ogden {
    /// The most terms a model may have.
    pub const MAX_TERMS: usize = 6;

    /// The model with moduli `mu` (μₚ, Pa) and exponents `alpha` (αₚ), one pair per term, and
    /// its bulk modulus given directly or through Poisson's ratio with μ₀ = Σ μₚ.
    ///
    /// # Errors
    /// [`MaterialError::OgdenTerms`] unless `mu` and `alpha` have the same length, 1 to 6;
    /// [`MaterialError::InvalidConstant`] for a constant that is not finite, αₚ = 0, a bulk
    /// modulus that is not positive, ν outside (−1, 0.5), or Σ μₚ ≤ 0.
    pub fn new(mu: &[f64], alpha: &[f64], compressibility: Compressibility) -> Result<Self, MaterialError> {
        const MODEL: &str = "ogden";
        if mu.len() != alpha.len() || mu.is_empty() || mu.len() > Self::MAX_TERMS {
            return Err(MaterialError::OgdenTerms { mu: mu.len(), alpha: alpha.len() });
        }
        for (p, (&m, &a)) in mu.iter().zip(alpha).enumerate() {
            rubber::require_finite(MODEL, &[(&format!("mu[{p}]"), m), (&format!("alpha[{p}]"), a)])?;
            if a == 0.0 {
                return Err(rubber::invalid(
                    MODEL,
                    format!("alpha[{p}]"),
                    a,
                    "an exponent must be non-zero (the term 2 mu/alpha^2 (...) has no limit there)",
                ));
            }
        }
        let mu0: f64 = mu.iter().sum();
        rubber::require_positive_shear(MODEL, "sum of mu", mu0)?;
        let kappa = compressibility.bulk_modulus(MODEL, mu0)?;
        let mut model = Ogden { mu: [0.0; 6], alpha: [0.0; 6], terms: mu.len(), volumetric: Volumetric { kappa } };
        model.mu[..mu.len()].copy_from_slice(mu);
        model.alpha[..alpha.len()].copy_from_slice(alpha);
        Ok(model)
    }

    /// The moduli μₚ, in Pa.
    pub fn mu(&self) -> &[f64] {
        &self.mu[..self.terms]
    }

    /// The exponents αₚ.
    pub fn alpha(&self) -> &[f64] {
        &self.alpha[..self.terms]
    }

    /// The bulk modulus κ, in Pa.
    pub fn bulk_modulus(&self) -> f64 {
        self.volumetric.kappa
    }

    /// The initial shear modulus μ₀ = Σ μₚ, in Pa.
    pub fn initial_shear_modulus(&self) -> f64 {
        self.mu().iter().sum()
    }

    fn terms(&self) -> impl Iterator<Item = (f64, f64)> + '_ {
        self.mu().iter().copied().zip(self.alpha().iter().copied())
    }

    /// P and (where `with_tangent`) ∂P/∂F; the tangent is zero otherwise.
    ///
    /// With the isochoric energy w(c₁, c₂, c₃) of C's eigenvalues, S = Σₐ 2 w,ₐ Nₐ⊗Nₐ and
    /// 2 ∂S/∂C = Σₐᵦ 4 w,ₐᵦ NₐNₐ⊗NᵦNᵦ + Σₐ≠ᵦ 2 Γₐᵦ (NₐNᵦ⊗NₐNᵦ + NₐNᵦ⊗NᵦNₐ),
    /// Γₐᵦ = (w,ₐ − w,ᵦ)/(cₐ − cᵦ) (its limit where they coincide), pushed to ∂P/∂F with
    /// fₐ = F Nₐ: ∂P/∂F = δ_ik S_JL + Σ 4 w,ₐᵦ vec(fₐNₐ) vec(fᵦNᵦ)ᵀ
    /// + Σₐ<ᵦ 2 Γₐᵦ vᵥ vᵥᵀ with v = vec(fₐNᵦ + fᵦNₐ).
    fn evaluate(&self, f: &Matrix3<f64>, with_tangent: bool) -> Result<(Matrix3<f64>, Matrix9), MaterialError> {
        let k = Kinematics::of(f)?;
        let h = inverse_transpose(f, k.j)?;
        let pr = Principal::of(&k)?;
        let c = pr.c;
        // τₐ (deviatoric principal Kirchhoff stress), 4 w,ₐᵦ and Γₐᵦ (a < b), summed over terms.
        let mut tau = [0.0; 3];
        let mut w2 = Matrix3::<f64>::zeros();
        let mut gamma = [0.0; 3];
        let pairs = [(0, 1), (0, 2), (1, 2)];
        for (mu, alpha) in self.terms() {
            let em1 = pr.ell.map(|l| (alpha * l).exp_m1());
            let mean_em1 = (em1[0] + em1[1] + em1[2]) / 3.0;
            // λ̄ₐ^α and their mean m.
            let pow = em1.map(|v| 1.0 + v);
            let m = 1.0 + mean_em1;
            for a in 0..3 {
                tau[a] += 2.0 * mu / alpha * (em1[a] - mean_em1);
            }
            if !with_tangent {
                continue;
            }
            for a in 0..3 {
                for b in 0..3 {
                    let diag = if a == b { pow[a] } else { 0.0 };
                    w2[(a, b)] += 2.0 * mu / (c[a] * c[b]) * (diag - (pow[a] + pow[b] - m) / 3.0);
                }
            }
            let beta = 0.5 * alpha;
            for (slot, &(a, b)) in pairs.iter().enumerate() {
                // J^(−α/3) (c_a^(β−1) − c_b^(β−1)) / (c_a − c_b).
                let t = pr.ln_c[b] - pr.ln_c[a];
                let dd = if t.abs() <= 1.0 {
                    pow[a] / (c[a] * c[a]) * power_ratio(beta - 1.0, t)
                } else {
                    // Far apart the plain divided difference has no cancellation to fear.
                    (pow[a] / c[a] - pow[b] / c[b]) / (c[a] - c[b])
                };
                gamma[slot] += mu / alpha * (dd + m / (c[a] * c[b]));
            }
        }
        let s_principal = Vector3::new(tau[0] / c[0], tau[1] / c[1], tau[2] / c[2]);
        let fn_ = f * pr.n;
        let pressure = self.volumetric.kirchhoff_pressure(&k);
        let p = fn_ * Matrix3::from_diagonal(&s_principal) * pr.n.transpose() + h * pressure;
        let mut t = Matrix9::zeros();
        if !with_tangent {
            return Ok((p, t));
        }
        for a in 0..3 {
            w2[(a, a)] -= 2.0 * tau[a] / (c[a] * c[a]);
        }
        // vec(fₐ ⊗ Nᵦ).
        let u = |a: usize, b: usize| -> SVector<f64, 9> {
            let m = fn_.column(a) * pr.n.column(b).transpose();
            SVector::<f64, 9>::from_column_slice(m.as_slice())
        };
        let diag = [u(0, 0), u(1, 1), u(2, 2)];
        for a in 0..3 {
            for b in 0..3 {
                t.ger(w2[(a, b)], &diag[a], &diag[b], 1.0);
            }
        }
        for (slot, &(a, b)) in pairs.iter().enumerate() {
            let v = u(a, b) + u(b, a);
            t.ger(2.0 * gamma[slot], &v, &v, 1.0);
        }
        let s = pr.n * Matrix3::from_diagonal(&s_principal) * pr.n.transpose();
        for l in 0..3 {
            for j in 0..3 {
                for i in 0..3 {
                    t[(vec_index(i, j), vec_index(i, l))] += s[(j, l)];
                }
            }
        }
        self.volumetric.add_tangent(&k, &h, &mut t);
        Ok((p, t))
    }
}

/// expm1(γ t) / expm1(t), its limit γ at t = 0: (a^γ − b^γ) / (a − b) = a^(γ−1) times this
/// for t = ln(b / a), and smooth in t, so rounding in t moves it by only ε.
fn power_ratio(gamma: f64, t: f64) -> f64 {
    let d = t.exp_m1();
    if d == 0.0 {
        gamma
    } else {
        (gamma * t).exp_m1() / d
    }
}

impl Material for Ogden {
    fn energy_density(&self, f: &Matrix3<f64>) -> f64 {
        let Ok(k) = Kinematics::of(f) else { return f64::INFINITY };
        let Ok(pr) = Principal::of(&k) else { return f64::INFINITY };
        // Σₐ (λ̄ₐ^α − 1) = Σₐ (e^(α ℓₐ) − 1 − α ℓₐ) since Σₐ ℓₐ = 0: each term of second order.
        let iso: f64 = self
            .terms()
            .map(|(mu, alpha)| {
                2.0 * mu / (alpha * alpha) * pr.ell.iter().map(|&l| expm1_minus_x(alpha * l)).sum::<f64>()
            })
            .sum();
        iso + self.volumetric.energy(&k)
    }

    fn first_piola(&self, f: &Matrix3<f64>) -> Result<Matrix3<f64>, MaterialError> {
        Ok(self.evaluate(f, false)?.0)
    }

    fn first_piola_derivative(&self, f: &Matrix3<f64>) -> Result<Matrix9, MaterialError> {
        Ok(self.evaluate(f, true)?.1)
    }

    fn stress_and_tangent(&self, f: &Matrix3<f64>) -> Result<(Matrix3<f64>, Matrix9), MaterialError> {
        self.evaluate(f, true)
    }

    /// Shear modulus μ₀ = Σ μₚ and λ = κ − 2μ₀/3.
    fn linearized(&self) -> LinearElastic {
        rubber::linearized(self.initial_shear_modulus(), self.volumetric.kappa)
    }

    /// The isochoric part (this model with κ = 0) and U(J) = κ/2 ((J² − 1)/2 − ln J).
    fn volumetric_split(&self) -> Option<crate::VolumetricSplit> {
        let shear = Self { volumetric: Volumetric { kappa: 0.0 }, ..*self };
        Some(crate::VolumetricSplit {
            shear: std::sync::Arc::new(shear),
            volumetric: crate::VolumetricEnergy::Rubber { kappa: self.volumetric.kappa },
        })
    }
}
