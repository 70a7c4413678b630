//! The multigrid hierarchy's set-up and CG's iterations on the course beam's geometry
//! (linear, clamped at x = 0, pushed down on every node), timed alone, without the
//! assembly and the output of `tetfem beam`: medians of a few runs, for comparing two
//! builds of the solver on the same machine.
//!
//! `cargo run --release -p tetfem-solve --example multigrid_profile -- 80 32 32`
//!
//! Settings from the environment: `NU` (Poisson's ratio, 0.45), `STRENGTH` (the
//! strength-of-connection threshold, 0), `DEGREE` (Chebyshev degree, 2), `COARSE` (the
//! coarsest level's size, 3000), `RUNS` (5).

use std::sync::Arc;
use std::time::Instant;
use tetfem_assembly::{Assembler, DofMap, ReducedMatrix};
use tetfem_material::{Lame, LinearElastic};
use tetfem_mesh::{box_mesh, BoxSplit};
use tetfem_solve::{CgOptions, MultigridOptions, NearNullSpace, Pcg, Preconditioner};

fn env(key: &str, default: f64) -> f64 {
    std::env::var(key).ok().and_then(|v| v.parse().ok()).unwrap_or(default)
}

fn main() {
    let dims: Vec<usize> = std::env::args().skip(1).filter_map(|a| a.parse().ok()).collect();
    let dims = if dims.len() == 3 { [dims[0], dims[1], dims[2]] } else { [40, 16, 16] };
    let h = 0.025;
    let mesh = box_mesh(dims, h, BoxSplit::Conforming).expect("a box of at least 2 vertices a side");
    let lame = Lame::from_youngs_poisson(1e7, env("NU", 0.45)).expect("0 < NU < 0.5");
    let asm = Assembler::new(&mesh, Arc::new(LinearElastic::new(lame)));
    let x0 = asm.rest_positions();
    let clamped = (0..asm.num_dofs()).filter(|&d| x0[d - d % 3] <= h / 2.0).map(|d| (d, 0.0));
    let dofs = DofMap::new(asm.num_dofs(), clamped).expect("valid fixed DOFs");
    let mut k = asm.new_stiffness();
    asm.stiffness(x0, &mut k).expect("the rest state is admissible");
    let reduced = ReducedMatrix::new(&k, &dofs);
    let a = reduced.as_csmat();
    let b: Vec<f64> = (0..a.rows()).map(|i| if i % 3 == 2 { -1.0 } else { 0.0 }).collect();
    let multigrid = MultigridOptions {
        smoother_degree: env("DEGREE", 2.0) as usize,
        strength: env("STRENGTH", 0.0),
        coarse_size: env("COARSE", 3000.0) as usize,
        ..MultigridOptions::default()
    };
    let options =
        CgOptions { preconditioner: Preconditioner::Multigrid, rtol: 1e-8, multigrid, ..CgOptions::default() };
    println!("{:?} vertices: {} unknowns, nnz(K) {}", dims, a.rows(), a.nnz());
    let (mut setups, mut per_iteration) = (Vec::new(), Vec::new());
    for run in 0..env("RUNS", 5.0) as usize {
        let mut cg = Pcg::new(a, &options).expect("a square matrix");
        cg.set_near_null_space(NearNullSpace::rigid_body(x0, dofs.free_dofs()));
        let t = Instant::now();
        cg.setup(a, 0.0).expect("positive definite");
        let setup = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let mut x = vec![0.0; b.len()];
        let report = cg.solve(a, &b, &mut x).expect("positive definite");
        let solve = t.elapsed().as_secs_f64();
        let mg = cg.multigrid().expect("a multigrid set-up");
        println!(
            "run {run}: set-up {setup:.3} s, solve {solve:.3} s ({} iterations), levels {:?}, operator complexity {:.2}",
            report.iterations,
            mg.level_sizes(),
            mg.operator_complexity()
        );
        setups.push(setup);
        per_iteration.push(1e3 * solve / report.iterations.max(1) as f64);
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    println!("median: set-up {:.3} s, {:.1} ms an iteration", median(&mut setups), median(&mut per_iteration));
}
