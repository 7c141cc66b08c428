//! The export stage: the gate that checks every target before anything is
//! written, the ABB RAPID program ([`rapid`]), `trajectory.csv` and
//! `report.json`. Writing is the caller's (CLI, app): each file goes to a
//! temporary name and is renamed ([`crate::planner::io::write_atomic`]), and
//! nothing is written when the gate refuses the plan.

pub mod cell;
pub mod checks;
pub mod rapid;

use crate::planner::core::error::{Error, Result};
use crate::planner::core::progress::{Progress, Stage};
use crate::planner::geometry::math::{kabsch, Iso3, Point3};
use crate::planner::model::params::{CheckParams, ExportParams, FeedParams};
use crate::planner::model::robot::RobotCell;
use crate::planner::stages::deform::DeformOutput;
use crate::planner::stages::feed::FeedOutput;
use crate::planner::stages::heights::HeightOutput;
use crate::planner::stages::inputs::Inputs;
use crate::planner::stages::path::PathOutput;
use crate::planner::stages::rigid::RigidOutput;
use crate::planner::stages::segment::SegmentOutput;
pub use checks::{Check, Verdict};
use nalgebra::UnitQuaternion;
use serde::Serialize;
use std::fmt::Write as _;

/// One thing the gate found wrong.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Finding {
    /// Target index (0-based, path order) and its arc length, mm.
    pub index: usize,
    pub s_mm: f64,
    /// "finite", "quaternion", "step", "feed" or "admissible".
    pub check: String,
    pub message: String,
    /// Where, part frame, mm.
    pub at: [f64; 3],
}

/// The gate's verdict.
#[derive(Debug, Clone, Serialize)]
pub struct Gate {
    pub passed: bool,
    pub targets: usize,
    pub findings: Vec<Finding>,
    /// Largest excess of a contact point over its admissible set, mm.
    pub max_admissible_excess_mm: f64,
    pub max_step_mm: f64,
    /// The plan checks ([`checks`]); one failed refuses the plan.
    pub checks: Vec<Check>,
    /// Where the gate was told not to look (`check_admissible = false`).
    pub disabled: Vec<String>,
}

impl Gate {
    /// The checks that failed.
    pub fn failed_checks(&self) -> impl Iterator<Item = &Check> {
        self.checks.iter().filter(|c| c.failed())
    }

    /// The findings as lines for a terminal or a dialog (at most `limit`).
    pub fn describe(&self, limit: usize) -> String {
        let failed: Vec<&Check> = self.failed_checks().collect();
        let mut s = format!(
            "the export gate refused the plan: {} failed check(s), {} finding(s) over {} targets",
            failed.len(),
            self.findings.len(),
            self.targets
        );
        for c in &failed {
            let _ = write!(s, "\n  {}", c.line());
        }
        for f in self.findings.iter().take(limit) {
            let _ = write!(
                s,
                "\n  target {} (s = {:.1} mm, at {:.3} {:.3} {:.3}): {}: {}",
                f.index + 1,
                f.s_mm,
                f.at[0],
                f.at[1],
                f.at[2],
                f.check,
                f.message
            );
        }
        if self.findings.len() > limit {
            let _ = write!(s, "\n  ... and {} more", self.findings.len() - limit);
        }
        s
    }
}

/// The export stage's output: the checked plan, ready to render.
pub struct ExportOutput {
    pub gate: Gate,
    pub params: ExportParams,
    /// Feeds as the program states them (rounded down to 0.1 mm/s), and
    /// the cycle time they give.
    pub program_feed_mm_s: Vec<f64>,
    pub program_cycle_time_s: f64,
    /// The program's cycle time against constant feed, % saved (the
    /// program's feeds are the plan's rounded down to 0.1 mm/s).
    pub program_saving_pct: f64,
    /// The arm: the program's frame, each target's joints and `confdata`,
    /// the whole program's predicted time.
    pub cell: cell::CellOutput,
    pub seconds: f64,
}

/// A RAPID identifier: a letter, then letters, digits or `_`, at most 32.
pub fn check_identifier(what: &str, s: &str) -> Result<()> {
    let ok = !s.is_empty()
        && s.len() <= 32
        && s.chars().next().is_some_and(|c| c.is_ascii_alphabetic())
        && s.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
    if ok {
        Ok(())
    } else {
        Err(Error::invalid(format!(
            "export parameters: {what} `{s}` is not a RAPID identifier (a letter, then letters, digits or _, at most 32 characters)"
        )))
    }
}

