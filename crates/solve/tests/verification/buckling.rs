//! Buckling of a clamped–free column under a compressive end load, found by the tangent's
//! inertia: the straight, compressed state is stable below the critical load and has
//! negative eigenvalues above it (two at once for a square section, whose two bending
//! modes share the load). Bisection on "the count is positive" gives the critical load of
//! each mesh, against Euler's π²EI/(2L)², with the measured convergence in mesh and
//! element order.
//!
//! The table is printed by
//! `cargo test -p tetfem-solve --test tests verification::buckling -- --nocapture`.

use super::*;
use std::f64::consts::PI;
use std::time::Instant;
use tetfem_assembly::surface_traction_load;
use tetfem_material::NeoHookean;
use tetfem_mesh::{box_mesh, BoxSplit};
use tetfem_solve::{newton, LinearSolver, NewtonOptions, StaticProblem};

/// The critical load of the clamped–free column [0, a]² × [0, L] of `m` elements across
/// its section (cubes of side a/m), elements of `order`, under a uniform compressive
/// traction on its top face: the least load at which the tangent of the compressed state
/// has a negative eigenvalue, bracketed to `rtol` by bisection from [lo, hi]. Returns
/// the critical load, the eigenvalue count 5 % above it, the free DOFs and the solves.
fn critical_load(
    order: ElementOrder,
    (a, length): (f64, f64),
    m: usize,
    material: Arc<dyn Material>,
    (mut lo, mut hi): (f64, f64),
    rtol: f64,
) -> (f64, usize, usize, usize) {
    let h = a / m as f64;
    let nz = (length / h).round() as usize;
    let mesh = box_mesh([m + 1, m + 1, nz + 1], h, BoxSplit::Conforming).unwrap();
    let eps = 1e-9 * length;
    let top: Vec<[usize; 3]> =
        mesh.boundary_faces().into_iter().filter(|f| f.iter().all(|&v| mesh.vertices()[v].z > length - eps)).collect();
    let (asm, positions, quadratic) = match order {
        ElementOrder::Tet4 => (Assembler::new(&mesh, material), mesh.vertices().to_vec(), None),
        ElementOrder::Tet10 => {
            let (q, asm, positions) = quadratic_model(&mesh, material);
            (asm, positions, Some(q))
        }
    };
    // The unit load: 1 N in all, downward.
    let traction = Vector3::new(0.0, 0.0, -1.0 / (a * a));
    let mut unit = vec![0.0; asm.num_dofs()];
    match &quadratic {
        None => surface_traction_load(asm.rest_positions(), &top, traction, &mut unit),
        Some(q) => {
            let faces: Vec<[usize; 6]> = top.iter().map(|&face| q.face_nodes(face).unwrap()).collect();
            tetfem_assembly::quadratic_surface_traction_load(asm.rest_positions(), &faces, traction, &mut unit);
        }
    }
    let dofs = prescribe_nodes(&positions, |n| positions[n].z < eps, |_| Vector3::zeros());
    let options = NewtonOptions { rtol: 1e-10, stability: true, ..NewtonOptions::default() };
    let mut solves = 0;
    let mut count_at = |p: f64| {
        let f: Vec<f64> = unit.iter().map(|v| v * p).collect();
        let mut problem = StaticProblem::new(&asm, &dofs, &f).unwrap();
        let mut solver = LinearSolver::default().build();
        let sol = newton(&mut problem, solver.as_mut(), &options).unwrap();
        assert!(sol.status.is_converged(), "P = {p:e}: {:?}", sol.status);
        solves += 1;
        sol.steps.last().unwrap().negative_eigenvalues.expect("counted")
    };
    assert_eq!(count_at(lo), 0, "the column is unstable at the bracket's low end {lo:e}");
    assert!(count_at(hi) > 0, "the column is still stable at the bracket's high end {hi:e}");
    while hi - lo > rtol * hi {
        let mid = 0.5 * (lo + hi);
        if count_at(mid) == 0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    // The mesh's diagonals split the square section's two modes slightly; 5 % above the
    // first, both are past.
    let above = count_at(1.05 * hi);
    (0.5 * (lo + hi), above, dofs.num_free(), solves)
}

/// Reference: Euler's load of the clamped–free column, π²EI/(2L)², I = a⁴/12, with
/// Timoshenko's shear correction 1/(1 + P/(κGA)), κ = 10(1+ν)/(12+11ν) (0.2 % here).
#[test]
fn column_buckles_at_eulers_load() {
    let start = Instant::now();
    let (a, length, youngs, poisson): (f64, f64, f64, f64) = (0.01, 0.2, 1e6, 0.3);
    let material: Arc<dyn Material> = Arc::new(NeoHookean::new(lame(youngs, poisson)));
    let euler = PI * PI * youngs * a.powi(4) / 12.0 / (4.0 * length * length);
    let shear = youngs / (2.0 * (1.0 + poisson));
    let kappa = 10.0 * (1.0 + poisson) / (12.0 + 11.0 * poisson);
    let reference = euler / (1.0 + euler / (kappa * shear * a * a));
    eprintln!(
        "clamped–free column {a} × {a} × {length} m, NH E = {youngs:e} Pa, ν = {poisson}: Euler {euler:.5e} N, with \
         shear {reference:.5e} N"
    );
    eprintln!(
        "{:>8} {:>3} {:>7} {:>12} {:>9} {:>4} {:>7} {:>7}",
        "elements", "m", "DOFs", "P_cr (N)", "error", "neg", "solves", "s"
    );
    let mut errors = Vec::new();
    for (order, m) in
        [(ElementOrder::Tet4, 2), (ElementOrder::Tet4, 4), (ElementOrder::Tet10, 1), (ElementOrder::Tet10, 2)]
    {
        let t = Instant::now();
        let (p, neg, dofs, solves) =
            critical_load(order, (a, length), m, material.clone(), (0.5 * reference, 4.0 * reference), 1e-4);
        let error = p / reference - 1.0;
        eprintln!(
            "{:>8} {m:>3} {dofs:>7} {p:>12.5e} {:>8.3}% {neg:>4} {solves:>7} {:>7.2}",
            if order == ElementOrder::Tet4 { "4-node" } else { "10-node" },
            100.0 * error,
            t.elapsed().as_secs_f64()
        );
        // The square section's two bending modes buckle at one load (to the mesh's
        // asymmetry).
        assert_eq!(neg, 2, "{order:?} m = {m}: {neg} negative eigenvalues above the critical load");
        errors.push((order, m, error));
    }
    eprintln!("{:.1} s in all", start.elapsed().as_secs_f64());
    // Stiffer than the column, never softer (a conforming discretization's eigenvalues
    // bound the continuum's from above), and converging with the mesh and the order.
    for &(order, m, e) in &errors {
        assert!(e > -2e-3, "{order:?} m = {m}: {:.3} % below the reference", 100.0 * e);
    }
    let e = |order, m| errors.iter().find(|x| x.0 == order && x.1 == m).unwrap().2;
    assert!(e(ElementOrder::Tet4, 4) < 0.5 * e(ElementOrder::Tet4, 2), "4-node tets do not converge");
    assert!(e(ElementOrder::Tet10, 2) < e(ElementOrder::Tet10, 1), "10-node tets do not converge");
    // 10-node tets two elements across: within 1 % of Euler–Timoshenko.
    assert!(e(ElementOrder::Tet10, 2).abs() < 0.01, "10-node m = 2: {:.3} %", 100.0 * e(ElementOrder::Tet10, 2));
}
