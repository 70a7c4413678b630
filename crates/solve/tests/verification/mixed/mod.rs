//! The mixed (locking-free) formulations near incompressibility (ν up to 0.4999),
//! against the displacement formulation: a divergence-free manufactured solution, a
//! Neo-Hookean block compressed 30 %, a cylinder twisted 90°, and a bending-dominated
//! cantilever; with what each formulation costs.
//!
//! Where a target of issue 11 is not met, the test says so next to its assertion, asserts
//! what is measured instead (with the room it leaves) and why we believe the element
//! behaves so. The numbers are printed by
//! `cargo test -p tetfem-solve --test tests verification::mixed -- --nocapture`.

mod bending;
mod finite_strain;

use super::cantilever::{timoshenko, tip_deflection};
use super::manufactured::{
    fd_body_force, linear_body_force, linear_stress, manufactured_cases, sine, unit_cube, Case, Level, SineField,
    SineTerm, COS,
};
use super::*;
use std::f64::consts::PI;
use std::time::Instant;
use tetfem_assembly::{reactions, Formulation};
use tetfem_material::{Compressibility, LinearElastic, MooneyRivlin, NeoHookean};
use tetfem_mesh::{box_mesh, BoxSplit};
use tetfem_solve::{solve_newton, StaticOptions, StaticSolution};

fn order_name(order: ElementOrder) -> &'static str {
    match order {
        ElementOrder::Tet4 => "4-node",
        ElementOrder::Tet10 => "10-node",
    }
}

/// (min, max) of `values`.
fn range(values: impl IntoIterator<Item = f64>) -> (f64, f64) {
    values.into_iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| (lo.min(v), hi.max(v)))
}

fn show_range((lo, hi): (f64, f64)) -> String {
    if lo > hi {
        "-".into()
    } else {
        format!("{lo:.5}–{hi:.5}")
    }
}

/// Largest |J − 1| over a range of J.
fn off_one((lo, hi): (f64, f64)) -> f64 {
    (1.0 - lo).max(hi - 1.0)
}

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

/// curl A of a vector potential whose components are sums of sine terms: again such a
/// field, and divergence-free identically.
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

/// φ·c as a vector potential, for φ a sum of sine terms and a constant vector c.
fn potential(phi: &[SineTerm], c: [f64; 3]) -> SineField {
    let scaled = |s: f64| phi.iter().map(|t| SineTerm { amp: t.amp * s, ..*t }).collect();
    SineField { components: [scaled(c[0]), scaled(c[1]), scaled(c[2])] }
}

/// u* = curl(φ c) = ∇φ × c with φ = (0.02/π) Π sin²(πX_i) (written as Π (1 − cos 2πX_i)/2,
/// eight sine terms) and c = (1, −0.4, 0.6): φ and ∇φ vanish on the cube's faces, so u* = 0
/// on the boundary. The field 4-node tets lock on: with the boundary held, only a
/// divergence-free interior field can move, and their discretely divergence-free fields
/// cannot approximate it.
fn clamped_field() -> SineField {
    let mut phi = Vec::new();
    for m in 0..8usize {
        let (mut k, mut amp) = ([0.0; 3], 0.02 / PI);
        for (i, k) in k.iter_mut().enumerate() {
            if m >> i & 1 == 1 {
                *k = 2.0 * PI;
                amp *= -0.5;
            } else {
                amp *= 0.5;
            }
        }
        phi.push(sine(amp, k, [COS; 3]));
    }
    curl(&potential(&phi, [1.0, -0.4, 0.6]))
}

