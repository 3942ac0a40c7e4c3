//! Bottom particles from a text file (the guide's bed file: `x [y] b n h_b area` per row).

use crate::error::SceneError;
use spate_sph::{BottomParticles, Vector};
use std::path::Path;

/// Read a bed file into `out`. Rows are `x b n h_b length` (1-D) or `x y b n h_b area` (2-D),
/// separated by whitespace or commas; blank lines and `#` comments are skipped; a first line
/// holding a single integer (the SWE-SPHysics row count) is checked against the rows read.
pub fn read<const D: usize>(path: &Path, out: &mut BottomParticles<D>) -> Result<(), SceneError> {
    let text = std::fs::read_to_string(path).map_err(|source| SceneError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    let cols = D + 4;
    let names: &[&str] = if D == 1 {
        &["x", "elevation", "manning", "h_b", "length"]
    } else {
        &["x", "y", "elevation", "manning", "h_b", "area"]
    };
    let err = |line: usize, message: String| SceneError::BedFile {
        path: path.to_path_buf(),
        line,
        message,
    };
    let mut declared: Option<(usize, usize)> = None;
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
        if fields.len() == 1 && out.is_empty() && declared.is_none() {
            if let Ok(n) = fields[0].parse::<usize>() {
                declared = Some((n, line));
                continue;
            }
        }
        if fields.len() != cols {
            return Err(err(
                line,
                format!(
                    "has {} columns, expected {cols} ({}) for a {D}-D scene",
                    fields.len(),
                    names.join(" ")
                ),
            ));
        }
        let mut v = [0.0f64; 6];
        for (k, f) in fields.iter().enumerate() {
            let x: f64 = f.parse().map_err(|_| {
                err(
                    line,
                    format!("column {} ({}) is `{f}`, not a number", k + 1, names[k]),
                )
            })?;
            if !x.is_finite() {
                return Err(err(
                    line,
                    format!("column {} ({}) is not finite", k + 1, names[k]),
                ));
            }
            v[k] = x;
        }
        let (n, h, a) = (v[D + 1], v[D + 2], v[D + 3]);
        if n < 0.0 {
            return Err(err(
                line,
                format!("column {} (manning) = {n} must be ≥ 0", D + 2),
            ));
        }
        if h <= 0.0 {
            return Err(err(
                line,
                format!("column {} (h_b) = {h} must be > 0", D + 3),
            ));
        }
        if a <= 0.0 {
            return Err(err(
                line,
                format!("column {} ({}) = {a} must be > 0", D + 4, names[D + 3]),
            ));
        }
        out.x
            .push(Vector::<D>::from_iterator(v[..D].iter().copied()));
        out.elevation.push(v[D]);
        out.manning.push(n);
        out.h.push(h);
        out.area.push(a);
    }
    if let Some((n, line)) = declared {
        if n != out.len() {
            return Err(err(
                line,
                format!("declares {n} rows but the file has {}", out.len()),
            ));
        }
    }
    if out.is_empty() {
        return Err(err(1, "has no bottom particles".into()));
    }
    Ok(())
}
