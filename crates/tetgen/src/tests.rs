use super::*;
use crate::process::{tetgen_here, TETGEN_LOCK};
use std::path::PathBuf;
use std::sync::PoisonError;
use std::time::Instant;

const DATA: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../data/meshes");

/// A file of the repository's `data/meshes`; a checkout without it fails rather than passing untested.
fn data_file(name: &str) -> PathBuf {
    let path = PathBuf::from(DATA).join(name);
    assert!(path.exists(), "test data missing: {}", path.display());
    path
}

/// An STL file's vertices (welded by exact position) and triangles.
fn read_stl(path: &PathBuf) -> (Vec<Vector3<f64>>, Vec<[usize; 3]>) {
    let stl = tetfem_io::read_stl(path).unwrap();
    (stl.vertices, stl.triangles)
}

/// The surface of the cube `origin + [0, size]³`, two outward triangles per face.
fn cube(origin: [f64; 3], size: f64) -> (Vec<Vector3<f64>>, Vec<[usize; 3]>) {
    let o = Vector3::from(origin);
    let vertices =
        (0..8).map(|i| o + Vector3::new((i & 1) as f64, ((i >> 1) & 1) as f64, (i >> 2) as f64) * size).collect();
    let quads = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]];
    let triangles = quads.iter().flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]]).collect();
    (vertices, triangles)
}

fn union(
    (mut v, mut t): (Vec<Vector3<f64>>, Vec<[usize; 3]>),
    (v2, t2): (Vec<Vector3<f64>>, Vec<[usize; 3]>),
) -> (Vec<Vector3<f64>>, Vec<[usize; 3]>) {
    let n = v.len();
    v.extend(v2);
    t.extend(t2.iter().map(|f| f.map(|i| i + n)));
    (v, t)
}

fn options(switches: &str) -> TetgenOptions {
    TetgenOptions::parse_switches(switches).unwrap()
}

fn invalid_surface(result: Result<TetMesh, MeshError>) -> String {
    match result {
        Err(e @ MeshError::InvalidSurface { .. }) => {
            let message = e.to_string();
            assert!(message.contains("voxels"), "{message}");
            message
        }
        other => panic!("expected InvalidSurface, got {other:?}"),
    }
}

#[test]
fn parses_switches_users_know() {
    let q_a = |s: &str| {
        let o = options(s);
        (o.quality, o.max_volume)
    };
    assert_eq!(q_a("pq1.414a0.1"), (Some(1.414), Some(0.1)));
    assert_eq!(q_a("pq1.2"), (Some(1.2), None));
    assert_eq!(q_a("pa0.5"), (None, Some(0.5)));
    assert_eq!(q_a("p"), (None, None));
    assert_eq!(q_a(""), (None, None));
    assert_eq!(q_a("-pq"), (Some(2.0), None));
    assert_eq!(q_a(" pq1.414Q "), (Some(1.414), None));
    assert_eq!(q_a("a1e-3q1.5"), (Some(1.5), Some(1e-3)));
    assert_eq!(q_a("pqa2.5E+2"), (Some(2.0), Some(250.0)));
    assert_eq!(TetgenOptions::default(), options("p"));
}

#[test]
fn rejects_bad_switches_clearly() {
    let reason = |s: &str| match TetgenOptions::parse_switches(s) {
        Err(MeshError::InvalidTetgenOptions { reason }) => reason,
        other => panic!("{s}: {other:?}"),
    };
    let unknown = reason("pq1.414Y");
    assert!(unknown.contains("`Y`") && unknown.contains("q[ratio]") && unknown.contains("a<volume>"), "{unknown}");
    assert!(reason("pq1.4.2").contains("not a number"));
    assert!(reason("pa").contains("needs a maximum tet volume"));
    assert!(reason("pa-1").contains("needs a maximum tet volume"));
    assert!(reason("pq1.2/20").contains("dihedral"));
    assert!(reason("pq1.2q1.4").contains("twice"));
    assert!(reason("pq1.0").contains("between 1.1"));
    assert!(reason("pa0").contains("positive"));
    assert!(reason("pq1.414é").contains("`é`"));
    // The fields are public: tetrahedralize checks them too.
    let (v, t) = cube([0.0; 3], 1.0);
    for bad in [
        TetgenOptions { quality: Some(f64::NAN), max_volume: None },
        TetgenOptions { quality: Some(0.5), max_volume: None },
        TetgenOptions { quality: None, max_volume: Some(-1.0) },
        TetgenOptions { quality: None, max_volume: Some(f64::INFINITY) },
    ] {
        assert!(matches!(tetrahedralize(&v, &t, &bad), Err(MeshError::InvalidTetgenOptions { .. })), "{bad:?}");
    }
}

