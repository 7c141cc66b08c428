//! Progress reports and cancellation handed to every long computation, and
//! the [`Stage`] names they report under.

use crate::planner::core::error::{Error, Result};
use serde::Serialize;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

type Sink = Arc<dyn Fn(Task, f64, &str) + Send + Sync>;

/// Progress report and cancel flag handed to every long computation.
#[derive(Clone, Default)]
pub struct Progress {
    cancel: Arc<AtomicBool>,
    sink: Option<Sink>,
}

impl Progress {
    /// Reports nothing, never cancelled (tests, batch use).
    pub fn none() -> Self {
        Progress::default()
    }
    /// Calls `f(task, fraction 0..1, message)` on every report.
    pub fn with_sink(f: impl Fn(Task, f64, &str) + Send + Sync + 'static) -> Self {
        Progress {
            cancel: Arc::default(),
            sink: Some(Arc::new(f)),
        }
    }
    pub fn report(&self, task: impl Into<Task>, fraction: f64, msg: &str) {
        if let Some(s) = &self.sink {
            s(task.into(), fraction.clamp(0.0, 1.0), msg);
        }
    }
    /// Asks the computation to stop at its next check.
    pub fn cancel(&self) {
        self.cancel.store(true, Ordering::Relaxed);
    }
    pub fn is_cancelled(&self) -> bool {
        self.cancel.load(Ordering::Relaxed)
    }
    /// `Err(Cancelled)` once cancel was asked for.
    pub fn check(&self) -> Result<()> {
        if self.is_cancelled() {
            Err(Error::Cancelled)
        } else {
            Ok(())
        }
    }
}

/// The stages, in data-flow order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Stage {
    Inputs,
    Prep,
    Rigid,
    Segment,
    Deform,
    Path,
    Heights,
    Feed,
    Export,
}

impl Stage {
    pub const ALL: [Stage; 9] = [
        Stage::Inputs,
        Stage::Prep,
        Stage::Rigid,
        Stage::Segment,
        Stage::Deform,
        Stage::Path,
        Stage::Heights,
        Stage::Feed,
        Stage::Export,
    ];
    /// The stage's place in the data flow (0 for the inputs).
    pub fn index(self) -> usize {
        self as usize
    }
    pub fn name(self) -> &'static str {
        match self {
            Stage::Inputs => "inputs",
            Stage::Prep => "prep",
            Stage::Rigid => "rigid",
            Stage::Segment => "segment",
            Stage::Deform => "deform",
            Stage::Path => "path",
            Stage::Heights => "heights",
            Stage::Feed => "feed",
            Stage::Export => "export",
        }
    }
}

/// What a progress report is about: a stage, or work beside the stages.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Task {
    Stage(Stage),
    /// Global registration (FPFH + RANSAC).
    Global,
    /// A local registration on its own (`deburr register`).
    Register,
    /// Tolerance variants matched to the scan.
    Variants,
    /// Generating a part with its ground truth.
    Synth,
    /// Planning with every method (the app's comparison).
    Compare,
    /// The viewer's own work (the deviation map).
    View,
}

impl Task {
    pub fn name(self) -> &'static str {
        match self {
            Task::Stage(s) => s.name(),
            Task::Global => "global",
            Task::Register => "register",
            Task::Variants => "variants",
            Task::Synth => "synth",
            Task::Compare => "compare",
            Task::View => "view",
        }
    }
}

impl From<Stage> for Task {
    fn from(s: Stage) -> Self {
        Task::Stage(s)
    }
}

impl std::fmt::Display for Task {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}
