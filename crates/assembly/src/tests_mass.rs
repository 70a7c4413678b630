//! Mass matrices: total mass, exact integration of the fields each order represents, and
//! lumped masses that are positive and sum to the body's mass.

use super::*;
use crate::tests::irregular_mesh;
use std::sync::Arc;
use tetfem_material::{Lame, LinearElastic, Material};
use tetfem_mesh::{box_mesh, BoxSplit, QuadraticNodes, TetMesh};

fn assemblers(mesh: &TetMesh) -> Vec<(&'static str, Assembler)> {
    let m: Arc<dyn Material> = Arc::new(LinearElastic::new(Lame { mu: 1.0, lambda: 1.0 }));
    let nodes = QuadraticNodes::new(mesh);
    vec![
        ("4-node", Assembler::new(mesh, m.clone())),
        ("10-node", Assembler::quadratic(mesh, &nodes, vec![m], vec![0; mesh.num_tets()]).unwrap()),
    ]
}

/// Two densities, so a per-element mix-up shows.
fn densities(asm: &Assembler) -> Vec<f64> {
    (0..asm.num_elements()).map(|e| if e % 3 == 0 { 1100.0 } else { 950.0 }).collect()
}

/// Σ M = 3 Σ ρ_e V_e (every entry), M·1 on one component = the body's mass, for both
/// orders; the lumped masses sum to the mass and are positive.
#[test]
fn masses_sum_to_the_body_mass() {
    let mesh = irregular_mesh();
    for (name, asm) in assemblers(&mesh) {
        let rho = densities(&asm);
        let mass: f64 = (0..asm.num_elements()).map(|e| rho[e] * asm.rest_volume(e)).sum();
        let m = asm.mass_matrix(&rho);
        let total: f64 = m.as_csmat().data().iter().sum();
        assert!((total - 3.0 * mass).abs() < 1e-12 * mass, "{name}: Σ M = {total}, 3ρV = {}", 3.0 * mass);
        for c in 0..3 {
            let ones: Vec<f64> = (0..asm.num_dofs()).map(|d| if d % 3 == c { 1.0 } else { 0.0 }).collect();
            let product = m.as_csmat() * &sprs::CsVec::new(asm.num_dofs(), (0..asm.num_dofs()).collect(), ones);
            let sum: f64 = product.data().iter().sum();
            assert!((sum - mass).abs() < 1e-12 * mass, "{name}, component {c}: 1ᵀ M 1 = {sum}");
        }
        let lumped = asm.lumped_masses(&rho);
        assert_eq!(lumped.len(), asm.num_nodes());
        assert!(lumped.iter().all(|&l| l > 0.0), "{name}: a lumped mass is not positive");
        let sum: f64 = lumped.iter().sum();
        assert!((sum - mass).abs() < 1e-12 * mass, "{name}: Σ lumped = {sum}, ρV = {mass}");
    }
}

/// A scalar field of the rest position.
type Field = fn(f64, f64, f64) -> f64;

/// Gauss–Legendre, 3 points on [0, 1]: exact to degree 5.
const GAUSS3: [(f64, f64); 3] =
    [(0.112_701_665_379_258_3, 5.0 / 18.0), (0.5, 8.0 / 18.0), (0.887_298_334_620_741_7, 5.0 / 18.0)];

/// uᵀ M u = ρ ∫ q² dV for a field q the elements represent exactly (linear for 4-node,
/// quadratic for 10-node tets), against a tensor Gauss rule on the box: the consistent mass
/// is the exact L2 inner product, nothing lumped or under-integrated.
#[test]
fn consistent_mass_is_the_exact_l2_product_of_each_orders_fields() {
    let (dims, h) = ([4, 3, 3], 0.5);
    let mesh = box_mesh(dims, h, BoxSplit::Conforming).unwrap();
    let size = [3.0 * h, 2.0 * h, 2.0 * h];
    let rho = 800.0;
    let fields: [(&str, Field); 2] =
        [("4-node", |x, y, z| 1.0 + 2.0 * x - y + 0.5 * z), ("10-node", |x, y, z| 1.0 + x - 2.0 * y * y + 3.0 * x * z)];
    for ((name, asm), (field_name, q)) in assemblers(&mesh).into_iter().zip(fields) {
        assert_eq!(name, field_name);
        let m = asm.mass_matrix(&vec![rho; asm.num_elements()]);
        let x = asm.rest_positions();
        // The field on component 1 only.
        let u: Vec<f64> =
            (0..asm.num_dofs()).map(|d| if d % 3 == 1 { q(x[d - 1], x[d], x[d + 1]) } else { 0.0 }).collect();
        let uv = sprs::CsVec::new(u.len(), (0..u.len()).collect(), u.clone());
        let mu = m.as_csmat() * &uv;
        let discrete: f64 = mu.iter().map(|(i, v)| v * u[i]).sum();
        let mut exact = 0.0;
        for (gx, wx) in GAUSS3 {
            for (gy, wy) in GAUSS3 {
                for (gz, wz) in GAUSS3 {
                    let v = q(gx * size[0], gy * size[1], gz * size[2]);
                    exact += wx * wy * wz * v * v;
                }
            }
        }
        exact *= rho * size[0] * size[1] * size[2];
        assert!((discrete - exact).abs() < 1e-12 * exact, "{name}: uᵀMu = {discrete}, ρ∫q² = {exact}");
    }
}

/// Why 10-node tets are lumped by HRZ: the consistent mass's row sums at the corners are
/// −ρV/20; HRZ gives ρV/36 per corner and 4ρV/27 per edge node.
#[test]
fn quadratic_lumping_is_hrz_not_row_sums() {
    let mesh = box_mesh([2, 2, 2], 1.0, BoxSplit::Conforming).unwrap();
    let single = TetMesh::new(mesh.vertices().to_vec(), vec![mesh.tets()[0]]).unwrap().0;
    let (_, asm) = assemblers(&single).swap_remove(1);
    let (rho, volume) = (2.0, asm.rest_volume(0));
    let m = asm.mass_matrix(&[rho]);
    let row_sum = |dof: usize| m.as_csmat().outer_view(dof).unwrap().iter().map(|(_, v)| v).sum::<f64>();
    let corner = asm.element_nodes(0)[0];
    let edge = asm.element_nodes(0)[4];
    assert!((row_sum(3 * corner) + rho * volume / 20.0).abs() < 1e-14, "corner row sum {}", row_sum(3 * corner));
    assert!((row_sum(3 * edge) - rho * volume / 5.0).abs() < 1e-14, "edge row sum {}", row_sum(3 * edge));
    let lumped = asm.lumped_masses(&[rho]);
    assert!((lumped[corner] - rho * volume / 36.0).abs() < 1e-14, "corner {}", lumped[corner]);
    assert!((lumped[edge] - 4.0 * rho * volume / 27.0).abs() < 1e-14, "edge {}", lumped[edge]);
}
