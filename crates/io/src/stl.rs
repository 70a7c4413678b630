use crate::text::{finite, first_word, quoted, DataLines, Exact};
use crate::IoError;
use rayon::prelude::*;
use std::io::{self, Write};
use std::path::Path;
use tetfem_mesh::{Vector3, VertexWelder};

/// A triangle surface read from an STL file.
///
/// STL stores every facet with its own three corner positions; here corners at exactly the
/// same position are merged into one vertex, numbered in the order they are first seen.
/// Triangles are kept as written, including degenerate ones.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct StlMesh {
    /// Distinct corner positions.
    pub vertices: Vec<Vector3<f64>>,
    /// Facets as three indices into `vertices`, in file order and with the file's winding.
    pub triangles: Vec<[usize; 3]>,
}

/// Reads an ASCII or binary STL file; see [`parse_stl`].
///
/// # Errors
/// [`IoError::Io`] if the file cannot be read, otherwise as [`parse_stl`].
pub fn read_stl(path: impl AsRef<Path>) -> Result<StlMesh, IoError> {
    let path = path.as_ref();
    let bytes = std::fs::read(path).map_err(|e| IoError::io(path, e))?;
    parse_stl(&bytes, path)
}

/// Parses the contents of an ASCII or binary STL file; `path` is only used in errors.
///
/// The data are binary when their size is exactly `84 + 50·n`, with `n` the facet count
/// stored at bytes 80..84; otherwise they must be ASCII, starting with `solid`. (Binary
/// headers may themselves begin with `solid`, so the first word alone cannot decide.)
/// ASCII keywords are matched case-insensitively and several `solid … endsolid` sections
/// are concatenated. Facet normals are ignored.
///
/// # Errors
/// [`IoError::Parse`] (ASCII, with the line) or [`IoError::Binary`] (with the byte offset)
/// for malformed data or a non-finite vertex coordinate.
pub fn parse_stl(bytes: &[u8], path: &Path) -> Result<StlMesh, IoError> {
    if bytes.len() >= 84 {
        let count = u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]);
        let binary_len = 84 + 50 * u64::from(count);
        if binary_len == bytes.len() as u64 {
            return parse_binary(bytes, count as usize, path);
        }
        if !starts_with_solid(bytes) {
            return Err(IoError::Binary {
                path: path.to_path_buf(),
                offset: 80,
                expected: format!("a binary STL of {binary_len} bytes for the {count} facets its header announces"),
                found: format!("{} bytes (and no ASCII `solid` line)", bytes.len()),
            });
        }
    } else if !starts_with_solid(bytes) {
        return Err(IoError::Binary {
            path: path.to_path_buf(),
            offset: 0,
            expected: "an ASCII STL starting with `solid` or a binary STL of at least 84 bytes".into(),
            found: format!("{} bytes", bytes.len()),
        });
    }
    // Non-ASCII bytes can only appear legitimately in a solid's name, which is ignored.
    parse_ascii(&String::from_utf8_lossy(bytes), path)
}

fn starts_with_solid(bytes: &[u8]) -> bool {
    let start = bytes.iter().position(|b| !b.is_ascii_whitespace()).unwrap_or(bytes.len());
    bytes[start..].get(..5).is_some_and(|w| w.eq_ignore_ascii_case(b"solid"))
}

/// Welds corners into an [`StlMesh`].
#[derive(Default)]
struct Welder {
    welder: VertexWelder,
    triangles: Vec<[usize; 3]>,
}

impl Welder {
    fn vertex(&mut self, p: [f64; 3]) -> usize {
        self.welder.insert(Vector3::from(p))
    }

    fn finish(self) -> StlMesh {
        StlMesh { vertices: self.welder.into_vertices(), triangles: self.triangles }
    }
}

