use std::path::Path;
use tetfem_io::{
    parse_tetgen, parse_tetgen_faces, read_tetgen_base, read_tetgen_faces, write_atomic, write_tetgen_ele,
    write_tetgen_node, IoError,
};
use tetfem_mesh::{box_mesh, BoxSplit, MeshError, Vector3};

const UNIT_NODE_1: &str = "4 3 0 0\n1 0 0 0\n2 1 0 0\n3 0 1 0\n4 0 0 1\n";
const UNIT_ELE_1: &str = "1 4 0\n1 1 2 3 4\n";

fn parse(node: &str, ele: &str) -> Result<tetfem_io::TetGenMesh, IoError> {
    parse_tetgen(node, Path::new("t.node"), ele, Path::new("t.ele"))
}

fn message(node: &str, ele: &str) -> String {
    parse(node, ele).unwrap_err().to_string()
}

#[test]
fn comments_blank_lines_and_crlf_are_skipped() {
    let node = "# a unit tet\n\n4  3  0  0   # header\r\n  1 0 0 0\r\n\n2 1 0 0 # x\n# between\n3 0 1 0\n4 0 0 1\n#end";
    let ele = "\n# tets\n1 4 0\n\n1 1 2 3 4 # only one\n\n";
    let m = parse(node, ele).unwrap();
    assert_eq!(m.first_index, 1);
    assert_eq!(m.mesh.num_vertices(), 4);
    assert_eq!(m.mesh.tets(), &[[0, 1, 2, 3]]);
    assert!((m.mesh.total_volume() - 1.0 / 6.0).abs() < 1e-15);
    assert_eq!(m.node_markers, None);
    assert_eq!(m.quadratic_nodes, None);
    assert_eq!(m.node_attributes, vec![Vec::<f64>::new(); 4]);
    assert_eq!(m.tet_attributes, vec![Vec::<f64>::new()]);
}

#[test]
fn zero_based_files_and_reorientation() {
    let node = "4 3 0 0\n0 0 0 0\n1 1 0 0\n2 0 1 0\n3 0 0 1\n";
    // Negatively oriented in the file: repaired and reported.
    let m = parse(node, "1 4 0\n0 0 2 1 3\n").unwrap();
    assert_eq!(m.first_index, 0);
    assert_eq!(m.report.reoriented, 1);
    assert_eq!(m.mesh.tets(), &[[0, 2, 3, 1]]);
}

#[test]
fn header_defaults_follow_tetgen() {
    let m = parse("4\n1 0 0 0\n2 1 0 0\n3 0 1 0\n4 0 0 1\n", "1\n1 1 2 3 4\n").unwrap();
    assert_eq!(m.mesh.num_tets(), 1);
}

#[test]
fn attributes_and_markers() {
    let node = "5 3 2 1\n1 0 0 0 0.5 7 1\n2 1 0 0 1.5 8 0\n3 0 1 0 2.5 9 -2\n4 0 0 1 3.5 10 1\n5 1 1 1 4.5 11 0\n";
    let ele = "2 4 1\n1 1 2 3 4 -1\n2 2 3 4 5 2.5e0\n";
    let m = parse(node, ele).unwrap();
    assert_eq!(m.node_attributes[2], vec![2.5, 9.0]);
    assert_eq!(m.node_markers, Some(vec![1, 0, -2, 1, 0]));
    assert_eq!(m.tet_attributes, vec![vec![-1.0], vec![2.5]]);
    assert!(m.report.unreferenced.is_empty());
}

