//! The scanned wall read through the adapted CAD. A scan samples a wall at
//! its spacing, and the tool body reaches deepest into a convex corner,
//! exactly where the samples are fewest: a 135° corner of an octagon,
//! sampled 0.3 mm apart, reads 0.1-0.15 mm shallower than it is, and the
//! corner under a flash's root is not sampled at all. The CAD has the
//! corner, and the scan has where the wall lies: each CAD sample near the
//! path is moved out along its normal by the median offset of the scan
//! points beside it (those whose nearest CAD sample lies within
//! [`POOL_MM`]); within that of an edge, both faces' offsets move it (their
//! mitre), so the corner keeps its shape and takes the real one's place.
//! A sample with fewer than [`SUPPORT`] scan points beside it gives no
//! reading (the scan does not show its wall).

use crate::planner::algorithms::wall;
use crate::planner::geometry::math::{Point3, Vec3};
use crate::planner::geometry::spatial::KdTree;
use rayon::prelude::*;

/// The CAD is sampled this finely for the reading, mm: a flat wall is
/// under-read by at most `s² / (8 r)`, 0.027 mm for the 3 mm file.
pub const SPACING_MM: f64 = 0.8;
/// A scan point belongs to the CAD sample nearest it when that lies within
/// this, mm (farther, it is not this wall: a fringe of flash, another face).
pub const ASSIGN_MM: f64 = 1.0;
/// A sample's offset is the median over the scan points of the samples
/// within this of it, mm.
pub const POOL_MM: f64 = 2.0;
/// ... and needs this many of them.
pub const SUPPORT: usize = 5;

/// A scan point beside the CAD: the CAD sample nearest it (within
/// [`ASSIGN_MM`]), that sample's normal and the point's offset along it
/// (positive: the scanned wall lies farther out than the CAD).
#[derive(Debug, Clone, Copy)]
pub struct Beside {
    pub scan: Point3,
    pub at: Point3,
    pub normal: Vec3,
    pub offset: f64,
}

/// The scan points of `scan` beside the CAD samples (point, unit outward
/// normal; a zero normal for a degenerate triangle's samples).
pub fn beside(samples: &[(Point3, Vec3)], scan: &[Point3]) -> Vec<Beside> {
    if samples.is_empty() || scan.is_empty() {
        return Vec::new();
    }
    let pts: Vec<Point3> = samples.iter().map(|s| s.0).collect();
    let tree = KdTree::new(&pts);
    let (lo, hi) = bounds(&pts, ASSIGN_MM);
    scan.par_iter()
        .filter(|q| (0..3).all(|k| q[k] >= lo[k] && q[k] <= hi[k]))
        .filter_map(|q| {
            let nb = tree.nearest_within(q, ASSIGN_MM)?;
            let (p, n) = samples[nb.index];
            (n.norm_squared() > 0.5).then(|| Beside {
                scan: *q,
                at: p,
                normal: n,
                offset: (q - p).dot(&n),
            })
        })
        .collect()
}

/// The CAD samples moved to the scanned wall, those `wanted` and the scan
/// shows ([`SUPPORT`]); the others left out. `assigned`: [`beside`] of the
/// same samples.
pub fn shifted_samples(
    samples: &[(Point3, Vec3)],
    wanted: &[bool],
    assigned: &[Beside],
) -> Vec<Point3> {
    if assigned.is_empty() {
        return Vec::new();
    }
    // The pool of a sample: the scan points whose samples lie within
    // `POOL_MM` of it.
    let at: Vec<Point3> = assigned.iter().map(|a| a.at).collect();
    let pool_tree = KdTree::new(&at);
    samples
        .par_iter()
        .zip(wanted)
        .filter_map(|((p, n), &w)| {
            if !w || n.norm_squared() < 0.5 {
                return None;
            }
            // The pool split by facing: this sample's face, and the others
            // (a corner's other face within the pool).
            let (mut own, mut other, mut other_n) = (Vec::new(), Vec::new(), Vec3::zeros());
            for nb in pool_tree.radius(p, POOL_MM) {
                let Beside {
                    normal: m,
                    offset: o,
                    ..
                } = assigned[nb.index];
                if m.dot(n) > FACING {
                    own.push(o);
                } else if m.dot(n) > -0.5 {
                    other.push(o);
                    other_n += m;
                }
            }
            let o = median(&mut own)?;
            // The other face: one face (its normals agree: their mean is
            // nearly unit), distinct from this one.
            let one_face =
                other.len() >= SUPPORT && other_n.norm() >= ONE_FACE * other.len() as f64;
            let Some(m) = other_n
                .try_normalize(1e-9)
                .filter(|m| one_face && m.dot(n) <= FACING)
            else {
                return Some(p + n * o);
            };
            // Both faces moved (their mitre): d · n = o and d · m = o2, the
            // shortest such d (in the span of the two normals).
            let o2 = median(&mut other)?;
            let c = n.dot(&m);
            let det = 1.0 - c * c;
            let (alpha, beta) = ((o - c * o2) / det, (o2 - c * o) / det);
            Some(p + n * alpha + m * beta)
        })
        .collect()
}

