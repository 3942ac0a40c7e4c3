//! `spate import swe-sphysics`: every case listing of the guide (tests/data/swe-sphysics, with
//! the corrected values of SCHEME.md §13.8) converts, builds, and matches the hand-written
//! scene in jobs/ to the bit, or differs exactly as docs/import.md explains; garbled and
//! truncated case files are clear errors.

mod support;

use serde_json::Value;
use spate_scene::import::{translate, CaseDimension, CaseInput, ImportError, Imported};
use spate_scene::{Run, Scene, Simulation};
use std::path::{Path, PathBuf};

fn data_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/swe-sphysics")
}

/// The Okushiri bed as the original `tsunami_bed` would be: the row count, then
/// `x y b n h_b V` rows (jobs/data/okushiri-bed.txt without its comment lines).
fn tsunami_bed() -> String {
    let text = std::fs::read_to_string(support::jobs_dir().join("data/okushiri-bed.txt")).unwrap();
    let rows: Vec<&str> = text
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .collect();
    format!("{}\n{}\n", rows.len(), rows.join("\n"))
}

/// Files a case names, read from tests/data/swe-sphysics (the bed is built on the fly).
fn named(name: &str) -> std::io::Result<String> {
    if name == "tsunami_bed" {
        return Ok(tsunami_bed());
    }
    std::fs::read_to_string(data_dir().join(name))
}

fn import_text(file: &str, text: &str, dimension: Option<CaseDimension>) -> Result<Imported, ImportError> {
    let path = data_dir().join(file);
    translate(&CaseInput {
        path: &path,
        text,
        side_prefix: "imported",
        dimension,
        read_named: &named,
    })
}

fn import(file: &str) -> Imported {
    let text = std::fs::read_to_string(data_dir().join(file)).unwrap();
    import_text(file, &text, None).unwrap_or_else(|e| panic!("{file}: {e}"))
}

/// Write the imported scene and its side files into a fresh folder; returns the folder.
fn write_out(tag: &str, imp: &Imported) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("spate-import-{}-{tag}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    for f in &imp.side_files {
        std::fs::write(dir.join(&f.name), &f.contents).unwrap();
    }
    std::fs::write(
        dir.join("imported.json"),
        serde_json::to_string_pretty(&imp.scene).unwrap(),
    )
    .unwrap();
    dir
}

/// Build the imported scene (after a round trip through its JSON, as `spate run` reads it).
fn build_imported(tag: &str, imp: &Imported) -> Simulation {
    let dir = write_out(tag, imp);
    let scene = Scene::from_path(&dir.join("imported.json")).unwrap_or_else(|e| panic!("{e}"));
    let sim = scene.build(&dir).unwrap_or_else(|e| panic!("{e}"));
    let _ = std::fs::remove_dir_all(&dir);
    sim
}

fn d1(s: Simulation) -> Run<1> {
    match s {
        Simulation::D1(r) => r,
        Simulation::D2(_) => panic!("expected 1-D"),
    }
}

fn d2(s: Simulation) -> Run<2> {
    match s {
        Simulation::D2(r) => r,
        Simulation::D1(_) => panic!("expected 2-D"),
    }
}

/// Top-level state fields whose JSON (shortest round-trip floats: equal text = equal bits)
/// differs between two states.
fn differing_fields<T: serde::Serialize>(a: &T, b: &T) -> Vec<String> {
    let (Value::Object(a), Value::Object(b)) =
        (serde_json::to_value(a).unwrap(), serde_json::to_value(b).unwrap())
    else {
        panic!("states serialise as objects")
    };
    a.iter()
        .filter(|(k, v)| b.get(*k) != Some(v))
        .map(|(k, _)| k.clone())
        .collect()
}

fn step_both<const D: usize>(a: &mut Run<D>, b: &mut Run<D>, steps: usize) {
    for _ in 0..steps {
        a.solver.step(&mut a.state).unwrap();
        b.solver.step(&mut b.state).unwrap();
    }
}

