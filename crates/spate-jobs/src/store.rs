//! The on-disk store: `$SPATE_HOME/jobs/<id>/` folders with atomic, locked manifest writes.

use std::fs::{self, DirBuilder, File, OpenOptions};
use std::io::{ErrorKind, Read, Write};
use std::os::unix::fs::{DirBuilderExt, OpenOptionsExt, PermissionsExt};
use std::path::{Path, PathBuf};

use fs4::fs_std::FileExt;
use serde::Deserialize;

use crate::error::{JobsError, Result};
use crate::manifest::{CheckpointRef, JobSpec, JobState, Manifest, Progress, SCHEMA_VERSION};
use crate::paths::{copy_scene_into, validate_name};
use crate::time::Timestamp;

/// File name of the manifest inside a job folder.
pub const MANIFEST: &str = "manifest.json";
/// File name of the per-job lock (the manifest itself is replaced by rename, so it cannot
/// carry the lock).
pub const LOCK: &str = ".lock";
/// File name of the JSON-lines log inside a job folder.
pub const LOG: &str = "log.jsonl";

/// Creates `path` (and missing parents) with mode 0700.
pub fn create_private_dir(path: &Path) -> Result<()> {
    DirBuilder::new()
        .recursive(true)
        .mode(0o700)
        .create(path)
        .map_err(|e| JobsError::io("create directory", path, e))
}

/// Writes `bytes` to `path` atomically: a temporary file in the same folder (mode 0600),
/// fsync, rename over `path`, fsync of the folder. Every error is returned.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = path.parent().unwrap_or(Path::new("."));
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("file");
    static SEQ: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let seq = SEQ.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let tmp = dir.join(format!(".{name}.tmp.{}.{seq}", std::process::id()));
    let res = (|| {
        let mut f = OpenOptions::new()
            .write(true)
            .create(true)
            .truncate(true)
            .mode(0o600)
            .open(&tmp)
            .map_err(|e| JobsError::io("create", &tmp, e))?;
        f.write_all(bytes)
            .map_err(|e| JobsError::io("write", &tmp, e))?;
        f.sync_all().map_err(|e| JobsError::io("fsync", &tmp, e))?;
        drop(f);
        fs::rename(&tmp, path).map_err(|e| JobsError::io("rename into place", path, e))?;
        let d = File::open(dir).map_err(|e| JobsError::io("open directory", dir, e))?;
        d.sync_all()
            .map_err(|e| JobsError::io("fsync directory", dir, e))
    })();
    if res.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    res
}

/// An exclusive advisory lock on a lock file, released on drop.
#[derive(Debug)]
pub struct LockGuard {
    file: File,
}

impl LockGuard {
    /// Blocks until the exclusive lock on `path` (created 0600 if missing) is held.
    pub fn exclusive(path: &Path) -> Result<Self> {
        let file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .mode(0o600)
            .open(path)
            .map_err(|e| JobsError::io("open lock file", path, e))?;
        FileExt::lock_exclusive(&file).map_err(|e| JobsError::io("lock", path, e))?;
        Ok(LockGuard { file })
    }

    /// Takes the exclusive lock on `path` if nobody holds it; `Ok(None)` if someone does.
    pub fn try_exclusive(path: &Path) -> Result<Option<Self>> {
        let file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .mode(0o600)
            .open(path)
            .map_err(|e| JobsError::io("open lock file", path, e))?;
        match FileExt::try_lock_exclusive(&file) {
            Ok(true) => Ok(Some(LockGuard { file })),
            Ok(false) => Ok(None),
            Err(e) if e.kind() == ErrorKind::WouldBlock => Ok(None),
            Err(e) => Err(JobsError::io("lock", path, e)),
        }
    }
}

impl Drop for LockGuard {
    fn drop(&mut self) {
        let _ = FileExt::unlock(&self.file);
    }
}

#[derive(Deserialize)]
struct VersionProbe {
    schema_version: u32,
}

/// Reads and parses a manifest file; damage is reported with the file and line/column.
pub fn read_manifest(path: &Path) -> Result<Manifest> {
    let mut bytes = Vec::new();
    File::open(path)
        .and_then(|mut f| f.read_to_end(&mut bytes))
        .map_err(|e| JobsError::io("read", path, e))?;
    let damaged = |e: serde_json::Error| {
        // serde_json ends its message with " at line L column C": we print those ourselves.
        let full = e.to_string();
        let suffix = format!(" at line {} column {}", e.line(), e.column());
        JobsError::Damaged {
            path: path.to_path_buf(),
            line: e.line(),
            column: e.column(),
            message: full.strip_suffix(&suffix).unwrap_or(&full).to_string(),
        }
    };
    if let Ok(p) = serde_json::from_slice::<VersionProbe>(&bytes) {
        if p.schema_version > SCHEMA_VERSION {
            return Err(JobsError::NewerSchema {
                path: path.to_path_buf(),
                found: p.schema_version,
                supported: SCHEMA_VERSION,
            });
        }
    }
    serde_json::from_slice(&bytes).map_err(damaged)
}

