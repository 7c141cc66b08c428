//! The pieces of RAPID text every program part writes: poses, targets,
//! speeds' names, comments.

use crate::planner::geometry::math::Point3;
use nalgebra::UnitQuaternion;
use std::fmt::Write as _;

/// Each target's `confdata` (path index) and each frame point's
/// ([`crate::planner::program::frame::STATIONS`]).
pub type Confdata = (Vec<[i32; 4]>, [[i32; 4]; 6]);

pub fn pose(p: &Point3, q: &UnitQuaternion<f64>) -> String {
    let q = rapid_quat(q);
    format!(
        "[[{:.3}, {:.3}, {:.3}], [{:.8}, {:.8}, {:.8}, {:.8}]]",
        p.x, p.y, p.z, q[0], q[1], q[2], q[3]
    )
}

/// A quaternion as `tooldata` writes it: `1, 0, 0, 0` for none.
pub fn quat_text(q: &UnitQuaternion<f64>) -> String {
    if q.angle() == 0.0 {
        return "1, 0, 0, 0".into();
    }
    let q = rapid_quat(q);
    format!("{:.8}, {:.8}, {:.8}, {:.8}", q[0], q[1], q[2], q[3])
}

pub fn robtarget(p: &Point3, q: &UnitQuaternion<f64>, c: &[i32; 4]) -> String {
    let q = rapid_quat(q);
    format!(
        "[[{:.3}, {:.3}, {:.3}], [{:.8}, {:.8}, {:.8}, {:.8}], [{}, {}, {}, {}], [9E9, 9E9, 9E9, 9E9, 9E9, 9E9]]",
        p.x, p.y, p.z, q[0], q[1], q[2], q[3], c[0], c[1], c[2], c[3]
    )
}

/// The speeddata name of a feed in tenths of mm/s.
pub fn speed_name(tenths: u32) -> String {
    format!("vF{tenths:04}")
}

pub fn tenths(v: f64) -> u32 {
    (v * 10.0 + 1e-6).floor().max(1.0) as u32
}

/// A comment line, cut to keep lines within 250 characters.
pub fn comment(out: &mut String, indent: &str, text: &str) {
    let mut t: String = text.chars().filter(|c| *c != '\n' && *c != '\r').collect();
    let room = 240 - indent.len();
    if t.chars().count() > room {
        t = t.chars().take(room - 3).collect::<String>() + "...";
    }
    let _ = writeln!(out, "{indent}! {}", t.trim_end());
}

/// A unit quaternion as RAPID orders it: q1 = w, then x, y, z.
pub fn rapid_quat(q: &UnitQuaternion<f64>) -> [f64; 4] {
    [q.w, q.i, q.j, q.k]
}
