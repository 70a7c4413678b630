//! Implicit time stepping against the closed forms of a linear system's vibration mode:
//! started in its lowest mode, the body must follow each integrator's scalar recurrence
//! for that mode (the modes decouple exactly), and Newmark must keep the energy.

use nalgebra::{DMatrix, DVector};
use std::f64::consts::PI;
use std::sync::Arc;
use tetfem_assembly::{Assembler, DofMap, ReducedMatrix};
use tetfem_material::{Lame, LinearElastic};
use tetfem_mesh::{box_mesh, BoxSplit};
use tetfem_solve::{
    DirectSolver, Integrator, Loads, Mass, MotionState, NewtonOptions, Ordering, SolveError, TimeStepper,
};

/// A bar 0.3 × 0.1 × 0.1 m clamped at x = 0, E = 1 MPa, ν = 0.3, ρ = 1000 kg/m³.
fn bar() -> (Assembler, DofMap, Vec<f64>) {
    let mesh = box_mesh([4, 2, 2], 0.1, BoxSplit::Conforming).unwrap();
    let asm = Assembler::new(&mesh, Arc::new(LinearElastic::new(Lame::from_youngs_poisson(1e6, 0.3).unwrap())));
    let x0 = asm.rest_positions().to_vec();
    let dofs =
        DofMap::new(asm.num_dofs(), (0..asm.num_dofs()).filter(|&d| x0[d - d % 3] == 0.0).map(|d| (d, 0.0))).unwrap();
    let rho = vec![1000.0; asm.num_elements()];
    (asm, dofs, rho)
}

fn dense(m: &sprs::CsMat<f64>) -> DMatrix<f64> {
    let mut d = DMatrix::zeros(m.rows(), m.cols());
    for (i, row) in m.outer_iterator().enumerate() {
        for (j, v) in row.iter() {
            d[(i, j)] = *v;
        }
    }
    d
}

/// The bar with its consistent mass, the dense reduced K and M, and its lowest mode.
struct Modal {
    asm: Assembler,
    dofs: DofMap,
    mass: Mass,
    kd: DMatrix<f64>,
    md: DMatrix<f64>,
    omega: f64,
    phi: DVector<f64>,
}

fn modal() -> Modal {
    let (asm, dofs, rho) = bar();
    let mass = Mass::Consistent(asm.mass_matrix(&rho));
    let Mass::Consistent(mm) = &mass else { unreachable!() };
    let mut k = asm.new_stiffness();
    asm.stiffness(asm.rest_positions(), &mut k).unwrap();
    let (kd, md) = (dense(ReducedMatrix::new(&k, &dofs).as_csmat()), dense(ReducedMatrix::new(mm, &dofs).as_csmat()));
    let (omega, phi) = lowest_mode(&kd, &md);
    Modal { asm, dofs, mass, kd, md, omega, phi }
}

/// The lowest mode of K φ = ω² M φ on the free DOFs: (ω, φ with φᵀMφ = 1).
fn lowest_mode(k: &DMatrix<f64>, m: &DMatrix<f64>) -> (f64, DVector<f64>) {
    let l = m.clone().cholesky().unwrap().l();
    let linv = l.clone().try_inverse().unwrap();
    let a = &linv * k * linv.transpose();
    let eig = (0.5 * (&a + a.transpose())).symmetric_eigen();
    let (i, lambda) =
        eig.eigenvalues.iter().enumerate().fold((0, f64::INFINITY), |b, (i, &v)| if v < b.1 { (i, v) } else { b });
    let phi = linv.transpose() * eig.eigenvectors.column(i);
    (lambda.sqrt(), phi)
}

/// The mode's amplitude in a free-DOF vector (M-orthogonal projection) and what is left.
fn project(u: &DVector<f64>, phi: &DVector<f64>, m: &DMatrix<f64>) -> (f64, f64) {
    let q = (phi.transpose() * m * u)[0];
    (q, (u - phi * q).norm())
}

