//! Checkpoints written by spate 0.1.0 (before open boundaries were part of the state) keep
//! loading, and a run resumed from one with this build ends bit-identical to the run 0.1.0
//! finished itself.
//!
//! `tests/fixtures/state-0.1.0/` holds a small 1-D scene (sloping bed, friction, MUSCL, closed
//! ends), the frames (`output/`) and two checkpoints that `spate 0.1.0 run scene.json --checkpoint-every-sim 0.5` wrote
//! of it: step 36 (mid-run) and step 71 (the end). Never regenerate them: they stand for files
//! users already have.

use crate::common;

use common::*;
use spate_checkpoint::{load_path, Expect};
use spate_sph::State;
use std::path::{Path, PathBuf};

fn fixture() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/state-0.1.0")
}

fn expect() -> Expect {
    let path = fixture().join("scene.json");
    let mut s = spate_scene::Scene::from_path(&path).expect("scene");
    let hash = spate_scene::scene_hash(&s, &fixture()).expect("hash");
    // 0.1.0 ran the reference bed terms with direct bed sums (there was no `bed_balance` or
    // `bed_lattice` yet): its checkpoints carry that model's tag, and the worker resumes them
    // with those terms
    s.numerics.bed_balance = Some(spate_scene::BedBalanceSpec::Reference);
    s.numerics.bed_lattice = Some(false);
    let tag = match s.build(&fixture()).expect("build") {
        spate_scene::Simulation::D1(r) => r.solver.model().tag(1),
        spate_scene::Simulation::D2(_) => panic!("the fixture is 1-D"),
    };
    Expect::new(hash, tag)
}

#[test]
fn a_checkpoint_of_version_0_1_0_loads_and_resumes_to_the_same_bits() {
    let expect = expect();
    let mid: State<1> = load_path(&fixture().join("ckpt-000000000036.spck"), &expect)
        .unwrap_or_else(|e| panic!("{e}"))
        .value;
    assert_eq!(mid.step, 36);
    assert!(mid.open.is_none());
    let want: State<1> = load_path(&fixture().join("ckpt-000000000071.spck"), &expect)
        .unwrap_or_else(|e| panic!("{e}"))
        .value;

    // resume the mid-run checkpoint with this build's worker, beside the frames already written
    let (_tmp, last) = resume_fixture(&fixture(), "ckpt-000000000036.spck", 36);
    let got: State<1> = load_path(&last, &expect)
        .unwrap_or_else(|e| panic!("{e}"))
        .value;
    assert_eq!(got.step, 71);
    assert!(
        got == want,
        "the resumed run must end exactly where 0.1.0 ended (time {} vs {})",
        got.time,
        want.time
    );
}
