//! Checks against files written by the real tools, in `data/meshes` (see its README).

use std::path::{Path, PathBuf};
use std::time::Instant;
use tetfem_io::{
    parse_gmsh, parse_medit, parse_tetgen, parse_voxel_file, parse_vtu, read_gmsh, read_medit, read_stl, read_tetgen,
    read_tetgen_base, read_tetgen_faces, read_voxel_file, write_course_stl, write_gmsh41, write_medit,
    write_stl_binary, write_tetgen_ele, write_tetgen_node, write_voxel_file, write_vtu_with, TaggedMesh, VtuArray,
    VtuEncoding, VtuMesh,
};
use tetfem_mesh::{enclosed_volume, voxelize, Vector3, VoxelResolution};

/// The repository's `data/meshes`; a checkout without it fails rather than passing untested.
fn data_dir() -> PathBuf {
    let dir = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../data/meshes"));
    assert!(dir.is_dir(), "test data missing: {}", dir.display());
    dir
}

fn assert_rel(actual: f64, expected: f64, tol: f64, what: &str) {
    assert!(((actual - expected) / expected).abs() < tol, "{what}: {actual} vs {expected}");
}

#[test]
fn tetgen_meshes_have_the_documented_size_and_volume() {
    let dir = data_dir();
    for (name, nodes, tets, volume) in
        [("spot.1", 18670, 78503, 141.67081), ("frame.1", 208, 336, 3136.0), ("rect_hole.1", 342, 1020, 1.2878553)]
    {
        let base = dir.join("tetgen").join(name);
        let m = read_tetgen_base(&base).unwrap();
        assert_eq!(m.first_index, 1, "{name}");
        assert_eq!(m.mesh.num_vertices(), nodes, "{name}");
        assert_eq!(m.mesh.num_tets(), tets, "{name}");
        assert_eq!(m.report.reoriented, 0, "{name}: TetGen writes positively oriented tets");
        assert!(m.report.unreferenced.is_empty(), "{name}");
        assert_eq!(m.node_markers, None);
        assert_rel(m.mesh.total_volume(), volume, 1e-4, name);
    }
}

#[test]
fn tetgen_face_files_list_the_boundary_with_markers() {
    let dir = data_dir();
    for (name, count) in [("frame.1", 432), ("rect_hole.1", 614), ("spot.1", 23720)] {
        let base = dir.join("tetgen").join(name);
        let m = read_tetgen_base(&base).unwrap();
        let faces = m.faces.as_ref().unwrap();
        assert_eq!(faces.len(), count, "{name}");
        // The headers say `<count> 1`, and `tetgen -p` marks every boundary face 1.
        assert!(faces.iter().all(|&(_, marker)| marker == 1), "{name}");
        let sorted = |faces: &mut dyn Iterator<Item = [usize; 3]>| {
            let mut triples: Vec<[usize; 3]> = faces
                .map(|mut f| {
                    f.sort_unstable();
                    f
                })
                .collect();
            triples.sort_unstable();
            triples
        };
        let boundary = sorted(&mut m.mesh.boundary_faces().into_iter());
        assert_eq!(sorted(&mut faces.iter().map(|&(f, _)| f)), boundary, "{name}");
        let mut path = base.into_os_string();
        path.push(".face");
        assert_eq!(&read_tetgen_faces(&path, m.first_index).unwrap(), faces, "{name}");
    }
}

#[test]
fn vtu_round_trip_of_a_real_mesh_is_bitwise_exact() {
    let dir = data_dir();
    let m = read_tetgen_base(dir.join("tetgen/spot.1")).unwrap();
    let mut vtu = VtuMesh::from_tet_mesh(&m.mesh);
    let heights: Vec<f64> = m.mesh.vertices().iter().map(|p| p.z / 3.0).collect();
    vtu.point_data.push(VtuArray::float64("height", 1, heights));
    let volumes: Vec<f64> = (0..m.mesh.num_tets()).map(|t| m.mesh.tet_volume(t)).collect();
    vtu.cell_data.push(VtuArray::float64("volume", 1, volumes));
    let bits = |v: &VtuMesh| -> Vec<u64> {
        let data = v.point_data.iter().chain(&v.cell_data).flat_map(|a| &a.values);
        v.points.iter().flatten().chain(data).map(|x| x.to_bits()).collect()
    };
    for encoding in [VtuEncoding::Ascii, VtuEncoding::Binary] {
        let mut out = Vec::new();
        write_vtu_with(&mut out, &vtu, encoding).unwrap();
        let back = parse_vtu(std::str::from_utf8(&out).unwrap(), "spot.vtu".as_ref()).unwrap();
        assert_eq!(back.tets, vtu.tets, "{encoding:?}");
        assert_eq!(bits(&back), bits(&vtu), "{encoding:?}");
    }
}

