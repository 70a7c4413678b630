//! The fuzz suite of the readers: for every format,
//! - valid files written from random meshes (by our writers, and by writers in these tests
//!   for the layouts we only read: Gmsh 2.2 and binary 4.1, TetGen files with attributes,
//!   markers and 0-based numbering) read back to exactly what was written;
//! - valid files, generated and real (`tests/data`, `data/meshes`), with random damage never
//!   make a reader panic, and what a reader accepts is consistent and reads back the same
//!   after our writer has written it;
//! - no reader holds more than [`allocation_bound`] bytes for an input, whatever its header
//!   counts claim, measured by a counting global allocator ([`alloc`]).
//!
//! Each property runs a fixed number of cases chosen to keep the whole suite within a few
//! seconds; `TETFEM_FUZZ_CASES=N` runs `N` cases of every property instead, for a long run.

pub mod alloc;
mod gmsh;
mod medit;
mod meshes;
mod mutate;
mod regressions;
mod rng;
mod stl;
mod tetgen;
mod voxel;
mod vtu;
mod writers;

use proptest::test_runner::{Config, TestCaseError};
use std::panic::{catch_unwind, AssertUnwindSafe};

/// The proptest configuration of a property: `cases` cases, or `TETFEM_FUZZ_CASES`.
pub fn config(cases: u32) -> Config {
    let cases = std::env::var("TETFEM_FUZZ_CASES").ok().and_then(|v| v.trim().parse().ok()).unwrap_or(cases);
    // Failures are reported with their minimal input; the files proptest would save them in
    // need a lib.rs or main.rs beside the test, which an integration test has not.
    Config { cases, failure_persistence: None, ..Config::default() }
}

/// The most bytes a reader may hold at once for an input of `len` bytes.
///
/// Text formats expand to a few times their size in memory (a 4-byte `0 0` line is a 24-byte
/// point), so 64 times leaves room for every reader while still catching any allocation
/// sized by a count the input does not back up.
pub fn allocation_bound(len: usize) -> usize {
    64 * len + (1 << 20)
}

/// The input, shortened, for a failure message.
fn preview(input: &[u8]) -> String {
    const MAX: usize = 300;
    let shown = String::from_utf8_lossy(&input[..input.len().min(MAX)]).escape_debug().to_string();
    if input.len() > MAX {
        format!("\"{shown}\"… ({} bytes)", input.len())
    } else {
        format!("\"{shown}\"")
    }
}

/// Runs `read` on `input`, failing the case if it panics or holds more than
/// [`allocation_bound`] bytes at once.
pub fn guarded<T>(reader: &str, input: &[u8], read: impl FnOnce() -> T) -> Result<T, TestCaseError> {
    let (result, peak) = alloc::peak_bytes(|| catch_unwind(AssertUnwindSafe(read)));
    let value = result.map_err(|payload| {
        let message = payload
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| payload.downcast_ref::<String>().cloned())
            .unwrap_or_default();
        TestCaseError::fail(format!("{reader} panicked ({message}) on {}", preview(input)))
    })?;
    let bound = allocation_bound(input.len());
    if peak > bound {
        return Err(TestCaseError::fail(format!(
            "{reader} held {peak} bytes for {} bytes of input (bound {bound}) on {}",
            input.len(),
            preview(input)
        )));
    }
    Ok(value)
}

/// Runs `read` on an input whose counts claim far more than it holds, and returns the error
/// with the peak it held, which must stay below `limit`: such inputs are refused before any
/// allocation sized by the count.
pub fn refused_within<T: std::fmt::Debug, E: std::fmt::Display>(
    input: &[u8],
    limit: usize,
    read: impl FnOnce() -> Result<T, E>,
) -> String {
    let (result, peak) = alloc::peak_bytes(read);
    let err = match result {
        Ok(v) => panic!("accepted {}: {v:?}", preview(input)),
        Err(e) => e.to_string(),
    };
    assert!(peak <= limit, "held {peak} bytes (limit {limit}) refusing {}: {err}", preview(input));
    err
}

#[test]
fn the_allocator_counts_what_a_thread_holds() {
    // `black_box` keeps the optimizer from removing allocations nothing reads.
    use std::hint::black_box;
    let (v, peak) = alloc::peak_bytes(|| {
        let a = black_box(vec![0u8; 10_000]);
        let b = black_box(vec![0u8; 5_000]);
        drop(a);
        let c = black_box(vec![0u8; 1_000]);
        b.len() + c.len()
    });
    assert_eq!(v, 6_000);
    assert!((15_000..15_100).contains(&peak), "{peak}");
    // A vector grown by doubling holds its old and new buffers at once while it moves.
    let (_, peak) = alloc::peak_bytes(|| {
        let mut v: Vec<u64> = Vec::new();
        for i in 0..1000 {
            v.push(black_box(i));
        }
        black_box(v)
    });
    assert!(peak >= 8 * 1000, "{peak}");
    let ((), nothing) = alloc::peak_bytes(|| {});
    assert_eq!(nothing, 0);
}

