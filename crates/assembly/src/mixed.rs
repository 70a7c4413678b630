//! Mixed (locking-free) formulations: the bulk part U of each model's energy
//! ([`VolumetricSplit`]) evaluated with a volume change averaged over a patch instead of
//! pointwise.
//!
//! Both are written as a displacement-only energy, the pressure and the averaged volume
//! having been condensed out exactly, so the force is −∂E/∂x and the tangent its Hessian:
//! symmetric, positive definite wherever the material is stable, and checked against
//! differences like the displacement kernels.
//!
//! - 10-node tets, [`Formulation::Mixed`] (P2–P0, the mean-dilatation element):
//!   E_e = Σ_q w_q Ψₛ(F_q) + V_e U(δ̄_e) with δ̄_e = (1/V_e) Σ_q w_q δ(F_q), the element's
//!   mean volume change. Equivalent to a pressure and a volume ratio constant per
//!   element, which is inf-sup stable with quadratic displacements.
//! - 10-node tets, [`Formulation::LinearPressure`]: a linear pressure per element with the
//!   element's bubble (P2⁺–P1disc), in [`crate::linear_pressure`]'s kernels.
//! - 10-node tets, [`Formulation::ContinuousPressure`] (P2–P1, Taylor–Hood with a lumped
//!   pressure mass): the vertex volumes below, each tet's share weighted by the vertex's
//!   linear shape function (see the section of that name further down).
//! - 4-node tets (the averaged nodal volume tet of Bonet and Burton, its volumes held at
//!   the interior vertices): each tet e shares its rest volume among its corners with
//!   weights w_ec ([`interior_weights`]: equal among the corners inside the mesh, none to
//!   those on its boundary, a quarter each where all four are on it); vertex a owns
//!   m_a = Σ_{e∋a} w_ea V_e and the volume change δ̄_a = Σ_{e∋a} w_ea V_e δ(F_e) / m_a;
//!   E = E_shear + Σ_a m_a U(δ̄_a). About one volume constraint per interior vertex instead
//!   of one per tet (about five per vertex) is what removes the locking. A vertex where
//!   tets of several materials meet carries one volume per material, so each material's
//!   constraint averages only over itself. The tangent's term (U''(δ̄_a)/m_a) ĝ_a ĝ_aᵀ,
//!   with ĝ_a = ∂(m_a δ̄_a)/∂x, couples every pair of vertices of a's patch: the stiffness
//!   pattern is (nearly) the two-ring of the mesh. E_shear is not Σ_e V_e Ψₛ(F_e) but its
//!   face-smoothed form (see [`crate::smoothing`]), which softens the linear tet's shear
//!   locking in bending.

use crate::element::{deformation_gradient, stiffness_from_tangent, TetRest};
use crate::pattern::BlockPattern;
use crate::quadratic;
use nalgebra::{Matrix3, SVector, Vector3};
use rayon::prelude::*;
use tetfem_material::{MaterialError, VolumetricEnergy, VolumetricSplit};

/// How the elements treat volume change.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Formulation {
    /// Displacement only: every quadrature point carries its own volume change. Locks
    /// (is far too stiff) as ν → 0.5, badly for 4-node tets, mildly for 10-node tets.
    #[default]
    Displacement,
    /// The bulk part of the energy sees a volume change averaged over a patch: no
    /// volumetric locking. 4-node tets: one volume per vertex (the averaged nodal volume
    /// tet), and the shear part evaluated on F averaged over each pair of tets sharing a
    /// face; 10-node tets: one per element (P2–P0, the mean-dilatation element). Every
    /// material must have a [`VolumetricSplit`].
    Mixed,
    /// 10-node tets only: a linear pressure per element with the element's bubble
    /// (P2⁺–P1disc), condensed. Stiffer than [`Mixed`](Self::Mixed) where there is one
    /// element through the depth of a bent part (6.5 % short of the converged deflection
    /// where `Mixed` is 16 % over), about as accurate from two on, and 5–15 times dearer
    /// per element.
    LinearPressure,
    /// 10-node tets only: a continuous linear pressure on the vertices (Taylor–Hood
    /// P2–P1 with its pressure mass lumped), condensed: the averaged nodal volume of
    /// 4-node tets, weighted by the vertices' linear shape functions. One pressure per
    /// vertex instead of one (or four) per element; widens the stiffness pattern to the
    /// nodes of each vertex's patch.
    ContinuousPressure,
}

