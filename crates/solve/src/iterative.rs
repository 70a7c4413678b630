//! Preconditioned conjugate gradients: the iterative alternative to the sparse Cholesky
//! factorization.
//!
//! CG needs memory for K and the preconditioner only, O(nnz(K)), where the Cholesky factor
//! of a 3D mesh grows as O(n^{4/3}) with nested dissection; it trades that for time that
//! grows with the condition number (slender parts, ν near 0.5, fine meshes) and for an
//! answer accurate to its tolerance rather than to roundoff.
//!
//! Every sum runs in a fixed order (matrix–vector products row by row in parallel, dot
//! products sequentially), so the iterates are bitwise the same for any thread count.

use crate::amg::{Multigrid, MultigridOptions, NearNullSpace};
use crate::SolveError;
use rayon::prelude::*;
use sprs::CsMat;

/// Preconditioner of the conjugate-gradient solver.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum Preconditioner {
    /// The inverse diagonal: cheap and parallel, but the iteration count grows as 1/h.
    Jacobi,
    /// Zero-fill incomplete Cholesky of the diagonally scaled matrix (the pattern of K's
    /// lower triangle, no fill), with a diagonal shift grown until it exists. Sequential
    /// setup and triangular solves; several times fewer iterations than Jacobi.
    #[default]
    IncompleteCholesky,
    /// Smoothed-aggregation algebraic multigrid ([`Multigrid`]) over the rigid-body modes:
    /// iterations nearly independent of the mesh size; needs the near-null space
    /// ([`Pcg::set_near_null_space`]).
    Multigrid,
}

/// Settings of the conjugate-gradient solver.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default, deny_unknown_fields))]
pub struct CgOptions {
    /// Stop when ‖b − A x‖ ≤ rtol·‖b‖.
    pub rtol: f64,
    /// Iterations allowed per solve.
    pub max_iterations: usize,
    /// The preconditioner.
    pub preconditioner: Preconditioner,
    /// The multigrid hierarchy's settings, for [`Preconditioner::Multigrid`].
    pub multigrid: MultigridOptions,
}

impl Default for CgOptions {
    fn default() -> Self {
        CgOptions {
            rtol: 1e-10,
            max_iterations: 20_000,
            preconditioner: Preconditioner::IncompleteCholesky,
            multigrid: MultigridOptions::default(),
        }
    }
}

/// How one conjugate-gradient solve went.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct CgReport {
    /// Iterations taken.
    pub iterations: usize,
    /// Final ‖b − A x‖ / ‖b‖ (0 for b = 0).
    pub relative_residual: f64,
    /// Whether the true residual met the tolerance, within a factor 10: the recurrence's
    /// residual, which stops the iteration, drifts from the true one at tight tolerances.
    pub converged: bool,
}

/// The lower triangle (diagonal last in each row) of an incomplete Cholesky factor.
#[derive(Debug, Clone)]
struct LowerFactor {
    indptr: Vec<usize>,
    indices: Vec<usize>,
    data: Vec<f64>,
}

#[derive(Debug, Clone)]
enum Setup {
    None,
    Jacobi(Vec<f64>),
    /// S = D^{-1/2} (A + shift·I) D^{-1/2} ≈ L Lᵀ; `scale` holds D^{-1/2}.
    Ic {
        scale: Vec<f64>,
        factor: LowerFactor,
        ic_shift: f64,
    },
    /// The hierarchy (with its own copy of the matrix, shifted), and whether it was built
    /// for a shifted matrix.
    Multigrid {
        hierarchy: std::sync::Arc<Multigrid>,
        shifted: bool,
    },
}

/// A conjugate-gradient solver for one symmetric positive definite matrix pattern.
///
/// [`setup`](Self::setup) builds the preconditioner for the matrix's current values (the
/// counterpart of a numeric factorization); [`solve`](Self::solve) then iterates.
#[derive(Debug, Clone)]
pub struct Pcg {
    options: CgOptions,
    n: usize,
    shift: f64,
    setup: Setup,
    near_null: Option<NearNullSpace>,
}