/// Each integrator's own recurrence for one mode ẍ = −ω² x, written from its definition:
/// positions q and velocities p from (q₀, 0), `steps` steps of `dt`.
fn scalar_recurrence(integrator: Integrator, omega: f64, dt: f64, q0: f64, steps: usize) -> Vec<f64> {
    let w2 = omega * omega;
    let mut out = vec![q0];
    let (mut q, mut p, mut a) = (q0, 0.0, -w2 * q0);
    let (mut q_prev, mut p_prev) = (f64::NAN, f64::NAN);
    for n in 0..steps {
        let (qn, pn) = match integrator {
            // q' = q + dt p', p' = p − dt ω² q'.
            Integrator::BackwardEuler => {
                let qn = (q + dt * p) / (1.0 + dt * dt * w2);
                (qn, (qn - q) / dt)
            }
            Integrator::Bdf2 if n == 0 => {
                let qn = (q + dt * p) / (1.0 + dt * dt * w2);
                (qn, (qn - q) / dt)
            }
            // p' = (3q' − 4q + q₋)/(2dt), (3p' − 4p + p₋)/(2dt) = −ω² q': linear in q'.
            Integrator::Bdf2 => {
                let c = 2.0 * dt;
                // 3/c (3q' − 4q + q₋)/c − (4p − p₋)/c = −ω² q'
                let qn = ((3.0 * (4.0 * q - q_prev)) / (c * c) + (4.0 * p - p_prev) / c) / (9.0 / (c * c) + w2);
                (qn, (3.0 * qn - 4.0 * q + q_prev) / c)
            }
            // q' = q + dt p + dt²/4 (a + a'), a' = −ω² q', p' = p + dt/2 (a + a').
            Integrator::Newmark => {
                let qn = (q + dt * p + 0.25 * dt * dt * a) / (1.0 + 0.25 * dt * dt * w2);
                let an = -w2 * qn;
                let pn = p + 0.5 * dt * (a + an);
                a = an;
                (qn, pn)
            }
            // The midpoint rule: q' − q = dt/2 (p + p'), p' − p = −dt ω² (q + q')/2.
            Integrator::EnergyConserving => {
                let h = 0.5 * dt;
                let qn = ((1.0 - h * h * w2) * q + 2.0 * h * p) / (1.0 + h * h * w2);
                (qn, p - h * w2 * (q + qn))
            }
            // Velocity Verlet: q' = q + dt p + dt²/2 a, a' = −ω² q', p' = p + dt/2 (a + a').
            Integrator::CentralDifference => {
                let qn = q + dt * p + 0.5 * dt * dt * a;
                let an = -w2 * qn;
                let pn = p + 0.5 * dt * (a + an);
                a = an;
                (qn, pn)
            }
        };
        (q_prev, p_prev) = (q, p);
        (q, p) = (qn, pn);
        out.push(q);
    }
    out
}

