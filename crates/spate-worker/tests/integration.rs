//! The integration tests of this package, as one test binary (`--test integration`): each
//! `tests/*.rs` file is a module here, so the dependency tree is linked once for all of them
//! rather than once per file. Cargo.toml sets `autotests = false`; a new file in `tests/` must
//! get its `mod` line below (the workspace test `every_test_file_is_a_module`, in the root
//! package's `tests/integration.rs`, fails until it has one). Filter by file with its module
//! name: `cargo test --release -p spate-worker --test integration bad_terrain::`.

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