impl Formulation {
    /// The scene-file name: `displacement`, `mixed` or `linear_pressure`.
    pub fn name(self) -> &'static str {
        match self {
            Formulation::Displacement => "displacement",
            Formulation::Mixed => "mixed",
            Formulation::LinearPressure => "linear_pressure",
            Formulation::ContinuousPressure => "continuous_pressure",
        }
    }

    /// Every formulation, in the order of the docs.
    pub const ALL: [Formulation; 4] =
        [Formulation::Displacement, Formulation::Mixed, Formulation::LinearPressure, Formulation::ContinuousPressure];

    /// Whether the formulation exists for 4-node tets (the 10-node pressures do not).
    pub fn on_linear_tets(self) -> bool {
        matches!(self, Formulation::Displacement | Formulation::Mixed)
    }
}

/// How 4-node tets share their volumes among their corners' volume nodes: equally among
/// the corners inside the mesh (`boundary[v]` false), none to those on its boundary; a
/// tet whose corners are all on the boundary shares equally among all four.
///
/// Why: a vertex on the boundary sees only the few tets on its side, so its volume
/// constraint pins the one layer of free vertices beneath it; where the boundary's motion
/// is prescribed that over-constrains the layer (measured: the H1 error of a
/// divergence-free field held on the whole boundary grew 1.6× from ν = 0.3 to 0.4999 with
/// a volume node at every vertex, 1.03× with these weights). The body's total volume is
/// still constrained, every tet's share going to some volume node.
pub(crate) fn interior_weights(tets: &[[usize; 4]], boundary: &[bool]) -> Vec<[f64; 4]> {
    tets.par_iter()
        .map(|t| {
            let inside = t.iter().filter(|&&v| !boundary[v]).count();
            if inside == 0 {
                [0.25; 4]
            } else {
                t.map(|v| if boundary[v] { 0.0 } else { 1.0 / inside as f64 })
            }
        })
        .collect()
}

/// The vertex volumes of the averaged nodal volume tet: one "volume node" per (vertex,
/// material) pair, with the tets that share it and the vertices they couple.
#[derive(Debug, Clone)]
pub(crate) struct NodalVolumes {
    /// m_a = Σ_{e∋a} w_ea V_e per volume node: its share of the rest volume.
    share: Vec<f64>,
    /// w_ec: the fraction of tet e's volume that its corner c's volume node holds (the
    /// four sum to 1).
    weight: Vec<[f64; 4]>,
    /// The material of each volume node.
    material: Vec<u32>,
    /// CSR offsets of `elems`.
    elem_ptr: Vec<usize>,
    /// Tets of each volume node, increasing.
    elems: Vec<u32>,
    /// Volume node of each corner of each tet (`u32::MAX` where the corner's weight is 0).
    of_element: Vec<[u32; 4]>,
    /// CSR offsets of `patch`.
    patch_ptr: Vec<usize>,
    /// Nodes of each volume node's elements, sorted.
    patch: Vec<u32>,
    /// Nodes per element: 4 or 10.
    stride: usize,
    /// For entry k of `elems` and local node b: position of that node in the volume
    /// node's patch (relative to `patch_ptr`), at `stride·k + b`.
    slots: Vec<u32>,
    /// CSR offsets of `touching`.
    touch_ptr: Vec<usize>,
    /// For each node: the volume nodes whose patch contains it, increasing, with the
    /// position of the node in that patch.
    touching: Vec<(u32, u32)>,
}

