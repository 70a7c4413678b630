//! The Galerkin products of smoothed aggregation, block by block.
//!
//! A prolongator's columns come in blocks, one per aggregate, of up to six columns (the
//! near-null space's modes on it): every fine row that touches an aggregate touches all
//! of its columns. So A·T, A·P and Pᵀ(AP) are computed over column *blocks*: one
//! bookkeeping step (seen it? where does it go?) per block instead of per column, six (or
//! thirty-six) multiply–adds in a row of fixed length that the compiler vectorizes, and a
//! sort of the row's blocks instead of its columns. On the 80×32×32 course beam these
//! products are most of the hierarchy's set-up.
//!
//! Every sum runs in a fixed order (rows, or aggregates, in parallel, each summed in the
//! order of its entries), so the products are the same for any thread count.

use rayon::prelude::*;
use sprs::CsMat;

/// Most columns of one block (the near-null space's modes).
pub(super) const WIDTH: usize = 6;

/// Rows (or aggregates) per parallel task, at the fewest.
const PER_TASK: usize = 256;

/// One task's rows of a block product: each row's length, then the rows' blocks and
/// values.
type RowsPart = (Vec<usize>, Vec<usize>, Vec<[f64; WIDTH]>);

/// A sparse matrix whose columns come in blocks: each row lists the blocks it touches in
/// increasing order, with [`WIDTH`] values per block (zero past the block's width).
#[derive(Debug, Clone)]
pub(super) struct BlockColumns {
    /// Block `b` holds columns `col_ptr[b]..col_ptr[b + 1]`.
    col_ptr: Vec<usize>,
    /// Row `i`'s blocks are `blocks[row_ptr[i]..row_ptr[i + 1]]`.
    row_ptr: Vec<usize>,
    blocks: Vec<usize>,
    values: Vec<[f64; WIDTH]>,
}

impl BlockColumns {
    /// `a` (CSR, sorted columns) with its columns grouped by `col_ptr` (at most
    /// [`WIDTH`] each).
    pub(super) fn from_csr(a: &CsMat<f64>, col_ptr: &[usize]) -> Self {
        let mut block_of = vec![0usize; a.cols()];
        for b in 0..col_ptr.len() - 1 {
            block_of[col_ptr[b]..col_ptr[b + 1]].iter_mut().for_each(|v| *v = b);
        }
        let (mut row_ptr, mut blocks, mut values) = (vec![0], Vec::new(), Vec::new());
        for row in a.outer_iterator() {
            let first = blocks.len();
            for (j, &v) in row.iter() {
                let b = block_of[j];
                if blocks.len() == first || blocks[blocks.len() - 1] != b {
                    blocks.push(b);
                    values.push([0.0; WIDTH]);
                }
                values.last_mut().expect("pushed")[j - col_ptr[b]] = v;
            }
            row_ptr.push(blocks.len());
        }
        BlockColumns { col_ptr: col_ptr.to_vec(), row_ptr, blocks, values }
    }

    fn rows(&self) -> usize {
        self.row_ptr.len() - 1
    }

    fn num_blocks(&self) -> usize {
        self.col_ptr.len() - 1
    }

    fn width(&self, b: usize) -> usize {
        self.col_ptr[b + 1] - self.col_ptr[b]
    }

    /// The CSR matrix, every column of every stored block (zeros included).
    pub(super) fn to_csr(&self) -> CsMat<f64> {
        let nnz: usize = self.blocks.iter().map(|&b| self.width(b)).sum();
        let (mut indptr, mut indices, mut data) =
            (Vec::with_capacity(self.rows() + 1), Vec::with_capacity(nnz), Vec::with_capacity(nnz));
        indptr.push(0);
        for i in 0..self.rows() {
            for k in self.row_ptr[i]..self.row_ptr[i + 1] {
                let b = self.blocks[k];
                let w = self.width(b);
                indices.extend(self.col_ptr[b]..self.col_ptr[b] + w);
                data.extend_from_slice(&self.values[k][..w]);
            }
            indptr.push(indices.len());
        }
        CsMat::new((self.rows(), self.col_ptr[self.num_blocks()]), indptr, indices, data)
    }

