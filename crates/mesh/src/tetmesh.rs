use nalgebra::Vector3;

/// A tet whose `|6 V|` is at most this fraction of `ℓ³`, with `ℓ` the smaller of the mesh's
/// mean edge length and the tet's own longest edge, is rejected as degenerate: flat at
/// roundoff level for the mesh, and not merely small (a graded mesh's fine tets pass).
///
/// A regular tet has `6 V ≈ 0.71 ℓ³`; slivers of real meshes stay many orders of
/// magnitude above this bound, while four coplanar points give `6 V` at roundoff level
/// (about `1e-16 ℓ³`).
pub const DEGENERATE_VOLUME_TOLERANCE: f64 = 1e-12;

/// Mean edge lengths a mesh may have. Outside, a regular tet's volume (about ℓ³/8.5) leaves
/// [`MIN_TET_VOLUME`]..=[`MAX_TET_VOLUME`], and a little further an edge's squared length,
/// and with it every area, volume and quality measure, under- or overflows double
/// precision. Checked first, so that a mesh at the wrong scale is told so as a whole.
pub const MEASURABLE_EDGE_RANGE: (f64, f64) = (1e-99, 1e96);
/// The smallest tet volume tetfem computes with. Smaller volumes (edges below about
/// `1e-100` in the mesh's unit) leave too little of the `f64` range for the squares and
/// products of the assembly: they underflow into subnormal numbers or zero. Real parts, a
/// nanometre cube (`1e-27 m³`) among them, are far above this in any unit.
pub const MIN_TET_VOLUME: f64 = 1e-300;

/// The largest tet volume tetfem computes with. Larger volumes (edges above about `1e96`)
/// leave too little of the `f64` range for sums of volumes and for energies (volume times
/// stiffness), which would overflow to infinity.
pub const MAX_TET_VOLUME: f64 = 1e290;

