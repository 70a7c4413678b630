//! A fit's report as text: the scene's `[[material]]` table, JSON, and the terminal table.

use crate::{FitError, FitReport, Mode, ModeError, ModelKind, Volume, INCOMPRESSIBLE_SCENE_POISSON};
use serde_json::{json, Map, Value};
use std::fmt::Write;

impl FitReport {
    /// The Poisson ratio the scene is given: the fit's, or
    /// [`INCOMPRESSIBLE_SCENE_POISSON`] for an incompressible fit.
    fn scene_poisson(&self) -> f64 {
        match self.model.volume {
            Volume::Incompressible => INCOMPRESSIBLE_SCENE_POISSON,
            Volume::Poisson(nu) => nu,
        }
    }

    /// The fitted constants under the keys a scene's `[[material]]` table takes (its
    /// `model`, `c10` …, `mu` and `alpha` arrays for Ogden, `youngs` for Neo-Hookean, and
    /// `poisson`), as a JSON object.
    pub fn scene_parameters(&self) -> Map<String, Value> {
        self.scene_entries().into_iter().map(|(k, v)| (k.to_string(), v)).collect()
    }

    /// The scene keys in the order the scene docs list them.
    fn scene_entries(&self) -> Vec<(&'static str, Value)> {
        let p = self.values();
        let nu = self.scene_poisson();
        let kind = self.model.kind;
        let mut m = Vec::new();
        match kind {
            // The scene's Neo-Hookean takes E and ν; E = 2μ(1 + ν) keeps the fitted μ.
            ModelKind::Neohookean => {
                m.push(("model", json!("neohookean")));
                m.push(("youngs", json!(2.0 * p[0] * (1.0 + nu))));
            }
            ModelKind::MooneyRivlin => {
                m.push(("model", json!("mooney_rivlin")));
                m.push(("c10", json!(p[0])));
                m.push(("c01", json!(p[1])));
            }
            ModelKind::Yeoh => {
                m.push(("model", json!("yeoh")));
                m.push(("c10", json!(p[0])));
                m.push(("c20", json!(p[1])));
                m.push(("c30", json!(p[2])));
            }
            ModelKind::Ogden2 | ModelKind::Ogden3 => {
                let n = kind.ogden_terms();
                m.push(("model", json!("ogden")));
                m.push(("mu", json!(p[..n])));
                m.push(("alpha", json!(p[n..])));
            }
        }
        m.push(("poisson", json!(nu)));
        m
    }

    /// A `[[material]]` table to paste into a scene, with a comment saying what it was
    /// fitted to. Numbers are written in full (shortest round-trip form).
    pub fn scene_material(&self) -> String {
        let mut s = String::new();
        let files: Vec<&str> = self.data.iter().map(|d| d.source.as_str()).collect();
        let _ = writeln!(s, "# tetfem fit: {} ({}) to {}", self.model.kind, self.volume_words(), files.join(", "));
        if self.model.volume == Volume::Incompressible {
            let _ = writeln!(
                s,
                "# fitted incompressible; poisson = {INCOMPRESSIBLE_SCENE_POISSON} gives the solver kappa = 5000 mu0 \
                 (use a mixed formulation)"
            );
        }
        if !self.stability.stable {
            let _ = writeln!(
                s,
                "# WARNING: Drucker unstable within stretch {}..{}",
                self.stability.range[0], self.stability.range[1]
            );
        }
        let _ = writeln!(s, "[[material]]");
        let _ = writeln!(s, "name = \"{} fit\"", self.model.kind);
        for (key, v) in self.scene_entries() {
            let text = match &v {
                Value::String(t) => format!("\"{t}\""),
                Value::Array(a) => {
                    let items: Vec<String> = a.iter().map(|x| toml_float(x.as_f64().unwrap_or(f64::NAN))).collect();
                    format!("[{}]", items.join(", "))
                }
                other => toml_float(other.as_f64().unwrap_or(f64::NAN)),
            };
            let _ = writeln!(s, "{key} = {text}");
        }
        s
    }

    fn volume_words(&self) -> String {
        match self.model.volume {
            Volume::Incompressible => "incompressible".into(),
            Volume::Poisson(nu) => format!("compressible, poisson {nu}"),
        }
    }

