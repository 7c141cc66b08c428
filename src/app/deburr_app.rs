//! The app itself: its four parts of state (`state`), the routing of edits,
//! commands and worker messages, and the frame (`eframe::App::ui`).

use super::action::{Action, Shared};
use super::commands;
use super::panels::Panels;
use super::state::{self, default_config_dir, StageState, UiSettings};
use super::viewport::Viewport;
use super::worker::{self, Msg};
use super::{plan_layers, scene};
use crate::planner::algorithms::burr_plane::{fit_burr_plane, PlaneFitParams};
use crate::planner::core::progress::Stage;
use crate::planner::geometry::math::Point3;
use crate::planner::model::job::Job;
use crate::planner::model::method::Method;
use crate::planner::pipeline::first_changed_stage;
use eframe::egui;
use std::path::PathBuf;
use std::sync::mpsc::channel;

/// The app: the document, the run, the results, the view, and the
/// components that draw them ([`Panels`]); it routes what the components
/// ask for (`routing.rs`) and what the worker reports (`messages.rs`).
pub struct DeburrApp {
    pub doc: state::Document,
    pub run: state::RunState,
    pub results: state::Results,
    pub view: state::ViewState,
    pub panels: Panels,
    pub(super) ctx: egui::Context,
}

impl DeburrApp {
    /// The app on a job file, with settings in the default config folder.
    pub fn new(cc: &eframe::CreationContext<'_>, job_path: PathBuf) -> Self {
        Self::with_config(cc, job_path, default_config_dir())
    }

    /// The app with its settings kept in `config_dir` (none: not kept).
    pub fn with_config(
        cc: &eframe::CreationContext<'_>,
        job_path: PathBuf,
        config_dir: Option<PathBuf>,
    ) -> Self {
        let mut app = Self::empty(cc, job_path.clone(), config_dir);
        app.open_job(&job_path);
        app
    }

    /// The app with a new job of `files` (a mesh, scans) in the New job
    /// window and no job loaded behind it (`deburr --cad F --scan S`):
    /// nothing of the demo shows or runs while the form is filled in.
    pub fn with_files(
        cc: &eframe::CreationContext<'_>,
        files: &[PathBuf],
        config_dir: Option<PathBuf>,
    ) -> Self {
        let mut app = Self::empty(cc, PathBuf::new(), config_dir);
        app.run.status = "no job open: fill in the New job window".into();
        app.open_files(files);
        app
    }

    /// The app with no job open.
    fn empty(
        cc: &eframe::CreationContext<'_>,
        job_path: PathBuf,
        config_dir: Option<PathBuf>,
    ) -> Self {
        if let Some(rs) = cc.wgpu_render_state.as_ref() {
            let r = crate::render::gpu::SceneRenderer::new(&rs.device, Some(rs.target_format));
            rs.renderer.write().callback_resources.insert(r);
        }
        let (tx, rx) = channel();
        let req_tx = worker::spawn(tx.clone(), cc.egui_ctx.clone());
        let mut settings: UiSettings = config_dir
            .as_ref()
            .and_then(|d| std::fs::read_to_string(d.join("ui.json")).ok())
            .and_then(|t| serde_json::from_str(&t).ok())
            .unwrap_or(UiSettings {
                show_plots: true,
                ..Default::default()
            });
        let (kept, recent_dropped) = std::mem::take(&mut settings.recent)
            .into_iter()
            .partition(|p: &std::path::PathBuf| p.exists());
        settings.recent = kept;
        let mut viewport = Viewport::default();
        if settings.point_px > 0.0 {
            viewport.point_px = settings.point_px;
        }
        DeburrApp {
            doc: state::Document {
                job_path: job_path.clone(),
                job: None,
                undo: Vec::new(),
                redo: Vec::new(),
                last_undo_push: None,
                saved_job: None,
                picks: Vec::new(),
                plane: None,
            },
            run: state::RunState {
                sent_job: None,
                generation: 0,
                progress: None,
                running: false,
                running_stage: None,
                status: "loading".into(),
                stages: Stage::ALL
                    .iter()
                    .map(|s| (*s, StageState::Waiting))
                    .collect(),
                comparing: false,
                rx,
                tx,
                req_tx,
                job_epoch: 0,
            },
            results: state::Results::default(),
            view: state::ViewState {
                layers: Vec::new(),
                viewport,
                show_method: Method::Tcnicp,
                selected_variant: None,
                error: None,
                highlight: None,
                settings,
                recent_dropped,
                config_dir,
                title: String::new(),
                known: Vec::new(),
            },
            panels: Panels::default(),
            ctx: cc.egui_ctx.clone(),
        }
    }

