//! The tool's roll about its own axis along a program: a rotary file cuts
//! the same whichever way it is turned about its axis, so the program may
//! turn it, continuously, to keep one arm configuration away from the
//! singularities and joint limits (RoboDK offers the same, ±180° in steps).
//! Where the tool is mounted at an angle to the flange (an angled spindle),
//! the roll swings the flange's axis on a cone round the tool's and moves
//! A5 off the wrist singularity; with the tool along the flange's axis it
//! turns A6 alone.
//!
//! The search: each program point's roll on a grid over the allowed range,
//! each arm configuration (branch) followed alone; for each, the rolls
//! whose smallest margin along the whole program is widest (counted alike
//! past a cap), a dynamic programme over the points with the roll turning
//! at most a grid step per 5 mm of move; among those, the one that turns
//! the least and stays nearest no roll. The caller checks the rolled chain
//! with [`reach::plan`], every pose between the points included.

use crate::planner::algorithms::kinematics::{inverse_branches, singularity_distances, Joints};
use crate::planner::geometry::math::{Iso3, Vec3};
use crate::planner::model::robot::{ArmData, RobotCell};
use nalgebra::UnitQuaternion;

/// Margins above this many degrees count alike.
pub const MARGIN_CAP_DEG: f64 = 15.0;
/// The roll grid's step, degrees.
pub const STEP_DEG: f64 = 10.0;
/// A move this long (mm) may turn the roll one grid step.
const MM_PER_STEP: f64 = 5.0;
/// The cost of holding a roll of one grid step, against one step's turn:
/// small, so that no roll wins where it does as well.
const HOLD_COST: f64 = 0.01;

/// A TCP pose rolled by `roll` radians about its own z (the tool axis).
pub fn rolled(t: &Iso3, roll: f64) -> Iso3 {
    t * Iso3::from_parts(
        nalgebra::Translation3::identity(),
        UnitQuaternion::from_axis_angle(&Vec3::z_axis(), roll),
    )
}

/// A configuration's margin at one pose: the smallest of |A5| past the
/// wrist's limit, the elbow past its limit and A1, A2, A3, A5 from their
/// joint limits (A4 and A6 may take whole turns), degrees, capped; `None`
/// where the pose is out of reach, past a limit or within the shoulder's
/// limit.
fn pose_margin(arm: &ArmData, cell: &RobotCell, j: &Joints) -> Option<f64> {
    let d = singularity_distances(arm, j);
    if d.shoulder_mm < cell.min_shoulder_mm {
        return None;
    }
    let mut m = (d.wrist_deg - cell.min_wrist_deg)
        .min(d.elbow_deg - cell.min_elbow_deg)
        .min(MARGIN_CAP_DEG);
    for k in [0, 1, 2, 4] {
        let (lo, hi) = arm.limits_deg[k];
        let a = j[k].to_degrees();
        m = m.min(a - lo).min(hi - a);
    }
    (m >= 0.0).then_some(m)
}

