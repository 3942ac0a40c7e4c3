//! `spate run SCENE.json`: the foreground one-shot run.
//!
//! PLACEHOLDER owned by the core engineer: this file only reserves the `Run` subcommand slot.
//! It is replaced by the real handler, which drives the `spate-worker` run loop in the
//! foreground. Until then `spate run` fails with "not yet wired".

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;

use crate::error::CliError;

/// Arguments of `spate run` (to be completed by the core engineer).
#[derive(Debug, Args)]
pub struct RunArgs {
    /// The scene to run.
    pub scene: PathBuf,
    /// Output folder.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// Placeholder handler: always an error until the worker's run loop is wired in.
pub fn run(args: RunArgs) -> Result<ExitCode, CliError> {
    Err(CliError::with_code(
        70,
        format!(
            "spate run {} [out {:?}]: not yet wired (the foreground run comes with the spate-worker crate)",
            args.scene.display(),
            args.out
        ),
    ))
}
