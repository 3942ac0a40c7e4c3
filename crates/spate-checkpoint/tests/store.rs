//! Save/load behaviour of `CheckpointStore`: round trip, rotation, every kind of damage and
//! incompatibility, fallback, stale temporary files.

use std::fs;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use spate_checkpoint::{
    inspect, load_path, verify, CheckpointError, CheckpointMeta, CheckpointStore, Expect,
    FORMAT_VERSION,
};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct State {
    step: u64,
    x: Vec<f64>,
    flags: Vec<u8>,
    name: String,
}

const SCENE: [u8; 32] = [0xab; 32];
const TAG: &str = "2d/av";

fn state(step: u64, n: usize) -> State {
    State {
        step,
        x: (0..n).map(|i| i as f64 * 0.5 + step as f64).collect(),
        flags: (0..n).map(|i| (i % 7) as u8).collect(),
        name: format!("state at {step}"),
    }
}

fn meta(step: u64) -> CheckpointMeta {
    CheckpointMeta {
        solver_version: "0.1.0-test".into(),
        scene_hash: SCENE,
        model_tag: TAG.into(),
        step,
        time: step as f64 * 0.01,
    }
}

fn expect() -> Expect {
    Expect::new(SCENE, TAG)
}

fn store_with(dir: &Path, steps: &[u64]) -> CheckpointStore {
    let store = CheckpointStore::new(dir, 10);
    for &s in steps {
        store.save(&meta(s), &state(s, 100)).expect("save");
    }
    store
}

fn load(
    store: &CheckpointStore,
) -> Result<Option<spate_checkpoint::Loaded<State>>, CheckpointError> {
    store.load_latest::<State>(&expect())
}

/// Rewrites the header CRC after a deliberate header edit, so the file is "intact".
fn fix_header_crc(bytes: &mut [u8]) {
    let h = u32::from_le_bytes(bytes[12..16].try_into().expect("4 bytes")) as usize;
    let crc = crc32fast::hash(&bytes[..h - 4]);
    bytes[h - 4..h].copy_from_slice(&crc.to_le_bytes());
}

fn header_len(path: &Path) -> usize {
    let b = fs::read(path).expect("read");
    u32::from_le_bytes(b[12..16].try_into().expect("4 bytes")) as usize
}

fn damage(path: &Path, f: impl FnOnce(&mut Vec<u8>)) {
    let mut b = fs::read(path).expect("read");
    f(&mut b);
    fs::write(path, b).expect("write");
}

/// Asserts that load_latest falls back from step `newest` to step `previous` with one
/// warning that names the damaged file and contains `reason`.
fn assert_falls_back(store: &CheckpointStore, newest: u64, previous: u64, reason: &str) {
    let loaded = load(store).expect("fallback load").expect("some");
    assert_eq!(loaded.meta.step, previous);
    assert_eq!(loaded.value, state(previous, 100));
    assert_eq!(loaded.warnings.len(), 1, "{:?}", loaded.warnings);
    let w = &loaded.warnings[0];
    let newest_path = store.path_for(newest);
    assert!(w.contains(&newest_path.display().to_string()), "{w}");
    assert!(w.contains(reason), "warning {w:?} lacks {reason:?}");
}

