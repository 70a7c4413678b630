#![doc = include_str!("../README.md")]
#![deny(missing_docs)]

mod assembler;
mod dofs;
mod element;
mod linear_pressure;
mod loads;
mod mixed;
mod pattern;
mod postprocess;
mod pressure;
mod quadratic;
mod recovery;
mod smoothing;

pub use assembler::{Assembler, ElementOrder, StiffnessMatrix};
pub use dofs::{DofMap, ReducedMatrix};
pub use linear_pressure::bubble_shape;
pub use loads::{
    body_force_load, interior_body_force_load, pressure_load, pressure_load_jacobian, pressure_potential,
    quadratic_pressure_load, quadratic_pressure_load_jacobian, quadratic_surface_traction_load, reactions,
    surface_area, surface_traction_load,
};
pub use mixed::Formulation;
pub use postprocess::{element_stresses, stress_at_point, ElementStress};
pub use pressure::{FollowerPressure, PressureFaces};
pub use recovery::{nodal_average_stresses, recover_stresses, RecoveredStress};

use tetfem_material::MaterialError;

/// Why an assembly step failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum AssemblyError {
    /// An element is inverted or flat at the current positions.
    #[error("element {element} is inverted (det F = {j:e})")]
    Inverted {
        /// The first such element (0-based).
        element: usize,
        /// Its det F.
        j: f64,
    },
    /// The material of an element failed for another reason.
    #[error("material evaluation failed in element {element}: {source}")]
    Material {
        /// The first such element (0-based).
        element: usize,
        /// What the material reported.
        source: MaterialError,
    },
    /// Materials do not match the elements.
    #[error("material assignment: {reason}")]
    MaterialAssignment {
        /// What is wrong, in words.
        reason: String,
    },
    /// A fixed DOF does not exist.
    #[error("fixed DOF {dof} does not exist ({num_dofs} DOFs)")]
    DofOutOfRange {
        /// The DOF index.
        dof: usize,
        /// Number of DOFs.
        num_dofs: usize,
    },
    /// A prescribed displacement is not a finite number.
    #[error("prescribed displacement of DOF {dof} (node {}, component {}) is {value}", dof / 3, dof % 3)]
    InvalidPrescribed {
        /// The DOF index.
        dof: usize,
        /// The value given.
        value: f64,
    },
    /// A matrix entry to add lies outside the stiffness pattern (the nodes share no element).
    #[error("entry ({row}, {col}) is outside the stiffness pattern: the two DOFs share no element")]
    OutsidePattern {
        /// Row DOF.
        row: usize,
        /// Column DOF.
        col: usize,
    },
    /// The stress of an element is not a finite number (the positions are too large).
    #[error("the stress of element {element} is not finite")]
    NonFiniteStress {
        /// The first such element (0-based).
        element: usize,
    },
}

#[cfg(test)]
mod tests;
#[cfg(test)]
mod tests_mass;
#[cfg(test)]
mod tests_mixed;
#[cfg(test)]
mod tests_quadratic;
#[cfg(test)]
mod tests_recovery;
