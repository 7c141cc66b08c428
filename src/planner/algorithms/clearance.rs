//! How far the tool's body enters a part: the file is a cylinder of radius
//! `r` from its tip (the TCP) along its axis for `length` mm. A point
//! inside the cylinder at target `i` enters it by the shortest way out:
//! `min(r - ρ, h, length - h)` (ρ its distance from the axis, `h` its height
//! above the tip along the axis). A part is given as points (a scan) or as a
//! mesh sampled densely near the path ([`mesh_sampling`]): a flat wall
//! sampled at spacing `s` is under-measured by at most `s² / (8 r)`.

use super::mesh_sampling::{sample_for_tool, Footprints, PLAN_SAMPLING};
use crate::planner::geometry::math::{Point3, Vec3};
use crate::planner::geometry::mesh::TriMesh;
use rayon::prelude::*;

/// The tool body.
#[derive(Debug, Clone, Copy)]
pub struct Cylinder {
    pub radius_mm: f64,
    pub length_mm: f64,
}

/// Every (target, depth, height above the tip) of a point of `points`
/// inside a target's tool body (`extra_length`: per target, how much longer
/// the swept body is). The depth is the shortest way out, or with `radial`
/// the way out across the axis alone (how far the tool must step aside).
fn hits(
    points: &[Point3],
    tcp: &[Point3],
    axis: &Vec3,
    tool: Cylinder,
    extra_length: &(dyn Fn(usize) -> f64 + Sync),
    radial: bool,
) -> Vec<(usize, f64, f64)> {
    let fp = Footprints::new(tcp, axis);
    let a = fp.axis;
    let r = tool.radius_mm;
    points
        .par_iter()
        .flat_map_iter(|p| {
            let flat = p - a * a.dot(&p.coords);
            // Every tip within the radius (dense round a corner), and a
            // quick miss for a point far from the path.
            fp.tree
                .radius(&flat, r)
                .into_iter()
                .filter(|nb| nb.dist < r)
                .filter_map(|nb| {
                    let i = nb.index;
                    let h = (p - tcp[i]).dot(&a);
                    let len = tool.length_mm + extra_length(i);
                    let across = r - nb.dist;
                    let d = if radial {
                        across
                    } else {
                        across.min(h).min(len - h)
                    };
                    (h > 0.0 && h < len).then_some((i, d, h))
                })
                .collect::<Vec<_>>()
        })
        .collect()
}

/// For every target, how deep the deepest of `points` lies inside the tool
/// (0 where none does), mm; and the number of points inside each.
/// `extra_length`: per target, how much longer the swept body is there (the
/// approach and retract moves run along the axis, so they sweep a longer
/// cylinder at the first and last targets).
pub fn penetration(
    points: &[Point3],
    tcp: &[Point3],
    axis: &Vec3,
    tool: Cylinder,
    extra_length: &(dyn Fn(usize) -> f64 + Sync),
) -> (Vec<f64>, Vec<usize>) {
    let n = tcp.len();
    let mut depth = vec![0.0f64; n];
    let mut count = vec![0usize; n];
    if n == 0 {
        return (depth, count);
    }
    for (i, d, _) in hits(points, tcp, axis, tool, extra_length, false) {
        depth[i] = depth[i].max(d);
        count[i] += 1;
    }
    (depth, count)
}

/// Like [`penetration`], but each target's depth is that of its `k`-th
/// deepest point (0 where fewer than `k` points are inside): single stray
/// points (noise, an unlabelled fringe of flash, which the tool is meant to
/// cut) do not count, a wall the tool cuts into does.
pub fn penetration_kth(
    points: &[Point3],
    tcp: &[Point3],
    axis: &Vec3,
    tool: Cylinder,
    extra_length: &(dyn Fn(usize) -> f64 + Sync),
    k: usize,
) -> Vec<f64> {
    let n = tcp.len();
    if n == 0 || k == 0 {
        return vec![0.0; n];
    }
    // The k deepest per target, kept sorted (deepest first).
    let mut top: Vec<Vec<f64>> = vec![Vec::new(); n];
    for (i, d, _) in hits(points, tcp, axis, tool, extra_length, false) {
        let t = &mut top[i];
        let at = t.partition_point(|x| *x >= d);
        if at < k {
            t.insert(at, d);
            t.truncate(k);
        }
    }
    top.iter()
        .map(|t| if t.len() >= k { t[k - 1] } else { 0.0 })
        .collect()
}

