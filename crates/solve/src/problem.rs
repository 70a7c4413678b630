//! What Newton minimizes: a problem that gives its potential, residual, tangent and the
//! admissibility of a state, at a load factor.

use tetfem_assembly::{Assembler, AssemblyError, DofMap, FollowerPressure, StiffnessMatrix};

/// Relative size of the roundoff in a total energy: below this fraction of |E| + |W|, an
/// energy change is noise, not a decrease or increase.
pub(crate) const ENERGY_ROUNDOFF: f64 = 1e4 * f64::EPSILON;

/// A nonlinear problem over flat positions `x` (`x[3·v + c]`, all DOFs), solved by
/// [`newton`](crate::newton) on the free DOFs of its [`DofMap`] at load factors t in (0, 1].
///
/// The residual is r = −∂Π/∂x plus any non-conservative forces (which have no potential,
/// such as follower pressure); the tangent is −∂r/∂x, symmetrized where the problem
/// cannot give a symmetric one. Newton minimizes Π along its steps and rejects states the
/// problem calls inadmissible (an inverted element).
pub trait Problem {
    /// The fixed and free DOFs, with the prescribed displacements at t = 1.
    fn dofs(&self) -> &DofMap;

    /// The rest positions X (all DOFs): the first iterate, and what prescribed
    /// displacements are measured from.
    fn rest_positions(&self) -> &[f64];

    /// ‖f_ext‖ on the free DOFs at t = 1: the scale the convergence test is relative to.
    fn load_norm(&self) -> f64;

    /// The potential Π(x) at load factor t and the size of its roundoff; +∞ (or NaN) for
    /// an inadmissible state.
    fn potential(&mut self, x: &[f64], t: f64) -> (f64, f64);

    /// Writes the residual r(x) at load factor t, all DOFs, into `out`.
    ///
    /// # Errors
    /// The assembly's error for an inadmissible state.
    fn residual(&mut self, x: &[f64], t: f64, out: &mut [f64]) -> Result<(), AssemblyError>;

    /// Adds the non-conservative part of the residual at `x` to `out` and says whether
    /// there is one. Within a line search Newton freezes it at the current iterate and adds
    /// its work to the potential.
    fn add_nonconservative(&mut self, x: &[f64], t: f64, out: &mut [f64]) -> bool {
        let _ = (x, t, out);
        false
    }

    /// Writes q = ∂r/∂t at `x` (all DOFs) into `out`: the load vector that arc-length
    /// continuation scales. The default differences the residual at t = 1 and t = 0,
    /// exact for a residual affine in t (two residual evaluations); a problem that knows
    /// its load gives it directly.
    ///
    /// # Errors
    /// The assembly's error for an inadmissible state.
    fn load_vector(&mut self, x: &[f64], out: &mut [f64]) -> Result<(), AssemblyError> {
        residual_difference(self, x, out)
    }

    /// A tangent matrix with the problem's fixed sparsity pattern (values unspecified).
    fn new_tangent(&self) -> StiffnessMatrix;

    /// Fills the tangent −∂r/∂x at `x` and load factor t into `k` (made by
    /// [`new_tangent`](Self::new_tangent)).
    ///
    /// # Errors
    /// The assembly's error for an inadmissible state.
    fn tangent(&mut self, x: &[f64], t: f64, k: &mut StiffnessMatrix) -> Result<(), AssemblyError>;

    /// The smallest det F over the elements and its element: a state is admissible when it
    /// is positive.
    fn min_jacobian(&self, x: &[f64]) -> (f64, usize);

    /// Whether the residual is affine in x (linear materials, no follower loads): Newton
    /// then solves each system to the solver's own tolerance, since one exact step is the
    /// solution, instead of stopping early at a forcing term. The default: not linear.
    fn is_linear(&self) -> bool {
        false
    }

    /// Sums `values` over the processes a problem is split across, in place: a problem
    /// whose elements are divided among processes (a distributed solve) gives each process
    /// only its own rows of the tangent, and what Newton reads off the tangent itself (its
    /// mean diagonal, the response to prescribed motion) is each process's partial sum.
    /// The default, one process holding every row, leaves `values` as they are.
    fn sum_across_parts(&self, values: &mut [f64]) {
        let _ = values;
    }

