//! The contact contour refined on the scanned wall. The adapted CAD's
//! section is the model's guess of where the real wall meets the parting
//! plane; the flash hides the wall right there, but the scan shows it just
//! above and below. Each contact point is moved along its in-plane normal
//! to the wall seen beside it: the median offset of the wall points
//! (non-burr scan points whose normal lies across the tool axis) in a
//! window above the flash and one below, averaged where both have points,
//! then median-filtered along the contour and bounded.

use crate::planner::geometry::math::{Point3, Vec3};
use crate::planner::geometry::spatial::KdTree;
use serde::Serialize;

/// Wall points are taken this far from the plane along the axis, mm: from
/// the inner height (clear of the flash's root) to the outer one.
pub const INNER_MM: f64 = 1.5;
pub const OUTER_MM: f64 = 6.0;
/// ... within this of the contact point along the contour, mm.
pub const ALONG_MM: f64 = 2.0;
/// A window needs this many points to give a median.
const MIN_POINTS: usize = 5;
/// A point is on a wall when its normal is within this of perpendicular
/// to the axis (|n·a| below it).
pub const WALL_COS: f64 = 0.3;
/// ... and its normal within about 37° of the contact's outward normal.
pub const FACING_COS: f64 = 0.8;
/// Neighbours searched per contact point.
const K: usize = 300;
/// The offsets are median-filtered over this many targets each side.
const FILTER_HALF: usize = 5;

/// What the refinement did.
#[derive(Debug, Clone, Copy, Default, Serialize, PartialEq)]
pub struct WallRefinement {
    /// Contact points with the wall seen beside them, of all.
    pub measured: usize,
    pub of: usize,
    /// Points moved out (the wall lies outside the adapted CAD there), and
    /// the median and largest move of those, mm.
    pub moved: usize,
    pub median_mm: f64,
    pub max_abs_mm: f64,
    /// Moves cut to the bound (the wall lies farther out than it).
    pub bounded: usize,
}

/// The wall points and their normals: of the scan points not labelled
/// burr, those whose normal lies across `axis`.
pub fn wall_points(points: &[Point3], normals: &[Vec3], axis: &Vec3) -> (Vec<Point3>, Vec<Vec3>) {
    points
        .iter()
        .zip(normals)
        .filter(|(_, n)| n.dot(axis).abs() < WALL_COS)
        .map(|(p, n)| (*p, *n))
        .unzip()
}

/// The wall's offset from each contact point along its outward normal,
/// where the wall is seen within `max_mm + 1.5` mm of it: only wall points
/// facing the way the contact's normal does count (the other wall of a
/// notch, the next wall round a corner do not).
pub fn offsets(
    wall: &[Point3],
    wall_normals: &[Vec3],
    contact: &[Point3],
    normal: &[Vec3],
    axis: &Vec3,
    max_mm: f64,
) -> Vec<Option<f64>> {
    if wall.is_empty() {
        return vec![None; contact.len()];
    }
    let tree = KdTree::new(wall);
    let across = max_mm + 1.5;
    contact
        .iter()
        .zip(normal)
        .map(
            |(c, n)| match windows(&tree, wall, wall_normals, c, n, axis, across, ALONG_MM) {
                (Some(a), Some(b)) => Some(0.5 * (a + b)),
                (a, b) => a.or(b),
            },
        )
        .collect()
}

/// The wall's median offset along `n` from `c` in the window above the
/// flash and the one below (`INNER_MM..OUTER_MM` from `c` along `axis`,
/// within `along_mm` of it along the wall and `across` across it; `None`
/// where a window has too few points): wall points (`tree` indexes `wall`)
/// facing the way `n` does.
#[allow(clippy::too_many_arguments)]
pub fn windows(
    tree: &KdTree,
    wall: &[Point3],
    wall_normals: &[Vec3],
    c: &Point3,
    n: &Vec3,
    axis: &Vec3,
    across: f64,
    along_mm: f64,
) -> (Option<f64>, Option<f64>) {
    let t = axis.cross(n);
    let (mut up, mut down) = (Vec::new(), Vec::new());
    for nb in tree.knn(c, K) {
        let v = wall[nb.index] - c;
        let (h, along) = (v.dot(axis), v.dot(&t));
        // The wall point's own normal laid in the plane: how far `c` must
        // move along `n` to reach the wall's tangent line there. Round a
        // convex corner or along a curved wall the offset along `n` alone
        // reads the wall in by the point's distance along it (a corner's
        // faces 2 mm either side: 0.5-0.8 mm).
        let m = wall_normals
            .get(nb.index)
            .and_then(|m| (m - axis * m.dot(axis)).try_normalize(1e-9))
            .unwrap_or(*n);
        let cos = m.dot(n);
        if cos < FACING_COS || along.abs() > along_mm {
            continue;
        }
        let off = v.dot(&m) / cos;
        if off.abs() > across {
            continue;
        }
        if (INNER_MM..=OUTER_MM).contains(&h) {
            up.push((h, off));
        } else if (-OUTER_MM..=-INNER_MM).contains(&h) {
            down.push((-h, off));
        }
    }
    (at_plane(&mut up), at_plane(&mut down))
}

