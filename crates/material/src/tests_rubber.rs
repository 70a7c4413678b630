//! Verification of the rubber models (Mooney–Rivlin, Yeoh, Ogden) against their own
//! derivatives, linear elasticity, independently written energies and the incompressible
//! closed forms.

use super::*;
use nalgebra::{Matrix3, Rotation3, SVector, SymmetricEigen, Vector3};
use proptest::prelude::*;
use std::ops::{Add, Div, Mul, Sub};

/// One rubber parameter set, with the constants an independent evaluation needs.
#[derive(Debug, Clone)]
enum Rubber {
    MooneyRivlin { c10: f64, c01: f64 },
    Yeoh { c: [f64; 3] },
    Ogden { mu: Vec<f64>, alpha: Vec<f64> },
}

impl Rubber {
    fn mu0(&self) -> f64 {
        match self {
            Rubber::MooneyRivlin { c10, c01 } => 2.0 * (c10 + c01),
            Rubber::Yeoh { c } => 2.0 * c[0],
            Rubber::Ogden { mu, .. } => mu.iter().sum(),
        }
    }

    fn build(&self, kappa: f64) -> Box<dyn Material> {
        let k = Compressibility::Bulk(kappa);
        match self {
            Rubber::MooneyRivlin { c10, c01 } => Box::new(MooneyRivlin::new(*c10, *c01, k).unwrap()),
            Rubber::Yeoh { c } => Box::new(Yeoh::new(c[0], c[1], c[2], k).unwrap()),
            Rubber::Ogden { mu, alpha } => Box::new(Ogden::new(mu, alpha, k).unwrap()),
        }
    }

    fn name(&self) -> String {
        match self {
            Rubber::MooneyRivlin { c10, c01 } => format!("mooney_rivlin({c10:e}, {c01:e})"),
            Rubber::Yeoh { c } => format!("yeoh({:e}, {:e}, {:e})", c[0], c[1], c[2]),
            Rubber::Ogden { mu, alpha } => format!("ogden({} terms, alpha {alpha:?})", mu.len()),
        }
    }

    /// The largest power of a stretch in W: the curvature of the stress in log-stretch, which
    /// sizes the second-order terms of a perturbation relative to the first-order ones.
    fn exponent(&self) -> f64 {
        match self {
            Rubber::MooneyRivlin { .. } => 2.0,
            Rubber::Yeoh { .. } => 6.0,
            Rubber::Ogden { alpha, .. } => alpha.iter().fold(2.0f64, |m, a| m.max(a.abs())),
        }
    }

    /// The incompressible τ₁ − τ₃ (Kirchhoff) at isochoric principal stretches (a, b, 1/(ab)):
    /// the closed forms of the textbooks, written here from the models' definitions.
    fn incompressible_tau_difference(&self, a: f64, b: f64) -> f64 {
        let c = 1.0 / (a * b);
        match self {
            Rubber::MooneyRivlin { c10, c01 } => 2.0 * (a * a - c * c) * (c10 + c01 * b * b),
            Rubber::Yeoh { c: k } => {
                let d = a * a + b * b + c * c - 3.0;
                2.0 * (a * a - c * c) * (k[0] + 2.0 * k[1] * d + 3.0 * k[2] * d * d)
            }
            Rubber::Ogden { mu, alpha } => {
                mu.iter().zip(alpha).map(|(&m, &al)| 2.0 * m / al * (a.powf(al) - c.powf(al))).sum()
            }
        }
    }
}

/// Silicone-like parameter sets (Pa): Mooney–Rivlin with and without a negative C₀₁, a
/// softening (C₂₀ < 0) and a stiffening Yeoh, Treloar's three-term Ogden fit in this
/// normalization, and a six-term Ogden with α = 2 (where the divided difference of
/// c^(α/2 − 1) is zero) and mixed signs.
fn rubbers() -> Vec<Rubber> {
    vec![
        Rubber::MooneyRivlin { c10: 0.12e6, c01: 0.03e6 },
        Rubber::MooneyRivlin { c10: 0.2e6, c01: -0.02e6 },
        Rubber::Yeoh { c: [17e3, -0.4e3, 0.05e3] },
        Rubber::Yeoh { c: [0.1e6, 0.02e6, 0.001e6] },
        Rubber::Ogden { mu: vec![0.4095e6, 0.003e6, 0.01e6], alpha: vec![1.3, 5.0, -2.0] },
        Rubber::Ogden { mu: vec![2e5, -3e4, 1e3, 5e4, 2e2, 1e4], alpha: vec![2.0, 1.0, 8.0, -1.5, 12.0, 0.5] },
    ]
}

fn rot(axis: [f64; 3], angle: f64) -> Matrix3<f64> {
    *Rotation3::new(Vector3::from(axis).normalize() * angle).matrix()
}

fn diag(a: f64, b: f64, c: f64) -> Matrix3<f64> {
    Matrix3::from_diagonal(&Vector3::new(a, b, c))
}

fn vec9(m: &Matrix3<f64>) -> SVector<f64, 9> {
    SVector::<f64, 9>::from_column_slice(m.as_slice())
}

/// Fourth-order central difference of `g` along entry `n` of F: truncation O(h⁴) ≈ 1e-16
/// relative and roundoff ε/h ≈ 1e-12 for h = 1e-4.
fn derivative_along<T>(f: &Matrix3<f64>, n: usize, h: f64, g: impl Fn(&Matrix3<f64>) -> T) -> T
where
    T: Sub<Output = T> + Mul<f64, Output = T> + Add<Output = T>,
{
    let at = |s: f64| {
        let mut fs = *f;
        fs.as_mut_slice()[n] += s * h;
        g(&fs)
    };
    ((at(1.0) - at(-1.0)) * 8.0 - (at(2.0) - at(-2.0))) * (1.0 / (12.0 * h))
}

