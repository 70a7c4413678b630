use std::io::ErrorKind;
use std::path::Path;
use tetfem_io::{
    parse_vtu, read_vtu, write_atomic, write_vtu, write_vtu_with, IoError, VtuArray, VtuEncoding, VtuKind, VtuMesh,
};
use tetfem_mesh::{box_mesh, BoxSplit};

fn written(mesh: &VtuMesh) -> String {
    let mut out = Vec::new();
    write_vtu(&mut out, mesh).unwrap();
    String::from_utf8(out).unwrap()
}

fn parse(text: &str) -> Result<VtuMesh, IoError> {
    parse_vtu(text, Path::new("m.vtu"))
}

fn message(text: &str) -> String {
    parse(text).unwrap_err().to_string()
}

fn write_error(mesh: &VtuMesh) -> String {
    let mut out = Vec::new();
    let err = write_vtu(&mut out, mesh).unwrap_err();
    assert_eq!(err.kind(), ErrorKind::InvalidInput, "{err}");
    assert!(out.is_empty(), "nothing is written for an invalid mesh");
    err.to_string()
}

/// A box of 2×1×1 cubes with data in every section, values that need all 17 digits and extremes.
fn sample() -> VtuMesh {
    let mesh = box_mesh([3, 2, 2], 0.1, BoxSplit::Conforming).unwrap();
    let mut vtu = VtuMesh::from_tet_mesh(&mesh);
    for p in &mut vtu.points {
        *p = p.map(|c| c * std::f64::consts::PI - 1.0 / 3.0);
    }
    let (np, nt) = (vtu.points.len(), vtu.tets.len());
    let mut u: Vec<f64> = (0..3 * np).map(|i| (i as f64 * 0.7).sin() * 1e-3).collect();
    u[..4].copy_from_slice(&[-0.0, 5e-324, f64::MAX, -1e-300]);
    vtu.point_data.push(VtuArray::float64("displacement", 3, u));
    vtu.point_data.push(VtuArray::float64("temperature", 1, (0..np).map(|i| 0.1 * i as f64).collect()));
    vtu.cell_data.push(VtuArray::int32("material", 1, (0..nt as i32).map(|t| t % 2 - 1)));
    vtu.cell_data.push(VtuArray::float64("stress", 9, (0..9 * nt).map(|i| 1e5 / (i as f64 + 1.0)).collect()));
    vtu.cell_data.push(VtuArray::int32("range", 2, [i32::MIN, i32::MAX].repeat(nt)));
    vtu.field_data.push(VtuArray::float64("TimeValue", 1, vec![0.25]));
    vtu.field_data.push(VtuArray::int32("steps", 2, [1, 2, 3, 4]));
    vtu
}

fn bits(mesh: &VtuMesh) -> Vec<u64> {
    let arrays = mesh.point_data.iter().chain(&mesh.cell_data).chain(&mesh.field_data);
    mesh.points.iter().flatten().chain(arrays.flat_map(|a| &a.values)).map(|v| v.to_bits()).collect()
}

#[test]
fn round_trip_is_bitwise_exact() {
    let vtu = sample();
    let back = parse(&written(&vtu)).unwrap();
    assert_eq!(back, vtu);
    assert_eq!(bits(&back), bits(&vtu));
    assert_eq!(back.cell_data[0].kind, VtuKind::Int32);
    assert_eq!(back.field_data[1].tuples(), 2);
}