/// A window's wall offset carried to the plane: `(height off the plane,
/// offset)` pairs split at their middle height, the median offset of each
/// half, and the line through them at height 0, where that line leans no
/// more than a drafted wall does (a mould's walls lean away from the
/// parting line, so a window's median alone reads them a few tenths of a
/// millimetre in); a wall that bends more than that (a fillet, a step)
/// gives the lower half's median. `None` with too few points.
fn at_plane(v: &mut [(f64, f64)]) -> Option<f64> {
    let ((h0, o0), (h1, o1)) = halves(v)?;
    if h1 - h0 < MIN_SPAN_MM {
        return Some(o0);
    }
    let slope = (o1 - o0) / (h1 - h0);
    Some(if slope.abs() <= MAX_DRAFT_DEG.to_radians().tan() {
        o0 - slope * h0
    } else {
        o0
    })
}

/// `v` split at its middle height, each half's median height and offset;
/// None with fewer than `MIN_POINTS` pairs.
fn halves(v: &mut [(f64, f64)]) -> Option<((f64, f64), (f64, f64))> {
    if v.len() < MIN_POINTS {
        return None;
    }
    v.sort_by(|a, b| a.0.total_cmp(&b.0));
    let (lo, hi) = v.split_at_mut(v.len() / 2);
    let med = |w: &mut [(f64, f64)]| {
        let mut h: Vec<f64> = w.iter().map(|x| x.0).collect();
        let mut o: Vec<f64> = w.iter().map(|x| x.1).collect();
        (median_any(&mut h), median_any(&mut o))
    };
    let ((h0, o0), (h1, o1)) = (med(lo), med(hi));
    Some(((h0, o0), (h1, o1)))
}

/// A window's `(height off the plane, offset)` pairs carried to the plane
/// along a straight wall of any lean: the line through its halves' medians
/// at height 0 ([`at_plane`] without its draft limit); None with too few
/// pairs, or where the halves' middles lie too close in height to give a
/// lean (then the lower half's median).
pub fn line_at_plane(v: &mut [(f64, f64)]) -> Option<f64> {
    let ((h0, o0), (h1, o1)) = halves(v)?;
    if h1 - h0 < MIN_SPAN_MM {
        return Some(o0);
    }
    Some(o0 - (o1 - o0) / (h1 - h0) * h0)
}

/// The steepest wall lean carried to the plane, degrees, and the least
/// height between the halves' middles that measures a lean, mm.
const MAX_DRAFT_DEG: f64 = 10.0;
const MIN_SPAN_MM: f64 = 1.0;

