use crate::element::{deformation_gradient, element_force, element_stiffness, TetRest};
use crate::mixed;
use crate::mixed::{Formulation, NodalVolumes};
use crate::pattern::BlockPattern;
use crate::quadratic;
use crate::smoothing::{self, FaceDomains, Faces};
use crate::AssemblyError;
use nalgebra::{Matrix3, Vector3};
use rayon::prelude::*;
use sprs::CsMat;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use tetfem_material::{Material, MaterialError, VolumetricSplit};
use tetfem_mesh::{QuadraticNodes, TetMesh};

mod mass;
mod mixed_kernels;

/// Elements per task in the deterministic energy sum: chunk boundaries must not depend on
/// the thread count.
const ENERGY_CHUNK: usize = 4096;

static NEXT_PATTERN_ID: AtomicU64 = AtomicU64::new(1);

/// A stiffness matrix whose sparsity pattern belongs to one [`Assembler`].
///
/// Only its assembler can write it, and only its values: the pattern is fixed when
/// [`Assembler::new_stiffness`] creates it.
#[derive(Debug, Clone)]
pub struct StiffnessMatrix {
    matrix: CsMat<f64>,
    pattern_id: u64,
}

impl StiffnessMatrix {
    /// The matrix (CSR over all 3·nodes DOFs, both triangles stored).
    pub fn as_csmat(&self) -> &CsMat<f64> {
        &self.matrix
    }

    /// Adds `scale · value` at each `(row, col, value)`, in the given order, and the same
    /// at `(col, row)` when `symmetric` (adding the symmetric part twice: pass `scale / 2`
    /// for sym(J)). Entries must lie in the pattern (DOFs of nodes sharing an element).
    ///
    /// # Errors
    /// [`AssemblyError::OutsidePattern`] for the first entry outside; the matrix is then
    /// unchanged.
    pub fn add_triplets(
        &mut self,
        triplets: &[(usize, usize, f64)],
        scale: f64,
        symmetric: bool,
    ) -> Result<(), AssemblyError> {
        let n = self.matrix.rows();
        let find = |m: &CsMat<f64>, r: usize, c: usize| -> Option<usize> {
            if r >= n || c >= n {
                return None;
            }
            let (start, end) = (m.indptr().index(r), m.indptr().index(r + 1));
            m.indices()[start..end].binary_search(&c).ok().map(|k| start + k)
        };
        let mut positions = Vec::with_capacity(triplets.len() * if symmetric { 2 } else { 1 });
        for &(r, c, v) in triplets {
            let at = find(&self.matrix, r, c).ok_or(AssemblyError::OutsidePattern { row: r, col: c })?;
            positions.push((at, v));
            if symmetric {
                let at = find(&self.matrix, c, r).ok_or(AssemblyError::OutsidePattern { row: c, col: r })?;
                positions.push((at, v));
            }
        }
        let data = self.matrix.data_mut();
        for (at, v) in positions {
            data[at] += scale * v;
        }
        Ok(())
    }
    /// Adds `scale · other` (a matrix of the same pattern, such as the
    /// [mass matrix](Assembler::mass_matrix) of the same assembler): the tangent of an
    /// implicit time step, K + s M.
    ///
    /// # Panics
    /// If `other` has another pattern.
    #[track_caller]
    pub fn add_scaled(&mut self, other: &StiffnessMatrix, scale: f64) {
        assert_eq!(self.pattern_id, other.pattern_id, "matrices of different patterns");
        for (v, o) in self.matrix.data_mut().iter_mut().zip(other.matrix.data()) {
            *v += scale * o;
        }
    }

    /// Zeroes the values of every row for which `keep(row)` is false: a part of a
    /// distributed solve keeps the rows it owns, complete, and leaves the rest to the
    /// processes that own them.
    pub fn keep_rows(&mut self, keep: impl Fn(usize) -> bool) {
        let indptr = self.matrix.indptr().to_proper().into_owned();
        let data = self.matrix.data_mut();
        for (row, window) in indptr.windows(2).enumerate() {
            if !keep(row) {
                data[window[0]..window[1]].iter_mut().for_each(|v| *v = 0.0);
            }
        }
    }

    /// Multiplies every entry by `factor`.
    pub fn scale(&mut self, factor: f64) {
        self.matrix.data_mut().iter_mut().for_each(|v| *v *= factor);
    }

