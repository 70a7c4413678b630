//! From a scene to a solvable model: the mesh with its file metadata, selections resolved
//! to nodes, faces and elements, materials assigned, fixes and loads turned into DOFs and
//! force vectors, with diagnostics that name what is wrong.

use crate::meshfile::{format_of, mesh_stl, read_mesh, Format, MeshingReport, SurfaceMeshing};
use crate::scene::{AnalysisModel, Component, LoadSpec, MaterialModel, MeshFormat, Scene, SplitSpec};
use crate::selection::Selections;
use anyhow::{bail, Context, Result};
use nalgebra::Vector3;
use std::path::Path;
use std::sync::Arc;
use tetfem_assembly::{Assembler, DofMap, ElementOrder, FollowerPressure, Formulation, PressureFaces};
use tetfem_material::{Lame, Material};
use tetfem_mesh::{box_mesh, BoxSplit, MeshReport, QuadraticNodes, TetMesh};
use tetfem_solve::memory::SystemEstimate;

/// The mesh and what its file said about it.
pub struct MeshData {
    /// The mesh, in metres.
    pub mesh: TetMesh,
    /// What validation repaired or noticed.
    pub report: MeshReport,
    /// TetGen node boundary markers.
    pub node_markers: Option<Vec<i64>>,
    /// TetGen boundary faces with markers.
    pub face_markers: Option<Vec<([usize; 3], i64)>>,
    /// First TetGen region attribute per tet.
    pub regions: Option<Vec<f64>>,
    /// Where it came from, in words.
    pub source: String,
    /// What meshing a surface measured, when the mesh came from an STL.
    pub meshing: Option<MeshingReport>,
    /// What the reader left out or read another way (Gmsh lines skipped, 10-node tets read
    /// by their corners), for the person running it.
    pub notes: Vec<String>,
    /// The file's 10-node tets, which `mesh` holds by their corners (Gmsh files).
    pub ten_node_tets: Option<tetfem_io::TenNodeTets>,
    /// The number a mesh file that numbers its elements gives its first one (TetGen's
    /// `.ele`: 0 or 1), so that messages can name an element as the file does.
    pub first_element_number: Option<usize>,
    /// The mesh's boundary faces, found once when first asked for (see
    /// [`boundary_faces`](Self::boundary_faces)).
    pub boundary: std::sync::OnceLock<Vec<[usize; 3]>>,
}

impl MeshData {
    /// The mesh's boundary faces, oriented outward ([`TetMesh::boundary_faces`]), found
    /// the first time: the surface files, the picture and the summary share them.
    pub fn boundary_faces(&self) -> &[[usize; 3]] {
        self.boundary.get_or_init(|| self.mesh.boundary_faces())
    }
}

/// Stiffness nonzeros of 10-node tets under the continuous pressure, per nonzero of the
/// plain 10-node pattern (an upper estimate; see where it is used).
const CONTINUOUS_PRESSURE_FILL: u64 = 11;

