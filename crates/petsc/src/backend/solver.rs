//! PETSc's KSP as a [`SymmetricSolver`]: each process's rows go into one MPIAIJ matrix,
//! and CG with GAMG (the rigid-body modes as near-null space) solves it.

use super::{check, ffi, MpiWorld, PetscError};
use crate::exchange::Exchange;
use crate::partition::Partition;
use sprs::CsMat;
use std::ffi::{CStr, CString};
use std::ptr::null_mut;
use tetfem_assembly::DofMap;
use tetfem_solve::{SolveError, SolveReport, SolverInfo, SymmetricSolver};

/// What the PETSc solver starts from; PETSc options (`PETSC_OPTIONS`, the scene's
/// `petsc_options`) override each.
#[derive(Debug, Clone, PartialEq)]
pub struct PetscOptions {
    /// KSP type (`-ksp_type`): `cg` by default.
    pub ksp_type: String,
    /// PC type (`-pc_type`): `gamg` by default.
    pub pc_type: String,
    /// Relative residual ‖b − Ax‖/‖b‖ to stop at (`-ksp_rtol`), the true residual's, as
    /// tetfem's own iterative solvers measure it.
    pub rtol: f64,
    /// Iteration limit (`-ksp_max_it`).
    pub max_iterations: usize,
}

impl Default for PetscOptions {
    fn default() -> Self {
        PetscOptions { ksp_type: "cg".into(), pc_type: "gamg".into(), rtol: 1e-8, max_iterations: 10_000 }
    }
}

/// The PETSc objects, made at the symbolic analysis.
struct Objects {
    /// KSP's tolerance and iteration limit after the user's options.
    rtol: f64,
    max_iterations: ffi::PetscInt,
    mat: ffi::Mat,
    ksp: ffi::KSP,
    b: ffi::Vec,
    x: ffi::Vec,
    scatter: ffi::VecScatter,
    all: ffi::Vec,
}

impl Drop for Objects {
    fn drop(&mut self) {
        // SAFETY: each handle was created by PETSc and is destroyed once, here.
        unsafe {
            ffi::VecScatterDestroy(&mut self.scatter);
            ffi::VecDestroy(&mut self.all);
            ffi::VecDestroy(&mut self.x);
            ffi::VecDestroy(&mut self.b);
            ffi::KSPDestroy(&mut self.ksp);
            ffi::MatDestroy(&mut self.mat);
        }
    }
}

/// A distributed linear solver over PETSc: a [`SymmetricSolver`] for the tangents of a
/// [`PartProblem`](crate::PartProblem), whose rows each process holds its own of.
///
/// The matrix is PETSc's AIJ (MPIAIJ on several processes) over every DOF in the
/// [`Partition`]'s node order, block size 3, preallocated exactly from the rows' pattern.
/// Each process inserts its own rows whole (`INSERT_VALUES`, no values cross processes in
/// the assembly: the ghosts made them complete). Fixed DOFs keep identity rows scaled to
/// the mean diagonal (their right-hand side and solution are zero), so every node keeps
/// three DOFs and GAMG aggregates whole nodes, with `MatNullSpaceCreateRigidBody` from
/// the rest coordinates as near-null space. The solution is all-gathered to every
/// process (`VecScatterCreateToAll`).
///
/// Indefinite tangents are found while solving (CG's `KSP_DIVERGED_INDEFINITE_MAT` or
/// `_PC`) and reported as [`SolveError::NotPositiveDefinite`], which Newton answers with
/// its shift.
pub struct PetscSolver {
    options: PetscOptions,
    /// PETSc row of each free DOF.
    row_of_free: Vec<ffi::PetscInt>,
    /// Free index of each of this process's rows (`None`: a fixed DOF).
    free_of_row: Vec<Option<usize>>,
    /// This process's first PETSc row.
    first_row: usize,
    /// Rows of the whole matrix: every DOF.
    rows: usize,
    /// Rest coordinates of this process's nodes, PETSc order.
    coordinates: Vec<f64>,
    forcing: Option<f64>,
    objects: Option<Objects>,
    name: String,
    /// Keeps PETSc initialized while the solver's objects live: the last field, so it is
    /// dropped after them (fields drop in declaration order).
    world: MpiWorld,
}

