//! `[dynamics]`: a motion instead of an equilibrium.

use super::{one_choice, Choices};
use serde::{Deserialize, Serialize};

/// `[dynamics]`: implicit time stepping from the rest state (or an initial velocity) under
/// the scene's loads, held constant in time.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DynamicsSpec {
    /// The integrator.
    #[serde(default, deserialize_with = "one_choice")]
    pub integrator: IntegratorKind,
    /// The time step, s.
    pub dt: f64,
    /// The simulated time, s (rounded to a whole number of steps).
    pub duration: f64,
    /// Consistent or lumped mass.
    #[serde(default, deserialize_with = "one_choice")]
    pub mass: MassKind,
    /// Write the state every this many steps (the first and last always).
    #[serde(default = "one")]
    pub output_every: usize,
    /// A uniform initial velocity of every free node, m/s.
    #[serde(default)]
    pub initial_velocity: Option<[f64; 3]>,
    /// Rayleigh damping C = αM + βK₀: `[α (1/s), β (s)]`, K₀ the stiffness at rest.
    #[serde(default)]
    pub rayleigh: Option<[f64; 2]>,
    /// The loads rise linearly from zero to their full value over this time, s, then stay
    /// (default: applied in full from the start, a sudden load).
    #[serde(default)]
    pub load_ramp: Option<f64>,
}

fn one() -> usize {
    1
}

impl DynamicsSpec {
    /// The number of steps: duration / dt, rounded.
    pub fn steps(&self) -> usize {
        (self.duration / self.dt).round().max(1.0) as usize
    }

    /// The fraction of the loads applied at time `t`.
    pub fn load_factor(&self, t: f64) -> f64 {
        self.load_ramp.map_or(1.0, |ramp| (t / ramp).clamp(0.0, 1.0))
    }
}

/// The `integrator` key.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum IntegratorKind {
    /// Backward Euler: first order, damps.
    BackwardEuler,
    /// Newmark's average acceleration: second order, keeps a linear system's energy.
    #[default]
    Newmark,
    /// BDF2: second order, damps a little.
    Bdf2,
}

impl IntegratorKind {
    /// The solver's integrator.
    pub fn to_solve(self) -> tetfem_solve::Integrator {
        match self {
            IntegratorKind::BackwardEuler => tetfem_solve::Integrator::BackwardEuler,
            IntegratorKind::Newmark => tetfem_solve::Integrator::Newmark,
            IntegratorKind::Bdf2 => tetfem_solve::Integrator::Bdf2,
        }
    }
}

impl Choices for IntegratorKind {
    const CHOICES: &'static str = "\"backward_euler\", \"newmark\" or \"bdf2\"";
}

/// The `mass` key.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MassKind {
    /// The consistent mass matrix.
    #[default]
    Consistent,
    /// Lumped: row sums (4-node tets), HRZ (10-node tets).
    Lumped,
}

impl Choices for MassKind {
    const CHOICES: &'static str = "\"consistent\" or \"lumped\"";
}
