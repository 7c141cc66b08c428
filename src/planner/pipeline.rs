//! The pipeline: the stages (ARCHITECTURE.md, "Data flow") as typed functions
//! `fn(&Input, &Params, &Progress) -> Result<Output>`, and a [`Pipeline`] that
//! caches each stage's output under the hash of its inputs and parameters, so
//! a change re-runs only the stages after it. The CLI and the GUI both drive
//! this; neither re-implements a step.

use crate::planner::core::error::{Error, Result};
use crate::planner::core::{Fnv, Progress, Stage};
use crate::planner::model::job::Job;
use crate::planner::model::params::*;
use crate::planner::stages::inputs::{run_inputs, Inputs};
use serde::Serialize;
use std::sync::Arc;

pub use crate::planner::stages::prep::PrepOutput;
pub use crate::planner::stages::rigid::RigidOutput;

/// Stitching, voxel downsampling, outlier removal, normals; the CAD's
/// reference cloud (`prep::run`).
pub fn run_prep(i: &Inputs, p: &(PrepParams, u64), progress: &Progress) -> Result<PrepOutput> {
    crate::planner::stages::prep::run(&i.scan, &i.cad, &p.0, p.1, progress)
}

/// FPFH + RANSAC, then robust ICP / GICP (`register::rigid::run`).
pub fn run_rigid(
    i: &PrepOutput,
    p: &(RigidParams, f64, u64),
    progress: &Progress,
) -> Result<RigidOutput> {
    crate::planner::stages::rigid::run(&i.scan, &i.cad, p.1, &p.0, p.2, progress)
}
pub use crate::planner::stages::deform::DeformOutput;
pub use crate::planner::stages::segment::{Located, SegmentOutput};

/// Band + B-score burr segmentation alternating with TC-NICP
/// (`burr::run`). Params: segment, deform, the prep voxel (mm), the seed.
pub fn run_segment(
    l: &Located,
    p: &(SegmentParams, DeformParams, f64, u64),
    progress: &Progress,
) -> Result<SegmentOutput> {
    crate::planner::stages::segment::run(l, &p.0, &p.1, p.2, p.3, progress)
}

/// Rigid / NICP / TC-NICP deformation of the template to the non-burr
/// points, and the tolerance variants and the hybrid when the job's method
/// is one of those (`deform::stage::run`). Params: deform, variants, the
/// method, the seed.
pub fn run_deform(
    s: &Arc<SegmentOutput>,
    p: &(
        DeformParams,
        crate::planner::model::params::VariantParams,
        crate::planner::model::method::Method,
        u64,
    ),
    progress: &Progress,
) -> Result<DeformOutput> {
    crate::planner::stages::deform::run(s, &p.0, &p.1, p.2, p.3, progress)
}
pub use crate::planner::stages::export::ExportOutput;
pub use crate::planner::stages::feed::FeedOutput;
pub use crate::planner::stages::heights::HeightOutput;
pub use crate::planner::stages::path::PathOutput;

/// Plane ∩ adapted CAD contour, tool offset, spline (`path::run`).
pub fn run_path(d: &Arc<DeformOutput>, p: &PathParams, progress: &Progress) -> Result<PathOutput> {
    crate::planner::stages::path::run(d, p, progress)
}
/// Burr height by grid dilation layers (`heights::run`).
pub fn run_heights(
    path: &Arc<PathOutput>,
    p: &HeightParams,
    progress: &Progress,
) -> Result<HeightOutput> {
    crate::planner::stages::heights::run(path, p, progress)
}
/// Feed rate from the depth table, acceleration-limited (`feed::run`).
pub fn run_feed(h: &Arc<HeightOutput>, p: &FeedParams, progress: &Progress) -> Result<FeedOutput> {
    crate::planner::stages::feed::run(h, p, progress)
}
/// The export gate and the program's feeds (`export::run`); the feed
/// parameters come along for the gate's range check.
pub fn run_export(
    f: &Arc<FeedOutput>,
    p: &(ExportParams, FeedParams),
    progress: &Progress,
) -> Result<ExportOutput> {
    crate::planner::stages::export::run(f, p, progress)
}

