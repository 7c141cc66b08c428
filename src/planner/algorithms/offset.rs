//! The tool's offset of a contour in its plane (2-D): a file of radius `r`
//! rolling along the outside of the contact contour. Where the contour has a
//! notch or a concave corner tighter than the tool, the raw offset
//! (`c + r n` per point) crosses itself in a local loop; the tool cannot
//! follow it there without cutting the opposite wall. [`remove_loops`]
//! takes the loops out (the tool bridges the notch), and [`push_out`]
//! moves any remaining point that is closer than `r` to the contour back to
//! `r` (the outside of a convex corner after normal averaging, or after
//! smoothing). [`PlaneFrame`] maps the plane to (u, v) and back.

use crate::planner::geometry::math::{plane_basis, Plane, Point3, Vec3};

/// A 2-D point in the plane's (u, v) coordinates, mm.
pub type P2 = [f64; 2];

fn sub(a: P2, b: P2) -> P2 {
    [a[0] - b[0], a[1] - b[1]]
}

fn cross(a: P2, b: P2) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}

fn dot(a: P2, b: P2) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}

fn norm(a: P2) -> f64 {
    dot(a, a).sqrt()
}

/// Closest point of segment `a`-`b` to `p`.
pub fn closest_on_segment(p: P2, a: P2, b: P2) -> P2 {
    let ab = sub(b, a);
    let l2 = dot(ab, ab);
    let t = if l2 > 0.0 {
        (dot(sub(p, a), ab) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    [a[0] + ab[0] * t, a[1] + ab[1] * t]
}

/// The parameter `t` on `a`-`b` where it properly crosses `c`-`d` (both
/// open: touching at an end point is not a crossing).
fn crossing(a: P2, b: P2, c: P2, d: P2) -> Option<f64> {
    let r = sub(b, a);
    let s = sub(d, c);
    let den = cross(r, s);
    if den.abs() < 1e-15 {
        return None;
    }
    let ac = sub(c, a);
    let t = cross(ac, s) / den;
    let u = cross(ac, r) / den;
    let eps = 1e-12;
    (t > eps && t < 1.0 - eps && u > eps && u < 1.0 - eps).then_some(t)
}

/// Segments of a polyline binned in a uniform grid, for distance queries.
pub struct SegmentGrid {
    pts: Vec<P2>,
    closed: bool,
    cell: f64,
    min: P2,
    dims: [usize; 2],
    cells: Vec<Vec<u32>>,
}

impl SegmentGrid {
    /// `cell_mm`: about the query radius.
    pub fn new(pts: &[P2], closed: bool, cell_mm: f64) -> Self {
        let cell = cell_mm.max(1e-3);
        let mut min = [f64::INFINITY; 2];
        let mut max = [f64::NEG_INFINITY; 2];
        for p in pts {
            for k in 0..2 {
                min[k] = min[k].min(p[k]);
                max[k] = max[k].max(p[k]);
            }
        }
        if pts.is_empty() {
            min = [0.0; 2];
            max = [0.0; 2];
        }
        // At most 4M cells: a coarser grid for a huge contour.
        let mut cell = cell;
        while ((max[0] - min[0]) / cell + 1.0) * ((max[1] - min[1]) / cell + 1.0) > 4.0e6 {
            cell *= 2.0;
        }
        let dims = [
            ((max[0] - min[0]) / cell) as usize + 1,
            ((max[1] - min[1]) / cell) as usize + 1,
        ];
        let mut g = SegmentGrid {
            pts: pts.to_vec(),
            closed,
            cell,
            min,
            dims,
            cells: vec![Vec::new(); dims[0] * dims[1]],
        };
        for i in 0..g.segments() {
            let (a, b) = g.segment(i);
            let (lo, hi) = (
                g.cell_of([a[0].min(b[0]), a[1].min(b[1])]),
                g.cell_of([a[0].max(b[0]), a[1].max(b[1])]),
            );
            for y in lo[1]..=hi[1] {
                for x in lo[0]..=hi[0] {
                    g.cells[y * dims[0] + x].push(i as u32);
                }
            }
        }
        g
    }

    pub fn segments(&self) -> usize {
        let n = self.pts.len();
        if n < 2 {
            0
        } else if self.closed {
            n
        } else {
            n - 1
        }
    }

    /// Segment `i`: from point `i` to the next.
    pub fn segment(&self, i: usize) -> (P2, P2) {
        (self.pts[i], self.pts[(i + 1) % self.pts.len()])
    }

    fn cell_of(&self, p: P2) -> [usize; 2] {
        let c = |k: usize| {
            (((p[k] - self.min[k]) / self.cell).floor().max(0.0) as usize).min(self.dims[k] - 1)
        };
        [c(0), c(1)]
    }

    /// The nearest point of the polyline to `p` within `radius` (segment
    /// index, point, distance), skipping segments `skip` says to.
    pub fn nearest_within(
        &self,
        p: P2,
        radius: f64,
        skip: impl Fn(usize) -> bool,
    ) -> Option<(usize, P2, f64)> {
        let lo = self.cell_of([p[0] - radius, p[1] - radius]);
        let hi = self.cell_of([p[0] + radius, p[1] + radius]);
        let mut best: Option<(usize, P2, f64)> = None;
        for y in lo[1]..=hi[1] {
            for x in lo[0]..=hi[0] {
                for &i in &self.cells[y * self.dims[0] + x] {
                    let i = i as usize;
                    if skip(i) {
                        continue;
                    }
                    let (a, b) = self.segment(i);
                    let q = closest_on_segment(p, a, b);
                    let d = norm(sub(p, q));
                    if d <= radius && best.is_none_or(|bb| d < bb.2) {
                        best = Some((i, q, d));
                    }
                }
            }
        }
        best
    }
}

/// Signed area of a closed 2-D polygon (positive counter-clockwise).
pub fn area(pts: &[P2]) -> f64 {
    let n = pts.len();
    0.5 * (0..n).map(|i| cross(pts[i], pts[(i + 1) % n])).sum::<f64>()
}

/// The first proper self-crossing of the polyline through the points
/// `idx` index (segments between consecutive entries): the two segment
/// positions in `idx`, `i < j`.
fn first_crossing(pts: &[P2], idx: &[usize], closed: bool) -> Option<(usize, usize)> {
    let m = idx.len();
    let segs = if closed { m } else { m.saturating_sub(1) };
    if segs < 3 {
        return None;
    }
    let seg = |k: usize| (pts[idx[k]], pts[idx[(k + 1) % m]]);
    // Bin the segments; test each pair that shares a cell once.
    let sp: Vec<P2> = idx.iter().map(|&i| pts[i]).collect();
    let mean_len = (0..segs)
        .map(|k| {
            let (a, b) = seg(k);
            norm(sub(b, a))
        })
        .sum::<f64>()
        / segs as f64;
    let grid = SegmentGrid::new(&sp, closed, (4.0 * mean_len).max(1e-3));
    let mut found: Option<(usize, usize)> = None;
    for k in 0..segs {
        let (a, b) = seg(k);
        let (lo, hi) = (
            grid.cell_of([a[0].min(b[0]), a[1].min(b[1])]),
            grid.cell_of([a[0].max(b[0]), a[1].max(b[1])]),
        );
        for y in lo[1]..=hi[1] {
            for x in lo[0]..=hi[0] {
                for &l in &grid.cells[y * grid.dims[0] + x] {
                    let l = l as usize;
                    // Neighbouring segments share an end point.
                    let adjacent = l == k || l == (k + 1) % m || k == (l + 1) % m;
                    if l <= k || adjacent {
                        continue;
                    }
                    let (c, d) = seg(l);
                    if crossing(a, b, c, d).is_some()
                        && found.is_none_or(|(fi, fj)| (k, l) < (fi, fj))
                    {
                        found = Some((k, l));
                    }
                }
            }
        }
        if found.is_some_and(|(fi, _)| fi == k) {
            break;
        }
    }
    found
}

/// The entries of `v` whose `keep` is true, in order.
pub fn kept<T: Copy>(v: &[T], keep: &[bool]) -> Vec<T> {
    v.iter()
        .zip(keep)
        .filter(|(_, k)| **k)
        .map(|(x, _)| *x)
        .collect()
}

/// How many pairs of segments of the polyline properly cross.
pub fn crossings(pts: &[P2], closed: bool) -> usize {
    let m = pts.len();
    let segs = if closed { m } else { m.saturating_sub(1) };
    if segs < 3 {
        return 0;
    }
    let mean_len = (0..segs)
        .map(|k| norm(sub(pts[(k + 1) % m], pts[k])))
        .sum::<f64>()
        / segs as f64;
    let grid = SegmentGrid::new(pts, closed, (4.0 * mean_len).max(1e-3));
    let mut pairs = std::collections::BTreeSet::new();
    for cell in &grid.cells {
        for (x, &k) in cell.iter().enumerate() {
            for &l in &cell[x + 1..] {
                let (k, l) = (k.min(l) as usize, k.max(l) as usize);
                let adjacent = l == k + 1 || (closed && k == 0 && l == m - 1);
                if adjacent || pairs.contains(&(k, l)) {
                    continue;
                }
                let (a, b) = grid.segment(k);
                let (c, d) = grid.segment(l);
                if crossing(a, b, c, d).is_some() {
                    pairs.insert((k, l));
                }
            }
        }
    }
    pairs.len()
}

/// Which points of the raw offset polyline the tool can follow: the local
/// loops where it crosses itself are removed (their points `false`). For a
/// closed outward offset the piece of larger (counter-clockwise) area is
/// kept at each crossing; for an open one, the loop between the crossing
/// segments goes.
pub fn remove_loops(pts: &[P2], closed: bool) -> Vec<bool> {
    let mut idx: Vec<usize> = (0..pts.len()).collect();
    // Each pass removes at least one point; a bound keeps a pathological
    // input from looping long.
    for _ in 0..pts.len() {
        let Some((i, j)) = first_crossing(pts, &idx, closed) else {
            break;
        };
        // Segment i runs idx[i] -> idx[i+1], segment j idx[j] -> idx[j+1].
        // The loop between them: points idx[i+1..=j].
        let inner: Vec<usize> = idx[i + 1..=j].to_vec();
        let outer: Vec<usize> = idx[..=i].iter().chain(&idx[j + 1..]).copied().collect();
        let keep_inner = closed && {
            let a_in = area(&inner.iter().map(|&k| pts[k]).collect::<Vec<_>>());
            let a_out = area(&outer.iter().map(|&k| pts[k]).collect::<Vec<_>>());
            a_in > a_out
        };
        idx = if keep_inner { inner } else { outer };
    }
    let mut keep = vec![false; pts.len()];
    for k in idx {
        keep[k] = true;
    }
    keep
}

/// Moves every point closer than `r` to the contour `grid` out to `r`
/// along the direction from its nearest contour point. Returns how many
/// moved and the largest move.
pub fn push_out(pts: &mut [P2], grid: &SegmentGrid, r: f64) -> (usize, f64) {
    let (mut moved, mut largest) = (0, 0.0f64);
    for p in pts.iter_mut() {
        // A few rounds: moving off one wall can bring a point near another.
        for _ in 0..4 {
            let Some((_, q, d)) = grid.nearest_within(*p, r, |_| false) else {
                break;
            };
            if d >= r - 1e-9 || d < 1e-9 {
                break;
            }
            let dir = sub(*p, q);
            let k = r / d;
            let np = [q[0] + dir[0] * k, q[1] + dir[1] * k];
            largest = largest.max(norm(sub(np, *p)));
            *p = np;
            moved += 1;
        }
    }
    (moved, largest)
}

/// Distance from `p` to the polyline (`f64::INFINITY` beyond `radius`).
pub fn distance(grid: &SegmentGrid, p: P2, radius: f64) -> f64 {
    grid.nearest_within(p, radius, |_| false)
        .map_or(f64::INFINITY, |(_, _, d)| d)
}

/// Plane coordinates: (u, v) about the plane's origin, and back.
pub struct PlaneFrame {
    origin: Point3,
    u: Vec3,
    v: Vec3,
    n: Vec3,
}

impl PlaneFrame {
    pub fn new(plane: &Plane) -> Self {
        let n = plane.normal.into_inner();
        let (u, v) = plane_basis(&n);
        PlaneFrame {
            origin: plane.origin(),
            u,
            v,
            n,
        }
    }
    pub fn uv(&self, q: &Point3) -> P2 {
        let d = q - self.origin;
        [d.dot(&self.u), d.dot(&self.v)]
    }
    /// The point at plane coordinates `uv`, `h` along the normal.
    pub fn at(&self, uv: P2, h: f64) -> Point3 {
        self.origin + self.u * uv[0] + self.v * uv[1] + self.n * h
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 40 x 20 rectangle with a V notch of depth `depth` and mouth
    /// `mouth` in its top edge, counter-clockwise, at ~`step` spacing, and
    /// outward normals.
    fn notched(depth: f64, mouth: f64, step: f64) -> (Vec<P2>, Vec<P2>) {
        let corners: Vec<P2> = vec![
            [0.0, 0.0],
            [40.0, 0.0],
            [40.0, 20.0],
            [20.0 + mouth / 2.0, 20.0],
            [20.0, 20.0 - depth],
            [20.0 - mouth / 2.0, 20.0],
            [0.0, 20.0],
        ];
        let mut pts = Vec::new();
        let mut nrm = Vec::new();
        for k in 0..corners.len() {
            let (a, b) = (corners[k], corners[(k + 1) % corners.len()]);
            let d = sub(b, a);
            let l = norm(d);
            let n = [d[1] / l, -d[0] / l];
            let steps = (l / step).ceil() as usize;
            for s in 0..steps {
                let t = s as f64 / steps as f64;
                pts.push([a[0] + d[0] * t, a[1] + d[1] * t]);
                nrm.push(n);
            }
        }
        (pts, nrm)
    }

    fn raw_offset(c: &[P2], n: &[P2], r: f64) -> Vec<P2> {
        c.iter()
            .zip(n)
            .map(|(p, n)| [p[0] + r * n[0], p[1] + r * n[1]])
            .collect()
    }

    #[test]
    fn a_notch_narrower_than_the_tool_is_bridged() {
        let r = 3.0;
        let (c, n) = notched(8.0, 4.0, 0.25);
        let raw = raw_offset(&c, &n, r);
        let keep = remove_loops(&raw, true);
        let kept = kept(&raw, &keep);
        assert!(kept.len() < raw.len());
        // Nothing kept is inside the notch's walls by more than the
        // sampling allows, and the kept path no longer crosses itself.
        let grid = SegmentGrid::new(&c, true, r);
        let worst = kept
            .iter()
            .map(|p| distance(&grid, *p, 2.0 * r))
            .fold(f64::INFINITY, f64::min);
        assert!(worst > r - 0.3, "closest {worst}");
        let idx: Vec<usize> = (0..kept.len()).collect();
        assert!(first_crossing(&kept, &idx, true).is_none());
        assert_eq!(crossings(&kept, true), 0);
        assert!(crossings(&raw, true) > 0);
        // Every point kept in the notch region stays above its mouth
        // minus what the V lets a 3 mm disc reach (about 2.1 mm).
        for p in kept.iter().filter(|p| p[1] > 10.0) {
            if (p[0] - 20.0).abs() < 2.0 {
                assert!(p[1] > 20.0 - 2.0, "{p:?}");
            }
        }
    }

    #[test]
    fn a_wide_notch_is_followed_and_push_out_restores_the_radius() {
        let r = 1.0;
        let (c, n) = notched(6.0, 12.0, 0.25);
        let raw = raw_offset(&c, &n, r);
        let keep = remove_loops(&raw, true);
        // Only the small swallowtails at the concave corners go.
        let gone = keep.iter().filter(|k| !**k).count();
        assert!(gone > 0 && gone < 40, "{gone}");
        // As the path stage does: the loops out, then every point back to
        // the radius (smoothing would have moved some in).
        let grid = SegmentGrid::new(&c, true, r);
        let mut kept = kept(&raw, &keep);
        for p in kept.iter_mut().step_by(7) {
            p[1] -= 0.3;
        }
        let (moved, _) = push_out(&mut kept, &grid, r);
        assert!(moved > 0);
        for p in &kept {
            assert!(distance(&grid, *p, 2.0 * r) > r - 1e-6, "{p:?}");
        }
    }

    #[test]
    fn a_convex_polygon_keeps_every_point() {
        let (c, n) = notched(0.0, 0.0, 0.5);
        let raw = raw_offset(&c, &n, 2.0);
        assert!(remove_loops(&raw, true).iter().all(|k| *k));
    }
}
