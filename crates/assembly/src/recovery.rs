//! Recovered nodal stresses and an error indicator: superconvergent patch recovery
//! (Zienkiewicz and Zhu, 1992) and the Zienkiewicz–Zhu estimate of the error in energy.
//!
//! The stress of a displacement element is discontinuous between elements and least
//! accurate at their nodes, but more accurate than anywhere else at a few points inside
//! (the centroid of a 4-node tet, the four Gauss points of a 10-node tet). Recovery fits,
//! over the patch of elements around each interior vertex, a polynomial of the element's
//! degree (linear for 4-node tets, quadratic for 10-node tets) to the stresses at those
//! points by least squares, in the rest coordinates, and evaluates it at the vertex. A
//! vertex on the boundary fits over a wider patch, the elements of every vertex of its
//! one-ring, so that its value is not extrapolated from one side (fitting its own few
//! elements, or evaluating one interior neighbour's fit at it, was measured far worse at
//! the corners of a box). An edge node of a 10-node tet takes the mean of its two
//! vertices' fits. Where a patch's points do not determine a quadratic (a part one
//! element thick) the fit drops to linear, and where not even that, the node takes the
//! mean of its elements' stresses; [`RecoveredStress::fallback_nodes`] counts the nodes
//! so treated.
//!
//! The indicator of an element is the energy norm of the difference between the recovered
//! field σ* (interpolated from the nodes with the element's shape functions) and the raw
//! one σ_h, η_e² = ∫_e (σ* − σ_h) : C⁻¹ : (σ* − σ_h) dV, with C the material's tangent at
//! rest (its [`linearized`](tetfem_material::Material::linearized) Lamé constants); the
//! global estimate is η = (Σ η_e²)^½. Where the recovered field is the better one (smooth
//! solutions, asymptotically), η estimates the energy norm of the true error.
//!
//! Limits: the fits run over all the elements around a vertex, so where two materials
//! meet the jump of the stress is smoothed over (the indicator is large there); under the
//! mixed formulations the bulk part of each sample is the element's pressure (its mean,
//! for the linear and continuous pressures).

use crate::postprocess::cauchy_at;
use crate::{linear_pressure, quadratic, Assembler, AssemblyError, ElementOrder};
use nalgebra::{Matrix3, SMatrix, SymmetricEigen, Vector3};
use rayon::prelude::*;
use tetfem_mesh::TetMesh;

/// Terms of the quadratic basis: the most any fit uses.
const MAX_TERMS: usize = 10;
/// Independent components of a symmetric stress: xx, yy, zz, xy, yz, zx.
const COMPONENTS: usize = 6;
/// A fit whose normal matrix (in coordinates scaled to the patch) has an eigenvalue ratio
/// below this is ill-posed: its points lie (nearly) on a plane or a line.
const MIN_CONDITION: f64 = 1e-10;

/// Nodal stresses recovered from a solution, with the error indicator.
#[derive(Debug, Clone, PartialEq)]
pub struct RecoveredStress {
    /// Recovered Cauchy stress per node (the vertices, then for 10-node tets the edge
    /// nodes), in Pa, symmetric.
    pub nodal: Vec<Matrix3<f64>>,
    /// η_e per element: the energy norm of σ* − σ_h over it, in √J.
    pub indicator: Vec<f64>,
    /// η = (Σ η_e²)^½, in √J.
    pub estimate: f64,
    /// (∫ σ_h : C⁻¹ : σ_h dV)^½, the energy norm of the raw stress, in √J.
    pub stress_norm: f64,
    /// Nodes whose value came from a fit of lower degree than the element's or from the
    /// mean of their elements' stresses.
    pub fallback_nodes: usize,
}

impl RecoveredStress {
    /// η / (‖σ_h‖² + η²)^½: the estimated error relative to the energy norm of the
    /// solution (0 where nothing is stressed).
    pub fn relative_estimate(&self) -> f64 {
        let total = (self.stress_norm * self.stress_norm + self.estimate * self.estimate).sqrt();
        if total > 0.0 {
            self.estimate / total
        } else {
            0.0
        }
    }

