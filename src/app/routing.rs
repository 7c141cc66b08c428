//! The routing of what the operator asks for: the components' actions,
//! the commands of the menus, buttons and shortcuts, and the viewport's
//! picks.

use super::action::Action;
use super::commands::Command;
use super::deburr_app::DeburrApp;
use super::state::Alignment;
use super::{new_job, viewport};
use crate::planner::geometry::math::Point3;
use std::path::Path;

impl DeburrApp {
    /// Does what a component asked for.
    pub fn apply(&mut self, a: Action) {
        match a {
            Action::Command(c) => self.run_command(c),
            Action::OpenJob(p) => self.open_job(&p),
            Action::OpenPath(p) => self.open_from_dialog(&p),
            Action::EditJob(job) => {
                if let Some(before) = self.doc.job.replace(*job) {
                    self.edited(before);
                }
            }
            Action::SelectVariant(k) => self.select_variant(k),
            Action::ShowDeformation(m) => self.show_deformation(m),
            Action::Highlight(i) => self.set_highlight(i),
            Action::LookAt(i) => {
                self.set_highlight(Some(i));
                if let Some(plan) = &self.results.plan {
                    let p = plan.path.contact_robot(i);
                    self.view.viewport.look_at(&p, 30.0);
                }
            }
            Action::StyleLayer(key, st) => {
                if let Some(l) = self.view.layer_mut(&key) {
                    st.apply(l);
                }
            }
            Action::RemovePick(k) => {
                if k < self.doc.picks.len() {
                    self.doc.picks.remove(k);
                    self.picks_changed();
                }
            }
            Action::SaveAs(p) => match self.save_job_as(&p) {
                Ok(()) => {
                    self.run.status = format!("saved {}", p.display());
                    self.panels.save_as.0.open = false;
                }
                Err(e) => self.view.error = Some(format!("saving {}: {e}", p.display())),
            },
            Action::Export(dir) => {
                self.panels.export.message = Some(self.export_to(&dir, false));
                self.view.save_settings();
            }
            Action::ExportForced(dir) => {
                self.panels.export.message = Some(self.export_to(&dir, true));
                self.view.save_settings();
            }
            Action::AddScan(r, path) => {
                if let Err(e) = self.add_scan(&r, &path) {
                    self.panels.export.message = Some(Err(e));
                }
            }
            Action::ApplyAlignment(a) => match self.apply_alignment(&a) {
                Ok(()) => self.panels.align.alignment = None,
                Err(e) => {
                    if let Some(x) = &mut self.panels.align.alignment {
                        x.message = Some(e);
                    }
                }
            },
            Action::OpenNewJob(path) => {
                self.open_job(&path);
                if self.view.error.is_none() {
                    self.run.status = format!(
                        "new job {}: Ctrl+click at least 3 points on the parting line",
                        path.display()
                    );
                    self.panels.new_job = None;
                    self.view.remember_saved(&path);
                }
            }
            Action::DismissError => self.view.error = None,
            Action::UpdateArm => self.update_arm(),
            Action::ReloadInputs => self.reload_inputs(),
        }
    }

    /// The Open window's path: a job file opens (the window stays while it
    /// could not); a mesh or a scan starts a new job with it.
    fn open_from_dialog(&mut self, p: &Path) {
        if new_job::is_job_file(p) {
            self.open_job(p);
            self.panels.open.0.open = self.view.error.is_some();
        } else {
            self.open_path(p);
            self.panels.open.0.open = false;
        }
    }

    /// Runs a command of the menus, buttons and shortcuts.
    pub fn run_command(&mut self, c: Command) {
        match c {
            Command::NewJob => {
                if self.panels.new_job.is_none() {
                    self.panels.new_job = Some(new_job::NewJobForm::new(self.view.projects_dir()));
                }
            }
            Command::OpenJob => {
                let dir = self.doc.job_path.parent().map(Path::to_path_buf);
                if let Some(p) = super::file_pick::open_file(
                    "Open job",
                    &[super::file_pick::JOBS],
                    dir.as_deref(),
                ) {
                    self.open_path(&p);
                } else {
                    self.panels.open.0.show(&self.doc.job_path);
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
            Command::SaveJobAs => self.panels.save_as.0.show(&self.doc.job_path),
            Command::Undo => self.undo(),
            Command::Redo => self.redo(),
            Command::Cancel => self.cancel(),
            Command::Export => self.panels.export.show(&self.doc.job_path),
            Command::Compare => self.compare_methods(),
            Command::FitView => self.view.viewport.fit(&self.view.layers),
            Command::FitCell => self.fit_cell(),
            Command::TogglePlots => {
                self.view.settings.show_plots = !self.view.settings.show_plots;
                self.view.save_settings();
            }
            Command::AlignViews => {
                let n = self.doc.job.as_ref().map_or(0, |j| j.scans.len());
                self.panels.align.alignment = Some(Alignment {
                    fixed: 0,
                    moving: usize::from(n > 1),
                    ..Default::default()
                });
            }
            Command::AlignCad => {
                self.panels.align.alignment = Some(Alignment {
                    cad: true,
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
            viewport::Event::AddCadPick(p) => {
                if let Some(a) = self.panels.align.alignment.as_mut().filter(|a| a.cad) {
                    a.message = None;
                    a.fixed_points.push(p);
                }
            }
            viewport::Event::AddPick(p) => {
                if let Some(a) = self.panels.align.alignment.as_mut().filter(|a| a.cad) {
                    a.message = None;
                    if a.fixed_points.len() > a.moving_points.len() {
                        a.moving_points.push(p);
                    } else {
                        a.message = Some("pick the point on the CAD first (Ctrl+click the CAD), then the same point on the scan".into());
                    }
                    return;
                }
                if self.panels.align.alignment.is_some() {
                    let file = self.scan_file_of(&p);
                    if let Some(a) = &mut self.panels.align.alignment {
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
