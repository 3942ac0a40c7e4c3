//! The integration tests of this package, as one test binary (`--test integration`): each
//! `tests/*.rs` file is a module here, so the dependency tree is linked once for all of them
//! rather than once per file. Cargo.toml sets `autotests = false`; a new file in `tests/` must
//! get its `mod` line below (the workspace test `every_test_file_is_a_module`, in the root
//! package's `tests/integration.rs`, fails until it has one). Filter by file with its module
//! name: `cargo test --release -p spate --test integration cli::`.

// shared helpers (tests/common/mod.rs)
mod common;

mod cli;
mod import;
mod runner;
mod slurm;
