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

/// A checkpoint of a version before the bed lattice (the balanced bed form, direct bed sums:
/// model tag `…/wb=1`) of a scene that omits `numerics.bed_lattice` resumes with the direct
/// sums it ran with and ends where that version's uninterrupted run ends. (This version's
/// own run of the scene reads the bed from the lattice, model `…/wb=1/lattice=1`.)
#[test]
fn a_checkpoint_written_before_the_bed_lattice_resumes_with_the_direct_sums() {
    use spate_checkpoint::{CheckpointMeta, CheckpointStore};
    let tmp = tempfile::tempdir().expect("tempdir");
    // the fixture's scene without frames (a resume needs the frames before its checkpoint)
    let mut json: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(fixture().join("scene.json")).expect("read scene"),
    )
    .expect("scene json");
    json["output"] = serde_json::json!({ "csv": false });
    let path = tmp.path().join("scene.json");
    std::fs::write(&path, json.to_string()).expect("write scene");
    let scene = spate_scene::Scene::from_path(&path).expect("scene");
    let mut old = scene.clone();
    old.numerics.bed_lattice = Some(false);
    let build = |s: &spate_scene::Scene| match s.build(tmp.path()).expect("build") {
        spate_scene::Simulation::D1(r) => r,
        spate_scene::Simulation::D2(_) => panic!("the fixture is 1-D"),
    };
    let (now_tag, old_tag) = (
        build(&scene).solver.model().tag(1),
        build(&old).solver.model().tag(1),
    );
    assert_eq!(now_tag, format!("{old_tag}/lattice=1"));
    assert!(old_tag.ends_with("/wb=1"), "{old_tag}");

    // what the older version wrote: its run stopped at step 30, checkpointed under the
    // scene's own hash (the scene file has no `bed_lattice`)
    let hash = spate_scene::scene_hash(&scene, tmp.path()).expect("hash");
    let mut run = build(&old);
    while run.state.step < 30 {
        run.solver.step(&mut run.state).expect("step");
    }
    let dir = tmp.path().join("run");
    let meta = CheckpointMeta {
        solver_version: "0.9.0".into(),
        scene_hash: hash,
        model_tag: old_tag.clone(),
        step: run.state.step,
        time: run.state.time,
    };
    CheckpointStore::new(dir.join("checkpoints"), 3)
        .save(&meta, &run.state)
        .expect("save");
    // ... and where its uninterrupted run ends
    loop {
        if run.solver.step(&mut run.state).expect("step").finished {
            break;
        }
    }

    resume_and_compare(
        &path,
        &dir,
        hash,
        old_tag,
        &run.state,
        "before the bed lattice",
    );
}

/// The radial dam break with splitting everywhere, coarse (4 m: 531 particles, steps of at
/// most 0.05 s), to 1 s.
fn coarse_radial_split_json() -> serde_json::Value {
    let mut json = job_json("radial-dam-break-2d-split");
    json["fluid"][0]["spacing"] = serde_json::json!(4.0);
    json["refinement"]["grid_spacing"] = serde_json::json!([4.0, 4.0]);
    json["numerics"]["time_step"]["max"] = serde_json::json!(0.05);
    json["time"] = serde_json::json!({ "end": 1.0, "output_interval": 0.5 });
    json
}

/// The scatter depth solve of the versions before 2026-12-25 (`refinement.active_set`).
fn with_list_rows(s: &mut spate_scene::Scene) {
    if let Some(r) = s.refinement.as_mut() {
        r.active_set = Some(spate_scene::ActiveSetSpec::ListRows);
    }
}

/// The check on the refined runs' checkpoint: particles have split by then, so the older
/// and newer models have already taken different steps.
fn split_before_the_checkpoint(st: &State<2>) {
    assert!(
        st.refinement.as_ref().is_some_and(|l| l.splits > 0),
        "no split before the checkpoint"
    )
}