/// Why a set of vertices and tets is not a usable tet mesh.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum MeshError {
    /// The mesh has no vertices or no tets.
    #[error("the mesh is empty ({vertices} vertices, {tets} tets)")]
    Empty {
        /// Number of vertices given.
        vertices: usize,
        /// Number of tets given.
        tets: usize,
    },
    /// A vertex coordinate is NaN or infinite.
    #[error("vertex {vertex} has a non-finite coordinate ({x}, {y}, {z})")]
    NonFiniteCoordinate {
        /// Index of the vertex (0-based).
        vertex: usize,
        /// Its x coordinate.
        x: f64,
        /// Its y coordinate.
        y: f64,
        /// Its z coordinate.
        z: f64,
    },
    /// A tet refers to a vertex that does not exist.
    #[error("tet {tet} refers to vertex {index}, but the mesh has only {num_vertices} vertices (0-based indices)")]
    IndexOutOfRange {
        /// Index of the tet (0-based).
        tet: usize,
        /// The offending vertex index.
        index: usize,
        /// Number of vertices in the mesh.
        num_vertices: usize,
    },
    /// A tet uses the same vertex twice.
    #[error("tet {tet} uses vertex {vertex} more than once")]
    RepeatedVertex {
        /// Index of the tet (0-based).
        tet: usize,
        /// The repeated vertex.
        vertex: usize,
    },
    /// A tet has zero or near-zero volume (relative to the cube of the smaller of the mesh's
    /// mean edge length and the tet's own longest edge).
    #[error("tet {tet} is degenerate: volume {volume:e} is below {threshold:e} ({count} degenerate tets in all)")]
    DegenerateTet {
        /// Index of the first degenerate tet (0-based).
        tet: usize,
        /// Its signed volume.
        volume: f64,
        /// The volume below which a tet counts as degenerate.
        threshold: f64,
        /// How many tets of the mesh are degenerate.
        count: usize,
    },
    /// The mesh is too large or too small to measure in double precision (see
    /// [`MEASURABLE_EDGE_RANGE`]).
    #[error(
        "the mesh's mean edge length is {mean_edge:e} (vertex {vertex} lies at {coordinate:e}): lengths, areas and \
         volumes at that scale under- or overflow double precision; allowed: mean edge lengths from {lo:e} to \
         {hi:e} (rescale the coordinates)",
        lo = MEASURABLE_EDGE_RANGE.0,
        hi = MEASURABLE_EDGE_RANGE.1
    )]
    ScaleOutOfRange {
        /// The mean edge length computed (infinite or zero where it over- or underflowed).
        mean_edge: f64,
        /// The vertex with the largest coordinate magnitude.
        vertex: usize,
        /// That coordinate.
        coordinate: f64,
    },
    /// A tet's volume lies outside [`MIN_TET_VOLUME`]..=[`MAX_TET_VOLUME`] (or is not a
    /// number): the coordinates are too small or too large for the arithmetic.
    #[error(
        "tet {tet} has volume {volume:e}, outside the volumes tetfem computes with ({min:e} to {max:e}): the \
         coordinates are too {which} (is the unit right?)",
        min = MIN_TET_VOLUME,
        max = MAX_TET_VOLUME,
        which = if *.volume > MAX_TET_VOLUME || .volume.is_nan() { "large" } else { "small" }
    )]
    VolumeOutOfRange {
        /// Index of the first such tet (0-based).
        tet: usize,
        /// Its volume, as computed (possibly infinite, zero or NaN).
        volume: f64,
    },
    /// Grid parameters of a generated mesh are unusable.
    #[error("invalid grid: {reason}")]
    InvalidGrid {
        /// What is wrong, in words.
        reason: String,
    },
    /// A selection [`Region`](crate::Region) is malformed (an inverted box, a negative
    /// radius, a zero normal, a non-finite parameter, or a node index out of range).
    #[error("invalid region: {reason}")]
    InvalidRegion {
        /// What is wrong, in words.
        reason: String,
    },
    /// A surface to voxelize has no triangles.
    #[error("the surface is empty ({vertices} vertices, {triangles} triangles)")]
    EmptySurface {
        /// Number of vertices given.
        vertices: usize,
        /// Number of triangles given.
        triangles: usize,
    },
    /// A surface triangle refers to a vertex that does not exist.
    #[error(
        "triangle {triangle} refers to vertex {index}, but the surface has only {num_vertices} vertices (0-based indices)"
    )]
    TriangleIndexOutOfRange {
        /// Index of the triangle (0-based).
        triangle: usize,
        /// The offending vertex index.
        index: usize,
        /// Number of vertices of the surface.
        num_vertices: usize,
    },
    /// A surface's bounding box has zero (or non-finite) size along some axis, so it cannot
    /// enclose a volume.
    #[error("the surface's bounding box {min:?} – {max:?} has zero or non-finite size along an axis")]
    DegenerateBoundingBox {
        /// Lowest corner of the box.
        min: [f64; 3],
        /// Highest corner of the box.
        max: [f64; 3],
    },
    /// A voxel resolution is unusable.
    #[error("invalid voxel resolution {resolution:?}: the size must be positive and finite, the count at least 1")]
    InvalidResolution {
        /// The resolution given.
        resolution: crate::VoxelResolution,
    },
    /// A voxel grid would have more voxels than allowed.
    #[error("the voxel grid would have {requested:e} voxels, more than the limit of {limit}")]
    TooManyVoxels {
        /// Number of voxels the resolution asks for.
        requested: f64,
        /// The most voxels allowed ([`MAX_VOXELS`](crate::MAX_VOXELS)).
        limit: usize,
    },
    /// A surface encloses no volume even with its holes closed (an open sheet, say).
    #[error("the surface encloses no volume (signed volume {volume:e} with its holes capped)")]
    NoEnclosedVolume {
        /// The enclosed volume found.
        volume: f64,
    },
    /// A surface that `tetfem_tetgen::tetrahedralize` will not hand to TetGen, or that TetGen
    /// could not mesh: open, not manifold, inconsistently oriented, self-intersecting, degenerate, or with
    /// non-finite coordinates.
    #[error(
        "{reason}. TetGen needs a closed, manifold, non-self-intersecting surface; mesh it by voxels instead \
         (`--voxel-size` / `voxel_size =`)"
    )]
    InvalidSurface {
        /// What is wrong, in words, naming the first offending triangle, edge or vertex.
        reason: String,
    },
    /// TetGen, through the tritet crate, reported an error of its own.
    #[error("TetGen failed: {message}; mesh the surface by voxels instead (`--voxel-size` / `voxel_size =`)")]
    TetgenFailed {
        /// tritet's message.
        message: String,
    },
    /// TetGen switches that cannot be parsed, or TetGen options out of their range.
    #[error("invalid TetGen options: {reason}")]
    InvalidTetgenOptions {
        /// What is wrong, in words.
        reason: String,
    },
}

