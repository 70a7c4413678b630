//! `tetfem run` and `tetfem check`: a scene file in, results and a report out.

use crate::console::errln;
use crate::model::{assembler_for, build_mesh, build_setup, MeshData, Setup};
use crate::report::{argmax, magnitudes, newton_table, peak_memory_bytes, Progress};
use crate::results::{write_results, Picture};
use crate::scene::{AnalysisModel, Scene, DEFAULT_SCENE};
use crate::selection::Selections;
use anyhow::{bail, Context, Result};
use clap::Args;
use nalgebra::Vector3;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;
use tetfem_assembly::Assembler;
use tetfem_solve::{
    solve_arc_length_using, solve_linear_using, unrestrained_parts, FollowerLoad, PathPoint, StaticOptions,
    StaticSolution, Status,
};

/// Arguments of `tetfem run`.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// The scene file (TOML). Without it, the embedded default scene (the course beam).
    scene: Option<PathBuf>,
    /// Output directory, overriding the scene's `[output] directory`.
    #[arg(long)]
    out: Option<PathBuf>,
    /// No progress or tables on stderr.
    #[arg(long, short)]
    quiet: bool,
    /// Continue a motion (`[dynamics]` with `checkpoint_every`) from the checkpoint a
    /// stopped run left in the output folder's `checkpoint/`; the result is bit for bit
    /// the one an uninterrupted run gives.
    #[arg(long)]
    resume: bool,
}

pub fn load_scene(path: Option<&Path>) -> Result<(Scene, PathBuf, String)> {
    match path {
        Some(p) => {
            let scene = Scene::read(p)?;
            let base = p.parent().map(Path::to_path_buf).unwrap_or_default();
            Ok((scene, base, p.display().to_string()))
        }
        None => Ok((
            Scene::parse(DEFAULT_SCENE, "embedded default scene")?,
            PathBuf::new(),
            "embedded default scene".into(),
        )),
    }
}

/// The scene's follower pressure as the solver's follower load.
/// Checks the fixes hold every part of the mesh against rigid motion.
fn check_held(data: &MeshData, setup: &Setup) -> Result<()> {
    let components = data.mesh.components();
    let (points, of_node) = match &setup.quadratic {
        None => (data.mesh.vertices().to_vec(), components.of_vertex.clone()),
        Some(q) => {
            // An edge node belongs to its ends' part.
            let of_node =
                components.of_vertex.iter().copied().chain(q.edges().iter().map(|e| components.of_vertex[e[0]]));
            (q.positions(&data.mesh), of_node.collect())
        }
    };
    let positions: Vec<f64> = points.iter().flat_map(|p| [p.x, p.y, p.z]).collect();
    let free = unrestrained_parts(&positions, &of_node, &setup.dofs);
    if let Some(part) = free.first() {
        let motions: Vec<String> = part.motions.iter().map(|m| format!("{m:?}")).collect();
        let which = if components.count == 1 {
            "the body".to_string()
        } else {
            format!(
                "part {} of {} ({} vertices, not connected to the rest)",
                part.component + 1,
                components.count,
                part.vertices
            )
        };
        bail!(
            "{which} is free to move rigidly ({}): the fixes do not hold it; add a [[fix]] on it",
            motions.join(", ")
        );
    }
    Ok(())
}

#[derive(Serialize)]
struct Reaction {
    fix: String,
    force_n: [f64; 3],
}

#[derive(Serialize)]
struct Probe {
    selection: String,
    nodes: usize,
    mean_displacement_m: [f64; 3],
    magnitude_m: f64,
}

