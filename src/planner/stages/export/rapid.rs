//! The export stage's RAPID program: the [`Program`] of a checked plan
//! (its header: sources, parameters, date, method, tolerances, the arm and
//! its configuration, predicted times), rendered by
//! [`crate::planner::program::rapid`].

use crate::planner::core::error::{Error, Result};
use crate::planner::stages::export::{ExportInput, ExportOutput};

pub use crate::planner::program::rapid::{
    render_program, Confdata, ModuleText, PassProgram, Program,
};

/// The header lines (without the comment marks).
fn header(i: &ExportInput, e: &ExportOutput, date: &str) -> Vec<String> {
    let (f, h, path, inputs) = (i.feed, i.heights, i.path, i.inputs);
    let mut l = vec![
        format!(
            "deburr {}: adaptive deburring program",
            env!("CARGO_PKG_VERSION")
        ),
        format!("generated: {date}"),
        format!("method: {}", format!("{:?}", path.method).to_lowercase()),
        format!("CAD: {} ({})", inputs.cad_file.path, inputs.cad_file.units),
        format!("CAD sha256: {}", inputs.cad_file.pin.sha256),
    ];
    for s in &inputs.scan_files {
        l.push(format!(
            "scan: {} ({}, {} points)",
            s.path, s.units, s.count
        ));
        l.push(format!("scan sha256: {}", s.pin.sha256));
    }
    let t = &inputs.tolerances;
    for d in &t.dimensions {
        l.push(format!(
            "tolerance {}: {:.3} mm {:+.3}/{:+.3} mm, {} levels",
            d.name, d.nominal_mm, d.lower_mm, d.upper_mm, d.levels
        ));
    }
    l.push(format!("profile tolerance: {:.3} mm", t.profile_mm));
    let pp = &path.params;
    l.push(format!(
        "tool: rotary file radius {:.2} mm, contact height {:.2} mm, axial offset {:.2} mm; tooldata TCP {:.1} mm along {}",
        pp.tool_radius_mm,
        pp.contact_height_mm,
        pp.axial_offset_mm,
        e.params.tool_length_mm,
        if e.params.tool_tilt_deg == 0.0 {
            "flange z".to_string()
        } else {
            format!("its axis, tilted {:.1}° from flange z about flange y", e.params.tool_tilt_deg)
        }
    ));
    if let Some((lo, hi)) = e.cell.roll_range() {
        l.push(format!(
            "tool roll about its own axis: {lo:.0}..{hi:.0}° (the roll search, for one configuration with |A5| >= {:.1}°, limit ±{:.0}°)",
            e.cell.min_wrist_deg, e.params.tool_roll_deg
        ));
    }
    l.push(format!(
        "path: {} targets at {:.2} mm, contour {:.1} mm, {}; TCP smoothing max {:.3} mm",
        path.tcp.len(),
        pp.spacing_mm,
        path.length_mm,
        if path.closed { "closed loop" } else { "open" },
        path.smoothing.max_dev_mm
    ));
    if pp.wall_refine_max_mm > 0.0 {
        l.push(format!(
            "contact: refined on the scanned wall, at most {:.2} mm out; {} of {} points see the wall, {} moved out (median {:.3} mm)",
            pp.wall_refine_max_mm, path.wall.measured, path.wall.of, path.wall.moved, path.wall.median_mm
        ));
    } else {
        l.push("contact: not refined on the scanned wall (wall_refine_max_mm = 0)".into());
    }
    l.push(format!(
        "burr height: grid {:.2} mm, max {:.2} mm, mean {:.2} mm",
        h.params.cell_mm, h.max_height_mm, h.mean_height_mm
    ));
    let fp = &f.params;
    let table: Vec<String> = fp
        .table_mm_mm_s
        .iter()
        .map(|e| format!("{}->{}", e[0], e[1]))
        .collect();
    l.push(format!(
        "feed: table depth mm->mm/s {}, safety factor {}, clamp [{}, {}] mm/s, accel {} mm/s2",
        table.join(" "),
        fp.safety_factor,
        fp.min_feed_mm_s,
        fp.max_feed_mm_s,
        fp.accel_mm_s2
    ));
    let s = &f.summary;
    l.push(format!(
        "predicted cycle time: {:.1} s along the path (constant feed {:.2} mm/s: {:.1} s; saving {:.1} %)",
        e.program_cycle_time_s, s.constant_feed_mm_s, s.constant_cycle_time_s, e.program_saving_pct
    ));
    l.extend(cell_lines(e));
    l.push("frames: wobj user frame = located part in the robot base frame; targets in the part (CAD) frame, mm".into());
    gate_lines(i, e, l)
}

