//! Spate's checkpoint container: versioned, checksummed, atomically written files that hold
//! any `serde` value (in practice the solver's `State<D>`), with rotation and a loader that
//! falls back past damaged files but never past a file of another scene or a newer format.
//!
//! This crate knows nothing of the solver beyond `Serialize`/`DeserializeOwned`; the
//! solver's identity enters only through [`CheckpointMeta`] (solver version, scene hash,
//! model tag, step, time).
//!
//! # Files
//!
//! A [`CheckpointStore`] manages one directory (a job's `checkpoints/`). A checkpoint of step
//! `s` is named `ckpt-<s zero-padded to 12 digits>.spck`, e.g. `ckpt-000000000120.spck`, so
//! that lexical order is numeric order in `ls`; the loader nevertheless parses the step from
//! the name, sorts numerically, and checks the name against the step in the header.
//! Temporary files are named `.ckpt-<step>.spck.tmp-<writer>-<n>`: hidden, and never
//! matching the checkpoint pattern, so a half-written file is never mistaken for a
//! checkpoint; stale ones left by a killed writer are ignored by loading and removed by the
//! next [`CheckpointStore::save`].
//!
//! # Durability
//!
//! [`CheckpointStore::save`] writes the temporary file (header placeholder, streamed payload,
//! then the final header), `fsync`s it, closes it checking the error of `close(2)`, renames it
//! over the final name, and `fsync`s the directory; only then are old checkpoints beyond the
//! newest `keep` removed (and the directory fsynced again). Every write, flush, fsync, close,
//! rename and unlink error is returned; none is ignored. A crash at any point leaves either
//! the previous set of checkpoints or the previous set plus the new one.
//!
//! # File format, versions 1 and 2 (all integers little endian)
//!
//! Both versions share this layout; version 2 only allows the payload to carry trailing
//! state fields that version 1 lacks (see [`FORMAT_VERSION`]). Files are written as the
//! newest version and every older version is read.
//!
//! | offset  | size | field |
//! |--------:|-----:|-------|
//! | 0       | 8    | magic `b"SPATECK\0"` (`53 50 41 54 45 43 4b 00`) |
//! | 8       | 4    | format version, `u32` (1 or 2) |
//! | 12      | 4    | header length `H`, `u32`: bytes from offset 0 to the first payload byte, including the header CRC |
//! | 16      | 2    | payload codec id, `u16`: 1 = bincode 2.0.1 via serde, standard config, fixed-width integers, little endian |
//! | 18      | 2    | reserved, `u16` = 0 |
//! | 20      | 32   | scene hash (SHA-256 of the canonical scene JSON, computed by `spate-scene`) |
//! | 52      | 8    | step, `u64` |
//! | 60      | 8    | simulated time, `f64` as IEEE-754 bits |
//! | 68      | 8    | payload length `P`, `u64` |
//! | 76      | 4    | payload CRC-32, `u32` (over the `P` payload bytes) |
//! | 80      | 2    | solver version length `S`, `u16` |
//! | 82      | S    | solver version, UTF-8 |
//! | 82+S    | 2    | model tag length `M`, `u16` |
//! | 84+S    | M    | model tag, UTF-8 (dimension and model preset, e.g. `2d/av+muscl`) |
//! | 84+S+M  | …    | reserved for fields appended later within a version; skipped by readers |
//! | H−4     | 4    | header CRC-32, `u32`, over bytes `0 .. H−4` |
//! | H       | P    | payload, encoded with the codec named at offset 16 |
//!
//! The file is exactly `H + P` bytes. The header CRC covers the payload CRC, so together they
//! form one checksum over header and payload, while letting the header be verified alone
//! (`inspect` reads only `H` bytes, even for a 150 MB checkpoint).
//!
//! **Frozen for every future version:** the first 16 bytes (magic, version, `H`), the rule
//! that the last 4 header bytes are a CRC-32 of the rest of the header, and `H ≤ 1 MiB`.
//! A reader therefore verifies the header CRC *before* trusting the version: a bit flip in
//! the version field is damage (fall back), while an intact file of a newer version is
//! refused with "upgrade spate".
//!
//! **Why CRC-32 (`crc32fast`):** checkpoints need protection against accidental damage
//! (torn writes, truncation, media or transfer bit flips), not against an adversary, so a
//! cryptographic hash buys nothing. CRC-32 detects every burst of up to 32 flipped bits and
//! every odd number of flipped bits, misses random damage with probability 2⁻³², and
//! `crc32fast` (already a workspace dependency, widely used, e.g. by `flate2`) runs at many
//! GB/s with PCLMULQDQ/ARMv8 CRC instructions, so it is never the bottleneck of a save.
//!
//! # Loading
//!
//! [`CheckpointStore::load_latest`] tries files newest first. Damage ([`CheckpointError::is_damage`]:
//! wrong magic, truncation, CRC mismatch, name/header step mismatch, undecodable payload,
//! unreadable file) makes it fall back to the previous file and record a warning naming the
//! file and the reason. An intact file of another scene, another model tag, or a newer
//! format/codec ([`CheckpointError::is_incompatible`]) stops loading with that error: resuming
//! an older checkpoint instead would silently throw work away. It returns `Ok(None)` only
//! when the directory holds no checkpoint files at all; when files exist but none loads, it
//! returns [`CheckpointError::NoneLoadable`] listing every file and its reason.