/// What validation repaired or noticed without rejecting the mesh.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct MeshReport {
    /// Number of negatively oriented tets that were re-oriented (last two vertices swapped).
    pub reoriented: usize,
    /// Vertices that no tet uses. They stay in the mesh (indices are kept) but carry no
    /// stiffness, so a solver must leave them out or fix them.
    pub unreferenced: Vec<usize>,
}

/// A validated, positively oriented mesh of 4-node tetrahedra.
#[derive(Debug, Clone, PartialEq)]
pub struct TetMesh {
    vertices: Vec<Vector3<f64>>,
    tets: Vec<[usize; 4]>,
}

/// Six times the signed volume of the tet `(a, b, c, d)`.
pub(crate) fn six_volume(a: &Vector3<f64>, b: &Vector3<f64>, c: &Vector3<f64>, d: &Vector3<f64>) -> f64 {
    (b - a).cross(&(c - a)).dot(&(d - a))
}

impl TetMesh {
    /// Validates `vertices` and `tets` and builds a mesh.
    ///
    /// Negatively oriented tets are re-oriented by swapping their last two vertices, and
    /// counted in the returned [`MeshReport`], which also lists unreferenced vertices.
    ///
    /// # Errors
    /// [`MeshError`] for an empty mesh, a non-finite coordinate, an out-of-range or
    /// repeated vertex index, a degenerate tet (see [`DEGENERATE_VOLUME_TOLERANCE`]), or a
    /// tet whose volume is outside [`MIN_TET_VOLUME`]..=[`MAX_TET_VOLUME`]; the error names
    /// the first offending vertex or tet.
    pub fn new(vertices: Vec<Vector3<f64>>, mut tets: Vec<[usize; 4]>) -> Result<(Self, MeshReport), MeshError> {
        if vertices.is_empty() || tets.is_empty() {
            return Err(MeshError::Empty { vertices: vertices.len(), tets: tets.len() });
        }
        if let Some((vertex, p)) = vertices.iter().enumerate().find(|(_, p)| !p.iter().all(|c| c.is_finite())) {
            return Err(MeshError::NonFiniteCoordinate { vertex, x: p.x, y: p.y, z: p.z });
        }
        let n = vertices.len();
        for (t, tet) in tets.iter().enumerate() {
            if let Some(&index) = tet.iter().find(|&&v| v >= n) {
                return Err(MeshError::IndexOutOfRange { tet: t, index, num_vertices: n });
            }
            for a in 0..4 {
                for b in a + 1..4 {
                    if tet[a] == tet[b] {
                        return Err(MeshError::RepeatedVertex { tet: t, vertex: tet[a] });
                    }
                }
            }
        }
        let mut mesh = TetMesh { vertices, tets: Vec::new() };
        let edge = mean_edge_length(&mesh.vertices, &tets);
        let (lo, hi) = MEASURABLE_EDGE_RANGE;
        // A zero mean edge of coincident vertices is degenerate, and reported as such below.
        let coincident = || tets.iter().all(|t| t.iter().all(|&v| mesh.vertices[v] == mesh.vertices[t[0]]));
        if !(edge <= hi && (edge >= lo || coincident())) {
            let (vertex, coordinate) = mesh
                .vertices
                .iter()
                .enumerate()
                .flat_map(|(v, p)| p.iter().map(move |&c| (v, c)))
                .fold((0, 0.0f64), |best, (v, c)| if c.abs() > best.1.abs() { (v, c) } else { best });
            return Err(MeshError::ScaleOutOfRange { mean_edge: edge, vertex, coordinate });
        }
        let threshold = DEGENERATE_VOLUME_TOLERANCE * edge.powi(3) / 6.0;
        let mut report = MeshReport::default();
        let mut first_degenerate = None;
        let mut out_of_range = None;
        let mut degenerate = 0;
        for (t, tet) in tets.iter_mut().enumerate() {
            // Edges scaled by 1/ℓ keep the determinant O(1) at any coordinate scale, so
            // neither tiny nor huge coordinates underflow or overflow the test.
            // A small but well-shaped tet (a graded mesh's fine features) is not degenerate:
            // measure against the smaller of the mesh's and the tet's own edge length.
            let [a, b, c, d] = tet.map(|i| mesh.vertices[i]);
            let own = [b - a, c - a, d - a, c - b, d - b, d - c].iter().fold(0.0f64, |m, e| m.max(e.norm()));
            let scale = if own > 0.0 { edge.min(own) } else { edge };
            if scale == 0.0 {
                // Four coincident vertices: flat, not out of range.
                degenerate += 1;
                first_degenerate.get_or_insert((t, 0.0));
                continue;
            }
            let relative = six_volume(&Vector3::zeros(), &((b - a) / scale), &((c - a) / scale), &((d - a) / scale));
            if !relative.is_finite() || !scale.is_finite() {
                // Coordinate differences overflowed: the mesh is too large, not flat.
                out_of_range.get_or_insert((t, mesh.signed_volume_of(tet)));
                continue;
            }
            if relative.abs() <= DEGENERATE_VOLUME_TOLERANCE {
                degenerate += 1;
                first_degenerate.get_or_insert((t, mesh.signed_volume_of(tet)));
                continue;
            }
            if relative < 0.0 {
                tet.swap(2, 3);
                report.reoriented += 1;
            }
            if out_of_range.is_none() {
                let volume = mesh.signed_volume_of(tet);
                if !(MIN_TET_VOLUME..=MAX_TET_VOLUME).contains(&volume) {
                    out_of_range = Some((t, volume));
                }
            }
        }
        if let Some((tet, volume)) = first_degenerate {
            return Err(MeshError::DegenerateTet { tet, volume, threshold, count: degenerate });
        }
        if let Some((tet, volume)) = out_of_range {
            return Err(MeshError::VolumeOutOfRange { tet, volume });
        }
        let mut used = vec![false; n];
        for tet in &tets {
            for &v in tet {
                used[v] = true;
            }
        }
        report.unreferenced = (0..n).filter(|&v| !used[v]).collect();
        mesh.tets = tets;
        Ok((mesh, report))
    }