/// What stepping the tips out gave: how many moved, the largest move (mm),
/// the tips no step along their outward direction clears (a wall across a
/// recess under an overhang: the tool cannot get to them at all), and the
/// tips cleared only farther out than the radius (an overhang above the
/// plane: the tool passes there without touching its contact point).
#[derive(Debug, Clone, Default)]
pub struct Cleared {
    pub moved: usize,
    pub max_step_mm: f64,
    /// Per tip, how far it stepped, mm.
    pub step_mm: Vec<f64>,
    pub blocked: Vec<bool>,
    pub off_contact: Vec<bool>,
    /// Per tip, where it is blocked by a face under the plane that the
    /// file's end reaches: how far above the end that face's highest point
    /// inside the file lies (the file raised that much clears it), mm.
    pub floor_mm: Vec<Option<f64>>,
}

/// Moves each tip out along its `outward` direction (across the axis)
/// until no point of `points` lies inside its cylinder (of `radius`,
/// reaching from the tip up the axis without end) by more than `tol_mm`,
/// measured across the axis. A few rounds (a move off one wall can meet
/// another); a tip still inside after them is blocked, one stepped out
/// farther than the radius is off its contact point.
pub fn push_clear(
    points: &[Point3],
    tcp: &mut [Point3],
    outward: &[Vec3],
    axis: &Vec3,
    radius: f64,
    tol_mm: f64,
) -> Cleared {
    const ROUNDS: usize = 4;
    let n = tcp.len();
    let mut total = vec![0.0f64; n];
    let mut blocked = vec![false; n];
    for round in 0..=ROUNDS {
        let over = radial_overlap(points, tcp, axis, radius);
        if round == ROUNDS {
            blocked = over.iter().map(|o| *o > tol_mm).collect();
            break;
        }
        let mut any = false;
        for i in 0..n {
            if over[i] > tol_mm {
                // A little past the overlap: the point is then clear by
                // half the tolerance.
                let step = over[i] + 0.5 * tol_mm;
                tcp[i] += outward[i] * step;
                total[i] += step;
                any = true;
            }
        }
        if !any {
            break;
        }
    }
    let off_contact = total
        .iter()
        .zip(&blocked)
        .map(|(t, b)| !b && *t > radius)
        .collect();
    Cleared {
        moved: total.iter().filter(|t| **t > 0.0).count(),
        max_step_mm: total.iter().copied().fold(0.0, f64::max),
        step_mm: total,
        blocked,
        off_contact,
        floor_mm: vec![None; n],
    }
}

/// Per tip, how far the deepest of `points` lies inside its cylinder of
/// `radius` from the tip up the axis without end, across the axis (0 where
/// none does), mm.
pub fn radial_overlap(points: &[Point3], tcp: &[Point3], axis: &Vec3, radius: f64) -> Vec<f64> {
    let body = Cylinder {
        radius_mm: radius,
        length_mm: f64::INFINITY,
    };
    let mut over = vec![0.0f64; tcp.len()];
    for (i, d, _) in hits(points, tcp, axis, body, &|_| 0.0, true) {
        over[i] = over[i].max(d);
    }
    over
}

