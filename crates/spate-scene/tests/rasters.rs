//! Scenes from terrain rasters: bottom particles at the cells (or coarser), a Manning
//! raster, water as a level inside a polygon (vertices or GeoJSON) or a surface raster,
//! discharge and stage hydrographs; and the errors of bad inputs.

use spate_scene::{Raster, RasterFormat, Scene, Simulation};
use std::path::Path;

/// A 10 × 6 DEM of 1 m cells from (100, 200): b = 0.1·col, with the north-east corner cell
/// nodata.
fn dem() -> Raster {
    let mut r = Raster::filled(100.0, 200.0, 1.0, 1.0, 10, 6, Some(-9999.0), 0.0);
    for row in 0..6 {
        for col in 0..10 {
            let k = r.index(col, row);
            r.values[k] = 0.1 * col as f64;
        }
    }
    let k = r.index(9, 0);
    r.values[k] = -9999.0;
    r
}

fn scene_json(bed: &str, fluid: &str, extra: &str) -> String {
    format!(
        r#"{{
  "name": "raster-test", "dimension": 2,
  "numerics": {{ "stabilisation": {{ "kind": "lax_friedrichs" }}, "muscl": false,
    "time_step": {{ "variable": true, "max": 0.1, "courant": 0.4 }} }},
  "time": {{ "end": 1.0, "output_interval": 0.5 }},
  "domain": {{ "min": [100.0, 200.0], "max": [110.0, 206.0] }},
  "bed": {bed},
  "fluid": [{fluid}]{extra}
}}"#
    )
}

fn build(dir: &Path, json: &str) -> Result<spate_scene::Run<2>, String> {
    let p = dir.join("s.json");
    std::fs::write(&p, json).unwrap();
    let s = Scene::from_path(&p).map_err(|e| e.to_string())?;
    match s.build(dir).map_err(|e| e.to_string())? {
        Simulation::D2(r) => Ok(r),
        Simulation::D1(_) => unreachable!(),
    }
}

const FILL: &str = r#"{ "type": "level_fill", "level": 0.45, "spacing": 0.5,
    "polygon": [[100.0, 200.0], [106.0, 200.0], [106.0, 206.0], [100.0, 206.0], [100.0, 200.0]] }"#;

#[test]
fn raster_bed_and_level_fill_build_the_expected_particles() {
    let tmp = tempfile::tempdir().unwrap();
    dem()
        .write(&tmp.path().join("dem.asc"), RasterFormat::Asc)
        .unwrap();
    dem()
        .write(&tmp.path().join("dem.tif"), RasterFormat::GeoTiff)
        .unwrap();
    for name in ["dem.asc", "dem.tif"] {
        let bed = format!(r#"{{ "type": "raster", "path": "{name}", "manning": 0.02 }}"#);
        let run = build(tmp.path(), &scene_json(&bed, FILL, "")).unwrap();
        let b = run.state.bottom.as_ref().expect("bottom particles");
        assert_eq!(b.x.len(), 59, "{name}: one per cell with data");
        assert!(b.area.iter().all(|a| *a == 1.0) && b.h.iter().all(|h| (*h - 1.2).abs() < 1e-12));
        assert!(b.manning.iter().all(|n| *n == 0.02));
        let k =
            b.x.iter()
                .position(|x| x[0] == 100.5 && x[1] == 205.5)
                .expect("NW cell");
        assert_eq!(b.elevation[k], 0.0);
        // water only inside the polygon (x < 106) where the bed is below 0.45 (about x < 104.5)
        let f = &run.state.fluid;
        assert!(f.len() > 40, "{} particles", f.len());
        assert!(f.x.iter().all(|x| x[0] < 105.0 && x[0] > 100.0));
    }
}

#[test]
fn coarser_spacing_keeps_the_areas() {
    let tmp = tempfile::tempdir().unwrap();
    dem()
        .write(&tmp.path().join("dem.asc"), RasterFormat::Asc)
        .unwrap();
    let bed = r#"{ "type": "raster", "path": "dem.asc", "spacing": 2.0 }"#;
    let run = build(tmp.path(), &scene_json(bed, FILL, "")).unwrap();
    let b = run.state.bottom.as_ref().unwrap();
    assert_eq!(b.x.len(), 15, "5 × 3 blocks of 2 × 2 cells");
    let total: f64 = b.area.iter().sum();
    assert_eq!(total, 59.0, "areas add up to the cells with data");
    assert!(b.h.iter().all(|h| (*h - 2.4).abs() < 1e-12));
    // the NE block lost its nodata cell: 3 cells, mean of cols 8, 9, 8 → b = (0.8+0.9+0.8)/3
    let ne =
        b.x.iter()
            .position(|x| x[0] > 108.0 && x[1] > 204.0)
            .unwrap();
    assert_eq!(b.area[ne], 3.0);
    assert!((b.elevation[ne] - 2.5 / 3.0).abs() < 1e-12);
}

#[test]
fn manning_raster_and_polygon_file() {
    let tmp = tempfile::tempdir().unwrap();
    dem()
        .write(&tmp.path().join("dem.asc"), RasterFormat::Asc)
        .unwrap();
    let mut n = dem();
    n.values
        .iter_mut()
        .for_each(|v| *v = if *v < 0.0 { -9999.0 } else { 0.03 });
    n.write(&tmp.path().join("n.tif"), RasterFormat::GeoTiff)
        .unwrap();
    std::fs::write(
        tmp.path().join("pond.geojson"),
        r#"{"type": "FeatureCollection", "features": [{"type": "Feature", "properties": {},
            "geometry": {"type": "Polygon", "coordinates": [[[100,200],[103,200],[103,206],[100,206],[100,200]]]}}]}"#,
    )
    .unwrap();
    let bed = r#"{ "type": "raster", "path": "dem.asc", "manning_raster": "n.tif" }"#;
    let fluid =
        r#"{ "type": "level_fill", "level": 1.0, "spacing": 0.5, "polygon_file": "pond.geojson" }"#;
    let run = build(tmp.path(), &scene_json(bed, fluid, "")).unwrap();
    assert!(run
        .state
        .bottom
        .as_ref()
        .unwrap()
        .manning
        .iter()
        .all(|n| *n == 0.03));
    // the generator's lattice: int(L/Δ) + 1 cells per side, Δ ← L/n: 7 × 13 over 3 × 6 m
    assert_eq!(run.state.fluid.len(), 7 * 13, "the 3 × 6 m pond at 0.5 m");
    let s = Scene::from_path(&tmp.path().join("s.json")).unwrap();
    assert_eq!(
        s.referenced_files(),
        vec!["dem.asc", "n.tif", "pond.geojson"]
    );
}

