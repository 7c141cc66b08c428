//! The way forward measured (issue 39): a refused TC-NICP plan's remedies
//! applied as an operator would, each in turn, until one gives a plan the
//! gate passes (the app's Apply, a look at the verdict, Undo and the next).
//! The truth stands in for the operator where a choice is needed: between
//! the poses the refusal offers, the one nearest the true pose; where only
//! the operator's alignment by point pairs is offered, four pairs clicked
//! 0.5 mm off the true points; a view to scan, scanned by the generator
//! from the remedy's eye at its spacing; a finer scan, the case generated
//! again with its scanner's errors scaled down to the scatter asked for. The row `tcnicp+1` of the eval is that
//! plan: the one at defaults where it passed, else the one after the remedy.

use crate::planner::core::error::Result;
use crate::planner::core::progress::{Progress, Stage};
use crate::planner::geometry::math::{iso_from_rows, Iso3, Point3};
use crate::planner::model::job::Job;
use crate::planner::model::method::Method;
use crate::planner::model::params::PointPair;
use crate::planner::model::remedy::{Action, Remedy};
use crate::planner::pipeline::{Pipeline, Plan};
use crate::planner::synth::SynthCase;
use std::path::Path;

/// The eval's name for the plan after one remedy.
pub const AFTER_ONE: &str = "tcnicp+1";
/// Remedies tried at most, in the order the refusal lists them.
const MAX_TRIES: usize = 4;
/// How far off the true points the simulated operator clicks, mm.
const CLICK_MM: f64 = 0.5;
/// How far under the scatter a rescan remedy asks for the simulated
/// scanner aims (its measured scatter is not exactly its noise).
const RESCAN_SPARE: f64 = 0.9;

/// A job with a remedy applied, and what the remedy is.
type Try = (String, Job);

/// The jobs an operator would try: the pose choices (the truth picks one
/// of them, [`after_one_remedy`]); then, in order, each other remedy that
/// changes the job applied, a suggested view scanned, and the alignment by
/// point pairs where it is offered.
fn candidates(
    job: &Job,
    remedies: &[Remedy],
    case: &SynthCase,
    dir: &Path,
) -> (Vec<Try>, Vec<Try>) {
    let (mut choices, mut out) = (Vec::new(), Vec::new());
    let (mut pairs_offered, mut rescanned) = (false, false);
    for (k, r) in remedies.iter().enumerate() {
        match &r.action {
            Action::ChoosePose { .. } => {
                let mut j = job.clone();
                if r.apply(&mut j).is_ok() {
                    choices.push((format!("{}: {}", r.check, r.words), j));
                }
            }
            Action::AddView { .. } => {
                if let Some(j) =
                    scanned_view(job, r, case, &dir.join(format!("view_{}.ply", k + 1)))
                {
                    out.push((
                        format!("{}: {} (scanned by the generator)", r.check, r.words),
                        j,
                    ));
                }
            }
            // One scan for all: the finest any rescan remedy asks for.
            Action::Rescan { .. } if !rescanned => {
                rescanned = true;
                let finest = remedies
                    .iter()
                    .filter(|q| matches!(q.action, Action::Rescan { .. }))
                    .min_by(|a, b| scatter_of(a).total_cmp(&scatter_of(b)))
                    .unwrap_or(r);
                if let Some(j) = rescanned_job(job, finest, case, &dir.join("rescan.ply")) {
                    out.push((
                        format!(
                            "{}: {} (scanned by the generator)",
                            finest.check, finest.words
                        ),
                        j,
                    ));
                }
            }
            Action::Operator if r.words.contains("point pairs") => pairs_offered = true,
            _ if r.changes_job() => {
                let mut j = job.clone();
                if r.apply(&mut j).is_ok() {
                    out.push((format!("{}: {}", r.check, r.words), j));
                }
            }
            _ => {}
        }
    }
    if pairs_offered {
        if let Some(j) = aligned_by_pairs(job, case) {
            out.push((
                "align the part by four point pairs (clicked 0.5 mm off)".into(),
                j,
            ));
        }
    }
    (choices, out)
}

/// The job with the view remedy `r` asks for scanned by the generator
/// (the real part and its flash, at the case's noise) and added as one
/// more scan, written to `path`; none where the view sees nothing.
fn scanned_view(job: &Job, r: &Remedy, case: &SynthCase, path: &Path) -> Option<Job> {
    let Action::AddView {
        eye_mm,
        look_at_mm,
        spacing_mm,
    } = &r.action
    else {
        return None;
    };
    let t = iso_from_rows(&case.truth.t_robot_from_part).ok()?;
    let view = (Point3::from(*eye_mm), Point3::from(*look_at_mm));
    let p = &case.truth.params;
    let cloud =
        crate::planner::synth::scan_from(&case.real, &case.flash, &t, view, *spacing_mm, p).ok()?;
    if cloud.points.len() < 100 {
        return None;
    }
    written(job, r, cloud, path)
}

/// The scatter a rescan remedy asks for (infinite for any other).
fn scatter_of(r: &Remedy) -> f64 {
    match r.action {
        Action::Rescan { scatter_mm, .. } => scatter_mm,
        _ => f64::INFINITY,
    }
}

