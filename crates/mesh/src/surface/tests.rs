use super::intersect::{for_each_meeting_pair, pair_meets};
use super::*;
use crate::test_shapes::{cube, cube_at, icosphere, random, union, Surface};

fn welded((v, t): &Surface) -> TriangleSurface {
    TriangleSurface::weld(v, t).unwrap()
}

#[test]
fn unit_cube_encloses_exactly_one() {
    let unit = welded(&cube());
    assert_eq!(unit.enclosed_volume_about(&Vector3::repeat(0.5), 1.0), 1.0);
    assert_eq!(unit.enclosed_volume_about(&Vector3::zeros(), 1.0), 1.0);
    assert_eq!(unit.enclosed_volume(), 1.0);
    // A power-of-two scale is exact: 2³ of the scaled cube.
    assert_eq!(unit.enclosed_volume_about(&Vector3::repeat(0.5), 2.0), 8.0);
    let (v, t) = cube_at([1e6, -3.0, 0.25], 0.5);
    let inverted: Vec<_> = t.iter().map(|&[a, b, c]| [a, c, b]).collect();
    let inside_out = TriangleSurface::weld(&v, &inverted).unwrap();
    assert_eq!(inside_out.enclosed_volume_about(&Vector3::new(1e6, -3.0, 0.25), 1.0), -0.125);
    // A missing vertex gives NaN, not a panic.
    assert!(enclosed_volume(&v, &[[0, 1, 99]]).is_nan());
}

#[test]
fn winding_number_is_one_inside_and_zero_outside() {
    let unit = welded(&cube());
    for p in [[0.5, 0.5, 0.5], [0.01, 0.99, 0.3], [0.999, 0.001, 0.999]] {
        let w = unit.winding_number(&Vector3::from(p));
        assert!((w - 1.0).abs() < 1e-12, "{p:?}: {w}");
    }
    for p in [[1.5, 0.5, 0.5], [-0.01, 0.5, 0.5], [10.0, -7.0, 3.0], [0.5, 0.5, 1.001]] {
        let w = unit.winding_number(&Vector3::from(p));
        assert!(w.abs() < 1e-12, "{p:?}: {w}");
    }
    // Inside out, −1; on a sphere of 320 triangles too.
    let (v, t) = cube();
    let inverted: Vec<_> = t.iter().map(|&[a, b, c]| [a, c, b]).collect();
    assert!((winding_number(&v, &inverted, &Vector3::repeat(0.5)) + 1.0).abs() < 1e-12);
    let sphere = welded(&icosphere(2));
    assert!((sphere.winding_number(&Vector3::new(0.1, -0.2, 0.3)) - 1.0).abs() < 1e-12);
    assert!(sphere.winding_number(&Vector3::new(0.0, 0.0, 1.5)).abs() < 1e-12);
    // Half a face seen from right in front of it: a solid angle of nearly 2π, so w near 1/4.
    let w = winding_number(&v, &t[..1], &Vector3::new(0.5, 0.5, -1e-9));
    assert!((w.abs() - 0.25).abs() < 1e-6, "{w}");
}

#[test]
fn welding_is_exact() {
    // Two triangles sharing an edge, written as a soup: 4 vertices.
    let soup = [
        [Vector3::new(0.0, 0.0, 0.0), Vector3::new(1.0, 0.0, 0.0), Vector3::new(0.0, 1.0, 0.0)],
        [Vector3::new(1.0, 0.0, 0.0), Vector3::new(1.0, 1.0, 0.0), Vector3::new(0.0, 1.0, 0.0)],
    ];
    let surface = TriangleSurface::from_soup(&soup);
    assert_eq!(surface.vertices().len(), 4);
    assert_eq!(surface.triangles(), &[[0, 1, 2], [1, 3, 2]]);
    assert_eq!((surface.original_vertex(1), surface.original_vertex(3)), (1, 4));
    // −0.0 and 0.0 are one position; one unit in the last place apart are two.
    let mut w = VertexWelder::new();
    assert_eq!(w.insert(Vector3::new(-0.0, 0.0, 1.0)), 0);
    assert_eq!(w.insert(Vector3::new(0.0, -0.0, 1.0)), 0);
    assert_eq!(w.insert(Vector3::new(0.0, 0.0, 1.0 + f64::EPSILON)), 1);
    assert_eq!(w.insert(Vector3::new(0.0, 0.0, 1.0 - f64::EPSILON / 2.0)), 2);
    assert_eq!(w.insert(Vector3::new(0.0, f64::MIN_POSITIVE, 1.0)), 3);
    assert_eq!(w.vertices().len(), 4);
    // Unused vertices are left out; vertices are numbered in the order triangles first use them.
    let (mut v, t) = cube();
    v.insert(0, Vector3::repeat(7.0));
    let t: Vec<_> = t.iter().map(|f| f.map(|i| i + 1)).collect();
    let surface = TriangleSurface::weld(&v, &t).unwrap();
    assert_eq!(surface.vertices().len(), 8);
    assert_eq!(surface.vertices()[0], v[t[0][0]]);
    assert_eq!(surface.original_vertex(0), t[0][0]);
    // A corner welded onto another collapses its triangle.
    v[2] = v[1];
    let mut collapsed = TriangleSurface::weld(&v, &t).unwrap();
    let gone: Vec<usize> = collapsed.collapsed_triangles().collect();
    assert_eq!(gone.len(), t.iter().filter(|f| f.contains(&1) && f.contains(&2)).count());
    assert_eq!(collapsed.remove_collapsed(), gone.len());
    assert_eq!(collapsed.collapsed_triangles().count(), 0);
    assert_eq!(TriangleSurface::weld(&v, &[]).unwrap_err(), MeshError::EmptySurface { vertices: 9, triangles: 0 });
    assert_eq!(
        TriangleSurface::weld(&v, &[[0, 1, 9]]).unwrap_err(),
        MeshError::TriangleIndexOutOfRange { triangle: 0, index: 9, num_vertices: 9 }
    );
}

