//! A uniaxial tension and compression test of both models, done on a single material point:
//! for each axial stretch the lateral stretch is found by Newton on the lateral stress (with
//! the model's own ∂P/∂F), and the nominal axial stress is tabulated. At small strain both
//! models agree with Young's modulus; at large strain the Neo-Hookean one stiffens in
//! compression and softens in tension.
//!
//! `cargo run --release -p tetfem-material --example uniaxial`

use nalgebra::Matrix3;
use tetfem_material::{vec_index, Lame, LinearElastic, Material, MaterialError, NeoHookean};

/// The lateral stretch s that makes F = diag(stretch, s, s) free of lateral stress, and the
/// nominal axial stress P₁₁ there.
fn uniaxial(model: &dyn Material, stretch: f64, poisson: f64) -> Result<(f64, f64), MaterialError> {
    let f_of = |s: f64| Matrix3::from_diagonal(&nalgebra::Vector3::new(stretch, s, s));
    // The small-strain answer is the starting guess; Newton then needs a few steps at most.
    let mut s = 1.0 - poisson * (stretch - 1.0);
    for _ in 0..50 {
        let (p, dpdf) = model.stress_and_tangent(&f_of(s))?;
        // Both lateral stretches move together, so the slope sums two columns.
        let yy = vec_index(1, 1);
        let slope = dpdf[(yy, yy)] + dpdf[(yy, vec_index(2, 2))];
        let step = p[(1, 1)] / slope;
        s -= step;
        if step.abs() < 1e-14 * s {
            break;
        }
    }
    Ok((s, model.first_piola(&f_of(s))?[(0, 0)]))
}

fn main() -> Result<(), MaterialError> {
    // Silicone-like rubber.
    let (youngs, poisson) = (1e6, 0.45);
    let lame = Lame::from_youngs_poisson(youngs, poisson)?;
    println!("E = {youngs:e} Pa, nu = {poisson}: mu = {:.1} Pa, lambda = {:.1} Pa", lame.mu, lame.lambda);
    let linear = LinearElastic::new(lame);
    let neo = NeoHookean::new(lame);

    println!();
    println!(
        "{:>8} | {:>10} {:>14} | {:>10} {:>14} | {:>9}",
        "stretch", "lateral", "P11 linear", "lateral", "P11 Neo-H.", "NH / lin"
    );
    for stretch in [0.5, 0.7, 0.9, 0.99, 1.0, 1.01, 1.1, 1.3, 1.5, 2.0, 3.0] {
        let (s_lin, p_lin) = uniaxial(&linear, stretch, poisson)?;
        let (s_nh, p_nh) = uniaxial(&neo, stretch, poisson)?;
        let ratio = if p_lin == 0.0 { "-".to_string() } else { format!("{:.4}", p_nh / p_lin) };
        println!("{stretch:>8.2} | {s_lin:>10.6} {p_lin:>14.2} | {s_nh:>10.6} {p_nh:>14.2} | {ratio:>9}");
    }

    println!();
    println!("small-strain agreement (slope P11 / (stretch - 1) against E, lateral contraction against nu):");
    for strain in [1e-2, 1e-3, 1e-4, 1e-5] {
        let (s_lin, p_lin) = uniaxial(&linear, 1.0 + strain, poisson)?;
        let (s_nh, p_nh) = uniaxial(&neo, 1.0 + strain, poisson)?;
        println!(
            "  strain {strain:.0e}: linear E {:.6e}, nu {:.6}; Neo-Hookean E {:.6e}, nu {:.6}; |NH - lin| / lin = {:.2e}",
            p_lin / strain,
            (1.0 - s_lin) / strain,
            p_nh / strain,
            (1.0 - s_nh) / strain,
            ((p_nh - p_lin) / p_lin).abs()
        );
    }

    // A step that would invert the point is an error, not a NaN.
    match neo.first_piola(&Matrix3::from_diagonal_element(-0.5)) {
        Err(e) => println!("\nF = -0.5 I: {e}"),
        Ok(p) => println!("\nF = -0.5 I unexpectedly gave P = {p}"),
    }
    Ok(())
}
