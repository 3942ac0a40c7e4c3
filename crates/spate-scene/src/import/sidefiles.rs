//! The files a case names: the bed profile (`read_bedProfile`: a row count, then rows
//! `x y b n h_b V`) and an open boundary's series (`open_boundary`: a row count, then rows
//! `t d u`). They are checked here, with the file and line in every message, and re-written
//! in Spate's layout (shortest round-trip decimal, so every value reads back to the same bits).

use super::reader::{parse_int, parse_real};
use super::ImportError;
use std::fmt::Write;
use std::path::Path;

/// Rows of a counted table: the first non-blank line holds the row count `N`, then `N` rows
/// of `names.len()` reals (the first fields of each line; the rest of a line is ignored, as a
/// Fortran list-directed read of one record does).
fn counted_rows(
    file: &Path,
    text: &str,
    names: &[&str],
) -> Result<Vec<(usize, Vec<f64>)>, ImportError> {
    let bad = |line: usize, value: &str, expected: String| ImportError::Line {
        file: file.to_path_buf(),
        line,
        value: value.to_string(),
        expected,
    };
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(k, l)| (k + 1, l))
        .filter(|(_, l)| !l.trim().is_empty());
    let last_line = text.lines().count();
    let Some((cl, count_line)) = lines.next() else {
        return Err(ImportError::Truncated {
            file: file.to_path_buf(),
            last_line,
            expected: "the number of rows".into(),
        });
    };
    let first = count_line.split_whitespace().next().unwrap_or("");
    let count = match parse_int(first) {
        Some(n) if n > 0 => n as usize,
        _ => {
            return Err(bad(
                cl,
                first,
                format!(
                "the row count (first line): expected a positive integer, then that many rows `{}`",
                names.join(" ")
            ),
            ))
        }
    };
    let mut rows = Vec::with_capacity(count);
    for (line, l) in lines {
        let fields: Vec<&str> = l
            .split(|c: char| c.is_whitespace() || c == ',')
            .filter(|s| !s.is_empty())
            .collect();
        if rows.len() == count {
            return Err(bad(
                line,
                fields.first().copied().unwrap_or(""),
                format!(
                    "a row after the {count} rows declared on line {cl}: remove it or correct the count"
                ),
            ));
        }
        if fields.len() < names.len() {
            return Err(bad(
                line,
                l.trim(),
                format!(
                    "row {} of {count}: expected {} numbers `{}`",
                    rows.len() + 1,
                    names.len(),
                    names.join(" ")
                ),
            ));
        }
        let mut v = Vec::with_capacity(names.len());
        for (k, f) in fields.iter().take(names.len()).enumerate() {
            match parse_real(f) {
                Some(x) => v.push(x),
                None => {
                    return Err(bad(
                        line,
                        f,
                        format!(
                            "column {} ({}) of row {}: expected a real number",
                            k + 1,
                            names[k],
                            rows.len() + 1
                        ),
                    ))
                }
            }
        }
        rows.push((line, v));
    }
    if rows.len() < count {
        return Err(ImportError::Truncated {
            file: file.to_path_buf(),
            last_line,
            expected: format!(
                "row {} of the {count} declared on line {cl} (`{}`)",
                rows.len() + 1,
                names.join(" ")
            ),
        });
    }
    Ok(rows)
}

/// A checked 2-D bed profile.
#[derive(Debug)]
pub struct BedProfile {
    /// Spate's bed file text.
    pub text: String,
    /// Rows read.
    pub rows: usize,
    /// Whether any bottom particle has a Manning coefficient above zero.
    pub has_friction: bool,
}

/// Check a 2-D bed profile and re-write it as a Spate bed file (`x y b n h_b area`).
pub fn bed_profile(file: &Path, text: &str, source_name: &str) -> Result<BedProfile, ImportError> {
    let names = ["x", "y", "b", "n", "h_b", "V"];
    let rows = counted_rows(file, text, &names)?;
    let mut out = String::with_capacity(text.len() + 200);
    let _ = writeln!(out, "{}", rows.len());
    let _ = writeln!(
        out,
        "# bed profile `{source_name}` imported from a SWE-SPHysics case: x y b manning h_b area"
    );
    let mut has_friction = false;
    for (line, v) in &rows {
        for (k, valid) in [(3, "≥ 0"), (4, "> 0"), (5, "> 0")] {
            let ok = if k == 3 { v[k] >= 0.0 } else { v[k] > 0.0 };
            if !ok {
                return Err(ImportError::Line {
                    file: file.to_path_buf(),
                    line: *line,
                    value: v[k].to_string(),
                    expected: format!("column {} ({}): must be {valid}", k + 1, names[k]),
                });
            }
        }
        has_friction |= v[3] > 0.0;
        let _ = writeln!(out, "{} {} {} {} {} {}", v[0], v[1], v[2], v[3], v[4], v[5]);
    }
    Ok(BedProfile {
        text: out,
        rows: rows.len(),
        has_friction,
    })
}

