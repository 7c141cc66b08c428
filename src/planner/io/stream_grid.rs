//! The voxel grid a streamed scan is read into, and what it holds in
//! memory. The cells live in [`SHARDS`] hash maps (by a hash of the cell),
//! so a map that grows (its old and new tables held at once for a moment)
//! is one shard, not the whole grid. What the grid holds is counted from
//! the tables' real sizes (buckets, control bytes) and the reader's
//! buffers, checked before every new cell, and the read stops with the
//! figure before the next step (a shard's growth, or the cloud made at the
//! end) would pass the budget.

use super::file::Loaded;
use super::{guess_units, Format, Units};
use crate::planner::core::error::{Error, Location, Result};
use crate::planner::core::progress::Progress;
use crate::planner::geometry::cloud::PointCloud;
use crate::planner::geometry::math::{Aabb, Point3, Vec3};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// The voxel a streamed scan is averaged into, mm.
pub const STREAM_VOXEL_MM: f64 = 0.2;
/// What the streamed reader may hold, bytes.
pub const MEMORY_BUDGET_BYTES: u64 = 3_000_000_000;
/// The grid's hash maps.
const SHARDS: usize = 64;
/// Records decoded at a time, with a look at the cancel flag before each
/// run (Ctrl-C acts within a fraction of a second).
pub(super) const DECODE_RUN: usize = 1 << 16;

/// One record: its point, its normal and its view where the file has them.
pub(super) type Record = ([f64; 3], Option<[f64; 3]>, Option<u32>);

#[derive(Clone, Copy)]
struct Cell {
    sum: [f64; 3],
    normal: [f32; 3],
    count: u32,
    view: u32,
}

type Entry = ([i64; 3], Cell);

/// Bytes a hash-map table holds for `capacity` entries (its buckets and
/// their control bytes, as the standard library lays them out).
fn table_bytes(capacity: usize) -> u64 {
    if capacity == 0 {
        return 0;
    }
    let buckets = if capacity < 7 {
        (capacity + 1).next_power_of_two()
    } else {
        (capacity / 7 * 8).next_power_of_two()
    };
    (buckets * (std::mem::size_of::<Entry>() + 1) + 16) as u64
}

/// Bytes the cloud made at the end takes per cell beside the sorted
/// cells: a point, a normal and a view.
const CLOUD_PER_CELL: u64 = (2 * std::mem::size_of::<Point3>() + 4) as u64;

/// `b` bytes in MB or GB.
fn bytes(b: u64) -> String {
    if b < 1_000_000_000 {
        format!("{:.0} MB", b as f64 / 1e6)
    } else {
        format!("{:.2} GB", b as f64 / 1e9)
    }
}

