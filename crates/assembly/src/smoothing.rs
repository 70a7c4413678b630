//! The face-smoothed shear of the averaged nodal volume tet: the shear part Ψₛ of the
//! energy evaluated on a deformation gradient averaged over the two tets that share each
//! face, instead of on each tet's own.
//!
//! Each tet gives a quarter of its rest volume to each of its four faces. A face between
//! two tets e₁, e₂ of one material is a smoothing domain of volume V_f = (V₁ + V₂)/4 with
//! F̃_f = (V₁F₁ + V₂F₂)/(V₁ + V₂); a face on the boundary (or between materials) keeps its
//! tet's F. So E_shear = Σ_f V_f Ψₛ(F̃_f) + Σ_e (b_e/4) V_e Ψₛ(F_e), b_e being the number
//! of tet e's faces that are not shared with a tet of its material.
//!
//! Why: a 4-node tet's constant strain cannot bend, and a beam meshed with them is too
//! stiff in shear even where nothing is incompressible (3 % short of the converged tip
//! deflection at eight tets through the depth, ν = 0.3). Averaging F over face pairs softens
//! exactly that (the face-based smoothed FEM of Nguyen-Thoi, Liu, Lam and Zhang, 2009),
//! and F̃ is linear in the positions of the five nodes, so the domain is a 5-node element
//! with gradients g̃_k = Σ_t (V_t/(V₁ + V₂)) ∇N_{t,k}: the energy stays exact, the force is
//! −∂E/∂x and the tangent its Hessian. A linear field has one F everywhere, so the patch
//! test still passes. The volumetric part keeps its vertex volumes, which are what removes
//! the volumetric locking; the two together are a selective smoothed tet (face-smoothed
//! shear, node-smoothed volume). The stiffness pattern must hold each pair's two opposite
//! vertices ([`opposite_vertices`]): the vertex volumes' patches hold them only where a
//! face vertex has a volume, which boundary vertices mostly do not.

use crate::element::TetRest;
use crate::pattern::{BlockPattern, ExtraElements};
use nalgebra::{Matrix3, Vector3};
use rayon::prelude::*;
use tetfem_material::{vec_index, Material, MaterialError, Matrix9};

/// Nodes of a smoothing domain: the first tet's vertex opposite the face, the face's
/// three vertices, the second tet's opposite vertex.
pub(crate) const DOMAIN_NODES: usize = 5;

/// The face-smoothing domains of a 4-node mesh and the share of shear each tet keeps.
#[derive(Debug, Clone)]
pub(crate) struct FaceDomains {
    /// The domains as 5-node elements, with their places in the stiffness pattern.
    extra: ExtraElements<DOMAIN_NODES>,
    /// The two tets of each domain, the lower index first.
    tets: Vec<[u32; 2]>,
    /// g̃_k of the five nodes.
    grads: Vec<[Vector3<f64>; DOMAIN_NODES]>,
    /// V_f.
    volume: Vec<f64>,
    /// b_e/4 per tet: the fraction of its volume whose shear it keeps on its own F.
    own: Vec<f64>,
}

/// The faces of a 4-node mesh, sorted by their vertices: each with its tet and the tet's
/// local vertex opposite it. A face inside the mesh appears twice, a boundary face once.
pub(crate) struct Faces(Vec<([usize; 3], u32, u8)>);

impl Faces {
    /// The four faces of every tet of `tets`.
    pub fn new(tets: &[[usize; 4]]) -> Self {
        let mut faces: Vec<([usize; 3], u32, u8)> = tets
            .par_iter()
            .enumerate()
            .flat_map_iter(|(e, t)| {
                (0..4).map(move |i| {
                    let mut f = [t[(i + 1) % 4], t[(i + 2) % 4], t[(i + 3) % 4]];
                    f.sort_unstable();
                    (f, e as u32, i as u8)
                })
            })
            .collect();
        faces.par_sort_unstable();
        Faces(faces)
    }

