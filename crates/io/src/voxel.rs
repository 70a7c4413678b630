use crate::text::{finite, quoted, read_text, DataLines, Exact};
use crate::IoError;
use std::io::{self, Write};
use std::path::Path;
use tetfem_mesh::{Vector3, VoxelGrid};

/// Reads a voxel file of the reference voxelizer (the format of `data/meshes/voxels`); see
/// [`parse_voxel_file`].
///
/// # Errors
/// [`IoError::Io`] if the file cannot be read, otherwise as [`parse_voxel_file`].
pub fn read_voxel_file(path: impl AsRef<Path>) -> Result<VoxelGrid, IoError> {
    let path = path.as_ref();
    parse_voxel_file(&read_text(path)?, path)
}

/// Parses the text of a voxel file; `path` is only used in errors.
///
/// The first line is `x0 y0 z0 dx nx ny nz`: the origin, the voxel size and the number of
/// voxels along each axis. Then come `nx + 1` blocks of `ny + 1` lines, each line holding
/// `nz + 1` characters `0` or `1`: the character at block `i`, line `j`, column `k` is
/// voxel `(i, j, k)`. The last block, the last line of each block and the last character
/// of each line are padding beyond the grid; they are `0` in the reference voxelizer's files and are
/// ignored whatever they hold. Blank lines (for instance between blocks) and surrounding
/// spaces are skipped; nothing may follow the last block.
///
/// # Errors
/// [`IoError::Parse`] naming the file and line for a malformed header (including a voxel
/// size that is not positive and finite, dimensions too large to index, or a grid that
/// [`check_grid_geometry`](tetfem_mesh::check_grid_geometry) refuses: corners that
/// overflow, voxels too small for their coordinates, tet volumes out of range), a line of
/// the wrong length or with other characters, too few lines or extra lines.
pub fn parse_voxel_file(text: &str, path: &Path) -> Result<VoxelGrid, IoError> {
    let mut lines = DataLines::new(text, false);
    let expected = "a header `x0 y0 z0 dx nx ny nz`";
    let (n, line) = lines.next().ok_or_else(|| IoError::parse(path, lines.eof_line(), expected, "end of file"))?;
    let words: Vec<&str> = line.split_whitespace().collect();
    if words.len() != 7 {
        return Err(IoError::parse(path, n, format!("{expected} (7 numbers)"), words.len().to_string()));
    }
    let mut real = [0.0; 4];
    for (value, word) in real.iter_mut().zip(&words[..4]) {
        *value = finite(word)
            .ok_or_else(|| IoError::parse(path, n, format!("{expected}: a finite number"), quoted(word)))?;
    }
    let mut dims = [0usize; 3];
    for (value, word) in dims.iter_mut().zip(&words[4..]) {
        *value =
            word.parse().map_err(|_| IoError::parse(path, n, format!("{expected}: a voxel count"), quoted(word)))?;
    }
    let [x0, y0, z0, dx] = real;
    if dx <= 0.0 {
        return Err(IoError::parse(path, n, "a positive voxel size", quoted(words[3])));
    }
    let [nx, ny, nz] = dims;
    if padded_len(dims).is_none() {
        return Err(IoError::parse(
            path,
            n,
            "dimensions whose voxel count fits in memory",
            format!("{nx} × {ny} × {nz}"),
        ));
    }
    // The header alone fixes every coordinate and volume of the mesh: refuse here, naming
    // the line, what voxel_mesh would refuse (dx = 1e308 overflows the corners, 1e-320
    // gives tets of no volume).
    if let Err(tetfem_mesh::MeshError::InvalidGrid { reason }) =
        tetfem_mesh::check_grid_geometry(Vector3::new(x0, y0, z0), dx, dims)
    {
        return Err(IoError::parse(path, n, "a header whose grid tetfem can mesh", reason));
    }
    // Occupancy is pushed in file order, which is already the grid's (i, j, k) order once
    // padding is skipped, so nothing is allocated up front from a possibly bogus header.
    let mut occupied = Vec::new();
    let width = nz + 1;
    for i in 0..=nx {
        for j in 0..=ny {
            let what = || format!("line {} of block {} ({width} characters `0`/`1`)", j + 1, i + 1);
            let (n, line) =
                lines.next().ok_or_else(|| IoError::parse(path, lines.eof_line(), what(), "end of file"))?;
            let bytes = line.as_bytes();
            if let Some(col) = bytes.iter().position(|&b| b != b'0' && b != b'1') {
                let bad = line[col..].chars().next().unwrap_or(' ');
                return Err(IoError::parse(path, n, what(), format!("{bad:?} at column {}", col + 1)));
            }
            if bytes.len() != width {
                return Err(IoError::parse(path, n, what(), format!("{} characters", bytes.len())));
            }
            if i < nx && j < ny {
                occupied.extend(bytes[..nz].iter().map(|&b| b == b'1'));
            }
        }
    }
    if let Some((n, line)) = lines.next() {
        return Err(IoError::parse(path, n, format!("end of file after {} blocks", nx + 1), quoted(line)));
    }
    Ok(VoxelGrid { origin: Vector3::new(x0, y0, z0), voxel_size: dx, dims, occupied })
}

