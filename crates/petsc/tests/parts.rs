//! The partition and the part problem without MPI: each part's rows against the whole
//! mesh's, and a distributed Newton run by threads standing in for processes against
//! the serial one.

use std::sync::{Arc, Barrier, Mutex};
use tetfem_assembly::{Assembler, DofMap, Formulation};
use tetfem_material::{Lame, LinearElastic, Material, NeoHookean};
use tetfem_mesh::{box_mesh, BoxSplit, QuadraticNodes, TetMesh};
use tetfem_petsc::{Exchange, OneProcess, PartProblem, Partition};
use tetfem_solve::{
    linear_solve, newton, CgOptions, LinearSolver, NewtonOptions, Preconditioner, Problem, SolveError, SolveReport,
    SolverInfo, StaticProblem, SymmetricSolver,
};

fn bar() -> TetMesh {
    box_mesh([9, 4, 4], 0.1, BoxSplit::Conforming).unwrap()
}

fn material(nonlinear: bool) -> Arc<dyn Material> {
    let lame = Lame::from_youngs_poisson(1e6, 0.45).unwrap();
    if nonlinear {
        Arc::new(NeoHookean::new(lame))
    } else {
        Arc::new(LinearElastic::new(lame))
    }
}

/// These tests run one at a time: the three-thread Newton's two runs, compared bit for
/// bit, differed in their last bits about once in 25 runs of this file while the other
/// tests ran beside them (never in 50 runs alone); what the other tests' concurrent use
/// of the shared thread pool changes has not been found.
fn one_at_a_time() -> std::sync::MutexGuard<'static, ()> {
    static LOCK: Mutex<()> = Mutex::new(());
    LOCK.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

fn assemblers(nonlinear: bool) -> Vec<(&'static str, Assembler)> {
    let mesh = bar();
    let nodes = QuadraticNodes::new(&mesh);
    let p2 = || Assembler::quadratic(&mesh, &nodes, vec![material(nonlinear)], vec![0; mesh.num_tets()]).unwrap();
    vec![
        ("4-node", Assembler::new(&mesh, material(nonlinear))),
        ("10-node", p2()),
        ("10-node mixed", p2().with_formulation(Formulation::Mixed).unwrap()),
    ]
}

/// Clamped at x = 0, pulled down at x = 0.8.
fn loads(asm: &Assembler, pull: f64) -> (DofMap, Vec<f64>) {
    let x0 = asm.rest_positions();
    let fixed = (0..asm.num_dofs()).filter(|&d| x0[d - d % 3] < 1e-9).map(|d| (d, 0.0));
    let dofs = DofMap::new(asm.num_dofs(), fixed).unwrap();
    let mut f = vec![0.0; asm.num_dofs()];
    let end: Vec<usize> = (0..asm.num_nodes()).filter(|&v| x0[3 * v] > 0.8 - 1e-9).collect();
    for &v in &end {
        f[3 * v + 2] = -pull / end.len() as f64;
    }
    (dofs, f)
}

/// A deformed state: a smooth displacement of the rest positions.
fn deformed(asm: &Assembler) -> Vec<f64> {
    asm.rest_positions()
        .chunks(3)
        .flat_map(|p| {
            let s = 0.05 * (3.0 * p[0]).sin();
            [p[0] + 0.02 * p[1], p[1] + s, p[2] - 0.5 * s + 0.01 * p[0] * p[2]]
        })
        .collect()
}

#[test]
fn the_partition_covers_every_element_and_node_once_and_is_the_same_each_time() {
    let _one_at_a_time = one_at_a_time();
    let asm = Assembler::new(&bar(), material(false));
    let partition = Partition::new(&asm, 3).unwrap();
    assert_eq!(partition, Partition::new(&asm, 3).unwrap());
    let stats = partition.stats(&asm);
    assert_eq!(stats.elements.iter().sum::<usize>(), asm.num_elements());
    assert_eq!(stats.nodes.iter().sum::<usize>(), asm.num_nodes());
    // METIS balances the elements to within a few percent.
    let mean = asm.num_elements() as f64 / 3.0;
    assert!(stats.elements.iter().all(|&n| (n as f64 - mean).abs() < 0.1 * mean), "{stats:?}");
    let mut seen = vec![false; asm.num_nodes()];
    for p in 0..3 {
        for (k, &v) in partition.owned_nodes(p).iter().enumerate() {
            assert!(!seen[v as usize]);
            seen[v as usize] = true;
            assert_eq!(partition.position(v as usize), partition.range(p).start + k);
            assert_eq!(partition.node_at(partition.position(v as usize)), v as usize);
        }
        let (elements, own) = partition.part_elements(&asm, p);
        assert_eq!(own, stats.elements[p]);
        assert_eq!(elements.len() - own, stats.ghost_elements[p]);
    }
    assert!(seen.iter().all(|&s| s));
    assert!(matches!(Partition::new(&asm, 0), Err(tetfem_petsc::PartitionError::Parts { .. })));
}

