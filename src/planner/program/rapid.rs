//! ABB RAPID text for an IRC5 controller.
//!
//! One module (more when the path is long): a header comment (sources,
//! parameters, date, method, tolerances, the arm and its configuration,
//! predicted times); `tooldata` of the file (TCP at the tip,
//! `tool_length_mm` along the flange's z); a `wobjdata` whose user frame is
//! the located part's pose in the robot world frame (the frame the scans
//! are calibrated to; the arm's base stands in it at the job's
//! `robot.T_world_from_base`), so every `robtarget` is in the part frame
//! and relocalising a new part changes only the work object; positions in
//! mm with 3 decimals, unit quaternions (q1 = w) with 8, the `confdata` of
//! the configuration chosen for the whole program ([`crate::planner::algorithms::reach`]),
//! external axes `9E9`; one `speeddata` per feed (each move names the speed
//! of its target: the planned feed rounded down to 0.1 mm/s).
//!
//! `main`: `ConfJ`/`ConfL \On` (`\Off` only when the job turns the check
//! off), `SingArea`, `AccSet`; `MoveAbsJ` home, a joint move to the safe
//! point above the part, spindle on (`SetDO` + `WaitTime` for the ramp, or
//! a loud comment when no signal is configured) and compliance pressure
//! (`SetAO`); down to the approach point, the lead-in in the burr plane from
//! outside the fin to the lowest-burr target, the path, the lead-out and
//! the retract the same way, off, the safe point, home. Identifiers are at
//! most 32 characters, lines at most 250; the moves are split into
//! routines of `moves_per_routine` and the routines across modules of at
//! most `max_module_lines` lines.
//!
//! The text is made from a [`Program`]: a checked plan, decoupled from the
//! pipeline (the export stage builds it, tests build one by hand).

use crate::planner::core::error::{Error, Result};
use crate::planner::geometry::math::{Iso3, Point3};
use crate::planner::model::params::ExportParams;
use crate::planner::program::frame::{ProgramFrame, STATIONS};
pub use crate::planner::program::passes::PassProgram;
pub use crate::planner::program::rapid_text::{comment, rapid_quat, Confdata};
use crate::planner::program::rapid_text::{pose, quat_text, robtarget, speed_name, tenths};
use nalgebra::UnitQuaternion;
use std::fmt::Write as _;

/// One module file.
#[derive(Debug, Clone, PartialEq)]
pub struct ModuleText {
    pub file_name: String,
    pub module_name: String,
    pub text: String,
}

/// What the RAPID text is made from: a checked plan, decoupled from the
/// pipeline's outputs (tests build one by hand).
#[derive(Debug, Clone)]
pub struct Program {
    /// Header comment lines (without the `!`).
    pub header: Vec<String>,
    pub params: ExportParams,
    /// The work object's user frame: the part in the robot base frame.
    pub wobj: Iso3,
    pub closed: bool,
    /// Tool centre point and tool frame of each target, part frame.
    pub targets: Vec<(Point3, UnitQuaternion<f64>)>,
    /// Feed of each target, mm/s (rounded down to 0.1 mm/s in the text).
    pub feed_mm_s: Vec<f64>,
    /// Home, the frame points and the order the moves visit the targets.
    pub frame: ProgramFrame,
    pub home_deg: [f64; 6],
    /// Each target's and frame point's `confdata` (`ConfJ \On`, `ConfL
    /// \On`); `None`: not checked, `[0, 0, 0, 0]` and `\Off`.
    pub conf: Option<Confdata>,
    /// The smaller tools' passes after the path, each after a tool change
    /// (pass 2, 3, …; empty: one tool).
    pub passes: Vec<PassProgram>,
}

/// The program's modules.
/// What the modules of one program share.
struct Layout<'a> {
    prog: &'a Program,
    /// `\\WObj:=` and the work object's name.
    wobj: String,
    /// Each target's name and speed (tenths of mm/s), the distinct speeds.
    names: Vec<String>,
    speeds: Vec<u32>,
    distinct: Vec<u32>,
    /// The routines' ranges of moves (positions in `frame.order`).
    chunks: Vec<(usize, usize)>,
}

