//! A convergence study of something other than a mesh: the midpoint rule on n = 2, 4, 8, …
//! intervals, each level halving h. For a smooth integrand its error behaves as C h², so
//! the analysis must find order 2 and a Richardson limit far closer to the exact integral
//! than the finest level; for √x, whose derivative is singular at 0, the error behaves as
//! h^1.5 and the observed order creeps towards 1.5 from below.
//!
//! `cargo run --release -p tetfem-study --example midpoint`

use tetfem_study::{analyze, further_levels};

/// The midpoint rule for ∫₀¹ f with `n` intervals.
fn midpoint(f: impl Fn(f64) -> f64, n: usize) -> f64 {
    let h = 1.0 / n as f64;
    (0..n).map(|i| f((i as f64 + 0.5) * h)).sum::<f64>() * h
}

fn study(name: &str, f: impl Fn(f64) -> f64, exact: f64, levels: usize) {
    // The midpoint rule is second order for integrands with two bounded derivatives.
    let expected = 2.0;
    println!("∫₀¹ {name} dx = {exact:.15} (exact), expected order {expected}");
    println!(
        "{:>6} {:>18} {:>11} {:>9} {:>18} {:>11}  verdict",
        "n", "midpoint", "true error", "order", "Richardson", "true error"
    );
    let q: Vec<f64> = (0..levels).map(|k| midpoint(&f, 2 << k)).collect();
    for k in 0..levels {
        // Each row is the analysis a study stopped at this level would have made.
        let c = analyze(&q[..=k], expected);
        let order = c.observed_order.map_or("-".into(), |p| format!("{p:.4}"));
        let (limit, limit_error) = c
            .limit
            .map_or(("-".into(), "-".into()), |l| (format!("{l:.15}"), format!("{:.2e}", ((l - exact) / exact).abs())));
        println!(
            "{:>6} {:>18.15} {:>11.2e} {order:>9} {limit:>18} {limit_error:>11}  {:?}",
            2 << k,
            q[k],
            ((q[k] - exact) / exact).abs(),
            c.trust
        );
    }
    let c = analyze(&q, expected);
    if let (Some(error), Some(order)) = (c.error_richardson[levels - 1], c.order_used) {
        println!(
            "estimated relative error of the finest level {error:.2e} (true {:.2e}); {} more levels to reach 1e-10",
            ((q[levels - 1] - exact) / exact).abs(),
            further_levels(error, 1e-10, order)
        );
    }
    println!();
}

fn main() {
    study("exp(x)", f64::exp, std::f64::consts::E - 1.0, 7);
    study("sqrt(x)", f64::sqrt, 2.0 / 3.0, 7);
}
