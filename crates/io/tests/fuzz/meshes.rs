//! Random valid inputs: small tet meshes with region and boundary tags, triangle soups,
//! voxel grids and `.vtu` contents, with coordinates from the ordinary to the extreme.

pub use super::rng::Rng;
use proptest::prelude::*;
use tetfem_io::{StlMesh, VtuArray, VtuKind, VtuMesh};
use tetfem_mesh::{box_mesh, BoxSplit, TetMesh, Vector3, VoxelGrid};

/// Region, boundary and vertex reference values: small, negative and 32-bit extremes.
pub const TAGS: [i64; 8] = [0, 1, 2, 3, 7, -4, i32::MAX as i64, i32::MIN as i64];

/// A valid tet mesh with a region per tet and tagged boundary triangles.
#[derive(Debug, Clone)]
pub struct TaggedCase {
    /// The mesh, valid and positively oriented.
    pub mesh: TetMesh,
    /// One region per tet, from [`TAGS`].
    pub regions: Vec<i64>,
    /// Boundary faces (some), in random winding, with tags.
    pub boundary: Vec<([usize; 3], i64)>,
}

/// Parameters of a [`TaggedCase`]; the mesh is built by [`tagged_case`].
fn case_params() -> impl Strategy<Value = ([usize; 3], bool, i32, i32, bool, u64)> {
    (
        [2usize..4, 2usize..4, 2usize..4],
        any::<bool>(),
        // Scale exponents: TetMesh accepts tets whose squared edge lengths are normal numbers.
        prop_oneof![Just(0), -12i32..12, -80i32..80],
        // How far the mesh sits from the origin, in multiples of its size (up to 1e12).
        prop_oneof![Just(0), 0i32..12],
        any::<bool>(),
        any::<u64>(),
    )
}

/// Random tagged meshes: boxes of 1 to 8 cubes, scaled by up to 1e±80 (the volumes a TetMesh accepts, 1e-300 to 1e290, allow edges of about 1e-100 to 1e96), moved up to 1e12
/// of their size away from the origin, optionally jittered (so coordinates use all their
/// bits), with vertices and tets shuffled, and `extra` unreferenced vertices anywhere in
/// the `f64` range when `extra` is set.
pub fn tagged_case(extra: bool) -> impl Strategy<Value = TaggedCase> {
    case_params().prop_map(move |(dims, legacy, scale_exp, offset_exp, jitter, seed)| {
        let mut rng = Rng::new(seed);
        let split = if legacy { BoxSplit::Legacy5 } else { BoxSplit::Conforming };
        let base = box_mesh(dims, 1.0, split).expect("a small box");
        let scale = Vector3::new(0.5 + rng.unit(), 0.5 + rng.unit(), 0.5 + rng.unit()) * 10f64.powi(scale_exp);
        let offset = Vector3::new(rng.unit() - 0.5, rng.unit() - 0.5, rng.unit() - 0.5) * 10f64.powi(offset_exp);
        let mut jitters: Vec<Vector3<f64>> = base
            .vertices()
            .iter()
            .map(|_| Vector3::new(rng.unit(), rng.unit(), rng.unit()) * if jitter { 0.2 } else { 0.0 })
            .collect();
        let place = |p: &Vector3<f64>, j: &Vector3<f64>, offset: &Vector3<f64>| (p + j + offset).component_mul(&scale);
        // Vertex order is shuffled; unreferenced vertices are mixed in.
        let n = base.num_vertices();
        let mut order: Vec<usize> = (0..n).collect();
        rng.shuffle(&mut order);
        let extras = if extra { rng.below(4) } else { 0 };
        for _ in 0..extras {
            let at = rng.below(order.len() + 1);
            order.insert(at, usize::MAX);
        }
        let mut new_index = vec![0; n];
        for (i, &v) in order.iter().enumerate() {
            if v != usize::MAX {
                new_index[v] = i;
            }
        }
        let mut tets: Vec<[usize; 4]> = base.tets().iter().map(|t| t.map(|v| new_index[v])).collect();
        rng.shuffle(&mut tets);
        let build = |offset: Vector3<f64>, jitters: &[Vector3<f64>], rng: &mut Rng| {
            let positions: Vec<Vector3<f64>> = order
                .iter()
                .map(|&v| match v {
                    usize::MAX => Vector3::new(rng.any_finite(), rng.any_finite(), rng.any_finite()),
                    v => place(&base.vertices()[v], &jitters[v], &offset),
                })
                .collect();
            TetMesh::new(positions, tets.clone())
        };
        // Far from the origin with a tiny scale, roundoff can flatten tets: fall back to a plain box.
        let mesh = match build(offset, &jitters, &mut rng) {
            Ok((mesh, _)) => mesh,
            Err(_) => {
                jitters.iter_mut().for_each(|j| *j = Vector3::zeros());
                build(Vector3::zeros(), &jitters, &mut rng).expect("a scaled box is a valid mesh").0
            }
        };
        let regions = mesh.tets().iter().map(|_| rng.pick(&TAGS)).collect();
        let mut boundary = Vec::new();
        for face in mesh.boundary_faces() {
            if rng.chance(0.5) {
                let [a, b, c] = face;
                let face = match rng.below(3) {
                    0 => [a, b, c],
                    1 => [b, c, a],
                    _ => [a, c, b],
                };
                boundary.push((face, rng.pick(&TAGS)));
            }
        }
        TaggedCase { mesh, regions, boundary }
    })
}

