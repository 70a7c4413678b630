//! Mesh files by extension: reading every supported tet format (and meshing STL surfaces),
//! writing every writable one, and the `tetfem mesh` and `tetfem info` commands.

use crate::console::{errln, outln};
use crate::model::MeshData;
use anyhow::{bail, Context, Result};
use clap::Args;
use nalgebra::Vector3;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;
use tetfem_mesh::{voxel_mesh, MeshReport, TetMesh, VoxelResolution};

/// Tet mesh formats by file extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// TetGen `.node`/`.ele` (`.face`).
    Tetgen,
    /// The reference voxelizer's occupancy file.
    Voxel,
    /// MEDIT `.mesh`.
    Medit,
    /// Gmsh `.msh`.
    Gmsh,
    /// VTK XML `.vtu`.
    Vtu,
    /// A surface to mesh.
    Stl,
}

/// The format a path's extension names.
pub fn format_of(path: &Path) -> Result<Format> {
    let ext = path.extension().and_then(|e| e.to_str()).map(|e| e.to_ascii_lowercase()).unwrap_or_default();
    Ok(match ext.as_str() {
        "node" | "ele" | "face" => Format::Tetgen,
        "txt" | "vox" => Format::Voxel,
        "mesh" => Format::Medit,
        "msh" => Format::Gmsh,
        "vtu" => Format::Vtu,
        "stl" => Format::Stl,
        _ => bail!(
            "{}: unknown mesh format {:?}; known: .node/.ele (TetGen), .mesh (MEDIT), .msh (Gmsh), .vtu, \
             .txt (voxels), .stl (surface, meshed by voxels or TetGen)",
            path.display(),
            ext
        ),
    })
}

fn tagged(tm: tetfem_io::TaggedMesh, source: String) -> MeshData {
    let regions = tm.tet_regions.iter().any(|&r| r != 0).then(|| tm.tet_regions.iter().map(|&r| r as f64).collect());
    let face_markers = (!tm.boundary.is_empty()).then_some(tm.boundary);
    MeshData {
        mesh: tm.mesh,
        report: tm.report,
        node_markers: tm.vertex_refs,
        face_markers,
        regions,
        source,
        meshing: None,
        notes: tm.skipped,
        ten_node_tets: tm.ten_node_tets,
        first_element_number: None,
        boundary: Default::default(),
    }
}

/// How to mesh a surface.
#[derive(Debug, Clone, PartialEq)]
pub enum SurfaceMeshing {
    /// Voxels of this size (metres after scaling, or the file's unit).
    VoxelSize(f64),
    /// This many voxels along the longest side.
    Voxels(usize),
    /// TetGen with these switches.
    Tetgen(String),
}

/// What meshing a surface measured.
#[derive(Debug, Clone, Default, Serialize)]
pub struct MeshingReport {
    /// Enclosed volume of the surface.
    pub surface_volume: f64,
    /// Volume of the tet mesh.
    pub mesh_volume: f64,
    /// (mesh − surface) / surface.
    pub relative_volume_error: f64,
    /// Wall time of the meshing step, in seconds.
    pub seconds: f64,
    /// How it was meshed.
    pub method: String,
}

