//! End-to-end tests of `tetfem run` on the scenes in data/scenes: physics checked against
//! analytical answers, outputs read back, bad scenes rejected with errors a person can act on.

use crate::common::{repo, tetfem_in as tetfem};
use std::path::{Path, PathBuf};
use std::process::Output;

pub(crate) fn out_dir(name: &str) -> PathBuf {
    crate::common::out_dir("scene", name)
}

/// Runs a scene from data/scenes into a fresh directory; returns the directory and summary.
pub(crate) fn run_scene(scene: &str) -> (PathBuf, serde_json::Value) {
    let dir = out_dir(&scene.replace('/', "_"));
    let path = repo().join("data/scenes").join(scene);
    let out = tetfem(&["run", "--quiet", path.to_str().unwrap(), "--out", dir.to_str().unwrap()], &repo());
    assert!(out.status.success(), "{scene}: {}", String::from_utf8_lossy(&out.stderr));
    let text = std::fs::read_to_string(dir.join("summary.json")).unwrap();
    (dir, serde_json::from_str(&text).unwrap())
}

pub(crate) fn analysis<'a>(summary: &'a serde_json::Value, which: &str) -> &'a serde_json::Value {
    summary["analyses"].as_array().unwrap().iter().find(|a| a["analysis"] == which).unwrap()
}

pub(crate) fn f(v: &serde_json::Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

/// Reads a `.vtu` written by a run.
pub(crate) fn vtu(dir: &Path) -> tetfem_io::VtuMesh {
    tetfem_io::read_vtu(dir.join("result.vtu")).unwrap()
}

pub(crate) fn point_array<'a>(m: &'a tetfem_io::VtuMesh, name: &str) -> &'a [f64] {
    &m.point_data.iter().find(|a| a.name == name).unwrap().values
}

pub(crate) fn cell_array<'a>(m: &'a tetfem_io::VtuMesh, name: &str) -> &'a [f64] {
    &m.cell_data.iter().find(|a| a.name == name).unwrap().values
}

#[test]
fn every_shipped_scene_balances_its_reactions() {
    for scene in ["beam.toml", "beam_tip_force.toml", "block_gravity.toml", "bracket.toml", "silicone_finger.toml"] {
        let (_, s) = run_scene(scene);
        for a in s["analyses"].as_array().unwrap() {
            assert_eq!(a["status"]["status"], "converged", "{scene}");
            let imbalance = f(&a["load_imbalance_relative"]);
            assert!(imbalance < 1e-8, "{scene} {}: reactions and loads differ by {imbalance:e}", a["analysis"]);
        }
    }
}

#[test]
fn uniform_traction_gives_uniaxial_solution() {
    let (dir, s) = run_scene("verify/bar_traction.toml");
    let a = analysis(&s, "linear");
    // σ = 1e4 Pa, E = 1e6 Pa, ν = 0.3, L = 1 m, W = 0.1 m.
    let m = vtu(&dir);
    let u = point_array(&m, "displacement");
    for (v, p) in m.points.iter().enumerate() {
        let expected = [1e-2 * p[0], -0.3e-2 * p[1], -0.3e-2 * p[2]];
        for c in 0..3 {
            // The linear field is in the P1 space: exact up to the solver's roundoff.
            assert!(
                (u[3 * v + c] - expected[c]).abs() < 1e-12,
                "vertex {v} component {c}: {} vs {}",
                u[3 * v + c],
                expected[c]
            );
        }
    }
    assert!((f(&a["max_von_mises_pa"]) - 1e4).abs() < 1e-6);
    let reaction = f(&a["total_reaction_n"][0]);
    assert!((reaction + 100.0).abs() < 1e-9, "{reaction}");
    // The displacement formulation models no pressure of its own: none is written.
    assert_eq!(a["formulation"], "displacement");
    assert!(a.get("pressure_range_pa").is_none(), "{a}");
    assert!(m.cell_data.iter().all(|c| c.name != "pressure"), "{:?}", m.cell_data.iter().map(|c| &c.name));
}

/// A scene from data/scenes edited by `edit` (its mesh paths made absolute), run in a
/// fresh directory; returns the results' directory and the summary.
pub(crate) fn run_edited(scene: &str, tag: &str, edit: impl Fn(String) -> String) -> (PathBuf, serde_json::Value) {
    let text = std::fs::read_to_string(repo().join("data/scenes").join(scene)).unwrap();
    let meshes = repo().join("data/meshes");
    let text = edit(text.replace("file = \"../meshes/", &format!("file = \"{}/", meshes.display())));
    let dir = out_dir(&format!("{tag}-{}", scene.replace('/', "_")));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("scene.toml");
    std::fs::write(&p, text).unwrap();
    let out = tetfem(&["run", "--quiet", p.to_str().unwrap(), "--out", "res"], &dir);
    assert!(out.status.success(), "{scene} ({tag}): {}", String::from_utf8_lossy(&out.stderr));
    let s = serde_json::from_str(&std::fs::read_to_string(dir.join("res/summary.json")).unwrap()).unwrap();
    (dir.join("res"), s)
}

/// The mixed formulations pass the uniaxial patch test with both orders: the displacement
/// is the exact linear field, and the pressure written to result.vtu is the same in every
/// element: the mean stress of a linear material's bulk part λ/2 (tr ε)², λ tr ε =
/// λ σ (1 − 2ν)/E = 2307.7 Pa (the shear part μ ε:ε adds the rest of σ/3).
#[test]
fn mixed_bar_in_tension_is_exact_with_one_pressure_everywhere() {
    for (order, formulation) in [(1, "mixed"), (2, "mixed"), (2, "linear_pressure"), (2, "continuous_pressure")] {
        let (dir, s) = run_edited("verify/bar_traction.toml", &format!("{formulation}-p{order}"), |t| {
            t.replace("[analysis]\n", &format!("[analysis]\nformulation = \"{formulation}\"\n")).replacen(
                "[mesh]\n",
                &format!("[mesh]\norder = {order}\n"),
                1,
            )
        });
        let a = analysis(&s, "linear");
        assert_eq!(a["formulation"], formulation, "order {order}");
        let order = format!("{order} {formulation}");
        let m = vtu(&dir);
        let pressure = cell_array(&m, "pressure");
        assert_eq!(pressure.len(), 20 * 2 * 2 * 5, "order {order}: one pressure per tet");
        let (youngs, nu) = (1e6, 0.3);
        let lambda = youngs * nu / ((1.0 + nu) * (1.0 - 2.0 * nu));
        let expected = lambda * 1e4 * (1.0 - 2.0 * nu) / youngs;
        for (e, &p) in pressure.iter().enumerate() {
            assert!((p - expected).abs() < 1e-6, "order {order}, element {e}: pressure {p} Pa, expected {expected}");
        }
        let range = [f(&a["pressure_range_pa"][0]), f(&a["pressure_range_pa"][1])];
        assert!(range.iter().all(|p| (p - expected).abs() < 1e-6), "order {order}: {range:?}");
        let u = point_array(&m, "displacement");
        for (v, p) in m.points.iter().enumerate() {
            let expected = [1e-2 * p[0], -0.3e-2 * p[1], -0.3e-2 * p[2]];
            for c in 0..3 {
                assert!((u[3 * v + c] - expected[c]).abs() < 1e-12, "order {order}, node {v} component {c}");
            }
        }
    }
}