/// The job with the part scanned again as the rescan remedy `r` asks: the
/// case generated anew with its scanner's noise and stitching errors
/// scaled by 0.9 x the scatter asked for over the scan's measured one (the
/// same part, flash, pose and picks; a scanner that much finer), written
/// to `path` and replacing the job's scans; none where `r` is no rescan.
fn rescanned_job(job: &Job, r: &Remedy, case: &SynthCase, path: &Path) -> Option<Job> {
    let Action::Rescan { scatter_mm, now_mm } = r.action else {
        return None;
    };
    if now_mm <= 0.0 {
        return None;
    }
    let k = RESCAN_SPARE * scatter_mm / now_mm;
    let mut p = case.truth.params.clone();
    p.noise_mm *= k;
    p.stitch_mm *= k;
    p.stitch_deg *= k;
    let again = crate::planner::synth::generate(&p, &Progress::default()).ok()?;
    written(job, r, again.scan, path)
}

/// The job with `cloud` (robot frame) written to `path` in the scanner's
/// frame, as a scanner writes it, and given to the job as remedy `r` asks.
fn written(
    job: &Job,
    r: &Remedy,
    mut cloud: crate::planner::geometry::cloud::PointCloud,
    path: &Path,
) -> Option<Job> {
    let scan_from_robot = iso_from_rows(&job.t_robot_from_scan).ok()?.inverse();
    cloud
        .points
        .iter_mut()
        .for_each(|q| *q = scan_from_robot * *q);
    crate::planner::io::write_cloud_ply(path, &cloud).ok()?;
    let mut j = job.clone();
    r.add_scan(&mut j, path).ok()?;
    Some(j)
}

/// The job with four point pairs an operator clicks: the CAD's extreme
/// vertices along x and y, their true places in the robot frame, each
/// click 0.5 mm off (alternating directions).
fn aligned_by_pairs(job: &Job, case: &SynthCase) -> Option<Job> {
    let t = iso_from_rows(&case.truth.t_robot_from_part).ok()?;
    let v = &case.nominal.vertices;
    let pick =
        |key: &dyn Fn(&Point3) -> f64| v.iter().copied().max_by(|a, b| key(a).total_cmp(&key(b)));
    let pts: Vec<Point3> = [
        pick(&|p| p.x + 0.3 * p.y),
        pick(&|p| -p.x + 0.3 * p.y),
        pick(&|p| p.y - 0.3 * p.x),
        pick(&|p| -p.y - 0.3 * p.x),
    ]
    .into_iter()
    .flatten()
    .collect();
    let off = [
        nalgebra::Vector3::new(1.0, 0.0, 0.0),
        nalgebra::Vector3::new(0.0, 1.0, 0.0),
        nalgebra::Vector3::new(-1.0, 0.0, 0.0),
        nalgebra::Vector3::new(0.0, 0.0, 1.0),
    ];
    let mut j = job.clone();
    j.params.rigid.point_pairs = (pts.iter().zip(off))
        .map(|(p, o)| {
            let q = t * p + o * CLICK_MM;
            PointPair {
                cad: [p.x, p.y, p.z],
                scan: [q.x, q.y, q.z],
            }
        })
        .collect();
    j.params.rigid.choose_pose = String::new();
    Some(j)
}

/// How far a pose lies from the truth, mm: the farthest any corner of the
/// CAD's bounding box is moved (at the centre alone, a turn about an axis
/// through it, the rival of a near-symmetric part, would read as no error).
fn pose_error_mm(t_robot_from_part: &Iso3, case: &SynthCase) -> f64 {
    let (Ok(t), Some(b)) = (
        iso_from_rows(&case.truth.t_robot_from_part),
        case.nominal.aabb(),
    ) else {
        return f64::INFINITY;
    };
    let e: Iso3 = t.inverse() * t_robot_from_part;
    (0..8)
        .map(|k| {
            let pick = |bit: usize, lo: f64, hi: f64| if k & bit == 0 { lo } else { hi };
            let c = Point3::new(
                pick(1, b.min.x, b.max.x),
                pick(2, b.min.y, b.max.y),
                pick(4, b.min.z, b.max.z),
            );
            (e * c - c).norm()
        })
        .fold(0.0, f64::max)
}

/// The plan after one remedy of a refused TC-NICP plan (`remedies`: its
/// gate's), run on `pl` (its stages reused up to the first the remedy
/// changes): the first that passes the gate, with what was applied; of the
/// pose choices the truth picks one. None where nothing could be tried.
pub fn after_one_remedy(
    job: &Job,
    remedies: &[Remedy],
    pl: &mut Pipeline,
    (case, dir): (&SynthCase, &Path),
    progress: &Progress,
) -> Result<Option<(String, Plan)>> {
    let mut job = job.clone();
    job.method = Method::Tcnicp;
    let (choices, others) = candidates(&job, remedies, case, dir);
    // Of the pose choices, the plan that lies nearest the truth: one try.
    let mut chosen: Option<(f64, String, Plan)> = None;
    for (what, j) in choices {
        progress.check()?;
        pl.run(&j, Stage::Export, progress);
        let Some(plan) = pl.plan() else { continue };
        let err = pose_error_mm(&plan.rigid.t_robot_from_part, case);
        if chosen.as_ref().is_none_or(|c| err < c.0) {
            chosen = Some((err, what, plan));
        }
    }
    let mut last = chosen.map(|(_, what, plan)| (what, plan));
    if last.as_ref().is_some_and(|l| l.1.export.gate.passed) {
        return Ok(last);
    }
    let room = MAX_TRIES - usize::from(last.is_some());
    for (what, j) in others.into_iter().take(room) {
        progress.check()?;
        pl.run(&j, Stage::Export, progress);
        let Some(plan) = pl.plan() else { continue };
        let passed = plan.export.gate.passed;
        last = Some((what, plan));
        if passed {
            break;
        }
    }
    Ok(last)
}
