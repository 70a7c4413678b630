//! The split of a model's energy into the bulk part that locks and the rest, for the
//! mixed (locking-free) formulations of the assembly crate.

use crate::{vec_index, Material, MaterialError, Matrix9};
use nalgebra::Matrix3;
use std::sync::Arc;

/// The bulk part U of a model's energy, as a function of the volume change
/// δ = (volume ratio) − 1.
///
/// It is the part whose stiffness is the large modulus (λ or κ) of a nearly incompressible
/// solid: evaluated pointwise it over-constrains low-order elements (volumetric locking);
/// a mixed formulation evaluates it with a volume change averaged over a patch instead.
/// Everything here works in δ rather than the ratio itself so that small strains keep
/// their digits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum VolumetricEnergy {
    /// U = κ/2 ((J² − 1)/2 − ln J), δ = J − 1: the rubber models' ([`MooneyRivlin`](crate::MooneyRivlin),
    /// [`Yeoh`](crate::Yeoh), [`Ogden`](crate::Ogden)).
    Rubber {
        /// Bulk modulus κ, in Pa.
        kappa: f64,
    },
    /// U = λ/2 (ln J)², δ = J − 1: compressible [`NeoHookean`](crate::NeoHookean)'s.
    LogSquared {
        /// Lamé's λ, in Pa.
        lambda: f64,
    },
    /// U = λ/2 δ², δ = tr(F − I) (the linearized volume change):
    /// [`LinearElastic`](crate::LinearElastic)'s.
    Quadratic {
        /// Lamé's λ, in Pa.
        lambda: f64,
    },
}

impl VolumetricEnergy {
    /// Whether δ is det F − 1 (else it is tr(F − I), linear in F).
    pub fn is_finite_strain(&self) -> bool {
        !matches!(self, VolumetricEnergy::Quadratic { .. })
    }

    /// δ(F): det F − 1, evaluated as tr G + I₂(G) + det G with G = F − I (exact, and
    /// free of the cancellation of det F − 1 near rest); tr(F − I) for the linear model.
    pub fn volume_change(&self, f: &Matrix3<f64>) -> f64 {
        let g = f - Matrix3::identity();
        let tr = g.trace();
        if self.is_finite_strain() {
            tr + 0.5 * (tr * tr - (g * g).trace()) + g.determinant()
        } else {
            tr
        }
    }

    /// ∂δ/∂F: the cofactor matrix J F⁻ᵀ (computed without inverting F), or I.
    pub fn volume_change_gradient(&self, f: &Matrix3<f64>) -> Matrix3<f64> {
        if self.is_finite_strain() {
            cofactor(f)
        } else {
            Matrix3::identity()
        }
    }

    /// ∂²δ/∂F² in the vec(F) convention: ∂²J/∂F_ij∂F_kl = ε_ikm ε_jln F_mn, or zero.
    pub fn volume_change_hessian(&self, f: &Matrix3<f64>) -> Matrix9 {
        let mut h = Matrix9::zeros();
        if !self.is_finite_strain() {
            return h;
        }
        for i in 0..3 {
            for k in 0..3 {
                if i == k {
                    continue;
                }
                let m = 3 - i - k;
                let sik = levi_civita(i, k, m);
                for j in 0..3 {
                    for l in 0..3 {
                        if j == l {
                            continue;
                        }
                        let n = 3 - j - l;
                        h[(vec_index(i, j), vec_index(k, l))] = sik * levi_civita(j, l, n) * f[(m, n)];
                    }
                }
            }
        }
        h
    }

    /// U(δ) per unit rest volume; infinite where a finite-strain U is undefined (δ ≤ −1).
    pub fn energy(&self, delta: f64) -> f64 {
        match *self {
            VolumetricEnergy::Rubber { kappa } => {
                if delta.is_nan() || delta <= -1.0 {
                    return f64::INFINITY;
                }
                // (J² − 1)/2 − ln J = x/2 − ln(1 + x)/2 with x = J² − 1 = δ(2 + δ).
                let x = delta * (2.0 + delta);
                0.25 * kappa * crate::rubber::x_minus_ln_1p(x, 2.0 * delta.ln_1p())
            }
            VolumetricEnergy::LogSquared { lambda } => {
                if delta.is_nan() || delta <= -1.0 {
                    return f64::INFINITY;
                }
                let l = delta.ln_1p();
                0.5 * lambda * l * l
            }
            VolumetricEnergy::Quadratic { lambda } => 0.5 * lambda * delta * delta,
        }
    }

