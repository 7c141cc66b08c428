//! Scans too large to hold whole: a binary PLY of more than
//! [`STREAM_ABOVE_POINTS`] vertices is read in chunks of a million records
//! straight into a voxel grid of [`STREAM_VOXEL_MM`] (each cell keeps the
//! centroid of its points, their mean normal and the first point's view),
//! so memory follows the part's surface, not the point count. The voxel is
//! well under any voxel the prep stage uses (default 1 mm), so what the
//! planner sees is what it would have made of the whole file. More than
//! [`MAX_CELLS`] cells (a scan of far more than a part) is refused with
//! the estimate.

use super::load::{regular_file_len, Loaded};
use super::ply::vertex_layout;
use super::{guess_units, Format, Units};
use crate::planner::core::error::{Error, Location, Result};
use crate::planner::core::progress::{Progress, Stage};
use crate::planner::geometry::cloud::PointCloud;
use crate::planner::geometry::math::{Aabb, Point3, Vec3};
use std::collections::HashMap;
use std::io::{Read, Seek, SeekFrom};
use std::path::Path;

/// Binary PLY scans with more vertices than this are streamed.
pub const STREAM_ABOVE_POINTS: u64 = 10_000_000;
/// The voxel a streamed scan is averaged into, mm.
pub const STREAM_VOXEL_MM: f64 = 0.2;
/// At most this many cells (about 100 bytes each, 3 GB).
pub const MAX_CELLS: usize = 30_000_000;
const CHUNK_POINTS: usize = 1 << 20;
const HEAD_BYTES: usize = 1 << 20;

#[derive(Clone, Copy)]
struct Cell {
    sum: [f64; 3],
    normal: [f32; 3],
    count: u32,
    view: u32,
}

/// A scan read in chunks into the voxel grid when it is a binary PLY of
/// more than `above` vertices; `None` when it is not (read it whole).
/// Units as [`super::load_cloud`] takes them (a guess from the first
/// chunk for `Auto`). Cancelled through `progress`.
pub fn load_cloud_streamed(
    path: &Path,
    units: Units,
    above: u64,
    progress: &Progress,
) -> Result<Option<Loaded<PointCloud>>> {
    let len = regular_file_len(path)?;
    let f = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    stream_cloud_from(path, f, len, units, above, progress)
}

