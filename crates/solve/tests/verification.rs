//! Verification suite: the discretization against problems with known answers, one module
//! per reference problem, with the helpers they share here.
//!
//! - `patch_test_constant_strain`: the patch test (a linear displacement field is
//!   reproduced exactly on irregular meshes, with one constant stress).
//! - `manufactured_solution_linear`, `manufactured_solution_neohookean`: the method of
//!   manufactured solutions, with observed convergence rates in L2 and the H1 seminorm.
//! - `cantilever_converges_to_beam_theory`: a slender cantilever against Timoshenko's tip
//!   deflection.
//! - `small_load_linear_equals_neohookean`: Neo-Hookean reduces to linear elasticity for
//!   small loads, and is frame indifferent under a large rigid rotation where the linear
//!   model is not.
//! - `legacy_split_error`: the 20×8×8 reference beam of `data/scenes/beam.toml` with the
//!   non-conforming `Legacy5` split and the conforming one, against a refined reference.
//! - `patch_test_quadratic`, `manufactured_solution_*_quadratic_elements`,
//!   `cantilever_quadratic_elements`: the same for 10-node tets (a quadratic field exact,
//!   rates 3 and 2, no locking in bending).
//! - `divergence_free_manufactured_solution_*_elements`, `neohookean_block_compressed_30_percent`,
//!   `rubber_cylinder_twisted_90_degrees`, `cantilever_near_incompressible`: the mixed
//!   formulations against the displacement one at ν up to 0.4999 (locking, rates, volume
//!   ratios, Rivlin's torsion, bending), with their cost.
//! - `thick_cylinder_recovered_stress`, `thick_sphere_recovered_stress`,
//!   `kirsch_plate_stress_concentration`, `pure_bending_recovered_stress`: recovered
//!   nodal stresses and the error estimate against Lamé's cylinder and sphere, Kirsch's
//!   hole and pure bending (the stress at the critical point, rates, effectivity).
//! - `cantilever_vibrates_at_its_beam_frequency`, `rayleigh_damping_decays_at_its_damping_ratio`,
//!   `a_neohookean_bar_released_from_a_large_stretch`: motion against Euler–Bernoulli's
//!   first frequency, Rayleigh's damping ratio, and the energy of a nonlinear release.
//!
//! Every tolerance says why it leaves the room it does. The observed errors and rates are
//! printed by `cargo test -p tetfem-solve --test tests verification -- --nocapture`; the
//! README's verification paragraph lists them.

mod buckling;
mod cantilever;
mod legacy_split;
mod linear_vs_neohookean;
mod manufactured;
mod mixed;
mod patch;
mod recovery;
mod snap_through;
mod vibration;

use nalgebra::{Matrix3, Vector3};
use std::sync::Arc;
use tetfem_assembly::{Assembler, DofMap, ElementOrder};
use tetfem_material::{Lame, Material};
use tetfem_mesh::{QuadraticNodes, TetMesh};
use tetfem_solve::StaticSolution;

// ---------------------------------------------------------------------------------------
// Shared helpers
// ---------------------------------------------------------------------------------------

fn lame(youngs: f64, poisson: f64) -> Lame {
    Lame::from_youngs_poisson(youngs, poisson).unwrap()
}

/// Position (or displacement) of vertex `v` in a flat `3·v + c` vector.
fn vertex(x: &[f64], v: usize) -> Vector3<f64> {
    Vector3::new(x[3 * v], x[3 * v + 1], x[3 * v + 2])
}

/// Displacement of vertex `v` in `solution`.
fn displacement(solution: &StaticSolution, mesh: &TetMesh, v: usize) -> Vector3<f64> {
    vertex(&solution.positions, v) - mesh.vertices()[v]
}

/// Largest |u| over the vertices.
fn max_displacement(solution: &StaticSolution, mesh: &TetMesh) -> f64 {
    (0..mesh.num_vertices()).map(|v| displacement(solution, mesh, v).norm()).fold(0.0, f64::max)
}