    /// U'(δ): the pressure the bulk part carries (mean Cauchy stress, positive in tension,
    /// for the finite-strain forms; λ tr ε for the linear one).
    ///
    /// # Errors
    /// [`MaterialError::Inverted`] where a finite-strain U is undefined (δ ≤ −1).
    pub fn pressure(&self, delta: f64) -> Result<f64, MaterialError> {
        let j = self.admissible(delta)?;
        Ok(match *self {
            // κ/2 (J − 1/J) = κ/2 δ(2 + δ)/J
            VolumetricEnergy::Rubber { kappa } => 0.5 * kappa * delta * (2.0 + delta) / j,
            VolumetricEnergy::LogSquared { lambda } => lambda * delta.ln_1p() / j,
            VolumetricEnergy::Quadratic { lambda } => lambda * delta,
        })
    }

    /// U''(δ).
    ///
    /// # Errors
    /// [`MaterialError::Inverted`] where a finite-strain U is undefined (δ ≤ −1).
    pub fn stiffness(&self, delta: f64) -> Result<f64, MaterialError> {
        let j = self.admissible(delta)?;
        Ok(match *self {
            VolumetricEnergy::Rubber { kappa } => 0.5 * kappa * (1.0 + 1.0 / (j * j)),
            VolumetricEnergy::LogSquared { lambda } => lambda * (1.0 - delta.ln_1p()) / (j * j),
            VolumetricEnergy::Quadratic { lambda } => lambda,
        })
    }

    /// 1 + δ, or the error for an inadmissible finite-strain state.
    fn admissible(&self, delta: f64) -> Result<f64, MaterialError> {
        let j = 1.0 + delta;
        if self.is_finite_strain() && (delta.is_nan() || delta <= -1.0 || !j.is_finite()) {
            return Err(MaterialError::Inverted { j });
        }
        Ok(j)
    }

    /// A bound on the rounding of V·U(δ̄) per unit rest volume, as
    /// [`Material::energy_density_roundoff`] bounds Ψ's: a few ulps of U, plus the
    /// change |U'|·ε(1 + |δ|) that the rounding of δ itself makes.
    pub fn energy_roundoff(&self, delta: f64, u: f64) -> f64 {
        let slope = self.pressure(delta).map_or(f64::INFINITY, f64::abs);
        crate::ROUNDOFF_ULPS * f64::EPSILON * (u.abs() + slope * (1.0 + delta.abs()))
    }
}

/// ε_ikm for a permutation of (0, 1, 2).
fn levi_civita(i: usize, k: usize, m: usize) -> f64 {
    if (i + 1) % 3 == k && (k + 1) % 3 == m {
        1.0
    } else {
        -1.0
    }
}

/// The cofactor matrix of F, ∂ det F/∂F.
fn cofactor(f: &Matrix3<f64>) -> Matrix3<f64> {
    let c0 = f.column(0);
    let c1 = f.column(1);
    let c2 = f.column(2);
    // The columns of cof F are the cross products of F's other two columns.
    Matrix3::from_columns(&[c1.cross(&c2), c2.cross(&c0), c0.cross(&c1)])
}

/// A model written as Ψ(F) = Ψₛ(F) + U(δ(F)): the shear part Ψₛ, itself a [`Material`],
/// and the bulk part U that a mixed formulation averages.
#[derive(Clone)]
pub struct VolumetricSplit {
    /// Ψₛ: the model without its bulk part (its stiffness is of order μ, so it does not
    /// lock). For the rubber models it is the isochoric part.
    pub shear: Arc<dyn Material>,
    /// U.
    pub volumetric: VolumetricEnergy,
}

impl std::fmt::Debug for VolumetricSplit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("VolumetricSplit").field("volumetric", &self.volumetric).finish_non_exhaustive()
    }
}
