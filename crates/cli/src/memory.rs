//! Refusing sizes that would not fit in memory before allocating them.
//!
//! The libraries estimate what a mesh, an analysis and a factorization will allocate
//! (`tetfem_mesh::memory`, `tetfem_solve::memory`); this module compares each estimate with
//! the memory available at that moment and refuses, with both numbers, what exceeds it. The
//! memory available is the least of:
//! - `MemAvailable` in `/proc/meminfo`;
//! - the limit of the process's memory cgroup (and of every cgroup above it) less its
//!   usage, page cache that can be dropped not counted (cgroup v2 `memory.max`, v1
//!   `memory.limit_in_bytes`);
//! - the address-space limit (`ulimit -v`) less what the process has mapped;
//! - `TETFEM_MEMORY_LIMIT`, where set (bytes, or with a unit: `500MB`, `8GB`, `8GiB`), less
//!   what the process holds already: a cap on all the memory tetfem uses.
//!
//! Where none of them can be read nothing is refused. `--ignore-memory-limit` (on every
//! command) skips the checks.

use anyhow::{bail, Result};
use std::fmt::Display;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use tetfem_mesh::memory::VertexCouplings;
use tetfem_solve::memory::{human_bytes, MemoryGuard, SystemEstimate};
use tetfem_solve::{SolveError, SymmetricSolver};

/// The flag that skips the checks, as the user types it.
pub const IGNORE_FLAG: &str = "--ignore-memory-limit";

/// The environment variable that caps the memory tetfem may count on.
pub const LIMIT_VARIABLE: &str = "TETFEM_MEMORY_LIMIT";

static IGNORE: AtomicBool = AtomicBool::new(false);

/// Turns the checks off (`--ignore-memory-limit`) or on, for the whole process.
pub fn set_ignore_limit(ignore: bool) {
    IGNORE.store(ignore, Ordering::Relaxed);
}

/// The arguments that pass this process's setting on to a `tetfem` it starts.
pub fn child_args() -> Vec<&'static str> {
    if IGNORE.load(Ordering::Relaxed) {
        vec![IGNORE_FLAG]
    } else {
        Vec::new()
    }
}

/// Memory that may still be allocated, and what said so.
#[derive(Debug, Clone, PartialEq)]
pub struct Available {
    /// Bytes.
    pub bytes: u64,
    /// Where the number comes from, e.g. `MemAvailable in /proc/meminfo`.
    pub source: String,
}

/// What may still be allocated now: the least of the limits this module's documentation
/// lists; `None` where none is known.
///
/// # Errors
/// If `TETFEM_MEMORY_LIMIT` is set to something that is not a size.
pub fn available() -> Result<Option<Available>> {
    let mut candidates = Vec::new();
    if let Some(kb) = read("/proc/meminfo").and_then(|t| field(&t, "MemAvailable:")) {
        candidates.push(Available { bytes: kb.saturating_mul(1024), source: "MemAvailable in /proc/meminfo".into() });
    }
    candidates.extend(cgroup_available());
    candidates.extend(address_space_available());
    if let Some(value) = std::env::var_os(LIMIT_VARIABLE) {
        let text = value.to_string_lossy();
        let Some(bytes) = parse_size(&text) else {
            bail!("{LIMIT_VARIABLE} = {text:?}: expected a number of bytes, such as 500MB, 8GB or 8GiB");
        };
        // A cap on the whole process: what it holds already is spent.
        let resident = read("/proc/self/status").and_then(|t| field(&t, "VmRSS:")).unwrap_or(0).saturating_mul(1024);
        candidates.push(Available {
            bytes: bytes.saturating_sub(resident),
            source: format!("{LIMIT_VARIABLE} = {text}, less the {} in use", human_bytes(resident)),
        });
    }
    Ok(candidates.into_iter().min_by_key(|a| a.bytes))
}

