//! The app's windows: export (RAPID preview, the gate's findings, write
//! the files), open / save the job, the method comparison, and the manual
//! alignment of two views.

use super::worker::METHOD_COLOURS;
use super::DeburrApp;
use crate::planner::geometry::math::{iso_from_rows, iso_to_rows, rigid_from_pairs as align_pairs};
use eframe::egui;
use std::path::{Path, PathBuf};

/// A native file dialog (XDG desktop portal); `None` when cancelled or
/// when the desktop has no portal (the windows also take a typed path).
pub fn pick_file(title: &str, ext: &[&str], save: bool) -> Option<PathBuf> {
    if std::env::var_os("DEBURR_NO_NATIVE_DIALOGS").is_some() {
        return None;
    }
    let d = rfd::FileDialog::new()
        .set_title(title)
        .add_filter("deburr job", ext);
    if save {
        d.save_file()
    } else {
        d.pick_file()
    }
}

fn pick_folder(title: &str) -> Option<PathBuf> {
    if std::env::var_os("DEBURR_NO_NATIVE_DIALOGS").is_some() {
        return None;
    }
    rfd::FileDialog::new().set_title(title).pick_folder()
}

impl DeburrApp {
    pub(super) fn dialogs(&mut self, ctx: &egui::Context) {
        self.export_window(ctx);
        self.save_as_window(ctx);
        self.open_window(ctx);
        self.new_job_window(ctx);
        self.error_window(ctx);
        self.compare_window(ctx);
        self.align_window(ctx);
    }

    /// Writes the plan's files into `dir` as one run (as `deburr plan`
    /// does): refused plans write only report.json, with every reason.
    pub fn export_to(&mut self, dir: &Path) -> Result<String, String> {
        let Some(plan) = self.results.plan.clone() else {
            return Err("no plan yet".into());
        };
        use crate::planner::io::{run_id, RunFolder};
        let id = run_id(&self.doc.job_path.display().to_string());
        let progress = crate::planner::core::Progress::none();
        let mut folder = RunFolder::begin(dir, &id, &progress).map_err(|e| e.to_string())?;
        let w = plan
            .write_outputs(
                &mut folder,
                &crate::planner::stages::export::rapid::today_utc(),
                false,
            )
            .map_err(|e| e.to_string())?;
        folder
            .commit(serde_json::json!({"passed": w.program, "written_by_app": true}))
            .map_err(|e| e.to_string())?;
        if w.program {
            Ok(format!(
                "wrote {} in {} (run {id})",
                w.files.join(", "),
                dir.display()
            ))
        } else {
            let g = &plan.export.gate;
            let mut why: Vec<String> = g.failed_checks().map(|c| c.id.clone()).collect();
            if !g.findings.is_empty() {
                why.push(format!("{} target finding(s)", g.findings.len()));
            }
            Err(format!(
                "the gate refused the plan ({}): no program written; the reasons are in {}",
                why.join(", "),
                dir.join("report.json").display()
            ))
        }
    }

    fn export_window(&mut self, ctx: &egui::Context) {
        if !self.view.show_export {
            return;
        }
        let mut open = true;
        let mut jump = None;
        egui::Window::new("Export program")
            .open(&mut open)
            .default_size([640.0, 560.0])
            .show(ctx, |ui| {
                let Some(plan) = self.results.plan.clone() else {
                    ui.label("No plan yet: the pipeline has not reached the export stage.");
                    return;
                };
                for l in plan.summary_lines() {
                    ui.label(l);
                }
                ui.separator();
                jump = gate_section(ui, &plan.export.gate);
                ui.separator();
                self.export_folder(ui);
                ui.separator();
                rapid_preview(ui, &plan);
            });
        if !open {
            self.view.show_export = false;
        }
        if let Some(i) = jump {
            self.set_highlight(Some(i));
            if let Some(plan) = &self.results.plan {
                let p = plan.path.contact_robot(i);
                self.view.viewport.look_at(&p, 30.0);
            }
        }
    }

