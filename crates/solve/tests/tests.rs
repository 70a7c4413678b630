//! The integration tests of tetfem-solve, linked into one binary: the solvers against
//! analytical answers (`solve`) and the verification suite (`verification`).

mod dynamics;
mod multigrid;
mod solve;
mod verification;