#[test]
fn ten_node_elements() {
    // Corners of the unit tet, then the six edge midpoints.
    let mut node = String::from("10 3 0 0\n1 0 0 0\n2 1 0 0\n3 0 1 0\n4 0 0 1\n");
    for (i, p) in ["0.5 0 0", "0.5 0.5 0", "0 0.5 0", "0 0 0.5", "0.5 0 0.5", "0 0.5 0.5"].iter().enumerate() {
        node += &format!("{} {p}\n", i + 5);
    }
    let m = parse(&node, "1 10 0\n1 1 2 3 4 5 6 7 8 9 10\n").unwrap();
    assert_eq!(m.mesh.tets(), &[[0, 1, 2, 3]]);
    assert_eq!(m.quadratic_nodes, Some(vec![[4, 5, 6, 7, 8, 9]]));
    assert_eq!(m.report.unreferenced, vec![4, 5, 6, 7, 8, 9]);
    let err = message(&node, "1 10 0\n1 1 2 3 4 5 6 7 8 9 11\n");
    assert_eq!(err, "t.ele line 2: expected a vertex index from 1 to 10, found `11`");
    let err = message(&node, "1 10 0\n1 1 2 3 4 5 6 7 8 9\n");
    assert_eq!(err, "t.ele line 2: expected 11 integers (index and 10 vertices), found 10");
}

#[test]
fn truncated_files_name_the_line_after_the_end() {
    let err = message("4 3 0 0\n1 0 0 0\n2 1 0 0\n", UNIT_ELE_1);
    assert_eq!(err, "t.node line 4: expected 4 numbers (index, x, y, z), found end of file");
    let err = message(UNIT_NODE_1, "2 4 0\n1 1 2 3 4\n# no second tet\n");
    assert_eq!(err, "t.ele line 4: expected 5 integers (index and 4 vertices), found end of file");
    let err = message("", UNIT_ELE_1);
    assert!(err.starts_with("t.node line 1: expected a header"), "{err}");
}

#[test]
fn short_and_long_lines() {
    let err = message(UNIT_NODE_1, "1 4 0\n1 1 2\n");
    assert_eq!(err, "t.ele line 2: expected 5 integers (index and 4 vertices), found 3");
    let err = message(UNIT_NODE_1, "1 4 1\n1 1 2 3 4\n");
    assert_eq!(err, "t.ele line 2: expected 6 numbers (index, 4 vertices and 1 attribute), found 5");
    let err = message("4 3 0 1\n1 0 0 0\n", UNIT_ELE_1);
    assert_eq!(err, "t.node line 2: expected 5 numbers (index, x, y, z, boundary marker), found 4");
    let err = message(UNIT_NODE_1, "1 4 0\n1 1 2 3 4\n2 1 2 3 4\n");
    assert_eq!(err, "t.ele line 3: expected end of file after 1 element, found `2 1 2 3 4`");
}

#[test]
fn bad_numbers() {
    let err = message("4 3 0 0\n1 0 0 0\n2 1 zero 0\n3 0 1 0\n4 0 0 1\n", UNIT_ELE_1);
    assert_eq!(err, "t.node line 3: expected a finite coordinate, found `zero`");
    let err = message("4 3 0 0\n1 0 0 0\n2 1 nan 0\n3 0 1 0\n4 0 0 1\n", UNIT_ELE_1);
    assert_eq!(err, "t.node line 3: expected a finite coordinate, found `nan`");
    let err = message(UNIT_NODE_1, "1 4 0\n1 1 2 3.0 4\n");
    assert_eq!(err, "t.ele line 2: expected a vertex index from 1 to 4, found `3.0`");
    let err = message("4 2 0 0\n", UNIT_ELE_1);
    assert_eq!(err, "t.node line 1: expected dimension 3, found 2");
    let err = message(UNIT_NODE_1, "1 8 0\n");
    assert_eq!(err, "t.ele line 1: expected 4 or 10 nodes per tet, found 8");
    let err = message("four 3 0 0\n", UNIT_ELE_1);
    assert!(err.starts_with("t.node line 1: expected a header"), "{err}");
    assert!(err.ends_with("found `four`"), "{err}");
}

#[test]
fn index_out_of_range() {
    let err = message(UNIT_NODE_1, "1 4 0\n1 1 2 3 5\n");
    assert_eq!(err, "t.ele line 2: expected a vertex index from 1 to 4, found `5`");
    let err = message(UNIT_NODE_1, "1 4 0\n1 0 2 3 4\n");
    assert_eq!(err, "t.ele line 2: expected a vertex index from 1 to 4, found `0`");
    let err = message(UNIT_NODE_1, "1 4 0\n1 -1 2 3 4\n");
    assert_eq!(err, "t.ele line 2: expected a vertex index from 1 to 4, found `-1`");
}

