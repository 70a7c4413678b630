//! `solver = "petsc"` under `mpirun` (built with `--features petsc`): the course beam, a
//! 10-node block and the bracket under follower pressure on 1, 2 and 3 processes against
//! the serial direct solve, and the same bits from two runs on the same number of
//! processes.

use crate::common::{out_dir, repo};
use crate::scenes::{point_array, vtu};
use std::path::Path;
use std::process::Command;

/// The course beam (linear and Neo-Hookean) with `solver`, each Newton system solved to
/// 1e-10 so that Newton takes the direct solver's iterations.
fn beam_scene(solver: &str) -> String {
    let beam = std::fs::read_to_string(repo().join("data/scenes/beam.toml")).unwrap();
    beam.replace(
        "model = [\"linear\", \"nonlinear\"]",
        &format!("model = [\"linear\", \"nonlinear\"]\nsolver = \"{solver}\"\ninexact_newton = false\ncg_rtol = 1e-10"),
    )
}

/// A 10-node Neo-Hookean block (ν = 0.45) squeezed by a prescribed motion of its top.
fn block_scene(solver: &str) -> String {
    format!(
        r#"[mesh]
box = {{ vertices = [5, 4, 6], spacing = 0.02 }}
order = 2
[selection.bottom]
side = "z_min"
[selection.top]
side = "z_max"
[[material]]
model = "neohookean"
youngs = 1e6
poisson = 0.45
[[fix]]
selection = "bottom"
[[fix]]
selection = "top"
components = ["z"]
displacement = [0, 0, -0.02]
[analysis]
model = "nonlinear"
load_steps = 2
solver = "{solver}"
inexact_newton = false
cg_rtol = 1e-11
"#
    )
}

/// Runs `tetfem run scene` on `ranks` processes (`None`: without mpirun) into `out`.
fn run(scene: &Path, out: &Path, ranks: Option<usize>) {
    let tetfem = env!("CARGO_BIN_EXE_tetfem");
    let mut command = match ranks {
        Some(n) => {
            let mut c = Command::new("mpirun");
            c.args(["--allow-run-as-root", "--oversubscribe", "-n", &n.to_string(), tetfem]);
            c
        }
        None => Command::new(tetfem),
    };
    let output = command
        .args(["run", "--quiet", "--out"])
        .arg(out)
        .arg(scene)
        .output()
        .expect("mpirun runs (Open MPI is installed with petsc-dev)");
    assert!(
        output.status.success(),
        "{ranks:?} ranks: {}\n{}",
        String::from_utf8_lossy(&output.stdout),
        String::from_utf8_lossy(&output.stderr)
    );
}

fn summary(out: &Path) -> serde_json::Value {
    summary_of(&out.join("summary.json"))
}

/// max |u − u_ref| / max |u_ref|.
fn relative_difference(u: &[f64], reference: &[f64]) -> f64 {
    let scale = reference.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    u.iter().zip(reference).fold(0.0f64, |m, (a, b)| m.max((a - b).abs())) / scale
}

/// Runs `scene` with the direct solver and with PETSc on each of `ranks` (and twice on
/// the last); compares displacements and Newton iterations of each analysis folder in
/// `analyses` ("" for a scene of one analysis).
fn compare(name: &str, scene: impl Fn(&str) -> String, analyses: &[&str], ranks: &[Option<usize>]) {
    let dir = out_dir("petsc", name);
    std::fs::create_dir_all(&dir).unwrap();
    let (direct, petsc) = (dir.join("direct.toml"), dir.join("petsc.toml"));
    std::fs::write(&direct, scene("direct")).unwrap();
    std::fs::write(&petsc, scene("petsc")).unwrap();
    run(&direct, &dir.join("direct"), None);
    let reference = summary(&dir.join("direct"));
    let mut previous: Vec<Vec<f64>> = Vec::new();
    for (k, &n) in ranks.iter().chain(ranks.last()).enumerate() {
        let out = dir.join(format!("petsc-{k}"));
        run(&petsc, &out, n);
        let s = summary(&out);
        for (a, analysis) in analyses.iter().enumerate() {
            let (got, want) = (&s["analyses"][a], &reference["analyses"][a]);
            assert_eq!(got["status"]["status"], "converged", "{name} {analysis} on {n:?}: {got}");
            assert!(got["solver"].as_str().unwrap().starts_with("petsc"), "{}", got["solver"]);
            assert_eq!(got["distributed"]["ranks"], n.unwrap_or(1));
            assert_eq!(got["newton_iterations"], want["newton_iterations"], "{name} {analysis} on {n:?} ranks");
            let u = point_array(&vtu(&out.join(analysis)), "displacement").to_vec();
            let u_ref = point_array(&vtu(&dir.join("direct").join(analysis)), "displacement").to_vec();
            let diff = relative_difference(&u, &u_ref);
            assert!(diff < 1e-8, "{name} {analysis} on {n:?} ranks: {diff:e} from the direct solve");
            if k == ranks.len() {
                // The second run on the same number of processes: the same bits.
                let same = previous[a].iter().zip(&u).all(|(p, u)| p.to_bits() == u.to_bits());
                assert!(same, "{name} {analysis}: two runs on {n:?} ranks differ");
            } else if k + 1 == ranks.len() {
                previous.push(u);
            }
        }
    }
}

