//! The plan checks: what the export gate verifies beyond each target's
//! numbers, from the data of every stage. Each check measures one value,
//! compares it with its threshold ([`CheckParams`]) and says pass, marginal
//! (passed with less than 10 % of the threshold to spare) or fail, with the
//! targets it concerns. A failed check refuses the plan.

use super::ExportInput;
use crate::planner::algorithms::clearance::{self, Cylinder};
use crate::planner::algorithms::offset::{self, P2};
use crate::planner::core::error::Result;
use crate::planner::geometry::math::{plane_basis, Point3, Vec3};
use crate::planner::geometry::spatial::KdTree;
use crate::planner::model::params::{CheckParams, ExportParams};
use serde::Serialize;

/// A check's verdict.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Verdict {
    Pass,
    /// Passed, with less than 10 % of the threshold to spare.
    Marginal,
    Fail,
}

/// One check of the plan.
#[derive(Debug, Clone, Serialize)]
pub struct Check {
    /// `group.name`, e.g. `localisation.fitness`.
    pub id: String,
    /// What it checks, in words.
    pub what: String,
    pub value: f64,
    /// `>=` or `<=`: how `value` must compare with `limit`.
    pub rule: String,
    pub limit: f64,
    pub unit: String,
    pub verdict: Verdict,
    /// Why, where, what to do.
    pub detail: String,
    /// Targets (0-based, path order) it concerns, at most 200.
    pub targets: Vec<usize>,
}

impl Check {
    pub(crate) fn new(
        id: &str,
        what: &str,
        value: f64,
        rule: &str,
        limit: f64,
        unit: &str,
    ) -> Check {
        let ok = if rule == ">=" {
            value >= limit
        } else {
            value <= limit
        };
        let spare = if rule == ">=" {
            value - limit
        } else {
            limit - value
        };
        let verdict = if !value.is_finite() || !ok {
            Verdict::Fail
        } else if spare < 0.1 * limit.abs() {
            Verdict::Marginal
        } else {
            Verdict::Pass
        };
        Check {
            id: id.into(),
            what: what.into(),
            value,
            rule: rule.into(),
            limit,
            unit: unit.into(),
            verdict,
            detail: String::new(),
            targets: Vec::new(),
        }
    }

    pub(crate) fn detail(mut self, d: impl Into<String>) -> Check {
        self.detail = d.into();
        self
    }

    pub(crate) fn targets(mut self, t: impl IntoIterator<Item = usize>) -> Check {
        self.targets = t.into_iter().take(200).collect();
        self
    }

    pub fn failed(&self) -> bool {
        self.verdict == Verdict::Fail
    }

    /// One line: verdict, what, value against the limit, detail.
    pub fn line(&self) -> String {
        let v = match self.verdict {
            Verdict::Pass => "pass",
            Verdict::Marginal => "MARGINAL",
            Verdict::Fail => "FAIL",
        };
        let mut s = format!(
            "[{v}] {}: {} {:.3} {} (must be {} {:.3} {})",
            self.id, self.what, self.value, self.unit, self.rule, self.limit, self.unit
        );
        if !self.detail.is_empty() {
            s += &format!(": {}", self.detail);
        }
        s
    }
}

/// A target's tool enters the scanned part as deep as its this-deepest
/// non-burr point: single stray points are not the part.
const SCAN_POINTS_INSIDE: usize = 5;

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