    /// The recovered stress in element `e` of `asm` at barycentric point `l`,
    /// interpolated from its nodes with its shape functions.
    ///
    /// # Panics
    /// If `e` is out of range, or `asm` is not the assembler the stresses were recovered on.
    #[track_caller]
    pub fn at(&self, asm: &Assembler, e: usize, l: &[f64; 4]) -> Matrix3<f64> {
        let nodes = asm.element_nodes(e);
        let shape = shape_values(asm.order(), l);
        nodes.iter().zip(&shape).fold(Matrix3::zeros(), |s, (&n, &w)| s + self.nodal[n] * w)
    }
}

/// The element's shape functions at `l`: the barycentric coordinates for 4-node tets.
pub(crate) fn shape_values(order: ElementOrder, l: &[f64; 4]) -> Vec<f64> {
    match order {
        ElementOrder::Tet4 => l.to_vec(),
        ElementOrder::Tet10 => quadratic::shape_functions(l).to_vec(),
    }
}

/// The points where the raw stress is most accurate, and the degree of the fit.
fn sampling(order: ElementOrder) -> (&'static [[f64; 4]], usize) {
    const CENTROID: [[f64; 4]; 1] = [[0.25; 4]];
    match order {
        ElementOrder::Tet4 => (&CENTROID, 1),
        ElementOrder::Tet10 => (&quadratic::POINTS, 2),
    }
}

fn terms(degree: usize) -> usize {
    if degree == 1 {
        4
    } else {
        MAX_TERMS
    }
}

/// The polynomial basis at scaled local coordinates `d`: 1, x, y, z (and x², y², z²,
/// xy, yz, zx), zero past the degree's terms.
fn basis(d: &Vector3<f64>, degree: usize) -> [f64; MAX_TERMS] {
    let mut p = [0.0; MAX_TERMS];
    p[..4].copy_from_slice(&[1.0, d.x, d.y, d.z]);
    if degree >= 2 {
        p[4..].copy_from_slice(&[d.x * d.x, d.y * d.y, d.z * d.z, d.x * d.y, d.y * d.z, d.z * d.x]);
    }
    p
}

fn components(s: &Matrix3<f64>) -> [f64; COMPONENTS] {
    [s[(0, 0)], s[(1, 1)], s[(2, 2)], s[(0, 1)], s[(1, 2)], s[(2, 0)]]
}

fn tensor(c: &[f64; COMPONENTS]) -> Matrix3<f64> {
    Matrix3::new(c[0], c[3], c[5], c[3], c[1], c[4], c[5], c[4], c[2])
}

/// A patch's least-squares solve over a fixed number of terms (nalgebra's eigensolver
/// needs the size as a type).
macro_rules! patch_solve {
    ($name:ident, $m:expr) => {
        /// The least-squares coefficients of the first terms, as many as the macro's size
        /// (the rest zero), or `None` where the normal matrix is too ill-conditioned: its
        /// eigenvalue range, with the unused terms' (an identity block, eigenvalue 1) as if
        /// they were fitted too, spans more than 1 / [`MIN_CONDITION`].
        fn $name(
            samples: &[(Vector3<f64>, [f64; COMPONENTS])],
            center: Vector3<f64>,
            scale: f64,
            degree: usize,
        ) -> Option<SMatrix<f64, MAX_TERMS, COMPONENTS>> {
            let mut normal = SMatrix::<f64, $m, $m>::zeros();
            let mut rhs = SMatrix::<f64, $m, COMPONENTS>::zeros();
            for (x, s) in samples {
                let p = basis(&((x - center) / scale), degree);
                for i in 0..$m {
                    for j in 0..$m {
                        normal[(i, j)] += p[i] * p[j];
                    }
                    for c in 0..COMPONENTS {
                        rhs[(i, c)] += p[i] * s[c];
                    }
                }
            }
            let eigen = SymmetricEigen::new(normal);
            let unused = if $m < MAX_TERMS { (1.0, 1.0) } else { (f64::INFINITY, 0.0f64) };
            let (lo, hi) = eigen.eigenvalues.iter().fold(unused, |(lo, hi), &v| (lo.min(v), hi.max(v)));
            if lo.is_nan() || lo <= MIN_CONDITION * hi {
                return None;
            }
            let solved = normal.cholesky()?.solve(&rhs);
            let mut coefficients = SMatrix::<f64, MAX_TERMS, COMPONENTS>::zeros();
            coefficients.fixed_view_mut::<$m, COMPONENTS>(0, 0).copy_from(&solved);
            Some(coefficients)
        }
    };
}

