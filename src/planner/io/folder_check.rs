//! What an output folder is and whose its files are, decided before any
//! work. The folder is resolved once (`.`, a trailing slash, a symbolic
//! link to a folder: the link is kept, its folder receives the run). Its
//! files are deburr's when the folder's manifest (`run.json`) lists them
//! with their size and SHA-256; anything else, of any name (a hand-edited
//! copy of a program, a `.git`), is the user's and is carried into the new
//! run folder untouched, unless deburr would write a file of that name:
//! then the run is refused, naming the files.

use super::folder_names::{is_deburr_name, is_mount_point, is_working_name, MANIFEST};
use super::hash::sha256_file;
use crate::planner::core::error::{Error, Result};
use std::collections::BTreeMap;
use std::path::{Component, Path, PathBuf};

/// An output folder as checked: where the run goes and what of the
/// user's it keeps.
#[derive(Debug, Clone, PartialEq)]
pub struct Checked {
    /// The folder that receives the run (absolute, links resolved).
    pub real: PathBuf,
    /// Whether it exists now.
    pub exists: bool,
    /// The user's entries in it (files and folders deburr did not write),
    /// carried into the new run folder.
    pub keep: Vec<String>,
    /// Whether the run is written in place, file by file
    /// ([`super::folder_in_place`]): the folder is a mount point and cannot
    /// be swapped as a whole.
    pub in_place: bool,
}

/// The folder `dir` names, resolved once: a trailing slash and `.` parts
/// dropped, a symbolic link followed to its folder, relative paths made
/// absolute. Errors say what the path is (a link loop, a link to nothing).
pub fn resolve(dir: &Path) -> Result<PathBuf> {
    let given = dir.display();
    let abs = if dir.is_absolute() {
        dir.to_path_buf()
    } else {
        std::env::current_dir()
            .map_err(|e| Error::io(".", e))?
            .join(dir)
    };
    // Lexically: `.` parts and trailing slashes go; `..` is left to the
    // file system (it may cross a link).
    let clean: PathBuf = abs
        .components()
        .filter(|c| !matches!(c, Component::CurDir))
        .collect();
    match std::fs::symlink_metadata(&clean) {
        Ok(_) => std::fs::canonicalize(&clean).map_err(|e| {
            if e.raw_os_error() == Some(libc::ELOOP) {
                Error::invalid(format!(
                    "output folder {given}: a loop of symbolic links, not a folder"
                ))
            } else if e.kind() == std::io::ErrorKind::NotFound {
                Error::invalid(format!(
                    "output folder {given} is a symbolic link to {}, which does not exist",
                    std::fs::read_link(&clean)
                        .map(|t| t.display().to_string())
                        .unwrap_or_else(|_| "a missing folder".into())
                ))
            } else {
                Error::io(&clean, e)
            }
        }),
        Err(e) if e.raw_os_error() == Some(libc::ENOTDIR) => {
            // A part of the path on the way is a file.
            let file = clean
                .ancestors()
                .skip(1)
                .find(|a| a.is_file())
                .map_or_else(|| "a part of it".into(), |a| a.display().to_string());
            Err(Error::invalid(format!(
                "output folder {given} is not a folder: {file} on its way is a file"
            )))
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            // A new folder: its nearest existing ancestor resolved.
            let mut base = clean.clone();
            let mut tail = Vec::new();
            while !base.exists() {
                match (base.file_name(), base.parent()) {
                    (Some(n), Some(p)) => {
                        tail.push(n.to_os_string());
                        base = p.to_path_buf();
                    }
                    _ => break,
                }
            }
            let mut real = std::fs::canonicalize(&base).unwrap_or(base);
            for n in tail.iter().rev() {
                real.push(n);
            }
            Ok(real)
        }
        Err(e) if e.raw_os_error() == Some(libc::ELOOP) => Err(Error::invalid(format!(
            "output folder {given}: a loop of symbolic links, not a folder"
        ))),
        Err(e) => Err(Error::io(&clean, e)),
    }
}

/// One file a manifest lists: its size and, from this version on, its
/// SHA-256.
fn listed(dir: &Path) -> Option<BTreeMap<String, (u64, Option<String>)>> {
    let text = std::fs::read(dir.join(MANIFEST)).ok()?;
    let m: serde_json::Value = serde_json::from_slice(&text).ok()?;
    let by_deburr = m["written_by"]
        .as_str()
        .is_some_and(|w| w.starts_with("deburr"));
    if !by_deburr {
        return None;
    }
    let mut out = BTreeMap::new();
    for f in m["files"].as_array()? {
        let (Some(name), Some(bytes)) = (f["name"].as_str(), f["bytes"].as_u64()) else {
            continue;
        };
        let sha = f["sha256"].as_str().map(str::to_string);
        out.insert(name.to_string(), (bytes, sha));
    }
    Some(out)
}

