//! Smoothed-aggregation algebraic multigrid (Vaněk–Mandel–Brezina) for elasticity: the
//! preconditioner whose cost per conjugate-gradient solve stays linear in the mesh size.
//!
//! Setup, level by level: the strength of connection between nodes (Frobenius norms of
//! the stiffness's node blocks, so the three components of a node stay together),
//! aggregation of nodes, a tentative prolongator that reproduces the near-null space (the
//! six rigid-body modes) exactly on every aggregate (per-aggregate QR), one damped Jacobi
//! step to smooth it, and the Galerkin coarse operator PᵀAP; below a few thousand unknowns
//! the coarsest operator is factored by Cholesky. The cycle is a V-cycle with Chebyshev
//! smoothing over D⁻¹A, the same before and after the coarse correction, so that it is a
//! symmetric positive definite preconditioner for CG.
//!
//! The products of the set-up (A·T, A·P, Pᵀ(AP)) run over the aggregates' column blocks
//! (`amg/blocks.rs`), the same sums with one bookkeeping step per block of up to six
//! columns.
//!
//! Every matrix–vector product is summed row by row in a fixed order (rows in parallel),
//! and the setup is sequential: the preconditioner, and so the CG iterates, are bitwise the
//! same for any thread count, except for the coarse Cholesky solve (see [`Cholesky`]).

mod blocks;

use crate::cholesky::{Cholesky, Ordering};
use crate::SolveError;
use nalgebra::DMatrix;
use rayon::prelude::*;
use sprs::{CsMat, TriMat};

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
        let mut modes = Vec::with_capacity(6 * free.len());
        for (i, &d) in free.iter().enumerate() {
            if i > 0 && free[i - 1] / 3 != d / 3 {
                block_ptr.push(i);
            }
            let v = d / 3;
            let [x, y, z] = [0, 1, 2].map(|c| positions[3 * v + c] - centre[c]);
            // Translations e_c and rotations ω × p about x, y, z.
            let row = match d % 3 {
                0 => [1.0, 0.0, 0.0, 0.0, z, -y],
                1 => [0.0, 1.0, 0.0, -z, 0.0, x],
                _ => [0.0, 0.0, 1.0, y, -x, 0.0],
            };
            modes.extend_from_slice(&row);
        }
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
}

impl Default for MultigridOptions {
    fn default() -> Self {
        MultigridOptions { strength: 0.0, coarse_size: 3000, max_levels: 12, smoother_degree: 2 }
    }
}

/// One level above the coarsest: its smoother and its transfer to the next.
#[derive(Debug, Clone)]
struct Level {
    /// 1 / diag(A) of this level.
    inv_diag: Vec<f64>,
    /// Estimate of ρ(D⁻¹A).
    rho: f64,
    /// The tentative prolongator (kept for refreshes), the smoothed one from the next
    /// level, and its transpose (all CSR).
    tentative: CsMat<f64>,
    /// The next level's unknowns by aggregate: aggregate `g` holds
    /// `coarse_ptr[g]..coarse_ptr[g + 1]` (the next near-null space's blocks).
    coarse_ptr: Vec<usize>,
    p: CsMat<f64>,
    pt: CsMat<f64>,
}

/// A smoothed-aggregation hierarchy for one matrix, applied as a V-cycle.
#[derive(Debug)]
pub struct Multigrid {
    levels: Vec<Level>,
    /// The operators of levels 1, 2, …, the last one the coarsest.
    coarse_ops: Vec<CsMat<f64>>,
    coarse: Option<Cholesky>,
    /// nnz of the coarsest operator when it was analyzed.
    coarse_nnz: usize,
    degree: usize,
    /// nnz of every level's operator, the finest first.
    nnz: Vec<usize>,
    /// Unknowns of every level, the finest first.
    sizes: Vec<usize>,
}

/// Rows per parallel task of [`spmv`] (and the fewest of [`spgemm`]): enough work to
/// amortize a task.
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