/// u* = curl(φ c) with φ = (0.01/π) sin πX sin πY sin πZ, c = (1, −0.5, 0.7): tangential to
/// the faces (u*·n = 0), of lower frequency than [`clamped_field`] (its rates are
/// asymptotic on meshes where the clamped field's are not yet for 10-node tets).
fn sliding_field() -> SineField {
    curl(&potential(&[sine(0.01 / PI, [PI; 3], [0.0; 3])], [1.0, -0.5, 0.7]))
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

/// Checks that `field` is divergence-free and that −μΔu* is its body force at every ν of
/// [`POISSON`], against central differences of σ(∇u*).
fn check_divergence_free(name: &str, field: &SineField) {
    let (mut div, mut grad_div, mut fd) = (0.0f64, 0.0f64, 0.0f64);
    for x in sample_points() {
        let g = field.grad(&x);
        div = div.max(g.trace().abs() / g.norm());
        let laplacian = Vector3::from_fn(|c, _| field.hessian(c, &x).trace());
        // ∇(div u*) from the Hessians: linear_body_force with λ + μ = 1, μ = 0.
        let gd = -linear_body_force(field, Lame { lambda: 1.0, mu: 0.0 }, &x);
        grad_div = grad_div.max(gd.norm() / laplacian.norm());
        for poisson in POISSON {
            let lame = lame(1.0, poisson);
            let b = divergence_free_body_force(field, lame.mu, &x);
            let d = fd_body_force(field, &x, 1e-4, |g| linear_stress(g, lame));
            fd = fd.max((b - d).norm() / b.norm());
        }
    }
    eprintln!(
        "{name} field: max |div u*|/|∇u*| {div:.1e}, max |∇ div u*|/|Δu*| {grad_div:.1e}, \
         −μΔu* vs central differences of σ(∇u*) {fd:.1e}"
    );
    // div u* and ∇(div u*) are sums of analytically cancelling terms of the size of |∇u*|
    // (|Δu*|): they vanish to the roundoff of a few terms, far below 1e-13, while a sign or
    // phase slip in the curl would leave them of order 1.
    assert!(div < 1e-13, "{name}: div u* = {div:e} relative");
    assert!(grad_div < 1e-13, "{name}: ∇ div u* = {grad_div:e} relative");
    // As in manufactured_solution_linear: the O(δ²) truncation (δ = 1e-4) and the roundoff
    // λ ε |∇u*|/δ of the λ tr ε term stay below 1e-6; a missing (λ + μ)∇(div u) would not.
    assert!(fd < 1e-6, "{name}: body force off its central differences by {fd:e}");
}

/// One manufactured study: a field at one ν with one formulation.
struct Study {
    field: &'static str,
    poisson: f64,
    formulation: Formulation,
    levels: Vec<Level>,
}

/// The manufactured problem of `field` (named `name`) at each ν of `poissons`, with both
/// formulations, on the unit cubes of `sides` vertices per side: one load, −Δu*'s, scaled
/// by each ν's μ.
fn run_studies(
    name: &'static str,
    field: &SineField,
    order: ElementOrder,
    sides: &[usize],
    poissons: &[f64],
) -> Vec<Study> {
    let mut cases = Vec::new();
    let mut keys = Vec::new();
    for &poisson in poissons {
        let lame = lame(1.0, poisson);
        for formulation in Formulation::ALL {
            if !formulation.on_linear_tets() && order == ElementOrder::Tet4 {
                continue;
            }
            cases.push(Case { formulation, material: Arc::new(LinearElastic::new(lame)), load_scale: lame.mu });
            keys.push((poisson, formulation));
        }
    }
    let body = |x: &Vector3<f64>| divergence_free_body_force(field, 1.0, x);
    let levels = manufactured_cases(sides, unit_cube, order, field, body, None, &cases);
    keys.into_iter()
        .zip(levels)
        .map(|((poisson, formulation), levels)| Study { field: name, poisson, formulation, levels })
        .collect()
}

/// The levels of `field` at `poisson` with `formulation`.
fn study<'a>(studies: &'a [Study], field: &str, poisson: f64, formulation: Formulation) -> &'a [Level] {
    &studies
        .iter()
        .find(|s| s.field == field && s.poisson == poisson && s.formulation == formulation)
        .expect("study run")
        .levels
}

/// Prints the error table of `studies`: per level the errors, rates, the relative H1
/// error, its ratio to the same formulation's at ν = 0.3, and the largest pressure of a
/// mixed formulation over the stress scale μ|u*|_H1 (the exact pressure is zero).
fn print_errors(order: ElementOrder, studies: &[Study]) {
    eprintln!("divergence-free manufactured solution, linear elasticity, E = 1, {} tets:", order_name(order));
    eprintln!(
        "{:>8} {:>7} {:>8} {:>13} {:>3} {:>6} {:>10} {:>6} {:>10} {:>6} {:>9} {:>7} {:>9}",
        "field",
        "ν",
        "order",
        "formulation",
        "n",
        "free",
        "L2 error",
        "rate",
        "H1 error",
        "rate",
        "rel. H1",
        "÷ν=0.3",
        "max|p|/σ"
    );
    for s in studies {
        let base = study(studies, s.field, 0.3, s.formulation);
        for (i, l) in s.levels.iter().enumerate() {
            let rates = (i > 0).then(|| {
                let p = &s.levels[i - 1];
                (rate(p.l2, l.l2, p.h, l.h), rate(p.h1, l.h1, p.h, l.h))
            });
            let show = |r: Option<f64>| r.map_or("-".to_string(), |r| format!("{r:.3}"));
            let mu = lame(1.0, s.poisson).mu;
            eprintln!(
                "{:>8} {:>7} {:>8} {:>13} {:>3} {:>6} {:>10.4e} {:>6} {:>10.4e} {:>6} {:>9.3e} {:>7.3} {:>9}",
                s.field,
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
                l.h1 / base[i].h1,
                l.max_pressure.map_or("-".into(), |p| format!("{:.2e}", p / (mu * l.h1_exact)))
            );
        }
    }
}

