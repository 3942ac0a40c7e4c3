//! Checkpoint throughput: durable save and load of particle-sized payloads.
//!
//! `cargo run --release -p spate-checkpoint --example ckpt_bench [DIR] [REPEATS]`
//!
//! The state is 16 `Vec<f64>` of length N (128 bytes per particle, like a 2-D particle set
//! with positions, velocities, depth, smoothing length, mass, area, ...), for N = 10^4, 10^5,
//! 10^6. Each save is the real thing: temporary file, fsync, rename, directory fsync,
//! rotation. Loads read from the page cache (the file was just written), verify the CRC and
//! decode. Prints figures only; it asserts nothing about time.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};
use spate_checkpoint::{CheckpointMeta, CheckpointStore, Expect};

#[derive(Serialize, Deserialize, PartialEq)]
struct Particles {
    columns: [Vec<f64>; 16],
}

fn particles(n: usize) -> Particles {
    Particles {
        columns: std::array::from_fn(|c| (0..n).map(|i| (i * 16 + c) as f64 * 1e-3).collect()),
    }
}

fn median(mut v: Vec<Duration>) -> Duration {
    v.sort();
    v[v.len() / 2]
}

fn mbps(bytes: u64, d: Duration) -> f64 {
    bytes as f64 / 1e6 / d.as_secs_f64()
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let tmp;
    let dir: PathBuf = match args.next() {
        Some(d) => PathBuf::from(d),
        None => {
            tmp = tempfile::tempdir()?;
            tmp.path().to_path_buf()
        }
    };
    let repeats: usize = args.next().map(|s| s.parse()).transpose()?.unwrap_or(5);
    let ckpt_dir = dir.join("bench-checkpoints");
    if ckpt_dir.exists() {
        std::fs::remove_dir_all(&ckpt_dir)?; // leftovers of an earlier run would be "newer"
    }
    let store = CheckpointStore::new(ckpt_dir, 2);
    let mut step = 0u64;
    let expect = Expect::new([1; 32], "2d/bench");
    println!("checkpoint directory: {}", store.dir().display());
    println!(
        "{:>9} {:>7} {:>9} {:>10} {:>9} {:>10} {:>12} {:>12}",
        "particles",
        "MB",
        "save ms",
        "save MB/s",
        "load ms",
        "load MB/s",
        "encode MB/s",
        "decode MB/s"
    );
    for n in [10_000usize, 100_000, 1_000_000] {
        let state = particles(n);
        let mut saves = Vec::new();
        let mut loads = Vec::new();
        let mut encodes = Vec::new();
        let mut decodes = Vec::new();
        let mut bytes = 0;
        let mut mem: Vec<u8> = Vec::with_capacity(n * 128 + 1024);
        for r in 0..repeats {
            let meta = CheckpointMeta {
                solver_version: env!("CARGO_PKG_VERSION").into(),
                scene_hash: [1; 32],
                model_tag: "2d/bench".into(),
                step,
                time: r as f64,
            };
            // Encoding alone into memory (no disk), to separate CPU cost from the disk's.
            let t = Instant::now();
            mem.clear();
            spate_checkpoint::codec::encode_into(&state, &mut mem)
                .map_err(|e| format!("encode: {e:?}"))?;
            encodes.push(t.elapsed());
            std::hint::black_box(&mem);
            let t = Instant::now();
            let back: Particles =
                spate_checkpoint::codec::decode_exact(spate_checkpoint::codec::CODEC_ID, &mem)?;
            decodes.push(t.elapsed());
            std::hint::black_box(&back);

            step += 1;
            let t = Instant::now();
            let saved = store.save(&meta, &state)?;
            saves.push(t.elapsed());
            bytes = saved.bytes;

            let t = Instant::now();
            let loaded = store
                .load_latest::<Particles>(&expect)?
                .ok_or("checkpoint vanished")?;
            loads.push(t.elapsed());
            if loaded.value != state {
                return Err("round trip mismatch".into());
            }
        }
        let (s, l) = (median(saves), median(loads));
        let (e, d) = (median(encodes), median(decodes));
        println!(
            "{:>9} {:>7.1} {:>9.1} {:>10.0} {:>9.1} {:>10.0} {:>12.0} {:>12.0}",
            n,
            bytes as f64 / 1e6,
            s.as_secs_f64() * 1e3,
            mbps(bytes, s),
            l.as_secs_f64() * 1e3,
            mbps(bytes, l),
            mbps(bytes, e),
            mbps(bytes, d),
        );
    }
    println!(
        "(medians of {repeats} runs; save = durable: fsync file + rename + fsync directory; \
         load = read + CRC + decode from the page cache; encode/decode = codec alone, in memory)"
    );
    Ok(())
}
