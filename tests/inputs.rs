//! End-to-end tests of inputs that must be refused or read in full: Gmsh elements that are
//! not 4-node tets, sizes too big for the machine's memory, and numbers that overflow.

use crate::common::{repo, tetfem_in};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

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

/// Runs `tetfem` with its address space capped at 4 GB (`ulimit -v`), so that a command
/// that allocated the tens of gigabytes the inputs below ask for would die of it instead of
/// printing a refusal. `TETFEM_MEMORY_LIMIT` is cleared: the machine's own limits decide.
fn tetfem_capped(args: &[&str]) -> Output {
    Command::new("sh")
        .arg("-c")
        .arg("ulimit -v 4000000 && exec \"$0\" \"$@\"")
        .arg(env!("CARGO_BIN_EXE_tetfem"))
        .args(args)
        .current_dir(repo())
        .env_remove("TETFEM_MEMORY_LIMIT")
        .output()
        .expect("sh runs")
}

/// `tetfem` with `TETFEM_MEMORY_LIMIT` set.
fn tetfem_limited(limit: &str, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_tetfem"))
        .args(args)
        .current_dir(repo())
        .env("TETFEM_MEMORY_LIMIT", limit)
        .output()
        .expect("tetfem runs")
}

/// A box scene clamped at x = 0 and pulled down at x = max.
fn box_scene(vertices: [usize; 3], spacing: &str) -> String {
    format!(
        "[mesh]\nbox = {{ vertices = {vertices:?}, spacing = {spacing} }}\n[selection.left]\nside = \"x_min\"\n\
         [selection.right]\nside = \"x_max\"\n[[material]]\nmodel = \"linear\"\nyoungs = 1e6\npoisson = 0.3\n\
         [[fix]]\nselection = \"left\"\n[[load]]\nselection = \"right\"\nnode_force = [0, 0, -1]\n\
         [analysis]\nmodel = \"linear\"\n"
    )
}

/// An ASCII STL of the cube `[0, size]³`, outward normals.
fn cube_stl(size: f64) -> String {
    let c = |i: usize| [(i & 1) as f64 * size, ((i >> 1) & 1) as f64 * size, ((i >> 2) & 1) as f64 * size];
    let faces = [
        [0, 2, 1],
        [1, 2, 3],
        [4, 5, 6],
        [5, 7, 6],
        [0, 1, 4],
        [1, 5, 4],
        [2, 6, 3],
        [3, 6, 7],
        [0, 4, 2],
        [2, 4, 6],
        [1, 3, 5],
        [3, 7, 5],
    ];
    let mut text = String::from("solid cube\n");
    for f in faces {
        text.push_str("facet normal 0 0 0\nouter loop\n");
        for v in f {
            let [x, y, z] = c(v);
            text.push_str(&format!("vertex {x:e} {y:e} {z:e}\n"));
        }
        text.push_str("endloop\nendfacet\n");
    }
    text + "endsolid cube\n"
}

#[test]
fn a_box_too_big_for_memory_is_refused_before_its_mesh_is_allocated() {
    let dir = out_dir("huge-box");
    let scene = dir.join("scene.toml");
    std::fs::write(&scene, box_scene([1000, 1000, 1000], "1e-3")).unwrap();
    let scene = scene.to_str().unwrap();
    let out_arg = dir.join("out");
    // A billion vertices and five billion tets: 183.5 GB for the mesh alone, refused before
    // any of it is allocated (under a 4 GB address-space cap it could not be anyway).
    for command in ["run", "check"] {
        let out = tetfem_capped(
            &[command, scene, "--out", out_arg.to_str().unwrap()][..if command == "run" { 4 } else { 2 }],
        );
        assert_eq!(out.status.code(), Some(1), "{command}: {}", stderr(&out));
        let err = stderr(&out);
        assert!(
            err.contains(
                "the [mesh] box of [1000, 1000, 1000] vertices (1000000000 vertices, 4985014995 tets) needs about \
                 183.5 GB of memory, more than the"
            ),
            "{command}: {err}"
        );
        assert!(err.contains(" available (") && err.contains("pass --ignore-memory-limit to try anyway"), "{err}");
    }
    assert!(!out_arg.exists());
    // The flag skips the check: the allocation is attempted, and fails under the cap.
    let out = tetfem_capped(&["check", scene, "--ignore-memory-limit"]);
    assert!(!out.status.success());
    assert!(!stderr(&out).contains("needs about"), "{}", stderr(&out));
    assert!(stderr(&out).contains("memory allocation of"), "{}", stderr(&out));
}

