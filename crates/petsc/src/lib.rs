#![doc = include_str!("../README.md")]
#![deny(missing_docs)]

mod exchange;
mod part_problem;
mod partition;

#[cfg(feature = "backend")]
mod backend;

pub use exchange::{Exchange, OneProcess};
pub use part_problem::PartProblem;
pub use partition::{Partition, PartitionError, PartitionStats};

#[cfg(feature = "backend")]
pub use backend::{MpiWorld, PetscError, PetscOptions, PetscSession, PetscSolver};