/// A checkpoint of a refined run of the version before the spread split hexagons (hexagons
/// turned to the flow: model tag without `/spread=1`, nor the later `/active=1`) of a scene
/// that omits `refinement.split.orientation` and `refinement.active_set` resumes with the
/// hexagons turned to the flow (and the list rows' active set) and ends where that version's
/// uninterrupted run ends, not where this version's run of the scene ends.
#[test]
fn a_refined_checkpoint_written_before_the_spread_hexagons_resumes_turned_to_the_flow() {
    let tmp = tempfile::tempdir().expect("tempdir");
    resume_2d_legacy_checkpoint(
        tmp.path(),
        coarse_radial_split_json(),
        Legacy {
            make_old: |s| {
                with_list_rows(s);
                if let Some(sp) = s.refinement.as_mut().and_then(|r| r.split.as_mut()) {
                    sp.orientation = Some(spate_scene::SplitOrientationSpec::Velocity);
                }
            },
            suffix: "/spread=1/active=1",
            // after the run's first splits
            stop_at: 5,
            version: "0.11.0",
            warning: "before the spread split hexagons",
            what: "hexagon turns",
        },
        split_before_the_checkpoint,
    );
}

/// A checkpoint of a refined run of the version before the scatter depth solve's exact
/// active set (model tag without `/active=1`) of a scene that omits `refinement.active_set`
/// resumes with the list rows' active set and ends where that version's uninterrupted run
/// ends, not where this version's run of the scene ends.
#[test]
fn a_refined_checkpoint_written_before_the_exact_active_set_resumes_with_the_list_rows() {
    let tmp = tempfile::tempdir().expect("tempdir");
    resume_2d_legacy_checkpoint(
        tmp.path(),
        coarse_radial_split_json(),
        Legacy {
            make_old: with_list_rows,
            suffix: "/active=1",
            stop_at: 5,
            version: "0.13.0",
            warning: "before the exact active set of the scatter depth solve",
            what: "active sets",
        },
        split_before_the_checkpoint,
    );
}

/// A checkpoint of the version before the bed read from its formula (Thacker's paraboloid
/// summed from the bottom particles: model tag without `/exact=1`) of a scene that omits
/// `numerics.exact_bed` resumes with the sums and ends where that version's uninterrupted
/// run ends, not where this version's run of the scene ends.
#[test]
fn a_checkpoint_written_before_the_exact_bed_resumes_with_the_summed_bed() {
    let tmp = tempfile::tempdir().expect("tempdir");
    // Thacker's basin at 200 m (about 700 particles), for 400 s
    let mut json = job_json("thacker-2d");
    json["fluid"][0]["spacing"] = serde_json::json!(200.0);
    json["bed"]["spacing"] = serde_json::json!(200.0);
    json["time"] = serde_json::json!({ "end": 400.0, "output_interval": 200.0 });
    resume_2d_legacy_checkpoint(
        tmp.path(),
        json,
        Legacy {
            make_old: |s| s.numerics.exact_bed = Some(false),
            suffix: "/exact=1",
            stop_at: 10,
            version: "0.12.0",
            warning: "before the bed read from its formula",
            what: "beds",
        },
        |_| {},
    );
}

/// A shipped scene of `jobs/` as JSON, to be edited before it is written out.
fn job_json(name: &str) -> serde_json::Value {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../../jobs/{name}.json"));
    serde_json::from_str(&std::fs::read_to_string(path).expect("read scene")).expect("scene json")
}

/// An older version of a 2-D scene's model: how its scene differs, the model-tag suffix this
/// version adds, where its run is checkpointed and what the worker warns on resuming it.
struct Legacy {
    make_old: fn(&mut spate_scene::Scene),
    suffix: &'static str,
    stop_at: u64,
    version: &'static str,
    warning: &'static str,
    /// What differs between the two runs, for the message if they do not differ.
    what: &'static str,
}