#[test]
fn the_course_beam_over_one_two_and_three_processes_is_the_direct_solve() {
    compare("beam", beam_scene, &["linear", "nonlinear"], &[None, Some(2), Some(3)]);
}

#[test]
fn a_ten_node_block_over_two_processes_is_the_direct_solve() {
    compare("block", block_scene, &[""], &[Some(2)]);
}

/// The bracket (a TetGen mesh) under follower pressure on its open top face, whose load
/// stiffness each process adds for its own rows only.
fn bracket_scene(solver: &str) -> String {
    let scenes = repo().join("data/scenes");
    let text = std::fs::read_to_string(scenes.join("bracket.toml")).unwrap();
    let mesh = scenes.join("../meshes/bracket.1.node");
    text.replace("\"../meshes/bracket.1.node\"", &format!("{:?}", mesh.display().to_string())).replace(
        "model = [\"linear\", \"nonlinear\"]",
        &format!("model = [\"linear\", \"nonlinear\"]\nsolver = \"{solver}\"\ninexact_newton = false\ncg_rtol = 1e-11"),
    )
}

#[test]
fn the_bracket_under_follower_pressure_over_three_processes_is_the_direct_solve() {
    compare("bracket", bracket_scene, &["linear", "nonlinear"], &[Some(3)]);
}

#[test]
fn a_formulation_that_cannot_be_split_is_refused_with_the_reason() {
    let dir = out_dir("petsc", "refused");
    std::fs::create_dir_all(&dir).unwrap();
    let scene = dir.join("mixed.toml");
    std::fs::write(&scene, beam_scene("petsc").replace("[analysis]", "[analysis]\nformulation = \"mixed\"")).unwrap();
    let output = Command::new(env!("CARGO_BIN_EXE_tetfem"))
        .args(["run", "--quiet", "--out"])
        .arg(dir.join("out"))
        .arg(&scene)
        .output()
        .unwrap();
    assert!(!output.status.success());
    let err = String::from_utf8_lossy(&output.stderr);
    assert!(err.contains("averages volumes over patches"), "{err}");
}

#[test]
fn petsc_options_win_and_a_stopped_solve_is_kept_as_unconverged_on_every_process() {
    let dir = out_dir("petsc", "stopped");
    std::fs::create_dir_all(&dir).unwrap();
    let scene = dir.join("stopped.toml");
    let text = beam_scene("petsc")
        .replace("model = [\"linear\", \"nonlinear\"]", "model = \"linear\"")
        .replace("cg_rtol = 1e-10", "cg_rtol = 1e-10\npetsc_options = \"-ksp_max_it 3\"");
    std::fs::write(&scene, text).unwrap();
    let output = Command::new("mpirun")
        .args([
            "--allow-run-as-root",
            "--oversubscribe",
            "-n",
            "2",
            env!("CARGO_BIN_EXE_tetfem"),
            "run",
            "--quiet",
            "--out",
        ])
        .arg(dir.join("out"))
        .arg(&scene)
        .output()
        .unwrap();
    // tetfem's exit code for "computed but not converged", passed on by mpirun.
    assert_eq!(output.status.code(), Some(2), "{}", String::from_utf8_lossy(&output.stderr));
    let s = summary_of(&dir.join("out").join("summary.unconverged.json"));
    let a = &s["analyses"][0];
    assert_eq!(a["cg_iterations"], 3, "-ksp_max_it 3 limits KSP: {a}");
    assert!(dir.join("out/result.unconverged.vtu").exists());
}

fn summary_of(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}
