//! Importing SWE-SPHysics case files (`Case*.txt`, the line-per-value input of the guide's
//! §3 read by `SPHYSICS_SWE_gen_1D/2D`) into a [`Scene`] and the bed and boundary-series
//! files it needs.
//!
//! The translation is pure: it takes the case text and a function that returns the text of
//! the files the case names (bed profile, open-boundary series), and returns the scene, the
//! side files to write next to it, and the warnings to show. Writing is the caller's job
//! (`spate import swe-sphysics`). Which input line maps to which scene field, and which lines
//! are ignored and why, is tabled in `docs/import.md`.

mod case;
mod reader;
mod sidefiles;

use crate::format::Scene;
use std::path::{Path, PathBuf};
use thiserror::Error;

pub use case::translate;

/// Which SWE-SPHysics program a case file is for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CaseDimension {
    /// `SPHYSICS_SWE_gen_1D`.
    One,
    /// `SPHYSICS_SWE_gen_2D`.
    Two,
}

/// A file the imported scene needs besides itself, to be written next to it.
#[derive(Clone, Debug, PartialEq)]
pub struct SideFile {
    /// File name, relative to the scene's folder (as the scene names it).
    pub name: String,
    /// Its full text.
    pub contents: String,
}

/// The result of an import.
#[derive(Clone, Debug)]
pub struct Imported {
    /// The scene (already validated).
    pub scene: Scene,
    /// Which program the case was for.
    pub dimension: CaseDimension,
    /// Bed and boundary-series files the scene names.
    pub side_files: Vec<SideFile>,
    /// Inputs that were read but are not applied, or applied differently; one sentence each.
    pub warnings: Vec<String>,
}

/// What the import needs from outside: the case file's path (for messages and the scene
/// name), its text, the name prefix for side files, and a reader for the files it names.
pub struct CaseInput<'a> {
    /// The case file (named in every message; its stem becomes the scene name).
    pub path: &'a Path,
    /// Its text.
    pub text: &'a str,
    /// Prefix of the side files' names (normally the output scene's file stem).
    pub side_prefix: &'a str,
    /// 1-D or 2-D; `None` tries both and takes the one that reads the whole file.
    pub dimension: Option<CaseDimension>,
    /// Returns the text of a file the case names, resolved as the generator would (relative
    /// to the case file's folder).
    pub read_named: &'a dyn Fn(&str) -> std::io::Result<String>,
}

/// Why a case file could not be imported. Every variant names the file and the line.
#[derive(Debug, Error)]
pub enum ImportError {
    /// A value that does not parse or is out of range.
    #[error("{}:{line}: `{value}` is not valid for {expected}", file.display())]
    Line {
        /// The file.
        file: PathBuf,
        /// Line (1-based).
        line: usize,
        /// The value as written.
        value: String,
        /// What the line is and what would be valid.
        expected: String,
    },
    /// The file ends before every value was read.
    #[error("{}: the file ends after line {last_line}, but the next line should hold {expected}", file.display())]
    Truncated {
        /// The file.
        file: PathBuf,
        /// Its last line.
        last_line: usize,
        /// What should have come next.
        expected: String,
    },
    /// A file the case names could not be read.
    #[error("{}:{line}: cannot read `{name}` ({what}): {source}", case.display())]
    Named {
        /// The case file.
        case: PathBuf,
        /// The line naming the file.
        line: usize,
        /// The name as written.
        name: String,
        /// What the file is.
        what: String,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The input is well formed but the scene format cannot express it.
    #[error("{}:{line}: `{value}`: {why}", file.display())]
    Unsupported {
        /// The file.
        file: PathBuf,
        /// Line (1-based).
        line: usize,
        /// The value as written.
        value: String,
        /// What cannot be translated, and what to do instead.
        why: String,
    },
    /// The translated scene fails validation; each problem is traced to its case line.
    #[error("{} does not describe a valid scene:\n{}", file.display(), problems.join("\n"))]
    Invalid {
        /// The case file.
        file: PathBuf,
        /// One line per problem: `line N: value: what is valid (scene field)`.
        problems: Vec<String>,
    },
    /// Neither the 1-D nor the 2-D layout reads the file.
    #[error("{first}\n(read as a {first_dim} case; pass --dimension {other_dim} if it is a {other_dim}-D case, which fails with: {second})")]
    Undetermined {
        /// The error of the layout that read further.
        first: Box<ImportError>,
        /// That layout.
        first_dim: &'static str,
        /// The error of the other layout.
        second: Box<ImportError>,
        /// The other layout's dimension.
        other_dim: &'static str,
    },
    /// Both layouts read the whole file.
    #[error("{}: the file reads both as a 1-D and as a 2-D case; pass --dimension 1 or 2", file.display())]
    Ambiguous {
        /// The case file.
        file: PathBuf,
    },
}

impl ImportError {
    /// The line the error points at (for choosing between the 1-D and 2-D readings).
    fn line(&self) -> usize {
        match self {
            ImportError::Line { line, .. }
            | ImportError::Named { line, .. }
            | ImportError::Unsupported { line, .. } => *line,
            ImportError::Truncated { last_line, .. } => last_line + 1,
            ImportError::Invalid { .. } | ImportError::Ambiguous { .. } => usize::MAX,
            ImportError::Undetermined { first, .. } => first.line(),
        }
    }
}
