use std::path::{Path, PathBuf};
use tetfem_mesh::MeshError;

/// Why a file could not be read or written.
///
/// Every variant names the file; parse errors also give the 1-based line (or, for binary
/// files, the byte offset) and what was expected there versus what was found, e.g.
/// `spot.1.ele line 17: expected 5 integers (index and 4 vertices), found 3`.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum IoError {
    /// The operating system failed to read or write the file.
    #[error("{}: {source}", .path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A text file does not follow its format.
    #[error("{} line {line}: expected {expected}, found {found}", .path.display())]
    Parse {
        /// The file.
        path: PathBuf,
        /// 1-based line number; one past the last line when the file ends early.
        line: usize,
        /// What the format requires there.
        expected: String,
        /// What the file has there.
        found: String,
    },
    /// A binary file does not follow its format.
    #[error("{} byte {offset}: expected {expected}, found {found}", .path.display())]
    Binary {
        /// The file.
        path: PathBuf,
        /// 0-based byte offset of the offending data.
        offset: u64,
        /// What the format requires there.
        expected: String,
        /// What the file has there.
        found: String,
    },
    /// The file is well formed but its elements do not make a valid mesh.
    ///
    /// Tet numbers inside `source` are 0-based positions in the element list; `line` and
    /// `element` locate that tet in the file when the error concerns a single tet.
    #[error("{}: {source}", mesh_location(.path, *.line, *.element))]
    Mesh {
        /// The element file.
        path: PathBuf,
        /// 1-based line of the offending element, if the error concerns one element.
        line: Option<usize>,
        /// The element's number as written in the file, if known.
        element: Option<usize>,
        /// What is wrong with the mesh.
        source: MeshError,
    },
    /// Another process holds the lock on an output folder (see
    /// [`OutputSet`](crate::OutputSet)).
    #[error(
        "{}: another tetfem ({}) is writing its results into this folder; wait for it to finish or choose \
         another output folder (lock file {})",
        .dir.display(),
        match .pid { Some(pid) => format!("process {pid}"), None => "its pid not yet written".to_string() },
        .dir.join(crate::LOCK_FILE).display()
    )]
    Locked {
        /// The output folder.
        dir: PathBuf,
        /// The holder's process id, as it wrote it into the lock file.
        pid: Option<u32>,
    },
}

impl IoError {
    pub(crate) fn io(path: &Path, source: std::io::Error) -> Self {
        IoError::Io { path: path.to_path_buf(), source }
    }

    pub(crate) fn parse(path: &Path, line: usize, expected: impl Into<String>, found: impl Into<String>) -> Self {
        IoError::Parse { path: path.to_path_buf(), line, expected: expected.into(), found: found.into() }
    }
}

fn mesh_location(path: &Path, line: Option<usize>, element: Option<usize>) -> String {
    match (line, element) {
        (Some(l), Some(e)) => format!("{} line {l} (element {e})", path.display()),
        (Some(l), None) => format!("{} line {l}", path.display()),
        (None, Some(e)) => format!("{} (element {e})", path.display()),
        (None, None) => path.display().to_string(),
    }
}
