//! Job-name validation and the check that a scene only references files inside its own folder.

use std::fs;
use std::path::{Component, Path, PathBuf};

use serde_json::Value;

use crate::error::{JobsError, Result};
use crate::store::create_private_dir;

/// Longest job name accepted, in characters.
pub const MAX_NAME_LEN: usize = 64;

/// Checks a job name: 1 to [`MAX_NAME_LEN`] printable characters, no path separators, no
/// `..`, no leading `-` or `.`, no control characters.
pub fn validate_name(name: &str) -> Result<()> {
    let bad = |why: &str| {
        Err(JobsError::InvalidName {
            name: name.into(),
            why: why.into(),
        })
    };
    if name.is_empty() {
        return bad("empty");
    }
    if name.chars().count() > MAX_NAME_LEN {
        return bad(&format!("longer than {MAX_NAME_LEN} characters"));
    }
    if name.contains('/') || name.contains('\\') {
        return bad("contains a path separator");
    }
    if name.contains("..") {
        return bad("contains '..'");
    }
    if name.starts_with('-') || name.starts_with('.') {
        return bad("starts with '-' or '.'");
    }
    if name.chars().any(|c| c.is_control()) {
        return bad("contains a control character");
    }
    if name.trim() != name {
        return bad("starts or ends with white space");
    }
    Ok(())
}

