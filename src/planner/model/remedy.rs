//! A way forward from a refusal: what a failing check suggests, machine
//! readable (its kind and parameters) and in words. A remedy that changes
//! the job is applied to it by [`Remedy::apply`] (`deburr remedy JOB N`, the
//! app's button); one for the operator (scan again, pick again) says what to
//! do and changes nothing.

use crate::planner::core::error::{Error, Result};
use crate::planner::model::job::Job;
use crate::planner::model::params::Params;
use serde::{Deserialize, Serialize};

/// What a remedy does.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Action {
    /// One of the job's `[params]`: `key` is `stage.name` (e.g.
    /// `path.tool_radius_mm`).
    SetParam { key: String, value: f64 },
    /// The arm's base moved to a new place in the robot world frame
    /// (`[robot] T_world_from_base`, row-major 4x4, mm).
    MoveBase {
        #[serde(rename = "T_world_from_base")]
        t_world_from_base: [[f64; 4]; 4],
    },
    /// The pose chosen where the scan leaves it ambiguous
    /// (`[params.rigid] choose_pose`: `located` or a rival's name).
    ChoosePose { pose: String },
    /// A view the scan lacks: the scanner at `eye_mm` looking at
    /// `look_at_mm` (robot frame, mm), sampling at `spacing_mm` or finer.
    /// The operator scans it; the file is then added to the job
    /// ([`Remedy::add_scan`]: `deburr remedy JOB N --scan FILE`, the app's
    /// "Add a scan").
    AddView {
        eye_mm: [f64; 3],
        look_at_mm: [f64; 3],
        spacing_mm: f64,
    },
    /// The part scanned again with a measured scatter under `scatter_mm`
    /// (the scan's is `now_mm`): where the scan's own uncertainty, not the
    /// plan, keeps a check from showing conformance. The new file replaces
    /// the job's scans ([`Remedy::add_scan`]: `deburr remedy JOB N --scan
    /// FILE`, the app's "Replace the scan").
    Rescan { scatter_mm: f64, now_mm: f64 },
    /// For the operator: no change to the job does it.
    Operator,
}

/// A remedy: what to do, and the failing check it answers.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Remedy {
    /// The check's id.
    pub check: String,
    #[serde(flatten)]
    pub action: Action,
    pub words: String,
}

impl Remedy {
    /// Whether it changes the job (else it is for the operator).
    pub fn changes_job(&self) -> bool {
        !matches!(
            self.action,
            Action::Operator | Action::AddView { .. } | Action::Rescan { .. }
        )
    }

    /// Whether it asks for a new scan file ([`Remedy::add_scan`]).
    pub fn needs_scan(&self) -> bool {
        matches!(self.action, Action::AddView { .. } | Action::Rescan { .. })
    }

    /// The new scan `path` the remedy asks for added to `job`: for a view
    /// (scanned from the remedy's view, in the scanner frame, units as the
    /// job's first scan) as one more view, its viewpoint the remedy's eye;
    /// for a rescan as the job's only scan, replacing the others. A remedy
    /// that asks for no scan is an error naming it.
    pub fn add_scan(&self, job: &mut Job, path: &std::path::Path) -> Result<()> {
        if job.scans.iter().any(|s| s.path == path) {
            return Err(Error::invalid(format!(
                "{}: the job has this scan already",
                path.display()
            )));
        }
        let scan = |viewpoint_mm| crate::planner::model::job::ScanInput {
            path: path.to_path_buf(),
            units: job.scans.first().map(|s| s.units).unwrap_or_default(),
            t_scan_from_view: crate::planner::model::job::identity_rows(),
            viewpoint_mm,
        };
        match &self.action {
            Action::AddView { eye_mm, .. } => {
                let robot_from_scan =
                    crate::planner::geometry::math::iso_from_rows(&job.t_robot_from_scan)
                        .map_err(|e| Error::invalid(format!("T_robot_from_scan: {e}")))?;
                let eye = robot_from_scan.inverse()
                    * crate::planner::geometry::math::Point3::new(eye_mm[0], eye_mm[1], eye_mm[2]);
                let s = scan(Some([eye.x, eye.y, eye.z]));
                job.scans.push(s);
            }
            Action::Rescan { .. } => job.scans = vec![scan(None)],
            _ => {
                return Err(Error::invalid(format!(
                    "remedy for {} asks for no scan: {}",
                    self.check, self.words
                )))
            }
        }
        Ok(())
    }

