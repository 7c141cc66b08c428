//! The burr plane turned parallel to the flash's flat faces: flash grows in
//! the mould's parting gap, so its top faces give the plane's tilt better
//! than the operator's clicks do.

use crate::planner::geometry::math::{Plane, Point3, Vec3};
use serde::Serialize;

/// What the flash did to the burr plane.
#[derive(Debug, Clone, Serialize)]
pub struct PlaneRefinement {
    pub applied: bool,
    /// Flash points on faces parallel to the plane that the fit used.
    pub flash_points: usize,
    /// Angle between the fitted and the refined normal, degrees.
    pub tilt_change_deg: f64,
    /// RMS distance of those points to their plane, mm.
    pub rms_mm: f64,
    pub note: String,
}

/// Flash grows in the mould's parting gap, so its flat faces are parallel
/// to the parting plane. Five clicks fix the plane's height well but its
/// tilt poorly (0.2 mm of click error over 100 mm is a tenth of a degree,
/// and the scan near the clicks adds little: the flash covers the wall
/// there). The burr points whose normals lie within 15° of the plane's
/// normal (the flash's top faces, thousands of points over the whole
/// contour) give the tilt: a least-squares plane, refitted once without its
/// 3-sigma outliers. The refined plane has that normal and passes through
/// the fitted plane at the picks' centroid. Fewer than 200 such points, or
/// ones that span less than half the picks' extent, leave the plane as
/// fitted.
pub fn refine_plane_on_flash(
    fitted: &Plane,
    picks: &[Point3],
    flash: &[(Point3, Vec3)],
) -> (Plane, PlaneRefinement) {
    let n0 = fitted.normal.into_inner();
    let cos = 15f64.to_radians().cos();
    let pts: Vec<Point3> = flash
        .iter()
        .filter(|(_, n)| n.dot(&n0).abs() >= cos)
        .map(|(p, _)| *p)
        .collect();
    let keep = |note: &str, k: usize| {
        (
            *fitted,
            PlaneRefinement {
                applied: false,
                flash_points: k,
                tilt_change_deg: 0.0,
                rms_mm: f64::NAN,
                note: note.into(),
            },
        )
    };
    if pts.len() < 200 || picks.len() < 3 {
        return keep(
            "too few flash points on faces parallel to the plane",
            pts.len(),
        );
    }
    let spread = |v: &[Point3]| {
        crate::planner::geometry::math::Aabb::from_points(v.iter()).map_or(0.0, |b| b.diagonal())
    };
    if spread(&pts) < 0.5 * spread(picks) {
        return keep(
            "the flash's flat faces span too little of the part",
            pts.len(),
        );
    }
    let Ok((mut pl, mut rms)) = Plane::fit(&pts) else {
        return keep("the flash points do not define a plane", pts.len());
    };
    let inliers: Vec<Point3> = pts
        .iter()
        .filter(|p| pl.signed_distance(p).abs() <= 3.0 * rms.max(1e-6))
        .copied()
        .collect();
    if let Ok((p2, r2)) = Plane::fit(&inliers) {
        pl = p2;
        rms = r2;
    }
    let mut n = pl.normal.into_inner();
    if n.dot(&n0) < 0.0 {
        n = -n;
    }
    let c = picks.iter().fold(Vec3::zeros(), |a, p| a + p.coords) / picks.len() as f64;
    let at = fitted.project(&Point3::from(c));
    let Ok(refined) = Plane::from_point_normal(&at, &n) else {
        return keep("degenerate normal", pts.len());
    };
    (
        refined,
        PlaneRefinement {
            applied: true,
            flash_points: inliers.len(),
            tilt_change_deg: n.angle(&n0).to_degrees(),
            rms_mm: rms,
            note: String::new(),
        },
    )
}

/// The band points labelled burr (`band`: scan indices, `burr`: per band
/// point), as (point, normal) of `scan_pts` and `band_normals`.
pub fn flash_points(
    band: &[u32],
    burr: &[bool],
    scan_pts: &[Point3],
    band_normals: &[Vec3],
) -> Vec<(Point3, Vec3)> {
    band.iter()
        .zip(burr)
        .zip(band_normals)
        .filter(|((_, &b), _)| b)
        .map(|((&i, _), n)| (scan_pts[i as usize], *n))
        .collect()
}
