//! Motion against closed forms: a cantilever's free vibration against Euler–Bernoulli's
//! first frequency, its Rayleigh damping against ζ = α/(2ω) + βω/2, and a Neo-Hookean bar
//! released from a large stretch (the energy-conserving midpoint's energy over 1000 steps,
//! Newmark's drift, backward Euler's never rising).

use super::*;
use std::f64::consts::PI;
use tetfem_assembly::{body_force_load, ReducedMatrix};
use tetfem_material::{LinearElastic, NeoHookean};
use tetfem_mesh::{box_mesh, BoxSplit};
use tetfem_solve::{
    solve_linear, Cholesky, DirectSolver, FactorReuse, Integrator, Loads, Mass, MotionState, NewtonOptions, Ordering,
    StaticOptions, TimeStepper,
};

const LENGTH: f64 = 1.0;
const DEPTH: f64 = 0.05;
const YOUNGS: f64 = 1e6;
const POISSON: f64 = 0.3;
const DENSITY: f64 = 1000.0;
/// β₁L of a clamped-free beam's first mode: the root of cos x cosh x = −1.
const BETA1_L: f64 = 1.875_104_068_711_961;

/// Euler–Bernoulli's first frequency of the cantilever, rad/s: (β₁L)² √(EI/(ρA L⁴)).
fn euler_bernoulli() -> f64 {
    let (i, a) = (DEPTH.powi(4) / 12.0, DEPTH * DEPTH);
    BETA1_L * BETA1_L * (YOUNGS * i / (DENSITY * a)).sqrt() / (LENGTH * LENGTH)
}

/// The cantilever [0, 1] × [0, 0.05]² m with `m` cubes through the depth, clamped at
/// x = 0: its assembler (4- or 10-node tets), fixes, consistent mass, and the nodes of its
/// free end.
fn cantilever(m: usize, order: ElementOrder) -> (Assembler, DofMap, Mass, Vec<usize>) {
    let h = DEPTH / m as f64;
    let nx = (LENGTH / h).round() as usize;
    let mesh = box_mesh([nx + 1, m + 1, m + 1], h, BoxSplit::Conforming).unwrap();
    let material: Arc<dyn Material> = Arc::new(LinearElastic::new(lame(YOUNGS, POISSON)));
    let (asm, positions) = match order {
        ElementOrder::Tet4 => (Assembler::new(&mesh, material), mesh.vertices().to_vec()),
        ElementOrder::Tet10 => {
            let (_, asm, positions) = quadratic_model(&mesh, material);
            (asm, positions)
        }
    };
    let dofs = prescribe_nodes(&positions, |n| positions[n].x < 1e-9, |_| Vector3::zeros());
    let tip = (0..positions.len()).filter(|&n| positions[n].x > LENGTH - 1e-9).collect();
    let mass = Mass::Consistent(asm.mass_matrix(&vec![DENSITY; asm.num_elements()]));
    (asm, dofs, mass, tip)
}

/// The lowest frequency of K φ = ω² M φ on the free DOFs by inverse iteration (K factored
/// once); the two bending modes of the square section are one eigenvalue up to the mesh's
/// slight anisotropy, so the iteration settles in their plane at the lower.
fn lowest_frequency(asm: &Assembler, dofs: &DofMap, mass: &Mass) -> f64 {
    let Mass::Consistent(m) = mass else { unreachable!() };
    let mut k = asm.new_stiffness();
    asm.stiffness(asm.rest_positions(), &mut k).unwrap();
    let (kr, mr) = (ReducedMatrix::new(&k, dofs), ReducedMatrix::new(m, dofs));
    let mut chol = Cholesky::analyze(kr.as_csmat(), Ordering::Auto).unwrap();
    chol.factor(kr.as_csmat()).unwrap();
    let n = dofs.num_free();
    let apply = |a: &sprs::CsMat<f64>, x: &[f64]| -> Vec<f64> {
        a.outer_iterator().map(|row| row.iter().map(|(j, v)| v * x[j]).sum()).collect()
    };
    let mut x: Vec<f64> = (0..n).map(|i| 1.0 + (i % 3) as f64).collect();
    let mut omega2 = 0.0;
    for _ in 0..60 {
        let mut y = apply(mr.as_csmat(), &x);
        chol.solve_in_place(&mut y);
        let (ky, my) = (apply(kr.as_csmat(), &y), apply(mr.as_csmat(), &y));
        let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(p, q)| p * q).sum::<f64>();
        let next = dot(&y, &ky) / dot(&y, &my);
        let norm = dot(&y, &my).sqrt();
        x = y.iter().map(|v| v / norm).collect();
        if (next - omega2).abs() < 1e-14 * next {
            omega2 = next;
            break;
        }
        omega2 = next;
    }
    omega2.sqrt()
}