    /// Told by Newton whether its linear solver takes non-symmetric matrices: a problem
    /// whose exact tangent is not symmetric then gives it whole instead of its symmetric
    /// part. The default ignores it (a symmetric tangent either way).
    fn set_nonsymmetric_tangent(&mut self, allowed: bool) {
        let _ = allowed;
    }
}

/// r(x, 1) − r(x, 0) into `out`: the load vector of a residual affine in t
/// ([`Problem::load_vector`]'s default).
///
/// # Errors
/// The assembly's error for an inadmissible state.
pub fn residual_difference<P: Problem + ?Sized>(p: &mut P, x: &[f64], out: &mut [f64]) -> Result<(), AssemblyError> {
    let mut at_zero = vec![0.0; out.len()];
    p.residual(x, 0.0, &mut at_zero)?;
    p.residual(x, 1.0, out)?;
    for (o, z) in out.iter_mut().zip(&at_zero) {
        *o -= z;
    }
    Ok(())
}

/// Positions-dependent loads, such as pressure that follows the deformed surface: a part
/// of a [`StaticProblem`] with no potential.
pub trait FollowerLoad: Sync {
    /// Adds the load at positions `x` (flat, all DOFs), scaled by the load factor `t`, to
    /// `out`.
    fn add_force(&self, x: &[f64], t: f64, out: &mut [f64]);

    /// The load's derivative ∂f/∂x at `x` and load factor `t`, as `(row, col, value)`
    /// triplets summed where they repeat; each pair of DOFs must share an element. The
    /// tangent takes its symmetric part. The default, no triplets, leaves the tangent
    /// elastic (linear convergence).
    fn jacobian(&self, x: &[f64], t: f64) -> Vec<(usize, usize, f64)> {
        let _ = (x, t);
        Vec::new()
    }

    /// Adds the load's part of the tangent, −sym(∂f/∂x), into `k`: only the symmetric part
    /// fits a symmetric solver (for a closed surface, or one with fixed edges, that is all
    /// of it).
    ///
    /// # Errors
    /// [`AssemblyError::OutsidePattern`] for a Jacobian entry outside `k`'s pattern.
    fn add_load_stiffness(&self, x: &[f64], t: f64, k: &mut StiffnessMatrix) -> Result<(), AssemblyError> {
        k.add_triplets(&self.jacobian(x, t), -0.5, true)
    }

    /// Adds the load's whole part of the tangent, −∂f/∂x, into `k`: the exact tangent,
    /// not symmetric where the loaded surface has free edges, for a solver that takes it.
    ///
    /// # Errors
    /// [`AssemblyError::OutsidePattern`] for a Jacobian entry outside `k`'s pattern.
    fn add_exact_load_stiffness(&self, x: &[f64], t: f64, k: &mut StiffnessMatrix) -> Result<(), AssemblyError> {
        k.add_triplets(&self.jacobian(x, t), -1.0, false)
    }
}

/// Pressure that follows the deformed faces, with its exact Jacobian.
impl FollowerLoad for FollowerPressure {
    fn add_force(&self, x: &[f64], t: f64, out: &mut [f64]) {
        FollowerPressure::add_force(self, x, t, out);
    }

    fn jacobian(&self, x: &[f64], t: f64) -> Vec<(usize, usize, f64)> {
        FollowerPressure::jacobian(self, x, t)
    }

    fn add_load_stiffness(&self, x: &[f64], t: f64, k: &mut StiffnessMatrix) -> Result<(), AssemblyError> {
        FollowerPressure::add_load_stiffness(self, x, t, k)
    }
}

/// The loads of a static problem, and what its potential, residual and load vector take
/// from them: dead loads f_ext scaled by the load factor t, and follower loads.
///
/// [`StaticProblem`] holds one; a problem that assembles its elements another way (one
/// process's part of a distributed solve) holds one too and so treats loads the same way.
pub struct StaticLoads<'a> {
    f_ext: &'a [f64],
    followers: Vec<&'a dyn FollowerLoad>,
    scratch: Vec<f64>,
}

