//! The volumetric split of every model: Ψₛ + U(δ) is the model, and U's and δ's
//! derivatives are what their differences say.

use super::*;
use nalgebra::Matrix3;
use proptest::prelude::*;

/// Every model at a compressible, a nearly incompressible and an auxetic Poisson ratio.
fn models() -> Vec<(&'static str, Box<dyn Material>)> {
    let mut out: Vec<(&'static str, Box<dyn Material>)> = Vec::new();
    for nu in [0.3, 0.4999, -0.5] {
        let lame = Lame::from_youngs_poisson(1e6, nu).unwrap();
        out.push(("linear", Box::new(LinearElastic::new(lame))));
        out.push(("neohookean", Box::new(NeoHookean::new(lame))));
        let volume = Compressibility::Poisson(nu);
        out.push(("mooney_rivlin", Box::new(MooneyRivlin::new(1.4e5, 0.3e5, volume).unwrap())));
        out.push(("yeoh", Box::new(Yeoh::new(1.7e5, -1.2e4, 1.5e3, volume).unwrap())));
        out.push(("ogden", Box::new(Ogden::new(&[1.6e5, 8e2, 6e3], &[1.3, 5.0, -2.0], volume).unwrap())));
    }
    out
}

/// Fourth-order central difference of `g` at `x` with step `h`.
fn diff(g: impl Fn(f64) -> f64, x: f64, h: f64) -> f64 {
    (8.0 * (g(x + h) - g(x - h)) - (g(x + 2.0 * h) - g(x - 2.0 * h))) / (12.0 * h)
}

fn check_split(f: &Matrix3<f64>) -> Result<(), TestCaseError> {
    for (name, m) in models() {
        let split = m.volumetric_split().expect("every model has a split");
        let u = split.volumetric;
        let delta = u.volume_change(f);
        // The split is exact: Ψₛ + U reproduces Ψ, P and ∂P/∂F.
        let psi = m.energy_density(f);
        let sum = split.shear.energy_density(f) + u.energy(delta);
        prop_assert!((psi - sum).abs() <= 1e-12 * psi.abs().max(1.0), "{name}: Ψ {psi} vs Ψs + U {sum}");
        let (p, c) = m.stress_and_tangent(f).unwrap();
        let grad = u.volume_change_gradient(f);
        let pu = u.pressure(delta).unwrap();
        let p_sum = split.shear.first_piola(f).unwrap() + grad * pu;
        prop_assert!((p - p_sum).norm() <= 1e-10 * p.norm().max(1e3), "{name}: P {p} vs {p_sum}");
        let g9 = nalgebra::SVector::<f64, 9>::from_column_slice(grad.as_slice());
        let c_sum = split.shear.first_piola_derivative(f).unwrap()
            + u.volume_change_hessian(f) * pu
            + g9 * g9.transpose() * u.stiffness(delta).unwrap();
        prop_assert!((c - c_sum).norm() <= 1e-10 * c.norm(), "{name}: ∂P/∂F differs by {:e}", (c - c_sum).norm());
        // U' and U'' against differences of U and U' (step 1e-4: truncation ~1e-16,
        // roundoff ~ε/h relative).
        let du = diff(|d| u.energy(d), delta, 1e-4);
        let d2u = diff(|d| u.pressure(d).unwrap(), delta, 1e-4);
        // λ < 0 for ν < 0: the scale is its size.
        let scale = u.stiffness(0.0).unwrap().abs();
        prop_assert!((du - pu).abs() <= 1e-8 * scale, "{name}: U' {pu} vs FD {du}");
        let d2 = u.stiffness(delta).unwrap();
        prop_assert!((d2u - d2).abs() <= 1e-8 * scale, "{name}: U'' {d2} vs FD {d2u}");
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// Ψₛ + U(δ(F)) is the model, with its stress and tangent, near and far from rest.
    #[test]
    fn split_reproduces_every_model(entries in proptest::array::uniform9(-0.4f64..0.4)) {
        let f = Matrix3::identity() + Matrix3::from_column_slice(&entries);
        prop_assume!(f.determinant() > 0.2);
        check_split(&f)?;
    }

    /// ∂δ/∂F and ∂²δ/∂F² against central differences of δ and ∂δ/∂F.
    #[test]
    fn volume_change_derivatives_match_differences(entries in proptest::array::uniform9(-0.6f64..0.6)) {
        let f = Matrix3::identity() + Matrix3::from_column_slice(&entries);
        for u in [VolumetricEnergy::Rubber { kappa: 1.0 }, VolumetricEnergy::Quadratic { lambda: 1.0 }] {
            let g = u.volume_change_gradient(&f);
            let h = u.volume_change_hessian(&f);
            for n in 0..9 {
                let along = |s: f64| {
                    let mut fs = f;
                    fs.as_mut_slice()[n] += s;
                    fs
                };
                let dg = diff(|s| u.volume_change(&along(s)), 0.0, 1e-4);
                prop_assert!((dg - g.as_slice()[n]).abs() < 1e-10, "∂δ/∂F[{n}]: {} vs {dg}", g.as_slice()[n]);
                for k in 0..9 {
                    let dh = diff(|s| u.volume_change_gradient(&along(s)).as_slice()[k], 0.0, 1e-4);
                    prop_assert!((dh - h[(k, n)]).abs() < 1e-10, "∂²δ/∂F²[{k},{n}]: {} vs {dh}", h[(k, n)]);
                }
            }
        }
    }
}

#[test]
fn split_is_exact_at_rest_and_at_coincident_stretches() {
    for f in [
        Matrix3::identity(),
        Matrix3::from_diagonal(&nalgebra::Vector3::new(2.0, 0.8, 0.8)),
        Matrix3::from_diagonal(&nalgebra::Vector3::new(1.5, 1.5, 0.5)),
        Matrix3::identity() * 1.3,
    ] {
        check_split(&f).unwrap();
    }
}

/// det F − 1 keeps its digits at strains where det F rounds to 1, and the finite-strain
/// energies refuse a volume ratio ≤ 0.
#[test]
fn volume_change_is_free_of_cancellation_and_refuses_inversion() {
    let u = VolumetricEnergy::Rubber { kappa: 2.0 };
    let f = Matrix3::identity() * (1.0 + 1e-13);
    let g = f[(0, 0)] - 1.0;
    let delta = u.volume_change(&f);
    // det F − 1 = 3g + 3g² + g³; det F itself rounds it to a multiple of ε.
    assert!((delta - 3.0 * g).abs() < 1e-24, "δ = {delta:e}, 3g = {:e}", 3.0 * g);
    // U ≈ κ/2 δ² there.
    assert!((u.energy(delta) - delta * delta).abs() < 1e-12 * delta * delta);
    assert_eq!(u.energy(-1.0), f64::INFINITY);
    assert!(matches!(u.pressure(-1.5), Err(MaterialError::Inverted { .. })));
    assert!(matches!(
        VolumetricEnergy::LogSquared { lambda: 1.0 }.stiffness(-1.0),
        Err(MaterialError::Inverted { .. })
    ));
    // The linear model's U is a plain quadratic everywhere.
    let q = VolumetricEnergy::Quadratic { lambda: 3.0 };
    assert_eq!(q.energy(-2.0), 6.0);
    assert_eq!(q.pressure(-2.0).unwrap(), -6.0);
}
