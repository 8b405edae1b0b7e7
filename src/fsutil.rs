//! File helpers: atomic writes, so that a crash mid-save never leaves a half-written file; and
//! reading only what a folder holds: paths that stay inside it, regular files that end (never a
//! FIFO that blocks, a device that never ends, or a symlink out of the folder).

use std::io::Write;
use std::path::{Component, Path, PathBuf};

/// Why a file of a folder was refused.
#[derive(Debug, thiserror::Error)]
pub enum FileError {
    /// The path leaves the folder (absolute, `..`, or a symlink out).
    #[error("{path} is outside {dir}: a folder's files must stay inside it")]
    Outside {
        /// The path asked for.
        path: String,
        /// The folder.
        dir: String,
    },
    /// Not a regular file.
    #[error("{0} is not a regular file (a FIFO, a device or a folder): give a file")]
    NotRegular(String),
    /// Reading failed.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// What failed.
        source: std::io::Error,
    },
}

/// `rel` under `dir`, where it stays inside: no absolute path, no `..`, and when it exists, no
/// symlink (of it or of a folder on the way) that leads out of `dir`.
pub fn inside(dir: &Path, rel: &Path) -> Result<PathBuf, FileError> {
    let outside = || FileError::Outside {
        path: rel.display().to_string(),
        dir: dir.display().to_string(),
    };
    if rel
        .components()
        .any(|c| !matches!(c, Component::Normal(_) | Component::CurDir))
    {
        return Err(outside());
    }
    let path = dir.join(rel);
    if let (Ok(real), Ok(root)) = (path.canonicalize(), dir.canonicalize())
        && !real.starts_with(&root)
    {
        return Err(outside());
    }
    Ok(path)
}

/// Whether `path` is a regular file (following symlinks); an error says what it is instead.
pub fn regular(path: &Path) -> Result<(), FileError> {
    let meta = std::fs::metadata(path).map_err(|source| FileError::Io {
        path: path.display().to_string(),
        source,
    })?;
    if meta.is_file() {
        Ok(())
    } else {
        Err(FileError::NotRegular(path.display().to_string()))
    }
}

/// The bytes of `path`, a regular file (see [`regular`]).
pub fn read_regular(path: &Path) -> Result<Vec<u8>, FileError> {
    regular(path)?;
    std::fs::read(path).map_err(|source| FileError::Io {
        path: path.display().to_string(),
        source,
    })
}

/// The text of `path`, a regular file (see [`regular`]).
pub fn read_regular_string(path: &Path) -> Result<String, FileError> {
    let bytes = read_regular(path)?;
    String::from_utf8(bytes).map_err(|e| FileError::Io {
        path: path.display().to_string(),
        source: std::io::Error::new(std::io::ErrorKind::InvalidData, e),
    })
}

/// Writes `bytes` to `path` atomically: a temporary file in the same folder is written,
/// flushed to disk and renamed over `path`, so readers see the old or the new file, never a
/// torn one. Creates missing parent folders.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    std::fs::create_dir_all(dir)?;
    let name = path.file_name().ok_or_else(|| {
        std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            format!("{} has no file name", path.display()),
        )
    })?;
    let name = name.to_string_lossy();
    remove_stale_temporaries(dir, &name);
    let tmp = dir.join(format!(".{name}.{}.tmp", std::process::id()));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)?;
        // Make the rename itself durable.
        if let Ok(d) = std::fs::File::open(dir) {
            let _ = d.sync_all();
        }
        Ok(())
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// Removes the temporaries of earlier saves of `name` in `dir` whose writer is gone (killed
/// mid-save): `.NAME.PID.tmp` with no process PID. A live writer's file is left alone.
fn remove_stale_temporaries(dir: &Path, name: &str) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    let prefix = format!(".{name}.");
    for e in entries.flatten() {
        let file = e.file_name();
        let file = file.to_string_lossy();
        let Some(pid) = file
            .strip_prefix(&prefix)
            .and_then(|rest| rest.strip_suffix(".tmp"))
            .and_then(|pid| pid.parse::<u32>().ok())
        else {
            continue;
        };
        if pid != std::process::id() && !process_exists(pid) {
            let _ = std::fs::remove_file(e.path());
        }
    }
}

/// Whether a process with this id exists (Linux: its /proc entry).
fn process_exists(pid: u32) -> bool {
    Path::new("/proc").join(pid.to_string()).exists()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_and_replaces() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("sub/file.txt");
        write_atomic(&p, b"one").unwrap();
        write_atomic(&p, b"two").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"two");
        let leftovers: Vec<_> = std::fs::read_dir(p.parent().unwrap())
            .unwrap()
            .filter_map(|e| e.ok())
            .filter(|e| e.file_name().to_string_lossy().ends_with(".tmp"))
            .collect();
        assert!(leftovers.is_empty());
    }

    #[test]
    fn a_killed_saves_temporary_is_removed_by_the_next_save_a_live_ones_is_not() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("calibration.json");
        // No process has this id (above Linux's pid_max limit of 2^22).
        let dead = dir.path().join(".calibration.json.4194399.tmp");
        std::fs::write(&dead, b"half").unwrap();
        // This test's parent process is alive.
        let live = dir.path().join(format!(
            ".calibration.json.{}.tmp",
            std::os::unix::process::parent_id()
        ));
        std::fs::write(&live, b"being written").unwrap();
        let other = dir.path().join(".other.json.4194399.tmp");
        std::fs::write(&other, b"not ours").unwrap();
        write_atomic(&p, b"{}").unwrap();
        assert!(!dead.exists(), "the dead writer's temporary stays");
        assert!(live.exists(), "a live writer's temporary was removed");
        assert!(other.exists(), "another file's temporary was removed");
    }

    #[test]
    fn inside_refuses_ways_out_and_regular_refuses_fifos_and_devices() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        std::fs::write(d.join("log.jsonl"), b"{}").unwrap();
        assert!(inside(d, Path::new("log.jsonl")).is_ok());
        assert!(inside(d, Path::new("not/yet/there.png")).is_ok());
        for bad in ["/etc/passwd", "../x", "a/../../x"] {
            let e = inside(d, Path::new(bad)).unwrap_err().to_string();
            assert!(e.contains("outside"), "{bad}: {e}");
        }
        std::os::unix::fs::symlink("/etc", d.join("plots")).unwrap();
        assert!(inside(d, Path::new("plots")).is_err());
        assert!(inside(d, Path::new("plots/passwd")).is_err());
        let fifo = d.join("fifo");
        let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
        // SAFETY: mkfifo on a path we own.
        assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
        let e = read_regular(&fifo).unwrap_err().to_string();
        assert!(e.contains("not a regular file"), "{e}");
        assert!(read_regular(Path::new("/dev/zero")).is_err());
        assert_eq!(read_regular(&d.join("log.jsonl")).unwrap(), b"{}");
    }
}