//!
//! # Example
//!
//! ```
//! use spate_checkpoint::{CheckpointMeta, CheckpointStore, Expect, DEFAULT_KEEP};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! # let tmp = tempfile::tempdir()?;
//! let store = CheckpointStore::new(tmp.path().join("checkpoints"), DEFAULT_KEEP);
//! let meta = CheckpointMeta {
//!     solver_version: "0.1.0".into(),
//!     scene_hash: [0x2a; 32],
//!     model_tag: "1d/av".into(),
//!     step: 10,
//!     time: 0.5,
//! };
//! let saved = store.save(&meta, &vec![1.0f64, 2.0])?;
//! assert!(saved.path.ends_with("ckpt-000000000010.spck"));
//!
//! let expect = Expect::new([0x2a; 32], "1d/av");
//! match store.load_latest::<Vec<f64>>(&expect)? {
//!     None => println!("no checkpoint: new run"),
//!     Some(loaded) => {
//!         for w in &loaded.warnings {
//!             eprintln!("warning: {w}"); // the caller logs fallbacks
//!         }
//!         assert_eq!(loaded.value, vec![1.0, 2.0]);
//!         assert_eq!(loaded.meta.step, 10);
//!     }
//! }
//! # Ok(())
//! # }
//! ```

#![deny(missing_docs)]

pub mod codec;
mod error;
mod format;
mod fsutil;

use std::fs::{self, File, OpenOptions};
use std::io::{self, BufWriter, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::OnceLock;

use serde::de::DeserializeOwned;
use serde::Serialize;

pub use error::CheckpointError;
pub use format::{FORMAT_VERSION, MAGIC};

use fsutil::{close_checked, sync_dir, HashingWriter};

/// How many checkpoints a store keeps when the job's policy does not say.
pub const DEFAULT_KEEP: usize = 3;

/// Size of the write buffer between the encoder and the file: large enough that the CRC
/// and the `write(2)` calls see big chunks, small enough to be irrelevant next to the state.
const WRITE_BUFFER: usize = 1 << 20;

/// What a checkpoint says about itself, stored in its header.
#[derive(Debug, Clone, PartialEq)]
pub struct CheckpointMeta {
    /// Version of the solver that wrote the file (informational; e.g. `env!("CARGO_PKG_VERSION")`).
    pub solver_version: String,
    /// Hash of the scene the run belongs to; loading refuses a file of another scene.
    pub scene_hash: [u8; 32],
    /// Dimension and model preset (e.g. `2d/av+muscl`); loading refuses a different tag
    /// because the payload type depends on it.
    pub model_tag: String,
    /// Solver step count at the checkpoint; also the number in the file name.
    pub step: u64,
    /// Simulated time at the checkpoint, in seconds.
    pub time: f64,
}

/// What a run requires of a checkpoint before it may resume from it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Expect {
    /// The hash of this run's scene.
    pub scene_hash: [u8; 32],
    /// This run's dimension/model tag.
    pub model_tag: String,
}

impl Expect {
    /// Builds the expectation for a run of `scene_hash` with model `model_tag`.
    pub fn new(scene_hash: [u8; 32], model_tag: impl Into<String>) -> Self {
        Self {
            scene_hash,
            model_tag: model_tag.into(),
        }
    }
}

