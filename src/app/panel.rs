//! The menu bar and the side panel: the pipeline (one section per stage
//! with its status and parameters), the layers, the view and the picks.

use super::commands::{self, Command};
use super::{params_ui, DeburrApp, StageState};
use crate::planner::core::progress::Stage;
use crate::planner::model::method::Method;
use crate::render::layers::Legend;
use eframe::egui;

pub(super) const OK: egui::Color32 = egui::Color32::from_rgb(120, 210, 120);
pub(super) const WARN: egui::Color32 = egui::Color32::from_rgb(240, 170, 60);
pub(super) const BAD: egui::Color32 = egui::Color32::from_rgb(230, 90, 90);

/// What a stage is called in the panel.
pub fn stage_title(s: Stage) -> &'static str {
    match s {
        Stage::Inputs => "Inputs",
        Stage::Prep => "Prep (stitch, voxel, outliers, normals)",
        Stage::Rigid => "Rigid registration",
        Stage::Segment => "Burr segmentation",
        Stage::Deform => "Deform / variants",
        Stage::Path => "Tool path",
        Stage::Heights => "Burr height",
        Stage::Feed => "Feed rate",
        Stage::Export => "Export gate",
    }
}

/// A stage's status in words and colour.
pub fn state_text(st: &StageState) -> (String, egui::Color32) {
    match st {
        StageState::Waiting => ("waiting".into(), egui::Color32::GRAY),
        StageState::Stale => ("stale".into(), WARN),
        StageState::Running(f, _) => (format!("running {:.0} %", f * 100.0), WARN),
        StageState::Ran(s) => (format!("up to date ({s:.2} s)"), OK),
        StageState::Cached => ("up to date (cached)".into(), OK),
        StageState::Failed(m) => (format!("failed: {m}"), BAD),
        StageState::Skipped => ("not reached".into(), egui::Color32::GRAY),
    }
}

impl DeburrApp {
    pub(super) fn menu_bar(&mut self, ui: &mut egui::Ui) {
        let mut run = None;
        egui::MenuBar::new().ui(ui, |ui| {
            ui.menu_button("File", |ui| {
                for c in [
                    Command::NewJob,
                    Command::OpenJob,
                    Command::SaveJob,
                    Command::SaveJobAs,
                ] {
                    let always = matches!(c, Command::NewJob | Command::OpenJob);
                    if commands::menu_item(ui, c, always || self.doc.job.is_some()) {
                        run = Some(c);
                    }
                }
                ui.menu_button("Recent", |ui| {
                    if self.view.settings.recent.is_empty() {
                        ui.label("(none yet)");
                    }
                    for p in self.view.settings.recent.clone() {
                        if ui.button(p.display().to_string()).clicked() {
                            self.open_job(&p);
                            ui.close();
                        }
                    }
                });
                ui.separator();
                if commands::menu_item(ui, Command::Export, self.results.plan.is_some()) {
                    run = Some(Command::Export);
                }
            });
            ui.menu_button("Edit", |ui| {
                if commands::menu_item(ui, Command::Undo, self.can_undo()) {
                    run = Some(Command::Undo);
                }
                if commands::menu_item(ui, Command::Redo, self.can_redo()) {
                    run = Some(Command::Redo);
                }
            });
            ui.menu_button("Run", |ui| {
                if commands::menu_item(ui, Command::Cancel, self.run.running) {
                    run = Some(Command::Cancel);
                }
                if commands::menu_item(ui, Command::Compare, self.results.segment.is_some()) {
                    run = Some(Command::Compare);
                }
                if commands::menu_item(ui, Command::AlignViews, self.results.inputs.is_some()) {
                    run = Some(Command::AlignViews);
                }
            });
            ui.menu_button("View", |ui| {
                for c in [Command::FitView, Command::TogglePlots] {
                    if commands::menu_item(ui, c, true) {
                        run = Some(c);
                    }
                }
            });
            ui.separator();
            for c in [Command::Undo, Command::Redo] {
                let enabled = if c == Command::Undo {
                    self.can_undo()
                } else {
                    self.can_redo()
                };
                let label = if c == Command::Undo { "Undo" } else { "Redo" };
                if ui
                    .add_enabled(enabled, egui::Button::new(label))
                    .on_hover_text(commands::tooltip(ui.ctx(), c))
                    .clicked()
                {
                    run = Some(c);
                }
            }
            if ui
                .add_enabled(self.results.plan.is_some(), egui::Button::new("Export…"))
                .on_hover_text(commands::tooltip(ui.ctx(), Command::Export))
                .clicked()
            {
                run = Some(Command::Export);
            }
        });
        if let Some(c) = run {
            self.run_command(c);
        }
    }

