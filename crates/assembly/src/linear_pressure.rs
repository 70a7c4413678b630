//! The 10-node tet with a linear pressure (P2⁺–P1disc, the conforming Crouzeix–Raviart
//! pair): quadratic displacements enriched by the element's quartic bubble, with a
//! pressure and a volume change that are linear and discontinuous per element.
//!
//! Written, like the other mixed kernels, as a displacement-only energy with everything
//! internal condensed exactly:
//!
//! - The volume change θ and the pressure p of the three-field (Hu–Washizu) form, both in
//!   P1(K), eliminate in closed form: θ = Π δ(F), the L2 projection onto P1(K) of the
//!   pointwise volume change, so the element energy is
//!   E_e(x, β) = Σ_q w_q (Ψₛ(F_q) + U(θ_q)) and its pressure p = Π U'(θ).
//! - The bubble amplitude β (three values per element, displacement of the centroid
//!   relative to the quadratic field) is an internal unknown: E_e(x) = min_β E_e(x, β),
//!   solved per element by a safeguarded Newton from β = 0 at every evaluation (one step
//!   for linear elasticity, where E_e is quadratic in β). The force is −∂E_e/∂x at β*
//!   and the tangent the Schur complement K_xx − K_xβ K_ββ⁻¹ K_βx, so f = −∂E/∂x and
//!   K = −∂f/∂x still hold for the condensed energy, and nothing is stored between
//!   evaluations: the energy is a function of the positions alone, as Newton's line
//!   search needs.
//!
//! Why the bubble: with a linear pressure per element and quadratic displacements alone,
//! four constraints per element outnumber what the displacements can satisfy (about as
//! many as there are displacement DOFs), and the element locks; the bubble's divergence
//! controls exactly the three non-constant pressure modes of its element, and the
//! constant one is controlled by the quadratic field as in P2–P0. Why a linear pressure:
//! the pressure of a bent near-incompressible beam varies linearly through the depth, so a
//! constant one per element (P2–P0) leaves the bulk energy under-resolved on a coarse
//! mesh and the element too soft.
//!
//! Quadrature: the bubble's gradient is cubic, so the 4-point rule of the plain 10-node
//! tet would not even give its stiffness full rank. The 14-point degree-5 rule with
//! positive weights integrates the quadratic–quadratic and quadratic–bubble products of
//! linear elasticity exactly (degrees 2 and 4) and the bubble–bubble one (degree 6)
//! approximately, which only changes the stabilization, not consistency.

use crate::element::TetRest;
use crate::quadratic;
use nalgebra::{Matrix3, SMatrix, SVector, Vector3, Vector4};
use tetfem_material::{vec_index, MaterialError, VolumetricSplit};

/// Nodes of the enriched element: the ten of the quadratic tet, then the bubble.
const NODES: usize = quadratic::NODES + 1;
/// DOFs of the enriched element.
const DOFS: usize = 3 * NODES;
/// DOFs of the condensed element.
const OUTER: usize = 3 * quadratic::NODES;
/// Points of the quadrature rule.
const NPOINTS: usize = 14;

/// The 14-point degree-5 rule for the tetrahedron (positive weights; Walkington's):
/// barycentric orbits (a, a, a, 1 − 3a) twice and (b, b, ½ − b, ½ − b), weights as
/// fractions of the volume.
const ORBIT_A: [(f64, f64); 2] =
    [(0.092_735_250_310_891_23, 0.073_493_043_116_361_96), (0.310_885_919_263_300_6, 0.112_687_925_718_015_84)];
const ORBIT_B: (f64, f64) = (0.045_503_704_125_649_65, 0.042_546_020_777_081_466);

/// Barycentric coordinates and volume fractions of the 14-point rule.
pub(crate) fn rule() -> [([f64; 4], f64); NPOINTS] {
    let mut out = [([0.0; 4], 0.0); NPOINTS];
    let mut n = 0;
    for (a, w) in ORBIT_A {
        for i in 0..4 {
            let mut l = [a; 4];
            l[i] = 1.0 - 3.0 * a;
            out[n] = (l, w);
            n += 1;
        }
    }
    let (b, w) = ORBIT_B;
    for i in 0..4 {
        for j in i + 1..4 {
            let mut l = [0.5 - b; 4];
            l[i] = b;
            l[j] = b;
            out[n] = (l, w);
            n += 1;
        }
    }
    out
}

/// Newton iterations of the local bubble solve before it settles for where it is.
const MAX_LOCAL_ITERATIONS: usize = 30;

