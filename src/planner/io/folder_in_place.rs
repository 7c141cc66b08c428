//! A run into a folder that cannot be swapped as a whole: a mount point (a
//! USB stick, a network share or a container volume mounted there). The
//! run stages its files in a hidden folder inside it (`.deburr-stage-PID`)
//! and, at the commit, moves file by file under a journal that the next run
//! finishes whenever a kill cut the commit short:
//!
//! 1. the complete stage is renamed `.deburr-commit-PID` (from here on the
//!    commit only goes forward);
//! 2. the previous run's files (those its manifest lists) move into
//!    `.deburr-old-PID`, its manifest last;
//! 3. the new files move in, the new manifest last;
//! 4. the two hidden folders are removed.
//!
//! The user's files in the folder are never moved; names starting with
//! `.deburr-` are deburr's working names (see [`is_working_name`]).

use super::folder_names::{is_deburr_name, is_working_name, MANIFEST, WORKING};
use crate::planner::core::error::{Error, Result};
use std::path::{Path, PathBuf};

/// The working folder `what` (`stage`, `commit`, `old`) of process `pid`.
pub fn working(real: &Path, what: &str, pid: u32) -> PathBuf {
    real.join(format!("{WORKING}{what}-{pid}"))
}

/// The files a manifest in `dir` lists (empty when there is none).
fn manifest_files(dir: &Path) -> Vec<String> {
    let Ok(text) = std::fs::read(dir.join(MANIFEST)) else {
        return Vec::new();
    };
    let Ok(m) = serde_json::from_slice::<serde_json::Value>(&text) else {
        return Vec::new();
    };
    m["files"]
        .as_array()
        .map(|a| {
            a.iter()
                .filter_map(|f| f["name"].as_str().map(str::to_string))
                .filter(|n| is_deburr_name(n) && n != MANIFEST)
                .collect()
        })
        .unwrap_or_default()
}

fn move_file(from: &Path, to: &Path) -> Result<()> {
    match std::fs::rename(from, to) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(Error::io(to, e)),
    }
}

/// Steps 2-4 of the commit, from wherever a previous try stopped: `commit`
/// holds the new set (what is left of it), `old` receives the previous one.
fn forward(real: &Path, commit: &Path, old: &Path) -> Result<()> {
    if commit.join(MANIFEST).exists() {
        std::fs::create_dir_all(old).map_err(|e| Error::io(old, e))?;
        if real.join(MANIFEST).exists() {
            for f in manifest_files(real) {
                move_file(&real.join(&f), &old.join(&f))?;
            }
            move_file(&real.join(MANIFEST), &old.join(MANIFEST))?;
        }
        let rd = std::fs::read_dir(commit).map_err(|e| Error::io(commit, e))?;
        for e in rd.flatten() {
            let name = e.file_name();
            if name != MANIFEST {
                move_file(&e.path(), &real.join(&name))?;
            }
        }
        move_file(&commit.join(MANIFEST), &real.join(MANIFEST))?;
    }
    let _ = std::fs::remove_dir_all(commit);
    let _ = std::fs::remove_dir_all(old);
    Ok(())
}

/// Commits the complete `stage` into `real` in place (the steps above).
pub fn commit(stage: &Path, real: &Path) -> Result<()> {
    let pid = std::process::id();
    let commit = working(real, "commit", pid);
    let old = working(real, "old", pid);
    std::fs::rename(stage, &commit).map_err(|e| Error::io(real, e))?;
    forward(real, &commit, &old)
}

/// The recovery step, run before a new run stages anything: a dead
/// process's commit is finished, its stage and its leftovers removed.
pub fn recover(real: &Path) {
    let Ok(rd) = std::fs::read_dir(real) else {
        return;
    };
    let mut names: Vec<String> = rd
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| is_working_name(n))
        .collect();
    // Commits first: each needs its `old` folder.
    names.sort_by_key(|n| !n.starts_with(&format!("{WORKING}commit-")));
    for name in names {
        let rest = &name[WORKING.len()..];
        let Some((what, pid)) = rest.split_once('-') else {
            continue;
        };
        let Ok(pid) = pid.parse::<u32>() else {
            continue;
        };
        let alive = pid == std::process::id() || Path::new(&format!("/proc/{pid}")).exists();
        if alive && Path::new("/proc").exists() {
            continue;
        }
        match what {
            "commit" => {
                let _ = forward(
                    real,
                    &working(real, "commit", pid),
                    &working(real, "old", pid),
                );
            }
            "stage" | "old" => {
                let _ = std::fs::remove_dir_all(real.join(&name));
            }
            _ => {}
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use super::super::folder_names::listing as names;

    fn manifest(dir: &Path, id: &str, files: &[&str]) {
        let f: Vec<_> = files
            .iter()
            .map(|n| serde_json::json!({"name": n, "bytes": id.len()}))
            .collect();
        let m = serde_json::json!({"run_id": id, "written_by": "deburr", "files": f});
        std::fs::write(dir.join(MANIFEST), m.to_string()).unwrap();
        for n in files {
            std::fs::write(dir.join(n), id).unwrap();
        }
    }

    #[test]
    fn a_commit_cut_short_at_any_step_is_finished_by_the_next_run() {
        // The previous run A (program.mod, report.json) and a file of the
        // user's; the new run B (report.json, trajectory.csv). A kill after
        // each of the commit's moves: the recovery always ends at B's set
        // with the user's file untouched.
        for cut in 0..7 {
            let root = tempfile::tempdir().unwrap();
            let real = root.path();
            manifest(real, "A", &["program.mod", "report.json"]);
            std::fs::write(real.join("notes.txt"), "mine").unwrap();
            let dead = 4_294_000;
            let commit = working(real, "commit", dead);
            let old = working(real, "old", dead);
            std::fs::create_dir(&commit).unwrap();
            manifest(&commit, "B", &["report.json", "trajectory.csv"]);
            // The moves the commit makes, in order, stopped after `cut`.
            std::fs::create_dir(&old).unwrap();
            let moves: [(PathBuf, PathBuf); 6] = [
                (real.join("program.mod"), old.join("program.mod")),
                (real.join("report.json"), old.join("report.json")),
                (real.join(MANIFEST), old.join(MANIFEST)),
                (commit.join("report.json"), real.join("report.json")),
                (commit.join("trajectory.csv"), real.join("trajectory.csv")),
                (commit.join(MANIFEST), real.join(MANIFEST)),
            ];
            for (a, b) in moves.iter().take(cut) {
                std::fs::rename(a, b).unwrap();
            }
            recover(real);
            assert_eq!(
                names(real),
                ["notes.txt", "report.json", "run.json", "trajectory.csv"],
                "cut after {cut} moves"
            );
            assert_eq!(std::fs::read(real.join("report.json")).unwrap(), b"B");
            assert_eq!(std::fs::read(real.join("notes.txt")).unwrap(), b"mine");
        }
    }

    #[test]
    fn a_dead_stage_is_removed_and_a_live_one_kept() {
        let root = tempfile::tempdir().unwrap();
        let real = root.path();
        std::fs::create_dir(working(real, "stage", 4_294_001)).unwrap();
        std::fs::create_dir(working(real, "stage", std::process::id())).unwrap();
        recover(real);
        assert_eq!(
            names(real),
            [format!(".deburr-stage-{}", std::process::id())]
        );
    }
}
