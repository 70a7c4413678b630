//! The block sparsity pattern of a nodal vector field, the element colouring, and the
//! fixed-order sums of element contributions into it.

use rayon::prelude::*;
use std::marker::PhantomData;

/// Values zeroed per task before an assembly.
const ZERO_CHUNK: usize = 1 << 16;

/// Node-to-node adjacency of a mesh, with each element's position in it.
///
/// Every node couples to itself and to every node it shares an element with; the DOF
/// pattern is this adjacency with each entry a dense 3×3 block. Element-agnostic: built
/// from any connectivity with `N` nodes per element.
#[derive(Debug, Clone)]
pub(crate) struct BlockPattern<const N: usize> {
    /// CSR offsets of the node adjacency, `num_nodes + 1` entries.
    pub node_ptr: Vec<usize>,
    /// Sorted neighbour lists.
    pub node_adj: Vec<u32>,
    /// For element `e`, local nodes `a`, `b`: position of node `b` in the adjacency list of
    /// node `a` (relative to `node_ptr[a]`), at `e·N² + a·N + b`.
    pub block_pos: Vec<u32>,
    /// Elements incident to each node, in increasing element order, as `(element, local)`;
    /// CSR offsets in `inc_ptr`.
    pub inc_ptr: Vec<usize>,
    /// See `inc_ptr`.
    pub incidence: Vec<(u32, u8)>,
    /// Elements grouped so that no two of a group share a node.
    pub colouring: Colouring,
}

impl<const N: usize> BlockPattern<N> {
    pub fn new(num_nodes: usize, elements: &[[usize; N]]) -> Self {
        Self::with_extra_neighbours(num_nodes, elements, |_, _| {})
    }

    /// As [`new`](Self::new), with more couplings than the elements make: `extra(v, out)`
    /// pushes further neighbours of node `v` (the relation must be symmetric), as a
    /// formulation whose energy couples nodes across patches of elements needs.
    pub fn with_extra_neighbours(
        num_nodes: usize,
        elements: &[[usize; N]],
        extra: impl Fn(usize, &mut Vec<u32>) + Sync,
    ) -> Self {
        let (inc_ptr, incidence) = incidence(num_nodes, elements);
        let (node_ptr, node_adj) = adjacency(num_nodes, elements, &inc_ptr, &incidence, extra);
        let block_pos = block_positions(&node_ptr, &node_adj, elements);
        let colouring = Colouring::greedy(elements, &inc_ptr, &incidence);
        debug_assert!(colouring.is_valid(elements), "two elements of one colour share a node");
        BlockPattern { node_ptr, node_adj, block_pos, inc_ptr, incidence, colouring }
    }

    pub fn num_nodes(&self) -> usize {
        self.node_ptr.len() - 1
    }

    /// CSR structure of the 3×3-block DOF matrix: `(indptr, indices)`; nodes in parallel.
    pub fn dof_structure(&self) -> (Vec<usize>, Vec<usize>) {
        /// Nodes per parallel task.
        const NODES: usize = 1024;
        let n = self.num_nodes();
        let mut indptr = Vec::with_capacity(3 * n + 1);
        indptr.push(0);
        for v in 0..n {
            let len = 3 * (self.node_ptr[v + 1] - self.node_ptr[v]);
            for _ in 0..3 {
                indptr.push(indptr[indptr.len() - 1] + len);
            }
        }
        let mut indices = vec![0usize; 9 * self.node_adj.len()];
        let firsts: Vec<usize> = (0..n).step_by(NODES).collect();
        let starts: Vec<usize> = firsts.iter().map(|&f| 9 * self.node_ptr[f]).collect();
        let tasks: Vec<_> =
            firsts.iter().map(|&f| f..(f + NODES).min(n)).zip(split_at_starts(&mut indices, &starts)).collect();
        tasks.into_par_iter().for_each(|(nodes, out)| {
            let mut at = 0;
            for v in nodes {
                let row = &self.node_adj[self.node_ptr[v]..self.node_ptr[v + 1]];
                for _ in 0..3 {
                    for &w in row {
                        out[at..at + 3].copy_from_slice(&[3 * w as usize, 3 * w as usize + 1, 3 * w as usize + 2]);
                        at += 3;
                    }
                }
            }
        });
        (indptr, indices)
    }