/// What a local bubble solve is for, which sets how far it goes.
#[derive(Clone, Copy, PartialEq)]
enum Need {
    /// The energy only: its error is second order in β's, so the solve stops once a step
    /// is below 1e-6 of the deformation's scale (the energy then off by about 1e-13 of the
    /// bubble's share, far below its rounding).
    Energy,
    /// The force (and what follows from β*): first order in β's error, so the solve stops
    /// once a step is below 1e-11 of the scale.
    Gradient,
}

impl Need {
    fn step_tolerance(self) -> f64 {
        match self {
            Need::Energy => 1e-6,
            Need::Gradient => 1e-11,
        }
    }
}

/// The rule on one element: weights (in volume), barycentric coordinates and the gradients
/// of the eleven shape functions (ten quadratic, then the bubble 256 λ₀λ₁λ₂λ₃).
struct Points {
    w: [f64; NPOINTS],
    l: [[f64; 4]; NPOINTS],
    g: [[Vector3<f64>; NODES]; NPOINTS],
}

impl Points {
    fn new(rest: &TetRest) -> Self {
        let corner = rest.grads();
        let mut pts = Points { w: [0.0; NPOINTS], l: [[0.0; 4]; NPOINTS], g: [[Vector3::zeros(); NODES]; NPOINTS] };
        for (q, (l, w)) in rule().into_iter().enumerate() {
            pts.w[q] = w * rest.volume;
            pts.l[q] = l;
            let quad = quadratic::grads(rest, &l);
            pts.g[q][..quadratic::NODES].copy_from_slice(&quad);
            let mut bubble = Vector3::zeros();
            for i in 0..4 {
                let others: f64 = (0..4).filter(|&j| j != i).map(|j| l[j]).product();
                bubble += 256.0 * others * corner[i];
            }
            pts.g[q][quadratic::NODES] = bubble;
        }
        pts
    }

    /// M⁻¹ s for the P1 mass matrix M = V/20 (I + 11ᵀ) (exact under the rule), with s the
    /// moments Σ_q w_q λ(q) v_q of a field v.
    fn project(&self, values: &[f64; NPOINTS]) -> Vector4<f64> {
        let mut s = Vector4::zeros();
        let mut volume = 0.0;
        for q in 0..NPOINTS {
            s += Vector4::from(self.l[q]) * (self.w[q] * values[q]);
            volume += self.w[q];
        }
        let total = s.sum();
        (s - Vector4::repeat(total / 5.0)) * (20.0 / volume)
    }

    /// A P1 field's value at point q.
    fn at(&self, q: usize, c: &Vector4<f64>) -> f64 {
        Vector4::from(self.l[q]).dot(c)
    }
}

/// Positions of the eleven "nodes": the element's ten, then the bubble amplitude β.
type Positions = [Vector3<f64>; NODES];

/// F = Σ_a y_a ⊗ ∇N_a at one point.
fn deformation_gradient(g: &[Vector3<f64>; NODES], y: &Positions) -> Matrix3<f64> {
    let mut f = Matrix3::zeros();
    for a in 0..NODES {
        f += y[a] * g[a].transpose();
    }
    f
}

/// F, δ(F) and the projected volume change θ = Πδ at every point.
struct State {
    f: [Matrix3<f64>; NPOINTS],
    theta: [f64; NPOINTS],
}

impl State {
    fn new(pts: &Points, split: &VolumetricSplit, y: &Positions) -> Self {
        let mut f = [Matrix3::zeros(); NPOINTS];
        let mut delta = [0.0; NPOINTS];
        for q in 0..NPOINTS {
            f[q] = deformation_gradient(&pts.g[q], y);
            delta[q] = split.volumetric.volume_change(&f[q]);
        }
        let c = pts.project(&delta);
        let theta = std::array::from_fn(|q| pts.at(q, &c));
        State { f, theta }
    }

    /// The pressure p = Π U'(θ) at every point, or the error where θ is inadmissible.
    fn pressures(&self, pts: &Points, split: &VolumetricSplit) -> Result<[f64; NPOINTS], MaterialError> {
        let mut slope = [0.0; NPOINTS];
        for q in 0..NPOINTS {
            slope[q] = split.volumetric.pressure(self.theta[q])?;
        }
        let c = pts.project(&slope);
        Ok(std::array::from_fn(|q| pts.at(q, &c)))
    }
}

