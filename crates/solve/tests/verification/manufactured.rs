//! The method of manufactured solutions, with observed convergence rates in L2 and
//! the H1 seminorm, for 4- and 10-node tets.

use super::*;
use std::f64::consts::PI;
use std::time::Instant;
use tetfem_assembly::{Formulation, ReducedMatrix};
use tetfem_material::{LinearElastic, NeoHookean};
use tetfem_mesh::{box_mesh, BoxSplit};
use tetfem_solve::{solve_linear, solve_newton, StaticOptions};

/// amp · Π_i sin(k_i X_i + φ_i).
#[derive(Debug, Clone, Copy)]
pub(super) struct SineTerm {
    pub(super) amp: f64,
    pub(super) k: [f64; 3],
    pub(super) phase: [f64; 3],
}

impl SineTerm {
    /// Per axis i, the factor sin(k_i X_i + φ_i) and its first two derivatives, by hand:
    /// d/dξ sin(kξ+φ) = k cos(kξ+φ), d²/dξ² sin(kξ+φ) = −k² sin(kξ+φ).
    fn factors(&self, x: &Vector3<f64>) -> [[f64; 3]; 3] {
        std::array::from_fn(|i| {
            let (s, c) = (self.k[i] * x[i] + self.phase[i]).sin_cos();
            [s, self.k[i] * c, -self.k[i] * self.k[i] * s]
        })
    }

    /// The mixed derivative ∂^{o_0+o_1+o_2} / ∂X^{o_0} ∂Y^{o_1} ∂Z^{o_2} (orders ≤ 2) from the
    /// term's `factors`.
    fn derivative(&self, factors: &[[f64; 3]; 3], orders: [usize; 3]) -> f64 {
        self.amp * factors[0][orders[0]] * factors[1][orders[1]] * factors[2][orders[2]]
    }
}

/// A displacement field whose components are sums of [`SineTerm`]s.
pub(super) struct SineField {
    pub(super) components: [Vec<SineTerm>; 3],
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
    /// Σ over the terms of component c of `each(term, its factors at x)`: one sine and one
    /// cosine per factor, however many derivatives `each` takes.
    fn sum<T: std::ops::Add<Output = T>>(
        &self,
        c: usize,
        x: &Vector3<f64>,
        zero: T,
        each: impl Fn(&SineTerm, &[[f64; 3]; 3]) -> T,
    ) -> T {
        self.components[c].iter().fold(zero, |acc, t| acc + each(t, &t.factors(x)))
    }

    pub(super) fn value(&self, x: &Vector3<f64>) -> Vector3<f64> {
        Vector3::from_fn(|c, _| self.sum(c, x, 0.0, |t, f| t.derivative(f, [0; 3])))
    }

    /// ∇u, entry (c, j) = ∂u_c/∂X_j.
    pub(super) fn grad(&self, x: &Vector3<f64>) -> Matrix3<f64> {
        let rows = [0, 1, 2].map(|c| {
            self.sum(c, x, Vector3::zeros(), |t, f| Vector3::from_fn(|j, _| t.derivative(f, orders_of(&[j]))))
        });
        Matrix3::from_rows(&rows.map(|r| r.transpose()))
    }

    /// Hessian of component c, entry (j, l) = ∂²u_c/∂X_j∂X_l.
    pub(super) fn hessian(&self, c: usize, x: &Vector3<f64>) -> Matrix3<f64> {
        self.sum(c, x, Matrix3::zeros(), |t, f| Matrix3::from_fn(|j, l| t.derivative(f, orders_of(&[j, l]))))
    }
}

pub(super) fn sine(amp: f64, k: [f64; 3], phase: [f64; 3]) -> SineTerm {
    SineTerm { amp, k, phase }
}

/// cos θ = sin(θ + π/2): the phase that turns a factor into a cosine (or, with k = 0, into 1).
pub(super) const COS: f64 = PI / 2.0;

/// Linear elasticity's body force for the field, from its second derivatives:
/// div σ = μ Δu + (λ + μ) ∇(div u), so b = −[(λ + μ) ∇(div u) + μ Δu].
pub(super) fn linear_body_force(field: &SineField, lame: Lame, x: &Vector3<f64>) -> Vector3<f64> {
    let hess = [0, 1, 2].map(|c| field.hessian(c, x));
    let grad_div = Vector3::from_fn(|i, _| (0..3).map(|c| hess[c][(i, c)]).sum::<f64>());
    let laplacian = Vector3::from_fn(|i, _| hess[i].trace());
    -(grad_div * (lame.lambda + lame.mu) + laplacian * lame.mu)
}

