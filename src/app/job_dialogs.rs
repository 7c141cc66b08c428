//! The job's windows: Open, Save as, New job, and the error dialog.

use super::action::{Action, Shared};
use super::file_pick::{self, JOBS};
use super::new_job::NewJobForm;
use super::style::ERROR_TEXT;
use eframe::egui;
use std::path::PathBuf;

/// A window with one path field: open or not, and the path typed.
#[derive(Default)]
pub struct PathDialog {
    pub open: bool,
    pub path: String,
}

/// What a [`PathDialog`] window says and does.
struct PathWindow<'a> {
    title: &'a str,
    label: &'a str,
    id: &'a str,
    /// A Browse… button: the native dialog's title and whether it saves.
    browse: Option<(&'a str, bool)>,
    button: &'a str,
}

impl PathDialog {
    pub fn show(&mut self, path: &std::path::Path) {
        self.path = path.display().to_string();
        self.open = true;
    }

    /// The window; the path when its button is clicked (or Enter pressed
    /// in the field).
    fn ui(&mut self, ctx: &egui::Context, w: PathWindow) -> Option<PathBuf> {
        if !self.open {
            return None;
        }
        let (mut open, mut go) = (true, false);
        egui::Window::new(w.title).open(&mut open).show(ctx, |ui| {
            ui.horizontal(|ui| {
                let l = ui.label(w.label);
                let r = ui
                    .add(
                        egui::TextEdit::singleline(&mut self.path)
                            .desired_width(360.0)
                            .id_salt(w.id),
                    )
                    .labelled_by(l.id);
                file_pick::path_end(ui, &self.path, 360.0);
                // Enter in the field does what the button does.
                go |= r.lost_focus() && ui.input(|i| i.key_pressed(egui::Key::Enter));
                if let Some((title, save)) = w.browse {
                    if ui.button("Browse…").clicked() {
                        let typed = std::path::Path::new(self.path.trim());
                        let (dir, name) = (
                            typed.parent(),
                            typed
                                .file_name()
                                .map_or("job.deburr.toml".into(), |n| n.to_string_lossy()),
                        );
                        let p = if save {
                            file_pick::save_file(title, &[JOBS], dir, &name)
                        } else {
                            file_pick::open_file(title, &[JOBS], dir)
                        };
                        if let Some(p) = p {
                            self.path = p.display().to_string();
                        }
                    }
                }
            });
            go |= ui.button(w.button).clicked();
        });
        if !open {
            self.open = false;
        }
        go.then(|| PathBuf::from(self.path.trim()))
    }
}

/// File → Save as: the job file to write.
#[derive(Default)]
pub struct SaveAsDialog(pub PathDialog);

impl SaveAsDialog {
    pub fn ui(&mut self, ctx: &egui::Context) -> Vec<Action> {
        let w = PathWindow {
            title: "Save job as",
            label: "Job file",
            id: "save as path",
            browse: Some(("Save job as", true)),
            button: "Save",
        };
        self.0.ui(ctx, w).map(Action::SaveAs).into_iter().collect()
    }
}

/// File → Open (without a native dialog): the file to open.
#[derive(Default)]
pub struct OpenDialog(pub PathDialog);

impl OpenDialog {
    pub fn ui(&mut self, ctx: &egui::Context) -> Vec<Action> {
        let w = PathWindow {
            title: "Open job",
            label: "Job file to open",
            id: "open path",
            browse: None,
            button: "Open",
        };
        self.0
            .ui(ctx, w)
            .map(Action::OpenPath)
            .into_iter()
            .collect()
    }
}

/// An error (a file that could not be opened, read or written: the
/// message names it) as a dialog until dismissed.
pub fn error_window(ctx: &egui::Context, s: &Shared) -> Vec<Action> {
    let Some(e) = &s.view.error else {
        return Vec::new();
    };
    let mut ok = false;
    egui::Window::new("Error")
        .collapsible(false)
        .resizable(false)
        .anchor(egui::Align2::CENTER_CENTER, egui::vec2(0.0, 0.0))
        .show(ctx, |ui| {
            ui.set_max_width(520.0);
            ui.colored_label(ERROR_TEXT, e);
            ok = ui.button("OK").clicked()
                || ui
                    .input(|i| i.key_pressed(egui::Key::Enter) || i.key_pressed(egui::Key::Escape));
        });
    if ok {
        vec![Action::DismissError]
    } else {
        Vec::new()
    }
}

/// File → New: the form; "Create job" writes the job file, and the app
/// opens it (the form closes once it has).
pub fn new_job_window(ctx: &egui::Context, form: &mut Option<NewJobForm>) -> Vec<Action> {
    let Some(f) = form.as_mut() else {
        return Vec::new();
    };
    let mut open = true;
    let mut create = false;
    // Taller than the window (many scans, many dimensions): it scrolls.
    let room = ctx.content_rect().height() - 80.0;
    // Sized to its content (a resizable window with a scroll area opens at
    // egui's default height and hid "Create job"), at most the window's.
    egui::Window::new("New job")
        .open(&mut open)
        .default_width(640.0)
        .resizable(false)
        .show(ctx, |ui| {
            egui::ScrollArea::vertical().id_salt("new job scroll").max_height(room.max(200.0)).min_scrolled_height(room.max(200.0)).show(ui, |ui| {
                ui.label("Your CAD mesh and scan file(s) (or drop them on the window); the picks on the parting line come after, Ctrl+click on the scan.");
                create = f.ui(ui);
            });
        });
    let mut out = Vec::new();
    if create {
        match f.create() {
            Ok(path) => out.push(Action::OpenNewJob(path)),
            Err(e) => f.message = Some(e),
        }
    }
    if !open {
        *form = None;
    }
    out
}