/// Per tip, how high above it along the axis the highest of `points` lies
/// that is inside its cylinder of `radius` by more than `tol_mm` across the
/// axis (None where none is): what stops a tip that no step aside clears.
/// Lower than the plane, it is a face under the contour that the file's
/// end reaches (its contact band goes down into it), not a wall beside it.
pub fn highest_inside(
    points: &[Point3],
    tips: &[Point3],
    axis: &Vec3,
    radius: f64,
    tol_mm: f64,
) -> Vec<Option<f64>> {
    let body = Cylinder {
        radius_mm: radius,
        length_mm: f64::INFINITY,
    };
    let mut top: Vec<Option<f64>> = vec![None; tips.len()];
    for (i, d, h) in hits(points, tips, axis, body, &|_| 0.0, true) {
        if d > tol_mm {
            top[i] = Some(top[i].map_or(h, |t: f64| t.max(h)));
        }
    }
    top
}

/// The TCP path as the robot moves it, for measuring the body along the
/// moves and not only at the targets: every target, and between targets
/// farther apart than `gap_mm` (a bridge over a span the tool cannot
/// reach) points every `gap_mm` on the straight move; each with the target
/// its move starts from.
pub fn along_moves(tcp: &[Point3], closed: bool, gap_mm: f64) -> (Vec<Point3>, Vec<usize>) {
    let n = tcp.len();
    let gap = gap_mm.max(0.05);
    let (mut pts, mut owner) = (Vec::with_capacity(n), Vec::with_capacity(n));
    for i in 0..n {
        pts.push(tcp[i]);
        owner.push(i);
        let j = if i + 1 < n {
            i + 1
        } else if closed && n > 1 {
            0
        } else {
            continue;
        };
        let d = tcp[j] - tcp[i];
        let k = (d.norm() / gap).ceil() as usize;
        for m in 1..k {
            pts.push(tcp[i] + d * (m as f64 / k as f64));
            owner.push(i);
        }
    }
    (pts, owner)
}

/// Per target, the largest of `depth` over the points of its move
/// (`owner`, from [`along_moves`]).
pub fn per_target(depth: &[f64], owner: &[usize], n: usize) -> Vec<f64> {
    let mut out = vec![0.0f64; n];
    for (d, &i) in depth.iter().zip(owner) {
        out[i] = out[i].max(*d);
    }
    out
}

/// The heights along `axis` (absolute) a tool body of `length` reaches
/// from the tips `tcp` (plus `extra` above).
pub fn body_heights(tcp: &[Point3], axis: &Vec3, length: f64, extra: f64) -> (f64, f64) {
    let h: Vec<f64> = tcp.iter().map(|q| axis.dot(&q.coords)).collect();
    let lo = h.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = h.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    (lo, hi + length + extra)
}

/// Proper self-crossings of a polyline seen along `axis` (its projection
/// onto the plane across the axis): how many segment pairs cross.
pub fn self_crossings(pts: &[Point3], closed: bool, axis: &Vec3) -> usize {
    let (u, v) = crate::planner::geometry::math::plane_basis(axis);
    let p2: Vec<[f64; 2]> = pts
        .iter()
        .map(|p| [p.coords.dot(&u), p.coords.dot(&v)])
        .collect();
    super::offset::crossings(&p2, closed)
}

/// Clearance the tool body keeps from the adapted CAD, mm (the export
/// gate allows 0.05 by default).
const BODY_TOLERANCE_MM: f64 = 0.02;

/// How finely the moves between the tips are sampled when they are cleared,
/// mm: a wall point between two samples is missed by at most `g² / (8 r)`,
/// kept to half the tolerance (0.49 mm for the 3 mm file).
fn move_sample_mm(radius_mm: f64) -> f64 {
    (4.0 * radius_mm * BODY_TOLERANCE_MM).sqrt().min(0.5)
}