/// Small-strain stress σ = μ(∇u + ∇uᵀ) + λ tr(∇u) I, written here (not taken from the crate).
pub(super) fn linear_stress(grad: &Matrix3<f64>, lame: Lame) -> Matrix3<f64> {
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
pub(super) fn fd_body_force(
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
pub(super) struct Level {
    pub(super) n: usize,
    pub(super) h: f64,
    pub(super) free_dofs: usize,
    pub(super) l2: f64,
    pub(super) h1: f64,
    /// |u*|_H1, by the same rule, so that `h1 / h1_exact` is the relative H1 error.
    pub(super) h1_exact: f64,
    /// Largest |p| over the elements with a free node, for a mixed formulation
    /// ([`Assembler::pressures`]).
    pub(super) max_pressure: Option<f64>,
    pub(super) newton: usize,
    /// Largest singular value of F* = I + ∇u* and smallest det F* over the quadrature points.
    pub(super) max_stretch: f64,
    pub(super) min_j: f64,
    /// Stored entries of the free–free stiffness matrix (both triangles).
    pub(super) nnz: usize,
    /// Stored values of the Cholesky factor (or preconditioner).
    pub(super) factor: usize,
    /// Wall time of building the assembler (with its formulation), scaling the load and
    /// solving, in seconds: printed for the cost comparison, never asserted.
    pub(super) seconds: f64,
}

/// The unit cube of `n` vertices per side, spacing `h`, split conformingly.
pub(super) fn unit_cube(n: usize, h: f64) -> TetMesh {
    box_mesh([n, n, n], h, BoxSplit::Conforming).unwrap()
}

/// One solve of a manufactured study on each mesh: the formulation, the material, and the
/// factor the study's load is scaled by for it.
pub(super) struct Case {
    pub(super) formulation: Formulation,
    pub(super) material: Arc<dyn Material>,
    pub(super) load_scale: f64,
}

/// Solves the manufactured problem on the unit cube with `n` vertices per side for each `n`
/// in `sides` (the mesh `mesh_of(n, h)`, h = 1/(n − 1)), with elements of `order`: body
/// force `body(X)` as consistent nodal loads ∫ b N_a dV (Keast's degree-4 rule), u*
/// prescribed on every boundary node; L2 and H1-seminorm errors of the finite-element
/// solution by the same rule. The assembler uses `formulation`.
#[allow(clippy::too_many_arguments)]
pub(super) fn manufactured_study(
    sides: &[usize],
    mesh_of: impl Fn(usize, f64) -> TetMesh,
    order: ElementOrder,
    formulation: Formulation,
    material: Arc<dyn Material>,
    field: &SineField,
    body: impl Fn(&Vector3<f64>) -> Vector3<f64>,
    newton: Option<&StaticOptions>,
) -> Vec<Level> {
    let case = Case { formulation, material, load_scale: 1.0 };
    manufactured_cases(sides, mesh_of, order, field, body, newton, &[case]).pop().unwrap()
}

/// [`manufactured_study`] for several cases on the same meshes, the load of each being
/// `load_scale` times the one of `body` (as linear elasticity's for a divergence-free field,
/// μ times that of −Δu*, whatever λ): the field and the load are evaluated once per mesh.
/// Returns the levels of each case.
pub(super) fn manufactured_cases(
    sides: &[usize],
    mesh_of: impl Fn(usize, f64) -> TetMesh,
    order: ElementOrder,
    field: &SineField,
    body: impl Fn(&Vector3<f64>) -> Vector3<f64>,
    newton: Option<&StaticOptions>,
    cases: &[Case],
) -> Vec<Vec<Level>> {
    let rule = keast11();
    let mut levels: Vec<Vec<Level>> = cases.iter().map(|_| Vec::new()).collect();
    for &n in sides {
        let h = 1.0 / (n - 1) as f64;
        let mesh = mesh_of(n, h);
        let quadratic = (order == ElementOrder::Tet10).then(|| QuadraticNodes::new(&mesh));
        let build = |case: &Case| {
            let asm = match &quadratic {
                None => Assembler::new(&mesh, case.material.clone()),
                Some(q) => {
                    Assembler::quadratic(&mesh, q, vec![case.material.clone()], vec![0; mesh.num_tets()]).unwrap()
                }
            };
            asm.with_formulation(case.formulation).unwrap()
        };
        // The node numbering (hence the load and the boundary nodes) is the mesh's and the
        // order's, the same for every case.
        let numbering = build(&cases[0]);
        let geometry: Vec<_> = mesh
            .tets()
            .iter()
            .map(|tet| {
                let xs = tet.map(|v| mesh.vertices()[v]);
                (xs, barycentric_grads(&xs))
            })
            .collect();
        let mut f = vec![0.0; numbering.num_dofs()];
        // ∫ b N_int dV per element: the load on the bubble of mixed 10-node tets.
        let mut interior = vec![Vector3::zeros(); mesh.num_tets()];
        let (mut max_stretch, mut min_j) = (0.0f64, f64::INFINITY);
        // u* and ∇u* at every quadrature point, in the order of the loops, for the errors.
        let mut exact = Vec::with_capacity(geometry.len() * rule.len());
        for (e, (xs, g)) in geometry.iter().enumerate() {
            let volume = mesh.tet_volume(e);
            let nodes = numbering.element_nodes(e);
            for (l, w) in &rule {
                let x = xs[0] * l[0] + xs[1] * l[1] + xs[2] * l[2] + xs[3] * l[3];
                let b = body(&x);
                interior[e] += b * (w * volume * tetfem_assembly::bubble_shape(*l));
                let (shape, _) = shape_functions(order, l, g);
                for (a, &node) in nodes.iter().enumerate() {
                    for c in 0..3 {
                        f[3 * node + c] += w * volume * shape[a] * b[c];
                    }
                }
                let (value, grad) = (field.value(&x), field.grad(&x));
                let f_star = Matrix3::identity() + grad;
                max_stretch = max_stretch.max(f_star.singular_values().max());
                min_j = min_j.min(f_star.determinant());
                exact.push((value, grad));
            }
        }
        let positions: Vec<Vector3<f64>> =
            (0..numbering.num_dofs() / 3).map(|v| vertex(numbering.rest_positions(), v)).collect();
        let on_boundary = boundary_nodes(&mesh, quadratic.as_ref());
        let dofs = prescribe_nodes(&positions, |v| on_boundary[v], |p| field.value(p));
        drop(numbering);
        for (case, levels) in cases.iter().zip(&mut levels) {
            let clock = Instant::now();
            let mut asm = build(case);
            if asm.has_interior_dofs() {
                asm.set_interior_loads(interior.iter().map(|b| b * case.load_scale).collect());
            }
            let f: Vec<f64> = f.iter().map(|v| v * case.load_scale).collect();
            let sol = match newton {
                Some(options) => solve_newton(&asm, &dofs, &f, options).unwrap(),
                None => solve_linear(&asm, &dofs, &f, &StaticOptions::default()).unwrap(),
            };
            let seconds = clock.elapsed().as_secs_f64();
            assert!(sol.status.is_converged(), "n = {n}: {:?}", sol.status);
            let nnz = ReducedMatrix::new(&asm.new_stiffness(), &dofs).as_csmat().nnz();
            let (mut l2, mut h1, mut h1_exact) = (0.0, 0.0, 0.0);
            let mut exact = exact.iter();
            // The discrete field includes the bubbles of mixed 10-node tets.
            let bubbles = asm.interior_displacements(&sol.positions, 1.0).unwrap();
            for (e, (_, g)) in geometry.iter().enumerate() {
                let volume = mesh.tet_volume(e);
                let us: Vec<Vector3<f64>> =
                    asm.element_nodes(e).iter().map(|&v| vertex(&sol.positions, v) - positions[v]).collect();
                for (l, w) in &rule {
                    let (value, grad) = exact.next().expect("one exact value per point");
                    let (shape, grads) = shape_functions(order, l, g);
                    let mut u_h = Vector3::zeros();
                    let mut grad_h = Matrix3::zeros();
                    for (a, u) in us.iter().enumerate() {
                        u_h += u * shape[a];
                        grad_h += u * grads[a].transpose();
                    }
                    if let Some(beta) = bubbles.as_ref().map(|b| b[e]) {
                        let grad_b = bubble_gradient(l, g);
                        u_h += beta * tetfem_assembly::bubble_shape(*l);
                        grad_h += beta * grad_b.transpose();
                    }
                    l2 += w * volume * (u_h - value).norm_squared();
                    h1 += w * volume * (grad_h - grad).norm_squared();
                    h1_exact += w * volume * grad.norm_squared();
                }
            }
            levels.push(Level {
                n,
                h,
                free_dofs: dofs.num_free(),
                l2: l2.sqrt(),
                h1: h1.sqrt(),
                h1_exact: h1_exact.sqrt(),
                max_pressure: asm.pressures(&sol.positions).unwrap().map(|p| {
                    // An element whose nodes are all prescribed carries a pressure that acts
                    // on no unknown: it is left out.
                    let free = |e: usize| asm.element_nodes(e).iter().any(|&v| !dofs.is_fixed(3 * v));
                    p.iter().enumerate().filter(|&(e, _)| free(e)).map(|(_, (p, _))| p.abs()).fold(0.0, f64::max)
                }),
                newton: sol.newton_iterations,
                max_stretch,
                min_j,
                nnz,
                factor: sol.solver.stored_values,
                seconds,
            });
        }
    }
    levels
}

/// Prints the convergence table and returns the (L2, H1) rates between the last two levels.
pub(super) fn print_rates(title: &str, levels: &[Level]) -> (f64, f64) {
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
    // The quadrature rule itself: exact on degree ≤ 4 monomials up to roundoff; 1e-14 leaves
    // room for other libm/FMA roundoff.
    let q_err = quadrature_error_degree4(&keast11());
    eprintln!("Keast 11-point rule: max error on degree-4 monomials {q_err:.2e}");
    assert!(q_err < 1e-14);

    let lame = lame(1.0, 0.3);
    let field = linear_field();
    // The hand-derived body force against central differences (step δ = 1e-4) of σ(∇u*) at
    // 27 points: they differ by the O(δ²) truncation of the differences plus roundoff
    // ε|σ|/δ, so 1e-6 leaves room for both and would still catch any wrong derivative term.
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
        unit_cube,
        ElementOrder::Tet4,
        Formulation::Displacement,
        material,
        &field,
        |x| linear_body_force(&field, lame, x),
        None,
    );
    let (l2_rate, h1_rate) = print_rates("manufactured solution, linear elasticity (E = 1, ν = 0.3):", &levels);
    // Thresholds 0.9× the theoretical rates: rates read off two finite levels are not yet
    // quite the asymptotic ones.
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
    // Central-difference error of the body force, estimated by comparing steps δ and 2δ
    // (truncation is O(δ²), so their difference is 3× the error at δ) at 27 points. It must
    // stay far below the discretization errors the rates are read from (the test prints
    // them, per level); 1e-6 keeps it orders of magnitude below the finest level's.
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
    let levels = manufactured_study(
        &SIDES,
        unit_cube,
        ElementOrder::Tet4,
        Formulation::Displacement,
        material,
        &field,
        body,
        Some(&options),
    );
    let (l2_rate, h1_rate) = print_rates("manufactured solution, Neo-Hookean (E = 1, ν = 0.3), 4 load steps:", &levels);
    let finest = levels.last().unwrap();
    eprintln!(
        "largest principal stretch of F* at the quadrature points {:.4}, smallest det F* {:.4}",
        finest.max_stretch, finest.min_j
    );
    // A stretch of at least 1.3 somewhere keeps the test in the finite-strain regime (∂u₁/∂x
    // alone reaches 0.25·π/2 = 0.39 at x = y = 0; the shear terms add the rest).
    assert!(finest.max_stretch >= 1.3, "max stretch {}", finest.max_stretch);
    // Thresholds 0.9× the theoretical rates, as in the linear case.
    assert!(l2_rate >= 1.8, "L2 rate {l2_rate}");
    assert!(h1_rate >= 0.9, "H1 rate {h1_rate}");
    eprintln!("manufactured_solution_neohookean: {:.2} s", start.elapsed().as_secs_f64());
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
        unit_cube,
        ElementOrder::Tet10,
        Formulation::Displacement,
        material,
        &field,
        |x| linear_body_force(&field, lame, x),
        None,
    );
    let (l2_rate, h1_rate) = print_rates("manufactured solution, linear elasticity, 10-node tets:", &levels);
    // Thresholds: 0.9× the theoretical rates, as for P1. The printed errors show the gain:
    // at n = 9 the L2 error is already below P1's at n = 17, with fewer free DOFs.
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
    let levels = manufactured_study(
        &[3, 5, 9],
        unit_cube,
        ElementOrder::Tet10,
        Formulation::Displacement,
        material,
        &field,
        body,
        Some(&options),
    );
    let (l2_rate, h1_rate) = print_rates("manufactured solution, Neo-Hookean, 10-node tets, 4 load steps:", &levels);
    // n = 17 is left out to keep the suite short; n = 9 already reaches the finite-strain
    // stretches of the P1 study, which the first assertion checks.
    assert!(levels.last().unwrap().max_stretch >= 1.3);
    assert!(l2_rate >= 2.7, "L2 rate {l2_rate}");
    assert!(h1_rate >= 1.8, "H1 rate {h1_rate}");
    eprintln!("manufactured_solution_neohookean_quadratic_elements: {:.2} s", start.elapsed().as_secs_f64());
}
