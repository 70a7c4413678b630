//! VTK XML UnstructuredGrid (`.vtu`) files: tet meshes with point, cell and field data, in
//! the ASCII or inline binary layout that ParaView, VTK and meshio read.

use crate::text::{quoted, read_text, Exact};
use crate::IoError;
use std::borrow::Cow;
use std::io::{self, Write};
use std::path::Path;
use tetfem_mesh::TetMesh;

/// VTK's cell type number of a linear tetrahedron.
const VTK_TETRA: i64 = 10;
const VTK_QUADRATIC_TETRA: i64 = 24;

/// How the values of a [`VtuArray`] are stored in the file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum VtuKind {
    /// 64-bit floating point, VTK's `Float64`.
    #[default]
    Float64,
    /// 32-bit signed integers, VTK's `Int32`, e.g. material ids. The values must be whole
    /// numbers within `i32`'s range (a −0 reads back as 0).
    Int32,
}

/// A named data array: `values.len() / components` tuples of `components` values each,
/// stored flat (tuple after tuple).
#[derive(Debug, Clone, PartialEq)]
pub struct VtuArray {
    /// The array's name, as ParaView lists it.
    pub name: String,
    /// Values per tuple (1 for a scalar, 3 for a vector, 9 for a 3×3 tensor), at least 1.
    pub components: usize,
    /// All values, tuple after tuple.
    pub values: Vec<f64>,
    /// The type the values are written as.
    pub kind: VtuKind,
}

impl VtuArray {
    /// A `Float64` array.
    pub fn float64(name: impl Into<String>, components: usize, values: Vec<f64>) -> Self {
        VtuArray { name: name.into(), components, values, kind: VtuKind::Float64 }
    }

    /// An `Int32` array.
    pub fn int32(name: impl Into<String>, components: usize, values: impl IntoIterator<Item = i32>) -> Self {
        let values = values.into_iter().map(f64::from).collect();
        VtuArray { name: name.into(), components, values, kind: VtuKind::Int32 }
    }

    /// Number of tuples, `values.len() / components` (0 when `components` is 0).
    pub fn tuples(&self) -> usize {
        self.values.len().checked_div(self.components).unwrap_or(0)
    }
}

/// A tet mesh with its data, as a `.vtu` file holds it.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct VtuMesh {
    /// Point positions.
    pub points: Vec<[f64; 3]>,
    /// Tets as four 0-based indices into `points` (VTK_TETRA, VTK's corner order).
    pub tets: Vec<[usize; 4]>,
    /// 10-node tets (VTK_QUADRATIC_TETRA): corners, then the nodes on edges 01, 12, 20,
    /// 03, 13, 23 (the order of `tetfem_mesh::TET_EDGES`). They follow `tets` in cell order.
    pub tets10: Vec<[usize; 10]>,
    /// Arrays with one tuple per point (`<PointData>`).
    pub point_data: Vec<VtuArray>,
    /// Arrays with one tuple per tet (`<CellData>`).
    pub cell_data: Vec<VtuArray>,
    /// Arrays of any length belonging to the whole mesh (`<FieldData>`), e.g. the time.
    pub field_data: Vec<VtuArray>,
}

impl VtuMesh {
    /// Number of cells: 4-node and then 10-node tets.
    pub fn num_cells(&self) -> usize {
        self.tets.len() + self.tets10.len()
    }

    /// The points and tets of `mesh`, with no data arrays.
    pub fn from_tet_mesh(mesh: &TetMesh) -> Self {
        VtuMesh {
            points: mesh.vertices().iter().map(|p| [p.x, p.y, p.z]).collect(),
            tets: mesh.tets().to_vec(),
            ..VtuMesh::default()
        }
    }
}

/// How [`write_vtu_with`] stores the data arrays.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum VtuEncoding {
    /// Text (`format="ascii"`): readable, one tuple per line, about 20 bytes per `Float64`.
    #[default]
    Ascii,
    /// Inline base64 of the little-endian values after a `UInt64` byte count
    /// (`format="binary"`, uncompressed): about 11 bytes per `Float64`, for large meshes.
    Binary,
}

/// Writes `mesh` as a VTK XML UnstructuredGrid file (`.vtu`, format version 1.0) with
/// ASCII data arrays; see [`write_vtu_with`].
///
/// # Errors
/// As [`write_vtu_with`].
pub fn write_vtu<W: Write + ?Sized>(w: &mut W, mesh: &VtuMesh) -> io::Result<()> {
    write_vtu_with(w, mesh, VtuEncoding::Ascii)
}

