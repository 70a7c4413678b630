//! Solver tests against analytical answers.

use std::sync::Arc;
use tetfem_assembly::{Assembler, DofMap};
use tetfem_material::{Lame, LinearElastic, Material, NeoHookean};
use tetfem_mesh::{box_mesh, BoxSplit, TetMesh};
use tetfem_solve::{
    solve_linear, solve_newton, CgOptions, Cholesky, Failure, LuSolver, Note, Ordering, Preconditioner, Predictor,
    SolveError, StaticOptions, Status, SymmetricSolver,
};

const E: f64 = 1e6;
const NU: f64 = 0.3;

fn lame() -> Lame {
    Lame::from_youngs_poisson(E, NU).unwrap()
}

/// A bar [0, L]×[0, W]×[0, W] stretched to λ1 along x by prescribed end displacements,
/// held against rigid motion only at points where the homogeneous answer already is zero.
fn stretched_bar(mesh: &TetMesh, stretch: f64) -> DofMap {
    let (lo, hi) = mesh.bounding_box();
    let length = hi.x - lo.x;
    let mut fixed = Vec::new();
    for (v, p) in mesh.vertices().iter().enumerate() {
        if p.x == lo.x {
            fixed.push((3 * v, 0.0));
        }
        if p.x == hi.x {
            fixed.push((3 * v, (stretch - 1.0) * length));
        }
        if p.x == lo.x && p.y == lo.y && p.z == lo.z {
            fixed.extend([(3 * v + 1, 0.0), (3 * v + 2, 0.0)]);
        }
        if p.x == lo.x && p.y == hi.y && p.z == lo.z {
            fixed.push((3 * v + 2, 0.0));
        }
        if p.x == lo.x && p.y == lo.y && p.z == hi.z {
            fixed.push((3 * v + 1, 0.0));
        }
    }
    DofMap::new(3 * mesh.num_vertices(), fixed).unwrap()
}

fn max_error_against(mesh: &TetMesh, x: &[f64], stretch: [f64; 3]) -> f64 {
    mesh.vertices()
        .iter()
        .enumerate()
        .map(|(v, p)| (0..3).map(|c| (x[3 * v + c] - stretch[c] * p[c]).abs()).fold(0.0, f64::max))
        .fold(0.0, f64::max)
}

#[test]
fn linear_uniaxial_stretch_is_exact() {
    let mesh = box_mesh([7, 3, 4], 0.05, BoxSplit::Conforming).unwrap();
    let asm = Assembler::new(&mesh, Arc::new(LinearElastic::new(lame())));
    let eps = 1e-3;
    let dofs = stretched_bar(&mesh, 1.0 + eps);
    let f = vec![0.0; asm.num_dofs()];
    let sol = solve_linear(&asm, &dofs, &f, &StaticOptions::default()).unwrap();
    assert!(sol.status.is_converged());
    let err = max_error_against(&mesh, &sol.positions, [1.0 + eps, 1.0 - NU * eps, 1.0 - NU * eps]);
    // A linear field is in the P1 space: the answer is exact up to the solver's roundoff.
    assert!(err < 1e-13, "max error {err:e}");
}

/// Lateral stretch λ2 of Neo-Hookean uniaxial stress at axial stretch λ1: the root of
/// P22 = μ(λ2 − 1/λ2) + λ ln(λ1 λ2²)/λ2, by bisection.
fn neohookean_lateral_stretch(l1: f64, lame: Lame) -> f64 {
    let p22 = |l2: f64| lame.mu * (l2 - 1.0 / l2) + lame.lambda * (l1 * l2 * l2).ln() / l2;
    let (mut a, mut b) = (0.1, 1.5);
    for _ in 0..200 {
        let m = 0.5 * (a + b);
        if p22(m) > 0.0 {
            b = m;
        } else {
            a = m;
        }
    }
    0.5 * (a + b)
}

#[test]
fn neohookean_uniaxial_stretch_matches_analytical() {
    let mesh = box_mesh([6, 3, 3], 0.1, BoxSplit::Conforming).unwrap();
    let asm = Assembler::new(&mesh, Arc::new(NeoHookean::new(lame())));
    let l1 = 1.5;
    let l2 = neohookean_lateral_stretch(l1, lame());
    let dofs = stretched_bar(&mesh, l1);
    let f = vec![0.0; asm.num_dofs()];
    let options = StaticOptions { load_steps: 3, ..Default::default() };
    let sol = solve_newton(&asm, &dofs, &f, &options).unwrap();
    assert!(sol.status.is_converged(), "{:?}", sol.status);
    let err = max_error_against(&mesh, &sol.positions, [l1, l2, l2]);
    assert!(err < 1e-9, "max error {err:e} (lateral stretch {l2})");
    // Three steps, as asked: nothing needed a cutback.
    assert_eq!(sol.load_factor, 1.0);
    let factors: Vec<f64> = sol.steps.iter().map(|s| s.load_factor).collect();
    assert_eq!(factors, [1.0 / 3.0, 2.0 / 3.0, 1.0]);
    assert!(sol.steps.iter().all(|s| s.failure.is_none()));
    // Quadratic convergence: the last step cuts the residual by far more than a linear rate.
    let final_step = sol.iterations.last().unwrap().load_step;
    let last: Vec<f64> =
        sol.iterations.iter().filter(|i| i.load_step == final_step).map(|i| i.relative_residual).collect();
    let n = last.len();
    assert!(n >= 3 && last[n - 1] < 1e-9 && last[n - 1] < last[n - 2] * last[n - 2] * 1e3, "{last:?}");
}

/// The observed load path: the rest state, then each converged step with its load factor
/// and positions, the last being the solution's.
#[test]
fn load_steps_are_observed_in_order() {
    let mesh = box_mesh([6, 3, 3], 0.1, BoxSplit::Conforming).unwrap();
    let asm = Assembler::new(&mesh, Arc::new(NeoHookean::new(lame())));
    let dofs = stretched_bar(&mesh, 1.5);
    let f = vec![0.0; asm.num_dofs()];
    let options = StaticOptions { load_steps: 4, ..Default::default() };
    let mut seen: Vec<(usize, f64, Vec<f64>)> = Vec::new();
    let mut observe = |p: &tetfem_solve::PathPoint, x: &[f64]| seen.push((p.step, p.load_factor, x.to_vec()));
    let mut solver = options.solver.build();
    let sol = tetfem_solve::solve_newton_observed_using(&asm, &dofs, &f, None, &options, solver.as_mut(), &mut observe)
        .unwrap();
    assert!(sol.status.is_converged());
    let steps: Vec<(usize, f64)> = seen.iter().map(|s| (s.0, s.1)).collect();
    assert_eq!(steps, [(0, 0.0), (1, 0.25), (2, 0.5), (3, 0.75), (4, 1.0)]);
    assert_eq!(seen[0].2, asm.rest_positions());
    assert_eq!(seen[4].2, sol.positions);
    // The stretch grows with the load: the bar's far end moves further at every step.
    let far_end = |x: &[f64]| (0..x.len() / 3).map(|v| x[3 * v]).fold(f64::NEG_INFINITY, f64::max);
    assert!(seen.windows(2).all(|w| far_end(&w[1].2) > far_end(&w[0].2)));
}

