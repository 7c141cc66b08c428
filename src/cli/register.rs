//! `deburr register`: one cloud registered onto another.

use crate::planner::core::progress::Progress;
use crate::planner::io::{self, Units};
use anyhow::{Context, Result};
use std::path::Path;

/// Parses 16 numbers (a row-major 4x4, any separators, JSON arrays too).
fn read_matrix(path: &Path) -> Result<[[f64; 4]; 4]> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let nums: Vec<f64> = text
        .split(|c: char| {
            !(c.is_ascii_digit() || c == '.' || c == '-' || c == '+' || c == 'e' || c == 'E')
        })
        .filter(|t| !t.is_empty())
        .map(|t| {
            t.parse::<f64>()
                .with_context(|| format!("{}: `{t}` is not a number", path.display()))
        })
        .collect::<Result<_>>()?;
    if nums.len() != 16 {
        anyhow::bail!(
            "{}: expected 16 numbers (a 4x4), found {}",
            path.display(),
            nums.len()
        );
    }
    let mut m = [[0.0; 4]; 4];
    for (i, v) in nums.iter().enumerate() {
        m[i / 4][i % 4] = *v;
    }
    Ok(m)
}

use crate::planner::algorithms::global::principal_alignments;
use crate::planner::algorithms::localise::candidates;
use crate::planner::algorithms::prepared::{mesh_reference, prepare, Prepared};
use crate::planner::algorithms::registration::{
    self as reg, Kernel, LocalParams, RegistrationResult, Source, Target,
};
use crate::planner::geometry::math::{iso_from_rows, iso_to_rows, Iso3};
use crate::planner::geometry::normals::Orientation;
use crate::planner::geometry::spatial::{sampling, KdTree};
use crate::planner::model::params::Cost;
use crate::planner::{Point3, PointCloud};

/// A cloud voxelised with normals and covariances, oriented away from its
/// box's centre.
fn prepare_cloud(c: &PointCloud, voxel_mm: f64) -> Result<Prepared> {
    let centre = c.aabb().map(|b| b.center()).unwrap_or_else(Point3::origin);
    Ok(prepare(
        c,
        voxel_mm,
        20,
        2.0,
        20,
        Orientation::AwayFrom(centre),
    )?)
}

/// The target file: a mesh when it reads as one, else a cloud.
enum TargetFile {
    Mesh(crate::planner::TriMesh),
    Cloud(PointCloud),
}

fn load_target(target: &Path, units: Units) -> Result<TargetFile> {
    match io::load_mesh(target, units) {
        Ok(m) => Ok(TargetFile::Mesh(m.data)),
        Err(_) => Ok(TargetFile::Cloud(io::load_cloud(target, units)?.data)),
    }
}

/// The target prepared: a mesh sampled at half the voxel, a cloud like the
/// source.
fn prepare_target(t: &TargetFile, voxel_mm: f64, seed: u64) -> Result<Prepared> {
    match t {
        TargetFile::Mesh(m) => Ok(mesh_reference(m, voxel_mm * 0.5, seed)?),
        TargetFile::Cloud(c) => prepare_cloud(c, voxel_mm),
    }
}

/// `--init`: a 4x4 in the source's units, its translation scaled to mm.
fn initial_pose(init: Option<&Path>, scale: f64) -> Result<Iso3> {
    let Some(p) = init else {
        return Ok(Iso3::identity());
    };
    let mut m = read_matrix(p)?;
    for row in m.iter_mut().take(3) {
        row[3] *= scale;
    }
    iso_from_rows(&m).with_context(|| format!("{}", p.display()))
}

