//! Gmsh `.msh` reading and writing. `tests/data/two_blocks*` were written by Gmsh 4.15.2
//! (its Python module) from `tests/data/two_blocks.geo`: two unit cubes side by side, the
//! left one physical volume 1, the right one 7, the faces x = 0 and x = 2 physical surfaces
//! 3 and 4, plus a physical curve and point whose elements the reader skips.

use std::path::Path;
use tetfem_io::{parse_gmsh, parse_medit, write_gmsh41, IoError, TaggedMesh};
use tetfem_mesh::{box_mesh, BoxSplit, Vector3};

const V22: &[u8] = include_bytes!("data/two_blocks_v22.msh");
const V22_BINARY: &[u8] = include_bytes!("data/two_blocks_v22_binary.msh");
const V41: &[u8] = include_bytes!("data/two_blocks_v41.msh");
const V41_BINARY: &[u8] = include_bytes!("data/two_blocks_v41_binary.msh");
const MEDIT: &str = include_str!("data/two_blocks.mesh");

fn parse(text: &str) -> Result<TaggedMesh, IoError> {
    parse_gmsh(text.as_bytes(), Path::new("t.msh"))
}

fn message(text: &str) -> String {
    parse(text).unwrap_err().to_string()
}

fn bits(m: &TaggedMesh) -> Vec<[u64; 3]> {
    m.mesh.vertices().iter().map(|p| [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()]).collect()
}

#[test]
fn gmsh_fixtures_in_all_four_encodings_agree() {
    let v41 = parse_gmsh(V41, Path::new("two_blocks_v41.msh")).unwrap();
    assert_eq!(v41.mesh.num_vertices(), 23);
    assert_eq!(v41.mesh.num_tets(), 48);
    assert!((v41.mesh.total_volume() - 2.0).abs() < 1e-14);
    assert_eq!(v41.report.reoriented, 0);
    assert!(v41.report.unreferenced.is_empty());
    assert_eq!(v41.vertex_ids, (1..=23).collect::<Vec<u64>>());
    assert_eq!(v41.vertex_refs, None);
    // Regions follow the geometry: physical 1 left of x = 1, physical 7 right of it.
    for (t, &region) in v41.tet_regions.iter().enumerate() {
        let centroid: Vector3<f64> =
            v41.mesh.tets()[t].iter().map(|&v| v41.mesh.vertices()[v]).sum::<Vector3<f64>>() / 4.0;
        assert_eq!(region, if centroid.x < 1.0 { 1 } else { 7 }, "tet {t}");
    }
    assert_eq!(v41.tet_regions.iter().filter(|&&r| r == 1).count(), 24);
    assert_eq!(v41.tet_entities.as_ref().unwrap().iter().filter(|&&e| e == 2).count(), 24);
    assert_eq!(v41.boundary.len(), 8);
    for &(face, tag) in &v41.boundary {
        let x = if tag == 3 { 0.0 } else { 2.0 };
        assert!(face.iter().all(|&v| v41.mesh.vertices()[v].x == x), "{face:?} {tag}");
    }
    assert_eq!(v41.boundary.iter().filter(|&&(_, tag)| tag == 3).count(), 4);
    assert_eq!(v41.boundary_entities, Some(vec![1, 1, 1, 1, 7, 7, 7, 7]));
    assert_eq!(v41.skipped, ["skipped 1 line element (type 1)", "skipped 1 point element (type 15)"]);

    for (name, bytes) in [("v41 binary", V41_BINARY), ("v22", V22), ("v22 binary", V22_BINARY)] {
        let m = parse_gmsh(bytes, Path::new(name)).unwrap();
        assert_eq!(bits(&m), bits(&v41), "{name}");
        assert_eq!(m.mesh.tets(), v41.mesh.tets(), "{name}");
        assert_eq!(m.tet_regions, v41.tet_regions, "{name}");
        assert_eq!(m.tet_entities, v41.tet_entities, "{name}");
        assert_eq!(m.boundary, v41.boundary, "{name}");
        assert_eq!(m.boundary_entities, v41.boundary_entities, "{name}");
        assert_eq!(m.vertex_ids, v41.vertex_ids, "{name}");
        assert_eq!(m.skipped, v41.skipped, "{name}");
    }

    // Gmsh writes MEDIT references from the elementary entities by default.
    let medit = parse_medit(MEDIT, Path::new("two_blocks.mesh")).unwrap();
    assert_eq!(bits(&medit), bits(&v41));
    assert_eq!(medit.mesh.tets(), v41.mesh.tets());
    assert_eq!(Some(&medit.tet_regions), v41.tet_entities.as_ref());
    let faces: Vec<_> = medit.boundary.iter().map(|&(f, _)| f).collect();
    assert_eq!(faces, v41.boundary.iter().map(|&(f, _)| f).collect::<Vec<_>>());
    let refs: Vec<i64> = medit.boundary.iter().map(|&(_, r)| r).collect();
    assert_eq!(Some(&refs), v41.boundary_entities.as_ref());
    assert_eq!(medit.skipped, ["skipped section `Edges` (1 entry)"]);
}

