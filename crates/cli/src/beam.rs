//! `tetfem beam`: the cantilever experiment of the original reference code, with the same
//! rules and outputs, so scripts and reference results can rely on it. It is a scene built
//! from the flags and run through the same stages as `tetfem run`, with the reference
//! code's summary.

use crate::console::errln;
use crate::report::{argmax, magnitudes, peak_memory_bytes, Progress};
use crate::results::Picture;
use crate::scene::{
    AnalysisModel, AnalysisSpec, BoxRegionSpec, BoxSpec, Component, FixSpec, LengthUnit, LoadSpec, MaterialModel,
    MaterialSpec, MeshSpec, OneOrMany, OutputSpec, Scene, SelectionSpec, SolverKind, SplitSpec,
};
use crate::selection::Selections;
use anyhow::{bail, Context, Result};
use clap::{Args, ValueEnum};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;
use tetfem_assembly::{Assembler, DofMap, ReducedMatrix};
use tetfem_material::Lame;
use tetfem_solve::{Ordering, Preconditioner, Status, Timings};

/// `--dump-k` refuses matrices larger than this: a dense text matrix grows as n².
const DUMP_K_MAX_DOFS: usize = 3000;

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Model {
    /// Small-strain linear elasticity: one sparse solve.
    Linear,
    /// Compressible Neo-Hookean: Newton's method.
    Neohookean,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Split {
    /// Five tets per cube, mirrored in alternate cubes: a conforming mesh.
    Conforming,
    /// The course code's split, the same in every cube (not conforming).
    Legacy5,
    /// Six tets around each cube's main diagonal (Kuhn's split), conforming.
    Kuhn,
}

/// `--solver`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum SolverArg {
    /// Sparse Cholesky.
    Direct,
    /// Conjugate gradients with incomplete Cholesky.
    Cg,
    /// Conjugate gradients with Jacobi.
    CgJacobi,
    /// Conjugate gradients with smoothed-aggregation multigrid.
    Amg,
    /// PETSc's CG with GAMG over MPI (`mpirun -n N tetfem beam --solver petsc`; a tetfem
    /// built with `--features petsc`).
    Petsc,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum OrderingArg {
    /// Nested dissection for large systems, AMD for small ones.
    Auto,
    /// METIS nested dissection.
    Nd,
    /// Approximate minimum degree.
    Amd,
}

/// Arguments of `tetfem beam`.
#[derive(Debug, Args)]
pub struct BeamArgs {
    /// Grid vertex counts along x, y, z.
    #[arg(long, num_args = 3, value_names = ["NX", "NY", "NZ"], default_values_t = [20, 8, 8])]
    vertices: Vec<usize>,
    /// Grid spacing h in metres.
    #[arg(long, default_value_t = 0.025, allow_negative_numbers = true)]
    spacing: f64,
    /// Young's modulus E in pascals.
    #[arg(long, default_value_t = 1e7, allow_negative_numbers = true)]
    youngs: f64,
    /// Poisson's ratio ν.
    #[arg(long, default_value_t = 0.45, allow_negative_numbers = true)]
    poisson: f64,
    /// Force in newtons along z on each loaded vertex.
    #[arg(long, default_value_t = -50.0, allow_negative_numbers = true)]
    node_force: f64,
    /// Material model.
    #[arg(long, value_enum, default_value_t = Model::Linear)]
    model: Model,
    /// How grid cubes are split into tets.
    #[arg(long, value_enum, default_value_t = Split::Conforming)]
    split: Split,
    /// Fill-reducing ordering of the sparse Cholesky factorization.
    #[arg(long, value_enum, default_value_t = OrderingArg::Auto)]
    ordering: OrderingArg,
    /// Linear solver: sparse Cholesky, or conjugate gradients (incomplete Cholesky or
    /// Jacobi preconditioner).
    #[arg(long, value_enum, default_value_t = SolverArg::Direct)]
    solver: SolverArg,
    /// Conjugate gradients: relative residual tolerance per linear solve.
    #[arg(long, default_value_t = 1e-10)]
    cg_rtol: f64,
    /// Relative residual tolerance of Newton's method.
    #[arg(long, default_value_t = 1e-9)]
    rtol: f64,
    /// Newton iterations allowed per load step.
    #[arg(long, default_value_t = 50)]
    max_iterations: usize,
    /// Apply the load in this many equal increments (Newton only).
    #[arg(long, default_value_t = 1)]
    load_steps: usize,
    /// Output directory.
    #[arg(long, default_value = "out/beam")]
    out: PathBuf,
    /// Write the reduced stiffness matrix at rest as dense text (at most 3000 DOFs).
    #[arg(long, value_name = "FILE")]
    dump_k: Option<PathBuf>,
    /// No progress or tables on stderr.
    #[arg(long, short)]
    quiet: bool,
}

#[derive(Debug, Serialize)]
struct StageTimes {
    mesh: f64,
    setup: f64,
    assembly: f64,
    analysis: f64,
    factorization: f64,
    solve: f64,
    residual: f64,
    output: f64,
    total: f64,
}

#[derive(Debug, Serialize)]
struct Summary<'a> {
    tetfem_version: &'static str,
    command: &'static str,
    status: &'a Status,
    /// The load factor the result is in equilibrium with: 1, or less for a partial one.
    load_factor_reached: f64,
    vertices: usize,
    tets: usize,
    free_dofs: usize,
    fixed_vertices: usize,
    loaded_vertices: usize,
    total_load_n: [f64; 3],
    model: Model,
    split: Split,
    youngs_pa: f64,
    poisson: f64,
    lame: Lame,
    spacing_m: f64,
    grid: [usize; 3],
    ordering: Option<Ordering>,
    factor_nonzeros: usize,
    solver: &'a str,
    /// `--solver petsc`: the MPI processes and the partition of the mesh among them.
    #[serde(skip_serializing_if = "Option::is_none")]
    distributed: Option<serde_json::Value>,
    cg_iterations: usize,
    iterations: usize,
    final_residual_n: f64,
    max_displacement_m: f64,
    max_displacement_vertex: usize,
    wall_time_s: StageTimes,
    peak_memory_bytes: Option<u64>,
    newton_log: Vec<crate::report::LogEntry<'a>>,
    files: Vec<String>,
}