    /// Refills the CSR `values` (structure from [`dof_structure`](Self::dof_structure))
    /// with the sum of the element matrices that `kernel(e, out)` writes (`(3N)²` values,
    /// row-major) for every element of `elements`.
    ///
    /// Returns the lowest-index element whose kernel failed, with its error; `values` are
    /// then zero.
    pub fn assemble_matrix<E: Send>(
        &self,
        elements: &[[usize; N]],
        values: &mut [f64],
        kernel: impl Fn(usize, &mut [f64]) -> Result<(), E> + Sync,
    ) -> Result<(), (usize, E)> {
        self.colouring.assemble(9 * N * N, values, false, kernel, |e, ke, out| {
            add_element_matrix(&self.node_ptr, &elements[e], &self.block_pos[e * N * N..][..N * N], ke, out)
        })
    }

    /// Refills `out` (3 values per node) with the sum of the element vectors that
    /// `kernel(e, out)` writes (`3N` values, node-major) for every element of `elements`.
    ///
    /// Returns the lowest-index element whose kernel failed, with its error; `out` is then
    /// zero.
    pub fn assemble_vector<E: Send>(
        &self,
        elements: &[[usize; N]],
        out: &mut [f64],
        kernel: impl Fn(usize, &mut [f64]) -> Result<(), E> + Sync,
    ) -> Result<(), (usize, E)> {
        self.colouring.assemble(3 * N, out, false, kernel, |e, fe, out| {
            for (a, &v) in elements[e].iter().enumerate() {
                for k in 0..3 {
                    // SAFETY: the entry is a component of node `v`, a node of `e`.
                    unsafe { out.add(3 * v + k, fe[3 * a + k]) };
                }
            }
        })
    }

    /// Sums element vectors (`3N` values each) into a nodal vector, in fixed order.
    pub fn gather_vector(&self, element_vectors: &[f64], out: &mut [f64]) {
        let m = 3 * N;
        out.par_chunks_mut(3).enumerate().for_each(|(v, dst)| {
            dst.fill(0.0);
            for &(e, a) in &self.incidence[self.inc_ptr[v]..self.inc_ptr[v + 1]] {
                let src = &element_vectors[e as usize * m + 3 * a as usize..][..3];
                for k in 0..3 {
                    dst[k] += src[k];
                }
            }
        });
    }
}

/// Elements incident to each node in increasing element order, as `(element, local)`,
/// with their CSR offsets.
fn incidence<const N: usize>(num_nodes: usize, elements: &[[usize; N]]) -> (Vec<usize>, Vec<(u32, u8)>) {
    let mut inc_ptr = vec![0usize; num_nodes + 1];
    for el in elements {
        for &v in el {
            inc_ptr[v + 1] += 1;
        }
    }
    for v in 0..num_nodes {
        inc_ptr[v + 1] += inc_ptr[v];
    }
    let mut fill = inc_ptr.clone();
    let mut incidence = vec![(0u32, 0u8); inc_ptr[num_nodes]];
    for (e, el) in elements.iter().enumerate() {
        for (a, &v) in el.iter().enumerate() {
            incidence[fill[v]] = (e as u32, a as u8);
            fill[v] += 1;
        }
    }
    (inc_ptr, incidence)
}

/// `values` split into consecutive parts beginning at `starts` (increasing, the first 0),
/// the last part running to the end, and parts past the end empty: each parallel task's
/// range of an array it fills.
pub(crate) fn split_at_starts<'a, T>(mut values: &'a mut [T], starts: &[usize]) -> Vec<&'a mut [T]> {
    let mut parts = Vec::with_capacity(starts.len());
    let mut at = values.len();
    // From the last part back, so each split is at an offset into what is left.
    for &start in starts.iter().rev() {
        let (head, tail) = std::mem::take(&mut values).split_at_mut(start.min(at));
        parts.push(tail);
        values = head;
        at = start.min(at);
    }
    parts.reverse();
    parts
}

