//! The error type of the job store.

use std::io;
use std::path::PathBuf;

use crate::manifest::JobState;

/// Exit code for bad input (`EX_DATAERR`, sysexits.h).
pub const EX_DATAERR: i32 = 65;
/// Exit code for an I/O failure (`EX_IOERR`, sysexits.h).
pub const EX_IOERR: i32 = 74;
/// Exit code of a worker that checkpointed and wants to be resumed (`EX_TEMPFAIL`).
pub const EX_TEMPFAIL: i32 = 75;
/// Exit code of a worker that stopped on a numerical failure (`EX_SOFTWARE`).
pub const EX_SOFTWARE: i32 = 70;

/// Everything that can go wrong in the job store. Every variant names the file or job it is
/// about, so a message can be shown to a user as it is.
#[derive(Debug, thiserror::Error)]
pub enum JobsError {
    /// An operating-system I/O error on a path (read-only store, disk full, permissions ...).
    #[error("cannot {op} {}: {source}{hint}", path.display(), hint = io_hint(source))]
    Io {
        /// What was being done ("read", "write", "create directory", "lock" ...).
        op: &'static str,
        /// The file or directory.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: io::Error,
    },
    /// A manifest that is not valid JSON or not a valid manifest (e.g. edited by hand).
    #[error("damaged manifest {}: {message} at line {line}, column {column}", path.display())]
    Damaged {
        /// The manifest file.
        path: PathBuf,
        /// Line of the error (1-based, 0 when unknown).
        line: usize,
        /// Column of the error (1-based, 0 when unknown).
        column: usize,
        /// The parser's message.
        message: String,
    },
    /// A manifest written by a newer Spate.
    #[error(
        "manifest {} has schema version {found}, this spate understands up to {supported}: upgrade spate",
        path.display()
    )]
    NewerSchema {
        /// The manifest file.
        path: PathBuf,
        /// Version found in the file.
        found: u32,
        /// Newest version this build understands.
        supported: u32,
    },
    /// No job of that id in the store.
    #[error("unknown job id '{id}' (no folder {})", path.display())]
    UnknownJob {
        /// The id asked for.
        id: String,
        /// Where the job folder would be.
        path: PathBuf,
    },
    /// A folder that is not a job folder (no manifest).
    #[error("{} is not a job folder (no manifest.json)", path.display())]
    NotAJob {
        /// The folder.
        path: PathBuf,
    },
    /// A state change that the job's life cycle does not allow.
    #[error("job {id}: cannot go from {from} to {to}{}", why_suffix(why))]
    BadTransition {
        /// Job id.
        id: String,
        /// Current state.
        from: JobState,
        /// Requested state.
        to: JobState,
        /// Extra explanation, may be empty.
        why: String,
    },
    /// The job may not start an attempt now (state, cancel request or attempt cap).
    #[error("job {id}: {why}")]
    NotRunnable {
        /// Job id.
        id: String,
        /// Its state when asked.
        state: JobState,
        /// Why.
        why: String,
    },
    /// An attempt index that does not exist or is already closed.
    #[error("job {id}: no open attempt #{index}")]
    BadAttempt {
        /// Job id.
        id: String,
        /// Index asked for.
        index: usize,
    },
    /// A job name that is refused.
    #[error("invalid job name {name:?}: {why}")]
    InvalidName {
        /// The name given.
        name: String,
        /// Why it was refused.
        why: String,
    },
    /// A path referenced by a scene that is refused (outside the scene's folder, missing ...).
    #[error("scene {}: refusing path {reference:?} (field {field}): {why}", scene.display())]
    ScenePath {
        /// The scene file.
        scene: PathBuf,
        /// JSON field path of the reference.
        field: String,
        /// The path string as written in the scene.
        reference: String,
        /// Why it was refused.
        why: String,
    },
    /// Any other invalid input (bad duration, bad scene JSON ...).
    #[error("{0}")]
    Invalid(String),
}

fn why_suffix(why: &str) -> String {
    if why.is_empty() {
        String::new()
    } else {
        format!(" ({why})")
    }
}

fn io_hint(e: &io::Error) -> &'static str {
    match e.raw_os_error() {
        Some(libc::EROFS) => " (the job store is on a read-only file system)",
        Some(libc::EACCES) | Some(libc::EPERM) => {
            " (no permission: is the store read-only or someone else's?)"
        }
        Some(libc::ENOSPC) => " (disk full)",
        _ => "",
    }
}

impl JobsError {
    /// Builds an [`JobsError::Io`].
    pub fn io(op: &'static str, path: impl Into<PathBuf>, source: io::Error) -> Self {
        JobsError::Io {
            op,
            path: path.into(),
            source,
        }
    }

    /// The process exit code a command failing with this error should use: 74 for I/O, 65 for
    /// everything that is bad input (including damaged manifests and unknown ids).
    pub fn exit_code(&self) -> i32 {
        match self {
            JobsError::Io { .. } => EX_IOERR,
            _ => EX_DATAERR,
        }
    }
}

/// Result alias of this crate.
pub type Result<T, E = JobsError> = std::result::Result<T, E>;