/// Meshes an STL surface.
pub fn mesh_stl(path: &Path, how: &SurfaceMeshing) -> Result<(MeshData, MeshingReport)> {
    let stl = tetfem_io::read_stl(path)?;
    let start = Instant::now();
    let surface_volume = tetfem_mesh::enclosed_volume(&stl.vertices, &stl.triangles);
    let (mesh, method) = match how {
        SurfaceMeshing::VoxelSize(_) | SurfaceMeshing::Voxels(_) => {
            let resolution = match how {
                SurfaceMeshing::VoxelSize(s) => VoxelResolution::Size(*s),
                SurfaceMeshing::Voxels(n) => VoxelResolution::AlongLongest(*n),
                SurfaceMeshing::Tetgen(_) => unreachable!(),
            };
            // Before the grid is filled: its size, and the mesh's from the enclosed volume.
            // (A grid voxelize would refuse is left to give voxelize's own error.)
            if let Ok((dims, h)) = tetfem_mesh::memory::voxel_grid_size(&stl.vertices, &stl.triangles, resolution) {
                let voxels = tetfem_mesh::memory::voxel_grid_bytes(dims);
                let occupied = (surface_volume.abs() / (h * h * h)).min(voxels as f64) as u64;
                let [nx, ny, nz] = dims;
                crate::memory::ensure_fits(
                    format_args!(
                        "meshing {} by {nx}×{ny}×{nz} voxels of {h:.4e} (about {occupied} of them inside)",
                        path.display()
                    ),
                    voxels.saturating_add(tetfem_mesh::memory::voxel_mesh_bytes(dims, occupied)),
                )?;
            }
            let vox = tetfem_mesh::voxelize(&stl.vertices, &stl.triangles, resolution)
                .with_context(|| format!("voxelizing {}", path.display()))?;
            let [nx, ny, nz] = vox.grid.dims;
            // The occupied count is exact now, where the enclosed volume of a surface with
            // holes or flipped triangles may have misled the estimate.
            crate::memory::ensure_fits(
                format_args!("meshing the {} occupied voxels of {}", vox.grid.count_occupied(), path.display()),
                tetfem_mesh::memory::voxel_mesh_bytes(vox.grid.dims, vox.grid.count_occupied() as u64),
            )?;
            let method = format!("voxels of {:.4e} ({nx}×{ny}×{nz} grid)", vox.grid.voxel_size);
            (voxel_mesh(&vox.grid).with_context(|| format!("meshing the voxels of {}", path.display()))?, method)
        }
        SurfaceMeshing::Tetgen(switches) => (tetgen(path, &stl, switches)?, format!("TetGen -{switches}")),
    };
    let seconds = start.elapsed().as_secs_f64();
    let mesh_volume = mesh.total_volume();
    let report = MeshingReport {
        surface_volume,
        mesh_volume,
        relative_volume_error: (mesh_volume - surface_volume) / surface_volume,
        seconds,
        method: method.clone(),
    };
    let data = MeshData {
        mesh,
        report: MeshReport::default(),
        node_markers: None,
        face_markers: None,
        regions: None,
        source: format!("{} meshed by {method}", path.display()),
        meshing: None,
        notes: Vec::new(),
        ten_node_tets: None,
        first_element_number: None,
        boundary: Default::default(),
    };
    Ok((data, report))
}

/// Refuses computing the boundary faces of `mesh` if they would not fit (see
/// [`FACE_BYTES_PER_TET`](crate::model::FACE_BYTES_PER_TET)).
fn ensure_faces_fit(mesh: &TetMesh, what: &Path) -> Result<()> {
    crate::memory::ensure_fits(
        format_args!("finding the boundary faces of the {} tets of {}", mesh.num_tets(), what.display()),
        (mesh.num_tets() as u64).saturating_mul(crate::model::FACE_BYTES_PER_TET),
    )
}

#[cfg(feature = "tetgen")]
fn tetgen(path: &Path, stl: &tetfem_io::StlMesh, switches: &str) -> Result<TetMesh> {
    let options = tetfem_tetgen::TetgenOptions::parse_switches(switches).context("--tetgen switches")?;
    tetfem_tetgen::tetrahedralize(&stl.vertices, &stl.triangles, &options)
        .with_context(|| format!("TetGen on {}", path.display()))
}

#[cfg(not(feature = "tetgen"))]
fn tetgen(path: &Path, _stl: &tetfem_io::StlMesh, _switches: &str) -> Result<TetMesh> {
    bail!(
        "{}: this tetfem was built without TetGen (cargo feature `tetgen`); mesh it by voxels instead \
         (`--voxel-size` or `--voxels`)",
        path.display()
    )
}

