//! Bad terrain inputs through the run loop: a truncated raster, a raster whose size does not
//! match its header, a polygon that does not close, a hydrograph that does not cover the
//! run. Each ends with exit 65 and a message naming the file, and writes no output and no
//! checkpoint.

use std::path::Path;

use spate_worker::{run, Control, Exit, RunSpec, StderrLog};

const DEM: &str = "ncols 4\nnrows 3\nxllcorner 0\nyllcorner 0\ncellsize 1\nNODATA_value -9999\n0 0.1 0.2 0.3\n0 0.1 0.2 0.3\n0 0.1 0.2 0.3\n";

fn scene(bed_path: &str, polygon: &str, open: &str) -> String {
    format!(
        r#"{{ "name": "bad", "dimension": 2,
  "numerics": {{ "stabilisation": {{ "kind": "lax_friedrichs" }}, "muscl": false,
    "time_step": {{ "variable": true, "max": 0.1, "courant": 0.4 }} }},
  "time": {{ "end": 1.0, "output_interval": 0.5 }},
  "domain": {{ "min": [0.0, 0.0], "max": [4.0, 3.0] }},
  "bed": {{ "type": "raster", "path": "{bed_path}" }},
  "fluid": [{{ "type": "level_fill", "level": 0.5, "spacing": 0.25, "polygon": {polygon} }}]{open},
  "output": {{ "flood_maps": {{}} }}
}}"#
    )
}

const CLOSED: &str = "[[0.0, 0.0], [2.0, 0.0], [2.0, 3.0], [0.0, 3.0], [0.0, 0.0]]";

fn expect_bad(dir: &Path, json: &str, needles: &[&str]) {
    let p = dir.join("scene.json");
    std::fs::write(&p, json).unwrap();
    let run_dir = dir.join("run");
    let mut s = RunSpec::new(p, &run_dir);
    s.stderr = StderrLog::Off;
    s.threads = Some(1);
    let o = run(s, &Control::new());
    assert_eq!(o.exit, Exit::BadInput, "{}", o.reason);
    assert_eq!(o.exit.code(), 65);
    for n in needles {
        assert!(o.reason.contains(n), "`{n}` not in: {}", o.reason);
    }
    assert!(
        !run_dir.join("output").exists(),
        "no output for a bad scene"
    );
    assert!(
        !run_dir.join("checkpoints").exists()
            || std::fs::read_dir(run_dir.join("checkpoints"))
                .unwrap()
                .next()
                .is_none(),
        "no checkpoint"
    );
    let _ = std::fs::remove_dir_all(&run_dir);
}

#[test]
fn bad_terrain_inputs_exit_65_and_write_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    std::fs::write(d.join("cut.asc"), &DEM[..DEM.len() - 8]).unwrap();
    expect_bad(
        d,
        &scene("cut.asc", CLOSED, ""),
        &["bed.path", "cut.asc", "truncated"],
    );
    std::fs::write(d.join("size.asc"), DEM.replace("ncols 4", "ncols 5")).unwrap();
    expect_bad(d, &scene("size.asc", CLOSED, ""), &["size.asc", "needs 15"]);
    std::fs::write(d.join("dem.asc"), DEM).unwrap();
    let open_ring = "[[0.0, 0.0], [2.0, 0.0], [2.0, 3.0], [0.0, 3.0]]";
    expect_bad(
        d,
        &scene("dem.asc", open_ring, ""),
        &["fluid[0].polygon", "does not close"],
    );
    std::fs::write(d.join("q.csv"), "t,Q\n0,0.1\n0.5,0.2\n").unwrap();
    let ob = r#", "open_boundaries": [{ "type": "segment", "start": [1.0, 0.5], "end": [1.0, 2.5],
        "normal": [1.0, 0.0], "flow": "inflow", "spacing": 0.25, "values": { "discharge": { "path": "q.csv" } } }]"#;
    expect_bad(
        d,
        &scene("dem.asc", CLOSED, ob),
        &["q.csv:3", "cover the whole run"],
    );
}