/// Newton on a linear material is one linear solve: without a predictor it takes one
/// iteration; the tangent predictor is that solve, so Newton starts converged.
#[test]
fn newton_on_linear_material_takes_one_step() {
    let mesh = box_mesh([5, 3, 3], 0.1, BoxSplit::Conforming).unwrap();
    let asm = Assembler::new(&mesh, Arc::new(LinearElastic::new(lame())));
    let dofs = stretched_bar(&mesh, 1.01);
    let f = vec![0.0; asm.num_dofs()];
    let linear = solve_linear(&asm, &dofs, &f, &StaticOptions::default()).unwrap();
    for (predictor, iterations) in [(Predictor::None, 1), (Predictor::Tangent, 0), (Predictor::Extrapolation, 0)] {
        let options = StaticOptions { predictor, ..StaticOptions::default() };
        let newton = solve_newton(&asm, &dofs, &f, &options).unwrap();
        assert!(newton.status.is_converged());
        assert_eq!(newton.newton_iterations, iterations, "{predictor:?}");
        assert_eq!(newton.steps.len(), 1);
        assert_eq!(newton.steps[0].predicted, predictor != Predictor::None);
        let diff = newton.positions.iter().zip(&linear.positions).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        assert!(diff < 1e-14, "{predictor:?}: {diff:e}");
    }
}

#[test]
fn unheld_body_is_reported_not_factored() {
    let mesh = box_mesh([3, 3, 3], 0.1, BoxSplit::Conforming).unwrap();
    let asm = Assembler::new(&mesh, Arc::new(LinearElastic::new(lame())));
    // Only x is held: the body can slide in y and z and spin about x.
    let dofs = DofMap::new(asm.num_dofs(), (0..9).map(|v| (3 * v, 0.0))).unwrap();
    let f = vec![1.0; asm.num_dofs()];
    let err = solve_linear(&asm, &dofs, &f, &StaticOptions::default()).unwrap_err();
    assert!(matches!(err, SolveError::NotPositiveDefinite { .. }), "{err:?}");
    assert!(err.to_string().contains("rigid"));
    let all = DofMap::new(asm.num_dofs(), (0..asm.num_dofs()).map(|d| (d, 0.0))).unwrap();
    assert_eq!(solve_linear(&asm, &all, &f, &StaticOptions::default()).unwrap_err(), SolveError::NothingFree);
}

/// A run that reaches no load at all keeps the rest state, says so, and reports every
/// cut-back attempt down to the smallest increment.
#[test]
fn non_convergence_is_reported_with_the_last_converged_state() {
    let mesh = box_mesh([5, 2, 2], 0.1, BoxSplit::Conforming).unwrap();
    let material: Arc<dyn Material> = Arc::new(NeoHookean::new(lame()));
    let asm = Assembler::new(&mesh, material);
    let dofs = stretched_bar(&mesh, 2.0);
    let f = vec![0.0; asm.num_dofs()];
    // No iterations allowed: no step can converge, whatever its size.
    let options = StaticOptions { max_iterations: 0, min_load_increment: 0.1, ..Default::default() };
    let sol = solve_newton(&asm, &dofs, &f, &options).unwrap();
    let Status::NotConverged(Failure::LoadNotReached { load_factor, attempted, increment, cause }) = &sol.status else {
        panic!("{:?}", sol.status)
    };
    assert_eq!((*load_factor, *attempted, *increment), (0.0, 0.125, 0.125));
    assert!(matches!(**cause, Failure::IterationLimit { iterations: 0, .. }), "{cause:?}");
    // 1, 1/2, 1/4, 1/8: the next halving would go below 0.1.
    let tried: Vec<f64> = sol.steps.iter().map(|s| s.load_factor).collect();
    assert_eq!(tried, [1.0, 0.5, 0.25, 0.125]);
    assert!(sol.steps.iter().all(|s| s.failure.is_some()));
    assert_eq!(sol.load_factor, 0.0);
    assert_eq!(sol.positions, asm.rest_positions());
    assert!(sol.status.failure().unwrap().to_string().contains("reached 0.0000 % of the load"));
    assert_eq!(sol.iterations.last().unwrap().notes, [Note::IterationLimit]);
}

/// A step that fails is cut back and retried from the last converged state; the run then
/// reaches the full load, and the result equals a run in small fixed steps.
#[test]
fn failed_steps_are_cut_back_and_the_run_reaches_the_full_load() {
    let mesh = box_mesh([5, 2, 2], 0.1, BoxSplit::Conforming).unwrap();
    let asm = Assembler::new(&mesh, Arc::new(NeoHookean::new(lame())));
    let dofs = stretched_bar(&mesh, 2.0);
    let f = vec![0.0; asm.num_dofs()];
    // Three iterations cannot take a stretch to 2 in one step, but can take small ones.
    let options = StaticOptions { max_iterations: 3, ..Default::default() };
    let sol = solve_newton(&asm, &dofs, &f, &options).unwrap();
    assert!(sol.status.is_converged(), "{:?}", sol.status);
    assert_eq!(sol.load_factor, 1.0);
    assert!(sol.steps.iter().any(|s| s.failure.is_some()), "no cutback happened: {:?}", sol.steps);
    // Each attempt starts where the last converged one ended.
    let mut done = 0.0;
    for s in &sol.steps {
        assert_eq!(s.load_factor_start, done, "{:?}", sol.steps);
        if s.failure.is_none() {
            done = s.load_factor;
        }
    }
    assert_eq!(done, 1.0);
    let l2 = neohookean_lateral_stretch(2.0, lame());
    let err = max_error_against(&mesh, &sol.positions, [2.0, l2, l2]);
    assert!(err < 1e-9, "max error {err:e}");
}