    /// The export folder, "Write files" and what the last write said.
    fn export_folder(&mut self, ui: &mut egui::Ui) {
        ui.horizontal(|ui| {
            let l = ui.label("Folder");
            ui.add(
                egui::TextEdit::singleline(&mut self.view.export_dir)
                    .desired_width(360.0)
                    .id_salt("export dir"),
            )
            .labelled_by(l.id)
            .on_hover_text(
                "program.mod (and program_N.mod), trajectory.csv and report.json are written here",
            );
            if ui.button("Browse…").clicked() {
                if let Some(d) = pick_folder("Export folder") {
                    self.view.export_dir = d.display().to_string();
                }
            }
        });
        if ui
            .add_enabled(
                !self.view.export_dir.trim().is_empty(),
                egui::Button::new("Write files"),
            )
            .on_hover_text(
                "write the RAPID module(s), trajectory.csv and report.json (each file atomically)",
            )
            .clicked()
        {
            let dir = PathBuf::from(self.view.export_dir.trim());
            self.view.export_message = Some(self.export_to(&dir));
            self.view.save_settings();
        }
        match &self.view.export_message {
            Some(Ok(m)) => {
                ui.colored_label(egui::Color32::from_rgb(120, 210, 120), m);
            }
            Some(Err(m)) => {
                ui.colored_label(egui::Color32::from_rgb(230, 90, 90), m);
            }
            None => {}
        }
    }

    fn save_as_window(&mut self, ctx: &egui::Context) {
        if !self.view.show_save_as {
            return;
        }
        let mut open = true;
        let mut done = false;
        egui::Window::new("Save job as")
            .open(&mut open)
            .show(ctx, |ui| {
                ui.horizontal(|ui| {
                    let l = ui.label("Job file");
                    ui.add(
                        egui::TextEdit::singleline(&mut self.view.save_as_path)
                            .desired_width(360.0)
                            .id_salt("save as path"),
                    )
                    .labelled_by(l.id);
                    if ui.button("Browse…").clicked() {
                        if let Some(p) = pick_file("Save job as", &["toml"], true) {
                            self.view.save_as_path = p.display().to_string();
                        }
                    }
                });
                if ui.button("Save").clicked() {
                    let p = PathBuf::from(self.view.save_as_path.trim());
                    match self.save_job_as(&p) {
                        Ok(()) => {
                            self.run.status = format!("saved {}", p.display());
                            done = true;
                        }
                        Err(e) => self.view.error = Some(format!("saving {}: {e}", p.display())),
                    }
                }
            });
        if !open || done {
            self.view.show_save_as = false;
        }
    }

    fn open_window(&mut self, ctx: &egui::Context) {
        if !self.view.show_open {
            return;
        }
        let mut open = true;
        let mut go = None;
        egui::Window::new("Open job")
            .open(&mut open)
            .show(ctx, |ui| {
                let mut enter = false;
                ui.horizontal(|ui| {
                    let l = ui.label("Job file to open");
                    let r = ui
                        .add(
                            egui::TextEdit::singleline(&mut self.view.open_path)
                                .desired_width(360.0)
                                .id_salt("open path"),
                        )
                        .labelled_by(l.id);
                    // Enter in the field opens, as the button does.
                    enter = r.lost_focus() && ui.input(|i| i.key_pressed(egui::Key::Enter));
                });
                if ui.button("Open").clicked() || enter {
                    go = Some(PathBuf::from(self.view.open_path.trim()));
                }
            });
        if let Some(p) = go {
            if super::new_job::is_job_file(&p) {
                self.open_job(&p);
                open = self.view.error.is_some();
            } else {
                // A mesh or a scan: a new job with it.
                self.open_path(&p);
                open = false;
            }
        }
        if !open {
            self.view.show_open = false;
        }
    }

