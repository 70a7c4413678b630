use std::path::{Path, PathBuf};
use tetfem_io::{write_atomic, IoError, OutputSet, LOCK_FILE};

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("tetfem-io-set-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// The folder's entries and the contents of its files, one level down, sorted; hidden
/// entries other than `LOCK_FILE` included, so that leftovers show.
fn listing(dir: &Path) -> Vec<(String, String)> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir(dir).unwrap() {
        let entry = entry.unwrap();
        let name = entry.file_name().to_string_lossy().into_owned();
        if name == LOCK_FILE {
            continue;
        }
        if entry.file_type().unwrap().is_dir() {
            for inner in listing(&entry.path()) {
                out.push((format!("{name}/{}", inner.0), inner.1));
            }
        } else {
            out.push((name, std::fs::read_to_string(entry.path()).unwrap()));
        }
    }
    out.sort();
    out
}

fn pairs(items: &[(&str, &str)]) -> Vec<(String, String)> {
    items.iter().map(|(a, b)| (a.to_string(), b.to_string())).collect()
}

fn put(dir: &Path, name: &str, text: &str) {
    let path = dir.join(name);
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    std::fs::write(path, text).unwrap();
}

fn is_result(name: &str) -> bool {
    name.ends_with(".json") || name == "linear" || name == "nonlinear"
}

/// The folder after one run that wrote `files` (name, text) and committed.
fn run(dir: &Path, files: &[(&str, &str)]) {
    let set = OutputSet::begin(dir).unwrap();
    for (name, text) in files {
        let path = set.staging().join(name);
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        write_atomic(&path, |w| w.write_all(text.as_bytes())).unwrap();
    }
    set.commit(is_result).unwrap();
}

#[test]
fn a_commit_replaces_the_previous_set_and_nothing_else() {
    let dir = temp_dir("commit");
    put(&dir, "notes.txt", "the user's");
    put(&dir, "bracket/summary.json", "another run's folder");
    run(&dir, &[("linear/a.vtu", "1"), ("nonlinear/a.vtu", "1"), ("summary.unconverged.json", "1")]);
    run(&dir, &[("result.vtu", "2"), ("summary.json", "2")]);
    // The old set's folders and its unconverged summary are gone; the rest is untouched.
    assert_eq!(
        listing(&dir),
        pairs(&[
            ("bracket/summary.json", "another run's folder"),
            ("notes.txt", "the user's"),
            ("result.vtu", "2"),
            ("summary.json", "2")
        ])
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_set_dropped_before_its_commit_changes_nothing() {
    let dir = temp_dir("drop");
    run(&dir, &[("summary.json", "old")]);
    let set = OutputSet::begin(&dir).unwrap();
    write_atomic(set.staging().join("summary.json"), |w| w.write_all(b"half")).unwrap();
    drop(set);
    assert_eq!(listing(&dir), pairs(&[("summary.json", "old")]));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_second_set_in_a_held_folder_is_refused_with_the_holders_pid() {
    let dir = temp_dir("lock");
    let set = OutputSet::begin(&dir).unwrap();
    let err = OutputSet::begin(&dir).unwrap_err();
    let pid = std::process::id();
    assert!(matches!(&err, IoError::Locked { pid: Some(p), .. } if *p == pid), "{err:?}");
    let text = err.to_string();
    assert!(text.contains(&format!("another tetfem (process {pid})")), "{text}");
    assert!(text.starts_with(&format!("{}: ", dir.display())), "{text}");
    drop(set);
    // Released with its holder, and a set dropped before its commit removes the folder and
    // lock file it made.
    assert!(!dir.exists());
    let again = OutputSet::begin(&dir).unwrap();
    assert!(dir.join(tetfem_io::LOCK_FILE).exists());
    drop(again);
    assert!(!dir.exists());
}

#[cfg(unix)]
#[test]
fn a_link_at_the_lock_file_is_refused_not_followed() {
    let dir = temp_dir("lock-link");
    std::fs::create_dir_all(&dir).unwrap();
    let victim = dir.join("victim.txt");
    std::fs::write(&victim, "precious").unwrap();
    std::os::unix::fs::symlink(&victim, dir.join(LOCK_FILE)).unwrap();
    let err = OutputSet::begin(&dir).unwrap_err().to_string();
    assert!(err.contains("is a symbolic link"), "{err}");
    assert_eq!(std::fs::read_to_string(&victim).unwrap(), "precious");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// What a process killed before its commit leaves: a staging folder without a commit file.
/// The next set deletes it (and stale temporaries), keeping the old set.
#[test]
fn an_incomplete_staging_folder_is_deleted_by_the_next_run() {
    let dir = temp_dir("incomplete");
    run(&dir, &[("summary.json", "old")]);
    put(&dir, ".tetfem-staging-Killed000001/linear/a.vtu", "half");
    put(&dir, &format!(".summary.json.tmp-{}-x", crate::atomic::dead_pid()), "half");
    let set = OutputSet::begin(&dir).unwrap();
    assert_eq!(listing(&dir), pairs(&[("summary.json", "old")]));
    drop(set);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// What a process killed during its swap leaves, at each point of it: the next set
/// finishes the swap from the commit file, so the folder holds the complete new set.
#[test]
fn an_interrupted_swap_is_finished_by_the_next_run() {
    let commit = "tetfem output set 1\ninstall linear\ninstall summary.json\nremove summary.unconverged.json\n";
    let old = [("linear/a.vtu", "old"), ("summary.unconverged.json", "old")];
    let new = [("linear/a.vtu", "new"), ("summary.json", "new")];
    // (entries moved aside, entries moved in) when the process died.
    let points: [(&[&str], &[&str]); 4] = [
        (&[], &[]),
        (&["summary.unconverged.json"], &[]),
        (&["summary.unconverged.json", "linear"], &["linear"]),
        (&["summary.unconverged.json", "linear"], &["linear", "summary.json"]),
    ];
    for (k, (aside, moved_in)) in points.iter().enumerate() {
        let dir = temp_dir(&format!("swap{k}"));
        for (name, text) in old {
            put(&dir, name, text);
        }
        let staging = dir.join(".tetfem-staging-Killed000002");
        let previous = dir.join(".tetfem-previous-Killed000002");
        for (name, text) in new {
            put(&staging, name, text);
        }
        put(&staging, ".tetfem-commit", commit);
        std::fs::create_dir(&previous).unwrap();
        for name in *aside {
            std::fs::rename(dir.join(name), previous.join(name)).unwrap();
        }
        for name in *moved_in {
            std::fs::rename(staging.join(name), dir.join(name)).unwrap();
        }
        drop(OutputSet::begin(&dir).unwrap());
        assert_eq!(listing(&dir), pairs(&new), "killed after {aside:?} aside and {moved_in:?} in");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
