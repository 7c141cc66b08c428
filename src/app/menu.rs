//! The menu bar: File, Edit, Run and View, and the undo, redo and export
//! buttons beside them.

use super::action::{Action, Shared};
use super::commands::{self, Command};
use eframe::egui;

/// The menu bar (no state of its own: what is enabled comes from the app).
#[derive(Default)]
pub struct MenuBar;

impl MenuBar {
    pub fn ui(&mut self, ui: &mut egui::Ui, s: &Shared) -> Vec<Action> {
        let mut out = Vec::new();
        let (can_undo, can_redo) = (s.doc.can_undo(), s.doc.can_redo());
        let has_plan = s.results.plan.is_some();
        egui::MenuBar::new().ui(ui, |ui| {
            ui.menu_button("File", |ui| {
                for c in [
                    Command::NewJob,
                    Command::OpenJob,
                    Command::SaveJob,
                    Command::SaveJobAs,
                ] {
                    let always = matches!(c, Command::NewJob | Command::OpenJob);
                    if commands::menu_item(ui, c, always || s.doc.job.is_some()) {
                        out.push(Action::Command(c));
                    }
                }
                ui.menu_button("Recent", |ui| recent_menu(ui, s, &mut out));
                ui.separator();
                if commands::menu_item(ui, Command::Export, has_plan) {
                    out.push(Action::Command(Command::Export));
                }
            });
            ui.menu_button("Edit", |ui| {
                if commands::menu_item(ui, Command::Undo, can_undo) {
                    out.push(Action::Command(Command::Undo));
                }
                if commands::menu_item(ui, Command::Redo, can_redo) {
                    out.push(Action::Command(Command::Redo));
                }
            });
            ui.menu_button("Run", |ui| {
                let items = [
                    (Command::Cancel, s.run.running),
                    (Command::Compare, s.results.segment.is_some()),
                    (Command::AlignViews, s.results.inputs.is_some()),
                    (Command::AlignCad, s.results.inputs.is_some()),
                ];
                for (c, enabled) in items {
                    if commands::menu_item(ui, c, enabled) {
                        out.push(Action::Command(c));
                    }
                }
            });
            ui.menu_button("View", |ui| {
                for c in [Command::FitView, Command::FitCell, Command::TogglePlots] {
                    if commands::menu_item(ui, c, true) {
                        out.push(Action::Command(c));
                    }
                }
            });
            ui.separator();
            let buttons = [
                (Command::Undo, "Undo", can_undo),
                (Command::Redo, "Redo", can_redo),
                (Command::Export, "Export…", has_plan),
            ];
            for (c, label, enabled) in buttons {
                if ui
                    .add_enabled(enabled, egui::Button::new(label))
                    .on_hover_text(commands::tooltip(ui.ctx(), c))
                    .clicked()
                {
                    out.push(Action::Command(c));
                }
            }
        });
        out
    }
}

/// The Recent menu: the job files opened last; those gone from the disk
/// disabled and marked, and how many were taken off the list at start.
fn recent_menu(ui: &mut egui::Ui, s: &Shared, out: &mut Vec<Action>) {
    if s.view.settings.recent.is_empty() {
        ui.label("(none yet)");
    }
    if !s.view.recent_dropped.is_empty() {
        let n = s.view.recent_dropped.len();
        ui.label(
            egui::RichText::new(format!(
                "{n} job file{} no longer there, taken off the list",
                if n == 1 { "" } else { "s" }
            ))
            .small(),
        )
        .on_hover_text(
            s.view
                .recent_dropped
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join("\n"),
        );
    }
    for p in &s.view.settings.recent {
        let there = p.exists();
        let text = if there {
            p.display().to_string()
        } else {
            format!("{} (no longer there)", p.display())
        };
        let b = ui.add_enabled(there, egui::Button::new(text));
        if b.clicked() {
            out.push(Action::OpenJob(p.clone()));
            ui.close();
        }
    }
}