#[test]
fn non_consecutive_indices() {
    let err = message("4 3 0 0\n1 0 0 0\n2 1 0 0\n4 0 1 0\n5 0 0 1\n", UNIT_ELE_1);
    assert_eq!(err, "t.node line 4: expected point index 3, found 4");
    let err = message("4 3 0 0\n2 0 0 0\n", UNIT_ELE_1);
    assert_eq!(err, "t.node line 2: expected first point index 0 or 1, found 2");
    let node = "5 3 0 0\n1 0 0 0\n2 1 0 0\n3 0 1 0\n4 0 0 1\n5 1 1 1\n";
    let err = message(node, "2 4 0\n1 1 2 3 4\n3 2 3 4 5\n");
    assert_eq!(err, "t.ele line 3: expected element index 2, found 3");
}

#[test]
fn mesh_errors_name_the_ele_file_line_and_element() {
    let node = "5 3 0 0\n1 0 0 0\n2 1 0 0\n3 0 1 0\n4 0 0 1\n5 1 1 0\n";
    // Element 2 is flat: vertex 5 lies in the plane of vertices 1, 2, 3.
    let err = parse(node, "2 4 0\n1 1 2 3 4\n# flat\n2 1 2 3 5\n").unwrap_err();
    match &err {
        IoError::Mesh { line, element, source, .. } => {
            assert_eq!((*line, *element), (Some(4), Some(2)));
            assert!(matches!(source, MeshError::DegenerateTet { tet: 1, .. }));
        }
        other => panic!("{other:?}"),
    }
    let msg = err.to_string();
    assert!(msg.starts_with("t.ele line 4 (element 2): tet 1 is degenerate"), "{msg}");
    let err = message(UNIT_NODE_1, "1 4 0\n1 1 2 3 1\n");
    assert_eq!(err, "t.ele line 2: expected 4 distinct corner vertices, found vertex 1 twice");
    let err = message(UNIT_NODE_1, "0 4 0\n");
    assert!(err.starts_with("t.ele: the mesh is empty"), "{err}");
}

#[test]
fn write_then_read_is_bitwise_exact() {
    let mesh = box_mesh([3, 4, 2], 0.1, BoxSplit::Conforming).unwrap();
    // Coordinates that need all 17 digits, plus extremes of magnitude and a negative zero.
    let mut positions: Vec<Vector3<f64>> =
        mesh.vertices().iter().map(|p| p * std::f64::consts::PI + Vector3::new(1e-7, -1e8, 1.0 / 3.0)).collect();
    // Extremes go on vertices no tet uses, so they cannot spoil the mesh's geometry.
    positions.push(Vector3::new(-0.0, 1e-200, 1e200));
    positions.push(Vector3::new(5e-324, -f64::MAX, 123_456_789.123_456_79));
    let (mut node, mut ele) = (Vec::new(), Vec::new());
    write_tetgen_node(&mut node, &positions).unwrap();
    write_tetgen_ele(&mut ele, mesh.tets()).unwrap();
    let node = String::from_utf8(node).unwrap();
    assert!(node.starts_with(&format!("{} 3 0 0\n1 ", positions.len())), "{node}");
    let ele = String::from_utf8(ele).unwrap();
    assert!(ele.starts_with(&format!("{} 4 0\n1 ", mesh.num_tets())), "{ele}");
    let read = parse(&node, &ele).unwrap();
    assert_eq!(read.first_index, 1);
    for (a, b) in read.mesh.vertices().iter().zip(&positions) {
        assert_eq!(a.map(f64::to_bits), b.map(f64::to_bits));
    }
    assert_eq!(read.mesh.tets(), mesh.tets());
    assert_eq!(read.report.reoriented, 0);
    assert_eq!(read.report.unreferenced, vec![positions.len() - 2, positions.len() - 1]);
}