/// A checkpoint written by [`CheckpointStore::save`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Saved {
    /// Final path of the new checkpoint.
    pub path: PathBuf,
    /// Size of the file in bytes (header + payload).
    pub bytes: u64,
    /// Older checkpoints removed by rotation.
    pub removed: Vec<PathBuf>,
}

/// A checkpoint read back, with the warnings about newer files that had to be skipped.
#[derive(Debug, Clone, PartialEq)]
pub struct Loaded<T> {
    /// The decoded payload.
    pub value: T,
    /// The header's metadata.
    pub meta: CheckpointMeta,
    /// The file it came from.
    pub path: PathBuf,
    /// One message per newer checkpoint that was damaged and skipped (file and reason);
    /// empty when the newest file loaded. The caller must log these.
    pub warnings: Vec<String>,
}

/// A checkpoint file found in the store's directory (by name; not yet validated).
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
pub struct CheckpointEntry {
    /// Step parsed from the file name.
    pub step: u64,
    /// Path of the file.
    pub path: PathBuf,
}

/// Header-level description of a checkpoint file, as returned by [`inspect`] and [`verify`].
#[derive(Debug, Clone, PartialEq)]
pub struct CheckpointInfo {
    /// The file.
    pub path: PathBuf,
    /// Format version of the file.
    pub format_version: u32,
    /// Payload codec id.
    pub codec: u16,
    /// Human-readable codec name.
    pub codec_name: &'static str,
    /// The header's metadata.
    pub meta: CheckpointMeta,
    /// Header length in bytes (offset of the payload).
    pub header_len: u32,
    /// Payload length in bytes.
    pub payload_len: u64,
    /// CRC-32 of the payload recorded in the header.
    pub payload_crc: u32,
    /// Size of the file in bytes.
    pub file_len: u64,
}

impl std::fmt::Display for CheckpointInfo {
    /// A short multi-line summary for humans (`spate checkpoint inspect`).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(f, "{}", self.path.display())?;
        writeln!(f, "  format version  {}", self.format_version)?;
        writeln!(f, "  codec           {} ({})", self.codec, self.codec_name)?;
        writeln!(f, "  solver version  {}", self.meta.solver_version)?;
        writeln!(f, "  model           {}", self.meta.model_tag)?;
        writeln!(f, "  scene hash      {}", error::hex(&self.meta.scene_hash))?;
        writeln!(f, "  step            {}", self.meta.step)?;
        writeln!(f, "  time            {}", self.meta.time)?;
        write!(
            f,
            "  size            {} bytes (header {}, payload {}, payload CRC-32 {:08x})",
            self.file_len, self.header_len, self.payload_len, self.payload_crc
        )
    }
}

/// The file name of the checkpoint of `step`: `ckpt-<step, 12 digits>.spck`.
pub fn file_name(step: u64) -> String {
    format!("ckpt-{step:012}.spck")
}

/// Parses the step out of a checkpoint file name; `None` for anything that is not exactly
/// a name [`file_name`] produces (temporary files, backups, other files).
pub fn parse_file_name(name: &str) -> Option<u64> {
    let digits = name.strip_prefix("ckpt-")?.strip_suffix(".spck")?;
    if digits.len() < 12 || !digits.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    let step: u64 = digits.parse().ok()?;
    (file_name(step) == name).then_some(step)
}

/// Whether `name` is one of this crate's temporary files.
fn is_temp_name(name: &str) -> bool {
    name.starts_with(".ckpt-") && name.contains(".spck.tmp-")
}

/// Identifies this process in temporary file names: pid plus start time, so that a stale
/// temporary file of a killed writer that happened to have the same pid (pid 1 in a
/// container) is still recognised as someone else's.
fn writer_tag() -> &'static str {
    static TAG: OnceLock<String> = OnceLock::new();
    TAG.get_or_init(|| {
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos())
            .unwrap_or(0);
        format!("{}-{:x}", std::process::id(), nanos)
    })
}

/// A directory of rotating checkpoints.
///
/// One process writes a given directory at a time (the job lock of `spate-jobs` ensures it);
/// any number may read it. Saves from several threads of that process are safe.
#[derive(Debug, Clone)]
pub struct CheckpointStore {
    dir: PathBuf,
    keep: usize,
}

