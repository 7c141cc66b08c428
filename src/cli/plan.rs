//! `deburr plan`: the whole pipeline on a job, every stage's files in the output folder.

use super::common::*;
use crate::planner::core::progress::Stage;
use crate::planner::io;
use crate::planner::model::job::Job;
use crate::planner::pipeline::{check_params, Pipeline, StageStatus};
use anyhow::Result;
use std::path::Path;

/// How a plan ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlanOutcome {
    /// Every stage ran and the gate passed: the program was written.
    Written,
    /// The gate refused the plan and `--force` wrote it anyway.
    Forced,
    /// The gate refused the plan: report.json says why, no program.
    Refused,
    /// A stage failed: what ran is written, no program.
    Failed,
}

/// Runs the pipeline and writes the run's whole output set into `out` as
/// one ([`io::RunFolder`]). Ctrl-C cancels the run and leaves the folder as
/// it was.
pub fn plan(job_path: &Path, out: &Path, force: bool) -> Result<PlanOutcome> {
    let job = Job::load(job_path)?;
    // A job still being set up: say so before any work.
    if job.burr_plane_points.len() < 3 {
        anyhow::bail!(
            "{}: burr_plane_points has {} point(s); planning needs at least 3 on the parting line: Ctrl-click them on the scan in the app (deburr --job {})",
            job_path.display(),
            job.burr_plane_points.len(),
            job_path.display()
        );
    }
    // Before any work: a parameter out of range, picks that leave the
    // plane's tilt open and a bad output folder are named at once.
    if let Err((stage, m)) = check_params(&job) {
        anyhow::bail!("{}: {m} (stage {})", job_path.display(), stage.name());
    }
    if let Some(m) = picks_problem(&job) {
        anyhow::bail!("{}: burr_plane_points: {m}", job_path.display());
    }
    // One run at a time into a folder: locked before any work, for the run.
    io::check_output_folder(out)?;
    let _lock = io::lock_output_folder(out)?;
    let mut pipeline = Pipeline::new();
    let (bar, progress) = bar_progress();
    let stop = progress.clone();
    // A second Ctrl-C ends the process at once (the next run removes what
    // it leaves); the first cancels the run.
    let _ = ctrlc::set_handler(move || {
        if stop.is_cancelled() {
            std::process::exit(130);
        }
        stop.cancel();
    });
    let report = pipeline.run(&job, Stage::Export, &progress);
    bar.finish_and_clear();
    progress.check().map_err(|e| folder_error(e.into(), out))?;
    let run_id = io::run_id(&format!("{}", job_path.display()));
    let mut folder = io::RunFolder::begin(out, &run_id, &progress)?;
    let mut complete = true;
    for (stage, st) in &report {
        let line = match st {
            StageStatus::Ran { seconds } => format!("done ({seconds:.2} s)"),
            StageStatus::Cached => "cached".into(),
            StageStatus::Failed { message } => {
                complete = false;
                format!("FAILED: {message}")
            }
            StageStatus::Waiting { message } => {
                complete = false;
                format!("WAITING: {message}")
            }
            StageStatus::Skipped => "skipped".into(),
        };
        println!("{:>8}  {line}", stage.name());
    }
    write_stage_files(&mut folder, &pipeline).map_err(|e| folder_error(e, out))?;
    let mut outcome = if complete {
        PlanOutcome::Written
    } else {
        PlanOutcome::Failed
    };
    if let Some(plan) = pipeline.plan() {
        outcome = write_export(&mut folder, &plan, force).map_err(|e| folder_error(e, out))?;
    }
    let rep: Vec<_> = report
        .iter()
        .map(|(s, st)| serde_json::json!({"stage": s.name(), "result": st}))
        .collect();
    folder.write_json("plan_report.json", &serde_json::json!({ "stages": rep }))?;
    let passed = outcome == PlanOutcome::Written;
    // The inputs as they were read, or the run is refused: a program is
    // made from one known version of its inputs.
    let inputs = match pipeline.inputs() {
        Some(i) => {
            i.check_unchanged()?;
            crate::planner::stages::export::files::input_pins(i)
        }
        None => serde_json::Value::Null,
    };
    folder
        .commit(serde_json::json!({
            "job": job_path.display().to_string(),
            "inputs": inputs,
            "passed": passed,
            "forced": outcome == PlanOutcome::Forced,
            "outcome": format!("{outcome:?}").to_lowercase(),
        }))
        .map_err(|e| folder_error(e.into(), out))?;
    println!("wrote {} (run {run_id})", out.display());
    Ok(outcome)
}