/// Number of stored entries of the lower triangle of a CSR matrix, diagonal included.
fn lower_len(a: &CsMat<f64>) -> usize {
    a.outer_iterator().enumerate().map(|(i, row)| row.indices().iter().filter(|&&j| j <= i).count()).sum()
}

/// The diagonal of a CSR matrix with sorted columns (0 where an entry is not stored),
/// rows in parallel.
pub(crate) fn diagonal(a: &CsMat<f64>) -> Vec<f64> {
    let (ptr, cols, values) = (a.proper_indptr(), a.indices(), a.data());
    (0..a.rows())
        .into_par_iter()
        .map(|i| {
            let row = ptr[i]..ptr[i + 1];
            cols[row.clone()].binary_search(&i).map_or(0.0, |k| values[row.start + k])
        })
        .collect()
}

impl Pcg {
    /// A solver for square CSR matrices of `a`'s size.
    ///
    /// # Errors
    /// [`SolveError::InvalidMatrix`] if `a` is not square or not CSR, or the options are
    /// not usable (rtol not in (0, 1), no iterations allowed).
    pub fn new(a: &CsMat<f64>, options: &CgOptions) -> Result<Self, SolveError> {
        if a.rows() != a.cols() || !a.is_csr() {
            return Err(SolveError::InvalidMatrix {
                reason: format!("conjugate gradients need a square CSR matrix, got {}×{}", a.rows(), a.cols()),
            });
        }
        if !(options.rtol > 0.0 && options.rtol < 1.0) || options.max_iterations == 0 {
            return Err(SolveError::InvalidMatrix {
                reason: format!(
                    "conjugate gradients: rtol must lie in (0, 1) and max_iterations be positive (got {:e}, {})",
                    options.rtol, options.max_iterations
                ),
            });
        }
        Ok(Pcg { options: *options, n: a.rows(), shift: 0.0, setup: Setup::None, near_null: None })
    }

    /// The near-null space the multigrid preconditioner builds its coarse levels from
    /// (for elasticity, [`NearNullSpace::rigid_body`] of the free DOFs).
    pub fn set_near_null_space(&mut self, near_null: NearNullSpace) {
        self.near_null = Some(near_null);
    }

    /// The multigrid hierarchy, when that is the preconditioner set up.
    pub fn multigrid(&self) -> Option<&Multigrid> {
        match &self.setup {
            Setup::Multigrid { hierarchy, .. } => Some(hierarchy),
            _ => None,
        }
    }

    /// Dimension.
    pub fn dim(&self) -> usize {
        self.n
    }

    /// Stored values of the preconditioner (the incomplete factor, or the diagonal).
    pub fn preconditioner_len(&self) -> usize {
        match &self.setup {
            Setup::None => 0,
            Setup::Jacobi(d) => d.len(),
            Setup::Ic { factor, .. } => factor.data.len(),
            Setup::Multigrid { hierarchy, .. } => hierarchy.stored_values(),
        }
    }

    /// The diagonal shift the incomplete factorization needed to exist, relative to the
    /// scaled diagonal (0 when none).
    pub fn preconditioner_shift(&self) -> f64 {
        match &self.setup {
            Setup::Ic { ic_shift, .. } => *ic_shift,
            _ => 0.0,
        }
    }

