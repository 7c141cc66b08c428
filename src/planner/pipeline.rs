//! The pipeline: runs the stages (ARCHITECTURE.md, "Data flow") and keeps
//! each one's output in a slot indexed by [`Stage`], under a key made of the
//! keys of the outputs the stage reads and of the parameters it is given, so
//! an edit re-runs only the stages that read what changed. The CLI, the app's
//! worker and the evaluation all run jobs through [`Pipeline::run`].

use crate::planner::core::error::{Error, Result};
use crate::planner::core::{Fnv, Progress, Stage};
use crate::planner::model::job::Job;
use crate::planner::model::method::Method;
use crate::planner::model::params::Params;
use crate::planner::model::robot::RobotCell;
use crate::planner::model::{budget, ranges};
use crate::planner::stages::deform::{self, DeformInput, DeformOutput};
use crate::planner::stages::export::{self, ExportInput, ExportOutput, Written};
use crate::planner::stages::feed::{self, FeedInput, FeedOutput};
use crate::planner::stages::heights::{self, HeightInput, HeightOutput};
use crate::planner::stages::inputs::{run_inputs, Inputs};
use crate::planner::stages::path::{self, PathInput, PathOutput};
use crate::planner::stages::prep::{self, PrepOutput};
use crate::planner::stages::rigid::{self, RigidOutput};
use crate::planner::stages::segment::{self, BaseParams, Located, SegmentBase, SegmentOutput};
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
}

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

type Slot = Option<(u64, Output)>;

/// Runs the stages and keeps each output under its key.
#[derive(Default)]
pub struct Pipeline {
    slots: [Slot; Stage::ALL.len()],
    /// What the segment stage reads that the burr criterion does not change
    /// ([`SegmentBase`], keyed by the located scan, the picks and
    /// [`BaseParams`]): a `w1` / `w2` / `B_thr` edit re-runs only the
    /// segmentation rounds.
    segment_base: Option<(u64, Arc<SegmentBase>)>,
    files: FileHashes,
}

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

