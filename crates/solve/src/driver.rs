//! What Newton, arc-length continuation and the linear solve share: a problem with its
//! tangent in full and reduced form, a linear solver, and the clocks; and the vector norms
//! they measure residuals with.

use crate::cholesky::Inertia;
use crate::linear::{SolveReport, SymmetricSolver};
use crate::outcome::{IterationLog, LinearSolveStats, StaticSolution, Status, StepRecord, Timings};
use crate::problem::Problem;
use crate::SolveError;
use sprs::CsMat;
use std::time::Instant;
use tetfem_assembly::{AssemblyError, ReducedMatrix, StiffnessMatrix};

/// ‖v‖₂, scaled by max |vᵢ| so that the squares neither underflow nor overflow: residuals
/// of 1e-160 N (a scene in tiny units) are not zero, nor those of 1e160 N infinite. NaN if
/// any entry is NaN.
pub(crate) fn norm(v: &[f64]) -> f64 {
    let mut scale = 0.0f64;
    for &x in v {
        if x.is_nan() {
            return f64::NAN;
        }
        scale = scale.max(x.abs());
    }
    if scale == 0.0 || scale.is_infinite() {
        return scale;
    }
    scale * v.iter().map(|x| (x / scale) * (x / scale)).sum::<f64>().sqrt()
}

pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// A problem, its tangent in full and reduced form, a linear solver, and the clocks.
pub(crate) struct Driver<'p, 's> {
    pub problem: &'p mut dyn Problem,
    solver: &'s mut dyn SymmetricSolver,
    k_full: Option<StiffnessMatrix>,
    /// Whether the tangent is kept for later refills (Newton), or, for one linear solve,
    /// dropped once reduced and the reduced one handed to the solver, so that the
    /// factorization's peak memory holds neither.
    keep_full: bool,
    k_red: Option<ReducedMatrix>,
    /// The reduced tangent a one-shot solver handed back because its solves need it.
    k_kept: Option<CsMat<f64>>,
    /// Mean |K_ii| of the last reduced tangent, kept for after it is handed away.
    mean_diag: f64,
    analyzed: bool,
    pub timings: Timings,
    pub linear: LinearSolveStats,
    pub stopped: Option<SolveReport>,
    full: Vec<f64>,
}

impl<'p, 's> Driver<'p, 's> {
    pub fn new(problem: &'p mut dyn Problem, solver: &'s mut dyn SymmetricSolver) -> Result<Self, SolveError> {
        if problem.dofs().num_free() == 0 {
            return Err(SolveError::NothingFree);
        }
        let n = problem.dofs().num_dofs();
        if problem.rest_positions().len() != n {
            return Err(SolveError::InvalidMatrix {
                reason: format!("{} rest positions for {n} DOFs", problem.rest_positions().len()),
            });
        }
        // A solver that takes non-symmetric matrices gets the problem's exact tangent.
        problem.set_nonsymmetric_tangent(solver.takes_nonsymmetric());
        if solver.uses_near_null_space() {
            solver.set_near_null_space(crate::NearNullSpace::rigid_body(
                problem.rest_positions(),
                problem.dofs().free_dofs(),
            ));
        }
        let k_full = problem.new_tangent();
        Ok(Driver {
            problem,
            solver,
            k_full: Some(k_full),
            keep_full: true,
            k_red: None,
            k_kept: None,
            mean_diag: 0.0,
            analyzed: false,
            timings: Timings::default(),
            linear: LinearSolveStats::default(),
            stopped: None,
            full: vec![0.0; n],
        })
    }

    /// For a solve that assembles and factors once: the full tangent is dropped once
    /// reduced, and the reduced one is given to the solver's
    /// [`factor_owned`](SymmetricSolver::factor_owned). A second [`factor`](Self::factor)
    /// is an error.
    pub fn assemble_once(&mut self) {
        self.keep_full = false;
    }

    /// Free-DOF residual at x and load factor t.
    pub fn residual(&mut self, x: &[f64], t: f64) -> Result<Vec<f64>, AssemblyError> {
        let start = Instant::now();
        self.problem.residual(x, t, &mut self.full)?;
        let r = self.problem.dofs().free_dofs().iter().map(|&d| self.full[d]).collect();
        self.timings.residual += start.elapsed().as_secs_f64();
        Ok(r)
    }

    /// Potential and its roundoff.
    pub fn potential(&mut self, x: &[f64], t: f64) -> (f64, f64) {
        let start = Instant::now();
        let p = self.problem.potential(x, t);
        self.timings.residual += start.elapsed().as_secs_f64();
        p
    }

    /// Assembles the tangent at `x` and load factor `t` and reduces it to the free DOFs.
    fn assemble(&mut self, x: &[f64], t: f64) -> Result<(), SolveError> {
        let start = Instant::now();
        let Some(k_full) = self.k_full.as_mut() else {
            return Err(SolveError::InvalidMatrix {
                reason: "a solve that assembles once was asked to factor a second time".into(),
            });
        };
        self.problem.tangent(x, t, k_full)?;
        match &mut self.k_red {
            Some(k) => k.refill(k_full),
            None if self.keep_full => self.k_red = Some(ReducedMatrix::new(k_full, self.problem.dofs())),
            None => self.k_red = Some(ReducedMatrix::once(k_full, self.problem.dofs())),
        }
        if !self.keep_full {
            self.k_full = None;
        }
        let k = self.k_red.as_ref().expect("assembled above").as_csmat();
        let mut s = [crate::iterative::diagonal(k).iter().map(|v| v.abs()).sum::<f64>()];
        let rows = k.rows() as f64;
        self.problem.sum_across_parts(&mut s);
        self.mean_diag = s[0] / rows;
        self.timings.assembly += start.elapsed().as_secs_f64();
        Ok(())
    }