    /// Prepares to solve (A + shift·I) x = b: builds the preconditioner from `a`'s values.
    ///
    /// # Errors
    /// [`SolveError::NotPositiveDefinite`] if a diagonal entry of A + shift·I is not
    /// positive (the first such unknown); [`SolveError::InvalidMatrix`] for a matrix of
    /// another size.
    pub fn setup(&mut self, a: &CsMat<f64>, shift: f64) -> Result<(), SolveError> {
        if a.rows() != self.n || a.cols() != self.n {
            return Err(SolveError::InvalidMatrix {
                reason: format!("a {}×{} matrix for a solver of size {}", a.rows(), a.cols(), self.n),
            });
        }
        let mut diag = diagonal(a);
        diag.iter_mut().for_each(|d| *d += shift);
        if let Some(unknown) = diag.iter().position(|&d| !(d > 0.0 && d.is_finite())) {
            return Err(SolveError::NotPositiveDefinite { unknown });
        }
        self.shift = shift;
        // A hierarchy built for this pattern is refreshed, not rebuilt (Newton's next
        // tangent): its aggregates depend on the pattern and the rigid-body modes only.
        let previous = std::mem::replace(&mut self.setup, Setup::None);
        self.setup = match self.options.preconditioner {
            Preconditioner::Jacobi => Setup::Jacobi(diag.iter().map(|d| 1.0 / d).collect()),
            Preconditioner::Multigrid => {
                let near_null = self.near_null.as_ref().ok_or_else(|| SolveError::InvalidMatrix {
                    reason: "the multigrid preconditioner needs the near-null space (rigid-body modes)".into(),
                })?;
                let shifted = (shift != 0.0).then(|| {
                    let mut m = a.clone();
                    for i in 0..self.n {
                        if let Some(v) = m.get_mut(i, i) {
                            *v += shift;
                        }
                    }
                    m
                });
                let matrix = shifted.as_ref().unwrap_or(a);
                let reused = match previous {
                    Setup::Multigrid { hierarchy, .. } => std::sync::Arc::try_unwrap(hierarchy).ok(),
                    _ => None,
                };
                let hierarchy = match reused {
                    Some(mut h) => {
                        h.refresh(matrix)?;
                        h
                    }
                    None => Multigrid::new(matrix, near_null, &self.options.multigrid)?,
                };
                let hierarchy = std::sync::Arc::new(hierarchy);
                Setup::Multigrid { hierarchy, shifted: shifted.is_some() }
            }
            Preconditioner::IncompleteCholesky => {
                let scale: Vec<f64> = diag.iter().map(|d| 1.0 / d.sqrt()).collect();
                let mut ic_shift = 0.0;
                loop {
                    match incomplete_cholesky(a, shift, &scale, ic_shift) {
                        Ok(factor) => break Setup::Ic { scale, factor, ic_shift },
                        // Manteuffel's remedy: factor S + αI for a growing α instead; a
                        // matrix that needs α > 1000 (diagonal 1) is far from definite.
                        Err(unknown) if ic_shift > 1e3 => return Err(SolveError::NotPositiveDefinite { unknown }),
                        Err(_) => ic_shift = if ic_shift == 0.0 { 1e-3 } else { 2.0 * ic_shift },
                    }
                }
            }
        };
        Ok(())
    }

    /// z = M⁻¹ r.
    fn precondition(&self, r: &[f64], z: &mut [f64]) {
        match &self.setup {
            Setup::None => z.copy_from_slice(r),
            Setup::Multigrid { hierarchy, .. } => hierarchy.apply(r, z),
            Setup::Jacobi(inv) => z.par_iter_mut().zip(r.par_iter().zip(inv)).for_each(|(z, (r, d))| *z = r * d),
            Setup::Ic { scale, factor, .. } => {
                for i in 0..self.n {
                    z[i] = r[i] * scale[i];
                }
                // L y = z, row by row; the diagonal is the last entry of each row.
                for i in 0..self.n {
                    let (s, e) = (factor.indptr[i], factor.indptr[i + 1]);
                    let mut acc = z[i];
                    for p in s..e - 1 {
                        acc -= factor.data[p] * z[factor.indices[p]];
                    }
                    z[i] = acc / factor.data[e - 1];
                }
                // Lᵀ x = y, rows of L used as columns of Lᵀ.
                for i in (0..self.n).rev() {
                    let (s, e) = (factor.indptr[i], factor.indptr[i + 1]);
                    let xi = z[i] / factor.data[e - 1];
                    z[i] = xi;
                    for p in s..e - 1 {
                        z[factor.indices[p]] -= factor.data[p] * xi;
                    }
                }
                for i in 0..self.n {
                    z[i] *= scale[i];
                }
            }
        }
    }