/// The mean vertical displacement of the tip over a motion, released from the static
/// deflection under its own weight, Newmark with `steps_per_period` steps of the
/// Euler–Bernoulli period for `periods` periods, damped by Rayleigh `[α, β]`.
fn released_tip(
    asm: &Assembler,
    dofs: &DofMap,
    mass: &Mass,
    tip: &[usize],
    rayleigh: [f64; 2],
    steps_per_period: usize,
    periods: usize,
) -> (f64, Vec<f64>) {
    let mut g = vec![0.0; asm.num_dofs()];
    body_force_load(asm, &vec![DENSITY; asm.num_elements()], Vector3::new(0.0, 0.0, -9.81), &mut g);
    let deflected = solve_linear(asm, dofs, &g, &StaticOptions::default()).unwrap();
    let dt = 2.0 * PI / euler_bernoulli() / steps_per_period as f64;
    let stepper = TimeStepper::new(asm, mass, dofs, Integrator::Newmark, dt, NewtonOptions::default())
        .unwrap()
        .with_rayleigh(rayleigh[0], rayleigh[1])
        .unwrap();
    let mut state = MotionState::new(0.0, deflected.positions, vec![0.0; asm.num_dofs()]);
    let zero = vec![0.0; asm.num_dofs()];
    stepper.start(&mut state, &Loads::dead(&zero)).unwrap();
    let rest = asm.rest_positions();
    let uz =
        |s: &MotionState| tip.iter().map(|&n| s.positions[3 * n + 2] - rest[3 * n + 2]).sum::<f64>() / tip.len() as f64;
    let mut series = vec![uz(&state)];
    let mut solver = FactorReuse::new(Box::new(DirectSolver::new(Ordering::Auto)));
    for _ in 0..steps_per_period * periods {
        assert!(stepper.step(&mut state, &Loads::dead(&zero), &mut solver).unwrap().status.is_converged());
        series.push(uz(&state));
    }
    (dt, series)
}

/// The mean period of a signal from its upward zero crossings (linearly interpolated),
/// first to last.
fn period_from_crossings(dt: f64, u: &[f64]) -> f64 {
    let crossings: Vec<f64> = u
        .windows(2)
        .enumerate()
        .filter(|(_, w)| w[0] < 0.0 && w[1] >= 0.0)
        .map(|(i, w)| (i as f64 + w[0] / (w[0] - w[1])) * dt)
        .collect();
    assert!(crossings.len() >= 2, "{} crossings", crossings.len());
    (crossings[crossings.len() - 1] - crossings[0]) / (crossings.len() - 1) as f64
}

