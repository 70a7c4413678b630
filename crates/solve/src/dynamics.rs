//! Implicit time stepping as the minimization of an incremental potential: each step is a
//! static problem for Newton, so its line search, inversion guard and linear solvers
//! serve dynamics unchanged.
//!
//! With x̃ the position the step would reach without forces and s a scale set by the
//! integrator and dt, the new position minimizes
//!
//!   Π(x) = s/2 (x − x̃)ᵀ M (x − x̃) + E(x) − f(t_{n+1})·x,
//!
//! whose stationarity is the integrator's equation of motion M (x − x̃) s = f + f_int(x):
//!
//! - backward Euler: x̃ = x_n + dt v_n, s = 1/dt²; v_{n+1} = (x_{n+1} − x_n)/dt. First
//!   order, dissipative (a mode of frequency ω loses the factor (1 + ω²dt²)^(−1/2) of its
//!   amplitude per step).
//! - Newmark, β = 1/4, γ = 1/2 (average acceleration): x̃ = x_n + dt v_n + dt²/4 a_n,
//!   s = 4/dt²; a_{n+1} = s (x_{n+1} − x̃), v_{n+1} = v_n + dt/2 (a_n + a_{n+1}). Second
//!   order, conserves the energy of a linear system exactly, and keeps every mode's
//!   amplitude (its frequency becomes 2/dt · atan(ω dt/2)).
//! - BDF2: x̃ = 4/3 x_n − 1/3 x_{n−1} + 2dt/3 (4/3 v_n − 1/3 v_{n−1}), s = 9/(4dt²);
//!   v_{n+1} = (3x_{n+1} − 4x_n + x_{n−1})/(2dt). Second order, mildly dissipative; its
//!   first step is backward Euler's.
//! - Energy-conserving midpoint: x̃ = x_n + dt v_n, s = 2/dt², the elastic energy taken as
//!   2E((x + x_n)/2), and Gonzalez's discrete gradient: the midpoint force corrected along
//!   Δx = x − x_n by −(E(x) − E(x_n) − ∇E(x_mid)·Δx)/|Δx|² · Δx, so that the force's work
//!   over the step is exactly −ΔE; v_{n+1} = 2Δx/dt − v_n. The kinetic energy then changes
//!   by exactly the work of the forces: an elastic motion keeps its energy to Newton's
//!   tolerance, nonlinear too, where Newmark's can grow. Second order. The correction has
//!   no potential: Newton takes it as a non-conservative force (frozen within its line
//!   search, left out of the tangent ½K(x_mid) + sM, so it converges linearly in it, at
//!   the small rate of the correction's slope).
//! - Central differences (explicit, [`explicit`]): with a lumped mass no system is solved;
//!   stable only for dt below 2/ω_max, which [`TimeStepper::new`] estimates and enforces.
//!
//! Rayleigh damping C = αM + βK₀ adds c/2 (x − x_v)ᵀ C (x − x_v), where each integrator's
//! new velocity is v_{n+1} = c (x − x_v) (backward Euler: c = 1/dt, x_v = x_n; Newmark:
//! c = 2/dt, x_v = x_n + dt/2 v_n; BDF2: c = 3/(2dt), x_v = (4x_n − x_{n−1})/3), so its
//! gradient is the damping force C v_{n+1}. K₀ is the stiffness at rest, for nonlinear
//! materials too: a constant C is what keeps each step the minimization of a potential
//! (a tangent-proportional C would not be), and it damps the small-strain modes as
//! Rayleigh's rule is meant to.

mod explicit;

pub use explicit::StableStep;

use crate::outcome::StaticSolution;
use crate::problem::{FollowerLoad, Problem, ENERGY_ROUNDOFF};
use crate::{newton, NewtonOptions, SolveError, SymmetricSolver};
use tetfem_assembly::{Assembler, AssemblyError, DofMap, StiffnessMatrix};

/// What acts on the body at one instant: dead loads, an optional load that follows the
/// deformation (pressure), and the displacements of the fixed DOFs.
#[derive(Clone, Copy)]
pub struct Loads<'a> {
    /// Dead loads, all DOFs, N.
    pub forces: &'a [f64],
    /// A load that depends on the positions (at its full value: load factor 1).
    pub follower: Option<&'a dyn FollowerLoad>,
    /// The displacements of the fixed DOFs (all DOFs; free ones ignored), m; `None`: the
    /// [`DofMap`]'s prescribed ones.
    pub prescribed: Option<&'a [f64]>,
}

