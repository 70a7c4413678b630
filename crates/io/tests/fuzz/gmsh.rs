//! Gmsh `.msh` files: MSH 2.2 and 4.1, ASCII and binary (both byte orders).

use super::medit::check_consistent;
use super::meshes::{tagged_case, Rng, TaggedCase};
use super::mutate::{apply, mutations};
use super::{check_every_writer, config, guarded, refused_within};
use proptest::prelude::*;
use std::path::Path;
use tetfem_io::{parse_gmsh, write_gmsh41, IoError, TaggedMesh};
use tetfem_mesh::TetMesh;

const V22: &[u8] = include_bytes!("../data/two_blocks_v22.msh");
const V22_BINARY: &[u8] = include_bytes!("../data/two_blocks_v22_binary.msh");
const V41: &[u8] = include_bytes!("../data/two_blocks_v41.msh");
const V41_BINARY: &[u8] = include_bytes!("../data/two_blocks_v41_binary.msh");

fn parse(bytes: &[u8]) -> Result<Result<TaggedMesh, IoError>, TestCaseError> {
    guarded("parse_gmsh", bytes, || parse_gmsh(bytes, Path::new("f.msh")))
}

fn written(mesh: &TetMesh, regions: &[i64], boundary: &[([usize; 3], i64)]) -> Vec<u8> {
    let mut out = Vec::new();
    write_gmsh41(&mut out, mesh, Some(regions), Some(boundary)).unwrap();
    out
}

/// The values of a `.msh` file, as text records or binary words.
struct Out {
    bytes: Vec<u8>,
    /// `Some(big_endian)` for binary data.
    binary: Option<bool>,
}

impl Out {
    fn text(&mut self, s: &str) {
        self.bytes.extend_from_slice(s.as_bytes());
    }

    fn word(&mut self, ascii: String, le: &[u8], be: &[u8]) {
        match self.binary {
            None => {
                self.text(&ascii);
                self.bytes.push(b' ');
            }
            Some(false) => self.bytes.extend_from_slice(le),
            Some(true) => self.bytes.extend_from_slice(be),
        }
    }

    fn int(&mut self, v: i64) {
        let v = i32::try_from(v).expect("an int of the format");
        self.word(v.to_string(), &v.to_le_bytes(), &v.to_be_bytes());
    }

    fn size(&mut self, v: u64) {
        self.word(v.to_string(), &v.to_le_bytes(), &v.to_be_bytes());
    }

    fn double(&mut self, v: f64) {
        self.word(format!("{v:e}"), &v.to_le_bytes(), &v.to_be_bytes());
    }

    /// Ends an ASCII record (a line).
    fn end(&mut self) {
        if self.binary.is_none() {
            if self.bytes.last() == Some(&b' ') {
                self.bytes.pop();
            }
            self.bytes.push(b'\n');
        }
    }

    /// Starts the `$Name` marker of a section, on a line of its own also after binary data.
    fn section(&mut self, marker: &str) {
        if self.binary.is_some() {
            self.bytes.push(b'\n');
        }
        self.text(marker);
        self.bytes.push(b'\n');
    }
}

/// An element as the test writers lay it out.
struct Element {
    etype: i64,
    nodes: Vec<u64>,
    /// MSH 2.2: the physical group; MSH 4.1: the entity's.
    physical: i64,
    entity: i64,
}