/// Compressing a Neo-Hookean cube by 50 % in one requested step: without a predictor the
/// first layer of elements folds before Newton starts; with either predictor (and
/// cutbacks where needed) the run reaches the homogeneous solution.
#[test]
fn large_prescribed_compression_converges_with_a_predictor() {
    let mesh = box_mesh([5, 5, 5], 0.025, BoxSplit::Conforming).unwrap();
    let asm = Assembler::new(&mesh, Arc::new(NeoHookean::new(lame())));
    let dofs = stretched_bar(&mesh, 0.5);
    let f = vec![0.0; asm.num_dofs()];
    let l2 = neohookean_lateral_stretch(0.5, lame());
    for predictor in [Predictor::None, Predictor::Tangent, Predictor::Extrapolation] {
        let options = StaticOptions { predictor, ..Default::default() };
        let sol = solve_newton(&asm, &dofs, &f, &options).unwrap();
        assert!(sol.status.is_converged(), "{predictor:?}: {:?}", sol.status);
        let err = max_error_against(&mesh, &sol.positions, [0.5, l2, l2]);
        assert!(err < 1e-9, "{predictor:?}: max error {err:e}");
        let cutbacks = sol.steps.iter().filter(|s| s.failure.is_some()).count();
        eprintln!(
            "{predictor:?}: {} steps, {cutbacks} cut back, {} Newton iterations",
            sol.steps.len(),
            sol.newton_iterations
        );
        if predictor == Predictor::None {
            // The first attempt folds the layer next to the moved face.
            assert!(matches!(sol.steps[0].failure, Some(Failure::InadmissibleState { .. })), "{:?}", sol.steps[0]);
        } else {
            assert!(sol.steps[0].predicted);
        }
    }
}

/// Dense check of a factorization on a grid stiffness matrix with both orderings.
#[test]
fn cholesky_solves_with_both_orderings_and_nested_dissection_fills_less() {
    let mesh = box_mesh([12, 12, 12], 0.1, BoxSplit::Conforming).unwrap();
    let asm = Assembler::new(&mesh, Arc::new(LinearElastic::new(lame())));
    let mut k = asm.new_stiffness();
    asm.stiffness(asm.rest_positions(), &mut k).unwrap();
    // Hold the bottom layer so that K is positive definite.
    let x0 = asm.rest_positions();
    let dofs = DofMap::new(asm.num_dofs(), (0..asm.num_dofs()).filter(|&d| x0[d - d % 3 + 2] == 0.0).map(|d| (d, 0.0)))
        .unwrap();
    let reduced = tetfem_assembly::ReducedMatrix::new(&k, &dofs);
    let a = reduced.as_csmat();
    let b: Vec<f64> = (0..a.rows()).map(|i| ((i * 37) % 11) as f64 - 5.0).collect();
    let mut fills = Vec::new();
    for ordering in [Ordering::NestedDissection, Ordering::Amd] {
        let mut chol = Cholesky::analyze(a, ordering).unwrap();
        assert_eq!(chol.ordering(), ordering);
        chol.factor(a).unwrap();
        let mut x = b.clone();
        chol.solve_in_place(&mut x);
        let ax = a * &sprs::CsVec::new(x.len(), (0..x.len()).collect(), x.clone());
        let res = (0..x.len()).map(|i| (ax.get(i).copied().unwrap_or(0.0) - b[i]).abs()).fold(0.0, f64::max);
        let bmax = b.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        assert!(res < 1e-9 * bmax, "{ordering:?}: residual {res:e}");
        fills.push(chol.factor_len());
    }
    assert!(fills[0] < fills[1], "nested dissection fill {} vs AMD {}", fills[0], fills[1]);
    assert_eq!(Cholesky::analyze(a, Ordering::Auto).unwrap().ordering(), Ordering::Amd);
}

/// The three ways to factor agree: borrowing the matrix, taking it (one-shot solves drop
/// it before the factor is allocated), and with a diagonal shift against the shifted
/// matrix itself; a matrix of another pattern with as many entries is refused.
#[test]
fn cholesky_factor_owned_and_shifted_agree_with_factor() {
    let mesh = box_mesh([8, 6, 6], 0.1, BoxSplit::Conforming).unwrap();
    let asm = Assembler::new(&mesh, Arc::new(LinearElastic::new(lame())));
    let mut k = asm.new_stiffness();
    asm.stiffness(asm.rest_positions(), &mut k).unwrap();
    let x0 = asm.rest_positions();
    let dofs =
        DofMap::new(asm.num_dofs(), (0..asm.num_dofs()).filter(|&d| x0[d - d % 3] == 0.0).map(|d| (d, 0.0))).unwrap();
    let a = tetfem_assembly::ReducedMatrix::new(&k, &dofs).into_csmat();
    let n = a.rows();
    let b: Vec<f64> = (0..n).map(|i| ((i * 13) % 7) as f64 - 3.0).collect();
    for ordering in [Ordering::NestedDissection, Ordering::Amd] {
        let solve = |chol: &Cholesky| {
            let mut x = b.clone();
            chol.solve_in_place(&mut x);
            x
        };
        let mut chol = Cholesky::analyze(&a, ordering).unwrap();
        chol.factor(&a).unwrap();
        let borrowed = solve(&chol);
        chol.factor_owned(a.clone(), 0.0).unwrap();
        assert_eq!(solve(&chol), borrowed, "{ordering:?}: factor_owned differs from factor");

        // (A + s·I) x = b, against the factor of A + s·I built explicitly.
        let shift = 0.3 * a.diag_iter().map(|v| v.copied().unwrap_or(0.0)).sum::<f64>() / n as f64;
        let mut shifted = a.clone();
        for i in 0..n {
            *shifted.get_mut(i, i).unwrap() += shift;
        }
        chol.factor_shifted(&a, shift).unwrap();
        let x = solve(&chol);
        chol.factor(&shifted).unwrap();
        let reference = solve(&chol);
        let scale = reference.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        assert!(max_abs_diff(&x, &reference) <= 1e-12 * scale, "{ordering:?}: shifted factor");
        assert!(max_abs_diff(&x, &borrowed) > 1e-6 * scale, "{ordering:?}: the shift had no effect");

        // Same size and number of entries, other pattern: row 0 loses its diagonal, row 1
        // gains an entry it did not have.
        let free_col = (0..n).find(|&c| a.get(1, c).is_none()).unwrap();
        let mut moved = sprs::TriMat::new((n, n));
        for (v, (r, c)) in a.iter() {
            if (r, c) == (0, 0) {
                moved.add_triplet(1, free_col, *v);
            } else {
                moved.add_triplet(r, c, *v);
            }
        }
        let other: sprs::CsMat<f64> = moved.to_csr();
        assert_eq!(other.nnz(), a.nnz());
        let refused = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| chol.factor(&other)));
        assert!(refused.is_err(), "{ordering:?}: a matrix of another pattern was factored");
    }
}

