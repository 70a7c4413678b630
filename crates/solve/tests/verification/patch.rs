//! The patch test: a linear displacement field is reproduced exactly on irregular
//! meshes, with one constant stress; and its second-order version for 10-node tets.

use super::*;
use std::path::Path;
use std::time::Instant;
use tetfem_assembly::element_stresses;
use tetfem_material::LinearElastic;
use tetfem_mesh::{box_mesh, BoxSplit};
use tetfem_solve::{solve_linear, StaticOptions};

/// A box mesh of `n³` vertices, spacing `h`, whose interior vertices are moved in a random
/// direction by up to 0.2·h (fixed seed).
pub(super) fn perturbed_box(n: usize, h: f64, seed: u64) -> TetMesh {
    let base = box_mesh([n, n, n], h, BoxSplit::Conforming).unwrap();
    let mut rng = Lcg(seed);
    let on_boundary = boundary_vertices(&base);
    let vertices: Vec<Vector3<f64>> = base
        .vertices()
        .iter()
        .zip(&on_boundary)
        .map(|(p, &b)| if b { *p } else { p + rng.in_unit_ball() * (0.2 * h) })
        .collect();
    let (mesh, report) = TetMesh::new(vertices, base.tets().to_vec()).unwrap();
    assert_eq!(report.reoriented, 0, "the perturbation inverted tets");
    mesh
}

/// Prescribes u = A·X + b on the boundary of `mesh`, solves linear statics without load
/// and returns (max relative nodal error at interior vertices, max relative stress error,
/// number of interior vertices).
fn patch_errors(mesh: &TetMesh, a: &Matrix3<f64>, b: &Vector3<f64>) -> (f64, f64, usize) {
    let lame = lame(1e6, 0.3);
    let material = LinearElastic::new(lame);
    let asm = Assembler::new(mesh, Arc::new(material));
    let exact = |p: &Vector3<f64>| a * p + b;
    let on_boundary = boundary_vertices(mesh);
    let dofs = prescribe(mesh, |v, _| on_boundary[v], exact);
    let f = vec![0.0; asm.num_dofs()];
    let sol = solve_linear(&asm, &dofs, &f, &StaticOptions::default()).unwrap();
    assert!(sol.status.is_converged());
    let scale = mesh.vertices().iter().map(|p| exact(p).norm()).fold(0.0, f64::max);
    let interior: Vec<usize> = (0..mesh.num_vertices()).filter(|&v| !on_boundary[v]).collect();
    assert!(!interior.is_empty());
    let u_err =
        interior.iter().map(|&v| (displacement(&sol, mesh, v) - exact(&mesh.vertices()[v])).norm()).fold(0.0, f64::max)
            / scale;
    // The exact stress, written here from the formula: σ = μ(A + Aᵀ) + λ tr(A) I.
    let sigma = (a + a.transpose()) * lame.mu + Matrix3::identity() * (lame.lambda * a.trace());
    let stresses = element_stresses(&asm, &sol.positions).unwrap();
    let s_err = stresses.iter().map(|s| (s.cauchy - sigma).norm()).fold(0.0, f64::max) / sigma.norm();
    // And P of the material at each element's F agrees with it too.
    let p_err = (0..asm.num_elements())
        .map(|e| (material.first_piola(&asm.deformation_gradient(&sol.positions, e)).unwrap() - sigma).norm())
        .fold(0.0, f64::max)
        / sigma.norm();
    (u_err, s_err.max(p_err), interior.len())
}