/// Writes `mesh` as a VTK XML UnstructuredGrid file (`.vtu`, format version 1.0,
/// little-endian, `UInt64` headers) with its data arrays stored as `encoding` says.
///
/// Point data and cell data go into the piece's `<PointData>` and `<CellData>`, field data
/// into `<FieldData>` of the grid (with `NumberOfTuples`). As in VTK's own files,
/// `NumberOfComponents` is written for arrays of more than one component only. Points are
/// `Float64` triples; the cells are `Int64` `connectivity` and `offsets` (4, 8, 12, … for 4-node tets, then steps of 10) and
/// `UInt8` `types` (10, VTK_TETRA, for `tets`; 24, VTK_QUADRATIC_TETRA, for `tets10`). ASCII values are written with the shortest text
/// that reads back to the same `f64`, and binary ones as their bytes, so [`parse_vtu`]
/// recovers them bit for bit either way. Array names are XML-escaped. Nothing is written
/// unless the whole mesh is valid. `w` should be buffered (as in
/// [`write_atomic`](crate::write_atomic)).
///
/// # Errors
/// [`io::ErrorKind::InvalidInput`], naming the point, tet or array and the position in it,
/// for a non-finite coordinate or value (VTK's ASCII reader cannot read them, and binary
/// files refuse them too so that both encodings take the same meshes), a tet
/// vertex index out of range, an array whose length does not match its components and
/// the number of points or tets, an array with no components, an empty or duplicate array
/// name (per section), a name with a character XML cannot hold, or an `Int32` value that is
/// not a whole number in `i32`'s range. Otherwise errors of `w`.
pub fn write_vtu_with<W: Write + ?Sized>(w: &mut W, mesh: &VtuMesh, encoding: VtuEncoding) -> io::Result<()> {
    validate(mesh)?;
    let (num_points, num_cells) = (mesh.points.len(), mesh.num_cells());
    let format = match encoding {
        VtuEncoding::Ascii => "ascii",
        VtuEncoding::Binary => "binary",
    };
    w.write_all(b"<?xml version=\"1.0\"?>\n")?;
    w.write_all(
        b"<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n",
    )?;
    w.write_all(b"  <UnstructuredGrid>\n")?;
    if !mesh.field_data.is_empty() {
        w.write_all(b"    <FieldData>\n")?;
        for array in &mesh.field_data {
            write_array(w, array, true, encoding)?;
        }
        w.write_all(b"    </FieldData>\n")?;
    }
    writeln!(w, "    <Piece NumberOfPoints=\"{num_points}\" NumberOfCells=\"{num_cells}\">")?;
    for (tag, arrays) in [("PointData", &mesh.point_data), ("CellData", &mesh.cell_data)] {
        writeln!(w, "      <{tag}>")?;
        for array in arrays {
            write_array(w, array, false, encoding)?;
        }
        writeln!(w, "      </{tag}>")?;
    }
    const INDENT: &str = "        ";
    w.write_all(b"      <Points>\n")?;
    writeln!(w, "{INDENT}<DataArray type=\"Float64\" Name=\"Points\" NumberOfComponents=\"3\" format=\"{format}\">")?;
    write_values(w, encoding, INDENT, 3 * num_points, 3, |i| Value::F64(mesh.points[i / 3][i % 3]))?;
    w.write_all(b"      </Points>\n      <Cells>\n")?;
    writeln!(w, "{INDENT}<DataArray type=\"Int64\" Name=\"connectivity\" format=\"{format}\">")?;
    // Indices are below the number of points, which fits an i64.
    let linear = 4 * mesh.tets.len();
    let connectivity = |i: usize| {
        if i < linear {
            mesh.tets[i / 4][i % 4]
        } else {
            mesh.tets10[(i - linear) / 10][(i - linear) % 10]
        }
    };
    let per_line = if mesh.tets10.is_empty() { 4 } else { 10 };
    write_values(w, encoding, INDENT, linear + 10 * mesh.tets10.len(), per_line, |i| {
        Value::I64(connectivity(i) as i64)
    })?;
    writeln!(w, "{INDENT}<DataArray type=\"Int64\" Name=\"offsets\" format=\"{format}\">")?;
    let offset = |t: usize| if t < mesh.tets.len() { 4 * (t + 1) } else { linear + 10 * (t + 1 - mesh.tets.len()) };
    write_values(w, encoding, INDENT, num_cells, 8, |t| Value::I64(offset(t) as i64))?;
    writeln!(w, "{INDENT}<DataArray type=\"UInt8\" Name=\"types\" format=\"{format}\">")?;
    let kind = |t: usize| if t < mesh.tets.len() { VTK_TETRA } else { VTK_QUADRATIC_TETRA };
    write_values(w, encoding, INDENT, num_cells, 16, |t| Value::U8(kind(t) as u8))?;
    w.write_all(b"      </Cells>\n    </Piece>\n  </UnstructuredGrid>\n</VTKFile>\n")
}

/// One value to write, with the type its array declares.
#[derive(Clone, Copy)]
enum Value {
    F64(f64),
    I32(i32),
    I64(i64),
    U8(u8),
}

impl std::fmt::Display for Value {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match *self {
            Value::F64(v) => Exact(v).fmt(f),
            Value::I32(v) => v.fmt(f),
            Value::I64(v) => v.fmt(f),
            Value::U8(v) => v.fmt(f),
        }
    }
}

/// Writes `count` values and the closing tag of their array: in ASCII `per_line` to a
/// line, in binary as one base64 line.
fn write_values<W: Write + ?Sized>(
    w: &mut W,
    encoding: VtuEncoding,
    indent: &str,
    count: usize,
    per_line: usize,
    value: impl Fn(usize) -> Value,
) -> io::Result<()> {
    match encoding {
        VtuEncoding::Ascii => {
            for start in (0..count).step_by(per_line) {
                write!(w, "{indent} ")?;
                for i in start..count.min(start + per_line) {
                    write!(w, " {}", value(i))?;
                }
                w.write_all(b"\n")?;
            }
        }
        VtuEncoding::Binary => {
            // VTK reads the byte count and the data as one base64 stream when uncompressed.
            let mut bytes = vec![0; 8];
            for i in 0..count {
                match value(i) {
                    Value::F64(v) => bytes.extend_from_slice(&v.to_le_bytes()),
                    Value::I32(v) => bytes.extend_from_slice(&v.to_le_bytes()),
                    Value::I64(v) => bytes.extend_from_slice(&v.to_le_bytes()),
                    Value::U8(v) => bytes.push(v),
                }
            }
            let len = (bytes.len() - 8) as u64;
            bytes[..8].copy_from_slice(&len.to_le_bytes());
            write!(w, "{indent}  ")?;
            w.write_all(&base64(&bytes))?;
            w.write_all(b"\n")?;
        }
    }
    writeln!(w, "{indent}</DataArray>")
}

const BASE64: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";

/// Standard base64 with `=` padding.
fn base64(bytes: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let b = |i: usize| u32::from(chunk.get(i).copied().unwrap_or(0));
        let n = b(0) << 16 | b(1) << 8 | b(2);
        for k in 0..4 {
            out.push(if k <= chunk.len() { BASE64[(n >> (18 - 6 * k) & 63) as usize] } else { b'=' });
        }
    }
    out
}

/// Decodes base64, ignoring whitespace. Every group of four characters may end in padding,
/// so that separately encoded blocks written one after the other also decode.
fn unbase64(text: &str) -> Result<Vec<u8>, String> {
    let digits: Vec<u8> = text.bytes().filter(|b| !b.is_ascii_whitespace()).collect();
    // A stray character says more about what is wrong than the length it leads to.
    if let Some(&b) = digits.iter().find(|&&b| !(BASE64.contains(&b) || b == b'=')) {
        return Err(if b.is_ascii() { quoted(&(b as char).to_string()) } else { "a non-ASCII character".into() });
    }
    if !digits.len().is_multiple_of(4) {
        return Err(format!("{} characters, not a multiple of 4", digits.len()));
    }
    let mut out = Vec::with_capacity(digits.len() / 4 * 3);
    for group in digits.chunks_exact(4) {
        let pad = group.iter().rev().take_while(|&&b| b == b'=').count().min(2);
        let mut n = 0u32;
        for &b in &group[..4 - pad] {
            let digit = match b {
                b'A'..=b'Z' => b - b'A',
                b'a'..=b'z' => b - b'a' + 26,
                b'0'..=b'9' => b - b'0' + 52,
                b'+' => 62,
                b'/' => 63,
                // Only padding inside a group is left.
                _ => return Err("`=` before the end of a group of 4".into()),
            };
            n = n << 6 | u32::from(digit);
        }
        n <<= 6 * pad;
        out.extend_from_slice(&n.to_be_bytes()[1..4 - pad]);
    }
    Ok(out)
}

