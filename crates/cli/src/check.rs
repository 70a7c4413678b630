//! `tetfem check`: what a run would build and compute, printed without solving.

use crate::console::outln;
use crate::model::assembler_for;
use crate::report::Progress;
use crate::run::{load_scene, prepare, Model};
use crate::scene::AnalysisModel;
use anyhow::Result;
use clap::Args;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

/// Above this many free DOFs `tetfem check` does not run the symbolic analysis for the
/// direct estimate unless the scene names the direct solver: METIS alone takes seconds
/// and the factor would not be chosen.
const DIRECT_ESTIMATE_MAX_DOFS: usize = 1_000_000;

/// A multigrid run's peak memory per entry of the free-DOF stiffness, measured on the
/// course beam (`bench/multigrid.sh`): 0.68 GB for nnz(K) = 9.14 M at 80×32×32 (74 bytes
/// an entry), 71 and 68 bytes at 120×48×48 and 160×64×64.
const MULTIGRID_BYTES_PER_ENTRY: f64 = 80.0;

/// Arguments of `tetfem check`.
#[derive(Debug, Args)]
pub struct CheckArgs {
    /// The scene file (TOML). Without it, the embedded default scene.
    pub scene: Option<PathBuf>,
}

/// Prints what a run would build and compute, without solving.
pub fn check(args: &CheckArgs) -> Result<ExitCode> {
    let (scene, base, origin) = load_scene(args.scene.as_deref())?;
    crate::validate::output_dir_writable(&scene.output.directory, "[output] directory")?;
    let Model { data, setup, probe, probes, .. } = prepare(&scene, &base, &Progress::new(true))?;
    let q = data.mesh.quality();
    outln!("scene: {origin}");
    outln!("mesh: {}", data.source);
    outln!(
        "  {} vertices, {} tets, volume {:.6e} m³",
        data.mesh.num_vertices(),
        data.mesh.num_tets(),
        data.mesh.total_volume()
    );
    outln!(
        "  quality: dihedral angles {:.1}° to {:.1}°, max aspect ratio {:.2}",
        q.min_dihedral_deg,
        q.max_dihedral_deg,
        q.max_aspect_ratio
    );
    outln!(
        "DOFs: {} in all, {} free ({})",
        setup.dofs.num_dofs(),
        setup.dofs.num_free(),
        if setup.quadratic.is_some() { "10-node tets: a node on every edge" } else { "4-node tets" }
    );
    outln!(
        "formulation: {}",
        match (setup.formulation, setup.quadratic.is_some()) {
            (tetfem_assembly::Formulation::Displacement, _) => "displacement",
            (tetfem_assembly::Formulation::LinearPressure, _) => {
                "linear_pressure (P2⁺–P1: a linear pressure and volume change per element, with the element's bubble)"
            }
            (tetfem_assembly::Formulation::ContinuousPressure, _) => {
                "continuous_pressure (P2–P1: one volume and pressure per vertex and material, pattern widened to \
                 each vertex's patch)"
            }
            (_, true) => "mixed (P2–P0: one mean volume change and pressure per element)",
            (_, false) => "mixed (averaged nodal volume tets: one volume per interior vertex and material, shear smoothed over face pairs, two-ring pattern)",
        }
    );
    for (i, m) in setup.materials.iter().enumerate() {
        let n = setup.material_of.iter().filter(|&&k| k == i).count();
        let kappa = m.lame.lambda + 2.0 * m.lame.mu / 3.0;
        if m.model.is_rubber() {
            outln!(
                "material \"{}\": {}, μ₀ = {:.4e} Pa, κ = {:.4e} Pa (κ/μ₀ = {:.4}), {n} elements",
                m.name,
                m.model.key(),
                m.lame.mu,
                kappa,
                kappa / m.lame.mu
            );
        } else {
            outln!(
                "material \"{}\": {:?}, μ = {:.4e} Pa, λ = {:.4e} Pa, κ = {:.4e} Pa, {n} elements",
                m.name,
                m.model,
                m.lame.mu,
                m.lame.lambda,
                kappa
            );
        }
    }
    for (name, dofs) in &setup.fixes {
        outln!("fix on \"{name}\": {} DOFs", dofs.len());
    }
    if let Some((name, nodes)) = &probe {
        outln!("probe \"{name}\": mean displacement of {} nodes", nodes.len());
    }
    let asm = assembler_for(&data, &setup, AnalysisModel::Linear)?;
    let f = setup.dead_load(&asm);
    let total: [f64; 3] = [0, 1, 2].map(|c| f.iter().skip(c).step_by(3).sum());
    outln!(
        "dead loads: total [{:.4e}, {:.4e}, {:.4e}] N; {} pressure loads",
        total[0],
        total[1],
        total[2],
        setup.pressures.len()
    );
    for a in scene.analysis.model.to_vec() {
        let what = match a {
            AnalysisModel::Linear => "one assembly and one linear solve".to_string(),
            AnalysisModel::Nonlinear => {
                format!("Newton, {} load step(s), rtol {:e}", scene.analysis.load_steps, scene.analysis.rtol)
            }
        };
        outln!("analysis {a:?}: {what}");
    }
    if let Some(d) = &scene.dynamics {
        outln!(
            "dynamics: {:?}, dt {:e} s, {} steps to {:e} s, {:?} mass{}, a state written every {} steps",
            d.integrator,
            d.dt,
            d.steps(),
            d.steps() as f64 * d.dt,
            d.mass_kind(),
            d.rayleigh.map_or(String::new(), |[a, b]| format!(", Rayleigh damping α = {a:e} 1/s, β = {b:e} s")),
            d.output_every
        );
    }
    let start = Instant::now();
    let mut k = asm.new_stiffness();
    asm.stiffness(asm.rest_positions(), &mut k)?;
    let reduced = tetfem_assembly::ReducedMatrix::new(&k, &setup.dofs);
    let resolved = scene.analysis.resolved_solver(setup.dofs.num_free());
    // Both estimates where auto chooses between them (and for either named), then the
    // choice: the factor's size from the symbolic analysis, the hierarchy's from K.
    let auto = scene.analysis.solver == crate::scene::SolverKind::Auto;
    let direct_named = resolved == crate::scene::SolverKind::Direct;
    let multigrid_named = resolved == crate::scene::SolverKind::Multigrid;
    if auto || direct_named || multigrid_named {
        let nnz_k = reduced.as_csmat().nnz();
        if direct_named || setup.dofs.num_free() <= DIRECT_ESTIMATE_MAX_DOFS {
            let chol = tetfem_solve::Cholesky::analyze(reduced.as_csmat(), scene.analysis.ordering)?;
            outln!(
                "direct: {:?} ordering, nnz(L) = {} ({:.1} × nnz(K)), about {:.2} GB for L (assembly and symbolic \
                 analysis took {:.2} s)",
                chol.ordering(),
                chol.factor_len(),
                chol.factor_len() as f64 / nnz_k as f64,
                chol.factor_len() as f64 * 8.0 / 1e9,
                start.elapsed().as_secs_f64()
            );
            let needed = tetfem_solve::memory::factor_bytes(chol.factor_len());
            if let Some(a) = crate::memory::available()?.filter(|a| needed > a.bytes) {
                println!(
                    "warning: the factor needs more than the {} of memory available ({}): `tetfem run` would refuse \
                     it with the direct solver (pass {} to try anyway)",
                    tetfem_solve::memory::human_bytes(a.bytes),
                    a.source,
                    crate::memory::IGNORE_FLAG
                );
            }
        } else {
            outln!(
                "direct: not estimated above {DIRECT_ESTIMATE_MAX_DOFS} free DOFs (its factor grows as n^(4/3): \
                 `solver = \"direct\"` prints it)"
            );
        }
        // The whole multigrid run's peak per entry of K, as measured (K, its free-DOF copy,
        // the hierarchy with its block copies of K, the mesh and the vectors).
        outln!(
            "multigrid: conjugate gradients with smoothed-aggregation multigrid (rtol {:e}): nnz(K) = {nnz_k}, about \
             {:.2} GB at the run's peak (operator complexity reported after the run)",
            scene.analysis.cg_rtol,
            nnz_k as f64 * MULTIGRID_BYTES_PER_ENTRY / 1e9
        );
        if auto {
            outln!(
                "solver auto: {} for {} free DOFs (direct below {}, where factoring once beats multigrid's \
                 iterations on the course beam; multigrid wherever stability counts are not asked for above it)",
                if multigrid_named { "multigrid" } else { "direct" },
                setup.dofs.num_free(),
                crate::scene::AUTO_MULTIGRID_MIN_DOFS
            );
        }
    }
    match resolved {
        crate::scene::SolverKind::Auto | crate::scene::SolverKind::Direct | crate::scene::SolverKind::Multigrid => {}
        crate::scene::SolverKind::Lu => {
            outln!(
                "sparse LU with partial pivoting: nnz(K) = {}; the factor's size is known only once factored \
                 (several times Cholesky's)",
                reduced.as_csmat().nnz()
            );
        }
        crate::scene::SolverKind::Petsc => {
            outln!(
                "PETSc ({}): nnz(K) = {}; run with `mpirun -n N tetfem run`: {}, KSP solves to rtol {:e}{}",
                if cfg!(feature = "petsc") { "built in" } else { "not built in: rebuild with --features petsc" },
                reduced.as_csmat().nnz(),
                if scene.dynamics.is_some() {
                    "each process steps the whole motion and holds its rows (METIS) of each step's matrix"
                } else {
                    "each process assembles its part of the mesh (METIS) and holds its rows of K"
                },
                scene.analysis.cg_rtol,
                if scene.analysis.petsc_options.is_empty() {
                    " with CG and GAMG".to_string()
                } else {
                    format!(" with CG and GAMG, then the options `{}`", scene.analysis.petsc_options)
                }
            );
        }
        crate::scene::SolverKind::ConjugateGradient => {
            let nnz = reduced.as_csmat().nnz();
            outln!(
                "conjugate gradients ({:?} preconditioner, rtol {:e}): nnz(K) = {nnz}, about {:.2} GB for K and \
                 the preconditioner; no factorization",
                scene.analysis.preconditioner,
                scene.analysis.cg_rtol,
                (nnz as f64 * 12.0 + (nnz as f64 / 2.0) * 16.0) / 1e9
            );
        }
    }
    for w in &setup.warnings {
        outln!("warning: {w}");
    }
    for n in &data.notes {
        println!("note: {n}");
    }
    for line in probes.describe() {
        outln!("{line}");
    }
    let o = &scene.output;
    outln!(
        "outputs in {}: vtu {}, surface_stl {}, course_stl {}, tetgen {}, picture {}, recovered_stress {}",
        o.directory.display(),
        o.vtu,
        o.surface_stl,
        o.course_stl,
        o.tetgen,
        o.picture,
        o.recovered_stress
    );
    Ok(ExitCode::SUCCESS)
}
