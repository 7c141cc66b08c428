//! Statistical outlier removal (Zhou 2025 §2.1.1), and the sparse surface
//! it takes out where a scanner looks at a wall at a grazing angle.

use crate::planner::core::error::{Error, Result};
use crate::planner::geometry::cloud::PointCloud;
use crate::planner::geometry::knn_grid::KnnGrid;

/// A point the global rule flags is kept when its mean neighbour distance is
/// at most this many times the median of its neighbours' own: it is no
/// sparser than the surface around it (the local outlier factor's reading,
/// Breunig et al. 2000: about 1 inside a cluster of any density, well over 1
/// for a point standing off it).
pub const LOCAL_RATIO: f64 = 1.5;

/// Each point's mean distance to its `k` nearest neighbours, and the
/// neighbours' indices (the point itself left out).
fn mean_knn(cloud: &PointCloud, k: usize) -> Result<(Vec<f64>, Vec<Vec<usize>>)> {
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
    let both: Vec<(f64, Vec<usize>)> = grid.map_knn(k + 1, |i, nb| {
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
        let mean = d.iter().skip(1).map(|x| x.0).sum::<f64>() / k as f64;
        (mean, d.iter().skip(1).map(|x| x.1).collect())
    });
    Ok(both.into_iter().unzip())
}

/// The global threshold: the mean of the mean distances plus `std_ratio`
/// standard deviations.
fn threshold(mean_d: &[f64], std_ratio: f64) -> f64 {
    let n = mean_d.len() as f64;
    let mu = mean_d.iter().sum::<f64>() / n;
    let sd = (mean_d.iter().map(|d| (d - mu).powi(2)).sum::<f64>() / n).sqrt();
    mu + std_ratio * sd
}

/// Statistical outlier removal: a point is an outlier when the mean distance
/// to its `k` nearest neighbours exceeds the global mean of that distance by
/// more than `std_ratio` standard deviations. Returns the indices kept.
pub fn statistical_outliers(cloud: &PointCloud, k: usize, std_ratio: f64) -> Result<Vec<usize>> {
    let (mean_d, _) = mean_knn(cloud, k)?;
    let thr = threshold(&mean_d, std_ratio);
    Ok((0..cloud.len()).filter(|&i| mean_d[i] <= thr).collect())
}

/// [`statistical_outliers`] and the sparse surface it takes out: of the
/// points over the global threshold, those no sparser than their own
/// neighbours ([`LOCAL_RATIO`]). A scanner leaves a wall it sees at a
/// grazing angle sparser than the faces it looks at; the global rule takes
/// that wall out (3 % of a corpus scan's voxels, nearly all on such walls:
/// their mean distance within 1.07 times their neighbours'), and whatever
/// reads the scanned wall then finds none there. A stray point off the
/// surface stands farther from its neighbours than they stand from theirs.
/// Returns (the indices kept, the indices spared), both ascending.
pub fn outliers_and_spared(
    cloud: &PointCloud,
    k: usize,
    std_ratio: f64,
) -> Result<(Vec<usize>, Vec<usize>)> {
    let (mean_d, nbs) = mean_knn(cloud, k)?;
    let thr = threshold(&mean_d, std_ratio);
    let (mut kept, mut spared) = (Vec::new(), Vec::new());
    for i in 0..cloud.len() {
        if mean_d[i] <= thr {
            kept.push(i);
            continue;
        }
        let mut theirs: Vec<f64> = nbs[i].iter().map(|&j| mean_d[j]).collect();
        theirs.sort_by(f64::total_cmp);
        if theirs
            .get(theirs.len() / 2)
            .is_some_and(|m| mean_d[i] <= LOCAL_RATIO * m)
        {
            spared.push(i);
        }
    }
    Ok((kept, spared))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planner::geometry::math::Point3;

    /// A dense floor (0.5 mm grid), a sparser wall rising from its edge (a
    /// 1 mm grid, as a scanner looking down leaves it) and stray points
    /// 3 mm over the floor.
    fn scene() -> (PointCloud, usize, usize) {
        let mut pts = Vec::new();
        for i in 0..80 {
            for j in 0..80 {
                pts.push(Point3::new(i as f64 * 0.5, j as f64 * 0.5, 0.0));
            }
        }
        let wall_start = pts.len();
        for j in 0..40 {
            for h in 1..20 {
                pts.push(Point3::new(40.0, j as f64, h as f64));
            }
        }
        let stray_start = pts.len();
        for (x, y) in [(10.0, 10.0), (25.0, 5.0), (30.0, 30.0), (5.0, 35.0)] {
            pts.push(Point3::new(x + 0.25, y + 0.25, 3.0));
        }
        (PointCloud::from_points(pts), wall_start, stray_start)
    }

    #[test]
    fn the_sparse_wall_is_kept_and_the_strays_go() {
        let (c, wall, stray) = scene();
        let global = statistical_outliers(&c, 10, 2.0).unwrap();
        let (kept, spared) = outliers_and_spared(&c, 10, 2.0).unwrap();
        assert_eq!(kept, global);
        let spared: Vec<usize> = kept.iter().chain(&spared).copied().collect();
        let wall_kept = |kept: &[usize]| kept.iter().filter(|&&i| i >= wall && i < stray).count();
        let strays_kept = |kept: &[usize]| kept.iter().filter(|&&i| i >= stray).count();
        // The global rule takes the wall out with the strays.
        assert!(wall_kept(&global) < 380, "{}", wall_kept(&global));
        assert_eq!(strays_kept(&global), 0);
        // Spared: the wall stays (its two top corners may go: each has
        // half the neighbours of the wall beside it), the strays still go.
        assert!(wall_kept(&spared) >= 758, "{}", wall_kept(&spared));
        assert_eq!(strays_kept(&spared), 0);
    }
}
