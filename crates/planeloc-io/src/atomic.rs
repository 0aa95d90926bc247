//! All-or-nothing writes: a reader never sees a half-written file or dataset folder.
//!
//! [`write_atomic`] writes a temporary file in the destination's directory, fsyncs it and
//! renames it over the destination (rename is atomic within one file system on POSIX), then
//! fsyncs the directory. [`StagedDir`] does the same for a whole folder: writers fill a hidden
//! sibling staging folder and [`StagedDir::commit`] renames it into place.
//!
//! A writer killed mid-write (SIGKILL, power loss) leaves its temporary file behind, never a
//! damaged destination. The next successful [`write_atomic`] of the same destination removes
//! such leftovers: temporary siblings of that name whose writing process no longer runs
//! (checked in `/proc`, so on Linux; elsewhere they stay until removed by hand).
//!
//! Deliberate choice: a staged folder never replaces an existing non-empty folder. Deleting
//! a user's folder on a typo is worse than asking them to remove it; an existing *empty*
//! folder is replaced (POSIX `rename` allows that atomically).

use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use crate::IoError;

/// Distinguishes temporary names created by concurrent writers in one process.
static TEMP_COUNTER: AtomicU64 = AtomicU64::new(0);

/// A sibling of `path` named `.<name>.<tag>-<pid>-<n>`, unique within this process.
fn temp_sibling(path: &Path, tag: &str) -> Result<PathBuf, IoError> {
    let name = path
        .file_name()
        .ok_or_else(|| IoError::invalid(path, "expected a path ending in a file or folder name"))?;
    let n = TEMP_COUNTER.fetch_add(1, Ordering::Relaxed);
    let temp_name = format!(
        ".{}.{tag}-{}-{n}",
        name.to_string_lossy(),
        std::process::id()
    );
    Ok(parent_dir(path).join(temp_name))
}

/// The directory containing `path` (`.` for a bare file name).
fn parent_dir(path: &Path) -> &Path {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

/// Flushes a directory entry to disk. Best effort: some file systems refuse to fsync a
/// directory, and the rename has already happened, so a refusal is not an error.
fn sync_dir(dir: &Path) {
    if let Ok(d) = File::open(dir) {
        let _ = d.sync_all();
    }
}

/// Writes `bytes` to `path` atomically: temp file in the same directory, fsync, rename.
///
/// On any failure the temp file is removed and `path` keeps its previous content (or stays
/// absent).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), IoError> {
    let temp = temp_sibling(path, "tmp")?;
    let result = write_and_sync(&temp, bytes).and_then(|()| {
        std::fs::rename(&temp, path).map_err(|e| IoError::os(path, "rename into place", e))
    });
    if result.is_err() {
        let _ = std::fs::remove_file(&temp);
    } else {
        sync_dir(parent_dir(path));
        remove_stale_temps(path);
    }
    result
}

/// Removes temporary siblings of `path` (`.<name>.tmp-<pid>-<n>`) left by writers that no
/// longer run (see the module doc). Best effort: what cannot be listed or removed stays.
fn remove_stale_temps(path: &Path) {
    let (Some(name), Ok(entries)) = (path.file_name(), std::fs::read_dir(parent_dir(path))) else {
        return;
    };
    let prefix = format!(".{}.tmp-", name.to_string_lossy());
    for entry in entries.flatten() {
        let file_name = entry.file_name();
        let pid = file_name
            .to_str()
            .and_then(|n| n.strip_prefix(&prefix))
            .and_then(|rest| rest.split('-').next())
            .and_then(|pid| pid.parse::<u32>().ok());
        if pid.is_some_and(|pid| !process_runs(pid)) {
            let _ = std::fs::remove_file(entry.path());
        }
    }
}

/// Whether process `pid` runs; `true` (keep its files) where `/proc` cannot tell.
fn process_runs(pid: u32) -> bool {
    let proc = Path::new("/proc");
    !proc.is_dir() || proc.join(pid.to_string()).exists()
}

/// Creates `path`, writes `bytes` and fsyncs it.
fn write_and_sync(path: &Path, bytes: &[u8]) -> Result<(), IoError> {
    let mut file = File::create(path).map_err(|e| IoError::os(path, "create", e))?;
    file.write_all(bytes)
        .map_err(|e| IoError::os(path, "write", e))?;
    file.sync_all().map_err(|e| IoError::os(path, "fsync", e))
}

/// A folder being written: files go into a hidden staging sibling of the destination, and
/// [`commit`](Self::commit) renames it into place. Dropping it uncommitted removes the
/// staging folder, so a failed or abandoned writer leaves nothing behind.
#[derive(Debug)]
pub struct StagedDir {
    destination: PathBuf,
    staging: PathBuf,
    committed: bool,
}

