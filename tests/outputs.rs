//! End-to-end tests of what tetfem guarantees about its outputs, with the real binary under
//! hostile conditions: closed pipes, planted links, kills, concurrent runs, a full disk.

use crate::common::{repo, tetfem_in};
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

fn out_dir(name: &str) -> PathBuf {
    let dir = crate::common::out_dir("outputs", name);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn tetfem() -> Command {
    Command::new(env!("CARGO_BIN_EXE_tetfem"))
}

/// A box of 16×6×6 vertices, Neo-Hookean, solved linear and nonlinear into `res/`, the
/// nonlinear load in `load_steps` steps: 40 take about a second, 1 a tenth of that.
fn scene(dir: &Path, name: &str, load_steps: usize, force: f64) -> PathBuf {
    write_scene(dir, name, [16, 6, 6], load_steps, force, true)
}

fn write_scene(dir: &Path, name: &str, vertices: [usize; 3], load_steps: usize, force: f64, vtu: bool) -> PathBuf {
    let text = format!(
        r#"[mesh]
box = {{ vertices = {vertices:?}, spacing = 0.025 }}
[selection.left]
side = "x_min"
[selection.right]
side = "x_max"
[[material]]
model = "neohookean"
youngs = 1e6
poisson = 0.45
[[fix]]
selection = "left"
[[load]]
selection = "right"
node_force = [0, 0, {force}]
[analysis]
model = ["linear", "nonlinear"]
load_steps = {load_steps}
[output]
directory = "res"
vtu = {vtu}
"#
    );
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

/// Runs `tetfem run SCENE` in `dir` to completion.
fn run(dir: &Path, scene: &Path) -> Output {
    tetfem_in(&["run", "--quiet", scene.to_str().unwrap()], dir)
}

/// Every file under `dir` with its bytes, sorted, without the lock file and anything hidden
/// (staging folders, temporaries), which are checked apart.
fn snapshot(dir: &Path) -> Vec<(String, Vec<u8>)> {
    fn walk(dir: &Path, prefix: &str, out: &mut Vec<(String, Vec<u8>)>) {
        for entry in std::fs::read_dir(dir).unwrap() {
            let entry = entry.unwrap();
            let name = entry.file_name().to_string_lossy().into_owned();
            if name.starts_with('.') {
                continue;
            }
            let path = format!("{prefix}{name}");
            if entry.file_type().unwrap().is_dir() {
                walk(&entry.path(), &format!("{path}/"), out);
            } else {
                out.push((path, std::fs::read(entry.path()).unwrap()));
            }
        }
    }
    let mut out = Vec::new();
    walk(dir, "", &mut out);
    out.sort();
    out
}

fn names(snapshot: &[(String, Vec<u8>)]) -> Vec<&str> {
    snapshot.iter().map(|(n, _)| n.as_str()).collect()
}

/// The hidden entries of `dir` other than the lock file.
fn hidden(dir: &Path) -> Vec<String> {
    let mut out: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.') && n != ".tetfem-lock")
        .collect();
    out.sort();
    out
}

/// What a complete run of [`scene`] in one load step leaves in `res/`.
const RESULT_SET: [&str; 9] = [
    "linear/picture.png",
    "linear/picture.svg",
    "linear/result.vtu",
    "linear/surface.stl",
    "nonlinear/picture.png",
    "nonlinear/picture.svg",
    "nonlinear/result.vtu",
    "nonlinear/surface.stl",
    "summary.json",
];

/// What a complete run of [`scene`] in two load steps or more leaves: the load path too.
const RESULT_SET_STEPPED: [&str; 12] = [
    "linear/picture.png",
    "linear/picture.svg",
    "linear/result.vtu",
    "linear/surface.stl",
    "nonlinear/path.csv",
    "nonlinear/path.png",
    "nonlinear/path.svg",
    "nonlinear/picture.png",
    "nonlinear/picture.svg",
    "nonlinear/result.vtu",
    "nonlinear/surface.stl",
    "summary.json",
];

fn load_steps_of(res: &Path) -> u64 {
    let s: serde_json::Value = serde_json::from_slice(&std::fs::read(res.join("summary.json")).unwrap()).unwrap();
    s["inputs"]["analysis"]["load_steps"].as_u64().unwrap()
}

/// Polls (without any bound on how long the wait may take to pass) until `ready` holds,
/// giving up after a minute so that a broken binary fails the test instead of hanging it.
fn wait_until(what: &str, child: &mut Child, mut ready: impl FnMut() -> bool) {
    let start = Instant::now();
    while !ready() {
        if let Some(status) = child.try_wait().unwrap() {
            panic!("tetfem ended ({status}) before {what}");
        }
        assert!(start.elapsed() < Duration::from_secs(60), "still waiting for {what}");
        std::thread::sleep(Duration::from_millis(2));
    }
}

fn signal(child: &Child, sig: libc::c_int) {
    // SAFETY: kill(2) with a child's pid that has not been waited for.
    assert_eq!(unsafe { libc::kill(child.id() as libc::pid_t, sig) }, 0);
}

/// A standard stream whose reader has already gone: every write to it is EPIPE.
fn closed_pipe() -> Stdio {
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    writer.into()
}

/// `tetfem ARGS` in `dir` with stdout and stderr closed pipes; its exit code.
fn with_closed_pipes(dir: &Path, args: &[&str]) -> Option<i32> {
    let status =
        tetfem().args(args).current_dir(dir).stdout(closed_pipe()).stderr(closed_pipe()).status().expect("tetfem runs");
    status.code()
}

/// `tetfem check | head -1` and `tetfem run 2>&1 | head -1` panicked (exit 101) and wrote
/// no results: with both streams closed every command now ends with its own code, and
/// writes its complete results.
#[test]
fn closed_stdout_and_stderr_lose_no_results_and_cause_no_panic() {
    let dir = out_dir("pipes");
    let path = scene(&dir, "scene.toml", 1, -0.5);
    let s = path.to_str().unwrap();
    assert_eq!(with_closed_pipes(&dir, &["check", s]), Some(0));
    assert_eq!(with_closed_pipes(&dir, &["--help"]), Some(0));
    let bracket = repo().join("data/meshes/bracket.1.node");
    assert_eq!(with_closed_pipes(&dir, &["info", bracket.to_str().unwrap()]), Some(0));

    // Not --quiet: progress lines, the Newton table and the final message all hit EPIPE.
    assert_eq!(with_closed_pipes(&dir, &["run", s]), Some(0));
    assert_eq!(names(&snapshot(&dir.join("res"))), RESULT_SET);
    assert_eq!(hidden(&dir.join("res")), Vec::<String>::new());

    // A run that does not converge keeps its own code, 2, and its files.
    let code = with_closed_pipes(
        &dir,
        &["beam", "--vertices", "6", "3", "3", "--model", "neohookean", "--max-iterations", "1", "--out", "beam"],
    );
    assert_eq!(code, Some(2));
    assert!(dir.join("beam/summary.partial.json").is_file());
    assert!(dir.join("beam/deformed.partial.node").is_file());

    assert_eq!(with_closed_pipes(&dir, &["mesh", bracket.to_str().unwrap(), "-o", "b.vtu"]), Some(0));
    let read = tetfem_io::read_vtu(dir.join("b.vtu")).unwrap();
    assert_eq!((read.points.len(), read.tets.len()), (725, 2688));

    // Only stdout closed: stderr shows that nothing panicked.
    let out = tetfem().args(["check", s]).current_dir(&dir).stdout(closed_pipe()).output().unwrap();
    assert_eq!(out.status.code(), Some(0));
    assert_eq!(String::from_utf8_lossy(&out.stderr), "");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Outputs used to be written through `.NAME.tmp-<pid>-<n>`, opened without O_EXCL: a link
/// planted at the name for the next pids made tetfem overwrite the link's target. Links at
/// every such name for the next 100 pids, and at the result names themselves, are left
/// alone: the victim is untouched and the results are regular files.
#[test]
fn links_planted_at_temporary_and_result_names_are_not_followed() {
    let dir = out_dir("links");
    let res = dir.join("res");
    std::fs::create_dir_all(&res).unwrap();
    let victim = dir.join("victim.txt");
    std::fs::write(&victim, "precious").unwrap();
    let next_pid = {
        let mut c = Command::new("true").spawn().unwrap();
        let pid = c.id();
        c.wait().unwrap();
        pid + 1
    };
    // The old names counted writes per process, so a result could get any small number.
    for folder in ["", "linear", "nonlinear"] {
        std::fs::create_dir_all(res.join(folder)).unwrap();
        for pid in next_pid..next_pid + 100 {
            for target in ["summary.json", "result.vtu", "surface.stl", "picture.svg"] {
                for n in 0..8 {
                    let link = res.join(folder).join(format!(".{target}.tmp-{pid}-{n}"));
                    std::os::unix::fs::symlink(&victim, link).unwrap();
                }
            }
        }
    }
    std::os::unix::fs::symlink(&victim, res.join("summary.json")).unwrap();
    let out = run(&dir, &scene(&dir, "scene.toml", 1, -0.5));
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(std::fs::read_to_string(&victim).unwrap(), "precious");
    assert!(std::fs::symlink_metadata(res.join("summary.json")).unwrap().is_file());
    assert_eq!(names(&snapshot(&res)), RESULT_SET);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A run killed while it computes (its linear results staged, Newton under way: the point
/// where `linear/` used to be new and `nonlinear/` old) leaves the previous set exactly as
/// it was; the next run removes what the killed one left and puts its complete set in.
#[test]
fn a_run_killed_mid_way_leaves_the_old_set_whole() {
    let dir = out_dir("kill");
    let res = dir.join("res");
    let out = run(&dir, &scene(&dir, "old.toml", 1, -0.5));
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let old = snapshot(&res);
    assert_eq!(names(&old), RESULT_SET);

    let slow = scene(&dir, "slow.toml", 40, -0.7);
    let mut child = tetfem()
        .args(["run", "--quiet", slow.to_str().unwrap()])
        .current_dir(&dir)
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let linear_staged = || {
        hidden(&res)
            .iter()
            .any(|h| h.starts_with(".tetfem-staging-") && res.join(h).join("linear/picture.svg").exists())
    };
    wait_until("the linear results are staged", &mut child, linear_staged);
    child.kill().unwrap();
    let status = child.wait().unwrap();
    let left = snapshot(&res);
    if status.code().is_none() {
        // Killed before its swap (Newton needs about a second more): the old set, whole.
        assert!(left == old, "killed mid-run: {:?} instead of the old set", names(&left));
        assert!(hidden(&res).iter().any(|h| h.starts_with(".tetfem-staging-")), "{:?}", hidden(&res));
    } else {
        // It finished first after all: then the new set, whole.
        assert_eq!(names(&left), RESULT_SET_STEPPED);
        assert_eq!(load_steps_of(&res), 40);
    }

    let out = run(&dir, &scene(&dir, "next.toml", 2, -0.6));
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(names(&snapshot(&res)), RESULT_SET_STEPPED);
    assert_eq!(load_steps_of(&res), 2);
    assert_eq!(hidden(&res), Vec::<String>::new(), "the killed run's staging folder is gone");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Two runs into one folder used to interleave their files. The second now fails at once,
/// naming the first one's pid, and touches nothing; the first completes its set.
#[test]
fn a_second_run_into_a_held_folder_fails_naming_the_holder() {
    let dir = out_dir("concurrent");
    let res = dir.join("res");
    let slow = scene(&dir, "slow.toml", 40, -0.7);
    let mut first = tetfem()
        .args(["run", "--quiet", slow.to_str().unwrap()])
        .current_dir(&dir)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let pid = first.id().to_string();
    let lock = res.join(".tetfem-lock");
    wait_until("the first run holds the folder", &mut first, || {
        std::fs::read_to_string(&lock).is_ok_and(|t| t.trim() == pid)
    });
    // Stopped while it holds the lock, so the second surely meets it.
    signal(&first, libc::SIGSTOP);
    let before = snapshot(&res);
    let second = run(&dir, &scene(&dir, "fast.toml", 1, -0.5));
    let err = String::from_utf8_lossy(&second.stderr);
    assert_eq!(second.status.code(), Some(1), "{err}");
    assert!(err.contains(&format!("res: another tetfem (process {pid}) is writing its results")), "{err}");
    assert!(snapshot(&res) == before, "the refused run changed the folder");
    signal(&first, libc::SIGCONT);
    let out = first.wait_with_output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(names(&snapshot(&res)), RESULT_SET_STEPPED);
    assert_eq!(load_steps_of(&res), 40);
    assert_eq!(hidden(&res), Vec::<String>::new());
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `tetfem ARGS` in `dir` where no file may grow beyond `limit` bytes (RLIMIT_FSIZE, with
/// SIGXFSZ ignored so the write fails with EFBIG as on a full disk).
fn with_file_size_limit(dir: &Path, args: &[&str], limit: u64) -> Output {
    let mut command = tetfem();
    command.args(args).current_dir(dir);
    // SAFETY: only async-signal-safe calls between fork and exec.
    unsafe {
        command.pre_exec(move || {
            let rl = libc::rlimit { rlim_cur: limit as libc::rlim_t, rlim_max: limit as libc::rlim_t };
            if libc::setrlimit(libc::RLIMIT_FSIZE, &rl) != 0
                || libc::signal(libc::SIGXFSZ, libc::SIG_IGN) == libc::SIG_ERR
            {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
    command.output().expect("tetfem runs")
}

/// A disk that fills up while results are written (here: the load path's plot, about
/// 470 kB for 40 load steps, written after both analyses' pictures and surfaces fit; once
/// a failure that late left `linear/` and `nonlinear/` new beside the old summary) leaves
/// the previous set whole and nothing else.
#[test]
fn a_full_disk_leaves_the_previous_results_whole() {
    let dir = out_dir("full");
    let res = dir.join("res");
    let out = run(&dir, &write_scene(&dir, "old.toml", [8, 3, 3], 1, -0.5, false));
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let old = snapshot(&res);
    assert_eq!(old.len(), 7, "{:?}", names(&old));
    assert!(old.iter().all(|(_, bytes)| bytes.len() < 200_000), "the old set fits under the limit");
    let new = write_scene(&dir, "new.toml", [8, 3, 3], 40, -0.6, false);
    let out = with_file_size_limit(&dir, &["run", "--quiet", new.to_str().unwrap()], 200_000);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("path.png") && err.contains("File too large"), "{err}");
    assert!(snapshot(&res) == old, "the failed run changed the results");
    assert_eq!(hidden(&res), Vec::<String>::new());
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `tetfem mesh -o b.node` that failed writing `.ele` had already replaced `b.node`, next
/// to the old `b.ele`. Now the pair is replaced whole or not at all.
#[test]
fn mesh_to_node_and_ele_replaces_both_or_neither() {
    let dir = out_dir("mesh-pair");
    let small = repo().join("data/meshes/tetgen/frame.1.node");
    let big = repo().join("data/meshes/bracket.1.node");
    let out = tetfem_in(&["mesh", small.to_str().unwrap(), "-o", "b.node", "--quiet"], &dir);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let old = snapshot(&dir);
    assert_eq!(names(&old), ["b.ele", "b.node"]);
    // The bracket's .node (10 kB) fits in 20 kB, its .ele (54 kB) does not.
    let out = with_file_size_limit(&dir, &["mesh", big.to_str().unwrap(), "-o", "b.node", "--quiet"], 20_000);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("b.ele") && err.contains("File too large"), "{err}");
    assert!(snapshot(&dir) == old, "a failed mesh command changed b.node or b.ele");
    assert_eq!(hidden(&dir), Vec::<String>::new());

    let out = tetfem_in(&["mesh", big.to_str().unwrap(), "-o", "b.node", "--quiet"], &dir);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let read = tetfem_io::read_tetgen_base(dir.join("b.node")).unwrap();
    assert_eq!((read.mesh.num_vertices(), read.mesh.num_tets()), (725, 2688));
    std::fs::remove_dir_all(&dir).unwrap();
}
