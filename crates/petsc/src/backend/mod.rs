//! PETSc and MPI: the session that initializes and finalizes them, the MPI exchange and
//! the PETSc solver.

mod ffi;
mod solver;

pub use solver::{PetscOptions, PetscSolver};

use crate::exchange::Exchange;
use std::ffi::{CStr, CString};
use std::os::raw::c_int;
use std::sync::Arc;

/// A failure PETSc or MPI reported.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{call} failed: {message} (PETSc error {code})")]
pub struct PetscError {
    /// The call that failed.
    pub call: &'static str,
    /// PETSc's error code.
    pub code: i32,
    /// PETSc's text for the code.
    pub message: String,
}

impl From<PetscError> for tetfem_solve::SolveError {
    fn from(e: PetscError) -> Self {
        tetfem_solve::SolveError::External { library: "PETSc".into(), reason: e.to_string() }
    }
}

/// `Ok` for PETSc's success code, the error with PETSc's text otherwise.
fn check(call: &'static str, code: c_int) -> Result<(), PetscError> {
    if code == 0 {
        return Ok(());
    }
    let mut text: *const std::os::raw::c_char = std::ptr::null();
    // SAFETY: PetscErrorMessage writes a pointer to a static string for the code.
    let message = unsafe {
        if ffi::PetscErrorMessage(code, &mut text, std::ptr::null_mut()) == 0
            && !text.is_null()
            && !CStr::from_ptr(text).to_bytes().is_empty()
        {
            CStr::from_ptr(text).to_string_lossy().into_owned()
        } else {
            "see PETSc's message above".into()
        }
    };
    Err(PetscError { call, code, message })
}

/// The PETSc options tetfem sets unless the user has (in `PETSC_OPTIONS`), with the
/// least number of processes each applies from:
/// - `-pc_gamg_agg_nsmooths 0`: GAMG's plain (unsmoothed) aggregation. With PETSc's
///   default smoothed prolongator, GAMG's first coarse level of tetfem's elasticity
///   matrices has about 500 nonzeros per row (operator complexity 8 on the 40×16×16
///   course beam), and its Galerkin product took 70 s of a 102 s solve at 80×32×32 on
///   one process; unsmoothed, the set-up took 1.9 s and the whole run 13.8 s (115 CG
///   iterations instead of 70).
/// - `-matptap_via allatonce` (3 processes and more): PETSc's default Galerkin product
///   P^T A P adds several processes' contributions to an entry in the order their
///   messages arrive, so that two runs differ in the last bits (seen: three runs of the
///   course beam on 3 processes, three different results); all-at-once gave the same bits
///   every time. On 2 processes an entry has one remote contribution at most and the
///   default product repeats its bits (three runs, the same result), at a quarter of
///   all-at-once's cost.
const DEFAULTS: [(&str, &str, usize); 2] = [("-pc_gamg_agg_nsmooths", "0", 1), ("-matptap_via", "allatonce", 3)];

/// PETSc (and MPI) initialized for the life of this value and of every [`MpiWorld`] (and
/// so every [`PetscSolver`]) taken from it: PETSc is finalized when the last of them is
/// dropped, so no PETSc object outlives PETSc.
///
/// Create one at the start of a distributed run, before any other PETSc object. PETSc
/// reads its options from the `PETSC_OPTIONS` environment variable here; a program
/// started by `mpirun` learns its rank here.
#[derive(Debug)]
pub struct PetscSession {
    world: MpiWorld,
}

impl PetscSession {
    /// Initializes PETSc (which initializes MPI).
    ///
    /// # Errors
    /// PETSc's failure to initialize, or a second session in one process.
    pub fn initialize() -> Result<Self, PetscError> {
        let mut initialized = 0;
        // SAFETY: PetscInitialized only writes the flag.
        check("PetscInitialized", unsafe { ffi::PetscInitialized(&mut initialized) })?;
        if initialized != 0 {
            return Err(PetscError {
                call: "PetscInitialize",
                code: -1,
                message: "PETSc is already initialized".into(),
            });
        }
        // SAFETY: first initialization in this process (checked above).
        check("PetscInitializeNoArguments", unsafe { ffi::PetscInitializeNoArguments() })?;
        let world = MpiWorld::new(Arc::new(Initialized))?;
        let session = PetscSession { world };
        for (name, value, _) in DEFAULTS.iter().filter(|(_, _, from)| session.world.size() >= *from) {
            if !session.has_option(name)? {
                session.insert_options(&format!("{name} {value}"))?;
            }
        }
        Ok(session)
    }

