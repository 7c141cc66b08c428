//! `deburr bench placement`: the placement search's time on a job (default:
//! the demo) with the arm's base moved where one configuration cannot take
//! the program, at several grid resolutions, beside the export stage with
//! the base where the job has it (no search).

use super::common::{timed, Timing};
use crate::planner::core::progress::{Progress, Stage};
use crate::planner::model::job::Job;
use crate::planner::pipeline::Pipeline;
use crate::planner::stages::export::{self, ExportStageParams};
use anyhow::{Context, Result};
use serde::Serialize;
use std::path::Path;

/// How far behind the program's centre the base is put, mm, in turn: the
/// first where the arm cannot take the whole program (the search runs) is
/// timed (an IRB 2600 takes the demo from under the part and from 400 mm
/// behind it; 2-3 m is out of its reach).
const BEHIND_MM: [f64; 5] = [400.0, 1000.0, 1500.0, 2000.0, 3000.0];

/// Grids timed: (rings, bearings); the job's default is (26, 36).
const GRIDS: [(usize, usize); 4] = [(7, 9), (13, 18), (26, 36), (52, 72)];

#[derive(Debug, Clone, Serialize)]
pub struct PlacementRow {
    /// "base in place" (no search) or "base moved" with the grid.
    pub case: String,
    pub rings: usize,
    pub bearings: usize,
    /// Placements screened; of them, those that took the screened chain.
    pub tried: usize,
    pub feasible: usize,
    /// The export stage's time (checks, cell and the search), s.
    pub median_s: f64,
    pub min_s: f64,
    pub max_s: f64,
    pub reps: usize,
    /// The placement found: how far it moves the base, mm, and its
    /// smallest |A5|, degrees.
    pub moved_mm: Option<f64>,
    pub min_wrist_deg: Option<f64>,
}

fn row(case: &str, sp: &ExportStageParams, t: &Timing, out: &export::ExportOutput) -> PlacementRow {
    let p = out.cell.placement.as_ref();
    let r = PlacementRow {
        case: case.into(),
        rings: sp.cell.placement_rings,
        bearings: sp.cell.placement_bearings,
        tried: p.map_or(0, |p| p.tried),
        feasible: p.map_or(0, |p| p.feasible),
        median_s: t.median_s,
        min_s: t.min_s,
        max_s: t.max_s,
        reps: t.reps,
        moved_mm: p.map(|p| p.moved_mm),
        min_wrist_deg: p.map(|p| p.min_wrist_deg),
    };
    println!(
        "{:<16} {:>5} {:>8} {:>6} {:>8} {:>9.3} {:>9.3} {:>9.3} {:>9} {:>8}",
        r.case,
        r.rings,
        r.bearings,
        r.tried,
        r.feasible,
        r.median_s,
        r.min_s,
        r.max_s,
        r.moved_mm.map_or("-".into(), |m| format!("{m:.0}")),
        r.min_wrist_deg.map_or("-".into(), |m| format!("{m:.1}"))
    );
    r
}

/// The last timed call's output.
fn last(
    outs: &[crate::planner::core::error::Result<export::ExportOutput>],
) -> Result<&export::ExportOutput> {
    outs.last()
        .context("no timed call")?
        .as_ref()
        .map_err(|e| anyhow::anyhow!("{e}"))
}

/// `deburr bench placement`: the job planned once, then its export stage
/// timed `reps` times with the base in place and with the base moved
/// behind the program (the first of [`BEHIND_MM`] the arm cannot take) at
/// each of [`GRIDS`].
pub fn placement(job_path: &Path, reps: usize) -> Result<Vec<PlacementRow>> {
    let job = Job::load(job_path).with_context(|| format!("loading {}", job_path.display()))?;
    let mut pl = Pipeline::new();
    let st = pl.run(&job, Stage::Export, &Progress::none());
    if let Some(m) = st.iter().find_map(|(_, s)| s.stopped()) {
        anyhow::bail!("{}: the plan stopped: {m}", job_path.display());
    }
    let plan = pl.plan().context("the plan has no outputs")?;
    let input = plan.export_input();
    let sp = ExportStageParams::of(&job);
    println!(
        "# {}: {} targets; the export stage (checks, cell, search), s",
        job_path.display(),
        plan.path.tcp.len()
    );
    println!(
        "{:<16} {:>5} {:>8} {:>6} {:>8} {:>9} {:>9} {:>9} {:>9} {:>8}",
        "case",
        "rings",
        "bearings",
        "tried",
        "feasible",
        "median_s",
        "min_s",
        "max_s",
        "moved_mm",
        "|A5|min"
    );
    let run = |sp: &ExportStageParams| export::run(&input, sp, &Progress::none());
    let mut rows = Vec::new();
    let (t, outs) = timed(reps, |_| run(&sp));
    rows.push(row("base in place", &sp, &t, last(&outs)?));
    let n = plan.path.tcp.len().max(1) as f64;
    let centre = plan
        .path
        .tcp
        .iter()
        .fold(nalgebra::Vector3::zeros(), |s, p| s + p.coords)
        / n;
    let mut moved = sp.clone();
    let searched = |sp: &ExportStageParams| {
        run(sp).is_ok_and(|o| o.cell.failure.is_some() || o.cell.placement.is_some())
    };
    let behind = BEHIND_MM.into_iter().find(|d| {
        moved.robot.t_world_from_base[0][3] = centre.x - d;
        moved.robot.t_world_from_base[1][3] = centre.y;
        searched(&moved)
    });
    let Some(behind) = behind else {
        anyhow::bail!(
            "the arm takes the program from every base position tried: no search to time"
        );
    };
    println!("# the base {behind} mm behind the program's centre: the search runs");
    for (rings, bearings) in GRIDS {
        moved.cell.placement_rings = rings;
        moved.cell.placement_bearings = bearings;
        let (t, outs) = timed(reps, |_| run(&moved));
        let out = last(&outs)?;
        rows.push(row("base moved", &moved, &t, out));
    }
    Ok(rows)
}