impl<'a> Loads<'a> {
    /// Dead loads `forces` alone, the fixes at the [`DofMap`]'s displacements.
    pub fn dead(forces: &'a [f64]) -> Self {
        Loads { forces, follower: None, prescribed: None }
    }
}

impl std::fmt::Debug for Loads<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Loads")
            .field("forces", &self.forces.len())
            .field("follower", &self.follower.is_some())
            .field("prescribed", &self.prescribed.is_some())
            .finish()
    }
}

/// The mass a step uses.
#[derive(Debug, Clone)]
pub enum Mass {
    /// The consistent mass matrix ([`Assembler::mass_matrix`]).
    Consistent(StiffnessMatrix),
    /// One mass per node ([`Assembler::lumped_masses`]).
    Lumped(Vec<f64>),
}

impl Mass {
    /// y = M x, all DOFs.
    pub fn apply(&self, x: &[f64], y: &mut [f64]) {
        match self {
            Mass::Consistent(m) => crate::amg::spmv(m.as_csmat(), x, y),
            Mass::Lumped(d) => {
                for (i, (yi, xi)) in y.iter_mut().zip(x).enumerate() {
                    *yi = d[i / 3] * xi;
                }
            }
        }
    }

    /// ½ xᵀ M x.
    pub fn kinetic(&self, v: &[f64]) -> f64 {
        let mut mv = vec![0.0; v.len()];
        self.apply(v, &mut mv);
        0.5 * mv.iter().zip(v).fold(0.0, |s, (a, b)| s + a * b)
    }
}

/// ½ vᵀ A v for a CSR matrix, rows in order.
fn half_quadratic(a: &sprs::CsMat<f64>, v: &[f64]) -> f64 {
    let mut av = vec![0.0; v.len()];
    crate::amg::spmv(a, v, &mut av);
    0.5 * av.iter().zip(v).fold(0.0, |s, (a, b)| s + a * b)
}

/// The time integrators.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Integrator {
    /// Backward (implicit) Euler: first order, dissipative.
    BackwardEuler,
    /// Newmark's average acceleration (β = 1/4, γ = 1/2): second order, energy-conserving
    /// for linear systems.
    #[default]
    Newmark,
    /// The second-order backward differentiation formula, started by backward Euler.
    Bdf2,
    /// Explicit central differences (velocity Verlet) with a lumped mass: no system
    /// solved, stable for dt below 2/ω_max (damped: 2/ω_max (√(1 + ξ²) − ξ)).
    CentralDifference,
    /// The midpoint rule with Gonzalez's discrete gradient: second order, conserves the
    /// energy of an elastic motion exactly (to Newton's tolerance), nonlinear too.
    EnergyConserving,
}

/// Where a motion is: positions, velocities and accelerations at one time (all DOFs),
/// the supports' forces, and for BDF2 the step before. Serializable (feature `serde`)
/// whole, so a motion restarted from a saved state continues bit for bit.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct MotionState {
    /// The time, s.
    pub time: f64,
    /// Positions x.
    pub positions: Vec<f64>,
    /// Velocities v.
    pub velocities: Vec<f64>,
    /// Accelerations a (Newmark's and central differences'; zero for the other
    /// integrators).
    pub accelerations: Vec<f64>,
    /// The forces the supports exert on the fixed DOFs (zero on free ones), N: what holds
    /// the prescribed motion against inertia, elastic forces and loads, for the supports'
    /// work in an energy balance.
    pub support_forces: Vec<f64>,
    /// Positions and velocities one step earlier (BDF2), if any.
    previous: Option<(Vec<f64>, Vec<f64>)>,
}

impl MotionState {
    /// At rest positions `x0` with velocities `v0`; Newmark's first acceleration solves
    /// M a₀ = f₀ + f_int(x₀) (see [`TimeStepper::new`]).
    pub fn new(time: f64, positions: Vec<f64>, velocities: Vec<f64>) -> Self {
        let n = positions.len();
        MotionState {
            time,
            positions,
            velocities,
            accelerations: vec![0.0; n],
            support_forces: vec![0.0; n],
            previous: None,
        }
    }
}