/// Whether entry `name` of `dir` is a file the manifest lists as it is now.
fn is_ours(dir: &Path, name: &str, manifest: &BTreeMap<String, (u64, Option<String>)>) -> bool {
    let p = dir.join(name);
    let Some((bytes, sha)) = manifest.get(name) else {
        return false;
    };
    let Ok(meta) = std::fs::symlink_metadata(&p) else {
        return false;
    };
    if !meta.is_file() || meta.len() != *bytes {
        return false;
    }
    match sha {
        // Written before the manifest held hashes: the size decides.
        None => true,
        Some(s) => sha256_file(&p).is_ok_and(|(_, h)| &h == s),
    }
}

/// Checks the folder `dir` (given as the user typed it) for a run, before
/// any work: resolved, not the folder the process is in, not a file, not
/// read-only; its entries sorted into deburr's and the
/// user's, the user's refused where deburr would overwrite them.
pub fn check(dir: &Path) -> Result<Checked> {
    let given = dir.display().to_string();
    let real = resolve(dir)?;
    let refuse_cwd = || -> Result<()> {
        if let Ok(cwd) = std::env::current_dir().and_then(|c| c.canonicalize()) {
            if cwd.starts_with(&real) {
                return Err(Error::invalid(format!(
                    "output folder {given} is the folder this runs in (or holds it): a run replaces its output folder as a whole; give a folder inside it, e.g. --out {}",
                    Path::new(&given).join("plan").display()
                )));
            }
        }
        Ok(())
    };
    let meta = match std::fs::metadata(&real) {
        Ok(m) => m,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            refuse_cwd()?;
            return Ok(Checked {
                real,
                exists: false,
                keep: Vec::new(),
                in_place: false,
            });
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotADirectory => {
            return Err(Error::invalid(format!(
                "output folder {given}: a part of the path is a file, not a folder"
            )))
        }
        Err(e) => return Err(Error::io(&real, e)),
    };
    if !meta.is_dir() {
        return Err(Error::invalid(format!(
            "output folder {given} exists and is not a folder"
        )));
    }
    refuse_read_only(&given, &meta)?;
    // A mount point is written in place, so it may hold the process.
    let in_place = is_mount_point(&real);
    if !in_place {
        refuse_cwd()?;
    }
    let manifest = listed(&real);
    let has_manifest = manifest.is_some();
    let manifest = manifest.unwrap_or_default();
    let rd = std::fs::read_dir(&real).map_err(|e| Error::io(&real, e))?;
    let mut names: Vec<String> = rd
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    let (mut keep, mut clash) = (Vec::new(), Vec::new());
    for n in names {
        let ours = if n == MANIFEST {
            has_manifest
        } else {
            is_ours(&real, &n, &manifest)
        };
        if ours || (in_place && is_working_name(&n)) {
            continue;
        }
        if is_deburr_name(&n) {
            clash.push(n);
        } else {
            keep.push(n);
        }
    }
    if !clash.is_empty() {
        let shown: Vec<&str> = clash.iter().take(5).map(|s| s.as_str()).collect();
        return Err(Error::invalid(format!(
            "output folder {given} holds {}{} that deburr did not write (not in its {MANIFEST}, or changed since): a run would overwrite {}; move {} away or give another folder",
            shown.join(", "),
            if clash.len() > 5 { ", ..." } else { "" },
            if clash.len() == 1 { "it" } else { "them" },
            if clash.len() == 1 { "it" } else { "them" },
        )));
    }
    Ok(Checked {
        real,
        exists: true,
        keep,
        in_place,
    })
}

/// A read-only folder is refused: the run would replace a folder its owner
/// protected. (A read-only file system fails the write probe.)
#[cfg(unix)]
fn refuse_read_only(given: &str, meta: &std::fs::Metadata) -> Result<()> {
    use std::os::unix::fs::PermissionsExt;
    let mode = meta.permissions().mode();
    if mode & 0o200 == 0 {
        return Err(Error::invalid(format!(
            "output folder {given} is read-only (mode {:o}): nothing was replaced; make it writable (chmod u+w) or give another folder",
            mode & 0o7777
        )));
    }
    Ok(())
}

#[cfg(not(unix))]
fn refuse_read_only(given: &str, meta: &std::fs::Metadata) -> Result<()> {
    if meta.permissions().readonly() {
        return Err(Error::invalid(format!(
            "output folder {given} is read-only: nothing was replaced"
        )));
    }
    Ok(())
}
