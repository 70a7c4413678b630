//! Meshing a surface that a project builds itself: a cube's twelve triangles handed to TetGen
//! at several maximum tet volumes, with what came back (counts, volume, shape, the largest
//! tet against the bound), and the typed errors for surfaces TetGen must not see.
//!
//! `cargo run --release -p tetfem-tetgen --example cube`

use tetfem_mesh::Vector3;
use tetfem_tetgen::{tetrahedralize, TetgenOptions};

/// Corner `i` of the cube `[0, side]³` has coordinates from the bits of `i` (x, y, z).
fn cube(side: f64) -> (Vec<Vector3<f64>>, Vec<[usize; 3]>) {
    let bit = |i: usize, b: usize| ((i >> b) & 1) as f64 * side;
    let corners = (0..8).map(|i| Vector3::new(bit(i, 0), bit(i, 1), bit(i, 2))).collect();
    // Two triangles per side, each running counter-clockwise seen from outside.
    let sides = [
        [[0, 2, 1], [1, 2, 3]], // z = 0
        [[4, 5, 6], [5, 7, 6]], // z = side
        [[0, 1, 4], [1, 5, 4]], // y = 0
        [[2, 6, 3], [3, 6, 7]], // y = side
        [[0, 4, 2], [2, 4, 6]], // x = 0
        [[1, 3, 5], [3, 7, 5]], // x = side
    ];
    (corners, sides.concat())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let (corners, triangles) = cube(1.0);
    println!(
        "{:<14} {:>8} {:>7} {:>9} {:>9} {:>12} {:>12} {:>10}",
        "switches", "vertices", "tets", "boundary", "volume", "largest tet", "dihedral min", "max"
    );
    for switches in ["pq2", "pq1.414a0.1", "pq1.414a0.01", "pq1.414a0.001", "pq1.2a0.001"] {
        let options = TetgenOptions::parse_switches(switches)?;
        let mesh = tetrahedralize(&corners, &triangles, &options)?;
        let q = mesh.quality();
        println!(
            "{switches:<14} {:>8} {:>7} {:>9} {:>9.6} {:>12.3e} {:>11.2}° {:>9.2}°",
            mesh.num_vertices(),
            mesh.num_tets(),
            mesh.boundary_faces().len(),
            mesh.total_volume(),
            q.max_volume,
            q.min_dihedral_deg,
            q.max_dihedral_deg
        );
    }

    // TetGen's tolerances are relative, so a millimetre cube meshes like a metre one.
    let (small, _) = cube(1e-3);
    let options = TetgenOptions::parse_switches("pq1.414a1e-11")?;
    let mesh = tetrahedralize(&small, &triangles, &options)?;
    println!("1 mm cube, pq1.414a1e-11: {} tets, volume {:.6e} m³", mesh.num_tets(), mesh.total_volume());

    // Surfaces TetGen would give up on or crash on are refused before it runs.
    println!();
    let options = TetgenOptions::parse_switches("pq1.414a0.01")?;
    let open = &triangles[1..];
    let mut flipped = triangles.clone();
    flipped[0].swap(1, 2);
    let mut dented = corners.clone();
    // Corner 7 moved past the opposite corner 0: its sides cut through the others.
    dented[7] = Vector3::new(-0.5, -0.5, -0.5);
    let mut infinite = corners.clone();
    infinite[3].x = f64::INFINITY;
    for (name, vertices, faces) in [
        ("open", &corners, open),
        ("one flipped triangle", &corners, &flipped[..]),
        ("self-intersecting", &dented, &triangles[..]),
        ("infinite coordinate", &infinite, &triangles[..]),
    ] {
        match tetrahedralize(vertices, faces, &options) {
            Ok(mesh) => println!("{name}: meshed into {} tets", mesh.num_tets()),
            Err(e) => println!("{name}: {e}"),
        }
    }
    for switches in ["pq1.0", "pa0", "pqx"] {
        if let Err(e) = TetgenOptions::parse_switches(switches) {
            println!("options {switches}: {e}");
        }
    }
    Ok(())
}
