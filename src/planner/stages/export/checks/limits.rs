//! The absolute limits: the largest move from the nominal, the feed and the
//! path's own numbers against what the job allows.

use crate::planner::model::params::{CheckParams, ExportParams};
use crate::planner::stages::export::checks::check::Check;
use crate::planner::stages::export::ExportInput;

pub fn limits(i: &ExportInput, ep: &ExportParams, cp: &CheckParams) -> Vec<Check> {
    let fastest = i.feed.feed_mm_s.iter().copied().fold(0.0, f64::max);
    // The path's farthest point from the base, not the work object's
    // origin: a CAD drawn far from its own origin puts the frame's origin
    // metres away from a part that lies on the table.
    let t = &i.path.t_robot_from_part;
    let wobj = if i.path.tcp.is_empty() {
        t.translation.vector.norm()
    } else {
        i.path
            .tcp
            .iter()
            .map(|p| (t * p).coords.norm())
            .fold(0.0, f64::max)
    };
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
            "the path's farthest point from the robot base",
            wobj,
            "<=",
            cp.max_workobject_distance_mm,
            "mm",
        ),
    ]
}
