//! `[analysis]`: the model, the formulation, load control and the solver of a scene.

use super::{one_choice, Choices, OneOrMany};
use serde::{Deserialize, Serialize};

/// `[analysis]`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AnalysisSpec {
    /// Only `static` for now.
    #[serde(rename = "type", default)]
    pub kind: AnalysisKind,
    /// `linear`, `nonlinear`, or a list of both to run each (results in subdirectories).
    /// Linear analysis of a Neo-Hookean or rubber material uses its linearization at rest.
    #[serde(default = "default_models")]
    pub model: OneOrMany<AnalysisModel>,
    /// Load increments for nonlinear analyses; a step that fails is cut back (halved) and
    /// retried, down to `min_load_increment`.
    #[serde(default = "one_usize")]
    pub load_steps: usize,
    /// The smallest load increment a cutback may reach, as a fraction of the load.
    #[serde(default = "default_min_load_increment")]
    pub min_load_increment: f64,
    /// Where a load step that moves prescribed displacements starts its free DOFs:
    /// `tangent` (the linear response), `extrapolation` (the previous step's increment)
    /// or `none`.
    #[serde(default, deserialize_with = "one_choice")]
    pub predictor: PredictorKind,
    /// How a nonlinear analysis follows the load: `load` (load control: increments of
    /// the load, cut back where they fail) or `arc_length` (arc-length continuation: the
    /// load factor is an unknown, so the path passes limit points, where the load has a
    /// maximum and a structure snaps through).
    #[serde(default, deserialize_with = "one_choice")]
    pub control: ControlKind,
    /// Arc-length continuation: the load factor increment of the first step (its arc
    /// length is the tangent's displacement for that much load); default 1/`load_steps`.
    #[serde(default)]
    pub arc_length_initial_increment: Option<f64>,
    /// Arc-length continuation: converged points allowed before the path is given up.
    #[serde(default = "default_arc_length_max_steps")]
    pub arc_length_max_steps: usize,
    /// Count the tangent's negative eigenvalues at each converged load step (one LDLᵀ
    /// factorization per step, direct solver), so that buckling or a limit point on the
    /// way is reported; arc-length continuation always counts them.
    #[serde(default)]
    pub stability: bool,
    /// Relative residual tolerance of Newton's method.
    #[serde(default = "default_rtol")]
    pub rtol: f64,
    /// Newton iterations allowed per load step.
    #[serde(default = "default_max_iterations")]
    pub max_iterations: usize,
    /// Ordering of the sparse Cholesky: `auto`, `nested_dissection` or `amd`.
    #[serde(default)]
    pub ordering: tetfem_solve::Ordering,
    /// Linear solver: `auto` (direct, or multigrid for large problems), `direct` (sparse
    /// Cholesky), `conjugate_gradient`, `multigrid`, `lu` (sparse LU, for the exact
    /// tangent of follower pressure on an open surface) or `petsc` (PETSc's CG with GAMG
    /// over MPI: `mpirun -n N tetfem run`; a tetfem built with `--features petsc`).
    #[serde(default)]
    pub solver: SolverKind,
    /// Conjugate gradients: relative residual tolerance of each linear solve.
    #[serde(default = "default_cg_rtol")]
    pub cg_rtol: f64,
    /// Conjugate gradients: iterations allowed per linear solve.
    #[serde(default = "default_cg_max_iterations")]
    pub cg_max_iterations: usize,
    /// Conjugate gradients: `incomplete_cholesky` or `jacobi`.
    #[serde(default)]
    pub preconditioner: tetfem_solve::Preconditioner,
    /// How the elements treat volume change: `displacement` or `mixed` (locking-free near
    /// incompressibility).
    #[serde(default, deserialize_with = "one_choice")]
    pub formulation: FormulationKind,
    /// Inexact Newton: iterative solvers stop each Newton system at Eisenstat and Walker's
    /// forcing term (fewer linear iterations, sometimes a Newton iteration more); `false`
    /// solves each to `cg_rtol`, so Newton takes the direct solver's iterations.
    #[serde(default = "default_inexact_newton")]
    pub inexact_newton: bool,
    /// `solver = "petsc"`: PETSc options as on its command line (`-ksp_type gmres
    /// -pc_type hypre -ksp_monitor`), applied after tetfem's defaults (CG, GAMG, `cg_rtol`,
    /// `cg_max_iterations`) and after `PETSC_OPTIONS` from the environment.
    #[serde(default)]
    pub petsc_options: String,
}

