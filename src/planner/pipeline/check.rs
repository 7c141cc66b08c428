//! Every parameter of a job against its range and the machine's memory,
//! before any stage works.

use crate::planner::core::error::Error;
use crate::planner::core::Stage;
use crate::planner::model::budget;
use crate::planner::model::job::Job;
use crate::planner::model::ranges;
use crate::planner::stages::inputs::Inputs;

/// Every parameter of the job against its range: the first one out of
/// range, with its stage and a message naming its key, its value and the
/// range. The CLI calls it as the job loads, before any file is read;
/// [`Pipeline::run`] on every run (every app edit), after the inputs and
/// before any stage works.
pub fn check_params(job: &Job) -> std::result::Result<(), (Stage, String)> {
    let p = &job.params;
    ranges::check(p)?;
    let at = |stage: Stage| move |e: Error| (stage, e.to_string());
    crate::planner::algorithms::localise::pairs::validate(&p.rigid.point_pairs)
        .map_err(at(Stage::Rigid))?;
    crate::planner::stages::path::validate(&p.path).map_err(at(Stage::Path))?;
    crate::planner::stages::heights::validate(&p.heights).map_err(at(Stage::Heights))?;
    crate::planner::stages::feed::validate(&p.feed).map_err(at(Stage::Feed))?;
    crate::planner::stages::export::validate(&p.export).map_err(at(Stage::Export))?;
    if let Some(t) = p.path.tools.iter().find(|t| t.name == p.export.tool_name) {
        return Err((
            Stage::Path,
            format!(
                "path parameters: tools: {} is the first tool's name (params.export.tool_name): give the smaller tool its own",
                t.name
            ),
        ));
    }
    p.checks
        .validate()
        .map_err(|m| (Stage::Export, format!("params.{m}")))?;
    job.robot
        .validate()
        .map_err(|m| (Stage::Export, format!("robot: {m}")))
}

/// What the parameter budget is estimated from.
pub fn budget_figures(i: &Inputs) -> budget::Figures {
    let e = i.cad.aabb().map_or([0.0; 3], |b| {
        let x = b.extent();
        [x.x, x.y, x.z]
    });
    budget::Figures {
        cad_area_mm2: i.cad.area(),
        cad_extent_mm: e,
        cad_vertices: i.cad.vertices.len(),
        scan_points: i.scan.len(),
    }
}
