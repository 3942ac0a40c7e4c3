//! The committed format-version-1 checkpoint must load, forever.
//!
//! `tests/fixtures/checkpoint/v1/ckpt-000000000042.spck` (at the workspace root) was written
//! by `regenerate_v1_fixture` below. If this test fails after a change, the change broke
//! reading existing checkpoints: bump `FORMAT_VERSION` and add a migration instead of
//! regenerating the file. Regenerate only to *add* a fixture of a new version:
//! `cargo test -p spate-checkpoint --test integration -- --ignored regenerate_v1_fixture`.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};
use spate_checkpoint::{inspect, load_path, verify, CheckpointMeta, CheckpointStore, Expect};

/// A miniature of a solver state, exercising the serde shapes a real one uses.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct FixtureState {
    time: f64,
    step: u64,
    dt: f64,
    x: Vec<[f64; 2]>,
    depth: Vec<f64>,
    flags: Vec<u8>,
    output_counter: u32,
    series_position: Option<(u64, f64)>,
    boundary: Boundary,
    label: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
enum Boundary {
    Closed,
    Inflow { index: i64, rate: f64 },
}

const SCENE: [u8; 32] = [
    0x5b, 0x0e, 0x3a, 0x91, 0x22, 0x4f, 0xd7, 0x08, 0x6c, 0xe1, 0x73, 0x19, 0xaa, 0x40, 0x0b, 0x5d,
    0x88, 0x31, 0xc2, 0x7e, 0x04, 0x96, 0xf3, 0x2d, 0x61, 0xbe, 0x17, 0x4a, 0xd0, 0x39, 0x85, 0xec,
];
const TAG: &str = "2d/av+muscl";

fn fixture_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tests/fixtures/checkpoint/v1")
}

fn fixture_meta() -> CheckpointMeta {
    CheckpointMeta {
        solver_version: "0.1.0".into(),
        scene_hash: SCENE,
        model_tag: TAG.into(),
        step: 42,
        time: 0.105,
    }
}

fn fixture_state() -> FixtureState {
    FixtureState {
        time: 0.105,
        step: 42,
        dt: 2.5e-3,
        x: (0..8)
            .map(|i| [i as f64 * 0.1, -(i as f64) * 0.2])
            .collect(),
        // Values whose bits matter: negative zero, a subnormal, extremes.
        depth: vec![1.0, -0.0, 5e-324, f64::MAX, f64::MIN_POSITIVE, 1.0 / 3.0],
        flags: vec![0, 1, 2, 255],
        output_counter: 7,
        series_position: Some((3, 0.25)),
        boundary: Boundary::Inflow {
            index: -4,
            rate: 1.5,
        },
        label: "fixture v1 — ünïcode".into(),
    }
}

#[test]
fn committed_v1_fixture_loads() {
    let path = fixture_dir().join("ckpt-000000000042.spck");
    let expect = Expect::new(SCENE, TAG);
    let loaded = load_path::<FixtureState>(&path, &expect)
        .unwrap_or_else(|e| panic!("the committed v1 fixture no longer loads: {e}"));
    let want = fixture_state();
    assert_eq!(loaded.value, want);
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(
        bits(&loaded.value.depth),
        bits(&want.depth),
        "bit-exact floats"
    );
    assert_eq!(loaded.meta, fixture_meta());
    assert!(loaded.warnings.is_empty());

    // The header is what the crate documentation says, byte for byte.
    let bytes = std::fs::read(&path).expect("read fixture");
    assert_eq!(&bytes[0..8], b"SPATECK\0");
    assert_eq!(&bytes[8..12], &1u32.to_le_bytes(), "format version");
    let h = u32::from_le_bytes(bytes[12..16].try_into().expect("4")) as usize;
    assert_eq!(h, 80 + 2 + "0.1.0".len() + 2 + TAG.len() + 4);
    assert_eq!(&bytes[16..18], &1u16.to_le_bytes(), "codec");
    assert_eq!(&bytes[20..52], &SCENE);
    assert_eq!(&bytes[52..60], &42u64.to_le_bytes());
    assert_eq!(&bytes[60..68], &0.105f64.to_bits().to_le_bytes());
    let p = u64::from_le_bytes(bytes[68..76].try_into().expect("8")) as usize;
    assert_eq!(bytes.len(), h + p);
    assert_eq!(&bytes[76..80], &crc32fast::hash(&bytes[h..]).to_le_bytes());
    assert_eq!(&bytes[80..82], &5u16.to_le_bytes());
    assert_eq!(&bytes[82..87], b"0.1.0");
    assert_eq!(
        &bytes[h - 4..h],
        &crc32fast::hash(&bytes[..h - 4]).to_le_bytes()
    );
    // The payload starts with the first field, `time`, as 8 little-endian bytes.
    assert_eq!(&bytes[h..h + 8], &0.105f64.to_bits().to_le_bytes());

    let info = inspect(&path).expect("inspect");
    assert_eq!(info.format_version, 1);
    verify(&path).expect("verify");

    // And through the store, as a worker resuming would.
    let store = CheckpointStore::new(fixture_dir(), 3);
    let latest = store
        .load_latest::<FixtureState>(&expect)
        .expect("load_latest")
        .expect("some");
    assert_eq!(latest.value, want);
}

#[test]
#[ignore = "rewrites the committed fixture; run by hand only to add a new format's fixture"]
fn regenerate_v1_fixture() {
    let store = CheckpointStore::new(fixture_dir(), 3);
    let saved = store
        .save(&fixture_meta(), &fixture_state())
        .expect("write fixture");
    println!("wrote {} ({} bytes)", saved.path.display(), saved.bytes);
}