#[test]
fn round_trip() {
    let dir = tempfile::tempdir().expect("tempdir");
    let store = CheckpointStore::new(dir.path().join("checkpoints"), 3);
    assert!(
        load(&store).expect("empty").is_none(),
        "missing dir is empty"
    );
    let st = state(120, 1000);
    let saved = store.save(&meta(120), &st).expect("save");
    assert_eq!(
        saved.path,
        dir.path().join("checkpoints/ckpt-000000000120.spck")
    );
    assert_eq!(saved.bytes, fs::metadata(&saved.path).expect("stat").len());
    assert!(saved.removed.is_empty());

    let loaded = load(&store).expect("load").expect("some");
    assert_eq!(loaded.value, st);
    assert_eq!(loaded.meta, meta(120));
    assert_eq!(loaded.path, saved.path);
    assert!(loaded.warnings.is_empty());

    let info = inspect(&saved.path).expect("inspect");
    assert_eq!(info.meta, meta(120));
    assert_eq!(info.format_version, FORMAT_VERSION);
    assert_eq!(info.file_len, saved.bytes);
    assert_eq!(u64::from(info.header_len) + info.payload_len, saved.bytes);
    verify(&saved.path).expect("verify");

    // --restart FILE from a copy under another name works too.
    let copy = dir.path().join("chosen.spck");
    fs::copy(&saved.path, &copy).expect("copy");
    let again: spate_checkpoint::Loaded<State> = load_path(&copy, &expect()).expect("load_path");
    assert_eq!(again.value, st);
}

#[test]
fn empty_directory_is_none_and_unrelated_files_are_ignored() {
    let dir = tempfile::tempdir().expect("tempdir");
    let store = CheckpointStore::new(dir.path(), 3);
    fs::write(dir.path().join("notes.txt"), "hello").expect("write");
    fs::write(dir.path().join("ckpt-12.spck"), "not padded").expect("write");
    assert!(store.list().expect("list").is_empty());
    assert!(load(&store).expect("load").is_none());
}

#[test]
fn rotation_keeps_newest_n() {
    let dir = tempfile::tempdir().expect("tempdir");
    let store = CheckpointStore::new(dir.path(), 3);
    for s in 1..=6u64 {
        let saved = store.save(&meta(s * 10), &state(s * 10, 10)).expect("save");
        if s == 4 {
            assert_eq!(saved.removed, vec![store.path_for(10)]);
        }
    }
    let steps: Vec<u64> = store.list().expect("list").iter().map(|e| e.step).collect();
    assert_eq!(steps, vec![40, 50, 60]);
    assert_eq!(load(&store).expect("load").expect("some").meta.step, 60);

    // Numeric, not lexical, order even past 12 digits.
    let big = 10_000_000_000_000u64;
    store.save(&meta(big), &state(big, 1)).expect("save big");
    let steps: Vec<u64> = store.list().expect("list").iter().map(|e| e.step).collect();
    assert_eq!(steps, vec![50, 60, big]);

    // keep = 0 behaves as 1: the new checkpoint is never removed.
    let one = CheckpointStore::new(dir.path(), 0);
    one.save(&meta(big + 1), &state(big + 1, 1)).expect("save");
    let steps: Vec<u64> = one.list().expect("list").iter().map(|e| e.step).collect();
    assert_eq!(steps, vec![big + 1]);
}

#[test]
fn same_step_is_replaced() {
    let dir = tempfile::tempdir().expect("tempdir");
    let store = CheckpointStore::new(dir.path(), 3);
    store.save(&meta(5), &state(5, 10)).expect("save");
    store.save(&meta(5), &state(5, 20)).expect("save again");
    assert_eq!(store.list().expect("list").len(), 1);
    assert_eq!(
        load(&store).expect("load").expect("some").value,
        state(5, 20)
    );
}

#[test]
fn truncated_newest_falls_back() {
    let dir = tempfile::tempdir().expect("tempdir");
    let store = store_with(dir.path(), &[1, 2]);
    let newest = store.path_for(2);
    let full = fs::read(&newest).expect("read");
    let h = header_len(&newest);
    for cut in [0, 5, 15, 40, h - 1, h, h + 10, full.len() - 1] {
        fs::write(&newest, &full[..cut]).expect("truncate");
        let err = load_path::<State>(&newest, &expect()).expect_err("truncated");
        assert!(
            matches!(err, CheckpointError::Truncated { .. }),
            "cut {cut}: {err}"
        );
        assert!(err.is_damage() && !err.is_io());
        assert!(err.to_string().contains("is truncated"), "{err}");
        assert_falls_back(&store, 2, 1, "truncated");
    }
}

