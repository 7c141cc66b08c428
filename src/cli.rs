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
    /// Run the planner on a job file (default: the demo part) and write its results.
    Plan {
        job: Option<PathBuf>,
        #[arg(long)]
        out: PathBuf,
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