/// The Hessian ∂²E_e/∂y² (33×33) at `y`: Σ_q w_q Dᵀ (Cₛ + p ∂²δ/∂F²) D + Gᵀ A G with
/// G = M⁻¹ Σ_q w_q λ(q) ∂δ_q/∂y and A = Σ_q w_q U''(θ_q) λ(q) λ(q)ᵀ.
fn hessian_at(pts: &Points, split: &VolumetricSplit, y: &Positions) -> Result<SMatrix<f64, DOFS, DOFS>, MaterialError> {
    let u = &split.volumetric;
    let state = State::new(pts, split, y);
    let p = state.pressures(pts, split)?;
    let mut point_part = [0.0; DOFS * DOFS];
    // Ĝ row i: Σ_q w_q λ_i(q) ∂δ_q/∂y.
    let mut ghat = SMatrix::<f64, 4, DOFS>::zeros();
    let mut a_mat = SMatrix::<f64, 4, 4>::zeros();
    let mut volume = 0.0;
    for q in 0..NPOINTS {
        let f = &state.f[q];
        let c = split.shear.first_piola_derivative(f)? + u.volume_change_hessian(f) * p[q];
        quadratic::add_point_stiffness(&pts.g[q], &c, pts.w[q], &mut point_part);
        let cof = u.volume_change_gradient(f);
        let l = Vector4::from(pts.l[q]);
        for a in 0..NODES {
            let v = cof * pts.g[q][a] * pts.w[q];
            for k in 0..3 {
                for i in 0..4 {
                    ghat[(i, 3 * a + k)] += l[i] * v[k];
                }
            }
        }
        a_mat += l * l.transpose() * (pts.w[q] * u.stiffness(state.theta[q])?);
        volume += pts.w[q];
    }
    // G = M⁻¹ Ĝ with M⁻¹ = (20/V)(I − 11ᵀ/5).
    let minv = (SMatrix::<f64, 4, 4>::identity() - SMatrix::<f64, 4, 4>::repeat(0.2)) * (20.0 / volume);
    let g = minv * ghat;
    let ag = a_mat * g;
    let mut h = SMatrix::<f64, DOFS, DOFS>::from_row_slice(&point_part);
    for r in 0..DOFS {
        for c in 0..DOFS {
            h[(r, c)] += (0..4).map(|i| g[(i, r)] * ag[(i, c)]).fold(0.0, |s, t| s + t);
        }
    }
    Ok(h)
}

/// The 3×3 bubble block of a Hessian.
fn bubble_block(h: &SMatrix<f64, DOFS, DOFS>) -> Matrix3<f64> {
    h.fixed_view::<3, 3>(OUTER, OUTER).into_owned()
}

/// One iterate of the local solve: E_e − load·β, and at the points the first Piola
/// stresses (shear plus projected pressure), from which the gradient follows, and what
/// the energy, its rounding and the element's pressure are made of.
struct Iterate {
    energy: f64,
    piola: [Matrix3<f64>; NPOINTS],
    state: State,
    /// Ψₛ(F_q) and U(θ_q).
    densities: [(f64, f64); NPOINTS],
    /// The projected pressure p(q).
    pressure: [f64; NPOINTS],
}

impl Iterate {
    /// The iterate at `y`, or the error where it is inadmissible (the energy infinite).
    fn new(pts: &Points, split: &VolumetricSplit, y: &Positions, load: &Vector3<f64>) -> Result<Self, MaterialError> {
        let state = State::new(pts, split, y);
        let p = state.pressures(pts, split)?;
        let mut energy = -load.dot(&y[quadratic::NODES]);
        let mut piola = [Matrix3::zeros(); NPOINTS];
        let mut densities = [(0.0, 0.0); NPOINTS];
        for q in 0..NPOINTS {
            let f = &state.f[q];
            densities[q] = (split.shear.energy_density(f), split.volumetric.energy(state.theta[q]));
            energy += pts.w[q] * (densities[q].0 + densities[q].1);
            piola[q] = split.shear.first_piola(f)? + split.volumetric.volume_change_gradient(f) * p[q];
        }
        if !energy.is_finite() {
            return Err(MaterialError::Inverted { j: state.f.iter().map(|f| f.determinant()).fold(0.0, f64::min) });
        }
        Ok(Iterate { energy, piola, state, densities, pressure: p })
    }

