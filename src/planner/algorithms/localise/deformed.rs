//! The pose against its rival once each is deformed within the drawing's
//! tolerances (issue 38). The rigid stage compares the two on the scan as
//! it is, where the part's own dimensional error (a few tenths over its
//! length) and the flash blur what tells them apart: on ADIS 16480 the
//! right pose lost 87 to 112 disputed points. Here the flash is gone (the
//! segmentation's non-burr points) and each pose's CAD is fitted by the
//! tolerance-constrained NICP, so what the tolerances allow no longer
//! counts: a point is explained when it lies within `cap_mm` of the fitted
//! mesh. The right pose's fit explains the part to its noise; a wrong turn
//! cannot bend a chamfer into a fillet, or a pin across the part, within
//! the tolerances.

use crate::planner::algorithms::localise::decide;
use crate::planner::algorithms::localise::score::{disputed_net, disputed_share, PoseEvidence};
use crate::planner::algorithms::nicp::{self, Field, Target, Template};
use crate::planner::core::error::Result;
use crate::planner::core::progress::{Progress, Stage};
use crate::planner::geometry::math::{Iso3, Point3, Vec3};
use crate::planner::geometry::mesh::TriMesh;
use crate::planner::geometry::spatial::KdTree;
use crate::planner::model::params::DeformParams;
use crate::planner::model::tolerance::ToleranceSpec;
use parry3d_f64::query::PointQuery;
use rayon::prelude::*;
use serde::Serialize;

/// What the non-burr points say between the pose and its rival, each
/// deformed within the tolerances.
#[derive(Debug, Clone, Serialize)]
pub struct DeformedEvidence {
    pub rival: String,
    pub points: usize,
    pub pose_only: usize,
    pub rival_only: usize,
    /// A point is explained within this of the fitted mesh, mm.
    pub cap_mm: f64,
    /// RMS distance of the explained points to each fit, mm.
    pub pose_rmse_mm: f64,
    pub rival_rmse_mm: f64,
}

impl DeformedEvidence {
    /// Share of the disputed points the pose explains (0.5 when none is
    /// disputed).
    pub fn share(&self) -> f64 {
        disputed_share(self.pose_only, self.rival_only)
    }
    /// How much more of the points the pose explains than the rival.
    pub fn net(&self) -> f64 {
        disputed_net(self.pose_only, self.rival_only, self.points)
    }
}

/// The explained cap: a few times the scan's scatter, and no less than
/// this, mm (the fitted mesh is faceted like the CAD).
pub const MIN_CAP_MM: f64 = 0.3;
const CAP_SCATTERS: f64 = 4.0;

/// The cap for a scan of `scatter_mm`.
pub fn cap_mm(scatter_mm: f64) -> f64 {
    (CAP_SCATTERS * scatter_mm).max(MIN_CAP_MM)
}

/// Per point, its distance to `mesh` (`None` beyond `cap`).
fn distances(points: &[Point3], mesh: &TriMesh, cap: f64) -> Result<Vec<Option<f64>>> {
    let q = mesh.to_parry()?;
    Ok(points
        .par_iter()
        .with_min_len(512)
        .map(|p| {
            q.project_local_point_with_max_dist(p, false, cap)
                .map(|pr| (pr.point - p).norm())
        })
        .collect())
}

/// What is compared: the part's template and CAD, the non-burr points and
/// normals in the located part frame, the located pose's TC-NICP mesh.
pub struct Located<'a> {
    pub template: &'a Template,
    pub cad: &'a TriMesh,
    pub points: &'a [Point3],
    pub normals: &'a [Vec3],
    pub mesh: &'a TriMesh,
    /// The points' measurement uncertainty, mm ([`Target::uncertainty_mm`]).
    pub uncertainty_mm: f64,
}

/// The rival (`part_from_located`: the located part frame into the rival's)
/// fitted by TC-NICP like the pose, and the points each fit explains and
/// the other does not.
#[allow(clippy::too_many_arguments)]
pub fn compare(
    l: &Located,
    rival: &str,
    part_from_located: &Iso3,
    spec: &ToleranceSpec,
    p: &DeformParams,
    cap: f64,
    progress: &Progress,
) -> Result<DeformedEvidence> {
    let m = part_from_located;
    let pts: Vec<Point3> = l.points.iter().map(|q| m * q).collect();
    let nrm: Vec<Vec3> = l.normals.iter().map(|n| m.rotation * n).collect();
    let tree = KdTree::new(&pts);
    let target = Target {
        points: &pts,
        normals: &nrm,
        tree: &tree,
        uncertainty_mm: l.uncertainty_mm,
    };
    let d = nicp::fit(l.template, &target, p, Some(spec), None, progress)?;
    let field = Field::new(&l.template.nodes, &d.displacement, p.field_k)?;
    let rival_mesh = field.deform_mesh(l.cad);
    let a = distances(l.points, l.mesh, cap)?;
    let b = distances(&pts, &rival_mesh, cap)?;
    let (mut pose_only, mut rival_only) = (0, 0);
    for (x, y) in a.iter().zip(&b) {
        match (x.is_some(), y.is_some()) {
            (true, false) => pose_only += 1,
            (false, true) => rival_only += 1,
            _ => {}
        }
    }
    let rms = |v: &[Option<f64>]| {
        let w: Vec<f64> = v.iter().flatten().copied().collect();
        (w.iter().map(|x| x * x).sum::<f64>() / w.len().max(1) as f64).sqrt()
    };
    Ok(DeformedEvidence {
        rival: rival.to_string(),
        points: l.points.len(),
        pose_only,
        rival_only,
        cap_mm: cap,
        pose_rmse_mm: rms(&a),
        rival_rmse_mm: rms(&b),
    })
}

/// Where the rigid stage's `evidence` does not tell the pose from its
/// strongest rival clearly ([`decide::clear`]), the two compared after the
/// deformation ([`compare`]; `t_part_from_robot`: the located pose).
pub fn after_deformation(
    evidence: Option<&PoseEvidence>,
    t_part_from_robot: &Iso3,
    located: &Located,
    (spec, p): (&ToleranceSpec, &DeformParams),
    scatter_mm: f64,
    progress: &Progress,
) -> Result<Option<DeformedEvidence>> {
    let Some(e) = evidence.filter(|e| !decide::clear(e)) else {
        return Ok(None);
    };
    progress.report(
        Stage::Deform,
        0.95,
        "the pose against its rival, both deformed",
    );
    // Located part frame -> robot -> the rival's part frame.
    let m = e.rival_pose * t_part_from_robot.inverse();
    compare(located, &e.rival, &m, spec, p, cap_mm(scatter_mm), progress).map(Some)
}
