//! The localisation checks: the registration's fitness, RMSE and
//! convergence, the share of the nominal contour the scan covers, and the
//! pose's margin over its turned-over and near-symmetric rivals.

use crate::planner::geometry::math::{Point3, Vec3};
use crate::planner::model::params::CheckParams;
use crate::planner::stages::export::checks::check::{Check, Verdict};
use crate::planner::stages::export::ExportInput;
use parry3d_f64::query::{Ray, RayCast};

pub fn localisation(i: &ExportInput, cp: &CheckParams) -> Vec<Check> {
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
    let fit = Check::new(
        "localisation.fitness",
        "share of scan points the located CAD explains",
        r.fitness,
        ">=",
        cp.min_fitness,
        "",
    );
    out.push(if r.fitness < cp.min_fitness {
        let fit = fit.detail("the CAD explains too little of the scan: another object, a wrong pose (turned over, a near-symmetric copy) or too few points; check the scan and the pose");
        align_by_pairs(fit, i.rigid)
    } else {
        fit
    });
    // The scan's own scatter adds to the misfit the limit allows, in
    // quadrature: a right pose on a 1.2 mm lidar scan reads its scatter.
    let scatter = i.segment.sampling.map_or(0.0, |s| s.noise_mm);
    let rmse_limit = cp.max_inlier_rmse_mm.hypot(scatter);
    out.push(
        Check::new(
            "localisation.rmse",
            "inlier RMSE of the located CAD",
            r.inlier_rmse_mm,
            "<=",
            rmse_limit,
            "mm",
        )
        .detail(format!(
            "the limit is {} mm and the scan's measured scatter {scatter:.2} mm in quadrature",
            cp.max_inlier_rmse_mm
        )),
    );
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
    // The coverage allows for the scan's resolution; what fixes the pose
    // is read on the nodes the scan sees within the slack alone.
    let resolution = i.segment.sampling.map_or(0.0, |s| {
        s.spacing_mm * std::f64::consts::FRAC_1_SQRT_2 + 2.0 * s.noise_mm
    });
    out.push(coverage(i, cp, &seen_nodes(i, cp, resolution)));
    out.push(pose_margin(i, cp));
    out.push(super::fixing::fixed(i, cp, &seen_nodes(i, cp, 0.0)));
    out
}

/// Which template nodes the scan sees: a scan point within what the
/// tolerances allow there plus the coverage slack plus `resolution` (the
/// scan's, for the coverage: on a surface it sees, a node lies up to half a
/// grid diagonal from the nearest sample across it, and twice the scatter
/// along it; none for the motions the scan fixes).
fn seen_nodes(i: &ExportInput, cp: &CheckParams, resolution: f64) -> Vec<bool> {
    let ps = &i.segment.part;
    let spec = &i.inputs.tolerances;
    ps.template
        .nodes
        .iter()
        .map(|x| {
            let reach = spec.admissible(x).reach_mm() + cp.coverage_slack_mm + resolution;
            ps.tree.nearest_within(x, reach).is_some()
        })
        .collect()
}

/// The located pose against its strongest rival (the best distinct
/// alternatives, refined): the share of the scan points the two dispute
/// that the pose explains, with at least `min_pose_margin` of all the
/// points more than the rival's.
fn pose_margin(i: &ExportInput, cp: &CheckParams) -> Check {
    let rg = i.rigid;
    let after = i.deform.pose_deformed.as_ref();
    // No distinct alternative: the CAD is symmetric under every turn tried,
    // and every such pose plans the same. Where the rigid evidence was not
    // clear, the deformed fits' decides.
    let share = match (after, &rg.pose_evidence) {
        (Some(d), _) => d.share(),
        (None, Some(e)) => e.share(),
        (None, None) => 1.0,
    };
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
    let net = after
        .map(|d| d.net())
        .or(rg.pose_evidence.as_ref().map(|e| e.net()));
    if net.is_some_and(|n| n < cp.min_pose_margin) && !c.failed() {
        c.verdict = Verdict::Fail;
    }
    match &rg.pose_evidence {
        Some(e) => {
            detail += &format!(
                "of {} scan points, {} are explained by the pose and not by {}, {} the other way ({:.1} % of the points more for the pose)",
                e.points,
                e.pose_only,
                e.rival,
                e.rival_only,
                100.0 * e.net(),
            );
            if let Some(d) = after {
                detail += &format!(
                    "; not clear, so both were deformed within the tolerances: of {} non-burr points, {} lie within {:.2} mm of the pose's fit and not of the rival's, {} the other way ({:.1} % more for the pose; RMS {:.3} against {:.3} mm)",
                    d.points,
                    d.pose_only,
                    d.cap_mm,
                    d.rival_only,
                    100.0 * d.net(),
                    d.pose_rmse_mm,
                    d.rival_rmse_mm
                );
            }
            detail += &format!("; at least {:.1} % needed", 100.0 * cp.min_pose_margin);
            if c.failed() {
                detail += if after.is_some_and(|d| d.net() <= -cp.min_pose_margin) {
                    ": the rival fits the scan better than the pose: the part is likely turned (near-symmetric, or turned over); check its orientation"
                } else {
                    ": the pose is ambiguous (a near-symmetric part, or turned over); check the part's orientation"
                };
            }
        }
        None => detail += "every turn tried leaves the CAD on itself: its poses plan the same",
    }
    if let Some(chosen) = &rg.chosen {
        // The operator's word settles what the scan leaves open.
        c.verdict = Verdict::Pass;
        let how = match &rg.point_pairs {
            Some(f) => format!(
                "{chosen}: params.rigid.point_pairs, RMS {:.2} mm as clicked, {:.2} mm refined",
                f.clicked_rms_mm, f.refined_rms_mm
            ),
            None => format!("params.rigid.choose_pose = \"{chosen}\""),
        };
        return c.detail(format!("the pose chosen by the operator ({how}); {detail}"));
    }
    if rg.switched_to.is_some() && c.verdict == Verdict::Pass {
        c.verdict = Verdict::Marginal;
    }
    let c = c.detail(detail);
    if c.verdict == Verdict::Pass {
        return c;
    }
    choose_remedies(c, rg)
}

