//! End-to-end tests of inputs that must be refused or read in full: Gmsh elements that are
//! not 4-node tets, sizes too big for the machine's memory, and numbers that overflow.

use crate::common::{repo, tetfem_in};
use std::path::{Path, PathBuf};
use std::process::Output;

fn out_dir(name: &str) -> PathBuf {
    let dir = crate::common::out_dir("inputs", name);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn tetfem(args: &[&str]) -> Output {
    tetfem_in(args, &repo())
}

fn stdout(out: &Output) -> String {
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// The Gmsh fixtures of tetfem-io's tests, written by Gmsh itself.
fn gmsh_fixture(name: &str) -> PathBuf {
    repo().join("crates/io/tests/data").join(name)
}

/// A scene on a Gmsh file of the two unit cubes: clamped at x = 0 (physical surface 3),
/// pulled down at x = 2 (physical surface 4).
fn two_blocks_scene(file: &Path, order: u8) -> String {
    format!(
        r#"
[mesh]
file = "{}"
order = {order}
[selection.left]
marker = 3
[selection.right]
marker = 4
[[material]]
model = "linear"
youngs = 1e6
poisson = 0.3
[[fix]]
selection = "left"
[[load]]
selection = "right"
node_force = [0, 0, -1]
"#,
        file.display()
    )
}

/// Runs a scene written into its own directory; returns the run's output and its summary.
fn run_scene(name: &str, text: &str) -> (Output, Option<serde_json::Value>) {
    let dir = out_dir(name);
    let scene = dir.join("scene.toml");
    std::fs::write(&scene, text).unwrap();
    let out = tetfem(&["run", scene.to_str().unwrap(), "--out", dir.join("out").to_str().unwrap()]);
    let summary = std::fs::read_to_string(dir.join("out/summary.json")).ok().map(|t| serde_json::from_str(&t).unwrap());
    (out, summary)
}

fn max_displacement(summary: &serde_json::Value) -> f64 {
    summary["analyses"][0]["max_displacement_m"].as_f64().unwrap()
}

#[test]
fn gmsh_ten_node_tets_are_read_and_said_so() {
    let order2 = gmsh_fixture("two_blocks_order2_v41.msh");
    let out = tetfem(&["info", order2.to_str().unwrap()]);
    assert!(out.status.success(), "{}", stderr(&out));
    let text = stdout(&out);
    assert!(text.contains("23 vertices, 48 tets"), "{text}");
    assert!(text.contains("note: read 48 10-node tetrahedra (type 11) as 4-node tets on their corners"), "{text}");
    assert!(text.contains("note: read 8 6-node triangles (type 9)"), "{text}");
    let out = tetfem(&["info", "--json", order2.to_str().unwrap()]);
    let info: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(info["tets"], 48);
    assert_eq!(info["boundary_markers"]["3"], 4);
    assert!(info["notes"].as_array().unwrap().iter().any(|n| n.as_str().unwrap().contains("10-node tetrahedra")));

    // With 10-node tets asked for, the file's straight-sided elements are exactly tetfem's
    // 10-node tets on the same corners: the run equals the one on the first-order file.
    let (out, summary) = run_scene("order2-from-tet10", &two_blocks_scene(&order2, 2));
    assert!(out.status.success(), "{}", stderr(&out));
    let log = stderr(&out);
    assert!(log.contains("note: the file's 10-node tets are straight-sided"), "{log}");
    let from_tet10 = summary.unwrap();
    let (out, summary) = run_scene("order2-from-tet4", &two_blocks_scene(&gmsh_fixture("two_blocks_v41.msh"), 2));
    assert!(out.status.success(), "{}", stderr(&out));
    let from_tet4 = summary.unwrap();
    assert_eq!(from_tet10["dofs"]["nodes"], from_tet4["dofs"]["nodes"]);
    let (a, b) = (max_displacement(&from_tet10), max_displacement(&from_tet4));
    assert!(a > 1e-7 && (a - b).abs() <= 1e-12 * b, "{a} vs {b}");

    // At order 1 the corners are used, and the note says how to get 10-node tets.
    let (out, summary) = run_scene("order1-from-tet10", &two_blocks_scene(&order2, 1));
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(stderr(&out).contains("set `order = 2` in [mesh] for 10-node tets"), "{}", stderr(&out));
    assert_eq!(summary.unwrap()["dofs"]["nodes"], 23);
}

#[test]
fn gmsh_curved_ten_node_tets_get_a_warning_at_order_2() {
    let dir = out_dir("curved");
    let cylinder = gmsh_fixture("cylinder_order2_v41.msh");
    let scene = format!(
        "[mesh]\nfile = \"{}\"\norder = 2\n[selection.bottom]\nplane = {{ point = [0, 0, 0], normal = [0, 0, 1] }}\n\
         [[material]]\nmodel = \"linear\"\nyoungs = 1e6\npoisson = 0.3\n[[fix]]\nselection = \"bottom\"\n",
        cylinder.display()
    );
    std::fs::write(dir.join("scene.toml"), scene).unwrap();
    let out = tetfem(&["check", dir.join("scene.toml").to_str().unwrap()]);
    assert!(out.status.success(), "{}", stderr(&out));
    let text = stdout(&out);
    assert!(text.contains("warning: the file's 10-node tets have curved edges (an edge node lies"), "{text}");
}

#[test]
fn gmsh_elements_that_cannot_be_read_are_errors_naming_the_line() {
    let dir = out_dir("gmsh-bad");
    let v22 = std::fs::read_to_string(gmsh_fixture("two_blocks_v22.msh")).unwrap();
    // Line 51 of the file is element 11, a tet: `11 4 2 1 1 13 15 17 16`.
    let line = v22.lines().nth(50).unwrap();
    assert_eq!(line, "11 4 2 1 1 13 15 17 16");
    for (name, replacement, message) in [
        (
            "unknown.msh",
            "11 999 2 1 1 13 15 17 16",
            "unknown.msh line 51: expected a Gmsh element type (1 to 31, 92 or 93), found element 11 of type 999",
        ),
        (
            "short.msh",
            "11 11 2 1 1 13 15 17 16",
            "short.msh line 51: expected 10 node tags for a 10-node tetrahedron (element type 11), found 4 in \
             element 11",
        ),
        (
            "hex.msh",
            "11 5 2 1 1 13 15 17 16 1 2 3 4",
            "hex.msh line 51: expected tetrahedra (element type 4 or 11) as the volume elements",
        ),
    ] {
        let path = dir.join(name);
        std::fs::write(&path, v22.replacen(line, replacement, 1)).unwrap();
        let out = tetfem(&["info", path.to_str().unwrap()]);
        assert_eq!(out.status.code(), Some(1), "{name}: {}", stdout(&out));
        assert!(stderr(&out).contains(message), "{name}: {}", stderr(&out));
        assert!(!stdout(&out).contains("no problems found"), "{name}");
    }
}
