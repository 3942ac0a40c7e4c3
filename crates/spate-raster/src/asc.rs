//! ESRI ASCII grid (`.asc`), read and write.
//!
//! ```text
//! ncols         4
//! nrows         3
//! xllcorner     100.0        (or xllcenter: the centre of the south-west cell)
//! yllcorner     200.0        (or yllcenter)
//! cellsize      2.0          (or dx and dy, as GDAL writes non-square cells)
//! NODATA_value  -9999        (optional)
//! v v v v                    row 1 = the northern row
//! …
//! ```
//! Keywords are case-insensitive and may come in any order. Values may be wrapped over
//! lines any way (only their count matters), each a decimal number or the nodata value.
//! Written values use the shortest form that reads back to the same `f64`.

use crate::{write_atomic, Raster, RasterError, Result};
use std::fmt::Write as _;
use std::path::Path;

/// Reads an ESRI ASCII grid.
pub fn read(path: &Path) -> Result<Raster> {
    let text = std::fs::read_to_string(path).map_err(RasterError::io("cannot read", path))?;
    parse(&text, path)
}

/// Parses the text of an ESRI ASCII grid; `path` is only used in messages.
pub fn parse(text: &str, path: &Path) -> Result<Raster> {
    let err = |line: usize, msg: String| RasterError::malformed(path, format!("line {line}"), msg);
    let mut ncols = None;
    let mut nrows = None;
    let mut x = None; // (value, is_centre)
    let mut y = None;
    let mut cellsize = None;
    let mut dx = None;
    let mut dy = None;
    let mut nodata = None;
    let mut lines = text.lines().enumerate().peekable();
    // header: lines that start with a keyword
    while let Some(&(ln, raw)) = lines.peek() {
        let line = ln + 1;
        let mut it = raw.split_whitespace();
        let Some(key) = it.next() else {
            lines.next();
            continue;
        };
        let k = key.to_ascii_lowercase();
        if !k.starts_with(|c: char| c.is_ascii_alphabetic()) || k == "nan" {
            break; // first data row
        }
        lines.next();
        let val = it.next().ok_or_else(|| {
            err(
                line,
                format!("header keyword `{key}` has no value; expected `{key} <number>`"),
            )
        })?;
        if let Some(extra) = it.next() {
            return Err(err(
                line,
                format!("header line `{}` has an extra field `{extra}`", raw.trim()),
            ));
        }
        let num = |what: &str| -> Result<f64> {
            match val.parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(v),
                _ => Err(err(line, format!("`{key}` is `{val}`, expected {what}"))),
            }
        };
        let count = || -> Result<usize> {
            match val.parse::<usize>() {
                Ok(v) if v > 0 => Ok(v),
                _ => Err(err(
                    line,
                    format!("`{key}` is `{val}`, expected a whole number ≥ 1"),
                )),
            }
        };
        let slot = match k.as_str() {
            "ncols" => {
                ncols = Some(count()?);
                continue;
            }
            "nrows" => {
                nrows = Some(count()?);
                continue;
            }
            "xllcorner" | "xllcenter" | "xllcentre" => &mut x,
            "yllcorner" | "yllcenter" | "yllcentre" => &mut y,
            "cellsize" => {
                let v = num("a cell size > 0")?;
                if v <= 0.0 {
                    return Err(err(line, format!("`cellsize` is {v}, expected > 0")));
                }
                cellsize = Some(v);
                continue;
            }
            "dx" | "dy" => {
                let v = num("a cell size > 0")?;
                if v <= 0.0 {
                    return Err(err(line, format!("`{key}` is {v}, expected > 0")));
                }
                if k == "dx" {
                    dx = Some(v);
                } else {
                    dy = Some(v);
                }
                continue;
            }
            "nodata_value" => {
                nodata = Some(num("a number")?);
                continue;
            }
            _ => {
                return Err(err(
                    line,
                    format!(
                        "unknown header keyword `{key}`; expected ncols, nrows, xllcorner|xllcenter, yllcorner|yllcenter, cellsize (or dx, dy), NODATA_value"
                    ),
                ))
            }
        };
        if slot.is_some() {
            return Err(err(line, format!("`{key}` given twice")));
        }
        *slot = Some((
            num("a coordinate")?,
            k.ends_with("center") || k.ends_with("centre"),
        ));
    }
    let header_end = lines.peek().map_or(text.lines().count(), |l| l.0);
    let missing = |what: &str| err(header_end.max(1), format!("the header has no `{what}`"));
    let ncols = ncols.ok_or_else(|| missing("ncols"))?;
    let nrows = nrows.ok_or_else(|| missing("nrows"))?;
    let (x0, xc) = x.ok_or_else(|| missing("xllcorner or xllcenter"))?;
    let (y0, yc) = y.ok_or_else(|| missing("yllcorner or yllcenter"))?;
    let (dx, dy) = match (cellsize, dx, dy) {
        (Some(c), None, None) => (c, c),
        (None, Some(a), Some(b)) => (a, b),
        (None, None, None) => return Err(missing("cellsize")),
        _ => {
            return Err(err(
                header_end.max(1),
                "give either `cellsize` or both `dx` and `dy`".into(),
            ))
        }
    };
    let total = ncols
        .checked_mul(nrows)
        .filter(|n| *n <= 1usize << 32)
        .ok_or_else(|| err(1, format!("{ncols} × {nrows} cells is too large")))?;
    let mut values = Vec::with_capacity(total);
    let mut last_line = header_end;
    for (ln, raw) in lines {
        let line = ln + 1;
        for tok in raw.split_whitespace() {
            if values.len() == total {
                return Err(err(
                    line,
                    format!(
                        "more values than the header's ncols × nrows = {ncols} × {nrows} = {total} (extra value `{tok}`)"
                    ),
                ));
            }
            let v: f64 = tok.parse().map_err(|_| {
                err(
                    line,
                    format!(
                        "value {} (row {}, column {}) is `{tok}`, not a number",
                        values.len() + 1,
                        values.len() / ncols + 1,
                        values.len() % ncols + 1
                    ),
                )
            })?;
            if v.is_infinite() {
                return Err(err(line, format!("value `{tok}` is not finite")));
            }
            values.push(v);
        }
        last_line = line;
    }
    if values.len() < total {
        return Err(err(
            last_line.max(1),
            format!(
                "the file ends after {} values; the header's ncols × nrows = {ncols} × {nrows} needs {total} (truncated file?)",
                values.len()
            ),
        ));
    }
    Ok(Raster {
        x_min: if xc { x0 - 0.5 * dx } else { x0 },
        y_min: if yc { y0 - 0.5 * dy } else { y0 },
        dx,
        dy,
        ncols,
        nrows,
        nodata,
        values,
    })
}

