//! Tet meshes of closed triangle surfaces by TetGen, through the tritet crate (cargo feature `tetgen`).
//!
//! [`tetrahedralize`] checks a surface given as vertices and triangles and hands it to TetGen as a
//! piecewise linear complex (TetGen's `-p`), refined to the radius-edge bound (`-q`) and maximum tet
//! volume (`-a`) of [`TetgenOptions`]; [`TetgenOptions::parse_switches`] reads those from TetGen's own
//! switch syntax (`pq1.414a0.1`).
//!
//! # Licence
//! TetGen is licensed under the AGPL-3.0 only (tritet is "MIT OR AGPL-3.0": MIT without TetGen, AGPL
//! with it). Every binary built with the `tetgen` feature links TetGen's code and is therefore covered
//! by the AGPL-3.0 as a whole: whoever distributes it, or lets users interact with it over a network,
//! must offer them its complete corresponding source under the AGPL-3.0. Builds without the feature
//! contain no TetGen code and keep this crate's MIT OR Apache-2.0 licence.
//!
//! # Bad input
//! TetGen's C++ gives up on some surfaces, crashes on others and never ends on a few; [`tetrahedralize`]
//! documents which, checks the surface in Rust first and, on Unix, runs TetGen in a child process so that
//! its crashes become errors. TetGen is not thread-safe: calls are serialized by a process-wide lock.

use crate::{MeshError, TetMesh};
use nalgebra::Vector3;
use robust::{Coord, Coord3D};
use std::collections::HashMap;
use std::sync::{Mutex, PoisonError};

/// The smallest radius-edge bound accepted. TetGen's refinement is only guaranteed to stop for
/// bounds of 2 and more; in practice it stops down to about 1.1, while 1.05 on `spot.stl` ran past a
/// minute without an end in sight (1.1 takes 5 s).
const MIN_QUALITY: f64 = 1.1;

/// The largest radius-edge bound accepted: tritet prints the bound with 15 decimals into a 32-byte
/// buffer and fails on longer numbers.
const MAX_QUALITY: f64 = 1e12;

/// The largest ratio of enclosed volume to maximum tet volume accepted. TetGen makes roughly two tets
/// per maximum volume, so this allows some 2·10⁸ tets: within TetGen's 32-bit indices, and already more
/// memory than most machines have.
const MAX_VOLUME_RATIO: f64 = 1e8;

/// TetGen's switches that [`TetgenOptions::parse_switches`] understands, for its error messages.
const SUPPORTED: &str = "p (a surface to mesh; always implied), q[ratio] (radius-edge bound, 2.0 when no number \
     follows), a<volume> (maximum tet volume) and Q (quiet; always)";

/// TetGen keeps process-wide state for its predicates: one call at a time.
static TETGEN_LOCK: Mutex<()> = Mutex::new(());

/// How [`tetrahedralize`] asks TetGen to refine the mesh.
///
/// tritet always runs TetGen's quality refinement (`-q`): with `quality: None` it uses TetGen's
/// default bound 2.0, so there is no unrefined mesh of the input vertices alone (plain `tetgen -p`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TetgenOptions {
    /// Bound on every tet's radius-edge ratio (circumradius over shortest edge), TetGen's `-q`, e.g.
    /// 1.414; `None` for TetGen's default 2.0. Accepted from 1.1 (below it TetGen may never stop) to
    /// 10¹². A regular tet has 0.61; the bound does not rule out slivers, which TetGen removes
    /// separately.
    pub quality: Option<f64>,
    /// Bound on every tet's volume, TetGen's `-a`, in the units of the surface's coordinates cubed;
    /// `None` for no bound. Must be positive, and the volume the surface encloses at most 10⁸ times
    /// this bound. TetGen's final mesh improvement may leave a few tets some percent above it.
    pub max_volume: Option<f64>,
}

impl TetgenOptions {
    /// Reads TetGen's switch syntax: `pq1.414a0.1`, `pq1.2`, `pa0.5`, `p`, with an optional leading
    /// `-` and surrounding whitespace.
    ///
    /// - `p` (the input is a surface) is always implied and may be left out;
    /// - `q` sets [`quality`](Self::quality), 2.0 (TetGen's default) when no number follows;
    /// - `a` sets [`max_volume`](Self::max_volume) and needs a number (`a0.5`, `a1e-3`);
    /// - `Q` (quiet) is accepted and changes nothing: TetGen always runs quietly here.
    ///
    /// # Errors
    /// [`MeshError::InvalidTetgenOptions`] for any other letter (the message lists the supported
    /// ones), a malformed or out-of-range number, `a` without a number, a switch given twice, or
    /// `q`'s dihedral-angle bound (`q1.4/10`), which tritet cannot pass on.
    pub fn parse_switches(switches: &str) -> Result<Self, MeshError> {
        let trimmed = switches.trim();
        let body = trimmed.strip_prefix('-').unwrap_or(trimmed);
        let mut options = TetgenOptions::default();
        let (mut seen_q, mut seen_a) = (false, false);
        let mut rest = body;
        while let Some(letter) = rest.chars().next() {
            rest = &rest[letter.len_utf8()..];
            match letter {
                'p' | 'Q' => {}
                'q' | 'a' => {
                    let seen = if letter == 'q' { &mut seen_q } else { &mut seen_a };
                    if std::mem::replace(seen, true) {
                        return Err(bad_options(format!("`{letter}` is given twice in `{switches}`")));
                    }
                    let (number, after) = split_number(rest);
                    rest = after;
                    let value = if number.is_empty() {
                        None
                    } else {
                        Some(number.parse::<f64>().map_err(|_| {
                            bad_options(format!("`{letter}{number}` in `{switches}`: `{number}` is not a number"))
                        })?)
                    };
                    if letter == 'q' {
                        if rest.starts_with(['/', ',']) {
                            return Err(bad_options(format!(
                                "`{switches}`: q's second number (a minimum dihedral angle) is not supported; \
                                 tritet passes TetGen only the radius-edge bound, as in `q1.414`"
                            )));
                        }
                        options.quality = Some(value.unwrap_or(2.0));
                    } else {
                        let value = value.ok_or_else(|| {
                            bad_options(format!("`a` in `{switches}` needs a maximum tet volume, as in `a0.1`"))
                        })?;
                        options.max_volume = Some(value);
                    }
                }
                other => {
                    return Err(bad_options(format!(
                        "unknown switch `{other}` in `{switches}`; supported are {SUPPORTED}"
                    )))
                }
            }
        }
        options.check()?;
        Ok(options)
    }

    /// Checks the fields' ranges, which the public fields let callers set to anything.
    fn check(&self) -> Result<(), MeshError> {
        if let Some(q) = self.quality {
            if !(MIN_QUALITY..=MAX_QUALITY).contains(&q) {
                return Err(bad_options(format!(
                    "the radius-edge bound q must be between {MIN_QUALITY} and {MAX_QUALITY:e}, got {q} \
                     (below {MIN_QUALITY} TetGen's refinement may never stop)"
                )));
            }
        }
        if let Some(a) = self.max_volume {
            if !(a.is_finite() && a > 0.0) {
                return Err(bad_options(format!("the maximum tet volume a must be positive and finite, got {a}")));
            }
        }
        Ok(())
    }
}

fn bad_options(reason: String) -> MeshError {
    MeshError::InvalidTetgenOptions { reason }
}

/// "1 edge", "3 edges".
fn edges_count(n: usize) -> String {
    format!("{n} edge{}", if n == 1 { "" } else { "s" })
}

fn bad_surface(reason: String) -> MeshError {
    MeshError::InvalidSurface { reason }
}

