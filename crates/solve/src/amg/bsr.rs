//! Block sparse matrices, the storage of every operator and transfer of the hierarchy.
//!
//! An elasticity stiffness couples nodes, three unknowns each, and a smoothed-aggregation
//! coarse level couples aggregates, six unknowns each (the rigid-body modes on it). Stored
//! as dense R×C blocks with one column index per block, a matrix–vector product reads a
//! ninth (3×3) or a thirty-sixth (6×6) of the indices that scalar CSR reads, and these
//! products are memory-bound: on the 80×32×32 course beam they are most of a solve. The
//! set-up's products run over blocks too, one bookkeeping step per block pair and an
//! R×K by K×C product that the compiler unrolls.
//!
//! A level's unknowns are grouped into blocks of at most B real unknowns (a node with one
//! DOF held has two; a small aggregate may carry fewer than six modes); its vectors are
//! *padded* to B entries per block, the missing ones zero, with zero rows and columns in
//! the operators. [`Layout`] maps the finest level's real unknowns to padded ones; on the
//! coarse levels the padding is kept throughout, and only the coarsest, factored level is
//! mapped back.
//!
//! Every sum runs in a fixed order (block rows in parallel, each summed in the order of its
//! stored blocks), so the products are the same for any thread count.

use rayon::prelude::*;
use sprs::CsMat;

/// Block rows per parallel task of a product, at the fewest.
const ROWS_PER_TASK: usize = 128;

/// The scalars a block matrix stores: f64 for the set-up, f32 for the cycle's operators
/// (a preconditioner needs no more digits, and the products read half the bytes);
/// products are summed in f64 either way.
pub(super) trait Value: Copy + Default + Send + Sync + Into<f64> {}
impl Value for f64 {}
impl Value for f32 {}

/// A sparse matrix of dense R×C blocks, block rows in CSR order, columns sorted.
#[derive(Debug, Clone)]
pub(super) struct Bsr<const R: usize, const C: usize, T = f64> {
    /// Block row `i`'s blocks are `row_ptr[i]..row_ptr[i + 1]`.
    pub row_ptr: Vec<usize>,
    /// Each stored block's block column.
    pub cols: Vec<u32>,
    /// Each stored block, row-major.
    pub values: Vec<[[T; C]; R]>,
    /// Number of block columns.
    pub block_cols: usize,
}

/// The block rows of consecutive parallel tasks joined into one matrix's arrays.
fn join<const R: usize, const C: usize>(parts: Vec<RowsPart<R, C>>) -> (Vec<usize>, Vec<u32>, Vec<[[f64; C]; R]>) {
    let rows: usize = parts.iter().map(|p| p.0.len()).sum();
    let blocks: usize = parts.iter().map(|p| p.1.len()).sum();
    let (mut row_ptr, mut cols, mut values) =
        (Vec::with_capacity(rows + 1), Vec::with_capacity(blocks), Vec::with_capacity(blocks));
    row_ptr.push(0);
    for (lengths, c, v) in parts {
        for len in lengths {
            row_ptr.push(row_ptr.last().expect("starts at 0") + len);
        }
        cols.extend(c);
        values.extend(v);
    }
    (row_ptr, cols, values)
}

/// Whether the CPU runs AVX2, for the products' wide path (detected once).
fn wide_vectors() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        static WIDE: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
        *WIDE.get_or_init(|| std::is_x86_feature_detected!("avx2"))
    }
    #[cfg(not(target_arch = "x86_64"))]
    false
}

/// One task's block rows of a product: each row's length, its blocks' columns and values.
type RowsPart<const R: usize, const C: usize> = (Vec<usize>, Vec<u32>, Vec<[[f64; C]; R]>);

impl<const R: usize, const C: usize, T: Value> Bsr<R, C, T> {
    /// Number of block rows.
    pub fn block_rows(&self) -> usize {
        self.row_ptr.len() - 1
    }

    /// Bytes stored: values (zeros of the padding included) and indices.
    pub fn bytes(&self) -> usize {
        self.values.len() * R * C * std::mem::size_of::<T>() + 4 * self.cols.len() + 8 * self.row_ptr.len()
    }

