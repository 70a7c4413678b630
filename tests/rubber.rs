//! The shipped rubber scenes end to end: the silicone finger (Yeoh), the Ogden strip and
//! the bonded Mooney–Rivlin pad, each run with the mixed formulation and checked against
//! its model's closed form or the figures of docs/scenes.md, and against the locked
//! displacement formulation.

use crate::scenes::{analysis, cell_array, f, run_edited, run_scene, vtu};

/// The shipped silicone finger (Yeoh, κ/μ₀ = 1000) runs mixed and converges; its tip
/// droops 5.479 mm, against 4.439 mm with the displacement formulation, whose 4-node tets
/// lock (10-node tets, closer to converged: 6.05 mm displacement, 6.25 mm mixed; the
/// figures of docs/scenes.md). Its pressure is finite and bounded by the weight's stresses.
#[test]
fn silicone_finger_runs_mixed_and_droops_further_than_locked_displacement() {
    let (dir, mixed) = run_edited("silicone_finger.toml", "mixed", |t| t);
    let (_, plain) = run_edited("silicone_finger.toml", "displacement", |t| {
        t.replace("formulation = \"mixed\"", "formulation = \"displacement\"")
    });
    let (a, b) = (analysis(&mixed, "nonlinear"), analysis(&plain, "nonlinear"));
    assert_eq!((&a["formulation"], &b["formulation"]), (&"mixed".into(), &"displacement".into()));
    for x in [a, b] {
        assert_eq!(x["status"]["status"], "converged", "{}", x["formulation"]);
    }
    let (tip_mixed, tip_plain) = (f(&a["probe"]["magnitude_m"]), f(&b["probe"]["magnitude_m"]));
    assert!((tip_mixed - 5.4789e-3).abs() < 1e-3 * 5.4789e-3, "mixed tip {tip_mixed:e} m");
    assert!((tip_plain - 4.4386e-3).abs() < 1e-3 * 4.4386e-3, "displacement tip {tip_plain:e} m");
    let result = vtu(&dir);
    let pressure = cell_array(&result, "pressure");
    assert_eq!(pressure.len(), 16 * 6 * 6 * 5);
    // ρ g L²/(2 · 1.5 cm) ≈ 6 kPa of bending stress at the base; the pressures stay of that order.
    assert!(pressure.iter().all(|p| p.is_finite() && p.abs() < 3e4), "{:?}", &a["pressure_range_pa"]);
    assert!(pressure.iter().any(|&p| p > 1e3) && pressure.iter().any(|&p| p < -1e3));
}

/// The shipped Ogden strip (Treloar's three-term fit, κ/μ₀ = 1000) stretched uniformly to
/// λ = 2.5: the pulled end's reaction over the section is the nominal stress of uniaxial
/// tension, computed here independently from the energy by finding the traction-free
/// lateral stretch (bisection on ∂W/∂t, central differences), and within 0.1 % of the
/// incompressible closed form Σ (2μₚ/αₚ)(λ^(αₚ−1) − λ^(−αₚ/2−1)).
#[test]
fn ogden_strip_pulls_with_the_uniaxial_stress_of_its_model() {
    let (_, summary) = run_scene("ogden_strip.toml");
    let a = analysis(&summary, "nonlinear");
    assert_eq!(a["status"]["status"], "converged");
    let pulled = a["reactions"].as_array().unwrap().iter().find(|r| r["fix"] == "pulled_end").unwrap();
    let nominal = f(&pulled["force_n"][0]) / (0.01 * 0.01);
    let (mu, alpha, kappa, stretch) = ([4.095e5, 3.0e3, 1.0e4], [1.3, 5.0, -2.0], 4.225e8, 2.5);
    // W(λ, t) of the isochoric/volumetric split at principal stretches (λ, t, t).
    let energy = |l: f64, t: f64| {
        let j: f64 = l * t * t;
        let bar = |s: f64| s * j.powf(-1.0 / 3.0);
        let shear: f64 = mu
            .iter()
            .zip(&alpha)
            .map(|(m, a)| 2.0 * m / (a * a) * (bar(l).powf(*a) + 2.0 * bar(t).powf(*a) - 3.0))
            .sum();
        shear + 0.5 * kappa * (0.5 * (j * j - 1.0) - j.ln())
    };
    let d = |g: &dyn Fn(f64) -> f64, x: f64| {
        let h = 1e-6 * x;
        (g(x + h) - g(x - h)) / (2.0 * h)
    };
    let lateral_force = |t: f64| d(&|s| energy(stretch, s), t);
    let (mut lo, mut hi) = (0.5 / stretch.sqrt(), 2.0 / stretch.sqrt());
    assert!(lateral_force(lo) < 0.0 && lateral_force(hi) > 0.0);
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if lateral_force(mid) < 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let t = 0.5 * (lo + hi);
    let expected = d(&|l| energy(l, t), stretch);
    let incompressible: f64 =
        mu.iter().zip(&alpha).map(|(m, a)| 2.0 * m / a * (stretch.powf(a - 1.0) - stretch.powf(-a / 2.0 - 1.0))).sum();
    eprintln!("Ogden strip at λ = {stretch}: {nominal:.6e} Pa, model {expected:.6e} Pa, incompressible {incompressible:.6e} Pa");
    assert!((nominal / expected - 1.0).abs() < 1e-6, "strip {nominal} Pa, model {expected} Pa");
    assert!((nominal / incompressible - 1.0).abs() < 1e-3, "strip {nominal} Pa, incompressible {incompressible} Pa");
}

/// The shipped rubber pad (Mooney–Rivlin, bonded, pressed 10 %) runs mixed and converges
/// with the force of docs and scene (1.242 kN); the displacement formulation's locked
/// 4-node tets push more than four times as hard (measured 6.38 kN).
#[test]
fn rubber_pad_runs_mixed_and_locks_without_it() {
    let force = |summary: &serde_json::Value| {
        let a = analysis(summary, "nonlinear");
        assert_eq!(a["status"]["status"], "converged", "{}", a["formulation"]);
        let top = a["reactions"].as_array().unwrap().iter().find(|r| r["fix"] == "top").unwrap();
        -f(&top["force_n"][2])
    };
    let (_, mixed) = run_scene("rubber_pad.toml");
    let (_, plain) = run_edited("rubber_pad.toml", "displacement", |t| {
        t.replace("formulation = \"mixed\"", "formulation = \"displacement\"")
    });
    let (f_mixed, f_plain) = (force(&mixed), force(&plain));
    assert!((f_mixed - 1242.24).abs() < 1e-3 * 1242.24, "mixed {f_mixed} N");
    assert!(f_plain > 4.0 * f_mixed, "displacement {f_plain} N against mixed {f_mixed} N");
}