/// Number of characters of occupancy in a file, padding included, if it fits a `usize`
/// (with one to spare for the line break the writer adds).
fn padded_len(dims: [usize; 3]) -> Option<usize> {
    let [nx, ny, nz] = dims;
    nz.checked_add(2)?;
    (nx.checked_add(1)?).checked_mul(ny.checked_add(1)?)?.checked_mul(nz + 1)
}

/// Writes `grid` in the reference voxelizer's file format (see [`parse_voxel_file`]), padding
/// included and no blank lines, numbers written so that they read back bit for bit.
///
/// `w` should be buffered (as in [`write_atomic`](crate::write_atomic)).
///
/// # Errors
/// Errors of `w`, and [`io::ErrorKind::InvalidInput`] if the occupancy length does not
/// match the dimensions or the grid is one [`parse_voxel_file`] refuses (see
/// [`check_grid_geometry`](tetfem_mesh::check_grid_geometry)).
pub fn write_voxel_file<W: Write + ?Sized>(w: &mut W, grid: &VoxelGrid) -> io::Result<()> {
    let [nx, ny, nz] = grid.dims;
    // With a zero dimension the occupancy is empty whatever the others are, but the padded
    // file still has (nx + 1)(ny + 1) lines of nz + 1 characters.
    if padded_len(grid.dims).is_none() {
        return Err(io::Error::new(io::ErrorKind::InvalidInput, format!("{nx} × {ny} × {nz} voxels are too many")));
    }
    if nx.checked_mul(ny).and_then(|n| n.checked_mul(nz)) != Some(grid.occupied.len()) {
        return Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            format!("occupancy has {} entries for {nx} × {ny} × {nz} voxels", grid.occupied.len()),
        ));
    }
    // What the reader would refuse is not written.
    if let Err(e) = tetfem_mesh::check_grid_geometry(grid.origin, grid.voxel_size, grid.dims) {
        return Err(io::Error::new(io::ErrorKind::InvalidInput, e.to_string()));
    }
    let o = grid.origin;
    writeln!(w, "{} {} {} {} {nx} {ny} {nz}", Exact(o.x), Exact(o.y), Exact(o.z), Exact(grid.voxel_size))?;
    let mut line = vec![b'0'; nz + 2];
    line[nz + 1] = b'\n';
    for i in 0..=nx {
        for j in 0..=ny {
            if i < nx && j < ny {
                let row = &grid.occupied[(i * ny + j) * nz..][..nz];
                for (c, &o) in line.iter_mut().zip(row) {
                    *c = if o { b'1' } else { b'0' };
                }
            } else {
                line[..nz].fill(b'0');
            }
            w.write_all(&line)?;
        }
    }
    Ok(())
}