#[test]
fn thread_count_changes_the_solution_at_most_at_roundoff() {
    let mesh = box_mesh([16, 6, 6], 0.05, BoxSplit::Conforming).unwrap();
    let asm = Assembler::new(&mesh, Arc::new(NeoHookean::new(lame())));
    let x0 = asm.rest_positions().to_vec();
    let dofs =
        DofMap::new(asm.num_dofs(), (0..asm.num_dofs()).filter(|&d| x0[d - d % 3] == 0.0).map(|d| (d, 0.0))).unwrap();
    let f: Vec<f64> = (0..asm.num_dofs()).map(|d| if d % 3 == 2 && x0[d - 2] > 0.7 { -20.0 } else { 0.0 }).collect();
    let options = StaticOptions::default().with_ordering(Ordering::NestedDissection);
    let run = |threads| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| solve_newton(&asm, &dofs, &f, &options).unwrap())
    };
    let (one, two) = (run(1), run(2));
    assert!(one.status.is_converged() && two.status.is_converged());
    let umax = one.positions.iter().zip(&x0).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    let diff = one.positions.iter().zip(&two.positions).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    // Both runs meet rtol = 1e-9; their iterates may differ by roundoff times the
    // condition number, far below the solution tolerance.
    assert!(diff <= 1e-9 * umax, "difference {diff:e} against displacement {umax:e}");
}

/// A slender column compressed by 10 % far beyond its buckling strain (about 0.3 %): the
/// straight compressed states Newton passes through have indefinite tangents, so the
/// diagonal-shift safeguard must step in, and the column must still reach equilibrium.
#[test]
fn indefinite_tangent_is_shifted_and_newton_still_converges() {
    let mesh = box_mesh([16, 2, 2], 0.05, BoxSplit::Conforming).unwrap();
    let asm = Assembler::new(&mesh, Arc::new(NeoHookean::new(lame())));
    let dofs = stretched_bar(&mesh, 0.9);
    let f = vec![0.0; asm.num_dofs()];
    let options = StaticOptions { load_steps: 4, max_iterations: 100, ..Default::default() };
    let sol = solve_newton(&asm, &dofs, &f, &options).unwrap();
    let shifted = sol.iterations.iter().filter(|i| i.shift > 0.0).count();
    assert!(
        shifted > 0,
        "no shifted tangent in {:?}",
        sol.iterations.iter().map(|i| i.note_text()).collect::<Vec<_>>()
    );
    assert!(sol
        .iterations
        .iter()
        .any(|i| i.notes.iter().any(|n| matches!(n, Note::TangentShifted { shift } if *shift > 0.0))));
    assert!(sol.status.is_converged(), "{:?}", sol.status);
    assert!(sol.iterations.iter().all(|i| i.min_j > 0.0));
}

/// A cantilever of 20×8×8 vertices (ν = 0.45), clamped at x = 0, pulled down at its end.
fn cantilever(material: Arc<dyn Material>) -> (Assembler, DofMap, Vec<f64>) {
    let mesh = box_mesh([20, 8, 8], 0.025, BoxSplit::Conforming).unwrap();
    let asm = Assembler::new(&mesh, material);
    let x0 = asm.rest_positions().to_vec();
    let dofs =
        DofMap::new(asm.num_dofs(), (0..asm.num_dofs()).filter(|&d| x0[d - d % 3] == 0.0).map(|d| (d, 0.0))).unwrap();
    let f: Vec<f64> = (0..asm.num_dofs()).map(|d| if d % 3 == 2 && x0[d - 2] > 0.47 { -50.0 } else { 0.0 }).collect();
    (asm, dofs, f)
}

fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
}

/// Conjugate gradients with either preconditioner reproduce the direct solution to the
/// accuracy their tolerance promises, and incomplete Cholesky needs far fewer iterations.
#[test]
fn conjugate_gradients_match_the_direct_solver() {
    let lame = Lame::from_youngs_poisson(1e7, 0.45).unwrap();
    let (asm, dofs, f) = cantilever(Arc::new(LinearElastic::new(lame)));
    let direct = solve_linear(&asm, &dofs, &f, &StaticOptions::default()).unwrap();
    let umax = direct.displacement(asm.rest_positions()).iter().fold(0.0f64, |m, u| m.max(u.abs()));
    let mut iterations = Vec::new();
    for pre in [Preconditioner::IncompleteCholesky, Preconditioner::Jacobi] {
        let options =
            StaticOptions::default().with_cg(CgOptions { rtol: 1e-10, preconditioner: pre, ..CgOptions::default() });
        let cg = solve_linear(&asm, &dofs, &f, &options).unwrap();
        assert!(cg.status.is_converged(), "{pre:?}: {:?}", cg.status);
        assert_eq!(cg.solver.name, "conjugate_gradient");
        let worst = cg.linear.max_relative_residual.unwrap();
        assert!(worst <= 1e-9, "{pre:?}: {worst}");
        // Both preconditioners land at roundoff distance from the direct solution here; the
        // bound leaves orders of magnitude of room for that while staying far below the
        // worst case rtol·κ(K) the theory allows, so a wrong answer still fails.
        let diff = max_abs_diff(&cg.positions, &direct.positions);
        assert!(diff < 1e-10 * umax, "{pre:?}: {diff:e} against {umax:e}");
        iterations.push(cg.linear.iterations);
    }
    // IC(0) should take well under half of Jacobi's iterations; the README's CG table has
    // the counts on larger grids.
    assert!(iterations[0] * 2 < iterations[1], "{iterations:?}");
}

/// Newton with conjugate-gradient directions converges to the same Neo-Hookean
/// equilibrium as with the direct solver, in the same number of steps.
#[test]
fn newton_with_conjugate_gradients_converges() {
    let lame = Lame::from_youngs_poisson(1e7, 0.45).unwrap();
    let (asm, dofs, f) = cantilever(Arc::new(NeoHookean::new(lame)));
    let direct = solve_newton(&asm, &dofs, &f, &StaticOptions::default()).unwrap();
    let options = StaticOptions::default().with_cg(CgOptions::default());
    let cg = solve_newton(&asm, &dofs, &f, &options).unwrap();
    assert!(direct.status.is_converged() && cg.status.is_converged(), "{:?}", cg.status);
    let umax = direct.displacement(asm.rest_positions()).iter().fold(0.0f64, |m, u| m.max(u.abs()));
    assert!(max_abs_diff(&cg.positions, &direct.positions) < 1e-7 * umax);
    assert!(
        cg.newton_iterations <= direct.newton_iterations + 1,
        "{} vs {}",
        cg.newton_iterations,
        direct.newton_iterations
    );
    assert!(cg.linear.iterations > 0);
}