/// Prints the cost of both formulations on `field` at ν = 0.4999, and for each mixed level
/// the coarsest displacement level at least as accurate.
fn print_cost(order: ElementOrder, studies: &[Study], field: &str) {
    let nu = *POISSON.last().unwrap();
    eprintln!(
        "cost at ν = {nu}, {field} field, {} tets (time: assembler and linear solve, not asserted):",
        order_name(order)
    );
    eprintln!(
        "{:>13} {:>3} {:>6} {:>10} {:>10} {:>8} {:>9}",
        "formulation", "n", "free", "nnz(K_ff)", "factor", "time s", "rel. H1"
    );
    for formulation in [Formulation::Displacement, Formulation::Mixed] {
        for l in study(studies, field, nu, formulation) {
            eprintln!(
                "{:>13} {:>3} {:>6} {:>10} {:>10} {:>8.3} {:>9.3e}",
                formulation.name(),
                l.n,
                l.free_dofs,
                l.nnz,
                l.factor,
                l.seconds,
                l.h1 / l.h1_exact
            );
        }
    }
    let displacement = study(studies, field, nu, Formulation::Displacement);
    for m in study(studies, field, nu, Formulation::Mixed) {
        match displacement.iter().find(|d| d.h1 <= m.h1) {
            Some(d) => eprintln!(
                "equal accuracy: mixed n = {} (H1 {:.3e}, {} free, nnz {}) ~ displacement n = {} (H1 {:.3e}, {} free, \
                 nnz {})",
                m.n, m.h1, m.free_dofs, m.nnz, d.n, d.h1, d.free_dofs, d.nnz
            ),
            None => {
                let d = displacement.last().unwrap();
                eprintln!(
                    "equal accuracy: mixed n = {} (H1 {:.3e}, {} free, nnz {}): no displacement level reaches it \
                     (finest n = {}: H1 {:.3e}, {} free, nnz {})",
                    m.n, m.h1, m.free_dofs, m.nnz, d.n, d.h1, d.free_dofs, d.nnz
                )
            }
        }
    }
}

/// The H1 error at ν = 0.4999 over that at ν = 0.3, per level.
fn locking_ratios(studies: &[Study], field: &str, formulation: Formulation) -> Vec<f64> {
    let soft = study(studies, field, 0.3, formulation);
    let hard = study(studies, field, 0.4999, formulation);
    soft.iter().zip(hard).map(|(a, b)| b.h1 / a.h1).collect()
}

/// (L2, H1) rates between the last two levels.
fn last_rates(levels: &[Level]) -> (f64, f64) {
    let (p, l) = (&levels[levels.len() - 2], &levels[levels.len() - 1]);
    (rate(p.l2, l.l2, p.h, l.h), rate(p.h1, l.h1, p.h, l.h))
}

