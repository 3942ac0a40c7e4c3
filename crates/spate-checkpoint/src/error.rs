//! Every way saving or loading a checkpoint can fail, one variant each.
//!
//! Each message names the file (or directory) and says what would have been valid, so that
//! an operator reading a job log knows what to do without reading code. Three families
//! matter to callers:
//!
//! * [`CheckpointError::is_io`]: the operating system refused (disk full, permissions, EIO);
//!   the worker maps these to exit code 74.
//! * [`CheckpointError::is_incompatible`]: the file is intact but belongs to another scene,
//!   another model, or a newer Spate; loading refuses outright, never falls back.
//! * [`CheckpointError::is_damage`]: the file is not a usable checkpoint (truncated, bit
//!   flips, wrong magic...); [`crate::CheckpointStore::load_latest`] falls back past it.

use std::fmt::Write as _;
use std::io;
use std::path::{Path, PathBuf};

use crate::format::{FORMAT_VERSION, MAGIC};

/// Lowercase hex of a byte string (scene hashes in messages).
pub(crate) fn hex(bytes: &[u8]) -> String {
    let mut s = String::with_capacity(bytes.len() * 2);
    for b in bytes {
        let _ = write!(s, "{b:02x}");
    }
    s
}

/// Printable form of the first bytes of a file that should have been the magic.
fn show_magic(found: &[u8]) -> String {
    let text: String = found
        .iter()
        .map(|&b| {
            if b.is_ascii_graphic() || b == b' ' {
                char::from(b).to_string()
            } else {
                format!("\\x{b:02x}")
            }
        })
        .collect();
    format!("\"{text}\"")
}

fn list_failures(dir: &Path, failures: &[(PathBuf, CheckpointError)]) -> String {
    let mut s = format!(
        "checkpoints exist in {} but none can be loaded (refusing to start from scratch; \
         remove or move the files away to start a new run):",
        dir.display()
    );
    // Every per-file error names its file, so each line is just the error.
    for (_, err) in failures {
        let _ = write!(s, "\n  - {err}");
    }
    s
}

/// A failure to save, inspect or load a checkpoint.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CheckpointError {
    /// An operating-system call failed (write, fsync, close, rename, read, open...).
    #[error("could not {action} {}: {source}", path.display())]
    Io {
        /// What was being done, e.g. "fsync checkpoint".
        action: &'static str,
        /// The file or directory concerned.
        path: PathBuf,
        /// The error from the operating system.
        #[source]
        source: io::Error,
    },

    /// The checkpoint was saved durably, but removing an older one (rotation) failed.
    #[error(
        "checkpoint {} was written durably, but removing the old checkpoint {} failed: {source} \
         (check the permissions of the checkpoint directory)",
        saved.display(), path.display()
    )]
    Rotate {
        /// The checkpoint that was written and is safe.
        saved: PathBuf,
        /// The old checkpoint that could not be removed.
        path: PathBuf,
        /// The error from the operating system.
        #[source]
        source: io::Error,
    },

    /// The file does not start with the checkpoint magic.
    #[error(
        "{} is not a Spate checkpoint: it starts with {} where a checkpoint starts with \"SPATECK\\x00\"",
        path.display(), show_magic(found)
    )]
    BadMagic {
        /// The file.
        path: PathBuf,
        /// Its first bytes (at most 8).
        found: Vec<u8>,
    },

    /// The file is shorter than its header says (an interrupted copy or write).
    #[error(
        "checkpoint {} is truncated: it is {actual} bytes long but {expected} are needed for \
         {what} (an interrupted write or copy)",
        path.display()
    )]
    Truncated {
        /// The file.
        path: PathBuf,
        /// What part was cut off ("the preamble", "its header", "its header and payload").
        what: &'static str,
        /// Bytes required.
        expected: u64,
        /// Bytes present.
        actual: u64,
    },

    /// The file is longer than header + payload.
    #[error(
        "checkpoint {} has {actual} bytes but its header describes exactly {expected} \
         (header + payload): extra bytes were appended",
        path.display()
    )]
    TrailingBytes {
        /// The file.
        path: PathBuf,
        /// Bytes the header describes.
        expected: u64,
        /// Bytes present.
        actual: u64,
    },

    /// The header is inconsistent (its CRC does not match, a length is out of range, a
    /// string is not UTF-8).
    #[error("checkpoint {} has a damaged header: {reason}", path.display())]
    HeaderCorrupt {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },

    /// The file was written by a newer Spate with a format this build cannot read.
    #[error(
        "checkpoint {} was written by format version {found} but this Spate reads up to \
         version {supported}: upgrade spate",
        path.display()
    )]
    NewerFormat {
        /// The file.
        path: PathBuf,
        /// Its format version.
        found: u32,
        /// The newest version this build reads.
        supported: u32,
    },

    /// The file names a format version that no Spate release wrote and that cannot be migrated.
    #[error(
        "checkpoint {} has format version {found}, which no Spate release writes; this Spate \
         reads versions 1 to {}",
        path.display(), FORMAT_VERSION
    )]
    UnsupportedFormat {
        /// The file.
        path: PathBuf,
        /// Its format version.
        found: u32,
    },

    /// The payload is encoded with a codec this build does not have.
    #[error(
        "checkpoint {} encodes its payload with codec {codec}, unknown to this Spate \
         (it knows codec {}): upgrade spate",
        path.display(), crate::codec::CODEC_ID
    )]
    UnknownCodec {
        /// The file.
        path: PathBuf,
        /// The codec id from the header.
        codec: u16,
    },

    /// The payload bytes do not match the CRC stored in the header.
    #[error(
        "checkpoint {} is damaged: payload CRC-32 is {computed:08x} but the header records \
         {stored:08x}",
        path.display()
    )]
    PayloadChecksum {
        /// The file.
        path: PathBuf,
        /// CRC in the header.
        stored: u32,
        /// CRC of the bytes read.
        computed: u32,
    },

    /// The step in the file name differs from the step in the header (a renamed file).
    #[error(
        "checkpoint {} is named for step {name_step} but its header says step {header_step}: \
         checkpoint files must keep the name they were written with",
        path.display()
    )]
    StepMismatch {
        /// The file.
        path: PathBuf,
        /// Step parsed from the file name.
        name_step: u64,
        /// Step recorded in the header.
        header_step: u64,
    },

    /// The checkpoint belongs to another scene.
    #[error(
        "checkpoint {} belongs to another scene (scene hash {}) but this run's scene hashes to \
         {}: resume with the scene it was written for, or use an empty checkpoint directory",
        path.display(), hex(found), hex(expected)
    )]
    SceneMismatch {
        /// The file.
        path: PathBuf,
        /// Scene hash in the file.
        found: [u8; 32],
        /// Scene hash of this run.
        expected: [u8; 32],
    },

    /// The checkpoint was written for another dimension / model preset.
    #[error(
        "checkpoint {} was written for model '{found}' but this run uses model '{expected}': \
         a checkpoint resumes only with the same dimension and model",
        path.display()
    )]
    ModelMismatch {
        /// The file.
        path: PathBuf,
        /// Model tag in the file.
        found: String,
        /// Model tag of this run.
        expected: String,
    },

    /// The payload passed its CRC but does not decode as the requested type.
    #[error(
        "checkpoint {} (written by solver {solver_version}) does not decode as this solver's \
         state: {message}",
        path.display()
    )]
    Decode {
        /// The file.
        path: PathBuf,
        /// Solver version recorded in the file.
        solver_version: String,
        /// The decoder's message.
        message: String,
    },

    /// The value to save could not be encoded (a programming error in the state type).
    #[error("could not encode the state for checkpoint {}: {message}", path.display())]
    Encode {
        /// The checkpoint that was being written.
        path: PathBuf,
        /// The encoder's message.
        message: String,
    },

    /// The metadata to save cannot be stored (e.g. a string longer than the format allows).
    #[error("invalid checkpoint metadata: {reason}")]
    InvalidMeta {
        /// What is wrong and what would be valid.
        reason: String,
    },

    /// Checkpoint files exist but none can be loaded; lists every file and its reason.
    #[error("{}", list_failures(dir, failures))]
    NoneLoadable {
        /// The checkpoint directory.
        dir: PathBuf,
        /// Each checkpoint file (newest first) and why it was rejected.
        failures: Vec<(PathBuf, CheckpointError)>,
    },
}

