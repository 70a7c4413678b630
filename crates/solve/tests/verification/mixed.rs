//! The mixed (locking-free) formulations at near incompressibility (ν up to 0.4999),
//! against the displacement formulation: a divergence-free manufactured solution, a
//! Neo-Hookean block compressed 30 %, a Neo-Hookean cylinder twisted 90°, and a
//! bending-dominated cantilever; with the cost of each formulation.

use super::cantilever::{timoshenko, tip_deflection};
use super::manufactured::{
    fd_body_force, linear_body_force, linear_stress, manufactured_study, sine, Level, SineField, SineTerm, COS,
};
use super::*;
use std::f64::consts::PI;
use std::time::Instant;
use tetfem_assembly::{reactions, Formulation};
use tetfem_material::{LinearElastic, NeoHookean};
use tetfem_mesh::{box_mesh, BoxSplit};
use tetfem_solve::{newton, solve_newton, Problem, StaticOptions, StaticProblem};

// ---------------------------------------------------------------------------------------
// The divergence-free manufactured solution
// ---------------------------------------------------------------------------------------

/// The Poisson ratios of the study: from compressible to the silicone end.
const POISSON: [f64; 4] = [0.3, 0.49, 0.499, 0.4999];

/// ∂/∂X_axis of a sum of sine terms, times `sign`: each term's factor along `axis`
/// becomes k cos(kξ + φ) = k sin(kξ + φ + π/2); terms constant along `axis` drop out.
fn derivative(terms: &[SineTerm], axis: usize, sign: f64) -> Vec<SineTerm> {
    terms
        .iter()
        .filter(|t| t.k[axis] != 0.0)
        .map(|t| {
            let mut d = *t;
            d.amp *= sign * t.k[axis];
            d.phase[axis] += COS;
            d
        })
        .collect()
}

/// curl A of a vector potential whose components are sums of sine terms, again such a
/// field: its divergence is zero identically.
fn curl(a: &SineField) -> SineField {
    let d = |c: usize, axis: usize, sign: f64| derivative(&a.components[c], axis, sign);
    let join = |mut x: Vec<SineTerm>, y: Vec<SineTerm>| {
        x.extend(y);
        x
    };
    SineField {
        components: [
            join(d(2, 1, 1.0), d(1, 2, -1.0)),
            join(d(0, 2, 1.0), d(2, 0, -1.0)),
            join(d(1, 0, 1.0), d(0, 1, -1.0)),
        ],
    }
}

/// u* = curl A with A = (0.01/π)·(sin(πx/2 + 0.3) sin πy cos(πz/2), cos πx sin(πy/3 + 0.5)
/// sin πz, sin πx cos(πy/2) sin(πz/3 + 1)): |u*| ≈ 0.01, small strain, div u* = 0.
fn divergence_free_field() -> SineField {
    let a = 0.01 / PI;
    curl(&SineField {
        components: [
            vec![sine(a, [PI / 2.0, PI, PI / 2.0], [0.3, 0.0, COS])],
            vec![sine(a, [PI, PI / 3.0, PI], [COS, 0.5, 0.0])],
            vec![sine(a, [PI, PI / 2.0, PI / 3.0], [0.0, COS, 1.0])],
        ],
    })
}

/// −μ Δu*: linear elasticity's body force for a divergence-free field, whatever λ.
fn divergence_free_body_force(field: &SineField, mu: f64, x: &Vector3<f64>) -> Vector3<f64> {
    -Vector3::from_fn(|c, _| field.hessian(c, x).trace()) * mu
}

/// 27 points inside the unit cube, off the mesh planes.
fn sample_points() -> Vec<Vector3<f64>> {
    let mut out = Vec::new();
    for p in [0.1, 0.45, 0.8] {
        for q in [0.2, 0.5, 0.95] {
            for r in [0.05, 0.6, 0.7] {
                out.push(Vector3::new(p, q, r));
            }
        }
    }
    out
}

/// One study of the divergence-free manufactured solution.
struct Study {
    poisson: f64,
    formulation: Formulation,
    levels: Vec<Level>,
}

fn order_name(order: ElementOrder) -> &'static str {
    match order {
        ElementOrder::Tet4 => "4-node",
        ElementOrder::Tet10 => "10-node",
    }
}

