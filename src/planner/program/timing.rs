//! The program's predicted times: trapezoidal moves between rest points,
//! the time the joints' speed limits add to the path's moves, and the
//! frame's moves (home, safe point, approach, lead-in, lead-out, retract,
//! back home) with the spindle's ramp.

use crate::planner::algorithms::kinematics::{forward, Joints};
use crate::planner::geometry::math::{Iso3, Point3};
use crate::planner::model::params::{ExportParams, FeedParams};
use crate::planner::model::robot::RobotCell;
use crate::planner::program::cell::CellOutput;

/// Time to move `d` at most at `v` with acceleration `a` from rest to
/// rest.
pub fn trapezoid(d: f64, v: f64, a: f64) -> f64 {
    if d <= 0.0 {
        0.0
    } else if d < v * v / a {
        2.0 * (d / a).sqrt()
    } else {
        d / v + v / a
    }
}

/// The time the joints' speed limits add to the path's moves at their
/// feeds, s.
pub fn joint_speed_excess(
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
pub fn frame_time(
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
