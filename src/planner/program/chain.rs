//! The chain of poses a program goes through, for the arm's check: every
//! move's end (the frame points and the targets, in the order the moves
//! visit them) and poses every 5 mm between, each with the tool's roll
//! about its own axis where the roll search ([`roll`]) turned it.

use crate::planner::algorithms::{reach, roll};
use crate::planner::geometry::math::{Iso3, Point3};
use crate::planner::model::params::ExportParams;
use crate::planner::model::robot::RobotCell;
use crate::planner::program::frame::{rolled, ProgramFrame};
use nalgebra::{Translation3, UnitQuaternion};

/// Moves between poses are checked every this many mm (a linear move's
/// poses in between must be taken too).
const CHECK_STEP_MM: f64 = 5.0;

/// A program's points: the path's targets (TCP and tool orientation, part
/// frame), where the part lies, whether the path closes on itself, the
/// frame round it and the order the moves visit them all.
pub struct Points<'a> {
    pub tcp: &'a [Point3],
    pub orientation: &'a [UnitQuaternion<f64>],
    pub t_robot_from_part: Iso3,
    pub closed: bool,
    pub frame: &'a ProgramFrame,
    /// [`ProgramFrame::sequence`].
    pub seq: &'a [Result<usize, usize>],
}

/// What the arm makes of a program.
pub struct Planned {
    /// The chain without roll (robot world frame) and each pose's place in
    /// the sequence (none for the poses between).
    pub poses: Vec<Iso3>,
    pub label: Vec<Option<usize>>,
    /// The chain's configuration, rolled where the roll widened it.
    pub reach: reach::Reach,
    /// The roll at each point of the sequence, degrees (empty: none).
    pub roll_deg: Vec<f64>,
    /// The tool on the flange ([`reach::tool_mount`]).
    pub mount: Iso3,
}

