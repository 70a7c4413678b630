//! What the processes of a distributed solve tell each other: one collective, the
//! all-gather, from which every sum and minimum is taken in rank order.

/// Communication among the processes of one solve.
///
/// Every process calls each method at the same point of the computation, with the same
/// `counts`: these are collectives, and a process that skips one stalls the others.
pub trait Exchange: Sync {
    /// This process's rank, from 0.
    fn rank(&self) -> usize;

    /// Number of processes.
    fn size(&self) -> usize;

    /// Every process's `local`, concatenated in rank order; `counts[r]` is the length
    /// process `r` gives (so `counts[self.rank()] == local.len()`).
    fn all_gather(&self, local: &[f64], counts: &[usize]) -> Vec<f64>;

    /// Sums `values` over the processes, entry by entry in rank order: the same bits on
    /// every process and in every run with the same number of processes.
    fn sum(&self, values: &mut [f64]) {
        let n = values.len();
        if n == 0 {
            return;
        }
        let all = self.all_gather(values, &vec![n; self.size()]);
        values.iter_mut().for_each(|v| *v = 0.0);
        for chunk in all.chunks_exact(n) {
            for (v, c) in values.iter_mut().zip(chunk) {
                *v += c;
            }
        }
    }
}

/// A solve on one process: every collective is the identity.
#[derive(Debug, Clone, Copy, Default)]
pub struct OneProcess;

impl Exchange for OneProcess {
    fn rank(&self) -> usize {
        0
    }

    fn size(&self) -> usize {
        1
    }

    fn all_gather(&self, local: &[f64], _counts: &[usize]) -> Vec<f64> {
        local.to_vec()
    }
}