/// MSH 4.1 with non-contiguous node tags, parametric nodes, a node no element uses, a
/// skipped line, a triangle in two physical groups and an unlisted section.
const V41_SMALL: &str = "$MeshFormat
4.1 0 8
$EndMeshFormat
$PhysicalNames
1
3 5 \"body\"
$EndPhysicalNames
$Entities
0 0 1 1
4 0 0 0 1 1 1 2 10 11 0
9 0 0 0 1 1 1 1 5 1 4
$EndEntities
$Nodes
2 6 10 90
3 9 0 4
10
20
30
40
0 0 0
1 0 0
0 1 0
0 0 1
2 4 1 2
90
50
0.5 0.5 0 0.5 0.5
7 7 7 0.1 0.2
$EndNodes
$Comments
see $EndComments here
$EndComments
$Elements
3 3 1 3
3 9 4 1
1 10 30 20 40
2 4 2 1
2 10 20 30
1 4 1 1
3 10 50
$EndElements
";

#[test]
fn msh41_maps_tags_and_drops_unused_nodes() {
    let m = parse(V41_SMALL).unwrap();
    // Node 90 is used by nothing and 50 only by a skipped line: both are dropped.
    assert_eq!(m.vertex_ids, vec![10, 20, 30, 40]);
    assert_eq!(m.mesh.vertices(), &[Vector3::zeros(), Vector3::x(), Vector3::y(), Vector3::z()]);
    // Written negatively oriented, so re-oriented; its region stays.
    assert_eq!(m.report.reoriented, 1);
    assert_eq!(m.mesh.tets(), &[[0, 2, 3, 1]]);
    assert!((m.mesh.total_volume() - 1.0 / 6.0).abs() < 1e-15);
    assert_eq!(m.tet_regions, vec![5]);
    assert_eq!(m.tet_entities, Some(vec![9]));
    assert_eq!(m.boundary, vec![([0, 1, 2], 10), ([0, 1, 2], 11)]);
    assert_eq!(m.boundary_entities, Some(vec![4, 4]));
    assert_eq!(m.skipped, ["skipped section `$Comments`", "skipped 1 line element (type 1)"]);
}

const V22_SMALL: &str = "$MeshFormat
2.2 0 8
$EndMeshFormat
$Nodes
5
1 0 0 0
2 1 0 0
3 0 1 0
4 0 0 1
5 1 1 1
$EndNodes
$Elements
5
1 4 2 3 1 1 2 3 4
2 4 2 8 1 1 2 3 4
3 2 0 2 3 4
4 4 3 3 2 0 2 3 4 5
5 9 2 1 1 1 2 3 4 5 2
$EndElements
";

#[test]
fn msh22_drops_repeated_tets_and_reads_untagged_elements() {
    let m = parse(V22_SMALL).unwrap();
    assert_eq!(m.mesh.num_tets(), 2);
    assert_eq!(m.tet_regions, vec![3, 3]);
    assert_eq!(m.tet_entities, Some(vec![1, 2]));
    // The 6-node triangle counts by its corners.
    assert_eq!(m.boundary, vec![([1, 2, 3], 0), ([0, 1, 2], 1)]);
    assert_eq!(m.boundary_entities, Some(vec![0, 1]));
    assert_eq!(
        m.skipped,
        [
            "read 1 6-node triangle (type 9) as 3-node triangles on their corners",
            "dropped 1 repeated tetrahedron (MSH 2.2 writes an element once per physical group; the first is kept)",
        ]
    );
    assert_eq!(m.ten_node_tets, None);
    assert!((m.mesh.total_volume() - (1.0 / 6.0 + 1.0 / 3.0)).abs() < 1e-15);
}