/// One job folder, opened directly (this is what `spate-worker --job DIR` uses).
#[derive(Debug, Clone)]
pub struct JobDir {
    path: PathBuf,
}

impl JobDir {
    /// Opens an existing job folder (it must hold a `manifest.json`).
    pub fn open(path: impl AsRef<Path>) -> Result<JobDir> {
        let path = path.as_ref().to_path_buf();
        if !path.join(MANIFEST).is_file() {
            if !path.exists() {
                return Err(JobsError::io(
                    "open job folder",
                    &path,
                    std::io::Error::from(ErrorKind::NotFound),
                ));
            }
            return Err(JobsError::NotAJob { path });
        }
        Ok(JobDir { path })
    }

    /// The folder.
    pub fn path(&self) -> &Path {
        &self.path
    }
    /// `manifest.json`.
    pub fn manifest_path(&self) -> PathBuf {
        self.path.join(MANIFEST)
    }
    /// The scene copy (`scene.json`).
    pub fn scene_path(&self) -> PathBuf {
        self.path.join("scene.json")
    }
    /// `checkpoints/`.
    pub fn checkpoints_dir(&self) -> PathBuf {
        self.path.join("checkpoints")
    }
    /// `output/`.
    pub fn output_dir(&self) -> PathBuf {
        self.path.join("output")
    }
    /// `log.jsonl`.
    pub fn log_path(&self) -> PathBuf {
        self.path.join(LOG)
    }

    /// Reads the manifest (no lock needed: writes are atomic renames).
    pub fn manifest(&self) -> Result<Manifest> {
        read_manifest(&self.manifest_path())
    }

    /// Read-modify-write of the manifest under the job's exclusive lock, written atomically.
    /// If `f` fails nothing is written. Concurrent processes lose no update.
    pub fn update<T>(&self, f: impl FnOnce(&mut Manifest) -> Result<T>) -> Result<T> {
        let _lock = LockGuard::exclusive(&self.path.join(LOCK))?;
        let mut m = self.manifest()?;
        let out = f(&mut m)?;
        m.updated = Timestamp::now();
        m.schema_version = SCHEMA_VERSION;
        write_manifest(&self.manifest_path(), &m)?;
        Ok(out)
    }

    /// Records the start of a worker attempt; returns its index (see
    /// [`Manifest::begin_attempt`] for when it is refused).
    pub fn begin_attempt(
        &self,
        host: &str,
        pid: u32,
        backend_job_id: Option<String>,
        restart_count: Option<u32>,
    ) -> Result<usize> {
        // A refusal may itself change the manifest (attempt cap → failed, cancel → cancelled):
        // keep that change and return the refusal.
        self.update(|m| Ok(m.begin_attempt(host, Some(pid), backend_job_id, restart_count)))?
    }

    /// Records the end of attempt `index` with the worker's exit code, a reason, and the steps
    /// and sim time reached; moves the job state on (see [`Manifest::end_attempt`]).
    pub fn end_attempt(
        &self,
        index: usize,
        exit_code: i32,
        reason: &str,
        steps: Option<u64>,
        time: Option<f64>,
    ) -> Result<JobState> {
        let reason = (!reason.is_empty()).then(|| reason.to_string());
        self.update(|m| m.end_attempt(index, Some(exit_code), None, reason, steps, time))
    }

    /// Records the last known progress.
    pub fn set_progress(&self, progress: Progress) -> Result<()> {
        self.update(|m| {
            m.progress = Some(progress);
            Ok(())
        })
    }

    /// Records the newest checkpoint (file name inside `checkpoints/`).
    pub fn set_latest_checkpoint(&self, file: &str, step: u64, time: f64) -> Result<()> {
        let file = file.to_string();
        self.update(|m| {
            m.latest_checkpoint = Some(CheckpointRef {
                file,
                step,
                time,
                at: Timestamp::now(),
            });
            Ok(())
        })
    }

    /// Changes the state, refusing transitions the life cycle does not allow.
    pub fn set_state(&self, to: JobState, reason: Option<String>) -> Result<()> {
        self.update(|m| m.transition(to, reason))
    }