/// The rolls (radians, one per point of `world`: the program's TCP poses,
/// robot world frame, in order) that give one configuration the widest
/// smallest margin, turning least; `None` where no configuration takes
/// every point at any roll within `range_deg`. `gaps_mm[k]`: the move from
/// point k-1 to k (`gaps_mm[0]` unused); `tie`: two points that are one
/// (a closed loop's first target, visited again at its end) and keep one
/// roll.
pub fn search(
    cell: &RobotCell,
    base_from_world: &Iso3,
    flange_from_tcp: &Iso3,
    world: &[Iso3],
    gaps_mm: &[f64],
    tie: Option<(usize, usize)>,
    range_deg: f64,
) -> Option<Vec<f64>> {
    if world.is_empty() || range_deg <= 0.0 {
        return None;
    }
    let arm = cell.model.data();
    let half = (range_deg / STEP_DEG).floor() as i64;
    let rolls: Vec<f64> = (-half..=half)
        .map(|k| (k as f64 * STEP_DEG).to_radians())
        .collect();
    let tcp_from_flange = flange_from_tcp.inverse();
    // margins[i][r][b]: branch b at point i rolled rolls[r].
    let margins: Vec<Vec<[Option<f64>; 8]>> = world
        .iter()
        .map(|t| {
            rolls
                .iter()
                .map(|&r| {
                    let f = base_from_world * rolled(t, r) * tcp_from_flange;
                    inverse_branches(&arm, &f).map(|s| s.and_then(|j| pose_margin(&arm, cell, &j)))
                })
                .collect()
        })
        .collect();
    let reach_steps: Vec<usize> = gaps_mm
        .iter()
        .map(|g| ((g / MM_PER_STEP).ceil() as usize).max(1))
        .collect();
    let ties: Vec<Option<(usize, usize, usize)>> = match tie {
        Some((a, b)) => (0..rolls.len()).map(|r| Some((a, b, r))).collect(),
        None => vec![None],
    };
    (0..8)
        .flat_map(|b| ties.iter().map(move |t| (b, *t)))
        .filter_map(|(b, t)| best_for_branch(&margins, b, t, &reach_steps, &rolls))
        .max_by(|a, b| a.0.total_cmp(&b.0).then(b.1.total_cmp(&a.1)))
        .map(|(_, _, r)| r)
}

