//! Neo-Hookean reduces to linear elasticity for small loads, and is frame indifferent
//! under a large rigid rotation where the linear model is not.

use super::cantilever::cantilever;
use super::*;
use std::f64::consts::PI;
use std::time::Instant;
use tetfem_material::{LinearElastic, NeoHookean};
use tetfem_solve::StaticOptions;

/// Reference problem: Neo-Hookean's tangent at F = I is linear elasticity's, so on a
/// cantilever (L = 1, 0.2 × 0.2, tip shear load) their displacements agree to O(load) as
/// the load goes to 0 and differ at large loads; and a rigid rotation (60° about z) costs
/// Neo-Hookean no energy while the linear model, not frame indifferent, sees the strain
/// sym(R) − I = diag(cos θ − 1, cos θ − 1, 0): a spurious volumetric strain tr ε = −1 (a
/// volume loss, not a gain) and an energy density μ/2 + λ/2.
#[test]
fn small_load_linear_equals_neohookean() {
    let start = Instant::now();
    let (length, depth, m) = (1.0, 0.2, 2);
    let lame = lame(1e6, 0.3);
    let linear: Arc<dyn Material> = Arc::new(LinearElastic::new(lame));
    let neo: Arc<dyn Material> = Arc::new(NeoHookean::new(lame));
    // The load per unit of linear tip displacement (linear: one solve scales).
    let (mesh, _, unit) = cantilever(length, depth, m, linear.clone(), 1.0, None);
    let per_newton = max_displacement(&unit, &mesh);
    let small = 1e-3 * length / per_newton;
    let large = 0.5 * length / per_newton;
    let tight = StaticOptions { rtol: 1e-12, ..StaticOptions::default() };
    let stepped = StaticOptions { load_steps: 10, ..StaticOptions::default() };
    let mut gaps = Vec::new();
    eprintln!("{:>12} {:>14} {:>14} {:>12}", "load (N)", "linear max|u|", "NH max|u|", "|ratio − 1|");
    for (load, options) in [(small, &tight), (small / 10.0, &tight), (large, &stepped)] {
        let (mesh, _, lin) = cantilever(length, depth, m, linear.clone(), load, None);
        let (_, _, nh) = cantilever(length, depth, m, neo.clone(), load, Some(options));
        let (u_lin, u_nh) = (max_displacement(&lin, &mesh), max_displacement(&nh, &mesh));
        let gap = (u_nh / u_lin - 1.0).abs();
        eprintln!("{load:>12.4e} {u_lin:>14.6e} {u_nh:>14.6e} {gap:>12.3e}");
        gaps.push(gap);
    }
    let drop = gaps[0] / gaps[1];
    eprintln!("|ratio − 1| drops by {drop:.2}× for a tenfold smaller load");
    // The gap is O(load), so a tenfold smaller load should shrink it about tenfold; 5× leaves
    // room for the higher-order terms while still telling O(load) from a constant offset.
    assert!(drop >= 5.0, "gap drops only {drop}× ({gaps:?})");
    // At 0.5·L of linear displacement the geometric nonlinearity is well past 5 %; a smaller
    // load (0.3·L) would put the gap too close to the bound to tell.
    assert!(gaps[2] >= 0.05, "large-load gap {}", gaps[2]);

    // Rigid rotation by 60° about z, prescribed on every vertex.
    let theta = PI / 3.0;
    let rotation = Matrix3::new(theta.cos(), -theta.sin(), 0.0, theta.sin(), theta.cos(), 0.0, 0.0, 0.0, 1.0);
    let x: Vec<f64> = mesh.vertices().iter().flat_map(|p| (rotation * p).iter().copied().collect::<Vec<_>>()).collect();
    let e_lin = Assembler::new(&mesh, linear).energy(&x);
    let e_nh = Assembler::new(&mesh, neo).energy(&x);
    let volume = mesh.total_volume();
    let expected = volume
        * (lame.mu * 2.0 * (theta.cos() - 1.0).powi(2) + 0.5 * lame.lambda * (2.0 * (theta.cos() - 1.0)).powi(2));
    eprintln!(
        "rigid rotation 60° about z: linear energy {e_lin:.6e} J (μ/2 + λ/2 per volume: {expected:.6e} J), \
         Neo-Hookean energy {e_nh:.3e} J; linear relative to formula {:.2e}",
        (e_lin - expected).abs() / expected
    );
    // The linear energy is μ ε:ε + λ/2 tr²ε exactly, up to summation order, and Neo-Hookean's
    // is only the roundoff of ln J and tr FᵀF − 3 at J = 1: 1e-12 is a roundoff-level bound
    // for both.
    assert!((e_lin - expected).abs() < 1e-12 * expected, "linear rotation energy {e_lin}");
    assert!(e_nh.abs() < 1e-12 * e_lin, "Neo-Hookean rotation energy {e_nh}");
    eprintln!("small_load_linear_equals_neohookean: {:.2} s", start.elapsed().as_secs_f64());
}