#[derive(Serialize)]
struct AnalysisSummary<'a> {
    probe: Option<Probe>,
    analysis: AnalysisModel,
    /// `displacement` or `mixed`.
    formulation: &'static str,
    /// The mixed formulation's least and greatest element pressure (Pa, positive in
    /// tension); absent for displacement.
    #[serde(skip_serializing_if = "Option::is_none")]
    pressure_range_pa: Option<[f64; 2]>,
    /// The `[probe.NAME]` values (absent where the scene has none).
    #[serde(skip_serializing_if = "std::collections::BTreeMap::is_empty")]
    probes: std::collections::BTreeMap<String, crate::probe::ProbeResult>,
    /// What the recovered stresses say of the error (absent with `recovered_stress =
    /// false`).
    #[serde(skip_serializing_if = "Option::is_none")]
    error_estimate: Option<ErrorEstimate>,
    status: &'a Status,
    /// The load factor the result is in equilibrium with: 1, or less for a partial
    /// result.
    load_factor_reached: f64,
    /// Every load step Newton attempted, with its outcome (empty for a linear solve).
    load_steps_attempted: &'a [tetfem_solve::StepRecord],
    note: Option<String>,
    free_dofs: usize,
    newton_iterations: usize,
    final_residual_n: f64,
    max_displacement_m: f64,
    /// A vertex, or for 10-node tets possibly an edge node (index ≥ the vertex count).
    max_displacement_node: usize,
    max_displacement_at_m: [f64; 3],
    max_von_mises_pa: f64,
    max_von_mises_element: usize,
    max_von_mises_at_m: [f64; 3],
    min_j: f64,
    applied_load_n: [f64; 3],
    reactions: Vec<Reaction>,
    total_reaction_n: [f64; 3],
    load_imbalance_relative: f64,
    wall_time_s: serde_json::Value,
    ordering: Option<tetfem_solve::Ordering>,
    factor_nonzeros: usize,
    solver: &'a str,
    /// `solver = "petsc"`: the MPI processes and the partition of the mesh among them.
    #[serde(skip_serializing_if = "Option::is_none")]
    distributed: Option<serde_json::Value>,
    cg_iterations: usize,
    cg_max_relative_residual: f64,
    newton_log: Vec<crate::report::LogEntry<'a>>,
    /// The converged points of an arc-length path (absent under load control).
    #[serde(skip_serializing_if = "Option::is_none")]
    arc_length_path: Option<&'a [PathRow]>,
    /// Where the tangent's count of negative eigenvalues changed between converged
    /// states: limit points and bifurcations on the way (only where they were counted).
    stability_changes: Vec<StabilityChange>,
    files: Vec<String>,
}

/// The Zienkiewicz–Zhu estimate from the recovered stresses, as `summary.json` gives it.
#[derive(Debug, Clone, Serialize)]
struct ErrorEstimate {
    /// η = (Σ η_e²)^½, the estimated energy norm of the stress error, in √J.
    energy_norm: f64,
    /// η / (‖σ_h‖² + η²)^½: the estimated error relative to the solution's energy norm.
    relative: f64,
    /// The largest element indicator η_e (√J) and its element, where to refine first.
    largest_indicator: f64,
    largest_indicator_element: usize,
    /// The largest von Mises stress of the recovered nodal field, its node and where.
    max_von_mises_recovered_pa: f64,
    max_von_mises_recovered_node: usize,
    max_von_mises_recovered_at_m: [f64; 3],
    /// Nodes whose patch could not fit the element's polynomial (see the docs).
    fallback_nodes: usize,
}

/// One converged point of an arc-length path, as `path.csv` and the summary give it.
#[derive(Debug, Clone, Serialize)]
pub struct PathRow {
    /// Step, from 0 (the rest state).
    pub step: usize,
    /// The load factor (1: the full load).
    pub load_factor: f64,
    /// The `[output] probe` selection's mean displacement, when there is a probe.
    pub probe_displacement_m: Option<[f64; 3]>,
    /// The largest displacement over the nodes.
    pub max_displacement_m: f64,
    /// Negative eigenvalues of the tangent (0: stable).
    pub negative_eigenvalues: Option<usize>,
}

/// A change of the tangent's negative eigenvalue count between two converged states.
#[derive(Debug, Clone, Serialize)]
struct StabilityChange {
    /// The load factor of the state before.
    from_load_factor: f64,
    /// The load factor of the state where the new count holds.
    to_load_factor: f64,
    /// The counts before and after.
    negative_eigenvalues: [usize; 2],
}

/// The folder of a motion's checkpoints in the output folder.
pub const CHECKPOINT_DIR: &str = "checkpoint";

/// Where the checkpoints of `analysis`, one of a scene's `analyses`, go in the output
/// folder `out_root`.
pub fn checkpoint_dir(out_root: &Path, analyses: &[AnalysisModel], analysis: AnalysisModel) -> PathBuf {
    if analyses.len() > 1 {
        out_root.join(CHECKPOINT_DIR).join(format!("{analysis:?}").to_lowercase())
    } else {
        out_root.join(CHECKPOINT_DIR)
    }
}

