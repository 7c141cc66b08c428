//! The rigid stage: locate the part in the robot frame by registering the
//! prepared scan (source, robot frame) onto the CAD's reference cloud
//! (target, part frame). Global FPFH + RANSAC first (optional), then local
//! registration coarse to fine with a robust kernel, so flash, which has no
//! CAD counterpart, does not pull the fit.

use crate::planner::algorithms::global::{self, GlobalResult, RansacParams};
use crate::planner::algorithms::prepared::Prepared;
use crate::planner::algorithms::registration::{
    align, better_score, Kernel, LocalParams, RegistrationResult, Source, Target, TARGET_GRID_K,
};
use crate::planner::core::error::{Error, Result};
use crate::planner::core::progress::{Progress, Stage, Task};
use crate::planner::geometry::knn_grid::KnnGrid;
use crate::planner::geometry::math::{Iso3, Point3, Vec3};
use crate::planner::geometry::spatial::KdTree;
use crate::planner::geometry::voxel::voxel_downsample;
use crate::planner::model::params::RigidParams;
use serde::Serialize;

/// Global candidates the local registration starts from.
const CANDIDATES: usize = 4;
/// Below this fitness of the best local fit, a multi-view scan's largest
/// view is registered globally on its own as well (generated covers: 0.92-0.94
/// with the views stitched, 0.69-0.85 with views misplaced by 2-3 mm).
const VIEW_FALLBACK_FITNESS: f64 = 0.9;

/// The largest view of a multi-view scan, with its normals, when it has at
/// least 1000 points and the scan more than one view.
fn largest_view(scan: &Prepared) -> Option<Prepared> {
    let groups = scan.cloud.view_groups();
    if groups.len() < 2 {
        return None;
    }
    // The largest (the lowest view index among equals).
    let (_, idx) = groups
        .into_iter()
        .max_by_key(|(v, idx)| (idx.len(), std::cmp::Reverse(*v)))?;
    let n = idx.len();
    if n < 1000 {
        return None;
    }
    let normals: Vec<Vec3> = idx.iter().map(|&i| scan.frames.normals[i]).collect();
    Some(Prepared {
        cloud: scan.cloud.select(&idx),
        frames: crate::planner::geometry::normals::LocalFrames {
            normals,
            covariances: Vec::new(),
            curvature: Vec::new(),
            rim_score: Vec::new(),
            degenerate: 0,
        },
        counts: [n, n, n],
    })
}

#[derive(Debug, Clone, Serialize)]
pub struct RigidOutput {
    pub global: Option<GlobalResult>,
    /// Every local pass, coarse to fine (scan -> CAD).
    pub passes: Vec<RegistrationResult>,
    /// The located part: maps CAD (part frame) into the robot frame.
    #[serde(rename = "T_robot_from_part")]
    pub t_robot_from_part: Iso3,
    /// Seconds per step: (name, s).
    pub timings: Vec<(String, f64)>,
}

impl RigidOutput {
    /// The final local pass.
    pub fn result(&self) -> Option<&RegistrationResult> {
        self.passes.last()
    }
}

/// Global registration of `source` onto `target` (both prepared, with
/// normals): voxel both to `voxel_mm`, FPFH, mutual correspondences, RANSAC.
pub fn global_register(
    source: &Prepared,
    target: &Prepared,
    voxel_mm: f64,
    radius_mm: f64,
    rp: &RansacParams,
    progress: &Progress,
) -> Result<GlobalResult> {
    let down = |p: &Prepared| {
        let mut c = p.cloud.clone();
        c.normals = Some(p.frames.normals.clone());
        voxel_downsample(&c, voxel_mm)
    };
    let (s, t) = (down(source)?, down(target)?);
    let (sn, tn) = (
        s.normals_of("the downsampled scan")?.to_vec(),
        t.normals_of("the downsampled CAD reference")?.to_vec(),
    );
    let (stree, ttree) = (KdTree::new(&s.points), KdTree::new(&t.points));
    progress.report(Task::Global, 0.05, "FPFH");
    let fs = global::fpfh(&s.points, &sn, &stree, radius_mm, 100)?;
    let ft = global::fpfh(&t.points, &tn, &ttree, radius_mm, 100)?;
    progress.check()?;
    let corr = global::feature_correspondences(&fs, &ft, rp.mutual);
    global::ransac(&s.points, &t.points, &corr, &ttree, rp, progress)
}

/// Local registration through a schedule of passes (each starting where the
/// last ended).
pub fn align_schedule(
    source: &Source,
    target: &Target,
    init: &Iso3,
    passes: &[LocalParams],
    progress: &Progress,
) -> Result<Vec<RegistrationResult>> {
    let mut t = *init;
    let mut out = Vec::new();
    for p in passes {
        let r = align(source, target, &t, p, progress)?;
        t = r.t_target_from_source;
        out.push(r);
    }
    Ok(out)
}