#[test]
fn each_part_holds_its_nodes_forces_and_stiffness_rows_of_the_whole_mesh() {
    let _one_at_a_time = one_at_a_time();
    for nonlinear in [false, true] {
        for (name, asm) in assemblers(nonlinear) {
            let x = deformed(&asm);
            let mut f = vec![0.0; asm.num_dofs()];
            asm.force(&x, &mut f).unwrap();
            let mut k = asm.new_stiffness();
            asm.stiffness(&x, &mut k).unwrap();
            let k = k.as_csmat();
            let energy = asm.energy(&x);
            let partition = Partition::new(&asm, 3).unwrap();
            let mut energy_of_parts = 0.0;
            for p in 0..3 {
                let (elements, own) = partition.part_elements(&asm, p);
                let part = asm.part(&elements, own).unwrap();
                let mut fp = vec![0.0; asm.num_dofs()];
                part.force(&x, &mut fp).unwrap();
                let mut kp = part.new_stiffness();
                part.stiffness(&x, &mut kp).unwrap();
                let kp = kp.as_csmat();
                energy_of_parts += part.energy(&x);
                for &v in partition.owned_nodes(p) {
                    for d in 3 * v as usize..3 * v as usize + 3 {
                        let scale = f.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                        assert!((fp[d] - f[d]).abs() <= 1e-13 * scale, "{name}: force of DOF {d}");
                        let (row, part_row) = (k.outer_view(d).unwrap(), kp.outer_view(d).unwrap());
                        assert_eq!(row.indices(), part_row.indices(), "{name}: pattern of row {d}");
                        let scale = row.data().iter().fold(0.0f64, |m, v| m.max(v.abs()));
                        for (a, b) in row.data().iter().zip(part_row.data()) {
                            assert!((a - b).abs() <= 1e-13 * scale, "{name}: row {d}: {a} vs {b}");
                        }
                    }
                }
            }
            assert!((energy_of_parts - energy).abs() <= 1e-13 * energy.abs(), "{name}: {energy_of_parts} vs {energy}");
        }
    }
}

#[test]
fn a_formulation_that_averages_volumes_over_patches_is_refused_with_the_reason() {
    let _one_at_a_time = one_at_a_time();
    let mesh = bar();
    let asm = Assembler::new(&mesh, material(false)).with_formulation(Formulation::Mixed).unwrap();
    let err = asm.part(&[0, 1], 2).unwrap_err().to_string();
    assert!(err.contains("averages volumes over patches"), "{err}");
}

/// Threads standing in for processes: each all-gather waits for every thread's part.
struct Threads {
    rank: usize,
    size: usize,
    slots: Arc<Mutex<Vec<Vec<f64>>>>,
    barrier: Arc<Barrier>,
}

impl Exchange for Threads {
    fn rank(&self) -> usize {
        self.rank
    }

    fn size(&self) -> usize {
        self.size
    }

    fn all_gather(&self, local: &[f64], counts: &[usize]) -> Vec<f64> {
        assert_eq!(counts[self.rank], local.len());
        self.slots.lock().unwrap()[self.rank] = local.to_vec();
        self.barrier.wait();
        let all: Vec<f64> = self.slots.lock().unwrap().iter().flatten().copied().collect();
        assert_eq!(all.len(), counts.iter().sum::<usize>());
        self.barrier.wait();
        all
    }
}

/// A solver over the processes' rows: each process solves the whole matrix, gathered from
/// every process's own rows (the rows no process owns here are zero), by IC(0)-CG to
/// 1e-13. Not faer's Cholesky: its parallel factorization, run by three threads on one
/// thread pool at once, gave two runs that differed in the last bits.
struct Gathered<'a> {
    exchange: &'a dyn Exchange,
    inner: Option<(sprs::CsMat<f64>, Box<dyn SymmetricSolver>)>,
}

impl Gathered<'_> {
    fn gather(&self, a: &sprs::CsMat<f64>) -> sprs::CsMat<f64> {
        let mut local = Vec::new();
        // A process's rows are those not zeroed; each is sent whole, zeros included, so
        // the pattern stays symmetric.
        for (r, row) in a.outer_iterator().enumerate() {
            if row.data().iter().any(|&v| v != 0.0) {
                for (c, &v) in row.iter() {
                    local.extend_from_slice(&[r as f64, c as f64, v]);
                }
            }
        }
        let counts: Vec<usize> = {
            let mut n = vec![0.0; self.exchange.size()];
            n[self.exchange.rank()] = local.len() as f64;
            self.exchange.sum(&mut n);
            n.into_iter().map(|n| n as usize).collect()
        };
        let all = self.exchange.all_gather(&local, &counts);
        let mut tri = sprs::TriMat::new((a.rows(), a.cols()));
        for t in all.chunks_exact(3) {
            tri.add_triplet(t[0] as usize, t[1] as usize, t[2]);
        }
        tri.to_csr()
    }
}

