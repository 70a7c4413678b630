//! Inputs the fuzz suite found a reader mishandling, each kept as a test of the fix.

use std::path::Path;
use tetfem_io::parse_gmsh;

const V22: &str = include_str!("../data/two_blocks_v22.msh");
const V41: &str = include_str!("../data/two_blocks_v41.msh");

/// ASCII Gmsh files took any 64-bit integer where the format has a 32-bit `int`, so a
/// physical tag of 2^31 was accepted and the mesh then refused by `write_gmsh41` (and by
/// Gmsh, and unreadable as binary): `int`s are now 32-bit in ASCII files as in binary ones.
#[test]
fn gmsh_ascii_ints_beyond_32_bits_are_refused() {
    // The physical tag of element 3 (a triangle) on line 43.
    let v22 = V22.replacen("3 2 2 3 1 2 1 13", "3 2 2 2147483648 1 2 1 13", 1);
    let err = parse_gmsh(v22.as_bytes(), Path::new("f.msh")).unwrap_err().to_string();
    assert_eq!(
        err,
        "f.msh line 43: expected an element tag (physical, elementary, …) (a 32-bit integer), found 2147483648"
    );
    let v22 = V22.replacen("3 2 2 3 1 2 1 13", "3 2 2 -2147483649 1 2 1 13", 1);
    let err = parse_gmsh(v22.as_bytes(), Path::new("f.msh")).unwrap_err().to_string();
    assert!(err.ends_with("(a 32-bit integer), found -2147483649"), "{err}");
    // The first physical tag of point entity 1 in `$Entities`, on line 15.
    let v41 = V41.replacen("1 0 0 1 1 6 \n", "1 0 0 1 1 4294967302 \n", 1);
    let err = parse_gmsh(v41.as_bytes(), Path::new("f.msh")).unwrap_err().to_string();
    assert_eq!(err, "f.msh line 15: expected a physical tag (a 32-bit integer), found 4294967302");
    // The extremes of an int are still read.
    let v22 = V22.replacen("3 2 2 3 1 2 1 13", "3 2 2 2147483647 1 2 1 13", 1);
    let m = parse_gmsh(v22.as_bytes(), Path::new("f.msh")).unwrap();
    assert_eq!(m.boundary.iter().filter(|(_, tag)| *tag == 2147483647).count(), 1);
}

/// Writers wrote files that our readers then refused: boundary triangles using a vertex
/// twice (MEDIT, Gmsh), non-finite coordinates (TetGen, STL) and coordinates beyond `f32`
/// (binary STL, where they became infinities). They now refuse such input and write nothing.
#[test]
fn writers_refuse_what_the_readers_would_refuse() {
    use std::io::ErrorKind::InvalidInput;
    use tetfem_io::{
        write_course_stl, write_gmsh41, write_medit, write_stl_ascii, write_stl_binary, write_tetgen_node,
    };
    use tetfem_mesh::{box_mesh, BoxSplit, Vector3};
    let mesh = box_mesh([2, 2, 2], 1.0, BoxSplit::Conforming).unwrap();
    let boundary = [([0, 1, 2], 3), ([4, 5, 4], 2)];
    let mut out = Vec::new();
    let err = write_medit(&mut out, &mesh, None, Some(&boundary)).unwrap_err();
    assert_eq!(
        (err.kind(), err.to_string().as_str()),
        (InvalidInput, "boundary triangle 1 [4, 5, 4] uses a vertex twice")
    );
    let err = write_gmsh41(&mut out, &mesh, None, Some(&boundary)).unwrap_err();
    assert_eq!(
        (err.kind(), err.to_string().as_str()),
        (InvalidInput, "boundary triangle 1 [4, 5, 4] uses a vertex twice")
    );
    assert!(out.is_empty());

    let mut p = vec![Vector3::zeros(), Vector3::x(), Vector3::y(), Vector3::z()];
    p[2].y = f64::NAN;
    let err = write_tetgen_node(&mut out, &p).unwrap_err();
    assert_eq!(
        (err.kind(), err.to_string().as_str()),
        (InvalidInput, "vertex 2 has the coordinate NaN, which the file could not hold (largest 1.7976931348623157e308); nothing was written")
    );
    let err = write_stl_ascii(&mut out, &p, &[[0, 1, 3], [0, 2, 1]], "s").unwrap_err();
    assert_eq!(
        (err.kind(), err.to_string().as_str()),
        (InvalidInput, "stl: vertex 2 has the coordinate NaN, not finite")
    );
    let err = write_course_stl(&mut out, &[[0, 1, 2, 3]], &p).unwrap_err();
    assert_eq!(err.kind(), InvalidInput);
    assert!(out.is_empty());
    // A vertex no face uses is not written, so it may hold anything.
    write_stl_ascii(&mut out, &p, &[[0, 1, 3]], "s").unwrap();
    out.clear();

    p[2].y = 1e39;
    let err = write_stl_binary(&mut out, &p, &[[0, 2, 1]]).unwrap_err();
    assert_eq!(
        (err.kind(), err.to_string().as_str()),
        (InvalidInput, "stl: vertex 2 has the coordinate 1e39, beyond the range of a binary STL's 32-bit floats")
    );
    assert!(out.is_empty());
    // The largest f32 itself is written and read back.
    p[2].y = f64::from(f32::MAX);
    write_stl_binary(&mut out, &p, &[[0, 2, 1]]).unwrap();
    let read = tetfem_io::parse_stl(&out, std::path::Path::new("s.stl")).unwrap();
    assert_eq!(read.vertices[1].y, f64::from(f32::MAX));
}
