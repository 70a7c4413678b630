//! A run's result files replaced as one set, under a lock on their folder.

use crate::atomic::{remove_stale_temporaries, sync_dir};
use crate::IoError;
use std::ffi::OsString;
use std::fs::File;
use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use tempfile::TempDir;

/// The lock file every [`OutputSet`] holds in its folder; it stays there between runs.
pub const LOCK_FILE: &str = ".tetfem-lock";
/// The start of a staging folder's name: `.tetfem-staging-<random>`.
const STAGING_PREFIX: &str = ".tetfem-staging-";
/// The start of the folder that holds the previous set during the swap:
/// `.tetfem-previous-<the staging folder's random part>`.
const PREVIOUS_PREFIX: &str = ".tetfem-previous-";
/// The list of a staged set's entries, written once the set is complete: its presence says
/// the swap has begun and may be finished by the next process that takes the lock.
const COMMIT_FILE: &str = ".tetfem-commit";
/// First line of the commit file.
const COMMIT_HEADER: &str = "tetfem output set 1";

/// The results of one run, written into a private staging folder inside the output folder
/// and swapped in as one set, so that the folder holds either the complete previous set or
/// the complete new one.
///
/// [`begin`](Self::begin) creates the output folder if needed, takes an exclusive lock on
/// it (the file [`LOCK_FILE`], `flock`ed, holding the pid: a second process fails at once
/// with [`IoError::Locked`] naming that pid; the kernel releases the lock when its holder
/// dies, however it dies), finishes or removes what killed runs left (see below), and makes
/// an empty staging folder `.tetfem-staging-<random>` (`mkdir` of a fresh random name, so
/// never a planted link). The run writes everything into [`staging`](Self::staging).
/// [`commit`](Self::commit) then syncs the set, writes the list of its entries, moves the
/// entries it replaces into `.tetfem-previous-<random>`, renames the new entries into the
/// folder and deletes the previous ones. Dropping the set without committing it (an error,
/// a panic) deletes the staging folder and leaves the folder as it was.
///
/// Entries of the folder that the set neither contains nor replaces (other runs' folders,
/// the user's files) are never touched. Linux cannot rename a folder over a non-empty one,
/// so the swap is one rename per entry: a process killed during it (a few renames, well
/// under a millisecond) leaves a mix for that instant, and the next `begin` on the folder
/// finishes the swap from the list, so what stays is the new set. A process killed before
/// the swap leaves only its staging folder, which the next `begin` deletes: the old set
/// stays. Any staging folder found while holding the lock is one whose owner is gone.
///
/// ```
/// use tetfem_io::{write_atomic, OutputSet};
/// let out = std::env::temp_dir().join(format!("tetfem-io-doc-set-{}", std::process::id()));
/// let set = OutputSet::begin(&out)?;
/// // A second run into the same folder is refused while this one holds it.
/// assert!(OutputSet::begin(&out).unwrap_err().to_string().contains(&std::process::id().to_string()));
/// write_atomic(set.staging().join("summary.json"), |w| w.write_all(b"{}\n"))?;
/// assert!(!out.join("summary.json").exists(), "nothing is in place before the commit");
/// set.commit(|name| name == "summary.json")?;
/// assert_eq!(std::fs::read_to_string(out.join("summary.json"))?, "{}\n");
/// # std::fs::remove_dir_all(&out)?;
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Debug)]
pub struct OutputSet {
    // Dropped before the lock, so an uncommitted staging folder is deleted (by TempDir,
    // which removes links inside, never following them) while the folder is still held.
    staging: Option<TempDir>,
    target: PathBuf,
    /// The folders [`begin`](Self::begin) created, deepest first: a run that ends without
    /// committing removes them again (and the lock file, if it made it), so a refused run
    /// leaves nothing behind.
    created: Vec<PathBuf>,
    _lock: FolderLock,
}

impl Drop for OutputSet {
    fn drop(&mut self) {
        let Some(staging) = self.staging.take() else {
            return;
        };
        drop(staging);
        if self._lock.created {
            // Unlinked while still held: a process that opens the name afterwards makes a
            // lock file of its own, which serves as well.
            let _ = std::fs::remove_file(self.target.join(LOCK_FILE));
        }
        for dir in &self.created {
            // Only empty folders go; one that something else wrote into stays.
            if std::fs::remove_dir(dir).is_err() {
                break;
            }
        }
    }
}