impl CheckpointError {
    /// True when the operating system refused an operation (disk full, permissions, EIO):
    /// the worker exits with code 74. For [`CheckpointError::NoneLoadable`], true when every
    /// file failed for an I/O reason.
    pub fn is_io(&self) -> bool {
        match self {
            Self::Io { .. } | Self::Rotate { .. } => true,
            Self::NoneLoadable { failures, .. } => {
                !failures.is_empty() && failures.iter().all(|(_, e)| e.is_io())
            }
            _ => false,
        }
    }

    /// True when the file is intact but must not be resumed by this run: another scene,
    /// another model, or a newer format or codec. Loading stops at such a file instead of
    /// falling back to an older one.
    pub fn is_incompatible(&self) -> bool {
        matches!(
            self,
            Self::NewerFormat { .. }
                | Self::UnknownCodec { .. }
                | Self::SceneMismatch { .. }
                | Self::ModelMismatch { .. }
        )
    }

    /// True when a single file is unusable (damaged, truncated, unreadable, not a
    /// checkpoint): loading falls back to the previous checkpoint with a warning.
    pub fn is_damage(&self) -> bool {
        matches!(
            self,
            Self::Io { .. }
                | Self::BadMagic { .. }
                | Self::Truncated { .. }
                | Self::TrailingBytes { .. }
                | Self::HeaderCorrupt { .. }
                | Self::UnsupportedFormat { .. }
                | Self::PayloadChecksum { .. }
                | Self::StepMismatch { .. }
                | Self::Decode { .. }
        )
    }

    /// The file or directory the error is about, when there is one.
    pub fn path(&self) -> Option<&Path> {
        match self {
            Self::Io { path, .. }
            | Self::Rotate { path, .. }
            | Self::BadMagic { path, .. }
            | Self::Truncated { path, .. }
            | Self::TrailingBytes { path, .. }
            | Self::HeaderCorrupt { path, .. }
            | Self::NewerFormat { path, .. }
            | Self::UnsupportedFormat { path, .. }
            | Self::UnknownCodec { path, .. }
            | Self::PayloadChecksum { path, .. }
            | Self::StepMismatch { path, .. }
            | Self::SceneMismatch { path, .. }
            | Self::ModelMismatch { path, .. }
            | Self::Decode { path, .. }
            | Self::Encode { path, .. } => Some(path),
            Self::NoneLoadable { dir, .. } => Some(dir),
            Self::InvalidMeta { .. } => None,
        }
    }

    pub(crate) fn io(action: &'static str, path: &Path, source: io::Error) -> Self {
        Self::Io {
            action,
            path: path.to_path_buf(),
            source,
        }
    }
}

/// Keeps `MAGIC` referenced from this module so the message above stays in sync with it.
const _: () = assert!(MAGIC.len() == 8 && MAGIC[7] == 0);
