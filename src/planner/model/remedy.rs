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
        !matches!(self.action, Action::Operator)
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
}