/// One implicit step's incremental potential, as a [`Problem`] for Newton: the step
/// starts at `start` (its "rest" positions, from which the fixed DOFs' prescribed
/// increments are measured).
struct Step<'a> {
    asm: &'a Assembler,
    dofs: DofMap,
    mass: &'a Mass,
    start: Vec<f64>,
    target: Vec<f64>,
    scale: f64,
    f_ext: &'a [f64],
    follower: Option<&'a dyn FollowerLoad>,
    load_norm: f64,
    scratch: Vec<f64>,
    /// C, c and x_v of the damping potential, if damped.
    damping: Option<(&'a StiffnessMatrix, f64, Vec<f64>)>,
    /// The energy-conserving midpoint's E(x_n): the elastic terms are then taken at
    /// (x + x_n)/2, with the discrete gradient's correction.
    midpoint: Option<f64>,
}

impl Step<'_> {
    /// Where the elastic terms are evaluated: x, or the midpoint (x + x_n)/2.
    fn elastic_point<'b>(&self, x: &'b [f64]) -> std::borrow::Cow<'b, [f64]> {
        match self.midpoint {
            None => std::borrow::Cow::Borrowed(x),
            Some(_) => std::borrow::Cow::Owned(x.iter().zip(&self.start).map(|(a, b)| 0.5 * (a + b)).collect()),
        }
    }

    /// The discrete gradient's correction force −c Δx added to `out`, with
    /// c = (E(x) − E(x_n) + f_int(x_mid)·Δx)/|Δx|² and `f_mid` = f_int(x_mid) (nothing
    /// outside the energy-conserving midpoint, or where Δx = 0).
    fn add_correction(&self, x: &[f64], t: f64, f_mid: &[f64], out: &mut [f64]) {
        let Some(e_start) = self.midpoint else { return };
        let dx: Vec<f64> = x.iter().zip(&self.start).map(|(a, b)| a - b).collect();
        let norm2 = dx.iter().map(|d| d * d).sum::<f64>();
        if norm2 == 0.0 {
            return;
        }
        let (e, _) = self.asm.energy_and_roundoff_at(x, t);
        let work = f_mid.iter().zip(&dx).map(|(f, d)| f * d).sum::<f64>();
        let c = (e - e_start + work) / norm2;
        if c.is_finite() {
            out.iter_mut().zip(&dx).for_each(|(o, d)| *o -= c * d);
        }
    }

    /// s M (x − x̃) into `out`.
    fn inertia(&self, x: &[f64], out: &mut [f64]) {
        let d: Vec<f64> = x.iter().zip(&self.target).map(|(a, b)| a - b).collect();
        self.mass.apply(&d, out);
        out.iter_mut().for_each(|v| *v *= self.scale);
    }
}

