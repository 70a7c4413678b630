//! Smoothed-aggregation algebraic multigrid (Vaněk–Mandel–Brezina) for elasticity: the
//! preconditioner whose cost per conjugate-gradient solve stays linear in the mesh size.
//!
//! Setup, level by level: the strength of connection between nodes (Frobenius norms of
//! the stiffness's node blocks, so the three components of a node stay together),
//! aggregation of nodes (on the finest level a root, its neighbours, and the nodes up to
//! two rings out that no other root claims first, about 35 nodes of a tet mesh; one ring
//! on the coarse levels; see [`MultigridOptions::finest_rings`]), a tentative
//! prolongator that reproduces the near-null space (the
//! six rigid-body modes) exactly on every aggregate (per-aggregate QR), one damped Jacobi
//! step to smooth it, and the Galerkin coarse operator PᵀAP; below a few thousand unknowns
//! the coarsest operator is factored by Cholesky. The cycle is a V-cycle with Chebyshev
//! smoothing over D⁻¹A, the same before and after the coarse correction, so that it is a
//! symmetric positive definite preconditioner for CG.
//!
//! Every operator and transfer is stored in dense blocks (`amg/bsr.rs`): 3×3 per node on
//! the finest level, 6×6 per aggregate below, so products read one index per block, and
//! the set-up's products (A·T, A·P, Pᵀ(AP)) do one bookkeeping step per block pair.
//!
//! Every product, of the set-up and of the cycle, is summed row by row in a fixed order
//! (rows in parallel), and the aggregation's choices are sequential: the preconditioner,
//! and so the CG iterates, are bitwise the
//! same for any thread count, except for the coarse Cholesky solve (see [`Cholesky`]).

mod bsr;

use crate::cholesky::{Cholesky, Ordering};
use crate::SolveError;
use bsr::{Bsr, Layout};
use nalgebra::DMatrix;
use rayon::prelude::*;
use sprs::CsMat;

/// The near-null space of an operator, the vectors it maps to (almost) zero, that coarse
/// levels must represent exactly: for elasticity the rigid-body modes.
#[derive(Debug, Clone, PartialEq)]
pub struct NearNullSpace {
    /// The unknowns of block (node) `b` are `block_ptr[b]..block_ptr[b + 1]`.
    pub block_ptr: Vec<usize>,
    /// `modes[i * count + m]`: mode `m` at unknown `i`.
    pub modes: Vec<f64>,
    /// Number of modes.
    pub count: usize,
}

impl NearNullSpace {
    /// The six rigid-body modes (three translations, three rotations about the centroid)
    /// of the free DOFs `free` (sorted, flat `3·node + component`) of nodes at `positions`
    /// (flat, all DOFs); each node's free DOFs form one block.
    pub fn rigid_body(positions: &[f64], free: &[usize]) -> Self {
        let nodes = positions.len() / 3;
        let mut centre = [0.0; 3];
        for v in 0..nodes {
            for (c, s) in centre.iter_mut().enumerate() {
                *s += positions[3 * v + c] / nodes.max(1) as f64;
            }
        }
        let mut block_ptr = vec![0];
        for i in 1..free.len() {
            if free[i - 1] / 3 != free[i] / 3 {
                block_ptr.push(i);
            }
        }
        let rows: Vec<[f64; 6]> = free
            .par_iter()
            .map(|&d| {
                let v = d / 3;
                let [x, y, z] = [0, 1, 2].map(|c| positions[3 * v + c] - centre[c]);
                // Translations e_c and rotations ω × p about x, y, z.
                match d % 3 {
                    0 => [1.0, 0.0, 0.0, 0.0, z, -y],
                    1 => [0.0, 1.0, 0.0, -z, 0.0, x],
                    _ => [0.0, 0.0, 1.0, y, -x, 0.0],
                }
            })
            .collect();
        let modes = rows.into_flattened();
        if !free.is_empty() {
            block_ptr.push(free.len());
        }
        NearNullSpace { block_ptr, modes, count: 6 }
    }

    /// Number of unknowns.
    pub fn len(&self) -> usize {
        self.block_ptr.last().copied().unwrap_or(0)
    }

