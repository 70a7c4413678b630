//! The rubber models written in the isochoric invariants Ī₁ and Ī₂: Mooney–Rivlin and Yeoh.

use crate::rubber::{self, inverse_transpose, Compressibility, Kinematics, Volumetric};
use crate::{vec_index, LinearElastic, Material, MaterialError, Matrix9};
use nalgebra::Matrix3;

/// Mooney–Rivlin rubber, split into an isochoric and a volumetric part:
///
/// W = C₁₀ (Ī₁ − 3) + C₀₁ (Ī₂ − 3) + κ/2 ((J² − 1)/2 − ln J),
///
/// with C = FᵀF, J = det F, Ī₁ = J^(−2/3) tr C and Ī₂ = J^(−4/3) ½ ((tr C)² − tr C²).
/// The initial shear modulus is μ₀ = 2 (C₁₀ + C₀₁); with C₀₁ = 0 it is the isochoric
/// (“incompressible-type”) Neo-Hookean model, which differs from the compressible
/// [`NeoHookean`](crate::NeoHookean) away from J = 1.
///
/// Constants in Pa, as datasheets and fitting tools (Abaqus, Ansys, COMSOL) give them. One of
/// C₁₀ and C₀₁ may be negative, as fits often are; only μ₀ > 0 is checked, not stability at
/// large strain. The energy is infinite for J ≤ 0 and evaluated without cancellation near
/// rest, so [`Material::energy_density_roundoff`]'s default bound holds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MooneyRivlin {
    c10: f64,
    c01: f64,
    volumetric: Volumetric,
}

impl MooneyRivlin {
    /// The model with constants `c10` = C₁₀ and `c01` = C₀₁ (Pa), and its bulk modulus given
    /// directly or through Poisson's ratio with μ₀ = 2 (C₁₀ + C₀₁).
    ///
    /// # Errors
    /// [`MaterialError::InvalidConstant`] for a constant that is not finite, a bulk modulus
    /// that is not positive, ν outside (−1, 0.5), or C₁₀ + C₀₁ ≤ 0.
    pub fn new(c10: f64, c01: f64, compressibility: Compressibility) -> Result<Self, MaterialError> {
        const MODEL: &str = "mooney_rivlin";
        rubber::require_finite(MODEL, &[("c10", c10), ("c01", c01)])?;
        let mu0 = 2.0 * (c10 + c01);
        rubber::require_positive_shear(MODEL, "2 (c10 + c01)", mu0)?;
        let kappa = compressibility.bulk_modulus(MODEL, mu0)?;
        Ok(MooneyRivlin { c10, c01, volumetric: Volumetric { kappa } })
    }

    /// C₁₀, in Pa.
    pub fn c10(&self) -> f64 {
        self.c10
    }

    /// C₀₁, in Pa.
    pub fn c01(&self) -> f64 {
        self.c01
    }

    /// The bulk modulus κ, in Pa.
    pub fn bulk_modulus(&self) -> f64 {
        self.volumetric.kappa
    }

    /// The initial shear modulus μ₀ = 2 (C₁₀ + C₀₁), in Pa.
    pub fn initial_shear_modulus(&self) -> f64 {
        2.0 * (self.c10 + self.c01)
    }

    fn response(&self) -> InvariantResponse {
        InvariantResponse { psi1: self.c10, psi2: self.c01, psi11: 0.0 }
    }
}

impl Material for MooneyRivlin {
    fn energy_density(&self, f: &Matrix3<f64>) -> f64 {
        match Kinematics::of(f) {
            Ok(k) => self.c10 * k.i1_bar_minus_3() + self.c01 * k.i2_bar_minus_3() + self.volumetric.energy(&k),
            Err(_) => f64::INFINITY,
        }
    }

    fn first_piola(&self, f: &Matrix3<f64>) -> Result<Matrix3<f64>, MaterialError> {
        Ok(evaluate(f, &Kinematics::of(f)?, self.response(), self.volumetric, false)?.0)
    }

    fn first_piola_derivative(&self, f: &Matrix3<f64>) -> Result<Matrix9, MaterialError> {
        Ok(evaluate(f, &Kinematics::of(f)?, self.response(), self.volumetric, true)?.1)
    }

    fn stress_and_tangent(&self, f: &Matrix3<f64>) -> Result<(Matrix3<f64>, Matrix9), MaterialError> {
        evaluate(f, &Kinematics::of(f)?, self.response(), self.volumetric, true)
    }

