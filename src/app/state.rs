//! The app's state, kept apart: the document (the job and its history),
//! the run, the results and the view.

use super::viewport::Viewport;
use super::worker;
use super::worker::{Msg, Request};
use crate::planner::algorithms::burr_plane::BurrPlaneFit;
use crate::planner::core::progress::{Progress, Stage};
use crate::planner::geometry::math::{Iso3, Point3};
use crate::planner::geometry::spatial::KdTree;
use crate::planner::model::job::Job;
use crate::planner::model::method::Method;
use crate::planner::pipeline::Plan;
use crate::planner::stages::deform::DeformOutput;
use crate::planner::stages::inputs::Inputs;
use crate::planner::stages::segment::SegmentOutput;
use crate::render::layers::Layer;
use eframe::egui;
use std::path::{Path, PathBuf};
use std::sync::mpsc::{Receiver, Sender};
use std::sync::Arc;
use std::time::Instant;

/// The job being edited: its file, the edited and the saved versions,
/// undo and redo, and the burr-plane picks with their fitted plane.
pub struct Document {
    pub job_path: PathBuf,
    /// The job as edited (what the next run uses); `None` when it did not load.
    pub job: Option<Job>,
    /// The job as last saved (the title shows a `*` when it differs).
    pub(super) saved_job: Option<Job>,
    pub(super) undo: Vec<Job>,
    pub(super) redo: Vec<Job>,
    /// When the last undo entry was pushed (a slider drag is one entry).
    pub(super) last_undo_push: Option<Instant>,
    pub picks: Vec<Point3>,
    pub plane: Option<Result<BurrPlaneFit, String>>,
}

/// The background run: the channels to the worker, which request is the
/// newest, its progress, each stage's state, the job last sent.
pub struct RunState {
    pub(super) rx: Receiver<(u64, Msg)>,
    pub(super) tx: worker::MsgSender,
    pub(super) req_tx: Sender<Request>,
    pub(super) generation: u64,
    /// Bumped when a job opens: see [`Request::job_epoch`].
    pub(super) job_epoch: u64,
    pub(super) progress: Option<Progress>,
    pub running: bool,
    pub(super) running_stage: Option<Stage>,
    pub status: String,
    pub stages: Vec<(Stage, StageState)>,
    /// The job of the newest request.
    pub(super) sent_job: Option<Job>,
    pub comparing: bool,
}

/// What the runs produced, as the panels and the viewport show it.
#[derive(Default)]
pub struct Results {
    pub inputs: Option<Arc<Inputs>>,
    pub(super) scan_tree: Option<Arc<KdTree>>,
    pub(super) registration: Option<(f64, f64)>,
    pub rigid_history: Vec<(f64, f64)>,
    /// Segmentation and deformation summaries for the panel.
    pub segment_summary: Vec<String>,
    pub deform_summary: Vec<String>,
    pub path_summary: Vec<String>,
    pub segment: Option<Arc<SegmentOutput>>,
    pub deform: Option<Arc<DeformOutput>>,
    /// The newest plan (path, heights, feed, gate).
    pub plan: Option<Plan>,
    /// The tolerance variants, ranked, and the one shown (0-based rank).
    pub variants: Option<Arc<crate::planner::algorithms::variants::VariantOutput>>,
    pub(super) t_robot_from_part: Option<Iso3>,
    /// Ground truth beside the job (generated parts), for the error plot.
    pub truth: Option<Arc<crate::planner::synth::GroundTruth>>,
    pub trajectory_errors: Option<Vec<f64>>,
    pub comparison: Option<Vec<worker::MethodRow>>,
}

/// The view: the layers and the viewport, what is shown and highlighted,
/// the error on show, and the settings with the folder they are kept in.
pub struct ViewState {
    pub layers: Vec<Layer>,
    pub viewport: Viewport,
    /// Which deformation the viewport shows.
    pub show_method: Method,
    pub selected_variant: Option<usize>,
    pub error: Option<String>,
    /// A place along the path highlighted from a plot (target index).
    pub highlight: Option<usize>,
    pub settings: UiSettings,
    /// Recent job files found gone when the app started (taken off the
    /// list; the Recent menu says so).
    pub recent_dropped: Vec<PathBuf>,
    pub(super) config_dir: Option<PathBuf>,
    pub(super) title: String,
    /// Every layer key this job has shown, in list order, with its
    /// visibility and colour mode when last seen: a layer that a re-run
    /// drops and brings back (the burr plane, the highlight) returns where
    /// it was, as it was. Reset when another job opens.
    pub(super) known: Vec<KnownLayer>,
}