/// Whether each vertex lies on the boundary surface.
fn boundary_vertices(mesh: &TetMesh) -> Vec<bool> {
    let mut on = vec![false; mesh.num_vertices()];
    for face in mesh.boundary_faces() {
        for v in face {
            on[v] = true;
        }
    }
    on
}

/// Every DOF of the vertices selected by `select` fixed at displacement `u(X)`.
fn prescribe(
    mesh: &TetMesh,
    select: impl Fn(usize, &Vector3<f64>) -> bool,
    u: impl Fn(&Vector3<f64>) -> Vector3<f64>,
) -> DofMap {
    let mut fixed = Vec::new();
    for (v, p) in mesh.vertices().iter().enumerate() {
        if select(v, p) {
            let value = u(p);
            fixed.extend((0..3).map(|c| (3 * v + c, value[c])));
        }
    }
    DofMap::new(3 * mesh.num_vertices(), fixed).unwrap()
}

/// A fixed-seed linear congruential generator (Knuth's MMIX constants), so the
/// "random" meshes are the same on every run and machine.
struct Lcg(u64);

impl Lcg {
    /// Uniform in [0, 1).
    fn uniform(&mut self) -> f64 {
        self.0 = self.0.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in the unit ball (by rejection from the cube [−1, 1]³).
    fn in_unit_ball(&mut self) -> Vector3<f64> {
        loop {
            let p = Vector3::new(self.uniform(), self.uniform(), self.uniform()) * 2.0 - Vector3::repeat(1.0);
            if p.norm_squared() <= 1.0 {
                return p;
            }
        }
    }
}

/// Keast's 11-point tetrahedron rule, exact for polynomials of degree 4 (P. Keast, "Moderate
/// degree tetrahedral quadrature formulas", CMAME 55, 1986): barycentric coordinates and
/// weights that sum to 1 (multiply by the tet's volume). One weight is negative.
fn keast11() -> Vec<([f64; 4], f64)> {
    let mut rule = vec![([0.25; 4], -148.0 / 1875.0)];
    let (a, b) = (1.0 / 14.0, 11.0 / 14.0);
    for i in 0..4 {
        let mut l = [a; 4];
        l[i] = b;
        rule.push((l, 343.0 / 7500.0));
    }
    let r = (5.0f64 / 14.0).sqrt();
    let (c, d) = ((1.0 + r) / 4.0, (1.0 - r) / 4.0);
    for i in 0..4 {
        for j in i + 1..4 {
            let mut l = [d; 4];
            l[i] = c;
            l[j] = c;
            rule.push((l, 56.0 / 375.0));
        }
    }
    rule
}

fn factorial(n: u32) -> f64 {
    (1..=n).map(f64::from).product()
}

/// Largest error of `rule` over the barycentric monomials λ1^a λ2^b λ3^c λ4^d of total
/// degree ≤ 4, against the exact mean a! b! c! d! 3! / (a + b + c + d + 3)!.
fn quadrature_error_degree4(rule: &[([f64; 4], f64)]) -> f64 {
    let mut worst: f64 = 0.0;
    for a in 0..=4u32 {
        for b in 0..=4 - a {
            for c in 0..=4 - a - b {
                for d in 0..=4 - a - b - c {
                    let p = [a, b, c, d];
                    let exact = p.iter().map(|&k| factorial(k)).product::<f64>() * 6.0 / factorial(a + b + c + d + 3);
                    let quad: f64 =
                        rule.iter().map(|(l, w)| w * (0..4).map(|i| l[i].powi(p[i] as i32)).product::<f64>()).sum();
                    worst = worst.max((quad - exact).abs());
                }
            }
        }
    }
    worst
}

/// Observed convergence rate between two levels.
fn rate(e_coarse: f64, e_fine: f64, h_coarse: f64, h_fine: f64) -> f64 {
    (e_coarse / e_fine).ln() / (h_coarse / h_fine).ln()
}

// ---------------------------------------------------------------------------------------
// Quadratic (10-node) tets
// ---------------------------------------------------------------------------------------

/// Barycentric gradients ∇λ_i of the tet with corners `xs`: rows of Dm⁻¹ for i = 1..3,
/// minus their sum for i = 0 (written here, not taken from the crate).
/// ∇N_int of the bubble N_int = 256 λ₀λ₁λ₂λ₃ of 10-node linear-pressure tets at
/// barycentric `l`, from the barycentric gradients `g`: 256 Σ_i (Π_{j≠i} λ_j) ∇λ_i.
fn bubble_gradient(l: &[f64; 4], g: &[Vector3<f64>; 4]) -> Vector3<f64> {
    (0..4).map(|i| g[i] * (256.0 * (0..4).filter(|&j| j != i).map(|j| l[j]).product::<f64>())).sum()
}

fn barycentric_grads(xs: &[Vector3<f64>; 4]) -> [Vector3<f64>; 4] {
    let dm = Matrix3::from_columns(&[xs[1] - xs[0], xs[2] - xs[0], xs[3] - xs[0]]);
    let inv = dm.try_inverse().unwrap();
    let g = [1, 2, 3].map(|r| inv.row(r - 1).transpose());
    [-(g[0] + g[1] + g[2]), g[0], g[1], g[2]]
}

/// The ten P2 shape functions and their gradients at barycentric point `l`: corners
/// λ_i(2λ_i − 1), edge nodes 4λ_iλ_j in the order of `TET_EDGES`.
fn p2_shape(l: &[f64; 4], g: &[Vector3<f64>; 4]) -> ([f64; 10], [Vector3<f64>; 10]) {
    let mut n = [0.0; 10];
    let mut dn = [Vector3::zeros(); 10];
    for i in 0..4 {
        n[i] = l[i] * (2.0 * l[i] - 1.0);
        dn[i] = g[i] * (4.0 * l[i] - 1.0);
    }
    for (k, [i, j]) in tetfem_mesh::TET_EDGES.iter().enumerate() {
        n[4 + k] = 4.0 * l[*i] * l[*j];
        dn[4 + k] = (g[*j] * l[*i] + g[*i] * l[*j]) * 4.0;
    }
    (n, dn)
}

/// Shape functions and their gradients at barycentric `l` of a tet with barycentric
/// gradients `g`: λ and ∇λ for 4-node tets, [`p2_shape`] for 10-node ones.
fn shape_functions(order: ElementOrder, l: &[f64; 4], g: &[Vector3<f64>; 4]) -> (Vec<f64>, Vec<Vector3<f64>>) {
    match order {
        ElementOrder::Tet4 => (l.to_vec(), g.to_vec()),
        ElementOrder::Tet10 => {
            let (n, dn) = p2_shape(l, g);
            (n.to_vec(), dn.to_vec())
        }
    }
}

/// A P2 model of `mesh`: the edge nodes, the assembler, and every node's rest position.
fn quadratic_model(mesh: &TetMesh, material: Arc<dyn Material>) -> (QuadraticNodes, Assembler, Vec<Vector3<f64>>) {
    let q = QuadraticNodes::new(mesh);
    let asm = Assembler::quadratic(mesh, &q, vec![material], vec![0; mesh.num_tets()]).unwrap();
    let positions = q.positions(mesh);
    (q, asm, positions)
}

/// Whether each node lies on the boundary: the vertices of the boundary faces, and for
/// 10-node tets (`quadratic`) all six nodes of each.
fn boundary_nodes(mesh: &TetMesh, quadratic: Option<&QuadraticNodes>) -> Vec<bool> {
    let Some(q) = quadratic else { return boundary_vertices(mesh) };
    let mut on = vec![false; q.num_nodes()];
    for face in mesh.boundary_faces() {
        for n in q.face_nodes(face).unwrap() {
            on[n] = true;
        }
    }
    on
}

/// Every DOF of the nodes with `select` fixed at displacement `u(X)`.
fn prescribe_nodes(
    positions: &[Vector3<f64>],
    select: impl Fn(usize) -> bool,
    u: impl Fn(&Vector3<f64>) -> Vector3<f64>,
) -> DofMap {
    let fixed = (0..positions.len()).filter(|&n| select(n)).flat_map(|n| {
        let value = u(&positions[n]);
        (0..3).map(move |c| (3 * n + c, value[c]))
    });
    DofMap::new(3 * positions.len(), fixed).unwrap()
}
