//! End-to-end tests of the scene validation: `tetfem check` and `tetfem run` refuse the same
//! bad values with the same message (key, value given, what is allowed, file and line),
//! before computing anything; `study` and `beam` check their flags the same way.

use crate::common::{out_dir, tetfem_in as tetfem};
use std::path::{Path, PathBuf};
use std::process::Output;

/// A scene that checks and runs (16 vertices, linear).
const BASE: &str = crate::common::SMALL_SCENE;

/// A bad scene: its name, its text, what its message must hold, and the files it needs.
type BadScene<'a> = (&'a str, String, Vec<&'a str>, Vec<(&'a str, &'a str)>);

/// Writes `text` as scene.toml (and `files`) into a fresh folder; returns the folder.
fn scene_dir(name: &str, text: &str, files: &[(&str, &str)]) -> PathBuf {
    let dir = out_dir("validation", name);
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("scene.toml"), text).unwrap();
    for (file, content) in files {
        std::fs::write(dir.join(file), content).unwrap();
    }
    dir
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// The names in `dir` other than the scene and the files the test wrote.
fn left_behind(dir: &Path, written: &[(&str, &str)]) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n != "scene.toml" && !written.iter().any(|(f, _)| f == n))
        .collect();
    names.sort();
    names
}

/// Each bad value: `check` and `run` both exit 1 with the same message, which holds every
/// needle (the key with its table, the value given, what is allowed, and the line where the
/// scene writes it), and `run` leaves nothing behind.
#[test]
fn check_and_run_refuse_each_bad_value_alike() {
    let with = |extra: &str| format!("{BASE}{extra}");
    let node_file = "4 3 0 0\n1 0 0 0\n2 1e308 0 0\n3 0 1 0\n4 0 0 1\n";
    let ele_file = "1 4 0\n1 1 2 3 4\n";
    let unit_node_file = node_file.replace("1e308", "1");
    #[rustfmt::skip]
    let cases: Vec<BadScene> = vec![
        ("rtol-negative", with("[analysis]\nrtol = -1\n"),
            vec!["scene.toml line 17: [analysis] rtol = -1", "between 0 and 1"], vec![]),
        ("rtol-zero", with("[analysis]\nrtol = 0\n"), vec!["[analysis] rtol = 0:", "between 0 and 1"], vec![]),
        ("rtol-nan", with("[analysis]\nrtol = nan\n"), vec!["[analysis] rtol = nan:", "between 0 and 1"], vec![]),
        ("load-steps", with("[analysis]\nload_steps = 0\n"),
            vec!["line 17: [analysis] load_steps = 0:", "at least 1"], vec![]),
        ("max-iterations", with("[analysis]\nmodel = \"nonlinear\"\nmax_iterations = 0\n"),
            vec!["line 18: [analysis] max_iterations = 0:", "at least 1"], vec![]),
        ("cg-rtol", with("[analysis]\ncg_rtol = 2\n"), vec!["[analysis] cg_rtol = 2:", "between 0 and 1"], vec![]),
        ("model-twice", with("[analysis]\nmodel = [\"linear\", \"linear\"]\n"),
            vec!["[analysis] model", "the same analysis twice"], vec![]),
        ("model-number", with("[analysis]\nmodel = 3\n"),
            vec!["scene.toml line 17, column 9: [analysis] model:", "integer `3`", "\"linear\" or \"nonlinear\""],
            vec![]),
        ("min-load-increment", with("[analysis]\nmin_load_increment = 0\n"),
            vec!["line 17: [analysis] min_load_increment = 0:", "(0, 1]"], vec![]),
        ("min-load-increment-above-1", with("[analysis]\nmin_load_increment = 2\n"),
            vec!["line 17: [analysis] min_load_increment = 2:", "(0, 1]"], vec![]),
        ("predictor-unknown", with("[analysis]\npredictor = \"linear\"\n"),
            vec!["scene.toml line 17, column 13: [analysis] predictor:", "unknown variant `linear`",
                 "expected one of `tangent`, `extrapolation`, `none`"], vec![]),
        ("control-unknown", with("[analysis]\ncontrol = \"displacement\"\n"),
            vec!["scene.toml line 17, column 11: [analysis] control:", "unknown variant `displacement`",
                 "expected `load` or `arc_length`"], vec![]),
        ("arc-length-linear", with("[analysis]\nmodel = \"linear\"\ncontrol = \"arc_length\"\n"),
            vec!["[analysis] control = \"arc_length\":", "needs model = \"nonlinear\""], vec![]),
        ("arc-length-cg", with("[analysis]\ncontrol = \"arc_length\"\nsolver = \"conjugate_gradient\"\n"),
            vec!["line 17: [analysis] control = \"arc_length\":", "needs solver = \"direct\""], vec![]),
        ("arc-length-prescribed",
            with("[[fix]]\nselection = \"right\"\ndisplacement = [0, 0, 0.01]\n[analysis]\ncontrol = \"arc_length\"\n"),
            vec!["displacement = [0, 0, 0.01]:", "cannot be prescribed with control = \"arc_length\""], vec![]),
        ("arc-length-increment", with("[analysis]\narc_length_initial_increment = 0\n"),
            vec!["line 17: [analysis] arc_length_initial_increment = 0:", "(0, 1]"], vec![]),
        ("arc-length-max-steps", with("[analysis]\narc_length_max_steps = 0\n"),
            vec!["line 17: [analysis] arc_length_max_steps = 0:", "at least 1"], vec![]),
        ("stability-cg", with("[analysis]\nstability = true\nsolver = \"conjugate_gradient\"\n"),
            vec!["line 17: [analysis] stability = true:", "LDLᵀ"], vec![]),
        ("formulation-unknown", with("[analysis]\nformulation = \"hybrid\"\n"),
            vec!["scene.toml line 17, column 15: [analysis] formulation:", "unknown variant `hybrid`",
                 "expected one of `displacement`, `mixed`, `linear_pressure`, `continuous_pressure`"], vec![]),
        ("formulation-not-a-string", with("[analysis]\nformulation = true\n"),
            vec!["scene.toml line 17, column 15: [analysis] formulation:", "boolean `true`",
                 "\"displacement\", \"mixed\", \"linear_pressure\" or \"continuous_pressure\""], vec![]),
        ("linear-pressure-4-node", with("[analysis]\nformulation = \"linear_pressure\"\n"),
            vec!["line 17: [analysis] formulation = \"linear_pressure\":", "needs 10-node tets"], vec![]),
        ("probe-neither", with("[probe.p]\n"),
            vec!["[probe.p] needs exactly one of `point`", "found neither"], vec![]),
        ("probe-unknown-selection", with("[probe.p]\nselection = \"nope\"\n"),
            vec!["[probe.p] selection = \"nope\":", "is not defined"], vec![]),
        ("probe-point-not-finite", with("[probe.p]\npoint = [0, nan, 0]\n"),
            vec!["[probe.p] point = [0, nan, 0]:", "three finite numbers"], vec![]),
        ("selection-cycle", with("[selection.loop]\nnot = \"loop\"\n"),
            vec!["[selection.loop]", "refers back to itself through \"loop\" → \"loop\""], vec![]),
        ("continuous-pressure-4-node", with("[analysis]\nformulation = \"continuous_pressure\"\n"),
            vec!["line 17: [analysis] formulation = \"continuous_pressure\":", "needs 10-node tets"], vec![]),
        ("dynamics-dt-zero", with("[dynamics]\ndt = 0\nduration = 1\n"),
            vec!["line 17: [dynamics] dt = 0:", "positive time step"], vec![]),
        ("dynamics-checkpoint-zero", with("[dynamics]\ndt = 0.01\nduration = 0.1\ncheckpoint_every = 0\n"),
            vec!["line 19: [dynamics] checkpoint_every = 0:", "at least 1"], vec![]),
        ("central-difference-consistent",
            with("[dynamics]\nintegrator = \"central_difference\"\nmass = \"consistent\"\ndt = 0.01\nduration = 0.1\n"),
            vec!["line 18: [dynamics] mass = \"consistent\":", "central differences need mass = \"lumped\""], vec![]),
        ("load-ramp-without-dynamics", with("[[load]]\nselection = \"right\"\nnode_force = [0, 0, -1]\nramp = 0.1\n"),
            vec!["line 19: [[load]] number 2 ramp = 0.1:", "only a motion has"], vec![]),
        ("load-history-backwards",
            with("[[load]]\nselection = \"right\"\nnode_force = [0, 0, -1]\nhistory = [[0.1, 1], [0, 0]]\n\
                  [dynamics]\ndt = 0.01\nduration = 0.1\n"),
            vec!["line 19: [[load]] number 2 history", "times increasing"], vec![]),
        ("fix-ramp-negative",
            with("[[fix]]\nselection = \"right\"\ncomponents = [\"z\"]\nramp = -1\n[dynamics]\ndt = 0.01\nduration = 0.1\n"),
            vec!["line 19: [[fix]] number 2 ramp = -1:", "positive time"], vec![]),
        ("directory-empty", with("[output]\ndirectory = \"\"\n"),
            vec!["line 17: [output] directory = \"\":", "\".\""], vec![]),
        ("probe-undefined", with("[output]\nprobe = \"nope\"\n"),
            vec!["line 17: [output] probe = \"nope\":", "not defined", "\"left\", \"right\""], vec![]),
        ("directory-under-a-file", with("[output]\ndirectory = \"scene.toml/out\"\n"),
            vec!["[output] directory = \"scene.toml/out\"", "scene.toml is a file, not a folder"], vec![]),
        ("translate-nan", BASE.replace("spacing = 0.1 }", "spacing = 0.1 }\ntranslate = [nan, 0, 0]"),
            vec!["line 3: [mesh] translate = [nan, 0, 0]:", "finite"], vec![]),
        ("scale-zero", BASE.replace("spacing = 0.1 }", "spacing = 0.1 }\nscale = 0"),
            vec!["line 3: [mesh] scale = 0:", "positive"], vec![]),
        ("youngs-tiny", BASE.replace("youngs = 1e6", "youngs = 1e-300"),
            vec!["line 9: [[material]] number 1 youngs = 1e-300:", "between 1e-30 and 1e30 Pa", "underflow"], vec![]),
        ("youngs-huge", BASE.replace("youngs = 1e6", "youngs = 1e40"),
            vec!["[[material]] number 1 youngs = 1e40:", "between 1e-30 and 1e30 Pa"], vec![]),
        ("poisson-half", BASE.replace("poisson = 0.3", "poisson = 0.5"),
            vec!["line 10: [[material]] number 1 poisson = 0.5:", "between -1 and 0.5"], vec![]),
        ("lambda-huge", BASE.replace("youngs = 1e6", "youngs = 1e20").replace("poisson = 0.3", "poisson = 0.4999999999999"),
            vec!["[[material]] number 1 poisson = 0.4999999999999:", "λ = ", "below 1e30 Pa"], vec![]),
        ("mooney-rivlin-c10-negative", BASE.replace("model = \"linear\"\nyoungs = 1e6\npoisson = 0.3\n", "model = \"mooney_rivlin\"\nc10 = -1\nc01 = 0\nbulk = 1e7\n"),
            vec!["line 9: [[material]] number 1 c10 = -1:", "initial shear modulus 2 (c10 + c01) = -2 Pa", "must be positive"], vec![]),
        ("ogden-lengths", BASE.replace("model = \"linear\"\nyoungs = 1e6\npoisson = 0.3\n", "model = \"ogden\"\nmu = [1e4, 1e3]\nalpha = [2]\npoisson = 0.49\n"),
            vec!["line 10: [[material]] number 1 alpha = [2]:", "pair up into 1 to 6 terms"], vec![]),
        ("ogden-alpha-zero", BASE.replace("model = \"linear\"\nyoungs = 1e6\npoisson = 0.3\n", "model = \"ogden\"\nmu = [1e4, 1e3]\nalpha = [2, 0]\npoisson = 0.49\n"),
            vec!["line 10: [[material]] number 1 alpha number 2 = 0:", "non-zero"], vec![]),
        ("rubber-bulk-and-poisson", BASE.replace("model = \"linear\"\nyoungs = 1e6\npoisson = 0.3\n", "model = \"yeoh\"\nc10 = 5e3\nbulk = 1e7\npoisson = 0.49\n"),
            vec!["line 10: [[material]] number 1 bulk = 10000000:", "exactly one of `bulk`", "not both"], vec![]),
        ("rubber-neither", BASE.replace("model = \"linear\"\nyoungs = 1e6\npoisson = 0.3\n", "model = \"yeoh\"\nc10 = 5e3\n"),
            vec!["line 8: [[material]] number 1 model = \"yeoh\":", "exactly one of `bulk`"], vec![]),
        ("rubber-poisson-half", BASE.replace("model = \"linear\"\nyoungs = 1e6\npoisson = 0.3\n", "model = \"yeoh\"\nc10 = 5e3\npoisson = 0.5\n"),
            vec!["line 10: [[material]] number 1 poisson = 0.5:", "-1 < nu < 0.5"], vec![]),
        ("rubber-with-youngs", BASE.replace("model = \"linear\"\nyoungs = 1e6\npoisson = 0.3\n", "model = \"mooney_rivlin\"\nc10 = 5e3\nc01 = 1e3\nyoungs = 1e6\nbulk = 1e7\n"),
            vec!["line 11: [[material]] number 1 youngs = 1000000:", "is not a constant of model = \"mooney_rivlin\"", "c10, c01, bulk, poisson"], vec![]),
        ("mooney-rivlin-without-c01", BASE.replace("model = \"linear\"\nyoungs = 1e6\npoisson = 0.3\n", "model = \"mooney_rivlin\"\nc10 = 5e3\nbulk = 1e7\n"),
            vec!["line 8: [[material]] number 1 model = \"mooney_rivlin\":", "needs `c01`"], vec![]),
        ("spacing-huge", BASE.replace("spacing = 0.1", "spacing = 1e300"),
            vec!["line 2: [mesh] box.spacing = 1e300:", "between 1e-100 and 1e100 m", "inf m³"], vec![]),
        ("spacing-tiny", BASE.replace("spacing = 0.1", "spacing = 1e-300"),
            vec!["line 2: [mesh] box.spacing = 1e-300:", "between 1e-100 and 1e100 m", "= 0 m³"], vec![]),
        ("components-empty", BASE.replace("selection = \"left\"\n", "selection = \"left\"\ncomponents = []\n"),
            vec!["line 13: [[fix]] number 1 components = []:", "\"x\", \"y\", \"z\""], vec![]),
        ("fix-undefined", BASE.replace("selection = \"left\"\n", "selection = \"lfet\"\n"),
            vec!["line 12: [[fix]] number 1 selection = \"lfet\":", "not defined"], vec![]),
        ("fixes-disagree", with("[[fix]]\nselection = \"left\"\ncomponents = [\"x\"]\ndisplacement = [0.1, 0, 0]\n"),
            vec!["[[fix]] number 2 (selection \"left\") prescribes ux = 0.1 m at node 0",
                 "[[fix]] number 1 (selection \"left\") prescribes 0 m"], vec![]),
        ("nodes-file-of-another-kind", BASE.replace("side = \"x_min\"", "nodes_file = \"scene.toml\""),
            vec!["scene.toml line 1: [selection.left] nodes_file:", "found `[mesh]`"], vec![]),
        ("nodes-file-out-of-range", BASE.replace("side = \"x_min\"", "nodes_file = \"clamp.txt\""),
            vec!["clamp.txt line 2: [selection.left] nodes_file: node 16 is out of range", "16 vertices"],
            vec![("clamp.txt", "# clamp\n0 1 16\n")]),
        ("coordinate-1e308", BASE.replace("box = { vertices = [4, 2, 2], spacing = 0.1 }", "file = \"big.1.node\""),
            vec!["big.1.ele", "mean edge length is inf", "vertex 1 lies at 1e308", "1e-99 to 1e96"],
            vec![("big.1.node", node_file), ("big.1.ele", ele_file)]),
        ("file-scaled-out-of-range",
            BASE.replace("box = { vertices = [4, 2, 2], spacing = 0.1 }", "file = \"big.1.node\"\nscale = 1e-120")
                .replace("1e308", "1"),
            vec!["[mesh]: the mesh's mean edge length is", "scale = 1e-120", "between 1e-100 and 1e100 m"],
            vec![("big.1.node", &unit_node_file), ("big.1.ele", ele_file)]),
    ];
    for (name, text, needles, files) in &cases {
        let dir = scene_dir(name, text, files);
        let check = tetfem(&["check", "scene.toml"], &dir);
        let run = tetfem(&["run", "--quiet", "scene.toml"], &dir);
        for (what, out) in [("check", &check), ("run", &run)] {
            assert_eq!(out.status.code(), Some(1), "{name}: {what} exits 1\n{}", stderr(out));
            let err = stderr(out);
            for n in needles {
                assert!(err.contains(n), "{name}: {what}: expected {n:?} in:\n{err}");
            }
            assert!(!err.contains("panicked"), "{name}: {what}: {err}");
        }
        assert_eq!(stderr(&check), stderr(&run), "{name}: check and run say the same");
        assert_eq!(left_behind(&dir, files), Vec::<String>::new(), "{name}: run leaves nothing behind");
    }
}

