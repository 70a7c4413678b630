//! Verification suite: the discretization against problems with known answers.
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
//! - `legacy_split_error`: the course beam with the non-conforming course split and the
//!   conforming one, against a refined reference.
//! - `patch_test_quadratic`, `manufactured_solution_*_quadratic_elements`,
//!   `cantilever_quadratic_elements`: the same for 10-node tets (a quadratic field exact,
//!   rates 3 and 2, no locking in bending).
//!
//! Every tolerance states the value measured when it was set (`cargo test -p tetfem-solve
//! --test verification -- --nocapture` prints them).

use nalgebra::{Matrix3, Vector3};
use std::f64::consts::PI;
use std::path::Path;
use std::sync::Arc;
use std::time::Instant;
use tetfem_assembly::{element_stresses, surface_area, surface_traction_load, Assembler, DofMap, ElementOrder};
use tetfem_material::{Lame, LinearElastic, Material, NeoHookean};
use tetfem_mesh::{box_mesh, BoxSplit, QuadraticNodes, TetMesh};
use tetfem_solve::{solve_linear, solve_newton, StaticOptions, StaticSolution};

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
// 1. Patch test
// ---------------------------------------------------------------------------------------

/// A box mesh of `n³` vertices, spacing `h`, whose interior vertices are moved in a random
/// direction by up to 0.2·h (fixed seed).
fn perturbed_box(n: usize, h: f64, seed: u64) -> TetMesh {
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
    // Tolerance 1e-10 relative, as the brief asks; measured (roundoff of one direct solve):
    // perturbed box u 2.4e-14, stress 5.3e-13; TetGen rect_hole u 2.0e-14, stress 8.1e-13.
    // The stress, a difference quotient over an element, carries ~1/h times the nodal
    // roundoff; the bound leaves two orders of magnitude.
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

// ---------------------------------------------------------------------------------------
// 2, 3. Manufactured solutions
// ---------------------------------------------------------------------------------------

/// amp · Π_i sin(k_i X_i + φ_i).
#[derive(Debug, Clone, Copy)]
struct SineTerm {
    amp: f64,
    k: [f64; 3],
    phase: [f64; 3],
}

impl SineTerm {
    /// The mixed derivative ∂^{o_0+o_1+o_2} / ∂X^{o_0} ∂Y^{o_1} ∂Z^{o_2} (orders ≤ 2), by hand:
    /// d/dξ sin(kξ+φ) = k cos(kξ+φ), d²/dξ² sin(kξ+φ) = −k² sin(kξ+φ).
    fn derivative(&self, x: &Vector3<f64>, orders: [usize; 3]) -> f64 {
        let mut value = self.amp;
        for i in 0..3 {
            let arg = self.k[i] * x[i] + self.phase[i];
            value *= match orders[i] {
                0 => arg.sin(),
                1 => self.k[i] * arg.cos(),
                2 => -self.k[i] * self.k[i] * arg.sin(),
                _ => unreachable!("orders up to 2"),
            };
        }
        value
    }
}

/// A displacement field whose components are sums of [`SineTerm`]s.
struct SineField {
    components: [Vec<SineTerm>; 3],
}

/// `orders` with one more derivative along each axis in `axes`.
fn orders_of(axes: &[usize]) -> [usize; 3] {
    let mut o = [0; 3];
    for &a in axes {
        o[a] += 1;
    }
    o
}

impl SineField {
    fn component(&self, c: usize, x: &Vector3<f64>, axes: &[usize]) -> f64 {
        self.components[c].iter().map(|t| t.derivative(x, orders_of(axes))).sum()
    }

    fn value(&self, x: &Vector3<f64>) -> Vector3<f64> {
        Vector3::from_fn(|c, _| self.component(c, x, &[]))
    }

    /// ∇u, entry (c, j) = ∂u_c/∂X_j.
    fn grad(&self, x: &Vector3<f64>) -> Matrix3<f64> {
        Matrix3::from_fn(|c, j| self.component(c, x, &[j]))
    }

    /// Hessian of component c, entry (j, l) = ∂²u_c/∂X_j∂X_l.
    fn hessian(&self, c: usize, x: &Vector3<f64>) -> Matrix3<f64> {
        Matrix3::from_fn(|j, l| self.component(c, x, &[j, l]))
    }
}

fn sine(amp: f64, k: [f64; 3], phase: [f64; 3]) -> SineTerm {
    SineTerm { amp, k, phase }
}

/// cos θ = sin(θ + π/2): the phase that turns a factor into a cosine (or, with k = 0, into 1).
const COS: f64 = PI / 2.0;

/// Linear elasticity's body force for the field, from its second derivatives:
/// div σ = μ Δu + (λ + μ) ∇(div u), so b = −[(λ + μ) ∇(div u) + μ Δu].
fn linear_body_force(field: &SineField, lame: Lame, x: &Vector3<f64>) -> Vector3<f64> {
    let hess = [0, 1, 2].map(|c| field.hessian(c, x));
    let grad_div = Vector3::from_fn(|i, _| (0..3).map(|c| hess[c][(i, c)]).sum::<f64>());
    let laplacian = Vector3::from_fn(|i, _| hess[i].trace());
    -(grad_div * (lame.lambda + lame.mu) + laplacian * lame.mu)
}

/// Small-strain stress σ = μ(∇u + ∇uᵀ) + λ tr(∇u) I, written here (not taken from the crate).
fn linear_stress(grad: &Matrix3<f64>, lame: Lame) -> Matrix3<f64> {
    (grad + grad.transpose()) * lame.mu + Matrix3::identity() * (lame.lambda * grad.trace())
}

/// Neo-Hookean first Piola stress P = μ(F − F⁻ᵀ) + λ ln J F⁻ᵀ, written here from the
/// formula (not taken from the crate).
fn neohookean_piola(f: &Matrix3<f64>, lame: Lame) -> Matrix3<f64> {
    let j = f.determinant();
    assert!(j > 0.0, "the manufactured field inverts at J = {j}");
    let f_inv_t = f.try_inverse().unwrap().transpose();
    (f - f_inv_t) * lame.mu + f_inv_t * (lame.lambda * j.ln())
}

/// −Div S(∇u(X)) by central differences in X with step `delta`, for a stress `stress(∇u)`.
fn fd_body_force(
    field: &SineField,
    x: &Vector3<f64>,
    delta: f64,
    stress: impl Fn(&Matrix3<f64>) -> Matrix3<f64>,
) -> Vector3<f64> {
    let mut div = Vector3::zeros();
    for j in 0..3 {
        let (mut xp, mut xm) = (*x, *x);
        xp[j] += delta;
        xm[j] -= delta;
        let (sp, sm) = (stress(&field.grad(&xp)), stress(&field.grad(&xm)));
        for i in 0..3 {
            div[i] += (sp[(i, j)] - sm[(i, j)]) / (2.0 * delta);
        }
    }
    -div
}

/// One refinement level of a manufactured-solution study.
#[derive(Debug, Clone)]
struct Level {
    n: usize,
    h: f64,
    free_dofs: usize,
    l2: f64,
    h1: f64,
    newton: usize,
    /// Largest singular value of F* = I + ∇u* and smallest det F* over the quadrature points.
    max_stretch: f64,
    min_j: f64,
}

/// Solves the manufactured problem on the unit cube with `n` vertices per side for each `n`
/// in `sides`, with elements of `order`: body force `body(X)` as consistent nodal loads
/// ∫ b N_a dV (Keast's degree-4 rule), u* prescribed on every boundary node; L2 and
/// H1-seminorm errors of the finite-element interpolant by the same rule.
fn manufactured_study(
    sides: &[usize],
    order: ElementOrder,
    material: Arc<dyn Material>,
    field: &SineField,
    body: impl Fn(&Vector3<f64>) -> Vector3<f64>,
    newton: Option<&StaticOptions>,
) -> Vec<Level> {
    let rule = keast11();
    let mut levels = Vec::new();
    for &n in sides {
        let h = 1.0 / (n - 1) as f64;
        let mesh = box_mesh([n, n, n], h, BoxSplit::Conforming).unwrap();
        let quadratic = (order == ElementOrder::Quadratic).then(|| QuadraticNodes::new(&mesh));
        let asm = match &quadratic {
            None => Assembler::new(&mesh, material.clone()),
            Some(q) => Assembler::quadratic(&mesh, q, vec![material.clone()], vec![0; mesh.num_tets()]).unwrap(),
        };
        let rest = asm.rest_positions();
        let geometry: Vec<_> = mesh
            .tets()
            .iter()
            .map(|tet| {
                let xs = tet.map(|v| mesh.vertices()[v]);
                (xs, barycentric_grads(&xs))
            })
            .collect();
        let mut f = vec![0.0; asm.num_dofs()];
        let (mut max_stretch, mut min_j) = (0.0f64, f64::INFINITY);
        for (e, (xs, g)) in geometry.iter().enumerate() {
            let volume = mesh.tet_volume(e);
            let nodes = asm.element_nodes(e);
            for (l, w) in &rule {
                let x = xs[0] * l[0] + xs[1] * l[1] + xs[2] * l[2] + xs[3] * l[3];
                let b = body(&x);
                let (shape, _) = shape_functions(order, l, g);
                for (a, &node) in nodes.iter().enumerate() {
                    for c in 0..3 {
                        f[3 * node + c] += w * volume * shape[a] * b[c];
                    }
                }
                let f_star = Matrix3::identity() + field.grad(&x);
                max_stretch = max_stretch.max(f_star.singular_values().max());
                min_j = min_j.min(f_star.determinant());
            }
        }
        let positions: Vec<Vector3<f64>> = (0..asm.num_dofs() / 3).map(|v| vertex(rest, v)).collect();
        let on_boundary = boundary_nodes(&mesh, quadratic.as_ref());
        let dofs = prescribe_nodes(&positions, |v| on_boundary[v], |p| field.value(p));
        let sol = match newton {
            Some(options) => solve_newton(&asm, &dofs, &f, options).unwrap(),
            None => solve_linear(&asm, &dofs, &f, &StaticOptions::default()).unwrap(),
        };
        assert!(sol.status.is_converged(), "n = {n}: {:?}", sol.status);
        let (mut l2, mut h1) = (0.0, 0.0);
        for (e, (xs, g)) in geometry.iter().enumerate() {
            let volume = mesh.tet_volume(e);
            let us: Vec<Vector3<f64>> =
                asm.element_nodes(e).iter().map(|&v| vertex(&sol.positions, v) - positions[v]).collect();
            for (l, w) in &rule {
                let x = xs[0] * l[0] + xs[1] * l[1] + xs[2] * l[2] + xs[3] * l[3];
                let (shape, grads) = shape_functions(order, l, g);
                let mut u_h = Vector3::zeros();
                let mut grad_h = Matrix3::zeros();
                for (a, u) in us.iter().enumerate() {
                    u_h += u * shape[a];
                    grad_h += u * grads[a].transpose();
                }
                l2 += w * volume * (u_h - field.value(&x)).norm_squared();
                h1 += w * volume * (grad_h - field.grad(&x)).norm_squared();
            }
        }
        levels.push(Level {
            n,
            h,
            free_dofs: dofs.num_free(),
            l2: l2.sqrt(),
            h1: h1.sqrt(),
            newton: sol.newton_iterations,
            max_stretch,
            min_j,
        });
    }
    levels
}

/// Prints the convergence table and returns the (L2, H1) rates between the last two levels.
fn print_rates(title: &str, levels: &[Level]) -> (f64, f64) {
    eprintln!("{title}");
    eprintln!(
        "{:>4} {:>8} {:>8} {:>7} {:>12} {:>6} {:>12} {:>6} {:>8}",
        "n", "h", "free", "newton", "L2 error", "rate", "H1 error", "rate", "stretch"
    );
    let mut rates = (f64::NAN, f64::NAN);
    for (i, l) in levels.iter().enumerate() {
        if i > 0 {
            let p = &levels[i - 1];
            rates = (rate(p.l2, l.l2, p.h, l.h), rate(p.h1, l.h1, p.h, l.h));
        }
        let show = |r: f64| if i == 0 { "-".to_string() } else { format!("{r:.3}") };
        eprintln!(
            "{:>4} {:>8.5} {:>8} {:>7} {:>12.4e} {:>6} {:>12.4e} {:>6} {:>8.4}",
            l.n,
            l.h,
            l.free_dofs,
            l.newton,
            l.l2,
            show(rates.0),
            l.h1,
            show(rates.1),
            l.max_stretch
        );
    }
    rates
}

/// The small-strain manufactured field of [`manufactured_solution_linear`].
fn linear_field() -> SineField {
    SineField {
        components: [
            vec![sine(0.01, [PI, PI, PI], [0.0; 3])],
            vec![sine(0.01, [PI / 2.0, PI, PI / 3.0], [COS, 0.0, COS])],
            vec![sine(0.01, [PI / 3.0, PI / 4.0, PI], [0.5, 1.0, COS])],
        ],
    }
}

/// The finite-strain manufactured field of [`manufactured_solution_neohookean`].
fn neohookean_field() -> SineField {
    SineField {
        components: [
            vec![sine(0.25, [PI / 2.0, PI / 3.0, 0.0], [0.0, COS, COS]), sine(0.05, [0.0, PI, PI], [COS, 0.0, 0.0])],
            vec![sine(0.1, [PI, PI / 2.0, PI / 2.0], [0.0, 0.0, COS])],
            vec![sine(0.08, [PI / 2.0, PI, PI], [COS, 0.0, 0.0])],
        ],
    }
}

/// Refinements: 3, 5, 9, 17 vertices per side of the unit cube (h = 1/2 … 1/16).
const SIDES: [usize; 4] = [3, 5, 9, 17];

/// Reference problem: method of manufactured solutions for small-strain elasticity on the
/// unit cube, u*(X) = 0.01·(sin πx sin πy sin πz, cos(πx/2) sin πy cos(πz/3),
/// sin(πx/3 + 0.5) sin(πy/4 + 1) cos πz), body force b = −div σ(u*) derived by hand, u* on
/// the whole boundary. P1 theory: O(h²) in L2, O(h) in the H1 seminorm.
#[test]
fn manufactured_solution_linear() {
    let start = Instant::now();
    // The quadrature rule itself: measured max error 5.6e-17 on degree ≤ 4 monomials
    // (exact up to roundoff); 1e-14 leaves room for other libm/FMA roundoff.
    let q_err = quadrature_error_degree4(&keast11());
    eprintln!("Keast 11-point rule: max error on degree-4 monomials {q_err:.2e}");
    assert!(q_err < 1e-14);

    let lame = lame(1.0, 0.3);
    let field = linear_field();
    // The hand-derived body force against central differences (step 1e-4) of σ(∇u*): measured
    // max relative difference 1.6e-8 over 27 points (the O(δ²) truncation of the differences
    // plus roundoff ε|σ|/δ); 1e-6 would still catch any wrong derivative term.
    let mut worst: f64 = 0.0;
    for p in [0.1, 0.45, 0.8] {
        for q in [0.2, 0.5, 0.95] {
            for r in [0.05, 0.6, 0.7] {
                let x = Vector3::new(p, q, r);
                let analytic = linear_body_force(&field, lame, &x);
                let fd = fd_body_force(&field, &x, 1e-4, |g| linear_stress(g, lame));
                worst = worst.max((analytic - fd).norm() / analytic.norm());
            }
        }
    }
    eprintln!("linear body force, analytic vs central differences: max relative difference {worst:.2e}");
    assert!(worst < 1e-6);

    let material: Arc<dyn Material> = Arc::new(LinearElastic::new(lame));
    let levels = manufactured_study(
        &SIDES,
        ElementOrder::Linear,
        material,
        &field,
        |x| linear_body_force(&field, lame, x),
        None,
    );
    let (l2_rate, h1_rate) = print_rates("manufactured solution, linear elasticity (E = 1, ν = 0.3):", &levels);
    // Thresholds from the brief; measured rates between n = 9 and 17: L2 2.015, H1 0.991
    // (5 → 9: 2.006, 0.967).
    assert!(l2_rate >= 1.8, "L2 rate {l2_rate}");
    assert!(h1_rate >= 0.9, "H1 rate {h1_rate}");
    eprintln!("manufactured_solution_linear: {:.2} s", start.elapsed().as_secs_f64());
}

/// Reference problem: method of manufactured solutions at finite strain, compressible
/// Neo-Hookean on the unit cube, u*(X) = (0.25 sin(πx/2) cos(πy/3) + 0.05 sin πy sin πz,
/// 0.1 sin πx sin(πy/2) cos(πz/2), 0.08 cos(πx/2) sin πy sin πz) with principal stretches up
/// to 1.42, body force b = −Div P(F*(X)) in the reference configuration, P written here and
/// differentiated by central differences; u* on the whole boundary, ramped with the load.
#[test]
fn manufactured_solution_neohookean() {
    let start = Instant::now();
    let lame = lame(1.0, 0.3);
    let field = neohookean_field();
    let delta = 1e-4;
    let body =
        |x: &Vector3<f64>| fd_body_force(&field, x, delta, |g| neohookean_piola(&(Matrix3::identity() + g), lame));
    // Central-difference error of the body force: comparing steps δ and 2δ (truncation is
    // O(δ²), so their difference is 3× the error at δ) measured at most 3.1e-8 relative over
    // 27 points: far below the discretization errors (≥ 1e-3 relative at n = 17) the rates
    // are read from; 1e-6 bounds it with margin.
    let mut worst: f64 = 0.0;
    for p in [0.1, 0.45, 0.8] {
        for q in [0.0, 0.5, 0.95] {
            for r in [0.05, 0.6, 1.0] {
                let x = Vector3::new(p, q, r);
                let b1 = body(&x);
                let b2 = fd_body_force(&field, &x, 2.0 * delta, |g| neohookean_piola(&(Matrix3::identity() + g), lame));
                worst = worst.max((b1 - b2).norm() / 3.0 / b1.norm());
            }
        }
    }
    eprintln!("Neo-Hookean body force: estimated central-difference error {worst:.2e} (relative)");
    assert!(worst < 1e-6);

    let material: Arc<dyn Material> = Arc::new(NeoHookean::new(lame));
    let options = StaticOptions { load_steps: 4, ..StaticOptions::default() };
    let levels = manufactured_study(&SIDES, ElementOrder::Linear, material, &field, body, Some(&options));
    let (l2_rate, h1_rate) = print_rates("manufactured solution, Neo-Hookean (E = 1, ν = 0.3), 4 load steps:", &levels);
    let finest = levels.last().unwrap();
    eprintln!(
        "largest principal stretch of F* at the quadrature points {:.4}, smallest det F* {:.4}",
        finest.max_stretch, finest.min_j
    );
    // Brief: a stretch of at least 1.3 somewhere; measured 1.417 (∂u₁/∂x alone reaches
    // 0.25·π/2 = 0.39 at x = y = 0; the shear terms add the rest), with det F* ≥ 0.903.
    assert!(finest.max_stretch >= 1.3, "max stretch {}", finest.max_stretch);
    // Thresholds from the brief; measured rates between n = 9 and 17: L2 2.010, H1 1.003
    // (5 → 9: 2.008, 0.999), with 24 Newton iterations over the 4 load steps at n = 17.
    assert!(l2_rate >= 1.8, "L2 rate {l2_rate}");
    assert!(h1_rate >= 0.9, "H1 rate {h1_rate}");
    eprintln!("manufactured_solution_neohookean: {:.2} s", start.elapsed().as_secs_f64());
}

// ---------------------------------------------------------------------------------------
// 4. Cantilever
// ---------------------------------------------------------------------------------------

/// Boundary faces whose three vertices satisfy `select`.
fn faces_where(mesh: &TetMesh, select: impl Fn(&Vector3<f64>) -> bool) -> Vec<[usize; 3]> {
    mesh.boundary_faces().into_iter().filter(|f| f.iter().all(|&v| select(&mesh.vertices()[v]))).collect()
}

/// A cantilever [0, L] × [0, d] × [0, d] of `m` elements through the depth (box cubes of
/// side d/m), clamped at x = 0 and loaded by the total force `p` in −z as a uniform shear
/// traction on the end face x = L, with the given material. Returns the mesh and the solution.
fn cantilever(
    length: f64,
    depth: f64,
    m: usize,
    material: Arc<dyn Material>,
    p: f64,
    newton: Option<&StaticOptions>,
) -> (TetMesh, Assembler, StaticSolution) {
    let h = depth / m as f64;
    let nx = (length / h).round() as usize;
    let mesh = box_mesh([nx + 1, m + 1, m + 1], h, BoxSplit::Conforming).unwrap();
    let asm = Assembler::new(&mesh, material);
    let eps = 1e-9 * length;
    let dofs = prescribe(&mesh, |_, p| p.x < eps, |_| Vector3::zeros());
    let end = faces_where(&mesh, |p| p.x > length - eps);
    let area = surface_area(asm.rest_positions(), &end);
    assert!((area - depth * depth).abs() < 1e-12 * area);
    let mut f = vec![0.0; asm.num_dofs()];
    surface_traction_load(asm.rest_positions(), &end, Vector3::new(0.0, 0.0, -p / area), &mut f);
    let sol = match newton {
        Some(options) => solve_newton(&asm, &dofs, &f, options).unwrap(),
        None => solve_linear(&asm, &dofs, &f, &StaticOptions::default()).unwrap(),
    };
    assert!(sol.status.is_converged(), "{:?}", sol.status);
    (mesh, asm, sol)
}

/// Reference problem: Timoshenko's cantilever with a tip shear load,
/// δ = PL³/(3EI) + PL/(κGA), κ = 10(1+ν)/(12+11ν), G = E/(2(1+ν)); L = 1, 0.1 × 0.1.
#[test]
fn cantilever_converges_to_beam_theory() {
    let start = Instant::now();
    let (length, depth, youngs, poisson, p): (f64, f64, f64, f64, f64) = (1.0, 0.1, 1e6, 0.3, 1e-2);
    let inertia = depth.powi(4) / 12.0;
    let area = depth * depth;
    let kappa = 10.0 * (1.0 + poisson) / (12.0 + 11.0 * poisson);
    let shear = youngs / (2.0 * (1.0 + poisson));
    let bending = p * length.powi(3) / (3.0 * youngs * inertia);
    let timoshenko = bending + p * length / (kappa * shear * area);
    eprintln!(
        "cantilever L = 1, 0.1 × 0.1, E = 1e6, ν = 0.3, P = {p}: Euler–Bernoulli {bending:.6e}, \
         Timoshenko {timoshenko:.6e}"
    );
    eprintln!("{:>6} {:>8} {:>14} {:>9}", "depth", "DOFs", "deflection", "error %");
    let material: Arc<dyn Material> = Arc::new(LinearElastic::new(lame(youngs, poisson)));
    let mut errors = Vec::new();
    for m in [1, 2, 4, 8] {
        let (mesh, asm, sol) = cantilever(length, depth, m, material.clone(), p, None);
        let end: Vec<usize> = (0..mesh.num_vertices()).filter(|&v| mesh.vertices()[v].x > length - 1e-9).collect();
        let deflection = -end.iter().map(|&v| displacement(&sol, &mesh, v).z).sum::<f64>() / end.len() as f64;
        let error = (deflection - timoshenko).abs() / timoshenko;
        eprintln!("{m:>6} {:>8} {deflection:>14.6e} {:>9.3}", asm.num_dofs(), 100.0 * error);
        errors.push(error);
    }
    // Measured errors (deflection below Timoshenko at every level): 1 element through the
    // depth 64.6 %, 2: 32.8 %, 4: 11.4 %, 8: 3.67 % (P1 tets lock in bending). A one-off run
    // with 16 elements (139,587 DOFs, 5 s, too slow for the suite) gave 3.9717e-4, 1.46 %,
    // and the differences between levels (1.14, 0.86, 0.31, 0.089 ×1e-4) extrapolate to about
    // 4.00e-4, at Euler–Bernoulli and 0.7 % below Timoshenko.
    assert!(errors.windows(2).all(|w| w[1] < w[0]), "errors do not shrink: {errors:?}");
    // Within 5 % at the finest level (brief); measured 3.67 %.
    assert!(*errors.last().unwrap() < 0.05, "finest error {:?}", errors.last());
    eprintln!("cantilever_converges_to_beam_theory: {:.2} s", start.elapsed().as_secs_f64());
}

// ---------------------------------------------------------------------------------------
// 5. Linear versus Neo-Hookean
// ---------------------------------------------------------------------------------------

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
    // O(load): measured drop 9.71× (assert ≥ 5× as the brief asks); the gaps themselves were
    // 2.28e-5 at 1e-3·L of linear displacement and 2.34e-6 at a tenth of that.
    assert!(drop >= 5.0, "gap drops only {drop}× ({gaps:?})");
    // At 0.5·L of linear displacement they differ by 13.0 % (measured: Neo-Hookean 0.435 m
    // against 0.5 m); the brief asks ≥ 5 %. (At 0.3·L the gap was 5.4 %, too close to call.)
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
    // Measured: the linear energy 1.923e4 J matches μ ε:ε + λ/2 tr²ε to 1.9e-15 relative
    // (1e-12 allows for summation order), and Neo-Hookean's is 9.3e-14 J, 4.8e-18 of the
    // linear one, roundoff of ln J and tr FᵀF − 3 at J = 1; 1e-12 is a roundoff-level bound.
    assert!((e_lin - expected).abs() < 1e-12 * expected, "linear rotation energy {e_lin}");
    assert!(e_nh.abs() < 1e-12 * e_lin, "Neo-Hookean rotation energy {e_nh}");
    eprintln!("small_load_linear_equals_neohookean: {:.2} s", start.elapsed().as_secs_f64());
}

