//! End-to-end tests of surface meshing and mesh formats: `tetfem mesh`, `tetfem info`, and
//! scenes that start from an STL.

use crate::common::{out_dir, repo, tetfem_in};
use std::path::{Path, PathBuf};
use std::process::Output;

/// The repository's `data/meshes`; a checkout without it fails rather than passing untested.
fn meshes() -> PathBuf {
    let dir = repo().join("data/meshes");
    assert!(dir.is_dir(), "test data missing: {}", dir.display());
    dir
}

fn tmp(name: &str) -> PathBuf {
    let dir = out_dir("meshing", name);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn tetfem(args: &[&str]) -> Output {
    tetfem_in(args, &repo())
}

fn ok(out: Output) -> Output {
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    out
}

fn info(path: &Path) -> serde_json::Value {
    let out = ok(tetfem(&["info", "--json", path.to_str().unwrap()]));
    serde_json::from_slice(&out.stdout).unwrap()
}

/// Runs `scene` into an output folder of its own for `test`: tests run in parallel, and
/// two of them run the same scene.
fn max_displacement(test: &str, scene: &str) -> (f64, serde_json::Value) {
    let dir = tmp(&format!("{test}-{scene}"));
    let path = repo().join("data/scenes").join(scene);
    ok(tetfem(&["run", "--quiet", path.to_str().unwrap(), "--out", dir.to_str().unwrap()]));
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert!(dir.join("surface.stl").exists());
    (s["analyses"][0]["max_displacement_m"].as_f64().unwrap(), s)
}

#[test]
fn stl_by_voxels_matches_the_box_mesh() {
    let (boxed, _) = max_displacement("voxels", "stl_bar_box.toml");
    let (voxels, s) = max_displacement("voxels", "stl_bar_voxels.toml");
    // The voxel grid is padded by one voxel, which mirrors the cube split against the box
    // mesh's: the same bar with mirrored tets, so the tips agree well within 1e-3 though not
    // to roundoff.
    let diff = (voxels - boxed).abs() / boxed;
    assert!(diff < 1e-3, "voxels {voxels} vs box {boxed}");
    assert!(s["mesh"]["meshing"]["relative_volume_error"].as_f64().unwrap().abs() < 1e-12);
}

#[cfg(feature = "tetgen")]
#[test]
fn stl_by_tetgen_matches_the_box_mesh_within_discretization_error() {
    let (boxed, _) = max_displacement("tetgen", "stl_bar_box.toml");
    let (tetgen, s) = max_displacement("tetgen", "stl_bar_tetgen.toml");
    let diff = (tetgen - boxed).abs() / boxed;
    eprintln!("TetGen bar: {tetgen} m against the box mesh's {boxed} m ({:.2} %)", 100.0 * diff);
    // Both are P1 meshes of about 4 elements through the depth, which lock in bending
    // differently (Euler–Bernoulli gives 0.0125 m), so they differ by several percent (the
    // test prints it); 10 % bounds that and still catches a wrong mesh or load.
    assert!(diff < 0.10, "TetGen {tetgen} vs box {boxed}");
    assert!(s["mesh"]["meshing"]["relative_volume_error"].as_f64().unwrap().abs() < 1e-9);
}

#[test]
fn voxel_volume_error_shrinks_as_voxels_halve() {
    let data = meshes();
    let spot = data.join("stl/spot.stl");
    let dir = tmp("spot-voxels");
    let mut errors = Vec::new();
    for size in ["0.25", "0.125"] {
        let out_path = dir.join(format!("spot-{size}.mesh"));
        let out = ok(tetfem(&["mesh", spot.to_str().unwrap(), "-o", out_path.to_str().unwrap(), "--voxel-size", size]));
        let volume = info(&out_path)["volume"].as_f64().unwrap();
        errors.push((volume - 141.67079) / 141.67079);
        assert!(String::from_utf8_lossy(&out.stderr).contains("%"), "the volume error is reported");
    }
    eprintln!("spot voxel volume errors: {errors:?}");
    assert!(errors[1].abs() < errors[0].abs(), "{errors:?}");
}

#[test]
fn tetgen_made_spot_has_the_stl_volume() {
    let data = meshes();
    let v = info(&data.join("tetgen/spot.1.node"));
    assert_eq!(v["vertices"], 18670);
    assert_eq!(v["tets"], 78503);
    let volume = v["volume"].as_f64().unwrap();
    assert!((volume - 141.67079).abs() / 141.67079 < 1e-3, "{volume}");
}

#[cfg(feature = "tetgen")]
#[test]
fn our_tetgen_path_gives_the_stl_volume() {
    let data = meshes();
    let dir = tmp("spot-tetgen");
    let out_path = dir.join("spot.node");
    ok(tetfem(&[
        "mesh",
        data.join("stl/spot.stl").to_str().unwrap(),
        "-o",
        out_path.to_str().unwrap(),
        "--tetgen",
        "pq1.414",
    ]));
    let v = info(&out_path);
    let volume = v["volume"].as_f64().unwrap();
    assert!((volume - 141.67079).abs() / 141.67079 < 1e-3, "{volume}");
}

#[cfg(feature = "tetgen")]
#[test]
fn broken_surface_gets_a_clear_error_suggesting_voxels() {
    let dir = tmp("broken");
    // The bar with one triangle left out: an open surface.
    let text = std::fs::read_to_string(repo().join("data/meshes/bar.stl")).unwrap();
    let facets: Vec<&str> = text.split("facet normal").collect();
    let broken = facets[..facets.len() - 1].join("facet normal") + "endsolid bar\n";
    let path = dir.join("open.stl");
    std::fs::write(&path, broken).unwrap();
    let out =
        tetfem(&["mesh", path.to_str().unwrap(), "-o", dir.join("x.node").to_str().unwrap(), "--tetgen", "pq1.414"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("voxel"), "{err}");
    // The voxel path copes with the hole.
    ok(tetfem(&["mesh", path.to_str().unwrap(), "-o", dir.join("y.node").to_str().unwrap(), "--voxel-size", "0.01"]));
    // The README's note that TetGen aborts on bunny.stl is TetGen's own (ASCII-only) STL
    // reader: welded, the binary bunny is a clean closed surface and tetfem's TetGen path
    // meshes it (see the tetfem-mesh tests).
}

#[test]
fn formats_convert_into_each_other() {
    let data = meshes();
    let dir = tmp("convert");
    let source = data.join("gmsh/bracket_v41.msh");
    let reference = info(&source);
    assert_eq!(reference["regions"]["1"], 3270);
    assert_eq!(reference["boundary_markers"]["2"], 1460);
    let mut previous = source;
    for ext in ["mesh", "node", "vtu", "msh"] {
        let next = dir.join(format!("bracket.{ext}"));
        ok(tetfem(&["mesh", previous.to_str().unwrap(), "-o", next.to_str().unwrap(), "--quiet"]));
        let read = if ext == "node" { dir.join("bracket.node") } else { next.clone() };
        let v = info(&read);
        assert_eq!(v["tets"], 3270, "{ext}");
        assert_eq!(v["vertices"], 924, "{ext}");
        assert!((v["volume"].as_f64().unwrap() - reference["volume"].as_f64().unwrap()).abs() < 1e-18, "{ext}");
        previous = next;
    }
    // Tags survive MEDIT and Gmsh; TetGen .node/.ele and .vtu here carry none forward.
    let again = info(&dir.join("bracket.mesh"));
    assert_eq!(again["regions"]["1"], 3270);
    for key in ["file", "bounding_box", "quality", "boundary_faces", "components", "problems"] {
        assert!(!again[key].is_null(), "{key}");
    }
    assert_eq!(again["quality"]["min_dihedral_deg"], reference["quality"]["min_dihedral_deg"]);
}
