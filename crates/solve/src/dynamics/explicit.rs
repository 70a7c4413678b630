//! Explicit central differences and their stable step.
//!
//! Velocity Verlet, the central difference written with whole-step velocities:
//! v_{n+½} = v_n + dt/2 a_n, x_{n+1} = x_n + dt v_{n+½},
//! a_{n+1} = M⁻¹ (f(t_{n+1}) + f_int(x_{n+1}) − C v_{n+½}), v_{n+1} = v_{n+½} + dt/2 a_{n+1}.
//! Damping takes the mid-step velocity, which keeps the update explicit. For a mode of
//! frequency ω and damping ratio ξ the amplification matrix has determinant 1 − 2ξω dt and
//! trace 2 − ω²dt² − 2ξω dt, so the scheme is stable exactly for
//! ω dt ≤ 2 (√(1 + ξ²) − ξ): 2/ω undamped. Rayleigh damping keeps the undamped modes, and
//! the bound is tightest for the highest one, so ω_max alone sets the stable step.

use super::{Integrator, Loads, Mass, MotionState, TimeStepper};
use crate::outcome::{Failure, LinearSolveStats, StaticSolution, Status, Timings};
use crate::{SolveError, SolverInfo};
use tetfem_assembly::{Assembler, DofMap, ReducedMatrix};

/// The largest frequency of a body with a lumped mass and the time step central
/// differences are stable at.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct StableStep {
    /// ω_max = √λ_max(M⁻¹K₀) over the free DOFs, rad/s, K₀ the stiffness at rest.
    pub omega_max: f64,
    /// The damping ratio of that mode, α/(2ω_max) + βω_max/2.
    pub damping_ratio: f64,
    /// The largest stable step, 2/ω_max (√(1 + ξ²) − ξ), s.
    pub dt: f64,
    /// Lanczos iterations the estimate took.
    pub lanczos_iterations: usize,
}

/// Relative accuracy of the Lanczos estimate of λ_max: its residual bound.
const LANCZOS_RTOL: f64 = 1e-9;
/// Lanczos iterations at most (the largest eigenvalue of an FE stiffness converges in
/// tens: it is well separated relative to the spectrum's width).
const LANCZOS_MAX: usize = 400;

impl StableStep {
    /// λ_max of M^(−½) K₀ M^(−½) on the free DOFs by Lanczos iteration (without
    /// reorthogonalization: the largest Ritz value converges to λ_max from below, and lost
    /// orthogonality only repeats it), to a residual bound of 1e-9 of it; the estimate is
    /// the Ritz value plus that bound. The start vector is fixed, so the estimate is too.
    ///
    /// # Errors
    /// The assembly's error for the stiffness at rest; [`SolveError::InvalidMatrix`] for a
    /// non-positive mass on a free DOF.
    pub(super) fn estimate(
        asm: &Assembler,
        dofs: &DofMap,
        masses: &[f64],
        rayleigh: [f64; 2],
    ) -> Result<StableStep, SolveError> {
        let mut k = asm.new_stiffness();
        asm.stiffness(asm.rest_positions(), &mut k)?;
        let reduced = ReducedMatrix::new(&k, dofs);
        let free = dofs.free_dofs();
        let scale: Vec<f64> = free.iter().map(|&d| masses[d / 3]).map(|m| 1.0 / m.sqrt()).collect();
        if let Some(i) = scale.iter().position(|s| !s.is_finite() || *s <= 0.0) {
            return Err(SolveError::InvalidMatrix {
                reason: format!(
                    "node {} has mass {}: central differences need positive masses",
                    free[i] / 3,
                    masses[free[i] / 3]
                ),
            });
        }
        let n = free.len();
        let apply = |q: &[f64], out: &mut [f64]| {
            let sq: Vec<f64> = q.iter().zip(&scale).map(|(a, s)| a * s).collect();
            crate::amg::spmv(reduced.as_csmat(), &sq, out);
            out.iter_mut().zip(&scale).for_each(|(o, s)| *o *= s);
        };
        let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).fold(0.0, |s, (x, y)| s + x * y);
        // A fixed start with weight in every DOF, not aligned with any mode of a regular mesh.
        let mut q: Vec<f64> = (0..n).map(|i| 1.0 + 0.5 * ((i as f64) * 0.618_034).fract()).collect();
        let norm = dot(&q, &q).sqrt();
        q.iter_mut().for_each(|v| *v /= norm);
        let mut q_prev = vec![0.0; n];
        let (mut alphas, mut betas) = (Vec::new(), Vec::new());
        let mut w = vec![0.0; n];
        let mut beta_prev = 0.0;
        let mut estimate = 0.0;
        let mut iterations = 0;
        for k in 1..=LANCZOS_MAX.min(n) {
            iterations = k;
            apply(&q, &mut w);
            let alpha = dot(&q, &w);
            for i in 0..n {
                w[i] -= alpha * q[i] + beta_prev * q_prev[i];
            }
            let beta = dot(&w, &w).sqrt();
            alphas.push(alpha);
            let (theta, last) = largest_ritz(&alphas, &betas);
            let bound = beta * last.abs();
            estimate = theta + bound;
            if bound <= LANCZOS_RTOL * theta || beta <= f64::EPSILON * theta {
                break;
            }
            betas.push(beta);
            for i in 0..n {
                q_prev[i] = q[i];
                q[i] = w[i] / beta;
            }
            beta_prev = beta;
        }
        let mut stable =
            StableStep { omega_max: estimate.sqrt(), damping_ratio: 0.0, dt: 0.0, lanczos_iterations: iterations };
        stable.damp(rayleigh);
        Ok(stable)
    }

    /// The stable step with Rayleigh damping `[α, β]`.
    pub(super) fn damp(&mut self, [alpha, beta]: [f64; 2]) {
        let w = self.omega_max;
        self.damping_ratio = alpha / (2.0 * w) + beta * w / 2.0;
        let xi = self.damping_ratio;
        self.dt = 2.0 / w * ((1.0 + xi * xi).sqrt() - xi);
    }
}