#[test]
fn header_errors_name_the_line() {
    let with_header = |h: &str| V22_SMALL.replacen("2.2 0 8", h, 1);
    assert_eq!(message(&with_header("3.0 0 8")), "t.msh line 2: expected MSH version 2.2 or 4.1, found `3.0`");
    assert_eq!(
        message(&with_header("2.2 0 4")),
        "t.msh line 2: expected data size 8 (the size of a double and of a size_t), found 4"
    );
    assert_eq!(message(&with_header("2.2 2 8")), "t.msh line 2: expected the file type from 0 to 1, found 2");
    assert_eq!(
        message(&with_header("2.2 0 8 x")),
        "t.msh line 2: expected the end of the line after the version, file type and data size, found `x`"
    );
    assert_eq!(
        message("solid x\n"),
        "t.msh line 1: expected `$MeshFormat` (the start of a Gmsh .msh file), found `solid` and more on the line"
    );
    assert_eq!(message(""), "t.msh line 1: expected `$MeshFormat` (the start of a Gmsh .msh file), found end of file");
    assert_eq!(message("$MeshFormat\n4.1 0 8\n"), "t.msh line 3: expected `$EndMeshFormat`, found end of file");
}

#[test]
fn data_errors_name_the_line() {
    let cut = &V22_SMALL[..V22_SMALL.find("4 0 0 1").unwrap()];
    assert_eq!(message(cut), "t.msh line 9: expected a node tag, found end of file");
    let cut = &V22_SMALL[..V22_SMALL.find("0 0 1\n").unwrap()];
    assert_eq!(message(cut), "t.msh line 9: expected a node coordinate, found end of file");
    assert_eq!(
        message(&V22_SMALL.replace("2 1 0 0", "2 1 0 0x")),
        "t.msh line 7: expected a node coordinate, found `0x`"
    );
    assert_eq!(
        message(&V22_SMALL.replace("2 1 0 0", "2 1 0")),
        "t.msh line 7: expected a node coordinate, found end of line"
    );
    assert_eq!(
        message(&V22_SMALL.replace("2 1 0 0", "2 1 0 inf")),
        "t.msh line 7: expected a finite node coordinate, found inf"
    );
    assert_eq!(
        message(&V22_SMALL.replace("\n2 1 0 0", "\n1 1 0 0")),
        "t.msh line 7: expected a node tag not used before, found 1 again"
    );
    assert_eq!(
        message(&V22_SMALL.replace("0 2 3 4 5\n", "0 2 3 4 9\n")),
        "t.msh line 17: expected a node tag listed in `$Nodes`, found node 9 (in element 4)"
    );
    assert_eq!(
        message(&V22_SMALL.replace("3 2 0 2 3 4", "3 2 0 2 3 4 5")),
        "t.msh line 16: expected 3 node tags for a triangle (element type 2), found 4 in element 3"
    );
    assert_eq!(
        message(&V22_SMALL.replace("$EndNodes", "$EndNode")),
        "t.msh line 11: expected `$EndNodes`, found `$EndNode`"
    );
    assert_eq!(
        message(&V22_SMALL.replace("$Elements\n5", "$Elements\nfive")),
        "t.msh line 13: expected the number of elements, found `five`"
    );
    let no_elements = &V22_SMALL[..V22_SMALL.find("$Elements").unwrap()];
    assert_eq!(message(no_elements), "t.msh line 12: expected an `$Elements` section, found end of file");
    assert_eq!(message(&format!("{V22_SMALL}$Foo\n")), "t.msh line 21: expected `$EndFoo`, found end of file");
    assert_eq!(
        message(&format!("{V22_SMALL}junk\n")),
        "t.msh line 20: expected a section such as `$Nodes`, found `junk`"
    );
    // Blocks must hold what their headers say. (Header totals are not checked: Gmsh's
    // own are not always right.)
    assert!(parse(&V41_SMALL.replace("2 6 10 90", "2 7 10 90")).is_ok());
    assert_eq!(
        message(&V41_SMALL.replace("3 9 4 1", "3 9 4 2")),
        "t.msh line 37: expected 4 node tags for a tetrahedron (element type 4), found 3 in element 2"
    );
}

