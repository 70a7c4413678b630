//! Helpers shared by the end-to-end test modules.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The repository root.
pub fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Runs the `tetfem` binary with `args` in the directory `cwd`.
pub fn tetfem_in(args: &[&str], cwd: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_tetfem")).args(args).current_dir(cwd).output().expect("tetfem runs")
}

/// A path for one test's output, `tetfem-<group>-<pid>-<name>` in the temporary directory,
/// emptied of what an earlier run left there. The modules run in one process, so `group`
/// keeps their names apart.
pub fn out_dir(group: &str, name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("tetfem-{group}-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// A scene that checks and runs: a 4×2×2-vertex linear box clamped at x = 0, loaded at
/// x = max; tests edit it into bad ones.
pub const SMALL_SCENE: &str = r#"[mesh]
box = { vertices = [4, 2, 2], spacing = 0.1 }
[selection.left]
side = "x_min"
[selection.right]
side = "x_max"
[[material]]
model = "linear"
youngs = 1e6
poisson = 0.3
[[fix]]
selection = "left"
[[load]]
selection = "right"
node_force = [0, 0, -1]
"#;

/// A motion's energy table (`energy.csv` at `path`), column by column.
pub fn energy_table(path: &Path) -> std::collections::HashMap<String, Vec<f64>> {
    let csv = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = csv.lines();
    let header: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    let rows: Vec<Vec<f64>> = lines.map(|l| l.split(',').map(|v| v.parse().unwrap()).collect()).collect();
    header.iter().enumerate().map(|(i, h)| (h.clone(), rows.iter().map(|r| r[i]).collect())).collect()
}

/// Waits, polling every millisecond, until a running motion (`child`) has written its
/// first checkpoint `state`; fails if the run ends first or a minute passes.
pub fn wait_for_checkpoint(child: &mut std::process::Child, state: &Path) {
    let start = std::time::Instant::now();
    while !state.exists() {
        assert!(child.try_wait().unwrap().is_none(), "the run ended before its first checkpoint");
        assert!(start.elapsed().as_secs() < 60, "no checkpoint after a minute");
        std::thread::sleep(std::time::Duration::from_millis(1));
    }
}
