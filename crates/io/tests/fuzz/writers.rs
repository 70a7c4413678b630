//! No writer emits a file that our own reader of the format refuses: given anything, a writer
//! either writes a file the reader accepts or refuses with `InvalidInput` and writes nothing.

use super::config;
use super::meshes::{tagged_case, vtu_mesh, Rng};
use proptest::prelude::*;
use std::io::ErrorKind;
use std::path::Path;
use tetfem_io::*;
use tetfem_mesh::{Vector3, VoxelGrid};

/// Coordinates anywhere, the non-finite and those beyond `f32` included.
fn wild(rng: &mut Rng) -> f64 {
    match rng.below(8) {
        0 => f64::NAN,
        1 => f64::INFINITY,
        2 => -3.5e38,
        3 => 1e300,
        _ => rng.any_finite() * if rng.chance(0.5) { 1e-300 } else { 1.0 },
    }
}

/// Positions that are mostly ordinary, with a few wild coordinates when `wild_ones`.
fn positions(rng: &mut Rng, n: usize, wild_ones: bool) -> Vec<Vector3<f64>> {
    (0..n)
        .map(|_| {
            let mut c = || if wild_ones && rng.chance(0.1) { wild(rng) } else { rng.unit() };
            Vector3::new(c(), c(), c())
        })
        .collect()
}

/// The outcome of a writer: refused as invalid input, or the bytes it wrote.
fn written(result: std::io::Result<()>, out: Vec<u8>) -> Result<Option<Vec<u8>>, TestCaseError> {
    match result {
        Ok(()) => Ok(Some(out)),
        Err(e) if e.kind() == ErrorKind::InvalidInput => Ok(None),
        Err(e) => Err(TestCaseError::fail(format!("a writer failed on a Vec: {e}"))),
    }
}

