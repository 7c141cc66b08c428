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

/// The flange of joints `j` in the world frame (the viewer draws the arm
/// from it).
pub fn flange_world(cell: &RobotCell, j: &Joints) -> Iso3 {
    let base = iso_from_rows(&cell.t_world_from_base).unwrap_or_else(|_| Iso3::identity());
    base * forward(&cell.model.data(), j)
}
