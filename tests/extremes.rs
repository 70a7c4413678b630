//! Issue 12's extremes, end to end: a Neo-Hookean cube compressed by 50 %, stretched to
//! three times its length and sheared by γ = 1 in one requested load step, for Poisson's
//! ratios from −0.9 to 0.4999, against the exact homogeneous solutions (helpers shared
//! with `scale_invariance` and `slivers`).
//!
//! `cargo test -p tetfem-cli --test tests extremes -- --nocapture --test-threads 1` prints
//! each case's row of the table: name, ν, outcome, load factor reached, Newton iterations,
//! load steps attempted, cutbacks, the run's wall time (s) and the largest error against
//! the exact field, relative to the motion.

use crate::common::{out_dir, tetfem_in};
use serde_json::Value;
use std::path::PathBuf;
use std::process::Output;

/// Vertices along each edge of the cube (4 × 4 × 4 cells, 320 tets).
const N: usize = 5;
/// Cell size; the cube is 1 m across.
const H: f64 = 0.25;
const L: f64 = (N - 1) as f64 * H;
const YOUNGS: f64 = 1e6;

/// One finished `tetfem run`.
pub struct Run {
    pub output: Output,
    /// The results folder.
    pub res: PathBuf,
    /// `summary.json`, or `summary.partial.json` when the run stopped short.
    pub summary: Value,
    /// Whether the summary read was the partial one.
    pub partial: bool,
}

impl Run {
    pub fn stderr(&self) -> String {
        String::from_utf8_lossy(&self.output.stderr).into_owned()
    }

    pub fn analysis(&self) -> &Value {
        &self.summary["analyses"][0]
    }

