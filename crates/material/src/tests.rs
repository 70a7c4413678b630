use super::*;
use nalgebra::{Matrix3, Rotation3, Vector3};
use proptest::prelude::*;

/// The parameter sets the derivative checks run on: the reference beam's rubber, a nearly
/// incompressible solid and an auxetic one, for every model. The rubber models have
/// silicone-like constants, with the negative C₂₀ and μ₃ that fits often have.
fn materials() -> Vec<(&'static str, Box<dyn Material>)> {
    let mut out: Vec<(&'static str, Box<dyn Material>)> = Vec::new();
    for nu in [0.45, 0.499, -0.5] {
        let lame = Lame::from_youngs_poisson(1e7, nu).unwrap();
        out.push(("linear", Box::new(LinearElastic::new(lame))));
        out.push(("neohookean", Box::new(NeoHookean::new(lame))));
        let volume = Compressibility::Poisson(nu);
        out.push(("mooney_rivlin", Box::new(MooneyRivlin::new(1.4e6, 0.3e6, volume).unwrap())));
        out.push(("yeoh", Box::new(Yeoh::new(1.7e6, -1.2e5, 1.5e4, volume).unwrap())));
        out.push(("ogden", Box::new(Ogden::new(&[1.6e6, 8e3, 6e4], &[1.3, 5.0, -2.0], volume).unwrap())));
    }
    out
}

fn scale_of(m: &dyn Material) -> f64 {
    // ‖∂P/∂F‖ at rest is the natural stress scale (about μ + λ).
    m.first_piola_derivative(&Matrix3::identity()).unwrap().norm()
}

fn fd_stress(m: &dyn Material, f: &Matrix3<f64>) -> Matrix3<f64> {
    let h = 1e-6;
    let mut p = Matrix3::zeros();
    for n in 0..9 {
        let mut fp = *f;
        let mut fm = *f;
        fp.as_mut_slice()[n] += h;
        fm.as_mut_slice()[n] -= h;
        p.as_mut_slice()[n] = (m.energy_density(&fp) - m.energy_density(&fm)) / (2.0 * h);
    }
    p
}

fn fd_tangent(m: &dyn Material, f: &Matrix3<f64>) -> Matrix9 {
    let h = 1e-6;
    let mut c = Matrix9::zeros();
    for n in 0..9 {
        let mut fp = *f;
        let mut fm = *f;
        fp.as_mut_slice()[n] += h;
        fm.as_mut_slice()[n] -= h;
        let dp = (m.first_piola(&fp).unwrap() - m.first_piola(&fm).unwrap()) / (2.0 * h);
        c.column_mut(n).copy_from_slice(dp.as_slice());
    }
    c
}

fn check_derivatives(f: &Matrix3<f64>) -> Result<(), TestCaseError> {
    for (name, m) in materials() {
        let m = m.as_ref();
        let p = m.first_piola(f).unwrap();
        let c = m.first_piola_derivative(f).unwrap();
        // Relative to the larger of the value and the material's stress scale, so that
        // near-zero stresses at F ≈ I are not judged against their own roundoff.
        let p_err = (fd_stress(m, f) - p).norm() / p.norm().max(scale_of(m) * 1e-2);
        let c_err = (fd_tangent(m, f) - c).norm() / c.norm();
        // Central differences with h = 1e-6: truncation O(h²) and roundoff O(ε/h), about
        // 1e-10 relative (a failing run at a 1e-12 bound showed 1.3e-10 for ∂P/∂F), so
        // 1e-6 leaves four orders of margin and still catches any wrong term.
        prop_assert!(p_err < 1e-6, "{name}: P vs FD of Psi, rel err {p_err:e} at F = {f}");
        prop_assert!(c_err < 1e-6, "{name}: dP/dF vs FD of P, rel err {c_err:e} at F = {f}");
        prop_assert!((c - c.transpose()).norm() <= 1e-12 * c.norm(), "{name}: dP/dF not major-symmetric");
        let (p2, c2) = m.stress_and_tangent(f).unwrap();
        prop_assert_eq!(p2, p);
        prop_assert_eq!(c2, c);
    }
    Ok(())
}

fn matrix(entries: [f64; 9]) -> Matrix3<f64> {
    Matrix3::from_column_slice(&entries)
}

proptest! {
    #[test]
    fn derivatives_match_finite_differences_near_identity(a in prop::array::uniform9(-0.05f64..0.05)) {
        check_derivatives(&(Matrix3::identity() + matrix(a)))?;
    }

    #[test]
    fn derivatives_match_finite_differences_far_from_identity(
        a in prop::array::uniform9(-0.9f64..0.9),
        axis in prop::array::uniform3(-1.0f64..1.0),
        angle in -3.0f64..3.0,
    ) {
        // Large stretch and shear, then a large rotation.
        let f = Rotation3::new(Vector3::from(axis) * angle).matrix() * (Matrix3::identity() + matrix(a));
        prop_assume!(f.determinant() > 0.05);
        check_derivatives(&f)?;
    }

    #[test]
    fn neohookean_energy_is_frame_indifferent(
        a in prop::array::uniform9(-0.5f64..0.5),
        axis in prop::array::uniform3(-1.0f64..1.0),
        angle in -3.1f64..3.1,
    ) {
        let f = Matrix3::identity() + matrix(a);
        prop_assume!(f.determinant() > 0.05);
        let r = Rotation3::new(Vector3::from(axis) * angle);
        let nh = NeoHookean::new(Lame::from_youngs_poisson(1e7, 0.45).unwrap());
        let psi = nh.energy_density(&f);
        let psi_rotated = nh.energy_density(&(r.matrix() * f));
        prop_assert!((psi - psi_rotated).abs() <= 1e-12 * psi.abs().max(1.0));
    }
}

#[test]
fn zero_stress_and_energy_at_rest() {
    for (name, m) in materials() {
        let id = Matrix3::identity();
        assert_eq!(m.energy_density(&id), 0.0, "{name}");
        assert!(m.first_piola(&id).unwrap().norm() < 1e-9 * scale_of(m.as_ref()), "{name}");
    }
}

#[test]
fn neohookean_tangent_at_rest_equals_linear() {
    for nu in [0.0, 0.3, 0.45, 0.499, -0.9] {
        let lame = Lame::from_youngs_poisson(2.5e5, nu).unwrap();
        let lin = LinearElastic::new(lame).first_piola_derivative(&Matrix3::identity()).unwrap();
        let nh = NeoHookean::new(lame).first_piola_derivative(&Matrix3::identity()).unwrap();
        assert!((lin - nh).norm() <= 1e-12 * lin.norm(), "nu = {nu}");
    }
}

/// Each model's linearization has its tangent at rest, and its stress differs from the
/// model's by O(|F − I|²): halving the strain quarters the difference.
#[test]
fn linearization_matches_the_model_to_first_order() {
    let h = matrix([0.3, -0.2, 0.5, 0.1, -0.4, 0.2, 0.6, 0.3, -0.1]);
    for (name, m) in materials() {
        let lin = m.linearized();
        let id = Matrix3::identity();
        let c = m.first_piola_derivative(&id).unwrap();
        let c_lin = lin.first_piola_derivative(&id).unwrap();
        assert!((c - c_lin).norm() <= 1e-14 * c.norm(), "{name}: tangents at rest differ");
        assert!(lin.is_linear(), "{name}");
        let gap = |eps: f64| {
            let f = id + h * eps;
            (m.first_piola(&f).unwrap() - lin.first_piola(&f).unwrap()).norm() / (scale_of(m.as_ref()) * eps)
        };
        let (g1, g2) = (gap(1e-3), gap(5e-4));
        if m.is_linear() {
            assert!(g1 < 1e-12 && g2 < 1e-12, "{name}: a linear model is its own linearization");
        } else {
            // Relative gap ∝ ε: between 1.9 and 2.1 times smaller at half the strain.
            assert!(g1 > 1e-6 && (1.9..2.1).contains(&(g1 / g2)), "{name}: gaps {g1:e}, {g2:e}");
        }
    }
}

#[test]
fn linear_material_is_not_frame_indifferent() {
    // A rigid rotation by 90° stresses the linear model: its spurious volume growth.
    let lin = LinearElastic::new(Lame::from_youngs_poisson(1e7, 0.45).unwrap());
    let r = Rotation3::from_axis_angle(&Vector3::z_axis(), std::f64::consts::FRAC_PI_2);
    assert!(lin.energy_density(r.matrix()) > 1e6);
}

#[test]
fn neohookean_inverted_is_reported_not_nan() {
    let nh = NeoHookean::new(Lame::from_youngs_poisson(1e7, 0.45).unwrap());
    let flipped = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, -0.5));
    let flat = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, 0.0));
    for f in [flipped, flat, Matrix3::from_element(f64::NAN)] {
        assert_eq!(nh.energy_density(&f), f64::INFINITY);
        assert!(matches!(nh.first_piola(&f), Err(MaterialError::Inverted { .. })));
        assert!(matches!(nh.first_piola_derivative(&f), Err(MaterialError::Inverted { .. })));
        assert!(nh.stress_and_tangent(&f).is_err());
    }
}