#[test]
fn flipped_open_and_nonmanifold_surfaces_are_named() {
    let (v, t) = cube();
    assert_eq!(welded(&(v.clone(), t.clone())).check_closed_consistent(), Ok(()));
    for flipped in [0, 5, 11] {
        let mut surface = welded(&(v.clone(), t.clone()));
        let before = surface.triangles()[flipped];
        surface.flip_triangle(flipped);
        let Err(SurfaceDefect::Inconsistent { count, triangles, .. }) = surface.check_closed_consistent() else {
            panic!("triangle {flipped} flipped unnoticed")
        };
        // All three of its edges disagree with its neighbours.
        assert_eq!(count, 3);
        assert!(triangles.contains(&flipped), "{triangles:?}");
        assert_eq!(surface.enclosed_volume_about(&Vector3::repeat(0.5), 1.0), 1.0 - 1.0 / 6.0);
        assert_eq!(surface.orient_consistently(), 1);
        assert_eq!(surface.check_closed_consistent(), Ok(()));
        assert_eq!(surface.triangles()[flipped], before);
        assert_eq!(surface.enclosed_volume_about(&Vector3::repeat(0.5), 1.0), 1.0);
    }
    // The majority wins: a cube all inside out but one triangle ends all inside out.
    let mut surface = welded(&(v.clone(), t.iter().map(|&[a, b, c]| [a, c, b]).collect()));
    surface.flip_triangle(4);
    assert_eq!(surface.orient_consistently(), 1);
    assert_eq!(surface.enclosed_volume_about(&Vector3::repeat(0.5), 1.0), -1.0);

    let open = welded(&(v.clone(), t[1..].to_vec()));
    let defect = open.check_closed_consistent().unwrap_err();
    assert!(matches!(defect, SurfaceDefect::Open { count: 3, .. }), "{defect:?}");
    assert!(defect.to_string().starts_with("the surface is open: 3 edges belong to one triangle only"), "{defect}");
    let mut doubled = t.clone();
    doubled.push(t[0]);
    let defect = welded(&(v.clone(), doubled)).check_closed_consistent().unwrap_err();
    assert!(matches!(defect, SurfaceDefect::NonManifold { count: 3, .. }), "{defect:?}");
    assert!(defect.to_string().contains("not manifold: 3 edges shared by more than two triangles"), "{defect}");
    // Open takes precedence over the rest.
    let mut both = t[1..].to_vec();
    both[3].swap(0, 1);
    assert!(matches!(welded(&(v, both)).check_closed_consistent(), Err(SurfaceDefect::Open { .. })));
}

/// Intersecting pairs by the grid, and by testing all pairs.
fn intersecting_pairs(v: &[Vector3<f64>], t: &[[usize; 3]]) -> (Vec<[usize; 2]>, Vec<[usize; 2]>) {
    let surface = TriangleSurface::weld(v, t).unwrap();
    let axes = surface.projection_axes().unwrap();
    let (points, tris) = (surface.vertices(), surface.triangles());
    let mut by_grid = Vec::new();
    for_each_meeting_pair(points, tris, &axes, |i, j| by_grid.push([i.min(j), i.max(j)]));
    by_grid.sort_unstable();
    let n = tris.len();
    let all = (0..n)
        .flat_map(|i| (i + 1..n).map(move |j| [i, j]))
        .filter(|&[i, j]| pair_meets(points, tris, &axes, i, j))
        .collect();
    (by_grid, all)
}