impl Problem for Step<'_> {
    fn dofs(&self) -> &DofMap {
        &self.dofs
    }

    fn rest_positions(&self) -> &[f64] {
        &self.start
    }

    fn load_norm(&self) -> f64 {
        self.load_norm
    }

    fn potential(&mut self, x: &[f64], t: f64) -> (f64, f64) {
        let (e, e_roundoff) = self.asm.energy_and_roundoff_at(&self.elastic_point(x), t);
        // 2E(x_mid), whose gradient in x is ∇E(x_mid).
        let (e, e_roundoff) = if self.midpoint.is_some() { (2.0 * e, 2.0 * e_roundoff) } else { (e, e_roundoff) };
        let w = t * x.iter().zip(&self.start).zip(self.f_ext).fold(0.0, |s, ((x, x0), f)| s + f * (x - x0));
        let d: Vec<f64> = x.iter().zip(&self.target).map(|(a, b)| a - b).collect();
        let mut inertia = self.scale * self.mass.kinetic(&d);
        if let Some((c, rate, xv)) = &self.damping {
            let dv: Vec<f64> = x.iter().zip(xv).map(|(a, b)| a - b).collect();
            inertia += rate * half_quadratic(c.as_csmat(), &dv);
        }
        let total = e - w + inertia;
        (total, e_roundoff + ENERGY_ROUNDOFF * (e.abs() + w.abs() + inertia.abs()))
    }

    fn residual(&mut self, x: &[f64], t: f64, out: &mut [f64]) -> Result<(), AssemblyError> {
        self.asm.force_at(&self.elastic_point(x), t, out)?;
        if self.midpoint.is_some() {
            let f_mid = out.to_vec();
            self.add_correction(x, t, &f_mid, out);
        }
        if let Some(load) = self.follower {
            load.add_force(x, t, out);
        }
        let mut inertia = std::mem::take(&mut self.scratch);
        self.inertia(x, &mut inertia);
        for ((o, f), m) in out.iter_mut().zip(self.f_ext).zip(&inertia) {
            *o += t * f - m;
        }
        if let Some((c, rate, xv)) = &self.damping {
            let dv: Vec<f64> = x.iter().zip(xv).map(|(a, b)| a - b).collect();
            let mut cv = vec![0.0; dv.len()];
            crate::amg::spmv(c.as_csmat(), &dv, &mut cv);
            out.iter_mut().zip(&cv).for_each(|(o, v)| *o -= rate * v);
        }
        self.scratch = inertia;
        Ok(())
    }

    fn add_nonconservative(&mut self, x: &[f64], t: f64, out: &mut [f64]) -> bool {
        if let Some(load) = self.follower {
            load.add_force(x, t, out);
        }
        if self.midpoint.is_some() {
            let mut f_mid = vec![0.0; x.len()];
            if self.asm.force_at(&self.elastic_point(x), t, &mut f_mid).is_ok() {
                self.add_correction(x, t, &f_mid, out);
            }
        }
        self.follower.is_some() || self.midpoint.is_some()
    }

    fn is_linear(&self) -> bool {
        // Inertia and damping are quadratic; the midpoint's correction vanishes for a
        // quadratic energy.
        self.follower.is_none() && self.asm.is_linear()
    }

    fn new_tangent(&self) -> StiffnessMatrix {
        self.asm.new_stiffness()
    }

    fn tangent(&mut self, x: &[f64], t: f64, k: &mut StiffnessMatrix) -> Result<(), AssemblyError> {
        if self.midpoint.is_some() {
            // ∂/∂x of ∇E((x + x_n)/2) is ½K(x_mid).
            self.asm.stiffness_at(&self.elastic_point(x), t, k)?;
            k.scale(0.5);
        } else {
            self.asm.stiffness_at(x, t, k)?;
        }
        if let Some(load) = self.follower {
            load.add_load_stiffness(x, t, k)?;
        }
        match self.mass {
            Mass::Consistent(m) => k.add_scaled(m, self.scale),
            Mass::Lumped(d) => k.add_node_diagonal(d, self.scale),
        }
        if let Some((c, rate, _)) = &self.damping {
            k.add_scaled(c, *rate);
        }
        Ok(())
    }

    fn min_jacobian(&self, x: &[f64]) -> (f64, usize) {
        let at_end = self.asm.min_jacobian(x);
        if self.midpoint.is_none() {
            return at_end;
        }
        // The elastic terms live at the midpoint: both must be admissible.
        let at_mid = self.asm.min_jacobian(&self.elastic_point(x));
        if at_mid.0 < at_end.0 || at_mid.0.is_nan() {
            at_mid
        } else {
            at_end
        }
    }
}

/// Steps a motion of the assembler's body with one integrator and a fixed dt.
pub struct TimeStepper<'a> {
    asm: &'a Assembler,
    mass: &'a Mass,
    dofs: &'a DofMap,
    integrator: Integrator,
    dt: f64,
    newton: NewtonOptions,
    /// Rayleigh's C = αM + βK₀ and (α, β), when damped.
    damping: Option<(StiffnessMatrix, [f64; 2])>,
    /// Central differences' largest frequency and stable step.
    stable: Option<StableStep>,
}

impl<'a> TimeStepper<'a> {
    /// A stepper for the body of `asm` with `mass`, the fixes of `dofs` (held at their
    /// prescribed positions unless a step's [`Loads`] move them), `integrator` and step
    /// `dt` (s), each implicit step solved by Newton with `newton`'s options.
    ///
    /// Central differences need a lumped mass, and dt within the stable step 2/ω_max,
    /// ω_max the largest frequency of the free DOFs with the stiffness at rest (estimated
    /// by Lanczos iteration, see [`StableStep`]).
    ///
    /// # Errors
    /// [`SolveError::InvalidMatrix`] for a step that is not positive and finite;
    /// [`SolveError::Unsupported`] for central differences with a consistent mass;
    /// [`SolveError::UnstableTimeStep`] for central differences with dt beyond the stable
    /// step; the assembly's error for the stiffness at rest.
    pub fn new(
        asm: &'a Assembler,
        mass: &'a Mass,
        dofs: &'a DofMap,
        integrator: Integrator,
        dt: f64,
        newton: NewtonOptions,
    ) -> Result<Self, SolveError> {
        if !(dt > 0.0 && dt.is_finite()) {
            return Err(SolveError::InvalidMatrix { reason: format!("time step dt = {dt} must be positive") });
        }
        let mut stepper = TimeStepper { asm, mass, dofs, integrator, dt, newton, damping: None, stable: None };
        if integrator == Integrator::CentralDifference {
            let Mass::Lumped(masses) = mass else {
                return Err(SolveError::Unsupported {
                    reason: "central differences need a lumped mass (a consistent one would need a solve per step)"
                        .into(),
                });
            };
            stepper.stable = Some(StableStep::estimate(asm, dofs, masses, [0.0, 0.0])?);
            stepper.check_stable()?;
        }
        Ok(stepper)
    }