/// Started in the lowest mode at rest, the body follows each integrator's scalar
/// recurrence for that mode to 1e-9 of the amplitude, nothing leaks into other modes, and
/// Newmark's amplitude is its closed form amp · cos(Ω n dt) with Ω = 2/dt · atan(ω dt/2)
/// while its energy ½vᵀMv + ½uᵀKu stays constant to 1e-10.
#[test]
fn a_vibration_mode_follows_each_integrators_recurrence() {
    let Modal { asm, dofs, mass, kd, md, omega, phi } = modal();
    let period = 2.0 * PI / omega;
    let free = dofs.free_dofs();
    let amp = 1e-3;
    let steps = 40;
    let dt = period / 20.0;
    eprintln!("lowest mode ω = {omega:.6e} rad/s (period {period:.4e} s), dt = T/20, {steps} steps");
    for integrator in [Integrator::BackwardEuler, Integrator::Newmark, Integrator::Bdf2, Integrator::EnergyConserving] {
        let mut x = asm.rest_positions().to_vec();
        for (i, &d) in free.iter().enumerate() {
            x[d] += amp * phi[i];
        }
        let mut state = MotionState::new(0.0, x, vec![0.0; asm.num_dofs()]);
        let stepper = TimeStepper::new(&asm, &mass, &dofs, integrator, dt, NewtonOptions::default()).unwrap();
        let f = vec![0.0; asm.num_dofs()];
        stepper.start(&mut state, &Loads::dead(&f)).unwrap();
        let expected = scalar_recurrence(integrator, omega, dt, amp, steps);
        let energy = |s: &MotionState| {
            let u = DVector::from_iterator(free.len(), free.iter().map(|&d| s.positions[d] - asm.rest_positions()[d]));
            let v = DVector::from_iterator(free.len(), free.iter().map(|&d| s.velocities[d]));
            0.5 * (v.transpose() * &md * &v)[0] + 0.5 * (u.transpose() * &kd * &u)[0]
        };
        let e0 = energy(&state);
        let mut solver = DirectSolver::new(Ordering::Auto);
        let (mut worst, mut leak, mut drift) = (0.0f64, 0.0f64, 0.0f64);
        for n in 1..=steps {
            let sol = stepper.step(&mut state, &Loads::dead(&f), &mut solver).unwrap();
            assert!(sol.status.is_converged(), "{integrator:?} step {n}: {:?}", sol.status);
            let u =
                DVector::from_iterator(free.len(), free.iter().map(|&d| state.positions[d] - asm.rest_positions()[d]));
            let (q, rest) = project(&u, &phi, &md);
            worst = worst.max((q - expected[n]).abs() / amp);
            leak = leak.max(rest / (amp * phi.norm()));
            drift = drift.max((energy(&state) - e0).abs() / e0);
            if matches!(integrator, Integrator::Newmark | Integrator::EnergyConserving) {
                let big_omega = 2.0 / dt * (omega * dt / 2.0).atan();
                let closed = amp * (big_omega * n as f64 * dt).cos();
                assert!((q - closed).abs() < 1e-9 * amp, "Newmark step {n}: {q:e} vs amp cos(Ω t) {closed:e}");
            }
        }
        eprintln!(
            "{integrator:?}: amplitude after {steps} steps {:.6} of the start, off its recurrence by {worst:.1e}, \
             leak {leak:.1e}, energy drift {drift:.1e}",
            expected[steps] / amp
        );
        assert!(worst < 1e-9, "{integrator:?}: off the recurrence by {worst:e} of the amplitude");
        assert!(leak < 1e-9, "{integrator:?}: {leak:e} of the amplitude in other modes");
        match integrator {
            Integrator::Newmark | Integrator::EnergyConserving => {
                assert!(drift < 1e-10, "{integrator:?} energy drift {drift:e}")
            }
            // Backward Euler turns the mode's (ωq, p) by atan(ω dt) and shrinks it by
            // (1 + ω²dt²)^(−1/2) per step: the energy ½(p² + ω²q²) by exactly 1/(1 + ω²dt²).
            Integrator::BackwardEuler => {
                let closed = e0 * (1.0 + omega * omega * dt * dt).powi(-(steps as i32));
                assert!(
                    (energy(&state) - closed).abs() < 1e-9 * e0,
                    "backward Euler energy {:e} vs {closed:e}",
                    energy(&state)
                );
            }
            Integrator::Bdf2 => assert!(energy(&state) < e0, "BDF2 gains energy"),
            Integrator::CentralDifference => unreachable!("not in this test"),
        }
    }
}

/// With the lumped mass (row sums for 4-node tets) Newmark still conserves the energy of
/// the linear system it integrates, ½vᵀM_L v + ½uᵀKu, from a general start.
#[test]
fn newmark_conserves_the_energy_with_a_lumped_mass() {
    let (asm, dofs, rho) = bar();
    let lumped = asm.lumped_masses(&rho);
    let mass = Mass::Lumped(lumped);
    let mut k = asm.new_stiffness();
    asm.stiffness(asm.rest_positions(), &mut k).unwrap();
    let kd = dense(ReducedMatrix::new(&k, &dofs).as_csmat());
    let free = dofs.free_dofs();
    let x0 = asm.rest_positions().to_vec();
    // A bend of the bar, and a twist rate.
    let mut x = x0.clone();
    let mut v = vec![0.0; x.len()];
    for &d in free {
        let p = &x0[d - d % 3..d - d % 3 + 3];
        if d % 3 == 2 {
            x[d] += 1e-3 * p[0] * p[0];
        }
        if d % 3 == 1 {
            v[d] = -0.01 * (p[2] - 0.05);
        }
    }
    let mut state = MotionState::new(0.0, x, v);
    let stepper = TimeStepper::new(&asm, &mass, &dofs, Integrator::Newmark, 2e-3, NewtonOptions::default()).unwrap();
    let f = vec![0.0; asm.num_dofs()];
    stepper.start(&mut state, &Loads::dead(&f)).unwrap();
    let energy = |s: &MotionState| {
        let u = DVector::from_iterator(free.len(), free.iter().map(|&d| s.positions[d] - x0[d]));
        mass.kinetic(&s.velocities) + 0.5 * (u.transpose() * &kd * &u)[0]
    };
    let e0 = energy(&state);
    let mut solver = DirectSolver::new(Ordering::Auto);
    for n in 0..50 {
        let sol = stepper.step(&mut state, &Loads::dead(&f), &mut solver).unwrap();
        assert!(sol.status.is_converged(), "step {n}");
        let drift = (energy(&state) - e0).abs() / e0;
        assert!(drift < 1e-10, "step {n}: energy drift {drift:e}");
    }
}