/// A `.msh` file of `case` in the given version and encoding, written as Gmsh might: node
/// tags not contiguous, unreferenced nodes between the mesh's, point and line elements,
/// flipped tets, `$PhysicalNames` and unknown sections. Returns it with what reading it
/// must give.
fn write_varied(case: &TaggedCase, v4: bool, binary: Option<bool>, rng: &mut Rng) -> (Vec<u8>, TaggedMesh) {
    let mut out = Out { bytes: Vec::new(), binary: None };
    out.text(&format!("$MeshFormat\n{} {} 8\n", if v4 { "4.1" } else { "2.2" }, binary.is_some() as u8));
    if let Some(big) = binary {
        out.bytes.extend_from_slice(&if big { 1i32.to_be_bytes() } else { 1i32.to_le_bytes() });
        out.bytes.push(b'\n');
    }
    out.text("$EndMeshFormat\n");
    let mut notes = Vec::new();
    if rng.chance(0.3) {
        out.text("$PhysicalNames\n1\n3 1 \"a volume\"\n$EndPhysicalNames\n");
    }
    if rng.chance(0.3) {
        out.text("$Comments\nwritten by a test, $EndNodes is not here\n$EndComments\n");
        notes.push("skipped section `$Comments`".to_string());
    }

    // Node tags: distinct, increasing with gaps from a start that binary MSH 2.2 ints can hold.
    let positions = case.mesh.vertices();
    let extras = rng.below(3);
    let mut slots: Vec<Option<usize>> = (0..positions.len()).map(Some).collect();
    for _ in 0..extras {
        let at = rng.below(slots.len() + 1);
        slots.insert(at, None);
    }
    let mut tag = rng.pick(&[1u64, 1, 100, 1 << 30]) + if v4 && rng.chance(0.3) { 1 << 40 } else { 0 };
    let tags: Vec<u64> = slots
        .iter()
        .map(|_| {
            tag += 1 + rng.below(3) as u64;
            tag
        })
        .collect();
    let mut tag_of = vec![0; positions.len()];
    for (slot, &t) in slots.iter().zip(&tags) {
        if let Some(v) = slot {
            tag_of[*v] = t;
        }
    }
    let extra_tags: Vec<u64> = slots.iter().zip(&tags).filter(|(s, _)| s.is_none()).map(|(_, &t)| t).collect();

    // Elements: tets (some flipped), boundary triangles, and points and lines to skip.
    let mut written_tets = Vec::new();
    let mut elements = Vec::new();
    let volume_entity = |region: i64| 10 + region.rem_euclid(1000);
    let surface_entity = |tag: i64| 20 + tag.rem_euclid(1000);
    for (tet, &region) in case.mesh.tets().iter().zip(&case.regions) {
        let mut tet = *tet;
        if rng.chance(0.3) {
            tet.swap(2, 3);
        }
        written_tets.push(tet);
        elements.push(Element {
            etype: 4,
            nodes: tet.iter().map(|&v| tag_of[v]).collect(),
            physical: region,
            entity: volume_entity(region),
        });
    }
    for &(face, tag) in &case.boundary {
        elements.push(Element {
            etype: 2,
            nodes: face.iter().map(|&v| tag_of[v]).collect(),
            physical: tag,
            entity: surface_entity(tag),
        });
    }
    let (mut points, mut lines) = (0, 0);
    for _ in 0..rng.below(4) {
        let any_node = |rng: &mut Rng| {
            if !extra_tags.is_empty() && rng.chance(0.5) {
                rng.pick(&extra_tags)
            } else {
                tag_of[rng.below(positions.len())]
            }
        };
        let at = rng.below(elements.len() + 1);
        let element = if rng.chance(0.5) {
            points += 1;
            Element { etype: 15, nodes: vec![any_node(rng)], physical: 0, entity: 1 }
        } else {
            lines += 1;
            Element { etype: 1, nodes: vec![any_node(rng), any_node(rng)], physical: 0, entity: 1 }
        };
        elements.insert(at, element);
    }
    // The reader keeps elements in file order; skipped types are noted in type order.
    if lines > 0 {
        notes.push(format!("skipped {lines} line element{} (type 1)", if lines == 1 { "" } else { "s" }));
    }
    if points > 0 {
        notes.push(format!("skipped {points} point element{} (type 15)", if points == 1 { "" } else { "s" }));
    }
    let mut element_tag = rng.pick(&[1u64, 1, 1000]);

    out.binary = binary;
    let dim = |etype: i64| match etype {
        4 => 3,
        2 => 2,
        1 => 1,
        _ => 0,
    };
    if v4 {
        // Entities: one point and one curve for the skipped elements, then a surface per
        // boundary tag and a volume per region, each in its physical group (none for 0).
        let mut surfaces: Vec<i64> = case.boundary.iter().map(|b| b.1).collect();
        let mut volumes = case.regions.clone();
        for list in [&mut surfaces, &mut volumes] {
            list.sort_unstable();
            list.dedup();
        }
        out.section("$Entities");
        for n in [1, 1, surfaces.len(), volumes.len()] {
            out.size(n as u64);
        }
        out.end();
        out.int(1);
        (0..3).for_each(|_| out.double(0.0));
        out.size(0);
        out.end();
        out.int(1);
        (0..6).for_each(|_| out.double(0.0));
        out.size(0);
        out.size(0);
        out.end();
        for (tags, entity) in [(&surfaces, &surface_entity as &dyn Fn(i64) -> i64), (&volumes, &volume_entity)] {
            for &t in tags {
                out.int(entity(t));
                (0..6).for_each(|_| out.double(rng.any_finite()));
                if t == 0 {
                    out.size(0);
                } else {
                    out.size(1);
                    out.int(t);
                }
                out.size(0);
                out.end();
            }
        }
        out.section("$EndEntities");

        // Nodes in blocks of random length.
        let mut blocks = Vec::new();
        let mut start = 0;
        while start < slots.len() {
            let end = (start + 1 + rng.below(slots.len())).min(slots.len());
            blocks.push(start..end);
            start = end;
        }
        out.section("$Nodes");
        out.size(blocks.len() as u64);
        out.size(slots.len() as u64);
        out.size(tags[0]);
        out.size(*tags.last().unwrap());
        out.end();
        let extra_position = |rng: &mut Rng| [rng.any_finite(), rng.any_finite(), rng.any_finite()];
        for block in blocks {
            out.int(3);
            out.int(1);
            out.int(0);
            out.size(block.len() as u64);
            out.end();
            for &t in &tags[block.clone()] {
                out.size(t);
                out.end();
            }
            for slot in &slots[block] {
                let p = match slot {
                    Some(v) => [positions[*v].x, positions[*v].y, positions[*v].z],
                    None => extra_position(rng),
                };
                p.iter().for_each(|&c| out.double(c));
                out.end();
            }
        }
        out.section("$EndNodes");

        // Elements in blocks of one type on one entity, runs of consecutive elements.
        let mut runs: Vec<(usize, usize)> = Vec::new();
        for (i, e) in elements.iter().enumerate() {
            match runs.last_mut() {
                Some((s, end))
                    if elements[*s].etype == e.etype && elements[*s].entity == e.entity && rng.chance(0.8) =>
                {
                    *end = i + 1
                }
                _ => runs.push((i, i + 1)),
            }
        }
        out.section("$Elements");
        out.size(runs.len() as u64);
        out.size(elements.len() as u64);
        out.size(element_tag + 1);
        out.size(element_tag + elements.len() as u64);
        out.end();
        for (s, end) in runs {
            let e = &elements[s];
            out.int(dim(e.etype));
            out.int(e.entity);
            out.int(e.etype);
            out.size((end - s) as u64);
            out.end();
            for e in &elements[s..end] {
                element_tag += 1;
                out.size(element_tag);
                e.nodes.iter().for_each(|&n| out.size(n));
                out.end();
            }
        }
        out.section("$EndElements");
    } else {
        out.binary = None;
        out.section("$Nodes");
        out.text(&format!("{}\n", slots.len()));
        out.binary = binary;
        for (slot, &t) in slots.iter().zip(&tags) {
            out.int(t as i64);
            let p = match slot {
                Some(v) => [positions[*v].x, positions[*v].y, positions[*v].z],
                None => [rng.any_finite(), rng.any_finite(), rng.any_finite()],
            };
            p.iter().for_each(|&c| out.double(c));
            out.end();
        }
        out.section("$EndNodes");
        out.binary = None;
        out.section("$Elements");
        out.text(&format!("{}\n", elements.len()));
        out.binary = binary;
        // Binary elements come in groups of one type and tag count; ASCII ones carry both.
        let ntags = 2 + rng.below(2);
        let mut i = 0;
        while i < elements.len() {
            let mut end = i + 1;
            while end < elements.len() && elements[end].etype == elements[i].etype && rng.chance(0.8) {
                end += 1;
            }
            if binary.is_some() {
                out.int(elements[i].etype);
                out.int((end - i) as i64);
                out.int(ntags as i64);
            }
            for e in &elements[i..end] {
                element_tag += 1;
                out.int(element_tag as i64);
                if binary.is_none() {
                    out.int(e.etype);
                    out.int(ntags as i64);
                }
                out.int(e.physical);
                out.int(e.entity);
                (2..ntags).for_each(|_| out.int(7));
                e.nodes.iter().for_each(|&n| out.int(n as i64));
                out.end();
            }
            i = end;
        }
        out.section("$EndElements");
    }

    let (mesh, report) = TetMesh::new(positions.to_vec(), written_tets).expect("the case is a valid mesh");
    let expected = TaggedMesh {
        mesh,
        report,
        tet_regions: case.regions.clone(),
        boundary: case.boundary.clone(),
        vertex_refs: None,
        vertex_ids: tag_of,
        tet_entities: Some(case.regions.iter().map(|&r| volume_entity(r)).collect()),
        boundary_entities: Some(case.boundary.iter().map(|b| surface_entity(b.1)).collect()),
        skipped: notes,
        ten_node_tets: None,
    };
    (out.bytes, expected)
}

