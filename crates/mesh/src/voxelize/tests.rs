use super::rays::side;
use super::*;
use crate::surface::predicates::orient2d;
use crate::test_shapes::{cube, icosphere};
use crate::{enclosed_volume, winding_number};
use proptest::prelude::*;

/// Centres of `grid` at which `inside` holds, counted independently of the voxelizer.
fn count_centres(grid: &VoxelGrid, inside: impl Fn(&Vector3<f64>) -> bool) -> usize {
    let [nx, ny, nz] = grid.dims;
    let mut n = 0;
    for i in 0..nx {
        for j in 0..ny {
            for k in 0..nz {
                let p = grid.origin + Vector3::new(i as f64 + 0.5, j as f64 + 0.5, k as f64 + 0.5) * grid.voxel_size;
                n += usize::from(inside(&p));
            }
        }
    }
    n
}

fn in_unit_cube(p: &Vector3<f64>) -> bool {
    p.iter().all(|&c| c > 0.0 && c < 1.0)
}

#[test]
fn enclosed_volume_of_cube_and_sphere() {
    let (v, t) = cube();
    assert!((enclosed_volume(&v, &t) - 1.0).abs() < 1e-15);
    let inverted: Vec<_> = t.iter().map(|&[a, b, c]| [a, c, b]).collect();
    assert!((enclosed_volume(&v, &inverted) + 1.0).abs() < 1e-15);
    // Translation does not change the volume of a closed surface.
    let shifted: Vec<_> = v.iter().map(|p| p + Vector3::new(10.0, -20.0, 30.0)).collect();
    assert!((enclosed_volume(&shifted, &t) - 1.0).abs() < 1e-12);
    // An icosphere's volume approaches 4π/3 from below.
    let (v, t) = icosphere(4);
    let volume = enclosed_volume(&v, &t);
    assert!(volume < 4.0 * std::f64::consts::PI / 3.0 && volume > 0.995 * 4.0 * std::f64::consts::PI / 3.0);
    assert!(enclosed_volume(&v, &[[0, 1, 99_999]]).is_nan());
}

#[test]
fn winding_number_of_cube() {
    let (v, t) = cube();
    assert!((winding_number(&v, &t, &Vector3::new(0.3, 0.6, 0.2)) - 1.0).abs() < 1e-12);
    assert!(winding_number(&v, &t, &Vector3::new(1.3, 0.6, 0.2)).abs() < 1e-12);
    // Half of the bottom face seen from just below its centre, from the side its normal
    // points to: half a hemisphere, negative.
    let w = winding_number(&v, &t[..1], &Vector3::new(0.5, 0.5, -1e-9));
    assert!((w + 0.25).abs() < 1e-6, "{w}");
}

#[test]
fn unit_cube_gives_exact_voxel_counts() {
    let (v, t) = cube();
    for (resolution, dims, count) in [
        (VoxelResolution::Size(0.25), [6, 6, 6], 64),
        (VoxelResolution::Size(0.3), [6, 6, 6], 64),
        (VoxelResolution::Size(0.4), [5, 5, 5], 27),
        (VoxelResolution::Size(0.1), [12, 12, 12], 1000),
        (VoxelResolution::Size(2.0), [3, 3, 3], 1),
        (VoxelResolution::AlongLongest(7), [9, 9, 9], 343),
        (VoxelResolution::AlongLongest(40), [42, 42, 42], 64_000),
        (VoxelResolution::Size(1.0 / 48.0), [50, 50, 50], 110_592),
        (VoxelResolution::Size(0.0377), [29, 29, 29], 19_683),
    ] {
        let vox = voxelize(&v, &t, resolution).unwrap();
        assert_eq!(vox.grid.dims, dims, "{resolution:?}");
        assert_eq!(vox.grid.count_occupied(), count, "{resolution:?}");
        assert_eq!(count_centres(&vox.grid, in_unit_cube), count, "{resolution:?}");
        assert_eq!((vox.holes, vox.reoriented_triangles), (0, 0));
        assert!((vox.surface_volume - 1.0).abs() < 1e-12);
        let h = vox.grid.voxel_size;
        assert!((vox.voxel_volume - count as f64 * h * h * h).abs() < 1e-12);
        assert!((vox.relative_volume_error - (vox.voxel_volume - 1.0)).abs() < 1e-12);
        // The outer layer is padding.
        let [nx, ny, nz] = vox.grid.dims;
        for i in 0..nx {
            for j in 0..ny {
                for k in 0..nz {
                    if [i, j, k].iter().zip(vox.grid.dims).any(|(&m, n)| m == 0 || m == n - 1) {
                        assert!(!vox.grid.get(i, j, k));
                    }
                }
            }
        }
    }
}

