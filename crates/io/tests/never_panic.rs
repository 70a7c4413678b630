//! The readers must turn any input into a mesh or an error, never a panic, and hold no more
//! memory than [`allocation_bound`] allows for the input. Besides random text and bytes,
//! inputs are valid files with random damage, which reach deeper into the parsers than noise
//! does. (The fuzz suite, `fuzz/`, checks what is accepted much further.)

use crate::fuzz::alloc::peak_bytes;
use crate::fuzz::allocation_bound;
use proptest::prelude::*;
use std::path::Path;
use tetfem_io::{
    parse_gmsh, parse_medit, parse_stl, parse_tetgen, parse_tetgen_faces, parse_voxel_file, parse_vtu, write_gmsh41,
    write_medit, write_stl_ascii, write_stl_binary, write_vtu_with, IoError, TaggedMesh, VtuArray, VtuEncoding,
    VtuMesh,
};
use tetfem_mesh::{box_mesh, BoxSplit};

const NODE: &str = "# unit tets\n5 3 1 1\n1 0 0 0 0.5 1\n2 1 0 0 1 0\n3 0 1 0 2 0\n4 0 0 1 3 1\n5 1 1 1 4 0\n";
const ELE: &str = "2 4 1\n1 1 2 3 4 7\n2 2 3 4 5 -1 # last\n";
const FACE: &str = "# faces\n4 1\n1 2 3 4 1\n2 1 4 3 -1\n3 1 2 4 0 # c\n4 1 3 2 2\n";
const GMSH_V22: &str = include_str!("data/two_blocks_v22.msh");
const GMSH_V41: &str = include_str!("data/two_blocks_v41.msh");
const GMSH_V22_BINARY: &[u8] = include_bytes!("data/two_blocks_v22_binary.msh");
const GMSH_V41_BINARY: &[u8] = include_bytes!("data/two_blocks_v41_binary.msh");
const MEDIT: &str = include_str!("data/two_blocks.mesh");
const VOXEL: &str = "0.5 -1 2 0.25 2 1 3\n0100\n0000\n\n0010\n0000\n0000\n0000\n";

/// One edit of a text: cut it, replace a character, or insert a fragment.
#[derive(Debug, Clone)]
enum Edit {
    Truncate(usize),
    Replace(usize, char),
    Insert(usize, String),
}

fn edit() -> impl Strategy<Value = Edit> {
    let fragment = prop_oneof![
        Just(" ".to_string()),
        Just("\n".to_string()),
        Just("#".to_string()),
        Just("-1".to_string()),
        Just("18446744073709551615".to_string()),
        Just("nan".to_string()),
        Just("1e999".to_string()),
        Just("é".to_string()),
        Just("<".to_string()),
        Just("/>".to_string()),
        Just("\"".to_string()),
        Just("&".to_string()),
        Just("<!--".to_string()),
        Just("]]>".to_string()),
        "[0-9a-z .#\n-]{1,8}",
    ];
    prop_oneof![
        any::<usize>().prop_map(Edit::Truncate),
        (any::<usize>(), prop_oneof![Just('0'), Just('1'), Just('9'), Just(' '), Just('\n'), Just('x'), any::<char>()])
            .prop_map(|(at, c)| Edit::Replace(at, c)),
        (any::<usize>(), fragment).prop_map(|(at, s)| Edit::Insert(at, s)),
    ]
}

fn damage(text: &str, edits: &[Edit]) -> String {
    let mut chars: Vec<char> = text.chars().collect();
    for e in edits {
        let len = chars.len() + 1;
        match e {
            Edit::Truncate(at) => chars.truncate(at % len),
            Edit::Replace(at, c) if !chars.is_empty() => {
                let n = chars.len();
                chars[at % n] = *c;
            }
            Edit::Replace(..) => {}
            Edit::Insert(at, s) => {
                let at = at % len;
                chars.splice(at..at, s.chars());
            }
        }
    }
    chars.into_iter().collect()
}

/// Runs a reader, asserting that it holds at most [`allocation_bound`] bytes for `len` bytes
/// of input.
fn bounded<T>(len: usize, read: impl FnOnce() -> T) -> T {
    let (value, peak) = peak_bytes(read);
    assert!(peak <= allocation_bound(len), "held {peak} bytes for {len} bytes of input");
    value
}

fn tetgen(node: &str, ele: &str) -> Result<tetfem_io::TetGenMesh, IoError> {
    bounded(node.len() + ele.len(), || parse_tetgen(node, Path::new("p.node"), ele, Path::new("p.ele")))
}

fn voxel(text: &str) -> Result<tetfem_mesh::VoxelGrid, IoError> {
    bounded(text.len(), || parse_voxel_file(text, Path::new("p.txt")))
}