    /// Adds `scale · d[n]` to the three diagonal entries of each node n (a lumped mass).
    ///
    /// # Panics
    /// If `d` does not have one entry per node.
    #[track_caller]
    pub fn add_node_diagonal(&mut self, d: &[f64], scale: f64) {
        assert_eq!(3 * d.len(), self.matrix.rows(), "one value per node");
        let indptr = self.matrix.indptr().to_proper().into_owned();
        let indices = self.matrix.indices().to_vec();
        let data = self.matrix.data_mut();
        for (row, window) in indptr.windows(2).enumerate() {
            let k = indices[window[0]..window[1]].binary_search(&row).expect("the pattern holds the diagonal");
            data[window[0] + k] += scale * d[row / 3];
        }
    }
}

/// The error for a failed kernel of `element`.
fn element_error((element, source): (usize, MaterialError)) -> AssemblyError {
    match source {
        MaterialError::Inverted { j } => AssemblyError::Inverted { element, j },
        source => AssemblyError::Material { element, source },
    }
}

/// Polynomial order of the elements' displacement field.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ElementOrder {
    /// 4-node tets, linear displacement, constant strain (P1): cheap, but they lock in
    /// bending and near incompressibility.
    #[default]
    Tet4,
    /// 10-node tets with straight edges, quadratic displacement (P2), 4-point Gauss rule:
    /// about 7× the unknowns of P1 on the same mesh, and far more accurate per unknown
    /// in bending.
    Tet10,
}

/// How elements connect to nodes.
enum Topology {
    Linear(BlockPattern<4>),
    Quadratic { elements: Vec<[usize; quadratic::NODES]>, pattern: BlockPattern<{ quadratic::NODES }> },
}

/// Precomputed elements (4-node or 10-node tets) of a mesh with their materials: evaluates
/// the elastic energy E(x), force f(x) = −∂E/∂x and tangent stiffness K(x) = −∂f/∂x.
///
/// Positions `x` are flat, `x[3·n + c]` for node `n`, component `c`. The nodes are the
/// mesh's vertices, followed for [`ElementOrder::Tet10`] by its edge nodes
/// ([`QuadraticNodes`]).
pub struct Assembler {
    tets: Vec<[usize; 4]>,
    rest: Vec<TetRest>,
    material_of: Vec<u32>,
    materials: Vec<Arc<dyn Material>>,
    topology: Topology,
    pattern_id: u64,
    rest_positions: Vec<f64>,
    mixed: Option<MixedData>,
    /// Per element, the load on its interior DOFs at load factor 1 (empty: none).
    interior: Vec<Vector3<f64>>,
    /// The elements `0..counted` sum into the energy; the rest are copies a
    /// [part](Self::part) holds for its nodes' forces and stiffness only, whose energy
    /// another part counts.
    counted: usize,
}

/// The vertex volumes of `elements` (with the element pattern `pattern`, which becomes
/// the pattern widened to the volumes' couplings).
fn with_vertex_volumes<const N: usize>(
    elements: &[[usize; N]],
    num_vertices: usize,
    rest: &[TetRest],
    material_of: &[u32],
    pattern: &mut BlockPattern<N>,
) -> NodalVolumes {
    let incidence = (&pattern.inc_ptr[..], &pattern.incidence[..]);
    let volumes = NodalVolumes::new(elements, num_vertices, rest, material_of, incidence, None);
    *pattern = BlockPattern::with_extra_neighbours(pattern.num_nodes(), elements, |v, out| volumes.neighbours(v, out));
    volumes
}

/// The vertex volumes and face-smoothing domains of mixed 4-node tets (with the element
/// pattern `pattern`, which becomes the pattern widened to their couplings).
fn with_smoothed_vertex_volumes(
    tets: &[[usize; 4]],
    rest: &[TetRest],
    material_of: &[u32],
    pattern: &mut BlockPattern<4>,
) -> (NodalVolumes, FaceDomains) {
    let num_nodes = pattern.num_nodes();
    let faces = Faces::new(tets);
    let weights = mixed::interior_weights(tets, &faces.boundary_vertices(num_nodes));
    let incidence = (&pattern.inc_ptr[..], &pattern.incidence[..]);
    let volumes = NodalVolumes::new(tets, num_nodes, rest, material_of, incidence, Some(weights));
    let pairs = faces.pairs(material_of);
    drop(faces);
    let (opp_ptr, opp) = smoothing::opposite_vertices(tets, &pairs, num_nodes);
    *pattern = BlockPattern::with_extra_neighbours(num_nodes, tets, |v, out| {
        volumes.neighbours(v, out);
        out.extend_from_slice(&opp[opp_ptr[v]..opp_ptr[v + 1]]);
    });
    let domains = FaceDomains::new(tets, rest, pairs, pattern);
    (volumes, domains)
}