/// A linear motion with constant dt factors its step matrix once: the solver that reuses
/// an unchanged factor gives the same bits as one that refactors every step.
#[test]
fn a_linear_motion_factors_once() {
    let (asm, dofs, rho) = bar();
    let mass = Mass::Consistent(asm.mass_matrix(&rho));
    let x0 = asm.rest_positions().to_vec();
    let mut f = vec![0.0; asm.num_dofs()];
    for d in (2..asm.num_dofs()).step_by(3) {
        if x0[d - 2] > 0.29 {
            f[d] = -1.0;
        }
    }
    let run = |solver: &mut dyn tetfem_solve::SymmetricSolver| {
        let stepper =
            TimeStepper::new(&asm, &mass, &dofs, Integrator::Newmark, 1e-3, NewtonOptions::default()).unwrap();
        let mut state = MotionState::new(0.0, x0.clone(), vec![0.0; x0.len()]);
        stepper.start(&mut state, &Loads::dead(&f)).unwrap();
        for _ in 0..25 {
            assert!(stepper.step(&mut state, &Loads::dead(&f), solver).unwrap().status.is_converged());
        }
        state.positions
    };
    let plain = run(&mut DirectSolver::new(Ordering::Auto));
    let mut reusing = tetfem_solve::FactorReuse::new(Box::new(DirectSolver::new(Ordering::Auto)));
    let reused = run(&mut reusing);
    assert!(plain.iter().zip(&reused).all(|(a, b)| a.to_bits() == b.to_bits()), "reuse changed the result");
    let (factorizations, reuses) = reusing.counts();
    assert_eq!(factorizations, 1, "{reuses} reuses");
    assert!(reuses >= 24, "{reuses} reuses");
}