    /// Σ_q w_q (Ψₛ + U) − load·β, summed as a fresh evaluation would, and the rounding
    /// bound of the sum.
    fn energy_and_roundoff(&self, pts: &Points, split: &VolumetricSplit, work: f64) -> (f64, f64) {
        let (mut e, mut err) = (0.0, 0.0);
        for q in 0..NPOINTS {
            let (psi, u) = self.densities[q];
            e += pts.w[q] * (psi + u);
            err += pts.w[q]
                * (split.shear.energy_density_roundoff(&self.state.f[q], psi)
                    + split.volumetric.energy_roundoff(self.state.theta[q], u));
        }
        (e - work, err + 4.0 * f64::EPSILON * work.abs())
    }

    /// r = ∂E_e/∂β − load.
    fn bubble_residual(&self, pts: &Points, load: &Vector3<f64>) -> Vector3<f64> {
        (0..NPOINTS).fold(-load, |r, q| r + self.piola[q] * pts.g[q][quadratic::NODES] * pts.w[q])
    }

    /// ∂E_e/∂y, all 33 entries (without the load).
    fn gradient(&self, pts: &Points) -> SVector<f64, DOFS> {
        let mut out = SVector::<f64, DOFS>::zeros();
        for q in 0..NPOINTS {
            for a in 0..NODES {
                let v = self.piola[q] * pts.g[q][a] * pts.w[q];
                for k in 0..3 {
                    out[3 * a + k] += v[k];
                }
            }
        }
        out
    }
}

/// The bubble's Hessian block K_ββ at `y`: Σ_q w_q ∇bᵀ Cₛ ∇b + G_βᵀ A G_β. The bulk term
/// p ∂²δ/∂F² adds nothing to it: ε_ikm ε_jln F_mn ∇b_j ∇b_l = ε_ikm (F(∇b × ∇b))_m = 0.
fn bubble_stiffness(pts: &Points, split: &VolumetricSplit, y: &Positions) -> Result<Matrix3<f64>, MaterialError> {
    let u = &split.volumetric;
    let state = State::new(pts, split, y);
    let mut k = Matrix3::zeros();
    // Ĝ_β row i: Σ_q w_q λ_i(q) ∂δ_q/∂β.
    let mut ghat = SMatrix::<f64, 4, 3>::zeros();
    let mut a_mat = SMatrix::<f64, 4, 4>::zeros();
    let mut volume = 0.0;
    for q in 0..NPOINTS {
        let (f, w, gb) = (&state.f[q], pts.w[q], &pts.g[q][quadratic::NODES]);
        let c = split.shear.first_piola_derivative(f)?;
        for i in 0..3 {
            for kk in 0..3 {
                let mut sum = 0.0;
                for j in 0..3 {
                    for l in 0..3 {
                        sum += c[(vec_index(i, j), vec_index(kk, l))] * gb[j] * gb[l];
                    }
                }
                k[(i, kk)] += w * sum;
            }
        }
        let l = Vector4::from(pts.l[q]);
        let v = u.volume_change_gradient(f) * gb * w;
        for i in 0..4 {
            for c in 0..3 {
                ghat[(i, c)] += l[i] * v[c];
            }
        }
        a_mat += l * l.transpose() * (w * u.stiffness(state.theta[q])?);
        volume += w;
    }
    let minv = (SMatrix::<f64, 4, 4>::identity() - SMatrix::<f64, 4, 4>::repeat(0.2)) * (20.0 / volume);
    let g = minv * ghat;
    Ok(k + g.transpose() * a_mat * g)
}

