//! The file's body against the adapted CAD and the scanned part, at every
//! target and along the approach and retract.

use crate::planner::algorithms::clearance::{self, Cylinder};
use crate::planner::model::params::{CheckParams, ExportParams};
use crate::planner::stages::export::checks::check::Check;
use crate::planner::stages::export::ExportInput;

/// A target's tool enters the scanned part as deep as its this-deepest
/// non-burr point: single stray points are not the part.
const SCAN_POINTS_INSIDE: usize = 5;

/// The file's body against the adapted CAD and the scanned part, at every
/// target and along the approach and retract.
pub fn tool(i: &ExportInput, ep: &ExportParams, cp: &CheckParams) -> Vec<Check> {
    let path = i.path;
    let Some(m) = i.deform.chosen() else {
        return Vec::new();
    };
    let a = path.axis();
    let p = &path.params;
    let body = Cylinder {
        radius_mm: p.tool_radius_mm,
        length_mm: ep.tool_length_mm,
    };
    let n = path.tcp.len();
    let extra = |k: usize| {
        // The approach ends at the first target, the retract starts at the last.
        if k == 0 || k + 1 == n {
            ep.approach_mm
        } else {
            0.0
        }
    };
    let range = clearance::body_heights(&path.tcp, &a, ep.tool_length_mm, ep.approach_mm);
    let cad = clearance::sample_for_tool(
        &m.mesh,
        &path.tcp,
        &a,
        p.tool_radius_mm,
        range,
        clearance::PLAN_SAMPLING,
    );
    let (d_cad, _) = clearance::penetration(&cad, &path.tcp, &a, body, p.spacing_mm, &extra);
    let d_scan = clearance::penetration_kth(
        &i.segment.data_points,
        &path.tcp,
        &a,
        body,
        p.spacing_mm,
        &extra,
        SCAN_POINTS_INSIDE,
    );
    let mut out = Vec::new();
    for (id, what, d, limit, src) in [
        (
            "tool.into_cad",
            "deepest the tool body enters the adapted CAD",
            &d_cad,
            cp.max_tool_into_cad_mm,
            "adapted CAD",
        ),
        (
            "tool.into_scan",
            "deepest the tool body enters the scanned part (its fifth-deepest non-burr point)",
            &d_scan,
            cp.max_tool_into_scan_mm,
            "scanned part",
        ),
    ] {
        let worst = d.iter().copied().fold(0.0, f64::max);
        let bad: Vec<usize> = (0..n).filter(|&k| d[k] > limit).collect();
        let c = Check::new(id, what, worst, "<=", limit, "mm");
        out.push(if c.failed() {
            let first = bad.first().copied().unwrap_or(0);
            c.detail(format!(
                "the {:.1} mm tool would cut into the {src} at {} target(s) (deepest {worst:.2} mm; first at target {}, s = {:.1} mm)",
                p.tool_radius_mm,
                bad.len(),
                first + 1,
                path.s_mm.get(first).copied().unwrap_or(0.0)
            ))
            .targets(bad)
        } else {
            c
        });
    }
    out
}
