//! Stress recovery: exact where the element's own polynomial holds the solution's stress,
//! an indicator that vanishes there, fallbacks on a part one element thick, determinism.

use super::*;
use crate::tests::irregular_mesh;
use nalgebra::{Matrix3, Vector3};
use std::sync::Arc;
use tetfem_material::{Lame, LinearElastic, Material};
use tetfem_mesh::{box_mesh, BoxSplit, QuadraticNodes, TetMesh};

fn linear_material() -> (Lame, Arc<dyn Material>) {
    let lame = Lame::from_youngs_poisson(1e6, 0.3).unwrap();
    (lame, Arc::new(LinearElastic::new(lame)))
}

fn both_orders(mesh: &TetMesh) -> Vec<(&'static str, Assembler)> {
    let (_, m) = linear_material();
    let nodes = QuadraticNodes::new(mesh);
    vec![
        ("4-node", Assembler::new(mesh, m.clone())),
        ("10-node", Assembler::quadratic(mesh, &nodes, vec![m], vec![0; mesh.num_tets()]).unwrap()),
    ]
}

/// Positions x = X + u(X) for every node.
fn displaced(asm: &Assembler, u: impl Fn(Vector3<f64>) -> Vector3<f64>) -> Vec<f64> {
    asm.rest_positions()
        .chunks(3)
        .flat_map(|p| {
            let x = Vector3::new(p[0], p[1], p[2]);
            let y = x + u(x);
            [y.x, y.y, y.z]
        })
        .collect()
}

fn small_strain_stress(grad: &Matrix3<f64>, lame: Lame) -> Matrix3<f64> {
    let eps = (grad + grad.transpose()) * 0.5;
    eps * (2.0 * lame.mu) + Matrix3::identity() * (lame.lambda * eps.trace())
}

/// A linear displacement has a constant stress: every node recovers it, and the
/// indicator is zero to roundoff.
#[test]
fn constant_stress_is_recovered_exactly() {
    let mesh = irregular_mesh();
    let (lame, _) = linear_material();
    let grad = Matrix3::new(1e-3, 2e-4, -3e-4, 5e-4, -2e-3, 1e-4, 0.0, 7e-4, 4e-4);
    let exact = small_strain_stress(&grad, lame);
    for (name, asm) in both_orders(&mesh) {
        let x = displaced(&asm, |p| grad * p);
        let r = recover_stresses(&asm, &mesh, &x).unwrap();
        assert_eq!(r.nodal.len(), asm.num_nodes());
        for (n, s) in r.nodal.iter().enumerate() {
            assert!((s - exact).norm() < 1e-9 * exact.norm(), "{name}, node {n}: {s} vs {exact}");
        }
        assert!(r.estimate < 1e-9 * r.stress_norm, "{name}: η = {:e}, ‖σ‖ = {:e}", r.estimate, r.stress_norm);
        assert!(r.stress_norm > 0.0);
    }
}

/// 10-node tets under a quadratic displacement have the exact (linear) stress, which the
/// quadratic fits hold: every node, boundary and edge nodes included, recovers it.
#[test]
fn linear_stress_is_recovered_exactly_by_10_node_tets() {
    let mesh = box_mesh([5, 4, 4], 0.1, BoxSplit::Conforming).unwrap();
    let (lame, _) = linear_material();
    let u = |p: Vector3<f64>| Vector3::new(1e-2 * p.x * p.y, -2e-2 * p.z * p.z + 1e-3 * p.x, 3e-2 * p.x * p.z);
    let grad_u = |p: Vector3<f64>| {
        Matrix3::new(1e-2 * p.y, 1e-2 * p.x, 0.0, 1e-3, 0.0, -4e-2 * p.z, 3e-2 * p.z, 0.0, 3e-2 * p.x)
    };
    let (_, asm) = both_orders(&mesh).pop().unwrap();
    let x = displaced(&asm, u);
    let r = recover_stresses(&asm, &mesh, &x).unwrap();
    assert_eq!(r.fallback_nodes, 0);
    let rest = asm.rest_positions();
    let scale = small_strain_stress(&grad_u(Vector3::new(0.4, 0.3, 0.3)), lame).norm();
    for (n, s) in r.nodal.iter().enumerate() {
        let p = Vector3::new(rest[3 * n], rest[3 * n + 1], rest[3 * n + 2]);
        let exact = small_strain_stress(&grad_u(p), lame);
        assert!((s - exact).norm() < 1e-9 * scale, "node {n} at {p:?}: {s} vs {exact}");
    }
    assert!(r.estimate < 1e-9 * r.stress_norm, "η = {:e}", r.estimate);
    // The nodal average of the raw field is exact too (the raw field is).
    for (n, s) in nodal_average_stresses(&asm, &x).unwrap().iter().enumerate() {
        let p = Vector3::new(rest[3 * n], rest[3 * n + 1], rest[3 * n + 2]);
        assert!((s - small_strain_stress(&grad_u(p), lame)).norm() < 1e-9 * scale, "average at node {n}");
    }
}