    /// The report as JSON: `parameters` under the scene's keys, then `statistics` (the
    /// fitted constants by name with their standard errors, the correlation matrix and
    /// condition number), `modes`, `single_mode_fits`, `stability`, `warnings`, `data`,
    /// and the `[[material]]` snippet.
    pub fn to_json(&self) -> Value {
        let stats = json!({
            "names": self.parameters.iter().map(|p| p.name.clone()).collect::<Vec<_>>(),
            "values": self.values(),
            "standard_errors": self.parameters.iter().map(|p| p.standard_error).collect::<Vec<_>>(),
            "relative_standard_errors": self.parameters.iter().map(|p| p.relative_standard_error()).collect::<Vec<_>>(),
            "correlation": self.correlation,
            "condition_number": finite_or_null(self.condition_number),
            "weighted_rms": self.weighted_rms,
            "points": self.data.iter().map(|d| d.points).sum::<usize>(),
            "iterations": self.iterations,
            "starts": self.starts,
            "converged": self.converged,
        });
        json!({
            "model": self.model.kind,
            "volume": self.model.volume,
            "weighting": self.weighting,
            "parameters": self.scene_parameters(),
            "statistics": stats,
            "modes": self.modes,
            "single_mode_fits": self.single_mode,
            "stability": self.stability,
            "warnings": self.warnings,
            "data": self.data,
            "material_toml": self.scene_material(),
        })
    }

    /// The report as a table for the terminal.
    pub fn table(&self) -> String {
        let mut s = String::new();
        let points: usize = self.data.iter().map(|d| d.points).sum();
        let _ = writeln!(
            s,
            "tetfem fit: {} ({}, {} weighting), {points} points in {} file(s), best of {} starts, {} iterations",
            self.model.kind,
            self.volume_words(),
            match self.weighting {
                crate::Weighting::Relative => "relative",
                crate::Weighting::Absolute => "absolute",
            },
            self.data.len(),
            self.starts,
            self.iterations
        );
        let _ = writeln!(s, "\n  {:<10} {:>14} {:>12} {:>9}", "constant", "value", "std. error", "rel. SE");
        for p in &self.parameters {
            let unit = if p.name.starts_with("alpha") { "" } else { " Pa" };
            let (se, rse) = match (p.standard_error, p.relative_standard_error()) {
                (Some(e), Some(r)) => (format!("{e:.3e}"), format!("{:.2} %", 100.0 * r)),
                _ => ("-".into(), "-".into()),
            };
            let _ = writeln!(s, "  {:<10} {:>14} {:>12} {:>9}", p.name, format!("{:.6e}{unit}", p.value), se, rse);
        }
        let _ = writeln!(s, "\n  condition number (unit-norm Jacobian columns): {:.3e}", self.condition_number);
        if self.parameters.len() > 1 {
            let _ = write!(s, "  correlation:\n  {:<10}", "");
            for p in &self.parameters {
                let _ = write!(s, " {:>9}", p.name);
            }
            let _ = writeln!(s);
            for (i, p) in self.parameters.iter().enumerate() {
                let _ = write!(s, "  {:<10}", p.name);
                for r in &self.correlation[i] {
                    let _ = write!(s, " {:>9.4}", r);
                }
                let _ = writeln!(s);
            }
        }
        let _ = writeln!(s, "\n  {:<12} {:>6} {:>10} {:>15} {:>8}", "mode", "points", "R²", "max rel. error", "at λ");
        for e in &self.modes {
            let _ = writeln!(
                s,
                "  {:<12} {:>6} {:>10.6} {:>15} {:>8.3}",
                e.mode.key(),
                e.points,
                e.r_squared,
                percent(e.max_relative_error),
                e.worst_stretch
            );
        }
        if !self.single_mode.is_empty() {
            let modes: Vec<Mode> = self.modes.iter().map(|m| m.mode).collect();
            let cell = |e: &ModeError| format!("{:.4} / {}", e.r_squared.max(-9.9999), percent(e.max_relative_error));
            let _ = write!(s, "\n  single-mode fits, R² / max rel. error in each mode:\n  {:<12}", "fitted on");
            for m in &modes {
                let _ = write!(s, " {:>20}", m.key());
            }
            let _ = writeln!(s);
            let _ = write!(s, "  {:<12}", "all modes");
            for e in &self.modes {
                let _ = write!(s, " {:>20}", cell(e));
            }
            let _ = writeln!(s);
            for single in &self.single_mode {
                let _ = write!(s, "  {:<12}", single.fitted_on.key());
                match &single.failure {
                    Some(f) => {
                        let _ = write!(s, " failed: {f}");
                    }
                    None => {
                        for m in &modes {
                            let text = single.errors.iter().find(|e| e.mode == *m).map_or("-".to_string(), cell);
                            let _ = write!(s, " {:>20}", text);
                        }
                    }
                }
                let _ = writeln!(s);
            }
            let _ = writeln!(s, "  (R² below -9.9999 is shown as -9.9999)");
        }
        let st = &self.stability;
        let _ = writeln!(
            s,
            "\n  Drucker stability over stretch {}..{}: {}",
            st.range[0],
            st.range[1],
            if st.stable { "stable in all three modes" } else { "UNSTABLE" }
        );
        for m in &st.modes {
            for (side, at) in [("tension", m.first_unstable_tension), ("compression", m.first_unstable_compression)] {
                if let Some(l) = at {
                    let _ = writeln!(s, "    {} {side}: first unstable at λ = {l:.4}", m.mode);
                }
            }
        }
        if !self.warnings.is_empty() {
            let _ = writeln!(s, "\nwarnings:");
            for w in &self.warnings {
                let _ = writeln!(s, "  - {w}");
            }
        }
        s
    }
}