/// Playback of the arm along the program: the move it is at (position in
/// the program's order), playing or not, how much faster than the
/// program's own time.
#[derive(Debug, Clone, PartialEq)]
pub struct Playback {
    pub pos: usize,
    pub playing: bool,
    pub speed: f32,
    pub show_arm: bool,
    /// Time left over from the last frame's step, s of program time.
    pub carry_s: f64,
}

impl Default for Playback {
    fn default() -> Self {
        Playback {
            pos: 0,
            playing: false,
            speed: 10.0,
            show_arm: true,
            carry_s: 0.0,
        }
    }
}

/// What the view remembers of a layer: see [`ViewState::known`]. Saved
/// with the job as `NAME.deburr.toml.view.json` (list order = layer order).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct KnownLayer {
    pub key: String,
    pub visible: bool,
    /// The active colour mode's name, and all the modes' names.
    pub mode: Option<String>,
    pub modes: Vec<String>,
    /// Read from the job's saved view: its mode applies by name the first
    /// time the layer arrives (its modes may differ from the saved ones).
    #[serde(skip)]
    pub saved: bool,
}

/// Where the view of the job at `job` is saved.
pub fn view_file(job: &Path) -> PathBuf {
    let mut s = job.as_os_str().to_owned();
    s.push(".view.json");
    PathBuf::from(s)
}

impl KnownLayer {
    fn of(l: &Layer) -> Self {
        KnownLayer {
            key: l.key.clone(),
            visible: l.visible,
            mode: l.mode().map(|m| m.name.clone()),
            modes: l.modes.iter().map(|m| m.name.clone()).collect(),
            saved: false,
        }
    }
}

impl Document {
    /// A job just loaded from `path`: no history, saved as it is.
    pub(super) fn opened(&mut self, path: &Path, job: Job) {
        self.job_path = path.to_path_buf();
        self.undo.clear();
        self.redo.clear();
        self.picks = job.picks();
        self.saved_job = Some(job.clone());
        self.job = Some(job);
    }

    /// Records `before` for undo (one entry per slider drag: while the
    /// pointer is `dragging`, edits within 0.8 s join the last entry);
    /// an edit clears redo.
    pub(super) fn record(&mut self, before: Job, dragging: bool) {
        let recent = self
            .last_undo_push
            .is_some_and(|t| t.elapsed().as_secs_f64() < 0.8);
        if !(dragging && recent) {
            self.undo.push(before);
            self.undo.truncate(200);
            self.last_undo_push = Some(Instant::now());
        }
        self.redo.clear();
    }

    /// Steps back: the job to restore, the current one kept for redo.
    pub(super) fn undo(&mut self) -> Option<Job> {
        let cur = self.job.clone()?;
        let prev = self.undo.pop()?;
        self.redo.push(cur);
        Some(prev)
    }

    /// Steps forward again after [`Document::undo`].
    pub(super) fn redo(&mut self) -> Option<Job> {
        let cur = self.job.clone()?;
        let next = self.redo.pop()?;
        self.undo.push(cur);
        Some(next)
    }

    /// Makes `job` the edited one (from undo or redo), picks included.
    pub(super) fn restore(&mut self, job: Job) {
        self.picks = job.picks();
        self.job = Some(job);
        self.last_undo_push = None;
    }

    pub fn can_undo(&self) -> bool {
        !self.undo.is_empty()
    }

    pub fn can_redo(&self) -> bool {
        !self.redo.is_empty()
    }

    /// The job differs from the one last saved.
    pub fn is_modified(&self) -> bool {
        self.job != self.saved_job
    }
}

impl RunState {
    /// Cancels the running request and sends `job` as the newest one.
    pub(super) fn send(&mut self, job: Job, compare: bool, ctx: &egui::Context) {
        if let Some(p) = self.progress.take() {
            p.cancel();
        }
        self.generation += 1;
        let progress = worker::progress_for(&self.tx, self.job_epoch, ctx);
        self.progress = Some(progress.clone());
        self.running = true;
        let _ = self.req_tx.send(Request {
            job: job.clone(),
            progress,
            generation: self.generation,
            job_epoch: self.job_epoch,
            compare,
        });
        self.sent_job = Some(job);
    }