    /// The same stepper with Rayleigh damping C = αM + βK₀ (1/s and s; K₀ the stiffness at
    /// rest), or none for α = β = 0.
    ///
    /// # Errors
    /// [`SolveError::InvalidMatrix`] for a negative or non-finite coefficient; the
    /// assembly's error for the rest stiffness; [`SolveError::UnstableTimeStep`] for
    /// central differences whose damped stable step dt exceeds.
    pub fn with_rayleigh(mut self, alpha: f64, beta: f64) -> Result<Self, SolveError> {
        if !(alpha >= 0.0 && beta >= 0.0 && alpha.is_finite() && beta.is_finite()) {
            return Err(SolveError::InvalidMatrix {
                reason: format!("Rayleigh damping α = {alpha}, β = {beta}: both must be non-negative"),
            });
        }
        if alpha == 0.0 && beta == 0.0 {
            self.damping = None;
            return Ok(self);
        }
        let mut c = self.asm.new_stiffness();
        if beta > 0.0 {
            let mut k0 = self.asm.new_stiffness();
            self.asm.stiffness(self.asm.rest_positions(), &mut k0)?;
            c.add_scaled(&k0, beta);
        }
        match self.mass {
            Mass::Consistent(m) => c.add_scaled(m, alpha),
            Mass::Lumped(d) => c.add_node_diagonal(d, alpha),
        }
        self.damping = Some((c, [alpha, beta]));
        if let Some(stable) = &mut self.stable {
            stable.damp([alpha, beta]);
            self.check_stable()?;
        }
        Ok(self)
    }

    /// Central differences' largest frequency and stable step (`None` for the implicit
    /// integrators, stable at any dt).
    pub fn stable_step(&self) -> Option<&StableStep> {
        self.stable.as_ref()
    }

    fn check_stable(&self) -> Result<(), SolveError> {
        match &self.stable {
            Some(s) if self.dt > s.dt => {
                Err(SolveError::UnstableTimeStep { dt: self.dt, stable_dt: s.dt, omega_max: s.omega_max })
            }
            _ => Ok(()),
        }
    }

    fn damping_matrix(&self) -> Option<&StiffnessMatrix> {
        self.damping.as_ref().map(|(c, _)| c)
    }

    /// The energy Rayleigh damping dissipates over a step from velocities `before` to
    /// `after`: dt · v̄ᵀ C v̄ with v̄ their mean (exact for Newmark on a linear system;
    /// central differences damp with the mid-step velocity, which that mean approximates to
    /// O(dt²)); zero undamped.
    pub fn dissipated(&self, before: &[f64], after: &[f64]) -> f64 {
        let Some(c) = self.damping_matrix() else { return 0.0 };
        let mean: Vec<f64> = before.iter().zip(after).map(|(a, b)| 0.5 * (a + b)).collect();
        2.0 * self.dt * half_quadratic(c.as_csmat(), &mean)
    }

    /// f_ext + f_int(x) + f_follower(x) − C v at `x`, all DOFs.
    fn net_force(&self, x: &[f64], v: &[f64], loads: &Loads) -> Result<Vec<f64>, SolveError> {
        let n = self.asm.num_dofs();
        let mut r = vec![0.0; n];
        self.asm.force(x, &mut r)?;
        r.iter_mut().zip(loads.forces).for_each(|(r, f)| *r += f);
        if let Some(load) = loads.follower {
            load.add_force(x, 1.0, &mut r);
        }
        if let Some(c) = self.damping_matrix() {
            let mut cv = vec![0.0; n];
            crate::amg::spmv(c.as_csmat(), v, &mut cv);
            r.iter_mut().zip(&cv).for_each(|(r, v)| *r -= v);
        }
        Ok(r)
    }