/// An error writing the run's files, said of the output folder (not of the
/// hidden staging folder the files go to first): a full disk names `out`.
/// A cancelled run (Ctrl-C, at any moment) says one thing.
fn folder_error(e: anyhow::Error, out: &Path) -> anyhow::Error {
    let cancelled = e.chain().any(|c| {
        matches!(
            c.downcast_ref::<crate::planner::core::error::Error>(),
            Some(crate::planner::core::error::Error::Cancelled)
        )
    });
    if cancelled {
        return e.context(format!(
            "interrupted: the output folder {} is unchanged",
            out.display()
        ));
    }
    let text = format!("{e:#}");
    if text.contains(".deburr-stage-") {
        let why = e
            .chain()
            .find_map(
                |c| match c.downcast_ref::<crate::planner::core::error::Error>() {
                    Some(crate::planner::core::error::Error::Io { err, .. }) => {
                        Some(err.to_string())
                    }
                    _ => c.downcast_ref::<std::io::Error>().map(|io| io.to_string()),
                },
            )
            .unwrap_or(text);
        anyhow::anyhow!(
            "writing the run into output folder {}: {why}; the folder is unchanged",
            out.display()
        )
    } else {
        e
    }
}

/// Every stage's own files: inputs, prep, rigid, segment, deform.
fn write_stage_files(folder: &mut io::RunFolder, pipeline: &Pipeline) -> Result<()> {
    if let Some(inputs) = pipeline.inputs() {
        let n = inputs
            .burr_plane
            .as_ref()
            .map(|p| [p.normal.x, p.normal.y, p.normal.z]);
        let summary = serde_json::json!({
            "cad": inputs.cad_file,
            "scans": inputs.scan_files,
            "scan_points": inputs.scan.len(),
            "burr_plane_normal_robot": n,
            "burr_plane_offset_mm": inputs.burr_plane.as_ref().map(|p| p.offset),
            "burr_plane_pick_rms_mm": inputs.burr_plane_rms_mm,
        });
        folder.write_json("inputs.json", &summary)?;
    }
    if let Some(i) = pipeline.inputs() {
        for f in std::iter::once(&i.cad_file).chain(&i.scan_files) {
            for n in &f.notes {
                println!("{}: {n}", f.path);
            }
        }
    }
    if let Some(prep) = pipeline.prep() {
        let v = serde_json::json!({
            "scan_points_in_voxel_kept": prep.scan.counts,
            "cad_reference_points": prep.cad.cloud.len(),
            "degenerate_normals": prep.scan.frames.degenerate,
            "views": prep.views,
            "sampling": prep.sampling,
            "voxel_mm": prep.voxel_mm,
        });
        folder.write_json("prep.json", &v)?;
        if let Some(s) = prep.sampling {
            println!(
                "scan sampling: {:.2} mm point spacing, {:.2} mm scatter; voxel {:.2} mm{}",
                s.spacing_mm,
                s.noise_mm,
                prep.voxel_mm,
                if prep.voxel_mm == s.spacing_mm {
                    " (the scan's spacing: the rigid stage's lengths scaled to it; prep.auto_scale = false keeps the job's)"
                } else {
                    ""
                }
            );
        }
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
        folder.write_json("rigid.json", &v)?;
        if let Some(r) = last {
            println!(
                "located the part: fitness {:.3}, inlier RMSE {:.3} mm, {} iterations",
                r.fitness, r.inlier_rmse_mm, r.iterations
            );
        }
    }
    if let Some(seg) = pipeline.segment() {
        write_segment(folder, seg)?;
    }
    if let (Some(seg), Some(d)) = (pipeline.segment(), pipeline.deform()) {
        write_deform(folder, seg, d)?;
        if let Some(v) = &d.variants {
            folder.write_json("variants.json", &serde_json::to_value(v)?)?;
        }
    }
    Ok(())
}

