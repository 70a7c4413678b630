//! Exact orientation predicates (Shewchuk's adaptive ones, from the `robust` crate) and the
//! solid angle of a triangle.

use nalgebra::Vector3;
use robust::{Coord, Coord3D};

/// A value with the exact sign of the orientation of `d` relative to the plane `abc`: positive
/// when `d` lies below it, seen with `a, b, c` counter-clockwise (that is, `det[a − d, b − d, c − d] > 0`).
pub(crate) fn orient3d(a: &Vector3<f64>, b: &Vector3<f64>, c: &Vector3<f64>, d: &Vector3<f64>) -> f64 {
    let c3 = |p: &Vector3<f64>| Coord3D { x: p.x, y: p.y, z: p.z };
    robust::orient3d(c3(a), c3(b), c3(c), c3(d))
}

/// A value with the exact sign of `(b − a) × (c − a)`: positive when `a, b, c` turn
/// counter-clockwise.
pub(crate) fn orient2d(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> f64 {
    let c2 = |p: [f64; 2]| Coord { x: p[0], y: p[1] };
    robust::orient2d(c2(a), c2(b), c2(c))
}

/// −1, 0 or 1.
pub(crate) fn sign(x: f64) -> i32 {
    (x > 0.0) as i32 - (x < 0.0) as i32
}

/// `p` with coordinate `axis` dropped.
pub(crate) fn project(p: &Vector3<f64>, axis: usize) -> [f64; 2] {
    [p[(axis + 1) % 3], p[(axis + 2) % 3]]
}

/// Signed solid angle of triangle `abc` seen from the origin (Van Oosterom & Strackee 1983).
pub(crate) fn solid_angle(a: &Vector3<f64>, b: &Vector3<f64>, c: &Vector3<f64>) -> f64 {
    let (la, lb, lc) = (a.norm(), b.norm(), c.norm());
    let det = a.dot(&b.cross(c));
    let denominator = la * lb * lc + a.dot(b) * lc + b.dot(c) * la + c.dot(a) * lb;
    2.0 * det.atan2(denominator)
}