/// C = A B for CSR matrices, rows in parallel (Gustavson's algorithm): each row's sums run
/// in the order of A's row, so the product is the same for any thread count. Each task
/// fills one contiguous block of rows of the result with a dense accumulator of B's
/// width; the blocks are concatenated.
fn spgemm(a: &CsMat<f64>, b: &CsMat<f64>) -> CsMat<f64> {
    let (n, m) = (a.rows(), b.cols());
    let (a_ptr, a_idx, a_val) = (a.indptr(), a.indices(), a.data());
    let (b_ptr, b_idx, b_val) = (b.indptr(), b.indices(), b.data());
    let (a_ptr, b_ptr) = (a_ptr.raw_storage(), b_ptr.raw_storage());
    // A few blocks per thread, each with its own dense accumulator (B's width).
    let chunk = (n / (4 * rayon::current_num_threads().max(1))).max(ROWS_PER_TASK);
    let starts: Vec<usize> = (0..n).step_by(chunk).collect();
    let blocks: Vec<(Vec<usize>, Vec<usize>, Vec<f64>)> = starts
        .par_iter()
        .map(|&start| {
            let (mut acc, mut seen) = (vec![0.0f64; m], vec![false; m]);
            let end = (start + chunk).min(n);
            let (mut lengths, mut cols, mut vals) = (Vec::with_capacity(end - start), Vec::new(), Vec::new());
            for i in start..end {
                let first = cols.len();
                for p in a_ptr[i]..a_ptr[i + 1] {
                    let (k, av) = (a_idx[p], a_val[p]);
                    for q in b_ptr[k]..b_ptr[k + 1] {
                        let j = b_idx[q];
                        if !seen[j] {
                            seen[j] = true;
                            cols.push(j);
                        }
                        acc[j] += av * b_val[q];
                    }
                }
                cols[first..].sort_unstable();
                vals.extend(cols[first..].iter().map(|&j| {
                    seen[j] = false;
                    std::mem::take(&mut acc[j])
                }));
                lengths.push(cols.len() - first);
            }
            (lengths, cols, vals)
        })
        .collect();
    let (indptr, indices, data) = join_rows(blocks);
    CsMat::new((n, m), indptr, indices, data)
}

/// The rows of consecutive parallel tasks, each given as its rows' lengths, their column
/// indices and their values, joined into one row pointer and its arrays.
fn join_rows<T>(parts: Vec<(Vec<usize>, Vec<usize>, Vec<T>)>) -> (Vec<usize>, Vec<usize>, Vec<T>) {
    let rows = parts.iter().map(|p| p.0.len()).sum::<usize>();
    let nnz = parts.iter().map(|p| p.1.len()).sum();
    let (mut indptr, mut indices, mut data) =
        (Vec::with_capacity(rows + 1), Vec::with_capacity(nnz), Vec::with_capacity(nnz));
    indptr.push(0);
    for (lengths, cols, vals) in parts {
        for len in lengths {
            indptr.push(indptr.last().expect("starts at 0") + len);
        }
        indices.extend(cols);
        data.extend(vals);
    }
    (indptr, indices, data)
}

/// Estimate of the largest eigenvalue of D⁻¹A (similar to the symmetric D^{-1/2}AD^{-1/2})
/// by power iteration from a fixed start, so the estimate is reproducible.
fn spectral_radius(a: &CsMat<f64>, inv_diag: &[f64]) -> f64 {
    let n = a.rows();
    let mut x: Vec<f64> = (0..n).map(|i| 1.0 + ((i * 7919) % 13) as f64 / 13.0).collect();
    let mut y = vec![0.0; n];
    let mut rho = 0.0;
    for _ in 0..20 {
        let norm = x.iter().map(|v| v * v).sum::<f64>().sqrt();
        if norm == 0.0 {
            break;
        }
        x.iter_mut().for_each(|v| *v /= norm);
        spmv(a, &x, &mut y);
        y.iter_mut().zip(inv_diag).for_each(|(v, d)| *v *= d);
        rho = y.iter().map(|v| v * v).sum::<f64>().sqrt();
        std::mem::swap(&mut x, &mut y);
    }
    rho
}

