//! End-to-end tests: run the `tetfem` binary and check what it writes against the
//! figures of the original reference code and against physics.

use crate::common::{repo, tetfem_in};
use std::path::{Path, PathBuf};
use std::process::Output;

fn tetfem(args: &[&str]) -> Output {
    tetfem_in(args, &repo())
}

/// A fresh output directory for one test.
fn out_dir(name: &str) -> PathBuf {
    crate::common::out_dir("e2e", name)
}

fn run_beam(name: &str, extra: &[&str]) -> (PathBuf, Output) {
    let dir = out_dir(name);
    let mut args = vec!["beam", "--quiet", "--out", dir.to_str().unwrap()];
    args.extend_from_slice(extra);
    let output = tetfem(&args);
    (dir, output)
}

fn summary(dir: &Path, file: &str) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join(file)).unwrap_or_else(|e| panic!("{file}: {e}"));
    serde_json::from_str(&text).unwrap()
}

/// Deformed positions as the six-decimal strings of the TetGen .node output.
fn node_line(dir: &Path, file: &str, vertex: usize) -> Vec<f64> {
    let text = std::fs::read_to_string(dir.join(file)).unwrap();
    let line = text.lines().nth(vertex + 1).unwrap();
    line.split_whitespace().skip(1).map(|s| s.parse().unwrap()).collect()
}

fn six(v: f64) -> String {
    format!("{v:.6}")
}

/// The reference code's figures for the 4×2×2 Legacy5 beam: vertex (3, 0, 0) and the
/// largest displacement magnitude. The reference code computed that magnitude from its
/// six-decimal STL coordinates, so it is checked both that way (exactly, to its 7 digits)
/// and against our unrounded value (to the 5e-7 that rounding the coordinates can move it).
fn check_course_beam(model: &str, vertex_3_0_0: [&str; 3], max_displacement: f64) {
    let (dir, output) =
        run_beam(&format!("course-{model}"), &["--vertices", "4", "2", "2", "--split", "legacy5", "--model", model]);
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    // Vertex (3, 0, 0) has index 3·2·2 = 12.
    let p = node_line(&dir, "deformed.node", 12);
    assert_eq!([six(p[0]), six(p[1]), six(p[2])], vertex_3_0_0.map(String::from), "{model}");
    let stl = std::fs::read_to_string(dir.join("deformed.stl")).unwrap();
    let needle = format!("vertex {} {} {}", vertex_3_0_0[0], vertex_3_0_0[1], vertex_3_0_0[2]);
    assert!(stl.contains(&needle), "deformed.stl lacks {needle}");
    // Largest |u| from the rounded coordinates, as the reference code computed it.
    let h = 0.025;
    let mut rounded_max: f64 = 0.0;
    for v in 0..16 {
        let p = node_line(&dir, "deformed.node", v);
        let rest = [(v / 4) as f64 * h, ((v / 2) % 2) as f64 * h, (v % 2) as f64 * h];
        let u: f64 = (0..3).map(|c| (six(p[c]).parse::<f64>().unwrap() - rest[c]).powi(2)).sum::<f64>().sqrt();
        rounded_max = rounded_max.max(u);
    }
    assert_eq!(format!("{rounded_max:.7}"), format!("{max_displacement:.7}"), "{model}");
    let s = summary(&dir, "summary.json");
    let ours = s["max_displacement_m"].as_f64().unwrap();
    assert!((ours - max_displacement).abs() < 5e-7, "{model}: {ours} vs {max_displacement}");
    assert_eq!(s["status"]["status"], "converged");
    assert_eq!(s["free_dofs"], 36);
}

#[test]
fn course_beam_linear_matches_reference() {
    check_course_beam("linear", ["0.070170", "-0.002978", "-0.022892"], 0.0235848);
}

#[test]
fn course_beam_neohookean_matches_reference() {
    check_course_beam("neohookean", ["0.068718", "-0.002315", "-0.020766"], 0.0218186);
}

