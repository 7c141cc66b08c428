//! The stage table: one row per stage saying which outputs it reads, what
//! it is given of the job (the parameters its key is made from) and how it
//! runs on them. The cache keys ([`super::Pipeline::run`]), which stage an
//! edit invalidates ([`first_changed_stage`]) and the plan of another
//! method ([`super::plan_method`]) are all derived from it. A stage's `run`
//! sees only its row's [`Row::Params`] and the outputs of its
//! [`Row::READS`] ([`Outputs`] refuses any other), so a parameter it reads
//! is in its key by construction: adding one is one edit, to its `Params`.

use crate::planner::core::error::Result;
use crate::planner::core::{Fnv, Progress, Stage};
use crate::planner::model::job::{InputFile, Job, ScanInput};
use crate::planner::model::method::Method;
use crate::planner::model::params::{
    DeformParams, FeedParams, HeightParams, PathParams, PrepParams, RigidParams, SegmentParams,
    VariantParams,
};
use crate::planner::model::tolerance::ToleranceSpec;
use crate::planner::pipeline::outputs::{Outputs, StageOutput};
use crate::planner::stages::deform::{self, DeformInput, DeformOutput};
use crate::planner::stages::export::checks::{self, Check};
use crate::planner::stages::export::{self, ExportInput, ExportOutput, ExportStageParams};
use crate::planner::stages::feed::{self, FeedInput, FeedOutput};
use crate::planner::stages::heights::{self, HeightInput, HeightOutput};
use crate::planner::stages::inputs::Inputs;
use crate::planner::stages::path::{self, PathInput, PathOutput};
use crate::planner::stages::prep::{self, PrepOutput};
use crate::planner::stages::rigid::{self, RigidOutput};
use crate::planner::stages::segment::{self, BaseParams, Located, SegmentBase, SegmentOutput};
use serde::Serialize;
use std::sync::Arc;

/// A stage's row: what it reads.
pub trait Row {
    const STAGE: Stage;
    /// The stages whose outputs its input borrows, in data-flow order.
    const READS: &'static [Stage];
    /// What it is given of the job: its key's parameters.
    type Params: Serialize + PartialEq;
    fn params(job: &Job) -> Self::Params;
}

/// A row the pipeline runs from its outputs (every stage but the inputs,
/// which reads the job's files: [`super::Pipeline`] loads them, and their
/// content hashes join its key).
pub trait RunRow: Row {
    type Output: StageOutput;
    fn run(
        outs: &Outputs,
        p: &Self::Params,
        cache: &mut StageCache,
        progress: &Progress,
    ) -> Result<Self::Output>;
}

/// What a stage keeps between runs besides its output: the segment
/// stage's criterion-independent part ([`SegmentBase`], keyed by the
/// located scan, the picks and [`BaseParams`]), so a `w1` / `w2` / `B_thr`
/// edit re-runs only the segmentation rounds; the export stage's checks
/// that do not read the feeds.
#[derive(Default)]
pub struct StageCache {
    segment_base: Option<(u64, Arc<SegmentBase>)>,
    /// The export stage's plan checks that do not read the feeds
    /// ([`checks::feed_free`]), keyed by every output it reads but the
    /// feed's and its export and check parameters: a feed edit re-runs the
    /// feed-bound checks, the targets' sweep and the arm only.
    export_free: Option<(u64, Vec<Check>)>,
}

/// The key of a stage: the keys of the outputs it reads and its parameters.
pub fn key_of<P: Serialize>(upstream: &[u64], params: &P) -> Result<u64> {
    let h = upstream.iter().fold(Fnv::default(), |h, k| h.u64(*k));
    Ok(h.json(params)?.finish())
}

/// Calls `$m!` with every row after the inputs, in data-flow order: the one
/// list the pipeline's run, [`first_changed_stage`] and the plan of another
/// method go through.
macro_rules! with_rows {
    ($m:ident) => {
        $m!(PrepRow, RigidRow, SegmentRow, DeformRow, PathRow, HeightsRow, FeedRow, ExportRow)
    };
}
pub(crate) use with_rows;

pub struct InputsRow;
impl Row for InputsRow {
    const STAGE: Stage = Stage::Inputs;
    const READS: &'static [Stage] = &[];
    /// The files (the CAD, the scans, the cell's fixture mesh), where the
    /// scans lie, the tolerances, the seed.
    type Params = (
        InputFile,
        Vec<ScanInput>,
        [[f64; 4]; 4],
        ToleranceSpec,
        u64,
        Option<std::path::PathBuf>,
    );
    fn params(job: &Job) -> Self::Params {
        let (cad, scans) = (job.cad.clone(), job.scans.clone());
        (
            cad,
            scans,
            job.t_robot_from_scan,
            job.tolerances.clone(),
            job.seed,
            job.cell.fixture_mesh.clone(),
        )
    }
}

