//! Fuzz tests of the scene reader, [`Scene::parse`]: valid scenes built from random parts
//! and the repository's scenes with random edits (values of every type put at known and
//! unknown keys, keys removed, bytes and tokens damaged) never make it panic or hold more
//! than a bound proportional to the text, and every scene it accepts keeps the invariants the
//! rest of the program relies on (`unreachable!` in `model.rs`) and reads back the same after
//! being written out again. `TETFEM_FUZZ_CASES=N` runs `N` cases of each property, as in
//! tetfem-io's fuzz suite, whose counting allocator, random numbers and mutations are reused
//! here.

use crate::scene::Scene;
use proptest::prelude::*;
use proptest::test_runner::{Config, TestCaseError};
use std::panic::{catch_unwind, AssertUnwindSafe};

#[path = "../../io/tests/fuzz/alloc.rs"]
mod alloc;
// Shared with tetfem-io's suite, which uses more of them than these tests do.
#[allow(dead_code)]
#[path = "../../io/tests/fuzz/mutate.rs"]
mod mutate;
#[allow(dead_code)]
#[path = "../../io/tests/fuzz/rng.rs"]
mod rng;

use rng::Rng;

/// The repository's scenes.
const SCENES: [&str; 12] = [
    include_str!("../../../data/scenes/beam.toml"),
    include_str!("../../../data/scenes/beam_tip_force.toml"),
    include_str!("../../../data/scenes/block_gravity.toml"),
    include_str!("../../../data/scenes/bracket.toml"),
    include_str!("../../../data/scenes/silicone_finger.toml"),
    include_str!("../../../data/scenes/stl_bar_box.toml"),
    include_str!("../../../data/scenes/stl_bar_tetgen.toml"),
    include_str!("../../../data/scenes/stl_bar_voxels.toml"),
    include_str!("../../../data/scenes/verify/bar_total_force.toml"),
    include_str!("../../../data/scenes/verify/bar_traction.toml"),
    include_str!("../../../data/scenes/verify/hanging_bar.toml"),
    include_str!("../../../data/scenes/verify/prescribed_stretch.toml"),
];

fn config(cases: u32) -> Config {
    let cases = std::env::var("TETFEM_FUZZ_CASES").ok().and_then(|v| v.trim().parse().ok()).unwrap_or(cases);
    Config { cases, failure_persistence: None, ..Config::default() }
}

/// The text, shortened, for a failure message.
fn preview(text: &str) -> String {
    match text.char_indices().nth(300) {
        Some((cut, _)) => format!("{:?}… ({} bytes)", &text[..cut], text.len()),
        None => format!("{text:?}"),
    }
}

/// The most bytes [`Scene::parse`] may hold at once for a text of `len` bytes.
///
/// Twice tetfem-io's bound: the `toml` crate tokenizes the whole text before it parses and
/// holds about 100 bytes per token, so a text of single-character tokens (`[[[[…`, which it
/// then refuses as nested too deeply) costs 100 times its size.
fn allocation_bound(len: usize) -> usize {
    128 * len + (1 << 20)
}

/// [`Scene::parse`] of `text`, failing the case on a panic or on holding more than
/// [`allocation_bound`] bytes at once.
fn parse(text: &str) -> Result<anyhow::Result<Scene>, TestCaseError> {
    let (result, peak) = alloc::peak_bytes(|| catch_unwind(AssertUnwindSafe(|| Scene::parse(text, "f.toml"))));
    let result = result.map_err(|_| TestCaseError::fail(format!("Scene::parse panicked on {}", preview(text))))?;
    let bound = allocation_bound(text.len());
    if peak > bound {
        return Err(TestCaseError::fail(format!(
            "Scene::parse held {peak} bytes (bound {bound}) for {}",
            preview(text)
        )));
    }
    Ok(result)
}

