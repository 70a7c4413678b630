//! The part of PETSc's and MPI's C interface tetfem calls, declared by hand for the
//! build `build.rs` checks: PetscInt = int, PetscScalar = double, Open MPI (whose
//! communicators and datatypes are pointers). Constants are the values of PETSc 3.15 to
//! 3.22's enums.
#![allow(non_camel_case_types, non_upper_case_globals, missing_docs, clippy::upper_case_acronyms)]

use std::os::raw::{c_char, c_int, c_void};

pub type PetscErrorCode = c_int;
pub type PetscInt = i32;
pub type PetscScalar = f64;
pub type PetscReal = f64;
pub type PetscBool = c_int;
pub type MPI_Comm = *mut c_void;
pub type MPI_Datatype = *mut c_void;
pub type Mat = *mut c_void;
pub type Vec = *mut c_void;
pub type KSP = *mut c_void;
pub type PC = *mut c_void;
pub type MatNullSpace = *mut c_void;
pub type VecScatter = *mut c_void;

pub const PETSC_TRUE: PetscBool = 1;
pub const PETSC_DEFAULT: PetscInt = -2;
pub const INSERT_VALUES: c_int = 1;
pub const MAT_FINAL_ASSEMBLY: c_int = 0;
pub const SCATTER_FORWARD: c_int = 0;
pub const MAT_SYMMETRIC: c_int = 1;
pub const NORM_2: c_int = 1;
pub const KSP_NORM_UNPRECONDITIONED: c_int = 2;
pub const KSP_DIVERGED_INDEFINITE_PC: c_int = -8;
pub const KSP_DIVERGED_INDEFINITE_MAT: c_int = -10;

