//! A file's raw content ([`Raw`]), what it held and how it was read ([`Loaded`]), a one-file summary
//! ([`FileInfo`]), and the check that a path is a regular file before any
//! byte of it is read. The whole-file reader ([`super::load`]) and the
//! streamed one ([`super::stream`]) both build on these.

use super::{Format, Units};
use crate::planner::core::error::{Error, Location, Result};
use crate::planner::geometry::cloud::PointCloud;
use serde::Serialize;
use std::path::{Path, PathBuf};

/// Raw file content before unit conversion: a mesh's vertices or a cloud.
#[derive(Debug)]
pub struct Raw {
    pub cloud: PointCloud,
    pub triangles: Option<Vec<[u32; 3]>>,
    pub notes: Vec<String>,
}

/// What a file held, in the planner's mm, and how it was read.
#[derive(Debug, Clone)]
pub struct Loaded<T> {
    pub data: T,
    pub path: PathBuf,
    pub format: Format,
    /// The unit the file was read in (never `Auto`).
    pub units: Units,
    /// How the unit was chosen: given, or guessed and why.
    pub units_note: String,
    /// Anything else the user should know (dropped invalid points, ...).
    pub notes: Vec<String>,
}

/// A one-file summary for `deburr info`.
#[derive(Debug, Clone, Serialize)]
pub struct FileInfo {
    pub path: PathBuf,
    pub format: String,
    pub points: usize,
    pub triangles: usize,
    pub has_normals: bool,
    pub has_colors: bool,
    pub units: String,
    pub units_note: String,
    /// Bounding box extent in mm.
    pub extent_mm: [f64; 3],
    pub min_mm: [f64; 3],
    pub max_mm: [f64; 3],
    /// Surface area (mm²) for meshes.
    pub area_mm2: Option<f64>,
    pub notes: Vec<String>,
}

/// The length of a regular file, refusing anything else. A FIFO blocks
/// forever and a device (the zero device) never ends: only regular files
/// (through links) are read.
pub(crate) fn regular_file_len(path: &Path) -> Result<u64> {
    let meta = std::fs::metadata(path).map_err(|e| Error::io(path, e))?;
    if meta.is_dir() {
        return Err(Error::parse(
            path,
            Location::File,
            "is a folder, not a file",
        ));
    }
    if !meta.is_file() {
        return Err(Error::parse(
            path,
            Location::File,
            "is not a regular file (a FIFO, a device or a socket): give a mesh or point-cloud file",
        ));
    }
    if meta.len() == 0 {
        return Err(Error::parse(path, Location::File, "file is empty"));
    }
    Ok(meta.len())
}
