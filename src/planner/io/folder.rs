//! One run per folder: a run's whole output set is written into a hidden
//! staging folder beside the output folder and swapped in as one
//! (`renameat2(RENAME_EXCHANGE)` on Linux, two renames elsewhere), with a
//! manifest `run.json` naming the run id and every file. A run that fails,
//! is refused or is interrupted never leaves its files beside another run's:
//! the staging folder is removed when the [`RunFolder`] is dropped without
//! [`RunFolder::commit`], and stale ones (a killed process's) are removed by
//! the next run.
//!
//! Whose the folder's files are is decided before any work
//! ([`super::folder_check`]): the user's (any file the manifest does not list
//! with its size and SHA-256) are carried into the new set by hard links,
//! byte for byte; a user's file where deburr would write one refuses the run.
//!
//! A folder that cannot be swapped as a whole (a mount point) is written in
//! place instead, file by file under a journal: [`super::folder_in_place`].

use super::folder_check::{check, Checked};
use super::hash::sha256_file;
use crate::planner::core::error::{Error, Result};
use crate::planner::core::progress::Progress;
use std::path::{Path, PathBuf};

/// The manifest every run folder holds.
pub use super::folder_names::MANIFEST;

/// A run's output folder being written. Files go into [`RunFolder::path`];
/// [`RunFolder::commit`] swaps the set in.
pub struct RunFolder {
    /// The folder as the user named it (messages), and the one it is.
    dir: PathBuf,
    _lock: super::FolderLock,
    real: PathBuf,
    stage: PathBuf,
    /// Written in place, file by file (a mount point).
    in_place: bool,
    run_id: String,
    files: Vec<String>,
    progress: Progress,
    committed: bool,
}

/// The staging folders of `dir`: hidden siblings `.NAME.deburr-stage-PID`.
fn stage_prefix(dir: &Path) -> (PathBuf, String) {
    let parent = dir
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."))
        .to_path_buf();
    let name = dir
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    (parent, format!(".{name}.deburr-stage-"))
}

/// Removes staging folders of `dir` left by processes that no longer run.
fn remove_stale_stages(dir: &Path) {
    let (parent, prefix) = stage_prefix(dir);
    let Ok(rd) = std::fs::read_dir(&parent) else {
        return;
    };
    for e in rd.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        let Some(pid) = name.strip_prefix(&prefix) else {
            continue;
        };
        let alive = pid
            .parse::<u32>()
            .is_ok_and(|p| p == std::process::id() || Path::new(&format!("/proc/{p}")).exists());
        if !alive || !Path::new("/proc").exists() {
            let _ = std::fs::remove_dir_all(e.path());
        }
    }
}

/// Where a swap without an atomic exchange (network and FAT file
/// systems) puts the previous set for a moment: `.NAME.deburr-old-PID`, a
/// name only deburr makes.
fn old_path(dir: &Path, pid: u32) -> PathBuf {
    let (parent, _) = stage_prefix(dir);
    let name = dir
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    parent.join(format!(".{name}.deburr-old-{pid}"))
}

/// The recovery step of a swap cut short: a previous set that a killed
/// process had moved aside is put back where the output folder is missing
/// (killed between the two renames), else removed (the new set is in).
fn recover_previous(dir: &Path) {
    let (parent, _) = stage_prefix(dir);
    let prefix = old_path(dir, 0)
        .file_name()
        .map(|n| n.to_string_lossy().trim_end_matches('0').to_string())
        .unwrap_or_default();
    let Ok(rd) = std::fs::read_dir(&parent) else {
        return;
    };
    for e in rd.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        let Some(pid) = name
            .strip_prefix(&prefix)
            .and_then(|p| p.parse::<u32>().ok())
        else {
            continue;
        };
        if pid == std::process::id() || Path::new(&format!("/proc/{pid}")).exists() {
            continue;
        }
        if !dir.exists() {
            let _ = std::fs::rename(e.path(), dir);
        } else {
            let _ = std::fs::remove_dir_all(e.path());
        }
    }
}