#[test]
fn invalid_meshes_name_the_element() {
    // Tet 4 of V22_SMALL made flat: all four nodes in the plane z = 0.
    let flat = V22_SMALL.replace("5 1 1 1", "5 1 1 0").replace("0 2 3 4 5", "0 1 2 3 5");
    let err = parse(&flat).unwrap_err();
    assert!(matches!(err, IoError::Mesh { line: Some(17), element: Some(4), .. }), "{err:?}");
    assert!(err.to_string().starts_with("t.msh line 17 (element 4): tet 1 is degenerate"), "{err}");
    let only_lines = "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$Nodes\n2\n1 0 0 0\n2 1 0 0\n$EndNodes\n$Elements\n1\n1 1 0 1 2\n$EndElements\n";
    assert_eq!(message(only_lines), "t.msh: the mesh is empty (0 vertices, 0 tets)");
}

#[test]
fn binary_errors_name_the_byte_offset() {
    let nodes = V41_BINARY.windows(7).position(|w| w == b"$Nodes\n").unwrap() + 7;
    // The header is four size_t; the third is cut.
    let err = parse_gmsh(&V41_BINARY[..nodes + 20], Path::new("b.msh")).unwrap_err();
    assert_eq!(
        err.to_string(),
        format!(
            "b.msh byte {}: expected the smallest node tag (8 bytes), found end of file (4 bytes left)",
            nodes + 16
        )
    );
    assert!(matches!(err, IoError::Binary { offset, .. } if offset == nodes as u64 + 16));
    // A byte order mark that is neither 1 nor byte-swapped 1.
    let mut bad = V41_BINARY.to_vec();
    bad[20] = 2;
    assert_eq!(
        parse_gmsh(&bad, Path::new("b.msh")).unwrap_err().to_string(),
        "b.msh byte 20: expected the integer 1 that gives the byte order, found bytes 02 00 00 00"
    );
    // An element type Gmsh does not define cannot be read past: its node count is unknown.
    let elements = V22_BINARY.windows(10).position(|w| w == b"$Elements\n").unwrap() + 10;
    let header = elements + V22_BINARY[elements..].iter().position(|&b| b == b'\n').unwrap() + 1;
    let mut bad = V22_BINARY.to_vec();
    bad[header..header + 4].copy_from_slice(&77i32.to_le_bytes());
    assert_eq!(
        parse_gmsh(&bad, Path::new("b.msh")).unwrap_err().to_string(),
        format!(
            "b.msh byte {header}: expected a Gmsh element type (1 to 31, 92 or 93), found element type 77 (unknown)"
        )
    );
    // Every cut of the binary files gives an error, never a panic or a partial mesh.
    for data in [V22_BINARY, V41_BINARY] {
        for cut in (0..data.len() - 1).step_by(7) {
            assert!(parse_gmsh(&data[..cut], Path::new("b.msh")).is_err(), "cut at {cut}");
        }
    }
}

#[test]
fn big_endian_binary_reads_the_same() {
    // MSH 2.2 binary of one tet, written big-endian by hand as the manual describes.
    let mut file = b"$MeshFormat\n2.2 1 8\n".to_vec();
    file.extend(1i32.to_be_bytes());
    file.extend(b"\n$EndMeshFormat\n$Nodes\n4\n");
    for (tag, p) in [(1i32, [0.0, 0.0, 0.0]), (2, [1.0, 0.0, 0.0]), (3, [0.0, 1.0, 0.0]), (4, [0.0, 0.0, 1.0])] {
        file.extend(tag.to_be_bytes());
        p.iter().for_each(|c: &f64| file.extend(c.to_be_bytes()));
    }
    file.extend(b"\n$EndNodes\n$Elements\n1\n");
    for v in [4i32, 1, 2, 1, 6, 9, 1, 2, 3, 4] {
        file.extend(v.to_be_bytes());
    }
    file.extend(b"\n$EndElements\n");
    let m = parse_gmsh(&file, Path::new("be.msh")).unwrap();
    assert_eq!(m.mesh.vertices(), &[Vector3::zeros(), Vector3::x(), Vector3::y(), Vector3::z()]);
    assert_eq!(m.mesh.tets(), &[[0, 1, 2, 3]]);
    assert_eq!(m.tet_regions, vec![6]);
    assert_eq!(m.tet_entities, Some(vec![9]));
}