/// Refuses `what` if its estimated `bytes` exceed what is available now (unless the
/// checks are off).
///
/// # Errors
/// The refusal, giving the estimate, what is available and where that number comes from,
/// and the flag that overrides it.
pub fn ensure_fits(what: impl Display, bytes: u64) -> Result<()> {
    if IGNORE.load(Ordering::Relaxed) {
        return Ok(());
    }
    match available()? {
        Some(a) if bytes > a.bytes => bail!(
            "{what} needs about {} of memory, more than the {} available ({}): make the mesh coarser, or pass \
             {IGNORE_FLAG} to try anyway",
            human_bytes(bytes),
            human_bytes(a.bytes),
            a.source
        ),
        _ => Ok(()),
    }
}

/// `solver`, refusing after its symbolic analysis a factor larger than the memory then
/// available (unless the checks are off).
pub fn guarded(solver: Box<dyn SymmetricSolver>) -> Box<dyn SymmetricSolver> {
    if IGNORE.load(Ordering::Relaxed) {
        return solver;
    }
    // A TETFEM_MEMORY_LIMIT that does not parse was refused by the checks before this.
    Box::new(MemoryGuard::new(solver, Box::new(|| available().ok().flatten().map(|a| (a.bytes, a.source)))))
}

/// A solver's error, with what to do about it where it is a refusal for memory.
pub fn explain(err: SolveError) -> anyhow::Error {
    match &err {
        SolveError::MemoryExceeded { .. } => anyhow::anyhow!(
            "{err}: make the mesh coarser, use the conjugate-gradient solver (`solver = \"conjugate_gradient\"` \
             in [analysis]), or pass {IGNORE_FLAG} to try anyway"
        ),
        _ => err.into(),
    }
}

/// Bytes each stiffness nonzero costs, as [`SystemEstimate`] counts them: the full matrix
/// (index and value, 16), the reduced one (index, value and source, 24) and the ordering's
/// graph (4).
pub(crate) const BYTES_PER_NONZERO: u64 = 44;

/// The stiffness nonzeros and the bytes of an analysis with mixed 4-node tets (the
/// averaged nodal volume tet), from `system`, the displacement estimate of the same mesh
/// of `vertices` and `tets`, and the mesh's vertex couplings.
///
/// [`SystemEstimate`] assumes the one-ring pattern, which the mixed 4-node tets widen to
/// the two-ring: measured, 2.8 to 5.5 times the nonzeros (small TetGen meshes to a 31³
/// box; the TetGen `spot` mesh 4.3), so no fixed factor is safe and the two-ring is
/// counted exactly ([`tetfem_mesh::memory::vertex_couplings`], well under a second for a
/// million vertices). Beside the matrices on that pattern this counts what the formulation
/// keeps or builds once: the extended pattern's neighbour lists before they are
/// deduplicated (4 bytes a pair with repeats, the list's capacity up to twice that) and
/// its adjacency, element positions and incidence (the displacement pattern is still held
/// while it is built); the vertex volumes (their patches and where each vertex sits in
/// them, 16 bytes a one-ring pair; tets and slots, 96 bytes a tet; 68 bytes a vertex); and
/// the state of each evaluation (F per tet, gradients per one-ring pair); and the shear's
/// face-smoothing domains, two per tet (a tet has four faces, nearly all shared): their
/// five nodes, 25 places in the pattern, five gradients, volume, tets and incidence, 320
/// bytes a domain, with the sorted list of faces they are paired from (32 bytes a face,
/// four a tet) while they are built. A vertex where materials meet has one volume per
/// material, each with the material's part of the patch, and most boundary vertices hold
/// none, so the two-ring of the whole mesh bounds the pattern (measured 14 % above it
/// on the test's box and TetGen bracket).
pub fn nodal_volume_estimate(system: &SystemEstimate, vertices: u64, tets: u64, c: &VertexCouplings) -> (u64, u64) {
    let nonzeros = c.two_ring_pairs.saturating_mul(9);
    let matrices = nonzeros.saturating_sub(system.matrix_nonzeros).saturating_mul(BYTES_PER_NONZERO);
    let lists = vertices.saturating_add(tets.saturating_mul(16)).saturating_add(c.patch_products).saturating_mul(8);
    let pattern = c.two_ring_pairs.saturating_mul(4).saturating_add(tets.saturating_mul(104));
    let volumes = c.one_ring_pairs.saturating_mul(16).saturating_add(tets.saturating_mul(96));
    let state = c.one_ring_pairs.saturating_mul(24).saturating_add(tets.saturating_mul(80));
    let per_vertex = vertices.saturating_mul(68 + 8 + 16);
    let faces = tets.saturating_mul(2 * 320 + 4 * 32);
    let extra =
        [matrices, lists, pattern, volumes, state, per_vertex, faces].iter().fold(0u64, |s, &b| s.saturating_add(b));
    (nonzeros, system.bytes.saturating_add(extra))
}

