//! `tetfem fit` end to end: Treloar's data fitted, the outputs written, the scene snippet
//! run by the solver on a homogeneous cube, and bad input refused with file and line.

use crate::common::{out_dir, repo, tetfem_in};
use std::path::PathBuf;
use tetfem_fit::{Mode, Model, ModelKind, Volume};

fn treloar() -> Vec<String> {
    ["uniaxial", "equibiaxial", "pure_shear"]
        .iter()
        .map(|m| repo().join(format!("data/fit/treloar_{m}.csv")).display().to_string())
        .collect()
}

fn fit_in(name: &str, extra: &[&str]) -> (PathBuf, std::process::Output) {
    let dir = out_dir("fit", name);
    std::fs::create_dir_all(&dir).unwrap();
    let files = treloar();
    let mut args: Vec<&str> = vec!["fit"];
    args.extend(files.iter().map(String::as_str));
    args.extend_from_slice(extra);
    let out = tetfem_in(&args, &dir);
    (dir, out)
}

/// The Yeoh fit of Treloar's three tests: fit.json, material.toml and fit.png are written;
/// the snippet, pasted into a scene of a cube stretched uniaxially (10-node tets, mixed
/// formulation, traction-free sides), gives the fitted model's nominal stress at three stretches
/// within 0.1 % (the solver's ν = 0.4999 against the incompressible fit) and the data's
/// within the fit's own error there.
#[test]
fn treloar_yeoh_fit_runs_in_a_scene() {
    let (dir, out) = fit_in("yeoh", &["--model", "yeoh", "--out", "res"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("c20") && stdout.contains("pure_shear") && stdout.contains("[[material]]"), "{stdout}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("res/fit.json")).unwrap()).unwrap();
    assert_eq!(json["parameters"]["model"], "yeoh");
    let values: Vec<f64> =
        json["statistics"]["values"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    assert_eq!(values.len(), 3);
    assert_eq!(json["parameters"]["c10"].as_f64().unwrap(), values[0]);
    let png = std::fs::File::open(dir.join("res/fit.png")).unwrap();
    let info = png::Decoder::new(std::io::BufReader::new(png)).read_info().unwrap().info().clone();
    assert_eq!((info.width, info.height), (1200, 780));
    let material = std::fs::read_to_string(dir.join("res/material.toml")).unwrap();

    let fitted = Model { kind: ModelKind::Yeoh, volume: Volume::Incompressible };
    let data = tetfem_fit::TestData::read(&repo().join("data/fit/treloar_uniaxial.csv")).unwrap();
    let side = 0.1;
    for (i, &stretch) in [1.39, 2.42, 4.03].iter().enumerate() {
        let scene = cube_scene(&material, (stretch - 1.0) * side);
        let case = dir.join(format!("cube{i}"));
        std::fs::create_dir_all(&case).unwrap();
        std::fs::write(case.join("scene.toml"), scene).unwrap();
        let run = tetfem_in(&["run", "--quiet", "scene.toml"], &case);
        assert!(run.status.success(), "λ = {stretch}: {}", String::from_utf8_lossy(&run.stderr));
        let s: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(case.join("out/summary.json")).unwrap()).unwrap();
        let a = s["analyses"].as_array().unwrap().iter().find(|a| a["analysis"] == "nonlinear").unwrap();
        assert_eq!(a["status"]["status"], "converged");
        let x1 = a["reactions"].as_array().unwrap().iter().find(|r| r["fix"] == "x1").unwrap();
        let nominal = x1["force_n"][0].as_f64().unwrap() / (side * side);
        let model = fitted.nominal_stress(&values, Mode::Uniaxial, stretch).unwrap();
        assert!((nominal / model - 1.0).abs() < 1e-3, "λ = {stretch}: solver {nominal} Pa, fitted model {model} Pa");
        let measured = data.points.iter().find(|q| (q.stretch - stretch).abs() < 1e-9).unwrap().stress;
        let fit_error = (model / measured - 1.0).abs();
        assert!(
            (nominal / measured - 1.0).abs() < fit_error + 1e-3,
            "λ = {stretch}: solver {nominal}, data {measured}"
        );
    }
}

/// A cube of side 0.1 m (27 vertices, 10-node tets) stretched along x by `dx`, symmetry
/// planes on y_min and z_min, the other sides free: homogeneous uniaxial tension, the
/// state a cylinder between frictionless plates holds too (a box is what a scene meshes
/// itself, without a faceted cross-section to correct the area for).
fn cube_scene(material: &str, dx: f64) -> String {
    format!(
        r#"[mesh]
box = {{ vertices = [3, 3, 3], spacing = 0.05 }}
order = 2
[selection.x0]
side = "x_min"
[selection.x1]
side = "x_max"
[selection.y0]
side = "y_min"
[selection.z0]
side = "z_min"
{material}
[[fix]]
selection = "x0"
components = ["x"]
[[fix]]
selection = "x1"
components = ["x"]
displacement = [{dx}, 0, 0]
[[fix]]
selection = "y0"
components = ["y"]
[[fix]]
selection = "z0"
components = ["z"]
[analysis]
model = "nonlinear"
formulation = "mixed"
load_steps = 8
rtol = 1e-10
[output]
directory = "out"
surface_stl = false
picture = false
"#
    )
}

/// `--compare` fits every model and writes compare.json; each model's row is there.
#[test]
fn compare_tabulates_every_model() {
    let (dir, out) = fit_in("compare", &["--compare", "--out", "cmp"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let table = String::from_utf8_lossy(&out.stdout);
    for kind in ModelKind::ALL {
        assert!(table.lines().any(|l| l.starts_with(kind.key())), "{kind} missing:\n{table}");
    }
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("cmp/compare.json")).unwrap()).unwrap();
    assert_eq!(json.as_array().unwrap().len(), 5);
    assert_eq!(json[4]["model"], "ogden3");
}

/// A bad data file is refused with its name and line, exit code 1, and nothing written.
#[test]
fn bad_data_names_file_and_line() {
    let dir = out_dir("fit", "bad");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("bad.csv"), "# test\nmode,uniaxial\nstretch,nominal_stress_kpa\n1.1,10\n1.2,x\n").unwrap();
    let out = tetfem_in(&["fit", "bad.csv", "--model", "neohookean", "--out", "res"], &dir);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("bad.csv, line 5: stress `x` is not a finite number"), "{err}");
    assert!(!dir.join("res").exists(), "nothing written");
    let out = tetfem_in(&["fit", "bad.csv", "--model", "ogden4"], &dir);
    assert_ne!(out.status.code(), Some(0));
}