    /// Whether there are no unknowns.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// Settings of the multigrid hierarchy.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default, deny_unknown_fields))]
pub struct MultigridOptions {
    /// Two nodes are strongly connected when ‖A_ij‖ ≥ θ·√(‖A_ii‖‖A_jj‖) (block norms).
    pub strength: f64,
    /// The coarsest level, factored by Cholesky, has at most about this many unknowns.
    pub coarse_size: usize,
    /// Levels at most.
    pub max_levels: usize,
    /// Degree of the Chebyshev smoother (products with A per smoothing).
    pub smoother_degree: usize,
    /// How far the finest level's aggregates reach, in rings of the strength graph: a
    /// root whose neighbourhood this many rings out is still free takes its neighbours,
    /// and the nodes left join a neighbouring aggregate this many times over. 2 (the
    /// default) makes aggregates of about 35 nodes of a tet mesh and a coarse level
    /// under half the size one ring makes; coarse levels aggregate by one ring.
    pub finest_rings: usize,
}

impl Default for MultigridOptions {
    fn default() -> Self {
        MultigridOptions { strength: 0.0, coarse_size: 3000, max_levels: 12, smoother_degree: 2, finest_rings: 2 }
    }
}

/// Most modes of a near-null space, and so unknowns of a coarse block.
const MODES: usize = 6;
/// Most unknowns of a finest-level block (a node).
const NODE: usize = 3;

/// One level above the coarsest, its unknowns in blocks of B: its operator, smoother and
/// transfers to the next level (whose unknowns come in blocks of [`MODES`]).
#[derive(Debug, Clone)]
struct Level<const B: usize> {
    /// The operator, padded, symmetrized and rounded to f32 (the cycle's; see
    /// [`Bsr::symmetric_f32`]).
    a: Bsr<B, B, f32>,
    /// Real unknowns per block.
    widths: Vec<u8>,
    /// 1 / diag(A), zero at the padding.
    inv_diag: Vec<f64>,
    /// Estimate of ρ(D⁻¹A).
    rho: f64,
    /// The tentative prolongator (kept for refreshes), and the smoothed one and its
    /// transpose in f32.
    tentative: Bsr<B, MODES>,
    p: Bsr<B, MODES, f32>,
    pt: Bsr<MODES, B, f32>,
}

/// The finest level: the matrix's block copy in f64 (CG's products), the level, and the
/// layout of the matrix's unknowns in padded vectors.
#[derive(Debug)]
struct Finest {
    a: Bsr<NODE, NODE>,
    level: Level<NODE>,
    layout: Layout<NODE>,
}

/// The coarsest level's Cholesky factor and how its real unknowns sit in the padded
/// vectors of the level above (`None`: the matrix itself, not padded).
#[derive(Debug)]
struct Coarsest {
    chol: Cholesky,
    layout: Option<Layout<MODES>>,
    /// nnz of the matrix factored, to tell a changed pattern.
    nnz: usize,
}

/// A smoothed-aggregation hierarchy for one matrix, applied as a V-cycle.
///
/// It keeps its own block copies of the finest operator: in f64 (half the scalar CSR's
/// bytes) for [`multiply`](Self::multiply), in f32 for its smoother.
#[derive(Debug)]
pub struct Multigrid {
    /// The finest level, when the matrix is too large to be the coarsest itself, with the
    /// layout of the matrix's unknowns in its padded vectors.
    finest: Option<Finest>,
    /// The levels between the finest and the coarsest.
    coarse_levels: Vec<Level<MODES>>,
    coarsest: Coarsest,
    degree: usize,
    /// nnz of every level's operator (real unknowns), the finest first.
    nnz: Vec<usize>,
    /// Real unknowns of every level, the finest first.
    sizes: Vec<usize>,
}

/// Rows per parallel task of [`spmv`]: enough work to amortize a task.
const ROWS_PER_TASK: usize = 512;

/// y = A x for CSR `a`, rows in parallel, each row summed in its stored order (so the bits
/// do not depend on the thread count), on the raw CSR arrays.
pub(crate) fn spmv(a: &CsMat<f64>, x: &[f64], y: &mut [f64]) {
    let (indptr, indices, data) = (a.indptr(), a.indices(), a.data());
    let indptr = indptr.raw_storage();
    y.par_chunks_mut(ROWS_PER_TASK).enumerate().for_each(|(c, ys)| {
        for (k, yi) in ys.iter_mut().enumerate() {
            let i = c * ROWS_PER_TASK + k;
            let (lo, hi) = (indptr[i], indptr[i + 1]);
            *yi = row_dot(&indices[lo..hi], &data[lo..hi], x);
        }
    });
}

/// Σ_k values[k]·x[indices[k]] in four interleaved partial sums added in a fixed order: one
/// running sum would wait on each addition's latency (the product is not memory-bound
/// then), four keep the pipeline full, and the bits still do not depend on the threads.
#[inline]
pub(crate) fn row_dot(indices: &[usize], values: &[f64], x: &[f64]) -> f64 {
    let mut s = [0.0f64; 4];
    let (ic, vc) = (indices.chunks_exact(4), values.chunks_exact(4));
    let (it, vt) = (ic.remainder(), vc.remainder());
    for (j, v) in ic.zip(vc) {
        s[0] += v[0] * x[j[0]];
        s[1] += v[1] * x[j[1]];
        s[2] += v[2] * x[j[2]];
        s[3] += v[3] * x[j[3]];
    }
    let tail = it.iter().zip(vt).fold(0.0, |t, (&j, v)| t + v * x[j]);
    ((s[0] + s[1]) + (s[2] + s[3])) + tail
}

/// Estimate of the largest eigenvalue of D⁻¹A (similar to the symmetric D^{-1/2}AD^{-1/2})
/// by power iteration from a fixed start, so the estimate is reproducible; the vector
/// steps run in parallel, norms summed over fixed chunks.
fn spectral_radius<const B: usize, T: bsr::Value>(a: &Bsr<B, B, T>, inv_diag: &[f64]) -> f64 {
    const CHUNK: usize = 4096;
    let norm = |v: &[f64]| {
        let parts: Vec<f64> = v.par_chunks(CHUNK).map(|c| c.iter().map(|x| x * x).sum::<f64>()).collect();
        parts.iter().sum::<f64>().sqrt()
    };
    let n = inv_diag.len();
    let mut x: Vec<f64> =
        (0..n).map(|i| if inv_diag[i] == 0.0 { 0.0 } else { 1.0 + ((i * 7919) % 13) as f64 / 13.0 }).collect();
    let mut y = vec![0.0; n];
    let mut scale = norm(&x);
    let mut rho = 0.0;
    for _ in 0..20 {
        if scale == 0.0 {
            break;
        }
        // y = D⁻¹A (x / |x|), the division folded into the diagonal scaling.
        a.spmv(&x, &mut y);
        y.par_iter_mut().zip(inv_diag.par_iter()).for_each(|(v, d)| *v *= d / scale);
        rho = norm(&y);
        scale = rho;
        std::mem::swap(&mut x, &mut y);
    }
    rho
}

/// 1 / diag(A) (zero at the padding), or the first real unknown (counted from
/// `real_offset` of each block, see [`Layout`]) whose diagonal entry is not positive.
fn inverse_diagonal<const B: usize>(a: &Bsr<B, B>, widths: &[u8]) -> Result<Vec<f64>, SolveError> {
    let mut inv_diag = vec![0.0; B * widths.len()];
    let mut real = 0;
    for (b, &w) in widths.iter().enumerate() {
        let block = a.diagonal_block(b);
        for s in 0..w as usize {
            let d = block.map_or(0.0, |v| v[s][s]);
            if !(d > 0.0 && d.is_finite()) {
                return Err(SolveError::NotPositiveDefinite { unknown: real });
            }
            inv_diag[B * b + s] = 1.0 / d;
            real += 1;
        }
    }
    Ok(inv_diag)
}

/// A level's aggregates and tentative prolongator: strength graph (Frobenius norms of
/// the operator's blocks), aggregation of blocks, and per aggregate the QR factorization
/// of the near-null space on it, whose Q is the prolongator's block column and whose R
/// the next level's near-null space. `modes`: `count` values per padded unknown. Returns
/// the prolongator, the next level's real widths and its padded modes. `rings`: see
/// [`aggregate`].
fn tentative<const B: usize>(
    a: &Bsr<B, B>,
    widths: &[u8],
    modes: &[f64],
    count: usize,
    strength: f64,
    rings: usize,
) -> (Bsr<B, MODES>, Vec<u8>, Vec<f64>) {
    let nb = widths.len();
    let frobenius = |v: &[[f64; B]; B]| v.iter().flatten().map(|x| x * x).sum::<f64>().sqrt();
    let self_norm: Vec<f64> = (0..nb).into_par_iter().map(|b| a.diagonal_block(b).map_or(0.0, frobenius)).collect();
    let strong: Vec<Vec<usize>> = (0..nb)
        .into_par_iter()
        .map(|b| {
            a.row(b)
                .filter(|&(c, v)| {
                    let s = frobenius(v);
                    c != b && s > 0.0 && s >= strength * (self_norm[b] * self_norm[c]).sqrt()
                })
                .map(|(c, _)| c)
                .collect()
        })
        .collect();
    let (agg, aggregates) = aggregate(&strong, rings);
    let mut members: Vec<Vec<usize>> = vec![Vec::new(); aggregates];
    for (b, &g) in agg.iter().enumerate() {
        members[g].push(b);
    }
    // Per aggregate, B_g = Q R over its real unknowns: Q's columns are the tentative
    // prolongator's, R the coarse near-null space.
    let mut values = vec![[[0.0; MODES]; B]; nb];
    let mut next_widths = Vec::with_capacity(aggregates);
    let mut next_modes = vec![0.0; MODES * count * aggregates];
    for (g, blocks) in members.iter().enumerate() {
        let unknowns: Vec<(usize, usize)> =
            blocks.iter().flat_map(|&b| (0..widths[b] as usize).map(move |s| (b, s))).collect();
        let bg = DMatrix::from_fn(unknowns.len(), count, |r, c| {
            let (b, s) = unknowns[r];
            modes[(B * b + s) * count + c]
        });
        let qr = bg.qr();
        let (q, r) = (qr.q(), qr.r());
        let cols = q.ncols();
        for (local, &(b, s)) in unknowns.iter().enumerate() {
            for c in 0..cols {
                values[b][s][c] = q[(local, c)];
            }
        }
        for c in 0..cols {
            for mode in 0..count {
                next_modes[(MODES * g + c) * count + mode] = r[(c, mode)];
            }
        }
        next_widths.push(cols as u8);
    }
    let t = Bsr {
        row_ptr: (0..=nb).collect(),
        cols: agg.iter().map(|&g| g as u32).collect(),
        values,
        block_cols: aggregates,
    };
    (t, next_widths, next_modes)
}

/// Aggregates of the blocks of a strength graph (`strong[b]`: b's strong neighbours, a
/// symmetric relation) and their number: a root whose neighbourhood up to `rings` rings
/// out is still free takes itself and its first ring; then, `rings` times over, each
/// block left joins the aggregate of a neighbour that has one (the first in `strong[b]`'s
/// order, as it stood before the pass), so every aggregate stays connected; what is left
/// then forms aggregates of its own with its free neighbours.
///
/// One ring makes aggregates of a block and its neighbours, about 15 nodes of a tet
/// mesh; two rings space the roots farther apart and grow each aggregate by the blocks
/// between them, about 35 nodes.
fn aggregate(strong: &[Vec<usize>], rings: usize) -> (Vec<usize>, usize) {
    const NONE: usize = usize::MAX;
    let nb = strong.len();
    let mut agg = vec![NONE; nb];
    let mut aggregates = 0;
    let free_within = |agg: &[usize], b: usize| {
        let mut ring: Vec<usize> = vec![b];
        for _ in 0..rings {
            let mut next = Vec::new();
            for &c in &ring {
                for &d in &strong[c] {
                    if agg[d] != NONE {
                        return false;
                    }
                    next.push(d);
                }
            }
            ring = next;
        }
        true
    };
    for b in 0..nb {
        if agg[b] == NONE && free_within(&agg, b) {
            agg[b] = aggregates;
            for &c in &strong[b] {
                agg[c] = aggregates;
            }
            aggregates += 1;
        }
    }
    for _ in 0..rings {
        agg = (0..nb)
            .into_par_iter()
            .map(|b| match agg[b] {
                NONE => strong[b].iter().map(|&c| agg[c]).find(|&g| g != NONE).unwrap_or(NONE),
                g => g,
            })
            .collect();
    }
    for b in 0..nb {
        if agg[b] == NONE {
            agg[b] = aggregates;
            for &c in &strong[b] {
                if agg[c] == NONE {
                    agg[c] = aggregates;
                }
            }
            aggregates += 1;
        }
    }
    (agg, aggregates)
}

/// A level's smoother and transfers from its operator and tentative prolongator, and the
/// next level's operator: P = (I − ω D⁻¹A) T with ω = 4 / (3ρ(D⁻¹A)), which damps T's
/// high-energy components, and Pᵀ A P (`exactly_symmetric`: A is, bit for bit).
fn galerkin<const B: usize>(
    a: &Bsr<B, B>,
    widths: Vec<u8>,
    tentative: Bsr<B, MODES>,
    exactly_symmetric: bool,
) -> Result<(Level<B>, Bsr<MODES, MODES>), SolveError> {
    let inv_diag = inverse_diagonal(a, &widths)?;
    // A coarse operator is exactly symmetric already (mirrored); an assembled one is
    // symmetrized.
    let cycle_a = if exactly_symmetric { a.to_f32() } else { a.symmetric_f32() };
    let rho = spectral_radius(&cycle_a, &inv_diag);
    let omega = 4.0 / (3.0 * rho);
    let p = tentative.smoothed(Bsr::times(a, &tentative), &inv_diag, omega);
    let pt = p.transpose();
    // PᵀAP is symmetric: its upper half, mirrored (exactly symmetric, so that its f32
    // copy rounds both halves alike). A·P, the largest matrix of the set-up, is dropped
    // before the mirroring.
    let upper = {
        let ap = Bsr::times(a, &p);
        Bsr::times_upper(&pt, &ap)
    };
    let ac = upper.mirrored_upper();
    drop(upper);
    let level = Level { a: cycle_a, widths, inv_diag, rho, tentative, p: p.to_f32(), pt: pt.to_f32() };
    Ok((level, ac))
}

impl Multigrid {
    /// The hierarchy for `a` (square CSR, symmetric positive definite, both triangles)
    /// with near-null space `nns` (of `a`'s unknowns; blocks of at most three unknowns,
    /// at most six modes).
    ///
    /// # Errors
    /// [`SolveError::InvalidMatrix`] if the sizes differ, a block has more than three
    /// unknowns or there are more than six modes; [`SolveError::NotPositiveDefinite`] if
    /// a diagonal entry is not positive; the coarse Cholesky's errors.
    pub fn new(a: &CsMat<f64>, nns: &NearNullSpace, options: &MultigridOptions) -> Result<Self, SolveError> {
        let invalid = |reason: String| SolveError::InvalidMatrix { reason: format!("multigrid: {reason}") };
        if a.rows() != a.cols() || a.rows() != nns.len() || nns.modes.len() != nns.len() * nns.count {
            return Err(invalid(format!(
                "a {}×{} matrix for a near-null space of {} unknowns",
                a.rows(),
                a.cols(),
                nns.len()
            )));
        }
        if nns.count > MODES || nns.count == 0 {
            return Err(invalid(format!("{} near-null modes (1 to {MODES} are supported)", nns.count)));
        }
        let layout = Layout::<NODE>::new(&nns.block_ptr)
            .ok_or_else(|| invalid(format!("a near-null block of more than {NODE} unknowns or none")))?;
        let mut nnz = vec![a.nnz()];
        let mut sizes = vec![a.rows()];
        let degree = options.smoother_degree.max(1);
        if a.rows() <= options.coarse_size || options.max_levels < 2 {
            let coarsest = Coarsest::factor(a, None)?;
            return Ok(Multigrid { finest: None, coarse_levels: Vec::new(), coarsest, degree, nnz, sizes });
        }
        let a0 = Bsr::from_csr(a, &layout);
        let (t0, mut widths, mut modes) = tentative(
            &a0,
            &layout.widths,
            &layout.to_padded_modes(&nns.modes, nns.count),
            nns.count,
            options.strength,
            options.finest_rings.max(1),
        );
        let coarse_real: usize = widths.iter().map(|&w| w as usize).sum();
        if coarse_real >= a.rows() {
            let coarsest = Coarsest::factor(a, None)?;
            return Ok(Multigrid { finest: None, coarse_levels: Vec::new(), coarsest, degree, nnz, sizes });
        }
        let (level0, mut current) = galerkin(&a0, layout.widths.clone(), t0, false)?;
        nnz.push(current.real_nnz(&widths, &widths));
        sizes.push(coarse_real);
        let mut coarse_levels = Vec::new();
        loop {
            let n = *sizes.last().expect("the finest");
            if n <= options.coarse_size || coarse_levels.len() + 2 >= options.max_levels {
                break;
            }
            let (t, next_widths, next_modes) = tentative(&current, &widths, &modes, nns.count, options.strength, 1);
            let next_real: usize = next_widths.iter().map(|&w| w as usize).sum();
            if next_real >= n {
                break; // no coarsening left
            }
            // A level that would coarsen to a handful of unknowns (under a tenth of the
            // coarse size) is factored itself when even a dense factor of it would hold
            // under a tenth of the finest operator's entries: the coarsest correction is
            // what the cycle's convergence rests on (the 160×64×64 beam's 3,042 → 54
            // unknowns took CG from 34 to 51 iterations), and at that size its solve
            // costs little beside the finest level's products.
            if 10 * next_real < options.coarse_size && 5 * n * n <= a.nnz() {
                break;
            }
            let (level, next) = galerkin(&current, widths, t, true)?;
            coarse_levels.push(level);
            current = next;
            widths = next_widths;
            modes = next_modes;
            nnz.push(current.real_nnz(&widths, &widths));
            sizes.push(next_real);
        }
        let coarse_layout = Layout::from_widths(widths);
        let coarsest = Coarsest::factor(&current.to_real_csr(&coarse_layout), Some(coarse_layout))?;
        let finest = Finest { a: a0, level: level0, layout };
        Ok(Multigrid { finest: Some(finest), coarse_levels, coarsest, degree, nnz, sizes })
    }