/// The blocks of a level: strength graph, aggregation, tentative prolongator and the
/// next level's near-null space.
fn tentative(a: &CsMat<f64>, nns: &NearNullSpace, strength: f64) -> Result<(CsMat<f64>, NearNullSpace), SolveError> {
    let n = a.rows();
    let nb = nns.block_ptr.len().saturating_sub(1);
    let mut block_of = vec![0usize; n];
    for b in 0..nb {
        for i in nns.block_ptr[b]..nns.block_ptr[b + 1] {
            block_of[i] = b;
        }
    }
    // Squared Frobenius norms of the blocks A_bc, row block by row block.
    let mut acc = vec![0.0f64; nb];
    let mut touched = Vec::new();
    let mut neighbours: Vec<Vec<(usize, f64)>> = Vec::with_capacity(nb);
    let mut self_norm = vec![0.0f64; nb];
    for b in 0..nb {
        for i in nns.block_ptr[b]..nns.block_ptr[b + 1] {
            let row = a.outer_view(i).expect("row in range");
            for (j, v) in row.iter() {
                let c = block_of[j];
                if acc[c] == 0.0 {
                    touched.push(c);
                }
                acc[c] += v * v;
            }
        }
        let mut list = Vec::with_capacity(touched.len());
        touched.sort_unstable();
        for &c in &touched {
            if c == b {
                self_norm[b] = acc[c].sqrt();
            } else {
                list.push((c, acc[c].sqrt()));
            }
            acc[c] = 0.0;
        }
        touched.clear();
        neighbours.push(list);
    }
    let strong: Vec<Vec<usize>> = (0..nb)
        .map(|b| {
            neighbours[b]
                .iter()
                .filter(|&&(c, s)| s > 0.0 && s >= strength * (self_norm[b] * self_norm[c]).sqrt())
                .map(|&(c, _)| c)
                .collect()
        })
        .collect();
    // Aggregation: whole neighbourhoods first, then stragglers join a neighbouring
    // aggregate, then what is left forms its own.
    const NONE: usize = usize::MAX;
    let mut agg = vec![NONE; nb];
    let mut count = 0;
    for b in 0..nb {
        if agg[b] == NONE && strong[b].iter().all(|&c| agg[c] == NONE) {
            agg[b] = count;
            for &c in &strong[b] {
                agg[c] = count;
            }
            count += 1;
        }
    }
    let joined: Vec<usize> = (0..nb)
        .map(|b| {
            if agg[b] != NONE {
                agg[b]
            } else {
                strong[b].iter().map(|&c| agg[c]).find(|&g| g != NONE).unwrap_or(NONE)
            }
        })
        .collect();
    agg = joined;
    for b in 0..nb {
        if agg[b] == NONE {
            agg[b] = count;
            for &c in &strong[b] {
                if agg[c] == NONE {
                    agg[c] = count;
                }
            }
            count += 1;
        }
    }
    let mut members: Vec<Vec<usize>> = vec![Vec::new(); count];
    for (b, &g) in agg.iter().enumerate() {
        members[g].push(b);
    }
    // Per aggregate, B_g = Q R: Q's columns are the tentative prolongator's, R the coarse
    // near-null space.
    let k = nns.count;
    let mut coarse_ptr = vec![0usize];
    let mut coarse_modes = Vec::new();
    let mut rows_t = Vec::new();
    let mut cols_t = Vec::new();
    let mut vals_t = Vec::new();
    for blocks in &members {
        let dofs: Vec<usize> = blocks.iter().flat_map(|&b| nns.block_ptr[b]..nns.block_ptr[b + 1]).collect();
        let m = dofs.len();
        let bg = DMatrix::from_fn(m, k, |r, c| nns.modes[dofs[r] * k + c]);
        let qr = bg.qr();
        let (q, r) = (qr.q(), qr.r());
        let cols = q.ncols();
        let start = *coarse_ptr.last().unwrap();
        for (local, &dof) in dofs.iter().enumerate() {
            for c in 0..cols {
                let v = q[(local, c)];
                if v != 0.0 {
                    rows_t.push(dof);
                    cols_t.push(start + c);
                    vals_t.push(v);
                }
            }
        }
        for c in 0..cols {
            for mode in 0..k {
                coarse_modes.push(r[(c, mode)]);
            }
        }
        coarse_ptr.push(start + cols);
    }
    let nc = *coarse_ptr.last().unwrap();
    let p = TriMat::from_triplets((n, nc), rows_t, cols_t, vals_t).to_csr();
    // The coarse unknowns of one aggregate form its block on the next level.
    Ok((p, NearNullSpace { block_ptr: coarse_ptr, modes: coarse_modes, count: k }))
}