#[test]
fn layout_follows_the_vtk_xml_format() {
    let vtu = sample();
    let text = written(&vtu);
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines[0], "<?xml version=\"1.0\"?>");
    assert_eq!(
        lines[1],
        "<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">"
    );
    let (np, nt) = (vtu.points.len(), vtu.tets.len());
    assert!(text.contains(&format!("<Piece NumberOfPoints=\"{np}\" NumberOfCells=\"{nt}\">")));
    let has = |s: &str| assert!(text.contains(s), "missing {s}\n{text}");
    has("<DataArray type=\"Float64\" Name=\"displacement\" NumberOfComponents=\"3\" format=\"ascii\">");
    has("<DataArray type=\"Float64\" Name=\"stress\" NumberOfComponents=\"9\" format=\"ascii\">");
    // One component is VTK's default, and its own writer leaves it out too.
    has("<DataArray type=\"Int32\" Name=\"material\" format=\"ascii\">");
    has("<DataArray type=\"Float64\" Name=\"temperature\" format=\"ascii\">");
    has("<DataArray type=\"Float64\" Name=\"TimeValue\" NumberOfTuples=\"1\" format=\"ascii\">");
    has("<DataArray type=\"Int32\" Name=\"range\" NumberOfComponents=\"2\" format=\"ascii\">");
    has("<DataArray type=\"Int32\" Name=\"steps\" NumberOfTuples=\"2\" NumberOfComponents=\"2\" format=\"ascii\">");
    has("<DataArray type=\"Float64\" Name=\"Points\" NumberOfComponents=\"3\" format=\"ascii\">");
    has("<DataArray type=\"Int64\" Name=\"connectivity\" format=\"ascii\">");
    has("<DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\">");
    has("<DataArray type=\"UInt8\" Name=\"types\" format=\"ascii\">");
    // Field data belongs to the grid, before the piece; point data comes before cell data.
    let at = |s: &str| text.find(s).unwrap();
    assert!(at("<UnstructuredGrid>") < at("<FieldData>") && at("</FieldData>") < at("<Piece"));
    assert!(
        at("<PointData>") < at("<CellData>") && at("<CellData>") < at("<Points>") && at("</Points>") < at("<Cells>")
    );

    // The cell arrays, read as plain numbers between their tags.
    let section = |name: &str| -> Vec<i64> {
        let start = at(&format!("Name=\"{name}\""));
        let body = &text[start..];
        let body = &body[body.find('>').unwrap() + 1..body.find("</DataArray>").unwrap()];
        body.split_whitespace().map(|w| w.parse().unwrap()).collect()
    };
    assert_eq!(section("offsets"), (1..=nt as i64).map(|t| 4 * t).collect::<Vec<_>>());
    assert_eq!(section("types"), vec![10; nt]);
    let connectivity: Vec<i64> = vtu.tets.iter().flatten().map(|&v| v as i64).collect();
    assert_eq!(section("connectivity"), connectivity);
    assert_eq!(section("material").len(), nt);
}

#[test]
fn names_are_escaped_and_read_back() {
    let mut vtu = sample();
    vtu.point_data[1].name = "a<b>&\"c\" 'd'\ttab\nline".into();
    let text = written(&vtu);
    assert!(text.contains("Name=\"a&lt;b&gt;&amp;&quot;c&quot; &apos;d&apos;&#9;tab&#10;line\""), "{text}");
    assert_eq!(parse(&text).unwrap(), vtu);
}

#[test]
fn empty_mesh_round_trips() {
    let vtu = VtuMesh::default();
    let text = written(&vtu);
    assert!(!text.contains("<FieldData>"));
    assert_eq!(parse(&text).unwrap(), vtu);
}

#[test]
fn invalid_meshes_are_refused_naming_the_array() {
    let mut vtu = sample();
    vtu.point_data[0].values.pop();
    let err = write_error(&vtu);
    assert!(
        err.contains("point data array `displacement`") && err.contains("expected 12 points × 3 components"),
        "{err}"
    );

    let mut vtu = sample();
    vtu.cell_data[1].values.push(1.0);
    assert!(write_error(&vtu).contains("cell data array `stress`"));

    let mut vtu = sample();
    vtu.field_data[1].values.pop();
    assert!(write_error(&vtu).contains("field data array `steps`: 3 values, not a multiple of its 2 components"));

    let mut vtu = sample();
    vtu.point_data[1].values[5] = f64::NAN;
    assert_eq!(
        write_error(&vtu),
        "vtu: point data array `temperature`: value 5 is NaN, which VTK's ASCII reader cannot read"
    );
    vtu.point_data[1].values[5] = f64::NEG_INFINITY;
    assert!(write_error(&vtu).contains("value 5 is -inf"));

    let mut vtu = sample();
    vtu.points[3][1] = f64::INFINITY;
    assert_eq!(write_error(&vtu), "vtu: point 3 has the non-finite coordinate inf");

    let mut vtu = sample();
    vtu.cell_data[0].values[2] = 0.5;
    assert_eq!(write_error(&vtu), "vtu: cell data array `material`: value 2 is 0.5, not an Int32");
    vtu.cell_data[0].values[2] = 3e9;
    assert!(write_error(&vtu).contains("not an Int32"));

    let mut vtu = sample();
    vtu.tets[1][2] = vtu.points.len();
    assert!(write_error(&vtu).starts_with("vtu: tet 1 uses point 12, but there are 12 points"));

    let mut vtu = sample();
    vtu.cell_data[1].name = "material".into();
    assert!(write_error(&vtu).contains("a second array of that name"));
    vtu.cell_data[1].name = String::new();
    assert_eq!(write_error(&vtu), "vtu: cell data array 1 has an empty name");
    vtu.cell_data[1].name = "bell\u{7}".into();
    assert!(write_error(&vtu).contains("which XML cannot represent"));

    let mut vtu = sample();
    vtu.field_data[0].components = 0;
    assert!(write_error(&vtu).contains("`TimeValue`: 0 components"));
}