/// Our writer's file of an accepted mesh reads back the same.
fn check_round_trip(m: &TaggedMesh) -> Result<(), TestCaseError> {
    let mut out = Vec::new();
    if let Err(e) = write_gmsh41(&mut out, &m.mesh, Some(&m.tet_regions), Some(&m.boundary)) {
        return Err(TestCaseError::fail(format!("accepted, but our writer refuses it: {e}")));
    }
    let again = parse(&out)?;
    prop_assert!(again.is_ok(), "our own file is refused: {:?}", again);
    let again = again.unwrap();
    prop_assert_eq!(&again.mesh, &m.mesh);
    prop_assert_eq!(&again.tet_regions, &m.tet_regions);
    prop_assert_eq!(&again.boundary, &m.boundary);
    check_every_writer(&m.mesh)
}

fn encoding() -> impl Strategy<Value = (bool, Option<bool>)> {
    (any::<bool>(), prop_oneof![Just(None), Just(Some(false)), Just(Some(true))])
}

proptest! {
    #![proptest_config(config(48))]

    #[test]
    fn gmsh_files_of_random_meshes_read_back_exactly(
        case in tagged_case(false),
        (v4, binary) in encoding(),
        seed in any::<u64>(),
    ) {
        let (bytes, expected) = write_varied(&case, v4, binary, &mut Rng::new(seed));
        let read = parse(&bytes)?;
        prop_assert_eq!(read.as_ref().ok(), Some(&expected), "{:?}\n{}", read, String::from_utf8_lossy(&bytes));
        let read = parse(&written(&case.mesh, &case.regions, &case.boundary))?.unwrap();
        prop_assert_eq!(&read.mesh, &case.mesh);
        prop_assert_eq!(&read.tet_regions, &case.regions);
        prop_assert_eq!(&read.boundary, &case.boundary);
        prop_assert_eq!(read.vertex_ids, (1..=case.mesh.num_vertices() as u64).collect::<Vec<_>>());
    }

    #[test]
    fn damaged_gmsh_files_are_refused_or_read_consistently(
        case in tagged_case(false),
        (v4, binary) in encoding(),
        seed in any::<u64>(),
        source in 0usize..6,
        edits in mutations(5),
    ) {
        let data = match source {
            0 => V22.to_vec(),
            1 => V22_BINARY.to_vec(),
            2 => V41.to_vec(),
            3 => V41_BINARY.to_vec(),
            4 => written(&case.mesh, &case.regions, &case.boundary),
            _ => write_varied(&case, v4, binary, &mut Rng::new(seed)).0,
        };
        match parse(&apply(&data, &edits))? {
            Ok(m) => {
                check_consistent(&m)?;
                check_round_trip(&m)?;
            }
            Err(e) => prop_assert!(e.to_string().starts_with("f.msh"), "{}", e),
        }
    }
}