/// The reference beam as a scene: a box of `--vertices` at `--spacing`, clamped where
/// x ≤ h/2, with `--node-force` along z on every vertex with x > (⌊NX/2⌋ − 1)·h − h/2 and
/// z < h/2, and the reference code's outputs.
fn beam_scene(args: &BeamArgs, [nx, ny, nz]: [usize; 3]) -> Scene {
    let h = args.spacing;
    // Each rule's threshold lies half a cell from the nearest vertex plane, so the boxes
    // pick the same vertices as the reference code's comparisons; the far corners are beyond the
    // grid.
    let far = [nx, ny, nz].map(|n| n as f64 * h);
    let load_x = ((nx / 2) as f64 - 1.0) * h - h / 2.0;
    let region = |min: [f64; 3], max: [f64; 3]| SelectionSpec {
        aabb: Some(BoxRegionSpec { min, max }),
        ..SelectionSpec::default()
    };
    let selection = [
        (FIXED.to_string(), region([-h, -h, -h], [h / 2.0, far[1], far[2]])),
        (LOADED.to_string(), region([load_x, -h, -h], [far[0], far[1], h / 2.0])),
    ];
    let (material, analysis) = match args.model {
        Model::Linear => (MaterialModel::Linear, AnalysisModel::Linear),
        Model::Neohookean => (MaterialModel::Neohookean, AnalysisModel::Nonlinear),
    };
    Scene {
        mesh: MeshSpec {
            grid: Some(BoxSpec {
                vertices: [nx, ny, nz],
                spacing: h,
                split: match args.split {
                    Split::Conforming => SplitSpec::Conforming,
                    Split::Legacy5 => SplitSpec::Legacy5,
                    Split::Kuhn => SplitSpec::Kuhn,
                },
            }),
            file: None,
            format: None,
            stl: None,
            voxel_size: None,
            voxels: None,
            tetgen: None,
            unit: LengthUnit::M,
            scale: 1.0,
            translate: [0.0; 3],
            order: 1,
        },
        selection: selection.into_iter().collect(),
        material: vec![MaterialSpec {
            name: Some("beam".into()),
            model: material,
            youngs: Some(args.youngs),
            poisson: Some(args.poisson),
            ..MaterialSpec::default()
        }],
        fix: vec![FixSpec {
            selection: FIXED.into(),
            components: vec![Component::X, Component::Y, Component::Z],
            displacement: [0.0; 3],
            ramp: None,
            history: None,
        }],
        load: vec![LoadSpec {
            selection: Some(LOADED.into()),
            node_force: Some([0.0, 0.0, args.node_force]),
            ..LoadSpec::default()
        }],
        analysis: AnalysisSpec {
            model: OneOrMany::One(analysis),
            load_steps: args.load_steps,
            rtol: args.rtol,
            max_iterations: args.max_iterations,
            ordering: match args.ordering {
                OrderingArg::Auto => Ordering::Auto,
                OrderingArg::Nd => Ordering::NestedDissection,
                OrderingArg::Amd => Ordering::Amd,
            },
            solver: match args.solver {
                SolverArg::Direct => SolverKind::Direct,
                SolverArg::Amg => SolverKind::Multigrid,
                SolverArg::Petsc => SolverKind::Petsc,
                SolverArg::Cg | SolverArg::CgJacobi => SolverKind::ConjugateGradient,
            },
            cg_rtol: args.cg_rtol,
            preconditioner: if args.solver == SolverArg::CgJacobi {
                Preconditioner::Jacobi
            } else {
                Preconditioner::IncompleteCholesky
            },
            ..AnalysisSpec::default()
        },
        output: OutputSpec {
            directory: args.out.clone(),
            vtu: false,
            surface_stl: true,
            ascii_stl: false,
            course_stl: true,
            tetgen: true,
            picture: true,
            picture_field: crate::scene::PictureField::Displacement,
            picture_views: 1,
            probe: None,
            // The beam writes no result.vtu, and its timings are the solver's.
            recovered_stress: false,
        },
        dynamics: None,
        probe: Default::default(),
    }
}