/// Reference problem: the first bending frequency of a clamped cantilever (L/d = 20),
/// Euler–Bernoulli's (β₁L)² √(EI/(ρA L⁴)); Timoshenko's shear and rotary inertia lower
/// it by about ½(β₁L)²(r/L)²(1 + E/(κG)) = 0.15 % at this slenderness. The discrete
/// frequency (inverse iteration) converges from above with the mesh and order; 10-node
/// tets two across are within 0.5 %. Released from its static sag (10-node tets one
/// across), the tip's zero
/// crossings under Newmark (100 steps per period, its period elongation
/// Ω = 2/dt · atan(ω dt/2) undone) give the discrete frequency to 0.2 %.
#[test]
fn cantilever_vibrates_at_its_beam_frequency() {
    let reference = euler_bernoulli();
    eprintln!("cantilever 1 × 0.05 × 0.05 m, E = 1 MPa, ν = 0.3, ρ = 1000: Euler–Bernoulli ω₁ = {reference:.5} rad/s");
    eprintln!("{:>8} {:>6} {:>8} {:>12} {:>9}", "elements", "depth", "DOFs", "ω₁ rad/s", "error %");
    let mut errors = Vec::new();
    for (order, m) in
        [(ElementOrder::Tet4, 1), (ElementOrder::Tet4, 2), (ElementOrder::Tet10, 1), (ElementOrder::Tet10, 2)]
    {
        let (asm, dofs, mass, _) = cantilever(m, order);
        let omega = lowest_frequency(&asm, &dofs, &mass);
        let error = (omega - reference) / reference;
        eprintln!("{:>8} {m:>6} {:>8} {omega:>12.5} {:>9.3}", format!("{order:?}"), dofs.num_free(), 100.0 * error);
        errors.push(error);
    }
    // Too stiff everywhere (a conforming discretization's eigenvalues bound from above;
    // the beam theory's slight excess of 0.15 % is below every error here), and falling
    // with the mesh for each order and with the order on each mesh.
    assert!(errors.iter().all(|&e| e > 0.0), "{errors:?}");
    assert!(errors[1] < errors[0] && errors[3] < errors[2] && errors[2] < errors[0], "{errors:?}");
    assert!(errors[3] < 5e-3, "10-node tets two across: {:.3} %", 100.0 * errors[3]);
    // The same frequency from the motion (10-node tets one across, to keep it quick).
    let (asm, dofs, mass, tip) = cantilever(1, ElementOrder::Tet10);
    let discrete = lowest_frequency(&asm, &dofs, &mass);
    let (dt, u) = released_tip(&asm, &dofs, &mass, &tip, [0.0, 0.0], 100, 4);
    let measured = 2.0 * PI / period_from_crossings(dt, &u);
    let omega = 2.0 / dt * (measured * dt / 2.0).tan();
    let off = (omega - discrete) / discrete;
    eprintln!(
        "released from its sag: zero crossings give ω₁ = {omega:.5} rad/s (Newmark's elongation undone), \
         {:.3} % from the discrete eigenvalue, {:.3} % from Euler–Bernoulli",
        100.0 * off,
        100.0 * (omega - reference) / reference
    );
    assert!(off.abs() < 2e-3, "{off:e}");
}

/// Rayleigh damping C = αM + βK₀ gives the first mode the damping ratio
/// ζ = α/(2ω) + βω/2; the logarithmic decrement of the released cantilever's tip peaks,
/// δ = 2πζ/√(1 − ζ²), measures it to 2 % (the higher modes, damped more by β, leave the
/// first mode's peaks alone after a period).
#[test]
fn rayleigh_damping_decays_at_its_damping_ratio() {
    let (asm, dofs, mass, tip) = cantilever(1, ElementOrder::Tet10);
    let omega = lowest_frequency(&asm, &dofs, &mass);
    // ζ = 2 %, half from each term at the first mode.
    let zeta = 0.02;
    let (alpha, beta) = (zeta * omega, zeta / omega);
    let (_, u) = released_tip(&asm, &dofs, &mass, &tip, [alpha, beta], 100, 6);
    // Peaks: local maxima of −u (the tip starts down), one per period.
    let peaks: Vec<f64> = u.windows(3).filter(|w| -w[1] > -w[0] && -w[1] >= -w[2]).map(|w| -w[1]).collect();
    assert!(peaks.len() >= 5, "{} peaks", peaks.len());
    let n = peaks.len() - 1;
    let delta = (peaks[1] / peaks[n]).ln() / (n - 1) as f64;
    let measured = delta / (4.0 * PI * PI + delta * delta).sqrt();
    eprintln!(
        "Rayleigh α = {alpha:.4} 1/s, β = {beta:.3e} s: ζ = {zeta} predicted, {measured:.5} from the decrement over {} \
         periods",
        n - 1
    );
    assert!((measured - zeta).abs() < 0.02 * zeta, "ζ measured {measured} vs {zeta}");
}

