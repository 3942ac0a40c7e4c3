//! `spate logs ID [-f]`: print the job's `log.jsonl`, formatted for people (or raw).

use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::process::ExitCode;
use std::time::Duration;

use clap::Args;
use spate_jobs::Store;

use crate::error::CliError;

/// Arguments of `spate logs`.
#[derive(Debug, Args)]
pub struct LogsArgs {
    /// Job id.
    pub id: String,
    /// Keep printing new lines until the job is done, failed or cancelled.
    #[arg(short, long)]
    pub follow: bool,
    /// Print the JSON lines as they are.
    #[arg(long)]
    pub raw: bool,
}

/// One log line for people: `<ts> <event> key=value ...`; non-JSON lines as they are.
pub fn format_line(line: &str) -> String {
    let Ok(serde_json::Value::Object(map)) = serde_json::from_str::<serde_json::Value>(line) else {
        return line.to_string();
    };
    let mut head = Vec::new();
    for k in ["ts", "timestamp", "time_utc"] {
        if let Some(v) = map.get(k).and_then(|v| v.as_str()) {
            head.push(v.to_string());
            break;
        }
    }
    if let Some(e) = map.get("event").and_then(|v| v.as_str()) {
        head.push(format!("{e:<10}"));
    }
    if let Some(l) = map.get("level").and_then(|v| v.as_str()) {
        if l == "warn" || l == "error" {
            head.push(l.to_uppercase());
        }
    }
    // The worker's events carry a human message: show that, the fields are in --raw.
    if let Some(msg) = map.get("message").and_then(|v| v.as_str()) {
        return format!("{} {msg}", head.join(" "));
    }
    let mut rest = Vec::new();
    for (k, v) in &map {
        if matches!(
            k.as_str(),
            "ts" | "timestamp" | "time_utc" | "event" | "level"
        ) {
            continue;
        }
        let s = match v {
            serde_json::Value::String(s) => s.clone(),
            other => other.to_string(),
        };
        rest.push(format!("{k}={s}"));
    }
    format!("{} {}", head.join(" "), rest.join(" "))
}

/// Runs `spate logs`.
pub fn run(store: &Store, a: LogsArgs) -> Result<ExitCode, CliError> {
    let dir = store.job(&a.id)?;
    let path = dir.log_path();
    let mut pos: u64 = 0;
    let mut partial = String::new();
    loop {
        let mut chunk = String::new();
        match File::open(&path) {
            Ok(mut f) => {
                let len = f.metadata().map(|m| m.len()).unwrap_or(0);
                if len < pos {
                    pos = 0; // truncated or replaced
                }
                f.seek(SeekFrom::Start(pos))
                    .and_then(|_| f.read_to_string(&mut chunk))
                    .map_err(|e| CliError::io(format!("cannot read {}: {e}", path.display())))?;
                pos += chunk.len() as u64;
            }
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                if !a.follow {
                    eprintln!("job {}: no log yet ({})", a.id, path.display());
                    return Ok(ExitCode::SUCCESS);
                }
            }
            Err(e) => return Err(CliError::io(format!("cannot read {}: {e}", path.display()))),
        }
        partial.push_str(&chunk);
        while let Some(nl) = partial.find('\n') {
            let line: String = partial.drain(..=nl).collect();
            let line = line.trim_end_matches(['\n', '\r']);
            if a.raw {
                println!("{line}");
            } else {
                println!("{}", format_line(line));
            }
        }
        if !a.follow {
            if !partial.is_empty() {
                println!(
                    "{}",
                    if a.raw {
                        partial.clone()
                    } else {
                        format_line(&partial)
                    }
                );
            }
            return Ok(ExitCode::SUCCESS);
        }
        if chunk.is_empty() {
            match dir.manifest() {
                Ok(m) if m.state.is_terminal() => return Ok(ExitCode::SUCCESS),
                Ok(_) => {}
                Err(e) => return Err(e.into()),
            }
            std::thread::sleep(Duration::from_millis(200));
        }
    }
}