patch_solve!(solve_linear, 4);
patch_solve!(solve_quadratic, MAX_TERMS);

/// One patch's least-squares polynomial.
#[derive(Debug, Clone)]
struct Fit {
    center: Vector3<f64>,
    scale: f64,
    degree: usize,
    coefficients: SMatrix<f64, MAX_TERMS, COMPONENTS>,
}

impl Fit {
    /// Fits the samples `(position, stress components)`; `None` where they do not
    /// determine the polynomial.
    fn new(center: Vector3<f64>, samples: &[(Vector3<f64>, [f64; COMPONENTS])], degree: usize) -> Option<Fit> {
        let m = terms(degree);
        if samples.len() < m {
            return None;
        }
        let scale = samples.iter().map(|(x, _)| (x - center).norm()).fold(0.0, f64::max);
        if scale <= 0.0 || !scale.is_finite() {
            return None;
        }
        let coefficients = match m {
            4 => solve_linear(samples, center, scale, degree)?,
            _ => solve_quadratic(samples, center, scale, degree)?,
        };
        Some(Fit { center, scale, degree, coefficients })
    }

    fn eval(&self, x: &Vector3<f64>) -> [f64; COMPONENTS] {
        let p = basis(&((x - self.center) / self.scale), self.degree);
        let mut out = [0.0; COMPONENTS];
        for (c, o) in out.iter_mut().enumerate() {
            *o = (0..MAX_TERMS).fold(0.0, |s, i| s + p[i] * self.coefficients[(i, c)]);
        }
        out
    }
}

/// Node → elements holding it, increasing (CSR), over `num_nodes` nodes.
fn incidence(asm: &Assembler, num_nodes: usize, corners_only: bool) -> (Vec<usize>, Vec<u32>) {
    let nodes_of = |e: usize| {
        let n = asm.element_nodes(e);
        if corners_only {
            &n[..4]
        } else {
            n
        }
    };
    let mut ptr = vec![0usize; num_nodes + 1];
    for e in 0..asm.num_elements() {
        for &n in nodes_of(e) {
            ptr[n + 1] += 1;
        }
    }
    for n in 0..num_nodes {
        ptr[n + 1] += ptr[n];
    }
    let mut fill = ptr.clone();
    let mut elems = vec![0u32; ptr[num_nodes]];
    for e in 0..asm.num_elements() {
        for &n in nodes_of(e) {
            elems[fill[n]] = e as u32;
            fill[n] += 1;
        }
    }
    (ptr, elems)
}