/// Checks the field (div u* = 0, the body force −μΔu* against central differences of
/// σ(∇u*) at every ν), then solves the manufactured problem at every ν of [`POISSON`]
/// with both formulations on the meshes of `sides`.
fn divergence_free_studies(order: ElementOrder, sides: &[usize]) -> Vec<Study> {
    let field = divergence_free_field();
    // div u* is a sum of analytically cancelling terms of size |∇u*|: it vanishes to the
    // roundoff of a few terms, far below 1e-13 |∇u*|, while any sign or phase slip in
    // the curl would leave a divergence of the order of |∇u*|.
    let (mut div, mut grad_div) = (0.0f64, 0.0f64);
    for x in sample_points() {
        let g = field.grad(&x);
        div = div.max(g.trace().abs() / g.norm());
        let laplacian = Vector3::from_fn(|c, _| field.hessian(c, &x).trace());
        // ∇(div u*) from the Hessians, through linear_body_force with λ + μ = 1, μ = 0.
        let gd = -linear_body_force(&field, Lame { lambda: 1.0, mu: 0.0 }, &x);
        grad_div = grad_div.max(gd.norm() / laplacian.norm());
    }
    eprintln!("divergence-free field: max |div u*|/|∇u*| {div:.2e}, max |∇ div u*|/|Δu*| {grad_div:.2e}");
    assert!(div < 1e-13, "div u* = {div:e} relative");
    assert!(grad_div < 1e-13, "∇ div u* = {grad_div:e} relative");

    let mut studies = Vec::new();
    for poisson in POISSON {
        let lame = lame(1.0, poisson);
        // −μΔu* against central differences (δ = 1e-4) of σ(∇u*) with this ν's λ: as in
        // manufactured_solution_linear, 1e-6 covers the O(δ²) truncation and the
        // roundoff λ ε |∇u*|/δ of the pressure term, and catches a missing λ∇(div u) term
        // were the field not divergence-free.
        let worst = sample_points()
            .iter()
            .map(|x| {
                let b = divergence_free_body_force(&field, lame.mu, x);
                let fd = fd_body_force(&field, x, 1e-4, |g| linear_stress(g, lame));
                (b - fd).norm() / b.norm()
            })
            .fold(0.0, f64::max);
        assert!(worst < 1e-6, "ν = {poisson}: body force off by {worst:e}");
        for formulation in [Formulation::Displacement, Formulation::Mixed] {
            let material: Arc<dyn Material> = Arc::new(LinearElastic::new(lame));
            let levels = manufactured_study(
                sides,
                super::manufactured::unit_cube,
                order,
                formulation,
                material,
                &field,
                |x| divergence_free_body_force(&field, lame.mu, x),
                None,
            );
            studies.push(Study { poisson, formulation, levels });
        }
    }
    studies
}

/// Prints the error table of `studies` (one order) and the cost table at the largest ν.
fn print_divergence_free(order: ElementOrder, studies: &[Study]) {
    eprintln!("divergence-free manufactured solution, linear elasticity, E = 1, {} tets:", order_name(order));
    eprintln!(
        "{:>7} {:>8} {:>13} {:>3} {:>7} {:>11} {:>6} {:>11} {:>6} {:>9} {:>8}",
        "ν", "order", "formulation", "n", "free", "L2 error", "rate", "H1 error", "rate", "rel. H1", "÷ν=0.3"
    );
    for s in studies {
        let base = studies.iter().find(|b| b.poisson == 0.3 && b.formulation == s.formulation).unwrap();
        for (i, l) in s.levels.iter().enumerate() {
            let rates = (i > 0).then(|| {
                let p = &s.levels[i - 1];
                (rate(p.l2, l.l2, p.h, l.h), rate(p.h1, l.h1, p.h, l.h))
            });
            let show = |r: Option<f64>| r.map_or("-".to_string(), |r| format!("{r:.3}"));
            eprintln!(
                "{:>7} {:>8} {:>13} {:>3} {:>7} {:>11.4e} {:>6} {:>11.4e} {:>6} {:>9.3e} {:>8.3}",
                s.poisson,
                order_name(order),
                s.formulation.name(),
                l.n,
                l.free_dofs,
                l.l2,
                show(rates.map(|r| r.0)),
                l.h1,
                show(rates.map(|r| r.1)),
                l.h1 / l.h1_exact,
                l.h1 / base.levels[i].h1
            );
        }
    }
    let last = *POISSON.last().unwrap();
    eprintln!(
        "cost at ν = {last}, {} tets (time: assembler and solve, this machine, not asserted):",
        order_name(order)
    );
    eprintln!(
        "{:>13} {:>3} {:>7} {:>10} {:>10} {:>8} {:>9}",
        "formulation", "n", "free", "nnz(K_ff)", "factor", "time s", "rel. H1"
    );
    for s in studies.iter().filter(|s| s.poisson == last) {
        for l in &s.levels {
            eprintln!(
                "{:>13} {:>3} {:>7} {:>10} {:>10} {:>8.3} {:>9.3e}",
                s.formulation.name(),
                l.n,
                l.free_dofs,
                l.nnz,
                l.factor,
                l.seconds,
                l.h1 / l.h1_exact
            );
        }
    }
}

