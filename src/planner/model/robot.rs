//! The robot arms deburr knows, from public kinematic data: each arm's
//! ortho-parallel geometry with a spherical wrist in the parameters of
//! Brandstötter, Angerer, Hofbaur (2014), "An analytical solution of the
//! inverse kinematics problem of industrial serial manipulators with an
//! ortho-parallel basis and a spherical wrist" (the OPW parameters `a1`,
//! `a2`, `b`, `c1`..`c4`), its joint limits and speeds. Lengths in mm,
//! angles in degrees as the robot controller counts them (ABB's axes 1-6).

use serde::{Deserialize, Serialize};

/// An arm model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum RobotModel {
    /// ABB IRB 2600-12/1.65.
    #[default]
    Irb2600_12_165,
    /// ABB IRB 4600-60/2.05.
    Irb4600_60_205,
}

/// An arm's kinematic data.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmData {
    pub name: &'static str,
    /// OPW geometry, mm: `a1` the shoulder's offset along x from axis 1,
    /// `a2` the elbow's offset (negative: the wrist above axis 3 at zero),
    /// `b` the lateral offset, `c1` the shoulder's height, `c2` the upper
    /// arm, `c3` the forearm to the wrist centre, `c4` the wrist centre to
    /// the flange.
    pub a1: f64,
    pub a2: f64,
    pub b: f64,
    pub c1: f64,
    pub c2: f64,
    pub c3: f64,
    pub c4: f64,
    /// The OPW angle of each joint where the controller reads 0, degrees
    /// (axis 3: its zero is the forearm level, 90° in the OPW frame).
    pub offsets_deg: [f64; 6],
    /// Joint limits, degrees (lower, upper).
    pub limits_deg: [(f64, f64); 6],
    /// Largest joint speeds, degrees per second.
    pub max_speed_deg_s: [f64; 6],
}

impl RobotModel {
    pub const ALL: [RobotModel; 2] = [RobotModel::Irb2600_12_165, RobotModel::Irb4600_60_205];

    /// The arm's data. Sources:
    ///
    /// - IRB 2600-12/1.65: link lengths from ROS-Industrial's
    ///   `abb_irb2600_support/urdf/irb2600_12_165_macro.xacro` (joint origins
    ///   445, 150, 700, 115, 795, 85 mm: the modified DH d1, a1, a2, a3, d4,
    ///   d6 of the kinematics catalogues), speeds from its joint velocities
    ///   (175, 175, 175, 360, 360, 500 °/s); limits A1 ±180°, A2 -95..155°,
    ///   A3 -180..75°, A4 ±400°, A5 ±120°, A6 ±400° as ABB's product
    ///   specification gives them (issue 24).
    /// - IRB 4600-60/2.05: ROS-Industrial's
    ///   `abb_irb4600_support/urdf/irb4600_60_205_macro.xacro` (joint
    ///   origins 495, 175, 900, 175, 960, 135 mm; limits A1 ±180°, A2
    ///   -90..150°, A3 -180..75°, A4 ±400°, A5 -125..120°, A6 ±400°;
    ///   speeds 175, 175, 175, 250, 250, 360 °/s).
    pub fn data(self) -> ArmData {
        match self {
            RobotModel::Irb2600_12_165 => ArmData {
                name: "ABB IRB 2600-12/1.65",
                a1: 150.0,
                a2: -115.0,
                b: 0.0,
                c1: 445.0,
                c2: 700.0,
                c3: 795.0,
                c4: 85.0,
                offsets_deg: [0.0, 0.0, 90.0, 0.0, 0.0, 0.0],
                limits_deg: [
                    (-180.0, 180.0),
                    (-95.0, 155.0),
                    (-180.0, 75.0),
                    (-400.0, 400.0),
                    (-120.0, 120.0),
                    (-400.0, 400.0),
                ],
                max_speed_deg_s: [175.0, 175.0, 175.0, 360.0, 360.0, 500.0],
            },
            RobotModel::Irb4600_60_205 => ArmData {
                name: "ABB IRB 4600-60/2.05",
                a1: 175.0,
                a2: -175.0,
                b: 0.0,
                c1: 495.0,
                c2: 900.0,
                c3: 960.0,
                c4: 135.0,
                offsets_deg: [0.0, 0.0, 90.0, 0.0, 0.0, 0.0],
                limits_deg: [
                    (-180.0, 180.0),
                    (-90.0, 150.0),
                    (-180.0, 75.0),
                    (-400.0, 400.0),
                    (-125.0, 120.0),
                    (-400.0, 400.0),
                ],
                max_speed_deg_s: [175.0, 175.0, 175.0, 250.0, 250.0, 360.0],
            },
        }
    }
}