    /// Shear modulus μ₀ = 2 (C₁₀ + C₀₁) and λ = κ − 2μ₀/3.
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

/// Yeoh rubber, a cubic in the first isochoric invariant plus the volumetric part:
///
/// W = C₁₀ (Ī₁ − 3) + C₂₀ (Ī₁ − 3)² + C₃₀ (Ī₁ − 3)³ + κ/2 ((J² − 1)/2 − ln J),
///
/// with Ī₁ = J^(−2/3) tr FᵀF and J = det F. The initial shear modulus is μ₀ = 2 C₁₀.
///
/// Constants in Pa. Fits to silicone often have C₂₀ < 0, the softening at moderate
/// stretch before the upturn. Such a model can lose convexity: its stress–stretch curve can
/// fall over a range of stretch (a material instability, where a mesh localizes or Newton
/// fails), and where ∂W/∂Ī₁ = C₁₀ + 2 C₂₀ (Ī₁ − 3) + 3 C₃₀ (Ī₁ − 3)² < 0 (for C₃₀ > 0 only
/// if C₂₀² > 3 C₁₀ C₃₀) it resists shear not at all. C₃₀ < 0 makes W unbounded below at
/// large stretch. Only C₁₀ > 0 is checked: check the range of stretch a fit is valid for.
/// The energy is infinite for J ≤ 0 and evaluated without cancellation near rest.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Yeoh {
    c: [f64; 3],
    volumetric: Volumetric,
}

impl Yeoh {
    /// The model with constants `c10`, `c20`, `c30` (Pa), and its bulk modulus given
    /// directly or through Poisson's ratio with μ₀ = 2 C₁₀.
    ///
    /// # Errors
    /// [`MaterialError::InvalidConstant`] for a constant that is not finite, a bulk modulus
    /// that is not positive, ν outside (−1, 0.5), or C₁₀ ≤ 0.
    pub fn new(c10: f64, c20: f64, c30: f64, compressibility: Compressibility) -> Result<Self, MaterialError> {
        const MODEL: &str = "yeoh";
        rubber::require_finite(MODEL, &[("c10", c10), ("c20", c20), ("c30", c30)])?;
        let mu0 = 2.0 * c10;
        rubber::require_positive_shear(MODEL, "2 c10", mu0)?;
        let kappa = compressibility.bulk_modulus(MODEL, mu0)?;
        Ok(Yeoh { c: [c10, c20, c30], volumetric: Volumetric { kappa } })
    }

    /// [C₁₀, C₂₀, C₃₀], in Pa.
    pub fn constants(&self) -> [f64; 3] {
        self.c
    }

    /// The bulk modulus κ, in Pa.
    pub fn bulk_modulus(&self) -> f64 {
        self.volumetric.kappa
    }

    /// The initial shear modulus μ₀ = 2 C₁₀, in Pa.
    pub fn initial_shear_modulus(&self) -> f64 {
        2.0 * self.c[0]
    }

    fn response(&self, k: &Kinematics) -> InvariantResponse {
        let d = k.i1_bar_minus_3();
        let [c1, c2, c3] = self.c;
        InvariantResponse { psi1: c1 + d * (2.0 * c2 + 3.0 * c3 * d), psi2: 0.0, psi11: 2.0 * c2 + 6.0 * c3 * d }
    }
}

impl Material for Yeoh {
    fn energy_density(&self, f: &Matrix3<f64>) -> f64 {
        match Kinematics::of(f) {
            Ok(k) => {
                let d = k.i1_bar_minus_3();
                let [c1, c2, c3] = self.c;
                d * (c1 + d * (c2 + d * c3)) + self.volumetric.energy(&k)
            }
            Err(_) => f64::INFINITY,
        }
    }

    fn first_piola(&self, f: &Matrix3<f64>) -> Result<Matrix3<f64>, MaterialError> {
        let k = Kinematics::of(f)?;
        Ok(evaluate(f, &k, self.response(&k), self.volumetric, false)?.0)
    }

    fn first_piola_derivative(&self, f: &Matrix3<f64>) -> Result<Matrix9, MaterialError> {
        let k = Kinematics::of(f)?;
        Ok(evaluate(f, &k, self.response(&k), self.volumetric, true)?.1)
    }

    fn stress_and_tangent(&self, f: &Matrix3<f64>) -> Result<(Matrix3<f64>, Matrix9), MaterialError> {
        let k = Kinematics::of(f)?;
        evaluate(f, &k, self.response(&k), self.volumetric, true)
    }