    /// Sends the edited job to the background run (cancelling the running
    /// one) and marks the stages it changes stale.
    pub fn submit(&mut self) {
        let Some(job) = self.doc.job.clone() else {
            return;
        };
        let first = match &self.run.sent_job {
            Some(old) => first_changed_stage(old, &job),
            None => Some(Stage::Inputs),
        };
        let Some(first) = first else {
            return;
        };
        self.run.mark_stale(first);
        if first == Stage::Segment {
            self.preview_burr_mask(&job);
        }
        self.send(job, false);
    }

    /// Reads the input files again (one changed on disk) and re-runs all.
    pub fn reload_inputs(&mut self) {
        let Some(job) = self.doc.job.clone() else {
            return;
        };
        self.panels.watch.changed.clear();
        self.run.mark_stale(Stage::Inputs);
        self.send(job, false);
    }

    /// Cancels the running request and sends `job` as the newest one.
    pub(super) fn send(&mut self, job: Job, compare: bool) {
        self.run.send(job, compare, &self.ctx);
    }

    /// Stops the background run; the view keeps what it has.
    pub fn cancel(&mut self) {
        self.run.cancel();
    }

    /// Plans with every method in the background (for the comparison).
    pub fn compare_methods(&mut self) {
        let Some(job) = self.doc.job.clone() else {
            return;
        };
        // Stale marks and the mask preview as for any edit, then one
        // request that plans and compares.
        self.submit();
        self.run.comparing = true;
        self.panels.compare.open = true;
        self.send(job, true);
    }

    /// Records the job before an edit for undo (one entry per slider drag),
    /// then re-runs.
    pub(super) fn edited(&mut self, before: Job) {
        let dragging = self.ctx.input(|i| i.pointer.any_down());
        self.doc.record(before, dragging);
        self.submit();
    }

    /// Replaces the job's picks by the app's (after a click, drag or delete).
    pub(super) fn picks_changed(&mut self) {
        let before = self.doc.job.clone();
        if let Some(j) = &mut self.doc.job {
            j.burr_plane_points = self.doc.picks.iter().map(|p| [p.x, p.y, p.z]).collect();
        }
        self.refit_plane();
        if let Some(b) = before {
            self.doc.last_undo_push = None;
            self.edited(b);
        }
    }

    pub fn undo(&mut self) {
        if let Some(job) = self.doc.undo() {
            self.restore(job);
        }
    }

    pub fn redo(&mut self) {
        if let Some(job) = self.doc.redo() {
            self.restore(job);
        }
    }

    pub(super) fn restore(&mut self, job: Job) {
        self.doc.restore(job);
        self.refit_plane();
        self.submit();
    }

    pub fn can_undo(&self) -> bool {
        self.doc.can_undo()
    }
    pub fn can_redo(&self) -> bool {
        self.doc.can_redo()
    }

    pub fn is_modified(&self) -> bool {
        self.doc.is_modified()
    }

    /// Recolours the burr mask at once from the last segmentation's
    /// features when only `B_thr`, `w1` or `w2` changed (the full re-run
    /// follows in the background).
    pub(super) fn preview_burr_mask(&mut self, job: &Job) {
        let Some(seg) = self.results.segment.clone() else {
            return;
        };
        let Some(old) = &self.run.sent_job else {
            return;
        };
        let (a, mut b) = (&old.params.segment, job.params.segment.clone());
        b.w1 = a.w1;
        b.w2 = a.w2;
        b.b_thr = a.b_thr;
        if &b != a
            || old.params.deform != job.params.deform
            || old.burr_plane_points != job.burr_plane_points
        {
            return;
        }
        let p = &job.params.segment;
        let (values, label, burr) = scene::burr_preview(&seg, p.w1, p.w2, p.b_thr);
        let band = seg.features.band.len();
        if let Some(scan) = self.view.layer_mut("scan") {
            scene::add_burr_modes(scan, values, &label, p.b_thr, None);
        }
        self.results.segment_summary = vec![format!(
            "Burr: {burr} of {band} band points (preview at B_thr {:.2}; re-running)",
            p.b_thr
        )];
    }

