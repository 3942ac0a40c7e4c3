//! Wall-clock timestamps (RFC 3339, UTC, milliseconds) and human durations (`23h30m`).

use std::fmt;
use std::time::{SystemTime, UNIX_EPOCH};

use serde::{Deserialize, Deserializer, Serialize, Serializer};

use crate::error::JobsError;

/// A UTC wall-clock instant with millisecond resolution, stored in manifests as RFC 3339
/// (`2026-12-14T04:12:00.123Z`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Timestamp {
    /// Milliseconds since the Unix epoch.
    pub unix_ms: i64,
}

impl Timestamp {
    /// The current time.
    pub fn now() -> Self {
        let ms = match SystemTime::now().duration_since(UNIX_EPOCH) {
            Ok(d) => d.as_millis() as i64,
            Err(e) => -(e.duration().as_millis() as i64),
        };
        Timestamp { unix_ms: ms }
    }

    /// Seconds elapsed from `self` to `later` (may be negative).
    pub fn seconds_until(&self, later: Timestamp) -> f64 {
        (later.unix_ms - self.unix_ms) as f64 / 1000.0
    }

    /// Parses `YYYY-MM-DDTHH:MM:SS[.fff]Z`.
    pub fn parse(s: &str) -> Option<Self> {
        let b = s.as_bytes();
        if b.len() < 20
            || b[4] != b'-'
            || b[7] != b'-'
            || b[10] != b'T'
            || b[13] != b':'
            || b[16] != b':'
        {
            return None;
        }
        let num = |r: std::ops::Range<usize>| -> Option<i64> { s.get(r)?.parse().ok() };
        let (y, mo, d) = (num(0..4)?, num(5..7)?, num(8..10)?);
        let (h, mi, se) = (num(11..13)?, num(14..16)?, num(17..19)?);
        let rest = s.get(19..)?;
        let (frac, z) = match rest.strip_prefix('.') {
            Some(r) => {
                let end = r.find(|c: char| !c.is_ascii_digit())?;
                let digits = &r[..end];
                let mut ms: i64 = 0;
                for (i, c) in digits.chars().take(3).enumerate() {
                    ms += (c as i64 - '0' as i64) * [100, 10, 1][i];
                }
                (ms, &r[end..])
            }
            None => (0, rest),
        };
        if z != "Z"
            || !(1..=12).contains(&mo)
            || !(1..=31).contains(&d)
            || h > 23
            || mi > 59
            || se > 60
        {
            return None;
        }
        let days = days_from_civil(y, mo, d);
        Some(Timestamp {
            unix_ms: ((days * 86400 + h * 3600 + mi * 60 + se) * 1000) + frac,
        })
    }
}

impl fmt::Display for Timestamp {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let secs = self.unix_ms.div_euclid(1000);
        let ms = self.unix_ms.rem_euclid(1000);
        let days = secs.div_euclid(86400);
        let sod = secs.rem_euclid(86400);
        let (y, m, d) = civil_from_days(days);
        write!(
            f,
            "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}.{ms:03}Z",
            sod / 3600,
            (sod / 60) % 60,
            sod % 60
        )
    }
}

impl Serialize for Timestamp {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

impl<'de> Deserialize<'de> for Timestamp {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = String::deserialize(d)?;
        Timestamp::parse(&s).ok_or_else(|| {
            serde::de::Error::custom(format!(
                "invalid timestamp {s:?}, expected RFC 3339 UTC like 2026-01-31T12:00:00.000Z"
            ))
        })
    }
}

// Howard Hinnant's civil-date algorithms (public domain).
fn days_from_civil(y: i64, m: i64, d: i64) -> i64 {
    let y = if m <= 2 { y - 1 } else { y };
    let era = y.div_euclid(400);
    let yoe = y - era * 400;
    let mp = (m + 9) % 12;
    let doy = (153 * mp + 2) / 5 + d - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    era * 146097 + doe - 719468
}

fn civil_from_days(z: i64) -> (i64, i64, i64) {
    let z = z + 719468;
    let era = z.div_euclid(146097);
    let doe = z - era * 146097;
    let yoe = (doe - doe / 1460 + doe / 36524 - doe / 146096) / 365;
    let y = yoe + era * 400;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    (if m <= 2 { y + 1 } else { y }, m, d)
}

