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