fn default_inexact_newton() -> bool {
    true
}

fn default_cg_rtol() -> f64 {
    tetfem_solve::CgOptions::default().rtol
}
fn default_cg_max_iterations() -> usize {
    tetfem_solve::CgOptions::default().max_iterations
}

impl AnalysisSpec {
    /// The solver this table asks for, for a problem of `free_dofs` unknowns: `auto`
    /// resolved.
    pub fn resolved_solver(&self, free_dofs: usize) -> SolverKind {
        match self.solver {
            SolverKind::Auto if self.stability || self.control == ControlKind::ArcLength => SolverKind::Direct,
            SolverKind::Auto if free_dofs >= AUTO_MULTIGRID_MIN_DOFS => SolverKind::Multigrid,
            SolverKind::Auto => SolverKind::Direct,
            other => other,
        }
    }

    /// The solver settings this table asks for, `auto` resolved for `free_dofs` unknowns.
    pub fn static_options_for(&self, free_dofs: usize) -> tetfem_solve::StaticOptions {
        let solver = match self.resolved_solver(free_dofs) {
            // PETSc's solver is built by the distributed run itself (crate::distributed).
            SolverKind::Auto | SolverKind::Direct | SolverKind::Petsc => {
                tetfem_solve::LinearSolver::Direct { ordering: self.ordering }
            }
            SolverKind::Lu => tetfem_solve::LinearSolver::Lu,
            SolverKind::Multigrid => tetfem_solve::LinearSolver::ConjugateGradient(tetfem_solve::CgOptions {
                rtol: self.cg_rtol,
                max_iterations: self.cg_max_iterations,
                preconditioner: tetfem_solve::Preconditioner::Multigrid,
                ..tetfem_solve::CgOptions::default()
            }),
            SolverKind::ConjugateGradient => tetfem_solve::LinearSolver::ConjugateGradient(tetfem_solve::CgOptions {
                rtol: self.cg_rtol,
                max_iterations: self.cg_max_iterations,
                preconditioner: self.preconditioner,
                ..tetfem_solve::CgOptions::default()
            }),
        };
        tetfem_solve::StaticOptions {
            rtol: self.rtol,
            max_iterations: self.max_iterations,
            load_steps: self.load_steps,
            min_load_increment: self.min_load_increment,
            predictor: self.predictor.to_solve(),
            stability: self.stability,
            inexact: self.inexact_newton,
            solver,
            ..tetfem_solve::StaticOptions::default()
        }
    }

    /// The arc-length continuation settings this table asks for.
    pub fn arc_length_options(&self) -> tetfem_solve::ArcLengthOptions {
        tetfem_solve::ArcLengthOptions {
            rtol: self.rtol,
            max_iterations: self.max_iterations,
            initial_increment: self.arc_length_initial_increment.unwrap_or(1.0 / self.load_steps.max(1) as f64),
            max_steps: self.arc_length_max_steps,
            ..tetfem_solve::ArcLengthOptions::default()
        }
    }
}

/// The `control` key of a scene's `[analysis]` table.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ControlKind {
    /// Load control: load increments, cut back where they fail.
    #[default]
    Load,
    /// Arc-length continuation through limit points.
    ArcLength,
}

impl Choices for ControlKind {
    const CHOICES: &'static str = "\"load\" or \"arc_length\"";
}

/// The `solver` key of a scene's `[analysis]` table.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SolverKind {
    /// Direct below [`AUTO_MULTIGRID_MIN_DOFS`] free DOFs (and wherever the analysis
    /// needs a factorization: `stability`, arc-length), multigrid from there.
    #[default]
    Auto,
    /// Sparse Cholesky.
    Direct,
    /// Preconditioned conjugate gradients.
    ConjugateGradient,
    /// Sparse LU: the exact, non-symmetric tangent of a follower pressure on an open
    /// surface.
    Lu,
    /// Conjugate gradients preconditioned by smoothed-aggregation multigrid over the
    /// rigid-body modes (`cg_rtol`, `cg_max_iterations` apply).
    Multigrid,
    /// PETSc over MPI: each process assembles its part of the mesh, KSP (CG with GAMG
    /// and the rigid-body modes by default) solves (`cg_rtol`, `cg_max_iterations` and
    /// `petsc_options` apply).
    Petsc,
}

