//! The absolute limits: the largest move from the nominal, the feed and the
//! path's own numbers against what the job allows.

use crate::planner::model::params::{CheckParams, ExportParams};
use crate::planner::stages::export::checks::check::Check;
use crate::planner::stages::export::ExportInput;

pub fn limits(i: &ExportInput, ep: &ExportParams, cp: &CheckParams) -> Vec<Check> {
    let fastest = i.feed.feed_mm_s.iter().copied().fold(0.0, f64::max);
    let wobj = i.path.t_robot_from_part.translation.vector.norm();
    vec![
        Check::new(
            "limits.feed",
            "fastest feed",
            fastest,
            "<=",
            cp.max_feed_mm_s,
            "mm/s",
        ),
        Check::new(
            "limits.tool_length",
            "tool length",
            ep.tool_length_mm,
            "<=",
            cp.max_tool_length_mm,
            "mm",
        ),
        Check::new(
            "limits.approach",
            "approach and retract distance",
            ep.approach_mm,
            "<=",
            cp.max_approach_mm,
            "mm",
        ),
        Check::new(
            "limits.work_object",
            "work object's distance from the robot base",
            wobj,
            "<=",
            cp.max_workobject_distance_mm,
            "mm",
        ),
    ]
}