/// [`load_cloud_streamed`] on a reader of `len` bytes (a file, or bytes in
/// memory for the fuzzers); `path` names it in errors.
pub fn stream_cloud_from<R: Read + Seek>(
    path: &Path,
    mut f: R,
    len: u64,
    units: Units,
    above: u64,
    progress: &Progress,
) -> Result<Option<Loaded<PointCloud>>> {
    let mut head = vec![0u8; HEAD_BYTES.min(len as usize)];
    f.read_exact(&mut head).map_err(|e| Error::io(path, e))?;
    if super::sniff(&head) != Some(Format::Ply) {
        return Ok(None);
    }
    let layout = match vertex_layout(path, &head) {
        Ok(Some(l)) if l.count > above => l,
        Ok(_) => return Ok(None),
        // A header longer than the head (absurd but legal): read it whole.
        Err(_) if head.len() == HEAD_BYTES => return Ok(None),
        Err(e) => return Err(e),
    };
    // Saturating: a header's count times its record can pass u64.
    let need = layout
        .count
        .saturating_mul(layout.record as u64)
        .saturating_add(layout.body);
    if len < need {
        return Err(Error::parse(
            path,
            Location::Byte(len),
            format!(
                "header says {} vertices of {} bytes (to byte {need}) but the file ends at byte {len}: truncated",
                layout.count, layout.record
            ),
        ));
    }
    f.seek(SeekFrom::Start(layout.body))
        .map_err(|e| Error::io(path, e))?;
    let mut reader = std::io::BufReader::with_capacity(1 << 22, f);
    let mut buf = vec![0u8; CHUNK_POINTS.min(layout.count as usize) * layout.record];
    let mut cells: HashMap<[i64; 3], Cell> = HashMap::new();
    let (mut scale, mut units_out, mut note) = (units.to_mm(), units, String::new());
    let mut done = 0u64;
    let v = STREAM_VOXEL_MM;
    while done < layout.count {
        progress.check()?;
        let n = ((layout.count - done) as usize).min(CHUNK_POINTS);
        let bytes = &mut buf[..n * layout.record];
        reader.read_exact(bytes).map_err(|e| Error::io(path, e))?;
        let recs: Vec<_> = bytes
            .chunks_exact(layout.record)
            .map(|r| layout.decode(r))
            .collect();
        if scale.is_none() {
            // Auto: the unit of the first chunk's box.
            let pts: Vec<Point3> = recs
                .iter()
                .map(|r| Point3::new(r.0[0], r.0[1], r.0[2]))
                .collect();
            let b = Aabb::from_points(&pts);
            let (u, n) = guess_units(b.as_ref());
            (units_out, note, scale) = (u, format!("{n} (from the first chunk)"), u.to_mm());
        }
        let s = scale.unwrap_or(1.0);
        for (k, (p, nrm, view)) in recs.iter().enumerate() {
            let q = [p[0] * s, p[1] * s, p[2] * s];
            if !q.iter().all(|c| c.is_finite()) {
                let i = done + k as u64;
                return Err(Error::parse(
                    path,
                    Location::Byte(layout.body + i * layout.record as u64),
                    format!(
                        "point {i} has a non-finite coordinate in mm ({}, {}, {})",
                        q[0], q[1], q[2]
                    ),
                ));
            }
            let key = q.map(|c| (c / v).floor() as i64);
            let c = cells.entry(key).or_insert(Cell {
                sum: [0.0; 3],
                normal: [0.0; 3],
                count: 0,
                view: view.unwrap_or(0),
            });
            for (s, x) in c.sum.iter_mut().zip(q) {
                *s += x;
            }
            if let Some(nn) = nrm {
                for (s, x) in c.normal.iter_mut().zip(nn) {
                    *s += *x as f32;
                }
            }
            c.count += 1;
        }
        if cells.len() > MAX_CELLS {
            return Err(Error::invalid(format!(
                "scan {}: after {} of {} points its {STREAM_VOXEL_MM} mm cells already number {}, over {MAX_CELLS} (about {:.1} GB): the scan covers far more than a part; crop it to the part and its fixture",
                path.display(),
                done + n as u64,
                layout.count,
                cells.len(),
                cells.len() as f64 * 100.0 / 1e9
            )));
        }
        done += n as u64;
        progress.report(
            Stage::Inputs,
            0.1 + 0.8 * done as f64 / layout.count as f64,
            &format!(
                "streaming {} into {STREAM_VOXEL_MM} mm cells: {done} of {} points",
                path.display(),
                layout.count
            ),
        );
    }
    // Cells in key order: the cloud is the same on every run.
    let mut keys: Vec<[i64; 3]> = cells.keys().copied().collect();
    keys.sort_unstable();
    let mut cloud = PointCloud::default();
    let has_n = layout.has_normals();
    let mut normals = Vec::with_capacity(if has_n { keys.len() } else { 0 });
    let mut views = Vec::with_capacity(keys.len());
    for k in &keys {
        let c = &cells[k];
        let m = c.count as f64;
        cloud
            .points
            .push(Point3::new(c.sum[0] / m, c.sum[1] / m, c.sum[2] / m));
        if has_n {
            let n = Vec3::new(c.normal[0] as f64, c.normal[1] as f64, c.normal[2] as f64);
            normals.push(n.try_normalize(0.0).unwrap_or_else(Vec3::zeros));
        }
        views.push(c.view);
    }
    cloud.normals = has_n.then_some(normals);
    cloud.views = Some(views);
    let s = scale.unwrap_or(1.0);
    cloud.viewpoints = layout
        .viewpoints
        .iter()
        .map(|(i, p)| (*i, Point3::from(p.coords * s)))
        .collect();
    if note.is_empty() {
        note = format!("{units_out} as given");
    }
    let cells_n = cloud.len();
    Ok(Some(Loaded {
        data: cloud,
        path: path.to_path_buf(),
        format: Format::Ply,
        units: units_out,
        units_note: note,
        notes: vec![format!(
            "streamed: {} points read in chunks of {CHUNK_POINTS} into {cells_n} cells of {STREAM_VOXEL_MM} mm (the scan is their centroids)",
            layout.count
        )],
    }))
}
