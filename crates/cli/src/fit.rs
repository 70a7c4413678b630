//! `tetfem fit`: hyperelastic constants from test data (see docs/fitting.md); the fitting
//! itself lives in tetfem-fit, this reads the files, writes the outputs and prints.

use crate::console::{errln, outln};
use crate::plot::{fit_curves, FitCurve, FitCurveStyle};
use anyhow::{bail, Context, Result};
use clap::{Args, ValueEnum};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use tetfem_fit::{comparison_table, fit, FitOptions, FitReport, Mode, Model, ModelKind, TestData, Volume, Weighting};

/// Arguments of `tetfem fit`.
#[derive(Debug, Args)]
pub struct FitArgs {
    /// Test data files (CSV), one test each: `#` comments, then `mode,uniaxial` (or
    /// equibiaxial, pure_shear), then a header `stretch` or `strain` with
    /// `nominal_stress_pa`, `_kpa` or `_mpa`, then one row per point.
    #[arg(required = true)]
    pub data: Vec<PathBuf>,
    /// The model to fit.
    #[arg(long, value_enum, required_unless_present = "compare")]
    pub model: Option<ModelArg>,
    /// Fit every model to the data and tabulate their errors per mode (compare.json).
    #[arg(long, conflicts_with = "model")]
    pub compare: bool,
    /// Fit as incompressible (the default); the scene snippet then gets poisson = 0.4999.
    #[arg(long, conflicts_with = "poisson")]
    pub incompressible: bool,
    /// Fit as compressible with this small-strain Poisson ratio (the scene's `poisson`).
    #[arg(long)]
    pub poisson: Option<f64>,
    /// How residuals are weighed: relative (each point by its relative error) or
    /// absolute (in pascals, the large stresses dominate).
    #[arg(long, value_enum, default_value = "relative")]
    pub weighting: WeightingArg,
    /// The stretches of the Drucker stability check, `MIN,MAX` (MIN ≤ 1 ≤ MAX).
    #[arg(long, value_delimiter = ',', default_values_t = [0.3, 5.0])]
    pub stability_range: Vec<f64>,
    /// Output folder: fit.json, material.toml, fit.png and fit.svg (compare.json with
    /// `--compare`).
    #[arg(long, default_value = "fit")]
    pub out: PathBuf,
    /// Print only the warnings and where the results went.
    #[arg(long, short)]
    pub quiet: bool,
}

/// The models, as the command line spells them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ModelArg {
    /// Neo-Hookean: μ.
    Neohookean,
    /// Mooney–Rivlin: c10, c01.
    MooneyRivlin,
    /// Yeoh: c10, c20, c30.
    Yeoh,
    /// Ogden, two terms: mu, alpha.
    Ogden2,
    /// Ogden, three terms: mu, alpha.
    Ogden3,
}

impl ModelArg {
    fn kind(self) -> ModelKind {
        match self {
            ModelArg::Neohookean => ModelKind::Neohookean,
            ModelArg::MooneyRivlin => ModelKind::MooneyRivlin,
            ModelArg::Yeoh => ModelKind::Yeoh,
            ModelArg::Ogden2 => ModelKind::Ogden2,
            ModelArg::Ogden3 => ModelKind::Ogden3,
        }
    }
}

/// The residual weightings.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum WeightingArg {
    /// (model − data) / |data|.
    Relative,
    /// (model − data) in pascals.
    Absolute,
}

/// The files `tetfem fit` writes; a new fit replaces the previous one's.
const FIT_FILES: [&str; 5] = ["fit.json", "material.toml", "fit.png", "fit.svg", "compare.json"];

/// Fits, writes the outputs and prints the report.
pub fn fit_command(args: &FitArgs) -> Result<ExitCode> {
    let data: Vec<TestData> = args.data.iter().map(|p| TestData::read(p)).collect::<std::result::Result<_, _>>()?;
    let volume = match args.poisson {
        Some(nu) => Volume::Poisson(nu),
        None => Volume::Incompressible,
    };
    let [lo, hi] = args.stability_range[..] else {
        bail!("--stability-range takes two stretches, MIN,MAX");
    };
    let options = FitOptions {
        weighting: match args.weighting {
            WeightingArg::Relative => Weighting::Relative,
            WeightingArg::Absolute => Weighting::Absolute,
        },
        stability_range: [lo, hi],
        single_mode_fits: true,
    };
    let set = crate::run::begin_outputs(&args.out)?;
    let staging = set.staging().to_path_buf();
    if args.compare {
        let fits: Vec<(ModelKind, _)> =
            ModelKind::ALL.into_iter().map(|kind| (kind, fit(&data, Model { kind, volume }, &options))).collect();
        let json: Vec<serde_json::Value> = fits
            .iter()
            .map(|(kind, r)| match r {
                Ok(r) => r.to_json(),
                Err(e) => serde_json::json!({ "model": kind.key(), "error": e.to_string() }),
            })
            .collect();
        write_json(&staging.join("compare.json"), &serde_json::Value::Array(json))?;
        commit(set, &args.out)?;
        outln!("{}", comparison_table(&fits));
        errln!("results in {}", args.out.join("compare.json").display());
        return Ok(ExitCode::SUCCESS);
    }
    let kind = args.model.context("--model is required without --compare")?.kind();
    let report = fit(&data, Model { kind, volume }, &options)?;
    write_json(&staging.join("fit.json"), &report.to_json())?;
    tetfem_io::write_atomic(staging.join("material.toml"), |w| w.write_all(report.scene_material().as_bytes()))?;
    plot(&report, &data, &staging)?;
    commit(set, &args.out)?;
    if args.quiet {
        for w in &report.warnings {
            errln!("warning: {w}");
        }
    } else {
        outln!("{}", report.table());
        outln!("{}", report.scene_material());
    }
    errln!("results in {}", args.out.display());
    Ok(ExitCode::SUCCESS)
}

