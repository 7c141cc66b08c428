//! The robot cell's part of the export: the program's frame (home, a safe
//! point above the part, the approach, a lead-in in the burr plane from
//! outside the fin at the path's lowest-burr target, the lead-out and the
//! retract the same way), one arm configuration for all of it
//! ([`reach`]), each target's `confdata`, and the cycle time with the
//! frame's moves and the arm's speed and acceleration limits.

use super::checks::Check;
use super::ExportInput;
use crate::planner::algorithms::kinematics::{forward, Joints};
use crate::planner::algorithms::reach::{self, JointPath, ReachFault};
use crate::planner::geometry::math::{iso_from_rows, Iso3, Point3, Vec3};
use crate::planner::model::params::{ExportParams, FeedParams};
use crate::planner::model::robot::RobotCell;
use nalgebra::{Translation3, UnitQuaternion};
use serde::Serialize;

/// The frame's points, in program order: `pSafe`, `pApproach`,
/// `pLeadIn`, (the path), `pLeadOut`, `pRetract`, `pSafeOut`.
pub const STATIONS: [&str; 6] = [
    "pSafe",
    "pApproach",
    "pLeadIn",
    "pLeadOut",
    "pRetract",
    "pSafeOut",
];

/// Where the program goes besides the path, part frame.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct ProgramFrame {
    /// Path indices in the order the moves visit them: a closed loop from
    /// its lowest-burr target round to the one before it (the program
    /// then closes it on the first); an open path as it is.
    pub order: Vec<usize>,
    /// The frame points ([`STATIONS`]), TCP positions, part frame.
    pub stations: [Point3; 6],
    /// The tool's orientation at the frame points (the first target's).
    pub orientation: UnitQuaternion<f64>,
}

impl ProgramFrame {
    /// The frame of a path: `tcp` and `orientation` of each target,
    /// `outward` the in-plane direction away from the part at each,
    /// `height_mm` the fin's height there, `axis` the tool axis (tip ->
    /// spindle).
    pub fn new(
        tcp: &[Point3],
        orientation: &[UnitQuaternion<f64>],
        outward: &[Vec3],
        height_mm: &[f64],
        axis: &Vec3,
        closed: bool,
        p: &ExportParams,
    ) -> ProgramFrame {
        let n = tcp.len();
        let start = if closed {
            // The lowest fin (the first of equals): the tool enters there.
            (0..n)
                .min_by(|&a, &b| height_mm[a].total_cmp(&height_mm[b]))
                .unwrap_or(0)
        } else {
            0
        };
        let order: Vec<usize> = (0..n).map(|k| (start + k) % n).collect();
        let end = if closed { start } else { n - 1 };
        let out = |i: usize| {
            let d = outward[i] - axis * outward[i].dot(axis);
            let d = if d.norm() > 1e-9 {
                d.normalize()
            } else {
                Vec3::x()
            };
            tcp[i] + d * (height_mm[i].max(0.0) + p.lead_clear_mm)
        };
        let (lead_in, lead_out) = (out(start), out(end));
        let approach = lead_in + axis * p.approach_mm;
        let retract = lead_out + axis * p.approach_mm;
        ProgramFrame {
            order,
            stations: [
                approach + axis * p.safe_height_mm,
                approach,
                lead_in,
                lead_out,
                retract,
                retract + axis * p.safe_height_mm,
            ],
            orientation: orientation[start],
        }
    }

    /// Where the moves go, in order, with what each point is: a frame
    /// point (`Err(k)`, [`STATIONS`]) or a target (`Ok(i)`, path index).
    /// A closed loop ends on its first target again.
    pub fn sequence(&self, closed: bool) -> Vec<Result<usize, usize>> {
        let mut v: Vec<Result<usize, usize>> = vec![Err(0), Err(1), Err(2)];
        v.extend(self.order.iter().map(|&i| Ok(i)));
        if closed {
            v.push(Ok(self.order[0]));
        }
        v.extend([Err(3), Err(4), Err(5)]);
        v
    }
}