impl NodalVolumes {
    /// Volume nodes of `elements` (4- or 10-node tets whose first four nodes are the
    /// corners, numbered `0..num_vertices`; rest data `rest`, materials `material_of`),
    /// given the elements incident to each node in increasing order (CSR `inc_ptr`,
    /// `incidence`), each tet's volume shared among its corners by `weight` (a quarter
    /// each where `None`). A vertex that no tet gives a share has no volume node.
    pub fn new<const N: usize>(
        elements: &[[usize; N]],
        num_vertices: usize,
        rest: &[TetRest],
        material_of: &[u32],
        (inc_ptr, incidence): (&[usize], &[(u32, u8)]),
        weight: Option<Vec<[f64; 4]>>,
    ) -> Self {
        let num_nodes = inc_ptr.len() - 1;
        let weight = weight.unwrap_or_else(|| vec![[0.25; 4]; elements.len()]);
        assert_eq!(weight.len(), elements.len(), "one set of corner weights per element");
        let mut share = Vec::new();
        let mut material = Vec::new();
        let mut elem_ptr = vec![0];
        let mut elems = Vec::new();
        let mut of_element = vec![[u32::MAX; 4]; elements.len()];
        let mut mats: Vec<u32> = Vec::new();
        for v in 0..num_vertices {
            let inc = &incidence[inc_ptr[v]..inc_ptr[v + 1]];
            let shares = |&&(e, local): &&(u32, u8)| weight[e as usize][local as usize] > 0.0;
            mats.clear();
            mats.extend(inc.iter().filter(shares).map(|&(e, _)| material_of[e as usize]));
            mats.sort_unstable();
            mats.dedup();
            for &m in &mats {
                let id = material.len() as u32;
                let mut sum = 0.0;
                for &(e, local) in inc.iter().filter(shares).filter(|(e, _)| material_of[*e as usize] == m) {
                    elems.push(e);
                    sum += weight[e as usize][local as usize] * rest[e as usize].volume;
                    of_element[e as usize][local as usize] = id;
                }
                elem_ptr.push(elems.len());
                share.push(sum);
                material.push(m);
            }
        }
        let num_vn = material.len();
        let patches: Vec<Vec<u32>> = (0..num_vn)
            .into_par_iter()
            .map(|a| {
                let mut p: Vec<u32> = elems[elem_ptr[a]..elem_ptr[a + 1]]
                    .iter()
                    .flat_map(|&e| elements[e as usize].map(|w| w as u32))
                    .collect();
                p.sort_unstable();
                p.dedup();
                p
            })
            .collect();
        let mut patch_ptr = Vec::with_capacity(num_vn + 1);
        patch_ptr.push(0);
        for p in &patches {
            patch_ptr.push(patch_ptr.last().unwrap() + p.len());
        }
        let patch: Vec<u32> = patches.into_iter().flatten().collect();
        let slots: Vec<u32> = (0..num_vn)
            .into_par_iter()
            .flat_map_iter(|a| {
                let p = &patch[patch_ptr[a]..patch_ptr[a + 1]];
                elems[elem_ptr[a]..elem_ptr[a + 1]].iter().flat_map(move |&e| {
                    elements[e as usize].map(|w| p.binary_search(&(w as u32)).expect("node in its patch") as u32)
                })
            })
            .collect();
        let mut touch_ptr = vec![0usize; num_nodes + 1];
        for &w in &patch {
            touch_ptr[w as usize + 1] += 1;
        }
        for v in 0..num_nodes {
            touch_ptr[v + 1] += touch_ptr[v];
        }
        let mut fill = touch_ptr.clone();
        let mut touching = vec![(0u32, 0u32); patch.len()];
        for a in 0..num_vn {
            for (s, &w) in patch[patch_ptr[a]..patch_ptr[a + 1]].iter().enumerate() {
                touching[fill[w as usize]] = (a as u32, s as u32);
                fill[w as usize] += 1;
            }
        }
        NodalVolumes {
            share,
            weight,
            material,
            elem_ptr,
            elems,
            of_element,
            patch_ptr,
            patch,
            stride: N,
            slots,
            touch_ptr,
            touching,
        }
    }

