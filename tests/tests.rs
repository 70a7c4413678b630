//! End-to-end tests of the `tetfem` binary, linked into one test binary of tetfem-cli: the
//! reference beam of `tetfem beam` (`end_to_end`), scenes (`scenes`), and meshing and mesh
//! formats (`meshing`), and inputs that must be refused or read in full (`inputs`).

mod common;
mod end_to_end;
mod inputs;
mod meshing;
mod scenes;
