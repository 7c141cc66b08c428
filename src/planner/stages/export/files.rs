//! What a plan writes: its summary lines, `trajectory.csv`, `report.json`,
//! and the run folder's files (the RAPID modules, the CSV and the report,
//! each with the run id).

use crate::planner::core::error::Result;
use crate::planner::stages::export::checks::Verdict;
use crate::planner::stages::export::{rapid, ExportInput, ExportOutput};
use std::fmt::Write as _;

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
            "Path time {:.1} s at the adaptive feeds vs {:.1} s at {:.2} mm/s constant: {:.1} % less",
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
    for (k, r) in e.gate.remedies().into_iter().enumerate() {
        let how = if r.changes_job() {
            format!(" (deburr remedy JOB {} applies it)", k + 1)
        } else {
            String::new()
        };
        v.push(format!(
            "Remedy {} for {}: {}{how}",
            k + 1,
            r.check,
            r.words
        ));
    }
    if !e.gate.changed_limits.is_empty() {
        v.push(format!(
            "Check limits changed from their defaults: {}",
            e.gate.changed_limits.join("; ")
        ));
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

/// Every input file as the run read it: path, size, SHA-256, modification
/// time (report.json and run.json).
pub fn input_pins(inputs: &crate::planner::stages::inputs::Inputs) -> serde_json::Value {
    let files = std::iter::once(&inputs.cad_file).chain(&inputs.scan_files);
    serde_json::Value::Array(
        files
            .map(|f| {
                serde_json::json!({
                    "path": f.path,
                    "bytes": f.pin.bytes,
                    "sha256": f.pin.sha256,
                    "modified_utc": f.pin.modified_utc,
                })
            })
            .collect(),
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
            &cell.target_orientation(i, &path.orientation[i]),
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
        "inputs": input_pins(i.inputs),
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
        "passes": path.passes.iter().zip(&e.pass_cells).zip(&f.pass_feed_mm_s).map(|((ps, pc), fd)| serde_json::json!({
            "tool": ps.tool,
            "span": ps.span,
            "targets": ps.tcp.len(),
            "residual": ps.residual,
            "residual_depth_mm": ps.residual_depth_mm(),
            "feed_mm_s": fd.first(),
            "time_s": pc.time_s,
            "robot": pc,
            "contact": ps.contact.iter().map(|q| [q.x, q.y, q.z]).collect::<Vec<_>>(),
            "tcp": ps.tcp.iter().map(|q| [q.x, q.y, q.z]).collect::<Vec<_>>(),
        })).collect::<Vec<_>>(),
        "uncut_spans": path.uncut_spans(),
        "remedies": e.gate.remedies(),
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
        // Plain RFC 4180 (one header line, no comment): the run id and the
        // file's hash are in the manifest.
        let csv = trajectory_csv(i, e);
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