    /// Number of volume nodes.
    pub fn len(&self) -> usize {
        self.material.len()
    }

    /// The nodes that share a volume node with node `v` (the pattern's extra couplings),
    /// pushed onto `out`.
    pub fn neighbours(&self, v: usize, out: &mut Vec<u32>) {
        for &(a, _) in &self.touching[self.touch_ptr[v]..self.touch_ptr[v + 1]] {
            let a = a as usize;
            out.extend_from_slice(&self.patch[self.patch_ptr[a]..self.patch_ptr[a + 1]]);
        }
    }

    /// The material of volume node `a`.
    pub fn material(&self, a: usize) -> usize {
        self.material[a] as usize
    }

    /// m_a, volume node `a`'s share of the rest volume.
    pub fn rest_share(&self, a: usize) -> f64 {
        self.share[a]
    }

    /// The volume nodes of the corners of tet `e` (all four valid unless a corner's
    /// weight is zero).
    pub fn of_element(&self, e: usize) -> [u32; 4] {
        self.of_element[e]
    }

    /// w_ec, the fraction of tet `e`'s volume its corner `c` holds.
    pub fn weight(&self, e: usize, c: usize) -> f64 {
        self.weight[e][c]
    }

    /// Σ_c w_ec values[a(c)]: tet `e`'s share of a value held per volume node (its
    /// pressure from the volume nodes' U′).
    pub fn element_mean(&self, values: &[f64], e: usize) -> f64 {
        (0..4)
            .filter(|&c| self.weight[e][c] > 0.0)
            .fold(0.0, |s, c| s + self.weight[e][c] * values[self.of_element[e][c] as usize])
    }

    /// The local corner (0..4) of element `e` that carries volume node `a`.
    pub fn corner_of(&self, e: usize, a: usize) -> usize {
        self.of_element[e].iter().position(|&b| b as usize == a).expect("volume node of the element")
    }

    /// δ̄_a = Σ_{e∋a} v_ea / m_a for every volume node, from each element's share of the
    /// volume change `weighted(e, corner)` (w_ec V_e δ_e for 4-node tets), each summed in
    /// increasing element order.
    pub fn averages(&self, weighted: impl Fn(usize, usize) -> f64 + Sync) -> Vec<f64> {
        (0..self.len())
            .into_par_iter()
            .map(|a| {
                self.elems[self.elem_ptr[a]..self.elem_ptr[a + 1]]
                    .iter()
                    .fold(0.0, |s, &e| s + weighted(e as usize, self.corner_of(e as usize, a)))
                    / self.share[a]
            })
            .collect()
    }

    /// A tet of volume node `a`, to name in an error.
    pub fn first_element(&self, a: usize) -> usize {
        self.elems[self.elem_ptr[a]] as usize
    }

    /// ĝ_a = Σ_{e∋a} ∂v_ea/∂x over the patch nodes of every volume node, from each
    /// element's share `grad_of(e, corner)` (for a 4-node tet w_ec V_e ∂δ/∂F · ∇N_b: the N
    /// 3-vectors).
    pub fn gradients<const N: usize>(
        &self,
        grad_of: impl Fn(usize, usize) -> [Vector3<f64>; N] + Sync,
    ) -> Vec<Vector3<f64>> {
        assert_eq!(N, self.stride, "nodes per element");
        let mut out = vec![Vector3::zeros(); self.patch.len()];
        let mut chunks: Vec<&mut [Vector3<f64>]> = Vec::with_capacity(self.len());
        let mut rest: &mut [Vector3<f64>] = &mut out;
        for a in 0..self.len() {
            let (head, tail) = rest.split_at_mut(self.patch_ptr[a + 1] - self.patch_ptr[a]);
            chunks.push(head);
            rest = tail;
        }
        chunks.into_par_iter().enumerate().for_each(|(a, dst)| {
            for k in self.elem_ptr[a]..self.elem_ptr[a + 1] {
                let e = self.elems[k] as usize;
                let g = grad_of(e, self.corner_of(e, a));
                for b in 0..N {
                    dst[self.slots[N * k + b] as usize] += g[b];
                }
            }
        });
        out
    }

