//! MEDIT `.mesh` files.

use super::meshes::{tagged_case, Rng, TaggedCase, TAGS};
use super::mutate::{apply, mutations};
use super::{check_every_writer, config, guarded, refused_within};
use proptest::prelude::*;
use std::path::Path;
use tetfem_io::{parse_medit, write_medit, IoError, TaggedMesh};
use tetfem_mesh::TetMesh;

const TWO_BLOCKS: &str = include_str!("../data/two_blocks.mesh");
const BRACKET: &str = include_str!("../../../../data/meshes/gmsh/bracket.mesh");

pub(super) fn parse(bytes: &[u8]) -> Result<Result<TaggedMesh, IoError>, TestCaseError> {
    let Ok(text) = std::str::from_utf8(bytes) else {
        return Ok(Err(IoError::Io { path: "f.mesh".into(), source: std::io::ErrorKind::InvalidData.into() }));
    };
    guarded("parse_medit", bytes, || parse_medit(text, Path::new("f.mesh")))
}

/// What a tagged reader returns is consistent: one region per tet, ids per vertex, boundary
/// triangles of distinct vertices in range.
pub(super) fn check_consistent(m: &TaggedMesh) -> Result<(), TestCaseError> {
    let (nv, nt) = (m.mesh.num_vertices(), m.mesh.num_tets());
    prop_assert_eq!(m.tet_regions.len(), nt);
    prop_assert_eq!(m.vertex_ids.len(), nv);
    prop_assert!(m
        .boundary
        .iter()
        .all(|(f, _)| f.iter().all(|&v| v < nv) && f[0] != f[1] && f[1] != f[2] && f[0] != f[2]));
    prop_assert!(m.vertex_refs.as_ref().is_none_or(|r| r.len() == nv));
    prop_assert!(m.tet_entities.as_ref().is_none_or(|e| e.len() == nt));
    prop_assert!(m.boundary_entities.as_ref().is_none_or(|e| e.len() == m.boundary.len()));
    prop_assert!(m.report.unreferenced.iter().all(|&v| v < nv));
    Ok(())
}

fn written(mesh: &TetMesh, regions: &[i64], boundary: &[([usize; 3], i64)]) -> Vec<u8> {
    let mut out = Vec::new();
    write_medit(&mut out, mesh, Some(regions), Some(boundary)).unwrap();
    out
}

/// Our writer's file of an accepted mesh reads back the same (vertex references become 0).
fn check_round_trip(m: &TaggedMesh) -> Result<(), TestCaseError> {
    let again = parse(&written(&m.mesh, &m.tet_regions, &m.boundary))?;
    prop_assert!(again.is_ok(), "our own file is refused: {:?}", again);
    let again = again.unwrap();
    prop_assert_eq!(&again.mesh, &m.mesh);
    prop_assert_eq!(&again.tet_regions, &m.tet_regions);
    prop_assert_eq!(&again.boundary, &m.boundary);
    prop_assert_eq!(again.vertex_refs, Some(vec![0; m.mesh.num_vertices()]));
    check_every_writer(&m.mesh)
}

/// Sections read past, with their entry widths (a few of the reader's list).
const SKIPPED: [(&str, usize); 5] =
    [("Edges", 3), ("Corners", 1), ("RequiredVertices", 1), ("Normals", 3), ("Hexahedra", 9)];