/// Steps each TCP out along its normal until the file's cylinder (radius
/// `radius_mm`), from the tip up through the part's whole height, clears the
/// mesh ([`Cleared`]). The plane lies `plane_above_tip_mm` above the tips:
/// a blocked tip whose obstruction lies wholly below it is stopped by a face
/// under the contour ([`Cleared::floor_mm`]).
pub fn clear_body(
    mesh: &TriMesh,
    tcp: &mut [Point3],
    normal: &[Vec3],
    a: &Vec3,
    radius_mm: f64,
    closed: bool,
    plane_above_tip_mm: f64,
) -> Cleared {
    let top = mesh
        .vertices
        .iter()
        .map(|v| a.dot(&v.coords))
        .fold(f64::NEG_INFINITY, f64::max);
    let low = tcp
        .iter()
        .map(|q| a.dot(&q.coords))
        .fold(f64::INFINITY, f64::min);
    let samples = sample_for_tool(mesh, tcp, a, radius_mm, (low, top), PLAN_SAMPLING);
    let start = tcp.to_vec();
    let mut c = push_clear(&samples, tcp, normal, a, radius_mm, BODY_TOLERANCE_MM);
    if c.moved > 0 {
        // A tip stepped far may have left the mesh sampled about the first
        // tips: the moved ones measured again about where they are now.
        let moved: Vec<usize> = (0..tcp.len()).filter(|&i| c.step_mm[i] > 0.0).collect();
        let tips: Vec<Point3> = moved.iter().map(|&i| tcp[i]).collect();
        let again = sample_for_tool(mesh, &tips, a, radius_mm, (low, top), PLAN_SAMPLING);
        let over = radial_overlap(&again, &tips, a, radius_mm);
        for (&i, o) in moved.iter().zip(over) {
            if o > BODY_TOLERANCE_MM {
                c.blocked[i] = true;
                c.off_contact[i] = false;
            }
        }
    }
    // What stops a blocked tip, read where it started (stepped aside in
    // vain off a face under it, it ends in whatever wall lies beyond).
    let stuck: Vec<usize> = (0..tcp.len()).filter(|&i| c.blocked[i]).collect();
    if !stuck.is_empty() {
        let tips: Vec<Point3> = stuck.iter().map(|&i| start[i]).collect();
        let highest = highest_inside(&samples, &tips, a, radius_mm, BODY_TOLERANCE_MM);
        for (&i, h) in stuck.iter().zip(highest) {
            c.floor_mm[i] = h.filter(|h| *h < plane_above_tip_mm);
        }
    }
    let blocked = c.blocked.clone();
    clear_moves(
        &samples,
        tcp,
        normal,
        a,
        radius_mm,
        closed,
        &blocked,
        &mut c.step_mm,
    );
    for (i, s) in c.step_mm.iter().enumerate() {
        c.off_contact[i] |= !c.blocked[i] && *s > radius_mm;
    }
    c.moved = c.step_mm.iter().filter(|s| **s > 0.0).count();
    c.max_step_mm = c.step_mm.iter().copied().fold(0.0, f64::max);
    c
}

/// How far the file rises to clear a face under the plane whose highest
/// point inside it lies `need` above its end: a little more, never past
/// its end reaching the plane.
fn lift_for(need: f64, plane_above_tip_mm: f64) -> f64 {
    (need + 2.0 * BODY_TOLERANCE_MM).min(plane_above_tip_mm)
}

/// The rise [`clear_body_over_floor`] gives tips that stand in `points`
/// by `over` across the axis ([`radial_overlap`]) without stepping aside:
/// where what is inside a tip lies wholly under the plane (a face its end
/// reaches), the largest such rise; 0 where none.
pub fn floor_lift(
    points: &[Point3],
    tips: &[Point3],
    over: &[f64],
    axis: &Vec3,
    radius: f64,
    plane_above_tip_mm: f64,
) -> f64 {
    let stuck: Vec<Point3> = (tips.iter().zip(over))
        .filter(|(_, o)| **o > BODY_TOLERANCE_MM)
        .map(|(t, _)| *t)
        .collect();
    highest_inside(points, &stuck, axis, radius, BODY_TOLERANCE_MM)
        .into_iter()
        .flatten()
        .filter(|h| *h < plane_above_tip_mm)
        .reduce(f64::max)
        .map_or(0.0, |need| lift_for(need, plane_above_tip_mm))
}

