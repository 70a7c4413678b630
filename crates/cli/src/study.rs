//! `tetfem study`: a scene at several resolutions and settings, and what accuracy each
//! costs in time and memory.
//!
//! Every run is a separate `tetfem run` process on a generated scene, so its wall time and
//! peak memory are its own.

use crate::console::{errln, outln};
use crate::scene::{AnalysisModel, FormulationKind, OneOrMany, Scene, SolverKind};
use anyhow::{bail, Context, Result};
use clap::Args;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};

use tetfem_study::{analyze, expected_displacement_order, Convergence};

/// Arguments of `tetfem study`.
#[derive(Debug, Args)]
pub struct StudyArgs {
    /// The scene file (TOML).
    scene: PathBuf,
    /// Number of refinement levels; each halves the mesh size (8× the elements). Default 3,
    /// or 1 with `--dt`.
    #[arg(long)]
    levels: Option<usize>,
    /// Analysis models to compare (default: the scene's).
    #[arg(long, value_delimiter = ',', value_enum)]
    models: Vec<ModelArg>,
    /// Newton tolerances to compare (default: the scene's).
    #[arg(long, value_delimiter = ',')]
    rtol: Vec<f64>,
    /// Linear solvers to compare: direct, cg (default: the scene's).
    #[arg(long, value_delimiter = ',', value_enum)]
    solvers: Vec<SolverArg>,
    /// Element orders to compare: 1 (4-node tets), 2 (10-node tets) (default: the scene's).
    #[arg(long, value_delimiter = ',', value_parser = clap::value_parser!(u8).range(1..=2))]
    orders: Vec<u8>,
    /// Formulations to compare: displacement, mixed (locking-free near incompressibility),
    /// linear-pressure (10-node tets: a linear pressure and a bubble per element) (default:
    /// the scene's).
    #[arg(long, value_delimiter = ',', value_enum)]
    formulations: Vec<FormulationArg>,
    /// The quantity of interest: a node selection whose mean displacement it is, or a
    /// quantity of a `[probe.NAME]` of the scene as NAME.QUANTITY, QUANTITY one of ux, uy,
    /// uz, u (the length), von_mises (recovered; over a selection its largest),
    /// von_mises_element (at a point: the element's own) (default: the scene's `[output]
    /// probe`, else the largest displacement).
    #[arg(long)]
    probe: Option<String>,
    /// Skip the levels of a knob whose unknowns, estimated as 8× the previous level's,
    /// exceed this (so `--orders 1,2` can share `--levels` with the cheaper order).
    #[arg(long)]
    max_dofs: Option<usize>,
    /// Time steps to compare, s, each half the previous, for a scene with `[dynamics]`: the
    /// study runs the scene's mesh at each, and its estimates are those of the time
    /// discretization (the integrator's order: 1 for backward Euler, else 2).
    #[arg(long, value_delimiter = ',')]
    dt: Vec<f64>,
    /// Output directory (default: the scene's output directory + `/study`).
    #[arg(long)]
    out: Option<PathBuf>,
    /// No progress lines.
    #[arg(long, short)]
    quiet: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum SolverArg {
    Direct,
    Cg,
    Amg,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum FormulationArg {
    Displacement,
    Mixed,
    LinearPressure,
    ContinuousPressure,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum ModelArg {
    Linear,
    Nonlinear,
}

/// One run of the study.
#[derive(Debug, Clone, Serialize)]
struct Row {
    knob: String,
    level: usize,
    relative_h: f64,
    /// The time step of a `--dt` study's level, s.
    dt_s: Option<f64>,
    /// The order the estimates expect: the elements' in space, the integrator's in time.
    expected_order: f64,
    vertices: usize,
    tets: usize,
    free_dofs: usize,
    element_order: u8,
    /// `displacement` or `mixed`.
    formulation: &'static str,
    converged: bool,
    newton_iterations: usize,
    cg_iterations: usize,
    time_total_s: f64,
    time_assembly_s: f64,
    time_factorization_s: f64,
    time_solve_s: f64,
    peak_memory_bytes: u64,
    qoi_name: String,
    qoi: f64,
    max_displacement_m: f64,
    max_von_mises_pa: f64,
    reaction_n: f64,
    error_vs_finest: Option<f64>,
    error_richardson: Option<f64>,
    observed_order: Option<f64>,
    order_used: Option<f64>,
}

/// The scene at refinement `level` (mesh size h / 2^level), and for `level > 0` the facts
/// of its mesh (built once here); `coarse` holds level 0's.
fn refined(
    scene: &Scene,
    base: &Path,
    level: usize,
    dir: &Path,
    coarse: Option<&MeshFacts>,
) -> Result<(Scene, Option<MeshFacts>)> {
    let mut s = scene.clone();
    let f = (1usize << level) as f64;
    if let Some(grid) = &mut s.mesh.grid {
        grid.vertices = grid.vertices.map(|n| (n - 1) * (1 << level) + 1);
        grid.spacing /= f;
    } else if let Some(stl) = &s.mesh.stl {
        s.mesh.stl = Some(absolute(base, stl));
        if let Some(size) = &mut s.mesh.voxel_size {
            *size /= f;
        } else if let Some(n) = &mut s.mesh.voxels {
            *n <<= level;
        } else if let Some(switches) = &mut s.mesh.tetgen {
            *switches = scale_max_volume(switches, 1.0 / (f * f * f))?;
        }
    } else if let Some(file) = &s.mesh.file {
        let path = absolute(base, file);
        if level == 0 {
            s.mesh.file = Some(path);
        } else {
            // Uniform 1:8 refinement of the file's mesh, markers and regions carried along.
            let mut data = crate::meshfile::read_mesh(
                &path,
                match s.mesh.format {
                    Some(_) => bail!("tetfem study: give file meshes without `format`, by extension"),
                    None => crate::meshfile::format_of(&path)?,
                },
            )?;
            for _ in 0..level {
                data = crate::meshfile::refine(&data)?;
            }
            let out = dir.join(format!("mesh-level{level}.mesh"));
            crate::meshfile::write_mesh(&out, &data)?;
            s.mesh.file = Some(out);
        }
    }
    let fine = match (level, coarse) {
        (1.., Some(coarse)) => {
            let fine = mesh_facts(&s, base)?;
            // A force per node grows with the node count; keep each load's total instead.
            for ((load, c), f) in s.load.iter_mut().zip(&coarse.node_counts).zip(&fine.node_counts) {
                if let (Some(force), Some(c), Some(f)) = (&mut load.node_force, c, f) {
                    *force = force.map(|x| x * *c as f64 / *f as f64);
                }
            }
            Some(fine)
        }
        _ => None,
    };
    for sel in s.selection.values_mut() {
        if let Some(file) = &sel.nodes_file {
            sel.nodes_file = Some(absolute(base, file));
        }
        if (sel.nodes.is_some() || sel.nodes_file.is_some()) && level > 0 && s.mesh.grid.is_some() {
            bail!("tetfem study: node-index selections do not survive refining a generated box; use a geometric selection");
        }
    }
    Ok((s, fine))
}

/// `items` without repeats, in their first order (a repeated knob would merge its rows).
fn unique<T: PartialEq>(items: Vec<T>) -> Vec<T> {
    let mut out = Vec::with_capacity(items.len());
    for item in items {
        if !out.contains(&item) {
            out.push(item);
        }
    }
    out
}

/// A selection's name and the min and max corners of its nodes.
type Extent = (String, [f64; 3], [f64; 3]);

/// What the study needs of a scene's mesh, from one build of it.
struct MeshFacts {
    /// Extent of each selection's nodes; selections that resolve to no nodes are left out
    /// (their users report them when the scene runs).
    extents: Vec<Extent>,
    /// Nodes each node-force load acts on.
    node_counts: Vec<Option<usize>>,
    /// Bounding-box diagonal.
    size: f64,
}

fn mesh_facts(scene: &Scene, base: &Path) -> Result<MeshFacts> {
    let data = crate::model::build_mesh(scene, base)?;
    let sel = crate::selection::Selections::new(scene, &data, base);
    let mut extents = Vec::new();
    for name in scene.selection.keys() {
        let Ok(nodes) = sel.nodes(name, "tetfem study") else { continue };
        let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
        for &n in &nodes {
            let p = data.mesh.vertices()[n];
            for c in 0..3 {
                lo[c] = lo[c].min(p[c]);
                hi[c] = hi[c].max(p[c]);
            }
        }
        extents.push((name.clone(), lo, hi));
    }
    let node_counts = scene
        .load
        .iter()
        .map(|l| match (&l.node_force, &l.selection) {
            (Some(_), Some(name)) => sel.nodes(name, "a node_force load").map(|n| Some(n.len())),
            _ => Ok(None),
        })
        .collect::<Result<_>>()?;
    let (lo, hi) = data.mesh.bounding_box();
    Ok(MeshFacts { extents, node_counts, size: (hi - lo).norm() })
}

/// Warnings for selections whose node sets cover a different region at a finer level than
/// at level 0: a shape the coarse mesh does not resolve (a slab thinner than a cell, a box
/// edge between two node rows) changes the problem as the mesh refines, and the error
/// estimates then measure that change, not the discretization error.
fn selection_drift(coarse: &[Extent], fine: &[Extent], level: usize, size: f64) -> Vec<String> {
    let axis = ["x", "y", "z"];
    let mut warnings = Vec::new();
    for (name, lo, hi) in fine {
        let Some((_, lo0, hi0)) = coarse.iter().find(|c| &c.0 == name) else { continue };
        for c in 0..3 {
            let d = (lo[c] - lo0[c]).abs().max((hi[c] - hi0[c]).abs());
            if d > 1e-6 * size {
                warnings.push(format!(
                    "selection \"{name}\" spans {} {:.6}…{:.6} at level {level} but {:.6}…{:.6} at level 0: \
                     its shape is finer than the coarse mesh, so refining changes the problem and the error \
                     estimates include that change; select by `side`, or put the shape's edges on the coarse \
                     mesh's node planes",
                    axis[c], lo[c], hi[c], lo0[c], hi0[c]
                ));
                break;
            }
        }
    }
    warnings
}

fn absolute(base: &Path, p: &Path) -> PathBuf {
    let joined = base.join(p);
    std::fs::canonicalize(&joined).unwrap_or(joined)
}

/// Scales the `a` (maximum volume) switch of TetGen switches.
fn scale_max_volume(switches: &str, factor: f64) -> Result<String> {
    let Some(pos) = switches.find('a') else {
        bail!("tetfem study: TetGen switches {switches:?} have no maximum volume `a…` to refine; add one (e.g. a0.1)");
    };
    let rest = &switches[pos + 1..];
    let end = rest
        .find(|c: char| !(c.is_ascii_digit() || c == '.' || c == 'e' || c == 'E' || c == '-'))
        .unwrap_or(rest.len());
    let value: f64 = rest[..end].parse().with_context(|| format!("TetGen switches {switches:?}: a needs a number"))?;
    Ok(format!("{}a{:e}{}", &switches[..pos], value * factor, &rest[end..]))
}

/// What `--probe NAME.QUANTITY` can follow.
const PROBE_QUANTITIES: [&str; 6] = ["ux", "uy", "uz", "u", "von_mises", "von_mises_element"];

/// A `[probe.NAME]` quantity from an analysis's summary, with its name for the table.
fn probe_quantity(a: &serde_json::Value, name: &str, quantity: &str) -> (String, f64) {
    let p = &a["probes"][name];
    let point = p.get("point_m").is_some();
    let component = |c: usize| {
        if point { p["displacement_m"][c].as_f64() } else { p["mean_displacement_m"][c].as_f64() }.unwrap_or(f64::NAN)
    };
    let axis = |c: usize| ["x", "y", "z"][c];
    match quantity {
        "ux" | "uy" | "uz" => {
            let c = usize::from(quantity.as_bytes()[1] - b'x');
            let what = if point { "" } else { "mean " };
            (format!("{what}u_{} of {name} [m]", axis(c)), component(c))
        }
        "u" if point => (format!("|u| at {name} [m]"), get(p, &["displacement_magnitude_m"])),
        "u" => (format!("mean |u| of {name} [m]"), get(p, &["displacement_magnitude_m", "mean"])),
        "von_mises" if point => {
            let recovered = get(p, &["stress_recovered", "von_mises_pa"]);
            if recovered.is_nan() {
                (format!("element von Mises at {name} [Pa]"), get(p, &["stress_element", "von_mises_pa"]))
            } else {
                (format!("recovered von Mises at {name} [Pa]"), recovered)
            }
        }
        "von_mises" => {
            (format!("max recovered von Mises over {name} [Pa]"), get(p, &["von_mises_recovered_pa", "max"]))
        }
        _ => (format!("element von Mises at {name} [Pa]"), get(p, &["stress_element", "von_mises_pa"])),
    }
}

fn get(v: &serde_json::Value, path: &[&str]) -> f64 {
    path.iter().fold(v, |v, k| &v[*k]).as_f64().unwrap_or(f64::NAN)
}

/// The flags that stand in for scene keys, checked as those keys are
/// ([`crate::validate::problems`] on the scene with the flag's value), before any run.
fn check_args(args: &StudyArgs, scene: &Scene) -> Result<()> {
    if args.levels == Some(0) {
        bail!("--levels 0: must be at least 1 (level 0 is the scene's own mesh; each further level halves its size)");
    }
    let mut lines = Vec::new();
    let mut probe_lines = Vec::new();
    let mut flagged = |s: &Scene, key: &str, flag: &str| {
        for p in crate::validate::problems(s).into_iter().filter(|p| p.key() == key) {
            lines.push(format!("{flag} {}: {}", p.value, p.allowed));
        }
    };
    if let Some(probe) = &args.probe {
        if let Some((name, quantity)) = probe.split_once('.') {
            if !scene.probe.contains_key(name) {
                let known: Vec<&String> = scene.probe.keys().collect();
                probe_lines.push(format!("--probe {probe}: the scene has no [probe.{name}] (its probes: {known:?})"));
            } else if !PROBE_QUANTITIES.contains(&quantity) {
                probe_lines
                    .push(format!("--probe {probe}: the quantity must be one of {}", PROBE_QUANTITIES.join(", ")));
            } else if quantity == "von_mises_element" && scene.probe[name].point.is_none() {
                probe_lines.push(format!(
                    "--probe {probe}: von_mises_element is a point probe's; [probe.{name}] is a selection"
                ));
            }
        } else {
            let mut s = scene.clone();
            s.output.probe = Some(probe.clone());
            flagged(&s, "[output] probe", "--probe");
        }
    }
    for &rtol in &args.rtol {
        let mut s = scene.clone();
        s.analysis.rtol = rtol;
        flagged(&s, "[analysis] rtol", "--rtol");
    }
    if !args.dt.is_empty() {
        if scene.dynamics.is_none() {
            bail!("--dt compares time steps of a motion: the scene has no [dynamics]");
        }
        if let Some(levels) = args.levels.filter(|&l| l > 1) {
            bail!("--dt and --levels {levels}: a study refines one of space and time; give one of them");
        }
        if let Some(bad) = args.dt.iter().find(|dt| !(**dt > 0.0 && dt.is_finite())) {
            bail!("--dt {bad}: a time step must be positive, in seconds");
        }
        if let Some(w) = args.dt.windows(2).find(|w| (w[1] - 0.5 * w[0]).abs() > 1e-9 * w[0]) {
            bail!(
                "--dt {}, {}: each time step must be half the one before (the error estimates compare levels that \
                 halve), e.g. --dt {},{},{}",
                w[0],
                w[1],
                w[0],
                0.5 * w[0],
                0.25 * w[0]
            );
        }
    }
    lines.extend(probe_lines);
    match lines.as_slice() {
        [] => Ok(()),
        [one] => bail!("{one}"),
        many => bail!("{} flags are not allowed:\n  {}", many.len(), many.join("\n  ")),
    }
}

/// `tetfem study`.
pub fn study(args: &StudyArgs) -> Result<ExitCode> {
    let scene = Scene::read(&args.scene)?;
    check_args(args, &scene)?;
    let base = args.scene.parent().map(Path::to_path_buf).unwrap_or_default();
    let out = args.out.clone().unwrap_or_else(|| scene.output.directory.join("study"));
    crate::validate::output_dir_writable(&out, if args.out.is_some() { "--out" } else { "[output] directory" })?;
    // Every run and file of the study goes into a staging folder swapped in at the end, so
    // `out` holds one complete study; a second study into it fails at once.
    let set = crate::run::begin_outputs(&out)?;
    let staging = set.staging().to_path_buf();
    let models: Vec<AnalysisModel> = if args.models.is_empty() {
        scene.analysis.model.to_vec()
    } else {
        args.models
            .iter()
            .map(|m| if *m == ModelArg::Linear { AnalysisModel::Linear } else { AnalysisModel::Nonlinear })
            .collect()
    };
    let models = unique(models);
    let rtols = unique(if args.rtol.is_empty() { vec![scene.analysis.rtol] } else { args.rtol.clone() });
    let probe = args.probe.clone().or_else(|| scene.output.probe.clone());
    let exe = std::env::current_exe().context("finding the tetfem executable")?;
    let mut warnings = Vec::new();
    // Each level's scene is made once, when a knob first reaches it (so a level that
    // --max-dofs skips is never built), and its selections compared with level 0's.
    let levels = args.levels.unwrap_or(if args.dt.is_empty() { 3 } else { 1 });
    let coarse = if levels > 1 { Some(mesh_facts(&scene, &base)?) } else { None };
    let mut level_scenes: Vec<Option<Scene>> = vec![None; levels];
    let mut rows: Vec<Row> = Vec::new();
    let solvers: Vec<SolverKind> = if args.solvers.is_empty() {
        vec![scene.analysis.solver]
    } else {
        args.solvers
            .iter()
            .map(|s| match s {
                SolverArg::Direct => SolverKind::Direct,
                SolverArg::Cg => SolverKind::ConjugateGradient,
                SolverArg::Amg => SolverKind::Multigrid,
            })
            .collect()
    };
    let solvers = unique(solvers);
    let orders = unique(if args.orders.is_empty() { vec![scene.mesh.order] } else { args.orders.clone() });
    let formulations: Vec<FormulationKind> = if args.formulations.is_empty() {
        vec![scene.analysis.formulation]
    } else {
        args.formulations
            .iter()
            .map(|f| match f {
                FormulationArg::Displacement => FormulationKind::Displacement,
                FormulationArg::Mixed => FormulationKind::Mixed,
                FormulationArg::LinearPressure => FormulationKind::LinearPressure,
                FormulationArg::ContinuousPressure => FormulationKind::ContinuousPressure,
            })
            .collect()
    };
    let formulations = unique(formulations);
    let mut knobs = Vec::new();
    for &model in &models {
        for &rtol in &rtols {
            if model == AnalysisModel::Linear && rtol != rtols[0] {
                continue;
            }
            for &solver in &solvers {
                for &order in &orders {
                    for &formulation in &formulations {
                        if !formulation.to_assembly().on_linear_tets() && order == 1 {
                            // A 10-node formulation only.
                            continue;
                        }
                        let mut name = match model {
                            AnalysisModel::Linear => "linear".to_string(),
                            AnalysisModel::Nonlinear if rtols.len() > 1 => format!("nonlinear rtol={rtol:e}"),
                            AnalysisModel::Nonlinear => "nonlinear".to_string(),
                        };
                        if solvers.len() > 1 {
                            name.push_str(match solver {
                                SolverKind::Direct => " direct",
                                SolverKind::Auto => " auto",
                                SolverKind::Multigrid => " amg",
                                SolverKind::Lu => " lu",
                                SolverKind::ConjugateGradient => " cg",
                                SolverKind::Petsc => " petsc",
                            });
                        }
                        if orders.len() > 1 {
                            name.push_str(if order == 1 { " P1" } else { " P2" });
                        }
                        if formulations.len() > 1 {
                            name.push(' ');
                            name.push_str(formulation.to_assembly().name());
                        }
                        knobs.push((name, model, rtol, solver, order, formulation));
                    }
                }
            }
        }
    }
    {
        // The levels: the mesh refined, or with --dt the scene's mesh at each time step.
        let sweep: Vec<(usize, Option<f64>)> = if args.dt.is_empty() {
            (0..levels).map(|l| (l, None)).collect()
        } else {
            args.dt.iter().map(|&dt| (0, Some(dt))).collect()
        };
        for (knob, model, rtol, solver, order, formulation) in knobs {
            for (level, &(mesh_level, dt)) in sweep.iter().enumerate() {
                let previous = rows.iter().find(|r| r.knob == knob && r.level + 1 == level).map(|r| r.free_dofs);
                if let (Some(max), Some(prev)) = (args.max_dofs, previous) {
                    if 8 * prev > max {
                        let skip = format!(
                            "{knob}: level {level} and finer skipped: about {} free DOFs expected (8× level {}), \
                             above --max-dofs {max}",
                            8 * prev,
                            level - 1
                        );
                        if !args.quiet {
                            errln!("study: {skip}");
                        }
                        warnings.push(skip);
                        break;
                    }
                }
                let tag = format!("{}-level{level}", knob.replace([' ', '='], "_"));
                let dir = staging.join(&tag);
                std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
                if level_scenes[mesh_level].is_none() {
                    let (s, fine) = refined(&scene, &base, mesh_level, &staging, coarse.as_ref())?;
                    if let (Some(coarse), Some(fine)) = (&coarse, fine) {
                        for w in selection_drift(&coarse.extents, &fine.extents, mesh_level, coarse.size) {
                            errln!("warning: {w}");
                            warnings.push(w);
                        }
                    }
                    level_scenes[mesh_level] = Some(s);
                }
                let mut s = level_scenes[mesh_level].clone().expect("made above");
                let mut expected_order = expected_displacement_order(order);
                if let (Some(dt), Some(d)) = (dt, s.dynamics.as_mut()) {
                    d.dt = dt;
                    // One checkpointless run per step size.
                    d.checkpoint_every = None;
                    expected_order =
                        if d.integrator == crate::scene::IntegratorKind::BackwardEuler { 1.0 } else { 2.0 };
                }
                s.analysis.model = OneOrMany::One(model);
                s.analysis.rtol = rtol;
                s.analysis.solver = solver;
                s.mesh.order = order;
                s.analysis.formulation = formulation;
                // The scene names where its results end up, so it can be run again from there;
                // this study's run writes them into the staging folder (`--out`).
                s.output.directory = out.join(&tag);
                if let Some(file) = &s.mesh.file {
                    if file.parent() == Some(staging.as_path()) {
                        // A refined mesh of this study, beside the scene's folder in either place.
                        s.mesh.file = Some(Path::new("..").join(file.file_name().expect("a mesh file name")));
                    }
                }
                s.output.vtu = false;
                s.output.surface_stl = false;
                s.output.picture = false;
                s.output.course_stl = false;
                s.output.tetgen = false;
                if !probe.as_deref().is_some_and(|p| p.contains('.')) {
                    s.output.probe = probe.clone();
                }
                let scene_path = dir.join("scene.toml");
                let text = toml::to_string(&s).context("writing a study scene")?;
                tetfem_io::write_atomic(&scene_path, |w| w.write_all(text.as_bytes()))?;
                if !args.quiet {
                    errln!("study: {knob}, level {level} ...");
                }
                let status = Command::new(&exe)
                    .args(["run", "--quiet", "--out"])
                    .arg(&dir)
                    .args(crate::memory::child_args())
                    .arg(&scene_path)
                    .status()
                    .with_context(|| format!("running {}", scene_path.display()))?;
                let summary_file = ["summary.json", "summary.partial.json", "summary.unconverged.json"]
                    .iter()
                    .map(|f| dir.join(f))
                    .find(|p| p.exists());
                let Some(summary_file) = summary_file else {
                    bail!(
                        "study run {tag} ({knob}, level {level}) failed ({status}); its error is printed above; \
                         nothing was written to {}",
                        out.display()
                    );
                };
                let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&summary_file)?)?;
                let a = &v["analyses"][0];
                let (qoi_name, qoi) = match &probe {
                    Some(p) if p.contains('.') => {
                        let (name, quantity) = p.split_once('.').expect("a dot");
                        probe_quantity(a, name, quantity)
                    }
                    Some(name) => (format!("|mean u| of {name} [m]"), get(a, &["probe", "magnitude_m"])),
                    None => ("max |u| [m]".to_string(), get(a, &["max_displacement_m"])),
                };
                let r = [0, 1, 2].map(|c| a["total_reaction_n"][c].as_f64().unwrap_or(f64::NAN));
                rows.push(Row {
                    knob: knob.clone(),
                    level,
                    relative_h: match dt {
                        Some(dt) => dt / args.dt[0],
                        None => 1.0 / (1usize << level) as f64,
                    },
                    dt_s: dt,
                    expected_order,
                    vertices: v["mesh"]["vertices"].as_u64().unwrap_or(0) as usize,
                    tets: v["mesh"]["tets"].as_u64().unwrap_or(0) as usize,
                    free_dofs: a["free_dofs"].as_u64().unwrap_or(0) as usize,
                    element_order: order,
                    formulation: formulation.to_assembly().name(),
                    converged: a["status"]["status"] == "converged",
                    newton_iterations: a["newton_iterations"].as_u64().unwrap_or(0) as usize,
                    cg_iterations: a["cg_iterations"].as_u64().unwrap_or(0) as usize,
                    time_total_s: get(&v, &["wall_time_s", "total"]),
                    time_assembly_s: get(a, &["wall_time_s", "assembly"]),
                    time_factorization_s: get(a, &["wall_time_s", "factorization"]),
                    time_solve_s: get(a, &["wall_time_s", "solve"]),
                    peak_memory_bytes: v["peak_memory_bytes"].as_u64().unwrap_or(0),
                    qoi_name,
                    qoi,
                    max_displacement_m: get(a, &["max_displacement_m"]),
                    max_von_mises_pa: get(a, &["max_von_mises_pa"]),
                    reaction_n: (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]).sqrt(),
                    error_vs_finest: None,
                    error_richardson: None,
                    observed_order: None,
                    order_used: None,
                });
            }
        }
    }
    let estimates = estimate_errors(&mut rows);
    write_csv(&staging.join("study.csv"), &rows)?;
    tetfem_io::write_atomic(staging.join("study.json"), |w| {
        serde_json::to_writer_pretty(
            &mut *w,
            &serde_json::json!({
                "scene": args.scene,
                "warnings": warnings,
                "rows": rows,
                "estimates": estimates.iter().map(|e| {
                    let c = &e.convergence;
                    serde_json::json!({
                        "knob": e.knob,
                        "trust": format!("{:?}", c.trust),
                        "observed_order": c.observed_order,
                        "order_used": c.order_used,
                        "expected_order": c.expected_order,
                        "note": c.trust.describe(c.observed_order, c.expected_order),
                    })
                }).collect::<Vec<_>>(),
            }),
        )?;
        w.write_all(b"\n")
    })?;
    crate::plot::error_vs_time(&staging.join("study.svg"), &staging.join("study.png"), &rows_for_plot(&rows))?;
    set.commit(is_study_entry).with_context(|| format!("putting the study in place in {}", out.display()))?;
    crate::console::out(format_args!("{}", table(&rows, &estimates)));
    for w in &warnings {
        outln!("warning: {w}");
    }
    outln!("wrote {}/study.csv, study.json, study.svg and study.png", out.display());
    let unconverged = rows.iter().filter(|r| !r.converged).count();
    if unconverged > 0 {
        errln!(
            "error: {unconverged} of the study's {} runs did not converge (rows marked NOT CONVERGED); their \
             error estimates are not to be trusted",
            rows.len()
        );
        return Ok(ExitCode::from(crate::EXIT_UNCONVERGED));
    }
    Ok(ExitCode::SUCCESS)
}