    pub(super) fn poll(&mut self) {
        while let Ok((epoch, m)) = self.run.rx.try_recv() {
            // A report of the job open before this one.
            if epoch == self.run.job_epoch {
                self.handle_msg(m);
            }
        }
    }

    /// One message of the worker, each kind handled by its own method
    /// (`messages.rs`).
    pub(super) fn handle_msg(&mut self, m: Msg) {
        match m {
            Msg::Progress(stage, f, msg) => self.on_progress(stage, f, msg),
            Msg::Running(g, stage) => self.on_running(g, stage),
            Msg::Status(g, st) => self.on_status(g, st),
            Msg::Done(g) => self.on_done(g),
            Msg::Inputs(i) => self.on_inputs(i),
            Msg::InputPins(i) => self.on_input_pins(i),
            Msg::Prep(points, normals, voxel_mm) => self.on_prep(points, normals, voxel_mm),
            Msg::Rigid {
                t_robot_from_part,
                fitness,
                rmse_mm,
                deviation,
                history,
            } => self.on_rigid(t_robot_from_part, fitness, rmse_mm, deviation, history),
            Msg::Segment { seg, b, label } => self.on_segment(seg, b, label),
            Msg::Deform(d, layers, lines) => self.on_deform(d, layers, lines),
            Msg::Variants(v) => self.on_variants(v),
            Msg::VariantDeviation(rank, dev, activate) => {
                self.on_variant_deviation(rank, dev, activate)
            }
            Msg::Path(plan, layers, lines) => self.on_path(*plan, layers, lines),
            Msg::Compare(rows, layers) => self.on_compare(rows, layers),
        }
    }

    /// Shows one method's deformation layers and hides the other's (each
    /// layer's checkbox still toggles it alone).
    pub fn show_deformation(&mut self, m: Method) {
        self.view.show_method = m;
        let (on, off) = match m {
            Method::Nicp => ("deform.nicp.", "deform.tcnicp."),
            _ => ("deform.tcnicp.", "deform.nicp."),
        };
        for l in &mut self.view.layers {
            if l.key.starts_with(off) {
                l.visible = false;
            } else if l.key.starts_with(on) && !l.key.ends_with(".arrows") {
                l.visible = true;
            }
        }
    }

    /// The operator selects the variant of rank `k` (0-based): it is shown
    /// over the scan, and the scan is coloured by its distance to it.
    pub fn select_variant(&mut self, k: usize) {
        self.show_variant(k, true);
    }

    /// Shows the variant of rank `k` over the scan and computes the scan's
    /// distance to it in the background (made the active colouring when
    /// `colour_scan`).
    pub(super) fn show_variant(&mut self, k: usize, colour_scan: bool) {
        let (Some(v), Some(i), Some(t)) = (
            self.results.variants.clone(),
            self.results.inputs.clone(),
            self.results.t_robot_from_part,
        ) else {
            return;
        };
        let Some(s) = v.ranking.get(k) else {
            return;
        };
        self.view.selected_variant = Some(k);
        let mesh = scene::variant_mesh(&i.cad, s);
        self.view
            .set_layer(scene::variant_layer(&mesh, k + 1, &s.variant.label(), &t));
        if let Some(l) = self.view.layer_mut("variant.view") {
            l.visible = true;
        }
        let (tx, ctx, epoch) = (self.run.tx.clone(), self.ctx.clone(), self.run.job_epoch);
        std::thread::spawn(move || {
            let dev = scene::deviation_to_mesh(&mesh, &i.scan.points, &t, 10.0);
            let _ = tx.send((epoch, Msg::VariantDeviation(k + 1, dev, colour_scan)));
            ctx.request_repaint();
        });
    }

