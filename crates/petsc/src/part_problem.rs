//! The part of a static problem one process assembles: its own elements and the ghosts
//! around its nodes, with every global quantity (residual, energy, smallest J) exchanged
//! so that Newton takes the same decisions on every process.

use crate::exchange::Exchange;
use crate::partition::Partition;
use tetfem_assembly::{Assembler, AssemblyError, DofMap, StiffnessMatrix};
use tetfem_solve::{residual_difference, FollowerLoad, Problem, SolveError, StaticLoads};

/// One process's part of a [`StaticProblem`](tetfem_solve::StaticProblem): the same
/// potential, residual and tangent, computed from the elements of one [`Partition`]
/// part and its ghosts.
///
/// - The residual is whole on every process: each computes its own nodes' entries (with
///   the ghosts they are complete, no sums across processes) and the entries are
///   all-gathered. So the residual, and every decision Newton takes from it, is the same
///   on every process.
/// - The tangent holds this process's rows only (the others are zero): a distributed
///   solver (`PetscSolver`, with the `backend` feature) inserts them where they belong.
/// - The energy sums each element once, over its part, and the parts' sums are added in
///   rank order; the smallest J is the minimum over parts.
/// - An element that fails on one process fails the call on every process.
///
/// Dead loads, prescribed displacements and follower loads are known to every process
/// in full (they cost a pass over the loaded faces, not the elements).
pub struct PartProblem<'a> {
    asm: Assembler,
    /// Global index of each of the part's elements.
    elements: Vec<usize>,
    partition: &'a Partition,
    exchange: &'a dyn Exchange,
    dofs: &'a DofMap,
    loads: StaticLoads<'a>,
    load_norm: f64,
    exact_followers: bool,
    /// Values each process gives to the residual's all-gather: its nodes' 3 DOFs and the
    /// error code.
    counts: Vec<usize>,
    scratch: Vec<f64>,
}

impl std::fmt::Debug for PartProblem<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PartProblem")
            .field("rank", &self.exchange.rank())
            .field("elements", &self.elements.len())
            .field("free", &self.dofs.num_free())
            .finish()
    }
}

/// Values of the error code appended to each exchange: kind, element, J.
const CODE: usize = 3;

impl<'a> PartProblem<'a> {
    /// This process's part (rank `exchange.rank()` of `partition`) of the problem of
    /// `full`'s elements with dead load `f_ext` and the fixes of `dofs`.
    ///
    /// # Errors
    /// [`SolveError::InvalidMatrix`] for sizes that differ or a partition of another
    /// size than the exchange; [`SolveError::NothingFree`]; the assembly's refusal of a
    /// formulation that cannot be split ([`Assembler::part`]).
    pub fn new(
        full: &Assembler,
        partition: &'a Partition,
        exchange: &'a dyn Exchange,
        dofs: &'a DofMap,
        f_ext: &'a [f64],
    ) -> Result<Self, SolveError> {
        let n = full.num_dofs();
        if dofs.num_dofs() != n || f_ext.len() != n || partition.parts() != exchange.size() {
            return Err(SolveError::InvalidMatrix {
                reason: format!(
                    "{n} DOFs in the mesh, {} in the DOF map, {} in the load; {} parts for {} processes",
                    dofs.num_dofs(),
                    f_ext.len(),
                    partition.parts(),
                    exchange.size()
                ),
            });
        }
        if dofs.num_free() == 0 {
            return Err(SolveError::NothingFree);
        }
        let (elements, counted) = partition.part_elements(full, exchange.rank());
        let asm = full.part(&elements, counted)?;
        let loads = StaticLoads::new(f_ext);
        let load_norm = loads.norm(dofs);
        let counts = (0..partition.parts()).map(|p| 3 * partition.range(p).len() + CODE).collect();
        Ok(PartProblem {
            asm,
            elements,
            partition,
            exchange,
            dofs,
            loads,
            load_norm,
            exact_followers: false,
            counts,
            scratch: vec![0.0; n],
        })
    }