/// The element's positions with the bubble amplitude β* that minimizes
/// E_e(x, β) − load·β, and the iterate there (its energy, and its stresses for the
/// gradient).
///
/// Newton's method on three unknowns, from β = 0, with two economies: K_ββ from the first
/// iteration is kept while the steps shrink at least fourfold (the chord method: β is a
/// small correction, so K_ββ hardly changes along the solve, and a kept one saves the
/// tangent's material evaluation), and each iterate's energy serves both the line search
/// and the next residual. The solve stops when the next step would be below `need`'s
/// tolerance of the deformation's scale, without taking it: |β| plus the element size
/// times its strain ‖FᵀF − I‖ at the centroid, so that a tiny load's tiny bubble is solved
/// as accurately as a large one's and a rigid motion's is not chased into roundoff.
///
/// # Errors
/// Where the element is inadmissible at β = 0 (a point with J ≤ 0, or a projected volume
/// change θ ≤ −1).
fn condensed(
    rest: &TetRest,
    pts: &Points,
    split: &VolumetricSplit,
    x: &[Vector3<f64>; quadratic::NODES],
    load: &Vector3<f64>,
    need: Need,
) -> Result<(Positions, Iterate), MaterialError> {
    let mut y = [Vector3::zeros(); NODES];
    y[..quadratic::NODES].copy_from_slice(x);
    let mut current = Iterate::new(pts, split, &y, load)?;
    // E_e is quadratic in β for linear elasticity (δ linear in F, Ψₛ quadratic): one
    // Newton step is exact there.
    let quadratic_in_bubble = !split.volumetric.is_finite_strain() && split.shear.is_linear();
    let centroid = quadratic::centroid_deformation_gradient(rest, x);
    let strain_scale = rest.volume.cbrt() * (centroid.transpose() * centroid - Matrix3::identity()).norm();
    let mut stalled = 0;
    let mut kept: Option<Matrix3<f64>> = None;
    let mut last_norm = f64::INFINITY;
    for iteration in 0..MAX_LOCAL_ITERATIONS {
        let r = current.bubble_residual(pts, load);
        if r == Vector3::zeros() || (quadratic_in_bubble && iteration == 1) {
            break;
        }
        let k = match kept {
            Some(k) => k,
            None => bubble_stiffness(pts, split, &y)?,
        };
        kept = Some(k);
        // A bubble block that is not positive definite (an unstable material state): shift
        // it until it is, which turns the step towards descent.
        let mut shift = 0.0;
        let step = loop {
            if let Some(chol) = (k + Matrix3::identity() * shift).cholesky() {
                break -chol.solve(&r);
            }
            shift = if shift == 0.0 { 1e-8 * k.diagonal().abs().max().max(f64::MIN_POSITIVE) } else { 4.0 * shift };
            if !shift.is_finite() {
                return Ok((y, current));
            }
        };
        if step.norm() <= need.step_tolerance() * (strain_scale + y[quadratic::NODES].norm()) {
            break;
        }
        // Backtrack on the energy: accept the first step that does not raise it beyond
        // its rounding (a few ulps of the element's energy).
        let mut t = 1.0;
        loop {
            let mut trial = y;
            trial[quadratic::NODES] += step * t;
            if let Ok(next) = Iterate::new(pts, split, &trial, load) {
                // Near β* the energy change falls below its rounding, and the residual
                // still tells a good step from a bad one.
                let better = next.energy <= current.energy + 1e-12 * current.energy.abs()
                    || next.bubble_residual(pts, load).norm() < r.norm();
                if quadratic_in_bubble || better {
                    y = trial;
                    current = next;
                    break;
                }
            }
            t *= 0.5;
            if t < 1e-8 {
                return Ok((y, current));
            }
        }
        let norm = t * step.norm();
        // Steps that stop shrinking twice in a row, even with a fresh K_ββ: roundoff.
        stalled = if norm >= last_norm { stalled + 1 } else { 0 };
        if stalled >= 2 {
            break;
        }
        if t < 1.0 || norm > 0.25 * last_norm {
            kept = None;
        }
        last_norm = norm;
    }
    Ok((y, current))
}

/// E_e(x) = min_β [Σ_q w_q (Ψₛ(F_q) + U(θ_q)) − b·β], with `load` b = ∫ f N_bubble dV
/// the interior load, and its rounding bound; infinite where the element is inadmissible.
pub(crate) fn energy(
    rest: &TetRest,
    split: &VolumetricSplit,
    x: &[Vector3<f64>; quadratic::NODES],
    load: &Vector3<f64>,
    with_roundoff: bool,
) -> (f64, f64) {
    let pts = Points::new(rest);
    match condensed(rest, &pts, split, x, load, Need::Energy) {
        Ok((y, iterate)) if with_roundoff => iterate.energy_and_roundoff(&pts, split, load.dot(&y[quadratic::NODES])),
        Ok((_, iterate)) => (iterate.energy, 0.0),
        Err(_) => (f64::INFINITY, 0.0),
    }
}

/// The bubble amplitude β* of the element under `load`.
pub(crate) fn interior_displacement(
    rest: &TetRest,
    split: &VolumetricSplit,
    x: &[Vector3<f64>; quadratic::NODES],
    load: &Vector3<f64>,
) -> Result<Vector3<f64>, MaterialError> {
    let pts = Points::new(rest);
    Ok(condensed(rest, &pts, split, x, load, Need::Gradient)?.0[quadratic::NODES])
}

/// ∫ N_bubble dV / V = 256 · 3! / 7! = 32/105: the fraction of a constant body force's
/// resultant on an element that its bubble carries.
pub(crate) const BUBBLE_MEAN: f64 = 32.0 / 105.0;