/// Whether `name` is an entry `tetfem study` writes into its folder: the previous study,
/// which a new one replaces whole (its files, the refined meshes `mesh-levelN.mesh` and a
/// folder `KNOB-levelN` per run).
fn is_study_entry(name: &str) -> bool {
    let level_number = |n: &str| !n.is_empty() && n.bytes().all(|b| b.is_ascii_digit());
    matches!(name, "study.csv" | "study.json" | "study.svg" | "study.png")
        || name.strip_prefix("mesh-level").and_then(|r| r.strip_suffix(".mesh")).is_some_and(level_number)
        || name.rsplit_once("-level").is_some_and(|(knob, n)| !knob.is_empty() && level_number(n))
}

/// The error model of one knob: how its estimates were made.
#[derive(Debug, Clone)]
struct Estimate {
    knob: String,
    convergence: Convergence,
}

/// Errors against the finest level and by Richardson extrapolation, per knob.
fn estimate_errors(rows: &mut [Row]) -> Vec<Estimate> {
    let knobs: Vec<String> = rows.iter().map(|r| r.knob.clone()).fold(Vec::new(), |mut v, k| {
        if !v.contains(&k) {
            v.push(k);
        }
        v
    });
    let mut estimates = Vec::new();
    for knob in knobs {
        let idx: Vec<usize> = (0..rows.len()).filter(|&i| rows[i].knob == knob).collect();
        let q: Vec<f64> = idx.iter().map(|&i| rows[i].qoi).collect();
        let convergence = analyze(&q, rows[idx[0]].expected_order);
        for (k, &i) in idx.iter().enumerate() {
            rows[i].error_vs_finest = convergence.error_vs_finest[k];
            rows[i].error_richardson = convergence.error_richardson[k];
            rows[i].observed_order = convergence.observed_order;
            rows[i].order_used = convergence.order_used;
        }
        estimates.push(Estimate { knob, convergence });
    }
    estimates
}