/// Branch `b`'s widest smallest margin over the points and the rolls that
/// reach it turning least: (margin, cost, rolls). `tie`: two points held
/// at one roll (its grid index).
fn best_for_branch(
    margins: &[Vec<[Option<f64>; 8]>],
    b: usize,
    tie: Option<(usize, usize, usize)>,
    steps: &[usize],
    rolls: &[f64],
) -> Option<(f64, f64, Vec<f64>)> {
    let n = margins.len();
    let nr = rolls.len();
    let m = |i: usize, r: usize| match tie {
        Some((a, c, r0)) if (i == a || i == c) && r != r0 => f64::NEG_INFINITY,
        _ => margins[i][r][b].unwrap_or(f64::NEG_INFINITY),
    };
    let window = |i: usize, r: usize| {
        let s = steps.get(i).copied().unwrap_or(1);
        r.saturating_sub(s)..(r + s + 1).min(nr)
    };
    // The widest smallest margin (a bottleneck path).
    let mut v: Vec<f64> = (0..nr).map(|r| m(0, r)).collect();
    for i in 1..n {
        v = (0..nr)
            .map(|r| {
                let best = window(i, r).map(|q| v[q]).fold(f64::NEG_INFINITY, f64::max);
                best.min(m(i, r))
            })
            .collect();
    }
    let widest = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if !widest.is_finite() {
        return None;
    }
    // Among the rolls that keep it: the least turning, then the least roll.
    let hold = |r: usize| HOLD_COST * (rolls[r].abs() / STEP_DEG.to_radians());
    let ok = |i: usize, r: usize| m(i, r) >= widest - 1e-9;
    let mut cost: Vec<f64> = (0..nr)
        .map(|r| if ok(0, r) { hold(r) } else { f64::INFINITY })
        .collect();
    let mut from: Vec<Vec<usize>> = vec![vec![0; nr]; n];
    for (i, back) in from.iter_mut().enumerate().skip(1) {
        let mut next = vec![f64::INFINITY; nr];
        for r in (0..nr).filter(|&r| ok(i, r)) {
            for q in window(i, r) {
                let c = cost[q] + (r.abs_diff(q)) as f64 + hold(r);
                if c < next[r] {
                    next[r] = c;
                    back[r] = q;
                }
            }
        }
        cost = next;
    }
    let (mut r, &c) = cost.iter().enumerate().min_by(|a, b| a.1.total_cmp(b.1))?;
    if !c.is_finite() {
        return None;
    }
    let mut out = vec![0.0; n];
    for i in (0..n).rev() {
        out[i] = rolls[r];
        r = from[i][r];
    }
    Some((widest, c, out))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planner::algorithms::kinematics::forward;
    use crate::planner::algorithms::reach;
    use crate::planner::algorithms::reach::{flange_in_base, tool_mount, ReachFault};

    /// A small circle of TCP poses round the tool tip of joints `j`, the
    /// orientation held.
    fn circle_round(cell: &RobotCell, j: &Joints, mount: &Iso3) -> Vec<Iso3> {
        let tcp = forward(&cell.model.data(), j) * mount;
        (0..=72)
            .map(|i| {
                let a = (i as f64 * 5.0).to_radians();
                let d = tcp.rotation * Vec3::new(10.0 * a.cos(), 10.0 * a.sin(), 0.0);
                Iso3::from_parts((tcp.translation.vector + d).into(), tcp.rotation)
            })
            .collect()
    }

    #[test]
    fn an_angled_tool_rolled_about_its_axis_leaves_the_wrist_singularity() {
        let cell = RobotCell::default();
        let mount = tool_mount(150.0, 30.0);
        // A5 at 2°: the wrist singular in every configuration that does not
        // flip on the way, the tool 30° off the flange's axis.
        let j = [0.0f64, -0.6, 0.6, 0.0, 2f64.to_radians(), 0.0];
        let poses = circle_round(&cell, &j, &mount);
        let id = Iso3::identity();
        let flange = |ps: &[Iso3]| -> Vec<Iso3> {
            ps.iter().map(|t| flange_in_base(&id, t, &mount)).collect()
        };
        let f = reach::plan(&cell, &flange(&poses)).path.unwrap_err();
        assert!(
            matches!(&f.fault, ReachFault::Singular { what, .. } if what == "wrist"),
            "{f:?}"
        );
        let gaps: Vec<f64> = std::iter::once(0.0)
            .chain(
                poses
                    .windows(2)
                    .map(|w| (w[1].translation.vector - w[0].translation.vector).norm()),
            )
            .collect();
        let rolls = search(&cell, &id, &mount, &poses, &gaps, Some((0, 72)), 180.0)
            .expect("a roll takes it");
        let rolled_poses: Vec<Iso3> = poses
            .iter()
            .zip(&rolls)
            .map(|(t, r)| rolled(t, *r))
            .collect();
        let jp = reach::plan(&cell, &flange(&rolled_poses))
            .path
            .expect("rolled, it passes");
        assert!(
            reach::margin(&cell, &jp) >= MARGIN_CAP_DEG - 1e-6,
            "{}",
            reach::margin(&cell, &jp)
        );
        assert!(rolls.iter().any(|r| r.abs() > 0.1));
        // The tool's axis and tip are where they were: only the roll differs.
        for (a, b) in poses.iter().zip(&rolled_poses) {
            assert!((a.translation.vector - b.translation.vector).norm() < 1e-9);
            assert!(((a.rotation * Vec3::z()) - (b.rotation * Vec3::z())).norm() < 1e-9);
        }
        // Continuous: at most a grid step per point (the points 0.9 mm apart).
        for w in rolls.windows(2) {
            assert!((w[1] - w[0]).abs() <= STEP_DEG.to_radians() + 1e-9);
        }
    }

    #[test]
    fn where_no_roll_is_needed_none_is_taken() {
        let cell = RobotCell::default();
        let mount = tool_mount(150.0, 30.0);
        let j = [0.3f64, 0.2, -0.3, 0.4, 60f64.to_radians(), 0.0];
        let poses = circle_round(&cell, &j, &mount);
        let gaps = vec![1.0; poses.len()];
        let rolls = search(&cell, &Iso3::identity(), &mount, &poses, &gaps, None, 180.0).unwrap();
        assert!(rolls.iter().all(|r| *r == 0.0), "{rolls:?}");
        assert!(search(&cell, &Iso3::identity(), &mount, &poses, &gaps, None, 0.0).is_none());
    }
}