/// The largest eigenvalue of the symmetric tridiagonal matrix with diagonal `alphas` and
/// off-diagonal `betas`, and the last component of its unit eigenvector.
fn largest_ritz(alphas: &[f64], betas: &[f64]) -> (f64, f64) {
    let k = alphas.len();
    let t = nalgebra::DMatrix::from_fn(k, k, |i, j| {
        if i == j {
            alphas[i]
        } else if i + 1 == j {
            betas[i]
        } else if j + 1 == i {
            betas[j]
        } else {
            0.0
        }
    });
    let eigen = nalgebra::SymmetricEigen::new(t);
    let (i, theta) = eigen.eigenvalues.iter().copied().enumerate().fold((0, f64::NEG_INFINITY), |best, (i, v)| {
        if v > best.1 {
            (i, v)
        } else {
            best
        }
    });
    (theta, eigen.eigenvectors[(k - 1, i)])
}

impl TimeStepper<'_> {
    /// One central-difference step (see the module docs); fixed DOFs move to their
    /// positions at the step's end.
    pub(super) fn explicit_step(&self, state: &mut MotionState, loads: &Loads) -> Result<StaticSolution, SolveError> {
        debug_assert_eq!(self.integrator, Integrator::CentralDifference);
        let Mass::Lumped(m) = self.mass else {
            return Err(SolveError::Unsupported { reason: "central differences need a lumped mass".into() });
        };
        let clock = std::time::Instant::now();
        let dt = self.dt;
        let goal = self.fixed_positions(loads);
        let n = state.positions.len();
        let (x, v, a) = (&state.positions, &state.velocities, &state.accelerations);
        let mut half: Vec<f64> = (0..n).map(|i| v[i] + 0.5 * dt * a[i]).collect();
        let mut xn: Vec<f64> = (0..n).map(|i| x[i] + dt * half[i]).collect();
        for d in (0..n).filter(|&d| self.dofs.is_fixed(d)) {
            xn[d] = goal[d];
            half[d] = (goal[d] - x[d]) / dt;
        }
        if xn.iter().any(|p| !p.is_finite()) {
            let failure = Failure::NonFinite { load_step: 1, iteration: 1 };
            return Ok(explicit_solution(xn, Status::NotConverged(failure)));
        }
        let (j, element) = self.asm.min_jacobian(&xn);
        if j.is_nan() || j <= 0.0 {
            let failure = Failure::InadmissibleState { load_step: 1, element, j };
            return Ok(explicit_solution(xn, Status::NotConverged(failure)));
        }
        let r = self.net_force(&xn, &half, loads)?;
        let mut an = vec![0.0; n];
        for &d in self.dofs.free_dofs() {
            an[d] = r[d] / m[d / 3];
        }
        let vn: Vec<f64> = (0..n).map(|i| half[i] + 0.5 * dt * an[i]).collect();
        state.support_forces = self.on_fixed(|d| -r[d]);
        state.positions = xn.clone();
        state.velocities = vn;
        state.accelerations = an;
        state.time += dt;
        let mut solution = explicit_solution(xn, Status::Converged);
        solution.timings.residual = clock.elapsed().as_secs_f64();
        Ok(solution)
    }
}

/// An explicit step's outcome as a [`StaticSolution`]: `positions` with `status`, no
/// Newton iterations, a residual of 0 (no equation is left unsolved) or NaN where the step
/// failed.
fn explicit_solution(positions: Vec<f64>, status: Status) -> StaticSolution {
    let converged = status.is_converged();
    StaticSolution {
        positions,
        status,
        iterations: Vec::new(),
        residual: if converged { 0.0 } else { f64::NAN },
        timings: Timings::default(),
        newton_iterations: 0,
        solver: explicit_info(),
        linear: LinearSolveStats::default(),
        load_factor: if converged { 1.0 } else { 0.0 },
        steps: Vec::new(),
    }
}

/// The "solver" of an explicit step: the lumped mass' diagonal.
fn explicit_info() -> SolverInfo {
    SolverInfo { name: "explicit".into(), ordering: None, stored_values: 0 }
}