#[test]
fn unit_cube_has_volume_one() {
    let (v, t) = cube([0.0; 3], 1.0);
    let mesh = tetrahedralize(&v, &t, &options("pq1.414")).unwrap();
    assert!((mesh.total_volume() - 1.0).abs() < 1e-12, "{}", mesh.total_volume());
    let (lo, hi) = mesh.bounding_box();
    assert_eq!((lo, hi), (Vector3::zeros(), Vector3::repeat(1.0)));
    assert!(mesh.boundary_faces().len() >= 12);

    let fine = tetrahedralize(&v, &t, &options("pa0.01")).unwrap();
    assert!(fine.num_tets() > 100, "{}", fine.num_tets());
    assert!((fine.total_volume() - 1.0).abs() < 1e-12, "{}", fine.total_volume());
    let q = fine.quality();
    assert!(q.max_volume <= 0.01 * (1.0 + 1e-12), "{q:?}");
}

/// Circumradius over shortest edge of tet `t`.
fn radius_edge_ratio(mesh: &TetMesh, t: usize) -> f64 {
    let [a, b, c, d] = mesh.tets()[t].map(|i| mesh.vertices()[i]);
    let (u, v, w) = (b - a, c - a, d - a);
    let centre = (v.cross(&w) * u.norm_squared() + w.cross(&u) * v.norm_squared() + u.cross(&v) * w.norm_squared())
        / (2.0 * u.dot(&v.cross(&w)));
    let shortest = [u, v, w, c - b, d - b, d - c].iter().map(|e| e.norm()).fold(f64::INFINITY, f64::min);
    centre.norm() / shortest
}

#[test]
fn quality_bound_shapes_the_tets() {
    let (v, t) = cube([0.0; 3], 1.0);
    let loose = tetrahedralize(&v, &t, &options("pq2a0.001")).unwrap();
    let tight = tetrahedralize(&v, &t, &options("pq1.2a0.001")).unwrap();
    for (mesh, bound) in [(&loose, 2.0), (&tight, 1.2)] {
        let worst = (0..mesh.num_tets()).map(|t| radius_edge_ratio(mesh, t)).fold(0.0, f64::max);
        let q = mesh.quality();
        eprintln!("q{bound}: {} tets, worst radius-edge {worst:.3}, {q:?}", mesh.num_tets());
        assert!(worst <= bound * (1.0 + 1e-9), "q{bound}: radius-edge ratio {worst}");
        assert!(q.min_dihedral_deg > 5.0, "q{bound}: {q:?}");
        assert!((mesh.total_volume() - 1.0).abs() < 1e-12);
    }
    assert!(tight.num_tets() > loose.num_tets());
}

#[test]
fn scale_and_position_do_not_matter() {
    // Within the volumes tetfem computes with (MIN_TET_VOLUME to MAX_TET_VOLUME): at
    // 1e±80 a tet of a hundredth of the cube is 1e±240.
    for (origin, size) in [([0.0; 3], 1e-80), ([0.0; 3], 1e80), ([1e6, -2e6, 3e6], 1.0), ([-7.5, 0.25, 3.0], 3.0)] {
        let (v, t) = cube(origin, size);
        let volume = size * size * size;
        let switches = TetgenOptions { quality: Some(1.414), max_volume: Some(0.01 * volume) };
        let mesh = tetrahedralize(&v, &t, &switches).unwrap();
        assert!((mesh.total_volume() / volume - 1.0).abs() < 1e-9, "{size}: {}", mesh.total_volume());
        assert!(mesh.num_tets() > 100, "{size}: {}", mesh.num_tets());
        assert!(mesh.quality().max_volume <= 0.01 * volume * (1.0 + 1e-9));
        // The surface's vertices come back exactly.
        for p in &v {
            assert!(mesh.vertices().contains(p), "{size}: {p:?} lost");
        }
    }
}

#[test]
fn volumes_beyond_what_tetfem_computes_with_are_refused() {
    // TetGen meshes a cube of 1e100 as well as any, but its tets' volumes (up to 1e298)
    // would overflow the energies that use them, and 1e-100's (1e-303) underflow.
    for size in [1e-100, 1e100] {
        let (v, t) = cube([0.0; 3], size);
        let volume = size * size * size;
        let switches = TetgenOptions { quality: Some(1.414), max_volume: Some(0.01 * volume) };
        let err = tetrahedralize(&v, &t, &switches).unwrap_err();
        assert!(
            matches!(err, MeshError::VolumeOutOfRange { .. } | MeshError::ScaleOutOfRange { .. }),
            "{size}: {err:?}"
        );
    }
}

