//! `deburr bench variants`: the tolerance-variant grid matched and ranked.

use super::common::*;
use crate::planner::core::progress::Progress;
use anyhow::{Context, Result};

/// `deburr bench variants`: the variant method's run time against the number
/// of variants, on a generated cover's non-burr scan points at 0.75 mm
/// voxels (about 50k points).
pub fn variants(reps: usize) -> Result<Vec<Row>> {
    use crate::planner::algorithms::variants;
    let mut rows = Vec::new();
    let (job, inputs, seg) = segmented_cover()?;
    let ps = &seg.part;
    let (pts, nrm) = dense_non_burr(&seg)?;
    println!(
        "{:<34} {:<10} {:<22} {:>8} {:>8} {:>9} {:>2}  per variant",
        "step", "lib", "input", "variants", "points", "median_s", "n"
    );
    let cad = &inputs.cad;
    let configs: [(&[&str], Option<usize>); 4] = [
        (&["length"], None),
        (&["length", "width"], None),
        (&["length", "width", "height"], Some(3)),
        (&["length", "width", "height"], None),
    ];
    for (dims, levels) in configs {
        let mut spec = job.tolerances.clone();
        if let Some(l) = levels {
            spec.dimensions.iter_mut().for_each(|d| d.levels = l);
        }
        let vp = crate::planner::model::params::VariantParams {
            dimensions: dims.iter().map(|s| s.to_string()).collect(),
            ..job.params.variants.clone()
        };
        let (tm, outs) = timed(reps, |_| {
            variants::run(
                cad,
                &ps.plane.plane,
                &spec,
                (&pts, &nrm),
                &vp,
                job.seed,
                &Progress::none(),
            )
        });
        let r = outs.into_iter().last().context("no run")??;
        let row = Row::deburr(
            format!("variants: {}", dims.join(" x ")),
            "cover -> 50k",
            (r.count, Some(pts.len())),
            &tm,
            Some(serde_json::json!({
                "s_per_variant": tm.median_s / r.count.max(1) as f64,
                "chosen": r.best().map(|b| b.variant.label()),
            })),
        );
        print_row(&row);
        rows.push(row);
    }
    Ok(rows)
}