/// Splits a leading number (digits and `.`, then an exponent such as `e-3` if digits follow it) off `s`.
fn split_number(s: &str) -> (&str, &str) {
    let bytes = s.as_bytes();
    let mut end = bytes.iter().take_while(|b| b.is_ascii_digit() || **b == b'.').count();
    if end > 0 && matches!(bytes.get(end), Some(b'e' | b'E')) {
        let sign = usize::from(matches!(bytes.get(end + 1), Some(b'+' | b'-')));
        let digits = bytes[(end + 1 + sign).min(bytes.len())..].iter().take_while(|b| b.is_ascii_digit()).count();
        if digits > 0 {
            end += 1 + sign + digits;
        }
    }
    s.split_at(end)
}

/// Meshes the volume enclosed by a closed triangle surface into tets with TetGen.
///
/// `triangles` index `vertices`; vertices at exactly the same position are merged first (as in an
/// STL file's facets), and vertices that no triangle uses are ignored. The triangles may face all
/// outward or all inward. The mesh has the surface's vertices (plus TetGen's Steiner points, on the
/// surface and inside), and its boundary is the surface, refined. A surface made of nested shells is
/// meshed solid, cavities included.
///
/// TetGen is AGPL-3.0: a binary built with the `tetgen` feature is covered by the AGPL-3.0 as a whole
/// (see the feature's note in this crate's `Cargo.toml`).
///
/// # Bad input: what TetGen does
/// tritet runs TetGen's C++ in the calling process, and TetGen reacts to bad input in three ways:
/// - It gives up, on open surfaces, self-intersecting ones and duplicate facets: it throws, tritet
///   catches that, prints `status = N` on standard output and reports success with an empty mesh.
/// - It crashes the process: an infinite coordinate fails one of its `assert`s (SIGABRT), and so can a
///   perfectly valid surface with a feature near TetGen's relative tolerance of 1e-8 (a disk 7e-9 as
///   thick as it is wide fails an `assert` or segfaults, depending on the options).
/// - It never ends: on a NaN coordinate, a radius-edge bound of 1.05 or less, or a maximum volume that
///   tritet rounds to zero (it prints it with 15 decimals); and refining thin features takes so long and
///   makes so many tets that it might as well not end (a disk 10⁻⁶ as thick as wide ran past 30 s).
///
/// # What this function does about it
/// Before calling TetGen, it checks in Rust that
/// - every coordinate is finite, every index in range, no triangle degenerate (collinear corners);
/// - the surface is closed and manifold: every edge is shared by exactly two triangles, which run
///   along it in opposite directions (a consistent orientation, inward or outward);
/// - no two triangles intersect or touch except along their shared edge or at their shared vertex,
///   decided exactly with robust orientation predicates (a uniform grid of the triangles' bounding boxes
///   keeps this near linear in the number of triangles);
/// - the options are in range ([`TetgenOptions`]) and the maximum volume asks for at most about
///   10⁸ tets,
///
/// and returns [`MeshError::InvalidSurface`] or [`MeshError::InvalidTetgenOptions`] otherwise; an
/// empty mesh from TetGen also becomes [`MeshError::InvalidSurface`]. The checks are stricter than
/// TetGen, which also meshes some non-manifold or inconsistently oriented surfaces. Every error
/// message about the surface suggests meshing it by voxels instead.
///
/// The checks cannot foresee TetGen's crashes on valid surfaces, so on Unix TetGen runs in a forked
/// child process that sends its mesh back through a pipe: when it crashes, this function returns
/// [`MeshError::TetgenFailed`] naming the signal and the caller carries on (memory exhaustion too
/// normally ends the child, the largest process). On other systems TetGen runs in process and a crash
/// takes the process along. What no check or child prevents is a TetGen that runs without end: the
/// call then never returns (there is no time limit), though on Linux the child dies with the
/// calling process, so interrupting the program stops it. The child allocates between `fork` and its
/// `_exit`, which glibc's `malloc` allows in a child of a threaded process; on another C library, or
/// with another global allocator, that allocator must allow it too.
///
/// Calls are serialized by a process-wide lock, so concurrent calls wait for each other: TetGen keeps
/// global state for its geometric predicates and is not thread-safe in process, and one child at a time
/// keeps memory use in bounds. TetGen may print diagnostics on standard output.
///
/// # Errors
/// - [`MeshError::EmptySurface`] without triangles, [`MeshError::TriangleIndexOutOfRange`] for an
///   index past the vertices;
/// - [`MeshError::InvalidSurface`] for fewer than 4 triangles, a non-finite coordinate, a degenerate
///   triangle, an open, non-manifold, inconsistently oriented or self-intersecting surface, or one
///   that TetGen meshes into nothing; its message suggests meshing by voxels instead;
/// - [`MeshError::InvalidTetgenOptions`] for options out of range (see [`TetgenOptions`]);
/// - [`MeshError::TetgenFailed`] for an error tritet reports, or a TetGen crash (on Unix);
///   also when TetGen's mesh fails [`TetMesh::new`]'s checks (degenerate tets on surfaces with features
///   near TetGen's tolerance).
///
/// # Example
/// ```
/// use tetfem_mesh::{tetrahedralize, TetgenOptions, Vector3};
/// // A regular tetrahedron's surface, faces outward.
/// let v = [[1.0, 1.0, 1.0], [1.0, -1.0, -1.0], [-1.0, 1.0, -1.0], [-1.0, -1.0, 1.0]].map(Vector3::from);
/// let faces = [[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]];
/// let options = TetgenOptions::parse_switches("pq1.414a0.05").unwrap();
/// let mesh = tetrahedralize(&v, &faces, &options).unwrap();
/// assert!((mesh.total_volume() - 8.0 / 3.0).abs() < 1e-12);
/// assert!(mesh.num_tets() as f64 > 8.0 / 3.0 / 0.05);
/// ```
pub fn tetrahedralize(
    vertices: &[Vector3<f64>],
    triangles: &[[usize; 3]],
    options: &TetgenOptions,
) -> Result<TetMesh, MeshError> {
    options.check()?;
    let surface = Surface::weld(vertices, triangles)?;
    surface.check_closed_manifold()?;
    let (lo, hi) = surface.bounding_box();
    let longest = (hi - lo).amax();
    // Scaling by a power of two is exact both ways, and TetGen's tolerances are relative to the
    // bounding box, so it meshes the same at any such scale; a scale near 1 keeps TetGen's products
    // from under- or overflowing (a unit cube at 1e-200 is "a trivial point set" to TetGen itself).
    let size_exponent = if longest.is_finite() && longest > 0.0 { exponent_of(longest) } else { i32::MAX };
    if !(-1000..=1000).contains(&size_exponent) {
        return Err(bad_surface(format!("the surface's size {longest:e} is too small or too large to mesh")));
    }
    let centre = (lo + hi) / 2.0;
    let unit = pow2(-size_exponent);
    let volume_normalized = surface.enclosed_volume(&centre, unit).abs();
    // The maximum volume in the same units; a bound of the whole volume or more cannot split any tet.
    let max_volume_normalized = options.max_volume.map(|a| a * unit * unit * unit).filter(|&a| a < volume_normalized);
    let mut exponent = -size_exponent;
    if let Some(a) = max_volume_normalized {
        let ratio = volume_normalized / a;
        if ratio.is_nan() || ratio > MAX_VOLUME_RATIO {
            return Err(bad_options(format!(
                "the maximum tet volume {} would split the {:e} the surface encloses into more than \
                 {MAX_VOLUME_RATIO:e} tets, beyond TetGen's 32-bit indices and the memory of most machines",
                options.max_volume.unwrap_or(f64::NAN),
                volume_normalized / (unit * unit * unit),
            )));
        }
        // tritet prints the bound with 15 decimals: scaled into [1, 8) it keeps all its digits.
        exponent -= (exponent_of(a) as f64 / 3.0).floor() as i32;
    }
    let scale = pow2(exponent);
    let points: Vec<Vector3<f64>> = surface.points.iter().map(|p| p * scale).collect();
    if points.iter().any(|p| !p.iter().all(|c| c.is_finite())) {
        return Err(bad_surface("the surface is too small for its distance from the origin".to_string()));
    }
    let axes = surface.check_triangles(&points)?;
    surface.check_intersections(&points, &axes)?;
    let max_volume = options.max_volume.filter(|_| max_volume_normalized.is_some()).map(|a| a * scale * scale * scale);
    let (mut out_points, tets) = run_tetgen(&points, &surface.triangles, options.quality, max_volume)?;
    let inverse = pow2(-exponent);
    for p in &mut out_points {
        *p *= inverse;
    }
    // TetMesh::new's own errors would puzzle whoever gave a surface: say that TetGen's mesh is at fault.
    TetMesh::new(out_points, tets)
        .map(|(mesh, _)| mesh)
        .map_err(|e| MeshError::TetgenFailed { message: format!("its mesh is unusable ({e})") })
}