#[test]
fn total_force_spread_by_area_equals_the_traction() {
    let (d1, _) = run_scene("verify/bar_traction.toml");
    let (d2, _) = run_scene("verify/bar_total_force.toml");
    let (u1, u2) = (vtu(&d1), vtu(&d2));
    let (a, b) = (point_array(&u1, "displacement"), point_array(&u2, "displacement"));
    let diff = a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
    assert!(diff < 1e-14, "{diff:e}");
}

#[test]
fn hanging_bar_elongates_by_rho_g_l2_over_2e() {
    let (dir, _) = run_scene("verify/hanging_bar.toml");
    let m = vtu(&dir);
    let u = point_array(&m, "displacement");
    let expected = 1000.0 * 9.81 / (2.0 * 1e5);
    // The bottom (z = 0) moves down by the elongation. The field is quadratic along the
    // bar, which the tets do not hold exactly, and the cube split couples the nine bottom
    // vertices unevenly: each deviates a little with 20 elements along the bar and their
    // mean less (both shrink with h; the test prints them). The bounds leave room and still
    // catch a wrong load or a wrong density.
    let mut bottom = Vec::new();
    for (v, p) in m.points.iter().enumerate() {
        if p[2] == 0.0 {
            bottom.push((u[3 * v + 2] + expected) / expected);
        }
    }
    let mean = bottom.iter().sum::<f64>() / bottom.len() as f64;
    eprintln!("hanging bar: relative errors {bottom:?}, mean {mean:e}");
    assert!(bottom.iter().all(|e| e.abs() < 1e-3), "{bottom:?}");
    assert!(mean.abs() < 3e-4, "{mean:e}");
    let bottom = bottom.len();
    assert_eq!(bottom, 9);
}

#[test]
fn prescribed_stretch_gives_the_analytical_stress() {
    let (dir, s) = run_scene("verify/prescribed_stretch.toml");
    let m = vtu(&dir.join("linear"));
    let sigma = cell_array(&m, "cauchy_stress");
    for e in 0..m.tets.len() {
        let t = &sigma[9 * e..9 * e + 9];
        assert!((t[0] - 1e3).abs() < 1e-9 * 1e3, "element {e}: σxx = {}", t[0]);
        for (k, &v) in t.iter().enumerate().skip(1) {
            assert!(v.abs() < 1e-9 * 1e3, "element {e}: component {k} = {v}");
        }
    }
    let a = analysis(&s, "linear");
    let reactions = a["reactions"].as_array().unwrap();
    let end1 = reactions.iter().find(|r| r["fix"] == "end1").unwrap();
    assert!((f(&end1["force_n"][0]) - 10.0).abs() < 1e-9);
    // Neo-Hookean at 0.1 % strain: within 0.1 % of the linear answer, but not identical.
    let nl = analysis(&s, "nonlinear");
    let ratio = f(&nl["max_von_mises_pa"]) / f(&a["max_von_mises_pa"]);
    assert!((ratio - 1.0).abs() < 2e-3 && ratio != 1.0, "{ratio}");
}

#[test]
fn vtu_holds_what_was_computed() {
    let (dir, s) = run_scene("bracket.toml");
    let m = vtu(&dir.join("nonlinear"));
    let a = analysis(&s, "nonlinear");
    assert_eq!(m.points.len(), 725);
    assert_eq!(m.tets.len(), 2688);
    let vm = cell_array(&m, "von_mises");
    let max = vm.iter().cloned().fold(0.0, f64::max);
    assert_eq!(max, f(&a["max_von_mises_pa"]));
    let u = point_array(&m, "displacement");
    let umax = u.chunks(3).map(|d| (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()).fold(0.0, f64::max);
    assert_eq!(umax, f(&a["max_displacement_m"]));
    for name in ["J", "principal_stress", "energy_density", "material_id"] {
        assert!(m.cell_data.iter().any(|c| c.name == name), "{name}");
    }
    let reaction = point_array(&m, "reaction_force");
    let total_z: f64 = reaction.iter().skip(2).step_by(3).sum();
    assert!((total_z - f(&a["total_reaction_n"][2])).abs() < 1e-9 * total_z.abs().max(1.0));
    // The pressed top carries 2 kPa over 10 × 10 mm: 0.2 N, turned a little as it tilts.
    let applied = &a["applied_load_n"];
    assert!((f(&applied[2]) + 0.2).abs() < 1e-3, "{applied}");
    assert!(f(&applied[0]).abs() > 1e-3, "the pressure should follow the tilted face: {applied}");
    // With the pressure's symmetrized load stiffness in the tangent, Newton needs far fewer
    // iterations over the two load steps than with the elastic tangent alone, which needs
    // well over 25: the bound tells the two apart.
    assert!(f(&a["newton_iterations"]) <= 25.0, "{}", a["newton_iterations"]);
}

#[test]
fn default_scene_runs_from_a_fresh_checkout() {
    let dir = out_dir("default");
    std::fs::create_dir_all(&dir).unwrap();
    let out = tetfem(&["run", "--quiet"], &dir);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    for f in ["out/summary.json", "out/linear/result.vtu", "out/nonlinear/surface.stl", "out/nonlinear/picture.svg"] {
        assert!(dir.join(f).exists(), "{f}");
    }
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("out/summary.json")).unwrap()).unwrap();
    // The same beam as `tetfem beam --model neohookean`.
    let nl = analysis(&s, "nonlinear");
    assert!((f(&nl["max_displacement_m"]) - 0.1128849).abs() < 1e-6);
    assert!(f(&nl["newton_iterations"]) <= 12.0);
    let check = tetfem(&["check"], &dir);
    assert!(check.status.success());
    let text = String::from_utf8_lossy(&check.stdout);
    assert!(text.contains("3648 free") && text.contains("nnz(L)"), "{text}");
}

