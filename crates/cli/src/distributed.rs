//! `solver = "petsc"`: the run on the processes of `mpirun -n N tetfem run`.
//!
//! MPI is initialized once per process, so the PETSc session is process state: [`start`]
//! initializes it when the scene asks for PETSc (before anything else of the run, so
//! that every process knows its rank from the start), [`solve`] uses it, [`finish`]
//! finalizes it. Rank 0 runs the whole pipeline and writes every file; the other ranks
//! build the same model quietly, take their part in the solve, and write nothing.
//!
//! A static solve is distributed through and through: each process assembles its own
//! elements (and the ghosts that complete its rows). A motion (`[dynamics]`) steps on
//! every process at once, each assembling the whole mesh, and only its linear solves are
//! distributed ([`motion_solver`]); [`agree`] checks after every step that the processes
//! still hold the same state.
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
pub use with_petsc::{agree, finish, motion_solver, ranks, solve, start, summary};

#[cfg(not(feature = "petsc"))]
pub use without_petsc::{agree, finish, motion_solver, ranks, solve, start, summary};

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

    /// Never reached: [`start`] refused the scene.
    pub fn motion_solver(
        _: &Scene,
        _: &crate::run::Model,
        _: &tetfem_assembly::Assembler,
    ) -> Result<Box<dyn tetfem_solve::SymmetricSolver>> {
        bail!("{REBUILD}")
    }

    /// No distributed run: one process.
    pub fn ranks() -> Option<Ranks> {
        None
    }

    /// One process agrees with itself.
    pub fn agree(_: &[f64]) -> Result<()> {
        Ok(())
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
    use tetfem_assembly::Assembler;
    use tetfem_petsc::{
        Exchange, MpiWorld, PartProblem, Partition, PartitionStats, PetscOptions, PetscSession, PetscSolver,
    };
    use tetfem_solve::{FollowerLoad, PathPoint, StaticOptions, StaticSolution, SymmetricSolver};

    /// The session, and what the last solve's partition looked like.
    struct State {
        session: PetscSession,
        summary: Option<serde_json::Value>,
    }

    /// The KSP settings the scene asks for (PETSc options override them).
    fn petsc_options(scene: &Scene) -> PetscOptions {
        PetscOptions {
            rtol: scene.analysis.cg_rtol,
            max_iterations: scene.analysis.cg_max_iterations,
            ..PetscOptions::default()
        }
    }

    static STATE: Mutex<Option<State>> = Mutex::new(None);

    /// Initializes PETSc and MPI when `scene` asks for PETSc; this process's rank.
    pub fn start(scene: &Scene) -> Result<Option<Ranks>> {
        if !super::wanted(scene) {
            return Ok(None);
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

    /// The session, or the error of a PETSc solve outside `tetfem run`.
    fn session(state: &mut Option<State>) -> Result<&mut State> {
        state.as_mut().context("solver = \"petsc\" runs through `tetfem run` (or `mpirun -n N tetfem run`)")
    }

    /// The partition of `asm`'s elements over the processes (and its statistics), a PETSc
    /// solver for its rows, and what `summary.json` says of both (`assembly` says how the
    /// processes assemble).
    fn partitioned(
        world: &MpiWorld,
        scene: &Scene,
        model: &Model,
        asm: &Assembler,
        assembly: &str,
    ) -> Result<(Partition, PartitionStats, PetscSolver, serde_json::Value)> {
        let start = std::time::Instant::now();
        let partition = Partition::new(asm, world.size())?;
        let stats = partition.stats(asm);
        let partition_time = start.elapsed().as_secs_f64();
        let solver =
            PetscSolver::new(world, &partition, &model.setup.dofs, asm.rest_positions(), petsc_options(scene))?;
        let summary = serde_json::json!({
            "ranks": world.size(),
            "assembly": assembly,
            "partition_s": partition_time,
            "nodes_per_rank": stats.nodes,
            "petsc_options": scene.analysis.petsc_options,
            "note": "times are rank 0's; the mesh, the model and the output are replicated on every rank",
        });
        Ok((partition, stats, solver, summary))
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
        let State { session, summary } = session(&mut state)?;
        let world = session.world();
        let setup = &model.setup;
        let Elements { asm, f_dead, .. } = elements;
        let assembly = "distributed: each rank assembles its own elements and the ghosts that complete its rows";
        let (partition, stats, mut solver, mut partitioned) = partitioned(world, scene, model, asm, assembly)?;
        // Each process assembles its own elements and ghosts: how many of each.
        partitioned["elements_per_rank"] = serde_json::json!(stats.elements);
        partitioned["ghost_elements_per_rank"] = serde_json::json!(stats.ghost_elements);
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
        *summary = Some(partitioned);
        Ok(solution)
    }

    /// A linear solver for a motion's step matrices over every process: each process
    /// assembles the whole step matrix (the stepping is replicated) and inserts its own
    /// rows into PETSc's, whose KSP solves. The solver keeps PETSc alive while it lives.
    pub fn motion_solver(scene: &Scene, model: &Model, asm: &Assembler) -> Result<Box<dyn SymmetricSolver>> {
        let mut state = STATE.lock().expect("no panic holds the PETSc state");
        let State { session, summary } = session(&mut state)?;
        let assembly = "replicated: every rank steps the whole motion and assembles the whole step matrix; each \
                        inserts its own rows, and only the linear solves are distributed";
        let (_, _, solver, partitioned) = partitioned(session.world(), scene, model, asm, assembly)?;
        *summary = Some(partitioned);
        Ok(Box::new(solver))
    }

    /// This process's rank and the number of processes, when the run is distributed.
    pub fn ranks() -> Option<Ranks> {
        let state = STATE.lock().ok()?;
        let world = state.as_ref()?.session.world();
        Some(Ranks { rank: world.rank(), size: world.size() })
    }

    /// Fails unless every process holds the same `values`, bit for bit (a collective:
    /// every process calls it at the same point). Replicated stepping takes Newton's
    /// decisions on each process from its own copy of the state; this catches copies
    /// that drifted apart (another binary, or a CPU that rounds otherwise, on one rank).
    pub fn agree(values: &[f64]) -> Result<()> {
        let state = STATE.lock().expect("no panic holds the PETSc state");
        let Some(State { session, .. }) = state.as_ref() else { return Ok(()) };
        let world = session.world();
        // FNV-1a over the bits, sent as two exact 32-bit halves.
        let hash = values.iter().fold(0xcbf2_9ce4_8422_2325_u64, |h, v| {
            v.to_bits().to_le_bytes().iter().fold(h, |h, &b| (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3))
        });
        let mine = [(hash >> 32) as f64, (hash & 0xffff_ffff) as f64];
        let all = world.all_gather(&mine, &vec![2; world.size()]);
        if let Some(rank) = all.chunks(2).position(|c| c != mine) {
            bail!(
                "process {rank}'s state differs from process {}'s: replicated time stepping needs every process to \
                 compute the same bits (the same tetfem binary on the same kind of CPU)",
                world.rank()
            );
        }
        Ok(())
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

/// Where a run's outputs go, as the processes other than rank 0 need to know it: the
/// output folder (its checkpoints, which every process reads to resume a motion) and
/// whether to resume.
#[derive(Debug, Clone, Copy)]
pub struct Outputs<'a> {
    /// The output folder (`--out` or `[output] directory`).
    pub root: &'a std::path::Path,
    /// `tetfem run --resume`.
    pub resume: bool,
}

/// Starts MPI when `scene` asks for PETSc, before the run takes its output folder. On a
/// rank other than 0 runs the whole [`work`] and gives its exit code; on rank 0 (and
/// without PETSc) `None`: the caller runs the scene.
pub fn enter(
    scene: &Scene,
    base: &std::path::Path,
    outputs: Outputs,
    progress: &crate::report::Progress,
) -> Result<Option<std::process::ExitCode>> {
    match start(scene)? {
        Some(ranks) if ranks.rank > 0 => work(scene, base, outputs).map(Some),
        Some(ranks) => {
            progress.println(format!("solver petsc: {} MPI processes", ranks.size));
            Ok(None)
        }
        None => Ok(None),
    }
}

/// Runs `scene` as a rank other than 0: builds the same model without a word, takes part
/// in every solve (a motion: steps it whole, reading the checkpoint to resume from as
/// rank 0 does), writes nothing; the exit code of rank 0's run.
fn work(scene: &Scene, base: &std::path::Path, outputs: Outputs) -> Result<std::process::ExitCode> {
    let progress = crate::report::Progress::new(true);
    let model = crate::run::prepare(scene, base, &progress)?;
    let mut worst = crate::run::Outcome::Converged;
    let analyses = scene.analysis.model.to_vec();
    for &analysis in &analyses {
        let outcome = match &scene.dynamics {
            Some(spec) => {
                let checkpoints = crate::dynamics::Checkpoints {
                    dir: crate::run::checkpoint_dir(outputs.root, &analyses, analysis),
                    hash: crate::dynamics::scene_hash(scene, &model.data),
                    resume: outputs.resume,
                };
                let dynamics = crate::dynamics::run_dynamics;
                dynamics(scene, spec, &model, analysis, outputs.root, &progress, &checkpoints)?.1
            }
            None => {
                let built = crate::run::elements(&model, analysis, &progress)?;
                let (solution, _, _) = crate::run::solve(scene, &model, &built, analysis, &progress)?;
                crate::run::Outcome::of(&solution)
            }
        };
        worst = worst.max(outcome);
    }
    finish();
    Ok(match worst {
        crate::run::Outcome::Converged => std::process::ExitCode::SUCCESS,
        _ => std::process::ExitCode::from(crate::EXIT_UNCONVERGED),
    })
}
