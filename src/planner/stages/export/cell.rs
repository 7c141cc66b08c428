//! The robot cell's part of the export: the program's frame (home, a safe
//! point above the part, the approach, a lead-in in the burr plane from
//! outside the fin at the path's lowest-burr target, the lead-out and the
//! retract the same way), one arm configuration for all of it
//! ([`reach`]), each target's `confdata`, and the cycle time with the
//! frame's moves and the arm's speed and acceleration limits.

use crate::planner::algorithms::placement;
use crate::planner::algorithms::reach::{self, JointPath, ReachFault};
use crate::planner::geometry::math::{iso_from_rows, Iso3, Point3, Vec3};
use crate::planner::model::params::{ExportParams, FeedParams};
use crate::planner::model::robot::RobotCell;
use crate::planner::program::timing::{frame_time, joint_speed_excess};
use crate::planner::stages::export::ExportInput;
use nalgebra::{Translation3, UnitQuaternion};

pub use crate::planner::program::cell::{flange_world, CellFailure, CellOutput};
pub use crate::planner::program::frame::{ProgramFrame, STATIONS};

/// Moves between poses are checked every this many mm (a linear move's
/// poses in between must be taken too).
const CHECK_STEP_MM: f64 = 5.0;

/// The outward direction at each target: from its contact point to its
/// tool centre point.
fn outward(i: &ExportInput) -> Vec<Vec3> {
    let p = i.path;
    p.tcp
        .iter()
        .zip(&p.contact)
        .zip(&p.normal)
        .map(|((t, c), n)| {
            let d = t - c;
            if d.norm() > 1e-9 {
                d
            } else {
                *n
            }
        })
        .collect()
}

/// The cell stage of the export: frame, configuration, `confdata`, times.
pub fn run(
    i: &ExportInput,
    p: &ExportParams,
    fp: &FeedParams,
    cell: &RobotCell,
    program_feed_mm_s: &[f64],
) -> crate::planner::core::error::Result<CellOutput> {
    let path = i.path;
    let n = path.tcp.len();
    let frame = ProgramFrame::new(
        &path.tcp,
        &path.orientation,
        &outward(i),
        &i.heights.height_mm,
        &path.axis(),
        path.closed,
        p,
    );
    let arm = cell.model.data();
    let t_world_from_base = iso_from_rows(&cell.t_world_from_base)?;
    let base_from_world = t_world_from_base.inverse();
    let seq = frame.sequence(path.closed);
    let (poses, label) = chain(path, &frame, &seq);
    let flange: Vec<Iso3> = poses
        .iter()
        .map(|t| reach::flange_in_base(&base_from_world, t, p.tool_length_mm))
        .collect();
    let home_deg = cell.home_deg;
    let mut out = CellOutput {
        arm: arm.name.to_string(),
        robot: cell.clone(),
        frame,
        checked: cell.check,
        home_deg,
        target_joints: Vec::new(),
        target_conf: vec![[0; 4]; n],
        station_conf: [[0; 4]; 6],
        station_joints: Vec::new(),
        failure: None,
        faulty_targets: Vec::new(),
        faulty_kinds: Vec::new(),
        placement: None,
        cfx: None,
        min_wrist_deg: f64::NAN,
        min_elbow_deg: f64::NAN,
        min_shoulder_mm: f64::NAN,
        min_limit_margin_deg: f64::NAN,
        path_time_s: crate::planner::stages::feed::cycle_time(
            program_feed_mm_s,
            &path.segment_lengths(),
            path.closed,
        ),
        frame_time_s: 0.0,
        cycle_time_s: 0.0,
    };
    let r = reach::plan(cell, &flange);
    for (ci, f) in r.pose_faults.iter().enumerate() {
        if let (Some(f), Some(k)) = (f, label[ci]) {
            if let Ok(t) = seq[k] {
                if !out.faulty_targets.contains(&t) {
                    out.faulty_targets.push(t);
                    count_kind(&mut out.faulty_kinds, f.kind_words());
                }
            }
        }
    }
    let jp: Option<JointPath> = match r.path {
        Ok(jp) => Some(jp),
        Err(f) => {
            out.failure = Some(failure_at(path, &seq, &label, f.index, f.fault));
            // Where the base could stand instead.
            out.placement = placement::search(cell, &poses, p.tool_length_mm);
            None
        }
    };
    if let Some(jp) = &jp {
        take_joints(&mut out, jp, &label, &seq, path.closed);
        // The path's moves at least as long as the joints' speeds allow.
        out.path_time_s += joint_speed_excess(
            &arm.max_speed_deg_s,
            &jp.joints,
            &label,
            &seq,
            program_feed_mm_s,
            &poses,
        );
    }
    out.frame_time_s = frame_time(&out, p, fp, cell, &path.tcp, program_feed_mm_s, path.closed);
    out.cycle_time_s = out.path_time_s + out.frame_time_s;
    if !cell.check {
        out.target_conf = vec![[0; 4]; n];
        out.station_conf = [[0; 4]; 6];
        out.failure = None;
        out.faulty_targets.clear();
        out.faulty_kinds.clear();
        out.placement = None;
    }
    Ok(out)
}

