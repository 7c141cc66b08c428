//! The robot cell's part of the export: the program's frame (home, a safe
//! point above the part, the approach, a lead-in in the burr plane from
//! outside the fin at the path's lowest-burr target, the lead-out and the
//! retract the same way), one arm configuration for all of it
//! ([`reach`]), each target's `confdata`, and the cycle time with the
//! frame's moves and the arm's speed and acceleration limits.

use crate::planner::algorithms::kinematics::Joints;
use crate::planner::algorithms::placement;
use crate::planner::algorithms::reach::{JointPath, ReachFault};
use crate::planner::geometry::math::{iso_from_rows, Iso3, Vec3};
use crate::planner::model::params::{ExportParams, FeedParams};
use crate::planner::model::robot::{CellSetup, RobotCell};
use crate::planner::program::chain::{place, Points};
use crate::planner::program::collide::{self, Collision, Sweep};
use crate::planner::program::timing::{frame_time, joint_speed_excess};
use crate::planner::stages::export::ExportInput;

pub use crate::planner::program::cell::{flange_world, CellFailure, CellOutput};
pub use crate::planner::program::frame::{ProgramFrame, STATIONS};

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
    setup: &CellSetup,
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
    let planned = Points {
        tcp: &path.tcp,
        orientation: &path.orientation,
        t_robot_from_part: path.t_robot_from_part,
        closed: path.closed,
        frame: &frame,
        seq: &seq,
    }
    .plan(cell, p, &base_from_world);
    let (poses, label) = (&planned.poses, &planned.label);
    let path_time_s = crate::planner::stages::feed::cycle_time(
        program_feed_mm_s,
        &path.segment_lengths(),
        path.closed,
    );
    let mut out = CellOutput::new(cell, frame.clone(), n, path_time_s);
    let r = planned.reach;
    count_faults(&mut out, &r.pose_faults, label, &seq);
    let obstacles = obstacles(i, cell, setup);
    let home = cell.home_deg.map(f64::to_radians);
    let sweep_at = |base: &Iso3, joints: &[Joints], arm_only: bool| -> Option<Collision> {
        let sweep = Sweep {
            arm: &arm,
            home,
            joints,
            label,
            seq: &seq,
            s_mm: &path.s_mm,
            flange_from_tcp: &planned.mount,
            setup,
        };
        sweep.run(base, obstacles.as_ref()?, arm_only)
    };
    out.collision_checked = obstacles.is_some();
    let jp: Option<JointPath> = match r.path {
        Ok(jp) => {
            out.collision = sweep_at(&t_world_from_base, &jp.joints, false);
            Some(jp)
        }
        Err(f) => {
            out.failure = Some(failure_at(path, &seq, label, f.index, f.fault));
            None
        }
    };
    if out.failure.is_some() || out.collision.as_ref().is_some_and(Collision::by_arm) {
        // Where the base could stand instead, the arm clear of the cell
        // (what follows the tool meets the same wherever it stands).
        let clear = |base: &Iso3, jp: &JointPath| sweep_at(base, &jp.joints, true).is_none();
        let grid = (setup.placement_rings, setup.placement_bearings);
        out.placement = placement::search(cell, poses, &planned.mount, &clear, grid);
    }
    if let Some(jp) = &jp {
        take_joints(&mut out, jp, label, &seq, path.closed);
        out.take_rolls(&planned.roll_deg, &seq);
        // The path's moves at least as long as the joints' speeds allow.
        out.path_time_s += joint_speed_excess(
            &arm.max_speed_deg_s,
            &jp.joints,
            label,
            &seq,
            program_feed_mm_s,
            poses,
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

/// What the arm keeps clear of (where the job checks collisions): the
/// located part, the table, the fixture boxes and mesh.
pub fn obstacles(
    i: &ExportInput,
    cell: &RobotCell,
    setup: &CellSetup,
) -> Option<crate::planner::algorithms::collision::Obstacles> {
    let fixture = i.inputs.fixture.as_ref().map(|f| &f.0);
    let t = &i.path.t_robot_from_part;
    (cell.check && setup.check_collision)
        .then(|| collide::obstacles(setup, &i.inputs.cad, t, fixture))
}

/// The reach map of a plan's program (its chain of poses as the cell
/// checked it, rolls included) over the floor round it, with the arm of
/// `cell` ([`placement::reach_map`]); `cell_mm` the map's cell.
pub fn reach_map(
    i: &ExportInput,
    e: &crate::planner::stages::export::ExportOutput,
    cell: &RobotCell,
    cell_mm: f64,
) -> Option<placement::ReachMap> {
    let (path, c) = (i.path, &e.cell);
    let seq = c.frame.sequence(path.closed);
    let roll: Vec<f64> = (seq.iter())
        .map(|k| match k {
            Ok(t) => c.target_roll_deg.get(*t).copied().unwrap_or(0.0),
            Err(s) => c.frame.station_roll_deg[*s],
        })
        .collect();
    let points = Points {
        tcp: &path.tcp,
        orientation: &path.orientation,
        t_robot_from_part: path.t_robot_from_part,
        closed: path.closed,
        frame: &c.frame,
        seq: &seq,
    };
    let (poses, _) = points.chain(&roll);
    let mount = crate::planner::algorithms::reach::tool_mount(
        e.params.tool_length_mm,
        e.params.tool_tilt_deg,
    );
    placement::reach_map(cell, &poses, &mount, cell_mm)
}

/// The targets no configuration takes on its own, counted by their kind.
fn count_faults(
    out: &mut CellOutput,
    faults: &[Option<ReachFault>],
    label: &[Option<usize>],
    seq: &[Result<usize, usize>],
) {
    for (ci, f) in faults.iter().enumerate() {
        if let (Some(f), Some(k)) = (f, label[ci]) {
            if let Ok(t) = seq[k] {
                if !out.faulty_targets.contains(&t) {
                    out.faulty_targets.push(t);
                    count_kind(&mut out.faulty_kinds, f.kind_words());
                }
            }
        }
    }
}

fn count_kind(kinds: &mut Vec<(String, usize)>, kind: String) {
    match kinds.iter_mut().find(|(k, _)| *k == kind) {
        Some((_, n)) => *n += 1,
        None => kinds.push((kind, 1)),
    }
    kinds.sort_by_key(|k| std::cmp::Reverse(k.1));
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
    let (target, at) = place(&path.s_mm, seq, label, chain_index);
    CellFailure { target, at, fault }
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
