use crate::IoError;
use tetfem_mesh::{MeshError, MeshReport, TetMesh, Vector3};

/// A tet mesh read together with its region and boundary tags, from a MEDIT `.mesh` file
/// ([`parse_medit`](crate::parse_medit)) or a Gmsh `.msh` file ([`parse_gmsh`](crate::parse_gmsh)).
#[derive(Debug, Clone, PartialEq)]
pub struct TaggedMesh {
    /// The validated mesh, vertex indices 0-based. Tets that were negatively oriented in
    /// the file have their last two vertices swapped (see [`TetMesh::new`]).
    pub mesh: TetMesh,
    /// What validation repaired or noticed. Vertices that only boundary triangles use are
    /// listed as unreferenced.
    pub report: MeshReport,
    /// Per tet, its region: the MEDIT tet reference, or the Gmsh physical group of its
    /// volume entity (0 where the entity is in no physical group).
    pub tet_regions: Vec<i64>,
    /// Boundary triangles (0-based vertices, in the file's winding) with their tag: the
    /// MEDIT triangle reference, or the Gmsh physical group of their surface entity.
    pub boundary: Vec<([usize; 3], i64)>,
    /// Per vertex, its MEDIT reference; `None` for Gmsh files, whose nodes have none.
    pub vertex_refs: Option<Vec<i64>>,
    /// Per vertex, its number in the file: its 1-based position in a MEDIT `Vertices`
    /// section, or its Gmsh node tag.
    pub vertex_ids: Vec<u64>,
    /// Gmsh only: per tet, the tag of its elementary volume entity (what Gmsh writes as the
    /// reference of a MEDIT file by default, see [`parse_medit`](crate::parse_medit)).
    pub tet_entities: Option<Vec<i64>>,
    /// Gmsh only: per entry of [`boundary`](Self::boundary), the tag of its elementary
    /// surface entity.
    pub boundary_entities: Option<Vec<i64>>,
    /// Notes about what the reader left out, e.g. `skipped 120 line elements (type 1)`.
    pub skipped: Vec<String>,
    /// Gmsh only: the file's 10-node tets, which [`mesh`](Self::mesh) holds as 4-node tets
    /// on their corners; `None` where the file has none.
    pub ten_node_tets: Option<TenNodeTets>,
}

/// The 10-node tets (Gmsh type 11) of a file, read as 4-node tets on their corners.
///
/// A program that wants 10-node tets puts their edge nodes back: where they lie at the edge
/// midpoints (`max_offset` within roundoff), nodes at the midpoints of the corner mesh's
/// edges are the file's; where they do not, the file's elements have curved edges, which
/// straight-sided 10-node tets only approximate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TenNodeTets {
    /// How many tets of the mesh were 10-node tets in the file.
    pub count: usize,
    /// The largest distance of an edge node from the midpoint of its edge, relative to the
    /// edge's length: 0 (to roundoff) for straight-sided elements.
    pub max_offset: f64,
    /// The element tag, as in the file, of the tet with that largest offset.
    pub worst_element: u64,
}

impl TenNodeTets {
    /// Edge nodes closer to their edge's midpoint than this fraction of the edge's length
    /// are at the midpoint: Gmsh writes 17 significant digits, so a midpoint it computed is
    /// off by roundoff alone.
    pub const MIDPOINT_TOLERANCE: f64 = 1e-9;

    /// Whether every edge node lies at its edge's midpoint (within
    /// [`MIDPOINT_TOLERANCE`](Self::MIDPOINT_TOLERANCE)), so that the elements are the
    /// straight-sided 10-node tets of their corners.
    pub fn is_straight_sided(&self) -> bool {
        self.max_offset <= Self::MIDPOINT_TOLERANCE
    }
}