/// What the mixed formulation adds: each material's split and, for 4-node tets, the
/// vertex volumes.
struct MixedData {
    formulation: Formulation,
    splits: Vec<VolumetricSplit>,
    nodal: Option<NodalVolumes>,
    /// The face-smoothing domains of the shear part (4-node tets, `Mixed`).
    faces: Option<FaceDomains>,
}

impl MixedData {
    /// The share of 4-node tet `e`'s volume whose shear it carries on its own F: all of
    /// it without face smoothing (10-node tets), its unpaired faces' quarters with.
    fn shear_share(&self, e: usize) -> f64 {
        self.faces.as_ref().map_or(1.0, |d| d.own_share(e))
    }
}

impl std::fmt::Debug for Assembler {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Assembler")
            .field("tets", &self.tets.len())
            .field("nodes", &self.num_nodes())
            .field("order", &self.order())
            .field("materials", &self.materials.len())
            .field("formulation", &self.formulation())
            .finish()
    }
}

impl Assembler {
    /// One material for every tet.
    pub fn new(mesh: &TetMesh, material: Arc<dyn Material>) -> Self {
        Self::with_materials(mesh, vec![material], vec![0; mesh.num_tets()]).expect("one material for all tets")
    }

    /// Tet `t` gets `materials[material_of[t]]`.
    ///
    /// # Errors
    /// [`AssemblyError::MaterialAssignment`] if `material_of` does not have one entry per
    /// tet or names a material that does not exist.
    pub fn with_materials(
        mesh: &TetMesh,
        materials: Vec<Arc<dyn Material>>,
        material_of: Vec<usize>,
    ) -> Result<Self, AssemblyError> {
        let (rest, material_of) = Self::prepare(mesh, &materials, material_of)?;
        let pattern = BlockPattern::new(mesh.num_vertices(), mesh.tets());
        Ok(Assembler {
            tets: mesh.tets().to_vec(),
            rest,
            material_of,
            materials,
            topology: Topology::Linear(pattern),
            pattern_id: NEXT_PATTERN_ID.fetch_add(1, Ordering::Relaxed),
            rest_positions: mesh.vertices().iter().flat_map(|p| [p.x, p.y, p.z]).collect(),
            mixed: None,
            interior: Vec::new(),
            counted: mesh.num_tets(),
        })
    }

    /// 10-node tets on `mesh`, with the edge nodes of `nodes` (built from the same mesh);
    /// tet `t` gets `materials[material_of[t]]`.
    ///
    /// # Errors
    /// As [`with_materials`](Self::with_materials), and
    /// [`AssemblyError::MaterialAssignment`] if `nodes` belongs to another mesh.
    pub fn quadratic(
        mesh: &TetMesh,
        nodes: &QuadraticNodes,
        materials: Vec<Arc<dyn Material>>,
        material_of: Vec<usize>,
    ) -> Result<Self, AssemblyError> {
        if nodes.num_vertices() != mesh.num_vertices()
            || nodes.elements().len() != mesh.num_tets()
            || nodes.elements().iter().zip(mesh.tets()).any(|(e, t)| e[..4] != t[..])
        {
            return Err(AssemblyError::MaterialAssignment {
                reason: "the quadratic nodes were built from another mesh".into(),
            });
        }
        let (rest, material_of) = Self::prepare(mesh, &materials, material_of)?;
        let elements = nodes.elements().to_vec();
        let pattern = BlockPattern::new(nodes.num_nodes(), &elements);
        Ok(Assembler {
            tets: mesh.tets().to_vec(),
            rest,
            material_of,
            materials,
            topology: Topology::Quadratic { elements, pattern },
            pattern_id: NEXT_PATTERN_ID.fetch_add(1, Ordering::Relaxed),
            rest_positions: nodes.positions(mesh).iter().flat_map(|p| [p.x, p.y, p.z]).collect(),
            mixed: None,
            interior: Vec::new(),
            counted: mesh.num_tets(),
        })
    }

    /// Checks the material assignment and computes the rest data of every tet.
    fn prepare(
        mesh: &TetMesh,
        materials: &[Arc<dyn Material>],
        material_of: Vec<usize>,
    ) -> Result<(Vec<TetRest>, Vec<u32>), AssemblyError> {
        if material_of.len() != mesh.num_tets() {
            return Err(AssemblyError::MaterialAssignment {
                reason: format!("{} material ids for {} tets", material_of.len(), mesh.num_tets()),
            });
        }
        if let Some((t, &m)) = material_of.iter().enumerate().find(|(_, &m)| m >= materials.len()) {
            return Err(AssemblyError::MaterialAssignment {
                reason: format!("tet {t} has material {m}, but only {} materials exist", materials.len()),
            });
        }
        let v = mesh.vertices();
        let rest = mesh
            .tets()
            .par_iter()
            .map(|t| TetRest::new(t.map(|i| v[i])).expect("a validated TetMesh has no degenerate tets"))
            .collect();
        Ok((rest, material_of.into_iter().map(|m| m as u32).collect()))
    }

