//! The pipeline panel: one section per stage with its status, what it
//! produced and its parameters. The fields edit a copy of the job; an edit
//! is one [`Action::EditJob`].

use super::action::{Action, Shared};
use super::params_ui;
use super::state::StageState;
use super::style::{BAD, OK, WARN};
use crate::planner::core::progress::Stage;
use crate::planner::model::job::Job;
use crate::planner::model::method::Method;
use eframe::egui;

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
        StageState::NeedsInput(m) => (format!("waiting: {m}"), egui::Color32::GRAY),
        StageState::Skipped => ("not reached".into(), egui::Color32::GRAY),
    }
}

/// The pipeline panel (no state of its own beyond egui's open sections).
#[derive(Default)]
pub struct PipelinePanel;

impl PipelinePanel {
    pub fn ui(&mut self, ui: &mut egui::Ui, s: &Shared) -> Vec<Action> {
        let mut out = Vec::new();
        ui.strong("Pipeline");
        ui.label(
            egui::RichText::new("An edit re-runs only the stages after it; the view keeps the last result until the new one arrives.")
                .small(),
        );
        let mut job = s.doc.job.clone();
        for (stage, st) in &s.run.stages {
            stage_section(ui, s, *stage, st, job.as_mut(), &mut out);
        }
        if let Some(j) = job.filter(|j| Some(j) != s.doc.job.as_ref()) {
            out.push(Action::EditJob(Box::new(j)));
        }
        out
    }
}

fn stage_section(
    ui: &mut egui::Ui,
    s: &Shared,
    stage: Stage,
    st: &StageState,
    job: Option<&mut Job>,
    out: &mut Vec<Action>,
) {
    let (text, colour) = state_text(st);
    // A header does not wrap: a long failure message there would widen
    // the panel (and move the 3D view under the cursor); it goes below.
    let short = match st {
        StageState::Failed(_) => "failed".to_string(),
        StageState::NeedsInput(_) => "waiting for you".to_string(),
        _ => text,
    };
    let header = egui::RichText::new(format!("{}  —  {short}", stage_title(stage))).color(colour);
    let open_by_default = matches!(stage, Stage::Segment | Stage::Deform | Stage::Feed);
    egui::CollapsingHeader::new(header)
        .id_salt(("stage", stage.name()))
        .default_open(open_by_default)
        .show(ui, |ui| {
            if let StageState::Running(f, m) = st {
                // As wide as the panel's text, never past its edge.
                let w = ui
                    .available_width()
                    .min(ui.clip_rect().right() - ui.cursor().left() - 8.0);
                ui.add(
                    egui::ProgressBar::new(*f as f32)
                        .show_percentage()
                        .desired_width(w.max(40.0)),
                );
                ui.label(egui::RichText::new(m).small());
            }
            stage_results(ui, s, stage, out);
            if let Some(job) = job {
                stage_params(ui, stage, job);
            }
        });
    match st {
        StageState::Failed(m) => {
            ui.add(egui::Label::new(egui::RichText::new(m).color(BAD).small()).wrap());
        }
        StageState::NeedsInput(m) => {
            ui.add(
                egui::Label::new(
                    egui::RichText::new(format!("waiting: {m}"))
                        .color(egui::Color32::GRAY)
                        .small(),
                )
                .wrap(),
            );
        }
        _ => {}
    }
}

/// A stage's parameter fields, editing `job`.
fn stage_params(ui: &mut egui::Ui, stage: Stage, job: &mut Job) {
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
            egui::CollapsingHeader::new("check limits")
                .id_salt("check limits")
                .show(ui, |ui| super::checks_ui::checks(ui, &mut p.checks));
            egui::CollapsingHeader::new("robot")
                .id_salt("robot params")
                .show(ui, |ui| params_ui::robot(ui, &mut job.robot));
        }
    }
}

/// What a stage produced, above its parameters.
fn stage_results(ui: &mut egui::Ui, s: &Shared, stage: Stage, out: &mut Vec<Action>) {
    let r = s.results;
    match stage {
        Stage::Inputs => {
            if let Some(i) = &r.inputs {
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
            if let Some((fit, rmse)) = r.registration {
                ui.label(format!(
                    "Registration: fitness {:.1} %, inlier RMSE {rmse:.3} mm",
                    fit * 100.0
                ));
            }
        }
        Stage::Segment => {
            for l in &r.segment_summary {
                ui.label(l);
            }
        }
        Stage::Deform => {
            for l in &r.deform_summary {
                ui.label(l);
            }
            if !r.deform_summary.is_empty() {
                ui.horizontal(|ui| {
                    ui.label("Deformation shown:");
                    let mut m = s.view.show_method;
                    ui.radio_value(&mut m, Method::Nicp, "NICP");
                    ui.radio_value(&mut m, Method::Tcnicp, "TC-NICP");
                    if m != s.view.show_method {
                        out.push(Action::ShowDeformation(m));
                    }
                });
            }
            variants_list(ui, s, out);
        }
        Stage::Feed => {
            for l in &r.path_summary {
                ui.label(l);
            }
        }
        Stage::Export => {
            if let Some(plan) = &r.plan {
                let g = &plan.export.gate;
                if g.passed {
                    ui.colored_label(OK, format!("every one of {} targets passed", g.targets));
                } else {
                    ui.colored_label(BAD, format!("{} finding(s): see Export…", g.findings.len()));
                }
            }
        }
        _ => {}
    }
}

fn variants_list(ui: &mut egui::Ui, s: &Shared, out: &mut Vec<Action>) {
    let Some(v) = &s.results.variants else {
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
    egui::ScrollArea::vertical()
        .id_salt("variants")
        .max_height(180.0)
        .show(ui, |ui| {
            for (k, sc) in v.ranking.iter().enumerate() {
                let text = format!("{}. {}   {:.3} mm", k + 1, sc.variant.label(), sc.score_mm);
                let rich = if k == 0 {
                    egui::RichText::new(format!("{text}  (chosen)"))
                        .strong()
                        .color(OK)
                } else {
                    egui::RichText::new(text).weak()
                };
                if ui
                    .selectable_label(s.view.selected_variant == Some(k), rich)
                    .on_hover_text(format!(
                        "mean {:.3} mm, RMS {:.3} mm, {:.1} % within the reporting distance",
                        sc.mean_mm,
                        sc.rms_mm,
                        100.0 * sc.within
                    ))
                    .clicked()
                {
                    out.push(Action::SelectVariant(k));
                }
            }
        });
}
