//! What a project that brings its own tets does with tetfem-mesh: validate them (repairs and
//! unreferenced vertices reported, not hidden), look at their quality, extract and check the
//! boundary surface, find the connected parts, and refine uniformly, checking that volume
//! and shape are kept.
//!
//! `cargo run --release -p tetfem-mesh --example check_mesh`

use tetfem_mesh::{box_mesh, BoxSplit, TetMesh, TriangleSurface, Vector3};

fn report(name: &str, mesh: &TetMesh) -> Result<(), Box<dyn std::error::Error>> {
    let q = mesh.quality();
    let (lo, hi) = mesh.bounding_box();
    println!("{name}: {} vertices, {} tets, volume {:.6}", mesh.num_vertices(), mesh.num_tets(), mesh.total_volume());
    println!(
        "  bounding box {:.3?} .. {:.3?}, mean edge length {:.4}",
        lo.as_slice(),
        hi.as_slice(),
        mesh.mean_edge_length()
    );
    println!(
        "  dihedral angles {:.2}°..{:.2}° (worst tet {}), aspect ratio max {:.3} mean {:.3}, tet volume {:.3e}..{:.3e}",
        q.min_dihedral_deg,
        q.max_dihedral_deg,
        q.worst_dihedral_tet,
        q.max_aspect_ratio,
        q.mean_aspect_ratio,
        q.min_volume,
        q.max_volume
    );
    let usage = mesh.face_usage();
    println!(
        "  faces: {} boundary, {} interior, {} non-manifold, {} inconsistently oriented",
        usage.boundary.len(),
        usage.interior,
        usage.nonmanifold,
        usage.inconsistent
    );
    let surface = TriangleSurface::weld(mesh.vertices(), &usage.boundary)?;
    let closed = surface.check_closed_consistent().map_or_else(|e| e.to_string(), |()| "closed and consistent".into());
    let simple = surface.check_simple().map_or_else(|e| e.to_string(), |()| "not self-intersecting".into());
    println!(
        "  boundary surface: {} vertices, {closed}, {simple}, encloses {:.6}",
        surface.vertices().len(),
        surface.enclosed_volume()
    );
    let parts = mesh.components();
    let mut tets_per_part = vec![0; parts.count];
    for &c in &parts.of_tet {
        tets_per_part[c] += 1;
    }
    println!("  {} connected part(s), tets per part {tets_per_part:?}", parts.count);
    Ok(())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    // A 1 × 0.75 × 0.5 block, spacing 0.25.
    let block = box_mesh([5, 4, 3], 0.25, BoxSplit::Conforming)?;
    report("box mesh", &block)?;

    // The same tets as a project might hand them over: a second, detached block beside the
    // first, every other tet of it listed with the opposite orientation, and one stray vertex.
    let n = block.num_vertices();
    let shift = Vector3::new(2.0, 0.0, 0.0);
    let mut vertices = block.vertices().to_vec();
    vertices.extend(block.vertices().iter().map(|p| p + shift));
    vertices.push(Vector3::new(-1.0, -1.0, -1.0));
    let mut tets = block.tets().to_vec();
    tets.extend(block.tets().iter().enumerate().map(|(t, &[a, b, c, d])| {
        if t % 2 == 0 {
            [a + n, b + n, c + n, d + n]
        } else {
            [a + n, b + n, d + n, c + n]
        }
    }));
    let (imported, repairs) = TetMesh::new(vertices, tets)?;
    println!();
    println!(
        "imported mesh: {} tets re-oriented, unreferenced vertices {:?}",
        repairs.reoriented, repairs.unreferenced
    );
    report("imported mesh", &imported)?;

    // Bad input is a typed error naming what is wrong, never a panic.
    let flat = TetMesh::new(
        vec![Vector3::zeros(), Vector3::x(), Vector3::y(), Vector3::new(1.0, 1.0, 0.0)],
        vec![[0, 1, 2, 3]],
    );
    match flat {
        Err(e) => println!("\na flat tet: {e}"),
        Ok(_) => println!("\na flat tet was accepted"),
    }

    // Uniform refinement: eight children per tet, the parent's vertices first.
    println!();
    let mut mesh = block;
    for level in 1..=2 {
        let refinement = mesh.refine_uniform();
        println!(
            "refinement {level}: {} edge midpoints added, children of tet 0 are tets {:?}",
            refinement.edge_midpoints,
            refinement.parent_of_tet.iter().enumerate().filter(|&(_, &p)| p == 0).map(|(t, _)| t).collect::<Vec<_>>()
        );
        mesh = refinement.mesh;
        report(&format!("refined {level}×"), &mesh)?;
    }
    Ok(())
}