/// Recovers the nodal stresses of `asm` (on `mesh`, whose vertices are its first nodes) at
/// `positions` and computes the error indicator (see the module docs).
///
/// Deterministic: every sum runs in a fixed order, whatever the thread count.
///
/// # Errors
/// As [`element_stresses`](crate::element_stresses): an inverted element, a material
/// failure or a stress that overflows.
///
/// # Panics
/// If `positions` does not have [`Assembler::num_dofs`] entries, or `mesh` is not the
/// mesh of `asm`.
#[track_caller]
pub fn recover_stresses(asm: &Assembler, mesh: &TetMesh, positions: &[f64]) -> Result<RecoveredStress, AssemblyError> {
    assert_eq!(positions.len(), asm.num_dofs(), "position vector length");
    assert_eq!(mesh.num_tets(), asm.num_elements(), "the assembler's mesh");
    let order = asm.order();
    let (points, degree) = sampling(order);
    let mixed = asm.pressures(positions)?;
    let rest = asm.rest_positions();
    let rest_of = |n: usize| Vector3::new(rest[3 * n], rest[3 * n + 1], rest[3 * n + 2]);
    let at_point = |e: usize, l: &[f64; 4]| {
        asm.element_nodes(e)[..4].iter().zip(l).fold(Vector3::zeros(), |s, (&v, &w)| s + rest_of(v) * w)
    };
    let stress = |e: usize, l: &[f64; 4]| {
        let f = asm.deformation_gradient_at(positions, e, l);
        cauchy_at(asm, e, &f, asm.element_material(e), mixed.as_deref())
    };
    // The raw stress at every sampling point, element by element.
    let samples: Vec<(Vector3<f64>, [f64; COMPONENTS])> = (0..asm.num_elements())
        .into_par_iter()
        .flat_map_iter(|e| points.iter().map(move |l| stress(e, l).map(|s| (at_point(e, l), components(&s)))))
        .collect::<Result<_, _>>()?;
    let per_element = points.len();
    let num_vertices = mesh.num_vertices();
    let (vptr, velems) = incidence(asm, num_vertices, true);
    let mut boundary = vec![false; num_vertices];
    for face in mesh.boundary_faces() {
        for v in face {
            boundary[v] = true;
        }
    }
    // A vertex's patch: its elements, or for a vertex on the boundary the elements of
    // every vertex of its one-ring, so the fit has samples on all sides of the interior
    // next to it instead of being extrapolated from one interior patch.
    // Filled into buffers each task keeps (no allocation per vertex): a boundary
    // vertex's elements are found once each by a stamp per element, then sorted (the
    // patch's samples in element order, as the fit's sums need).
    struct Scratch {
        stamp: Vec<u32>,
        elems: Vec<u32>,
        patch: Vec<(Vector3<f64>, [f64; COMPONENTS])>,
    }
    let num_elements = asm.num_elements();
    let scratch = || Scratch { stamp: vec![u32::MAX; num_elements], elems: Vec::new(), patch: Vec::new() };
    let patch_samples = |v: usize, Scratch { stamp, elems, patch }: &mut Scratch| {
        let own = &velems[vptr[v]..vptr[v + 1]];
        let elems: &[u32] = if boundary[v] {
            elems.clear();
            for &e in own {
                for &w in &asm.element_nodes(e as usize)[..4] {
                    for &f in &velems[vptr[w]..vptr[w + 1]] {
                        if std::mem::replace(&mut stamp[f as usize], v as u32) != v as u32 {
                            elems.push(f);
                        }
                    }
                }
            }
            elems.sort_unstable();
            elems
        } else {
            // The vertex's own elements, increasing (see `incidence`).
            own
        };
        patch.clear();
        patch.extend(
            elems
                .iter()
                .flat_map(|&e| samples[e as usize * per_element..(e as usize + 1) * per_element].iter().copied()),
        );
    };
    // Each vertex's fit, and whether it had to drop to a linear one (or to none). Tasks
    // of 4,096 vertices at the least, each with its own buffers.
    let fits: Vec<(Option<Fit>, bool)> = (0..num_vertices)
        .into_par_iter()
        .with_min_len(4096)
        .map_init(scratch, |scratch, v| {
            patch_samples(v, scratch);
            let samples = &scratch.patch;
            match Fit::new(rest_of(v), samples, degree) {
                Some(fit) => (Some(fit), false),
                None if degree > 1 => (Fit::new(rest_of(v), samples, 1), true),
                None => (None, true),
            }
        })
        .collect();
    let num_nodes = asm.num_nodes();
    let (nptr, nelems) = incidence(asm, num_nodes, false);
    let element_mean = |n: usize| {
        let mut sum = Matrix3::zeros();
        let mut count = 0.0f64;
        for &e in &nelems[nptr[n]..nptr[n + 1]] {
            for (_, s) in &samples[e as usize * per_element..(e as usize + 1) * per_element] {
                sum += tensor(s);
                count += 1.0;
            }
        }
        sum / count.max(1.0)
    };
    let recovered: Vec<(Matrix3<f64>, bool)> = (0..num_nodes)
        .into_par_iter()
        .map(|n| {
            let x = rest_of(n);
            // A vertex takes its own fit; an edge node the mean of its two vertices'.
            let holders: Vec<usize> = if n < num_vertices {
                vec![n]
            } else {
                let e = nelems[nptr[n]] as usize;
                let local = asm.element_nodes(e).iter().position(|&m| m == n).expect("node of the element");
                tetfem_mesh::TET_EDGES[local - 4].map(|c| asm.element_nodes(e)[c]).to_vec()
            };
            let usable: Vec<&Fit> = holders.iter().filter_map(|&v| fits[v].0.as_ref()).collect();
            if usable.is_empty() {
                return (element_mean(n), true);
            }
            let sum = usable.iter().fold([0.0; COMPONENTS], |mut s, fit| {
                let value = fit.eval(&x);
                for c in 0..COMPONENTS {
                    s[c] += value[c];
                }
                s
            });
            let reduced = usable.len() < holders.len() || holders.iter().any(|&v| fits[v].1);
            (tensor(&sum.map(|s| s / usable.len() as f64)), reduced)
        })
        .collect();
    let fallback_nodes = recovered.iter().filter(|(_, fallback)| *fallback).count();
    let nodal: Vec<Matrix3<f64>> = recovered.into_iter().map(|(s, _)| s).collect();
    // The indicator: a rule exact for the squared difference (degree 2 for 4-node tets,
    // 4 for 10-node tets).
    let rule: Vec<([f64; 4], f64)> = match order {
        ElementOrder::Tet4 => quadratic::POINTS.iter().map(|l| (*l, 0.25)).collect(),
        ElementOrder::Tet10 => linear_pressure::rule().to_vec(),
    };
    let per_element_norms: Vec<(f64, f64)> = (0..asm.num_elements())
        .into_par_iter()
        .map(|e| -> Result<(f64, f64), AssemblyError> {
            let lame = asm.element_material(e).linearized().lame();
            let compliance = |s: &Matrix3<f64>| {
                (s.norm_squared() - lame.lambda / (3.0 * lame.lambda + 2.0 * lame.mu) * s.trace().powi(2))
                    / (2.0 * lame.mu)
            };
            let nodes = asm.element_nodes(e);
            let volume = asm.rest_volume(e);
            let constant = (order == ElementOrder::Tet4).then(|| tensor(&samples[e].1));
            let (mut error, mut norm) = (0.0, 0.0);
            for (l, w) in &rule {
                let raw = match constant {
                    Some(s) => s,
                    None => stress(e, l)?,
                };
                let shape = shape_values(order, l);
                let star = nodes.iter().zip(&shape).fold(Matrix3::zeros(), |s, (&n, &w)| s + nodal[n] * w);
                error += w * compliance(&(star - raw));
                norm += w * compliance(&raw);
            }
            Ok((volume * error, volume * norm))
        })
        .collect::<Result<_, _>>()?;
    let indicator = per_element_norms.iter().map(|(e, _)| e.max(0.0).sqrt()).collect();
    let (error, norm) = per_element_norms.iter().fold((0.0, 0.0), |s, t| (s.0 + t.0, s.1 + t.1));
    Ok(RecoveredStress {
        nodal,
        indicator,
        estimate: error.max(0.0).sqrt(),
        stress_norm: norm.max(0.0).sqrt(),
        fallback_nodes,
    })
}