/// Runs a scene.
pub fn run(args: &RunArgs) -> Result<ExitCode> {
    let total = Instant::now();
    let progress = Progress::new(args.quiet);
    let (scene, base, origin) = load_scene(args.scene.as_deref())?;
    // Every process of `mpirun` runs this; MPI starts first, so each knows its rank before
    // it takes the output folder (rank 0's alone).
    let out_root = args.out.clone().unwrap_or_else(|| scene.output.directory.clone());
    let outputs = crate::distributed::Outputs { root: &out_root, resume: args.resume };
    if let Some(code) = crate::distributed::enter(&scene, &base, outputs, &progress)? {
        return Ok(code);
    }
    crate::validate::output_dir_writable(&out_root, if args.out.is_some() { "--out" } else { "[output] directory" })?;
    // Taken before any work, so a second run into the same folder fails at once.
    let set = begin_outputs(&out_root)?;
    let model = prepare(&scene, &base, &progress)?;
    let Model { data, setup, mesh_time, setup_time, probe, .. } = &model;
    if args.resume && scene.dynamics.as_ref().and_then(|d| d.checkpoint_every).is_none() {
        bail!("--resume continues a motion from its checkpoints: the scene has no [dynamics] checkpoint_every");
    }
    let hash = crate::dynamics::scene_hash(&scene, data);
    for w in &setup.warnings {
        progress.println(format!("warning: {w}"));
    }
    for n in &data.notes {
        progress.println(format!("note: {n}"));
    }
    if data.report.reoriented > 0 {
        progress.println(format!("note: {} negatively oriented tets were re-oriented", data.report.reoriented));
    }
    let quality = data.mesh.quality();
    progress.println(format!(
        "{origin}: {} ({} vertices, {} {}, {} free DOFs); min dihedral angle {:.1}°, max aspect ratio {:.2}",
        data.source,
        data.mesh.num_vertices(),
        data.mesh.num_tets(),
        if setup.quadratic.is_some() { "10-node tets" } else { "tets" },
        setup.dofs.num_free(),
        quality.min_dihedral_deg,
        quality.max_aspect_ratio
    ));
    let staging = set.staging();
    let analyses = scene.analysis.model.to_vec();
    let mut summaries = Vec::new();
    let mut outcome = Outcome::Converged;
    for &analysis in &analyses {
        let dir = if analyses.len() > 1 {
            staging.join(format!("{analysis:?}").to_lowercase())
        } else {
            staging.to_path_buf()
        };
        let checkpoint_dir = checkpoint_dir(&out_root, &analyses, analysis);
        let checkpoints = crate::dynamics::Checkpoints { dir: checkpoint_dir, hash, resume: args.resume };
        let (summary, analysis_outcome) = match &scene.dynamics {
            Some(spec) => crate::dynamics::run_dynamics(&scene, spec, &model, analysis, &dir, &progress, &checkpoints)?,
            None => run_analysis(&scene, &model, analysis, &dir, &progress, probe.as_ref())?,
        };
        outcome = outcome.max(analysis_outcome);
        summaries.push(summary);
    }
    progress.finish();
    let summary = serde_json::json!({
        "tetfem_version": env!("CARGO_PKG_VERSION"),
        "scene": origin,
        "inputs": &scene,
        "mesh": {
            "source": data.source,
            "vertices": data.mesh.num_vertices(),
            "tets": data.mesh.num_tets(),
            "boundary_faces": data.boundary_faces().len(),
            "volume_m3": data.mesh.total_volume(),
            "reoriented_tets": data.report.reoriented,
            "unreferenced_vertices": data.report.unreferenced.len(),
            "quality": quality,
            "meshing": data.meshing,
            "notes": data.notes,
        },
        "dofs": {
            "total": setup.dofs.num_dofs(),
            "free": setup.dofs.num_free(),
            "element_order": scene.mesh.order,
            "nodes": setup.dofs.num_dofs() / 3,
        },
        "warnings": setup.warnings,
        "wall_time_s": { "mesh": mesh_time, "setup": setup_time, "total": total.elapsed().as_secs_f64() },
        "peak_memory_bytes": peak_memory_bytes(),
        "analyses": summaries,
    });
    tetfem_io::write_atomic(staging.join(outcome.file_name("summary", "json")), |w| {
        serde_json::to_writer_pretty(&mut *w, &summary)?;
        w.write_all(b"\n")
    })?;
    commit_outputs(set)?;
    crate::distributed::finish();
    // The results are in place: nothing is left to resume.
    if scene.dynamics.is_some() {
        crate::dynamics::Checkpoints { dir: out_root.join(CHECKPOINT_DIR), hash, resume: false }.remove()?;
    }
    match outcome {
        Outcome::Converged => {}
        Outcome::Partial => {
            errln!(
                "error: a solve did not reach the full load; its last converged state is in {} (files marked \
                 'partial', the load factor reached in summary.partial.json)",
                out_root.display()
            );
            return Ok(ExitCode::from(crate::EXIT_UNCONVERGED));
        }
        Outcome::Unconverged => {
            errln!(
                "error: a solve did not converge; the last iterates are in {} (files marked 'unconverged')",
                out_root.display()
            );
            return Ok(ExitCode::from(crate::EXIT_UNCONVERGED));
        }
    }
    if !args.quiet {
        errln!("results in {}", out_root.display());
    }
    Ok(ExitCode::SUCCESS)
}