#[test]
fn guarded_catches_panics_and_excess() {
    let err = guarded("r", b"abc", || panic!("boom")).unwrap_err();
    assert!(err.to_string().contains("r panicked (boom) on \"abc\""), "{err}");
    let err = guarded("r", b"abc", || std::hint::black_box(vec![0u8; 2 << 20]).len()).unwrap_err();
    assert!(err.to_string().contains("held 2097152 bytes for 3 bytes of input (bound 1048768)"), "{err}");
    assert_eq!(guarded("r", b"abc", || std::hint::black_box(vec![0u8; 1000]).len()).unwrap(), 1000);
}

#[test]
fn mutations_do_what_they_say() {
    let text = b"4 3 0\n1 0.5 x\n";
    assert_eq!(mutate::apply(text, &[mutate::Mutation::ReplaceToken(1, "1e309")]), b"4 1e309 0\n1 0.5 x\n");
    assert_eq!(mutate::apply(text, &[mutate::Mutation::DuplicateLine(1)]), b"4 3 0\n1 0.5 x\n1 0.5 x\n");
    assert_eq!(mutate::apply(text, &[mutate::Mutation::DeleteLine(0)]), b"1 0.5 x\n");
    assert_eq!(mutate::apply(text, &[mutate::Mutation::SwapLines(0, 1)]), b"1 0.5 x\n4 3 0\n");
    assert_eq!(mutate::apply(text, &[mutate::Mutation::InsertToken(3, "-1")]), b"4 3 0\n-1 1 0.5 x\n");
    assert_eq!(mutate::apply(text, &[mutate::Mutation::Truncate(7)]), b"4 3 0\n1");
    assert_eq!(mutate::apply(&[0; 8], &[mutate::Mutation::Word(2, 4, 0x0102_0304, true)]), [0, 0, 1, 2, 3, 4, 0, 0]);
    assert_eq!(mutate::apply(&[0; 8], &[mutate::Mutation::Word(6, 4, 0x0102_0304, false)]), [0, 4, 3, 2, 1, 0, 0, 0]);
}

/// Every mesh writer's file of `mesh` reads back as `mesh`: the formats agree on what a mesh
/// is, so converting between them (as `tetfem mesh` does) loses nothing. Gmsh files keep only
/// the nodes elements use, so there the unreferenced vertices are left out of the comparison.
pub fn check_every_writer(mesh: &tetfem_mesh::TetMesh) -> Result<(), TestCaseError> {
    use proptest::prelude::*;
    use std::path::Path;
    use tetfem_io::*;
    let (mut node, mut ele, mut medit, mut gmsh) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    write_tetgen_node(&mut node, mesh.vertices()).unwrap();
    write_tetgen_ele(&mut ele, mesh.tets()).unwrap();
    write_medit(&mut medit, mesh, None, None).unwrap();
    write_gmsh41(&mut gmsh, mesh, None, None).unwrap();
    let text = |b: &[u8]| String::from_utf8(b.to_vec()).unwrap();
    let read = parse_tetgen(&text(&node), Path::new("w.node"), &text(&ele), Path::new("w.ele"));
    prop_assert_eq!(read.map(|m| m.mesh).ok(), Some(mesh.clone()), "TetGen");
    let read = parse_medit(&text(&medit), Path::new("w.mesh"));
    prop_assert_eq!(read.map(|m| m.mesh).ok(), Some(mesh.clone()), "MEDIT");
    let used: Vec<usize> = {
        let mut used = vec![false; mesh.num_vertices()];
        mesh.tets().iter().flatten().for_each(|&v| used[v] = true);
        (0..used.len()).filter(|&v| used[v]).collect()
    };
    let mut new_index = vec![usize::MAX; mesh.num_vertices()];
    used.iter().enumerate().for_each(|(i, &v)| new_index[v] = i);
    let kept = tetfem_mesh::TetMesh::new(
        used.iter().map(|&v| mesh.vertices()[v]).collect(),
        mesh.tets().iter().map(|t| t.map(|v| new_index[v])).collect(),
    )
    .unwrap()
    .0;
    let read = parse_gmsh(&gmsh, Path::new("w.msh"));
    prop_assert_eq!(read.map(|m| m.mesh).ok(), Some(kept), "Gmsh");
    for encoding in [VtuEncoding::Ascii, VtuEncoding::Binary] {
        let mut vtu = Vec::new();
        write_vtu_with(&mut vtu, &VtuMesh::from_tet_mesh(mesh), encoding).unwrap();
        let read = parse_vtu(&text(&vtu), Path::new("w.vtu")).unwrap();
        prop_assert_eq!(&read, &VtuMesh::from_tet_mesh(mesh), "VTU");
    }
    Ok(())
}