/// The invariants that the program's `unreachable!`s and `expect`s rely on, and that writing
/// the scene out and reading it again gives the same scene.
fn check_accepted(scene: &Scene) -> Result<(), TestCaseError> {
    let m = &scene.mesh;
    let count = |flags: &[bool]| flags.iter().filter(|&&f| f).count();
    prop_assert_eq!(count(&[m.grid.is_some(), m.file.is_some(), m.stl.is_some()]), 1);
    let methods = count(&[m.voxel_size.is_some(), m.voxels.is_some(), m.tetgen.is_some()]);
    prop_assert_eq!(methods, if m.stl.is_some() { 1 } else { 0 });
    prop_assert!((1..=2).contains(&m.order));
    prop_assert!(scene.selection.values().all(|s| s.shape_keys().len() == 1));
    prop_assert!(!scene.material.is_empty());
    prop_assert!(scene.load.iter().all(|l| l.kinds().len() == 1 && (l.selection.is_some() || l.gravity.is_some())));
    prop_assert!(!scene.analysis.model.to_vec().is_empty());
    let written = toml::to_string(scene).map_err(|e| TestCaseError::fail(format!("accepted, not writable: {e}")))?;
    let again = parse(&written)?;
    prop_assert!(again.is_ok(), "our own writing of an accepted scene is refused: {:?}\n{}", again.err(), written);
    let rewritten = toml::to_string(&again.unwrap()).unwrap();
    prop_assert_eq!(rewritten, written);
    Ok(())
}

/// Values of every TOML type, valid and invalid for the keys they land on.
const VALUES: &[&str] = &[
    "0",
    "1",
    "-1",
    "2",
    "3",
    "1000000000",
    "9223372036854775807",
    "-9223372036854775808",
    "0.0",
    "-0.0",
    "0.45",
    "0.5",
    "-1.0",
    "1e7",
    "1e-300",
    "1e300",
    "1.7976931348623157e308",
    "nan",
    "inf",
    "-inf",
    "true",
    "false",
    "\"\"",
    "\"x_min\"",
    "\"z_max\"",
    "\"linear\"",
    "\"nonlinear\"",
    "\"neohookean\"",
    "\"legacy5\"",
    "\"mm\"",
    "\"clamp\"",
    "\"tip\"",
    "\"gmsh\"",
    "\"nested_dissection\"",
    "\"conjugate_gradient\"",
    "\"jacobi\"",
    "\"mixed\"",
    "\"../meshes/bar.stl\"",
    "\"pq1.414a0.1\"",
    "\"\\u00e9\\u0000\"",
    "[]",
    "[1, 2, 3]",
    "[20, 8, 8]",
    "[0, 0, -50]",
    "[nan, 0, 0]",
    "[1e308, 1e308, 1e308]",
    "[\"linear\", \"nonlinear\"]",
    "[\"x\", \"z\"]",
    "[[1]]",
    "{}",
    "{ vertices = [2, 2, 2], spacing = 0.1 }",
    "{ min = [0, 0, 0], max = [1, 1, 1] }",
    "{ center = [0, 0, 0], radius = 1 }",
    "{ point = [0, 0, 0], normal = [0, 0, 1] }",
    "1979-05-27T07:32:00Z",
];

/// Keys that the scene knows somewhere, plus one it does not.
const KEYS: &[&str] = &[
    "box",
    "file",
    "stl",
    "voxels",
    "voxel_size",
    "tetgen",
    "format",
    "unit",
    "scale",
    "translate",
    "order",
    "side",
    "nodes",
    "marker",
    "region",
    "all",
    "sphere",
    "plane",
    "half_space",
    "relative_box",
    "nodes_file",
    "selection",
    "components",
    "displacement",
    "node_force",
    "total_force",
    "traction",
    "pressure",
    "gravity",
    "model",
    "youngs",
    "poisson",
    "density",
    "elements",
    "load_steps",
    "min_load_increment",
    "predictor",
    "control",
    "arc_length_initial_increment",
    "arc_length_max_steps",
    "stability",
    "rtol",
    "max_iterations",
    "ordering",
    "solver",
    "cg_rtol",
    "cg_max_iterations",
    "preconditioner",
    "formulation",
    "directory",
    "vtu",
    "ascii_stl",
    "probe",
    "type",
    "name",
    "vertices",
    "spacing",
    "split",
    "min",
    "max",
    "center",
    "radius",
    "point",
    "normal",
    "tolerance",
    "mesh",
    "material",
    "fix",
    "load",
    "analysis",
    "output",
    "bogus",
];