fn invalid(message: String) -> io::Error {
    io::Error::new(io::ErrorKind::InvalidInput, message)
}

fn validate(mesh: &VtuMesh) -> io::Result<()> {
    let num_points = mesh.points.len();
    for (i, p) in mesh.points.iter().enumerate() {
        if let Some(c) = p.iter().find(|c| !c.is_finite()) {
            return Err(invalid(format!("vtu: point {i} has the non-finite coordinate {c}")));
        }
    }
    let cells = mesh.tets.iter().map(|t| &t[..]).chain(mesh.tets10.iter().map(|t| &t[..]));
    for (t, cell) in cells.enumerate() {
        if let Some(v) = cell.iter().find(|&&v| v >= num_points) {
            return Err(invalid(format!("vtu: tet {t} uses point {v}, but there are {num_points} points")));
        }
    }
    check_arrays(&mesh.point_data, "point data", Some((num_points, "points")))?;
    check_arrays(&mesh.cell_data, "cell data", Some((mesh.num_cells(), "tets")))?;
    check_arrays(&mesh.field_data, "field data", None)
}

/// Checks one section's arrays; `count` is the number of tuples each must have, if fixed.
fn check_arrays(arrays: &[VtuArray], section: &str, count: Option<(usize, &str)>) -> io::Result<()> {
    for (i, a) in arrays.iter().enumerate() {
        if a.name.is_empty() {
            return Err(invalid(format!("vtu: {section} array {i} has an empty name")));
        }
        let label = format!("vtu: {section} array `{}`", a.name);
        if let Some(c) = a.name.chars().find(|&c| !xml_char(c)) {
            return Err(invalid(format!("{label}: its name holds {c:?}, which XML cannot represent")));
        }
        // Readers keep arrays by name (meshio in a dictionary), so a duplicate would be lost.
        if arrays[..i].iter().any(|b| b.name == a.name) {
            return Err(invalid(format!("{label}: a second array of that name")));
        }
        if a.components == 0 {
            return Err(invalid(format!("{label}: 0 components")));
        }
        let len = a.values.len();
        match count {
            Some((n, what)) if n.checked_mul(a.components) != Some(len) => {
                let c = a.components;
                return Err(invalid(format!("{label}: {len} values, expected {n} {what} × {c} components")));
            }
            None if len % a.components != 0 => {
                let c = a.components;
                return Err(invalid(format!("{label}: {len} values, not a multiple of its {c} components")));
            }
            _ => {}
        }
        for (j, &v) in a.values.iter().enumerate() {
            if !v.is_finite() {
                return Err(invalid(format!("{label}: value {j} is {v}, which VTK's ASCII reader cannot read")));
            }
            let whole_i32 = v.fract() == 0.0 && (f64::from(i32::MIN)..=f64::from(i32::MAX)).contains(&v);
            if a.kind == VtuKind::Int32 && !whole_i32 {
                return Err(invalid(format!("{label}: value {j} is {v}, not an Int32")));
            }
        }
    }
    Ok(())
}

/// Whether XML 1.0 can hold `c` at all (escaped or not).
fn xml_char(c: char) -> bool {
    !matches!(c, '\0'..='\u{8}' | '\u{b}' | '\u{c}' | '\u{e}'..='\u{1f}' | '\u{fffe}' | '\u{ffff}')
}

/// An attribute value with XML's special characters escaped; tabs and line breaks become
/// character references because a reader turns literal ones into spaces.
struct Escaped<'a>(&'a str);

impl std::fmt::Display for Escaped<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        for c in self.0.chars() {
            match c {
                '&' => f.write_str("&amp;")?,
                '<' => f.write_str("&lt;")?,
                '>' => f.write_str("&gt;")?,
                '"' => f.write_str("&quot;")?,
                '\'' => f.write_str("&apos;")?,
                '\t' => f.write_str("&#9;")?,
                '\n' => f.write_str("&#10;")?,
                '\r' => f.write_str("&#13;")?,
                c => std::fmt::Write::write_char(f, c)?,
            }
        }
        Ok(())
    }
}

/// Writes one validated data array, one tuple per line in ASCII.
fn write_array<W: Write + ?Sized>(w: &mut W, a: &VtuArray, field: bool, encoding: VtuEncoding) -> io::Result<()> {
    let indent = if field { "      " } else { "        " };
    let ty = match a.kind {
        VtuKind::Float64 => "Float64",
        VtuKind::Int32 => "Int32",
    };
    write!(w, "{indent}<DataArray type=\"{ty}\" Name=\"{}\"", Escaped(&a.name))?;
    if field {
        write!(w, " NumberOfTuples=\"{}\"", a.tuples())?;
    }
    // As VTK's own writer does: readers default to 1, and meshio then gives scalars as a
    // flat array rather than a column.
    if a.components > 1 {
        write!(w, " NumberOfComponents=\"{}\"", a.components)?;
    }
    match encoding {
        VtuEncoding::Ascii => w.write_all(b" format=\"ascii\">\n")?,
        VtuEncoding::Binary => w.write_all(b" format=\"binary\">\n")?,
    }
    write_values(w, encoding, indent, a.values.len(), a.components, |i| match a.kind {
        VtuKind::Float64 => Value::F64(a.values[i]),
        // Validated as a whole number in range, so the cast is exact.
        VtuKind::Int32 => Value::I32(a.values[i] as i32),
    })
}

/// Reads a `.vtu` file; see [`parse_vtu`].
///
/// # Errors
/// [`IoError::Io`] if the file cannot be read, otherwise as [`parse_vtu`].
pub fn read_vtu(path: impl AsRef<Path>) -> Result<VtuMesh, IoError> {
    let path = path.as_ref();
    let text = read_text(path)?;
    parse_vtu(&text, path)
}