impl StagedDir {
    /// Starts staging a folder for `destination`, which must not exist or be empty.
    pub fn create(destination: &Path) -> Result<Self, IoError> {
        ensure_absent_or_empty(destination)?;
        let staging = temp_sibling(destination, "staging")?;
        std::fs::create_dir_all(&staging)
            .map_err(|e| IoError::os(&staging, "create staging folder", e))?;
        Ok(Self {
            destination: destination.to_path_buf(),
            staging,
            committed: false,
        })
    }

    /// Where the folder will appear after [`commit`](Self::commit).
    pub fn destination(&self) -> &Path {
        &self.destination
    }

    /// Path of `relative` inside the staging folder.
    pub fn staged_path(&self, relative: &str) -> PathBuf {
        self.staging.join(relative)
    }

    /// Creates a subfolder of the staging folder.
    pub fn create_subdir(&self, relative: &str) -> Result<(), IoError> {
        let path = self.staged_path(relative);
        std::fs::create_dir_all(&path).map_err(|e| IoError::os(&path, "create folder", e))
    }

    /// Writes a file into the staging folder (fsynced, so that the commit publishes complete
    /// files).
    pub fn write_file(&self, relative: &str, bytes: &[u8]) -> Result<(), IoError> {
        write_and_sync(&self.staged_path(relative), bytes)
    }

    /// Renames the staging folder to the destination.
    pub fn commit(mut self) -> Result<(), IoError> {
        ensure_absent_or_empty(&self.destination)?;
        std::fs::rename(&self.staging, &self.destination).map_err(|e| {
            IoError::os(&self.destination, "rename the staged folder into place", e)
        })?;
        self.committed = true;
        sync_dir(parent_dir(&self.destination));
        Ok(())
    }
}

impl Drop for StagedDir {
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_dir_all(&self.staging);
        }
    }
}

/// Fails unless `path` does not exist or is an empty folder.
fn ensure_absent_or_empty(path: &Path) -> Result<(), IoError> {
    match std::fs::read_dir(path) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(IoError::os(path, "inspect the output folder", e)),
        Ok(mut entries) => {
            if entries.next().is_none() {
                Ok(())
            } else {
                Err(IoError::invalid(
                    path,
                    "output folder already exists and is not empty; remove it or choose another",
                ))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let dir =
            std::env::temp_dir().join(format!("planeloc-io-atomic-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn write_atomic_replaces_content_and_leaves_no_temp() {
        let dir = scratch("replace");
        let path = dir.join("a.txt");
        write_atomic(&path, b"first").unwrap();
        write_atomic(&path, b"second").unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"second");
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_killed_writers_temp_file_goes_with_the_next_write() {
        let dir = scratch("stale");
        let file = dir.join("map.plmap");
        // pid 0 never runs a user process; a live one (ours) is kept
        let stale = dir.join(".map.plmap.tmp-0-3");
        let live = dir.join(format!(".map.plmap.tmp-{}-99", std::process::id()));
        let other = dir.join(".other.plmap.tmp-0-1");
        for p in [&stale, &live, &other] {
            std::fs::write(p, b"partial").unwrap();
        }
        write_atomic(&file, b"new").unwrap();
        // removed where /proc tells that its writer is gone
        assert_eq!(stale.exists(), !Path::new("/proc").is_dir());
        assert!(live.exists() && other.exists());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn write_atomic_into_missing_folder_fails_naming_it() {
        let dir = scratch("missing");
        let path = dir.join("no/such/a.txt");
        let err = write_atomic(&path, b"x").unwrap_err();
        assert!(err.to_string().contains("no/such"), "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn staged_dir_appears_only_on_commit_and_vanishes_on_drop() {
        let dir = scratch("staged");
        let out = dir.join("out");
        let staged = StagedDir::create(&out).unwrap();
        staged.write_file("f.txt", b"x").unwrap();
        assert!(!out.exists());
        staged.commit().unwrap();
        assert_eq!(std::fs::read(out.join("f.txt")).unwrap(), b"x");

        let abandoned = dir.join("abandoned");
        let staged = StagedDir::create(&abandoned).unwrap();
        staged.write_file("f.txt", b"x").unwrap();
        drop(staged);
        assert!(!abandoned.exists());
        assert_eq!(
            std::fs::read_dir(&dir).unwrap().count(),
            1,
            "staging folder left behind"
        );

        let err = StagedDir::create(&out).unwrap_err();
        assert!(err.to_string().contains("not empty"), "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