/// The plot's curves: Richardson errors where the knob has them, else (labelled so) the
/// difference to the finest level, which is only a lower bound.
fn rows_for_plot(rows: &[Row]) -> Vec<crate::plot::LevelSeries> {
    let mut series: Vec<crate::plot::LevelSeries> = Vec::new();
    for r in rows {
        let richardson = rows.iter().any(|o| o.knob == r.knob && o.error_richardson.is_some());
        let (err, label) = if richardson {
            (r.error_richardson, r.knob.clone())
        } else {
            (r.error_vs_finest, format!("{} (vs finest level)", r.knob))
        };
        let Some(err) = err else { continue };
        if err.is_nan() || err <= 0.0 {
            continue;
        }
        match series.iter_mut().find(|s| s.0 == label) {
            Some(s) => s.1.push((r.time_total_s, err, r.level)),
            None => series.push((label, vec![(r.time_total_s, err, r.level)])),
        }
    }
    series
}

fn write_csv(path: &Path, rows: &[Row]) -> Result<()> {
    let opt = |v: Option<f64>| v.map(|x| format!("{x:e}")).unwrap_or_default();
    tetfem_io::write_atomic(path, |w| {
        writeln!(
            w,
            "knob,level,relative_h,dt_s,vertices,tets,free_dofs,element_order,formulation,converged,newton_iterations,cg_iterations,time_total_s,time_assembly_s,\
             time_factorization_s,time_solve_s,peak_memory_bytes,qoi_name,qoi,max_displacement_m,max_von_mises_pa,\
             reaction_n,error_vs_finest,error_richardson,observed_order,order_used"
        )?;
        for r in rows {
            writeln!(
                w,
                "{},{},{},{},{},{},{},{},{},{},{},{},{:e},{:e},{:e},{:e},{},\"{}\",{:e},{:e},{:e},{:e},{},{},{},{}",
                r.knob,
                r.level,
                r.relative_h,
                opt(r.dt_s),
                r.vertices,
                r.tets,
                r.free_dofs,
                r.element_order,
                r.formulation,
                r.converged,
                r.newton_iterations,
                r.cg_iterations,
                r.time_total_s,
                r.time_assembly_s,
                r.time_factorization_s,
                r.time_solve_s,
                r.peak_memory_bytes,
                r.qoi_name,
                r.qoi,
                r.max_displacement_m,
                r.max_von_mises_pa,
                r.reaction_n,
                opt(r.error_vs_finest),
                opt(r.error_richardson),
                opt(r.observed_order),
                opt(r.order_used)
            )?;
        }
        Ok(())
    })?;
    Ok(())
}

