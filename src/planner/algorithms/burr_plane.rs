//! The burr growth (parting) plane from points the operator clicks (Zhou,
//! Sun, Luo 2025, §2.1.1): RANSAC over the picks, then least squares on the
//! scan points near the picks that lie near the plane.

use crate::planner::core::error::{Error, Result};
use crate::planner::geometry::math::{Plane, Point3, Vec3};
use crate::planner::geometry::spatial::KdTree;
use serde::{Deserialize, Serialize};

/// Parameters of the burr-plane fit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlaneFitParams {
    /// A pick within this distance of a candidate plane is an inlier, mm.
    pub pick_distance_mm: f64,
    /// Scan points within this distance of an inlier pick take part in the
    /// refinement, mm (0: picks only).
    pub refine_radius_mm: f64,
    /// ... if they lie this close to the plane, mm.
    pub refine_distance_mm: f64,
    /// The normal is turned to point along this side (robot +Z by default).
    pub up: [f64; 3],
}

impl Default for PlaneFitParams {
    fn default() -> Self {
        PlaneFitParams {
            pick_distance_mm: 1.0,
            refine_radius_mm: 4.0,
            refine_distance_mm: 0.5,
            up: [0.0, 0.0, 1.0],
        }
    }
}

/// The fitted plane and how well it fits.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BurrPlaneFit {
    pub plane: Plane,
    /// Signed distance of every pick to the plane, mm.
    pub pick_residuals_mm: Vec<f64>,
    /// Which picks RANSAC kept.
    pub pick_inliers: Vec<bool>,
    /// RMS distance of the points the final fit used, mm.
    pub rms_mm: f64,
    /// Scan points used in the refinement.
    pub scan_points: usize,
}

/// Fits the burr plane. Fewer than 3 picks, (nearly) collinear picks, or
/// picks of which fewer than half (and fewer than 3) lie on one plane give a
/// clear error (RANSAC must keep more than half of them). Three picks alone fit exactly (no scan given, or none near).
pub fn fit_burr_plane(
    picks: &[Point3],
    scan: Option<(&[Point3], &KdTree)>,
    p: &PlaneFitParams,
) -> Result<BurrPlaneFit> {
    let n = picks.len();
    let extent = check_picks(picks)?;
    let up = Vec3::from(p.up)
        .try_normalize(1e-12)
        .unwrap_or_else(Vec3::z);
    // RANSAC: every triple (the picks are few), most inliers, then the
    // smallest squared residual.
    let tol = p.pick_distance_mm.max(1e-9);
    let best = best_triple(picks, extent, tol);
    let Some((k, _, pl)) = best else {
        return Err(Error::invalid(
            "the picked points are (nearly) collinear: they do not define a plane; pick points spread around the part's parting line",
        ));
    };
    if n > 3 && 2 * k <= n {
        return Err(Error::invalid(format!(
            "the picked points do not lie on one plane: at best {k} of {n} are within {tol} mm of a plane; remove stray picks or pick on the parting line only"
        )));
    }
    let inliers: Vec<bool> = picks
        .iter()
        .map(|q| pl.signed_distance(q).abs() <= tol)
        .collect();
    let inlier_picks: Vec<Point3> = picks
        .iter()
        .zip(&inliers)
        .filter(|(_, &i)| i)
        .map(|(q, _)| *q)
        .collect();
    let mut used = inlier_picks.clone();
    let mut plane = if used.len() > 3 {
        Plane::fit(&used).map(|f| f.0).unwrap_or(pl)
    } else {
        pl
    };
    // Refinement on the scan near the picks (twice: the second pass with
    // the refined plane).
    let mut scan_points = 0;
    if let (Some(scan), true) = (scan, p.refine_radius_mm > 0.0) {
        if let Some((f, near, all)) = refine_on_scan(plane, &inlier_picks, scan, p) {
            (plane, scan_points, used) = (f, near, all);
        }
    }
    if plane.normal.dot(&up) < 0.0 {
        plane = plane.flipped();
    }
    let rms_mm = (used
        .iter()
        .map(|q| plane.signed_distance(q).powi(2))
        .sum::<f64>()
        / used.len().max(1) as f64)
        .sqrt();
    Ok(BurrPlaneFit {
        pick_residuals_mm: picks.iter().map(|q| plane.signed_distance(q)).collect(),
        pick_inliers: inliers,
        rms_mm,
        scan_points,
        plane,
    })
}

