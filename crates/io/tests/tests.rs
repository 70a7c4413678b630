//! The integration tests of tetfem-io, one module per format, linked into one binary.

mod atomic;
mod fuzz;
mod gmsh;
mod medit;
mod never_panic;
mod other_kind;
mod output_set;
mod real_data;
mod stl;
mod tetgen;
mod voxel;
mod vtu;