/// The program's modules.
pub fn render_program(prog: &Program) -> Result<Vec<ModuleText>> {
    let p = &prog.params;
    let n = prog.targets.len();
    if n < 2 || prog.feed_mm_s.len() != n {
        return Err(Error::invalid(format!(
            "export: a program needs at least 2 targets with one feed each, got {n} and {}",
            prog.feed_mm_s.len()
        )));
    }
    if n > 99_999 {
        return Err(Error::invalid(format!(
            "export: {n} targets; RAPID target names allow at most 99999 (use a larger spacing)"
        )));
    }
    let speeds: Vec<u32> = prog.feed_mm_s.iter().map(|&v| tenths(v)).collect();
    let mut distinct = speeds.clone();
    for ps in &prog.passes {
        if ps.targets.len() < 2 || ps.feed_mm_s.len() != ps.targets.len() {
            return Err(Error::invalid(format!(
                "export: the {} pass needs at least 2 targets with one feed each, got {} and {}",
                ps.tool_name,
                ps.targets.len(),
                ps.feed_mm_s.len()
            )));
        }
        if ps.tool_name == p.tool_name {
            return Err(Error::invalid(format!(
                "export: the pass's tool is named {} like the first tool: give it its own name",
                ps.tool_name
            )));
        }
        distinct.extend(ps.feed_mm_s.iter().map(|&v| tenths(v)));
    }
    distinct.sort_unstable();
    distinct.dedup();
    if prog.frame.order.len() != n || prog.conf.as_ref().is_some_and(|c| c.0.len() != n) {
        return Err(Error::invalid(format!(
            "export: the program's frame orders {} targets, its confdata {}, for {n} targets",
            prog.frame.order.len(),
            prog.conf.as_ref().map_or(n, |c| c.0.len())
        )));
    }
    // Routines of at most `moves_per_routine` moves.
    let chunks: Vec<(usize, usize)> = (0..n)
        .step_by(p.moves_per_routine)
        .map(|s| (s, (s + p.moves_per_routine).min(n)))
        .collect();
    let l = Layout {
        prog,
        wobj: format!("\\WObj:={}", p.work_object),
        names: (0..n).map(|i| format!("p{:05}", i + 1)).collect(),
        speeds,
        distinct,
        chunks,
    };
    let modules = pack_routines(&l)?;
    let mut out = Vec::new();
    for (mi, routines) in modules.iter().enumerate() {
        out.push(module_text(&l, mi, modules.len(), routines)?);
    }
    Ok(out)
}

/// Module `mi` of `count`: the data (the first module), the targets of its
/// routines, `main` (the first) and its routines; refused over the module's
/// line limit or with a line over 250 characters.
fn module_text(l: &Layout, mi: usize, count: usize, routines: &[usize]) -> Result<ModuleText> {
    let (prog, p) = (l.prog, &l.prog.params);
    let module_name = if mi == 0 {
        p.module_name.clone()
    } else {
        format!("{}{}", p.module_name, mi + 1)
    };
    let file_name = if mi == 0 {
        "program.mod".to_string()
    } else {
        format!("program_{}.mod", mi + 1)
    };
    let mut s = String::new();
    let _ = writeln!(s, "MODULE {module_name}");
    if mi == 0 {
        write_data(&mut s, l);
    } else {
        let what = format!("deburr: targets and moves, part {} of {count}", mi + 1);
        comment(&mut s, "  ", &what);
    }
    for &k in routines {
        let (a0, b0) = l.chunks[k];
        for &i in &prog.frame.order[a0..b0] {
            let t = &prog.targets[i];
            let _ = writeln!(
                s,
                "  CONST robtarget {} := {};",
                l.names[i],
                robtarget(&t.0, &t.1, &l.conf(i))
            );
        }
    }
    if mi == 0 {
        for (k, ps) in prog.passes.iter().enumerate() {
            ps.write_targets(&mut s, k + 2);
        }
        write_main(&mut s, l);
    }
    for &k in routines {
        write_routine(&mut s, l, k);
    }
    if mi == 0 {
        for (k, ps) in prog.passes.iter().enumerate() {
            ps.write_routine(&mut s, k + 2, &l.wobj);
        }
    }
    let _ = writeln!(s, "ENDMODULE");
    let lines = s.lines().count();
    if lines > p.max_module_lines {
        return Err(Error::invalid(format!(
            "export: module {module_name} came out at {lines} lines, over the limit of {}",
            p.max_module_lines
        )));
    }
    if let Some(l) = s.lines().find(|l| l.len() > 250) {
        return Err(Error::invalid(format!(
            "export: a line of {} characters (limit 250): {}...",
            l.len(),
            &l[..60.min(l.len())]
        )));
    }
    Ok(ModuleText {
        file_name,
        module_name,
        text: s,
    })
}