/// One level's smoother data and transfers from its tentative prolongator, and the next
/// level's operator: P = (I − ω D⁻¹A) T with ω = 4 / (3ρ(D⁻¹A)), which damps T's
/// high-energy components, and Pᵀ A P.
/// P = T − ω D⁻¹ (A T), in place in A T's arrays: T's pattern lies within A T's (A has
/// its diagonal), so each row merges T's entries into A T's.
fn smoothed(tentative: &CsMat<f64>, at: CsMat<f64>, inv_diag: &[f64], omega: f64) -> CsMat<f64> {
    let shape = at.shape();
    let (indptr, indices, mut data) = at.into_raw_storage();
    let (t_ptr, t_idx, t_val) = (tentative.indptr(), tentative.indices(), tentative.data());
    let t_ptr = t_ptr.raw_storage();
    let mut rows: Vec<&mut [f64]> = Vec::with_capacity(shape.0);
    let mut rest: &mut [f64] = &mut data;
    for i in 0..shape.0 {
        let (head, tail) = rest.split_at_mut(indptr[i + 1] - indptr[i]);
        rows.push(head);
        rest = tail;
    }
    rows.into_par_iter().enumerate().for_each(|(i, row)| {
        let s = -omega * inv_diag[i];
        row.iter_mut().for_each(|v| *v *= s);
        let cols = &indices[indptr[i]..indptr[i + 1]];
        let mut at_k = 0;
        for q in t_ptr[i]..t_ptr[i + 1] {
            while cols[at_k] < t_idx[q] {
                at_k += 1;
            }
            row[at_k] += t_val[q];
        }
    });
    CsMat::new(shape, indptr, indices, data)
}

/// 1 / diag(A), or the first unknown whose diagonal entry is not positive.
fn inverse_diagonal(a: &CsMat<f64>) -> Result<Vec<f64>, SolveError> {
    let mut inv_diag = vec![0.0; a.rows()];
    for (i, row) in a.outer_iterator().enumerate() {
        let d = row.get(i).copied().unwrap_or(0.0);
        if !(d > 0.0 && d.is_finite()) {
            return Err(SolveError::NotPositiveDefinite { unknown: i });
        }
        inv_diag[i] = 1.0 / d;
    }
    Ok(inv_diag)
}

fn galerkin(
    current: &CsMat<f64>,
    tentative: CsMat<f64>,
    coarse_ptr: Vec<usize>,
) -> Result<(Level, CsMat<f64>), SolveError> {
    let inv_diag = inverse_diagonal(current)?;
    let rho = spectral_radius(current, &inv_diag);
    let omega = 4.0 / (3.0 * rho);
    let (p, pt, ac) = if coarse_ptr.windows(2).all(|w| w[1] - w[0] <= blocks::WIDTH) {
        // The aggregates' columns as blocks (see `blocks`): the same products, faster.
        let t = blocks::BlockColumns::from_csr(&tentative, &coarse_ptr);
        let p = t.smoothed(t.times(current), &inv_diag, omega);
        let ac = p.galerkin(&p.times(current));
        let p = p.to_csr();
        let pt: CsMat<f64> = p.transpose_view().to_csr();
        (p, pt, ac)
    } else {
        let at = spgemm(current, &tentative);
        let p = smoothed(&tentative, at, &inv_diag, omega);
        let pt: CsMat<f64> = p.transpose_view().to_csr();
        let ac = spgemm(&pt, &spgemm(current, &p));
        (p, pt, ac)
    };
    Ok((Level { inv_diag, rho, tentative, coarse_ptr, p, pt }, ac))
}