fn shard_of(k: &[i64; 3]) -> usize {
    let h = (k[0] as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (k[1] as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F)
        ^ (k[2] as u64).wrapping_mul(0x1656_67B1_9E37_79F9);
    (h >> 58) as usize % SHARDS
}

/// The voxel grid being filled, and the unit (guessed from the first chunk
/// for `Auto`).
pub(super) struct Grid {
    shards: Vec<HashMap<[i64; 3], Cell>>,
    len: usize,
    keep_cells: bool,
    scale: Option<f64>,
    pub units: Units,
    note: String,
    pub dropped: u64,
    /// The box of the points in mm.
    pub lo: [f64; 3],
    pub hi: [f64; 3],
    /// The tables' bytes now (kept up to date at each growth).
    tables: u64,
    /// The reader's buffers, bytes.
    buffers: u64,
    budget: u64,
}

impl Grid {
    pub fn new(units: Units, keep_cells: bool, buffers: u64, budget: u64) -> Grid {
        Grid {
            shards: (0..SHARDS).map(|_| HashMap::new()).collect(),
            len: 0,
            keep_cells,
            scale: units.to_mm(),
            units,
            note: String::new(),
            dropped: 0,
            lo: [f64::INFINITY; 3],
            hi: [f64::NEG_INFINITY; 3],
            tables: 0,
            buffers,
            budget,
        }
    }

    /// What the grid and the reader hold now, bytes.
    pub fn held(&self) -> u64 {
        self.tables + self.buffers
    }

    /// How the unit was chosen.
    pub fn note_or_given(&self) -> String {
        if self.note.is_empty() {
            format!("{} as given", self.units)
        } else {
            self.note.clone()
        }
    }

    /// The refusal when making cell `len + 1` would take the grid past its
    /// budget: a shard about to grow (its old and new tables at once), or
    /// the cloud made at the end.
    fn over_budget(&self, shard: usize, path: &Path, at: (u64, u64)) -> Result<()> {
        let s = &self.shards[shard];
        let growth = if s.len() == s.capacity() {
            table_bytes((s.capacity() * 2).max(3))
        } else {
            0
        };
        let end = (self.len as u64 + 1) * (std::mem::size_of::<Entry>() as u64 + CLOUD_PER_CELL);
        let next = (self.held() + growth).max(end + self.buffers);
        if next <= self.budget {
            return Ok(());
        }
        Err(Error::invalid(format!(
            "scan {}: after {} of {} points its {STREAM_VOXEL_MM} mm cells number {} and hold about {}; going on would need {}, over the reader's budget of {}: the scan covers far more than a part (or is sparse noise); crop it to the part and its fixture",
            path.display(),
            at.0,
            at.1,
            self.len,
            bytes(self.held()),
            bytes(next),
            bytes(self.budget),
        )))
    }

    /// For `Auto` units: the unit of the box of `points` (the first
    /// chunk's, in the file's unit).
    pub fn guess_units(&mut self, mut points: impl Iterator<Item = Point3>) {
        if self.scale.is_some() {
            return;
        }
        let Some(first) = points.next() else {
            return;
        };
        let mut b = Aabb {
            min: first,
            max: first,
        };
        points.for_each(|p| b.grow(&p));
        let (u, n) = guess_units(Some(&b));
        (self.units, self.note) = (u, format!("{n} (from the first chunk)"));
        self.scale = u.to_mm();
    }

    /// One run of decoded records (`None`: a no-return point), the first
    /// being record `done` of `count`, at byte `body + i * record`.
    pub fn add(
        &mut self,
        path: &Path,
        recs: &[Option<Record>],
        (body, record): (u64, usize),
        (done, count): (u64, u64),
        progress: &Progress,
    ) -> Result<()> {
        progress.check()?;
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
            if self.keep_cells {
                self.put(path, q, *nrm, *view, (done + k as u64, count))?;
            }
        }
        Ok(())
    }

    /// Point `q` (mm) into its cell.
    fn put(
        &mut self,
        path: &Path,
        q: [f64; 3],
        nrm: Option<[f64; 3]>,
        view: Option<u32>,
        at: (u64, u64),
    ) -> Result<()> {
        let key = q.map(|c| (c / STREAM_VOXEL_MM).floor() as i64);
        let si = shard_of(&key);
        if !self.shards[si].contains_key(&key) {
            self.over_budget(si, path, at)?;
            let before = self.shards[si].capacity();
            self.shards[si].insert(
                key,
                Cell {
                    sum: [0.0; 3],
                    normal: [0.0; 3],
                    count: 0,
                    view: view.unwrap_or(0),
                },
            );
            self.len += 1;
            let after = self.shards[si].capacity();
            if after != before {
                self.tables = self.tables + table_bytes(after) - table_bytes(before);
            }
        }
        let Some(c) = self.shards[si].get_mut(&key) else {
            return Ok(());
        };
        for (s, x) in c.sum.iter_mut().zip(q) {
            *s += x;
        }
        if let Some(nn) = nrm {
            for (s, x) in c.normal.iter_mut().zip(nn) {
                *s += x as f32;
            }
        }
        c.count += 1;
        Ok(())
    }

    /// The cloud of the cells' centroids, in key order (the same on every
    /// run). The shards are emptied one by one into the sorted list, so
    /// what is held stays near what the grid held.
    pub fn finish(
        mut self,
        path: &Path,
        format: Format,
        has_n: bool,
        viewpoints: Vec<(u32, Point3)>,
    ) -> Result<Loaded<PointCloud>> {
        let mut all: Vec<Entry> = Vec::with_capacity(self.len);
        for shard in std::mem::take(&mut self.shards) {
            all.extend(shard);
        }
        all.sort_unstable_by_key(|e| e.0);
        let mut cloud = PointCloud::default();
        cloud.points.reserve_exact(all.len());
        let mut normals = Vec::with_capacity(if has_n { all.len() } else { 0 });
        let mut views = Vec::with_capacity(all.len());
        for (_, c) in &all {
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
        drop(all);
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
        cloud.viewpoints = viewpoints
            .into_iter()
            .map(|(i, p)| (i, Point3::from(p.coords * s)))
            .collect();
        // The caller puts its own note first.
        let mut notes = Vec::new();
        if self.dropped > 0 {
            notes.push(format!("dropped {} invalid (NaN) points", self.dropped));
        }
        Ok(Loaded {
            data: cloud,
            path: PathBuf::from(path),
            format,
            units: self.units,
            units_note: self.note_or_given(),
            notes,
        })
    }
}