/// A single tet: its points do not determine the element's polynomial (one centroid for
/// a linear fit, four Gauss points for a quadratic one), so every node falls back (to the
/// element's stress, to a linear fit), and a constant stress still comes out exact.
#[test]
fn a_single_tet_falls_back_and_stays_exact() {
    let v = vec![Vector3::zeros(), Vector3::x() * 0.1, Vector3::y() * 0.1, Vector3::z() * 0.1];
    let mesh = TetMesh::new(v, vec![[0, 1, 2, 3]]).unwrap().0;
    let (lame, _) = linear_material();
    let grad = Matrix3::new(1e-3, 0.0, 0.0, 0.0, -3e-4, 0.0, 0.0, 0.0, -3e-4);
    let exact = small_strain_stress(&grad, lame);
    for (name, asm) in both_orders(&mesh) {
        let x = displaced(&asm, |p| grad * p);
        let r = recover_stresses(&asm, &mesh, &x).unwrap();
        assert_eq!(r.fallback_nodes, asm.num_nodes(), "{name}");
        assert!(r.nodal.iter().all(|s| (s - exact).norm() < 1e-9 * exact.norm()), "{name}");
    }
}

/// A smooth non-polynomial field: the recovered stress at the nodes beats the mean of
/// the raw stresses of the elements around them (the nodal average).
#[test]
fn recovery_beats_nodal_averaging_on_a_smooth_field() {
    let mesh = box_mesh([7, 7, 7], 1.0 / 6.0, BoxSplit::Conforming).unwrap();
    let (lame, _) = linear_material();
    let k = 2.0;
    let u = |p: Vector3<f64>| Vector3::new((k * p.y).sin(), (k * p.z).cos() * p.x, (k * p.x).sin() * p.y) * 1e-3;
    let grad_u = |p: Vector3<f64>| {
        Matrix3::new(
            0.0,
            k * (k * p.y).cos(),
            0.0,
            (k * p.z).cos(),
            0.0,
            -k * (k * p.z).sin() * p.x,
            k * (k * p.x).cos() * p.y,
            (k * p.x).sin(),
            0.0,
        ) * 1e-3
    };
    for (name, asm) in both_orders(&mesh) {
        let x = displaced(&asm, u);
        let r = recover_stresses(&asm, &mesh, &x).unwrap();
        let averaged = nodal_average_stresses(&asm, &x).unwrap();
        let rest = asm.rest_positions();
        let (mut recovered_error, mut averaged_error) = (0.0f64, 0.0f64);
        let (mut recovered_inside, mut averaged_inside) = (0.0f64, 0.0f64);
        for n in 0..asm.num_nodes() {
            let p = Vector3::new(rest[3 * n], rest[3 * n + 1], rest[3 * n + 2]);
            let exact = small_strain_stress(&grad_u(p), lame);
            recovered_error = recovered_error.max((r.nodal[n] - exact).norm());
            averaged_error = averaged_error.max((averaged[n] - exact).norm());
            let inside = (0..3).all(|c| p[c] > 1e-9 && p[c] < 1.0 - 1e-9);
            if inside {
                recovered_inside = recovered_inside.max((r.nodal[n] - exact).norm());
                averaged_inside = averaged_inside.max((averaged[n] - exact).norm());
            }
        }
        // Measured, largest nodal error (Pa, stress scale 1.5e3): 4-node 132 recovered
        // against 314 averaged everywhere, 30.3 and 30.3 inside (a symmetric patch's
        // linear fit at its centre is the mean); 10-node 14.4 against 18.0, 6.0 against
        // 15.1 inside.
        eprintln!(
            "{name}: largest nodal error recovered {recovered_error:.3e} (inside {recovered_inside:.3e}), averaged \
             {averaged_error:.3e} (inside {averaged_inside:.3e})"
        );
        assert!(recovered_inside <= averaged_inside * (1.0 + 1e-9), "{name}: inside");
        assert!(recovered_error < averaged_error, "{name}: recovered {recovered_error:e}, averaged {averaged_error:e}");
        assert!(r.estimate > 0.0 && r.relative_estimate() < 0.5, "{name}: {}", r.relative_estimate());
    }
}

#[test]
fn recovery_is_bitwise_identical_for_any_thread_count() {
    let mesh = irregular_mesh();
    for (name, asm) in both_orders(&mesh) {
        let x = crate::tests::deformed(&asm, 0.05);
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            pool.install(|| recover_stresses(&asm, &mesh, &x).unwrap())
        };
        let (one, three) = (run(1), run(3));
        let bits = |r: &RecoveredStress| -> Vec<u64> {
            r.nodal
                .iter()
                .flat_map(|s| s.iter().map(|v| v.to_bits()).collect::<Vec<_>>())
                .chain(r.indicator.iter().map(|v| v.to_bits()))
                .chain([r.estimate.to_bits(), r.stress_norm.to_bits()])
                .collect()
        };
        assert_eq!(bits(&one), bits(&three), "{name}");
    }
}
