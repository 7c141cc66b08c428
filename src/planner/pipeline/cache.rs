//! The pipeline: runs the stages in the order of the stage table
//! ([`super::table`]) and keeps each one's output in a slot indexed by
//! [`Stage`], under a key made of the keys of the outputs the stage reads
//! and of the parameters it is given, so an edit re-runs only the stages
//! that read what changed.

use crate::planner::core::error::{Error, Result};
use crate::planner::core::{Fnv, Progress, Stage};
use crate::planner::model::budget;
use crate::planner::model::job::Job;
use crate::planner::pipeline::check::{budget_figures, check_params};
use crate::planner::pipeline::outputs::{Output, Outputs, Slot, StageOutput};
use crate::planner::pipeline::plan::Plan;
use crate::planner::pipeline::table::{
    key_of, with_rows, DeformRow, ExportRow, FeedRow, HeightsRow, InputsRow, PathRow, PrepRow,
    RigidRow, Row, RunRow, SegmentRow, StageCache,
};
use crate::planner::stages::deform::DeformOutput;
use crate::planner::stages::export::ExportOutput;
use crate::planner::stages::feed::FeedOutput;
use crate::planner::stages::heights::HeightOutput;
use crate::planner::stages::inputs::{run_inputs, Inputs};
use crate::planner::stages::path::PathOutput;
use crate::planner::stages::prep::PrepOutput;
use crate::planner::stages::rigid::RigidOutput;
use crate::planner::stages::segment::SegmentOutput;
use serde::Serialize;
use std::sync::Arc;

/// The outcome of one stage in a pipeline run.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(rename_all = "snake_case", tag = "status")]
pub enum StageStatus {
    /// Computed in this run, taking `seconds`.
    Ran {
        seconds: f64,
    },
    /// Reused from the cache (what it reads unchanged).
    Cached,
    Failed {
        message: String,
    },
    /// Not reached because an earlier stage stopped.
    Skipped,
    /// Waits for the operator (picks, a pick across the part): not a
    /// failure, but nothing after it runs.
    Waiting {
        message: String,
    },
}

impl StageStatus {
    /// A stage stopped by `e`: waiting where `e` asks the operator for
    /// something, failed otherwise.
    pub fn of_error(e: &Error) -> StageStatus {
        let message = e.to_string();
        match e {
            Error::Waiting(_) => StageStatus::Waiting { message },
            _ => StageStatus::Failed { message },
        }
    }

    /// The message of a stage that stopped (failed or waiting).
    pub fn stopped(&self) -> Option<&str> {
        match self {
            StageStatus::Failed { message } | StageStatus::Waiting { message } => Some(message),
            _ => None,
        }
    }
}

/// Runs the stages and keeps each output under its key.
#[derive(Default)]
pub struct Pipeline {
    slots: [Slot; Stage::ALL.len()],
    /// What a stage keeps besides its output (the segment stage's base).
    cache: StageCache,
    files: FileHashes,
}

/// One stage: reuse the slot when its key matches, else run `f` and store.
fn step<O: StageOutput>(
    slot: &mut Slot,
    key: Result<u64>,
    out: &mut Vec<(Stage, StageStatus)>,
    f: impl FnOnce() -> Result<O>,
) -> Option<(u64, Arc<O>)> {
    let failed = |slot: &mut Slot, out: &mut Vec<_>, e: Error| {
        *slot = None;
        out.push((O::STAGE, StageStatus::of_error(&e)));
        None
    };
    let key = match key {
        Ok(k) => k,
        Err(e) => return failed(slot, out, e),
    };
    if let Some((k, o)) = slot.as_ref() {
        if let Some(o) = O::unwrap(o).filter(|_| *k == key) {
            out.push((O::STAGE, StageStatus::Cached));
            return Some((key, o.clone()));
        }
    }
    let t0 = std::time::Instant::now();
    match f() {
        Ok(o) => {
            let o = Arc::new(o);
            *slot = Some((key, O::wrap(o.clone())));
            let seconds = t0.elapsed().as_secs_f64();
            out.push((O::STAGE, StageStatus::Ran { seconds }));
            Some((key, o))
        }
        Err(e) => failed(slot, out, e),
    }
}