impl OutputSet {
    /// Locks `target` (creating it and its parents), repairs what interrupted runs left in
    /// it, and makes a fresh staging folder in it.
    ///
    /// # Errors
    /// [`IoError::Locked`] if another process holds the folder; [`IoError::Io`] naming the
    /// path if the folder, its lock file or the staging folder cannot be made, if the lock
    /// file is a symbolic link, or if an interrupted swap cannot be finished.
    pub fn begin(target: impl AsRef<Path>) -> Result<OutputSet, IoError> {
        let target = target.as_ref().to_path_buf();
        let created: Vec<PathBuf> = target
            .ancestors()
            .take_while(|a| !a.as_os_str().is_empty() && !a.exists())
            .map(Path::to_path_buf)
            .collect();
        std::fs::create_dir_all(&target).map_err(|e| IoError::io(&target, e))?;
        let lock = match FolderLock::acquire(&target) {
            Ok(lock) => lock,
            Err(e) => {
                for dir in &created {
                    if std::fs::remove_dir(dir).is_err() {
                        break;
                    }
                }
                return Err(e);
            }
        };
        recover(&target)?;
        let staging = tempfile::Builder::new()
            .prefix(STAGING_PREFIX)
            .rand_bytes(12)
            .tempdir_in(&target)
            .map_err(|e| IoError::io(&target, e))?;
        Ok(OutputSet { staging: Some(staging), target, created, _lock: lock })
    }

    /// The folder to write the new set into; its entries become the output folder's at
    /// [`commit`](Self::commit).
    pub fn staging(&self) -> &Path {
        self.staging.as_ref().expect("present until commit").path()
    }

    /// The output folder.
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// Swaps the staged set in. The output folder's entries named like the staged ones are
    /// replaced, and those for which `replaces(name)` is true are removed (the previous
    /// set's files that the new set does not have, e.g. `summary.unconverged.json` after a
    /// converged run); no other entry is touched.
    ///
    /// # Errors
    /// [`IoError::Io`] naming the entry that could not be synced, listed or renamed. If the
    /// swap itself fails midway, the next [`begin`](Self::begin) on the folder finishes it.
    pub fn commit(mut self, replaces: impl Fn(&str) -> bool) -> Result<(), IoError> {
        let staging = self.staging.take().expect("present until commit");
        let plan = {
            let install = names(staging.path())?;
            let mut remove: Vec<String> = names(&self.target)?
                .into_iter()
                .filter(|n| !n.starts_with(".tetfem-") && replaces(n) && !install.contains(n))
                .collect();
            remove.sort();
            Plan { install, remove }
        };
        sync_tree(staging.path()).map_err(|(path, e)| IoError::io(&path, e))?;
        crate::write_atomic(staging.path().join(COMMIT_FILE), |w| w.write_all(plan.to_text().as_bytes()))?;
        // From here on the swap is recorded: should this process die, the next one to take
        // the lock finishes it, so the staging folder must outlive an error too.
        let staging = staging.keep();
        swap(&self.target, &staging, &plan)
    }
}

/// What a commit does: the staged entries to move in, and the other entries to remove.
#[derive(Debug, PartialEq)]
struct Plan {
    install: Vec<String>,
    remove: Vec<String>,
}

impl Plan {
    fn to_text(&self) -> String {
        let mut text = format!("{COMMIT_HEADER}\n");
        for n in &self.install {
            text.push_str(&format!("install {n}\n"));
        }
        for n in &self.remove {
            text.push_str(&format!("remove {n}\n"));
        }
        text
    }

    /// The plan written by [`to_text`](Self::to_text); None for anything else (a commit file
    /// cut short cannot exist: it is written whole or not at all).
    fn parse(text: &str) -> Option<Plan> {
        let mut lines = text.lines();
        if lines.next()? != COMMIT_HEADER {
            return None;
        }
        let mut plan = Plan { install: Vec::new(), remove: Vec::new() };
        for line in lines {
            match line.split_once(' ')? {
                ("install", n) if valid_name(n) => plan.install.push(n.to_string()),
                ("remove", n) if valid_name(n) => plan.remove.push(n.to_string()),
                _ => return None,
            }
        }
        Some(plan)
    }
}