/// Builds the mesh of a scene; file paths are relative to `base`.
pub fn build_mesh(scene: &Scene, base: &Path) -> Result<MeshData> {
    let spec = &scene.mesh;
    // `unit`, `scale` and `translate` are in range: `validate::problems` checked them.
    let unit = spec.unit.metres() * spec.scale;
    let mut meshing = None;
    let mut data = if let Some(grid) = &spec.grid {
        let split = match grid.split {
            SplitSpec::Conforming => BoxSplit::Conforming,
            SplitSpec::Legacy5 => BoxSplit::Legacy5,
            SplitSpec::Kuhn => BoxSplit::Kuhn,
        };
        let (vertices, tets) = tetfem_mesh::memory::box_mesh_counts(grid.vertices);
        crate::memory::ensure_fits(
            format_args!("the [mesh] box of {:?} vertices ({vertices} vertices, {tets} tets)", grid.vertices),
            tetfem_mesh::memory::box_mesh_bytes(grid.vertices),
        )?;
        let mesh = box_mesh(grid.vertices, grid.spacing, split).context("[mesh] box")?;
        MeshData {
            mesh,
            report: MeshReport::default(),
            node_markers: None,
            face_markers: None,
            regions: None,
            source: format!("box {:?} vertices, spacing {}", grid.vertices, grid.spacing),
            meshing: None,
            notes: Vec::new(),
            ten_node_tets: None,
            first_element_number: None,
            boundary: Default::default(),
        }
    } else if let Some(stl) = &spec.stl {
        let how = match (spec.voxel_size, spec.voxels, &spec.tetgen) {
            (Some(size), _, _) => SurfaceMeshing::VoxelSize(size / unit),
            (_, Some(n), _) => SurfaceMeshing::Voxels(n),
            (_, _, Some(t)) => SurfaceMeshing::Tetgen(t.clone()),
            _ => unreachable!("Scene::parse checks one meshing method"),
        };
        let (data, report) = mesh_stl(&base.join(stl), &how)?;
        meshing = Some(report);
        data
    } else {
        let file = base.join(spec.file.as_ref().expect("checked by Scene::parse"));
        let format = match spec.format {
            Some(MeshFormat::Tetgen) => Format::Tetgen,
            Some(MeshFormat::Voxel) => Format::Voxel,
            Some(MeshFormat::Medit) => Format::Medit,
            Some(MeshFormat::Gmsh) => Format::Gmsh,
            Some(MeshFormat::Vtu) => Format::Vtu,
            None => format_of(&file).with_context(|| "[mesh] file: set `format` to say which".to_string())?,
        };
        read_mesh(&file, format)?
    };
    // Volumes go as edge³: a file's or surface's mesh at a scale where they under- or
    // overflow is refused here, naming `scale`, as a box's spacing is by
    // `validate::problems`; checked before the rescaled mesh is built, which would refuse
    // it without naming the key.
    let edge = data.mesh.mean_edge_length() * unit.abs();
    let (lo, hi) = crate::validate::LENGTH_RANGE_M;
    if !(lo..=hi).contains(&edge) {
        bail!(
            "[mesh]: the mesh's mean edge length is {} m (unit = \"{}\", scale = {}): it must lie between {} and \
             {} m, where tet volumes (about edge³ = {} m³) neither under- nor overflow double precision; change \
             `scale`",
            crate::validate::num(edge),
            format!("{:?}", spec.unit).to_lowercase(),
            crate::validate::num(spec.scale),
            crate::validate::num(lo),
            crate::validate::num(hi),
            crate::validate::num(edge.powi(3))
        );
    }
    if unit != 1.0 || spec.translate != [0.0; 3] {
        let t = Vector3::from(spec.translate);
        let vertices = data.mesh.vertices().iter().map(|p| p * unit + t).collect();
        let (mesh, _) =
            TetMesh::new(vertices, data.mesh.tets().to_vec()).context("[mesh] after scale and translate")?;
        data.mesh = mesh;
    }
    data.meshing = meshing;
    if let Some(ten) = data.ten_node_tets {
        data.notes.push(match spec.order {
            2 if ten.is_straight_sided() => "the file's 10-node tets are straight-sided: the 10-node tets of [mesh] \
                 order = 2, with their edge nodes at the edge midpoints, are the file's"
                .to_string(),
            2 => "the file's 10-node tets have curved edges, but tetfem's are straight-sided: see the warning"
                .to_string(),
            _ => format!(
                "[mesh] order = 1: the file's {} 10-node tets are used as 4-node tets; set `order = 2` in [mesh] for \
                 10-node tets",
                ten.count
            ),
        });
    }
    Ok(data)
}

/// Bytes per tet of the boundary faces, which runs, `check`, `info` and STL output compute
/// from a mesh: four faces a tet, each with its sorted key (48 bytes), sorted in place.
pub const FACE_BYTES_PER_TET: u64 = 192;

/// One material as the scene gives it.
pub struct MaterialInfo {
    /// Its name for reports.
    pub name: String,
    /// Its declared model.
    pub model: MaterialModel,
    /// Lamé constants of its linearization at rest (μ₀, and λ = κ − 2μ₀/3).
    pub lame: Lame,
    /// The constitutive model its keys describe.
    pub material: Arc<dyn Material>,
    /// Density, if given.
    pub density: Option<f64>,
}