#[test]
fn max_volume_limits() {
    let (v, t) = cube([0.0; 3], 1.0);
    // A bound of the whole volume or more splits nothing beyond the quality refinement.
    let plain = tetrahedralize(&v, &t, &options("pq1.414")).unwrap();
    let loose = tetrahedralize(&v, &t, &options("pq1.414a5")).unwrap();
    assert_eq!(plain, loose);
    let too_many = tetrahedralize(&v, &t, &options("pa1e-9")).unwrap_err();
    assert!(matches!(too_many, MeshError::InvalidTetgenOptions { .. }), "{too_many:?}");
    assert!(too_many.to_string().contains("1e8"), "{too_many}");
}

#[test]
fn welds_vertices_and_ignores_unused_ones() {
    let (mut v, mut t) = cube([0.0; 3], 1.0);
    // Vertex 7 again, used by some triangles; a stray vertex far away.
    v.push(v[7]);
    v.push(Vector3::new(50.0, 50.0, 50.0));
    for f in t.iter_mut().take(4) {
        for i in f.iter_mut().filter(|i| **i == 7) {
            *i = 8;
        }
    }
    let mesh = tetrahedralize(&v, &t, &options("pq1.414")).unwrap();
    assert!((mesh.total_volume() - 1.0).abs() < 1e-12);
    assert_eq!(mesh.bounding_box().1, Vector3::repeat(1.0));
    // Inward-facing triangles are as good.
    let (v, mut t) = cube([0.0; 3], 1.0);
    t.iter_mut().for_each(|f| f.swap(0, 1));
    assert!((tetrahedralize(&v, &t, &options("pq1.414")).unwrap().total_volume() - 1.0).abs() < 1e-12);
}

#[test]
fn open_cube_is_an_error_not_a_crash() {
    let (v, mut t) = cube([0.0; 3], 1.0);
    t.pop();
    let message = invalid_surface(tetrahedralize(&v, &t, &options("pq1.414")));
    assert!(message.contains("the surface is open: 3 edges"), "{message}");
}

#[test]
fn overlapping_cubes_are_an_error_not_a_crash() {
    let (v, t) = union(cube([0.0; 3], 1.0), cube([0.5; 3], 1.0));
    let message = invalid_surface(tetrahedralize(&v, &t, &options("pq1.414")));
    assert!(message.contains("intersects itself"), "{message}");
    // Cubes touching face to face meet outside shared edges, too.
    let (v, t) = union(cube([0.0; 3], 1.0), cube([1.0, 0.25, 0.25], 1.0));
    assert!(invalid_surface(tetrahedralize(&v, &t, &options("p"))).contains("intersects itself"));
    // A cube inside a cube does not, and is meshed solid; disjoint cubes give two blocks.
    let (v, t) = union(cube([0.0; 3], 1.0), cube([0.25; 3], 0.5));
    assert!((tetrahedralize(&v, &t, &options("p")).unwrap().total_volume() - 1.0).abs() < 1e-12);
    let (v, t) = union(cube([0.0; 3], 1.0), cube([3.0, 0.0, 0.0], 1.0));
    let mesh = tetrahedralize(&v, &t, &options("p")).unwrap();
    assert!((mesh.total_volume() - 2.0).abs() < 1e-12);
    assert_eq!(mesh.components().count, 2);
}

