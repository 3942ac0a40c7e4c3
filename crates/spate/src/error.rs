//! The CLI's error: a message for the user and the exit code (65 bad input, 74 I/O).

use spate_jobs::{JobsError, EX_DATAERR, EX_IOERR};

/// An error that ends a command: printed as `spate: error: <message>`, exit `code`.
#[derive(Debug)]
pub struct CliError {
    /// Process exit code.
    pub code: u8,
    /// What went wrong, naming the file or job.
    pub message: String,
}

impl CliError {
    /// Bad input (exit 65).
    pub fn data(message: impl Into<String>) -> Self {
        CliError {
            code: EX_DATAERR as u8,
            message: message.into(),
        }
    }
    /// I/O failure (exit 74).
    pub fn io(message: impl Into<String>) -> Self {
        CliError {
            code: EX_IOERR as u8,
            message: message.into(),
        }
    }
    /// Any other code.
    pub fn with_code(code: u8, message: impl Into<String>) -> Self {
        CliError {
            code,
            message: message.into(),
        }
    }
}

impl From<JobsError> for CliError {
    fn from(e: JobsError) -> Self {
        CliError {
            code: e.exit_code() as u8,
            message: e.to_string(),
        }
    }
}

impl From<anyhow::Error> for CliError {
    fn from(e: anyhow::Error) -> Self {
        CliError::with_code(70, format!("{e:#}"))
    }
}