/// The scene turned into numbers: everything an analysis needs.
pub struct Setup {
    pub materials: Vec<MaterialInfo>,
    pub material_of: Vec<usize>,
    pub dofs: DofMap,
    /// Dead loads (node forces, tractions, spread forces, gravity).
    pub f_ext: Vec<f64>,
    /// Body forces: density per element and acceleration, applied once an assembler exists.
    pub body_forces: Vec<(Vec<f64>, Vector3<f64>)>,
    /// Pressure loads, following the deformed faces.
    pub pressures: FollowerPressure,
    /// Per fix: its selection name and fixed DOFs.
    pub fixes: Vec<(String, Vec<usize>)>,
    /// Per `[[load]]`, in order: what it adds (for loads that vary in time).
    pub load_parts: Vec<LoadPart>,
    pub warnings: Vec<String>,
    /// The edge nodes, for 10-node tets (`[mesh] order = 2`).
    pub quadratic: Option<QuadraticNodes>,
    /// How the elements treat volume change (`[analysis] formulation`).
    pub formulation: Formulation,
}

/// What one `[[load]]` contributes: node forces (sparse), or one body force or one
/// pressure surface (an index into [`Setup::body_forces`] or [`Setup::pressures`]).
#[derive(Debug, Clone, Default)]
pub struct LoadPart {
    /// `(DOF, force)` of node forces, tractions and spread forces.
    pub forces: Vec<(usize, f64)>,
    /// Its body force, if it is gravity.
    pub body_force: Option<usize>,
    /// Its pressure surface, if it is a pressure.
    pub pressure: Option<usize>,
}

