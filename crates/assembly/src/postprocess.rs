//! Per-element stress measures of a deformed state, for output and plotting.

use crate::{Assembler, AssemblyError};
use nalgebra::{Matrix3, SymmetricEigen};
use tetfem_material::{Material, MaterialError, VolumetricSplit};

/// Iteration cap of the 3×3 symmetric eigensolver; it converges in a few sweeps, and the
/// cap turns a pathological input into an error instead of an endless loop.
const EIGEN_MAX_ITERATIONS: usize = 200;

/// Stress measures of one element (constant over a P1 tet).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ElementStress {
    /// J = det F, the ratio of current to rest volume.
    pub j: f64,
    /// Cauchy (true) stress σ = P Fᵀ / J, in Pa, symmetrized (for a linear material, the
    /// small-strain stress P).
    pub cauchy: Matrix3<f64>,
    /// Von Mises stress √(3/2 s:s), s = σ − tr(σ)/3 I the deviator, in Pa.
    pub von_mises: f64,
    /// Principal stresses, the eigenvalues of σ, in descending order, in Pa.
    pub principal: [f64; 3],
    /// Energy density Ψ(F) per unit rest volume, in J/m³.
    pub energy_density: f64,
}

/// Stress measures of every element at `positions` (flat, `3·v + c`), computed in parallel,
/// in element order.
///
/// σ = P Fᵀ / J is symmetrized, (σ + σᵀ)/2, which removes roundoff asymmetry for
/// frame-indifferent models. For a linear material
/// ([`Material::is_linear`](tetfem_material::Material::is_linear)) P is already the
/// small-strain stress and is reported as σ: converting it with F would add O(strain)
/// terms the model does not have.
///
/// # Errors
/// [`AssemblyError::Inverted`] naming the first element with J ≤ 0 (or J not a number),
/// for nonlinear materials, since their Cauchy stress needs J > 0 (a linear material reports
/// its small-strain stress for any J);
/// [`AssemblyError::Material`] where a material fails otherwise; and
/// [`AssemblyError::NonFiniteStress`] where the stress overflows.
///
/// # Panics
/// If `positions` does not have [`Assembler::num_dofs`] entries.
#[track_caller]
pub fn element_stresses(asm: &Assembler, positions: &[f64]) -> Result<Vec<ElementStress>, AssemblyError> {
    // Under the mixed formulation the bulk part of the stress is the averaged pressure's,
    // p ∂δ/∂F, not the pointwise one the material would give.
    let mixed = asm.pressures(positions)?;
    asm.map_elements(positions, |element, f, material| stress_at(asm, element, f, material, mixed.as_deref()))
        .into_iter()
        // collect stops at the first error in element order: the lowest failing element.
        .collect()
}

/// The Cauchy stress of `element` at deformation gradient `f` (from
/// [`Assembler::deformation_gradient_at`], say), with the mixed formulation's element
/// pressures `mixed` (from [`Assembler::pressures`]) where it has them: the element's own
/// stress at a point, as [`element_stresses`] gives it at the centroid.
///
/// # Errors
/// As [`element_stresses`].
pub fn stress_at_point(
    asm: &Assembler,
    element: usize,
    f: &Matrix3<f64>,
    mixed: Option<&[(f64, f64)]>,
) -> Result<Matrix3<f64>, AssemblyError> {
    cauchy_at(asm, element, f, asm.element_material(element), mixed)
}

/// The stress measures of `element` at deformation gradient `f`, with the mixed
/// formulation's element pressures (and bulk energies) where it has them.
pub(crate) fn stress_at(
    asm: &Assembler,
    element: usize,
    f: &Matrix3<f64>,
    material: &dyn Material,
    mixed: Option<&[(f64, f64)]>,
) -> Result<ElementStress, AssemblyError> {
    let bulk = bulk_of(asm, element, mixed);
    let stress = piola(f, material, bulk).and_then(|(p, linear)| {
        let energy_density = match bulk {
            Some((split, (_, bulk_energy))) => split.shear.energy_density(f) + bulk_energy,
            None => material.energy_density(f),
        };
        stress_measures(f, cauchy_of(f, p, linear)?, energy_density)
    });
    stress.map_err(|err| located(element, err))
}

