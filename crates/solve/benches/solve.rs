//! Factorization, solve, conjugate gradients and one Newton iteration on the 20×8×8
//! reference beam of `data/scenes/beam.toml`.
//!
//! `cargo bench -p tetfem-solve`; the 80×32×32 size is left to `bench/beam.sh`, which
//! measures it once with peak memory (a criterion sample of it takes minutes).

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use std::sync::Arc;
use tetfem_assembly::{Assembler, DofMap, ReducedMatrix};
use tetfem_material::{Lame, LinearElastic, NeoHookean};
use tetfem_mesh::{box_mesh, BoxSplit};
use tetfem_solve::{solve_newton, CgOptions, Cholesky, Ordering, Pcg, Preconditioner, StaticOptions};

fn clamped(asm: &Assembler, h: f64) -> DofMap {
    let x0 = asm.rest_positions();
    DofMap::new(asm.num_dofs(), (0..asm.num_dofs()).filter(|&d| x0[d - d % 3] <= h / 2.0).map(|d| (d, 0.0))).unwrap()
}

fn bench(c: &mut Criterion) {
    let lame = Lame::from_youngs_poisson(1e7, 0.45).unwrap();
    let h = 0.025;
    let mut group = c.benchmark_group("cholesky");
    for dims in [[20, 8, 8], [40, 16, 16]] {
        let mesh = box_mesh(dims, h, BoxSplit::Conforming).unwrap();
        let asm = Assembler::new(&mesh, Arc::new(LinearElastic::new(lame)));
        let dofs = clamped(&asm, h);
        let mut k = asm.new_stiffness();
        asm.stiffness(asm.rest_positions(), &mut k).unwrap();
        let reduced = ReducedMatrix::new(&k, &dofs);
        let a = reduced.as_csmat();
        let id = format!("{}x{}x{}", dims[0], dims[1], dims[2]);
        for ordering in [Ordering::NestedDissection, Ordering::Amd] {
            let name = format!("{id}/{ordering:?}");
            group.bench_function(BenchmarkId::new("analyze", &name), |b| {
                b.iter(|| Cholesky::analyze(a, ordering).unwrap())
            });
            let mut chol = Cholesky::analyze(a, ordering).unwrap();
            group.bench_function(BenchmarkId::new("factor", &name), |b| b.iter(|| chol.factor(a).unwrap()));
            let rhs: Vec<f64> = (0..a.rows()).map(|i| (i % 7) as f64).collect();
            group.bench_function(BenchmarkId::new("solve", &name), |b| {
                b.iter(|| {
                    let mut x = rhs.clone();
                    chol.solve_in_place(&mut x);
                    x
                })
            });
        }
        // Conjugate gradients on the same system to rtol 1e-10: setup (the counterpart of
        // factor) and the whole iteration (of solve).
        for pre in [Preconditioner::IncompleteCholesky, Preconditioner::Jacobi] {
            let name = format!("{id}/{pre:?}");
            let opts = CgOptions { preconditioner: pre, ..CgOptions::default() };
            let mut cg = Pcg::new(a, &opts).unwrap();
            group.bench_function(BenchmarkId::new("cg_setup", &name), |b| b.iter(|| cg.setup(a, 0.0).unwrap()));
            // Set up here too, so a filter that runs only `cg_solve` still has a preconditioner.
            cg.setup(a, 0.0).unwrap();
            let rhs: Vec<f64> = (0..a.rows()).map(|i| if i % 3 == 2 { -1.0 } else { 0.0 }).collect();
            group.bench_function(BenchmarkId::new("cg_solve", &name), |b| {
                b.iter(|| {
                    let mut x = vec![0.0; rhs.len()];
                    cg.solve(a, &rhs, &mut x).unwrap()
                })
            });
        }
        let nh = Assembler::new(&mesh, Arc::new(NeoHookean::new(lame)));
        let mut f = vec![0.0; nh.num_dofs()];
        for (d, fd) in f.iter_mut().enumerate() {
            if d % 3 == 2 && nh.rest_positions()[d - 2] > 0.5 * (dims[0] - 1) as f64 * h {
                *fd = -50.0;
            }
        }
        let options = StaticOptions { max_iterations: 1, ..Default::default() };
        group.bench_function(BenchmarkId::new("newton_first_iteration_with_analysis", &id), |b| {
            b.iter(|| solve_newton(&nh, &dofs, &f, &options).unwrap())
        });
    }
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10);
    targets = bench
}
criterion_main!(benches);
