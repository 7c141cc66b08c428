//! The robot cell's result for one plan: the arm, the program's frame, one
//! configuration's joints and `confdata` for every pose, the first pose
//! refused and why, the predicted times ([`timing`]).
//!
//! [`timing`]: crate::planner::program::timing

use crate::planner::algorithms::kinematics::{forward, Joints};
use crate::planner::algorithms::reach::ReachFault;
use crate::planner::geometry::math::{iso_from_rows, Iso3};
use crate::planner::model::robot::RobotCell;
use crate::planner::program::frame::ProgramFrame;
use serde::Serialize;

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
    /// How many of them for each kind of fault (the first met at each).
    pub faulty_kinds: Vec<(String, usize)>,
    /// Where refused: the base position that takes the whole program in
    /// one configuration with the widest margins, if one does.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub placement: Option<crate::planner::algorithms::placement::Placement>,
    /// The tool's roll about its own axis at each target (path index),
    /// degrees, where the roll search widened the margins (empty: none;
    /// the frame points' in `frame.station_roll_deg`).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub target_roll_deg: Vec<f64>,
    /// Whether the arm was checked against its cell, and where it meets it
    /// (the closest meeting).
    pub collision_checked: bool,
    pub collision: Option<crate::planner::program::collide::Collision>,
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

impl CellOutput {
    /// Nothing planned yet: the cell, the frame, `n` targets, the path's
    /// time at its feeds.
    pub fn new(cell: &RobotCell, frame: ProgramFrame, n: usize, path_time_s: f64) -> CellOutput {
        CellOutput {
            arm: cell.model.data().name.to_string(),
            robot: cell.clone(),
            frame,
            checked: cell.check,
            home_deg: cell.home_deg,
            target_joints: Vec::new(),
            target_conf: vec![[0; 4]; n],
            station_conf: [[0; 4]; 6],
            station_joints: Vec::new(),
            failure: None,
            faulty_targets: Vec::new(),
            faulty_kinds: Vec::new(),
            placement: None,
            target_roll_deg: Vec::new(),
            collision_checked: false,
            collision: None,
            cfx: None,
            min_wrist_deg: f64::NAN,
            min_elbow_deg: f64::NAN,
            min_shoulder_mm: f64::NAN,
            min_limit_margin_deg: f64::NAN,
            path_time_s,
            frame_time_s: 0.0,
            cycle_time_s: 0.0,
        }
    }

    /// Target `i`'s tool orientation `q` with its roll.
    pub fn target_orientation(
        &self,
        i: usize,
        q: &nalgebra::UnitQuaternion<f64>,
    ) -> nalgebra::UnitQuaternion<f64> {
        let d = self.target_roll_deg.get(i).copied().unwrap_or(0.0);
        crate::planner::program::frame::rolled(q, d)
    }

    /// The rolls found (degrees, one per point of `seq`: the frame's
    /// sequence), into each target (path index) and frame point.
    pub fn take_rolls(&mut self, rolls: &[f64], seq: &[Result<usize, usize>]) {
        let n = self.target_conf.len();
        if let Some(t) = split_rolls(rolls, seq, n, &mut self.frame.station_roll_deg) {
            self.target_roll_deg = t;
        }
    }

    /// The range of the tool's roll over the targets and frame points,
    /// degrees (none where nothing is rolled).
    pub fn roll_range(&self) -> Option<(f64, f64)> {
        let all = self
            .target_roll_deg
            .iter()
            .chain(&self.frame.station_roll_deg);
        let (lo, hi) = all.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), r| {
            (a.min(*r), b.max(*r))
        });
        (!self.target_roll_deg.is_empty()).then_some((lo, hi))
    }
}

/// The rolls found (degrees, one per point of `seq`: a frame's sequence)
/// split into each of `n` targets' (path index; returned) and each frame
/// point's (into `station_roll_deg`); none where there are no rolls.
pub fn split_rolls(
    rolls: &[f64],
    seq: &[Result<usize, usize>],
    n: usize,
    station_roll_deg: &mut [f64; 6],
) -> Option<Vec<f64>> {
    if rolls.is_empty() {
        return None;
    }
    let mut t = vec![0.0; n];
    for (k, e) in seq.iter().enumerate() {
        match e {
            Ok(i) => t[*i] = rolls[k],
            Err(s) => station_roll_deg[*s] = rolls[k],
        }
    }
    Some(t)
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

/// The flange of joints `j` in the world frame (the viewer draws the arm
/// from it).
pub fn flange_world(cell: &RobotCell, j: &Joints) -> Iso3 {
    let base = iso_from_rows(&cell.t_world_from_base).unwrap_or_else(|_| Iso3::identity());
    base * forward(&cell.model.data(), j)
}
