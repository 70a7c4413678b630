//! Voxelizations and enclosed volumes of the real STL surfaces in `../shared/data` next to the
//! repository (see its README). Each test reports a skip when the folder is absent.

use std::path::{Path, PathBuf};
use std::time::Instant;
use tetfem_mesh::{voxelize, Vector3, VoxelResolution};

/// `../shared/data` next to the repository, when present.
fn shared_data() -> Option<PathBuf> {
    let dir = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/data"));
    if dir.is_dir() {
        Some(dir)
    } else {
        eprintln!("skipped: ../shared/data not present");
        None
    }
}

/// An STL file's vertices, welded by exact position, and triangles.
fn read_stl(path: &Path) -> (Vec<Vector3<f64>>, Vec<[usize; 3]>) {
    let stl = tetfem_io::read_stl(path).unwrap();
    (stl.vertices, stl.triangles)
}

#[test]
fn real_stl_voxelizations() {
    let Some(data) = shared_data() else { return };
    let (v, t) = read_stl(&data.join("stl/spot.stl"));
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
        let (v, t) = read_stl(&data.join(format!("stl/{name}.stl")));
        let vox = voxelize(&v, &t, VoxelResolution::AlongLongest(n)).unwrap();
        eprintln!("{name}: dims {:?}, error {:e}", vox.grid.dims, vox.relative_volume_error);
        assert_eq!((vox.holes, vox.reoriented_triangles), (0, 0), "{name}");
        assert!(vox.relative_volume_error.abs() < tolerance, "{name}: {}", vox.relative_volume_error);
    }
}

/// Wall time of voxelizing the real models; run with
/// `cargo test -p tetfem-io --release --test voxelize -- --ignored timing_report --nocapture`.
#[test]
#[ignore = "timing report, run by hand in release mode"]
fn timing_report() {
    let Some(data) = shared_data() else { return };
    for name in ["spot", "bunny"] {
        let (v, t) = read_stl(&data.join(format!("stl/{name}.stl")));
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