fn routine_name(k: usize) -> String {
    format!("Path{}", k + 1)
}

/// The routines of each module: as many as fit `max_module_lines` (module
/// 1 also holds the header, the data and `main`).
fn pack_routines(l: &Layout) -> Result<Vec<Vec<usize>>> {
    let (p, chunks) = (&l.prog.params, &l.chunks);
    let routine_lines = |c: &(usize, usize)| 2 * (c.1 - c.0) + 4;
    // Module 1's fixed part: header, data, main; the others a few lines.
    let passes: usize = l.prog.passes.iter().map(PassProgram::lines).sum();
    let fixed1 = l.prog.header.len() + 16 + l.distinct.len() + 30 + chunks.len() + passes;
    let fixed_k = 6;
    let mut modules: Vec<Vec<usize>> = vec![Vec::new()];
    let mut lines = fixed1;
    for (k, c) in chunks.iter().enumerate() {
        let need = routine_lines(c);
        let fixed = if modules.len() == 1 { fixed1 } else { fixed_k };
        if need + fixed > p.max_module_lines {
            return Err(Error::invalid(format!(
                "export: a routine of {} moves does not fit a module of {} lines (lower moves_per_routine)",
                c.1 - c.0,
                p.max_module_lines
            )));
        }
        let last = modules.len() - 1;
        if lines + need > p.max_module_lines && !modules[last].is_empty() {
            modules.push(Vec::new());
            lines = fixed_k;
        }
        let last = modules.len() - 1;
        modules[last].push(k);
        lines += need;
    }
    Ok(modules)
}

impl Layout<'_> {
    /// Target `i`'s confdata (zeros when not checked).
    fn conf(&self, i: usize) -> [i32; 4] {
        self.prog.conf.as_ref().map_or([0; 4], |c| c.0[i])
    }
    fn station_conf(&self, k: usize) -> [i32; 4] {
        self.prog.conf.as_ref().map_or([0; 4], |c| c.1[k])
    }
}

/// Module 1's header comment, tool, work object, home, speeds and the
/// frame's targets.
fn write_data(s: &mut String, l: &Layout) {
    let (prog, p) = (l.prog, &l.prog.params);
    for h in &prog.header {
        comment(s, "  ", h);
    }
    tooldata(s, &p.tool_name, p.tool_length_mm, p);
    let mut named = vec![p.tool_name.clone()];
    for ps in &prog.passes {
        if !named.contains(&ps.tool_name) {
            tooldata(s, &ps.tool_name, ps.tool_length_mm, p);
            named.push(ps.tool_name.clone());
        }
    }
    let t = prog.wobj;
    let _ = writeln!(
        s,
        "  PERS wobjdata {} := [FALSE, TRUE, \"\", {}, [[0, 0, 0], [1, 0, 0, 0]]];",
        p.work_object,
        pose(&Point3::from(t.translation.vector), &t.rotation)
    );
    let h = prog.home_deg;
    let _ = writeln!(
        s,
        "  CONST jointtarget jHome := [[{:.3}, {:.3}, {:.3}, {:.3}, {:.3}, {:.3}], [9E9, 9E9, 9E9, 9E9, 9E9, 9E9]];",
        h[0], h[1], h[2], h[3], h[4], h[5]
    );
    let _ = writeln!(
        s,
        "  CONST speeddata vTravel := [{:.1}, 200, 5000, 1000];",
        p.travel_speed_mm_s
    );
    let _ = writeln!(
        s,
        "  CONST speeddata vApproach := [{:.1}, 500, 5000, 1000];",
        p.approach_speed_mm_s
    );
    for &v in &l.distinct {
        let _ = writeln!(
            s,
            "  CONST speeddata {} := [{}.{}, 500, 5000, 1000];",
            speed_name(v),
            v / 10,
            v % 10
        );
    }
    for (k, name) in STATIONS.iter().enumerate() {
        let _ = writeln!(
            s,
            "  CONST robtarget {name} := {};",
            robtarget(
                &prog.frame.stations[k],
                &prog.frame.station_orientation(k),
                &l.station_conf(k)
            )
        );
    }
}

