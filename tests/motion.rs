//! End-to-end tests of `[dynamics]` beyond the swaying jelly of `scenes`: explicit central
//! differences against Newmark and their stable step, loads and supports that vary in
//! time against the energy balance and their own histories, initial velocities per
//! selection, pressure in a motion, and a killed run resumed from its checkpoint bit for
//! bit.

use crate::common::{out_dir, repo, tetfem_in};
use std::path::{Path, PathBuf};

/// The swaying jelly (`data/scenes/jelly_sway.toml`), edited.
fn jelly(edits: &[(&str, &str)]) -> String {
    let text = std::fs::read_to_string(repo().join("data/scenes/jelly_sway.toml")).unwrap();
    edits.iter().fold(text, |t, (from, to)| {
        assert!(t.contains(from), "the jelly scene has no {from:?}");
        t.replacen(from, to, 1)
    })
}

/// Writes `scene` into a fresh folder `tag` and runs it into `res/` with `extra` flags;
/// returns the folder, the exit code and stderr.
fn run(tag: &str, scene: &str, extra: &[&str]) -> (PathBuf, Option<i32>, String) {
    let dir = out_dir("motion", tag);
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("scene.toml"), scene).unwrap();
    rerun(&dir, extra)
}

/// Runs `dir/scene.toml` again into `dir/res`.
fn rerun(dir: &Path, extra: &[&str]) -> (PathBuf, Option<i32>, String) {
    let mut args = vec!["run", "--quiet", "scene.toml", "--out", "res"];
    args.extend_from_slice(extra);
    let out = tetfem_in(&args, dir);
    (dir.to_path_buf(), out.status.code(), String::from_utf8_lossy(&out.stderr).into_owned())
}

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("res/summary.json")).unwrap()).unwrap()
}

