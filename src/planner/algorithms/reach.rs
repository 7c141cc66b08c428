//! One arm configuration for a whole tool path: every pose's joints from
//! the analytic inverse ([`kinematics::inverse_branches`]), one branch
//! (shoulder, elbow and wrist side) followed from the first pose to the
//! last with A4 and A6 unwrapped to be continuous and shifted by whole
//! turns into their ±400° range, and the branch refused at the first pose
//! it cannot take: out of reach, past a joint limit, within a set distance
//! of a singularity, or a joint jumping (a flip). Of the branches that
//! take every pose, the one of the home configuration wins, then the one
//! with the widest margins.

use crate::planner::algorithms::kinematics::{
    inverse_branches, robconf, singularity_distances, wrap, Joints, SingularityDistances,
};
use crate::planner::geometry::math::{Iso3, Vec3};
use crate::planner::model::robot::{ArmData, RobotCell};
use serde::Serialize;

/// Why a pose cannot be taken.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum ReachFault {
    /// No configuration of the arm reaches the pose.
    Unreachable,
    /// Axis (1-6) past its limit, at this angle, degrees.
    JointLimit {
        axis: usize,
        deg: f64,
        lo: f64,
        hi: f64,
    },
    /// Within `limit` of the wrist (|A5|, degrees), elbow (degrees) or
    /// shoulder (mm) singularity.
    Singular {
        what: String,
        value: f64,
        limit: f64,
    },
    /// A joint turns `deg` between this pose and the one before: the
    /// configuration would have to change (a flip); axis 0: the
    /// configuration that came this far cannot go on, another could.
    Flip { axis: usize, deg: f64 },
}

impl ReachFault {
    /// Its kind, in a few words (to count the targets of each).
    pub fn kind_words(&self) -> String {
        match self {
            ReachFault::Unreachable => "out of reach".into(),
            ReachFault::JointLimit { axis, .. } => format!("A{axis} past its limit"),
            ReachFault::Singular { what, .. } => format!("within the {what} singularity's margin"),
            ReachFault::Flip { .. } => "a flip".into(),
        }
    }

    /// In words.
    pub fn describe(&self) -> String {
        match self {
            ReachFault::Unreachable => "out of the arm's reach in every configuration".into(),
            ReachFault::JointLimit { axis, deg, lo, hi } => {
                format!("A{axis} at {deg:.1}° is past its limit {lo}..{hi}°")
            }
            ReachFault::Singular { what, value, limit } => {
                let unit = if what == "shoulder" { "mm" } else { "°" };
                format!("singular: {what} within {value:.1} {unit} (limit {limit} {unit})")
            }
            ReachFault::Flip { axis: 0, .. } => "flip needed: the configuration that takes the poses before cannot take this one".into(),
            ReachFault::Flip { axis, deg } => format!(
                "flip needed: A{axis} turns {deg:.1}° from the pose before, no configuration continues"
            ),
        }
    }
}

/// The first pose of a chain that no configuration can take, and why.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ReachFailure {
    pub index: usize,
    pub fault: ReachFault,
}

/// A continuous configuration along a chain of flange poses.
#[derive(Debug, Clone, Serialize)]
pub struct JointPath {
    /// The branch followed ([`inverse_branches`]'s slot).
    pub branch: usize,
    /// Joints of every pose, radians, A4 and A6 continuous.
    pub joints: Vec<Joints>,
    /// The `confdata` of every pose.
    pub conf: Vec<[i32; 4]>,
    /// The smallest distances met along the chain: |A5| (degrees), the
    /// elbow (degrees), the wrist centre from axis 1 (mm), and the
    /// smallest margin to a joint limit (degrees).
    pub min_wrist_deg: f64,
    pub min_elbow_deg: f64,
    pub min_shoulder_mm: f64,
    pub min_limit_margin_deg: f64,
}

/// The tool's frame on the flange (`tframe`): its axis tilted from the
/// flange's z about the flange's y by `tilt_deg`, its TCP `length_mm`
/// along that axis.
pub fn tool_mount(length_mm: f64, tilt_deg: f64) -> Iso3 {
    let r = nalgebra::UnitQuaternion::from_axis_angle(&Vec3::y_axis(), tilt_deg.to_radians());
    Iso3::from_parts((r * Vec3::new(0.0, 0.0, length_mm)).into(), r)
}

/// The flange pose in the arm's base frame for a TCP pose `t_world_tcp`
/// of a tool mounted at `flange_from_tcp` ([`tool_mount`]).
pub fn flange_in_base(
    t_base_from_world: &Iso3,
    t_world_tcp: &Iso3,
    flange_from_tcp: &Iso3,
) -> Iso3 {
    t_base_from_world * t_world_tcp * flange_from_tcp.inverse()
}