fn read(path: impl AsRef<Path>) -> Option<String> {
    std::fs::read_to_string(path).ok()
}

/// The number after `name` on its line of `text`, as `/proc` and cgroup files write them.
fn field(text: &str, name: &str) -> Option<u64> {
    text.lines().find_map(|l| l.strip_prefix(name)).and_then(|rest| rest.split_whitespace().next()?.parse().ok())
}

/// Limits above this are "no limit" (cgroup v1 writes `2⁶³ − 4096` for none).
const UNLIMITED: u64 = 1 << 60;

/// Limit less usage of the process's memory cgroup and its ancestors, the tightest.
fn cgroup_available() -> Option<Available> {
    let membership = read("/proc/self/cgroup")?;
    let root = Path::new("/sys/fs/cgroup");
    let mut found: Vec<Available> = Vec::new();
    for line in membership.lines() {
        let mut parts = line.splitn(3, ':');
        let (_, controllers, path) = (parts.next()?, parts.next()?, parts.next()?);
        let path = path.trim_start_matches('/');
        let (base, files) = match controllers {
            "" => (root.to_path_buf(), ("memory.max", "memory.current", "inactive_file")),
            c if c.split(',').any(|c| c == "memory") => {
                (root.join("memory"), ("memory.limit_in_bytes", "memory.usage_in_bytes", "total_inactive_file"))
            }
            _ => continue,
        };
        // The cgroup's own directory and those above it; a namespaced mount shows only
        // the root, which is then the process's own.
        let mut dir: PathBuf = base.join(path);
        loop {
            if let Some(limit) = read(dir.join(files.0)).and_then(|t| t.trim().parse::<u64>().ok()) {
                if limit < UNLIMITED {
                    let usage = read(dir.join(files.1)).and_then(|t| t.trim().parse::<u64>().ok()).unwrap_or(0);
                    let cache = read(dir.join("memory.stat")).and_then(|t| field(&t, files.2)).unwrap_or(0);
                    let bytes = limit.saturating_sub(usage.saturating_sub(cache));
                    found.push(Available { bytes, source: format!("limit of cgroup {}", dir.display()) });
                }
            }
            if dir == base || !dir.pop() {
                break;
            }
        }
    }
    found.into_iter().min_by_key(|a| a.bytes)
}

/// The soft address-space limit (`ulimit -v`) less the process's mapped size.
fn address_space_available() -> Option<Available> {
    let limits = read("/proc/self/limits")?;
    let line = limits.lines().find(|l| l.starts_with("Max address space"))?;
    let soft: u64 = line.trim_start_matches("Max address space").split_whitespace().next()?.parse().ok()?;
    let mapped = read("/proc/self/status").and_then(|t| field(&t, "VmSize:")).unwrap_or(0).saturating_mul(1024);
    Some(Available { bytes: soft.saturating_sub(mapped), source: "the address-space limit (ulimit -v)".into() })
}

