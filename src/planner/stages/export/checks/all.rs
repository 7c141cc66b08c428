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
use rayon::prelude::*;

/// Every check of the plan: the families on both cores (each reads the
/// plan alone), in this order.
pub fn evaluate(i: &ExportInput, ep: &ExportParams, cp: &CheckParams) -> Result<Vec<Check>> {
    type Family<'a> = &'a (dyn Fn() -> Vec<Check> + Sync);
    let families: [Family; 6] = [
        &|| localisation(i, cp),
        &|| burr_plane(i, cp),
        &|| path_on_part(i, cp),
        &|| tool(i, ep, cp),
        &|| deformation(i, cp),
        &|| limits(i, ep, cp),
    ];
    let parts: Vec<Vec<Check>> = families.par_iter().map(|f| f()).collect();
    Ok(parts.concat())
}
