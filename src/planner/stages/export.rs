//! The export stage: the gate that checks every target before anything is
//! written, the ABB RAPID program ([`rapid`]), `trajectory.csv` and
//! `report.json`. Writing is the caller's (CLI, app): each file goes to a
//! temporary name and is renamed ([`crate::planner::io::write_atomic`]), and
//! nothing is written when the gate refuses the plan.

pub mod rapid;

use crate::planner::core::error::{Error, Result};
use crate::planner::core::progress::{Progress, Stage};
use crate::planner::geometry::math::{kabsch, Iso3, Point3};
use crate::planner::model::params::{ExportParams, FeedParams};
use crate::planner::stages::deform::DeformOutput;
use crate::planner::stages::feed::FeedOutput;
use crate::planner::stages::heights::HeightOutput;
use crate::planner::stages::inputs::Inputs;
use crate::planner::stages::path::PathOutput;
use crate::planner::stages::segment::SegmentOutput;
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
}

impl Gate {
    /// The findings as lines for a terminal or a dialog (at most `limit`).
    pub fn describe(&self, limit: usize) -> String {
        let mut s = format!(
            "the export gate refused the plan: {} finding(s) over {} targets",
            self.findings.len(),
            self.targets
        );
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

/// Checks every target of the plan.
pub fn gate(input: &ExportInput, p: &ExportParams, fp: &FeedParams) -> Result<Gate> {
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
    Ok(Gate {
        passed: findings.is_empty(),
        targets: n,
        findings,
        max_admissible_excess_mm: max_excess,
        max_step_mm: max_step,
    })
}

/// What the export stage reads: every output a program is made from (the
/// sources and tolerances, the template, the method's deformation, the
/// path, the burr heights and the feed).
#[derive(Clone, Copy)]
pub struct ExportInput<'a> {
    pub inputs: &'a Inputs,
    pub segment: &'a SegmentOutput,
    pub deform: &'a DeformOutput,
    pub path: &'a PathOutput,
    pub heights: &'a HeightOutput,
    pub feed: &'a FeedOutput,
}

/// The export stage: checks the plan and fixes the program's feeds. The
/// feed parameters are passed for the gate's range check.
pub fn run(
    input: &ExportInput,
    p: &(ExportParams, FeedParams),
    progress: &Progress,
) -> Result<ExportOutput> {
    let (p, fp) = p;
    validate(p)?;
    let t0 = std::time::Instant::now();
    progress.report(Stage::Export, 0.0, "checking every target");
    let g = gate(input, p, fp)?;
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
    progress.report(Stage::Export, 1.0, "done");
    Ok(ExportOutput {
        gate: g,
        params: p.clone(),
        program_feed_mm_s,
        program_cycle_time_s,
        program_saving_pct,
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
            "Export gate: every target passed".to_string()
        } else {
            format!("Export gate: {} finding(s)", e.gate.findings.len())
        },
    ];
    v.extend(path.warnings.iter().chain(&h.warnings).cloned());
    v
}

/// `trajectory.csv`: one row per target, part frame, and the contact point
/// in the robot frame.
pub fn trajectory_csv(input: &ExportInput, e: &ExportOutput) -> String {
    let (f, path, h) = (input.feed, input.path, input.heights);
    let mut s = String::from(
        "s_mm,x,y,z,nx,ny,nz,tcp_x,tcp_y,tcp_z,qw,qx,qy,qz,burr_height_mm,feed_mm_s,program_feed_mm_s,robot_x,robot_y,robot_z\n",
    );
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
        "gate": e.gate,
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

fn pretty<T: Serialize>(v: &T) -> Result<String> {
    serde_json::to_string_pretty(v).map_err(|e| Error::invalid(format!("cannot write JSON: {e}")))
}

/// What [`write_outputs`] wrote into a folder.
#[derive(Debug, Clone)]
pub struct Written {
    /// Whether the gate passed (and the program was written).
    pub program: bool,
    /// File names written, in order.
    pub files: Vec<String>,
    /// Program files of an earlier run removed because the gate refused
    /// this plan (a folder never holds a program that does not match it).
    pub removed: Vec<String>,
}

/// Writes the plan's files into `dir` (each atomically): when the gate
/// passed, the RAPID module(s), `trajectory.csv` and `report.json` (and an
/// earlier `export_gate.json` is removed); when it refused, only
/// `export_gate.json` with its findings, and any `program*.mod` left from an
/// earlier run is removed. The CLI's `plan` and the app's export dialog
/// both write through this.
pub fn write_outputs(
    dir: &std::path::Path,
    i: &ExportInput,
    e: &ExportOutput,
    date: &str,
) -> Result<Written> {
    use crate::planner::io::write_atomic;
    std::fs::create_dir_all(dir).map_err(|err| Error::io(dir, err))?;
    let gate_json = dir.join("export_gate.json");
    if !e.gate.passed {
        let text = pretty(&e.gate)?;
        write_atomic(&gate_json, |w| w.write_all(text.as_bytes()))?;
        let mut removed = Vec::new();
        if let Ok(rd) = std::fs::read_dir(dir) {
            for f in rd.flatten() {
                let name = f.file_name().to_string_lossy().to_string();
                if name.starts_with("program") && name.ends_with(".mod") {
                    std::fs::remove_file(f.path()).map_err(|err| Error::io(f.path(), err))?;
                    removed.push(name);
                }
            }
        }
        removed.sort();
        return Ok(Written {
            program: false,
            files: vec!["export_gate.json".into()],
            removed,
        });
    }
    let modules = rapid::render(i, e, date)?;
    let mut files = Vec::new();
    for m in &modules {
        write_atomic(&dir.join(&m.file_name), |w| w.write_all(m.text.as_bytes()))?;
        files.push(m.file_name.clone());
    }
    let csv = trajectory_csv(i, e);
    write_atomic(&dir.join("trajectory.csv"), |w| w.write_all(csv.as_bytes()))?;
    let text = pretty(&report_json(i, e))?;
    write_atomic(&dir.join("report.json"), |w| w.write_all(text.as_bytes()))?;
    files.extend(["trajectory.csv".to_string(), "report.json".to_string()]);
    if gate_json.exists() {
        let _ = std::fs::remove_file(&gate_json);
    }
    Ok(Written {
        program: true,
        files,
        removed: Vec::new(),
    })
}

/// A unit quaternion as RAPID orders it: q1 = w, then x, y, z.
pub fn rapid_quat(q: &UnitQuaternion<f64>) -> [f64; 4] {
    [q.w, q.i, q.j, q.k]
}
