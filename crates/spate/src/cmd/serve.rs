//! `spate serve [--slots N]`: the local runner (see [`crate::runner`]).

use std::process::ExitCode;
use std::time::Duration;

use clap::Args;
use spate_jobs::Store;

use crate::error::CliError;
use crate::runner::{self, ServeOptions};
use crate::util::worker_binary;

/// Arguments of `spate serve`.
#[derive(Debug, Args)]
pub struct ServeArgs {
    /// How many workers run at once.
    #[arg(long, default_value_t = 1)]
    pub slots: usize,
    /// How often the store is scanned for queued jobs and cancel requests, milliseconds.
    #[arg(long, default_value_t = 500)]
    pub poll_ms: u64,
    /// Exit once nothing is queued or running (for scripts and tests).
    #[arg(long)]
    pub until_idle: bool,
}

/// Runs `spate serve`.
pub fn run(store: &Store, a: ServeArgs) -> Result<ExitCode, CliError> {
    if a.slots == 0 {
        return Err(CliError::data("--slots must be at least 1"));
    }
    let worker = worker_binary()?;
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .map_err(|e| CliError::io(format!("cannot start the runtime: {e}")))?;
    rt.block_on(runner::serve(
        store.clone(),
        ServeOptions {
            slots: a.slots,
            poll: Duration::from_millis(a.poll_ms.max(20)),
            until_idle: a.until_idle,
            worker,
        },
    ))
}