impl std::fmt::Debug for PetscSolver {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PetscSolver").field("rank", &self.world.rank()).field("rows", &self.free_of_row.len()).finish()
    }
}

// SAFETY: the PETSc objects are used only by the thread that owns the solver.
unsafe impl Send for PetscSolver {}

impl PetscSolver {
    /// A solver for the free DOFs of `dofs`, distributed as `partition` (one part per
    /// process of `world`), with the rest positions `rest` (all DOFs) for the rigid-body
    /// modes.
    ///
    /// # Errors
    /// [`SolveError::InvalidMatrix`] for a partition of another size than the world, or a
    /// system too large for PETSc's 32-bit indices.
    pub fn new(
        world: &MpiWorld,
        partition: &Partition,
        dofs: &DofMap,
        rest: &[f64],
        options: PetscOptions,
    ) -> Result<Self, SolveError> {
        if partition.parts() != world.size() || rest.len() != dofs.num_dofs() {
            return Err(SolveError::InvalidMatrix {
                reason: format!(
                    "a partition into {} parts for {} processes, {} rest positions for {} DOFs",
                    partition.parts(),
                    world.size(),
                    rest.len(),
                    dofs.num_dofs()
                ),
            });
        }
        if ffi::PetscInt::try_from(dofs.num_dofs()).is_err() {
            return Err(SolveError::InvalidMatrix {
                reason: format!("{} DOFs exceed PETSc's 32-bit indices", dofs.num_dofs()),
            });
        }
        let row = |dof: usize| 3 * partition.position(dof / 3) + dof % 3;
        let row_of_free = dofs.free_dofs().iter().map(|&d| row(d) as ffi::PetscInt).collect();
        let range = partition.range(world.rank());
        let mut free_of_row = Vec::with_capacity(3 * range.len());
        let mut coordinates = Vec::with_capacity(3 * range.len());
        for position in range.clone() {
            let node = partition.node_at(position);
            for c in 0..3 {
                free_of_row.push(dofs.free_index(3 * node + c));
                coordinates.push(rest[3 * node + c]);
            }
        }
        Ok(PetscSolver {
            world: world.clone(),
            options,
            row_of_free,
            free_of_row,
            first_row: 3 * range.start,
            rows: dofs.num_dofs(),
            coordinates,
            forcing: None,
            objects: None,
            name: "petsc".into(),
        })
    }

