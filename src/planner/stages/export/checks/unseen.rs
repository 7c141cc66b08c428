//! Why contact points have no scanned wall beside them, in words for
//! `path.on_scanned_wall`: a step in the plane (the only wall is under the
//! flash), or the nearest scan points on another surface.

use crate::planner::algorithms::{section, step_outline};
use crate::planner::geometry::math::Point3;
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
