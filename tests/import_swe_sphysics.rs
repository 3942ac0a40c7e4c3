//! `spate import swe-sphysics`: every case listing of the guide (tests/data/swe-sphysics, with
//! the corrected values of SCHEME.md §13.8) converts, builds, and matches the hand-written
//! scene in jobs/ to the bit, or differs exactly as docs/import.md explains; garbled and
//! truncated case files are clear errors.

use crate::support;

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

fn import_text(
    file: &str,
    text: &str,
    dimension: Option<CaseDimension>,
) -> Result<Imported, ImportError> {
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
    let (Value::Object(a), Value::Object(b)) = (
        serde_json::to_value(a).unwrap(),
        serde_json::to_value(b).unwrap(),
    ) else {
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
    for (file, dim, splits, fluid_regions, walls) in [
        (
            "Case1_wet_dam_break_1d.txt",
            CaseDimension::One,
            false,
            2,
            0,
        ),
        (
            "Case2_dry_dam_break_1d.txt",
            CaseDimension::One,
            false,
            1,
            0,
        ),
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
        // the case's splitting inputs become the scene's refinement section
        assert_eq!(imp.scene.refinement.is_some(), splits, "{file}");
        assert!(
            !imp.warnings
                .iter()
                .any(|w| w.contains("splitting is NOT applied")),
            "{file}: {:?}",
            imp.warnings
        );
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
        let mut hand = support::scene(job);
        // the shipped 1-D dam breaks close both ends with walls (a deliberate deviation from
        // the seed, whose 1-D domain is open): the case files import the seed's open channel
        hand.walls.clear();
        assert_eq!(imp.scene.walls.len(), 0, "{file}");
        // the shipped supercritical hump chooses the reference bed terms (see its
        // description); a case file has no such choice and imports the scene format's default
        hand.numerics.bed_balance = None;
        assert_eq!(imp.scene.numerics, hand.numerics, "{file}");
        assert_eq!(imp.scene.domain, hand.domain, "{file}");
        assert_eq!(imp.scene.bed, hand.bed, "{file}");
        assert_eq!(imp.scene.fluid, hand.fluid, "{file}");
        assert_eq!(imp.scene.open_boundaries, hand.open_boundaries, "{file}");
        let mut a = d1(build_imported(file, &imp));
        let mut b = support::build1(&hand);
        assert_eq!(a.state.fluid.len(), b.state.fluid.len(), "{file}");
        eprintln!(
            "{file}: {} fluid, {} bottom particles in both",
            a.state.fluid.len(),
            a.state.bottom.as_ref().map_or(0, |b| b.x.len())
        );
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
        assert_eq!(
            differing_fields(&a.state.fluid, &b.state.fluid),
            Vec::<String>::new(),
            "{file}: after {steps} steps"
        );
        assert_eq!(a.state.time.to_bits(), b.state.time.to_bits(), "{file}");
    }
}

#[test]
fn parma_matches_except_the_order_of_two_walls() {
    let mut imp = import("Case3_parma.txt");
    // the case's splitting inputs become the refinement section of the hand-written split
    // scene (its particle budget is the scene's own choice, not a case input)
    let split = support::scene("parma-dam-break-2d-split");
    let mut want = split.refinement.clone().expect("the split scene refines");
    let got = imp.scene.refinement.take().expect("the case splits");
    want.max_particles = got.max_particles;
    assert_eq!(got, want);
    // the rest is the scene without splitting
    let hand = support::scene("parma-dam-break-2d");
    assert_eq!(
        imp.scene.bed, hand.bed,
        "one block over the whole domain imports as a flat bed"
    );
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
    assert_eq!(
        differing_fields(&a.state, &b.state),
        vec!["walls".to_string()]
    );
    // the same virtual particles, in another order
    let key = |w: &spate_sph::Walls<2>| {
        let mut v: Vec<(u64, u64)> =
            w.x.iter()
                .map(|x| (x[0].to_bits(), x[1].to_bits()))
                .collect();
        v.sort();
        v
    };
    assert_eq!(
        key(a.state.walls.as_ref().unwrap()),
        key(b.state.walls.as_ref().unwrap())
    );
    // with the walls in the hand-written order the runs are the same to the bit
    let mut c = d2(build_imported(
        "parma-reordered",
        &Imported {
            scene: reordered,
            ..imp.clone()
        },
    ));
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
    eprintln!(
        "parma, case wall order vs hand-written, 5 steps: largest position difference {dx:.3e} m"
    );
    assert!(dx < 1e-12, "{dx}");
}

#[test]
fn thacker_state_matches_the_hand_written_scene_to_the_bit() {
    let imp = import("Case1_thacker.txt");
    let hand = support::scene("thacker-2d");
    assert_eq!(imp.scene.numerics, hand.numerics);
    assert_eq!(imp.scene.domain, hand.domain);
    assert_eq!(imp.scene.bed, hand.bed);
    assert_eq!(imp.scene.fluid, hand.fluid);
    assert_eq!(imp.scene.friction, None, "Manning 0: no friction term");
    // the case's 67.5 s / 1350.1 s against the hand-written T/20 and T (1345.71 s)
    assert_eq!(
        (imp.scene.time.output_interval, imp.scene.time.end),
        (67.5, 1350.1)
    );
    let a = d2(build_imported("thacker", &imp));
    let b = support::build2(&hand);
    eprintln!(
        "thacker: {} fluid and {} bottom particles in both",
        a.state.fluid.len(),
        a.state.bottom.as_ref().map_or(0, |b| b.x.len())
    );
    assert_eq!(differing_fields(&a.state, &b.state), Vec::<String>::new());
}

#[test]
#[ignore = "tier 2: 20 steps of the imported and the hand-written Thacker basin (11k particles)"]
fn tier2_imported_thacker_runs_the_same_as_the_hand_written_scene() {
    let imp = import("Case1_thacker.txt");
    let mut a = d2(build_imported("thacker-run", &imp));
    let mut b = support::build2(&support::scene("thacker-2d"));
    step_both(&mut a, &mut b, 20);
    assert_eq!(differing_fields(&a.state, &b.state), Vec::<String>::new());
}

/// The Okushiri case on the benchmark's 5.488 m grid (the guide prints 5.448).
fn okushiri_5488() -> (Imported, Scene) {
    // the shipped Okushiri scene chooses the reference bed terms (see its description); a
    // case file has no such choice and imports the scene format's default
    let mut hand = support::scene("okushiri-2d");
    hand.numerics.bed_balance = None;
    (import("Case2_okushiri_5488.txt"), hand)
}

#[test]
fn okushiri_on_the_benchmark_grid_matches_the_hand_written_scene() {
    let (imp, hand) = okushiri_5488();
    assert_eq!(imp.scene.numerics, hand.numerics);
    assert_eq!(imp.scene.fluid, hand.fluid);
    assert_eq!(imp.scene.walls, hand.walls);
    assert_eq!(imp.scene.friction, hand.friction);
    // the case ends at 22.51 s, its series at 22.5 s: the import holds the last value
    assert_eq!(imp.scene.time.end, 22.51);
    assert!(
        imp.warnings.iter().any(|w| w.contains("ends at 22.5 s")),
        "{:?}",
        imp.warnings
    );
    let a = d2(build_imported("okushiri", &imp));
    let b = support::build2(&hand);
    eprintln!(
        "okushiri 5.488: {} fluid, {} bottom, {} wall particles in both",
        a.state.fluid.len(),
        a.state.bottom.as_ref().map_or(0, |b| b.x.len()),
        a.state.walls.as_ref().map_or(0, |w| w.x.len())
    );
    assert_eq!(
        differing_fields(&a.state, &b.state),
        vec!["open".to_string()]
    );
    let (oa, ob) = (
        a.state.open.as_ref().unwrap(),
        b.state.open.as_ref().unwrap(),
    );
    assert_eq!(
        differing_fields(&oa.buffer, &ob.buffer),
        Vec::<String>::new(),
        "same buffer particles"
    );
    let (sa, sb) = (&oa.boundaries[0].series, &ob.boundaries[0].series);
    assert_eq!(sa.len(), sb.len() + 1);
    assert_eq!(
        sa[..sb.len()],
        sb[..],
        "the same series, bit for bit, plus the held row"
    );
    assert_eq!(
        sa[sb.len()],
        [22.51, sb[sb.len() - 1][1], sb[sb.len() - 1][2]]
    );
}

#[test]
fn okushiri_as_printed_differs_only_by_its_width() {
    let imp = import("Case2_okushiri.txt");
    let (imp5488, _) = okushiri_5488();
    let a = d2(build_imported("okushiri-5448", &imp));
    let b = d2(build_imported("okushiri-5488", &imp5488));
    eprintln!(
        "okushiri 5.448 (as printed): {} fluid, {} wall particles; 5.488: {} fluid, {} wall",
        a.state.fluid.len(),
        a.state.walls.as_ref().unwrap().x.len(),
        b.state.fluid.len(),
        b.state.walls.as_ref().unwrap().x.len()
    );
    assert!(a.state.fluid.len() < b.state.fluid.len());
    assert_eq!(imp.scene.domain.max[0], 5.448);
}

#[test]
fn cadam_matches_up_to_rounding_of_the_listed_geometry() {
    let mut imp = import("Case4_cadam.txt");
    // splitting is compared with the Parma case; here the scene without it
    assert!(imp.scene.refinement.take().is_some(), "the case splits");
    let hand = support::scene("cadam-bend-2d");
    assert_eq!(imp.scene.numerics, hand.numerics);
    assert_eq!(imp.scene.time, hand.time);
    assert_eq!(imp.scene.fluid, hand.fluid);
    assert_eq!(imp.scene.friction, hand.friction);
    // walls: the same nine segments; three are listed the other way round, and the 45°
    // normals are the case's ±0.707107 (hand-written: ±1/√2)
    let seg = |w: &spate_scene::Wall| match w {
        spate_scene::Wall::Segment {
            start, end, normal, ..
        } => (*start, *end, *normal),
        _ => panic!("segment"),
    };
    for h in &hand.walls {
        let (hs, he, hn) = seg(h);
        let found = imp.scene.walls.iter().map(seg).any(|(s, e, n)| {
            ((s == hs && e == he) || (s == he && e == hs))
                && (n[0] - hn[0]).abs() < 1e-6
                && (n[1] - hn[1]).abs() < 1e-6
        });
        assert!(found, "hand-written wall {hs:?}-{he:?} not in the import");
    }
    let a = d2(build_imported("cadam", &imp));
    let b = support::build2(&hand);
    let (ba, bb) = (
        a.state.bottom.as_ref().unwrap(),
        b.state.bottom.as_ref().unwrap(),
    );
    assert_eq!(ba.x.len(), bb.x.len());
    let bed_dx =
        ba.x.iter()
            .zip(&bb.x)
            .map(|(p, q)| (p - q).norm())
            .fold(0.0, f64::max);
    assert_eq!(a.state.fluid.len(), b.state.fluid.len());
    let mass = a
        .state
        .fluid
        .mass
        .iter()
        .zip(&b.state.fluid.mass)
        .map(|(p, q)| ((p - q) / q).abs())
        .fold(0.0, f64::max);
    let (wa, wb) = (
        a.state.walls.as_ref().unwrap(),
        b.state.walls.as_ref().unwrap(),
    );
    eprintln!(
        "cadam: {} fluid, {} bottom, {} / {} wall particles (import / hand-written); largest bottom \
         position difference {bed_dx:.2e} m, fluid mass {mass:.2e} relative",
        a.state.fluid.len(),
        ba.x.len(),
        wa.x.len(),
        wb.x.len()
    );
    // block 2 ends at 2.39 + 2.0 = 4.390000000000001 (case: origin + length) against 4.39;
    // the well-balanced form's t = 0 mass adjustment carries that rounding into the masses
    // (1.0e-14 relative measured, 3.4e-16 before the adjustment existed)
    assert!(bed_dx < 1e-14 && mass < 1e-12, "{bed_dx} {mass}");
    assert_eq!(wa.x.len(), wb.x.len());
    let mut pa: Vec<[f64; 2]> = wa.x.iter().map(|x| [x[0], x[1]]).collect();
    let mut pb: Vec<[f64; 2]> = wb.x.iter().map(|x| [x[0], x[1]]).collect();
    let by = |p: &[f64; 2], q: &[f64; 2]| {
        (p[0] * 1e6)
            .round()
            .partial_cmp(&(q[0] * 1e6).round())
            .unwrap()
            .then(
                (p[1] * 1e6)
                    .round()
                    .partial_cmp(&(q[1] * 1e6).round())
                    .unwrap(),
            )
    };
    pa.sort_by(by);
    pb.sort_by(by);
    let wall_dx = pa
        .iter()
        .zip(&pb)
        .map(|(p, q)| (p[0] - q[0]).hypot(p[1] - q[1]))
        .fold(0.0, f64::max);
    eprintln!("cadam: largest wall particle position difference {wall_dx:.2e} m");
    assert!(wall_dx < 1e-12, "{wall_dx}");
}

/// Every case cut after each of its lines is a "file ends" error naming that line, except
/// when only the (optional) precision line is missing.
#[test]
fn every_case_cut_short_is_a_clear_error() {
    let small_bed = |name: &str| -> std::io::Result<String> {
        if name == "tsunami_bed" {
            Ok("1\n1 1 0 0.025 3 30\n".into())
        } else {
            named(name)
        }
    };
    for file in [
        "Case1_wet_dam_break_1d.txt",
        "Case2_dry_dam_break_1d.txt",
        "Case3_hump_1d.txt",
        "Case1_thacker.txt",
        "Case2_okushiri.txt",
        "Case3_parma.txt",
        "Case4_cadam.txt",
    ] {
        let path = data_dir().join(file);
        let text = std::fs::read_to_string(&path).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        let dim = Some(import(file).dimension);
        let value_lines: Vec<usize> = (0..lines.len())
            .filter(|&k| !lines[k].trim().is_empty())
            .collect();
        let last_two = &value_lines[value_lines.len() - 2..];
        for &k in &value_lines[..value_lines.len() - 1] {
            let cut: String = lines[..=k].iter().map(|l| format!("{l}\n")).collect();
            let r = translate(&CaseInput {
                path: &path,
                text: &cut,
                side_prefix: "x",
                dimension: dim,
                read_named: &small_bed,
            });
            match r {
                Err(ImportError::Truncated {
                    last_line,
                    expected,
                    ..
                }) => {
                    assert_eq!(last_line, k + 1, "{file}");
                    assert!(!expected.is_empty());
                }
                Ok(_) if k == last_two[0] => {} // only the precision line is missing
                other => panic!("{file} cut after line {}: {other:?}", k + 1),
            }
        }
    }
}

#[test]
fn garbled_listings_name_the_line_the_value_and_what_was_expected() {
    for (file, line, value, expected) in [
        ("garbled/Case1_thacker_as_printed.txt", 39, "2.416.667", "the water surface elevation at the South-East corner of fluid block 1 (m): expected a real number"),
        ("garbled/Case4_cadam_as_printed.txt", 114, "+", "the x component of the inward normal of closed boundary 9: expected a real number"),
    ] {
        let text = std::fs::read_to_string(data_dir().join(file)).unwrap();
        match import_text(file, &text, Some(CaseDimension::Two)) {
            Err(ImportError::Line { line: l, value: v, expected: e, .. }) => {
                assert_eq!((l, v.as_str()), (line, value), "{file}");
                assert!(e.starts_with(expected), "{file}: {e}");
            }
            other => panic!("{file}: {other:?}"),
        }
    }
    // the CADAM listing with the corrected 45° normal but the printed 957.449: the wall leaves
    // the domain, and the message points at the case line
    let text = std::fs::read_to_string(data_dir().join("garbled/Case4_cadam_as_printed.txt"))
        .unwrap()
        .replace("+ .707107", "+.707107")
        .replace("- .707107", "-.707107");
    let err = import_text("cadam.txt", &text, None)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("lines 56-64: walls[3] = ")
            && err.contains("957.449")
            && err.contains("must lie inside the domain box"),
        "{err}"
    );
}