impl<'a> StaticLoads<'a> {
    /// Dead loads `f_ext` (all DOFs), no follower loads.
    pub fn new(f_ext: &'a [f64]) -> Self {
        StaticLoads { f_ext, followers: Vec::new(), scratch: Vec::new() }
    }

    /// Adds a follower load (applied with the same load factor as the dead load).
    pub fn with_follower(mut self, load: &'a dyn FollowerLoad) -> Self {
        self.followers.push(load);
        self
    }

    /// The dead loads at t = 1.
    pub fn dead(&self) -> &'a [f64] {
        self.f_ext
    }

    /// The follower loads.
    pub fn followers(&self) -> &[&'a dyn FollowerLoad] {
        &self.followers
    }

    /// ‖f_ext‖ on the free DOFs of `dofs`.
    pub fn norm(&self, dofs: &DofMap) -> f64 {
        dofs.free_dofs().iter().map(|&d| self.f_ext[d] * self.f_ext[d]).sum::<f64>().sqrt()
    }

    /// The potential Π = E − t·f_ext·(x − X) and its roundoff, from the elastic energy
    /// `e` and its roundoff.
    pub fn potential(&self, (e, e_roundoff): (f64, f64), x: &[f64], rest: &[f64], t: f64) -> (f64, f64) {
        // x − X is rounded to ε·|x|, which a small load's work can fall below.
        let (w, w_roundoff) = x
            .iter()
            .zip(rest)
            .zip(self.f_ext)
            .fold((0.0, 0.0), |(w, r), ((x, x0), f)| (w + f * (x - x0), r + (f * x).abs()));
        let (w, w_roundoff) = (t * w, t * f64::EPSILON * w_roundoff);
        (e - w, e_roundoff + w_roundoff + ENERGY_ROUNDOFF * (e.abs() + w.abs()))
    }

    /// Turns the elastic force `force` (all DOFs) into the residual at `x` and load factor
    /// `t`: t·f_ext + force + the follower loads.
    pub fn residual_from(&mut self, x: &[f64], t: f64, force: &mut [f64]) {
        if !self.followers.is_empty() {
            self.scratch.clear();
            self.scratch.resize(x.len(), 0.0);
            for load in &self.followers {
                load.add_force(x, t, &mut self.scratch);
            }
            for (s, f) in force.iter_mut().zip(&self.scratch) {
                *s += f;
            }
        }
        for (s, f) in force.iter_mut().zip(self.f_ext) {
            *s += t * f;
        }
    }

    /// ∂r/∂t at `x` for loads affine in t: f_ext and the follower loads at t = 1.
    pub fn load_vector(&self, x: &[f64], out: &mut [f64]) {
        out.copy_from_slice(self.f_ext);
        for load in &self.followers {
            load.add_force(x, 1.0, out);
        }
    }

    /// Adds the follower loads at `x`, `t` to `out`; whether there are any
    /// ([`Problem::add_nonconservative`]).
    pub fn add_nonconservative(&self, x: &[f64], t: f64, out: &mut [f64]) -> bool {
        for load in &self.followers {
            load.add_force(x, t, out);
        }
        !self.followers.is_empty()
    }
}

/// Static elasticity: elastic energy of the assembler's elements, dead loads f_ext scaled
/// by the load factor, prescribed displacements, and optional follower loads.
///
/// Π(x) = E(x) − t·f_ext·(x − X); r = t·f_ext + f_int(x) + t·f_follower(x); the tangent is
/// the elastic stiffness minus the symmetric part of the follower loads' Jacobian (exact
/// for a closed pressurised surface or one with fixed edges).
pub struct StaticProblem<'a> {
    asm: &'a Assembler,
    dofs: &'a DofMap,
    loads: StaticLoads<'a>,
    scratch: Vec<f64>,
    load_norm: f64,
    /// Whether the tangent takes the follower loads' whole Jacobian (a non-symmetric
    /// solver) or its symmetric part.
    exact_followers: bool,
}

impl std::fmt::Debug for StaticProblem<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("StaticProblem")
            .field("dofs", &self.dofs.num_dofs())
            .field("free", &self.dofs.num_free())
            .field("followers", &self.loads.followers().len())
            .finish()
    }
}

