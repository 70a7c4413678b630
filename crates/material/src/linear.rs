use crate::{isotropic_tangent, Lame, Material, MaterialError, Matrix9};
use nalgebra::Matrix3;

/// Linear (small-strain) isotropic elasticity.
///
/// Ψ = μ ε:ε + λ/2 (tr ε)², ε = (F + Fᵀ)/2 − I, so P = μ(F + Fᵀ − 2I) + λ tr(F − I) I and
/// ∂P/∂F is constant. Not frame indifferent: a rigid rotation produces stress, which is
/// why large deformations need [`NeoHookean`](crate::NeoHookean).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinearElastic {
    lame: Lame,
    tangent: Matrix9,
}

impl LinearElastic {
    /// The model with the given Lamé constants.
    pub fn new(lame: Lame) -> Self {
        LinearElastic { lame, tangent: isotropic_tangent(lame) }
    }

    /// Its Lamé constants.
    pub fn lame(&self) -> Lame {
        self.lame
    }
}

impl Material for LinearElastic {
    fn energy_density(&self, f: &Matrix3<f64>) -> f64 {
        let eps = (f + f.transpose()) * 0.5 - Matrix3::identity();
        self.lame.mu * eps.norm_squared() + 0.5 * self.lame.lambda * eps.trace().powi(2)
    }

    fn first_piola(&self, f: &Matrix3<f64>) -> Result<Matrix3<f64>, MaterialError> {
        let id = Matrix3::identity();
        Ok((f + f.transpose() - 2.0 * id) * self.lame.mu + id * (self.lame.lambda * (f.trace() - 3.0)))
    }

    fn first_piola_derivative(&self, _f: &Matrix3<f64>) -> Result<Matrix9, MaterialError> {
        Ok(self.tangent)
    }

    fn is_linear(&self) -> bool {
        true
    }

    fn linearized(&self) -> LinearElastic {
        *self
    }

    /// Ψₛ = μ ε:ε (this model with λ = 0) and U = λ/2 (tr ε)².
    fn volumetric_split(&self) -> Option<crate::VolumetricSplit> {
        Some(crate::VolumetricSplit {
            shear: std::sync::Arc::new(LinearElastic::new(Lame { mu: self.lame.mu, lambda: 0.0 })),
            volumetric: crate::VolumetricEnergy::Quadratic { lambda: self.lame.lambda },
        })
    }
}
