use crate::tagged::{check_tags, error_tet, Parts, TaggedMesh};
use crate::text::{finite, plural, quoted, read_text, DataLines, Exact};
use crate::IoError;
use std::io::{self, Write};
use std::path::Path;
use tetfem_mesh::{TetMesh, Vector3};

/// Reads a MEDIT `.mesh` file; see [`parse_medit`].
///
/// # Errors
/// [`IoError::Io`] if the file cannot be read, otherwise as [`parse_medit`].
pub fn read_medit(path: impl AsRef<Path>) -> Result<TaggedMesh, IoError> {
    let path = path.as_ref();
    parse_medit(&read_text(path)?, path)
}

/// Sections that are read past, with the number of fields of each entry (in 3D).
const SKIPPED: &[(&str, usize)] = &[
    ("Edges", 3),
    ("Quadrilaterals", 5),
    ("Prisms", 7),
    ("Pyramids", 6),
    ("Hexahedra", 9),
    ("Corners", 1),
    ("Ridges", 1),
    ("RequiredVertices", 1),
    ("RequiredEdges", 1),
    ("RequiredTriangles", 1),
    ("RequiredQuadrilaterals", 1),
    ("Normals", 3),
    ("Tangents", 3),
    ("NormalAtVertices", 2),
    ("TangentAtVertices", 2),
    ("NormalAtTriangleVertices", 3),
    ("EdgesP2", 4),
    ("TrianglesP2", 7),
    ("QuadrilateralsQ2", 10),
    ("TetrahedraP2", 11),
    ("HexahedraQ2", 28),
];