#[test]
fn box_off_the_origin_with_odd_extents() {
    let (v, t) = cube();
    let (scale, shift) = (Vector3::new(2.0, 1.0, 1.5), Vector3::new(1.0, 0.0, -1.0));
    let moved: Vec<_> = v.iter().map(|p| p.component_mul(&scale) + shift).collect();
    let vox = voxelize(&moved, &t, VoxelResolution::Size(0.25)).unwrap();
    assert_eq!(vox.grid.dims, [10, 6, 8]);
    assert_eq!(vox.grid.count_occupied(), 8 * 4 * 6);
    assert!((vox.grid.origin - Vector3::new(0.75, -0.25, -1.25)).norm() < 1e-12);
    assert!((vox.surface_volume - 3.0).abs() < 1e-12);
}

#[test]
fn sphere_volume_converges() {
    let (v, t) = icosphere(4);
    let coarse = voxelize(&v, &t, VoxelResolution::AlongLongest(40)).unwrap();
    let fine = voxelize(&v, &t, VoxelResolution::AlongLongest(80)).unwrap();
    let exact = enclosed_volume(&v, &t);
    assert!((coarse.surface_volume - exact).abs() < 1e-12);
    eprintln!("sphere: error {:e} at 40, {:e} at 80", coarse.relative_volume_error, fine.relative_volume_error);
    assert!(coarse.relative_volume_error.abs() < 0.02);
    assert!(fine.relative_volume_error.abs() < coarse.relative_volume_error.abs());
    // Every centre agrees with the brute-force winding number.
    let brute = count_centres(&coarse.grid, |p| winding_number(&v, &t, p).abs() > 0.5);
    assert_eq!(coarse.grid.count_occupied(), brute);
}

#[test]
fn holes_flips_and_inversion_keep_the_solid() {
    let (v, t) = cube();
    let resolution = VoxelResolution::AlongLongest(20);
    let closed = voxelize(&v, &t, resolution).unwrap().grid;
    assert_eq!(closed.count_occupied(), 8000);

    let mut holed = t.clone();
    holed.remove(5);
    let vox = voxelize(&v, &holed, resolution).unwrap();
    assert_eq!((vox.holes, vox.reoriented_triangles), (1, 0));
    assert!(vox.grid.count_occupied() as f64 >= 0.99 * 8000.0);
    assert_eq!(vox.grid, closed);
    assert!((vox.surface_volume - 1.0).abs() < 1e-12, "the cap fills the missing triangle");

    // A whole face missing leaves an open box; the cap closes it.
    let open_box: Vec<_> = t[2..].to_vec();
    let vox = voxelize(&v, &open_box, resolution).unwrap();
    assert_eq!(vox.holes, 1);
    assert_eq!(vox.grid, closed);

    for flipped in [0, 3, 11] {
        let mut bad = t.clone();
        bad[flipped].swap(0, 1);
        let vox = voxelize(&v, &bad, resolution).unwrap();
        assert_eq!((vox.holes, vox.reoriented_triangles), (0, 1), "triangle {flipped}");
        assert_eq!(vox.grid, closed);
        assert!((vox.surface_volume - 1.0).abs() < 1e-12);
    }

    let inverted: Vec<_> = t.iter().map(|&[a, b, c]| [a, c, b]).collect();
    let vox = voxelize(&v, &inverted, resolution).unwrap();
    assert_eq!((vox.holes, vox.reoriented_triangles), (0, 0));
    assert_eq!(vox.grid, closed);
    assert!((vox.surface_volume - 1.0).abs() < 1e-12);

    // A hole and a flip together.
    let mut both = holed.clone();
    both[7].swap(1, 2);
    let vox = voxelize(&v, &both, resolution).unwrap();
    assert_eq!((vox.holes, vox.reoriented_triangles), (1, 1));
    assert_eq!(vox.grid, closed);
}

