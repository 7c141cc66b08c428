//! Correspondences and their rejection: the nearest target point of each
//! transformed source point within the distance limit, searched on a grid
//! of the target or its k-d tree.

use super::clouds::{Source, Target};
use crate::planner::geometry::knn_grid::KnnGrid;
use crate::planner::geometry::math::{Iso3, Vec3};
use crate::planner::geometry::spatial::Neighbour;
use rayon::prelude::*;

/// Correspondences of the transformed source: (source index, target index,
/// distance), in source order.
pub(super) fn correspond(
    source: &Source,
    t: &Iso3,
    target: &Target,
    max_d: f64,
    max_angle_deg: f64,
    hints: &mut [u32],
    grid: Option<&KnnGrid>,
) -> Vec<(u32, u32, f64)> {
    let normals = match (source.normals, target.normals) {
        (Some(a), Some(b)) if max_angle_deg > 0.0 => Some((a, b, max_angle_deg.to_radians().cos())),
        _ => None,
    };
    source
        .points
        .par_iter()
        .zip(hints)
        .enumerate()
        .filter_map(|(i, (p, hint))| {
            let q = t * p;
            // The nearest is no farther than the last one found for this
            // point (the pose moved a little): bound the search by it.
            let cap = match *hint {
                NO_HINT => max_d,
                h => max_d.min((target.points[h as usize] - q).norm()),
            };
            // The grid where the search cube is a few cells across (nearly
            // always after the first iteration), else the tree.
            let n = match grid {
                Some(g) if cap <= GRID_CELLS * g.cell() as f64 => {
                    g.nearest_capped(&q, cap).map(|i| Neighbour {
                        index: i,
                        dist: (target.points[i] - q).norm(),
                    })
                }
                _ => target.tree.nearest_capped(&q, cap),
            };
            *hint = n.as_ref().map_or(NO_HINT, |n| n.index as u32);
            let n = n?;
            if n.dist > max_d {
                return None;
            }
            if let Some((ns, nt, cos)) = normals {
                let (a, b) = (t.rotation * ns[i], nt[n.index]);
                // Zero normals (degenerate neighbourhoods) never pass.
                if a.dot(&b).abs() < cos * a.norm() * b.norm()
                    || a == Vec3::zeros()
                    || b == Vec3::zeros()
                {
                    return None;
                }
            }
            Some((i as u32, n.index as u32, n.dist))
        })
        .collect()
}

/// The k whose typical k-th neighbour distance sizes a target's grid cells.
pub const TARGET_GRID_K: usize = 16;

/// Searches whose bound reaches farther than this many grid cells use the
/// tree (the grid's cube would hold too many rows).
pub(super) const GRID_CELLS: f64 = 3.0;

/// No correspondence yet (see [`correspond`]'s hints).
pub(super) const NO_HINT: u32 = u32::MAX;

/// Trimming: keeps the closest `fraction` of the correspondences (at least
/// 3), in source order again.
pub(super) fn trim(corr: &mut Vec<(u32, u32, f64)>, fraction: f64) {
    if fraction < 1.0 {
        corr.sort_by(|a, b| a.2.total_cmp(&b.2).then(a.0.cmp(&b.0)));
        corr.truncate(((corr.len() as f64 * fraction).ceil() as usize).max(3));
        corr.sort_by_key(|c| c.0);
    }
}
