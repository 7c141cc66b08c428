//! The deformation's checks: nodes held at their admissible bounds.

use crate::planner::model::params::CheckParams;
use crate::planner::stages::export::checks::check::Check;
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
        c.detail("the data pulls many nodes beyond what the tolerances allow: flash left in the data (B_thr too high?), a wrong pose, or a part out of tolerance")
    } else {
        c
    }]
}