#[test]
fn holed_flipped_sphere_matches_brute_force_winding_number() {
    let (v, t) = icosphere(2);
    let holed: Vec<_> = t.iter().enumerate().filter(|(n, _)| ![7, 101, 250].contains(n)).map(|(_, t)| *t).collect();
    let mut flipped = holed.clone();
    for n in [3, 40, 41, 42, 200] {
        flipped[n].swap(0, 2);
    }
    let vox = voxelize(&v, &flipped, VoxelResolution::AlongLongest(24)).unwrap();
    assert_eq!((vox.holes, vox.reoriented_triangles), (3, 5));
    let g = &vox.grid;
    let mut near_half = 0;
    for i in 0..g.dims[0] {
        for j in 0..g.dims[1] {
            for k in 0..g.dims[2] {
                let p = g.origin + Vector3::new(i as f64 + 0.5, j as f64 + 0.5, k as f64 + 0.5) * g.voxel_size;
                let w = winding_number(&v, &holed, &p);
                if (w.abs() - 0.5).abs() < 1e-9 {
                    near_half += 1;
                } else {
                    assert_eq!(g.get(i, j, k), w.abs() > 0.5, "voxel ({i}, {j}, {k}), w = {w}");
                }
            }
        }
    }
    assert_eq!(near_half, 0);
    assert!(vox.relative_volume_error.abs() < 0.05, "{}", vox.relative_volume_error);
}

#[test]
fn triangle_soup_welds_like_an_indexed_mesh() {
    let (v, t) = icosphere(2);
    let soup_vertices: Vec<_> = t.iter().flat_map(|tri| tri.map(|i| v[i])).collect();
    let soup: Vec<_> = (0..t.len()).map(|n| [3 * n, 3 * n + 1, 3 * n + 2]).collect();
    let resolution = VoxelResolution::AlongLongest(30);
    let indexed = voxelize(&v, &t, resolution).unwrap();
    let welded = voxelize(&soup_vertices, &soup, resolution).unwrap();
    assert_eq!(welded, indexed);
    assert_eq!(welded.holes, 0);
}

#[test]
fn result_does_not_depend_on_thread_count() {
    let (v, t) = icosphere(3);
    let mut holed = t.clone();
    holed.truncate(t.len() - 2);
    let resolution = VoxelResolution::AlongLongest(50);
    let parallel = voxelize(&v, &holed, resolution).unwrap();
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    let serial = pool.install(|| voxelize(&v, &holed, resolution)).unwrap();
    assert_eq!(parallel, serial);
    assert!(parallel.holes >= 1);
}

#[test]
fn degenerate_input_gives_typed_errors() {
    let (v, t) = cube();
    let res = VoxelResolution::Size(0.1);
    assert_eq!(voxelize(&v, &[], res).unwrap_err(), MeshError::EmptySurface { vertices: 8, triangles: 0 });
    let mut bad = t.clone();
    bad[4][2] = 8;
    assert_eq!(
        voxelize(&v, &bad, res).unwrap_err(),
        MeshError::TriangleIndexOutOfRange { triangle: 4, index: 8, num_vertices: 8 }
    );
    let mut nan = v.clone();
    nan[6].z = f64::NAN;
    assert!(matches!(voxelize(&nan, &t, res), Err(MeshError::NonFiniteCoordinate { vertex: 6, .. })));
    let mut inf = v.clone();
    inf[1].x = f64::INFINITY;
    assert!(matches!(voxelize(&inf, &t, res), Err(MeshError::NonFiniteCoordinate { vertex: 1, .. })));
    // A flat square (both sides) has a zero-height bounding box.
    let flat = [[0, 1, 3], [0, 3, 2], [0, 3, 1], [0, 2, 3]];
    let err = voxelize(&v, &flat, res).unwrap_err();
    assert_eq!(err, MeshError::DegenerateBoundingBox { min: [0.0; 3], max: [1.0, 1.0, 0.0] });
    assert!(err.to_string().contains("zero or non-finite size"), "{err}");
    let huge = [Vector3::repeat(-1e308), Vector3::new(1e308, 0.0, 0.0), Vector3::new(0.0, 1e308, 1e308)];
    assert!(matches!(voxelize(&huge, &[[0, 1, 2]], res), Err(MeshError::DegenerateBoundingBox { .. })));
    for resolution in [
        VoxelResolution::Size(0.0),
        VoxelResolution::Size(-1.0),
        VoxelResolution::Size(f64::NAN),
        VoxelResolution::Size(f64::INFINITY),
        VoxelResolution::AlongLongest(0),
    ] {
        let err = voxelize(&v, &t, resolution).unwrap_err();
        assert!(matches!(err, MeshError::InvalidResolution { .. }), "{resolution:?}");
        assert!(err.to_string().contains("invalid voxel resolution"), "{err}");
    }
    // 1292³ voxels is just over 2³¹. `.err()`: a grid this large must not be printed.
    for resolution in [VoxelResolution::Size(1.0 / 1290.0), VoxelResolution::AlongLongest(usize::MAX)] {
        let err = voxelize(&v, &t, resolution).err();
        assert!(matches!(err, Some(MeshError::TooManyVoxels { limit: MAX_VOXELS, .. })), "{err:?}");
    }
    let err = voxelize(&v, &t, VoxelResolution::Size(f64::MIN_POSITIVE)).err();
    assert!(matches!(err, Some(MeshError::TooManyVoxels { requested, .. }) if requested.is_infinite()), "{err:?}");
    // A closed cube scaled by 1e300 (or 1e-300): each voxel's volume overflows (underflows).
    for (scale, which) in [(1e300, "too large"), (1e-300, "too small")] {
        let scaled: Vec<Vector3<f64>> = v.iter().map(|p| p * scale).collect();
        match voxelize(&scaled, &t, VoxelResolution::AlongLongest(10)) {
            Err(MeshError::InvalidGrid { reason }) => assert!(reason.contains(which), "{scale}: {reason}"),
            other => panic!("{scale}: {:?}", other.map(|x| x.voxel_volume)),
        }
    }
    // One tilted triangle: capping it closes nothing.
    let sheet = [Vector3::zeros(), Vector3::new(1.0, 0.0, 0.5), Vector3::new(0.0, 1.0, 0.7)];
    let err = voxelize(&sheet, &[[0, 1, 2]], res).unwrap_err();
    assert!(matches!(err, MeshError::NoEnclosedVolume { .. }), "{err:?}");
    // Degenerate triangles are dropped, not fatal.
    let mut with_slivers = t.clone();
    with_slivers.extend([[0, 0, 1], [2, 5, 2]]);
    assert_eq!(voxelize(&v, &with_slivers, res).unwrap().grid.count_occupied(), 1000);
    let mut only_degenerate = v.clone();
    only_degenerate.push(v[0]);
    let err = voxelize(&only_degenerate, &[[0, 8, 1], [3, 7, 7]], res).unwrap_err();
    assert!(matches!(err, MeshError::NoEnclosedVolume { volume } if volume == 0.0), "{err:?}");
}

