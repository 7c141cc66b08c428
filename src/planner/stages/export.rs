//! The export stage: the gate that checks every target before anything is
//! written, the ABB RAPID program ([`rapid`]), `trajectory.csv` and
//! `report.json`. Writing is the caller's (CLI, app): each file goes to a
//! temporary name and is renamed ([`crate::planner::io::write_atomic`]), and
//! nothing is written when the gate refuses the plan.

pub mod cell;
pub mod checks;
pub mod files;
pub mod gate;
pub mod passes;
pub mod rapid;
pub mod validate;

use crate::planner::core::error::{Error, Result};
use crate::planner::core::progress::{Progress, Stage};
use crate::planner::model::params::{CheckParams, ExportParams, FeedParams};
use crate::planner::model::robot::{CellSetup, RobotCell};
use crate::planner::stages::deform::DeformOutput;
use crate::planner::stages::feed::FeedOutput;
use crate::planner::stages::heights::HeightOutput;
use crate::planner::stages::inputs::Inputs;
use crate::planner::stages::path::PathOutput;
use crate::planner::stages::rigid::RigidOutput;
use crate::planner::stages::segment::SegmentOutput;
use serde::Serialize;

pub use crate::planner::program::rapid::rapid_quat;
pub use checks::{Check, Verdict};
pub use files::{report_json, summary_lines, trajectory_csv, wall_line, write_outputs, Written};
pub use gate::{gate, Finding, Gate};
pub use validate::{check_identifier, validate};

/// The export stage's output: the checked plan, ready to render.
pub struct ExportOutput {
    pub gate: Gate,
    pub params: ExportParams,
    /// Feeds as the program states them (rounded down to 0.1 mm/s), and
    /// the cycle time they give.
    pub program_feed_mm_s: Vec<f64>,
    pub program_cycle_time_s: f64,
    /// The program's cycle time against constant feed, % saved (the
    /// program's feeds are the plan's rounded down to 0.1 mm/s).
    pub program_saving_pct: f64,
    /// The arm: the program's frame, each target's joints and `confdata`,
    /// the whole program's predicted time.
    pub cell: cell::CellOutput,
    /// The arm on each smaller tool's pass (the path's `passes`).
    pub pass_cells: Vec<passes::PassCell>,
    pub seconds: f64,
}

/// What the export stage reads: every output a program is made from (the
/// sources and tolerances, the template, the method's deformation, the
/// path, the burr heights and the feed).
#[derive(Clone, Copy)]
pub struct ExportInput<'a> {
    pub inputs: &'a Inputs,
    pub rigid: &'a RigidOutput,
    pub segment: &'a SegmentOutput,
    pub deform: &'a DeformOutput,
    pub path: &'a PathOutput,
    pub heights: &'a HeightOutput,
    pub feed: &'a FeedOutput,
}

/// What the export stage reads of the job's parameters: its own, the
/// feed's (for the gate's range check) and the checks' thresholds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ExportStageParams {
    pub export: ExportParams,
    pub feed: FeedParams,
    pub checks: CheckParams,
    pub robot: RobotCell,
    pub cell: CellSetup,
}

impl ExportStageParams {
    /// What the export stage reads of `job`.
    pub fn of(job: &crate::planner::model::job::Job) -> Self {
        let p = &job.params;
        ExportStageParams {
            export: p.export.clone(),
            feed: p.feed.clone(),
            checks: p.checks.clone(),
            robot: job.robot.clone(),
            cell: job.cell.clone(),
        }
    }
}

/// Every check limit that differs from its default, as
/// `name = value (default d)`: the program's header and report.json record
/// them (a limit moved to let a plan through is on the record).
pub fn changed_limits(c: &CheckParams) -> Vec<String> {
    let (now, default) = (
        serde_json::to_value(c).unwrap_or_default(),
        serde_json::to_value(CheckParams::default()).unwrap_or_default(),
    );
    let (Some(now), Some(default)) = (now.as_object(), default.as_object()) else {
        return Vec::new();
    };
    now.iter()
        .filter(|(k, v)| default.get(*k) != Some(v))
        .map(|(k, v)| {
            let d = default.get(k).map_or("?".to_string(), |d| d.to_string());
            format!("{k} = {v} (default {d})")
        })
        .collect()
}