/// Reads any supported tet mesh file (not STL: that needs [`mesh_stl`]).
pub fn read_mesh(path: &Path, format: Format) -> Result<MeshData> {
    let source = format!("{:?} mesh {}", format, path.display());
    Ok(match format {
        Format::Tetgen => {
            let tg = tetfem_io::read_tetgen_base(path)?;
            let regions = tg.tet_attributes.first().filter(|a| !a.is_empty()).map(|_| {
                tg.tet_attributes.iter().map(|a| a.first().copied().unwrap_or(f64::NAN)).collect::<Vec<f64>>()
            });
            MeshData {
                mesh: tg.mesh,
                report: tg.report,
                node_markers: tg.node_markers,
                face_markers: tg.faces,
                regions,
                source,
                meshing: None,
                notes: Vec::new(),
                ten_node_tets: None,
                first_element_number: Some(tg.first_element),
                boundary: Default::default(),
            }
        }
        Format::Voxel => {
            let grid = tetfem_io::read_voxel_file(path)?;
            crate::memory::ensure_fits(
                format_args!("meshing the {} occupied voxels of {}", grid.count_occupied(), path.display()),
                tetfem_mesh::memory::voxel_mesh_bytes(grid.dims, grid.count_occupied() as u64),
            )?;
            let mesh = voxel_mesh(&grid).with_context(|| format!("meshing the voxels of {}", path.display()))?;
            MeshData {
                mesh,
                report: MeshReport::default(),
                node_markers: None,
                face_markers: None,
                regions: None,
                source,
                meshing: None,
                notes: Vec::new(),
                ten_node_tets: None,
                first_element_number: None,
                boundary: Default::default(),
            }
        }
        Format::Medit => tagged(tetfem_io::read_medit(path)?, source),
        Format::Gmsh => tagged(tetfem_io::read_gmsh(path)?, source),
        Format::Vtu => {
            let v = tetfem_io::read_vtu(path)?;
            // 10-node tets are read as their corner tets; edge nodes only they use drop out,
            // and the vertices are renumbered in their order.
            let mut tets = v.tets.clone();
            tets.extend(v.tets10.iter().map(|t| [t[0], t[1], t[2], t[3]]));
            let mut used = vec![v.tets10.is_empty(); v.points.len()];
            for &k in tets.iter().flatten() {
                used[k] = true;
            }
            let mut new_index = vec![usize::MAX; v.points.len()];
            let mut vertices = Vec::new();
            for (i, p) in v.points.iter().enumerate() {
                if used[i] {
                    new_index[i] = vertices.len();
                    vertices.push(Vector3::new(p[0], p[1], p[2]));
                }
            }
            let tets: Vec<[usize; 4]> = tets.iter().map(|t| t.map(|k| new_index[k])).collect();
            let (mesh, report) =
                TetMesh::new(vertices, tets).with_context(|| format!("the tets of {}", path.display()))?;
            let notes = if v.tets10.is_empty() {
                Vec::new()
            } else {
                vec![format!("read {} 10-node tets (VTK cell type 24) as 4-node tets on their corners", v.tets10.len())]
            };
            MeshData {
                mesh,
                report,
                node_markers: None,
                face_markers: None,
                regions: None,
                source,
                meshing: None,
                notes,
                ten_node_tets: None,
                first_element_number: None,
                boundary: Default::default(),
            }
        }
        Format::Stl => bail!("{}: an STL file is a surface; say how to mesh it (voxels or TetGen)", path.display()),
    })
}

/// Writes a mesh in the format of `path`'s extension.
pub fn write_mesh(path: &Path, data: &MeshData) -> Result<()> {
    let mesh = &data.mesh;
    let regions: Option<Vec<i64>> = data.regions.as_ref().map(|r| r.iter().map(|&x| x as i64).collect());
    let positions = mesh.vertices();
    match format_of(path)? {
        Format::Tetgen => {
            // Both or neither: a new .node beside an old .ele would be another mesh.
            let base = path.with_extension("");
            let mut files = tetfem_io::AtomicFiles::new();
            files.write(base.with_extension("node"), |w| tetfem_io::write_tetgen_node(w, positions))?;
            files.write(base.with_extension("ele"), |w| tetfem_io::write_tetgen_ele(w, mesh.tets()))?;
            files.commit()?;
        }
        Format::Medit => tetfem_io::write_atomic(path, |w| {
            tetfem_io::write_medit(w, mesh, regions.as_deref(), data.face_markers.as_deref())
        })?,
        Format::Gmsh => tetfem_io::write_atomic(path, |w| {
            tetfem_io::write_gmsh41(w, mesh, regions.as_deref(), data.face_markers.as_deref())
        })?,
        Format::Vtu => {
            let mut v = tetfem_io::VtuMesh::from_tet_mesh(mesh);
            if let Some(r) = &regions {
                v.cell_data.push(tetfem_io::VtuArray::int32("region", 1, r.iter().map(|&x| x as i32)));
            }
            tetfem_io::write_atomic(path, |w| tetfem_io::write_vtu_with(w, &v, tetfem_io::VtuEncoding::Binary))?
        }
        Format::Stl => {
            ensure_faces_fit(mesh, path)?;
            let faces = mesh.boundary_faces();
            tetfem_io::write_atomic(path, |w| tetfem_io::write_stl_binary(w, positions, &faces))?
        }
        Format::Voxel => bail!("{}: writing voxel files from tet meshes is not supported", path.display()),
    }
    Ok(())
}

