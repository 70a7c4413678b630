use std::path::Path;
use tetfem_io::{parse_stl, write_course_stl, write_stl_ascii, write_stl_binary, IoError, StlMesh};
use tetfem_mesh::{box_mesh, BoxSplit, Vector3};

fn unit_tet() -> Vec<Vector3<f64>> {
    vec![Vector3::zeros(), Vector3::x(), Vector3::y(), Vector3::z()]
}

fn parse(bytes: &[u8]) -> Result<StlMesh, IoError> {
    parse_stl(bytes, Path::new("s.stl"))
}

#[test]
fn course_layout_is_exact() {
    let mut out = Vec::new();
    write_course_stl(&mut out, &[[0, 1, 2, 3]], &unit_tet()).unwrap();
    let text = String::from_utf8(out).unwrap();
    // Reference-code tet (v0, v1, v2, v3) = (a, b, d, c) = (0, 1, 3, 2).
    let v = [
        "0.000000 0.000000 0.000000",
        "1.000000 0.000000 0.000000",
        "0.000000 0.000000 1.000000",
        "0.000000 1.000000 0.000000",
    ];
    let mut expected = String::from("solid tet_mesh\n");
    for facet in [[0, 1, 2], [1, 3, 2], [1, 0, 3], [0, 2, 3]] {
        expected += "facet normal 0 0 0\nouter loop\n";
        for i in facet {
            expected += &format!("vertex {}\n", v[i]);
        }
        expected += "endloop\nendfacet\n";
    }
    expected += "endsolid\n";
    assert_eq!(text, expected);
}

#[test]
fn course_facets_are_the_tets_faces_and_read_back() {
    let mesh = box_mesh([3, 2, 2], 0.5, BoxSplit::Legacy5).unwrap();
    let mut out = Vec::new();
    write_course_stl(&mut out, mesh.tets(), mesh.vertices()).unwrap();
    let read = parse(&out).unwrap();
    assert_eq!(read.triangles.len(), 4 * mesh.num_tets());
    assert_eq!(read.vertices.len(), mesh.num_vertices());
    // The reference code's facet order was chosen for its negatively oriented tets: every facet faces outward.
    for (t, tet) in mesh.tets().iter().enumerate() {
        let centroid = tet.iter().map(|&i| mesh.vertices()[i]).sum::<Vector3<f64>>() / 4.0;
        for tri in &read.triangles[4 * t..4 * t + 4] {
            let [a, b, c] = tri.map(|i| read.vertices[i]);
            let n = (b - a).cross(&(c - a));
            assert!(n.dot(&((a + b + c) / 3.0 - centroid)) > 0.0, "tet {t}");
        }
    }
    let mut bad = Vec::new();
    let err = write_course_stl(&mut bad, &[[0, 1, 2, 9]], &unit_tet()).unwrap_err();
    assert_eq!(err.kind(), std::io::ErrorKind::InvalidInput);
}

/// A mesh of many blocks of tets (the writer builds them in parallel) comes out as the
/// facets written one by one, in element order; a writer that fails part-way returns its
/// error instead of hanging on the blocks still being built.
#[test]
fn course_stl_of_many_blocks_is_in_element_order() {
    let mesh = box_mesh([22, 21, 21], 0.05, BoxSplit::Conforming).unwrap();
    assert!(mesh.num_tets() > 8 * 4096, "{} tets", mesh.num_tets());
    let mut out = Vec::new();
    write_course_stl(&mut out, mesh.tets(), mesh.vertices()).unwrap();
    let vertex = |i: usize| {
        let p = mesh.vertices()[i];
        format!("vertex {:.6} {:.6} {:.6}\n", p.x, p.y, p.z)
    };
    let mut expected = String::from("solid tet_mesh\n");
    for &[a, b, c, d] in mesh.tets() {
        let v = [a, b, d, c];
        for facet in [[0, 1, 2], [1, 3, 2], [1, 0, 3], [0, 2, 3]] {
            expected += "facet normal 0 0 0\nouter loop\n";
            for i in facet {
                expected += &vertex(v[i]);
            }
            expected += "endloop\nendfacet\n";
        }
    }
    expected += "endsolid\n";
    assert!(out == expected.as_bytes(), "{} bytes written, {} expected", out.len(), expected.len());

    /// Accepts `room` bytes, then fails.
    struct Full {
        room: usize,
    }
    impl std::io::Write for Full {
        fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
            if self.room == 0 {
                return Err(std::io::Error::other("disk full"));
            }
            let n = buf.len().min(self.room);
            self.room -= n;
            Ok(n)
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }
    let err = write_course_stl(&mut Full { room: 3_000_000 }, mesh.tets(), mesh.vertices()).unwrap_err();
    assert_eq!(err.to_string(), "disk full");
}