    /// The hierarchy for new values of the matrix it was built for (same pattern, as a
    /// Newton tangent): the aggregates and tentative prolongators, which depend only on
    /// the pattern's strong connections and the near-null space, are kept; the smoothed
    /// prolongators, Galerkin operators and smoother bounds are recomputed, and the
    /// coarsest level is refactored on its symbolic analysis when its pattern held.
    ///
    /// # Errors
    /// As [`new`](Self::new).
    pub fn refresh(&mut self, a: &CsMat<f64>) -> Result<(), SolveError> {
        self.check_size(a)?;
        self.nnz[0] = a.nnz();
        let Some(finest) = &mut self.finest else {
            return self.coarsest.refactor(a);
        };
        let tentative = std::mem::replace(&mut finest.level.tentative, empty());
        finest.a = Bsr::from_csr(a, &finest.layout);
        let (level, mut current) = galerkin(&finest.a, finest.layout.widths.clone(), tentative, false)?;
        finest.level = level;
        for l in 0..self.coarse_levels.len() {
            let old = &mut self.coarse_levels[l];
            let (tentative, widths) = (std::mem::replace(&mut old.tentative, empty()), std::mem::take(&mut old.widths));
            let (level, next) = galerkin(&current, widths, tentative, true)?;
            self.coarse_levels[l] = level;
            current = next;
        }
        let layout = self.coarsest.layout.as_ref().expect("a padded coarsest level");
        self.nnz[self.sizes.len() - 1] = current.real_nnz(&layout.widths, &layout.widths);
        let coarsest = current.to_real_csr(layout);
        self.coarsest.refactor(&coarsest)
    }

