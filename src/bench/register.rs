//! `deburr bench register`: the registration steps timed on the data of
//! `../shared/bench/make_data.py`, in the shape `../shared/bench/peers.py`
//! prints, so the two tables compare line by line. Each step: one warm-up
//! call, then the median of `reps` calls.

use super::common::*;
use crate::planner::algorithms::global::{self, RansacParams};
use crate::planner::algorithms::registration::{align, Kernel, LocalParams, Source, Target};
use crate::planner::core::progress::Progress;
use crate::planner::geometry::cloud::PointCloud;
use crate::planner::geometry::math::{iso_from_rows, Iso3, Point3, Vec3};
use crate::planner::geometry::normals::{local_frames, LocalFrames, Orientation};
use crate::planner::geometry::spatial::KdTree;
use crate::planner::geometry::voxel::voxel_downsample;
use crate::planner::io::{self, Units};
use crate::planner::model::params::Cost;
use anyhow::Result;
use std::path::Path;

/// The target as peers.py builds it: the CAD cloud voxelled at 1 mm (for
/// the local registrations) and 2 mm (for FPFH and RANSAC).
struct BenchTarget {
    t1: PointCloud,
    t1_tree: KdTree,
    t1_frames: LocalFrames,
    t2: PointCloud,
    t2_tree: KdTree,
    t2_fpfh: Vec<global::Fpfh>,
}

impl BenchTarget {
    fn load(data: &Path) -> Result<Self> {
        let cad = io::load_cloud(&data.join("cad_cloud.ply"), Units::Mm)?.data;
        let centre = cad
            .aabb()
            .map(|b| b.center())
            .unwrap_or_else(Point3::origin);
        let t1 = voxel_downsample(&cad, 1.0)?;
        let t2 = voxel_downsample(&cad, 2.0)?;
        let t1_tree = KdTree::new(&t1.points);
        let t2_tree = KdTree::new(&t2.points);
        let t1_frames = local_frames(&t1.points, 20, Orientation::AwayFrom(centre))?;
        let t2_frames = local_frames(&t2.points, 20, Orientation::AwayFrom(centre))?;
        let t2_fpfh = global::fpfh(&t2.points, &t2_frames.normals, &t2_tree, 10.0, 100)?;
        println!(
            "# target cad_cloud: {} pts -> voxel1: {}, voxel2: {}",
            cad.len(),
            t1.len(),
            t2.len()
        );
        Ok(BenchTarget {
            t1,
            t1_tree,
            t1_frames,
            t2,
            t2_tree,
            t2_fpfh,
        })
    }
}

/// The poses: the truth (scan from model) and the local registrations'
/// start (the ideal pose perturbed by 2° and 2.7 mm).
fn poses(data: &Path) -> Result<(Iso3, Iso3)> {
    let gt = read_truth(data)?;
    let t_gt = iso_from_rows(&rows4(&gt["T_scan_from_model"])?)?;
    let t_ideal = iso_from_rows(&rows4(&gt["T_model_from_scan"])?)?;
    let axis = nalgebra::Unit::new_normalize(Vec3::new(1.0, 1.0, 0.0));
    let t_pert = Iso3::from_parts(
        Vec3::new(2.0, -1.5, 1.0).into(),
        nalgebra::UnitQuaternion::from_axis_angle(&axis, 2f64.to_radians()),
    );
    Ok((t_gt, t_pert * t_ideal))
}

pub fn register(data: &Path, reps: usize, scans: &[String]) -> Result<Vec<Row>> {
    let (t_gt, t_init) = poses(data)?;
    let mut rows = Vec::new();
    let mut add = |r: Row| {
        print_row(&r);
        rows.push(r);
    };
    print_header();
    let target = BenchTarget::load(data)?;
    for name in scans {
        let raw = io::load_cloud(&data.join(format!("{name}.ply")), Units::Mm)?.data;
        for v in [1.0, 2.0] {
            let (tm, outs) = timed(reps, |_| {
                voxel_downsample(&raw, v).map(|c| c.len()).unwrap_or(0)
            });
            let n = (raw.len(), outs.last().copied());
            add(Row::deburr(
                format!("voxel_down_sample {v}mm"),
                name.clone(),
                n,
                &tm,
                None,
            ));
        }
        let d1 = voxel_downsample(&raw, 1.0)?;
        let d2 = voxel_downsample(&raw, 2.0)?;
        let sc = d1.aabb().map(|b| b.center()).unwrap_or_else(Point3::origin);
        let (tm, _) = timed(reps, |_| {
            local_frames(&d1.points, 20, Orientation::AwayFrom(sc))
                .map(|f| f.normals.len())
                .unwrap_or(0)
        });
        let (in1, in2) = (format!("{name} v1"), format!("{name} v2"));
        add(Row::deburr(
            "normals+covariances KNN20",
            &in1,
            (d1.len(), None),
            &tm,
            None,
        ));
        let d1_frames = local_frames(&d1.points, 20, Orientation::AwayFrom(sc))?;
        let d2_tree = KdTree::new(&d2.points);
        let d2_frames = local_frames(&d2.points, 20, Orientation::AwayFrom(sc))?;
        let (tm, outs) = timed(reps, |_| {
            global::fpfh(&d2.points, &d2_frames.normals, &d2_tree, 10.0, 100).unwrap_or_default()
        });
        add(Row::deburr(
            "compute_fpfh_feature r10 nn100",
            &in2,
            (d2.len(), None),
            &tm,
            None,
        ));
        let s_fpfh = outs.into_iter().last().unwrap_or_default();
        add(bench_ransac(&d2, &s_fpfh, &target, &t_gt, reps, &in2));
        let source = Source {
            points: &d1.points,
            normals: Some(&d1_frames.normals),
            covariances: Some(&d1_frames.covariances),
        };
        for r in bench_local(&source, &target, &t_init, &t_gt, reps, &in1) {
            add(r);
        }
    }
    Ok(rows)
}