pub fn validate(p: &ExportParams) -> Result<()> {
    check_identifier("module_name", &p.module_name)?;
    check_identifier("tool_name", &p.tool_name)?;
    check_identifier("work_object", &p.work_object)?;
    check_identifier("zone", &p.zone)?;
    if p.module_name.len() > 28 {
        return Err(Error::invalid(
            "export parameters: module_name must leave room for a part number (at most 28 characters)",
        ));
    }
    for (w, s) in [
        ("spindle_signal", &p.spindle_signal),
        ("pressure_signal", &p.pressure_signal),
    ] {
        if !s.is_empty() {
            check_identifier(w, s)?;
        }
    }
    let pos = [
        ("tool_length_mm", p.tool_length_mm),
        ("tool_mass_kg", p.tool_mass_kg),
        ("approach_speed_mm_s", p.approach_speed_mm_s),
        ("max_step_mm", p.max_step_mm),
    ];
    for (w, v) in pos {
        if !(v.is_finite() && v > 0.0) {
            return Err(Error::invalid(format!(
                "export parameters: {w} must be > 0"
            )));
        }
    }
    for (w, v) in [
        ("travel_speed_mm_s", p.travel_speed_mm_s),
        ("safe_height_mm", p.safe_height_mm),
        ("lead_clear_mm", p.lead_clear_mm),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(Error::invalid(format!(
                "export parameters: {w} must be > 0"
            )));
        }
    }
    for (w, v) in [("acc_pct", p.acc_pct), ("acc_ramp_pct", p.acc_ramp_pct)] {
        if !(v.is_finite() && (1.0..=100.0).contains(&v)) {
            return Err(Error::invalid(format!(
                "export parameters: {w} = {v} must be within 1..100 % (AccSet)"
            )));
        }
    }
    for (w, v) in [
        ("approach_mm", p.approach_mm),
        ("spindle_ramp_s", p.spindle_ramp_s),
        ("admissible_slack_mm", p.admissible_slack_mm),
    ] {
        if !(v.is_finite() && v >= 0.0) {
            return Err(Error::invalid(format!(
                "export parameters: {w} must be >= 0"
            )));
        }
    }
    if !p.pressure_value.is_finite() {
        return Err(Error::invalid(
            "export parameters: pressure_value must be finite",
        ));
    }
    if p.moves_per_routine < 10 || p.max_module_lines < 200 {
        return Err(Error::invalid(
            "export parameters: moves_per_routine >= 10 and max_module_lines >= 200",
        ));
    }
    Ok(())
}

/// The datum about which the method's displacements are bounded: TC-NICP
/// and the hybrid keep theirs; for the others, the rigid motion that best
/// fits the template nodes to where the method put them.
fn datum(i: &ExportInput) -> Result<Iso3> {
    let d = i.deform;
    let m = d
        .chosen()
        .ok_or_else(|| Error::invalid("export: no method result"))?;
    if m.deformation.datum != Iso3::identity() {
        return Ok(m.deformation.datum);
    }
    let nodes = &i.segment.part.template.nodes;
    let moved: Vec<Point3> = nodes
        .iter()
        .zip(&m.deformation.displacement)
        .map(|(x, v)| x + v)
        .collect();
    kabsch(nodes, &moved, None)
}