proptest! {
    #![proptest_config(config(64))]

    #[test]
    fn stl_writers_never_write_what_the_reader_refuses(seed in any::<u64>(), wild_ones in any::<bool>()) {
        let mut rng = Rng::new(seed);
        let n = 1 + rng.below(8);
        let p = positions(&mut rng, n, wild_ones);
        let faces: Vec<[usize; 3]> = (0..rng.below(6)).map(|_| [rng.below(n), rng.below(n), rng.below(n)]).collect();
        let tets: Vec<[usize; 4]> = (0..rng.below(3)).map(|_| std::array::from_fn(|_| rng.below(n))).collect();
        let mut files = Vec::new();
        let mut out = Vec::new();
        files.push(("write_stl_ascii", written(write_stl_ascii(&mut out, &p, &faces, "w"), out)?));
        let mut out = Vec::new();
        files.push(("write_stl_binary", written(write_stl_binary(&mut out, &p, &faces), out)?));
        let mut out = Vec::new();
        files.push(("write_course_stl", written(write_course_stl(&mut out, &tets, &p), out)?));
        for (writer, file) in files {
            if let Some(bytes) = file {
                let read = parse_stl(&bytes, Path::new("w.stl"));
                prop_assert!(read.is_ok(), "{} wrote a file the reader refuses: {:?}\npositions {:?}", writer, read.err(), p);
            }
        }
    }

    #[test]
    fn tetgen_node_writer_never_writes_what_the_reader_refuses(seed in any::<u64>(), wild_ones in any::<bool>()) {
        let mut rng = Rng::new(seed);
        let n = 1 + rng.below(6);
        let p = positions(&mut rng, n, wild_ones);
        let mut out = Vec::new();
        if let Some(node) = written(write_tetgen_node(&mut out, &p), out)? {
            // With no tets the pair is refused as an empty mesh, after the points were read.
            let read = parse_tetgen(std::str::from_utf8(&node).unwrap(), Path::new("w.node"), "0 4 0\n", Path::new("w.ele"));
            let err = read.unwrap_err().to_string();
            prop_assert!(err.starts_with("w.ele: the mesh is empty"), "{}\npositions {:?}", err, p);
        }
    }

    #[test]
    fn tagged_writers_never_write_what_the_readers_refuse(case in tagged_case(true), seed in any::<u64>()) {
        // Tags of every size, and boundary triangles that may repeat a vertex.
        let mut rng = Rng::new(seed);
        let n = case.mesh.num_vertices();
        let regions: Vec<i64> = case.regions.iter().map(|&r| if rng.chance(0.1) { rng.next() as i64 } else { r }).collect();
        let mut boundary = case.boundary.clone();
        for _ in 0..rng.below(3) {
            boundary.push(([rng.below(n), rng.below(n), rng.below(n)], rng.next() as i64));
        }
        let mut out = Vec::new();
        if let Some(bytes) = written(write_medit(&mut out, &case.mesh, Some(&regions), Some(&boundary)), out)? {
            let read = parse_medit(std::str::from_utf8(&bytes).unwrap(), Path::new("w.mesh"));
            prop_assert!(read.is_ok(), "write_medit wrote a file the reader refuses: {:?}", read.err());
        }
        let mut out = Vec::new();
        if let Some(bytes) = written(write_gmsh41(&mut out, &case.mesh, Some(&regions), Some(&boundary)), out)? {
            let read = parse_gmsh(&bytes, Path::new("w.msh"));
            prop_assert!(read.is_ok(), "write_gmsh41 wrote a file the reader refuses: {:?}", read.err());
        }
    }

    #[test]
    fn vtu_writer_never_writes_what_the_reader_refuses(mut mesh in vtu_mesh(), seed in any::<u64>(), binary in any::<bool>()) {
        // Wild values in the points and arrays, an index out of range, a name XML cannot hold.
        let mut rng = Rng::new(seed);
        for p in mesh.points.iter_mut().flatten() {
            if rng.chance(0.05) {
                *p = wild(&mut rng);
            }
        }
        for a in mesh.point_data.iter_mut().chain(&mut mesh.cell_data).chain(&mut mesh.field_data) {
            for v in &mut a.values {
                if rng.chance(0.05) {
                    *v = wild(&mut rng);
                }
            }
            if rng.chance(0.05) {
                a.name.push('\u{1}');
            }
        }
        if let Some(t) = mesh.tets.first_mut().filter(|_| rng.chance(0.1)) {
            t[0] = mesh.points.len();
        }
        let encoding = if binary { VtuEncoding::Binary } else { VtuEncoding::Ascii };
        let mut out = Vec::new();
        if let Some(bytes) = written(write_vtu_with(&mut out, &mesh, encoding), out)? {
            let read = parse_vtu(std::str::from_utf8(&bytes).unwrap(), Path::new("w.vtu"));
            prop_assert!(read.is_ok(), "write_vtu_with wrote a file the reader refuses: {:?}", read.err());
        }
    }

    #[test]
    fn voxel_writer_never_writes_what_the_reader_refuses(seed in any::<u64>()) {
        let mut rng = Rng::new(seed);
        let dims = [rng.below(3), rng.below(3), rng.below(3)];
        let c = |rng: &mut Rng| if rng.chance(0.2) { wild(rng) } else { rng.unit() };
        let origin = Vector3::new(c(&mut rng), c(&mut rng), c(&mut rng));
        let grid = VoxelGrid {
            origin,
            voxel_size: if rng.chance(0.2) { -wild(&mut rng) } else { 0.1 },
            dims,
            occupied: vec![true; dims.iter().product()],
        };
        let mut out = Vec::new();
        if let Some(bytes) = written(write_voxel_file(&mut out, &grid), out)? {
            let read = parse_voxel_file(std::str::from_utf8(&bytes).unwrap(), Path::new("w.txt"));
            prop_assert!(read.is_ok(), "write_voxel_file wrote a file the reader refuses: {:?}\n{:?}", read.err(), grid);
        }
    }
}