#[test]
fn trailing_bytes_fall_back() {
    let dir = tempfile::tempdir().expect("tempdir");
    let store = store_with(dir.path(), &[1, 2]);
    damage(&store.path_for(2), |b| b.extend_from_slice(b"junk"));
    let err = load_path::<State>(&store.path_for(2), &expect()).expect_err("trailing");
    assert!(
        matches!(err, CheckpointError::TrailingBytes { .. }),
        "{err}"
    );
    assert_falls_back(&store, 2, 1, "extra bytes");
}

#[test]
fn bit_flip_in_header_falls_back() {
    let dir = tempfile::tempdir().expect("tempdir");
    let store = store_with(dir.path(), &[1, 2]);
    let newest = store.path_for(2);
    let h = header_len(&newest);
    // Every field: version, codec, scene hash, step, time, lengths, CRCs, strings.
    for offset in [9, 17, 30, 55, 63, 70, 77, 81, 85, h - 2] {
        let good = fs::read(&newest).expect("read");
        damage(&newest, |b| b[offset] ^= 0x10);
        let err = load_path::<State>(&newest, &expect()).expect_err("flipped");
        assert!(err.is_damage(), "offset {offset}: {err}");
        assert!(
            matches!(err, CheckpointError::HeaderCorrupt { .. }),
            "offset {offset}: {err}"
        );
        assert_falls_back(&store, 2, 1, "damaged header");
        fs::write(&newest, good).expect("restore");
    }
}

#[test]
fn bit_flip_in_payload_falls_back() {
    let dir = tempfile::tempdir().expect("tempdir");
    let store = store_with(dir.path(), &[1, 2]);
    let newest = store.path_for(2);
    let h = header_len(&newest);
    let good = fs::read(&newest).expect("read");
    for offset in [h, h + 1, h + 100, good.len() / 2, good.len() - 1] {
        damage(&newest, |b| b[offset] ^= 0x01);
        let err = load_path::<State>(&newest, &expect()).expect_err("flipped");
        assert!(
            matches!(err, CheckpointError::PayloadChecksum { .. }),
            "{err}"
        );
        assert!(err.to_string().contains("payload CRC-32"), "{err}");
        assert!(verify(&newest).is_err());
        assert!(inspect(&newest).is_ok(), "header alone is still fine");
        assert_falls_back(&store, 2, 1, "payload CRC-32");
        fs::write(&newest, &good).expect("restore");
    }
}

#[test]
fn wrong_magic_falls_back() {
    let dir = tempfile::tempdir().expect("tempdir");
    let store = store_with(dir.path(), &[1, 2]);
    damage(&store.path_for(2), |b| {
        b[..8].copy_from_slice(b"PK\x03\x04zip!")
    });
    let err = load_path::<State>(&store.path_for(2), &expect()).expect_err("magic");
    assert!(matches!(err, CheckpointError::BadMagic { .. }), "{err}");
    let msg = err.to_string();
    assert!(
        msg.contains("is not a Spate checkpoint") && msg.contains("PK\\x03\\x04zip!"),
        "{msg}"
    );
    assert_falls_back(&store, 2, 1, "not a Spate checkpoint");
}

#[test]
fn other_scene_is_refused_without_fallback() {
    let dir = tempfile::tempdir().expect("tempdir");
    let store = store_with(dir.path(), &[1, 2]);
    let other = Expect::new([0x11; 32], TAG);
    let err = store.load_latest::<State>(&other).expect_err("other scene");
    assert!(
        matches!(err, CheckpointError::SceneMismatch { .. }),
        "{err}"
    );
    assert!(err.is_incompatible() && !err.is_damage() && !err.is_io());
    let msg = err.to_string();
    assert!(
        msg.contains(&store.path_for(2).display().to_string()),
        "{msg}"
    );
    assert!(
        msg.contains(&"ab".repeat(32)) && msg.contains(&"11".repeat(32)),
        "{msg}"
    );
    assert!(msg.contains("belongs to another scene"), "{msg}");
}