    /// Appends one JSON line to `log.jsonl` (created 0600).
    pub fn append_log(&self, event: &serde_json::Value) -> Result<()> {
        let p = self.log_path();
        let mut line = serde_json::to_vec(event).map_err(|e| JobsError::Invalid(e.to_string()))?;
        line.push(b'\n');
        let mut f = OpenOptions::new()
            .append(true)
            .create(true)
            .mode(0o600)
            .open(&p)
            .map_err(|e| JobsError::io("open", &p, e))?;
        f.write_all(&line)
            .map_err(|e| JobsError::io("append to", &p, e))
    }
}

fn write_manifest(path: &Path, m: &Manifest) -> Result<()> {
    let mut bytes = serde_json::to_vec_pretty(m)
        .map_err(|e| JobsError::Invalid(format!("serialize manifest: {e}")))?;
    bytes.push(b'\n');
    write_atomic(path, &bytes)
}

/// One entry of [`Store::list`]: a job id and its manifest or the error reading it.
#[derive(Debug)]
pub struct Listed {
    /// The folder name.
    pub id: String,
    /// The job folder.
    pub dir: JobDir,
    /// The manifest, or why it could not be read (a damaged one does not stop the listing).
    pub manifest: Result<Manifest>,
}

/// The job store rooted at `$SPATE_HOME`.
#[derive(Debug, Clone)]
pub struct Store {
    root: PathBuf,
}

impl Store {
    /// The store root from `$SPATE_HOME`, default `./.spate`.
    pub fn default_root() -> PathBuf {
        match std::env::var_os("SPATE_HOME") {
            Some(p) if !p.is_empty() => PathBuf::from(p),
            _ => PathBuf::from(".spate"),
        }
    }

    /// A handle on the store at `root`; nothing is created until the first write.
    pub fn at(root: impl Into<PathBuf>) -> Store {
        Store { root: root.into() }
    }

    /// The store root.
    pub fn root(&self) -> &Path {
        &self.root
    }
    /// `jobs/`.
    pub fn jobs_dir(&self) -> PathBuf {
        self.root.join("jobs")
    }

    /// Creates the store folders (0700) if missing. Existing folders keep their mode, but a
    /// store readable by others gets a warning-free tightening to 0700.
    pub fn init(&self) -> Result<()> {
        let existed = self.root.exists();
        create_private_dir(&self.jobs_dir())?;
        if !existed {
            fs::set_permissions(&self.root, fs::Permissions::from_mode(0o700))
                .map_err(|e| JobsError::io("set permissions of", &self.root, e))?;
        }
        Ok(())
    }

    /// The folder of job `id` (which must name a job; ids are checked so they cannot escape
    /// the store).
    pub fn job(&self, id: &str) -> Result<JobDir> {
        let path = self.jobs_dir().join(id);
        if id.is_empty() || id.contains('/') || id.contains('\0') || id == "." || id == ".." {
            return Err(JobsError::UnknownJob {
                id: id.into(),
                path,
            });
        }
        if !path.join(MANIFEST).is_file() {
            return Err(JobsError::UnknownJob {
                id: id.into(),
                path,
            });
        }
        Ok(JobDir { path })
    }

    /// `Store::job(id)?.update(f)`.
    pub fn update<T>(&self, id: &str, f: impl FnOnce(&mut Manifest) -> Result<T>) -> Result<T> {
        self.job(id)?.update(f)
    }

    /// Creates a job: a unique id (a counter under the store lock, and `create_dir` that fails
    /// on an existing folder), the job folder (0700) with `checkpoints/`, `output/`, a copy of
    /// the scene and every file it references, and a `queued` manifest.
    pub fn create_job(&self, scene: &Path, spec: JobSpec) -> Result<JobDir> {
        validate_name(&spec.name)?;
        self.init()?;
        let jobs = self.jobs_dir();
        let (id, dir) = {
            let _lock = LockGuard::exclusive(&self.root.join("store.lock"))?;
            let counter = self.root.join("next-id");
            let mut n: u64 = fs::read_to_string(&counter)
                .ok()
                .and_then(|s| s.trim().parse().ok())
                .unwrap_or(1);
            loop {
                let id = n.to_string();
                let dir = jobs.join(&id);
                match DirBuilder::new().mode(0o700).create(&dir) {
                    Ok(()) => {
                        write_atomic(&counter, format!("{}\n", n + 1).as_bytes())?;
                        break (id, dir);
                    }
                    Err(e) if e.kind() == ErrorKind::AlreadyExists => n += 1,
                    Err(e) => return Err(JobsError::io("create job folder", &dir, e)),
                }
            }
        };
        let res = (|| {
            create_private_dir(&dir.join("checkpoints"))?;
            create_private_dir(&dir.join("output"))?;
            copy_scene_into(scene, &dir)?;
            let m = Manifest::new(id.clone(), spec);
            write_manifest(&dir.join(MANIFEST), &m)?;
            Ok(JobDir { path: dir.clone() })
        })();
        if res.is_err() {
            let _ = fs::remove_dir_all(&dir);
        }
        res
    }