/// Relative errors of P against differences of Ψ and of ∂P/∂F against differences of P.
///
/// Differences with steps 1e-5 to 3e-4, the best of them: a small step's error is the
/// rounding of Ψ (or P) over h, a large one's the fourth-order truncation, which a stretch
/// much smaller than the step's reach raises (Ogden with α = 12 and −1.5 at stretches 0.02
/// to 2, J = 0.07: 1.4e-8 at 1e-4, 7e-10 at 3e-5); a wrong derivative is off at every
/// step.
fn derivative_errors(m: &dyn Material, f: &Matrix3<f64>) -> (f64, f64) {
    let (p, c) = m.stress_and_tangent(f).unwrap();
    // Stress near rest is judged against the material's stress scale, not its own size.
    let scale = m.first_piola_derivative(&Matrix3::identity()).unwrap().norm();
    let errors = |h: f64| {
        let mut p_fd = Matrix3::zeros();
        let mut c_fd = Matrix9::zeros();
        for n in 0..9 {
            p_fd.as_mut_slice()[n] = derivative_along(f, n, h, |g| m.energy_density(g));
            let dp = derivative_along(f, n, h, |g| m.first_piola(g).unwrap());
            c_fd.column_mut(n).copy_from_slice(dp.as_slice());
        }
        ((p_fd - p).norm() / p.norm().max(1e-2 * scale), (c_fd - c).norm() / c.norm())
    };
    [1e-5, 3e-5, 1e-4, 3e-4]
        .map(errors)
        .iter()
        .fold((f64::INFINITY, f64::INFINITY), |m, e| (m.0.min(e.0), m.1.min(e.1)))
}

/// The states where two or three principal stretches coincide, or nearly (1e-8 apart),
/// plain and turned by rotations on both sides (F = R diag Qᵀ).
fn coincident_states() -> Vec<(&'static str, Matrix3<f64>)> {
    let plain = vec![
        ("identity", Matrix3::identity()),
        ("uniaxial tension", diag(1.7, 0.8, 0.8)),
        ("uniaxial compression", diag(0.6, 1.25, 1.25)),
        ("uniaxial stretch 2.5", diag(2.5, 0.65, 0.65)),
        ("equibiaxial tension", diag(1.4, 1.4, 0.55)),
        ("equibiaxial compression", diag(0.8, 0.8, 1.5)),
        ("dilation", diag(1.2, 1.2, 1.2)),
        ("compaction", diag(0.9, 0.9, 0.9)),
        ("nearly identity", diag(1.0 + 1e-8, 1.0, 1.0 - 1e-8)),
        ("nearly uniaxial", diag(1.7, 0.8, 0.8 + 1e-8)),
        ("nearly equibiaxial", diag(1.4, 1.4 * (1.0 + 1e-8), 0.55)),
        ("nearly dilation", diag(1.2, 1.2 + 1e-8, 1.2 - 1e-8)),
    ];
    let r = rot([1.0, 2.0, -0.5], 1.1);
    let q = rot([-0.3, 0.4, 1.0], 2.3);
    let mut out = plain.clone();
    for (name, d) in plain {
        out.push((name, r * d * q.transpose()));
    }
    out
}

/// At every coincident and nearly coincident state, P equals the differences of Ψ and
/// ∂P/∂F those of P, to the differences' own accuracy (1e-9 leaves about two orders
/// over the worst measured), for κ/μ₀ = 2 (where the isochoric part is not hidden behind
/// the volumetric one in the norms) and κ/μ₀ = 1e4.
#[test]
fn derivatives_are_exact_where_stretches_coincide() {
    for rubber in rubbers() {
        let mut worst = (0.0f64, 0.0f64);
        for ratio in [2.0, 1e4] {
            let m = rubber.build(ratio * rubber.mu0());
            for (state, f) in coincident_states() {
                let (p_err, c_err) = derivative_errors(m.as_ref(), &f);
                worst = (worst.0.max(p_err), worst.1.max(c_err));
                let name = rubber.name();
                assert!(p_err < 1e-9, "{name}, {state}, kappa/mu0 {ratio}: P vs FD of Psi, rel err {p_err:e}");
                assert!(c_err < 1e-9, "{name}, {state}, kappa/mu0 {ratio}: dP/dF vs FD of P, rel err {c_err:e}");
                let c = m.first_piola_derivative(&f).unwrap();
                assert!(c.iter().all(|v| v.is_finite()));
                assert!((c - c.transpose()).norm() <= 1e-13 * c.norm(), "{name}, {state}: not major-symmetric");
            }
        }
        eprintln!("{}: worst P err {:.1e}, dP/dF err {:.1e} at coincident stretches", rubber.name(), worst.0, worst.1);
    }
}

