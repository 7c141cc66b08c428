//! Why contact points have no scanned wall beside them, in words for
//! `path.on_scanned_wall`: a step in the plane (the only wall is under the
//! flash), or the nearest scan points on another surface.

use crate::planner::algorithms::{section, step_outline};
use crate::planner::geometry::math::{Point3, Vec3};
use crate::planner::geometry::spatial::KdTree;
use crate::planner::stages::export::ExportInput;
use std::f64::consts::FRAC_1_SQRT_2;

/// Of the followed contact points `ks` without the wall (`near`: each one's
/// nearest scan point across the axis, and how far), those whose nearest
/// lies on another surface: its voxel's normal turned more than 45° from
/// the contact point's (a floor, a ledge, a wall across). A path off the
/// real wall would see that wall, turned as the path is.
pub(super) fn elsewhere_note(
    i: &ExportInput,
    near: &[(f64, Option<Point3>)],
    ks: &[usize],
    limit: f64,
) -> String {
    let (path, seg) = (i.path, i.segment);
    let tree = KdTree::new(&seg.data_points);
    let other = (near.iter().zip(ks))
        .filter(|((dist, _), _)| *dist > limit)
        .filter_map(|((_, q), &k)| q.as_ref().zip(path.normal.get(k)))
        .filter(|(q, n)| {
            tree.nearest(q)
                .is_some_and(|nb| seg.data_normals[nb.index].dot(n).abs() < FRAC_1_SQRT_2)
        })
        .count();
    if other == 0 {
        return String::new();
    }
    format!("; for {other} of them the nearest scan point beside them lies on another surface, turned more than 45° from the wall the path follows (a floor, a ledge, a wall across): not this wall, which the scan does not show there")
}

/// Where contact points in `bad` lie beside a face of the nominal CAD in
/// the plane (a step, [`step_outline::beside_step`]): the part steps in
/// there, so the only wall beside the flash stands on the face's far side,
/// under the flash the views look past. Empty where none does.
pub(super) fn step_note(i: &ExportInput, bad: &[usize]) -> String {
    let at: Vec<Point3> = bad
        .iter()
        .filter_map(|&k| i.path.nominal.get(k).copied())
        .collect();
    let Some((n, toward)) = step_outline::beside_step(&i.inputs.cad, &i.path.plane, &at) else {
        return String::new();
    };
    let (face, wall) = if toward {
        ("toward the spindle", "below the plane")
    } else {
        ("away from the spindle", "above the plane")
    };
    format!(
        "; {n} of them beside a face of the CAD in the plane (within {:.1} mm, facing {face}): the part steps in there, so the only wall beside the flash is {wall}, under the flash: a view from {wall} would show it",
        section::COPLANAR_BAND_MM
    )
}