/// The pose check's ways forward: the operator chooses the pose the plan
/// took, or its rival (the one the evidence names), each stored in the job.
fn choose_remedies(c: Check, rg: &crate::planner::stages::rigid::RigidOutput) -> Check {
    use crate::planner::algorithms::localise::decide::LOCATED;
    use crate::planner::model::remedy::Action;
    let Some(e) = &rg.pose_evidence else {
        return c;
    };
    // The plan's pose by its name, and the rival's (the registration's own
    // pose is "located").
    let own = rg.switched_to.clone().unwrap_or_else(|| LOCATED.into());
    let rival = if rg.alternatives.iter().any(|a| a.label == e.rival) {
        e.rival.clone()
    } else {
        LOCATED.into()
    };
    let words = |name: &str, only: usize| {
        if name == LOCATED {
            format!("the part lies as the registration located it ({only} disputed scan points are explained by it alone): choose that pose")
        } else {
            format!("the part lies {name} from where the registration located it ({only} disputed scan points are explained by it alone): choose that pose")
        }
    };
    let (w1, w2) = (words(&own, e.pose_only), words(&rival, e.rival_only));
    let c = c.remedy(Action::ChoosePose { pose: own.clone() }, w1);
    if rival == own {
        return align_by_pairs(c, rg);
    }
    align_by_pairs(c.remedy(Action::ChoosePose { pose: rival }, w2), rg)
}

/// The way forward where no pose the planner found is right: the operator
/// aligns the part by point pairs (unless the pose already came from them).
fn align_by_pairs(c: Check, rg: &crate::planner::stages::rigid::RigidOutput) -> Check {
    if rg.point_pairs.is_some() {
        return c;
    }
    c.remedy(
        crate::planner::model::remedy::Action::Operator,
        "align the part by point pairs: three or more points clicked on the CAD and the same points on the scan (the menu Run, Align CAD to scan by point pairs…; or [[params.rigid.point_pairs]] in the job), refined by the registration",
    )
}

/// A node's line of sight to a sensor starts this far out along its normal,
/// clear of its own face, mm.
const SIGHT_LIFT_MM: f64 = 0.5;

/// Share of the CAD's scan-facing surface (facing a sensor, and not hidden
/// from it by the part itself) that has scan points near it.
fn coverage(i: &ExportInput, cp: &CheckParams, seen: &[bool]) -> Check {
    let ps = &i.segment.part;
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
    for ((x, n), seen) in t.nodes.iter().zip(&t.normals).zip(seen) {
        // Facing a sensor and in its sight: a face the part itself hides
        // from every view (behind a boss, under an overhang) cannot have
        // scan points, on a one-view scan least of all.
        let faces = if sensors.is_empty() {
            n.dot(&up) > 0.3
        } else {
            sensors.iter().any(|s| {
                let d = s - x;
                let dist = d.norm();
                if dist <= 1e-9 || n.dot(&d) / dist <= 0.3 {
                    return false;
                }
                let ray = Ray::new(x + n * SIGHT_LIFT_MM, d / dist);
                ps.cad_query
                    .cast_local_ray(&ray, dist - SIGHT_LIFT_MM, true)
                    .is_none()
            })
        };
        if !faces {
            continue;
        }
        facing += 1;
        if *seen {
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
    let unknown = if sensors.is_empty() {
        "; no sensor position is known for the scan (a PCD's default VIEWPOINT says nothing), so the faces toward the robot's +Z were taken as scan-facing: give the scan's viewpoint_mm in the job"
    } else {
        ""
    };
    if c.failed() {
        c.detail(format!(
            "{near} of {facing} scan-facing template nodes have a scan point within what the tolerances allow: the scan is of another object, too sparse, or the part is located wrong{unknown}"
        ))
    } else {
        c
    }
}
