//! A bar of rubber solved on every process of `mpirun -n N`, compared on rank 0 with the
//! serial direct solve:
//! `cargo build --release -p tetfem-petsc --features backend --example distributed &&
//! mpirun -n 2 target/release/examples/distributed [nx ny nz] [linear]`.

use std::sync::Arc;
use tetfem_assembly::{Assembler, DofMap};
use tetfem_material::{Lame, LinearElastic, Material, NeoHookean};
use tetfem_mesh::{box_mesh, BoxSplit};
use tetfem_petsc::{Exchange, PartProblem, Partition, PetscOptions, PetscSession, PetscSolver};
use tetfem_solve::{linear_solve, newton, LinearSolver, NewtonOptions, StaticProblem};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let session = PetscSession::initialize()?;
    let world = session.world();
    let args: Vec<String> = std::env::args().skip(1).collect();
    let dims: Vec<usize> = args.iter().take(3).filter_map(|a| a.parse().ok()).collect();
    let dims = if dims.len() == 3 { [dims[0], dims[1], dims[2]] } else { [21, 6, 6] };
    let linear = args.iter().any(|a| a == "linear");
    let h = 1.0 / (dims[0] - 1) as f64;
    let mesh = box_mesh(dims, h, BoxSplit::Conforming)?;
    let lame = Lame::from_youngs_poisson(1e6, 0.45)?;
    let material: Arc<dyn Material> =
        if linear { Arc::new(LinearElastic::new(lame)) } else { Arc::new(NeoHookean::new(lame)) };
    let asm = Assembler::new(&mesh, material);
    let x0 = asm.rest_positions();
    let fixed = (0..asm.num_dofs()).filter(|&d| x0[d - d % 3] < 1e-9).map(|d| (d, 0.0));
    let dofs = DofMap::new(asm.num_dofs(), fixed)?;
    let mut f = vec![0.0; asm.num_dofs()];
    let end: Vec<usize> = (0..asm.num_nodes()).filter(|&v| x0[3 * v] > 1.0 - 1e-9).collect();
    for &v in &end {
        f[3 * v + 2] = -50.0 / end.len() as f64;
    }
    let start = std::time::Instant::now();
    let partition = Partition::new(&asm, world.size())?;
    let mut part = PartProblem::new(&asm, &partition, world, &dofs, &f)?;
    let options = PetscOptions { rtol: 1e-10, ..PetscOptions::default() };
    let mut solver = PetscSolver::new(world, &partition, &dofs, x0, options)?;
    let newton_options = NewtonOptions { load_steps: 2, ..NewtonOptions::default() };
    let distributed = if linear {
        linear_solve(&mut part, &mut solver, 1e-10)?
    } else {
        newton(&mut part, &mut solver, &newton_options)?
    };
    let elapsed = start.elapsed().as_secs_f64();
    if world.rank() == 0 {
        let mut p = StaticProblem::new(&asm, &dofs, &f)?;
        let mut direct = LinearSolver::default().build();
        let serial = if linear {
            linear_solve(&mut p, direct.as_mut(), 1e-10)?
        } else {
            newton(&mut p, direct.as_mut(), &newton_options)?
        };
        let u_max = serial.positions.iter().zip(x0).fold(0.0f64, |m, (x, x0)| m.max((x - x0).abs()));
        let diff = distributed.positions.iter().zip(&serial.positions).fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        println!(
            "{} processes, {} free DOFs, {}: {:?}, Newton {} (serial {}), KSP iterations {}, {:.2} s; max |u| {u_max:.4e}, \
             max difference from the serial direct solve {diff:.3e} ({:.2e} relative)",
            world.size(),
            dofs.num_free(),
            distributed.solver.name,
            distributed.status,
            distributed.newton_iterations,
            serial.newton_iterations,
            distributed.linear.iterations,
            elapsed,
            diff / u_max
        );
    }
    drop(solver);
    drop(part);
    drop(session);
    Ok(())
}
