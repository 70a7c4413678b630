//! Reading `.vtu` files: the elements and attributes of the subset this crate writes, and the
//! values of their data arrays.

use super::xml::{self, Element};
use super::{VtuArray, VtuKind, VtuMesh, VTK_QUADRATIC_TETRA, VTK_TETRA};
use crate::text::{quoted, read_text};
use crate::IoError;
use base64::alphabet;
use base64::engine::{GeneralPurpose, GeneralPurposeConfig};
use base64::{DecodeError, Engine};
use std::path::Path;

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
/// Reads what [`write_vtu_with`](super::write_vtu_with) writes, bit for bit, and files of other writers that keep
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
/// point index out of range, an array whose length does not match its header and the
/// piece's `NumberOfPoints`/`NumberOfCells`, or elements nested more than 64 levels deep
/// (a `.vtu` has 6). Values inside binary data are located by the line of their
/// `<DataArray>`.
pub fn parse_vtu(text: &str, path: &Path) -> Result<VtuMesh, IoError> {
    let source = xml::Source::new(text, path)?;
    let tree = source.parse()?;
    let doc = Document { path, elements: source.elements(&tree) };
    doc.mesh()
}

/// The elements of a document; the root is element 0.
struct Document<'a> {
    path: &'a Path,
    elements: Vec<Element<'a>>,
}

/// Decodes base64, ignoring whitespace. Every group of four characters may end in padding,
/// so that separately encoded blocks written one after the other also decode.
fn unbase64(text: &str) -> Result<Vec<u8>, String> {
    const ALPHABET: &[u8] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    // VTK's own decoder ignores the unused bits of a last digit, so this one does too.
    const ENGINE: GeneralPurpose =
        GeneralPurpose::new(&alphabet::STANDARD, GeneralPurposeConfig::new().with_decode_allow_trailing_bits(true));
    let digits: Vec<u8> = text.bytes().filter(|b| !b.is_ascii_whitespace()).collect();
    // A stray character says more about what is wrong than the length it leads to.
    if let Some(&b) = digits.iter().find(|&&b| !(ALPHABET.contains(&b) || b == b'=')) {
        return Err(if b.is_ascii() { quoted(&(b as char).to_string()) } else { "a non-ASCII character".into() });
    }
    if !digits.len().is_multiple_of(4) {
        return Err(format!("{} characters, not a multiple of 4", digits.len()));
    }
    let mut out = Vec::with_capacity(digits.len() / 4 * 3);
    // Blocks end at the groups that end in padding.
    let mut rest = &digits[..];
    while !rest.is_empty() {
        let end = rest.chunks_exact(4).position(|g| g[3] == b'=').map_or(rest.len(), |g| 4 * (g + 1));
        let (block, after) = rest.split_at(end);
        ENGINE.decode_vec(block, &mut out).map_err(|e| match e {
            DecodeError::InvalidByte(_, b'=') | DecodeError::InvalidPadding => {
                "`=` before the end of a group of 4".to_string()
            }
            other => other.to_string(),
        })?;
        rest = after;
    }
    Ok(out)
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
        let text: String = array.text.iter().map(|&(_, t)| t).collect();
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
