//! Running TetGen: one call at a time, in a forked child process on Unix.

use crate::bad_surface;
use nalgebra::Vector3;
use std::sync::{Mutex, PoisonError};
use tetfem_mesh::MeshError;

/// TetGen keeps process-wide state for its predicates: one call at a time.
pub(crate) static TETGEN_LOCK: Mutex<()> = Mutex::new(());

/// TetGen's output: points and tets.
pub(crate) type Meshed = (Vec<Vector3<f64>>, Vec<[usize; 4]>);

/// Calls TetGen on a checked surface, one call at a time.
pub(crate) fn run_tetgen(
    points: &[Vector3<f64>],
    triangles: &[[usize; 3]],
    quality: Option<f64>,
    max_volume: Option<f64>,
) -> Result<Meshed, MeshError> {
    // tritet converts counts and indices to i32 with a panicking unwrap.
    if i32::try_from(points.len()).is_err() || i32::try_from(3 * triangles.len()).is_err() {
        return Err(bad_surface(format!(
            "the surface has {} vertices and {} triangles, more than TetGen's 32-bit indices allow",
            points.len(),
            triangles.len()
        )));
    }
    // In process, TetGen's global state allows one call at a time. In a child process it would not need
    // the lock, but one child at a time keeps memory in bounds and keeps each child from inheriting
    // (and holding open) another's result pipe.
    let _guard = TETGEN_LOCK.lock().unwrap_or_else(PoisonError::into_inner);
    #[cfg(unix)]
    return child::run(points, triangles, quality, max_volume);
    #[cfg(not(unix))]
    return tetgen_here(points, triangles, quality, max_volume);
}

/// Runs TetGen in this process (the caller holds [`TETGEN_LOCK`]).
pub(crate) fn tetgen_here(
    points: &[Vector3<f64>],
    triangles: &[[usize; 3]],
    quality: Option<f64>,
    max_volume: Option<f64>,
) -> Result<Meshed, MeshError> {
    let failed = |message: &str| MeshError::TetgenFailed { message: message.to_string() };
    let mut tetgen = tritet::Tetgen::new(points.len(), Some(vec![3; triangles.len()]), None, None).map_err(failed)?;
    for (i, p) in points.iter().enumerate() {
        tetgen.set_point(i, 0, p.x, p.y, p.z).map_err(failed)?;
    }
    for (t, triangle) in triangles.iter().enumerate() {
        for (m, &v) in triangle.iter().enumerate() {
            tetgen.set_facet_point(t, m, v).map_err(failed)?;
        }
    }
    // tritet's `global_min_angle` is, despite its name, TetGen's `-q` radius-edge bound
    // (it formats it as `q%.15f`); `None` gives a bare `q`, TetGen's default bound 2.0.
    tetgen.generate_mesh(false, false, max_volume, quality).map_err(failed)?;
    let (npoint, ncell) = (tetgen.out_npoint(), tetgen.out_ncell());
    if npoint == 0 || ncell == 0 {
        // tritet catches TetGen's exception, prints its code and reports success with nothing in it.
        return Err(bad_surface(
            "TetGen made no tets of it: at its own tolerances it found the surface open, self-intersecting or \
             degenerate"
                .to_string(),
        ));
    }
    if tetgen.out_cell_npoint() != 4 {
        return Err(failed("TetGen returned tets that do not have 4 nodes"));
    }
    let out_points = (0..npoint)
        .map(|i| Vector3::new(tetgen.out_point(i, 0), tetgen.out_point(i, 1), tetgen.out_point(i, 2)))
        .collect();
    let tets = (0..ncell).map(|c| std::array::from_fn(|m| tetgen.out_cell_point(c, m))).collect();
    Ok((out_points, tets))
}

/// TetGen in a forked child process: its aborts, crashes and memory exhaustion end the child only.
///
/// The child shares the parent's memory copy-on-write, runs [`tetgen_here`], writes the result to a
/// pipe and leaves by `_exit`, running no destructors or exit handlers of the parent's. Between
/// `fork` and `_exit` it allocates (glibc's `malloc` stays usable in a child of a threaded
/// process; another allocator must too) and does nothing else that takes locks, apart from
/// TetGen's own `printf`s to standard output (which show only when that is a terminal: the child never
/// flushes its buffers).
#[cfg(unix)]
mod child {
    use super::{tetgen_here, Meshed};
    use nalgebra::Vector3;
    use std::fs::File;
    use std::io::{Read, Write};
    use std::os::fd::FromRawFd;
    use tetfem_mesh::MeshError;

    const OK: u8 = 0;
    const INVALID_SURFACE: u8 = 1;
    const TETGEN_FAILED: u8 = 2;

    fn failed(message: String) -> MeshError {
        MeshError::TetgenFailed { message }
    }