#[test]
fn tetgen_round_trip_of_a_real_mesh_is_bitwise_exact() {
    let dir = data_dir();
    let dir = dir.join("tetgen");
    let m = read_tetgen(dir.join("spot.1.node"), dir.join("spot.1.ele")).unwrap();
    let (mut node, mut ele) = (Vec::new(), Vec::new());
    write_tetgen_node(&mut node, m.mesh.vertices()).unwrap();
    write_tetgen_ele(&mut ele, m.mesh.tets()).unwrap();
    let back = parse_tetgen(
        std::str::from_utf8(&node).unwrap(),
        "spot.node".as_ref(),
        std::str::from_utf8(&ele).unwrap(),
        "spot.ele".as_ref(),
    )
    .unwrap();
    assert_eq!(back.mesh.tets(), m.mesh.tets());
    for (a, b) in back.mesh.vertices().iter().zip(m.mesh.vertices()) {
        assert_eq!(a.map(f64::to_bits), b.map(f64::to_bits));
    }
}

#[test]
fn stl_files_read_with_the_documented_facets_and_volume() {
    let dir = data_dir();
    for (name, triangles, volume) in [
        ("bunny.stl", 13828, 72404.824),
        ("spot.stl", 5856, 141.67079),
        ("frame.stl", 96, 3136.0),
        ("rect_hole.stl", 144, 1.2878553),
        ("cube.stl", 12, 42031452.0),
    ] {
        let stl = read_stl(dir.join("stl").join(name)).unwrap();
        assert_eq!(stl.triangles.len(), triangles, "{name}");
        assert_rel(enclosed_volume(&stl.vertices, &stl.triangles), volume, 1e-5, name);
        // Welded, a closed triangle surface has 3 F / 2 edges; Euler V − E + F = 2 − 2 g.
        let euler = stl.vertices.len() as i64 - 3 * triangles as i64 / 2 + triangles as i64;
        assert!(euler <= 2 && euler % 2 == 0, "{name}: V − E + F = {euler}");
    }
}

#[test]
fn boundary_and_course_stl_of_a_real_mesh_read_back() {
    let dir = data_dir();
    let m = read_tetgen_base(dir.join("tetgen/frame.1")).unwrap();
    let faces = m.mesh.boundary_faces();
    let mut out = Vec::new();
    write_stl_binary(&mut out, m.mesh.vertices(), &faces).unwrap();
    let stl = tetfem_io::parse_stl(&out, "frame.stl".as_ref()).unwrap();
    assert_eq!(stl.triangles.len(), faces.len());
    assert_rel(enclosed_volume(&stl.vertices, &stl.triangles), 3136.0, 1e-6, "boundary of frame.1");
    let mut out = Vec::new();
    write_course_stl(&mut out, m.mesh.tets(), m.mesh.vertices()).unwrap();
    let soup = tetfem_io::parse_stl(&out, "frame_tets.stl".as_ref()).unwrap();
    assert_eq!(soup.triangles.len(), 4 * m.mesh.num_tets());
    // Every tet's facets face outward, so the soup encloses the total volume (up to %f rounding).
    assert_rel(enclosed_volume(&soup.vertices, &soup.triangles), 3136.0, 1e-4, "course STL of frame.1");
}

