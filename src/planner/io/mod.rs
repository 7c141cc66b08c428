//! Readers and writers of meshes and point clouds, with unit handling.
//!
//! Every reader takes the whole file as bytes, checks every count against the
//! bytes that are really there before allocating, rejects non-finite
//! coordinates and out-of-range indices, and reports problems as
//! [`Error::Parse`] naming the file and the line or byte offset. Loads convert
//! to mm once, here ([`Units`]).

mod e57;
mod obj;
mod pcd;
mod ply;
mod stl;
mod write;
mod xyz;

pub use write::{
    write_atomic, write_cloud_csv, write_cloud_e57, write_cloud_ply, write_mesh_ply, write_mesh_stl,
};

use crate::planner::cloud::PointCloud;
use crate::planner::error::{Error, Location, Result};
use crate::planner::math::Aabb;
use crate::planner::mesh::TriMesh;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Length unit of a file's coordinates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Units {
    Mm,
    M,
    In,
    /// Guess from the bounding box (see [`guess_units`]).
    #[default]
    Auto,
}

impl Units {
    /// Factor from this unit to mm (`Auto` has none).
    pub fn to_mm(self) -> Option<f64> {
        match self {
            Units::Mm => Some(1.0),
            Units::M => Some(1000.0),
            Units::In => Some(25.4),
            Units::Auto => None,
        }
    }
    pub fn name(self) -> &'static str {
        match self {
            Units::Mm => "mm",
            Units::M => "m",
            Units::In => "in",
            Units::Auto => "auto",
        }
    }
}

impl std::str::FromStr for Units {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s.to_ascii_lowercase().as_str() {
            "mm" => Ok(Units::Mm),
            "m" => Ok(Units::M),
            "in" | "inch" => Ok(Units::In),
            "auto" => Ok(Units::Auto),
            _ => Err(format!("unknown units `{s}` (use mm, m, in or auto)")),
        }
    }
}

impl std::fmt::Display for Units {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Guesses a file's unit from the largest extent of its bounding box, for
/// parts of the size a deburring cell handles (about 25 mm to 1 m): below 1
/// it is metres, below 40 inches, otherwise mm. Returns the unit and
/// the reason, to be shown to the user.
pub fn guess_units(bbox: Option<&Aabb>) -> (Units, String) {
    let Some(b) = bbox else {
        return (Units::Mm, "no points: assumed mm".into());
    };
    let e = b.extent();
    let l = e.x.max(e.y).max(e.z);
    if l < 2.0 {
        (
            Units::M,
            format!("largest extent {l:.4} < 2: guessed metres"),
        )
    } else if l < 40.0 {
        (
            Units::In,
            format!("largest extent {l:.3} in [2, 40): guessed inches"),
        )
    } else {
        (
            Units::Mm,
            format!("largest extent {l:.1} >= 40: guessed mm"),
        )
    }
}

/// File formats deburr reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    Ply,
    Stl,
    Obj,
    Pcd,
    /// Text: XYZ, CSV, ASC, TXT (x y z [nx ny nz]).
    Xyz,
    E57,
}

impl Format {
    pub fn name(self) -> &'static str {
        match self {
            Format::Ply => "PLY",
            Format::Stl => "STL",
            Format::Obj => "OBJ",
            Format::Pcd => "PCD",
            Format::Xyz => "XYZ/CSV text",
            Format::E57 => "E57",
        }
    }
    /// Whether the format carries triangles.
    pub fn is_mesh_format(self) -> bool {
        matches!(self, Format::Ply | Format::Stl | Format::Obj)
    }
}

/// Picks the format from the extension, else from the first bytes.
pub fn detect_format(path: &Path, head: &[u8]) -> Result<Format> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase())
        .unwrap_or_default();
    let by_ext = match ext.as_str() {
        "ply" => Some(Format::Ply),
        "stl" => Some(Format::Stl),
        "obj" => Some(Format::Obj),
        "pcd" => Some(Format::Pcd),
        "xyz" | "csv" | "asc" | "txt" | "pts" => Some(Format::Xyz),
        "e57" => Some(Format::E57),
        _ => None,
    };
    if let Some(f) = by_ext {
        return Ok(f);
    }
    if head.starts_with(b"ply") {
        Ok(Format::Ply)
    } else if head.starts_with(b"ASTM-E57") {
        Ok(Format::E57)
    } else if head.starts_with(b"# .PCD") || head.starts_with(b"VERSION") {
        Ok(Format::Pcd)
    } else if head.starts_with(b"solid") {
        Ok(Format::Stl)
    } else {
        Err(Error::UnknownFormat {
            path: path.to_path_buf(),
            msg: format!(
                "extension `{ext}` is not one of ply, stl, obj, pcd, xyz, csv, asc, txt, e57"
            ),
        })
    }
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