impl Multigrid {
    /// The hierarchy for `a` (square CSR, symmetric positive definite, both triangles)
    /// with near-null space `nns` (of `a`'s unknowns).
    ///
    /// # Errors
    /// [`SolveError::InvalidMatrix`] if the sizes differ or a diagonal entry is not
    /// positive; the coarse Cholesky's errors.
    pub fn new(a: &CsMat<f64>, nns: &NearNullSpace, options: &MultigridOptions) -> Result<Self, SolveError> {
        if a.rows() != a.cols() || a.rows() != nns.len() || nns.modes.len() != nns.len() * nns.count {
            return Err(SolveError::InvalidMatrix {
                reason: format!(
                    "multigrid: a {}×{} matrix for a near-null space of {} unknowns",
                    a.rows(),
                    a.cols(),
                    nns.len()
                ),
            });
        }
        let mut levels = Vec::new();
        let mut coarse_ops: Vec<CsMat<f64>> = Vec::new();
        let mut nnz = vec![a.nnz()];
        let mut sizes = vec![a.rows()];
        let mut nns = nns.clone();
        loop {
            let current = coarse_ops.last().unwrap_or(a);
            let n = current.rows();
            if n <= options.coarse_size || levels.len() + 1 >= options.max_levels {
                break;
            }
            let (tentative, next_nns) = tentative(current, &nns, options.strength)?;
            if tentative.cols() >= n {
                break; // no coarsening left
            }
            // A level that would coarsen to a handful of unknowns (under a tenth of the
            // coarse size) is factored itself when even a dense factor of it would hold
            // under a tenth of the finest operator's entries: the coarsest correction is
            // what the cycle's convergence rests on (the 160×64×64 beam's 3,042 → 54
            // unknowns took CG from 34 to 51 iterations), and at that size its solve
            // costs little beside the finest level's products.
            if 10 * tentative.cols() < options.coarse_size && 5 * n * n <= a.nnz() {
                break;
            }
            let (level, ac) = galerkin(current, tentative, next_nns.block_ptr.clone())?;
            nnz.push(ac.nnz());
            sizes.push(ac.rows());
            levels.push(level);
            coarse_ops.push(ac);
            nns = next_nns;
        }
        let coarsest = coarse_ops.last().unwrap_or(a);
        let mut chol = Cholesky::analyze(coarsest, Ordering::Auto)?;
        chol.factor(coarsest)?;
        let coarse_nnz = coarsest.nnz();
        Ok(Multigrid {
            levels,
            coarse_ops,
            coarse: Some(chol),
            coarse_nnz,
            degree: options.smoother_degree.max(1),
            nnz,
            sizes,
        })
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
        if a.rows() != self.sizes[0] {
            return Err(SolveError::InvalidMatrix {
                reason: format!("multigrid: a {}-unknown matrix for a hierarchy of {}", a.rows(), self.sizes[0]),
            });
        }
        self.nnz[0] = a.nnz();
        for l in 0..self.levels.len() {
            let tentative = std::mem::replace(&mut self.levels[l].tentative, CsMat::zero((0, 0)));
            let coarse_ptr = std::mem::take(&mut self.levels[l].coarse_ptr);
            let current = if l == 0 { a } else { &self.coarse_ops[l - 1] };
            let (level, ac) = galerkin(current, tentative, coarse_ptr)?;
            self.nnz[l + 1] = ac.nnz();
            self.levels[l] = level;
            self.coarse_ops[l] = ac;
        }
        let coarsest = self.coarse_ops.last().unwrap_or(a);
        // Cancellation can drop an entry of a Galerkin product; a new pattern is analyzed.
        let same_pattern =
            self.coarse.as_ref().is_some_and(|c| c.dim() == coarsest.rows()) && self.coarse_nnz == coarsest.nnz();
        if !same_pattern {
            self.coarse = Some(Cholesky::analyze(coarsest, Ordering::Auto)?);
        }
        self.coarse_nnz = coarsest.nnz();
        self.coarse.as_mut().expect("analyzed").factor(coarsest)
    }

    /// The finest level's smoother for new values `a` of its matrix (same pattern): its
    /// diagonal and spectral bound; the coarse levels, made from the matrix the hierarchy
    /// was built or refreshed for, are kept (they still precondition a nearby matrix).
    ///
    /// # Errors
    /// [`SolveError::InvalidMatrix`] for another size; [`SolveError::NotPositiveDefinite`]
    /// for a diagonal entry that is not positive.
    pub fn refresh_finest(&mut self, a: &CsMat<f64>) -> Result<(), SolveError> {
        if a.rows() != self.sizes[0] {
            return Err(SolveError::InvalidMatrix {
                reason: format!("multigrid: a {}-unknown matrix for a hierarchy of {}", a.rows(), self.sizes[0]),
            });
        }
        let Some(level) = self.levels.first_mut() else { return Ok(()) };
        let inv_diag = inverse_diagonal(a)?;
        level.rho = spectral_radius(a, &inv_diag);
        level.inv_diag = inv_diag;
        Ok(())
    }