    /// The starting state's accelerations and support forces. Newmark and central
    /// differences start from a₀ = M⁻¹ (f₀ + f_int(x₀) − C v₀) on the free DOFs (zero on
    /// fixed ones), with the lumped mass directly and the consistent one by conjugate
    /// gradients with Jacobi preconditioning (to 1e-13); the other integrators need no a₀. The support forces are
    /// M a₀ − (f₀ + f_int(x₀) − C v₀) on the fixed DOFs.
    ///
    /// # Errors
    /// The assembly's error at an inadmissible x₀; the factorization's.
    pub fn start(&self, state: &mut MotionState, loads: &Loads) -> Result<(), SolveError> {
        let n = self.asm.num_dofs();
        let r = self.net_force(&state.positions, &state.velocities, loads)?;
        let free = self.dofs.free_dofs();
        let mut a = vec![0.0; n];
        if matches!(self.integrator, Integrator::Newmark | Integrator::CentralDifference) {
            match self.mass {
                Mass::Lumped(d) => free.iter().for_each(|&i| a[i] = r[i] / d[i / 3]),
                Mass::Consistent(m) => {
                    // A consistent mass is spectrally equivalent to its diagonal (κ of
                    // D⁻¹M is bounded independently of the mesh, below 10 for these
                    // elements): Jacobi-preconditioned CG solves it in tens of
                    // iterations where a factorization would cost as much as K's.
                    let reduced = tetfem_assembly::ReducedMatrix::new(m, self.dofs);
                    let rhs: Vec<f64> = free.iter().map(|&i| r[i]).collect();
                    let options = crate::CgOptions {
                        rtol: 1e-13,
                        max_iterations: 1000,
                        preconditioner: crate::Preconditioner::Jacobi,
                        ..crate::CgOptions::default()
                    };
                    let mut cg = crate::Pcg::new(reduced.as_csmat(), &options)?;
                    cg.setup(reduced.as_csmat(), 0.0)?;
                    let mut sol = vec![0.0; rhs.len()];
                    let report = cg.solve(reduced.as_csmat(), &rhs, &mut sol)?;
                    if !report.converged {
                        return Err(SolveError::InvalidMatrix {
                            reason: format!(
                                "the mass matrix: conjugate gradients stopped at a relative residual of {:.1e} after \
                                 {} iterations (is every element's density positive?)",
                                report.relative_residual, report.iterations
                            ),
                        });
                    }
                    free.iter().zip(sol).for_each(|(&i, v)| a[i] = v);
                }
            }
        }
        let mut ma = vec![0.0; n];
        self.mass.apply(&a, &mut ma);
        state.support_forces = self.on_fixed(|d| ma[d] - r[d]);
        state.accelerations = a;
        Ok(())
    }

    /// `value(d)` on the fixed DOFs, zero on the free ones.
    fn on_fixed(&self, value: impl Fn(usize) -> f64) -> Vec<f64> {
        (0..self.asm.num_dofs()).map(|d| if self.dofs.is_fixed(d) { value(d) } else { 0.0 }).collect()
    }

    /// The fixed DOFs' positions at a step's end (free ones: rest).
    fn fixed_positions(&self, loads: &Loads) -> Vec<f64> {
        let rest = self.asm.rest_positions();
        let prescribed = loads.prescribed.unwrap_or(self.dofs.prescribed());
        (0..rest.len()).map(|d| if self.dofs.is_fixed(d) { rest[d] + prescribed[d] } else { rest[d] }).collect()
    }