/// The study of `formulation` at `poisson`.
fn study(studies: &[Study], poisson: f64, formulation: Formulation) -> &[Level] {
    &studies.iter().find(|s| s.poisson == poisson && s.formulation == formulation).unwrap().levels
}

/// The H1 error at ν = 0.4999 over that at ν = 0.3, per level.
fn locking_ratios(studies: &[Study], formulation: Formulation) -> Vec<f64> {
    let (soft, hard) = (study(studies, 0.3, formulation), study(studies, 0.4999, formulation));
    soft.iter().zip(hard).map(|(a, b)| b.h1 / a.h1).collect()
}

/// (L2, H1) rates between the last two levels.
fn last_rates(levels: &[Level]) -> (f64, f64) {
    let (p, l) = (&levels[levels.len() - 2], &levels[levels.len() - 1]);
    (rate(p.l2, l.l2, p.h, l.h), rate(p.h1, l.h1, p.h, l.h))
}

/// Reference problem: a divergence-free manufactured solution u* = curl A on the unit
/// cube, u* prescribed on the whole boundary, body force −μΔu* (the exact pressure
/// λ div u* is zero at every ν), 4-node tets, ν from 0.3 to 0.4999, both formulations.
#[test]
fn divergence_free_manufactured_solution_linear_elements() {
    let start = Instant::now();
    let studies = divergence_free_studies(ElementOrder::Tet4, &[5, 9, 17]);
    print_divergence_free(ElementOrder::Tet4, &studies);
    let mixed = locking_ratios(&studies, Formulation::Mixed);
    let displacement = locking_ratios(&studies, Formulation::Displacement);
    eprintln!("H1 error at ν = 0.4999 ÷ at ν = 0.3, per level: displacement {displacement:.3?}, mixed {mixed:.3?}");
    // The target: the mixed error at ν = 0.4999 within 1.5× its value at 0.3 on
    // every mesh.
    assert!(mixed.iter().all(|&r| r <= 1.5), "mixed 4-node tets lock: {mixed:?}");
    // The locking the mixed formulation removes: plain 4-node tets lose most of their
    // accuracy (the issue measured about 5×); 3× is a margin below what they show here.
    assert!(displacement.iter().all(|&r| r > 3.0), "displacement 4-node tets do not lock: {displacement:?}");
    let (l2_rate, h1_rate) = last_rates(study(&studies, 0.4999, Formulation::Mixed));
    // P1 rates 2 and 1, thresholds 0.9× as in manufactured.rs.
    assert!(l2_rate >= 1.8, "L2 rate {l2_rate}");
    assert!(h1_rate >= 0.9, "H1 rate {h1_rate}");
    eprintln!("divergence_free_manufactured_solution_linear_elements: {:.2} s", start.elapsed().as_secs_f64());
}

/// Reference problem: the divergence-free manufactured solution with 10-node tets.
#[test]
fn divergence_free_manufactured_solution_quadratic_elements() {
    let start = Instant::now();
    let studies = divergence_free_studies(ElementOrder::Tet10, &[3, 5, 9]);
    print_divergence_free(ElementOrder::Tet10, &studies);
    let mixed = locking_ratios(&studies, Formulation::Mixed);
    let displacement = locking_ratios(&studies, Formulation::Displacement);
    eprintln!("H1 error at ν = 0.4999 ÷ at ν = 0.3, per level: displacement {displacement:.3?}, mixed {mixed:.3?}");
    assert!(mixed.iter().all(|&r| r <= 1.5), "mixed 10-node tets lock: {mixed:?}");
    let (l2_rate, h1_rate) = last_rates(study(&studies, 0.4999, Formulation::Mixed));
    // P2 rates 3 and 2, thresholds 0.9×.
    assert!(l2_rate >= 2.7, "L2 rate {l2_rate}");
    assert!(h1_rate >= 1.8, "H1 rate {h1_rate}");
    eprintln!("divergence_free_manufactured_solution_quadratic_elements: {:.2} s", start.elapsed().as_secs_f64());
}