/// The cell's result for one plan.
#[derive(Debug, Clone, Serialize)]
pub struct CellOutput {
    pub arm: String,
    /// The cell it was planned for (the viewer draws the arm from it).
    pub robot: RobotCell,
    pub frame: ProgramFrame,
    /// Whether reach and configuration were checked (`robot.check`).
    pub checked: bool,
    /// Home, degrees.
    pub home_deg: [f64; 6],
    /// Each target's joints (path index), radians; empty when unchecked
    /// or refused.
    pub target_joints: Vec<Joints>,
    /// Each target's and frame point's `confdata` (all zero when
    /// unchecked).
    pub target_conf: Vec<[i32; 4]>,
    pub station_conf: [[i32; 4]; 6],
    pub station_joints: Vec<Joints>,
    /// The first pose refused: where (a target's path index, or a frame
    /// point), and why.
    pub failure: Option<CellFailure>,
    /// Targets no configuration takes on its own (out of reach, past a
    /// limit or singular in every configuration), path index.
    pub faulty_targets: Vec<usize>,
    /// The chosen configuration's `cfx` and margins.
    pub cfx: Option<i32>,
    pub min_wrist_deg: f64,
    pub min_elbow_deg: f64,
    pub min_shoulder_mm: f64,
    pub min_limit_margin_deg: f64,
    /// Predicted times, s: the path at its feeds (with the joints' speed
    /// limits), the frame's moves (home, safe point, approach, lead-in,
    /// lead-out, retract, back home) and the spindle's ramp; their sum.
    pub path_time_s: f64,
    pub frame_time_s: f64,
    pub cycle_time_s: f64,
}

/// A refused pose.
#[derive(Debug, Clone, Serialize)]
pub struct CellFailure {
    /// The target (0-based path index) or `None` for a frame point.
    pub target: Option<usize>,
    /// "target 123 (s = 45.6 mm)" or "pLeadIn".
    pub at: String,
    pub fault: ReachFault,
}

impl CellFailure {
    pub fn line(&self) -> String {
        format!("{}: {}", self.at, self.fault.describe())
    }
}

/// Moves between poses are checked every this many mm (a linear move's
/// poses in between must be taken too).
const CHECK_STEP_MM: f64 = 5.0;

