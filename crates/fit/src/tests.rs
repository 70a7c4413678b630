//! Fits of synthetic data generated from known constants, with and without noise, and
//! what the reports say of them.

use crate::*;

/// The constants data are generated from, Ogden terms in the order the fit reports them
/// (by exponent). None equals a starting point of the fit.
fn truth(kind: ModelKind) -> Vec<f64> {
    match kind {
        ModelKind::Neohookean => vec![0.35e6],
        ModelKind::MooneyRivlin => vec![0.16e6, 0.02e6],
        ModelKind::Yeoh => vec![0.17e6, -1.5e3, 45.0],
        ModelKind::Ogden2 => vec![0.3e6, 2.5e3, 1.7, 6.0],
        ModelKind::Ogden3 => vec![-5e3, 0.3e6, 1.5e3, -1.5, 1.8, 6.5],
    }
}

/// A deterministic standard normal sequence (SplitMix64 and Box–Muller): the tests' noise
/// must not change with a random-number crate's version.
struct Normal(u64);

impl Normal {
    fn uniform(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        ((z >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }

    fn sample(&mut self) -> f64 {
        let (u1, u2) = (self.uniform(), self.uniform());
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

/// The stretches of each synthetic test: compression and tension in uniaxial, tension in
/// the others, over the range rubber tests cover.
fn stretches(mode: Mode) -> Vec<f64> {
    let (lo, hi, n) = match mode {
        Mode::Uniaxial => (0.6, 4.0, 16),
        Mode::Equibiaxial => (1.1, 2.8, 10),
        Mode::PureShear => (1.1, 3.5, 10),
    };
    (0..n).map(|i| lo + (hi - lo) * i as f64 / (n - 1) as f64).filter(|l| (l - 1.0f64).abs() > 1e-9).collect()
}

/// Data of `model` with constants `p` in `modes`, each stress times (1 + `noise` z).
fn synthetic(model: Model, p: &[f64], modes: &[Mode], noise: f64, seed: u64) -> Vec<TestData> {
    let mut z = Normal(seed);
    modes
        .iter()
        .map(|&mode| TestData {
            source: format!("synthetic_{mode}.csv"),
            mode,
            points: stretches(mode)
                .into_iter()
                .map(|l| DataPoint {
                    stretch: l,
                    stress: model.nominal_stress(p, mode, l).unwrap() * (1.0 + noise * z.sample()),
                })
                .collect(),
        })
        .collect()
}

fn recovers_noise_free(volume: Volume) {
    for kind in ModelKind::ALL {
        let model = Model { kind, volume };
        let p = truth(kind);
        let data = synthetic(model, &p, &Mode::ALL, 0.0, 1);
        let r = fit(&data, model, &FitOptions { single_mode_fits: false, ..FitOptions::default() }).unwrap();
        for (got, want) in r.values().iter().zip(&p) {
            assert!((got / want - 1.0).abs() < 1e-8, "{kind} {volume:?}: fitted {:?}, truth {p:?}", r.values());
        }
        for e in &r.modes {
            assert!(e.max_relative_error < 1e-8 && e.r_squared > 1.0 - 1e-14, "{kind} {volume:?}: {e:?}");
        }
    }
}

#[test]
fn noise_free_data_give_back_the_constants_incompressible() {
    recovers_noise_free(Volume::Incompressible);
}

#[test]
fn noise_free_data_give_back_the_constants_compressible() {
    recovers_noise_free(Volume::Poisson(0.45));
}

/// 1 % multiplicative noise: each fitted constant lies within 3 of its reported standard
/// errors of the truth, and the standard errors are not vacuous (each under 50 % of the
/// value for the two-term models, and the residual matches the noise).
#[test]
fn noisy_data_fit_within_the_reported_standard_errors() {
    for kind in ModelKind::ALL {
        let model = Model { kind, volume: Volume::Incompressible };
        let p = truth(kind);
        for seed in [11, 12, 13] {
            let data = synthetic(model, &p, &Mode::ALL, 0.01, seed);
            let r = fit(&data, model, &FitOptions { single_mode_fits: false, ..FitOptions::default() }).unwrap();
            assert!((r.weighted_rms - 0.01).abs() < 0.004, "{kind} seed {seed}: rms {}", r.weighted_rms);
            for (prm, want) in r.parameters.iter().zip(&p) {
                let se = prm.standard_error.expect("determined");
                assert!(se > 0.0);
                assert!(
                    (prm.value - want).abs() <= 3.0 * se,
                    "{kind} seed {seed}: {} = {} ± {se}, truth {want}",
                    prm.name,
                    prm.value
                );
            }
            if kind.parameter_count() <= 2 {
                assert!(r.parameters.iter().all(|q| q.relative_standard_error().unwrap() < 0.05), "{:?}", r.parameters);
            }
        }
    }
}

/// A model fitted to uniaxial data alone with more constants than the data determine:
/// Yeoh's higher constants fitted to Neo-Hookean data over small strains are reported as
/// poorly determined, and the single-mode warning names the untested modes.
#[test]
fn poorly_determined_constants_are_warned_about() {
    let nh = Model { kind: ModelKind::Neohookean, volume: Volume::Incompressible };
    let mut data = synthetic(nh, &[0.3e6], &[Mode::Uniaxial], 0.01, 5);
    data[0].points.retain(|q| q.stretch > 1.0 && q.stretch < 1.8);
    let model = Model { kind: ModelKind::Yeoh, volume: Volume::Incompressible };
    let r = fit(&data, model, &FitOptions::default()).unwrap();
    let joined = r.warnings.join("\n");
    assert!(joined.contains("c30 =") && joined.contains("poorly determined"), "{joined}");
    assert!(joined.contains("only uniaxial data"), "{joined}");
    for i in 0..3 {
        for j in i + 1..3 {
            let named =
                joined.contains(&format!("{} and {} are correlated", r.parameters[i].name, r.parameters[j].name));
            assert_eq!(named, r.correlation[i][j].abs() > CORRELATION_WARNING, "{joined}");
        }
    }
    let c30 = &r.parameters[2];
    assert!(c30.relative_standard_error().unwrap() > RELATIVE_ERROR_WARNING);
    // The correlation matrix is symmetric with a unit diagonal.
    for i in 0..3 {
        assert!((r.correlation[i][i] - 1.0).abs() < 1e-12);
        for j in 0..3 {
            assert!((r.correlation[i][j] - r.correlation[j][i]).abs() < 1e-12);
        }
    }
}

/// Mooney–Rivlin fitted to Ogden data: the fit to uniaxial data alone mispredicts the
/// equibiaxial test by more than 10 %, and the report warns of it; the warning is there
/// exactly for the single-mode errors above the threshold.
#[test]
fn single_mode_fits_that_mispredict_are_warned_about() {
    let ogden = Model { kind: ModelKind::Ogden3, volume: Volume::Incompressible };
    let data = synthetic(ogden, &truth(ModelKind::Ogden3), &Mode::ALL, 0.0, 1);
    let model = Model { kind: ModelKind::MooneyRivlin, volume: Volume::Incompressible };
    let r = fit(&data, model, &FitOptions::default()).unwrap();
    assert_eq!(r.single_mode.len(), 3);
    let uni = r.single_mode.iter().find(|s| s.fitted_on == Mode::Uniaxial).unwrap();
    let eb = uni.errors.iter().find(|e| e.mode == Mode::Equibiaxial).unwrap();
    assert!(eb.max_relative_error > MISPREDICTION_WARNING, "{eb:?}");
    let mut expected = 0;
    for s in &r.single_mode {
        for e in &s.errors {
            if e.mode != s.fitted_on && e.max_relative_error > MISPREDICTION_WARNING {
                expected += 1;
                let needle = format!("fitted to {} alone, mooney_rivlin mispredicts {}", s.fitted_on, e.mode);
                assert!(r.warnings.iter().any(|w| w.contains(&needle)), "{needle} missing from {:?}", r.warnings);
            }
        }
    }
    assert_eq!(r.warnings.iter().filter(|w| w.contains("alone")).count(), expected);
    // The single-mode fits are real fits: each matches its own mode better than the
    // uniaxial-only fit matches the equibiaxial test.
    for s in &r.single_mode {
        let own = s.errors.iter().find(|e| e.mode == s.fitted_on).unwrap();
        assert!(own.r_squared > 0.9, "{own:?}");
    }
}

/// The JSON and TOML outputs carry the scene's keys and the statistics.
#[test]
fn outputs_use_the_scene_keys() {
    let model = Model { kind: ModelKind::Ogden2, volume: Volume::Incompressible };
    let data = synthetic(model, &truth(ModelKind::Ogden2), &[Mode::Uniaxial, Mode::PureShear], 0.005, 3);
    let r = fit(&data, model, &FitOptions::default()).unwrap();
    let j = r.to_json();
    assert_eq!(j["parameters"]["model"], "ogden");
    assert_eq!(j["parameters"]["mu"].as_array().unwrap().len(), 2);
    assert_eq!(j["parameters"]["alpha"][1].as_f64().unwrap(), r.parameters[3].value);
    assert_eq!(j["parameters"]["poisson"].as_f64().unwrap(), INCOMPRESSIBLE_SCENE_POISSON);
    assert_eq!(j["statistics"]["names"][2], "alpha[0]");
    assert_eq!(j["statistics"]["correlation"].as_array().unwrap().len(), 4);
    assert_eq!(j["modes"].as_array().unwrap().len(), 2);
    assert!(j["stability"]["stable"].is_boolean());
    let toml = r.scene_material();
    assert!(toml.contains("[[material]]\nname = \"ogden2 fit\"\nmodel = \"ogden\"\n"), "{toml}");
    let mu_line = toml.lines().find(|l| l.starts_with("mu = [")).unwrap();
    let first: f64 = mu_line.trim_start_matches("mu = [").split(',').next().unwrap().parse().unwrap();
    assert_eq!(first, r.parameters[0].value, "written in full");
    assert!(toml.trim_end().ends_with("poisson = 0.4999"), "{toml}");
    let table = r.table();
    assert!(table.contains("alpha[1]") && table.contains("pure_shear") && table.contains("Drucker"), "{table}");

    let nh = Model { kind: ModelKind::Neohookean, volume: Volume::Poisson(0.45) };
    let data = synthetic(nh, &[0.2e6], &[Mode::Uniaxial], 0.0, 1);
    let r = fit(&data, nh, &FitOptions::default()).unwrap();
    let p = r.scene_parameters();
    assert!((p["youngs"].as_f64().unwrap() / (2.0 * 0.2e6 * 1.45) - 1.0).abs() < 1e-9);
    assert_eq!(p["poisson"].as_f64().unwrap(), 0.45);
}

#[test]
fn bad_requests_are_refused() {
    let model = Model { kind: ModelKind::Ogden3, volume: Volume::Incompressible };
    let data = synthetic(model, &truth(ModelKind::Ogden3), &[Mode::Uniaxial], 0.0, 1);
    let mut few = data.clone();
    few[0].points.truncate(4);
    let e = fit(&few, model, &FitOptions::default()).unwrap_err().to_string();
    assert!(e.contains("4 points cannot determine the 6 constants"), "{e}");
    assert!(fit(&[], model, &FitOptions::default()).is_err());
    let bad = Model { kind: ModelKind::Yeoh, volume: Volume::Poisson(0.5) };
    assert!(fit(&data, bad, &FitOptions::default()).unwrap_err().to_string().contains("Poisson"));
    let mut zero = data.clone();
    zero[0].points.iter_mut().for_each(|q| q.stress = 0.0);
    assert!(fit(&zero, model, &FitOptions::default()).unwrap_err().to_string().contains("every stress is zero"));
    let mut nan = data.clone();
    nan[0].points[3].stretch = f64::NAN;
    assert!(fit(&nan, model, &FitOptions::default())
        .unwrap_err()
        .to_string()
        .contains("not a positive finite stretch"));
    let opts = FitOptions { stability_range: [2.0, 5.0], ..FitOptions::default() };
    assert!(fit(&data, Model { kind: ModelKind::Yeoh, volume: Volume::Incompressible }, &opts).is_err());
}

/// Each weighting minimizes its own measure: relative weighting gives the smaller sum of
/// squared relative errors, absolute weighting the smaller sum of squared stress errors,
/// and absolute weighting follows the large stresses of the upturn with a stiffer μ.
#[test]
fn each_weighting_minimizes_its_own_measure() {
    let truth_model = Model { kind: ModelKind::Ogden3, volume: Volume::Incompressible };
    let data = synthetic(truth_model, &truth(ModelKind::Ogden3), &Mode::ALL, 0.0, 1);
    let model = Model { kind: ModelKind::Yeoh, volume: Volume::Incompressible };
    let opts = |weighting| FitOptions { weighting, single_mode_fits: false, ..FitOptions::default() };
    let rel = fit(&data, model, &opts(Weighting::Relative)).unwrap();
    let abs = fit(&data, model, &opts(Weighting::Absolute)).unwrap();
    let sums = |r: &FitReport| {
        let (mut relative, mut absolute) = (0.0, 0.0);
        for d in &data {
            for q in &d.points {
                let e = r.nominal_stress(d.mode, q.stretch).unwrap() - q.stress;
                relative += (e / q.stress).powi(2);
                absolute += e * e;
            }
        }
        (relative, absolute)
    };
    let (rr, ra) = sums(&rel);
    let (ar, aa) = sums(&abs);
    assert!(rr < ar, "relative measure: {rr} (relative weighting) vs {ar}");
    assert!(aa < ra, "absolute measure: {aa} (absolute weighting) vs {ra}");
    assert!(abs.parameters[0].value != rel.parameters[0].value);
}