/// The export stage: checks the plan and fixes the program's feeds.
pub fn run(
    input: &ExportInput,
    sp: &ExportStageParams,
    progress: &Progress,
) -> Result<ExportOutput> {
    check_params(sp)?;
    let free = checks::feed_free(input, &sp.export, &sp.checks);
    run_with(input, sp, free, progress)
}

/// The stage's parameters, checked before any work.
pub fn check_params(sp: &ExportStageParams) -> Result<()> {
    validate(&sp.export)?;
    sp.checks.validate().map_err(Error::invalid)?;
    sp.robot.validate().map_err(Error::invalid)?;
    sp.cell
        .validate(sp.export.tool_length_mm)
        .map_err(Error::invalid)?;
    Ok(())
}

/// [`run`] with the plan checks that do not read the feeds already made
/// (`free`: [`checks::feed_free`]'s for this plan, the stage's export and
/// check parameters): the pipeline keeps them across a feed edit.
pub fn run_with(
    input: &ExportInput,
    sp: &ExportStageParams,
    free: Vec<checks::Check>,
    progress: &Progress,
) -> Result<ExportOutput> {
    let (p, fp) = (&sp.export, &sp.feed);
    check_params(sp)?;
    let t0 = std::time::Instant::now();
    progress.report(Stage::Export, 0.0, "checking every target and the plan");
    let mut g = gate::gate_with(input, p, fp, &sp.checks, free)?;
    g.changed_limits = changed_limits(&sp.checks);
    let f = input.feed;
    let program_feed_mm_s: Vec<f64> = f
        .feed_mm_s
        .iter()
        .map(|v| ((v * 10.0 + 1e-9).floor() / 10.0).max(0.1))
        .collect();
    let path = input.path;
    let ds = path.segment_lengths();
    let program_cycle_time_s =
        crate::planner::stages::feed::cycle_time(&program_feed_mm_s, &ds, path.closed);
    // The program's saving against the constant feed (its feeds are the
    // plan's rounded down).
    let tc = f.summary.constant_cycle_time_s;
    let program_saving_pct = if tc > 0.0 {
        100.0 * (tc - program_cycle_time_s) / tc
    } else {
        0.0
    };
    progress.report(Stage::Export, 0.6, "the arm: reach and configuration");
    let c = cell::run(input, p, fp, &sp.robot, &sp.cell, &program_feed_mm_s)?;
    match checks::robot::robot(&c, &sp.robot) {
        Some(ch) => {
            g.passed &= !ch.failed();
            g.checks.push(ch);
        }
        None => g.disabled.push(format!(
            "robot (robot.check = false): reach, joint limits, singularities and configuration of the {} are not checked; the program moves with ConfL \\Off and confdata [0, 0, 0, 0]",
            c.arm
        )),
    }
    match checks::robot::collision(&c, &sp.robot, &sp.cell) {
        Some(ch) => {
            g.passed &= !ch.failed();
            g.checks.push(ch);
        }
        None if c.target_joints.is_empty() => {}
        None => g.disabled.push(
            "robot.collision (cell.check_collision = false): the arm, the spindle and the tool holder are not checked against the part, the table and the fixture".into(),
        ),
    }
    let pass_cells = passes::run(input, p, &sp.robot, &sp.cell, &f.pass_feed_mm_s)?;
    if let Some(ch) = checks::robot::passes(&pass_cells, &sp.robot) {
        g.passed &= !ch.failed();
        g.checks.push(ch);
    }
    let program_cycle_time_s =
        program_cycle_time_s + pass_cells.iter().map(|c| c.time_s).sum::<f64>();
    progress.report(Stage::Export, 1.0, "done");
    Ok(ExportOutput {
        gate: g,
        params: p.clone(),
        program_feed_mm_s,
        program_cycle_time_s,
        program_saving_pct,
        cell: c,
        pass_cells,
        seconds: t0.elapsed().as_secs_f64(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_changed_check_limit_is_named_with_its_default() {
        assert!(changed_limits(&CheckParams::default()).is_empty());
        let c = CheckParams {
            max_inlier_rmse_mm: 0.25,
            require_converged: true,
            ..CheckParams::default()
        };
        let v = changed_limits(&c);
        assert_eq!(
            v,
            vec![
                "max_inlier_rmse_mm = 0.25 (default 1.5)".to_string(),
                "require_converged = true (default false)".to_string(),
            ]
        );
    }
}