#[test]
fn read_base_accepts_all_spellings() {
    let dir = std::env::temp_dir().join(format!("tetfem-io-tetgen-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let base = dir.join("unit.1");
    write_atomic(dir.join("unit.1.node"), |w| w.write_all(UNIT_NODE_1.as_bytes())).unwrap();
    write_atomic(dir.join("unit.1.ele"), |w| w.write_all(UNIT_ELE_1.as_bytes())).unwrap();
    for spelling in [base.clone(), dir.join("unit.1.node"), dir.join("unit.1.ele")] {
        let m = read_tetgen_base(&spelling).unwrap();
        assert_eq!(m.mesh.num_tets(), 1, "{}", spelling.display());
    }
    let err = read_tetgen_base(dir.join("missing")).unwrap_err();
    assert!(matches!(err, IoError::Io { .. }), "{err:?}");
    assert!(err.to_string().contains("missing.node"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn absurd_attribute_counts_are_errors() {
    let err = message(&format!("4 3 {} 0\n", usize::MAX), UNIT_ELE_1);
    assert_eq!(err, format!("t.node line 1: expected a usable attribute count, found {}", usize::MAX));
    let err = message(UNIT_NODE_1, &format!("1 10 {}\n", usize::MAX - 5));
    assert!(err.starts_with("t.ele line 1: expected a usable attribute count"), "{err}");
}

fn faces(text: &str, first_index: usize) -> Result<Vec<([usize; 3], i64)>, IoError> {
    parse_tetgen_faces(text, Path::new("t.face"), first_index)
}

fn face_message(text: &str, first_index: usize) -> String {
    faces(text, first_index).unwrap_err().to_string()
}

#[test]
fn faces_with_and_without_markers() {
    let text = "# boundary\n3  1\n  1  1 2 3  1\n\n  2  1 4 2  -7 # side\r\n  3  2 4 3  0\n# Generated by tetgen\n";
    assert_eq!(faces(text, 1).unwrap(), vec![([0, 1, 2], 1), ([0, 3, 1], -7), ([1, 3, 2], 0)]);
    // Without markers (also the header's default), every face gets marker 0.
    let expected = vec![([0, 1, 2], 0), ([1, 2, 3], 0)];
    assert_eq!(faces("2 0\n1 1 2 3\n2 2 3 4\n", 1).unwrap(), expected);
    assert_eq!(faces("2\n1 1 2 3\n2 2 3 4\n", 1).unwrap(), expected);
    // Numbered from 0, as `tetgen -z` writes, both for the faces and the vertices.
    assert_eq!(faces("2 0\n0 0 1 2\n1 1 2 3\n", 0).unwrap(), expected);
    assert_eq!(faces("0 1\n", 1).unwrap(), vec![]);
}

#[test]
fn malformed_faces_name_the_line() {
    assert_eq!(
        face_message("2 1\n1 1 2 3 1\n", 1),
        "t.face line 3: expected 5 integers (index, 3 vertices, boundary marker), found end of file"
    );
    assert_eq!(
        face_message("1 1\n1 1 2 3\n", 1),
        "t.face line 2: expected 5 integers (index, 3 vertices, boundary marker), found 4"
    );
    assert_eq!(
        face_message("1 0\n1 1 2 3 1\n", 1),
        "t.face line 2: expected 4 integers (index and 3 vertices), found 5"
    );
    assert_eq!(face_message("1 2\n", 1), "t.face line 1: expected 0 or 1 boundary markers, found 2");
    assert_eq!(
        face_message("1 1 1\n", 1),
        "t.face line 1: expected a header `<#faces> <boundary markers>`, found 3 fields"
    );
    assert_eq!(face_message("1 0\n1 0 2 3\n", 1), "t.face line 2: expected a vertex index of at least 1, found `0`");
    assert_eq!(face_message("1 0\n1 -1 2 3\n", 0), "t.face line 2: expected a vertex index of at least 0, found `-1`");
    assert_eq!(
        face_message("1 0\n1 1 2 2.5\n", 1),
        "t.face line 2: expected a vertex index of at least 1, found `2.5`"
    );
    assert_eq!(face_message("1 0\n1 3 2 3\n", 1), "t.face line 2: expected 3 distinct vertices, found vertex 3 twice");
    assert_eq!(face_message("1 0\n1 1 2 2\n", 1), "t.face line 2: expected 3 distinct vertices, found vertex 2 twice");
    assert_eq!(face_message("1 1\n1 1 2 3 x\n", 1), "t.face line 2: expected an integer boundary marker, found `x`");
    assert_eq!(face_message("2 0\n1 1 2 3\n3 2 3 4\n", 1), "t.face line 3: expected face index 2, found 3");
    assert_eq!(face_message("1 0\n2 1 2 3\n", 1), "t.face line 2: expected first face index 0 or 1, found 2");
    assert_eq!(
        face_message("1 0\n1 1 2 3\n2 1 2 4\n", 1),
        "t.face line 3: expected end of file after 1 face, found `2 1 2 4`"
    );
    assert!(face_message("", 1).starts_with("t.face line 1: expected a header"));
}

#[test]
fn read_base_reads_a_face_file_next_to_the_mesh() {
    let dir = std::env::temp_dir().join(format!("tetfem-io-tetgen-face-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    write_atomic(dir.join("unit.1.node"), |w| w.write_all(UNIT_NODE_1.as_bytes())).unwrap();
    write_atomic(dir.join("unit.1.ele"), |w| w.write_all(UNIT_ELE_1.as_bytes())).unwrap();
    assert_eq!(read_tetgen_base(dir.join("unit.1")).unwrap().faces, None);

    let face = "4 1\n1 2 3 4 1\n2 1 4 3 1\n3 1 2 4 2\n4 1 3 2 2\n";
    write_atomic(dir.join("unit.1.face"), |w| w.write_all(face.as_bytes())).unwrap();
    let expected = vec![([1, 2, 3], 1), ([0, 3, 2], 1), ([0, 1, 3], 2), ([0, 2, 1], 2)];
    for spelling in ["unit.1", "unit.1.node", "unit.1.ele", "unit.1.face"] {
        let m = read_tetgen_base(dir.join(spelling)).unwrap();
        assert_eq!(m.faces.as_ref(), Some(&expected), "{spelling}");
    }
    assert_eq!(read_tetgen_faces(dir.join("unit.1.face"), 1).unwrap(), expected);

    // Only here is the number of points known, so only here is 5 out of range.
    let face = "1 0\n# one face\n1 2 3 5\n";
    write_atomic(dir.join("unit.1.face"), |w| w.write_all(face.as_bytes())).unwrap();
    let err = read_tetgen_base(dir.join("unit.1")).unwrap_err();
    assert!(matches!(err, IoError::Parse { line: 3, .. }), "{err:?}");
    assert!(err.to_string().ends_with("unit.1.face line 3: expected a vertex index from 1 to 4, found `5`"), "{err}");
    assert_eq!(read_tetgen_faces(dir.join("unit.1.face"), 1).unwrap(), vec![([1, 2, 4], 0)]);

    let err = read_tetgen_faces(dir.join("missing.face"), 1).unwrap_err();
    assert!(matches!(err, IoError::Io { .. }), "{err:?}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn node_writer_refuses_coordinates_the_reader_refuses() {
    for bad in [f64::INFINITY, f64::NEG_INFINITY, f64::NAN] {
        let positions = vec![Vector3::zeros(), Vector3::new(1.0, bad, 0.0)];
        let mut node = Vec::new();
        let err = write_tetgen_node(&mut node, &positions).unwrap_err();
        assert_eq!(err.kind(), std::io::ErrorKind::InvalidInput, "{bad}");
        assert!(err.to_string().starts_with(&format!("vertex 1 has the coordinate {bad}")), "{err}");
        assert!(node.is_empty(), "nothing is written");
    }
}