/// For 10-node tets, the raw stress of the quadratic displacement evaluated at every node
/// of every element and averaged over the elements holding the node, in element order (for
/// 4-node tets the mean of the elements' constant stresses); Cauchy, in Pa.
///
/// # Errors
/// As [`element_stresses`](crate::element_stresses).
///
/// # Panics
/// If `positions` does not have [`Assembler::num_dofs`] entries.
#[track_caller]
pub fn nodal_average_stresses(asm: &Assembler, positions: &[f64]) -> Result<Vec<Matrix3<f64>>, AssemblyError> {
    assert_eq!(positions.len(), asm.num_dofs(), "position vector length");
    let mixed = asm.pressures(positions)?;
    let num_nodes = asm.num_nodes();
    let (ptr, elems) = incidence(asm, num_nodes, false);
    (0..num_nodes)
        .into_par_iter()
        .map(|n| {
            let mut sum = Matrix3::zeros();
            for &e in &elems[ptr[n]..ptr[n + 1]] {
                let e = e as usize;
                let local = asm.element_nodes(e).iter().position(|&m| m == n).expect("node of the element");
                let l = node_barycentric(local);
                let f = asm.deformation_gradient_at(positions, e, &l);
                sum += cauchy_at(asm, e, &f, asm.element_material(e), mixed.as_deref())?;
            }
            Ok(sum / (ptr[n + 1] - ptr[n]).max(1) as f64)
        })
        .collect()
}

/// Barycentric coordinates of local node `a` of a 10-node tet (corners, then the edges
/// of [`tetfem_mesh::TET_EDGES`]).
fn node_barycentric(a: usize) -> [f64; 4] {
    let mut l = [0.0; 4];
    if a < 4 {
        l[a] = 1.0;
    } else {
        let [i, j] = tetfem_mesh::TET_EDGES[a - 4];
        l[i] = 0.5;
        l[j] = 0.5;
    }
    l
}
