//! The integration tests of this package, as one test binary (`--test integration`): each
//! `tests/*.rs` file is a module here, so the dependency tree is linked once for all of them
//! rather than once per file. Cargo.toml sets `autotests = false`; a new file in `tests/` must
//! get its `mod` line below (`every_test_file_is_a_module` fails until it has one). Filter by
//! file with its module name: `cargo test --release -p spate-tests --test integration dam_break_1d::`.

// shared helpers (tests/support/mod.rs)
mod support;

mod dam_break_1d;
mod dam_break_2d;
mod determinism;
mod film_absorption;
mod hump_1d;
mod import_swe_sphysics;
mod inflow_hydrograph;
mod lake_at_rest;
mod lake_at_rest_beds;
mod okushiri_2d;
mod okushiri_raster;
mod open_boundary_wave;
mod radial_dam_break_2d;
mod refinement;
mod thacker_2d;
mod walls;

/// Every `tests/*.rs` file of every package whose tests are one `integration` binary (this
/// one and `crates/*/tests/integration.rs`) is declared as a module there: with
/// `autotests = false`, Cargo would not build a file left out, and its tests would silently
/// never run.
#[test]
fn every_test_file_is_a_module() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut dirs = vec![root.join("tests")];
    for e in std::fs::read_dir(root.join("crates"))
        .expect("crates/")
        .flatten()
    {
        dirs.push(e.path().join("tests"));
    }
    let mut checked = 0;
    for dir in dirs {
        let Ok(me) = std::fs::read_to_string(dir.join("integration.rs")) else {
            continue; // a package with one binary per file (Cargo's default)
        };
        checked += 1;
        let mut n = 0;
        for e in std::fs::read_dir(&dir).expect("tests/").flatten() {
            let name = e.file_name().to_string_lossy().to_string();
            if let Some(stem) = name.strip_suffix(".rs") {
                if stem != "integration" {
                    n += 1;
                    assert!(
                        me.lines().any(|l| l == format!("mod {stem};")),
                        "{}/{name} is not a module of its integration.rs: its tests never run",
                        dir.display()
                    );
                }
            }
        }
        assert!(n > 0, "no test files found in {}", dir.display());
    }
    assert_eq!(
        checked, 5,
        "the workspace has five packages with one integration binary"
    );
}