    /// Refits the burr plane from the picks and rebuilds its layers.
    pub fn refit_plane(&mut self) {
        let Some(i) = self.results.inputs.clone() else {
            self.view
                .set_layer(scene::picks_layer(&self.doc.picks, &[]));
            return;
        };
        let scan = self
            .results
            .scan_tree
            .as_ref()
            .map(|t| (&i.scan.points[..], &**t));
        let params = PlaneFitParams::default();
        let fit = fit_burr_plane(&self.doc.picks, scan, &params);
        // Picks off the plane by more than the picks' tolerance, marked.
        let off: Vec<bool> = match &fit {
            Ok(f) => f
                .pick_residuals_mm
                .iter()
                .map(|d| d.abs() > params.pick_distance_mm)
                .collect(),
            Err(_) => Vec::new(),
        };
        self.view
            .set_layer(scene::picks_layer(&self.doc.picks, &off));
        self.view.remove_layers(|l| {
            l.key == "burr.plane" || l.key == "burr.normal" || l.key == "burr.section"
        });
        if let Ok(f) = &fit {
            let bb = i.scan.aabb();
            let (c, half) = bb.map_or((Point3::origin(), 100.0), |b| {
                (b.center(), 0.6 * b.extent().max())
            });
            for l in scene::plane_layers(f, c, half) {
                self.view.set_layer(l);
            }
            // The section the plane cuts through the located CAD, before
            // the path stage runs.
            if let Some(t) = self.results.t_robot_from_part {
                let part_plane = f.plane.transformed(&t.inverse());
                let lines = i.cad.section(&part_plane);
                self.view
                    .set_layer(scene::section_preview_layer(&lines, &t));
            }
        }
        self.doc.plane = Some(fit.map_err(|e| e.to_string()));
    }

    /// Marks target `i` of the plan in 3D (from a plot click).
    pub fn set_highlight(&mut self, i: Option<usize>) {
        self.view.highlight = i;
        self.update_highlight();
    }

    pub(super) fn update_highlight(&mut self) {
        self.view.remove_layers(|l| l.key == "highlight");
        if let (Some(i), Some(plan)) = (self.view.highlight, &self.results.plan) {
            let path = &plan.path;
            if i < path.contact.len() {
                let p = path.contact_robot(i);
                self.view.set_layer(plan_layers::highlight_layer(&p));
            }
            // Playback follows a target picked elsewhere (a plot click).
            if let Some(k) = plan.export.cell.frame.order.iter().position(|&t| t == i) {
                self.panels.robot.playback.pos = k;
            }
        }
        self.update_arm();
    }
}

pub(super) fn seg_b_thr(job: Option<&Job>) -> f64 {
    job.map_or(0.0, |j| j.params.segment.b_thr)
}

/// What the components read while they draw: the app's document, run,
/// results and view, borrowed apart from its components.
macro_rules! shared {
    ($app:expr) => {
        Shared {
            doc: &$app.doc,
            run: &$app.run,
            results: &$app.results,
            view: &$app.view,
        }
    };
}

impl DeburrApp {
    /// The arm layer at the highlighted target (else the playback's).
    pub(super) fn update_arm(&mut self) {
        self.view
            .remove_layers(|l| l.key == "robot.arm" || l.key == "robot.reach_map");
        let plan = self.results.plan.as_ref();
        let arm = plan.and_then(|plan| self.panels.robot.arm_layer(plan, self.view.highlight));
        let reach = plan.and_then(|plan| self.panels.robot.reach_layer(plan));
        for l in arm.into_iter().chain(reach) {
            self.view.set_layer(l);
        }
    }

    /// Shows the arm and frames it with the part.
    pub fn fit_cell(&mut self) {
        self.view.remember();
        if let Some(l) = self.view.layer_mut("robot.arm") {
            l.visible = true;
        }
        self.view.remember();
        self.view.viewport.fit_all(&self.view.layers);
    }

