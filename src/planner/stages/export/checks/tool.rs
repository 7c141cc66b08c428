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
    r: f64,
) -> Vec<Point3> {
    let a = i.path.axis();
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

/// `tool.into_scan` failed where the scan's uncertainty, not the depth it
/// read, takes it over its limit: a finer scan is the way forward.
fn finer(c: Check, i: &ExportInput, cp: &CheckParams) -> Check {
    if c.id == "tool.into_scan" {
        let passes_with = cp.max_tool_into_scan_mm - c.value;
        rescan_remedy(c, i.segment, cp.max_tool_into_scan_mm, passes_with)
    } else {
        c
    }
}

/// One tool's targets: its TCPs, whether they close, its body, and where
/// its approach and retract end and start (the first and last targets).
struct Moves<'a> {
    tcp: &'a [Point3],
    closed: bool,
    body: Cylinder,
}

/// How deep one tool's body enters the adapted CAD and the scanned part at
/// each of its targets, along its moves, approach and retract; and the
/// scan's points alone, deepest.
struct Depths {
    cad: Vec<f64>,
    scan: Vec<f64>,
    points_worst: f64,
}

fn depths(i: &ExportInput, mesh: &TriMesh, t: &Moves, ep: &ExportParams) -> Depths {
    let path = i.path;
    let a = path.axis();
    let (r, body) = (t.body.radius_mm, t.body);
    let n = t.tcp.len();
    // The body along the moves, not only at the targets: a bridge over a
    // span the tool cannot reach is a long straight move.
    let (moves, owner) = clearance::along_moves(t.tcp, t.closed, path.params.spacing_mm);
    let last = owner.iter().position(|&o| o + 1 == n).unwrap_or(0);
    let extra = |k: usize| {
        // The approach ends at the first target, the retract starts at the last.
        if k == 0 || k == last {
            ep.approach_mm
        } else {
            0.0
        }
    };
    let range = clearance::body_heights(&moves, &a, body.length_mm, ep.approach_mm);
    let cad =
        mesh_sampling::sample_for_tool(mesh, &moves, &a, r, range, mesh_sampling::PLAN_SAMPLING);
    let (d_cad, _) = clearance::penetration(&cad, &moves, &a, body, &extra);
    let kth = |pts: &[Point3]| {
        let d = clearance::penetration_kth(pts, &moves, &a, body, &extra, SCAN_POINTS_INSIDE);
        clearance::per_target(&d, &owner, n)
    };
    // The scan's points, and its wall read through the adapted CAD (the
    // corners its points sample too sparsely): the deeper of the two.
    let d_points = kth(&i.segment.data_points);
    let d_wall = kth(&wall_through_cad(i, mesh, &moves, range, r));
    Depths {
        cad: clearance::per_target(&d_cad, &owner, n),
        scan: d_points
            .iter()
            .zip(&d_wall)
            .map(|(a, b)| a.max(*b))
            .collect(),
        points_worst: d_points.iter().copied().fold(0.0, f64::max),
    }
}

/// Where a smaller tool's pass would cut into the part: its name, how
/// many targets, the deepest, the first.
fn pass_words(i: &ExportInput, d: &[Vec<f64>], limit: f64, src: &str) -> Vec<String> {
    (i.path.passes.iter().zip(d))
        .filter_map(|(ps, d)| {
            let bad: Vec<usize> = (0..d.len()).filter(|&k| d[k] > limit).collect();
            let first = *bad.first()?;
            Some(format!(
                "the {} pass ({:.2} mm tool) would cut into the {src} at {} of its target(s) (deepest {:.2} mm; first at its target {}, s = {:.1} mm)",
                ps.tool.name,
                ps.tool.radius_mm,
                bad.len(),
                d.iter().copied().fold(0.0, f64::max),
                first + 1,
                ps.s_mm.get(first).copied().unwrap_or(0.0)
            ))
        })
        .collect()
}

/// The file's body against the adapted CAD and the scanned part, at every
/// target and along the approach and retract; the smaller tools' passes
/// too, each with its own body.
pub fn tool(i: &ExportInput, ep: &ExportParams, cp: &CheckParams) -> Vec<Check> {
    let path = i.path;
    let Some(m) = i.deform.chosen() else {
        return Vec::new();
    };
    let p = &path.params;
    let main = Moves {
        tcp: &path.tcp,
        closed: path.closed,
        body: Cylinder {
            radius_mm: p.tool_radius_mm,
            length_mm: ep.tool_length_mm,
        },
    };
    let n = path.tcp.len();
    let Depths {
        cad: d_cad,
        scan: d_scan,
        points_worst,
    } = depths(i, &m.mesh, &main, ep);
    let passes: Vec<Depths> = (path.passes.iter())
        .map(|ps| {
            let t = Moves {
                tcp: &ps.tcp,
                closed: false,
                body: Cylinder {
                    radius_mm: ps.tool.radius_mm,
                    length_mm: ps.tool.length_mm,
                },
            };
            depths(i, &m.mesh, &t, ep)
        })
        .collect();
    let points_worst = (passes.iter()).fold(points_worst, |w, d| w.max(d.points_worst));
    let (pass_cad, pass_scan): (Vec<Vec<f64>>, Vec<Vec<f64>>) =
        passes.into_iter().map(|d| (d.cad, d.scan)).unzip();
    // Read on the scan: the limit less the scan's uncertainty.
    let u = scan_uncertainty_mm(i.segment);
    let scan_limit = (cp.max_tool_into_scan_mm - u).max(0.0);
    let mut out = Vec::new();
    for (id, what, d, pd, limit, src) in [
        (
            "tool.into_cad",
            "deepest the tool body enters the adapted CAD",
            &d_cad,
            &pass_cad,
            cp.max_tool_into_cad_mm,
            "adapted CAD",
        ),
        (
            "tool.into_scan",
            "deepest the tool body enters the scanned part (its fifth-deepest non-burr point, or its wall read through the adapted CAD where that is deeper: a corner the scan samples too sparsely), against the limit less the scan's uncertainty",
            &d_scan,
            &pass_scan,
            scan_limit,
            "scanned part",
        ),
    ] {
        let worst = d.iter().chain(pd.iter().flatten()).copied().fold(0.0, f64::max);
        let bad: Vec<usize> = (0..n).filter(|&k| d[k] > limit).collect();
        let c = Check::new(id, what, worst, "<=", limit, "mm");
        let limit_words = if id == "tool.into_scan" {
            scan_limit_words(cp.max_tool_into_scan_mm, u, points_worst)
        } else {
            String::new()
        };
        out.push(if c.failed() {
            let mut parts = Vec::new();
            if let Some(&first) = bad.first() {
                let deepest = d.iter().copied().fold(0.0, f64::max);
                parts.push(format!(
                    "the {:.1} mm tool would cut into the {src} at {} target(s) (deepest {deepest:.2} mm; first at target {}, s = {:.1} mm)",
                    p.tool_radius_mm,
                    bad.len(),
                    first + 1,
                    path.s_mm.get(first).copied().unwrap_or(0.0)
                ));
            }
            parts.extend(pass_words(i, pd, limit, src));
            let mut words = parts.join("; ");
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