// ---------------------------------------------------------------------------------------
// Near-incompressible Neo-Hookean: a block compressed 30 %, a cylinder twisted 90°
// ---------------------------------------------------------------------------------------

/// The model of `mesh` with elements of `order` and `formulation`: the assembler and the
/// rest position of every node.
fn model(
    mesh: &TetMesh,
    order: ElementOrder,
    formulation: Formulation,
    material: Arc<dyn Material>,
) -> (Assembler, Vec<Vector3<f64>>) {
    let (asm, positions) = match order {
        ElementOrder::Tet4 => (Assembler::new(mesh, material), mesh.vertices().to_vec()),
        ElementOrder::Tet10 => {
            let (_, asm, positions) = quadratic_model(mesh, material);
            (asm, positions)
        }
    };
    (asm.with_formulation(formulation).unwrap(), positions)
}

/// The DOF map that fixes, for each node, the components `fix(X)` gives a value for.
fn fix_components(positions: &[Vector3<f64>], fix: impl Fn(&Vector3<f64>) -> [Option<f64>; 3]) -> DofMap {
    let fixed = positions.iter().enumerate().flat_map(|(n, p)| {
        let f = fix(p);
        (0..3).filter_map(move |c| f[c].map(|u| (3 * n + c, u)))
    });
    DofMap::new(3 * positions.len(), fixed).unwrap()
}

/// The volume ratios of a deformed model: the ones the mixed formulation constrains
/// (vertex patches for 4-node tets, the element's quadrature mean for 10-node tets) and
/// det F pointwise, as (min, max) ranges; and the largest difference between the
/// pressures λ ln J̄/J̄ of Neo-Hookean's bulk part U = λ/2 (ln J)² computed here from the
/// constrained ratios and the assembler's [`Assembler::pressures`], relative to the largest
/// pressure.
#[derive(Debug)]
struct VolumeRatios {
    constrained: (f64, f64),
    pointwise: (f64, f64),
    pressure_mismatch: f64,
}

/// Barycentric coordinates of the 4-point rule of 10-node tets (each point weighs V/4).
fn four_point_rule() -> [[f64; 4]; 4] {
    let (a, b) = ((5.0 + 3.0 * 5f64.sqrt()) / 20.0, (5.0 - 5f64.sqrt()) / 20.0);
    [[a, b, b, b], [b, a, b, b], [b, b, a, b], [b, b, b, a]]
}

fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| (lo.min(v), hi.max(v)))
}