/// Parses a human duration into whole seconds: `23h30m`, `30m`, `90s`, `2d`, `1h5m30s`, a plain
/// number of seconds (`3600`), or Slurm-style `HH:MM:SS` / `MM:SS`.
pub fn parse_duration(s: &str) -> Result<u64, JobsError> {
    let bad = |why: &str| {
        JobsError::Invalid(format!(
            "invalid duration {s:?}: {why} (examples: 23h30m, 30m, 90s, 2d, 01:30:00)"
        ))
    };
    let t = s.trim();
    if t.is_empty() {
        return Err(bad("empty"));
    }
    if t.contains(':') {
        let parts: Vec<&str> = t.split(':').collect();
        if parts.len() > 3 {
            return Err(bad("too many ':'"));
        }
        let mut total: u64 = 0;
        for p in parts {
            let v: u64 = p.parse().map_err(|_| bad("not a number between ':'"))?;
            total = total
                .checked_mul(60)
                .and_then(|x| x.checked_add(v))
                .ok_or_else(|| bad("too large"))?;
        }
        return Ok(total);
    }
    if let Ok(v) = t.parse::<u64>() {
        return Ok(v);
    }
    let mut total: u64 = 0;
    let mut num = String::new();
    let mut seen_unit = false;
    for c in t.chars() {
        if c.is_ascii_digit() {
            num.push(c);
            continue;
        }
        let mult = match c {
            'd' => 86400,
            'h' => 3600,
            'm' => 60,
            's' => 1,
            _ => return Err(bad(&format!("unknown unit '{c}'"))),
        };
        if num.is_empty() {
            return Err(bad("a unit without a number"));
        }
        let v: u64 = num.parse().map_err(|_| bad("number too large"))?;
        total = v
            .checked_mul(mult)
            .and_then(|x| total.checked_add(x))
            .ok_or_else(|| bad("too large"))?;
        num.clear();
        seen_unit = true;
    }
    if !num.is_empty() || !seen_unit {
        return Err(bad("a number without a unit at the end"));
    }
    Ok(total)
}

/// Formats seconds as a short human duration (`1h05m`, `3m20s`, `45s`, `2d03h`).
pub fn format_duration(secs: u64) -> String {
    let (d, h, m, s) = (
        secs / 86400,
        (secs / 3600) % 24,
        (secs / 60) % 60,
        secs % 60,
    );
    if d > 0 {
        format!("{d}d{h:02}h")
    } else if h > 0 {
        format!("{h}h{m:02}m")
    } else if m > 0 {
        format!("{m}m{s:02}s")
    } else {
        format!("{s}s")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn timestamps_round_trip() {
        for ms in [0i64, 1_765_000_000_123, 951_782_400_000, -86_400_000] {
            let t = Timestamp { unix_ms: ms };
            let s = t.to_string();
            assert_eq!(Timestamp::parse(&s), Some(t), "{s}");
        }
        assert_eq!(
            Timestamp { unix_ms: 0 }.to_string(),
            "1970-01-01T00:00:00.000Z"
        );
        assert_eq!(
            Timestamp::parse("2000-02-29T00:00:00Z").map(|t| t.unix_ms),
            Some(951_782_400_000)
        );
        assert!(Timestamp::parse("yesterday").is_none());
    }

    #[test]
    fn durations() {
        assert_eq!(parse_duration("23h30m").ok(), Some(84600));
        assert_eq!(parse_duration("30m").ok(), Some(1800));
        assert_eq!(parse_duration("90").ok(), Some(90));
        assert_eq!(parse_duration("1d2h3m4s").ok(), Some(93784));
        assert_eq!(parse_duration("01:30:00").ok(), Some(5400));
        assert_eq!(parse_duration("2:05").ok(), Some(125));
        for bad in ["", "h", "5x", "10m5", "1:2:3:4", "99999999999999999999d"] {
            assert!(parse_duration(bad).is_err(), "{bad}");
        }
        assert_eq!(format_duration(3900), "1h05m");
        assert_eq!(format_duration(45), "45s");
    }
}