// ---------------------------------------------------------------------------------------
// 6. The course's legacy split
// ---------------------------------------------------------------------------------------

/// The course beam (E = 1e7, ν = 0.45, linear), box `dims` with spacing `h`: clamped at
/// x ≤ h/2, and the total force `total` (in −z) shared equally by the bottom (z = 0)
/// vertices with x ≥ 0.225, the region the course's rule x > (⌊20/2⌋ − 1)·h − h/2 selects on
/// its 20 × 8 × 8 grid. Returns the largest displacement and the number of loaded vertices.
fn course_beam(dims: [usize; 3], h: f64, split: BoxSplit, total: f64) -> (f64, usize) {
    let mesh = box_mesh(dims, h, split).unwrap();
    let asm = Assembler::new(&mesh, Arc::new(LinearElastic::new(lame(1e7, 0.45))));
    let dofs = prescribe(&mesh, |_, p| p.x <= h / 2.0, |_| Vector3::zeros());
    let loaded: Vec<usize> = (0..mesh.num_vertices())
        .filter(|&v| mesh.vertices()[v].x >= 0.225 - 1e-9 && mesh.vertices()[v].z < h / 2.0)
        .collect();
    let mut f = vec![0.0; asm.num_dofs()];
    for &v in &loaded {
        f[3 * v + 2] = -total / loaded.len() as f64;
    }
    let sol = solve_linear(&asm, &dofs, &f, &StaticOptions::default()).unwrap();
    assert!(sol.status.is_converged());
    (max_displacement(&sol, &mesh), loaded.len())
}

