//! Where the arm's base should stand for a program: a search over base
//! positions on the floor round the program's poses (the base's height and
//! turn kept), each scored by whether the whole chain of poses takes one
//! configuration ([`reach::plan`]) and by its smallest margin from the
//! singularities and joint limits. Screened on a subsample of the chain,
//! the few best checked on all of it.

use crate::planner::algorithms::reach::{self, JointPath};
use crate::planner::geometry::math::{Iso3, Point3, Vec3};
use crate::planner::model::robot::RobotCell;
use rayon::prelude::*;
use serde::Serialize;

/// Margins above this many degrees count alike: past it the nearest
/// placement wins.
const MARGIN_CAP_DEG: f64 = 15.0;
/// Poses of the chain the screen reads at most.
const SCREEN_POSES: usize = 48;
/// Placements the screen passes to the full check.
const FINALISTS: usize = 12;
/// Rounds of finalists checked at most, where the arm meets the cell.
const MAX_ROUNDS: usize = 8;

/// A placement found.
#[derive(Debug, Clone, Serialize)]
pub struct Placement {
    /// The base where it stands now and where it would (robot world
    /// frame, row-major 4x4, mm).
    #[serde(rename = "T_world_from_base")]
    pub t_world_from_base: [[f64; 4]; 4],
    /// How far the base moves, mm.
    pub moved_mm: f64,
    /// The smallest |A5|, elbow angle (degrees), wrist centre from axis 1
    /// (mm) and joint-limit margin (degrees) along the whole chain.
    pub min_wrist_deg: f64,
    pub min_elbow_deg: f64,
    pub min_shoulder_mm: f64,
    pub min_limit_margin_deg: f64,
    /// Placements tried, and how many of them took the whole chain.
    pub tried: usize,
    pub feasible: usize,
}

/// The chain `world` (TCP poses, robot world frame) planned with the base
/// at `base`: its joint path, if one configuration takes it.
fn plan_at(
    cell: &RobotCell,
    base: &Iso3,
    world: &[Iso3],
    flange_from_tcp: &Iso3,
) -> Option<JointPath> {
    let inv = base.inverse();
    let flange: Vec<Iso3> = world
        .iter()
        .map(|t| reach::flange_in_base(&inv, t, flange_from_tcp))
        .collect();
    reach::plan(cell, &flange).path.ok()
}

/// What a search round a chain of TCP poses `world` starts from: the base
/// where it stands, the arm's reach, the poses' centre and the screen's
/// subsample of the chain (at most [`SCREEN_POSES`]).
fn around(cell: &RobotCell, world: &[Iso3]) -> Option<(Iso3, f64, Vec3, Vec<Iso3>)> {
    let now = crate::planner::geometry::math::iso_from_rows(&cell.t_world_from_base).ok()?;
    let arm = cell.model.data();
    let reach_mm = arm.a1 + arm.c2 + arm.c3 + arm.c4;
    let centre = (world.iter()).fold(Vec3::zeros(), |s, t| s + t.translation.vector)
        / world.len().max(1) as f64;
    let step = (world.len() / SCREEN_POSES).max(1);
    let screen: Vec<Iso3> = world.iter().step_by(step).copied().collect();
    Some((now, reach_mm, centre, screen))
}