/// Each node's neighbours (itself, the nodes of its elements, and those `extra` adds),
/// sorted, as CSR `(node_ptr, node_adj)`; nodes in parallel tasks, each listing its
/// nodes' neighbours in one buffer (no allocation per node).
fn adjacency<const N: usize>(
    num_nodes: usize,
    elements: &[[usize; N]],
    inc_ptr: &[usize],
    incidence: &[(u32, u8)],
    extra: impl Fn(usize, &mut Vec<u32>) + Sync,
) -> (Vec<usize>, Vec<u32>) {
    /// Nodes per parallel task.
    const NODES: usize = 1024;
    let parts: Vec<(Vec<usize>, Vec<u32>)> = (0..num_nodes.div_ceil(NODES))
        .into_par_iter()
        .map(|task| {
            let nodes = task * NODES..((task + 1) * NODES).min(num_nodes);
            let (mut lengths, mut adj) = (Vec::with_capacity(nodes.len()), Vec::new());
            let mut nbrs: Vec<u32> = Vec::new();
            for v in nodes {
                nbrs.clear();
                nbrs.push(v as u32);
                for &(e, _) in &incidence[inc_ptr[v]..inc_ptr[v + 1]] {
                    nbrs.extend(elements[e as usize].iter().map(|&w| w as u32));
                }
                extra(v, &mut nbrs);
                nbrs.sort_unstable();
                nbrs.dedup();
                lengths.push(nbrs.len());
                adj.extend_from_slice(&nbrs);
            }
            (lengths, adj)
        })
        .collect();
    let mut node_ptr = Vec::with_capacity(num_nodes + 1);
    node_ptr.push(0);
    for len in parts.iter().flat_map(|(lengths, _)| lengths) {
        node_ptr.push(node_ptr[node_ptr.len() - 1] + len);
    }
    let node_adj = parts.into_iter().flat_map(|(_, adj)| adj).collect();
    (node_ptr, node_adj)
}

/// For each element and pair of its local nodes `a`, `b`: the position of node `b` in the
/// adjacency row of node `a`, at `e·N² + a·N + b`.
///
/// # Panics
/// If a pair is not coupled in the adjacency.
fn block_positions<const N: usize>(node_ptr: &[usize], node_adj: &[u32], elements: &[[usize; N]]) -> Vec<u32> {
    let mut block_pos = vec![0u32; elements.len() * N * N];
    block_pos.par_chunks_mut(N * N).zip(elements.par_iter()).for_each(|(pos, el)| {
        for a in 0..N {
            let row = &node_adj[node_ptr[el[a]]..node_ptr[el[a] + 1]];
            for b in 0..N {
                pos[a * N + b] = row.binary_search(&(el[b] as u32)).expect("coupling is in the pattern") as u32;
            }
        }
    });
    block_pos
}

/// Adds the element matrix `ke` (`(3N)²` values, row-major) of the element with nodes `el`
/// and positions `block_pos` (N² of them) into the CSR values of a pattern with offsets
/// `node_ptr`.
fn add_element_matrix<const N: usize>(
    node_ptr: &[usize],
    el: &[usize; N],
    block_pos: &[u32],
    ke: &[f64],
    out: &Disjoint<'_>,
) {
    let m = 3 * N;
    for a in 0..N {
        let v = el[a];
        let rows = 9 * node_ptr[v];
        let width = 3 * (node_ptr[v + 1] - node_ptr[v]);
        for b in 0..N {
            let col = rows + 3 * block_pos[a * N + b] as usize;
            for i in 0..3 {
                let src = &ke[(3 * a + i) * m + 3 * b..][..3];
                for k in 0..3 {
                    // SAFETY: the entry lies in the rows of node `v`, a node of the element
                    // being added (the caller's colouring keeps them to one thread).
                    unsafe { out.add(col + i * width + k, src[k]) };
                }
            }
        }
    }
}

/// Elements beyond a pattern's own whose couplings the pattern already holds (the
/// face-smoothing domains of the averaged nodal volume tet, whose node pairs lie in the
/// two-ring the vertex volumes make): their positions in the pattern and a colouring of
/// their own, to add their contributions after the pattern's elements.
#[derive(Debug, Clone)]
pub(crate) struct ExtraElements<const N: usize> {
    /// Connectivity.
    pub elements: Vec<[usize; N]>,
    /// As [`BlockPattern::block_pos`], for these elements.
    block_pos: Vec<u32>,
    /// No two elements of a colour share a node.
    colouring: Colouring,
}