/// `k` such that `x = m·2^k` with `m` in [1, 2), for positive finite `x`.
fn exponent_of(x: f64) -> i32 {
    x.log2().floor() as i32
}

/// `2^k` for `k` in [-1022, 1023], exactly.
fn pow2(k: i32) -> f64 {
    2f64.powi(k)
}

/// TetGen's output: points and tets.
type Meshed = (Vec<Vector3<f64>>, Vec<[usize; 4]>);

/// Calls TetGen on a checked surface, one call at a time.
fn run_tetgen(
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
fn tetgen_here(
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
    use crate::MeshError;
    use nalgebra::Vector3;
    use std::fs::File;
    use std::io::{Read, Write};
    use std::os::fd::FromRawFd;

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

/// A surface with vertices at equal positions merged and unused vertices left out.
struct Surface {
    /// Distinct positions of the vertices that triangles use.
    points: Vec<Vector3<f64>>,
    /// For each point, the caller's (first) vertex index there, for messages.
    original: Vec<usize>,
    /// The caller's triangles in the caller's order, indexing `points`.
    triangles: Vec<[usize; 3]>,
}

impl Surface {
    /// Checks indices and coordinates and merges vertices at exactly equal positions.
    fn weld(vertices: &[Vector3<f64>], triangles: &[[usize; 3]]) -> Result<Self, MeshError> {
        if triangles.is_empty() {
            return Err(MeshError::EmptySurface { vertices: vertices.len(), triangles: 0 });
        }
        if triangles.len() < 4 {
            return Err(bad_surface(format!(
                "the surface has only {} triangles; a closed surface has at least 4",
                triangles.len()
            )));
        }
        let n = vertices.len();
        for (t, triangle) in triangles.iter().enumerate() {
            if let Some(&index) = triangle.iter().find(|&&v| v >= n) {
                return Err(MeshError::TriangleIndexOutOfRange { triangle: t, index, num_vertices: n });
            }
        }
        // Checked for all vertices, not only used ones: a NaN anywhere says the data is broken.
        if let Some((v, p)) = vertices.iter().enumerate().find(|(_, p)| !p.iter().all(|c| c.is_finite())) {
            return Err(bad_surface(format!("vertex {v} has a non-finite coordinate ({}, {}, {})", p.x, p.y, p.z)));
        }
        let mut index_of: HashMap<[u64; 3], usize> = HashMap::new();
        let mut welded = vec![usize::MAX; n];
        let (mut points, mut original) = (Vec::new(), Vec::new());
        let mut welded_triangles = Vec::with_capacity(triangles.len());
        for (t, triangle) in triangles.iter().enumerate() {
            let mut corners = [0; 3];
            for (corner, &v) in corners.iter_mut().zip(triangle) {
                if welded[v] == usize::MAX {
                    // Adding 0.0 turns -0.0 into +0.0, so the two zeros weld.
                    let key = vertices[v].map(|c| (c + 0.0).to_bits()).into();
                    welded[v] = *index_of.entry(key).or_insert_with(|| {
                        points.push(vertices[v]);
                        original.push(v);
                        points.len() - 1
                    });
                }
                *corner = welded[v];
            }
            for (a, b) in [(0, 1), (1, 2), (0, 2)] {
                if corners[a] == corners[b] {
                    let (va, vb) = (triangle[a], triangle[b]);
                    return Err(bad_surface(if va == vb {
                        format!("triangle {t} uses vertex {va} twice")
                    } else {
                        format!("triangle {t} has two corners at the same position (vertices {va} and {vb})")
                    }));
                }
            }
            welded_triangles.push(corners);
        }
        Ok(Surface { points, original, triangles: welded_triangles })
    }

    /// Checks that every edge is shared by exactly two triangles running along it in opposite directions.
    fn check_closed_manifold(&self) -> Result<(), MeshError> {
        // (low vertex, high vertex, whether the triangle runs low → high, triangle), sorted to group edges.
        let mut edges: Vec<(usize, usize, bool, usize)> = Vec::with_capacity(3 * self.triangles.len());
        for (t, &[a, b, c]) in self.triangles.iter().enumerate() {
            for (u, w) in [(a, b), (b, c), (c, a)] {
                edges.push((u.min(w), u.max(w), u < w, t));
            }
        }
        edges.sort_unstable();
        let (mut open, mut nonmanifold, mut flipped) = (Vec::new(), Vec::new(), Vec::new());
        for group in edges.chunk_by(|x, y| (x.0, x.1) == (y.0, y.1)) {
            match group {
                [_] => open.push(group),
                [x, y] if x.2 == y.2 => flipped.push(group),
                [_, _] => {}
                _ => nonmanifold.push(group),
            }
        }
        let edge =
            |g: &[(usize, usize, bool, usize)]| format!("({}, {})", self.original[g[0].0], self.original[g[0].1]);
        let list = |g: &[(usize, usize, bool, usize)]| g.iter().map(|e| e.3.to_string()).collect::<Vec<_>>().join(", ");
        if let Some(g) = open.first() {
            return Err(bad_surface(format!(
                "the surface is open: {} belong to one triangle only, e.g. edge {} of triangle {}",
                edges_count(open.len()),
                edge(g),
                g[0].3
            )));
        }
        if let Some(g) = nonmanifold.first() {
            return Err(bad_surface(format!(
                "the surface is not manifold: {} shared by more than two triangles, e.g. edge {} by triangles {}",
                edges_count(nonmanifold.len()),
                edge(g),
                list(g)
            )));
        }
        if let Some(g) = flipped.first() {
            return Err(bad_surface(format!(
                "the surface is inconsistently oriented: along {} both triangles run the same way, e.g. \
                 triangles {} along edge {} (a flipped facet, or a self-overlapping surface)",
                edges_count(flipped.len()),
                list(g),
                edge(g)
            )));
        }
        Ok(())
    }

    fn bounding_box(&self) -> (Vector3<f64>, Vector3<f64>) {
        let mut lo = self.points[0];
        let mut hi = lo;
        for p in &self.points {
            lo = lo.inf(p);
            hi = hi.sup(p);
        }
        (lo, hi)
    }

    /// Signed enclosed volume of the surface with points mapped to `(p − centre)·unit`.
    fn enclosed_volume(&self, centre: &Vector3<f64>, unit: f64) -> f64 {
        let sum: f64 = self
            .triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| (self.points[i] - centre) * unit);
                a.dot(&b.cross(&c))
            })
            .sum();
        sum / 6.0
    }

    /// Rejects triangles with collinear corners; returns, for each triangle, the coordinate axis whose
    /// dropping leaves its projection non-degenerate (for the coplanar intersection tests).
    fn check_triangles(&self, points: &[Vector3<f64>]) -> Result<Vec<usize>, MeshError> {
        self.triangles
            .iter()
            .enumerate()
            .map(|(t, tri)| {
                let [a, b, c] = tri.map(|i| points[i]);
                let areas =
                    [0, 1, 2].map(|axis| orient2(project(&a, axis), project(&b, axis), project(&c, axis)).abs());
                let axis = (0..3).max_by(|&i, &j| areas[i].total_cmp(&areas[j])).unwrap_or(0);
                if areas[axis] == 0.0 {
                    let [u, v, w] = tri.map(|i| self.original[i]);
                    return Err(bad_surface(format!(
                        "triangle {t} is degenerate: its corners (vertices {u}, {v}, {w}) are collinear"
                    )));
                }
                Ok(axis)
            })
            .collect()
    }

    /// Rejects pairs of triangles that meet anywhere but along their shared edge or at their shared vertex.
    fn check_intersections(&self, points: &[Vector3<f64>], axes: &[usize]) -> Result<(), MeshError> {
        let boxes: Vec<(Vector3<f64>, Vector3<f64>)> = self
            .triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| points[i]);
                (a.inf(&b).inf(&c), a.sup(&b).sup(&c))
            })
            .collect();
        let grid = Grid::new(&boxes);
        let mut found: Option<(usize, usize)> = None;
        let mut count = 0usize;
        grid.for_each_candidate_pair(&boxes, |i, j| {
            if triangles_meet(points, self.triangles[i], self.triangles[j], axes[i], axes[j]) {
                count += 1;
                let pair = (i.min(j), i.max(j));
                if found.is_none_or(|f| pair < f) {
                    found = Some(pair);
                }
            }
        });
        match found {
            None => Ok(()),
            Some((i, j)) => Err(bad_surface(format!(
                "the surface intersects itself: triangles {i} and {j} cross or touch ({count} such pairs in all)"
            ))),
        }
    }
}

