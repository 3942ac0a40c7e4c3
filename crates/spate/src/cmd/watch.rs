//! `spate watch [ID]`: live progress bars read from the jobs' `log.jsonl` progress events.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufRead, BufReader, Seek, SeekFrom};
use std::process::ExitCode;
use std::time::Duration;

use clap::Args;
use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};
use spate_jobs::{format_duration, JobDir, JobState, Store};

use crate::error::CliError;
use crate::util::{short_f, ParticleCounts};

/// Arguments of `spate watch`.
#[derive(Debug, Args)]
pub struct WatchArgs {
    /// Only this job (default: every queued or running job).
    pub id: Option<String>,
    /// Refresh period in milliseconds.
    #[arg(long, default_value_t = 500)]
    pub interval_ms: u64,
}

/// The newest progress event seen in a log.
#[derive(Debug, Default, Clone)]
struct Seen {
    pos: u64,
    step: u64,
    time: f64,
    end_time: f64,
    eta_s: Option<f64>,
    rate: Option<f64>,
    counts: Option<ParticleCounts>,
}

fn read_progress(dir: &JobDir, seen: &mut Seen) {
    let Ok(mut f) = File::open(dir.log_path()) else {
        return;
    };
    if f.seek(SeekFrom::Start(seen.pos)).is_err() {
        return;
    }
    let mut r = BufReader::new(f);
    let mut line = String::new();
    while let Ok(n) = r.read_line(&mut line) {
        if n == 0 || !line.ends_with('\n') {
            break; // a line still being written is read next time
        }
        seen.pos += n as u64;
        if let Ok(v) = serde_json::from_str::<serde_json::Value>(&line) {
            if v.get("event").and_then(|e| e.as_str()) == Some("progress") {
                let num = |k: &str| v.get(k).and_then(|x| x.as_f64());
                seen.step = v.get("step").and_then(|x| x.as_u64()).unwrap_or(seen.step);
                seen.time = num("time").unwrap_or(seen.time);
                seen.end_time = num("end_time").unwrap_or(seen.end_time);
                seen.eta_s = num("eta_s");
                seen.rate = num("rate");
                seen.counts = ParticleCounts::of_event(&v).or(seen.counts);
            }
        }
        line.clear();
    }
}

/// Runs `spate watch`.
pub fn run(store: &Store, a: WatchArgs) -> Result<ExitCode, CliError> {
    let mut dirs: Vec<(String, JobDir)> = match &a.id {
        Some(id) => vec![(id.clone(), store.job(id)?)],
        None => store
            .list()?
            .into_iter()
            .filter(|l| matches!(&l.manifest, Ok(m) if !m.state.is_terminal()))
            .map(|l| (l.id, l.dir))
            .collect(),
    };
    if dirs.is_empty() {
        println!("no queued or running jobs in {}", store.root().display());
        return Ok(ExitCode::SUCCESS);
    }
    let mp = MultiProgress::with_draw_target(ProgressDrawTarget::stderr());
    let style =
        ProgressStyle::with_template("{prefix:>12} [{bar:40.cyan/blue}] {percent:>3}% {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> ");
    let mut bars: BTreeMap<String, (ProgressBar, Seen)> = BTreeMap::new();
    let plain = !console_is_tty();
    let mut last_line: BTreeMap<String, String> = BTreeMap::new();
    loop {
        let mut open = 0;
        for (id, dir) in &mut dirs {
            let m = match dir.manifest() {
                Ok(m) => m,
                Err(e) => {
                    eprintln!("spate: warning: job {id}: {e}");
                    continue;
                }
            };
            let (bar, seen) = bars.entry(id.clone()).or_insert_with(|| {
                let b = mp.add(ProgressBar::new(1000));
                b.set_style(style.clone());
                b.set_prefix(format!("{} {}", m.id, m.name));
                (b, Seen::default())
            });
            if bar.is_finished() {
                continue;
            }
            read_progress(dir, seen);
            if seen.end_time <= 0.0 {
                if let Some(p) = m.progress {
                    seen.step = p.step;
                    seen.time = p.time;
                    seen.end_time = p.end_time;
                }
            }
            if m.state.is_terminal() {
                // The manifest has the final progress; the log may end before it.
                if let Some(p) = m.progress {
                    seen.step = p.step;
                    seen.time = p.time;
                    seen.end_time = p.end_time;
                }
            }
            let frac = if m.state == JobState::Done {
                1.0
            } else if seen.end_time > 0.0 {
                (seen.time / seen.end_time).clamp(0.0, 1.0)
            } else {
                0.0
            };
            bar.set_position((frac * 1000.0) as u64);
            let mut msg = format!(
                "{} step {} t={}/{}",
                m.state,
                seen.step,
                short_f(seen.time),
                short_f(seen.end_time)
            );
            if let Some(c) = seen.counts {
                msg.push_str(&format!(", {}", c.describe()));
            }
            if let Some(e) = seen.eta_s.filter(|e| e.is_finite() && *e >= 0.0) {
                msg.push_str(&format!(" eta {}", format_duration(e as u64)));
            }
            if let Some(r) = seen.rate {
                msg.push_str(&format!(" {r:.0}/s"));
            }
            bar.set_message(msg.clone());
            if plain {
                let line = format!("{} {} {:.1}% {msg}", m.id, m.name, frac * 100.0);
                if last_line.get(id.as_str()) != Some(&line) {
                    println!("{line}");
                    last_line.insert(id.clone(), line);
                }
            }
            if m.state.is_terminal() {
                if m.state == JobState::Done {
                    bar.set_position(1000);
                }
                bar.finish_with_message(format!(
                    "{}{}",
                    m.state,
                    m.state_reason.map(|r| format!(": {r}")).unwrap_or_default()
                ));
            } else {
                open += 1;
            }
        }
        if open == 0 {
            return Ok(ExitCode::SUCCESS);
        }
        std::thread::sleep(Duration::from_millis(a.interval_ms.max(50)));
    }
}

fn console_is_tty() -> bool {
    use std::io::IsTerminal;
    std::io::stderr().is_terminal()
}