    /// Adds Σ_a c_a ĝ_a ĝ_aᵀ to the CSR `values` of `pattern` (which must hold the volume
    /// nodes' couplings), row vertex by row vertex in parallel; each row sums its volume
    /// nodes in increasing order.
    pub fn add_rank_one<const N: usize>(
        &self,
        pattern: &BlockPattern<N>,
        coefficient: &[f64],
        gradients: &[Vector3<f64>],
        values: &mut [f64],
    ) {
        let n = pattern.num_nodes();
        let mut rows: Vec<&mut [f64]> = Vec::with_capacity(n);
        let mut rest: &mut [f64] = values;
        for v in 0..n {
            let (head, tail) = rest.split_at_mut(9 * (pattern.node_ptr[v + 1] - pattern.node_ptr[v]));
            rows.push(head);
            rest = tail;
        }
        rows.into_par_iter().enumerate().for_each(|(v, dst)| {
            let adj = &pattern.node_adj[pattern.node_ptr[v]..pattern.node_ptr[v + 1]];
            let width = 3 * adj.len();
            for &(a, s) in &self.touching[self.touch_ptr[v]..self.touch_ptr[v + 1]] {
                let a = a as usize;
                let c = coefficient[a];
                let base = self.patch_ptr[a];
                let gv = gradients[base + s as usize] * c;
                for (t, &w) in self.patch[base..self.patch_ptr[a + 1]].iter().enumerate() {
                    let col = 3 * adj.binary_search(&w).expect("volume-node coupling in the pattern");
                    let gw = &gradients[base + t];
                    for i in 0..3 {
                        for k in 0..3 {
                            dst[i * width + col + k] += gv[i] * gw[k];
                        }
                    }
                }
            }
        });
    }
}

/// Per-tet V_e δ(F_e), V_e Ψₛ(F_e) and the volume nodes' δ̄, p = U'(δ̄) at one state of
/// the averaged nodal volume tet.
pub(crate) struct NodalState {
    /// F per tet (4-node tets; empty for 10-node tets).
    pub f: Vec<Matrix3<f64>>,
    /// δ̄ per volume node.
    pub delta: Vec<f64>,
}

impl NodalState {
    /// F of every tet and δ̄ of every volume node at `x`.
    pub fn new(
        volumes: &NodalVolumes,
        rest: &[TetRest],
        splits: &[VolumetricSplit],
        material_of: &[u32],
        positions: impl Fn(usize) -> [Vector3<f64>; 4] + Sync,
    ) -> Self {
        let f: Vec<Matrix3<f64>> =
            (0..rest.len()).into_par_iter().map(|e| deformation_gradient(&rest[e], positions(e))).collect();
        let weighted: Vec<f64> = (0..rest.len())
            .into_par_iter()
            .map(|e| rest[e].volume * splits[material_of[e] as usize].volumetric.volume_change(&f[e]))
            .collect();
        NodalState { f, delta: volumes.averages(|e, c| volumes.weight(e, c) * weighted[e]) }
    }

    /// δ̄ of every volume node of 10-node tets at `x` (`positions(e)` gives element e's
    /// ten node positions); `f` stays empty, the kernels evaluating F at their points.
    pub fn quadratic(
        volumes: &NodalVolumes,
        rest: &[TetRest],
        splits: &[VolumetricSplit],
        material_of: &[u32],
        positions: impl Fn(usize) -> [Vector3<f64>; quadratic::NODES] + Sync,
    ) -> Self {
        let weighted: Vec<[f64; 4]> = (0..rest.len())
            .into_par_iter()
            .map(|e| corner_volume_changes(&rest[e], &splits[material_of[e] as usize].volumetric, &positions(e)))
            .collect();
        // ∫_e λ_c δ is corner c's share; its weight, ∫_e λ_c / V_e, is the uniform ¼.
        NodalState { f: Vec::new(), delta: volumes.averages(|e, c| weighted[e][c]) }
    }

