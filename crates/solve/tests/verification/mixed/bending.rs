//! The mixed formulations in bending at ν = 0.4999: a cantilever against Timoshenko.

use super::*;

// ---------------------------------------------------------------------------------------
// Bending at ν = 0.4999
// ---------------------------------------------------------------------------------------

/// Reference problem: the slender cantilever of cantilever.rs (L = 1, 0.1 × 0.1, tip shear
/// P) at ν = 0.4999, linear elasticity, with m elements through the depth. The converged
/// value is extrapolated (Richardson, from m = 1, 2, 4 at the observed rate) from each of
/// the two locking-free 10-node sequences, which converge from opposite sides: the linear
/// pressure with its bubble from below, `mixed` (the mean dilatation) from above. Their limits agree
/// to 0.01 %, and sit 1.8 % below Timoshenko's δ with ν = 0.4999, as a clamped 3D beam is
/// a little stiffer than beam theory (0.8 % at ν = 0.3, more as the clamp holds the
/// incompressible section's Poisson expansion).
#[test]
fn cantilever_near_incompressible() {
    let start = Instant::now();
    let (length, depth, youngs, poisson, p): (f64, f64, f64, f64, f64) = (1.0, 0.1, 1e6, 0.4999, 1e-2);
    let beam = timoshenko(length, depth, youngs, poisson, p);
    let material: Arc<dyn Material> = Arc::new(LinearElastic::new(lame(youngs, poisson)));
    let mut runs = Vec::new();
    for (order, ms) in [(ElementOrder::Tet10, vec![1, 2, 4]), (ElementOrder::Tet4, vec![1, 2, 4, 8])] {
        for formulation in Formulation::ALL {
            if !formulation.on_linear_tets() && order == ElementOrder::Tet4 {
                continue;
            }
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
    // d_∞ = d₄ + (d₄ − d₂)/(ρ − 1) with ρ = (d₂ − d₁)/(d₄ − d₂), the observed ratio.
    let extrapolated = |formulation| {
        let d = [1, 2, 4].map(|m| deflection(ElementOrder::Tet10, formulation, m));
        let rho = (d[1] - d[0]) / (d[2] - d[1]);
        d[2] + (d[2] - d[1]) / (rho - 1.0)
    };
    let (from_below, from_above) = (extrapolated(Formulation::LinearPressure), extrapolated(Formulation::Mixed));
    let reference = 0.5 * (from_below + from_above);
    eprintln!(
        "cantilever L = 1, 0.1 × 0.1, E = 1e6, ν = 0.4999, P = {p}: Timoshenko {beam:.6e}, converged {reference:.6e} \
         (extrapolated from the linear pressure {from_below:.6e} and the mean dilatation {from_above:.6e})"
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
    // The same beam at ν = 0.3, where nothing locks: how close quadratic tets come at one
    // element through the depth when incompressibility is not in the way.
    let compressible: Arc<dyn Material> = Arc::new(LinearElastic::new(lame(youngs, 0.3)));
    let at_03: Vec<(Formulation, Vec<f64>)> = [Formulation::Displacement, Formulation::LinearPressure]
        .into_iter()
        .map(|formulation| {
            let d = [1, 2, 4].map(|m| {
                tip_deflection(ElementOrder::Tet10, formulation, (length, depth), m, compressible.clone(), p).0
            });
            (formulation, d.to_vec())
        })
        .collect();
    // 4-node tets at ν = 0.3: how far linear tets are from the converged beam in shear
    // alone, the floor any volumetric treatment of them stays above.
    let p1_at_03: Vec<f64> = [1, 2, 4, 8]
        .map(|m| {
            tip_deflection(ElementOrder::Tet4, Formulation::Displacement, (length, depth), m, compressible.clone(), p).0
        })
        .to_vec();
    let converged_03 = {
        let d = [1, 2, 4].map(|m| {
            tip_deflection(ElementOrder::Tet10, Formulation::Displacement, (length, depth), m, compressible.clone(), p)
                .0
        });
        let rho = (d[1] - d[0]) / (d[2] - d[1]);
        d[2] + (d[2] - d[1]) / (rho - 1.0)
    };
    eprintln!(
        "ν = 0.3, 4-node displacement: m = 1, 2, 4, 8 ÷ converged (10-node, extrapolated): {:.4?}",
        p1_at_03.iter().map(|v| v / converged_03).collect::<Vec<_>>()
    );
    for (formulation, d) in &at_03 {
        eprintln!(
            "ν = 0.3, 10-node {:>12}: m = 1, 2, 4 ÷ m = 4: {:.4?}",
            formulation.name(),
            d.iter().map(|v| v / d[2]).collect::<Vec<_>>()
        );
    }
    let error = |order, formulation, m| (deflection(order, formulation, m) - reference).abs() / reference;
    // The two limits agree (measured 0.01 %), and the sequences bracket them.
    assert!((from_below - from_above).abs() < 1e-3 * reference, "{from_below:e} vs {from_above:e}");
    assert!(
        deflection(ElementOrder::Tet10, Formulation::LinearPressure, 4) < reference
            && deflection(ElementOrder::Tet10, Formulation::Mixed, 4) > reference,
        "the 10-node mixed sequences do not bracket the converged value"
    );
    // The converged value against beam theory: within the 3 % a clamped 3D beam may differ.
    assert!((reference - beam).abs() < 0.03 * beam, "reference {reference:e}, Timoshenko {beam:e}");
    // Issue 11's target for 10-node mixed tets is 5 % at one element through the depth.
    // The continuous pressure (one per vertex) meets it: 4.1 % short at m = 1, 1.4 % at
    // m = 2, 0.6 % at m = 4, from below (at ν = 0.3, where nothing locks, 10-node tets are
    // 1.5 % short at m = 1). Asserted: within 5 %, 2 % and 1 %, increasing.
    let continuous = |m| deflection(ElementOrder::Tet10, Formulation::ContinuousPressure, m);
    let continuous_error = |m| error(ElementOrder::Tet10, Formulation::ContinuousPressure, m);
    assert!(continuous_error(1) < 0.05, "10-node continuous pressure, m = 1: {:.4}", continuous_error(1));
    assert!(continuous_error(2) < 0.02 && continuous_error(4) < 0.01, "10-node continuous pressure, m = 2, 4");
    assert!(continuous(1) < continuous(2) && continuous(2) < continuous(4) && continuous(4) < reference);
    // The two discontinuous pressures miss it: the linear pressure with its bubble is
    // 6.5 % stiff at m = 1 (`mixed`, the mean dilatation, 16 % soft, the displacement
    // formulation 11 % stiff), 2.4 % at m = 2: four pressure constraints per element on a
    // mesh this coarse, against about one per element for the vertex pressure. Asserted:
    // m = 1 within 8 % and better than the other two, m = 2 within 3 %.
    let linear = |m| error(ElementOrder::Tet10, Formulation::LinearPressure, m);
    let mixed = |m| error(ElementOrder::Tet10, Formulation::Mixed, m);
    assert!(linear(1) < 0.08, "10-node linear pressure, m = 1: {:.3}", linear(1));
    assert!(linear(2) < 0.03, "10-node linear pressure, m = 2: {:.3}", linear(2));
    for other in [Formulation::Displacement, Formulation::Mixed] {
        assert!(linear(1) < error(ElementOrder::Tet10, other, 1), "10-node linear pressure vs {other:?} at m = 1");
    }
    // `mixed` (the mean dilatation) is the more accurate from two elements on: 1.8 % at
    // m = 2, 0.2 % at m = 4 (16 % at m = 1). Asserted: m = 2 within 3 %, m = 4 within 1 %.
    assert!(mixed(2) < 0.03 && mixed(4) < 0.01, "10-node mixed: {:.3}, {:.3}", mixed(2), mixed(4));
    // 4-node mixed tets converge monotonically (from below: linear tets are stiff in
    // shear, 3 % short at m = 8 at ν = 0.3) and beat the displacement formulation at
    // every level.
    let p1: Vec<f64> = [1, 2, 4, 8].iter().map(|&m| deflection(ElementOrder::Tet4, Formulation::Mixed, m)).collect();
    assert!(p1.windows(2).all(|w| w[1] > w[0]) && p1[3] < reference, "4-node mixed: {p1:?}");
    for m in [2, 4, 8] {
        assert!(
            deflection(ElementOrder::Tet4, Formulation::Mixed, m)
                > deflection(ElementOrder::Tet4, Formulation::Displacement, m),
            "m = {m}"
        );
    }
    // The target for them: within 5 % at the finest level. Measured 3.4 % short
    // at m = 8 (10.4 % at m = 4); 5.6 % (15.7 %) with each tet's own shear and a volume at
    // every vertex, 4.2 % (11.9 %) with the shear smoothed but the boundary vertices
    // still holding volumes.
    let p1_error = error(ElementOrder::Tet4, Formulation::Mixed, 8);
    assert!(p1_error < 0.05, "4-node mixed, m = 8: {p1_error:.3}");
    eprintln!("cantilever_near_incompressible: {:.2} s", start.elapsed().as_secs_f64());
}