fn parse_binary(bytes: &[u8], count: usize, path: &Path) -> Result<StlMesh, IoError> {
    let mut welder = Welder::default();
    welder.triangles.reserve(count);
    for (f, facet) in bytes[84..].chunks_exact(50).enumerate() {
        let float = |i: usize| f32::from_le_bytes([facet[4 * i], facet[4 * i + 1], facet[4 * i + 2], facet[4 * i + 3]]);
        let mut tri = [0; 3];
        for (c, corner) in tri.iter_mut().enumerate() {
            let p = [0, 1, 2].map(|d| f64::from(float(3 + 3 * c + d)));
            if !p.iter().all(|v| v.is_finite()) {
                return Err(IoError::Binary {
                    path: path.to_path_buf(),
                    offset: (84 + 50 * f + 12 + 12 * c) as u64,
                    expected: format!("finite coordinates for corner {} of facet {f}", c + 1),
                    found: format!("({}, {}, {})", p[0], p[1], p[2]),
                });
            }
            *corner = welder.vertex(p);
        }
        welder.triangles.push(tri);
    }
    Ok(welder.finish())
}

fn parse_ascii(text: &str, path: &Path) -> Result<StlMesh, IoError> {
    let mut lines = DataLines::new(text, false);
    let eof = lines.eof_line();
    let mut next = |expected: &str| match lines.next() {
        Some((n, line)) => Ok((n, line, line.split_whitespace().collect::<Vec<_>>())),
        None => Err(IoError::parse(path, eof, expected, "end of file")),
    };
    let is = |word: Option<&&str>, keyword: &str| word.is_some_and(|w| w.eq_ignore_ascii_case(keyword));
    let mut welder = Welder::default();
    let mut solids = 0;
    loop {
        let (n, line, words) = match next("`solid`") {
            Err(_) if solids > 0 => return Ok(welder.finish()),
            other => other?,
        };
        if !is(words.first(), "solid") {
            return Err(IoError::parse(path, n, "`solid`", first_word(line)));
        }
        solids += 1;
        loop {
            let (n, line, words) = next("`facet normal nx ny nz` or `endsolid`")?;
            if is(words.first(), "endsolid") {
                break;
            }
            let normal_ok = words.len() == 5 && is(words.first(), "facet") && is(words.get(1), "normal");
            if !normal_ok || words[2..].iter().any(|w| w.parse::<f64>().is_err()) {
                return Err(IoError::parse(path, n, "`facet normal nx ny nz` or `endsolid`", quoted(line)));
            }
            let (n, line, words) = next("`outer loop`")?;
            if words.len() != 2 || !is(words.first(), "outer") || !is(words.get(1), "loop") {
                return Err(IoError::parse(path, n, "`outer loop`", quoted(line)));
            }
            let mut tri = [0; 3];
            for corner in &mut tri {
                let (n, line, words) = next("`vertex x y z`")?;
                let p = match words[..] {
                    [v, x, y, z] if is(Some(&v), "vertex") => [x, y, z].map(finite),
                    _ => [None; 3],
                };
                match p {
                    [Some(x), Some(y), Some(z)] => *corner = welder.vertex([x, y, z]),
                    _ => return Err(IoError::parse(path, n, "`vertex x y z` with finite numbers", quoted(line))),
                }
            }
            for keyword in ["endloop", "endfacet"] {
                let expected = format!("`{keyword}`");
                let (n, line, words) = next(&expected)?;
                if words.len() != 1 || !is(words.first(), keyword) {
                    return Err(IoError::parse(path, n, expected, quoted(line)));
                }
            }
            welder.triangles.push(tri);
        }
    }
}

/// Checks every corner that `elements` use before anything is written: in range, finite,
/// and for a binary file (`single`) within the range of `f32`, so that [`parse_stl`] reads
/// back what is written.
fn check_corners<'a>(
    positions: &[Vector3<f64>],
    elements: impl Iterator<Item = &'a [usize]>,
    single: bool,
) -> io::Result<()> {
    for element in elements {
        for &i in element {
            let p = corner(positions, i)?;
            let bad =
                if single { p.iter().find(|&&c| !(c as f32).is_finite()) } else { p.iter().find(|c| !c.is_finite()) };
            if let Some(c) = bad {
                let what =
                    if c.is_finite() { "beyond the range of a binary STL's 32-bit floats" } else { "not finite" };
                let msg = format!("stl: vertex {i} has the coordinate {c:e}, {what}");
                return Err(io::Error::new(io::ErrorKind::InvalidInput, msg));
            }
        }
    }
    Ok(())
}

