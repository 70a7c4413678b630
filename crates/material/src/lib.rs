#![doc = include_str!("../README.md")]
#![deny(missing_docs)]

mod invariant;
mod linear;
mod neohookean;
mod ogden;
mod rubber;
mod volumetric;

pub use invariant::{MooneyRivlin, Yeoh};
pub use linear::LinearElastic;
pub use neohookean::NeoHookean;
pub use ogden::Ogden;
pub use rubber::Compressibility;
pub use volumetric::{VolumetricEnergy, VolumetricSplit};

use nalgebra::{Matrix3, SMatrix};

/// ∂P/∂F as a 9×9 matrix in the vec(F) convention (see the crate docs).
pub type Matrix9 = SMatrix<f64, 9, 9>;

/// Position of tensor entry `(i, j)` in vec form: column-major, `i + 3 j`.
#[inline]
pub const fn vec_index(i: usize, j: usize) -> usize {
    i + 3 * j
}

/// Why a material could not be built or evaluated.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum MaterialError {
    /// Young's modulus or Poisson's ratio outside the range of a stable isotropic solid.
    #[error("invalid material parameters: {reason}")]
    InvalidParameters {
        /// What is wrong, in words.
        reason: String,
    },
    /// The deformation gradient is inverted or flat (J = det F ≤ 0), where the model's
    /// energy is infinite.
    #[error("inadmissible deformation: det F = {j:e} ≤ 0 (the element is inverted or flat)")]
    Inverted {
        /// The determinant of F.
        j: f64,
    },
    /// A constant of a rubber model ([`MooneyRivlin`], [`Yeoh`], [`Ogden`]) outside the
    /// range its formula allows.
    #[error("{model}: {name} = {value} is not allowed: {allowed}")]
    InvalidConstant {
        /// The model: `mooney_rivlin`, `yeoh` or `ogden`.
        model: &'static str,
        /// The constant as the model names it (`c10`, `mu[2]`, `alpha[0]`, `bulk`,
        /// `poisson`), or the derived quantity that is wrong (`initial shear modulus …`).
        name: String,
        /// The value given, or derived.
        value: f64,
        /// What is allowed, in words.
        allowed: String,
    },
    /// An Ogden model's moduli and exponents do not pair up into 1 to 6 terms.
    #[error(
        "ogden: {mu} moduli (mu) and {alpha} exponents (alpha) given; \
         they must pair up into 1 to 6 terms"
    )]
    OgdenTerms {
        /// How many moduli μₚ were given.
        mu: usize,
        /// How many exponents αₚ were given.
        alpha: usize,
    },
}

/// Lamé constants μ (shear modulus) and λ.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Lame {
    /// Shear modulus μ, in Pa.
    pub mu: f64,
    /// First Lamé parameter λ, in Pa.
    pub lambda: f64,
}

impl Lame {
    /// μ = E / (2(1+ν)), λ = Eν / ((1+ν)(1−2ν)).
    ///
    /// # Errors
    /// [`MaterialError::InvalidParameters`] unless E > 0, −1 < ν < 0.5 and both are finite.
    /// Negative ν (auxetic materials) down to −1 is accepted.
    pub fn from_youngs_poisson(youngs: f64, poisson: f64) -> Result<Lame, MaterialError> {
        if !youngs.is_finite() || youngs <= 0.0 {
            return Err(MaterialError::InvalidParameters {
                reason: format!("Young's modulus must be positive and finite, got {youngs}"),
            });
        }
        if !poisson.is_finite() || poisson <= -1.0 || poisson >= 0.5 {
            return Err(MaterialError::InvalidParameters {
                reason: format!(
                    "Poisson's ratio must satisfy -1 < nu < 0.5, got {poisson} \
                     (0.5 is incompressible, which a displacement-only model cannot represent)"
                ),
            });
        }
        Ok(Lame {
            mu: youngs / (2.0 * (1.0 + poisson)),
            lambda: youngs * poisson / ((1.0 + poisson) * (1.0 - 2.0 * poisson)),
        })
    }
}