    /// The runs of equal faces, as index ranges into the sorted list.
    fn runs(&self) -> impl Iterator<Item = std::ops::Range<usize>> + '_ {
        let f = &self.0;
        let mut i = 0;
        std::iter::from_fn(move || {
            (i < f.len()).then(|| {
                let start = i;
                while i < f.len() && f[i].0 == f[start].0 {
                    i += 1;
                }
                start..i
            })
        })
    }

    /// Whether each of `num_nodes` nodes is a vertex of a boundary face (a face of one tet
    /// only).
    pub fn boundary_vertices(&self, num_nodes: usize) -> Vec<bool> {
        let mut boundary = vec![false; num_nodes];
        for run in self.runs().filter(|r| r.len() == 1) {
            for &v in &self.0[run.start].0 {
                boundary[v] = true;
            }
        }
        boundary
    }

    /// The pairs of tets of one material that share a face, each as its two tets (lower
    /// index first) and their local vertices opposite the face, in increasing order. A
    /// face shared by more than two tets (a mesh the validator rejects) pairs its first
    /// two.
    pub fn pairs(&self, material_of: &[u32]) -> Vec<([u32; 2], [u8; 2])> {
        let mut pairs: Vec<([u32; 2], [u8; 2])> = self
            .runs()
            .filter(|r| r.len() >= 2)
            .map(|r| (self.0[r.start], self.0[r.start + 1]))
            .filter(|((_, e1, _), (_, e2, _))| material_of[*e1 as usize] == material_of[*e2 as usize])
            .map(|((_, e1, l1), (_, e2, l2))| ([e1, e2], [l1, l2]))
            .collect();
        pairs.par_sort_unstable();
        pairs
    }
}

/// The couplings face pairs add beyond their tets' own: each pair's two opposite vertices,
/// as neighbour lists per node (CSR offsets, neighbours).
pub(crate) fn opposite_vertices(
    tets: &[[usize; 4]],
    pairs: &[([u32; 2], [u8; 2])],
    num_nodes: usize,
) -> (Vec<usize>, Vec<u32>) {
    let ends =
        |&([e1, e2], [l1, l2]): &([u32; 2], [u8; 2])| (tets[e1 as usize][l1 as usize], tets[e2 as usize][l2 as usize]);
    let mut ptr = vec![0usize; num_nodes + 1];
    for (a, b) in pairs.iter().map(ends) {
        ptr[a + 1] += 1;
        ptr[b + 1] += 1;
    }
    for v in 0..num_nodes {
        ptr[v + 1] += ptr[v];
    }
    let mut fill = ptr.clone();
    let mut adj = vec![0u32; ptr[num_nodes]];
    for (a, b) in pairs.iter().map(ends) {
        adj[fill[a]] = b as u32;
        fill[a] += 1;
        adj[fill[b]] = a as u32;
        fill[b] += 1;
    }
    (ptr, adj)
}

impl FaceDomains {
    /// The domains of the face `pairs` of `tets` (rest data `rest`), placed in `pattern`,
    /// which must couple every two nodes of two face-sharing tets (their own couplings
    /// and [`opposite_vertices`]). The domains and their sums are in the pairs' order,
    /// fixed by the mesh.
    pub fn new<const M: usize>(
        tets: &[[usize; 4]],
        rest: &[TetRest],
        pairs: Vec<([u32; 2], [u8; 2])>,
        pattern: &BlockPattern<M>,
    ) -> Self {
        let mut own = vec![1.0; tets.len()];
        for (t, _) in &pairs {
            own[t[0] as usize] -= 0.25;
            own[t[1] as usize] -= 0.25;
        }
        let built: Vec<([usize; DOMAIN_NODES], [Vector3<f64>; DOMAIN_NODES], f64)> = pairs
            .par_iter()
            .map(|&([e1, e2], [l1, l2])| {
                let (t1, t2) = (&tets[e1 as usize], &tets[e2 as usize]);
                let (r1, r2) = (&rest[e1 as usize], &rest[e2 as usize]);
                let (l1, l2) = (l1 as usize, l2 as usize);
                let total = r1.volume + r2.volume;
                let (w1, w2) = (r1.volume / total, r2.volume / total);
                let nodes = [t1[l1], t1[(l1 + 1) % 4], t1[(l1 + 2) % 4], t1[(l1 + 3) % 4], t2[l2]];
                let (g1, g2) = (r1.grads(), r2.grads());
                let mut g = [Vector3::zeros(); DOMAIN_NODES];
                for k in 0..4 {
                    g[k] += g1[(l1 + k) % 4] * w1;
                }
                for (j, gj) in g2.iter().enumerate() {
                    let slot =
                        if j == l2 { 4 } else { (1..4).find(|&s| nodes[s] == t2[j]).expect("the tets share the face") };
                    g[slot] += gj * w2;
                }
                (nodes, g, 0.25 * total)
            })
            .collect();
        let mut elements = Vec::with_capacity(built.len());
        let mut grads = Vec::with_capacity(built.len());
        let mut volume = Vec::with_capacity(built.len());
        for (n, g, v) in built {
            elements.push(n);
            grads.push(g);
            volume.push(v);
        }
        FaceDomains {
            extra: ExtraElements::new(pattern, elements),
            tets: pairs.into_iter().map(|(t, _)| t).collect(),
            grads,
            volume,
            own,
        }
    }