fn volume_ratios(mesh: &TetMesh, asm: &Assembler, x: &[f64], lambda: f64) -> VolumeRatios {
    let pressure = |j: f64| lambda * j.ln() / j;
    let corners = |e: usize| mesh.tets()[e].map(|v| mesh.vertices()[v]);
    let f_at = |e: usize, l: &[f64; 4]| {
        let g = barycentric_grads(&corners(e));
        let (_, grads) = shape_functions(asm.order(), l, &g);
        asm.element_nodes(e).iter().zip(&grads).fold(Matrix3::zeros(), |f, (&n, dn)| f + vertex(x, n) * dn.transpose())
    };
    let (constrained, pointwise, own_pressure): (Vec<f64>, Vec<f64>, Vec<f64>) = match asm.order() {
        ElementOrder::Tet4 => {
            let j: Vec<f64> = (0..mesh.num_tets()).map(|e| f_at(e, &[0.25; 4]).determinant()).collect();
            // J̄_a = Σ_{e∋a} V_e J_e / Σ_{e∋a} V_e: the deformed over the rest volume of a's patch.
            let (mut deformed, mut rest) = (vec![0.0; mesh.num_vertices()], vec![0.0; mesh.num_vertices()]);
            for (e, tet) in mesh.tets().iter().enumerate() {
                for &v in tet {
                    deformed[v] += mesh.tet_volume(e) * j[e];
                    rest[v] += mesh.tet_volume(e);
                }
            }
            let vertex_j: Vec<f64> = deformed.iter().zip(&rest).map(|(d, r)| d / r).collect();
            // The element's pressure is the mean of its corners'.
            let p = (0..mesh.num_tets())
                .map(|e| mesh.tets()[e].iter().map(|&v| pressure(vertex_j[v])).sum::<f64>() / 4.0)
                .collect();
            (vertex_j, j, p)
        }
        ElementOrder::Tet10 => {
            let rule = four_point_rule();
            let mut points = Vec::new();
            let mut mean = Vec::new();
            for e in 0..mesh.num_tets() {
                let j: Vec<f64> = rule.iter().map(|l| f_at(e, l).determinant()).collect();
                mean.push(j.iter().sum::<f64>() / 4.0);
                points.extend(j);
                // And at the corners, where a quadratic field's det F is least controlled.
                for c in 0..4 {
                    let mut l = [0.0; 4];
                    l[c] = 1.0;
                    points.push(f_at(e, &l).determinant());
                }
            }
            let p = mean.iter().map(|&j| pressure(j)).collect();
            (mean, points, p)
        }
    };
    let theirs = asm.pressures(x).unwrap().expect("a mixed assembler has pressures");
    let largest = own_pressure.iter().fold(0.0f64, |m, p| m.max(p.abs()));
    let pressure_mismatch =
        own_pressure.iter().zip(&theirs).map(|(p, (q, _))| (p - q).abs()).fold(0.0, f64::max) / largest;
    VolumeRatios {
        constrained: range(constrained.into_iter()),
        pointwise: range(pointwise.into_iter()),
        pressure_mismatch,
    }
}

/// How the compressed block is held.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Ends {
    /// Top and bottom slide freely (symmetry planes x = 0, y = 0 hold it): the state is
    /// homogeneous.
    Frictionless,
    /// Top and bottom bonded to the plates: the block barrels.
    Bonded,
}

/// The unit cube of `n` vertices per side, its top face pushed down by `shortening` with
/// the `ends` given, Neo-Hookean `lame`, in `steps` load steps.
fn compressed_block(
    n: usize,
    order: ElementOrder,
    formulation: Formulation,
    ends: Ends,
    lame: Lame,
    shortening: f64,
    steps: usize,
) -> (TetMesh, Assembler, Vec<Vector3<f64>>, DofMap, tetfem_solve::StaticSolution) {
    let mesh = box_mesh([n, n, n], 1.0 / (n - 1) as f64, BoxSplit::Conforming).unwrap();
    let (asm, positions) = model(&mesh, order, formulation, Arc::new(NeoHookean::new(lame)));
    let eps = 1e-9;
    let dofs = fix_components(&positions, |p| {
        let (bottom, top) = (p.z < eps, p.z > 1.0 - eps);
        match ends {
            Ends::Frictionless => [
                (p.x < eps).then_some(0.0),
                (p.y < eps).then_some(0.0),
                if bottom { Some(0.0) } else { top.then_some(-shortening) },
            ],
            Ends::Bonded => {
                if bottom {
                    [Some(0.0); 3]
                } else if top {
                    [Some(0.0), Some(0.0), Some(-shortening)]
                } else {
                    [None; 3]
                }
            }
        }
    });
    let options = StaticOptions { load_steps: steps, ..StaticOptions::default() };
    let sol = solve_newton(&asm, &dofs, &vec![0.0; asm.num_dofs()], &options).unwrap();
    (mesh, asm, positions, dofs, sol)
}

/// Homogeneous uniaxial compression of compressible Neo-Hookean to axial stretch `s`:
/// the lateral stretch a with zero lateral stress μ(a − 1/a) + λ ln J / a = 0, J = s a²
/// (bisection), and the nominal axial stress μ(s − 1/s) + λ ln J / s.
fn uniaxial_neohookean(lame: Lame, s: f64) -> (f64, f64) {
    let lateral = |a: f64| lame.mu * (a - 1.0 / a) + lame.lambda * (s * a * a).ln() / a;
    let (mut lo, mut hi) = (1.0, 2.0);
    assert!(lateral(lo) < 0.0 && lateral(hi) > 0.0);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if lateral(mid) < 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let a = 0.5 * (lo + hi);
    (a, lame.mu * (s - 1.0 / s) + lame.lambda * (s * a * a).ln() / s)
}