/// Resolves materials, fixes and loads.
pub fn build_setup(scene: &Scene, data: &MeshData, base: &Path) -> Result<Setup> {
    let sel = Selections::new(scene, data, base);
    let mesh = &data.mesh;
    let order = if scene.mesh.order == 2 { ElementOrder::Tet10 } else { ElementOrder::Tet4 };
    let formulation = scene.analysis.formulation.to_assembly();
    let (vertices, tets) = (mesh.num_vertices() as u64, mesh.num_tets() as u64);
    let system = SystemEstimate::new(vertices, tets, order);
    let (nonzeros, bytes, pattern) = if formulation == Formulation::Mixed && order == ElementOrder::Tet4 {
        // The averaged nodal volume tet couples each vertex's two-ring: counted, not assumed.
        let threads = threads_available();
        crate::memory::ensure_fits(
            format_args!("counting the two-ring stiffness pattern of {vertices} vertices (mixed 4-node tets)"),
            tetfem_mesh::memory::vertex_couplings_bytes(vertices, tets, threads),
        )?;
        let couplings = tetfem_mesh::memory::vertex_couplings(mesh);
        let (nonzeros, bytes) = crate::memory::nodal_volume_estimate(&system, vertices, tets, &couplings);
        (nonzeros, bytes, ", the mixed 4-node tets' two-ring pattern")
    } else if formulation == Formulation::ContinuousPressure {
        // Every pair of nodes in one vertex's patch couples: measured 7.6, 9.1 and 9.7 times
        // the 10-node pattern on boxes of 5³, 9³ and 13³ vertices, rising towards the
        // interior's value as the boundary's share falls.
        let nonzeros = system.matrix_nonzeros.saturating_mul(CONTINUOUS_PRESSURE_FILL);
        let extra = (nonzeros - system.matrix_nonzeros).saturating_mul(crate::memory::BYTES_PER_NONZERO);
        (nonzeros, system.bytes.saturating_add(extra), ", the continuous pressure's patch pattern")
    } else {
        (system.matrix_nonzeros, system.bytes, "")
    };
    crate::memory::ensure_fits(
        format_args!(
            "the analysis of {vertices} vertices and {tets} tets ({} unknowns, about {nonzeros} stiffness \
             nonzeros{pattern}; the factor comes on top)",
            system.dofs,
        ),
        bytes.max(tets.saturating_mul(FACE_BYTES_PER_TET)),
    )?;
    let mut warnings = Vec::new();
    // Materials: every element exactly one.
    let mut materials = Vec::new();
    let mut material_of = vec![usize::MAX; mesh.num_tets()];
    for (i, m) in scene.material.iter().enumerate() {
        let name = m.name.clone().unwrap_or_else(|| format!("material {}", i + 1));
        let built = m.build().with_context(|| format!("[[material]] \"{name}\""))?;
        if let Some(youngs) = m.youngs.filter(|&e| e < 1e3) {
            warnings.push(format!(
                "material \"{name}\": E = {} Pa is below 1 kPa, softer than any gel; is the unit right (E is in pascals)?",
                crate::validate::num(youngs)
            ));
        }
        let tets = match &m.elements {
            Some(s) => sel.elements(s, &format!("material \"{name}\""))?,
            None => (0..mesh.num_tets()).collect(),
        };
        for t in tets {
            if material_of[t] != usize::MAX {
                bail!(
                    "element {t} gets two materials, \"{}\" and \"{name}\": material selections must not overlap",
                    scene.material[material_of[t]]
                        .name
                        .clone()
                        .unwrap_or_else(|| format!("material {}", material_of[t] + 1))
                );
            }
            material_of[t] = i;
        }
        materials.push(MaterialInfo {
            name,
            model: m.model,
            lame: built.lame,
            material: built.material,
            density: m.density,
        });
    }
    let gaps: Vec<usize> = (0..mesh.num_tets()).filter(|&t| material_of[t] == usize::MAX).collect();
    if !gaps.is_empty() {
        bail!(
            "{} elements have no material (first: {:?}); give a [[material]] without `elements` or cover them",
            gaps.len(),
            &gaps[..gaps.len().min(10)]
        );
    }
    // Fixes.
    if scene.fix.is_empty() {
        bail!("the scene has no [[fix]]: the body is free to move rigidly; hold at least one side");
    }
    let quadratic = (scene.mesh.order == 2).then(|| QuadraticNodes::new(mesh));
    let n = 3 * quadratic.as_ref().map_or(mesh.num_vertices(), QuadraticNodes::num_nodes);
    let mut fixed: Vec<(usize, f64)> = Vec::new();
    let mut fixes = Vec::new();
    // Who prescribed each DOF, and to what: a DOF holds one value, and DofMap would keep
    // the last one silently.
    let mut holder: Vec<Option<(usize, f64)>> = vec![None; n];
    let mut hold = |d: usize, value: f64, by: usize| -> Result<()> {
        match holder[d] {
            Some((first, w)) if w != value => {
                let what = |i: usize| match scene.fix.get(i) {
                    Some(f) => format!("[[fix]] number {} (selection \"{}\")", i + 1, f.selection),
                    None => "tetfem, as the node belongs to no tet,".to_string(),
                };
                bail!(
                    "{} prescribes u{} = {} m at node {}, but {} prescribes {} m there: a displacement component \
                     holds one value; make the fixes' selections disjoint or their displacements agree",
                    what(by),
                    ["x", "y", "z"][d % 3],
                    crate::validate::num(value),
                    d / 3,
                    what(first),
                    crate::validate::num(w)
                );
            }
            Some(_) => Ok(()),
            None => {
                holder[d] = Some((by, value));
                Ok(())
            }
        }
    };
    for (i, f) in scene.fix.iter().enumerate() {
        let nodes = sel.dof_nodes(&f.selection, "a [[fix]]", quadratic.as_ref())?;
        let mut dofs = Vec::new();
        for &v in &nodes {
            for c in &f.components {
                let k = match c {
                    Component::X => 0,
                    Component::Y => 1,
                    Component::Z => 2,
                };
                hold(3 * v + k, f.displacement[k], i)?;
                fixed.push((3 * v + k, f.displacement[k]));
                dofs.push(3 * v + k);
            }
        }
        fixes.push((f.selection.clone(), dofs));
    }
    // Vertices no tet uses carry no stiffness: hold them so K stays definite.
    for &v in &data.report.unreferenced {
        for c in 0..3 {
            hold(3 * v + c, 0.0, usize::MAX)?;
        }
        fixed.extend((0..3).map(|c| (3 * v + c, 0.0)));
    }
    if !data.report.unreferenced.is_empty() {
        warnings.push(format!(
            "{} vertices belong to no tet (first: {}); they are held in place",
            data.report.unreferenced.len(),
            data.report.unreferenced[0]
        ));
    }
    let dofs = DofMap::new(n, fixed)?;
    // Loads.
    let mut f_ext = vec![0.0; n];
    let mut pressures = FollowerPressure::new();
    let mut body_forces = Vec::new();
    let positions: Vec<f64> = match &quadratic {
        Some(q) => q.positions(mesh),
        None => mesh.vertices().to_vec(),
    }
    .iter()
    .flat_map(|p| [p.x, p.y, p.z])
    .collect();
    let mut load_parts = Vec::with_capacity(scene.load.len());
    let mut piece = vec![0.0; n];
    for (i, l) in scene.load.iter().enumerate() {
        let user = format!("[[load]] number {}", i + 1);
        let (surfaces, bodies) = (pressures.len(), body_forces.len());
        piece.iter_mut().for_each(|v| *v = 0.0);
        apply_load(
            l,
            &sel,
            &user,
            data,
            &materials,
            &material_of,
            (&positions, quadratic.as_ref()),
            &mut piece,
            &mut pressures,
            &mut body_forces,
        )?;
        let forces: Vec<(usize, f64)> = (0..n).filter(|&d| piece[d] != 0.0).map(|d| (d, piece[d])).collect();
        for &(d, f) in &forces {
            f_ext[d] += f;
        }
        let on_fixed = forces.iter().filter(|&&(d, _)| dofs.is_fixed(d)).count();
        load_parts.push(LoadPart {
            forces,
            body_force: (body_forces.len() > bodies).then_some(bodies),
            pressure: (pressures.len() > surfaces).then_some(surfaces),
        });
        if on_fixed > 0 {
            warnings.push(format!(
                "{user} acts on {on_fixed} fixed DOFs: that part goes straight into the supports' reactions"
            ));
        }
    }
    if let Some(ten) = data.ten_node_tets.filter(|t| scene.mesh.order == 2 && !t.is_straight_sided()) {
        warnings.push(format!(
            "the file's 10-node tets have curved edges (an edge node lies {:.3e} of its edge's length off the \
             midpoint, element {}), but tetfem's 10-node tets put their edge nodes at the midpoints: the geometry \
             is that of the straight-sided tets on the file's corners",
            ten.max_offset, ten.worst_element
        ));
    }
    if let Some(w) = sliver_warning(data) {
        warnings.push(w);
    }
    let (lo, hi) = mesh.bounding_box();
    let size = (hi - lo).norm();
    if size > 100.0 {
        warnings.push(format!("the mesh is {size:.1} m across: is the unit right (`unit = \"mm\"` in [mesh])?"));
    }
    if size < 1e-4 {
        warnings.push(format!("the mesh is {size:.2e} m across: is the unit right?"));
    }
    Ok(Setup {
        materials,
        material_of,
        dofs,
        f_ext,
        pressures,
        body_forces,
        fixes,
        load_parts,
        warnings,
        quadratic,
        formulation,
    })
}