#[test]
fn lame_from_youngs_poisson() {
    let l = Lame::from_youngs_poisson(1e7, 0.45).unwrap();
    assert!((l.mu - 1e7 / 2.9).abs() < 1e-6);
    assert!((l.lambda - 1e7 * 0.45 / (1.45 * 0.1)).abs() < 1e-4);
    for (e, nu) in [(0.0, 0.3), (-1.0, 0.3), (f64::NAN, 0.3), (1.0, 0.5), (1.0, 0.7), (1.0, -1.0), (1.0, f64::INFINITY)]
    {
        let err = Lame::from_youngs_poisson(e, nu).unwrap_err();
        assert!(matches!(err, MaterialError::InvalidParameters { .. }), "E={e}, nu={nu}");
    }
    assert!(Lame::from_youngs_poisson(1.0, -0.99).is_ok());
    assert!(Lame::from_youngs_poisson(1.0, 0.4999).is_ok());
}

/// The textbook form μ/2 (tr FᵀF − 3) − μ ln J + λ/2 (ln J)², for comparison.
fn neohookean_textbook(lame: Lame, f: &Matrix3<f64>) -> f64 {
    let ln_j = f.determinant().ln();
    0.5 * lame.mu * (f.norm_squared() - 3.0) - lame.mu * ln_j + 0.5 * lame.lambda * ln_j * ln_j
}

