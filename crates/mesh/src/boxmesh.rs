use crate::tetmesh::{six_volume, MAX_TET_VOLUME, MIN_TET_VOLUME};
use crate::{MeshError, TetMesh};
use nalgebra::Vector3;
use std::f64::consts::PI;

/// How each grid cube of a [`box_mesh`] is split into tets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum BoxSplit {
    /// Five tets per cube, the split mirrored in alternate cubes (by the parity of
    /// `i + j + k`) so that neighbouring cubes share face diagonals: the mesh is
    /// conforming, every interior triangle is shared by exactly two tets.
    #[default]
    Conforming,
    /// The exact split of the original reference code: the same five tets in every cube,
    /// with corners `c0=(i,j,k)`, `c1=(i+1,j,k)`, `c2=(i+1,j+1,k)`, `c3=(i,j+1,k)`,
    /// `c4=(i,j,k+1)`, `c5=(i+1,j,k+1)`, `c6=(i+1,j+1,k+1)`, `c7=(i,j+1,k+1)` and the tets
    /// `(c0,c2,c1,c5)`, `(c0,c4,c7,c5)`, `(c0,c2,c5,c7)`, `(c2,c6,c5,c7)`, `(c0,c7,c3,c2)`.
    ///
    /// Neighbouring cubes' face diagonals do not match, so the mesh is **not conforming**
    /// (displacements may jump across cube faces). Use it only to compare with the
    /// reference code's results. Its tets are negatively oriented; they are stored with their
    /// last two vertices swapped (see the crate's orientation convention).
    Legacy5,
    /// Six tets per cube around its main diagonal from `c0 = (i,j,k)` to
    /// `c6 = (i+1,j+1,k+1)` (Kuhn's, or Freudenthal's, triangulation): one tet per order
    /// of stepping along x, y and z, the same in every cube. Conforming, and the split
    /// many reference results use. Its tets are all congruent, where the five-tet split
    /// has one larger central tet.
    Kuhn,
}

/// The reference code's five tets of a cube, as corner numbers.
const LEGACY5: [[usize; 4]; 5] = [[0, 2, 1, 5], [0, 4, 7, 5], [0, 2, 5, 7], [2, 6, 5, 7], [0, 7, 3, 2]];
/// Corner offsets `(di, dj, dk)` of `c0..c7`.
const CORNERS: [[usize; 3]; 8] =
    [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]];
/// Mirror `x → 1 − x` of the corners: swaps `c0↔c1`, `c2↔c3`, `c4↔c5`, `c6↔c7`.
const MIRROR_X: [usize; 8] = [1, 0, 3, 2, 5, 4, 7, 6];

/// The five-tet template of a cube, positively oriented; `mirrored` picks the other split.
pub(crate) fn cube_template(mirrored: bool) -> [[usize; 4]; 5] {
    let corner = |c: usize| {
        let o = CORNERS[c];
        Vector3::new(o[0] as f64, o[1] as f64, o[2] as f64)
    };
    LEGACY5.map(|t| {
        let mut t = if mirrored { t.map(|c| MIRROR_X[c]) } else { t };
        if six_volume(&corner(t[0]), &corner(t[1]), &corner(t[2]), &corner(t[3])) < 0.0 {
            t.swap(2, 3);
        }
        t
    })
}

/// Kuhn's six tets of a cube: the paths c0 → c0 + e_a → c0 + e_a + e_b → c6 for each order
/// (a, b) of the axes, as corner numbers, positively oriented.
pub(crate) fn kuhn_template() -> [[usize; 4]; 6] {
    let corner = |c: usize| {
        let o = CORNERS[c];
        Vector3::new(o[0] as f64, o[1] as f64, o[2] as f64)
    };
    // c1 = +x, c3 = +y, c4 = +z; c2 = +x+y, c5 = +x+z, c7 = +y+z.
    [[0, 1, 2, 6], [0, 1, 5, 6], [0, 3, 2, 6], [0, 3, 7, 6], [0, 4, 5, 6], [0, 4, 7, 6]].map(|mut t| {
        if six_volume(&corner(t[0]), &corner(t[1]), &corner(t[2]), &corner(t[3])) < 0.0 {
            t.swap(2, 3);
        }
        t
    })
}

/// The smallest spacing of a grid relative to its largest coordinate: below it, the
/// coordinates of neighbouring vertices differ in their last few bits only, and the tets
/// between them are flat at roundoff level.
pub const MIN_RELATIVE_SPACING: f64 = 1e-9;

