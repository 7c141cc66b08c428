//! What the pipeline keeps of each stage: its output as one [`Output`]
//! variant, and the outputs of a run so far ([`Outputs`]), of which a
//! running stage may read only those its row of the stage table lists.

use crate::planner::core::error::{Error, Result};
use crate::planner::core::Stage;
use crate::planner::stages::deform::DeformOutput;
use crate::planner::stages::export::ExportOutput;
use crate::planner::stages::feed::FeedOutput;
use crate::planner::stages::heights::HeightOutput;
use crate::planner::stages::inputs::Inputs;
use crate::planner::stages::path::PathOutput;
use crate::planner::stages::prep::PrepOutput;
use crate::planner::stages::rigid::RigidOutput;
use crate::planner::stages::segment::SegmentOutput;
use std::sync::Arc;

/// One stage's output, as the pipeline keeps it.
#[derive(Clone)]
pub enum Output {
    Inputs(Arc<Inputs>),
    Prep(Arc<PrepOutput>),
    Rigid(Arc<RigidOutput>),
    Segment(Arc<SegmentOutput>),
    Deform(Arc<DeformOutput>),
    Path(Arc<PathOutput>),
    Heights(Arc<HeightOutput>),
    Feed(Arc<FeedOutput>),
    Export(Arc<ExportOutput>),
}

/// A stage's output type: which stage makes it and its [`Output`] variant.
pub trait StageOutput: Sized {
    const STAGE: Stage;
    fn wrap(o: Arc<Self>) -> Output;
    fn unwrap(o: &Output) -> Option<&Arc<Self>>;
}

macro_rules! stage_output {
    ($($ty:ty => $variant:ident),* $(,)?) => {$(
        impl StageOutput for $ty {
            const STAGE: Stage = Stage::$variant;
            fn wrap(o: Arc<Self>) -> Output {
                Output::$variant(o)
            }
            fn unwrap(o: &Output) -> Option<&Arc<Self>> {
                match o {
                    Output::$variant(x) => Some(x),
                    _ => None,
                }
            }
        }
    )*};
}

stage_output!(
    Inputs => Inputs,
    PrepOutput => Prep,
    RigidOutput => Rigid,
    SegmentOutput => Segment,
    DeformOutput => Deform,
    PathOutput => Path,
    HeightOutput => Heights,
    FeedOutput => Feed,
    ExportOutput => Export,
);

/// A stage's kept output under its key.
pub type Slot = Option<(u64, Output)>;

/// The outputs a stage runs on: each upstream stage's key and output,
/// restricted to the stages `readable` (its row's reads). Reading any other
/// is an error naming both stages, so a row cannot leave out what its stage
/// reads.
#[derive(Clone, Default)]
pub struct Outputs {
    slots: [Slot; Stage::ALL.len()],
    reader: Option<(Stage, &'static [Stage])>,
}

impl Outputs {
    /// The outputs of `slots` that `stage` may read (`reads`).
    pub fn for_stage(slots: &[Slot], stage: Stage, reads: &'static [Stage]) -> Self {
        let mut o = Outputs::default();
        for s in reads {
            o.slots[s.index()] = slots[s.index()].clone();
        }
        o.reader = Some((stage, reads));
        o
    }

    /// The same outputs, readable by `stage` as far as `reads` allows.
    pub fn view(&self, stage: Stage, reads: &'static [Stage]) -> Self {
        Outputs::for_stage(&self.slots, stage, reads)
    }

    /// Keeps `o` (under `key`).
    pub fn put<O: StageOutput>(&mut self, key: u64, o: Arc<O>) {
        self.slots[O::STAGE.index()] = Some((key, O::wrap(o)));
    }

    /// The output of the stage that makes `O`.
    pub fn get<O: StageOutput>(&self) -> Result<&Arc<O>> {
        if let Some((reader, reads)) = self.reader {
            if !reads.contains(&O::STAGE) {
                return Err(Error::invalid(format!(
                    "the {reader:?} stage reads the {:?} stage's output, which its row of the stage table does not list",
                    O::STAGE
                )));
            }
        }
        self.slots[O::STAGE.index()]
            .as_ref()
            .and_then(|(_, o)| O::unwrap(o))
            .ok_or_else(|| Error::invalid(format!("no {:?} output to read", O::STAGE)))
    }

    /// The keys of the stages read, but `but`'s, in the row's order (what a
    /// part of the reader's work that does not read `but` is keyed by).
    pub fn keys_but(&self, but: Stage) -> Vec<u64> {
        let reads = self.reader.map_or(&[][..], |(_, r)| r);
        reads
            .iter()
            .filter(|s| **s != but)
            .filter_map(|s| self.slots[s.index()].as_ref().map(|(k, _)| *k))
            .collect()
    }

    /// The keys of the stages read, in the row's order (what the reader's
    /// key is made from).
    pub fn keys(&self) -> Vec<u64> {
        let reads = self.reader.map_or(&[][..], |(_, r)| r);
        reads
            .iter()
            .filter_map(|s| self.slots[s.index()].as_ref().map(|(k, _)| *k))
            .collect()
    }
}