/// Writes a scene into a temporary directory and runs it.
fn run_text(name: &str, text: &str) -> Output {
    run_text_in(name, text).1
}

/// As [`run_text`], also giving the directory the scene ran in.
fn run_text_in(name: &str, text: &str) -> (PathBuf, Output) {
    let dir = out_dir(name);
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("scene.toml");
    std::fs::write(&path, text).unwrap();
    let out = tetfem(&["run", "--quiet", path.to_str().unwrap()], &dir);
    (dir, out)
}

pub(crate) const GOOD: &str = crate::common::SMALL_SCENE;

fn assert_error(name: &str, text: &str, needles: &[&str]) {
    let out = run_text(name, text);
    assert!(!out.status.success(), "{name} should fail");
    let err = String::from_utf8_lossy(&out.stderr);
    for n in needles {
        assert!(err.contains(n), "{name}: expected {n:?} in:\n{err}");
    }
}

#[test]
fn good_scene_runs() {
    let out = run_text("good", GOOD);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
}

#[test]
fn bad_scenes_get_clear_errors() {
    assert_error(
        "unknown-key",
        &GOOD.replace("poisson = 0.3", "poisson = 0.3\nyoung = 3"),
        &["scene.toml", "line", "young", "youngs"],
    );
    assert_error("wrong-type", &GOOD.replace("youngs = 1e6", "youngs = \"soft\""), &["scene.toml", "line", "youngs"]);
    assert_error(
        "missing-mesh",
        &GOOD.replace("box = { vertices = [4, 2, 2], spacing = 0.1 }", "file = \"nowhere.1.node\""),
        &["nowhere.1.node"],
    );
    assert_error(
        "empty-selection",
        &GOOD.replace("side = \"x_max\"", "box = { min = [5, 5, 5], max = [6, 6, 6] }"),
        &["\"right\"", "matched no node"],
    );
    let overlap = GOOD.to_string() + "[[material]]\nmodel = \"linear\"\nyoungs = 2e6\npoisson = 0.3\n";
    assert_error("overlap", &overlap, &["element 0", "two materials"]);
    assert_error("no-fix", &GOOD.replace("[[fix]]\nselection = \"left\"\n", ""), &["no [[fix]]", "rigid"]);
    assert_error("nu", &GOOD.replace("poisson = 0.3", "poisson = 0.5"), &["Poisson", "0.5"]);
    assert_error("cg-rtol", &(GOOD.to_string() + "[analysis]\ncg_rtol = 2\n"), &["cg_rtol", "between 0 and 1"]);
    assert_error("order", &GOOD.replace("spacing = 0.1 }", "spacing = 0.1 }\norder = 3"), &["order", "10-node"]);
    assert_error(
        "x-only",
        &GOOD.replace("selection = \"left\"\n", "selection = \"left\"\ncomponents = [\"x\"]\n"),
        &["free to move rigidly", "TranslationY"],
    );
    assert_error(
        "undefined-selection",
        &GOOD.replace("selection = \"right\"", "selection = \"rigth\""),
        &["\"rigth\"", "not defined"],
    );
}

#[test]
fn unconverged_scene_exits_nonzero_and_marks_its_files_partial() {
    let text = GOOD.replace("model = \"linear\"", "model = \"neohookean\"")
        + "[analysis]\nmodel = \"nonlinear\"\nmax_iterations = 1\nmin_load_increment = 0.1\n[output]\ndirectory = \"res\"\ntetgen = true\n";
    let (dir, out) = run_text_in("unconverged", &text);
    assert_eq!(out.status.code(), Some(2), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stderr).contains("did not reach the full load"));
    let dir = dir.join("res");
    for f in ["summary.partial.json", "result.partial.vtu", "surface.partial.stl", "deformed.partial.node"] {
        assert!(dir.join(f).exists(), "{f}");
    }
    assert!(!dir.join("summary.json").exists() && !dir.join("result.vtu").exists());
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.partial.json")).unwrap()).unwrap();
    let a = &s["analyses"][0];
    assert_eq!(a["status"]["status"], "not_converged");
    assert_eq!(a["status"]["reason"]["kind"], "load_not_reached");
    // 1, 1/2, 1/4, 1/8: the next halving would go below 0.1.
    let tried: Vec<f64> =
        a["load_steps_attempted"].as_array().unwrap().iter().map(|s| s["load_factor"].as_f64().unwrap()).collect();
    assert_eq!(tried, [1.0, 0.5, 0.25, 0.125]);
}

/// A run that converges part of the load writes that state, marked partial, with the
/// load factor it is in equilibrium with and reactions that balance that share of the load.
#[test]
fn partly_loaded_run_keeps_its_last_converged_state() {
    // Four iterations per step: the first eighth of this load (150 N per tip node, a
    // large deflection) converges, the second needs more, and a smallest increment of
    // one eighth allows no cutback. Measured: load factor 0.125 reached.
    let text = GOOD.replace("model = \"linear\"", "model = \"neohookean\"").replace("[0, 0, -1]", "[0, 0, -150]")
        + "[analysis]\nmodel = \"nonlinear\"\nload_steps = 8\nmax_iterations = 4\nmin_load_increment = 0.125\n\
           [output]\ndirectory = \"res\"\n";
    let (dir, out) = run_text_in("partial", &text);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    let dir = dir.join("res");
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.partial.json")).unwrap()).unwrap();
    let a = &s["analyses"][0];
    let reached = a["load_factor_reached"].as_f64().unwrap();
    assert_eq!(reached, 0.125, "{err}");
    assert_eq!(a["status"]["reason"]["load_factor"].as_f64().unwrap(), reached);
    // The state is an equilibrium of that share of the load.
    assert!(a["load_imbalance_relative"].as_f64().unwrap() < 1e-6, "{}", a["load_imbalance_relative"]);
    let applied = a["applied_load_n"].as_array().unwrap();
    assert!(applied.iter().any(|f| f.as_f64().unwrap() != 0.0));
    assert!(a["max_displacement_m"].as_f64().unwrap() > 0.0);
}

