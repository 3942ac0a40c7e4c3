//! `spate`: submit, list, show, resume, cancel, follow and run Spate flood-simulation jobs,
//! locally (`spate serve`) or on Slurm (`--backend slurm`).

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod cmd;
mod error;
mod runner;
mod slurm;
mod util;

use error::CliError;

/// Spate: long shallow-water (SWE-SPH) flood simulations as checkpointing batch jobs.
#[derive(Debug, Parser)]
#[command(name = "spate", version, about, propagate_version = true)]
pub struct Cli {
    /// The job store (default: $SPATE_HOME, else ./.spate).
    #[arg(long, global = true, value_name = "DIR")]
    pub home: Option<PathBuf>,
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run a scene in the foreground (one-shot, no queue).
    Run(cmd::run::RunArgs),
    /// Put a scene (or several, --array) into the queue; prints the job id(s).
    Submit(cmd::submit::SubmitArgs),
    /// List jobs.
    #[command(alias = "ls", alias = "status")]
    List(cmd::list::ListArgs),
    /// Show everything about one job, attempts included.
    Show(cmd::show::ShowArgs),
    /// Put a checkpointed, failed or cancelled job back into the queue.
    Resume(cmd::resume::ResumeArgs),
    /// Cancel a job (a running worker gets SIGTERM, checkpoints and the job ends `cancelled`).
    #[command(alias = "kill")]
    Cancel(cmd::cancel::CancelArgs),
    /// Print a job's log (log.jsonl), optionally following it.
    Logs(cmd::logs::LogsArgs),
    /// Live progress bars of running jobs.
    Watch(cmd::watch::WatchArgs),
    /// The local runner: run queued local jobs as spate-worker processes.
    Serve(cmd::serve::ServeArgs),
    /// Convert another program's input into a scene (`spate import swe-sphysics CASE.txt`).
    Import(cmd::import::ImportArgs),
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let _ = e.print();
            // --help / --version are not errors; usage errors are EX_USAGE (64).
            return if e.use_stderr() {
                ExitCode::from(64)
            } else {
                ExitCode::SUCCESS
            };
        }
    };
    let home = cli
        .home
        .clone()
        .unwrap_or_else(spate_jobs::Store::default_root);
    let store = spate_jobs::Store::at(home);
    let res: Result<ExitCode, CliError> = match cli.command {
        Command::Run(a) => cmd::run::run(a),
        Command::Submit(a) => cmd::submit::run(&store, a),
        Command::List(a) => cmd::list::run(&store, a),
        Command::Show(a) => cmd::show::run(&store, a),
        Command::Resume(a) => cmd::resume::run(&store, a),
        Command::Cancel(a) => cmd::cancel::run(&store, a),
        Command::Logs(a) => cmd::logs::run(&store, a),
        Command::Watch(a) => cmd::watch::run(&store, a),
        Command::Serve(a) => cmd::serve::run(&store, a),
        Command::Import(a) => cmd::import::run(a),
    };
    match res {
        Ok(code) => code,
        Err(e) => {
            eprintln!("spate: error: {}", e.message);
            ExitCode::from(e.code)
        }
    }
}
