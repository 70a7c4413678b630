//! Nearly flat elements in input meshes: the TetGen plate with a hole (`rect_hole.1`) with
//! one interior vertex moved towards the opposite face of one of its tets
//! (data/meshes/sliver/, see data/meshes/README.md): to a dihedral angle of 0.41°, to
//! 1.4e-7° (a volume 1e-8 of the original), and onto the face (zero volume). The first two
//! are warned about, naming the element, and solved to the exact answer; the last is
//! refused, naming it. No output holds NaN.
//!
//! The load has an exact solution on any mesh: the plate (−1..1 × −1..1 × −0.2..0.2 m)
//! compressed through its thickness by 25 %, on rollers at z = −0.2 and with its top's
//! normal displacement prescribed, is in uniaxial stress, since the traction-free faces
//! (outer sides, hole) are all parallel to z. Every element then has the same strain, a
//! field the elements represent exactly whatever their shape.

use crate::extremes::{lame, lateral_stretch, num, run_scene, Run};
use serde_json::Value;

const YOUNGS: f64 = 1e6;
const NU: f64 = 0.3;
/// The top face moves by −0.1 m of the 0.4 m thickness: axial stretch 0.75.
const STRETCH: f64 = 0.75;
const THICKNESS: f64 = 0.4;
/// The tet that is flattened, 0-based (element 461 of the file).
const FLAT_TET: usize = 460;

fn plate_scene(variant: &str) -> String {
    let mesh = crate::common::repo().join(format!("data/meshes/sliver/rect_hole_{variant}.1.node"));
    format!(
        "[mesh]\nfile = \"{}\"\n\n\
         [selection.bottom]\nside = \"z_min\"\n[selection.top]\nside = \"z_max\"\n\
         [selection.corner]\nsphere = {{ center = [-1, -1, -0.2], radius = 1e-6 }}\n\
         [selection.along_y]\nsphere = {{ center = [-1, 1, -0.2], radius = 1e-6 }}\n\n\
         [[material]]\nmodel = \"neohookean\"\nyoungs = {YOUNGS:e}\npoisson = {NU}\n\n\
         [[fix]]\nselection = \"bottom\"\ncomponents = [\"z\"]\n\
         # In-plane rigid motion: the corner held, and the corner along y from it held in x.\n\
         [[fix]]\nselection = \"corner\"\ncomponents = [\"x\", \"y\"]\n\
         [[fix]]\nselection = \"along_y\"\ncomponents = [\"x\"]\n\
         [[fix]]\nselection = \"top\"\ncomponents = [\"z\"]\ndisplacement = [0, 0, {}]\n\n\
         [analysis]\nmodel = [\"linear\", \"nonlinear\"]\n\n[output]\npicture = false\n",
        mesh.display(),
        (STRETCH - 1.0) * THICKNESS
    )
}

/// The largest error against the exact uniaxial field, relative to the motion: lateral
/// stretch 1 − ν ε for the linear analysis (ε = a − 1), the Neo-Hookean root otherwise.
fn max_error(run: &Run, analysis: &str) -> f64 {
    let (mu, lambda) = lame(YOUNGS, NU);
    let lateral = match analysis {
        "linear" => 1.0 - NU * (STRETCH - 1.0),
        _ => lateral_stretch(STRETCH, mu, lambda).unwrap(),
    };
    let m = tetfem_io::read_vtu(run.res.join(analysis).join("result.vtu")).unwrap();
    let u = &m.point_data.iter().find(|a| a.name == "displacement").unwrap().values;
    let mut worst = 0.0f64;
    for (v, p) in m.points.iter().enumerate() {
        let exact = [(lateral - 1.0) * (p[0] + 1.0), (lateral - 1.0) * (p[1] + 1.0), (STRETCH - 1.0) * (p[2] + 0.2)];
        for c in 0..3 {
            worst = worst.max((u[3 * v + c] - exact[c]).abs());
        }
    }
    worst / ((1.0 - STRETCH) * THICKNESS)
}

/// Every array of both analyses' result.vtu is finite.
fn assert_vtu_finite(run: &Run) {
    for analysis in ["linear", "nonlinear"] {
        let m = tetfem_io::read_vtu(run.res.join(analysis).join("result.vtu")).unwrap();
        for a in m.point_data.iter().chain(&m.cell_data) {
            if let Some(i) = a.values.iter().position(|x| !x.is_finite()) {
                panic!("{analysis}/result.vtu: {}[{i}] = {}", a.name, a.values[i]);
            }
        }
    }
}

/// The paths of summary.json that hold null, which is also what serde_json writes for NaN
/// and infinities.
fn nulls(v: &Value, path: String, out: &mut Vec<String>) {
    match v {
        Value::Null => out.push(path),
        Value::Array(a) => a.iter().enumerate().for_each(|(i, x)| nulls(x, format!("{path}[{i}]"), out)),
        Value::Object(o) => o.iter().for_each(|(k, x)| nulls(x, format!("{path}.{k}"), out)),
        _ => {}
    }
}