/// A checked open-boundary series.
#[derive(Debug)]
pub struct Series {
    /// Spate's series file text.
    pub text: String,
    /// Last time in the file (s).
    pub last_time: f64,
    /// Whether a row holding the last values was appended at the end time.
    pub extended_to: Option<f64>,
}

/// Check an open-boundary series (`t d u`, times increasing, depths > 0) and re-write it in
/// Spate's series layout. The reference's `interp` keeps the last value it computed once the
/// time passes the last row; Spate's series must cover the run, so a series that ends before
/// `end_time` gets one more row at `end_time` holding its last depth and velocity.
pub fn series(
    file: &Path,
    text: &str,
    source_name: &str,
    end_time: f64,
) -> Result<Series, ImportError> {
    let names = ["t", "d", "u"];
    let rows = counted_rows(file, text, &names)?;
    let mut prev: Option<f64> = None;
    for (line, v) in &rows {
        let bad = |k: usize, expected: String| ImportError::Line {
            file: file.to_path_buf(),
            line: *line,
            value: v[k].to_string(),
            expected,
        };
        if v[1] <= 0.0 {
            return Err(bad(1, "column 2 (d, water depth): must be > 0".into()));
        }
        if let Some(p) = prev {
            if v[0] <= p {
                return Err(bad(
                    0,
                    format!("column 1 (t): must be later than the row before ({p} s)"),
                ));
            }
        }
        prev = Some(v[0]);
    }
    let last = &rows[rows.len() - 1].1;
    let extended_to = (last[0] < end_time).then_some(end_time);
    let n = rows.len() + usize::from(extended_to.is_some());
    let mut out = String::with_capacity(text.len() + 200);
    let _ = writeln!(out, "{n}");
    let _ = writeln!(
        out,
        "# open-boundary series `{source_name}` imported from a SWE-SPHysics case: t depth velocity"
    );
    for (_, v) in &rows {
        let _ = writeln!(out, "{} {} {}", v[0], v[1], v[2]);
    }
    if let Some(t) = extended_to {
        let _ = writeln!(
            out,
            "# held: the reference keeps the last value after the series ends"
        );
        let _ = writeln!(out, "{t} {} {}", last[1], last[2]);
    }
    Ok(Series {
        text: out,
        last_time: last[0],
        extended_to,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bed_profile_round_trips_and_checks_count() {
        let p = Path::new("bed");
        let b = bed_profile(
            p,
            "2\n0 0 0.1 0.025 0.0168 1.96E-4\n1. 0 .2 0 0.0168 1.96e-4\n",
            "bed",
        )
        .unwrap();
        assert_eq!(b.rows, 2);
        assert!(b.has_friction);
        assert!(
            b.text.contains("\n1 0 0.2 0 0.0168 0.000196\n"),
            "{}",
            b.text
        );
        match bed_profile(p, "3\n0 0 0.1 0.025 0.0168 1.96E-4\n", "bed") {
            Err(ImportError::Truncated { expected, .. }) => {
                assert!(expected.contains("row 2 of the 3"), "{expected}")
            }
            other => panic!("{other:?}"),
        }
        match bed_profile(p, "1\n0 0 0.1 0.025 0 1\n", "bed") {
            Err(ImportError::Line { line, expected, .. }) => {
                assert_eq!(line, 2);
                assert!(expected.contains("h_b"), "{expected}");
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn series_is_held_to_the_end_time() {
        let p = Path::new("obc");
        let s = series(p, "2\n0. 0.1 0\n1.0 0.2 0\n", "obc", 1.5).unwrap();
        assert_eq!(s.extended_to, Some(1.5));
        assert!(s.text.starts_with("3\n"));
        assert!(s.text.ends_with("1.5 0.2 0\n"), "{}", s.text);
        assert!(series(p, "2\n0. 0.1 0\n0. 0.2 0\n", "obc", 1.0).is_err());
        assert!(series(p, "2\n0. 0.1 0\n1. 0 0\n", "obc", 1.0).is_err());
    }
}
