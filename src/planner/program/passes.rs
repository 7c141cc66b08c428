//! The smaller tools' passes in the RAPID program: each pass's `tooldata`,
//! its targets and frame points (`p2_00001`, `pSafe_2`, … for pass 2), and
//! in `main`, after the first tool's path is back home: the tool change
//! (a digital output and the input waited for, or a FlexPendant message and
//! `Stop` until the operator presses Start), the pass from its own safe
//! point, lead-in, moves, lead-out and retract, home again; after the last
//! pass the change back to the first tool, so every program starts and
//! ends with it mounted.

use crate::planner::geometry::math::Point3;
use crate::planner::model::params::ExportParams;
use crate::planner::program::frame::{ProgramFrame, STATIONS};
use nalgebra::UnitQuaternion;
use std::fmt::Write as _;

/// One pass of a smaller tool, as the program moves it.
#[derive(Debug, Clone)]
pub struct PassProgram {
    /// Its `tooldata` name, radius (mm, for the messages) and TCP along
    /// the flange's z, mm.
    pub tool_name: String,
    pub radius_mm: f64,
    pub tool_length_mm: f64,
    /// What it cuts, in words (a comment).
    pub what: String,
    /// Tool centre point and tool frame of each target, part frame, in the
    /// order of the moves.
    pub targets: Vec<(Point3, UnitQuaternion<f64>)>,
    pub feed_mm_s: Vec<f64>,
    pub frame: ProgramFrame,
    /// Each target's and frame point's `confdata` (`None`: unchecked).
    pub conf: Option<super::rapid_text::Confdata>,
}

impl PassProgram {
    /// Pass `k`'s (2, 3, …) target `i`'s name.
    pub fn target_name(k: usize, i: usize) -> String {
        format!("p{k}_{:05}", i + 1)
    }
    /// Pass `k`'s frame point `s`'s name.
    pub fn station_name(k: usize, s: usize) -> String {
        format!("{}_{k}", STATIONS[s])
    }
    fn conf(&self, i: usize) -> [i32; 4] {
        self.conf.as_ref().map_or([0; 4], |c| c.0[i])
    }
    fn station_conf(&self, s: usize) -> [i32; 4] {
        self.conf.as_ref().map_or([0; 4], |c| c.1[s])
    }
    /// Its lines in module 1's data: targets and frame points (`k`: its
    /// number in the program, 2 for the first pass).
    pub fn write_targets(&self, s: &mut String, k: usize) {
        for (i, t) in self.targets.iter().enumerate() {
            let _ = writeln!(
                s,
                "  CONST robtarget {} := {};",
                Self::target_name(k, i),
                super::rapid_text::robtarget(&t.0, &t.1, &self.conf(i))
            );
        }
        for st in 0..STATIONS.len() {
            let _ = writeln!(
                s,
                "  CONST robtarget {} := {};",
                Self::station_name(k, st),
                super::rapid_text::robtarget(
                    &self.frame.stations[st],
                    &self.frame.station_orientation(st),
                    &self.station_conf(st)
                )
            );
        }
    }
    /// Lines the pass adds to module 1 (targets, frame, main, routine).
    pub fn lines(&self) -> usize {
        2 * self.targets.len() + 40
    }
    /// Its routine `Pass{k}`: a linear move to each target at its feed.
    pub fn write_routine(&self, s: &mut String, k: usize, wobj: &str) {
        let n = self.targets.len();
        let _ = writeln!(s);
        let _ = writeln!(s, "  PROC Pass{k}()");
        for i in 0..n {
            let zone = if i + 1 == n { "fine" } else { "z0" };
            let _ = writeln!(
                s,
                "    MoveL {}, {}, {zone}, {} {wobj};",
                Self::target_name(k, i),
                super::rapid_text::speed_name(super::rapid_text::tenths(self.feed_mm_s[i])),
                self.tool_name
            );
        }
        let _ = writeln!(s, "  ENDPROC");
    }
    /// Its part of `main`: the change to its tool, then the pass from its
    /// safe point back home.
    pub fn write_main(&self, s: &mut String, k: usize, p: &ExportParams, wobj: &str) {
        let tool = &self.tool_name;
        super::rapid_text::comment(s, "    ", &format!("pass {k}: {}", self.what));
        let ask = format!("deburr: mount {tool} (radius {:.2} mm)", self.radius_mm);
        tool_change(s, p, &ask);
        let st = |i: usize| Self::station_name(k, i);
        let _ = writeln!(s, "    MoveJ {}, vTravel, z10, {tool} {wobj};", st(0));
        spindle(s, p, true);
        let _ = writeln!(s, "    MoveL {}, vTravel, z1, {tool} {wobj};", st(1));
        let _ = writeln!(s, "    MoveL {}, vApproach, fine, {tool} {wobj};", st(2));
        let _ = writeln!(s, "    Pass{k};");
        let last = super::rapid_text::tenths(self.feed_mm_s.last().copied().unwrap_or(1.0));
        let _ = writeln!(
            s,
            "    MoveL {}, {}, fine, {tool} {wobj};",
            st(3),
            super::rapid_text::speed_name(last)
        );
        let _ = writeln!(s, "    MoveL {}, vApproach, z1, {tool} {wobj};", st(4));
        spindle(s, p, false);
        let _ = writeln!(s, "    MoveJ {}, vTravel, z10, {tool} {wobj};", st(5));
        let _ = writeln!(s, "    MoveAbsJ jHome\\NoEOffs, vTravel, fine, {tool};");
    }
}

/// The tool change: the job's signal and the input waited for, or a
/// FlexPendant message and `Stop`.
pub fn tool_change(s: &mut String, p: &ExportParams, ask: &str) {
    if p.tool_change_signal.is_empty() {
        let text: String = format!("{ask}, then press Start")
            .chars()
            .take(80)
            .collect();
        let _ = writeln!(s, "    TPWrite \"{text}\";");
        let _ = writeln!(s, "    Stop;");
    } else {
        super::rapid_text::comment(s, "    ", ask);
        let _ = writeln!(s, "    SetDO {}, 1;", p.tool_change_signal);
        if !p.tool_change_done_signal.is_empty() {
            let _ = writeln!(s, "    WaitDI {}, 1;", p.tool_change_done_signal);
        }
        let _ = writeln!(s, "    SetDO {}, 0;", p.tool_change_signal);
    }
}

/// The spindle (and the compliance pressure) on before a path, off after.
pub fn spindle(s: &mut String, p: &ExportParams, on: bool) {
    if on {
        if !p.spindle_signal.is_empty() {
            let _ = writeln!(s, "    SetDO {}, 1;", p.spindle_signal);
            let _ = writeln!(s, "    WaitTime {:.2};", p.spindle_ramp_s);
        }
        if !p.pressure_signal.is_empty() {
            let _ = writeln!(
                s,
                "    SetAO {}, {:.4};",
                p.pressure_signal, p.pressure_value
            );
        }
    } else {
        if !p.pressure_signal.is_empty() {
            let _ = writeln!(s, "    SetAO {}, 0;", p.pressure_signal);
        }
        if !p.spindle_signal.is_empty() {
            let _ = writeln!(s, "    SetDO {}, 0;", p.spindle_signal);
        }
    }
}