extern "C" {
    pub static mut PETSC_COMM_WORLD: MPI_Comm;

    pub fn PetscInitializeNoArguments() -> PetscErrorCode;
    pub fn PetscInitialized(initialized: *mut PetscBool) -> PetscErrorCode;
    pub fn PetscFinalize() -> PetscErrorCode;
    pub fn PetscErrorMessage(code: c_int, text: *mut *const c_char, specific: *mut *mut c_char) -> PetscErrorCode;
    pub fn PetscOptionsInsertString(options: *mut c_void, text: *const c_char) -> PetscErrorCode;
    pub fn PetscOptionsHasName(
        options: *mut c_void,
        prefix: *const c_char,
        name: *const c_char,
        set: *mut PetscBool,
    ) -> PetscErrorCode;

    pub fn MatCreate(comm: MPI_Comm, mat: *mut Mat) -> PetscErrorCode;
    pub fn MatSetSizes(mat: Mat, m: PetscInt, n: PetscInt, big_m: PetscInt, big_n: PetscInt) -> PetscErrorCode;
    pub fn MatSetType(mat: Mat, kind: *const c_char) -> PetscErrorCode;
    pub fn MatSetBlockSize(mat: Mat, bs: PetscInt) -> PetscErrorCode;
    pub fn MatSeqAIJSetPreallocation(mat: Mat, nz: PetscInt, nnz: *const PetscInt) -> PetscErrorCode;
    pub fn MatMPIAIJSetPreallocation(
        mat: Mat,
        d_nz: PetscInt,
        d_nnz: *const PetscInt,
        o_nz: PetscInt,
        o_nnz: *const PetscInt,
    ) -> PetscErrorCode;
    pub fn MatSetValues(
        mat: Mat,
        m: PetscInt,
        rows: *const PetscInt,
        n: PetscInt,
        cols: *const PetscInt,
        values: *const PetscScalar,
        mode: c_int,
    ) -> PetscErrorCode;
    pub fn MatAssemblyBegin(mat: Mat, kind: c_int) -> PetscErrorCode;
    pub fn MatAssemblyEnd(mat: Mat, kind: c_int) -> PetscErrorCode;
    pub fn MatSetOption(mat: Mat, option: c_int, flag: PetscBool) -> PetscErrorCode;
    pub fn MatShift(mat: Mat, shift: PetscScalar) -> PetscErrorCode;
    pub fn MatCreateVecs(mat: Mat, right: *mut Vec, left: *mut Vec) -> PetscErrorCode;
    pub fn MatSetNearNullSpace(mat: Mat, space: MatNullSpace) -> PetscErrorCode;
    pub fn MatNullSpaceCreateRigidBody(coords: Vec, space: *mut MatNullSpace) -> PetscErrorCode;
    pub fn MatNullSpaceDestroy(space: *mut MatNullSpace) -> PetscErrorCode;
    pub fn MatDestroy(mat: *mut Mat) -> PetscErrorCode;

    pub fn VecCreate(comm: MPI_Comm, vec: *mut Vec) -> PetscErrorCode;
    pub fn VecSetSizes(vec: Vec, n: PetscInt, big_n: PetscInt) -> PetscErrorCode;
    pub fn VecSetBlockSize(vec: Vec, bs: PetscInt) -> PetscErrorCode;
    pub fn VecSetType(vec: Vec, kind: *const c_char) -> PetscErrorCode;
    pub fn VecGetArray(vec: Vec, array: *mut *mut PetscScalar) -> PetscErrorCode;
    pub fn VecRestoreArray(vec: Vec, array: *mut *mut PetscScalar) -> PetscErrorCode;
    pub fn VecGetArrayRead(vec: Vec, array: *mut *const PetscScalar) -> PetscErrorCode;
    pub fn VecRestoreArrayRead(vec: Vec, array: *mut *const PetscScalar) -> PetscErrorCode;
    pub fn VecNorm(vec: Vec, kind: c_int, norm: *mut PetscReal) -> PetscErrorCode;
    pub fn VecDestroy(vec: *mut Vec) -> PetscErrorCode;
    pub fn VecScatterCreateToAll(vec: Vec, scatter: *mut VecScatter, all: *mut Vec) -> PetscErrorCode;
    pub fn VecScatterBegin(scatter: VecScatter, x: Vec, y: Vec, mode: c_int, direction: c_int) -> PetscErrorCode;
    pub fn VecScatterEnd(scatter: VecScatter, x: Vec, y: Vec, mode: c_int, direction: c_int) -> PetscErrorCode;
    pub fn VecScatterDestroy(scatter: *mut VecScatter) -> PetscErrorCode;

    pub fn KSPCreate(comm: MPI_Comm, ksp: *mut KSP) -> PetscErrorCode;
    pub fn KSPSetOperators(ksp: KSP, a: Mat, p: Mat) -> PetscErrorCode;
    pub fn KSPSetType(ksp: KSP, kind: *const c_char) -> PetscErrorCode;
    pub fn KSPGetType(ksp: KSP, kind: *mut *const c_char) -> PetscErrorCode;
    pub fn KSPGetPC(ksp: KSP, pc: *mut PC) -> PetscErrorCode;
    pub fn KSPSetNormType(ksp: KSP, kind: c_int) -> PetscErrorCode;
    pub fn KSPSetTolerances(
        ksp: KSP,
        rtol: PetscReal,
        abstol: PetscReal,
        dtol: PetscReal,
        maxits: PetscInt,
    ) -> PetscErrorCode;
    pub fn KSPGetTolerances(
        ksp: KSP,
        rtol: *mut PetscReal,
        abstol: *mut PetscReal,
        dtol: *mut PetscReal,
        maxits: *mut PetscInt,
    ) -> PetscErrorCode;
    pub fn KSPSetFromOptions(ksp: KSP) -> PetscErrorCode;
    pub fn KSPSetUp(ksp: KSP) -> PetscErrorCode;
    pub fn KSPSolve(ksp: KSP, b: Vec, x: Vec) -> PetscErrorCode;
    pub fn KSPGetConvergedReason(ksp: KSP, reason: *mut c_int) -> PetscErrorCode;
    pub fn KSPGetIterationNumber(ksp: KSP, its: *mut PetscInt) -> PetscErrorCode;
    pub fn KSPGetResidualNorm(ksp: KSP, norm: *mut PetscReal) -> PetscErrorCode;
    pub fn KSPDestroy(ksp: *mut KSP) -> PetscErrorCode;
    pub fn PCSetType(pc: PC, kind: *const c_char) -> PetscErrorCode;
    pub fn PCGetType(pc: PC, kind: *mut *const c_char) -> PetscErrorCode;
    pub fn PCGAMGSetReuseInterpolation(pc: PC, flag: PetscBool) -> PetscErrorCode;
}

extern "C" {
    /// Open MPI's predefined MPI_DOUBLE: the address of this object is the datatype.
    pub static ompi_mpi_double: [u8; 0];

    pub fn MPI_Comm_rank(comm: MPI_Comm, rank: *mut c_int) -> c_int;
    pub fn MPI_Comm_size(comm: MPI_Comm, size: *mut c_int) -> c_int;
    pub fn MPI_Allgatherv(
        send: *const c_void,
        send_count: c_int,
        send_type: MPI_Datatype,
        recv: *mut c_void,
        recv_counts: *const c_int,
        displacements: *const c_int,
        recv_type: MPI_Datatype,
        comm: MPI_Comm,
    ) -> c_int;
}