/// Checks every target of the plan, then the plan ([`checks`]).
pub fn gate(
    input: &ExportInput,
    p: &ExportParams,
    fp: &FeedParams,
    cp: &CheckParams,
) -> Result<Gate> {
    let (f, path) = (input.feed, input.path);
    let spec = &input.inputs.tolerances;
    let n = path.tcp.len();
    let mut findings = Vec::new();
    let mut push = |i: usize, check: &str, message: String, at: &Point3| {
        findings.push(Finding {
            index: i,
            s_mm: path.s_mm.get(i).copied().unwrap_or(0.0),
            check: check.into(),
            message,
            at: [at.x, at.y, at.z],
        })
    };
    let table_max = fp.table_mm_mm_s.iter().map(|e| e[1]).fold(0.0, f64::max) * fp.safety_factor;
    let hi = fp.max_feed_mm_s.min(table_max) + 1e-9;
    let lo = fp.min_feed_mm_s - 1e-9;
    let datum = datum(input)?;
    let (mut max_excess, mut max_step) = (0.0f64, 0.0f64);
    for i in 0..n {
        let (c, t, q) = (&path.contact[i], &path.tcp[i], &path.orientation[i]);
        let fin = c.iter().chain(t.iter()).all(|v| v.is_finite())
            && q.coords.iter().all(|v| v.is_finite())
            && f.feed_mm_s[i].is_finite();
        if !fin {
            push(
                i,
                "finite",
                "a coordinate, quaternion or feed is not finite".into(),
                c,
            );
            continue;
        }
        let qn = q.coords.norm();
        if (qn - 1.0).abs() > 1e-6 {
            push(
                i,
                "quaternion",
                format!("orientation is not a unit quaternion (norm {qn:.9})"),
                c,
            );
        }
        let next = if path.closed {
            Some((i + 1) % n)
        } else {
            (i + 1 < n).then_some(i + 1)
        };
        if let Some(j) = next {
            let step = (path.tcp[j] - t).norm();
            max_step = max_step.max(step);
            if step > p.max_step_mm {
                push(
                    i,
                    "step",
                    format!(
                        "the tool jumps {step:.3} mm to the next target (limit {} mm)",
                        p.max_step_mm
                    ),
                    c,
                );
            }
        }
        let v = f.feed_mm_s[i];
        if v < lo || v > hi {
            push(
                i,
                "feed",
                format!(
                    "feed {v:.3} mm/s is outside the table's range [{:.3}, {:.3}] mm/s",
                    fp.min_feed_mm_s, hi
                ),
                c,
            );
        }
        if p.check_admissible {
            let x = &path.nominal[i];
            let d = datum.inverse_transform_point(&(x + path.displacement[i])) - x;
            let e = spec.admissible(x).excess(&d);
            max_excess = max_excess.max(e);
            if e > p.admissible_slack_mm {
                push(
                    i,
                    "admissible",
                    format!(
                        "the contact point moved {:.3} mm from its nominal point, {e:.3} mm beyond what the tolerances allow",
                        d.norm()
                    ),
                    c,
                );
            }
        }
    }
    let checks = checks::evaluate(input, p, cp)?;
    let mut disabled = Vec::new();
    if !p.check_admissible {
        disabled.push("admissible (check_admissible = false): contact points are not checked against the tolerances".into());
    }
    Ok(Gate {
        passed: findings.is_empty() && !checks.iter().any(|c| c.failed()),
        targets: n,
        findings,
        max_admissible_excess_mm: max_excess,
        max_step_mm: max_step,
        checks,
        disabled,
    })
}

/// What the export stage reads: every output a program is made from (the
/// sources and tolerances, the template, the method's deformation, the
/// path, the burr heights and the feed).
#[derive(Clone, Copy)]
pub struct ExportInput<'a> {
    pub inputs: &'a Inputs,
    pub rigid: &'a RigidOutput,
    pub segment: &'a SegmentOutput,
    pub deform: &'a DeformOutput,
    pub path: &'a PathOutput,
    pub heights: &'a HeightOutput,
    pub feed: &'a FeedOutput,
}

/// What the export stage reads of the job's parameters: its own, the
/// feed's (for the gate's range check) and the checks' thresholds.
#[derive(Debug, Clone, Serialize)]
pub struct ExportStageParams {
    pub export: ExportParams,
    pub feed: FeedParams,
    pub checks: CheckParams,
    pub robot: RobotCell,
}

/// The export stage: checks the plan and fixes the program's feeds.
pub fn run(
    input: &ExportInput,
    sp: &ExportStageParams,
    progress: &Progress,
) -> Result<ExportOutput> {
    let (p, fp) = (&sp.export, &sp.feed);
    validate(p)?;
    sp.checks.validate().map_err(Error::invalid)?;
    sp.robot.validate().map_err(Error::invalid)?;
    let t0 = std::time::Instant::now();
    progress.report(Stage::Export, 0.0, "checking every target and the plan");
    let mut g = gate(input, p, fp, &sp.checks)?;
    let f = input.feed;
    let program_feed_mm_s: Vec<f64> = f
        .feed_mm_s
        .iter()
        .map(|v| ((v * 10.0 + 1e-9).floor() / 10.0).max(0.1))
        .collect();
    let path = input.path;
    let ds = path.segment_lengths();
    let program_cycle_time_s =
        crate::planner::stages::feed::cycle_time(&program_feed_mm_s, &ds, path.closed);
    // The program's saving against the constant feed (its feeds are the
    // plan's rounded down).
    let tc = f.summary.constant_cycle_time_s;
    let program_saving_pct = if tc > 0.0 {
        100.0 * (tc - program_cycle_time_s) / tc
    } else {
        0.0
    };
    progress.report(Stage::Export, 0.6, "the arm: reach and configuration");
    let c = cell::run(input, p, fp, &sp.robot, &program_feed_mm_s)?;
    match cell::check(&c, &sp.robot) {
        Some(ch) => {
            g.passed &= !ch.failed();
            g.checks.push(ch);
        }
        None => g.disabled.push(format!(
            "robot (robot.check = false): reach, joint limits, singularities and configuration of the {} are not checked; the program moves with ConfL \\Off and confdata [0, 0, 0, 0]",
            c.arm
        )),
    }
    progress.report(Stage::Export, 1.0, "done");
    Ok(ExportOutput {
        gate: g,
        params: p.clone(),
        program_feed_mm_s,
        program_cycle_time_s,
        program_saving_pct,
        cell: c,
        seconds: t0.elapsed().as_secs_f64(),
    })
}