/// The outcome of one stage in a pipeline run.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(rename_all = "snake_case", tag = "status")]
pub enum StageStatus {
    /// Computed in this run, taking `seconds`.
    Ran {
        seconds: f64,
    },
    /// Reused from the cache (inputs and parameters unchanged).
    Cached,
    Failed {
        message: String,
    },
    /// Not reached because an earlier stage stopped.
    Skipped,
}

type Slot<T> = Option<(u64, Arc<T>)>;

/// Runs the stages and caches their outputs by input + parameter hash.
#[derive(Default)]
pub struct Pipeline {
    pub inputs: Slot<Inputs>,
    pub prep: Slot<PrepOutput>,
    pub rigid: Slot<RigidOutput>,
    pub segment: Slot<SegmentOutput>,
    /// What the segment stage reads that the burr criterion does not change
    /// (`burr::SegmentBase`): kept so that a `w1` / `w2` / `B_thr` edit
    /// re-runs only the segmentation rounds.
    pub segment_base: Slot<crate::planner::stages::segment::SegmentBase>,
    pub deform: Slot<DeformOutput>,
    pub path: Slot<PathOutput>,
    pub heights: Slot<HeightOutput>,
    pub feed: Slot<FeedOutput>,
    pub export: Slot<ExportOutput>,
    files: FileHashes,
}

/// One stage: reuse the slot when its key matches, else run and store.
fn step<I, P: Serialize, O>(
    slot: &mut Slot<O>,
    upstream: u64,
    input: &I,
    params: &P,
    progress: &Progress,
    f: impl FnOnce(&I, &P, &Progress) -> Result<O>,
) -> (Option<(u64, Arc<O>)>, StageStatus) {
    let key = match Fnv::default().u64(upstream).json(params) {
        Ok(h) => h.finish(),
        Err(e) => {
            *slot = None;
            let message = e.to_string();
            return (None, StageStatus::Failed { message });
        }
    };
    if let Some((k, out)) = slot {
        if *k == key {
            return (Some((key, out.clone())), StageStatus::Cached);
        }
    }
    let t0 = std::time::Instant::now();
    match f(input, params, progress) {
        Ok(o) => {
            let o = Arc::new(o);
            *slot = Some((key, o.clone()));
            (
                Some((key, o)),
                StageStatus::Ran {
                    seconds: t0.elapsed().as_secs_f64(),
                },
            )
        }
        Err(e) => {
            *slot = None;
            (
                None,
                StageStatus::Failed {
                    message: e.to_string(),
                },
            )
        }
    }
}

/// Hash of everything the inputs stage reads from the files: the job's
/// input section and the bytes of every input file. The burr-plane picks are
/// not in it: a new pick re-runs the segmentation and what follows, not the
/// loading, stitching and registration (see [`Pipeline::run`]).
pub fn inputs_key(job: &Job) -> Result<u64> {
    inputs_key_cached(job, &mut FileHashes::default())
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
        let bytes = std::fs::read(p).map_err(|e| Error::io(p, e))?;
        let h = Fnv::default()
            .u64(bytes.len() as u64)
            .bytes(&bytes)
            .finish();
        self.0.insert(p.to_path_buf(), (len, mtime, h));
        Ok(h)
    }
}

fn inputs_key_cached(job: &Job, files: &mut FileHashes) -> Result<u64> {
    let mut h = Fnv::default()
        .json(&job.cad)?
        .json(&job.scans)?
        .json(&job.t_robot_from_scan)?
        .json(&job.tolerances)?
        .u64(job.seed);
    for p in std::iter::once(&job.cad.path).chain(job.scans.iter().map(|s| &s.path)) {
        h = h.u64(files.hash(p)?);
    }
    Ok(h.finish())
}