/// [`clear_body`], and where a face under the plane stops the file's end
/// (its contact band reaches down into it, [`Cleared::floor_mm`]), the
/// whole path raised once along the axis by the largest such lift, never
/// past the band's end reaching the plane, and cleared again: the file
/// cannot go into the part, and rides over the face instead. The tips
/// `tcp` and their unsmoothed `raw` are raised with it. Returns what the
/// clearing gave and the lift (0 when none was needed), mm.
#[allow(clippy::too_many_arguments)]
pub fn clear_body_over_floor(
    mesh: &TriMesh,
    tcp: &mut [Point3],
    raw: &mut [Point3],
    normal: &[Vec3],
    a: &Vec3,
    radius_mm: f64,
    closed: bool,
    plane_above_tip_mm: f64,
) -> (Cleared, f64) {
    let start = tcp.to_vec();
    let c = clear_body(mesh, tcp, normal, a, radius_mm, closed, plane_above_tip_mm);
    let Some(need) = c.floor_mm.iter().flatten().copied().reduce(f64::max) else {
        return (c, 0.0);
    };
    let lift = lift_for(need, plane_above_tip_mm);
    for (t, s) in tcp.iter_mut().zip(&start) {
        *t = s + a * lift;
    }
    for q in raw.iter_mut() {
        *q += a * lift;
    }
    let again = clear_body(
        mesh,
        tcp,
        normal,
        a,
        radius_mm,
        closed,
        plane_above_tip_mm - lift,
    );
    (again, lift)
}