    /// The side panel: the status and the layers, the view's controls,
    /// the picks and the robot.
    fn side_panel(&mut self, ui: &mut egui::Ui) -> Vec<Action> {
        let mut out = self.panels.side.top(ui, &shared!(self));
        ui.separator();
        ui.strong("View");
        if self.view.viewport.controls(ui, &self.view.layers) {
            self.fit_cell();
        }
        ui.separator();
        let s = shared!(self);
        out.extend(self.panels.side.picks(ui, &s));
        ui.separator();
        out.extend(self.panels.robot.ui(ui, &s));
        out
    }
}

impl eframe::App for DeburrApp {
    fn ui(&mut self, ui: &mut egui::Ui, frame: &mut eframe::Frame) {
        self.poll();
        let now = ui.ctx().input(|i| i.time);
        let inputs = self.results.inputs.as_deref();
        self.panels.watch.tick(ui.ctx(), now, inputs);
        if let Some(i) = self.panels.robot.tick(ui.ctx(), self.results.plan.as_ref()) {
            self.set_highlight(Some(i));
        }
        let mut actions: Vec<Action> = commands::pressed(ui.ctx())
            .into_iter()
            .map(Action::Command)
            .collect();
        let dropped: Vec<PathBuf> = ui.ctx().input(|i| {
            i.raw
                .dropped_files
                .iter()
                .map(|f| f.path().to_path_buf())
                .collect()
        });
        if !dropped.is_empty() {
            self.open_files(&dropped);
        }
        egui::Panel::top("menu").show(ui, |ui| {
            actions.extend(self.panels.menu.ui(ui, &shared!(self)));
        });
        egui::Panel::right("pipeline")
            .default_size(350.0)
            .show(ui, |ui| {
                egui::ScrollArea::vertical()
                    .id_salt("pipeline scroll")
                    .show(ui, |ui| {
                        actions.extend(self.panels.watch.ui(ui));
                        actions.extend(self.panels.pipeline.ui(ui, &shared!(self)));
                    });
            });
        egui::Panel::left("side").exact_size(330.0).show(ui, |ui| {
            egui::ScrollArea::vertical().show(ui, |ui| actions.extend(self.side_panel(ui)));
        });
        if self.view.settings.show_plots {
            egui::Panel::bottom("plots")
                .resizable(true)
                .default_size(280.0)
                .min_size(200.0)
                .show(ui, |ui| {
                    actions.extend(self.panels.plots.ui(ui, &shared!(self)));
                });
        }
        // An alignment by point pairs waits for its CAD point: a Ctrl+click
        // takes the CAD then.
        self.view.viewport.want_cad_pick = (self.panels.align.alignment.as_ref())
            .is_some_and(|a| a.cad && a.fixed_points.len() <= a.moving_points.len());
        egui::CentralPanel::default().show(ui, |ui| {
            let ev = self.view.viewport.show(ui, frame, &self.view.layers);
            if let Some(e) = ev {
                self.handle(e);
            }
        });
        actions.extend(self.panels.windows(ui.ctx(), &shared!(self)));
        for a in actions {
            self.apply(a);
        }
        let title = format!(
            "deburr — {}{}",
            self.doc.job_path.display(),
            if self.is_modified() { " *" } else { "" }
        );
        if title != self.view.title {
            ui.ctx()
                .send_viewport_cmd(egui::ViewportCommand::Title(title.clone()));
            self.view.title = title;
        }
    }
}

/// Opens the app window on a job file; `files` (a CAD mesh and scans) start
/// a new job with them (the New job window, filled in).
pub fn run(job_path: PathBuf, files: Vec<PathBuf>) -> anyhow::Result<()> {
    let options = eframe::NativeOptions {
        viewport: egui::ViewportBuilder::default()
            .with_inner_size([1280.0, 800.0])
            .with_title("deburr"),
        ..Default::default()
    };
    eframe::run_native(
        "deburr",
        options,
        Box::new(move |cc| {
            let app = if files.is_empty() {
                DeburrApp::new(cc, job_path)
            } else {
                DeburrApp::with_files(cc, &files, default_config_dir())
            };
            Ok(Box::new(app))
        }),
    )
    .map_err(|e| anyhow::anyhow!("could not open the window: {e}"))
}
