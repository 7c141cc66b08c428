//! The robot cell's check: every pose of the program taken by the arm in
//! one configuration, the targets no configuration takes counted by their
//! fault, and the way forward where it fails (a base placement found).

use crate::planner::model::robot::{CellSetup, RobotCell};
use crate::planner::program::cell::CellOutput;
use crate::planner::stages::export::checks::check::Check;

/// The gate's check of the cell: every pose of the program taken in one
/// configuration.
pub fn robot(c: &CellOutput, cell: &RobotCell) -> Option<Check> {
    if !c.checked {
        return None;
    }
    let failed = c.failure.is_some() as usize as f64;
    let mut ch = Check::new(
        "robot.configuration",
        "poses the arm cannot take in one configuration (reach, joint limits, singularities, flips)",
        failed,
        "<=",
        0.0,
        "poses",
    );
    ch = match &c.failure {
        Some(f) => placement_remedy(
            ch.detail(format!(
                "{} ({}); {} target(s) no configuration takes at all{}",
                f.line(),
                c.arm,
                c.faulty_targets.len(),
                kinds_words(&c.faulty_kinds)
            ))
            .targets(f.target.into_iter().chain(c.faulty_targets.iter().copied())),
            c,
            cell,
        ),
        None => ch.detail(format!(
            "{}: cfx {}, |A5| >= {:.1}° (limit {}°), elbow >= {:.1}° (limit {}°), wrist centre >= {:.0} mm from axis 1, joint limits >= {:.1}° away{}",
            c.arm,
            c.cfx.unwrap_or(0),
            c.min_wrist_deg,
            cell.min_wrist_deg,
            c.min_elbow_deg,
            cell.min_elbow_deg,
            c.min_shoulder_mm,
            c.min_limit_margin_deg,
            match c.roll_range() {
                Some((lo, hi)) => format!("; the tool rolled {lo:.0}..{hi:.0}° about its axis"),
                None => String::new(),
            }
        )),
    };
    Some(ch)
}

/// The gate's check of the smaller tools' passes: each taken by the arm in
/// one configuration with its own tool, clear of the cell.
pub fn passes(
    passes: &[crate::planner::stages::export::passes::PassCell],
    cell: &RobotCell,
) -> Option<Check> {
    if passes.is_empty() || !cell.check {
        return None;
    }
    let bad: Vec<String> = (passes.iter().enumerate())
        .filter_map(|(k, p)| {
            let what = match (&p.failure, &p.collision) {
                (Some(f), _) => f.clone(),
                (None, Some(c)) => format!(
                    "{} meets {} at {}",
                    c.meeting.link, c.meeting.obstacle, c.at
                ),
                (None, None) => return None,
            };
            Some(format!("pass {} ({}): {what}", k + 2, p.tool))
        })
        .collect();
    let ch = Check::new(
        "robot.passes",
        "smaller tools' passes the arm cannot take in one configuration, or where it meets the cell",
        bad.len() as f64,
        "<=",
        0.0,
        "passes",
    );
    Some(if bad.is_empty() {
        let wrist = passes
            .iter()
            .map(|p| p.min_wrist_deg)
            .fold(f64::INFINITY, f64::min);
        ch.detail(format!(
            "{} pass(es), each in one configuration with its own tool, |A5| >= {wrist:.1}° (limit {}°), clear of the cell",
            passes.len(),
            cell.min_wrist_deg
        ))
    } else {
        ch.detail(bad.join("; "))
    })
}

/// The gate's check of the arm against its cell: no link, nor the spindle
/// and tool holder, within the clearance of the part, the table or the
/// fixture anywhere along the program (home and back included). Only where
/// one configuration takes the program (else there are no joints to check).
pub fn collision(c: &CellOutput, cell: &RobotCell, setup: &CellSetup) -> Option<Check> {
    if !c.collision_checked || c.target_joints.is_empty() {
        return None;
    }
    let met = c.collision.as_ref().map_or(0, |m| m.poses) as f64;
    let ch = Check::new(
        "robot.collision",
        "poses where the arm, the spindle or the tool holder meets the part, the table or the fixture",
        met,
        "<=",
        0.0,
        "poses",
    );
    Some(match &c.collision {
        Some(m) => {
            let ch = ch
                .detail(format!(
                    "{}: {} ({} of {} poses checked, {} target(s))",
                    m.at,
                    m.meeting.describe(setup.clearance_mm),
                    m.poses,
                    m.checked,
                    m.targets.len()
                ))
                .targets(m.targets.iter().copied());
            if m.meeting.follows_tool {
                tool_remedy(ch, &m.meeting.link, setup)
            } else {
                placement_remedy(ch, c, cell)
            }
        }
        None => ch.detail(format!(
            "the {}'s links and {} clear of the part, {}{} by {} mm",
            c.arm,
            match setup.tool_stickout_mm {
                Some(l) => format!(
                    "the spindle and holder (radius {} mm, down to {l} mm above the TCP)",
                    setup.spindle_radius_mm
                ),
                None => "the flange (the whole tool free length, as the tool checks see it)".into(),
            },
            if setup.table_z_mm.is_some() {
                "the table, "
            } else {
                ""
            },
            if setup.fixture.is_empty() {
                "no fixture".to_string()
            } else {
                format!("{} fixture solid(s)", setup.fixture.len())
            },
            setup.clearance_mm
        )),
    })
}

/// The way forward where what follows the tool (the wrist, the spindle and
/// holder) meets the cell: no placement of the base moves it.
fn tool_remedy(ch: Check, link: &str, setup: &CellSetup) -> Check {
    use crate::planner::model::remedy::Action;
    ch.remedy(
        Action::Operator,
        format!(
            "the {link} follows the tool wherever the arm stands: a longer tool or file (`tool_length_mm`, `[cell] tool_stickout_mm`), a slimmer holder (`spindle_radius_mm` {} mm), the tool tilted (`tool_tilt_deg`), or the part held clear of the table",
            setup.spindle_radius_mm
        ),
    )
}

/// The refused check's way forward: the base where the placement search
/// found the whole program taken in one configuration, or, where none was,
/// what the operator can change.
fn placement_remedy(ch: Check, c: &CellOutput, cell: &RobotCell) -> Check {
    use crate::planner::model::remedy::Action;
    match &c.placement {
        Some(pl) => {
            let q = pl.position();
            ch.remedy(
                Action::MoveBase {
                    t_world_from_base: pl.t_world_from_base,
                },
                format!(
                    "move the arm's base to ({:.0}, {:.0}, {:.0}) mm in the robot world frame, {:.0} mm from where it stands: the whole program then takes one configuration clear of the cell, |A5| >= {:.1}° (limit {}°), elbow >= {:.1}°, joint limits >= {:.1}° away ({} of {} placements round the part tried take it)",
                    q.x, q.y, q.z, pl.moved_mm, pl.min_wrist_deg, cell.min_wrist_deg, pl.min_elbow_deg, pl.min_limit_margin_deg, pl.feasible, pl.tried
                ),
            )
        }
        None => ch.remedy(
            Action::Operator,
            format!(
                "no base position on the floor round the part, at the base's height and turn, takes the whole program in one configuration clear of the part, the table and the fixture: raise or turn the part, move the fixture, or mount the {} otherwise",
                c.arm
            ),
        ),
    }
}

/// " (110 within the wrist singularity's margin, 6 out of reach)".
fn kinds_words(kinds: &[(String, usize)]) -> String {
    if kinds.is_empty() {
        return String::new();
    }
    let w: Vec<String> = kinds.iter().map(|(k, n)| format!("{n} {k}")).collect();
    format!(" ({})", w.join(", "))
}
