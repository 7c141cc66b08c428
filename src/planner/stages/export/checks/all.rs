//! Every check of the plan, family by family.

use crate::planner::core::error::Result;
use crate::planner::model::params::{CheckParams, ExportParams};
use crate::planner::stages::export::checks::check::Check;
use crate::planner::stages::export::checks::deformation::deformation;
use crate::planner::stages::export::checks::limits::limits;
use crate::planner::stages::export::checks::localisation::localisation;
use crate::planner::stages::export::checks::path::path_on_part;
use crate::planner::stages::export::checks::plane::burr_plane;
use crate::planner::stages::export::checks::tool::tool;
use crate::planner::stages::export::ExportInput;

/// Every check of the plan.
pub fn evaluate(i: &ExportInput, ep: &ExportParams, cp: &CheckParams) -> Result<Vec<Check>> {
    let mut out = feed_free(i, ep, cp);
    out.extend(feed_bound(i, ep, cp));
    Ok(out)
}

/// The checks that do not read the feed stage's output (the first of
/// [`evaluate`]'s, in its order): kept across an edit of the feeds.
pub fn feed_free(i: &ExportInput, ep: &ExportParams, cp: &CheckParams) -> Vec<Check> {
    let mut out = localisation(i, cp);
    out.extend(burr_plane(i, cp));
    out.extend(path_on_part(i, cp));
    out.extend(tool(i, ep, cp));
    out.extend(deformation(i, cp));
    out
}

/// The checks that read the feeds (the last of [`evaluate`]'s).
pub fn feed_bound(i: &ExportInput, ep: &ExportParams, cp: &CheckParams) -> Vec<Check> {
    limits(i, ep, cp)
}