#[test]
fn dump_k_matches_course_stiffness() {
    let dir = out_dir("dump-k");
    std::fs::create_dir_all(&dir).unwrap();
    let k_path = dir.join("k.txt");
    let (_, output) = run_beam(
        "dump-k-run",
        &["--vertices", "4", "2", "2", "--split", "legacy5", "--dump-k", k_path.to_str().unwrap()],
    );
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    let text = std::fs::read_to_string(&k_path).unwrap();
    let rows: Vec<Vec<&str>> = text.lines().map(|l| l.split(' ').collect()).collect();
    assert_eq!(rows.len(), 36);
    assert!(rows.iter().all(|r| r.len() == 36));
    // K[0][0] = h (29/12 μ + λ/3) = 466954.0229885 for the free vertex (1, 0, 0).
    assert_eq!(rows[0][0], "466954.022989");
    let k: Vec<Vec<f64>> = rows.iter().map(|r| r.iter().map(|v| v.parse().unwrap()).collect()).collect();
    for i in 0..36 {
        for j in 0..36 {
            assert!((k[i][j] - k[j][i]).abs() <= 1e-6, "K not symmetric at ({i}, {j})");
        }
    }
    // Too large to print densely: refused with a message naming the limit.
    let (_, output) = run_beam("dump-k-big", &["--dump-k", k_path.to_str().unwrap()]);
    assert!(!output.status.success());
    let err = String::from_utf8_lossy(&output.stderr);
    assert!(err.contains("3000") && err.contains("--dump-k"), "{err}");
}

#[test]
fn default_beam_neohookean_legacy5_converges_in_at_most_12_iterations() {
    let (dir, output) = run_beam("nh-20", &["--model", "neohookean", "--split", "legacy5"]);
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    let s = summary(&dir, "summary.json");
    let iterations = s["iterations"].as_u64().unwrap();
    assert!(iterations <= 12, "{iterations} Newton iterations");
    assert_eq!(s["vertices"], 1280);
    assert_eq!(s["free_dofs"], 3648);
    let log = s["newton_log"].as_array().unwrap();
    assert!(log.last().unwrap()["relative_residual"].as_f64().unwrap() <= 1e-9);
}

#[test]
fn outputs_are_complete_and_consistent() {
    let (dir, output) = run_beam("outputs", &["--vertices", "6", "3", "4"]);
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    let s = summary(&dir, "summary.json");
    let tets = s["tets"].as_u64().unwrap() as usize;
    // Reference-layout STL: four facets per tet in the reference code's exact text layout.
    let stl = std::fs::read_to_string(dir.join("deformed.stl")).unwrap();
    let lines: Vec<&str> = stl.lines().collect();
    assert_eq!(lines[0], "solid tet_mesh");
    assert_eq!(lines[1], "facet normal 0 0 0");
    assert_eq!(lines[2], "outer loop");
    assert!(lines[3].starts_with("vertex "));
    assert_eq!(lines[6], "endloop");
    assert_eq!(lines[7], "endfacet");
    assert_eq!(*lines.last().unwrap(), "endsolid");
    assert_eq!(lines.len(), 2 + 4 * tets * 7);
    // TetGen output reads back as a valid mesh of the same size.
    let tg = tetfem_io::read_tetgen(dir.join("deformed.node"), dir.join("mesh.ele")).unwrap();
    assert_eq!(tg.mesh.num_tets(), tets);
    assert_eq!(tg.mesh.num_vertices(), 72);
    assert_eq!(tg.report.reoriented, 0, "the deformed mesh has no inverted tets");
    // The boundary surface is watertight: every edge is shared by exactly two triangles,
    // in opposite directions.
    let surface = tetfem_io::read_stl(dir.join("surface.stl")).unwrap();
    assert_eq!(surface.triangles.len(), 2 * 2 * (5 * 2 + 2 * 3 + 3 * 5));
    let mut edges = std::collections::HashMap::new();
    for t in &surface.triangles {
        for k in 0..3 {
            *edges.entry((t[k], t[(k + 1) % 3])).or_insert(0) += 1;
        }
    }
    assert!(edges.iter().all(|(&(a, b), &n)| n == 1 && edges.get(&(b, a)) == Some(&1)));
}