#[test]
fn written_msh41_reads_back_exactly() {
    let mesh = box_mesh([4, 3, 3], 0.1, BoxSplit::Conforming).unwrap();
    // Awkward coordinates that only exact formatting gets back.
    let positions: Vec<Vector3<f64>> = mesh.vertices().iter().map(|p| p.map(|c| (c / 3.0).sin() * 1e-7 + c)).collect();
    let (mesh, _) = tetfem_mesh::TetMesh::new(positions, mesh.tets().to_vec()).unwrap();
    let regions: Vec<i64> = (0..mesh.num_tets()).map(|t| [1, 7, 1, 0][t % 4]).collect();
    let boundary: Vec<([usize; 3], i64)> =
        mesh.boundary_faces().into_iter().enumerate().map(|(i, f)| (f, (i % 3) as i64 + 2)).collect();
    let mut out = Vec::new();
    write_gmsh41(&mut out, &mesh, Some(&regions), Some(&boundary)).unwrap();
    let back = parse_gmsh(&out, Path::new("w.msh")).unwrap();
    assert_eq!(back.mesh.tets(), mesh.tets());
    assert_eq!(back.mesh.vertices().len(), mesh.num_vertices());
    for (a, b) in back.mesh.vertices().iter().zip(mesh.vertices()) {
        assert_eq!(a.map(f64::to_bits), b.map(f64::to_bits));
    }
    assert_eq!(back.tet_regions, regions);
    assert_eq!(back.boundary, boundary);
    assert_eq!(back.report.reoriented, 0);
    assert!(back.skipped.is_empty());
    // Entities are numbered in increasing tag order: regions 0, 1, 7 are volumes 1, 2, 3.
    let expected_entities: Vec<i64> = regions
        .iter()
        .map(|r| match r {
            0 => 1,
            1 => 2,
            _ => 3,
        })
        .collect();
    assert_eq!(back.tet_entities, Some(expected_entities));

    // Without tags, everything reads back as 0.
    let mut out = Vec::new();
    write_gmsh41(&mut out, &mesh, None, None).unwrap();
    let back = parse_gmsh(&out, Path::new("w.msh")).unwrap();
    assert_eq!(back.tet_regions, vec![0; mesh.num_tets()]);
    assert!(back.boundary.is_empty());
}

#[test]
fn gmsh_writer_rejects_mismatched_tags() {
    let mesh = box_mesh([2, 2, 2], 1.0, BoxSplit::Conforming).unwrap();
    let mut out = Vec::new();
    let err = write_gmsh41(&mut out, &mesh, Some(&[1, 2]), None).unwrap_err();
    assert_eq!(err.kind(), std::io::ErrorKind::InvalidInput);
    assert_eq!(err.to_string(), "2 tet regions for 5 tets");
    let err = write_gmsh41(&mut out, &mesh, None, Some(&[([0, 1, 8], 1)])).unwrap_err();
    assert_eq!(err.to_string(), "boundary triangle 0 [0, 1, 8] is out of range for 8 vertices");
    let err = write_gmsh41(&mut out, &mesh, Some(&[1, 2, 3, 4, 1 << 40]), None).unwrap_err();
    assert_eq!(err.to_string(), "tag 1099511627776 does not fit a Gmsh physical tag (a 32-bit int)");
    assert!(out.is_empty());
}

