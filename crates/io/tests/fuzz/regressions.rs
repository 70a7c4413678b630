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
