//! Printing that survives its reader going away.
//!
//! Rust's runtime sets SIGPIPE to "ignore" before `main` (tetfem keeps that default), so
//! writing to a closed pipe (`tetfem check | head -1`, `tetfem run 2>&1 | head -1`) is an
//! EPIPE error instead of a silent kill halfway through writing results; `println!` and
//! `eprintln!` would turn that error into a panic. These writes drop it: progress and
//! messages are for a reader, and a reader who left wants nothing more, while the
//! computation and its files go on. A failure of standard output other than a closed pipe
//! (a full disk under `tetfem info x > file`) is remembered, and `main` reports it as an
//! error once the command is done.

use std::fmt;
use std::io::Write;
use std::sync::Mutex;

/// The first failure writing standard output that was not a closed pipe.
static STDOUT_ERROR: Mutex<Option<String>> = Mutex::new(None);

/// Writes to standard output; see the module docs for what happens to errors.
pub fn out(args: fmt::Arguments<'_>) {
    let result = std::io::stdout().lock().write_fmt(args);
    note_stdout(result);
}

/// Writes to standard error, ignoring every error: there is nowhere left to report one.
pub fn err(args: fmt::Arguments<'_>) {
    let _ = std::io::stderr().lock().write_fmt(args);
}

/// Flushes standard output, noting a failure as [`out`] does.
pub fn flush() {
    let result = std::io::stdout().lock().flush();
    note_stdout(result);
}

/// The first error writing standard output other than a closed pipe, if any.
pub fn stdout_error() -> Option<String> {
    STDOUT_ERROR.lock().unwrap_or_else(|e| e.into_inner()).clone()
}

fn note_stdout(result: std::io::Result<()>) {
    if let Err(e) = result {
        if e.kind() != std::io::ErrorKind::BrokenPipe {
            STDOUT_ERROR.lock().unwrap_or_else(|e| e.into_inner()).get_or_insert_with(|| e.to_string());
        }
    }
}

/// `println!` that survives a closed standard output (see [`out`]).
macro_rules! outln {
    ($($arg:tt)*) => {
        $crate::console::out(format_args!("{}\n", format_args!($($arg)*)))
    };
}

/// `eprintln!` that survives a closed standard error (see [`err`]).
macro_rules! errln {
    ($($arg:tt)*) => {
        $crate::console::err(format_args!("{}\n", format_args!($($arg)*)))
    };
}

pub(crate) use {errln, outln};
