//! Scans too large to hold whole: a binary PLY or binary PCD of more than
//! [`STREAM_ABOVE_POINTS`] points is read in chunks of a million records
//! straight into a voxel grid of [`STREAM_VOXEL_MM`] (each cell keeps the
//! centroid of its points, their mean normal and the first point's view),
//! so memory follows the part's surface, not the point count. The voxel is
//! well under any voxel the prep stage uses (default 1 mm), so what the
//! planner sees is what it would have made of the whole file. A grid that
//! would pass [`MEMORY_BUDGET_BYTES`] (a scan of far more than a part) is
//! refused on the way, with what it holds ([`super::stream_grid`]). PCL's all-NaN "no return" points are dropped and counted,
//! as the whole PCD reader does. Ascii files and compressed PCD are read
//! whole.

use super::file::{regular_file_len, FileInfo, Loaded};
use super::pcd::{record_layout, RecordLayout};
use super::ply::{vertex_layout, VertexLayout};
use super::stream_grid::{Grid, Record, DECODE_RUN};
pub use super::stream_grid::{MEMORY_BUDGET_BYTES, STREAM_VOXEL_MM};
use super::{Format, Units};
use crate::planner::core::error::{Error, Location, Result};
use crate::planner::core::progress::{Progress, Stage};
use crate::planner::geometry::cloud::PointCloud;
use crate::planner::geometry::math::Point3;
use std::io::{Read, Seek, SeekFrom};
use std::path::Path;

/// Binary PLY and PCD scans with more points than this are streamed.
pub const STREAM_ABOVE_POINTS: u64 = 10_000_000;
const CHUNK_POINTS: usize = 1 << 20;
const HEAD_BYTES: usize = 1 << 20;
const READ_BUFFER: usize = 1 << 22;

/// The fixed-size records of a streamable file.
enum Layout {
    Ply(VertexLayout),
    Pcd(RecordLayout),
}

impl Layout {
    /// The header in `head` (the file's first bytes) read as `format`;
    /// `None` where the file is not a binary one of records.
    fn read(path: &Path, format: Format, head: &[u8]) -> Result<Option<Layout>> {
        Ok(match format {
            Format::Ply => vertex_layout(path, head)?.map(Layout::Ply),
            Format::Pcd => record_layout(path, head)?.map(Layout::Pcd),
            _ => None,
        })
    }

    /// Records, the first one's byte offset and each one's size.
    fn shape(&self) -> (u64, u64, usize) {
        match self {
            Layout::Ply(l) => (l.count, l.body, l.record),
            Layout::Pcd(l) => (l.count, l.body, l.record),
        }
    }

    fn format(&self) -> Format {
        match self {
            Layout::Ply(_) => Format::Ply,
            Layout::Pcd(_) => Format::Pcd,
        }
    }

    fn has_normals(&self) -> bool {
        match self {
            Layout::Ply(l) => l.has_normals(),
            Layout::Pcd(l) => l.has_normals(),
        }
    }

    /// A record's point, normal and view; `None` for a PCD "no return"
    /// point (x, y and z all NaN).
    fn decode(&self, r: &[u8]) -> Option<Record> {
        match self {
            Layout::Ply(l) => Some(l.decode(r)),
            Layout::Pcd(l) => {
                let (p, n) = l.decode(r);
                (!p.iter().all(|c| c.is_nan())).then_some((p, n, None))
            }
        }
    }

    fn viewpoints(&self) -> Vec<(u32, Point3)> {
        match self {
            Layout::Ply(l) => l.viewpoints.clone(),
            Layout::Pcd(l) => l.viewpoint.map(|p| (0, p)).into_iter().collect(),
        }
    }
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
    f: R,
    len: u64,
    units: Units,
    above: u64,
    progress: &Progress,
) -> Result<Option<Loaded<PointCloud>>> {
    stream_cloud_within(path, f, (len, above), units, MEMORY_BUDGET_BYTES, progress)
}

/// [`stream_cloud_from`] with a memory budget of `budget` bytes.
pub fn stream_cloud_within<R: Read + Seek>(
    path: &Path,
    f: R,
    (len, above): (u64, u64),
    units: Units,
    budget: u64,
    progress: &Progress,
) -> Result<Option<Loaded<PointCloud>>> {
    match stream(path, f, (len, above), units, Some(budget), progress)? {
        Some((grid, layout)) => {
            let (count, _, _) = layout.shape();
            let mut l = grid.finish(
                path,
                layout.format(),
                layout.has_normals(),
                layout.viewpoints(),
            )?;
            let streamed = format!(
                "streamed: {count} points read in chunks of {CHUNK_POINTS} into {} cells of {STREAM_VOXEL_MM} mm (the scan is their centroids)",
                l.data.len()
            );
            l.notes.insert(0, streamed);
            Ok(Some(l))
        }
        None => Ok(None),
    }
}

