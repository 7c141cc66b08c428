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
    let now = crate::planner::geometry::math::iso_from_rows(&cell.t_world_from_base).ok()?;
    let arm = cell.model.data();
    let reach_mm = arm.a1 + arm.c2 + arm.c3 + arm.c4;
    let centre = world
        .iter()
        .fold(Vec3::zeros(), |s, t| s + t.translation.vector)
        / world.len() as f64;
    let step = (world.len() / SCREEN_POSES).max(1);
    let screen: Vec<Iso3> = world.iter().step_by(step).copied().collect();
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

impl Placement {
    /// Where the base stands, mm.
    pub fn position(&self) -> Point3 {
        let r = &self.t_world_from_base;
        Point3::new(r[0][3], r[1][3], r[2][3])
    }
}
