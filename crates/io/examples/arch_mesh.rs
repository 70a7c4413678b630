//! Writes the shallow clamped arch of `data/scenes/snap_arch.toml` as TetGen files: a
//! circular band of 1 m span, 0.1 m rise, 2 cm × 2 cm section, 40 × 1 × 2 cubes of five
//! tets (`tetfem_mesh::circular_arch`).
//!
//! `cargo run --release -p tetfem-io --example arch_mesh [OUT_BASE]`
//!
//! OUT_BASE defaults to the repository's `data/meshes/arch/arch.1` (`.node` and `.ele`).

use std::path::PathBuf;
use std::process::ExitCode;
use tetfem_io::{write_atomic, write_tetgen_ele, write_tetgen_node};
use tetfem_mesh::circular_arch;

fn main() -> ExitCode {
    let base = std::env::args()
        .nth(1)
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data/meshes/arch/arch.1"));
    let mesh = match circular_arch(1.0, 0.1, 0.02, 0.02, [40, 1, 2]) {
        Ok(mesh) => mesh,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::FAILURE;
        }
    };
    // "arch.1" + ".node": with_extension would replace the ".1".
    let node = PathBuf::from(format!("{}.node", base.display()));
    let ele = PathBuf::from(format!("{}.ele", base.display()));
    let written = write_atomic(&node, |w| write_tetgen_node(w, mesh.vertices()))
        .and_then(|()| write_atomic(&ele, |w| write_tetgen_ele(w, mesh.tets())));
    match written {
        Ok(()) => {
            println!(
                "{} vertices, {} tets: {} and {}",
                mesh.num_vertices(),
                mesh.num_tets(),
                node.display(),
                ele.display()
            );
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: writing {}: {e}", base.display());
            ExitCode::FAILURE
        }
    }
}
