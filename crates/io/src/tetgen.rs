use crate::text::{finite, plural, quoted, read_text, DataLines};
use crate::IoError;
use std::ffi::OsString;
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use tetfem_mesh::{MeshError, MeshReport, TetMesh, Vector3};

/// A tet mesh read from a TetGen `.node`/`.ele` pair, with everything else the files hold.
#[derive(Debug, Clone, PartialEq)]
pub struct TetGenMesh {
    /// The validated mesh, vertex indices 0-based. Its tets are the files' first four
    /// nodes of each element, re-oriented where negative (see [`TetMesh::new`]).
    pub mesh: TetMesh,
    /// What validation repaired or noticed. The midside nodes of a 10-node file are listed
    /// as unreferenced vertices, since no 4-node tet uses them.
    pub report: MeshReport,
    /// The numbering base of the files (0 or 1), taken from the first point's index.
    pub first_index: usize,
    /// The number of the `.ele` file's first element (0 or 1): tet `t` is its element
    /// `first_element + t`, the number to name it by to whoever wrote the file.
    pub first_element: usize,
    /// Per point, its attributes (as many as the `.node` header announces, often none).
    pub node_attributes: Vec<Vec<f64>>,
    /// Per point, its boundary marker, if the `.node` header announces markers.
    pub node_markers: Option<Vec<i64>>,
    /// Per tet, its attributes (region attributes), as many as the `.ele` header announces.
    pub tet_attributes: Vec<Vec<f64>>,
    /// For a 10-node `.ele`, per tet its nodes 5 to 10 (0-based), in the file's order.
    ///
    /// They follow the file's corner order; a re-oriented tet (see [`MeshReport::reoriented`])
    /// has corners 3 and 4 swapped in `mesh` relative to the file, which these are not
    /// adjusted for.
    pub quadratic_nodes: Option<Vec<[usize; 6]>>,
    /// The faces of a `.face` file next to the mesh (see [`read_tetgen_base`]): per face
    /// its three vertices (0-based, in the file's order) and its boundary marker (0 where
    /// the file has no markers). `None` where no `.face` file was read.
    pub faces: Option<Vec<([usize; 3], i64)>>,
}

/// Reads a TetGen `.node`/`.ele` pair; see [`parse_tetgen`] for the accepted syntax.
///
/// # Errors
/// [`IoError::Io`] if a file cannot be read, otherwise as [`parse_tetgen`].
pub fn read_tetgen(node_path: impl AsRef<Path>, ele_path: impl AsRef<Path>) -> Result<TetGenMesh, IoError> {
    let (node_path, ele_path) = (node_path.as_ref(), ele_path.as_ref());
    let node_text = read_text(node_path)?;
    let ele_text = read_text(ele_path)?;
    parse_tetgen(&node_text, node_path, &ele_text, ele_path)
}

/// Reads `<base>.node` and `<base>.ele`, and `<base>.face` into [`TetGenMesh::faces`] if
/// that file exists. `base` may also end in `.node`, `.ele` or `.face` itself (`spot.1`,
/// `spot.1.node`, `spot.1.ele` and `spot.1.face` all read the same files).
///
/// The `.face` file is numbered like the `.node` file; see [`parse_tetgen_faces`].
///
/// # Errors
/// As [`read_tetgen`], and as [`read_tetgen_faces`] for the `.face` file, whose vertex
/// indices must also lie within the `.node` file's points.
pub fn read_tetgen_base(base: impl AsRef<Path>) -> Result<TetGenMesh, IoError> {
    let base = base.as_ref();
    let base = match base.extension().and_then(|e| e.to_str()) {
        Some("node" | "ele" | "face") => base.with_extension(""),
        _ => base.to_path_buf(),
    };
    // `spot.1` has the "extension" 1, so the suffix is appended, never substituted.
    let with = |suffix: &str| {
        let mut name = OsString::from(base.as_os_str());
        name.push(suffix);
        PathBuf::from(name)
    };
    let mut mesh = read_tetgen(with(".node"), with(".ele"))?;
    let face_path = with(".face");
    // Reading and treating "not found" as absent avoids a race between a check and the read.
    let face_text = match read_text(&face_path) {
        Ok(text) => text,
        Err(IoError::Io { source, .. }) if source.kind() == io::ErrorKind::NotFound => return Ok(mesh),
        Err(e) => return Err(e),
    };
    let faces = parse_faces(&face_text, &face_path, mesh.first_index, Some(mesh.mesh.num_vertices()))?;
    mesh.faces = Some(faces);
    Ok(mesh)
}