/// A single path component (a commit file never names anything outside its folder).
fn valid_name(name: &str) -> bool {
    !name.is_empty() && name != "." && name != ".." && !name.contains('/') && !name.contains('\0')
}

/// The names in `dir` that a plan can hold (UTF-8, one line), without the commit file.
fn names(dir: &Path) -> Result<Vec<String>, IoError> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(|e| IoError::io(dir, e))? {
        let entry = entry.map_err(|e| IoError::io(dir, e))?;
        let Ok(name) = entry.file_name().into_string() else { continue };
        if name != COMMIT_FILE && !name.contains('\n') && valid_name(&name) {
            out.push(name);
        }
    }
    out.sort();
    Ok(out)
}

/// Syncs every folder of a tree (the files were synced as they were written), so the
/// entries exist on disk before the swap is recorded.
fn sync_tree(dir: &Path) -> Result<(), (PathBuf, std::io::Error)> {
    for entry in std::fs::read_dir(dir).map_err(|e| (dir.to_path_buf(), e))? {
        let entry = entry.map_err(|e| (dir.to_path_buf(), e))?;
        if entry.file_type().map_err(|e| (entry.path(), e))?.is_dir() {
            sync_tree(&entry.path())?;
        }
    }
    sync_dir(dir);
    Ok(())
}

/// The random part of a staging folder's name, which its previous-set folder shares.
fn previous_of(staging: &Path) -> Option<OsString> {
    let name = staging.file_name()?.to_str()?;
    Some(format!("{PREVIOUS_PREFIX}{}", name.strip_prefix(STAGING_PREFIX)?).into())
}

/// Carries out `plan` from `staging` into `target`. Idempotent: run again after an
/// interruption at any point, it ends in the same state.
fn swap(target: &Path, staging: &Path, plan: &Plan) -> Result<(), IoError> {
    let previous = target.join(previous_of(staging).expect("a staging folder's name"));
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |e| IoError::io(&path, e)
    };
    // A real folder there is this swap's own, from an interrupted attempt; anything else
    // (a planted link) is removed, not followed.
    if !std::fs::symlink_metadata(&previous).map(|m| m.is_dir()).unwrap_or(false) {
        if exists(&previous) {
            std::fs::remove_file(&previous).map_err(io(&previous))?;
        }
        std::fs::create_dir(&previous).map_err(io(&previous))?;
    }
    // The previous set first goes aside, so each new entry is renamed to a free name (a
    // folder cannot be renamed over a non-empty one).
    for name in &plan.remove {
        move_aside(&target.join(name), &previous.join(name))?;
    }
    for name in &plan.install {
        let new = staging.join(name);
        if exists(&new) {
            // Not yet moved in: what stands in the folder under this name is the old entry.
            move_aside(&target.join(name), &previous.join(name))?;
            std::fs::rename(&new, target.join(name)).map_err(io(&new))?;
        }
    }
    sync_dir(target);
    std::fs::remove_dir_all(&previous).map_err(io(&previous))?;
    std::fs::remove_dir_all(staging).map_err(io(staging))?;
    sync_dir(target);
    Ok(())
}

/// Whether anything, a dangling link included, is at `path`.
fn exists(path: &Path) -> bool {
    std::fs::symlink_metadata(path).is_ok()
}

/// Renames `from` (if present) to `to`, replacing whatever an earlier interrupted attempt
/// left at `to`.
fn move_aside(from: &Path, to: &Path) -> Result<(), IoError> {
    if !exists(from) {
        return Ok(());
    }
    if exists(to) {
        remove_any(to).map_err(|e| IoError::io(to, e))?;
    }
    std::fs::rename(from, to).map_err(|e| IoError::io(from, e))
}

fn remove_any(path: &Path) -> std::io::Result<()> {
    if std::fs::symlink_metadata(path)?.is_dir() {
        std::fs::remove_dir_all(path)
    } else {
        std::fs::remove_file(path)
    }
}

