//! A scene's `[dynamics]`: time stepping under its loads, with a VTU per written step,
//! `result.pvd` for ParaView, the energy balance per step in `energy.csv`, and
//! checkpoints to resume from.

mod checkpoint;
mod loads;

pub use checkpoint::{scene_hash, Checkpoints};

use crate::report::Progress;
use crate::results::{write_results, Picture};
use crate::run::{elements, Elements, Model, Outcome};
use crate::scene::{AnalysisModel, DynamicsSpec, InitialVelocity, MassKind, Scene};
use anyhow::{Context, Result};
use checkpoint::Checkpoint;
use std::path::Path;
use tetfem_solve::{Loads, Mass, MotionState, SymmetricSolver, TimeStepper};

/// One row of the energy table.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct EnergyRow {
    step: usize,
    time_s: f64,
    kinetic_j: f64,
    elastic_j: f64,
    /// The work of the loads since the start.
    external_work_j: f64,
    /// The work of the supports' forces on prescribed motion since the start.
    support_work_j: f64,
    /// The energy Rayleigh damping has dissipated since the start.
    damping_j: f64,
    /// Kinetic + elastic − work of loads and supports + dissipated: constant for a linear
    /// system under Newmark, falling under backward Euler and BDF2 (their numerical
    /// damping), oscillating by O(dt²) under central differences.
    total_j: f64,
    newton_iterations: usize,
}

/// The sums an energy row carries forward.
#[derive(Debug, Clone, Copy, Default)]
struct Accumulated {
    work: f64,
    support_work: f64,
    dissipated: f64,
}