/// The best base position for the chain of TCP poses `world` (robot world
/// frame): among the placements on rings round the poses' centre (the
/// base's height and turn as `cell` has them) where one configuration takes
/// every pose and `clear` says the arm keeps clear of the cell, the widest
/// margin (counted alike past [`MARGIN_CAP_DEG`]), then the shortest move.
/// `grid`: rings (a fifth of the arm's reach out to all of it) and bearings
/// per ring. None where none does.
pub fn search(
    cell: &RobotCell,
    world: &[Iso3],
    flange_from_tcp: &Iso3,
    clear: &(dyn Fn(&Iso3, &JointPath) -> bool + Sync),
    grid: (usize, usize),
) -> Option<Placement> {
    let (rings, bearings) = (grid.0.max(2), grid.1.max(1));
    if world.is_empty() {
        return None;
    }
    let (now, reach_mm, centre, screen) = around(cell, world)?;
    let candidates: Vec<Iso3> = (0..rings)
        .flat_map(|i| (0..bearings).map(move |j| (i, j)))
        .map(|(i, j)| {
            let d = reach_mm * (0.2 + 0.8 * i as f64 / (rings - 1) as f64);
            let th = std::f64::consts::TAU * j as f64 / bearings as f64;
            let mut t = now;
            t.translation.vector.x = centre.x - d * th.cos();
            t.translation.vector.y = centre.y - d * th.sin();
            t
        })
        .collect();
    let moved = |t: &Iso3| (t.translation.vector - now.translation.vector).norm();
    let score = |m: f64, t: &Iso3| (m.min(MARGIN_CAP_DEG), -moved(t));
    let better = |a: &(f64, f64), b: &(f64, f64)| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1));
    let mut screened: Vec<(Iso3, (f64, f64))> = candidates
        .par_iter()
        .filter_map(|t| {
            let p = plan_at(cell, t, &screen, flange_from_tcp)?;
            Some((*t, score(reach::margin(cell, &p), t)))
        })
        .collect();
    screened.sort_by(|a, b| better(&b.1, &a.1));
    let feasible = screened.len();
    // The finalists in turn, FINALISTS at a time, until one takes the whole
    // chain clear of the cell.
    let best = screened
        .chunks(FINALISTS)
        .take(MAX_ROUNDS)
        .find_map(|round| {
            round
                .par_iter()
                .filter_map(|(t, _)| {
                    let p = plan_at(cell, t, world, flange_from_tcp)?;
                    clear(t, &p).then(|| (*t, score(reach::margin(cell, &p), t), p))
                })
                .max_by(|a, b| better(&a.1, &b.1))
        })?;
    let (t, _, p) = best;
    Some(Placement {
        t_world_from_base: crate::planner::geometry::math::iso_to_rows(&t),
        moved_mm: moved(&t),
        min_wrist_deg: p.min_wrist_deg,
        min_elbow_deg: p.min_elbow_deg,
        min_shoulder_mm: p.min_shoulder_mm,
        min_limit_margin_deg: p.min_limit_margin_deg,
        tried: candidates.len(),
        feasible,
    })
}

/// One cell of a reach map: the arm's base standing at its centre.
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct ReachCell {
    /// Its index on the map's grid and its centre (robot world frame, mm).
    pub i: i32,
    pub j: i32,
    pub x_mm: f64,
    pub y_mm: f64,
    /// The share of the program's poses some configuration takes, each on
    /// its own (0..1).
    pub reachable: f64,
    /// Where one configuration takes the whole program: its worst margin
    /// from the singularities and joint limits past the cell's limits,
    /// degrees ([`reach::margin`]).
    pub margin_deg: Option<f64>,
}

/// A reach map over the floor round a program (ROS-Industrial `reach`'s
/// heat map, for every placement of a grid rather than the one given): for
/// each base position, the share of poses reachable and the worst margin.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct ReachMap {
    pub cell_mm: f64,
    /// The grid's origin (cell (0, 0)'s centre) and the base's height, mm.
    pub origin_mm: [f64; 2],
    pub z_mm: f64,
    /// Where the base stands now (x, y), mm.
    pub base_mm: [f64; 2],
    pub cells: Vec<ReachCell>,
}

impl ReachMap {
    /// The cell the base takes the program from with the widest margin,
    /// margins past [`MARGIN_CAP_DEG`] counted alike and the nearest to
    /// where the base stands of equals (as the placement search ranks
    /// them), if any.
    pub fn best(&self) -> Option<&ReachCell> {
        let score = |c: &ReachCell| {
            let m = c
                .margin_deg
                .unwrap_or(f64::NEG_INFINITY)
                .min(MARGIN_CAP_DEG);
            let d = (c.x_mm - self.base_mm[0]).hypot(c.y_mm - self.base_mm[1]);
            (m, -d)
        };
        (self.cells.iter())
            .filter(|c| c.margin_deg.is_some())
            .max_by(|a, b| {
                let (sa, sb) = (score(a), score(b));
                sa.0.total_cmp(&sb.0).then(sa.1.total_cmp(&sb.1))
            })
    }
}

