//! STL files, ASCII and binary.

use super::meshes::stl_mesh;
use super::mutate::{apply, mutations};
use super::{config, guarded, refused_within};
use proptest::prelude::*;
use std::path::Path;
use tetfem_io::{parse_stl, write_stl_ascii, write_stl_binary, IoError, StlMesh};

const BAR: &[u8] = include_bytes!("../../../../data/meshes/bar.stl");
const CUBE: &[u8] = include_bytes!("../../../../data/meshes/stl/cube.stl");

fn parse(bytes: &[u8]) -> Result<Result<StlMesh, IoError>, TestCaseError> {
    guarded("parse_stl", bytes, || parse_stl(bytes, Path::new("f.stl")))
}

fn ascii(m: &StlMesh) -> Vec<u8> {
    let mut out = Vec::new();
    write_stl_ascii(&mut out, &m.vertices, &m.triangles, "fuzz").unwrap();
    out
}

fn binary(m: &StlMesh) -> Vec<u8> {
    let mut out = Vec::new();
    write_stl_binary(&mut out, &m.vertices, &m.triangles).unwrap();
    out
}

/// An accepted surface is consistent, and our writer's file of it (in the encoding it was
/// read from, since binary STL holds `f32`) reads back the same.
fn check_accepted(m: &StlMesh, was_binary: bool) -> Result<(), TestCaseError> {
    let n = m.vertices.len();
    prop_assert!(m.vertices.iter().all(|p| p.iter().all(|c| c.is_finite())));
    prop_assert!(m.triangles.iter().flatten().all(|&v| v < n));
    // Vertices are numbered by first use, so every one is used and they come in order.
    let mut seen = 0;
    for &v in m.triangles.iter().flatten() {
        prop_assert!(v <= seen, "vertex {} before {}", v, seen);
        seen = seen.max(v + 1);
    }
    prop_assert_eq!(seen, n);
    let again = if was_binary { binary(m) } else { ascii(m) };
    let read = parse(&again)?;
    prop_assert_eq!(read.ok(), Some(m.clone()));
    Ok(())
}

proptest! {
    #![proptest_config(config(64))]

    #[test]
    fn stl_files_of_random_surfaces_read_back_exactly(double in stl_mesh(false), single in stl_mesh(true)) {
        // An empty ASCII solid and an empty binary file are valid too.
        let read = parse(&ascii(&double))?;
        prop_assert_eq!(read.ok(), Some(double));
        let read = parse(&binary(&single))?;
        prop_assert_eq!(read.ok(), Some(single));
    }

    #[test]
    fn damaged_stl_files_are_refused_or_read_consistently(
        double in stl_mesh(false),
        single in stl_mesh(true),
        source in 0usize..4,
        edits in mutations(5),
    ) {
        let data = match source {
            0 => BAR.to_vec(),
            1 => CUBE.to_vec(),
            2 => ascii(&double),
            _ => binary(&single),
        };
        let damaged = apply(&data, &edits);
        // The reader's own rule for telling the encodings apart.
        let is_binary = damaged.len() >= 84
            && 84 + 50 * u64::from(u32::from_le_bytes(damaged[80..84].try_into().unwrap())) == damaged.len() as u64;
        match parse(&damaged)? {
            Ok(m) => check_accepted(&m, is_binary)?,
            Err(e) => prop_assert!(e.to_string().starts_with("f.stl"), "{}", e),
        }
    }
}

#[test]
fn absurd_stl_counts_are_refused_without_allocating() {
    let mut header = vec![b' '; 80];
    header.extend_from_slice(&u32::MAX.to_le_bytes());
    header.extend_from_slice(&[0; 50]);
    let err = refused_within(&header, 16 << 10, || parse_stl(&header, Path::new("f.stl")));
    assert!(err.starts_with("f.stl byte 80: expected a binary STL of 214748364834 bytes"), "{err}");
}