#[test]
fn written_values_are_one_tuple_per_line() {
    let mut vtu = VtuMesh::from_tet_mesh(&box_mesh([2, 2, 2], 1.0, BoxSplit::Conforming).unwrap());
    vtu.points[0] = [1e-300, -0.0, 0.1 + 0.2];
    let text = written(&vtu);
    assert!(text.contains("\n          1e-300 -0 0.30000000000000004\n"), "{text}");
}

const TET: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<!-- one tet, as another writer might lay it out -->
<VTKFile type='UnstructuredGrid' version='0.1' byte_order='BigEndian'>
<UnstructuredGrid>
<Piece NumberOfPoints="4" NumberOfCells="1">
<PointData Scalars="T">
<DataArray type="Float32" Name="T" format="ascii" RangeMin="0" RangeMax="3">0 1
2 <!-- split --> 3</DataArray>
</PointData>
<CellData><DataArray type="Int64" Name="gmsh:physical" format="ascii"><![CDATA[ 7 ]]></DataArray></CellData>
<Points><DataArray type="Float64" NumberOfComponents="3" format="ascii">
0 0 0  1 0 0  0 1 0  0 0 1
<InformationKey name="L2_NORM_RANGE" location="vtkDataArray" length="2"><Value index="0">0</Value></InformationKey>
</DataArray></Points>
<Cells>
<DataArray type="Int32" Name="types" format="ascii">10</DataArray>
<DataArray type="Int32" Name="offsets" format="ascii">4</DataArray>
<DataArray type="Int32" Name="connectivity" format="ascii">0 1 2 3</DataArray>
</Cells>
</Piece>
</UnstructuredGrid>
</VTKFile>
"#;

#[test]
fn other_writers_layouts_are_read() {
    let m = parse(TET).unwrap();
    assert_eq!(m.points, vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]);
    assert_eq!(m.tets, vec![[0, 1, 2, 3]]);
    assert_eq!(m.point_data, vec![VtuArray::float64("T", 1, vec![0.0, 1.0, 2.0, 3.0])]);
    assert_eq!(m.cell_data, vec![VtuArray::int32("gmsh:physical", 1, [7])]);
    assert!(m.field_data.is_empty());
}

#[test]
fn other_cell_types_are_named() {
    let text = TET.replace(">10<", ">5<");
    assert_eq!(
        message(&text),
        "m.vtu line 16: expected cell type 10 or 24 (VTK_TETRA, VTK_QUADRATIC_TETRA), found `5` (VTK_TRIANGLE)"
    );
    let text = TET.replace(">10<", ">12<");
    assert!(message(&text).ends_with("found `12` (VTK_HEXAHEDRON)"));
    // A 10-node type with four points is caught by its offsets.
    let text = TET.replace(">10<", ">24<");
    assert!(message(&text).contains("expected offset 10 (10 vertices per cell), found `4`"), "{}", message(&text));
}

