//! The file's body against the adapted CAD and the scanned part, at every
//! target and along the approach and retract.

use crate::planner::algorithms::clearance::{self, Cylinder};
use crate::planner::algorithms::mesh_sampling;
use crate::planner::algorithms::scan_wall;
use crate::planner::geometry::math::Point3;
use crate::planner::geometry::mesh::TriMesh;
use crate::planner::model::params::{CheckParams, ExportParams};
use crate::planner::stages::export::checks::check::{
    self, rescan_remedy, scan_cannot_show, scan_uncertainty_mm, Check,
};
use crate::planner::stages::export::ExportInput;

/// A target's tool enters the scanned part as deep as its this-deepest
/// non-burr point: single stray points are not the part.
const SCAN_POINTS_INSIDE: usize = 5;

/// Where the failing targets lie on the bridges over contour the tool
/// cannot reach, how many and how much of the contour that is: a notch
/// tighter than the file, or walls that overhang the contour on the tool's
/// side of the plane (42400's corpus plane, whose walls flare out above
/// it, 778 of 859 mm).
fn on_bridges(path: &crate::planner::stages::path::PathOutput, bad: &[usize]) -> Option<String> {
    let n = path.tcp.len();
    // On a bridge: the move into the target or out of it runs over one (a
    // loop's last target moves on to its first).
    let step = |k: usize| (k + 1 < n || path.closed).then(|| (k + 1) % n);
    let on = bad
        .iter()
        .filter(|&&k| {
            let into = if k > 0 {
                Some(k - 1)
            } else {
                path.closed.then(|| n - 1)
            };
            into.is_some_and(|i| path.bridges(i, k)) || step(k).is_some_and(|j| path.bridges(k, j))
        })
        .count();
    let total = path.contour_length_mm();
    let bridged: f64 = path.unreachable.iter().map(|u| u.length_mm).sum();
    (on > 0).then(|| {
        format!(
            "{on} of them on the bridges over the contour the tool cannot reach ({bridged:.0} of {total:.0} mm): a notch tighter than the file, or a wall that overhangs the contour on the tool's side of the plane"
        )
    })
}

/// The scanned wall near the moves read through the adapted CAD `mesh`
/// ([`scan_wall`]), over the body's heights `range`.
fn wall_through_cad(
    i: &ExportInput,
    mesh: &TriMesh,
    moves: &[Point3],
    range: (f64, f64),
) -> Vec<Point3> {
    let a = i.path.axis();
    let r = i.path.params.tool_radius_mm;
    // A sample moves at most `ASSIGN_MM` along each of two faces; the scan
    // points pooled for it lie within `POOL_MM` of it.
    let move_max = 2.0 * scan_wall::ASSIGN_MM;
    let reach = r + move_max + scan_wall::POOL_MM;
    let faces = mesh_sampling::sample_near_path_normals(
        mesh,
        moves,
        &a,
        reach,
        range,
        scan_wall::SPACING_MM,
    );
    let faces = scan_wall::thin(faces, scan_wall::SPACING_MM / 2.0);
    let at: Vec<Point3> = faces.iter().map(|f| f.0).collect();
    // Only what can come inside the tool is moved.
    let wanted = mesh_sampling::near_path(&at, moves, &a, r + move_max);
    let near = check::wall_scan_near(i.segment, moves, &a, reach);
    scan_wall::shifted_samples(&faces, &wanted, &scan_wall::beside(&faces, &near))
}

/// What `tool.into_scan`'s limit is made of, and what the scan's points
/// alone read (`points_mm`).
fn scan_limit_words(max_mm: f64, u: f64, points_mm: f64) -> String {
    let limit = match scan_cannot_show(max_mm, u) {
        Some(cause) => cause,
        None => format!(
            "the limit is {max_mm} mm less the scan's uncertainty {u:.2} mm (2 x its scatter)"
        ),
    };
    format!("{limit}; the scan's points alone read {points_mm:.2} mm")
}

/// `tool.into_scan` failed where the scan cannot show its limit: a finer
/// scan is the way forward.
fn finer(c: Check, i: &ExportInput, cp: &CheckParams) -> Check {
    if c.id == "tool.into_scan" {
        rescan_remedy(c, i.segment, cp.max_tool_into_scan_mm)
    } else {
        c
    }
}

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
    // The body along the moves, not only at the targets: a bridge over a
    // span the tool cannot reach is a long straight move.
    let (moves, owner) = clearance::along_moves(&path.tcp, path.closed, p.spacing_mm);
    let last = owner.iter().position(|&o| o + 1 == n).unwrap_or(0);
    let extra = |k: usize| {
        // The approach ends at the first target, the retract starts at the last.
        if k == 0 || k == last {
            ep.approach_mm
        } else {
            0.0
        }
    };
    let range = clearance::body_heights(&moves, &a, ep.tool_length_mm, ep.approach_mm);
    let cad = mesh_sampling::sample_for_tool(
        &m.mesh,
        &moves,
        &a,
        p.tool_radius_mm,
        range,
        mesh_sampling::PLAN_SAMPLING,
    );
    let (d_cad, _) = clearance::penetration(&cad, &moves, &a, body, &extra);
    let kth = |pts: &[Point3]| {
        let d = clearance::penetration_kth(pts, &moves, &a, body, &extra, SCAN_POINTS_INSIDE);
        clearance::per_target(&d, &owner, n)
    };
    // The scan's points, and its wall read through the adapted CAD (the
    // corners its points sample too sparsely): the deeper of the two.
    let d_points = kth(&i.segment.data_points);
    let d_wall = kth(&wall_through_cad(i, &m.mesh, &moves, range));
    let d_cad = clearance::per_target(&d_cad, &owner, n);
    let d_scan: Vec<f64> = d_points
        .iter()
        .zip(&d_wall)
        .map(|(a, b)| a.max(*b))
        .collect();
    let points_worst = d_points.iter().copied().fold(0.0, f64::max);
    // Read on the scan: the limit less the scan's uncertainty.
    let u = scan_uncertainty_mm(i.segment);
    let scan_limit = (cp.max_tool_into_scan_mm - u).max(0.0);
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
            "deepest the tool body enters the scanned part (its fifth-deepest non-burr point, or its wall read through the adapted CAD where that is deeper: a corner the scan samples too sparsely), against the limit less the scan's uncertainty",
            &d_scan,
            scan_limit,
            "scanned part",
        ),
    ] {
        let worst = d.iter().copied().fold(0.0, f64::max);
        let bad: Vec<usize> = (0..n).filter(|&k| d[k] > limit).collect();
        let c = Check::new(id, what, worst, "<=", limit, "mm");
        let limit_words = if id == "tool.into_scan" {
            scan_limit_words(cp.max_tool_into_scan_mm, u, points_worst)
        } else {
            String::new()
        };
        out.push(if c.failed() {
            let first = bad.first().copied().unwrap_or(0);
            let mut words = format!(
                "the {:.1} mm tool would cut into the {src} at {} target(s) (deepest {worst:.2} mm; first at target {}, s = {:.1} mm)",
                p.tool_radius_mm,
                bad.len(),
                first + 1,
                path.s_mm.get(first).copied().unwrap_or(0.0)
            );
            if let Some(b) = on_bridges(path, &bad) {
                words = format!("{words}; {b}");
            }
            if !limit_words.is_empty() {
                words = format!("{words}; {limit_words}");
            }
            finer(c.detail(words).targets(bad), i, cp)
        } else {
            c.detail(limit_words)
        });
    }
    out
}
