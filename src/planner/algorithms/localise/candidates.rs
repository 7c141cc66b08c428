//! Where the local registration starts from: the global FPFH + RANSAC
//! candidates (over several scales), the centroids' alignment without them,
//! the principal axes with their flips (a part of flat faces and fillets has
//! no distinctive features), and the largest view's own global registration
//! (views stitched with errors of millimetres match nothing where they
//! overlap).

use crate::planner::algorithms::global::{self, GlobalResult, RansacParams};
use crate::planner::algorithms::prepared::Prepared;
use crate::planner::algorithms::registration::{
    align, better_score, LocalParams, RegistrationResult, Source, Target,
};
use crate::planner::core::error::{Error, Result};
use crate::planner::core::progress::{Progress, Stage, Task};
use crate::planner::geometry::math::{Iso3, Point3, Vec3};
use crate::planner::geometry::spatial::KdTree;
use crate::planner::geometry::voxel::voxel_downsample;
use crate::planner::model::params::RigidParams;

/// Global candidates the local registration starts from.
pub const CANDIDATES: usize = 4;

/// Below this fitness of the best local fit, a multi-view scan's largest
/// view is registered globally on its own as well (generated covers: 0.92-0.94
/// with the views stitched, 0.69-0.85 with views misplaced by 2-3 mm).
pub const VIEW_FALLBACK_FITNESS: f64 = 0.9;

/// The largest view of a multi-view scan, with its normals, when it has at
/// least 1000 points and the scan more than one view.
pub fn largest_view(scan: &Prepared) -> Option<Prepared> {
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
        spared: Default::default(),
    })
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

/// One global registration per scale (voxel, radius and inlier distance
/// multiplied): the best scale's result and the candidates of all scales,
/// which are all tried locally.
pub fn global_candidates(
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
pub fn centroid_alignment(scan: &Prepared, cad: &Prepared) -> Iso3 {
    let c = |pts: &[Point3]| {
        pts.iter().fold(Vec3::zeros(), |a, q| a + q.coords) / pts.len().max(1) as f64
    };
    Iso3::from_parts(
        nalgebra::Translation3::from(c(&cad.cloud.points) - c(&scan.cloud.points)),
        nalgebra::UnitQuaternion::identity(),
    )
}

/// The principal-axes hypotheses (with their flips), each pulled in by a
/// short coarse pass on the scorer's subsample `sub`: the best of them, when
/// it is another pose than `current` (more than 5° or 5 voxels off), to be
/// refined like the global candidates.
#[allow(clippy::too_many_arguments)]
pub fn principal_axes_candidate(
    scan: &Prepared,
    cad: &Prepared,
    sub: &Source,
    target: &Target,
    coarse: &LocalParams,
    current: Option<Iso3>,
    voxel_mm: f64,
    progress: &Progress,
) -> Result<Option<Iso3>> {
    use rayon::prelude::*;
    let quick = LocalParams {
        max_iterations: coarse.max_iterations.min(15),
        ..coarse.clone()
    };
    let mut screened: Option<RegistrationResult> = None;
    // Each alignment screened on its own (both cores), then taken in order.
    let runs: Vec<RegistrationResult> =
        global::principal_alignments(&scan.cloud.points, &cad.cloud.points)
            .par_iter()
            .map(|init| align(sub, target, init, &quick, progress))
            .collect::<Result<_>>()?;
    for r in runs {
        let better = screened.as_ref().is_none_or(|b| {
            better_score((r.fitness, r.inlier_rmse_mm), (b.fitness, b.inlier_rmse_mm))
        });
        if better {
            screened = Some(r);
        }
    }
    Ok(screened.and_then(|r| {
        let other = current.is_none_or(|c| {
            let d = c.inverse() * r.t_target_from_source;
            d.rotation.angle().to_degrees() > 5.0 || d.translation.vector.norm() > 5.0 * voxel_mm
        });
        other.then_some(r.t_target_from_source)
    }))
}

/// The largest view's own global candidates (none when the scan has one
/// view or its largest fewer than 1000 points).
pub fn largest_view_candidates(
    scan: &Prepared,
    cad: &Prepared,
    p: &RigidParams,
    rp: &RansacParams,
    progress: &Progress,
) -> Result<Vec<Iso3>> {
    let Some(view) = largest_view(scan) else {
        return Ok(Vec::new());
    };
    progress.report(Stage::Rigid, 0.5, "global registration of the largest view");
    let g = global_register(
        &view,
        cad,
        p.global_voxel_mm,
        p.fpfh_radius_mm,
        rp,
        progress,
    )?;
    Ok(g.candidates.iter().take(CANDIDATES).map(|c| c.0).collect())
}
