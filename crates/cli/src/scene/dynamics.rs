//! `[dynamics]`: a motion instead of an equilibrium.

use super::{one_choice, one_choice_opt, Choices};
use serde::{Deserialize, Serialize};

/// `[dynamics]`: time stepping from the rest state (or an initial velocity) under the
/// scene's loads, each constant, ramped or following its own history in time.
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
    /// Consistent or lumped mass (default consistent; lumped for central differences).
    #[serde(default, deserialize_with = "one_choice_opt")]
    pub mass: Option<MassKind>,
    /// Write the state every this many steps (the first and last always).
    #[serde(default = "one")]
    pub output_every: usize,
    /// The initial velocity, m/s: one for every free node, or one per selection.
    #[serde(default)]
    pub initial_velocity: Option<InitialVelocity>,
    /// Rayleigh damping C = αM + βK₀: `[α (1/s), β (s)]`, K₀ the stiffness at rest.
    #[serde(default)]
    pub rayleigh: Option<[f64; 2]>,
    /// The loads rise linearly from zero to their full value over this time, s, then stay
    /// (default: applied in full from the start, a sudden load).
    #[serde(default)]
    pub load_ramp: Option<f64>,
    /// Save the motion's state every this many steps, so that `tetfem run --resume`
    /// continues a stopped run from the last one (default: no checkpoints).
    #[serde(default)]
    pub checkpoint_every: Option<usize>,
}

/// `initial_velocity`: `[vx, vy, vz]` for every free node, or a list of
/// `{ selection = "...", velocity = [vx, vy, vz] }` (later entries win where selections
/// overlap; nodes in none start at rest).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(untagged)]
pub enum InitialVelocity {
    /// The same velocity everywhere.
    Uniform([f64; 3]),
    /// A velocity per node selection.
    PerSelection(Vec<SelectionVelocity>),
}

/// One selection's initial velocity.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SelectionVelocity {
    /// The node selection.
    pub selection: String,
    /// Its velocity, m/s.
    pub velocity: [f64; 3],
}

/// A factor of time for one load or fix: a linear ramp to 1 over `ramp` seconds, or a
/// piecewise-linear `history` of `[time, factor]` points (constant before the first and
/// after the last).
pub fn time_factor(ramp: Option<f64>, history: Option<&[[f64; 2]]>, t: f64) -> Option<f64> {
    if let Some(h) = history.filter(|h| !h.is_empty()) {
        let last = h[h.len() - 1];
        if t <= h[0][0] {
            return Some(h[0][1]);
        }
        if t >= last[0] {
            return Some(last[1]);
        }
        let i = h.partition_point(|p| p[0] <= t);
        let ([t0, f0], [t1, f1]) = (h[i - 1], h[i]);
        return Some(f0 + (f1 - f0) * (t - t0) / (t1 - t0));
    }
    ramp.map(|r| (t / r).clamp(0.0, 1.0))
}

fn one() -> usize {
    1
}

impl DynamicsSpec {
    /// The number of steps: duration / dt, rounded.
    pub fn steps(&self) -> usize {
        (self.duration / self.dt).round().max(1.0) as usize
    }

    /// The mass: as given, or lumped for central differences (which need it) and
    /// consistent otherwise.
    pub fn mass_kind(&self) -> MassKind {
        self.mass.unwrap_or(match self.integrator {
            IntegratorKind::CentralDifference => MassKind::Lumped,
            _ => MassKind::Consistent,
        })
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
    /// Explicit central differences with a lumped mass: no solve, dt below the stable step.
    CentralDifference,
    /// The midpoint rule with a discrete gradient: keeps an elastic motion's energy, nonlinear
    /// too.
    EnergyConserving,
}

impl IntegratorKind {
    /// The solver's integrator.
    pub fn to_solve(self) -> tetfem_solve::Integrator {
        match self {
            IntegratorKind::BackwardEuler => tetfem_solve::Integrator::BackwardEuler,
            IntegratorKind::Newmark => tetfem_solve::Integrator::Newmark,
            IntegratorKind::Bdf2 => tetfem_solve::Integrator::Bdf2,
            IntegratorKind::CentralDifference => tetfem_solve::Integrator::CentralDifference,
            IntegratorKind::EnergyConserving => tetfem_solve::Integrator::EnergyConserving,
        }
    }
}

impl Choices for IntegratorKind {
    const CHOICES: &'static str =
        "\"backward_euler\", \"newmark\", \"bdf2\", \"energy_conserving\" or \"central_difference\"";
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

#[cfg(test)]
mod tests {
    use super::time_factor;

    /// A ramp rises linearly and stays; a history interpolates between its points and holds
    /// its end values outside them; neither is no factor (the default applies).
    #[test]
    fn time_factors_interpolate_and_hold() {
        assert_eq!(time_factor(Some(0.1), None, 0.05), Some(0.5));
        assert_eq!(time_factor(Some(0.1), None, 0.2), Some(1.0));
        assert_eq!(time_factor(Some(0.1), None, -1.0), Some(0.0));
        let h = [[0.1, 0.0], [0.2, 2.0], [0.4, -1.0]];
        assert_eq!(time_factor(None, Some(&h), 0.0), Some(0.0));
        assert!((time_factor(None, Some(&h), 0.15).unwrap() - 1.0).abs() < 1e-15);
        assert!((time_factor(None, Some(&h), 0.3).unwrap() - 0.5).abs() < 1e-15);
        assert_eq!(time_factor(None, Some(&h), 0.2), Some(2.0));
        assert_eq!(time_factor(None, Some(&h), 9.0), Some(-1.0));
        assert_eq!(time_factor(None, None, 0.3), None);
    }
}
