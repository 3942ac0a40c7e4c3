//! Bad scenes give clear errors: each names the file, the field, the value and what is valid.

use spate_scene::{Scene, SceneError};
use std::path::Path;

const GOOD: &str = r#"{
  "name": "t", "dimension": 1,
  "numerics": { "stabilisation": { "kind": "lax_friedrichs" }, "muscl": false,
                "time_step": { "variable": true, "max": 10.0, "courant": 0.4 } },
  "time": { "end": 10.0, "output_interval": 1.0 },
  "domain": { "min": [0.0], "max": [100.0] },
  "bed": { "type": "flat", "elevation": 0.0 },
  "fluid": [ { "type": "block_1d", "from": 0.0, "to": 50.0, "spacing": 1.0, "surface": [1.0, 1.0], "velocity": [0.0, 0.0] } ]
}"#;

fn with(edit: impl FnOnce(&mut serde_json::Value)) -> String {
    let mut v: serde_json::Value = serde_json::from_str(GOOD).unwrap();
    edit(&mut v);
    v.to_string()
}

fn problems(text: &str) -> String {
    match Scene::from_json(text, Path::new("scene.json")) {
        Ok(_) => panic!("accepted a bad scene"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn good_scene_is_accepted_and_builds() {
    let s = Scene::from_json(GOOD, Path::new("scene.json")).unwrap();
    assert!(s.build(Path::new(".")).is_ok());
}

#[test]
fn malformed_json_names_line_and_column() {
    let msg = problems("{ \"name\": \"t\",\n  \"dimension\": 1,, }");
    assert!(msg.starts_with("scene.json:2:"), "{msg}");
}

#[test]
fn unknown_field_is_an_error_naming_it() {
    let msg = problems(&with(|v| v["numerics"]["courrant"] = 0.4.into()));
    assert!(msg.contains("courrant"), "{msg}");
    let msg = problems(&with(|v| {
        v["numerics"]["stabilisation"]["alpha"] = 2.0.into()
    }));
    assert!(
        msg.contains("alpha"),
        "an alpha on Lax–Friedrichs must not be silently ignored: {msg}"
    );
}

#[test]
fn each_problem_is_reported_with_field_value_and_range() {
    let msg = problems(&with(|v| {
        v["numerics"]["time_step"]["courant"] = 1.5.into();
        v["fluid"][0]["spacing"] = (-1.0).into();
        v["time"]["end"] = 0.0.into();
    }));
    assert!(
        msg.contains("`numerics.time_step.courant` = 1.5: must be in (0, 1)"),
        "{msg}"
    );
    assert!(
        msg.contains("`fluid[0].spacing` = -1.0: must be a finite number > 0"),
        "{msg}"
    );
    assert!(msg.contains("`time.end` = 0.0"), "{msg}");
    assert!(msg.starts_with("scene.json is not a valid scene"), "{msg}");
}

#[test]
fn block_outside_the_domain_and_wrong_dimension() {
    let msg = problems(&with(|v| v["fluid"][0]["to"] = 150.0.into()));
    assert!(
        msg.contains("`fluid[0]`") && msg.contains("inside the domain box"),
        "{msg}"
    );
    let msg = problems(&with(|v| {
        v["domain"]["min"] = serde_json::json!([0.0, 0.0])
    }));
    assert!(
        msg.contains("`domain.min`") && msg.contains("1 components"),
        "{msg}"
    );
    let msg = problems(&with(|v| v["dimension"] = 3.into()));
    assert!(msg.contains("`dimension` = 3: must be 1 or 2"), "{msg}");
}

#[test]
fn bed_file_paths_are_checked() {
    let msg = problems(&with(|v| {
        v["bed"] = serde_json::json!({"type": "file", "path": "../etc/passwd"})
    }));
    assert!(
        msg.contains("`bed.path`") && msg.contains("`..` is not allowed"),
        "{msg}"
    );
    let msg = problems(&with(|v| {
        v["bed"] = serde_json::json!({"type": "file", "path": "/etc/passwd"})
    }));
    assert!(msg.contains("not absolute"), "{msg}");
    // a missing file is an error when the scene is built, naming the file
    let s = Scene::from_json(
        &with(|v| v["bed"] = serde_json::json!({"type": "file", "path": "nope.txt"})),
        Path::new("scene.json"),
    )
    .unwrap();
    let err = s
        .build(Path::new("/tmp"))
        .err()
        .expect("missing bed file accepted");
    assert!(
        matches!(err, SceneError::Read { .. }) && err.to_string().contains("/tmp/nope.txt"),
        "{err}"
    );
}

#[test]
fn malformed_bed_file_row_names_line_and_column() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("bed.txt"),
        "# x b n h l\n0.5 0 0 1.2 1\n1.5 zero 0 1.2 1\n",
    )
    .unwrap();
    let s = Scene::from_json(
        &with(|v| v["bed"] = serde_json::json!({"type": "file", "path": "bed.txt"})),
        Path::new("scene.json"),
    )
    .unwrap();
    let msg = s
        .build(dir.path())
        .err()
        .expect("bad row accepted")
        .to_string();
    assert!(
        msg.contains("bed.txt:3") && msg.contains("column 2 (elevation) is `zero`"),
        "{msg}"
    );
    std::fs::write(dir.path().join("bed.txt"), "0.5 0 0 1.2\n").unwrap();
    let msg = s.build(dir.path()).err().unwrap().to_string();
    assert!(
        msg.contains("bed.txt:1") && msg.contains("has 4 columns, expected 5"),
        "{msg}"
    );
}

#[test]
fn all_dry_scene_is_refused() {
    let msg = match Scene::from_json(
        &with(|v| v["fluid"][0]["surface"] = serde_json::json!([-1.0, -1.0])),
        Path::new("s.json"),
    )
    .unwrap()
    .build(Path::new("."))
    {
        Err(e) => e.to_string(),
        Ok(_) => panic!("an all-dry scene was built"),
    };
    assert!(msg.contains("every point is dry"), "{msg}");
}

#[test]
fn every_shipped_scene_parses_and_builds() {
    let jobs = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../jobs");
    let mut n = 0;
    for entry in std::fs::read_dir(&jobs).unwrap() {
        let p = entry.unwrap().path();
        if p.extension().is_some_and(|e| e == "json") {
            let s = Scene::from_path(&p).unwrap_or_else(|e| panic!("{e}"));
            s.build(&jobs)
                .unwrap_or_else(|e| panic!("{}: {e}", p.display()));
            n += 1;
        }
    }
    assert!(n >= 9, "only {n} scenes found");
}

#[test]
fn bed_balance_is_validated() {
    // a misspelt choice names the field's valid values
    let msg = problems(&with(|v| {
        v["numerics"]["bed_balance"] = "surface".into();
    }));
    assert!(
        msg.contains("surface_gradient") && msg.contains("reference"),
        "{msg}"
    );
    // the two-shock Riemann pressure has no surface-gradient form
    let msg = problems(&with(|v| {
        v["numerics"]["stabilisation"] = serde_json::json!({ "kind": "two_shock_riemann" });
        v["numerics"]["bed_balance"] = "surface_gradient".into();
    }));
    assert!(
        msg.contains("`numerics.bed_balance` = \"surface_gradient\""),
        "{msg}"
    );
    // both spellings are accepted otherwise, and omitting it is the well-balanced default
    for b in ["surface_gradient", "reference"] {
        let text = with(|v| v["numerics"]["bed_balance"] = b.into());
        let s = Scene::from_json(&text, Path::new("scene.json")).unwrap();
        assert!(s.build(Path::new(".")).is_ok());
    }
    let s = Scene::from_json(GOOD, Path::new("scene.json")).unwrap();
    let p = spate_scene::params(&s, 1.0);
    assert_eq!(p.bed_balance, spate_sph::BedBalance::SurfaceGradient);
}

#[test]
fn exact_bed_is_for_formula_beds_and_defaults_to_smooth_ones() {
    // a bed from data has no formula: asking for it names the field, the value and the bed
    let msg = problems(&with(|v| {
        v["bed"] = serde_json::json!({ "type": "file", "path": "bed.txt" });
        v["numerics"]["exact_bed"] = true.into();
    }));
    assert!(
        msg.contains("`numerics.exact_bed` = true") && msg.contains("\"file\""),
        "{msg}"
    );
    // the kinked parabola (edges inside the domain) keeps the sums unless asked
    let hump = |exact: Option<bool>| {
        let text = with(|v| {
            v["bed"] = serde_json::json!({ "type": "parabolic", "spacing": 1.0, "x0": 50.0,
                                           "y0": 0.2, "a": 20.0, "h0": -0.2 });
            if let Some(e) = exact {
                v["numerics"]["exact_bed"] = e.into();
            }
        });
        let s = Scene::from_json(&text, Path::new("scene.json")).unwrap();
        spate_scene::params(&s, 1.0).exact_bed
    };
    assert_eq!(hump(None), None);
    assert_eq!(hump(Some(false)), None);
    assert_eq!(
        hump(Some(true)),
        Some(spate_sph::ExactBed::Parabola {
            x0: 50.0,
            y0: 0.2,
            a: 20.0,
            h0: -0.2,
            manning: 0.0
        })
    );
    // a parabola whose edges lie outside the domain is smooth there: the formula by default
    let text = with(|v| {
        v["bed"] = serde_json::json!({ "type": "parabolic", "spacing": 1.0, "x0": 50.0,
                                       "y0": 0.2, "a": 200.0, "h0": -0.2 });
    });
    let s = Scene::from_json(&text, Path::new("scene.json")).unwrap();
    assert!(spate_scene::params(&s, 1.0).exact_bed.is_some());
}

#[test]
fn refinement_section_is_validated_with_field_paths() {
    let msg = problems(&with(|v| {
        v["refinement"] = serde_json::json!({
            "grid_spacing": [1.0, 1.0],
            "max_particles": 0,
            "split": {
                "eta": 1.5, "alpha": 0.0, "min_depth": -1.0, "max_generations": 0,
                "area_ratio": 0.9,
                "boxes": [ { "min": [10.0], "max": [5.0], "area_ratio": -1.0 } ]
            },
            "merge": { "area_ratio": 0.6 }
        })
    }));
    for want in [
        "`refinement.grid_spacing` = [1.0, 1.0]: must have 1 components",
        "`refinement.max_particles` = 0",
        "`refinement.split.eta` = 1.5: must be in (0, 1)",
        "`refinement.split.alpha` = 0.0",
        "`refinement.split.min_depth` = -1.0",
        "`refinement.split.max_generations` = 0",
        "`refinement.split.area_ratio` = 0.9: must not be given together with boxes",
        "`refinement.split.boxes[0].max` = [5.0]: must be larger than min",
        "`refinement.split.boxes[0].area_ratio` = -1.0",
        "`refinement.merge.area_ratio` = 0.6: must be below half the smallest split area_ratio",
    ] {
        assert!(msg.contains(want), "missing {want:?} in:\n{msg}");
    }
    // unknown fields are errors here too
    let msg =
        problems(&with(
            |v| {
                v["refinement"] =
                    serde_json::json!({ "grid_spacing": [1.0], "split": { "ratio": 0.9 } })
            },
        ));
    assert!(msg.contains("ratio"), "{msg}");
    // a section with neither split nor merge does nothing: refused
    let msg = problems(&with(|v| {
        v["refinement"] = serde_json::json!({ "grid_spacing": [1.0] })
    }));
    assert!(msg.contains("`refinement`"), "{msg}");
}

#[test]
fn a_valid_refinement_section_builds_and_keeps_older_scene_hashes() {
    let plain = Scene::from_json(GOOD, Path::new("scene.json")).unwrap();
    // omitted means not serialised: the canonical JSON (and hash) of scenes without it
    assert!(!serde_json::to_string(&plain)
        .unwrap()
        .contains("refinement"));
    let text = with(|v| {
        v["refinement"] = serde_json::json!({
            "grid_spacing": [0.5],
            "split": { "area_ratio": 0.9, "min_depth": 0.001 }
        })
    });
    let s = Scene::from_json(&text, Path::new("scene.json")).unwrap();
    match s.build(Path::new(".")).unwrap() {
        spate_scene::Simulation::D1(r) => {
            let log = r.state.refinement.as_ref().expect("refinement state");
            assert!((log.reference_area - 1.0).abs() < 0.05, "{log:?}");
            let p = r
                .solver
                .params()
                .refinement
                .as_ref()
                .expect("refinement params");
            let sp = p.split.as_ref().expect("split");
            assert!((sp.vertex_weight - 0.2175).abs() < 1e-3);
            assert_eq!(p.max_particles, 2_000_000);
        }
        spate_scene::Simulation::D2(_) => panic!("1-D"),
    }
}
