//! `deburr plan`: the whole pipeline on a job, every stage's files in the output folder.

use super::common::*;
use crate::planner::core::progress::Stage;
use crate::planner::io;
use crate::planner::model::job::Job;
use crate::planner::pipeline::{Pipeline, StageStatus};
use anyhow::{Context, Result};
use std::path::Path;

/// Runs the pipeline; returns whether every stage completed.
pub fn plan(job_path: &Path, out: &Path) -> Result<bool> {
    let job = Job::load(job_path)?;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let mut pipeline = Pipeline::new();
    let (bar, progress) = bar_progress();
    let report = pipeline.run(&job, Stage::Export, &progress);
    bar.finish_and_clear();
    let mut complete = true;
    for (stage, st) in &report {
        let line = match st {
            StageStatus::Ran { seconds } => format!("done ({seconds:.2} s)"),
            StageStatus::Cached => "cached".into(),
            StageStatus::Failed { message } => {
                complete = false;
                format!("FAILED: {message}")
            }
            StageStatus::Skipped => "skipped".into(),
        };
        println!("{:>8}  {line}", stage.name());
    }
    if let Some(inputs) = pipeline.inputs() {
        let n = inputs.burr_plane.normal;
        let summary = serde_json::json!({
            "cad": inputs.cad_file,
            "scans": inputs.scan_files,
            "scan_points": inputs.scan.len(),
            "burr_plane_normal_robot": [n.x, n.y, n.z],
            "burr_plane_offset_mm": inputs.burr_plane.offset,
            "burr_plane_pick_rms_mm": inputs.burr_plane_rms_mm,
        });
        let text = serde_json::to_string_pretty(&summary)?;
        io::write_atomic(&out.join("inputs.json"), |w| w.write_all(text.as_bytes()))?;
    }
    if let Some(prep) = pipeline.prep() {
        let v = serde_json::json!({
            "scan_points_in_voxel_kept": prep.scan.counts,
            "cad_reference_points": prep.cad.cloud.len(),
            "degenerate_normals": prep.scan.frames.degenerate,
            "views": prep.views,
        });
        let text = serde_json::to_string_pretty(&v)?;
        io::write_atomic(&out.join("prep.json"), |w| w.write_all(text.as_bytes()))?;
    }
    if let Some(rigid) = pipeline.rigid() {
        let last = rigid.result();
        let v = serde_json::json!({
            "T_robot_from_part": crate::planner::geometry::math::iso_to_rows(&rigid.t_robot_from_part),
            "fitness": last.map(|r| r.fitness),
            "inlier_rmse_mm": last.map(|r| r.inlier_rmse_mm),
            "converged": last.map(|r| r.converged),
            "iterations": last.map(|r| r.iterations),
            "global": rigid.global.as_ref().map(|g| serde_json::json!({
                "correspondences": g.correspondences,
                "inliers": g.inliers,
                "iterations": g.iterations,
                "fitness": g.fitness,
            })),
            "history": last.map(|r| &r.history),
            "timings_s": rigid.timings,
        });
        let text = serde_json::to_string_pretty(&v)?;
        io::write_atomic(&out.join("rigid.json"), |w| w.write_all(text.as_bytes()))?;
        if let Some(r) = last {
            println!(
                "located the part: fitness {:.3}, inlier RMSE {:.3} mm, {} iterations",
                r.fitness, r.inlier_rmse_mm, r.iterations
            );
        }
    }
    if let Some(seg) = pipeline.segment() {
        write_segment(out, seg)?;
    }
    if let (Some(seg), Some(d)) = (pipeline.segment(), pipeline.deform()) {
        write_deform(out, seg, d)?;
        if let Some(v) = &d.variants {
            let text = serde_json::to_string_pretty(v)?;
            io::write_atomic(&out.join("variants.json"), |w| w.write_all(text.as_bytes()))?;
        }
    }
    if let Some(plan) = pipeline.plan() {
        if !write_export(out, &plan)? {
            complete = false;
        }
    }
    let rep: Vec<_> = report
        .iter()
        .map(|(s, st)| serde_json::json!({"stage": s.name(), "result": st}))
        .collect();
    let text = serde_json::to_string_pretty(&rep)?;
    io::write_atomic(&out.join("plan_report.json"), |w| {
        w.write_all(text.as_bytes())
    })?;
    println!("wrote {}", out.display());
    Ok(complete)
}

/// Writes the program, trajectory.csv and report.json when the gate
/// passed; else prints its findings, writes export_gate.json and removes a
/// program left from an earlier run (so DIR never holds a program that does
/// not match this plan). Returns whether the program was written.
fn write_export(out: &Path, plan: &crate::planner::pipeline::Plan) -> Result<bool> {
    use crate::planner::stages::export::rapid;
    let e = &plan.export;
    if !e.gate.passed {
        eprintln!("{}", e.gate.describe(20));
    }
    let w = plan.write_outputs(out, &rapid::today_utc())?;
    if !w.removed.is_empty() {
        eprintln!("removed the earlier run's {}", w.removed.join(", "));
    }
    if !w.program {
        println!(
            "no program written: see {}",
            out.join("export_gate.json").display()
        );
        return Ok(false);
    }
    for l in plan.summary_lines() {
        println!("{l}");
    }
    println!("wrote {}", w.files.join(", "));
    Ok(true)
}

