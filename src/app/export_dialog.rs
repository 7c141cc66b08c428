//! The Export window: the plan's summary, the gate's verdict with every
//! check and finding (a click shows it in 3D), the export folder and
//! "Write files", and a preview of the RAPID module(s). A refused plan can
//! be written anyway after a confirmation that lists every failure, as
//! `deburr plan --force` writes it (the failures at the program's top). The
//! window fits the app's window and scrolls inside.

use super::action::{Action, Shared};
use super::style::{BAD, MARGINAL, OK};
use eframe::egui;
use std::path::PathBuf;

/// The Export window's state: open or not, the folder typed, and what the
/// last write said.
#[derive(Default)]
pub struct ExportDialog {
    pub open: bool,
    /// The export folder of this job (empty: `plan/` beside the job file).
    pub dir: String,
    pub message: Option<Result<String, String>>,
    /// "Write anyway" was clicked: the confirmation is open.
    pub confirm_force: bool,
}

impl ExportDialog {
    /// Opens the window, on `plan/` beside the job where no folder was chosen.
    pub fn show(&mut self, job_path: &std::path::Path) {
        if self.dir.is_empty() {
            self.dir = job_path
                .parent()
                .map(|d| d.join("plan").display().to_string())
                .unwrap_or_default();
        }
        self.message = None;
        self.confirm_force = false;
        self.open = true;
    }

    pub fn ui(&mut self, ctx: &egui::Context, s: &Shared) -> Vec<Action> {
        let mut out = Vec::new();
        if !self.open {
            return out;
        }
        let mut open = true;
        let room = ctx.content_rect().size() - egui::vec2(40.0, 80.0);
        egui::Window::new("Export program")
            .open(&mut open)
            .default_size([640.0_f32.min(room.x), 560.0_f32.min(room.y)])
            .max_height(room.y.max(200.0))
            .show(ctx, |ui| {
                egui::ScrollArea::vertical()
                    .id_salt("export window")
                    .show(ui, |ui| {
                        let Some(plan) = &s.results.plan else {
                            ui.label("No plan yet: the pipeline has not reached the export stage.");
                            return;
                        };
                        // A refusal's ways forward first, where they are seen
                        // without scrolling; the plan and its checks below.
                        out.extend(remedies_section(ui, &plan.export.gate, s.doc.job.as_ref()));
                        for l in plan.summary_lines() {
                            ui.add(egui::Label::new(l).wrap());
                        }
                        ui.separator();
                        if let Some(i) = gate_section(ui, &plan.export.gate) {
                            out.push(Action::LookAt(i));
                        }
                        ui.separator();
                        out.extend(self.folder(ui, plan.export.gate.passed));
                        ui.separator();
                        rapid_preview(ui, plan);
                    });
            });
        if !open {
            self.open = false;
            self.confirm_force = false;
        }
        if self.confirm_force {
            if let Some(plan) = &s.results.plan {
                out.extend(self.force_confirmation(ctx, &plan.export.gate));
            }
        }
        out
    }

    /// The confirmation of a forced write: every failure, then "Write the
    /// refused program" or "Cancel".
    fn force_confirmation(
        &mut self,
        ctx: &egui::Context,
        gate: &crate::planner::stages::export::Gate,
    ) -> Option<Action> {
        let mut act = None;
        let room = ctx.content_rect().size() - egui::vec2(80.0, 160.0);
        egui::Modal::new(egui::Id::unique("force export")).show(ctx, |ui| {
            ui.set_max_width(room.x.clamp(300.0, 620.0));
            ui.heading("Write a refused program?");
            ui.add(
                egui::Label::new(
                    "The export gate refused this plan. The program would be written with every failure below as a comment at its top, as deburr plan --force writes it. Run it only after you have checked each of them on the part.",
                )
                .wrap(),
            );
            egui::ScrollArea::vertical()
                .id_salt("force failures")
                .max_height((room.y - 120.0).max(120.0))
                .show(ui, |ui| {
                    for c in gate.failed_checks() {
                        ui.add(egui::Label::new(egui::RichText::new(format!("FAILED {}", c.line())).color(BAD)).wrap());
                    }
                    for f in &gate.findings {
                        let t = egui::RichText::new(format!("FAILED {}", f.line())).color(BAD);
                        ui.add(egui::Label::new(t).wrap());
                    }
                });
            ui.separator();
            ui.horizontal(|ui| {
                if ui.button("Write the refused program").clicked() {
                    act = Some(Action::ExportForced(PathBuf::from(self.dir.trim())));
                    self.confirm_force = false;
                }
                if ui.button("Cancel").clicked() {
                    self.confirm_force = false;
                }
            });
        });
        act
    }

    /// The export folder, "Write files" (and "Write anyway…" for a refused
    /// plan) and what the last write said.
    fn folder(&mut self, ui: &mut egui::Ui, passed: bool) -> Option<Action> {
        ui.horizontal(|ui| {
            let l = ui.label("Folder");
            ui.add(
                egui::TextEdit::singleline(&mut self.dir)
                    .desired_width(360.0)
                    .id_salt("export dir"),
            )
            .labelled_by(l.id)
            .on_hover_text(
                "program.mod (and program_N.mod), trajectory.csv and report.json are written here",
            );
            super::file_pick::path_end(ui, &self.dir, 360.0);
            if ui.button("Browse…").clicked() {
                if let Some(d) = super::file_pick::folder(
                    "Export folder",
                    Some(std::path::Path::new(self.dir.trim())),
                ) {
                    self.dir = d.display().to_string();
                }
            }
        });
        let has_dir = !self.dir.trim().is_empty();
        let write = ui
            .horizontal(|ui| {
                let w = ui
                    .add_enabled(has_dir, egui::Button::new("Write files"))
                    .on_hover_text(if passed {
                        "write the RAPID module(s), trajectory.csv and report.json (each file atomically)"
                    } else {
                        "the plan was refused: only report.json is written, with every reason"
                    })
                    .clicked();
                if !passed
                    && ui
                        .add_enabled(has_dir, egui::Button::new("Write anyway…"))
                        .on_hover_text("write the refused program, its failures at its top (deburr plan --force); asks first")
                        .clicked()
                {
                    self.confirm_force = true;
                }
                w
            })
            .inner;
        match &self.message {
            Some(Ok(m)) => {
                ui.colored_label(OK, m);
            }
            Some(Err(m)) => {
                ui.colored_label(BAD, m);
            }
            None => {}
        }
        write.then(|| Action::Export(PathBuf::from(self.dir.trim())))
    }
}

