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

use crate::planner::algorithms::views::ViewFit;
use crate::planner::algorithms::{mesh_sampling, wall};
use crate::planner::geometry::cloud::PointCloud;
use crate::planner::geometry::math::{Plane, Point3, Vec3};
use crate::planner::geometry::mesh::TriMesh;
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
/// CAD samples this close in height off the plane read alike, mm (the
/// samples lie a tenth of a millimetre apart).
const HEIGHT_STEP_MM: f64 = 0.1;

/// The CAD's wall at the plane beside `c` (outward normal `n`): its
/// tangent line's offset along `n`, read at the samples of `at_plane`
/// (`tree` indexes them) nearest the plane's height (a round or a draft
/// beside the plane reads farther out a little above or below it), the
/// nearest of those within `across`; None where the CAD has no wall facing
/// `n` there.
fn cad_at_plane(
    tree: &KdTree,
    at_plane: &[(Point3, Vec3)],
    c: &Point3,
    n: &Vec3,
    axis: &Vec3,
    across: f64,
) -> Option<f64> {
    let t = axis.cross(n);
    let height = |h: f64| (h.abs() / HEIGHT_STEP_MM).floor();
    tree.radius(c, across + CAD_ALONG_MM)
        .into_iter()
        .filter_map(|nb| {
            let (p, m) = at_plane[nb.index];
            let v = p - c;
            // The sample's normal laid in the plane: a round at the plane
            // faces up and out, its tangent line in the plane still the
            // wall's (a face parallel to the plane has none).
            let m = in_plane(&m, axis)?;
            let cos = m.dot(n);
            let ok = cos > wall::FACING_COS
                && v.dot(axis).abs() <= PLANE_BAND_MM
                && v.dot(&t).abs() <= CAD_ALONG_MM;
            ok.then(|| (height(v.dot(axis)), v.dot(&m) / cos))
        })
        .filter(|(_, o)| o.abs() <= across)
        .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.abs().total_cmp(&b.1.abs())))
        .map(|x| x.1)
}

/// The CAD's wall beside `c` bends between the plane and the windows the
/// wall is read in (`wall::INNER_MM..wall::OUTER_MM` off it): the line
/// through its facing samples (`faces`, `tree` indexing them) in either
/// window, carried to the plane ([`wall::line_at_plane`]: a wall of any
/// lean, a mould's draft, is straight), passes more than [`BEND_MM`] off
/// its wall at the plane (`cad`) along `n`. A straight-wall reading of the
/// scan there would read the bend.
fn bends(
    tree: &KdTree,
    faces: &[(Point3, Vec3)],
    c: &Point3,
    n: &Vec3,
    axis: &Vec3,
    cad: f64,
    across: f64,
) -> bool {
    let t = axis.cross(n);
    let (inner, outer) = (wall::INNER_MM, wall::OUTER_MM);
    let reach = (outer * outer + wall::ALONG_MM * wall::ALONG_MM + across * across).sqrt();
    let (mut up, mut down) = (Vec::new(), Vec::new());
    for nb in tree.radius(c, reach) {
        let (p, m) = faces[nb.index];
        let Some(m) = in_plane(&m, axis) else {
            continue;
        };
        let v = p - c;
        let (h, along, cos) = (v.dot(axis), v.dot(&t), m.dot(n));
        if cos <= wall::FACING_COS || along.abs() > wall::ALONG_MM {
            continue;
        }
        let off = v.dot(n);
        if off.abs() > across {
            continue;
        }
        if (inner..=outer).contains(&h) {
            up.push((h, off));
        } else if (-outer..=-inner).contains(&h) {
            down.push((-h, off));
        }
    }
    [up, down]
        .iter_mut()
        .any(|w| wall::line_at_plane(w).is_some_and(|o| (o - cad).abs() > BEND_MM))
}

/// `m` laid in the plane across `axis` and made unit; None for a normal
/// within [`FLAT_COS`] of the axis (a face parallel to the plane).
fn in_plane(m: &Vec3, axis: &Vec3) -> Option<Vec3> {
    if m.dot(axis).abs() > FLAT_COS {
        return None;
    }
    (m - axis * m.dot(axis)).try_normalize(1e-9)
}

/// A normal this close to the axis (cosine, about 18°) is a face's
/// parallel to the plane, not a wall's.
const FLAT_COS: f64 = 0.95;

/// A CAD wall this far off its line at the plane in a reading window
/// bends there, mm.
const BEND_MM: f64 = 0.1;

