//! How well a pose explains the scan: the share of a scan subsample with a
//! CAD point near and its normal agreeing (stricter than the registration's
//! fitness, which a turned-over pose of a flat part nearly matches), and the
//! points two poses dispute.

use crate::planner::algorithms::prepared::Prepared;
use crate::planner::algorithms::registration::{Source, Target};
use crate::planner::geometry::math::{Iso3, Point3, Vec3};
use rayon::prelude::*;
use serde::Serialize;

/// What the scan says between the pose and its strongest rival: of the
/// subsample's points, those the pose explains and the rival does not, and
/// the reverse.
#[derive(Debug, Clone, Serialize)]
pub struct PoseEvidence {
    pub rival: String,
    pub points: usize,
    pub pose_only: usize,
    pub rival_only: usize,
    /// The rival pose (scan -> CAD, as `RegistrationResult`), for the app
    /// to show beside the located one.
    #[serde(skip)]
    pub rival_pose: Iso3,
}

impl PoseEvidence {
    /// Share of the disputed points the pose explains (0.5 when none is
    /// disputed: nothing tells the two apart).
    pub fn share(&self) -> f64 {
        disputed_share(self.pose_only, self.rival_only)
    }

    /// How much more of the subsample the pose explains than the rival.
    pub fn net(&self) -> f64 {
        disputed_net(self.pose_only, self.rival_only, self.points)
    }
}

/// Of the points two poses dispute (`pose_only` the one explains, the
/// other not; `rival_only` the reverse), the share the pose explains (0.5
/// when none is disputed).
pub fn disputed_share(pose_only: usize, rival_only: usize) -> f64 {
    match pose_only + rival_only {
        0 => 0.5,
        d => pose_only as f64 / d as f64,
    }
}

/// How much more of all `points` the pose explains than its rival.
pub fn disputed_net(pose_only: usize, rival_only: usize, points: usize) -> f64 {
    (pose_only as f64 - rival_only as f64) / points.max(1) as f64
}

/// Scores a pose by the share of a scan subsample it explains.
pub struct Scorer {
    points: Vec<Point3>,
    normals: Vec<Vec3>,
    /// The points' covariances, where the scan has them (GICP).
    covariances: Vec<nalgebra::Matrix3<f64>>,
    cap_mm: f64,
    cos: f64,
}

impl Scorer {
    /// An even subsample of at most `count` of the scan's points.
    pub fn new(scan: &Prepared, count: usize, voxel_mm: f64) -> Self {
        let n = scan.cloud.len();
        let stride = n.div_ceil(count).max(1);
        let idx: Vec<usize> = (0..n).step_by(stride).collect();
        let covariances = if scan.frames.covariances.len() == n {
            idx.iter().map(|&i| scan.frames.covariances[i]).collect()
        } else {
            Vec::new()
        };
        Scorer {
            points: idx.iter().map(|&i| scan.cloud.points[i]).collect(),
            normals: idx.iter().map(|&i| scan.frames.normals[i]).collect(),
            covariances,
            cap_mm: (EXPLAINED_VOXELS * voxel_mm).max(EXPLAINED_MIN_MM),
            cos: EXPLAINED_ANGLE_DEG.to_radians().cos(),
        }
    }

    /// The subsample as a registration source.
    pub fn source(&self) -> Source<'_> {
        Source {
            points: &self.points,
            normals: Some(&self.normals),
            covariances: (!self.covariances.is_empty()).then_some(&self.covariances[..]),
        }
    }

    /// Whether point `k` is explained at `pose`.
    pub fn hit(&self, target: &Target, cad_normals: &[Vec3], pose: &Iso3, k: usize) -> bool {
        let (p, n) = (&self.points[k], &self.normals[k]);
        target
            .tree
            .nearest_within(&(pose * p), self.cap_mm)
            .is_some_and(|nb| {
                cad_normals
                    .get(nb.index)
                    .is_none_or(|m| (pose.rotation * n).dot(m).abs() >= self.cos)
            })
    }

    /// The points explained at `pose` and not at `rival`, and the reverse.
    pub fn evidence(
        &self,
        target: &Target,
        cad_normals: &[Vec3],
        pose: &Iso3,
        rival: &Iso3,
        label: &str,
    ) -> PoseEvidence {
        // Counts: the same on any number of cores.
        let (pose_only, rival_only) = (0..self.points.len())
            .into_par_iter()
            .map(|k| {
                match (
                    self.hit(target, cad_normals, pose, k),
                    self.hit(target, cad_normals, rival, k),
                ) {
                    (true, false) => (1usize, 0usize),
                    (false, true) => (0, 1),
                    _ => (0, 0),
                }
            })
            .reduce(|| (0, 0), |a, b| (a.0 + b.0, a.1 + b.1));
        PoseEvidence {
            rival: label.to_string(),
            points: self.points.len(),
            pose_only,
            rival_only,
            rival_pose: *rival,
        }
    }

    /// Share of the points with a CAD point within `cap_mm` at `pose` whose
    /// normal agrees (where the CAD has normals).
    pub fn explained(&self, target: &Target, cad_normals: &[Vec3], pose: &Iso3) -> f64 {
        let hit = (0..self.points.len())
            .into_par_iter()
            .filter(|&k| self.hit(target, cad_normals, pose, k))
            .count();
        hit as f64 / self.points.len().max(1) as f64
    }
}

/// A scan point is explained by a pose when a CAD point lies within this
/// many voxels of it (at least [`EXPLAINED_MIN_MM`]) ...
pub const EXPLAINED_VOXELS: f64 = 3.0;

pub const EXPLAINED_MIN_MM: f64 = 1.5;

/// ... with its normal within this angle of the scan point's (either
/// sign: scan normals need not be oriented).
pub const EXPLAINED_ANGLE_DEG: f64 = 30.0;
