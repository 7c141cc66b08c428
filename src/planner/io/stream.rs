//! Scans too large to hold whole: a binary PLY or binary PCD of more than
//! [`STREAM_ABOVE_POINTS`] points is read in chunks of a million records
//! straight into a voxel grid of [`STREAM_VOXEL_MM`] (each cell keeps the
//! centroid of its points, their mean normal and the first point's view),
//! so memory follows the part's surface, not the point count. The voxel is
//! well under any voxel the prep stage uses (default 1 mm), so what the
//! planner sees is what it would have made of the whole file. More than
//! [`MAX_CELLS`] cells (a scan of far more than a part) is refused with
//! the estimate. PCL's all-NaN "no return" points are dropped and counted,
//! as the whole PCD reader does. Ascii files and compressed PCD are read
//! whole.

use super::file::{regular_file_len, FileInfo, Loaded};
use super::pcd::{record_layout, RecordLayout};
use super::ply::{vertex_layout, VertexLayout};
use super::{guess_units, Format, Units};
use crate::planner::core::error::{Error, Location, Result};
use crate::planner::core::progress::{Progress, Stage};
use crate::planner::geometry::cloud::PointCloud;
use crate::planner::geometry::math::{Aabb, Point3, Vec3};
use std::collections::HashMap;
use std::io::{Read, Seek, SeekFrom};
use std::path::Path;

/// Binary PLY and PCD scans with more points than this are streamed.
pub const STREAM_ABOVE_POINTS: u64 = 10_000_000;
/// The voxel a streamed scan is averaged into, mm.
pub const STREAM_VOXEL_MM: f64 = 0.2;
/// At most this many cells (about 100 bytes each, 3 GB).
pub const MAX_CELLS: usize = 30_000_000;
const CHUNK_POINTS: usize = 1 << 20;
const HEAD_BYTES: usize = 1 << 20;

/// One record: its point, its normal and its view where the file has them.
type Record = ([f64; 3], Option<[f64; 3]>, Option<u32>);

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
    f: R,
    len: u64,
    units: Units,
    above: u64,
    progress: &Progress,
) -> Result<Option<Loaded<PointCloud>>> {
    match stream(path, f, len, units, above, true, progress)? {
        Some((grid, layout)) => grid.finish(path, &layout).map(Some),
        None => Ok(None),
    }
}