/// Where the scan's own wall points may stand in for a reading through
/// the CAD beside each of `side`: where the CAD has no wall facing its
/// normal at the plane, or has one that runs straight through the
/// reading windows ([`bends`]).
fn straight(
    faces: &[(Point3, Vec3)],
    at_plane: &[(Point3, Vec3)],
    side: &[Point3],
    normal: &[Vec3],
    axis: &Vec3,
    across: f64,
) -> Vec<bool> {
    if at_plane.is_empty() {
        return vec![true; side.len()];
    }
    let plane_tree = KdTree::new(&at_plane.iter().map(|s| s.0).collect::<Vec<_>>());
    let face_tree = KdTree::new(&faces.iter().map(|s| s.0).collect::<Vec<_>>());
    side.par_iter()
        .zip(normal)
        .map(
            |(c, n)| match cad_at_plane(&plane_tree, at_plane, c, n, axis, across) {
                None => true,
                Some(cad) => !bends(&face_tree, faces, c, n, axis, cad, across),
            },
        )
        .collect()
}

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
            let cad = cad_at_plane(&cad_tree, at_plane, c, n, axis, across)?;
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

/// The scan's points not labelled burr (`burr`: sorted indices into
/// `scan`) at full resolution, each view placed where `view_fit` put it,
/// and clear of the flash's root (at least [`wall::INNER_MM`] off `plane`:
/// the fringe the labelling leaves lies in the plane, beside the wall):
/// prepared voxels are a millimetre apart, too coarse to say where a wall
/// lies near a corner.
pub fn wall_scan(
    scan: &PointCloud,
    burr: &[usize],
    view_fit: Option<&ViewFit>,
    plane: &Plane,
) -> Vec<Point3> {
    let mut burr = burr.iter().copied().peekable();
    let place = |k: usize, q: &Point3| match (view_fit, &scan.views) {
        (Some(f), Some(v)) => f.correction(v[k]) * q,
        _ => *q,
    };
    scan.points
        .iter()
        .enumerate()
        .filter(|(k, _)| {
            while burr.peek().is_some_and(|b| b < k) {
                burr.next();
            }
            burr.peek() != Some(k)
        })
        .map(|(k, q)| place(k, q))
        .filter(|q| plane.signed_distance(q).abs() >= wall::INNER_MM)
        .collect()
}

/// The scanned wall's offset from `side` (points on the plane, outward
/// in-plane normals `normal`) read through the CAD `mesh`
/// ([`wall_offsets`]): the scan's points `near` the path at full
/// resolution beside the CAD's own corners, bends, rounds and draft, the
/// CAD sampled round the path. `max_mm`: the largest offset wanted (the
/// CAD's wall is looked for within 1.5 mm more). Beside each, whether the
/// scan's own wall may stand in where this reads none ([`straight`]).
pub fn read_through(
    mesh: &TriMesh,
    near: &[Point3],
    side: &[Point3],
    normal: &[Vec3],
    a: &Vec3,
    max_mm: f64,
) -> (Vec<Option<f64>>, Vec<bool>) {
    let across = max_mm + 1.5;
    let h: Vec<f64> = side.iter().map(|q| a.dot(&q.coords)).collect();
    let lo = h.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = h.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let (reach, band) = (across + wall::ALONG_MM, wall::OUTER_MM + ASSIGN_MM);
    let s = SPACING_MM;
    let faces =
        mesh_sampling::sample_near_path_normals(mesh, side, a, reach, (lo - band, hi + band), s);
    let faces = thin(faces, s / 2.0);
    let pb = PLANE_BAND_MM;
    let at_plane =
        mesh_sampling::sample_near_path_normals(mesh, side, a, reach, (lo - pb, hi + pb), s / 4.0);
    let at_plane = thin(at_plane, s / 8.0);
    let assigned = beside(&faces, near);
    let read = wall_offsets(&at_plane, &assigned, side, normal, a, across);
    let straight = straight(&faces, &at_plane, side, normal, a, across);
    (read, straight)
}

/// The scan's wall points near `side` within `reach` ([`mesh_sampling::near_path`]).
pub fn near(points: &[Point3], side: &[Point3], a: &Vec3, reach: f64) -> Vec<Point3> {
    let keep = mesh_sampling::near_path(points, side, a, reach);
    points
        .iter()
        .zip(keep)
        .filter_map(|(p, k)| k.then_some(*p))
        .collect()
}

/// What the scanned wall is read from: the CAD it is read through, the
/// full-resolution scan clear of the flash ([`wall_scan`]), and the
/// non-burr prepared points with their normals (the scan's own wall, where
/// the CAD has none beside it).
pub struct WallSources<'a> {
    pub cad: &'a TriMesh,
    pub scan: &'a [Point3],
    pub points: &'a [Point3],
    pub normals: &'a [Vec3],
}

