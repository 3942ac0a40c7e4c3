//! The one error type of this crate.

use std::path::{Path, PathBuf};

/// Everything that can go wrong while writing or reading output.
///
/// Every variant that touches a file names that file, so a message such as
/// "cannot write /runs/a/frame_000012.csv: No space left on device" is enough to act on.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    /// An operating-system I/O error on `path`.
    #[error("{action} {path}: {source}")]
    Io {
        /// What we were doing ("cannot write", "cannot rename", …).
        action: &'static str,
        /// The file or directory involved.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// A file this crate reads back (an index, a frame, a PVD, a gauge file) is malformed.
    #[error("{path}:{line}: {message}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// 1-based line number (0 when the problem is not tied to a line).
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// The caller passed data that cannot be written (ragged columns, bad names, non-finite
    /// grid values, time going backwards, …).
    #[error("invalid output data: {0}")]
    Invalid(String),
    /// Resuming is impossible without losing frames: the index on disk lists fewer entries
    /// than the caller says were written before the checkpoint.
    #[error("{path}: cannot resume at entry {next}: only {found} entries are on disk (entries {found}..{next} are missing)")]
    Missing {
        /// The index file.
        path: PathBuf,
        /// The entry the caller wanted to continue at.
        next: u64,
        /// How many consecutive entries (from 0) were found.
        found: u64,
    },
    /// Drawing a plot failed (font, backend or encoding problem).
    #[error("cannot draw plot {path}: {message}")]
    Plot {
        /// The PNG being drawn.
        path: PathBuf,
        /// The backend's message.
        message: String,
    },
}

/// Result alias used throughout the crate.
pub type Result<T> = std::result::Result<T, OutputError>;

/// Builds a closure that wraps an `io::Error` with an action and a path.
pub(crate) fn io_err(
    action: &'static str,
    path: &Path,
) -> impl FnOnce(std::io::Error) -> OutputError {
    let path = path.to_path_buf();
    move |source| OutputError::Io {
        action,
        path,
        source,
    }
}