#[test]
fn every_guide_case_converts() {
    for (file, dim, split_warning, fluid_regions, walls) in [
        ("Case1_wet_dam_break_1d.txt", CaseDimension::One, false, 2, 0),
        ("Case2_dry_dam_break_1d.txt", CaseDimension::One, false, 1, 0),
        ("Case3_hump_1d.txt", CaseDimension::One, false, 1, 0),
        ("Case1_thacker.txt", CaseDimension::Two, false, 1, 0),
        ("Case2_okushiri.txt", CaseDimension::Two, false, 1, 3),
        ("Case2_okushiri_5488.txt", CaseDimension::Two, false, 1, 3),
        ("Case3_parma.txt", CaseDimension::Two, true, 1, 12),
        ("Case4_cadam.txt", CaseDimension::Two, true, 1, 9),
    ] {
        let imp = import(file);
        assert_eq!(imp.dimension, dim, "{file}");
        assert_eq!(imp.scene.fluid.len(), fluid_regions, "{file}");
        assert_eq!(imp.scene.walls.len(), walls, "{file}");
        let warned = imp.warnings.iter().any(|w| w.contains("splitting is NOT applied"));
        assert_eq!(warned, split_warning, "{file}: {:?}", imp.warnings);
        if split_warning {
            assert!(imp.scene.description.contains("Particle splitting"), "{file}");
        }
        // the written scene reads back as the same scene
        let dir = write_out(file, &imp);
        let back = Scene::from_path(&dir.join("imported.json")).unwrap();
        assert_eq!(back, imp.scene, "{file}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}

#[test]
fn one_d_cases_match_the_hand_written_scenes_to_the_bit_and_run_the_same() {
    for (file, job, steps) in [
        ("Case1_wet_dam_break_1d.txt", "dam-break-1d-wet", 30),
        ("Case2_dry_dam_break_1d.txt", "dam-break-1d-dry", 30),
        ("Case3_hump_1d.txt", "hump-1d-supercritical", 30),
    ] {
        let imp = import(file);
        let hand = support::scene(job);
        assert_eq!(imp.scene.numerics, hand.numerics, "{file}");
        assert_eq!(imp.scene.domain, hand.domain, "{file}");
        assert_eq!(imp.scene.bed, hand.bed, "{file}");
        assert_eq!(imp.scene.fluid, hand.fluid, "{file}");
        assert_eq!(imp.scene.open_boundaries, hand.open_boundaries, "{file}");
        let mut a = d1(build_imported(file, &imp));
        let mut b = support::build1(&hand);
        assert_eq!(a.state.fluid.len(), b.state.fluid.len(), "{file}");
        let diff = differing_fields(&a.state, &b.state);
        // the hump's hand-written end time is 50 s, the case's 50.1 s: only the boundary
        // series' last row (at the end time) differs
        let expect: Vec<String> = if job.starts_with("hump") {
            vec!["open".into()]
        } else {
            vec![]
        };
        assert_eq!(diff, expect, "{file}");
        step_both(&mut a, &mut b, steps);
        assert_eq!(differing_fields(&a.state.fluid, &b.state.fluid), Vec::<String>::new(), "{file}: after {steps} steps");
        assert_eq!(a.state.time.to_bits(), b.state.time.to_bits(), "{file}");
    }
}

#[test]
fn parma_matches_except_the_order_of_two_walls() {
    let imp = import("Case3_parma.txt");
    let hand = support::scene("parma-dam-break-2d");
    assert_eq!(imp.scene.bed, hand.bed, "one block over the whole domain imports as a flat bed");
    assert_eq!(imp.scene.fluid, hand.fluid);
    assert_eq!(imp.scene.time, hand.time);
    assert_eq!(imp.scene.numerics, hand.numerics);
    assert_eq!(imp.scene.friction, hand.friction);
    // the same twelve walls; the case lists x = 0.825 (0.75-1.2) before (0-0.45)
    assert_eq!(imp.scene.walls.len(), hand.walls.len());
    let mut reordered = imp.scene.clone();
    reordered.walls.swap(8, 9);
    assert_eq!(reordered.walls, hand.walls);
    let mut a = d2(build_imported("parma", &imp));
    let mut b = support::build2(&hand);
    assert_eq!(differing_fields(&a.state, &b.state), vec!["walls".to_string()]);
    // the same virtual particles, in another order
    let key = |w: &spate_sph::Walls<2>| {
        let mut v: Vec<(u64, u64)> = w.x.iter().map(|x| (x[0].to_bits(), x[1].to_bits())).collect();
        v.sort();
        v
    };
    assert_eq!(key(a.state.walls.as_ref().unwrap()), key(b.state.walls.as_ref().unwrap()));
    // with the walls in the hand-written order the runs are the same to the bit
    let mut c = d2(build_imported("parma-reordered", &Imported {
        scene: reordered,
        ..imp.clone()
    }));
    step_both(&mut c, &mut b, 5);
    assert_eq!(differing_fields(&c.state, &b.state), Vec::<String>::new());
    // in the case's order only the summation order over wall particles differs
    for _ in 0..5 {
        a.solver.step(&mut a.state).unwrap();
    }
    let dx = a
        .state
        .fluid
        .x
        .iter()
        .zip(&b.state.fluid.x)
        .map(|(p, q)| (p - q).norm())
        .fold(0.0, f64::max);
    eprintln!("parma, case wall order vs hand-written, 5 steps: largest position difference {dx:.3e} m");
    assert!(dx < 1e-12, "{dx}");
}