    /// The same elements with `formulation`: [`Formulation::Mixed`] replaces each
    /// material's pointwise bulk energy by its patch-averaged form (see
    /// [`Formulation`]); for 4-node tets it widens the stiffness pattern to the mesh's
    /// two-ring, as [`Formulation::ContinuousPressure`] does for 10-node tets. Matrices from [`new_stiffness`](Self::new_stiffness) made before do not
    /// fit the result.
    ///
    /// # Errors
    /// [`AssemblyError::MaterialAssignment`] if a material has no
    /// [`volumetric_split`](Material::volumetric_split), or for a 10-node formulation
    /// ([`Formulation::LinearPressure`], [`Formulation::ContinuousPressure`]) on 4-node
    /// tets.
    pub fn with_formulation(mut self, formulation: Formulation) -> Result<Self, AssemblyError> {
        if formulation == self.formulation() {
            return Ok(self);
        }
        if !formulation.on_linear_tets() && self.order() == ElementOrder::Tet4 {
            return Err(AssemblyError::MaterialAssignment {
                reason: format!(
                    "the {} formulation needs 10-node tets ([mesh] order = 2); mixed is the locking-free choice \
                     for 4-node tets",
                    formulation.name()
                ),
            });
        }
        let splits = if formulation == Formulation::Displacement {
            None
        } else {
            let splits = self
                .materials
                .iter()
                .enumerate()
                .map(|(i, m)| {
                    m.volumetric_split().ok_or_else(|| AssemblyError::MaterialAssignment {
                        reason: format!("material {i} has no bulk/shear split, which the mixed formulation needs"),
                    })
                })
                .collect::<Result<Vec<_>, _>>()?;
            Some(splits)
        };
        // The vertex volumes widen the pattern; any other formulation has the elements'.
        let nodal = matches!(
            (&self.topology, formulation),
            (Topology::Linear(_), Formulation::Mixed) | (Topology::Quadratic { .. }, Formulation::ContinuousPressure)
        );
        let had_nodal = self.mixed.as_ref().is_some_and(|m| m.nodal.is_some());
        let num_vertices = self.rest_positions.len() / 3;
        let (rest, material_of) = (&self.rest, &self.material_of);
        let mut faces = None;
        let nodal = match &mut self.topology {
            Topology::Linear(pattern) => {
                if had_nodal {
                    *pattern = BlockPattern::new(num_vertices, &self.tets);
                }
                nodal.then(|| {
                    let (volumes, domains) = with_smoothed_vertex_volumes(&self.tets, rest, material_of, pattern);
                    faces = Some(domains);
                    volumes
                })
            }
            Topology::Quadratic { elements, pattern } => {
                if had_nodal {
                    *pattern = BlockPattern::new(pattern.num_nodes(), elements);
                }
                let num_vertices = self.tets.iter().flatten().max().map_or(0, |&v| v + 1);
                nodal.then(|| with_vertex_volumes(elements, num_vertices, rest, material_of, pattern))
            }
        };
        self.mixed = splits.map(|splits| MixedData { formulation, splits, nodal, faces });
        self.pattern_id = NEXT_PATTERN_ID.fetch_add(1, Ordering::Relaxed);
        Ok(self)
    }