    /// Builds a mesh from parts the caller guarantees are valid and positively oriented.
    pub(crate) fn from_parts_unchecked(vertices: Vec<Vector3<f64>>, tets: Vec<[usize; 4]>) -> Self {
        debug_assert!(tets.iter().all(|t| {
            // Scaled by an edge so the sign survives at any coordinate scale.
            let [a, b, c, d] = t.map(|i| vertices[i]);
            let l = (b - a).norm();
            six_volume(&Vector3::zeros(), &((b - a) / l), &((c - a) / l), &((d - a) / l)) > 0.0
        }));
        TetMesh { vertices, tets }
    }

    /// Rest positions of the vertices.
    pub fn vertices(&self) -> &[Vector3<f64>] {
        &self.vertices
    }

    /// The tets, as four vertex indices each, positively oriented.
    pub fn tets(&self) -> &[[usize; 4]] {
        &self.tets
    }

    /// Number of vertices.
    pub fn num_vertices(&self) -> usize {
        self.vertices.len()
    }

    /// Number of tets.
    pub fn num_tets(&self) -> usize {
        self.tets.len()
    }

    fn signed_volume_of(&self, tet: &[usize; 4]) -> f64 {
        let [a, b, c, d] = tet.map(|i| &self.vertices[i]);
        six_volume(a, b, c, d) / 6.0
    }

    /// Rest volume of tet `t` (positive).
    ///
    /// # Panics
    /// If `t` is not a tet index of this mesh.
    #[track_caller]
    pub fn tet_volume(&self, t: usize) -> f64 {
        self.signed_volume_of(&self.tets[t])
    }