pub struct PrepRow;
impl Row for PrepRow {
    const STAGE: Stage = Stage::Prep;
    const READS: &'static [Stage] = &[Stage::Inputs];
    type Params = (PrepParams, u64);
    fn params(job: &Job) -> Self::Params {
        (job.params.prep.clone(), job.seed)
    }
}
impl RunRow for PrepRow {
    type Output = PrepOutput;
    fn run(o: &Outputs, p: &Self::Params, _: &mut StageCache, pr: &Progress) -> Result<PrepOutput> {
        let inputs = o.get::<Inputs>()?;
        prep::run(&inputs.scan, &inputs.cad, &p.0, p.1, pr)
    }
}

pub struct RigidRow;
impl Row for RigidRow {
    const STAGE: Stage = Stage::Rigid;
    const READS: &'static [Stage] = &[Stage::Prep];
    /// The rigid parameters, the job's voxel (the lengths follow the scan's
    /// sampling: prep's voxel over the job's) and the seed.
    type Params = (RigidParams, f64, u64);
    fn params(job: &Job) -> Self::Params {
        let p = &job.params;
        (p.rigid.clone(), p.prep.voxel_mm, job.seed)
    }
}
impl RunRow for RigidRow {
    type Output = RigidOutput;
    fn run(
        o: &Outputs,
        p: &Self::Params,
        _: &mut StageCache,
        pr: &Progress,
    ) -> Result<RigidOutput> {
        let prep = o.get::<PrepOutput>()?;
        let rp = p.0.scaled(prep.scale(p.1));
        rigid::run(&prep.scan, &prep.cad, prep.voxel_mm, &rp, p.2, pr)
    }
}

pub struct SegmentRow;
impl Row for SegmentRow {
    const STAGE: Stage = Stage::Segment;
    const READS: &'static [Stage] = &[Stage::Inputs, Stage::Prep, Stage::Rigid];
    /// The picks, the segmentation's parameters and the deformation's (the
    /// rounds alternate with TC-NICP), the seed.
    type Params = (Vec<[f64; 3]>, SegmentParams, DeformParams, u64);
    fn params(job: &Job) -> Self::Params {
        let p = &job.params;
        let picks = job.burr_plane_points.clone();
        (picks, p.segment.clone(), p.deform.clone(), job.seed)
    }
}
impl RunRow for SegmentRow {
    type Output = SegmentOutput;
    fn run(
        o: &Outputs,
        p: &Self::Params,
        c: &mut StageCache,
        pr: &Progress,
    ) -> Result<SegmentOutput> {
        let t0 = std::time::Instant::now();
        let (picks, sp, dp, seed) = p;
        let located = Located {
            inputs: o.get()?,
            prep: o.get()?,
            rigid: o.get()?,
        };
        // The base, reused when only the labelling's parameters changed:
        // its key is derived from [`BaseParams`], exactly what it reads.
        let base_params = BaseParams::of(sp, dp, *seed);
        let base_key = key_of(&o.keys(), &(picks, &base_params))?;
        let base = match &c.segment_base {
            Some((k, b)) if *k == base_key => b.clone(),
            _ => {
                c.segment_base = None;
                let b = Arc::new(segment::base(&located, &base_params, pr)?);
                c.segment_base = Some((base_key, b.clone()));
                b
            }
        };
        let exclude_mm = located.prep.voxel_mm;
        segment::run_from(&located, &base, sp, dp, exclude_mm, pr, t0)
    }
}

pub struct DeformRow;
impl Row for DeformRow {
    const STAGE: Stage = Stage::Deform;
    const READS: &'static [Stage] = &[Stage::Inputs, Stage::Prep, Stage::Rigid, Stage::Segment];
    type Params = (DeformParams, VariantParams, Method, u64);
    fn params(job: &Job) -> Self::Params {
        let p = &job.params;
        (p.deform.clone(), p.variants.clone(), job.method, job.seed)
    }
}
impl RunRow for DeformRow {
    type Output = DeformOutput;
    fn run(
        o: &Outputs,
        p: &Self::Params,
        _: &mut StageCache,
        pr: &Progress,
    ) -> Result<DeformOutput> {
        let prep: &PrepOutput = o.get()?;
        let input = DeformInput {
            inputs: o.get()?,
            segment: o.get()?,
            rigid: Some(o.get::<RigidOutput>()?.as_ref()),
            scatter_mm: prep.sampling.map_or(0.0, |s| s.noise_mm),
        };
        deform::run(&input, &p.0, &p.1, p.2, p.3, pr)
    }
}