fn value(text: &str) -> toml::Value {
    let doc: toml::Table = toml::from_str(&format!("v = {text}")).expect("a valid TOML value");
    doc["v"].clone()
}

/// A step into a TOML value: a key of a table or an index of an array.
#[derive(Clone)]
enum Step {
    Key(String),
    Index(usize),
}

/// The paths of every table of a document, itself first.
fn table_paths(value: &toml::Value, path: &mut Vec<Step>, out: &mut Vec<Vec<Step>>) {
    match value {
        toml::Value::Table(t) => {
            out.push(path.clone());
            for (k, v) in t {
                path.push(Step::Key(k.clone()));
                table_paths(v, path, out);
                path.pop();
            }
        }
        toml::Value::Array(a) => {
            for (i, v) in a.iter().enumerate() {
                path.push(Step::Index(i));
                table_paths(v, path, out);
                path.pop();
            }
        }
        _ => {}
    }
}

/// The table at `path` (one of [`table_paths`]).
fn table_at<'a>(mut value: &'a mut toml::Value, path: &[Step]) -> &'a mut toml::Table {
    for step in path {
        value = match (value, step) {
            (toml::Value::Table(t), Step::Key(k)) => t.get_mut(k).expect("a path of the document"),
            (toml::Value::Array(a), Step::Index(i)) => &mut a[*i],
            _ => unreachable!("paths follow the document"),
        };
    }
    value.as_table_mut().expect("a path to a table")
}

/// One edit of a parsed scene document.
#[derive(Debug, Clone)]
enum Edit {
    /// Puts `VALUES[v]` at key `KEYS[k]` of the `t`-th table (replacing what is there).
    Set(usize, usize, usize),
    /// Puts `VALUES[v]` in place of the `e`-th entry of the `t`-th table.
    Replace(usize, usize, usize),
    /// Removes the `e`-th entry of the `t`-th table.
    Remove(usize, usize),
}

fn edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        1 => (any::<usize>(), 0..KEYS.len(), 0..VALUES.len()).prop_map(|(t, k, v)| Edit::Set(t, k, v)),
        3 => (any::<usize>(), any::<usize>(), 0..VALUES.len()).prop_map(|(t, e, v)| Edit::Replace(t, e, v)),
        1 => (any::<usize>(), any::<usize>()).prop_map(|(t, e)| Edit::Remove(t, e)),
    ]
}

fn edited(text: &str, edits: &[Edit]) -> String {
    let mut doc = toml::Value::Table(toml::from_str(text).expect("the repository's scenes are TOML"));
    for e in edits {
        let mut paths = Vec::new();
        table_paths(&doc, &mut Vec::new(), &mut paths);
        let (t, entry) = match *e {
            Edit::Set(t, ..) | Edit::Remove(t, _) => (t, None),
            Edit::Replace(t, entry, _) => (t, Some(entry)),
        };
        let table = table_at(&mut doc, &paths[t % paths.len()]);
        let nth_key = |table: &toml::Table, i: usize| table.keys().nth(i % table.len().max(1)).cloned();
        match *e {
            Edit::Set(_, k, v) => {
                table.insert(KEYS[k].to_string(), value(VALUES[v]));
            }
            Edit::Replace(_, _, v) => {
                if let Some(key) = nth_key(table, entry.unwrap_or(0)) {
                    table.insert(key, value(VALUES[v]));
                }
            }
            Edit::Remove(_, entry) => {
                if let Some(key) = nth_key(table, entry) {
                    table.remove(&key);
                }
            }
        }
    }
    toml::to_string(&doc).expect("a table of TOML values is writable")
}