    /// One step from `state` under `loads` at the step's end: Newton on the incremental
    /// potential (or, for central differences, the explicit update), then the
    /// integrator's velocity (and acceleration) update. Returns Newton's solution (for
    /// central differences one converged iterate); `state` advances only when it
    /// converged.
    ///
    /// # Errors
    /// Newton's; for central differences the assembly's error at an inadmissible state.
    pub fn step(
        &self,
        state: &mut MotionState,
        loads: &Loads,
        solver: &mut dyn SymmetricSolver,
    ) -> Result<StaticSolution, SolveError> {
        if self.integrator == Integrator::CentralDifference {
            return self.explicit_step(state, loads);
        }
        let dt = self.dt;
        let (x, v, a) = (&state.positions, &state.velocities, &state.accelerations);
        let bdf2 = self.integrator == Integrator::Bdf2 && state.previous.is_some();
        let (target, scale): (Vec<f64>, f64) = match self.integrator {
            Integrator::Newmark => {
                ((0..x.len()).map(|i| x[i] + dt * v[i] + 0.25 * dt * dt * a[i]).collect(), 4.0 / (dt * dt))
            }
            Integrator::Bdf2 if bdf2 => {
                let (xp, vp) = state.previous.as_ref().expect("checked");
                let target = (0..x.len())
                    .map(|i| (4.0 * x[i] - xp[i]) / 3.0 + 2.0 * dt / 3.0 * (4.0 * v[i] - vp[i]) / 3.0)
                    .collect();
                (target, 9.0 / (4.0 * dt * dt))
            }
            Integrator::EnergyConserving => ((0..x.len()).map(|i| x[i] + dt * v[i]).collect(), 2.0 / (dt * dt)),
            Integrator::BackwardEuler | Integrator::Bdf2 | Integrator::CentralDifference => {
                ((0..x.len()).map(|i| x[i] + dt * v[i]).collect(), 1.0 / (dt * dt))
            }
        };
        // The fixes move to their positions at the step's end: the step's prescribed
        // increments are measured from where it starts.
        let goal = self.fixed_positions(loads);
        let fixed: Vec<(usize, f64)> =
            (0..x.len()).filter(|&d| self.dofs.is_fixed(d)).map(|d| (d, goal[d] - x[d])).collect();
        let dofs = DofMap::new(x.len(), fixed)?;
        let damping = self.damping_matrix().map(|c| {
            let (rate, xv): (f64, Vec<f64>) = match self.integrator {
                Integrator::Newmark => (2.0 / dt, (0..x.len()).map(|i| x[i] + 0.5 * dt * v[i]).collect()),
                Integrator::Bdf2 if bdf2 => {
                    let (xp, _) = state.previous.as_ref().expect("checked");
                    (1.5 / dt, (0..x.len()).map(|i| (4.0 * x[i] - xp[i]) / 3.0).collect())
                }
                // C v_mid with v_mid = (x − x_n)/dt.
                Integrator::BackwardEuler
                | Integrator::Bdf2
                | Integrator::CentralDifference
                | Integrator::EnergyConserving => (1.0 / dt, x.clone()),
            };
            (c, rate, xv)
        });
        let mut problem = Step {
            asm: self.asm,
            dofs,
            mass: self.mass,
            start: x.clone(),
            target,
            scale,
            f_ext: loads.forces,
            follower: loads.follower,
            load_norm: 0.0,
            scratch: vec![0.0; x.len()],
            damping,
            midpoint: (self.integrator == Integrator::EnergyConserving).then(|| self.asm.energy(x)),
        };
        // Newton's tolerance is relative to the step's own out-of-balance force at its
        // start (inertia included), not the load alone, which may be zero (free vibration).
        let mut r0 = vec![0.0; x.len()];
        problem.residual(&problem.start.clone(), 1.0, &mut r0)?;
        let free = problem.dofs.free_dofs();
        let norm = |v: &[f64]| free.iter().map(|&d| v[d] * v[d]).sum::<f64>().sqrt();
        problem.load_norm = norm(&r0).max(norm(loads.forces)).max(f64::MIN_POSITIVE);
        let solution = newton(&mut problem, solver, &self.newton)?;
        if !solution.status.is_converged() {
            return Ok(solution);
        }
        let xn = &solution.positions;
        // The supports hold what the step's equation leaves over on the fixed DOFs.
        let mut r = vec![0.0; xn.len()];
        problem.residual(xn, 1.0, &mut r)?;
        state.support_forces = self.on_fixed(|d| -r[d]);
        let (xo, vo) = (std::mem::take(&mut state.positions), std::mem::take(&mut state.velocities));
        match self.integrator {
            Integrator::Newmark => {
                let an: Vec<f64> = (0..xn.len()).map(|i| scale * (xn[i] - problem.target[i])).collect();
                state.velocities = (0..xn.len()).map(|i| vo[i] + 0.5 * dt * (state.accelerations[i] + an[i])).collect();
                state.accelerations = an;
            }
            Integrator::Bdf2 if bdf2 => {
                let (xp, _) = state.previous.as_ref().expect("checked");
                state.velocities = (0..xn.len()).map(|i| (3.0 * xn[i] - 4.0 * xo[i] + xp[i]) / (2.0 * dt)).collect();
            }
            Integrator::EnergyConserving => {
                state.velocities = (0..xn.len()).map(|i| 2.0 * (xn[i] - xo[i]) / dt - vo[i]).collect();
            }
            Integrator::BackwardEuler | Integrator::Bdf2 | Integrator::CentralDifference => {
                state.velocities = (0..xn.len()).map(|i| (xn[i] - xo[i]) / dt).collect();
            }
        }
        if self.integrator == Integrator::Bdf2 {
            state.previous = Some((xo, vo));
        }
        state.positions = xn.clone();
        state.time += dt;
        Ok(solution)
    }
}