/// `500MB`, `8GB`, `8 GiB`, `1e9`: bytes; decimal units (`k`, `M`, `G`, `T`, with or without
/// `B`) and binary ones (`KiB`, `MiB`, `GiB`, `TiB`).
fn parse_size(text: &str) -> Option<u64> {
    let text = text.trim();
    // The unit is the trailing letters (an exponent's `e` is followed by digits).
    let number = text.trim_end_matches(|c: char| c.is_ascii_alphabetic());
    let unit = &text[number.len()..];
    let number: f64 = number.trim().parse().ok()?;
    let scale = match unit.trim().to_ascii_lowercase().as_str() {
        "" | "b" => 1.0,
        "k" | "kb" => 1e3,
        "m" | "mb" => 1e6,
        "g" | "gb" => 1e9,
        "t" | "tb" => 1e12,
        "kib" => 1024.0,
        "mib" => 1024f64.powi(2),
        "gib" => 1024f64.powi(3),
        "tib" => 1024f64.powi(4),
        _ => return None,
    };
    let bytes = number * scale;
    (bytes.is_finite() && bytes >= 0.0).then_some(bytes as u64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_parse_in_decimal_and_binary_units() {
        assert_eq!(parse_size("123"), Some(123));
        assert_eq!(parse_size("500MB"), Some(500_000_000));
        assert_eq!(parse_size("8 GB"), Some(8_000_000_000));
        assert_eq!(parse_size("8g"), Some(8_000_000_000));
        assert_eq!(parse_size("2GiB"), Some(2 << 30));
        assert_eq!(parse_size("1.5e3kB"), Some(1_500_000));
        for bad in ["", "GB", "8 apples", "-1GB", "nan", "inf"] {
            assert_eq!(parse_size(bad), None, "{bad}");
        }
    }

    /// The cost per nonzero is the one the solve crate's estimate charges: one more vertex
    /// adds a node (96 bytes), three unknowns (125 each) and, by Euler's formula, one edge,
    /// that is 3 node pairs of 9 nonzeros each.
    #[test]
    fn nonzeros_cost_what_the_system_estimate_charges() {
        use tetfem_assembly::ElementOrder::Tet4;
        let (a, b) = (SystemEstimate::new(1000, 4500, Tet4), SystemEstimate::new(1001, 4500, Tet4));
        assert_eq!(b.matrix_nonzeros - a.matrix_nonzeros, 27);
        assert_eq!(b.bytes - a.bytes, 96 + 3 * 125 + 27 * BYTES_PER_NONZERO);
    }

    /// The mixed estimate's nonzeros bound those of the assembler's mixed pattern, on a box
    /// and on a TetGen mesh, closely (the two-ring of every vertex, where the pattern has
    /// that of the vertices that hold a volume: the boundary ones mostly do not), and cost
    /// several times the displacement estimate.
    #[test]
    fn the_mixed_estimate_counts_the_assemblers_pattern() {
        use std::sync::Arc;
        use tetfem_assembly::{Assembler, ElementOrder, Formulation};
        let bracket = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/meshes/bracket.1.node");
        let meshes = [
            tetfem_mesh::box_mesh([11, 11, 11], 0.1, tetfem_mesh::BoxSplit::Conforming).unwrap(),
            crate::meshfile::read_mesh(&bracket, crate::meshfile::Format::Tetgen).unwrap().mesh,
        ];
        for mesh in &meshes {
            let (v, t) = (mesh.num_vertices() as u64, mesh.num_tets() as u64);
            let system = SystemEstimate::new(v, t, ElementOrder::Tet4);
            let c = tetfem_mesh::memory::vertex_couplings(mesh);
            let (nonzeros, bytes) = nodal_volume_estimate(&system, v, t, &c);
            let rubber =
                tetfem_material::NeoHookean::new(tetfem_material::Lame::from_youngs_poisson(1e6, 0.49).unwrap());
            let asm = Assembler::new(mesh, Arc::new(rubber)).with_formulation(Formulation::Mixed).unwrap();
            let assembled = asm.new_stiffness().as_csmat().nnz() as u64;
            eprintln!("{v} vertices: estimate {nonzeros}, pattern {assembled}");
            assert!(
                nonzeros >= assembled && nonzeros < assembled + assembled / 4,
                "{v} vertices: {nonzeros} vs {assembled}"
            );
            assert!(nonzeros > 3 * system.matrix_nonzeros, "{nonzeros} vs {}", system.matrix_nonzeros);
            assert!(bytes > 3 * system.bytes, "{bytes} vs {}", system.bytes);
        }
    }

    #[test]
    fn proc_fields_are_read_by_name() {
        let meminfo = "MemTotal:       24683588 kB\nMemFree:  1 kB\nMemAvailable:   23388068 kB\n";
        assert_eq!(field(meminfo, "MemAvailable:"), Some(23_388_068));
        assert_eq!(
            field("inactive_file 86016\ntotal_inactive_file 10946818048\n", "total_inactive_file"),
            Some(10_946_818_048)
        );
        assert_eq!(field(meminfo, "SwapFree:"), None);
    }
}