pub struct PathRow;
impl Row for PathRow {
    const STAGE: Stage = Stage::Path;
    const READS: &'static [Stage] = &[Stage::Inputs, Stage::Segment, Stage::Deform];
    type Params = PathParams;
    fn params(job: &Job) -> Self::Params {
        job.params.path.clone()
    }
}
impl RunRow for PathRow {
    type Output = PathOutput;
    fn run(o: &Outputs, p: &Self::Params, _: &mut StageCache, pr: &Progress) -> Result<PathOutput> {
        let input = PathInput {
            inputs: o.get()?,
            segment: o.get()?,
            deform: o.get()?,
        };
        path::run(&input, p, pr)
    }
}

pub struct HeightsRow;
impl Row for HeightsRow {
    const STAGE: Stage = Stage::Heights;
    const READS: &'static [Stage] = &[Stage::Segment, Stage::Deform, Stage::Path];
    type Params = HeightParams;
    fn params(job: &Job) -> Self::Params {
        job.params.heights.clone()
    }
}
impl RunRow for HeightsRow {
    type Output = HeightOutput;
    fn run(
        o: &Outputs,
        p: &Self::Params,
        _: &mut StageCache,
        pr: &Progress,
    ) -> Result<HeightOutput> {
        let input = HeightInput {
            segment: o.get()?,
            deform: o.get()?,
            path: o.get()?,
        };
        heights::run(&input, p, pr)
    }
}

pub struct FeedRow;
impl Row for FeedRow {
    const STAGE: Stage = Stage::Feed;
    const READS: &'static [Stage] = &[Stage::Path, Stage::Heights];
    type Params = FeedParams;
    fn params(job: &Job) -> Self::Params {
        job.params.feed.clone()
    }
}
impl RunRow for FeedRow {
    type Output = FeedOutput;
    fn run(o: &Outputs, p: &Self::Params, _: &mut StageCache, pr: &Progress) -> Result<FeedOutput> {
        let input = FeedInput {
            path: o.get()?,
            heights: o.get()?,
        };
        feed::run(&input, p, pr)
    }
}

pub struct ExportRow;
impl Row for ExportRow {
    const STAGE: Stage = Stage::Export;
    const READS: &'static [Stage] = &[
        Stage::Inputs,
        Stage::Rigid,
        Stage::Segment,
        Stage::Deform,
        Stage::Path,
        Stage::Heights,
        Stage::Feed,
    ];
    /// Its own parameters, the feed's (the gate's range check), the
    /// checks' thresholds and the robot cell.
    type Params = ExportStageParams;
    fn params(job: &Job) -> Self::Params {
        ExportStageParams::of(job)
    }
}
impl RunRow for ExportRow {
    type Output = ExportOutput;
    fn run(
        o: &Outputs,
        p: &Self::Params,
        c: &mut StageCache,
        pr: &Progress,
    ) -> Result<ExportOutput> {
        let input = ExportInput {
            inputs: o.get()?,
            rigid: o.get()?,
            segment: o.get()?,
            deform: o.get()?,
            path: o.get()?,
            heights: o.get()?,
            feed: o.get()?,
        };
        export::check_params(p)?;
        let free_key = key_of(&o.keys_but(Stage::Feed), &(&p.export, &p.checks))?;
        let free = match &c.export_free {
            Some((k, f)) if *k == free_key => f.clone(),
            _ => {
                c.export_free = None;
                let f = checks::feed_free(&input, &p.export, &p.checks);
                c.export_free = Some((free_key, f.clone()));
                f
            }
        };
        export::run_with(&input, p, free, pr)
    }
}