/// Samples whose normals agree this well (cosine) are one face.
const FACING: f64 = 0.7;
/// The other face's normals are one face's when their mean is this long
/// (they spread by about 18° at most).
const ONE_FACE: f64 = 0.95;

/// The median of `v` ([`SUPPORT`] values at least).
fn median(v: &mut [f64]) -> Option<f64> {
    if v.len() < SUPPORT {
        return None;
    }
    let mid = v.len() / 2;
    let (_, m, _) = v.select_nth_unstable_by(mid, f64::total_cmp);
    Some(*m)
}

/// The CAD's wall at the plane is read from samples this close to it
/// along the axis, and this close to the point along the wall, mm.
pub const PLANE_BAND_MM: f64 = 0.5;
const CAD_ALONG_MM: f64 = 1.0;

/// The scanned wall's offset from each of `side` (points on the plane,
/// with outward in-plane normals `normal`) along its normal, read through
/// the CAD: where the CAD's wall meets the plane there (`at_plane`: CAD
/// samples within [`PLANE_BAND_MM`] of it, facing the way the point's
/// normal does, the nearest within `across`) plus the median offset of the
/// scan from the CAD ([`beside`]) in the windows above and below the flash
/// (`wall::INNER_MM..wall::OUTER_MM` off the plane, within
/// `wall::ALONG_MM` along the wall), averaged where both have
/// [`SUPPORT`] points. A wall that leans, bends or rounds a corner is the
/// CAD's; the scan says only how far the real one lies from it. `None`
/// where the CAD has no wall there or the scan shows none beside it.
pub fn wall_offsets(
    at_plane: &[(Point3, Vec3)],
    assigned: &[Beside],
    side: &[Point3],
    normal: &[Vec3],
    axis: &Vec3,
    across: f64,
) -> Vec<Option<f64>> {
    if at_plane.is_empty() || assigned.is_empty() {
        return vec![None; side.len()];
    }
    let cad_pts: Vec<Point3> = at_plane.iter().map(|s| s.0).collect();
    let cad_tree = KdTree::new(&cad_pts);
    let scan_pts: Vec<Point3> = assigned.iter().map(|b| b.scan).collect();
    let scan_tree = KdTree::new(&scan_pts);
    let (inner, outer, along_max) = (wall::INNER_MM, wall::OUTER_MM, wall::ALONG_MM);
    let reach = (outer * outer + along_max * along_max + across * across).sqrt();
    side.par_iter()
        .zip(normal)
        .map(|(c, n)| {
            let t = axis.cross(n);
            // The CAD's wall at the plane: its tangent line's offset.
            let cad = cad_tree
                .radius(c, across + CAD_ALONG_MM)
                .into_iter()
                .filter_map(|nb| {
                    let (p, m) = at_plane[nb.index];
                    let v = p - c;
                    let cos = m.dot(n);
                    let ok = cos > wall::FACING_COS
                        && v.dot(axis).abs() <= PLANE_BAND_MM
                        && v.dot(&t).abs() <= CAD_ALONG_MM;
                    ok.then(|| v.dot(&m) / cos)
                })
                .filter(|o| o.abs() <= across)
                .min_by(|a, b| a.abs().total_cmp(&b.abs()))?;
            let (mut up, mut down) = (Vec::new(), Vec::new());
            for nb in scan_tree.radius(c, reach) {
                let b = &assigned[nb.index];
                let v = b.scan - c;
                let (h, along) = (v.dot(axis), v.dot(&t));
                let near_wall = (b.at - c).dot(n).abs() <= across;
                if b.normal.dot(n) <= wall::FACING_COS || along.abs() > along_max || !near_wall {
                    continue;
                }
                if (inner..=outer).contains(&h) {
                    up.push(b.offset);
                } else if (-outer..=-inner).contains(&h) {
                    down.push(b.offset);
                }
            }
            let scan = match (median(&mut up), median(&mut down)) {
                (Some(a), Some(b)) => 0.5 * (a + b),
                (a, b) => a.or(b)?,
            };
            Some(cad + scan)
        })
        .collect()
}

