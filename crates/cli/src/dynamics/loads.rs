//! The scene's loads and prescribed displacements at a time: each `[[load]]` and
//! `[[fix]]` with its own `ramp` or `history`, or `[dynamics] load_ramp`, or constant.

use crate::model::Setup;
use crate::scene::{time_factor, AnalysisModel, DynamicsSpec, Scene};
use tetfem_assembly::{Assembler, FollowerPressure};

/// A factor of time: a ramp, a history, or the default.
#[derive(Debug, Clone)]
enum Factor {
    /// `[dynamics] load_ramp` (or constant): the loads without their own.
    Default,
    /// The load's or fix's own.
    Own(Option<f64>, Option<Vec<[f64; 2]>>),
}

/// Loads and fixes over time.
pub struct TimeLoads {
    /// Each load's dead part (node forces, tractions, gravity; a linear analysis' pressure
    /// on the reference faces), all DOFs, and its factor.
    dead: Vec<(Vec<f64>, Factor)>,
    /// A nonlinear analysis' pressure surfaces (following the faces) and their factors.
    followers: Vec<(FollowerPressure, Factor)>,
    /// Per fixed DOF, the fix whose history moves it (the first fix naming it), when any
    /// fix has one.
    fix_factors: Option<(Vec<Option<usize>>, Vec<Factor>)>,
    /// The full prescribed displacements.
    prescribed: Vec<f64>,
    load_ramp: Option<f64>,
}

impl Factor {
    fn at(&self, load_ramp: Option<f64>, t: f64) -> f64 {
        match self {
            Factor::Default => time_factor(load_ramp, None, t).unwrap_or(1.0),
            Factor::Own(ramp, history) => time_factor(*ramp, history.as_deref(), t).unwrap_or(1.0),
        }
    }
}

fn own(ramp: Option<f64>, history: &Option<Vec<[f64; 2]>>) -> Factor {
    if ramp.is_none() && history.is_none() {
        Factor::Default
    } else {
        Factor::Own(ramp, history.clone())
    }
}

impl TimeLoads {
    /// The loads of `scene` on the assembler `asm` of `analysis`.
    pub fn new(scene: &Scene, spec: &DynamicsSpec, setup: &Setup, asm: &Assembler, analysis: AnalysisModel) -> Self {
        let n = asm.num_dofs();
        let mut dead = Vec::new();
        let mut followers = Vec::new();
        for (part, l) in setup.load_parts.iter().zip(&scene.load) {
            let factor = own(l.ramp, &l.history);
            let mut f = vec![0.0; n];
            for &(d, v) in &part.forces {
                f[d] += v;
            }
            if let Some(b) = part.body_force {
                let (density, g) = &setup.body_forces[b];
                tetfem_assembly::body_force_load(asm, density, *g, &mut f);
            }
            if let Some(p) = part.pressure {
                let (faces, pressure) = &setup.pressures.surfaces()[p];
                let mut one = FollowerPressure::new();
                one.push(faces.clone(), *pressure);
                match analysis {
                    // A linear analysis' pressure acts on the reference faces.
                    AnalysisModel::Linear => one.add_force(asm.rest_positions(), 1.0, &mut f),
                    AnalysisModel::Nonlinear => followers.push((one, factor.clone())),
                }
            }
            dead.push((f, factor));
        }
        let fix_factors = scene.fix.iter().any(|f| f.ramp.is_some() || f.history.is_some()).then(|| {
            let mut of_dof = vec![None; n];
            for (i, (_, dofs)) in setup.fixes.iter().enumerate() {
                for &d in dofs {
                    of_dof[d].get_or_insert(i);
                }
            }
            (of_dof, scene.fix.iter().map(|f| own(f.ramp, &f.history)).collect())
        });
        TimeLoads {
            dead,
            followers,
            fix_factors,
            prescribed: setup.dofs.prescribed().to_vec(),
            load_ramp: spec.load_ramp,
        }
    }

    /// The dead loads at time `t`, all DOFs.
    pub fn forces(&self, t: f64) -> Vec<f64> {
        let mut f = vec![0.0; self.prescribed.len()];
        for (part, factor) in &self.dead {
            let s = factor.at(self.load_ramp, t);
            if s != 0.0 {
                f.iter_mut().zip(part).for_each(|(f, p)| *f += s * p);
            }
        }
        f
    }

    /// The pressures that follow the faces at time `t`, if any.
    pub fn follower(&self, t: f64) -> Option<FollowerPressure> {
        if self.followers.is_empty() {
            return None;
        }
        let mut all = FollowerPressure::new();
        for (p, factor) in &self.followers {
            for (faces, pressure) in p.surfaces() {
                all.push(faces.clone(), pressure * factor.at(self.load_ramp, t));
            }
        }
        Some(all)
    }

    /// The fixed DOFs' displacements at time `t`, when a fix moves in time (`None`: the
    /// fixes hold their displacements throughout).
    pub fn prescribed(&self, t: f64) -> Option<Vec<f64>> {
        let (of_dof, factors) = self.fix_factors.as_ref()?;
        let at: Vec<f64> = factors.iter().map(|f| f.at(None, t)).collect();
        Some(self.prescribed.iter().zip(of_dof).map(|(u, fix)| fix.map_or(*u, |i| u * at[i])).collect())
    }
}