fn f(v: &serde_json::Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

/// The energy table's columns by name, each a vector over the steps.
fn energy(dir: &Path) -> std::collections::HashMap<String, Vec<f64>> {
    crate::common::energy_table(&dir.join("res/energy.csv"))
}

/// The probe's mean displacement per step, from the summary.
fn probe(s: &serde_json::Value) -> Vec<(f64, [f64; 3])> {
    s["analyses"][0]["probe"]["series"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| (f(&p["time_s"]), [f(&p["u"][0]), f(&p["u"][1]), f(&p["u"][2])]))
        .collect()
}

/// Kinetic + elastic, the energy moved, at its largest.
fn moved(e: &std::collections::HashMap<String, Vec<f64>>) -> f64 {
    e["kinetic_j"].iter().zip(&e["elastic_j"]).map(|(k, p)| k + p).fold(0.0, f64::max)
}

/// Central differences (lumped mass, explicit) on the linearized jelly: a dt beyond the
/// stable step is refused naming it; at 0.77 of it the motion follows Newmark at the same
/// dt (both second order) to 0.5 % at the probe after 800 steps, the balance holds to
/// O(dt²) (1e-3 of the energy moved; measured 1.6e-4), and no step solves a system.
#[test]
fn central_differences_follow_newmark_below_their_stable_step() {
    let linear = ("model = \"nonlinear\"", "model = \"linear\"");
    let explicit = ("integrator = \"newmark\"", "integrator = \"central_difference\"");
    let lumped = ("mass = \"consistent\"", "mass = \"lumped\"");
    let (_, code, err) = run("cd-refused", &jelly(&[linear, explicit, lumped]), &[]);
    assert_eq!(code, Some(1), "{err}");
    assert!(err.contains("exceeds central differences' stable step"), "{err}");
    let fine = ("dt = 0.005", "dt = 0.0005");
    let sparse = ("output_every = 10", "output_every = 200");
    let (cd, code, err) = run("cd", &jelly(&[linear, explicit, lumped, fine, sparse]), &[]);
    assert_eq!(code, Some(0), "{err}");
    let (nm, code, err) = run("cd-newmark", &jelly(&[linear, lumped, fine, sparse]), &[]);
    assert_eq!(code, Some(0), "{err}");
    let (s_cd, s_nm) = (summary(&cd), summary(&nm));
    let stable = f(&s_cd["analyses"][0]["dynamics"]["stable_step"]["dt"]);
    eprintln!("stable step {stable:.4e} s, dt = 5e-4 is {:.2} of it", 5e-4 / stable);
    assert!(stable > 5e-4 && stable < 5e-3, "{stable}");
    assert_eq!(s_cd["analyses"][0]["newton_iterations"], 0);
    let (p_cd, p_nm) = (probe(&s_cd), probe(&s_nm));
    assert_eq!(p_cd.len(), 801);
    let scale = p_nm.iter().map(|(_, u)| u[0].abs()).fold(0.0, f64::max);
    let worst = p_cd.iter().zip(&p_nm).map(|(a, b)| (a.1[0] - b.1[0]).abs()).fold(0.0, f64::max);
    eprintln!("central differences vs Newmark at dt = 5e-4: probe u_x apart by {:.2e} of its range", worst / scale);
    assert!(worst < 5e-3 * scale, "{worst:e} of {scale:e}");
    let e = energy(&cd);
    let balance = e["total_j"].iter().map(|v| v.abs()).fold(0.0, f64::max);
    eprintln!("central differences' balance off by {:.2e} of the energy moved", balance / moved(&e));
    assert!(balance < 1e-3 * moved(&e));
}

/// The base of the linearized jelly moves sideways and back (a displacement history) while
/// a load pulse (its own history) pushes the top: the base follows its history exactly at
/// every step, the load's and supports' work close the balance to roundoff (Newmark keeps
/// the energy of a linear system, the supports' work included), and a ramp on a static
/// scene is refused.
#[test]
fn loads_and_supports_follow_their_histories_and_close_the_balance() {
    let scene = jelly(&[
        ("model = \"nonlinear\"", "model = \"linear\""),
        (
            "[[fix]]\nselection = \"base\"",
            "[[fix]]\nselection = \"base\"\ndisplacement = [0.002, 0, 0]\nhistory = [[0.0, 0.0], [0.05, 1.0], [0.1, 0.0]]",
        ),
        (
            "[[load]]\ngravity = [3.0, 0, -9.81]",
            "[[load]]\ngravity = [0, 0, -9.81]\nramp = 0.02\n\n[[load]]\nselection = \"top\"\n\
             node_force = [0, 0.01, 0]\nhistory = [[0.1, 0.0], [0.15, 1.0], [0.2, 0.0]]",
        ),
        ("probe = \"top\"", "probe = \"base\""),
    ]);
    let (dir, code, err) = run("histories", &scene, &[]);
    assert_eq!(code, Some(0), "{err}");
    let s = summary(&dir);
    for (t, u) in probe(&s) {
        let factor = if t <= 0.05 { t / 0.05 } else { (0.1 - t).max(0.0) / 0.05 };
        assert!(
            (u[0] - 0.002 * factor).abs() < 1e-15,
            "t = {t}: base at {} m, its history says {}",
            u[0],
            0.002 * factor
        );
        assert!(u[1] == 0.0 && u[2] == 0.0);
    }
    let e = energy(&dir);
    let balance = e["total_j"].iter().map(|v| v.abs()).fold(0.0, f64::max);
    let support = e["support_work_j"].iter().map(|v| v.abs()).fold(0.0, f64::max);
    eprintln!(
        "moving base: energy moved {:.3e} J, supports' work up to {support:.3e} J, balance off by {:.1e} of it",
        moved(&e),
        balance / moved(&e)
    );
    assert!(support > 0.05 * moved(&e), "the supports did little work: {support:e}");
    assert!(balance < 1e-9 * moved(&e), "{balance:e}");
    // Without a motion there is no time to vary in.
    let static_scene = std::fs::read_to_string(repo().join("data/scenes/block_gravity.toml")).unwrap();
    let static_scene = static_scene.replacen("gravity = ", "ramp = 0.1\ngravity = ", 1);
    let (_, code, err) = run("ramp-static", &static_scene, &[]);
    assert_eq!(code, Some(1), "{err}");
    assert!(err.contains("only a motion has"), "{err}");
}

/// An initial velocity given per selection: `all` with the same velocity is bit for bit the
/// uniform one; the top alone starts with part of that kinetic energy.
#[test]
fn initial_velocity_per_selection() {
    let base = [("model = \"nonlinear\"", "model = \"linear\""), ("duration = 0.4", "duration = 0.05")];
    let with = |v: &str| {
        let mut e = base.to_vec();
        e.push(("output_every = 10", v));
        jelly(&e)
    };
    let (uniform, code, err) = run("v-uniform", &with("output_every = 10\ninitial_velocity = [0.1, 0, 0]"), &[]);
    assert_eq!(code, Some(0), "{err}");
    let per = "output_every = 10\n\n[[dynamics.initial_velocity]]\nselection = \"everything\"\nvelocity = [0.1, 0, 0]";
    let scene = with(per).replace("[selection.top]", "[selection.everything]\nall = true\n\n[selection.top]");
    let (everything, code, err) = run("v-all", &scene, &[]);
    assert_eq!(code, Some(0), "{err}");
    let top = with("output_every = 10\n\n[[dynamics.initial_velocity]]\nselection = \"top\"\nvelocity = [0.1, 0, 0]");
    let (top, code, err) = run("v-top", &top, &[]);
    assert_eq!(code, Some(0), "{err}");
    let read = |d: &Path| std::fs::read(d.join("res/energy.csv")).unwrap();
    assert_eq!(read(&uniform), read(&everything), "per selection over all nodes differs from uniform");
    let (k_all, k_top) = (energy(&uniform)["kinetic_j"][0], energy(&top)["kinetic_j"][0]);
    eprintln!("initial kinetic energy: all nodes {k_all:.4e} J, the top's {k_top:.4e} J");
    assert!(k_top > 0.0 && k_top < 0.5 * k_all, "{k_top} vs {k_all}");
}

/// A pressure pulse on the jelly's top in a motion: linearized (on the reference faces) its
/// work closes the balance to roundoff; nonlinear (following the faces) every step
/// converges and the balance holds to 1 % (Newmark's, for a nonlinear material).
#[test]
fn a_pressure_pulse_in_a_motion() {
    for (tag, model, bound) in [("linear", "linear", 1e-9), ("nonlinear", "nonlinear", 1e-2)] {
        let scene = jelly(&[
            ("model = \"nonlinear\"", &format!("model = \"{model}\"")),
            (
                "[[load]]\ngravity = [3.0, 0, -9.81]",
                "[[load]]\nselection = \"top\"\npressure = 2000\nhistory = [[0.0, 0.0], [0.05, 1.0], [0.1, 0.0]]",
            ),
        ]);
        let (dir, code, err) = run(&format!("pressure-{tag}"), &scene, &[]);
        assert_eq!(code, Some(0), "{tag}: {err}");
        let e = energy(&dir);
        let balance = e["total_j"].iter().map(|v| v.abs()).fold(0.0, f64::max);
        eprintln!(
            "pressure pulse, {tag}: energy moved {:.3e} J, balance off by {:.1e} of it",
            moved(&e),
            balance / moved(&e)
        );
        assert!(moved(&e) > 0.0 && balance < bound * moved(&e), "{tag}: {balance:e} of {:e}", moved(&e));
    }
}

/// A motion killed after its first checkpoint and resumed with `--resume` ends bit for bit
/// where the run that went through ends: every series file, the energy table and the
/// final surface. Resuming an edited scene from it is refused, naming the checkpoint.
#[cfg(unix)]
#[test]
fn a_killed_motion_resumes_from_its_checkpoint_bit_for_bit() {
    let scene = jelly(&[
        ("duration = 0.4", "duration = 1.0"),
        ("output_every = 10", "output_every = 50\ncheckpoint_every = 5"),
    ]);
    let (through, code, err) = run("ck-through", &scene, &[]);
    assert_eq!(code, Some(0), "{err}");
    assert!(!through.join("res/checkpoint").exists(), "a finished run left its checkpoint");
    let dir = out_dir("motion", "ck-killed");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("scene.toml"), &scene).unwrap();
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_tetfem"))
        .args(["run", "--quiet", "scene.toml", "--out", "res"])
        .current_dir(&dir)
        .spawn()
        .unwrap();
    let state = dir.join("res/checkpoint/state.bin");
    crate::common::wait_for_checkpoint(&mut child, &state);
    child.kill().unwrap();
    let status = child.wait().unwrap();
    assert!(!status.success(), "the run finished before it was killed");
    assert!(!dir.join("res/summary.json").exists(), "a killed run put results in place");
    // An edited scene does not resume from it.
    std::fs::write(dir.join("scene.toml"), scene.replace("dt = 0.005", "dt = 0.004")).unwrap();
    let (_, code, err) = rerun(&dir, &["--resume"]);
    assert_eq!(code, Some(1), "{err}");
    assert!(err.contains("another scene"), "{err}");
    std::fs::write(dir.join("scene.toml"), &scene).unwrap();
    let (_, code, err) = rerun(&dir, &["--resume"]);
    assert_eq!(code, Some(0), "{err}");
    let s = summary(&dir);
    let from = s["analyses"][0]["dynamics"]["resumed_from_step"].as_u64().expect("resumed");
    eprintln!("killed at the checkpoint of step {from} of 200, resumed");
    for name in ["energy.csv", "result_00000.vtu", "result_00100.vtu", "result_00200.vtu", "result.pvd", "surface.stl"]
    {
        let (a, b) = (
            std::fs::read(through.join("res").join(name)).unwrap(),
            std::fs::read(dir.join("res").join(name)).unwrap(),
        );
        assert!(a == b, "{name} differs between the run that went through and the resumed one");
    }
    assert!(!dir.join("res/checkpoint").exists(), "the resumed run left its checkpoint");
    // Nothing to resume from now.
    let (_, code, err) = rerun(&dir, &["--resume"]);
    assert_eq!(code, Some(0), "{err}");
}