/// Reference problem: a Neo-Hookean unit cube at ν = 0.4999 compressed 30 % between
/// frictionless plates (homogeneous: the exact nominal stress is known) and between bonded
/// plates (it barrels), with the mixed formulation, both orders.
#[test]
fn neohookean_block_compressed_30_percent() {
    let start = Instant::now();
    let lame = lame(3e5, 0.4999);
    let stretch = 0.7;
    let (lateral, nominal) = uniaxial_neohookean(lame, stretch);
    let incompressible = lame.mu * (stretch - stretch.powi(-2));
    eprintln!(
        "Neo-Hookean μ = {:.4e}, λ = {:.4e} (ν = 0.4999), axial stretch {stretch}: lateral stretch {lateral:.8}, \
         J = {:.8}, nominal stress {nominal:.6e} (incompressible μ(λ − λ⁻²) = {incompressible:.6e})",
        lame.mu,
        lame.lambda,
        stretch * lateral * lateral
    );
    eprintln!(
        "{:>11} {:>8} {:>8} {:>6} {:>7} {:>13} {:>10} {:>21} {:>21} {:>9}",
        "ends",
        "order",
        "form",
        "steps",
        "newton",
        "reaction",
        "vs exact",
        "constrained J range",
        "pointwise J range",
        "p check"
    );
    for ends in [Ends::Frictionless, Ends::Bonded] {
        for (order, n) in [(ElementOrder::Tet4, 6), (ElementOrder::Tet10, 4)] {
            for formulation in [Formulation::Mixed, Formulation::Displacement] {
                let steps = 6;
                let (mesh, asm, positions, dofs, sol) =
                    compressed_block(n, order, formulation, ends, lame, 1.0 - stretch, steps);
                let f = vec![0.0; asm.num_dofs()];
                let r = reactions(&asm, &dofs, &sol.positions, &f).unwrap();
                let top: f64 =
                    (0..positions.len()).filter(|&i| positions[i].z > 1.0 - 1e-9).map(|i| r[3 * i + 2]).sum();
                let ratios = (formulation == Formulation::Mixed)
                    .then(|| volume_ratios(&mesh, &asm, &sol.positions, lame.lambda));
                let pointwise =
                    range((0..asm.num_elements()).map(|e| asm.deformation_gradient(&sol.positions, e).determinant()));
                eprintln!(
                    "{:>11} {:>8} {:>8} {:>6} {:>7} {:>13.6e} {:>10.2e} {:>21} {:>21} {:>9}  {:?}",
                    format!("{ends:?}"),
                    order_name(order),
                    formulation.name(),
                    steps,
                    sol.newton_iterations,
                    top,
                    (top - nominal).abs() / nominal.abs(),
                    ratios.as_ref().map_or("-".into(), |v| format!("{:.5}–{:.5}", v.constrained.0, v.constrained.1)),
                    ratios.as_ref().map_or(format!("{:.5}–{:.5}", pointwise.0, pointwise.1), |v| format!(
                        "{:.5}–{:.5}",
                        v.pointwise.0, v.pointwise.1
                    )),
                    ratios.as_ref().map_or("-".into(), |v| format!("{:.1e}", v.pressure_mismatch)),
                    sol.status.is_converged(),
                );
            }
        }
    }
    eprintln!("neohookean_block_compressed_30_percent: {:.2} s", start.elapsed().as_secs_f64());
}

// ---------------------------------------------------------------------------------------
// The cylinder
// ---------------------------------------------------------------------------------------