/// Reference problem: the course beam (20 × 8 × 8 vertices, h = 0.025, −50 N on each of the
/// 88 loaded bottom vertices, 4400 N in all), solved with the course's non-conforming
/// `Legacy5` split and with the conforming split, against the same beam at h/2
/// (39 × 15 × 15, conforming) with the same 4400 N shared equally by the 315 bottom vertices
/// of the same region x ∈ [0.225, 0.475]. Both coarse and fine loads are equal node forces on
/// that region with the same total.
#[test]
fn legacy_split_error() {
    let start = Instant::now();
    let (dims, h) = ([20, 8, 8], 0.025);
    // The course's rule selects exactly the region used here on the coarse grid.
    let course_rule = box_mesh(dims, h, BoxSplit::Conforming)
        .unwrap()
        .vertices()
        .iter()
        .filter(|p| p.x > (dims[0] / 2 - 1) as f64 * h - h / 2.0 && p.z < h / 2.0)
        .count();
    assert_eq!(course_rule, 88);
    let total = 50.0 * course_rule as f64;
    let (legacy, n_legacy) = course_beam(dims, h, BoxSplit::Legacy5, total);
    let (conforming, n_conforming) = course_beam(dims, h, BoxSplit::Conforming, total);
    let (reference, n_reference) = course_beam([39, 15, 15], h / 2.0, BoxSplit::Conforming, total);
    assert_eq!((n_legacy, n_conforming, n_reference), (88, 88, 315));
    let err_legacy = (legacy - reference).abs() / reference;
    let err_conforming = (conforming - reference).abs() / reference;
    eprintln!("course beam, max displacement (4400 N on the bottom face x ≥ 0.225):");
    eprintln!("  reference h/2 conforming (39×15×15): {reference:.6e} m");
    eprintln!("  Legacy5 (20×8×8):                    {legacy:.6e} m, error {:.3} %", 100.0 * err_legacy);
    eprintln!("  Conforming (20×8×8):                 {conforming:.6e} m, error {:.3} %", 100.0 * err_conforming);
    // Measured: Legacy5 1.26793e-1 m, error 6.82 %; conforming 1.29430e-1 m, error 4.88 %
    // (reference 1.36073e-1 m). Both are too stiff, and the non-conforming split is the
    // stiffer of the two (its mismatched face diagonals do not make it softer here), so its
    // error is the larger, as the brief expected.
    assert!(err_legacy > err_conforming, "legacy {err_legacy} vs conforming {err_conforming}");
    eprintln!("legacy_split_error: {:.2} s", start.elapsed().as_secs_f64());
}

