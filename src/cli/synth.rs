//! `deburr synth`: a generated part with ground truth and a ready job.

use super::args::SynthArgs;
use super::common::*;
use crate::planner::synth::{self, CadPart, SynthParams};
use anyhow::{Context, Result};

pub fn synth_cmd(a: &SynthArgs) -> Result<()> {
    let cad = match (&a.cad, a.plane_point, a.plane_normal) {
        (None, None, None) => None,
        (Some(path), Some(pt), Some(n)) => Some(CadPart {
            path: path.clone(),
            units: a.units,
            plane_point_mm: pt,
            plane_normal: n,
            tolerances: a.tolerances.clone(),
        }),
        (Some(_), _, _) => anyhow::bail!(
            "--cad needs the parting plane: --plane-point X,Y,Z (mm) and --plane-normal X,Y,Z"
        ),
        _ => anyhow::bail!("--plane-point and --plane-normal go with --cad FILE"),
    };
    let label = match &a.cad {
        Some(p) => p
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "part".into()),
        None => a.part.name().to_string(),
    };
    let p = SynthParams {
        part: a.part,
        seed: a.seed,
        noise_mm: a.noise_mm,
        stitch_mm: a.stitch_mm,
        stitch_deg: a.stitch_deg,
        deform_pct: a.deform_pct,
        views: a.views,
        scan_spacing_mm: a.scan_spacing_mm,
        cad,
        merged: a.merged,
        ..Default::default()
    };
    let (part, out) = (&label, &a.out);
    let (bar, progress) = bar_progress();
    let case = synth::generate(&p, &progress).context("generating the part")?;
    bar.finish_and_clear();
    let name = a.name.clone().unwrap_or_else(|| part.clone());
    synth::write_case(&case, out, &name)
        .with_context(|| format!("writing to {}", out.display()))?;
    println!(
        "{}: {} CAD triangles, scan of {} points ({} on flash) from {} views{}, true contour {:.1} mm",
        part,
        case.nominal.triangles.len(),
        case.scan.len(),
        case.truth.flash_point_indices.len(),
        p.views,
        if p.merged { ", merged into one file" } else { "" },
        crate::planner::Polyline { points: case.truth.contour_part.iter().map(|c| crate::planner::Point3::new(c[0], c[1], c[2])).collect(), closed: true }.length()
    );
    println!("wrote {}/{{cad.ply, cad.stl, real.ply, flash.ply, scan.ply, tolerances.toml, ground_truth.json, {name}.deburr.toml}}", out.display());
    Ok(())
}