/// Checks that `dir` can become a run folder, before any work: see
/// [`super::folder_check::check`]; and that the run can stage its files
/// beside it.
pub fn check_output_folder(dir: &Path) -> Result<()> {
    let c = check(dir)?;
    check_writable(dir, &c)
}

/// Whether the run can write where it stages its files (beside `dir`, in
/// its nearest existing ancestor; inside it when it is written in place):
/// a probe file made and removed there, so an unwritable place (a
/// read-only file system) is found before any work, not after the whole run.
fn check_writable(dir: &Path, c: &Checked) -> Result<()> {
    let (mut parent, mut name) = stage_prefix(&c.real);
    if c.in_place {
        (parent, name) = (c.real.clone(), ".deburr-".into());
    }
    while !parent.exists() {
        match parent.parent().filter(|p| !p.as_os_str().is_empty()) {
            Some(p) => parent = p.to_path_buf(),
            None => parent = PathBuf::from("."),
        }
        if parent == Path::new(".") {
            break;
        }
    }
    let probe = parent.join(format!("{name}probe-{}", std::process::id()));
    match std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&probe)
    {
        Ok(_) => {
            let _ = std::fs::remove_file(&probe);
            Ok(())
        }
        Err(e) if e.raw_os_error() == Some(libc::EROFS) => Err(Error::invalid(format!(
            "output folder {} is on a read-only file system ({}): nothing was written; remount it writable or give another folder",
            dir.display(),
            parent.display()
        ))),
        Err(e) => Err(Error::invalid(format!(
            "output folder {}: cannot write in {} ({e})",
            dir.display(),
            parent.display()
        ))),
    }
}

/// A run id: UTC time and a hash of what identifies the run.
pub fn run_id(seed_text: &str) -> String {
    let now = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap_or_default();
    let h = crate::planner::core::Fnv::default()
        .bytes(seed_text.as_bytes())
        .bytes(&now.as_nanos().to_le_bytes())
        .u64(std::process::id() as u64)
        .finish();
    let (d, t) = crate::planner::core::time::utc(now.as_secs());
    format!("{d}T{t}Z-{:08x}", h as u32)
}

impl RunFolder {
    /// Starts a run folder for `dir` ([`check_output_folder`] first). The
    /// writes and the commit stop with [`Error::Cancelled`] once `progress`
    /// is cancelled (Ctrl-C in the CLI).
    pub fn begin(dir: &Path, run_id: &str, progress: &Progress) -> Result<Self> {
        check_writable(dir, &check(dir)?)?;
        let lock = super::lock_output_folder(dir)?;
        // Checked again under the lock: another run may have just ended.
        let c = check(dir)?;
        let real = c.real.clone();
        let stage = if c.in_place {
            super::folder_in_place::recover(&real);
            super::folder_in_place::working(&real, "stage", std::process::id())
        } else {
            remove_stale_stages(&real);
            recover_previous(&real);
            let (parent, prefix) = stage_prefix(&real);
            std::fs::create_dir_all(&parent).map_err(|e| Error::io(&parent, e))?;
            parent.join(format!("{prefix}{}", std::process::id()))
        };
        if stage.exists() {
            std::fs::remove_dir_all(&stage).map_err(|e| Error::io(&stage, e))?;
        }
        std::fs::create_dir(&stage).map_err(|e| Error::io(&stage, e))?;
        if !c.in_place {
            keep_probe(dir, &c, &stage)?;
        }
        Ok(RunFolder {
            dir: dir.to_path_buf(),
            _lock: lock,
            real,
            stage,
            in_place: c.in_place,
            run_id: run_id.to_string(),
            files: Vec::new(),
            progress: progress.clone(),
            committed: false,
        })
    }

    pub fn run_id(&self) -> &str {
        &self.run_id
    }