    /// Makes the change to `job`. A remedy for the operator, or a key no
    /// parameter has, is an error naming it; the job is then unchanged.
    pub fn apply(&self, job: &mut Job) -> Result<()> {
        match &self.action {
            Action::SetParam { key, value } => {
                job.params = set_param(&job.params, key, *value)?;
            }
            Action::MoveBase { t_world_from_base } => {
                crate::planner::geometry::math::iso_from_rows(t_world_from_base)
                    .map_err(|e| Error::invalid(format!("remedy: the base pose: {e}")))?;
                job.robot.t_world_from_base = *t_world_from_base;
            }
            Action::ChoosePose { pose } => {
                job.params.rigid.choose_pose = pose.clone();
            }
            Action::AddView { .. } => {
                return Err(Error::invalid(format!(
                    "remedy for {} asks for a new scan from its view: scan the part from there and give the file (deburr remedy JOB N --scan FILE; the app's Add a scan): {}",
                    self.check, self.words
                )))
            }
            Action::Rescan { .. } => {
                return Err(Error::invalid(format!(
                    "remedy for {} asks for the part scanned again: give the new file (deburr remedy JOB N --scan FILE; the app's Replace the scan): {}",
                    self.check, self.words
                )))
            }
            Action::Operator => {
                return Err(Error::invalid(format!(
                    "remedy for {} is the operator's, the job file cannot do it: {}",
                    self.check, self.words
                )))
            }
        }
        Ok(())
    }
}