impl<const N: usize> ExtraElements<N> {
    /// Positions of `elements` in `pattern`.
    ///
    /// # Panics
    /// If a pair of nodes of an element is not coupled in `pattern`.
    pub fn new<const M: usize>(pattern: &BlockPattern<M>, elements: Vec<[usize; N]>) -> Self {
        let (inc_ptr, incidence) = incidence(pattern.num_nodes(), &elements);
        let block_pos = block_positions(&pattern.node_ptr, &pattern.node_adj, &elements);
        let colouring = Colouring::greedy(&elements, &inc_ptr, &incidence);
        debug_assert!(colouring.is_valid(&elements), "two elements of one colour share a node");
        ExtraElements { elements, block_pos, colouring }
    }

    /// Adds to the CSR `values` of `pattern` the element matrices `kernel(e, out)` writes
    /// (`(3N)²` values, row-major), colour by colour as
    /// [`BlockPattern::assemble_matrix`]. Returns the lowest-index failing element with
    /// its error; `values` are then zero.
    pub fn add_matrix<E: Send, const M: usize>(
        &self,
        pattern: &BlockPattern<M>,
        values: &mut [f64],
        kernel: impl Fn(usize, &mut [f64]) -> Result<(), E> + Sync,
    ) -> Result<(), (usize, E)> {
        self.colouring.assemble(9 * N * N, values, true, kernel, |e, ke, out| {
            add_element_matrix(&pattern.node_ptr, &self.elements[e], &self.block_pos[e * N * N..][..N * N], ke, out)
        })
    }

    /// Adds to `out` (3 values per node) the element vectors `kernel(e, out)` writes (`3N`
    /// values, node-major). Returns the lowest-index failing element with its error; `out`
    /// is then zero.
    pub fn add_vector<E: Send>(
        &self,
        out: &mut [f64],
        kernel: impl Fn(usize, &mut [f64]) -> Result<(), E> + Sync,
    ) -> Result<(), (usize, E)> {
        self.colouring.assemble(3 * N, out, true, kernel, |e, fe, out| {
            for (a, &v) in self.elements[e].iter().enumerate() {
                for k in 0..3 {
                    // SAFETY: the entry is a component of node `v`, a node of `e`.
                    unsafe { out.add(3 * v + k, fe[3 * a + k]) };
                }
            }
        })
    }
}

/// Consecutive elements coloured together as one group, run in order by one task.
const GROUP: usize = 32;

/// A partition of the elements into colours, no two elements of one colour sharing a node.
///
/// Elements of one colour touch disjoint rows of the matrix and disjoint entries of nodal
/// vectors, so they can add their contributions in parallel, straight into the result;
/// colours run one after the other in a fixed order. Each entry is then a sum over its
/// elements in colour order (and within a colour there is only one), whatever the number
/// of threads, without storing the element matrices.
///
/// The unit coloured is a group of `GROUP` consecutive elements, which one task runs in
/// increasing order: neighbouring elements of a mesh mostly have close indices, so a group
/// touches few nodes and stays in cache, and groups need fewer colours (fewer joins) than
/// single elements.
#[derive(Debug, Clone)]
pub(crate) struct Colouring {
    /// Groups colour by colour, each colour in increasing order.
    groups: Vec<u32>,
    /// Colour `c` is `groups[ptr[c]..ptr[c + 1]]`.
    ptr: Vec<usize>,
    /// Number of elements.
    num_elements: usize,
}