/// With one Newton iteration allowed no increment converges, down to the smallest: the
/// run exits 2 and keeps the last converged state, the rest state, marked partial.
#[test]
fn run_that_reaches_no_load_says_so_and_keeps_the_rest_state() {
    let (dir, output) =
        run_beam("unconverged", &["--vertices", "6", "3", "3", "--model", "neohookean", "--max-iterations", "1"]);
    assert_eq!(output.status.code(), Some(2));
    let err = String::from_utf8_lossy(&output.stderr);
    assert!(err.contains("did not converge") && err.contains("reached 0.0000 % of the load"), "{err}");
    assert!(err.contains("files marked 'partial'"), "{err}");
    let s = summary(&dir, "summary.partial.json");
    assert_eq!(s["status"]["status"], "not_converged");
    assert_eq!(s["load_factor_reached"], 0.0);
    let reason = &s["status"]["reason"];
    assert_eq!(reason["kind"], "load_not_reached", "{reason}");
    assert_eq!(reason["load_factor"], 0.0, "{reason}");
    let cause = &reason["cause"];
    assert_eq!(cause["kind"], "iteration_limit", "{reason}");
    assert_eq!(cause["iterations"], 1, "{reason}");
    assert!(cause["residual"].as_f64().unwrap() > cause["tolerance"].as_f64().unwrap(), "{reason}");
    let log = s["newton_log"].as_array().unwrap();
    assert_eq!(log.last().unwrap()["notes"][0]["event"], "iteration_limit");
    assert_eq!(log.last().unwrap()["note"], "iteration limit");
    // Rest positions: zero displacement.
    assert_eq!(s["max_displacement_m"], 0.0);
    for f in ["deformed.partial.stl", "surface.partial.stl", "deformed.partial.node"] {
        assert!(dir.join(f).exists(), "{f}");
    }
    assert!(!dir.join("summary.json").exists() && !dir.join("deformed.stl").exists());
}

#[test]
fn bad_input_gets_a_clear_error() {
    for (args, expect) in [
        (vec!["--poisson", "0.5"], "Poisson"),
        (vec!["--youngs", "-3"], "Young"),
        (vec!["--vertices", "1", "2", "2"], "at least 2"),
        (vec!["--spacing", "0"], "spacing"),
    ] {
        let (_, output) = run_beam("bad", &args);
        assert!(!output.status.success(), "{args:?}");
        let err = String::from_utf8_lossy(&output.stderr);
        assert!(err.contains(expect), "{args:?}: {err}");
    }
}

/// Near the solution the energy decrease of a Newton step falls below the roundoff of the
/// energy itself; a pure energy test then rejects good steps and, with the residual
/// fallback disabled, stalls on this beam orders of magnitude above the rtol asked here.
#[test]
fn newton_does_not_stall_at_energy_roundoff() {
    let (dir, output) = run_beam("nh-tight", &["--model", "neohookean", "--rtol", "1e-11", "--max-iterations", "12"]);
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    let s = summary(&dir, "summary.json");
    let log = s["newton_log"].as_array().unwrap();
    assert!(log.last().unwrap()["relative_residual"].as_f64().unwrap() <= 1e-11);
    assert!(log.iter().any(|it| it["note"].as_str().unwrap().contains("within roundoff")));
}

