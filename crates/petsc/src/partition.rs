//! Splitting a mesh among processes: elements by METIS, nodes to the part most of their
//! elements belong to, and the distributed numbering in which each part's nodes are
//! contiguous (as PETSc's row ownership needs).

use tetfem_assembly::Assembler;

/// Why a mesh could not be partitioned.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum PartitionError {
    /// No parts asked for, or more parts than elements.
    #[error("cannot split {elements} elements into {parts} parts")]
    Parts {
        /// Parts asked for.
        parts: usize,
        /// Elements in the mesh.
        elements: usize,
    },
    /// The mesh is too large for METIS's 32-bit indices.
    #[error("the mesh is too large for METIS's 32-bit indices")]
    TooLarge,
    /// METIS failed.
    #[error("METIS_PartMeshDual returned status {status}")]
    Metis {
        /// METIS's status code.
        status: i32,
    },
}

/// The elements and nodes of one mesh divided into parts, one per process.
///
/// Every process computes the same partition from the same mesh (METIS is deterministic
/// for a fixed input and seed), so no process needs to be told it.
#[derive(Debug, Clone, PartialEq)]
pub struct Partition {
    element_part: Vec<u32>,
    node_owner: Vec<u32>,
    /// Nodes in the distributed order: part 0's by increasing index, then part 1's, ….
    order: Vec<u32>,
    /// Where each node is in `order`.
    position: Vec<u32>,
    /// Where each part starts in `order` (`parts + 1` entries).
    starts: Vec<usize>,
}

/// How even a partition is and how much it duplicates.
#[derive(Debug, Clone, PartialEq)]
pub struct PartitionStats {
    /// Elements of each part.
    pub elements: Vec<usize>,
    /// Elements of other parts each part also assembles, for its nodes' rows.
    pub ghost_elements: Vec<usize>,
    /// Nodes each part owns.
    pub nodes: Vec<usize>,
}

impl Partition {
    /// Splits `asm`'s elements into `parts` (METIS's k-way partition of the elements'
    /// face-adjacency graph); each node goes to the part of most of its elements (the
    /// lowest such part on ties).
    ///
    /// # Errors
    /// [`PartitionError`] for no parts or more parts than elements, or METIS's failure.
    pub fn new(asm: &Assembler, parts: usize) -> Result<Self, PartitionError> {
        let ne = asm.num_elements();
        if parts == 0 || parts > ne {
            return Err(PartitionError::Parts { parts, elements: ne });
        }
        let element_part = if parts == 1 { vec![0; ne] } else { metis_parts(asm.tets(), parts)? };
        let num_nodes = asm.num_nodes();
        // Node → elements, in increasing element order.
        let per = asm.nodes_per_element();
        let mut ptr = vec![0usize; num_nodes + 1];
        for e in 0..ne {
            for &v in asm.element_nodes(e) {
                ptr[v + 1] += 1;
            }
        }
        for v in 0..num_nodes {
            ptr[v + 1] += ptr[v];
        }
        let mut fill = ptr.clone();
        let mut parts_of = vec![0u32; ne * per];
        for e in 0..ne {
            for &v in asm.element_nodes(e) {
                parts_of[fill[v]] = element_part[e];
                fill[v] += 1;
            }
        }
        let node_owner: Vec<u32> = (0..num_nodes)
            .map(|v| {
                let around = &mut parts_of[ptr[v]..ptr[v + 1]];
                around.sort_unstable();
                let (mut best, mut best_count) = (0u32, 0usize);
                let mut i = 0;
                while i < around.len() {
                    let j = i + around[i..].iter().take_while(|&&p| p == around[i]).count();
                    if j - i > best_count {
                        (best, best_count) = (around[i], j - i);
                    }
                    i = j;
                }
                best
            })
            .collect();
        let mut starts = vec![0usize; parts + 1];
        for &p in &node_owner {
            starts[p as usize + 1] += 1;
        }
        for p in 0..parts {
            starts[p + 1] += starts[p];
        }
        let mut next = starts.clone();
        let mut order = vec![0u32; num_nodes];
        let mut position = vec![0u32; num_nodes];
        for (v, &p) in node_owner.iter().enumerate() {
            let at = next[p as usize];
            order[at] = v as u32;
            position[v] = at as u32;
            next[p as usize] += 1;
        }
        Ok(Partition { element_part, node_owner, order, position, starts })
    }

    /// Number of parts.
    pub fn parts(&self) -> usize {
        self.starts.len() - 1
    }

    /// The part of each element.
    pub fn element_parts(&self) -> &[u32] {
        &self.element_part
    }

    /// The part that owns node `node`.
    pub fn owner(&self, node: usize) -> usize {
        self.node_owner[node] as usize
    }

