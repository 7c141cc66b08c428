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
    let mut out = localisation(i, cp);
    out.extend(burr_plane(i, cp));
    out.extend(path_on_part(i, cp));
    out.extend(tool(i, ep, cp));
    out.extend(deformation(i, cp));
    out.extend(limits(i, ep, cp));
    Ok(out)
}