/// A table of several models fitted to the same data: per mode R² and maximum relative
/// error, the condition number, stability and the number of warnings, so the user can
/// pick; a model whose fit failed shows why.
pub fn comparison_table(fits: &[(ModelKind, Result<FitReport, FitError>)]) -> String {
    let mut s = String::new();
    let mut modes: Vec<Mode> = Vec::new();
    for (_, r) in fits {
        if let Ok(r) = r {
            for e in &r.modes {
                if !modes.contains(&e.mode) {
                    modes.push(e.mode);
                }
            }
        }
    }
    modes.sort();
    let _ = write!(s, "{:<14} {:>9}", "model", "constants");
    for m in &modes {
        let _ = write!(s, " {:>24}", format!("{} R² / max err", m.key()));
    }
    let _ = writeln!(s, " {:>10} {:>9} {:>8}", "cond.", "stable", "warnings");
    for (kind, r) in fits {
        let _ = write!(s, "{:<14} {:>9}", kind.key(), kind.parameter_count());
        match r {
            Err(e) => {
                let _ = writeln!(s, " failed: {e}");
            }
            Ok(r) => {
                for m in &modes {
                    match r.modes.iter().find(|e| e.mode == *m) {
                        Some(ModeError { r_squared, max_relative_error, .. }) => {
                            let _ = write!(s, " {:>24}", format!("{r_squared:.5} / {}", percent(*max_relative_error)));
                        }
                        None => {
                            let _ = write!(s, " {:>24}", "-");
                        }
                    }
                }
                let _ = writeln!(
                    s,
                    " {:>10.2e} {:>9} {:>8}",
                    r.condition_number,
                    if r.stability.stable { "yes" } else { "no" },
                    r.warnings.len()
                );
            }
        }
    }
    s
}

/// `v` as a TOML float: the shortest form that reads back to the same f64 (Rust's `{:?}`
/// always has a `.` or an exponent, which TOML requires of a float).
fn toml_float(v: f64) -> String {
    format!("{v:?}")
}

/// A relative error as a percentage for the tables; beyond 1000 % the digits say nothing.
fn percent(v: f64) -> String {
    if v > 10.0 {
        "> 1000 %".into()
    } else {
        format!("{:.2} %", 100.0 * v)
    }
}

fn finite_or_null(v: f64) -> Value {
    if v.is_finite() {
        json!(v)
    } else {
        Value::Null
    }
}