fn surface() -> (Vec<Vector3<f64>>, Vec<[usize; 3]>) {
    let mesh = box_mesh([3, 3, 2], 0.25, BoxSplit::Conforming).unwrap();
    let shift = Vector3::new(-1.5, 2.0, -0.0);
    (mesh.vertices().iter().map(|p| p + shift).collect(), mesh.boundary_faces())
}

/// The read mesh describes the same triangles, corner for corner, as the written one.
fn assert_same_surface(read: &StlMesh, positions: &[Vector3<f64>], faces: &[[usize; 3]]) {
    assert_eq!(read.triangles.len(), faces.len());
    let used: std::collections::BTreeSet<usize> = faces.iter().flatten().copied().collect();
    assert_eq!(read.vertices.len(), used.len());
    for (r, f) in read.triangles.iter().zip(faces) {
        assert_eq!(r.map(|i| read.vertices[i]), f.map(|i| positions[i]));
    }
}

#[test]
fn ascii_round_trip_with_unit_normals() {
    let (positions, faces) = surface();
    let mut out = Vec::new();
    write_stl_ascii(&mut out, &positions, &faces, "box\nsurface").unwrap();
    let text = String::from_utf8(out.clone()).unwrap();
    assert!(text.starts_with("solid box surface\n  facet normal "), "{}", &text[..60]);
    assert!(text.ends_with("endsolid box surface\n"));
    for line in text.lines().filter(|l| l.trim_start().starts_with("facet normal")) {
        let n: Vec<f64> = line.split_whitespace().skip(2).map(|w| w.parse().unwrap()).collect();
        assert!((n.iter().map(|c| c * c).sum::<f64>() - 1.0).abs() < 1e-12, "{line}");
    }
    assert_same_surface(&parse(&out).unwrap(), &positions, &faces);
}

#[test]
fn binary_round_trip() {
    // Multiples of 0.25 are exact in f32, so the round trip is exact too.
    let (positions, faces) = surface();
    let mut out = Vec::new();
    write_stl_binary(&mut out, &positions, &faces).unwrap();
    assert_eq!(out.len(), 84 + 50 * faces.len());
    assert!(!out.starts_with(b"solid"));
    assert_same_surface(&parse(&out).unwrap(), &positions, &faces);
    // The first facet's stored normal is a unit vector.
    let n: Vec<f32> = (0..3).map(|d| f32::from_le_bytes(out[84 + 4 * d..88 + 4 * d].try_into().unwrap())).collect();
    assert!((n.iter().map(|c| c * c).sum::<f32>() - 1.0).abs() < 1e-6);
}

#[test]
fn binary_header_starting_with_solid_is_still_binary() {
    let (positions, faces) = surface();
    let mut out = Vec::new();
    write_stl_binary(&mut out, &positions, &faces).unwrap();
    out[..12].copy_from_slice(b"solid  box  ");
    assert_same_surface(&parse(&out).unwrap(), &positions, &faces);
}

#[test]
fn degenerate_faces_get_zero_normals() {
    let positions = vec![Vector3::zeros(), Vector3::x(), Vector3::x() * 2.0];
    let mut out = Vec::new();
    write_stl_ascii(&mut out, &positions, &[[0, 1, 2], [0, 0, 1]], "flat").unwrap();
    let text = String::from_utf8(out).unwrap();
    assert_eq!(text.matches("facet normal 0 0 0\n").count(), 2, "{text}");
    let mut out = Vec::new();
    write_stl_binary(&mut out, &positions, &[[0, 1, 2]]).unwrap();
    assert!(out[84..96].iter().all(|&b| b == 0));
    let err = write_stl_binary(&mut Vec::new(), &positions, &[[0, 1, 3]]).unwrap_err();
    assert_eq!(err.kind(), std::io::ErrorKind::InvalidInput);
}

#[test]
fn welding_is_exact_and_merges_signed_zeros() {
    let text = "solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\n\
                facet normal 0 0 1\nouter loop\nvertex -0 0 0\nvertex 1 0 0.0000000000000001\nvertex 0 1 0\nendloop\n\
                endfacet\nendsolid t\n";
    let read = parse(text.as_bytes()).unwrap();
    assert_eq!(read.triangles, vec![[0, 1, 2], [0, 3, 2]]);
    assert_eq!(read.vertices.len(), 4);
}