/// Locks the output folder `dir` and opens a staging folder in it for one run's results
/// (see [`tetfem_io::OutputSet`]).
pub fn begin_outputs(dir: &Path) -> Result<tetfem_io::OutputSet> {
    tetfem_io::OutputSet::begin(dir).with_context(|| format!("opening the output folder {}", dir.display()))
}

/// Swaps a run's staged results into its output folder, replacing every entry a
/// previous `tetfem run` or `tetfem beam` wrote there (see [`is_result_entry`]).
pub fn commit_outputs(set: tetfem_io::OutputSet) -> Result<()> {
    let dir = set.target().to_path_buf();
    set.commit(is_result_entry).with_context(|| format!("putting the results in place in {}", dir.display()))
}

/// Whether `name` is an entry that `tetfem run` or `tetfem beam` writes into its output
/// folder (in either its converged or its `unconverged` form): the previous set, which a
/// new run replaces whole, so that no file of an earlier run with other outputs or another
/// outcome stays beside the new ones.
pub fn is_result_entry(name: &str) -> bool {
    const FILES: [(&str, &str); 13] = [
        ("summary", "json"),
        ("result", "vtu"),
        ("surface", "stl"),
        ("deformed", "stl"),
        ("deformed", "node"),
        ("picture", "svg"),
        ("picture", "png"),
        ("beam", "svg"),
        ("beam", "png"),
        ("path", "csv"),
        ("path", "svg"),
        ("path", "png"),
        ("mesh", "ele"),
    ];
    if name == "linear" || name == "nonlinear" {
        return true;
    }
    // A motion's series: result_NNNNN.vtu, result.pvd, energy.csv.
    if name
        .strip_prefix("result_")
        .and_then(|n| n.strip_suffix(".vtu"))
        .is_some_and(|n| n.bytes().all(|b| b.is_ascii_digit()))
    {
        return true;
    }
    const SERIES: [(&str, &str); 6] = [
        ("result", "pvd"),
        ("energy", "csv"),
        ("energy", "svg"),
        ("energy", "png"),
        ("probe", "svg"),
        ("probe", "png"),
    ];
    if SERIES.iter().any(|(base, ext)| {
        [Outcome::Converged, Outcome::Partial, Outcome::Unconverged].iter().any(|o| name == o.file_name(base, ext))
    }) {
        return true;
    }
    FILES.iter().any(|(base, ext)| {
        name == format!("{base}.{ext}")
            || [Outcome::Partial, Outcome::Unconverged].iter().any(|o| name == o.file_name(base, ext))
    })
}

/// How a solve ended, which names its files.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Outcome {
    /// Equilibrium under the full load.
    Converged,
    /// The full load was not reached: the files hold the last converged state, at the
    /// load factor the summary gives (`load_factor_reached`), marked `partial`.
    Partial,
    /// The solve stopped without a converged state to show (a linear solve that fell
    /// short): the files hold its last iterate, marked `unconverged`.
    Unconverged,
}

impl Outcome {
    /// The outcome of `solution`.
    pub fn of(solution: &StaticSolution) -> Self {
        match &solution.status {
            Status::Converged => Outcome::Converged,
            Status::NotConverged(tetfem_solve::Failure::LoadNotReached { .. }) => Outcome::Partial,
            Status::NotConverged(_) => Outcome::Unconverged,
        }
    }

    /// `base.ext`, with the outcome's marker before the extension unless converged.
    pub fn file_name(self, base: &str, ext: &str) -> String {
        match self {
            Outcome::Converged => format!("{base}.{ext}"),
            Outcome::Partial => format!("{base}.partial.{ext}"),
            Outcome::Unconverged => format!("{base}.unconverged.{ext}"),
        }
    }

    /// What a picture's title adds.
    pub fn title_suffix(self, load_factor: f64) -> String {
        match self {
            Outcome::Converged => String::new(),
            Outcome::Partial => format!(" (PARTIAL: {:.4} % of the load)", 100.0 * load_factor),
            Outcome::Unconverged => " (NOT CONVERGED)".into(),
        }
    }
}

/// A scene's mesh and setup, checked to hold the body against rigid motion, with the
/// seconds each took.
pub struct Model {
    /// The mesh and its file's metadata.
    pub data: MeshData,
    /// Materials, fixes and loads.
    pub setup: Setup,
    /// Seconds building the mesh.
    pub mesh_time: f64,
    /// Seconds resolving the setup.
    pub setup_time: f64,
    /// The `[output] probe` selection's name and nodes.
    pub probe: Option<(String, Vec<usize>)>,
    /// The `[probe.NAME]` tables, resolved.
    pub probes: crate::probe::Probes,
    /// `[dynamics] initial_velocity` per selection: each entry's nodes (with 10-node tets'
    /// edge nodes) and velocity.
    pub initial_velocity: Vec<(Vec<usize>, [f64; 3])>,
}

