//! `spate import swe-sphysics CASE.txt [--out scene.json] [--dimension 1|2] [--force]`:
//! converts a SWE-SPHysics case file into a scene plus the bed and boundary-series files it
//! names (`spate_scene::import`), and writes them next to each other.
//!
//! Nothing is written unless the whole import succeeds: every file goes to a temporary file in
//! the target folder first and is renamed into place only after all of them were written. Bad
//! input exits 65; existing files are not replaced without `--force` (exit 73).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Args, Subcommand, ValueEnum};
use spate_scene::import::{translate, CaseDimension, CaseInput};

use crate::error::CliError;

/// Exit code when an output file already exists (BSD `EX_CANTCREAT`).
const EX_CANTCREAT: u8 = 73;

/// Arguments of `spate import`.
#[derive(Debug, Args)]
pub struct ImportArgs {
    /// The format to import from.
    #[command(subcommand)]
    pub format: ImportFormat,
}

/// Formats `spate import` reads.
#[derive(Debug, Subcommand)]
pub enum ImportFormat {
    /// A SWE-SPHysics case file (the line-per-value input of SPHYSICS_SWE_gen_1D/2D).
    #[command(name = "swe-sphysics")]
    SweSphysics(SweSphysicsArgs),
}

/// Arguments of `spate import swe-sphysics`.
#[derive(Debug, Args)]
pub struct SweSphysicsArgs {
    /// The case file (e.g. Case1.txt); files it names are read from its folder.
    pub case: PathBuf,
    /// The scene to write (default: the case's name with `.json`, in the case's folder). Bed
    /// and series files go next to it, named after it.
    #[arg(long, value_name = "SCENE.json")]
    pub out: Option<PathBuf>,
    /// 1-D or 2-D case (default: the layout that reads the whole file).
    #[arg(long, value_enum, value_name = "D")]
    pub dimension: Option<Dimension>,
    /// Replace existing output files.
    #[arg(long)]
    pub force: bool,
}

/// `--dimension` values.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum Dimension {
    /// A 1-D case (SPHYSICS_SWE_gen_1D).
    #[value(name = "1")]
    One,
    /// A 2-D case (SPHYSICS_SWE_gen_2D).
    #[value(name = "2")]
    Two,
}

/// Runs `spate import`.
pub fn run(args: ImportArgs) -> Result<ExitCode, CliError> {
    match args.format {
        ImportFormat::SweSphysics(a) => swe_sphysics(a),
    }
}

fn swe_sphysics(a: SweSphysicsArgs) -> Result<ExitCode, CliError> {
    let text = std::fs::read_to_string(&a.case).map_err(|e| {
        if e.kind() == std::io::ErrorKind::InvalidData {
            CliError::data(format!("{}: not a text file: {e}", a.case.display()))
        } else {
            CliError::data(format!("cannot read {}: {e}", a.case.display()))
        }
    })?;
    let case_dir = a
        .case
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from("."));
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| a.case.with_extension("json"));
    if out.extension().and_then(|e| e.to_str()) != Some("json") {
        return Err(CliError::data(format!(
            "--out {}: the scene file must end in .json",
            out.display()
        )));
    }
    let stem = out
        .file_stem()
        .and_then(|s| s.to_str())
        .filter(|s| !s.is_empty())
        .ok_or_else(|| CliError::data(format!("--out {}: needs a file name", out.display())))?
        .to_string();
    let out_dir = match out.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let read_named = |name: &str| std::fs::read_to_string(case_dir.join(name));
    let imported = translate(&CaseInput {
        path: &a.case,
        text: &text,
        side_prefix: &stem,
        dimension: a.dimension.map(|d| match d {
            Dimension::One => CaseDimension::One,
            Dimension::Two => CaseDimension::Two,
        }),
        read_named: &read_named,
    })
    .map_err(|e| CliError::data(e.to_string()))?;

    let mut files: Vec<(PathBuf, String)> = imported
        .side_files
        .iter()
        .map(|f| (out_dir.join(&f.name), f.contents.clone()))
        .collect();
    let mut json = serde_json::to_string_pretty(&imported.scene)
        .map_err(|e| CliError::with_code(70, format!("cannot serialise the scene: {e}")))?;
    json.push('\n');
    // the scene last: it names the others
    files.push((out.clone(), json));
    if !a.force {
        if let Some((p, _)) = files.iter().find(|(p, _)| p.exists()) {
            return Err(CliError::with_code(
                EX_CANTCREAT,
                format!(
                    "{} exists; nothing was written (pass --force to replace it)",
                    p.display()
                ),
            ));
        }
    }
    if !out_dir.is_dir() {
        return Err(CliError::io(format!(
            "{}: no such folder; nothing was written",
            out_dir.display()
        )));
    }
    write_all(&files)?;
    for w in &imported.warnings {
        eprintln!("spate: warning: {}: {w}", a.case.display());
    }
    for (p, _) in &files {
        println!("wrote {}", p.display());
    }
    println!(
        "run it with: spate run {} --out {}.run",
        out.display(),
        out_dir.join(&stem).display()
    );
    Ok(ExitCode::SUCCESS)
}

/// Write every file to a temporary sibling, then rename them all into place; on any failure
/// the temporaries are removed and nothing is left behind.
fn write_all(files: &[(PathBuf, String)]) -> Result<(), CliError> {
    let tmp = |p: &Path| {
        let name = p
            .file_name()
            .map_or_else(String::new, |n| n.to_string_lossy().into_owned());
        p.with_file_name(format!(".{name}.import-{}.tmp", std::process::id()))
    };
    let mut written: Vec<PathBuf> = Vec::new();
    let cleanup = |written: &[PathBuf]| {
        for t in written {
            let _ = std::fs::remove_file(t);
        }
    };
    for (p, text) in files {
        let t = tmp(p);
        if let Err(e) = std::fs::write(&t, text) {
            cleanup(&written);
            let _ = std::fs::remove_file(&t);
            return Err(CliError::io(format!(
                "cannot write {}: {e}; nothing was written",
                t.display()
            )));
        }
        written.push(t);
    }
    for (p, _) in files {
        if let Err(e) = std::fs::rename(tmp(p), p) {
            cleanup(&written);
            return Err(CliError::io(format!(
                "cannot rename into {}: {e}",
                p.display()
            )));
        }
    }
    Ok(())
}