    /// Entries in real rows and columns (`row_widths`, `col_widths`: the real unknowns of
    /// each block row and column), as a scalar matrix would store them.
    pub fn real_nnz(&self, row_widths: &[u8], col_widths: &[u8]) -> usize {
        (0..self.block_rows())
            .map(|i| {
                let w = row_widths[i] as usize;
                self.cols[self.row_ptr[i]..self.row_ptr[i + 1]]
                    .iter()
                    .map(|&j| w * col_widths[j as usize] as usize)
                    .sum::<usize>()
            })
            .sum()
    }

    /// y = A x (x: `block_cols`·C padded entries, y: `block_rows`·R), block rows in
    /// parallel, each summed over its blocks in stored order with one partial sum per
    /// block entry (R·C independent chains keep the pipeline full), added in a fixed order.
    pub fn spmv(&self, x: &[f64], y: &mut [f64]) {
        let wide = wide_vectors();
        y.par_chunks_mut(R * 512).enumerate().for_each(|(chunk, ys)| {
            if wide {
                // SAFETY: the CPU has AVX2 (`wide_vectors`).
                #[cfg(target_arch = "x86_64")]
                unsafe {
                    self.rows_avx2(chunk * 512, x, ys)
                }
            } else {
                self.rows(chunk * 512, x, ys);
            }
        });
    }

    /// The same rows compiled for AVX2: the same operations in the same order (no fused
    /// multiply–add), so the same bits, four lanes wide.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn rows_avx2(&self, first: usize, x: &[f64], ys: &mut [f64]) {
        self.rows(first, x, ys);
    }

    /// y's block rows from `first` on, into `ys`.
    #[inline(always)]
    fn rows(&self, first: usize, x: &[f64], ys: &mut [f64]) {
        for (k, yb) in ys.chunks_exact_mut(R).enumerate() {
            let i = first + k;
            let mut acc = [[0.0f64; C]; R];
            for p in self.row_ptr[i]..self.row_ptr[i + 1] {
                let j = self.cols[p] as usize * C;
                let xs = &x[j..j + C];
                let v = &self.values[p];
                for r in 0..R {
                    for c in 0..C {
                        acc[r][c] += v[r][c].into() * xs[c];
                    }
                }
            }
            for r in 0..R {
                yb[r] = acc[r].iter().sum();
            }
        }
    }

    /// The blocks of block row `i` as (block column, block).
    pub fn row(&self, i: usize) -> impl Iterator<Item = (usize, &[[T; C]; R])> {
        let range = self.row_ptr[i]..self.row_ptr[i + 1];
        self.cols[range.clone()].iter().map(|&j| j as usize).zip(&self.values[range])
    }

    /// The diagonal block of block row `i` (square matrices), if stored.
    pub fn diagonal_block(&self, i: usize) -> Option<&[[T; C]; R]> {
        self.row(i).find(|&(j, _)| j == i).map(|(_, v)| v)
    }

    /// The same matrix in f32, each value rounded.
    pub fn to_f32(&self) -> Bsr<R, C, f32> {
        let values = self.values.par_iter().map(|v| v.map(|row| row.map(|x| x.into() as f32))).collect();
        Bsr { row_ptr: self.row_ptr.clone(), cols: self.cols.clone(), values, block_cols: self.block_cols }
    }
}