impl Points<'_> {
    /// The chain planned with the arm's base at `base_from_world`; rolled,
    /// where the job allows it and the tool is angled, when the roll gives
    /// a refused chain one configuration or a thin margin more.
    pub fn plan(&self, cell: &RobotCell, p: &ExportParams, base_from_world: &Iso3) -> Planned {
        let mount = reach::tool_mount(p.tool_length_mm, p.tool_tilt_deg);
        let (poses, label) = self.chain(&[]);
        let reach = reach::plan(cell, &in_base(&poses, base_from_world, &mount));
        let mut out = Planned {
            poses,
            label,
            reach,
            roll_deg: Vec::new(),
            mount,
        };
        if cell.check {
            if let Some((deg, r)) = self.roll_if_wider(cell, p, base_from_world, &out) {
                out.roll_deg = deg;
                out.reach = r;
            }
        }
        out
    }

    /// The rolls (degrees, one per point of the sequence) that give a wider
    /// margin than `now`, and the chain's reach with them; none where the
    /// job allows no roll, the tool lies along the flange's axis, or the
    /// margin is [`roll::MARGIN_CAP_DEG`] already.
    fn roll_if_wider(
        &self,
        cell: &RobotCell,
        p: &ExportParams,
        base_from_world: &Iso3,
        now: &Planned,
    ) -> Option<(Vec<f64>, reach::Reach)> {
        let before = now
            .reach
            .path
            .as_ref()
            .map(|jp| reach::margin(cell, jp))
            .ok();
        // A tool along the flange's axis rolled turns A6 alone: no margin the
        // search weighs changes, and A6's ±400° takes the path's one
        // orientation whichever way it is turned.
        let straight = p.tool_tilt_deg == 0.0;
        if straight || p.tool_roll_deg <= 0.0 || before.is_some_and(|m| m >= roll::MARGIN_CAP_DEG) {
            return None;
        }
        let points: Vec<Iso3> = (0..self.seq.len()).map(|k| self.world(k, 0.0)).collect();
        let gaps: Vec<f64> = std::iter::once(0.0)
            .chain(
                points
                    .windows(2)
                    .map(|w| (w[1].translation.vector - w[0].translation.vector).norm()),
            )
            .collect();
        // A closed loop's first target, visited twice, keeps one roll.
        let twice: Vec<usize> = (0..self.seq.len())
            .filter(|&k| self.closed && self.seq[k] == Ok(self.frame.order[0]))
            .collect();
        let tie = (twice.len() == 2).then(|| (twice[0], twice[1]));
        let m = &now.mount;
        let rolls = roll::search(
            cell,
            base_from_world,
            m,
            &points,
            &gaps,
            tie,
            p.tool_roll_deg,
        )?;
        let deg: Vec<f64> = rolls.iter().map(|r| r.to_degrees()).collect();
        if deg.iter().all(|d| *d == 0.0) {
            return None;
        }
        let (poses, _) = self.chain(&deg);
        let r = reach::plan(cell, &in_base(&poses, base_from_world, m));
        let after = r.path.as_ref().map(|jp| reach::margin(cell, jp)).ok()?;
        (before.is_none_or(|b| after > b)).then_some((deg, r))
    }

    /// Point `k` of the sequence as a TCP pose in the robot world frame,
    /// rolled by `roll_deg` about the tool's axis.
    fn world(&self, k: usize, roll_deg: f64) -> Iso3 {
        let (t, q) = match self.seq[k] {
            Ok(i) => (self.tcp[i], self.orientation[i]),
            Err(s) => (self.frame.stations[s], self.frame.orientation),
        };
        world_pose(self.t_robot_from_part, t, rolled(&q, roll_deg))
    }

    /// The chain of TCP poses (robot world frame) the program goes through:
    /// every move's end, and poses every 5 mm between (positions along the
    /// line, orientations slerped); each labelled with its place in the
    /// sequence (none for the poses between). `roll_deg`: the tool's roll
    /// at each point of the sequence (empty: none).
    pub fn chain(&self, roll_deg: &[f64]) -> (Vec<Iso3>, Vec<Option<usize>>) {
        let at = |k: usize| self.world(k, roll_deg.get(k).copied().unwrap_or(0.0));
        let mut poses: Vec<Iso3> = Vec::new();
        let mut label: Vec<Option<usize>> = Vec::new();
        for k in 0..self.seq.len() {
            let t1 = at(k);
            if k > 0 {
                let t0 = at(k - 1);
                let (p0, p1) = (t0.translation.vector, t1.translation.vector);
                let steps = ((p1 - p0).norm() / CHECK_STEP_MM).ceil() as usize;
                for s in 1..steps {
                    let f = s as f64 / steps as f64;
                    let q = t0.rotation.slerp(&t1.rotation, f);
                    poses.push(Iso3::from_parts((p0 + (p1 - p0) * f).into(), q));
                    label.push(None);
                }
            }
            poses.push(t1);
            label.push(Some(k));
        }
        (poses, label)
    }
}

/// Where pose `chain_index` of a chain lies: the target (path index) or
/// frame point whose move it ends or lies on the way to, and that in words
/// ("on the way to target 12 (s = 11.0 mm)", "pLeadIn").
pub fn place(
    s_mm: &[f64],
    seq: &[Result<usize, usize>],
    label: &[Option<usize>],
    chain_index: usize,
) -> (Option<usize>, String) {
    let k = label[chain_index..]
        .iter()
        .flatten()
        .next()
        .copied()
        .unwrap_or(seq.len() - 1);
    let way = if label[chain_index].is_none() {
        "on the way to "
    } else {
        ""
    };
    match seq[k] {
        Ok(t) => (
            Some(t),
            format!(
                "{way}target {} (s = {:.1} mm)",
                t + 1,
                s_mm.get(t).copied().unwrap_or(0.0)
            ),
        ),
        Err(s) => (
            None,
            format!("{way}{}", crate::planner::program::frame::STATIONS[s]),
        ),
    }
}

/// TCP poses in the world frame as flange poses in the base frame.
fn in_base(poses: &[Iso3], base_from_world: &Iso3, mount: &Iso3) -> Vec<Iso3> {
    poses
        .iter()
        .map(|t| reach::flange_in_base(base_from_world, t, mount))
        .collect()
}

fn world_pose(t_robot_from_part: Iso3, p: Point3, q: UnitQuaternion<f64>) -> Iso3 {
    t_robot_from_part * Iso3::from_parts(Translation3::from(p.coords), q)
}