const ORDER2_V22: &[u8] = include_bytes!("data/two_blocks_order2_v22.msh");
const ORDER2_V22_BINARY: &[u8] = include_bytes!("data/two_blocks_order2_v22_binary.msh");
const ORDER2_V41: &[u8] = include_bytes!("data/two_blocks_order2_v41.msh");
const ORDER2_V41_BINARY: &[u8] = include_bytes!("data/two_blocks_order2_v41_binary.msh");
const CYLINDER_ORDER2: &[u8] = include_bytes!("data/cylinder_order2_v41.msh");

#[test]
fn ten_node_tets_read_as_their_corners_in_all_four_encodings() {
    // Gmsh made these from the same first-order mesh as two_blocks*.msh (setOrder(2)):
    // the corner mesh, its tags and its boundary are that mesh's, bit for bit.
    let linear = parse_gmsh(V41, Path::new("two_blocks_v41.msh")).unwrap();
    for (name, bytes) in
        [("v22", ORDER2_V22), ("v22 binary", ORDER2_V22_BINARY), ("v41", ORDER2_V41), ("v41 binary", ORDER2_V41_BINARY)]
    {
        let m = parse_gmsh(bytes, Path::new(name)).unwrap();
        assert_eq!(bits(&m), bits(&linear), "{name}");
        assert_eq!(m.mesh.tets(), linear.mesh.tets(), "{name}");
        // Gmsh renumbers the nodes when it adds the edge nodes.
        assert_eq!(m.vertex_ids.len(), 23, "{name}");
        assert_eq!(m.tet_regions, linear.tet_regions, "{name}");
        assert_eq!(m.tet_entities, linear.tet_entities, "{name}");
        // The 6-node boundary triangles give the 3-node ones' faces and tags.
        assert_eq!(m.boundary, linear.boundary, "{name}");
        assert_eq!(m.boundary_entities, linear.boundary_entities, "{name}");
        let ten = m.ten_node_tets.unwrap();
        assert_eq!(ten.count, 48, "{name}");
        // Flat faces: Gmsh puts every edge node at its edge's midpoint.
        assert!(ten.max_offset < 1e-15, "{name}: {ten:?}");
        assert_eq!(
            m.skipped,
            [
                "skipped 1 3-node line element (type 8)",
                "skipped 1 point element (type 15)",
                "read 48 10-node tetrahedra (type 11) as 4-node tets on their corners; their edge nodes lie at the \
                 edge midpoints",
                "read 8 6-node triangles (type 9) as 3-node triangles on their corners",
            ],
            "{name}"
        );
    }
}

#[test]
fn curved_ten_node_tets_are_measured() {
    // A cylinder of radius 0.5 meshed by Gmsh at order 2: edge nodes on the curved surface
    // lie on the cylinder, off the straight edges' midpoints.
    let m = parse_gmsh(CYLINDER_ORDER2, Path::new("cylinder_order2_v41.msh")).unwrap();
    let ten = m.ten_node_tets.unwrap();
    assert_eq!(ten.count, m.mesh.num_tets());
    assert!(ten.max_offset > 1e-3 && ten.max_offset < 0.2, "{ten:?}");
    let note = &m.skipped[0];
    assert!(note.contains("their edges are curved"), "{note}");
    assert!(note.contains(&format!("(element {})", ten.worst_element)), "{note}");
    // The corner mesh is inscribed in the cylinder, so its volume is a little less than π/4.
    let volume = m.mesh.total_volume();
    assert!(volume < std::f64::consts::FRAC_PI_4 && volume > 0.9 * std::f64::consts::FRAC_PI_4, "{volume}");
}

/// One 10-node tet on the unit corner, in MSH 2.2, edge nodes at the midpoints in Gmsh's
/// order (0-1, 1-2, 2-0, 3-0, 3-2, 3-1), written after a 4-node tet on the same face.
const V22_TET10: &str = "$MeshFormat
2.2 0 8
$EndMeshFormat
$Nodes
11
1 0 0 0
2 1 0 0
3 0 1 0
4 0 0 1
5 0.5 0 0
6 0.5 0.5 0
7 0 0.5 0
8 0 0 0.5
9 0 0.5 0.5
10 0.5 0 0.5
11 0 0 -1
$EndNodes
$Elements
2
1 4 2 1 1 1 3 2 11
2 11 2 1 1 1 2 3 4 5 6 7 8 9 10
$EndElements
";

