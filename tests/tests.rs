//! End-to-end tests of the `tetfem` binary, linked into one test binary of tetfem-cli: the
//! reference beam of `tetfem beam` (`end_to_end`), scenes (`scenes`), meshing and mesh
//! formats (`meshing`), what tetfem guarantees about its outputs (`outputs`), the pictures and plots a run draws (`pictures`), recovered stresses and probes (`probes`), the rubber scenes (`rubber`), the refusal
//! of bad scene values and flags (`validation`), inputs that must be refused or read in
//! full (`inputs`), and, built with `--features petsc`, the distributed solve (`petsc`).

mod common;
mod end_to_end;
mod extremes;
mod fit;
mod inputs;
mod meshing;
mod motion;
#[cfg(unix)]
mod outputs;
#[cfg(feature = "petsc")]
mod petsc;
mod pictures;
mod probes;
mod rubber;
mod scale_invariance;
mod scenes;
mod slivers;
mod validation;