    pub(super) fn run(
        points: &[Vector3<f64>],
        triangles: &[[usize; 3]],
        quality: Option<f64>,
        max_volume: Option<f64>,
    ) -> Result<Meshed, MeshError> {
        let mut fds = [0 as libc::c_int; 2];
        // SAFETY: `fds` has room for the two descriptors pipe writes.
        if unsafe { libc::pipe(fds.as_mut_ptr()) } != 0 {
            return Err(failed(format!("cannot create a pipe for TetGen: {}", std::io::Error::last_os_error())));
        }
        // SAFETY: both descriptors are new and owned here only; the files close them when dropped.
        let (mut reader, writer) = unsafe { (File::from_raw_fd(fds[0]), File::from_raw_fd(fds[1])) };
        for fd in fds {
            // Close-on-exec: programs that other threads start meanwhile must not keep the pipe open.
            // SAFETY: `fd` is open; F_SETFD only sets its flags.
            unsafe { libc::fcntl(fd, libc::F_SETFD, libc::FD_CLOEXEC) };
        }
        #[cfg(target_os = "linux")]
        // SAFETY: getpid has no preconditions.
        let parent = unsafe { libc::getpid() };
        // SAFETY: the child only runs TetGen, writes to the pipe and calls `_exit` (see this module's docs).
        let pid = unsafe { libc::fork() };
        if pid < 0 {
            return Err(failed(format!("cannot start a process for TetGen: {}", std::io::Error::last_os_error())));
        }
        if pid == 0 {
            // A TetGen that runs on must not outlive this process (killed, say, after TetGen hung).
            #[cfg(target_os = "linux")]
            // SAFETY: prctl and getppid have no memory preconditions.
            unsafe {
                if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL) != 0 || libc::getppid() != parent {
                    libc::_exit(1);
                }
            }
            drop(reader);
            let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                let bytes = encode(&tetgen_here(points, triangles, quality, max_volume));
                let mut writer = writer;
                writer.write_all(&bytes).is_ok()
            }));
            // SAFETY: ends the child at once, as a child of fork must.
            unsafe { libc::_exit(if matches!(outcome, Ok(true)) { 0 } else { 1 }) }
        }
        drop(writer);
        let mut bytes = Vec::new();
        let read = reader.read_to_end(&mut bytes);
        let status = wait(pid);
        if let Some(status) = status {
            if libc::WIFSIGNALED(status) {
                let signal = libc::WTERMSIG(status);
                let what = match signal {
                    libc::SIGABRT => "SIGABRT: one of its internal checks failed",
                    libc::SIGSEGV => "SIGSEGV: it accessed memory it does not own",
                    libc::SIGKILL => "SIGKILL: killed from outside, by the kernel when memory ran out or by a user",
                    libc::SIGFPE => "SIGFPE: an arithmetic error",
                    _ => "an unexpected signal",
                };
                return Err(failed(format!("it crashed on this surface (signal {signal}, {what})")));
            }
        }
        if let Err(e) = read {
            return Err(failed(format!("cannot read TetGen's result: {e}")));
        }
        // Without a status (SIGCHLD ignored, say) a complete result still counts.
        decode(&bytes).unwrap_or_else(|| {
            Err(failed(match status {
                Some(s) if libc::WIFEXITED(s) && libc::WEXITSTATUS(s) != 0 => {
                    format!("its process failed (exit status {})", libc::WEXITSTATUS(s))
                }
                _ => "its process ended without a complete result".to_string(),
            }))
        })
    }

    /// Reaps the child; `None` when its status cannot be had.
    fn wait(pid: libc::pid_t) -> Option<libc::c_int> {
        let mut status = 0;
        loop {
            // SAFETY: `status` is a valid place for waitpid to write to.
            let r = unsafe { libc::waitpid(pid, &mut status, 0) };
            if r == pid {
                return Some(status);
            }
            if r == -1 && std::io::Error::last_os_error().kind() == std::io::ErrorKind::Interrupted {
                continue;
            }
            return None;
        }
    }

    fn encode(result: &Result<Meshed, MeshError>) -> Vec<u8> {
        let mut bytes = Vec::new();
        match result {
            Ok((points, tets)) => {
                bytes.push(OK);
                bytes.extend((points.len() as u64).to_le_bytes());
                bytes.extend((tets.len() as u64).to_le_bytes());
                bytes.extend(points.iter().flat_map(|p| p.iter().flat_map(|c| c.to_le_bytes())));
                bytes.extend(tets.iter().flatten().flat_map(|&i| (i as u64).to_le_bytes()));
            }
            Err(MeshError::InvalidSurface { reason }) => {
                bytes.push(INVALID_SURFACE);
                bytes.extend(reason.as_bytes());
            }
            Err(other) => {
                let message = match other {
                    MeshError::TetgenFailed { message } => message.clone(),
                    other => other.to_string(),
                };
                bytes.push(TETGEN_FAILED);
                bytes.extend(message.as_bytes());
            }
        }
        bytes
    }

    fn decode(bytes: &[u8]) -> Option<Result<Meshed, MeshError>> {
        let (&tag, body) = bytes.split_first()?;
        let text = || String::from_utf8_lossy(body).into_owned();
        match tag {
            OK => {
                let word = |i: usize| -> Option<u64> {
                    Some(u64::from_le_bytes(body.get(8 * i..8 * i + 8)?.try_into().ok()?))
                };
                let (np, nt) = (usize::try_from(word(0)?).ok()?, usize::try_from(word(1)?).ok()?);
                let expected = np.checked_mul(24)?.checked_add(nt.checked_mul(32)?)?.checked_add(16)?;
                if body.len() != expected {
                    return None;
                }
                let points = (0..np)
                    .map(|p| Vector3::from_fn(|k, _| f64::from_bits(word(2 + 3 * p + k).unwrap_or(0))))
                    .collect();
                let base = 2 + 3 * np;
                let tets = (0..nt)
                    .map(|t| std::array::from_fn(|k| word(base + 4 * t + k).unwrap_or(u64::MAX) as usize))
                    .collect();
                Some(Ok((points, tets)))
            }
            INVALID_SURFACE => Some(Err(MeshError::InvalidSurface { reason: text() })),
            TETGEN_FAILED => Some(Err(MeshError::TetgenFailed { message: text() })),
            _ => None,
        }
    }
}