    /// The finest level's operator and smoother for new values `a` of its matrix (same
    /// pattern): its block copy, diagonal and spectral bound; the coarse levels, made from
    /// the matrix the hierarchy was built or refreshed for, are kept (they still
    /// precondition a nearby matrix).
    ///
    /// # Errors
    /// [`SolveError::InvalidMatrix`] for another size; [`SolveError::NotPositiveDefinite`]
    /// for a diagonal entry that is not positive.
    pub fn refresh_finest(&mut self, a: &CsMat<f64>) -> Result<(), SolveError> {
        self.check_size(a)?;
        let Some(finest) = &mut self.finest else { return Ok(()) };
        let a0 = Bsr::from_csr(a, &finest.layout);
        let inv_diag = inverse_diagonal(&a0, &finest.layout.widths)?;
        let level = &mut finest.level;
        level.a = a0.symmetric_f32();
        level.rho = spectral_radius(&level.a, &inv_diag);
        level.inv_diag = inv_diag;
        finest.a = a0;
        Ok(())
    }

    fn check_size(&self, a: &CsMat<f64>) -> Result<(), SolveError> {
        if a.rows() != self.sizes[0] || a.cols() != self.sizes[0] {
            return Err(SolveError::InvalidMatrix {
                reason: format!("multigrid: a {}-unknown matrix for a hierarchy of {}", a.rows(), self.sizes[0]),
            });
        }
        Ok(())
    }