    /// U'(δ̄_a) per volume node, or the first volume node (lowest index) where U is
    /// undefined, with the error.
    pub fn pressures(
        &self,
        volumes: &NodalVolumes,
        splits: &[VolumetricSplit],
    ) -> Result<Vec<f64>, (usize, MaterialError)> {
        (0..volumes.len())
            .into_par_iter()
            .map(|a| splits[volumes.material(a)].volumetric.pressure(self.delta[a]).map_err(|e| (a, e)))
            .collect()
    }
}

/// Force of a P1 tet under the averaged nodal volume energy: −V (s Pₛ(F) + p̄ ∂δ/∂F) ∇N_b,
/// s being the share of the tet's shear it carries on its own F (1 without face
/// smoothing).
pub(crate) fn nodal_element_force(
    rest: &TetRest,
    split: &VolumetricSplit,
    f: &Matrix3<f64>,
    pressure: f64,
    shear_share: f64,
    out: &mut [f64],
) -> Result<(), MaterialError> {
    // A tet whose every face is smoothed carries no shear on its own F, which need not be
    // admissible then (only the domains' F̃ and the vertex volumes are).
    let shear = if shear_share > 0.0 { split.shear.first_piola(f)? * shear_share } else { Matrix3::zeros() };
    let p = shear + split.volumetric.volume_change_gradient(f) * pressure;
    for (a, g) in rest.grads().iter().enumerate() {
        let fa = -rest.volume * (p * g);
        out[3 * a..3 * a + 3].copy_from_slice(fa.as_slice());
    }
    Ok(())
}

/// The tet's local part of the averaged nodal volume tangent, V Dᵀ (s Cₛ + p̄ ∂²δ/∂F²) D
/// (s as in [`nodal_element_force`]).
pub(crate) fn nodal_element_stiffness(
    rest: &TetRest,
    split: &VolumetricSplit,
    f: &Matrix3<f64>,
    pressure: f64,
    shear_share: f64,
    out: &mut [f64],
) -> Result<(), MaterialError> {
    let hessian = split.volumetric.volume_change_hessian(f) * pressure;
    let c = if shear_share > 0.0 { split.shear.first_piola_derivative(f)? * shear_share + hessian } else { hessian };
    stiffness_from_tangent(rest, &c, out);
    Ok(())
}

/// w V_e ∂δ/∂F(F_e) ∇N_b for the four nodes b: the share of ĝ of the volume node holding
/// the fraction w of the tet.
pub(crate) fn volume_gradient(rest: &TetRest, u: &VolumetricEnergy, f: &Matrix3<f64>, w: f64) -> [Vector3<f64>; 4] {
    let gd = u.volume_change_gradient(f) * (w * rest.volume);
    rest.grads().map(|g| gd * g)
}

// ---------------------------------------------------------------------------------------
// 10-node tets: P2–P0, the mean-dilatation element
// ---------------------------------------------------------------------------------------

/// δ̄_e = ¼ Σ_q δ(F_q) (the 4-point rule weighs each point V/4).
pub(crate) fn mean_volume_change(rest: &TetRest, u: &VolumetricEnergy, x: &[Vector3<f64>; quadratic::NODES]) -> f64 {
    0.25 * quadratic::POINTS
        .iter()
        .map(|l| u.volume_change(&quadratic::deformation_gradient_at(&quadratic::grads(rest, l), x)))
        .fold(0.0, |s, t| s + t)
}

/// Σ_q (V/4) Ψₛ(F_q) + V U(δ̄), and its rounding bound (as the displacement kernel's).
pub(crate) fn mean_dilatation_energy(
    rest: &TetRest,
    split: &VolumetricSplit,
    x: &[Vector3<f64>; quadratic::NODES],
    with_roundoff: bool,
) -> (f64, f64) {
    let (shear, shear_err) = quadratic::element_energy(rest, split.shear.as_ref(), x, |m, f| {
        let psi = m.energy_density(f);
        (psi, if with_roundoff { m.energy_density_roundoff(f, psi) } else { 0.0 })
    });
    let delta = mean_volume_change(rest, &split.volumetric, x);
    let u = split.volumetric.energy(delta);
    let err = if with_roundoff { rest.volume * split.volumetric.energy_roundoff(delta, u) } else { 0.0 };
    (shear + rest.volume * u, shear_err + err)
}