/// Rayleigh damping C = αM + βK₀ damps the mode by c = α + βω² (φᵀCφ with φᵀMφ = 1):
/// the body follows Newmark's recurrence for q'' + c q' + ω² q = 0, and the energy it
/// loses is exactly the dissipation dt · v̄ᵀCv̄ of each step.
#[test]
fn rayleigh_damping_damps_the_mode_by_alpha_plus_beta_omega_squared() {
    let Modal { asm, dofs, mass, kd, md, omega, phi } = modal();
    let (alpha, beta) = (2.0, 1e-4);
    let c = alpha + beta * omega * omega;
    let dt = 2.0 * PI / omega / 20.0;
    let free = dofs.free_dofs();
    let amp = 1e-3;
    let mut x = asm.rest_positions().to_vec();
    for (i, &d) in free.iter().enumerate() {
        x[d] += amp * phi[i];
    }
    let mut state = MotionState::new(0.0, x, vec![0.0; asm.num_dofs()]);
    let stepper = TimeStepper::new(&asm, &mass, &dofs, Integrator::Newmark, dt, NewtonOptions::default())
        .unwrap()
        .with_rayleigh(alpha, beta)
        .unwrap();
    let f = vec![0.0; asm.num_dofs()];
    stepper.start(&mut state, &Loads::dead(&f)).unwrap();
    let energy = |s: &MotionState| {
        let u = DVector::from_iterator(free.len(), free.iter().map(|&d| s.positions[d] - asm.rest_positions()[d]));
        let v = DVector::from_iterator(free.len(), free.iter().map(|&d| s.velocities[d]));
        0.5 * (v.transpose() * &md * &v)[0] + 0.5 * (u.transpose() * &kd * &u)[0]
    };
    let e0 = energy(&state);
    // Newmark on the damped mode: q' = q + dt p + dt²/4 (a + a'), p' = p + dt/2 (a + a'),
    // a' = −ω² q' − c p'.
    let (mut q, mut p, mut a) = (amp, 0.0, -omega * omega * amp);
    let mut dissipated = 0.0;
    let (mut worst, mut worst_balance) = (0.0f64, 0.0f64);
    let mut solver = DirectSolver::new(Ordering::Auto);
    for n in 1..=40 {
        let lhs = nalgebra::Matrix2::new(1.0, -0.25 * dt * dt, omega * omega, 1.0 + 0.5 * c * dt);
        let rhs = nalgebra::Vector2::new(q + dt * p + 0.25 * dt * dt * a, -c * (p + 0.5 * dt * a));
        let sol = lhs.lu().solve(&rhs).unwrap();
        let (qn, an) = (sol[0], sol[1]);
        p += 0.5 * dt * (a + an);
        (q, a) = (qn, an);
        let before = state.velocities.clone();
        assert!(stepper.step(&mut state, &Loads::dead(&f), &mut solver).unwrap().status.is_converged(), "step {n}");
        dissipated += stepper.dissipated(&before, &state.velocities);
        let u = DVector::from_iterator(free.len(), free.iter().map(|&d| state.positions[d] - asm.rest_positions()[d]));
        let (qh, rest) = project(&u, &phi, &md);
        assert!((qh - q).abs() < 1e-9 * amp && rest < 1e-9 * amp, "step {n}: {qh:e} vs {q:e}, leak {rest:e}");
        worst = worst.max((qh - q).abs() / amp);
        let balance = (energy(&state) + dissipated - e0).abs() / e0;
        worst_balance = worst_balance.max(balance);
        assert!(balance < 1e-10, "step {n}: energy + dissipation off by {balance:e}");
    }
    eprintln!(
        "damped mode: c = {c:.4} 1/s, amplitude after 40 steps {:.4} of the start, off its recurrence by {worst:.1e}, \
         energy + dissipation off by {worst_balance:.1e}",
        q / amp
    );
    // Two periods on: the envelope exp(−c t/2) = 0.767 of the continuous mode, within the
    // discrete frequency's shift.
    let envelope = (-0.5 * c * 40.0 * dt).exp();
    assert!((q / amp - envelope).abs() < 0.01, "{} vs {envelope}", q / amp);
}

/// The dense generalized eigenvalues of K φ = ω² M φ (M diagonal: the lumped mass on the
/// free DOFs), ascending.
fn lumped_frequencies(kd: &DMatrix<f64>, m: &[f64]) -> Vec<f64> {
    let s: Vec<f64> = m.iter().map(|v| 1.0 / v.sqrt()).collect();
    let a = DMatrix::from_fn(kd.nrows(), kd.ncols(), |i, j| s[i] * kd[(i, j)] * s[j]);
    let mut w: Vec<f64> = a.symmetric_eigen().eigenvalues.iter().map(|l| l.max(0.0).sqrt()).collect();
    w.sort_by(f64::total_cmp);
    w
}