/// The reach map of the chain of TCP poses `world` (robot world frame): a
/// square grid of `cell_mm` cells round the poses' centre out to the arm's
/// reach, the base's height and turn as `cell` has them; each cell scored
/// on a subsample of the chain (at most 48 poses, as the placement
/// search's screen).
pub fn reach_map(
    cell: &RobotCell,
    world: &[Iso3],
    flange_from_tcp: &Iso3,
    cell_mm: f64,
) -> Option<ReachMap> {
    if world.is_empty() || !(cell_mm.is_finite() && cell_mm > 1.0) {
        return None;
    }
    let (now, reach_mm, centre, screen) = around(cell, world)?;
    let half = (reach_mm / cell_mm).ceil() as i32;
    let origin = [
        centre.x - half as f64 * cell_mm,
        centre.y - half as f64 * cell_mm,
    ];
    let ij: Vec<(i32, i32)> = (0..=2 * half)
        .flat_map(|i| (0..=2 * half).map(move |j| (i, j)))
        .collect();
    let cells: Vec<ReachCell> = ij
        .par_iter()
        .map(|&(i, j)| {
            let (x, y) = (
                origin[0] + i as f64 * cell_mm,
                origin[1] + j as f64 * cell_mm,
            );
            let mut t = now;
            t.translation.vector.x = x;
            t.translation.vector.y = y;
            let inv = t.inverse();
            let flange: Vec<Iso3> = (screen.iter())
                .map(|p| reach::flange_in_base(&inv, p, flange_from_tcp))
                .collect();
            let r = reach::plan(cell, &flange);
            let ok = r.pose_faults.iter().filter(|f| f.is_none()).count();
            ReachCell {
                i,
                j,
                x_mm: x,
                y_mm: y,
                reachable: ok as f64 / screen.len() as f64,
                margin_deg: r.path.ok().map(|p| reach::margin(cell, &p)),
            }
        })
        .collect();
    Some(ReachMap {
        cell_mm,
        origin_mm: origin,
        z_mm: now.translation.vector.z,
        base_mm: [now.translation.vector.x, now.translation.vector.y],
        cells,
    })
}

impl Placement {
    /// Where the base stands, mm.
    pub fn position(&self) -> Point3 {
        let r = &self.t_world_from_base;
        Point3::new(r[0][3], r[1][3], r[2][3])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planner::algorithms::kinematics::forward;
    use crate::planner::algorithms::reach::tool_mount;

    #[test]
    fn the_reach_map_scores_the_base_where_it_takes_the_program_and_not_beyond_its_reach() {
        let cell = RobotCell::default();
        let mount = tool_mount(150.0, 0.0);
        // A 20 mm circle the arm takes from its base at the origin with the
        // wrist well bent (A5 60°).
        let j = [0.0f64, 0.2, 0.1, 0.0, 60f64.to_radians(), 0.0];
        let tcp = forward(&cell.model.data(), &j) * mount;
        let world: Vec<Iso3> = (0..=36)
            .map(|i| {
                let a = (i as f64 * 10.0).to_radians();
                let d = tcp.rotation * Vec3::new(20.0 * a.cos(), 20.0 * a.sin(), 0.0);
                Iso3::from_parts((tcp.translation.vector + d).into(), tcp.rotation)
            })
            .collect();
        let m = reach_map(&cell, &world, &mount, 100.0).unwrap();
        let arm = cell.model.data();
        let reach_mm = arm.a1 + arm.c2 + arm.c3 + arm.c4;
        // The cell under the base as it stands takes the whole program.
        let at_base = (m.cells.iter())
            .min_by(|a, b| (a.x_mm.hypot(a.y_mm)).total_cmp(&b.x_mm.hypot(b.y_mm)))
            .unwrap();
        assert!(at_base.x_mm.hypot(at_base.y_mm) < 75.0, "{at_base:?}");
        assert_eq!(at_base.reachable, 1.0, "{at_base:?}");
        assert!(at_base.margin_deg.is_some_and(|d| d > 5.0), "{at_base:?}");
        // Cells farther from every pose than the arm reaches take none.
        let c = tcp.translation.vector;
        for cl in &m.cells {
            if (cl.x_mm - c.x).hypot(cl.y_mm - c.y) > reach_mm + 200.0 {
                assert_eq!(cl.reachable, 0.0, "{cl:?}");
                assert!(cl.margin_deg.is_none());
            }
        }
        // The best: the widest margin (capped), the nearest to the base of
        // equals.
        let best = m.best().unwrap();
        let capped = |c: &ReachCell| c.margin_deg.unwrap_or(-1.0).min(MARGIN_CAP_DEG);
        assert!(m.cells.iter().all(|c| capped(c) <= capped(best)));
        let d = |c: &ReachCell| c.x_mm.hypot(c.y_mm);
        let nearest = (m.cells.iter())
            .filter(|c| capped(c) == capped(best))
            .map(d)
            .fold(f64::INFINITY, f64::min);
        assert_eq!(d(best), nearest);
        assert!(m.cells.iter().filter(|c| capped(c) == capped(best)).count() > 1);
        assert!(m.cells.iter().any(|c| c.reachable == 0.0));
    }
}