#[test]
fn study_writes_its_table_and_files() {
    let text = GOOD.replace("model = \"linear\"\nyoungs", "model = \"neohookean\"\nyoungs")
        + "[analysis]\nmodel = [\"linear\", \"nonlinear\"]\n[output]\nprobe = \"right\"\n";
    let dir = out_dir("study");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("scene.toml");
    std::fs::write(&path, text).unwrap();
    let out = tetfem(&["study", path.to_str().unwrap(), "--levels", "3", "--quiet", "--out", "st"], &dir);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let table = String::from_utf8_lossy(&out.stdout);
    assert!(table.contains("observed order") && table.contains("to be within 1 %"), "{table}");
    for f in ["study.csv", "study.json", "study.svg", "study.png"] {
        assert!(dir.join("st").join(f).exists(), "{f}");
    }
    let csv = std::fs::read_to_string(dir.join("st/study.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 2 * 3, "{csv}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("st/study.json")).unwrap()).unwrap();
    let rows = json["rows"].as_array().unwrap();
    // Node forces keep their total as the mesh refines: the reaction stays 1 N per node of
    // the coarse x_max side (4 nodes).
    for r in rows {
        assert!((r["reaction_n"].as_f64().unwrap() - 4.0).abs() < 1e-6, "{r}");
        assert!(r["converged"].as_bool().unwrap());
    }
    // The probe (mean tip displacement) converges: finer levels change it less.
    let q: Vec<f64> = rows.iter().take(3).map(|r| r["qoi"].as_f64().unwrap()).collect();
    assert!((q[2] - q[1]).abs() < (q[1] - q[0]).abs(), "{q:?}");
}

/// A clamp "x ≤ h/2" holds one node plane of the coarse box but two of the refined one: the
/// study says so, since its error estimates would otherwise measure a changing problem.
#[test]
fn study_warns_when_a_selection_changes_with_refinement() {
    let text = GOOD.replace("side = \"x_min\"", "half_space = { point = [0.05, 0, 0], normal = [1, 0, 0] }");
    let dir = out_dir("study-drift");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("scene.toml");
    std::fs::write(&path, &text).unwrap();
    let out = tetfem(&["study", path.to_str().unwrap(), "--levels", "2", "--quiet", "--out", "st"], &dir);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let table = String::from_utf8_lossy(&out.stdout);
    assert!(table.contains("warning: selection \"left\" spans x 0.000000…0.050000 at level 1"), "{table}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("st/study.json")).unwrap()).unwrap();
    assert_eq!(json["warnings"].as_array().unwrap().len(), 1, "{json}");
    // The side-based original refines the same problem: no warning.
    std::fs::write(&path, GOOD).unwrap();
    let out = tetfem(&["study", path.to_str().unwrap(), "--levels", "2", "--quiet", "--out", "st2"], &dir);
    assert!(!String::from_utf8_lossy(&out.stdout).contains("warning"));
}

/// The default scene with conjugate gradients: both models agree with the direct solver to
/// far better than the discretization error (Newton's inexact solves included), and the
/// summary says how CG went.
#[test]
fn conjugate_gradient_scene_matches_the_direct_solver() {
    let text = std::fs::read_to_string(repo().join("data/scenes/beam.toml")).unwrap();
    let dir = out_dir("cg");
    std::fs::create_dir_all(&dir).unwrap();
    let cg_text = text.replace("[analysis]\n", "[analysis]\nsolver = \"conjugate_gradient\"\n");
    assert_ne!(cg_text, text);
    std::fs::write(dir.join("direct.toml"), &text).unwrap();
    std::fs::write(dir.join("cg.toml"), &cg_text).unwrap();
    let mut summaries = Vec::new();
    for name in ["direct", "cg"] {
        let scene = dir.join(format!("{name}.toml"));
        let out = tetfem(&["run", "--quiet", scene.to_str().unwrap(), "--out", name], &dir);
        assert!(out.status.success(), "{name}: {}", String::from_utf8_lossy(&out.stderr));
        let s: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join(name).join("summary.json")).unwrap()).unwrap();
        summaries.push(s);
    }
    for model in ["linear", "nonlinear"] {
        let (d, c) = (analysis(&summaries[0], model), analysis(&summaries[1], model));
        assert_eq!(c["solver"], "conjugate_gradient");
        assert!(c["cg_iterations"].as_u64().unwrap() > 0 && d["cg_iterations"].as_u64().unwrap() == 0);
        // Newton's solves stop at its forcing terms (at most 1e-1, tighter as it
        // converges); the linear solve at cg_rtol.
        let bound = if model == "linear" { 1e-9 } else { 1e-1 };
        assert!(f(&c["cg_max_relative_residual"]) <= bound, "{model}: {}", c["cg_max_relative_residual"]);
        let (ud, uc) = (f(&d["max_displacement_m"]), f(&c["max_displacement_m"]));
        assert!((ud - uc).abs() < 1e-9 * ud, "{model}: {ud} vs {uc}");
        assert!(f(&c["load_imbalance_relative"]) < 1e-8);
    }
    let out = tetfem(&["check", dir.join("cg.toml").to_str().unwrap()], &dir);
    assert!(String::from_utf8_lossy(&out.stdout).contains("conjugate gradients"), "{out:?}");
}

/// Runs `tetfem study` on GOOD in `dir` with `args` into `dir/out`; returns the printed
/// table and study.json.
fn study_good(dir: &Path, args: &[&str], out: &str) -> (String, serde_json::Value) {
    let path = dir.join("scene.toml");
    std::fs::write(&path, GOOD).unwrap();
    let mut all = vec!["study", path.to_str().unwrap()];
    all.extend_from_slice(args);
    all.extend_from_slice(&["--quiet", "--out", out]);
    let run = tetfem(&all, dir);
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let json = serde_json::from_str(&std::fs::read_to_string(dir.join(out).join("study.json")).unwrap()).unwrap();
    (String::from_utf8_lossy(&run.stdout).into_owned(), json)
}

