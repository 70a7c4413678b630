//! A rubber cantilever, clamped at one end and pulled down at the other, solved by Newton
//! with each built-in linear solver through the same `Problem`: what another project does
//! with tetfem-solve on a mesh of its own.
//!
//! `cargo run --release -p tetfem-solve --example cantilever`

use std::sync::Arc;
use std::time::Instant;
use tetfem_assembly::{Assembler, DofMap};
use tetfem_material::{Lame, NeoHookean};
use tetfem_mesh::{box_mesh, BoxSplit};
use tetfem_solve::{newton, CgOptions, LinearSolver, NewtonOptions, Ordering, StaticProblem};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    // 0.5 m × 0.1 m × 0.1 m of silicone-like rubber (E = 1 MPa, ν = 0.45).
    let mesh = box_mesh([21, 5, 5], 0.025, BoxSplit::Conforming)?;
    let asm = Assembler::new(&mesh, Arc::new(NeoHookean::new(Lame::from_youngs_poisson(1e6, 0.45)?)));
    let x0 = asm.rest_positions().to_vec();
    let clamp = (0..asm.num_dofs()).filter(|&d| x0[d - d % 3] == 0.0).map(|d| (d, 0.0));
    let dofs = DofMap::new(asm.num_dofs(), clamp)?;
    // 40 N down, spread over the free end's nodes.
    let end: Vec<usize> = (0..mesh.num_vertices()).filter(|&v| x0[3 * v] > 0.499).collect();
    let mut f = vec![0.0; asm.num_dofs()];
    for &v in &end {
        f[3 * v + 2] = -40.0 / end.len() as f64;
    }
    let options = NewtonOptions { load_steps: 2, ..NewtonOptions::default() };
    for solver in
        [LinearSolver::Direct { ordering: Ordering::Auto }, LinearSolver::ConjugateGradient(CgOptions::default())]
    {
        let mut problem = StaticProblem::new(&asm, &dofs, &f)?;
        let mut linear = solver.build();
        let start = Instant::now();
        let sol = newton(&mut problem, linear.as_mut(), &options)?;
        let tip = end.iter().map(|&v| sol.positions[3 * v + 2] - x0[3 * v + 2]).sum::<f64>() / end.len() as f64;
        println!(
            "{:<18} {}: tip deflection {:.4} m, {} Newton iterations, {} linear solves ({} CG iterations), {:.2} s",
            sol.solver.name,
            if sol.status.is_converged() { "converged" } else { "NOT converged" },
            tip,
            sol.newton_iterations,
            sol.linear.solves,
            sol.linear.iterations,
            start.elapsed().as_secs_f64()
        );
    }
    Ok(())
}