// ---------------------------------------------------------------------------------------
// 7. Quadratic (10-node) tets
// ---------------------------------------------------------------------------------------

/// Barycentric gradients ∇λ_i of the tet with corners `xs`: rows of Dm⁻¹ for i = 1..3,
/// minus their sum for i = 0 (written here, not taken from the crate).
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
        ElementOrder::Linear => (l.to_vec(), g.to_vec()),
        ElementOrder::Quadratic => {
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
    // Measured 5.4e-15 (roundoff); 1e-10 as for the P1 patch test.
    assert!(err < 1e-10, "quadratic field not reproduced: {err:e}");
}

/// Reference problem: the linear manufactured solution with 10-node tets. P2 theory:
/// O(h³) in L2, O(h²) in the H1 seminorm.
#[test]
fn manufactured_solution_linear_quadratic_elements() {
    let start = Instant::now();
    let lame = lame(1.0, 0.3);
    let field = linear_field();
    let material: Arc<dyn Material> = Arc::new(LinearElastic::new(lame));
    let levels = manufactured_study(
        &[3, 5, 9, 17],
        ElementOrder::Quadratic,
        material,
        &field,
        |x| linear_body_force(&field, lame, x),
        None,
    );
    let (l2_rate, h1_rate) = print_rates("manufactured solution, linear elasticity, 10-node tets:", &levels);
    // Measured rates between n = 9 and 17: L2 2.979, H1 1.988 (5 → 9: 2.935, 1.957). At
    // n = 9 (8,589 free DOFs) the L2 error 7.5e-6 is below P1's at n = 17 (10,125 free).
    // Thresholds: 0.9× the theoretical rates, as for P1.
    assert!(l2_rate >= 2.7, "L2 rate {l2_rate}");
    assert!(h1_rate >= 1.8, "H1 rate {h1_rate}");
    eprintln!("manufactured_solution_linear_quadratic_elements: {:.2} s", start.elapsed().as_secs_f64());
}