    /// The part of these elements that one process of a distributed solve assembles:
    /// `elements` (indices into this assembler's, in increasing order within each of the
    /// two groups), of which the first `counted` sum into the [energy](Self::energy) and
    /// the rest only into forces and stiffness. Node numbering, DOFs and rest positions
    /// stay the whole mesh's; nodes no kept element touches have empty rows. Element
    /// `i` of the part is `elements[i]` here (errors name part indices).
    ///
    /// The forces and stiffness rows of a node are this assembler's, to roundoff (the
    /// element colouring, hence the order of the sums, is the part's), when every
    /// element around the node is kept.
    ///
    /// # Errors
    /// [`AssemblyError::MaterialAssignment`] for a formulation that couples elements
    /// through patch-averaged volumes ([`Formulation::Mixed`] on 4-node tets,
    /// [`Formulation::ContinuousPressure`]): a part would miss the neighbours' volumes; or
    /// for an element index out of range or `counted` beyond `elements`.
    pub fn part(&self, elements: &[usize], counted: usize) -> Result<Assembler, AssemblyError> {
        if self.mixed.as_ref().is_some_and(|m| m.nodal.is_some()) {
            return Err(AssemblyError::MaterialAssignment {
                reason: format!(
                    "the {} formulation averages volumes over patches of elements, which a part of the mesh \
                     cannot split; use the displacement formulation, or 10-node tets with mixed or linear_pressure",
                    self.formulation().name()
                ),
            });
        }
        if let Some(&e) = elements.iter().find(|&&e| e >= self.tets.len()) {
            return Err(AssemblyError::MaterialAssignment {
                reason: format!("element {e} of a part, but only {} elements exist", self.tets.len()),
            });
        }
        if counted > elements.len() {
            return Err(AssemblyError::MaterialAssignment {
                reason: format!("{counted} counted elements of a part of {}", elements.len()),
            });
        }
        let tets: Vec<[usize; 4]> = elements.iter().map(|&e| self.tets[e]).collect();
        let topology = match &self.topology {
            Topology::Linear(p) => Topology::Linear(BlockPattern::new(p.num_nodes(), &tets)),
            Topology::Quadratic { elements: all, pattern } => {
                let kept: Vec<[usize; quadratic::NODES]> = elements.iter().map(|&e| all[e]).collect();
                let pattern = BlockPattern::new(pattern.num_nodes(), &kept);
                Topology::Quadratic { elements: kept, pattern }
            }
        };
        Ok(Assembler {
            tets,
            rest: elements.iter().map(|&e| self.rest[e]).collect(),
            material_of: elements.iter().map(|&e| self.material_of[e]).collect(),
            materials: self.materials.clone(),
            topology,
            pattern_id: NEXT_PATTERN_ID.fetch_add(1, Ordering::Relaxed),
            rest_positions: self.rest_positions.clone(),
            mixed: self.mixed.as_ref().map(|m| MixedData {
                formulation: m.formulation,
                splits: m.splits.clone(),
                nodal: None,
                faces: None,
            }),
            interior: if self.interior.is_empty() {
                Vec::new()
            } else {
                elements.iter().map(|&e| self.interior[e]).collect()
            },
            counted,
        })
    }

    /// How the elements treat volume change.
    pub fn formulation(&self) -> Formulation {
        self.mixed.as_ref().map_or(Formulation::Displacement, |m| m.formulation)
    }

    /// The elements' order.
    pub fn order(&self) -> ElementOrder {
        match self.topology {
            Topology::Linear(_) => ElementOrder::Tet4,
            Topology::Quadratic { .. } => ElementOrder::Tet10,
        }
    }

    /// Nodes per element: 4 or 10.
    pub fn nodes_per_element(&self) -> usize {
        match self.topology {
            Topology::Linear(_) => 4,
            Topology::Quadratic { .. } => quadratic::NODES,
        }
    }

    /// Number of nodes (vertices, plus edge nodes for quadratic elements).
    pub fn num_nodes(&self) -> usize {
        match &self.topology {
            Topology::Linear(p) => p.num_nodes(),
            Topology::Quadratic { pattern, .. } => pattern.num_nodes(),
        }
    }

    /// The nodes of element `e`: its corners, then (quadratic) its edge nodes in the order
    /// of [`tetfem_mesh::TET_EDGES`].
    ///
    /// # Panics
    /// If `e` is out of range.
    #[track_caller]
    pub fn element_nodes(&self, e: usize) -> &[usize] {
        match &self.topology {
            Topology::Linear(_) => &self.tets[e],
            Topology::Quadratic { elements, .. } => &elements[e],
        }
    }

    /// Number of DOFs (3 per node).
    pub fn num_dofs(&self) -> usize {
        3 * self.num_nodes()
    }

    /// Number of elements.
    pub fn num_elements(&self) -> usize {
        self.tets.len()
    }

    /// The elements' corner tets, as vertex indices, positively oriented; element `e` is
    /// `tets()[e]`.
    pub fn tets(&self) -> &[[usize; 4]] {
        &self.tets
    }

    /// Rest positions of all nodes, flat.
    pub fn rest_positions(&self) -> &[f64] {
        &self.rest_positions
    }

    /// Rest volume of element `e`.
    ///
    /// # Panics
    /// If `e` is out of range.
    #[track_caller]
    pub fn rest_volume(&self, e: usize) -> f64 {
        self.rest[e].volume
    }

    /// Whether every material is linear, so K is constant and one solve suffices.
    pub fn is_linear(&self) -> bool {
        self.materials.iter().all(|m| m.is_linear())
    }

