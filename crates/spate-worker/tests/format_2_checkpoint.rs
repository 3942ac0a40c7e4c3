//! Checkpoints of format version 2 — the first with the refinement ledger and the split and
//! merged particles in the state — keep loading, and a run resumed from one with this build
//! ends bit-identical to the run that wrote them.
//!
//! `tests/fixtures/state-format-2/` holds a small 2-D cylindrical dam break on a dry bed
//! that splits and merges everywhere (`scene.json`), the frames (`output/`) and two
//! checkpoints that `spate-worker --scene scene.json --checkpoint-every-sim 0.15` wrote of
//! it on 2026-12-18: step 5 (t = 0.15 s, mid-run) and step 10 (the end). Never regenerate
//! them: they stand for files users already have.

use crate::common;

use common::*;
use spate_checkpoint::{load_path, Expect, MAGIC};
use spate_sph::State;
use std::path::{Path, PathBuf};

/// Ids from here on are daughters of a split or merged particles (`refine.rs`).
const NEW_ID_BASE: u64 = 1 << 40;

fn fixture() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/state-format-2")
}

fn expect() -> Expect {
    let path = fixture().join("scene.json");
    let mut s = spate_scene::Scene::from_path(&path).expect("scene");
    let hash = spate_scene::scene_hash(&s, &fixture()).expect("hash");
    // the fixture was written before the spread split hexagons and the scatter solve's
    // exact active set (its model tag has neither `/spread=1` nor `/active=1`); the worker
    // resumes it turned to the flow and with the list rows' active set, as it ran
    if let Some(r) = s.refinement.as_mut() {
        r.active_set = Some(spate_scene::ActiveSetSpec::ListRows);
    }
    if let Some(sp) = s.refinement.as_mut().and_then(|r| r.split.as_mut()) {
        sp.orientation = Some(spate_scene::SplitOrientationSpec::Velocity);
    }
    let tag = match s.build(&fixture()).expect("build") {
        spate_scene::Simulation::D2(r) => r.solver.model().tag(2),
        spate_scene::Simulation::D1(_) => panic!("the fixture is 2-D"),
    };
    Expect::new(hash, tag)
}

/// The format version in a checkpoint's header (the `u32` after the magic).
fn format_version(path: &Path) -> u32 {
    let bytes = std::fs::read(path).expect("read checkpoint");
    assert_eq!(
        bytes[..MAGIC.len()],
        MAGIC,
        "{} is not a checkpoint",
        path.display()
    );
    let v = &bytes[MAGIC.len()..MAGIC.len() + 4];
    u32::from_le_bytes([v[0], v[1], v[2], v[3]])
}

#[test]
fn a_format_2_checkpoint_with_split_and_merged_particles_loads_and_resumes_to_the_same_bits() {
    let expect = expect();
    let mid_path = fixture().join("ckpt-000000000005.spck");
    let end_path = fixture().join("ckpt-000000000010.spck");
    assert_eq!(format_version(&mid_path), 2);
    let mid: State<2> = load_path(&mid_path, &expect)
        .unwrap_or_else(|e| panic!("{e}"))
        .value;
    assert_eq!(mid.step, 5);
    // what format 2 added is there: the ledger and particles born of splits and merges
    let log = mid.refinement.as_ref().expect("the refinement ledger");
    assert!(log.splits > 0 && log.merges > 0, "{log:?}");
    let born = mid.fluid.id.iter().filter(|&&id| id >= NEW_ID_BASE).count();
    assert!(
        born > 0,
        "no split or merged particle in the mid-run checkpoint"
    );
    let want: State<2> = load_path(&end_path, &expect)
        .unwrap_or_else(|e| panic!("{e}"))
        .value;
    assert_eq!(want.step, 10);

    // resume the mid-run checkpoint with this build's worker, beside the frames already written
    let (_tmp, last) = resume_fixture(&fixture(), "ckpt-000000000005.spck", 5);
    let got: State<2> = load_path(&last, &expect)
        .unwrap_or_else(|e| panic!("{e}"))
        .value;
    assert_eq!(got.step, 10);
    assert!(
        got == want,
        "the resumed run must end exactly where the fixture's run ended (time {} vs {}, {} vs {} particles)",
        got.time,
        want.time,
        got.fluid.len(),
        want.fluid.len()
    );
}