/// The tangent at exactly coincident stretches is the limit of the tangents at nearby
/// distinct ones: no jump where the formula switches cases, since there is no switch.
#[test]
fn tangent_is_continuous_into_coincident_stretches() {
    for rubber in rubbers() {
        let m = rubber.build(3.0 * rubber.mu0());
        for (base, dir) in [
            (diag(1.7, 0.8, 0.8), diag(0.0, 0.0, 1.0)),
            (Matrix3::identity(), diag(1.0, -0.5, 0.2)),
            (diag(1.2, 1.2, 1.2), diag(0.3, -1.0, 0.7)),
        ] {
            let c0 = m.first_piola_derivative(&base).unwrap();
            for gap in [1e-12, 1e-10, 1e-8, 1e-6] {
                let c = m.first_piola_derivative(&(base + dir * gap)).unwrap();
                // The tangent is smooth: the change is of the order of the gap.
                let change = (c - c0).norm() / c0.norm();
                assert!(change < 1e3 * gap + 1e-14, "{}: gap {gap:e} changes dP/dF by {change:e}", rubber.name());
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// Random F near rest and far from it (stretches to about 3, J down to 0.05, large
    /// rotations): P against differences of Ψ, ∂P/∂F against differences of P.
    #[test]
    fn derivatives_match_differences_at_random_states(
        a in prop::array::uniform9(-0.9f64..0.9),
        near in prop::bool::ANY,
        axis in prop::array::uniform3(-1.0f64..1.0),
        angle in -3.0f64..3.0,
    ) {
        let a = Matrix3::from_column_slice(&a) * if near { 0.05 } else { 1.0 };
        prop_assume!(Vector3::from(axis).norm() > 1e-3);
        let f = rot(axis, angle) * (Matrix3::identity() + a);
        prop_assume!(f.determinant() > 0.05);
        for rubber in rubbers() {
            for ratio in [2.0, 1e4] {
                let m = rubber.build(ratio * rubber.mu0());
                let (p_err, c_err) = derivative_errors(m.as_ref(), &f);
                prop_assert!(p_err < 1e-8, "{}: P rel err {p_err:e} at F = {f}", rubber.name());
                prop_assert!(c_err < 1e-8, "{}: dP/dF rel err {c_err:e} at F = {f}", rubber.name());
                let (p, c) = m.stress_and_tangent(&f).unwrap();
                prop_assert_eq!(p, m.first_piola(&f).unwrap());
                prop_assert_eq!(c, m.first_piola_derivative(&f).unwrap());
            }
        }
    }

    /// Ψ(R F Qᵀ) = Ψ(F), P(R F Qᵀ) = R P(F) Qᵀ and ∂P/∂F turns the same way, for rotations R
    /// (frame indifference) and Q (isotropy).
    #[test]
    fn frame_indifferent_and_isotropic(
        a in prop::array::uniform9(-0.6f64..0.6),
        r_axis in prop::array::uniform3(-1.0f64..1.0),
        q_axis in prop::array::uniform3(-1.0f64..1.0),
        r_angle in -3.1f64..3.1,
        q_angle in -3.1f64..3.1,
    ) {
        let f = Matrix3::identity() + Matrix3::from_column_slice(&a);
        prop_assume!(f.determinant() > 0.05);
        prop_assume!(Vector3::from(r_axis).norm() > 1e-3 && Vector3::from(q_axis).norm() > 1e-3);
        let (r, q) = (rot(r_axis, r_angle), rot(q_axis, q_angle));
        let turned = r * f * q.transpose();
        for rubber in rubbers() {
            let m = rubber.build(10.0 * rubber.mu0());
            let psi = m.energy_density(&f);
            // The principal stretches come from an eigen decomposition accurate to a few ε;
            // an Ogden term λ^α multiplies their relative error by α (up to 12 here): the
            // 6-term Ogden model was measured 1.1e-12 off at a state of the regression file.
            prop_assert!((m.energy_density(&turned) - psi).abs() <= 1e-11 * psi.abs().max(rubber.mu0() * 1e-3));
            let (p, c) = m.stress_and_tangent(&f).unwrap();
            let (pt, ct) = m.stress_and_tangent(&turned).unwrap();
            prop_assert!((pt - r * p * q.transpose()).norm() <= 1e-11 * p.norm().max(rubber.mu0()));
            // ∂P/∂F[δF] turns with F: C(RFQᵀ)[R δF Qᵀ] = R (C(F)[δF]) Qᵀ for every unit δF.
            for n in 0..9 {
                let mut df = Matrix3::zeros();
                df.as_mut_slice()[n] = 1.0;
                let lhs = ct * vec9(&(r * df * q.transpose()));
                let rhs = r * Matrix3::from_column_slice((c * vec9(&df)).as_slice()) * q.transpose();
                prop_assert!((vec9(&rhs) - lhs).norm() <= 1e-11 * c.norm(), "{}", rubber.name());
            }
        }
    }
}

/// Ψ(I) = 0 and P(I) = 0 exactly, for every model and compressibility.
#[test]
fn zero_energy_and_stress_at_rest() {
    let id = Matrix3::identity();
    for rubber in rubbers() {
        for ratio in [0.2, 2.0, 1e4] {
            let m = rubber.build(ratio * rubber.mu0());
            assert_eq!(m.energy_density(&id), 0.0, "{}", rubber.name());
            assert_eq!(m.first_piola(&id).unwrap(), Matrix3::zeros(), "{}", rubber.name());
        }
    }
}

/// ∂P/∂F at rest is isotropic linear elasticity with μ = μ₀ and λ = κ − 2μ₀/3, and
/// `linearized()` is that model, for κ given directly and through ν.
#[test]
fn tangent_at_rest_is_linear_elasticity() {
    for rubber in rubbers() {
        let mu0 = rubber.mu0();
        for nu in [-0.5, 0.0, 0.3, 0.49, 0.4999] {
            let kappa = 2.0 * mu0 * (1.0 + nu) / (3.0 * (1.0 - 2.0 * nu));
            let by_nu: Box<dyn Material> = match &rubber {
                Rubber::MooneyRivlin { c10, c01 } => {
                    Box::new(MooneyRivlin::new(*c10, *c01, Compressibility::Poisson(nu)).unwrap())
                }
                Rubber::Yeoh { c } => Box::new(Yeoh::new(c[0], c[1], c[2], Compressibility::Poisson(nu)).unwrap()),
                Rubber::Ogden { mu, alpha } => Box::new(Ogden::new(mu, alpha, Compressibility::Poisson(nu)).unwrap()),
            };
            // ν is the small-strain Poisson ratio of the linearization: E = 2μ₀(1 + ν).
            let expected = Lame::from_youngs_poisson(2.0 * mu0 * (1.0 + nu), nu).unwrap();
            for m in [by_nu, rubber.build(kappa)] {
                let lin = m.linearized();
                assert!((lin.lame().mu - mu0).abs() <= 1e-12 * mu0);
                assert!((lin.lame().lambda - (kappa - 2.0 * mu0 / 3.0)).abs() <= 1e-12 * kappa);
                assert!((lin.lame().lambda - expected.lambda).abs() <= 1e-9 * (kappa + mu0), "{}", rubber.name());
                let c = m.first_piola_derivative(&Matrix3::identity()).unwrap();
                let c_lin = isotropic_tangent(lin.lame());
                assert!(
                    (c - c_lin).norm() <= 1e-13 * c_lin.norm(),
                    "{}, nu {nu}: {:e}",
                    rubber.name(),
                    (c - c_lin).norm()
                );
            }
        }
    }
}

/// A number with its derivative along one direction (forward-mode automatic
/// differentiation), for derivatives of the independently written energies that owe
/// nothing to the models' own stress code.
#[derive(Debug, Clone, Copy)]
struct Dual {
    v: f64,
    d: f64,
}

impl Dual {
    fn constant(v: f64) -> Self {
        Dual { v, d: 0.0 }
    }
    fn powf(self, p: f64) -> Self {
        Dual { v: self.v.powf(p), d: p * self.v.powf(p - 1.0) * self.d }
    }
    fn ln(self) -> Self {
        Dual { v: self.v.ln(), d: self.d / self.v }
    }
}

impl Add for Dual {
    type Output = Dual;
    fn add(self, o: Dual) -> Dual {
        Dual { v: self.v + o.v, d: self.d + o.d }
    }
}
impl Sub for Dual {
    type Output = Dual;
    fn sub(self, o: Dual) -> Dual {
        Dual { v: self.v - o.v, d: self.d - o.d }
    }
}
impl Mul for Dual {
    type Output = Dual;
    fn mul(self, o: Dual) -> Dual {
        Dual { v: self.v * o.v, d: self.d * o.v + self.v * o.d }
    }
}
impl Mul<f64> for Dual {
    type Output = Dual;
    fn mul(self, o: f64) -> Dual {
        Dual { v: self.v * o, d: self.d * o }
    }
}
impl Div for Dual {
    type Output = Dual;
    fn div(self, o: Dual) -> Dual {
        Dual { v: self.v / o.v, d: (self.d * o.v - self.v * o.d) / (o.v * o.v) }
    }
}

/// W(λ₁, λ₂, λ₃) written from the definitions in the principal stretches, the textbook way.
fn textbook_energy(rubber: &Rubber, kappa: f64, l: [Dual; 3]) -> Dual {
    let one = Dual::constant(1.0);
    let three = Dual::constant(3.0);
    let j = l[0] * l[1] * l[2];
    let u = ((j * j - one) * 0.5 - j.ln()) * (0.5 * kappa);
    let sq = l.map(|x| x * x);
    let iso = match rubber {
        Rubber::MooneyRivlin { c10, c01 } => {
            let i1 = j.powf(-2.0 / 3.0) * (sq[0] + sq[1] + sq[2]);
            let i2 = j.powf(-4.0 / 3.0) * (sq[0] * sq[1] + sq[1] * sq[2] + sq[2] * sq[0]);
            (i1 - three) * *c10 + (i2 - three) * *c01
        }
        Rubber::Yeoh { c } => {
            let d = j.powf(-2.0 / 3.0) * (sq[0] + sq[1] + sq[2]) - three;
            d * c[0] + d * d * c[1] + d * d * d * c[2]
        }
        Rubber::Ogden { mu, alpha } => {
            let mut w = Dual::constant(0.0);
            for (&m, &a) in mu.iter().zip(alpha) {
                let bar = l.map(|x| (x * j.powf(-1.0 / 3.0)).powf(a));
                w = w + (bar[0] + bar[1] + bar[2] - three) * (2.0 * m / (a * a));
            }
            w
        }
    };
    iso + u
}

/// ∂W/∂λ_`axis` of the textbook energy at principal stretches `l`: a principal nominal
/// stress, since P is diagonal with Pₐₐ = ∂W/∂λₐ for a diagonal F.
fn textbook_stress(rubber: &Rubber, kappa: f64, l: [f64; 3], axis: usize) -> f64 {
    let seeded = std::array::from_fn(|a| Dual { v: l[a], d: if a == axis { 1.0 } else { 0.0 } });
    textbook_energy(rubber, kappa, seeded).d
}

/// The homogeneous tests: which stretches are held and which are free of traction.
#[derive(Debug, Clone, Copy)]
enum Test {
    /// diag(λ, s, s), lateral faces free.
    Uniaxial,
    /// diag(λ, λ, s), the thickness free.
    Equibiaxial,
    /// diag(λ, 1, s), the width held, the thickness free.
    PureShear,
}

impl Test {
    fn stretches(self, lambda: f64, s: f64) -> [f64; 3] {
        match self {
            Test::Uniaxial => [lambda, s, s],
            Test::Equibiaxial => [lambda, lambda, s],
            Test::PureShear => [lambda, 1.0, s],
        }
    }

    /// The isochoric stretches (a, b) of the incompressible state at stretch λ.
    fn incompressible(self, lambda: f64) -> (f64, f64) {
        match self {
            Test::Uniaxial => (lambda, lambda.powf(-0.5)),
            Test::Equibiaxial => (lambda, lambda),
            Test::PureShear => (lambda, 1.0),
        }
    }
}

/// The free stretch s that makes the free faces traction-free, found from the textbook
/// energy alone by bisection on its derivative (the lateral nominal stress).
fn free_stretch(rubber: &Rubber, kappa: f64, test: Test, lambda: f64) -> Option<f64> {
    // In uniaxial tension the two lateral stretches move together but each one's stress
    // must vanish: ∂W/∂λ₂ at (λ, s, s).
    let axis = match test {
        Test::Uniaxial => 1,
        _ => 2,
    };
    let lateral = |s: f64| textbook_stress(rubber, kappa, test.stretches(lambda, s), axis);
    // Bracket from the incompressible lateral stretch outwards; a wide fixed bracket would
    // reach states where a fit with C₀₁ < 0 is unstable and has more than one root.
    let s0 = match test {
        Test::Uniaxial => lambda.powf(-0.5),
        Test::Equibiaxial => lambda.powi(-2),
        Test::PureShear => 1.0 / lambda,
    };
    let (mut lo, mut hi) = (s0, s0);
    for _ in 0..40 {
        if lateral(lo) < 0.0 && lateral(hi) > 0.0 {
            break;
        }
        (lo, hi) = (lo / 1.1, hi * 1.1);
    }
    if !(lateral(lo) < 0.0 && lateral(hi) > 0.0) {
        return None;
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if lateral(mid) < 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Some(0.5 * (lo + hi))
}

/// Homogeneous uniaxial, equibiaxial and pure-shear tension and compression: the models'
/// nominal stresses at the traction-free state found independently (bisection on the
/// textbook energy's lateral stress, derivatives by dual numbers) agree with the textbook
/// energy's to 1e-8, and the free faces are free to 1e-8 of the axial stress.
#[test]
fn homogeneous_tests_match_the_textbook_energy() {
    let mut worst = 0.0f64;
    for rubber in rubbers() {
        for ratio in [2.0, 100.0, 1e4] {
            let kappa = ratio * rubber.mu0();
            let m = rubber.build(kappa);
            for test in [Test::Uniaxial, Test::Equibiaxial, Test::PureShear] {
                for lambda in [0.5, 0.8, 1.3, 2.0, 3.0] {
                    let what = format!("{} {test:?} lambda {lambda} kappa/mu0 {ratio}", rubber.name());
                    let s = free_stretch(&rubber, kappa, test, lambda);
                    // J U'(J) = κ/2 (J² − 1) ≥ −κ/2 bounds the pressure that can hold a thinning
                    // sheet, and C₀₁ < 0 makes its isochoric thickness stress grow like
                    // s^(−4/3) as it thins: with κ = 2μ₀ there is no traction-free thickness
                    // at equibiaxial λ = 3, the instability such fits have.
                    let unstable = matches!(rubber, Rubber::MooneyRivlin { c01, .. } if c01 < 0.0)
                        && matches!(test, Test::Equibiaxial)
                        && lambda >= 3.0
                        && ratio == 2.0;
                    if unstable {
                        assert!(s.is_none(), "{what}: a free thickness where none was expected");
                        continue;
                    }
                    let s = s.unwrap_or_else(|| panic!("{what}: no traction-free state"));
                    let l = test.stretches(lambda, s);
                    let p = m.first_piola(&diag(l[0], l[1], l[2])).unwrap();
                    let p11 = textbook_stress(&rubber, kappa, l, 0);
                    let p22 = textbook_stress(&rubber, kappa, l, 1);
                    let err = (p[(0, 0)] - p11).abs() / p11.abs();
                    worst = worst.max(err);
                    assert!(err < 1e-8, "{what}: P11 {} against {p11}, rel err {err:e}", p[(0, 0)]);
                    assert!((p[(1, 1)] - p22).abs() <= 1e-8 * p11.abs(), "{what}: P22 {} against {p22}", p[(1, 1)]);
                    assert!(p[(2, 2)].abs() <= 1e-8 * p11.abs(), "{what}: free face carries {}", p[(2, 2)]);
                    let off = p - Matrix3::from_diagonal(&p.diagonal());
                    assert!(off.norm() <= 1e-12 * p.norm(), "{what}: shear stress in a principal state");
                }
            }
        }
    }
    eprintln!("homogeneous tests: worst relative P11 error {worst:.1e}");
}

/// Near incompressibility (κ/μ₀ = 1e4) against the incompressible closed forms
/// (Mooney–Rivlin uniaxial P = 2(λ − λ⁻²)(C₁₀ + C₀₁/λ), and in general P₁₁ = (τ₁ − τ₃)/λ
/// with τ₁ − τ₃ = H(a, b) the incompressible Kirchhoff stress difference at isochoric
/// stretches (a, b, 1/(ab)), see [`Rubber::incompressible_tau_difference`]).
///
/// The compressibility error, derived: the free face's traction-free condition sets the
/// Kirchhoff pressure J U'(J) = κ/2 (J² − 1) ≈ κ δ, δ = J − 1, to −τ̄₃, so to first order
/// δ = τ₁/(3κ) (uniaxial), 2τ₁/(3κ) (equibiaxial), (τ₁ + τ₂)/(3κ) (pure shear), with τ the
/// incompressible Kirchhoff stresses. The pressure drops out of τ₁ − τ₃, so
/// P₁₁ = H(λ̄₁, λ̄₂)/λ exactly at the compressible state's isochoric stretches λ̄ = J^(−1/3) λ,
/// which differ from the incompressible ones by d ln λ̄ = δ (−⅓, ⅙) (uniaxial) or
/// δ (−⅓, −⅓) (equibiaxial, pure shear). Hence
/// P₁₁ − P_inc = (∂H/∂ln a · d ln a + ∂H/∂ln b · d ln b)/λ + O(δ²), a relative error of order
/// δ ≈ τ/κ: 2e-5 to 8e-3 here (the stiffening Yeoh at equibiaxial λ = 3 is 14 times as
/// stiff as at rest). The remainder is O(δ²), relative to the first-order term of order δ
/// times the curvature of the stress in log-stretch, the model's largest power n of a
/// stretch (2 for Mooney–Rivlin, 6 for Yeoh, max |αₚ| for Ogden). The test checks the exact
/// identity to 1e-9, the first-order error to within 3 n |δ| of itself (measured: up to
/// 1.6 n |δ|), and J − 1 = δ to 3 n δ².
#[test]
fn near_incompressible_matches_the_closed_forms() {
    let (mut worst_error, mut worst_remainder) = (0.0f64, 0.0f64);
    for rubber in rubbers() {
        let kappa = 1e4 * rubber.mu0();
        let m = rubber.build(kappa);
        let h = |a: f64, b: f64| rubber.incompressible_tau_difference(a, b);
        for test in [Test::Uniaxial, Test::Equibiaxial, Test::PureShear] {
            for lambda in [0.6, 0.8, 1.5, 2.0, 3.0] {
                let s = free_stretch(&rubber, kappa, test, lambda).unwrap();
                let l = test.stretches(lambda, s);
                let p11 = m.first_piola(&diag(l[0], l[1], l[2])).unwrap()[(0, 0)];
                let what = format!("{} {test:?} lambda {lambda}", rubber.name());
                // The exact identity at the compressible state.
                let j = l[0] * l[1] * l[2];
                let bar = j.powf(-1.0 / 3.0);
                let exact = h(bar * l[0], bar * l[1]) / lambda;
                assert!((p11 - exact).abs() <= 1e-9 * p11.abs(), "{what}: {p11} against H(bar)/lambda {exact}");
                // The closed form and its first-order compressibility correction.
                let (a, b) = test.incompressible(lambda);
                let p_inc = h(a, b) / lambda;
                let tau1 = h(a, b);
                let (delta, dl) = match test {
                    Test::Uniaxial => (tau1 / (3.0 * kappa), (-1.0 / 3.0, 1.0 / 6.0)),
                    Test::Equibiaxial => (2.0 * tau1 / (3.0 * kappa), (-1.0 / 3.0, -1.0 / 3.0)),
                    Test::PureShear => ((tau1 + h(b, a)) / (3.0 * kappa), (-1.0 / 3.0, -1.0 / 3.0)),
                };
                let e: f64 = 1e-5;
                let dh_da = (h(a * e.exp(), b) - h(a * (-e).exp(), b)) / (2.0 * e);
                let dh_db = (h(a, b * e.exp()) - h(a, b * (-e).exp())) / (2.0 * e);
                let predicted = delta * (dh_da * dl.0 + dh_db * dl.1) / lambda;
                let actual = p11 - p_inc;
                worst_remainder =
                    worst_remainder.max(((actual - predicted) / (predicted * delta * rubber.exponent())).abs());
                worst_error = worst_error.max((actual / p_inc).abs());
                assert!(
                    (actual - predicted).abs()
                        <= 3.0 * rubber.exponent() * (delta * predicted).abs() + 1e-11 * p_inc.abs(),
                    "{what}: P - P_inc = {actual:e}, predicted {predicted:e} (delta {delta:e})"
                );
                // J − 1 is the δ derived, to first order.
                assert!(
                    (j - 1.0 - delta).abs() <= 3.0 * rubber.exponent() * delta * delta,
                    "{what}: J - 1 = {:e}, predicted {delta:e}",
                    j - 1.0
                );
            }
        }
    }
    eprintln!(
        "kappa/mu0 = 1e4: |P - P_inc| / P_inc up to {worst_error:.1e}; first-order estimate's remainder up to \
         {worst_remainder:.2} delta of it"
    );
}

/// The Mooney–Rivlin model with C₀₁ = 0 is the isochoric Neo-Hookean model
/// W = C₁₀ (J^(−2/3) tr C − 3) + U(J), written here directly, with
/// P = 2C₁₀ J^(−2/3) (F − ⅓ tr C F⁻ᵀ) + κ/2 (J² − 1) F⁻ᵀ.
#[test]
fn mooney_rivlin_without_c01_is_isochoric_neo_hookean() {
    let (c10, kappa) = (0.15e6, 3e6);
    let mr = MooneyRivlin::new(c10, 0.0, Compressibility::Bulk(kappa)).unwrap();
    let states = [
        Matrix3::new(1.3, 0.2, -0.1, 0.05, 0.9, 0.3, -0.2, 0.1, 1.1),
        Matrix3::new(2.2, -0.4, 0.3, 0.5, 0.7, 0.1, 0.0, 0.3, 0.6),
        rot([0.2, 1.0, 0.3], 2.0) * diag(0.5, 1.4, 1.4),
    ];
    for f in states {
        let j = f.determinant();
        let i1 = f.norm_squared();
        let w = c10 * (j.powf(-2.0 / 3.0) * i1 - 3.0) + 0.5 * kappa * (0.5 * (j * j - 1.0) - j.ln());
        let h = f.try_inverse().unwrap().transpose();
        let p = (f - h * (i1 / 3.0)) * (2.0 * c10 * j.powf(-2.0 / 3.0)) + h * (0.5 * kappa * (j * j - 1.0));
        assert!((mr.energy_density(&f) - w).abs() <= 1e-13 * w.abs());
        assert!((mr.first_piola(&f).unwrap() - p).norm() <= 1e-13 * p.norm());
    }
}

/// Each invalid constant is rejected with the constant's name, its value and the reason.
#[test]
fn invalid_constants_are_rejected_with_the_reason() {
    let k = Compressibility::Bulk(1e9);
    let constant = |r: Result<(), MaterialError>| match r {
        Err(MaterialError::InvalidConstant { model, name, value, allowed }) => (model, name, value, allowed),
        other => panic!("expected InvalidConstant, got {other:?}"),
    };
    let (model, name, value, allowed) = constant(MooneyRivlin::new(0.1e6, -0.1e6, k).map(drop));
    assert_eq!((model, name.as_str(), value), ("mooney_rivlin", "initial shear modulus 2 (c10 + c01)", 0.0));
    assert!(allowed.contains("positive"));
    let (_, name, value, _) = constant(MooneyRivlin::new(f64::NAN, 1.0, k).map(drop));
    assert!(name == "c10" && value.is_nan());
    let (_, name, value, _) = constant(MooneyRivlin::new(1.0, f64::INFINITY, k).map(drop));
    assert!(name == "c01" && value == f64::INFINITY);
    let (model, name, value, _) = constant(Yeoh::new(-1.0, 5.0, 5.0, k).map(drop));
    assert_eq!((model, name.as_str(), value), ("yeoh", "initial shear modulus 2 c10", -2.0));
    let (_, name, _, _) = constant(Yeoh::new(1.0, f64::NAN, 0.0, k).map(drop));
    assert_eq!(name, "c20");
    let (model, name, value, _) = constant(Ogden::new(&[1e5, -2e5], &[2.0, -2.0], k).map(drop));
    assert_eq!((model, name.as_str(), value), ("ogden", "initial shear modulus sum of mu", -1e5));
    let (_, name, value, allowed) = constant(Ogden::new(&[1e5, 1e5], &[2.0, 0.0], k).map(drop));
    assert_eq!((name.as_str(), value), ("alpha[1]", 0.0));
    assert!(allowed.contains("non-zero"));
    let (_, name, _, _) = constant(Ogden::new(&[1e5, f64::NAN], &[2.0, 1.0], k).map(drop));
    assert_eq!(name, "mu[1]");
    for kappa in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let (_, name, _, _) = constant(MooneyRivlin::new(1e5, 0.0, Compressibility::Bulk(kappa)).map(drop));
        assert_eq!(name, "bulk");
    }
    for nu in [0.5, 0.7, -1.0, f64::NAN] {
        let (_, name, _, allowed) = constant(Ogden::new(&[1e5], &[2.0], Compressibility::Poisson(nu)).map(drop));
        assert_eq!(name, "poisson");
        assert!(allowed.contains("0.5"));
    }
    let terms = |mu: &[f64], alpha: &[f64]| Ogden::new(mu, alpha, k).unwrap_err();
    assert_eq!(terms(&[], &[]), MaterialError::OgdenTerms { mu: 0, alpha: 0 });
    assert_eq!(terms(&[1e5; 7], &[2.0; 7]), MaterialError::OgdenTerms { mu: 7, alpha: 7 });
    assert_eq!(terms(&[1e5, 1e5], &[2.0]), MaterialError::OgdenTerms { mu: 2, alpha: 1 });
    // The message names the model, the constant, the value and what is allowed.
    let text = MooneyRivlin::new(0.1e6, -0.3e6, k).unwrap_err().to_string();
    assert!(text.contains("mooney_rivlin") && text.contains("c10 + c01") && text.contains("-400000"), "{text}");
    // Negative single constants are allowed where μ₀ stays positive; six terms are allowed.
    assert!(MooneyRivlin::new(0.2e6, -0.05e6, k).is_ok());
    assert!(Yeoh::new(1e5, -1e4, 0.0, k).is_ok());
    assert!(Ogden::new(&[1e5; 6], &[2.0, -2.0, 1.0, 3.0, 5.0, -1.0], k).is_ok());
}

/// F with J ≤ 0 or not finite gives infinite energy and an error, never NaN or a panic.
#[test]
fn inadmissible_states_are_reported() {
    let flipped = diag(1.0, 1.0, -0.5);
    let flat = diag(1.0, 1.0, 0.0);
    let mut infinite = Matrix3::identity();
    infinite[(0, 1)] = f64::INFINITY;
    for rubber in rubbers() {
        let m = rubber.build(10.0 * rubber.mu0());
        for f in [flipped, flat, -Matrix3::identity(), Matrix3::from_element(f64::NAN), infinite] {
            assert_eq!(m.energy_density(&f), f64::INFINITY, "{}", rubber.name());
            assert!(matches!(m.first_piola(&f), Err(MaterialError::Inverted { .. })), "{}", rubber.name());
            assert!(matches!(m.first_piola_derivative(&f), Err(MaterialError::Inverted { .. })));
            assert!(m.stress_and_tangent(&f).is_err());
            assert_eq!(m.energy_density_roundoff(&f, f64::INFINITY), f64::INFINITY);
        }
        // Squashed to J = 1e-9 the energy is large and finite, and so is the stress.
        let squashed = diag(1e-3, 1e-3, 1e-3);
        assert!(m.energy_density(&squashed).is_finite());
        assert!(m.first_piola(&squashed).unwrap().iter().all(|v| v.is_finite()));
    }
}

proptest! {
    /// At strains of 1e-12 to 1e-4 each model's energy is its quadratic form ½ G:C:G (C the
    /// tangent at rest) to the size of the cubic term: Ψ is evaluated in E = C − I without
    /// the cancellation of Ī₁ − 3, Ī₂ − 3, Σ λ̄^α − 3 and U(J) written plainly, which would
    /// leave roundoff of ε·μ₀ and lose every digit below strains of 1e-8. Turned by a large
    /// rotation R, F = R (I + G) carries rounding of ε, which makes E uncertain by ε and Ψ
    /// by about ε |G| |C|: the energy keeps the digits above that.
    #[test]
    fn energy_keeps_its_digits_at_small_strain(
        a in prop::array::uniform9(-1.0f64..1.0),
        exponent in -12i32..=-4,
        axis in prop::array::uniform3(-1.0f64..1.0),
        angle in 0.5f64..3.1,
    ) {
        let s = 10f64.powi(exponent);
        let dir = Matrix3::from_column_slice(&a);
        prop_assume!(dir.norm() > 0.1 && Vector3::from(axis).norm() > 1e-3);
        let g = (Matrix3::identity() + dir * s) - Matrix3::identity();
        let r = rot(axis, angle);
        for rubber in rubbers() {
            let m = rubber.build(10.0 * rubber.mu0());
            let c = m.first_piola_derivative(&Matrix3::identity()).unwrap();
            let quadratic = 0.5 * (vec9(&g).transpose() * c * vec9(&g))[(0, 0)];
            let psi = m.energy_density(&(Matrix3::identity() + g));
            // The cubic term's relative size is about max|α|/3 · |G| for Ogden.
            let tol = (50.0 * s + 1e-13) * quadratic.abs().max(rubber.mu0() * s * s * 1e-3);
            prop_assert!((psi - quadratic).abs() <= tol, "{}: s {s:e}: Psi {psi:e} against {quadratic:e}", rubber.name());
            let turned = m.energy_density(&(r * (Matrix3::identity() + g)));
            let tol_turned = tol + 64.0 * f64::EPSILON * s * c.norm();
            prop_assert!(
                (turned - quadratic).abs() <= tol_turned,
                "{}: s {s:e}, rotated: Psi {turned:e} against {quadratic:e}", rubber.name()
            );
        }
    }

    /// Far from rest (stretches to 3, compression to J = 1e-6, rotations) the energy agrees
    /// with the textbook form evaluated from F: Ī₁, Ī₂ from FᵀF and det F for Mooney–Rivlin
    /// and Yeoh, the stretches from an eigen-decomposition of FᵀF itself for Ogden.
    #[test]
    fn energy_agrees_with_the_textbook_form(
        a in prop::array::uniform9(-0.6f64..0.6),
        squeeze in -6i32..=0,
    ) {
        let f = (Matrix3::identity() + Matrix3::from_column_slice(&a)) * 10f64.powf(squeeze as f64 / 3.0);
        prop_assume!(f.determinant() > 0.0);
        let c = f.transpose() * f;
        let stretches = SymmetricEigen::new(c).eigenvalues.map(f64::sqrt);
        let j = f.determinant();
        let i1 = j.powf(-2.0 / 3.0) * c.trace();
        let i2 = j.powf(-4.0 / 3.0) * 0.5 * (c.trace().powi(2) - c.norm_squared());
        for rubber in rubbers() {
            let kappa = 10.0 * rubber.mu0();
            let psi = rubber.build(kappa).energy_density(&f);
            let u = 0.5 * kappa * (0.5 * (j * j - 1.0) - j.ln());
            let reference = match &rubber {
                Rubber::MooneyRivlin { c10, c01 } => c10 * (i1 - 3.0) + c01 * (i2 - 3.0) + u,
                Rubber::Yeoh { c: k } => {
                    let d = i1 - 3.0;
                    k[0] * d + k[1] * d * d + k[2] * d * d * d + u
                }
                Rubber::Ogden { .. } => textbook_energy(&rubber, kappa, stretches.data.0[0].map(Dual::constant)).v,
            };
            // Both carry the textbook form's roundoff, ε times the size of its terms.
            let tol = 1e-13 * textbook_roundoff_scale(&rubber, kappa, stretches.as_slice());
            prop_assert!((psi - reference).abs() <= tol, "{}: Psi {psi:e} against {reference:e}", rubber.name());
        }
    }
}

/// The size of the terms the textbook energy cancels, times what amplifies their rounding:
/// Yeoh's powers of Ī₁ − 3, and for Ogden the exponent and the conditioning of the
/// stretches (an eigen-decomposition of C gives them to ε·|C| absolutely).
fn textbook_roundoff_scale(rubber: &Rubber, kappa: f64, l: &[f64]) -> f64 {
    let j = l[0] * l[1] * l[2];
    let sq = [l[0] * l[0], l[1] * l[1], l[2] * l[2]];
    let i1 = j.powf(-2.0 / 3.0) * (sq[0] + sq[1] + sq[2]);
    let i2 = j.powf(-4.0 / 3.0) * (sq[0] * sq[1] + sq[1] * sq[2] + sq[2] * sq[0]);
    let volumetric = kappa * (j * j + j.ln().abs() + 1.0);
    let iso = match rubber {
        Rubber::MooneyRivlin { c10, c01 } => c10.abs() * i1 + c01.abs() * i2,
        Rubber::Yeoh { c } => {
            let d = (i1 - 3.0).abs();
            i1 * (c[0].abs() + 2.0 * c[1].abs() * d + 3.0 * c[2].abs() * d * d)
        }
        Rubber::Ogden { mu, alpha } => {
            let cond = sq.iter().fold(0.0f64, |m, &v| m.max(v)) / sq.iter().fold(f64::MAX, |m, &v| m.min(v));
            let bar = l.iter().map(|&x| x * j.powf(-1.0 / 3.0)).collect::<Vec<_>>();
            mu.iter()
                .zip(alpha)
                .map(|(&m, &a)| (2.0 * m / a).abs() * cond * bar.iter().map(|&b| b.powf(a)).sum::<f64>())
                .sum()
        }
    };
    iso + volumetric
}

/// The default roundoff bound is zero at rest, grows with the stress, and covers the change
/// of Ψ when each entry of F moves by an ulp of 1.
#[test]
fn energy_roundoff_bound_covers_a_rounding_of_f() {
    let id = Matrix3::identity();
    let dir = Matrix3::new(0.3, -0.2, 0.1, 0.05, 0.4, -0.1, 0.2, 0.1, -0.3);
    for rubber in rubbers() {
        for ratio in [2.0, 1e4] {
            let m = rubber.build(ratio * rubber.mu0());
            assert_eq!(m.energy_density_roundoff(&id, 0.0), 0.0);
            for s in [1e-10, 1e-6, 1e-2, 0.5] {
                let f = id + dir * s;
                let psi = m.energy_density(&f);
                let bound = m.energy_density_roundoff(&f, psi);
                assert!(bound > 0.0);
                let p = m.first_piola(&f).unwrap();
                let worst = f + p.map(|v| f64::EPSILON * v.signum());
                let change = (m.energy_density(&worst) - psi).abs();
                assert!(change <= bound, "{}: s {s:e}: change {change:e} over bound {bound:e}", rubber.name());
            }
        }
    }
}

/// What the Yeoh docs warn of: with C₂₀ < 0 the energy along incompressible uniaxial
/// stretch stops being convex (the stress–stretch curve falls) beyond some stretch, while
/// with C₂₀ ≥ 0 it does not.
#[test]
fn yeoh_with_negative_c20_loses_convexity() {
    let second_difference = |m: &Yeoh, lambda: f64| {
        let w = |l: f64| m.energy_density(&diag(l, l.powf(-0.5), l.powf(-0.5)));
        let h = 1e-3;
        (w(lambda + h) - 2.0 * w(lambda) + w(lambda - h)) / (h * h)
    };
    let softening = Yeoh::new(1e5, -1e4, 0.0, Compressibility::Bulk(1e9)).unwrap();
    let stiffening = Yeoh::new(1e5, 1e4, 0.0, Compressibility::Bulk(1e9)).unwrap();
    let stretches = [1.2, 1.6, 2.0, 2.4, 2.8, 3.2];
    assert!(second_difference(&softening, 1.2) > 0.0);
    assert!(stretches.iter().any(|&l| second_difference(&softening, l) < 0.0));
    assert!(stretches.iter().all(|&l| second_difference(&stiffening, l) > 0.0));
}