fn localisation(i: &ExportInput, cp: &CheckParams) -> Vec<Check> {
    let mut out = Vec::new();
    let Some(r) = i.rigid.result() else {
        out.push(
            Check::new(
                "localisation.fitness",
                "registration fitness",
                f64::NAN,
                ">=",
                cp.min_fitness,
                "",
            )
            .detail("the rigid stage has no registration result"),
        );
        return out;
    };
    out.push(
        Check::new(
            "localisation.fitness",
            "share of scan points the located CAD explains",
            r.fitness,
            ">=",
            cp.min_fitness,
            "",
        )
        .detail(if r.fitness < cp.min_fitness {
            "the CAD explains too little of the scan: another object, a wrong pose (turned over, a near-symmetric copy) or too few points; check the scan and the pose"
        } else {
            ""
        }),
    );
    out.push(Check::new(
        "localisation.rmse",
        "inlier RMSE of the located CAD",
        r.inlier_rmse_mm,
        "<=",
        cp.max_inlier_rmse_mm,
        "mm",
    ));
    let mut c = Check::new(
        "localisation.converged",
        "registration converged",
        if r.converged { 1.0 } else { 0.0 },
        ">=",
        1.0,
        "",
    );
    c.verdict = match (r.converged, cp.require_converged) {
        (true, _) => Verdict::Pass,
        (false, true) => Verdict::Fail,
        // Not converged but within its iterations: a warning, the other
        // localisation checks judge the pose.
        (false, false) => Verdict::Marginal,
    };
    if !r.converged {
        c.detail = format!(
            "stopped after {} iterations without converging",
            r.iterations
        );
    }
    out.push(c);
    out.push(coverage(i, cp));
    out.push(pose_margin(i, cp));
    out
}

/// The located pose against its strongest rival (the best distinct
/// alternatives, refined): the share of the scan points the two dispute
/// that the pose explains, with at least `min_pose_margin` of all the
/// points more than the rival's.
fn pose_margin(i: &ExportInput, cp: &CheckParams) -> Check {
    let rg = i.rigid;
    // No distinct alternative: the CAD is symmetric under every turn tried,
    // and every such pose plans the same.
    let share = rg.pose_evidence.as_ref().map_or(1.0, |e| e.share());
    let mut c = Check::new(
        "localisation.pose_margin",
        "share of the scan points disputed between the pose and its strongest turned-over or near-symmetric rival that the pose explains",
        share,
        ">=",
        cp.min_pose_share,
        "",
    );
    let mut detail = String::new();
    if let Some(s) = &rg.switched_to {
        detail = format!(
            "the registration's own pose was replaced by one the scan prefers ({s} from it); "
        );
    }
    match &rg.pose_evidence {
        Some(e) => {
            let thin = e.net() < cp.min_pose_margin;
            if thin && !c.failed() {
                c.verdict = Verdict::Fail;
            }
            detail += &format!(
                "of {} scan points, {} are explained by the pose and not by {}, {} the other way ({:.1} % of the points more for the pose; at least {:.1} % needed)",
                e.points,
                e.pose_only,
                e.rival,
                e.rival_only,
                100.0 * e.net(),
                100.0 * cp.min_pose_margin
            );
            if c.failed() {
                detail += ": the pose is ambiguous (a near-symmetric part, or turned over); check the part's orientation";
            }
        }
        None => detail += "every turn tried leaves the CAD on itself: its poses plan the same",
    }
    if rg.switched_to.is_some() && c.verdict == Verdict::Pass {
        c.verdict = Verdict::Marginal;
    }
    c.detail(detail)
}

/// Share of the CAD's scan-facing surface that has scan points near it.
fn coverage(i: &ExportInput, cp: &CheckParams) -> Check {
    let ps = &i.segment.part;
    let spec = &i.inputs.tolerances;
    // Sensors (part frame), one per distinct position; else robot +Z.
    let mut sensors: Vec<Point3> = Vec::new();
    if let Some(s) = &ps.sensors {
        for p in s {
            if !sensors.iter().any(|q| (q - p).norm() < 1.0) {
                sensors.push(*p);
                if sensors.len() > 64 {
                    break;
                }
            }
        }
    }
    let up = ps.t_part_from_robot.rotation * Vec3::z();
    let t = &ps.template;
    let (mut facing, mut near) = (0usize, 0usize);
    for (x, n) in t.nodes.iter().zip(&t.normals) {
        let faces = if sensors.is_empty() {
            n.dot(&up) > 0.3
        } else {
            sensors.iter().any(|s| {
                let d = s - x;
                d.norm() > 1e-9 && n.dot(&d) / d.norm() > 0.3
            })
        };
        if !faces {
            continue;
        }
        facing += 1;
        let reach = spec.admissible(x).reach_mm() + cp.coverage_slack_mm;
        if ps.tree.nearest_within(x, reach).is_some() {
            near += 1;
        }
    }
    let share = if facing == 0 {
        0.0
    } else {
        near as f64 / facing as f64
    };
    let c = Check::new(
        "localisation.coverage",
        "share of the CAD's scan-facing surface with scan points near it",
        share,
        ">=",
        cp.min_coverage,
        "",
    );
    if c.failed() {
        c.detail(format!(
            "{near} of {facing} scan-facing template nodes have a scan point within what the tolerances allow: the scan is of another object, too sparse, or the part is located wrong"
        ))
    } else {
        c
    }
}