    /// Sum of the tets' volumes.
    pub fn total_volume(&self) -> f64 {
        self.tets.iter().map(|t| self.signed_volume_of(t)).sum()
    }

    /// Axis-aligned bounding box of the vertices, as `(min, max)`.
    pub fn bounding_box(&self) -> (Vector3<f64>, Vector3<f64>) {
        let mut lo = self.vertices[0];
        let mut hi = self.vertices[0];
        for p in &self.vertices {
            lo = lo.inf(p);
            hi = hi.sup(p);
        }
        (lo, hi)
    }

    /// Mean edge length over all tets' edges (shared edges counted once per tet).
    pub fn mean_edge_length(&self) -> f64 {
        mean_edge_length(&self.vertices, &self.tets)
    }
}

fn mean_edge_length(vertices: &[Vector3<f64>], tets: &[[usize; 4]]) -> f64 {
    const EDGES: [(usize, usize); 6] = [(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)];
    let sum: f64 =
        tets.iter().map(|t| EDGES.iter().map(|&(a, b)| (vertices[t[a]] - vertices[t[b]]).norm()).sum::<f64>()).sum();
    sum / (6 * tets.len()) as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unit_tet() -> Vec<Vector3<f64>> {
        vec![Vector3::zeros(), Vector3::x(), Vector3::y(), Vector3::z()]
    }

    #[test]
    fn volumes_out_of_range_are_refused_not_computed() {
        let scaled = |s: f64| unit_tet().iter().map(|p| p * s).collect::<Vec<_>>();
        // Tiny and huge but in range: a nanometre tet, a 1e90 one.
        for s in [1e-9, 1e90] {
            let (mesh, _) = TetMesh::new(scaled(s), vec![[0, 1, 2, 3]]).unwrap();
            assert!((mesh.total_volume() / (s * s * s) - 1.0 / 6.0).abs() < 1e-15, "{s}");
        }
        // A whole mesh at such scales is refused by its scale (see the next test); one tet
        // whose volume leaves f64 in a mesh of sane scale is refused by its volume. Its shape
        // is fine, its numbers are not.
        let mut v = unit_tet();
        v.extend(scaled(1e-110));
        let err = TetMesh::new(v, vec![[0, 1, 2, 3], [4, 5, 6, 7]]).unwrap_err();
        assert!(matches!(err, MeshError::VolumeOutOfRange { tet: 1, .. }), "{err:?}");
        assert!(err.to_string().contains("the coordinates are too small"), "{err}");
        // Twenty unit tets and one of edge 1.5e97: the mean edge is in range, that tet's
        // volume (5.6e290) is not.
        let mut v = Vec::new();
        let mut tets = Vec::new();
        for i in 0..20 {
            tets.push([v.len(), v.len() + 1, v.len() + 2, v.len() + 3]);
            v.extend(unit_tet().iter().map(|p| p + Vector3::new(2.0 * i as f64, 0.0, 0.0)));
        }
        tets.push([v.len(), v.len() + 1, v.len() + 2, v.len() + 3]);
        v.extend(scaled(1.5e97).iter().map(|p| p + Vector3::new(-1e98, 0.0, 0.0)));
        let err = TetMesh::new(v, tets).unwrap_err();
        assert!(matches!(err, MeshError::VolumeOutOfRange { tet: 20, .. }), "{err:?}");
        assert!(err.to_string().contains("too large"), "{err}");
    }

    #[test]
    fn reorients_and_counts_negative_tets() {
        let (mesh, report) = TetMesh::new(unit_tet(), vec![[0, 2, 1, 3]]).unwrap();
        assert_eq!(report.reoriented, 1);
        assert_eq!(mesh.tets()[0], [0, 2, 3, 1]);
        assert!((mesh.tet_volume(0) - 1.0 / 6.0).abs() < 1e-15);
    }

    #[test]
    fn reports_unreferenced_vertices() {
        let mut v = unit_tet();
        v.push(Vector3::new(5.0, 5.0, 5.0));
        let (_, report) = TetMesh::new(v, vec![[0, 1, 2, 3]]).unwrap();
        assert_eq!(report.unreferenced, vec![4]);
        assert_eq!(report.reoriented, 0);
    }

    #[test]
    fn typed_errors_name_the_culprit() {
        assert!(matches!(TetMesh::new(vec![], vec![]), Err(MeshError::Empty { .. })));
        assert_eq!(
            TetMesh::new(unit_tet(), vec![[0, 1, 2, 3], [0, 1, 2, 7]]).unwrap_err(),
            MeshError::IndexOutOfRange { tet: 1, index: 7, num_vertices: 4 }
        );
        assert_eq!(
            TetMesh::new(unit_tet(), vec![[0, 1, 1, 3]]).unwrap_err(),
            MeshError::RepeatedVertex { tet: 0, vertex: 1 }
        );
        let mut v = unit_tet();
        v[2].y = f64::NAN;
        assert!(matches!(TetMesh::new(v, vec![[0, 1, 2, 3]]), Err(MeshError::NonFiniteCoordinate { vertex: 2, .. })));
        let mut v = unit_tet();
        v.push(Vector3::new(1.0, 1.0, 0.0)); // coplanar with 0, 1, 2
        let err = TetMesh::new(v, vec![[0, 1, 2, 3], [0, 1, 2, 4]]).unwrap_err();
        assert!(matches!(err, MeshError::DegenerateTet { tet: 1, count: 1, .. }), "{err:?}");
        let msg = err.to_string();
        assert!(msg.contains("tet 1"), "{msg}");
    }

    #[test]
    fn tiny_well_shaped_tets_in_a_large_mesh_are_kept() {
        // A unit tet next to one 1e-6 its size: 6V = 1e-18, far below 1e-12 of the mean
        // edge cubed, yet perfectly shaped.
        let mut v = unit_tet();
        let tiny: Vec<_> = unit_tet().into_iter().map(|p| p * 1e-6 + Vector3::new(5.0, 0.0, 0.0)).collect();
        v.extend(tiny);
        let (mesh, _) = TetMesh::new(v, vec![[0, 1, 2, 3], [4, 5, 6, 7]]).unwrap();
        assert!(mesh.tet_volume(1) > 0.0);
    }

    #[test]
    fn meshes_beyond_measurable_scales_are_refused_by_their_scale() {
        for (scale, vertex) in [(1e308, 1), (1e200, 1), (1e-200, 1)] {
            let v: Vec<_> = unit_tet().into_iter().map(|p| p * scale).collect();
            match TetMesh::new(v, vec![[0, 1, 2, 3]]) {
                Err(MeshError::ScaleOutOfRange { vertex: got, coordinate, .. }) => {
                    assert_eq!((got, coordinate), (vertex, scale), "scale {scale:e}");
                }
                other => panic!("scale {scale:e}: {other:?}"),
            }
        }
        // Four coincident vertices are degenerate, not out of scale.
        let same = vec![Vector3::new(1.0, 2.0, 3.0); 4];
        assert!(matches!(TetMesh::new(same, vec![[0, 1, 2, 3]]), Err(MeshError::DegenerateTet { .. })));
    }

    #[test]
    fn slivers_are_kept_at_every_scale() {
        // At ±90 decades the sliver's volume is near the ends of the range tetfem computes
        // with (MIN_TET_VOLUME, MAX_TET_VOLUME); beyond, it is refused as out of range.
        for scale in [1e-90, 1e-6, 1.0, 1e6, 1e90] {
            let mut v = unit_tet();
            v[3] = Vector3::new(0.3, 0.3, 1e-6);
            let v: Vec<_> = v.into_iter().map(|p| p * scale).collect();
            let (mesh, report) = TetMesh::new(v, vec![[0, 1, 2, 3]]).unwrap();
            assert_eq!(report.reoriented, 0, "scale {scale}");
            let volume = mesh.tet_volume(0) / (scale * scale * scale);
            assert!((volume - 1e-6 / 6.0).abs() < 1e-18, "scale {scale}: {volume}");
        }
    }
}