impl Colouring {
    /// Greedy colouring in increasing group order: each group takes the lowest colour that
    /// no group sharing a node with it has taken yet.
    fn greedy<const N: usize>(elements: &[[usize; N]], inc_ptr: &[usize], incidence: &[(u32, u8)]) -> Self {
        let num_groups = elements.len().div_ceil(GROUP);
        let mut colour_of = vec![u32::MAX; num_groups];
        // `taken[c] == g` marks colour `c` as used by a neighbour of group `g`.
        let mut taken: Vec<u32> = Vec::new();
        for g in 0..num_groups {
            let stamp = g as u32;
            for el in &elements[g * GROUP..((g + 1) * GROUP).min(elements.len())] {
                for &v in el {
                    for &(other, _) in &incidence[inc_ptr[v]..inc_ptr[v + 1]] {
                        let c = colour_of[other as usize / GROUP];
                        if c != u32::MAX {
                            taken[c as usize] = stamp;
                        }
                    }
                }
            }
            let c = taken.iter().position(|&t| t != stamp).unwrap_or(taken.len());
            if c == taken.len() {
                taken.push(u32::MAX);
            }
            colour_of[g] = c as u32;
        }
        let mut ptr = vec![0usize; taken.len() + 1];
        for &c in &colour_of {
            ptr[c as usize + 1] += 1;
        }
        for c in 0..taken.len() {
            ptr[c + 1] += ptr[c];
        }
        let mut fill = ptr.clone();
        let mut groups = vec![0u32; num_groups];
        for (g, &c) in colour_of.iter().enumerate() {
            groups[fill[c as usize]] = g as u32;
            fill[c as usize] += 1;
        }
        Colouring { groups, ptr, num_elements: elements.len() }
    }

    /// Number of colours.
    pub fn num_colours(&self) -> usize {
        self.ptr.len() - 1
    }

    /// The groups of colour `c`, in increasing order.
    pub fn colour(&self, c: usize) -> &[u32] {
        &self.groups[self.ptr[c]..self.ptr[c + 1]]
    }

    /// The elements of group `g`.
    fn group(&self, g: u32) -> std::ops::Range<usize> {
        let start = g as usize * GROUP;
        start.min(self.num_elements)..(start + GROUP).min(self.num_elements)
    }

    /// Whether every group has exactly one colour and no two groups of a colour share a
    /// node.
    pub fn is_valid<const N: usize>(&self, elements: &[[usize; N]]) -> bool {
        let num_groups = elements.len().div_ceil(GROUP);
        if self.num_elements != elements.len() {
            return false;
        }
        let num_nodes = elements.iter().flatten().max().map_or(0, |&v| v + 1);
        let mut seen = vec![false; num_groups];
        // `owner[v] == (c, g)`: node `v` is used by group `g` of colour `c`.
        let mut owner = vec![(usize::MAX, u32::MAX); num_nodes];
        for c in 0..self.num_colours() {
            for &g in self.colour(c) {
                if g as usize >= num_groups || std::mem::replace(&mut seen[g as usize], true) {
                    return false;
                }
                for v in self.group(g).flat_map(|e| elements[e]) {
                    let (oc, og) = std::mem::replace(&mut owner[v], (c, g));
                    if oc == c && og != g {
                        return false;
                    }
                }
            }
        }
        seen.iter().all(|&s| s)
    }

    /// Zeroes `out` (unless it is to `accumulate` onto what it holds), then runs
    /// `kernel(e, scratch)` into `width` scratch values for every element and `add(e,
    /// scratch, out)` to sum them in, colour by colour, the groups of a colour in parallel.
    /// `add` must write only to entries that belong to nodes of `e`.
    ///
    /// Every element runs, so the error reported is the lowest-index failure whatever the
    /// schedule; `out` is zeroed on failure.
    fn assemble<E: Send>(
        &self,
        width: usize,
        out: &mut [f64],
        accumulate: bool,
        kernel: impl Fn(usize, &mut [f64]) -> Result<(), E> + Sync,
        add: impl Fn(usize, &[f64], &Disjoint<'_>) + Sync,
    ) -> Result<(), (usize, E)> {
        if !accumulate {
            out.par_chunks_mut(ZERO_CHUNK).for_each(|c| c.fill(0.0));
        }
        let target = Disjoint::new(out);
        let mut first_bad: Option<(usize, E)> = None;
        for c in 0..self.num_colours() {
            let bad = self
                .colour(c)
                .par_iter()
                .map_init(
                    || vec![0.0; width],
                    |scratch, &g| {
                        let mut bad = None;
                        for e in self.group(g) {
                            match kernel(e, scratch) {
                                Ok(()) => add(e, scratch, &target),
                                Err(err) => {
                                    bad = bad.or(Some((e, err)));
                                }
                            }
                        }
                        bad
                    },
                )
                .flatten()
                .min_by_key(|(e, _)| *e);
            first_bad = match (first_bad, bad) {
                (Some(a), Some(b)) => Some(if b.0 < a.0 { b } else { a }),
                (a, b) => a.or(b),
            };
        }
        match first_bad {
            Some(bad) => {
                out.par_chunks_mut(ZERO_CHUNK).for_each(|c| c.fill(0.0));
                Err(bad)
            }
            None => Ok(()),
        }
    }
}

/// An output that the elements of one colour add into concurrently.
///
/// Concurrent additions are sound only because of the colouring invariant: the elements of
/// a colour share no node, each element adds only into entries of its own nodes (matrix
/// rows or vector components of those nodes), and colours run one after the other, the
/// parallel iterator of one colour completing before the next starts. So no entry is
/// touched by two threads at once.
struct Disjoint<'a> {
    ptr: *mut f64,
    len: usize,
    _values: PhantomData<&'a mut [f64]>,
}