impl<const B: usize> Bsr<B, B> {
    /// The symmetric matrix whose blocks on and above the diagonal are `self`'s: each
    /// block below is its mirror's transpose, and each diagonal block is made symmetric
    /// ((D + Dᵀ)/2), so the whole is exactly symmetric.
    pub fn mirrored_upper(&self) -> Bsr<B, B> {
        /// Marks a source position whose block is mirrored (transposed) into place, and
        /// one of a diagonal block, made symmetric.
        const MIRRORED: usize = 1 << (usize::BITS - 1);
        const DIAGONAL: usize = 1 << (usize::BITS - 2);
        let n = self.block_rows();
        let mut lower = vec![0usize; n];
        for i in 0..n {
            for &j in &self.cols[self.row_ptr[i]..self.row_ptr[i + 1]] {
                if j as usize > i {
                    lower[j as usize] += 1;
                }
            }
        }
        let mut row_ptr = Vec::with_capacity(n + 1);
        row_ptr.push(0);
        for i in 0..n {
            row_ptr.push(row_ptr[i] + lower[i] + self.row_ptr[i + 1] - self.row_ptr[i]);
        }
        // Where each block comes from, found in one pass over the indices (row i's
        // mirrored blocks come first, columns below i in increasing order as the rows are
        // visited in order, then its own blocks); the blocks then move in parallel.
        let total = row_ptr[n];
        let (mut cols, mut source) = (vec![0u32; total], vec![0usize; total]);
        let mut next: Vec<usize> = row_ptr[..n].to_vec();
        for i in 0..n {
            let own = row_ptr[i + 1] - (self.row_ptr[i + 1] - self.row_ptr[i]);
            for p in self.row_ptr[i]..self.row_ptr[i + 1] {
                let j = self.cols[p] as usize;
                if j != i {
                    cols[next[j]] = i as u32;
                    source[next[j]] = p | MIRRORED;
                    next[j] += 1;
                }
                cols[own + p - self.row_ptr[i]] = j as u32;
                source[own + p - self.row_ptr[i]] = if j == i { p | DIAGONAL } else { p };
            }
        }
        let values = source
            .par_iter()
            .map(|&p| {
                let v = &self.values[p & !(MIRRORED | DIAGONAL)];
                if p & MIRRORED != 0 {
                    std::array::from_fn(|r| std::array::from_fn(|c| v[c][r]))
                } else if p & DIAGONAL != 0 {
                    std::array::from_fn(|r| {
                        std::array::from_fn(|c| if r == c { v[r][c] } else { 0.5 * (v[r][c] + v[c][r]) })
                    })
                } else {
                    *v
                }
            })
            .collect();
        Bsr { row_ptr, cols, values, block_cols: self.block_cols }
    }

    /// The f32 matrix of (A + Aᵀ)/2, exactly symmetric (the sum commutes), so that a cycle
    /// smoothing with it is a symmetric operator; Galerkin products and assembled
    /// stiffnesses are symmetric to roundoff only. A matrix whose pattern is not
    /// symmetric is rounded as it is.
    pub fn symmetric_f32(&self) -> Bsr<B, B, f32> {
        // Each block (i, j)'s mirror (j, i): rows visited in order fill each row j's
        // columns in order, as a transpose would (no values moved).
        let n = self.block_rows();
        let mut next = self.row_ptr[..n].to_vec();
        let mut mirror = vec![0usize; self.cols.len()];
        for i in 0..n {
            for p in self.row_ptr[i]..self.row_ptr[i + 1] {
                let j = self.cols[p] as usize;
                let q = next[j];
                if q >= self.row_ptr[j + 1] || self.cols[q] as usize != i {
                    return self.to_f32(); // not a symmetric pattern
                }
                mirror[p] = q;
                next[j] += 1;
            }
        }
        let values = (0..self.values.len())
            .into_par_iter()
            .map(|p| {
                let (v, w) = (&self.values[p], &self.values[mirror[p]]);
                std::array::from_fn(|r| std::array::from_fn(|c| (0.5 * (v[r][c] + w[c][r])) as f32))
            })
            .collect();
        Bsr { row_ptr: self.row_ptr.clone(), cols: self.cols.clone(), values, block_cols: self.block_cols }
    }
}

impl<const R: usize, const C: usize> Bsr<R, C> {
    /// The transpose, each block row's blocks in increasing order of the original's block
    /// rows.
    pub fn transpose(&self) -> Bsr<C, R> {
        let n = self.block_cols;
        let mut row_ptr = vec![0usize; n + 1];
        for &j in &self.cols {
            row_ptr[j as usize + 1] += 1;
        }
        for j in 0..n {
            row_ptr[j + 1] += row_ptr[j];
        }
        // Where each block comes from, found in one pass over the indices; the blocks
        // then move in parallel.
        let mut fill = row_ptr.clone();
        let (mut cols, mut source) = (vec![0u32; self.cols.len()], vec![0usize; self.cols.len()]);
        for i in 0..self.block_rows() {
            for p in self.row_ptr[i]..self.row_ptr[i + 1] {
                let j = self.cols[p] as usize;
                cols[fill[j]] = i as u32;
                source[fill[j]] = p;
                fill[j] += 1;
            }
        }
        let values = source
            .par_iter()
            .map(|&p| {
                let v = &self.values[p];
                std::array::from_fn(|c| std::array::from_fn(|r| v[r][c]))
            })
            .collect();
        Bsr { row_ptr, cols, values, block_cols: self.block_rows() }
    }

