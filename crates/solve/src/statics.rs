//! Static equilibrium: one linear solve, or Newton with a line search on the total
//! potential energy.

use crate::cholesky::{Cholesky, Ordering};
use crate::iterative::{CgOptions, CgReport, Pcg};
use crate::SolveError;
use std::time::Instant;
use tetfem_assembly::{Assembler, AssemblyError, DofMap, ReducedMatrix, StiffnessMatrix};

/// Relative size of the roundoff in a total energy: below this fraction of |E| + |W|, an
/// energy change is noise, not a decrease or increase.
const ENERGY_ROUNDOFF: f64 = 1e4 * f64::EPSILON;

/// Settings of a static solve.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StaticOptions {
    /// Converged when ‖r‖ ≤ rtol·max(‖f_ext‖, ‖r₀‖) on the free DOFs, r₀ the residual at
    /// the start of the load step (which carries prescribed displacements).
    pub rtol: f64,
    /// Newton iterations allowed per load step.
    pub max_iterations: usize,
    /// The load (forces and prescribed displacements) is applied in this many equal
    /// increments, each solved to equilibrium.
    pub load_steps: usize,
    /// Fill-reducing ordering for the Cholesky factorization.
    pub ordering: Ordering,
    /// Armijo constant of the sufficient-decrease test.
    pub armijo: f64,
    /// Step halvings allowed in one line search.
    pub max_halvings: usize,
    /// How each linear system (K u = r) is solved.
    pub solver: LinearSolver,
    /// Settings of the conjugate-gradient solver, when it is the one used.
    pub cg: CgOptions,
}

/// How a static solve solves its linear systems.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LinearSolver {
    /// Sparse Cholesky: exact to roundoff, memory nnz(L).
    #[default]
    Direct,
    /// Preconditioned conjugate gradients ([`CgOptions`]): memory O(nnz(K)), accurate to
    /// its tolerance, time set by the conditioning.
    ConjugateGradient,
}

impl Default for StaticOptions {
    fn default() -> Self {
        StaticOptions {
            rtol: 1e-9,
            max_iterations: 50,
            load_steps: 1,
            ordering: Ordering::Auto,
            armijo: 1e-4,
            max_halvings: 40,
            solver: LinearSolver::Direct,
            cg: CgOptions::default(),
        }
    }
}

/// How a solve ended.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "status", content = "reason", rename_all = "snake_case")]
pub enum Status {
    /// The residual met the tolerance.
    Converged,
    /// The iteration stopped before the tolerance was met; the positions are the last
    /// iterate, not a solution.
    NotConverged(String),
}

impl Status {
    /// Whether the solve converged.
    pub fn is_converged(&self) -> bool {
        matches!(self, Status::Converged)
    }
}

/// One Newton iterate: its residual and energy, and the step taken from it.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct IterationLog {
    /// Load step, from 1.
    pub load_step: usize,
    /// Iteration within the load step, from 0 (the start of the step).
    pub iteration: usize,
    /// ‖r‖ on the free DOFs, in newtons.
    pub residual: f64,
    /// ‖r‖ divided by the convergence reference.
    pub relative_residual: f64,
    /// Total potential energy E(x) − f_ext·(x − X), in joules.
    pub energy: f64,
    /// Smallest det F over the elements.
    pub min_j: f64,
    /// Line-search step length taken from this iterate (0 for the last one).
    pub step: f64,
    /// Diagonal shift that made the tangent factorizable (0 when none was needed).
    pub shift: f64,
    /// What happened, in words.
    pub note: String,
}

/// Wall time spent in each stage, in seconds.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Timings {
    /// Stiffness assembly (and reduction to free DOFs).
    pub assembly: f64,
    /// Force and energy evaluations.
    pub residual: f64,
    /// Symbolic analysis and ordering.
    pub analysis: f64,
    /// Numeric factorizations (or preconditioner setups).
    pub factorization: f64,
    /// Triangular solves (or conjugate-gradient iterations).
    pub solve: f64,
}

