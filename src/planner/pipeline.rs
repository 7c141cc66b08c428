//! The pipeline: DESIGN.md §2's stages as typed functions
//! `fn(&Input, &Params, &Progress) -> Result<Output>`, and a [`Pipeline`] that
//! caches each stage's output under the hash of its inputs and parameters, so
//! a change re-runs only the stages after it. The CLI and the GUI both drive
//! this; neither re-implements a step.

use crate::planner::cloud::PointCloud;
use crate::planner::error::{Error, Result};
use crate::planner::io::{self, Loaded};
use crate::planner::job::Job;
use crate::planner::math::{iso_from_rows, Plane, Point3};
use crate::planner::mesh::TriMesh;
use crate::planner::params::*;
use crate::planner::tolerance::ToleranceSpec;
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

/// What the inputs stage loaded: everything in mm, the scan in the robot frame.
#[derive(Debug, Clone)]
pub struct Inputs {
    /// Nominal CAD, part frame.
    pub cad: TriMesh,
    pub cad_file: FileSummary,
    /// All scans merged in the robot frame (view index per point).
    pub scan: PointCloud,
    pub scan_files: Vec<FileSummary>,
    /// Clicked burr-plane points, robot frame.
    pub picks: Vec<Point3>,
    /// Least-squares plane through the picks and the picks' RMS distance to it.
    pub burr_plane: Plane,
    pub burr_plane_rms_mm: f64,
    pub tolerances: ToleranceSpec,
}

/// How one input file was read.
#[derive(Debug, Clone, Serialize)]
pub struct FileSummary {
    pub path: String,
    pub format: String,
    pub units: String,
    pub units_note: String,
    pub count: usize,
    pub notes: Vec<String>,
}

impl FileSummary {
    fn of<T>(l: &Loaded<T>, count: usize) -> Self {
        FileSummary {
            path: l.path.display().to_string(),
            format: l.format.name().into(),
            units: l.units.name().into(),
            units_note: l.units_note.clone(),
            count,
            notes: l.notes.clone(),
        }
    }
}

/// Loads the job's files, converts units, puts every scan in the robot frame
/// and fits the burr plane to the picks.
pub fn run_inputs(job: &Job, progress: &Progress) -> Result<Inputs> {
    progress.report("inputs", 0.0, "loading CAD");
    let cad = io::load_mesh(&job.cad.path, job.cad.units)?;
    let bbox = cad.data.aabb();
    job.tolerances.validate(bbox.as_ref()).map_err(|e| {
        Error::invalid(format!("tolerances vs CAD {}: {e}", job.cad.path.display()))
    })?;
    let robot_from_scan = job.robot_from_scan()?;
    let mut scan = PointCloud::default();
    let mut scan_files = Vec::new();
    for (k, s) in job.scans.iter().enumerate() {
        progress.check()?;
        progress.report(
            "inputs",
            0.2 + 0.7 * k as f64 / job.scans.len() as f64,
            &format!("loading scan {}", s.path.display()),
        );
        let mut l = io::load_cloud(&s.path, s.units)?;
        if let Some(v) = s.viewpoint_mm {
            l.data.viewpoints = vec![(0, Point3::from(v))];
            l.data.views = None;
        }
        let t = robot_from_scan * iso_from_rows(&s.t_scan_from_view)?;
        l.data.transform(&t);
        // View indices unique across files: a file's own views follow the
        // views of the files before it.
        let offset = scan
            .views
            .as_ref()
            .and_then(|v| v.iter().max())
            .map_or(0, |m| m + 1);
        if l.data.views.is_none() {
            l.data.views = Some(vec![0; l.data.len()]);
        }
        if let Some(vs) = l.data.views.as_mut() {
            vs.iter_mut().for_each(|v| *v += offset);
        }
        l.data.viewpoints.iter_mut().for_each(|(v, _)| *v += offset);
        scan_files.push(FileSummary::of(&l, l.data.len()));
        scan.append(&l.data);
    }
    let (burr_plane, rms) = job.burr_plane()?;
    progress.report("inputs", 1.0, "inputs loaded");
    Ok(Inputs {
        cad_file: FileSummary::of(&cad, cad.data.vertices.len()),
        cad: cad.data,
        scan,
        scan_files,
        picks: job.picks(),
        burr_plane,
        burr_plane_rms_mm: rms,
        tolerances: job.tolerances.clone(),
    })
}

pub use crate::planner::prep::PrepOutput;
pub use crate::planner::register::rigid::RigidOutput;

/// Stitching, voxel downsampling, outlier removal, normals; the CAD's
/// reference cloud (`prep::run`).
pub fn run_prep(i: &Inputs, p: &(PrepParams, u64), progress: &Progress) -> Result<PrepOutput> {
    crate::planner::prep::run(&i.scan, &i.cad, &p.0, p.1, progress)
}