    /// The product A·B (Gustavson's algorithm over blocks), block rows in parallel, each
    /// summed in the order of A's row and, within it, of B's rows.
    pub fn times<const K: usize>(a: &Bsr<R, K>, b: &Bsr<K, C>) -> Bsr<R, C> {
        Self::product(a, b, false)
    }

    /// The product's blocks on and above the block diagonal (columns ≥ rows), for a
    /// product known to be symmetric (PᵀAP): half the sums.
    pub fn times_upper<const K: usize>(a: &Bsr<R, K>, b: &Bsr<K, C>) -> Bsr<R, C> {
        Self::product(a, b, true)
    }

    fn product<const K: usize>(a: &Bsr<R, K>, b: &Bsr<K, C>, upper: bool) -> Bsr<R, C> {
        let n = a.block_rows();
        let m = b.block_cols;
        let chunk = (n / (4 * rayon::current_num_threads().max(1))).max(ROWS_PER_TASK);
        let starts: Vec<usize> = (0..n).step_by(chunk).collect();
        let parts: Vec<RowsPart<R, C>> = starts
            .par_iter()
            .map(|&start| {
                let end = (start + chunk).min(n);
                if wide_vectors() {
                    // SAFETY: the CPU has AVX2 (`wide_vectors`).
                    #[cfg(target_arch = "x86_64")]
                    return unsafe { Self::times_rows_avx2(a, b, start..end, upper) };
                }
                Self::times_rows(a, b, start..end, upper)
            })
            .collect();
        let (row_ptr, cols, values) = join(parts);
        Bsr { row_ptr, cols, values, block_cols: m }
    }

    /// [`times`](Self::times)'s rows compiled for AVX2: the same operations in the same
    /// order (no fused multiply–add), so the same bits.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn times_rows_avx2<const K: usize>(
        a: &Bsr<R, K>,
        b: &Bsr<K, C>,
        rows: std::ops::Range<usize>,
        upper: bool,
    ) -> RowsPart<R, C> {
        Self::times_rows(a, b, rows, upper)
    }

    /// Block rows `rows` of A·B. Each row's sums gather in a compact list of its own
    /// blocks (a few dozen, in L1), found through a map of B's block columns to list
    /// positions (4 bytes a column): a dense accumulator of B's width outgrows the L2
    /// cache at a million unknowns.
    #[inline(always)]
    fn times_rows<const K: usize>(
        a: &Bsr<R, K>,
        b: &Bsr<K, C>,
        rows: std::ops::Range<usize>,
        upper: bool,
    ) -> RowsPart<R, C> {
        let mut slot = vec![u32::MAX; b.block_cols];
        let mut row_sums: Vec<[[f64; C]; R]> = Vec::new();
        let (mut lengths, mut cols, mut values) = (Vec::with_capacity(rows.len()), Vec::new(), Vec::new());
        for i in rows {
            let first = cols.len();
            row_sums.clear();
            for (k, av) in a.row(i) {
                for (j, bv) in b.row(k) {
                    if upper && j < i {
                        continue;
                    }
                    let at = match slot[j] {
                        u32::MAX => {
                            slot[j] = row_sums.len() as u32;
                            cols.push(j as u32);
                            row_sums.push([[0.0; C]; R]);
                            row_sums.len() - 1
                        }
                        at => at as usize,
                    };
                    let sum = &mut row_sums[at];
                    for r in 0..R {
                        for q in 0..K {
                            let x = av[r][q];
                            for c in 0..C {
                                sum[r][c] += x * bv[q][c];
                            }
                        }
                    }
                }
            }
            cols[first..].sort_unstable();
            values.extend(cols[first..].iter().map(|&j| {
                let at = std::mem::replace(&mut slot[j as usize], u32::MAX);
                row_sums[at as usize]
            }));
            lengths.push(cols.len() - first);
        }
        (lengths, cols, values)
    }

    /// P = T − ω D⁻¹ (A T) from `at` = A T (self = T), in place in A T's arrays: T's
    /// blocks in a row lie within A T's (A has its diagonal blocks).
    pub fn smoothed(&self, mut at: Bsr<R, C>, inv_diag: &[f64], omega: f64) -> Bsr<R, C> {
        let mut rows: Vec<&mut [[[f64; C]; R]]> = Vec::with_capacity(at.block_rows());
        let mut rest: &mut [[[f64; C]; R]] = &mut at.values;
        for i in 0..at.row_ptr.len() - 1 {
            let (head, tail) = rest.split_at_mut(at.row_ptr[i + 1] - at.row_ptr[i]);
            rows.push(head);
            rest = tail;
        }
        let (at_ptr, at_cols) = (&at.row_ptr, &at.cols);
        rows.into_par_iter().enumerate().for_each(|(i, row)| {
            for v in row.iter_mut() {
                for r in 0..R {
                    let s = -omega * inv_diag[R * i + r];
                    v[r].iter_mut().for_each(|x| *x *= s);
                }
            }
            let cols = &at_cols[at_ptr[i]..at_ptr[i + 1]];
            let mut k = 0;
            for (j, tv) in self.row(i) {
                while cols[k] as usize != j {
                    k += 1;
                }
                for r in 0..R {
                    for c in 0..C {
                        row[k][r][c] += tv[r][c];
                    }
                }
            }
        });
        at
    }
}