fn burr_plane(i: &ExportInput, cp: &CheckParams) -> Vec<Check> {
    let seg = i.segment;
    let band = seg.features.band.len();
    let share = if band == 0 {
        0.0
    } else {
        seg.burr_indices.len() as f64 / band as f64
    };
    let mut out = vec![Check::new(
        "burr_plane.picks",
        "RMS of the picks about their plane",
        i.inputs.burr_plane_rms_mm,
        "<=",
        cp.max_pick_rms_mm,
        "mm",
    )
    .detail(if i.inputs.burr_plane_rms_mm > cp.max_pick_rms_mm {
        "the picked points do not lie on one plane: pick them on the parting line"
    } else {
        ""
    })];
    let c = Check::new(
        "burr_plane.flash",
        "share of the band's points labelled burr",
        share,
        ">=",
        cp.min_burr_share,
        "",
    );
    out.push(if c.failed() {
        c.detail(format!(
            "{} of {band} band points are burr: the plane is off the parting line (picks off it or on a wall), or B_thr is far too high",
            seg.burr_indices.len()
        ))
    } else {
        c
    });
    let path = i.path;
    let (closed, change, nominal_len) = match &path.nominal_loop {
        Some(l) if l.length_mm > 0.0 => (
            l.closed && path.closed,
            (path.length_mm - l.length_mm).abs() / l.length_mm,
            l.length_mm,
        ),
        _ => (false, f64::INFINITY, 0.0),
    };
    let mut c = Check::new(
        "burr_plane.section",
        "change of the contour's length against the nominal section's",
        if closed { change } else { f64::INFINITY },
        "<=",
        cp.max_section_length_change,
        "",
    );
    if !closed {
        c.detail = "the plane does not cut the CAD (or the adapted CAD) in one closed loop".into();
    } else if c.failed() {
        c.detail = format!(
            "the contour is {:.1} mm long, the nominal section {nominal_len:.1} mm: the adapted CAD's section is not the part's outline",
            path.length_mm
        );
    }
    out.push(c);
    out
}