#[test]
fn malformed_files_name_the_line() {
    // (what to replace in TET, by what, the error's line, what it expected and found)
    let cases: &[(&str, &str, usize, &str)] = &[
        ("0 1\n2", "0 1\n2 x", 8, "a number in `<DataArray Name=\"T\">`, found `x`"),
        ("0 1\n2", "0 1", 7, "4 values (4 points × 1) in `<DataArray Name=\"T\">`, found 3"),
        ("0 1\n2", "0 1\n2 3 4", 8, "`</DataArray>` after 4 values (4 points), found `4`"),
        ("0 0 1\n<Inf", "0 0 nan\n<Inf", 12, "a finite coordinate, found `nan`"),
        (">0 1 2 3<", ">0 1 2 4<", 18, "a point index below NumberOfPoints = 4, found `4`"),
        (">4</", ">3</", 17, "offset 4 (4 vertices per cell), found `3`"),
        ("[ 7 ]", "[ 7.5 ]", 10, "an integer in `<DataArray Name=\"gmsh:physical\">`, found `7.5`"),
        (
            "[ 7 ]",
            "[ 3000000000 ]",
            10,
            "an integer in the Int32 range in `<DataArray Name=\"gmsh:physical\">`, found `3000000000`",
        ),
        ("Float32", "String", 7, "a numeric type (Float64, Int32, …) in `<DataArray Name=\"T\">`, found `String`"),
        (
            "Name=\"T\" format=\"ascii\"",
            "Name=\"T\" format=\"appended\"",
            7,
            "format=\"ascii\" or \"binary\" in `<DataArray Name=\"T\">` (appended data is not supported), found \
             `appended`",
        ),
        (
            "Name=\"T\" format=\"ascii\"",
            "Name=\"T\" format=\"binary\"",
            7,
            "a 4-byte length before the data of `<DataArray Name=\"T\">`, found 3 bytes",
        ),
        ("</PointData>", "</CellData>", 9, "`</PointData>` closing `<PointData>` from line 6, found `</CellData>`"),
        ("</VTKFile>", "", 23, "`</VTKFile>` closing `<VTKFile>` from line 3, found end of file"),
        ("</VTKFile>\n", "</VTKFile>\njunk", 23, "end of file, found `junk`"),
        ("<!-- split -->", "<!-- split --", 23, "`-->` closing the comment (opened on line 8), found end of file"),
        ("type='UnstructuredGrid'", "type='PolyData'", 3, "type=\"UnstructuredGrid\", found `PolyData`"),
        ("NumberOfCells=\"1\"", "NumberOfCells=\"-1\"", 5, "a count as NumberOfCells, found `-1`"),
        (
            "NumberOfCells=\"1\"",
            "NumberOfCells=\"1\" NumberOfCells=\"1\"",
            5,
            "one attribute NumberOfCells in `<Piece>`, found a second one",
        ),
        ("NumberOfCells=\"1\"", "NumberOfCells=1", 5, "a quoted value of attribute NumberOfCells, found `1>`"),
        ("Scalars=\"T\"", "Scalars=\"&bogus;\"", 6, "a reference such as `&amp;` or `&#38;`, found `&bogus;\">`"),
        ("Scalars=\"T\"", "Scalars=\"&#x110000;\"", 6, "a reference such as `&amp;` or `&#38;`, found `&#x110000;\">`"),
        ("<Piece NumberOfPoints=\"4\"", "<Piece", 5, "attribute NumberOfPoints in `<Piece>`, found none"),
        (
            "<DataArray type=\"Int32\" Name=\"types\" format=\"ascii\">10</DataArray>",
            "",
            15,
            "a `<DataArray Name=\"types\">` in `<Cells>`, found none",
        ),
    ];
    for (from, to, line, expected) in cases {
        assert!(TET.contains(from), "{from}");
        assert_eq!(message(&TET.replacen(from, to, 1)), format!("m.vtu line {line}: expected {expected}"));
    }
    assert_eq!(message(""), "m.vtu line 1: expected `<VTKFile …>`, found end of file");
    assert_eq!(message("hello"), "m.vtu line 1: expected `<VTKFile …>`, found `hello`");
    assert_eq!(
        message("<VTKFile type=\"UnstructuredGrid\"/>").split(": ").nth(1),
        Some("expected a `<UnstructuredGrid>` element in `<VTKFile>`, found `</VTKFile>` without one")
    );
    assert!(message("<!DOCTYPE x><VTKFile/>").contains("document types are not supported"));
    assert!(message("<Other/>").ends_with("expected `<VTKFile …>`, found `<Other>`"));
}

