use crate::{vec_index, Lame, LinearElastic, Material, MaterialError, Matrix9};
use nalgebra::Matrix3;

/// Compressible Neo-Hookean elasticity.
///
/// Ψ = μ/2 (tr FᵀF − 3) − μ ln J + λ/2 (ln J)², J = det F, so
/// P = μ(F − F⁻ᵀ) + λ ln J F⁻ᵀ and
/// ∂P_ij/∂F_kl = μ δik δjl + (μ − λ ln J) F⁻¹_jk F⁻¹_li + λ F⁻ᵀ_ij F⁻ᵀ_kl.
/// Its tangent at F = I equals [`LinearElastic`](crate::LinearElastic)'s, so both agree
/// for small loads. The energy is infinite for J ≤ 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NeoHookean {
    lame: Lame,
}

impl NeoHookean {
    /// The model with the given Lamé constants.
    pub fn new(lame: Lame) -> Self {
        NeoHookean { lame }
    }

    /// Its Lamé constants.
    pub fn lame(&self) -> Lame {
        self.lame
    }

    /// F⁻ᵀ and ln J, or the reason F is inadmissible.
    fn inverse_transpose(f: &Matrix3<f64>) -> Result<(Matrix3<f64>, f64), MaterialError> {
        let j = f.determinant();
        if j.is_nan() || j <= 0.0 || j.is_infinite() {
            return Err(MaterialError::Inverted { j });
        }
        let inv = f.try_inverse().ok_or(MaterialError::Inverted { j })?;
        Ok((inv.transpose(), NearRest::of(f, j).ln_j))
    }

    fn tangent_from(&self, f_inv_t: &Matrix3<f64>, ln_j: f64) -> Matrix9 {
        let Lame { mu, lambda } = self.lame;
        let f_inv = f_inv_t.transpose();
        let shift = mu - lambda * ln_j;
        let mut c = Matrix9::zeros();
        for l in 0..3 {
            for k in 0..3 {
                let col = vec_index(k, l);
                for j in 0..3 {
                    for i in 0..3 {
                        c[(vec_index(i, j), col)] =
                            shift * f_inv[(j, k)] * f_inv[(l, i)] + lambda * f_inv_t[(i, j)] * f_inv_t[(k, l)];
                    }
                }
                c[(col, col)] += mu;
            }
        }
        c
    }
}

/// The invariants of G = F − I that Neo-Hookean's energy needs, each computed without
/// cancellation at small strain.
struct NearRest {
    /// |G|².
    g_norm_squared: f64,
    /// I₂(G) = ½ (tr²G − tr G²).
    i2: f64,
    det_g: f64,
    /// ln J.
    ln_j: f64,
    /// J − 1 − ln J ≥ 0.
    jm1_minus_ln_j: f64,
}

impl NearRest {
    /// For F with determinant `j` > 0.
    fn of(f: &Matrix3<f64>, j: f64) -> Self {
        let g = f - Matrix3::identity();
        let tr = g.trace();
        let i2 = 0.5 * (tr * tr - (g * g).trace());
        let det_g = g.determinant();
        // det(I + G) = 1 + tr G + I₂ + det G, exactly; J − 1 from it keeps its digits
        // where det F rounds to 1.
        let jm1 = tr + i2 + det_g;
        let (ln_j, jm1_minus_ln_j) = if jm1.abs() < 1e-3 {
            // x − ln(1 + x) = x²/2 − x³/3 + …, truncated where the next term is below ε
            // relative to the first.
            let x = jm1;
            let series = x * x * (0.5 - x * (1.0 / 3.0 - x * (0.25 - x * (0.2 - x * (1.0 / 6.0 - x / 7.0)))));
            (x.ln_1p(), series)
        } else if jm1.abs() < 0.5 {
            let l = jm1.ln_1p();
            (l, jm1 - l)
        } else {
            // Far from rest J itself is accurate, and J − 1 is not when J is tiny.
            let l = j.ln();
            (l, (j - 1.0) - l)
        };
        NearRest { g_norm_squared: g.norm_squared(), i2, det_g, ln_j, jm1_minus_ln_j }
    }
}

impl Material for NeoHookean {
    fn energy_density(&self, f: &Matrix3<f64>) -> f64 {
        let j = f.determinant();
        // NaN also lands here: an undefined state is as inadmissible as an inverted one.
        if j.is_nan() || j <= 0.0 {
            return f64::INFINITY;
        }
        let Lame { mu, lambda } = self.lame;
        // Written in G = F − I, μ/2 (tr FᵀF − 3) − μ ln J = μ/2 |G|² − μ (I₂ + det G) +
        // μ (J − 1 − ln J): every term is of second order near rest. The textbook form
        // cancels terms of order μ there, leaving roundoff of ε·μ that small loads'
        // energy changes fall below, and Newton's line search could not see them.
        let g = NearRest::of(f, j);
        0.5 * mu * g.g_norm_squared - mu * (g.i2 + g.det_g) + mu * g.jm1_minus_ln_j + 0.5 * lambda * g.ln_j * g.ln_j
    }

    fn first_piola(&self, f: &Matrix3<f64>) -> Result<Matrix3<f64>, MaterialError> {
        let (f_inv_t, ln_j) = Self::inverse_transpose(f)?;
        let Lame { mu, lambda } = self.lame;
        Ok((f - f_inv_t) * mu + f_inv_t * (lambda * ln_j))
    }

    fn first_piola_derivative(&self, f: &Matrix3<f64>) -> Result<Matrix9, MaterialError> {
        let (f_inv_t, ln_j) = Self::inverse_transpose(f)?;
        Ok(self.tangent_from(&f_inv_t, ln_j))
    }

    fn stress_and_tangent(&self, f: &Matrix3<f64>) -> Result<(Matrix3<f64>, Matrix9), MaterialError> {
        let (f_inv_t, ln_j) = Self::inverse_transpose(f)?;
        let Lame { mu, lambda } = self.lame;
        Ok(((f - f_inv_t) * mu + f_inv_t * (lambda * ln_j), self.tangent_from(&f_inv_t, ln_j)))
    }

    /// Its tangent at rest is the isotropic small-strain one with the same Lamé constants.
    fn linearized(&self) -> LinearElastic {
        LinearElastic::new(self.lame)
    }

    /// Ψₛ = μ/2 (tr FᵀF − 3) − μ ln J (this model with λ = 0) and U = λ/2 (ln J)²: the
    /// split that moves all of λ, the modulus that locks, into U.
    fn volumetric_split(&self) -> Option<crate::VolumetricSplit> {
        Some(crate::VolumetricSplit {
            shear: std::sync::Arc::new(NeoHookean::new(Lame { mu: self.lame.mu, lambda: 0.0 })),
            volumetric: crate::VolumetricEnergy::LogSquared { lambda: self.lame.lambda },
        })
    }
}