#[test]
fn voxel_files_read_and_round_trip() {
    let dir = data_dir();
    for (name, origin, dx, dims, occupied) in [
        ("bunny_voxel_info.txt", [-96.689, -60.799, 30.987], 2.0, [80, 63, 80], 94295),
        ("spot_voxel_info.txt", [-2.86992, -5.04502, -5.125], 0.125, [46, 81, 83], 72574),
    ] {
        let path = dir.join("voxels").join(name);
        let grid = read_voxel_file(&path).unwrap();
        assert_eq!(grid.dims, dims, "{name}");
        assert_eq!(grid.origin, Vector3::from(origin), "{name}");
        assert_eq!(grid.voxel_size, dx, "{name}");
        assert_eq!(grid.count_occupied(), occupied, "{name}");
        let mut out = Vec::new();
        write_voxel_file(&mut out, &grid).unwrap();
        // The reference voxelizer's files are exactly what the writer produces.
        assert_eq!(out, std::fs::read(&path).unwrap(), "{name}");
        let back = parse_voxel_file(std::str::from_utf8(&out).unwrap(), name.as_ref()).unwrap();
        assert_eq!(back.count_occupied(), occupied, "{name}");
        assert_eq!(back, grid, "{name}");
    }
}

/// For each vertex of `a`, the one vertex of `b` within `tol` of it (in every coordinate),
/// found without relying on either numbering.
fn match_vertices(a: &TaggedMesh, b: &TaggedMesh, tol: f64) -> Vec<usize> {
    let (pa, pb) = (a.mesh.vertices(), b.mesh.vertices());
    assert_eq!(pa.len(), pb.len());
    let matches: Vec<usize> = pa
        .iter()
        .map(|p| {
            let near: Vec<usize> = (0..pb.len()).filter(|&j| (p - pb[j]).amax() <= tol).collect();
            assert_eq!(near.len(), 1, "{p:?} matches {near:?}");
            near[0]
        })
        .collect();
    let mut sorted = matches.clone();
    sorted.sort_unstable();
    sorted.dedup();
    assert_eq!(sorted.len(), pa.len(), "the matching is one to one");
    matches
}

/// The tets of `m` as sorted vertex sets, renumbered by `map`, in sorted order.
fn tet_sets(m: &TaggedMesh, map: &[usize]) -> Vec<[usize; 4]> {
    let mut tets: Vec<[usize; 4]> = m
        .mesh
        .tets()
        .iter()
        .map(|t| {
            let mut t = t.map(|v| map[v]);
            t.sort_unstable();
            t
        })
        .collect();
    tets.sort_unstable();
    tets
}

fn sorted_triangles(faces: impl Iterator<Item = [usize; 3]>) -> Vec<[usize; 3]> {
    let mut faces: Vec<[usize; 3]> = faces
        .map(|mut f| {
            f.sort_unstable();
            f
        })
        .collect();
    faces.sort_unstable();
    faces
}

/// The largest coordinate difference between two meshes with the same numbering.
fn max_deviation(a: &TaggedMesh, b: &TaggedMesh) -> f64 {
    a.mesh.vertices().iter().zip(b.mesh.vertices()).map(|(p, q)| (p - q).amax()).fold(0.0, f64::max)
}

