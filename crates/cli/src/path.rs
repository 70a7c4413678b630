//! The load path of a nonlinear run: a row per converged state (the rest state, then each
//! arc-length point or load step), written as `path.csv` with its plot.

use crate::run::{Outcome, PathRow};
use anyhow::Result;
use nalgebra::Vector3;
use std::path::Path;
use tetfem_solve::PathPoint;

/// The path row of a converged point at positions `x`.
pub fn row(point: &PathPoint, x: &[f64], rest: &[f64], probe: Option<&[usize]>) -> PathRow {
    let u =
        |v: usize| Vector3::new(x[3 * v] - rest[3 * v], x[3 * v + 1] - rest[3 * v + 1], x[3 * v + 2] - rest[3 * v + 2]);
    let max_displacement_m = (0..x.len() / 3).map(|v| u(v).norm()).fold(0.0, f64::max);
    let probe_displacement_m = probe.filter(|nodes| !nodes.is_empty()).map(|nodes| {
        let mean = nodes.iter().map(|&v| u(v)).sum::<Vector3<f64>>() / nodes.len() as f64;
        [mean.x, mean.y, mean.z]
    });
    PathRow {
        step: point.step,
        load_factor: point.load_factor,
        probe_displacement_m,
        max_displacement_m,
        negative_eigenvalues: point.negative_eigenvalues,
    }
}

/// Writes a load path (an arc-length path, or the load steps under `control = "load"`) as
/// `path.csv` and its curve as `path.svg` and `path.png` (named as `outcome` says);
/// returns the file names.
pub fn write(
    dir: &Path,
    source: &str,
    path: &[PathRow],
    probe: Option<&str>,
    outcome: Outcome,
    control: crate::scene::ControlKind,
) -> Result<Vec<String>> {
    let csv = outcome.file_name("path", "csv");
    tetfem_io::write_atomic(dir.join(&csv), |w| {
        writeln!(w, "step,load_factor,probe_ux_m,probe_uy_m,probe_uz_m,max_displacement_m,negative_eigenvalues")?;
        for r in path {
            let [ux, uy, uz] = r
                .probe_displacement_m
                .map_or([String::new(), String::new(), String::new()], |p| p.map(|v| format!("{v:e}")));
            let neg = r.negative_eigenvalues.map_or(String::new(), |n| n.to_string());
            writeln!(w, "{},{:e},{ux},{uy},{uz},{:e},{neg}", r.step, r.load_factor, r.max_displacement_m)?;
        }
        Ok(())
    })?;
    // The probe's component that moves most, signed (a snap-through shows as a fold of
    // the curve); without a probe, the largest displacement anywhere.
    let last = path.last().and_then(|r| r.probe_displacement_m);
    let (label, xs): (String, Vec<f64>) = match (probe, last) {
        (Some(name), Some(end)) => {
            let c = (0..3).max_by(|&a, &b| end[a].abs().total_cmp(&end[b].abs())).unwrap_or(2);
            let axis = ["x", "y", "z"][c];
            // Drawn so that the path runs left to right: a crown pushed down is plotted
            // as −u_z.
            let (sign, minus) = if end[c] < 0.0 { (-1.0, "−") } else { (1.0, "") };
            (
                format!("mean displacement {minus}u_{axis} of probe \"{name}\" [m]"),
                path.iter().map(|r| r.probe_displacement_m.map_or(f64::NAN, |p| sign * p[c])).collect(),
            )
        }
        _ => ("largest displacement |u| [m]".into(), path.iter().map(|r| r.max_displacement_m).collect()),
    };
    let samples: Vec<crate::plot::PathSample> =
        path.iter().zip(&xs).map(|(r, &x)| (x, r.load_factor, r.negative_eigenvalues.is_some_and(|n| n > 0))).collect();
    let (svg, png) = (outcome.file_name("path", "svg"), outcome.file_name("path", "png"));
    let how = match control {
        crate::scene::ControlKind::ArcLength => "arc-length",
        crate::scene::ControlKind::Load => "load steps",
    };
    let title =
        format!("{source}: load path, {how}{}", outcome.title_suffix(path.last().map_or(0.0, |r| r.load_factor)));
    crate::plot::load_path(&dir.join(&svg), &dir.join(&png), &title, &label, &samples)?;
    Ok(vec![csv, svg, png])
}