fn mb(bytes: f64) -> String {
    if bytes >= 1e9 {
        format!("{:.1} GB", bytes / 1e9)
    } else {
        format!("{:.0} MB", bytes / 1e6)
    }
}

/// The table a person reads, and the cost of each accuracy target.
fn table(rows: &[Row], estimates: &[Estimate]) -> String {
    let mut s = String::new();
    let qoi = rows.first().map(|r| r.qoi_name.clone()).unwrap_or_default();
    s.push_str(&format!("quantity of interest: {qoi}\n"));
    let steps: Vec<String> = rows
        .iter()
        .filter(|r| r.knob == rows[0].knob)
        .filter_map(|r| r.dt_s.map(|dt| format!("level {}: dt = {dt:e} s", r.level)))
        .collect();
    if !steps.is_empty() {
        s.push_str(&format!("levels are time steps on the scene's mesh: {}\n", steps.join(", ")));
    }
    // Knob names grow with each axis compared ("nonlinear P1 displacement"): the column fits the longest.
    let width = rows.iter().map(|r| r.knob.chars().count()).max().unwrap_or(0).max(25);
    s.push_str(&format!(
        "{:<width$} level  free DOFs   time [s]   memory     QoI            err vs finest  err (Richardson)\n",
        "knob"
    ));
    for r in rows {
        let e = |v: Option<f64>| v.map(|x| format!("{:.3e}", x)).unwrap_or_else(|| "-".into());
        s.push_str(&format!(
            "{:<width$} {:>5} {:>10} {:>10.3} {:>9} {:>14.6e} {:>14} {:>14}{}\n",
            r.knob,
            r.level,
            r.free_dofs,
            r.time_total_s,
            mb(r.peak_memory_bytes as f64),
            r.qoi,
            e(r.error_vs_finest),
            e(r.error_richardson),
            if r.converged { "" } else { "  NOT CONVERGED" }
        ));
    }
    for est in estimates {
        let rs: Vec<&Row> = rows.iter().filter(|r| r.knob == est.knob).collect();
        let c = &est.convergence;
        s.push_str(&format!("{}: {}\n", est.knob, c.trust.describe(c.observed_order, c.expected_order)));
        let Some(p) = c.order_used else { continue };
        let last = rs.last().unwrap();
        let prev = rs[rs.len() - 2];
        let time_growth = (last.time_total_s / prev.time_total_s).max(1.0);
        let mem_growth = (last.peak_memory_bytes as f64 / prev.peak_memory_bytes.max(1) as f64).max(1.0);
        for target in [1e-2, 1e-3] {
            let measured = rs.iter().find(|r| r.error_richardson.is_some_and(|e| e <= target));
            let line = match measured {
                Some(r) => format!("level {}, {:.2} s, {}", r.level, r.time_total_s, mb(r.peak_memory_bytes as f64)),
                None => {
                    let e = last.error_richardson.unwrap_or(f64::NAN);
                    let extra = tetfem_study::further_levels(e, target, p);
                    format!(
                        "level {}, {:.3} s, {} (estimated from ×{:.1} time and ×{:.1} memory per level)",
                        last.level as i32 + extra,
                        last.time_total_s * time_growth.powi(extra),
                        mb(last.peak_memory_bytes as f64 * mem_growth.powi(extra)),
                        time_growth,
                        mem_growth
                    )
                }
            };
            s.push_str(&format!("  to be within {}: {line}\n", if target == 1e-2 { "1 %" } else { "0.1 %" }));
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rows(qs: &[f64]) -> Vec<Row> {
        qs.iter()
            .enumerate()
            .map(|(level, &qoi)| Row {
                knob: "k".into(),
                level,
                relative_h: 1.0 / (1usize << level) as f64,
                dt_s: None,
                expected_order: 2.0,
                vertices: 0,
                tets: 0,
                free_dofs: 0,
                element_order: 1,
                formulation: "displacement",
                converged: true,
                newton_iterations: 0,
                cg_iterations: 0,
                time_total_s: 10f64.powi(level as i32),
                time_assembly_s: 0.0,
                time_factorization_s: 0.0,
                time_solve_s: 0.0,
                peak_memory_bytes: 1 << (20 + 3 * level),
                qoi_name: "q".into(),
                qoi,
                max_displacement_m: 0.0,
                max_von_mises_pa: 0.0,
                reaction_n: 0.0,
                error_vs_finest: None,
                error_richardson: None,
                observed_order: None,
                order_used: None,
            })
            .collect()
    }

    #[test]
    fn a_study_replaces_its_own_entries_only() {
        for name in ["study.csv", "study.png", "mesh-level2.mesh", "linear-level0", "nonlinear_rtol_1e-6_P2-level12"] {
            assert!(is_study_entry(name), "{name}");
        }
        for name in ["notes.txt", "mesh-level.mesh", "mesh-levelx.mesh", "-level1", "linear-level", "study.toml"] {
            assert!(!is_study_entry(name), "{name}");
        }
    }

    /// q = 1 + h²: each row gets its level's Richardson error, and the table the cost of
    /// reaching 1 % and 0.1 % (the analysis itself is tested in tetfem-study).
    #[test]
    fn rows_carry_the_estimates_and_the_table_their_cost() {
        let mut r = rows(&[1.0 + 1.0, 1.0 + 0.25, 1.0 + 0.0625]);
        let e = estimate_errors(&mut r);
        assert_eq!(e[0].convergence.trust, tetfem_study::Trust::Asymptotic);
        for (row, exact) in r.iter().zip([1.0, 0.25, 0.0625]) {
            assert!((row.error_richardson.unwrap() - exact).abs() < 1e-12, "{:?}", row.error_richardson);
            assert!((row.observed_order.unwrap() - 2.0).abs() < 1e-12);
        }
        assert_eq!(r[2].error_vs_finest, None);
        assert_eq!(r[0].error_vs_finest, Some((2.0 - 1.0625) / 1.0625));
        // 6.25 % at level 2; order 2 reaches 1 % two levels on (0.39 %) and 0.1 % three on (0.098 %),
        // with time ×10 and memory ×8 per level.
        let t = table(&r, &e);
        assert!(t.contains("within 1 %: level 4, 10000.000 s"), "{t}");
        assert!(t.contains("within 0.1 %: level 5, 100000.000 s"), "{t}");
    }

    /// The linear 20×8×8 reference beam's max |u| (0.1294, 0.12475, 0.12483): no cost estimates.
    #[test]
    fn oscillating_sequences_get_no_cost_estimate() {
        let mut r = rows(&[1.294301e-1, 1.247511e-1, 1.248277e-1]);
        let e = estimate_errors(&mut r);
        assert!(r.iter().all(|r| r.error_richardson.is_none()));
        let t = table(&r, &e);
        assert!(t.contains("not yet in the asymptotic range") && !t.contains("to be within"), "{t}");
    }
}