/// Parses the text of a VTK XML UnstructuredGrid file whose cells are all tets (4-node, then
/// 10-node); `path` is only used in errors.
///
/// Reads what [`write_vtu_with`] writes, bit for bit, and files of other writers that keep
/// to that subset: a `<VTKFile type="UnstructuredGrid">` with one `<UnstructuredGrid>`, an
/// optional `<FieldData>` and one `<Piece>` with `<Points>`, `<Cells>` and optional
/// `<PointData>` and `<CellData>`. Data arrays may be ASCII or inline uncompressed binary
/// (`format="binary"`, with the file's `header_type` UInt32 or UInt64 and `byte_order`).
/// Arrays of type `Float32` or `Float64` are read as [`VtuKind::Float64`] (non-finite values
/// such as `nan` are accepted there, though not in the points), integer types (`Int8` …
/// `UInt64`) as [`VtuKind::Int32`], whose values must then fit `i32`. Unknown elements and
/// attributes (`RangeMin`, `<InformationKey>`, …) are ignored; comments, CDATA sections,
/// character references and single or double quotes are understood as XML defines them.
/// A document type declaration is not supported.
///
/// # Errors
/// [`IoError::Parse`] naming the file and line for malformed XML, a missing or unexpected
/// element or attribute, a cell type other than 10 (VTK_TETRA), appended or compressed
/// data (as ParaView writes by default; re-save as ASCII or uncompressed binary), a value
/// that is not a number of the array's type, malformed base64, a non-finite coordinate, a
/// point index out of range, or an array whose length does not match its header and the
/// piece's `NumberOfPoints`/`NumberOfCells`. Values inside binary data are located by the
/// line of their `<DataArray>`.
pub fn parse_vtu(text: &str, path: &Path) -> Result<VtuMesh, IoError> {
    let doc = Document::parse(text, path)?;
    doc.mesh()
}

/// An element of the document, in an arena so that neither building nor dropping a deeply
/// nested input recurses.
struct Element<'a> {
    name: &'a str,
    /// Line of the start tag.
    line: usize,
    attributes: Vec<(&'a str, Cow<'a, str>)>,
    children: Vec<usize>,
    /// The element's own character data, piece by piece with the line each starts on.
    text: Vec<(usize, Cow<'a, str>)>,
}

impl Element<'_> {
    fn attribute(&self, name: &str) -> Option<&str> {
        self.attributes.iter().find(|(n, _)| *n == name).map(|(_, v)| v.as_ref())
    }

    fn tag(&self) -> String {
        match self.attribute("Name") {
            Some(name) => quoted(&format!("<{} Name=\"{name}\">", self.name)),
            None => format!("`<{}>`", self.name),
        }
    }

    /// The whitespace-separated words of the element's text, each with its line.
    fn words(&self) -> impl Iterator<Item = (usize, &str)> + '_ {
        self.text.iter().flat_map(|(line, text)| {
            let line = *line;
            text.split('\n').enumerate().flat_map(move |(i, l)| l.split_ascii_whitespace().map(move |w| (line + i, w)))
        })
    }
}

struct Document<'a> {
    path: &'a Path,
    /// The root is element 0.
    elements: Vec<Element<'a>>,
}

/// Byte offsets of line starts, to turn offsets into 1-based line numbers.
struct LineIndex(Vec<usize>);

impl LineIndex {
    fn new(text: &str) -> Self {
        LineIndex(std::iter::once(0).chain(text.match_indices('\n').map(|(i, _)| i + 1)).collect())
    }

    fn line(&self, offset: usize) -> usize {
        self.0.partition_point(|&start| start <= offset)
    }
}

/// Characters that end an XML name in this subset.
fn ends_name(b: u8) -> bool {
    b.is_ascii_whitespace() || b"/>=<\"'?!&".contains(&b)
}

/// The XML tokenizer: positions are byte offsets into `text`, always on character
/// boundaries because they only ever move past ASCII delimiters or to the result of `find`.
struct Parser<'a> {
    text: &'a str,
    path: &'a Path,
    lines: LineIndex,
    eof_line: usize,
}

impl<'a> Parser<'a> {
    fn error(&self, at: usize, expected: impl Into<String>, found: impl Into<String>) -> IoError {
        let line = if at >= self.text.len() { self.eof_line } else { self.lines.line(at) };
        IoError::parse(self.path, line, expected, found)
    }

    /// What the text holds at `at`, for messages.
    fn found(&self, at: usize) -> String {
        match self.text.get(at..).and_then(|rest| rest.split('\n').next()).map(str::trim_end) {
            Some(rest) if !rest.is_empty() => quoted(rest),
            Some(_) if at < self.text.len() => "a line break".into(),
            _ => "end of file".into(),
        }
    }

    /// The offset just past `terminator`, searching from `from`.
    fn past(&self, from: usize, terminator: &str, expected: &str, start: usize) -> Result<usize, IoError> {
        match self.text[from..].find(terminator) {
            Some(i) => Ok(from + i + terminator.len()),
            None => Err(self.error(
                self.text.len(),
                format!("{expected} (opened on line {})", self.lines.line(start)),
                "end of file",
            )),
        }
    }

    fn skip_space(&self, mut at: usize) -> usize {
        while self.text.as_bytes().get(at).is_some_and(u8::is_ascii_whitespace) {
            at += 1;
        }
        at
    }

    fn name(&self, at: usize) -> Result<(&'a str, usize), IoError> {
        let bytes = self.text.as_bytes();
        let mut end = at;
        while bytes.get(end).is_some_and(|&b| !ends_name(b)) {
            end += 1;
        }
        if end == at {
            return Err(self.error(at, "a name", self.found(at)));
        }
        Ok((&self.text[at..end], end))
    }