/// The result of a static solve.
#[derive(Debug, Clone, PartialEq)]
pub struct StaticSolution {
    /// Final positions, flat, all DOFs.
    pub positions: Vec<f64>,
    /// Whether it converged.
    pub status: Status,
    /// Per-iterate log (for a linear solve: the rest state and the solution).
    pub iterations: Vec<IterationLog>,
    /// Final ‖r‖ on the free DOFs.
    pub residual: f64,
    /// Time per stage.
    pub timings: Timings,
    /// The ordering used by the factorization.
    pub ordering: Ordering,
    /// Stored values in the Cholesky factor (or the preconditioner).
    pub factor_len: usize,
    /// Newton iterations in all (0 for a linear solve).
    pub newton_iterations: usize,
    /// The linear solver used.
    pub solver: LinearSolver,
    /// Conjugate-gradient iterations in all (0 for the direct solver).
    pub cg_iterations: usize,
    /// The largest relative residual any conjugate-gradient solve ended with.
    pub cg_max_relative_residual: f64,
}

impl StaticSolution {
    /// Displacement u = x − X.
    pub fn displacement(&self, rest: &[f64]) -> Vec<f64> {
        self.positions.iter().zip(rest).map(|(x, x0)| x - x0).collect()
    }
}

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// The factorization, or the iterative solver with its preconditioner.
enum Backend {
    Direct(Box<Cholesky>),
    Cg(Pcg),
}

/// The pieces of a static problem shared by the linear and Newton solvers.
struct Problem<'a> {
    asm: &'a Assembler,
    dofs: &'a DofMap,
    f_ext: &'a [f64],
    k_full: StiffnessMatrix,
    k_red: Option<ReducedMatrix>,
    backend: Option<Backend>,
    timings: Timings,
    ordering: Ordering,
    solver: LinearSolver,
    cg_options: CgOptions,
    cg_iterations: usize,
    cg_worst: f64,
    cg_unconverged: Option<CgReport>,
    scratch: Vec<f64>,
    follower: Option<&'a dyn FollowerLoad>,
    follower_scratch: Vec<f64>,
    /// The load factor the follower load's tangent is taken at.
    load_factor: f64,
}

impl<'a> Problem<'a> {
    fn new(
        asm: &'a Assembler,
        dofs: &'a DofMap,
        f_ext: &'a [f64],
        options: &StaticOptions,
    ) -> Result<Self, SolveError> {
        let n = asm.num_dofs();
        if dofs.num_dofs() != n || f_ext.len() != n {
            return Err(SolveError::InvalidMatrix {
                reason: format!(
                    "{} DOFs in the mesh, {} in the DOF map, {} in the load",
                    n,
                    dofs.num_dofs(),
                    f_ext.len()
                ),
            });
        }
        if dofs.num_free() == 0 {
            return Err(SolveError::NothingFree);
        }
        Ok(Problem {
            asm,
            dofs,
            f_ext,
            k_full: asm.new_stiffness(),
            k_red: None,
            backend: None,
            timings: Timings::default(),
            ordering: options.ordering,
            solver: options.solver,
            cg_options: options.cg,
            cg_iterations: 0,
            cg_worst: 0.0,
            cg_unconverged: None,
            scratch: vec![0.0; n],
            follower: None,
            follower_scratch: Vec::new(),
            load_factor: 1.0,
        })
    }

    /// Free-DOF residual r = t·f_ext + f_int(x).
    fn residual(&mut self, x: &[f64], t: f64) -> Result<Vec<f64>, AssemblyError> {
        let start = Instant::now();
        self.asm.force(x, &mut self.scratch)?;
        if let Some(load) = self.follower {
            self.follower_scratch.clear();
            self.follower_scratch.resize(x.len(), 0.0);
            load.add_force(x, t, &mut self.follower_scratch);
            for (s, f) in self.scratch.iter_mut().zip(&self.follower_scratch) {
                *s += f;
            }
        }
        let r = self.dofs.free_dofs().iter().map(|&d| t * self.f_ext[d] + self.scratch[d]).collect();
        self.timings.residual += start.elapsed().as_secs_f64();
        Ok(r)
    }

    /// Total potential E(x) − t·f_ext·(x − X) and the size of its roundoff.
    fn potential(&mut self, x: &[f64], t: f64) -> (f64, f64) {
        let start = Instant::now();
        let e = self.asm.energy(x);
        let w: f64 =
            t * x.iter().zip(self.asm.rest_positions()).zip(self.f_ext).map(|((x, x0), f)| f * (x - x0)).sum::<f64>();
        self.timings.residual += start.elapsed().as_secs_f64();
        (e - w, ENERGY_ROUNDOFF * (e.abs() + w.abs()))
    }