    pub(super) fn side_panel(&mut self, ui: &mut egui::Ui) {
        ui.heading("deburr");
        ui.label(egui::RichText::new(self.doc.job_path.display().to_string()).small());
        // One line whatever the status says (the panels below keep their place).
        ui.horizontal(|ui| {
            if self.run.running {
                ui.spinner();
                if ui
                    .small_button("Cancel")
                    .on_hover_text(commands::tooltip(ui.ctx(), Command::Cancel))
                    .clicked()
                {
                    self.cancel();
                }
            }
            ui.add(egui::Label::new(&self.run.status).truncate())
                .on_hover_text(&self.run.status);
        });
        ui.separator();
        self.layers_section(ui);
        ui.separator();
        ui.strong("View");
        self.view.viewport.controls(ui, &self.view.layers);
        ui.separator();
        self.picks_section(ui);
        ui.separator();
        self.robot_section(ui);
    }

    /// The pipeline: each stage's status, results and parameters.
    pub(super) fn pipeline_panel(&mut self, ui: &mut egui::Ui) {
        ui.strong("Pipeline");
        ui.label(
            egui::RichText::new("An edit re-runs only the stages after it; the view keeps the last result until the new one arrives.")
                .small(),
        );
        for k in 0..self.run.stages.len() {
            self.stage_section(ui, k);
        }
    }

    fn stage_section(&mut self, ui: &mut egui::Ui, k: usize) {
        let (stage, st) = self.run.stages[k].clone();
        let (text, colour) = state_text(&st);
        // A header does not wrap: a long failure message there would widen
        // the panel (and move the 3D view under the cursor); it goes below.
        let short = match &st {
            StageState::Failed(_) => "failed".to_string(),
            _ => text,
        };
        let header =
            egui::RichText::new(format!("{}  —  {short}", stage_title(stage))).color(colour);
        let open_by_default = matches!(stage, Stage::Segment | Stage::Deform | Stage::Feed);
        egui::CollapsingHeader::new(header)
            .id_salt(("stage", stage.name()))
            .default_open(open_by_default)
            .show(ui, |ui| {
                if let StageState::Running(f, m) = &st {
                    ui.add(egui::ProgressBar::new(*f as f32).show_percentage());
                    ui.label(egui::RichText::new(m).small());
                }
                self.stage_results(ui, stage);
                let Some(job) = self.doc.job.as_mut() else {
                    return;
                };
                let p = &mut job.params;
                match stage {
                    Stage::Inputs => {
                        ui.horizontal(|ui| {
                            ui.add(egui::DragValue::new(&mut job.seed)).on_hover_text(
                                "one seed for every random choice of the job (RANSAC, sampling)",
                            );
                            ui.label("seed");
                        });
                    }
                    Stage::Prep => {
                        params_ui::prep(ui, &mut p.prep);
                    }
                    Stage::Rigid => {
                        params_ui::rigid(ui, &mut p.rigid);
                    }
                    Stage::Segment => {
                        params_ui::segment(ui, &mut p.segment);
                    }
                    Stage::Deform => {
                        ui.label("Method");
                        params_ui::method(ui, &mut job.method);
                        egui::CollapsingHeader::new("non-rigid ICP")
                            .id_salt("deform params")
                            .show(ui, |ui| params_ui::deform(ui, &mut p.deform));
                        egui::CollapsingHeader::new("tolerance variants")
                            .id_salt("variant params")
                            .show(ui, |ui| params_ui::variants(ui, &mut p.variants));
                    }
                    Stage::Path => {
                        params_ui::path(ui, &mut p.path);
                    }
                    Stage::Heights => {
                        params_ui::heights(ui, &mut p.heights);
                    }
                    Stage::Feed => {
                        params_ui::feed(ui, &mut p.feed);
                    }
                    Stage::Export => {
                        params_ui::export(ui, &mut p.export);
                        egui::CollapsingHeader::new("robot")
                            .id_salt("robot params")
                            .show(ui, |ui| params_ui::robot(ui, &mut job.robot));
                    }
                }
            });
        if let StageState::Failed(m) = &st {
            ui.add(egui::Label::new(egui::RichText::new(m).color(BAD).small()).wrap());
        }
    }