/// `--solvers direct,cg` makes two knobs with the same answers at every level.
#[test]
fn study_compares_solvers() {
    let dir = out_dir("study-solvers");
    std::fs::create_dir_all(&dir).unwrap();
    let (_, json) = study_good(&dir, &["--levels", "2", "--solvers", "direct,cg"], "st");
    let rows = json["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 4);
    // GOOD runs the default (nonlinear) analysis.
    let (direct, cg): (Vec<_>, Vec<_>) = rows.iter().partition(|r| r["knob"] == "nonlinear direct");
    assert!(cg.iter().all(|r| r["knob"] == "nonlinear cg" && r["cg_iterations"].as_u64().unwrap() > 0), "{json}");
    for (d, c) in direct.iter().zip(&cg) {
        assert!((f(&d["qoi"]) - f(&c["qoi"])).abs() < 1e-9 * f(&d["qoi"]), "{d} {c}");
    }
}

/// `--formulations displacement,mixed`: a knob per formulation on the same meshes, the
/// formulation in every row, study.csv and the table; at ν = 0.3 the mixed elements are
/// the softer, and by less on the finer mesh.
#[test]
fn study_compares_formulations() {
    let dir = out_dir("study-formulations");
    std::fs::create_dir_all(&dir).unwrap();
    let (table, json) = study_good(&dir, &["--levels", "2", "--formulations", "displacement,mixed"], "st");
    let rows = json["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 4, "{json}");
    let plain: Vec<_> = rows.iter().filter(|r| r["knob"] == "nonlinear displacement").collect();
    let mixed: Vec<_> = rows.iter().filter(|r| r["knob"] == "nonlinear mixed").collect();
    assert_eq!((plain.len(), mixed.len()), (2, 2), "{json}");
    let mut gaps = Vec::new();
    for (d, m) in plain.iter().zip(&mixed) {
        assert_eq!((d["formulation"].as_str(), m["formulation"].as_str()), (Some("displacement"), Some("mixed")));
        assert_eq!(d["free_dofs"], m["free_dofs"]);
        assert!(m["converged"].as_bool().unwrap() && d["converged"].as_bool().unwrap());
        gaps.push((f(&m["qoi"]) - f(&d["qoi"])) / f(&d["qoi"]));
    }
    assert!(gaps[0] > 0.0 && gaps[1] > 0.0 && gaps[1] < gaps[0], "relative gaps {gaps:?}");
    assert!(table.contains("nonlinear displacement ") && table.contains("nonlinear mixed "), "{table}");
    let csv = std::fs::read_to_string(dir.join("st/study.csv")).unwrap();
    assert!(csv.lines().next().unwrap().contains(",element_order,formulation,converged,"), "{csv}");
    assert_eq!(csv.lines().filter(|l| l.starts_with("nonlinear mixed,") && l.contains(",mixed,")).count(), 2);
}

/// `[mesh] order = 2` on a scene from data/scenes, written to a fresh directory with its
/// mesh path made absolute; returns the directory and the summary.
fn run_quadratic(scene: &str, tag: &str) -> (PathBuf, serde_json::Value) {
    let path = repo().join("data/scenes").join(scene);
    let text = std::fs::read_to_string(&path).unwrap();
    let meshes = repo().join("data/meshes");
    let text = text.replace("file = \"../meshes/", &format!("file = \"{}/", meshes.display())).replacen(
        "[mesh]\n",
        "[mesh]\norder = 2\n",
        1,
    );
    let dir = out_dir(&format!("p2-{tag}-{}", scene.replace('/', "_")));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("scene.toml");
    std::fs::write(&p, text).unwrap();
    let out = tetfem(&["run", "--quiet", p.to_str().unwrap(), "--out", "res"], &dir);
    assert!(out.status.success(), "{scene}: {}", String::from_utf8_lossy(&out.stderr));
    let s = serde_json::from_str(&std::fs::read_to_string(dir.join("res/summary.json")).unwrap()).unwrap();
    (dir.join("res"), s)
}

/// The hanging bar's exact displacement, u_z = −ρg(L² − z²)/(2E) with ν = 0, is quadratic:
/// 10-node tets hold it exactly, where 4-node tets are off by up to 4.6e-4.
#[test]
fn quadratic_elements_hang_the_bar_exactly() {
    let (dir, s) = run_quadratic("verify/hanging_bar.toml", "bar");
    assert_eq!(s["dofs"]["element_order"], 2);
    let m = vtu(&dir);
    let u = point_array(&m, "displacement");
    let c = 1000.0 * 9.81 / (2.0 * 1e5);
    let worst =
        m.points.iter().enumerate().map(|(v, p)| (u[3 * v + 2] + c * (1.0 - p[2] * p[2])).abs()).fold(0.0, f64::max);
    // The field is quadratic, which 10-node tets hold exactly: what remains at every node is
    // the solver's roundoff, far below 1e-12 m against the ρgL²/(2E) = 0.049 m elongation.
    assert!(worst < 1e-12, "max error {worst:e} m");
    // result.vtu holds 10-node cells over all nodes; read back as a mesh, it is the corners.
    assert!(m.tets.is_empty() && m.tets10.len() == 400, "{} {}", m.tets.len(), m.tets10.len());
    assert_eq!(m.points.len(), f(&s["dofs"]["nodes"]) as usize);
    let info = tetfem(&["info", "--json", dir.join("result.vtu").to_str().unwrap()], &dir);
    assert!(info.status.success(), "{}", String::from_utf8_lossy(&info.stderr));
    let info: serde_json::Value = serde_json::from_slice(&info.stdout).unwrap();
    assert_eq!((info["vertices"].as_u64(), info["tets"].as_u64()), (Some(3 * 3 * 21), Some(400)));
}

/// Every shipped scene runs with 10-node tets: the TetGen bracket (markers, follower
/// pressure on curved 6-node faces, Newton) and the others, with reactions that balance.
#[test]
fn every_shipped_scene_runs_with_quadratic_elements() {
    for scene in ["beam.toml", "beam_tip_force.toml", "block_gravity.toml", "bracket.toml", "silicone_finger.toml"] {
        let (_, s) = run_quadratic(scene, "all");
        assert_eq!(s["dofs"]["element_order"], 2, "{scene}");
        for a in s["analyses"].as_array().unwrap() {
            assert_eq!(a["status"]["status"], "converged", "{scene}");
            let imbalance = f(&a["load_imbalance_relative"]);
            assert!(imbalance < 1e-8, "{scene} {}: imbalance {imbalance:e}", a["analysis"]);
        }
    }
}

/// On the 20×8×8 reference beam, 10-node tets at its own grid beat 4-node tets at twice the
/// resolution: the tip displacement against the Richardson limit of the P1 study in the
/// README (1.3493e-1 m from 0.1244, 0.1314, 0.1338 at h, h/2, h/4).
#[test]
fn quadratic_course_beam_is_closer_than_refined_linear() {
    let (_, s) = run_quadratic("beam.toml", "course");
    let tip = f(&analysis(&s, "linear")["probe"]["magnitude_m"]);
    let limit = 1.337653e-1 + (1.337653e-1 - 1.313891e-1) / (2f64.powf(1.55) - 1.0);
    let p1_h2 = 1.313891e-1;
    let (err_p2, err_p1) = ((tip - limit).abs() / limit, (p1_h2 - limit).abs() / limit);
    eprintln!("course beam tip: P2 {tip:.6e} (error {err_p2:.2e}), P1 at h/2 {p1_h2:.6e} ({err_p1:.2e})");
    assert!(err_p2 < err_p1 / 2.0, "P2 {err_p2:e} vs P1 at h/2 {err_p1:e}");
}

/// `--orders 1,2`: a knob per element order, 10-node tets with more unknowns, and the
/// expected convergence order each is judged by.
#[test]
fn study_compares_element_orders() {
    let dir = out_dir("study-orders");
    std::fs::create_dir_all(&dir).unwrap();
    let (_, json) = study_good(&dir, &["--levels", "3", "--orders", "1,2"], "st");
    let rows = json["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 6);
    let p1: Vec<_> = rows.iter().filter(|r| r["knob"] == "nonlinear P1").collect();
    let p2: Vec<_> = rows.iter().filter(|r| r["knob"] == "nonlinear P2").collect();
    assert_eq!((p1.len(), p2.len()), (3, 3));
    for (a, b) in p1.iter().zip(&p2) {
        assert_eq!((a["element_order"].as_u64(), b["element_order"].as_u64()), (Some(1), Some(2)));
        assert!(b["free_dofs"].as_u64() > a["free_dofs"].as_u64());
    }
    let estimates = json["estimates"].as_array().unwrap();
    let expected: Vec<f64> = estimates.iter().map(|e| f(&e["expected_order"])).collect();
    assert_eq!(expected, [2.0, 3.0]);
    // A DOF budget that admits P1's finest level but not P2's.
    let budget = (8 * p1[1]["free_dofs"].as_u64().unwrap()).to_string();
    let (table, json) = study_good(&dir, &["--levels", "3", "--orders", "1,2", "--max-dofs", &budget], "st2");
    assert!(table.contains("nonlinear P2: level 2 and finer skipped"), "{table}");
    assert_eq!(json["rows"].as_array().unwrap().len(), 5);
    // A repeated order is one knob, not two merged into one sequence.
    let (_, json) = study_good(&dir, &["--levels", "2", "--orders", "2,2"], "st3");
    assert_eq!(json["rows"].as_array().unwrap().len(), 2);
}

/// A Mooney–Rivlin cube stretched 30 % along x by a prescribed displacement, free to contract
/// laterally (symmetry planes hold y_min and z_min): the deformation is homogeneous, so the
/// pipeline's reaction and lateral contraction must equal the material's own uniaxial
/// response F = diag(λ, t, t), t solved here from P₂₂ = 0 by bisection.
#[test]
fn mooney_rivlin_cube_in_uniaxial_tension_matches_the_homogeneous_response() {
    use nalgebra::Matrix3;
    use tetfem_material::{Compressibility, Material, MooneyRivlin};
    let (c10, c01, kappa, stretch, side) = (2e5, 5e4, 5e6, 1.3, 0.1);
    let text = format!(
        r#"
[mesh]
box = {{ vertices = [3, 3, 3], spacing = 0.05 }}
[selection.x0]
side = "x_min"
[selection.x1]
side = "x_max"
[selection.y0]
side = "y_min"
[selection.z0]
side = "z_min"
[[material]]
model = "mooney_rivlin"
c10 = {c10:e}
c01 = {c01:e}
bulk = {kappa:e}
[[fix]]
selection = "x0"
components = ["x"]
[[fix]]
selection = "x1"
components = ["x"]
displacement = [{}, 0, 0]
[[fix]]
selection = "y0"
components = ["y"]
[[fix]]
selection = "z0"
components = ["z"]
[analysis]
model = "nonlinear"
load_steps = 3
rtol = 1e-12
[output]
directory = "out"
surface_stl = false
picture = false
"#,
        (stretch - 1.0) * side
    );
    let material = MooneyRivlin::new(c10, c01, Compressibility::Bulk(kappa)).unwrap();
    let p = |t: f64| material.first_piola(&Matrix3::from_diagonal(&[stretch, t, t].into())).unwrap();
    let (mut lo, mut hi) = (0.5, 1.0);
    assert!(p(lo)[(1, 1)] < 0.0 && p(hi)[(1, 1)] > 0.0, "the bracket holds the traction-free t");
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if p(mid)[(1, 1)] < 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let t = 0.5 * (lo + hi);
    let force = p(t)[(0, 0)] * side * side;
    assert!(t < 0.9, "a 30 % stretch contracts the cube visibly: t = {t}");
    // The mean Cauchy stress: σ₁₁ = P₁₁ λ / J, the lateral stresses zero.
    let mean_stress = p(t)[(0, 0)] * stretch / (stretch * t * t) / 3.0;

    for formulation in ["displacement", "mixed"] {
        let text = text.replace("[analysis]\n", &format!("[analysis]\nformulation = \"{formulation}\"\n"));
        let (dir, out) = run_text_in(&format!("mooney_rivlin_uniaxial_{formulation}"), &text);
        assert!(out.status.success(), "{formulation}: {}", String::from_utf8_lossy(&out.stderr));
        let s: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("out/summary.json")).unwrap()).unwrap();
        homogeneous_response_holds(&s, &dir, formulation, force, t, side, mean_stress);
    }
}

/// The checks of the Mooney–Rivlin cube for one formulation; the mixed one's pressure is
/// the whole mean stress, the isochoric part being deviatoric.
fn homogeneous_response_holds(
    s: &serde_json::Value,
    dir: &Path,
    formulation: &str,
    force: f64,
    t: f64,
    side: f64,
    mean_stress: f64,
) {
    let a = analysis(s, "nonlinear");
    assert_eq!(a["formulation"], formulation);
    assert_eq!(a["status"]["status"], "converged");
    let x1 = a["reactions"].as_array().unwrap().iter().find(|r| r["fix"] == "x1").unwrap();
    let reaction = f(&x1["force_n"][0]);
    assert!((reaction - force).abs() < 1e-6 * force, "{formulation}: reaction {reaction} N, homogeneous {force} N");
    let m = vtu(&dir.join("out"));
    let pressure = m.cell_data.iter().find(|c| c.name == "pressure").map(|c| c.values.as_slice());
    match formulation {
        "mixed" => {
            let pressure = pressure.expect("a mixed run writes pressure");
            assert_eq!(pressure.len(), 2 * 2 * 2 * 5);
            assert!(mean_stress > 1e5, "the stretch is large enough to matter: {mean_stress} Pa");
            for &p in pressure {
                assert!((p - mean_stress).abs() < 1e-6 * mean_stress, "pressure {p} Pa, mean stress {mean_stress} Pa");
            }
        }
        _ => assert!(pressure.is_none(), "{formulation} writes no pressure"),
    }
    let u = point_array(&m, "displacement");
    let mut far = 0;
    for (i, x) in m.points.iter().enumerate() {
        for c in 1..3 {
            let expected = (t - 1.0) * x[c];
            assert!(
                (u[3 * i + c] - expected).abs() < 1e-6 * side,
                "{formulation}: node {i} u{c} = {}, homogeneous {expected}",
                u[3 * i + c]
            );
            far += usize::from(x[c] > 0.99 * side);
        }
    }
    assert_eq!(far, 2 * 9, "nodes on y_max and z_max");
}

/// The example scene's column, coarser (one 10-node element across, 1 cm × 20 cm): its
/// Euler load is π²EI/(2L)² = 0.0514 N, half the scene's full load.
fn coarse_column(extra_analysis: &str, force: &str) -> String {
    let scene = std::fs::read_to_string(repo().join("data/scenes/buckling_column.toml")).unwrap();
    let scene = scene
        .replace("vertices = [3, 3, 41], spacing = 0.005", "vertices = [2, 2, 21], spacing = 0.01")
        .replace("total_force = [0.001028, 0, -0.1028]", force)
        .replace("directory = \"out/buckling_column\"", "directory = \"res\"");
    assert!(scene.contains("spacing = 0.01") && scene.contains("directory = \"res\""), "the example scene changed");
    let analysis = scene.find("[analysis]").unwrap();
    let output = scene.find("[output]").unwrap();
    format!("{}[analysis]\nmodel = \"nonlinear\"\n{extra_analysis}\n{}", &scene[..analysis], &scene[output..])
}

/// Arc-length continuation of the imperfect column (a sideways 1 % of the load): the path
/// file has every converged point from rest to the full load, stable throughout, and the
/// load at which the top has moved sideways by a tenth of the length is just below
/// Euler's: the imperfection's amplification 1/(1 − P/P_E) of the sideways deflection
/// 0.01·P L³/(3EI) reaches 0.1 L at P ≈ 0.92 P_E, and the coarse mesh is 0.8 % stiff.
#[test]
fn arc_length_follows_the_imperfect_column_past_its_euler_load() {
    let text = coarse_column(
        "control = \"arc_length\"\narc_length_initial_increment = 0.1\n",
        "total_force = [0.001028, 0, -0.1028]",
    );
    let (dir, out) = run_text_in("arc_length_column", &text);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    let dir = dir.join("res");
    for f in ["path.csv", "path.svg", "path.png", "result.vtu", "summary.json"] {
        assert!(dir.join(f).exists(), "{f} missing: {err}");
    }
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    let a = &s["analyses"][0];
    assert_eq!(a["load_factor_reached"].as_f64(), Some(1.0));
    let path = a["arc_length_path"].as_array().unwrap();
    let csv = std::fs::read_to_string(dir.join("path.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + path.len(), "{csv}");
    // (load factor, sideways displacement of the top)
    let points: Vec<(f64, f64)> = path
        .iter()
        .map(|p| (p["load_factor"].as_f64().unwrap(), p["probe_displacement_m"][0].as_f64().unwrap()))
        .collect();
    assert_eq!(points[0], (0.0, 0.0));
    assert_eq!(points.last().unwrap().0, 1.0);
    assert!(path.iter().all(|p| p["negative_eigenvalues"].as_u64() == Some(0)), "an imperfect column stays stable");
    assert!(a["stability_changes"].as_array().unwrap().is_empty());
    let tenth = points.iter().find(|p| p.1 > 0.1 * 0.2).expect("the top never moves 2 cm sideways");
    let ratio = tenth.0 / 0.5;
    assert!((0.85..1.02).contains(&ratio), "sideways 2 cm at {ratio:.3} of Euler's load: {points:?}");
    // The equilibrium at full load balances: reactions against the applied load.
    assert!(a["load_imbalance_relative"].as_f64().unwrap() < 1e-8);
}

/// Load control of the perfect column to 1.5 times its Euler load with `stability`:
/// the warning and the summary bracket the buckling load between two converged steps
/// (the two bending modes of the square section at once), and the straight column past
/// it, an unstable equilibrium with nothing to nudge it sideways, cannot be carried to the
/// full load: exit 2 with the partial result.
#[test]
fn load_control_with_stability_brackets_the_buckling_load() {
    let text =
        coarse_column("load_steps = 6\nstability = true\nmin_load_increment = 0.02\n", "total_force = [0, 0, -0.0771]");
    let dir = out_dir("stability_column");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("scene.toml"), &text).unwrap();
    // Not quiet: the warning is part of what is tested.
    let out = tetfem(&["run", "scene.toml"], &dir);
    let err = String::from_utf8_lossy(&out.stderr);
    let dir = dir.join("res");
    let file = if out.status.success() { "summary.json" } else { "summary.partial.json" };
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join(file)).unwrap()).unwrap();
    let changes = s["analyses"][0]["stability_changes"].as_array().unwrap().clone();
    assert_eq!(changes.len(), 1, "{changes:?}");
    let (from, to) = (changes[0]["from_load_factor"].as_f64().unwrap(), changes[0]["to_load_factor"].as_f64().unwrap());
    assert_eq!(changes[0]["negative_eigenvalues"], serde_json::json!([0, 2]));
    // The mesh's buckling load, 0.0517 N (verification::buckling), of the 0.0771 N applied.
    let critical = 0.05175 / 0.0771;
    assert!(from < critical && critical < to, "{from} .. {to} does not bracket {critical}");
    assert!(err.contains("negative eigenvalues went from 0 to 2"), "{err}");
    assert!(err.contains("control = \"arc_length\""), "{err}");
    assert_eq!(out.status.code(), Some(2), "{err}");
}