/// The iterates are bitwise the same for any thread count.
#[test]
fn conjugate_gradients_are_deterministic_across_threads() {
    let lame = Lame::from_youngs_poisson(1e7, 0.45).unwrap();
    let (asm, dofs, f) = cantilever(Arc::new(LinearElastic::new(lame)));
    let options = StaticOptions::default().with_cg(CgOptions::default());
    let run = |threads| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| solve_linear(&asm, &dofs, &f, &options).unwrap())
    };
    let (one, three) = (run(1), run(3));
    assert_eq!(one.positions, three.positions);
    assert_eq!(one.linear, three.linear);
}

/// An unheld body: CG meets the zero-curvature rigid mode or stalls, and the linear
/// solve says so rather than returning garbage as a solution.
#[test]
fn conjugate_gradients_on_an_unheld_body_do_not_pass_as_converged() {
    let mesh = box_mesh([4, 2, 2], 0.1, BoxSplit::Conforming).unwrap();
    let asm = Assembler::new(&mesh, Arc::new(LinearElastic::new(lame())));
    let dofs = DofMap::new(asm.num_dofs(), [(0, 0.0)]).unwrap();
    let mut f = vec![0.0; asm.num_dofs()];
    f[asm.num_dofs() - 1] = 1.0;
    let options = StaticOptions::default().with_cg(CgOptions { max_iterations: 500, ..CgOptions::default() });
    match solve_linear(&asm, &dofs, &f, &options) {
        Err(SolveError::NotPositiveDefinite { .. }) => {}
        Ok(sol) => assert!(!sol.status.is_converged(), "{:?}", sol.status),
        Err(e) => panic!("unexpected error {e}"),
    }
}

/// A third linear solver, written outside the crate against the trait alone (dense
/// Cholesky of nalgebra), drives Newton to the same equilibrium as the built-in direct
/// solver, to roundoff.
#[test]
fn a_solver_written_against_the_trait_drives_newton() {
    use tetfem_solve::{newton, SolveReport, SolverInfo, StaticProblem, SymmetricSolver};

    struct Dense(Option<nalgebra::Cholesky<f64, nalgebra::Dyn>>, usize);
    impl SymmetricSolver for Dense {
        fn analyze(&mut self, a: &sprs::CsMat<f64>) -> Result<(), SolveError> {
            self.1 = a.rows();
            Ok(())
        }
        fn factor(&mut self, a: &sprs::CsMat<f64>, shift: f64) -> Result<(), SolveError> {
            let mut m = nalgebra::DMatrix::zeros(self.1, self.1);
            for (v, (i, j)) in a.iter() {
                m[(i, j)] = *v;
            }
            for i in 0..self.1 {
                m[(i, i)] += shift;
            }
            self.0 = Some(m.cholesky().ok_or(SolveError::NotPositiveDefinite { unknown: 0 })?);
            Ok(())
        }
        fn solve(&mut self, _a: &sprs::CsMat<f64>, rhs: &mut [f64]) -> Result<SolveReport, SolveError> {
            let x = self.0.as_ref().unwrap().solve(&nalgebra::DVector::from_column_slice(rhs));
            rhs.copy_from_slice(x.as_slice());
            Ok(SolveReport::exact())
        }
        fn info(&self) -> SolverInfo {
            SolverInfo { name: "dense".into(), ordering: None, stored_values: self.1 * self.1 }
        }
    }

    let mesh = box_mesh([5, 2, 2], 0.1, BoxSplit::Conforming).unwrap();
    let asm = Assembler::new(&mesh, Arc::new(NeoHookean::new(lame())));
    let dofs = stretched_bar(&mesh, 1.3);
    let f = vec![0.0; asm.num_dofs()];
    let options = StaticOptions::default();
    let built_in = solve_newton(&asm, &dofs, &f, &options).unwrap();
    let mut problem = StaticProblem::new(&asm, &dofs, &f).unwrap();
    let mut dense = Dense(None, 0);
    let own = newton(&mut problem, &mut dense, &options.newton()).unwrap();
    assert!(own.status.is_converged(), "{:?}", own.status);
    assert_eq!(own.solver.name, "dense");
    assert_eq!(own.newton_iterations, built_in.newton_iterations);
    let scale = built_in.positions.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    assert!(max_abs_diff(&own.positions, &built_in.positions) < 1e-12 * scale);
}