fn count_kind(kinds: &mut Vec<(String, usize)>, kind: String) {
    match kinds.iter_mut().find(|(k, _)| *k == kind) {
        Some((_, n)) => *n += 1,
        None => kinds.push((kind, 1)),
    }
    kinds.sort_by_key(|k| std::cmp::Reverse(k.1));
}

/// The chain of TCP poses (robot world frame) the program goes through:
/// every move's end, and poses every 5 mm between; each labelled with its
/// place in `seq` (none for the poses between).
fn chain(
    path: &crate::planner::stages::path::PathOutput,
    frame: &ProgramFrame,
    seq: &[Result<usize, usize>],
) -> (Vec<Iso3>, Vec<Option<usize>>) {
    let at = |e: &Result<usize, usize>| -> (Point3, UnitQuaternion<f64>) {
        match e {
            Ok(k) => (path.tcp[*k], path.orientation[*k]),
            Err(k) => (frame.stations[*k], frame.orientation),
        }
    };
    let mut poses: Vec<Iso3> = Vec::new();
    let mut label: Vec<Option<usize>> = Vec::new();
    for (k, e) in seq.iter().enumerate() {
        let (p1, q1) = at(e);
        if k > 0 {
            let (p0, q0) = at(&seq[k - 1]);
            let steps = ((p1 - p0).norm() / CHECK_STEP_MM).ceil() as usize;
            for s in 1..steps {
                let t = s as f64 / steps as f64;
                let q = q0.slerp(&q1, t);
                poses.push(world_pose(path.t_robot_from_part, p0 + (p1 - p0) * t, q));
                label.push(None);
            }
        }
        poses.push(world_pose(path.t_robot_from_part, p1, q1));
        label.push(Some(k));
    }
    (poses, label)
}

/// The refused pose `chain_index` named: the target (index, arc length) or
/// frame point whose move it ends, or lies on the way to.
fn failure_at(
    path: &crate::planner::stages::path::PathOutput,
    seq: &[Result<usize, usize>],
    label: &[Option<usize>],
    chain_index: usize,
    fault: ReachFault,
) -> CellFailure {
    let k = label[chain_index..]
        .iter()
        .flatten()
        .next()
        .copied()
        .unwrap_or(seq.len() - 1);
    let way = if label[chain_index].is_none() {
        "on the way to "
    } else {
        ""
    };
    match seq[k] {
        Ok(t) => CellFailure {
            target: Some(t),
            at: format!(
                "{way}target {} (s = {:.1} mm)",
                t + 1,
                path.s_mm.get(t).copied().unwrap_or(0.0)
            ),
            fault,
        },
        Err(s) => CellFailure {
            target: None,
            at: format!("{way}{}", STATIONS[s]),
            fault,
        },
    }
}

/// The joints, `confdata` and margins of the configuration found, into
/// each target (path index) and frame point.
fn take_joints(
    out: &mut CellOutput,
    jp: &JointPath,
    label: &[Option<usize>],
    seq: &[Result<usize, usize>],
    closed: bool,
) {
    let n = out.target_conf.len();
    let mut tj = vec![[0.0; 6]; n];
    let mut sj = vec![[0.0; 6]; 6];
    for (ci, l) in label.iter().enumerate() {
        if let Some(k) = l {
            match seq[*k] {
                Ok(t) => {
                    tj[t] = jp.joints[ci];
                    out.target_conf[t] = jp.conf[ci];
                }
                Err(s) => {
                    sj[s] = jp.joints[ci];
                    out.station_conf[s] = jp.conf[ci];
                }
            }
        }
    }
    // A closed loop's first target is visited twice: the first visit's joints.
    if closed {
        let first = label
            .iter()
            .position(|l| l.is_some_and(|k| seq[k] == Ok(frame_first(&out.frame))));
        if let Some(ci) = first {
            tj[frame_first(&out.frame)] = jp.joints[ci];
        }
    }
    out.target_joints = tj;
    out.station_joints = sj;
    out.cfx = jp.conf.first().map(|c| c[3]);
    out.min_wrist_deg = jp.min_wrist_deg;
    out.min_elbow_deg = jp.min_elbow_deg;
    out.min_shoulder_mm = jp.min_shoulder_mm;
    out.min_limit_margin_deg = jp.min_limit_margin_deg;
}

fn frame_first(f: &ProgramFrame) -> usize {
    f.order[0]
}

fn world_pose(t_robot_from_part: Iso3, p: Point3, q: UnitQuaternion<f64>) -> Iso3 {
    t_robot_from_part * Iso3::from_parts(Translation3::from(p.coords), q)
}