/// At least 3 finite picks that do not coincide; returns their largest
/// distance apart.
fn check_picks(picks: &[Point3]) -> Result<f64> {
    let n = picks.len();
    if n < 3 {
        return Err(Error::invalid(format!(
            "the burr plane needs at least 3 picked points on the parting line, there {} {n} (Ctrl+click them on the scan in the app; burr_plane_points in the job file)",
            if n == 1 { "is" } else { "are" }
        )));
    }
    if let Some(i) = picks
        .iter()
        .position(|q| !q.coords.iter().all(|v| v.is_finite()))
    {
        return Err(Error::invalid(format!(
            "pick {} is not a finite point",
            i + 1
        )));
    }
    let extent = picks
        .iter()
        .flat_map(|a| picks.iter().map(move |b| (a - b).norm()))
        .fold(0.0, f64::max);
    if extent < 1e-6 {
        return Err(Error::invalid(
            "the picked points coincide: pick points spread along the parting line",
        ));
    }
    Ok(extent)
}

/// RANSAC over every triple of picks (they are few; at most 20 000
/// triples): the plane with the most picks within `tol`, then the
/// smallest squared residual (inliers, squared residual sum, plane).
fn best_triple(picks: &[Point3], extent: f64, tol: f64) -> Option<(usize, f64, Plane)> {
    let n = picks.len();
    let mut best: Option<(usize, f64, Plane)> = None;
    let max_triples = 20_000usize;
    let mut tried = 0;
    'outer: for a in 0..n {
        for b in a + 1..n {
            for c in b + 1..n {
                tried += 1;
                if tried > max_triples {
                    break 'outer;
                }
                let nrm = (picks[b] - picks[a]).cross(&(picks[c] - picks[a]));
                // Skip near-collinear triples (area tiny against the spread).
                if nrm.norm() < 1e-3 * extent * extent {
                    continue;
                }
                let Ok(pl) = Plane::from_point_normal(&picks[a], &nrm) else {
                    continue;
                };
                let (mut k, mut sq) = (0usize, 0.0);
                for q in picks {
                    let d = pl.signed_distance(q);
                    if d.abs() <= tol {
                        k += 1;
                        sq += d * d;
                    }
                }
                if best
                    .as_ref()
                    .is_none_or(|(bk, bs, _)| k > *bk || (k == *bk && sq < *bs))
                {
                    best = Some((k, sq, pl));
                }
            }
        }
    }
    best
}