/// Time to move `d` at most at `v` with acceleration `a` from rest to
/// rest.
fn trapezoid(d: f64, v: f64, a: f64) -> f64 {
    if d <= 0.0 {
        0.0
    } else if d < v * v / a {
        2.0 * (d / a).sqrt()
    } else {
        d / v + v / a
    }
}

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
        if let (Some(_), Some(k)) = (f, label[ci]) {
            if let Ok(t) = seq[k] {
                if !out.faulty_targets.contains(&t) {
                    out.faulty_targets.push(t);
                }
            }
        }
    }
    let jp: Option<JointPath> = match r.path {
        Ok(jp) => Some(jp),
        Err(f) => {
            out.failure = Some(failure_at(path, &seq, &label, f.index, f.fault));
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
    }
    Ok(out)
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

/// The time the joints' speed limits add to the path's moves at their
/// feeds, s.
fn joint_speed_excess(
    max_speed_deg_s: &[f64; 6],
    joints: &[Joints],
    label: &[Option<usize>],
    seq: &[Result<usize, usize>],
    feed: &[f64],
    poses: &[Iso3],
) -> f64 {
    let mut extra = 0.0;
    for ci in 1..joints.len() {
        // Only moves toward a target (the path's own moves).
        let next = label[ci..].iter().flatten().next().copied();
        let Some(Ok(t)) = next.map(|k| seq[k]) else {
            continue;
        };
        let Some(Ok(_)) = label[..ci].iter().rev().flatten().next().map(|k| seq[*k]) else {
            continue;
        };
        let ds = (poses[ci].translation.vector - poses[ci - 1].translation.vector).norm();
        let t_feed = ds / feed[t].max(1e-6);
        let t_joint = (0..6)
            .map(|k| (joints[ci][k] - joints[ci - 1][k]).abs().to_degrees() / max_speed_deg_s[k])
            .fold(0.0, f64::max);
        extra += (t_joint - t_feed).max(0.0);
    }
    extra
}

/// The frame's moves, s: home -> safe point (joints), down to the
/// approach point and up from the retract at the travel speed, the
/// approach and retract at the approach speed, the lead-in and lead-out at the feed of
/// the target they meet, safe point -> home, and the spindle's ramp.
fn frame_time(
    out: &CellOutput,
    p: &ExportParams,
    fp: &FeedParams,
    cell: &RobotCell,
    tcp: &[Point3],
    feed: &[f64],
    closed: bool,
) -> f64 {
    let acc = p.acc_pct / 100.0;
    let s = &out.frame.stations;
    let tcp_a = cell.tcp_accel_mm_s2 * acc;
    let lin = |a: &Point3, b: &Point3, v: f64| trapezoid((b - a).norm(), v, tcp_a);
    let (va, vt) = (p.approach_speed_mm_s, p.travel_speed_mm_s);
    let start = out.frame.order[0];
    let end = if closed {
        start
    } else {
        *out.frame.order.last().unwrap_or(&start)
    };
    let mut t = lin(&s[0], &s[1], vt) + lin(&s[1], &s[2], va) + lin(&s[3], &s[4], va);
    t += lin(&s[4], &s[5], vt);
    t += trapezoid(
        (tcp[start] - s[2]).norm(),
        feed[start].max(0.1),
        fp.accel_mm_s2,
    );
    t += trapezoid((s[3] - tcp[end]).norm(), feed[end].max(0.1), fp.accel_mm_s2);
    // Joint moves: home -> safe and safe out -> home, each as long as its
    // slowest joint (speed limit, acceleration) or the travel speed allows.
    let speeds = cell.model.data().max_speed_deg_s;
    let ja = cell.joint_accel_deg_s2 * acc;
    let home: Joints = out.home_deg.map(f64::to_radians);
    let joint_move = |a: &Joints, b: &Joints, tcp_mm: f64| {
        (0..6)
            .map(|k| trapezoid((a[k] - b[k]).abs().to_degrees(), speeds[k], ja))
            .fold(tcp_mm / p.travel_speed_mm_s, f64::max)
    };
    if out.station_joints.len() == 6 {
        let arm = cell.model.data();
        let h = forward(&arm, &home).translation.vector;
        let d = |j: &Joints| (forward(&arm, j).translation.vector - h).norm();
        t += joint_move(&home, &out.station_joints[0], d(&out.station_joints[0]));
        t += joint_move(&out.station_joints[5], &home, d(&out.station_joints[5]));
    }
    if !p.spindle_signal.is_empty() {
        t += p.spindle_ramp_s;
    }
    t
}

/// The gate's check of the cell: every pose of the program taken in one
/// configuration.
pub fn check(c: &CellOutput, cell: &RobotCell) -> Option<Check> {
    if !c.checked {
        return None;
    }
    let failed = c.failure.is_some() as usize as f64;
    let mut ch = Check::new(
        "robot.configuration",
        "poses the arm cannot take in one configuration (reach, joint limits, singularities, flips)",
        failed,
        "<=",
        0.0,
        "poses",
    );
    ch = match &c.failure {
        Some(f) => ch
            .detail(format!(
                "{} ({}); {} target(s) no configuration takes at all",
                f.line(),
                c.arm,
                c.faulty_targets.len()
            ))
            .targets(f.target.into_iter().chain(c.faulty_targets.iter().copied())),
        None => ch.detail(format!(
            "{}: cfx {}, |A5| >= {:.1}° (limit {}°), elbow >= {:.1}° (limit {}°), wrist centre >= {:.0} mm from axis 1, joint limits >= {:.1}° away",
            c.arm,
            c.cfx.unwrap_or(0),
            c.min_wrist_deg,
            cell.min_wrist_deg,
            c.min_elbow_deg,
            cell.min_elbow_deg,
            c.min_shoulder_mm,
            c.min_limit_margin_deg
        )),
    };
    Some(ch)
}

/// The flange of joints `j` in the world frame (the viewer draws the arm
/// from it).
pub fn flange_world(cell: &RobotCell, j: &Joints) -> Iso3 {
    let base = iso_from_rows(&cell.t_world_from_base).unwrap_or_else(|_| Iso3::identity());
    base * forward(&cell.model.data(), j)
}