fn corner(positions: &[Vector3<f64>], i: usize) -> io::Result<&Vector3<f64>> {
    positions.get(i).ok_or_else(|| {
        io::Error::new(
            io::ErrorKind::InvalidInput,
            format!("vertex index {i} is out of range for {} positions", positions.len()),
        )
    })
}

/// The unit normal of triangle `(a, b, c)` by the right-hand rule, or zero when the
/// triangle is degenerate (so that no NaN reaches the file).
fn unit_normal(a: &Vector3<f64>, b: &Vector3<f64>, c: &Vector3<f64>) -> Vector3<f64> {
    let n = (b - a).cross(&(c - a));
    let len = n.norm();
    let unit = n / len;
    if len > 0.0 && unit.iter().all(|v| v.is_finite()) {
        unit
    } else {
        Vector3::zeros()
    }
}

/// Writes triangles `faces` over `positions` as an ASCII STL surface named `name`.
///
/// Each facet carries its right-hand unit normal (`0 0 0` for a degenerate triangle).
/// Coordinates are written with the shortest text that reads back to the same `f64`.
/// Line breaks in `name` are replaced by spaces. `w` should be buffered (as in
/// [`write_atomic`](crate::write_atomic)).
///
/// # Errors
/// Errors of `w`, and [`io::ErrorKind::InvalidInput`] for a face index out of range or a
/// non-finite coordinate of a corner (nothing is written then).
pub fn write_stl_ascii<W: Write + ?Sized>(
    w: &mut W,
    positions: &[Vector3<f64>],
    faces: &[[usize; 3]],
    name: &str,
) -> io::Result<()> {
    check_corners(positions, faces.iter().map(|f| &f[..]), false)?;
    let name = name.replace(['\n', '\r'], " ");
    writeln!(w, "solid {name}")?;
    for face in faces {
        let [a, b, c] = [corner(positions, face[0])?, corner(positions, face[1])?, corner(positions, face[2])?];
        let n = unit_normal(a, b, c);
        writeln!(w, "  facet normal {} {} {}", Exact(n.x), Exact(n.y), Exact(n.z))?;
        writeln!(w, "    outer loop")?;
        for p in [a, b, c] {
            writeln!(w, "      vertex {} {} {}", Exact(p.x), Exact(p.y), Exact(p.z))?;
        }
        writeln!(w, "    endloop")?;
        writeln!(w, "  endfacet")?;
    }
    writeln!(w, "endsolid {name}")
}

/// Writes triangles `faces` over `positions` as a binary STL surface.
///
/// Layout: an 80-byte header (text, not starting with `solid`), the facet count as a
/// little-endian `u32`, then per facet the right-hand unit normal (zero for a degenerate
/// triangle) and the three corners as little-endian `f32`, and a zero `u16` attribute.
///
/// # Errors
/// Errors of `w`, and [`io::ErrorKind::InvalidInput`] for a face index out of range, a
/// corner coordinate that is not finite as an `f32` (beyond ±3.4e38), or more than
/// `u32::MAX` faces (nothing is written then).
pub fn write_stl_binary<W: Write + ?Sized>(
    w: &mut W,
    positions: &[Vector3<f64>],
    faces: &[[usize; 3]],
) -> io::Result<()> {
    check_corners(positions, faces.iter().map(|f| &f[..]), true)?;
    let count = u32::try_from(faces.len()).map_err(|_| {
        io::Error::new(io::ErrorKind::InvalidInput, format!("{} faces do not fit a binary STL", faces.len()))
    })?;
    let mut header = [0u8; 80];
    let text = b"binary STL written by tetfem";
    header[..text.len()].copy_from_slice(text);
    w.write_all(&header)?;
    w.write_all(&count.to_le_bytes())?;
    let mut record = [0u8; 50];
    for face in faces {
        let [a, b, c] = [corner(positions, face[0])?, corner(positions, face[1])?, corner(positions, face[2])?];
        for (slot, p) in [unit_normal(a, b, c), *a, *b, *c].iter().enumerate() {
            for d in 0..3 {
                let at = 12 * slot + 4 * d;
                record[at..at + 4].copy_from_slice(&(p[d] as f32).to_le_bytes());
            }
        }
        w.write_all(&record)?;
    }
    Ok(())
}

