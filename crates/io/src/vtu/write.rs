//! Writing `.vtu` files.

use super::{VtuArray, VtuEncoding, VtuKind, VtuMesh, VTK_QUADRATIC_TETRA, VTK_TETRA};
use crate::text::Exact;
use base64::Engine;
use rayon::prelude::*;
use std::io::{self, Write};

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
/// that reads back to the same `f64`, and binary ones as their bytes, so [`parse_vtu`](super::parse_vtu)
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
    value: impl Fn(usize) -> Value + Sync,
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
            // Base64 maps each 3 bytes to 4 characters, so the stream of chunks of a
            // multiple of 3 bytes is the concatenation of the chunks' streams: they are
            // encoded in parallel.
            const VALUES_PER_CHUNK: usize = 3 * 8192;
            let width = match count {
                0 => 0,
                _ => match value(0) {
                    Value::F64(_) | Value::I64(_) => 8,
                    Value::I32(_) => 4,
                    Value::U8(_) => 1,
                },
            };
            let mut header = ((width * count) as u64).to_le_bytes().to_vec();
            let bytes_of = |range: std::ops::Range<usize>, bytes: &mut Vec<u8>| {
                for i in range {
                    match value(i) {
                        Value::F64(v) => bytes.extend_from_slice(&v.to_le_bytes()),
                        Value::I32(v) => bytes.extend_from_slice(&v.to_le_bytes()),
                        Value::I64(v) => bytes.extend_from_slice(&v.to_le_bytes()),
                        Value::U8(v) => bytes.push(v),
                    }
                }
            };
            // The 8-byte count (every value of an array has its type's width) and the
            // first values, up to a multiple of 3 bytes, go first.
            let lead = (0..3).find(|&k| (8 + k * width) % 3 == 0).unwrap_or(0).min(count);
            bytes_of(0..lead, &mut header);
            let chunks: Vec<String> = (lead..count)
                .step_by(VALUES_PER_CHUNK)
                .collect::<Vec<_>>()
                .into_par_iter()
                .map(|start| {
                    let mut bytes = Vec::with_capacity(width * VALUES_PER_CHUNK);
                    bytes_of(start..(start + VALUES_PER_CHUNK).min(count), &mut bytes);
                    base64::engine::general_purpose::STANDARD.encode(&bytes)
                })
                .collect();
            write!(w, "{indent}  ")?;
            w.write_all(base64::engine::general_purpose::STANDARD.encode(&header).as_bytes())?;
            for c in &chunks {
                w.write_all(c.as_bytes())?;
            }
            w.write_all(b"\n")?;
        }
    }
    writeln!(w, "{indent}</DataArray>")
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
