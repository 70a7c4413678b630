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