/// The plan in a few lines (terminal, app panel): targets, burr height,
/// the program's cycle time against constant feed, the gate, warnings.
pub fn summary_lines(i: &ExportInput, e: &ExportOutput) -> Vec<String> {
    let (f, h, path) = (i.feed, i.heights, i.path);
    let s = &f.summary;
    let mut v = vec![
        format!(
            "Path: {} targets along {:.1} mm; burr height max {:.2} mm, mean {:.2} mm",
            e.gate.targets, path.length_mm, h.max_height_mm, h.mean_height_mm
        ),
        format!(
            "Cycle time {:.1} s adaptive vs {:.1} s at {:.2} mm/s constant: {:.1} % less",
            e.program_cycle_time_s,
            s.constant_cycle_time_s,
            s.constant_feed_mm_s,
            e.program_saving_pct
        ),
        if e.gate.passed {
            format!(
                "Export gate: every target and all {} plan checks passed",
                e.gate.checks.len()
            )
        } else {
            format!(
                "Export gate REFUSED the plan: {} failed check(s), {} finding(s)",
                e.gate.failed_checks().count(),
                e.gate.findings.len()
            )
        },
    ];
    for c in e.gate.checks.iter().filter(|c| c.verdict != Verdict::Pass) {
        v.push(c.line());
    }
    if path.params.wall_refine_max_mm > 0.0 {
        v.push(wall_line(&path.wall));
    }
    for u in &path.unreachable {
        v.push(format!(
            "Tool cannot reach s = {:.1}..{:.1} mm ({:.1} mm of contour, {:.1} mm wide, up to {:.2} mm of flash and wall left)",
            u.from_s_mm, u.to_s_mm, u.length_mm, u.width_mm, u.uncut_depth_mm
        ));
    }
    v.extend(path.warnings.iter().chain(&h.warnings).cloned());
    v
}

/// What the contact contour's refinement on the scanned wall did, in words.
pub fn wall_line(w: &crate::planner::algorithms::wall::WallRefinement) -> String {
    format!(
        "Contact contour refined on the scanned wall: {} of {} points see the wall beside the flash; {} moved out to it, by {:.3} mm (median), {:.3} mm at most ({} held at the bound)",
        w.measured, w.of, w.moved, w.median_mm, w.max_abs_mm, w.bounded
    )
}

/// `trajectory.csv`: one row per target, part frame, and the contact point
/// in the robot frame.
pub fn trajectory_csv(input: &ExportInput, e: &ExportOutput) -> String {
    let (f, path, h) = (input.feed, input.path, input.heights);
    let mut s = String::from(
        "s_mm,x,y,z,nx,ny,nz,tcp_x,tcp_y,tcp_z,qw,qx,qy,qz,burr_height_mm,feed_mm_s,program_feed_mm_s,robot_x,robot_y,robot_z,a1_deg,a2_deg,a3_deg,a4_deg,a5_deg,a6_deg,cf1,cf4,cf6,cfx\n",
    );
    let cell = &e.cell;
    for i in 0..path.tcp.len() {
        let (c, n, t, q) = (
            &path.contact[i],
            &path.normal[i],
            &path.tcp[i],
            &path.orientation[i],
        );
        let r = path.contact_robot(i);
        let _ = writeln!(
            s,
            "{:.4},{:.4},{:.4},{:.4},{:.6},{:.6},{:.6},{:.4},{:.4},{:.4},{:.8},{:.8},{:.8},{:.8},{:.3},{:.4},{:.1},{:.4},{:.4},{:.4}",
            path.s_mm[i], c.x, c.y, c.z, n.x, n.y, n.z, t.x, t.y, t.z, q.w, q.i, q.j, q.k,
            h.height_mm[i], f.feed_mm_s[i], e.program_feed_mm_s[i], r.x, r.y, r.z
        );
        // The joints (empty when the arm was not checked or refused the plan).
        s.pop();
        match cell.target_joints.get(i) {
            Some(j) => {
                for a in j {
                    let _ = write!(s, ",{:.4}", a.to_degrees());
                }
            }
            None => s.push_str(",,,,,,"),
        }
        let cf = cell.target_conf[i];
        let _ = writeln!(s, ",{},{},{},{}", cf[0], cf[1], cf[2], cf[3]);
    }
    s
}