/// Write the 2-D scene `json` (its outputs turned off) into `dir`, check that this version's
/// model tag is the older one's plus `legacy.suffix`, checkpoint the older model's run at
/// step `legacy.stop_at` under the scene's own hash (`at_checkpoint` checks its state
/// there), and resume that checkpoint with the worker: it must end where the older model's
/// uninterrupted run ends, which differs from this version's run of the scene.
fn resume_2d_legacy_checkpoint(
    dir: &Path,
    mut json: serde_json::Value,
    legacy: Legacy,
    at_checkpoint: impl Fn(&State<2>),
) {
    use spate_checkpoint::{CheckpointMeta, CheckpointStore};
    json["output"] = serde_json::json!({ "csv": false });
    let path = dir.join("scene.json");
    std::fs::write(&path, json.to_string()).expect("write scene");
    let scene = spate_scene::Scene::from_path(&path).expect("scene");
    let mut old = scene.clone();
    (legacy.make_old)(&mut old);
    let build = |s: &spate_scene::Scene| match s.build(dir).expect("build") {
        spate_scene::Simulation::D2(r) => r,
        spate_scene::Simulation::D1(_) => panic!("the scene is 2-D"),
    };
    let (now_tag, old_tag) = (
        build(&scene).solver.model().tag(2),
        build(&old).solver.model().tag(2),
    );
    assert_eq!(now_tag, format!("{old_tag}{}", legacy.suffix));
    let run_to_end = |run: &mut spate_scene::Run<2>| loop {
        if run.solver.step(&mut run.state).expect("step").finished {
            break;
        }
    };
    // this version's own uninterrupted run, for contrast
    let mut now = build(&scene);
    run_to_end(&mut now);

    // what the older version wrote: its run stopped at `stop_at`, checkpointed under the
    // scene's own hash
    let hash = spate_scene::scene_hash(&scene, dir).expect("hash");
    let mut run = build(&old);
    while run.state.step < legacy.stop_at {
        run.solver.step(&mut run.state).expect("step");
    }
    at_checkpoint(&run.state);
    let run_dir = dir.join("run");
    let meta = CheckpointMeta {
        solver_version: legacy.version.into(),
        scene_hash: hash,
        model_tag: old_tag.clone(),
        step: run.state.step,
        time: run.state.time,
    };
    CheckpointStore::new(run_dir.join("checkpoints"), 3)
        .save(&meta, &run.state)
        .expect("save");
    run_to_end(&mut run);
    assert!(
        run.state != now.state,
        "the two {} gave the same run: the test would prove nothing",
        legacy.what
    );

    resume_and_compare(&path, &run_dir, hash, old_tag, &run.state, legacy.warning);
}

/// Resume the newest checkpoint in `dir` with the worker binary (one thread) and check that
/// it warned with `warning` and ended exactly at `want`, the older version's own end state.
fn resume_and_compare<const D: usize>(
    path: &Path,
    dir: &Path,
    hash: [u8; 32],
    old_tag: String,
    want: &State<D>,
    warning: &str,
) where
    State<D>: serde::de::DeserializeOwned,
{
    let mut c = std::process::Command::new(worker());
    c.arg("--scene").arg(path).arg("--dir").arg(dir).args([
        "-q",
        "--restart",
        "1",
        "--threads",
        "1",
    ]);
    let (status, stderr) = output(c);
    assert_eq!(status.code(), Some(0), "{stderr}");
    let warned = log_events(&dir.join("log.jsonl"))
        .into_iter()
        .any(|e| e["message"].as_str().is_some_and(|m| m.contains(warning)));
    assert!(warned, "no warning \"{warning}\" in the worker's log");
    let got: State<D> = load_path(
        &newest_checkpoint(dir).expect("a final checkpoint"),
        &Expect::new(hash, old_tag),
    )
    .unwrap_or_else(|e| panic!("{e}"))
    .value;
    assert!(
        got == *want,
        "the resumed run must end where the older version's run ends (time {} vs {})",
        got.time,
        want.time
    );
}
