use std::io;
use std::path::{Path, PathBuf};
use tetfem_io::{write_atomic, IoError};

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("tetfem-io-atomic-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn entries(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> =
        std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    names.sort();
    names
}

#[test]
fn replaces_the_target_and_leaves_no_temporary() {
    let dir = temp_dir("ok");
    let target = dir.join("out.txt");
    std::fs::write(&target, "old").unwrap();
    write_atomic(&target, |w| {
        for i in 0..10_000 {
            writeln!(w, "{i}")?;
        }
        Ok(())
    })
    .unwrap();
    assert_eq!(std::fs::read_to_string(&target).unwrap().lines().count(), 10_000);
    assert_eq!(entries(&dir), vec!["out.txt"]);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_failing_writer_keeps_the_old_file() {
    let dir = temp_dir("fail");
    let target = dir.join("out.txt");
    std::fs::write(&target, "old").unwrap();
    let err = write_atomic(&target, |w| {
        w.write_all(b"partial")?;
        Err(io::Error::other("disk on fire"))
    })
    .unwrap_err();
    assert!(matches!(&err, IoError::Io { path, .. } if path == &target));
    assert!(err.to_string().ends_with("out.txt: disk on fire"), "{err}");
    assert_eq!(std::fs::read_to_string(&target).unwrap(), "old");
    assert_eq!(entries(&dir), vec!["out.txt"]);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_panicking_writer_leaves_no_temporary() {
    let dir = temp_dir("panic");
    let target = dir.join("out.txt");
    let result = std::panic::catch_unwind(|| {
        let _ = write_atomic(&target, |w| {
            w.write_all(b"partial")?;
            panic!("writer bug");
        });
    });
    assert!(result.is_err());
    assert!(entries(&dir).is_empty());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn unusable_paths_are_errors() {
    assert!(write_atomic(Path::new("/"), |_| Ok(())).is_err());
    let dir = temp_dir("missing");
    let err = write_atomic(dir.join("no/such/dir/out.txt"), |_| Ok(())).unwrap_err();
    assert!(matches!(err, IoError::Io { .. }));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A dead process's pid: a child that has been waited for (the kernel does not hand its pid
/// out again at once).
pub fn dead_pid() -> u32 {
    let mut child = std::process::Command::new("true").spawn().unwrap();
    let pid = child.id();
    child.wait().unwrap();
    pid
}

#[cfg(unix)]
#[test]
fn links_planted_at_temporary_names_are_never_followed() {
    let dir = temp_dir("links");
    let victim = dir.join("victim.txt");
    std::fs::write(&victim, "precious").unwrap();
    let target = dir.join("out.txt");
    // The names earlier versions used (pid and a counter), and a link at the target itself.
    for n in 0..4 {
        std::os::unix::fs::symlink(&victim, dir.join(format!(".out.txt.tmp-{}-{n}", std::process::id()))).unwrap();
    }
    std::os::unix::fs::symlink(&victim, &target).unwrap();
    write_atomic(&target, |w| w.write_all(b"result")).unwrap();
    assert_eq!(std::fs::read_to_string(&victim).unwrap(), "precious");
    let meta = std::fs::symlink_metadata(&target).unwrap();
    assert!(meta.file_type().is_file(), "the result replaced the link: {meta:?}");
    assert_eq!(std::fs::read_to_string(&target).unwrap(), "result");
    // Temporary names are random: two writes never use the same one.
    let names: Vec<String> = entries(&dir).into_iter().filter(|n| n.starts_with(".out.txt.tmp-")).collect();
    assert_eq!(names.len(), 4, "only the planted links remain: {names:?}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[cfg(unix)]
#[test]
fn temporaries_of_dead_writers_are_removed_and_live_ones_kept() {
    let dir = temp_dir("stale");
    let target = dir.join("out.txt");
    let dead = format!(".out.txt.tmp-{}-Ab3dE6gH9jK1", dead_pid());
    // pid 1 always runs; its temporary, and a dead writer's of another target, stay.
    let live = ".out.txt.tmp-1-Zx8cV5bN2mQ4".to_string();
    let other = format!(".other.txt.tmp-{}-Ab3dE6gH9jK1", dead_pid());
    for name in [&dead, &live, &other] {
        std::fs::write(dir.join(name), vec![0u8; 4096]).unwrap();
    }
    write_atomic(&target, |w| w.write_all(b"new")).unwrap();
    assert_eq!(entries(&dir), {
        let mut v = vec![live.clone(), other.clone(), "out.txt".to_string()];
        v.sort();
        v
    });
    // Cleaning the whole folder takes the other target's too.
    tetfem_io::remove_stale_temporaries(&dir, None);
    assert_eq!(entries(&dir), vec![live, "out.txt".to_string()]);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_set_of_files_is_written_whole_or_not_at_all() {
    let dir = temp_dir("files");
    let (node, ele) = (dir.join("b.node"), dir.join("b.ele"));
    std::fs::write(&node, "old node").unwrap();
    std::fs::write(&ele, "old ele").unwrap();

    // The second file fails while it is written: neither is replaced.
    let mut files = tetfem_io::AtomicFiles::new();
    files.write(&node, |w| w.write_all(b"new node")).unwrap();
    let err = files.write(&ele, |_| Err(io::Error::other("disk full"))).unwrap_err();
    assert!(err.to_string().ends_with("b.ele: disk full"), "{err}");
    drop(files);
    assert_eq!(std::fs::read_to_string(&node).unwrap(), "old node");
    assert_eq!(std::fs::read_to_string(&ele).unwrap(), "old ele");
    assert_eq!(entries(&dir), vec!["b.ele", "b.node"]);

    // The second rename fails (a non-empty folder stands at its name): the first is undone.
    let folder = dir.join("c.ele");
    std::fs::create_dir(&folder).unwrap();
    std::fs::write(folder.join("keep"), "x").unwrap();
    let mut files = tetfem_io::AtomicFiles::new();
    files.write(&node, |w| w.write_all(b"new node")).unwrap();
    files.write(&folder, |w| w.write_all(b"new ele")).unwrap();
    let err = files.commit().unwrap_err();
    assert!(matches!(&err, IoError::Io { path, .. } if path == &folder), "{err}");
    assert_eq!(std::fs::read_to_string(&node).unwrap(), "old node");
    assert_eq!(entries(&dir), vec!["b.ele", "b.node", "c.ele"]);

    let mut files = tetfem_io::AtomicFiles::new();
    files.write(&node, |w| w.write_all(b"new node")).unwrap();
    files.write(&ele, |w| w.write_all(b"new ele")).unwrap();
    files.commit().unwrap();
    assert_eq!(std::fs::read_to_string(&node).unwrap(), "new node");
    assert_eq!(std::fs::read_to_string(&ele).unwrap(), "new ele");
    assert_eq!(entries(&dir), vec!["b.ele", "b.node", "c.ele"]);
    std::fs::remove_dir_all(&dir).unwrap();
}