/// Raw file content before unit conversion: a mesh's vertices or a cloud.
#[derive(Debug)]
pub struct Raw {
    pub cloud: PointCloud,
    pub triangles: Option<Vec<[u32; 3]>>,
    pub notes: Vec<String>,
}

fn read_bytes(path: &Path) -> Result<Vec<u8>> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    if bytes.is_empty() {
        return Err(Error::parse(path, Location::File, "file is empty"));
    }
    Ok(bytes)
}

/// Parses bytes already read from `path` (named in errors) in the given
/// format, in the file's own units.
pub fn parse_raw(path: &Path, bytes: &[u8], format: Format) -> Result<Raw> {
    let raw = match format {
        Format::Ply => ply::read(path, bytes)?,
        Format::Stl => stl::read(path, bytes)?,
        Format::Obj => obj::read(path, bytes)?,
        Format::Pcd => pcd::read(path, bytes)?,
        Format::Xyz => xyz::read(path, bytes)?,
        Format::E57 => e57::read(path, bytes)?,
    };
    if raw.cloud.is_empty() {
        return Err(Error::parse(path, Location::File, "file holds no points"));
    }
    Ok(raw)
}

fn load_raw(path: &Path, units: Units) -> Result<(Raw, Format, Units, String)> {
    let bytes = read_bytes(path)?;
    let format = detect_format(path, &bytes[..bytes.len().min(64)])?;
    let mut raw = parse_raw(path, &bytes, format)?;
    let (units, note) = match units.to_mm() {
        Some(_) => (units, format!("{units} as given")),
        None => guess_units(raw.cloud.aabb().as_ref()),
    };
    let s = units.to_mm().unwrap_or(1.0);
    if s != 1.0 {
        raw.cloud.scale(s);
    }
    Ok((raw, format, units, note))
}

/// Loads a point cloud. A mesh file loads as its vertices (scanners export
/// meshes too), with vertex normals from its faces when it has no normals.
pub fn load_cloud(path: &Path, units: Units) -> Result<Loaded<PointCloud>> {
    let (mut raw, format, units, units_note) = load_raw(path, units)?;
    if let Some(tris) = raw.triangles.take() {
        if raw.cloud.normals.is_none() && !tris.is_empty() {
            let mesh = TriMesh::new(raw.cloud.points.clone(), tris);
            raw.cloud.normals = Some(mesh.vertex_normals());
        }
        raw.notes
            .push("mesh file: loaded its vertices as the cloud".into());
    }
    Ok(Loaded {
        data: raw.cloud,
        path: path.to_path_buf(),
        format,
        units,
        units_note,
        notes: raw.notes,
    })
}