/// The ulps of rounding [`Material::energy_density_roundoff`] allows per evaluation: F is
/// a product of two 3×3 matrices, Ψ a sum of a handful of terms.
pub const ROUNDOFF_ULPS: f64 = 16.0;

/// A hyperelastic constitutive model.
///
/// Implementations must be consistent: [`first_piola`](Material::first_piola) is the
/// derivative of [`energy_density`](Material::energy_density) and
/// [`first_piola_derivative`](Material::first_piola_derivative) the derivative of
/// the stress, both in the vec(F) convention of the crate docs.
pub trait Material: Send + Sync {
    /// Energy density Ψ(F) per unit rest volume; `f64::INFINITY` where F is inadmissible.
    fn energy_density(&self, f: &Matrix3<f64>) -> f64;

    /// First Piola–Kirchhoff stress P = ∂Ψ/∂F.
    ///
    /// # Errors
    /// [`MaterialError::Inverted`] where F is inadmissible.
    fn first_piola(&self, f: &Matrix3<f64>) -> Result<Matrix3<f64>, MaterialError>;

    /// Stress differential ∂P/∂F as a 9×9 matrix (see [`Matrix9`]).
    ///
    /// # Errors
    /// [`MaterialError::Inverted`] where F is inadmissible.
    fn first_piola_derivative(&self, f: &Matrix3<f64>) -> Result<Matrix9, MaterialError>;

    /// P and ∂P/∂F together; models override it to share work between the two.
    ///
    /// # Errors
    /// [`MaterialError::Inverted`] where F is inadmissible.
    fn stress_and_tangent(&self, f: &Matrix3<f64>) -> Result<(Matrix3<f64>, Matrix9), MaterialError> {
        Ok((self.first_piola(f)?, self.first_piola_derivative(f)?))
    }

    /// A bound on the rounding error of Ψ evaluated at `f` (whose energy density is
    /// `psi`), per unit rest volume. F itself carries rounding of order ε·|F| from
    /// Ds·Dm⁻¹, which moves Ψ by about |P|·|F|·ε: near rest this dominates, since P → 0
    /// there but not relative to Ψ → 0. A Newton line search takes energy changes below
    /// this bound for noise. The default adds a few ulps of Ψ, for a model whose Ψ is
    /// evaluated without cancellation.
    fn energy_density_roundoff(&self, f: &Matrix3<f64>, psi: f64) -> f64 {
        match self.first_piola(f) {
            Ok(p) => ROUNDOFF_ULPS * f64::EPSILON * (psi.abs() + p.norm() * f.norm()),
            Err(_) => f64::INFINITY,
        }
    }

    /// Whether P is linear in F (so ∂P/∂F is constant and one solve is the answer).
    fn is_linear(&self) -> bool {
        false
    }

    /// The model's linearization at rest, the small-strain model a linear analysis of it
    /// uses: the [`LinearElastic`] whose ∂P/∂F is this model's at F = I (the model itself
    /// for a linear one), so both give the same stress to first order in F − I.
    fn linearized(&self) -> LinearElastic;

    /// The model as Ψ(F) = Ψₛ(F) + U(δ(F)), its bulk part U separated, for the mixed
    /// (locking-free) formulations; `None` for a model that has no such split, which those
    /// formulations then refuse.
    fn volumetric_split(&self) -> Option<VolumetricSplit> {
        None
    }
}

/// The isotropic small-strain tensor μ(δik δjl + δil δjk) + λ δij δkl in vec form.
pub(crate) fn isotropic_tangent(lame: Lame) -> Matrix9 {
    let mut c = Matrix9::zeros();
    for i in 0..3 {
        for j in 0..3 {
            c[(vec_index(i, j), vec_index(i, j))] += lame.mu;
            c[(vec_index(i, j), vec_index(j, i))] += lame.mu;
            if i == j {
                for k in 0..3 {
                    c[(vec_index(i, i), vec_index(k, k))] += lame.lambda;
                }
            }
        }
    }
    c
}

#[cfg(test)]
mod tests;
#[cfg(test)]
mod tests_rubber;
#[cfg(test)]
mod tests_volumetric;
