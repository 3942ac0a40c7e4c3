//! Rasters written by Spate read back by GDAL (`gdalinfo -json`, `gdal_translate` from
//! Debian's `gdal-bin`), and rasters written by GDAL read by Spate: the same values, nodata,
//! origin and cell size.
//!
//! Skipped with a printed `SKIPPED:` line when `gdalinfo` is not installed, unless
//! `SPATE_REQUIRE_GDAL=1`, which turns the skip into a failure (CI sets it).

use spate_raster::{Format, Raster};
use std::path::Path;
use std::process::Command;

fn gdal_available(test: &str) -> bool {
    let ok = Command::new("gdalinfo")
        .arg("--version")
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false);
    if !ok {
        if std::env::var("SPATE_REQUIRE_GDAL").as_deref() == Ok("1") {
            panic!(
                "{test}: gdalinfo not found and SPATE_REQUIRE_GDAL=1 (apt-get install gdal-bin)"
            );
        }
        println!("SKIPPED: {test}: gdalinfo not found (apt-get install gdal-bin; set SPATE_REQUIRE_GDAL=1 to make this a failure)");
    }
    ok
}

/// Runs a GDAL tool. GDAL reads an ESRI ASCII grid with decimals as Float32 unless told
/// otherwise; `AAIGRID_DATATYPE=Float64` keeps the full doubles.
fn run(cmd: &str, args: &[&str]) -> String {
    let out = Command::new(cmd)
        .args(["--config", "AAIGRID_DATATYPE", "Float64"])
        .args(args)
        .output()
        .unwrap_or_else(|e| panic!("cannot run {cmd}: {e}"));
    assert!(
        out.status.success(),
        "{cmd} {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// A test raster with irregular values, a nodata cell, non-square cells and a far origin.
fn sample() -> Raster {
    let mut r = Raster::filled(352_000.5, 6_100_100.25, 2.0, 2.5, 7, 5, Some(-9999.0), 0.0);
    for (k, v) in r.values.iter_mut().enumerate() {
        *v = (k as f64 * 0.37).sin() * 10.0 + 1.0 / 3.0;
    }
    r.values[8] = -9999.0;
    r
}

/// `(geoTransform, nodata, size)` from `gdalinfo -json`.
fn gdalinfo(path: &Path) -> serde_json_lite::Info {
    serde_json_lite::parse(&run("gdalinfo", &["-json", path.to_str().unwrap()]))
}

/// A few fields of `gdalinfo -json` by plain text search (no JSON crate needed here).
mod serde_json_lite {
    pub struct Info {
        pub geo_transform: Vec<f64>,
        pub size: Vec<f64>,
        pub nodata: Option<f64>,
    }

    fn numbers_after(text: &str, key: &str) -> Vec<f64> {
        let Some(at) = text.find(key) else {
            return Vec::new();
        };
        let rest = &text[at + key.len()..];
        let open = rest.find('[').expect("array");
        let close = rest.find(']').expect("array end");
        rest[open + 1..close]
            .split(',')
            .filter_map(|s| s.trim().parse().ok())
            .collect()
    }

    pub fn parse(text: &str) -> Info {
        let nodata = text.find("\"noDataValue\":").map(|at| {
            let rest = &text[at + 14..];
            let end = rest.find([',', '\n', '}']).unwrap();
            rest[..end].trim().parse().expect("nodata number")
        });
        Info {
            geo_transform: numbers_after(text, "\"geoTransform\":"),
            size: numbers_after(text, "\"size\":"),
            nodata,
        }
    }
}

fn check_info(path: &Path, r: &Raster) {
    let info = gdalinfo(path);
    assert_eq!(info.size, vec![r.ncols as f64, r.nrows as f64], "{path:?}");
    let gt = &info.geo_transform;
    assert_eq!(gt.len(), 6, "{path:?}: {gt:?}");
    assert!((gt[0] - r.x_min).abs() < 1e-6, "origin x {gt:?}");
    assert!((gt[3] - r.y_max()).abs() < 1e-6, "origin y {gt:?}");
    assert!(
        (gt[1] - r.dx).abs() < 1e-12 && (gt[5] + r.dy).abs() < 1e-12,
        "cell {gt:?}"
    );
    assert_eq!((gt[2], gt[4]), (0.0, 0.0));
    assert_eq!(info.nodata, r.nodata, "{path:?}");
}

#[test]
fn gdal_reads_what_spate_writes() {
    if !gdal_available("gdal_reads_what_spate_writes") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let r = sample();
    for (name, fmt) in [("s.tif", Format::GeoTiff), ("s.asc", Format::Asc)] {
        let p = dir.path().join(name);
        r.write(&p, fmt).unwrap();
        check_info(&p, &r);
        // values: GDAL converts to an ESRI ASCII grid of its own, which we read back
        let back = dir.path().join(format!("gdal-{name}.asc"));
        run(
            "gdal_translate",
            &[
                "-q",
                "-of",
                "AAIGrid",
                p.to_str().unwrap(),
                back.to_str().unwrap(),
            ],
        );
        let g = Raster::read(&back).unwrap();
        assert_eq!((g.ncols, g.nrows), (r.ncols, r.nrows));
        assert_eq!(g.nodata, Some(-9999.0));
        for (k, (a, b)) in g.values.iter().zip(&r.values).enumerate() {
            // GDAL's AAIGrid writer prints up to 20 significant digits of the double
            assert!(
                (a - b).abs() <= 1e-12 * b.abs().max(1.0),
                "{name} value {k}: GDAL {a}, Spate {b}"
            );
        }
    }
}

#[test]
fn spate_reads_what_gdal_writes() {
    if !gdal_available("spate_reads_what_gdal_writes") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let r = sample();
    let src = dir.path().join("src.asc");
    r.write(&src, Format::Asc).unwrap();
    // GDAL writes a Float32 GeoTIFF (with its own tags, LZW-compressed) and a Float64 one
    for (name, args) in [
        ("g32.tif", vec!["-ot", "Float32", "-co", "COMPRESS=LZW"]),
        ("g64.tif", vec!["-ot", "Float64", "-co", "TILED=NO"]),
    ] {
        let out = dir.path().join(name);
        let mut a = vec!["-q", "-of", "GTiff"];
        a.extend(args.iter());
        a.push(src.to_str().unwrap());
        a.push(out.to_str().unwrap());
        run("gdal_translate", &a);
        let g = Raster::read(&out).unwrap();
        assert_eq!((g.ncols, g.nrows), (r.ncols, r.nrows), "{name}");
        assert!(
            (g.x_min - r.x_min).abs() < 1e-6 && (g.y_min - r.y_min).abs() < 1e-6,
            "{name}: origin ({}, {})",
            g.x_min,
            g.y_min
        );
        assert_eq!((g.dx, g.dy), (r.dx, r.dy), "{name}");
        assert_eq!(g.nodata, Some(-9999.0), "{name}");
        let tol = if name == "g32.tif" { 1e-6 } else { 1e-13 };
        for (k, (a, b)) in g.values.iter().zip(&r.values).enumerate() {
            assert!(
                (a - b).abs() <= tol * b.abs().max(1.0),
                "{name} value {k}: {a} vs {b}"
            );
        }
        assert_eq!(g.get(1, 1), None, "{name}: the nodata cell");
    }
    // and GDAL's own ESRI ASCII grid (xllcorner, cellsize, NODATA_value as GDAL writes them)
    let asc = dir.path().join("g.asc");
    let tif = dir.path().join("g64.tif");
    run(
        "gdal_translate",
        &[
            "-q",
            "-of",
            "AAIGrid",
            tif.to_str().unwrap(),
            asc.to_str().unwrap(),
        ],
    );
    let g = Raster::read(&asc).unwrap();
    assert_eq!(
        (g.ncols, g.nrows, g.nodata),
        (r.ncols, r.nrows, Some(-9999.0))
    );
}