    /// What a stage produced, above its parameters.
    fn stage_results(&mut self, ui: &mut egui::Ui, stage: Stage) {
        match stage {
            Stage::Inputs => {
                if let Some(i) = &self.results.inputs {
                    ui.label(format!(
                        "CAD: {} ({}, {} vertices, {})",
                        i.cad_file.path, i.cad_file.format, i.cad_file.count, i.cad_file.units
                    ));
                    for f in &i.scan_files {
                        ui.label(format!(
                            "Scan: {} ({}, {} points, {})",
                            f.path, f.format, f.count, f.units
                        ));
                    }
                }
            }
            Stage::Rigid => {
                if let Some((fit, rmse)) = self.results.registration {
                    ui.label(format!(
                        "Registration: fitness {:.1} %, inlier RMSE {rmse:.3} mm",
                        fit * 100.0
                    ));
                }
            }
            Stage::Segment => {
                for l in &self.results.segment_summary {
                    ui.label(l);
                }
            }
            Stage::Deform => {
                for l in &self.results.deform_summary {
                    ui.label(l);
                }
                if !self.results.deform_summary.is_empty() {
                    ui.horizontal(|ui| {
                        ui.label("Deformation shown:");
                        let before = self.view.show_method;
                        ui.radio_value(&mut self.view.show_method, Method::Nicp, "NICP");
                        ui.radio_value(&mut self.view.show_method, Method::Tcnicp, "TC-NICP");
                        if self.view.show_method != before {
                            self.show_deformation(self.view.show_method);
                        }
                    });
                }
                self.variants_list(ui);
            }
            Stage::Feed | Stage::Export => {
                if stage == Stage::Feed {
                    for l in &self.results.path_summary {
                        ui.label(l);
                    }
                }
                if stage == Stage::Export {
                    if let Some(plan) = &self.results.plan {
                        let g = &plan.export.gate;
                        if g.passed {
                            ui.colored_label(
                                OK,
                                format!("every one of {} targets passed", g.targets),
                            );
                        } else {
                            ui.colored_label(
                                BAD,
                                format!("{} finding(s): see Export…", g.findings.len()),
                            );
                        }
                    }
                }
            }
            _ => {}
        }
    }

    fn variants_list(&mut self, ui: &mut egui::Ui) {
        let Some(v) = self.results.variants.clone() else {
            return;
        };
        ui.separator();
        ui.strong("Tolerance variants");
        for i in &v.influence {
            ui.label(
                egui::RichText::new(format!(
                    "{}: moves the contour {:.2} mm{}",
                    i.dimension,
                    i.contour_shift_mm,
                    if i.varied { ", varied" } else { "" }
                ))
                .small(),
            );
        }
        ui.label("score: truncated RMS point-to-plane distance (lower is better)");
        let mut pick = None;
        egui::ScrollArea::vertical()
            .id_salt("variants")
            .max_height(180.0)
            .show(ui, |ui| {
                for (k, s) in v.ranking.iter().enumerate() {
                    let text = format!("{}. {}   {:.3} mm", k + 1, s.variant.label(), s.score_mm);
                    let rich = if k == 0 {
                        egui::RichText::new(format!("{text}  (chosen)"))
                            .strong()
                            .color(OK)
                    } else {
                        egui::RichText::new(text).weak()
                    };
                    if ui
                        .selectable_label(self.view.selected_variant == Some(k), rich)
                        .on_hover_text(format!(
                            "mean {:.3} mm, RMS {:.3} mm, {:.1} % within the reporting distance",
                            s.mean_mm,
                            s.rms_mm,
                            100.0 * s.within
                        ))
                        .clicked()
                    {
                        pick = Some(k);
                    }
                }
            });
        if let Some(k) = pick {
            self.select_variant(k);
        }
    }