/// Loads a triangle mesh (PLY with faces, STL, OBJ).
pub fn load_mesh(path: &Path, units: Units) -> Result<Loaded<TriMesh>> {
    let (raw, format, units, units_note) = load_raw(path, units)?;
    let Some(triangles) = raw.triangles.filter(|t| !t.is_empty()) else {
        return Err(Error::parse(
            path,
            Location::File,
            format!("{} file has no faces: a mesh is needed here", format.name()),
        ));
    };
    let mesh = TriMesh::new(raw.cloud.points, triangles);
    mesh.validate()
        .map_err(|e| Error::parse(path, Location::File, e.to_string()))?;
    Ok(Loaded {
        data: mesh,
        path: path.to_path_buf(),
        format,
        units,
        units_note,
        notes: raw.notes,
    })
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

pub fn info(path: &Path, units: Units) -> Result<FileInfo> {
    let (raw, format, units, units_note) = load_raw(path, units)?;
    let b = raw.cloud.aabb();
    let (min, max) = b.map_or(([0.0; 3], [0.0; 3]), |b| {
        ([b.min.x, b.min.y, b.min.z], [b.max.x, b.max.y, b.max.z])
    });
    let tris = raw.triangles.as_ref().map_or(0, Vec::len);
    let area = raw
        .triangles
        .as_ref()
        .filter(|t| !t.is_empty())
        .map(|t| TriMesh::new(raw.cloud.points.clone(), t.clone()).area());
    Ok(FileInfo {
        path: path.to_path_buf(),
        format: format.name().into(),
        points: raw.cloud.len(),
        triangles: tris,
        has_normals: raw.cloud.normals.is_some(),
        has_colors: raw.cloud.colors.is_some(),
        units: units.name().into(),
        units_note,
        extent_mm: [max[0] - min[0], max[1] - min[1], max[2] - min[2]],
        min_mm: min,
        max_mm: max,
        area_mm2: area,
        notes: raw.notes,
    })
}

/// Reader for binary data with bounds checks that report byte offsets.
pub(crate) struct Bin<'a> {
    pub path: &'a Path,
    pub buf: &'a [u8],
    pub pos: usize,
}

impl<'a> Bin<'a> {
    pub fn new(path: &'a Path, buf: &'a [u8], pos: usize) -> Self {
        Bin { path, buf, pos }
    }
    pub fn remaining(&self) -> usize {
        self.buf.len().saturating_sub(self.pos)
    }
    pub fn err(&self, msg: impl Into<String>) -> Error {
        Error::parse(self.path, Location::Byte(self.pos as u64), msg)
    }
    pub fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8]> {
        if self.remaining() < n {
            return Err(self.err(format!(
                "file ends early: {what} needs {n} bytes, {} left",
                self.remaining()
            )));
        }
        let s = &self.buf[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }
    pub fn array<const N: usize>(&mut self, what: &str) -> Result<[u8; N]> {
        let s = self.take(N, what)?;
        let mut a = [0u8; N];
        a.copy_from_slice(s);
        Ok(a)
    }
}

/// Refuses a count from a header that cannot fit in the bytes that follow,
/// so no reader allocates from an inflated count.
pub(crate) fn check_count(
    path: &Path,
    at: Location,
    what: &str,
    count: u64,
    min_bytes_each: u64,
    available: u64,
) -> Result<usize> {
    let need = count.saturating_mul(min_bytes_each.max(1));
    if need > available {
        return Err(Error::parse(
            path,
            at,
            format!(
                "header says {count} {what} (at least {need} bytes) but only {available} bytes follow: file is truncated or the count is wrong"
            ),
        ));
    }
    usize::try_from(count)
        .map_err(|_| Error::parse(path, at, format!("{what} count {count} too large")))
}

/// Rejects a non-finite coordinate of point `index`.
pub(crate) fn check_finite(path: &Path, at: Location, index: usize, v: [f64; 3]) -> Result<()> {
    if v.iter().all(|c| c.is_finite()) {
        Ok(())
    } else {
        Err(Error::parse(
            path,
            at,
            format!(
                "point {index} has a non-finite coordinate ({}, {}, {})",
                v[0], v[1], v[2]
            ),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planner::math::Point3;

    #[test]
    fn unit_guess_by_extent() {
        let b = |l: f64| Aabb {
            min: Point3::origin(),
            max: Point3::new(l, l / 2.0, l / 4.0),
        };
        assert_eq!(guess_units(Some(&b(0.155))).0, Units::M);
        assert_eq!(guess_units(Some(&b(5.0))).0, Units::In);
        assert_eq!(guess_units(Some(&b(150.0))).0, Units::Mm);
        assert_eq!("IN".parse::<Units>().unwrap(), Units::In);
        assert!("furlong".parse::<Units>().is_err());
    }

    #[test]
    fn format_by_extension_and_magic() {
        assert_eq!(detect_format(Path::new("a.STL"), b"").unwrap(), Format::Stl);
        assert_eq!(
            detect_format(Path::new("a.bin"), b"ply\n").unwrap(),
            Format::Ply
        );
        let e = detect_format(Path::new("a.docx"), b"PK")
            .unwrap_err()
            .to_string();
        assert!(e.contains("a.docx") && e.contains("unknown"), "{e}");
    }
}