/// Runs the motion of `analysis` (linear: every material linearized) into `dir`, saving
/// and resuming checkpoints with `checkpoints`; returns the analysis' summary and how it
/// ended (partial: a step failed, the states before it are written).
///
/// In a distributed run every process steps the whole motion (each assembles the whole
/// mesh, and PETSc solves the step systems over all of them); rank 0 alone writes files
/// and checkpoints, and every process reads the checkpoint it resumes from.
pub fn run_dynamics(
    scene: &Scene,
    spec: &DynamicsSpec,
    model: &Model,
    analysis: AnalysisModel,
    dir: &Path,
    progress: &Progress,
    checkpoints: &Checkpoints,
) -> Result<(serde_json::Value, Outcome)> {
    let Model { data, setup, .. } = model;
    let built = elements(model, analysis, progress)?;
    let Elements { asm, .. } = &built;
    let density: Vec<f64> = setup
        .material_of
        .iter()
        .map(|&m| {
            let material = &setup.materials[m];
            material.density.with_context(|| {
                format!("[dynamics] needs the mass of every element: material \"{}\" has no `density`", material.name)
            })
        })
        .collect::<Result<_>>()?;
    let mass = match spec.mass_kind() {
        MassKind::Consistent => Mass::Consistent(asm.mass_matrix(&density)),
        MassKind::Lumped => Mass::Lumped(asm.lumped_masses(&density)),
    };
    let options = scene.analysis.static_options_for(setup.dofs.num_free());
    let [alpha, beta] = spec.rayleigh.unwrap_or([0.0, 0.0]);
    let stepper = TimeStepper::new(asm, &mass, &setup.dofs, spec.integrator.to_solve(), spec.dt, options.newton())
        .and_then(|s| s.with_rayleigh(alpha, beta))
        .context("[dynamics] integrator and dt")?;
    if let Some(stable) = stepper.stable_step() {
        progress.println(format!(
            "central differences: highest frequency {:.4e} rad/s, stable step {:.4e} s; dt = {:.4e} s is {:.0} % of it",
            stable.omega_max,
            stable.dt,
            spec.dt,
            100.0 * spec.dt / stable.dt
        ));
    }
    // Rank 0 of a distributed run (or the only process) writes the files.
    let writes = crate::distributed::ranks().is_none_or(|r| r.rank == 0);
    let inner = if scene.analysis.solver == crate::scene::SolverKind::Petsc {
        crate::distributed::motion_solver(scene, model, asm)?
    } else {
        crate::memory::guarded(options.solver.build())
    };
    // A linear scene's step matrix K + sM is the same at every step: factored once (every
    // process of a distributed run holds the same matrix, so all skip together).
    let mut solver = tetfem_solve::FactorReuse::new(inner);
    let rest = asm.rest_positions().to_vec();
    let loads = loads::TimeLoads::new(scene, spec, setup, asm, analysis);
    let time = |n: usize| n as f64 * spec.dt;
    // The loads at step n: dead loads, followers and the fixes' displacements.
    let at = |n: usize| -> InstantLoads { (loads.forces(time(n)), loads.follower(time(n)), loads.prescribed(time(n))) };
    if writes {
        std::fs::create_dir_all(dir).with_context(|| format!("creating the output directory {}", dir.display()))?;
    }
    let steps = spec.steps();
    // The loads' and supports' work, summed step by step with the trapezoidal rule (exact
    // for Newmark, whose equation holds at both ends of a step).
    let energy_row = |n: usize, s: &MotionState, newton: usize, acc: Accumulated| {
        let kinetic = mass.kinetic(&s.velocities);
        let elastic = asm.energy(&s.positions);
        EnergyRow {
            step: n,
            // n·dt, not the sum of the steps, which rounds.
            time_s: time(n),
            kinetic_j: kinetic,
            elastic_j: elastic,
            external_work_j: acc.work,
            support_work_j: acc.support_work,
            damping_j: acc.dissipated,
            total_j: kinetic + elastic - acc.work - acc.support_work + acc.dissipated,
            newton_iterations: newton,
        }
    };
    let checkpointing = spec.checkpoint_every.is_some_and(|k| k > 0);
    // `forces`: the dead loads at step n, for the reactions.
    let write_state = |n: usize, s: &MotionState, forces: &[f64], series: &mut Vec<(f64, String)>| -> Result<()> {
        if !scene.output.vtu || !writes {
            return Ok(());
        }
        let u: Vec<f64> = s.positions.iter().zip(&rest).map(|(x, x0)| x - x0).collect();
        let stresses = tetfem_assembly::element_stresses(asm, &s.positions)?;
        let pressure: Option<Vec<f64>> = asm.pressures(&s.positions)?.map(|p| p.into_iter().map(|(p, _)| p).collect());
        // Support forces of the static balance (without the fixed nodes' inertia).
        let reactions = tetfem_assembly::reactions(asm, &setup.dofs, &s.positions, forces)?;
        let fields =
            // Recovery is a static result's: a motion's frames keep the element stresses.
            crate::vtk::ResultFields {
                stresses: &stresses,
                reactions: &reactions,
                pressure: pressure.as_deref(),
                recovered: None,
                nodal_average: None,
            };
        let vtu = crate::vtk::result_vtu(&data.mesh, setup.quadratic.as_ref(), &u, &fields, &setup.material_of);
        let name = format!("result_{n:05}.vtu");
        tetfem_io::write_atomic(dir.join(&name), |w| {
            tetfem_io::write_vtu_with(w, &vtu, tetfem_io::VtuEncoding::Binary)
        })?;
        if checkpointing {
            checkpoints.keep_file(dir, &name)?;
        }
        series.push((time(n), name));
        Ok(())
    };
    // The probe's mean displacement per step.
    let probe_mean = |s: &MotionState| -> [f64; 3] {
        let Some((_, nodes)) = &model.probe else { return [0.0; 3] };
        let mut m = [0.0; 3];
        for &v in nodes {
            for (c, mc) in m.iter_mut().enumerate() {
                *mc += (s.positions[3 * v + c] - rest[3 * v + c]) / nodes.len() as f64;
            }
        }
        m
    };
    let resumed = if checkpoints.resume { checkpoints.load()? } else { None };
    let (mut state, mut rows, mut probe_rows, mut series, first) = match resumed {
        Some(c) => {
            if c.step > steps {
                anyhow::bail!(
                    "the checkpoint in {} is at step {}, beyond this scene's {steps} steps",
                    checkpoints.dir.display(),
                    c.step
                );
            }
            if writes {
                for (_, name) in &c.series {
                    checkpoints.restore_file(dir, name)?;
                }
            }
            progress.println(format!(
                "{analysis:?} dynamics: resuming from the checkpoint at step {} (t = {:.6e} s)",
                c.step, c.state.time
            ));
            (c.state, c.rows, c.probe_rows, c.series, c.step + 1)
        }
        None => {
            if checkpoints.resume {
                progress.println(format!(
                    "note: no checkpoint in {}: the motion starts from the beginning",
                    checkpoints.dir.display()
                ));
            } else if let Some(step) = checkpoints.peek_step().filter(|_| checkpointing) {
                progress.println(format!(
                    "note: {} holds a checkpoint at step {step}; starting over (tetfem run --resume continues from it)",
                    checkpoints.dir.display()
                ));
            }
            let start_loads = at(0);
            let prescribed = start_loads.2.as_deref().unwrap_or(setup.dofs.prescribed());
            let x0 =
                (0..rest.len()).map(|d| rest[d] + if setup.dofs.is_fixed(d) { prescribed[d] } else { 0.0 }).collect();
            let velocities = initial_velocities(spec, model, rest.len());
            let mut state = MotionState::new(0.0, x0, velocities);
            stepper.start(&mut state, &as_loads(&start_loads)).context("the starting acceleration")?;
            let mut series = Vec::new();
            write_state(0, &state, &start_loads.0, &mut series)?;
            let rows = vec![energy_row(0, &state, 0, Accumulated::default())];
            let probe_rows = vec![(0.0, probe_mean(&state))];
            (state, rows, probe_rows, series, 1)
        }
    };
    let last_row = rows.last().expect("step 0");
    let mut acc = Accumulated {
        work: last_row.external_work_j,
        support_work: last_row.support_work_j,
        dissipated: last_row.damping_j,
    };
    let clock = std::time::Instant::now();
    let mut outcome = Outcome::Converged;
    let mut last = None;
    let mut failure = None;
    let mut status = tetfem_solve::Status::Converged;
    let mut timings = tetfem_solve::Timings::default();
    let mut before_loads = at(first - 1);
    for n in first..=steps {
        let _t = progress.stage(&format!("{analysis:?} dynamics: time step {n} of {steps} (t = {:.4e} s)", time(n)));
        let (v_before, x_before, r_before) =
            (state.velocities.clone(), state.positions.clone(), state.support_forces.clone());
        let after_loads = at(n);
        let solution = stepper
            .step(&mut state, &as_loads(&after_loads), &mut solver)
            .map_err(crate::memory::explain)
            .with_context(|| format!("time step {n} (t = {:.6e} s)", time(n)))?;
        crate::distributed::agree(&state.positions).with_context(|| format!("time step {n}"))?;
        if !solution.status.is_converged() {
            progress.println(format!(
                "{analysis:?} dynamics: time step {n} (t = {:.6e} s) did not converge: {:?}; the {} steps before it \
                 are written",
                time(n),
                solution.status,
                n - 1
            ));
            failure = Some(format!("{:?}", solution.status));
            status = solution.status.clone();
            outcome = Outcome::Partial;
            break;
        }
        let t = &solution.timings;
        timings.assembly += t.assembly;
        timings.residual += t.residual;
        timings.analysis += t.analysis;
        timings.factorization += t.factorization;
        timings.solve += t.solve;
        acc.dissipated += stepper.dissipated(&v_before, &state.velocities);
        let (f_before, f_after) = (&before_loads.0, &after_loads.0);
        for i in 0..x_before.len() {
            let dx = state.positions[i] - x_before[i];
            acc.work += 0.5 * (f_before[i] + f_after[i]) * dx;
            acc.support_work += 0.5 * (r_before[i] + state.support_forces[i]) * dx;
        }
        if let (Some(p0), Some(p1)) = (&before_loads.1, &after_loads.1) {
            // A follower's work: the trapezoidal rule with its force at both ends.
            let (mut g0, mut g1) = (vec![0.0; rest.len()], vec![0.0; rest.len()]);
            p0.add_force(&x_before, 1.0, &mut g0);
            p1.add_force(&state.positions, 1.0, &mut g1);
            acc.work +=
                (0..rest.len()).map(|i| 0.5 * (g0[i] + g1[i]) * (state.positions[i] - x_before[i])).sum::<f64>();
        }
        rows.push(energy_row(n, &state, solution.newton_iterations, acc));
        probe_rows.push((time(n), probe_mean(&state)));
        if n % spec.output_every.max(1) == 0 || n == steps {
            write_state(n, &state, &after_loads.0, &mut series)?;
        }
        if writes && spec.checkpoint_every.is_some_and(|k| k > 0 && (n % k == 0 || n == steps)) {
            let checkpoint = Checkpoint {
                tetfem_version: env!("CARGO_PKG_VERSION").into(),
                step: n,
                state: state.clone(),
                rows: rows.clone(),
                probe_rows: probe_rows.clone(),
                series: series.clone(),
            };
            checkpoints.save(&checkpoint)?;
        }
        before_loads = after_loads;
        last = Some(solution);
    }
    // Resumed from the last step, the final state is the checkpoint's.
    let any_state = last.is_some() || first > steps;
    let stepping_time = clock.elapsed().as_secs_f64();
    // The files of the motion (rank 0's alone in a distributed run).
    let mut files: Vec<String> = series.iter().map(|(_, f)| f.clone()).collect();
    if writes {
        if !series.is_empty() {
            let name = outcome.file_name("result", "pvd");
            tetfem_io::write_atomic(dir.join(&name), |w| {
                writeln!(w, "<?xml version=\"1.0\"?>")?;
                writeln!(w, "<VTKFile type=\"Collection\" version=\"0.1\">")?;
                writeln!(w, "  <Collection>")?;
                for (t, f) in &series {
                    writeln!(w, "    <DataSet timestep=\"{t:e}\" part=\"0\" file=\"{f}\"/>")?;
                }
                writeln!(w, "  </Collection>")?;
                writeln!(w, "</VTKFile>")
            })?;
            files.push(name);
        }
        let name = outcome.file_name("energy", "csv");
        tetfem_io::write_atomic(dir.join(&name), |w| {
            writeln!(
                w,
                "step,time_s,kinetic_j,elastic_j,external_work_j,support_work_j,damping_j,total_j,newton_iterations"
            )?;
            for r in &rows {
                writeln!(
                    w,
                    "{},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{}",
                    r.step,
                    r.time_s,
                    r.kinetic_j,
                    r.elastic_j,
                    r.external_work_j,
                    r.support_work_j,
                    r.damping_j,
                    r.total_j,
                    r.newton_iterations
                )?;
            }
            Ok(())
        })?;
        files.push(name);
        // The energies over time, and the probe's mean displacement if the scene names one.
        let curve = |f: fn(&EnergyRow) -> f64| rows.iter().map(|r| (r.time_s, f(r))).collect::<Vec<_>>();
        let energies = [
            ("kinetic".to_string(), curve(|r| r.kinetic_j)),
            ("elastic".to_string(), curve(|r| r.elastic_j)),
            ("work of the loads".to_string(), curve(|r| r.external_work_j)),
            ("work of the supports".to_string(), curve(|r| r.support_work_j)),
            ("dissipated by damping".to_string(), curve(|r| r.damping_j)),
            ("kinetic + elastic − work + dissipated".to_string(), curve(|r| r.total_j)),
        ];
        let (svg, png) = (outcome.file_name("energy", "svg"), outcome.file_name("energy", "png"));
        crate::plot::over_time(
            &dir.join(&svg),
            &dir.join(&png),
            &format!("{}: energy", data.source),
            "energy [J]",
            &energies,
        )?;
        files.extend([svg, png]);
        if let Some((name, _)) = &model.probe {
            let (svg, png) = (outcome.file_name("probe", "svg"), outcome.file_name("probe", "png"));
            let title = format!("{}: mean displacement of \"{name}\"", data.source);
            let labels = ["u_x", "u_y", "u_z"];
            let curves: Vec<(String, Vec<(f64, f64)>)> = (0..3)
                .map(|c| (labels[c].to_string(), probe_rows.iter().map(|p: &(f64, [f64; 3])| (p.0, p.1[c])).collect()))
                .collect();
            crate::plot::over_time(&dir.join(&svg), &dir.join(&png), &title, "displacement [m]", &curves)?;
            files.extend([svg, png]);
        }
        // The final state's surface files and picture, as a static run writes them.
        if any_state {
            let u: Vec<f64> = state.positions.iter().zip(&rest).map(|(x, x0)| x - x0).collect();
            let magnitude: Vec<f64> = u.chunks(3).map(|c| (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt()).collect();
            let picture = Picture {
                name: "picture",
                title: format!("{} at t = {:.4e} s{}", data.source, state.time, outcome.title_suffix(1.0)),
                colouring: None,
            };
            let mut final_scene = scene.clone();
            final_scene.output.vtu = false;
            files.extend(write_results(
                &final_scene,
                data,
                &state.positions,
                &u,
                &magnitude,
                None,
                setup,
                dir,
                outcome,
                &picture,
            )?);
        }
    }
    let newton_total: usize = rows.iter().map(|r| r.newton_iterations).sum();
    let max_u = state
        .positions
        .chunks(3)
        .zip(rest.chunks(3))
        .map(|(x, x0)| ((x[0] - x0[0]).powi(2) + (x[1] - x0[1]).powi(2) + (x[2] - x0[2]).powi(2)).sqrt())
        .fold(0.0, f64::max);
    let summary = serde_json::json!({
        "analysis": format!("{analysis:?}").to_lowercase(),
        "formulation": setup.formulation.name(),
        "dynamics": {
            "integrator": spec.integrator,
            "mass": spec.mass_kind(),
            "dt_s": spec.dt,
            "stable_step": stepper.stable_step(),
            "resumed_from_step": (first > 1).then_some(first - 1),
            "steps": steps,
            "steps_done": rows.len() - 1,
            "time_reached_s": state.time,
            "failure": failure,
        },
        "status": status,
        "free_dofs": setup.dofs.num_free(),
        "solver": solver.info().name,
        "factorizations": solver.counts().0,
        "factorizations_reused": solver.counts().1,
        "distributed": crate::distributed::summary(),
        "newton_iterations": newton_total,
        "max_displacement_m": max_u,
        "time_table": rows,
        "probe": model.probe.as_ref().map(|(name, nodes)| {
            let (_, u) = probe_rows.last().copied().unwrap_or_default();
            serde_json::json!({
                "selection": name,
                "nodes": nodes.len(),
                "mean_displacement_m": u,
                "magnitude_m": (u[0] * u[0] + u[1] * u[1] + u[2] * u[2]).sqrt(),
                "series": probe_rows.iter().map(|(t, u)| serde_json::json!({"time_s": t, "u": u})).collect::<Vec<_>>(),
            })
        }),
        "files": files,
        "wall_time_s": {
            "elements": built.build_time,
            "stepping": stepping_time,
            "assembly": timings.assembly,
            "residual": timings.residual,
            "analysis": timings.analysis,
            "factorization": timings.factorization,
            "solve": timings.solve,
        },
    });
    Ok((summary, outcome))
}

/// The initial velocity of every DOF: `[dynamics] initial_velocity` on the free DOFs of its
/// nodes (all, or each selection's), zero on fixed ones (they follow their fix).
fn initial_velocities(spec: &DynamicsSpec, model: &Model, n: usize) -> Vec<f64> {
    let dofs = &model.setup.dofs;
    let mut v = vec![0.0; n];
    match &spec.initial_velocity {
        None => {}
        Some(InitialVelocity::Uniform(u)) => {
            for &d in dofs.free_dofs() {
                v[d] = u[d % 3];
            }
        }
        Some(InitialVelocity::PerSelection(_)) => {
            for (nodes, velocity) in &model.initial_velocity {
                for &node in nodes {
                    for c in 0..3 {
                        if !dofs.is_fixed(3 * node + c) {
                            v[3 * node + c] = velocity[c];
                        }
                    }
                }
            }
        }
    }
    v
}

/// The loads of one instant: dead loads, pressures that follow the faces, and the fixes'
/// displacements (when they move in time).
type InstantLoads = (Vec<f64>, Option<tetfem_assembly::FollowerPressure>, Option<Vec<f64>>);

fn as_loads(loads: &InstantLoads) -> Loads<'_> {
    Loads {
        forces: &loads.0,
        follower: loads.1.as_ref().map(|p| p as &dyn tetfem_solve::FollowerLoad),
        prescribed: loads.2.as_deref(),
    }
}