/// The first stage whose result a change from `old` to `new` invalidates
/// (`None` when nothing the pipeline reads changed): the first row whose
/// parameters differ. The app marks that stage and the ones after it stale
/// until the re-run reaches them.
pub fn first_changed_stage(old: &Job, new: &Job) -> Option<Stage> {
    if InputsRow::params(old) != InputsRow::params(new) {
        return Some(Stage::Inputs);
    }
    macro_rules! first {
        ($($r:ty),*) => {
            $(
                if <$r>::params(old) != <$r>::params(new) {
                    return Some(<$r>::STAGE);
                }
            )*
        };
    }
    with_rows!(first);
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planner::pipeline::outputs::Slot;

    fn job() -> Job {
        let text = std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/assets/demo/demo.deburr.toml"
        ))
        .unwrap();
        toml::from_str(&text).unwrap()
    }

    /// Each row's key parameters, hashed, in stage order.
    fn row_keys(job: &Job) -> Vec<u64> {
        let mut v = vec![key_of(&[], &InputsRow::params(job)).unwrap()];
        macro_rules! keys {
            ($($r:ty),*) => { $( v.push(key_of(&[], &<$r>::params(job)).unwrap()); )* };
        }
        with_rows!(keys);
        v
    }

    #[test]
    fn every_edit_changes_the_key_of_the_first_row_that_reads_it_and_none_before() {
        let base = job();
        type Edit = Box<dyn Fn(&mut Job)>;
        let edits: Vec<(Stage, Edit)> = vec![
            (Stage::Inputs, Box::new(|j| j.seed += 1)),
            (
                Stage::Inputs,
                Box::new(|j| j.t_robot_from_scan[0][3] += 1.0),
            ),
            (Stage::Inputs, Box::new(|j| j.tolerances.profile_mm += 0.1)),
            (Stage::Prep, Box::new(|j| j.params.prep.voxel_mm += 0.1)),
            (Stage::Rigid, Box::new(|j| j.params.rigid.tukey_mm += 0.1)),
            (Stage::Segment, Box::new(|j| j.params.segment.b_thr += 0.1)),
            (Stage::Segment, Box::new(|j| j.params.deform.alpha += 0.1)),
            (
                Stage::Segment,
                Box::new(|j| j.burr_plane_points[0][2] += 0.5),
            ),
            (Stage::Deform, Box::new(|j| j.method = Method::Nicp)),
            (
                Stage::Path,
                Box::new(|j| j.params.path.tool_radius_mm += 0.1),
            ),
            (
                Stage::Heights,
                Box::new(|j| j.params.heights.cell_mm += 0.1),
            ),
            (
                Stage::Feed,
                Box::new(|j| j.params.feed.safety_factor *= 0.9),
            ),
            (
                Stage::Export,
                Box::new(|j| j.params.export.approach_mm += 1.0),
            ),
            (
                Stage::Export,
                Box::new(|j| j.params.checks.min_fitness *= 0.9),
            ),
            (Stage::Export, Box::new(|j| j.robot.check = !j.robot.check)),
        ];
        let k0 = row_keys(&base);
        for (stage, edit) in &edits {
            let mut j = base.clone();
            edit(&mut j);
            assert_eq!(first_changed_stage(&base, &j), Some(*stage));
            let k = row_keys(&j);
            let i = stage.index();
            assert_eq!(k[..i], k0[..i], "{stage:?}: an earlier row's key changed");
            assert_ne!(k[i], k0[i], "{stage:?}: its row's key did not change");
        }
        assert_eq!(first_changed_stage(&base, &base.clone()), None);
    }

    #[test]
    fn a_stage_reads_only_the_outputs_its_row_lists() {
        // The path row does not list the rigid stage: reading its output
        // is refused with both stages named, whatever the slots hold.
        let slots: [Slot; Stage::ALL.len()] = Default::default();
        let outs = Outputs::for_stage(&slots, PathRow::STAGE, PathRow::READS);
        let e = outs.get::<RigidOutput>().expect_err("refused");
        assert!(e.to_string().contains("Path stage reads the Rigid"), "{e}");
        // A listed one that is missing is an error too, not a panic.
        assert!(outs.get::<PathOutput>().is_err());
        assert!(outs.get::<Inputs>().is_err());
    }

    #[test]
    fn the_rows_are_in_data_flow_order_and_read_only_earlier_stages() {
        let mut order = vec![(InputsRow::STAGE, InputsRow::READS)];
        macro_rules! rows {
            ($($r:ty),*) => { $( order.push((<$r>::STAGE, <$r>::READS)); )* };
        }
        with_rows!(rows);
        let stages: Vec<Stage> = order.iter().map(|(s, _)| *s).collect();
        assert_eq!(stages, Stage::ALL);
        for (s, reads) in order {
            assert!(reads.iter().all(|r| *r < s), "{s:?} reads {reads:?}");
            assert!(reads.windows(2).all(|w| w[0] < w[1]), "{s:?}: {reads:?}");
        }
    }
}