/// A valid scene from random parts: every mesh source, selection shape and load kind, with
/// values inside their documented ranges.
fn random_scene(rng: &mut Rng) -> String {
    let mut s = String::from("[mesh]\n");
    match rng.below(3) {
        0 => {
            let v = [2 + rng.below(5), 2 + rng.below(5), 2 + rng.below(5)];
            let split = rng.pick(&["conforming", "legacy5"]);
            s += &format!("box = {{ vertices = {v:?}, spacing = {:e}, split = \"{split}\" }}\n", 1e-3 + rng.unit());
        }
        1 => {
            let (file, format) = rng.pick(&[
                ("a.1.node", "tetgen"),
                ("a.mesh", "medit"),
                ("a.msh", "gmsh"),
                ("a.vtu", "vtu"),
                ("a.txt", "voxel"),
            ]);
            s += &format!("file = \"{file}\"\n");
            if rng.chance(0.5) {
                s += &format!("format = \"{format}\"\n");
            }
        }
        _ => {
            s += "stl = \"part.stl\"\n";
            s += &match rng.below(3) {
                0 => format!("voxel_size = {:e}\n", 1e-3 + rng.unit()),
                1 => format!("voxels = {}\n", 1 + rng.below(40)),
                _ => "tetgen = \"pq1.414a0.1\"\n".to_string(),
            };
        }
    }
    s += &format!("unit = \"{}\"\nscale = {:e}\n", rng.pick(&["m", "cm", "mm"]), 0.5 + rng.unit());
    s += &format!("translate = [{:e}, 0, {:e}]\norder = {}\n", rng.unit(), -rng.unit(), 1 + rng.below(2));
    let shapes = [
        "side = \"x_min\"",
        "box = { min = [0, 0, 0], max = [1, 1, 1] }",
        "relative_box = { min = [0, 0, 0], max = [0.1, 1, 1] }",
        "plane = { point = [0, 0, 0], normal = [1, 0, 0], tolerance = 1e-6 }",
        "half_space = { point = [0.5, 0, 0], normal = [-1, 0, 0] }",
        "sphere = { center = [0, 0, 0], radius = 0.25 }",
        "nodes = [0, 5, 7]",
        "nodes_file = \"clamp.txt\"",
        "marker = 3",
        "region = 2",
        "all = true",
    ];
    let names: Vec<String> = (0..1 + rng.below(4)).map(|i| format!("sel{i}")).collect();
    for name in &names {
        s += &format!("\n[selection.{name}]\n{}\n", rng.pick(&shapes));
    }
    for m in 0..1 + rng.below(2) {
        let model = rng.pick(&["linear", "neohookean"]);
        s += &format!(
            "\n[[material]]\nname = \"m{m}\"\nmodel = \"{model}\"\nyoungs = {:e}\npoisson = {:e}\n",
            1e3 + 1e7 * rng.unit(),
            0.45 * rng.unit()
        );
        if rng.chance(0.5) {
            s += &format!("density = {:e}\nelements = \"{}\"\n", 1000.0 * rng.unit(), &names[rng.below(names.len())]);
        }
    }
    // One fix: two fixes on one node could prescribe different values there.
    s += &format!("\n[[fix]]\nselection = \"{}\"\ncomponents = [\"x\", \"z\"]\n", names[0]);
    for _ in 0..rng.below(3) {
        let kind = match rng.below(5) {
            0 => "node_force = [0, 0, -1]".to_string(),
            1 => "total_force = [1, 0, 0]".to_string(),
            2 => "traction = [0, 1e3, 0]".to_string(),
            3 => format!("pressure = {:e}", 1e3 * rng.unit()),
            _ => "gravity = [0, 0, -9.81]".to_string(),
        };
        s += &format!("\n[[load]]\nselection = \"{}\"\n{kind}\n", &names[rng.below(names.len())]);
    }
    let model = rng.pick(&["\"linear\"", "\"nonlinear\"", "[\"linear\", \"nonlinear\"]"]);
    s += &format!(
        "\n[analysis]\nmodel = {model}\nload_steps = {}\nrtol = 1e-8\nmax_iterations = 30\n",
        1 + rng.below(4)
    );
    if rng.chance(0.5) {
        s += &format!("formulation = {}\n", rng.pick(&["\"displacement\"", "\"mixed\""]));
    }
    // Cutbacks down to a coarse smallest increment keep a scene that cannot converge
    // from retrying for long.
    s += &format!("min_load_increment = {}\n", rng.pick(&["0.05", "0.25"]));
    if rng.chance(0.3) {
        s += &format!("predictor = {}\n", rng.pick(&["\"tangent\"", "\"extrapolation\"", "\"none\""]));
    }
    if rng.chance(0.5) {
        s += "solver = \"conjugate_gradient\"\ncg_rtol = 1e-10\ncg_max_iterations = 500\npreconditioner = \"jacobi\"\n";
    } else if rng.chance(0.3) {
        // Counting negative eigenvalues takes the direct solver's LDLᵀ.
        s += "stability = true\n";
    }
    s += &format!(
        "\n[output]\ndirectory = \"out/fuzz\"\nprobe = \"{}\"\ntetgen = {}\n",
        &names[rng.below(names.len())],
        rng.chance(0.5)
    );
    s
}