impl<'a> StaticProblem<'a> {
    /// The problem of the assembler's elements with dead load `f_ext` (all DOFs) and the
    /// fixes of `dofs`.
    ///
    /// # Errors
    /// [`SolveError::InvalidMatrix`](crate::SolveError::InvalidMatrix) when the sizes of
    /// mesh, DOF map and load differ; [`SolveError::NothingFree`](crate::SolveError::NothingFree)
    /// when every DOF is fixed.
    pub fn new(asm: &'a Assembler, dofs: &'a DofMap, f_ext: &'a [f64]) -> Result<Self, crate::SolveError> {
        let n = asm.num_dofs();
        if dofs.num_dofs() != n || f_ext.len() != n {
            return Err(crate::SolveError::InvalidMatrix {
                reason: format!(
                    "{} DOFs in the mesh, {} in the DOF map, {} in the load",
                    n,
                    dofs.num_dofs(),
                    f_ext.len()
                ),
            });
        }
        if dofs.num_free() == 0 {
            return Err(crate::SolveError::NothingFree);
        }
        let loads = StaticLoads::new(f_ext);
        let load_norm = loads.norm(dofs);
        Ok(StaticProblem { asm, dofs, loads, scratch: vec![0.0; n], load_norm, exact_followers: false })
    }

    /// Adds a follower load (applied with the same load factor as the dead load).
    pub fn with_follower(mut self, load: &'a dyn FollowerLoad) -> Self {
        self.loads = self.loads.with_follower(load);
        self
    }

    /// The assembler.
    pub fn assembler(&self) -> &Assembler {
        self.asm
    }
}

impl Problem for StaticProblem<'_> {
    fn dofs(&self) -> &DofMap {
        self.dofs
    }

    fn rest_positions(&self) -> &[f64] {
        self.asm.rest_positions()
    }

    fn load_norm(&self) -> f64 {
        self.load_norm
    }

    fn potential(&mut self, x: &[f64], t: f64) -> (f64, f64) {
        let e = self.asm.energy_and_roundoff_at(x, t);
        self.loads.potential(e, x, self.asm.rest_positions(), t)
    }

    fn residual(&mut self, x: &[f64], t: f64, out: &mut [f64]) -> Result<(), AssemblyError> {
        self.asm.force_at(x, t, &mut self.scratch)?;
        self.loads.residual_from(x, t, &mut self.scratch);
        out.copy_from_slice(&self.scratch);
        Ok(())
    }

    fn load_vector(&mut self, x: &[f64], out: &mut [f64]) -> Result<(), AssemblyError> {
        if !self.asm.interior_loads().is_empty() && self.asm.has_interior_dofs() {
            // Interior loads reach the nodes through the condensation, which is nonlinear
            // in t for a nonlinear material: the difference of the residuals at t = 1 and
            // t = 0 (exact for linear elasticity).
            return residual_difference(self, x, out);
        }
        self.loads.load_vector(x, out);
        Ok(())
    }

    fn add_nonconservative(&mut self, x: &[f64], t: f64, out: &mut [f64]) -> bool {
        self.loads.add_nonconservative(x, t, out)
    }

    fn new_tangent(&self) -> StiffnessMatrix {
        self.asm.new_stiffness()
    }

    fn tangent(&mut self, x: &[f64], t: f64, k: &mut StiffnessMatrix) -> Result<(), AssemblyError> {
        self.asm.stiffness_at(x, t, k)?;
        for load in self.loads.followers() {
            if self.exact_followers {
                load.add_exact_load_stiffness(x, t, k)?;
            } else {
                load.add_load_stiffness(x, t, k)?;
            }
        }
        Ok(())
    }

    fn set_nonsymmetric_tangent(&mut self, allowed: bool) {
        self.exact_followers = allowed;
    }

    fn is_linear(&self) -> bool {
        self.loads.followers().is_empty() && self.asm.is_linear()
    }

    fn min_jacobian(&self, x: &[f64]) -> (f64, usize) {
        self.asm.min_jacobian(x)
    }
}