impl CheckpointStore {
    /// A store over `dir` (created on first save) that keeps the newest `keep` checkpoints.
    /// `keep` of 0 is treated as 1: the checkpoint just written is never removed.
    pub fn new(dir: impl Into<PathBuf>, keep: usize) -> Self {
        Self {
            dir: dir.into(),
            keep: keep.max(1),
        }
    }

    /// The checkpoint directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// How many checkpoints rotation keeps.
    pub fn keep(&self) -> usize {
        self.keep
    }

    /// Path the checkpoint of `step` has (or would have) in this store.
    pub fn path_for(&self, step: u64) -> PathBuf {
        self.dir.join(file_name(step))
    }

    /// Checkpoint files in the directory, oldest first (by the step in their names).
    /// A missing directory is an empty store. Temporary and unrelated files are left out.
    pub fn list(&self) -> Result<Vec<CheckpointEntry>, CheckpointError> {
        let mut out = Vec::new();
        let rd = match fs::read_dir(&self.dir) {
            Ok(rd) => rd,
            Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(out),
            Err(e) => {
                return Err(CheckpointError::io(
                    "list checkpoint directory",
                    &self.dir,
                    e,
                ))
            }
        };
        for entry in rd {
            let entry = entry
                .map_err(|e| CheckpointError::io("list checkpoint directory", &self.dir, e))?;
            let name = entry.file_name();
            if let Some(step) = name.to_str().and_then(parse_file_name) {
                out.push(CheckpointEntry {
                    step,
                    path: entry.path(),
                });
            }
        }
        out.sort();
        Ok(out)
    }

    /// The newest checkpoint file by name, if any (not validated).
    pub fn latest(&self) -> Result<Option<CheckpointEntry>, CheckpointError> {
        Ok(self.list()?.pop())
    }

    /// Writes `value` as the checkpoint of `meta.step`, durably and atomically, then removes
    /// the oldest checkpoints beyond `keep`. A checkpoint of the same step is replaced.
    ///
    /// On error no new checkpoint exists (its temporary file is removed) and the older
    /// checkpoints are untouched, except for [`CheckpointError::Rotate`], which means the
    /// new checkpoint *is* durable but an old one could not be removed.
    pub fn save<T: Serialize + ?Sized>(
        &self,
        meta: &CheckpointMeta,
        value: &T,
    ) -> Result<Saved, CheckpointError> {
        // Validates the metadata before touching the disk.
        let placeholder = format::encode_header(meta, codec::CODEC_ID, 0, 0)?;
        self.ensure_dir()?;
        self.clean_temp()?;

        static COUNTER: AtomicU64 = AtomicU64::new(0);
        let n = COUNTER.fetch_add(1, Ordering::Relaxed);
        let final_path = self.path_for(meta.step);
        let tmp = self.dir.join(format!(
            ".{}.tmp-{}-{n}",
            file_name(meta.step),
            writer_tag()
        ));

        let written = write_file(&tmp, &final_path, meta, value, &placeholder).and_then(|bytes| {
            fs::rename(&tmp, &final_path).map_err(|e| {
                CheckpointError::io("rename temporary checkpoint into place", &final_path, e)
            })?;
            Ok(bytes)
        });
        let bytes = match written {
            Ok(b) => b,
            Err(e) => {
                // Best effort: the error that matters is `e`; a leftover temporary file is
                // ignored by loading and removed by the next save.
                let _ = fs::remove_file(&tmp);
                return Err(e);
            }
        };
        sync_dir(&self.dir)?;

        let removed = self.rotate(&final_path)?;
        Ok(Saved {
            path: final_path,
            bytes,
            removed,
        })
    }

    /// Removes checkpoints beyond the newest `keep` (never `just_saved`).
    fn rotate(&self, just_saved: &Path) -> Result<Vec<PathBuf>, CheckpointError> {
        let entries = self.list()?;
        let excess = entries.len().saturating_sub(self.keep);
        let mut removed = Vec::new();
        for e in entries.into_iter().take(excess) {
            if e.path == just_saved {
                continue;
            }
            match remove_if_present(&e.path) {
                Ok(true) => removed.push(e.path),
                Ok(false) => {}
                Err(source) => {
                    return Err(CheckpointError::Rotate {
                        saved: just_saved.to_path_buf(),
                        path: e.path,
                        source,
                    })
                }
            }
        }
        if !removed.is_empty() {
            sync_dir(&self.dir)?;
        }
        Ok(removed)
    }

