//! Smoothed-aggregation multigrid: the V-cycle is a symmetric preconditioner, the
//! hierarchy carries the rigid-body modes, CG with it agrees with the direct solver, and
//! its iteration count stays nearly flat as the mesh is refined.

use std::sync::Arc;
use std::time::Instant;
use tetfem_assembly::{Assembler, DofMap, ReducedMatrix};
use tetfem_material::{Lame, LinearElastic};
use tetfem_mesh::{box_mesh, BoxSplit};
use tetfem_solve::{
    solve_linear, CgOptions, Multigrid, MultigridOptions, NearNullSpace, Preconditioner, StaticOptions,
};

/// A cantilever [0, 4a] × [0, a] × [0, a] of `m` cubes across (side 0.1/m), clamped at
/// x = 0, with its reduced stiffness, DOF map, assembler and a tip load.
fn cantilever(m: usize, poisson: f64) -> (Assembler, DofMap, Vec<f64>) {
    let mesh = box_mesh([4 * m + 1, m + 1, m + 1], 0.1 / m as f64, BoxSplit::Conforming).unwrap();
    let asm = Assembler::new(&mesh, Arc::new(LinearElastic::new(Lame::from_youngs_poisson(1e6, poisson).unwrap())));
    let x0 = asm.rest_positions().to_vec();
    let fixed = (0..asm.num_dofs()).filter(|&d| x0[d - d % 3] < 1e-12).map(|d| (d, 0.0));
    let dofs = DofMap::new(asm.num_dofs(), fixed).unwrap();
    let mut f = vec![0.0; asm.num_dofs()];
    for v in 0..mesh.num_vertices() {
        if x0[3 * v] > 0.4 - 1e-9 {
            f[3 * v + 2] = -1.0;
        }
    }
    (asm, dofs, f)
}

fn reduced(asm: &Assembler, dofs: &DofMap) -> sprs::CsMat<f64> {
    let mut k = asm.new_stiffness();
    asm.stiffness(asm.rest_positions(), &mut k).unwrap();
    ReducedMatrix::new(&k, dofs).as_csmat().clone()
}

/// ⟨M x, y⟩ = ⟨x, M y⟩ to roundoff, M positive (⟨M x, x⟩ > 0), on a hierarchy of three or
/// more levels.
#[test]
fn v_cycle_is_symmetric_and_positive() {
    let (asm, dofs, _) = cantilever(4, 0.3);
    let a = reduced(&asm, &dofs);
    let nns = NearNullSpace::rigid_body(asm.rest_positions(), dofs.free_dofs());
    let options = MultigridOptions { coarse_size: 50, ..MultigridOptions::default() };
    let mg = Multigrid::new(&a, &nns, &options).unwrap();
    assert!(mg.num_levels() >= 3, "levels {:?}", mg.level_sizes());
    let n = a.rows();
    let x: Vec<f64> = (0..n).map(|i| ((i * 37) % 17) as f64 - 8.0).collect();
    let y: Vec<f64> = (0..n).map(|i| ((i * 11) % 13) as f64 - 6.0).collect();
    let (mut mx, mut my) = (vec![0.0; n], vec![0.0; n]);
    mg.apply(&x, &mut mx);
    mg.apply(&y, &mut my);
    let dot = |u: &[f64], v: &[f64]| u.iter().zip(v).map(|(a, b)| a * b).sum::<f64>();
    let (xy, yx) = (dot(&mx, &y), dot(&x, &my));
    assert!((xy - yx).abs() <= 1e-10 * xy.abs().max(yx.abs()), "{xy} vs {yx}");
    assert!(dot(&mx, &x) > 0.0 && dot(&my, &y) > 0.0);
}

/// The near-null space built from the node coordinates is that of elasticity: a free
/// body's stiffness maps each of the six rigid-body modes to zero (to roundoff of K).
#[test]
fn rigid_body_modes_are_in_the_near_null_space() {
    let mesh = box_mesh([5, 4, 3], 0.05, BoxSplit::Conforming).unwrap();
    let asm = Assembler::new(&mesh, Arc::new(LinearElastic::new(Lame::from_youngs_poisson(1e6, 0.3).unwrap())));
    let dofs = DofMap::all_free(asm.num_dofs());
    let nns = NearNullSpace::rigid_body(asm.rest_positions(), dofs.free_dofs());
    let a = reduced(&asm, &dofs);
    let scale = a.data().iter().map(|v| v.abs()).fold(0.0, f64::max);
    for mode in 0..6 {
        let b: Vec<f64> = (0..a.rows()).map(|i| nns.modes[6 * i + mode]).collect();
        let mut kb = vec![0.0; a.rows()];
        for (i, row) in a.outer_iterator().enumerate() {
            kb[i] = row.iter().map(|(j, v)| v * b[j]).sum();
        }
        let norm = kb.iter().map(|v| v * v).sum::<f64>().sqrt();
        assert!(norm < 1e-9 * scale, "mode {mode}: |K b| = {norm:e}");
    }
}