/// FPFH + RANSAC at radii from the voxel (the tutorial's ratios: features
/// on a 3-voxel grid, a 15-voxel radius, inliers within 4.5 voxels): the
/// best distinct hypotheses and the summary.
fn global_poses(
    ps: &Prepared,
    pt: &Prepared,
    voxel_mm: f64,
    seed: u64,
) -> Result<(Vec<Iso3>, serde_json::Value)> {
    let rp = crate::planner::algorithms::global::RansacParams {
        distance_mm: 4.5 * voxel_mm.max(1.0),
        seed,
        ..Default::default()
    };
    let g = candidates::global_register(
        ps,
        pt,
        3.0 * voxel_mm,
        15.0 * voxel_mm,
        &rp,
        &Progress::none(),
    )?;
    let summary = serde_json::json!({"correspondences": g.correspondences, "inliers": g.inliers, "iterations": g.iterations, "fitness": g.fitness, "candidates": g.candidates.len()});
    let mut poses: Vec<Iso3> = g
        .candidates
        .iter()
        .take(GLOBAL_HYPOTHESES)
        .map(|c| c.0)
        .collect();
    if poses.is_empty() {
        poses.push(g.t_target_from_source);
    }
    Ok((poses, summary))
}

/// RANSAC hypotheses each refined locally; the best refined one wins.
const GLOBAL_HYPOTHESES: usize = 4;

/// The local registration with `cost` and a Tukey kernel, coarse to fine:
/// a gate of five voxels, then of 1.5 (the coarse pass pulls a rough pose
/// in, the fine one fits the surface without the far points' bias).
fn local_pose(
    ps: &Prepared,
    pt: &Prepared,
    init: &Iso3,
    cost: Cost,
    voxel_mm: f64,
) -> Result<RegistrationResult> {
    let tree = KdTree::new(&pt.cloud.points);
    let target = Target {
        points: &pt.cloud.points,
        tree: &tree,
        grid: None,
        normals: Some(&pt.frames.normals),
        covariances: Some(&pt.frames.covariances),
    };
    let source = Source {
        points: &ps.cloud.points,
        normals: Some(&ps.frames.normals),
        covariances: Some(&ps.frames.covariances),
    };
    let mut pose = *init;
    let mut last = None;
    for gate in [5.0, 1.5] {
        let lp = LocalParams {
            cost,
            kernel: Kernel::Tukey { c: gate * voxel_mm },
            max_correspondence_mm: gate * voxel_mm,
            max_iterations: 60,
            ..Default::default()
        };
        let r = reg::align(&source, &target, &pose, &lp, &Progress::none())?;
        pose = r.t_target_from_source;
        last = Some(r);
    }
    last.ok_or_else(|| anyhow::anyhow!("no local pass"))
}

/// The distance at which a registered source point counts as on the target
/// (issue 22's measure for the real scans), mm.
const WITHIN_MM: f64 = 5.0;

/// Share of `source`'s points that `pose` puts within `mm` of the target
/// (a mesh: its surface, sampled every 0.25 mm; a cloud: its points).
fn share_within(
    source: &PointCloud,
    target: &TargetFile,
    pose: &Iso3,
    mm: f64,
    seed: u64,
) -> Result<f64> {
    let sampled;
    let pts = match target {
        TargetFile::Mesh(m) => {
            sampled = m.sample_spacing(0.25, seed)?;
            &sampled.points
        }
        TargetFile::Cloud(c) => &c.points,
    };
    let tree = KdTree::new(pts);
    let hit = source
        .points
        .iter()
        .filter(|p| tree.nearest_within(&(pose * **p), mm).is_some())
        .count();
    Ok(hit as f64 / source.len().max(1) as f64)
}