/// The header's lines on the gate (appended to `l`): its settings, every
/// check, what it was told not to look at, the spans the tool bridges; a
/// refused plan written with `--force` starts with every failure.
fn gate_lines(i: &ExportInput, e: &ExportOutput, mut l: Vec<String>) -> Vec<String> {
    let path = i.path;
    let g = &e.gate;
    let ep = &e.params;
    l.push(format!(
        "gate: max step {} mm; contact points against the tolerances: {}; {} plan checks, {} failed",
        ep.max_step_mm,
        if ep.check_admissible {
            format!("on (slack {} mm)", ep.admissible_slack_mm)
        } else {
            "OFF".to_string()
        },
        g.checks.len(),
        g.failed_checks().count()
    ));
    for c in &g.checks {
        l.push(format!("  check {}", c.line()));
    }
    for d in &g.disabled {
        l.push(format!("gate DISABLED: {d}"));
    }
    for c in &g.changed_limits {
        l.push(format!("check limit CHANGED: {c}"));
    }
    for u in &path.unreachable {
        l.push(format!(
            "tool cannot reach s = {:.1}..{:.1} mm ({:.1} mm, {:.1} mm wide, up to {:.2} mm left): bridged",
            u.from_s_mm, u.to_s_mm, u.length_mm, u.width_mm, u.uncut_depth_mm
        ));
    }
    for (k, (ps, pc)) in path.passes.iter().zip(&e.pass_cells).enumerate() {
        l.push(format!(
            "pass {}: {}; predicted {:.1} s plus the tool change",
            k + 2,
            pass_words(ps),
            pc.time_s
        ));
    }
    if !g.passed {
        let mut front = vec![
            "WARNING: FORCED. The export gate REFUSED this plan; it was written with --force."
                .to_string(),
        ];
        for c in g.failed_checks() {
            front.push(format!("FAILED {}", c.line()));
        }
        for f in g.findings.iter().take(50) {
            front.push(format!("FAILED {}", f.line()));
        }
        front.extend(l);
        return front;
    }
    l
}

/// The header's lines on the arm: model, base, home, configuration,
/// program time, spindle.
fn cell_lines(e: &ExportOutput) -> Vec<String> {
    let c = &e.cell;
    let p = &e.params;
    let h = c.home_deg;
    let mut l = vec![format!(
        "robot: {}; home [{:.1}, {:.1}, {:.1}, {:.1}, {:.1}, {:.1}] deg",
        c.arm, h[0], h[1], h[2], h[3], h[4], h[5]
    )];
    if c.checked {
        match &c.failure {
            None => l.push(format!(
                "configuration: cfx {} along the whole program, no flip; |A5| >= {:.1} deg, elbow >= {:.1} deg, joint limits >= {:.1} deg away; ConfL \\On",
                c.cfx.unwrap_or(0), c.min_wrist_deg, c.min_elbow_deg, c.min_limit_margin_deg
            )),
            Some(f) => l.push(format!("configuration REFUSED at {}", f.line())),
        }
    } else {
        l.push("WARNING: reach and configuration NOT checked (robot.check = false): confdata [0, 0, 0, 0], ConfL \\Off".into());
    }
    l.push(format!(
        "predicted program time: {:.1} s (path {:.1} s, home/safe point/approach/lead-in/lead-out/retract{} {:.1} s; AccSet {}, {})",
        c.cycle_time_s,
        c.path_time_s,
        if p.spindle_signal.is_empty() { "" } else { "/spindle ramp" },
        c.frame_time_s,
        p.acc_pct,
        p.acc_ramp_pct
    ));
    if p.spindle_signal.is_empty() {
        l.push("WARNING: NO SPINDLE SIGNAL configured (params.export.spindle_signal): this program never switches the spindle; start it by hand before running".into());
    }
    l
}