fn path_on_part(i: &ExportInput, cp: &CheckParams) -> Vec<Check> {
    let path = i.path;
    let seg = i.segment;
    let spec = &i.inputs.tolerances;
    let mut out = Vec::new();
    // Contact points against the nominal section, both ways.
    if let Some(nl) = path.nominal_loop.as_ref().filter(|l| l.points.len() >= 3) {
        let a = path.axis();
        let (u, v) = plane_basis(&a);
        let uv = |p: &Point3| -> P2 { [p.coords.dot(&u), p.coords.dot(&v)] };
        let nom: Vec<P2> = nl.points.iter().map(uv).collect();
        let con: Vec<P2> = path.contact.iter().map(uv).collect();
        let far = 50.0;
        let g_nom = offset::SegmentGrid::new(&nom, nl.closed, 2.0);
        let g_con = offset::SegmentGrid::new(&con, path.closed, 2.0);
        let mut worst = f64::NEG_INFINITY;
        let mut bad = Vec::new();
        for (k, c) in con.iter().enumerate() {
            let bound = spec.admissible(&path.nominal[k]).reach_mm() + cp.section_slack_mm;
            let d = offset::distance(&g_nom, *c, far);
            worst = worst.max(d - bound);
            if d > bound {
                bad.push(k);
            }
        }
        let mut missed = 0usize;
        // The whole contour (the bridged spans too) and each point's arc
        // length: a section point whose nearest contour point lies in a
        // span the tool bridges is contour it does not follow, by design
        // (the span is reported).
        let full: Vec<P2> = path.contour.iter().map(uv).collect();
        let in_bridged = |q: &P2| {
            let nearest = full
                .iter()
                .enumerate()
                .map(|(k, f)| (k, (f[0] - q[0]).powi(2) + (f[1] - q[1]).powi(2)))
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .map(|(k, _)| k);
            nearest
                .and_then(|k| path.contour_s_mm.get(k))
                .is_some_and(|s| {
                    path.unreachable.iter().any(|u| {
                        if u.from_s_mm <= u.to_s_mm {
                            (u.from_s_mm..=u.to_s_mm).contains(s)
                        } else {
                            *s >= u.from_s_mm || *s <= u.to_s_mm
                        }
                    })
                })
        };
        for (q, p3) in nom.iter().zip(&nl.points) {
            let bound = spec.admissible(p3).reach_mm() + cp.section_slack_mm;
            let d = offset::distance(&g_con, *q, far);
            if d > bound && !in_bridged(q) {
                worst = worst.max(d - bound);
                missed += 1;
            }
        }
        let c = Check::new(
            "path.follows_section",
            "largest distance between the contour and the nominal section beyond what the tolerances allow",
            worst,
            "<=",
            0.0,
            "mm",
        );
        let c = if c.failed() {
            c.detail(format!(
                "{} contact point(s) off the nominal section and {missed} section point(s) far from the contour: the path chords across the part or skips part of it",
                bad.len()
            ))
            .targets(bad)
        } else {
            c
        };
        // A zero limit cannot be "marginal".
        let mut c = c;
        if c.verdict == Verdict::Marginal {
            c.verdict = Verdict::Pass;
        }
        out.push(c);
    }
    // Contact points on the wall of the scanned part: the nearest non-burr
    // points above and below the flash (within a slab along the axis),
    // measured across the axis.
    if !seg.data_points.is_empty() {
        let tree = KdTree::new(&seg.data_points);
        let a = path.axis();
        let slab = 8.0;
        let limit = cp.max_contact_to_scan_mm;
        let cap = limit + slab + 10.0;
        let d: Vec<f64> = path
            .contact
            .iter()
            .map(|c| {
                tree.knn(c, 96)
                    .into_iter()
                    .filter(|nb| nb.dist < cap)
                    .filter_map(|nb| {
                        let v = seg.data_points[nb.index] - c;
                        let h = v.dot(&a);
                        (h.abs() <= slab).then(|| (v - a * h).norm())
                    })
                    .fold(cap, f64::min)
            })
            .collect();
        let worst = d.iter().copied().fold(0.0, f64::max);
        let bad: Vec<usize> = (0..d.len()).filter(|&k| d[k] > limit).collect();
        let c = Check::new(
            "path.on_scanned_wall",
            "largest distance across the tool axis from a contact point to the scanned wall",
            worst,
            "<=",
            limit,
            "mm",
        );
        out.push(if c.failed() {
            c.detail(format!(
                "{} contact point(s) have no scan point of the part's wall beside them (within {slab} mm along the axis): the path is off the part, or the scan does not show the wall there (too sparse, hidden by the flash)",
                bad.len()
            ))
            .targets(bad)
        } else {
            c
        });
    }
    out
}

/// The file's body against the adapted CAD and the scanned part, at every
/// target and along the approach and retract.
fn tool(i: &ExportInput, ep: &ExportParams, cp: &CheckParams) -> Vec<Check> {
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
    let cad =
        clearance::sample_near_path(&m.mesh, &path.tcp, &a, p.tool_radius_mm + 2.0, range, 0.4);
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

fn deformation(i: &ExportInput, cp: &CheckParams) -> Vec<Check> {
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

fn limits(i: &ExportInput, ep: &ExportParams, cp: &CheckParams) -> Vec<Check> {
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