#[test]
fn ten_node_tets_keep_file_order_and_check_edge_nodes() {
    let m = parse(V22_TET10).unwrap();
    assert_eq!(m.mesh.num_tets(), 2);
    assert_eq!(m.vertex_ids, vec![1, 2, 3, 4, 11]);
    assert_eq!(m.mesh.tets()[1], [0, 1, 2, 3]);
    assert_eq!(m.ten_node_tets.unwrap().count, 1);
    assert_eq!(m.ten_node_tets.unwrap().max_offset, 0.0);
    // Gmsh's last two edges are 3-2 and 3-1: swapped (as VTK orders them), nodes 9 and 10
    // are each off their edge's midpoint by half an edge.
    let swapped = V22_TET10.replace("5 6 7 8 9 10\n", "5 6 7 8 10 9\n");
    let ten = parse(&swapped).unwrap().ten_node_tets.unwrap();
    assert!((ten.max_offset - 0.5).abs() < 1e-15, "{ten:?}");
    assert_eq!(ten.worst_element, 2);
    assert_eq!(
        message(&V22_TET10.replace("5 6 7 8 9 10\n", "5 6 7 8 9 12\n")),
        "t.msh line 21: expected a node tag listed in `$Nodes`, found node 12 (in element 2)"
    );
}

#[test]
fn malformed_or_unknown_elements_are_errors_naming_the_line() {
    // A 10-node tet with four nodes.
    assert_eq!(
        message(&V22_TET10.replace("1 2 3 4 5 6 7 8 9 10", "1 2 3 4")),
        "t.msh line 21: expected 10 node tags for a 10-node tetrahedron (element type 11), found 4 in element 2"
    );
    // A type Gmsh does not define.
    assert_eq!(
        message(&V22_SMALL.replace("3 2 0 2 3 4", "3 999 0 2 3 4")),
        "t.msh line 16: expected a Gmsh element type (1 to 31, 92 or 93), found element 3 of type 999 (unknown)"
    );
    // A volume element that is not a tet would cut the solid if it were left out.
    let hex = V22_SMALL.replace("3 2 0 2 3 4", "3 5 0 1 2 3 4 5 1 2 3");
    assert_eq!(
        message(&hex),
        "t.msh line 16: expected tetrahedra (element type 4 or 11) as the volume elements: tetfem meshes solids \
         with tets only, found element 3 of type 5 (hexahedron)"
    );
    // MSH 4.1: the block header names the type; each element line must hold its nodes.
    assert_eq!(
        message(&V41_SMALL.replace("2 4 2 1\n", "2 4 999 1\n")),
        "t.msh line 37: expected a Gmsh element type (1 to 31, 92 or 93), found element type 999 (unknown)"
    );
    assert_eq!(
        message(&V41_SMALL.replace("3 9 4 1\n1 10 30 20 40", "3 9 11 1\n1 10 30 20 40")),
        "t.msh line 36: expected 10 node tags for a 10-node tetrahedron (element type 11), found 4 in element 1"
    );
    assert_eq!(
        message(&V41_SMALL.replace("3 9 4 1\n", "3 9 7 1\n")),
        "t.msh line 35: expected tetrahedra (element type 4 or 11) as the volume elements: tetfem meshes solids \
         with tets only, found element type 7 (pyramid)"
    );
    assert_eq!(
        message(&V41_SMALL.replace("1 10 30 20 40", "1 10 30 20")),
        "t.msh line 36: expected 4 node tags for a tetrahedron (element type 4), found 3 in element 1"
    );
    // Binary MSH 2.2: a hexahedron block is refused at its header.
    let elements = V22_BINARY.windows(10).position(|w| w == b"$Elements\n").unwrap() + 10;
    let header = elements + V22_BINARY[elements..].iter().position(|&b| b == b'\n').unwrap() + 1;
    let mut bad = V22_BINARY.to_vec();
    bad[header..header + 4].copy_from_slice(&5i32.to_le_bytes());
    let err = parse_gmsh(&bad, Path::new("b.msh")).unwrap_err().to_string();
    assert!(err.starts_with(&format!("b.msh byte {header}: expected tetrahedra (element type 4 or 11)")), "{err}");
}