    /// Number of levels, the coarsest (factored) one included.
    pub fn num_levels(&self) -> usize {
        self.sizes.len()
    }

    /// Unknowns per level, the finest first.
    pub fn level_sizes(&self) -> &[usize] {
        &self.sizes
    }

    /// Σ nnz(A_l) / nnz(A_0): the hierarchy's memory against the matrix's.
    pub fn operator_complexity(&self) -> f64 {
        self.nnz.iter().sum::<usize>() as f64 / self.nnz[0].max(1) as f64
    }

    /// The hierarchy's memory in 8-byte words: its copies of the finest operator, the
    /// coarse operators, transfers and smoother diagonals (padding and indices included),
    /// and the coarse factor's values.
    pub fn stored_values(&self) -> usize {
        fn level<const B: usize>(l: &Level<B>) -> usize {
            l.a.bytes() + l.p.bytes() + l.pt.bytes() + l.tentative.bytes() + 8 * l.inv_diag.len()
        }
        let bytes = self.finest.as_ref().map_or(0, |f| f.a.bytes() + level(&f.level))
            + self.coarse_levels.iter().map(level).sum::<usize>();
        bytes / 8 + self.coarsest.chol.factor_len()
    }

    /// y = A x with the hierarchy's copy of the finest operator, or `false` (y untouched)
    /// when the hierarchy is a single factored level and keeps none.
    pub fn multiply(&self, x: &[f64], y: &mut [f64]) -> bool {
        let Some(Finest { a, layout, .. }) = &self.finest else { return false };
        if layout.full {
            a.spmv(x, y);
        } else {
            let mut yp = vec![0.0; NODE * layout.widths.len()];
            a.spmv(&layout.to_padded(x), &mut yp);
            layout.to_real(&yp, y);
        }
        true
    }