    /// The folder the set will be swapped into.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Where to write file `name` (in the staging folder); recorded for the
    /// manifest.
    pub fn path(&mut self, name: &str) -> Result<PathBuf> {
        self.progress.check()?;
        if !self.files.iter().any(|f| f == name) {
            self.files.push(name.to_string());
        }
        Ok(self.stage.join(name))
    }

    /// Writes `bytes` as file `name`.
    pub fn write(&mut self, name: &str, bytes: &[u8]) -> Result<()> {
        let p = self.path(name)?;
        super::write_atomic(&p, |w| w.write_all(bytes))
    }

    /// Writes `value` as JSON file `name`, with the run id as its first
    /// field (`run_id`) when it is an object.
    pub fn write_json(&mut self, name: &str, value: &serde_json::Value) -> Result<()> {
        let mut v = value.clone();
        if let serde_json::Value::Object(m) = &mut v {
            let mut with = serde_json::Map::new();
            with.insert("run_id".into(), self.run_id.clone().into());
            with.extend(std::mem::take(m));
            *m = with;
        }
        let text = serde_json::to_string_pretty(&v)
            .map_err(|e| Error::invalid(format!("cannot write {name}: {e}")))?;
        self.write(name, text.as_bytes())
    }

    /// The files written so far, in order.
    pub fn files(&self) -> &[String] {
        &self.files
    }

    /// Writes the manifest (`summary` merged into it) and swaps the set in
    /// as one: the output folder then holds this run's files and nothing
    /// else.
    pub fn commit(mut self, summary: serde_json::Value) -> Result<()> {
        let mut files = Vec::new();
        for f in &self.files {
            let (bytes, sha) = sha256_file(&self.stage.join(f))?;
            files.push(serde_json::json!({"name": f, "bytes": bytes, "sha256": sha}));
        }
        let mut m = serde_json::json!({
            "run_id": self.run_id,
            "written_by": format!("deburr {}", env!("CARGO_PKG_VERSION")),
            "files": files,
        });
        if let (serde_json::Value::Object(a), serde_json::Value::Object(b)) = (&mut m, summary) {
            a.extend(b);
        }
        let text = serde_json::to_string_pretty(&m)
            .map_err(|e| Error::invalid(format!("cannot write {MANIFEST}: {e}")))?;
        super::write_atomic(&self.stage.join(MANIFEST), |w| w.write_all(text.as_bytes()))?;
        self.progress.check()?;
        // The folder may have changed since begin (another program wrote
        // into it): check again right before the swap, and carry the
        // user's entries into the new set.
        let c = check(&self.dir)?;
        if self.in_place {
            // The user's files stay where they are; deburr's move in.
            super::folder_in_place::commit(&self.stage, &self.real)?;
            self.committed = true;
            return Ok(());
        }
        if c.exists {
            for name in &c.keep {
                link_tree(&self.real.join(name), &self.stage.join(name))?;
            }
            let perm = std::fs::metadata(&self.real)
                .map_err(|e| Error::io(&self.real, e))?
                .permissions();
            let _ = std::fs::set_permissions(&self.stage, perm);
        }
        swap_in(&self.stage, &self.real, exchange)?;
        self.committed = true;
        // The stage now holds the previous run's set (or nothing).
        let _ = std::fs::remove_dir_all(&self.stage);
        Ok(())
    }
}

impl Drop for RunFolder {
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_dir_all(&self.stage);
        }
    }
}

/// Whether the user's entries of the folder can be carried into the new
/// set: one of their files hard-linked into the stage and removed again
/// (a file system without hard links refuses the run before any work).
fn keep_probe(dir: &Path, c: &Checked, stage: &Path) -> Result<()> {
    let Some(file) = c.keep.iter().find_map(|k| first_file(&c.real.join(k))) else {
        return Ok(());
    };
    let probe = stage.join(".keep-probe");
    match std::fs::hard_link(&file, &probe) {
        Ok(()) => {
            let _ = std::fs::remove_file(&probe);
            Ok(())
        }
        Err(e) => Err(Error::invalid(format!(
            "output folder {} holds files of yours ({}) that a run would have to carry into its new folder, and this file system cannot link them ({e}): give a new or empty folder",
            dir.display(),
            c.keep.join(", ")
        ))),
    }
}