#[test]
fn ascii_variants_are_accepted() {
    let facet =
        "  FACET NORMAL 0 0 1\n    OUTER LOOP\n      VERTEX 0 0 0\n      VERTEX 1 0 0\n      VERTEX 0 1 0\n    \
                 ENDLOOP\n  ENDFACET\n";
    let text = format!("\n  SOLID one\r\n{facet}ENDSOLID one\r\nsolid two\n{facet}\nendsolid\n\n");
    let read = parse(text.as_bytes()).unwrap();
    assert_eq!(read.triangles, vec![[0, 1, 2], [0, 1, 2]]);
    // An empty solid is a valid, empty surface.
    assert_eq!(parse(b"solid empty\nendsolid empty\n").unwrap(), StlMesh::default());
}

#[test]
fn ascii_errors_name_the_line() {
    let good = "solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\n";
    let cases = [
        (good.to_string(), "s.stl line 9: expected `facet normal nx ny nz` or `endsolid`, found end of file"),
        (
            good.replace("vertex 1 0 0", "vertex 1 0"),
            "s.stl line 5: expected `vertex x y z` with finite numbers, found `vertex 1 0`",
        ),
        (
            good.replace("vertex 1 0 0", "vertex 1 inf 0"),
            "s.stl line 5: expected `vertex x y z` with finite numbers, found `vertex 1 inf 0`",
        ),
        (good.replace("endloop", "vertex 1 1 1"), "s.stl line 7: expected `endloop`, found `vertex 1 1 1`"),
        (good.replace("outer loop", "outerloop"), "s.stl line 3: expected `outer loop`, found `outerloop`"),
        (
            good.replace("normal 0 0 1", "normal 0 x 1"),
            "s.stl line 2: expected `facet normal nx ny nz` or `endsolid`, found `facet normal 0 x 1`",
        ),
        (format!("{good}endsolid\ngarbage"), "s.stl line 10: expected `solid`, found `garbage`"),
    ];
    for (text, expected) in cases {
        assert_eq!(parse(text.as_bytes()).unwrap_err().to_string(), expected);
    }
}

#[test]
fn binary_errors_give_the_offset() {
    let err = parse(b"not an stl").unwrap_err().to_string();
    assert_eq!(
        err,
        "s.stl byte 0: expected an ASCII STL starting with `solid` or a binary STL of at least 84 bytes, \
         found 10 bytes"
    );
    let (positions, faces) = surface();
    let mut out = Vec::new();
    write_stl_binary(&mut out, &positions, &faces[..2]).unwrap();
    let err = parse(&out[..out.len() - 1]).unwrap_err().to_string();
    assert_eq!(
        err,
        "s.stl byte 80: expected a binary STL of 184 bytes for the 2 facets its header announces, \
         found 183 bytes (and no ASCII `solid` line)"
    );
    out[84 + 50 + 12 + 12 + 4..84 + 50 + 12 + 12 + 8].copy_from_slice(&f32::NAN.to_le_bytes());
    let err = parse(&out).unwrap_err().to_string();
    assert_eq!(err, "s.stl byte 158: expected finite coordinates for corner 2 of facet 1, found (-1.25, NaN, 0.25)");
}

#[test]
fn writers_refuse_coordinates_the_reader_refuses() {
    let (mut positions, faces) = surface();
    let text = |p: &[Vector3<f64>]| {
        let mut out = Vec::new();
        write_stl_ascii(&mut out, p, &faces, "s").map(|_| out)
    };
    let binary = |p: &[Vector3<f64>]| {
        let mut out = Vec::new();
        write_stl_binary(&mut out, p, &faces).map(|_| out)
    };
    // 1e300 fits the ASCII file (and reads back) but not binary STL's f32.
    positions[1].x = 1e300;
    let back = parse(&text(&positions).unwrap()).unwrap();
    assert_eq!(back.vertices.iter().map(|p| p.x).fold(0.0, f64::max), 1e300);
    let err = binary(&positions).unwrap_err();
    assert_eq!(err.kind(), std::io::ErrorKind::InvalidInput);
    assert!(err.to_string().contains("vertex 1 has the coordinate 1e300"), "{err}");
    for bad in [f64::INFINITY, f64::NAN] {
        positions[1].x = bad;
        assert_eq!(text(&positions).unwrap_err().kind(), std::io::ErrorKind::InvalidInput, "{bad}");
        assert_eq!(binary(&positions).unwrap_err().kind(), std::io::ErrorKind::InvalidInput, "{bad}");
        let mut out = Vec::new();
        let err = write_course_stl(&mut out, &[[0, 1, 2, 3]], &positions).unwrap_err();
        assert_eq!(err.kind(), std::io::ErrorKind::InvalidInput, "{bad}");
        assert!(out.is_empty(), "nothing is written");
    }
}