/// Force −Σ_q (V/4) (Pₛ(F_q) + U'(δ̄) ∂δ/∂F(F_q)) ∇N_a, 30 values.
pub(crate) fn mean_dilatation_force(
    rest: &TetRest,
    split: &VolumetricSplit,
    x: &[Vector3<f64>; quadratic::NODES],
    out: &mut [f64],
) -> Result<(), MaterialError> {
    let pressure = split.volumetric.pressure(mean_volume_change(rest, &split.volumetric, x))?;
    force_with_point_pressures(rest, split, x, &[pressure; 4], out)
}

/// Force −Σ_q (V/4) (Pₛ(F_q) + p_q ∂δ/∂F(F_q)) ∇N_a with the pressure p_q at each of the
/// four points, 30 values.
fn force_with_point_pressures(
    rest: &TetRest,
    split: &VolumetricSplit,
    x: &[Vector3<f64>; quadratic::NODES],
    point_pressures: &[f64; 4],
    out: &mut [f64],
) -> Result<(), MaterialError> {
    out.fill(0.0);
    let w = rest.volume / 4.0;
    for (l, &pq) in quadratic::POINTS.iter().zip(point_pressures) {
        let g = quadratic::grads(rest, l);
        let f = quadratic::deformation_gradient_at(&g, x);
        let p = split.shear.first_piola(&f)? + split.volumetric.volume_change_gradient(&f) * pq;
        for a in 0..quadratic::NODES {
            let fa = -w * (p * g[a]);
            for c in 0..3 {
                out[3 * a + c] += fa[c];
            }
        }
    }
    Ok(())
}