    fn layers_section(&mut self, ui: &mut egui::Ui) {
        ui.strong("Layers");
        for l in &mut self.view.layers {
            ui.horizontal(|ui| {
                ui.checkbox(&mut l.visible, &l.name);
            });
            if l.visible && l.modes.len() > 1 {
                egui::ComboBox::from_id_salt(format!("mode {}", l.key))
                    .selected_text(l.modes[l.active_mode].name.clone())
                    .show_ui(ui, |ui| {
                        for (k, m) in l.modes.iter().enumerate() {
                            ui.selectable_value(&mut l.active_mode, k, &m.name);
                        }
                    });
            }
            if l.visible && matches!(&*l.geometry, crate::render::Geometry::Mesh { .. }) {
                ui.horizontal(|ui| {
                    ui.add(egui::Slider::new(&mut l.opacity, 0.05..=1.0).text("opacity"));
                    ui.checkbox(&mut l.wireframe, "wire");
                });
            }
            if l.visible {
                if let Some(m) = l.mode() {
                    legend(ui, &m.legend);
                }
            }
        }
    }

    fn picks_section(&mut self, ui: &mut egui::Ui) {
        ui.strong("Picks for the burr growth plane");
        ui.label("Ctrl+click the scan to add a pick; drag a marker to move it.");
        let mut remove = None;
        for (k, p) in self.doc.picks.iter().enumerate() {
            ui.horizontal(|ui| {
                let res = match &self.doc.plane {
                    Some(Ok(f)) => format!(
                        "  {:+.2} mm",
                        f.pick_residuals_mm.get(k).copied().unwrap_or(0.0)
                    ),
                    _ => String::new(),
                };
                ui.label(format!(
                    "{}: ({:.1}, {:.1}, {:.1}){res}",
                    k + 1,
                    p.x,
                    p.y,
                    p.z
                ));
                if ui
                    .small_button("delete")
                    .on_hover_text("delete this pick")
                    .clicked()
                {
                    remove = Some(k);
                }
            });
        }
        if let Some(k) = remove {
            self.doc.picks.remove(k);
            self.picks_changed();
        }
        match &self.doc.plane {
            Some(Ok(f)) => {
                let n = f.plane.normal;
                ui.label(format!(
                    "normal ({:.4}, {:.4}, {:.4}), RMS {:.3} mm over {} picks + {} scan points",
                    n.x,
                    n.y,
                    n.z,
                    f.rms_mm,
                    f.pick_inliers.iter().filter(|&&b| b).count(),
                    f.scan_points
                ));
            }
            Some(Err(e)) => {
                ui.colored_label(WARN, e);
            }
            None => {}
        }
    }
}

/// A legend: a colour bar with its range and unit, or swatches.
fn legend(ui: &mut egui::Ui, l: &Legend) {
    match l {
        Legend::None => {}
        Legend::Bar { map, range, unit } => {
            let (rect, _) = ui.allocate_exact_size(
                egui::vec2(ui.available_width().min(220.0), 12.0),
                egui::Sense::hover(),
            );
            let n = 48;
            for k in 0..n {
                let t = (k as f32 + 0.5) / n as f32;
                let c = map.eval_u8(t);
                let x0 = rect.left() + rect.width() * k as f32 / n as f32;
                let x1 = rect.left() + rect.width() * (k + 1) as f32 / n as f32;
                ui.painter().rect_filled(
                    egui::Rect::from_x_y_ranges(x0..=x1, rect.y_range()),
                    0.0,
                    egui::Color32::from_rgb(c[0], c[1], c[2]),
                );
            }
            ui.horizontal(|ui| {
                ui.label(egui::RichText::new(format!("{:.2} {unit}", range[0])).small());
                ui.label(
                    egui::RichText::new(format!("… {:.2} {unit} ({})", range[1], map.name()))
                        .small(),
                );
            });
        }
        Legend::Categories(c) => {
            ui.horizontal_wrapped(|ui| {
                for (rgb, label) in c {
                    let (r, _) =
                        ui.allocate_exact_size(egui::vec2(10.0, 10.0), egui::Sense::hover());
                    ui.painter().rect_filled(
                        r,
                        2.0,
                        egui::Color32::from_rgb(rgb[0], rgb[1], rgb[2]),
                    );
                    ui.label(egui::RichText::new(label).small());
                }
            });
        }
    }
}
