//! Finite-element assembly for tetfem: elastic energy, forces and tangent stiffness of a
//! tet mesh, in parallel and deterministic.
//!
//! - [`Assembler`] precomputes, per tet, Dm⁻¹ and the rest volume, and evaluates
//!   E(x) = Σ V Ψ(F), f(x) = −∂E/∂x and K(x) = −∂f/∂x for flat positions `x`
//!   (`x[3·v + c]`). It sees materials only through the
//!   [`Material`](tetfem_material::Material) trait.
//! - [`StiffnessMatrix`]: a `sprs` CSR matrix whose pattern is built once by
//!   [`Assembler::new_stiffness`]; every later [`Assembler::stiffness`] only refills its
//!   values.
//! - [`DofMap`] and [`ReducedMatrix`]: Dirichlet conditions, removing fixed rows and
//!   columns before the solve, with prescribed displacements on fixed DOFs.
//! - External loads, as full-DOF vectors to add up: [`surface_traction_load`] (constant
//!   traction on triangles, with [`surface_area`]), [`pressure_load`] (follower pressure,
//!   with its [`pressure_load_jacobian`] and, for closed surfaces, its
//!   [`pressure_potential`]) and [`body_force_load`] (gravity). [`FollowerPressure`]
//!   gathers pressurised surfaces of either element order into one follower load, with
//!   its load stiffness. [`reactions`] gives the
//!   support forces at the fixed DOFs of an equilibrium state.
//! - [`element_stresses`]: per-element J, Cauchy stress, von Mises and principal stresses
//!   and energy density ([`ElementStress`]).
//!
//! # Determinism
//! Element work runs on rayon's pool, but every sum is taken in a fixed order, so results
//! are bitwise identical for any number of threads. Stiffness and force use a greedy
//! colouring of groups of consecutive elements, computed once per [`Assembler`], in which
//! no two groups of a colour share a node: colours run one after the other in a fixed
//! order, and within a colour groups run in parallel, each computing its elements'
//! matrices in order into per-thread scratch and adding them straight into K or f. The
//! groups of a colour write disjoint entries, so each entry is the sum of its elements in
//! colour order, and no element matrices are stored (they would take (3N)² values per
//! element). The energy is summed in
//! fixed chunks, surface loads over their faces in order, and the body force over each
//! node's elements in increasing element order.
//!
//! # Element order
//! [`Assembler::new`] and [`Assembler::with_materials`] build 4-node (P1) tets;
//! [`Assembler::quadratic`] builds 10-node (P2) tets on the same mesh with the edge nodes of
//! [`tetfem_mesh::QuadraticNodes`] (straight edges, 4-point Gauss rule; see
//! [`ElementOrder`]). The block pattern and the coloured assembly are generic over the
//! nodes per element, so both orders share them. Surface loads on 10-node tets take 6-node
//! faces: [`quadratic_surface_traction_load`], [`quadratic_pressure_load`] (with its
//! [`quadratic_pressure_load_jacobian`]); [`body_force_load`] serves both orders.
//!
//! # Example
//! ```
//! use std::sync::Arc;
//! use tetfem_assembly::Assembler;
//! use tetfem_material::{Lame, LinearElastic};
//! use tetfem_mesh::{box_mesh, BoxSplit};
//!
//! let mesh = box_mesh([3, 3, 3], 0.1, BoxSplit::Conforming).unwrap();
//! let material = LinearElastic::new(Lame::from_youngs_poisson(1e6, 0.3).unwrap());
//! let asm = Assembler::new(&mesh, Arc::new(material));
//! let x = asm.rest_positions().to_vec();
//! assert_eq!(asm.energy(&x), 0.0);
//! let mut k = asm.new_stiffness();
//! asm.stiffness(&x, &mut k).unwrap();
//! assert_eq!(k.as_csmat().rows(), 81);
//! ```
#![deny(missing_docs)]

mod assembler;
mod dofs;
mod element;
mod loads;
mod pattern;
mod postprocess;
mod pressure;
mod quadratic;

pub use assembler::{Assembler, ElementOrder, StiffnessMatrix};
pub use dofs::{DofMap, ReducedMatrix};
pub use loads::{
    body_force_load, pressure_load, pressure_load_jacobian, pressure_potential, quadratic_pressure_load,
    quadratic_pressure_load_jacobian, quadratic_surface_traction_load, reactions, surface_area, surface_traction_load,
};
pub use postprocess::{element_stresses, ElementStress};
pub use pressure::{FollowerPressure, PressureFaces};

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
mod tests_quadratic;