/// A compressible fit through the command line: `--poisson` reaches the fit and the
/// snippet, `--stability-range MIN,MAX` the stability check, and Neo-Hookean's scene
/// table carries `youngs` = 2μ(1 + ν).
#[test]
fn compressible_fit_and_stability_range_reach_the_outputs() {
    let (dir, out) = fit_in(
        "poisson",
        &["--model", "neohookean", "--poisson", "0.45", "--stability-range", "0.5,4", "--out", "res", "--quiet"],
    );
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stderr).contains("warning: "), "--quiet still prints the warnings");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("res/fit.json")).unwrap()).unwrap();
    assert_eq!(json["volume"]["poisson"].as_f64(), Some(0.45));
    assert_eq!(json["stability"]["range"], serde_json::json!([0.5, 4.0]));
    let mu = json["statistics"]["values"][0].as_f64().unwrap();
    let youngs = json["parameters"]["youngs"].as_f64().unwrap();
    assert!((youngs / (2.0 * mu * 1.45) - 1.0).abs() < 1e-12, "E {youngs}, μ {mu}");
    let toml = std::fs::read_to_string(dir.join("res/material.toml")).unwrap();
    assert!(toml.contains("model = \"neohookean\"") && toml.contains("poisson = 0.45"), "{toml}");
}