/// The straight moves between the tips clear as well as the tips: where a
/// move's middle enters the body (the tips stepped out by different
/// amounts, a wall leaning between them), both ends step out by that much.
/// A few rounds; blocked tips (dropped later) are left. Each step is added
/// to the tip's `step_mm`.
#[allow(clippy::too_many_arguments)]
fn clear_moves(
    samples: &[Point3],
    tcp: &mut [Point3],
    normal: &[Vec3],
    a: &Vec3,
    radius_mm: f64,
    closed: bool,
    blocked: &[bool],
    step_mm: &mut [f64],
) {
    // The moves the robot makes: between the tips that stay (the blocked
    // ones are dropped later, and their neighbours then move straight
    // from one to the other).
    let kept: Vec<usize> = (0..tcp.len()).filter(|&i| !blocked[i]).collect();
    let n = kept.len();
    if n < 2 {
        return;
    }
    for _ in 0..8 {
        // Every move sampled along its length (a long one, round an
        // overhang's corner or over a dropped span, can cut into the part
        // between its ends and its middle), the deepest overlap on each.
        let tips: Vec<Point3> = kept.iter().map(|&i| tcp[i]).collect();
        let (pts, owner) = along_moves(&tips, closed, move_sample_mm(radius_mm));
        let over_pts = radial_overlap(samples, &pts, a, radius_mm);
        let mut over = vec![0.0f64; n];
        for (k, o) in over_pts.iter().enumerate() {
            // The tips themselves were cleared: only the points between.
            if pts[k] != tips[owner[k]] {
                over[owner[k]] = over[owner[k]].max(*o);
            }
        }
        let mut any = false;
        for (m, o) in over.iter().enumerate() {
            if *o > BODY_TOLERANCE_MM {
                for k in [kept[m], kept[(m + 1) % n]] {
                    let step = o + 0.5 * BODY_TOLERANCE_MM;
                    tcp[k] += normal[k] * step;
                    step_mm[k] += step;
                }
                any = true;
            }
        }
        if !any {
            break;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_tool_against_a_wall_enters_by_its_overlap() {
        // A wall x = 0 (points at x = 0, y in [-5, 5], z in [0, 10]); the
        // tool's axis +z, tip at (2.5, 0, 1), radius 3: 0.5 mm into the wall.
        let mut wall = Vec::new();
        for j in -50..=50 {
            for k in 0..=100 {
                wall.push(Point3::new(0.0, j as f64 * 0.1, k as f64 * 0.1));
            }
        }
        let tool = Cylinder {
            radius_mm: 3.0,
            length_mm: 20.0,
        };
        let tcp = [Point3::new(2.5, 0.0, 1.0), Point3::new(3.2, 0.0, 1.0)];
        let (d, c) = penetration(&wall, &tcp, &Vec3::z(), tool, &|_| 0.0);
        assert!((d[0] - 0.5).abs() < 1e-3, "{d:?}");
        assert!(c[0] > 0);
        assert_eq!(d[1], 0.0);
        // Below the tip: nothing enters from under the flat end.
        let tcp = [Point3::new(2.5, 0.0, 11.0)];
        let (d, _) = penetration(&wall, &tcp, &Vec3::z(), tool, &|_| 0.0);
        assert_eq!(d[0], 0.0);
        // A longer swept body (an approach from above) reaches it.
        let tcp = [Point3::new(2.5, 0.0, -25.0)];
        let (d, _) = penetration(&wall, &tcp, &Vec3::z(), tool, &|_| 10.0);
        assert!((d[0] - 0.5).abs() < 1e-3, "{d:?}");
    }

    #[test]
    fn a_tip_in_a_recess_narrower_than_the_file_is_blocked() {
        // A 5 mm slot between two solids (walls x = 0 and x = 5, their tops
        // at z = 10), the axis +z; a 3 mm file on the wall x = 0 steps out
        // along +x, into the far wall and through it, where the far solid's
        // top crosses its body.
        let mut pts = Vec::new();
        for x in [0.0, 5.0] {
            for j in -30..=30 {
                for k in 0..=50 {
                    pts.push(Point3::new(x, j as f64 * 0.1, k as f64 * 0.2));
                }
            }
        }
        for i in 0..=150 {
            for j in -30..=30 {
                pts.push(Point3::new(5.0 + i as f64 * 0.2, j as f64 * 0.1, 10.0));
            }
        }
        // A tip on a plain wall (x = -20) for contrast, and one 3 mm off a
        // wall x = -35 under an overhang to x = -28 (a sheet at z = 10).
        for j in -30..=30 {
            for k in 0..=50 {
                pts.push(Point3::new(-20.0, j as f64 * 0.1, k as f64 * 0.2));
            }
            for i in 0..=60 {
                pts.push(Point3::new(-40.0 + i as f64 * 0.2, j as f64 * 0.1, 10.0));
            }
        }
        let mut tcp = [
            Point3::new(2.5, 0.0, 1.0),
            Point3::new(-21.0, 0.0, 1.0),
            Point3::new(-32.0, 0.0, 1.0),
        ];
        let out = [Vec3::x(), -Vec3::x(), Vec3::x()];
        let c = push_clear(&pts, &mut tcp, &out, &Vec3::z(), 3.0, 0.02);
        assert!(c.blocked[0], "the slot's tip is not blocked: {c:?}");
        assert!(!c.blocked[1] && !c.off_contact[1]);
        assert!((c.step_mm[1] - 2.01).abs() < 0.02, "{:?}", c.step_mm);
        // Under the overhang: cleared only past its edge, 7 mm out.
        assert!(!c.blocked[2] && c.off_contact[2], "{c:?}");
        assert!(tcp[2].x > -28.0 + 2.95, "{:?}", tcp[2]);
    }

    #[test]
    fn a_move_over_a_dropped_tip_is_cleared_along_its_length() {
        // A block's corner (walls x = 0 for y < 0 and y = 0 for x < 0, 10 mm
        // high), a 1 mm file round it: the tips either side clear, the one
        // at the corner blocked (it is dropped, and the robot moves straight
        // from one neighbour to the other, across the corner).
        let mut pts = Vec::new();
        for i in 0..=100 {
            for k in 0..=20 {
                let (t, z) = (-10.0 + i as f64 * 0.1, k as f64 * 0.5);
                pts.push(Point3::new(0.0, t, z));
                pts.push(Point3::new(t, 0.0, z));
            }
        }
        let mut tcp = [
            Point3::new(1.0, -3.0, 1.0),
            Point3::new(0.0, 0.0, 1.0),
            Point3::new(-3.0, 1.0, 1.0),
        ];
        let normal = [Vec3::x(), Vec3::x(), Vec3::y()];
        let blocked = [false, true, false];
        let mut step = [0.0; 3];
        let (a, r) = (Vec3::z(), 1.0);
        clear_moves(&pts, &mut tcp, &normal, &a, r, false, &blocked, &mut step);
        let mv = [tcp[0], tcp[2]];
        let (along, _) = along_moves(&mv, false, 0.1);
        let worst = radial_overlap(&pts, &along, &a, r)
            .into_iter()
            .fold(0.0, f64::max);
        assert!(worst <= BODY_TOLERANCE_MM, "{worst} mm into the corner");
        // Each neighbour stepped out along its own normal, the dropped one
        // left where it was; the line clears the corner by the radius only
        // with 2 + √2 mm out each (the steps are equal by symmetry).
        assert!(
            step[0] > 3.3 && (step[0] - step[2]).abs() < 1e-9,
            "{step:?}"
        );
        assert_eq!(step[1], 0.0);
        assert_eq!(tcp[1], Point3::new(0.0, 0.0, 1.0));
    }

    #[test]
    fn a_long_move_is_measured_along_its_length() {
        let tcp = [
            Point3::new(0.0, 0.0, 0.0),
            Point3::new(10.0, 0.0, 0.0),
            Point3::new(10.5, 0.0, 0.0),
        ];
        let (pts, owner) = along_moves(&tcp, false, 1.0);
        assert_eq!(pts.len(), 3 + 9);
        assert_eq!(owner.iter().filter(|o| **o == 0).count(), 10);
        assert!(pts.iter().any(|p| (p.x - 5.0).abs() < 1e-9));
        let depth: Vec<f64> = pts
            .iter()
            .map(|p| if (p.x - 5.0).abs() < 1e-9 { 1.5 } else { 0.0 })
            .collect();
        assert_eq!(per_target(&depth, &owner, 3), vec![1.5, 0.0, 0.0]);
        // Closed: the move back to the start as well.
        let (pts, _) = along_moves(&tcp, true, 1.0);
        assert_eq!(pts.len(), 3 + 9 + 10);
    }

    /// An axis-aligned box from `lo` to `hi`.
    fn block(lo: [f64; 3], hi: [f64; 3]) -> TriMesh {
        let mut m = crate::planner::geometry::mesh::tests::cube(1.0);
        for v in &mut m.vertices {
            for k in 0..3 {
                v[k] = lo[k] + v[k] * (hi[k] - lo[k]);
            }
        }
        m
    }

    #[test]
    fn a_tip_stopped_by_a_face_under_the_plane_is_told_from_one_in_a_notch() {
        // A shelf (top z = 0) with a 20 mm block on it; beside the block's
        // face x = 10 a second block from x = 14 (a 4 mm notch) over y > 2.
        let mut m = block([-40.0, -40.0, -10.0], [40.0, 40.0, 0.0]);
        m.append(&block([-10.0, -10.0, 0.0], [10.0, 10.0, 20.0]));
        m.append(&block([14.0, 2.0, 0.0], [30.0, 30.0, 20.0]));
        // The file 3 mm off the face x = 10 (y = -9..-5) and in the notch
        // (y = 4..8).
        let tips = |z: f64| -> Vec<Point3> {
            let mut t: Vec<Point3> = (0..3)
                .map(|j| Point3::new(13.0, -9.0 + 2.0 * j as f64, z))
                .collect();
            t.extend((0..3).map(|j| Point3::new(12.0, 4.0 + 2.0 * j as f64, z)));
            t
        };
        let normals = vec![Vec3::x(); 6];
        // Plane at z = 2.5, the 6 mm band's end 3 mm under it: 0.5 mm into
        // the shelf. Stepping aside cannot clear a floor.
        let mut tcp = tips(-0.5);
        let c = clear_body(&m, &mut tcp, &normals, &Vec3::z(), 3.0, false, 3.0);
        for k in 0..3 {
            assert!(c.blocked[k], "tip {k}: {c:?}");
            let lift = c.floor_mm[k].expect("a floor");
            assert!((lift - 0.5).abs() < 0.05, "tip {k}: {lift}");
        }
        // In the notch the walls rise past the plane: not a floor.
        for k in 3..6 {
            assert!(c.blocked[k], "tip {k}: {c:?}");
            assert_eq!(c.floor_mm[k], None, "tip {k}");
        }
        // The plane at z = 5: the band's end 2 mm above the shelf, the face
        // x = 10 clear; the notch still blocked, and by no floor.
        let mut tcp = tips(2.0);
        let c = clear_body(&m, &mut tcp, &normals, &Vec3::z(), 3.0, false, 3.0);
        assert!((0..3).all(|k| !c.blocked[k]), "{c:?}");
        assert!(
            (3..6).all(|k| c.blocked[k] && c.floor_mm[k].is_none()),
            "{c:?}"
        );
        // The tips at height `z` raised over the floor and cleared.
        let over_floor = |z: f64| {
            let (mut tcp, mut raw) = (tips(z), tips(z));
            let (c, lift) = clear_body_over_floor(
                &m,
                &mut tcp,
                &mut raw,
                &normals,
                &Vec3::z(),
                3.0,
                false,
                3.0,
            );
            (tcp, raw, c, lift)
        };
        // Over the floor the whole path rises just past the shelf (its
        // unsmoothed tips with it), and the face x = 10 is followed.
        let (tcp, raw, c, lift) = over_floor(-0.5);
        assert!((lift - 0.54).abs() < 0.05, "{lift}");
        assert!(
            (0..3).all(|k| !c.blocked[k] && (tcp[k].z - (lift - 0.5)).abs() < 1e-9),
            "{c:?}"
        );
        assert!((raw[0].z - (lift - 0.5)).abs() < 1e-9);
        assert!((3..6).all(|k| c.blocked[k]), "{c:?}");
        // Never past the band's end reaching the plane: a shelf 0.2 mm
        // under a plane 3 mm above the tips takes 2.84 mm, one 0.01 mm
        // under it the whole 3 mm.
        let (_, _, _, lift) = over_floor(-2.8);
        assert!((lift - 2.84).abs() < 0.05, "{lift}");
        let (_, _, _, lift) = over_floor(-2.99);
        assert_eq!(lift, 3.0);
        // The judge's rule is the same: the rise the stuck tips need.
        let t = tips(-0.5);
        let pts = sample_for_tool(&m, &t, &Vec3::z(), 3.0, (-0.5, 20.0), PLAN_SAMPLING);
        let over = radial_overlap(&pts, &t, &Vec3::z(), 3.0);
        let raise = floor_lift(&pts, &t[..3], &over[..3], &Vec3::z(), 3.0, 3.0);
        assert!((raise - 0.54).abs() < 0.05, "{raise}");
        assert_eq!(
            floor_lift(&pts, &t[3..], &over[3..], &Vec3::z(), 3.0, 3.0),
            0.0
        );
    }
}
