//! Headless subcommands. Each drives the planner library; none re-implements a step.

use crate::planner::io::{self, Units};
use crate::planner::job::Job;
use crate::planner::pipeline::{Pipeline, Progress, Stage, StageStatus};
use crate::planner::synth::{self, PartKind, SynthParams};
use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};

#[derive(Parser, Debug)]
#[command(
    name = "deburr",
    version,
    about = "Adaptive robotic deburring: CAD + scan -> validated ABB RAPID program.\nWith no subcommand, opens the app on the demo part."
)]
pub struct Cli {
    /// Job file the app opens (default: the bundled demo part).
    #[arg(long, global = true)]
    pub job: Option<PathBuf>,
    #[command(subcommand)]
    pub command: Option<Command>,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Format, counts, bounding box (mm) and units of mesh / point-cloud files.
    Info {
        #[arg(required = true)]
        files: Vec<PathBuf>,
        /// Units of the files: mm, m, in or auto (guess from the size).
        #[arg(long, default_value = "auto")]
        units: Units,
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Generate a synthetic workpiece with ground truth and a ready job file.
    Synth {
        #[arg(long, value_enum, default_value = "cover")]
        part: PartKind,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        #[arg(long)]
        out: PathBuf,
        /// Job file name: OUT/NAME.deburr.toml (default: the part's name).
        #[arg(long)]
        name: Option<String>,
        /// Scanner noise sigma, mm.
        #[arg(long, default_value_t = 0.05)]
        noise_mm: f64,
        /// Per-view stitching error, mm.
        #[arg(long, default_value_t = 0.1)]
        stitch_mm: f64,
        /// Per-view stitching error, degrees.
        #[arg(long, default_value_t = 0.05)]
        stitch_deg: f64,
        /// Largest dimensional error of the real part, %.
        #[arg(long, default_value_t = 3.0)]
        deform_pct: f64,
        /// Number of scanner viewpoints.
        #[arg(long, default_value_t = 5)]
        views: usize,
        /// Scan point spacing on the part, mm.
        #[arg(long, default_value_t = 0.5)]
        scan_spacing_mm: f64,
    },
    /// Benchmarks against the peers in ../shared/bench (run make_data.py first).
    Bench {
        #[command(subcommand)]
        what: BenchWhat,
    },
    /// Register one cloud onto another and print T_target_source.
    Register {
        #[arg(long)]
        source: PathBuf,
        #[arg(long)]
        target: PathBuf,
        /// Units of both files: mm, m, in or auto.
        #[arg(long, default_value = "auto")]
        units: Units,
        /// Local method: icp, plane or gicp.
        #[arg(long, default_value = "gicp")]
        method: String,
        /// Run FPFH + RANSAC global registration first.
        #[arg(long)]
        global: bool,
        /// Voxel for downsampling both clouds, in the files' units converted to mm.
        #[arg(long, default_value_t = 1.0)]
        voxel_mm: f64,
        /// Initial T_target_source: a file with a row-major 4x4 (16 numbers, units of the inputs).
        #[arg(long)]
        init: Option<PathBuf>,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Write the result as JSON here.
        #[arg(long)]
        json: Option<PathBuf>,
    },
    /// Rank the job's tolerance variants (Kuss 2016) against its scan: the
    /// pipeline up to segmentation, then each variant matched by GICP.
    Variants {
        job: Option<PathBuf>,
        /// Write the influence report and the ranking as JSON here.
        #[arg(long)]
        json: Option<PathBuf>,
    },
    /// Run the planner on a job file (default: the demo part) and write its results.
    Plan {
        job: Option<PathBuf>,
        #[arg(long)]
        out: PathBuf,
    },
    /// Every method (rigid, nicp, tcnicp, variants, hybrid) through the
    /// whole pipeline on generated parts, against their ground truth.
    Eval {
        /// cover, flange or all.
        #[arg(long, default_value = "all")]
        part: String,
        /// Seeds per part (1, 2, ...; see --first-seed).
        #[arg(long, default_value_t = 10)]
        seeds: u64,
        #[arg(long, default_value_t = 1)]
        first_seed: u64,
        /// Scanner noise sigma, mm.
        #[arg(long, default_value_t = 0.05)]
        noise_mm: f64,
        /// Per-view stitching error, mm (rotation scaled along).
        #[arg(long, default_value_t = 0.1)]
        stitch_mm: f64,
        /// Turn the prep stage's stitching refinement off (the stitching
        /// error stays in the data).
        #[arg(long)]
        no_stitch_refine: bool,
        /// TC-NICP and the hybrid deform to the scan as stitched, without
        /// placing the views on the tolerance model first (ablation).
        #[arg(long)]
        no_place_views: bool,
        /// Largest dimensional error of the real parts, %.
        #[arg(long, default_value_t = 3.0)]
        deform_pct: f64,
        /// Scan point spacing, mm (coarser is faster).
        #[arg(long, default_value_t = 0.5)]
        scan_spacing_mm: f64,
        /// Also sweep noise, stitching, deformation and burr size on the
        /// cover, with this many seeds per value (0: no sweeps).
        #[arg(long, default_value_t = 1)]
        sweep_seeds: u64,
        #[arg(long)]
        out: PathBuf,
    },
}

#[derive(Subcommand, Debug)]
pub enum BenchWhat {
    /// Voxel, normals, FPFH, RANSAC, point-to-plane ICP and GICP on the peer data.
    Register {
        /// Folder of make_data.py's output (default: $BENCH_DATA, else deburr-bench in the temp folder).
        #[arg(long)]
        data: Option<PathBuf>,
        #[arg(long, default_value_t = 5)]
        reps: usize,
        #[arg(long, value_delimiter = ',', default_value = "scan_100k,scan_1M")]
        scans: Vec<String>,
        /// Write the rows as JSON here.
        #[arg(long)]
        json: Option<PathBuf>,
    },
    /// Plain NICP and TC-NICP: on peers.py's template_5k case (when its data
    /// is there) and on a generated cover.
    Deform {
        /// Folder of make_data.py's output (default: $BENCH_DATA, else deburr-bench in the temp folder).
        #[arg(long)]
        data: Option<PathBuf>,
        #[arg(long, default_value_t = 5)]
        reps: usize,
        /// Write the rows as JSON here.
        #[arg(long)]
        json: Option<PathBuf>,
    },
    /// The variant method's time against the number of variants (5 to 75)
    /// on a generated cover.
    Variants {
        #[arg(long, default_value_t = 3)]
        reps: usize,
        /// Write the rows as JSON here.
        #[arg(long)]
        json: Option<PathBuf>,
    },
    /// The app's edit-to-result latency on a job (default: the demo): after
    /// a change of B_thr, w1, w2, the safety factor or the feed table, the
    /// time to recolour the burr mask (from the last features) and to
    /// re-run the pipeline's downstream stages from its cache.
    #[cfg(feature = "gui")]
    Workflow {
        #[arg(long, default_value_t = 3)]
        reps: usize,
        /// Job file (default: the bundled demo part).
        #[arg(long = "on")]
        on: Option<PathBuf>,
        /// Write the rows as JSON here.
        #[arg(long)]
        json: Option<PathBuf>,
    },
    /// Frame time of the 3D view (points splatted, headless wgpu; software
    /// adapters such as lavapipe work).
    #[cfg(feature = "gui")]
    Render {
        /// Point counts to draw.
        #[arg(long, value_delimiter = ',', default_value = "1000000,5000000")]
        points: Vec<usize>,
        /// Frame size, px.
        #[arg(long, default_value_t = 1280)]
        width: u32,
        #[arg(long, default_value_t = 800)]
        height: u32,
        #[arg(long, default_value_t = 10)]
        frames: usize,
    },
}

/// The bundled demo job: `assets/demo/demo.deburr.toml` under the current
/// folder, else under the source tree the binary was built from.
pub fn demo_job() -> PathBuf {
    let rel = Path::new("assets/demo/demo.deburr.toml");
    if rel.is_file() {
        rel.to_path_buf()
    } else {
        Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
    }
}

fn bar_progress() -> (ProgressBar, Progress) {
    let bar = ProgressBar::new(1000);
    bar.set_style(
        ProgressStyle::with_template("{spinner} {prefix:>8} [{bar:30}] {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let b = bar.clone();
    let p = Progress::with_sink(move |stage, f, msg| {
        b.set_prefix(stage.to_string());
        b.set_position((f * 1000.0) as u64);
        b.set_message(msg.to_string());
    });
    (bar, p)
}

pub fn info(files: &[PathBuf], units: Units, json: bool) -> Result<bool> {
    let mut ok = true;
    let mut all = Vec::new();
    for f in files {
        match io::info(f, units) {
            Ok(i) => {
                if json {
                    all.push(serde_json::to_value(&i)?);
                } else {
                    println!("{}", f.display());
                    println!("  format    {}", i.format);
                    println!("  points    {}", i.points);
                    if i.triangles > 0 {
                        println!("  triangles {}", i.triangles);
                    }
                    println!(
                        "  normals   {}   colours {}",
                        if i.has_normals { "yes" } else { "no" },
                        if i.has_colors { "yes" } else { "no" }
                    );
                    println!("  units     {} ({})", i.units, i.units_note);
                    println!(
                        "  size      {:.3} x {:.3} x {:.3} mm",
                        i.extent_mm[0], i.extent_mm[1], i.extent_mm[2]
                    );
                    println!(
                        "  bbox      [{:.3}, {:.3}, {:.3}] .. [{:.3}, {:.3}, {:.3}] mm",
                        i.min_mm[0],
                        i.min_mm[1],
                        i.min_mm[2],
                        i.max_mm[0],
                        i.max_mm[1],
                        i.max_mm[2]
                    );
                    if let Some(a) = i.area_mm2 {
                        println!("  area      {a:.1} mm²");
                    }
                    for n in &i.notes {
                        println!("  note      {n}");
                    }
                }
            }
            Err(e) => {
                ok = false;
                eprintln!("error: {e}");
            }
        }
    }
    if json {
        println!("{}", serde_json::to_string_pretty(&all)?);
    }
    Ok(ok)
}

#[allow(clippy::too_many_arguments)]
pub fn synth_cmd(
    part: PartKind,
    seed: u64,
    out: &Path,
    name: Option<String>,
    noise_mm: f64,
    stitch_mm: f64,
    stitch_deg: f64,
    deform_pct: f64,
    views: usize,
    scan_spacing_mm: f64,
) -> Result<()> {
    let p = SynthParams {
        part,
        seed,
        noise_mm,
        stitch_mm,
        stitch_deg,
        deform_pct,
        views,
        scan_spacing_mm,
        ..Default::default()
    };
    let (bar, progress) = bar_progress();
    let case = synth::generate(&p, &progress).context("generating the part")?;
    bar.finish_and_clear();
    let name = name.unwrap_or_else(|| part.name().to_string());
    synth::write_case(&case, out, &name)
        .with_context(|| format!("writing to {}", out.display()))?;
    println!(
        "{}: {} CAD triangles, scan of {} points ({} on flash) from {} views, true contour {:.1} mm",
        part.name(),
        case.nominal.triangles.len(),
        case.scan.len(),
        case.truth.flash_point_indices.len(),
        p.views,
        crate::planner::Polyline { points: case.truth.contour_part.iter().map(|c| crate::planner::Point3::new(c[0], c[1], c[2])).collect(), closed: true }.length()
    );
    println!("wrote {}/{{cad.ply, cad.stl, real.ply, flash.ply, scan.ply, tolerances.toml, ground_truth.json, {name}.deburr.toml}}", out.display());
    Ok(())
}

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
            StageStatus::NotImplemented => {
                complete = false;
                "not implemented yet".into()
            }
            StageStatus::Failed { message } => {
                complete = false;
                format!("FAILED: {message}")
            }
            StageStatus::Skipped => "skipped".into(),
        };
        println!("{:>8}  {line}", stage.name());
    }
    if let Some((_, inputs)) = &pipeline.inputs {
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
    if let Some((_, prep)) = &pipeline.prep {
        let v = serde_json::json!({
            "scan_points_in_voxel_kept": prep.scan.counts,
            "cad_reference_points": prep.cad.cloud.len(),
            "degenerate_normals": prep.scan.frames.degenerate,
            "views": prep.views,
        });
        let text = serde_json::to_string_pretty(&v)?;
        io::write_atomic(&out.join("prep.json"), |w| w.write_all(text.as_bytes()))?;
    }
    if let Some((_, rigid)) = &pipeline.rigid {
        let last = rigid.result();
        let v = serde_json::json!({
            "T_robot_from_part": crate::planner::math::iso_to_rows(&rigid.t_robot_from_part),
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
    if let Some((_, seg)) = &pipeline.segment {
        write_segment(out, seg)?;
    }
    if let Some((_, d)) = &pipeline.deform {
        write_deform(out, d)?;
        if let Some(v) = &d.variants {
            let text = serde_json::to_string_pretty(v)?;
            io::write_atomic(&out.join("variants.json"), |w| w.write_all(text.as_bytes()))?;
        }
    }
    if let Some((_, e)) = &pipeline.export {
        if !write_export(out, e)? {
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
fn write_export(out: &Path, e: &crate::planner::export::ExportOutput) -> Result<bool> {
    use crate::planner::export::{self, rapid};
    if !e.gate.passed {
        eprintln!("{}", e.gate.describe(20));
    }
    let w = export::write_outputs(out, e, &rapid::today_utc())?;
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
    for l in export::summary_lines(e) {
        println!("{l}");
    }
    println!("wrote {}", w.files.join(", "));
    Ok(true)
}

/// `deburr variants`: the influence of each dimension, the number of
/// variants (printed before any matching), then the ranking.
pub fn variants_cmd(job_path: &Path, json: Option<&Path>) -> Result<bool> {
    use crate::planner::variants;
    let job = Job::load(job_path)?;
    let mut pipeline = Pipeline::new();
    let (bar, progress) = bar_progress();
    let report = pipeline.run(&job, Stage::Segment, &progress);
    bar.finish_and_clear();
    let Some((_, seg)) = pipeline.segment.clone() else {
        for (stage, st) in &report {
            if let StageStatus::Failed { message } = st {
                anyhow::bail!("{} stage failed: {message}", stage.name());
            }
        }
        anyhow::bail!("the pipeline did not reach segmentation");
    };
    let ps = &seg.part;
    let cad = &ps.located.inputs.cad;
    let spec = &job.tolerances;
    let vp = &job.params.variants;
    let (inf, dims) = variants::choose_dimensions(cad, &ps.plane.plane, spec, vp)?;
    println!("dimension          contour shift at the band's ends   varied");
    for i in &inf {
        println!(
            "{:<18} {:>10.3} mm {:>26}",
            i.dimension,
            i.contour_shift_mm,
            if i.varied { "yes" } else { "no" }
        );
    }
    let n = variants::count(&dims);
    println!(
        "{n} variants ({}; cap {}){}",
        dims.iter()
            .map(|d| format!("{} x{}", d.name, d.levels))
            .collect::<Vec<_>>()
            .join(" · "),
        vp.max_variants,
        if vp.dimensions.is_empty() {
            format!(
                ", dimensions moving the contour by more than {} mm",
                vp.influence_threshold_mm
            )
        } else {
            String::new()
        }
    );
    let (bar, progress) = bar_progress();
    let out = variants::run(
        cad,
        &ps.plane.plane,
        spec,
        (&seg.data_points, &seg.data_normals),
        vp,
        job.seed,
        &progress,
    );
    bar.finish_and_clear();
    let out = out?;
    println!(
        "rank  score mm  mean mm   RMS mm  within {:.1} mm  variant",
        vp.within_mm
    );
    for (k, s) in out.ranking.iter().enumerate() {
        println!(
            "{:>4}  {:>8.4}  {:>7.4}  {:>7.4}  {:>12.1} %  {}",
            k + 1,
            s.score_mm,
            s.mean_mm,
            s.rms_mm,
            100.0 * s.within,
            s.variant.label()
        );
    }
    if let Some(b) = out.best() {
        println!(
            "chosen: {} ({} variants matched in {:.2} s)",
            b.variant.label(),
            out.count,
            out.seconds
        );
    }
    if let Some(j) = json {
        let text = serde_json::to_string_pretty(&out)?;
        io::write_atomic(j, |w| w.write_all(text.as_bytes()))?;
    }
    Ok(true)
}

/// `burr_points.ply` (robot frame), `burr_score.csv` (every band point)
/// and `segment.json`.
fn write_segment(out: &Path, seg: &crate::planner::pipeline::SegmentOutput) -> Result<()> {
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
fn write_deform(out: &Path, d: &crate::planner::pipeline::DeformOutput) -> Result<()> {
    let ps = &d.segment.part;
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

/// Parses 16 numbers (a row-major 4x4, any separators, JSON arrays too).
fn read_matrix(path: &Path) -> Result<[[f64; 4]; 4]> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let nums: Vec<f64> = text
        .split(|c: char| {
            !(c.is_ascii_digit() || c == '.' || c == '-' || c == '+' || c == 'e' || c == 'E')
        })
        .filter(|t| !t.is_empty())
        .map(|t| {
            t.parse::<f64>()
                .with_context(|| format!("{}: `{t}` is not a number", path.display()))
        })
        .collect::<Result<_>>()?;
    if nums.len() != 16 {
        anyhow::bail!(
            "{}: expected 16 numbers (a 4x4), found {}",
            path.display(),
            nums.len()
        );
    }
    let mut m = [[0.0; 4]; 4];
    for (i, v) in nums.iter().enumerate() {
        m[i / 4][i % 4] = *v;
    }
    Ok(m)
}

#[allow(clippy::too_many_arguments)]
pub fn register_cmd(
    source: &Path,
    target: &Path,
    units: Units,
    method: &str,
    global: bool,
    voxel_mm: f64,
    init: Option<&Path>,
    seed: u64,
    json: Option<&Path>,
) -> Result<()> {
    use crate::planner::math::{iso_from_rows, iso_to_rows, Iso3};
    use crate::planner::prep::{mesh_reference, prepare, Orientation};
    use crate::planner::register::{rigid, Cost, Kernel, LocalParams, Source, Target};
    use crate::planner::spatial::KdTree;
    let cost: Cost = method.parse().map_err(anyhow::Error::msg)?;
    let mut timings: Vec<(String, f64)> = Vec::new();
    let t0 = std::time::Instant::now();
    let src = io::load_cloud(source, units)?;
    // Both files in one unit: the source's (given or guessed).
    let units = src.units;
    let scale = units.to_mm().unwrap_or(1.0);
    let tgt_mesh = io::load_mesh(target, units).ok();
    let tgt_cloud = match &tgt_mesh {
        Some(_) => None,
        None => Some(io::load_cloud(target, units)?),
    };
    timings.push(("load".into(), t0.elapsed().as_secs_f64()));
    eprintln!(
        "source {}: {} points ({})",
        source.display(),
        src.data.len(),
        src.units_note
    );
    let t1 = std::time::Instant::now();
    let centre = |c: &crate::planner::PointCloud| {
        c.aabb()
            .map(|b| b.center())
            .unwrap_or_else(crate::planner::Point3::origin)
    };
    let ps = prepare(
        &src.data,
        voxel_mm,
        20,
        2.0,
        20,
        Orientation::AwayFrom(centre(&src.data)),
    )?;
    let pt = match (&tgt_mesh, &tgt_cloud) {
        (Some(m), _) => mesh_reference(&m.data, voxel_mm * 0.5, seed)?,
        (None, Some(c)) => prepare(
            &c.data,
            voxel_mm,
            20,
            2.0,
            20,
            Orientation::AwayFrom(centre(&c.data)),
        )?,
        (None, None) => anyhow::bail!("no target"),
    };
    timings.push(("prep".into(), t1.elapsed().as_secs_f64()));
    let mut init_t = match init {
        Some(p) => {
            let mut m = read_matrix(p)?;
            for row in m.iter_mut().take(3) {
                row[3] *= scale;
            }
            iso_from_rows(&m).with_context(|| format!("{}", p.display()))?
        }
        None => Iso3::identity(),
    };
    let mut global_json = serde_json::Value::Null;
    if global {
        let t2 = std::time::Instant::now();
        let rp = crate::planner::register::global::RansacParams {
            distance_mm: 4.5 * voxel_mm.max(1.0),
            seed,
            ..Default::default()
        };
        let g = rigid::global_register(
            &ps,
            &pt,
            3.0 * voxel_mm,
            15.0 * voxel_mm,
            &rp,
            &Progress::none(),
        )?;
        timings.push(("global".into(), t2.elapsed().as_secs_f64()));
        init_t = g.t_target_source;
        global_json = serde_json::json!({"correspondences": g.correspondences, "inliers": g.inliers, "iterations": g.iterations, "fitness": g.fitness});
    }
    let t3 = std::time::Instant::now();
    let tree = KdTree::new(&pt.cloud.points);
    let target_s = Target {
        points: &pt.cloud.points,
        tree: &tree,
        grid: None,
        normals: Some(&pt.frames.normals),
        covariances: Some(&pt.frames.covariances),
    };
    let source_s = Source {
        points: &ps.cloud.points,
        normals: Some(&ps.frames.normals),
        covariances: Some(&ps.frames.covariances),
    };
    let lp = LocalParams {
        cost,
        kernel: Kernel::Tukey { c: 5.0 * voxel_mm },
        max_correspondence_mm: 5.0 * voxel_mm,
        max_iterations: 60,
        ..Default::default()
    };
    let r = crate::planner::register::align(&source_s, &target_s, &init_t, &lp, &Progress::none())?;
    timings.push(("local".into(), t3.elapsed().as_secs_f64()));
    let mut rows = iso_to_rows(&r.t_target_source);
    for row in rows.iter_mut().take(3) {
        row[3] /= scale;
    }
    println!("T_target_source ({units}):");
    for row in &rows {
        println!(
            "  {:>12.6} {:>12.6} {:>12.6} {:>12.6}",
            row[0], row[1], row[2], row[3]
        );
    }
    println!(
        "converged {}  iterations {}  fitness {:.4}  inlier RMSE {:.4} mm",
        r.converged, r.iterations, r.fitness, r.inlier_rmse_mm
    );
    for (k, s) in &timings {
        println!("  {k:<7} {s:.3} s");
    }
    if let Some(j) = json {
        let v = serde_json::json!({
            "T_target_source": rows,
            "units": units.name(),
            "converged": r.converged,
            "iterations": r.iterations,
            "fitness": r.fitness,
            "inlier_rmse_mm": r.inlier_rmse_mm,
            "global": global_json,
            "history": r.history,
            "timings_s": timings,
        });
        let text = serde_json::to_string_pretty(&v)?;
        io::write_atomic(j, |w| w.write_all(text.as_bytes()))?;
    }
    Ok(())
}

pub fn bench_cmd(what: &BenchWhat) -> Result<()> {
    match what {
        BenchWhat::Register {
            data,
            reps,
            scans,
            json,
        } => {
            let dir = data
                .clone()
                .or_else(|| std::env::var_os("BENCH_DATA").map(PathBuf::from))
                .unwrap_or_else(|| std::env::temp_dir().join("deburr-bench"));
            let rows = crate::bench::register(&dir, *reps, scans)?;
            if let Some(j) = json {
                let text = serde_json::to_string_pretty(&rows)?;
                io::write_atomic(j, |w| w.write_all(text.as_bytes()))?;
            }
            Ok(())
        }
        BenchWhat::Deform { data, reps, json } => {
            let dir = data
                .clone()
                .or_else(|| std::env::var_os("BENCH_DATA").map(PathBuf::from))
                .unwrap_or_else(|| std::env::temp_dir().join("deburr-bench"));
            let have = dir.join("template_5k.ply").is_file();
            if !have {
                println!(
                    "# {} has no template_5k.ply (run ../shared/bench/make_data.py): generated cover only",
                    dir.display()
                );
            }
            let rows = crate::bench::deform(have.then_some(dir.as_path()), *reps)?;
            if let Some(j) = json {
                let text = serde_json::to_string_pretty(&rows)?;
                io::write_atomic(j, |w| w.write_all(text.as_bytes()))?;
            }
            Ok(())
        }
        BenchWhat::Variants { reps, json } => {
            let rows = crate::bench::variants(*reps)?;
            if let Some(j) = json {
                let text = serde_json::to_string_pretty(&rows)?;
                io::write_atomic(j, |w| w.write_all(text.as_bytes()))?;
            }
            Ok(())
        }
        #[cfg(feature = "gui")]
        BenchWhat::Workflow { reps, on, json } => {
            let job = on.clone().unwrap_or_else(demo_job);
            let rows = crate::bench::workflow(&job, *reps)?;
            if let Some(j) = json {
                let text = serde_json::to_string_pretty(&rows)?;
                io::write_atomic(j, |w| w.write_all(text.as_bytes()))?;
            }
            Ok(())
        }
        #[cfg(feature = "gui")]
        BenchWhat::Render {
            points,
            width,
            height,
            frames,
        } => crate::bench::render(points, [*width, *height], *frames),
    }
}

/// `deburr eval`: the table on stdout, `eval.json` and `report.html` in `out`.
#[allow(clippy::too_many_arguments)]
pub fn eval_cmd(
    part: &str,
    seeds: u64,
    first_seed: u64,
    cond: crate::planner::evaluate::Condition,
    sweep_seeds: u64,
    out: &Path,
) -> Result<bool> {
    use crate::planner::evaluate;
    let parts: Vec<PartKind> = match part {
        "cover" => vec![PartKind::Cover],
        "flange" => vec![PartKind::Flange],
        "all" => vec![PartKind::Cover, PartKind::Flange],
        other => anyhow::bail!("--part must be cover, flange or all, not `{other}`"),
    };
    if seeds == 0 {
        anyhow::bail!("--seeds must be at least 1");
    }
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let t0 = std::time::Instant::now();
    let mut cases = Vec::new();
    let mut failures = Vec::new();
    let progress = Progress::none();
    let total = parts.len() as u64 * seeds;
    for (k, p) in parts.iter().enumerate() {
        for s in 0..seeds {
            let seed = first_seed + s;
            let n = k as u64 * seeds + s + 1;
            eprintln!("[{n}/{total}] {} seed {seed}", p.name());
            match evaluate::run_case(*p, seed, &cond, &progress) {
                Ok(c) => {
                    let tc = c.get("tcnicp").map_or(f64::NAN, |m| m.trajectory_rmse_mm);
                    let rg = c.get("rigid").map_or(f64::NAN, |m| m.trajectory_rmse_mm);
                    eprintln!("        trajectory RMSE: TC-NICP {tc:.3} mm, rigid {rg:.3} mm");
                    cases.push(c);
                }
                Err(e) => {
                    eprintln!("        FAILED: {e}");
                    failures.push(format!("{} seed {seed}: {e}", p.name()));
                }
            }
        }
    }
    let sweeps = if sweep_seeds > 0 {
        let seeds: Vec<u64> = (first_seed..first_seed + sweep_seeds).collect();
        evaluate::sweeps(PartKind::Cover, &seeds, &cond, &progress, &|m| {
            eprintln!("{m}")
        })?
    } else {
        Vec::new()
    };
    let table = evaluate::table(&cases);
    let per_part: Vec<(&str, Vec<evaluate::CaseResult>)> = parts
        .iter()
        .map(|p| {
            let cs = cases
                .iter()
                .filter(|c| c.part == p.name())
                .cloned()
                .collect();
            (p.name(), cs)
        })
        .collect();
    let mut by_part = serde_json::Map::new();
    for (name, cs) in &per_part {
        by_part.insert((*name).into(), evaluate::summary(cs));
    }
    let json = serde_json::json!({
        "condition": cond,
        "seeds": (first_seed..first_seed + seeds).collect::<Vec<_>>(),
        "summary": evaluate::summary(&cases),
        "by_part": by_part,
        "cases": cases,
        "sweeps": sweeps,
        "failures": failures,
        "seconds": t0.elapsed().as_secs_f64(),
    });
    let text = serde_json::to_string_pretty(&json)?;
    io::write_atomic(&out.join("eval.json"), |w| w.write_all(text.as_bytes()))?;
    let title =
        format!(
        "deburr evaluation: {} x {seeds} seeds, noise {} mm, stitching {} mm{}, deformation {} %",
        part,
        cond.noise_mm,
        cond.stitch_mm,
        if cond.stitch_refine { "" } else { " (not refined)" },
        cond.deform_pct
    ) + if cond.place_views {
            ""
        } else {
            ", views not placed"
        };
    let html = evaluate::report::html(&title, &table, &cases, &sweeps);
    io::write_atomic(&out.join("report.html"), |w| w.write_all(html.as_bytes()))?;
    println!("{title}: {} cases", cases.len());
    if parts.len() > 1 {
        for (name, cs) in &per_part {
            println!("\n{name} ({} seeds):", cs.len());
            print!("{}", evaluate::table(cs));
        }
        println!("\nall parts:");
    }
    print!("{table}");
    for f in &failures {
        println!("failed: {f}");
    }
    println!(
        "wrote {} and {} ({:.0} s)",
        out.join("eval.json").display(),
        out.join("report.html").display(),
        t0.elapsed().as_secs_f64()
    );
    Ok(failures.is_empty() && !cases.is_empty())
}