#[test]
fn appended_data_is_refused_by_its_format() {
    let text =
        "<VTKFile type=\"UnstructuredGrid\"><UnstructuredGrid><Piece NumberOfPoints=\"1\" NumberOfCells=\"0\">\n\
        <Points><DataArray type=\"Float64\" NumberOfComponents=\"3\" format=\"appended\" offset=\"0\"/></Points>\n\
        </Piece></UnstructuredGrid>\n<AppendedData encoding=\"raw\">_\u{1}<<&\0</AppendedData></VTKFile>";
    let err = message(text);
    assert!(err.starts_with("m.vtu line 2: expected format=\"ascii\""), "{err}");
    // Lines after the left-out raw data keep their numbers.
    let after = text.replace("</VTKFile>", "\n\n</VTKFile>junk");
    let after = after.replace("_\u{1}", "_\u{1}\n\u{2}\n");
    assert_eq!(message(&after), "m.vtu line 8: expected end of file, found `junk`");
}

#[test]
fn read_from_a_file() {
    let path = std::env::temp_dir().join(format!("tetfem-io-vtu-{}.vtu", std::process::id()));
    let vtu = sample();
    write_atomic(&path, |w| write_vtu(w, &vtu)).unwrap();
    assert_eq!(read_vtu(&path).unwrap(), vtu);
    std::fs::remove_file(&path).unwrap();
    assert!(matches!(read_vtu(&path), Err(IoError::Io { .. })));
}

#[test]
fn binary_round_trip_is_bitwise_exact() {
    let vtu = sample();
    let mut out = Vec::new();
    write_vtu_with(&mut out, &vtu, VtuEncoding::Binary).unwrap();
    let text = String::from_utf8(out).unwrap();
    assert!(!text.contains("ascii"), "{text}");
    assert!(text.contains("<DataArray type=\"Int64\" Name=\"offsets\" format=\"binary\">"), "{text}");
    let back = parse(&text).unwrap();
    assert_eq!(back, vtu);
    assert_eq!(bits(&back), bits(&vtu));
    // Smaller than ASCII, which needs up to 25 characters for a value.
    assert!(text.len() < written(&vtu).len());
    let empty = VtuMesh::default();
    let mut out = Vec::new();
    write_vtu_with(&mut out, &empty, VtuEncoding::Binary).unwrap();
    assert_eq!(parse(std::str::from_utf8(&out).unwrap()).unwrap(), empty);
}

/// Standard base64, written independently of the crate's encoder.
fn base64(bytes: &[u8]) -> String {
    let alphabet: Vec<char> = ('A'..='Z').chain('a'..='z').chain('0'..='9').chain(['+', '/']).collect();
    let mut out = String::new();
    for chunk in bytes.chunks(3) {
        let n = chunk.iter().enumerate().fold(0u32, |n, (i, &b)| n | u32::from(b) << (16 - 8 * i));
        for k in 0..4 {
            out.push(if k <= chunk.len() { alphabet[(n >> (18 - 6 * k) & 63) as usize] } else { '=' });
        }
    }
    out
}

/// A one-tet file in the other binary layout: big-endian, UInt32 byte counts, Float32
/// points, Int32 cells, with the byte count and the values encoded as separate blocks.
fn big_endian_tet(compressor: &str, points_len: u32) -> String {
    let block = |bytes: Vec<u8>, len: u32| base64(&len.to_be_bytes()) + &base64(&bytes);
    let points: Vec<u8> = [0.0f32, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.5, 0.0, 0.0, 0.0, -2.25]
        .iter()
        .flat_map(|v| v.to_be_bytes())
        .collect();
    let ints = |v: &[i32]| -> Vec<u8> { v.iter().flat_map(|i| i.to_be_bytes()).collect() };
    format!(
        "<VTKFile type=\"UnstructuredGrid\" byte_order=\"BigEndian\" header_type=\"UInt32\"{compressor}>\n\
         <UnstructuredGrid><Piece NumberOfPoints=\"4\" NumberOfCells=\"1\">\n\
         <PointData><DataArray type=\"Int16\" Name=\"id\" format=\"binary\">{}</DataArray></PointData>\n\
         <Points><DataArray type=\"Float32\" NumberOfComponents=\"3\" format=\"binary\">\n{}\n</DataArray></Points>\n\
         <Cells><DataArray type=\"Int32\" Name=\"connectivity\" format=\"binary\">{}</DataArray>\n\
         <DataArray type=\"Int32\" Name=\"offsets\" format=\"binary\">{}</DataArray>\n\
         <DataArray type=\"UInt8\" Name=\"types\" format=\"binary\">{}</DataArray></Cells>\n\
         </Piece></UnstructuredGrid></VTKFile>\n",
        block([-1i16, 2, 300, -32768].iter().flat_map(|i| i.to_be_bytes()).collect(), 8),
        block(points, points_len),
        block(ints(&[3, 2, 1, 0]), 16),
        block(ints(&[4]), 4),
        block(vec![10], 1),
    )
}

