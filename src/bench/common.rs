//! What the benchmarks share: the row they print, the timing loop, pose errors.

use crate::planner::core::progress::Progress;
use crate::planner::geometry::math::{Iso3, Point3, Vec3};
use crate::planner::geometry::normals::{local_frames, Orientation};
use crate::planner::geometry::voxel::voxel_downsample;
use anyhow::{Context, Result};
use serde::Serialize;
use std::time::Instant;

#[derive(Debug, Clone, Serialize)]
pub struct Row {
    pub step: String,
    pub lib: String,
    pub input: String,
    pub n_in: usize,
    pub n_out: Option<usize>,
    pub median_s: f64,
    pub min_s: f64,
    pub max_s: f64,
    pub reps: usize,
    pub accuracy: Option<serde_json::Value>,
}

/// Median, fastest and slowest of `reps` timed calls.
#[derive(Debug, Clone, Copy)]
pub(super) struct Timing {
    pub median_s: f64,
    pub min_s: f64,
    pub max_s: f64,
    pub reps: usize,
}

/// One warm-up call, then `reps` timed calls: their timing and outputs.
pub(super) fn timed<T>(reps: usize, mut f: impl FnMut(usize) -> T) -> (Timing, Vec<T>) {
    let _ = f(usize::MAX); // warm-up
    let mut times = Vec::new();
    let mut outs = Vec::new();
    for k in 0..reps.max(1) {
        let t0 = Instant::now();
        outs.push(f(k));
        times.push(t0.elapsed().as_secs_f64());
    }
    let mut s = times.clone();
    s.sort_by(f64::total_cmp);
    let timing = Timing {
        median_s: s[s.len() / 2],
        min_s: s[0],
        max_s: s[s.len() - 1],
        reps,
    };
    (timing, outs)
}

impl Row {
    /// A row of deburr's own timing.
    pub(super) fn deburr(
        step: impl Into<String>,
        input: impl Into<String>,
        (n_in, n_out): (usize, Option<usize>),
        t: &Timing,
        accuracy: Option<serde_json::Value>,
    ) -> Row {
        Row {
            step: step.into(),
            lib: "deburr".into(),
            input: input.into(),
            n_in,
            n_out,
            median_s: t.median_s,
            min_s: t.min_s,
            max_s: t.max_s,
            reps: t.reps,
            accuracy,
        }
    }
}

/// The table's header, in peers.py's columns.
pub(super) fn print_header() {
    println!(
        "{:<34} {:<10} {:<22} {:>8} {:>8} {:>9} {:>2}  accuracy",
        "step", "lib", "input", "n_in", "n_out", "median_s", "n"
    );
}

/// `ground_truth.json` of make_data.py's folder.
pub(super) fn read_truth(data: &std::path::Path) -> Result<serde_json::Value> {
    let bytes = std::fs::read(data.join("ground_truth.json")).with_context(|| {
        format!(
            "reading {}/ground_truth.json (run ../shared/bench/make_data.py first)",
            data.display()
        )
    })?;
    serde_json::from_slice(&bytes).with_context(|| format!("{}/ground_truth.json", data.display()))
}

pub(super) fn print_row(r: &Row) {
    let acc = r
        .accuracy
        .as_ref()
        .map(|a| a.to_string())
        .unwrap_or_default();
    println!(
        "{:<34} {:<10} {:<22} {:>8} {:>8} {:>9.4} {:>2}  {}",
        r.step,
        r.lib,
        r.input,
        r.n_in,
        r.n_out.map(|n| n.to_string()).unwrap_or_default(),
        r.median_s,
        r.reps,
        acc
    );
}

/// Rotation (deg) and translation (mm) error of a scan -> model estimate,
/// as peers.py computes it: `E = T_est · T_scan_from_model`.
pub(super) fn pose_err(est: &Iso3, t_scan_from_model: &Iso3) -> (f64, f64) {
    let e = est * t_scan_from_model;
    (e.rotation.angle().to_degrees(), e.translation.vector.norm())
}

pub(super) fn rows4(v: &serde_json::Value) -> Result<[[f64; 4]; 4]> {
    let mut m = [[0.0; 4]; 4];
    for (i, row) in m.iter_mut().enumerate() {
        for (j, x) in row.iter_mut().enumerate() {
            *x = v[i][j].as_f64().context("ground_truth.json: bad 4x4")?;
        }
    }
    Ok(m)
}

/// A fresh folder under the temp dir (removed by the caller).
pub(super) fn tempfile_dir() -> Result<std::path::PathBuf> {
    let d = std::env::temp_dir().join(format!("deburr-bench-deform-{}", std::process::id()));
    std::fs::create_dir_all(&d).with_context(|| format!("creating {}", d.display()))?;
    Ok(d)
}

/// The default generated cover, run up to segmentation.
pub(super) fn segmented_cover() -> Result<(
    crate::planner::model::job::Job,
    std::sync::Arc<crate::planner::stages::inputs::Inputs>,
    std::sync::Arc<crate::planner::stages::segment::SegmentOutput>,
)> {
    let case = crate::planner::synth::generate(&Default::default(), &Progress::none())?;
    let dir = tempfile_dir()?;
    crate::planner::synth::write_case(&case, &dir, "cover")?;
    let job = crate::planner::model::job::Job::load(&dir.join("cover.deburr.toml"))?;
    let mut pl = crate::planner::pipeline::Pipeline::new();
    pl.run(
        &job,
        crate::planner::core::progress::Stage::Segment,
        &Progress::none(),
    );
    let _ = std::fs::remove_dir_all(&dir);
    let (Some(inputs), Some(seg)) = (pl.inputs(), pl.segment()) else {
        anyhow::bail!("the generated cover did not segment");
    };
    Ok((job, inputs.clone(), seg.clone()))
}

/// The non-burr scan at 0.75 mm voxels (about 50k points on the cover),
/// normals from 20 neighbours.
pub(super) fn dense_non_burr(
    seg: &crate::planner::stages::segment::SegmentOutput,
) -> Result<(Vec<Point3>, Vec<Vec3>)> {
    let ps = &seg.part;
    let burr: std::collections::HashSet<usize> = seg.burr_indices.iter().copied().collect();
    let keep: Vec<usize> = (0..ps.scan.len()).filter(|i| !burr.contains(i)).collect();
    let dense = voxel_downsample(&ps.scan.select(&keep), 0.75)?;
    let centre = dense.aabb().map_or_else(Point3::origin, |b| b.center());
    let dn = local_frames(&dense.points, 20, Orientation::AwayFrom(centre))?.normals;
    Ok(dense
        .points
        .iter()
        .zip(&dn)
        .filter(|(_, n)| n.norm_squared() > 0.0)
        .map(|(p, n)| (*p, *n))
        .unzip())
}
