//! `solver = "petsc"`: the run on the processes of `mpirun -n N tetfem run`.
//!
//! MPI is initialized once per process, so the PETSc session is process state: [`start`]
//! initializes it when the scene asks for PETSc (before anything else of the run, so
//! that every process knows its rank from the start), [`solve`] uses it, [`finish`]
//! finalizes it. Rank 0 runs the whole pipeline and writes every file; the other ranks
//! build the same model quietly, take their part in the solve, and write nothing.
//!
//! Only a run that reaches its end finalizes (every process gets there together). A
//! process that fails returns its error without finalizing, on purpose: it exits
//! non-zero, and `mpirun` then ends the others, which would otherwise wait forever in
//! their next collective.

use crate::scene::{Scene, SolverKind};
use anyhow::Result;

/// The processes of this run, when it is distributed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Ranks {
    /// This process's rank.
    pub rank: usize,
    /// Number of processes.
    pub size: usize,
}

/// Whether `scene` solves with PETSc (then MPI must be started before the run).
pub fn wanted(scene: &Scene) -> bool {
    scene.analysis.solver == SolverKind::Petsc
}

#[cfg(feature = "petsc")]
pub use with_petsc::{finish, solve, start, summary};

#[cfg(not(feature = "petsc"))]
pub use without_petsc::{finish, solve, start, summary};

#[cfg(not(feature = "petsc"))]
mod without_petsc {
    use super::Ranks;
    use crate::scene::Scene;
    use anyhow::{bail, Result};

    const REBUILD: &str = "solver = \"petsc\" needs a tetfem built with PETSc: install PETSc and Open MPI \
        (Debian: apt-get install petsc-dev) and build with `cargo build --release -p tetfem-cli --features petsc`";

    /// Refuses a scene that asks for PETSc: this tetfem has none.
    pub fn start(scene: &Scene) -> Result<Option<Ranks>> {
        if super::wanted(scene) {
            bail!("{REBUILD}");
        }
        Ok(None)
    }

    /// Never reached: [`start`] refused the scene.
    pub fn solve(
        _: &Scene,
        _: &crate::run::Model,
        _: &crate::run::Elements,
        _: crate::scene::AnalysisModel,
        _: &tetfem_solve::StaticOptions,
        _: &mut dyn FnMut(&tetfem_solve::PathPoint, &[f64]),
    ) -> Result<tetfem_solve::StaticSolution> {
        bail!("{REBUILD}")
    }

    /// No distributed run: nothing to report.
    pub fn summary() -> Option<serde_json::Value> {
        None
    }

    /// Nothing to finalize.
    pub fn finish() {}
}

#[cfg(feature = "petsc")]
mod with_petsc {
    use super::Ranks;
    use crate::run::{Elements, Model};
    use crate::scene::{AnalysisModel, ControlKind, Scene};
    use anyhow::{bail, Context, Result};
    use std::sync::Mutex;
    use tetfem_petsc::{Exchange, PartProblem, Partition, PetscOptions, PetscSession, PetscSolver};
    use tetfem_solve::{FollowerLoad, PathPoint, StaticOptions, StaticSolution};

    /// The session, and what the last solve's partition looked like.
    struct State {
        session: PetscSession,
        summary: Option<serde_json::Value>,
    }

    static STATE: Mutex<Option<State>> = Mutex::new(None);

    /// Initializes PETSc and MPI when `scene` asks for PETSc; this process's rank.
    pub fn start(scene: &Scene) -> Result<Option<Ranks>> {
        if !super::wanted(scene) {
            return Ok(None);
        }
        if scene.dynamics.is_some() {
            bail!("solver = \"petsc\" solves static scenes; time stepping over PETSc is not built yet (use the direct or multigrid solver)");
        }
        if scene.analysis.control == ControlKind::ArcLength || scene.analysis.stability {
            bail!(
                "arc-length continuation and stability counts need the direct solver's LDLᵀ factorization, which \
                 PETSc's CG does not give: use solver = \"direct\""
            );
        }
        let session = PetscSession::initialize().context("starting PETSc and MPI")?;
        session.insert_options(&scene.analysis.petsc_options).context("[analysis] petsc_options")?;
        let ranks = Ranks { rank: session.world().rank(), size: session.world().size() };
        *STATE.lock().expect("no panic holds the PETSc state") = Some(State { session, summary: None });
        Ok(Some(ranks))
    }