    /// An error (a file that could not be opened, read or written: the
    /// message names it) as a dialog until dismissed.
    fn error_window(&mut self, ctx: &egui::Context) {
        let Some(e) = self.view.error.clone() else {
            return;
        };
        let mut ok = false;
        egui::Window::new("Error")
            .collapsible(false)
            .resizable(false)
            .anchor(egui::Align2::CENTER_CENTER, egui::vec2(0.0, 0.0))
            .show(ctx, |ui| {
                ui.set_max_width(520.0);
                ui.colored_label(egui::Color32::from_rgb(240, 120, 110), &e);
                ok = ui.button("OK").clicked()
                    || ui.input(|i| {
                        i.key_pressed(egui::Key::Enter) || i.key_pressed(egui::Key::Escape)
                    });
            });
        if ok {
            self.view.error = None;
        }
    }

    /// File → New: the form; "Create job" writes the job file and opens it.
    fn new_job_window(&mut self, ctx: &egui::Context) {
        let Some(mut form) = self.view.new_job.take() else {
            return;
        };
        let mut open = true;
        let mut create = false;
        egui::Window::new("New job")
            .open(&mut open)
            .default_width(640.0)
            .show(ctx, |ui| {
                ui.label("Your CAD mesh and scan file(s) (or drop them on the window); the picks on the parting line come after, Ctrl+click on the scan.");
                create = form.ui(ui);
            });
        if create {
            match form.create() {
                Ok(path) => {
                    self.open_job(&path);
                    if self.view.error.is_none() {
                        self.run.status = format!(
                            "new job {}: Ctrl+click at least 3 points on the parting line",
                            path.display()
                        );
                        return;
                    }
                }
                Err(e) => form.message = Some(e),
            }
        }
        if open {
            self.view.new_job = Some(form);
        }
    }

    fn compare_window(&mut self, ctx: &egui::Context) {
        if !self.view.show_compare {
            return;
        }
        let mut open = true;
        egui::Window::new("Method comparison")
            .open(&mut open)
            .default_width(620.0)
            .show(ctx, |ui| {
                if self.run.comparing {
                    ui.horizontal(|ui| {
                        ui.spinner();
                        ui.label(&self.run.status);
                    });
                }
                let Some(rows) = &self.results.comparison else {
                    ui.label("Planning with every method…");
                    return;
                };
                let truth = rows.iter().any(|r| r.trajectory.is_some());
                egui::Grid::new("compare grid").striped(true).show(ui, |ui| {
                    for h in ["method", "gate", "point-cloud RMSE", "path length", "cycle time", "saving"] {
                        ui.strong(h);
                    }
                    if truth {
                        for h in ["trajectory RMSE", "max", "coverage"] {
                            ui.strong(h);
                        }
                    }
                    ui.end_row();
                    for r in rows {
                        let rgb = METHOD_COLOURS
                            .iter()
                            .find(|c| c.0 == r.method)
                            .map_or([200; 3], |c| c.1);
                        ui.colored_label(
                            egui::Color32::from_rgb(rgb[0], rgb[1], rgb[2]),
                            r.method.name(),
                        );
                        if let Some(e) = &r.error {
                            ui.label(format!("failed: {e}"));
                            ui.end_row();
                            continue;
                        }
                        ui.label(if r.gate_passed { "passed" } else { "refused" });
                        ui.label(format!("{:.3} mm", r.pointcloud_rmse_mm));
                        ui.label(format!("{:.1} mm", r.length_mm));
                        ui.label(format!("{:.1} s", r.cycle_time_s));
                        ui.label(format!("{:.1} %", r.saving_pct));
                        if let Some((rmse, max, cov)) = r.trajectory {
                            ui.label(format!("{rmse:.3} mm"));
                            ui.label(format!("{max:.3} mm"));
                            ui.label(format!("{:.1} %", cov * 100.0));
                        }
                        ui.end_row();
                    }
                });
                if truth {
                    ui.label(
                        egui::RichText::new("trajectory: planned contact points (robot frame) against the true contour of this generated part (ground_truth.json)")
                            .small(),
                    );
                }
                ui.label(egui::RichText::new("Each method's path is a layer (\"Path by …\") in its colour.").small());
            });
        if !open {
            self.view.show_compare = false;
        }
    }