#[allow(clippy::too_many_arguments)]
pub fn register_cmd(
    source: &Path,
    target: &Path,
    units: Units,
    method: &str,
    global: bool,
    voxel_mm: Option<f64>,
    init: Option<&Path>,
    seed: u64,
    json: Option<&Path>,
) -> Result<()> {
    let cost: Cost = method.parse().map_err(anyhow::Error::msg)?;
    let mut timings: Vec<(String, f64)> = Vec::new();
    let t = std::time::Instant::now();
    let src = io::load_cloud(source, units)?;
    // Both files in one unit: the source's (given or guessed).
    let units = src.units;
    let scale = units.to_mm().unwrap_or(1.0);
    eprintln!(
        "source {}: {} points ({})",
        source.display(),
        src.data.len(),
        src.units_note
    );
    let tgt = load_target(target, units)?;
    timings.push(("load".into(), t.elapsed().as_secs_f64()));
    let voxel_mm = voxel_of(&src.data.points, voxel_mm)?;
    let t = std::time::Instant::now();
    let ps = prepare_cloud(&src.data, voxel_mm)?;
    let pt = prepare_target(&tgt, voxel_mm, seed)?;
    timings.push(("prep".into(), t.elapsed().as_secs_f64()));
    let mut inits = vec![initial_pose(init, scale)?];
    let mut global_json = serde_json::Value::Null;
    if global {
        let t = std::time::Instant::now();
        (inits, global_json) = global_poses(&ps, &pt, voxel_mm, seed)?;
        inits.extend(principal_alignments(&ps.cloud.points, &pt.cloud.points));
        timings.push(("global".into(), t.elapsed().as_secs_f64()));
    }
    let t = std::time::Instant::now();
    // Each hypothesis refined; the best fit (fitness, then RMSE) wins.
    let mut best: Option<RegistrationResult> = None;
    for init_t in &inits {
        let r = local_pose(&ps, &pt, init_t, cost, voxel_mm)?;
        if best.as_ref().is_none_or(|b| {
            reg::better_score((r.fitness, r.inlier_rmse_mm), (b.fitness, b.inlier_rmse_mm))
        }) {
            best = Some(r);
        }
    }
    let r = best.ok_or_else(|| anyhow::anyhow!("no pose to refine"))?;
    timings.push(("local".into(), t.elapsed().as_secs_f64()));
    let rows = print_pose(&r, units, scale);
    let within = share_within(&src.data, &tgt, &r.t_target_from_source, WITHIN_MM, seed)?;
    println!(
        "{:.1} % of the source's points lie within {WITHIN_MM} mm of the target",
        within * 100.0
    );
    for (k, s) in &timings {
        println!("  {k:<7} {s:.3} s");
    }
    if let Some(j) = json {
        let v = serde_json::json!({
            "T_target_from_source": rows,
            "units": units.name(),
            "converged": r.converged,
            "iterations": r.iterations,
            "fitness": r.fitness,
            "inlier_rmse_mm": r.inlier_rmse_mm,
            "share_within_5mm": within,
            "voxel_mm": voxel_mm,
            "global": global_json,
            "history": r.history,
            "timings_s": timings,
        });
        let text = serde_json::to_string_pretty(&v)?;
        io::write_atomic(j, |w| w.write_all(text.as_bytes()))?;
    }
    Ok(())
}

/// The voxel: the given one, else from the source's point spacing (a
/// sparse lidar scan, 3 mm between points, on a 1 mm voxel has too few
/// neighbours for its normals and features), at least 1 mm.
fn voxel_of(points: &[Point3], given: Option<f64>) -> Result<f64> {
    let sampling = sampling(points);
    if let Some(s) = sampling {
        eprintln!(
            "source sampling: {:.2} mm point spacing, {:.2} mm scatter off the surface",
            s.spacing_mm, s.noise_mm
        );
    }
    let voxel_mm = match given {
        Some(v) => v,
        None => {
            let v = sampling.map_or(1.0, |s| s.spacing_mm.max(1.0));
            eprintln!(
                "voxel {v:.2} mm: the source's point spacing, at least 1 mm (--voxel-mm overrides)"
            );
            v
        }
    };
    if !(voxel_mm.is_finite() && voxel_mm > 0.0) {
        anyhow::bail!("--voxel-mm must be a positive number of mm (is {voxel_mm})");
    }
    Ok(voxel_mm)
}

/// Prints the pose in the files' unit and the fit; returns its rows.
fn print_pose(r: &RegistrationResult, units: Units, scale: f64) -> [[f64; 4]; 4] {
    let mut rows = iso_to_rows(&r.t_target_from_source);
    for row in rows.iter_mut().take(3) {
        row[3] /= scale;
    }
    println!("T_target_from_source ({units}):");
    for row in &rows {
        println!(
            "  {:>12.6} {:>12.6} {:>12.6} {:>12.6}",
            row[0], row[1], row[2], row[3]
        );
    }
    println!(
        "converged {}  iterations {}  fitness {:.4}  inlier RMSE {:.4} mm",
        r.converged, r.iterations, r.fitness, r.inlier_rmse_mm
    );
    rows
}