    /// q = (A + shift·I) p, each row summed in order by one task: with multigrid, by the
    /// hierarchy's block copy of A + shift·I (about half the bytes to read).
    fn apply(&self, a: &CsMat<f64>, p: &[f64], q: &mut [f64]) {
        if let Setup::Multigrid { hierarchy, .. } = &self.setup {
            if hierarchy.multiply(p, q) {
                return;
            }
        }
        let shift = self.shift;
        let (indptr, indices, data) = (a.indptr(), a.indices(), a.data());
        let indptr = indptr.raw_storage();
        q.par_chunks_mut(512).enumerate().for_each(|(c, qs)| {
            for (k, qi) in qs.iter_mut().enumerate() {
                let i = c * 512 + k;
                let (lo, hi) = (indptr[i], indptr[i + 1]);
                *qi = shift * p[i] + crate::amg::row_dot(&indices[lo..hi], &data[lo..hi], p);
            }
        });
    }

    /// For new values `a` of the matrix of the last unshifted multigrid set-up: refreshes
    /// only the finest level's smoother, keeping the coarse levels. Returns whether it
    /// could (false: no such hierarchy; call [`setup`](Self::setup)).
    ///
    /// # Errors
    /// [`SolveError::NotPositiveDefinite`] for a non-positive diagonal entry.
    pub fn refresh_finest(&mut self, a: &CsMat<f64>) -> Result<bool, SolveError> {
        let Setup::Multigrid { hierarchy, shifted: false } = &mut self.setup else { return Ok(false) };
        let Some(h) = std::sync::Arc::get_mut(hierarchy) else { return Ok(false) };
        if self.shift != 0.0 || a.rows() != self.n {
            return Ok(false);
        }
        h.refresh_finest(a)?;
        Ok(true)
    }

    /// Solves (A + shift·I) x = b from the starting guess in `x`, with the matrix given to
    /// [`setup`](Self::setup). Stops at the tolerance or the iteration limit; the report
    /// says which.
    ///
    /// # Errors
    /// [`SolveError::NotPositiveDefinite`] if the iteration meets a direction of zero or
    /// negative curvature (the matrix is not positive definite);
    /// [`SolveError::InvalidMatrix`] before [`setup`](Self::setup) or on wrong lengths.
    pub fn solve(&self, a: &CsMat<f64>, b: &[f64], x: &mut [f64]) -> Result<CgReport, SolveError> {
        self.solve_to(a, b, x, self.options.rtol)
    }