impl Program {
    /// The program of a plan; refuses one the gate did not pass unless
    /// `force` (its header then starts with every failure). `date` goes
    /// into the header (the caller's clock, so tests can fix it).
    pub fn from_export(
        i: &ExportInput,
        e: &ExportOutput,
        date: &str,
        force: bool,
    ) -> Result<Program> {
        if !e.gate.passed && !force {
            return Err(Error::invalid(e.gate.describe(20)));
        }
        let path = i.path;
        let c = &e.cell;
        Ok(Program {
            header: header(i, e, date),
            params: e.params.clone(),
            wobj: path.t_robot_from_part,
            frame: c.frame.clone(),
            home_deg: c.home_deg,
            conf: c.checked.then(|| (c.target_conf.clone(), c.station_conf)),
            closed: path.closed,
            targets: path
                .tcp
                .iter()
                .zip(&path.orientation)
                .enumerate()
                .map(|(k, (t, q))| (*t, c.target_orientation(k, q)))
                .collect(),
            feed_mm_s: e.program_feed_mm_s.clone(),
            passes: pass_programs(i, e),
        })
    }
}

/// The smaller tools' passes as the program moves them: each target's
/// orientation with its roll, the feeds rounded down to 0.1 mm/s as the
/// path's are.
fn pass_programs(i: &ExportInput, e: &ExportOutput) -> Vec<PassProgram> {
    let feeds = &i.feed.pass_feed_mm_s;
    (i.path.passes.iter().zip(&e.pass_cells).zip(feeds))
        .map(|((ps, pc), f)| PassProgram {
            tool_name: ps.tool.name.clone(),
            radius_mm: ps.tool.radius_mm,
            tool_length_mm: ps.tool.length_mm,
            what: pass_words(ps),
            targets: (ps.tcp.iter().zip(&ps.orientation).enumerate())
                .map(|(k, (t, q))| {
                    let roll = pc.target_roll_deg.get(k).copied().unwrap_or(0.0);
                    (*t, crate::planner::program::frame::rolled(q, roll))
                })
                .collect(),
            feed_mm_s: f
                .iter()
                .map(|v| ((v * 10.0 + 1e-9).floor() / 10.0).max(0.1))
                .collect(),
            frame: pc.frame.clone(),
            conf: e
                .cell
                .checked
                .then(|| (pc.target_conf.clone(), pc.station_conf)),
        })
        .collect()
}

/// What a pass cuts, in words.
fn pass_words(ps: &crate::planner::stages::path::ToolPass) -> String {
    format!(
        "{} (radius {:.2} mm) over s = {:.1}..{:.1} mm, which the first tool cannot enter ({} targets; {:.2} mm left of {:.2} mm)",
        ps.tool.name,
        ps.tool.radius_mm,
        ps.span.from_s_mm,
        ps.span.to_s_mm,
        ps.tcp.len(),
        ps.residual_depth_mm(),
        ps.span.uncut_depth_mm
    )
}

/// The modules of a plan the gate passed (see [`Program::from_export`]).
pub fn render(i: &ExportInput, e: &ExportOutput, date: &str) -> Result<Vec<ModuleText>> {
    render_program(&Program::from_export(i, e, date, false)?)
}

/// The modules of a plan whether the gate passed or not (`deburr plan
/// --force`): a refused plan's header starts with every failure.
pub fn render_forced(i: &ExportInput, e: &ExportOutput, date: &str) -> Result<Vec<ModuleText>> {
    render_program(&Program::from_export(i, e, date, true)?)
}

/// Today's date (UTC) as `YYYY-MM-DD`, from the system clock.
pub fn today_utc() -> String {
    crate::planner::core::time::today_utc()
}