/// FPFH + RANSAC, then robust ICP / GICP (`register::rigid::run`).
pub fn run_rigid(
    i: &PrepOutput,
    p: &(RigidParams, f64, u64),
    progress: &Progress,
) -> Result<RigidOutput> {
    crate::planner::register::rigid::run(&i.scan, &i.cad, p.1, &p.0, p.2, progress)
}
pub use crate::planner::burr::{Located, SegmentOutput};
pub use crate::planner::deform::stage::DeformOutput;

/// Band + B-score burr segmentation alternating with TC-NICP
/// (`burr::run`). Params: segment, deform, the prep voxel (mm), the seed.
pub fn run_segment(
    l: &Located,
    p: &(SegmentParams, DeformParams, f64, u64),
    progress: &Progress,
) -> Result<SegmentOutput> {
    crate::planner::burr::run(l, &p.0, &p.1, p.2, p.3, progress)
}

/// Rigid / NICP / TC-NICP deformation of the template to the non-burr
/// points, and the tolerance variants and the hybrid when the job's method
/// is one of those (`deform::stage::run`). Params: deform, variants, the
/// method, the seed.
pub fn run_deform(
    s: &Arc<SegmentOutput>,
    p: &(
        DeformParams,
        crate::planner::variants::VariantParams,
        crate::planner::job::Method,
        u64,
    ),
    progress: &Progress,
) -> Result<DeformOutput> {
    crate::planner::deform::stage::run(s, &p.0, &p.1, p.2, p.3, progress)
}
pub use crate::planner::export::ExportOutput;
pub use crate::planner::feed::FeedOutput;
pub use crate::planner::heights::HeightOutput;
pub use crate::planner::path::PathOutput;

/// Plane ∩ adapted CAD contour, tool offset, spline (`path::run`).
pub fn run_path(d: &Arc<DeformOutput>, p: &PathParams, progress: &Progress) -> Result<PathOutput> {
    crate::planner::path::run(d, p, progress)
}
/// Burr height by grid dilation layers (`heights::run`).
pub fn run_heights(
    path: &Arc<PathOutput>,
    p: &HeightParams,
    progress: &Progress,
) -> Result<HeightOutput> {
    crate::planner::heights::run(path, p, progress)
}
/// Feed rate from the depth table, acceleration-limited (`feed::run`).
pub fn run_feed(h: &Arc<HeightOutput>, p: &FeedParams, progress: &Progress) -> Result<FeedOutput> {
    crate::planner::feed::run(h, p, progress)
}
/// The export gate and the program's feeds (`export::run`); the feed
/// parameters come along for the gate's range check.
pub fn run_export(
    f: &Arc<FeedOutput>,
    p: &(ExportParams, FeedParams),
    progress: &Progress,
) -> Result<ExportOutput> {
    crate::planner::export::run(f, p, progress)
}

/// Stable 64-bit FNV-1a, for cache keys (std's hasher is not stable across runs).
#[derive(Clone, Copy)]
pub struct Fnv(u64);
impl Default for Fnv {
    fn default() -> Self {
        Fnv(0xcbf2_9ce4_8422_2325)
    }
}
impl Fnv {
    pub fn bytes(mut self, b: &[u8]) -> Self {
        for &x in b {
            self.0 ^= x as u64;
            self.0 = self.0.wrapping_mul(0x0100_0000_01b3);
        }
        self
    }
    pub fn u64(self, v: u64) -> Self {
        self.bytes(&v.to_le_bytes())
    }
    pub fn json<T: Serialize>(self, v: &T) -> Self {
        self.bytes(serde_json::to_string(v).unwrap_or_default().as_bytes())
    }
    pub fn finish(self) -> u64 {
        self.0
    }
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
    /// Not implemented yet (a later issue).
    NotImplemented,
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
    pub segment_base: Slot<crate::planner::burr::SegmentBase>,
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
    let key = Fnv::default().u64(upstream).json(params).finish();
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
            let st = match e {
                Error::NotImplemented { .. } => StageStatus::NotImplemented,
                e => StageStatus::Failed {
                    message: e.to_string(),
                },
            };
            (None, st)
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
        .json(&job.cad)
        .json(&job.scans)
        .json(&job.t_robot_from_scan)
        .json(&job.tolerances)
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
    /// stage's status; stops at the first stage that fails or is not implemented.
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
            .json(&crate::planner::burr::base_key(
                &p.segment, &p.deform, job.seed,
            ))
            .json(&job.burr_plane_points)
            .finish();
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
                let base = match base_slot {
                    Some((k, b)) if *k == base_key => b.clone(),
                    _ => {
                        *base_slot = None;
                        let b = Arc::new(crate::planner::burr::base(l, &p.0, &p.1, p.3, pr)?);
                        *base_slot = Some((base_key, b.clone()));
                        b
                    }
                };
                crate::planner::burr::run_from(&base, &p.0, &p.1, p.2, pr, t0)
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
    m: crate::planner::job::Method,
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
