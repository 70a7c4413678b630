//! The synthetic recovery table of docs/fitting.md: data generated from known constants
//! in all three modes, fitted back without noise (worst relative error of a constant) and
//! with 1 % multiplicative noise (worst |fitted − truth| in reported standard errors, over
//! ten seeds), for every model, incompressible and compressible (ν = 0.45).
//!
//! `cargo run --release -p tetfem-fit --example recovery`

use std::time::Instant;
use tetfem_fit::{fit, DataPoint, FitOptions, Mode, Model, ModelKind, TestData, Volume};

fn truth(kind: ModelKind) -> Vec<f64> {
    match kind {
        ModelKind::Neohookean => vec![0.35e6],
        ModelKind::MooneyRivlin => vec![0.16e6, 0.02e6],
        ModelKind::Yeoh => vec![0.17e6, -1.5e3, 45.0],
        ModelKind::Ogden2 => vec![0.3e6, 2.5e3, 1.7, 6.0],
        ModelKind::Ogden3 => vec![-5e3, 0.3e6, 1.5e3, -1.5, 1.8, 6.5],
    }
}

/// SplitMix64 and Box–Muller, as in the crate's tests.
fn normal(state: &mut u64) -> f64 {
    let mut uniform = || {
        *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = *state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        ((z >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    };
    let (u1, u2) = (uniform(), uniform());
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

fn data(model: Model, p: &[f64], noise: f64, seed: u64) -> Vec<TestData> {
    let mut state = seed;
    Mode::ALL
        .iter()
        .map(|&mode| {
            let (lo, hi, n) = match mode {
                Mode::Uniaxial => (0.6, 4.0, 16),
                Mode::Equibiaxial => (1.1, 2.8, 10),
                Mode::PureShear => (1.1, 3.5, 10),
            };
            let points = (0..n)
                .map(|i| lo + (hi - lo) * i as f64 / (n - 1) as f64)
                .filter(|l: &f64| (l - 1.0).abs() > 1e-9)
                .map(|l| DataPoint {
                    stretch: l,
                    stress: model.nominal_stress(p, mode, l).unwrap() * (1.0 + noise * normal(&mut state)),
                })
                .collect();
            TestData { source: format!("{mode}"), mode, points }
        })
        .collect()
}

fn main() {
    let opts = FitOptions { single_mode_fits: false, ..FitOptions::default() };
    println!(
        "| model | volume | noise-free: worst rel. error | 1 % noise: worst |error|/SE (10 seeds) | time per fit |"
    );
    println!("|---|---|---|---|---|");
    for volume in [Volume::Incompressible, Volume::Poisson(0.45)] {
        for kind in ModelKind::ALL {
            let model = Model { kind, volume };
            let p = truth(kind);
            let start = Instant::now();
            let exact = fit(&data(model, &p, 0.0, 1), model, &opts).unwrap();
            let worst_exact = exact.values().iter().zip(&p).map(|(a, b)| (a / b - 1.0).abs()).fold(0.0, f64::max);
            let mut worst_se = 0.0f64;
            for seed in 100..110 {
                let r = fit(&data(model, &p, 0.01, seed), model, &opts).unwrap();
                for (prm, t) in r.parameters.iter().zip(&p) {
                    worst_se = worst_se.max((prm.value - t).abs() / prm.standard_error.unwrap_or(f64::NAN));
                }
            }
            let per_fit = start.elapsed().as_secs_f64() / 11.0;
            let v = match volume {
                Volume::Incompressible => "incompressible".to_string(),
                Volume::Poisson(nu) => format!("ν = {nu}"),
            };
            println!("| {kind} | {v} | {worst_exact:.1e} | {worst_se:.2} | {:.1} ms |", 1e3 * per_fit);
        }
    }
}