/// The smallest margin of a joint path from the cell's singularity limits
/// and the joint limits, degrees.
pub fn margin(cell: &RobotCell, p: &JointPath) -> f64 {
    (p.min_wrist_deg - cell.min_wrist_deg)
        .min(p.min_elbow_deg - cell.min_elbow_deg)
        .min(p.min_limit_margin_deg)
}

/// Follows branch `b` along `poses` (flange poses, base frame).
fn follow(
    arm: &ArmData,
    cell: &RobotCell,
    sols: &[[Option<Joints>; 8]],
    b: usize,
) -> Result<JointPath, ReachFailure> {
    let mut joints: Vec<Joints> = Vec::with_capacity(sols.len());
    let (mut mw, mut me, mut ms) = (f64::INFINITY, f64::INFINITY, f64::INFINITY);
    let max_step = cell.max_joint_step_deg.to_radians();
    for (i, s) in sols.iter().enumerate() {
        let fail = |fault| Err(ReachFailure { index: i, fault });
        let Some(mut j) = s[b] else {
            return fail(ReachFault::Unreachable);
        };
        if let Some(prev) = joints.last() {
            // A4 and A6 continuous: the turn nearest the pose before.
            for k in [3, 5] {
                j[k] = prev[k] + wrap(j[k] - prev[k]);
            }
            for k in 0..6 {
                let d = (j[k] - prev[k]).abs();
                // A1, A2, A3 or A5 across ±180°: the joint would go past its
                // limit, no turn of the arm.
                let across = wrap(j[k] - prev[k]);
                if d > max_step && across.abs() <= max_step {
                    let (lo, hi) = arm.limits_deg[k];
                    return fail(ReachFault::JointLimit {
                        axis: k + 1,
                        deg: (prev[k] + across).to_degrees(),
                        lo,
                        hi,
                    });
                }
                if d > max_step {
                    return fail(ReachFault::Flip {
                        axis: k + 1,
                        deg: d.to_degrees(),
                    });
                }
            }
        }
        let d = singularity_distances(arm, &j);
        if let Some(f) = singular(cell, &d) {
            return fail(f);
        }
        mw = mw.min(d.wrist_deg);
        me = me.min(d.elbow_deg);
        ms = ms.min(d.shoulder_mm);
        joints.push(j);
    }
    // A4, A6: the whole turns that put the run within the limits, nearest home.
    for k in [3, 5] {
        turn_into_limits(arm, cell, &mut joints, k)?;
    }
    let mut margin = f64::INFINITY;
    for (i, j) in joints.iter().enumerate() {
        for (k, (lo, hi)) in arm.limits_deg.iter().enumerate() {
            let a = j[k].to_degrees();
            if a < lo - 1e-9 || a > hi + 1e-9 {
                return Err(ReachFailure {
                    index: i,
                    fault: ReachFault::JointLimit {
                        axis: k + 1,
                        deg: a,
                        lo: *lo,
                        hi: *hi,
                    },
                });
            }
            margin = margin.min(a - lo).min(hi - a);
        }
    }
    let conf = joints.iter().map(|j| robconf(arm, j)).collect();
    Ok(JointPath {
        branch: b,
        joints,
        conf,
        min_wrist_deg: mw,
        min_elbow_deg: me,
        min_shoulder_mm: ms,
        min_limit_margin_deg: margin,
    })
}

/// Axis `k` (A4 or A6, continuous) of the run turned by whole turns into
/// the joint's limits, the turn that starts nearest home; the first pose
/// past the limits when no turn fits.
fn turn_into_limits(
    arm: &ArmData,
    cell: &RobotCell,
    joints: &mut [Joints],
    k: usize,
) -> Result<(), ReachFailure> {
    let (lo, hi) = arm.limits_deg[k];
    let (min, max) = joints
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), j| {
            (a.min(j[k].to_degrees()), b.max(j[k].to_degrees()))
        });
    let home = cell.home_deg[k];
    let best = (-2..=2)
        .map(|t| 360.0 * t as f64)
        .filter(|sh| min + sh >= lo - 1e-9 && max + sh <= hi + 1e-9)
        .min_by(|a, b| {
            let da = (joints[0][k].to_degrees() + a - home).abs();
            let db = (joints[0][k].to_degrees() + b - home).abs();
            da.total_cmp(&db)
        });
    match best {
        Some(sh) => {
            for j in joints.iter_mut() {
                j[k] += sh.to_radians();
            }
        }
        None => {
            // The first pose past the limits when the run starts nearest 0.
            let sh = -360.0 * ((joints[0][k].to_degrees() / 360.0).round());
            let i = joints
                .iter()
                .position(|j| !(lo..=hi).contains(&(j[k].to_degrees() + sh)))
                .unwrap_or(0);
            return Err(ReachFailure {
                index: i,
                fault: ReachFault::JointLimit {
                    axis: k + 1,
                    deg: joints[i][k].to_degrees() + sh,
                    lo,
                    hi,
                },
            });
        }
    }
    Ok(())
}