    /// The nodes `part` owns, by increasing index: distributed positions
    /// `range(part)`.
    pub fn owned_nodes(&self, part: usize) -> &[u32] {
        &self.order[self.starts[part]..self.starts[part + 1]]
    }

    /// The distributed positions of `part`'s nodes.
    pub fn range(&self, part: usize) -> std::ops::Range<usize> {
        self.starts[part]..self.starts[part + 1]
    }

    /// Node `node`'s position in the distributed numbering.
    pub fn position(&self, node: usize) -> usize {
        self.position[node] as usize
    }

    /// The node at distributed position `position`.
    pub fn node_at(&self, position: usize) -> usize {
        self.order[position] as usize
    }

    /// The elements `part` assembles, its own first: its elements, then the elements of
    /// other parts that touch a node it owns (ghosts), each group by increasing index;
    /// and how many are its own. With the ghosts, the part holds every element around
    /// each of its nodes, so its nodes' forces and stiffness rows are complete without
    /// any exchange.
    pub fn part_elements(&self, asm: &Assembler, part: usize) -> (Vec<usize>, usize) {
        let p = part as u32;
        let mut own = Vec::new();
        let mut ghosts = Vec::new();
        for e in 0..asm.num_elements() {
            if self.element_part[e] == p {
                own.push(e);
            } else if asm.element_nodes(e).iter().any(|&v| self.node_owner[v] == p) {
                ghosts.push(e);
            }
        }
        let counted = own.len();
        own.extend(ghosts);
        (own, counted)
    }

    /// Elements, ghosts and nodes per part.
    pub fn stats(&self, asm: &Assembler) -> PartitionStats {
        let parts = self.parts();
        let mut elements = vec![0; parts];
        let mut ghost_elements = vec![0; parts];
        let mut seen = Vec::with_capacity(parts);
        for e in 0..asm.num_elements() {
            let own = self.element_part[e];
            elements[own as usize] += 1;
            seen.clear();
            for &v in asm.element_nodes(e) {
                let o = self.node_owner[v];
                if o != own && !seen.contains(&o) {
                    seen.push(o);
                    ghost_elements[o as usize] += 1;
                }
            }
        }
        let nodes = (0..parts).map(|p| self.range(p).len()).collect();
        PartitionStats { elements, ghost_elements, nodes }
    }
}

/// METIS's k-way partition of the tets' dual graph (tets sharing a face).
fn metis_parts(tets: &[[usize; 4]], parts: usize) -> Result<Vec<u32>, PartitionError> {
    let too_large = |_| PartitionError::TooLarge;
    let mut ne = i32::try_from(tets.len()).map_err(too_large)?;
    let vertices = tets.iter().flatten().max().map_or(0, |&v| v + 1);
    let mut nn = i32::try_from(vertices).map_err(too_large)?;
    i32::try_from(4 * tets.len()).map_err(too_large)?;
    let mut eptr: Vec<i32> = (0..=tets.len()).map(|e| 4 * e as i32).collect();
    let mut eind: Vec<i32> = tets.iter().flatten().map(|&v| v as i32).collect();
    let mut ncommon = 3i32;
    let mut nparts = i32::try_from(parts).map_err(too_large)?;
    let mut options = [0i32; metis_sys::METIS_NOPTIONS as usize];
    // SAFETY: METIS_SetDefaultOptions writes exactly METIS_NOPTIONS entries.
    unsafe { metis_sys::METIS_SetDefaultOptions(options.as_mut_ptr()) };
    options[metis_sys::moptions_et_METIS_OPTION_NUMBERING as usize] = 0;
    // A fixed seed: every process must compute the same partition.
    options[metis_sys::moptions_et_METIS_OPTION_SEED as usize] = 1;
    let mut objval = 0i32;
    let mut epart = vec![0i32; tets.len()];
    let mut npart = vec![0i32; vertices];
    // SAFETY: eptr has ne + 1 entries and eind 4·ne vertex indices below nn; epart and
    // npart have ne and nn entries; the null weight and target pointers mean uniform ones.
    let status = unsafe {
        metis_sys::METIS_PartMeshDual(
            &mut ne,
            &mut nn,
            eptr.as_mut_ptr(),
            eind.as_mut_ptr(),
            std::ptr::null_mut(),
            std::ptr::null_mut(),
            &mut ncommon,
            &mut nparts,
            std::ptr::null_mut(),
            options.as_mut_ptr(),
            &mut objval,
            epart.as_mut_ptr(),
            npart.as_mut_ptr(),
        )
    };
    if status != metis_sys::rstatus_et_METIS_OK {
        return Err(PartitionError::Metis { status });
    }
    Ok(epart.into_iter().map(|p| p as u32).collect())
}