fn stl(bytes: &[u8]) -> Result<tetfem_io::StlMesh, IoError> {
    bounded(bytes.len(), || parse_stl(bytes, Path::new("p.stl")))
}

fn faces(text: &str, first: usize) -> Result<Vec<([usize; 3], i64)>, IoError> {
    bounded(text.len(), || parse_tetgen_faces(text, Path::new("p.face"), first))
}

fn vtu(text: &str) -> Result<VtuMesh, IoError> {
    bounded(text.len(), || parse_vtu(text, Path::new("p.vtu")))
}

fn medit(text: &str) -> Result<TaggedMesh, IoError> {
    bounded(text.len(), || parse_medit(text, Path::new("p.mesh")))
}

fn gmsh(bytes: &[u8]) -> Result<TaggedMesh, IoError> {
    bounded(bytes.len(), || parse_gmsh(bytes, Path::new("p.msh")))
}

/// Every parse error names its file.
fn check<T>(result: Result<T, IoError>, names: &[&str]) {
    if let Err(e) = result {
        let msg = e.to_string();
        assert!(names.iter().any(|n| msg.starts_with(n)), "{msg}");
    }
}

/// A small written `.vtu` with data in every section.
fn vtu_text(encoding: VtuEncoding) -> String {
    let mesh = box_mesh([2, 2, 2], 1.0, BoxSplit::Conforming).unwrap();
    let mut vtu = VtuMesh::from_tet_mesh(&mesh);
    let (np, nt) = (vtu.points.len(), vtu.tets.len());
    vtu.point_data.push(VtuArray::float64("u", 3, (0..3 * np).map(|i| i as f64 / 7.0).collect()));
    vtu.cell_data.push(VtuArray::int32("id", 1, 0..nt as i32));
    vtu.field_data.push(VtuArray::float64("t&<", 2, vec![0.5, -1.0]));
    let mut out = Vec::new();
    write_vtu_with(&mut out, &vtu, encoding).unwrap();
    String::from_utf8(out).unwrap()
}

proptest! {
    #![proptest_config(crate::fuzz::config(256))]

    #[test]
    fn tetgen_survives_random_text(node in "[0-9 .#e\n-]{0,120}", ele in "[0-9 .#\n-]{0,80}") {
        check(tetgen(&node, &ele), &["p.node", "p.ele"]);
        check(tetgen(&format!("4 3 0 0\n{node}"), &format!("1 4 0\n{ele}")), &["p.node", "p.ele"]);
    }

    #[test]
    fn tetgen_survives_arbitrary_strings(node in any::<String>(), ele in any::<String>()) {
        check(tetgen(&node, &ele), &["p.node", "p.ele"]);
        check(tetgen(NODE, &ele), &["p.ele"]);
    }

    #[test]
    fn tetgen_survives_damaged_files(
        a in prop::collection::vec(edit(), 1..4),
        b in prop::collection::vec(edit(), 0..3),
    ) {
        let node = damage(NODE, &a);
        let ele = damage(ELE, &b);
        check(tetgen(&node, &ele), &["p.node", "p.ele"]);
        check(tetgen(NODE, &damage(ELE, &a)), &["p.ele"]);
    }

    #[test]
    fn voxel_survives_random_text(header in "[0-9 .e-]{0,30}", body in "[01 \n2]{0,120}") {
        check(voxel(&format!("{header}\n{body}")), &["p.txt"]);
    }

    #[test]
    fn voxel_survives_small_headers_and_random_bodies(
        dims in [0usize..4, 0usize..4, 0usize..4],
        body in "[01\n]{0,80}",
    ) {
        let text = format!("0 0 0 1 {} {} {}\n{body}", dims[0], dims[1], dims[2]);
        if let Ok(grid) = voxel(&text) {
            prop_assert_eq!(grid.occupied.len(), dims.iter().product::<usize>());
        }
    }

    #[test]
    fn voxel_survives_damaged_files(edits in prop::collection::vec(edit(), 1..4), text in any::<String>()) {
        check(voxel(&damage(VOXEL, &edits)), &["p.txt"]);
        check(voxel(&text), &["p.txt"]);
    }

    #[test]
    fn stl_survives_arbitrary_bytes(bytes in prop::collection::vec(any::<u8>(), 0..400)) {
        check(stl(&bytes), &["p.stl"]);
        let mut solid = b"solid x\n".to_vec();
        solid.extend_from_slice(&bytes);
        check(stl(&solid), &["p.stl"]);
    }

    #[test]
    fn stl_survives_random_binary_facets(count in 0u32..6, fill in prop::collection::vec(any::<u8>(), 0..300)) {
        // A size that matches the header, so the facets themselves are parsed.
        let mut bytes = vec![0u8; 80];
        bytes.extend_from_slice(&count.to_le_bytes());
        bytes.extend((0..50 * count as usize).map(|i| fill.get(i).copied().unwrap_or(0x3f)));
        if let Ok(stl) = stl(&bytes) {
            prop_assert_eq!(stl.triangles.len(), count as usize);
            prop_assert!(stl.vertices.iter().all(|v| v.iter().all(|c| c.is_finite())));
        }
    }

    #[test]
    fn stl_survives_damaged_files(edits in prop::collection::vec(edit(), 1..4), cut in any::<usize>()) {
        let mesh = box_mesh([2, 2, 2], 1.0, BoxSplit::Conforming).unwrap();
        let faces = &mesh.boundary_faces()[..3];
        let mut ascii = Vec::new();
        write_stl_ascii(&mut ascii, mesh.vertices(), faces, "d").unwrap();
        let ascii = damage(std::str::from_utf8(&ascii).unwrap(), &edits);
        check(stl(ascii.as_bytes()), &["p.stl"]);
        let mut binary = Vec::new();
        write_stl_binary(&mut binary, mesh.vertices(), faces).unwrap();
        check(stl(&binary[..cut % (binary.len() + 1)]), &["p.stl"]);
    }
}