/// Tangent Σ_q (V/4) Dᵀ (Cₛ + U' ∂²δ/∂F²) D + (U''/V) ĝ ĝᵀ with ĝ = Σ_q (V/4) Dᵀ ∂δ/∂F,
/// 30×30 row-major.
pub(crate) fn mean_dilatation_stiffness(
    rest: &TetRest,
    split: &VolumetricSplit,
    x: &[Vector3<f64>; quadratic::NODES],
    out: &mut [f64],
) -> Result<(), MaterialError> {
    const M: usize = 3 * quadratic::NODES;
    let u = &split.volumetric;
    let delta = mean_volume_change(rest, u, x);
    let (pressure, stiffness) = (u.pressure(delta)?, u.stiffness(delta)?);
    out.fill(0.0);
    let w = rest.volume / 4.0;
    let mut ghat = SVector::<f64, M>::zeros();
    for l in &quadratic::POINTS {
        let g = quadratic::grads(rest, l);
        let f = quadratic::deformation_gradient_at(&g, x);
        let c = split.shear.first_piola_derivative(&f)? + u.volume_change_hessian(&f) * pressure;
        quadratic::add_point_stiffness(&g, &c, w, out);
        let gd = u.volume_change_gradient(&f);
        for a in 0..quadratic::NODES {
            let v = gd * g[a] * w;
            for k in 0..3 {
                ghat[3 * a + k] += v[k];
            }
        }
    }
    let s = stiffness / rest.volume;
    for r in 0..M {
        for c in 0..M {
            out[r * M + c] += s * ghat[r] * ghat[c];
        }
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------
// 10-node tets: a continuous linear pressure (P2–P1, Taylor–Hood, with a lumped pressure
// mass)
// ---------------------------------------------------------------------------------------
//
// The vertex volumes of the averaged nodal volume tet, weighted by the linear (vertex)
// shape functions: w_ea = ∫_e λ_a δ(F) dV = Σ_q (V/4) λ_a(ξ_q) δ(F_q), S_a/4 = Σ_e ∫_e λ_a,
// δ̄_a = Σ_e w_ea / (S_a/4), E = Σ_e ∫_e Ψₛ + Σ_a (S_a/4) U(δ̄_a). For linear elasticity
// this is the Taylor–Hood element with its pressure mass matrix lumped, condensed exactly:
// inf-sup stable, one pressure per vertex. The pressure felt at a point is the vertex
// pressures interpolated linearly, p̄(ξ) = Σ_a λ_a(ξ) U'(δ̄_a).

/// w_ec = Σ_q (V/4) λ_c(ξ_q) δ(F_q) for the four corners c.
pub(crate) fn corner_volume_changes(
    rest: &TetRest,
    u: &VolumetricEnergy,
    x: &[Vector3<f64>; quadratic::NODES],
) -> [f64; 4] {
    let w = rest.volume / 4.0;
    let mut out = [0.0; 4];
    for l in &quadratic::POINTS {
        let d = w * u.volume_change(&quadratic::deformation_gradient_at(&quadratic::grads(rest, l), x));
        for c in 0..4 {
            out[c] += l[c] * d;
        }
    }
    out
}

/// p̄ at the element's quadrature points from its corners' vertex pressures.
fn point_pressures(corner_pressures: &[f64; 4]) -> [f64; 4] {
    quadratic::POINTS.map(|l| (0..4).fold(0.0, |s, c| s + l[c] * corner_pressures[c]))
}

/// The corner pressures of element `corners` from the volume nodes' `values`.
pub(crate) fn corner_values(values: &[f64], corners: [u32; 4]) -> [f64; 4] {
    corners.map(|a| values[a as usize])
}

/// Force −Σ_q (V/4) (Pₛ(F_q) + p̄_q ∂δ/∂F(F_q)) ∇N_b, 30 values.
pub(crate) fn continuous_pressure_force(
    rest: &TetRest,
    split: &VolumetricSplit,
    x: &[Vector3<f64>; quadratic::NODES],
    corner_pressures: &[f64; 4],
    out: &mut [f64],
) -> Result<(), MaterialError> {
    force_with_point_pressures(rest, split, x, &point_pressures(corner_pressures), out)
}

/// The element's local part of the tangent, Σ_q (V/4) Dᵀ (Cₛ + p̄_q ∂²δ/∂F²) D, 30×30
/// row-major; the vertex volumes' rank-one terms are added by
/// [`NodalVolumes::add_rank_one`].
pub(crate) fn continuous_pressure_stiffness(
    rest: &TetRest,
    split: &VolumetricSplit,
    x: &[Vector3<f64>; quadratic::NODES],
    corner_pressures: &[f64; 4],
    out: &mut [f64],
) -> Result<(), MaterialError> {
    out.fill(0.0);
    let w = rest.volume / 4.0;
    for (l, pq) in quadratic::POINTS.iter().zip(point_pressures(corner_pressures)) {
        let g = quadratic::grads(rest, l);
        let f = quadratic::deformation_gradient_at(&g, x);
        let c = split.shear.first_piola_derivative(&f)? + split.volumetric.volume_change_hessian(&f) * pq;
        quadratic::add_point_stiffness(&g, &c, w, out);
    }
    Ok(())
}

/// ∂w_ec/∂x_b = Σ_q (V/4) λ_c(ξ_q) ∂δ/∂F(F_q) ∇N_b(ξ_q) for the ten nodes b: the
/// element's share of corner c's ĝ.
pub(crate) fn continuous_pressure_gradient(
    rest: &TetRest,
    u: &VolumetricEnergy,
    x: &[Vector3<f64>; quadratic::NODES],
    corner: usize,
) -> [Vector3<f64>; quadratic::NODES] {
    let w = rest.volume / 4.0;
    let mut out = [Vector3::zeros(); quadratic::NODES];
    for l in &quadratic::POINTS {
        let g = quadratic::grads(rest, l);
        let gd = u.volume_change_gradient(&quadratic::deformation_gradient_at(&g, x)) * (w * l[corner]);
        for b in 0..quadratic::NODES {
            out[b] += gd * g[b];
        }
    }
    out
}