    fn create(&self, a: &CsMat<f64>) -> Result<Objects, PetscError> {
        let local = self.free_of_row.len();
        let n_global = self.rows;
        let (lo, hi) = (self.first_row as ffi::PetscInt, (self.first_row + local) as ffi::PetscInt);
        let mut d_nnz = Vec::with_capacity(local);
        let mut o_nnz = Vec::with_capacity(local);
        for free in &self.free_of_row {
            match free {
                Some(i) => {
                    let row = a.outer_view(*i).expect("a row per free DOF");
                    let d = row.indices().iter().filter(|&&j| (lo..hi).contains(&self.row_of_free[j])).count();
                    d_nnz.push(d as ffi::PetscInt);
                    o_nnz.push((row.nnz() - d) as ffi::PetscInt);
                }
                None => {
                    d_nnz.push(1);
                    o_nnz.push(0);
                }
            }
        }
        let (n_local, n_global) = (local as ffi::PetscInt, n_global as ffi::PetscInt);
        let comm = self.world.comm();
        let cstr = |s: &str| CString::new(s).expect("no NUL in a type name");
        let (aij, standard) = (cstr("aij"), cstr("standard"));
        let (ksp_type, pc_type) = (cstr(&self.options.ksp_type), cstr(&self.options.pc_type));
        let mut o = Objects {
            rtol: self.options.rtol,
            max_iterations: self.max_iterations(),
            mat: null_mut(),
            ksp: null_mut(),
            b: null_mut(),
            x: null_mut(),
            scatter: null_mut(),
            all: null_mut(),
        };
        // SAFETY: the calls follow PETSc's documented order (create, size, type,
        // preallocate); the arrays have one entry per local row and outlive the calls.
        unsafe {
            check("MatCreate", ffi::MatCreate(comm, &mut o.mat))?;
            check("MatSetSizes", ffi::MatSetSizes(o.mat, n_local, n_local, n_global, n_global))?;
            check("MatSetType", ffi::MatSetType(o.mat, aij.as_ptr()))?;
            check("MatSetBlockSize", ffi::MatSetBlockSize(o.mat, 3))?;
            check("MatSeqAIJSetPreallocation", ffi::MatSeqAIJSetPreallocation(o.mat, 0, d_nnz.as_ptr()))?;
            check(
                "MatMPIAIJSetPreallocation",
                ffi::MatMPIAIJSetPreallocation(o.mat, 0, d_nnz.as_ptr(), 0, o_nnz.as_ptr()),
            )?;
            check("MatCreateVecs", ffi::MatCreateVecs(o.mat, &mut o.x, &mut o.b))?;
            // The near-null space: rigid-body modes of this process's nodes.
            let mut coords: ffi::Vec = null_mut();
            check("VecCreate", ffi::VecCreate(comm, &mut coords))?;
            check("VecSetBlockSize", ffi::VecSetBlockSize(coords, 3))?;
            check("VecSetSizes", ffi::VecSetSizes(coords, n_local, n_global))?;
            check("VecSetType", ffi::VecSetType(coords, standard.as_ptr()))?;
            let mut array: *mut f64 = null_mut();
            check("VecGetArray", ffi::VecGetArray(coords, &mut array))?;
            std::slice::from_raw_parts_mut(array, local).copy_from_slice(&self.coordinates);
            check("VecRestoreArray", ffi::VecRestoreArray(coords, &mut array))?;
            let mut space: ffi::MatNullSpace = null_mut();
            let made = check("MatNullSpaceCreateRigidBody", ffi::MatNullSpaceCreateRigidBody(coords, &mut space));
            ffi::VecDestroy(&mut coords);
            made?;
            let set = check("MatSetNearNullSpace", ffi::MatSetNearNullSpace(o.mat, space));
            ffi::MatNullSpaceDestroy(&mut space);
            set?;
            check("KSPCreate", ffi::KSPCreate(comm, &mut o.ksp))?;
            check("KSPSetType", ffi::KSPSetType(o.ksp, ksp_type.as_ptr()))?;
            let mut pc: ffi::PC = null_mut();
            check("KSPGetPC", ffi::KSPGetPC(o.ksp, &mut pc))?;
            check("PCSetType", ffi::PCSetType(pc, pc_type.as_ptr()))?;
            // A new tangent of the same mesh keeps GAMG's aggregates and prolongator.
            check("PCGAMGSetReuseInterpolation", ffi::PCGAMGSetReuseInterpolation(pc, ffi::PETSC_TRUE))?;
            check("KSPSetNormType", ffi::KSPSetNormType(o.ksp, ffi::KSP_NORM_UNPRECONDITIONED))?;
            self.tolerances(o.ksp, self.options.rtol, self.max_iterations())?;
            check("KSPSetFromOptions", ffi::KSPSetFromOptions(o.ksp))?;
            // The user's -ksp_rtol and -ksp_max_it win over tetfem's settings: read back
            // what the options made of them, for every later solve.
            let (mut rtol, mut abstol, mut dtol, mut max_it) = (0.0, 0.0, 0.0, 0);
            check("KSPGetTolerances", ffi::KSPGetTolerances(o.ksp, &mut rtol, &mut abstol, &mut dtol, &mut max_it))?;
            o.rtol = rtol;
            o.max_iterations = max_it;
            check("VecScatterCreateToAll", ffi::VecScatterCreateToAll(o.x, &mut o.scatter, &mut o.all))?;
        }
        Ok(o)
    }

    fn max_iterations(&self) -> ffi::PetscInt {
        ffi::PetscInt::try_from(self.options.max_iterations).unwrap_or(ffi::PetscInt::MAX)
    }