    /// Rest positions and displacements of every node, from `result.vtu` (or its
    /// partial form).
    pub fn displacements(&self) -> (Vec<[f64; 3]>, Vec<f64>) {
        let name = if self.partial { "result.partial.vtu" } else { "result.vtu" };
        let m = tetfem_io::read_vtu(self.res.join(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
        let u = m.point_data.iter().find(|a| a.name == "displacement").expect("displacement array").values.clone();
        (m.points, u)
    }
}

/// Writes `scene` into a fresh folder and runs it (with its log on stderr).
pub fn run_scene(group: &str, name: &str, scene: &str) -> Run {
    let dir = out_dir(group, name);
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("scene.toml"), scene).unwrap();
    let output = tetfem_in(&["run", "scene.toml", "--out", "res"], &dir);
    let res = dir.join("res");
    let (file, partial) =
        if res.join("summary.json").exists() { ("summary.json", false) } else { ("summary.partial.json", true) };
    let text = std::fs::read_to_string(res.join(file)).unwrap_or_else(|e| {
        panic!("{name}: no {file} ({e}); exit {:?}: {}", output.status.code(), String::from_utf8_lossy(&output.stderr))
    });
    Run { output, res, summary: serde_json::from_str(&text).unwrap(), partial }
}

/// μ and λ from E and ν.
pub fn lame(youngs: f64, nu: f64) -> (f64, f64) {
    (youngs / (2.0 * (1.0 + nu)), youngs * nu / ((1.0 + nu) * (1.0 - 2.0 * nu)))
}

/// The lateral stretch b of a Neo-Hookean bar in uniaxial stress at axial stretch `a`:
/// P₂₂ = μ(b − 1/b) + λ ln(a b²)/b = 0, i.e. g(s) = μ(s − 1) + λ ln(a s) = 0 with s = b²,
/// solved by bisection on the branch through (a, s) = (1, 1). There g′(s) = μ + λ/s > 0
/// (for λ ≥ 0 everywhere, for λ < 0 above s_c = −λ/μ, which is below 1 since μ + λ > 0
/// for every ν in (−1, ½)), so the root is unique on it; `None` when the branch has none:
/// for λ < 0, g(s_c) > 0, a compression past the fold of the homogeneous path.
pub fn lateral_stretch(a: f64, mu: f64, lambda: f64) -> Option<f64> {
    let g = |s: f64| mu * (s - 1.0) + lambda * (a * s).ln();
    let mut lo = if lambda < 0.0 { -lambda / mu } else { f64::MIN_POSITIVE };
    if g(lo) > 0.0 {
        return None;
    }
    let mut hi = 1.0;
    while g(hi) <= 0.0 {
        hi *= 2.0;
    }
    for _ in 0..2000 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if g(mid) <= 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Some((0.5 * (lo + hi)).sqrt())
}

/// The axial stretch at the fold of the homogeneous uniaxial-stress path of a material
/// with λ < 0: where g's minimum over s, at s_c = −λ/μ, is zero: ln(a s_c) = μ(1 − s_c)/λ.
fn fold_stretch(mu: f64, lambda: f64) -> f64 {
    let s_c = -lambda / mu;
    (mu * (1.0 - s_c) / lambda).exp() / s_c
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Motion {
    /// The top face moved down by half the height (axial stretch ½).
    Compression,
    /// The top face moved up by twice the height (axial stretch 3).
    Stretch,
    /// Every boundary node on x = X + γ Y e₁, γ = 1.
    Shear,
}

impl Motion {
    /// The axial stretch (compression and stretch) or γ (shear).
    fn amount(self) -> f64 {
        match self {
            Motion::Compression => 0.5,
            Motion::Stretch => 3.0,
            Motion::Shear => 1.0,
        }
    }

    /// The largest prescribed displacement, in metres: the scale errors are measured on.
    fn size(self) -> f64 {
        match self {
            Motion::Shear => self.amount() * L,
            _ => (self.amount() - 1.0).abs() * L,
        }
    }
}

/// The cube scene: rollers on x = 0, y = 0, z = 0 and the top's normal displacement
/// prescribed (uniaxial stress), or every boundary node on the shear map.
fn cube_scene(nu: f64, motion: Motion) -> String {
    let mut s = format!(
        "[mesh]\nbox = {{ vertices = [{N}, {N}, {N}], spacing = {H} }}\n\n[[material]]\nmodel = \"neohookean\"\n\
         youngs = {YOUNGS:e}\npoisson = {nu}\n\n"
    );
    match motion {
        Motion::Compression | Motion::Stretch => {
            let dz = (motion.amount() - 1.0) * L;
            for (name, side, c) in [("x0", "x_min", "x"), ("y0", "y_min", "y"), ("z0", "z_min", "z")] {
                s += &format!("[selection.{name}]\nside = \"{side}\"\n[[fix]]\nselection = \"{name}\"\ncomponents = [\"{c}\"]\n\n");
            }
            s += &format!(
                "[selection.top]\nside = \"z_max\"\n[[fix]]\nselection = \"top\"\ncomponents = [\"z\"]\n\
                 displacement = [0, 0, {dz}]\n\n"
            );
        }
        Motion::Shear => {
            // Vertex (i, j, k) of the box is number i·N² + j·N + k; one fix per layer
            // y = j·H, all of whose boundary nodes move by γ·y along x.
            let last = N - 1;
            for j in 0..N {
                let nodes: Vec<String> = (0..N)
                    .flat_map(|i| (0..N).map(move |k| (i, k)))
                    .filter(|&(i, k)| j == 0 || j == last || i == 0 || i == last || k == 0 || k == last)
                    .map(|(i, k)| (i * N * N + j * N + k).to_string())
                    .collect();
                s += &format!(
                    "[selection.layer{j}]\nnodes = [{}]\n[[fix]]\nselection = \"layer{j}\"\ndisplacement = [{}, 0, 0]\n\n",
                    nodes.join(", "),
                    motion.amount() * j as f64 * H
                );
            }
        }
    }
    s + "[analysis]\nmodel = \"nonlinear\"\nload_steps = 1\n\n[output]\npicture = false\n"
}

/// The exact displacement at rest point `p` under `motion` at the load factor `t`:
/// homogeneous, with the lateral stretch from [`lateral_stretch`]; `None` past a fold.
fn exact_displacement(p: [f64; 3], motion: Motion, t: f64, mu: f64, lambda: f64) -> Option<[f64; 3]> {
    match motion {
        Motion::Shear => Some([t * motion.amount() * p[1], 0.0, 0.0]),
        _ => {
            let a = 1.0 + t * (motion.amount() - 1.0);
            let b = lateral_stretch(a, mu, lambda)?;
            Some([(b - 1.0) * p[0], (b - 1.0) * p[1], (a - 1.0) * p[2]])
        }
    }
}

/// The largest error of the run's displacements against the exact field at the load
/// factor the run reached, relative to the motion asked for.
fn max_error(run: &Run, motion: Motion, t: f64, mu: f64, lambda: f64) -> f64 {
    let (points, u) = run.displacements();
    assert_eq!(points.len(), N * N * N);
    let mut worst = 0.0f64;
    for (v, p) in points.iter().enumerate() {
        let exact = exact_displacement(*p, motion, t, mu, lambda).expect("a state the run reached exists");
        for c in 0..3 {
            let e = (u[3 * v + c] - exact[c]).abs();
            assert!(e.is_finite(), "node {v} component {c}: u = {}", u[3 * v + c]);
            worst = worst.max(e);
        }
    }
    worst / motion.size()
}

pub fn num(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

/// Whether the tangent of the cube (its mesh and its rollers, the top's normal DOFs held)
/// at the exact uniaxial-stress state of axial stretch `a` is positive definite: a dense
/// Cholesky factorization of the free DOFs' block, independent of Newton and its solver.
fn homogeneous_state_is_stable(a: f64, mu: f64, lambda: f64) -> bool {
    let mesh = tetfem_mesh::box_mesh([N; 3], H, tetfem_mesh::BoxSplit::Conforming).unwrap();
    let lame = tetfem_material::Lame { mu, lambda };
    let asm = tetfem_assembly::Assembler::new(&mesh, std::sync::Arc::new(tetfem_material::NeoHookean::new(lame)));
    let x0 = asm.rest_positions().to_vec();
    let held = |d: usize| x0[d] == 0.0 || (d % 3 == 2 && x0[d] == L);
    let dofs = tetfem_assembly::DofMap::new(x0.len(), (0..x0.len()).filter(|&d| held(d)).map(|d| (d, 0.0))).unwrap();
    let b = lateral_stretch(a, mu, lambda).expect("a state on the branch");
    let x: Vec<f64> = x0.iter().enumerate().map(|(d, &p)| p * if d % 3 == 2 { a } else { b }).collect();
    let mut k = asm.new_stiffness();
    asm.stiffness(&x, &mut k).unwrap();
    let reduced = tetfem_assembly::ReducedMatrix::new(&k, &dofs);
    let k = reduced.as_csmat();
    let mut dense = nalgebra::DMatrix::<f64>::zeros(k.rows(), k.cols());
    for (&v, (i, j)) in k.iter() {
        dense[(i, j)] = v;
    }
    dense.cholesky().is_some()
}

/// The load factor where the homogeneous compression of the cube stops being stable: the
/// first zero eigenvalue of the tangent along the exact path (by bisection on
/// [`homogeneous_state_is_stable`]), or the fold of the path where that comes first.
fn critical_load_factor(motion: Motion, mu: f64, lambda: f64) -> f64 {
    let stretch = |t: f64| 1.0 + t * (motion.amount() - 1.0);
    let fold = (1.0 - fold_stretch(mu, lambda)) / (1.0 - motion.amount());
    let (mut lo, mut hi) = (0.0, fold * (1.0 - 1e-9));
    if homogeneous_state_is_stable(stretch(hi), mu, lambda) {
        return fold;
    }
    while hi - lo > 1e-7 {
        let mid = 0.5 * (lo + hi);
        if homogeneous_state_is_stable(stretch(mid), mu, lambda) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    lo
}

/// One case of the matrix: converges to the exact homogeneous solution, or, where the
/// homogeneous path stops being stable before the full motion (ν = −0.9 in compression),
/// stops with exit 2 just short of that point, its partial state still the exact one.
fn extreme_case(name: &str, nu: f64, motion: Motion) {
    let run = run_scene("extremes", name, &cube_scene(nu, motion));
    let (mu, lambda) = lame(YOUNGS, nu);
    let a = run.analysis();
    let steps = a["load_steps_attempted"].as_array().expect("load_steps_attempted");
    let cutbacks = steps.iter().filter(|s| !s["failure"].is_null()).count();
    let reached = num(&a["load_factor_reached"]);
    // The homogeneous uniaxial path ends at a fold only for λ < 0 (ν = −0.9 in
    // compression); with λ ≥ 0 the branch of the lateral stretch has no end. Shear keeps
    // J = 1, where the incremental moduli are strongly elliptic for every ν
    // (a·A(a⊗N)·N = μ|a|²|N|² + (μ + λ)(N·F⁻¹a)², μ + λ > 0), and every boundary node is
    // held, so it stays stable. The end states of the uniaxial runs are checked stable
    // below.
    let unstable = match motion {
        Motion::Shear => false,
        _ => lateral_stretch(motion.amount(), mu, lambda).is_none(),
    };
    let error = max_error(&run, motion, reached, mu, lambda);
    eprintln!(
        "| {name:<54} | {nu:>7} | {:>9} | {:>8.6} | {:>4} | {:>3} | {:>3} | {:>7.3} | {error:>8.1e} |",
        if run.partial { "exit 2" } else { "converged" },
        reached,
        num(&a["newton_iterations"]),
        steps.len(),
        cutbacks,
        num(&run.summary["wall_time_s"]["total"]),
    );
    if unstable {
        let fold = (1.0 - fold_stretch(mu, lambda)) / (1.0 - motion.amount());
        let critical = critical_load_factor(motion, mu, lambda);
        eprintln!(
            "{name}: fold of the homogeneous path at load factor {fold:.6}, its loss of stability at {critical:.6}"
        );
        // No stable homogeneous equilibrium exists beyond `critical`: load control must
        // stop before it, keep the last converged state and say why.
        assert_eq!(run.output.status.code(), Some(2), "{name}: {}", run.stderr());
        assert!(run.partial, "{name}");
        assert!(run.stderr().contains("did not reach the full load"), "{name}: {}", run.stderr());
        for f in ["result.partial.vtu", "summary.partial.json", "surface.partial.stl"] {
            assert!(run.res.join(f).exists(), "{name}: {f}");
        }
        assert!(!run.res.join("summary.json").exists() && !run.res.join("result.vtu").exists());
        assert_eq!(a["status"]["reason"]["kind"], "load_not_reached", "{name}: {}", a["status"]);
        assert!(reached <= critical, "{name}: reached {reached}, beyond the loss of stability at {critical}");
        // Every step that failed aimed past the critical point: none failed that had a
        // stable solution to go to, so the cutbacks brought the run as close to it as the
        // smallest increment allows.
        for s in steps.iter().filter(|s| !s["failure"].is_null()) {
            let target = num(&s["load_factor"]);
            assert!(target > critical, "{name}: the step to {target} failed, below the critical {critical}: {s}");
        }
        // The iterates of the last attempt met an indefinite tangent: the instability.
        let last = num(&a["status"]["reason"]["attempted"]);
        let log = a["newton_log"].as_array().unwrap();
        assert!(
            log.iter()
                .any(|it| num(&it["load_factor"]) == last
                    && it["note"].as_str().unwrap().contains("not positive definite")),
            "{name}: no indefinite tangent logged in the last attempt"
        );
    } else {
        assert_eq!(run.output.status.code(), Some(0), "{name}: {}", run.stderr());
        assert!(!run.partial);
        assert_eq!(a["status"]["status"], "converged", "{name}");
        assert_eq!(reached, 1.0, "{name}");
        if motion != Motion::Shear {
            assert!(homogeneous_state_is_stable(motion.amount(), mu, lambda), "{name}: an unstable end state");
        }
        // Moved by fixes alone: no load, and reactions that cancel to roundoff.
        let imbalance = num(&a["load_imbalance_relative"]);
        assert!(imbalance < 1e-8, "{name}: the reactions do not balance: {imbalance:e}");
    }
    assert!(error < 1e-8, "{name}: displacements off the exact field by {error:e} of the motion");
}

macro_rules! extremes {
    ($($name:ident: $nu:expr, $motion:ident;)*) => {$(
        #[test]
        fn $name() {
            extreme_case(stringify!($name), $nu, Motion::$motion);
        }
    )*};
}

extremes! {
    nu_minus_0_9_compression_50_percent_stops_where_it_loses_stability: -0.9, Compression;
    nu_minus_0_9_stretch_to_three_times_the_length: -0.9, Stretch;
    nu_minus_0_9_simple_shear_gamma_1: -0.9, Shear;
    nu_0_compression_50_percent: 0.0, Compression;
    nu_0_stretch_to_three_times_the_length: 0.0, Stretch;
    nu_0_simple_shear_gamma_1: 0.0, Shear;
    nu_0_3_compression_50_percent: 0.3, Compression;
    nu_0_3_stretch_to_three_times_the_length: 0.3, Stretch;
    nu_0_3_simple_shear_gamma_1: 0.3, Shear;
    nu_0_49_compression_50_percent: 0.49, Compression;
    nu_0_49_stretch_to_three_times_the_length: 0.49, Stretch;
    nu_0_49_simple_shear_gamma_1: 0.49, Shear;
    nu_0_4999_compression_50_percent: 0.4999, Compression;
    nu_0_4999_stretch_to_three_times_the_length: 0.4999, Stretch;
    nu_0_4999_simple_shear_gamma_1: 0.4999, Shear;
}

/// The reference itself: at ν = 0 (λ = 0) b = 1 exactly; elsewhere the root satisfies
/// P₂₂ = 0 with the sign of Poisson's effect; ν = −0.9 (λ < 0) has a fold at a ≈ 0.892,
/// a root on the branch above it and none below. On the 4 × 4 × 4-cell cube the
/// homogeneous compression loses stability to a non-homogeneous mode before that fold.
#[test]
fn the_lateral_stretch_reference_solves_its_equation() {
    let (mu, lambda) = lame(1.0, 0.0);
    assert_eq!(lambda, 0.0);
    assert!((lateral_stretch(0.5, mu, lambda).unwrap() - 1.0).abs() < 1e-15);
    for nu in [0.3, 0.4999, -0.9] {
        let (mu, lambda) = lame(1.0, nu);
        for a in [0.95, 3.0] {
            let b = lateral_stretch(a, mu, lambda).unwrap();
            let p22 = mu * (b - 1.0 / b) + lambda * (a * b * b).ln() / b;
            assert!(p22.abs() < 1e-12 * (mu + lambda.abs()), "ν = {nu}, a = {a}: P₂₂ = {p22:e}");
            // Poisson's effect: lateral contraction in tension for ν > 0, expansion for ν < 0.
            assert_eq!((b - 1.0).signum() * (a - 1.0).signum(), -nu.signum(), "ν = {nu}, a = {a}: b = {b}");
        }
    }
    let (mu, lambda) = lame(1.0, -0.9);
    let fold = fold_stretch(mu, lambda);
    assert!((fold - 0.892).abs() < 1e-3, "{fold}");
    assert!(lateral_stretch(fold + 1e-9, mu, lambda).is_some());
    assert!(lateral_stretch(fold - 1e-9, mu, lambda).is_none());
    assert!(lateral_stretch(0.5, mu, lambda).is_none());
    let critical = critical_load_factor(Motion::Compression, mu, lambda);
    let fold_factor = (1.0 - fold) / 0.5;
    assert!(critical > 0.15 && critical < fold_factor - 0.01, "critical {critical}, fold {fold_factor}");
}