    /// z = M⁻¹ r: one V-cycle from zero for the matrix the hierarchy was built (or last
    /// refreshed) for.
    pub fn apply(&self, r: &[f64], z: &mut [f64]) {
        let Some(Finest { level, layout, .. }) = &self.finest else {
            z.copy_from_slice(r);
            self.coarsest.chol.solve_in_place(z);
            return;
        };
        if layout.full {
            self.cycle(level, r, z, |b, x| self.coarse_cycle(0, b, x));
        } else {
            let mut zp = vec![0.0; level.inv_diag.len()];
            self.cycle(level, &layout.to_padded(r), &mut zp, |b, x| self.coarse_cycle(0, b, x));
            layout.to_real(&zp, z);
        }
    }

    /// The cycle from coarse level `l` (padded vectors).
    fn coarse_cycle(&self, l: usize, b: &[f64], x: &mut [f64]) {
        match self.coarse_levels.get(l) {
            Some(level) => self.cycle(level, b, x, |bc, xc| self.coarse_cycle(l + 1, bc, xc)),
            None => {
                let layout = self.coarsest.layout.as_ref().expect("a padded coarsest level");
                let mut real = vec![0.0; layout.real_len()];
                layout.to_real(b, &mut real);
                self.coarsest.chol.solve_in_place(&mut real);
                x.copy_from_slice(&layout.to_padded(&real));
            }
        }
    }

