//! `solver = "petsc"` under `mpirun` (built with `--features petsc`): the course beam, a
//! 10-node block and the bracket under follower pressure on 1, 2 and 3 processes against
//! the serial direct solve, the swaying jelly's motion likewise, and the same bits from two
//! runs on the same number of processes (and from a motion killed and resumed).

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

/// The swaying jelly (Newmark, consistent mass) linearized and Neo-Hookean with `solver`,
/// 0.1 s in 20 steps unless `edits` say otherwise, each Newton system solved to 1e-11.
fn jelly_scene(solver: &str, edits: &[(&str, &str)]) -> String {
    let text = std::fs::read_to_string(repo().join("data/scenes/jelly_sway.toml")).unwrap();
    let analysis =
        format!("model = [\"linear\", \"nonlinear\"]\nsolver = \"{solver}\"\ninexact_newton = false\ncg_rtol = 1e-11");
    let base = [("model = \"nonlinear\"", analysis.as_str()), ("duration = 0.4", "duration = 0.1")];
    base.iter().chain(edits).fold(text, |t, (from, to)| {
        assert!(t.contains(from), "the jelly scene has no {from:?}");
        t.replacen(from, to, 1)
    })
}

/// A motion's `energy.csv` in `dir`, column by column.
fn energy_table(dir: &Path) -> std::collections::HashMap<String, Vec<f64>> {
    crate::common::energy_table(&dir.join("energy.csv"))
}

/// The jelly's motion, linearized (its step matrix factored once: PETSc's set-up reused
/// on every process at once) and Neo-Hookean (Newton per step), on one and two processes
/// against the serial direct solver: the energies of every step and the last state's
/// displacements to 1e-8, the same Newton iterations per step; two runs on two
/// processes give the same bits.
#[test]
fn a_motion_over_one_and_two_processes_is_the_direct_one() {
    let dir = out_dir("petsc", "motion");
    std::fs::create_dir_all(&dir).unwrap();
    let (direct, petsc) = (dir.join("direct.toml"), dir.join("petsc.toml"));
    std::fs::write(&direct, jelly_scene("direct", &[])).unwrap();
    std::fs::write(&petsc, jelly_scene("petsc", &[])).unwrap();
    run(&direct, &dir.join("direct"), None);
    let reference = summary(&dir.join("direct"));
    let last = "result_00020.vtu";
    let ranks = [None, Some(2), Some(2)];
    for (k, &n) in ranks.iter().enumerate() {
        let out = dir.join(format!("petsc-{k}"));
        run(&petsc, &out, n);
        let s = summary(&out);
        for (a, analysis) in ["linear", "nonlinear"].iter().enumerate() {
            let (got, want) = (&s["analyses"][a], &reference["analyses"][a]);
            assert_eq!(got["status"]["status"], "converged", "{analysis} on {n:?}: {got}");
            assert_eq!(got["dynamics"]["steps_done"], 20);
            assert!(got["solver"].as_str().unwrap().starts_with("petsc"), "{}", got["solver"]);
            assert_eq!(got["distributed"]["ranks"], n.unwrap_or(1));
            assert_eq!(got["factorizations"], want["factorizations"], "{analysis} on {n:?}");
            let (e, e_ref) = (energy_table(&out.join(analysis)), energy_table(&dir.join("direct").join(analysis)));
            assert_eq!(e["newton_iterations"], e_ref["newton_iterations"], "{analysis} on {n:?}");
            for column in ["kinetic_j", "elastic_j", "external_work_j", "total_j"] {
                let scale = e_ref["kinetic_j"].iter().chain(&e_ref["elastic_j"]).fold(0.0f64, |m, v| m.max(v.abs()));
                let diff = e[column].iter().zip(&e_ref[column]).fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
                assert!(diff < 1e-8 * scale, "{analysis} {column} on {n:?}: {diff:e} of {scale:e}");
            }
            let read = |d: &Path| tetfem_io::read_vtu(d.join(analysis).join(last)).unwrap();
            let (m, m_ref) = (read(&out), read(&dir.join("direct")));
            let diff = relative_difference(point_array(&m, "displacement"), point_array(&m_ref, "displacement"));
            assert!(diff < 1e-8, "{analysis} on {n:?} ranks: {diff:e} from the direct motion");
            if k == 2 {
                for file in ["energy.csv", last] {
                    let bytes = |d: &Path| std::fs::read(d.join(analysis).join(file)).unwrap();
                    assert!(
                        bytes(&out) == bytes(&dir.join("petsc-1")),
                        "{analysis} {file}: two runs on 2 ranks differ"
                    );
                }
            }
        }
    }
    assert_eq!(reference["analyses"][0]["factorizations"], 1, "the linearized motion factors once");
}

/// A motion on two processes killed (SIGKILL to both) after its first checkpoint and
/// resumed on two processes ends bit for bit where the run that went through ends:
/// every process read the checkpoint, rank 0 alone wrote it.
#[cfg(target_os = "linux")]
#[test]
fn a_killed_motion_over_two_processes_resumes_bit_for_bit() {
    let dir = out_dir("petsc", "resume");
    std::fs::create_dir_all(&dir).unwrap();
    let scene = dir.join("scene.toml");
    let edits = [
        ("model = [\"linear\", \"nonlinear\"]", "model = \"nonlinear\""),
        ("duration = 0.1", "duration = 0.5"),
        ("output_every = 10", "output_every = 50\ncheckpoint_every = 5"),
    ];
    std::fs::write(&scene, jelly_scene("petsc", &edits)).unwrap();
    let through = dir.join("through");
    run(&scene, &through, Some(2));
    let killed = dir.join("killed");
    let mpirun = |extra: &[&str]| {
        let mut c = Command::new("mpirun");
        c.args(["--allow-run-as-root", "--oversubscribe", "-n", "2", env!("CARGO_BIN_EXE_tetfem"), "run", "--quiet"])
            .args(extra)
            .arg("--out")
            .arg(&killed)
            .arg(&scene);
        c
    };
    let mut child = mpirun(&[]).spawn().unwrap();
    let state = killed.join("checkpoint/state.bin");
    crate::common::wait_for_checkpoint(&mut child, &state);
    // The processes die at once (as on a lost node); mpirun then ends.
    let pid = child.id();
    let children = std::fs::read_to_string(format!("/proc/{pid}/task/{pid}/children")).unwrap();
    let ranks: Vec<&str> = children.split_whitespace().collect();
    assert_eq!(ranks.len(), 2, "mpirun's processes: {children:?}");
    assert!(Command::new("kill").arg("-KILL").args(&ranks).status().unwrap().success());
    let status = child.wait().unwrap();
    assert!(!status.success(), "the run finished before it was killed");
    assert!(!killed.join("summary.json").exists(), "a killed run put results in place");
    let output = mpirun(&["--resume"]).output().unwrap();
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    let s = summary(&killed);
    let from = s["analyses"][0]["dynamics"]["resumed_from_step"].as_u64().expect("resumed");
    eprintln!("killed at the checkpoint of step {from} of 100, resumed on 2 processes");
    for name in ["energy.csv", "result_00000.vtu", "result_00050.vtu", "result_00100.vtu", "result.pvd", "surface.stl"]
    {
        let bytes = |d: &Path| std::fs::read(d.join(name)).unwrap();
        assert!(
            bytes(&through) == bytes(&killed),
            "{name} differs between the run that went through and the resumed one"
        );
    }
    assert!(!killed.join("checkpoint").exists(), "the resumed run left its checkpoint");
}

fn summary_of(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}