    /// Replaces entity and character references in `raw`, which starts at offset `at`.
    fn decode(&self, raw: &'a str, at: usize) -> Result<Cow<'a, str>, IoError> {
        if !raw.contains('&') {
            return Ok(Cow::Borrowed(raw));
        }
        let mut out = String::with_capacity(raw.len());
        let mut rest = raw;
        let mut offset = at;
        while let Some(i) = rest.find('&') {
            out.push_str(&rest[..i]);
            let after = &rest[i + 1..];
            let reference = after.find(';').filter(|&end| end <= 10).map(|end| &after[..end]);
            let c = reference.and_then(|r| match r {
                "lt" => Some('<'),
                "gt" => Some('>'),
                "amp" => Some('&'),
                "quot" => Some('"'),
                "apos" => Some('\''),
                _ => {
                    let (digits, radix) = match r.strip_prefix("#x") {
                        Some(hex) => (hex, 16),
                        None => (r.strip_prefix('#')?, 10),
                    };
                    // `from_str_radix` would also take a sign, which XML does not allow.
                    let ok = !digits.is_empty() && digits.chars().all(|c| c.is_digit(radix));
                    let code = if ok { u32::from_str_radix(digits, radix).ok()? } else { return None };
                    char::from_u32(code).filter(|&c| xml_char(c))
                }
            });
            let Some(c) = c else {
                return Err(self.error(offset + i, "a reference such as `&amp;` or `&#38;`", self.found(offset + i)));
            };
            out.push(c);
            let used = i + 1 + reference.map_or(0, str::len) + 1;
            rest = &rest[used..];
            offset += used;
        }
        out.push_str(rest);
        Ok(Cow::Owned(out))
    }

    /// Parses the document into an arena of elements.
    fn parse(&self) -> Result<Vec<Element<'a>>, IoError> {
        let text = self.text;
        let mut elements: Vec<Element<'a>> = Vec::new();
        let mut open: Vec<usize> = Vec::new();
        let mut at = if text.starts_with('\u{feff}') { '\u{feff}'.len_utf8() } else { 0 };
        loop {
            let lt = text[at..].find('<').map_or(text.len(), |i| at + i);
            if lt > at {
                let chunk = &text[at..lt];
                match open.last() {
                    Some(&top) => {
                        let decoded = self.decode(chunk, at)?;
                        elements[top].text.push((self.lines.line(at), decoded));
                    }
                    None => {
                        if let Some(i) = chunk.find(|c: char| !c.is_ascii_whitespace()) {
                            let expected = if elements.is_empty() { "`<VTKFile …>`" } else { "end of file" };
                            return Err(self.error(at + i, expected, self.found(at + i)));
                        }
                    }
                }
            }
            if lt == text.len() {
                break;
            }
            let rest = &text[lt..];
            if rest.starts_with("<?") {
                at = self.past(lt + 2, "?>", "`?>` closing the declaration", lt)?;
            } else if rest.starts_with("<!--") {
                at = self.past(lt + 4, "-->", "`-->` closing the comment", lt)?;
            } else if rest.starts_with("<![CDATA[") {
                let end = self.past(lt + 9, "]]>", "`]]>` closing the CDATA section", lt)?;
                let Some(&top) = open.last() else {
                    return Err(self.error(lt, "`<VTKFile …>`", self.found(lt)));
                };
                elements[top].text.push((self.lines.line(lt), Cow::Borrowed(&text[lt + 9..end - 3])));
                at = end;
            } else if rest.starts_with("<!") {
                return Err(self.error(lt, "an element or comment (document types are not supported)", self.found(lt)));
            } else if rest.starts_with("</") {
                let (name, end) = self.name(lt + 2)?;
                let end = self.skip_space(end);
                if text.as_bytes().get(end) != Some(&b'>') {
                    return Err(self.error(end, format!("`>` closing `</{name}`"), self.found(end)));
                }
                match open.pop() {
                    Some(top) if elements[top].name == name => {}
                    Some(top) => {
                        let e = &elements[top];
                        let expected = format!("`</{}>` closing `<{}>` from line {}", e.name, e.name, e.line);
                        return Err(self.error(lt, expected, quoted(&format!("</{name}>"))));
                    }
                    None => return Err(self.error(lt, "end of file", quoted(&format!("</{name}>")))),
                }
                at = end + 1;
            } else {
                if open.is_empty() && !elements.is_empty() {
                    return Err(self.error(lt, "end of file after the root element", self.found(lt)));
                }
                let (element, end, empty) = self.start_tag(lt)?;
                let id = elements.len();
                if let Some(&parent) = open.last() {
                    elements[parent].children.push(id);
                }
                let name = element.name;
                elements.push(element);
                at = end;
                if !empty {
                    open.push(id);
                    // Appended data may be raw binary, not XML; only its end tag matters, and
                    // any array using it is rejected for its format.
                    if name == "AppendedData" {
                        match text[at..].rfind("</AppendedData") {
                            Some(i) => at += i,
                            None => return Err(self.error(text.len(), "`</AppendedData>`", "end of file")),
                        }
                    }
                }
            }
        }
        if let Some(&top) = open.last() {
            let e = &elements[top];
            let expected = format!("`</{}>` closing `<{}>` from line {}", e.name, e.name, e.line);
            return Err(self.error(text.len(), expected, "end of file"));
        }
        if elements.is_empty() {
            return Err(self.error(text.len(), "`<VTKFile …>`", "end of file"));
        }
        Ok(elements)
    }

    /// Parses the start tag at `lt`; returns the element, the offset past the tag and
    /// whether the tag was self-closing (`<…/>`).
    fn start_tag(&self, lt: usize) -> Result<(Element<'a>, usize, bool), IoError> {
        let bytes = self.text.as_bytes();
        let (name, mut at) = self.name(lt + 1)?;
        let mut element =
            Element { name, line: self.lines.line(lt), attributes: Vec::new(), children: Vec::new(), text: Vec::new() };
        loop {
            let spaced = self.skip_space(at);
            match bytes.get(spaced) {
                Some(b'>') => return Ok((element, spaced + 1, false)),
                Some(b'/') if bytes.get(spaced + 1) == Some(&b'>') => return Ok((element, spaced + 2, true)),
                Some(_) if spaced > at => {}
                _ => {
                    return Err(self.error(
                        spaced,
                        format!("an attribute, `>` or `/>` in `<{name}`"),
                        self.found(spaced),
                    ))
                }
            }
            let (key, end) = self.name(spaced)?;
            let eq = self.skip_space(end);
            if bytes.get(eq) != Some(&b'=') {
                return Err(self.error(eq, format!("`=` after attribute {key}"), self.found(eq)));
            }
            let open = self.skip_space(eq + 1);
            let quote = match bytes.get(open) {
                Some(&q @ (b'"' | b'\'')) => q as char,
                _ => return Err(self.error(open, format!("a quoted value of attribute {key}"), self.found(open))),
            };
            let Some(len) = self.text[open + 1..].find(quote) else {
                return Err(self.error(self.text.len(), format!("{quote} closing attribute {key}"), "end of file"));
            };
            let raw = &self.text[open + 1..open + 1 + len];
            if let Some(i) = raw.find('<') {
                return Err(self.error(open + 1 + i, format!("{quote} closing attribute {key}"), "`<`"));
            }
            // XML turns literal whitespace in attribute values into spaces (character
            // references are kept), which matters for names with line breaks.
            let value = if raw.contains(['\t', '\n', '\r']) {
                Cow::Owned(self.decode(&raw.replace(['\t', '\n', '\r'], " "), open + 1)?.into_owned())
            } else {
                self.decode(raw, open + 1)?
            };
            if element.attributes.iter().any(|(k, _)| *k == key) {
                return Err(self.error(spaced, format!("one attribute {key} in `<{name}>`"), "a second one"));
            }
            element.attributes.push((key, value));
            at = open + 1 + len + 1;
        }
    }
}