/// CG with multigrid reaches the direct solution to its tolerance, and its iterations stay
/// nearly flat over three refinements (8× the unknowns each), where IC(0)'s grow; the
/// table is printed with --nocapture.
#[test]
fn multigrid_cg_matches_direct_with_flat_iteration_counts() {
    eprintln!(
        "{:>3} {:>7} {:>6} {:>8} {:>9} {:>7} {:>7}",
        "m", "DOFs", "levels", "op.cplx", "MG its", "IC its", "MG s"
    );
    let mut iterations = Vec::new();
    for m in [2, 4, 8] {
        let (asm, dofs, f) = cantilever(m, 0.3);
        let direct = solve_linear(&asm, &dofs, &f, &StaticOptions::default()).unwrap();
        let cg = |preconditioner| {
            // A small coarsest level, so that even the coarse meshes have three levels or more.
            let multigrid = MultigridOptions { coarse_size: 100, ..MultigridOptions::default() };
            let options = StaticOptions::default().with_cg(CgOptions {
                rtol: 1e-10,
                max_iterations: 5000,
                preconditioner,
                multigrid,
            });
            let t = Instant::now();
            let sol = solve_linear(&asm, &dofs, &f, &options).unwrap();
            (sol, t.elapsed().as_secs_f64())
        };
        let (mg, t_mg) = cg(Preconditioner::Multigrid);
        let (ic, _) = cg(Preconditioner::IncompleteCholesky);
        assert!(mg.status.is_converged(), "m = {m}: {:?}", mg.status);
        let diff = mg.positions.iter().zip(&direct.positions).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        let umax = direct.displacement(asm.rest_positions()).iter().map(|v| v.abs()).fold(0.0, f64::max);
        assert!(diff < 1e-7 * umax, "m = {m}: multigrid off the direct solution by {diff:e} (|u| {umax:e})");
        let a = reduced(&asm, &dofs);
        let nns = NearNullSpace::rigid_body(asm.rest_positions(), dofs.free_dofs());
        let h =
            Multigrid::new(&a, &nns, &MultigridOptions { coarse_size: 100, ..MultigridOptions::default() }).unwrap();
        eprintln!(
            "{m:>3} {:>7} {:>6} {:>8.2} {:>9} {:>7} {t_mg:>7.2}",
            dofs.num_free(),
            h.num_levels(),
            h.operator_complexity(),
            mg.linear.iterations,
            ic.linear.iterations
        );
        iterations.push((mg.linear.iterations, ic.linear.iterations));
    }
    let (mg_first, _) = iterations[0];
    let (mg_last, ic_last) = iterations[2];
    // Measured: 19, 21, 25 iterations for 216, 1,200, 7,776 DOFs (IC(0): 35, 59, 112).
    assert!(2 * mg_last <= 3 * mg_first, "multigrid iterations grow: {iterations:?}");
    assert!(mg_last < ic_last, "multigrid should beat IC(0) at 8 across: {iterations:?}");
}

/// Every sum of the hierarchy and the cycle runs in a fixed order, so only the coarsest
/// level's Cholesky solve (faer's kernels block by thread count) can differ between one
/// thread and two: the solutions agree to roundoff, and the iteration counts exactly.
#[test]
fn multigrid_solution_is_the_same_on_one_and_two_threads() {
    let (asm, dofs, f) = cantilever(6, 0.3);
    let multigrid = MultigridOptions { coarse_size: 100, ..MultigridOptions::default() };
    let options = StaticOptions::default().with_cg(CgOptions {
        rtol: 1e-10,
        max_iterations: 5000,
        preconditioner: Preconditioner::Multigrid,
        multigrid,
    });
    let run = |threads| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| solve_linear(&asm, &dofs, &f, &options).unwrap())
    };
    let (one, two) = (run(1), run(2));
    assert_eq!(one.linear.iterations, two.linear.iterations);
    let umax = one.displacement(asm.rest_positions()).iter().map(|v| v.abs()).fold(0.0, f64::max);
    let diff = one.positions.iter().zip(&two.positions).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    assert!(diff <= 1e-12 * umax, "one and two threads differ by {diff:e} (|u| {umax:e})");
}