    /// Whether option `name` (`-ksp_type`) is set, by `PETSC_OPTIONS` or an insertion.
    ///
    /// # Errors
    /// PETSc's failure (or a NUL byte in the name).
    pub fn has_option(&self, name: &str) -> Result<bool, PetscError> {
        let text = CString::new(name).map_err(|_| PetscError {
            call: "PetscOptionsHasName",
            code: -1,
            message: "the option name holds a NUL byte".into(),
        })?;
        let mut set = 0;
        // SAFETY: the global options database, no prefix, a NUL-terminated name.
        check("PetscOptionsHasName", unsafe {
            ffi::PetscOptionsHasName(std::ptr::null_mut(), std::ptr::null(), text.as_ptr(), &mut set)
        })?;
        Ok(set != 0)
    }

    /// The processes of this run.
    pub fn world(&self) -> &MpiWorld {
        &self.world
    }

    /// Adds PETSc options as on a command line (`-ksp_type gmres -ksp_monitor`); they
    /// take effect for solvers set up after.
    ///
    /// # Errors
    /// PETSc's refusal of the text (or a NUL byte in it).
    pub fn insert_options(&self, options: &str) -> Result<(), PetscError> {
        let text = CString::new(options).map_err(|_| PetscError {
            call: "PetscOptionsInsertString",
            code: -1,
            message: "the options hold a NUL byte".into(),
        })?;
        // SAFETY: a null options database is PETSc's global one; the text is NUL-terminated.
        check("PetscOptionsInsertString", unsafe { ffi::PetscOptionsInsertString(std::ptr::null_mut(), text.as_ptr()) })
    }
}

/// PETSc's initialization, held by every [`MpiWorld`]: the last one dropped finalizes.
#[derive(Debug)]
struct Initialized;

impl Drop for Initialized {
    fn drop(&mut self) {
        // SAFETY: PETSc was initialized before this value was made, and every PETSc object
        // is owned by a holder of a world, so all were destroyed before the last holder
        // lets go.
        unsafe {
            ffi::PetscFinalize();
        }
    }
}

/// The MPI processes of a run (PETSc's world communicator), as an [`Exchange`]. A clone
/// keeps PETSc initialized while it lives.
#[derive(Debug, Clone)]
pub struct MpiWorld {
    comm: ffi::MPI_Comm,
    rank: usize,
    size: usize,
    _petsc: Arc<Initialized>,
}

// SAFETY: the communicator handle is only used for collectives called by the thread
// that drives the solve; MPI is initialized by PETSc with thread support for that.
unsafe impl Sync for MpiWorld {}
// SAFETY: as above.
unsafe impl Send for MpiWorld {}

impl MpiWorld {
    fn new(petsc: Arc<Initialized>) -> Result<Self, PetscError> {
        // SAFETY: PETSc is initialized, so PETSC_COMM_WORLD holds a valid communicator.
        let comm = unsafe { ffi::PETSC_COMM_WORLD };
        let (mut rank, mut size) = (0, 0);
        // SAFETY: valid communicator; the calls write one int each.
        unsafe {
            mpi_check("MPI_Comm_rank", ffi::MPI_Comm_rank(comm, &mut rank))?;
            mpi_check("MPI_Comm_size", ffi::MPI_Comm_size(comm, &mut size))?;
        }
        Ok(MpiWorld { comm, rank: rank as usize, size: size as usize, _petsc: petsc })
    }

    pub(crate) fn comm(&self) -> ffi::MPI_Comm {
        self.comm
    }
}

fn mpi_check(call: &'static str, code: c_int) -> Result<(), PetscError> {
    if code == 0 {
        Ok(())
    } else {
        Err(PetscError { call, code, message: "MPI error".into() })
    }
}

impl Exchange for MpiWorld {
    fn rank(&self) -> usize {
        self.rank
    }

    fn size(&self) -> usize {
        self.size
    }

    fn all_gather(&self, local: &[f64], counts: &[usize]) -> Vec<f64> {
        assert_eq!(counts.len(), self.size, "one count per process");
        assert_eq!(counts[self.rank], local.len(), "this process's count");
        let counts_c: Vec<c_int> = counts.iter().map(|&c| c_int::try_from(c).expect("count fits an int")).collect();
        let mut displacements = Vec::with_capacity(counts.len());
        let mut total = 0usize;
        for &c in counts {
            displacements.push(c_int::try_from(total).expect("offset fits an int"));
            total += c;
        }
        let mut all = vec![0.0f64; total];
        // SAFETY: `all` has room for every count at its displacement; MPI_DOUBLE matches f64.
        let code = unsafe {
            let double = std::ptr::addr_of!(ffi::ompi_mpi_double) as ffi::MPI_Datatype;
            ffi::MPI_Allgatherv(
                local.as_ptr().cast(),
                counts_c[self.rank],
                double,
                all.as_mut_ptr().cast(),
                counts_c.as_ptr(),
                displacements.as_ptr(),
                double,
                self.comm,
            )
        };
        // A failed collective leaves the processes out of step: nothing sensible follows.
        assert_eq!(code, 0, "MPI_Allgatherv failed with MPI error {code}");
        all
    }
}
