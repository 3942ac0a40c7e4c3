//! Time series of an open boundary (the guide's `*_obc` files: `t depth velocity` per row).

use crate::error::SceneError;
use crate::table::{read_rows, row_error};
use std::path::Path;

/// Read a boundary series: rows `[t, depth, velocity]` with increasing times, depths > 0, and
/// a last time at or after `end_time` (the run must never run past its data).
pub fn read(path: &Path, end_time: f64) -> Result<Vec<[f64; 3]>, SceneError> {
    let rows = read_rows(path, &["t", "depth", "velocity"])?;
    let mut out: Vec<[f64; 3]> = Vec::with_capacity(rows.len());
    for (line, v) in &rows {
        if v[1] <= 0.0 {
            return Err(row_error(
                path,
                *line,
                format!("column 2 (depth) = {} must be > 0", v[1]),
            ));
        }
        if let Some(prev) = out.last() {
            if v[0] <= prev[0] {
                return Err(row_error(
                    path,
                    *line,
                    format!(
                        "column 1 (t) = {} must be later than the row before ({})",
                        v[0], prev[0]
                    ),
                ));
            }
        }
        out.push([v[0], v[1], v[2]]);
    }
    match out.last() {
        None => Err(row_error(path, 1, "has no rows".into())),
        Some(last) if last[0] < end_time => Err(row_error(
            path,
            rows.last().map_or(1, |r| r.0),
            format!(
                "the last time {} s is before the scene's end time {end_time} s; the series must cover the whole run",
                last[0]
            ),
        )),
        Some(_) => Ok(out),
    }
}