/// `deburr info` of a binary PLY or PCD of more than `above` points, read
/// in chunks (its box and counts, no cells kept: a 179M-point scan needed
/// 6.3 GB read whole); `None` for any other file.
pub fn info_streamed(path: &Path, units: Units, above: u64) -> Result<Option<FileInfo>> {
    let len = regular_file_len(path)?;
    let f = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let Some((g, layout)) = stream(path, f, len, units, above, false, &Progress::none())? else {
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
/// only where `keep_cells`); `None` where the file is not one to stream.
fn stream<R: Read + Seek>(
    path: &Path,
    mut f: R,
    len: u64,
    units: Units,
    above: u64,
    keep_cells: bool,
    progress: &Progress,
) -> Result<Option<(Grid, Layout)>> {
    let Some(layout) = open(path, &mut f, len, above)? else {
        return Ok(None);
    };
    let (count, body, record) = layout.shape();
    f.seek(SeekFrom::Start(body))
        .map_err(|e| Error::io(path, e))?;
    let mut reader = std::io::BufReader::with_capacity(1 << 22, f);
    let mut buf = vec![0u8; CHUNK_POINTS.min(count as usize) * record];
    let mut grid = Grid {
        cells: HashMap::new(),
        keep_cells,
        scale: units.to_mm(),
        units,
        note: String::new(),
        dropped: 0,
        lo: [f64::INFINITY; 3],
        hi: [f64::NEG_INFINITY; 3],
    };
    let mut done = 0u64;
    while done < count {
        progress.check()?;
        let n = ((count - done) as usize).min(CHUNK_POINTS);
        let bytes = &mut buf[..n * record];
        reader.read_exact(bytes).map_err(|e| Error::io(path, e))?;
        grid.add(path, &layout, bytes, done)?;
        done += n as u64;
        if grid.cells.len() > MAX_CELLS {
            return Err(Error::invalid(format!(
                "scan {}: after {done} of {count} points its {STREAM_VOXEL_MM} mm cells already number {}, over {MAX_CELLS} (about {:.1} GB): the scan covers far more than a part; crop it to the part and its fixture",
                path.display(),
                grid.cells.len(),
                grid.cells.len() as f64 * 100.0 / 1e9
            )));
        }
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

/// The voxel grid being filled, and the unit (guessed from the first chunk
/// for `Auto`).
struct Grid {
    cells: HashMap<[i64; 3], Cell>,
    keep_cells: bool,
    scale: Option<f64>,
    units: Units,
    note: String,
    dropped: u64,
    /// The box of the points in mm.
    lo: [f64; 3],
    hi: [f64; 3],
}

impl Grid {
    /// How the unit was chosen.
    fn note_or_given(&self) -> String {
        if self.note.is_empty() {
            format!("{} as given", self.units)
        } else {
            self.note.clone()
        }
    }

    /// One chunk of records, the first being record `done`.
    fn add(&mut self, path: &Path, layout: &Layout, bytes: &[u8], done: u64) -> Result<()> {
        let (_, body, record) = layout.shape();
        let recs: Vec<_> = bytes
            .chunks_exact(record)
            .map(|r| layout.decode(r))
            .collect();
        if self.scale.is_none() {
            // Auto: the unit of the first chunk's box.
            let pts: Vec<Point3> = recs
                .iter()
                .flatten()
                .map(|r| Point3::new(r.0[0], r.0[1], r.0[2]))
                .collect();
            let (u, n) = guess_units(Aabb::from_points(&pts).as_ref());
            (self.units, self.note) = (u, format!("{n} (from the first chunk)"));
            self.scale = u.to_mm();
        }
        let s = self.scale.unwrap_or(1.0);
        for (k, r) in recs.iter().enumerate() {
            let Some((p, nrm, view)) = r else {
                self.dropped += 1;
                continue;
            };
            let q = [p[0] * s, p[1] * s, p[2] * s];
            if !q.iter().all(|c| c.is_finite()) {
                let i = done + k as u64;
                return Err(Error::parse(
                    path,
                    Location::Byte(body + i * record as u64),
                    format!(
                        "point {i} has a non-finite coordinate in mm ({}, {}, {})",
                        q[0], q[1], q[2]
                    ),
                ));
            }
            for ((lo, hi), c) in self.lo.iter_mut().zip(&mut self.hi).zip(q) {
                *lo = lo.min(c);
                *hi = hi.max(c);
            }
            if !self.keep_cells {
                continue;
            }
            let key = q.map(|c| (c / STREAM_VOXEL_MM).floor() as i64);
            let c = self.cells.entry(key).or_insert(Cell {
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
        Ok(())
    }

    /// The cloud of the cells' centroids, in key order (the same on every
    /// run).
    fn finish(self, path: &Path, layout: &Layout) -> Result<Loaded<PointCloud>> {
        let mut keys: Vec<[i64; 3]> = self.cells.keys().copied().collect();
        keys.sort_unstable();
        let mut cloud = PointCloud::default();
        let has_n = layout.has_normals();
        let mut normals = Vec::with_capacity(if has_n { keys.len() } else { 0 });
        let mut views = Vec::with_capacity(keys.len());
        for k in &keys {
            let c = &self.cells[k];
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
        if cloud.is_empty() {
            return Err(Error::parse(
                path,
                Location::File,
                format!("file holds no points ({} no-return points)", self.dropped),
            ));
        }
        cloud.normals = has_n.then_some(normals);
        cloud.views = Some(views);
        let s = self.scale.unwrap_or(1.0);
        cloud.viewpoints = layout
            .viewpoints()
            .into_iter()
            .map(|(i, p)| (i, Point3::from(p.coords * s)))
            .collect();
        let note = self.note_or_given();
        let (count, _, _) = layout.shape();
        let mut notes = vec![format!(
            "streamed: {count} points read in chunks of {CHUNK_POINTS} into {} cells of {STREAM_VOXEL_MM} mm (the scan is their centroids)",
            cloud.len()
        )];
        if self.dropped > 0 {
            notes.push(format!("dropped {} invalid (NaN) points", self.dropped));
        }
        Ok(Loaded {
            data: cloud,
            path: path.to_path_buf(),
            format: layout.format(),
            units: self.units,
            units_note: note,
            notes,
        })
    }
}
