//! Voxel files of the course's voxelizer.

use super::meshes::voxel_grid;
use super::mutate::{apply, mutations};
use super::{config, guarded, refused_within};
use proptest::prelude::*;
use std::path::Path;
use tetfem_io::{parse_voxel_file, write_voxel_file, IoError};
use tetfem_mesh::VoxelGrid;

const SMALL: &str = "0.5 -1 2 0.25 2 1 3\n0100\n0000\n\n0010\n0000\n0000\n0000\n";

fn parse(bytes: &[u8]) -> Result<Result<VoxelGrid, IoError>, TestCaseError> {
    let Ok(text) = std::str::from_utf8(bytes) else {
        return Ok(Err(IoError::Io { path: "f.txt".into(), source: std::io::ErrorKind::InvalidData.into() }));
    };
    guarded("parse_voxel_file", bytes, || parse_voxel_file(text, Path::new("f.txt")))
}

fn written(grid: &VoxelGrid) -> Vec<u8> {
    let mut out = Vec::new();
    write_voxel_file(&mut out, grid).unwrap();
    out
}

proptest! {
    #![proptest_config(config(64))]

    #[test]
    fn voxel_files_of_random_grids_read_back_exactly(grid in voxel_grid()) {
        let read = parse(&written(&grid))?;
        prop_assert_eq!(read.ok(), Some(grid));
    }

    #[test]
    fn damaged_voxel_files_are_refused_or_read_consistently(grid in voxel_grid(), real in any::<bool>(), edits in mutations(5)) {
        let data = if real { SMALL.as_bytes().to_vec() } else { written(&grid) };
        match parse(&apply(&data, &edits))? {
            Ok(g) => {
                prop_assert_eq!(g.occupied.len(), g.dims.iter().product::<usize>());
                prop_assert!(g.voxel_size > 0.0 && g.voxel_size.is_finite());
                prop_assert!(g.origin.iter().all(|c| c.is_finite()));
                let read = parse(&written(&g))?;
                prop_assert_eq!(read.ok(), Some(g));
            }
            Err(e) => prop_assert!(e.to_string().starts_with("f.txt"), "{}", e),
        }
    }
}

#[test]
fn absurd_voxel_dimensions_are_refused_without_allocating() {
    for (text, start) in [
        (
            "0 0 0 1 1000000 1000000 1000\n0\n",
            "f.txt line 2: expected line 1 of block 1 (1001 characters `0`/`1`), found 1 characters",
        ),
        ("0 0 0 1 18446744073709551615 1 1\n", "f.txt line 1: expected dimensions whose voxel count fits in memory"),
        ("0 0 0 1 1000000000 0 0\n0\n", "f.txt line 3: expected line 1 of block 2 (1 characters"),
    ] {
        let err = refused_within(text.as_bytes(), 16 << 10, || parse_voxel_file(text, Path::new("f.txt")));
        assert!(err.starts_with(start), "{err}");
    }
}