/// Reference problem: the finite-strain manufactured solution of
/// [`manufactured_solution_neohookean`] with 10-node tets. The 4-point rule is not exact for
/// the Neo-Hookean integrand, but it is of degree 2k − 2 = 2, enough to keep the H1 rate 2.
#[test]
fn manufactured_solution_neohookean_quadratic_elements() {
    let start = Instant::now();
    let lame = lame(1.0, 0.3);
    let field = neohookean_field();
    let body =
        |x: &Vector3<f64>| fd_body_force(&field, x, 1e-4, |g| neohookean_piola(&(Matrix3::identity() + g), lame));
    let material: Arc<dyn Material> = Arc::new(NeoHookean::new(lame));
    let options = StaticOptions { load_steps: 4, ..StaticOptions::default() };
    let levels = manufactured_study(&[3, 5, 9], ElementOrder::Quadratic, material, &field, body, Some(&options));
    let (l2_rate, h1_rate) = print_rates("manufactured solution, Neo-Hookean, 10-node tets, 4 load steps:", &levels);
    // Measured rates between n = 5 and 9: L2 2.949, H1 1.978 (3 → 5: 2.929, 1.952), with 24
    // Newton iterations at n = 9 and stretches up to 1.417; n = 17 is left out for time.
    assert!(levels.last().unwrap().max_stretch >= 1.3);
    assert!(l2_rate >= 2.7, "L2 rate {l2_rate}");
    assert!(h1_rate >= 1.8, "H1 rate {h1_rate}");
    eprintln!("manufactured_solution_neohookean_quadratic_elements: {:.2} s", start.elapsed().as_secs_f64());
}