    /// Stops the background run.
    pub(super) fn cancel(&mut self) {
        if let Some(p) = self.progress.take() {
            p.cancel();
            self.status = "cancelled".into();
        }
    }

    /// Marks `first` and the stages after it stale (those not waiting).
    pub(super) fn mark_stale(&mut self, first: Stage) {
        for (s, st) in &mut self.stages {
            if *s >= first && !matches!(st, StageState::Waiting) {
                *st = StageState::Stale;
            }
        }
    }

    pub(super) fn set_stage(&mut self, stage: Stage, st: StageState) {
        if let Some(s) = self.stages.iter_mut().find(|s| s.0 == stage) {
            s.1 = st;
        }
    }
}

impl ViewState {
    pub(super) fn layer_mut(&mut self, key: &str) -> Option<&mut Layer> {
        self.layers.iter_mut().find(|l| l.key == key)
    }

    /// Replaces the layer of the same key (a new version) or adds it: where
    /// this job showed the key before, with the visibility it had and at
    /// its place in the list; a new key at the end. The colour mode chosen
    /// is kept where the new layer has the same modes (a re-run); new modes
    /// (a stage's first result) keep the one the layer comes with.
    pub(super) fn set_layer(&mut self, mut l: Layer) {
        self.remember();
        let known = self.known.iter().position(|k| k.key == l.key);
        if let Some(k) = known.map(|i| &self.known[i]) {
            l.visible = k.visible;
            let names: Vec<&str> = l.modes.iter().map(|m| m.name.as_str()).collect();
            if k.saved || names == k.modes.iter().map(String::as_str).collect::<Vec<_>>() {
                if let Some(i) = k
                    .mode
                    .as_ref()
                    .and_then(|m| names.iter().position(|n| n == m))
                {
                    l.active_mode = i;
                }
            }
        }
        if let Some(old) = self.layers.iter_mut().find(|x| x.key == l.key) {
            l.version = old.version + 1;
            *old = l;
        } else if let Some(i) = known {
            // After the last present layer known before it.
            let at = self.known[..i]
                .iter()
                .rev()
                .find_map(|k| self.layers.iter().position(|x| x.key == k.key))
                .map_or(0, |p| p + 1);
            self.layers.insert(at, l);
        } else {
            self.layers.push(l);
        }
        self.remember();
    }

    /// Records the present layers' state in [`ViewState::known`] (a key
    /// seen for the first time after the known one before it in the list).
    pub(super) fn remember(&mut self) {
        let mut prev: Option<usize> = None;
        for l in &self.layers {
            match self.known.iter().position(|k| k.key == l.key) {
                Some(i) => {
                    let k = &self.known[i];
                    // A saved view's mode waits for its modes to arrive (the
                    // burr modes come with the segmentation).
                    let waiting =
                        k.saved && !k.modes.iter().all(|m| l.modes.iter().any(|x| &x.name == m));
                    let mut now = KnownLayer::of(l);
                    if waiting {
                        now.mode = k.mode.clone();
                        now.modes = k.modes.clone();
                        now.saved = true;
                    }
                    self.known[i] = now;
                    prev = Some(i);
                }
                None => {
                    let at = prev.map_or(self.known.len(), |p| p + 1);
                    self.known.insert(at, KnownLayer::of(l));
                    prev = Some(at);
                }
            }
        }
    }

    /// The colour mode a saved view chose for `key`, while it waits for the
    /// layer's modes to arrive.
    pub(super) fn saved_mode(&self, key: &str) -> Option<String> {
        self.known
            .iter()
            .find(|k| k.key == key && k.saved)
            .and_then(|k| k.mode.clone())
    }

    /// Writes the view (each layer's visibility, place and colour mode) next
    /// to the job file.
    pub(super) fn save_view(&mut self, job: &Path) -> Result<(), String> {
        self.remember();
        let text = serde_json::to_string_pretty(&self.known).map_err(|e| e.to_string())?;
        let p = view_file(job);
        crate::planner::io::write_atomic(&p, |w| w.write_all(text.as_bytes()))
            .map_err(|e| e.to_string())
    }