/// The Cauchy stress alone of [`stress_at`] (what recovery and probes need: no energy,
/// no eigen decomposition).
pub(crate) fn cauchy_at(
    asm: &Assembler,
    element: usize,
    f: &Matrix3<f64>,
    material: &dyn Material,
    mixed: Option<&[(f64, f64)]>,
) -> Result<Matrix3<f64>, AssemblyError> {
    piola(f, material, bulk_of(asm, element, mixed))
        .and_then(|(p, linear)| cauchy_of(f, p, linear))
        .map_err(|err| located(element, err))
}

/// The mixed formulation's split of `element` with its (pressure, bulk energy), where it
/// has them.
fn bulk_of<'a>(
    asm: &'a Assembler,
    element: usize,
    mixed: Option<&[(f64, f64)]>,
) -> Option<(&'a VolumetricSplit, (f64, f64))> {
    match (mixed, asm.mixed_split(element)) {
        (Some(pressures), Some(split)) => Some((split, pressures[element])),
        _ => None,
    }
}

/// The error of `element` for a failed stress.
fn located(element: usize, err: StressError) -> AssemblyError {
    match err {
        StressError::Material(MaterialError::Inverted { j }) => AssemblyError::Inverted { element, j },
        StressError::Material(source) => AssemblyError::Material { element, source },
        StressError::NonFinite => AssemblyError::NonFiniteStress { element },
    }
}

enum StressError {
    Material(MaterialError),
    NonFinite,
}

impl From<MaterialError> for StressError {
    fn from(e: MaterialError) -> Self {
        StressError::Material(e)
    }
}

/// P at F, and whether the model is linear: the material's, or under the mixed
/// formulation the shear part's at F plus the averaged pressure's.
fn piola(
    f: &Matrix3<f64>,
    material: &dyn Material,
    bulk: Option<(&VolumetricSplit, (f64, f64))>,
) -> Result<(Matrix3<f64>, bool), StressError> {
    match bulk {
        Some((split, (pressure, _))) => {
            let shear = split.shear.as_ref();
            admissible(f, shear)?;
            Ok((shear.first_piola(f)? + split.volumetric.volume_change_gradient(f) * pressure, shear.is_linear()))
        }
        None => {
            admissible(f, material)?;
            Ok((material.first_piola(f)?, material.is_linear()))
        }
    }
}

/// The small-strain model is defined for any F (its stress does not need J), so a huge
/// linear load that folds an element still gets its stresses reported.
fn admissible(f: &Matrix3<f64>, material: &dyn Material) -> Result<(), StressError> {
    let j = f.determinant();
    if j.is_nan() || (j <= 0.0 && !material.is_linear()) {
        return Err(MaterialError::Inverted { j }.into());
    }
    Ok(())
}

/// The symmetrized Cauchy stress from P.
fn cauchy_of(f: &Matrix3<f64>, p: Matrix3<f64>, linear: bool) -> Result<Matrix3<f64>, StressError> {
    // Small-strain theory does not tell the reference from the current configuration: its
    // P is the stress itself, and mixing in F would report O(ε) stresses that the model
    // does not have.
    let sigma = if linear { p } else { p * f.transpose() / f.determinant() };
    let cauchy = (sigma + sigma.transpose()) * 0.5;
    if !cauchy.iter().all(|s| s.is_finite()) {
        return Err(StressError::NonFinite);
    }
    Ok(cauchy)
}

fn stress_measures(f: &Matrix3<f64>, cauchy: Matrix3<f64>, energy_density: f64) -> Result<ElementStress, StressError> {
    let deviator = cauchy - Matrix3::identity() * (cauchy.trace() / 3.0);
    let von_mises = (1.5 * deviator.norm_squared()).sqrt();
    let eigen = SymmetricEigen::try_new(cauchy, f64::EPSILON, EIGEN_MAX_ITERATIONS).ok_or(StressError::NonFinite)?;
    let mut principal = [eigen.eigenvalues[0], eigen.eigenvalues[1], eigen.eigenvalues[2]];
    principal.sort_by(|a, b| b.total_cmp(a));
    Ok(ElementStress { j: f.determinant(), cauchy, von_mises, principal, energy_density })
}

#[cfg(test)]
mod tests;