#[test]
fn other_model_tag_is_refused_without_fallback() {
    let dir = tempfile::tempdir().expect("tempdir");
    let store = store_with(dir.path(), &[1, 2]);
    let other = Expect::new(SCENE, "1d/av");
    let err = store.load_latest::<State>(&other).expect_err("other model");
    assert!(
        matches!(err, CheckpointError::ModelMismatch { .. }),
        "{err}"
    );
    assert!(err.is_incompatible());
    let msg = err.to_string();
    assert!(msg.contains("'2d/av'") && msg.contains("'1d/av'"), "{msg}");
}

#[test]
fn newer_format_is_refused_with_clear_message() {
    let dir = tempfile::tempdir().expect("tempdir");
    let store = store_with(dir.path(), &[1, 2]);
    let newest = store.path_for(2);
    damage(&newest, |b| {
        b[8..12].copy_from_slice(&3u32.to_le_bytes());
        fix_header_crc(b);
    });
    let err = store.load_latest::<State>(&expect()).expect_err("newer");
    assert!(
        matches!(err, CheckpointError::NewerFormat { found: 3, .. }),
        "{err}"
    );
    assert!(err.is_incompatible());
    assert_eq!(
        err.to_string(),
        format!(
            "checkpoint {} was written by format version 3 but this Spate reads up to version 2: upgrade spate",
            newest.display()
        )
    );
    // `inspect` refuses it the same way.
    assert!(matches!(
        inspect(&newest),
        Err(CheckpointError::NewerFormat { .. })
    ));
}

#[test]
fn unknown_codec_is_refused() {
    let dir = tempfile::tempdir().expect("tempdir");
    let store = store_with(dir.path(), &[1]);
    damage(&store.path_for(1), |b| {
        b[16..18].copy_from_slice(&9u16.to_le_bytes());
        fix_header_crc(b);
    });
    let err = load(&store).expect_err("codec");
    assert!(
        matches!(err, CheckpointError::UnknownCodec { codec: 9, .. }),
        "{err}"
    );
    assert!(err.to_string().contains("upgrade spate"));
}

#[test]
fn version_zero_is_damage() {
    let dir = tempfile::tempdir().expect("tempdir");
    let store = store_with(dir.path(), &[1, 2]);
    damage(&store.path_for(2), |b| {
        b[8..12].copy_from_slice(&0u32.to_le_bytes());
        fix_header_crc(b);
    });
    assert_falls_back(&store, 2, 1, "format version 0");
}

#[test]
fn renamed_file_is_detected() {
    let dir = tempfile::tempdir().expect("tempdir");
    let store = store_with(dir.path(), &[1, 2]);
    fs::rename(store.path_for(2), store.path_for(7)).expect("rename");
    let err = load_path::<State>(&store.path_for(7), &expect()).expect_err("renamed");
    assert!(
        matches!(
            err,
            CheckpointError::StepMismatch {
                name_step: 7,
                header_step: 2,
                ..
            }
        ),
        "{err}"
    );
    assert_falls_back(&store, 7, 1, "named for step 7");
}

#[test]
fn undecodable_payload_falls_back() {
    #[derive(Serialize)]
    struct Other {
        a: String,
    }
    let dir = tempfile::tempdir().expect("tempdir");
    let store = store_with(dir.path(), &[1]);
    store
        .save(&meta(2), &Other { a: "x".into() })
        .expect("save other type");
    assert_falls_back(&store, 2, 1, "does not decode");
}