/// A refreshed hierarchy (aggregates kept, values recomputed) is the hierarchy built anew
/// for the new values, when the aggregates do not depend on them (θ = 0: every
/// connection is strong): the cycles agree to roundoff.
#[test]
fn refreshed_hierarchy_equals_a_new_one() {
    let (asm, dofs, _) = cantilever(4, 0.3);
    let a = reduced(&asm, &dofs);
    let nns = NearNullSpace::rigid_body(asm.rest_positions(), dofs.free_dofs());
    let options = MultigridOptions { coarse_size: 50, ..MultigridOptions::default() };
    let mut refreshed = Multigrid::new(&a, &nns, &options).unwrap();
    // New values on the same pattern: the same mesh of a nearly incompressible material.
    let (asm2, dofs2, _) = cantilever(4, 0.45);
    let b = reduced(&asm2, &dofs2);
    assert_eq!((b.nnz(), b.rows()), (a.nnz(), a.rows()));
    refreshed.refresh(&b).unwrap();
    let fresh = Multigrid::new(&b, &nns, &options).unwrap();
    assert_eq!(refreshed.level_sizes(), fresh.level_sizes());
    let n = b.rows();
    let r: Vec<f64> = (0..n).map(|i| ((i * 13) % 19) as f64 - 9.0).collect();
    let (mut z1, mut z2) = (vec![0.0; n], vec![0.0; n]);
    refreshed.apply(&r, &mut z1);
    fresh.apply(&r, &mut z2);
    let scale = z2.iter().map(|v| v.abs()).fold(0.0, f64::max);
    let diff = z1.iter().zip(&z2).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    assert!(diff <= 1e-12 * scale, "refreshed and new cycles differ by {diff:e} of {scale:e}");
}

/// Multigrid inside Newton: a Neo-Hookean cantilever bent far past the linear range (its
/// tip moves 0.38 m on a 0.4 m bar) converges to the direct solver's equilibrium (to
/// 1e-8) in as many Newton iterations, its solves stopping at Newton's forcing terms (112
/// CG iterations for 11 Newton iterations; bounded here by 20 a solve), and new tangents
/// keep the coarse levels (refreshing the finest smoother only) more often than not (7 of
/// 11).
#[test]
fn multigrid_inside_newton_reuses_its_coarse_levels_and_solves_inexactly() {
    let mesh = box_mesh([4 * 6 + 1, 7, 7], 0.1 / 6.0, BoxSplit::Conforming).unwrap();
    let lame = Lame::from_youngs_poisson(1e6, 0.3).unwrap();
    let asm = Assembler::new(&mesh, Arc::new(tetfem_material::NeoHookean::new(lame)));
    let (_, dofs, f) = cantilever(6, 0.3);
    let f: Vec<f64> = f.iter().map(|v| 8.0 * v).collect();
    let solve = |solver: &mut dyn tetfem_solve::SymmetricSolver| {
        let mut problem = tetfem_solve::StaticProblem::new(&asm, &dofs, &f).unwrap();
        tetfem_solve::newton(&mut problem, solver, &tetfem_solve::NewtonOptions::default()).unwrap()
    };
    let direct = solve(&mut tetfem_solve::DirectSolver::new(tetfem_solve::Ordering::Auto));
    assert!(direct.status.is_converged());
    let options = CgOptions { preconditioner: Preconditioner::Multigrid, ..CgOptions::default() };
    let mut cg = tetfem_solve::CgSolver::new(options);
    let sol = solve(&mut cg);
    assert!(sol.status.is_converged(), "{:?}", sol.status);
    let tip = |x: &[f64]| x.iter().zip(asm.rest_positions()).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    let (ud, um) = (tip(&direct.positions), tip(&sol.positions));
    let (partial, full) = cg.refresh_counts();
    eprintln!(
        "Neo-Hookean cantilever, max |u| {ud:.4} m: direct {} Newton iterations; multigrid {} Newton iterations, {} CG \
         iterations, {partial} set-ups keeping the coarse levels, {full} whole",
        direct.newton_iterations, sol.newton_iterations, sol.linear.iterations
    );
    assert!(ud > 0.05, "{ud}");
    assert!((ud - um).abs() < 1e-8 * ud, "{ud} vs {um}");
    assert_eq!(direct.newton_iterations, sol.newton_iterations);
    assert!(partial > full, "{partial} partial and {full} whole refreshes");
    assert!(sol.linear.iterations < 20 * sol.newton_iterations, "{} CG iterations", sol.linear.iterations);
}