/// `tetfem beam` is the scene its flags describe run through `tetfem run`'s stages: the same
/// beam written as a scene gives the same deformed mesh, bit for bit (six-decimal files and
/// the unrounded largest displacement).
#[test]
fn beam_is_the_scene_its_flags_describe() {
    let (beam, output) = run_beam("as-scene-beam", &["--vertices", "6", "3", "4", "--model", "neohookean"]);
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    let dir = out_dir("as-scene-run");
    std::fs::create_dir_all(&dir).unwrap();
    // Clamped where x ≤ h/2; loaded where x > (⌊6/2⌋ − 1)·h − h/2 = 0.0375 and z < h/2.
    let scene = format!(
        r#"
[mesh]
box = {{ vertices = [6, 3, 4], spacing = 0.025 }}
[selection.clamp]
side = "x_min"
[selection.load]
box = {{ min = [0.0375, -1, -1], max = [1, 1, 0.0125] }}
[[material]]
model = "neohookean"
youngs = 1e7
poisson = 0.45
[[fix]]
selection = "clamp"
[[load]]
selection = "load"
node_force = [0, 0, -50]
[analysis]
model = "nonlinear"
[output]
directory = "{}"
course_stl = true
tetgen = true
"#,
        dir.join("out").display()
    );
    let path = dir.join("beam.toml");
    std::fs::write(&path, scene).unwrap();
    let output = tetfem(&["run", "--quiet", path.to_str().unwrap()]);
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    for f in ["deformed.node", "deformed.stl", "surface.stl"] {
        let (a, b) = (std::fs::read(beam.join(f)).unwrap(), std::fs::read(dir.join("out").join(f)).unwrap());
        assert!(a == b, "{f} differs");
    }
    let (b, r) = (summary(&beam, "summary.json"), summary(&dir.join("out"), "summary.json"));
    let r = &r["analyses"][0];
    assert_eq!(
        b["max_displacement_m"].as_f64().unwrap().to_bits(),
        r["max_displacement_m"].as_f64().unwrap().to_bits()
    );
    assert_eq!(b["iterations"], r["newton_iterations"]);
    assert_eq!(b["free_dofs"], r["free_dofs"]);
}

/// Issue 10 item 7 through the binary: the 10×4×4 Neo-Hookean beam with node forces from
/// 1e-9 N to 100 N, one load step each. Every run exits 0, converged, in at most 15 Newton
/// iterations; −0.1 N and −1e-6 N used to exit 2.
#[test]
fn neohookean_beam_converges_for_node_forces_over_eleven_orders_of_magnitude() {
    for k in -9..=2 {
        let force = format!("--node-force=-1e{k}");
        let (dir, output) =
            run_beam(&format!("sweep{k}"), &["--vertices", "10", "4", "4", "--model", "neohookean", &force]);
        assert_eq!(output.status.code(), Some(0), "{force}: {}", String::from_utf8_lossy(&output.stderr));
        let s = summary(&dir, "summary.json");
        assert_eq!(s["status"]["status"], "converged", "{force}");
        let iterations = s["iterations"].as_u64().unwrap();
        assert!(iterations <= 15, "{force}: {iterations} Newton iterations");
    }
}

/// Issue 10 item 2 through the binary: a finite but overflowing force is computed and
/// reported as not converged (exit 2, files marked), never as a solution; a non-finite one
/// is refused before any work (exit 1).
#[test]
fn overflowing_and_non_finite_forces_are_never_a_solution() {
    let (dir, output) =
        run_beam("force-1e160", &["--vertices", "5", "3", "3", "--model", "neohookean", "--node-force=1e160"]);
    assert_eq!(output.status.code(), Some(2), "{}", String::from_utf8_lossy(&output.stderr));
    assert!(!dir.join("summary.json").exists());
    // No increment down to the smallest is finite: nothing of the load is reached.
    let s = summary(&dir, "summary.partial.json");
    assert_eq!(s["status"]["status"], "not_converged");
    assert_eq!(s["load_factor_reached"], 0.0);
    let (dir, output) = run_beam("force-inf", &["--vertices", "5", "3", "3", "--node-force=inf"]);
    assert_eq!(output.status.code(), Some(1), "{}", String::from_utf8_lossy(&output.stderr));
    assert!(String::from_utf8_lossy(&output.stderr).contains("--node-force inf"));
    assert!(!dir.exists(), "a refused run leaves nothing behind");
}
