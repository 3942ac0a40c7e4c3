//! Bottom particles from a text file (the guide's bed file: `x [y] b n h_b area` per row).

use crate::error::SceneError;
use crate::table::{read_rows, row_error};
use spate_sph::{BottomParticles, Vector};
use std::path::Path;

/// Read a bed file into `out`. Rows are `x b n h_b length` (1-D) or `x y b n h_b area` (2-D),
/// separated by whitespace or commas; blank lines and `#` comments are skipped; a first line
/// holding a single integer (the SWE-SPHysics row count) is checked against the rows read.
pub fn read<const D: usize>(path: &Path, out: &mut BottomParticles<D>) -> Result<(), SceneError> {
    let names: &[&str] = if D == 1 {
        &["x", "elevation", "manning", "h_b", "length"]
    } else {
        &["x", "y", "elevation", "manning", "h_b", "area"]
    };
    let err = |line: usize, message: String| row_error(path, line, message);
    for (line, v) in read_rows(path, names)? {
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
    if out.is_empty() {
        return Err(err(1, "has no bottom particles".into()));
    }
    Ok(())
}