/// The bubble's shape function 256 λ₀λ₁λ₂λ₃ at barycentric `l` (1 at the centroid, 0 on
/// the faces).
pub fn bubble_shape(l: [f64; 4]) -> f64 {
    256.0 * l[0] * l[1] * l[2] * l[3]
}

/// Force −∂E_e/∂x at β* (the interior load acts on β only), 30 values.
pub(crate) fn force(
    rest: &TetRest,
    split: &VolumetricSplit,
    x: &[Vector3<f64>; quadratic::NODES],
    load: &Vector3<f64>,
    out: &mut [f64],
) -> Result<(), MaterialError> {
    let pts = Points::new(rest);
    let g = condensed(rest, &pts, split, x, load, Need::Gradient)?.1.gradient(&pts);
    for (o, v) in out.iter_mut().zip(g.iter()) {
        *o = -v;
    }
    Ok(())
}

/// Tangent K_xx − K_xβ K_ββ⁻¹ K_βx at β*, 30×30 row-major.
pub(crate) fn stiffness(
    rest: &TetRest,
    split: &VolumetricSplit,
    x: &[Vector3<f64>; quadratic::NODES],
    load: &Vector3<f64>,
    out: &mut [f64],
) -> Result<(), MaterialError> {
    let pts = Points::new(rest);
    let (y, _) = condensed(rest, &pts, split, x, load, Need::Gradient)?;
    let h = hessian_at(&pts, split, &y)?;
    let kbb = bubble_block(&h);
    // K_ββ⁻¹ K_βx; a singular bubble block (a material at its stability limit) leaves the
    // bubble uncoupled rather than failing.
    let coupling = h.fixed_view::<3, OUTER>(OUTER, 0).into_owned();
    let solved = kbb.try_inverse().map(|inv| inv * coupling).unwrap_or_else(SMatrix::<f64, 3, OUTER>::zeros);
    for r in 0..OUTER {
        for c in 0..OUTER {
            let correction = (0..3).map(|k| h[(r, OUTER + k)] * solved[(k, c)]).fold(0.0, |s, t| s + t);
            out[r * OUTER + c] = h[(r, c)] - correction;
        }
    }
    Ok(())
}

/// The element's mean pressure (1/V) ∫ p and bulk energy density (1/V) ∫ U(θ) at β*.
pub(crate) fn pressure(
    rest: &TetRest,
    split: &VolumetricSplit,
    x: &[Vector3<f64>; quadratic::NODES],
    load: &Vector3<f64>,
) -> Result<(f64, f64), MaterialError> {
    let pts = Points::new(rest);
    let (_, iterate) = condensed(rest, &pts, split, x, load, Need::Gradient)?;
    let (mut mean, mut bulk) = (0.0, 0.0);
    for q in 0..NPOINTS {
        mean += pts.w[q] * iterate.pressure[q];
        bulk += pts.w[q] * iterate.densities[q].1;
    }
    Ok((mean / rest.volume, bulk / rest.volume))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn factorial(n: usize) -> f64 {
        (1..=n).map(|k| k as f64).product()
    }

    /// The rule integrates every monomial λ^α of degree ≤ 5 exactly:
    /// ∫ λ^α / V = 3! α! / (|α| + 3)!.
    #[test]
    fn the_14_point_rule_has_degree_5() {
        let rule = rule();
        assert!((rule.iter().map(|r| r.1).sum::<f64>() - 1.0).abs() < 1e-15);
        for a0 in 0..=6usize {
            for a1 in 0..=6 - a0 {
                for a2 in 0..=6 - a0 - a1 {
                    for a3 in 0..=6 - a0 - a1 - a2 {
                        let alpha = [a0, a1, a2, a3];
                        let degree: usize = alpha.iter().sum();
                        let exact = 6.0 * alpha.iter().map(|&k| factorial(k)).product::<f64>() / factorial(degree + 3);
                        let q: f64 = rule
                            .iter()
                            .map(|(l, w)| w * (0..4).map(|i| l[i].powi(alpha[i] as i32)).product::<f64>())
                            .sum();
                        let error = (q - exact).abs() / exact;
                        if degree <= 5 {
                            assert!(error < 1e-14, "λ^{alpha:?}: {q} vs {exact}");
                        } else if alpha == [6, 0, 0, 0] {
                            assert!(error > 1e-6, "degree 6 is not exact");
                        }
                    }
                }
            }
        }
    }
}