    fn tolerances(&self, ksp: ffi::KSP, rtol: f64, max_it: ffi::PetscInt) -> Result<(), PetscError> {
        let default = f64::from(ffi::PETSC_DEFAULT);
        // SAFETY: a valid KSP.
        check("KSPSetTolerances", unsafe { ffi::KSPSetTolerances(ksp, rtol, default, default, max_it) })
    }

    fn fill(&mut self, a: &CsMat<f64>, shift: f64) -> Result<(), PetscError> {
        let o = self.objects.as_ref().expect("created at analysis");
        // Fixed DOFs' identity rows at the scale of the diagonal, so they neither stiffen
        // nor soften the spectrum GAMG smooths.
        let mut diag = [0.0, 0.0];
        for &i in self.free_of_row.iter().flatten() {
            diag[0] += a.get(i, i).map_or(0.0, |v| v.abs());
            diag[1] += 1.0;
        }
        self.world.sum(&mut diag);
        let fixed_diagonal = if diag[1] > 0.0 && diag[0] > 0.0 { diag[0] / diag[1] } else { 1.0 };
        let mut cols: Vec<ffi::PetscInt> = Vec::new();
        for (k, free) in self.free_of_row.iter().enumerate() {
            let row = (self.first_row + k) as ffi::PetscInt;
            // SAFETY: one row with `cols.len()` columns and values each; within the
            // preallocated pattern (the same `a` pattern the preallocation counted).
            unsafe {
                match free {
                    Some(i) => {
                        let r = a.outer_view(*i).expect("a row per free DOF");
                        cols.clear();
                        cols.extend(r.indices().iter().map(|&j| self.row_of_free[j]));
                        check(
                            "MatSetValues",
                            ffi::MatSetValues(
                                o.mat,
                                1,
                                &row,
                                cols.len() as ffi::PetscInt,
                                cols.as_ptr(),
                                r.data().as_ptr(),
                                ffi::INSERT_VALUES,
                            ),
                        )?;
                    }
                    None => check(
                        "MatSetValues",
                        ffi::MatSetValues(o.mat, 1, &row, 1, &row, &fixed_diagonal, ffi::INSERT_VALUES),
                    )?,
                }
            }
        }
        // SAFETY: a valid, preallocated matrix; the KSP's operators are set to it.
        unsafe {
            check("MatAssemblyBegin", ffi::MatAssemblyBegin(o.mat, ffi::MAT_FINAL_ASSEMBLY))?;
            check("MatAssemblyEnd", ffi::MatAssemblyEnd(o.mat, ffi::MAT_FINAL_ASSEMBLY))?;
            check("MatSetOption", ffi::MatSetOption(o.mat, ffi::MAT_SYMMETRIC, ffi::PETSC_TRUE))?;
            if shift != 0.0 {
                check("MatShift", ffi::MatShift(o.mat, shift))?;
            }
            check("KSPSetOperators", ffi::KSPSetOperators(o.ksp, o.mat, o.mat))?;
            check("KSPSetUp", ffi::KSPSetUp(o.ksp))?;
            let (mut ksp_type, mut pc_type) = (std::ptr::null(), std::ptr::null());
            let mut pc: ffi::PC = null_mut();
            check("KSPGetType", ffi::KSPGetType(o.ksp, &mut ksp_type))?;
            check("KSPGetPC", ffi::KSPGetPC(o.ksp, &mut pc))?;
            check("PCGetType", ffi::PCGetType(pc, &mut pc_type))?;
            let name = |p: *const std::os::raw::c_char| {
                if p.is_null() {
                    "?".into()
                } else {
                    CStr::from_ptr(p).to_string_lossy().into_owned()
                }
            };
            self.name = format!("petsc_{}_{}", name(ksp_type), name(pc_type));
        }
        Ok(())
    }

