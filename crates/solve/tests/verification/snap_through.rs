//! Arc-length continuation through a limit point: a shallow clamped arch pushed down at its
//! crown snaps through. Load control cannot pass the limit load; the arc-length path
//! must follow the same equilibrium curve that a displacement-controlled run of the same
//! structure traces (the crown's displacement prescribed instead of its force), point by
//! point, with the residual below tolerance at each converged point and the tangent's
//! negative eigenvalues telling the unstable branch.
//!
//! The curve is printed by
//! `cargo test -p tetfem-solve --test tests verification::snap_through -- --nocapture`.

use super::*;
use std::time::Instant;
use tetfem_material::NeoHookean;
use tetfem_mesh::circular_arch;
use tetfem_solve::{arc_length, newton, ArcLengthOptions, LinearSolver, NewtonOptions, StaticProblem};

/// The clamped circular arch of `span` and `rise` (midline), `thickness` × `width`, with
/// `nx` elements along the span and `nz` through the thickness (one across the width).
/// Returns the mesh, the crown vertex (top surface, mid-span, on y = 0) and the clamped
/// vertices (both end faces).
pub(super) fn arch(
    span: f64,
    rise: f64,
    thickness: f64,
    width: f64,
    nx: usize,
    nz: usize,
) -> (TetMesh, usize, Vec<usize>) {
    assert!(nx.is_multiple_of(2), "the crown needs a vertex at mid-span");
    let mesh = circular_arch(span, rise, thickness, width, [nx, 1, nz]).unwrap();
    // The bent box keeps the box's vertex order: (i, j, k) is i·2·(nz + 1) + j·(nz + 1) + k.
    let index = |i: usize, j: usize, k: usize| i * 2 * (nz + 1) + j * (nz + 1) + k;
    let crown = index(nx / 2, 0, nz);
    assert!((mesh.vertices()[crown].z - (rise + thickness / 2.0)).abs() < 1e-12);
    let clamped =
        [0, nx].iter().flat_map(|&i| (0..2).flat_map(move |j| (0..=nz).map(move |k| index(i, j, k)))).collect();
    (mesh, crown, clamped)
}