/// The first singularity the distances `d` are within the cell's limit of.
fn singular(cell: &RobotCell, d: &SingularityDistances) -> Option<ReachFault> {
    [
        ("wrist", d.wrist_deg, cell.min_wrist_deg),
        ("elbow", d.elbow_deg, cell.min_elbow_deg),
        ("shoulder", d.shoulder_mm, cell.min_shoulder_mm),
    ]
    .into_iter()
    .find(|(_, v, l)| v < l)
    .map(|(w, v, l)| ReachFault::Singular {
        what: w.into(),
        value: v,
        limit: l,
    })
}

/// What one pose allows by itself: the first fault every configuration
/// has there (none when one configuration takes it).
fn pose_fault(arm: &ArmData, cell: &RobotCell, s: &[Option<Joints>; 8]) -> Option<ReachFault> {
    let present: Vec<&Joints> = s.iter().flatten().collect();
    if present.is_empty() {
        return Some(ReachFault::Unreachable);
    }
    let mut first = None;
    for j in present {
        // A4 and A6 may take another turn; A1, A2, A3, A5 may not.
        let lim = [0, 1, 2, 4].into_iter().find_map(|k| {
            let (lo, hi) = arm.limits_deg[k];
            let a = j[k].to_degrees();
            (a < lo - 1e-9 || a > hi + 1e-9).then_some(ReachFault::JointLimit {
                axis: k + 1,
                deg: a,
                lo,
                hi,
            })
        });
        let sing = singular(cell, &singularity_distances(arm, j));
        match lim.or(sing) {
            None => return None,
            Some(f) => {
                first.get_or_insert(f);
            }
        }
    }
    first
}

/// The result of planning a chain: the configuration, or the first pose
/// that refuses it; each pose's own fault either way (for the viewer).
#[derive(Debug, Clone, Serialize)]
pub struct Reach {
    pub path: Result<JointPath, ReachFailure>,
    /// Each pose's fault when taken alone (no configuration at all).
    pub pose_faults: Vec<Option<ReachFault>>,
}

/// One configuration for the chain of flange poses `poses` (base frame).
pub fn plan(cell: &RobotCell, poses: &[Iso3]) -> Reach {
    let arm = cell.model.data();
    let sols: Vec<[Option<Joints>; 8]> = poses.iter().map(|t| inverse_branches(&arm, t)).collect();
    let pose_faults: Vec<Option<ReachFault>> =
        sols.iter().map(|s| pose_fault(&arm, cell, s)).collect();
    let home: Joints = cell.home_deg.map(f64::to_radians);
    let home_conf = robconf(&arm, &home)[3];
    let results: Vec<Result<JointPath, ReachFailure>> =
        (0..8).map(|b| follow(&arm, cell, &sols, b)).collect();
    let ok = results.iter().filter_map(|r| r.as_ref().ok());
    // The home's configuration first, then the widest margin.
    let score = |p: &JointPath| {
        let same = p.conf.first().is_some_and(|c| c[3] == home_conf);
        (same, margin(cell, p))
    };
    let best = ok.max_by(|a, b| {
        let (sa, ma) = score(a);
        let (sb, mb) = score(b);
        sa.cmp(&sb).then(ma.total_cmp(&mb))
    });
    let path = match best {
        Some(p) => Ok(p.clone()),
        None => Err(explain(&results, &pose_faults)),
    };
    Reach { path, pose_faults }
}

