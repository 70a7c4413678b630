//! Files replaced whole: readers see the old contents or the complete new ones, and a link
//! planted at a temporary name is never followed.

use crate::IoError;
use std::ffi::{OsStr, OsString};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use tempfile::NamedTempFile;

/// Random characters in a temporary name: enough that nobody can guess one in advance.
const RANDOM_LEN: usize = 12;

/// Writes a file so that readers see either the old contents or the complete new ones.
///
/// `f` writes through a buffered writer into a new temporary sibling of `path` (named
/// `.<name>.tmp-<pid>-<random>`, in the same directory so that the final rename cannot
/// cross file systems). The temporary is created with `O_CREAT | O_EXCL`, so a file or a
/// symbolic link someone planted at that name makes the creation fail and another random
/// name is tried: nothing is ever written through a link. The data are then flushed and
/// synced to disk, and the temporary file is renamed over `path` (a link at `path` itself
/// is replaced, not followed). If `f` or any step fails (or `f` panics), the temporary file
/// is removed and `path` is left untouched. Temporaries for `path` that a killed process
/// left behind are removed first (see [`remove_stale_temporaries`]).
///
/// ```
/// use tetfem_io::write_atomic;
/// use std::io::Write;
/// let path = std::env::temp_dir().join(format!("tetfem-io-doc-atomic-{}.txt", std::process::id()));
/// write_atomic(&path, |w| writeln!(w, "hello")).unwrap();
/// assert_eq!(std::fs::read_to_string(&path).unwrap(), "hello\n");
/// std::fs::remove_file(&path).unwrap();
/// ```
///
/// # Errors
/// [`IoError::Io`] naming `path` if `path` has no file name, or if creating, writing,
/// syncing or renaming fails, including errors returned by `f`.
pub fn write_atomic(
    path: impl AsRef<Path>,
    f: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> Result<(), IoError> {
    let mut files = AtomicFiles::new();
    files.write(path, f)?;
    files.commit()
}

/// Several files replaced together: each is written completely to its own temporary (as
/// [`write_atomic`] does), and only when every one is written and synced are they renamed
/// into place. If a rename fails, the files already renamed are put back as they were
/// (from hard links to the old files kept until the end), so a failure leaves all the old
/// files or none of them. Dropping it before [`commit`](Self::commit) removes the
/// temporaries and changes nothing.
///
/// A process killed between the renames (microseconds) leaves the files renamed so far new
/// and the rest old; on file systems without hard links a failed rename cannot be undone.
///
/// ```
/// use tetfem_io::AtomicFiles;
/// use std::io::Write;
/// let dir = std::env::temp_dir().join(format!("tetfem-io-doc-files-{}", std::process::id()));
/// std::fs::create_dir_all(&dir).unwrap();
/// let mut files = AtomicFiles::new();
/// files.write(dir.join("a.node"), |w| writeln!(w, "nodes")).unwrap();
/// files.write(dir.join("a.ele"), |w| writeln!(w, "elements")).unwrap();
/// assert!(!dir.join("a.node").exists(), "nothing is in place before the commit");
/// files.commit().unwrap();
/// assert_eq!(std::fs::read_to_string(dir.join("a.ele")).unwrap(), "elements\n");
/// std::fs::remove_dir_all(&dir).unwrap();
/// ```
#[derive(Debug, Default)]
pub struct AtomicFiles {
    pending: Vec<(PathBuf, NamedTempFile)>,
}

impl AtomicFiles {
    /// No files yet.
    pub fn new() -> Self {
        AtomicFiles::default()
    }

    /// Writes the new contents of `path` with `f` into a temporary next to it and syncs it;
    /// `path` itself changes only at [`commit`](Self::commit).
    ///
    /// # Errors
    /// [`IoError::Io`] naming `path` if it has no file name, or if creating, writing or
    /// syncing the temporary fails, including errors returned by `f`.
    pub fn write(
        &mut self,
        path: impl AsRef<Path>,
        f: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
    ) -> Result<(), IoError> {
        let path = path.as_ref();
        let tmp = write_temporary(path, f).map_err(|e| IoError::io(path, e))?;
        self.pending.push((path.to_path_buf(), tmp));
        Ok(())
    }

    /// Renames every temporary over its file, in the order written.
    ///
    /// # Errors
    /// [`IoError::Io`] naming the file whose rename failed; the files renamed before it
    /// are restored first.
    pub fn commit(mut self) -> Result<(), IoError> {
        let pending = std::mem::take(&mut self.pending);
        let several = pending.len() > 1;
        // Each renamed target with what stood there before.
        let mut done: Vec<(PathBuf, Old)> = Vec::new();
        for (path, tmp) in pending {
            let old = if several { keep_old(&path) } else { Old::Lost };
            if let Err(e) = tmp.persist(&path) {
                for (path, old) in done.into_iter().rev() {
                    // Undoing is best effort: the error worth reporting is the first one.
                    match old {
                        Old::Kept(link) => {
                            let _ = std::fs::rename(link.path(), &path);
                        }
                        Old::Absent => {
                            let _ = std::fs::remove_file(&path);
                        }
                        Old::Lost => {}
                    }
                }
                return Err(IoError::io(&path, e.error));
            }
            done.push((path, old));
        }
        for (path, _old) in &done {
            sync_parent(path);
        }
        // Dropping the links to the old contents deletes them.
        Ok(())
    }
}

/// The parent directory of `path` as a path that can be opened ("." for a bare name).
fn parent_dir(path: &Path) -> &Path {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

/// `.<name>.tmp-<pid>-`: the start of every temporary name for `name`, so that a later
/// process can tell whose temporary it is.
fn temporary_prefix(name: &OsStr) -> OsString {
    let mut prefix = OsString::from(".");
    prefix.push(name);
    prefix.push(format!(".tmp-{}-", std::process::id()));
    prefix
}

/// A new temporary next to `path` (`O_CREAT | O_EXCL`, a fresh random name, the
/// permissions an ordinary `File::create` gives), locked while this process writes it.
fn new_temporary(path: &Path) -> std::io::Result<NamedTempFile> {
    let name = path
        .file_name()
        .ok_or_else(|| std::io::Error::new(std::io::ErrorKind::InvalidInput, "the path does not name a file"))?;
    let dir = parent_dir(path);
    remove_stale_temporaries(dir, Some(name));
    let prefix = temporary_prefix(name);
    let mut builder = tempfile::Builder::new();
    builder.prefix(&prefix).rand_bytes(RANDOM_LEN);
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        // Masked by the umask as File::create is: results stay readable by others as before.
        builder.permissions(std::fs::Permissions::from_mode(0o666));
    }
    let tmp = builder.tempfile_in(dir)?;
    #[cfg(unix)]
    {
        // Held until the file is closed: a live writer's temporary is never taken for stale.
        rustix::fs::flock(tmp.as_file(), rustix::fs::FlockOperation::NonBlockingLockExclusive)?;
    }
    Ok(tmp)
}

fn write_temporary(
    path: &Path,
    f: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> std::io::Result<NamedTempFile> {
    let mut tmp = new_temporary(path)?;
    {
        // Large writes: the kernel's cost per call, not per byte, is what 8 KiB ones pay.
        let mut writer = BufWriter::with_capacity(1 << 20, tmp.as_file_mut());
        f(&mut writer)?;
        writer.flush()?;
    }
    tmp.as_file().sync_all()?;
    Ok(tmp)
}

/// What stood at a target before its rename, to put back if a later rename fails.
#[derive(Debug)]
enum Old {
    /// Nothing, or something other than a file: undoing removes the new file.
    Absent,
    /// A hard link to the old file under a temporary name, removed when dropped.
    Kept(NamedTempFile<()>),
    /// A file that could not be linked (a file system without hard links): the new file stays.
    Lost,
}

fn keep_old(path: &Path) -> Old {
    match std::fs::symlink_metadata(path) {
        Ok(m) if m.is_file() => {}
        _ => return Old::Absent,
    }
    let name = path.file_name().unwrap_or_default();
    let prefix = temporary_prefix(name);
    let mut builder = tempfile::Builder::new();
    builder.prefix(&prefix).rand_bytes(RANDOM_LEN);
    match builder.make_in(parent_dir(path), |link| std::fs::hard_link(path, link)) {
        Ok(link) => Old::Kept(link),
        // No reason to refuse the write; only its undoing is lost.
        Err(_) => Old::Lost,
    }
}

/// Removes the temporaries in `dir` that a process which no longer runs left behind (a
/// `kill -9` or a power cut mid-write leaves them), only those of target `name` if given.
///
/// A temporary is `.<target>.tmp-<pid>-<anything>`, a regular file. It is taken for stale
/// only if no process `<pid>` exists and no process holds the lock every writer takes on its
/// temporary; a process of another PID namespace in the instant between creating its
/// temporary and locking it is the one case this cannot see. Best effort: what cannot be
/// read or removed is left.
pub fn remove_stale_temporaries(dir: &Path, name: Option<&OsStr>) {
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    for entry in entries.flatten() {
        let file_name = entry.file_name();
        let Some(text) = file_name.to_str() else { continue };
        let Some((target, pid)) = parse_temporary(text) else { continue };
        if name.is_some_and(|n| n.to_str() != Some(target)) {
            continue;
        }
        if entry.file_type().map(|t| t.is_file()).unwrap_or(false) && is_stale(&entry.path(), pid) {
            let _ = std::fs::remove_file(entry.path());
        }
    }
}

/// The target name and the writer's pid of a temporary's name `.<target>.tmp-<pid>-<rest>`.
fn parse_temporary(name: &str) -> Option<(&str, u32)> {
    let rest = name.strip_prefix('.')?;
    let (target, tail) = rest.rsplit_once(".tmp-")?;
    let (pid, _) = tail.split_once('-')?;
    Some((target, pid.parse().ok()?))
}

#[cfg(unix)]
fn is_stale(path: &Path, pid: u32) -> bool {
    if pid == std::process::id() || process_exists(pid) {
        return false;
    }
    use std::os::unix::fs::OpenOptionsExt;
    let Ok(file) =
        std::fs::OpenOptions::new().read(true).custom_flags(rustix::fs::OFlags::NOFOLLOW.bits() as i32).open(path)
    else {
        return false;
    };
    // Closing the file releases the lock taken here.
    rustix::fs::flock(&file, rustix::fs::FlockOperation::NonBlockingLockExclusive).is_ok()
}

#[cfg(not(unix))]
fn is_stale(_path: &Path, _pid: u32) -> bool {
    // Without a way to ask whether the writer lives, leave every temporary alone.
    false
}

/// Whether a process with this pid exists (EPERM: it does, run by someone else).
#[cfg(unix)]
pub(crate) fn process_exists(pid: u32) -> bool {
    let Some(pid) = i32::try_from(pid).ok().and_then(rustix::process::Pid::from_raw) else { return false };
    !matches!(rustix::process::test_kill_process(pid), Err(rustix::io::Errno::SRCH))
}

/// Makes the renames into `path`'s directory durable. Best effort: the new contents are
/// already complete on disk, and some platforms and file systems cannot sync a directory.
pub(crate) fn sync_parent(path: &Path) {
    sync_dir(parent_dir(path));
}

/// Syncs a directory's entries to disk, best effort (see [`sync_parent`]).
pub(crate) fn sync_dir(dir: &Path) {
    #[cfg(unix)]
    if let Ok(d) = File::open(dir) {
        let _ = d.sync_all();
    }
    #[cfg(not(unix))]
    let _ = dir;
}

#[cfg(test)]
mod tests {
    use super::parse_temporary;

    #[test]
    fn temporary_names_give_their_target_and_writer() {
        assert_eq!(parse_temporary(".summary.json.tmp-4242-a1B2c3D4e5F6"), Some(("summary.json", 4242)));
        // The names of earlier versions (a counter instead of random characters) too.
        assert_eq!(parse_temporary(".mesh.ele.tmp-17-0"), Some(("mesh.ele", 17)));
        assert_eq!(parse_temporary(".a.tmp-b.tmp-9-x"), Some(("a.tmp-b", 9)));
        assert_eq!(parse_temporary("summary.json.tmp-4242-x"), None);
        assert_eq!(parse_temporary(".summary.json.tmp-me-x"), None);
        assert_eq!(parse_temporary(".summary.json"), None);
    }
}
