//! Hydrographs of open boundaries: a discharge series `t, Q` at an inflow and a stage series
//! `t, level` at an outflow, converted to the `[t, depth, velocity]` rows the open
//! boundaries take.

use crate::error::SceneError;
use crate::format::DepthRule;
use crate::table::{read_rows_with_header, row_error};
use std::path::Path;

/// Reads a two-column series with increasing times that covers `[0, end_time]`.
fn read_covering(
    path: &Path,
    names: &[&str; 2],
    end_time: f64,
) -> Result<Vec<(usize, [f64; 2])>, SceneError> {
    let rows = read_rows_with_header(path, names)?;
    let mut out: Vec<(usize, [f64; 2])> = Vec::with_capacity(rows.len());
    for (line, v) in rows {
        if let Some((_, prev)) = out.last() {
            if v[0] <= prev[0] {
                return Err(row_error(
                    path,
                    line,
                    format!(
                        "column 1 (t) = {} must be later than the row before ({})",
                        v[0], prev[0]
                    ),
                ));
            }
        }
        out.push((line, [v[0], v[1]]));
    }
    let (Some(first), Some(last)) = (out.first(), out.last()) else {
        return Err(row_error(path, 1, "has no rows".into()));
    };
    if first.1[0] > 0.0 {
        return Err(row_error(
            path,
            first.0,
            format!(
                "the first time {} s is after the start of the run (0 s); the hydrograph must cover the whole run",
                first.1[0]
            ),
        ));
    }
    if last.1[0] < end_time {
        return Err(row_error(
            path,
            last.0,
            format!(
                "the last time {} s is before the scene's end time {end_time} s; the hydrograph must cover the whole run",
                last.1[0]
            ),
        ));
    }
    Ok(out)
}

/// Depth and velocity `(d, u)` of a discharge per unit width `q > 0` by `rule`.
pub fn depth_velocity(q: f64, g: f64, rule: &DepthRule) -> (f64, f64) {
    let d = match rule {
        DepthRule::Critical => (q * q / g).cbrt(),
        DepthRule::Normal { manning, slope } => (q * manning / slope.sqrt()).powf(0.6),
    };
    (d, q / d)
}

/// An inflow discharge hydrograph (`t, Q` in s and m³/s) over a boundary of `width` metres
/// as `[t, depth, velocity]` rows.
pub fn discharge(
    path: &Path,
    end_time: f64,
    width: f64,
    g: f64,
    rule: &DepthRule,
) -> Result<Vec<[f64; 3]>, SceneError> {
    let rows = read_covering(path, &["t", "Q"], end_time)?;
    rows.into_iter()
        .map(|(line, [t, q])| {
            if q <= 0.0 {
                return Err(row_error(
                    path,
                    line,
                    format!(
                        "column 2 (Q) = {q} m³/s must be > 0 (an open inflow needs water; start the hydrograph at a small base flow)"
                    ),
                ));
            }
            let (d, u) = depth_velocity(q / width, g, rule);
            Ok([t, d, u])
        })
        .collect()
}

/// An outflow stage hydrograph (`t, level`) over a bed at elevation `bed` as
/// `[t, depth, 0]` rows.
pub fn stage(path: &Path, end_time: f64, bed: f64) -> Result<Vec<[f64; 3]>, SceneError> {
    let rows = read_covering(path, &["t", "level"], end_time)?;
    rows.into_iter()
        .map(|(line, [t, level])| {
            if level <= bed {
                return Err(row_error(
                    path,
                    line,
                    format!(
                        "column 2 (level) = {level} m is not above the bed at the boundary ({bed} m); the depth must be > 0"
                    ),
                ));
            }
            Ok([t, level - bed, 0.0])
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn critical_and_normal_depth_deliver_the_discharge() {
        let (d, u) = depth_velocity(2.0, 9.81, &DepthRule::Critical);
        assert!((d * u - 2.0).abs() < 1e-12);
        assert!((u - (9.81 * d).sqrt()).abs() < 1e-12, "Froude 1");
        let rule = DepthRule::Normal {
            manning: 0.03,
            slope: 0.001,
        };
        let (d, u) = depth_velocity(2.0, 9.81, &rule);
        assert!((d * u - 2.0).abs() < 1e-12);
        // Manning: q = d^(5/3) √S / n
        assert!((d.powf(5.0 / 3.0) * 0.001f64.sqrt() / 0.03 - 2.0).abs() < 1e-9);
    }

    #[test]
    fn hydrographs_must_cover_the_run() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("q.csv");
        std::fs::write(&p, "t,Q\n0,1\n10,5\n").unwrap();
        let rows = discharge(&p, 10.0, 2.0, 9.81, &DepthRule::Critical).unwrap();
        assert_eq!(rows.len(), 2);
        let e = discharge(&p, 20.0, 2.0, 9.81, &DepthRule::Critical)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("q.csv:3") && e.contains("before the scene's end time 20"),
            "{e}"
        );
        std::fs::write(&p, "t,Q\n1,1\n10,5\n").unwrap();
        let e = discharge(&p, 5.0, 2.0, 9.81, &DepthRule::Critical)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("q.csv:2") && e.contains("after the start"),
            "{e}"
        );
        std::fs::write(&p, "t,level\n0,1.5\n10,0.9\n").unwrap();
        let e = stage(&p, 10.0, 1.0).unwrap_err().to_string();
        assert!(e.contains(":3") && e.contains("not above the bed"), "{e}");
    }
}