/// A tool's `tooldata`: its TCP `length_mm` along its axis, tilted about
/// the flange's y as the job says, the first tool's mass at half the length.
fn tooldata(s: &mut String, name: &str, length_mm: f64, p: &ExportParams) {
    let m = crate::planner::algorithms::reach::tool_mount(length_mm, p.tool_tilt_deg);
    let (t, c) = (m.translation.vector, m.translation.vector * 0.5);
    let _ = writeln!(
        s,
        "  PERS tooldata {name} := [TRUE, [[{:.3}, {:.3}, {:.3}], [{}]], [{:.3}, [{:.3}, {:.3}, {:.3}], [1, 0, 0, 0], 0, 0, 0]];",
        t.x,
        t.y,
        t.z,
        quat_text(&m.rotation),
        p.tool_mass_kg,
        c.x,
        c.y,
        c.z
    );
}

/// `main`: home, the safe point, spindle and pressure on, the approach
/// and the lead-in, the routines, back to the start on a closed path, the
/// lead-out and the retract, off, the safe point, home.
fn write_main(s: &mut String, l: &Layout) {
    let (prog, p, wobj) = (l.prog, &l.prog.params, &l.wobj);
    let (names, speeds) = (&l.names, &l.speeds);
    let order = &prog.frame.order;
    let (first, last) = (order[0], order[order.len() - 1]);
    let tool = &p.tool_name;
    let conf = if prog.conf.is_some() { "On" } else { "Off" };
    let _ = writeln!(s);
    let _ = writeln!(s, "  PROC main()");
    let _ = writeln!(s, "    ConfJ \\{conf};");
    let _ = writeln!(s, "    ConfL \\{conf};");
    let _ = writeln!(
        s,
        "    SingArea \\{};",
        if p.sing_area_wrist { "Wrist" } else { "Off" }
    );
    let _ = writeln!(s, "    AccSet {:.0}, {:.0};", p.acc_pct, p.acc_ramp_pct);
    let _ = writeln!(s, "    MoveAbsJ jHome\\NoEOffs, vTravel, fine, {tool};");
    let _ = writeln!(s, "    MoveJ pSafe, vTravel, z10, {tool} {wobj};");
    if p.spindle_signal.is_empty() {
        comment(
            s,
            "    ",
            "WARNING: no spindle signal configured (params.export.spindle_signal): the spindle is never switched",
        );
    }
    crate::planner::program::passes::spindle(s, p, true);
    let _ = writeln!(s, "    MoveL pApproach, vTravel, z1, {tool} {wobj};");
    let _ = writeln!(s, "    MoveL pLeadIn, vApproach, fine, {tool} {wobj};");
    for k in 0..l.chunks.len() {
        let _ = writeln!(s, "    {};", routine_name(k));
    }
    let end = if prog.closed {
        let _ = writeln!(
            s,
            "    MoveL {}, {}, fine, {tool} {wobj};",
            names[first],
            speed_name(speeds[last].min(speeds[first])),
        );
        first
    } else {
        last
    };
    let _ = writeln!(
        s,
        "    MoveL pLeadOut, {}, fine, {tool} {wobj};",
        speed_name(speeds[end])
    );
    let _ = writeln!(s, "    MoveL pRetract, vApproach, z1, {tool} {wobj};");
    crate::planner::program::passes::spindle(s, p, false);
    let _ = writeln!(s, "    MoveJ pSafeOut, vTravel, z10, {tool} {wobj};");
    let _ = writeln!(s, "    MoveAbsJ jHome\\NoEOffs, vTravel, fine, {tool};");
    for (k, ps) in prog.passes.iter().enumerate() {
        ps.write_main(s, k + 2, p, wobj);
    }
    if !prog.passes.is_empty() {
        let ask = format!("deburr: mount {tool} again for the next part");
        crate::planner::program::passes::tool_change(s, p, &ask);
    }
    let _ = writeln!(s, "  ENDPROC");
}

/// One routine: a linear move to each of its targets at its feed, in the
/// program's order.
fn write_routine(s: &mut String, l: &Layout, k: usize) {
    let (prog, p, wobj) = (l.prog, &l.prog.params, &l.wobj);
    let n = l.names.len();
    let (a0, b0) = l.chunks[k];
    let _ = writeln!(s);
    let _ = writeln!(s, "  PROC {}()", routine_name(k));
    for pos in a0..b0 {
        let i = prog.frame.order[pos];
        let zone = if pos + 1 == n && !prog.closed {
            "fine"
        } else {
            p.zone.as_str()
        };
        let _ = writeln!(
            s,
            "    MoveL {}, {}, {zone}, {} {wobj};",
            l.names[i],
            speed_name(l.speeds[i]),
            p.tool_name
        );
    }
    let _ = writeln!(s, "  ENDPROC");
}
