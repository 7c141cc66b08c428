//! The poses the part could be confused with: the located CAD turned by 90°,
//! 120°, 180°, 240° and 270° about each of its principal axes, the distinct
//! ones registered locally and scored like the located pose.

use crate::planner::algorithms::localise::score::Scorer;
use crate::planner::algorithms::prepared::Prepared;
use crate::planner::algorithms::registration::{align, LocalParams, Target};
use crate::planner::core::error::Result;
use crate::planner::core::progress::Progress;
use crate::planner::geometry::math::{principal_frame, Iso3, Point3, Vec3};
use rayon::prelude::*;
use serde::Serialize;

/// A pose the part could be confused with: the located CAD turned by
/// `angle_deg` about one of its principal axes through its centroid, then
/// registered locally.
#[derive(Debug, Clone, Serialize)]
pub struct AlternativePose {
    pub label: String,
    pub fitness: f64,
    pub inlier_rmse_mm: f64,
    /// Share of the CAD's points the turn moves off the CAD (farther than
    /// two voxels): near 0, the turn is a symmetry of the CAD and the two
    /// poses plan the same.
    pub moved_share: f64,
    #[serde(skip)]
    pub pose: Iso3,
}

/// An alternative moves at least this share of the CAD's points farther
/// than [`MOVED_VOXELS`] voxels from the CAD to count as a distinct pose
/// (a symmetry of the CAD moves none: its samples land within a voxel of
/// others).
pub const DISTINCT_SHARE: f64 = 0.001;

pub const MOVED_VOXELS: f64 = 1.25;

/// The alternatives are scored on at most this many scan points.
pub const ALTERNATIVE_POINTS: usize = 2500;

/// The turns tried about each principal axis, degrees.
const TURNS_DEG: [f64; 5] = [90.0, 120.0, 180.0, 240.0, 270.0];

/// How many of the distinct alternatives (the best-fitting as turned) are
/// registered locally before scoring.
pub const REFINED_ALTERNATIVES: usize = 3;

impl AlternativePose {
    /// Moves enough of the CAD off itself to plan differently.
    pub fn distinct(&self) -> bool {
        self.moved_share >= DISTINCT_SHARE
    }
}

/// The distinct alternatives other than the one the pose switched to.
pub fn others<'a>(
    alternatives: &'a [AlternativePose],
    switched_to: Option<&'a String>,
) -> impl Iterator<Item = &'a AlternativePose> {
    alternatives
        .iter()
        .filter(move |a| a.distinct() && Some(&a.label) != switched_to)
}

/// The alternatives and the located pose's score on their footing.
pub struct Alternatives {
    pub located_fitness: f64,
    pub alternatives: Vec<AlternativePose>,
    pub scorer: Scorer,
}

/// Turns the located CAD by 90°, 120°, 180°, 240° and 270° about each of
/// its principal axes (through its centroid), registers the distinct turns
/// that fit best as turned locally (the coarse pass, on a subsample of the
/// scan) and scores each, and the located pose refined the same way, by the
/// share of the subsample it explains (a CAD point near with its normal
/// agreeing: stricter than the registration's fitness, which a turned-over
/// pose of a flat part nearly matches). A turn that moves almost none of
/// the CAD off itself is a symmetry: kept, marked by its small
/// `moved_share`.
pub fn alternatives(
    cad: &Prepared,
    target: &Target,
    coarse: &LocalParams,
    located: &Iso3,
    scorer: Scorer,
    voxel_mm: f64,
    progress: &Progress,
) -> Result<Alternatives> {
    let source = scorer.source();
    let lp = LocalParams {
        max_iterations: coarse.max_iterations.min(15),
        ..coarse.clone()
    };
    let explained = |pose: &Iso3| scorer.explained(target, &cad.frames.normals, pose);
    let refined = align(&source, target, located, &lp, progress)?;
    let located_fitness = explained(&refined.t_target_from_source).max(explained(located));
    let (c, axes) = principal_axes(&cad.cloud.points);
    let sample_stride = cad.cloud.len().div_ceil(6000).max(1);
    // Every turn scored on its own (both cores), kept in order.
    let turns: Vec<(usize, f64)> = (0..axes.len())
        .flat_map(|k| TURNS_DEG.iter().map(move |d| (k, *d)))
        .collect();
    let mut out: Vec<AlternativePose> = turns
        .par_iter()
        .map(|&(k, deg)| {
            progress.check()?;
            let r = Iso3::from_parts(
                nalgebra::Translation3::from(c.coords),
                nalgebra::UnitQuaternion::from_axis_angle(&axes[k], deg.to_radians()),
            ) * Iso3::from_parts(
                nalgebra::Translation3::from(-c.coords),
                nalgebra::UnitQuaternion::identity(),
            );
            let (mut moved, mut all) = (0usize, 0usize);
            for p in cad.cloud.points.iter().step_by(sample_stride) {
                all += 1;
                if target
                    .tree
                    .nearest_within(&(r * p), MOVED_VOXELS * voxel_mm)
                    .is_none()
                {
                    moved += 1;
                }
            }
            // The located scan turned about the CAD's centroid (the turns
            // come in inverse pairs, so turning the CAD instead is the same set).
            let init = r.inverse() * located;
            Ok(AlternativePose {
                label: format!("{deg:.0}° about principal axis {}", k + 1),
                fitness: explained(&init),
                inlier_rmse_mm: f64::NAN,
                moved_share: moved as f64 / all.max(1) as f64,
                pose: init,
            })
        })
        .collect::<Result<_>>()?;
    // The distinct ones that fit best as turned are registered and scored
    // like the located pose.
    let mut order: Vec<usize> = (0..out.len()).filter(|&i| out[i].distinct()).collect();
    order.sort_by(|&a, &b| out[b].fitness.total_cmp(&out[a].fitness));
    let top: Vec<usize> = order.into_iter().take(REFINED_ALTERNATIVES).collect();
    let refined: Vec<_> = top
        .par_iter()
        .map(|&i| align(&source, target, &out[i].pose, &lp, progress))
        .collect::<Result<_>>()?;
    for (&i, res) in top.iter().zip(refined) {
        out[i].fitness = out[i].fitness.max(explained(&res.t_target_from_source));
        out[i].inlier_rmse_mm = res.inlier_rmse_mm;
        out[i].pose = res.t_target_from_source;
    }
    Ok(Alternatives {
        located_fitness,
        alternatives: out,
        scorer,
    })
}

/// Centroid and principal axes (unit, largest spread first) of `points`.
fn principal_axes(points: &[Point3]) -> (Point3, [nalgebra::Unit<Vec3>; 3]) {
    let (c, _, axes) = principal_frame(points);
    let axis = |i: usize| {
        nalgebra::Unit::try_new(axes[i], 1e-12)
            .unwrap_or_else(|| nalgebra::Unit::new_normalize(Vec3::new(0.0, 0.0, 1.0)))
    };
    (c, [axis(0), axis(1), axis(2)])
}