/// `burr_points.ply` (robot frame), `burr_score.csv` (every band point)
/// and `segment.json`.
fn write_segment(out: &Path, seg: &crate::planner::stages::segment::SegmentOutput) -> Result<()> {
    let ps = &seg.part;
    let t = ps.t_part_from_robot.inverse();
    let mut burr = ps.scan.select(&seg.burr_indices);
    burr.transform(&t);
    burr.normals = None;
    io::write_cloud_ply(&out.join("burr_points.ply"), &burr)?;
    let f = &seg.features;
    io::write_atomic(&out.join("burr_score.csv"), |w| {
        writeln!(w, "index,x_mm,y_mm,z_mm,f_dist_mm,f_normal,B,burr")?;
        for (k, &i) in f.band.iter().enumerate() {
            let p = t * ps.scan.points[i as usize];
            let fd = if f.matched[k] {
                format!("{:.4}", f.f_dist[k])
            } else {
                String::new()
            };
            writeln!(
                w,
                "{i},{:.4},{:.4},{:.4},{fd},{:.5},{:.5},{}",
                p.x,
                p.y,
                p.z,
                f.f_normal[k],
                seg.score[k],
                u8::from(seg.burr[k])
            )?;
        }
        Ok(())
    })?;
    let pl = ps.plane_robot();
    let v = serde_json::json!({
        "burr_points": seg.burr_indices.len(),
        "band_points": f.band.len(),
        "normal_feature": if f.oriented { "oriented: 1 - n_p·n_q" } else { "unoriented: 1 - |n_p·n_q|" },
        "burr_plane_normal_robot": [pl.normal.x, pl.normal.y, pl.normal.z],
        "burr_plane_offset_mm": pl.offset,
        "burr_plane_rms_mm": ps.plane.rms_mm,
        "rounds": seg.rounds,
        "warnings": seg.warnings,
        "seconds": seg.seconds,
    });
    let text = serde_json::to_string_pretty(&v)?;
    io::write_atomic(&out.join("segment.json"), |w| w.write_all(text.as_bytes()))?;
    for w in &seg.warnings {
        println!("segment: {w}");
    }
    println!(
        "burr: {} of {} band points",
        seg.burr_indices.len(),
        f.band.len()
    );
    Ok(())
}

/// `displacement.csv` (the job's method, part frame) and `deform.json`
/// (every method's report and fit).
fn write_deform(
    out: &Path,
    seg: &crate::planner::stages::segment::SegmentOutput,
    d: &crate::planner::stages::deform::DeformOutput,
) -> Result<()> {
    let ps = &seg.part;
    if let Some(m) = d.chosen() {
        let def = &m.deformation;
        io::write_atomic(&out.join("displacement.csv"), |w| {
            writeln!(w, "x_mm,y_mm,z_mm,vx_mm,vy_mm,vz_mm,projected")?;
            for (i, x) in ps.template.nodes.iter().enumerate() {
                let v = def.displacement[i];
                writeln!(
                    w,
                    "{:.4},{:.4},{:.4},{:.5},{:.5},{:.5},{}",
                    x.x,
                    x.y,
                    x.z,
                    v.x,
                    v.y,
                    v.z,
                    u8::from(def.at_bound[i])
                )?;
            }
            Ok(())
        })?;
    }
    let methods: Vec<_> = d
        .methods
        .iter()
        .map(|m| {
            serde_json::json!({
                "fit": m.fit,
                "report": m.deformation.report,
                "history": m.deformation.history,
            })
        })
        .collect();
    let v = serde_json::json!({
        "frame": "displacement.csv: template nodes and displacements in the part (CAD) frame, mm",
        "selected": d.chosen().map(|m| m.fit.method.clone()),
        "methods": methods,
        "warnings": d.warnings,
    });
    let text = serde_json::to_string_pretty(&v)?;
    io::write_atomic(&out.join("deform.json"), |w| w.write_all(text.as_bytes()))?;
    for w in &d.warnings {
        println!("deform: {w}");
    }
    for m in &d.methods {
        let r = &m.deformation.report;
        println!(
            "{:>7}: point-cloud RMSE {:.3} mm, |v| max {:.2} mm mean {:.2} mm, {} nodes at their bound, {} iterations, {:.2} s",
            m.fit.method,
            m.fit.pointcloud_rmse_mm,
            r.max_displacement_mm,
            r.mean_displacement_mm,
            r.projected_nodes,
            r.iterations,
            r.seconds
        );
        if let Some(vp) = &r.view_placement {
            println!("{:>7}: {}", m.fit.method, vp.summary());
        }
    }
    Ok(())
}