/// A uniform grid over triangle bounding boxes, to find the pairs whose boxes overlap.
struct Grid {
    lo: Vector3<f64>,
    cell: f64,
    dims: [usize; 3],
    /// Triangles listed in each cell (compressed rows: `starts[c]..starts[c + 1]` of `entries`).
    starts: Vec<usize>,
    entries: Vec<usize>,
}

impl Grid {
    fn new(boxes: &[(Vector3<f64>, Vector3<f64>)]) -> Self {
        let (mut lo, mut hi) = boxes[0];
        for (a, b) in boxes {
            lo = lo.inf(a);
            hi = hi.sup(b);
        }
        let extent = hi - lo;
        let n = boxes.len() as f64;
        // A cell about the size of a typical triangle puts a few triangles in each.
        let mut cell = boxes.iter().map(|(a, b)| (b - a).amax()).sum::<f64>() / n;
        if !(cell > 0.0 && cell.is_finite()) {
            cell = extent.amax().max(f64::MIN_POSITIVE);
        }
        loop {
            let dims = extent.map(|e| ((e / cell).floor() + 1.0).min(1e7)); // +1: a face on `hi` gets a cell
            let cells = dims.x * dims.y * dims.z;
            // Few cells per triangle, and few entries per triangle even with large triangles among small.
            let entries: f64 = boxes
                .iter()
                .map(|(a, b)| {
                    let span = |k: usize| ((b[k] - lo[k]) / cell).floor() - ((a[k] - lo[k]) / cell).floor() + 1.0;
                    span(0) * span(1) * span(2)
                })
                .sum();
            if cells > 8.0 * n + 8.0 || entries > 64.0 * n {
                cell *= 2.0;
                continue;
            }
            let dims = [dims.x as usize, dims.y as usize, dims.z as usize];
            let mut grid =
                Grid { lo, cell, dims, starts: vec![0; dims[0] * dims[1] * dims[2] + 1], entries: Vec::new() };
            for pass in 0..2 {
                for (t, (a, b)) in boxes.iter().enumerate() {
                    let (from, to) = (grid.cell_of(a), grid.cell_of(b));
                    for i in from[0]..=to[0] {
                        for j in from[1]..=to[1] {
                            for k in from[2]..=to[2] {
                                let c = grid.index(i, j, k);
                                if pass == 0 {
                                    grid.starts[c + 1] += 1;
                                } else {
                                    grid.entries[grid.starts[c]] = t;
                                    grid.starts[c] += 1;
                                }
                            }
                        }
                    }
                }
                if pass == 0 {
                    for c in 1..grid.starts.len() {
                        grid.starts[c] += grid.starts[c - 1];
                    }
                    grid.entries = vec![0; grid.starts[grid.starts.len() - 1]];
                } else {
                    // Filling advanced each start to the next cell's; shift them back.
                    grid.starts.rotate_right(1);
                    grid.starts[0] = 0;
                }
            }
            return grid;
        }
    }

    fn cell_of(&self, p: &Vector3<f64>) -> [usize; 3] {
        // Monotone in p, so every point of an overlap of two boxes falls in a cell both boxes cover.
        std::array::from_fn(|k| (((p[k] - self.lo[k]) / self.cell).floor().max(0.0) as usize).min(self.dims[k] - 1))
    }

    fn index(&self, i: usize, j: usize, k: usize) -> usize {
        (i * self.dims[1] + j) * self.dims[2] + k
    }

    /// Calls `f(i, j)` once for each pair of triangles whose closed boxes overlap.
    fn for_each_candidate_pair(&self, boxes: &[(Vector3<f64>, Vector3<f64>)], mut f: impl FnMut(usize, usize)) {
        for i in 0..self.dims[0] {
            for j in 0..self.dims[1] {
                for k in 0..self.dims[2] {
                    let c = self.index(i, j, k);
                    let list = &self.entries[self.starts[c]..self.starts[c + 1]];
                    for (m, &s) in list.iter().enumerate() {
                        for &t in &list[m + 1..] {
                            let (a, b) = (&boxes[s], &boxes[t]);
                            let overlap_lo = a.0.sup(&b.0);
                            if (0..3).any(|d| overlap_lo[d] > a.1[d].min(b.1[d])) {
                                continue;
                            }
                            // Each overlapping pair is tested only in the cell of its overlap's low corner.
                            if self.cell_of(&overlap_lo) == [i, j, k] {
                                f(s, t);
                            }
                        }
                    }
                }
            }
        }
    }
}

/// Whether triangles `s` and `t` (non-degenerate, `axis_s`/`axis_t` their projection axes) meet
/// anywhere but along a shared edge or at a shared vertex. Exact for the given coordinates.
fn triangles_meet(points: &[Vector3<f64>], s: [usize; 3], t: [usize; 3], axis_s: usize, axis_t: usize) -> bool {
    let shared: Vec<usize> = s.iter().copied().filter(|v| t.contains(v)).collect();
    let own = |tri: [usize; 3]| tri.into_iter().filter(|v| !shared.contains(v)).collect::<Vec<_>>();
    let (only_s, only_t) = (own(s), own(t));
    let p = |i: usize| &points[i];
    let corners = |tri: [usize; 3]| tri.map(|i| points[i]);
    match shared.len() {
        0 => {
            let (cs, ct) = (corners(s), corners(t));
            (0..3).any(|e| segment_meets_triangle(&cs[e], &cs[(e + 1) % 3], &ct, axis_t))
                || (0..3).any(|e| segment_meets_triangle(&ct[e], &ct[(e + 1) % 3], &cs, axis_s))
        }
        // Any point shared beyond the common vertex shows on an opposite edge (walk out from the vertex
        // through it: the nearer exit lies on one triangle's opposite edge and inside the other).
        1 => {
            segment_meets_triangle(p(only_s[0]), p(only_s[1]), &corners(t), axis_t)
                || segment_meets_triangle(p(only_t[0]), p(only_t[1]), &corners(s), axis_s)
        }
        // Triangles on a common edge meet elsewhere only folded onto each other: coplanar, same side.
        2 => {
            let (u, w, a, b) = (p(shared[0]), p(shared[1]), p(only_s[0]), p(only_t[0]));
            orient3(u, w, a, b) == 0.0 && {
                let side = |x: &Vector3<f64>| orient2(project(u, axis_s), project(w, axis_s), project(x, axis_s));
                sign(side(a)) == sign(side(b))
            }
        }
        _ => true,
    }
}