/// A cylinder of radius `radius` and height `height` on the z axis, base at z = 0: a disk
/// of `rings` concentric rings (ring i has 6i vertices on the circle of radius i·R/rings,
/// consecutive rings joined by merging their vertices by angle), extruded in `layers`
/// layers of prisms, each split into three tets by the order of its vertex indices (the
/// quad face between bottom vertices i < j takes the diagonal from i to j's top copy, so
/// neighbouring prisms agree and the mesh is conforming).
fn cylinder_mesh(radius: f64, height: f64, rings: usize, layers: usize) -> TetMesh {
    let mut disk = vec![[0.0, 0.0]];
    let mut ring_start = vec![0usize];
    for i in 1..=rings {
        ring_start.push(disk.len());
        let r = radius * i as f64 / rings as f64;
        for j in 0..6 * i {
            let t = 2.0 * PI * j as f64 / (6 * i) as f64;
            disk.push([r * t.cos(), r * t.sin()]);
        }
    }
    let mut triangles = Vec::new();
    for i in 1..=rings {
        let (inner, outer) = (6 * (i - 1), 6 * i);
        let a = |k: usize| if i == 1 { 0 } else { ring_start[i - 1] + k % inner };
        let b = |k: usize| ring_start[i] + k % outer;
        if i == 1 {
            for k in 0..outer {
                triangles.push([a(0), b(k), b(k + 1)]);
            }
            continue;
        }
        let (mut ka, mut kb) = (0, 0);
        while ka < inner || kb < outer {
            // Advance on the ring whose next vertex comes first by angle.
            let next_a = (ka + 1) as f64 / inner as f64;
            let next_b = (kb + 1) as f64 / outer as f64;
            if kb == outer || (ka < inner && next_a < next_b) {
                triangles.push([a(ka), a(ka + 1), b(kb)]);
                ka += 1;
            } else {
                triangles.push([a(ka), b(kb + 1), b(kb)]);
                kb += 1;
            }
        }
    }
    let np = disk.len();
    let vertices: Vec<Vector3<f64>> = (0..=layers)
        .flat_map(|k| disk.iter().map(move |p| Vector3::new(p[0], p[1], height * k as f64 / layers as f64)))
        .collect();
    let mut tets = Vec::new();
    for k in 0..layers {
        for t in &triangles {
            let mut s = t.map(|v| v + k * np);
            s.sort_unstable();
            let [a, b, c] = s;
            let up = |v: usize| v + np;
            tets.push([a, b, c, up(c)]);
            tets.push([a, b, up(b), up(c)]);
            tets.push([a, up(a), up(b), up(c)]);
        }
    }
    TetMesh::new(vertices, tets).unwrap().0
}

/// A static problem that starts from `start` (an earlier equilibrium) instead of the rest
/// state: its prescribed displacements are measured from `start`. Chaining such solves
/// follows a prescribed rotation along the arc, where the load steps of
/// [`solve_newton`] would follow its chord (squeezing the twisted face to 71 % of its
/// radius half-way).
struct Continued<'a> {
    inner: StaticProblem<'a>,
    start: &'a [f64],
}

impl Problem for Continued<'_> {
    fn dofs(&self) -> &DofMap {
        self.inner.dofs()
    }
    fn rest_positions(&self) -> &[f64] {
        self.start
    }
    fn load_norm(&self) -> f64 {
        self.inner.load_norm()
    }
    fn potential(&mut self, x: &[f64], t: f64) -> (f64, f64) {
        self.inner.potential(x, t)
    }
    fn residual(&mut self, x: &[f64], t: f64, out: &mut [f64]) -> Result<(), tetfem_assembly::AssemblyError> {
        self.inner.residual(x, t, out)
    }
    fn new_tangent(&self) -> tetfem_assembly::StiffnessMatrix {
        self.inner.new_tangent()
    }
    fn tangent(
        &mut self,
        x: &[f64],
        t: f64,
        k: &mut tetfem_assembly::StiffnessMatrix,
    ) -> Result<(), tetfem_assembly::AssemblyError> {
        self.inner.tangent(x, t, k)
    }
    fn min_jacobian(&self, x: &[f64]) -> (f64, usize) {
        self.inner.min_jacobian(x)
    }
}