#[test]
fn all_damaged_is_an_error_listing_each_file() {
    let dir = tempfile::tempdir().expect("tempdir");
    let store = store_with(dir.path(), &[1, 2, 3]);
    damage(&store.path_for(3), |b| b.truncate(20));
    damage(&store.path_for(2), |b| {
        let n = b.len();
        b[n - 1] ^= 0xff;
    });
    damage(&store.path_for(1), |b| b[0] = b'X');
    let err = load(&store).expect_err("none loadable");
    let CheckpointError::NoneLoadable { failures, dir: d } = &err else {
        panic!("wrong error: {err}");
    };
    assert_eq!(d, dir.path());
    let files: Vec<&PathBuf> = failures.iter().map(|(p, _)| p).collect();
    assert_eq!(
        files,
        vec![&store.path_for(3), &store.path_for(2), &store.path_for(1)]
    );
    assert!(!err.is_io());
    let msg = err.to_string();
    for (step, reason) in [
        (3, "truncated"),
        (2, "payload CRC-32"),
        (1, "not a Spate checkpoint"),
    ] {
        let line = msg
            .lines()
            .find(|l| l.contains(&store.path_for(step).display().to_string()))
            .unwrap_or_else(|| panic!("no line for step {step} in {msg}"));
        assert!(line.contains(reason), "{line}");
    }
    assert!(msg.contains("refusing to start from scratch"), "{msg}");
}

#[test]
fn stale_temp_files_are_ignored_and_cleaned() {
    let dir = tempfile::tempdir().expect("tempdir");
    let store = store_with(dir.path(), &[1]);
    // A killed writer's half-written file, and a look-alike with a newer step.
    let stale = dir
        .path()
        .join(".ckpt-000000000009.spck.tmp-4242-deadbeef-0");
    fs::write(&stale, b"SPATECK\0half").expect("write");
    let lookalike = dir.path().join("ckpt-000000000009.spck.tmp");
    fs::write(&lookalike, b"junk").expect("write");
    let steps: Vec<u64> = store.list().expect("list").iter().map(|e| e.step).collect();
    assert_eq!(steps, vec![1]);
    let loaded = load(&store).expect("load").expect("some");
    assert_eq!(loaded.meta.step, 1);
    assert!(loaded.warnings.is_empty());
    assert!(stale.exists(), "loading does not modify the directory");

    store.save(&meta(2), &state(2, 100)).expect("save");
    assert!(!stale.exists(), "save removes stale temporary files");
    assert!(
        lookalike.exists(),
        "save leaves files that are not its own alone"
    );
    // No temporary file of our own is left behind either.
    let leftovers: Vec<_> = fs::read_dir(dir.path())
        .expect("read_dir")
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().starts_with(".ckpt-"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
}

#[test]
fn remove_after_discards_abandoned_history() {
    let dir = tempfile::tempdir().expect("tempdir");
    let store = store_with(dir.path(), &[1, 2, 3]);
    let removed = store.remove_after(1).expect("remove_after");
    assert_eq!(removed, vec![store.path_for(2), store.path_for(3)]);
    assert_eq!(load(&store).expect("load").expect("some").meta.step, 1);
}

#[test]
fn io_errors_are_distinguishable() {
    let dir = tempfile::tempdir().expect("tempdir");
    let file = dir.path().join("a-file");
    fs::write(&file, b"x").expect("write");
    let store = CheckpointStore::new(&file, 3);
    let err = store.save(&meta(1), &state(1, 1)).expect_err("not a dir");
    assert!(err.is_io(), "{err}");
    assert!(
        err.to_string().contains(&file.display().to_string()),
        "{err}"
    );

    let inside = CheckpointStore::new(file.join("sub"), 3);
    let err = inside
        .save(&meta(1), &state(1, 1))
        .expect_err("under a file");
    assert!(err.is_io(), "{err}");

    let err = load_path::<State>(&dir.path().join("missing.spck"), &expect()).expect_err("missing");
    assert!(err.is_io() && err.is_damage(), "{err}");
}

#[test]
fn invalid_meta_is_rejected_before_touching_disk() {
    let dir = tempfile::tempdir().expect("tempdir");
    let store = CheckpointStore::new(dir.path().join("never-created"), 3);
    let mut m = meta(1);
    m.solver_version = "v".repeat(70_000);
    let err = store.save(&m, &state(1, 1)).expect_err("too long");
    assert!(matches!(err, CheckpointError::InvalidMeta { .. }), "{err}");
    assert!(!dir.path().join("never-created").exists());
}

#[test]
fn unencodable_value_is_an_encode_error_and_leaves_no_file() {
    struct Unsized;
    impl Serialize for Unsized {
        fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
            use serde::ser::SerializeSeq;
            let seq = s.serialize_seq(None)?; // bincode needs a length
            seq.end()
        }
    }
    let dir = tempfile::tempdir().expect("tempdir");
    let store = store_with(dir.path(), &[1]);
    let err = store.save(&meta(2), &Unsized).expect_err("unencodable");
    assert!(matches!(err, CheckpointError::Encode { .. }), "{err}");
    assert!(!err.is_io());
    let names: Vec<String> = fs::read_dir(dir.path())
        .expect("read_dir")
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names, vec!["ckpt-000000000001.spck".to_string()]);
}