/// Why no branch took the chain: the failure of the branch that went
/// furthest, which is where no configuration takes the pose at all when
/// there is such a pose before it; a branch that loses its reach where
/// another configuration could go on needs a flip.
fn explain(
    results: &[Result<JointPath, ReachFailure>],
    pose_faults: &[Option<ReachFault>],
) -> ReachFailure {
    let f = results
        .iter()
        .filter_map(|r| r.as_ref().err())
        .max_by_key(|f| f.index)
        .cloned()
        .unwrap_or(ReachFailure {
            index: 0,
            fault: ReachFault::Unreachable,
        });
    if let Some(Some(fault)) = pose_faults.get(f.index) {
        return ReachFailure {
            index: f.index,
            fault: fault.clone(),
        };
    }
    match f.fault {
        ReachFault::Unreachable => ReachFailure {
            index: f.index,
            fault: ReachFault::Flip { axis: 0, deg: 0.0 },
        },
        _ => f,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planner::algorithms::kinematics::forward;
    use crate::planner::geometry::math::Vec3;
    use nalgebra::UnitQuaternion;

    fn cell() -> RobotCell {
        RobotCell::default()
    }

    /// A pose of the IRB 2600 flange with its tool pointing down.
    fn down(x: f64, y: f64, z: f64, spin: f64) -> Iso3 {
        Iso3::from_parts(
            Vec3::new(x, y, z).into(),
            UnitQuaternion::from_axis_angle(&Vec3::x_axis(), std::f64::consts::PI)
                * UnitQuaternion::from_axis_angle(&Vec3::z_axis(), spin),
        )
    }

    #[test]
    fn a_line_in_reach_takes_one_configuration_with_continuous_joints() {
        let c = cell();
        let poses: Vec<Iso3> = (0..200)
            .map(|i| down(700.0 + i as f64, -100.0 + i as f64 * 0.5, 400.0, 0.0))
            .collect();
        let r = plan(&c, &poses);
        let jp = r.path.expect("in reach");
        assert!(r.pose_faults.iter().all(Option::is_none));
        let arm = c.model.data();
        for (k, j) in jp.joints.iter().enumerate() {
            let t = forward(&arm, j);
            assert!((t.translation.vector - poses[k].translation.vector).norm() < 1e-9);
            assert_eq!(jp.conf[k][3], jp.conf[0][3]);
        }
        // The home configuration (cfx 0: in front, A5 positive) is chosen.
        assert_eq!(jp.conf[0][3], 0);
    }

    #[test]
    fn out_of_reach_limits_singularity_and_turns_are_refused_at_their_pose() {
        let c = cell();
        // Moving away from the base: out of reach from some pose on.
        let poses: Vec<Iso3> = (0..100)
            .map(|i| down(1200.0 + 10.0 * i as f64, 0.0, 300.0, 0.0))
            .collect();
        let arm = c.model.data();
        let first = poses
            .iter()
            .position(|t| crate::planner::algorithms::kinematics::inverse(&arm, t).is_empty())
            .unwrap();
        let f = plan(&c, &poses).path.unwrap_err();
        assert!(f.index <= first, "{f:?} vs {first}");
        assert!(matches!(
            f.fault,
            ReachFault::Unreachable | ReachFault::Singular { .. }
        ));
        // Straight below the wrist through its singularity: the tool
        // pointing down with the wrist centre ahead of the shoulder keeps
        // A5 = 90° - (A2 + A3) ... tilting the tool toward the base turns A5
        // through 0.
        let poses: Vec<Iso3> = (0..121)
            .map(|i| {
                let tilt = (-60.0 + i as f64).to_radians();
                Iso3::from_parts(
                    Vec3::new(900.0, 0.0, 800.0).into(),
                    UnitQuaternion::from_axis_angle(
                        &Vec3::y_axis(),
                        std::f64::consts::FRAC_PI_2 + tilt,
                    ),
                )
            })
            .collect();
        let f = plan(&c, &poses).path.unwrap_err();
        let ReachFault::Singular { what, value, .. } = &f.fault else {
            panic!("{f:?}");
        };
        assert_eq!(what, "wrist");
        assert!(*value < c.min_wrist_deg);
        // A6 turned 2.5 turns about the tool axis (900°) cannot fit its
        // ±400°; 1.5 turns (540°) can, with A6 continuous past 180°.
        let spin = |turns: f64| -> Vec<Iso3> {
            let n = (turns * 360.0 / 5.0) as usize;
            (0..=n)
                .map(|i| down(800.0, 0.0, 500.0, (5.0 * i as f64).to_radians()))
                .collect()
        };
        let f = plan(&c, &spin(2.5)).path.unwrap_err();
        assert!(
            matches!(f.fault, ReachFault::JointLimit { axis: 6, .. }),
            "{f:?}"
        );
        let jp = plan(&c, &spin(1.5)).path.unwrap();
        let a6: Vec<f64> = jp.joints.iter().map(|j| j[5].to_degrees()).collect();
        let span = a6.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
            - a6.iter().cloned().fold(f64::INFINITY, f64::min);
        assert!((span - 540.0).abs() < 1e-6, "A6 spans {span}°");
        assert!(a6.windows(2).all(|w| (w[1] - w[0]).abs() < 5.0 + 1e-6));
    }
}