/// The flags, checked as a scene is ([`crate::validate::problems`] on the beam's scene), each
/// problem named by its flag.
fn check_flags(args: &BeamArgs, scene: &Scene) -> Result<()> {
    use crate::validate::num;
    let flag = |key: &str| -> Option<(&str, String)> {
        Some(match key {
            "[mesh] box.spacing" => ("--spacing", num(args.spacing)),
            "[mesh] box.vertices" => ("--vertices", format!("{:?}", args.vertices)),
            "[[material]] number 1 youngs" => ("--youngs", num(args.youngs)),
            "[[material]] number 1 poisson" => ("--poisson", num(args.poisson)),
            "[[load]] number 1 node_force" => ("--node-force", num(args.node_force)),
            "[analysis] rtol" => ("--rtol", num(args.rtol)),
            "[analysis] cg_rtol" => ("--cg-rtol", num(args.cg_rtol)),
            "[analysis] max_iterations" => ("--max-iterations", args.max_iterations.to_string()),
            "[analysis] load_steps" => ("--load-steps", args.load_steps.to_string()),
            _ => return None,
        })
    };
    let problems = crate::validate::problems(scene);
    let named: Vec<String> = problems
        .iter()
        .filter_map(|p| {
            let (f, v) = flag(&p.key())?;
            // The scene's words where they do not fit a flag: a scalar force, no unit or scale.
            let allowed = p
                .allowed
                .replace("three finite numbers, in N", "a finite force in newtons")
                .replace(" (after `unit` and `scale`)", "")
                .replace("in the mesh unit", "in metres");
            Some(format!("{f} {v}: {allowed}"))
        })
        .collect();
    // Problems no flag names (the selections' boxes, made from the spacing) follow from one
    // that does; they are shown only alone.
    let lines: Vec<String> = if named.is_empty() { problems.iter().map(|p| p.to_string()).collect() } else { named };
    match lines.as_slice() {
        [] => Ok(()),
        [one] => bail!("{one}"),
        many => bail!("{} flags are not allowed:\n  {}", many.len(), many.join("\n  ")),
    }
}