/// The first regular file at or below `p`.
fn first_file(p: &Path) -> Option<PathBuf> {
    let m = std::fs::symlink_metadata(p).ok()?;
    if m.is_file() {
        return Some(p.to_path_buf());
    }
    if m.is_dir() {
        for e in std::fs::read_dir(p).ok()?.flatten() {
            if let Some(f) = first_file(&e.path()) {
                return Some(f);
            }
        }
    }
    None
}

/// Recreates `from` at `to` with hard links to its files (folders made,
/// symbolic links copied as links), so the files stay byte for byte
/// whatever happens to `from`'s folder.
fn link_tree(from: &Path, to: &Path) -> Result<()> {
    let m = std::fs::symlink_metadata(from).map_err(|e| Error::io(from, e))?;
    if m.is_dir() {
        std::fs::create_dir(to).map_err(|e| Error::io(to, e))?;
        for e in std::fs::read_dir(from)
            .map_err(|e| Error::io(from, e))?
            .flatten()
        {
            link_tree(&e.path(), &to.join(e.file_name()))?;
        }
        let _ = std::fs::set_permissions(to, m.permissions());
        Ok(())
    } else if m.file_type().is_symlink() {
        let target = std::fs::read_link(from).map_err(|e| Error::io(from, e))?;
        symlink(&target, to).map_err(|e| Error::io(to, e))
    } else {
        std::fs::hard_link(from, to).map_err(|e| Error::io(to, e))
    }
}

#[cfg(unix)]
fn symlink(target: &Path, at: &Path) -> std::io::Result<()> {
    std::os::unix::fs::symlink(target, at)
}

#[cfg(not(unix))]
fn symlink(_target: &Path, _at: &Path) -> std::io::Result<()> {
    Err(std::io::Error::other("symbolic links are not kept here"))
}

/// Puts `stage` at `dir`; afterwards `stage` holds what `dir` held (or
/// does not exist).
fn swap_in(
    stage: &Path,
    dir: &Path,
    exchange: fn(&Path, &Path) -> std::io::Result<()>,
) -> Result<()> {
    if !dir.exists() {
        return std::fs::rename(stage, dir).map_err(|e| Error::io(dir, e));
    }
    if exchange(stage, dir).is_ok() {
        return Ok(());
    }
    // No atomic exchange here: move the old set aside (under a name only
    // deburr makes, restored by the next run if this one is killed before
    // the new set is in), then the new one in.
    let old = old_path(dir, std::process::id());
    let _ = std::fs::remove_dir_all(&old);
    std::fs::rename(dir, &old).map_err(|e| Error::io(dir, e))?;
    if let Err(e) = std::fs::rename(stage, dir) {
        let _ = std::fs::rename(&old, dir);
        return Err(Error::io(dir, e));
    }
    std::fs::rename(&old, stage).map_err(|e| Error::io(stage, e))
}

#[cfg(target_os = "linux")]
fn exchange(a: &Path, b: &Path) -> std::io::Result<()> {
    use std::ffi::CString;
    use std::os::unix::ffi::OsStrExt;
    let ca = CString::new(a.as_os_str().as_bytes())?;
    let cb = CString::new(b.as_os_str().as_bytes())?;
    // SAFETY: both paths are valid NUL-terminated strings that live across
    // the call; renameat2 reads them and touches no other memory.
    let r = unsafe {
        libc::renameat2(
            libc::AT_FDCWD,
            ca.as_ptr(),
            libc::AT_FDCWD,
            cb.as_ptr(),
            libc::RENAME_EXCHANGE,
        )
    };
    if r == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error())
    }
}

#[cfg(not(target_os = "linux"))]
fn exchange(_a: &Path, _b: &Path) -> std::io::Result<()> {
    Err(std::io::Error::other("no atomic exchange"))
}

#[cfg(test)]
mod tests {
    use super::*;

    use super::super::folder_names::listing as names;