/// summary.json holds a null only where a value is absent by design: scene keys left
/// unset (`inputs`), no probe, no note, no meshing report, the failure of a step that
/// converged, and the energy a linear solve does not compute.
fn assert_summary_finite(summary: &Value) {
    let mut found = Vec::new();
    nulls(summary, String::new(), &mut found);
    let by_design = |p: &str| {
        p.starts_with(".inputs.")
            || p == ".mesh.meshing"
            || p.ends_with(".probe")
            || p.ends_with(".note")
            || (p.contains(".load_steps_attempted[") && p.ends_with(".failure"))
            || (p.starts_with(".analyses[0].newton_log[") && p.ends_with(".energy"))
    };
    let unexpected: Vec<&String> = found.iter().filter(|p| !by_design(p)).collect();
    assert!(unexpected.is_empty(), "null (NaN or infinite) in summary.json at {unexpected:?}");
    assert_eq!(summary["analyses"][0]["analysis"], "linear");
}

/// The warning names the count, the element (index and the file's number), its angle and
/// the remedy, in the log and in summary.json.
fn assert_warned(run: &Run, angle: &str) {
    let warnings: Vec<&str> = run.summary["warnings"].as_array().unwrap().iter().map(|w| w.as_str().unwrap()).collect();
    let w = warnings.iter().find(|w| w.contains("nearly flat")).unwrap_or_else(|| panic!("no warning: {warnings:?}"));
    for part in [
        "1 element is nearly flat",
        "below 1°",
        &format!("element {FLAT_TET}, number {} in the mesh file", FLAT_TET + 1),
        angle,
        "tetgen -pq1.414",
    ] {
        assert!(w.contains(part), "{part:?} not in the warning: {w}");
    }
    assert!(run.stderr().contains(&format!("warning: {w}")), "not in the log: {}", run.stderr());
    let quality = &run.summary["mesh"]["quality"];
    assert_eq!(quality["worst_dihedral_tet"], FLAT_TET);
}

/// A sliver of 0.41° is warned about and solved: both analyses converge to the exact
/// field to 1e-10 of the motion, and reactions balance.
#[test]
fn a_sliver_is_warned_about_and_solved_exactly() {
    let run = run_scene("sliver", "sliver", &plate_scene("sliver"));
    assert_eq!(run.output.status.code(), Some(0), "{}", run.stderr());
    assert_warned(&run, "0.4076°");
    for (i, analysis) in ["linear", "nonlinear"].into_iter().enumerate() {
        let a = &run.summary["analyses"][i];
        assert_eq!(a["status"]["status"], "converged", "{analysis}");
        let error = max_error(&run, analysis);
        eprintln!(
            "sliver, {analysis}: error {error:.1e} of the motion, imbalance {:.1e}",
            num(&a["load_imbalance_relative"])
        );
        assert!(error < 1e-10, "{analysis}: {error:e}");
        assert!(num(&a["load_imbalance_relative"]) < 1e-10, "{analysis}: {}", a["load_imbalance_relative"]);
    }
    assert_vtu_finite(&run);
    assert_summary_finite(&run.summary);
}

/// A tet flattened to 1e-8 of its volume (6V/ℓ³ ≈ 4e-9, above the 1e-12 at which meshes
/// are refused as flat to roundoff) is warned about and still solved, finite. Its
/// stiffness is about 1e8 times its neighbours', so κ(K) grows from about 1e3 to 1e11 and
/// one direct solve is good to κ·ε ≈ 1e-5 of the motion (the bound for the linear
/// analysis; measured 2e-7). Newton's iterations refine their own solves: measured 1e-14.
#[test]
fn a_nearly_zero_volume_element_is_warned_about_and_solved_finite() {
    let run = run_scene("sliver", "nearflat", &plate_scene("nearflat"));
    assert_eq!(run.output.status.code(), Some(0), "{}", run.stderr());
    assert_warned(&run, "1.359e-7°");
    let mut errors = Vec::new();
    for (i, analysis) in ["linear", "nonlinear"].into_iter().enumerate() {
        let a = &run.summary["analyses"][i];
        assert_eq!(a["status"]["status"], "converged", "{analysis}");
        let error = max_error(&run, analysis);
        eprintln!(
            "near-flat, {analysis}: error {error:.1e} of the motion, imbalance {:.1e}",
            num(&a["load_imbalance_relative"])
        );
        errors.push(error);
    }
    assert!(errors[0] < 1e-5, "linear: {:e}", errors[0]);
    assert!(errors[1] < 1e-10, "nonlinear: {:e}", errors[1]);
    assert_vtu_finite(&run);
    assert_summary_finite(&run.summary);
}

/// A tet of zero volume is refused before anything is computed, naming the file, its line
/// and the element (the file's number and tetfem's index); nothing is written.
#[test]
fn a_zero_volume_element_is_a_clear_error_naming_it() {
    let dir = crate::common::out_dir("sliver", "flat");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("scene.toml"), plate_scene("flat")).unwrap();
    let out = crate::common::tetfem_in(&["run", "scene.toml", "--out", "res"], &dir);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    for part in [
        "rect_hole_flat.1.ele line 462 (element 461)",
        &format!("tet {FLAT_TET} is degenerate"),
        "1 degenerate tets in all",
    ] {
        assert!(err.contains(part), "{part:?} not in: {err}");
    }
    assert!(!err.contains("NaN"), "{err}");
    assert!(!dir.join("res/summary.json").exists() && !dir.join("res/summary.partial.json").exists());
}