/// One stage: reuse the slot when its key matches, else run `f` and store.
fn step<O: StageOutput>(
    slot: &mut Slot,
    key: Result<u64>,
    out: &mut Vec<(Stage, StageStatus)>,
    f: impl FnOnce() -> Result<O>,
) -> Option<(u64, Arc<O>)> {
    let failed = |slot: &mut Slot, out: &mut Vec<_>, e: Error| {
        *slot = None;
        let message = e.to_string();
        out.push((O::STAGE, StageStatus::Failed { message }));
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

/// The key of a stage: the keys of the outputs it reads and its parameters.
fn key_of<P: Serialize>(upstream: &[u64], params: &P) -> Result<u64> {
    let h = upstream.iter().fold(Fnv::default(), |h, k| h.u64(*k));
    Ok(h.json(params)?.finish())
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

/// Hash of everything the inputs stage reads from the files: the job's
/// input section and the bytes of every input file. The burr-plane picks are
/// not in it: a new pick re-runs the segmentation and what follows, not the
/// loading, stitching and registration (see [`Pipeline::run`]).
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
        Some(Plan {
            inputs: self.inputs()?.clone(),
            rigid: self.rigid()?.clone(),
            segment: self.segment()?.clone(),
            deform: self.deform()?.clone(),
            path: self.path()?.clone(),
            heights: self.heights()?.clone(),
            feed: self.feed()?.clone(),
            export: self.export()?.clone(),
        })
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
        let (key, inputs) = step(slot, key, out, || run_inputs(job, progress))?;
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
                let message = e.to_string();
                out.push((Stage::Inputs, StageStatus::Failed { message }));
                None
            }
        }
    }

    /// Runs every stage up to `last` that is stale, reusing the rest.
    /// Returns each stage's status; stops at the first stage that fails.
    pub fn run(
        &mut self,
        job: &Job,
        last: Stage,
        progress: &Progress,
    ) -> Vec<(Stage, StageStatus)> {
        let mut out = Vec::new();
        let p = &job.params;
        let seed = job.seed;
        macro_rules! stage {
            ($stage:ident, $key:expr, $f:expr) => {{
                if out.last().is_some_and(|(s, _)| *s >= last) {
                    return finish(out, last);
                }
                let slot = &mut self.slots[Stage::$stage.index()];
                match step(slot, $key, &mut out, $f) {
                    Some(r) => r,
                    None => return finish(out, last),
                }
            }};
        }
        let Some((k_in, inputs)) = self.run_inputs(job, progress, &mut out) else {
            return finish(out, last);
        };
        // Every parameter's range, and every size parameter against the
        // machine, before any stage works.
        if last > Stage::Inputs {
            if let Err((stage, message)) = check_params(job)
                .and_then(|()| budget::check(p, &budget_figures(&inputs), budget::memory_budget()))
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
        let (k_prep, prep) = stage!(Prep, key_of(&[k_in], &(&p.prep, seed)), || {
            prep::run(&inputs.scan, &inputs.cad, &p.prep, seed, progress)
        });
        // The rigid stage's lengths follow the scan's sampling (prep's
        // voxel over the job's; 1 for a dense scan).
        let rigid_params = p.rigid.scaled(prep.scale(p.prep.voxel_mm));
        let (k_rigid, rigid) = stage!(
            Rigid,
            key_of(&[k_prep], &(&rigid_params, prep.voxel_mm, seed)),
            || rigid::run(
                &prep.scan,
                &prep.cad,
                prep.voxel_mm,
                &rigid_params,
                seed,
                progress
            )
        );
        let located = Located {
            inputs: &inputs,
            prep: &prep,
            rigid: &rigid,
        };
        let located_key = [k_in, k_prep, k_rigid];
        let base_slot = &mut self.segment_base;
        let (k_seg, seg) = stage!(
            Segment,
            key_of(
                &located_key,
                &(
                    &job.burr_plane_points,
                    &p.segment,
                    &p.deform,
                    prep.voxel_mm,
                    seed
                )
            ),
            || segment_cached(base_slot, &located, &located_key, job, progress)
        );
        let (k_def, def) = stage!(
            Deform,
            key_of(&[k_in, k_seg], &(&p.deform, &p.variants, job.method, seed)),
            || {
                let input = DeformInput {
                    inputs: &inputs,
                    segment: &seg,
                };
                deform::run(&input, &p.deform, &p.variants, job.method, seed, progress)
            }
        );
        let (k_path, path) = stage!(Path, key_of(&[k_in, k_seg, k_def], &p.path), || {
            let input = PathInput {
                inputs: &inputs,
                segment: &seg,
                deform: &def,
            };
            path::run(&input, &p.path, progress)
        });
        let (k_h, h) = stage!(Heights, key_of(&[k_seg, k_def, k_path], &p.heights), || {
            let input = HeightInput {
                segment: &seg,
                deform: &def,
                path: &path,
            };
            heights::run(&input, &p.heights, progress)
        });
        let (k_feed, f) = stage!(Feed, key_of(&[k_path, k_h], &p.feed), || {
            feed::run(
                &FeedInput {
                    path: &path,
                    heights: &h,
                },
                &p.feed,
                progress,
            )
        });
        let export_key = key_of(
            &[k_in, k_rigid, k_seg, k_def, k_path, k_h, k_feed],
            &stage_params(p, &job.robot),
        );
        let _ = stage!(Export, export_key, || {
            let input = ExportInput {
                inputs: &inputs,
                rigid: &rigid,
                segment: &seg,
                deform: &def,
                path: &path,
                heights: &h,
                feed: &f,
            };
            export::run(&input, &stage_params(p, &job.robot), progress)
        });
        finish(out, last)
    }
}