/// The number types of VTK data arrays.
#[derive(Clone, Copy, PartialEq)]
enum Scalar {
    Float32,
    Float64,
    Int8,
    UInt8,
    Int16,
    UInt16,
    Int32,
    UInt32,
    Int64,
    UInt64,
}

impl Scalar {
    fn from_name(name: &str) -> Option<Self> {
        Some(match name {
            "Float32" => Scalar::Float32,
            "Float64" => Scalar::Float64,
            "Int8" => Scalar::Int8,
            "UInt8" => Scalar::UInt8,
            "Int16" => Scalar::Int16,
            "UInt16" => Scalar::UInt16,
            "Int32" => Scalar::Int32,
            "UInt32" => Scalar::UInt32,
            "Int64" => Scalar::Int64,
            "UInt64" => Scalar::UInt64,
            _ => return None,
        })
    }

    fn is_float(self) -> bool {
        matches!(self, Scalar::Float32 | Scalar::Float64)
    }

    fn size(self) -> usize {
        match self {
            Scalar::Int8 | Scalar::UInt8 => 1,
            Scalar::Int16 | Scalar::UInt16 => 2,
            Scalar::Float32 | Scalar::Int32 | Scalar::UInt32 => 4,
            Scalar::Float64 | Scalar::Int64 | Scalar::UInt64 => 8,
        }
    }

    /// The value of `bytes` (exactly [`Scalar::size`] of them). 64-bit integers beyond
    /// 2^53 lose precision, which no check here is sensitive to.
    fn decode(self, bytes: &[u8], big_endian: bool) -> f64 {
        let mut b = [0u8; 8];
        b[..bytes.len()].copy_from_slice(bytes);
        if big_endian {
            b[..bytes.len()].reverse();
        }
        let [b0, b1, b2, b3, ..] = b;
        match self {
            Scalar::Float32 => f64::from(f32::from_le_bytes([b0, b1, b2, b3])),
            Scalar::Float64 => f64::from_le_bytes(b),
            Scalar::Int8 => f64::from(b0 as i8),
            Scalar::UInt8 => f64::from(b0),
            Scalar::Int16 => f64::from(i16::from_le_bytes([b0, b1])),
            Scalar::UInt16 => f64::from(u16::from_le_bytes([b0, b1])),
            Scalar::Int32 => f64::from(i32::from_le_bytes([b0, b1, b2, b3])),
            Scalar::UInt32 => f64::from(u32::from_le_bytes([b0, b1, b2, b3])),
            Scalar::Int64 => i64::from_le_bytes(b) as f64,
            Scalar::UInt64 => u64::from_le_bytes(b) as f64,
        }
    }
}

/// A data array's header attributes.
struct ArrayHeader<'e> {
    name: Option<&'e str>,
    scalar: Scalar,
    components: usize,
    binary: bool,
}

/// How many tuples an array must have, for checks and messages.
#[derive(Clone, Copy)]
struct Count {
    tuples: usize,
    what: &'static str,
    /// Values per tuple when not the array's own NumberOfComponents.
    per: Option<usize>,
}

fn tuples(tuples: usize, what: &'static str) -> Count {
    Count { tuples, what, per: None }
}

impl<'a> Document<'a> {
    fn parse(text: &'a str, path: &'a Path) -> Result<Self, IoError> {
        let eof_line = text.lines().count() + 1;
        let parser = Parser { text, path, lines: LineIndex::new(text), eof_line };
        Ok(Document { path, elements: parser.parse()? })
    }

    fn error(&self, line: usize, expected: impl Into<String>, found: impl Into<String>) -> IoError {
        IoError::parse(self.path, line, expected, found)
    }