/// Reads a TetGen `.face` file; see [`parse_tetgen_faces`].
///
/// # Errors
/// [`IoError::Io`] if the file cannot be read, otherwise as [`parse_tetgen_faces`].
pub fn read_tetgen_faces(path: impl AsRef<Path>, first_index: usize) -> Result<Vec<([usize; 3], i64)>, IoError> {
    let path = path.as_ref();
    let text = read_text(path)?;
    parse_tetgen_faces(&text, path, first_index)
}

/// Parses the text of a TetGen `.face` file (triangular faces, usually the boundary of the
/// mesh with their markers); `path` is only used in errors.
///
/// A header `<#faces> [<boundary markers 0|1>]` (default 0), then one line per face:
/// `<index> <v1> <v2> <v3> [marker]`. Comments, blank lines and face numbering follow
/// [`parse_tetgen`]'s `.ele` rules. Vertex indices are numbered from `first_index`, the
/// numbering base of the matching `.node` file ([`TetGenMesh::first_index`]); they are
/// returned 0-based, in the file's order, each face with its marker (0 where the header
/// announces none). The columns of adjacent tets that `tetgen -nn` adds are not accepted.
///
/// This function does not know the number of points, so it only checks that indices are
/// at least `first_index`; [`read_tetgen_base`] also checks them against the `.node` file.
///
/// # Errors
/// [`IoError::Parse`] naming the file and line for malformed, missing or extra data, a
/// vertex index below `first_index` or a face using a vertex twice.
pub fn parse_tetgen_faces(text: &str, path: &Path, first_index: usize) -> Result<Vec<([usize; 3], i64)>, IoError> {
    parse_faces(text, path, first_index, None)
}

/// Parses the texts of a TetGen `.node` and `.ele` file; the paths are only used in errors.
///
/// `.node`: a header `<#points> [<dimension = 3> [<#attributes> [<boundary markers 0|1>]]]`
/// (missing fields default to TetGen's 3, 0, 0), then one line per point:
/// `<index> <x> <y> <z> [attributes…] [marker]`.
/// `.ele`: a header `<#tets> [<nodes per tet 4|10> [<#attributes>]]` (defaults 4, 0), then
/// `<index> <n1> … <n4> [<n5> … <n10>] [attributes…]`.
///
/// A `#` starts a comment anywhere on a line; blank lines are skipped. The first point's
/// index (0 or 1) sets the numbering base of both files; point indices must then count up
/// by one, element indices likewise from 0 or 1. Each line must have exactly the fields its
/// header announces, and nothing may follow the last point or element.
///
/// # Errors
/// [`IoError::Parse`] naming the file and line for malformed, missing or extra data, a
/// non-finite coordinate, a node index out of range or a tet using a node twice;
/// [`IoError::Mesh`] naming the `.ele` file (and line, for a degenerate tet) if the tets do
/// not form a valid mesh.
pub fn parse_tetgen(node_text: &str, node_path: &Path, ele_text: &str, ele_path: &Path) -> Result<TetGenMesh, IoError> {
    let nodes = parse_node(node_text, node_path)?;
    let ele = parse_ele(ele_text, ele_path, nodes.first_index, nodes.positions.len())?;
    let (mesh, report) = TetMesh::new(nodes.positions, ele.tets).map_err(|source| {
        let tet = match source {
            MeshError::IndexOutOfRange { tet, .. }
            | MeshError::RepeatedVertex { tet, .. }
            | MeshError::DegenerateTet { tet, .. }
            | MeshError::VolumeOutOfRange { tet, .. } => Some(tet),
            _ => None,
        };
        IoError::Mesh {
            path: ele_path.to_path_buf(),
            line: tet.and_then(|t| ele.lines.get(t).copied()),
            element: tet.map(|t| ele.first_number + t),
            source,
        }
    })?;
    Ok(TetGenMesh {
        mesh,
        report,
        first_index: nodes.first_index,
        first_element: ele.first_number,
        node_attributes: nodes.attributes,
        node_markers: nodes.markers,
        tet_attributes: ele.attributes,
        quadratic_nodes: ele.quadratic,
        faces: None,
    })
}

struct Nodes {
    first_index: usize,
    positions: Vec<Vector3<f64>>,
    attributes: Vec<Vec<f64>>,
    markers: Option<Vec<i64>>,
}