/// The export gate's verdict, every plan check (green, amber, red) and
/// one link per finding. Returns the target of the check or finding clicked.
fn gate_section(ui: &mut egui::Ui, gate: &crate::planner::stages::export::Gate) -> Option<usize> {
    use crate::planner::stages::export::Verdict;
    let (green, amber, red) = (OK, MARGINAL, BAD);
    if gate.passed {
        ui.colored_label(
            green,
            format!(
                "Export gate: every one of {} targets and all {} plan checks passed",
                gate.targets,
                gate.checks.len()
            ),
        );
    } else {
        ui.colored_label(
            red,
            format!(
                "Export gate refused the plan: {} failed check(s), {} finding(s); no program is written (click one to see it in 3D)",
                gate.failed_checks().count(),
                gate.findings.len()
            ),
        );
    }
    let mut jump = None;
    egui::ScrollArea::vertical()
        .id_salt("findings")
        .max_height(180.0)
        .show(ui, |ui| {
            for c in &gate.checks {
                let col = match c.verdict {
                    Verdict::Pass => green,
                    Verdict::Marginal => amber,
                    Verdict::Fail => red,
                };
                let text = egui::RichText::new(c.line()).color(col).small();
                if c.targets.is_empty() {
                    ui.label(text);
                } else if ui.link(text).clicked() {
                    jump = c.targets.first().copied();
                }
            }
            for f in &gate.findings {
                let t = f.line();
                if ui.link(t).clicked() {
                    jump = Some(f.index);
                }
            }
        });
    jump
}

/// The ways forward from a refusal, numbered as `deburr remedy JOB N`
/// takes them: each that changes the job with an "Apply N" button (the
/// job changed as it says and planned again; Undo takes it back), the
/// operator's in words.
fn remedies_section(
    ui: &mut egui::Ui,
    gate: &crate::planner::stages::export::Gate,
    job: Option<&crate::planner::model::job::Job>,
) -> Option<Action> {
    let list = gate.remedies();
    if list.is_empty() {
        return None;
    }
    ui.strong("Ways forward");
    let mut out = None;
    for (k, r) in list.iter().enumerate() {
        ui.horizontal_wrapped(|ui| {
            if r.changes_job() {
                let b = ui
                    .button(format!("Apply {}", k + 1))
                    .on_hover_text("change the job as it says and plan again (Undo takes it back)");
                if b.clicked() {
                    if let Some(mut j) = job.cloned() {
                        if r.apply(&mut j).is_ok() {
                            out = Some(Action::EditJob(Box::new(j)));
                        }
                    }
                }
            } else if r.needs_scan() {
                let rescan = matches!(r.action, crate::planner::model::remedy::Action::Rescan { .. });
                let (label, hover, title) = if rescan {
                    ("Replace the scan", "the part scanned again with the scatter it names: the file replaces the job's scans, and the job is planned again (Undo takes it back)", "The part scanned again")
                } else {
                    ("Add a scan", "the file scanned from this view (drawn as a frustum in the 3D view): added to the job as one more view, and planned again (Undo takes it back)", "Scan from the suggested view")
                };
                let b = ui.button(format!("{label} {}", k + 1)).on_hover_text(hover);
                if b.clicked() {
                    let dir = job.and_then(|j| j.scans.first()).and_then(|s| s.path.parent().map(|p| p.to_path_buf()));
                    if let Some(p) = super::file_pick::open_file(
                        title,
                        &[super::file_pick::CLOUDS],
                        dir.as_deref(),
                    ) {
                        out = Some(Action::AddScan(Box::new((*r).clone()), p));
                    }
                }
            } else {
                ui.label(format!("{}.", k + 1));
            }
            ui.add(egui::Label::new(format!("[{}] {}", r.check, r.words)).wrap());
        });
    }
    ui.separator();
    out
}

/// The RAPID module(s) the plan would write, the first 400 lines of each.
fn rapid_preview(ui: &mut egui::Ui, plan: &crate::planner::pipeline::Plan) {
    use crate::planner::stages::export::rapid;
    ui.strong("RAPID preview");
    match rapid::render(&plan.export_input(), &plan.export, &rapid::today_utc()) {
        Ok(modules) => {
            egui::ScrollArea::vertical()
                .id_salt("rapid preview")
                .max_height(300.0)
                .show(ui, |ui| {
                    for m in &modules {
                        ui.label(egui::RichText::new(&m.file_name).strong());
                        let text: String = m.text.lines().take(400).collect::<Vec<_>>().join("\n");
                        ui.label(egui::RichText::new(text).monospace().small());
                    }
                });
        }
        Err(err) => {
            ui.colored_label(BAD, err.to_string());
        }
    }
}