/// From this many free DOFs, `solver = "auto"` takes multigrid: measured on the course
/// beam (linear, 2 cores), direct is about 1.5 times as fast at 30k DOFs (0.76 s against 1.14 s)
/// and multigrid 1.4 times as fast at 243k (10.7 s against 15.5 s, and 1.45 GB against
/// 1.74 GB), and the factor's memory grows faster than the mesh.
pub const AUTO_MULTIGRID_MIN_DOFS: usize = 150_000;

/// The `predictor` key of a scene's `[analysis]` table.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PredictorKind {
    /// The tangent's linear response to the prescribed motion.
    #[default]
    Tangent,
    /// The previous step's increment, scaled.
    Extrapolation,
    /// Only the prescribed DOFs move.
    None,
}

impl PredictorKind {
    /// The solver's predictor.
    pub fn to_solve(self) -> tetfem_solve::Predictor {
        match self {
            PredictorKind::Tangent => tetfem_solve::Predictor::Tangent,
            PredictorKind::Extrapolation => tetfem_solve::Predictor::Extrapolation,
            PredictorKind::None => tetfem_solve::Predictor::None,
        }
    }
}

/// The `formulation` key of a scene's `[analysis]` table.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FormulationKind {
    /// Displacement only: each element's own volume change (locks as ν → 0.5).
    #[default]
    Displacement,
    /// No volumetric locking: a volume change averaged per vertex (4-node tets) or per
    /// element (10-node tets).
    Mixed,
    /// 10-node tets only: a linear pressure per element with the element's bubble.
    LinearPressure,
    /// 10-node tets only: a continuous linear pressure on the vertices, for one element
    /// through the depth of a bent part.
    ContinuousPressure,
}

impl FormulationKind {
    /// The assembler's formulation.
    pub fn to_assembly(self) -> tetfem_assembly::Formulation {
        match self {
            FormulationKind::Displacement => tetfem_assembly::Formulation::Displacement,
            FormulationKind::Mixed => tetfem_assembly::Formulation::Mixed,
            FormulationKind::LinearPressure => tetfem_assembly::Formulation::LinearPressure,
            FormulationKind::ContinuousPressure => tetfem_assembly::Formulation::ContinuousPressure,
        }
    }
}

impl Default for AnalysisSpec {
    fn default() -> Self {
        AnalysisSpec {
            kind: AnalysisKind::Static,
            model: default_models(),
            load_steps: 1,
            min_load_increment: default_min_load_increment(),
            predictor: PredictorKind::Tangent,
            control: ControlKind::Load,
            arc_length_initial_increment: None,
            arc_length_max_steps: default_arc_length_max_steps(),
            stability: false,
            rtol: default_rtol(),
            max_iterations: default_max_iterations(),
            ordering: tetfem_solve::Ordering::Auto,
            solver: SolverKind::Auto,
            cg_rtol: default_cg_rtol(),
            cg_max_iterations: default_cg_max_iterations(),
            preconditioner: tetfem_solve::Preconditioner::IncompleteCholesky,
            formulation: FormulationKind::Displacement,
            inexact_newton: true,
            petsc_options: String::new(),
        }
    }
}

fn default_models() -> OneOrMany<AnalysisModel> {
    OneOrMany::One(AnalysisModel::Nonlinear)
}
fn one_usize() -> usize {
    1
}
fn default_rtol() -> f64 {
    1e-9
}
fn default_max_iterations() -> usize {
    50
}

fn default_arc_length_max_steps() -> usize {
    tetfem_solve::ArcLengthOptions::default().max_steps
}

fn default_min_load_increment() -> f64 {
    tetfem_solve::NewtonOptions::default().min_load_increment
}

/// Analysis kinds.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AnalysisKind {
    /// Static equilibrium.
    #[default]
    Static,
}

/// Linear (one solve) or nonlinear (Newton) analysis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AnalysisModel {
    /// One sparse solve with the tangent at rest.
    Linear,
    /// Newton's method on the full nonlinear model.
    Nonlinear,
}

impl Choices for AnalysisModel {
    const CHOICES: &'static str = "\"linear\" or \"nonlinear\"";
}

impl Choices for FormulationKind {
    const CHOICES: &'static str = "\"displacement\", \"mixed\", \"linear_pressure\" or \"continuous_pressure\"";
}

impl Choices for PredictorKind {
    const CHOICES: &'static str = "\"tangent\", \"extrapolation\" or \"none\"";
}