/// The first stages of every run and check: scene → mesh → setup and probe; file paths are
/// relative to `base`.
pub fn prepare(scene: &Scene, base: &Path, progress: &Progress) -> Result<Model> {
    let t = progress.stage("reading the mesh");
    let data = build_mesh(scene, base)?;
    let mesh_time = t.elapsed().as_secs_f64();
    let t = progress.stage("resolving selections, materials, fixes and loads");
    let setup = build_setup(scene, &data, base)?;
    check_held(&data, &setup)?;
    let probe = match &scene.output.probe {
        Some(name) => Some((name.clone(), Selections::new(scene, &data, base).nodes(name, "[output] probe")?)),
        None => None,
    };
    let probes = crate::probe::Probes::resolve(scene, &data, base, setup.quadratic.as_ref())?;
    let mut initial_velocity = Vec::new();
    if let Some(crate::scene::InitialVelocity::PerSelection(list)) =
        scene.dynamics.as_ref().and_then(|d| d.initial_velocity.as_ref())
    {
        let sel = Selections::new(scene, &data, base);
        for (i, entry) in list.iter().enumerate() {
            let user = format!("[dynamics] initial_velocity entry {}", i + 1);
            initial_velocity.push((sel.dof_nodes(&entry.selection, &user, setup.quadratic.as_ref())?, entry.velocity));
        }
    }
    Ok(Model { data, setup, mesh_time, setup_time: t.elapsed().as_secs_f64(), probe, probes, initial_velocity })
}

/// The elements of one analysis and its dead load.
pub struct Elements {
    /// The assembler, with each material as the analysis models it.
    pub asm: Assembler,
    /// Node forces, tractions and body forces.
    pub f_dead: Vec<f64>,
    /// Seconds building both.
    pub build_time: f64,
}

/// The assembler and dead load of `analysis` on `model`.
pub fn elements(model: &Model, analysis: AnalysisModel, progress: &Progress) -> Result<Elements> {
    let t = progress.stage("building elements");
    let asm = assembler_for(&model.data, &model.setup, analysis)?;
    let f_dead = model.setup.dead_load(&asm);
    Ok(Elements { asm, f_dead, build_time: t.elapsed().as_secs_f64() })
}

/// The load of a linear analysis: the dead load and the pressure on the reference faces.
pub fn linear_load(elements: &Elements, setup: &Setup) -> Vec<f64> {
    let mut f = elements.f_dead.clone();
    setup.pressures.add_force(elements.asm.rest_positions(), 1.0, &mut f);
    f
}