    #[test]
    fn a_second_run_replaces_the_whole_set() {
        let root = tempfile::tempdir().unwrap();
        let dir = root.path().join("out");
        let mut f = RunFolder::begin(&dir, "run-a", &Progress::none()).unwrap();
        f.write("program.mod", b"A").unwrap();
        f.write("trajectory.csv", b"A").unwrap();
        f.commit(serde_json::json!({})).unwrap();
        assert_eq!(names(&dir), ["program.mod", "run.json", "trajectory.csv"]);
        let mut f = RunFolder::begin(&dir, "run-b", &Progress::none()).unwrap();
        f.write_json("report.json", &serde_json::json!({"passed": false}))
            .unwrap();
        f.commit(serde_json::json!({"passed": false})).unwrap();
        // The refused run's set only: no program of run a beside it.
        assert_eq!(names(&dir), ["report.json", "run.json"]);
        let m: serde_json::Value =
            serde_json::from_slice(&std::fs::read(dir.join("run.json")).unwrap()).unwrap();
        assert_eq!(m["run_id"], "run-b");
        let r: serde_json::Value =
            serde_json::from_slice(&std::fs::read(dir.join("report.json")).unwrap()).unwrap();
        assert_eq!(r["run_id"], "run-b");
        // Nothing left beside the folder.
        assert_eq!(names(root.path()), ["out"]);
    }

    #[test]
    fn an_interrupted_run_leaves_the_previous_set_and_no_temporary_file() {
        let root = tempfile::tempdir().unwrap();
        let dir = root.path().join("out");
        let mut f = RunFolder::begin(&dir, "run-a", &Progress::none()).unwrap();
        f.write("program.mod", b"A").unwrap();
        f.write("report.json", b"{}").unwrap();
        f.commit(serde_json::json!({})).unwrap();
        let progress = Progress::none();
        let mut f = RunFolder::begin(&dir, "run-b", &progress).unwrap();
        f.write("program.mod", b"B").unwrap();
        progress.cancel(); // Ctrl-C between two files
        assert!(matches!(
            f.write("report.json", b"{}"),
            Err(Error::Cancelled)
        ));
        drop(f);
        assert_eq!(std::fs::read(dir.join("program.mod")).unwrap(), b"A");
        assert_eq!(names(&dir), ["program.mod", "report.json", "run.json"]);
        assert_eq!(names(root.path()), ["out"]);
        // A commit after the interrupt is refused too.
        let progress = Progress::none();
        let mut f = RunFolder::begin(&dir, "run-c", &progress).unwrap();
        f.write("program.mod", b"C").unwrap();
        progress.cancel();
        assert!(f.commit(serde_json::json!({})).is_err());
        assert_eq!(std::fs::read(dir.join("program.mod")).unwrap(), b"A");
        assert_eq!(names(root.path()), ["out"]);
    }

    /// A finished run of `names` into `dir`.
    fn run(dir: &Path, id: &str, names: &[&str]) -> Result<()> {
        let mut f = RunFolder::begin(dir, id, &Progress::none())?;
        for n in names {
            f.write(n, id.as_bytes())?;
        }
        f.commit(serde_json::json!({}))
    }

