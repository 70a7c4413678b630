//! Assembly benchmarks on the course beam: per element and whole mesh, 4-node (P1) and
//! 10-node (P2) tets, displacement and (Neo-Hookean) mixed formulations (for 10-node tets
//! both the mean dilatation and the linear pressure with its bubble).
//!
//! `cargo bench -p tetfem-assembly`; the whole-pipeline table at the three beam sizes
//! comes from `bench/beam.sh`.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use std::hint::black_box;
use std::sync::Arc;
use tetfem_assembly::{Assembler, Formulation};
use tetfem_material::{Lame, LinearElastic, Material, NeoHookean};
use tetfem_mesh::{box_mesh, BoxSplit, QuadraticNodes};

fn bench(c: &mut Criterion) {
    let lame = Lame::from_youngs_poisson(1e7, 0.45).unwrap();
    let models: [(&str, Arc<dyn Material>); 2] =
        [("linear", Arc::new(LinearElastic::new(lame))), ("neohookean", Arc::new(NeoHookean::new(lame)))];
    let mut group = c.benchmark_group("stiffness");
    for dims in [[20, 8, 8], [40, 16, 16]] {
        let mesh = box_mesh(dims, 0.025, BoxSplit::Conforming).unwrap();
        let quadratic = QuadraticNodes::new(&mesh);
        let cases = models.iter().flat_map(|(name, m)| {
            let plain = [(*name, m, 1, Formulation::Displacement), (*name, m, 2, Formulation::Displacement)];
            let mixed = [
                (*name, m, 1, Formulation::Mixed),
                (*name, m, 2, Formulation::Mixed),
                (*name, m, 2, Formulation::LinearPressure),
            ];
            plain.into_iter().chain(mixed.into_iter().filter(|c| c.0 == "neohookean"))
        });
        for (name, material, order, formulation) in cases {
            let asm = if order == 1 {
                Assembler::new(&mesh, material.clone())
            } else {
                Assembler::quadratic(&mesh, &quadratic, vec![material.clone()], vec![0; mesh.num_tets()]).unwrap()
            };
            let asm = asm.with_formulation(formulation).unwrap();
            let name = format!("{name}/P{order}/{}", formulation.name());
            // A deformed state, so Neo-Hookean does real work, and not affine, so the
            // bubble of 10-node mixed tets does too (its local solve is trivial under an
            // affine motion).
            let rest = asm.rest_positions();
            let x: Vec<f64> = rest
                .iter()
                .enumerate()
                .map(|(d, x)| x * (1.0 + 0.01 * (d % 3) as f64) + 0.002 * (40.0 * rest[d - d % 3]).sin())
                .collect();
            let mut k = asm.new_stiffness();
            // Throughput in elements, so the per-element cost reads off directly.
            group.throughput(Throughput::Elements(asm.num_elements() as u64));
            let id = format!("{name}/{}x{}x{}", dims[0], dims[1], dims[2]);
            group.bench_function(BenchmarkId::new("assemble", &id), |b| {
                b.iter(|| asm.stiffness(black_box(&x), &mut k).unwrap())
            });
            let mut f = vec![0.0; asm.num_dofs()];
            group.bench_function(BenchmarkId::new("force", &id), |b| {
                b.iter(|| asm.force(black_box(&x), &mut f).unwrap())
            });
            group.bench_function(BenchmarkId::new("energy", &id), |b| b.iter(|| asm.energy(black_box(&x))));
        }
    }
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = bench
}
criterion_main!(benches);