    /// Solves `analysis` over every process: its part of the elements, its rows of the
    /// tangent, PETSc's KSP.
    pub fn solve(
        scene: &Scene,
        model: &Model,
        elements: &Elements,
        analysis: AnalysisModel,
        options: &StaticOptions,
        observe: &mut dyn FnMut(&PathPoint, &[f64]),
    ) -> Result<StaticSolution> {
        let mut state = STATE.lock().expect("no panic holds the PETSc state");
        let Some(State { session, summary }) = state.as_mut() else {
            bail!("solver = \"petsc\" runs through `tetfem run` (or `mpirun -n N tetfem run`)");
        };
        let world = session.world();
        let setup = &model.setup;
        let Elements { asm, f_dead, .. } = elements;
        let start = std::time::Instant::now();
        let partition = Partition::new(asm, world.size())?;
        let stats = partition.stats(asm);
        let partition_time = start.elapsed().as_secs_f64();
        let petsc = PetscOptions {
            rtol: scene.analysis.cg_rtol,
            max_iterations: scene.analysis.cg_max_iterations,
            ..PetscOptions::default()
        };
        let mut solver = PetscSolver::new(world, &partition, &setup.dofs, asm.rest_positions(), petsc)?;
        let solution = match analysis {
            AnalysisModel::Linear => {
                let f = crate::run::linear_load(elements, setup);
                let mut part = PartProblem::new(asm, &partition, world, &setup.dofs, &f)?;
                tetfem_solve::linear_solve(&mut part, &mut solver, options.rtol)
            }
            AnalysisModel::Nonlinear => {
                let mut part = PartProblem::new(asm, &partition, world, &setup.dofs, f_dead)?;
                if !setup.pressures.is_empty() {
                    part = part.with_follower(&setup.pressures as &dyn FollowerLoad);
                }
                tetfem_solve::newton_observed(&mut part, &mut solver, &options.newton(), observe)
            }
        }?;
        *summary = Some(serde_json::json!({
            "ranks": world.size(),
            "partition_s": partition_time,
            "elements_per_rank": stats.elements,
            "ghost_elements_per_rank": stats.ghost_elements,
            "nodes_per_rank": stats.nodes,
            "petsc_options": scene.analysis.petsc_options,
            "note": "times are rank 0's; the mesh, the model and the output are replicated on every rank",
        }));
        Ok(solution)
    }

    /// The last distributed solve's ranks and partition, for `summary.json`.
    pub fn summary() -> Option<serde_json::Value> {
        STATE.lock().ok()?.as_ref()?.summary.clone()
    }

    /// Finalizes PETSc and MPI (a no-op when they were not started).
    pub fn finish() {
        if let Ok(mut state) = STATE.lock() {
            state.take();
        }
    }
}

/// Starts MPI when `scene` asks for PETSc, before the run takes its output folder. On a
/// rank other than 0 runs the whole [`work`] and gives its exit code; on rank 0 (and
/// without PETSc) `None`: the caller runs the scene.
pub fn enter(
    scene: &Scene,
    base: &std::path::Path,
    progress: &crate::report::Progress,
) -> Result<Option<std::process::ExitCode>> {
    match start(scene)? {
        Some(ranks) if ranks.rank > 0 => work(scene, base).map(Some),
        Some(ranks) => {
            progress.println(format!("solver petsc: {} MPI processes", ranks.size));
            Ok(None)
        }
        None => Ok(None),
    }
}

/// Runs `scene` as a rank other than 0: builds the same model without a word, takes part
/// in every solve, writes nothing; the exit code of rank 0's run.
fn work(scene: &Scene, base: &std::path::Path) -> Result<std::process::ExitCode> {
    let progress = crate::report::Progress::new(true);
    let model = crate::run::prepare(scene, base, &progress)?;
    let mut worst = crate::run::Outcome::Converged;
    for &analysis in &scene.analysis.model.to_vec() {
        let built = crate::run::elements(&model, analysis, &progress)?;
        let (solution, _, _) = crate::run::solve(scene, &model, &built, analysis, &progress)?;
        worst = worst.max(crate::run::Outcome::of(&solution));
    }
    finish();
    Ok(match worst {
        crate::run::Outcome::Converged => std::process::ExitCode::SUCCESS,
        _ => std::process::ExitCode::from(crate::EXIT_UNCONVERGED),
    })
}
