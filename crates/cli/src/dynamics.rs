//! A scene's `[dynamics]`: implicit time stepping under its loads, with a VTU per written
//! step, `result.pvd` for ParaView, and the energy balance per step in `energy.csv`.

use crate::report::Progress;
use crate::run::{elements, write_results, Elements, Model, Outcome, Picture};
use crate::scene::{AnalysisModel, DynamicsSpec, MassKind, Scene};
use anyhow::{Context, Result};
use std::path::Path;
use tetfem_solve::{Mass, MotionState, TimeStepper};

/// One row of the energy table.
#[derive(Debug, Clone, serde::Serialize)]
struct EnergyRow {
    step: usize,
    time_s: f64,
    kinetic_j: f64,
    elastic_j: f64,
    external_work_j: f64,
    /// The energy Rayleigh damping has dissipated since the start.
    damping_j: f64,
    /// Kinetic + elastic − external work + dissipated: constant for a linear system under
    /// Newmark, falling under backward Euler and BDF2 (their numerical damping).
    total_j: f64,
    newton_iterations: usize,
}

/// Runs the motion of `analysis` (linear: every material linearized) into `dir`; returns
/// the analysis' summary and how it ended (partial: a step failed, the states before it
/// are written).
pub fn run_dynamics(
    scene: &Scene,
    spec: &DynamicsSpec,
    model: &Model,
    analysis: AnalysisModel,
    dir: &Path,
    progress: &Progress,
) -> Result<(serde_json::Value, Outcome)> {
    let Model { data, setup, .. } = model;
    let built = elements(model, analysis, progress)?;
    let Elements { asm, f_dead, .. } = &built;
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
    let mass = match spec.mass {
        MassKind::Consistent => Mass::Consistent(asm.mass_matrix(&density)),
        MassKind::Lumped => Mass::Lumped(asm.lumped_masses(&density)),
    };
    let options = scene.analysis.static_options_for(setup.dofs.num_free());
    let [alpha, beta] = spec.rayleigh.unwrap_or([0.0, 0.0]);
    let stepper = TimeStepper::new(asm, &mass, &setup.dofs, spec.integrator.to_solve(), spec.dt, options.newton())?
        .with_rayleigh(alpha, beta)?;
    // A linear scene's step matrix K + sM is the same at every step: factored once.
    let mut solver = tetfem_solve::FactorReuse::new(crate::memory::guarded(options.solver.build()));
    let rest = asm.rest_positions().to_vec();
    let start = setup.dofs.prescribed_positions(&rest);
    let mut velocities = vec![0.0; rest.len()];
    if let Some(v) = spec.initial_velocity {
        for &d in setup.dofs.free_dofs() {
            velocities[d] = v[d % 3];
        }
    }
    let mut state = MotionState::new(0.0, start.clone(), velocities);
    let load_at = |n: usize| -> Vec<f64> {
        let factor = spec.load_factor(n as f64 * spec.dt);
        f_dead.iter().map(|f| f * factor).collect()
    };
    stepper.start(&mut state, &load_at(0)).context("the starting acceleration")?;
    std::fs::create_dir_all(dir).with_context(|| format!("creating the output directory {}", dir.display()))?;
    let steps = spec.steps();
    let mut rows = Vec::with_capacity(steps + 1);
    let mut series: Vec<(f64, String)> = Vec::new();
    // The loads' work, summed step by step with the trapezoidal rule (exact for Newmark,
    // whose equation holds at both ends of a step), so a ramped load is counted right.
    let energy_row = |n: usize, s: &MotionState, newton: usize, damping: f64, work: f64| {
        let kinetic = mass.kinetic(&s.velocities);
        let elastic = asm.energy(&s.positions);
        EnergyRow {
            step: n,
            // n·dt, not the sum of the steps, which rounds.
            time_s: n as f64 * spec.dt,
            kinetic_j: kinetic,
            elastic_j: elastic,
            external_work_j: work,
            damping_j: damping,
            total_j: kinetic + elastic - work + damping,
            newton_iterations: newton,
        }
    };
    let write_state = |n: usize, s: &MotionState, series: &mut Vec<(f64, String)>| -> Result<()> {
        if !scene.output.vtu {
            return Ok(());
        }
        let u: Vec<f64> = s.positions.iter().zip(&rest).map(|(x, x0)| x - x0).collect();
        let stresses = tetfem_assembly::element_stresses(asm, &s.positions)?;
        let pressure: Option<Vec<f64>> = asm.pressures(&s.positions)?.map(|p| p.into_iter().map(|(p, _)| p).collect());
        // Support forces of the static balance (without the fixed nodes' inertia).
        let reactions = tetfem_assembly::reactions(asm, &setup.dofs, &s.positions, &load_at(n))?;
        let fields =
            crate::vtk::ResultFields { stresses: &stresses, reactions: &reactions, pressure: pressure.as_deref() };
        let vtu = crate::vtk::result_vtu(&data.mesh, setup.quadratic.as_ref(), &u, &fields, &setup.material_of);
        let name = format!("result_{n:05}.vtu");
        tetfem_io::write_atomic(dir.join(&name), |w| {
            tetfem_io::write_vtu_with(w, &vtu, tetfem_io::VtuEncoding::Binary)
        })?;
        series.push((n as f64 * spec.dt, name));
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
    let mut probe_rows = vec![(0.0, probe_mean(&state))];
    rows.push(energy_row(0, &state, 0, 0.0, 0.0));
    let (mut dissipated, mut work) = (0.0, 0.0);
    write_state(0, &state, &mut series)?;
    let clock = std::time::Instant::now();
    let mut outcome = Outcome::Converged;
    let mut last = None;
    let mut failure = None;
    {
        let _t = progress.stage("time steps");
        for n in 1..=steps {
            let (before, x_before) = (state.velocities.clone(), state.positions.clone());
            let (f_before, f_after) = (load_at(n - 1), load_at(n));
            let solution = stepper
                .step(&mut state, &f_after, &mut solver)
                .map_err(crate::memory::explain)
                .with_context(|| format!("time step {n} (t = {:.6e} s)", n as f64 * spec.dt))?;
            if !solution.status.is_converged() {
                progress.println(format!(
                    "{analysis:?} dynamics: time step {n} (t = {:.6e} s) did not converge: {:?}; the {} steps before it \
                     are written",
                    n as f64 * spec.dt,
                    solution.status,
                    n - 1
                ));
                failure = Some(format!("{:?}", solution.status));
                outcome = Outcome::Partial;
                break;
            }
            dissipated += stepper.dissipated(&before, &state.velocities);
            work += (0..x_before.len())
                .map(|i| 0.5 * (f_before[i] + f_after[i]) * (state.positions[i] - x_before[i]))
                .sum::<f64>();
            rows.push(energy_row(n, &state, solution.newton_iterations, dissipated, work));
            probe_rows.push((n as f64 * spec.dt, probe_mean(&state)));
            if n % spec.output_every.max(1) == 0 || n == steps {
                write_state(n, &state, &mut series)?;
            }
            last = Some(solution);
        }
    }
    let stepping_time = clock.elapsed().as_secs_f64();
    let mut files: Vec<String> = series.iter().map(|(_, f)| f.clone()).collect();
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
        writeln!(w, "step,time_s,kinetic_j,elastic_j,external_work_j,damping_j,total_j,newton_iterations")?;
        for r in &rows {
            writeln!(
                w,
                "{},{:e},{:e},{:e},{:e},{:e},{:e},{}",
                r.step,
                r.time_s,
                r.kinetic_j,
                r.elastic_j,
                r.external_work_j,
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
    if let Some(solution) = &last {
        let u: Vec<f64> = state.positions.iter().zip(&rest).map(|(x, x0)| x - x0).collect();
        let magnitude: Vec<f64> = u.chunks(3).map(|c| (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt()).collect();
        let picture = Picture {
            name: "picture",
            title: format!("{} at t = {:.4e} s{}", data.source, state.time, outcome.title_suffix(1.0)),
        };
        let mut final_scene = scene.clone();
        final_scene.output.vtu = false;
        files.extend(write_results(&final_scene, data, solution, &u, &magnitude, None, setup, dir, outcome, &picture)?);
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
            "mass": spec.mass,
            "dt_s": spec.dt,
            "steps": steps,
            "steps_done": rows.len() - 1,
            "time_reached_s": state.time,
            "failure": failure,
        },
        "newton_iterations": newton_total,
        "max_displacement_m": max_u,
        "time_table": rows,
        "files": files,
        "wall_time_s": { "stepping": stepping_time },
    });
    Ok((summary, outcome))
}