#[test]
fn absurd_gmsh_counts_are_refused_without_allocating() {
    let v2 = "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n";
    let v4 = "$MeshFormat\n4.1 0 8\n$EndMeshFormat\n";
    let le = |n: u64| n.to_le_bytes();
    let mut binary_nodes = b"$MeshFormat\n4.1 1 8\n\x01\x00\x00\x00\n$EndMeshFormat\n$Nodes\n".to_vec();
    for n in [1, 1_000_000_000, 1, 1_000_000_000] {
        binary_nodes.extend_from_slice(&le(n));
    }
    binary_nodes.extend_from_slice(&[3, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0]);
    binary_nodes.extend_from_slice(&le(1_000_000_000));
    let cases: Vec<(Vec<u8>, &str)> = vec![
        (
            format!("{v2}$Nodes\n1000000000\n1 0 0 0\n").into_bytes(),
            "f.msh line 7: expected a node tag, found end of file",
        ),
        (
            format!("{v2}$Nodes\n0\n$EndNodes\n$Elements\n1000000000\n1 4 2 0 0 1 2 3 4\n").into_bytes(),
            "f.msh line 10: expected an element tag, found end of file",
        ),
        (
            format!("{v4}$Nodes\n1 1000000000 1 1000000000\n3 1 0 1000000000\n1\n").into_bytes(),
            "f.msh line 8: expected a node tag, found end of file",
        ),
        (
            format!("{v4}$Elements\n1000000000 1000000000 1 1000000000\n").into_bytes(),
            "f.msh line 6: expected an entity dimension, found end of file",
        ),
        (
            format!("{v4}$Elements\n1 1 1 1\n3 1 4 1000000000\n").into_bytes(),
            "f.msh line 7: expected an element tag, found end of file",
        ),
        (
            format!("{v4}$Entities\n1000000000 0 0 0\n").into_bytes(),
            "f.msh line 6: expected an entity tag, found end of file",
        ),
        (binary_nodes, "f.msh byte 99: expected a node tag (8 bytes), found end of file"),
    ];
    for (data, start) in cases {
        let err = refused_within(&data, 16 << 10, || parse_gmsh(&data, Path::new("f.msh")));
        assert!(err.starts_with(start), "{err}");
    }
}