/// The text of `r` as an ESRI ASCII grid (`xllcorner`/`yllcorner`; `cellsize`, or `dx` and
/// `dy` for non-square cells; NaN values written as the nodata value, `-9999` when the
/// raster has none).
pub fn to_text(r: &Raster) -> String {
    let mut s = String::with_capacity(r.values.len() * 8 + 200);
    let nodata = r.nodata.unwrap_or(-9999.0);
    let _ = writeln!(s, "ncols {}", r.ncols);
    let _ = writeln!(s, "nrows {}", r.nrows);
    let _ = writeln!(s, "xllcorner {:?}", r.x_min);
    let _ = writeln!(s, "yllcorner {:?}", r.y_min);
    if r.dx == r.dy {
        let _ = writeln!(s, "cellsize {:?}", r.dx);
    } else {
        let _ = writeln!(s, "dx {:?}", r.dx);
        let _ = writeln!(s, "dy {:?}", r.dy);
    }
    if r.nodata.is_some() || r.values.iter().any(|v| v.is_nan()) {
        let _ = writeln!(s, "NODATA_value {nodata:?}");
    }
    for row in r.values.chunks(r.ncols.max(1)) {
        for (k, v) in row.iter().enumerate() {
            if k > 0 {
                s.push(' ');
            }
            let v = if v.is_nan() { nodata } else { *v };
            let _ = write!(s, "{v:?}");
        }
        s.push('\n');
    }
    s
}

