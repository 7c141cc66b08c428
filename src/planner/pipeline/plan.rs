//! A plan: the outputs a program is made from, and the plan of another
//! method from one deform run ([`plan_method`]).

use crate::planner::core::error::{Error, Result};
use crate::planner::core::{Progress, Stage};
use crate::planner::model::job::Job;
use crate::planner::model::method::Method;
use crate::planner::pipeline::outputs::Outputs;
use crate::planner::pipeline::table::{
    with_rows, DeformRow, ExportRow, FeedRow, HeightsRow, PathRow, PrepRow, RigidRow, Row, RunRow,
    SegmentRow, StageCache,
};
use crate::planner::stages::deform::DeformOutput;
use crate::planner::stages::export::{self, ExportInput, ExportOutput, Written};
use crate::planner::stages::feed::FeedOutput;
use crate::planner::stages::heights::HeightOutput;
use crate::planner::stages::inputs::Inputs;
use crate::planner::stages::path::PathOutput;
use crate::planner::stages::rigid::RigidOutput;
use crate::planner::stages::segment::SegmentOutput;
use std::sync::Arc;

/// A plan: the outputs a program is made from, shared.
#[derive(Clone)]
pub struct Plan {
    pub inputs: Arc<Inputs>,
    pub rigid: Arc<RigidOutput>,
    pub segment: Arc<SegmentOutput>,
    pub deform: Arc<DeformOutput>,
    pub path: Arc<PathOutput>,
    pub heights: Arc<HeightOutput>,
    pub feed: Arc<FeedOutput>,
    pub export: Arc<ExportOutput>,
}

impl Plan {
    /// The plan in `outs` (every output a program is made from).
    pub fn from_outputs(outs: &Outputs) -> Result<Plan> {
        Ok(Plan {
            inputs: outs.get::<Inputs>()?.clone(),
            rigid: outs.get::<RigidOutput>()?.clone(),
            segment: outs.get::<SegmentOutput>()?.clone(),
            deform: outs.get::<DeformOutput>()?.clone(),
            path: outs.get::<PathOutput>()?.clone(),
            heights: outs.get::<HeightOutput>()?.clone(),
            feed: outs.get::<FeedOutput>()?.clone(),
            export: outs.get::<ExportOutput>()?.clone(),
        })
    }

    /// The cycle time and the saving against the constant feed, s and %: the
    /// program's (its feeds as written, rounded down to 0.1 mm/s), the one
    /// figure the app's panels, the comparison, the report and the program
    /// header show.
    pub fn cycle_time(&self) -> (f64, f64) {
        (
            self.export.program_cycle_time_s,
            self.export.program_saving_pct,
        )
    }

    /// What the export stage and the program writers read.
    pub fn export_input(&self) -> ExportInput<'_> {
        ExportInput {
            inputs: &self.inputs,
            rigid: &self.rigid,
            segment: &self.segment,
            deform: &self.deform,
            path: &self.path,
            heights: &self.heights,
            feed: &self.feed,
        }
    }
    /// The plan in a few lines (terminal, app panel).
    pub fn summary_lines(&self) -> Vec<String> {
        export::summary_lines(&self.export_input(), &self.export)
    }
    /// `trajectory.csv`.
    pub fn trajectory_csv(&self) -> String {
        export::trajectory_csv(&self.export_input(), &self.export)
    }
    /// `report.json`.
    pub fn report_json(&self) -> serde_json::Value {
        export::report_json(&self.export_input(), &self.export)
    }
    /// The program, `trajectory.csv` and `report.json` (or only the
    /// report, with every reason, when the gate refused and not `force`)
    /// into the run folder ([`export::write_outputs`]).
    pub fn write_outputs(
        &self,
        folder: &mut crate::planner::io::RunFolder,
        date: &str,
        force: bool,
    ) -> Result<Written> {
        export::write_outputs(folder, &self.export_input(), &self.export, date, force)
    }
}

/// The stages after the deformation, for method `m` of a deform result
/// (which must hold that method's result: all five when it ran as
/// `hybrid`): every row of the stage table after the deform stage, run on
/// the given outputs. The evaluation and the app's method comparison plan
/// every method from one deform run through this; the plan is the same
/// `deburr plan` makes with that method.
pub fn plan_method(
    inputs: &Arc<Inputs>,
    rigid: &Arc<RigidOutput>,
    segment: &Arc<SegmentOutput>,
    d: &DeformOutput,
    m: Method,
    job: &Job,
    progress: &Progress,
) -> Result<Plan> {
    if d.get(m).is_none() {
        return Err(Error::invalid(format!(
            "no {m:?} result in this deformation (run the deform stage with the hybrid method for all five)"
        )));
    }
    let mut outs = Outputs::default();
    outs.put(0, inputs.clone());
    outs.put(0, rigid.clone());
    outs.put(0, segment.clone());
    outs.put(0, Arc::new(d.with_selected(m)));
    let mut cache = StageCache::default();
    macro_rules! after_deform {
        ($($r:ty),*) => {
            $(
                if <$r>::STAGE > Stage::Deform {
                    let o = <$r>::run(
                        &outs.view(<$r>::STAGE, <$r>::READS),
                        &<$r>::params(job),
                        &mut cache,
                        progress,
                    )?;
                    outs.put(0, Arc::new(o));
                }
            )*
        };
    }
    with_rows!(after_deform);
    Plan::from_outputs(&outs)
}