/// The example arch (`data/scenes/snap_arch.toml`, its mesh a TetGen file) snaps
/// through: its path has the limit point and the valley that
/// `verification::snap_through` checks against displacement control on the same arch
/// built in memory (0.6448 and 0.3947 of the load there, sampled), with the eigenvalue
/// count 0, 1, 0 and both changes reported.
#[test]
fn example_arch_snaps_through_under_arc_length_control() {
    let (dir, summary) = run_scene("snap_arch.toml");
    let a = &summary["analyses"][0];
    assert_eq!(a["load_factor_reached"].as_f64(), Some(1.0));
    let path = a["arc_length_path"].as_array().unwrap();
    let lam: Vec<f64> = path.iter().map(|p| p["load_factor"].as_f64().unwrap()).collect();
    let peak = (1..lam.len() - 1).find(|&k| lam[k + 1] < lam[k]).expect("no limit point");
    let valley = lam[peak..].iter().copied().fold(f64::INFINITY, f64::min);
    assert!((lam[peak] - 0.645).abs() < 0.01, "limit load factor {}", lam[peak]);
    assert!((valley - 0.39).abs() < 0.02, "valley {valley}");
    let changes = a["stability_changes"].as_array().unwrap();
    assert_eq!(changes.len(), 2, "{changes:?}");
    assert_eq!(changes[0]["negative_eigenvalues"], serde_json::json!([0, 1]));
    assert_eq!(changes[1]["negative_eigenvalues"], serde_json::json!([1, 0]));
    for f in ["path.csv", "path.svg", "path.png"] {
        assert!(dir.join(f).exists(), "{f}");
    }
}