    /// Every job folder, sorted by id (numeric ids in numeric order). A damaged manifest is an
    /// entry with an error; the others still list. A missing store lists as empty.
    pub fn list(&self) -> Result<Vec<Listed>> {
        let jobs = self.jobs_dir();
        let rd = match fs::read_dir(&jobs) {
            Ok(rd) => rd,
            Err(e) if e.kind() == ErrorKind::NotFound => return Ok(Vec::new()),
            Err(e) => return Err(JobsError::io("read", &jobs, e)),
        };
        let mut out = Vec::new();
        for ent in rd {
            let ent = ent.map_err(|e| JobsError::io("read", &jobs, e))?;
            let Some(id) = ent.file_name().to_str().map(str::to_string) else {
                continue;
            };
            if id.starts_with('.') || !ent.path().is_dir() {
                continue;
            }
            let dir = JobDir { path: ent.path() };
            let manifest = if dir.manifest_path().exists() {
                dir.manifest()
            } else {
                Err(JobsError::NotAJob { path: ent.path() })
            };
            out.push(Listed { id, dir, manifest });
        }
        out.sort_by(|a, b| match (a.id.parse::<u64>(), b.id.parse::<u64>()) {
            (Ok(x), Ok(y)) => x.cmp(&y),
            _ => a.id.cmp(&b.id),
        });
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scene(dir: &Path) -> PathBuf {
        let p = dir.join("scene.json");
        fs::write(&p, br#"{"name":"x","bed_file":"bed.txt"}"#).unwrap();
        fs::write(dir.join("bed.txt"), b"0 0\n").unwrap();
        p
    }

    #[test]
    fn create_update_list() {
        let t = tempfile::tempdir().unwrap();
        let s = Store::at(t.path().join("store"));
        let sc = scene(t.path());
        let a = s.create_job(&sc, JobSpec::default()).unwrap();
        let b = s.create_job(&sc, JobSpec::default()).unwrap();
        assert_ne!(a.path(), b.path());
        assert!(a.path().join("bed.txt").is_file());
        let mode = fs::metadata(s.root()).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode, 0o700);
        let mode = fs::metadata(a.manifest_path())
            .unwrap()
            .permissions()
            .mode()
            & 0o777;
        assert_eq!(mode, 0o600);
        let i = a.begin_attempt("h", 1, None, None).unwrap();
        a.set_progress(Progress {
            step: 3,
            time: 0.3,
            end_time: 1.0,
        })
        .unwrap();
        a.end_attempt(i, 0, "", None, None).unwrap();
        let m = a.manifest().unwrap();
        assert_eq!(m.state, JobState::Done);
        assert_eq!(m.attempts[0].steps, Some(3));
        fs::write(b.manifest_path(), b"{\n  \"id\": 3,\n").unwrap();
        let l = s.list().unwrap();
        assert_eq!(l.len(), 2);
        assert!(l[0].manifest.is_ok());
        let e = l[1].manifest.as_ref().unwrap_err().to_string();
        assert!(
            e.contains("damaged manifest") && e.contains("line 2"),
            "{e}"
        );
        assert!(matches!(s.job("99"), Err(JobsError::UnknownJob { .. })));
        assert!(matches!(s.job("../x"), Err(JobsError::UnknownJob { .. })));
    }

    #[test]
    fn concurrent_updates_lose_nothing() {
        let t = tempfile::tempdir().unwrap();
        let s = Store::at(t.path().join("store"));
        let j = s.create_job(&scene(t.path()), JobSpec::default()).unwrap();
        let threads: Vec<_> = (0..8)
            .map(|_| {
                let j = j.clone();
                std::thread::spawn(move || {
                    for _ in 0..40 {
                        j.update(|m| {
                            let p = m.progress.get_or_insert(Progress::default());
                            p.step += 1;
                            Ok(())
                        })
                        .unwrap();
                    }
                })
            })
            .collect();
        for t in threads {
            t.join().unwrap();
        }
        assert_eq!(j.manifest().unwrap().progress.unwrap().step, 320);
    }

    #[test]
    fn failed_update_writes_nothing() {
        let t = tempfile::tempdir().unwrap();
        let s = Store::at(t.path().join("store"));
        let j = s.create_job(&scene(t.path()), JobSpec::default()).unwrap();
        let before = fs::read(j.manifest_path()).unwrap();
        assert!(j.set_state(JobState::Done, None).is_err());
        assert_eq!(before, fs::read(j.manifest_path()).unwrap());
    }
}