    /// One V-cycle on `level` from x = 0: smoothing, the coarse correction by `next` on
    /// the restricted residual, the same smoothing again.
    fn cycle<const B: usize>(&self, level: &Level<B>, b: &[f64], x: &mut [f64], next: impl Fn(&[f64], &mut [f64])) {
        let n = b.len();
        x.fill(0.0);
        self.smooth(level, b, x, true);
        let mut r = vec![0.0; n];
        level.a.spmv(x, &mut r);
        r.par_iter_mut().zip(b.par_iter()).for_each(|(r, b)| *r = b - *r);
        let nc = MODES * level.p.block_cols;
        let mut bc = vec![0.0; nc];
        level.pt.spmv(&r, &mut bc);
        let mut xc = vec![0.0; nc];
        next(&bc, &mut xc);
        level.p.spmv(&xc, &mut r);
        x.par_iter_mut().zip(r.par_iter()).for_each(|(x, c)| *x += c);
        self.smooth(level, b, x, false);
    }

    /// Chebyshev iteration of the given degree on D⁻¹A x = D⁻¹b over [ρ/30, 1.1ρ] (the
    /// upper part of the spectrum, which the coarse levels do not reach), from `x`
    /// (`x_is_zero` when it is known to be 0).
    fn smooth<const B: usize>(&self, level: &Level<B>, b: &[f64], x: &mut [f64], x_is_zero: bool) {
        let upper = 1.1 * level.rho;
        let lower = upper / 30.0;
        let theta = 0.5 * (upper + lower);
        let delta = 0.5 * (upper - lower);
        let sigma = theta / delta;
        let mut rho_k = 1.0 / sigma;
        let n = b.len();
        let mut ax = vec![0.0; n];
        // From x = 0 (pre-smoothing) the residual is b itself.
        if !x_is_zero {
            level.a.spmv(x, &mut ax);
        }
        let mut r: Vec<f64> = (0..n).map(|i| level.inv_diag[i] * (b[i] - ax[i])).collect();
        let mut d: Vec<f64> = r.iter().map(|v| v / theta).collect();
        for k in 0..self.degree {
            x.par_iter_mut().zip(d.par_iter()).for_each(|(x, d)| *x += d);
            if k + 1 == self.degree {
                break;
            }
            level.a.spmv(&d, &mut ax);
            r.par_iter_mut().zip(ax.par_iter().zip(level.inv_diag.par_iter())).for_each(|(r, (ad, s))| *r -= s * ad);
            let rho_new = 1.0 / (2.0 * sigma - rho_k);
            let (c1, c2) = (rho_new * rho_k, 2.0 * rho_new / delta);
            d.par_iter_mut().zip(r.par_iter()).for_each(|(d, r)| *d = c1 * *d + c2 * r);
            rho_k = rho_new;
        }
    }
}

/// A placeholder while a level's tentative prolongator is moved out for a refresh.
fn empty<const R: usize, const C: usize>() -> Bsr<R, C> {
    Bsr { row_ptr: vec![0], cols: Vec::new(), values: Vec::new(), block_cols: 0 }
}

impl Coarsest {
    /// The factor of `a` (real unknowns), laid out in padded vectors as `layout` says.
    fn factor(a: &CsMat<f64>, layout: Option<Layout<MODES>>) -> Result<Self, SolveError> {
        let mut chol = Cholesky::analyze(a, Ordering::Auto)?;
        chol.factor(a)?;
        Ok(Coarsest { chol, layout, nnz: a.nnz() })
    }