    /// Assembles and factors K(x) (+ shift·I), analyzing the pattern the first time.
    fn factor(&mut self, x: &[f64], shift: f64) -> Result<(), SolveError> {
        if shift == 0.0 || self.k_red.is_none() {
            let start = Instant::now();
            self.asm.stiffness(x, &mut self.k_full)?;
            if let Some(load) = self.follower {
                // The residual's derivative is −K + ∂f_ext/∂x; only the symmetric part of
                // the load's term fits a Cholesky factorization (for a closed surface, or
                // one with fixed edges, that is all of it).
                let jacobian = load.jacobian(x, self.load_factor);
                self.k_full.add_triplets(&jacobian, -0.5, true)?;
            }
            match &mut self.k_red {
                Some(k) => k.refill(&self.k_full),
                None => self.k_red = Some(ReducedMatrix::new(&self.k_full, self.dofs)),
            }
            self.timings.assembly += start.elapsed().as_secs_f64();
        }
        let k = self.k_red.as_ref().expect("assembled above").as_csmat();
        if self.backend.is_none() {
            let start = Instant::now();
            self.backend = Some(match self.solver {
                LinearSolver::Direct => Backend::Direct(Box::new(Cholesky::analyze(k, self.ordering)?)),
                LinearSolver::ConjugateGradient => Backend::Cg(Pcg::new(k, &self.cg_options)?),
            });
            self.timings.analysis += start.elapsed().as_secs_f64();
        }
        let start = Instant::now();
        let result = match self.backend.as_mut().expect("analyzed above") {
            Backend::Direct(chol) => chol.factor_shifted(k, shift),
            Backend::Cg(cg) => cg.setup(k, shift),
        };
        self.timings.factorization += start.elapsed().as_secs_f64();
        result
    }

    /// Overwrites `rhs` with the solution of K u = rhs for the last factored K.
    ///
    /// The direct solver cannot fail here; conjugate gradients report a matrix found
    /// indefinite on the way, and record a solve that stopped short of its tolerance.
    fn solve(&mut self, rhs: &mut [f64]) -> Result<(), SolveError> {
        let start = Instant::now();
        let result = match self.backend.as_ref().expect("factored before solving") {
            Backend::Direct(chol) => {
                chol.solve_in_place(rhs);
                Ok(())
            }
            Backend::Cg(cg) => {
                let k = self.k_red.as_ref().expect("assembled").as_csmat();
                let mut x = vec![0.0; rhs.len()];
                cg.solve(k, rhs, &mut x).map(|report| {
                    rhs.copy_from_slice(&x);
                    self.cg_iterations += report.iterations;
                    self.cg_worst = self.cg_worst.max(report.relative_residual);
                    if !report.converged {
                        self.cg_unconverged = Some(report);
                    }
                })
            }
        };
        self.timings.solve += start.elapsed().as_secs_f64();
        result
    }

    /// Mean |K_ii| of the reduced tangent: the scale of diagonal shifts.
    fn mean_diagonal(&self) -> f64 {
        let k = self.k_red.as_ref().expect("assembled").as_csmat();
        let s: f64 = k.diag_iter().map(|v| v.map_or(0.0, |v| v.abs())).sum();
        s / k.rows() as f64
    }

    /// A force below which a residual is roundoff: ε-level relative to K·L.
    fn residual_floor(&self) -> f64 {
        let k = self.k_red.as_ref().map_or(0.0, |_| self.mean_diagonal());
        let x0 = self.asm.rest_positions();
        let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
        for (d, &x) in x0.iter().enumerate() {
            lo[d % 3] = lo[d % 3].min(x);
            hi[d % 3] = hi[d % 3].max(x);
        }
        let diag = (0..3).map(|c| (hi[c] - lo[c]).powi(2)).sum::<f64>().sqrt();
        f64::EPSILON * k * diag * (self.dofs.num_free() as f64).sqrt()
    }

    fn finish(
        self,
        positions: Vec<f64>,
        status: Status,
        iterations: Vec<IterationLog>,
        residual: f64,
        newton: usize,
    ) -> StaticSolution {
        StaticSolution {
            positions,
            status,
            iterations,
            residual,
            ordering: match &self.backend {
                Some(Backend::Direct(c)) => c.ordering(),
                _ => self.ordering,
            },
            factor_len: match &self.backend {
                Some(Backend::Direct(c)) => c.factor_len(),
                Some(Backend::Cg(cg)) => cg.preconditioner_len(),
                None => 0,
            },
            timings: self.timings,
            newton_iterations: newton,
            solver: self.solver,
            cg_iterations: self.cg_iterations,
            cg_max_relative_residual: self.cg_worst,
        }
    }
}