/// Checks that a grid of `cells` cubes of edge `spacing`, whose lowest corner is `origin`,
/// can be split into tets that tetfem computes with, as [`box_mesh`] and
/// [`voxel_mesh`](crate::voxel_mesh) split it.
///
/// The spacing must be positive and finite; every corner of the grid finite; the spacing at
/// least [`MIN_RELATIVE_SPACING`] of the largest coordinate; and the tets of a cube (the
/// smallest has volume `spacing³ / 6`, the largest `spacing³ / 3`) within
/// [`MIN_TET_VOLUME`]..=[`MAX_TET_VOLUME`].
///
/// # Errors
/// [`MeshError::InvalidGrid`] saying which condition fails, with the numbers.
pub fn check_grid_geometry(origin: Vector3<f64>, spacing: f64, cells: [usize; 3]) -> Result<(), MeshError> {
    let invalid = |reason: String| Err(MeshError::InvalidGrid { reason });
    if !(spacing.is_finite() && spacing > 0.0) {
        return invalid(format!("spacing must be positive and finite, got {spacing}"));
    }
    if origin.iter().any(|c| !c.is_finite()) {
        return invalid(format!("the grid's origin must be finite, got {:?}", origin.as_slice()));
    }
    let mut largest = origin.amax();
    for (axis, (&o, &n)) in ["x", "y", "z"].iter().zip(origin.iter().zip(&cells)) {
        let far = o + n as f64 * spacing;
        if !far.is_finite() {
            return invalid(format!(
                "the grid's far corner along {axis} ({o} + {n} × {spacing:e}) overflows to {far}: the spacing or the \
                 count is too large"
            ));
        }
        largest = largest.max(far.abs());
    }
    if spacing < MIN_RELATIVE_SPACING * largest {
        return invalid(format!(
            "the spacing {spacing:e} is below {MIN_RELATIVE_SPACING:e} of the grid's largest coordinate \
             {largest:e}: neighbouring vertices would round together"
        ));
    }
    let cube = spacing * spacing * spacing;
    let (smallest, biggest) = (cube / 6.0, cube / 3.0);
    if !(smallest >= MIN_TET_VOLUME && biggest <= MAX_TET_VOLUME) {
        let (volume, which) = if smallest < MIN_TET_VOLUME { (smallest, "small") } else { (biggest, "large") };
        return invalid(format!(
            "a spacing of {spacing:e} gives tets of volume {volume:e}, outside the volumes tetfem computes with \
             ({MIN_TET_VOLUME:e} to {MAX_TET_VOLUME:e}): the spacing is too {which} (is the unit right?)"
        ));
    }
    Ok(())
}

/// Corner `c` of the cube whose lowest corner is `(i, j, k)`, as grid coordinates.
pub(crate) fn corner_of(c: usize, i: usize, j: usize, k: usize) -> [usize; 3] {
    let o = CORNERS[c];
    [i + o[0], j + o[1], k + o[2]]
}

/// A box of `dims = [nx, ny, nz]` grid vertices with spacing `h`.
///
/// Vertex `(i, j, k)` sits at `(i·h, j·h, k·h)` and has index `i·ny·nz + j·nz + k`. Cubes
/// are visited with `i` slowest and `k` fastest, each giving five tets in the order of
/// [`BoxSplit::Legacy5`] (mirrored for odd `i + j + k` with [`BoxSplit::Conforming`]), or
/// six with [`BoxSplit::Kuhn`].
///
/// # Errors
/// [`MeshError::InvalidGrid`] if a count is below 2, the vertex count overflows, or `h`
/// fails [`check_grid_geometry`] (not positive and finite, or coordinates or volumes out of
/// range).
pub fn box_mesh(dims: [usize; 3], h: f64, split: BoxSplit) -> Result<TetMesh, MeshError> {
    let [nx, ny, nz] = dims;
    if dims.iter().any(|&n| n < 2) {
        return Err(MeshError::InvalidGrid {
            reason: format!("a box needs at least 2 vertices along each axis, got {nx} × {ny} × {nz}"),
        });
    }
    check_grid_geometry(Vector3::zeros(), h, [nx - 1, ny - 1, nz - 1])?;
    let nv = nx
        .checked_mul(ny)
        .and_then(|n| n.checked_mul(nz))
        .filter(|&n| n <= u32::MAX as usize)
        .ok_or_else(|| MeshError::InvalidGrid { reason: format!("{nx} × {ny} × {nz} vertices is too many") })?;
    let mut vertices = Vec::with_capacity(nv);
    for i in 0..nx {
        for j in 0..ny {
            for k in 0..nz {
                vertices.push(Vector3::new(i as f64 * h, j as f64 * h, k as f64 * h));
            }
        }
    }
    let templates = [cube_template(false), cube_template(true)];
    let kuhn = kuhn_template();
    let index = |[i, j, k]: [usize; 3]| i * ny * nz + j * nz + k;
    let per_cube = if split == BoxSplit::Kuhn { 6 } else { 5 };
    let mut tets = Vec::with_capacity(per_cube * (nx - 1) * (ny - 1) * (nz - 1));
    for i in 0..nx - 1 {
        for j in 0..ny - 1 {
            for k in 0..nz - 1 {
                let cube: &[[usize; 4]] = match split {
                    BoxSplit::Kuhn => &kuhn,
                    BoxSplit::Conforming if (i + j + k) % 2 == 1 => &templates[1],
                    BoxSplit::Conforming | BoxSplit::Legacy5 => &templates[0],
                };
                for t in cube {
                    tets.push(t.map(|c| index(corner_of(c, i, j, k))));
                }
            }
        }
    }
    Ok(TetMesh::from_parts_unchecked(vertices, tets))
}