/// Arguments of `tetfem mesh`.
#[derive(Debug, Args)]
pub struct MeshArgs {
    /// Input: a tet mesh (.node/.ele, .mesh, .msh, .vtu, voxel .txt) or an STL surface.
    input: PathBuf,
    /// Output, format by extension: .node (TetGen), .mesh (MEDIT), .msh (Gmsh 4.1), .vtu,
    /// .stl (boundary surface).
    #[arg(short, long)]
    output: PathBuf,
    /// Mesh an STL by voxels of this size (in the STL's unit).
    #[arg(long, conflicts_with_all = ["voxels", "tetgen"])]
    voxel_size: Option<f64>,
    /// Mesh an STL by voxels, this many along its longest side.
    #[arg(long, conflicts_with = "tetgen")]
    voxels: Option<usize>,
    /// Mesh an STL with TetGen, switches as TetGen takes them (e.g. pq1.414a0.1).
    #[arg(long)]
    tetgen: Option<String>,
    /// No report on stderr.
    #[arg(long, short)]
    quiet: bool,
}

/// `tetfem mesh`: converts or meshes.
pub fn mesh_command(args: &MeshArgs) -> Result<ExitCode> {
    let format = format_of(&args.input)?;
    let how = match (args.voxel_size, args.voxels, &args.tetgen) {
        (Some(s), _, _) => Some(SurfaceMeshing::VoxelSize(s)),
        (_, Some(n), _) => Some(SurfaceMeshing::Voxels(n)),
        (_, _, Some(t)) => Some(SurfaceMeshing::Tetgen(t.clone())),
        _ => None,
    };
    let data = match (format, how) {
        (Format::Stl, Some(how)) => {
            let (data, report) = mesh_stl(&args.input, &how)?;
            if !args.quiet {
                errln!(
                    "{}: {} vertices, {} tets in {:.3} s; volume {:.6e} against the surface's {:.6e} ({:+.3} %)",
                    report.method,
                    data.mesh.num_vertices(),
                    data.mesh.num_tets(),
                    report.seconds,
                    report.mesh_volume,
                    report.surface_volume,
                    100.0 * report.relative_volume_error
                );
            }
            data
        }
        (Format::Stl, None) => bail!(
            "{}: an STL surface needs a meshing method: --voxel-size S, --voxels N or --tetgen SWITCHES",
            args.input.display()
        ),
        (_, Some(_)) => {
            bail!("--voxel-size, --voxels and --tetgen mesh STL surfaces; {} is a tet mesh", args.input.display())
        }
        (format, None) => read_mesh(&args.input, format)?,
    };
    if !args.quiet {
        for n in &data.notes {
            eprintln!("note: {n}");
        }
    }
    write_mesh(&args.output, &data)?;
    if !args.quiet {
        errln!(
            "wrote {} ({} vertices, {} tets)",
            args.output.display(),
            data.mesh.num_vertices(),
            data.mesh.num_tets()
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// Arguments of `tetfem info`.
#[derive(Debug, Args)]
pub struct InfoArgs {
    /// A tet mesh file.
    mesh: PathBuf,
    /// Print JSON (keys documented in docs/info.md) instead of text.
    #[arg(long)]
    json: bool,
}

/// `tetfem info --json` output; scripts rely on these keys.
#[derive(Debug, Serialize)]
struct Info {
    file: String,
    vertices: usize,
    tets: usize,
    volume: f64,
    bounding_box: [[f64; 3]; 2],
    quality: tetfem_mesh::QualityStats,
    boundary_faces: usize,
    components: usize,
    regions: BTreeMap<String, usize>,
    boundary_markers: BTreeMap<String, usize>,
    notes: Vec<String>,
    problems: Vec<String>,
}

/// `tetfem info`: what a mesh file holds.
pub fn info_command(args: &InfoArgs) -> Result<ExitCode> {
    let data = read_mesh(&args.mesh, format_of(&args.mesh)?)?;
    let mesh = &data.mesh;
    ensure_faces_fit(mesh, &args.mesh)?;
    let (lo, hi) = mesh.bounding_box();
    let usage = mesh.face_usage();
    let mut regions = BTreeMap::new();
    for r in data.regions.iter().flatten() {
        *regions.entry(format!("{r}")).or_insert(0) += 1;
    }
    let mut markers = BTreeMap::new();
    for (_, m) in data.face_markers.iter().flatten() {
        *markers.entry(m.to_string()).or_insert(0) += 1;
    }
    let mut problems = Vec::new();
    if data.report.reoriented > 0 {
        problems.push(format!("{} negatively oriented tets (re-oriented on reading)", data.report.reoriented));
    }
    if !data.report.unreferenced.is_empty() {
        problems.push(format!("{} vertices used by no tet", data.report.unreferenced.len()));
    }
    if usage.nonmanifold > 0 {
        problems.push(format!("{} faces shared by three or more tets", usage.nonmanifold));
    }
    if usage.inconsistent > 0 {
        problems
            .push(format!("{} faces seen with the same orientation by both their tets (overlap)", usage.inconsistent));
    }
    let components = mesh.components().count;
    if components > 1 {
        problems.push(format!("{components} separate parts"));
    }
    let info = Info {
        file: args.mesh.display().to_string(),
        vertices: mesh.num_vertices(),
        tets: mesh.num_tets(),
        volume: mesh.total_volume(),
        bounding_box: [[lo.x, lo.y, lo.z], [hi.x, hi.y, hi.z]],
        quality: mesh.quality(),
        boundary_faces: usage.boundary.len(),
        components,
        regions,
        boundary_markers: markers,
        notes: data.notes.clone(),
        problems,
    };
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&info)?);
    } else {
        let q = &info.quality;
        outln!("{}: {} vertices, {} tets, {} boundary faces", info.file, info.vertices, info.tets, info.boundary_faces);
        outln!(
            "volume {:.8e}, bounding box ({:.6}, {:.6}, {:.6}) to ({:.6}, {:.6}, {:.6})",
            info.volume,
            lo.x,
            lo.y,
            lo.z,
            hi.x,
            hi.y,
            hi.z
        );
        outln!(
            "dihedral angles {:.2}° (tet {}) to {:.2}°; aspect ratio R/(3r) up to {:.3} (tet {}), mean {:.3}",
            q.min_dihedral_deg,
            q.worst_dihedral_tet,
            q.max_dihedral_deg,
            q.max_aspect_ratio,
            q.worst_aspect_tet,
            q.mean_aspect_ratio
        );
        if !info.regions.is_empty() {
            outln!("regions (id: tets): {:?}", info.regions);
        }
        if !info.boundary_markers.is_empty() {
            outln!("boundary markers (id: faces): {:?}", info.boundary_markers);
        }
        for n in &info.notes {
            println!("note: {n}");
        }
        if info.problems.is_empty() {
            outln!("no problems found");
        }
        for p in &info.problems {
            outln!("problem: {p}");
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// One uniform 1:8 refinement of a mesh with its regions and boundary markers.
pub fn refine(data: &MeshData) -> Result<MeshData> {
    let r = data.mesh.refine_uniform();
    let regions = data.regions.as_ref().map(|reg| r.parent_of_tet.iter().map(|&p| reg[p]).collect());
    let face_markers = match &data.face_markers {
        Some(faces) => {
            Some(r.refine_faces(faces).with_context(|| format!("refining the marked faces of {}", data.source))?)
        }
        None => None,
    };
    // Old vertices keep their numbers; new midpoints carry no node marker.
    let node_markers = data.node_markers.as_ref().map(|m| {
        let mut m = m.clone();
        m.resize(r.mesh.num_vertices(), 0);
        m
    });
    Ok(MeshData {
        mesh: r.mesh,
        report: MeshReport::default(),
        node_markers,
        face_markers,
        regions,
        source: format!("{} refined", data.source),
        meshing: None,
        notes: data.notes.clone(),
        ten_node_tets: None,
        first_element_number: None,
        boundary: Default::default(),
    })
}