    /// Shear modulus μ₀ = 2 C₁₀ and λ = κ − 2μ₀/3.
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

/// The derivatives of the isochoric energy ψ(Ī₁, Ī₂) at the current state (the models
/// here have ∂²ψ/∂Ī₁∂Ī₂ = ∂²ψ/∂Ī₂² = 0).
#[derive(Debug, Clone, Copy)]
struct InvariantResponse {
    /// ∂ψ/∂Ī₁.
    psi1: f64,
    /// ∂ψ/∂Ī₂.
    psi2: f64,
    /// ∂²ψ/∂Ī₁².
    psi11: f64,
}

/// P and (where `with_tangent`) ∂P/∂F of ψ(Ī₁, Ī₂) + U(J); the tangent is zero otherwise.
///
/// With H = F⁻ᵀ, a = J^(−2/3), K = I₁ F − F C:
/// ∂Ī₁/∂F = D₁ = a (2F − ⅔ I₁ H), ∂Ī₂/∂F = D₂ = a² (2K − 4/3 I₂ H), P = ψ₁ D₁ + ψ₂ D₂ + J U' H,
/// and ∂P/∂F = ψ₁₁ D₁⊗D₁ + ψ₁ ∂D₁/∂F + ψ₂ ∂D₂/∂F + ∂(J U' H)/∂F where
/// ∂D₁/∂F = a [2𝟙 − 4/3 (F⊗H + H⊗F) + 4/9 I₁ H⊗H + ⅔ I₁ 𝕋],
/// ∂D₂/∂F = a² [4 F⊗F + 2 I₁ 𝟙 − 2 (δ_ik C_jl + F_il F_kj + B_ik δ_jl) − 8/3 (K⊗H + H⊗K)
///           + 16/9 I₂ H⊗H + 4/3 I₂ 𝕋],
/// with B = F Fᵀ, 𝟙_ijkl = δ_ik δ_jl and 𝕋_ijkl = H_il H_kj (= −∂H_ij/∂F_kl).
fn evaluate(
    f: &Matrix3<f64>,
    k: &Kinematics,
    response: InvariantResponse,
    volumetric: Volumetric,
    with_tangent: bool,
) -> Result<(Matrix3<f64>, Matrix9), MaterialError> {
    let InvariantResponse { psi1, psi2, psi11 } = response;
    let h = inverse_transpose(f, k.j)?;
    let a = (-2.0 / 3.0 * k.ln_j).exp();
    let b = a * a;
    let i1 = f.norm_squared();
    let d1 = (f * 2.0 - h * (2.0 / 3.0 * i1)) * a;
    let pressure = volumetric.kirchhoff_pressure(k);
    let mut p = d1 * psi1 + h * pressure;
    // Yeoh has no Ī₂ term: skip its products.
    let second = (psi2 != 0.0).then(|| {
        let c = f.transpose() * f;
        let i2 = 0.5 * (i1 * i1 - c.norm_squared());
        let kk = f * i1 - f * c;
        (c, f * f.transpose(), kk, i2)
    });
    if let Some((_, _, kk, i2)) = second {
        p += (kk * 2.0 - h * (4.0 / 3.0 * i2)) * (b * psi2);
    }
    let mut t = Matrix9::zeros();
    if !with_tangent {
        return Ok((p, t));
    }
    // Coefficients of 𝟙, 𝕋, H⊗H, and X with X⊗H + H⊗X.
    let mut c_id = 2.0 * a * psi1;
    let mut c_t = 2.0 / 3.0 * a * i1 * psi1;
    let mut c_hh = 4.0 / 9.0 * a * i1 * psi1;
    let mut x = f * (-4.0 / 3.0 * a * psi1);
    if let Some((_, _, kk, i2)) = second {
        c_id += 2.0 * b * i1 * psi2;
        c_t += 4.0 / 3.0 * b * i2 * psi2;
        c_hh += 16.0 / 9.0 * b * i2 * psi2;
        x += kk * (-8.0 / 3.0 * b * psi2);
    }
    for l in 0..3 {
        for kc in 0..3 {
            let col = vec_index(kc, l);
            for j in 0..3 {
                for i in 0..3 {
                    t[(vec_index(i, j), col)] = c_hh * h[(i, j)] * h[(kc, l)]
                        + c_t * h[(i, l)] * h[(kc, j)]
                        + x[(i, j)] * h[(kc, l)]
                        + h[(i, j)] * x[(kc, l)]
                        + psi11 * d1[(i, j)] * d1[(kc, l)];
                }
            }
            t[(col, col)] += c_id;
        }
    }
    if let Some((c, bb, _, _)) = second {
        let w = b * psi2;
        for l in 0..3 {
            for kc in 0..3 {
                let col = vec_index(kc, l);
                for j in 0..3 {
                    for i in 0..3 {
                        let mut v = 4.0 * f[(i, j)] * f[(kc, l)] - 2.0 * f[(i, l)] * f[(kc, j)];
                        if i == kc {
                            v -= 2.0 * c[(j, l)];
                        }
                        if j == l {
                            v -= 2.0 * bb[(i, kc)];
                        }
                        t[(vec_index(i, j), col)] += w * v;
                    }
                }
            }
        }
    }
    volumetric.add_tangent(k, &h, &mut t);
    Ok((p, t))
}
