//! VTK XML `.vtu` files, ASCII and inline binary.

use super::meshes::vtu_mesh;
use super::mutate::{apply, mutations};
use super::{config, guarded, refused_within};
use proptest::prelude::*;
use std::path::Path;
use tetfem_io::{parse_vtu, write_vtu_with, IoError, VtuArray, VtuEncoding, VtuMesh};

fn parse(bytes: &[u8]) -> Result<Result<VtuMesh, IoError>, TestCaseError> {
    let Ok(text) = std::str::from_utf8(bytes) else {
        return Ok(Err(IoError::Io { path: "f.vtu".into(), source: std::io::ErrorKind::InvalidData.into() }));
    };
    guarded("parse_vtu", bytes, || parse_vtu(text, Path::new("f.vtu")))
}

fn written(mesh: &VtuMesh, encoding: VtuEncoding) -> std::io::Result<Vec<u8>> {
    let mut out = Vec::new();
    write_vtu_with(&mut out, mesh, encoding)?;
    Ok(out)
}

/// Bit-exact equality, `-0.0` and NaN included (`f64`'s `==` has `-0.0 == 0.0`).
fn same(a: &VtuMesh, b: &VtuMesh) -> bool {
    format!("{a:?}") == format!("{b:?}")
}

/// Why our writer may refuse a mesh the reader accepted: the reader takes non-finite values
/// in data arrays (VTK's own files hold them), and several arrays of one name in a section.
fn unwritable(m: &VtuMesh) -> bool {
    let sections = [&m.point_data, &m.cell_data, &m.field_data];
    let non_finite = sections.iter().any(|s| s.iter().any(|a| a.values.iter().any(|v| !v.is_finite())));
    let duplicate = |s: &[VtuArray]| s.iter().enumerate().any(|(i, a)| s[..i].iter().any(|b| b.name == a.name));
    non_finite || sections.iter().any(|s| duplicate(s))
}

/// An accepted mesh is consistent, and our writer's files of it read back the same, unless
/// it holds what the writer refuses by design.
fn check_accepted(m: &VtuMesh) -> Result<(), TestCaseError> {
    let (np, nc) = (m.points.len(), m.num_cells());
    prop_assert!(m.points.iter().flatten().all(|c| c.is_finite()));
    prop_assert!(m.tets.iter().flatten().chain(m.tets10.iter().flatten()).all(|&v| v < np));
    prop_assert!(m.point_data.iter().all(|a| a.components > 0 && a.values.len() == a.components * np));
    prop_assert!(m.cell_data.iter().all(|a| a.components > 0 && a.values.len() == a.components * nc));
    prop_assert!(m.field_data.iter().all(|a| a.components > 0 && a.values.len() % a.components == 0));
    for encoding in [VtuEncoding::Ascii, VtuEncoding::Binary] {
        match written(m, encoding) {
            Ok(bytes) => {
                let read = parse(&bytes)?;
                prop_assert!(read.as_ref().is_ok_and(|r| same(r, m)), "{:?} read back as {:?}", m, read);
            }
            Err(e) => prop_assert!(unwritable(m), "accepted, but our writer refuses it: {}", e),
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(config(64))]

    #[test]
    fn vtu_files_of_random_meshes_read_back_exactly(mesh in vtu_mesh(), binary in any::<bool>()) {
        let encoding = if binary { VtuEncoding::Binary } else { VtuEncoding::Ascii };
        let bytes = written(&mesh, encoding).unwrap();
        let read = parse(&bytes)?;
        prop_assert!(read.as_ref().is_ok_and(|r| same(r, &mesh)), "{:?}\n{}", read, String::from_utf8_lossy(&bytes));
    }

    #[test]
    fn damaged_vtu_files_are_refused_or_read_consistently(mesh in vtu_mesh(), binary in any::<bool>(), edits in mutations(5)) {
        let encoding = if binary { VtuEncoding::Binary } else { VtuEncoding::Ascii };
        let bytes = apply(&written(&mesh, encoding).unwrap(), &edits);
        match parse(&bytes)? {
            Ok(m) => check_accepted(&m)?,
            Err(e) => prop_assert!(e.to_string().starts_with("f.vtu"), "{}", e),
        }
    }
}

#[test]
fn absurd_vtu_counts_are_refused_without_allocating() {
    let piece = |points: &str, cells: &str, body: &str| {
        format!(
            "<VTKFile type=\"UnstructuredGrid\"><UnstructuredGrid><Piece NumberOfPoints=\"{points}\" \
             NumberOfCells=\"{cells}\">{body}</Piece></UnstructuredGrid></VTKFile>"
        )
    };
    let points = "<Points><DataArray type=\"Float64\" NumberOfComponents=\"3\">0 0 0</DataArray></Points>";
    let cells = "<Cells><DataArray type=\"Int64\" Name=\"connectivity\">0 0 0 0</DataArray>\
                 <DataArray type=\"Int64\" Name=\"offsets\">4</DataArray>\
                 <DataArray type=\"UInt8\" Name=\"types\">10</DataArray></Cells>";
    // A binary array whose (UInt32) length header claims 2^30 bytes.
    let huge_length = "AAAAQA==";
    let binary_points = format!(
        "<Points><DataArray type=\"Float64\" NumberOfComponents=\"3\" format=\"binary\">{huge_length}</DataArray></Points>"
    );
    for (text, start) in [
        (piece("1000000000", "0", points), "f.vtu line 1: expected 3000000000 values (1000000000 points × 3)"),
        (piece("1", "1000000000", &format!("{points}{cells}")), "f.vtu line 1: expected 1000000000 values"),
        (piece("6148914691236517206", "0", points), "f.vtu line 1: expected a usable number of points"),
        (piece("1", "0", &binary_points), "f.vtu line 1: expected a whole number of values of 8 bytes"),
    ] {
        let err = refused_within(text.as_bytes(), 64 << 10, || parse_vtu(&text, Path::new("f.vtu")));
        assert!(err.starts_with(start), "{err}");
    }
}
