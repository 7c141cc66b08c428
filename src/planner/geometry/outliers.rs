//! Statistical outlier removal (Zhou 2025 §2.1.1).

use crate::planner::core::error::{Error, Result};
use crate::planner::geometry::cloud::PointCloud;
use crate::planner::geometry::knn_grid::KnnGrid;

/// Statistical outlier removal: a point is an outlier when the mean distance
/// to its `k` nearest neighbours exceeds the global mean of that distance by
/// more than `std_ratio` standard deviations. Returns the indices kept.
pub fn statistical_outliers(cloud: &PointCloud, k: usize, std_ratio: f64) -> Result<Vec<usize>> {
    if k == 0 || cloud.len() <= k {
        return Err(Error::invalid(format!(
            "outlier removal needs more than k = {k} points, the cloud has {}",
            cloud.len()
        )));
    }
    let pts = &cloud.points;
    let grid = KnnGrid::new(pts, k + 1).ok_or_else(|| {
        Error::invalid(
            "outlier removal needs finite coordinates: the cloud has a NaN or infinite point, or spans more than 1e38 mm",
        )
    })?;
    let mean_d: Vec<f64> = grid.map_knn(k + 1, |i, nb| {
        let p = &pts[i];
        // Exact distances, in order (the f32 order but for near-ties), the
        // first being the point itself.
        let mut d: Vec<(f64, usize)> = nb
            .iter()
            .map(|&(_, slot)| {
                let j = grid.slot_index(slot as usize);
                ((pts[j] - p).norm(), j)
            })
            .collect();
        if d.windows(2).any(|w| w[0].0 > w[1].0) {
            d.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        }
        d.iter().skip(1).map(|x| x.0).sum::<f64>() / k as f64
    });
    let n = mean_d.len() as f64;
    let mu = mean_d.iter().sum::<f64>() / n;
    let sd = (mean_d.iter().map(|d| (d - mu).powi(2)).sum::<f64>() / n).sqrt();
    let thr = mu + std_ratio * sd;
    Ok((0..cloud.len()).filter(|&i| mean_d[i] <= thr).collect())
}
