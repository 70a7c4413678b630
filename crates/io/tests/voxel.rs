use std::path::Path;
use tetfem_io::{parse_voxel_file, write_voxel_file, IoError};
use tetfem_mesh::{Vector3, VoxelGrid};

fn parse(text: &str) -> Result<VoxelGrid, IoError> {
    parse_voxel_file(text, Path::new("v.txt"))
}

fn message(text: &str) -> String {
    parse(text).unwrap_err().to_string()
}

/// A 2 × 1 × 3 grid with voxels (0, 0, 1) and (1, 0, 2) set, padding included.
const SMALL: &str = "0.5 -1 2 0.25 2 1 3\n0100\n0000\n0010\n0000\n0000\n0000\n";

#[test]
fn reads_the_padded_layout() {
    let g = parse(SMALL).unwrap();
    assert_eq!(g.dims, [2, 1, 3]);
    assert_eq!(g.origin, Vector3::new(0.5, -1.0, 2.0));
    assert_eq!(g.voxel_size, 0.25);
    assert_eq!(g.count_occupied(), 2);
    assert!(g.get(0, 0, 1) && g.get(1, 0, 2));
}

#[test]
fn tolerates_blank_lines_spaces_and_crlf() {
    let text = "\n0.5 -1 2 0.25 2 1 3\r\n\r\n 0100 \r\n0000\r\n\n\n0010\n0000\n\n0000\n0000\n\n";
    assert_eq!(parse(text).unwrap(), parse(SMALL).unwrap());
}

#[test]
fn padding_content_is_ignored() {
    let text = "0.5 -1 2 0.25 2 1 3\n0101\n1111\n0011\n1111\n1111\n1111\n";
    assert_eq!(parse(text).unwrap(), parse(SMALL).unwrap());
}

#[test]
fn round_trip_is_exact() {
    let mut g = VoxelGrid::new(Vector3::new(-96.689, 1.0 / 3.0, -0.0), 0.125, [4, 3, 5]);
    for (n, o) in g.occupied.iter_mut().enumerate() {
        *o = n % 3 == 0 || n % 7 == 1;
    }
    let mut out = Vec::new();
    write_voxel_file(&mut out, &g).unwrap();
    let text = String::from_utf8(out).unwrap();
    assert_eq!(text.lines().count(), 1 + 5 * 4);
    assert!(text.lines().skip(1).all(|l| l.len() == 6 && l.ends_with('0')));
    let back = parse(&text).unwrap();
    assert_eq!(back, g);
    assert_eq!(back.origin.map(f64::to_bits), g.origin.map(f64::to_bits));
    let mut small = Vec::new();
    write_voxel_file(&mut small, &parse(SMALL).unwrap()).unwrap();
    assert_eq!(String::from_utf8(small).unwrap(), SMALL);
}

#[test]
fn writer_rejects_inconsistent_grids() {
    let mut g = VoxelGrid::new(Vector3::zeros(), 1.0, [2, 2, 2]);
    g.occupied.pop();
    assert_eq!(write_voxel_file(&mut Vec::new(), &g).unwrap_err().kind(), std::io::ErrorKind::InvalidInput);
}

#[test]
fn errors_name_the_line() {
    assert_eq!(message(""), "v.txt line 1: expected a header `x0 y0 z0 dx nx ny nz`, found end of file");
    assert_eq!(message("0 0 0 1 2 1\n"), "v.txt line 1: expected a header `x0 y0 z0 dx nx ny nz` (7 numbers), found 6");
    assert_eq!(
        message("0 0 zero 1 2 1 3\n"),
        "v.txt line 1: expected a header `x0 y0 z0 dx nx ny nz`: a finite number, found `zero`"
    );
    assert_eq!(message("0 0 0 -1 2 1 3\n"), "v.txt line 1: expected a positive voxel size, found `-1`");
    assert_eq!(
        message("0 0 0 1 2 1.5 3\n"),
        "v.txt line 1: expected a header `x0 y0 z0 dx nx ny nz`: a voxel count, found `1.5`"
    );
    let huge = format!("0 0 0 1 {} 4 4\n", usize::MAX / 2);
    assert!(message(&huge).starts_with("v.txt line 1: expected dimensions whose voxel count fits in memory"));
    assert_eq!(
        message(&SMALL.replace("0010", "001")),
        "v.txt line 4: expected line 1 of block 2 (4 characters `0`/`1`), found 3 characters"
    );
    assert_eq!(
        message(&SMALL.replace("0010", "0x10")),
        "v.txt line 4: expected line 1 of block 2 (4 characters `0`/`1`), found 'x' at column 2"
    );
    let cut: String = SMALL.lines().take(5).map(|l| format!("{l}\n")).collect();
    assert_eq!(message(&cut), "v.txt line 6: expected line 1 of block 3 (4 characters `0`/`1`), found end of file");
    assert_eq!(message(&format!("{SMALL}0000\n")), "v.txt line 8: expected end of file after 3 blocks, found `0000`");
}

#[test]
fn headers_whose_mesh_would_overflow_or_underflow_are_refused() {
    // dx = 1e308: the far corner is 2e308, beyond the largest f64.
    assert_eq!(
        message("0 0 0 1e308 2 1 3\n"),
        "v.txt line 1: expected a header whose grid tetfem can mesh, found the grid's far corner \
         along x (0 + 2 × 1e308) overflows to inf: the spacing or the count is too large"
    );
    // dx = 1e-320 (subnormal): tets of volume zero.
    let tiny = message("0 0 0 1e-320 2 1 3\n");
    assert!(tiny.starts_with("v.txt line 1: expected a header whose grid tetfem can mesh"), "{tiny}");
    assert!(tiny.contains("the spacing is too small"), "{tiny}");
    // Voxels far smaller than their distance from the origin.
    let rounded = message("1e9 0 0 1e-3 2 1 3\n");
    assert!(rounded.contains("would round together"), "{rounded}");
    // What the reader refuses the writer does not write.
    for size in [1e308, 1e-320, 1e100] {
        let mut g = VoxelGrid::new(Vector3::zeros(), size, [2, 1, 3]);
        g.occupied[1] = true;
        let err = write_voxel_file(&mut Vec::new(), &g).unwrap_err();
        assert_eq!(err.kind(), std::io::ErrorKind::InvalidInput, "{size}");
    }
}

#[test]
fn writer_rejects_unwritable_dimensions() {
    let g = VoxelGrid { origin: Vector3::zeros(), voxel_size: 1.0, dims: [0, 0, usize::MAX], occupied: Vec::new() };
    assert_eq!(write_voxel_file(&mut Vec::new(), &g).unwrap_err().kind(), std::io::ErrorKind::InvalidInput);
}
