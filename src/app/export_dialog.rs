//! The Export window: the plan's summary, the gate's verdict with every
//! check and finding (a click shows it in 3D), the export folder and
//! "Write files", and a preview of the RAPID module(s).

use super::action::{Action, Shared};
use super::style::{BAD, MARGINAL, OK};
use eframe::egui;
use std::path::PathBuf;

fn pick_folder(title: &str) -> Option<PathBuf> {
    if std::env::var_os("DEBURR_NO_NATIVE_DIALOGS").is_some() {
        return None;
    }
    rfd::FileDialog::new().set_title(title).pick_folder()
}

/// The Export window's state: open or not, the folder typed, and what the
/// last write said.
#[derive(Default)]
pub struct ExportDialog {
    pub open: bool,
    /// The export folder of this job (empty: `plan/` beside the job file).
    pub dir: String,
    pub message: Option<Result<String, String>>,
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
        self.open = true;
    }

    pub fn ui(&mut self, ctx: &egui::Context, s: &Shared) -> Vec<Action> {
        let mut out = Vec::new();
        if !self.open {
            return out;
        }
        let mut open = true;
        egui::Window::new("Export program")
            .open(&mut open)
            .default_size([640.0, 560.0])
            .show(ctx, |ui| {
                let Some(plan) = &s.results.plan else {
                    ui.label("No plan yet: the pipeline has not reached the export stage.");
                    return;
                };
                for l in plan.summary_lines() {
                    ui.label(l);
                }
                ui.separator();
                if let Some(i) = gate_section(ui, &plan.export.gate) {
                    out.push(Action::LookAt(i));
                }
                ui.separator();
                out.extend(self.folder(ui));
                ui.separator();
                rapid_preview(ui, plan);
            });
        if !open {
            self.open = false;
        }
        out
    }

    /// The export folder, "Write files" and what the last write said.
    fn folder(&mut self, ui: &mut egui::Ui) -> Option<Action> {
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
            if ui.button("Browse…").clicked() {
                if let Some(d) = pick_folder("Export folder") {
                    self.dir = d.display().to_string();
                }
            }
        });
        let write = ui
            .add_enabled(
                !self.dir.trim().is_empty(),
                egui::Button::new("Write files"),
            )
            .on_hover_text(
                "write the RAPID module(s), trajectory.csv and report.json (each file atomically)",
            )
            .clicked();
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
                let t = format!(
                    "target {} (s = {:.1} mm): {}: {}",
                    f.index + 1,
                    f.s_mm,
                    f.check,
                    f.message
                );
                if ui.link(t).clicked() {
                    jump = Some(f.index);
                }
            }
        });
    jump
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
