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
        Ok((inv.transpose(), j.ln()))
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

impl Material for NeoHookean {
    fn energy_density(&self, f: &Matrix3<f64>) -> f64 {
        let j = f.determinant();
        // NaN also lands here: an undefined state is as inadmissible as an inverted one.
        if j.is_nan() || j <= 0.0 {
            return f64::INFINITY;
        }
        let Lame { mu, lambda } = self.lame;
        let ln_j = j.ln();
        0.5 * mu * (f.norm_squared() - 3.0) - mu * ln_j + 0.5 * lambda * ln_j * ln_j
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
}