#[test]
fn other_bad_surfaces_are_errors_not_crashes() {
    let cube1 = || cube([0.0; 3], 1.0);
    let check = |(v, t): (Vec<Vector3<f64>>, Vec<[usize; 3]>), what: &str| {
        let message = invalid_surface(tetrahedralize(&v, &t, &options("pq1.414")));
        assert!(message.contains(what), "{what}: {message}");
    };
    // TetGen itself aborts the process on an infinite coordinate and loops forever on a NaN.
    for bad in [f64::INFINITY, f64::NAN] {
        let (mut v, t) = cube1();
        v[3].y = bad;
        check((v, t), "vertex 3 has a non-finite coordinate");
    }
    let (v, mut t) = cube1();
    t[5].swap(0, 1);
    check((v, t), "inconsistently oriented");
    let (v, mut t) = cube1();
    t.push(t[0]);
    check((v, t), "not manifold");
    let (v, mut t) = cube1();
    t[0] = [0, 0, 1];
    check((v, t), "uses vertex 0 twice");
    let (v, t) = cube1();
    check((v[..4].to_vec(), t[..2].to_vec()), "only 2 triangles");
    // Two cubes sharing an edge: four triangles at that edge.
    let (v, t) = union(cube1(), cube([1.0, 1.0, 0.0], 1.0));
    let soup: Vec<[Vector3<f64>; 3]> = t.iter().map(|f| f.map(|i| v[i])).collect();
    check(TriangleSurface::from_soup(&soup).into_parts(), "not manifold");
    // A pillow (a triangle and its reverse) beside a cube: every edge used twice, opposite ways.
    let (mut v, mut t) = cube1();
    v.extend([Vector3::new(3.0, 0.0, 0.0), Vector3::new(4.0, 0.0, 0.0), Vector3::new(3.0, 1.0, 0.0)]);
    t.extend([[8, 9, 10], [8, 10, 9]]);
    check((v, t), "intersects itself");
    // A zero-area triangle filling the T-junction of an edge split on one side only: edge 0–1 of
    // face z = 0 (triangle 1) against face y = 0 (triangles 4 and 5) split at its midpoint 8.
    let (mut v, mut t) = cube1();
    v.push(Vector3::new(0.5, 0.0, 0.0));
    t[4] = [0, 8, 5];
    t.extend([[8, 1, 5], [0, 1, 8]]);
    check((v, t), "triangle 13 is degenerate");
    assert!(matches!(tetrahedralize(&[], &[], &options("p")), Err(MeshError::EmptySurface { .. })));
    let (v, mut t) = cube1();
    t[2][2] = 99;
    assert!(matches!(
        tetrahedralize(&v, &t, &options("p")),
        Err(MeshError::TriangleIndexOutOfRange { triangle: 2, index: 99, .. })
    ));
}

/// A UV sphere of radius 1 with `n` rings of `2n` vertices, squashed along z by `flatten`.
fn flat_sphere(n: usize, flatten: f64) -> (Vec<Vector3<f64>>, Vec<[usize; 3]>) {
    let m = 2 * n;
    let mut v = vec![Vector3::new(0.0, 0.0, 1.0)];
    for i in 1..n {
        let th = std::f64::consts::PI * i as f64 / n as f64;
        for j in 0..m {
            let ph = 2.0 * std::f64::consts::PI * j as f64 / m as f64;
            v.push(Vector3::new(th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos()));
        }
    }
    v.push(Vector3::new(0.0, 0.0, -1.0));
    let last = v.len() - 1;
    let idx = |i: usize, j: usize| 1 + (i - 1) * m + (j % m);
    let mut t = Vec::new();
    for j in 0..m {
        t.push([0, idx(1, j), idx(1, j + 1)]);
        t.push([last, idx(n - 1, j + 1), idx(n - 1, j)]);
    }
    for i in 1..n - 1 {
        for j in 0..m {
            t.push([idx(i, j), idx(i + 1, j), idx(i + 1, j + 1)]);
            t.push([idx(i, j), idx(i + 1, j + 1), idx(i, j + 1)]);
        }
    }
    for p in &mut v {
        p.z *= flatten;
    }
    (v, t)
}

#[test]
fn tetgen_crashes_do_not_take_the_process_along() {
    // Thin disks (thickness near TetGen's 1e-8 tolerance) pass every check, yet TetGen, run in this
    // process, fails an assert on the first (SIGABRT) and segfaults on the second.
    let cases = [
        (11, 7.328249188813121e-9, Some(1.7972739243001112), Some(0.0024483520868523027)),
        (14, 6.884401323048574e-9, Some(1.298958341062428), None),
    ];
    for (n, flatten, quality, max_volume) in cases {
        let (v, t) = flat_sphere(n, flatten);
        match tetrahedralize(&v, &t, &TetgenOptions { quality, max_volume }) {
            // Floating-point details of other platforms may let TetGen through.
            Ok(mesh) => eprintln!("n {n}: TetGen did not crash here ({} tets)", mesh.num_tets()),
            Err(e) => {
                let message = e.to_string();
                assert!(matches!(e, MeshError::TetgenFailed { .. }), "{e:?}");
                assert!(message.contains("crashed") && message.contains("voxels"), "{message}");
                eprintln!("n {n}: {message}");
            }
        }
    }
    // And the process goes on meshing.
    let (v, t) = cube([0.0; 3], 1.0);
    assert!((tetrahedralize(&v, &t, &options("pq1.414")).unwrap().total_volume() - 1.0).abs() < 1e-12);
}