    /// As [`solve`](Self::solve), to the relative residual `rtol` instead of the
    /// options' (Newton's forcing term).
    ///
    /// # Errors
    /// As [`solve`](Self::solve).
    pub fn solve_to(&self, a: &CsMat<f64>, b: &[f64], x: &mut [f64], rtol: f64) -> Result<CgReport, SolveError> {
        if matches!(self.setup, Setup::None) || b.len() != self.n || x.len() != self.n || a.rows() != self.n {
            return Err(SolveError::InvalidMatrix {
                reason: "conjugate gradients: setup missing or vector lengths differ from the matrix".into(),
            });
        }
        let b_norm = norm(b);
        if b_norm == 0.0 {
            x.fill(0.0);
            return Ok(CgReport { iterations: 0, relative_residual: 0.0, converged: true });
        }
        let target = rtol * b_norm;
        let n = self.n;
        let mut r = vec![0.0; n];
        self.apply(a, x, &mut r);
        for i in 0..n {
            r[i] = b[i] - r[i];
        }
        let mut z = vec![0.0; n];
        self.precondition(&r, &mut z);
        let mut p = z.clone();
        let mut q = vec![0.0; n];
        let mut rz = dot(&r, &z);
        let mut r_norm = norm(&r);
        let mut iterations = 0;
        while r_norm > target && iterations < self.options.max_iterations {
            self.apply(a, &p, &mut q);
            let curvature = dot(&p, &q);
            if curvature.is_nan() || curvature <= 0.0 {
                let unknown =
                    p.iter().enumerate().fold((0, 0.0f64), |m, (i, v)| if v.abs() > m.1 { (i, v.abs()) } else { m }).0;
                return Err(SolveError::NotPositiveDefinite { unknown });
            }
            let alpha = rz / curvature;
            x.par_iter_mut().zip(p.par_iter()).for_each(|(x, p)| *x += alpha * p);
            r.par_iter_mut().zip(q.par_iter()).for_each(|(r, q)| *r -= alpha * q);
            r_norm = norm(&r);
            iterations += 1;
            if r_norm <= target {
                break;
            }
            self.precondition(&r, &mut z);
            let rz_new = dot(&r, &z);
            let beta = rz_new / rz;
            rz = rz_new;
            p.par_iter_mut().zip(z.par_iter()).for_each(|(p, z)| *p = z + beta * *p);
        }
        // The recurrence drifts from the true residual at tight tolerances; report the true one.
        self.apply(a, x, &mut q);
        let true_norm = norm(&b.iter().zip(&q).map(|(b, q)| b - q).collect::<Vec<_>>());
        let relative_residual = true_norm / b_norm;
        Ok(CgReport { iterations, relative_residual, converged: relative_residual <= 10.0 * rtol })
    }
}

/// IC(0) of S = D (A + shift·I) D + αI, D = diag(scale); the row of the first
/// non-positive pivot on failure.
fn incomplete_cholesky(a: &CsMat<f64>, shift: f64, scale: &[f64], alpha: f64) -> Result<LowerFactor, usize> {
    let n = a.rows();
    let mut indptr = Vec::with_capacity(n + 1);
    let mut indices = Vec::with_capacity(lower_len(a));
    let mut data: Vec<f64> = Vec::with_capacity(indices.capacity());
    indptr.push(0);
    // Row i of L being built, scattered by column (only its columns are ever nonzero).
    let mut work = vec![0.0; n];
    for (i, row) in a.outer_iterator().enumerate() {
        let start = indices.len();
        let mut diag = 0.0;
        for (j, &v) in row.iter() {
            if j < i {
                indices.push(j);
                data.push(v * scale[i] * scale[j]);
            } else if j == i {
                diag = (v + shift) * scale[i] * scale[i] + alpha;
            }
        }
        // Row entries come sorted from CSR; the elimination needs them in column order.
        debug_assert!(indices[start..].windows(2).all(|w| w[0] < w[1]));
        let mut sum_sq = 0.0;
        for p in start..indices.len() {
            let k = indices[p];
            let (ks, ke) = (indptr[k], indptr[k + 1]);
            // L_ik = (S_ik − Σ_{j<k} L_ij L_kj) / L_kk; work holds L_ij for j < k so far.
            let mut s = data[p];
            for q in ks..ke - 1 {
                s -= work[indices[q]] * data[q];
            }
            let l = s / data[ke - 1];
            data[p] = l;
            work[k] = l;
            sum_sq += l * l;
        }
        let pivot = diag - sum_sq;
        for p in start..indices.len() {
            work[indices[p]] = 0.0;
        }
        if pivot.is_nan() || pivot <= 1e-12 * diag.abs().max(f64::MIN_POSITIVE) {
            return Err(i);
        }
        indices.push(i);
        data.push(pivot.sqrt());
        indptr.push(indices.len());
    }
    Ok(LowerFactor { indptr, indices, data })
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).fold(0.0, |s, (x, y)| s + x * y)
}

