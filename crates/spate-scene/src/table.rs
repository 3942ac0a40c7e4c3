//! Numeric text tables (bed files, boundary series): one row per line, whitespace or comma
//! separated, `#` comments, an optional first line holding only the row count.

use crate::error::SceneError;
use std::path::Path;

/// Read every row of `path` as `names.len()` finite numbers. Returns `(line, values)` per row.
/// Errors name the file, the line and the column (number and name).
pub fn read_rows(path: &Path, names: &[&str]) -> Result<Vec<(usize, Vec<f64>)>, SceneError> {
    read_table(path, names, false)
}

/// [`read_rows`] for CSV files that may start with a header line naming the columns (e.g.
/// `t,Q`): a first line with `names.len()` fields that are not all numbers is skipped.
pub fn read_rows_with_header(
    path: &Path,
    names: &[&str],
) -> Result<Vec<(usize, Vec<f64>)>, SceneError> {
    read_table(path, names, true)
}

fn read_table(
    path: &Path,
    names: &[&str],
    header: bool,
) -> Result<Vec<(usize, Vec<f64>)>, SceneError> {
    let text = std::fs::read_to_string(path).map_err(|source| SceneError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    let cols = names.len();
    let mut rows = Vec::new();
    let mut declared: Option<(usize, usize)> = None;
    let mut first = true;
    for (ln, raw) in text.lines().enumerate() {
        let line = ln + 1;
        let body = raw.split('#').next().unwrap_or("").trim();
        if body.is_empty() {
            continue;
        }
        let fields: Vec<&str> = body
            .split(|c: char| c == ',' || c.is_whitespace())
            .filter(|s| !s.is_empty())
            .collect();
        let is_first = std::mem::replace(&mut first, false);
        if header
            && is_first
            && fields.len() == cols
            && fields.iter().any(|f| f.parse::<f64>().is_err())
        {
            continue; // the header line naming the columns
        }
        if fields.len() == 1 && rows.is_empty() && declared.is_none() {
            if let Ok(n) = fields[0].parse::<usize>() {
                declared = Some((n, line));
                continue;
            }
        }
        if fields.len() != cols {
            return Err(row_error(
                path,
                line,
                format!(
                    "has {} columns, expected {cols} ({})",
                    fields.len(),
                    names.join(" ")
                ),
            ));
        }
        let mut v = Vec::with_capacity(cols);
        for (k, f) in fields.iter().enumerate() {
            let x: f64 = f.parse().map_err(|_| {
                row_error(
                    path,
                    line,
                    format!("column {} ({}) is `{f}`, not a number", k + 1, names[k]),
                )
            })?;
            if !x.is_finite() {
                return Err(row_error(
                    path,
                    line,
                    format!("column {} ({}) is not finite", k + 1, names[k]),
                ));
            }
            v.push(x);
        }
        rows.push((line, v));
    }
    if let Some((n, line)) = declared {
        if n != rows.len() {
            return Err(row_error(
                path,
                line,
                format!("declares {n} rows but the file has {}", rows.len()),
            ));
        }
    }
    Ok(rows)
}

/// The error for a malformed row.
pub fn row_error(path: &Path, line: usize, message: String) -> SceneError {
    SceneError::DataFile {
        path: path.to_path_buf(),
        line,
        message,
    }
}
