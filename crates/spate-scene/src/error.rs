//! Scene errors: each names the file, the field, the value and what would be valid.

use std::fmt;
use std::path::PathBuf;
use thiserror::Error;

/// One problem found while validating a scene.
#[derive(Clone, Debug, PartialEq)]
pub struct Problem {
    /// Field path, e.g. `numerics.time_step.courant` or `fluid[1].spacing`.
    pub field: String,
    /// The offending value as written.
    pub value: String,
    /// What would be valid.
    pub expected: String,
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "`{}` = {}: {}", self.field, self.value, self.expected)
    }
}

/// Why a scene could not be read, validated or built.
#[derive(Debug, Error)]
pub enum SceneError {
    /// The scene file (or a file it names) could not be read.
    #[error("cannot read {}: {source}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The JSON is malformed or has unknown/missing fields.
    #[error("{}:{line}:{column}: {message}", path.display())]
    Parse {
        /// The file.
        path: PathBuf,
        /// Line (1-based).
        line: usize,
        /// Column (1-based).
        column: usize,
        /// serde's message (names the field).
        message: String,
    },
    /// The scene parsed but describes impossible or unsupported physics.
    #[error("{} is not a valid scene:\n{}", path.display(), list(problems))]
    Invalid {
        /// The file.
        path: PathBuf,
        /// Every problem found (not only the first).
        problems: Vec<Problem>,
    },
    /// A data file (bed file, boundary series) has a malformed row.
    #[error("{}:{line}: {message}", path.display())]
    DataFile {
        /// The file.
        path: PathBuf,
        /// Line (1-based).
        line: usize,
        /// What is wrong, with the column.
        message: String,
    },
    /// A raster the scene names (bed, Manning, surface) is unreadable or malformed, or does
    /// not fit the scene (`field` says which entry named it).
    #[error("`{field}`: {source}")]
    Raster {
        /// The scene field that names the raster, e.g. `bed.path`.
        field: String,
        /// What is wrong with the file (names the file and the line or tag).
        #[source]
        source: spate_raster::RasterError,
    },
}

fn list(problems: &[Problem]) -> String {
    problems
        .iter()
        .map(|p| format!("  - {p}"))
        .collect::<Vec<_>>()
        .join("\n")
}
