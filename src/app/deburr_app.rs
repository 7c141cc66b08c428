//! The app itself: its four parts of state (`state`), the routing of edits,
//! commands and worker messages, and the frame (`eframe::App::ui`).

use super::commands::{self, Command};
use super::state::{self, default_config_dir, Alignment, StageState, UiSettings};
use super::viewport::{self, Viewport};
use super::worker::{self, Msg};
use super::{dialogs, new_job, plan_layers, scene};
use crate::planner::algorithms::burr_plane::{fit_burr_plane, PlaneFitParams};
use crate::planner::core::progress::Stage;
use crate::planner::geometry::math::Point3;
use crate::planner::model::job::Job;
use crate::planner::model::method::Method;
use crate::planner::pipeline::first_changed_stage;
use eframe::egui;
use std::path::{Path, PathBuf};
use std::sync::mpsc::channel;
use std::sync::Arc;

pub struct DeburrApp {
    pub doc: state::Document,
    pub run: state::RunState,
    pub results: state::Results,
    pub view: state::ViewState,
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
        if let Some(rs) = cc.wgpu_render_state.as_ref() {
            let r = crate::render::gpu::SceneRenderer::new(&rs.device, Some(rs.target_format));
            rs.renderer.write().callback_resources.insert(r);
        }
        let (tx, rx) = channel();
        let req_tx = worker::spawn(tx.clone(), cc.egui_ctx.clone());
        let settings: UiSettings = config_dir
            .as_ref()
            .and_then(|d| std::fs::read_to_string(d.join("ui.json")).ok())
            .and_then(|t| serde_json::from_str(&t).ok())
            .unwrap_or(UiSettings {
                show_plots: true,
                ..Default::default()
            });
        let mut viewport = Viewport::default();
        if settings.point_px > 0.0 {
            viewport.point_px = settings.point_px;
        }
        let mut app = DeburrApp {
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
                ctx: cc.egui_ctx.clone(),
                error: None,
                highlight: None,
                settings,
                config_dir,
                show_export: false,
                export_message: None,
                show_save_as: false,
                save_as_path: String::new(),
                show_open: false,
                open_path: String::new(),
                show_compare: false,
                align: None,
                title: String::new(),
                known: Vec::new(),
                export_dir: String::new(),
                playback: state::Playback::default(),
                new_job: None,
            },
        };
        app.open_job(&job_path);
        app
    }

    /// Loads a job file and runs it. On a bad file the current job stays
    /// and the error is shown.
    pub fn open_job(&mut self, path: &Path) {
        match Job::load(path) {
            Ok(job) => {
                self.doc.opened(path, job);
                self.view.error = None;
                // Nothing of the job open before carries over: its results,
                // layers, camera fit, export folder, and its reports still
                // on their way (another epoch).
                self.run.cancel();
                self.run.job_epoch += 1;
                self.run.running_stage = None;
                self.run.comparing = false;
                for s in &mut self.run.stages {
                    s.1 = StageState::Waiting;
                }
                self.results = state::Results::default();
                self.view.reset_for_job();
                self.view.load_view(path);
                self.results.truth = worker::load_truth(path).map(Arc::new);
                self.run.sent_job = None;
                self.view.remember_recent(path);
                self.submit();
            }
            Err(e) => {
                self.view.error = Some(e.to_string());
                self.run.status = "failed".into();
            }
        }
    }

    /// Opens what `path` holds: a job file, or a mesh or scan, which
    /// starts a new job with it (the New job window, filled in). Errors
    /// name the file.
    pub fn open_path(&mut self, path: &Path) {
        self.open_files(&[path.to_path_buf()]);
    }

    /// Files opened or dropped on the window: a job file opens; meshes and
    /// scans go into the New job window (a mesh as the CAD, clouds as scans).
    pub fn open_files(&mut self, files: &[PathBuf]) {
        let (jobs, data): (Vec<&PathBuf>, Vec<&PathBuf>) =
            files.iter().partition(|p| new_job::is_job_file(p));
        if let Some(j) = jobs.first() {
            self.open_job(j);
        }
        if !data.is_empty() {
            let data: Vec<PathBuf> = data.into_iter().cloned().collect();
            match self.view.new_job.as_mut() {
                Some(f) => f.add_files(&data),
                None => self.view.new_job = Some(new_job::NewJobForm::with_files(&data)),
            }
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

    /// Cancels the running request and sends `job` as the newest one.
    pub(super) fn send(&mut self, job: Job, compare: bool) {
        self.run.send(job, compare, &self.view.ctx);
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
        self.view.show_compare = true;
        self.send(job, true);
    }

    /// Records the job before an edit for undo (one entry per slider drag),
    /// then re-runs.
    pub(super) fn edited(&mut self, before: Job) {
        let dragging = self.view.ctx.input(|i| i.pointer.any_down());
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

    /// Writes the job to `path` (input paths relative to it) and makes it
    /// the app's job file.
    pub fn save_job_as(&mut self, path: &Path) -> Result<(), String> {
        let Some(job) = &self.doc.job else {
            return Err("no job loaded".into());
        };
        job.save_as(path).map_err(|e| e.to_string())?;
        self.view.save_view(path)?;
        self.doc.job_path = path.to_path_buf();
        self.doc.saved_job = self.doc.job.clone();
        self.view.remember_recent(path);
        Ok(())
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
        let (tx, ctx, epoch) = (
            self.run.tx.clone(),
            self.view.ctx.clone(),
            self.run.job_epoch,
        );
        std::thread::spawn(move || {
            let dev = scene::deviation_to_mesh(&mesh, &i.scan.points, &t, 10.0);
            let _ = tx.send((epoch, Msg::VariantDeviation(k + 1, dev, colour_scan)));
            ctx.request_repaint();
        });
    }

    /// Refits the burr plane from the picks and rebuilds its layers.
    pub fn refit_plane(&mut self) {
        let picks_layer = scene::picks_layer(&self.doc.picks);
        self.view.set_layer(picks_layer);
        let Some(i) = self.results.inputs.clone() else {
            return;
        };
        let scan = self
            .results
            .scan_tree
            .as_ref()
            .map(|t| (&i.scan.points[..], &**t));
        let fit = fit_burr_plane(&self.doc.picks, scan, &PlaneFitParams::default());
        self.view
            .remove_layers(|l| l.key == "burr.plane" || l.key == "burr.normal");
        if let Ok(f) = &fit {
            let bb = i.scan.aabb();
            let (c, half) = bb.map_or((Point3::origin(), 100.0), |b| {
                (b.center(), 0.6 * b.extent().max())
            });
            for l in scene::plane_layers(f, c, half) {
                self.view.set_layer(l);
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
                self.view.playback.pos = k;
            }
        }
        self.update_arm();
    }

    /// Runs a command of the menus, buttons and shortcuts.
    pub fn run_command(&mut self, c: Command) {
        match c {
            Command::NewJob => {
                if self.view.new_job.is_none() {
                    self.view.new_job = Some(new_job::NewJobForm::default());
                }
            }
            Command::OpenJob => {
                if let Some(p) = dialogs::pick_file("Open job", &["toml"], false) {
                    self.open_path(&p);
                } else {
                    self.view.open_path = self.doc.job_path.display().to_string();
                    self.view.show_open = true;
                }
            }
            Command::SaveJob => {
                let p = self.doc.job_path.clone();
                if let Err(e) = self.save_job_as(&p) {
                    self.view.error = Some(e);
                } else {
                    self.run.status = format!("saved {}", p.display());
                }
            }
            Command::SaveJobAs => {
                self.view.save_as_path = self.doc.job_path.display().to_string();
                self.view.show_save_as = true;
            }
            Command::Undo => self.undo(),
            Command::Redo => self.redo(),
            Command::Cancel => self.cancel(),
            Command::Export => {
                if self.view.export_dir.is_empty() {
                    self.view.export_dir = self
                        .doc
                        .job_path
                        .parent()
                        .map(|d| d.join("plan").display().to_string())
                        .unwrap_or_default();
                }
                self.view.export_message = None;
                self.view.show_export = true;
            }
            Command::Compare => self.compare_methods(),
            Command::FitView => self.view.viewport.fit(&self.view.layers),
            Command::TogglePlots => {
                self.view.settings.show_plots = !self.view.settings.show_plots;
                self.view.save_settings();
            }
            Command::AlignViews => {
                let n = self.doc.job.as_ref().map_or(0, |j| j.scans.len());
                self.view.align = Some(Alignment {
                    fixed: 0,
                    moving: usize::from(n > 1),
                    ..Default::default()
                });
            }
        }
    }

    /// Which scan file a point of the loaded scan came from.
    pub(super) fn scan_file_of(&self, p: &Point3) -> Option<usize> {
        let (i, tree) = (
            self.results.inputs.as_ref()?,
            self.results.scan_tree.as_ref()?,
        );
        let idx = tree.nearest(p)?.index;
        let mut start = 0;
        for (k, f) in i.scan_files.iter().enumerate() {
            if idx < start + f.count {
                return Some(k);
            }
            start += f.count;
        }
        None
    }

    /// What the viewport asked for (a pick added or moved).
    pub fn handle(&mut self, e: viewport::Event) {
        match e {
            viewport::Event::AddPick(p) => {
                if self.view.align.is_some() {
                    let file = self.scan_file_of(&p);
                    if let Some(a) = &mut self.view.align {
                        a.message = None;
                        if file == Some(a.fixed) {
                            a.fixed_points.push(p);
                        } else if file == Some(a.moving) {
                            a.moving_points.push(p);
                        } else {
                            a.message = Some(format!(
                                "that point is on scan file {}, neither of the two chosen",
                                file.map_or("?".into(), |f| (f + 1).to_string())
                            ));
                        }
                    }
                    return;
                }
                self.doc.picks.push(p);
                self.picks_changed();
            }
            viewport::Event::MovePick(k, p) => {
                if let Some(q) = self.doc.picks.get_mut(k) {
                    *q = p;
                    self.picks_changed();
                }
            }
        }
    }
}

pub(super) fn seg_b_thr(job: Option<&Job>) -> f64 {
    job.map_or(0.0, |j| j.params.segment.b_thr)
}

impl eframe::App for DeburrApp {
    fn ui(&mut self, ui: &mut egui::Ui, frame: &mut eframe::Frame) {
        self.poll();
        self.tick_playback(ui.ctx());
        for c in commands::pressed(ui.ctx()) {
            self.run_command(c);
        }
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
        let before = self.doc.job.clone();
        egui::Panel::top("menu").show(ui, |ui| self.menu_bar(ui));
        egui::Panel::right("pipeline")
            .default_size(350.0)
            .show(ui, |ui| {
                egui::ScrollArea::vertical()
                    .id_salt("pipeline scroll")
                    .show(ui, |ui| self.pipeline_panel(ui));
            });
        egui::Panel::left("side").exact_size(330.0).show(ui, |ui| {
            egui::ScrollArea::vertical().show(ui, |ui| self.side_panel(ui));
        });
        if self.view.settings.show_plots && self.results.plan.is_some() {
            egui::Panel::bottom("plots")
                .resizable(true)
                .default_size(280.0)
                .min_size(200.0)
                .show(ui, |ui| self.plots(ui));
        }
        egui::CentralPanel::default().show(ui, |ui| {
            let ev = self.view.viewport.show(ui, frame, &self.view.layers);
            if let Some(e) = ev {
                self.handle(e);
            }
        });
        self.dialogs(ui.ctx());
        if let Some(b) = before {
            if self.doc.job.as_ref() != Some(&b) && !self.job_replaced(&b) {
                self.edited(b);
            }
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

impl DeburrApp {
    /// Whether the job was replaced wholesale this frame (opened, undone):
    /// those manage their own history.
    pub(super) fn job_replaced(&self, before: &Job) -> bool {
        self.run.sent_job.as_ref() == self.doc.job.as_ref()
            && self.run.sent_job.as_ref() != Some(before)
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
            let mut app = DeburrApp::new(cc, job_path);
            if !files.is_empty() {
                app.open_files(&files);
            }
            Ok(Box::new(app))
        }),
    )
    .map_err(|e| anyhow::anyhow!("could not open the window: {e}"))
}