/// Central differences with a lumped mass: the stable step is 2/ω_max with ω_max the
/// body's highest frequency, which the Lanczos estimate finds to 1e-8 of the dense
/// eigenvalue; a step beyond it is refused with the numbers; below it, started in the
/// lowest mode, the body follows velocity Verlet's scalar recurrence, and a general start
/// at 0.999 of the stable step stays bounded for 3000 steps.
#[test]
fn central_differences_are_stable_exactly_below_two_over_omega_max() {
    let (asm, dofs, rho) = bar();
    let lumped = asm.lumped_masses(&rho);
    let free = dofs.free_dofs();
    let m_free: Vec<f64> = free.iter().map(|&d| lumped[d / 3]).collect();
    let mass = Mass::Lumped(lumped);
    let mut k = asm.new_stiffness();
    asm.stiffness(asm.rest_positions(), &mut k).unwrap();
    let kd = dense(ReducedMatrix::new(&k, &dofs).as_csmat());
    let omegas = lumped_frequencies(&kd, &m_free);
    let (omega_min, omega_max) = (omegas[0], *omegas.last().unwrap());
    let probe =
        TimeStepper::new(&asm, &mass, &dofs, Integrator::CentralDifference, 1e-9, NewtonOptions::default()).unwrap();
    let stable = probe.stable_step().unwrap().clone();
    eprintln!(
        "ω_max {:.10e} (dense {omega_max:.10e}), stable dt {:.6e} s, {} Lanczos iterations",
        stable.omega_max, stable.dt, stable.lanczos_iterations
    );
    assert!((stable.omega_max - omega_max).abs() < 1e-8 * omega_max, "{} vs {omega_max}", stable.omega_max);
    assert!((stable.dt - 2.0 / stable.omega_max).abs() < 1e-15 * stable.dt);
    // Beyond it: refused, saying by how much.
    let beyond =
        TimeStepper::new(&asm, &mass, &dofs, Integrator::CentralDifference, 1.01 * stable.dt, NewtonOptions::default());
    match beyond {
        Err(e @ SolveError::UnstableTimeStep { .. }) => eprintln!("refused: {e}"),
        other => panic!("a step beyond the stable one was not refused: {:?}", other.err()),
    }
    // Damped: 2/ω (√(1 + ξ²) − ξ), refused at the undamped limit when β > 0.
    let (alpha, beta) = (1.0, 0.1 / omega_max);
    let damped = probe.with_rayleigh(alpha, beta).unwrap().stable_step().unwrap().clone();
    let xi = alpha / (2.0 * stable.omega_max) + beta * stable.omega_max / 2.0;
    assert!((damped.dt - 2.0 / stable.omega_max * ((1.0 + xi * xi).sqrt() - xi)).abs() < 1e-15 * damped.dt);
    assert!(TimeStepper::new(
        &asm,
        &mass,
        &dofs,
        Integrator::CentralDifference,
        0.99 * stable.dt,
        NewtonOptions::default()
    )
    .unwrap()
    .with_rayleigh(alpha, beta)
    .is_err());
    // The lowest mode follows the scalar recurrence.
    let (omega, phi) = {
        let md = DMatrix::from_diagonal(&DVector::from_vec(m_free.clone()));
        lowest_mode(&kd, &md)
    };
    assert!((omega - omega_min).abs() < 1e-9 * omega_min);
    let md = DMatrix::from_diagonal(&DVector::from_vec(m_free.clone()));
    let amp = 1e-3;
    let dt = 0.5 * stable.dt;
    let steps = 400;
    let mut x = asm.rest_positions().to_vec();
    for (i, &d) in free.iter().enumerate() {
        x[d] += amp * phi[i];
    }
    let stepper =
        TimeStepper::new(&asm, &mass, &dofs, Integrator::CentralDifference, dt, NewtonOptions::default()).unwrap();
    let f = vec![0.0; asm.num_dofs()];
    let mut state = MotionState::new(0.0, x, vec![0.0; asm.num_dofs()]);
    stepper.start(&mut state, &Loads::dead(&f)).unwrap();
    let expected = scalar_recurrence(Integrator::CentralDifference, omega, dt, amp, steps);
    let mut solver = DirectSolver::new(Ordering::Auto);
    let mut worst = 0.0f64;
    for n in 1..=steps {
        assert!(stepper.step(&mut state, &Loads::dead(&f), &mut solver).unwrap().status.is_converged());
        let u = DVector::from_iterator(free.len(), free.iter().map(|&d| state.positions[d] - asm.rest_positions()[d]));
        let (q, rest) = project(&u, &phi, &md);
        worst = worst.max((q - expected[n]).abs() / amp);
        assert!(rest < 1e-9 * amp * phi.norm(), "step {n}: leak {rest:e}");
    }
    eprintln!("central differences at dt = {dt:.3e}: off the lowest mode's recurrence by {worst:.1e}");
    assert!(worst < 1e-9, "{worst:e}");
    // A general start (every mode, the highest included) at 0.999 of the stable step.
    let dt = 0.999 * stable.dt;
    let stepper =
        TimeStepper::new(&asm, &mass, &dofs, Integrator::CentralDifference, dt, NewtonOptions::default()).unwrap();
    let mut x = asm.rest_positions().to_vec();
    for (i, &d) in free.iter().enumerate() {
        x[d] += 1e-6 * ((i * 7919) % 13) as f64;
    }
    let mut state = MotionState::new(0.0, x, vec![0.0; asm.num_dofs()]);
    stepper.start(&mut state, &Loads::dead(&f)).unwrap();
    let size =
        |s: &MotionState| free.iter().map(|&d| (s.positions[d] - asm.rest_positions()[d]).abs()).fold(0.0, f64::max);
    let start = size(&state);
    let mut largest = 0.0f64;
    for _ in 0..3000 {
        assert!(stepper.step(&mut state, &Loads::dead(&f), &mut solver).unwrap().status.is_converged());
        largest = largest.max(size(&state));
    }
    eprintln!("at 0.999 of the stable step: largest |u| over 3000 steps {:.2} of the start", largest / start);
    // Started at rest, each mode is q_n = q₀ cos(nθ) with cos θ = 1 − ω²dt²/2 exactly, so
    // no modal amplitude grows below the stable step; the max over DOFs mixes the modes
    // (1.9 measured), beyond it the highest mode would grow geometrically.
    assert!(largest < 5.0 * start, "grew {}×", largest / start);
}