    /// Number of levels, the coarsest (factored) one included.
    pub fn num_levels(&self) -> usize {
        self.levels.len() + 1
    }

    /// Unknowns per level, the finest first.
    pub fn level_sizes(&self) -> &[usize] {
        &self.sizes
    }

    /// Σ nnz(A_l) / nnz(A_0): the hierarchy's memory against the matrix's.
    pub fn operator_complexity(&self) -> f64 {
        self.nnz.iter().sum::<usize>() as f64 / self.nnz[0].max(1) as f64
    }

    /// Stored values of the coarse operators and transfers (8 bytes each).
    pub fn stored_values(&self) -> usize {
        self.coarse_ops.iter().map(CsMat::nnz).sum::<usize>()
            + self.levels.iter().map(|l| 2 * l.p.nnz() + l.tentative.nnz() + l.inv_diag.len()).sum::<usize>()
            + self.coarse.as_ref().map_or(0, Cholesky::factor_len)
    }

    /// z = M⁻¹ r: one V-cycle from zero for the finest operator `a` (the one given to
    /// [`new`](Self::new)).
    pub fn apply(&self, a: &CsMat<f64>, r: &[f64], z: &mut [f64]) {
        self.cycle(0, a, r, z);
    }

    fn cycle(&self, l: usize, a: &CsMat<f64>, b: &[f64], x: &mut [f64]) {
        if l == self.levels.len() {
            x.copy_from_slice(b);
            if let Some(chol) = &self.coarse {
                chol.solve_in_place(x);
            }
            return;
        }
        let level = &self.levels[l];
        let n = b.len();
        x.fill(0.0);
        self.smooth(level, a, b, x, true);
        let mut r = vec![0.0; n];
        spmv(a, x, &mut r);
        r.par_iter_mut().zip(b.par_iter()).for_each(|(r, b)| *r = b - *r);
        let nc = level.p.cols();
        let mut bc = vec![0.0; nc];
        spmv(&level.pt, &r, &mut bc);
        let mut xc = vec![0.0; nc];
        self.cycle(l + 1, &self.coarse_ops[l], &bc, &mut xc);
        spmv(&level.p, &xc, &mut r);
        x.par_iter_mut().zip(r.par_iter()).for_each(|(x, c)| *x += c);
        self.smooth(level, a, b, x, false);
    }

    /// Chebyshev iteration of the given degree on D⁻¹A x = D⁻¹b over [ρ/30, 1.1ρ] (the
    /// upper part of the spectrum, which the coarse levels do not reach), from `x`
    /// (`x_is_zero` when it is known to be 0).
    fn smooth(&self, level: &Level, a: &CsMat<f64>, b: &[f64], x: &mut [f64], x_is_zero: bool) {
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
            spmv(a, x, &mut ax);
        }
        let mut r: Vec<f64> = (0..n).map(|i| level.inv_diag[i] * (b[i] - ax[i])).collect();
        let mut d: Vec<f64> = r.iter().map(|v| v / theta).collect();
        for k in 0..self.degree {
            x.par_iter_mut().zip(d.par_iter()).for_each(|(x, d)| *x += d);
            if k + 1 == self.degree {
                break;
            }
            spmv(a, &d, &mut ax);
            r.par_iter_mut().zip(ax.par_iter().zip(level.inv_diag.par_iter())).for_each(|(r, (ad, s))| *r -= s * ad);
            let rho_new = 1.0 / (2.0 * sigma - rho_k);
            let (c1, c2) = (rho_new * rho_k, 2.0 * rho_new / delta);
            d.par_iter_mut().zip(r.par_iter()).for_each(|(d, r)| *d = c1 * *d + c2 * r);
            rho_k = rho_new;
        }
    }
}
