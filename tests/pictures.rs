//! The pictures a run draws, read back: `picture.png` beside `picture.svg` for each
//! `[output] picture_field`, and the load path of a load-stepped nonlinear run.

use crate::scenes::run_edited;
use std::collections::BTreeSet;
use std::path::Path;

/// Decodes a PNG: its width, height and distinct colours.
fn decode(path: &Path) -> (u32, u32, BTreeSet<[u8; 3]>) {
    let file = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut reader = png::Decoder::new(std::io::BufReader::new(file)).read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgb, "{}", path.display());
    let colours = buf[..info.buffer_size()].chunks(3).map(|c| [c[0], c[1], c[2]]).collect();
    (info.width, info.height, colours)
}

/// The default scene's pictures: a PNG 1200 pixels wide (1800 with three views) that
/// decodes, with the shaded colour map's many colours, not a blank or one-colour image,
/// for the displacement and the recovered von Mises stress; the same scene twice gives the
/// same bytes.
#[test]
fn picture_png_is_drawn_for_each_field() {
    let (dir, _) = run_edited("beam.toml", "picture-displacement", |s| {
        s.replace("model = [\"linear\", \"nonlinear\"]", "model = \"linear\"")
    });
    let (w, h, colours) = decode(&dir.join("picture.png"));
    assert_eq!(w, 1200);
    assert!((300..=1200).contains(&h), "height {h}");
    assert!(colours.len() > 200, "{} colours", colours.len());
    assert!(dir.join("picture.svg").exists());
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    let files = summary["analyses"][0]["files"].as_array().unwrap();
    assert!(files.iter().any(|f| f == "picture.png"), "{files:?}");

    let von_mises = |s: String| {
        s.replace("model = [\"linear\", \"nonlinear\"]", "model = \"linear\"")
            .replace("probe = \"tip\"", "probe = \"tip\"\npicture_field = \"von_mises\"\npicture_views = 3")
    };
    let (dir_vm, _) = run_edited("beam.toml", "picture-von-mises", von_mises);
    let (w, h3, colours_vm) = decode(&dir_vm.join("picture.png"));
    assert_eq!(w, 1800);
    assert!((300..=1800).contains(&h3), "height {h3}");
    assert!(colours_vm.len() > 200, "{} colours", colours_vm.len());
    let svg = std::fs::read_to_string(dir_vm.join("picture.svg")).unwrap();
    assert!(svg.contains("von Mises (recovered) [Pa]"), "the SVG's colour bar names another field");
    let (again, _) = run_edited("beam.toml", "picture-von-mises-again", von_mises);
    assert_eq!(
        std::fs::read(dir_vm.join("picture.png")).unwrap(),
        std::fs::read(again.join("picture.png")).unwrap(),
        "the same run drew two different pictures"
    );
}

/// A picture of a field the run does not compute is refused before solving, naming the
/// key and what would compute it.
#[test]
fn a_pressure_picture_needs_a_mixed_formulation() {
    let text = std::fs::read_to_string(crate::common::repo().join("data/scenes/beam.toml"))
        .unwrap()
        .replace("probe = \"tip\"", "probe = \"tip\"\npicture_field = \"pressure\"");
    let dir = crate::common::out_dir("pictures", "pressure-refused");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("scene.toml"), text).unwrap();
    let out = crate::common::tetfem_in(&["run", "--quiet", "scene.toml", "--out", "res"], &dir);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("[output] picture_field = \"pressure\"") && err.contains("formulation = \"mixed\""), "{err}");
    assert!(!dir.join("res/summary.json").exists());
}

/// A nonlinear run under load control in four steps writes its load path: the rest state
/// and each step, the probe's displacement growing with the load, and the plot as PNG.
#[test]
fn load_steps_write_a_load_path() {
    let (dir, summary) = run_edited("beam.toml", "load-path", |s| {
        s.replace("model = [\"linear\", \"nonlinear\"]", "model = \"nonlinear\"\nload_steps = 4")
    });
    let csv = std::fs::read_to_string(dir.join("path.csv")).unwrap();
    let rows: Vec<Vec<f64>> =
        csv.lines().skip(1).map(|l| l.split(',').take(6).map(|v| v.parse().unwrap()).collect()).collect();
    let factors: Vec<f64> = rows.iter().map(|r| r[1]).collect();
    assert_eq!(factors, [0.0, 0.25, 0.5, 0.75, 1.0]);
    // The tip goes down (u_z < 0) further at every step; the last row is the result's.
    assert!(rows.windows(2).all(|w| w[1][4] < w[0][4]), "{csv}");
    let probe = summary["analyses"][0]["probe"]["mean_displacement_m"][2].as_f64().unwrap();
    assert!((rows[4][4] - probe).abs() <= 1e-12 * probe.abs(), "{} against {probe}", rows[4][4]);
    let (w, h, colours) = decode(&dir.join("path.png"));
    assert_eq!((w, h), (1200, 780));
    assert!(colours.len() > 10);
    assert!(dir.join("path.svg").exists());
    // The summary's arc_length_path is an arc-length run's.
    assert!(summary["analyses"][0].get("arc_length_path").is_none_or(|p| p.is_null()));
}
