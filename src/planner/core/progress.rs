//! Progress reports and cancellation handed to every long computation, and
//! the [`Stage`] names they report under.

use crate::planner::core::error::{Error, Result};
use serde::Serialize;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

type Sink = Arc<dyn Fn(&str, f64, &str) + Send + Sync>;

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
    /// Calls `f(stage, fraction 0..1, message)` on every report.
    pub fn with_sink(f: impl Fn(&str, f64, &str) + Send + Sync + 'static) -> Self {
        Progress {
            cancel: Arc::default(),
            sink: Some(Arc::new(f)),
        }
    }
    pub fn report(&self, stage: &str, fraction: f64, msg: &str) {
        if let Some(s) = &self.sink {
            s(stage, fraction.clamp(0.0, 1.0), msg);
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