/// Linear statics: one assembly of K at the rest state and one solve, u_f = K_ff⁻¹ r with
/// r = f_ext + f_int(X + u_prescribed) on the free DOFs, which for a linear material is
/// f_ext − K u_prescribed: prescribed displacements move to the right-hand side.
///
/// # Errors
/// [`SolveError::NotPositiveDefinite`] if K is singular on the free DOFs (the body can move
/// rigidly, or a part of it is not held), and errors of the assembly.
pub fn solve_linear(
    asm: &Assembler,
    dofs: &DofMap,
    f_ext: &[f64],
    options: &StaticOptions,
) -> Result<StaticSolution, SolveError> {
    let mut p = Problem::new(asm, dofs, f_ext, options)?;
    let mut x = dofs.prescribed_positions(asm.rest_positions());
    p.factor(asm.rest_positions(), 0.0)?;
    let mut u = p.residual(&x, 1.0)?;
    let r0 = norm(&u);
    let reference = norm(&dofs.restrict(f_ext)).max(r0);
    p.solve(&mut u)?;
    dofs.add_free(&mut x, &u, 1.0);
    let r = p.residual(&x, 1.0)?;
    let residual = norm(&r);
    let (min_j, _) = asm.min_jacobian(&x);
    let tol = (options.rtol * reference).max(p.residual_floor());
    let log = |iteration, residual: f64, min_j, step, note: &str| IterationLog {
        load_step: 1,
        iteration,
        residual,
        relative_residual: if reference > 0.0 { residual / reference } else { 0.0 },
        energy: f64::NAN,
        min_j,
        step,
        shift: 0.0,
        note: note.into(),
    };
    let iterations = vec![log(0, r0, 1.0, 1.0, "rest state"), log(1, residual, min_j, 0.0, "linear solve")];
    let status = if let Some(cg) = p.cg_unconverged {
        Status::NotConverged(format!(
            "conjugate gradients stopped after {} iterations at relative residual {:.2e} (tolerance {:e}); \
             allow more iterations (cg_max_iterations) or use the direct solver",
            cg.iterations, cg.relative_residual, options.cg.rtol
        ))
    } else if residual <= tol.max(1e-6 * reference) {
        Status::Converged
    } else {
        Status::NotConverged(format!(
            "residual {residual:e} after the linear solve exceeds {tol:e}: K is ill-conditioned"
        ))
    };
    Ok(p.finish(x, status, iterations, residual, 0))
}

/// Nonlinear statics by Newton's method with the true tangent and a backtracking
/// (Armijo) line search on the total potential energy Π(x) = E(x) − f_ext·(x − X).
///
/// - A trial step where any element has J ≤ 0 (infinite energy) is halved.
/// - Near the solution the energy change drops below the roundoff of Π itself; there a
///   step is accepted if it lowers ‖r‖, so tight tolerances are reached instead of
///   stalling.
/// - If the tangent is not positive definite, a diagonal shift, grown tenfold until the
///   factorization succeeds, gives a descent direction; the log says so.
/// - Converged when ‖r‖ ≤ max(rtol·max(‖f_ext‖, ‖r₀‖), floor), with a roundoff floor
///   relative to K·L: the same scene converges the same way in any units.
///
/// A run that stops early returns `Ok` with [`Status::NotConverged`] and its last iterate.
///
/// # Errors
/// [`SolveError::NotPositiveDefinite`] if K is singular at the rest state (the body can
/// move rigidly), [`SolveError::InitialState`] if the starting state is inadmissible.
pub fn solve_newton(
    asm: &Assembler,
    dofs: &DofMap,
    f_ext: &[f64],
    options: &StaticOptions,
) -> Result<StaticSolution, SolveError> {
    solve_newton_with(asm, dofs, f_ext, None, options)
}

/// Positions-dependent loads, such as pressure that follows the deformed surface.
pub trait FollowerLoad: Sync {
    /// Adds the load at positions `x` (flat, all DOFs), scaled by the load factor `t`, to
    /// `out`.
    fn add_force(&self, x: &[f64], t: f64, out: &mut [f64]);