    /// Refactors for new values `a`, on the old symbolic analysis when the pattern held
    /// (cancellation can drop an entry of a Galerkin product: a new pattern is analyzed).
    fn refactor(&mut self, a: &CsMat<f64>) -> Result<(), SolveError> {
        if self.chol.dim() != a.rows() || self.nnz != a.nnz() {
            self.chol = Cholesky::analyze(a, Ordering::Auto)?;
        }
        self.nnz = a.nnz();
        self.chol.factor(a)
    }
}

#[cfg(test)]
mod tests {
    use super::aggregate;

    /// The 4-neighbour graph of an n × n grid of blocks.
    fn grid(n: usize) -> Vec<Vec<usize>> {
        (0..n * n)
            .map(|b| {
                let (x, y) = (b % n, b / n);
                let mut out = Vec::new();
                if y > 0 {
                    out.push(b - n);
                }
                if x > 0 {
                    out.push(b - 1);
                }
                if x + 1 < n {
                    out.push(b + 1);
                }
                if y + 1 < n {
                    out.push(b + n);
                }
                out
            })
            .collect()
    }

    #[test]
    fn aggregates_cover_every_block_and_stay_connected() {
        // On a path the choices can be followed by hand: one ring takes roots 0, 3, 6 with
        // their neighbours; two rings take roots 0, 4, 8, and the blocks between join
        // the aggregate of their lower neighbour.
        let path = |n: usize| -> Vec<Vec<usize>> {
            (0..n).map(|b| [b.checked_sub(1), (b + 1 < n).then_some(b + 1)].into_iter().flatten().collect()).collect()
        };
        assert_eq!(aggregate(&path(9), 1), (vec![0, 0, 1, 1, 1, 2, 2, 2, 2], 3));
        assert_eq!(aggregate(&path(11), 2), (vec![0, 0, 0, 1, 1, 1, 1, 2, 2, 2, 2], 3));
        let g = grid(20);
        for rings in [1, 2] {
            let (agg, count) = aggregate(&g, rings);
            assert!(agg.iter().all(|&a| a < count), "rings {rings}: every block in an aggregate");
            for a in 0..count {
                // Connected: a search from one member within the aggregate reaches all.
                let members: Vec<usize> = (0..agg.len()).filter(|&b| agg[b] == a).collect();
                let mut seen = vec![members[0]];
                let mut next = 0;
                while next < seen.len() {
                    let b = seen[next];
                    next += 1;
                    for &c in &g[b] {
                        if agg[c] == a && !seen.contains(&c) {
                            seen.push(c);
                        }
                    }
                }
                assert_eq!(seen.len(), members.len(), "rings {rings}: aggregate {a} is connected");
            }
        }
        // Two rings make larger aggregates: 70 against 55 on this grid (on the node graph
        // of the 80×32×32 beam's tets, 5,662 against 2,332).
        let (one, two) = (aggregate(&g, 1).1, aggregate(&g, 2).1);
        assert_eq!((one, two), (70, 55));
    }
}