#[test]
#[ignore = "tier 2: 10 steps of the imported and the hand-written Okushiri scene (48k particles)"]
fn tier2_imported_okushiri_runs_the_same_as_the_hand_written_scene() {
    let (imp, hand) = okushiri_5488();
    let mut a = d2(build_imported("okushiri-run", &imp));
    let mut b = support::build2(&hand);
    step_both(&mut a, &mut b, 10);
    assert_eq!(
        differing_fields(&a.state.fluid, &b.state.fluid),
        Vec::<String>::new()
    );
    let (oa, ob) = (
        a.state.open.as_ref().unwrap(),
        b.state.open.as_ref().unwrap(),
    );
    assert_eq!(
        differing_fields(&oa.buffer, &ob.buffer),
        Vec::<String>::new()
    );
    assert_eq!(a.state.time.to_bits(), b.state.time.to_bits());
}

#[test]
#[ignore = "tier 2: 20 steps of the imported and the hand-written CADAM scene (2450 particles, 13k bottom particles with h_b = 0.24 m)"]
fn tier2_imported_cadam_runs_within_rounding_of_the_hand_written_scene() {
    let mut imp = import("Case4_cadam.txt");
    imp.scene.refinement = None; // the hand-written scene without splitting
    let mut a = d2(build_imported("cadam-run", &imp));
    let mut b = support::build2(&support::scene("cadam-bend-2d"));
    step_both(&mut a, &mut b, 20);
    let dx = a
        .state
        .fluid
        .x
        .iter()
        .zip(&b.state.fluid.x)
        .map(|(p, q)| (p - q).norm())
        .fold(0.0, f64::max);
    eprintln!(
        "cadam, 20 steps: largest position difference {dx:.2e} m at t = {} s",
        a.state.time
    );
    assert_eq!(a.state.fluid.len(), b.state.fluid.len());
    assert!(dx < 1e-9, "{dx}");
}