    /// Creates the directory if needed and makes its creation durable.
    fn ensure_dir(&self) -> Result<(), CheckpointError> {
        match fs::metadata(&self.dir) {
            Ok(m) if m.is_dir() => return Ok(()),
            Ok(_) => {
                return Err(CheckpointError::io(
                    "use as checkpoint directory",
                    &self.dir,
                    io::Error::other("exists and is not a directory"),
                ))
            }
            Err(e) if e.kind() == io::ErrorKind::NotFound => {}
            Err(e) => {
                return Err(CheckpointError::io(
                    "stat checkpoint directory",
                    &self.dir,
                    e,
                ))
            }
        }
        fs::create_dir_all(&self.dir)
            .map_err(|e| CheckpointError::io("create checkpoint directory", &self.dir, e))?;
        let parent = match self.dir.parent() {
            Some(p) if !p.as_os_str().is_empty() => p,
            _ => Path::new("."),
        };
        sync_dir(parent)
    }

    /// Removes temporary files left by other (killed) writers; returns what was removed.
    /// Called by [`CheckpointStore::save`]; loading ignores temporary files anyway.
    pub fn clean_temp(&self) -> Result<Vec<PathBuf>, CheckpointError> {
        let mut removed = Vec::new();
        let rd = match fs::read_dir(&self.dir) {
            Ok(rd) => rd,
            Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(removed),
            Err(e) => {
                return Err(CheckpointError::io(
                    "list checkpoint directory",
                    &self.dir,
                    e,
                ))
            }
        };
        let mine = format!(".spck.tmp-{}-", writer_tag());
        for entry in rd {
            let entry = entry
                .map_err(|e| CheckpointError::io("list checkpoint directory", &self.dir, e))?;
            let name = entry.file_name();
            let Some(name) = name.to_str() else { continue };
            if is_temp_name(name) && !name.contains(&mine) {
                let path = entry.path();
                fs::remove_file(&path).map_err(|e| {
                    CheckpointError::io("remove stale temporary checkpoint", &path, e)
                })?;
                removed.push(path);
            }
        }
        if !removed.is_empty() {
            sync_dir(&self.dir)?;
        }
        Ok(removed)
    }

    /// Removes every checkpoint newer than `step` (for a run restarted from an older,
    /// chosen checkpoint, whose newer files belong to an abandoned history and would
    /// otherwise be picked by the next [`CheckpointStore::load_latest`]).
    pub fn remove_after(&self, step: u64) -> Result<Vec<PathBuf>, CheckpointError> {
        let mut removed = Vec::new();
        for e in self.list()?.into_iter().filter(|e| e.step > step) {
            if remove_if_present(&e.path)
                .map_err(|err| CheckpointError::io("remove checkpoint", &e.path, err))?
            {
                removed.push(e.path);
            }
        }
        if !removed.is_empty() {
            sync_dir(&self.dir)?;
        }
        Ok(removed)
    }

    /// Loads the newest loadable checkpoint (see the crate documentation for the rules).
    ///
    /// `Ok(None)`: no checkpoint files exist (start a new run). `Ok(Some(l))`: resume from
    /// `l`, logging `l.warnings`. `Err`: either an incompatible newest file or
    /// [`CheckpointError::NoneLoadable`]; never start from scratch in that case.
    pub fn load_latest<T: DeserializeOwned>(
        &self,
        expect: &Expect,
    ) -> Result<Option<Loaded<T>>, CheckpointError> {
        let entries = self.list()?;
        if entries.is_empty() {
            return Ok(None);
        }
        let mut warnings = Vec::new();
        let mut failures = Vec::new();
        for e in entries.into_iter().rev() {
            match load_impl::<T>(&e.path, Some(e.step), expect) {
                Ok(mut loaded) => {
                    loaded.warnings = warnings;
                    return Ok(Some(loaded));
                }
                Err(err) if err.is_incompatible() => return Err(err),
                Err(err) => {
                    // Every damage error names its file, so the message is the reason.
                    warnings.push(format!("{err}; falling back to the previous checkpoint"));
                    failures.push((e.path, err));
                }
            }
        }
        Err(CheckpointError::NoneLoadable {
            dir: self.dir.clone(),
            failures,
        })
    }

