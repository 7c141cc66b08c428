//! The app's state, kept apart: the document (the job and its history),
//! the run, the results and the view.

use super::*;
use crate::planner::algorithms::burr_plane::BurrPlaneFit;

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
    pub(super) rx: Receiver<Msg>,
    pub(super) tx: Sender<Msg>,
    pub(super) req_tx: Sender<Request>,
    pub(super) generation: u64,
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

/// The view and the dialogs: layers, viewport, what is shown and
/// highlighted, the settings and each dialog's state.
pub struct ViewState {
    pub layers: Vec<Layer>,
    pub viewport: Viewport,
    /// Which deformation the viewport shows.
    pub show_method: Method,
    pub selected_variant: Option<usize>,
    pub(super) ctx: egui::Context,
    pub error: Option<String>,
    /// A place along the path highlighted from a plot (target index).
    pub highlight: Option<usize>,
    pub settings: UiSettings,
    pub(super) config_dir: Option<PathBuf>,
    pub show_export: bool,
    pub export_message: Option<Result<String, String>>,
    pub show_save_as: bool,
    pub save_as_path: String,
    pub show_open: bool,
    pub open_path: String,
    pub show_compare: bool,
    pub align: Option<Alignment>,
    pub(super) title: String,
}