    /// Adds a follower load (applied with the same load factor as the dead load).
    pub fn with_follower(mut self, load: &'a dyn FollowerLoad) -> Self {
        self.loads = self.loads.with_follower(load);
        self
    }

    /// The part's assembler (its elements are [`elements`](Self::elements)).
    pub fn assembler(&self) -> &Assembler {
        &self.asm
    }

    /// The global index of each of the part's elements: its own, then its ghosts.
    pub fn elements(&self) -> &[usize] {
        &self.elements
    }

    fn owns(&self, dof: usize) -> bool {
        self.partition.owner(dof / 3) == self.exchange.rank()
    }

    /// `error` with the global element index.
    fn globalize(&self, error: AssemblyError) -> AssemblyError {
        let global = |e: usize| self.elements.get(e).copied().unwrap_or(e);
        match error {
            AssemblyError::Inverted { element, j } => AssemblyError::Inverted { element: global(element), j },
            AssemblyError::Material { element, source } => AssemblyError::Material { element: global(element), source },
            AssemblyError::NonFiniteStress { element } => AssemblyError::NonFiniteStress { element: global(element) },
            other => other,
        }
    }

    /// The code of a local outcome: kind (0 none, 1 inverted, 2 other), element, J.
    fn code(outcome: &Result<(), AssemblyError>) -> [f64; CODE] {
        match outcome {
            Ok(()) => [0.0, 0.0, 0.0],
            Err(AssemblyError::Inverted { element, j }) => [1.0, *element as f64, *j],
            Err(AssemblyError::Material { element, .. } | AssemblyError::NonFiniteStress { element }) => {
                [2.0, *element as f64, f64::NAN]
            }
            Err(_) => [2.0, f64::NAN, f64::NAN],
        }
    }

    /// The outcome every process agrees on, from the codes of all (rank order): the
    /// first failing process's error (its own where it is that process).
    fn agree(
        &self,
        own: Result<(), AssemblyError>,
        codes: impl Iterator<Item = [f64; CODE]>,
    ) -> Result<(), AssemblyError> {
        for (rank, [kind, element, j]) in codes.enumerate() {
            if kind == 0.0 {
                continue;
            }
            if rank == self.exchange.rank() {
                return own;
            }
            return Err(if kind == 1.0 {
                AssemblyError::Inverted { element: element as usize, j }
            } else {
                AssemblyError::MaterialAssignment {
                    reason: if element.is_nan() {
                        format!("the assembly failed on process {rank}")
                    } else {
                        format!("element {element} failed on process {rank}")
                    },
                }
            });
        }
        Ok(())
    }

    /// A local outcome made collective with an exchange of its code alone.
    fn collective(&self, own: Result<(), AssemblyError>) -> Result<(), AssemblyError> {
        let own = own.map_err(|e| self.globalize(e));
        let all = self.exchange.all_gather(&Self::code(&own), &vec![CODE; self.exchange.size()]);
        let codes = all.chunks_exact(CODE).map(|c| [c[0], c[1], c[2]]);
        self.agree(own, codes)
    }

    /// Fills `out` (all DOFs) with the owners' entries of each process's `local`.
    fn gather_owned(
        &self,
        local: &[f64],
        own: Result<(), AssemblyError>,
        out: &mut [f64],
    ) -> Result<(), AssemblyError> {
        let own = own.map_err(|e| self.globalize(e));
        let rank = self.exchange.rank();
        let mine = self.partition.owned_nodes(rank);
        let mut send = Vec::with_capacity(3 * mine.len() + CODE);
        for &v in mine {
            send.extend_from_slice(&local[3 * v as usize..3 * v as usize + 3]);
        }
        send.extend_from_slice(&Self::code(&own));
        let all = self.exchange.all_gather(&send, &self.counts);
        let mut offset = 0;
        let mut codes = Vec::with_capacity(self.exchange.size());
        for p in 0..self.exchange.size() {
            let range = self.partition.range(p);
            for (k, position) in range.clone().enumerate() {
                let v = self.partition.node_at(position);
                out[3 * v..3 * v + 3].copy_from_slice(&all[offset + 3 * k..offset + 3 * k + 3]);
            }
            offset += 3 * range.len();
            codes.push([all[offset], all[offset + 1], all[offset + 2]]);
            offset += CODE;
        }
        self.agree(own, codes.into_iter())
    }
}