/// A tet with a dihedral angle below this many degrees is nearly flat (a sliver, cap or
/// needle). TetGen's quality meshes (`-q1.414`) keep every angle far above it; such a tet
/// comes from a mesh made without quality switches or edited by hand.
pub const SLIVER_DIHEDRAL_DEG: f64 = 1.0;

/// The warning for the mesh's nearly flat tets, if it has any: how many, the worst (its
/// index, and its number in a file that numbers elements) with its angle and volume, and
/// the remedy. They are accepted (TetMesh refuses only tets flat to roundoff), but their
/// stiffness grows as 1/angle, which costs the solve digits and makes their stresses
/// unreliable.
fn sliver_warning(data: &MeshData) -> Option<String> {
    let mesh = &data.mesh;
    let mut count = 0usize;
    let mut worst = (0, f64::INFINITY);
    for (t, angle) in mesh.min_dihedral_angles().into_iter().enumerate() {
        let angle = angle.to_degrees();
        if angle < SLIVER_DIHEDRAL_DEG {
            count += 1;
            if angle < worst.1 {
                worst = (t, angle);
            }
        }
    }
    if count == 0 {
        return None;
    }
    let (t, angle) = worst;
    let file_number = match data.first_element_number {
        Some(first) => format!(", number {} in the mesh file", first + t),
        None => String::new(),
    };
    let angle = if angle >= 1e-3 { format!("{angle:.4}°") } else { format!("{angle:.3e}°") };
    Some(format!(
        "{count} {} nearly flat, with a dihedral angle below {SLIVER_DIHEDRAL_DEG}° (slivers, caps or needles); the \
         worst is element {t}{file_number}: {angle}, volume {:.3e} m³. Their stiffness grows without bound as they \
         flatten: the system is ill-conditioned, the solve loses digits and their stresses are unreliable. Remesh with \
         TetGen's quality switches (`tetgen -pq1.414` on the surface, or `tetgen = \"pq1.414\"` in [mesh] for an \
         STL)",
        if count == 1 { "element is" } else { "elements are" },
        mesh.tet_volume(t)
    ))
}