/// Reference problem: the cantilever of [`cantilever_converges_to_beam_theory`] with
/// 10-node tets, which do not lock in bending: the tip deflection against Timoshenko's.
#[test]
fn cantilever_quadratic_elements() {
    let start = Instant::now();
    let (length, depth, youngs, poisson, p): (f64, f64, f64, f64, f64) = (1.0, 0.1, 1e6, 0.3, 1e-2);
    let inertia = depth.powi(4) / 12.0;
    let kappa = 10.0 * (1.0 + poisson) / (12.0 + 11.0 * poisson);
    let shear = youngs / (2.0 * (1.0 + poisson));
    let timoshenko = p * length.powi(3) / (3.0 * youngs * inertia) + p * length / (kappa * shear * depth * depth);
    let material: Arc<dyn Material> = Arc::new(LinearElastic::new(lame(youngs, poisson)));
    eprintln!("{:>6} {:>8} {:>14} {:>9}", "depth", "DOFs", "deflection", "error %");
    let mut errors = Vec::new();
    for m in [1, 2, 4] {
        let h = depth / m as f64;
        let nx = (length / h).round() as usize;
        let mesh = box_mesh([nx + 1, m + 1, m + 1], h, BoxSplit::Conforming).unwrap();
        let (q, asm, positions) = quadratic_model(&mesh, material.clone());
        let eps = 1e-9 * length;
        let dofs = prescribe_nodes(&positions, |n| positions[n].x < eps, |_| Vector3::zeros());
        let end: Vec<[usize; 6]> =
            faces_where(&mesh, |x| x.x > length - eps).into_iter().map(|f| q.face_nodes(f).unwrap()).collect();
        let mut f = vec![0.0; asm.num_dofs()];
        let area = depth * depth;
        tetfem_assembly::quadratic_surface_traction_load(
            asm.rest_positions(),
            &end,
            Vector3::new(0.0, 0.0, -p / area),
            &mut f,
        );
        let total: f64 = f.iter().skip(2).step_by(3).sum();
        assert!((total + p).abs() < 1e-12 * p, "load {total}");
        let sol = solve_linear(&asm, &dofs, &f, &StaticOptions::default()).unwrap();
        assert!(sol.status.is_converged());
        // Mean z displacement of the end face's vertices, as for P1.
        let tip: Vec<usize> = (0..mesh.num_vertices()).filter(|&v| mesh.vertices()[v].x > length - eps).collect();
        let deflection =
            -tip.iter().map(|&v| sol.positions[3 * v + 2] - positions[v].z).sum::<f64>() / tip.len() as f64;
        let error = (deflection - timoshenko).abs() / timoshenko;
        eprintln!("{m:>6} {:>8} {deflection:>14.6e} {:>9.3}", asm.num_dofs(), 100.0 * error);
        errors.push(error);
    }
    // Measured errors: 1 element through the depth 2.26 % (P1: 64.6 %), 2: 1.10 %, 4: 0.80 %,
    // approaching the 0.7 % by which the clamped 3D beam is stiffer than Timoshenko's (the
    // P1 sequence extrapolates to the same 4.00e-4).
    assert!(errors.windows(2).all(|w| w[1] < w[0]), "errors do not shrink: {errors:?}");
    assert!(errors[0] < 0.05, "one P2 element through the depth: {:?}", errors);
    assert!(*errors.last().unwrap() < 0.01, "{errors:?}");
    eprintln!("cantilever_quadratic_elements: {:.2} s", start.elapsed().as_secs_f64());
}