/// Content hashes of input files, reused while a file's length and
/// modification time are unchanged (the app re-runs the pipeline on every
/// parameter edit; re-reading megabytes of scan each time would cost more
/// than the downstream stages).
#[derive(Default)]
pub struct FileHashes(
    std::collections::HashMap<std::path::PathBuf, (u64, Option<std::time::SystemTime>, u64)>,
);

impl FileHashes {
    fn hash(&mut self, p: &std::path::Path) -> Result<u64> {
        let meta = std::fs::metadata(p).map_err(|e| Error::io(p, e))?;
        let (len, mtime) = (meta.len(), meta.modified().ok());
        if let Some(&(l, m, h)) = self.0.get(p) {
            if l == len && m == mtime && mtime.is_some() {
                return Ok(h);
            }
        }
        // In blocks: a scan larger than memory is hashed in bounded memory.
        let mut f = std::fs::File::open(p).map_err(|e| Error::io(p, e))?;
        let mut buf = vec![0u8; 1 << 23];
        let mut hasher = Fnv::default().u64(len);
        loop {
            let n = std::io::Read::read(&mut f, &mut buf).map_err(|e| Error::io(p, e))?;
            if n == 0 {
                break;
            }
            hasher = hasher.bytes(&buf[..n]);
        }
        let h = hasher.finish();
        self.0.insert(p.to_path_buf(), (len, mtime, h));
        Ok(h)
    }
}

/// Hash of everything the inputs stage reads from the files: its row's
/// parameters (the job's input section) and the bytes of every input file.
/// The burr-plane picks are not in it: a new pick re-runs the segmentation
/// and what follows, not the loading, stitching and registration (see
/// [`Pipeline::run`]).
fn inputs_key_cached(job: &Job, files: &mut FileHashes) -> Result<u64> {
    let mut h = Fnv::default().json(&InputsRow::params(job))?;
    for p in std::iter::once(&job.cad.path).chain(job.scans.iter().map(|s| &s.path)) {
        h = h.u64(files.hash(p)?);
    }
    Ok(h.finish())
}

impl Pipeline {
    pub fn new() -> Self {
        Self::default()
    }

    /// The key of `stage`'s kept output, if any.
    pub fn key(&self, stage: Stage) -> Option<u64> {
        self.slots[stage.index()].as_ref().map(|(k, _)| *k)
    }

    /// The kept output of the stage that makes `O`.
    pub fn get<O: StageOutput>(&self) -> Option<&Arc<O>> {
        self.slots[O::STAGE.index()]
            .as_ref()
            .and_then(|(_, o)| O::unwrap(o))
    }
    pub fn inputs(&self) -> Option<&Arc<Inputs>> {
        self.get()
    }
    pub fn prep(&self) -> Option<&Arc<PrepOutput>> {
        self.get()
    }
    pub fn rigid(&self) -> Option<&Arc<RigidOutput>> {
        self.get()
    }
    pub fn segment(&self) -> Option<&Arc<SegmentOutput>> {
        self.get()
    }
    pub fn deform(&self) -> Option<&Arc<DeformOutput>> {
        self.get()
    }
    pub fn path(&self) -> Option<&Arc<PathOutput>> {
        self.get()
    }
    pub fn heights(&self) -> Option<&Arc<HeightOutput>> {
        self.get()
    }
    pub fn feed(&self) -> Option<&Arc<FeedOutput>> {
        self.get()
    }
    pub fn export(&self) -> Option<&Arc<ExportOutput>> {
        self.get()
    }

    /// The plan of the last run that reached the export stage.
    pub fn plan(&self) -> Option<Plan> {
        Plan::from_outputs(&Outputs::for_stage(&self.slots, Stage::Export, &Stage::ALL)).ok()
    }