/// A random triangle surface as an STL file holds it: distinct vertices numbered in the order
/// the triangles first use them. With `single`, coordinates are `f32` values (binary STL).
pub fn stl_mesh(single: bool) -> impl Strategy<Value = StlMesh> {
    (1usize..12, 0usize..10, any::<u64>()).prop_map(move |(num_vertices, num_triangles, seed)| {
        let mut rng = Rng::new(seed);
        let mut vertices: Vec<Vector3<f64>> = Vec::new();
        while vertices.len() < num_vertices.max(3) {
            let mut c = || {
                let v = rng.any_finite();
                if single {
                    // Finite f32 values, extremes included.
                    (v as f32).clamp(f32::MIN, f32::MAX) as f64
                } else {
                    v
                }
            };
            let p = Vector3::new(c(), c(), c());
            // Welding merges exactly equal positions (-0 equals 0), so keep them distinct.
            if !vertices.contains(&p) {
                vertices.push(p);
            }
        }
        let n = vertices.len();
        let triangles: Vec<[usize; 3]> =
            (0..num_triangles).map(|_| [rng.below(n), rng.below(n), rng.below(n)]).collect();
        // Renumber by first use and drop the vertices no triangle uses, as reading does.
        let mut new_index = vec![usize::MAX; n];
        let mut kept = Vec::new();
        let triangles = triangles
            .iter()
            .map(|t| {
                t.map(|v| {
                    if new_index[v] == usize::MAX {
                        new_index[v] = kept.len();
                        kept.push(vertices[v]);
                    }
                    new_index[v]
                })
            })
            .collect();
        StlMesh { vertices: kept, triangles }
    })
}

/// A random voxel grid, 0 to 4 voxels along each axis, origin and size anywhere in range.
pub fn voxel_grid() -> impl Strategy<Value = VoxelGrid> {
    ([0usize..5, 0usize..5, 0usize..5], any::<u64>()).prop_map(|(dims, seed)| {
        let mut rng = Rng::new(seed);
        // Any grid whose geometry tetfem accepts: corners and volumes in range.
        let (origin, voxel_size) = loop {
            let origin = Vector3::new(rng.any_finite(), rng.any_finite(), rng.any_finite());
            let v = rng.any_finite().abs();
            if v > 0.0 && tetfem_mesh::check_grid_geometry(origin, v, dims).is_ok() {
                break (origin, v);
            }
        };
        let occupied = (0..dims.iter().product::<usize>()).map(|_| rng.chance(0.5)).collect();
        VoxelGrid { origin, voxel_size, dims, occupied }
    })
}

/// A random `.vtu` mesh: points anywhere in range, 4-node and 10-node tets on them (not
/// necessarily a valid mesh: the format does not ask for one), and data arrays of both kinds
/// with names that XML must escape.
pub fn vtu_mesh() -> impl Strategy<Value = VtuMesh> {
    let names = prop::collection::vec("[a-z<>&\"' \t\n\r\u{e9}\u{1F600};=#-]{1,6}", 0..4);
    (0usize..12, 0usize..5, 0usize..3, names, any::<u64>()).prop_map(
        |(num_points, num_tets, num_tets10, names, seed)| {
            let mut rng = Rng::new(seed);
            let points: Vec<[f64; 3]> =
                (0..num_points).map(|_| [rng.any_finite(), rng.any_finite(), rng.any_finite()]).collect();
            let (num_tets, num_tets10) = if num_points == 0 { (0, 0) } else { (num_tets, num_tets10) };
            let tets = (0..num_tets).map(|_| std::array::from_fn(|_| rng.below(num_points))).collect();
            let tets10 = (0..num_tets10).map(|_| std::array::from_fn(|_| rng.below(num_points))).collect();
            let mut mesh = VtuMesh { points, tets, tets10, ..VtuMesh::default() };
            let cells = mesh.num_cells();
            for (i, name) in names.into_iter().enumerate() {
                let components = rng.pick(&[1, 1, 2, 3, 9]);
                let kind = if rng.chance(0.5) { VtuKind::Float64 } else { VtuKind::Int32 };
                let tuples = match i % 3 {
                    0 => num_points,
                    1 => cells,
                    _ => rng.below(4),
                };
                let values = (0..tuples * components)
                    .map(|_| match kind {
                        VtuKind::Float64 => rng.any_finite(),
                        VtuKind::Int32 => f64::from(rng.next() as i32),
                    })
                    .collect();
                // The index keeps names distinct within a section, as the writer requires.
                let array = VtuArray { name: format!("{name}{i}"), components, values, kind };
                match i % 3 {
                    0 => mesh.point_data.push(array),
                    1 => mesh.cell_data.push(array),
                    _ => mesh.field_data.push(array),
                }
            }
            mesh
        },
    )
}