impl<const B: usize> Bsr<B, B> {
    /// The padded block matrix of a scalar CSR `a` whose unknowns are grouped as `layout`
    /// says (real unknowns only; the padding's rows and columns are zero).
    pub fn from_csr(a: &CsMat<f64>, layout: &Layout<B>) -> Self {
        let nb = layout.widths.len();
        let block_of = layout.block_of();
        let chunk = (nb / (4 * rayon::current_num_threads().max(1))).max(ROWS_PER_TASK);
        let starts: Vec<usize> = (0..nb).step_by(chunk).collect();
        let parts: Vec<RowsPart<B, B>> = starts
            .par_iter()
            .map(|&start| {
                let mut slot_of = vec![u32::MAX; nb];
                let (mut lengths, mut cols, mut values) = (Vec::new(), Vec::new(), Vec::new());
                for b in start..(start + chunk).min(nb) {
                    let first = cols.len();
                    let offset = layout.offsets[b];
                    for s in 0..layout.widths[b] as usize {
                        let row = a.outer_view(offset + s).expect("row in range");
                        for (j, &v) in row.iter() {
                            let c = block_of[j];
                            if slot_of[c] == u32::MAX {
                                slot_of[c] = (cols.len() - first) as u32;
                                cols.push(c as u32);
                                values.push([[0.0; B]; B]);
                            }
                            values[first + slot_of[c] as usize][s][j - layout.offsets[c]] = v;
                        }
                    }
                    for &c in &cols[first..] {
                        slot_of[c as usize] = u32::MAX;
                    }
                    // A node's rows list its neighbours in order, so the blocks mostly
                    // come sorted.
                    if !cols[first..].is_sorted() {
                        let mut row: Vec<(u32, [[f64; B]; B])> =
                            cols[first..].iter().copied().zip(values[first..].iter().copied()).collect();
                        row.sort_unstable_by_key(|&(c, _)| c);
                        for (k, (c, v)) in row.into_iter().enumerate() {
                            cols[first + k] = c;
                            values[first + k] = v;
                        }
                    }
                    lengths.push(cols.len() - first);
                }
                (lengths, cols, values)
            })
            .collect();
        let (row_ptr, cols, values) = join(parts);
        Bsr { row_ptr, cols, values, block_cols: nb }
    }

    /// The scalar CSR matrix of the real unknowns (laid out as `layout` says), for the
    /// coarse Cholesky.
    pub fn to_real_csr(&self, layout: &Layout<B>) -> CsMat<f64> {
        let (widths, offsets, n) = (&layout.widths, &layout.offsets, layout.real_len());
        let (mut indptr, mut indices, mut data) = (vec![0usize], Vec::new(), Vec::new());
        for i in 0..self.block_rows() {
            for r in 0..widths[i] as usize {
                for (j, v) in self.row(i) {
                    for c in 0..widths[j] as usize {
                        indices.push(offsets[j] + c);
                        data.push(v[r][c]);
                    }
                }
                indptr.push(indices.len());
            }
        }
        CsMat::new((n, n), indptr, indices, data)
    }
}