/// Parses the text of an ASCII MEDIT `.mesh` file (as written by Gmsh, libigl, MMG or
/// TetGen); `path` is only used in errors.
///
/// The file is a sequence of whitespace-separated words, so a keyword and its values may
/// share a line or not (`Dimension 3` or `Dimension` then `3`); `#` starts a comment.
/// It starts with `MeshVersionFormatted N` (N from 1 to 4), then come, in any order:
/// - `Dimension 3` (required before `Vertices`; 2D files are rejected),
/// - `Vertices` `n`, then `n` entries `x y z ref`,
/// - `Tetrahedra` `n`, then `n` entries `v1 v2 v3 v4 ref` (1-based vertex numbers),
/// - optionally `Triangles` `n`, then `n` entries `v1 v2 v3 ref`,
/// - other sections of known size (`Edges`, `Corners`, `Ridges`, `RequiredVertices`,
///   `Normals`, `NormalAtVertices`, `Quadrilaterals`, `Hexahedra`, `TetrahedraP2`, …),
///   read past with a note in [`TaggedMesh::skipped`],
///
/// and finally an optional `End`, after which nothing may follow. Keywords are matched
/// without regard to case. Each section may appear once.
///
/// References become [`TaggedMesh::vertex_refs`], [`TaggedMesh::tet_regions`] and the
/// tags of [`TaggedMesh::boundary`]; what they mean is up to the writer. (Gmsh writes the
/// elementary entity tags by default, not the physical groups: see `Mesh.SaveElementTagType`.)
/// All vertices are kept, in file order, also those no element uses: solution (`.sol`)
/// files refer to vertices by position. [`TaggedMesh::vertex_ids`] are `1..=n`.
///
/// # Errors
/// [`IoError::Parse`] naming the file and line for an unknown keyword, a malformed or
/// missing number, a non-finite coordinate, a vertex number out of range, a triangle using
/// a vertex twice, a repeated section or data after `End`; [`IoError::Mesh`] (with the
/// line and 1-based number of the tet, where one tet is at fault) if the tets do not form
/// a valid mesh.
pub fn parse_medit(text: &str, path: &Path) -> Result<TaggedMesh, IoError> {
    let mut words = Words::new(text, path);
    let (n, word) = words.next("`MeshVersionFormatted`")?;
    if !word.eq_ignore_ascii_case("MeshVersionFormatted") {
        return Err(IoError::parse(path, n, "`MeshVersionFormatted` (the start of a MEDIT .mesh file)", quoted(word)));
    }
    let (n, word) = words.next("a format version from 1 to 4")?;
    if !matches!(word.parse::<u32>(), Ok(1..=4)) {
        return Err(IoError::parse(path, n, "a format version from 1 to 4", quoted(word)));
    }

    let mut dimension = false;
    let mut vertices: Option<(Vec<Vector3<f64>>, Vec<i64>)> = None;
    let mut tets: Option<Elements<4>> = None;
    let mut triangles: Option<Elements<3>> = None;
    let mut skipped = Vec::new();
    let mut seen: Vec<&str> = Vec::new();
    while let Some((n, word)) = words.try_next() {
        let Some(key) = keyword(word) else {
            let expected = "a MEDIT keyword (`Dimension`, `Vertices`, `Triangles`, `Tetrahedra`, `End`, …)";
            return Err(IoError::parse(path, n, expected, quoted(word)));
        };
        if key == "End" {
            if let Some((n, word)) = words.try_next() {
                return Err(IoError::parse(path, n, "end of file after `End`", quoted(word)));
            }
            break;
        }
        if seen.contains(&key) {
            return Err(IoError::parse(path, n, format!("one `{key}` section"), format!("a second `{key}`")));
        }
        seen.push(key);
        match key {
            "Dimension" => {
                let (n, word) = words.next("the dimension 3")?;
                if word != "3" {
                    return Err(IoError::parse(path, n, "dimension 3", quoted(word)));
                }
                dimension = true;
            }
            "Vertices" => {
                if !dimension {
                    return Err(IoError::parse(path, n, "`Dimension 3` before `Vertices`", quoted(word)));
                }
                let count = words.count("Vertices")?;
                let mut positions = Vec::with_capacity(count.min(text.len() / 8));
                let mut refs = Vec::with_capacity(count.min(text.len() / 8));
                for _ in 0..count {
                    let mut xyz = [0.0; 3];
                    for c in &mut xyz {
                        let (n, word) = words.next("a vertex coordinate")?;
                        *c =
                            finite(word).ok_or_else(|| IoError::parse(path, n, "a finite coordinate", quoted(word)))?;
                    }
                    positions.push(Vector3::from(xyz));
                    refs.push(words.reference("a vertex reference")?);
                }
                vertices = Some((positions, refs));
            }
            "Tetrahedra" => tets = Some(words.elements("Tetrahedra")?),
            "Triangles" => triangles = Some(words.elements("Triangles")?),
            _ => {
                // Every key but the kept sections is in SKIPPED.
                let width = SKIPPED.iter().find(|(k, _)| *k == key).map_or(1, |&(_, w)| w);
                let count = words.count(key)?;
                for _ in 0..count {
                    for _ in 0..width {
                        words.next(&format!("{} per entry of `{key}`", plural(width, "number")))?;
                    }
                }
                let entries = if count == 1 { "entry" } else { "entries" };
                skipped.push(format!("skipped section `{key}` ({count} {entries})"));
            }
        }
    }

    let (positions, refs) = vertices.unwrap_or_default();
    let num_vertices = positions.len();
    let tets = tets.unwrap_or_default();
    let triangles = triangles.unwrap_or_default();
    let tet_indices = tets.zero_based(path, num_vertices)?;
    let triangle_indices = triangles.zero_based(path, num_vertices)?;
    for (face, &line) in triangle_indices.iter().zip(&triangles.lines) {
        if face[0] == face[1] || face[0] == face[2] || face[1] == face[2] {
            let twice = if face[0] == face[1] || face[0] == face[2] { face[0] } else { face[1] };
            return Err(IoError::parse(path, line, "3 distinct vertices", format!("vertex {} twice", twice + 1)));
        }
    }
    let parts = Parts {
        ten_node_tets: None,
        vertex_ids: (1..=num_vertices as u64).collect(),
        positions,
        vertex_refs: Some(refs),
        tets: tet_indices,
        tet_regions: tets.refs,
        tet_entities: None,
        boundary: triangle_indices.into_iter().zip(triangles.refs).collect(),
        boundary_entities: None,
        skipped,
    };
    parts.build(|source| {
        let tet = error_tet(&source);
        IoError::Mesh {
            path: path.to_path_buf(),
            line: tet.and_then(|t| tets.lines.get(t).copied()),
            element: tet.map(|t| t + 1),
            source,
        }
    })
}

/// The canonical spelling of a known keyword.
fn keyword(word: &str) -> Option<&'static str> {
    ["Dimension", "Vertices", "Tetrahedra", "Triangles", "End"]
        .into_iter()
        .chain(SKIPPED.iter().map(|&(k, _)| k))
        .find(|k| k.eq_ignore_ascii_case(word))
}

/// The entries of a `Tetrahedra` or `Triangles` section as written: 1-based vertex numbers,
/// references, and the line of each entry.
#[derive(Default)]
struct Elements<const N: usize> {
    vertices: Vec<[u64; N]>,
    refs: Vec<i64>,
    lines: Vec<usize>,
}

impl<const N: usize> Elements<N> {
    /// The vertices 0-based, once the number of vertices is known.
    fn zero_based(&self, path: &Path, num_vertices: usize) -> Result<Vec<[usize; N]>, IoError> {
        self.vertices
            .iter()
            .zip(&self.lines)
            .map(|(element, &line)| {
                let mut out = [0; N];
                for (o, &v) in out.iter_mut().zip(element) {
                    *o = match usize::try_from(v) {
                        Ok(v) if (1..=num_vertices).contains(&v) => v - 1,
                        _ if num_vertices == 0 => {
                            return Err(IoError::parse(
                                path,
                                line,
                                "no vertex number (there are no vertices)",
                                v.to_string(),
                            ))
                        }
                        _ => {
                            let expected = format!("a vertex number from 1 to {num_vertices}");
                            return Err(IoError::parse(path, line, expected, v.to_string()));
                        }
                    };
                }
                Ok(out)
            })
            .collect()
    }
}

