//! The app's file operations: open a job (or the files of a new one),
//! save it, write the plan's files, and move a view by a manual alignment.

use super::deburr_app::DeburrApp;
use super::state::{self, Alignment, StageState};
use super::{new_job, worker};
use crate::planner::geometry::math::{iso_from_rows, iso_to_rows, rigid_from_pairs as align_pairs};
use crate::planner::model::job::Job;
use std::path::{Path, PathBuf};
use std::sync::Arc;

impl DeburrApp {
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
                self.panels.reset_for_job();
                self.view.load_view(path);
                self.results.truth = worker::load_truth(path).map(Arc::new);
                self.run.sent_job = None;
                self.view.remember_recent(path);
                self.submit();
            }
            Err(e) => {
                // A file gone from the disk leaves the Recent list, saying so.
                let gone = !path.exists();
                let mut m = e.to_string();
                if gone && self.view.settings.recent.iter().any(|r| r == path) {
                    self.view.settings.recent.retain(|r| r != path);
                    self.view.save_settings();
                    m = format!(
                        "the job file {} no longer exists; it was taken off the Recent list",
                        path.display()
                    );
                }
                self.view.error = Some(m);
                // The job open before (if any) is still loaded and fine.
                if self.doc.job.is_none() {
                    self.run.status = "no job open".into();
                }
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
            match self.panels.new_job.as_mut() {
                Some(f) => f.add_files(&data),
                None => {
                    let f = new_job::NewJobForm::with_files(&data, self.view.projects_dir());
                    self.panels.new_job = Some(f);
                }
            }
        }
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
        self.view.remember_saved(path);
        Ok(())
    }

    /// Writes the plan's files into `dir` as one run (as `deburr plan`
    /// does): refused plans write only report.json, with every reason,
    /// unless `force` (confirmed by the operator), which writes the program
    /// with every failure at its top, as `deburr plan --force` does.
    pub fn export_to(&mut self, dir: &Path, force: bool) -> Result<String, String> {
        let Some(plan) = self.results.plan.clone() else {
            return Err("no plan yet".into());
        };
        use crate::planner::io::{run_id, RunFolder};
        plan.export_input()
            .inputs
            .check_unchanged()
            .map_err(|e| e.to_string())?;
        let id = run_id(&self.doc.job_path.display().to_string());
        let progress = crate::planner::core::Progress::none();
        let mut folder = RunFolder::begin(dir, &id, &progress).map_err(|e| e.to_string())?;
        let w = plan
            .write_outputs(
                &mut folder,
                &crate::planner::stages::export::rapid::today_utc(),
                force,
            )
            .map_err(|e| e.to_string())?;
        folder
            .commit(serde_json::json!({
                "passed": w.program && !w.forced,
                "forced": w.forced,
                "written_by_app": true,
                "inputs": crate::planner::stages::export::files::input_pins(plan.export_input().inputs),
            }))
            .map_err(|e| e.to_string())?;
        if w.forced {
            Ok(format!(
                "FORCED: wrote {} in {} (run {id}) although the gate refused the plan; every failure is at the program's top",
                w.files.join(", "),
                dir.display()
            ))
        } else if w.program {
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

    /// Moves the moving scan file by the rigid fit of its picked points to
    /// the fixed file's (robot frame), written into its `T_scan_from_view`.
    pub fn apply_alignment(&mut self, a: &Alignment) -> Result<(), String> {
        if a.cad {
            // No points: the job's pairs removed.
            if !a.fixed_points.is_empty() || !a.moving_points.is_empty() {
                align_pairs(&a.moving_points, &a.fixed_points)?;
            }
            return self.set_point_pairs(a);
        }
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

    /// The scan `path` added to the job as the view remedy `r` asks
    /// (undoable), and the job planned again.
    pub fn add_scan(
        &mut self,
        r: &crate::planner::model::remedy::Remedy,
        path: &std::path::Path,
    ) -> Result<(), String> {
        let Some(job) = self.doc.job.as_mut() else {
            return Err("no job loaded".into());
        };
        let before = job.clone();
        r.add_scan(job, path).map_err(|e| e.to_string())?;
        self.doc.last_undo_push = None;
        self.edited(before);
        Ok(())
    }

    /// The CAD aligned to the scan by the picked pairs: the job's
    /// `[params.rigid] point_pairs` (CAD in the part frame, scan in the
    /// robot frame), or none when `a` has no points (the pairs removed).
    pub fn set_point_pairs(&mut self, a: &Alignment) -> Result<(), String> {
        use crate::planner::model::params::PointPair;
        let Some(job) = self.doc.job.as_mut() else {
            return Err("no job loaded".into());
        };
        let before = job.clone();
        let xyz = |p: &crate::planner::geometry::math::Point3| [p.x, p.y, p.z];
        job.params.rigid.point_pairs = (a.fixed_points.iter().zip(&a.moving_points))
            .map(|(c, s)| PointPair {
                cad: xyz(c),
                scan: xyz(s),
            })
            .collect();
        self.doc.last_undo_push = None;
        self.edited(before);
        Ok(())
    }
}