/// What a reader collected, before unused vertices are dropped and the mesh is validated.
pub(crate) struct Parts {
    pub positions: Vec<Vector3<f64>>,
    pub vertex_ids: Vec<u64>,
    pub vertex_refs: Option<Vec<i64>>,
    pub tets: Vec<[usize; 4]>,
    pub tet_regions: Vec<i64>,
    pub tet_entities: Option<Vec<i64>>,
    pub boundary: Vec<([usize; 3], i64)>,
    pub boundary_entities: Option<Vec<i64>>,
    pub skipped: Vec<String>,
    pub ten_node_tets: Option<TenNodeTets>,
}

impl Parts {
    /// Drops the vertices that no tet and no boundary triangle uses, keeping the others in
    /// file order, and renumbers the elements to match.
    pub fn drop_unused(&mut self) {
        let mut new_index = vec![usize::MAX; self.positions.len()];
        for &v in self.tets.iter().flatten().chain(self.boundary.iter().flat_map(|(f, _)| f)) {
            new_index[v] = 0;
        }
        let mut kept = 0;
        for slot in &mut new_index {
            if *slot == 0 {
                *slot = kept;
                kept += 1;
            }
        }
        if kept == self.positions.len() {
            return;
        }
        retain_kept(&mut self.positions, &new_index);
        retain_kept(&mut self.vertex_ids, &new_index);
        if let Some(refs) = &mut self.vertex_refs {
            retain_kept(refs, &new_index);
        }
        for v in self.tets.iter_mut().flatten().chain(self.boundary.iter_mut().flat_map(|(f, _)| f)) {
            *v = new_index[*v];
        }
    }

    /// Validates the mesh; `locate` turns a mesh error into an error naming the file.
    pub fn build(self, locate: impl FnOnce(MeshError) -> IoError) -> Result<TaggedMesh, IoError> {
        let (mesh, report) = TetMesh::new(self.positions, self.tets).map_err(locate)?;
        Ok(TaggedMesh {
            mesh,
            report,
            tet_regions: self.tet_regions,
            boundary: self.boundary,
            vertex_refs: self.vertex_refs,
            vertex_ids: self.vertex_ids,
            tet_entities: self.tet_entities,
            boundary_entities: self.boundary_entities,
            skipped: self.skipped,
            ten_node_tets: self.ten_node_tets,
        })
    }
}

/// Keeps the entries whose vertex has a new index.
fn retain_kept<T>(values: &mut Vec<T>, new_index: &[usize]) {
    let mut i = 0;
    values.retain(|_| {
        i += 1;
        new_index.get(i - 1).is_some_and(|&n| n != usize::MAX)
    });
}

/// The tet a mesh error is about, if it concerns a single tet.
pub(crate) fn error_tet(error: &MeshError) -> Option<usize> {
    match *error {
        MeshError::IndexOutOfRange { tet, .. }
        | MeshError::RepeatedVertex { tet, .. }
        | MeshError::DegenerateTet { tet, .. }
        | MeshError::VolumeOutOfRange { tet, .. } => Some(tet),
        _ => None,
    }
}

/// Checks the arguments shared by the tagged-mesh writers.
pub(crate) fn check_tags(
    mesh: &TetMesh,
    tet_regions: Option<&[i64]>,
    boundary: Option<&[([usize; 3], i64)]>,
) -> std::io::Result<()> {
    let invalid = |msg: String| std::io::Error::new(std::io::ErrorKind::InvalidInput, msg);
    if let Some(regions) = tet_regions {
        if regions.len() != mesh.num_tets() {
            return Err(invalid(format!("{} tet regions for {} tets", regions.len(), mesh.num_tets())));
        }
    }
    let n = mesh.num_vertices();
    for (i, (face, _)) in boundary.unwrap_or(&[]).iter().enumerate() {
        if face.iter().any(|&v| v >= n) {
            return Err(invalid(format!("boundary triangle {i} {face:?} is out of range for {n} vertices")));
        }
        // The readers refuse such a triangle, so no file may hold one.
        if face[0] == face[1] || face[0] == face[2] || face[1] == face[2] {
            return Err(invalid(format!("boundary triangle {i} {face:?} uses a vertex twice")));
        }
    }
    Ok(())
}