    /// Number of domains.
    pub fn len(&self) -> usize {
        self.volume.len()
    }

    /// b_e/4: the share of tet `e`'s volume whose shear it keeps on its own F.
    pub fn own_share(&self, e: usize) -> f64 {
        self.own[e]
    }

    /// The first of domain `f`'s two tets (its material is the domain's; errors name it).
    pub fn first_tet(&self, f: usize) -> usize {
        self.tets[f][0] as usize
    }

    /// F̃ of domain `f` at positions `x` (flat, 3 per node).
    pub fn deformation_gradient(&self, f: usize, x: &[f64]) -> Matrix3<f64> {
        let mut m = Matrix3::zeros();
        for (&v, g) in self.extra.elements[f].iter().zip(&self.grads[f]) {
            let xv = Vector3::new(x[3 * v], x[3 * v + 1], x[3 * v + 2]);
            m += xv * g.transpose();
        }
        m
    }

    /// V_f Ψₛ(F̃_f) and its rounding bound (zero unless `with_roundoff`).
    pub fn energy(&self, f: usize, shear: &dyn Material, x: &[f64], with_roundoff: bool) -> (f64, f64) {
        let fg = self.deformation_gradient(f, x);
        let psi = shear.energy_density(&fg);
        let v = self.volume[f];
        (v * psi, if with_roundoff { v * shear.energy_density_roundoff(&fg, psi) } else { 0.0 })
    }

    /// Adds −∂(V_f Ψₛ(F̃_f))/∂x of every domain to `out` (`shear(f)` being domain f's
    /// material); on failure `out` is zero and the error names the domain's first tet.
    pub fn add_force<'a, S>(&self, shear: S, x: &[f64], out: &mut [f64]) -> Result<(), (usize, MaterialError)>
    where
        S: Fn(usize) -> &'a dyn Material,
        S: Sync,
    {
        self.extra
            .add_vector(out, |f, fe| {
                let p = shear(f).first_piola(&self.deformation_gradient(f, x))?;
                for (k, g) in self.grads[f].iter().enumerate() {
                    let fk = -self.volume[f] * (p * g);
                    fe[3 * k..3 * k + 3].copy_from_slice(fk.as_slice());
                }
                Ok(())
            })
            .map_err(|(f, err)| (self.first_tet(f), err))
    }

    /// Adds the Hessian of every domain's V_f Ψₛ(F̃_f) to the CSR `values` of `pattern`;
    /// on failure `values` are zero and the error names the domain's first tet.
    pub fn add_stiffness<'a, S, const M: usize>(
        &self,
        shear: S,
        x: &[f64],
        pattern: &BlockPattern<M>,
        values: &mut [f64],
    ) -> Result<(), (usize, MaterialError)>
    where
        S: Fn(usize) -> &'a dyn Material,
        S: Sync,
    {
        self.extra
            .add_matrix(pattern, values, |f, ke| {
                let c = shear(f).first_piola_derivative(&self.deformation_gradient(f, x))?;
                domain_stiffness(&self.grads[f], self.volume[f], &c, ke);
                Ok(())
            })
            .map_err(|(f, err)| (self.first_tet(f), err))
    }
}

/// V Dᵀ C D for a domain with gradients `g`: D[(i + 3j), (3b + k)] = δik g_b,j; 15×15
/// row-major.
fn domain_stiffness(g: &[Vector3<f64>; DOMAIN_NODES], volume: f64, c: &Matrix9, out: &mut [f64]) {
    const W: usize = 3 * DOMAIN_NODES;
    let mut cd = [[0.0f64; W]; 9];
    for (r, row) in cd.iter_mut().enumerate() {
        for b in 0..DOMAIN_NODES {
            for k in 0..3 {
                row[3 * b + k] = (0..3).map(|l| c[(r, vec_index(k, l))] * g[b][l]).fold(0.0, |s, t| s + t);
            }
        }
    }
    for a in 0..DOMAIN_NODES {
        for i in 0..3 {
            let dst = &mut out[(3 * a + i) * W..(3 * a + i + 1) * W];
            for (col, d) in dst.iter_mut().enumerate() {
                let s = (0..3).map(|j| cd[vec_index(i, j)][col] * g[a][j]).fold(0.0, |s, t| s + t);
                *d = volume * s;
            }
        }
    }
}
