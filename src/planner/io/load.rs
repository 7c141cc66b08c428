//! Loading a mesh or a cloud from a file: read, parse, convert to mm.

use super::file::{regular_file_len, FileInfo, Loaded, Raw};
use super::{detect_format_noted, e57, guess_units, obj, pcd, ply, stl, xyz, Format, Units};
use crate::planner::core::error::{Error, Location, Result};
use crate::planner::geometry::cloud::PointCloud;
use crate::planner::geometry::mesh::TriMesh;
use std::path::Path;

fn read_bytes(path: &Path) -> Result<Vec<u8>> {
    regular_file_len(path)?;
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

/// A UTF-8 byte-order mark (text editors on Windows write one).
const BOM: &[u8] = b"\xEF\xBB\xBF";

/// The bytes to parse and the format: a byte-order mark before a text
/// file's content is skipped (a binary STL's free 80-byte header is left
/// alone), and the content's own header wins over the file's name.
fn content(path: &Path, bytes: &[u8]) -> Result<(usize, Format, Vec<String>)> {
    let mut notes = Vec::new();
    let bom = bytes.starts_with(BOM);
    let rest = if bom { &bytes[3..] } else { bytes };
    let (format, note) = detect_format_noted(path, &rest[..rest.len().min(64)])?;
    notes.extend(note);
    let text = match format {
        Format::Stl => rest.starts_with(b"solid"),
        Format::E57 => false,
        _ => true,
    };
    let skip = if bom && text {
        notes.push("a UTF-8 byte-order mark before the content was skipped".into());
        3
    } else {
        0
    };
    Ok((skip, format, notes))
}

fn load_raw(path: &Path, units: Units) -> Result<(Raw, Format, Units, String)> {
    raw_from_bytes(path, &read_bytes(path)?, units)
}

/// A file's bytes (already read from `path`, named in errors) parsed as
/// their content says, in mm: what every load does after reading.
fn raw_from_bytes(path: &Path, bytes: &[u8], units: Units) -> Result<(Raw, Format, Units, String)> {
    let (skip, format, notes) = content(path, bytes)?;
    let mut raw = parse_raw(path, &bytes[skip..], format)?;
    raw.notes.splice(0..0, notes);
    let (units, note) = match units.to_mm() {
        Some(_) => (units, format!("{units} as given")),
        None => guess_units(raw.cloud.aabb().as_ref()),
    };
    let s = units.to_mm().unwrap_or(1.0);
    if s != 1.0 {
        raw.cloud.scale(s);
        // A finite coordinate can overflow in mm (1e306 m).
        if let Some(i) = raw
            .cloud
            .points
            .iter()
            .position(|p| !p.iter().all(|c| c.is_finite()))
        {
            return Err(Error::parse(
                path,
                Location::File,
                format!(
                    "point {i} is not finite once converted from {units} to mm (x {s}): is the unit right?"
                ),
            ));
        }
    }
    Ok((raw, format, units, note))
}

/// Loads a point cloud. A mesh file loads as its vertices (scanners export
/// meshes too), with vertex normals from its faces when it has no normals.
pub fn load_cloud(path: &Path, units: Units) -> Result<Loaded<PointCloud>> {
    cloud_from_bytes(path, &read_bytes(path)?, units)
}

/// [`load_cloud`] on bytes already read from `path` (the fuzzers' way in).
pub fn cloud_from_bytes(path: &Path, bytes: &[u8], units: Units) -> Result<Loaded<PointCloud>> {
    let (mut raw, format, units, units_note) = raw_from_bytes(path, bytes, units)?;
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
    mesh_from_bytes(path, &read_bytes(path)?, units)
}

/// [`load_mesh`] on bytes already read from `path` (the fuzzers' way in).
pub fn mesh_from_bytes(path: &Path, bytes: &[u8], units: Units) -> Result<Loaded<TriMesh>> {
    let (raw, format, units, units_note) = raw_from_bytes(path, bytes, units)?;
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

/// What a file holds; a binary PLY or PCD scan of more than
/// [`super::STREAM_ABOVE_POINTS`] points is read in chunks, never whole.
pub fn info(path: &Path, units: Units) -> Result<FileInfo> {
    if let Some(i) = super::stream::info_streamed(path, units, super::STREAM_ABOVE_POINTS)? {
        return Ok(i);
    }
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
