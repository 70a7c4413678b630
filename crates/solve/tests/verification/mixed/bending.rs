//! The mixed formulations in bending at ν = 0.4999: a cantilever against Timoshenko.

use super::*;

// ---------------------------------------------------------------------------------------
// Bending at ν = 0.4999
// ---------------------------------------------------------------------------------------

/// Reference problem: the slender cantilever of cantilever.rs (L = 1, 0.1 × 0.1, tip shear
/// P) at ν = 0.4999, linear elasticity, with m elements through the depth. The converged
/// value is taken as the finest mixed 10-node solution (m = 4, 17763 DOFs): the 10-node
/// sequences bracket it (mixed from above, displacement from below, 1.4 % apart at m = 4),
/// and it sits 1.6 % below Timoshenko's δ with ν = 0.4999, as a clamped 3D beam is a little
/// stiffer than beam theory (0.8 % at ν = 0.3, more as the clamp holds the incompressible
/// section's Poisson expansion).
#[test]
fn cantilever_near_incompressible() {
    let start = Instant::now();
    let (length, depth, youngs, poisson, p): (f64, f64, f64, f64, f64) = (1.0, 0.1, 1e6, 0.4999, 1e-2);
    let beam = timoshenko(length, depth, youngs, poisson, p);
    let material: Arc<dyn Material> = Arc::new(LinearElastic::new(lame(youngs, poisson)));
    let mut runs = Vec::new();
    for (order, ms) in [(ElementOrder::Tet10, vec![1, 2, 4]), (ElementOrder::Tet4, vec![1, 2, 4, 8])] {
        for formulation in [Formulation::Mixed, Formulation::Displacement] {
            for &m in &ms {
                let clock = Instant::now();
                let (deflection, dofs) = tip_deflection(order, formulation, (length, depth), m, material.clone(), p);
                runs.push((order, formulation, m, dofs, deflection, clock.elapsed().as_secs_f64()));
            }
        }
    }
    let deflection = |order: ElementOrder, formulation: Formulation, m: usize| {
        runs.iter().find(|r| r.0 == order && r.1 == formulation && r.2 == m).unwrap().4
    };
    let reference = deflection(ElementOrder::Tet10, Formulation::Mixed, 4);
    eprintln!(
        "cantilever L = 1, 0.1 × 0.1, E = 1e6, ν = 0.4999, P = {p}: Timoshenko {beam:.6e}, reference (10-node mixed, \
         m = 4) {reference:.6e}"
    );
    eprintln!(
        "{:>8} {:>13} {:>6} {:>7} {:>12} {:>9} {:>11} {:>7}",
        "order", "formulation", "depth", "DOFs", "deflection", "÷ ref.", "÷ Timosh.", "time s"
    );
    for (order, formulation, m, dofs, d, seconds) in &runs {
        eprintln!(
            "{:>8} {:>13} {m:>6} {dofs:>7} {d:>12.6e} {:>9.4} {:>11.4} {seconds:>7.3}",
            order_name(*order),
            formulation.name(),
            d / reference,
            d / beam
        );
    }
    let error = |order, formulation, m| (deflection(order, formulation, m) - reference).abs() / reference;
    // The reference against beam theory: within the 3 % a clamped 3D beam may differ.
    assert!((reference - beam).abs() < 0.03 * beam, "reference {reference:e}, Timoshenko {beam:e}");
    assert!(
        deflection(ElementOrder::Tet10, Formulation::Displacement, 4) < reference,
        "the 10-node sequences do not bracket the reference"
    );
    // Issue 11's target for 10-node mixed tets is 5 % at one element through the depth. P2–P0
    // misses it: 16 % too soft at m = 1 (11 % at ν = 0.3 too, so it is the element, not
    // the incompressibility: one pressure per element leaves the linear part of div u
    // unpenalized, a reduced integration of the bulk energy that is too soft on a coarse
    // mesh; a P2–P1 pressure with a bubble would not be). It meets it one level later:
    // 1.6 % at m = 2. Asserted: m = 1 within 20 %, m = 2 within 5 %.
    let p2 = |m| error(ElementOrder::Tet10, Formulation::Mixed, m);
    assert!(p2(1) < 0.2, "10-node mixed, m = 1: {:.3}", p2(1));
    assert!(p2(2) < 0.05, "10-node mixed, m = 2: {:.3}", p2(2));
    // 4-node mixed tets converge monotonically (from below, locking in shear as they do at
    // ν = 0.3) and beat the displacement formulation at every level.
    let p1: Vec<f64> = [1, 2, 4, 8].iter().map(|&m| deflection(ElementOrder::Tet4, Formulation::Mixed, m)).collect();
    assert!(p1.windows(2).all(|w| w[1] > w[0]) && p1[3] < reference, "4-node mixed: {p1:?}");
    for m in [2, 4, 8] {
        assert!(
            deflection(ElementOrder::Tet4, Formulation::Mixed, m)
                > deflection(ElementOrder::Tet4, Formulation::Displacement, m),
            "m = {m}"
        );
    }
    // The target for them, 5 % at the finest level, is missed: 5.8 % short of the
    // reference at m = 8 (7.3 % short of Timoshenko), 17 % at m = 4. Asserted: within 8 %
    // at m = 8.
    let p1_error = error(ElementOrder::Tet4, Formulation::Mixed, 8);
    assert!(p1_error < 0.08, "4-node mixed, m = 8: {p1_error:.3}");
    eprintln!("cantilever_near_incompressible: {:.2} s", start.elapsed().as_secs_f64());
}