    /// A · self for CSR `a` (Gustavson's algorithm over blocks), rows in parallel, each
    /// row's sums in the order of `a`'s row.
    pub(super) fn times(&self, a: &CsMat<f64>) -> BlockColumns {
        let n = a.rows();
        let (a_ptr, a_idx, a_val) = (a.indptr(), a.indices(), a.data());
        let a_ptr = a_ptr.raw_storage();
        let nb = self.num_blocks();
        let chunk = (n / (4 * rayon::current_num_threads().max(1))).max(PER_TASK);
        let starts: Vec<usize> = (0..n).step_by(chunk).collect();
        let parts: Vec<RowsPart> = starts
            .par_iter()
            .map(|&start| {
                let end = (start + chunk).min(n);
                let (mut acc, mut seen) = (vec![[0.0f64; WIDTH]; nb], vec![false; nb]);
                let (mut lengths, mut blocks, mut values) = (Vec::with_capacity(end - start), Vec::new(), Vec::new());
                for i in start..end {
                    let first = blocks.len();
                    for p in a_ptr[i]..a_ptr[i + 1] {
                        let (k, av) = (a_idx[p], a_val[p]);
                        for q in self.row_ptr[k]..self.row_ptr[k + 1] {
                            let b = self.blocks[q];
                            if !seen[b] {
                                seen[b] = true;
                                blocks.push(b);
                            }
                            let (sum, v) = (&mut acc[b], &self.values[q]);
                            for c in 0..WIDTH {
                                sum[c] += av * v[c];
                            }
                        }
                    }
                    blocks[first..].sort_unstable();
                    values.extend(blocks[first..].iter().map(|&b| {
                        seen[b] = false;
                        std::mem::replace(&mut acc[b], [0.0; WIDTH])
                    }));
                    lengths.push(blocks.len() - first);
                }
                (lengths, blocks, values)
            })
            .collect();
        let (row_ptr, blocks, values) = super::join_rows(parts);
        BlockColumns { col_ptr: self.col_ptr.clone(), row_ptr, blocks, values }
    }

    /// P = T − ω D⁻¹ (A T) from `at` = A T (self = T): T's blocks in a row lie within
    /// A T's (A has its diagonal), so each row merges T's blocks into A T's.
    pub(super) fn smoothed(&self, mut at: BlockColumns, inv_diag: &[f64], omega: f64) -> BlockColumns {
        let mut rows: Vec<&mut [[f64; WIDTH]]> = Vec::with_capacity(at.rows());
        let mut rest: &mut [[f64; WIDTH]] = &mut at.values;
        for i in 0..at.row_ptr.len() - 1 {
            let (head, tail) = rest.split_at_mut(at.row_ptr[i + 1] - at.row_ptr[i]);
            rows.push(head);
            rest = tail;
        }
        let (at_ptr, at_blocks) = (&at.row_ptr, &at.blocks);
        rows.into_par_iter().enumerate().for_each(|(i, row)| {
            let s = -omega * inv_diag[i];
            row.iter_mut().for_each(|v| v.iter_mut().for_each(|x| *x *= s));
            let cols = &at_blocks[at_ptr[i]..at_ptr[i + 1]];
            let mut k = 0;
            for q in self.row_ptr[i]..self.row_ptr[i + 1] {
                while cols[k] < self.blocks[q] {
                    k += 1;
                }
                for c in 0..WIDTH {
                    row[k][c] += self.values[q][c];
                }
            }
        });
        at
    }

    /// Pᵀ (A P) for self = P and `ap` = A P: aggregates in parallel, each summing its fine
    /// rows in increasing order. A fine row's values on an aggregate times its A P row
    /// are a 6 × 6 outer product per block of A P.
    pub(super) fn galerkin(&self, ap: &BlockColumns) -> CsMat<f64> {
        let nb = self.num_blocks();
        // Pᵀ by aggregate: the fine rows touching each, in increasing order.
        let mut count = vec![0usize; nb + 1];
        for &b in &self.blocks {
            count[b + 1] += 1;
        }
        for b in 0..nb {
            count[b + 1] += count[b];
        }
        let mut fill = count.clone();
        let mut members = vec![(0usize, 0usize); self.blocks.len()];
        for i in 0..self.rows() {
            for q in self.row_ptr[i]..self.row_ptr[i + 1] {
                let b = self.blocks[q];
                members[fill[b]] = (i, q);
                fill[b] += 1;
            }
        }
        let chunk = (nb / (4 * rayon::current_num_threads().max(1))).max(PER_TASK / 8).max(1);
        let starts: Vec<usize> = (0..nb).step_by(chunk).collect();
        // Each part: the rows of its aggregates (lengths per row) and their columns and values.
        let parts: Vec<(Vec<usize>, Vec<usize>, Vec<f64>)> = starts
            .par_iter()
            .map(|&start| {
                let end = (start + chunk).min(nb);
                let mut acc = vec![[[0.0f64; WIDTH]; WIDTH]; nb];
                let mut seen = vec![false; nb];
                let mut touched = Vec::new();
                let (mut lengths, mut cols, mut vals) = (Vec::new(), Vec::new(), Vec::new());
                for g in start..end {
                    for &(i, q) in &members[count[g]..count[g + 1]] {
                        let pv = &self.values[q];
                        for r in ap.row_ptr[i]..ap.row_ptr[i + 1] {
                            let h = ap.blocks[r];
                            if !seen[h] {
                                seen[h] = true;
                                touched.push(h);
                            }
                            let (sum, av) = (&mut acc[h], &ap.values[r]);
                            for c in 0..WIDTH {
                                for d in 0..WIDTH {
                                    sum[c][d] += pv[c] * av[d];
                                }
                            }
                        }
                    }
                    touched.sort_unstable();
                    for c in 0..self.width(g) {
                        let first = cols.len();
                        for &h in &touched {
                            let w = self.width(h);
                            cols.extend(self.col_ptr[h]..self.col_ptr[h] + w);
                            vals.extend_from_slice(&acc[h][c][..w]);
                        }
                        lengths.push(cols.len() - first);
                    }
                    for &h in &touched {
                        seen[h] = false;
                        acc[h] = [[0.0; WIDTH]; WIDTH];
                    }
                    touched.clear();
                }
                (lengths, cols, vals)
            })
            .collect();
        let n = self.col_ptr[nb];
        let (indptr, indices, data) = super::join_rows(parts);
        CsMat::new((n, n), indptr, indices, data)
    }
}

