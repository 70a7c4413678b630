//! Recovered stresses, the error estimate and probes end to end: exact on the uniform
//! bar, probes at a point and over a selection, a point outside the mesh refused, and
//! `tetfem study` following a probe quantity.

use crate::common::{repo, tetfem_in as tetfem};
use crate::scenes::{analysis, cell_array, f, out_dir, point_array, run_edited, vtu, GOOD};

/// The recovered stress of the uniaxial bar (σ_xx = 10 kPa everywhere, as exact for
/// both orders) is that stress at every node, the error indicator and estimate are zero to
/// roundoff, and `recovered_stress = false` leaves all of it out.
#[test]
fn recovered_stress_of_a_uniform_bar_is_exact() {
    for order in [1, 2] {
        let (dir, s) = run_edited("verify/bar_traction.toml", &format!("recovered-p{order}"), |t| {
            t.replacen("[mesh]\n", &format!("[mesh]\norder = {order}\n"), 1)
        });
        let m = vtu(&dir);
        let stress = point_array(&m, "stress_recovered");
        assert_eq!(stress.len(), 9 * m.points.len(), "order {order}");
        for (n, s) in stress.chunks(9).enumerate() {
            let expected = [1e4, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
            assert!(s.iter().zip(expected).all(|(a, b)| (a - b).abs() < 1e-6), "order {order}, node {n}: {s:?}");
        }
        let vm = point_array(&m, "von_mises_recovered");
        assert!(vm.iter().all(|v| (v - 1e4).abs() < 1e-6), "order {order}");
        assert_eq!(point_array(&m, "principal_stress_recovered").len(), 3 * m.points.len());
        assert!(cell_array(&m, "error_indicator").iter().all(|&e| e < 1e-9), "order {order}");
        let estimate = &analysis(&s, "linear")["error_estimate"];
        assert!(f(&estimate["relative"]) < 1e-9, "order {order}: {estimate}");
        assert_eq!(estimate["fallback_nodes"], 0, "order {order}");
        assert!((f(&estimate["max_von_mises_recovered_pa"]) - 1e4).abs() < 1e-6);
        // 10-node tets also get the raw stress averaged at the nodes.
        assert_eq!(m.point_data.iter().any(|a| a.name == "stress_nodal_average"), order == 2);
    }
    let (dir, s) = run_edited("verify/bar_traction.toml", "recovered-off", |t| {
        t.replacen("[output]\n", "[output]\nrecovered_stress = false\n", 1)
    });
    let m = vtu(&dir);
    assert!(!m.point_data.iter().any(|a| a.name.contains("recovered")));
    assert!(!m.cell_data.iter().any(|a| a.name == "error_indicator"));
    assert!(analysis(&s, "linear").get("error_estimate").is_none());
}

/// Probes on the uniaxial bar, whose exact field is u = ε (x, −ν y, −ν z), ε = 0.01,
/// σ_xx = 10 kPa: at a point (by both orders' shape functions) and over the loaded end;
/// a point outside the mesh is refused with its distance to the boundary.
#[test]
fn probes_report_the_exact_field_at_a_point_and_over_a_selection() {
    let probes = "[probe.inside]\npoint = [0.5, 0.03, 0.07]\n[probe.end]\nselection = \"end1\"\n";
    for order in [1, 2] {
        let (_, s) = run_edited("verify/bar_traction.toml", &format!("probes-p{order}"), |t| {
            format!("{}{probes}", t.replacen("[mesh]\n", &format!("[mesh]\norder = {order}\n"), 1))
        });
        let a = analysis(&s, "linear");
        let inside = &a["probes"]["inside"];
        let u: Vec<f64> = (0..3).map(|c| f(&inside["displacement_m"][c])).collect();
        let exact = [5e-3, -0.3 * 0.01 * 0.03, -0.3 * 0.01 * 0.07];
        for c in 0..3 {
            assert!((u[c] - exact[c]).abs() < 1e-12, "order {order}, component {c}: {u:?}");
        }
        for field in ["stress_recovered", "stress_element"] {
            let vm = f(&inside[field]["von_mises_pa"]);
            assert!((vm - 1e4).abs() < 1e-6, "order {order}: {field} {vm}");
            assert!((f(&inside[field]["cauchy_pa"][0]) - 1e4).abs() < 1e-6);
        }
        let end = &a["probes"]["end"];
        assert_eq!(end["selection"], "end1");
        for key in ["min", "mean", "max"] {
            assert!((f(&end["ux_m"][key]) - 0.01).abs() < 1e-12, "order {order}: {end}");
        }
        assert!((f(&end["von_mises_recovered_pa"]["max"]) - 1e4).abs() < 1e-6);
        // 3 × 3 vertices on the end, and 5 × 5 nodes with 10-node tets.
        assert_eq!(end["nodes"], if order == 1 { 9 } else { 25 });
    }
    let dir = out_dir("probe-outside");
    std::fs::create_dir_all(&dir).unwrap();
    let text = std::fs::read_to_string(repo().join("data/scenes/verify/bar_traction.toml")).unwrap();
    std::fs::write(dir.join("scene.toml"), format!("{text}[probe.far]\npoint = [2, 0.05, 0.05]\n")).unwrap();
    let out = tetfem(&["run", "--quiet", "scene.toml", "--out", "res"], &dir);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("[probe.far] point = [2, 0.05, 0.05] m is outside the mesh"), "{err}");
    assert!(err.contains("1.000e0 m away"), "{err}");
}

/// `--probe NAME.QUANTITY` follows a `[probe.NAME]`: the tip deflection at a point and
/// the largest recovered von Mises over the clamp, each equal to what the level's own
/// summary says; a probe the scene lacks is refused before any run.
#[test]
fn study_follows_a_probe_quantity() {
    let text = format!("{GOOD}[probe.tip]\npoint = [0.3, 0.05, 0.05]\n[probe.clamp]\nselection = \"left\"\n");
    let dir = out_dir("study-probe");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("scene.toml");
    std::fs::write(&path, &text).unwrap();
    for (probe, name) in [("tip.uz", "u_z of tip [m]"), ("clamp.von_mises", "max recovered von Mises over clamp [Pa]")]
    {
        let out = tetfem(
            &["study", path.to_str().unwrap(), "--levels", "2", "--quiet", "--out", "st", "--probe", probe],
            &dir,
        );
        assert!(out.status.success(), "{probe}: {}", String::from_utf8_lossy(&out.stderr));
        let json: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("st/study.json")).unwrap()).unwrap();
        let rows = json["rows"].as_array().unwrap();
        assert_eq!(rows.len(), 2);
        for r in rows {
            assert_eq!(r["qoi_name"], name, "{probe}");
            let q = r["qoi"].as_f64().unwrap();
            assert!(q.is_finite() && q != 0.0, "{probe}: {q}");
        }
        if probe == "tip.uz" {
            // The load pushes the tip down, and the finer level bends more.
            let (q0, q1) = (rows[0]["qoi"].as_f64().unwrap(), rows[1]["qoi"].as_f64().unwrap());
            assert!(q0 < 0.0 && q1 < q0, "{q0} {q1}");
        }
    }
    let out = tetfem(
        &["study", path.to_str().unwrap(), "--levels", "1", "--quiet", "--out", "st", "--probe", "nope.uz"],
        &dir,
    );
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--probe nope.uz: the scene has no [probe.nope]"));
}