    /// The solver's symbolic analysis, the first time a tangent is at hand.
    fn analyze(&mut self) -> Result<(), SolveError> {
        if !self.analyzed {
            let k = self.k_red.as_ref().expect("assembled before analysis").as_csmat();
            let start = Instant::now();
            self.solver.analyze(k)?;
            self.analyzed = true;
            self.timings.analysis += start.elapsed().as_secs_f64();
        }
        Ok(())
    }

    /// Assembles (unless only the shift changed) and factors the tangent + shift·I,
    /// analyzing the pattern the first time.
    pub fn factor(&mut self, x: &[f64], t: f64, shift: f64) -> Result<(), SolveError> {
        if shift == 0.0 || self.k_red.is_none() {
            self.assemble(x, t)?;
        }
        self.analyze()?;
        let start = Instant::now();
        let result = if self.keep_full {
            let k = self.k_red.as_ref().expect("assembled above").as_csmat();
            self.solver.factor(k, shift)
        } else {
            let k = self.k_red.take().expect("assembled above").into_csmat();
            self.solver.factor_owned(k, shift).map(|kept| self.k_kept = kept)
        };
        self.timings.factorization += start.elapsed().as_secs_f64();
        result
    }

    /// Assembles the tangent at `x`, `t` and factors it whether or not it is definite
    /// (LDLᵀ), for solves past a limit point; returns its inertia.
    ///
    /// # Errors
    /// [`SolveError::Unsupported`] for a solver without an indefinite factorization,
    /// [`SolveError::SingularPivot`], and assembly errors.
    pub fn factor_indefinite(&mut self, x: &[f64], t: f64) -> Result<Inertia, SolveError> {
        self.assemble(x, t)?;
        self.analyze()?;
        let start = Instant::now();
        let k = self.k_red.as_ref().expect("assembled above").as_csmat();
        let result = self.solver.factor_indefinite(k, 0.0);
        self.timings.factorization += start.elapsed().as_secs_f64();
        result
    }

    /// Newton's forcing term for the next solves ([`SymmetricSolver::set_forcing`]).
    pub fn set_forcing(&mut self, rtol: Option<f64>) {
        self.solver.set_forcing(rtol);
    }

    /// Overwrites `rhs` with the solution for the last factored tangent; records the
    /// solver's report, and a solve that stopped short of its tolerance.
    pub fn solve(&mut self, rhs: &mut [f64]) -> Result<(), SolveError> {
        let start = Instant::now();
        let k = self.k_red.as_ref().map(ReducedMatrix::as_csmat).or(self.k_kept.as_ref());
        let result = match k {
            Some(k) => self.solver.solve(k, rhs),
            None => self.solver.solve_factored(rhs),
        }
        .map(|report| {
            self.linear.add(&report);
            if !report.converged {
                self.stopped = Some(report);
            }
        });
        self.timings.solve += start.elapsed().as_secs_f64();
        result
    }

    /// Mean |K_ii| of the reduced tangent: the scale of diagonal shifts.
    pub fn mean_diagonal(&self) -> f64 {
        self.mean_diag
    }

    /// A force below which a residual is roundoff: ε-level relative to K·L.
    pub fn residual_floor(&self) -> f64 {
        let k = self.mean_diag;
        let x0 = self.problem.rest_positions();
        let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
        for (d, &x) in x0.iter().enumerate() {
            lo[d % 3] = lo[d % 3].min(x);
            hi[d % 3] = hi[d % 3].max(x);
        }
        let diag = (0..3).map(|c| (hi[c] - lo[c]).powi(2)).sum::<f64>().sqrt();
        f64::EPSILON * k * diag * (self.problem.dofs().num_free() as f64).sqrt()
    }

    #[allow(clippy::too_many_arguments)]
    pub fn finish(
        self,
        positions: Vec<f64>,
        status: Status,
        iterations: Vec<IterationLog>,
        residual: f64,
        newton: usize,
        load_factor: f64,
        steps: Vec<StepRecord>,
    ) -> StaticSolution {
        StaticSolution {
            positions,
            status,
            iterations,
            residual,
            timings: self.timings,
            newton_iterations: newton,
            solver: self.solver.info(),
            linear: self.linear,
            load_factor,
            steps,
        }
    }

    /// The free DOFs' linear response to moving the fixed ones by `delta` (full length,
    /// zero on free DOFs), with the tangent last factored: Δu_f = −K_ff⁻¹ K_fp Δu_p.
    pub fn tangent_response(&mut self, delta: &[f64]) -> Result<Vec<f64>, SolveError> {
        let Some(k) = self.k_full.as_ref() else {
            return Err(SolveError::InvalidMatrix { reason: "no tangent kept for a prediction".into() });
        };
        let k = k.as_csmat();
        let dofs = self.problem.dofs();
        let mut rhs: Vec<f64> = dofs
            .free_dofs()
            .iter()
            .map(|&d| {
                let row = k.outer_view(d).expect("row of the full tangent");
                -row.iter().filter(|&(c, _)| dofs.is_fixed(c)).map(|(c, v)| v * delta[c]).sum::<f64>()
            })
            .collect();
        self.problem.sum_across_parts(&mut rhs);
        self.solve(&mut rhs)?;
        Ok(rhs)
    }
}