/// A view that would see the wall where the contact points `bad` see none
/// (part frame, from the path's outward normals): among directions round
/// their mean outward normal (its turn ±30°, from 60° below the plane to
/// 60° above it), the one from which the nominal CAD hides the fewest of
/// its wall points 3 mm above and below each (the CAD within 1.5 mm of
/// there), 400 mm off their centre. In the robot frame, with how many it
/// sees; None where none is seen from any.
pub(super) fn missing_view(i: &ExportInput, bad: &[usize]) -> Option<View> {
    use parry3d_f64::query::{PointQuery, Ray, RayCast};
    const STANDOFF_MM: f64 = 400.0;
    const SIDE_MM: f64 = 3.0;
    const ON_WALL_MM: f64 = 1.5;
    let path = i.path;
    let a = path.axis();
    let pts: Vec<(Point3, Vec3)> = (bad.iter())
        .filter_map(|&k| Some((*path.contact.get(k)?, *path.normal.get(k)?)))
        .collect();
    if pts.is_empty() {
        return None;
    }
    let centre = pts.iter().fold(Vec3::zeros(), |s, (p, _)| s + p.coords) / pts.len() as f64;
    let out = pts.iter().fold(Vec3::zeros(), |s, (_, n)| s + n);
    let out = (out - a * out.dot(&a)).try_normalize(1e-9)?;
    let side = a.cross(&out);
    let cad = &i.segment.part.cad_query;
    // The CAD's wall 3 mm above and below each (none where the CAD has no
    // wall there: a step's face ends at the plane).
    let walls: Vec<(Vec<Point3>, Vec3)> = (pts.iter())
        .map(|(p, n)| {
            let on: Vec<Point3> = [SIDE_MM, -SIDE_MM]
                .iter()
                .map(|h| p + a * *h)
                .map(|q| (q, cad.project_local_point(&q, true).point))
                .filter(|(q, w)| (w - q).norm() <= ON_WALL_MM)
                .map(|(_, w)| w)
                .collect();
            (on, *n)
        })
        .collect();
    let seen_from = |v: &Point3| -> usize {
        (walls.iter())
            .filter(|(on, n)| {
                on.iter().any(|w| {
                    let d = v - w;
                    let dist = d.norm();
                    n.dot(&d) > 0.2 * dist
                        && cad
                            .cast_local_ray(&Ray::new(w + n * 0.5, d / dist), dist, true)
                            .is_none()
                })
            })
            .count()
    };
    let mut best: Option<(usize, Point3, f64)> = None;
    for turn in [0.0f64, -30.0, 30.0] {
        // Off the plane first: a view along it looks at the flash's edge.
        for elev in [20.0f64, -20.0, 40.0, -40.0, 60.0, -60.0, 0.0] {
            let (t, e) = (turn.to_radians(), elev.to_radians());
            let dir = (out * t.cos() + side * t.sin()) * e.cos() + a * e.sin();
            let v = Point3::from(centre + dir * STANDOFF_MM);
            let n = seen_from(&v);
            if best.as_ref().is_none_or(|b| n > b.0) {
                best = Some((n, v, elev));
            }
        }
    }
    let (n, v, elev) = best.filter(|b| b.0 > 0)?;
    let to_robot = path.t_robot_from_part;
    let (v, c) = (to_robot * v, to_robot * Point3::from(centre));
    Some(View {
        eye: v,
        look_at: c,
        elevation_deg: elev,
        seen: n,
        of: pts.len(),
        spacing_mm: i.segment.sampling.map_or(f64::NAN, |s| s.spacing_mm),
    })
}

/// A scanner pose that would see what the scan lacks (robot frame, mm).
pub(super) struct View {
    pub eye: Point3,
    pub look_at: Point3,
    /// Above (+) or below (-) the burr plane, degrees.
    pub elevation_deg: f64,
    /// Contact points whose wall it sees, of those that see none.
    pub seen: usize,
    pub of: usize,
    /// The present scan's measured spacing, mm: the new view needs as fine.
    pub spacing_mm: f64,
}

impl View {
    /// The remedy: machine-readable, and in words.
    pub fn remedy(&self) -> (crate::planner::model::remedy::Action, String) {
        let (v, c, e) = (self.eye, self.look_at, self.elevation_deg);
        let (where_, e) = if e < 0.0 { ("below", -e) } else { ("above", e) };
        let spacing = if self.spacing_mm.is_finite() {
            format!(
                ", at {:.2} mm spacing or finer (this scan's)",
                self.spacing_mm
            )
        } else {
            String::new()
        };
        (
            crate::planner::model::remedy::Action::AddView {
                eye_mm: [v.x, v.y, v.z],
                look_at_mm: [c.x, c.y, c.z],
                spacing_mm: self.spacing_mm,
            },
            format!(
                "add a view from ({:.0}, {:.0}, {:.0}) mm in the robot frame toward ({:.0}, {:.0}, {:.0}), {e:.0}° {where_} the plane{spacing}: from there the wall 3 mm above or below {} of these {} contact points is in sight past the CAD",
                v.x, v.y, v.z, c.x, c.y, c.z, self.seen, self.of
            ),
        )
    }
}