fn write_json(path: &Path, value: &serde_json::Value) -> Result<()> {
    let text = serde_json::to_string_pretty(value)?;
    tetfem_io::write_atomic(path, |w| writeln!(w, "{text}"))?;
    Ok(())
}

fn commit(set: tetfem_io::OutputSet, out: &Path) -> Result<()> {
    set.commit(|name| FIT_FILES.contains(&name))
        .with_context(|| format!("putting the results in place in {}", out.display()))
}

/// fit.png and fit.svg: every mode's data as points, the model as a solid line where it
/// was fitted and dashed where the mode had no data.
fn plot(report: &FitReport, data: &[TestData], dir: &Path) -> Result<()> {
    let top = data.iter().flat_map(|d| d.points.iter()).map(|q| q.stress.abs()).fold(0.0, f64::max);
    let (unit, scale) = if top >= 1e6 {
        ("MPa", 1e-6)
    } else if top >= 1e3 {
        ("kPa", 1e-3)
    } else {
        ("Pa", 1.0)
    };
    let largest = data.iter().flat_map(|d| d.points.iter()).map(|q| q.stretch).fold(1.0, f64::max);
    let mut curves = Vec::new();
    for (color, mode) in Mode::ALL.into_iter().enumerate() {
        let pts: Vec<(f64, f64)> = data
            .iter()
            .filter(|d| d.mode == mode)
            .flat_map(|d| d.points.iter())
            .map(|q| (q.stretch, q.stress * scale))
            .collect();
        let (a, b) = if pts.is_empty() {
            (1.0, largest)
        } else {
            pts.iter().fold((1.0f64, 1.0f64), |(a, b), p| (a.min(p.0), b.max(p.0)))
        };
        let model: Vec<(f64, f64)> = (0..=200)
            .map(|i| a + (b - a) * i as f64 / 200.0)
            .filter_map(|l| report.nominal_stress(mode, l).ok().map(|s| (l, s * scale)))
            .collect();
        let fitted = !pts.is_empty();
        if fitted {
            curves.push(FitCurve { label: format!("{mode} data"), points: pts, color, style: FitCurveStyle::Data });
        }
        curves.push(FitCurve {
            label: format!("{mode} {}", if fitted { "fitted" } else { "predicted" }),
            points: model,
            color,
            style: if fitted { FitCurveStyle::Fitted } else { FitCurveStyle::Predicted },
        });
    }
    let title = format!("tetfem fit: {}", report.model.kind);
    fit_curves(&dir.join("fit.svg"), &dir.join("fit.png"), &title, &format!("nominal stress [{unit}]"), &curves)
}

#[cfg(test)]
mod tests {
    use crate::scene::Scene;
    use tetfem_fit::{fit, DataPoint, FitOptions, Mode, Model, ModelKind, TestData, Volume};
    use tetfem_material::Material;

    /// Every model's `[[material]]` snippet, pasted into a scene, parses and builds the
    /// material the fit describes: the same initial shear modulus and the same uniaxial
    /// stress as the fitted model (compressible, ν = 0.45, so both are the solver's own
    /// response).
    #[test]
    fn snippets_parse_as_scene_materials_for_every_model() {
        let truth = Model { kind: ModelKind::Ogden2, volume: Volume::Incompressible };
        let p = [0.3e6, 2e3, 1.6, 5.5];
        let data: Vec<TestData> = [Mode::Uniaxial, Mode::Equibiaxial]
            .into_iter()
            .map(|mode| TestData {
                source: format!("{mode}.csv"),
                mode,
                points: (1..12)
                    .map(|i| 1.0 + 0.25 * i as f64)
                    .map(|l| DataPoint { stretch: l, stress: truth.nominal_stress(&p, mode, l).unwrap() })
                    .collect(),
            })
            .collect();
        for volume in [Volume::Incompressible, Volume::Poisson(0.45)] {
            for kind in ModelKind::ALL {
                let model = Model { kind, volume };
                let r = fit(&data, model, &FitOptions { single_mode_fits: false, ..FitOptions::default() }).unwrap();
                let snippet = r.scene_material();
                let scene = Scene::parse(&format!("{SCENE_HEAD}{snippet}"), "fit snippet")
                    .unwrap_or_else(|e| panic!("{kind}: {e:#}\n{snippet}"));
                assert_eq!(scene.material.len(), 1);
                let built = scene.material[0].build().unwrap_or_else(|e| panic!("{kind}: {e}\n{snippet}"));
                let mu0 = kind.initial_shear_modulus(&r.values());
                assert!((built.lame.mu / mu0 - 1.0).abs() < 1e-12, "{kind}: scene μ {} vs fit μ₀ {mu0}", built.lame.mu);
                let solver =
                    Model { kind, volume: Volume::Poisson(if let Volume::Poisson(nu) = volume { nu } else { 0.4999 }) };
                for l in [0.7, 1.8] {
                    let expected = solver.nominal_stress(&r.values(), Mode::Uniaxial, l).unwrap();
                    let (got, _) =
                        tetfem_fit::compressible_stress(built.material.as_ref() as &dyn Material, Mode::Uniaxial, l)
                            .unwrap();
                    assert!(
                        (got / expected - 1.0).abs() < 1e-12,
                        "{kind} {volume:?} λ={l}: scene {got} vs fit {expected}"
                    );
                }
            }
        }
    }

    const SCENE_HEAD: &str = "[mesh]\nbox = { vertices = [2, 2, 2], spacing = 0.1 }\n";
}
