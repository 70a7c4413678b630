//! What a run tells its user: progress, the Newton table, memory.

use crate::console::errln;
use indicatif::{ProgressBar, ProgressStyle};
use std::time::{Duration, Instant};
use tetfem_solve::IterationLog;

/// A spinner naming the current stage, silent with `--quiet` or when stderr is not a
/// terminal (indicatif hides itself there).
pub struct Progress {
    bar: ProgressBar,
    quiet: bool,
}

impl Progress {
    pub fn new(quiet: bool) -> Self {
        let bar = if quiet { ProgressBar::hidden() } else { ProgressBar::new_spinner() };
        bar.set_style(ProgressStyle::with_template("{spinner} [{elapsed_precise}] {msg}").expect("valid template"));
        bar.enable_steady_tick(Duration::from_millis(120));
        Progress { bar, quiet }
    }

    /// Starts a stage and returns a timer for it.
    pub fn stage(&self, what: &str) -> Instant {
        self.bar.set_message(what.to_string());
        Instant::now()
    }

    /// Prints a line above the spinner (nothing when quiet).
    pub fn println(&self, line: impl AsRef<str>) {
        if self.quiet {
            return;
        }
        // indicatif drops lines when stderr is not a terminal; logs still want them. Both
        // paths survive a closed stderr (indicatif ignores its write errors).
        if self.bar.is_hidden() {
            errln!("{}", line.as_ref());
        } else {
            self.bar.println(line.as_ref());
        }
    }

    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}

/// The Newton log as a table a person can read.
pub fn newton_table(log: &[IterationLog]) -> String {
    let mut out =
        String::from(" step  iter   residual [N]   relative   energy [J]        line step   min J     what happened\n");
    for it in log {
        out.push_str(&format!(
            "{:>5} {:>5}   {:>12.4e}   {:>9.2e}   {:>15.8e}   {:>9.3e}   {:>7.4}   {}\n",
            it.load_step,
            it.iteration,
            it.residual,
            it.relative_residual,
            it.energy,
            it.step,
            it.min_j,
            it.note_text()
        ));
    }
    out
}

/// Peak resident memory of this process in bytes (Linux `VmHWM`), if known.
pub fn peak_memory_bytes() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// |v| of each 3-vector of a flat array (`3·i + c`).
pub fn magnitudes(v: &[f64]) -> Vec<f64> {
    v.chunks(3).map(|d| (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()).collect()
}

/// The first index of the largest of non-negative values, and the value ((0, 0) if empty).
pub fn argmax(values: &[f64]) -> (usize, f64) {
    values.iter().copied().enumerate().fold((0, 0.0), |best, (i, m)| if m > best.1 { (i, m) } else { best })
}

/// One Newton iterate as written to JSON: the solver's log entry and its notes in words.
#[derive(Debug, serde::Serialize)]
pub struct LogEntry<'a> {
    #[serde(flatten)]
    log: &'a IterationLog,
    note: String,
}

/// The Newton log as written to JSON.
pub fn log_entries(log: &[IterationLog]) -> Vec<LogEntry<'_>> {
    log.iter().map(|log| LogEntry { log, note: log.note_text() }).collect()
}