/// A problem written outside the crate: a chain of springs with a nonlinear (cubic)
/// hardening, fixed at one end and pulled at the other, whose equilibrium is known in
/// closed form: every spring carries the end force F, so each stretches by s with
/// k s + c s³ = F.
#[test]
fn a_problem_written_against_the_trait_is_solved_by_newton() {
    use tetfem_assembly::StiffnessMatrix;
    use tetfem_solve::{newton, NewtonOptions, Problem};

    // Springs along x between consecutive nodes; y and z are fixed. The tangent pattern
    // comes from a chain of tets' assembler: a mesh of 1×1×n boxes has every consecutive
    // pair of nodes along an edge coupled.
    let n = 6;
    let mesh = box_mesh([n + 1, 2, 2], 1.0, BoxSplit::Conforming).unwrap();
    let asm = Assembler::new(&mesh, Arc::new(LinearElastic::new(lame())));
    let x0 = asm.rest_positions().to_vec();
    // The chain: the nodes at y = z = 0, in order of x.
    let mut chain: Vec<usize> =
        (0..mesh.num_vertices()).filter(|&v| x0[3 * v + 1] == 0.0 && x0[3 * v + 2] == 0.0).collect();
    chain.sort_by(|&a, &b| x0[3 * a].total_cmp(&x0[3 * b]));
    let on_chain = |d: usize| chain.contains(&(d / 3)) && d.is_multiple_of(3) && d / 3 != chain[0];
    let dofs = DofMap::new(asm.num_dofs(), (0..asm.num_dofs()).filter(|&d| !on_chain(d)).map(|d| (d, 0.0))).unwrap();
    let (k, c, force) = (100.0, 5e3, 40.0);

    struct Springs<'a> {
        asm: &'a Assembler,
        dofs: &'a DofMap,
        chain: Vec<usize>,
        k: f64,
        c: f64,
        force: f64,
    }
    impl Problem for Springs<'_> {
        fn dofs(&self) -> &DofMap {
            self.dofs
        }
        fn rest_positions(&self) -> &[f64] {
            self.asm.rest_positions()
        }
        fn load_norm(&self) -> f64 {
            self.force
        }
        fn potential(&mut self, x: &[f64], t: f64) -> (f64, f64) {
            let x0 = self.asm.rest_positions();
            let mut e = 0.0;
            for w in self.chain.windows(2) {
                let s = (x[3 * w[1]] - x0[3 * w[1]]) - (x[3 * w[0]] - x0[3 * w[0]]);
                e += 0.5 * self.k * s * s + 0.25 * self.c * s.powi(4);
            }
            let end = *self.chain.last().unwrap();
            e -= t * self.force * (x[3 * end] - x0[3 * end]);
            (e, 1e-12 * e.abs())
        }
        fn residual(&mut self, x: &[f64], t: f64, out: &mut [f64]) -> Result<(), tetfem_assembly::AssemblyError> {
            let x0 = self.asm.rest_positions();
            out.fill(0.0);
            for w in self.chain.windows(2) {
                let s = (x[3 * w[1]] - x0[3 * w[1]]) - (x[3 * w[0]] - x0[3 * w[0]]);
                let tension = self.k * s + self.c * s.powi(3);
                out[3 * w[0]] += tension;
                out[3 * w[1]] -= tension;
            }
            out[3 * self.chain.last().unwrap()] += t * self.force;
            Ok(())
        }
        fn new_tangent(&self) -> StiffnessMatrix {
            self.asm.new_stiffness()
        }
        fn tangent(
            &mut self,
            x: &[f64],
            _t: f64,
            m: &mut StiffnessMatrix,
        ) -> Result<(), tetfem_assembly::AssemblyError> {
            let x0 = self.asm.rest_positions();
            // Start from the elastic stiffness scaled to nothing, so the pattern is kept.
            self.asm.stiffness(x0, m)?;
            let triplets: Vec<_> = m.as_csmat().iter().map(|(v, (i, j))| (i, j, -v)).collect();
            m.add_triplets(&triplets, 1.0, false)?;
            let mut springs = Vec::new();
            for w in self.chain.windows(2) {
                let s = (x[3 * w[1]] - x0[3 * w[1]]) - (x[3 * w[0]] - x0[3 * w[0]]);
                let ks = self.k + 3.0 * self.c * s * s;
                let (a, b) = (3 * w[0], 3 * w[1]);
                springs.extend([(a, a, ks), (b, b, ks), (a, b, -ks), (b, a, -ks)]);
            }
            // Fixed DOFs need a nonzero diagonal only in the full matrix; they are removed.
            m.add_triplets(&springs, 1.0, false)
        }
        fn min_jacobian(&self, _x: &[f64]) -> (f64, usize) {
            (1.0, 0)
        }
    }

    let mut problem = Springs { asm: &asm, dofs: &dofs, chain: chain.clone(), k, c, force };
    let mut solver = tetfem_solve::LinearSolver::default().build();
    let sol = newton(&mut problem, solver.as_mut(), &NewtonOptions { rtol: 1e-12, ..Default::default() }).unwrap();
    assert!(sol.status.is_converged(), "{:?}", sol.status);
    // k s + c s³ = F by Newton on the scalar equation.
    let mut s = force / k;
    for _ in 0..50 {
        s -= (k * s + c * s.powi(3) - force) / (k + 3.0 * c * s * s);
    }
    let end = *chain.last().unwrap();
    let expected = (chain.len() - 1) as f64 * s;
    let got = sol.positions[3 * end] - x0[3 * end];
    assert!((got - expected).abs() < 1e-10 * expected, "{got} vs {expected}");
    assert!(sol.newton_iterations >= 3, "a nonlinear problem takes several Newton steps");
}

/// A load beyond what floating point carries (1e160 N: its square overflows) must not
/// pass as converged: the residual is infinite, and both solvers say so.
#[test]
fn an_overflowing_load_is_not_converged() {
    let mesh = box_mesh([4, 2, 2], 0.1, BoxSplit::Conforming).unwrap();
    let x0: Vec<f64> = mesh.vertices().iter().flat_map(|p| [p.x, p.y, p.z]).collect();
    let clamp = (0..x0.len()).filter(|&d| x0[d - d % 3] == 0.0).map(|d| (d, 0.0));
    let n = x0.len();
    let dofs = DofMap::new(n, clamp).unwrap();
    let mut f = vec![0.0; n];
    f[n - 1] = 1e160;
    let neo = Assembler::new(&mesh, Arc::new(NeoHookean::new(lame())));
    let sol = solve_newton(&neo, &dofs, &f, &StaticOptions::default()).unwrap();
    assert!(!sol.status.is_converged(), "{:?}", sol.status);
    assert!(sol.positions.iter().all(|x| x.is_finite()));
    // The linear answer, 1e155 m, overflows det F on the displaced mesh: not a success.
    let lin = Assembler::new(&mesh, Arc::new(LinearElastic::new(lame())));
    let sol = solve_linear(&lin, &dofs, &f, &StaticOptions::default()).unwrap();
    assert!(sol.status.failure().unwrap().to_string().contains("not a finite number"), "{:?}", sol.status);
    // A non-finite load is never solved.
    f[n - 1] = f64::INFINITY;
    let sol = solve_linear(&lin, &dofs, &f, &StaticOptions::default()).unwrap();
    assert!(sol.status.failure().unwrap().to_string().contains("not a finite number"), "{:?}", sol.status);
}

/// Scaling the moduli and the loads by the same factor leaves the displacement unchanged,
/// from 1e-156 (whose squared residuals, 1e-312, would underflow to zero and pass the rest
/// state off as converged) to 1e150.
#[test]
fn newton_is_invariant_to_the_scale_of_moduli_and_loads() {
    let mesh = box_mesh([5, 3, 3], 0.025, BoxSplit::Conforming).unwrap();
    let x0: Vec<f64> = mesh.vertices().iter().flat_map(|p| [p.x, p.y, p.z]).collect();
    let n = x0.len();
    let dofs = DofMap::new(n, (0..n).filter(|&d| x0[d - d % 3] == 0.0).map(|d| (d, 0.0))).unwrap();
    let solve = |s: f64| {
        let lame = Lame::from_youngs_poisson(1e6 * s, 0.45).unwrap();
        let asm = Assembler::new(&mesh, Arc::new(NeoHookean::new(lame)));
        let f: Vec<f64> = (0..n).map(|d| if d % 3 == 2 && x0[d - 2] == 0.1 { -s } else { 0.0 }).collect();
        let sol = solve_newton(&asm, &dofs, &f, &StaticOptions::default()).unwrap();
        assert!(sol.status.is_converged(), "scale {s:e}: {:?}", sol.status);
        (sol.displacement(&x0), sol.newton_iterations)
    };
    let (reference, iterations) = solve(1.0);
    let umax = reference.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(umax > 1e-6);
    for s in [1e-156, 1e150] {
        let (u, its) = solve(s);
        assert!(its <= iterations + 1, "scale {s:e}: {its} iterations against {iterations}");
        let diff = max_abs_diff(&u, &reference);
        assert!(diff <= 1e-8 * umax, "scale {s:e}: displacement differs by {diff:e} of {umax:e}");
    }
}