/// The clamped vertices' selection in the beam scene.
const FIXED: &str = "clamped";
/// The loaded vertices' selection in the beam scene.
const LOADED: &str = "loaded";

pub fn run(args: &BeamArgs) -> Result<ExitCode> {
    let total = Instant::now();
    let progress = Progress::new(args.quiet);
    let [nx, ny, nz] = <[usize; 3]>::try_from(args.vertices.as_slice()).context("--vertices takes three counts")?;
    let h = args.spacing;
    let scene = beam_scene(args, [nx, ny, nz]);
    check_flags(args, &scene)?;
    crate::validate::output_dir_writable(&args.out, "--out")?;
    let lame =
        Lame::from_youngs_poisson(args.youngs, args.poisson).context("material parameters (--youngs, --poisson)")?;
    // Every process of `mpirun` runs this; rank 0 alone writes.
    if let Some(code) = crate::distributed::enter(
        &scene,
        Path::new(""),
        crate::distributed::Outputs { root: &args.out, resume: false },
        &progress,
    )? {
        return Ok(code);
    }
    // Taken before any work, so a second run into the same folder fails at once.
    let set = crate::run::begin_outputs(&args.out)?;
    let model = crate::run::prepare(&scene, Path::new(""), &progress).context("building the beam")?;
    let (mesh, dofs) = (&model.data.mesh, &model.setup.dofs);
    let fixed_vertices = model.setup.fixes[0].1.len() / 3;
    let loaded_vertices = Selections::new(&scene, &model.data, Path::new("")).nodes(LOADED, "the beam's load")?.len();
    let analysis = scene.analysis.model.to_vec()[0];
    let elements = crate::run::elements(&model, analysis, &progress)?;
    progress.println(format!(
        "beam {nx}×{ny}×{nz}, h = {h} m: {} vertices, {} tets, {} free DOFs, {fixed_vertices} fixed and \
         {loaded_vertices} loaded vertices, model {:?}",
        mesh.num_vertices(),
        mesh.num_tets(),
        dofs.num_free(),
        args.model
    ));

    if let Some(path) = &args.dump_k {
        dump_k(&elements.asm, dofs, path)?;
        progress.println(format!("wrote the reduced K ({0}×{0}) to {1}", dofs.num_free(), path.display()));
    }

    let (solution, _, _) =
        crate::run::solve(&scene, &model, &elements, analysis, &progress).context("solving the beam")?;

    let t = progress.stage("writing results");
    let outcome = crate::run::Outcome::of(&solution);
    let picture = Picture {
        name: "beam",
        title: format!(
            "tetfem beam {nx}×{ny}×{nz}, {:?}, E = {:.3e} Pa, ν = {}, {} N per loaded vertex{}",
            args.model,
            args.youngs,
            args.poisson,
            args.node_force,
            outcome.title_suffix(solution.load_factor)
        ),
        colouring: None,
    };
    let u = solution.displacement(elements.asm.rest_positions());
    let magnitude = magnitudes(&u);
    let (max_v, max_u) = argmax(&magnitude);
    let files = crate::results::write_results(
        &scene,
        &model.data,
        &solution.positions,
        &u,
        &magnitude,
        None,
        &model.setup,
        set.staging(),
        outcome,
        &picture,
    )?;
    let output_time = t.elapsed().as_secs_f64();
    let Timings { assembly, residual, analysis, factorization, solve } = solution.timings.clone();
    let summary = Summary {
        tetfem_version: env!("CARGO_PKG_VERSION"),
        command: "beam",
        status: &solution.status,
        vertices: mesh.num_vertices(),
        tets: mesh.num_tets(),
        free_dofs: dofs.num_free(),
        fixed_vertices,
        loaded_vertices,
        total_load_n: [0.0, 0.0, args.node_force * loaded_vertices as f64],
        model: args.model,
        split: args.split,
        youngs_pa: args.youngs,
        poisson: args.poisson,
        lame,
        spacing_m: h,
        grid: [nx, ny, nz],
        load_factor_reached: solution.load_factor,
        ordering: solution.solver.ordering,
        factor_nonzeros: solution.solver.stored_values,
        solver: &solution.solver.name,
        distributed: crate::distributed::summary(),
        cg_iterations: solution.linear.iterations,
        iterations: solution.newton_iterations,
        final_residual_n: solution.residual,
        max_displacement_m: max_u,
        max_displacement_vertex: max_v,
        wall_time_s: StageTimes {
            mesh: model.mesh_time,
            setup: model.setup_time + elements.build_time,
            assembly,
            analysis,
            factorization,
            solve,
            residual,
            output: output_time,
            total: total.elapsed().as_secs_f64(),
        },
        peak_memory_bytes: peak_memory_bytes(),
        newton_log: crate::report::log_entries(&solution.iterations),
        files,
    };
    let summary_path = set.staging().join(outcome.file_name("summary", "json"));
    tetfem_io::write_atomic(&summary_path, |w| {
        serde_json::to_writer_pretty(&mut *w, &summary)?;
        w.write_all(b"\n")
    })?;
    crate::run::commit_outputs(set)?;
    crate::distributed::finish();
    progress.finish();
    if !args.quiet {
        errln!(
            "max displacement {max_u:.6e} m at vertex {max_v}; {} Newton iterations, residual {:.3e} N; \
             assembly {assembly:.3} s, factorization {factorization:.3} s, solve {solve:.3} s; results in {}",
            solution.newton_iterations,
            solution.residual,
            args.out.display()
        );
    }
    match &solution.status {
        Status::Converged => Ok(ExitCode::SUCCESS),
        Status::NotConverged(reason) => {
            errln!("error: the solve did not converge: {reason}");
            match outcome {
                crate::run::Outcome::Partial => errln!(
                    "  the last converged state ({:.4} % of the load) is in {} (files marked 'partial')",
                    100.0 * solution.load_factor,
                    args.out.display()
                ),
                _ => errln!("  the last iterate is in {} (files marked 'unconverged')", args.out.display()),
            }
            Ok(ExitCode::from(crate::EXIT_UNCONVERGED))
        }
    }
}

/// The reduced K at rest as dense text, one row per line, `%.6f` entries.
fn dump_k(asm: &Assembler, dofs: &DofMap, path: &Path) -> Result<()> {
    let n = dofs.num_free();
    if n > DUMP_K_MAX_DOFS {
        bail!(
            "--dump-k writes a dense {n}×{n} matrix, which is too large (limit {DUMP_K_MAX_DOFS} free DOFs); \
             use a smaller --vertices"
        );
    }
    let mut k = asm.new_stiffness();
    asm.stiffness(asm.rest_positions(), &mut k)?;
    let reduced = ReducedMatrix::new(&k, dofs);
    let mut dense = vec![0.0; n * n];
    for (v, (r, c)) in reduced.as_csmat().iter() {
        dense[r * n + c] = *v;
    }
    tetfem_io::write_atomic(path, |w| {
        for row in dense.chunks(n) {
            let line: Vec<String> = row.iter().map(|v| format!("{v:.6}")).collect();
            w.write_all(line.join(" ").as_bytes())?;
            w.write_all(b"\n")?;
        }
        Ok(())
    })
    .with_context(|| format!("writing --dump-k {}", path.display()))
}