/// Solves `analysis` with the scene's solver settings, and what the reader should know
/// about the pairing of analysis and materials.
pub fn solve(
    scene: &Scene,
    model: &Model,
    elements: &Elements,
    analysis: AnalysisModel,
    progress: &Progress,
) -> Result<(StaticSolution, Option<String>, Vec<PathRow>)> {
    let setup = &model.setup;
    let Elements { asm, f_dead, .. } = elements;
    let free = setup.dofs.num_free();
    let options: StaticOptions = scene.analysis.static_options_for(free);
    if scene.analysis.solver == crate::scene::SolverKind::Auto
        && scene.analysis.resolved_solver(free) == crate::scene::SolverKind::Multigrid
    {
        progress.println(format!(
            "note: solver auto: multigrid for {free} free DOFs (direct below {})",
            crate::scene::AUTO_MULTIGRID_MIN_DOFS
        ));
    }
    let nonlinear: Vec<&str> =
        setup.materials.iter().filter(|m| !m.material.is_linear()).map(|m| m.model.key()).collect();
    let has_nonlinear = !nonlinear.is_empty();
    let note = match analysis {
        AnalysisModel::Linear if has_nonlinear => Some(format!(
            "linear analysis of a {} material: its linearization at rest (small-strain model with μ₀ and κ)",
            nonlinear.join(", ")
        )),
        AnalysisModel::Nonlinear if !has_nonlinear => {
            Some("nonlinear analysis of linear materials: Newton converges in one step".to_string())
        }
        _ => None,
    };
    if let Some(n) = &note {
        progress.println(format!("note: {n}"));
    }
    let mut path = Vec::new();
    if scene.analysis.solver == crate::scene::SolverKind::Petsc {
        let _t = progress.stage(match analysis {
            AnalysisModel::Linear => "linear solve (PETSc)",
            AnalysisModel::Nonlinear => "Newton iterations (PETSc)",
        });
        let (rest, probe) = (asm.rest_positions(), model.probe.as_ref().map(|(_, nodes)| nodes.as_slice()));
        let mut observe = |point: &PathPoint, x: &[f64]| path.push(crate::path::row(point, x, rest, probe));
        let solution = crate::distributed::solve(scene, model, elements, analysis, &options, &mut observe)
            .with_context(|| format!("{analysis:?} analysis"))?;
        if path.len() < 3 {
            path.clear();
        }
        return Ok(report_solution(solution, note, path, analysis, progress));
    }
    // The solver refuses, after its symbolic analysis, a factor that would not fit.
    let mut solver = crate::memory::guarded(options.solver.build());
    let solution = match analysis {
        AnalysisModel::Linear => {
            let _t = progress.stage("linear solve");
            let f = linear_load(elements, setup);
            solve_linear_using(asm, &setup.dofs, &f, &options, solver.as_mut())
        }
        AnalysisModel::Nonlinear if scene.analysis.control == crate::scene::ControlKind::ArcLength => {
            let _t = progress.stage("arc-length continuation");
            let follower: Option<&dyn FollowerLoad> =
                if setup.pressures.is_empty() { None } else { Some(&setup.pressures) };
            let rest = asm.rest_positions();
            let probe = model.probe.as_ref().map(|(_, nodes)| nodes.as_slice());
            let mut observe = |point: &PathPoint, x: &[f64]| {
                let row = crate::path::row(point, x, rest, probe);
                progress.println(format!(
                    "path point {}: load factor {:.6}, max displacement {:.4e} m, negative eigenvalues {}",
                    row.step,
                    row.load_factor,
                    row.max_displacement_m,
                    row.negative_eigenvalues.map_or("-".into(), |n| n.to_string())
                ));
                path.push(row);
            };
            let arc = scene.analysis.arc_length_options();
            solve_arc_length_using(asm, &setup.dofs, f_dead, follower, &arc, solver.as_mut(), &mut observe)
        }
        AnalysisModel::Nonlinear => {
            let _t = progress.stage("Newton iterations");
            let follower: Option<&dyn FollowerLoad> =
                if setup.pressures.is_empty() { None } else { Some(&setup.pressures) };
            let (rest, probe) = (asm.rest_positions(), model.probe.as_ref().map(|(_, nodes)| nodes.as_slice()));
            let mut observe = |point: &PathPoint, x: &[f64]| path.push(crate::path::row(point, x, rest, probe));
            let solution = tetfem_solve::solve_newton_observed_using(
                asm,
                &setup.dofs,
                f_dead,
                follower,
                &options,
                solver.as_mut(),
                &mut observe,
            );
            // A path needs two load steps at least (the rest state is the first row).
            if path.len() < 3 {
                path.clear();
            }
            solution
        }
    }
    .map_err(crate::memory::explain)
    .with_context(|| format!("{analysis:?} analysis"))?;
    Ok(report_solution(solution, note, path, analysis, progress))
}

/// Prints Newton's table and a failure to converge; the solution with its note and path.
fn report_solution(
    solution: StaticSolution,
    note: Option<String>,
    path: Vec<PathRow>,
    analysis: AnalysisModel,
    progress: &Progress,
) -> (StaticSolution, Option<String>, Vec<PathRow>) {
    if analysis == AnalysisModel::Nonlinear {
        progress.println(newton_table(&solution.iterations));
    }
    if let Status::NotConverged(reason) = &solution.status {
        let what = match Outcome::of(&solution) {
            Outcome::Partial => "did not reach the full load",
            _ => "did not converge",
        };
        progress.println(format!("{analysis:?} analysis {what}: {reason}"));
    }
    (solution, note, path)
}

/// Where the negative eigenvalue count changes along the converged steps.
fn stability_changes(steps: &[tetfem_solve::StepRecord]) -> Vec<StabilityChange> {
    let mut out = Vec::new();
    let mut before: Option<(f64, usize)> = Some((0.0, 0));
    for s in steps.iter().filter(|s| s.failure.is_none()) {
        if let Some(now) = s.negative_eigenvalues {
            if let Some((lf, n)) = before {
                if n != now {
                    out.push(StabilityChange {
                        from_load_factor: lf,
                        to_load_factor: s.load_factor,
                        negative_eigenvalues: [n, now],
                    });
                }
            }
            before = Some((s.load_factor, now));
        }
    }
    out
}