#[test]
fn concurrent_saves_from_threads_rotate_cleanly() {
    let dir = tempfile::tempdir().expect("tempdir");
    let store = CheckpointStore::new(dir.path(), 2);
    std::thread::scope(|s| {
        for t in 0..4u64 {
            let store = &store;
            s.spawn(move || {
                for i in 0..10u64 {
                    let step = i * 4 + t + 1;
                    store.save(&meta(step), &state(step, 50)).expect("save");
                }
            });
        }
    });
    // Rotation may briefly keep more under contention, never fewer, and never a bad file.
    let entries = store.list().expect("list");
    assert!(entries.len() >= 2, "{entries:?}");
    assert_eq!(entries.last().map(|e| e.step), Some(40));
    for e in &entries {
        verify(&e.path).expect("every remaining file is intact");
    }
    let loaded = load(&store).expect("load").expect("some");
    assert_eq!(loaded.value, state(40, 50));
}

#[test]
fn inspect_prints_a_summary() {
    let dir = tempfile::tempdir().expect("tempdir");
    let store = store_with(dir.path(), &[77]);
    let text = inspect(&store.path_for(77)).expect("inspect").to_string();
    for needle in [
        "format version  2",
        "model           2d/av",
        "step            77",
        "bincode 2.0.1",
    ] {
        assert!(text.contains(needle), "{needle:?} not in\n{text}");
    }
}

#[test]
#[cfg(unix)]
fn every_single_bit_flip_and_every_truncation_is_damage() {
    use std::os::unix::fs::FileExt;
    let dir = tempfile::tempdir().expect("tempdir");
    let store = CheckpointStore::new(dir.path(), 3);
    store.save(&meta(1), &state(1, 4)).expect("save");
    let path = store.path_for(1);
    let good = fs::read(&path).expect("read");
    let expect = expect();
    // Edit in place (pwrite, shrinking set_len): rewriting the file from scratch each time
    // would make ext4 flush on every close and take seconds.
    let file = fs::OpenOptions::new()
        .write(true)
        .open(&path)
        .expect("open");
    for bit in 0..good.len() * 8 {
        let (i, mask) = (bit / 8, 1u8 << (bit % 8));
        file.write_all_at(&[good[i] ^ mask], i as u64)
            .expect("flip");
        match load_path::<State>(&path, &expect) {
            Ok(_) => panic!("flip of bit {bit} went unnoticed"),
            Err(e) => assert!(e.is_damage(), "bit {bit}: {e}"),
        }
        file.write_all_at(&good[i..=i], i as u64).expect("restore");
    }
    load_path::<State>(&path, &expect).expect("restored file loads");
    for len in (0..good.len()).rev() {
        file.set_len(len as u64).expect("truncate");
        match load_path::<State>(&path, &expect) {
            Ok(_) => panic!("truncation to {len} bytes went unnoticed"),
            Err(e) => assert!(
                matches!(e, CheckpointError::Truncated { .. }),
                "len {len}: {e}"
            ),
        }
    }
}