proptest! {
    #![proptest_config(crate::fuzz::config(256))]

    #[test]
    fn faces_survive_random_text(text in "[0-9 .#\n-]{0,100}", first in 0usize..2) {
        check(faces(&text, first), &["p.face"]);
        check(faces(&format!("3 1\n{text}"), first), &["p.face"]);
    }

    #[test]
    fn faces_survive_arbitrary_strings_and_damage(
        text in any::<String>(),
        edits in prop::collection::vec(edit(), 1..4),
        first in any::<usize>(),
    ) {
        check(faces(&text, first), &["p.face"]);
        let damaged = damage(FACE, &edits);
        check(faces(&damaged, first), &["p.face"]);
        if let Ok(faces) = faces(&damaged, 1) {
            prop_assert!(faces.iter().all(|(f, _)| f[0] != f[1] && f[1] != f[2] && f[0] != f[2]));
        }
    }

    #[test]
    fn vtu_survives_arbitrary_strings(text in any::<String>(), markup in "[<>/=\"'!?a-zA-Z0-9 &;#\n-]{0,120}") {
        check(vtu(&text), &["p.vtu"]);
        check(vtu(&markup), &["p.vtu"]);
        let wrapped = format!("<VTKFile type=\"UnstructuredGrid\"><UnstructuredGrid>{markup}");
        check(vtu(&wrapped), &["p.vtu"]);
    }

    #[test]
    fn vtu_survives_truncated_and_damaged_files(
        edits in prop::collection::vec(edit(), 1..5),
        cut in any::<usize>(),
        binary in any::<bool>(),
    ) {
        let text = vtu_text(if binary { VtuEncoding::Binary } else { VtuEncoding::Ascii });
        let cut = cut % (text.len() + 1);
        check(vtu(&text[..cut]), &["p.vtu"]);
        if let Ok(m) = vtu(&damage(&text, &edits)) {
            // Whatever was read is consistent, so it can be written again.
            prop_assert!(m.tets.iter().flatten().all(|&v| v < m.points.len()));
            prop_assert!(m.point_data.iter().all(|a| a.values.len() == a.components * m.points.len()));
            prop_assert!(m.cell_data.iter().all(|a| a.values.len() == a.components * m.tets.len()));
        }
    }
}

/// Whatever a tagged reader returns is consistent, so it can be used and written again.
fn check_tagged(result: Result<TaggedMesh, IoError>, name: &str) -> Result<(), TestCaseError> {
    match result {
        Err(e) => prop_assert!(e.to_string().starts_with(name), "{e}"),
        Ok(m) => {
            let (nv, nt) = (m.mesh.num_vertices(), m.mesh.num_tets());
            prop_assert_eq!(m.tet_regions.len(), nt);
            prop_assert_eq!(m.vertex_ids.len(), nv);
            prop_assert!(m.boundary.iter().all(|(f, _)| f.iter().all(|&v| v < nv)));
            prop_assert!(m.vertex_refs.as_ref().is_none_or(|r| r.len() == nv));
            prop_assert!(m.tet_entities.as_ref().is_none_or(|e| e.len() == nt));
            prop_assert!(m.boundary_entities.as_ref().is_none_or(|e| e.len() == m.boundary.len()));
            write_gmsh41(&mut Vec::new(), &m.mesh, Some(&m.tet_regions), Some(&m.boundary)).ok();
            prop_assert!(write_medit(&mut Vec::new(), &m.mesh, Some(&m.tet_regions), Some(&m.boundary)).is_ok());
        }
    }
    Ok(())
}