struct Elements {
    first_number: usize,
    tets: Vec<[usize; 4]>,
    /// Line of each tet, to locate mesh errors.
    lines: Vec<usize>,
    attributes: Vec<Vec<f64>>,
    quadratic: Option<Vec<[usize; 6]>>,
}

/// Parses a header of up to `defaults.len()` non-negative integers, filling in defaults.
fn header<const N: usize>(
    lines: &mut DataLines,
    path: &Path,
    defaults: [usize; N],
    expected: &str,
) -> Result<(usize, [usize; N]), IoError> {
    let (n, line) = lines.next().ok_or_else(|| IoError::parse(path, lines.eof_line(), expected, "end of file"))?;
    let words: Vec<&str> = line.split_whitespace().collect();
    if words.len() > N {
        return Err(IoError::parse(path, n, expected, format!("{} fields", words.len())));
    }
    let mut values = defaults;
    for (value, word) in values.iter_mut().zip(&words) {
        *value = word.parse().map_err(|_| IoError::parse(path, n, expected, quoted(word)))?;
    }
    Ok((n, values))
}

/// The words of the next data line, which must number exactly `count`.
fn record<'a>(
    lines: &mut DataLines<'a>,
    path: &Path,
    count: usize,
    expected: &dyn Fn() -> String,
) -> Result<(usize, Vec<&'a str>), IoError> {
    let (n, line) = lines.next().ok_or_else(|| IoError::parse(path, lines.eof_line(), expected(), "end of file"))?;
    let words: Vec<&str> = line.split_whitespace().collect();
    if words.len() != count {
        return Err(IoError::parse(path, n, expected(), words.len().to_string()));
    }
    Ok((n, words))
}

/// Fields per record; the attribute count comes from the file and may be absurd.
fn field_count(fixed: usize, attributes: usize, path: &Path, line: usize) -> Result<usize, IoError> {
    fixed
        .checked_add(attributes)
        .ok_or_else(|| IoError::parse(path, line, "a usable attribute count", attributes.to_string()))
}

fn expect_end(lines: &mut DataLines, path: &Path, what: String) -> Result<(), IoError> {
    match lines.next() {
        Some((n, line)) => Err(IoError::parse(path, n, format!("end of file after {what}"), quoted(line))),
        None => Ok(()),
    }
}

fn parse_node(text: &str, path: &Path) -> Result<Nodes, IoError> {
    let mut lines = DataLines::new(text, true);
    let expected_header = "a header `<#points> <dimension> <#attributes> <boundary markers>`";
    let (n, [count, dim, nattr, markers]) = header(&mut lines, path, [0, 3, 0, 0], expected_header)?;
    if dim != 3 {
        return Err(IoError::parse(path, n, "dimension 3", dim.to_string()));
    }
    if markers > 1 {
        return Err(IoError::parse(path, n, "0 or 1 boundary markers", markers.to_string()));
    }
    let has_markers = markers == 1;
    let fields = field_count(4 + markers, nattr, path, n)?;
    let expected = || {
        let mut s = format!("{fields} numbers (index, x, y, z");
        if nattr > 0 {
            s += &format!(", {}", plural(nattr, "attribute"));
        }
        if has_markers {
            s += ", boundary marker";
        }
        s + ")"
    };
    // Capacity is bounded by the text so that a huge count in a short file cannot exhaust memory.
    let cap = count.min(text.len() / 8);
    let mut nodes = Nodes {
        first_index: 0,
        positions: Vec::with_capacity(cap),
        attributes: Vec::with_capacity(cap),
        markers: None,
    };
    let mut marker_values = Vec::new();
    for p in 0..count {
        let (n, words) = record(&mut lines, path, fields, &expected)?;
        let index: usize = words[0].parse().map_err(|_| IoError::parse(path, n, "a point index", quoted(words[0])))?;
        if p == 0 {
            if index > 1 {
                return Err(IoError::parse(path, n, "first point index 0 or 1", index.to_string()));
            }
            nodes.first_index = index;
        } else if index != nodes.first_index + p {
            return Err(IoError::parse(path, n, format!("point index {}", nodes.first_index + p), index.to_string()));
        }
        let mut xyz = [0.0; 3];
        for (c, word) in xyz.iter_mut().zip(&words[1..4]) {
            *c = finite(word).ok_or_else(|| IoError::parse(path, n, "a finite coordinate", quoted(word)))?;
        }
        nodes.positions.push(Vector3::from(xyz));
        let attributes = words[4..4 + nattr]
            .iter()
            .map(|w| w.parse::<f64>().map_err(|_| IoError::parse(path, n, "a number (attribute)", quoted(w))))
            .collect::<Result<_, _>>()?;
        nodes.attributes.push(attributes);
        if has_markers {
            let word = words[4 + nattr];
            let marker =
                word.parse().map_err(|_| IoError::parse(path, n, "an integer boundary marker", quoted(word)))?;
            marker_values.push(marker);
        }
    }
    expect_end(&mut lines, path, plural(count, "point"))?;
    nodes.markers = has_markers.then_some(marker_values);
    Ok(nodes)
}