// SAFETY: see the type's documentation; all access goes through `add`, whose callers
// uphold the colouring invariant.
unsafe impl Sync for Disjoint<'_> {}

impl<'a> Disjoint<'a> {
    fn new(values: &'a mut [f64]) -> Self {
        Disjoint { ptr: values.as_mut_ptr(), len: values.len(), _values: PhantomData }
    }

    /// `values[i] += v`.
    ///
    /// # Safety
    /// No other thread may access `values[i]` during the call: `i` must belong to a node
    /// of the element being added, within the colouring of [`Colouring::assemble`].
    #[inline]
    unsafe fn add(&self, i: usize, v: f64) {
        assert!(i < self.len, "entry {i} outside the {} values", self.len);
        // SAFETY: in bounds (checked above), and exclusive by the caller's contract.
        unsafe { *self.ptr.add(i) += v };
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tetfem_mesh::{box_mesh, BoxSplit, QuadraticNodes};

    fn check<const N: usize>(num_nodes: usize, elements: &[[usize; N]]) -> usize {
        let pattern = BlockPattern::new(num_nodes, elements);
        let colouring = &pattern.colouring;
        assert!(colouring.is_valid(elements), "{N}-node colouring shares a node within a colour");
        for c in 0..colouring.num_colours() {
            assert!(!colouring.colour(c).is_empty(), "colour {c} is empty");
            assert!(colouring.colour(c).windows(2).all(|w| w[0] < w[1]), "colour {c} out of order");
        }
        // All groups in one colour put neighbours together, which must be caught.
        let mut merged = colouring.clone();
        merged.ptr = vec![0, merged.groups.len()];
        assert!(!merged.is_valid(elements));
        let mut missing = colouring.clone();
        missing.groups.pop();
        *missing.ptr.last_mut().unwrap() -= 1;
        assert!(!missing.is_valid(elements));
        colouring.num_colours()
    }

    #[test]
    fn colourings_of_4_and_10_node_tets_are_valid() {
        let mesh = box_mesh([9, 6, 5], 0.05, BoxSplit::Conforming).unwrap();
        let linear = check(mesh.num_vertices(), mesh.tets());
        let nodes = QuadraticNodes::new(&mesh);
        let quadratic = check(nodes.num_nodes(), nodes.elements());
        // Edge nodes add no conflicts: two tets sharing an edge node share its corners.
        assert_eq!(linear, quadratic);
        // The groups around one node all need their own colour; greedy needs at most one
        // more than the groups a group conflicts with.
        let max_degree = (0..mesh.num_vertices())
            .map(|v| {
                let mut groups: Vec<usize> =
                    (0..mesh.num_tets()).filter(|&e| mesh.tets()[e].contains(&v)).map(|e| e / GROUP).collect();
                groups.dedup();
                groups.len()
            })
            .max()
            .unwrap();
        assert!(linear >= max_degree && linear <= 4 * max_degree, "{linear} colours, degree {max_degree}");
    }
}