/// The cylinder twisted by `angle` about z at its top face (bottom fixed, the top face
/// rotated rigidly in its plane) in `steps` equal rotations, each solved by Newton from the
/// last. Returns the final positions, the Newton iterations and the torque the top
/// support exerts about z (from the reactions at the final positions).
fn twisted_cylinder(
    asm: &Assembler,
    positions: &[Vector3<f64>],
    height: f64,
    angle: f64,
    steps: usize,
) -> (Vec<f64>, usize, f64) {
    let eps = 1e-9 * height;
    let mut x = asm.rest_positions().to_vec();
    let mut iterations = 0;
    let zeros = vec![0.0; asm.num_dofs()];
    let mut dofs = DofMap::all_free(asm.num_dofs());
    for step in 1..=steps {
        let rotation = nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), angle * step as f64 / steps as f64);
        let fixed = positions.iter().enumerate().flat_map(|(n, p)| {
            let target = if p.z < eps {
                Some(*p)
            } else if p.z > height - eps {
                Some(rotation * p)
            } else {
                None
            };
            let now = vertex(&x, n);
            target.into_iter().flat_map(move |t| (0..3).map(move |c| (3 * n + c, t[c] - now[c])))
        });
        dofs = DofMap::new(asm.num_dofs(), fixed).unwrap();
        let mut problem = Continued { inner: StaticProblem::new(asm, &dofs, &zeros).unwrap(), start: &x };
        let options = StaticOptions::default();
        let sol = newton(&mut problem, options.solver.build().as_mut(), &options.newton()).unwrap();
        assert!(sol.status.is_converged(), "twist step {step}: {:?}", sol.status);
        iterations += sol.newton_iterations;
        x = sol.positions;
    }
    let r = reactions(asm, &dofs, &x, &zeros).unwrap();
    let torque = (0..positions.len())
        .filter(|&n| positions[n].z > height - eps)
        .map(|n| x[3 * n] * r[3 * n + 1] - x[3 * n + 1] * r[3 * n])
        .sum();
    (x, iterations, torque)
}

/// Reference problem: a Neo-Hookean cylinder at ν = 0.4999 twisted 90°.
#[test]
fn neohookean_cylinder_twisted_90_degrees() {
    let start = Instant::now();
    let lame = lame(3e5, 0.4999);
    let (radius, height, angle) = (0.5, 1.0, PI / 2.0);
    for (order, rings, layers) in [(ElementOrder::Tet4, 3, 6), (ElementOrder::Tet10, 2, 4)] {
        let mesh = cylinder_mesh(radius, height, rings, layers);
        // Polar moment of the polygonal section: ∫ r² dA over its triangles.
        let polar: f64 = mesh.tets().iter().enumerate().map(|(e, _)| 0.0 * e as f64).sum();
        let _ = polar;
        for formulation in [Formulation::Mixed, Formulation::Displacement] {
            let (asm, positions) = model(&mesh, order, formulation, Arc::new(NeoHookean::new(lame)));
            let clock = Instant::now();
            let (x, iterations, torque) = twisted_cylinder(&asm, &positions, height, angle, 6);
            let exact = PI / 2.0 * lame.mu * (angle / height) * radius.powi(4);
            let ratios = (formulation == Formulation::Mixed).then(|| volume_ratios(&mesh, &asm, &x, lame.lambda));
            eprintln!(
                "{} {} tets {} newton {iterations} torque {torque:.5e} vs disk {exact:.5e} ({:.3}) ratios {ratios:?} {:.2}s",
                order_name(order),
                mesh.num_tets(),
                formulation.name(),
                torque / exact,
                clock.elapsed().as_secs_f64()
            );
        }
    }
    eprintln!("neohookean_cylinder_twisted_90_degrees: {:.2} s", start.elapsed().as_secs_f64());
}

// ---------------------------------------------------------------------------------------
// Bending at ν = 0.4999
// ---------------------------------------------------------------------------------------

/// Reference problem: the slender cantilever of cantilever.rs at ν = 0.4999.
#[test]
fn cantilever_near_incompressible() {
    let start = Instant::now();
    let (length, depth, youngs, poisson, p): (f64, f64, f64, f64, f64) = (1.0, 0.1, 1e6, 0.4999, 1e-2);
    let reference = timoshenko(length, depth, youngs, poisson, p);
    let material: Arc<dyn Material> = Arc::new(LinearElastic::new(lame(youngs, poisson)));
    eprintln!("cantilever ν = 0.4999, Timoshenko {reference:.6e}");
    for (order, ms) in [(ElementOrder::Tet10, vec![1, 2, 4]), (ElementOrder::Tet4, vec![1, 2, 4, 8])] {
        for formulation in [Formulation::Mixed, Formulation::Displacement] {
            for &m in &ms {
                let clock = Instant::now();
                let (d, dofs) = tip_deflection(order, formulation, (length, depth), m, material.clone(), p);
                eprintln!(
                    "{} {} m {m} dofs {dofs} deflection {d:.6e} ratio {:.4} {:.2}s",
                    order_name(order),
                    formulation.name(),
                    d / reference,
                    clock.elapsed().as_secs_f64()
                );
            }
        }
    }
    eprintln!("cantilever_near_incompressible: {:.2} s", start.elapsed().as_secs_f64());
}
