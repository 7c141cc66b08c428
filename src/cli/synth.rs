//! `deburr synth`: a generated part with ground truth and a ready job.

use super::common::*;
use crate::planner::synth::{self, PartKind, SynthParams};
use anyhow::{Context, Result};
use std::path::Path;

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