fn run_analysis(
    scene: &Scene,
    model: &Model,
    analysis: AnalysisModel,
    dir: &Path,
    progress: &Progress,
    probe: Option<&(String, Vec<usize>)>,
) -> Result<(serde_json::Value, Outcome)> {
    let Model { data, setup, .. } = model;
    let built = elements(model, analysis, progress)?;
    let (solution, note, path) = solve(scene, model, &built, analysis, progress)?;
    let Elements { asm, f_dead, build_time } = &built;
    let build_time = *build_time;
    let outcome = Outcome::of(&solution);
    let t = progress.stage("stresses and reactions");
    let x = &solution.positions;
    // Applied load at the final state (pressure follows the faces in nonlinear runs), at
    // the load factor that state is in equilibrium with.
    let load_factor = solution.load_factor;
    let mut applied: Vec<f64> = f_dead.iter().map(|f| f * load_factor).collect();
    let pressure_at = if analysis == AnalysisModel::Nonlinear { x.as_slice() } else { asm.rest_positions() };
    setup.pressures.add_force(pressure_at, load_factor, &mut applied);
    let reactions = tetfem_assembly::reactions(asm, &setup.dofs, x, &applied)?;
    let stresses = tetfem_assembly::element_stresses(asm, x)?;
    // Only the mixed formulation carries a pressure of its own (displacement elements'
    // mean stress is in `cauchy_stress`).
    let pressure: Option<Vec<f64>> = asm
        .pressures(x)
        .with_context(|| format!("the pressures of the {analysis:?} analysis' result"))?
        .map(|p| p.into_iter().map(|(p, _)| p).collect());
    let recovered = scene
        .output
        .recovered_stress
        .then(|| tetfem_assembly::recover_stresses(asm, &data.mesh, x))
        .transpose()
        .with_context(|| format!("recovering the stresses of the {analysis:?} analysis' result"))?;
    let nodal_average = (scene.output.vtu && scene.output.recovered_stress && setup.quadratic.is_some())
        .then(|| tetfem_assembly::nodal_average_stresses(asm, x))
        .transpose()?;
    let post_time = t.elapsed().as_secs_f64();
    let t = progress.stage("writing results");
    let u = solution.displacement(asm.rest_positions());
    let magnitude = magnitudes(&u);
    let colouring = scene
        .output
        .picture
        .then(|| {
            let fields = crate::picture::Fields {
                magnitude: &magnitude,
                recovered: recovered.as_ref(),
                pressure: pressure.as_deref(),
            };
            crate::picture::colouring(scene.output.picture_field, &data.mesh, &fields)
        })
        .transpose()?;
    let kind = format!("{analysis:?}").to_lowercase();
    let title = format!("{}, {kind} analysis{}", data.source, outcome.title_suffix(load_factor));
    let picture = Picture { name: "picture", title, colouring };
    let fields = scene.output.vtu.then_some(crate::vtk::ResultFields {
        stresses: &stresses,
        reactions: &reactions,
        pressure: pressure.as_deref(),
        recovered: recovered.as_ref(),
        nodal_average: nodal_average.as_deref(),
    });
    let mut files =
        write_results(scene, data, &solution.positions, &u, &magnitude, fields, setup, dir, outcome, &picture)?;
    if !path.is_empty() {
        let probe = probe.map(|(name, _)| name.as_str());
        files.extend(crate::path::write(dir, &data.source, &path, probe, outcome, scene.analysis.control)?);
    }
    let changes = stability_changes(&solution.steps);
    for c in &changes {
        progress.println(format!(
            "warning: {analysis:?}: the tangent's negative eigenvalues went from {} to {} between load factors {:.6} \
             and {:.6}: a limit point (snap-through) or a bifurcation (buckling) lies there{}",
            c.negative_eigenvalues[0],
            c.negative_eigenvalues[1],
            c.from_load_factor,
            c.to_load_factor,
            if scene.analysis.control == crate::scene::ControlKind::Load {
                "; control = \"arc_length\" follows the path through it"
            } else {
                ""
            }
        ));
    }
    let output_time = t.elapsed().as_secs_f64();

    let (max_v, max_u) = argmax(&magnitude);
    let von_mises: Vec<f64> = stresses.iter().map(|s| s.von_mises).collect();
    let (max_e, max_vm) = argmax(&von_mises);
    let centroid = |e: usize| {
        let t = data.mesh.tets()[e];
        let c = t.iter().map(|&v| data.mesh.vertices()[v]).sum::<Vector3<f64>>() / 4.0;
        [c.x, c.y, c.z]
    };
    let sum3 = |f: &[f64], dofs: &mut dyn Iterator<Item = usize>| {
        let mut s = [0.0; 3];
        for d in dofs {
            s[d % 3] += f[d];
        }
        s
    };
    let applied_total = sum3(&applied, &mut (0..applied.len()));
    let mut reaction_list = Vec::new();
    let mut seen = vec![false; reactions.len()];
    for (name, dofs) in &setup.fixes {
        let mut unique = dofs.iter().copied().filter(|&d| !std::mem::replace(&mut seen[d], true));
        reaction_list.push(Reaction { fix: name.clone(), force_n: sum3(&reactions, &mut unique) });
    }
    let total_reaction = sum3(&reactions, &mut (0..reactions.len()));
    // A body moved by fixes alone has no load, and reactions whose sum is roundoff: that
    // sum is measured against the reactions themselves, not against itself.
    let largest_fix = reaction_list.iter().map(|r| Vector3::from(r.force_n).norm()).fold(0.0, f64::max);
    let scale = Vector3::from(applied_total).norm().max(Vector3::from(total_reaction).norm()).max(largest_fix);
    let imbalance =
        (Vector3::from(applied_total) + Vector3::from(total_reaction)).norm() / scale.max(f64::MIN_POSITIVE);
    let timings = &solution.timings;
    let probe = probe.map(|(name, nodes)| {
        let mut mean = [0.0; 3];
        for &v in nodes {
            for c in 0..3 {
                mean[c] += u[3 * v + c] / nodes.len() as f64;
            }
        }
        Probe {
            selection: name.clone(),
            nodes: nodes.len(),
            mean_displacement_m: mean,
            magnitude_m: Vector3::from(mean).norm(),
        }
    });
    let pressure_range_pa = pressure
        .as_ref()
        .map(|p| p.iter().fold([f64::INFINITY, f64::NEG_INFINITY], |[lo, hi], &x| [lo.min(x), hi.max(x)]));
    let error_estimate = recovered.as_ref().map(|r| {
        let (element, largest) = argmax(&r.indicator);
        let nodal_von_mises: Vec<f64> = r.nodal.iter().map(|s| crate::vtk::invariants(s).0).collect();
        let (node, max_von_mises) = argmax(&nodal_von_mises);
        let rest = asm.rest_positions();
        ErrorEstimate {
            energy_norm: r.estimate,
            relative: r.relative_estimate(),
            largest_indicator: largest,
            largest_indicator_element: element,
            max_von_mises_recovered_pa: max_von_mises,
            max_von_mises_recovered_node: node,
            max_von_mises_recovered_at_m: [rest[3 * node], rest[3 * node + 1], rest[3 * node + 2]],
            fallback_nodes: r.fallback_nodes,
        }
    });
    let probes = model.probes.evaluate(asm, &u, x, recovered.as_ref())?;
    let summary = AnalysisSummary {
        probe,
        analysis,
        formulation: asm.formulation().name(),
        pressure_range_pa,
        probes,
        error_estimate,
        status: &solution.status,
        load_factor_reached: solution.load_factor,
        load_steps_attempted: &solution.steps,
        note,
        free_dofs: setup.dofs.num_free(),
        newton_iterations: solution.newton_iterations,
        final_residual_n: solution.residual,
        max_displacement_m: max_u,
        max_displacement_node: max_v,
        max_displacement_at_m: {
            let p = &asm.rest_positions()[3 * max_v..3 * max_v + 3];
            [p[0], p[1], p[2]]
        },
        max_von_mises_pa: max_vm,
        max_von_mises_element: max_e,
        max_von_mises_at_m: centroid(max_e),
        min_j: stresses.iter().map(|s| s.j).fold(f64::INFINITY, f64::min),
        applied_load_n: applied_total,
        reactions: reaction_list,
        total_reaction_n: total_reaction,
        load_imbalance_relative: if scale > 0.0 { imbalance } else { 0.0 },
        wall_time_s: serde_json::json!({
            "elements": build_time,
            "assembly": timings.assembly,
            "analysis": timings.analysis,
            "factorization": timings.factorization,
            "solve": timings.solve,
            "residual": timings.residual,
            "stresses_and_reactions": post_time,
            "output": output_time,
        }),
        ordering: solution.solver.ordering,
        factor_nonzeros: solution.solver.stored_values,
        solver: &solution.solver.name,
        distributed: crate::distributed::summary(),
        cg_iterations: solution.linear.iterations,
        cg_max_relative_residual: solution.linear.max_relative_residual.unwrap_or(0.0),
        newton_log: crate::report::log_entries(&solution.iterations),
        arc_length_path: (scene.analysis.control == crate::scene::ControlKind::ArcLength && !path.is_empty())
            .then_some(path.as_slice()),
        stability_changes: changes,
        files,
    };
    let cg = match solution.linear.max_relative_residual {
        Some(worst) => format!(", {} CG iterations (worst relative residual {worst:.1e})", solution.linear.iterations),
        None => String::new(),
    };
    let pressure_text = match pressure_range_pa {
        Some([lo, hi]) => format!(", pressure {lo:.4e} to {hi:.4e} Pa"),
        None => String::new(),
    };
    progress.println(format!(
        "{analysis:?}: max displacement {max_u:.4e} m at node {max_v}, max von Mises {max_vm:.4e} Pa in element {max_e}, \
         reaction imbalance {:.1e}{pressure_text}{cg}",
        summary.load_imbalance_relative
    ));
    Ok((serde_json::to_value(&summary)?, outcome))
}