/// The plane refitted to the picks and the scan points near them (within
/// `refine_radius_mm` of a pick and `refine_distance_mm` of the plane),
/// twice, the second pass with the refined plane: the plane, how many scan
/// points it used and every point of the fit; `None` where the first pass
/// finds fewer than 10 points or the fit fails.
fn refine_on_scan(
    mut plane: Plane,
    inlier_picks: &[Point3],
    (pts, tree): (&[Point3], &KdTree),
    p: &PlaneFitParams,
) -> Option<(Plane, usize, Vec<Point3>)> {
    let mut out = None;
    for _ in 0..2 {
        let mut near: Vec<usize> = Vec::new();
        for q in inlier_picks {
            for nb in tree.radius(q, p.refine_radius_mm) {
                if plane.signed_distance(&pts[nb.index]).abs() <= p.refine_distance_mm {
                    near.push(nb.index);
                }
            }
        }
        near.sort_unstable();
        near.dedup();
        if near.len() < 10 {
            break;
        }
        let mut all = inlier_picks.to_vec();
        all.extend(near.iter().map(|&i| pts[i]));
        match Plane::fit(&all) {
            Ok((f, _)) => {
                plane = f;
                out = Some((f, near.len(), all));
            }
            Err(_) => break,
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planner::core::rng::Rng;

    fn on_plane(r: &mut Rng, n: usize, normal: Vec3, d: f64, noise: f64) -> Vec<Point3> {
        let (u, v) = crate::planner::geometry::math::plane_basis(&normal);
        (0..n)
            .map(|_| {
                let p = u * r.range(-80.0, 80.0) + v * r.range(-50.0, 50.0) + normal * d;
                Point3::from(p + normal * r.normal() * noise)
            })
            .collect()
    }

    #[test]
    fn three_picks_fit_exactly_and_the_normal_points_up() {
        let picks = [
            Point3::new(0.0, 0.0, 10.0),
            Point3::new(100.0, 0.0, 12.0),
            Point3::new(0.0, 50.0, 9.0),
        ];
        let f = fit_burr_plane(&picks, None, &PlaneFitParams::default()).unwrap();
        assert!(f.pick_residuals_mm.iter().all(|d| d.abs() < 1e-9));
        assert!(f.plane.normal.z > 0.0 && f.rms_mm < 1e-9);
        let mut rev = picks;
        rev.reverse();
        let g = fit_burr_plane(&rev, None, &PlaneFitParams::default()).unwrap();
        assert!((g.plane.normal.into_inner() - f.plane.normal.into_inner()).norm() < 1e-9);
    }

    #[test]
    fn a_stray_pick_is_dropped_and_the_scan_refines_the_plane() {
        let mut r = Rng::new(3);
        let normal = Vec3::new(0.05, -0.03, 1.0).normalize();
        // Picks with 0.3 mm of click noise, one stray 8 mm off.
        let mut picks = on_plane(&mut r, 6, normal, 120.0, 0.3);
        picks.push(picks[0] + normal * 8.0 + Vec3::new(30.0, 0.0, 0.0));
        // Dense scan points on the true plane (0.02 mm noise).
        let scan = on_plane(&mut r, 40_000, normal, 120.0, 0.02);
        let tree = KdTree::new(&scan);
        let f = fit_burr_plane(&picks, Some((&scan, &tree)), &PlaneFitParams::default()).unwrap();
        assert_eq!(f.pick_inliers.iter().filter(|&&i| !i).count(), 1);
        assert!(!f.pick_inliers[6]);
        assert!(f.scan_points > 100, "{}", f.scan_points);
        let ang = f.plane.normal.angle(&normal).to_degrees();
        let picks_only = fit_burr_plane(&picks, None, &PlaneFitParams::default()).unwrap();
        let ang_picks = picks_only.plane.normal.angle(&normal).to_degrees();
        assert!(
            ang < 0.05 && ang < ang_picks,
            "refined {ang} deg vs picks only {ang_picks} deg"
        );
        assert!(f.plane.signed_distance(&Point3::from(normal * 120.0)).abs() < 0.02);
    }

    #[test]
    fn too_few_collinear_or_scattered_picks_are_named() {
        let p = PlaneFitParams::default();
        let e =
            fit_burr_plane(&[Point3::origin(), Point3::new(1.0, 0.0, 0.0)], None, &p).unwrap_err();
        assert!(e.to_string().contains("at least 3"), "{e}");
        let line: Vec<Point3> = (0..5)
            .map(|i| Point3::new(i as f64 * 10.0, 2.0 * i as f64, 0.0))
            .collect();
        let e = fit_burr_plane(&line, None, &p).unwrap_err();
        assert!(e.to_string().contains("collinear"), "{e}");
        // The corners of a cube: no plane holds more than half of them.
        let scattered: Vec<Point3> = (0..8)
            .map(|i| {
                Point3::new(
                    100.0 * (i & 1) as f64,
                    100.0 * ((i >> 1) & 1) as f64,
                    100.0 * (i >> 2) as f64,
                )
            })
            .collect();
        let e = fit_burr_plane(&scattered, None, &p).unwrap_err();
        assert!(e.to_string().contains("do not lie on one plane"), "{e}");
        let e = fit_burr_plane(&[Point3::origin(); 4], None, &p).unwrap_err();
        assert!(e.to_string().contains("coincide"), "{e}");
        let nan = [
            Point3::origin(),
            Point3::new(1.0, 0.0, 0.0),
            Point3::new(0.0, f64::NAN, 0.0),
        ];
        assert!(fit_burr_plane(&nan, None, &p).is_err());
    }
}
