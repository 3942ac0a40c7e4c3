//! The integration tests of this package, as one test binary (`--test integration`): each
//! `tests/*.rs` file is a module here, so the dependency tree is linked once for all of them
//! rather than once per file. Cargo.toml sets `autotests = false`; a new file in `tests/` must
//! get its `mod` line below (`every_test_file_is_a_module` fails until it has one). Filter by
//! file with its module name: `cargo test --release -p spate-worker --test integration bad_terrain::`.

// shared helpers (tests/common/mod.rs)
mod common;

mod bad_terrain;
mod budget;
mod faults;
mod floodmaps;
mod format_2_checkpoint;
mod interruptions;
mod job;
mod legacy_checkpoint;
mod okushiri_raster_maps;
mod outputs;

/// Every `tests/*.rs` file is declared above: with `autotests = false`, Cargo would not build a
/// file left out, and its tests would silently never run.
#[test]
fn every_test_file_is_a_module() {
    let me = include_str!("integration.rs");
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests");
    let mut n = 0;
    for e in std::fs::read_dir(&dir).expect("tests/").flatten() {
        let name = e.file_name().to_string_lossy().to_string();
        if let Some(stem) = name.strip_suffix(".rs") {
            if stem != "integration" {
                n += 1;
                assert!(
                    me.lines().any(|l| l == format!("mod {stem};")),
                    "tests/{name} is not a module of tests/integration.rs: its tests never run"
                );
            }
        }
    }
    assert!(n > 0, "no test files found in {}", dir.display());
}