/// Writes every tet's four faces as an ASCII STL, exactly as the reference code of the
/// fabrication course (hence the name) does.
///
/// The stored tets are positively oriented, while the reference code's tets were the same
/// tets with their last two vertices swapped, so a stored tet `[a, b, c, d]` is its tet
/// `(v0, v1, v2, v3) = (a, b, d, c)`. For every tet in element order the facets
/// `(v0, v1, v2)`, `(v1, v3, v2)`, `(v1, v0, v3)`, `(v0, v2, v3)` are written. The file is
/// exactly these lines, none indented, with coordinates formatted `{:.6}` (six decimals,
/// like C's `%f`):
///
/// ```text
/// solid tet_mesh
/// facet normal 0 0 0
/// outer loop
/// vertex 0.000000 0.000000 0.000000
/// vertex 1.000000 0.000000 0.000000
/// vertex 0.000000 0.000000 1.000000
/// endloop
/// endfacet
/// ... (three more facets for this tet, then four per further tet)
/// endsolid
/// ```
///
/// # Errors
/// Errors of `w`, and [`io::ErrorKind::InvalidInput`] for a tet index out of range or a
/// non-finite coordinate of a corner (nothing is written then).
pub fn write_course_stl<W: Write + ?Sized>(
    w: &mut W,
    tets: &[[usize; 4]],
    positions: &[Vector3<f64>],
) -> io::Result<()> {
    check_corners(positions, tets.iter().map(|t| &t[..]), false)?;
    // Every vertex appears in a dozen facets or more: its line is formatted once (the
    // float formatting is what the writing costs), in parallel.
    const VERTICES_PER_TASK: usize = 8192;
    let parts: Vec<(String, Vec<usize>)> = positions
        .par_chunks(VERTICES_PER_TASK)
        .map(|chunk| {
            use std::fmt::Write as _;
            let (mut text, mut ends) = (String::new(), Vec::with_capacity(chunk.len()));
            for p in chunk {
                writeln!(text, "vertex {:.6} {:.6} {:.6}", p.x, p.y, p.z).expect("writing to a String");
                ends.push(text.len());
            }
            (text, ends)
        })
        .collect();
    let mut lines: Vec<usize> = Vec::with_capacity(positions.len() + 1);
    lines.push(0);
    let mut text = Vec::with_capacity(parts.iter().map(|p| p.0.len()).sum());
    for (part, ends) in parts {
        let base = text.len();
        text.extend_from_slice(part.as_bytes());
        lines.extend(ends.iter().map(|e| base + e));
    }
    let line = |i: usize| &text[lines[i]..lines[i + 1]];
    // The file from blocks of tets, built in parallel by a helper thread a few at a time
    // while this one writes the blocks before them, in order.
    const TETS_PER_BLOCK: usize = 4096;
    const BLOCKS_PER_ROUND: usize = 8;
    let build = |chunk: &[[usize; 4]]| {
        let mut block = Vec::with_capacity(chunk.len() * 4 * 160);
        for &[a, b, c, d] in chunk {
            let v = [a, b, d, c];
            for facet in [[0, 1, 2], [1, 3, 2], [1, 0, 3], [0, 2, 3]] {
                block.extend_from_slice(b"facet normal 0 0 0\nouter loop\n");
                for local in facet {
                    block.extend_from_slice(line(v[local]));
                }
                block.extend_from_slice(b"endloop\nendfacet\n");
            }
        }
        block
    };
    writeln!(w, "solid tet_mesh")?;
    std::thread::scope(|scope| -> io::Result<()> {
        let (blocks, received) = std::sync::mpsc::sync_channel::<Vec<u8>>(BLOCKS_PER_ROUND);
        scope.spawn(move || {
            for round in tets.chunks(TETS_PER_BLOCK * BLOCKS_PER_ROUND) {
                let built: Vec<Vec<u8>> = round.par_chunks(TETS_PER_BLOCK).map(build).collect();
                for block in built {
                    // The writer stopped (an error): nothing more to build.
                    if blocks.send(block).is_err() {
                        return;
                    }
                }
            }
        });
        // A failed write returns here, dropping the receiver, which stops the builder.
        for block in received {
            w.write_all(&block)?;
        }
        Ok(())
    })?;
    writeln!(w, "endsolid")
}