/// Byte edits of binary data: overwrite, cut, or insert.
fn byte_edits() -> impl Strategy<Value = Vec<(usize, u8, u8)>> {
    prop::collection::vec((any::<usize>(), 0u8..3, any::<u8>()), 1..6)
}

fn damage_bytes(data: &[u8], edits: &[(usize, u8, u8)]) -> Vec<u8> {
    let mut bytes = data.to_vec();
    for &(at, kind, value) in edits {
        let at = at % (bytes.len() + 1);
        match kind {
            0 if at < bytes.len() => bytes[at] = value,
            1 => bytes.truncate(at),
            _ => bytes.insert(at, value),
        }
    }
    bytes
}

proptest! {
    #![proptest_config(crate::fuzz::config(256))]

    #[test]
    fn medit_survives_arbitrary_and_damaged_text(
        text in any::<String>(),
        words in "[0-9 .#\nA-Za-z-]{0,120}",
        edits in prop::collection::vec(edit(), 1..5),
    ) {
        check_tagged(medit(&text), "p.mesh")?;
        let headed = format!("MeshVersionFormatted 2\nDimension 3\n{words}");
        check_tagged(medit(&headed), "p.mesh")?;
        check_tagged(medit(&damage(MEDIT, &edits)), "p.mesh")?;
    }

    #[test]
    fn medit_survives_small_random_sections(
        counts in [0usize..4, 0usize..4, 0usize..4],
        body in "[0-9 \n-]{0,80}",
    ) {
        let text = format!(
            "MeshVersionFormatted 1\nDimension 3\nVertices\n{}\nTriangles\n{}\nTetrahedra {}\n{body}",
            counts[0], counts[1], counts[2]
        );
        check_tagged(medit(&text), "p.mesh")?;
    }

    #[test]
    fn gmsh_survives_arbitrary_bytes(bytes in prop::collection::vec(any::<u8>(), 0..400), text in any::<String>()) {
        check_tagged(gmsh(&bytes), "p.msh")?;
        check_tagged(gmsh(text.as_bytes()), "p.msh")?;
        for header in [
            &b"$MeshFormat\n4.1 0 8\n$EndMeshFormat\n"[..],
            b"$MeshFormat\n2.2 0 8\n$EndMeshFormat\n",
            b"$MeshFormat\n4.1 1 8\n\x01\x00\x00\x00\n$EndMeshFormat\n$Nodes\n",
            b"$MeshFormat\n2.2 1 8\n\x00\x00\x00\x01\n$EndMeshFormat\n$Elements\n3\n",
        ] {
            let mut data = header.to_vec();
            data.extend_from_slice(&bytes);
            check_tagged(gmsh(&data), "p.msh")?;
        }
    }

    #[test]
    fn gmsh_survives_random_sections(
        section in prop_oneof![Just("Nodes"), Just("Elements"), Just("Entities"), Just("Foo")],
        body in "[0-9 .\n-]{0,120}",
        v4 in any::<bool>(),
    ) {
        let version = if v4 { "4.1" } else { "2.2" };
        let text = format!("$MeshFormat\n{version} 0 8\n$EndMeshFormat\n${section}\n{body}\n$End{section}\n");
        check_tagged(gmsh(text.as_bytes()), "p.msh")?;
    }

    #[test]
    fn gmsh_survives_damaged_ascii_files(edits in prop::collection::vec(edit(), 1..5), which in 0usize..3) {
        let mesh = tetfem_mesh::box_mesh([2, 2, 2], 1.0, tetfem_mesh::BoxSplit::Conforming).unwrap();
        let mut written = Vec::new();
        let boundary: Vec<_> = mesh.boundary_faces().into_iter().map(|f| (f, 2)).collect();
        write_gmsh41(&mut written, &mesh, Some(&[1, 1, 3, 3, 1]), Some(&boundary)).unwrap();
        let written = String::from_utf8(written).unwrap();
        let text = [GMSH_V22, GMSH_V41, &written][which];
        check_tagged(gmsh(damage(text, &edits).as_bytes()), "p.msh")?;
    }

    #[test]
    fn gmsh_survives_damaged_binary_files(edits in byte_edits(), v4 in any::<bool>()) {
        let data = if v4 { GMSH_V41_BINARY } else { GMSH_V22_BINARY };
        check_tagged(gmsh(&damage_bytes(data, &edits)), "p.msh")?;
    }
}