fn parse_ele(text: &str, path: &Path, first_index: usize, num_nodes: usize) -> Result<Elements, IoError> {
    let mut lines = DataLines::new(text, true);
    let expected_header = "a header `<#tets> <nodes per tet> <#attributes>`";
    let (n, [count, per_tet, nattr]) = header(&mut lines, path, [0, 4, 0], expected_header)?;
    if per_tet != 4 && per_tet != 10 {
        return Err(IoError::parse(path, n, "4 or 10 nodes per tet", per_tet.to_string()));
    }
    let fields = field_count(1 + per_tet, nattr, path, n)?;
    let expected = || {
        if nattr == 0 {
            format!("{fields} integers (index and {per_tet} vertices)")
        } else {
            format!("{fields} numbers (index, {per_tet} vertices and {})", plural(nattr, "attribute"))
        }
    };
    let last_index = first_index + num_nodes;
    let node = |n: usize, word: &str| -> Result<usize, IoError> {
        match word.parse::<i64>() {
            Ok(i) if i >= first_index as i64 && (i as u64) < last_index as u64 => Ok(i as usize - first_index),
            _ if num_nodes == 0 => {
                Err(IoError::parse(path, n, "no vertex index (the .node file has no points)", quoted(word)))
            }
            _ => {
                let range = format!("a vertex index from {first_index} to {}", last_index - 1);
                Err(IoError::parse(path, n, range, quoted(word)))
            }
        }
    };
    let cap = count.min(text.len() / 8);
    let mut ele = Elements {
        first_number: 0,
        tets: Vec::with_capacity(cap),
        lines: Vec::with_capacity(cap),
        attributes: Vec::with_capacity(cap),
        quadratic: (per_tet == 10).then(|| Vec::with_capacity(cap)),
    };
    for t in 0..count {
        let (n, words) = record(&mut lines, path, fields, &expected)?;
        let index: usize =
            words[0].parse().map_err(|_| IoError::parse(path, n, "an element index", quoted(words[0])))?;
        if t == 0 {
            if index > 1 {
                return Err(IoError::parse(path, n, "first element index 0 or 1", index.to_string()));
            }
            ele.first_number = index;
        } else if index != ele.first_number + t {
            return Err(IoError::parse(path, n, format!("element index {}", ele.first_number + t), index.to_string()));
        }
        let mut tet = [0; 4];
        for (v, word) in tet.iter_mut().zip(&words[1..5]) {
            *v = node(n, word)?;
        }
        for a in 0..4 {
            if tet[a + 1..].contains(&tet[a]) {
                let found = format!("vertex {} twice", tet[a] + first_index);
                return Err(IoError::parse(path, n, "4 distinct corner vertices", found));
            }
        }
        ele.tets.push(tet);
        ele.lines.push(n);
        if let Some(quadratic) = &mut ele.quadratic {
            let mut extra = [0; 6];
            for (v, word) in extra.iter_mut().zip(&words[5..11]) {
                *v = node(n, word)?;
            }
            quadratic.push(extra);
        }
        let attributes = words[1 + per_tet..]
            .iter()
            .map(|w| w.parse::<f64>().map_err(|_| IoError::parse(path, n, "a number (attribute)", quoted(w))))
            .collect::<Result<_, _>>()?;
        ele.attributes.push(attributes);
    }
    expect_end(&mut lines, path, plural(count, "element"))?;
    Ok(ele)
}