/// Writes `r` as an ESRI ASCII grid, atomically.
pub fn write(path: &Path, r: &Raster) -> Result<()> {
    r.check(path)?;
    write_atomic(path, to_text(r).as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p() -> &'static Path {
        Path::new("dem.asc")
    }

    #[test]
    fn reads_corner_and_centre_headers() {
        let t = "ncols 3\nnrows 2\nxllcorner 10\nyllcorner 20\ncellsize 5\nNODATA_value -9999\n1 2 3\n4 -9999 6\n";
        let r = parse(t, p()).unwrap();
        assert_eq!(
            (r.ncols, r.nrows, r.x_min, r.y_min, r.dx),
            (3, 2, 10.0, 20.0, 5.0)
        );
        assert_eq!(r.get(0, 0), Some(1.0));
        assert_eq!(r.get(1, 1), None);
        assert_eq!(r.centre(0, 1), (12.5, 22.5));
        let c = "NCOLS 3\nNROWS 2\nXLLCENTER 12.5\nYLLCENTER 22.5\nCELLSIZE 5\n1 2\n3 4 5 6\n";
        let rc = parse(c, p()).unwrap();
        assert_eq!((rc.x_min, rc.y_min), (10.0, 20.0));
        assert_eq!(rc.nodata, None);
    }

    #[test]
    fn round_trips_to_the_same_bits() {
        let mut r = Raster::filled(0.1, -3.3, 0.25, 0.5, 3, 2, Some(-9999.0), 0.0);
        r.values = vec![0.1 + 0.2, 1e-300, -0.0, f64::NAN, 123456.789, 1.0 / 3.0];
        let back = parse(&to_text(&r), p()).unwrap();
        assert_eq!(back.values[0].to_bits(), r.values[0].to_bits());
        assert_eq!(back.values[1], 1e-300);
        assert_eq!(back.values[3], -9999.0);
        assert_eq!(back.get(0, 1), None);
        assert_eq!(back.values[5], 1.0 / 3.0);
        assert_eq!(
            (back.dx, back.dy, back.x_min, back.y_min),
            (0.25, 0.5, 0.1, -3.3)
        );
    }

    #[test]
    fn malformed_grids_say_where_and_what() {
        let head = "ncols 3\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 1\n";
        let e = parse(&format!("{head}1 2 3\n4 5\n"), p())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("dem.asc: line 7")
                && e.contains("ends after 5 values")
                && e.contains("needs 6"),
            "{e}"
        );
        let e = parse(&format!("{head}1 2 3\n4 5 6 7\n"), p())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("line 7") && e.contains("more values") && e.contains("`7`"),
            "{e}"
        );
        let e = parse(&format!("{head}1 2 x3\n4 5 6\n"), p())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("line 6")
                && e.contains("`x3`, not a number")
                && e.contains("row 1, column 3"),
            "{e}"
        );
        let e = parse("ncols 3\nnrows two\n", p()).unwrap_err().to_string();
        assert!(e.contains("line 2") && e.contains("whole number"), "{e}");
        let e = parse(
            "ncols 3\nnrows 2\nxllcorner 0\ncellsize 1\n1 2 3 4 5 6\n",
            p(),
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("yllcorner or yllcenter"), "{e}");
        let e = parse(
            "ncols 1\nnrows 1\nxllcorner 0\nyllcorner 0\ncellsize -1\n0\n",
            p(),
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("line 5") && e.contains("> 0"), "{e}");
    }
}
