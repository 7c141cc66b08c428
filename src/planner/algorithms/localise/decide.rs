//! The pose against its rivals, point by point on a denser subsample: the
//! scan points one pose explains and the other does not. Both explain the
//! surface the CAD shares with its turned copy; what decides is the
//! disputed rest (a notch, a boss, a chamfer), not the share of the whole
//! scan, which the flash and the shared surface dilute. An alternative that
//! the scan clearly prefers is the part's pose; a slight preference does not
//! switch (on ADIS 16480 a wrong turn won 107 to 54 disputed points; on a
//! lidar scan a right one 189 to 104): the plan checks refuse such a pose as
//! ambiguous.

use crate::planner::algorithms::localise::alternatives::{others, Alternatives};
use crate::planner::algorithms::localise::local::align_schedule;
use crate::planner::algorithms::localise::score::{PoseEvidence, Scorer};
use crate::planner::algorithms::registration::{LocalParams, RegistrationResult, Source, Target};
use crate::planner::core::error::{Error, Result};
use crate::planner::core::progress::Progress;
use crate::planner::geometry::math::{Iso3, Vec3};

/// The scan points the pose and its rival are compared on (at most).
pub const EVIDENCE_POINTS: usize = 20_000;
/// An alternative replaces the located pose when it explains at least this
/// share of the points the two dispute, and this share of the whole
/// subsample more than the located pose (the plan checks' defaults).
pub const SWITCH_SHARE: f64 = 0.75;
pub const SWITCH_NET: f64 = 0.005;

/// Whether the evidence tells the pose from its rival clearly (either way),
/// by the switch's standard.
pub fn clear(e: &PoseEvidence) -> bool {
    let (share, net) = (e.share(), e.net());
    (share >= SWITCH_SHARE && net >= SWITCH_NET)
        || (share <= 1.0 - SWITCH_SHARE && -net >= SWITCH_NET)
}

/// What the registration and its rivals give: the passes the pose comes
/// from, the alternative it switched to (if any) and its fitness on the
/// alternatives' footing.
/// The operator's choice of the registration's own pose
/// (`params.rigid.choose_pose`).
pub const LOCATED: &str = "located";

pub struct Decision {
    pub passes: Vec<RegistrationResult>,
    pub switched_to: Option<String>,
    pub pose_fitness: f64,
}

/// The registration's own pose (`located`, from `passes`), or the best
/// distinct alternative when it fits better as turned and, refined on the
/// whole scan, wins the disputed points of `dense` clearly.
///
/// `choose`: the operator's choice ([`LOCATED`] or an alternative's label;
/// empty: decide), taken as it is.
#[allow(clippy::too_many_arguments)]
pub fn switch(
    source: &Source,
    target: &Target,
    cad_normals: &[Vec3],
    schedule: &[LocalParams],
    alt: &Alternatives,
    dense: &Scorer,
    located: &Iso3,
    passes: Vec<RegistrationResult>,
    choose: &str,
    progress: &Progress,
) -> Result<Decision> {
    let mut d = Decision {
        passes,
        switched_to: None,
        pose_fitness: alt.located_fitness,
    };
    if choose == LOCATED {
        return Ok(d);
    }
    if !choose.is_empty() {
        let Some(a) = alt.alternatives.iter().find(|a| a.label == choose) else {
            let names: Vec<String> = std::iter::once(LOCATED.to_string())
                .chain(alt.alternatives.iter().map(|a| a.label.clone()))
                .map(|l| format!("\"{l}\""))
                .collect();
            return Err(Error::invalid(format!(
                "params.rigid.choose_pose = \"{choose}\": no pose of that name; this scan's are {}",
                names.join(", ")
            )));
        };
        let refined = align_schedule(source, target, &a.pose, schedule, progress)?;
        if let Some(last) = refined.last() {
            d.switched_to = Some(a.label.clone());
            d.pose_fitness = alt
                .scorer
                .explained(target, cad_normals, &last.t_target_from_source);
            d.passes = refined;
        }
        return Ok(d);
    }
    let best_alt = alt
        .alternatives
        .iter()
        .filter(|a| a.distinct())
        .max_by(|a, b| a.fitness.total_cmp(&b.fitness));
    if let Some(a) = best_alt.filter(|a| a.fitness > alt.located_fitness) {
        let refined = align_schedule(source, target, &a.pose, schedule, progress)?;
        if let Some(last) = refined.last() {
            let t = last.t_target_from_source;
            let e = dense.evidence(
                target,
                cad_normals,
                &t,
                located,
                "the registration's own pose",
            );
            if e.share() >= SWITCH_SHARE && e.net() >= SWITCH_NET {
                d.switched_to = Some(a.label.clone());
                d.pose_fitness = alt.scorer.explained(target, cad_normals, &t);
                d.passes = refined;
            }
        }
    }
    Ok(d)
}

/// The pose's margin over the best distinct rival's fitness (`None`: no
/// distinct rival) and the weakest evidence against the refined rivals
/// (and, when switched, the registration's own pose `located`).
pub fn verdict(
    target: &Target,
    cad_normals: &[Vec3],
    alt: &Alternatives,
    dense: &Scorer,
    d: &Decision,
    pose: &Iso3,
    located: &Iso3,
) -> (Option<f64>, Option<PoseEvidence>) {
    let switched = d.switched_to.as_ref();
    let mut best_other = others(&alt.alternatives, switched)
        .map(|a| a.fitness)
        .fold(f64::NEG_INFINITY, f64::max);
    if switched.is_some() {
        best_other = best_other.max(alt.located_fitness);
    }
    let mut rivals: Vec<(String, Iso3)> = others(&alt.alternatives, switched)
        .filter(|a| a.inlier_rmse_mm.is_finite())
        .map(|a| (a.label.clone(), a.pose))
        .collect();
    if switched.is_some() {
        rivals.push(("the registration's own pose".into(), *located));
    }
    let pose_evidence = rivals
        .iter()
        .map(|(label, r)| dense.evidence(target, cad_normals, pose, r, label))
        .min_by(|a, b| {
            a.share()
                .total_cmp(&b.share())
                .then(a.net().total_cmp(&b.net()))
        });
    let margin = best_other
        .is_finite()
        .then_some(d.pose_fitness - best_other);
    (margin, pose_evidence)
}