    #[test]
    fn the_users_files_survive_a_run_byte_for_byte() {
        // Before: any name deburr might write (program_*.mod, checks.json)
        // and every hidden entry were deleted by the next run.
        let root = tempfile::tempdir().unwrap();
        let dir = root.path().join("out");
        run(&dir, "run-a", &["program.mod", "report.json"]).unwrap();
        std::fs::write(dir.join("program_hand_edited.mod"), b"MODULE mine").unwrap();
        std::fs::write(dir.join("checks.json"), b"{\"mine\": 1}").unwrap();
        std::fs::create_dir_all(dir.join(".git/objects")).unwrap();
        std::fs::write(dir.join(".git/objects/ab"), b"blob").unwrap();
        std::fs::write(dir.join("notes.txt"), b"keep").unwrap();
        run(&dir, "run-b", &["program.mod", "trajectory.csv"]).unwrap();
        assert_eq!(
            names(&dir),
            [
                ".git",
                "checks.json",
                "notes.txt",
                "program.mod",
                "program_hand_edited.mod",
                "run.json",
                "trajectory.csv"
            ]
        );
        assert_eq!(
            std::fs::read(dir.join("program_hand_edited.mod")).unwrap(),
            b"MODULE mine"
        );
        assert_eq!(
            std::fs::read(dir.join("checks.json")).unwrap(),
            b"{\"mine\": 1}"
        );
        assert_eq!(std::fs::read(dir.join(".git/objects/ab")).unwrap(), b"blob");
        assert_eq!(std::fs::read(dir.join("program.mod")).unwrap(), b"run-b");
        // The manifest lists the run's files only, each with its hash.
        let m: serde_json::Value =
            serde_json::from_slice(&std::fs::read(dir.join("run.json")).unwrap()).unwrap();
        let listed: Vec<&str> = m["files"]
            .as_array()
            .unwrap()
            .iter()
            .map(|f| f["name"].as_str().unwrap())
            .collect();
        assert_eq!(listed, ["program.mod", "trajectory.csv"]);
        assert_eq!(m["files"][0]["sha256"].as_str().unwrap().len(), 64);
        assert_eq!(names(root.path()), ["out"]);
    }

    #[test]
    fn a_file_deburr_would_overwrite_is_refused_before_any_work() {
        // A folder holding only a hand-written program.mod: before, it was
        // overwritten (the name looked like deburr's).
        let root = tempfile::tempdir().unwrap();
        let dir = root.path().join("mine");
        std::fs::create_dir(&dir).unwrap();
        std::fs::write(dir.join("program.mod"), b"MODULE by hand").unwrap();
        let e = check_output_folder(&dir).err().unwrap().to_string();
        assert!(
            e.contains("program.mod") && e.contains("did not write") && e.contains("mine"),
            "{e}"
        );
        assert!(RunFolder::begin(&dir, "x", &Progress::none()).is_err());
        assert_eq!(
            std::fs::read(dir.join("program.mod")).unwrap(),
            b"MODULE by hand"
        );
        // deburr's own file, edited after the run: the user's now.
        let out = root.path().join("out");
        run(&out, "run-a", &["program.mod"]).unwrap();
        std::fs::write(out.join("program.mod"), b"run-A").unwrap();
        let e = check_output_folder(&out).err().unwrap().to_string();
        assert!(
            e.contains("program.mod") && e.contains("changed since"),
            "{e}"
        );
        let file = root.path().join("a-file");
        std::fs::write(&file, b"").unwrap();
        let e = check_output_folder(&file).err().unwrap().to_string();
        assert!(e.contains("not a folder"), "{e}");
    }

