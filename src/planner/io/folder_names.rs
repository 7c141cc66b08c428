//! The names and kinds of things in an output folder that every part of
//! the folder's handling agrees on: the manifest, the file names a run
//! writes, deburr's working names, and whether the folder is a mount
//! point.

use std::path::Path;

/// The run's manifest: every file of the run with its size and SHA-256.
pub const MANIFEST: &str = "run.json";

/// File names a run writes into its output folder: the manifest, the
/// plan's files and each stage's report, `program.mod` and
/// `program_N.mod`.
pub fn is_deburr_name(name: &str) -> bool {
    const KNOWN: [&str; 13] = [
        MANIFEST,
        "trajectory.csv",
        "report.json",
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
    ];
    let numbered = name
        .strip_prefix("program_")
        .and_then(|r| r.strip_suffix(".mod"))
        .is_some_and(|n| !n.is_empty() && n.bytes().all(|b| b.is_ascii_digit()));
    KNOWN.contains(&name) || name == "program.mod" || numbered
}

/// The prefix of every working name deburr makes inside a folder it
/// writes in place.
pub const WORKING: &str = ".deburr-";

/// Whether `name` is one of deburr's working names inside an in-place run
/// folder (its stage, its commit journal, the previous set, its lock).
pub fn is_working_name(name: &str) -> bool {
    name.starts_with(WORKING)
}

/// Whether `real` (an existing folder) is a mount point: another file
/// system than its parent's, or the root.
#[cfg(unix)]
pub fn is_mount_point(real: &Path) -> bool {
    use std::os::unix::fs::MetadataExt;
    let Ok(m) = std::fs::metadata(real) else {
        return false;
    };
    if !m.is_dir() {
        return false;
    }
    match real.parent() {
        Some(p) => std::fs::metadata(p).is_ok_and(|pm| pm.dev() != m.dev()),
        None => true,
    }
}

#[cfg(not(unix))]
pub fn is_mount_point(_real: &Path) -> bool {
    false
}

/// The names in `dir`, sorted (the folder tests' view of a folder).
#[cfg(test)]
pub fn listing(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}