#[allow(clippy::too_many_arguments)]
fn apply_load(
    l: &LoadSpec,
    sel: &Selections<'_>,
    user: &str,
    data: &MeshData,
    materials: &[MaterialInfo],
    material_of: &[usize],
    (positions, quadratic): (&[f64], Option<&QuadraticNodes>),
    f_ext: &mut [f64],
    pressures: &mut FollowerPressure,
    body_forces: &mut Vec<(Vec<f64>, Vector3<f64>)>,
) -> Result<()> {
    let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
    // A constant traction on flat faces: P1 shares it among the corners, P2 among the edge
    // nodes (∫N dA is zero at a 6-node triangle's corners).
    let traction_load = |faces: &[[usize; 3]], t: Vector3<f64>, f_ext: &mut [f64]| -> Result<()> {
        match quadratic {
            None => tetfem_assembly::surface_traction_load(positions, faces, t, f_ext),
            Some(q) => {
                let six = six_node_faces(&data.mesh, q, faces, user)?;
                tetfem_assembly::quadratic_surface_traction_load(positions, &six, t, f_ext)
            }
        }
        Ok(())
    };
    if let Some(force) = l.node_force {
        if !finite(&force) {
            bail!("{user}: node_force must be finite, got {force:?}");
        }
        for v in sel.nodes(l.selection.as_deref().unwrap_or_default(), user)? {
            for c in 0..3 {
                f_ext[3 * v + c] += force[c];
            }
        }
    } else if let Some(total) = l.total_force {
        if !finite(&total) {
            bail!("{user}: total_force must be finite, got {total:?}");
        }
        let faces = sel.faces(l.selection.as_deref().unwrap_or_default(), user)?;
        let area = tetfem_assembly::surface_area(positions, &faces);
        traction_load(&faces, Vector3::from(total) / area, f_ext)?;
    } else if let Some(t) = l.traction {
        if !finite(&t) {
            bail!("{user}: traction must be finite, got {t:?}");
        }
        let faces = sel.faces(l.selection.as_deref().unwrap_or_default(), user)?;
        traction_load(&faces, Vector3::from(t), f_ext)?;
    } else if let Some(p) = l.pressure {
        if !p.is_finite() {
            bail!("{user}: pressure must be finite, got {p}");
        }
        let faces = sel.faces(l.selection.as_deref().unwrap_or_default(), user)?;
        let faces = match quadratic {
            None => PressureFaces::Linear(faces),
            Some(q) => PressureFaces::Quadratic(six_node_faces(&data.mesh, q, &faces, user)?),
        };
        pressures.push(faces, p);
    } else if let Some(g) = l.gravity {
        if !finite(&g) {
            bail!("{user}: gravity must be finite, got {g:?}");
        }
        let tets = match &l.selection {
            Some(s) => sel.elements(s, user)?,
            None => (0..data.mesh.num_tets()).collect(),
        };
        let mut density = vec![0.0; data.mesh.num_tets()];
        for t in tets {
            let m = &materials[material_of[t]];
            density[t] = m.density.with_context(|| {
                format!("{user} (gravity) acts on element {t} of material \"{}\", which has no `density`", m.name)
            })?;
        }
        body_forces.push((density, Vector3::from(g)));
    }
    Ok(())
}

/// The 6-node faces of triangles for 10-node tets, the error naming the load.
fn six_node_faces(mesh: &TetMesh, q: &QuadraticNodes, faces: &[[usize; 3]], user: &str) -> Result<Vec<[usize; 6]>> {
    q.six_node_faces(mesh, faces).map_err(|e| anyhow::anyhow!("{user}: {e}"))
}

impl Setup {
    /// All dead loads: node forces, tractions, spread forces and body forces.
    pub fn dead_load(&self, asm: &Assembler) -> Vec<f64> {
        let mut f = self.f_ext.clone();
        for (density, g) in &self.body_forces {
            tetfem_assembly::body_force_load(asm, density, *g, &mut f);
        }
        f
    }
}