impl SymmetricSolver for Gathered<'_> {
    fn analyze(&mut self, _a: &sprs::CsMat<f64>) -> Result<(), SolveError> {
        Ok(())
    }

    fn factor(&mut self, a: &sprs::CsMat<f64>, shift: f64) -> Result<(), SolveError> {
        let whole = self.gather(a);
        let cg = CgOptions { rtol: 1e-13, preconditioner: Preconditioner::IncompleteCholesky, ..CgOptions::default() };
        let mut solver = LinearSolver::ConjugateGradient(cg).build();
        solver.analyze(&whole)?;
        solver.factor(&whole, shift)?;
        self.inner = Some((whole, solver));
        Ok(())
    }

    fn solve(&mut self, _a: &sprs::CsMat<f64>, rhs: &mut [f64]) -> Result<SolveReport, SolveError> {
        let (whole, solver) = self.inner.as_mut().unwrap();
        solver.solve(whole, rhs)
    }

    fn info(&self) -> SolverInfo {
        SolverInfo { name: "gathered IC(0)-CG".into(), ordering: None, stored_values: 0 }
    }
}

/// Newton on `parts` threads; the positions and Newton iterations of each.
fn distributed_newton(asm: &Assembler, dofs: &DofMap, f: &[f64], parts: usize) -> Vec<(Vec<f64>, usize)> {
    let partition = Partition::new(asm, parts).unwrap();
    let slots = Arc::new(Mutex::new(vec![Vec::new(); parts]));
    let barrier = Arc::new(Barrier::new(parts));
    std::thread::scope(|s| {
        let handles: Vec<_> = (0..parts)
            .map(|rank| {
                let exchange = Threads { rank, size: parts, slots: slots.clone(), barrier: barrier.clone() };
                let partition = &partition;
                s.spawn(move || {
                    let mut part = PartProblem::new(asm, partition, &exchange, dofs, f).unwrap();
                    let mut solver = Gathered { exchange: &exchange, inner: None };
                    let options = NewtonOptions { load_steps: 2, ..NewtonOptions::default() };
                    let solution = newton(&mut part, &mut solver, &options).unwrap();
                    assert!(solution.status.is_converged(), "rank {rank}: {:?}", solution.status);
                    (solution.positions, solution.newton_iterations)
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    })
}

#[test]
fn newton_over_three_parts_matches_the_serial_solve_and_repeats_bit_for_bit() {
    let _one_at_a_time = one_at_a_time();
    for (name, asm) in assemblers(true) {
        let (dofs, f) = loads(&asm, 300.0);
        let serial = {
            let mut p = StaticProblem::new(&asm, &dofs, &f).unwrap();
            let options = NewtonOptions { load_steps: 2, ..NewtonOptions::default() };
            newton(&mut p, LinearSolver::default().build().as_mut(), &options).unwrap()
        };
        assert!(serial.status.is_converged());
        let first = distributed_newton(&asm, &dofs, &f, 3);
        let again = distributed_newton(&asm, &dofs, &f, 3);
        let x0 = asm.rest_positions();
        let u_max = serial.positions.iter().zip(x0).fold(0.0f64, |m, (x, x0)| m.max((x - x0).abs()));
        assert!(u_max > 1e-3, "{name}: the load moves the bar ({u_max})");
        for (rank, (x, iterations)) in first.iter().enumerate() {
            assert_eq!(*iterations, serial.newton_iterations, "{name}: rank {rank}");
            // Every process holds the same state, and the same as the last run.
            assert_eq!(x, &first[0].0, "{name}: rank {rank}");
            assert_eq!(x, &again[rank].0, "{name}: rank {rank}, second run");
            let diff = x.iter().zip(&serial.positions).fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
            assert!(
                diff <= 1e-9 * u_max,
                "{name}: rank {rank} differs from the serial solve by {diff:e} (u {u_max:e})"
            );
        }
    }
}

#[test]
fn one_process_is_the_serial_linear_solve() {
    let _one_at_a_time = one_at_a_time();
    let (_, asm) = assemblers(false).remove(1);
    let (dofs, f) = loads(&asm, 300.0);
    let partition = Partition::new(&asm, 1).unwrap();
    let mut part = PartProblem::new(&asm, &partition, &OneProcess, &dofs, &f).unwrap();
    let solver = LinearSolver::default();
    let parted = linear_solve(&mut part, solver.build().as_mut(), 1e-10).unwrap();
    let mut whole = StaticProblem::new(&asm, &dofs, &f).unwrap();
    let serial = linear_solve(&mut whole, solver.build().as_mut(), 1e-10).unwrap();
    assert!(parted.status.is_converged());
    let diff = parted.positions.iter().zip(&serial.positions).fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    assert!(diff < 1e-14, "{diff:e}");
    assert_eq!(part.dofs().num_free(), dofs.num_free());
}