/// With the folder's lock held, every staging folder in it belongs to a process that is
/// gone: finishes the swaps that were recorded, deletes the sets that were not complete,
/// the previous sets of finished swaps and stale temporaries.
fn recover(target: &Path) -> Result<(), IoError> {
    let (mut staged, mut previous) = (Vec::new(), Vec::new());
    for entry in std::fs::read_dir(target).map_err(|e| IoError::io(target, e))?.flatten() {
        // Only real folders: something at a name like ours that is not one, no run made.
        if !entry.file_type().map(|t| t.is_dir()).unwrap_or(false) {
            continue;
        }
        let name = entry.file_name();
        match name.to_str() {
            Some(n) if n.starts_with(STAGING_PREFIX) => staged.push(entry.path()),
            Some(n) if n.starts_with(PREVIOUS_PREFIX) => previous.push(entry.path()),
            _ => {}
        }
    }
    staged.sort();
    for path in &staged {
        match read_plan(&path.join(COMMIT_FILE)) {
            Some(plan) => swap(target, path, &plan)?,
            None => std::fs::remove_dir_all(path).map_err(|e| IoError::io(path, e))?,
        }
    }
    for path in &previous {
        // Its swap was finished above, or before its process died.
        if exists(path) {
            std::fs::remove_dir_all(path).map_err(|e| IoError::io(path, e))?;
        }
    }
    remove_stale_temporaries(target, None);
    Ok(())
}

fn read_plan(path: &Path) -> Option<Plan> {
    let mut text = String::new();
    File::open(path).ok()?.read_to_string(&mut text).ok()?;
    Plan::parse(&text)
}

/// An exclusive advisory lock on a folder, released when dropped or when the process dies.
#[derive(Debug)]
struct FolderLock {
    _file: File,
    /// Whether this process created the lock file (it did not exist before).
    created: bool,
}

impl FolderLock {
    #[cfg(unix)]
    fn acquire(dir: &Path) -> Result<FolderLock, IoError> {
        use rustix::fs::{flock, FlockOperation, OFlags};
        use std::os::unix::fs::OpenOptionsExt;
        let path = dir.join(LOCK_FILE);
        let created = path.symlink_metadata().is_err();
        let mut file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .mode(0o644)
            .custom_flags(OFlags::NOFOLLOW.bits() as i32)
            .open(&path)
            .map_err(|e| {
                if e.raw_os_error() == Some(rustix::io::Errno::LOOP.raw_os_error()) {
                    IoError::io(
                        &path,
                        std::io::Error::other("is a symbolic link; tetfem does not follow links here: remove it"),
                    )
                } else {
                    IoError::io(&path, e)
                }
            })?;
        match flock(&file, FlockOperation::NonBlockingLockExclusive) {
            Ok(()) => {}
            Err(rustix::io::Errno::WOULDBLOCK) => {
                let mut text = String::new();
                let _ = file.read_to_string(&mut text);
                return Err(IoError::Locked { dir: dir.to_path_buf(), pid: text.trim().parse().ok() });
            }
            Err(e) => return Err(IoError::io(&path, e.into())),
        }
        // The pid is for the message another process gives; the lock itself is the flock.
        file.set_len(0).map_err(|e| IoError::io(&path, e))?;
        writeln!(file, "{}", std::process::id()).map_err(|e| IoError::io(&path, e))?;
        Ok(FolderLock { _file: file, created })
    }

    #[cfg(not(unix))]
    fn acquire(dir: &Path) -> Result<FolderLock, IoError> {
        // No advisory locks here: the file only says who wrote last.
        let path = dir.join(LOCK_FILE);
        let created = path.symlink_metadata().is_err();
        let mut file = File::create(&path).map_err(|e| IoError::io(&path, e))?;
        writeln!(file, "{}", std::process::id()).map_err(|e| IoError::io(&path, e))?;
        Ok(FolderLock { _file: file, created })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_plan_reads_back_and_nothing_else_is_taken_for_one() {
        let plan = Plan { install: vec!["linear".into(), "summary.json".into()], remove: vec!["x.vtu".into()] };
        assert_eq!(Plan::parse(&plan.to_text()), Some(plan));
        assert_eq!(Plan::parse(""), None);
        assert_eq!(Plan::parse("tetfem output set 1\ninstall ../etc\n"), None);
        assert_eq!(Plan::parse("tetfem output set 1\ndelete x\n"), None);
        assert_eq!(Plan::parse("something else\n"), None);
    }
}