    /// The solve's report and KSP's converged reason.
    fn solve_distributed(&mut self, rhs: &mut [f64]) -> Result<(SolveReport, i32), PetscError> {
        let o = self.objects.as_ref().expect("created at analysis");
        let rtol = self.forcing.map_or(o.rtol, |f| f.max(o.rtol));
        self.tolerances(o.ksp, rtol, o.max_iterations)?;
        let (mut reason, mut iterations, mut residual, mut b_norm) = (0, 0, 0.0, 0.0);
        // SAFETY: the vectors have this process's rows as local size; the arrays are
        // restored before the next PETSc call on the same vector.
        unsafe {
            let mut array: *mut f64 = null_mut();
            check("VecGetArray", ffi::VecGetArray(o.b, &mut array))?;
            let b = std::slice::from_raw_parts_mut(array, self.free_of_row.len());
            for (bk, free) in b.iter_mut().zip(&self.free_of_row) {
                *bk = free.map_or(0.0, |i| rhs[i]);
            }
            check("VecRestoreArray", ffi::VecRestoreArray(o.b, &mut array))?;
            check("VecNorm", ffi::VecNorm(o.b, ffi::NORM_2, &mut b_norm))?;
            if b_norm == 0.0 {
                rhs.iter_mut().for_each(|v| *v = 0.0);
                return Ok((SolveReport { iterations: 0, relative_residual: Some(0.0), converged: true }, 1));
            }
            check("KSPSolve", ffi::KSPSolve(o.ksp, o.b, o.x))?;
            check("KSPGetConvergedReason", ffi::KSPGetConvergedReason(o.ksp, &mut reason))?;
            check("KSPGetIterationNumber", ffi::KSPGetIterationNumber(o.ksp, &mut iterations))?;
            check("KSPGetResidualNorm", ffi::KSPGetResidualNorm(o.ksp, &mut residual))?;
            check(
                "VecScatterBegin",
                ffi::VecScatterBegin(o.scatter, o.x, o.all, ffi::INSERT_VALUES, ffi::SCATTER_FORWARD),
            )?;
            check(
                "VecScatterEnd",
                ffi::VecScatterEnd(o.scatter, o.x, o.all, ffi::INSERT_VALUES, ffi::SCATTER_FORWARD),
            )?;
            let mut all: *const f64 = std::ptr::null();
            check("VecGetArrayRead", ffi::VecGetArrayRead(o.all, &mut all))?;
            let x = std::slice::from_raw_parts(all, self.rows);
            for (v, &row) in rhs.iter_mut().zip(&self.row_of_free) {
                *v = x[row as usize];
            }
            check("VecRestoreArrayRead", ffi::VecRestoreArrayRead(o.all, &mut all))?;
        }
        let report = SolveReport {
            iterations: iterations as usize,
            relative_residual: Some(residual / b_norm),
            converged: reason > 0,
        };
        Ok((report, reason))
    }
}

impl SymmetricSolver for PetscSolver {
    fn analyze(&mut self, a: &CsMat<f64>) -> Result<(), SolveError> {
        if a.rows() != self.row_of_free.len() {
            return Err(SolveError::InvalidMatrix {
                reason: format!("{} rows for {} free DOFs", a.rows(), self.row_of_free.len()),
            });
        }
        self.objects = Some(self.create(a)?);
        Ok(())
    }

    fn factor(&mut self, a: &CsMat<f64>, shift: f64) -> Result<(), SolveError> {
        if self.objects.is_none() {
            return Err(SolveError::InvalidMatrix { reason: "factor before analyze".into() });
        }
        Ok(self.fill(a, shift)?)
    }

    fn solve(&mut self, _a: &CsMat<f64>, rhs: &mut [f64]) -> Result<SolveReport, SolveError> {
        if self.objects.is_none() {
            return Err(SolveError::InvalidMatrix { reason: "solve before analyze".into() });
        }
        let (report, reason) = self.solve_distributed(rhs)?;
        if reason == ffi::KSP_DIVERGED_INDEFINITE_MAT || reason == ffi::KSP_DIVERGED_INDEFINITE_PC {
            return Err(SolveError::NotPositiveDefinite { unknown: 0 });
        }
        Ok(report)
    }

    fn set_forcing(&mut self, rtol: Option<f64>) {
        self.forcing = rtol;
    }

    fn info(&self) -> SolverInfo {
        SolverInfo { name: self.name.clone(), ordering: None, stored_values: 0 }
    }
}