    #[inline]
    fn element_positions(&self, x: &[f64], e: usize) -> [Vector3<f64>; 4] {
        self.tets[e].map(|v| Vector3::new(x[3 * v], x[3 * v + 1], x[3 * v + 2]))
    }

    #[inline]
    fn quadratic_positions(
        elements: &[[usize; quadratic::NODES]],
        x: &[f64],
        e: usize,
    ) -> [Vector3<f64>; quadratic::NODES] {
        elements[e].map(|v| Vector3::new(x[3 * v], x[3 * v + 1], x[3 * v + 2]))
    }

    #[inline]
    fn material(&self, e: usize) -> &dyn Material {
        self.materials[self.material_of[e] as usize].as_ref()
    }

    /// Deformation gradient of element `e` at positions `x` (at its centroid for quadratic
    /// elements, where F varies).
    ///
    /// # Panics
    /// If `x` has the wrong length or `e` is out of range.
    #[track_caller]
    pub fn deformation_gradient(&self, x: &[f64], e: usize) -> Matrix3<f64> {
        assert_eq!(x.len(), self.num_dofs());
        match &self.topology {
            Topology::Linear(_) => deformation_gradient(&self.rest[e], self.element_positions(x, e)),
            Topology::Quadratic { elements, .. } => {
                quadratic::centroid_deformation_gradient(&self.rest[e], &Self::quadratic_positions(elements, x, e))
            }
        }
    }

    /// Deformation gradient of element `e` at positions `x` and barycentric point `l`
    /// (the same everywhere in a 4-node tet).
    ///
    /// # Panics
    /// If `x` has the wrong length or `e` is out of range.
    #[track_caller]
    pub fn deformation_gradient_at(&self, x: &[f64], e: usize, l: &[f64; 4]) -> Matrix3<f64> {
        assert_eq!(x.len(), self.num_dofs());
        match &self.topology {
            Topology::Linear(_) => deformation_gradient(&self.rest[e], self.element_positions(x, e)),
            Topology::Quadratic { elements, .. } => quadratic::deformation_gradient_at(
                &quadratic::grads(&self.rest[e], l),
                &Self::quadratic_positions(elements, x, e),
            ),
        }
    }

    /// A field of three values per node (flat, `3·node + component`: displacements,
    /// positions) in element `e` at barycentric point `l`, interpolated with the element's
    /// shape functions (linear or quadratic).
    ///
    /// # Panics
    /// If `values` does not have [`num_dofs`](Self::num_dofs) entries or `e` is out of
    /// range.
    #[track_caller]
    pub fn interpolate(&self, values: &[f64], e: usize, l: &[f64; 4]) -> Vector3<f64> {
        assert_eq!(values.len(), self.num_dofs(), "one value per DOF");
        let shape = crate::recovery::shape_values(self.order(), l);
        self.element_nodes(e).iter().zip(&shape).fold(Vector3::zeros(), |s, (&n, &w)| {
            s + Vector3::new(values[3 * n], values[3 * n + 1], values[3 * n + 2]) * w
        })
    }

    /// The material of element `e`.
    ///
    /// # Panics
    /// If `e` is out of range.
    #[track_caller]
    pub fn element_material(&self, e: usize) -> &dyn Material {
        self.material(e)
    }

    /// J = det F of element `e`: its value for linear elements, the smallest over the
    /// quadrature points for quadratic ones (where the energy is evaluated).
    fn element_min_j(&self, x: &[f64], e: usize) -> f64 {
        match &self.topology {
            Topology::Linear(_) => deformation_gradient(&self.rest[e], self.element_positions(x, e)).determinant(),
            Topology::Quadratic { elements, .. } => {
                quadratic::min_jacobian(&self.rest[e], &Self::quadratic_positions(elements, x, e))
            }
        }
    }

    /// The smallest J = det F over all elements (over the quadrature points of quadratic
    /// ones), and the element where it occurs (the first one on ties).
    ///
    /// # Panics
    /// If `x` has the wrong length.
    #[track_caller]
    pub fn min_jacobian(&self, x: &[f64]) -> (f64, usize) {
        assert_eq!(x.len(), self.num_dofs());
        (0..self.tets.len())
            .into_par_iter()
            .map(|e| (self.element_min_j(x, e), e))
            .reduce(|| (f64::INFINITY, usize::MAX), |a, b| if b.0 < a.0 || (b.0 == a.0 && b.1 < a.1) { b } else { a })
    }

    /// Total elastic energy E(x) = Σ V Ψ(F); `f64::INFINITY` if any element is inadmissible.
    ///
    /// The sum is taken in a fixed order, so it is bitwise the same for any thread count.
    ///
    /// # Panics
    /// If `x` has the wrong length.
    #[track_caller]
    pub fn energy(&self, x: &[f64]) -> f64 {
        self.energy_sum(x, 1.0, false).0
    }