    /// Loads one chosen file (e.g. `--restart FILE`), with every check and no fallback.
    /// Same as the free function [`load_path`].
    pub fn load_path<T: DeserializeOwned>(
        &self,
        path: &Path,
        expect: &Expect,
    ) -> Result<Loaded<T>, CheckpointError> {
        load_path(path, expect)
    }
}

/// Removes a file; `Ok(false)` when it was already gone (another thread of this process
/// rotated it first: the goal is reached, so that is not an error).
fn remove_if_present(path: &Path) -> io::Result<bool> {
    match fs::remove_file(path) {
        Ok(()) => Ok(true),
        Err(e) if e.kind() == io::ErrorKind::NotFound => Ok(false),
        Err(e) => Err(e),
    }
}

/// Writes header placeholder, payload, final header; fsyncs and closes. Returns file size.
fn write_file<T: Serialize + ?Sized>(
    tmp: &Path,
    final_path: &Path,
    meta: &CheckpointMeta,
    value: &T,
    placeholder: &[u8],
) -> Result<u64, CheckpointError> {
    let werr = |e| CheckpointError::io("write temporary checkpoint", tmp, e);
    let file = OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(tmp)
        .map_err(|e| CheckpointError::io("create temporary checkpoint", tmp, e))?;
    (&file).write_all(placeholder).map_err(werr)?;

    let hashing = HashingWriter {
        inner: &file,
        hasher: crc32fast::Hasher::new(),
        written: 0,
    };
    let mut buf = BufWriter::with_capacity(WRITE_BUFFER, hashing);
    codec::encode_into(value, &mut buf).map_err(|e| match e {
        codec::EncodeFailure::Io(e) => werr(e),
        codec::EncodeFailure::Value(message) => CheckpointError::Encode {
            path: final_path.to_path_buf(),
            message,
        },
    })?;
    let hashing = buf.into_inner().map_err(|e| werr(e.into_error()))?;
    let payload_len = hashing.written;
    let payload_crc = hashing.hasher.finalize();

    let header = format::encode_header(meta, codec::CODEC_ID, payload_len, payload_crc)?;
    debug_assert_eq!(header.len(), placeholder.len());
    (&file).seek(SeekFrom::Start(0)).map_err(werr)?;
    (&file).write_all(&header).map_err(werr)?;
    file.sync_all()
        .map_err(|e| CheckpointError::io("fsync temporary checkpoint", tmp, e))?;
    close_checked(file, tmp, "close temporary checkpoint")?;
    Ok(header.len() as u64 + payload_len)
}

/// Opens `path` and reads and validates its header, including the file length.
fn open_checked(path: &Path) -> Result<(File, format::Header, u64), CheckpointError> {
    let mut file = File::open(path).map_err(|e| CheckpointError::io("open checkpoint", path, e))?;
    let file_len = file
        .metadata()
        .map_err(|e| CheckpointError::io("stat checkpoint", path, e))?
        .len();
    let header = format::read_header(path, &mut file, file_len)?;
    Ok((file, header, file_len))
}

fn check_length(path: &Path, h: &format::Header, file_len: u64) -> Result<(), CheckpointError> {
    let expected = u64::from(h.header_len)
        .checked_add(h.payload_len)
        .ok_or_else(|| CheckpointError::HeaderCorrupt {
            path: path.to_path_buf(),
            reason: format!("payload length {} is impossible", h.payload_len),
        })?;
    if file_len < expected {
        return Err(CheckpointError::Truncated {
            path: path.to_path_buf(),
            what: "its header and payload",
            expected,
            actual: file_len,
        });
    }
    if file_len > expected {
        return Err(CheckpointError::TrailingBytes {
            path: path.to_path_buf(),
            expected,
            actual: file_len,
        });
    }
    Ok(())
}

fn read_payload(
    path: &Path,
    file: &mut File,
    h: &format::Header,
) -> Result<Vec<u8>, CheckpointError> {
    let n = usize::try_from(h.payload_len).map_err(|_| CheckpointError::HeaderCorrupt {
        path: path.to_path_buf(),
        reason: format!("payload length {} does not fit in memory", h.payload_len),
    })?;
    let mut payload = vec![0u8; n];
    file.read_exact(&mut payload)
        .map_err(|e| CheckpointError::io("read checkpoint payload", path, e))?;
    let computed = crc32fast::hash(&payload);
    if computed != h.payload_crc {
        return Err(CheckpointError::PayloadChecksum {
            path: path.to_path_buf(),
            stored: h.payload_crc,
            computed,
        });
    }
    Ok(payload)
}