    /// The load's derivative ∂f/∂x at `x` and load factor `t`, as `(row, col, value)`
    /// triplets summed where they repeat; each pair of DOFs must share an element. Newton
    /// adds its symmetric part to the tangent. The default, no triplets, leaves the
    /// tangent elastic (linear convergence).
    fn jacobian(&self, x: &[f64], t: f64) -> Vec<(usize, usize, f64)> {
        let _ = (x, t);
        Vec::new()
    }
}

/// [`solve_newton`] with an additional follower load.
///
/// A follower load has no potential in general (its tangent is not symmetric). The tangent
/// is the elastic stiffness minus the symmetric part of the load's
/// [`jacobian`](FollowerLoad::jacobian) (exact for a closed pressurised surface or one with
/// fixed edges; otherwise the skew part is left out and convergence is fast but not
/// quadratic), and each line search freezes the load at the current iterate: it accepts a
/// step that satisfies the Armijo test on the energy with the frozen load's work, or that
/// lowers the true residual norm by the Armijo ratio. A load without a Jacobian leaves the
/// tangent elastic: Newton then converges linearly, at a rate set by the load's stiffness
/// relative to the body's, and may stall where that ratio nears 1.
///
/// # Errors
/// As [`solve_newton`].
pub fn solve_newton_with(
    asm: &Assembler,
    dofs: &DofMap,
    f_ext: &[f64],
    follower: Option<&dyn FollowerLoad>,
    options: &StaticOptions,
) -> Result<StaticSolution, SolveError> {
    let mut p = Problem::new(asm, dofs, f_ext, options)?;
    p.follower = follower;
    p.load_factor = 1.0 / options.load_steps.max(1) as f64;
    // The rest-state tangent of a held body is positive definite; a failure here is a
    // modelling error, not something a shift should paper over.
    p.factor(asm.rest_positions(), 0.0)?;
    let f_norm = norm(&dofs.restrict(f_ext));
    let floor = p.residual_floor();
    let steps = options.load_steps.max(1);
    let mut x = asm.rest_positions().to_vec();
    // The rest-state factorization above is the first tangent unless displacements are
    // prescribed, which move the first iterate away from the rest state.
    let mut tangent_current = dofs.prescribed().iter().all(|&u| u == 0.0);
    let mut log = Vec::new();
    let mut newton = 0;
    let mut residual = 0.0;
    for step in 1..=steps {
        let t = step as f64 / steps as f64;
        p.load_factor = t;
        for (d, xd) in x.iter_mut().enumerate() {
            if dofs.is_fixed(d) {
                *xd = asm.rest_positions()[d] + t * dofs.prescribed()[d];
            }
        }
        let mut r = match p.residual(&x, t) {
            Ok(r) => r,
            Err(e) => return Err(SolveError::InitialState { load_step: step, source: e }),
        };
        let reference = (t * f_norm).max(norm(&r));
        let tol = (options.rtol * reference).max(floor);
        let (mut pi, mut pi_roundoff) = p.potential(&x, t);
        let mut iteration = 0;
        // The line search already measured min J of the step it accepted.
        let mut min_j_known: Option<f64> = None;
        loop {
            residual = norm(&r);
            let min_j = min_j_known.take().unwrap_or_else(|| asm.min_jacobian(&x).0);
            let mut entry = IterationLog {
                load_step: step,
                iteration,
                residual,
                relative_residual: if reference > 0.0 { residual / reference } else { 0.0 },
                energy: pi,
                min_j,
                step: 0.0,
                shift: 0.0,
                note: String::new(),
            };
            if residual <= tol {
                entry.note = "converged".into();
                log.push(entry);
                break;
            }
            if iteration >= options.max_iterations {
                entry.note = "iteration limit".into();
                log.push(entry);
                let reason = format!(
                    "load step {step}/{steps}: {} Newton iterations without reaching the tolerance \
                     (residual {residual:e} N, needed {tol:e} N)",
                    options.max_iterations
                );
                return Ok(p.finish(x, Status::NotConverged(reason), log, residual, newton));
            }
            // Tangent, shifted if it is not positive definite.
            // Conjugate gradients find indefiniteness while solving, so the solve is part
            // of the retry; the direct solver finds it while factoring.
            let mut shift = 0.0;
            let mut d = r.clone();
            let mut factored = if std::mem::take(&mut tangent_current) { Ok(()) } else { p.factor(&x, 0.0) };
            factored = factored.and_then(|()| p.solve(&mut d));
            let mut tries = 0;
            while let Err(SolveError::NotPositiveDefinite { .. }) = factored {
                shift = if shift == 0.0 { 1e-8 * p.mean_diagonal() } else { shift * 10.0 };
                tries += 1;
                if tries > 30 {
                    break;
                }
                d.copy_from_slice(&r);
                factored = p.factor(&x, shift).and_then(|()| p.solve(&mut d));
            }
            if let Err(e) = factored {
                entry.note = format!("tangent could not be factored: {e}");
                log.push(entry);
                return Ok(p.finish(x, Status::NotConverged(format!("load step {step}: {e}")), log, residual, newton));
            }
            entry.shift = shift;
            // ∇Π = −r, so the directional derivative along d is −r·d (< 0 for a PD tangent).
            let slope = -dot(&r, &d);
            let mut alpha = 1.0;
            let mut notes = Vec::new();
            if shift > 0.0 {
                notes.push(format!("tangent not positive definite: shifted by {shift:.2e}"));
            }
            // A follower load has no potential; within one line search it is frozen at the
            // current iterate, which keeps the merit's slope at α = 0 equal to −r·d.
            let frozen: Option<Vec<f64>> = follower.map(|load| {
                let mut f = vec![0.0; x.len()];
                load.add_force(&x, t, &mut f);
                f
            });
            let mut accepted = None;
            let mut inverted = 0;
            let mut x_trial = x.clone();
            for _ in 0..=options.max_halvings {
                x_trial.copy_from_slice(&x);
                dofs.add_free(&mut x_trial, &d, alpha);
                let (mut pi_trial, roundoff) = p.potential(&x_trial, t);
                if let Some(f) = &frozen {
                    pi_trial -= f.iter().zip(&x_trial).zip(&x).map(|((f, a), b)| f * (a - b)).sum::<f64>();
                }
                let min_j_trial = if pi_trial.is_finite() { asm.min_jacobian(&x_trial).0 } else { f64::NEG_INFINITY };
                if min_j_trial <= 0.0 {
                    inverted += 1;
                    alpha *= 0.5;
                    continue;
                }
                if pi_trial <= pi + options.armijo * alpha * slope {
                    accepted = Some((pi_trial, roundoff, None, min_j_trial));
                    break;
                }
                // The frozen follower load is only a model of the true one, so a step that
                // lowers the true residual enough is good too.
                if follower.is_some() {
                    if let Ok(r_trial) = p.residual(&x_trial, t) {
                        if norm(&r_trial) <= (1.0 - options.armijo * alpha) * residual {
                            notes.push("accepted on residual decrease (follower load)".into());
                            accepted = Some((pi_trial, roundoff, Some(r_trial), min_j_trial));
                            break;
                        }
                    }
                }
                if (pi_trial - pi).abs() <= pi_roundoff.max(roundoff) {
                    if let Ok(r_trial) = p.residual(&x_trial, t) {
                        if norm(&r_trial) < residual {
                            notes.push("energy change within roundoff: accepted on residual decrease".into());
                            accepted = Some((pi_trial, roundoff, Some(r_trial), min_j_trial));
                            break;
                        }
                    }
                }
                alpha *= 0.5;
            }
            if inverted > 0 {
                notes.push(format!("{inverted} trial step(s) inverted an element: halved"));
            }
            let Some((pi_new, roundoff_new, r_new, min_j_new)) = accepted else {
                notes.push("line search failed".into());
                entry.note = notes.join("; ");
                log.push(entry);
                let reason = format!(
                    "load step {step}/{steps}, iteration {iteration}: the line search found no acceptable step \
                     (residual {residual:e} N); try more load steps"
                );
                return Ok(p.finish(x, Status::NotConverged(reason), log, residual, newton));
            };
            if alpha < 1.0 && notes.is_empty() {
                notes.push("step shortened for sufficient decrease".into());
            }
            entry.step = alpha;
            entry.note = notes.join("; ");
            log.push(entry);
            std::mem::swap(&mut x, &mut x_trial);
            min_j_known = Some(min_j_new);
            // With a follower load, the merit of the next line search starts afresh.
            pi = if follower.is_some() { p.potential(&x, t).0 } else { pi_new };
            pi_roundoff = roundoff_new;
            r = match r_new {
                Some(r) => r,
                None => p.residual(&x, t).map_err(|e| SolveError::InitialState { load_step: step, source: e })?,
            };
            iteration += 1;
            newton += 1;
        }
    }
    Ok(p.finish(x, Status::Converged, log, residual, newton))
}