/// A circular arch band: the box mesh of `cells = [along, across, through]` cubes bent so
/// that its length follows a circular arc of `span` (chord) and `rise` (height of the
/// midline above the chord), its third axis through the `thickness` (radial) and its second
/// across the `width` (y). The chord lies on z = 0 at the midline, centred on x = 0, the
/// arch rising in +z: the standard shallow-arch structure for snap-through (clamp both
/// ends, push the crown down). The end faces are radial.
///
/// # Errors
/// [`MeshError::InvalidGrid`] for a count of 0, and for a span, rise, thickness or width
/// that is not positive and finite, or a thickness reaching the arc's centre.
pub fn circular_arch(
    span: f64,
    rise: f64,
    thickness: f64,
    width: f64,
    cells: [usize; 3],
) -> Result<TetMesh, MeshError> {
    let bad = |reason: String| MeshError::InvalidGrid { reason };
    if [span, rise, thickness, width].iter().any(|v| !(v.is_finite() && *v > 0.0)) {
        return Err(bad(format!(
            "an arch needs a positive span, rise, thickness and width, got {span}, {rise}, {thickness}, {width}"
        )));
    }
    if cells.contains(&0) {
        return Err(bad(format!("an arch needs at least one cell each way, got {cells:?}")));
    }
    let radius = (span * span / 4.0 + rise * rise) / (2.0 * rise);
    if thickness >= 2.0 * radius {
        return Err(bad(format!("a thickness of {thickness} reaches the centre of the arc (radius {radius})")));
    }
    let [nx, ny, nz] = cells;
    let grid = box_mesh([nx + 1, ny + 1, nz + 1], 1.0, BoxSplit::Conforming)?;
    // The chord subtends 2θ₀ at the centre; for a rise above the half span the arc is
    // more than a half circle.
    let half_angle = if rise <= radius { (span / (2.0 * radius)).asin() } else { PI - (span / (2.0 * radius)).asin() };
    let vertices = grid
        .vertices()
        .iter()
        .map(|p| {
            let angle = half_angle * (2.0 * p.x / nx as f64 - 1.0);
            let r = radius + (p.z / nz as f64 - 0.5) * thickness;
            Vector3::new(r * angle.sin(), p.y / ny as f64 * width, r * angle.cos() - radius * half_angle.cos())
        })
        .collect();
    Ok(TetMesh::new(vertices, grid.tets().to_vec())?.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The bent box fills the annular sector of the arc (volume 2θ₀·R·t·w) up to its
    /// straight chords, its crown's top sits at rise + t/2, its ends on the chord's line,
    /// and no tet is inverted.
    #[test]
    fn circular_arch_is_the_annular_sector() {
        let (span, rise, t, w) = (1.0, 0.1, 0.02, 0.03);
        let mesh = circular_arch(span, rise, t, w, [40, 1, 2]).unwrap();
        let radius = (span * span / 4.0 + rise * rise) / (2.0 * rise);
        let half_angle = (span / (2.0 * radius)).asin();
        let exact = 2.0 * half_angle * radius * t * w;
        // Chords of 40 segments, each subtending 2θ₀/40, keep sin(2θ₀/40)/(2θ₀/40) of
        // the sector's area.
        let segment = 2.0 * half_angle / 40.0;
        let chord = segment.sin() / segment;
        let volume = mesh.total_volume();
        assert!((volume / (exact * chord) - 1.0).abs() < 1e-12, "{volume} vs {exact}");
        let top = mesh.vertices().iter().map(|p| p.z).fold(f64::NEG_INFINITY, f64::max);
        assert!((top - (rise + t / 2.0)).abs() < 1e-12, "{top}");
        let x = mesh.vertices().iter().map(|p| p.x.abs()).fold(0.0, f64::max);
        assert!((x - (radius + t / 2.0) * half_angle.sin()).abs() < 1e-12);
        assert!((0..mesh.num_tets()).all(|e| mesh.tet_volume(e) > 0.0));
        assert!(circular_arch(span, 0.0, t, w, [4, 1, 1]).is_err());
        assert!(circular_arch(span, rise, t, w, [4, 0, 1]).is_err());
    }

    #[test]
    fn spacings_whose_volumes_leave_f64_are_refused() {
        for (h, needle) in [
            (1e300, "the spacing is too large"),
            (1e-110, "the spacing is too small"),
            (1e-320, "the spacing is too small"),
            (1e308, "overflows to inf"),
            (0.0, "positive and finite"),
        ] {
            match box_mesh([3, 2, 2], h, BoxSplit::Conforming) {
                Err(MeshError::InvalidGrid { reason }) => assert!(reason.contains(needle), "{h}: {reason}"),
                other => panic!("{h}: {other:?}"),
            }
        }
        let mesh = box_mesh([3, 2, 2], 1e-90, BoxSplit::Conforming).unwrap();
        assert!((mesh.total_volume() / 2e-270 - 1.0).abs() < 1e-12);
    }

    #[test]
    fn legacy5_is_the_course_split_reoriented() {
        let mesh = box_mesh([2, 2, 2], 1.0, BoxSplit::Legacy5).unwrap();
        // Corner c of the single cube has vertex index i*4 + j*2 + k.
        let c = |n: usize| {
            let [i, j, k] = CORNERS[n];
            i * 4 + j * 2 + k
        };
        let course: Vec<[usize; 4]> = LEGACY5.iter().map(|t| t.map(c)).collect();
        for (ours, theirs) in mesh.tets().iter().zip(&course) {
            assert_eq!(*ours, [theirs[0], theirs[1], theirs[3], theirs[2]]);
        }
    }

    /// Both conforming splits share every interior face between two tets (the Kuhn split
    /// with six congruent tets of h³/6 per cube, each holding the cube's main diagonal).
    #[test]
    fn conforming_box_shares_every_interior_face() {
        for (dims, split) in
            [[2, 2, 2], [3, 4, 5], [6, 3, 3]].into_iter().flat_map(|d| [(d, BoxSplit::Conforming), (d, BoxSplit::Kuhn)])
        {
            let mesh = box_mesh(dims, 0.1, split).unwrap();
            let per_cube = if split == BoxSplit::Kuhn { 6 } else { 5 };
            assert_eq!(mesh.num_tets(), per_cube * dims.iter().map(|n| n - 1).product::<usize>());
            if split == BoxSplit::Kuhn {
                assert!((0..mesh.num_tets()).all(|e| (mesh.tet_volume(e) - 1e-3 / 6.0).abs() < 1e-17));
                // Every tet of the first cube holds its diagonal: vertices 0 and (1,1,1).
                let far = dims[1] * dims[2] + dims[2] + 1;
                assert!(mesh.tets()[..6].iter().all(|t| t.contains(&0) && t.contains(&far)));
            }
            let usage = mesh.face_usage();
            let [nx, ny, nz] = dims.map(|n| n - 1);
            let outer_squares = 2 * (nx * ny + ny * nz + nz * nx);
            assert_eq!(usage.boundary.len(), 2 * outer_squares, "{dims:?}");
            assert_eq!(usage.nonmanifold, 0);
            assert_eq!(usage.inconsistent, 0);
            // Each tet has 4 faces: 4 T = B + 2 I.
            assert_eq!(4 * mesh.num_tets(), usage.boundary.len() + 2 * usage.interior);
            let expected_volume = (nx * ny * nz) as f64 * 1e-3;
            assert!((mesh.total_volume() - expected_volume).abs() < 1e-15);
        }
    }

    #[test]
    fn legacy5_is_not_conforming() {
        let mesh = box_mesh([3, 2, 2], 1.0, BoxSplit::Legacy5).unwrap();
        // The shared square x = 1 is cut along different diagonals from each side.
        assert_eq!(mesh.boundary_faces().len(), 2 * 10 + 4);
    }

    #[test]
    fn rejects_bad_grids() {
        assert!(box_mesh([1, 2, 2], 1.0, BoxSplit::Conforming).is_err());
        assert!(box_mesh([2, 2, 2], 0.0, BoxSplit::Conforming).is_err());
        assert!(box_mesh([2, 2, 2], f64::NAN, BoxSplit::Conforming).is_err());
    }
}