/// `tetfem study --dt`: the scene's mesh at each time step, with the time discretization's
/// error estimates: backward Euler on the ramped, linearized jelly converges at its first
/// order (observed 1.07), and a list that does not halve is refused with an example.
#[test]
fn a_time_step_study_measures_the_integrators_order() {
    let scene = jelly(&[
        ("model = \"nonlinear\"", "model = \"linear\""),
        ("integrator = \"newmark\"", "integrator = \"backward_euler\""),
        ("output_every = 10", "output_every = 10\nload_ramp = 0.2"),
    ]);
    let dir = out_dir("motion", "dt-study");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("scene.toml"), &scene).unwrap();
    let out = tetfem_in(&["study", "scene.toml", "--dt", "0.004,0.002,0.001", "--out", "st", "--quiet"], &dir);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{}{stdout}", String::from_utf8_lossy(&out.stderr));
    assert!(stdout.contains("levels are time steps"), "{stdout}");
    let study: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("st/study.json")).unwrap()).unwrap();
    let rows = study["rows"].as_array().unwrap();
    let dts: Vec<f64> = rows.iter().map(|r| f(&r["dt_s"])).collect();
    assert_eq!(dts, [0.004, 0.002, 0.001]);
    let order = f(&study["estimates"][0]["observed_order"]);
    eprintln!("backward Euler's observed order in dt: {order:.2} (expected 1)");
    assert!((order - 1.0).abs() < 0.3, "{order}");
    assert_eq!(f(&study["estimates"][0]["expected_order"]), 1.0);
    let out = tetfem_in(&["study", "scene.toml", "--dt", "0.004,0.003", "--out", "st2", "--quiet"], &dir);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("half the one before"), "{err}");
}
