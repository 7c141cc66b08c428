//! The deformation's checks: nodes held at their admissible bounds.

use crate::planner::geometry::math::Point3;
use crate::planner::model::params::CheckParams;
use crate::planner::stages::export::checks::check::{
    rescan_remedy, scan_cannot_show, scan_uncertainty_mm, Check,
};
use crate::planner::stages::export::ExportInput;

pub fn deformation(i: &ExportInput, cp: &CheckParams) -> Vec<Check> {
    // Only TC-NICP bounds its nodes by the tolerances themselves (the
    // hybrid's bounds are residual ones about its variant; the others have
    // none): every method's contact points are checked against the
    // tolerances target by target.
    let Some(m) = i
        .deform
        .chosen()
        .filter(|m| m.method == crate::planner::model::method::Method::Tcnicp)
    else {
        return Vec::new();
    };
    let at = &m.deformation.at_bound;
    let share = if at.is_empty() {
        0.0
    } else {
        at.iter().filter(|b| **b).count() as f64 / at.len() as f64
    };
    let c = Check::new(
        "deformation.at_bound",
        "share of template nodes held at their tolerance bound",
        share,
        "<=",
        cp.max_share_at_bound,
        "",
    );
    vec![if c.failed() {
        let bound = held_bound(i, at);
        rescan_remedy(c.detail(causes(i, at)), i.segment, bound, bound)
    } else {
        c
    }]
}

/// The median bound of the nodes held at it, mm (infinite where none is).
fn held_bound(i: &ExportInput, at: &[bool]) -> f64 {
    let nodes = &i.segment.part.template.nodes;
    let mut reach: Vec<f64> = (nodes.iter().zip(at))
        .filter(|(_, b)| **b)
        .map(|(q, _)| i.inputs.tolerances.admissible(q).reach_mm())
        .collect();
    if reach.is_empty() {
        return f64::INFINITY;
    }
    reach.sort_by(f64::total_cmp);
    reach[reach.len() / 2]
}

/// What holds the nodes at their bounds, as far as the plan shows it: the
/// flash (most of them beside the burr plane), the scan's own noise (its
/// uncertainty as large as the bounds), else the pose or the part.
fn causes(i: &ExportInput, at: &[bool]) -> String {
    let seg = i.segment;
    let nodes = &seg.part.template.nodes;
    let held: Vec<&Point3> = (nodes.iter().zip(at))
        .filter(|(_, b)| **b)
        .map(|(q, _)| q)
        .collect();
    let generic = "the data pulls many nodes beyond what the tolerances allow: flash left in the data (B_thr too high?), a wrong pose, or a part out of tolerance";
    if held.is_empty() {
        return generic.to_string();
    }
    // Beside the plane: within the half-height of the file's contact band.
    let band = 0.5 * i.path.params.contact_height_mm;
    let beside = held
        .iter()
        .filter(|q| seg.plane.signed_distance(q).abs() <= band)
        .count();
    let bound = held_bound(i, at);
    let mut words = vec![format!(
        "{} of the {} held lie within {band:.1} mm of the burr plane{}",
        beside,
        held.len(),
        if 2 * beside > held.len() {
            ": flash left in the data (B_thr too high?)"
        } else {
            ""
        }
    )];
    let u = scan_uncertainty_mm(seg);
    if scan_cannot_show(bound, u).is_some() {
        words.push(format!(
            "their bound is {bound:.2} mm (the median) and the scan's uncertainty {u:.2} mm (twice its measured scatter): its noise alone can hold nodes at such a bound, so this scan cannot show whether the part is within its tolerances; a scan whose scatter is under {:.2} mm could",
            bound / 2.0
        ));
    } else if 2 * beside <= held.len() {
        words.push("elsewhere: a wrong pose, or a part out of tolerance".to_string());
    }
    words.join("; ")
}