/// The robot cell as the job describes it (`[robot]`): which arm, where
/// its base stands in the robot world frame (the frame the scans are
/// calibrated to and the work object is given in), its home joints, and
/// what the planner refuses. The tool is the export's `tooldata`
/// (`params.export.tool_length_mm`, `tool_mass_kg`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RobotCell {
    pub model: RobotModel,
    /// The arm's base in the robot world frame (row-major 4x4, mm).
    #[serde(rename = "T_world_from_base")]
    pub t_world_from_base: [[f64; 4]; 4],
    /// The home position the program starts and ends at, degrees.
    pub home_deg: [f64; 6],
    /// Check reach, limits, singularities and configuration (a failure
    /// refuses the plan); off: the program carries `[0, 0, 0, 0]` and
    /// `ConfL \Off`, and its header says so.
    pub check: bool,
    /// Refuse a pose with |A5| under this (the wrist singularity), degrees.
    pub min_wrist_deg: f64,
    /// Refuse a pose with the elbow this close to stretched or folded,
    /// degrees.
    pub min_elbow_deg: f64,
    /// Refuse a pose with the wrist centre this close to axis 1, mm.
    pub min_shoulder_mm: f64,
    /// A joint turning more than this between poses 5 mm apart (or
    /// closer) is a flip, degrees.
    pub max_joint_step_deg: f64,
    /// Joint acceleration for the cycle-time estimate, degrees/s² (not
    /// published for these arms: an assumption, scaled by `AccSet`).
    pub joint_accel_deg_s2: f64,
    /// TCP acceleration of the approach and retract moves, mm/s² (scaled
    /// by `AccSet`).
    pub tcp_accel_mm_s2: f64,
}

impl Default for RobotCell {
    fn default() -> Self {
        RobotCell {
            model: RobotModel::default(),
            t_world_from_base: [
                [1.0, 0.0, 0.0, 0.0],
                [0.0, 1.0, 0.0, 0.0],
                [0.0, 0.0, 1.0, 0.0],
                [0.0, 0.0, 0.0, 1.0],
            ],
            home_deg: [0.0, 0.0, 0.0, 0.0, 30.0, 0.0],
            check: true,
            min_wrist_deg: 5.0,
            min_elbow_deg: 5.0,
            min_shoulder_mm: 50.0,
            max_joint_step_deg: 30.0,
            joint_accel_deg_s2: 300.0,
            tcp_accel_mm_s2: 1000.0,
        }
    }
}

impl RobotCell {
    /// Checks the cell's numbers (the home against the arm's limits).
    pub fn validate(&self) -> std::result::Result<(), String> {
        let arm = self.model.data();
        crate::planner::geometry::math::iso_from_rows(&self.t_world_from_base)
            .map_err(|e| format!("robot: T_world_from_base: {e}"))?;
        for (i, (h, (lo, hi))) in self.home_deg.iter().zip(&arm.limits_deg).enumerate() {
            if !(h.is_finite() && (*lo..=*hi).contains(h)) {
                return Err(format!(
                    "robot: home_deg A{} = {h}° is outside the {}'s limits {lo}..{hi}°",
                    i + 1,
                    arm.name
                ));
            }
        }
        for (w, v, hi) in [
            ("min_wrist_deg", self.min_wrist_deg, 90.0),
            ("min_elbow_deg", self.min_elbow_deg, 90.0),
            ("min_shoulder_mm", self.min_shoulder_mm, 1000.0),
            ("max_joint_step_deg", self.max_joint_step_deg, 180.0),
        ] {
            if !(v.is_finite() && (0.0..=hi).contains(&v)) {
                return Err(format!("robot: {w} = {v} must be within 0..{hi}"));
            }
        }
        for (w, v) in [
            ("joint_accel_deg_s2", self.joint_accel_deg_s2),
            ("tcp_accel_mm_s2", self.tcp_accel_mm_s2),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("robot: {w} = {v} must be > 0"));
            }
        }
        if self.max_joint_step_deg <= 0.0 {
            return Err("robot: max_joint_step_deg must be > 0".into());
        }
        Ok(())
    }
}

