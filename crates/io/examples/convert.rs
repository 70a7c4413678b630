//! A format converter on top of tetfem-io: read a TetGen mesh (`.node`, `.ele` and, when it
//! is there, `.face`), write it as VTU for ParaView, as Gmsh 4.1 with its boundary markers
//! as physical groups, and its boundary surface as binary STL, then read each file back and
//! check that it holds what was written.
//!
//! `cargo run --release -p tetfem-io --example convert [BASE [OUT_DIR]]`
//!
//! BASE is the path of the TetGen files without their suffix (default: the repository's
//! `data/meshes/tetgen/frame.1`); OUT_DIR defaults to a new directory under the system's
//! temporary directory.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use tetfem_io::{
    read_gmsh, read_stl, read_tetgen_base, read_vtu, write_atomic, write_gmsh41, write_stl_binary, write_vtu_with,
    VtuArray, VtuEncoding, VtuMesh,
};
use tetfem_mesh::enclosed_volume;

fn main() -> ExitCode {
    // A bad path or a malformed file is reported as the library words it, with file and line.
    match convert() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

fn convert() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args_os().skip(1);
    let base = args
        .next()
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/meshes/tetgen/frame.1"));
    let out = args
        .next()
        .map(PathBuf::from)
        .unwrap_or_else(|| std::env::temp_dir().join(format!("tetfem-io-convert-{}", std::process::id())));
    std::fs::create_dir_all(&out)?;

    let read = read_tetgen_base(&base)?;
    let mesh = &read.mesh;
    println!(
        "read {}: {} vertices, {} tets (numbered from {}), {} re-oriented, {} unreferenced, volume {:.6}",
        base.display(),
        mesh.num_vertices(),
        mesh.num_tets(),
        read.first_index,
        read.report.reoriented,
        read.report.unreferenced.len(),
        mesh.total_volume()
    );
    let faces = read.faces.clone().unwrap_or_default();
    let mut markers: BTreeMap<i64, usize> = BTreeMap::new();
    for (_, marker) in &faces {
        *markers.entry(*marker).or_default() += 1;
    }
    println!("  {} faces in the .face file, per marker {markers:?}", faces.len());

    // VTU, with a per-tet volume and the distance of each point from the mesh's centre.
    let (lo, hi) = mesh.bounding_box();
    let centre = (lo + hi) / 2.0;
    let mut vtu = VtuMesh::from_tet_mesh(mesh);
    vtu.point_data.push(VtuArray::float64(
        "distance",
        1,
        mesh.vertices().iter().map(|p| (p - centre).norm()).collect(),
    ));
    vtu.cell_data.push(VtuArray::float64("volume", 1, (0..mesh.num_tets()).map(|t| mesh.tet_volume(t)).collect()));
    let vtu_path = out.join("mesh.vtu");
    write_atomic(&vtu_path, |w| write_vtu_with(w, &vtu, VtuEncoding::Binary))?;
    let back = read_vtu(&vtu_path)?;
    println!(
        "wrote {} ({} bytes): {} points, {} cells, {} point and {} cell arrays; read back {}",
        vtu_path.display(),
        std::fs::metadata(&vtu_path)?.len(),
        back.points.len(),
        back.num_cells(),
        back.point_data.len(),
        back.cell_data.len(),
        if back == vtu { "identical" } else { "DIFFERENT" }
    );

    // Gmsh: the .face markers become physical surface groups.
    let msh_path = out.join("mesh.msh");
    write_atomic(&msh_path, |w| write_gmsh41(w, mesh, None, Some(&faces)))?;
    let gmsh = read_gmsh(&msh_path)?;
    let mut gmsh_markers: BTreeMap<i64, usize> = BTreeMap::new();
    for (_, tag) in &gmsh.boundary {
        *gmsh_markers.entry(*tag).or_default() += 1;
    }
    println!(
        "wrote {} ({} bytes): read back {} vertices, {} tets, {} boundary triangles, per group {gmsh_markers:?}; \
         positions {}",
        msh_path.display(),
        std::fs::metadata(&msh_path)?.len(),
        gmsh.mesh.num_vertices(),
        gmsh.mesh.num_tets(),
        gmsh.boundary.len(),
        if gmsh.mesh.vertices() == mesh.vertices() { "bit for bit the same" } else { "renumbered or changed" }
    );

    // The boundary surface, oriented outward, so the STL encloses the mesh's volume.
    let boundary = mesh.boundary_faces();
    let stl_path = out.join("boundary.stl");
    write_atomic(&stl_path, |w| write_stl_binary(w, mesh.vertices(), &boundary))?;
    let stl = read_stl(&stl_path)?;
    println!(
        "wrote {} ({} bytes): {} triangles on {} welded vertices, enclosing {:.6} (mesh volume {:.6}; \
         coordinates are f32 in STL)",
        stl_path.display(),
        std::fs::metadata(&stl_path)?.len(),
        stl.triangles.len(),
        stl.vertices.len(),
        enclosed_volume(&stl.vertices, &stl.triangles),
        mesh.total_volume()
    );
    Ok(())
}