proptest! {
    #![proptest_config(config(64))]

    #[test]
    fn random_valid_scenes_are_accepted_and_read_back(seed in any::<u64>()) {
        let text = random_scene(&mut Rng::new(seed));
        let scene = parse(&text)?;
        prop_assert!(scene.is_ok(), "{:?}\n{}", scene.as_ref().err(), text);
        check_accepted(&scene.unwrap())?;
    }

    #[test]
    fn edited_scenes_are_refused_or_read_back(which in 0..SCENES.len(), edits in prop::collection::vec(edit(), 1..4)) {
        let text = edited(SCENES[which], &edits);
        match parse(&text)? {
            Ok(scene) => check_accepted(&scene)?,
            Err(e) => prop_assert!(e.to_string().starts_with("f.toml"), "{}", e),
        }
    }

    #[test]
    fn damaged_scenes_are_refused_or_read_back(which in 0..SCENES.len(), edits in mutate::mutations(4)) {
        let damaged = mutate::apply(SCENES[which].as_bytes(), &edits);
        let Ok(text) = String::from_utf8(damaged) else { return Ok(()) };
        match parse(&text)? {
            Ok(scene) => check_accepted(&scene)?,
            Err(e) => prop_assert!(e.to_string().starts_with("f.toml"), "{}", e),
        }
    }
}

#[test]
fn deeply_nested_and_repeated_scenes_are_refused_within_bounds() {
    let beam_rest = SCENES[0].split_once("\n[selection").map(|(_, rest)| format!("\n[selection{rest}")).unwrap();
    for (text, expected) in [
        (format!("a = {}", "[".repeat(10_000)), "line 1, column 85"),
        (format!("a = {}", "{ b = ".repeat(10_000)), "line 1, column 485"),
        ("[a.b]\n".repeat(5_000), "line 2, column 4"),
        (format!("[mesh]\nfile = \"a.node\"\n{}", "[mesh]\n".repeat(5_000)), "line 3, column 2"),
    ] {
        match parse(&text) {
            Ok(Err(e)) => assert!(e.to_string().starts_with(&format!("f.toml {expected}")), "{e}"),
            other => panic!("{:?}", other.map(|r| r.map(|_| ()))),
        }
    }
    // Sizes are checked where the mesh is built, against the memory it needs; the reader
    // takes them as written.
    let text = format!("[mesh]\nbox = {{ vertices = [1000000000, 1000000000, 1000000000], spacing = 1 }}\n{beam_rest}");
    let scene = parse(&text).unwrap().unwrap();
    assert_eq!(scene.mesh.grid.as_ref().map(|b| b.vertices), Some([1_000_000_000; 3]));
    check_accepted(&scene).unwrap();
}