#[test]
fn exact_orientation_breaks_near_ties() {
    // Points on a line far from the origin: the naive determinant has the wrong sign or 0.
    let a = [0.5, 0.5];
    let b = [12.0, 12.0];
    let c = [24.0, 24.0];
    assert_eq!(orient2d(a, b, c), 0.0);
    // One ulp off the line y = x; the naive determinant rounds to 0 here.
    let left = [0.5, 0.5 + f64::EPSILON / 2.0];
    let right = [0.5 + f64::EPSILON / 2.0, 0.5];
    assert_eq!((left[0] - c[0]) * (b[1] - c[1]) - (left[1] - c[1]) * (b[0] - c[0]), 0.0);
    assert!(orient2d(left, b, c) > 0.0);
    assert!(orient2d(right, b, c) < 0.0);
    assert!(orient2d(b, c, left) > 0.0 && orient2d(c, left, b) > 0.0);
    // On an edge the perturbation puts the point on exactly one side.
    assert_eq!(side([0.0, 0.0], [1.0, 1.0], [0.5, 0.5]), -side([1.0, 1.0], [0.0, 0.0], [0.5, 0.5]));
    assert_eq!(side([0.0, 0.0], [0.0, 0.0], [0.5, 0.5]), 0);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]
    /// Noisy (self-intersecting) spheres with holes: every centre agrees with the
    /// brute-force generalized winding number.
    #[test]
    fn matches_brute_force_on_noisy_holed_spheres(
        noise in proptest::collection::vec(-0.35f64..0.35, 42 * 3),
        removed in proptest::collection::btree_set(0usize..80, 0..4),
        n in 6usize..14,
    ) {
        let (mut v, t) = icosphere(1);
        for (p, d) in v.iter_mut().zip(noise.chunks_exact(3)) {
            *p += Vector3::new(d[0], d[1], d[2]);
        }
        let holed: Vec<_> = t.iter().enumerate().filter(|(m, _)| !removed.contains(m)).map(|(_, t)| *t).collect();
        let vox = voxelize(&v, &holed, VoxelResolution::AlongLongest(n)).unwrap();
        prop_assert_eq!(vox.reoriented_triangles, 0);
        let g = &vox.grid;
        for i in 0..g.dims[0] {
            for j in 0..g.dims[1] {
                for k in 0..g.dims[2] {
                    let p = g.origin + Vector3::new(i as f64 + 0.5, j as f64 + 0.5, k as f64 + 0.5) * g.voxel_size;
                    let w = winding_number(&v, &holed, &p);
                    if (w.abs() - 0.5).abs() > 1e-9 {
                        prop_assert_eq!(g.get(i, j, k), w.abs() > 0.5, "voxel ({}, {}, {}), w = {}", i, j, k, w);
                    }
                }
            }
        }
    }
}