#[test]
fn voxels_too_fine_for_memory_are_refused_before_the_grid_is_filled() {
    let dir = out_dir("fine-voxels");
    let cube = dir.join("cube.stl");
    std::fs::write(&cube, cube_stl(0.1)).unwrap();
    let mut surfaces = vec![cube];
    let frame = repo().join("../shared/data/stl/frame.stl");
    if frame.exists() {
        surfaces.push(frame);
    } else {
        eprintln!("skipped the frame.stl case: ../shared/data is absent");
    }
    for stl in &surfaces {
        let node = dir.join("out.node");
        let out = tetfem_capped(&["mesh", stl.to_str().unwrap(), "--voxels", "1000", "-o", node.to_str().unwrap()]);
        assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
        let err = stderr(&out);
        assert!(err.contains("by 1002×1002×1002 voxels of"), "{err}");
        assert!(err.contains("GB of memory, more than the") && err.contains("--ignore-memory-limit"), "{err}");
        assert!(!node.exists());
    }
    // 40 voxels along the cube are 64 000 voxels, 320 000 tets: they fit, and are meshed.
    let node = dir.join("cube40.node");
    let out = tetfem_capped(&["mesh", surfaces[0].to_str().unwrap(), "--voxels", "40", "-o", node.to_str().unwrap()]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(stderr(&out).contains("68921 vertices, 320000 tets"), "{}", stderr(&out));
}

#[test]
fn a_factor_beyond_the_limit_is_refused_after_its_symbolic_analysis() {
    let dir = out_dir("factor-limit");
    let scene = dir.join("scene.toml");
    std::fs::write(&scene, box_scene([60, 24, 24], "1e-3")).unwrap();
    let out_arg = dir.join("out");
    let args = ["run", scene.to_str().unwrap(), "--out", out_arg.to_str().unwrap()];
    // The mesh and the system (about 224 MB estimated) fit in 550 MB; the factor's
    // 54 million values (432 MB), known from the symbolic analysis, do not fit in what is
    // left, and the numeric factorization is not started.
    let out = tetfem_limited("550MB", &args);
    assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
    let err = stderr(&out);
    assert!(err.contains("the direct solver's factor ("), "{err}");
    assert!(err.contains("stored values for 101952 unknowns) needs about"), "{err}");
    assert!(err.contains("available (TETFEM_MEMORY_LIMIT = 550MB, less the"), "{err}");
    assert!(err.contains("conjugate_gradient") && err.contains("--ignore-memory-limit"), "{err}");
    assert!(!out_arg.join("summary.json").exists());
    // The system itself does not fit in 150 MB: refused before the assembler is built.
    let out = tetfem_limited("150MB", &args);
    assert_eq!(out.status.code(), Some(1));
    assert!(
        stderr(&out).contains("the analysis of 34560 vertices and 156055 tets (103680 unknowns"),
        "{}",
        stderr(&out)
    );
    // An unreadable limit is an error, not ignored.
    let out = tetfem_limited("lots", &args);
    assert_eq!(out.status.code(), Some(1));
    assert!(stderr(&out).contains("TETFEM_MEMORY_LIMIT = \"lots\": expected a number of bytes"), "{}", stderr(&out));
}

#[test]
fn the_memory_flag_overrides_the_limit() {
    let dir = out_dir("override");
    let scene = dir.join("scene.toml");
    std::fs::write(&scene, box_scene([6, 3, 3], "0.1")).unwrap();
    let out_arg = dir.join("out");
    let args = ["run", "-q", scene.to_str().unwrap(), "--out", out_arg.to_str().unwrap()];
    let out = tetfem_limited("1kB", &args);
    assert_eq!(out.status.code(), Some(1));
    assert!(stderr(&out).contains("more than the 0 kB available (TETFEM_MEMORY_LIMIT = 1kB"), "{}", stderr(&out));
    let out = tetfem_limited("1kB", &[&args[..], &["--ignore-memory-limit"]].concat());
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(out_arg.join("summary.json").exists());
}

#[test]
fn voxel_headers_that_overflow_or_underflow_are_refused_naming_the_line() {
    let dir = out_dir("voxel-range");
    let occupancy = "0100\n0000\n0010\n0000\n0000\n0000\n";
    for (name, dx, message) in [
        (
            "huge.txt",
            "1e308",
            "huge.txt line 1: expected a header whose grid tetfem can mesh, found the grid's far corner along x (0 + 2 \
             × 1e308) overflows to inf",
        ),
        ("tiny.txt", "1e-320", "tiny.txt line 1: expected a header whose grid tetfem can mesh, found a spacing of"),
    ] {
        let path = dir.join(name);
        std::fs::write(&path, format!("0 0 0 {dx} 2 1 3\n{occupancy}")).unwrap();
        let out = tetfem(&["info", path.to_str().unwrap()]);
        assert_eq!(out.status.code(), Some(1), "{name}: {}", stdout(&out));
        assert!(stderr(&out).contains(message), "{name}: {}", stderr(&out));
        assert!(!stdout(&out).contains("no problems found"));
        let node = dir.join(format!("{name}.node"));
        let out = tetfem(&["mesh", path.to_str().unwrap(), "-o", node.to_str().unwrap()]);
        assert_eq!(out.status.code(), Some(1), "{name}");
        assert!(!node.exists(), "{name}: nothing is written");
    }
    // The same grid with dx = 0.25 is read and meshed, volume 2 voxels.
    let path = dir.join("good.txt");
    std::fs::write(&path, format!("0 0 0 0.25 2 1 3\n{occupancy}")).unwrap();
    let out = tetfem(&["info", "--json", path.to_str().unwrap()]);
    assert!(out.status.success(), "{}", stderr(&out));
    let info: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!((info["volume"].as_f64().unwrap() - 2.0 * 0.25f64.powi(3)).abs() < 1e-15, "{info}");
}

#[test]
fn sizes_whose_volumes_leave_f64_are_refused_not_computed() {
    let dir = out_dir("f64-range");
    // An STL scaled by 1e300: its voxels' volumes overflow.
    let big = dir.join("big.stl");
    std::fs::write(&big, cube_stl(1e300)).unwrap();
    let node = dir.join("big.node");
    let out = tetfem(&["mesh", big.to_str().unwrap(), "--voxels", "10", "-o", node.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
    assert!(stderr(&out).contains("the spacing is too large (is the unit right?)"), "{}", stderr(&out));
    assert!(!node.exists());
    // A box spacing whose tets' volumes under- or overflow: refused by the scene's
    // validation, naming the key, before any mesh is built.
    for (spacing, needle) in [
        ("1e300", "[mesh] box.spacing = 1e300: gives cells of 1e300 m"),
        ("1e-110", "[mesh] box.spacing = 1e-110: gives cells of 1e-110 m"),
    ] {
        let scene = dir.join("scene.toml");
        std::fs::write(&scene, box_scene([4, 2, 2], spacing)).unwrap();
        let out = tetfem(&["check", scene.to_str().unwrap()]);
        assert_eq!(out.status.code(), Some(1), "{spacing}");
        assert!(stderr(&out).contains(needle), "{spacing}: {}", stderr(&out));
    }
    // A TetGen mesh with coordinates of 1e200: refused as a whole, at the wrong scale, naming
    // the vertex that lies farthest out.
    std::fs::write(dir.join("far.node"), "4 3 0 0\n1 0 0 0\n2 1e200 0 0\n3 0 1e200 0\n4 0 0 1e200\n").unwrap();
    std::fs::write(dir.join("far.ele"), "1 4 0\n1 1 2 3 4\n").unwrap();
    let out = tetfem(&["info", dir.join("far.node").to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1), "{}", stdout(&out));
    let err = stderr(&out);
    assert!(err.contains("far.ele: the mesh's mean edge length is inf (vertex 1 lies at 1e200)"), "{err}");
    assert!(err.contains("allowed: mean edge lengths from 1e-99 to 1e96"), "{err}");
}