#[test]
fn gmsh_bracket_reads_the_same_in_all_formats() {
    let dir = data_dir();
    let dir = dir.join("gmsh");
    let v41 = read_gmsh(dir.join("bracket_v41.msh")).unwrap();
    let binary = read_gmsh(dir.join("bracket_v41_binary.msh")).unwrap();
    let v22 = read_gmsh(dir.join("bracket_v22.msh")).unwrap();
    let medit = read_medit(dir.join("bracket.mesh")).unwrap();
    for (name, m) in [("v41", &v41), ("v41 binary", &binary), ("v22", &v22), ("medit", &medit)] {
        // Every node of the files is a tet corner, so none is dropped.
        assert_eq!(m.mesh.num_vertices(), 924, "{name}");
        assert_eq!(m.vertex_ids, (1..=924).collect::<Vec<u64>>(), "{name}");
        assert_eq!(m.mesh.num_tets(), 3270, "{name}");
        assert_eq!(m.report.reoriented, 0, "{name}: Gmsh writes positively oriented tets");
        assert!(m.report.unreferenced.is_empty(), "{name}");
        assert_rel(m.mesh.total_volume(), 3.8545072e-05, 1e-6, name);
        // The triangles are exactly the boundary of the tet mesh.
        assert_eq!(m.boundary.len(), 1460, "{name}");
        let boundary = sorted_triangles(m.mesh.boundary_faces().into_iter());
        assert_eq!(sorted_triangles(m.boundary.iter().map(|&(f, _)| f)), boundary, "{name}");
    }
    for (name, m) in [("v41", &v41), ("v41 binary", &binary), ("v22", &v22)] {
        // Physical volume 1 "body" and physical surface 2 "all_faces".
        assert!(m.tet_regions.iter().all(|&r| r == 1), "{name}");
        assert!(m.boundary.iter().all(|&(_, tag)| tag == 2), "{name}");
        assert!(m.tet_entities.as_ref().unwrap().iter().all(|&e| e == 3), "{name}: volume 3 of bracket.geo");
        assert!(m.skipped.is_empty(), "{name}: {:?}", m.skipped);
    }
    // Gmsh writes the elementary entities as MEDIT references: volume 3, surfaces 1 to 7.
    assert!(medit.tet_regions.iter().all(|&r| r == 3));
    let surface_refs: Vec<i64> = medit.boundary.iter().map(|&(_, r)| r).collect();
    assert_eq!(Some(&surface_refs), v41.boundary_entities.as_ref());
    let per_surface: Vec<usize> = (1..=7).map(|s| surface_refs.iter().filter(|&&r| r == s).count()).collect();
    assert_eq!(per_surface, [68, 308, 302, 308, 300, 68, 106]);
    // Gmsh gives its vertices the tag of the entity they were meshed on.
    assert_eq!(medit.vertex_refs.as_ref().unwrap()[..3], [1, 2, 3]);
    assert_eq!(medit.skipped, Vec::<String>::new());

    // The four readers agree on the numbering of vertices, tets and triangles.
    for (name, m) in [("v41 binary", &binary), ("v22", &v22), ("medit", &medit)] {
        assert_eq!(m.mesh.tets(), v41.mesh.tets(), "{name}");
        let faces: Vec<[usize; 3]> = m.boundary.iter().map(|&(f, _)| f).collect();
        assert_eq!(faces, v41.boundary.iter().map(|&(f, _)| f).collect::<Vec<_>>(), "{name}");
        // And as sets: the same positions (to the 16 digits the files print) and the same
        // tets on them, whatever the numbering.
        let map = match_vertices(m, &v41, 1e-15);
        let identity: Vec<usize> = (0..924).collect();
        assert_eq!(tet_sets(m, &map), tet_sets(&v41, &identity), "{name}");
    }
    // The two ASCII .msh files print the same 16 digits, so they agree bit for bit.
    assert_eq!(v22.mesh.vertices(), v41.mesh.vertices());
    assert_eq!(v22.mesh.total_volume().to_bits(), v41.mesh.total_volume().to_bits());
    // The binary file holds the exact doubles, which 16 digits do not always give back
    // (543 of 924 nodes differ in the last bits); the MEDIT file prints fewer digits
    // (0.01 for 0.009999999999999998).
    assert_eq!(max_deviation(&binary, &v41), 6.938893903907228e-18);
    assert_eq!(max_deviation(&medit, &v41), 5.0133508455729725e-16);
    let changed = |m: &TaggedMesh| m.mesh.vertices().iter().zip(v41.mesh.vertices()).filter(|(p, q)| p != q).count();
    assert_eq!((changed(&binary), changed(&medit)), (543, 896));
    for m in [&binary, &medit] {
        assert_rel(m.mesh.total_volume(), v41.mesh.total_volume(), 1e-12, "volume");
    }
}