fn info(path: &Path, h: format::Header, file_len: u64) -> CheckpointInfo {
    CheckpointInfo {
        path: path.to_path_buf(),
        format_version: h.format_version,
        codec: h.codec,
        codec_name: codec::codec_name(h.codec).unwrap_or("unknown"),
        meta: h.meta,
        header_len: h.header_len,
        payload_len: h.payload_len,
        payload_crc: h.payload_crc,
        file_len,
    }
}

/// Reads only the header of a checkpoint (a few hundred bytes), verifying its CRC and the
/// file length, for a CLI `spate checkpoint inspect` or a job listing. The payload is not
/// read; use [`verify`] to check it too.
pub fn inspect(path: &Path) -> Result<CheckpointInfo, CheckpointError> {
    let (_file, header, file_len) = open_checked(path)?;
    check_length(path, &header, file_len)?;
    Ok(info(path, header, file_len))
}

/// Like [`inspect`], and also reads the payload and checks its CRC (without decoding it).
pub fn verify(path: &Path) -> Result<CheckpointInfo, CheckpointError> {
    let (mut file, header, file_len) = open_checked(path)?;
    check_length(path, &header, file_len)?;
    read_payload(path, &mut file, &header)?;
    Ok(info(path, header, file_len))
}

/// Loads one chosen file with every check and no fallback. When its name is a checkpoint
/// name, the step in the name must match the header (a copy under another name is fine).
pub fn load_path<T: DeserializeOwned>(
    path: &Path,
    expect: &Expect,
) -> Result<Loaded<T>, CheckpointError> {
    let name_step = path
        .file_name()
        .and_then(|n| n.to_str())
        .and_then(parse_file_name);
    load_impl(path, name_step, expect)
}

fn load_impl<T: DeserializeOwned>(
    path: &Path,
    name_step: Option<u64>,
    expect: &Expect,
) -> Result<Loaded<T>, CheckpointError> {
    let (mut file, header, file_len) = open_checked(path)?;
    let meta = &header.meta;
    if meta.scene_hash != expect.scene_hash {
        return Err(CheckpointError::SceneMismatch {
            path: path.to_path_buf(),
            found: meta.scene_hash,
            expected: expect.scene_hash,
        });
    }
    if meta.model_tag != expect.model_tag {
        return Err(CheckpointError::ModelMismatch {
            path: path.to_path_buf(),
            found: meta.model_tag.clone(),
            expected: expect.model_tag.clone(),
        });
    }
    if let Some(name_step) = name_step {
        if name_step != meta.step {
            return Err(CheckpointError::StepMismatch {
                path: path.to_path_buf(),
                name_step,
                header_step: meta.step,
            });
        }
    }
    check_length(path, &header, file_len)?;
    let payload = read_payload(path, &mut file, &header)?;
    drop(file);
    let value =
        codec::decode_exact(header.codec, &payload).map_err(|message| CheckpointError::Decode {
            path: path.to_path_buf(),
            solver_version: meta.solver_version.clone(),
            message,
        })?;
    Ok(Loaded {
        value,
        meta: header.meta,
        path: path.to_path_buf(),
        warnings: Vec::new(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_reject_lookalikes() {
        assert_eq!(file_name(120), "ckpt-000000000120.spck");
        assert_eq!(parse_file_name("ckpt-000000000120.spck"), Some(120));
        assert_eq!(parse_file_name(&file_name(u64::MAX)), Some(u64::MAX));
        for bad in [
            "ckpt-120.spck",
            "ckpt-0000000000120.spck",
            "ckpt-00000000012a.spck",
            "ckpt-000000000120.spck.tmp",
            ".ckpt-000000000120.spck.tmp-1-2-3",
            "ckpt-+00000000120.spck",
            "xckpt-000000000120.spck",
        ] {
            assert_eq!(parse_file_name(bad), None, "{bad}");
        }
        assert!(is_temp_name(".ckpt-000000000120.spck.tmp-1-2-3"));
        assert!(!is_temp_name("ckpt-000000000120.spck"));
    }
}
