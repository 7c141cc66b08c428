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
    /// How far along the plane's normal a click may land from the parting
    /// line, mm (half the inlier distance): what the picks' tilt is judged
    /// with ([`PickSpread`]).
    pub pick_accuracy_mm: f64,
    /// The most the tilt the picks leave open may move the plane at the
    /// ends of their span, mm (the segmentation band's half-width: a plane
    /// off by more misses the flash there).
    pub max_lever_mm: f64,
}

impl Default for PlaneFitParams {
    fn default() -> Self {
        PlaneFitParams {
            pick_distance_mm: 1.0,
            refine_radius_mm: 4.0,
            refine_distance_mm: 0.5,
            up: [0.0, 0.0, 1.0],
            pick_accuracy_mm: 0.5,
            max_lever_mm: 3.0,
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
    /// RMS distance of the picks RANSAC kept to the plane, mm: the pick
    /// RMS the panel shows and the export gate checks.
    pub pick_rms_mm: f64,
    /// How well the kept picks fix the plane's tilt.
    pub spread: PickSpread,
}

/// How the picks lie in their plane, and how well they fix its tilt. Picks
/// along a line (a short arc, one straight edge) leave the tilt about that
/// line open: with each pick off by `accuracy_mm`, the plane may turn by
/// `tilt_deg` about it, which moves the plane by `lever_mm` at the ends of
/// the picks' span.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PickSpread {
    /// Half the picks' span along the line through them, mm.
    pub along_mm: f64,
    /// Half the range of their distances across that line (in the plane), mm.
    pub across_mm: f64,
    /// The accuracy the tilt is judged with, mm.
    pub accuracy_mm: f64,
    pub tilt_deg: f64,
    pub lever_mm: f64,
    /// The limit `lever_mm` is held to, mm.
    pub max_lever_mm: f64,
}

impl PickSpread {
    /// The spread of `picks` in `plane`.
    pub fn of(picks: &[Point3], plane: &Plane, p: &PlaneFitParams) -> PickSpread {
        let n = plane.normal.into_inner();
        let c = picks.iter().fold(Vec3::zeros(), |a, q| a + q.coords) / picks.len().max(1) as f64;
        // The in-plane direction of the largest spread.
        let (u0, v0) = crate::planner::geometry::math::plane_basis(&n);
        let (mut suu, mut suv, mut svv) = (0.0, 0.0, 0.0);
        for q in picks {
            let d = q.coords - c;
            let (a, b) = (d.dot(&u0), d.dot(&v0));
            (suu, suv, svv) = (suu + a * a, suv + a * b, svv + b * b);
        }
        let angle = 0.5 * (2.0 * suv).atan2(suu - svv);
        let u = u0 * angle.cos() + v0 * angle.sin();
        let v = n.cross(&u);
        let half_range = |dir: &Vec3| {
            let (lo, hi) = picks
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), q| {
                    let t = (q.coords - c).dot(dir);
                    (lo.min(t), hi.max(t))
                });
            if lo.is_finite() {
                0.5 * (hi - lo)
            } else {
                0.0
            }
        };
        let (along_mm, across_mm) = (half_range(&u), half_range(&v));
        let accuracy_mm = p.pick_accuracy_mm.max(0.0);
        let tilt = if across_mm > 0.0 {
            (accuracy_mm / across_mm).atan()
        } else {
            std::f64::consts::FRAC_PI_2
        };
        PickSpread {
            along_mm,
            across_mm,
            accuracy_mm,
            tilt_deg: tilt.to_degrees(),
            lever_mm: if across_mm > 0.0 {
                accuracy_mm * along_mm / across_mm
            } else {
                f64::INFINITY
            },
            max_lever_mm: p.max_lever_mm,
        }
    }

    /// Whether the picks fix the tilt well enough.
    pub fn fixes_tilt(&self) -> bool {
        self.lever_mm <= self.max_lever_mm
    }

    /// What is wrong and what to do, where the picks do not fix the tilt.
    pub fn problem(&self) -> Option<String> {
        if self.fixes_tilt() {
            return None;
        }
        Some(format!(
            "the picks lie nearly along one line ({:.1} mm along it, only {:.1} mm across it): a pick off by {} mm could tilt the plane by {:.1} deg about that line and move it {:.1} mm at the picks' ends (at most {} mm, the band's half-width); pick one more point on the parting line across the part, far from the line through the others",
            2.0 * self.along_mm,
            2.0 * self.across_mm,
            self.accuracy_mm,
            self.tilt_deg,
            self.lever_mm,
            self.max_lever_mm,
        ))
    }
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
        return Err(Error::waiting(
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
    // The scan joins only where it agrees with the picks: a refined plane
    // that moves a kept pick farther than the inlier distance (scan points
    // of a wall beside picks that leave the tilt open) is not used.
    let mut scan_points = 0;
    if let (Some(scan), true) = (scan, p.refine_radius_mm > 0.0) {
        if let Some((f, near, all)) = refine_on_scan(plane, &inlier_picks, scan, p) {
            let agrees = inlier_picks
                .iter()
                .all(|q| f.signed_distance(q).abs() <= tol);
            if agrees {
                (plane, scan_points, used) = (f, near, all);
            }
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
    let pick_rms_mm = (inlier_picks
        .iter()
        .map(|q| plane.signed_distance(q).powi(2))
        .sum::<f64>()
        / inlier_picks.len().max(1) as f64)
        .sqrt();
    let spread = PickSpread::of(&inlier_picks, &plane, p);
    Ok(BurrPlaneFit {
        pick_rms_mm,
        spread,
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
        return Err(Error::waiting(format!(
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
        return Err(Error::waiting(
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

    /// Picks on an arc of the foot of a pipe (radius 44.45 mm, the weld
    /// case's) standing on a plate at z = 0, with 0.3 mm of click noise; the
    /// scan has the plate and the pipe's wall.
    fn pipe_foot(r: &mut Rng, arc_deg: f64, n: usize) -> (Vec<Point3>, Vec<Point3>) {
        let rad = 44.45;
        let picks = (0..n)
            .map(|k| {
                let a = (arc_deg * (k as f64 / (n - 1) as f64 - 0.5)).to_radians();
                Point3::new(rad * a.cos(), rad * a.sin(), r.normal() * 0.3)
            })
            .collect();
        let mut scan = Vec::new();
        for _ in 0..30_000 {
            let (x, y) = (r.range(-80.0, 80.0), r.range(-80.0, 80.0));
            if x.hypot(y) > rad {
                scan.push(Point3::new(x, y, r.normal() * 0.05));
            }
            let a = r.range(0.0, std::f64::consts::TAU);
            scan.push(Point3::new(
                rad * a.cos(),
                rad * a.sin(),
                r.range(0.0, 60.0),
            ));
        }
        (picks, scan)
    }

    #[test]
    fn picks_on_a_short_arc_leave_the_tilt_open_until_one_is_picked_across() {
        let p = PlaneFitParams::default();
        let mut r = Rng::new(11);
        // A 54 deg arc: the tilt about the chord is open (issue 37: the
        // wall's points turned such a plane vertical).
        let (mut picks, scan) = pipe_foot(&mut r, 54.0, 5);
        let tree = KdTree::new(&scan);
        let f = fit_burr_plane(&picks, Some((&scan, &tree)), &p).unwrap();
        let m = f.spread.problem().expect("a 54 deg arc is refused");
        assert!(m.contains("across the part"), "{m}");
        assert!(f.spread.lever_mm > p.max_lever_mm, "{:?}", f.spread);
        // One more pick on the far side of the pipe: the plane is fixed,
        // and it is the plate's.
        picks.push(Point3::new(-44.45, 0.0, 0.1));
        let f = fit_burr_plane(&picks, Some((&scan, &tree)), &p).unwrap();
        assert!(f.spread.problem().is_none(), "{:?}", f.spread);
        let tilt = f.plane.normal.angle(&Vec3::z()).to_degrees();
        assert!(tilt < 0.5, "tilt {tilt} deg");
        assert!(f.pick_residuals_mm.iter().all(|d| d.abs() < 1.0));
        // A 96 deg arc fixes it on its own.
        let (picks, _) = pipe_foot(&mut r, 96.0, 5);
        let f = fit_burr_plane(&picks, Some((&scan, &tree)), &p).unwrap();
        assert!(f.spread.fixes_tilt(), "{:?}", f.spread);
        assert!(f.plane.normal.angle(&Vec3::z()).to_degrees() < 2.0);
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