/// `report.json`: the plan's summary.
pub fn report_json(i: &ExportInput, e: &ExportOutput) -> serde_json::Value {
    let (f, h, path, d) = (i.feed, i.heights, i.path, i.deform);
    let fit = d.chosen().map(|m| &m.fit);
    serde_json::json!({
        "method": format!("{:?}", path.method).to_lowercase(),
        "closed": path.closed,
        "targets": path.tcp.len(),
        "contour_length_mm": path.length_mm,
        "other_section_loops": path.others,
        "smoothing": path.smoothing,
        "sources": {
            "cad": i.inputs.cad_file.path,
            "scans": i.inputs.scan_files.iter().map(|f| &f.path).collect::<Vec<_>>(),
        },
        "tool": path.params,
        "heights_params": h.params,
        "feed_params": f.params,
        "burr": {
            "points": h.burr_points,
            "cell_mm": h.grid.cell_mm,
            "max_height_mm": h.max_height_mm,
            "mean_height_mm": h.mean_height_mm,
        },
        "feed": f.summary,
        "program_cycle_time_s": e.program_cycle_time_s,
        "robot": e.cell,
        "passed": e.gate.passed,
        "gate": e.gate,
        "unreachable_spans": path.unreachable,
        "wall_refinement": path.wall,
        "wall_limited_heights": h.wall_limited.iter().filter(|w| **w).count(),
        "fit": fit,
        "warnings": path.warnings.iter().chain(&h.warnings).collect::<Vec<_>>(),
        "T_robot_from_part": crate::planner::geometry::math::iso_to_rows(&path.t_robot_from_part),
        "stage_seconds": {
            "path": path.seconds,
            "heights": h.seconds,
            "feed": f.summary.seconds,
            "export": e.seconds,
        },
    })
}

/// What [`write_outputs`] wrote into a folder.
#[derive(Debug, Clone)]
pub struct Written {
    /// Whether the program was written (the gate passed, or `force`).
    pub program: bool,
    /// Whether it was written although the gate refused the plan.
    pub forced: bool,
    /// File names written, in order.
    pub files: Vec<String>,
}

/// `text` with `! run: ID` after its `MODULE` line.
fn with_run_id(text: &str, run_id: &str) -> String {
    let mut out = String::with_capacity(text.len() + 64);
    let mut done = false;
    for l in text.split_inclusive('\n') {
        out.push_str(l);
        if !done && l.starts_with("MODULE ") {
            out.push_str(&format!("  ! run: {run_id}\n"));
            done = true;
        }
    }
    out
}

/// Writes the plan's files into the run folder (swapped in by its
/// [`RunFolder::commit`](crate::planner::io::RunFolder::commit)): when the
/// gate passed (or `force`), the RAPID module(s), `trajectory.csv` and
/// `report.json`; when it refused, only `report.json` with every reason.
/// Every file carries the run id. The CLI's `plan` and the app's export
/// dialog both write through this.
pub fn write_outputs(
    folder: &mut crate::planner::io::RunFolder,
    i: &ExportInput,
    e: &ExportOutput,
    date: &str,
    force: bool,
) -> Result<Written> {
    let mut report = report_json(i, e);
    report["forced"] = (force && !e.gate.passed).into();
    let write_program = e.gate.passed || force;
    let mut files = Vec::new();
    if write_program {
        let id = folder.run_id().to_string();
        let modules = if e.gate.passed {
            rapid::render(i, e, date)?
        } else {
            rapid::render_forced(i, e, date)?
        };
        for m in modules {
            folder.write(&m.file_name, with_run_id(&m.text, &id).as_bytes())?;
            files.push(m.file_name.clone());
        }
        let csv = trajectory_csv(i, e) + &format!("# run {id}\n");
        folder.write("trajectory.csv", csv.as_bytes())?;
        files.push("trajectory.csv".to_string());
    }
    folder.write_json("report.json", &report)?;
    files.push("report.json".to_string());
    Ok(Written {
        program: write_program,
        forced: write_program && !e.gate.passed,
        files,
    })
}

/// A unit quaternion as RAPID orders it: q1 = w, then x, y, z.
pub fn rapid_quat(q: &UnitQuaternion<f64>) -> [f64; 4] {
    [q.w, q.i, q.j, q.k]
}