/// The rigid stage.
pub fn run(
    scan: &Prepared,
    cad: &Prepared,
    voxel_mm: f64,
    p: &RigidParams,
    seed: u64,
    progress: &Progress,
) -> Result<RigidOutput> {
    let mut timings = Vec::new();
    let t0 = std::time::Instant::now();
    let rp = RansacParams {
        distance_mm: p.ransac_distance_mm,
        max_iterations: p.ransac_max_iterations,
        seed,
        ..Default::default()
    };
    let (global, inits) = if p.global {
        let (g, inits) = global_candidates(scan, cad, p, &rp, progress)?;
        timings.push(("global".to_string(), t0.elapsed().as_secs_f64()));
        (Some(g), inits)
    } else {
        (None, vec![centroid_alignment(scan, cad)])
    };
    let t1 = std::time::Instant::now();
    let tree = KdTree::new(&cad.cloud.points);
    // One grid for every candidate and pass.
    let grid = KnnGrid::new(&cad.cloud.points, TARGET_GRID_K);
    let target = Target {
        points: &cad.cloud.points,
        tree: &tree,
        grid: grid.as_ref(),
        normals: Some(&cad.frames.normals),
        covariances: Some(&cad.frames.covariances),
    };
    let source = Source {
        points: &scan.cloud.points,
        normals: Some(&scan.frames.normals),
        covariances: Some(&scan.frames.covariances),
    };
    let schedule = local_schedule(p, voxel_mm);
    // From each global candidate; the best final fit wins (fitness, then RMSE).
    let mut best: Option<Vec<RegistrationResult>> = None;
    let score = RegistrationResult::score;
    let try_from = |inits: &[Iso3], best: &mut Option<Vec<RegistrationResult>>| -> Result<()> {
        for init in inits {
            let passes = align_schedule(&source, &target, init, &schedule, progress)?;
            let better = best
                .as_ref()
                .is_none_or(|b| better_score(score(&passes), score(b)));
            if better {
                *best = Some(passes);
            }
        }
        Ok(())
    };
    try_from(&inits, &mut best)?;
    // Views stitched with errors of millimetres double the surfaces where
    // they overlap, and the whole scan's features there match nothing: the
    // global candidates can all be wrong (a cover turned over). One view
    // alone has no stitching error in it, so where the best fit is poor the
    // largest view's own global registration adds its candidates.
    let poor = best
        .as_ref()
        .is_none_or(|b| score(b).0 < VIEW_FALLBACK_FITNESS);
    if p.global && poor {
        if let Some(view) = largest_view(scan) {
            progress.report(Stage::Rigid, 0.5, "global registration of the largest view");
            let g = global_register(
                &view,
                cad,
                p.global_voxel_mm,
                p.fpfh_radius_mm,
                &rp,
                progress,
            )?;
            let more: Vec<Iso3> = g.candidates.iter().take(CANDIDATES).map(|c| c.0).collect();
            try_from(&more, &mut best)?;
        }
    }
    let passes = best.unwrap_or_default();
    timings.push(("local".to_string(), t1.elapsed().as_secs_f64()));
    let t_part_from_robot = passes.last().map_or(inits[0], |r| r.t_target_from_source);
    Ok(RigidOutput {
        global,
        passes,
        t_robot_from_part: t_part_from_robot.inverse(),
        timings,
    })
}

/// One global registration per scale (voxel, radius and inlier distance
/// multiplied): the best scale's result and the candidates of all scales,
/// which are all tried locally.
fn global_candidates(
    scan: &Prepared,
    cad: &Prepared,
    p: &RigidParams,
    rp: &RansacParams,
    progress: &Progress,
) -> Result<(GlobalResult, Vec<Iso3>)> {
    let scales = if p.global_scales.is_empty() {
        vec![1.0]
    } else {
        p.global_scales.clone()
    };
    let mut best: Option<GlobalResult> = None;
    let mut inits: Vec<Iso3> = Vec::new();
    for s in &scales {
        let rps = RansacParams {
            distance_mm: rp.distance_mm * s,
            ..rp.clone()
        };
        let g = global_register(
            scan,
            cad,
            p.global_voxel_mm * s,
            p.fpfh_radius_mm * s,
            &rps,
            progress,
        )?;
        inits.extend(g.candidates.iter().take(CANDIDATES).map(|c| c.0));
        if best.as_ref().is_none_or(|b| g.fitness > b.fitness) {
            best = Some(g);
        }
    }
    let g = best.ok_or_else(|| Error::invalid("no global registration scale given"))?;
    Ok((g, inits))
}

/// Without global registration the local one starts from the centroids'
/// alignment.
fn centroid_alignment(scan: &Prepared, cad: &Prepared) -> Iso3 {
    let c = |pts: &[Point3]| {
        pts.iter().fold(Vec3::zeros(), |a, q| a + q.coords) / pts.len().max(1) as f64
    };
    Iso3::from_parts(
        nalgebra::Translation3::from(c(&cad.cloud.points) - c(&scan.cloud.points)),
        nalgebra::UnitQuaternion::identity(),
    )
}

/// The local passes: the coarse one, and a tighter one where
/// `fine_correspondence_mm` asks (at least 1.5 voxels).
fn local_schedule(p: &RigidParams, voxel_mm: f64) -> Vec<LocalParams> {
    let kernel = if p.tukey_mm > 0.0 {
        Kernel::Tukey { c: p.tukey_mm }
    } else {
        Kernel::None
    };
    let coarse = LocalParams {
        cost: p.method,
        kernel,
        trim_fraction: p.trim_fraction,
        max_correspondence_mm: p.max_correspondence_mm,
        max_iterations: p.max_iterations,
        relative_tolerance: 1e-6,
        max_normal_angle_deg: p.max_normal_angle_deg,
    };
    let mut schedule = vec![coarse.clone()];
    if p.fine_correspondence_mm > 0.0 {
        let d = p.fine_correspondence_mm.max(1.5 * voxel_mm);
        let kernel = if p.tukey_mm > 0.0 {
            Kernel::Tukey {
                c: p.tukey_mm.min(d),
            }
        } else {
            Kernel::None
        };
        schedule.push(LocalParams {
            max_correspondence_mm: d,
            kernel,
            ..coarse
        });
    }
    schedule
}
