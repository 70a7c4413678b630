//! End-to-end tests of the `tetfem` binary, linked into one test binary of tetfem-cli: the
//! reference beam of `tetfem beam` (`end_to_end`), scenes (`scenes`), meshing and mesh
//! formats (`meshing`), and what tetfem guarantees about its outputs (`outputs`).

mod common;
mod end_to_end;
mod meshing;
#[cfg(unix)]
mod outputs;
mod scenes;