/// The bracket's pressed top is an open surface (its edges are free), so the symmetric
/// part of the pressure's load stiffness is not the whole tangent: with `solver = "lu"`
/// Newton gets the exact, non-symmetric tangent and converges quadratically. Measured:
/// 5 + 5 iterations against 8 + 10 over the two load steps, the same displacements.
#[test]
fn exact_follower_tangent_with_lu_converges_in_fewer_iterations() {
    let nonlinear = |s: String| s.replace("model = [\"linear\", \"nonlinear\"]", "model = \"nonlinear\"");
    let (_, sym) = run_edited("bracket.toml", "symmetric", nonlinear);
    let (_, lu) =
        run_edited("bracket.toml", "lu", |s| nonlinear(s).replace("load_steps = 2", "load_steps = 2\nsolver = \"lu\""));
    let (a, b) = (&sym["analyses"][0], &lu["analyses"][0]);
    assert_eq!(b["solver"], "lu");
    let (n_sym, n_lu) = (f(&a["newton_iterations"]), f(&b["newton_iterations"]));
    assert!(n_lu <= 12.0 && n_sym >= 16.0, "LU {n_lu} iterations, symmetric {n_sym}");
    let (u_sym, u_lu) = (f(&a["max_displacement_m"]), f(&b["max_displacement_m"]));
    assert!((u_sym - u_lu).abs() < 1e-8 * u_sym, "{u_sym} vs {u_lu}");
}