/// `deburr info` of a binary PLY or PCD of more than `above` points, read
/// in chunks (its box and counts, no cells kept: a 179M-point scan needed
/// 6.3 GB read whole); `None` for any other file.
pub fn info_streamed(path: &Path, units: Units, above: u64) -> Result<Option<FileInfo>> {
    let len = regular_file_len(path)?;
    let f = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let Some((g, layout)) = stream(path, f, (len, above), units, None, &Progress::none())? else {
        return Ok(None);
    };
    let (count, _, _) = layout.shape();
    let mut notes = vec![format!(
        "streamed: {count} records read in chunks of {CHUNK_POINTS} (too large to hold whole){}",
        if matches!(layout, Layout::Ply(_)) {
            "; any faces after the vertices are not counted"
        } else {
            ""
        }
    )];
    if g.dropped > 0 {
        notes.push(format!("dropped {} invalid (NaN) points", g.dropped));
    }
    let points = (count - g.dropped) as usize;
    let (lo, hi) = if points == 0 {
        ([0.0; 3], [0.0; 3])
    } else {
        (g.lo, g.hi)
    };
    Ok(Some(FileInfo {
        path: path.to_path_buf(),
        format: layout.format().name().into(),
        points,
        triangles: 0,
        has_normals: layout.has_normals(),
        has_colors: false,
        units: g.units.name().into(),
        units_note: g.note_or_given(),
        extent_mm: [hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]],
        min_mm: lo,
        max_mm: hi,
        area_mm2: None,
        notes,
    }))
}

/// Reads every record of a streamable file into a [`Grid`] (its cells
/// only where a memory `budget` is given); `None` where the file is not
/// one to stream.
fn stream<R: Read + Seek>(
    path: &Path,
    mut f: R,
    (len, above): (u64, u64),
    units: Units,
    budget: Option<u64>,
    progress: &Progress,
) -> Result<Option<(Grid, Layout)>> {
    let Some(layout) = open(path, &mut f, len, above)? else {
        return Ok(None);
    };
    let (count, body, record) = layout.shape();
    f.seek(SeekFrom::Start(body))
        .map_err(|e| Error::io(path, e))?;
    let mut reader = std::io::BufReader::with_capacity(READ_BUFFER, f);
    let chunk = CHUNK_POINTS.min(count as usize);
    let mut buf = vec![0u8; chunk * record];
    let run = DECODE_RUN.min(chunk);
    let mut recs: Vec<Option<Record>> = Vec::with_capacity(run);
    let buffers = (buf.len() + run * std::mem::size_of::<Option<Record>>() + READ_BUFFER) as u64;
    let mut grid = Grid::new(units, budget.is_some(), buffers, budget.unwrap_or(u64::MAX));
    let mut done = 0u64;
    while done < count {
        progress.check()?;
        let n = ((count - done) as usize).min(CHUNK_POINTS);
        let bytes = &mut buf[..n * record];
        reader.read_exact(bytes).map_err(|e| Error::io(path, e))?;
        if done == 0 {
            let pts = bytes.chunks_exact(record).filter_map(|r| layout.decode(r));
            grid.guess_units(pts.map(|r| Point3::new(r.0[0], r.0[1], r.0[2])));
        }
        for (i, part) in bytes.chunks(run * record).enumerate() {
            recs.clear();
            recs.extend(part.chunks_exact(record).map(|r| layout.decode(r)));
            let first = done + (i * run) as u64;
            grid.add(path, &recs, (body, record), (first, count), progress)?;
        }
        done += n as u64;
        progress.report(
            Stage::Inputs,
            0.1 + 0.8 * done as f64 / count as f64,
            &format!(
                "streaming {} into {STREAM_VOXEL_MM} mm cells: {done} of {count} points",
                path.display()
            ),
        );
    }
    Ok(Some((grid, layout)))
}

/// The layout of a file to stream, its size checked: `None` where the
/// file is not a binary PLY or PCD of more than `above` points.
fn open<R: Read>(path: &Path, f: &mut R, len: u64, above: u64) -> Result<Option<Layout>> {
    let mut head = vec![0u8; HEAD_BYTES.min(len as usize)];
    f.read_exact(&mut head).map_err(|e| Error::io(path, e))?;
    let Ok(format) = super::detect_format(path, &head[..head.len().min(64)]) else {
        return Ok(None);
    };
    let layout = match Layout::read(path, format, &head) {
        Ok(Some(l)) if l.shape().0 > above => l,
        Ok(_) => return Ok(None),
        // A header longer than the head (absurd but legal): read it whole.
        Err(_) if head.len() == HEAD_BYTES => return Ok(None),
        Err(e) => return Err(e),
    };
    let (count, body, record) = layout.shape();
    // Saturating: a header's count times its record can pass u64.
    let need = count.saturating_mul(record as u64).saturating_add(body);
    if len < need {
        return Err(Error::parse(
            path,
            Location::Byte(len),
            format!(
                "header says {count} points of {record} bytes (to byte {need}) but the file ends at byte {len}: truncated"
            ),
        ));
    }
    Ok(Some(layout))
}