    /// The inputs stage, with the job's picks and their plane (which are not
    /// in its key: they come from the job, not the files).
    fn run_inputs(
        &mut self,
        job: &Job,
        progress: &Progress,
        out: &mut Vec<(Stage, StageStatus)>,
    ) -> Option<(u64, Arc<Inputs>)> {
        let key = inputs_key_cached(job, &mut self.files);
        let slot = &mut self.slots[Stage::Inputs.index()];
        let (key, mut inputs) = step(slot, key, out, || run_inputs(job, progress))?;
        // A file touched but not changed (same content, the key): its pin
        // takes the new time, so the app does not go on calling it changed.
        if let Some(i) = inputs.with_times_now() {
            inputs = Arc::new(i);
            *slot = Some((key, Output::Inputs(inputs.clone())));
        }
        if inputs.picks == job.picks() {
            return Some((key, inputs));
        }
        match crate::planner::stages::inputs::picked_plane(job) {
            Ok((plane, rms)) => {
                let mut i = (*inputs).clone();
                i.picks = job.picks();
                i.burr_plane = plane;
                i.burr_plane_rms_mm = rms;
                let i = Arc::new(i);
                *slot = Some((key, Output::Inputs(i.clone())));
                Some((key, i))
            }
            Err(e) => {
                out.pop();
                out.push((Stage::Inputs, StageStatus::of_error(&e)));
                None
            }
        }
    }

    /// Runs every stage up to `last` that is stale, reusing the rest (each
    /// row of the stage table in turn, [`RunRow`]). Returns each stage's
    /// status; stops at the first stage that fails.
    pub fn run(
        &mut self,
        job: &Job,
        last: Stage,
        progress: &Progress,
    ) -> Vec<(Stage, StageStatus)> {
        let mut out = Vec::new();
        let Some((_, inputs)) = self.run_inputs(job, progress, &mut out) else {
            return finish(out, last);
        };
        // Every parameter's range, and every size parameter against the
        // machine, before any stage works.
        if last > Stage::Inputs {
            if let Err((stage, message)) = check_params(job)
                .and_then(|()| {
                    let p = &job.params;
                    budget::check(p, &budget_figures(&inputs), budget::memory_budget())
                })
                .or_else(|(s, m)| if s <= last { Err((s, m)) } else { Ok(()) })
            {
                for s in Stage::ALL
                    .iter()
                    .filter(|s| **s > Stage::Inputs && **s < stage)
                {
                    out.push((*s, StageStatus::Skipped));
                }
                out.push((stage, StageStatus::Failed { message }));
                return finish(out, last);
            }
        }
        macro_rules! run_rows {
            ($($r:ty),*) => {
                $(
                    if !self.run_row::<$r>(job, last, progress, &mut out) {
                        return finish(out, last);
                    }
                )*
            };
        }
        with_rows!(run_rows);
        finish(out, last)
    }

    /// One row: its key from its reads' keys and its parameters; the kept
    /// output when the key matches, else the stage run. `false`: stop (the
    /// last stage asked for was reached, or this one failed).
    fn run_row<R: RunRow>(
        &mut self,
        job: &Job,
        last: Stage,
        progress: &Progress,
        out: &mut Vec<(Stage, StageStatus)>,
    ) -> bool {
        if out.last().is_some_and(|(s, _)| *s >= last) {
            return false;
        }
        let outs = Outputs::for_stage(&self.slots, R::STAGE, R::READS);
        let params = R::params(job);
        let key = key_of(&outs.keys(), &params);
        let cache = &mut self.cache;
        let slot = &mut self.slots[R::STAGE.index()];
        step(slot, key, out, || R::run(&outs, &params, cache, progress)).is_some()
    }
}

/// Marks the stages after the last one reached (up to `last`) as skipped.
fn finish(mut out: Vec<(Stage, StageStatus)>, last: Stage) -> Vec<(Stage, StageStatus)> {
    let reached = out.len();
    for s in Stage::ALL.iter().skip(reached).filter(|s| **s <= last) {
        out.push((*s, StageStatus::Skipped));
    }
    out
}
