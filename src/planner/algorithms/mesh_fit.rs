//! How well a deformed CAD fits the scan: the RMS distance of the scan
//! points to the mesh (Zhou 2025 Table 2's point-cloud RMSE), over the
//! points within a limit, and the share within it.

use crate::planner::core::error::Result;
use crate::planner::geometry::math::Point3;
use crate::planner::geometry::mesh::TriMesh;
use parry3d_f64::query::PointQuery;
use rayon::prelude::*;

/// RMS distance of `points` to `mesh`, over those within `limit_mm`.
pub fn pointcloud_rmse(points: &[Point3], mesh: &TriMesh, limit_mm: f64) -> Result<(f64, f64)> {
    Ok(pointcloud_rmse_to(points, &mesh.to_parry()?, limit_mm))
}

/// [`pointcloud_rmse`] against a mesh already indexed for queries.
pub fn pointcloud_rmse_to(
    points: &[Point3],
    q: &parry3d_f64::shape::TriMesh,
    limit_mm: f64,
) -> (f64, f64) {
    let d: Vec<Option<f64>> = points
        .par_iter()
        .with_min_len(512)
        .map(|p| {
            q.project_local_point_with_max_dist(p, false, limit_mm)
                .map(|pr| (pr.point - p).norm())
        })
        .collect();
    let within: Vec<f64> = d.into_iter().flatten().collect();
    if within.is_empty() {
        return (f64::NAN, 0.0);
    }
    let rmse = (within.iter().map(|x| x * x).sum::<f64>() / within.len() as f64).sqrt();
    (rmse, within.len() as f64 / points.len().max(1) as f64)
}