    fn children<'d>(
        &'d self,
        parent: &'d Element<'a>,
        name: &'static str,
    ) -> impl Iterator<Item = &'d Element<'a>> + 'd {
        parent.children.iter().map(|&c| &self.elements[c]).filter(move |e| e.name == name)
    }

    /// The single child `name` of `parent`, or `None` if it has none.
    fn only_child<'d>(
        &'d self,
        parent: &'d Element<'a>,
        name: &'static str,
    ) -> Result<Option<&'d Element<'a>>, IoError> {
        let mut found = self.children(parent, name);
        let first = found.next();
        if let Some(second) = found.next() {
            return Err(self.error(second.line, format!("one `<{name}>` in `<{}>`", parent.name), "a second one"));
        }
        Ok(first)
    }

    fn required_child<'d>(&'d self, parent: &'d Element<'a>, name: &'static str) -> Result<&'d Element<'a>, IoError> {
        self.only_child(parent, name)?.ok_or_else(|| {
            let found = format!("`</{}>` without one", parent.name);
            self.error(parent.line, format!("a `<{name}>` element in `<{}>`", parent.name), found)
        })
    }

    fn count_attribute(&self, e: &Element<'a>, name: &str) -> Result<usize, IoError> {
        let value = e
            .attribute(name)
            .ok_or_else(|| self.error(e.line, format!("attribute {name} in `<{}>`", e.name), "none"))?;
        value.trim().parse().map_err(|_| self.error(e.line, format!("a count as {name}"), quoted(value)))
    }

    /// The line and text of value `index` of `array`, for messages: the word itself in
    /// ASCII data, the decoded value in binary data (which has no lines of its own).
    fn locate(&self, array: &Element<'a>, header: &ArrayHeader, index: usize, value: f64) -> (usize, String) {
        match array.words().nth(index) {
            Some((line, word)) if !header.binary => (line, quoted(word)),
            _ => (array.line, format!("{value} (value {index} of the binary data)")),
        }
    }

    fn mesh(&self) -> Result<VtuMesh, IoError> {
        let root = &self.elements[0];
        if root.name != "VTKFile" {
            return Err(self.error(root.line, "`<VTKFile …>`", quoted(&format!("<{}>", root.name))));
        }
        match root.attribute("type") {
            Some("UnstructuredGrid") => {}
            Some(other) => return Err(self.error(root.line, "type=\"UnstructuredGrid\"", quoted(other))),
            None => return Err(self.error(root.line, "type=\"UnstructuredGrid\" in `<VTKFile>`", "no type")),
        }
        let grid = self.required_child(root, "UnstructuredGrid")?;
        let mut mesh = VtuMesh::default();
        for field in self.children(grid, "FieldData") {
            for array in self.children(field, "DataArray") {
                mesh.field_data.push(self.data_array(array, None)?);
            }
        }
        let piece = self.required_child(grid, "Piece")?;
        let num_points = self.count_attribute(piece, "NumberOfPoints")?;
        let num_cells = self.count_attribute(piece, "NumberOfCells")?;

        let points = match self.only_child(piece, "Points")? {
            Some(points) => self.only_child(points, "DataArray")?,
            None => None,
        };
        match points {
            Some(array) => {
                let header = self.header(array)?;
                if header.components != 3 {
                    return Err(self.error(array.line, "3 components for the points", header.components.to_string()));
                }
                let values = self.values(array, &header, Some(tuples(num_points, "points")))?;
                if let Some(i) = values.iter().position(|v| !v.is_finite()) {
                    let (line, found) = self.locate(array, &header, i, values[i]);
                    return Err(self.error(line, "a finite coordinate", found));
                }
                mesh.points = values.chunks_exact(3).map(|p| [p[0], p[1], p[2]]).collect();
            }
            None if num_points == 0 => {}
            None => {
                let expected = "a `<Points>` element with a `<DataArray>` in `<Piece>`";
                return Err(self.error(piece.line, expected, "`</Piece>` without one"));
            }
        }
        (mesh.tets, mesh.tets10) = self.cells(piece, num_points, num_cells)?;
        for (section, list, count) in [
            ("PointData", &mut mesh.point_data, tuples(num_points, "points")),
            ("CellData", &mut mesh.cell_data, tuples(num_cells, "cells")),
        ] {
            for data in self.children(piece, section) {
                for array in self.children(data, "DataArray") {
                    list.push(self.data_array(array, Some(count))?);
                }
            }
        }
        Ok(mesh)
    }

    /// Reads the `<Cells>` of `piece`, which must all be tets: 4-node ones first, then
    /// 10-node ones.
    #[allow(clippy::type_complexity)]
    fn cells(
        &self,
        piece: &Element<'a>,
        num_points: usize,
        num_cells: usize,
    ) -> Result<(Vec<[usize; 4]>, Vec<[usize; 10]>), IoError> {
        let Some(cells) = self.only_child(piece, "Cells")? else {
            if num_cells == 0 {
                return Ok((Vec::new(), Vec::new()));
            }
            return Err(self.error(piece.line, "a `<Cells>` element in `<Piece>`", "`</Piece>` without one"));
        };
        // The named array with its header and values: `tuples` tuples of `per` values.
        let array =
            |name: &str, tuples: usize, what: &'static str| -> Result<(&Element<'a>, ArrayHeader, Vec<f64>), IoError> {
                let mut found = self.children(cells, "DataArray").filter(|a| a.attribute("Name") == Some(name));
                let array = found.next().ok_or_else(|| {
                    self.error(cells.line, format!("a `<DataArray Name=\"{name}\">` in `<Cells>`"), "none")
                })?;
                if let Some(second) = found.next() {
                    return Err(self.error(second.line, format!("one `{name}` array"), "a second one"));
                }
                let header = self.header(array)?;
                if header.scalar.is_float() || header.components != 1 {
                    let found = array.attribute("type").map_or("no type".into(), quoted);
                    return Err(self.error(
                        array.line,
                        format!("a single-component integer array as {}", array.tag()),
                        found,
                    ));
                }
                let count = Count { tuples, what, per: Some(1) };
                let values = self.values(array, &header, Some(count))?;
                Ok((array, header, values))
            };
        // Types first, so that a file with other cells is refused for what they are.
        let (types, header, kinds) = array("types", num_cells, "cells")?;
        let ok = |v: f64| v == VTK_TETRA as f64 || v == VTK_QUADRATIC_TETRA as f64;
        if let Some(i) = kinds.iter().position(|&v| !ok(v)) {
            let (line, found) = self.locate(types, &header, i, kinds[i]);
            let found = cell_type_name(kinds[i], found);
            return Err(self.error(line, "cell type 10 or 24 (VTK_TETRA, VTK_QUADRATIC_TETRA)", found));
        }
        let linear = kinds.iter().take_while(|&&v| v == VTK_TETRA as f64).count();
        if let Some(i) = kinds[linear..].iter().position(|&v| v == VTK_TETRA as f64) {
            let (line, found) = self.locate(types, &header, linear + i, kinds[linear + i]);
            return Err(self.error(line, "4-node tets before all 10-node ones", found));
        }
        let size = |t: usize| if t < linear { 4 } else { 10 };
        let (offsets, header, values) = array("offsets", num_cells, "cells")?;
        let mut end = 0;
        for t in 0..num_cells {
            end += size(t);
            if values[t] != end as f64 {
                let (line, found) = self.locate(offsets, &header, t, values[t]);
                return Err(self.error(line, format!("offset {end} ({} vertices per cell)", size(t)), found));
            }
        }
        // The sizes the offsets have just confirmed.
        let (connectivity, header, values) = array("connectivity", end, "cell vertices (from the offsets)")?;
        if let Some(i) = values.iter().position(|&v| v < 0.0 || v >= num_points as f64) {
            let (line, found) = self.locate(connectivity, &header, i, values[i]);
            return Err(self.error(line, format!("a point index below NumberOfPoints = {num_points}"), found));
        }
        // Whole numbers in range, so the casts are exact.
        let (lin, quad) = values.split_at(4 * linear);
        Ok((
            lin.chunks_exact(4).map(|t| [t[0] as usize, t[1] as usize, t[2] as usize, t[3] as usize]).collect(),
            quad.chunks_exact(10).map(|t| std::array::from_fn(|k| t[k] as usize)).collect(),
        ))
    }

    fn header<'e>(&self, array: &'e Element<'a>) -> Result<ArrayHeader<'e>, IoError> {
        let binary = match array.attribute("format") {
            None | Some("ascii") => false,
            Some("binary") => true,
            Some(format) => {
                let expected =
                    format!("format=\"ascii\" or \"binary\" in {} (appended data is not supported)", array.tag());
                return Err(self.error(array.line, expected, quoted(format)));
            }
        };
        let ty = array.attribute("type");
        let Some(scalar) = ty.and_then(Scalar::from_name) else {
            let expected = format!("a numeric type (Float64, Int32, …) in {}", array.tag());
            return Err(self.error(array.line, expected, ty.map_or("no type".into(), quoted)));
        };
        let components = match array.attribute("NumberOfComponents") {
            None => 1,
            Some(c) => c.trim().parse().ok().filter(|&c| c > 0).ok_or_else(|| {
                self.error(array.line, format!("a positive NumberOfComponents in {}", array.tag()), quoted(c))
            })?,
        };
        Ok(ArrayHeader { name: array.attribute("Name"), scalar, components, binary })
    }

    /// A named point, cell or field data array; `count` is the number of tuples it must
    /// have, which for field data comes from its own `NumberOfTuples`, if given.
    fn data_array(&self, array: &Element<'a>, count: Option<Count>) -> Result<VtuArray, IoError> {
        let header = self.header(array)?;
        let name = header
            .name
            .filter(|n| !n.is_empty())
            .ok_or_else(|| self.error(array.line, "a Name attribute in `<DataArray>`", "none"))?;
        let count = match (count, array.attribute("NumberOfTuples")) {
            (Some(count), _) => Some(count),
            (None, Some(_)) => Some(tuples(self.count_attribute(array, "NumberOfTuples")?, "tuples")),
            (None, None) => None,
        };
        let values = self.values(array, &header, count)?;
        if values.len() % header.components != 0 {
            let expected = format!("a multiple of {} values in {}", header.components, array.tag());
            return Err(self.error(array.line, expected, values.len().to_string()));
        }
        let kind = if header.scalar.is_float() {
            VtuKind::Float64
        } else {
            let range = f64::from(i32::MIN)..=f64::from(i32::MAX);
            if let Some(i) = values.iter().position(|v| !range.contains(v)) {
                let (line, found) = self.locate(array, &header, i, values[i]);
                return Err(self.error(line, format!("an integer in the Int32 range in {}", array.tag()), found));
            }
            VtuKind::Int32
        };
        Ok(VtuArray { name: name.to_string(), components: header.components, values, kind })
    }

    /// The values of `array`: exactly `count` tuples' worth if given.
    fn values(&self, array: &Element<'a>, header: &ArrayHeader, count: Option<Count>) -> Result<Vec<f64>, IoError> {
        let per_tuple = count.and_then(|c| c.per).unwrap_or(header.components);
        let expected_len = match count {
            Some(c) => Some(c.tuples.checked_mul(per_tuple).ok_or_else(|| {
                self.error(array.line, format!("a usable number of {}", c.what), c.tuples.to_string())
            })?),
            None => None,
        };
        let values = if header.binary {
            self.binary_values(array, header)?
        } else {
            let text_len: usize = array.text.iter().map(|(_, t)| t.len()).sum();
            // Capacity is bounded by the text so that a huge count in a short file cannot exhaust memory.
            let mut values = Vec::with_capacity(expected_len.unwrap_or(0).min(text_len / 2 + 1));
            for (line, word) in array.words() {
                if let (Some(len), Some(c)) = (expected_len, count) {
                    if values.len() == len {
                        let expected = format!("`</DataArray>` after {len} values ({} {})", c.tuples, c.what);
                        return Err(self.error(line, expected, quoted(word)));
                    }
                }
                let value = if header.scalar.is_float() {
                    word.parse::<f64>().ok()
                } else {
                    word.parse::<i64>().ok().map(|i| i as f64)
                };
                let Some(value) = value else {
                    let expected = if header.scalar.is_float() { "a number" } else { "an integer" };
                    return Err(self.error(line, format!("{expected} in {}", array.tag()), quoted(word)));
                };
                values.push(value);
            }
            values
        };
        if let (Some(len), Some(c)) = (expected_len, count) {
            if values.len() != len {
                let expected = format!("{len} values ({} {} × {per_tuple}) in {}", c.tuples, c.what, array.tag());
                return Err(self.error(array.line, expected, values.len().to_string()));
            }
        }
        Ok(values)
    }

    /// Decodes an uncompressed `format="binary"` array: base64 of a byte count (of the
    /// file's `header_type`) followed by that many bytes of values.
    fn binary_values(&self, array: &Element<'a>, header: &ArrayHeader) -> Result<Vec<f64>, IoError> {
        let root = &self.elements[0];
        if let Some(compressor) = root.attribute("compressor").filter(|c| !c.trim().is_empty()) {
            let expected = format!("uncompressed binary data for {} (compression is not supported)", array.tag());
            return Err(self.error(root.line, expected, quoted(compressor)));
        }
        let header_size = match root.attribute("header_type") {
            None | Some("UInt32") => 4,
            Some("UInt64") => 8,
            Some(other) => return Err(self.error(root.line, "header_type=\"UInt32\" or \"UInt64\"", quoted(other))),
        };
        let big_endian = match root.attribute("byte_order") {
            None | Some("LittleEndian") => false,
            Some("BigEndian") => true,
            Some(other) => {
                return Err(self.error(root.line, "byte_order=\"LittleEndian\" or \"BigEndian\"", quoted(other)))
            }
        };
        let text: String = array.text.iter().map(|(_, t)| t.as_ref()).collect();
        let bytes = unbase64(&text)
            .map_err(|found| self.error(array.line, format!("base64 data in {}", array.tag()), found))?;
        let Some((length, data)) = bytes.split_at_checked(header_size) else {
            let expected = format!("a {header_size}-byte length before the data of {}", array.tag());
            return Err(self.error(array.line, expected, plural_bytes(bytes.len())));
        };
        let length = Scalar::UInt64.decode(length, big_endian);
        let size = header.scalar.size();
        // VTK reads only as many bytes as the length says, so longer data is tolerated.
        if length > data.len() as f64 || !(length as usize).is_multiple_of(size) {
            let expected = format!("a whole number of values of {} bytes in {}", size, array.tag());
            return Err(self.error(
                array.line,
                expected,
                format!("a length of {length} with {}", plural_bytes(data.len())),
            ));
        }
        Ok(data[..length as usize].chunks_exact(size).map(|c| header.scalar.decode(c, big_endian)).collect())
    }
}

fn plural_bytes(n: usize) -> String {
    if n == 1 {
        "1 byte".into()
    } else {
        format!("{n} bytes")
    }
}

/// A VTK cell type with its name, for the error on a cell that is not a tet.
fn cell_type_name(value: f64, found: String) -> String {
    let name = match value as i64 {
        1 => "VTK_VERTEX",
        3 => "VTK_LINE",
        5 => "VTK_TRIANGLE",
        7 => "VTK_POLYGON",
        9 => "VTK_QUAD",
        12 => "VTK_HEXAHEDRON",
        13 => "VTK_WEDGE",
        14 => "VTK_PYRAMID",
        22 => "VTK_QUADRATIC_TRIANGLE",
        24 => "VTK_QUADRATIC_TETRA",
        42 => "VTK_POLYHEDRON",
        _ => return found,
    };
    format!("{found} ({name})")
}