impl WallSources<'_> {
    /// The scanned wall's offset from each of `side` (outward in-plane
    /// normals `normal`, axis `a`): read through the CAD where it has the
    /// wall beside the scan ([`read_through`]), else on the scan's own
    /// wall points, their tangent lines ([`wall::offsets`]), where the
    /// CAD's wall does not bend between the plane and the windows (a
    /// straight-wall reading there reads the bend: a round under a face
    /// at the plane, 0.3-0.5 mm out).
    pub fn offsets(
        &self,
        side: &[Point3],
        normal: &[Vec3],
        a: &Vec3,
        max_mm: f64,
    ) -> Vec<Option<f64>> {
        let reach = max_mm + 1.5 + wall::ALONG_MM;
        let near = near(self.scan, side, a, reach);
        let (pts, nrm) = wall::wall_points(self.points, self.normals, a);
        let own = wall::offsets(&pts, &nrm, side, normal, a, max_mm);
        let (cad, straight) = read_through(self.cad, &near, side, normal, a, max_mm);
        (cad.into_iter().zip(own).zip(straight))
            .map(|((c, o), s)| c.or(o.filter(|_| s)))
            .collect()
    }

    /// The path stage's reading: the scan's own wall points where the
    /// CAD's wall runs straight through the windows (the reading the
    /// contour's refinement was built on, never pressing the file into
    /// the wall), and through the CAD where it bends ([`read_through`]:
    /// a round or a step beside the plane, where a straight-wall reading
    /// reads the wall below the round as the wall at the plane).
    pub fn refinement_offsets(
        &self,
        side: &[Point3],
        normal: &[Vec3],
        a: &Vec3,
        max_mm: f64,
    ) -> Vec<Option<f64>> {
        let (pts, nrm) = wall::wall_points(self.points, self.normals, a);
        let own = wall::offsets(&pts, &nrm, side, normal, a, max_mm);
        if self.scan.is_empty() {
            return own;
        }
        let reach = max_mm + 1.5 + wall::ALONG_MM;
        let near = near(self.scan, side, a, reach);
        let (cad, straight) = read_through(self.cad, &near, side, normal, a, max_mm);
        (cad.into_iter().zip(own).zip(straight))
            .map(|((c, o), s)| if s { o } else { c })
            .collect()
    }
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

    /// A wall straight through the plane lets the scan's own wall points
    /// stand in; one that rounds into a face 0.15 mm over the plane (a
    /// 0.8 mm round: at the plane its cut lies 0.35 mm in from the wall
    /// below) does not, and its wall at the plane is read on the round, not
    /// where the round meets the wall.
    #[test]
    fn a_round_at_the_plane_is_no_straight_wall() {
        let r = 0.8;
        let top = 0.15;
        // (x, z, normal) of a plate's edge: the wall x = 10 up to the
        // round, the round (centre x = 10 - r, z = top - r) up to the top.
        let rounded = |z: f64| -> (f64, Vec3) {
            let zc = top - r;
            if z <= zc {
                (10.0, Vec3::x())
            } else {
                let s = ((z - zc) / r).min(1.0);
                let c = (1.0 - s * s).sqrt();
                (10.0 - r + r * c, Vec3::new(c, 0.0, s))
            }
        };
        let mut faces = Vec::new();
        let mut at_plane = Vec::new();
        for i in 0..=100 {
            let y = i as f64 * 0.2;
            for j in 0..=340 {
                let z = -6.5 + j as f64 * 0.02;
                if z > top {
                    break;
                }
                let (x, n) = rounded(z);
                faces.push((Point3::new(x, y, z), n));
                if z.abs() <= PLANE_BAND_MM {
                    at_plane.push((Point3::new(x, y, z), n));
                }
            }
        }
        let (x0, _) = rounded(0.0);
        assert!((10.0 - x0 - 0.35).abs() < 0.05, "{x0}");
        let side: Vec<Point3> = (5..=15).map(|y| Point3::new(x0, y as f64, 0.0)).collect();
        let normals = vec![Vec3::x(); side.len()];
        let a = Vec3::z();
        let tree = KdTree::new(&at_plane.iter().map(|s| s.0).collect::<Vec<_>>());
        for c in &side {
            let cad = cad_at_plane(&tree, &at_plane, c, &Vec3::x(), &a, 2.0).expect("the round");
            assert!(cad.abs() < 0.05, "read on the round at the plane: {cad}");
        }
        assert!(straight(&faces, &at_plane, &side, &normals, &a, 2.0)
            .iter()
            .all(|s| !s));
        // The same plate's wall without the round: straight.
        let flat: Vec<(Point3, Vec3)> = (faces.iter())
            .map(|(p, _)| (Point3::new(10.0, p.y, p.z), Vec3::x()))
            .collect();
        let flat_plane: Vec<(Point3, Vec3)> = (flat.iter())
            .filter(|(p, _)| p.z.abs() <= PLANE_BAND_MM)
            .copied()
            .collect();
        let on_wall: Vec<Point3> = side.iter().map(|p| Point3::new(10.0, p.y, 0.0)).collect();
        assert!(straight(&flat, &flat_plane, &on_wall, &normals, &a, 2.0)
            .iter()
            .all(|s| *s));
    }
}