/// A name made from a scene file name (`dam-break.json` → `dam-break`), cut and cleaned so it
/// passes [`validate_name`].
pub fn name_from_scene(scene: &Path) -> String {
    let stem = scene.file_stem().and_then(|s| s.to_str()).unwrap_or("job");
    let clean: String = stem
        .chars()
        .map(|c| {
            if c.is_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .take(MAX_NAME_LEN)
        .collect();
    let clean = clean.trim_start_matches(['-', '.', '_']).to_string();
    if clean.is_empty() || clean.contains("..") {
        "job".into()
    } else {
        clean
    }
}

fn is_path_key(key: &str) -> bool {
    const WORDS: [&str; 4] = ["file", "files", "path", "paths"];
    const CAMEL: [&str; 4] = ["File", "Files", "Path", "Paths"];
    let k = key.to_ascii_lowercase();
    WORDS
        .iter()
        .any(|s| k == *s || k.ends_with(&format!("_{s}")) || k.ends_with(&format!("-{s}")))
        || CAMEL
            .iter()
            .any(|s| key.len() > s.len() && key.ends_with(s))
}

/// Every file reference in a scene: `(JSON field path, value)` for each string (or array of
/// strings) under a key named `file`, `files`, `path`, `paths` or ending in `_file`, `_files`,
/// `_path`, `_paths` (also camelCase `bedFile`). This is the scene format's convention for the
/// files it reads (e.g. `"bed": {"type": "file", "path": "data/bed.txt"}`).
pub fn scene_file_refs(scene: &Value) -> Vec<(String, String)> {
    fn walk(v: &Value, at: &str, path_key: bool, out: &mut Vec<(String, String)>) {
        match v {
            Value::Object(map) => {
                for (k, v) in map {
                    walk(v, &format!("{at}.{k}"), is_path_key(k), out);
                }
            }
            Value::Array(items) => {
                for (i, v) in items.iter().enumerate() {
                    walk(v, &format!("{at}[{i}]"), path_key, out);
                }
            }
            Value::String(s) if path_key => {
                out.push((at.trim_start_matches('.').to_string(), s.clone()))
            }
            _ => {}
        }
    }
    let mut out = Vec::new();
    walk(scene, "", false, &mut out);
    out
}

/// Checks that `reference` (as written in the scene at `field`) names an existing file inside
/// the scene's folder `scene_dir`: no `..` component, no absolute path outside, no symlink
/// leading out. Returns the path relative to the folder.
pub fn check_scene_ref(
    scene: &Path,
    scene_dir: &Path,
    field: &str,
    reference: &str,
) -> Result<PathBuf> {
    let refuse = |why: &str| JobsError::ScenePath {
        scene: scene.to_path_buf(),
        field: field.into(),
        reference: reference.into(),
        why: why.into(),
    };
    if reference.is_empty() || reference.contains('\0') {
        return Err(refuse("empty or not a valid path"));
    }
    let p = Path::new(reference);
    if p.components().any(|c| matches!(c, Component::ParentDir)) {
        return Err(refuse(
            "'..' is not allowed: files must be inside the scene's folder",
        ));
    }
    let base = fs::canonicalize(scene_dir).map_err(|e| JobsError::io("resolve", scene_dir, e))?;
    let rel: PathBuf = if p.is_absolute() {
        match p.strip_prefix(&base).or_else(|_| p.strip_prefix(scene_dir)) {
            Ok(r) => r.to_path_buf(),
            Err(_) => return Err(refuse("an absolute path outside the scene's folder")),
        }
    } else {
        p.components()
            .filter(|c| !matches!(c, Component::CurDir))
            .collect()
    };
    let full = base.join(&rel);
    let real = fs::canonicalize(&full)
        .map_err(|e| refuse(&format!("cannot open {}: {e}", full.display())))?;
    if !real.starts_with(&base) {
        return Err(refuse(
            "it resolves (through a symlink) outside the scene's folder",
        ));
    }
    Ok(rel)
}

/// Parses the scene, checks every file it references ([`check_scene_ref`]), and returns the
/// references relative to the scene's folder.
pub fn check_scene_paths(scene: &Path) -> Result<Vec<PathBuf>> {
    let text = fs::read(scene).map_err(|e| JobsError::io("read scene", scene, e))?;
    let v: Value = serde_json::from_slice(&text).map_err(|e| {
        JobsError::Invalid(format!(
            "scene {} is not valid JSON: {e} (line {}, column {})",
            scene.display(),
            e.line(),
            e.column()
        ))
    })?;
    let dir = match scene.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    scene_file_refs(&v)
        .iter()
        .map(|(field, r)| check_scene_ref(scene, &dir, field, r))
        .collect()
}

/// Copies the scene to `job_dir/scene.json` and every file it references to the same relative
/// place under `job_dir` (folders created 0700), after [`check_scene_paths`].
pub fn copy_scene_into(scene: &Path, job_dir: &Path) -> Result<()> {
    let refs = check_scene_paths(scene)?;
    let dir = match scene.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    copy_file(scene, &job_dir.join("scene.json"))?;
    for r in refs {
        let src = dir.join(&r);
        let dst = job_dir.join(&r);
        if let Some(parent) = dst.parent() {
            create_private_dir(parent)?;
        }
        if src.is_dir() {
            return Err(JobsError::Invalid(format!(
                "scene {}: {} is a folder, expected a file",
                scene.display(),
                src.display()
            )));
        }
        copy_file(&src, &dst)?;
    }
    Ok(())
}

fn copy_file(src: &Path, dst: &Path) -> Result<()> {
    let bytes = fs::read(src).map_err(|e| JobsError::io("read", src, e))?;
    crate::store::write_atomic(dst, &bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names() {
        for ok in ["dam-break", "run 1", "Ritter_2d", "ü-flut"] {
            assert!(validate_name(ok).is_ok(), "{ok}");
        }
        for bad in [
            "",
            "a/b",
            "..",
            "x..y",
            "-rf",
            ".hidden",
            "a\nb",
            &"x".repeat(65),
            " pad",
        ] {
            assert!(validate_name(bad).is_err(), "{bad:?}");
        }
        assert_eq!(name_from_scene(Path::new("/a/dam break.json")), "dam_break");
    }

    #[test]
    fn scene_refs() {
        let t = tempfile::tempdir().unwrap();
        let d = t.path().join("scene");
        fs::create_dir_all(d.join("data")).unwrap();
        fs::write(d.join("data/bed.txt"), b"1").unwrap();
        fs::write(t.path().join("secret"), b"s").unwrap();
        let write = |v: &str| {
            let p = d.join("s.json");
            fs::write(&p, v).unwrap();
            p
        };
        let ok = write(
            r#"{"bed":{"bed_file":"./data/bed.txt"},"gauges":[1,2],"name":"x/y","profile":"../a"}"#,
        );
        assert_eq!(
            check_scene_paths(&ok).unwrap(),
            vec![PathBuf::from("data/bed.txt")]
        );
        let job = t.path().join("job");
        fs::create_dir_all(&job).unwrap();
        copy_scene_into(&ok, &job).unwrap();
        assert!(job.join("data/bed.txt").is_file() && job.join("scene.json").is_file());
        for bad in [
            r#"{"bed_file":"../secret"}"#,
            r#"{"bed":{"files":["data/bed.txt","data/../../secret"]}}"#,
            r#"{"bedFile":"/etc/passwd"}"#,
            r#"{"path":"missing.txt"}"#,
        ] {
            let e = check_scene_paths(&write(bad)).unwrap_err();
            assert!(matches!(e, JobsError::ScenePath { .. }), "{bad}: {e}");
        }
        std::os::unix::fs::symlink(t.path().join("secret"), d.join("link")).unwrap();
        assert!(check_scene_paths(&write(r#"{"file":"link"}"#)).is_err());
    }
}
