//! Where the program goes besides the path: home, a safe point above the
//! part, the approach, a lead-in in the burr plane from outside the fin at
//! the path's lowest-burr target, the lead-out and the retract the same way.

use crate::planner::geometry::math::{Point3, Vec3};
use crate::planner::model::params::ExportParams;
use nalgebra::UnitQuaternion;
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
    /// The tool's roll about its own axis at each frame point, degrees
    /// (the cell's roll search; 0: none).
    pub station_roll_deg: [f64; 6],
}

/// `q` turned by `deg` about its own z (the tool's axis).
pub fn rolled(q: &UnitQuaternion<f64>, deg: f64) -> UnitQuaternion<f64> {
    if deg == 0.0 {
        return *q;
    }
    q * UnitQuaternion::from_axis_angle(&Vec3::z_axis(), deg.to_radians())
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
            station_roll_deg: [0.0; 6],
        }
    }

    /// The tool's orientation at frame point `k`, its roll applied.
    pub fn station_orientation(&self, k: usize) -> UnitQuaternion<f64> {
        rolled(&self.orientation, self.station_roll_deg[k])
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