/// RANSAC as peers.py configures Open3D's, one seed per run: its timing and
/// success rate (within 3° and 5 mm of the truth).
fn bench_ransac(
    d2: &PointCloud,
    s_fpfh: &[global::Fpfh],
    target: &BenchTarget,
    t_gt: &Iso3,
    reps: usize,
    input: &str,
) -> Row {
    let (tm, outs) = timed(reps, |k| {
        let corr = global::feature_correspondences(s_fpfh, &target.t2_fpfh, true);
        let p = RansacParams {
            distance_mm: 3.0,
            edge_ratio: 0.9,
            max_iterations: 100_000,
            confidence: 0.999,
            mutual: true,
            seed: k as u64,
            ..Default::default()
        };
        global::ransac(
            &d2.points,
            &target.t2.points,
            &corr,
            &target.t2_tree,
            &p,
            &Progress::none(),
        )
        .map(|r| r.t_target_from_source)
        .ok()
    });
    let errs: Vec<(f64, f64)> = outs
        .iter()
        .map(|t| t.map_or((180.0, 1e9), |t| pose_err(&t, t_gt)))
        .collect();
    let ok = errs.iter().filter(|e| e.0 < 3.0 && e.1 < 5.0).count();
    let mut er = errs.clone();
    er.sort_by(|a, b| a.0.total_cmp(&b.0));
    let accuracy = serde_json::json!({"success_rate": ok as f64 / errs.len() as f64, "rot_err_deg_median": er[er.len() / 2].0, "runs_rot_trans_err": errs});
    Row::deburr(
        "ransac_on_fpfh (tutorial cfg)",
        input,
        (d2.len(), None),
        &tm,
        Some(accuracy),
    )
}

/// Point-to-plane ICP and GICP from the perturbed start, 30 iterations
/// forced and to convergence.
fn bench_local(
    source: &Source,
    target: &BenchTarget,
    t_init: &Iso3,
    t_gt: &Iso3,
    reps: usize,
    input: &str,
) -> Vec<Row> {
    let target = Target {
        points: &target.t1.points,
        tree: &target.t1_tree,
        grid: None,
        normals: Some(&target.t1_frames.normals),
        covariances: Some(&target.t1_frames.covariances),
    };
    let mut rows = Vec::new();
    for (label, cost, forced) in [
        ("icp point-to-plane", Cost::Plane, true),
        ("generalized_icp (cov KNN20)", Cost::Gicp, true),
        ("icp point-to-plane, to convergence", Cost::Plane, false),
        ("gicp, to convergence", Cost::Gicp, false),
    ] {
        let lp = LocalParams {
            cost,
            kernel: Kernel::None,
            max_correspondence_mm: 5.0,
            max_iterations: 30,
            relative_tolerance: if forced { -1.0 } else { 1e-6 },
            ..Default::default()
        };
        let (tm, outs) = timed(reps, |_| {
            align(source, &target, t_init, &lp, &Progress::none()).ok()
        });
        let acc = outs.last().and_then(|r| r.as_ref()).map(|r| {
            let (a, t) = pose_err(&r.t_target_from_source, t_gt);
            serde_json::json!({"rot_err_deg": a, "trans_err_mm": t, "fitness": r.fitness, "inlier_rmse_mm": r.inlier_rmse_mm, "iterations": r.iterations})
        });
        rows.push(Row::deburr(
            label,
            input,
            (source.points.len(), None),
            &tm,
            acc,
        ));
    }
    rows
}