#[test]
fn gmsh_bracket_round_trips_through_both_writers() {
    let dir = data_dir();
    // The binary file, whose coordinates are the exact doubles Gmsh computed.
    let m = read_gmsh(dir.join("gmsh/bracket_v41_binary.msh")).unwrap();
    let same = |back: &TaggedMesh, name: &str| {
        assert_eq!(back.mesh.tets(), m.mesh.tets(), "{name}");
        let bits = |t: &TaggedMesh| -> Vec<[u64; 3]> {
            t.mesh.vertices().iter().map(|v| v.map(f64::to_bits).into()).collect()
        };
        assert_eq!(bits(back), bits(&m), "{name}");
        assert_eq!(back.tet_regions, m.tet_regions, "{name}");
        assert_eq!(back.boundary, m.boundary, "{name}");
    };
    let mut out = Vec::new();
    write_gmsh41(&mut out, &m.mesh, Some(&m.tet_regions), Some(&m.boundary)).unwrap();
    same(&parse_gmsh(&out, "bracket.msh".as_ref()).unwrap(), "gmsh");
    let mut out = Vec::new();
    write_medit(&mut out, &m.mesh, Some(&m.tet_regions), Some(&m.boundary)).unwrap();
    same(&parse_medit(std::str::from_utf8(&out).unwrap(), "bracket.mesh".as_ref()).unwrap(), "medit");
}

/// An STL file's vertices, welded by exact position, and triangles.
fn stl_surface(path: &Path) -> (Vec<Vector3<f64>>, Vec<[usize; 3]>) {
    let stl = read_stl(path).unwrap();
    (stl.vertices, stl.triangles)
}

#[test]
fn real_stl_voxelizations() {
    let data = data_dir();
    let (v, t) = stl_surface(&data.join("stl/spot.stl"));
    let coarse = voxelize(&v, &t, VoxelResolution::AlongLongest(64)).unwrap();
    let fine = voxelize(&v, &t, VoxelResolution::AlongLongest(128)).unwrap();
    eprintln!("spot: error {:e} at 64, {:e} at 128", coarse.relative_volume_error, fine.relative_volume_error);
    assert_eq!((coarse.holes, coarse.reoriented_triangles), (0, 0));
    assert!(((coarse.surface_volume - 141.67079) / 141.67079).abs() < 1e-5);
    assert_eq!(coarse.grid.dims[2], 66, "z is spot's longest side");
    assert!(fine.relative_volume_error.abs() < coarse.relative_volume_error.abs());
    assert!(coarse.relative_volume_error.abs() < 3e-3);
    // frame.stl is axis-aligned with integer corners, 26 wide: 1-unit voxels are exact.
    for (name, n, tolerance) in
        [("bunny", 64, 5e-3), ("frame", 26, 1e-12), ("rect_hole", 100, 5e-3), ("cube", 40, 1e-3)]
    {
        let (v, t) = stl_surface(&data.join(format!("stl/{name}.stl")));
        let vox = voxelize(&v, &t, VoxelResolution::AlongLongest(n)).unwrap();
        eprintln!("{name}: dims {:?}, error {:e}", vox.grid.dims, vox.relative_volume_error);
        assert_eq!((vox.holes, vox.reoriented_triangles), (0, 0), "{name}");
        assert!(vox.relative_volume_error.abs() < tolerance, "{name}: {}", vox.relative_volume_error);
    }
}

/// Wall time of voxelizing the real models; run with
/// `cargo test -p tetfem-io --release --test real_data -- --ignored timing_report --nocapture`.
#[test]
#[ignore = "timing report, run by hand in release mode"]
fn timing_report() {
    let data = data_dir();
    for name in ["spot", "bunny"] {
        let (v, t) = stl_surface(&data.join(format!("stl/{name}.stl")));
        for n in [100, 200] {
            let start = Instant::now();
            let vox = voxelize(&v, &t, VoxelResolution::AlongLongest(n)).unwrap();
            let seconds = start.elapsed().as_secs_f64();
            eprintln!(
                "{name} ({} triangles) at {n}: {:?} = {} centres, {} occupied, error {:+.3e}, {:.1} ms on {} threads",
                t.len(),
                vox.grid.dims,
                vox.grid.occupied.len(),
                vox.grid.count_occupied(),
                vox.relative_volume_error,
                seconds * 1e3,
                rayon::current_num_threads()
            );
        }
    }
}