#[test]
fn binary_files_of_other_layouts_are_read() {
    let m = parse(&big_endian_tet("", 48)).unwrap();
    assert_eq!(m.points, vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.5, 0.0], [0.0, 0.0, -2.25]]);
    assert_eq!(m.tets, vec![[3, 2, 1, 0]]);
    assert_eq!(m.point_data, vec![VtuArray::int32("id", 1, [-1, 2, 300, -32768])]);

    let err = message(&big_endian_tet("", 44));
    assert_eq!(err, "m.vtu line 4: expected 12 values (4 points × 3) in `<DataArray>`, found 11");
    let err = message(&big_endian_tet("", 50));
    assert_eq!(
        err,
        "m.vtu line 4: expected a whole number of values of 4 bytes in `<DataArray>`, found a length of 50 with 48 \
         bytes"
    );
    let err = message(&big_endian_tet(" compressor=\"vtkZLibDataCompressor\"", 48));
    assert_eq!(
        err,
        "m.vtu line 1: expected uncompressed binary data for `<DataArray>` (compression is not supported), found \
         `vtkZLibDataCompressor`"
    );
    let err = message(&big_endian_tet("", 48).replacen("binary\">", "binary\">*", 1));
    assert_eq!(err, "m.vtu line 3: expected base64 data in `<DataArray Name=\"id\">`, found `*`");
    let err = message(&big_endian_tet("", 48).replace("header_type=\"UInt32\"", "header_type=\"UInt16\""));
    assert_eq!(err, "m.vtu line 1: expected header_type=\"UInt32\" or \"UInt64\", found `UInt16`");
    let text = big_endian_tet("", 48).replace(&base64(&[10]), &base64(&[5]));
    assert_eq!(
        message(&text),
        "m.vtu line 9: expected cell type 10 or 24 (VTK_TETRA, VTK_QUADRATIC_TETRA), found 5 (value 0 of the binary \
         data) (VTK_TRIANGLE)"
    );
}

/// 10-node tets (VTK_QUADRATIC_TETRA) after 4-node ones round-trip in both encodings, with
/// cell data over all cells; a 4-node tet after a 10-node one is refused.
#[test]
fn quadratic_tets_round_trip() {
    let mesh = box_mesh([3, 2, 2], 0.1, BoxSplit::Conforming).unwrap();
    let q = tetfem_mesh::QuadraticNodes::new(&mesh);
    let mut vtu = VtuMesh {
        points: q.positions(&mesh).iter().map(|p| [p.x, p.y, p.z]).collect(),
        tets: mesh.tets()[..3].to_vec(),
        tets10: q.elements()[3..].to_vec(),
        ..VtuMesh::default()
    };
    let n = vtu.num_cells();
    assert_eq!(n, mesh.num_tets());
    vtu.cell_data.push(VtuArray::float64("id", 1, (0..n).map(|t| t as f64).collect()));
    vtu.point_data.push(VtuArray::float64("u", 3, (0..3 * vtu.points.len()).map(|i| i as f64 * 1e-3).collect()));
    for encoding in [VtuEncoding::Ascii, VtuEncoding::Binary] {
        let mut out = Vec::new();
        write_vtu_with(&mut out, &vtu, encoding).unwrap();
        let text = String::from_utf8(out).unwrap();
        assert_eq!(parse_vtu(&text, Path::new("q.vtu")).unwrap(), vtu, "{encoding:?}");
    }
    let text = written(&vtu);
    let swapped = text.replacen("10 10 10 24", "24 10 10 24", 1);
    assert_ne!(swapped, text, "the types line is where the test expects it");
    assert!(parse(&swapped).is_err());
}

