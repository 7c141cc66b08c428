//! The input files watched on disk: every few seconds their size and
//! modification time are compared with what the loaded run read; a file
//! changed since (a new scan written over the old one) is named in a
//! banner with a Reload button, so the operator never plans, or trusts a
//! view of, a file that is no longer there.

use super::action::Action;
use super::style::WARN;
use crate::planner::stages::inputs::Inputs;
use eframe::egui;

/// Seconds between two looks at the files.
const EVERY_S: f64 = 2.0;

/// The files found changed, and when they were last looked at.
#[derive(Default)]
pub struct FileWatch {
    last_s: Option<f64>,
    /// The files the look was for, by their SHA-256 (new inputs are looked
    /// at at once).
    seen: Option<String>,
    pub changed: Vec<String>,
}

impl FileWatch {
    /// Looks at the files of `inputs` when it is time (`now_s`: the UI's
    /// clock), and asks for a frame at the next look.
    pub fn tick(&mut self, ctx: &egui::Context, now_s: f64, inputs: Option<&Inputs>) {
        let Some(inputs) = inputs else {
            self.changed.clear();
            return;
        };
        let files: String = std::iter::once(&inputs.cad_file)
            .chain(&inputs.scan_files)
            .map(|f| f.pin.sha256.as_str())
            .collect();
        let due = self.last_s.is_none_or(|t| now_s - t >= EVERY_S);
        if due || self.seen.as_ref() != Some(&files) {
            self.changed = inputs.changed_on_disk();
            self.last_s = Some(now_s);
            self.seen = Some(files);
        }
        ctx.request_repaint_after(std::time::Duration::from_secs_f64(EVERY_S));
    }

    /// The banner, when a file changed: its name and a Reload button.
    pub fn ui(&self, ui: &mut egui::Ui) -> Option<Action> {
        if self.changed.is_empty() {
            return None;
        }
        let mut out = None;
        egui::Frame::group(ui.style()).show(ui, |ui| {
            for f in &self.changed {
                ui.colored_label(
                    WARN,
                    format!("{f} changed on disk since it was loaded: the view and the plan are of the old file"),
                );
            }
            if ui
                .button("Reload")
                .on_hover_text("read the changed files again and re-run the plan")
                .clicked()
            {
                out = Some(Action::ReloadInputs);
            }
        });
        out
    }
}