fn norm(v: &[f64]) -> f64 {
    dot(v, v).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use sprs::TriMat;

    /// The 1D Laplacian with Dirichlet ends, n unknowns.
    fn laplacian(n: usize) -> CsMat<f64> {
        let mut t = TriMat::new((n, n));
        for i in 0..n {
            t.add_triplet(i, i, 2.0);
            if i + 1 < n {
                t.add_triplet(i, i + 1, -1.0);
                t.add_triplet(i + 1, i, -1.0);
            }
        }
        t.to_csr()
    }

    /// A tridiagonal matrix has no fill, so IC(0) is its exact Cholesky factor: one
    /// iteration solves it.
    #[test]
    fn ic0_is_exact_without_fill() {
        let a = laplacian(50);
        let mut cg = Pcg::new(&a, &CgOptions::default()).unwrap();
        cg.setup(&a, 0.0).unwrap();
        let b: Vec<f64> = (0..50).map(|i| (i as f64).sin()).collect();
        let mut x = vec![0.0; 50];
        let rep = cg.solve(&a, &b, &mut x).unwrap();
        assert_eq!(rep.iterations, 1);
        assert!(rep.relative_residual < 1e-13, "{rep:?}");
        assert_eq!(cg.preconditioner_shift(), 0.0);
    }

    /// Jacobi on the Laplacian converges in at most n iterations (exact arithmetic) to the
    /// tolerance, and the answer matches a direct solve.
    #[test]
    fn jacobi_cg_matches_the_exact_solution() {
        let n = 40;
        let a = laplacian(n);
        let opts = CgOptions { preconditioner: Preconditioner::Jacobi, rtol: 1e-12, ..CgOptions::default() };
        let mut cg = Pcg::new(&a, &opts).unwrap();
        cg.setup(&a, 0.0).unwrap();
        // u_i = i(n+1−i)/2 solves −u'' = 1 on the grid exactly.
        let exact: Vec<f64> = (1..=n).map(|i| (i * (n + 1 - i)) as f64 / 2.0).collect();
        let mut x = vec![0.0; n];
        let rep = cg.solve(&a, &vec![1.0; n], &mut x).unwrap();
        assert!(rep.converged && rep.iterations <= n + 2, "{rep:?}");
        for (x, e) in x.iter().zip(&exact) {
            assert!((x - e).abs() < 1e-9 * e, "{x} vs {e}");
        }
    }

    /// An indefinite matrix is reported, not iterated on.
    #[test]
    fn negative_curvature_is_an_error() {
        let mut t = TriMat::new((2, 2));
        t.add_triplet(0, 0, 1.0);
        t.add_triplet(1, 1, 1.0);
        t.add_triplet(0, 1, 2.0);
        t.add_triplet(1, 0, 2.0);
        let a = t.to_csr();
        let opts = CgOptions { preconditioner: Preconditioner::Jacobi, ..CgOptions::default() };
        let mut cg = Pcg::new(&a, &opts).unwrap();
        cg.setup(&a, 0.0).unwrap();
        let mut x = vec![0.0; 2];
        assert!(matches!(cg.solve(&a, &[1.0, -1.0], &mut x), Err(SolveError::NotPositiveDefinite { .. })));
        // A negative diagonal is caught at setup.
        let mut t = TriMat::new((1, 1));
        t.add_triplet(0, 0, -1.0);
        let a = t.to_csr();
        let mut cg = Pcg::new(&a, &CgOptions::default()).unwrap();
        assert!(matches!(cg.setup(&a, 0.0), Err(SolveError::NotPositiveDefinite { unknown: 0 })));
        assert!(cg.setup(&a, 2.0).is_ok());
    }

    #[test]
    fn bad_options_are_rejected() {
        let a = laplacian(3);
        assert!(Pcg::new(&a, &CgOptions { rtol: 0.0, ..CgOptions::default() }).is_err());
        assert!(Pcg::new(&a, &CgOptions { max_iterations: 0, ..CgOptions::default() }).is_err());
    }
}