#[test]
fn deep_nesting_and_truncation_are_errors() {
    // Deeply nested unknown elements neither overflow the stack nor take long: they are refused
    // where they go deeper than any `.vtu`.
    let depth = 100_000;
    let text = format!(
        "<VTKFile type=\"UnstructuredGrid\"><UnstructuredGrid>{}{}</UnstructuredGrid></VTKFile>",
        "<a>".repeat(depth),
        "</a>".repeat(depth)
    );
    let start = std::time::Instant::now();
    let err = message(&text);
    assert!(err.starts_with("m.vtu line 1: expected at most 64 levels of nested elements, found `<a>"), "{err}");
    assert!(start.elapsed().as_secs_f64() < 5.0);
    // 62 levels below the grid are still read (and found to lack a piece).
    let text = format!(
        "<VTKFile type=\"UnstructuredGrid\"><UnstructuredGrid>{}<b/>{}</UnstructuredGrid></VTKFile>",
        "<a x='>'>".repeat(62),
        "</a>".repeat(62)
    );
    assert!(message(&text).contains("expected a `<Piece>` element in `<UnstructuredGrid>`"), "{}", message(&text));
    // Cut anywhere, the sample names the file and a line within it.
    let full = written(&sample());
    let lines = full.lines().count() + 1;
    for cut in (0..full.len()).step_by(7) {
        let err = parse(&full[..cut]).unwrap_err();
        let IoError::Parse { line, .. } = &err else { panic!("cut at {cut}: {err:?}") };
        assert!(*line >= 1 && *line <= lines, "cut at {cut}: {err}");
        assert!(err.to_string().starts_with("m.vtu line "), "{err}");
    }
}

/// Binary arrays longer than one parallel encoding chunk (24,576 values) of every width
/// (f64 points, i64 connectivity and offsets, u8 types, i32 cell data, with lengths that
/// are not multiples of 3) read back bit for bit, and each base64 line is the encoding of
/// the whole byte stream at once (count, then values), as VTK reads it.
#[test]
fn long_binary_arrays_are_one_base64_stream() {
    use base64::Engine;
    let mesh = box_mesh([31, 30, 29], 0.01, BoxSplit::Conforming).unwrap();
    let mut vtu = VtuMesh::from_tet_mesh(&mesh);
    let nt = vtu.tets.len();
    assert!(3 * vtu.points.len() > 2 * 24_576 && nt > 24_576, "{nt} tets");
    vtu.cell_data.push(VtuArray::int32("material", 1, (0..nt as i32).map(|t| t % 7 - 3)));
    vtu.point_data.push(VtuArray::float64("root", 1, (0..vtu.points.len()).map(|i| (i as f64).sqrt()).collect()));
    // Lengths that leave 1 and 2 values past the chunks.
    vtu.field_data.push(VtuArray::float64("long", 1, (0..49_153).map(|i| 1.0 / (i as f64 + 0.5)).collect()));
    vtu.field_data.push(VtuArray::int32("longer", 1, (0..49_154).map(|i| i * 7 - 100_000)));
    let mut out = Vec::new();
    write_vtu_with(&mut out, &vtu, VtuEncoding::Binary).unwrap();
    let text = String::from_utf8(out).unwrap();
    let back = parse(&text).unwrap();
    assert_eq!(back, vtu);
    assert_eq!(bits(&back), bits(&vtu));
    // The points' line against one encoding of count and values.
    let mut bytes = ((24 * vtu.points.len()) as u64).to_le_bytes().to_vec();
    for p in &vtu.points {
        for c in p {
            bytes.extend_from_slice(&c.to_le_bytes());
        }
    }
    let reference = base64::engine::general_purpose::STANDARD.encode(&bytes);
    assert!(text.lines().any(|l| l.trim() == reference), "the points' base64 line");
    // The types (one byte each) likewise.
    let mut types = (nt as u64).to_le_bytes().to_vec();
    types.extend(std::iter::repeat_n(10u8, nt));
    let reference = base64::engine::general_purpose::STANDARD.encode(&types);
    assert!(text.lines().any(|l| l.trim() == reference), "the types' base64 line");
}
