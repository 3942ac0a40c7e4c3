//! Shared helpers of the subcommands: formatting, the worker binary, signals.

use std::path::PathBuf;

use spate_jobs::{format_duration, Manifest, Timestamp};

use crate::error::CliError;

/// The `spate-worker` binary: `$SPATE_WORKER`, else `spate-worker` next to the current
/// executable, else `spate-worker` on `$PATH`.
pub fn worker_binary() -> Result<PathBuf, CliError> {
    if let Some(p) = std::env::var_os("SPATE_WORKER").filter(|p| !p.is_empty()) {
        let p = PathBuf::from(p);
        if p.is_file() {
            return Ok(p);
        }
        return Err(CliError::io(format!(
            "$SPATE_WORKER={} is not a file",
            p.display()
        )));
    }
    if let Ok(exe) = std::env::current_exe() {
        if let Some(dir) = exe.parent() {
            let p = dir.join("spate-worker");
            if p.is_file() {
                return Ok(p);
            }
        }
    }
    if let Some(path) = std::env::var_os("PATH") {
        for dir in std::env::split_paths(&path) {
            let p = dir.join("spate-worker");
            if p.is_file() {
                return Ok(p);
            }
        }
    }
    Err(CliError::io(
        "cannot find the spate-worker binary: not next to spate, not on $PATH, and $SPATE_WORKER is not set",
    ))
}

/// Sends `sig` to `pid`; `Ok(false)` if there is no such process.
pub fn send_signal(pid: u32, sig: i32) -> std::io::Result<bool> {
    if pid == 0 || pid > i32::MAX as u32 {
        return Ok(false);
    }
    // SAFETY: plain kill(2).
    if unsafe { libc::kill(pid as libc::pid_t, sig) } == 0 {
        return Ok(true);
    }
    let e = std::io::Error::last_os_error();
    if e.raw_os_error() == Some(libc::ESRCH) {
        Ok(false)
    } else {
        Err(e)
    }
}

/// Progress as a percentage string (`42.0%`, or `-`).
pub fn progress_pct(m: &Manifest) -> String {
    match m.progress {
        Some(p) if p.end_time > 0.0 => format!("{:.1}%", p.fraction() * 100.0),
        _ if m.state == spate_jobs::JobState::Done => "100.0%".into(),
        _ => "-".into(),
    }
}

/// Progress as a number in [0, 100] for JSON (`null` when unknown).
pub fn progress_value(m: &Manifest) -> serde_json::Value {
    match m.progress {
        Some(p) if p.end_time > 0.0 => serde_json::json!((p.fraction() * 1000.0).round() / 10.0),
        _ if m.state == spate_jobs::JobState::Done => serde_json::json!(100.0),
        _ => serde_json::Value::Null,
    }
}

/// `sim time / end` (`1.25 / 10 s`, or `-`).
pub fn sim_time(m: &Manifest) -> String {
    match m.progress {
        Some(p) => format!("{} / {} s", short_f(p.time), short_f(p.end_time)),
        None => "-".into(),
    }
}

/// A float in at most 4 significant decimals.
pub fn short_f(x: f64) -> String {
    let s = format!("{x:.4}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s.is_empty() || s == "-" {
        "0".into()
    } else {
        s.to_string()
    }
}

/// "3m20s ago".
pub fn ago(t: Timestamp) -> String {
    let s = t.seconds_until(Timestamp::now());
    if s < 0.0 {
        "just now".into()
    } else {
        format!("{} ago", format_duration(s as u64))
    }
}

/// Prints rows as an aligned table (first row is the header).
pub fn print_table(rows: &[Vec<String>]) {
    let cols = rows.iter().map(|r| r.len()).max().unwrap_or(0);
    let mut w = vec![0usize; cols];
    for r in rows {
        for (i, c) in r.iter().enumerate() {
            w[i] = w[i].max(c.chars().count());
        }
    }
    for r in rows {
        let mut line = String::new();
        for (i, c) in r.iter().enumerate() {
            if i + 1 == r.len() {
                line.push_str(c);
            } else {
                line.push_str(c);
                line.push_str(&" ".repeat(w[i] - c.chars().count() + 2));
            }
        }
        println!("{}", line.trim_end());
    }
}

/// Prints a JSON value to stdout (pretty).
pub fn print_json(v: &serde_json::Value) -> Result<(), CliError> {
    let s = serde_json::to_string_pretty(v)
        .map_err(|e| CliError::io(format!("cannot format JSON: {e}")))?;
    println!("{s}");
    Ok(())
}

/// The particle count and the refinement counters of a progress event of `log.jsonl`
/// (variable resolution: `splits` and `merges` are counted since the run began).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ParticleCounts {
    /// Fluid particles at that step.
    pub particles: u64,
    /// Particles split so far.
    pub splits: u64,
    /// Merges so far.
    pub merges: u64,
}

impl ParticleCounts {
    /// The counts of a progress event, `None` if it has no particle count (an older worker).
    pub fn of_event(v: &serde_json::Value) -> Option<ParticleCounts> {
        let n = |k: &str| v.get(k).and_then(|x| x.as_u64());
        Some(ParticleCounts {
            particles: n("particles")?,
            splits: n("splits").unwrap_or(0),
            merges: n("merges").unwrap_or(0),
        })
    }

    /// `4374 particles` or `18786 particles (14412 splits, 0 merges so far)`: the
    /// refinement counters only once the run has split or merged.
    pub fn describe(&self) -> String {
        if self.splits == 0 && self.merges == 0 {
            format!("{} particles", self.particles)
        } else {
            format!(
                "{} particles ({} splits, {} merges so far)",
                self.particles, self.splits, self.merges
            )
        }
    }
}

/// The particle counts of the newest progress event in a job's `log.jsonl` (`None`: no
/// log, or no progress event with a particle count yet). Lines that are not JSON (one still
/// being written) are skipped.
pub fn last_particle_counts(log: &std::path::Path) -> Option<ParticleCounts> {
    use std::io::BufRead;
    let f = std::fs::File::open(log).ok()?;
    let mut last = None;
    for line in std::io::BufReader::new(f).lines() {
        let Ok(line) = line else { break };
        if !line.contains("\"progress\"") {
            continue;
        }
        if let Ok(v) = serde_json::from_str::<serde_json::Value>(&line) {
            if v.get("event").and_then(|e| e.as_str()) == Some("progress") {
                last = ParticleCounts::of_event(&v).or(last);
            }
        }
    }
    last
}