#[cfg(test)]
mod tests {
    use super::super::{smoothed, spgemm, tentative, NearNullSpace};
    use super::*;
    use std::sync::Arc;
    use tetfem_assembly::{Assembler, DofMap, ReducedMatrix};
    use tetfem_material::{Lame, LinearElastic};
    use tetfem_mesh::{box_mesh, BoxSplit};

    /// The largest entry of |a − b| over the union of their patterns, and of |b|.
    fn difference(a: &CsMat<f64>, b: &CsMat<f64>) -> (f64, f64) {
        let mut dense = vec![0.0; a.rows() * a.cols()];
        for (v, (i, j)) in a.iter() {
            dense[i * a.cols() + j] += v;
        }
        for (v, (i, j)) in b.iter() {
            dense[i * a.cols() + j] -= v;
        }
        (dense.iter().fold(0.0f64, |m, v| m.max(v.abs())), b.data().iter().fold(0.0f64, |m, v| m.max(v.abs())))
    }

    /// The block products give the scalar products' P and PᵀAP to roundoff: for the
    /// tentative prolongators of the six rigid-body modes and of the three translations
    /// alone, and for one of uneven block widths (1 to 6 columns).
    #[test]
    fn block_products_are_the_scalar_products() {
        let mesh = box_mesh([6, 3, 3], 0.1, BoxSplit::Conforming).unwrap();
        let asm = Assembler::new(&mesh, Arc::new(LinearElastic::new(Lame::from_youngs_poisson(1e6, 0.3).unwrap())));
        let x0 = asm.rest_positions().to_vec();
        // x = 0 clamped, and the y DOFs of x = 0.1: nodes with two free DOFs.
        let fixed =
            (0..asm.num_dofs()).filter(|&d| x0[d - d % 3] < 1e-9 || (x0[d - d % 3] - 0.1).abs() < 1e-9 && d % 3 == 1);
        let dofs = DofMap::new(asm.num_dofs(), fixed.map(|d| (d, 0.0))).unwrap();
        let mut k = asm.new_stiffness();
        asm.stiffness(&x0, &mut k).unwrap();
        let a = ReducedMatrix::new(&k, &dofs).as_csmat().clone();
        let rigid = NearNullSpace::rigid_body(&x0, dofs.free_dofs());
        let translations = NearNullSpace {
            block_ptr: rigid.block_ptr.clone(),
            modes: rigid.modes.chunks(6).flat_map(|m| m[..3].to_vec()).collect(),
            count: 3,
        };
        // A prolongator of blocks 6, 2, 5, 1, 4, 3, 6, … columns wide: each fine row in one
        // block, every column of it nonzero.
        let mut col_ptr = vec![0];
        let blocks_wide = 12;
        for g in 0..blocks_wide {
            col_ptr.push(col_ptr[g] + [6, 2, 5, 1, 4, 3][g % 6]);
        }
        let mut uneven = sprs::TriMat::new((a.rows(), col_ptr[blocks_wide]));
        for i in 0..a.rows() {
            let g = i * blocks_wide / a.rows();
            for j in col_ptr[g]..col_ptr[g + 1] {
                uneven.add_triplet(i, j, 1.0 + ((i * 7 + j * 3) % 5) as f64 / 4.0);
            }
        }
        let uneven = (uneven.to_csr(), NearNullSpace { block_ptr: col_ptr, modes: Vec::new(), count: 6 });
        let cases = [rigid, translations].map(|nns| tentative(&a, &nns, 0.0).unwrap());
        for (t, next) in cases.into_iter().chain([uneven]) {
            let widths: Vec<usize> = next.block_ptr.windows(2).map(|w| w[1] - w[0]).collect();
            assert!(widths.iter().all(|&w| w <= WIDTH) && widths.len() > 1, "{widths:?}");
            let inv_diag: Vec<f64> = (0..a.rows()).map(|i| 1.0 / a.get(i, i).unwrap()).collect();
            let omega = 0.3;
            let scalar_p = smoothed(&t, spgemm(&a, &t), &inv_diag, omega);
            let scalar_ac = spgemm(&scalar_p.transpose_view().to_csr(), &spgemm(&a, &scalar_p));
            let tb = BlockColumns::from_csr(&t, &next.block_ptr);
            let pb = tb.smoothed(tb.times(&a), &inv_diag, omega);
            let ac = pb.galerkin(&pb.times(&a));
            for (name, got, want) in [("P", pb.to_csr(), scalar_p), ("PᵀAP", ac, scalar_ac)] {
                let (diff, scale) = difference(&got, &want);
                assert!(diff <= 1e-13 * scale, "blocks {widths:?}, {name}: {diff:e} of {scale:e}");
            }
        }
    }
}