/// The assembler for an analysis, with the scene's formulation: linear analyses use every
/// material's linearization ([`Material::linearized`]).
pub fn assembler_for(data: &MeshData, setup: &Setup, analysis: AnalysisModel) -> Result<Assembler> {
    let models: Vec<Arc<dyn Material>> = setup
        .materials
        .iter()
        .map(|m| -> Arc<dyn Material> {
            let model = Arc::clone(&m.material);
            match analysis {
                AnalysisModel::Linear => Arc::new(model.linearized()),
                AnalysisModel::Nonlinear => model,
            }
        })
        .collect();
    let asm = match &setup.quadratic {
        None => Assembler::with_materials(&data.mesh, models, setup.material_of.clone())?,
        Some(q) => Assembler::quadratic(&data.mesh, q, models, setup.material_of.clone())?,
    };
    let mut asm = asm.with_formulation(setup.formulation)?;
    // Body forces have a share on the interior DOFs of 10-node mixed tets (their bubbles),
    // which the condensation passes on to the nodes.
    if asm.has_interior_dofs() && !setup.body_forces.is_empty() {
        let mut interior = Vec::new();
        for (density, g) in &setup.body_forces {
            tetfem_assembly::interior_body_force_load(&asm, density, *g, &mut interior);
        }
        asm.set_interior_loads(interior);
    }
    Ok(asm)
}

/// The threads the libraries run on (rayon's default), for what each thread allocates.
fn threads_available() -> u64 {
    std::thread::available_parallelism().map_or(1, |n| n.get() as u64)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix3;
    use tetfem_material::{Compressibility, MooneyRivlin, Ogden, Yeoh};

    /// Builds the setup of a one-material box scene whose `[[material]]` body is `keys`.
    fn built(keys: &str) -> Arc<dyn Material> {
        let text = format!(
            "[mesh]\nbox = {{ vertices = [2, 2, 2], spacing = 0.1 }}\n[selection.left]\nside = \"x_min\"\n\
             [[material]]\n{keys}\n[[fix]]\nselection = \"left\"\n"
        );
        let scene = Scene::parse(&text, "test.toml").unwrap();
        let data = build_mesh(&scene, Path::new(".")).unwrap();
        let setup = build_setup(&scene, &data, Path::new(".")).unwrap();
        Arc::clone(&setup.materials[0].material)
    }

    #[test]
    fn each_rubber_scene_builds_the_model_its_keys_name() {
        let f = Matrix3::new(1.3, 0.1, 0.0, -0.05, 0.9, 0.02, 0.0, 0.1, 0.85);
        let cases: [(&str, Box<dyn Material>); 4] = [
            (
                "model = \"mooney_rivlin\"\nc10 = 1.2e5\nc01 = 3e4\npoisson = 0.49",
                Box::new(MooneyRivlin::new(1.2e5, 3e4, Compressibility::Poisson(0.49)).unwrap()),
            ),
            (
                "model = \"yeoh\"\nc10 = 5.1e3\nc20 = 150\nc30 = 2\nbulk = 1.02e7",
                Box::new(Yeoh::new(5.1e3, 150.0, 2.0, Compressibility::Bulk(1.02e7)).unwrap()),
            ),
            (
                "model = \"yeoh\"\nc10 = 5.1e3\nbulk = 1.02e7",
                Box::new(Yeoh::new(5.1e3, 0.0, 0.0, Compressibility::Bulk(1.02e7)).unwrap()),
            ),
            (
                "model = \"ogden\"\nmu = [4e5, 3e3, -1e4]\nalpha = [1.3, 5, -2]\npoisson = 0.45",
                Box::new(Ogden::new(&[4e5, 3e3, -1e4], &[1.3, 5.0, -2.0], Compressibility::Poisson(0.45)).unwrap()),
            ),
        ];
        for (keys, direct) in cases {
            let m = built(keys);
            let (a, b) = (m.energy_density(&f), direct.energy_density(&f));
            assert!(b.abs() > 1.0, "{keys}: the strain is large enough to tell models apart");
            assert_eq!(a, b, "{keys}");
            assert_eq!(m.linearized().lame(), direct.linearized().lame(), "{keys}");
        }
        // The defaults differ from a given C₂₀: the Yeoh keys are not ignored.
        let with = built("model = \"yeoh\"\nc10 = 5.1e3\nc20 = 150\nbulk = 1.02e7");
        let without = built("model = \"yeoh\"\nc10 = 5.1e3\nbulk = 1.02e7");
        assert!((with.energy_density(&f) - without.energy_density(&f)).abs() > 1.0);
    }
}