/// `samples` thinned to one per cell of `cell` mm and facing (the octant
/// of its normal): a mesh of slivers fanned across its faces samples
/// every sliver's long edge, dozens of times as densely as the spacing.
pub fn thin(samples: Vec<(Point3, Vec3)>, cell: f64) -> Vec<(Point3, Vec3)> {
    let mut seen = std::collections::HashSet::with_capacity(samples.len() / 4);
    samples
        .into_iter()
        .filter(|(p, n)| {
            let k = |x: f64| (x / cell).floor() as i64;
            let oct = (n.x > 0.0) as u8 | ((n.y > 0.0) as u8) << 1 | ((n.z > 0.0) as u8) << 2;
            seen.insert((k(p.x), k(p.y), k(p.z), oct))
        })
        .collect()
}

/// The box round `pts`, grown by `grow`.
fn bounds(pts: &[Point3], grow: f64) -> ([f64; 3], [f64; 3]) {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for p in pts {
        for k in 0..3 {
            lo[k] = lo[k].min(p[k] - grow);
            hi[k] = hi[k].max(p[k] + grow);
        }
    }
    (lo, hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A square prism's corner, the CAD 0.3 mm inside the real part: the
    /// real faces scanned 0.3 mm apart, and no scan point at the corner
    /// itself. The shifted samples put the corner where the real one is.
    #[test]
    fn a_corner_the_scan_does_not_sample_is_read_through_the_cad() {
        let mut samples = Vec::new();
        // CAD faces x = 10 (normal +x) and y = 10 (normal +y), x, y <= 10.
        for i in 0..50 {
            for j in 0..20 {
                let (t, z) = (i as f64 * 0.2, j as f64 * 0.2);
                samples.push((Point3::new(10.0, 10.0 - t, z), Vec3::x()));
                samples.push((Point3::new(10.0 - t, 10.0, z), Vec3::y()));
            }
        }
        // The real part is 0.3 mm larger; its scan starts 0.45 mm from
        // the corner on either face.
        let mut scan = Vec::new();
        for i in 0..30 {
            for j in 0..13 {
                let (t, z) = (0.45 + i as f64 * 0.3, j as f64 * 0.3);
                scan.push(Point3::new(10.3, 10.3 - t, z));
                scan.push(Point3::new(10.3 - t, 10.3, z));
            }
        }
        let moved = shifted_samples(
            &samples,
            &vec![true; samples.len()],
            &beside(&samples, &scan),
        );
        // The corner's samples read the real corner, and every moved
        // sample lies on a real face.
        let corner = moved.iter().map(|p| p.x + p.y).fold(0.0f64, f64::max);
        assert!((corner - 20.6).abs() < 0.02, "{corner}");
        for p in &moved {
            let off = (p.x - 10.3).abs().min((p.y - 10.3).abs());
            assert!(off < 0.02 && p.x < 10.32 && p.y < 10.32, "{p}");
        }
        // The scan's own point nearest the corner is 0.45 mm from it.
        let nearest = scan
            .iter()
            .map(|q| (q - Point3::new(10.3, 10.3, 1.0)).xy().norm())
            .fold(f64::INFINITY, f64::min);
        assert!(nearest > 0.4);
        // Far from the scan (z over 4.6 mm), no reading.
        assert!(moved.iter().all(|p| p.z < 3.6 + POOL_MM + ASSIGN_MM));
    }

    /// A wall that bends into a chamfer 5 mm above the plane and a top
    /// face above that; the real part is the CAD grown 0.3 mm. The scan
    /// sees the wall sparsely (it is steep to the view) and the chamfer
    /// densely, as a view from above does. Read through the CAD the wall
    /// lies 0.3 mm out from side points on the CAD's wall, and 0 from side
    /// points on the real one.
    #[test]
    fn a_wall_that_bends_above_the_plane_reads_its_own_offset() {
        let s2 = std::f64::consts::FRAC_1_SQRT_2;
        let (wall_n, chamfer_n) = (Vec3::x(), Vec3::new(s2, 0.0, s2));
        // (x, z, normal) of the profile at `t` mm along it from z = -10.
        let profile = |t: f64| -> (f64, f64, Vec3) {
            if t <= 15.0 {
                (10.0, t - 10.0, wall_n)
            } else if t <= 15.0 + 3.0 * 2f64.sqrt() {
                let u = (t - 15.0) * s2;
                (10.0 - u, 5.0 + u, chamfer_n)
            } else {
                (7.0 - (t - 15.0 - 3.0 * 2f64.sqrt()), 8.0, Vec3::z())
            }
        };
        let mut at_plane = Vec::new();
        let mut samples = Vec::new();
        for i in 0..=200 {
            let y = i as f64 * 0.2;
            for j in 0..=125 {
                let (x, z, n) = profile(j as f64 * 0.2);
                samples.push((Point3::new(x, y, z), n));
            }
            for j in -10..=10 {
                at_plane.push((Point3::new(10.0, y, j as f64 * 0.05), wall_n));
            }
        }
        let mut scan = Vec::new();
        for i in 0..=80 {
            let y = i as f64 * 0.5;
            for j in 0..=60 {
                let t = j as f64 * 0.4;
                let (x, z, n) = profile(t);
                // The wall one row per millimetre, clear of the flash.
                let wall = n == wall_n;
                if wall && (z.abs() < 1.5 || j % 3 != 0) {
                    continue;
                }
                scan.push(Point3::new(x, y, z) + n * 0.3);
            }
        }
        let assigned = beside(&samples, &scan);
        let on_cad: Vec<Point3> = (10..=30)
            .map(|y| Point3::new(10.0, y as f64, 0.0))
            .collect();
        let normals = vec![Vec3::x(); on_cad.len()];
        for o in wall_offsets(&at_plane, &assigned, &on_cad, &normals, &Vec3::z(), 3.5) {
            let o = o.expect("the wall is seen");
            assert!((o - 0.3).abs() < 0.03, "{o}");
        }
        let on_real: Vec<Point3> = on_cad.iter().map(|p| p + Vec3::x() * 0.3).collect();
        for o in wall_offsets(&at_plane, &assigned, &on_real, &normals, &Vec3::z(), 3.5) {
            assert!(o.expect("seen").abs() < 0.03);
        }
        // The CAD moved to the scan: every moved sample within 0.05 mm of
        // the real part (the chamfer's mitres included), none far off.
        let moved = shifted_samples(&samples, &vec![true; samples.len()], &assigned);
        assert!(moved.len() > samples.len() / 2);
        for q in &moved {
            let (x, z) = (q.x, q.z);
            // Distance to the real profile (the CAD's grown by 0.3 mm).
            let d_wall = if z <= 5.0 + 0.3 * (s2 / (1.0 + s2)) {
                (x - 10.3).abs()
            } else {
                f64::INFINITY
            };
            let d_chamfer = ((x - 10.0) * s2 + (z - 5.0) * s2 - 0.3).abs();
            let d_top = (z - 8.3).abs();
            let d = d_wall.min(d_chamfer).min(d_top);
            assert!(d < 0.05, "{q}: {d}");
        }
    }

    /// A sample whose pool holds two other faces (50° either side of its
    /// own, leaning different ways), each scanned off by its own amount: it
    /// is moved by its own face alone. Their mixed normals' mean lies
    /// within 26° of its own, and a mitre with it moved such samples 2 mm.
    #[test]
    fn a_sample_beside_two_other_faces_is_not_thrown_off() {
        let own = Vec3::x();
        let fa = Vec3::new(0.64, 0.77, 0.0).normalize();
        let fb = Vec3::new(0.64, -0.5, 0.58).normalize();
        let (mut samples, mut assigned) = (Vec::new(), Vec::new());
        for i in 0..5 {
            for j in 0..5 {
                let p = Point3::new(10.0, i as f64 * 0.2, j as f64 * 0.2);
                for (k, (n, o)) in [(own, 0.3), (fa, -0.2), (fb, -0.2)].into_iter().enumerate() {
                    let at = p + Vec3::x() * (k as f64 * 1e-3);
                    samples.push((at, n));
                    assigned.push(Beside {
                        scan: at + n * o,
                        at,
                        normal: n,
                        offset: o,
                    });
                }
            }
        }
        let wanted: Vec<bool> = samples.iter().map(|s| s.1 == own).collect();
        let moved = shifted_samples(&samples, &wanted, &assigned);
        assert_eq!(moved.len(), 25);
        let own_at = samples.iter().filter(|s| s.1 == own).map(|s| s.0);
        for (q, p) in moved.iter().zip(own_at) {
            assert!((q - (p + own * 0.3)).norm() < 0.01, "{p} moved to {q}");
        }
    }
}