/// Newton on a 5×3×3-vertex Neo-Hookean box (E = 1 MPa, ν = 0.45, clamped at x = 0) with
/// a force on each tip node swept over 12 orders of magnitude, 1 nN to 100 N, in one load
/// step: each converges within a bounded number of iterations, and where the response is
/// linear (up to 1 mN) the tip deflection is proportional to the force to 1e-6. Small
/// loads used to stall: Ψ's terms of order μ cancelled to roundoff far above their energy
/// changes, and the line search rejected every full step.
#[test]
fn newton_converges_for_tip_loads_over_twelve_orders_of_magnitude() {
    let h = 0.025;
    let mesh = box_mesh([5, 3, 3], h, BoxSplit::Conforming).unwrap();
    let lame = Lame::from_youngs_poisson(1e6, 0.45).unwrap();
    let asm = Assembler::new(&mesh, Arc::new(NeoHookean::new(lame)));
    let x0 = asm.rest_positions().to_vec();
    let length = 4.0 * h;
    let dofs =
        DofMap::new(asm.num_dofs(), (0..asm.num_dofs()).filter(|&d| x0[d - d % 3] == 0.0).map(|d| (d, 0.0))).unwrap();
    let tip: Vec<usize> = (0..mesh.num_vertices()).filter(|&v| x0[3 * v] == length).collect();
    assert_eq!(tip.len(), 9);
    let mut compliance = None;
    for k in -9..=2 {
        let force = 10f64.powi(k);
        let mut f = vec![0.0; asm.num_dofs()];
        for &v in &tip {
            f[3 * v + 2] = -force;
        }
        let sol = solve_newton(&asm, &dofs, &f, &StaticOptions::default()).unwrap();
        assert!(sol.status.is_converged(), "{force:e} N: {:?}", sol.status);
        assert!(sol.newton_iterations <= 12, "{force:e} N: {} iterations", sol.newton_iterations);
        let deflection = -tip.iter().map(|&v| sol.positions[3 * v + 2] - x0[3 * v + 2]).sum::<f64>() / 9.0;
        if force <= 1e-3 {
            let c = deflection / force;
            let c0 = *compliance.get_or_insert(c);
            assert!((c - c0).abs() <= 1e-6 * c0, "{force:e} N: compliance {c:e} against {c0:e}");
        }
        assert!(deflection > 0.0, "{force:e} N: the tip did not move down");
    }
}

/// The mixed formulation through Newton at ν = 0.4999, both orders: tip loads from 1 µN
/// to 100 N converge (the averaged bulk energy keeps its digits near rest as the
/// displacement one does), and for small loads the Neo-Hookean compliance equals the
/// mixed linear-elastic one (the split's tangent at rest is linear elasticity's).
///
/// Below 1 µN the load is lost in roundoff at this ν, for any formulation: F carries
/// rounding ε|F|, which λ = 5000 μ turns into stress noise of λε ≈ 4e-7 Pa, the mean
/// bending stress of a 1 nN load here.
#[test]
fn mixed_newton_converges_for_tip_loads_over_eight_orders_of_magnitude() {
    let h = 0.025;
    let mesh = box_mesh([5, 3, 3], h, BoxSplit::Conforming).unwrap();
    let lame = Lame::from_youngs_poisson(1e6, 0.4999).unwrap();
    let nodes = tetfem_mesh::QuadraticNodes::new(&mesh);
    use tetfem_assembly::Formulation;
    for (order, formulation) in [(1, Formulation::Mixed), (2, Formulation::Mixed), (2, Formulation::LinearPressure)] {
        let build = |m: Arc<dyn tetfem_material::Material>| {
            let asm = if order == 1 {
                Assembler::new(&mesh, m)
            } else {
                Assembler::quadratic(&mesh, &nodes, vec![m], vec![0; mesh.num_tets()]).unwrap()
            };
            asm.with_formulation(formulation).unwrap()
        };
        let asm = build(Arc::new(NeoHookean::new(lame)));
        let linear = build(Arc::new(tetfem_material::LinearElastic::new(lame)));
        let x0 = asm.rest_positions().to_vec();
        let length = 4.0 * h;
        let fixed = (0..asm.num_dofs()).filter(|&d| x0[d - d % 3] == 0.0).map(|d| (d, 0.0));
        let dofs = DofMap::new(asm.num_dofs(), fixed).unwrap();
        let tip: Vec<usize> = (0..asm.num_nodes()).filter(|&v| x0[3 * v] == length).collect();
        let load = |force: f64| {
            let mut f = vec![0.0; asm.num_dofs()];
            for &v in &tip {
                f[3 * v + 2] = -force / tip.len() as f64;
            }
            f
        };
        let deflection = |x: &[f64]| -tip.iter().map(|&v| x[3 * v + 2] - x0[3 * v + 2]).sum::<f64>() / tip.len() as f64;
        let lin = solve_linear(&linear, &dofs, &load(1.0), &StaticOptions::default()).unwrap();
        let c_linear = deflection(&lin.positions);
        for k in -6..=2 {
            let force = 10f64.powi(k);
            let options = StaticOptions { load_steps: if force > 1.0 { 10 } else { 1 }, ..StaticOptions::default() };
            let sol = solve_newton(&asm, &dofs, &load(force), &options).unwrap();
            assert!(sol.status.is_converged(), "order {order} {formulation:?}, {force:e} N: {:?}", sol.status);
            let c = deflection(&sol.positions) / force;
            eprintln!(
                "order {order}, {force:e} N: {} iterations, deflection {:.3e} m",
                sol.newton_iterations,
                c * force
            );
            // From rest, a large load's first Newton step changes volume at second order,
            // which λ = 5000 μ punishes: the line search shortens it and the residual
            // jumps before quadratic convergence sets in (one step at 10 N takes 10
            // iterations with 4-node tets, 18 with 10-node ones, and 100 N does not
            // converge in 50). Load steps are what such loads need.
            assert!(
                force > 1.0 || sol.newton_iterations <= 8,
                "order {order}, {force:e} N: {} iterations",
                sol.newton_iterations
            );
            assert!(c > 0.0, "order {order}, {force:e} N: the tip did not move down");
            if (1e-4..=1e-2).contains(&force) {
                // Second-order effects are O(strain) relative, about 1e-5 at 1e-2 N; the
                // roundoff noise λε/σ is about 1e-5 at 1e-4 N. 1e-4 covers both.
                let err = (c - c_linear).abs() / c_linear;
                assert!(err <= 1e-4, "order {order}, {force:e} N: {c:e} vs linear {c_linear:e} ({err:.1e})");
            }
        }
    }
}