/// Reference problem: divergence-free manufactured solutions on the unit cube, u* prescribed
/// on the whole boundary, body force −μΔu* (the exact pressure λ div u* is zero at every ν),
/// 4-node tets at ν = 0.3 … 0.4999 with both formulations.
#[test]
fn divergence_free_manufactured_solution_linear_elements() {
    let start = Instant::now();
    let field = clamped_field();
    check_divergence_free("clamped", &field);
    let studies = run_studies("clamped", &field, ElementOrder::Tet4, &[5, 9, 17], &POISSON);
    print_errors(ElementOrder::Tet4, &studies);
    print_cost(ElementOrder::Tet4, &studies, "clamped");
    let mixed = locking_ratios(&studies, "clamped", Formulation::Mixed);
    let displacement = locking_ratios(&studies, "clamped", Formulation::Displacement);
    eprintln!("H1 error at ν = 0.4999 ÷ at ν = 0.3, n = 5, 9, 17: displacement {displacement:.3?}, mixed {mixed:.3?}");
    // The locking the mixed formulation removes: plain 4-node tets keep almost none of
    // their accuracy (relative H1 error near 1), and lose more the finer the mesh; the
    // issue measured about 5× at the finest level, 3× leaves room below that.
    assert!(displacement.windows(2).all(|w| w[1] > w[0]), "displacement: {displacement:?}");
    assert!(*displacement.last().unwrap() > 3.0, "displacement 4-node tets do not lock: {displacement:?}");
    // Issue 11's target: 1.5× on every mesh. Measured 1.000×, 1.037×, 1.047× at n = 5, 9,
    // 17, the largest pressure (exactly zero) at most 0.9 of the stress scale. With a
    // volume at every vertex, boundary ones included, it was 1.345×, 1.609×, 1.502× and
    // the pressures up to 8 times the stress scale: each boundary vertex's volume pinned
    // the free vertices beneath it to the prescribed ones. Asserted: the target, and
    // within 1.1×.
    assert!(mixed.iter().all(|&r| r <= 1.1), "mixed 4-node tets lock: {mixed:?}");
    let (l2_rate, h1_rate) = last_rates(study(&studies, "clamped", 0.4999, Formulation::Mixed));
    // P1 rates 2 and 1, thresholds 0.9× as in manufactured.rs.
    assert!(l2_rate >= 1.8, "L2 rate {l2_rate}");
    assert!(h1_rate >= 0.9, "H1 rate {h1_rate}");
    eprintln!("divergence_free_manufactured_solution_linear_elements: {:.2} s", start.elapsed().as_secs_f64());
}

/// Reference problem: the divergence-free manufactured solutions with 10-node tets (P2–P0
/// mean dilatation for `mixed`; the linear pressure with its bubble, whose share of the
/// body force goes to its interior DOFs, for `linear_pressure`).
#[test]
fn divergence_free_manufactured_solution_quadratic_elements() {
    let start = Instant::now();
    let clamped = clamped_field();
    let sliding = sliding_field();
    check_divergence_free("clamped", &clamped);
    check_divergence_free("sliding", &sliding);
    let mut studies = run_studies("clamped", &clamped, ElementOrder::Tet10, &[3, 5, 9], &POISSON);
    studies.extend(run_studies("sliding", &sliding, ElementOrder::Tet10, &[3, 5, 9], &[0.3, 0.4999]));
    print_errors(ElementOrder::Tet10, &studies);
    print_cost(ElementOrder::Tet10, &studies, "clamped");
    let mixed = locking_ratios(&studies, "clamped", Formulation::Mixed);
    let linear = locking_ratios(&studies, "clamped", Formulation::LinearPressure);
    let continuous = locking_ratios(&studies, "clamped", Formulation::ContinuousPressure);
    let displacement = locking_ratios(&studies, "clamped", Formulation::Displacement);
    eprintln!(
        "H1 error at ν = 0.4999 ÷ at ν = 0.3, n = 3, 5, 9: displacement {displacement:.3?}, mixed {mixed:.3?}, \
         linear pressure {linear:.3?}, continuous pressure {continuous:.3?}"
    );
    // The target, on every mesh, for both locking-free 10-node formulations.
    assert!(mixed.iter().all(|&r| r <= 1.5), "mixed 10-node tets lock: {mixed:?}");
    assert!(linear.iter().all(|&r| r <= 1.5), "linear-pressure 10-node tets lock: {linear:?}");
    assert!(continuous.iter().all(|&r| r <= 1.5), "continuous-pressure 10-node tets lock: {continuous:?}");
    // Plain 10-node tets lock mildly (the words): about 2.7× on the finest mesh;
    // 2× leaves room below that.
    assert!(*displacement.last().unwrap() > 2.0, "displacement 10-node tets: {displacement:?}");
    // Rates on the sliding field: on the clamped one (frequency 2π) n = 5 → 9 is not yet
    // asymptotic for any formulation, ν = 0.3 included (H1 1.46; 1.96 from n = 9 to 17,
    // measured once, too slow for the suite). P2 rates 3 and 2, thresholds 0.9×.
    // The linear pressure's rates need the bubbles' share of the body force: without it
    // they fell to 2.5 and 1.4 here.
    for formulation in [Formulation::Mixed, Formulation::LinearPressure, Formulation::ContinuousPressure] {
        let (l2_rate, h1_rate) = last_rates(study(&studies, "sliding", 0.4999, formulation));
        assert!(l2_rate >= 2.7, "{formulation:?}: L2 rate {l2_rate}");
        assert!(h1_rate >= 1.8, "{formulation:?}: H1 rate {h1_rate}");
    }
    eprintln!("divergence_free_manufactured_solution_quadratic_elements: {:.2} s", start.elapsed().as_secs_f64());
}