impl ArmData {
    /// The links' radii for the collision check and the viewer, mm: the
    /// base (axis 1 to half the shoulder's height), the column (to axis 1's
    /// top), the shoulder to axis 2, the upper arm, the elbow's offset, the
    /// forearm and the wrist (the IRB 2600's outline from ABB's product
    /// drawing, rounded up, scaled with the upper arm for the others).
    pub fn link_radii_mm(&self) -> [f64; 7] {
        let s = self.c2 / 700.0;
        [160.0, 110.0, 90.0, 90.0, 70.0, 60.0, 50.0].map(|r| r * s)
    }
}

/// A fixture solid: a box in the robot world frame, mm.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FixtureBox {
    /// Its name in the messages ("post", "clamp 2").
    pub name: String,
    pub min_mm: [f64; 3],
    pub max_mm: [f64; 3],
}

/// The cell round the arm (`[cell]`): what the arm's links, the spindle
/// and the tool holder must keep clear of along the whole program.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CellSetup {
    /// Check the arm against the part's CAD, the table and the fixture (a
    /// meeting refuses the plan).
    pub check_collision: bool,
    /// The table's top (robot world frame z), mm; none: no table (only the
    /// job can say where it is: a part may stand on it or on a fixture).
    pub table_z_mm: Option<f64>,
    /// Fixture solids (`[[cell.fixture]]`).
    pub fixture: Vec<FixtureBox>,
    /// A fixture as a mesh file (STL, OBJ or PLY, robot world frame, mm;
    /// relative to the job file), checked as the part's CAD is.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fixture_mesh: Option<std::path::PathBuf>,
    /// Nothing of the arm within this of anything, mm.
    pub clearance_mm: f64,
    /// The spindle and tool holder: a cylinder of this radius from the
    /// flange along the tool's axis to `tool_stickout_mm` short of the TCP
    /// (the file's free length, which the tool checks cover), mm; none:
    /// the whole tool is free length, as the tool checks see it (no holder
    /// below the flange).
    pub spindle_radius_mm: f64,
    pub tool_stickout_mm: Option<f64>,
    /// The placement search's grid round the program: rings (from a fifth
    /// of the arm's reach out to all of it) and bearings per ring.
    pub placement_rings: usize,
    pub placement_bearings: usize,
}

impl Default for CellSetup {
    fn default() -> Self {
        CellSetup {
            check_collision: true,
            table_z_mm: None,
            fixture: Vec::new(),
            fixture_mesh: None,
            clearance_mm: 5.0,
            spindle_radius_mm: 30.0,
            tool_stickout_mm: None,
            placement_rings: 26,
            placement_bearings: 36,
        }
    }
}

impl CellSetup {
    /// The file's free length below the holder, mm (the whole tool where
    /// the job gives none).
    pub fn stickout_mm(&self, tool_length_mm: f64) -> f64 {
        self.tool_stickout_mm.unwrap_or(tool_length_mm)
    }

    /// Checks the cell's numbers.
    pub fn validate(&self, tool_length_mm: f64) -> std::result::Result<(), String> {
        for (w, v) in [
            ("clearance_mm", self.clearance_mm),
            ("spindle_radius_mm", self.spindle_radius_mm),
            ("tool_stickout_mm", self.stickout_mm(tool_length_mm)),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!("cell: {w} = {v} must be >= 0"));
            }
        }
        if self.stickout_mm(tool_length_mm) > tool_length_mm {
            return Err(format!(
                "cell: tool_stickout_mm = {} is longer than the tool ({tool_length_mm} mm)",
                self.stickout_mm(tool_length_mm)
            ));
        }
        if !(2..=200).contains(&self.placement_rings)
            || !(4..=720).contains(&self.placement_bearings)
        {
            return Err(format!(
                "cell: placement_rings = {} must be 2 to 200 and placement_bearings = {} 4 to 720",
                self.placement_rings, self.placement_bearings
            ));
        }
        if let Some(z) = self.table_z_mm {
            if !z.is_finite() {
                return Err("cell: table_z_mm must be a number".into());
            }
        }
        for f in &self.fixture {
            let ok = (0..3).all(|k| {
                f.min_mm[k].is_finite() && f.max_mm[k].is_finite() && f.min_mm[k] < f.max_mm[k]
            });
            if !ok {
                return Err(format!(
                    "cell: fixture `{}`: min_mm must be below max_mm on every axis",
                    f.name
                ));
            }
        }
        Ok(())
    }
}