/// `params` with `key` (`stage.name`) set to `value`: the parameter must
/// exist and be a number, and the result must read back as parameters.
fn set_param(params: &Params, key: &str, value: f64) -> Result<Params> {
    let bad = |why: &str| Error::invalid(format!("remedy: parameter {key}: {why}"));
    if !value.is_finite() {
        return Err(bad("the value is not a finite number"));
    }
    let mut v = serde_json::to_value(params).map_err(|e| bad(&e.to_string()))?;
    let (stage, name) = key.split_once('.').ok_or_else(|| bad("not stage.name"))?;
    let slot = v
        .get_mut(stage)
        .and_then(|s| s.get_mut(name))
        .ok_or_else(|| bad("no such parameter"))?;
    *slot = if slot.is_u64() || slot.is_i64() {
        if value.fract() != 0.0 {
            return Err(bad("a whole number is wanted"));
        }
        serde_json::json!(value as i64)
    } else if slot.is_f64() {
        serde_json::json!(value)
    } else {
        return Err(bad("not a number"));
    };
    serde_json::from_value(v).map_err(|e| bad(&e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_parameter_is_set_by_its_key_and_a_wrong_key_is_named() {
        let p = Params::default();
        let q = set_param(&p, "path.tool_radius_mm", 1.5).unwrap();
        assert_eq!(q.path.tool_radius_mm, 1.5);
        assert_eq!(q.segment, p.segment);
        let e = set_param(&p, "path.radius", 1.5).unwrap_err().to_string();
        assert!(
            e.contains("path.radius") && e.contains("no such parameter"),
            "{e}"
        );
        let e = set_param(&p, "tool_radius_mm", 1.5)
            .unwrap_err()
            .to_string();
        assert!(e.contains("stage.name"), "{e}");
        assert!(set_param(&p, "path.tool_radius_mm", f64::NAN).is_err());
    }

    #[test]
    fn a_remedy_reads_back_from_its_json_and_the_operators_changes_nothing() {
        let r = Remedy {
            check: "robot.configuration".into(),
            action: Action::MoveBase {
                t_world_from_base: crate::planner::model::job::identity_rows(),
            },
            words: "move the base".into(),
        };
        let j = serde_json::to_value(&r).unwrap();
        assert_eq!(j["kind"], "move_base");
        assert!(j["T_world_from_base"].is_array());
        let back: Remedy = serde_json::from_value(j).unwrap();
        assert_eq!(back, r);
        let op = Remedy {
            check: "tool.into_scan".into(),
            action: Action::Operator,
            words: "scan again".into(),
        };
        assert!(!op.changes_job() && r.changes_job());
    }

    /// A view remedy adds the file scanned from it, its viewpoint the
    /// remedy's eye in the scanner frame; without a file, or for a remedy
    /// that asks for none, the job is unchanged and the error says why.
    #[test]
    fn a_view_remedy_adds_the_scan_taken_from_it() {
        let text = r#"
burr_plane_points = [[0, 0, 5], [10, 0, 5], [0, 10, 5]]
[cad]
path = "cad.ply"
[[scans]]
path = "scan.ply"
units = "m"
[tolerances]
profile_mm = 0.5
"#;
        let mut job: Job = toml::from_str(text).unwrap();
        // The scanner 100 mm along the robot's x.
        job.t_robot_from_scan[0][3] = 100.0;
        let r = Remedy {
            check: "path.on_scanned_wall".into(),
            action: Action::AddView {
                eye_mm: [500.0, 20.0, 300.0],
                look_at_mm: [0.0, 0.0, 10.0],
                spacing_mm: 0.4,
            },
            words: "add a view from there".into(),
        };
        assert!(r.needs_scan() && !r.changes_job());
        let before = job.clone();
        let e = r.apply(&mut job).unwrap_err().to_string();
        assert!(e.contains("--scan") && job == before, "{e}");
        r.add_scan(&mut job, std::path::Path::new("view2.ply"))
            .unwrap();
        assert_eq!(job.scans.len(), 2);
        let s = &job.scans[1];
        assert_eq!(s.units, crate::planner::io::Units::M);
        assert_eq!(s.viewpoint_mm, Some([400.0, 20.0, 300.0]));
        let e = r
            .add_scan(&mut job, std::path::Path::new("view2.ply"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("already"), "{e}");
        let op = Remedy {
            action: Action::Operator,
            ..r.clone()
        };
        assert!(op
            .add_scan(&mut job, std::path::Path::new("v3.ply"))
            .is_err());
        assert_eq!(job.scans.len(), 2);
        let j = serde_json::to_value(&r).unwrap();
        assert_eq!(j["kind"], "add_view");
        assert_eq!(serde_json::from_value::<Remedy>(j).unwrap(), r);
        // A rescan replaces every scan with the new file, in the first
        // scan's units, and asks for a file the job does not have.
        let re = Remedy {
            check: "tool.into_scan".into(),
            action: Action::Rescan {
                scatter_mm: 0.06,
                now_mm: 0.08,
            },
            words: "scan again".into(),
        };
        assert!(re.needs_scan() && !re.changes_job());
        let e = re.apply(&mut job).unwrap_err().to_string();
        assert!(e.contains("--scan") && e.contains("scanned again"), "{e}");
        let e = re
            .add_scan(&mut job, std::path::Path::new("view2.ply"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("already") && job.scans.len() == 2, "{e}");
        re.add_scan(&mut job, std::path::Path::new("finer.ply"))
            .unwrap();
        assert_eq!(job.scans.len(), 1);
        assert_eq!(job.scans[0].path, std::path::Path::new("finer.ply"));
        assert_eq!(job.scans[0].units, crate::planner::io::Units::M);
        assert_eq!(job.scans[0].viewpoint_mm, None);
        let j = serde_json::to_value(&re).unwrap();
        assert_eq!(j["kind"], "rescan");
        assert_eq!(j["scatter_mm"], 0.06);
        assert_eq!(serde_json::from_value::<Remedy>(j).unwrap(), re);
    }
}
