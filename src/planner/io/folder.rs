//! One run per folder: a run's whole output set is written into a hidden
//! staging folder beside the output folder and swapped in as one
//! (`renameat2(RENAME_EXCHANGE)` on Linux, two renames elsewhere), with a
//! manifest `run.json` naming the run id and every file. A run that fails,
//! is refused or is interrupted never leaves its files beside another run's:
//! the staging folder is removed when the [`RunFolder`] is dropped without
//! [`RunFolder::commit`], and stale ones (a killed process's) are removed by
//! the next run.
//!
//! An output folder that holds files deburr did not write is refused, never
//! replaced: the swap would delete them.

use crate::planner::core::error::{Error, Result};
use crate::planner::core::progress::Progress;
use std::path::{Path, PathBuf};

/// The manifest every run folder holds.
pub const MANIFEST: &str = "run.json";

/// File names deburr writes into an output folder (its manifest lists the
/// rest). A folder holding anything else was not written by deburr.
fn is_deburr_name(name: &str) -> bool {
    const KNOWN: [&str; 15] = [
        MANIFEST,
        "trajectory.csv",
        "report.json",
        "export_gate.json",
        "inputs.json",
        "prep.json",
        "rigid.json",
        "segment.json",
        "deform.json",
        "variants.json",
        "plan_report.json",
        "burr_points.ply",
        "burr_score.csv",
        "displacement.csv",
        "checks.json",
    ];
    KNOWN.contains(&name) || (name.starts_with("program") && name.ends_with(".mod"))
}

/// A run's output folder being written. Files go into [`RunFolder::path`];
/// [`RunFolder::commit`] swaps the set in.
pub struct RunFolder {
    dir: PathBuf,
    stage: PathBuf,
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

/// Checks that `dir` can become a run folder: absent, empty, or a folder
/// deburr wrote (only its file names). Done before any work, so a bad
/// output folder is named at once.
pub fn check_output_folder(dir: &Path) -> Result<()> {
    let meta = match std::fs::symlink_metadata(dir) {
        Ok(m) => m,
        Err(e)
            if matches!(
                e.kind(),
                std::io::ErrorKind::NotFound | std::io::ErrorKind::NotADirectory
            ) =>
        {
            let (parent, _) = stage_prefix(dir);
            if parent.exists() && !parent.is_dir() {
                return Err(Error::invalid(format!(
                    "output folder {}: {} is not a folder",
                    dir.display(),
                    parent.display()
                )));
            }
            return check_writable(dir);
        }
        Err(e) => return Err(Error::io(dir, e)),
    };
    if !meta.is_dir() {
        return Err(Error::invalid(format!(
            "output folder {} exists and is not a folder",
            dir.display()
        )));
    }
    let rd = std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))?;
    let mut foreign: Vec<String> = rd
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        // Hidden entries too (a `.git`): the swap would delete them.
        .filter(|n| !is_deburr_name(n))
        .collect();
    foreign.sort();
    if foreign.is_empty() {
        return check_writable(dir);
    }
    let shown: Vec<&str> = foreign.iter().take(5).map(|s| s.as_str()).collect();
    Err(Error::invalid(format!(
        "output folder {} holds files deburr did not write ({}{}): a run replaces its whole output folder, so give a new or empty folder",
        dir.display(),
        shown.join(", "),
        if foreign.len() > 5 { ", ..." } else { "" }
    )))
}

/// Whether the run can write where it stages its files (beside `dir`, in
/// its nearest existing ancestor): a probe file made and removed there, so
/// an unwritable place is found before any work, not after the whole run.
fn check_writable(dir: &Path) -> Result<()> {
    let (mut parent, name) = stage_prefix(dir);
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
        check_output_folder(dir)?;
        remove_stale_stages(dir);
        let (parent, prefix) = stage_prefix(dir);
        std::fs::create_dir_all(&parent).map_err(|e| Error::io(&parent, e))?;
        let stage = parent.join(format!("{prefix}{}", std::process::id()));
        if stage.exists() {
            std::fs::remove_dir_all(&stage).map_err(|e| Error::io(&stage, e))?;
        }
        std::fs::create_dir(&stage).map_err(|e| Error::io(&stage, e))?;
        Ok(RunFolder {
            dir: dir.to_path_buf(),
            stage,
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
            let p = self.stage.join(f);
            let bytes = std::fs::metadata(&p).map_err(|e| Error::io(&p, e))?.len();
            files.push(serde_json::json!({"name": f, "bytes": bytes}));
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
        // into it): check again right before the swap.
        check_output_folder(&self.dir)?;
        swap_in(&self.stage, &self.dir)?;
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

/// Puts `stage` at `dir`; afterwards `stage` holds what `dir` held (or
/// does not exist).
fn swap_in(stage: &Path, dir: &Path) -> Result<()> {
    if !dir.exists() {
        return std::fs::rename(stage, dir).map_err(|e| Error::io(dir, e));
    }
    if exchange(stage, dir).is_ok() {
        return Ok(());
    }
    // No atomic exchange here: move the old set aside, then the new one in.
    let old = stage.with_extension("old");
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

    fn names(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .flatten()
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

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

    #[test]
    fn a_folder_with_other_files_is_refused_and_kept() {
        let root = tempfile::tempdir().unwrap();
        let dir = root.path().join("mine");
        std::fs::create_dir(&dir).unwrap();
        std::fs::write(dir.join("notes.txt"), b"keep").unwrap();
        let e = RunFolder::begin(&dir, "x", &Progress::none())
            .err()
            .unwrap()
            .to_string();
        assert!(
            e.contains("notes.txt") && e.contains("did not write"),
            "{e}"
        );
        assert_eq!(std::fs::read(dir.join("notes.txt")).unwrap(), b"keep");
        let file = root.path().join("a-file");
        std::fs::write(&file, b"").unwrap();
        let e = check_output_folder(&file).err().unwrap().to_string();
        assert!(e.contains("not a folder"), "{e}");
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