/// How a level's real unknowns sit in its padded vectors: block `b` holds real unknowns
/// `offsets[b]..offsets[b] + widths[b]`, at padded entries `B·b..B·b + widths[b]`.
#[derive(Debug, Clone)]
pub(super) struct Layout<const B: usize> {
    pub widths: Vec<u8>,
    pub offsets: Vec<usize>,
    /// Whether every block is full, so that padded and real vectors are the same.
    pub full: bool,
}

impl<const B: usize> Layout<B> {
    /// The layout of blocks `block_ptr` (block `b`: real unknowns `block_ptr[b]..block_ptr[b + 1]`,
    /// at most B), or `None` if a block is wider than B.
    pub fn new(block_ptr: &[usize]) -> Option<Self> {
        let widths: Vec<u8> = block_ptr.windows(2).map(|w| w[1] - w[0]).map(|w| w as u8).collect();
        if block_ptr.windows(2).any(|w| w[1] - w[0] > B || w[1] == w[0]) {
            return None;
        }
        let full = widths.iter().all(|&w| w as usize == B);
        Some(Layout { widths, offsets: block_ptr[..block_ptr.len() - 1].to_vec(), full })
    }

    /// The layout of blocks of `widths` real unknowns, one after the other.
    pub fn from_widths(widths: Vec<u8>) -> Self {
        let mut offsets = Vec::with_capacity(widths.len());
        let mut next = 0;
        for &w in &widths {
            offsets.push(next);
            next += w as usize;
        }
        let full = widths.iter().all(|&w| w as usize == B);
        Layout { widths, offsets, full }
    }

    /// The padded `count` values per unknown of `modes` (`count` per real unknown).
    pub fn to_padded_modes(&self, modes: &[f64], count: usize) -> Vec<f64> {
        let mut padded = vec![0.0; B * self.widths.len() * count];
        for (b, (&o, &w)) in self.offsets.iter().zip(&self.widths).enumerate() {
            padded[B * b * count..(B * b + w as usize) * count]
                .copy_from_slice(&modes[o * count..(o + w as usize) * count]);
        }
        padded
    }

    /// Number of real unknowns.
    pub fn real_len(&self) -> usize {
        self.offsets.last().map_or(0, |o| o + *self.widths.last().expect("as many as offsets") as usize)
    }

    /// The block of every real unknown.
    pub fn block_of(&self) -> Vec<usize> {
        let mut block_of = vec![0usize; self.real_len()];
        for (b, (&o, &w)) in self.offsets.iter().zip(&self.widths).enumerate() {
            block_of[o..o + w as usize].iter_mut().for_each(|v| *v = b);
        }
        block_of
    }

    /// The padded vector of real `x`.
    pub fn to_padded(&self, x: &[f64]) -> Vec<f64> {
        if self.full {
            return x.to_vec();
        }
        let mut padded = vec![0.0; B * self.widths.len()];
        for (b, (&o, &w)) in self.offsets.iter().zip(&self.widths).enumerate() {
            padded[B * b..B * b + w as usize].copy_from_slice(&x[o..o + w as usize]);
        }
        padded
    }