/// Parses a `.face` file; with `num_nodes`, vertex indices must also name one of that many points.
fn parse_faces(
    text: &str,
    path: &Path,
    first_index: usize,
    num_nodes: Option<usize>,
) -> Result<Vec<([usize; 3], i64)>, IoError> {
    let mut lines = DataLines::new(text, true);
    let expected_header = "a header `<#faces> <boundary markers>`";
    let (n, [count, markers]) = header(&mut lines, path, [0, 0], expected_header)?;
    if markers > 1 {
        return Err(IoError::parse(path, n, "0 or 1 boundary markers", markers.to_string()));
    }
    let has_markers = markers == 1;
    let fields = 4 + markers;
    let expected = || {
        if has_markers {
            "5 integers (index, 3 vertices, boundary marker)".to_string()
        } else {
            "4 integers (index and 3 vertices)".to_string()
        }
    };
    let vertex = |n: usize, word: &str| -> Result<usize, IoError> {
        let index = word.parse::<i64>().ok().filter(|&i| i >= 0).and_then(|i| usize::try_from(i).ok());
        match (index, num_nodes) {
            (Some(i), Some(num)) if i >= first_index && i - first_index < num => Ok(i - first_index),
            (_, Some(0)) => {
                Err(IoError::parse(path, n, "no vertex index (the .node file has no points)", quoted(word)))
            }
            (_, Some(num)) => {
                let range = format!("a vertex index from {first_index} to {}", first_index + num - 1);
                Err(IoError::parse(path, n, range, quoted(word)))
            }
            (Some(i), None) if i >= first_index => Ok(i - first_index),
            (_, None) => {
                Err(IoError::parse(path, n, format!("a vertex index of at least {first_index}"), quoted(word)))
            }
        }
    };
    // Capacity is bounded by the text so that a huge count in a short file cannot exhaust memory.
    let mut faces = Vec::with_capacity(count.min(text.len() / 8));
    let mut first_number = 0;
    for f in 0..count {
        let (n, words) = record(&mut lines, path, fields, &expected)?;
        let index: usize = words[0].parse().map_err(|_| IoError::parse(path, n, "a face index", quoted(words[0])))?;
        if f == 0 {
            if index > 1 {
                return Err(IoError::parse(path, n, "first face index 0 or 1", index.to_string()));
            }
            first_number = index;
        } else if index != first_number + f {
            return Err(IoError::parse(path, n, format!("face index {}", first_number + f), index.to_string()));
        }
        let mut face = [0; 3];
        for (v, word) in face.iter_mut().zip(&words[1..4]) {
            *v = vertex(n, word)?;
        }
        if face[0] == face[1] || face[0] == face[2] || face[1] == face[2] {
            let twice = if face[0] == face[1] || face[0] == face[2] { face[0] } else { face[1] };
            let found = format!("vertex {} twice", twice + first_index);
            return Err(IoError::parse(path, n, "3 distinct vertices", found));
        }
        let marker = if has_markers {
            let word = words[4];
            word.parse().map_err(|_| IoError::parse(path, n, "an integer boundary marker", quoted(word)))?
        } else {
            0
        };
        faces.push((face, marker));
    }
    expect_end(&mut lines, path, plural(count, "face"))?;
    Ok(faces)
}

/// Writes `positions` as a TetGen `.node` file: header `N 3 0 0`, then `i x y z` with
/// 1-based indices (TetGen's default output).
///
/// Coordinates are written with the shortest text that reads back to the same `f64`, so
/// [`read_tetgen`] recovers them bit for bit. `w` should be buffered (as in
/// [`write_atomic`](crate::write_atomic)).
///
/// # Errors
/// Errors of `w`, and [`io::ErrorKind::InvalidInput`] for a non-finite coordinate, which
/// [`read_tetgen`] would refuse (nothing is written then).
pub fn write_tetgen_node<W: Write + ?Sized>(w: &mut W, positions: &[Vector3<f64>]) -> io::Result<()> {
    use crate::text::Exact;
    crate::text::check_writable(positions, None, f64::MAX)?;
    writeln!(w, "{} 3 0 0", positions.len())?;
    for (i, p) in positions.iter().enumerate() {
        writeln!(w, "{} {} {} {}", i + 1, Exact(p.x), Exact(p.y), Exact(p.z))?;
    }
    writeln!(w, "# Generated by tetfem")
}

/// Writes `tets` (0-based vertex indices) as a TetGen `.ele` file: header `T 4 0`, then
/// `i n1 n2 n3 n4`, all 1-based to match [`write_tetgen_node`].
///
/// # Errors
/// Errors of `w`.
pub fn write_tetgen_ele<W: Write + ?Sized>(w: &mut W, tets: &[[usize; 4]]) -> io::Result<()> {
    writeln!(w, "{} 4 0", tets.len())?;
    for (i, [a, b, c, d]) in tets.iter().enumerate() {
        writeln!(w, "{} {} {} {} {}", i + 1, a + 1, b + 1, c + 1, d + 1)?;
    }
    writeln!(w, "# Generated by tetfem")
}