#[test]
fn bad_rasters_polygons_and_hydrographs_are_clear_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    let text = spate_raster::asc::to_text(&dem());
    // truncated
    std::fs::write(d.join("cut.asc"), &text[..text.len() - 40]).unwrap();
    let e = build(
        d,
        &scene_json(r#"{ "type": "raster", "path": "cut.asc" }"#, FILL, ""),
    )
    .err()
    .unwrap();
    assert!(
        e.contains("bed.path") && e.contains("cut.asc") && e.contains("truncated"),
        "{e}"
    );
    // size not matching the header
    std::fs::write(d.join("big.asc"), text.replace("nrows 6", "nrows 7")).unwrap();
    let e = build(
        d,
        &scene_json(r#"{ "type": "raster", "path": "big.asc" }"#, FILL, ""),
    )
    .err()
    .unwrap();
    assert!(e.contains("big.asc") && e.contains("needs 70"), "{e}");
    // open polygon
    dem().write(&d.join("dem.asc"), RasterFormat::Asc).unwrap();
    let open = r#"{ "type": "level_fill", "level": 0.45, "spacing": 0.5,
        "polygon": [[100.0, 200.0], [106.0, 200.0], [106.0, 206.0], [100.0, 206.0]] }"#;
    let e = build(
        d,
        &scene_json(r#"{ "type": "raster", "path": "dem.asc" }"#, open, ""),
    )
    .err()
    .unwrap();
    assert!(
        e.contains("fluid[0].polygon") && e.contains("does not close"),
        "{e}"
    );
    // water over nodata
    let over = r#"{ "type": "level_fill", "level": 2.0, "spacing": 0.5,
        "polygon": [[106.0, 200.0], [110.0, 200.0], [110.0, 206.0], [106.0, 206.0], [106.0, 200.0]] }"#;
    let e = build(
        d,
        &scene_json(r#"{ "type": "raster", "path": "dem.asc" }"#, over, ""),
    )
    .err()
    .unwrap();
    assert!(
        e.contains("fluid[0]") && e.contains("nodata cell") && e.contains("column 10, row 1"),
        "{e}"
    );
    // a hydrograph that stops before the end time
    std::fs::write(d.join("q.csv"), "t,Q\n0,0.5\n0.8,1.0\n").unwrap();
    let ob = r#", "open_boundaries": [{ "type": "segment", "start": [101.2, 201.0], "end": [101.2, 205.0],
        "normal": [1.0, 0.0], "flow": "inflow", "spacing": 0.5, "values": { "discharge": { "path": "q.csv" } } }]"#;
    let e = build(
        d,
        &scene_json(r#"{ "type": "raster", "path": "dem.asc" }"#, FILL, ob),
    )
    .err()
    .unwrap();
    assert!(
        e.contains("q.csv:3") && e.contains("cover the whole run"),
        "{e}"
    );
    std::fs::write(d.join("q.csv"), "t,Q\n0,0.5\n2,1.0\n").unwrap();
    let run = build(
        d,
        &scene_json(r#"{ "type": "raster", "path": "dem.asc" }"#, FILL, ob),
    )
    .unwrap();
    let b = &run.state.open.as_ref().unwrap().boundaries[0];
    // critical depth of q = Q/W = 0.5/4 m²/s at t = 0
    let dc = (0.125f64 * 0.125 / 9.81).cbrt();
    assert!(
        (b.series[0][1] - dc).abs() < 1e-15
            && (b.series[0][1] * b.series[0][2] - 0.125).abs() < 1e-15
    );
}