/// Writes `case` as other programs might: random keyword case, words split across lines at
/// random, comments, vertex references, flipped tets, skipped sections and section order.
fn write_varied(case: &TaggedCase, rng: &mut Rng) -> (String, TaggedMesh) {
    let mut words: Vec<String> = Vec::new();
    let keyword = |rng: &mut Rng, k: &str| match rng.below(3) {
        0 => k.to_string(),
        1 => k.to_lowercase(),
        _ => k.to_uppercase(),
    };
    let positions = case.mesh.vertices();
    let refs: Vec<i64> = positions.iter().map(|_| rng.pick(&TAGS)).collect();
    let mut vertices = vec![keyword(rng, "Vertices"), positions.len().to_string()];
    for (p, r) in positions.iter().zip(&refs) {
        vertices.extend([format!("{:e}", p.x), format!("{:e}", p.y), format!("{:e}", p.z), r.to_string()]);
    }
    let mut tets_written = Vec::new();
    let mut tets = vec![keyword(rng, "Tetrahedra"), case.mesh.num_tets().to_string()];
    for (t, &r) in case.mesh.tets().iter().zip(&case.regions) {
        let mut t = *t;
        if rng.chance(0.3) {
            t.swap(2, 3);
        }
        tets_written.push(t);
        tets.extend(t.iter().map(|v| (v + 1).to_string()));
        tets.push(r.to_string());
    }
    let mut triangles = vec![keyword(rng, "Triangles"), case.boundary.len().to_string()];
    for (f, r) in &case.boundary {
        triangles.extend(f.iter().map(|v| (v + 1).to_string()));
        triangles.push(r.to_string());
    }
    let mut sections = vec![vertices, tets, triangles];
    let mut skipped = Vec::new();
    for (key, width) in SKIPPED {
        if rng.chance(0.3) {
            let count = rng.below(3);
            let mut s = vec![keyword(rng, key), count.to_string()];
            s.extend((0..count * width).map(|_| (1 + rng.below(positions.len())).to_string()));
            skipped.push((key, count));
            sections.push(s);
        }
    }
    rng.shuffle(&mut sections);
    // `Dimension` must come before `Vertices`: put it first.
    words.extend([keyword(rng, "MeshVersionFormatted"), (1 + rng.below(4)).to_string()]);
    words.extend([keyword(rng, "Dimension"), "3".to_string()]);
    let mut notes = Vec::new();
    for s in &sections {
        if let Some(&(key, count)) = skipped.iter().find(|(k, _)| s[0].eq_ignore_ascii_case(k)) {
            notes.push(format!("skipped section `{key}` ({count} {})", if count == 1 { "entry" } else { "entries" }));
        }
        words.extend(s.iter().cloned());
    }
    if rng.chance(0.5) {
        words.push(keyword(rng, "End"));
    }
    let mut text = String::new();
    for w in words {
        text += &w;
        text += rng.pick(&[" ", " ", "\n", "\n", "\t", "  # comment\n", "\r\n", "\n\n"]);
    }
    let (mesh, report) = TetMesh::new(positions.to_vec(), tets_written).expect("the case is a valid mesh");
    let n = positions.len() as u64;
    let expected = TaggedMesh {
        mesh,
        report,
        tet_regions: case.regions.clone(),
        boundary: case.boundary.clone(),
        vertex_refs: Some(refs),
        vertex_ids: (1..=n).collect(),
        tet_entities: None,
        boundary_entities: None,
        skipped: notes,
        ten_node_tets: None,
    };
    (text, expected)
}

proptest! {
    #![proptest_config(config(48))]

    #[test]
    fn medit_files_of_random_meshes_read_back_exactly(case in tagged_case(true), seed in any::<u64>()) {
        let (text, expected) = write_varied(&case, &mut Rng::new(seed));
        let read = parse(text.as_bytes())?;
        prop_assert_eq!(read.as_ref().ok(), Some(&expected), "{:?}\n{}", read, text);
        let read = parse(&written(&case.mesh, &case.regions, &case.boundary))?.unwrap();
        prop_assert_eq!(&read.mesh, &case.mesh);
        prop_assert_eq!(&read.tet_regions, &case.regions);
        prop_assert_eq!(&read.boundary, &case.boundary);
        check_every_writer(&case.mesh)?;
    }

    #[test]
    fn damaged_medit_files_are_refused_or_read_consistently(
        case in tagged_case(true),
        seed in any::<u64>(),
        source in 0usize..4,
        edits in mutations(5),
    ) {
        let text = match source {
            0 => TWO_BLOCKS.to_string(),
            1 => BRACKET.to_string(),
            2 => String::from_utf8(written(&case.mesh, &case.regions, &case.boundary)).unwrap(),
            _ => write_varied(&case, &mut Rng::new(seed)).0,
        };
        match parse(&apply(text.as_bytes(), &edits))? {
            Ok(m) => {
                check_consistent(&m)?;
                check_round_trip(&m)?;
            }
            Err(e) => prop_assert!(e.to_string().starts_with("f.mesh"), "{}", e),
        }
    }
}

#[test]
fn absurd_medit_counts_are_refused_without_allocating() {
    let head = "MeshVersionFormatted 2\nDimension 3\n";
    for (body, start) in [
        ("Vertices\n1000000000\n0 0 0 0\n", "f.mesh line 6: expected a vertex coordinate, found end of file"),
        ("Tetrahedra 18446744073709551615\n1 2 3 4 0\n", "f.mesh line 5: expected a vertex number"),
        ("Triangles 1000000000 1 2 3 0\n", "f.mesh line 4: expected a vertex number"),
        ("Hexahedra 1000000000\n", "f.mesh line 4: expected 9 numbers per entry of `Hexahedra`"),
        ("Vertices 18446744073709551616\n", "f.mesh line 3: expected the number of entries of `Vertices`"),
    ] {
        let text = format!("{head}{body}");
        let err = refused_within(text.as_bytes(), 16 << 10, || parse_medit(&text, Path::new("f.mesh")));
        assert!(err.starts_with(start), "{err}");
    }
}