/// The swaying jelly (`data/scenes/jelly_sway.toml`): every step converges, the series and
/// the energy table are written, and the energy balance kinetic + elastic − work holds
/// to 0.5 % of the energy moved (measured 0.06 %; Newmark conserves it only for linear
/// systems), to 1e-7 with the energy-conserving midpoint; linearized, it holds to roundoff, with Rayleigh damping too once the
/// dissipated energy is counted, and with the loads ramped up (their work summed step by
/// step). A static scene writes none of it.
#[test]
fn a_motion_writes_its_series_and_keeps_its_energy_balance() {
    let linear = ("model = \"nonlinear\"", "model = \"linear\"");
    let damped = ("output_every = 10", "output_every = 10\nrayleigh = [5.0, 1e-3]");
    let ramped = ("output_every = 10", "output_every = 10\nload_ramp = 0.1");
    let conserving = ("integrator = \"newmark\"", "integrator = \"energy_conserving\"");
    let cases = [
        ("nonlinear", vec![]),
        ("conserving", vec![conserving]),
        ("linear", vec![linear]),
        ("damped", vec![linear, damped]),
        ("ramped", vec![linear, ramped]),
    ];
    for (tag, edits) in cases {
        let (dir, s) =
            run_edited("jelly_sway.toml", tag, |t| edits.iter().fold(t, |t, (from, to)| t.replace(from, to)));
        let a = &s["analyses"][0];
        assert_eq!(a["dynamics"]["steps_done"], 80, "{tag}: {a}");
        assert!((f(&a["dynamics"]["time_reached_s"]) - 0.4).abs() < 1e-9, "{tag}");
        for n in [0, 10, 40, 80] {
            assert!(dir.join(format!("result_{n:05}.vtu")).exists(), "{tag}: step {n} not written");
        }
        for f in ["energy.png", "energy.svg", "probe.png", "probe.svg", "surface.stl", "picture.svg"] {
            assert!(dir.join(f).exists(), "{tag}: no {f}");
        }
        let pvd = std::fs::read_to_string(dir.join("result.pvd")).unwrap();

        assert_eq!(pvd.matches("<DataSet").count(), 9, "{tag}: {pvd}");
        let csv = std::fs::read_to_string(dir.join("energy.csv")).unwrap();
        let rows: Vec<Vec<f64>> =
            csv.lines().skip(1).map(|l| l.split(',').map(|v| v.parse().unwrap()).collect()).collect();
        assert_eq!(rows.len(), 81);
        let moved = rows.iter().map(|r| r[2] + r[3]).fold(0.0, f64::max);
        let worst = rows.iter().map(|r| r[7].abs()).fold(0.0, f64::max);
        let bound = match tag {
            "nonlinear" => 5e-3,
            // The discrete gradient makes the work of the elastic forces exact: what is
            // left is Newton's tolerance.
            "conserving" => 1e-7,
            _ => 1e-9,
        };
        if tag == "damped" {
            // The balance counts what damping dissipated, a good part of the energy moved.
            let dissipated = rows.last().unwrap()[6];
            assert!(dissipated > 0.1 * moved, "damped: dissipated {dissipated:e} of {moved:e}");
        }
        assert!(moved > 0.0 && worst < bound * moved, "{tag}: balance off by {worst:e} of {moved:e}");
        assert!(rows.iter().skip(1).all(|r| r[8] >= 1.0), "{tag}: a step without a Newton iteration");
    }
    let (dir, _) = run_scene("block_gravity.toml");
    assert!(!dir.join("energy.csv").exists() && !dir.join("result.pvd").exists(), "a static scene writes a series");
}