    fn align_window(&mut self, ctx: &egui::Context) {
        let Some(mut a) = self.view.align.take() else {
            return;
        };
        let files: Vec<String> = self
            .results
            .inputs
            .as_ref()
            .map(|i| i.scan_files.iter().map(|f| f.path.clone()).collect())
            .unwrap_or_default();
        let mut open = true;
        let mut apply = false;
        egui::Window::new("Align views manually")
            .open(&mut open)
            .default_width(480.0)
            .show(ctx, |ui| {
                ui.label("Ctrl+click corresponding points: on the fixed view and on the moving one, in the same order (3 or more pairs). Apply moves the moving file's T_scan_from_view; stitching then starts from there.");
                if files.len() < 2 {
                    ui.colored_label(
                        egui::Color32::from_rgb(240, 170, 60),
                        "the job has one scan file: manual alignment needs two (one per view)",
                    );
                }
                for (label, sel) in [("fixed", &mut a.fixed), ("moving", &mut a.moving)] {
                    egui::ComboBox::from_label(label)
                        .selected_text(files.get(*sel).cloned().unwrap_or_default())
                        .show_ui(ui, |ui| {
                            for (k, f) in files.iter().enumerate() {
                                ui.selectable_value(sel, k, f);
                            }
                        });
                }
                ui.label(format!(
                    "{} point(s) on the fixed view, {} on the moving one",
                    a.fixed_points.len(),
                    a.moving_points.len()
                ));
                match align_pairs(&a.moving_points, &a.fixed_points) {
                    Ok((_, rms)) => {
                        ui.label(format!("fit RMS {rms:.3} mm over {} pairs", a.fixed_points.len()));
                    }
                    Err(e) => {
                        ui.colored_label(egui::Color32::from_rgb(240, 170, 60), e);
                    }
                }
                if let Some(m) = &a.message {
                    ui.colored_label(egui::Color32::from_rgb(240, 170, 60), m);
                }
                ui.horizontal(|ui| {
                    if ui.button("Clear").clicked() {
                        a.fixed_points.clear();
                        a.moving_points.clear();
                    }
                    if ui
                        .add_enabled(a.fixed != a.moving, egui::Button::new("Apply"))
                        .clicked()
                    {
                        apply = true;
                    }
                });
            });
        if apply {
            match self.apply_alignment(&a) {
                Ok(()) => return,
                Err(e) => a.message = Some(e),
            }
        }
        if open {
            self.view.align = Some(a);
        }
    }

    /// Moves the moving scan file by the rigid fit of its picked points to
    /// the fixed file's (robot frame), written into its `T_scan_from_view`.
    pub fn apply_alignment(&mut self, a: &super::Alignment) -> Result<(), String> {
        let (m, _) = align_pairs(&a.moving_points, &a.fixed_points)?;
        let Some(job) = self.doc.job.as_mut() else {
            return Err("no job loaded".into());
        };
        let before = job.clone();
        let s = job
            .scans
            .get_mut(a.moving)
            .ok_or_else(|| format!("no scan file {}", a.moving + 1))?;
        let r_rs = iso_from_rows(&before.t_robot_from_scan).map_err(|e| e.to_string())?;
        let t_sv = iso_from_rows(&s.t_scan_from_view).map_err(|e| e.to_string())?;
        // robot = R_rs · T_sv · x; moved: M · R_rs · T_sv · x = R_rs · T_sv' · x.
        s.t_scan_from_view = iso_to_rows(&(r_rs.inverse() * m * r_rs * t_sv));
        self.doc.last_undo_push = None;
        self.edited(before);
        Ok(())
    }
}

/// The export gate's verdict, every plan check (green, amber, red) and
/// one link per finding. Returns the target of the check or finding clicked.
fn gate_section(ui: &mut egui::Ui, gate: &crate::planner::stages::export::Gate) -> Option<usize> {
    use crate::planner::stages::export::Verdict;
    let (green, amber, red) = (
        egui::Color32::from_rgb(120, 210, 120),
        egui::Color32::from_rgb(235, 180, 60),
        egui::Color32::from_rgb(230, 90, 90),
    );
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
            ui.colored_label(egui::Color32::from_rgb(230, 90, 90), err.to_string());
        }
    }
}