/// The median of at least one value.
fn median_any(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn median(v: &mut [f64]) -> Option<f64> {
    if v.len() < MIN_POINTS {
        return None;
    }
    v.sort_by(f64::total_cmp);
    Some(v[v.len() / 2])
}

/// Each offset median-filtered over its neighbours along the contour
/// (`FILTER_HALF` each side, `closed` wrapping; `None` where the window
/// has too few offsets).
pub fn filtered(offsets: &[Option<f64>], closed: bool) -> Vec<Option<f64>> {
    let n = offsets.len();
    (0..n)
        .map(|k| {
            let mut win: Vec<f64> = (0..=2 * FILTER_HALF)
                .filter_map(|j| {
                    let i = k as isize + j as isize - FILTER_HALF as isize;
                    let i = if closed {
                        i.rem_euclid(n as isize) as usize
                    } else if (0..n as isize).contains(&i) {
                        i as usize
                    } else {
                        return None;
                    };
                    offsets[i]
                })
                .collect();
            median(&mut win)
        })
        .collect()
}

/// Moves each contact point out by its median-filtered offset (neighbours
/// along the contour, `closed` wrapping), bounded to `max_mm`; points
/// without an offset in their window stay. Only outward: where the scanned
/// wall lies inside the adapted CAD the tool would follow it into the
/// model, which the plan checks refuse, so the model stays the inner bound
/// and the scan only ever moves the tool away from the part.
pub fn refine(
    contact: &mut [Point3],
    normal: &[Vec3],
    offsets: &[Option<f64>],
    closed: bool,
    max_mm: f64,
) -> WallRefinement {
    let n = contact.len();
    let mut out = WallRefinement {
        of: n,
        measured: offsets.iter().filter(|o| o.is_some()).count(),
        ..Default::default()
    };
    let mut moves = Vec::new();
    for (k, d) in filtered(offsets, closed).into_iter().enumerate() {
        let Some(d) = d else {
            continue;
        };
        let m = d.clamp(0.0, max_mm);
        out.bounded += usize::from(d > max_mm);
        if m > 0.0 {
            contact[k] += normal[k] * m;
            moves.push(m);
        }
    }
    out.moved = moves.len();
    out.max_abs_mm = moves.iter().map(|m| m.abs()).fold(0.0, f64::max);
    out.median_mm = median(&mut moves).unwrap_or(0.0);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A vertical wall x = 10.2 around a contact line at x = 10 (normal
    /// +x, axis +z): every contact point moves 0.2 mm out; flash points at
    /// the plane and a wall-less stretch change nothing.
    #[test]
    fn contact_points_move_to_the_wall_beside_the_flash() {
        let axis = Vec3::z();
        let mut wall = Vec::new();
        for i in 0..60 {
            for j in -12..=12 {
                let z = j as f64 * 0.5;
                if z.abs() < 1.0 || i > 45 {
                    continue;
                }
                wall.push(Point3::new(10.2, i as f64 * 0.5, z));
            }
        }
        // Flash at the plane (would pull outward) is not in the windows.
        for i in 0..60 {
            wall.push(Point3::new(11.0, i as f64 * 0.5, 0.2));
        }
        let mut contact: Vec<Point3> = (0..30).map(|i| Point3::new(10.0, i as f64, 0.0)).collect();
        let normal = vec![Vec3::x(); 30];
        let wn = vec![Vec3::x(); wall.len()];
        let off = offsets(&wall, &wn, &contact, &normal, &axis, 0.5);
        assert!(
            off[..20]
                .iter()
                .all(|o| o.is_some_and(|d| (d - 0.2).abs() < 1e-9)),
            "{off:?}"
        );
        assert!(off[26..].iter().all(|o| o.is_none()), "{off:?}");
        let r = refine(&mut contact, &normal, &off, false, 0.5);
        assert!((contact[5].x - 10.2).abs() < 1e-9);
        assert!((contact[29].x - 10.0).abs() < 1e-9, "no wall there: stays");
        assert_eq!(r.bounded, 0);
        assert!((r.median_mm - 0.2).abs() < 1e-9);
        // Bounded.
        let mut c2: Vec<Point3> = (0..30).map(|i| Point3::new(10.0, i as f64, 0.0)).collect();
        let r = refine(&mut c2, &normal, &off, false, 0.1);
        assert!((c2[5].x - 10.1).abs() < 1e-9);
        assert!(r.bounded > 0);
    }

    /// A mould's wall drafted 5° away from the parting line both ways
    /// (x = 10 - tan 5° |z|), seen above the flash only: carried to the
    /// plane it is where the contact is (a window's median alone read it
    /// 0.33 mm in). A wall that bends more (a fillet 2 mm over the plane)
    /// reads the lower half's median.
    #[test]
    fn a_drafted_wall_is_carried_to_the_plane() {
        let axis = Vec3::z();
        let t = 5f64.to_radians().tan();
        let mut wall = Vec::new();
        for i in 0..40 {
            for j in 6..=24 {
                let z = j as f64 * 0.25;
                wall.push(Point3::new(10.0 - t * z, i as f64 * 0.5, z));
            }
        }
        let contact: Vec<Point3> = (5..15).map(|i| Point3::new(10.0, i as f64, 0.0)).collect();
        let normal = vec![Vec3::x(); contact.len()];
        let wn = vec![Vec3::x(); wall.len()];
        let off = offsets(&wall, &wn, &contact, &normal, &axis, 0.5);
        for o in &off {
            let o = o.unwrap();
            assert!(o.abs() < 0.02, "{o}");
        }
        // Bending: vertical to 3 mm, then 45° in.
        let bent: Vec<Point3> = wall
            .iter()
            .map(|p| Point3::new(10.0 - (p.z - 3.0).max(0.0), p.y, p.z))
            .collect();
        let off = offsets(&bent, &wn, &contact, &normal, &axis, 0.5);
        for o in &off {
            let o = o.unwrap();
            assert!(o.abs() < 0.02, "{o}");
        }
    }
}