/// Whether the closed segment `ab` meets the closed triangle `tri` (`axis`: its projection axis).
fn segment_meets_triangle(a: &Vector3<f64>, b: &Vector3<f64>, tri: &[Vector3<f64>; 3], axis: usize) -> bool {
    let [p, q, r] = tri;
    let (oa, ob) = (sign(orient3(p, q, r, a)), sign(orient3(p, q, r, b)));
    if oa * ob > 0 {
        return false;
    }
    if oa == 0 && ob == 0 {
        // All coplanar: dropping a coordinate that keeps the triangle non-degenerate keeps every incidence.
        let [a, b, p, q, r] = [a, b, p, q, r].map(|x| project(x, axis));
        return point_in_triangle_2d(a, p, q, r)
            || point_in_triangle_2d(b, p, q, r)
            || segments_meet_2d(a, b, p, q)
            || segments_meet_2d(a, b, q, r)
            || segments_meet_2d(a, b, r, p);
    }
    // The segment reaches the plane at one point; the line through it passes through the closed
    // triangle iff it passes on the same side of (or through) all three edges.
    let s = [sign(orient3(a, b, p, q)), sign(orient3(a, b, q, r)), sign(orient3(a, b, r, p))];
    s.iter().all(|&x| x >= 0) || s.iter().all(|&x| x <= 0)
}

fn point_in_triangle_2d(x: [f64; 2], p: [f64; 2], q: [f64; 2], r: [f64; 2]) -> bool {
    let s = [sign(orient2(p, q, x)), sign(orient2(q, r, x)), sign(orient2(r, p, x))];
    s.iter().all(|&v| v >= 0) || s.iter().all(|&v| v <= 0)
}

/// Whether the closed segments `ab` and `cd` (each of positive length) meet.
fn segments_meet_2d(a: [f64; 2], b: [f64; 2], c: [f64; 2], d: [f64; 2]) -> bool {
    let (d1, d2) = (sign(orient2(c, d, a)), sign(orient2(c, d, b)));
    let (d3, d4) = (sign(orient2(a, b, c)), sign(orient2(a, b, d)));
    if d1 * d2 < 0 && d3 * d4 < 0 {
        return true;
    }
    // Collinear endpoints meet the other segment iff they lie within its coordinate range.
    let within =
        |u: [f64; 2], w: [f64; 2], x: [f64; 2]| (0..2).all(|k| u[k].min(w[k]) <= x[k] && x[k] <= u[k].max(w[k]));
    (d1 == 0 && within(c, d, a))
        || (d2 == 0 && within(c, d, b))
        || (d3 == 0 && within(a, b, c))
        || (d4 == 0 && within(a, b, d))
}

fn sign(x: f64) -> i32 {
    (x > 0.0) as i32 - (x < 0.0) as i32
}

/// The exact sign (approximate value) of the orientation of `d` relative to the plane `abc`.
fn orient3(a: &Vector3<f64>, b: &Vector3<f64>, c: &Vector3<f64>, d: &Vector3<f64>) -> f64 {
    let c3 = |p: &Vector3<f64>| Coord3D { x: p.x, y: p.y, z: p.z };
    robust::orient3d(c3(a), c3(b), c3(c), c3(d))
}

