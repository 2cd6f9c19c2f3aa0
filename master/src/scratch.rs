//! Temporary folders (an unpacked `.fmu`, an unpacked `.ssp`) that a run that dies cannot
//! clean up after itself: a crash inside an FMU, a SIGKILL or a power cut leaves them in
//! the system's temporary directory. Each folder holds an owner file with the process id,
//! locked for as long as the folder is in use; the next run removes every folder whose
//! owner has gone.
//!
//! A folder is removed only when all three say its run is over: the owner file names a
//! process id, that process no longer exists, and the file's lock is free. The pid is
//! written before the lock is taken, so a folder being set up right now (its pid written,
//! its lock not yet taken) is kept: its process is alive. A folder without an owner file
//! (made by an older cosim, or by something else) is never touched.

use std::fs::{self, File, OpenOptions};
use std::io::{self, Read, Write};
use std::path::{Path, PathBuf};

use tempfile::TempDir;

/// The owner file's name inside a scratch folder.
const OWNER: &str = ".cosim-owner";

/// The prefixes of the folders this module makes and cleans.
pub const PREFIXES: [&str; 2] = ["cosim-fmu-", "cosim-ssp-"];

/// A temporary folder that is deleted when dropped, and by the next run if this process
/// dies first.
#[derive(Debug)]
pub struct ScratchDir {
    // Declared first: the lock is released only after the folder is gone.
    _owner: File,
    dir: TempDir,
}

impl ScratchDir {
    /// A new folder in the system's temporary directory named `PREFIX` and a random tail.
    pub fn new(prefix: &str) -> io::Result<ScratchDir> {
        ScratchDir::new_in(&std::env::temp_dir(), prefix)
    }

    /// As [`ScratchDir::new`], in `parent`.
    pub fn new_in(parent: &Path, prefix: &str) -> io::Result<ScratchDir> {
        let dir = tempfile::Builder::new().prefix(prefix).tempdir_in(parent)?;
        let mut owner = OpenOptions::new()
            .read(true)
            .write(true)
            .create_new(true)
            .open(dir.path().join(OWNER))?;
        writeln!(owner, "{}", std::process::id())?;
        owner.lock()?;
        Ok(ScratchDir { _owner: owner, dir })
    }

    pub fn path(&self) -> &Path {
        self.dir.path()
    }
}

/// Removes the scratch folders in `parent` whose run has died; returns the ones removed.
/// Errors (a folder that cannot be read or removed) are skipped: cleaning is a courtesy,
/// never a reason for a run to fail.
pub fn remove_stale_in(parent: &Path) -> Vec<PathBuf> {
    let Ok(entries) = fs::read_dir(parent) else {
        return Vec::new();
    };
    let mut removed = Vec::new();
    for entry in entries.flatten() {
        let name = entry.file_name();
        let Some(name) = name.to_str() else {
            continue;
        };
        if !PREFIXES.iter().any(|p| name.starts_with(p)) {
            continue;
        }
        let dir = entry.path();
        // Not a symlink to elsewhere: only folders of our own making.
        if !entry.file_type().is_ok_and(|t| t.is_dir()) {
            continue;
        }
        if is_stale(&dir) && fs::remove_dir_all(&dir).is_ok() {
            removed.push(dir);
        }
    }
    removed
}

/// [`remove_stale_in`] the system's temporary directory, once per process.
pub fn remove_stale() -> Vec<PathBuf> {
    static DONE: std::sync::Once = std::sync::Once::new();
    let mut removed = Vec::new();
    DONE.call_once(|| removed = remove_stale_in(&std::env::temp_dir()));
    removed
}

fn is_stale(dir: &Path) -> bool {
    let Ok(mut owner) = OpenOptions::new().read(true).open(dir.join(OWNER)) else {
        return false;
    };
    let mut text = String::new();
    if owner.read_to_string(&mut text).is_err() {
        return false;
    }
    let Ok(pid) = text.trim().parse::<u32>() else {
        return false;
    };
    if pid == std::process::id() || Path::new(&format!("/proc/{pid}")).exists() {
        return false;
    }
    // The pid may have been reused by a process that is not ours; the lock says whether
    // any process still holds the folder.
    owner.try_lock().is_ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_live_folder_is_kept_and_removed_with_its_owner() {
        let parent = tempfile::tempdir().unwrap();
        let live = ScratchDir::new_in(parent.path(), "cosim-fmu-").unwrap();
        assert!(remove_stale_in(parent.path()).is_empty());
        assert!(live.path().is_dir());
        let path = live.path().to_path_buf();
        drop(live);
        assert!(!path.exists());
    }

    #[test]
    fn a_folder_of_a_dead_process_is_removed_and_others_are_kept() {
        let parent = tempfile::tempdir().unwrap();
        // A process that has ended: its pid is free (the child is reaped).
        let mut child = std::process::Command::new("true").spawn().unwrap();
        let dead = child.id();
        child.wait().unwrap();
        let stale = parent.path().join("cosim-fmu-stale");
        fs::create_dir(&stale).unwrap();
        fs::write(stale.join(OWNER), format!("{dead}\n")).unwrap();
        fs::write(stale.join("modelDescription.xml"), "x").unwrap();
        // A folder with no owner file, one that is not ours, and one whose owner lives.
        let unowned = parent.path().join("cosim-ssp-unowned");
        fs::create_dir(&unowned).unwrap();
        let other = parent.path().join("other-stale");
        fs::create_dir(&other).unwrap();
        fs::write(other.join(OWNER), format!("{dead}\n")).unwrap();
        let live = ScratchDir::new_in(parent.path(), "cosim-ssp-").unwrap();
        let removed = remove_stale_in(parent.path());
        assert_eq!(removed, vec![stale.clone()]);
        assert!(!stale.exists());
        assert!(unowned.is_dir() && other.is_dir() && live.path().is_dir());
    }

    #[test]
    fn a_dead_pid_whose_lock_is_held_is_kept() {
        let parent = tempfile::tempdir().unwrap();
        let mut child = std::process::Command::new("true").spawn().unwrap();
        let dead = child.id();
        child.wait().unwrap();
        let held = parent.path().join("cosim-fmu-held");
        fs::create_dir(&held).unwrap();
        fs::write(held.join(OWNER), format!("{dead}\n")).unwrap();
        // Another process would hold it; a second open file description of ours does.
        let lock = File::open(held.join(OWNER)).unwrap();
        lock.lock().unwrap();
        assert!(remove_stale_in(parent.path()).is_empty());
        assert!(held.is_dir());
    }
}