/// A linear solver that factors a matrix only when its values change: a linear scene with
/// a constant dt has the same step matrix K + sM at every step, which is then analyzed and
/// factored once for the whole motion. The values are compared bit for bit with the last
/// factored ones (O(nnz), next to a factorization's cost), so a changed matrix is never
/// solved with a stale factor.
pub struct FactorReuse {
    inner: Box<dyn SymmetricSolver>,
    /// The indptr/indices the symbolic analysis was made for.
    analyzed: Option<(Vec<usize>, Vec<usize>)>,
    /// The values and shift of the current factor.
    factored: Option<(Vec<f64>, f64)>,
    factorizations: usize,
    reuses: usize,
}

impl FactorReuse {
    /// `inner`, factoring only what it has not factored already.
    pub fn new(inner: Box<dyn SymmetricSolver>) -> Self {
        FactorReuse { inner, analyzed: None, factored: None, factorizations: 0, reuses: 0 }
    }

    /// Factorizations made, and factorizations saved by reusing the last one.
    pub fn counts(&self) -> (usize, usize) {
        (self.factorizations, self.reuses)
    }
}

impl SymmetricSolver for FactorReuse {
    fn analyze(&mut self, a: &sprs::CsMat<f64>) -> Result<(), SolveError> {
        let indptr = a.indptr();
        let (indptr, indices) = (indptr.raw_storage(), a.indices());
        if self.analyzed.as_ref().is_some_and(|(p, i)| p.as_slice() == indptr && i.as_slice() == indices) {
            return Ok(());
        }
        self.inner.analyze(a)?;
        self.analyzed = Some((indptr.to_vec(), indices.to_vec()));
        self.factored = None;
        Ok(())
    }

    fn factor(&mut self, a: &sprs::CsMat<f64>, shift: f64) -> Result<(), SolveError> {
        let same = self
            .factored
            .as_ref()
            .is_some_and(|(values, s)| s.to_bits() == shift.to_bits() && bitwise_equal(values, a.data()));
        if same {
            self.reuses += 1;
            return Ok(());
        }
        self.factored = None;
        self.inner.factor(a, shift)?;
        self.factorizations += 1;
        self.factored = Some((a.data().to_vec(), shift));
        Ok(())
    }

    fn solve(&mut self, a: &sprs::CsMat<f64>, rhs: &mut [f64]) -> Result<crate::SolveReport, SolveError> {
        self.inner.solve(a, rhs)
    }

    fn set_forcing(&mut self, rtol: Option<f64>) {
        self.inner.set_forcing(rtol)
    }

    fn factor_indefinite(&mut self, a: &sprs::CsMat<f64>, shift: f64) -> Result<crate::Inertia, SolveError> {
        self.factored = None;
        self.inner.factor_indefinite(a, shift)
    }

    fn inertia(&mut self, a: &sprs::CsMat<f64>) -> Option<Result<crate::Inertia, SolveError>> {
        // It may refactor.
        self.factored = None;
        self.inner.inertia(a)
    }

    fn uses_near_null_space(&self) -> bool {
        self.inner.uses_near_null_space()
    }

    fn set_near_null_space(&mut self, near_null: crate::NearNullSpace) {
        self.inner.set_near_null_space(near_null)
    }

    fn takes_nonsymmetric(&self) -> bool {
        self.inner.takes_nonsymmetric()
    }

    fn info(&self) -> crate::SolverInfo {
        self.inner.info()
    }
}

/// Whether two value arrays hold the same bits.
fn bitwise_equal(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
}