/// Each integrator's order in dt, measured: the bar started in its lowest mode, its
/// state (q, q̇/ω) after one period against the exact (q₀, 0), at 80, 160 and 320 steps per
/// period: backward Euler first order, Newmark and BDF2 second.
#[test]
fn each_integrator_converges_at_its_order_in_dt() {
    let Modal { asm, dofs, mass, md, omega, phi, .. } = modal();
    let free = dofs.free_dofs();
    let period = 2.0 * PI / omega;
    let amp = 1e-3;
    let f = vec![0.0; asm.num_dofs()];
    for (integrator, order) in [
        (Integrator::BackwardEuler, 1.0),
        (Integrator::Newmark, 2.0),
        (Integrator::Bdf2, 2.0),
        (Integrator::EnergyConserving, 2.0),
    ] {
        let errors: Vec<f64> = [80, 160, 320]
            .iter()
            .map(|&steps| {
                let dt = period / steps as f64;
                let mut x = asm.rest_positions().to_vec();
                for (i, &d) in free.iter().enumerate() {
                    x[d] += amp * phi[i];
                }
                let mut state = MotionState::new(0.0, x, vec![0.0; asm.num_dofs()]);
                let stepper = TimeStepper::new(&asm, &mass, &dofs, integrator, dt, NewtonOptions::default()).unwrap();
                stepper.start(&mut state, &Loads::dead(&f)).unwrap();
                let mut solver = tetfem_solve::FactorReuse::new(Box::new(DirectSolver::new(Ordering::Auto)));
                for _ in 0..steps {
                    assert!(stepper.step(&mut state, &Loads::dead(&f), &mut solver).unwrap().status.is_converged());
                }
                let u = DVector::from_iterator(
                    free.len(),
                    free.iter().map(|&d| state.positions[d] - asm.rest_positions()[d]),
                );
                let v = DVector::from_iterator(free.len(), free.iter().map(|&d| state.velocities[d]));
                // After one period the exact motion is back at (q₀, 0): the error of the
                // state (q, q̇/ω), which a phase error enters at first order.
                let (q, p) = (project(&u, &phi, &md).0, project(&v, &phi, &md).0 / omega);
                ((q - amp).powi(2) + p * p).sqrt() / amp
            })
            .collect();
        let rates: Vec<f64> = errors.windows(2).map(|w| (w[0] / w[1]).log2()).collect();
        eprintln!("{integrator:?}: error after one period at T/80, T/160, T/320: {errors:.3?}, rates {rates:.2?}");
        assert!(rates.iter().all(|r| (r - order).abs() < 0.15), "{integrator:?}: rates {rates:?}, expected {order}");
    }
}
