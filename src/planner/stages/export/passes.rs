//! The arm on the smaller tools' passes: each pass's frame (a safe point, the
//! approach, the lead-in from outside the part at its first target, the
//! lead-out and the retract at its last), one configuration for it with the
//! pass's own tool on the flange, its `confdata`, and the arm against its
//! cell along it. Each pass starts and ends at home (the tool is changed
//! there), so each may take its own configuration.

use crate::planner::geometry::math::{iso_from_rows, Vec3};
use crate::planner::model::params::ExportParams;
use crate::planner::model::robot::{CellSetup, RobotCell};
use crate::planner::program::cell::split_rolls;
use crate::planner::program::chain::{place, Points};
use crate::planner::program::collide::{Collision, Sweep};
use crate::planner::program::frame::ProgramFrame;
use crate::planner::stages::export::cell::obstacles;
use crate::planner::stages::export::ExportInput;
use crate::planner::stages::path::ToolPass;
use serde::Serialize;

/// The arm on one pass.
#[derive(Debug, Clone, Serialize)]
pub struct PassCell {
    /// The tool's `tooldata` name.
    pub tool: String,
    pub frame: ProgramFrame,
    /// Each target's and frame point's `confdata` (zeros when unchecked).
    pub target_conf: Vec<[i32; 4]>,
    pub station_conf: [[i32; 4]; 6],
    /// The tool's roll at each target, degrees (empty: none).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub target_roll_deg: Vec<f64>,
    /// The first pose refused, in words ("target 3 (s = 18.0 mm): ...").
    pub failure: Option<String>,
    pub collision: Option<Collision>,
    pub min_wrist_deg: f64,
    /// The pass's time at its feeds and its frame's linear moves, s.
    pub time_s: f64,
}

/// The pass's export parameters: the first tool's, its own length.
pub fn pass_params(p: &ExportParams, ps: &ToolPass) -> ExportParams {
    ExportParams {
        tool_length_mm: ps.tool.length_mm,
        tool_name: ps.tool.name.clone(),
        ..p.clone()
    }
}

/// Each pass's arm, its feeds `feeds` (mm/s, one per target).
pub fn run(
    i: &ExportInput,
    p: &ExportParams,
    cell: &RobotCell,
    setup: &CellSetup,
    feeds: &[Vec<f64>],
) -> crate::planner::core::error::Result<Vec<PassCell>> {
    let path = i.path;
    if path.passes.is_empty() {
        return Ok(Vec::new());
    }
    let base = iso_from_rows(&cell.t_world_from_base)?;
    let base_from_world = base.inverse();
    let arm = cell.model.data();
    let obstacles = obstacles(i, cell, setup);
    let mut out = Vec::new();
    for (ps, feed) in path.passes.iter().zip(feeds) {
        let pp = pass_params(p, ps);
        let n = ps.tcp.len();
        let outward: Vec<Vec3> = (ps.tcp.iter().zip(&ps.contact).zip(&ps.normal))
            .map(|((t, c), nn)| if (t - c).norm() > 1e-9 { t - c } else { *nn })
            .collect();
        let frame = ProgramFrame::new(
            &ps.tcp,
            &ps.orientation,
            &outward,
            &vec![0.0; n],
            &path.axis(),
            false,
            &pp,
        );
        let seq = frame.sequence(false);
        let planned = Points {
            tcp: &ps.tcp,
            orientation: &ps.orientation,
            t_robot_from_part: path.t_robot_from_part,
            closed: false,
            frame: &frame,
            seq: &seq,
        }
        .plan(cell, &pp, &base_from_world);
        let mut pc = PassCell {
            tool: ps.tool.name.clone(),
            frame,
            target_conf: vec![[0; 4]; n],
            station_conf: [[0; 4]; 6],
            target_roll_deg: Vec::new(),
            failure: None,
            collision: None,
            min_wrist_deg: f64::NAN,
            time_s: time_s(ps, feed, &pp),
        };
        if cell.check {
            match &planned.reach.path {
                Ok(jp) => {
                    for (ci, l) in planned.label.iter().enumerate() {
                        match l.map(|k| seq[k]) {
                            Some(Ok(t)) => pc.target_conf[t] = jp.conf[ci],
                            Some(Err(s)) => pc.station_conf[s] = jp.conf[ci],
                            None => {}
                        }
                    }
                    pc.min_wrist_deg = jp.min_wrist_deg;
                    let sweep = Sweep {
                        arm: &arm,
                        home: cell.home_deg.map(f64::to_radians),
                        joints: &jp.joints,
                        label: &planned.label,
                        seq: &seq,
                        s_mm: &ps.s_mm,
                        flange_from_tcp: &planned.mount,
                        setup,
                    };
                    pc.collision = obstacles.as_ref().and_then(|o| sweep.run(&base, o, false));
                }
                Err(f) => {
                    let (_, at) = place(&ps.s_mm, &seq, &planned.label, f.index);
                    pc.failure = Some(format!("{at}: {}", f.fault.describe()));
                }
            }
            let n = pc.target_conf.len();
            let rolls = split_rolls(&planned.roll_deg, &seq, n, &mut pc.frame.station_roll_deg);
            pc.target_roll_deg = rolls.unwrap_or_default();
        }
        out.push(pc);
    }
    Ok(out)
}

/// The pass at its feeds, and its frame's straight moves at the approach
/// and travel speeds, s (the tool change and the joint moves home are the
/// cell's: not counted).
fn time_s(ps: &ToolPass, feed: &[f64], p: &ExportParams) -> f64 {
    let at_feed: f64 = (ps.segment_lengths().iter().zip(feed))
        .map(|(d, v)| d / v.max(0.1))
        .sum();
    let frame = 2.0 * p.approach_mm / p.approach_speed_mm_s.max(0.1)
        + 2.0 * p.safe_height_mm / p.travel_speed_mm_s.max(0.1);
    at_feed + frame
}