/// The inertia from LDLᵀ counts the eigenvalues of K − σI below zero exactly as a dense
/// eigensolver does, for shifts between K's eigenvalues, on a small matrix (which faer
/// factors simplicially) and a larger one (supernodally); and it leaves the Cholesky
/// factor in place.
#[test]
fn inertia_counts_negative_eigenvalues_like_a_dense_eigensolver() {
    for dims in [[3, 3, 3], [7, 5, 5]] {
        let mesh = box_mesh(dims, 0.1, BoxSplit::Conforming).unwrap();
        let asm = Assembler::new(&mesh, Arc::new(LinearElastic::new(lame())));
        let mut k = asm.new_stiffness();
        asm.stiffness(asm.rest_positions(), &mut k).unwrap();
        let x0 = asm.rest_positions();
        let held = (0..asm.num_dofs()).filter(|&d| x0[d - d % 3 + 2] == 0.0).map(|d| (d, 0.0));
        let dofs = DofMap::new(asm.num_dofs(), held).unwrap();
        let reduced = tetfem_assembly::ReducedMatrix::new(&k, &dofs);
        let a = reduced.as_csmat().clone();
        let n = a.rows();
        let mut dense = nalgebra::DMatrix::<f64>::zeros(n, n);
        for (v, (r, c)) in a.iter() {
            dense[(r, c)] = *v;
        }
        let mut eig: Vec<f64> = dense.clone().symmetric_eigen().eigenvalues.iter().copied().collect();
        eig.sort_by(f64::total_cmp);
        let mut chol = Cholesky::analyze(&a, Ordering::Amd).unwrap();
        chol.factor(&a).unwrap();
        let b: Vec<f64> = (0..n).map(|i| (i % 7) as f64).collect();
        let mut before = b.clone();
        chol.solve_in_place(&mut before);
        // Shifts halfway between consecutive distinct eigenvalues (the box's symmetry
        // makes many double), so no shifted eigenvalue is near zero: K − σI has exactly
        // `m` negative ones.
        for start in [0, 1, 5, n / 3, n - 1] {
            let m = (start.max(1)..n).find(|&i| eig[i] - eig[i - 1] > 1e-6 * eig[i]).unwrap_or(n);
            let m = if start == 0 { 0 } else { m };
            let sigma = if m == 0 {
                0.5 * eig[0]
            } else if m == n {
                2.0 * eig[n - 1]
            } else {
                0.5 * (eig[m - 1] + eig[m])
            };
            let mut shifted = a.clone();
            for r in 0..n {
                *shifted.get_mut(r, r).unwrap() -= sigma;
            }
            let inertia = chol.inertia(&shifted).unwrap();
            assert!(inertia.complete, "{dims:?}, m = {m}");
            assert_eq!((inertia.negative, inertia.zero, inertia.positive), (m, 0, n - m), "{dims:?}, σ = {sigma:e}");
        }
        let mut after = b.clone();
        chol.solve_in_place(&mut after);
        assert_eq!(before, after, "the inertia disturbed the Cholesky factor");
        // The indefinite factorization solves K − σI x = b for a σ past a few eigenvalues
        // (where LLᵀ fails), to the accuracy the dense solve has.
        let m = (5..n).find(|&i| eig[i] - eig[i - 1] > 1e-6 * eig[i]).unwrap();
        let sigma = 0.5 * (eig[m - 1] + eig[m]);
        let mut shifted = a.clone();
        for r in 0..n {
            *shifted.get_mut(r, r).unwrap() -= sigma;
        }
        assert!(chol.factor_shifted(&a, -sigma).is_err(), "LLᵀ of an indefinite matrix must fail");
        let inertia = chol.factor_indefinite(&shifted, 0.0).unwrap();
        assert_eq!(inertia.negative, m);
        let mut x = b.clone();
        chol.solve_in_place(&mut x);
        let mut dense_shifted = dense.clone();
        for r in 0..n {
            dense_shifted[(r, r)] -= sigma;
        }
        let exact = dense_shifted.lu().solve(&nalgebra::DVector::from_vec(b.clone())).unwrap();
        let err = (nalgebra::DVector::from_vec(x) - &exact).norm() / exact.norm();
        assert!(err < 1e-8, "{dims:?}: LDLᵀ solve off by {err:e}");
    }
}

/// The sparse LU solves a non-symmetric system with a symmetric pattern (a stiffness plus
/// an antisymmetric part on its own entries, as a follower load's Jacobian adds) as a
/// dense LU does, with and without a diagonal shift.
#[test]
fn lu_solves_a_nonsymmetric_system_like_a_dense_lu() {
    let mesh = box_mesh([4, 3, 3], 0.1, BoxSplit::Conforming).unwrap();
    let asm = Assembler::new(&mesh, Arc::new(LinearElastic::new(lame())));
    let mut k = asm.new_stiffness();
    asm.stiffness(asm.rest_positions(), &mut k).unwrap();
    let x0 = asm.rest_positions();
    let held = (0..asm.num_dofs()).filter(|&d| x0[d - d % 3] == 0.0).map(|d| (d, 0.0));
    let dofs = DofMap::new(asm.num_dofs(), held).unwrap();
    let mut a = tetfem_assembly::ReducedMatrix::new(&k, &dofs).as_csmat().clone();
    let scale = a.diag_iter().map(|v| v.map_or(0.0, |v| v.abs())).fold(0.0, f64::max);
    let n = a.rows();
    for r in 0..n {
        let (start, end) = (a.indptr().index(r), a.indptr().index(r + 1));
        for p in start..end {
            let c = a.indices()[p];
            a.data_mut()[p] += 0.05 * scale * ((r as f64) - (c as f64)).signum() * (((r + 2 * c) % 5) as f64 / 5.0);
        }
    }
    let mut dense = nalgebra::DMatrix::<f64>::zeros(n, n);
    for (v, (r, c)) in a.iter() {
        dense[(r, c)] = *v;
    }
    assert!((&dense - dense.transpose()).norm() > 1e-3 * dense.norm(), "the test matrix must not be symmetric");
    let b: Vec<f64> = (0..n).map(|i| ((i * 7) % 11) as f64 - 5.0).collect();
    let mut lu = LuSolver::new();
    assert!(lu.takes_nonsymmetric());
    lu.analyze(&a).unwrap();
    for shift in [0.0, 0.3 * scale] {
        lu.factor(&a, shift).unwrap();
        let mut x = b.clone();
        lu.solve(&a, &mut x).unwrap();
        let shifted = &dense + nalgebra::DMatrix::<f64>::identity(n, n) * shift;
        let exact = shifted.lu().solve(&nalgebra::DVector::from_vec(b.clone())).unwrap();
        let err = (nalgebra::DVector::from_vec(x) - &exact).norm() / exact.norm();
        assert!(err < 1e-10, "shift {shift:e}: off by {err:e}");
    }
}