/// The words of a text with their 1-based line numbers, comments cut.
struct Words<'a> {
    lines: DataLines<'a>,
    line: Option<(usize, std::str::SplitWhitespace<'a>)>,
    path: &'a Path,
    eof: usize,
    /// Length of the text, which bounds how many entries it can hold.
    len: usize,
}

impl<'a> Words<'a> {
    fn new(text: &'a str, path: &'a Path) -> Self {
        let lines = DataLines::new(text, true);
        Words { eof: lines.eof_line(), lines, line: None, path, len: text.len() }
    }

    fn try_next(&mut self) -> Option<(usize, &'a str)> {
        loop {
            if let Some((n, words)) = &mut self.line {
                if let Some(word) = words.next() {
                    return Some((*n, word));
                }
            }
            let (n, line) = self.lines.next()?;
            self.line = Some((n, line.split_whitespace()));
        }
    }

    fn next(&mut self, expected: &str) -> Result<(usize, &'a str), IoError> {
        self.try_next().ok_or_else(|| IoError::parse(self.path, self.eof, expected, "end of file"))
    }

    /// The entry count after a section keyword.
    fn count(&mut self, key: &str) -> Result<usize, IoError> {
        let expected = format!("the number of entries of `{key}`");
        let (n, word) = self.next(&expected)?;
        word.parse().map_err(|_| IoError::parse(self.path, n, expected, quoted(word)))
    }

    fn reference(&mut self, expected: &str) -> Result<i64, IoError> {
        let (n, word) = self.next(expected)?;
        word.parse().map_err(|_| IoError::parse(self.path, n, format!("{expected} (an integer)"), quoted(word)))
    }

    fn elements<const N: usize>(&mut self, key: &str) -> Result<Elements<N>, IoError> {
        let count = self.count(key)?;
        // Capacity is bounded by the text so that a huge count in a short file cannot exhaust memory.
        let cap = count.min(self.len / 8);
        let mut elements = Elements {
            vertices: Vec::with_capacity(cap),
            refs: Vec::with_capacity(cap),
            lines: Vec::with_capacity(cap),
        };
        for _ in 0..count {
            let mut vertices = [0; N];
            let mut first_line = None;
            for v in &mut vertices {
                let (n, word) = self.next("a vertex number")?;
                first_line.get_or_insert(n);
                *v = word.parse().map_err(|_| IoError::parse(self.path, n, "a vertex number", quoted(word)))?;
            }
            elements.vertices.push(vertices);
            elements.lines.push(first_line.unwrap_or(self.eof));
            elements.refs.push(self.reference(&format!("the reference of an entry of `{key}`"))?);
        }
        Ok(elements)
    }
}

/// Writes `mesh` as an ASCII MEDIT `.mesh` file (format version 2, 1-based vertex numbers)
/// that [`parse_medit`], Gmsh, MMG and libigl read.
///
/// Vertex references are 0. Each tet's reference is its entry of `tet_regions` (0 for
/// all where `None`); `boundary` triangles (0-based vertices, e.g. from
/// [`TetMesh::boundary_faces`]) are written as a `Triangles` section with their tags, and
/// there is no such section where it is `None`. Coordinates are written with the shortest
/// text that reads back to the same `f64`. `w` should be buffered (as in
/// [`write_atomic`](crate::write_atomic)).
///
/// # Errors
/// Errors of `w`; [`io::ErrorKind::InvalidInput`] if `tet_regions` does not have one entry
/// per tet or a boundary triangle names a vertex out of range or one vertex twice (nothing
/// is written then).
pub fn write_medit<W: Write + ?Sized>(
    w: &mut W,
    mesh: &TetMesh,
    tet_regions: Option<&[i64]>,
    boundary: Option<&[([usize; 3], i64)]>,
) -> io::Result<()> {
    check_tags(mesh, tet_regions, boundary)?;
    writeln!(w, "MeshVersionFormatted 2\n\nDimension 3\n\nVertices\n{}", mesh.num_vertices())?;
    for p in mesh.vertices() {
        writeln!(w, "{} {} {} 0", Exact(p.x), Exact(p.y), Exact(p.z))?;
    }
    if let Some(boundary) = boundary {
        writeln!(w, "\nTriangles\n{}", boundary.len())?;
        for ([a, b, c], tag) in boundary {
            writeln!(w, "{} {} {} {tag}", a + 1, b + 1, c + 1)?;
        }
    }
    writeln!(w, "\nTetrahedra\n{}", mesh.num_tets())?;
    for (t, [a, b, c, d]) in mesh.tets().iter().enumerate() {
        let region = tet_regions.map_or(0, |r| r[t]);
        writeln!(w, "{} {} {} {} {region}", a + 1, b + 1, c + 1, d + 1)?;
    }
    writeln!(w, "\nEnd")
}