    /// Reads the job's saved view, if there is one (a bad one is ignored:
    /// the view is a convenience, not part of the plan).
    pub(super) fn load_view(&mut self, job: &Path) {
        let Ok(text) = std::fs::read_to_string(view_file(job)) else {
            return;
        };
        if let Ok(mut k) = serde_json::from_str::<Vec<KnownLayer>>(&text) {
            k.iter_mut().for_each(|x| x.saved = true);
            self.known = k;
        }
    }

    /// Drops the layers of `keep == false`, remembering how they were.
    pub(super) fn remove_layers(&mut self, drop: impl Fn(&Layer) -> bool) {
        self.remember();
        self.layers.retain(|l| !drop(l));
    }

    /// Another job opened: its layers, camera fit, highlight and chosen
    /// variant start afresh.
    pub(super) fn reset_for_job(&mut self) {
        self.layers.clear();
        self.known.clear();
        self.viewport.reset_fit();
        self.viewport.meshes.clear();
        self.highlight = None;
        self.selected_variant = None;
    }

    /// Writes the UI settings (point size included) to `ui.json` in the
    /// config folder, atomically; a settings write that fails is not an
    /// error the operator has to act on.
    pub(super) fn save_settings(&mut self) {
        self.settings.point_px = self.viewport.point_px;
        if let Some(d) = &self.config_dir {
            if let Ok(text) = serde_json::to_string_pretty(&self.settings) {
                let _ = std::fs::create_dir_all(d);
                let _ = crate::planner::io::write_atomic(&d.join("ui.json"), |w| {
                    w.write_all(text.as_bytes())
                });
            }
        }
    }

    /// The folder a new job goes in by default.
    pub(super) fn projects_dir(&self) -> PathBuf {
        super::file_pick::projects_dir(self.settings.last_job_folder.as_deref())
    }

    /// Remembers the folder a job was saved in (with [`Self::remember_recent`]).
    pub(super) fn remember_saved(&mut self, path: &Path) {
        let p = std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf());
        self.settings.last_job_folder = p.parent().map(Path::to_path_buf);
        self.remember_recent(path);
    }

    /// Puts `path` first in the recent jobs (at most 8).
    pub(super) fn remember_recent(&mut self, path: &Path) {
        let p = path.canonicalize().unwrap_or_else(|_| path.to_path_buf());
        self.settings.recent.retain(|r| r != &p);
        self.settings.recent.insert(0, p);
        self.settings.recent.truncate(8);
        self.save_settings();
    }
}

/// A stage's state as the pipeline panel shows it.
#[derive(Debug, Clone, PartialEq)]
pub enum StageState {
    /// Not run yet in this session.
    Waiting,
    /// Its result is older than the job's parameters (a re-run is coming).
    Stale,
    /// Running: fraction and message of its last progress report.
    Running(f64, String),
    /// Up to date: computed in `seconds`, or reused from the cache.
    Ran(f64),
    Cached,
    Failed(String),
    /// Waits for the operator (picks, a pick across the part): grey, with
    /// what it waits for; not a failure.
    NeedsInput(String),
    /// Not reached (an earlier stage failed).
    Skipped,
}

/// Settings kept between runs (in the config folder as JSON).
#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct UiSettings {
    pub recent: Vec<PathBuf>,
    /// The folder the last job was saved in (Save as, New job): where the
    /// next new job goes by default.
    pub last_job_folder: Option<PathBuf>,
    pub show_plots: bool,
    pub point_px: f32,
}

/// Where the app keeps [`UiSettings`]: `$XDG_CONFIG_HOME/deburr` or
/// `~/.config/deburr`.
pub fn default_config_dir() -> Option<PathBuf> {
    std::env::var_os("XDG_CONFIG_HOME")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".config")))
        .map(|d| d.join("deburr"))
}

/// The operator's manual alignment of two views (scan files): pairs of
/// corresponding points picked on each.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Alignment {
    /// The CAD aligned to the scan (`[params.rigid] point_pairs`): the
    /// fixed points are on the CAD (part frame), the moving ones on the
    /// scan; else two views.
    pub cad: bool,
    /// Scan file indices: the fixed one and the one moved onto it.
    pub fixed: usize,
    pub moving: usize,
    pub fixed_points: Vec<Point3>,
    pub moving_points: Vec<Point3>,
    pub message: Option<String>,
}