    /// The energy and a bound on its rounding error, the sum over elements of the
    /// materials' [`energy_density_roundoff`](Material::energy_density_roundoff): what a
    /// line search may take for noise when it compares energies.
    ///
    /// # Panics
    /// If `x` has the wrong length.
    pub fn energy_and_roundoff(&self, x: &[f64]) -> (f64, f64) {
        self.energy_sum(x, 1.0, true)
    }

    /// [`energy_and_roundoff`](Self::energy_and_roundoff) with the
    /// [interior loads](Self::set_interior_loads) at load factor `t`, whose work (on the
    /// interior DOFs) it includes: what an incremental solve minimizes at `t`.
    ///
    /// # Panics
    /// If `x` has the wrong length.
    pub fn energy_and_roundoff_at(&self, x: &[f64], t: f64) -> (f64, f64) {
        self.energy_sum(x, t, true)
    }

    fn energy_sum(&self, x: &[f64], t: f64, with_roundoff: bool) -> (f64, f64) {
        assert_eq!(x.len(), self.num_dofs());
        if let Some(mixed) = &self.mixed {
            return self.mixed_energy_sum(mixed, x, t, with_roundoff);
        }
        let density = |m: &dyn Material, f: &Matrix3<f64>| {
            let psi = m.energy_density(f);
            (psi, if with_roundoff { m.energy_density_roundoff(f, psi) } else { 0.0 })
        };
        let chunks: Vec<(f64, f64)> = (0..self.counted)
            .into_par_iter()
            .step_by(ENERGY_CHUNK)
            .map(|start| {
                let end = (start + ENERGY_CHUNK).min(self.counted);
                (start..end)
                    .map(|e| match &self.topology {
                        Topology::Linear(_) => {
                            let f = deformation_gradient(&self.rest[e], self.element_positions(x, e));
                            let (psi, err) = density(self.material(e), &f);
                            (self.rest[e].volume * psi, self.rest[e].volume * err)
                        }
                        Topology::Quadratic { elements, .. } => quadratic::element_energy(
                            &self.rest[e],
                            self.material(e),
                            &Self::quadratic_positions(elements, x, e),
                            density,
                        ),
                    })
                    .fold((0.0, 0.0), |s, t| (s.0 + t.0, s.1 + t.1))
            })
            .collect();
        chunks.iter().fold((0.0, 0.0), |s, t| (s.0 + t.0, s.1 + t.1))
    }

    /// Elastic force f(x) = −∂E/∂x into `out` (length [`num_dofs`](Self::num_dofs)),
    /// summed colour by colour as in [`stiffness`](Self::stiffness).
    ///
    /// # Errors
    /// [`AssemblyError::Inverted`] naming the first element with J ≤ 0 where the material
    /// is undefined there. `out` is then zero.
    ///
    /// # Panics
    /// If `x` or `out` has the wrong length.
    #[track_caller]
    pub fn force(&self, x: &[f64], out: &mut [f64]) -> Result<(), AssemblyError> {
        self.force_at(x, 1.0, out)
    }

    /// [`force`](Self::force) with the [interior loads](Self::set_interior_loads) at load
    /// factor `t` (they move the condensed interior DOFs, hence the nodes' forces).
    ///
    /// # Errors
    /// As [`force`](Self::force).
    ///
    /// # Panics
    /// If `x` or `out` has the wrong length.
    #[track_caller]
    pub fn force_at(&self, x: &[f64], t: f64, out: &mut [f64]) -> Result<(), AssemblyError> {
        assert_eq!(out.len(), self.num_dofs(), "force vector length");
        assert_eq!(x.len(), self.num_dofs(), "position vector length");
        if let Some(mixed) = &self.mixed {
            return self.mixed_force(mixed, x, t, out);
        }
        match &self.topology {
            Topology::Linear(pattern) => pattern.assemble_vector(&self.tets, out, |e, fe| {
                let f = deformation_gradient(&self.rest[e], self.element_positions(x, e));
                element_force(&self.rest[e], self.material(e), &f, fe)
            }),
            Topology::Quadratic { elements, pattern } => pattern.assemble_vector(elements, out, |e, fe| {
                let xe = Self::quadratic_positions(elements, x, e);
                quadratic::element_force(&self.rest[e], self.material(e), &xe, fe)
            }),
        }
        .map_err(element_error)
    }