/// The segment stage, reusing its base (band, features, correspondences)
/// when only the labelling's parameters changed. The base's key is derived
/// from [`BaseParams`], exactly what the base reads.
fn segment_cached(
    base_slot: &mut Option<(u64, Arc<SegmentBase>)>,
    located: &Located,
    located_key: &[u64],
    job: &Job,
    progress: &Progress,
) -> Result<SegmentOutput> {
    let t0 = std::time::Instant::now();
    let p = &job.params;
    let base_params = BaseParams::of(&p.segment, &p.deform, job.seed);
    let base_key = key_of(located_key, &(&job.burr_plane_points, &base_params))?;
    let base = match base_slot {
        Some((k, b)) if *k == base_key => b.clone(),
        _ => {
            *base_slot = None;
            let b = Arc::new(segment::base(located, &base_params, progress)?);
            *base_slot = Some((base_key, b.clone()));
            b
        }
    };
    let exclude_mm = located.prep.voxel_mm;
    segment::run_from(
        located, &base, &p.segment, &p.deform, exclude_mm, progress, t0,
    )
}

/// Every parameter of the job against its range: the first one out of
/// range, with its stage and a message naming its key, its value and the
/// range. The CLI calls it as the job loads, before any file is read;
/// [`Pipeline::run`] on every run (every app edit), after the inputs and
/// before any stage works.
pub fn check_params(job: &Job) -> std::result::Result<(), (Stage, String)> {
    let p = &job.params;
    ranges::check(p)?;
    let at = |stage: Stage| move |e: Error| (stage, e.to_string());
    path::validate(&p.path).map_err(at(Stage::Path))?;
    heights::validate(&p.heights).map_err(at(Stage::Heights))?;
    feed::validate(&p.feed).map_err(at(Stage::Feed))?;
    export::validate(&p.export).map_err(at(Stage::Export))?;
    p.checks
        .validate()
        .map_err(|m| (Stage::Export, format!("params.{m}")))?;
    job.robot
        .validate()
        .map_err(|m| (Stage::Export, format!("robot: {m}")))
}

/// What the parameter budget is estimated from.
fn budget_figures(i: &Inputs) -> budget::Figures {
    let e = i.cad.aabb().map_or([0.0; 3], |b| {
        let x = b.extent();
        [x.x, x.y, x.z]
    });
    budget::Figures {
        cad_area_mm2: i.cad.area(),
        cad_extent_mm: e,
        cad_vertices: i.cad.vertices.len(),
        scan_points: i.scan.len(),
    }
}

/// The export stage's parameters from the job's.
fn stage_params(p: &Params, robot: &RobotCell) -> export::ExportStageParams {
    export::ExportStageParams {
        export: p.export.clone(),
        feed: p.feed.clone(),
        checks: p.checks.clone(),
        robot: robot.clone(),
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
    } else if a.export != b.export || a.checks != b.checks || old.robot != new.robot {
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
    inputs: &Arc<Inputs>,
    rigid: &Arc<RigidOutput>,
    segment: &Arc<SegmentOutput>,
    d: &DeformOutput,
    m: Method,
    job: &Job,
    progress: &Progress,
) -> Result<Plan> {
    let (p, robot) = (&job.params, &job.robot);
    if d.get(m).is_none() {
        return Err(Error::invalid(format!(
            "no {m:?} result in this deformation (run the deform stage with the hybrid method for all five)"
        )));
    }
    let deform = Arc::new(d.with_selected(m));
    let path_in = PathInput {
        inputs,
        segment,
        deform: &deform,
    };
    let path = Arc::new(path::run(&path_in, &p.path, progress)?);
    let h_in = HeightInput {
        segment,
        deform: &deform,
        path: &path,
    };
    let heights = Arc::new(heights::run(&h_in, &p.heights, progress)?);
    let f_in = FeedInput {
        path: &path,
        heights: &heights,
    };
    let feed = Arc::new(feed::run(&f_in, &p.feed, progress)?);
    let e_in = ExportInput {
        inputs,
        rigid,
        segment,
        deform: &deform,
        path: &path,
        heights: &heights,
        feed: &feed,
    };
    let export = Arc::new(export::run(&e_in, &stage_params(p, robot), progress)?);
    Ok(Plan {
        inputs: inputs.clone(),
        rigid: rigid.clone(),
        segment: segment.clone(),
        deform,
        path,
        heights,
        feed,
        export,
    })
}