#[test]
fn star_shaped_surfaces_never_intersect_and_jittered_ones_are_caught() {
    let mut state = 0x2545_f491_4f6c_dd1d;
    let mut intersecting = 0;
    for round in 0..20 {
        // Radii over three decades: spiky, but every triangle stays in its own cone from the centre.
        let (mut v, t) = icosphere(1 + round % 2);
        for p in &mut v {
            *p *= 10f64.powf(-3.0 * random(&mut state));
        }
        let (by_grid, all) = intersecting_pairs(&v, &t);
        assert!(all.is_empty(), "round {round}: {all:?}");
        assert!(by_grid.is_empty());
        assert_eq!(TriangleSurface::weld(&v, &t).unwrap().check_simple(), Ok(()));
        // Jittered hard, the same spheres intersect themselves; the grid finds every pair.
        let (mut v, t) = icosphere(1 + round % 2);
        for p in &mut v {
            *p += Vector3::from_fn(|_, _| random(&mut state) - 0.5) * 0.6;
        }
        let (by_grid, all) = intersecting_pairs(&v, &t);
        assert_eq!(by_grid, all, "round {round}");
        if let Some(&first) = all.first() {
            intersecting += 1;
            let defect = TriangleSurface::weld(&v, &t).unwrap().check_simple().unwrap_err();
            assert_eq!(defect, SurfaceDefect::SelfIntersecting { triangles: first, pairs: all.len() });
        }
    }
    assert!(intersecting >= 10, "{intersecting} of 20 jittered spheres intersect themselves");
}

#[test]
fn exact_contact_counts_as_intersection() {
    // A vertex of one cube exactly on a face of another (a T-junction between shells) touches.
    let (v, t) = union(cube(), cube_at([1.0, 0.5, 0.5], 1.0));
    let (_, all) = intersecting_pairs(&v, &t);
    assert!(!all.is_empty());
    // A gap of one unit in the last place does not.
    let (v, t) = union(cube(), cube_at([1.0 + f64::EPSILON * 2.0, 0.5, 0.5], 1.0));
    let (_, all) = intersecting_pairs(&v, &t);
    assert!(all.is_empty(), "{all:?}");
    // Overlapping cubes cross; nested and disjoint ones do not.
    let (v, t) = union(cube(), cube_at([0.5; 3], 1.0));
    let message = welded(&(v, t)).check_simple().unwrap_err().to_string();
    assert!(message.starts_with("the surface intersects itself: triangles "), "{message}");
    assert_eq!(welded(&union(cube(), cube_at([0.25; 3], 0.5))).check_simple(), Ok(()));
    assert_eq!(welded(&union(cube(), cube_at([3.0, 0.0, 0.0], 1.0))).check_simple(), Ok(()));
}

#[test]
fn collinear_corners_are_degenerate() {
    let (mut v, mut t) = cube();
    // The midpoint of edge 0–1, as a zero-area triangle.
    v.push(Vector3::new(0.5, 0.0, 0.0));
    t.push([0, 8, 1]);
    let defect = welded(&(v.clone(), t.clone())).check_simple().unwrap_err();
    assert_eq!(defect, SurfaceDefect::Degenerate { triangle: 12, vertices: [0, 8, 1] });
    assert_eq!(defect.to_string(), "triangle 12 is degenerate: its corners (vertices 0, 8, 1) are collinear");
    // One unit in the last place off the line it has an area, and exact predicates see it.
    v[8].y = f64::EPSILON * f64::EPSILON;
    assert!(!matches!(welded(&(v, t)).check_simple(), Err(SurfaceDefect::Degenerate { .. })));
}

#[test]
fn exact_orientation_breaks_near_ties() {
    use predicates::{orient2d, orient3d};
    // Points on a line far from the origin: the naive determinant has the wrong sign or 0.
    let (b, c) = ([12.0, 12.0], [24.0, 24.0]);
    assert_eq!(orient2d([0.5, 0.5], b, c), 0.0);
    let left = [0.5, 0.5 + f64::EPSILON / 2.0];
    assert_eq!((left[0] - c[0]) * (b[1] - c[1]) - (left[1] - c[1]) * (b[0] - c[0]), 0.0);
    assert!(orient2d(left, b, c) > 0.0);
    assert!(orient2d([0.5 + f64::EPSILON / 2.0, 0.5], b, c) < 0.0);
    // A point one unit in the last place above the plane z = 1.
    let [p, q, r] = [Vector3::new(0.0, 0.0, 1.0), Vector3::new(1.0, 0.0, 1.0), Vector3::new(0.0, 1.0, 1.0)];
    assert_eq!(orient3d(&p, &q, &r, &Vector3::new(0.3, 0.3, 1.0)), 0.0);
    assert!(orient3d(&p, &q, &r, &Vector3::new(0.3, 0.3, 1.0 + f64::EPSILON)) < 0.0);
    assert!(orient3d(&p, &q, &r, &Vector3::new(0.3, 0.3, 1.0 - f64::EPSILON / 2.0)) > 0.0);
}