/// A Neo-Hookean bar (0.1 × 0.02 × 0.02 m, E = 100 kPa, ν = 0.3) clamped at one end and
/// released from its equilibrium stretched by 10 % and by 40 %, steps of 1/50 of the
/// period of its first longitudinal mode. The release sends a step wave down the bar,
/// which excites every longitudinal mode. The energy-conserving midpoint keeps the energy
/// to 1e-8 over 1000 steps at 40 % (measured 1.3e-10, 6.4 Newton iterations a step).
/// Newmark's average acceleration keeps a nonlinear system's energy only approximately:
/// within 5 % over 1000 steps at 10 % (2.2 % measured), while at 40 % the energy of the
/// unresolved high modes grows until it dominates (measured: ×29 after 1000 steps; not
/// run here). Backward Euler's energy never rises from one step to the next and BDF2's
/// stays below the start (200 steps each, both stretches).
#[test]
fn a_neohookean_bar_released_from_a_large_stretch() {
    let mesh = box_mesh([11, 3, 3], 0.01, BoxSplit::Conforming).unwrap();
    let material: Arc<dyn Material> = Arc::new(NeoHookean::new(lame(1e5, 0.3)));
    let asm = Assembler::new(&mesh, material);
    let dofs = prescribe(&mesh, |_, p| p.x < 1e-9, |_| Vector3::zeros());
    let mass = Mass::Consistent(asm.mass_matrix(&vec![DENSITY; asm.num_elements()]));
    let rest = asm.rest_positions().to_vec();
    // The first longitudinal mode of a fixed-free bar: T = 4L/c, c = √(E/ρ).
    let period = 4.0 * 0.1 / (1e5f64 / DENSITY).sqrt();
    let dt = period / 50.0;
    let zero = vec![0.0; asm.num_dofs()];
    for stretch in [0.1, 0.4] {
        // The stretched equilibrium: the free end pulled along x, free laterally.
        let pulled: Vec<(usize, f64)> = (0..asm.num_dofs())
            .filter(|&d| rest[d - d % 3] < 1e-9 || (rest[d - d % 3] > 0.1 - 1e-9 && d % 3 == 0))
            .map(|d| (d, if rest[d - d % 3] > 0.05 { 0.1 * stretch } else { 0.0 }))
            .collect();
        let pulled = DofMap::new(asm.num_dofs(), pulled).unwrap();
        let options = StaticOptions { load_steps: 4, ..StaticOptions::default() };
        let stretched = tetfem_solve::solve_newton(&asm, &pulled, &zero, &options).unwrap().positions;
        let integrators: &[Integrator] = if stretch < 0.2 {
            &[Integrator::BackwardEuler, Integrator::Bdf2, Integrator::Newmark, Integrator::EnergyConserving]
        } else {
            &[Integrator::BackwardEuler, Integrator::Bdf2, Integrator::EnergyConserving]
        };
        for &integrator in integrators {
            let newton = NewtonOptions { rtol: 1e-12, ..NewtonOptions::default() };
            let stepper = TimeStepper::new(&asm, &mass, &dofs, integrator, dt, newton).unwrap();
            let mut state = MotionState::new(0.0, stretched.clone(), vec![0.0; asm.num_dofs()]);
            stepper.start(&mut state, &Loads::dead(&zero)).unwrap();
            let energy = |s: &MotionState| mass.kinetic(&s.velocities) + asm.energy(&s.positions);
            let e0 = energy(&state);
            let mut solver = DirectSolver::new(Ordering::Auto);
            let (mut worst, mut highest, mut rise, mut last, mut newton_total) = (0.0f64, 1.0f64, 0.0f64, e0, 0);
            // 1000 steps where the energy is the point: Newmark at 10 %, the
            // energy-conserving midpoint at 40 %.
            let steps = match integrator {
                Integrator::Newmark => 1000,
                Integrator::EnergyConserving if stretch > 0.2 => 1000,
                _ => 200,
            };
            for n in 1..=steps {
                let sol = stepper.step(&mut state, &Loads::dead(&zero), &mut solver).unwrap();
                assert!(sol.status.is_converged(), "{integrator:?} step {n}: {:?}", sol.status);
                newton_total += sol.newton_iterations;
                let e = energy(&state);
                worst = worst.max((e - e0).abs() / e0);
                highest = highest.max(e / e0);
                rise = rise.max((e - last) / e0);
                last = e;
            }
            eprintln!(
                "Neo-Hookean bar from {:.0} % stretch, {integrator:?}, {steps} steps of T/50: energy at the end {:.4} of \
                 the start, off by at most {worst:.2e}, largest rise in a step {rise:.1e}, {:.1} Newton iterations a step",
                100.0 * stretch,
                last / e0,
                newton_total as f64 / steps as f64
            );
            match integrator {
                Integrator::Newmark => assert!(worst < 0.05, "Newmark energy off by {worst:e}"),
                Integrator::EnergyConserving => assert!(worst < 1e-8, "energy-conserving midpoint off by {worst:e}"),
                Integrator::Bdf2 => assert!(highest <= 1.0 + 1e-12, "BDF2 rose to {highest} of the start"),
                _ => assert!(rise <= 1e-12, "backward Euler gained {rise:e} of the energy in a step"),
            }
        }
    }
}
