//! `deburr variants`: the tolerance variants ranked against the scan.

use super::common::*;
use crate::planner::core::progress::Stage;
use crate::planner::io;
use crate::planner::model::job::Job;
use crate::planner::pipeline::Pipeline;
use anyhow::Result;
use std::path::Path;

/// `deburr variants`: the influence of each dimension, the number of
/// variants (printed before any matching), then the ranking.
pub fn variants_cmd(job_path: &Path, json: Option<&Path>) -> Result<bool> {
    use crate::planner::algorithms::variants;
    let job = Job::load(job_path)?;
    let mut pipeline = Pipeline::new();
    let (bar, progress) = bar_progress();
    let report = pipeline.run(&job, Stage::Segment, &progress);
    bar.finish_and_clear();
    let (Some(inputs), Some(seg)) = (pipeline.inputs(), pipeline.segment()) else {
        for (stage, st) in &report {
            if let Some(message) = st.stopped() {
                anyhow::bail!("{} stage failed: {message}", stage.name());
            }
        }
        anyhow::bail!("the pipeline did not reach segmentation");
    };
    let ps = &seg.part;
    let cad = &inputs.cad;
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
