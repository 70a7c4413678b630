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
use tetfem_solve::memory::{human_bytes, MemoryGuard};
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
