//! One run at a time per output folder: a lock file beside the folder
//! (`.NAME.deburr-lock`, holding the process id; inside a mount point,
//! `.deburr-lock`), taken before any work
//! and removed when the run ends. A second plan into a locked folder is
//! refused at once, naming the process that holds it; a lock left by a
//! process that no longer runs is taken over.

use super::folder_check::resolve;
use crate::planner::core::error::{Error, Result};
use std::io::Write;
use std::path::{Path, PathBuf};

/// The lock of an output folder, held until dropped.
#[derive(Debug)]
pub struct FolderLock {
    path: PathBuf,
    /// Whether this value made the lock (a nested lock of the same process
    /// leaves it to the outer one).
    owner: bool,
}

fn lock_path(real: &Path) -> PathBuf {
    // A mount point's parent may not be writable (`/media`): its lock is
    // inside it, under a working name.
    if super::folder_names::is_mount_point(real) {
        return real.join(".deburr-lock");
    }
    let name = real
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    real.with_file_name(format!(".{name}.deburr-lock"))
}

fn alive(pid: u32) -> bool {
    pid == std::process::id() || Path::new(&format!("/proc/{pid}")).exists()
}

/// Locks the output folder `dir` for this process.
pub fn lock_output_folder(dir: &Path) -> Result<FolderLock> {
    let real = resolve(dir)?;
    let path = lock_path(&real);
    if let Some(parent) = path.parent() {
        std::fs::create_dir_all(parent).map_err(|e| Error::io(parent, e))?;
    }
    for _ in 0..3 {
        match std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&path)
        {
            Ok(mut f) => {
                let _ = writeln!(f, "{}", std::process::id());
                return Ok(FolderLock { path, owner: true });
            }
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                let holder = std::fs::read_to_string(&path)
                    .ok()
                    .and_then(|t| t.trim().parse::<u32>().ok());
                match holder {
                    Some(pid) if pid == std::process::id() => {
                        return Ok(FolderLock { path, owner: false })
                    }
                    Some(pid) if alive(pid) && Path::new("/proc").exists() => {
                        return Err(Error::invalid(format!(
                            "output folder {} is in use: another deburr run (process {pid}) is writing it; wait for it or give another folder",
                            dir.display()
                        )))
                    }
                    // A dead process's lock, or one being written: taken
                    // over once it is old enough to be stale.
                    _ => {
                        if holder.is_none() {
                            std::thread::sleep(std::time::Duration::from_millis(50));
                        }
                        let _ = std::fs::remove_file(&path);
                    }
                }
            }
            Err(e) => return Err(Error::io(&path, e)),
        }
    }
    Err(Error::invalid(format!(
        "output folder {}: could not take its lock {}",
        dir.display(),
        path.display()
    )))
}

impl Drop for FolderLock {
    fn drop(&mut self) {
        if self.owner {
            let _ = std::fs::remove_file(&self.path);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_run_into_a_locked_folder_is_refused_naming_the_holder() {
        // Before: two plans into one folder both exited 0; one was silently
        // replaced.
        let root = tempfile::tempdir().unwrap();
        let dir = root.path().join("out");
        let lock = lock_path(&resolve(&dir).unwrap());
        // Process 1 (init) always runs.
        std::fs::write(&lock, "1\n").unwrap();
        let e = lock_output_folder(&dir).err().unwrap().to_string();
        assert!(e.contains("in use") && e.contains("process 1"), "{e}");
        // A dead process's lock is taken over, and removed at the end.
        std::fs::write(&lock, "4294967\n").unwrap();
        let held = lock_output_folder(&dir).unwrap();
        let again = lock_output_folder(&dir).unwrap(); // this process: nested
        drop(again);
        assert!(lock.exists());
        drop(held);
        assert!(!lock.exists());
    }
}