impl Pipeline {
    pub fn new() -> Self {
        Self::default()
    }

    /// Runs every stage up to `last`, reusing cached outputs. Returns each
    /// stage's status; stops at the first stage that fails.
    pub fn run(
        &mut self,
        job: &Job,
        last: Stage,
        progress: &Progress,
    ) -> Vec<(Stage, StageStatus)> {
        let mut out = Vec::new();
        let key = match inputs_key_cached(job, &mut self.files) {
            Ok(k) => k,
            Err(e) => {
                out.push((
                    Stage::Inputs,
                    StageStatus::Failed {
                        message: e.to_string(),
                    },
                ));
                return finish(out, last);
            }
        };
        let inputs = match &self.inputs {
            Some((k, v)) if *k == key => {
                out.push((Stage::Inputs, StageStatus::Cached));
                v.clone()
            }
            _ => {
                let t0 = std::time::Instant::now();
                match run_inputs(job, progress) {
                    Ok(v) => {
                        let v = Arc::new(v);
                        self.inputs = Some((key, v.clone()));
                        out.push((
                            Stage::Inputs,
                            StageStatus::Ran {
                                seconds: t0.elapsed().as_secs_f64(),
                            },
                        ));
                        v
                    }
                    Err(e) => {
                        self.inputs = None;
                        out.push((
                            Stage::Inputs,
                            StageStatus::Failed {
                                message: e.to_string(),
                            },
                        ));
                        return finish(out, last);
                    }
                }
            }
        };
        // The picks and their plane come from the job, not the files.
        let inputs = if inputs.picks == job.picks() {
            inputs
        } else {
            match job.burr_plane() {
                Ok((plane, rms)) => {
                    let mut i = (*inputs).clone();
                    i.picks = job.picks();
                    i.burr_plane = plane;
                    i.burr_plane_rms_mm = rms;
                    let i = Arc::new(i);
                    self.inputs = Some((key, i.clone()));
                    i
                }
                Err(e) => {
                    out.pop();
                    out.push((
                        Stage::Inputs,
                        StageStatus::Failed {
                            message: e.to_string(),
                        },
                    ));
                    return finish(out, last);
                }
            }
        };
        let p = &job.params;
        macro_rules! chain {
            ($prev:expr, $slot:ident, $stage:expr, $params:expr, $f:expr) => {{
                if out.last().map_or(false, |(s, _)| *s >= last) {
                    return finish(out, last);
                }
                let (k0, input) = $prev;
                let (res, st) = step(&mut self.$slot, k0, &*input, $params, progress, $f);
                out.push(($stage, st));
                match res {
                    Some(r) => r,
                    None => return finish(out, last),
                }
            }};
        }
        let prep = chain!(
            (key, inputs.clone()),
            prep,
            Stage::Prep,
            &(p.prep.clone(), job.seed),
            run_prep
        );
        let prep_out = prep.1.clone();
        let rigid = chain!(
            prep,
            rigid,
            Stage::Rigid,
            &(p.rigid.clone(), p.prep.voxel_mm, job.seed),
            run_rigid
        );
        let located = Arc::new(Located {
            inputs: inputs.clone(),
            prep: prep_out,
            rigid: rigid.1.clone(),
        });
        let base_slot = &mut self.segment_base;
        let base_key = Fnv::default()
            .u64(rigid.0)
            .json(&crate::planner::stages::segment::base_key(
                &p.segment, &p.deform, job.seed,
            ))
            .and_then(|h| h.json(&job.burr_plane_points))
            .map(Fnv::finish);
        let seg = chain!(
            (rigid.0, located),
            segment,
            Stage::Segment,
            &(
                p.segment.clone(),
                p.deform.clone(),
                p.prep.voxel_mm,
                job.seed,
                &job.burr_plane_points
            ),
            |l: &Located,
             p: &(SegmentParams, DeformParams, f64, u64, &Vec<[f64; 3]>),
             pr: &Progress| {
                let t0 = std::time::Instant::now();
                let base_key = base_key?;
                let base = match base_slot {
                    Some((k, b)) if *k == base_key => b.clone(),
                    _ => {
                        *base_slot = None;
                        let b = Arc::new(crate::planner::stages::segment::base(
                            l, &p.0, &p.1, p.3, pr,
                        )?);
                        *base_slot = Some((base_key, b.clone()));
                        b
                    }
                };
                crate::planner::stages::segment::run_from(&base, &p.0, &p.1, p.2, pr, t0)
            }
        );
        let def = chain!(
            (seg.0, Arc::new(seg.1)),
            deform,
            Stage::Deform,
            &(p.deform.clone(), p.variants.clone(), job.method, job.seed),
            run_deform
        );
        let path = chain!(
            (def.0, Arc::new(def.1)),
            path,
            Stage::Path,
            &p.path,
            run_path
        );
        let h = chain!(
            (path.0, Arc::new(path.1)),
            heights,
            Stage::Heights,
            &p.heights,
            run_heights
        );
        let feed = chain!((h.0, Arc::new(h.1)), feed, Stage::Feed, &p.feed, run_feed);
        let _ = chain!(
            (feed.0, Arc::new(feed.1)),
            export,
            Stage::Export,
            &(p.export.clone(), p.feed.clone()),
            run_export
        );
        finish(out, last)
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

/// The first stage whose result a change from `old` to `new` invalidates
/// (`None` when nothing the pipeline reads changed): the app marks that
/// stage and the ones after it stale until the re-run reaches them.
pub fn first_changed_stage(old: &Job, new: &Job) -> Option<Stage> {
    let (a, b) = (&old.params, &new.params);
    if old.cad != new.cad
        || old.scans != new.scans
        || old.t_robot_from_scan != new.t_robot_from_scan
        || old.tolerances != new.tolerances
        || old.seed != new.seed
    {
        Some(Stage::Inputs)
    } else if a.prep != b.prep {
        Some(Stage::Prep)
    } else if a.rigid != b.rigid {
        Some(Stage::Rigid)
    } else if a.segment != b.segment
        || a.deform != b.deform
        || old.burr_plane_points != new.burr_plane_points
    {
        // The segmentation alternates with TC-NICP: it reads the deform
        // parameters too.
        Some(Stage::Segment)
    } else if a.variants != b.variants || old.method != new.method {
        Some(Stage::Deform)
    } else if a.path != b.path {
        Some(Stage::Path)
    } else if a.heights != b.heights {
        Some(Stage::Heights)
    } else if a.feed != b.feed {
        Some(Stage::Feed)
    } else if a.export != b.export {
        Some(Stage::Export)
    } else {
        None
    }
}

/// Path → heights → feed → export for method `m` of a deform result (which
/// must hold that method's result: all five when it ran as `hybrid`). The
/// evaluation and the app's method comparison plan every method from one
/// deform run through this; the plan is the same `deburr plan` makes with
/// that method.
pub fn plan_method(
    d: &DeformOutput,
    m: crate::planner::model::method::Method,
    p: &Params,
    progress: &Progress,
) -> Result<Arc<ExportOutput>> {
    if d.get(m).is_none() {
        return Err(Error::invalid(format!(
            "no {m:?} result in this deformation (run the deform stage with the hybrid method for all five)"
        )));
    }
    let dm = Arc::new(d.with_selected(m));
    let path = Arc::new(run_path(&dm, &p.path, progress)?);
    let h = Arc::new(run_heights(&path, &p.heights, progress)?);
    let f = Arc::new(run_feed(&h, &p.feed, progress)?);
    Ok(Arc::new(run_export(
        &f,
        &(p.export.clone(), p.feed.clone()),
        progress,
    )?))
}