/// Reference: the displacement-controlled path of the same arch. Every arc-length point
/// (λ, w) on the part of the path where the crown moves down monotonically is solved again
/// with the crown's vertical displacement prescribed to w (its horizontal ones free, as
/// under the force), and the crown's reaction must be λ·F: the same curve.
#[test]
fn shallow_arch_snaps_through_on_the_displacement_controlled_path() {
    let start = Instant::now();
    let (span, rise, thickness, width) = (1.0, 0.1, 0.02, 0.02);
    let (mesh, crown, clamped) = arch(span, rise, thickness, width, 40, 2);
    let asm = Assembler::new(&mesh, Arc::new(NeoHookean::new(lame(1e6, 0.3))));
    let n = asm.num_dofs();
    let fixed: Vec<(usize, f64)> = clamped.iter().flat_map(|&v| (0..3).map(move |c| (3 * v + c, 0.0))).collect();
    let dofs = DofMap::new(n, fixed.clone()).unwrap();
    let load = 1.0;
    let crown_z = 3 * crown + 2;
    let mut f = vec![0.0; n];
    f[crown_z] = -load;
    let rtol = 1e-9;
    let options = ArcLengthOptions { rtol, initial_increment: 0.05, ..ArcLengthOptions::default() };

    // (λ, crown displacement w, negative eigenvalues, ‖r‖ / ‖f‖ rechecked outside the solver)
    let mut path: Vec<(f64, f64, Option<usize>, f64)> = Vec::new();
    let mut check = StaticProblem::new(&asm, &dofs, &f).unwrap();
    let mut residual = vec![0.0; n];
    let mut observe = |point: &tetfem_solve::PathPoint, x: &[f64]| {
        use tetfem_solve::Problem;
        check.residual(x, point.load_factor, &mut residual).unwrap();
        let r: f64 = dofs.free_dofs().iter().map(|&d| residual[d] * residual[d]).sum::<f64>().sqrt();
        let w = x[crown_z] - asm.rest_positions()[crown_z];
        path.push((point.load_factor, w, point.negative_eigenvalues, r / load));
    };
    let mut problem = StaticProblem::new(&asm, &dofs, &f).unwrap();
    let mut solver = LinearSolver::default().build();
    let solution = arc_length(&mut problem, solver.as_mut(), &options, &mut observe).unwrap();
    assert!(solution.status.is_converged(), "{:?}", solution.status);
    assert_eq!(solution.load_factor, 1.0);
    let arc_time = start.elapsed().as_secs_f64();

    eprintln!(
        "shallow arch, span {span} m, rise {rise} m, {thickness} × {width} m, NH E = 1 MPa ν = 0.3, F = {load} N:"
    );
    eprintln!("{:>5} {:>10} {:>12} {:>4} {:>10}", "step", "λ", "w (mm)", "neg", "‖r‖/‖f‖");
    for (k, (lam, w, neg, r)) in path.iter().enumerate() {
        eprintln!("{k:>5} {lam:>10.6} {:>12.5} {:>4} {r:>10.2e}", 1e3 * w, neg.map_or("-".into(), |n| n.to_string()));
    }
    // Every converged point is in equilibrium, by a residual computed outside the solver.
    for (lam, _, _, r) in &path {
        assert!(*r <= rtol, "λ = {lam}: ‖r‖/‖f‖ = {r:e}");
    }
    // The path passes a limit point: λ rises to a maximum below the full load, falls on
    // an unstable branch (one negative eigenvalue), and rises again to the full load.
    let peak = (1..path.len() - 1)
        .find(|&k| path[k + 1].0 < path[k].0)
        .expect("λ never decreases along the path: no limit point");
    let lam_limit = path[peak].0;
    let valley = path[peak..].iter().map(|p| p.0).fold(f64::INFINITY, f64::min);
    eprintln!(
        "limit load {:.4} N at w = {:.3} mm, valley {:.4} N; {} steps, {} corrector iterations, {arc_time:.2} s",
        lam_limit * load,
        1e3 * path[peak].1,
        valley * load,
        solution.steps.iter().filter(|s| s.failure.is_none()).count(),
        solution.newton_iterations
    );
    assert!(lam_limit < 1.0, "the limit load {lam_limit} is not below the full load");
    assert!(valley < 0.8 * lam_limit, "no drop after the limit point: valley {valley}, limit {lam_limit}");
    // Stable (no negative eigenvalue) up to the limit point, one negative eigenvalue
    // between the limit point and the valley, stable again after: the count changes
    // exactly twice, each time next to the extremum of λ that the sampled path brackets.
    let valley_at = peak + path[peak..].iter().position(|p| p.0 == valley).unwrap();
    let counts: Vec<usize> = path.iter().map(|p| p.2.expect("counted at every point")).collect();
    let changes: Vec<usize> = (1..counts.len()).filter(|&k| counts[k] != counts[k - 1]).collect();
    assert_eq!(changes.len(), 2, "stability changes at {changes:?}: {counts:?}");
    assert!(
        changes[0].abs_diff(peak) <= 1 && changes[1].abs_diff(valley_at) <= 1,
        "{changes:?}, limit {peak}, valley {valley_at}"
    );
    assert_eq!((counts[0], counts[changes[0]], counts[changes[1]]), (0, 1, 0), "{counts:?}");
    assert!(solution.steps.iter().all(|s| s.failure.is_none()), "no step should need a cutback on this path");

    // Displacement control of the same structure, at the path's own crown displacements.
    let mut compared = 0;
    let mut worst: f64 = 0.0;
    let mut w_prev = 0.0;
    let mut dc_negative = Vec::new();
    for (lam, w, _, _) in path.iter().skip(1) {
        if *w >= w_prev {
            break; // the crown moves down monotonically up to here
        }
        w_prev = *w;
        let mut held = fixed.clone();
        held.push((crown_z, *w));
        let dofs_w = DofMap::new(n, held).unwrap();
        let zero = vec![0.0; n];
        let mut problem = StaticProblem::new(&asm, &dofs_w, &zero).unwrap();
        let mut solver = LinearSolver::default().build();
        let newton_options = NewtonOptions { rtol: 1e-10, load_steps: 2, stability: true, ..NewtonOptions::default() };
        let sol = newton(&mut problem, solver.as_mut(), &newton_options).unwrap();
        assert!(sol.status.is_converged(), "w = {w}: {:?}", sol.status);
        // Held at the crown, the arch is stable all the way: what load control loses at
        // the limit point, displacement control keeps.
        let negative: Vec<Option<usize>> = sol.steps.iter().map(|s| s.negative_eigenvalues).collect();
        dc_negative.extend(negative);
        let mut force = vec![0.0; n];
        asm.force(&sol.positions, &mut force).unwrap();
        // At the crown, f_int + (applied force) = 0: the force the prescribed motion takes
        // is −f_int, the arc-length one −λF.
        let reaction = force[crown_z];
        let error = (reaction - lam * load).abs() / (lam_limit * load);
        worst = worst.max(error);
        compared += 1;
    }
    eprintln!(
        "displacement control at {compared} of the path's points: largest |R − λF| / F_limit = {worst:.2e}; {:.2} s in all",
        start.elapsed().as_secs_f64()
    );
    assert!(dc_negative.iter().all(|n| *n == Some(0)), "displacement control met an unstable state: {dc_negative:?}");
    // Load control of the same arch, to the same full load.
    let mut problem = StaticProblem::new(&asm, &dofs, &f).unwrap();
    let mut solver = LinearSolver::default().build();
    let lc = newton(
        &mut problem,
        solver.as_mut(),
        &NewtonOptions { load_steps: 10, stability: true, ..NewtonOptions::default() },
    )
    .unwrap();
    eprintln!(
        "load control in 10 steps: {:?} at λ = {:.4}, crown w = {:.3} mm, {} attempts, negative eigenvalues {:?}",
        lc.status.is_converged(),
        lc.load_factor,
        1e3 * (lc.positions[crown_z] - asm.rest_positions()[crown_z]),
        lc.steps.len(),
        lc.steps.iter().map(|s| s.negative_eigenvalues).collect::<Vec<_>>()
    );
    // Load control's line search on the energy jumps from the stable branch before the
    // limit point to the snapped one (the static picture of the dynamic snap), and lands
    // on the same state at full load.
    assert!(lc.status.is_converged());
    let w_end = path.last().unwrap().1;
    let w_lc = lc.positions[crown_z] - asm.rest_positions()[crown_z];
    assert!((w_lc - w_end).abs() < 1e-8 * w_end.abs(), "load control ends at w = {w_lc}, the path at {w_end}");
    assert!(compared >= 10, "only {compared} points on the monotone part of the path");
    // Both runs converge to rtol ≈ 1e-9 of the load; their difference is that, amplified
    // by the conditioning near the limit point (the arch's tangent is nearly singular there).
    assert!(worst < 1e-8, "arc-length and displacement control differ by {worst:e} of the limit load");
}