/// The exact sign (approximate value) of the orientation of the 2D points `a, b, c`.
fn orient2(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> f64 {
    let c2 = |p: [f64; 2]| Coord { x: p[0], y: p[1] };
    robust::orient2d(c2(a), c2(b), c2(c))
}

/// `p` with coordinate `axis` dropped.
fn project(p: &Vector3<f64>, axis: usize) -> [f64; 2] {
    [p[(axis + 1) % 3], p[(axis + 2) % 3]]
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::PathBuf;
    use std::time::Instant;

    const DATA: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../data/meshes");

    /// A file of the repository's `data/meshes`; a checkout without it fails rather than passing untested.
    fn data_file(name: &str) -> PathBuf {
        let path = PathBuf::from(DATA).join(name);
        assert!(path.exists(), "test data missing: {}", path.display());
        path
    }

    /// Welds triangle soup by exact position.
    fn weld_soup(soup: &[[Vector3<f64>; 3]]) -> (Vec<Vector3<f64>>, Vec<[usize; 3]>) {
        let mut index: HashMap<[u64; 3], usize> = HashMap::new();
        let mut vertices = Vec::new();
        let triangles = soup
            .iter()
            .map(|t| {
                t.map(|p| {
                    *index.entry(p.map(|c| (c + 0.0).to_bits()).into()).or_insert_with(|| {
                        vertices.push(p);
                        vertices.len() - 1
                    })
                })
            })
            .collect();
        (vertices, triangles)
    }

    /// Reads an ASCII STL (`vertex x y z` lines, three per facet) or a binary one (80-byte header,
    /// u32 count, 50 bytes per facet).
    fn read_stl(path: &PathBuf) -> (Vec<Vector3<f64>>, Vec<[usize; 3]>) {
        let bytes = std::fs::read(path).unwrap();
        let soup: Vec<[Vector3<f64>; 3]> = match std::str::from_utf8(&bytes) {
            Ok(text) if text.trim_start().starts_with("solid") => {
                let corners: Vec<Vector3<f64>> = text
                    .lines()
                    .filter_map(|l| l.trim().strip_prefix("vertex"))
                    .map(|rest| {
                        let c: Vec<f64> = rest.split_whitespace().map(|w| w.parse().unwrap()).collect();
                        Vector3::new(c[0], c[1], c[2])
                    })
                    .collect();
                corners.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect()
            }
            _ => {
                let n = u32::from_le_bytes(bytes[80..84].try_into().unwrap()) as usize;
                assert_eq!(bytes.len(), 84 + 50 * n);
                (0..n)
                    .map(|t| {
                        let f = |k: usize| {
                            let at = 84 + 50 * t + 12 + 4 * k;
                            f32::from_le_bytes(bytes[at..at + 4].try_into().unwrap()) as f64
                        };
                        std::array::from_fn(|c| Vector3::new(f(3 * c), f(3 * c + 1), f(3 * c + 2)))
                    })
                    .collect()
            }
        };
        weld_soup(&soup)
    }

    fn enclosed(vertices: &[Vector3<f64>], triangles: &[[usize; 3]]) -> f64 {
        triangles.iter().map(|t| vertices[t[0]].dot(&vertices[t[1]].cross(&vertices[t[2]]))).sum::<f64>() / 6.0
    }

    /// The surface of the cube `origin + [0, size]³`, two outward triangles per face.
    fn cube(origin: [f64; 3], size: f64) -> (Vec<Vector3<f64>>, Vec<[usize; 3]>) {
        let o = Vector3::from(origin);
        let vertices =
            (0..8).map(|i| o + Vector3::new((i & 1) as f64, ((i >> 1) & 1) as f64, (i >> 2) as f64) * size).collect();
        let quads = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]];
        let triangles = quads.iter().flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]]).collect();
        (vertices, triangles)
    }

    fn union(
        (mut v, mut t): (Vec<Vector3<f64>>, Vec<[usize; 3]>),
        (v2, t2): (Vec<Vector3<f64>>, Vec<[usize; 3]>),
    ) -> (Vec<Vector3<f64>>, Vec<[usize; 3]>) {
        let n = v.len();
        v.extend(v2);
        t.extend(t2.iter().map(|f| f.map(|i| i + n)));
        (v, t)
    }

    fn options(switches: &str) -> TetgenOptions {
        TetgenOptions::parse_switches(switches).unwrap()
    }

    fn invalid_surface(result: Result<TetMesh, MeshError>) -> String {
        match result {
            Err(e @ MeshError::InvalidSurface { .. }) => {
                let message = e.to_string();
                assert!(message.contains("voxels"), "{message}");
                message
            }
            other => panic!("expected InvalidSurface, got {other:?}"),
        }
    }

    #[test]
    fn parses_switches_users_know() {
        let q_a = |s: &str| {
            let o = options(s);
            (o.quality, o.max_volume)
        };
        assert_eq!(q_a("pq1.414a0.1"), (Some(1.414), Some(0.1)));
        assert_eq!(q_a("pq1.2"), (Some(1.2), None));
        assert_eq!(q_a("pa0.5"), (None, Some(0.5)));
        assert_eq!(q_a("p"), (None, None));
        assert_eq!(q_a(""), (None, None));
        assert_eq!(q_a("-pq"), (Some(2.0), None));
        assert_eq!(q_a(" pq1.414Q "), (Some(1.414), None));
        assert_eq!(q_a("a1e-3q1.5"), (Some(1.5), Some(1e-3)));
        assert_eq!(q_a("pqa2.5E+2"), (Some(2.0), Some(250.0)));
        assert_eq!(TetgenOptions::default(), options("p"));
    }

    #[test]
    fn rejects_bad_switches_clearly() {
        let reason = |s: &str| match TetgenOptions::parse_switches(s) {
            Err(MeshError::InvalidTetgenOptions { reason }) => reason,
            other => panic!("{s}: {other:?}"),
        };
        let unknown = reason("pq1.414Y");
        assert!(unknown.contains("`Y`") && unknown.contains("q[ratio]") && unknown.contains("a<volume>"), "{unknown}");
        assert!(reason("pq1.4.2").contains("not a number"));
        assert!(reason("pa").contains("needs a maximum tet volume"));
        assert!(reason("pa-1").contains("needs a maximum tet volume"));
        assert!(reason("pq1.2/20").contains("dihedral"));
        assert!(reason("pq1.2q1.4").contains("twice"));
        assert!(reason("pq1.0").contains("between 1.1"));
        assert!(reason("pa0").contains("positive"));
        assert!(reason("pq1.414é").contains("`é`"));
        // The fields are public: tetrahedralize checks them too.
        let (v, t) = cube([0.0; 3], 1.0);
        for bad in [
            TetgenOptions { quality: Some(f64::NAN), max_volume: None },
            TetgenOptions { quality: Some(0.5), max_volume: None },
            TetgenOptions { quality: None, max_volume: Some(-1.0) },
            TetgenOptions { quality: None, max_volume: Some(f64::INFINITY) },
        ] {
            assert!(matches!(tetrahedralize(&v, &t, &bad), Err(MeshError::InvalidTetgenOptions { .. })), "{bad:?}");
        }
    }

    #[test]
    fn unit_cube_has_volume_one() {
        let (v, t) = cube([0.0; 3], 1.0);
        let mesh = tetrahedralize(&v, &t, &options("pq1.414")).unwrap();
        assert!((mesh.total_volume() - 1.0).abs() < 1e-12, "{}", mesh.total_volume());
        let (lo, hi) = mesh.bounding_box();
        assert_eq!((lo, hi), (Vector3::zeros(), Vector3::repeat(1.0)));
        assert!(mesh.boundary_faces().len() >= 12);

        let fine = tetrahedralize(&v, &t, &options("pa0.01")).unwrap();
        assert!(fine.num_tets() > 100, "{}", fine.num_tets());
        assert!((fine.total_volume() - 1.0).abs() < 1e-12, "{}", fine.total_volume());
        let q = fine.quality();
        assert!(q.max_volume <= 0.01 * (1.0 + 1e-12), "{q:?}");
    }

    /// Circumradius over shortest edge of tet `t`.
    fn radius_edge_ratio(mesh: &TetMesh, t: usize) -> f64 {
        let [a, b, c, d] = mesh.tets()[t].map(|i| mesh.vertices()[i]);
        let (u, v, w) = (b - a, c - a, d - a);
        let centre = (v.cross(&w) * u.norm_squared() + w.cross(&u) * v.norm_squared() + u.cross(&v) * w.norm_squared())
            / (2.0 * u.dot(&v.cross(&w)));
        let shortest = [u, v, w, c - b, d - b, d - c].iter().map(|e| e.norm()).fold(f64::INFINITY, f64::min);
        centre.norm() / shortest
    }

    #[test]
    fn quality_bound_shapes_the_tets() {
        let (v, t) = cube([0.0; 3], 1.0);
        let loose = tetrahedralize(&v, &t, &options("pq2a0.001")).unwrap();
        let tight = tetrahedralize(&v, &t, &options("pq1.2a0.001")).unwrap();
        for (mesh, bound) in [(&loose, 2.0), (&tight, 1.2)] {
            let worst = (0..mesh.num_tets()).map(|t| radius_edge_ratio(mesh, t)).fold(0.0, f64::max);
            let q = mesh.quality();
            eprintln!("q{bound}: {} tets, worst radius-edge {worst:.3}, {q:?}", mesh.num_tets());
            assert!(worst <= bound * (1.0 + 1e-9), "q{bound}: radius-edge ratio {worst}");
            assert!(q.min_dihedral_deg > 5.0, "q{bound}: {q:?}");
            assert!((mesh.total_volume() - 1.0).abs() < 1e-12);
        }
        assert!(tight.num_tets() > loose.num_tets());
    }

    #[test]
    fn scale_and_position_do_not_matter() {
        for (origin, size) in [([0.0; 3], 1e-100), ([0.0; 3], 1e100), ([1e6, -2e6, 3e6], 1.0), ([-7.5, 0.25, 3.0], 3.0)]
        {
            let (v, t) = cube(origin, size);
            let volume = size * size * size;
            let switches = TetgenOptions { quality: Some(1.414), max_volume: Some(0.01 * volume) };
            let mesh = tetrahedralize(&v, &t, &switches).unwrap();
            assert!((mesh.total_volume() / volume - 1.0).abs() < 1e-9, "{size}: {}", mesh.total_volume());
            assert!(mesh.num_tets() > 100, "{size}: {}", mesh.num_tets());
            assert!(mesh.quality().max_volume <= 0.01 * volume * (1.0 + 1e-9));
            // The surface's vertices come back exactly.
            for p in &v {
                assert!(mesh.vertices().contains(p), "{size}: {p:?} lost");
            }
        }
    }

    #[test]
    fn max_volume_limits() {
        let (v, t) = cube([0.0; 3], 1.0);
        // A bound of the whole volume or more splits nothing beyond the quality refinement.
        let plain = tetrahedralize(&v, &t, &options("pq1.414")).unwrap();
        let loose = tetrahedralize(&v, &t, &options("pq1.414a5")).unwrap();
        assert_eq!(plain, loose);
        let too_many = tetrahedralize(&v, &t, &options("pa1e-9")).unwrap_err();
        assert!(matches!(too_many, MeshError::InvalidTetgenOptions { .. }), "{too_many:?}");
        assert!(too_many.to_string().contains("1e8"), "{too_many}");
    }

    #[test]
    fn welds_vertices_and_ignores_unused_ones() {
        let (mut v, mut t) = cube([0.0; 3], 1.0);
        // Vertex 7 again, used by some triangles; a stray vertex far away.
        v.push(v[7]);
        v.push(Vector3::new(50.0, 50.0, 50.0));
        for f in t.iter_mut().take(4) {
            for i in f.iter_mut().filter(|i| **i == 7) {
                *i = 8;
            }
        }
        let mesh = tetrahedralize(&v, &t, &options("pq1.414")).unwrap();
        assert!((mesh.total_volume() - 1.0).abs() < 1e-12);
        assert_eq!(mesh.bounding_box().1, Vector3::repeat(1.0));
        // Inward-facing triangles are as good.
        let (v, mut t) = cube([0.0; 3], 1.0);
        t.iter_mut().for_each(|f| f.swap(0, 1));
        assert!((tetrahedralize(&v, &t, &options("pq1.414")).unwrap().total_volume() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn open_cube_is_an_error_not_a_crash() {
        let (v, mut t) = cube([0.0; 3], 1.0);
        t.pop();
        let message = invalid_surface(tetrahedralize(&v, &t, &options("pq1.414")));
        assert!(message.contains("the surface is open: 3 edges"), "{message}");
    }

    #[test]
    fn overlapping_cubes_are_an_error_not_a_crash() {
        let (v, t) = union(cube([0.0; 3], 1.0), cube([0.5; 3], 1.0));
        let message = invalid_surface(tetrahedralize(&v, &t, &options("pq1.414")));
        assert!(message.contains("intersects itself"), "{message}");
        // Cubes touching face to face meet outside shared edges, too.
        let (v, t) = union(cube([0.0; 3], 1.0), cube([1.0, 0.25, 0.25], 1.0));
        assert!(invalid_surface(tetrahedralize(&v, &t, &options("p"))).contains("intersects itself"));
        // A cube inside a cube does not, and is meshed solid; disjoint cubes give two blocks.
        let (v, t) = union(cube([0.0; 3], 1.0), cube([0.25; 3], 0.5));
        assert!((tetrahedralize(&v, &t, &options("p")).unwrap().total_volume() - 1.0).abs() < 1e-12);
        let (v, t) = union(cube([0.0; 3], 1.0), cube([3.0, 0.0, 0.0], 1.0));
        let mesh = tetrahedralize(&v, &t, &options("p")).unwrap();
        assert!((mesh.total_volume() - 2.0).abs() < 1e-12);
        assert_eq!(mesh.components().count, 2);
    }

    #[test]
    fn other_bad_surfaces_are_errors_not_crashes() {
        let cube1 = || cube([0.0; 3], 1.0);
        let check = |(v, t): (Vec<Vector3<f64>>, Vec<[usize; 3]>), what: &str| {
            let message = invalid_surface(tetrahedralize(&v, &t, &options("pq1.414")));
            assert!(message.contains(what), "{what}: {message}");
        };
        // TetGen itself aborts the process on an infinite coordinate and loops forever on a NaN.
        for bad in [f64::INFINITY, f64::NAN] {
            let (mut v, t) = cube1();
            v[3].y = bad;
            check((v, t), "vertex 3 has a non-finite coordinate");
        }
        let (v, mut t) = cube1();
        t[5].swap(0, 1);
        check((v, t), "inconsistently oriented");
        let (v, mut t) = cube1();
        t.push(t[0]);
        check((v, t), "not manifold");
        let (v, mut t) = cube1();
        t[0] = [0, 0, 1];
        check((v, t), "uses vertex 0 twice");
        let (v, t) = cube1();
        check((v[..4].to_vec(), t[..2].to_vec()), "only 2 triangles");
        // Two cubes sharing an edge: four triangles at that edge.
        let (v, t) = union(cube1(), cube([1.0, 1.0, 0.0], 1.0));
        let soup: Vec<[Vector3<f64>; 3]> = t.iter().map(|f| f.map(|i| v[i])).collect();
        check(weld_soup(&soup), "not manifold");
        // A pillow (a triangle and its reverse) beside a cube: every edge used twice, opposite ways.
        let (mut v, mut t) = cube1();
        v.extend([Vector3::new(3.0, 0.0, 0.0), Vector3::new(4.0, 0.0, 0.0), Vector3::new(3.0, 1.0, 0.0)]);
        t.extend([[8, 9, 10], [8, 10, 9]]);
        check((v, t), "intersects itself");
        // A zero-area triangle filling the T-junction of an edge split on one side only: edge 0–1 of
        // face z = 0 (triangle 1) against face y = 0 (triangles 4 and 5) split at its midpoint 8.
        let (mut v, mut t) = cube1();
        v.push(Vector3::new(0.5, 0.0, 0.0));
        t[4] = [0, 8, 5];
        t.extend([[8, 1, 5], [0, 1, 8]]);
        check((v, t), "triangle 13 is degenerate");
        assert!(matches!(tetrahedralize(&[], &[], &options("p")), Err(MeshError::EmptySurface { .. })));
        let (v, mut t) = cube1();
        t[2][2] = 99;
        assert!(matches!(
            tetrahedralize(&v, &t, &options("p")),
            Err(MeshError::TriangleIndexOutOfRange { triangle: 2, index: 99, .. })
        ));
    }

    /// A UV sphere of radius 1 with `n` rings of `2n` vertices, squashed along z by `flatten`.
    fn flat_sphere(n: usize, flatten: f64) -> (Vec<Vector3<f64>>, Vec<[usize; 3]>) {
        let m = 2 * n;
        let mut v = vec![Vector3::new(0.0, 0.0, 1.0)];
        for i in 1..n {
            let th = std::f64::consts::PI * i as f64 / n as f64;
            for j in 0..m {
                let ph = 2.0 * std::f64::consts::PI * j as f64 / m as f64;
                v.push(Vector3::new(th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos()));
            }
        }
        v.push(Vector3::new(0.0, 0.0, -1.0));
        let last = v.len() - 1;
        let idx = |i: usize, j: usize| 1 + (i - 1) * m + (j % m);
        let mut t = Vec::new();
        for j in 0..m {
            t.push([0, idx(1, j), idx(1, j + 1)]);
            t.push([last, idx(n - 1, j + 1), idx(n - 1, j)]);
        }
        for i in 1..n - 1 {
            for j in 0..m {
                t.push([idx(i, j), idx(i + 1, j), idx(i + 1, j + 1)]);
                t.push([idx(i, j), idx(i + 1, j + 1), idx(i, j + 1)]);
            }
        }
        for p in &mut v {
            p.z *= flatten;
        }
        (v, t)
    }

    /// A xorshift generator in [0, 1), so the tests need no dependency.
    fn random(state: &mut u64) -> f64 {
        *state ^= *state << 13;
        *state ^= *state >> 7;
        *state ^= *state << 17;
        (*state >> 11) as f64 / (1u64 << 53) as f64
    }

    type Pairs = Vec<(usize, usize)>;

    /// Intersecting pairs by the grid, and by testing all pairs.
    fn intersecting_pairs(v: &[Vector3<f64>], t: &[[usize; 3]]) -> (Pairs, Pairs) {
        let surface = Surface::weld(v, t).unwrap();
        let axes = surface.check_triangles(&surface.points).unwrap();
        let boxes: Vec<_> = surface
            .triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| surface.points[i]);
                (a.inf(&b).inf(&c), a.sup(&b).sup(&c))
            })
            .collect();
        let meet = |i: usize, j: usize| {
            triangles_meet(&surface.points, surface.triangles[i], surface.triangles[j], axes[i], axes[j])
        };
        let mut by_grid = Vec::new();
        Grid::new(&boxes).for_each_candidate_pair(&boxes, |i, j| {
            if meet(i, j) {
                by_grid.push((i.min(j), i.max(j)));
            }
        });
        by_grid.sort_unstable();
        let n = t.len();
        let all = (0..n).flat_map(|i| (i + 1..n).map(move |j| (i, j))).filter(|&(i, j)| meet(i, j)).collect();
        (by_grid, all)
    }

    #[test]
    fn star_shaped_surfaces_never_intersect_and_jittered_ones_are_caught() {
        let mut state = 0x2545_f491_4f6c_dd1d;
        let mut intersecting = 0;
        for round in 0..20 {
            // Radii over three decades: spiky, but every triangle stays in its own cone from the centre.
            let (mut v, t) = flat_sphere(4 + round % 9, 1.0);
            for p in &mut v {
                *p *= 10f64.powf(-3.0 * random(&mut state));
            }
            let (by_grid, all) = intersecting_pairs(&v, &t);
            assert!(all.is_empty(), "round {round}: {all:?}");
            assert!(by_grid.is_empty());
            // Jittered hard, the same spheres intersect themselves; the grid finds every pair.
            let (mut v, t) = flat_sphere(4 + round % 9, 1.0);
            for p in &mut v {
                *p += Vector3::from_fn(|_, _| random(&mut state) - 0.5) * 0.6;
            }
            let (by_grid, all) = intersecting_pairs(&v, &t);
            assert_eq!(by_grid, all, "round {round}");
            intersecting += usize::from(!all.is_empty());
        }
        assert!(intersecting >= 10, "{intersecting} of 20 jittered spheres intersect themselves");
    }

    #[test]
    fn exact_contact_counts_as_intersection() {
        // A vertex of one cube exactly on a face of another (a T-junction between shells) touches.
        let (v, t) = union(cube([0.0; 3], 1.0), cube([1.0, 0.5, 0.5], 1.0));
        let (_, all) = intersecting_pairs(&v, &t);
        assert!(!all.is_empty());
        // A gap of one unit in the last place does not.
        let (v, t) = union(cube([0.0; 3], 1.0), cube([1.0 + f64::EPSILON * 2.0, 0.5, 0.5], 1.0));
        let (_, all) = intersecting_pairs(&v, &t);
        assert!(all.is_empty(), "{all:?}");
    }

    #[test]
    fn tetgen_crashes_do_not_take_the_process_along() {
        // Thin disks (thickness near TetGen's 1e-8 tolerance) pass every check, yet TetGen, run in this
        // process, fails an assert on the first (SIGABRT) and segfaults on the second.
        let cases = [
            (11, 7.328249188813121e-9, Some(1.7972739243001112), Some(0.0024483520868523027)),
            (14, 6.884401323048574e-9, Some(1.298958341062428), None),
        ];
        for (n, flatten, quality, max_volume) in cases {
            let (v, t) = flat_sphere(n, flatten);
            match tetrahedralize(&v, &t, &TetgenOptions { quality, max_volume }) {
                // Floating-point details of other platforms may let TetGen through.
                Ok(mesh) => eprintln!("n {n}: TetGen did not crash here ({} tets)", mesh.num_tets()),
                Err(e) => {
                    let message = e.to_string();
                    assert!(matches!(e, MeshError::TetgenFailed { .. }), "{e:?}");
                    assert!(message.contains("crashed") && message.contains("voxels"), "{message}");
                    eprintln!("n {n}: {message}");
                }
            }
        }
        // And the process goes on meshing.
        let (v, t) = cube([0.0; 3], 1.0);
        assert!((tetrahedralize(&v, &t, &options("pq1.414")).unwrap().total_volume() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn concurrent_calls_wait_for_each_other() {
        let (v, t) = cube([0.0; 3], 1.0);
        let expected = tetrahedralize(&v, &t, &options("pq1.2a0.002")).unwrap();
        std::thread::scope(|s| {
            let handles: Vec<_> =
                (0..4).map(|_| s.spawn(|| tetrahedralize(&v, &t, &options("pq1.2a0.002")).unwrap())).collect();
            for h in handles {
                assert_eq!(h.join().unwrap(), expected);
            }
        });
    }

    #[test]
    fn spot_matches_tetgen_itself() {
        let path = data_file("stl/spot.stl");
        let (v, t) = read_stl(&path);
        assert_eq!(t.len(), 5856);
        let volume = enclosed(&v, &t);
        assert!((volume - 141.67079).abs() < 1e-4, "{volume}");
        let mesh = tetrahedralize(&v, &t, &options("pq1.414")).unwrap();
        let rel = (mesh.total_volume() - 141.67079).abs() / 141.67079;
        assert!(rel < 1e-3, "volume {} ({rel:e} off)", mesh.total_volume());
        // TetGen 1.5.0's own `tetgen -pq1.414` made 18670 nodes and 78503 tets; tritet's TetGen is a
        // modified 1.5, so the counts differ a little.
        let (nodes, tets) = (mesh.num_vertices(), mesh.num_tets());
        eprintln!("spot pq1.414: {nodes} nodes, {tets} tets, volume {}", mesh.total_volume());
        assert!((nodes as f64 / 18670.0 - 1.0).abs() < 0.1, "{nodes} nodes");
        assert!((tets as f64 / 78503.0 - 1.0).abs() < 0.1, "{tets} tets");
        assert_eq!(mesh.components().count, 1);
    }

    #[test]
    fn bunny_is_closed_and_clean_so_tetgen_meshes_it() {
        // The data README says TetGen 1.5's own program aborts on bunny.stl; welded by exact position
        // it is a closed, manifold, consistently oriented surface without self-intersections, and
        // tritet's TetGen meshes it.
        let path = data_file("stl/bunny.stl");
        let (v, t) = read_stl(&path);
        assert_eq!(t.len(), 13828);
        let volume = enclosed(&v, &t);
        assert!((volume / 72404.824 - 1.0).abs() < 1e-6, "{volume}");
        let mesh = tetrahedralize(&v, &t, &options("pq1.414")).unwrap();
        // TetGen merges points and facets closer than its tolerance, which moves the surface a little.
        assert!((mesh.total_volume() / volume - 1.0).abs() < 1e-6, "{} vs {volume}", mesh.total_volume());
        eprintln!("bunny pq1.414: {} nodes, {} tets", mesh.num_vertices(), mesh.num_tets());
        // Holed (one triangle gone) it is an error, not a crash.
        let message = invalid_surface(tetrahedralize(&v, &t[1..], &options("pq1.414")));
        assert!(message.contains("open"), "{message}");
    }

    #[test]
    #[ignore = "timing report: run in release with --ignored --nocapture"]
    fn timing_report() {
        let spot = data_file("stl/spot.stl");
        let (v, t) = read_stl(&spot);
        let bunny = data_file("stl/bunny.stl");
        let (bv, bt) = read_stl(&bunny);
        for (name, v, t) in [("spot", &v, &t), ("bunny", &bv, &bt)] {
            let start = Instant::now();
            let surface = Surface::weld(v, t).unwrap();
            surface.check_closed_manifold().unwrap();
            let axes = surface.check_triangles(&surface.points).unwrap();
            surface.check_intersections(&surface.points, &axes).unwrap();
            eprintln!(
                "{name}: surface checks of {} triangles in {:.1} ms",
                t.len(),
                1e3 * start.elapsed().as_secs_f64()
            );
            // TetGen alone, in this process: what the checks and the child process add.
            let _guard = TETGEN_LOCK.lock().unwrap_or_else(PoisonError::into_inner);
            let start = Instant::now();
            let (_, tets) = tetgen_here(&surface.points, &surface.triangles, Some(1.414), None).unwrap();
            eprintln!("{name} -pq1.414 in process: {} tets in {:.3} s", tets.len(), start.elapsed().as_secs_f64());
        }
        for (name, v, t, switches) in [
            ("spot", &v, &t, "pq1.414"),
            ("spot", &v, &t, "pq1.414a0.01"),
            ("spot", &v, &t, "pq1.414a0.001"),
            ("bunny", &bv, &bt, "pq1.414"),
            ("bunny", &bv, &bt, "pq1.414a1"),
        ] {
            let start = Instant::now();
            let mesh = tetrahedralize(v, t, &options(switches)).unwrap();
            eprintln!(
                "{name} -{switches}: {} nodes, {} tets in {:.3} s",
                mesh.num_vertices(),
                mesh.num_tets(),
                start.elapsed().as_secs_f64()
            );
        }
    }
}