    /// The real entries of padded `padded`, into `x`.
    pub fn to_real(&self, padded: &[f64], x: &mut [f64]) {
        if self.full {
            x.copy_from_slice(padded);
            return;
        }
        for (b, (&o, &w)) in self.offsets.iter().zip(&self.widths).enumerate() {
            x[o..o + w as usize].copy_from_slice(&padded[B * b..B * b + w as usize]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::{inverse_diagonal, tentative, NearNullSpace, MODES, NODE};
    use super::*;
    use nalgebra::DMatrix;
    use std::sync::Arc;
    use tetfem_assembly::{Assembler, DofMap, ReducedMatrix};
    use tetfem_material::{Lame, LinearElastic};
    use tetfem_mesh::{box_mesh, BoxSplit};

    /// The dense (padded) matrix of a block matrix.
    fn dense<const R: usize, const C: usize>(m: &Bsr<R, C>) -> DMatrix<f64> {
        let mut d = DMatrix::zeros(R * m.block_rows(), C * m.block_cols);
        for i in 0..m.block_rows() {
            for (j, v) in m.row(i) {
                for r in 0..R {
                    for c in 0..C {
                        d[(R * i + r, C * j + c)] = v[r][c];
                    }
                }
            }
        }
        d
    }

    /// The largest entry of |a − b|, against the largest of |b|.
    fn close(a: &DMatrix<f64>, b: &DMatrix<f64>, what: &str) {
        let scale = b.amax();
        let diff = (a - b).amax();
        assert!(a.shape() == b.shape() && diff <= 1e-13 * scale, "{what}: {diff:e} of {scale:e}");
    }

    /// On a clamped box with some nodes of two free DOFs (padded blocks), two levels deep:
    /// the block copy of K is K; each tentative prolongator reproduces its level's
    /// near-null space from the next one's exactly (T B_c = B) and has orthonormal
    /// columns; the block products give P = (I − ωD⁻¹A) T, Pᵀ and PᵀAP as dense algebra
    /// does; the coarsest level's real CSR is the padded operator without its padding.
    #[test]
    fn block_products_and_prolongators_are_those_of_dense_algebra() {
        let mesh = box_mesh([13, 5, 5], 0.05, BoxSplit::Conforming).unwrap();
        let asm = Assembler::new(&mesh, Arc::new(LinearElastic::new(Lame::from_youngs_poisson(1e6, 0.3).unwrap())));
        let x0 = asm.rest_positions().to_vec();
        // x = 0 clamped, and the y DOFs of x = 0.1: nodes with two free DOFs.
        let dofs = DofMap::new(
            asm.num_dofs(),
            (0..asm.num_dofs())
                .filter(|&d| x0[d - d % 3] < 1e-9 || (x0[d - d % 3] - 0.6).abs() < 1e-9 && d % 3 == 1)
                .map(|d| (d, 0.0)),
        )
        .unwrap();
        let mut k = asm.new_stiffness();
        asm.stiffness(&x0, &mut k).unwrap();
        let a = ReducedMatrix::new(&k, &dofs).as_csmat().clone();
        let nns = NearNullSpace::rigid_body(&x0, dofs.free_dofs());
        let layout = Layout::<NODE>::new(&nns.block_ptr).unwrap();
        assert!(!layout.full && layout.widths.contains(&2), "some padded blocks");
        // K padded by the layout, independently of `from_csr`.
        let nb = layout.widths.len();
        let mut padded_of = vec![0usize; a.rows()];
        for b in 0..nb {
            for s in 0..layout.widths[b] as usize {
                padded_of[layout.offsets[b] + s] = NODE * b + s;
            }
        }
        let mut k_pad = DMatrix::zeros(NODE * nb, NODE * nb);
        for (v, (i, j)) in a.iter() {
            k_pad[(padded_of[i], padded_of[j])] = *v;
        }
        let a0 = Bsr::from_csr(&a, &layout);
        close(&dense(&a0), &k_pad, "block copy of K");
        let x: Vec<f64> = (0..a.rows()).map(|i| ((i * 7) % 11) as f64 - 5.0).collect();
        let mut y_pad = vec![0.0; NODE * nb];
        a0.spmv(&layout.to_padded(&x), &mut y_pad);
        let want = &k_pad * DMatrix::from_column_slice(NODE * nb, 1, &layout.to_padded(&x));
        close(&DMatrix::from_column_slice(NODE * nb, 1, &y_pad), &want, "block product A x");

        // The cycle's f32 copy is exactly symmetric, and within f32 rounding of K.
        let sym = a0.symmetric_f32();
        let d32 = DMatrix::from_fn(NODE * nb, NODE * nb, |i, j| {
            let (bi, bj) = (i / NODE, j / NODE);
            sym.row(bi).find(|&(c, _)| c == bj).map_or(0.0, |(_, v)| f64::from(v[i % NODE][j % NODE]))
        });
        assert_eq!(d32, d32.transpose(), "the f32 copy is symmetric");
        assert!((&d32 - &k_pad).amax() <= 1e-7 * k_pad.amax());
        // The wide (AVX2) and portable products give the same bits, in f64 and f32.
        let xp = layout.to_padded(&x);
        let (mut portable, mut portable32) = (vec![0.0; NODE * nb], vec![0.0; NODE * nb]);
        a0.rows(0, &xp, &mut portable);
        sym.rows(0, &xp, &mut portable32);
        assert_eq!(portable, y_pad, "the parallel product is the rows' product");
        #[cfg(target_arch = "x86_64")]
        if wide_vectors() {
            let (mut wide, mut wide32) = (vec![0.0; NODE * nb], vec![0.0; NODE * nb]);
            // SAFETY: the CPU has AVX2.
            unsafe {
                a0.rows_avx2(0, &xp, &mut wide);
                sym.rows_avx2(0, &xp, &mut wide32);
            }
            assert_eq!(wide, portable);
            assert_eq!(wide32, portable32);
        }

        let modes = layout.to_padded_modes(&nns.modes, 6);
        let (t0, w1, m1) = tentative(&a0, &layout.widths, &modes, 6, 0.0, 2);
        let a1 = check_level(&a0, &layout.widths, &t0, &modes, &m1, &w1);
        // A strength threshold, so that the few aggregates of this small box coarsen into several.
        let (t1, w2, m2) = tentative(&a1, &w1, &m1, 6, 0.1, 1);
        assert!(t1.block_cols < t1.block_rows() && t1.block_cols > 1, "{} aggregates", t1.block_cols);
        let a2 = check_level(&a1, &w1, &t1, &m1, &m2, &w2);
        // The coarsest real CSR: the padded operator with the padding's rows and columns removed.
        let real = a2.to_real_csr(&Layout::from_widths(w2.clone()));
        let keep: Vec<usize> = (0..w2.len()).flat_map(|g| (0..w2[g] as usize).map(move |c| MODES * g + c)).collect();
        let d2 = dense(&a2);
        let want = DMatrix::from_fn(keep.len(), keep.len(), |i, j| d2[(keep[i], keep[j])]);
        close(
            &DMatrix::from_fn(real.rows(), real.cols(), |i, j| real.get(i, j).copied().unwrap_or(0.0)),
            &want,
            "real CSR",
        );
    }

    /// Checks one level's tentative prolongator and products against dense algebra;
    /// returns the next level's operator.
    fn check_level<const B: usize>(
        a: &Bsr<B, B>,
        widths: &[u8],
        t: &Bsr<B, MODES>,
        modes: &[f64],
        next_modes: &[f64],
        next_widths: &[u8],
    ) -> Bsr<MODES, MODES> {
        let (rows, cols) = (B * a.block_rows(), MODES * t.block_cols);
        let (td, ad) = (dense(t), dense(a));
        let b_fine = DMatrix::from_row_slice(rows, 6, modes);
        let b_coarse = DMatrix::from_row_slice(cols, 6, next_modes);
        close(&(&td * &b_coarse), &b_fine, "T B_c = B");
        let gram = td.transpose() * &td;
        let eye = DMatrix::from_fn(cols, cols, |i, j| {
            if i == j && (i % MODES) < next_widths[i / MODES] as usize {
                1.0
            } else {
                0.0
            }
        });
        close(&gram, &eye, "TᵀT = I on the real columns");
        let inv_diag = inverse_diagonal(a, widths).unwrap();
        let omega = 0.3;
        let p = t.smoothed(Bsr::times(a, t), &inv_diag, omega);
        let want_p = &td - DMatrix::from_diagonal(&nalgebra::DVector::from_vec(inv_diag.clone())) * &ad * &td * omega;
        close(&dense(&p), &want_p, "P");
        let pt = p.transpose();
        close(&dense(&pt), &want_p.transpose(), "Pᵀ");
        #[cfg(target_arch = "x86_64")]
        if wide_vectors() {
            let rows = 0..a.block_rows();
            // SAFETY: the CPU has AVX2.
            let wide = unsafe { Bsr::times_rows_avx2(a, &p, rows.clone(), false) };
            let portable = Bsr::times_rows(a, &p, rows, false);
            assert!(wide.1 == portable.1 && wide.2 == portable.2, "wide and portable A·P differ");
        }
        let ac = Bsr::times(&pt, &Bsr::times(a, &p));
        // The upper half mirrored: the same matrix, exactly symmetric.
        let mirrored = Bsr::times_upper(&pt, &Bsr::times(a, &p)).mirrored_upper();
        assert_eq!(dense(&mirrored), dense(&mirrored).transpose());
        assert_eq!((&mirrored.row_ptr, &mirrored.cols), (&ac.row_ptr, &ac.cols));
        close(&dense(&mirrored), &dense(&ac), "PᵀAP mirrored from its upper half");
        close(&dense(&ac), &(want_p.transpose() * &ad * &want_p), "PᵀAP");
        ac
    }
}
