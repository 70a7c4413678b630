//! The course beam's linear system, solved with tetfem's smoothed-aggregation multigrid
//! and written out for other solvers (`bench/pyamg_compare.py` reads it).
//!
//! `cargo run --release -p tetfem-solve --example multigrid_system -- NX NY NZ POISSON DIR`
//! writes `DIR/K.mtx` (the reduced stiffness, Matrix Market, both triangles), `DIR/b.txt`
//! (the load on the free DOFs), `DIR/coords.txt` (x y z of each free DOF's node, one line
//! per free DOF) and `DIR/tetfem.txt` (levels, operator complexity, iterations, setup and
//! solve times of multigrid-preconditioned CG to a relative residual of 1e-8).
//!
//! The beam is `tetfem beam`'s: NX×NY×NZ vertices at 25 mm, E = 10 MPa, clamped at x = 0,
//! −50 N on each vertex of the bottom face's right half, 6-tet split of every cell.

use std::io::Write;
use std::sync::Arc;
use std::time::Instant;
use tetfem_assembly::{Assembler, DofMap, ReducedMatrix};
use tetfem_material::{Lame, LinearElastic};
use tetfem_mesh::{box_mesh, BoxSplit};
use tetfem_solve::{
    solve_linear, CgOptions, Multigrid, MultigridOptions, NearNullSpace, Preconditioner, StaticOptions,
};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.len() != 5 {
        return Err("usage: multigrid_system NX NY NZ POISSON DIR".into());
    }
    let dims = [args[0].parse()?, args[1].parse()?, args[2].parse()?];
    let poisson: f64 = args[3].parse()?;
    let dir = std::path::Path::new(&args[4]);
    std::fs::create_dir_all(dir)?;
    let h = 0.025;
    let mesh = box_mesh(dims, h, BoxSplit::Conforming)?;
    let asm = Assembler::new(&mesh, Arc::new(LinearElastic::new(Lame::from_youngs_poisson(1e7, poisson)?)));
    let x0 = asm.rest_positions().to_vec();
    let length = (dims[0] - 1) as f64 * h;
    let dofs = DofMap::new(asm.num_dofs(), (0..asm.num_dofs()).filter(|&d| x0[d - d % 3] < 1e-12).map(|d| (d, 0.0)))?;
    let mut f = vec![0.0; asm.num_dofs()];
    for v in 0..mesh.num_vertices() {
        if x0[3 * v + 2] < 1e-12 && x0[3 * v] > 0.5 * length - 1e-12 {
            f[3 * v + 2] = -50.0;
        }
    }
    let mut k = asm.new_stiffness();
    asm.stiffness(asm.rest_positions(), &mut k)?;
    let reduced = ReducedMatrix::new(&k, &dofs);
    let a = reduced.as_csmat();
    let free = dofs.free_dofs();
    // K.mtx, 1-based, every stored entry.
    let mut out = std::io::BufWriter::new(std::fs::File::create(dir.join("K.mtx"))?);
    writeln!(out, "%%MatrixMarket matrix coordinate real general")?;
    writeln!(out, "{} {} {}", a.rows(), a.cols(), a.nnz())?;
    for (i, row) in a.outer_iterator().enumerate() {
        for (j, v) in row.iter() {
            writeln!(out, "{} {} {v:e}", i + 1, j + 1)?;
        }
    }
    drop(out);
    let mut out = std::io::BufWriter::new(std::fs::File::create(dir.join("b.txt"))?);
    for &d in free {
        writeln!(out, "{:e}", f[d])?;
    }
    drop(out);
    let mut out = std::io::BufWriter::new(std::fs::File::create(dir.join("coords.txt"))?);
    for &d in free {
        let v = d / 3;
        writeln!(out, "{} {} {} {}", x0[3 * v], x0[3 * v + 1], x0[3 * v + 2], d % 3)?;
    }
    drop(out);
    let t = Instant::now();
    let hierarchy =
        Multigrid::new(a, &NearNullSpace::rigid_body(asm.rest_positions(), free), &MultigridOptions::default())?;
    let setup = t.elapsed().as_secs_f64();
    let options = StaticOptions::default().with_cg(CgOptions {
        rtol: 1e-8,
        max_iterations: 1000,
        preconditioner: Preconditioner::Multigrid,
        multigrid: MultigridOptions::default(),
    });
    let t = Instant::now();
    let sol = solve_linear(&asm, &dofs, &f, &options)?;
    let whole = t.elapsed().as_secs_f64();
    let report = format!(
        "free_dofs {}\nnnz {}\nlevels {}\nlevel_sizes {:?}\noperator_complexity {:.3}\niterations {}\n\
         setup_s {setup:.3}\nassembly_setup_and_solve_s {whole:.3}\n",
        a.rows(),
        a.nnz(),
        hierarchy.num_levels(),
        hierarchy.level_sizes(),
        hierarchy.operator_complexity(),
        sol.linear.iterations
    );
    std::fs::write(dir.join("tetfem.txt"), &report)?;
    print!("{report}");
    Ok(())
}
