//! Wall-clock and process CPU time of a piece of work.

use std::time::Instant;

/// CPU time (user + system) consumed so far by the whole process, all threads, in seconds,
/// from `getrusage(RUSAGE_SELF)`.
pub fn process_cpu_seconds() -> f64 {
    // SAFETY: `getrusage` only writes into the zeroed struct we pass; RUSAGE_SELF is valid.
    let mut ru: libc::rusage = unsafe { std::mem::zeroed() };
    let rc = unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut ru) };
    if rc != 0 {
        return f64::NAN;
    }
    let tv = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    tv(ru.ru_utime) + tv(ru.ru_stime)
}

/// A stopwatch over wall time and process CPU time.
pub struct Stopwatch {
    wall: Instant,
    cpu: f64,
}

/// Elapsed wall and CPU seconds.
#[derive(Clone, Copy, Debug, Default)]
pub struct Elapsed {
    /// Wall-clock seconds.
    pub wall: f64,
    /// Process CPU seconds (user + system, all threads).
    pub cpu: f64,
}

impl Stopwatch {
    /// Start measuring now.
    pub fn start() -> Self {
        Stopwatch {
            wall: Instant::now(),
            cpu: process_cpu_seconds(),
        }
    }

    /// Time since [`Stopwatch::start`].
    pub fn elapsed(&self) -> Elapsed {
        Elapsed {
            wall: self.wall.elapsed().as_secs_f64(),
            cpu: process_cpu_seconds() - self.cpu,
        }
    }
}

/// The 1-minute load average of the machine (from /proc/loadavg), if readable.
pub fn load_average() -> Option<String> {
    let s = std::fs::read_to_string("/proc/loadavg").ok()?;
    Some(s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
}