/// The program, trajectory.csv and report.json when the gate passed (or
/// `force`); else only report.json, with every reason printed.
fn write_export(
    folder: &mut io::RunFolder,
    plan: &crate::planner::pipeline::Plan,
    force: bool,
) -> Result<PlanOutcome> {
    use crate::planner::stages::export::rapid;
    let e = &plan.export;
    for l in plan.summary_lines() {
        println!("{l}");
    }
    if !e.gate.passed {
        eprintln!("{}", e.gate.describe(20));
    }
    let w = plan.write_outputs(folder, &rapid::today_utc(), force)?;
    if !w.program {
        eprintln!(
            "no program written: the reasons are in {} (deburr plan --force writes the program anyway, the failures as comments at its top)",
            folder.dir().join("report.json").display()
        );
        return Ok(PlanOutcome::Refused);
    }
    println!("wrote {}", w.files.join(", "));
    if w.forced {
        eprintln!("FORCED: the program was written although the gate refused the plan");
        return Ok(PlanOutcome::Forced);
    }
    Ok(PlanOutcome::Written)
}

/// `burr_points.ply` (robot frame), `burr_score.csv` (every band point)
/// and `segment.json`.
fn write_segment(
    folder: &mut io::RunFolder,
    seg: &crate::planner::stages::segment::SegmentOutput,
) -> Result<()> {
    let ps = &seg.part;
    let t = ps.t_part_from_robot.inverse();
    let mut burr = ps.scan.select(&seg.burr_indices);
    burr.transform(&t);
    burr.normals = None;
    let note = format!("run {}", folder.run_id());
    io::write_cloud_ply_noted(&folder.path("burr_points.ply")?, &burr, &note)?;
    let f = &seg.features;
    io::write_atomic(&folder.path("burr_score.csv")?, |w| {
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
    // The plane the later stages use: refined on the flash's flat faces
    // (the fit to the picks and the scan is `fitted_*`).
    let fitted = ps.plane_robot();
    let pl = seg.plane.transformed(&ps.t_part_from_robot.inverse());
    let v = serde_json::json!({
        "burr_points": seg.burr_indices.len(),
        "band_points": f.band.len(),
        "normal_feature": if f.oriented { "oriented: 1 - n_p·n_q" } else { "unoriented: 1 - |n_p·n_q|" },
        "burr_plane_normal_robot": [pl.normal.x, pl.normal.y, pl.normal.z],
        "burr_plane_offset_mm": pl.offset,
        "fitted_plane_normal_robot": [fitted.normal.x, fitted.normal.y, fitted.normal.z],
        "fitted_plane_offset_mm": fitted.offset,
        "burr_plane_rms_mm": ps.plane.rms_mm,
        "plane_refinement": seg.plane_refinement,
        "rounds": seg.rounds,
        "warnings": seg.warnings,
        "seconds": seg.seconds,
    });
    folder.write_json("segment.json", &v)?;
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
    folder: &mut io::RunFolder,
    seg: &crate::planner::stages::segment::SegmentOutput,
    d: &crate::planner::stages::deform::DeformOutput,
) -> Result<()> {
    let ps = &seg.part;
    if let Some(m) = d.chosen() {
        let def = &m.deformation;
        io::write_atomic(&folder.path("displacement.csv")?, |w| {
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
    folder.write_json("deform.json", &v)?;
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

/// What is wrong with the job's picks before any file is read: they leave
/// the burr plane's tilt open (a short arc, nearly one line), as the
/// segmentation would find after the registration.
fn picks_problem(job: &Job) -> Option<String> {
    use crate::planner::algorithms::burr_plane::{fit_burr_plane, PlaneFitParams};
    let params = PlaneFitParams {
        max_lever_mm: job.params.segment.band_half_width_mm,
        ..Default::default()
    };
    match fit_burr_plane(&job.picks(), None, &params) {
        Ok(f) => f.spread.problem(),
        Err(e) => Some(e.to_string()),
    }
}