    /// Sums per-element nodal vectors (3 values per element node, node-major) into `out`,
    /// which is overwritten; each node sums its elements in increasing element order.
    pub(crate) fn gather_element_vectors(&self, per_element: &[f64], out: &mut [f64]) {
        debug_assert_eq!(per_element.len(), 3 * self.nodes_per_element() * self.tets.len());
        debug_assert_eq!(out.len(), self.num_dofs());
        match &self.topology {
            Topology::Linear(p) => p.gather_vector(per_element, out),
            Topology::Quadratic { pattern, .. } => pattern.gather_vector(per_element, out),
        }
    }

    /// A zero stiffness matrix with this assembler's pattern.
    pub fn new_stiffness(&self) -> StiffnessMatrix {
        let (indptr, indices) = match &self.topology {
            Topology::Linear(p) => p.dof_structure(),
            Topology::Quadratic { pattern, .. } => pattern.dof_structure(),
        };
        let n = self.num_dofs();
        let data = vec![0.0; indices.len()];
        StiffnessMatrix { matrix: CsMat::new((n, n), indptr, indices, data), pattern_id: self.pattern_id }
    }

    /// Refills `k` with the tangent stiffness K(x) = −∂f/∂x.
    ///
    /// The element groups of one colour of the assembler's colouring add their matrices in
    /// parallel, straight into `k`; colours follow in a fixed order, so each entry is summed
    /// in the same order, and the bits do not depend on the thread count.
    ///
    /// # Errors
    /// [`AssemblyError::Inverted`] naming the first element with J ≤ 0 where the material
    /// is undefined there. `k`'s values are then zero.
    ///
    /// # Panics
    /// If `k` was not created by this assembler's [`new_stiffness`](Self::new_stiffness).
    #[track_caller]
    pub fn stiffness(&self, x: &[f64], k: &mut StiffnessMatrix) -> Result<(), AssemblyError> {
        self.stiffness_at(x, 1.0, k)
    }

    /// [`stiffness`](Self::stiffness) with the [interior loads](Self::set_interior_loads)
    /// at load factor `t`.
    ///
    /// # Errors
    /// As [`stiffness`](Self::stiffness).
    ///
    /// # Panics
    /// If `k` was not created by this assembler's [`new_stiffness`](Self::new_stiffness).
    #[track_caller]
    pub fn stiffness_at(&self, x: &[f64], t: f64, k: &mut StiffnessMatrix) -> Result<(), AssemblyError> {
        assert_eq!(k.pattern_id, self.pattern_id, "stiffness matrix from another assembler");
        assert_eq!(x.len(), self.num_dofs(), "position vector length");
        let values = k.matrix.data_mut();
        if let Some(mixed) = &self.mixed {
            return self.mixed_stiffness(mixed, x, t, values);
        }
        match &self.topology {
            Topology::Linear(pattern) => pattern.assemble_matrix(&self.tets, values, |e, ke| {
                let f = deformation_gradient(&self.rest[e], self.element_positions(x, e));
                element_stiffness(&self.rest[e], self.material(e), &f, ke)
            }),
            Topology::Quadratic { elements, pattern } => pattern.assemble_matrix(elements, values, |e, ke| {
                let xe = Self::quadratic_positions(elements, x, e);
                quadratic::element_stiffness(&self.rest[e], self.material(e), &xe, ke)
            }),
        }
        .map_err(element_error)
    }

    /// Per-element values of a deformation-dependent quantity, computed in parallel from
    /// each element's F ([`deformation_gradient`](Self::deformation_gradient)).
    ///
    /// # Panics
    /// If `x` has the wrong length.
    #[track_caller]
    pub fn map_elements<T: Send>(
        &self,
        x: &[f64],
        f: impl Fn(usize, &Matrix3<f64>, &dyn Material) -> T + Sync,
    ) -> Vec<T> {
        assert_eq!(x.len(), self.num_dofs());
        (0..self.tets.len()).into_par_iter().map(|e| f(e, &self.deformation_gradient(x, e), self.material(e))).collect()
    }
}

/// Σ f(i) over i < n (values and rounding bounds), in chunks whose boundaries do not depend
/// on the thread count, so the bits do not either.
fn fixed_order_sum(n: usize, f: impl Fn(usize) -> (f64, f64) + Sync) -> (f64, f64) {
    let chunks: Vec<(f64, f64)> = (0..n)
        .into_par_iter()
        .step_by(ENERGY_CHUNK)
        .map(|start| (start..(start + ENERGY_CHUNK).min(n)).map(&f).fold((0.0, 0.0), |s, t| (s.0 + t.0, s.1 + t.1)))
        .collect();
    chunks.iter().fold((0.0, 0.0), |s, t| (s.0 + t.0, s.1 + t.1))
}