proptest! {
    /// At strains of 1e-12 to 1e-4 the Neo-Hookean energy is its quadratic form
    /// ½ G:C:G (C the tangent at rest) to the size of the cubic term, where the textbook
    /// form has lost every digit below 1e-8 strain to cancellation.
    #[test]
    fn neohookean_energy_keeps_its_digits_at_small_strain(
        a in prop::array::uniform9(-1.0f64..1.0),
        exponent in -12i32..=-4,
    ) {
        let s = 10f64.powi(exponent);
        let dir = matrix(a);
        prop_assume!(dir.norm() > 0.1);
        // The G that F = I + G represents: its diagonal is rounded to ulps of 1.
        let g = (Matrix3::identity() + dir * s) - Matrix3::identity();
        let lame = Lame::from_youngs_poisson(1e6, 0.45).unwrap();
        let nh = NeoHookean::new(lame);
        let c = nh.first_piola_derivative(&Matrix3::identity()).unwrap();
        let vg = nalgebra::SVector::<f64, 9>::from_column_slice(g.as_slice());
        let quadratic = 0.5 * (vg.transpose() * c * vg)[(0, 0)];
        let psi = nh.energy_density(&(Matrix3::identity() + g));
        // The cubic term is of relative size |G|; roundoff adds a few ε.
        let tol = (10.0 * s + 1e-13) * quadratic.abs().max(lame.mu * s * s * 1e-3);
        prop_assert!((psi - quadratic).abs() <= tol, "s {s:e}: Ψ {psi:e} against {quadratic:e}");
    }

    /// Far from rest (stretches to 3, compression to J = 1e-6) the cancellation-free form
    /// agrees with the textbook one.
    #[test]
    fn neohookean_energy_agrees_with_the_textbook_form_at_large_strain(
        a in prop::array::uniform9(-0.6f64..0.6),
        squeeze in -6i32..=0,
    ) {
        let f = (Matrix3::identity() + matrix(a)) * 10f64.powf(squeeze as f64 / 3.0);
        prop_assume!(f.determinant() > 0.0);
        let lame = Lame::from_youngs_poisson(1e6, 0.45).unwrap();
        let psi = NeoHookean::new(lame).energy_density(&f);
        let reference = neohookean_textbook(lame, &f);
        // Both carry the textbook form's roundoff, ε·μ·|F|² and ε·λ·ln²J in size.
        let ln_j = f.determinant().ln();
        let tol = 1e-13 * (lame.mu * (f.norm_squared() + 3.0 + ln_j.abs()) + lame.lambda * ln_j * ln_j);
        prop_assert!((psi - reference).abs() <= tol, "Ψ {psi:e} against {reference:e}");
    }
}

/// The roundoff bound is zero at rest, grows with the stress, and covers the change of Ψ
/// when F is rounded.
#[test]
fn energy_roundoff_bound_covers_a_rounding_of_f() {
    let lame = Lame::from_youngs_poisson(1e6, 0.45).unwrap();
    for m in [&NeoHookean::new(lame) as &dyn Material, &LinearElastic::new(lame)] {
        let id = Matrix3::identity();
        assert_eq!(m.energy_density_roundoff(&id, 0.0), 0.0);
        for s in [1e-10, 1e-6, 1e-2] {
            let f = id + matrix([0.3, -0.2, 0.1, 0.05, 0.4, -0.1, 0.2, 0.1, -0.3]) * s;
            let psi = m.energy_density(&f);
            let bound = m.energy_density_roundoff(&f, psi);
            assert!(bound > 0.0);
            // Perturb every entry of F by one ulp of 1 in the direction that changes Ψ most.
            let p = m.first_piola(&f).unwrap();
            let worst = f + p.map(|v| f64::EPSILON * v.signum());
            let change = (m.energy_density(&worst) - psi).abs();
            assert!(change <= bound, "s {s:e}: change {change:e} over bound {bound:e}");
        }
    }
}