    #[cfg(unix)]
    #[test]
    fn a_read_only_folder_is_refused_and_left_as_it_was() {
        // Before: replaced by a writable folder (the swap bypassed its mode).
        use std::os::unix::fs::PermissionsExt;
        let root = tempfile::tempdir().unwrap();
        let dir = root.path().join("out");
        run(&dir, "run-a", &["program.mod"]).unwrap();
        std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o555)).unwrap();
        let e = RunFolder::begin(&dir, "run-b", &Progress::none())
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("read-only") && e.contains("out"), "{e}");
        let mode = std::fs::metadata(&dir).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode, 0o555);
        assert_eq!(std::fs::read(dir.join("program.mod")).unwrap(), b"run-a");
        std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o755)).unwrap();
        assert_eq!(names(root.path()), ["out"]);
    }

    #[cfg(unix)]
    #[test]
    fn a_link_to_a_folder_with_or_without_a_slash_receives_the_run() {
        // Before: "out/" (a link, as tab completion gives it) failed after
        // the whole run with "Not a directory".
        let root = tempfile::tempdir().unwrap();
        let real = root.path().join("real");
        std::fs::create_dir(&real).unwrap();
        let link = root.path().join("link");
        std::os::unix::fs::symlink(&real, &link).unwrap();
        let slashed = PathBuf::from(format!("{}/", link.display()));
        run(&slashed, "run-a", &["program.mod"]).unwrap();
        run(&link, "run-b", &["program.mod"]).unwrap();
        assert!(std::fs::symlink_metadata(&link)
            .unwrap()
            .file_type()
            .is_symlink());
        assert_eq!(std::fs::read(real.join("program.mod")).unwrap(), b"run-b");
        assert_eq!(names(root.path()), ["link", "real"]);
        // A loop of links is named as one, not as a missing folder.
        let (a, b) = (root.path().join("a"), root.path().join("b"));
        std::os::unix::fs::symlink(&b, &a).unwrap();
        std::os::unix::fs::symlink(&a, &b).unwrap();
        let e = check_output_folder(&a).err().unwrap().to_string();
        assert!(e.contains("loop of symbolic links"), "{e}");
    }

    #[test]
    fn the_folder_the_process_is_in_is_refused_before_any_work() {
        // `--out .` and `--out ./`: before, both failed after the whole run
        // (the staging folder made inside the output folder). Checked on
        // the process's own folder without changing it (tests share it).
        let cwd = std::env::current_dir().unwrap();
        for given in [PathBuf::from("."), PathBuf::from("./"), cwd.clone()] {
            let e = check_output_folder(&given).err().unwrap().to_string();
            assert!(e.contains("the folder this runs in"), "{given:?}: {e}");
        }
        if let Some(parent) = cwd.parent() {
            assert!(check_output_folder(parent).is_err());
        }
    }

    #[test]
    fn a_swap_cut_short_on_a_file_system_without_exchange_is_recovered() {
        // Before: a kill between the two renames left the previous run in a
        // hidden `.NAME.old` the next run did not restore, and a later run
        // deleted any folder of the user's of that name.
        let root = tempfile::tempdir().unwrap();
        let dir = root.path().join("out");
        run(&dir, "run-a", &["program.mod"]).unwrap();
        std::fs::create_dir(root.path().join(".out.old")).unwrap();
        std::fs::write(root.path().join(".out.old/mine"), b"user's").unwrap();
        // The fallback swap (no exchange) leaves one set and nothing beside.
        let mut f = RunFolder::begin(&dir, "run-b", &Progress::none()).unwrap();
        f.write("program.mod", b"run-b").unwrap();
        let no_exchange: fn(&Path, &Path) -> std::io::Result<()> =
            |_, _| Err(std::io::Error::other("no exchange"));
        swap_in(&f.stage, &f.real, no_exchange).unwrap();
        f.committed = true;
        drop(f);
        assert_eq!(std::fs::read(dir.join("program.mod")).unwrap(), b"run-b");
        // Killed between the renames (pid 0 never runs): the next run puts
        // the previous set back before it starts.
        std::fs::rename(&dir, root.path().join(".out.deburr-old-0")).unwrap();
        let f = RunFolder::begin(&dir, "run-c", &Progress::none()).unwrap();
        assert_eq!(std::fs::read(dir.join("program.mod")).unwrap(), b"run-b");
        drop(f);
        assert_eq!(names(root.path()), [".out.old", "out"]);
        assert_eq!(
            std::fs::read(root.path().join(".out.old/mine")).unwrap(),
            b"user's"
        );
    }

    #[test]
    fn a_stale_stage_of_a_dead_process_is_removed() {
        let root = tempfile::tempdir().unwrap();
        let dir = root.path().join("out");
        // pid 0 is never a user process.
        let stale = root.path().join(".out.deburr-stage-0");
        std::fs::create_dir(&stale).unwrap();
        std::fs::write(stale.join("program.mod"), b"old").unwrap();
        let f = RunFolder::begin(&dir, "x", &Progress::none()).unwrap();
        f.commit(serde_json::json!({})).unwrap();
        assert_eq!(names(root.path()), ["out"]);
    }
}