/// The folder test of `check` and `run` creates no folder and leaves no file; a folder that
/// exists and is writable passes.
#[test]
fn output_folder_test_leaves_nothing_behind() {
    let text = format!("{BASE}[output]\ndirectory = \"fresh/sub\"\n");
    let dir = scene_dir("folder-test", &text, &[]);
    let check = tetfem(&["check", "scene.toml"], &dir);
    assert!(check.status.success(), "{}", stderr(&check));
    assert!(String::from_utf8_lossy(&check.stdout).contains("outputs in fresh/sub"));
    assert_eq!(left_behind(&dir, &[]), Vec::<String>::new());
    let run = tetfem(&["run", "--quiet", "scene.toml"], &dir);
    assert!(run.status.success(), "{}", stderr(&run));
    assert!(dir.join("fresh/sub/summary.json").exists());
    // `--out` is tested as the scene's folder is, and named as the flag.
    let run = tetfem(&["run", "--quiet", "scene.toml", "--out", "scene.toml/x"], &dir);
    assert_eq!(run.status.code(), Some(1));
    assert!(stderr(&run).contains("--out \"scene.toml/x\": scene.toml is a file, not a folder"), "{}", stderr(&run));
}

/// `study` and `beam` refuse bad flags before running anything, naming the flag.
#[test]
fn study_and_beam_flags_are_checked_like_scene_keys() {
    let dir = scene_dir("flags", BASE, &[]);
    #[rustfmt::skip]
    let cases: [(&[&str], &[&str]); 7] = [
        (&["study", "scene.toml", "--levels", "0", "--out", "st"], &["--levels 0: must be at least 1"]),
        (&["study", "scene.toml", "--probe", "nope", "--out", "st"],
            &["--probe \"nope\": is not defined", "\"left\", \"right\""]),
        (&["study", "scene.toml", "--rtol", "1e-9,-1", "--out", "st"], &["--rtol -1: must lie strictly between 0 and 1"]),
        (&["beam", "--rtol", "0", "--out", "b"], &["--rtol 0: must lie strictly between 0 and 1"]),
        (&["beam", "--spacing", "1e300", "--out", "b"], &["--spacing 1e300:", "between 1e-100 and 1e100 m"]),
        (&["beam", "--youngs", "1e-300", "--load-steps", "0", "--out", "b"],
            &["2 flags are not allowed", "--youngs 1e-300:", "--load-steps 0:"]),
        (&["beam", "--node-force", "nan", "--out", "b"], &["--node-force nan: must be a finite force in newtons"]),
    ];
    for (args, needles) in cases {
        let out = tetfem(args, &dir);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {}", stderr(&out));
        for n in needles {
            assert!(stderr(&out).contains(n), "{args:?}: expected {n:?} in:\n{}", stderr(&out));
        }
    }
    assert_eq!(left_behind(&dir, &[]), Vec::<String>::new(), "nothing was run");
}