#[test]
fn concurrent_calls_wait_for_each_other() {
    let (v, t) = cube([0.0; 3], 1.0);
    let expected = tetrahedralize(&v, &t, &options("pq1.2a0.002")).unwrap();
    std::thread::scope(|s| {
        let handles: Vec<_> =
            (0..4).map(|_| s.spawn(|| tetrahedralize(&v, &t, &options("pq1.2a0.002")).unwrap())).collect();
        for h in handles {
            assert_eq!(h.join().unwrap(), expected);
        }
    });
}

#[test]
fn spot_matches_tetgen_itself() {
    let path = data_file("stl/spot.stl");
    let (v, t) = read_stl(&path);
    assert_eq!(t.len(), 5856);
    let volume = tetfem_mesh::enclosed_volume(&v, &t);
    assert!((volume - 141.67079).abs() < 1e-4, "{volume}");
    let mesh = tetrahedralize(&v, &t, &options("pq1.414")).unwrap();
    let rel = (mesh.total_volume() - 141.67079).abs() / 141.67079;
    assert!(rel < 1e-3, "volume {} ({rel:e} off)", mesh.total_volume());
    // TetGen 1.5.0's own `tetgen -pq1.414` made 18670 nodes and 78503 tets; tritet's TetGen is a
    // modified 1.5, so the counts differ a little.
    let (nodes, tets) = (mesh.num_vertices(), mesh.num_tets());
    eprintln!("spot pq1.414: {nodes} nodes, {tets} tets, volume {}", mesh.total_volume());
    assert!((nodes as f64 / 18670.0 - 1.0).abs() < 0.1, "{nodes} nodes");
    assert!((tets as f64 / 78503.0 - 1.0).abs() < 0.1, "{tets} tets");
    assert_eq!(mesh.components().count, 1);
}

#[test]
fn bunny_is_closed_and_clean_so_tetgen_meshes_it() {
    // The data README says TetGen 1.5's own program aborts on bunny.stl; welded by exact position
    // it is a closed, manifold, consistently oriented surface without self-intersections, and
    // tritet's TetGen meshes it.
    let path = data_file("stl/bunny.stl");
    let (v, t) = read_stl(&path);
    assert_eq!(t.len(), 13828);
    let volume = tetfem_mesh::enclosed_volume(&v, &t);
    assert!((volume / 72404.824 - 1.0).abs() < 1e-6, "{volume}");
    let mesh = tetrahedralize(&v, &t, &options("pq1.414")).unwrap();
    // TetGen merges points and facets closer than its tolerance, which moves the surface a little.
    assert!((mesh.total_volume() / volume - 1.0).abs() < 1e-6, "{} vs {volume}", mesh.total_volume());
    eprintln!("bunny pq1.414: {} nodes, {} tets", mesh.num_vertices(), mesh.num_tets());
    // Holed (one triangle gone) it is an error, not a crash.
    let message = invalid_surface(tetrahedralize(&v, &t[1..], &options("pq1.414")));
    assert!(message.contains("open"), "{message}");
}

#[test]
#[ignore = "timing report: run in release with --ignored --nocapture"]
fn timing_report() {
    let spot = data_file("stl/spot.stl");
    let (v, t) = read_stl(&spot);
    let bunny = data_file("stl/bunny.stl");
    let (bv, bt) = read_stl(&bunny);
    for (name, v, t) in [("spot", &v, &t), ("bunny", &bv, &bt)] {
        let start = Instant::now();
        let surface = weld(v, t).unwrap();
        surface.check_closed_consistent().unwrap();
        surface.check_simple().unwrap();
        eprintln!("{name}: surface checks of {} triangles in {:.1} ms", t.len(), 1e3 * start.elapsed().as_secs_f64());
        // TetGen alone, in this process: what the checks and the child process add.
        let _guard = TETGEN_LOCK.lock().unwrap_or_else(PoisonError::into_inner);
        let start = Instant::now();
        let (_, tets) = tetgen_here(surface.vertices(), surface.triangles(), Some(1.414), None).unwrap();
        eprintln!("{name} -pq1.414 in process: {} tets in {:.3} s", tets.len(), start.elapsed().as_secs_f64());
    }
    for (name, v, t, switches) in [
        ("spot", &v, &t, "pq1.414"),
        ("spot", &v, &t, "pq1.414a0.01"),
        ("spot", &v, &t, "pq1.414a0.001"),
        ("bunny", &bv, &bt, "pq1.414"),
        ("bunny", &bv, &bt, "pq1.414a1"),
    ] {
        let start = Instant::now();
        let mesh = tetrahedralize(v, t, &options(switches)).unwrap();
        eprintln!(
            "{name} -{switches}: {} nodes, {} tets in {:.3} s",
            mesh.num_vertices(),
            mesh.num_tets(),
            start.elapsed().as_secs_f64()
        );
    }
}