impl Problem for PartProblem<'_> {
    fn dofs(&self) -> &DofMap {
        self.dofs
    }

    fn rest_positions(&self) -> &[f64] {
        self.asm.rest_positions()
    }

    fn load_norm(&self) -> f64 {
        self.load_norm
    }

    fn potential(&mut self, x: &[f64], t: f64) -> (f64, f64) {
        let mut e = [0.0; 2];
        (e[0], e[1]) = self.asm.energy_and_roundoff_at(x, t);
        self.exchange.sum(&mut e);
        self.loads.potential((e[0], e[1]), x, self.asm.rest_positions(), t)
    }

    fn residual(&mut self, x: &[f64], t: f64, out: &mut [f64]) -> Result<(), AssemblyError> {
        let mut local = std::mem::take(&mut self.scratch);
        let own = self.asm.force_at(x, t, &mut local);
        self.loads.residual_from(x, t, &mut local);
        let result = self.gather_owned(&local, own, out);
        self.scratch = local;
        result
    }

    fn load_vector(&mut self, x: &[f64], out: &mut [f64]) -> Result<(), AssemblyError> {
        if !self.asm.interior_loads().is_empty() && self.asm.has_interior_dofs() {
            // Interior loads reach the nodes through the condensation, nonlinear in t.
            return residual_difference(self, x, out);
        }
        self.loads.load_vector(x, out);
        Ok(())
    }

    fn add_nonconservative(&mut self, x: &[f64], t: f64, out: &mut [f64]) -> bool {
        self.loads.add_nonconservative(x, t, out)
    }

    fn new_tangent(&self) -> StiffnessMatrix {
        self.asm.new_stiffness()
    }

    fn tangent(&mut self, x: &[f64], t: f64, k: &mut StiffnessMatrix) -> Result<(), AssemblyError> {
        let own = self.asm.stiffness_at(x, t, k);
        self.collective(own)?;
        for load in self.loads.followers() {
            // Only this process's rows: their couplings are within its elements.
            let mut triplets = Vec::new();
            for (r, c, v) in load.jacobian(x, t) {
                if self.exact_followers {
                    if self.owns(r) {
                        triplets.push((r, c, -v));
                    }
                } else {
                    if self.owns(r) {
                        triplets.push((r, c, -0.5 * v));
                    }
                    if self.owns(c) {
                        triplets.push((c, r, -0.5 * v));
                    }
                }
            }
            let own = k.add_triplets(&triplets, 1.0, false);
            self.collective(own)?;
        }
        let (partition, rank) = (self.partition, self.exchange.rank());
        k.keep_rows(|row| partition.owner(row / 3) == rank);
        Ok(())
    }

    fn set_nonsymmetric_tangent(&mut self, allowed: bool) {
        self.exact_followers = allowed;
    }

    fn is_linear(&self) -> bool {
        self.loads.followers().is_empty() && self.asm.is_linear()
    }

    fn min_jacobian(&self, x: &[f64]) -> (f64, usize) {
        let (j, e) = self.asm.min_jacobian(x);
        let e = self.elements.get(e).copied().unwrap_or(usize::MAX);
        let all = self.exchange.all_gather(&[j, e as f64], &vec![2; self.exchange.size()]);
        all.chunks_exact(2).map(|c| (c[0], c[1] as usize)).fold((f64::INFINITY, usize::MAX), |a, b| {
            if b.0 < a.0 || (b.0 == a.0 && b.1 < a.1) {
                b
            } else {
                a
            }
        })
    }

    fn sum_across_parts(&self, values: &mut [f64]) {
        self.exchange.sum(values);
    }
}