/// Reference problem: the patch test (Irons): a linear displacement field u = A·X + b is in
/// the P1 space, so prescribing it on the boundary of any mesh must give it back exactly
/// inside, with the same constant stress in every element.
#[test]
fn patch_test_constant_strain() {
    let start = Instant::now();
    let a = Matrix3::new(1.2, -0.7, 0.4, 0.3, 0.9, -1.1, -0.5, 0.8, 0.6) * 1e-3;
    let b = Vector3::new(2e-3, -1e-3, 5e-4);
    // Tolerance 1e-10 relative: the field is exact in P1, so what remains is the roundoff of
    // one direct solve. The stress, a difference quotient over an element, carries ~1/h
    // times the nodal roundoff; the bound leaves two orders of magnitude above that, while a
    // field the elements could not represent would be off by far more.
    let tol = 1e-10;

    let mesh = perturbed_box(6, 0.2, 0x5eed_1234);
    let (u_err, s_err, interior) = patch_errors(&mesh, &a, &b);
    eprintln!(
        "patch test, perturbed 6×6×6 box ({} tets, {interior} interior vertices): \
         max relative nodal error {u_err:.2e}, max relative stress error {s_err:.2e}",
        mesh.num_tets()
    );
    assert!(u_err < tol, "nodal error {u_err:e}");
    assert!(s_err < tol, "stress error {s_err:e}");

    // A checkout without the TetGen mesh fails rather than passing untested.
    let base = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../../data/meshes/tetgen/rect_hole.1"));
    for ext in ["1.node", "1.ele"] {
        let file = base.with_extension(ext);
        assert!(file.exists(), "test data missing: {}", file.display());
    }
    let read = tetfem_io::read_tetgen_base(base).unwrap();
    assert!(read.report.unreferenced.is_empty(), "unreferenced vertices would be singular");
    let (u_err, s_err, interior) = patch_errors(&read.mesh, &a, &b);
    eprintln!(
        "patch test, TetGen rect_hole.1 ({} tets, {interior} interior vertices): \
         max relative nodal error {u_err:.2e}, max relative stress error {s_err:.2e}",
        read.mesh.num_tets()
    );
    assert!(u_err < tol, "nodal error {u_err:e}");
    assert!(s_err < tol, "stress error {s_err:e}");
    eprintln!("patch_test_constant_strain: {:.2} s", start.elapsed().as_secs_f64());
}

/// Reference problem: the patch test of second order. A quadratic displacement field lies
/// in the P2 space, so with its (constant) body force b = −div σ applied as consistent
/// nodal loads and its values prescribed on the boundary, the solution must be that field
/// at every node of any straight-edged mesh, the irregular one included.
#[test]
fn patch_test_quadratic() {
    let lame = lame(1e6, 0.3);
    let mesh = perturbed_box(5, 0.25, 17);
    let (q, asm, positions) = quadratic_model(&mesh, Arc::new(LinearElastic::new(lame)));
    // u = A X + (c1 x y, c2 z², c3 x z): ∇(div u) and Δu are constant.
    let a = Matrix3::new(0.010, 0.002, -0.001, 0.003, -0.004, 0.002, 0.001, 0.000, 0.005);
    let (c1, c2, c3) = (0.02, -0.03, 0.015);
    let exact = |p: &Vector3<f64>| a * p + Vector3::new(c1 * p.x * p.y, c2 * p.z * p.z, c3 * p.x * p.z);
    // div u = tr A + c1 y + c3 x; ∇(div u) = (c3, c1, 0); Δu = (0, 2 c2, 0).
    let grad_div = Vector3::new(c3, c1, 0.0);
    let laplacian = Vector3::new(0.0, 2.0 * c2, 0.0);
    let b = -(grad_div * (lame.lambda + lame.mu) + laplacian * lame.mu);
    let mut f = vec![0.0; asm.num_dofs()];
    tetfem_assembly::body_force_load(&asm, &vec![1.0; mesh.num_tets()], b, &mut f);
    let on_boundary = boundary_nodes(&mesh, Some(&q));
    let dofs = prescribe_nodes(&positions, |n| on_boundary[n], exact);
    let sol = solve_linear(&asm, &dofs, &f, &StaticOptions::default()).unwrap();
    assert!(sol.status.is_converged());
    let scale = positions.iter().map(|p| exact(p).norm()).fold(0.0, f64::max);
    let interior: Vec<usize> = (0..positions.len()).filter(|&n| !on_boundary[n]).collect();
    let err = interior
        .iter()
        .map(|&n| (vertex(&sol.positions, n) - positions[n] - exact(&positions[n])).norm())
        .fold(0.0, f64::max)
        / scale;
    eprintln!("P2 patch test on a perturbed 5³ box: {} interior nodes, max relative error {err:.2e}", interior.len());
    // The field is exact in P2, so only roundoff remains; 1e-10 as for the P1 patch test.
    assert!(err < 1e-10, "quadratic field not reproduced: {err:e}");
}
