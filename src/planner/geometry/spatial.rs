//! k-d tree over 3D points, returning indices into the point slice it was
//! built from and exact Euclidean distances in mm.
//!
//! Written here rather than wrapping kiddo (the starting design named it): with
//! kiddo 5's immutable tree, nearest-neighbour queries were ~70 % of an ICP
//! iteration (about 1 µs each on the peer benchmark's 73k-point target). This
//! tree keeps f32 coordinates relative to the points' centre, reordered so
//! each leaf (at most 8 points) is contiguous, and searches without
//! recursion; distances are recomputed in f64 from the original points.

use crate::planner::geometry::math::{Point3, Vec3};

const LEAF: usize = 8;

#[derive(Clone, Copy)]
struct Node {
    /// Split axis (0..3), or 3 for a leaf.
    axis: u8,
    split: f32,
    /// Inner node: index of the left child (right = left + 1).
    /// Leaf: start of its range in `order` / `coords`.
    a: u32,
    /// Leaf: end of its range.
    b: u32,
}

pub struct KdTree {
    nodes: Vec<Node>,
    /// Leaf-ordered coordinates relative to `origin`.
    coords: Vec<[f32; 3]>,
    /// Leaf order -> original index.
    order: Vec<u32>,
    points: Vec<Point3>,
    origin: Vec3,
}

/// A neighbour: index into the indexed points, and distance (mm).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Neighbour {
    pub index: usize,
    pub dist: f64,
}

/// A search radius `r` (mm) around a query at `offset` from the f32
/// coordinates' origin, widened by their rounding so that no point within
/// `r` is lost.
pub(crate) fn widened(offset: Vec3, r: f64) -> f64 {
    r + 1e-6 * (offset.norm() + r) + 1e-9
}

#[inline]
fn d2(a: &[f32; 3], b: &[f32; 3]) -> f32 {
    let (x, y, z) = (a[0] - b[0], a[1] - b[1], a[2] - b[2]);
    x * x + y * y + z * z
}

impl KdTree {
    pub fn new(points: &[Point3]) -> Self {
        let origin = crate::planner::geometry::math::Aabb::from_points(points)
            .map_or(Vec3::zeros(), |b| b.center().coords);
        let rel: Vec<[f32; 3]> = points
            .iter()
            .map(|p| {
                let d = p.coords - origin;
                [d.x as f32, d.y as f32, d.z as f32]
            })
            .collect();
        let mut order: Vec<u32> = (0..points.len() as u32).collect();
        // The tree's shape depends only on the point count (median splits):
        // lay out the nodes first, then choose the splits, subtrees in
        // parallel.
        let mut nodes: Vec<Node> = Vec::with_capacity(2 * points.len() / LEAF + 2);
        let mut ranges: Vec<(usize, usize)> = Vec::with_capacity(nodes.capacity());
        if !points.is_empty() {
            nodes.push(Node {
                axis: 3,
                split: 0.0,
                a: 0,
                b: 0,
            });
            ranges.push((0, points.len()));
            let mut stack = vec![0usize];
            while let Some(ni) = stack.pop() {
                let (s, e) = ranges[ni];
                if e - s <= LEAF {
                    nodes[ni] = Node {
                        axis: 3,
                        split: 0.0,
                        a: s as u32,
                        b: e as u32,
                    };
                    continue;
                }
                let mid = (s + e) / 2;
                let left = nodes.len();
                for r in [(s, mid), (mid, e)] {
                    nodes.push(Node {
                        axis: 3,
                        split: 0.0,
                        a: 0,
                        b: 0,
                    });
                    ranges.push(r);
                }
                nodes[ni] = Node {
                    axis: 0,
                    split: 0.0,
                    a: left as u32,
                    b: 0,
                };
                stack.push(left);
                stack.push(left + 1);
            }
            let mut splits = Vec::new();
            choose_splits(&nodes, 0, &mut order, &rel, &mut splits);
            for (ni, axis, split) in splits {
                nodes[ni].axis = axis;
                nodes[ni].split = split;
            }
        }
        let coords = order.iter().map(|&i| rel[i as usize]).collect();
        KdTree {
            nodes,
            coords,
            order,
            points: points.to_vec(),
            origin,
        }
    }

    pub fn len(&self) -> usize {
        self.points.len()
    }
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }
    fn q(&self, q: &Point3) -> [f32; 3] {
        let d = q.coords - self.origin;
        [d.x as f32, d.y as f32, d.z as f32]
    }
    fn exact(&self, q: &Point3, slot: usize) -> Neighbour {
        let index = self.order[slot] as usize;
        Neighbour {
            index,
            dist: (self.points[index] - q).norm(),
        }
    }

    /// Visits leaves nearest-first, pruning subtrees farther than
    /// `v.bound()` (squared, f32).
    #[inline]
    fn search<V: Visit>(&self, q: &[f32; 3], v: &mut V) {
        if self.nodes.is_empty() {
            return;
        }
        // Each entry: node, squared distance from q to the node's cell (a
        // lower bound, kept exact per axis as in nanoflann: the far child
        // replaces that axis's offset by the distance to the split plane).
        let mut stack: [(u32, f32, [f32; 3]); 64] = [(0, 0.0, [0.0; 3]); 64];
        let mut sp = 1usize;
        while sp > 0 {
            sp -= 1;
            let (ni, md, off) = stack[sp];
            if md > v.bound() {
                continue;
            }
            let mut n = self.nodes[ni as usize];
            while n.axis != 3 {
                let ax = n.axis as usize;
                let diff = q[ax] - n.split;
                let (near, far) = if diff < 0.0 {
                    (n.a, n.a + 1)
                } else {
                    (n.a + 1, n.a)
                };
                let far_md = md - off[ax] * off[ax] + diff * diff;
                if sp < stack.len() && far_md <= v.bound() {
                    let mut far_off = off;
                    far_off[ax] = diff.abs();
                    stack[sp] = (far, far_md, far_off);
                    sp += 1;
                }
                // The near child keeps the parent's bound.
                n = self.nodes[near as usize];
            }
            v.leaf(&self.coords, q, n.a as usize, n.b as usize);
        }
    }

    pub fn nearest(&self, q: &Point3) -> Option<Neighbour> {
        if self.nodes.is_empty() {
            return None;
        }
        let qq = self.q(q);
        let mut v = Nearest {
            d: f32::INFINITY,
            slot: 0,
        };
        self.search(&qq, &mut v);
        Some(self.exact(q, v.slot))
    }

    /// The nearest point no farther than `max_dist` (mm), if any. Much
    /// faster than [`KdTree::nearest`] for queries far from every point
    /// (the centre of a ring of points has many leaves at similar distance).
    pub fn nearest_within(&self, q: &Point3, max_dist: f64) -> Option<Neighbour> {
        self.nearest_capped(q, max_dist)
            .filter(|n| n.dist <= max_dist)
    }

    /// [`KdTree::nearest`] when the nearest is known to lie within `cap`
    /// (mm; say, a point found there before): the same point, found with the
    /// search bounded by `cap` from the start. `None` when nothing is within
    /// `cap` (up to f32 rounding; the result's exact distance may exceed
    /// `cap` by that rounding).
    pub fn nearest_capped(&self, q: &Point3, cap: f64) -> Option<Neighbour> {
        if self.nodes.is_empty() || cap.is_nan() || cap < 0.0 {
            return None;
        }
        let qq = self.q(q);
        let r = widened(q.coords - self.origin, cap);
        let mut v = Nearest {
            d: (r * r) as f32,
            slot: usize::MAX,
        };
        self.search(&qq, &mut v);
        (v.slot != usize::MAX).then(|| self.exact(q, v.slot))
    }

    /// The `k` nearest, closest first (fewer if the tree has fewer points).
    pub fn knn(&self, q: &Point3, k: usize) -> Vec<Neighbour> {
        let k = k.min(self.points.len());
        if k == 0 {
            return Vec::new();
        }
        let qq = self.q(q);
        let mut v = Knn {
            k,
            cap: f32::INFINITY,
            best: Vec::with_capacity(k + 1),
        };
        self.search(&qq, &mut v);
        let mut out: Vec<Neighbour> = v.best.into_iter().map(|(_, s)| self.exact(q, s)).collect();
        // f32 order is already right but for near-ties; settle them exactly.
        if out.windows(2).any(|w| w[0].dist > w[1].dist) {
            out.sort_by(|a, b| a.dist.total_cmp(&b.dist).then(a.index.cmp(&b.index)));
        }
        out
    }

    /// The `k` nearest as (squared f32 distance, slot) into `buf` (reused
    /// between calls: no allocation per query); [`KdTree::slot_point`] and
    /// [`KdTree::slot_index`] read a slot. For hot loops such as normals.
    pub fn knn_slots(&self, q: &Point3, k: usize, buf: &mut Vec<(f32, usize)>) {
        self.knn_slots_within(q, k, f32::INFINITY, buf);
    }

    /// [`KdTree::knn_slots`] given an upper bound on the squared distance
    /// of the k-th neighbour (from a nearby query: `r_k(q) <= r_k(p) +
    /// |p - q|`), which prunes from the first leaf on. A bound that is too
    /// small returns fewer than k; the caller then asks again without one.
    pub fn knn_slots_within(&self, q: &Point3, k: usize, bound: f32, buf: &mut Vec<(f32, usize)>) {
        buf.clear();
        let k = k.min(self.points.len());
        if k == 0 {
            return;
        }
        let qq = self.q(q);
        let mut v = Knn {
            k,
            cap: bound,
            best: std::mem::take(buf),
        };
        self.search(&qq, &mut v);
        *buf = v.best;
    }

    /// The point stored in a slot, relative to [`KdTree::origin`] (f32).
    pub fn slot_point(&self, slot: usize) -> [f32; 3] {
        self.coords[slot]
    }

    /// The original index of a slot.
    pub fn slot_index(&self, slot: usize) -> usize {
        self.order[slot] as usize
    }

    /// The centre the f32 coordinates are relative to.
    pub fn origin(&self) -> Vec3 {
        self.origin
    }

    /// All points within `radius` (inclusive), closest first.
    pub fn radius(&self, q: &Point3, radius: f64) -> Vec<Neighbour> {
        let mut out = Vec::new();
        self.radius_into(q, radius, &mut Vec::new(), &mut out);
        out
    }

    /// [`KdTree::radius`] into `out`, with `scratch` for the candidates:
    /// both reused between calls, so a loop of queries does not allocate.
    pub fn radius_into(
        &self,
        q: &Point3,
        radius: f64,
        scratch: &mut Vec<usize>,
        out: &mut Vec<Neighbour>,
    ) {
        out.clear();
        if self.nodes.is_empty() || radius.is_nan() || radius < 0.0 {
            return;
        }
        let qq = self.q(q);
        // Filtered exactly below.
        let r = widened(q.coords - self.origin, radius);
        scratch.clear();
        let mut v = Within {
            r2: (r * r) as f32,
            found: std::mem::take(scratch),
        };
        self.search(&qq, &mut v);
        out.extend(
            v.found
                .iter()
                .map(|&s| self.exact(q, s))
                .filter(|n| n.dist <= radius),
        );
        *scratch = v.found;
        // A total order (indices are distinct), so an unstable sort gives
        // the one result.
        out.sort_unstable_by(|a, b| a.dist.total_cmp(&b.dist).then(a.index.cmp(&b.index)));
    }
}

/// Splits of the inner nodes under `ni`, whose points are `order`: the widest axis of the points' box, at the
/// median. Subtrees of over 16k points are split in parallel.
fn choose_splits(
    nodes: &[Node],
    ni: usize,
    order: &mut [u32],
    rel: &[[f32; 3]],
    out: &mut Vec<(usize, u8, f32)>,
) {
    let n = nodes[ni];
    if n.axis == 3 {
        return;
    }
    let (mut lo, mut hi) = ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]);
    for &i in order.iter() {
        let c = rel[i as usize];
        for k in 0..3 {
            lo[k] = lo[k].min(c[k]);
            hi[k] = hi[k].max(c[k]);
        }
    }
    let axis = (0..3)
        .max_by(|&x, &y| (hi[x] - lo[x]).total_cmp(&(hi[y] - lo[y])))
        .unwrap_or(0);
    let half = order.len() / 2;
    order.select_nth_unstable_by(half, |&x, &y| {
        rel[x as usize][axis].total_cmp(&rel[y as usize][axis])
    });
    out.push((ni, axis as u8, rel[order[half] as usize][axis]));
    let (l, r) = order.split_at_mut(half);
    let left = n.a as usize;
    if l.len() + r.len() > 16_384 {
        let mut right_out = Vec::new();
        rayon::join(
            || choose_splits(nodes, left, l, rel, out),
            || choose_splits(nodes, left + 1, r, rel, &mut right_out),
        );
        out.extend(right_out);
    } else {
        choose_splits(nodes, left, l, rel, out);
        choose_splits(nodes, left + 1, r, rel, out);
    }
}

/// What a search collects from the leaves it visits.
trait Visit {
    /// Squared distance beyond which nothing is wanted.
    fn bound(&self) -> f32;
    fn leaf(&mut self, coords: &[[f32; 3]], q: &[f32; 3], start: usize, end: usize);
}

struct Nearest {
    d: f32,
    slot: usize,
}
impl Visit for Nearest {
    #[inline]
    fn bound(&self) -> f32 {
        self.d
    }
    #[inline]
    fn leaf(&mut self, coords: &[[f32; 3]], q: &[f32; 3], s: usize, e: usize) {
        for (k, c) in coords[s..e].iter().enumerate() {
            let d = d2(c, q);
            if d < self.d {
                self.d = d;
                self.slot = s + k;
            }
        }
    }
}

struct Knn {
    k: usize,
    /// Nothing farther than this (squared) is wanted.
    cap: f32,
    /// Ascending (squared distance, slot), at most k long.
    best: Vec<(f32, usize)>,
}
impl Visit for Knn {
    #[inline]
    fn bound(&self) -> f32 {
        if self.best.len() < self.k {
            self.cap
        } else {
            self.best[self.k - 1].0
        }
    }
    #[inline]
    fn leaf(&mut self, coords: &[[f32; 3]], q: &[f32; 3], s: usize, e: usize) {
        let mut ds = [f32::INFINITY; LEAF];
        for (d, c) in ds.iter_mut().zip(&coords[s..e]) {
            *d = d2(c, q);
        }
        for (k, &d) in ds[..e - s].iter().enumerate() {
            let len = self.best.len();
            if len < self.k {
                if d > self.cap {
                    continue;
                }
                self.best.push((d, s + k));
            } else if d >= self.best[len - 1].0 {
                continue;
            }
            // Insertion from the back (k is small), shifting the worse ones
            // up one (the last drops out when full); ties keep arrival order.
            let b = &mut self.best[..];
            let mut i = b.len() - 1;
            while i > 0 && b[i - 1].0 > d {
                b[i] = b[i - 1];
                i -= 1;
            }
            b[i] = (d, s + k);
        }
    }
}

struct Within {
    r2: f32,
    found: Vec<usize>,
}
impl Visit for Within {
    #[inline]
    fn bound(&self) -> f32 {
        self.r2
    }
    #[inline]
    fn leaf(&mut self, coords: &[[f32; 3]], q: &[f32; 3], s: usize, e: usize) {
        for (k, c) in coords[s..e].iter().enumerate() {
            if d2(c, q) <= self.r2 {
                self.found.push(s + k);
            }
        }
    }
}

/// A cloud's sampling, measured on an even subsample of at most 4000
/// points: how far apart its points are and how far they scatter off the
/// surface, mm.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Sampling {
    /// The spacing of a square grid of the same density: the median
    /// distance to the 8th nearest neighbour times sqrt(pi/8) (a scan's
    /// lines, dense along and sparse across, count by area, not by their
    /// nearest neighbour).
    pub spacing_mm: f64,
    /// The median RMS distance of 16 neighbours from their own best-fit
    /// plane (the scatter of a flat patch; edges and curvature add to it).
    pub noise_mm: f64,
}

/// The sampling of `points` (`None` under 17 points).
pub fn sampling(points: &[Point3]) -> Option<Sampling> {
    const K: usize = 17;
    if points.len() < K {
        return None;
    }
    let tree = KdTree::new(points);
    let stride = points.len().div_ceil(4000).max(1);
    let mut d8 = Vec::new();
    let mut noise = Vec::new();
    for p in points.iter().step_by(stride) {
        let nb = tree.knn(p, K);
        if nb.len() < K {
            continue;
        }
        d8.push(nb[8].dist);
        let q: Vec<Point3> = nb.iter().map(|n| points[n.index]).collect();
        let (_, cov) = crate::planner::geometry::math::centroid_and_covariance(&q);
        let ev = cov.symmetric_eigenvalues();
        noise.push(ev.min().max(0.0).sqrt());
    }
    let median = |v: &mut Vec<f64>| {
        let mid = v.len() / 2;
        let (_, m, _) = v.select_nth_unstable_by(mid, |a, b| a.total_cmp(b));
        *m
    };
    if d8.is_empty() {
        return None;
    }
    Some(Sampling {
        spacing_mm: median(&mut d8) * (std::f64::consts::PI / 8.0).sqrt(),
        noise_mm: median(&mut noise),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planner::core::rng::Rng;

    fn brute(points: &[Point3], q: &Point3) -> Vec<(usize, f64)> {
        let mut v: Vec<(usize, f64)> = points
            .iter()
            .enumerate()
            .map(|(i, p)| (i, (p - q).norm()))
            .collect();
        v.sort_by(|a, b| a.1.total_cmp(&b.1));
        v
    }

    #[test]
    fn matches_brute_force() {
        let mut r = Rng::new(11);
        // Clustered data with exact duplicates, as voxel grids and scans give.
        let mut pts: Vec<Point3> = (0..3000)
            .map(|_| {
                Point3::new(
                    r.range(-50.0, 50.0),
                    r.range(-20.0, 20.0),
                    r.range(0.0, 5.0),
                )
            })
            .collect();
        for i in 0..200 {
            pts.push(pts[i]);
        }
        let tree = KdTree::new(&pts);
        for _ in 0..200 {
            let q = Point3::new(
                r.range(-60.0, 60.0),
                r.range(-25.0, 25.0),
                r.range(-1.0, 6.0),
            );
            let b = brute(&pts, &q);
            let n = tree.nearest(&q).unwrap();
            assert!((n.dist - b[0].1).abs() < 1e-9);
            for lim in [0.5, 2.0] {
                match tree.nearest_within(&q, lim) {
                    Some(w) => assert!((w.dist - b[0].1).abs() < 1e-9 && w.dist <= lim),
                    None => assert!(b[0].1 > lim),
                }
            }
            // Capped by the distance to some point (as ICP caps by the last
            // correspondence): the very point the unbounded search finds.
            let other = &pts[r.below(pts.len())];
            let c = tree.nearest_capped(&q, (other - q).norm()).unwrap();
            assert_eq!(c.index, n.index);
            let c = tree.nearest_capped(&q, n.dist).unwrap();
            assert_eq!(c.index, n.index);
            let k = tree.knn(&q, 10);
            assert_eq!(k.len(), 10);
            for (a, e) in k.iter().zip(&b) {
                assert!((a.dist - e.1).abs() < 1e-9);
            }
            let rad = tree.radius(&q, 4.0);
            let expect = b.iter().filter(|e| e.1 <= 4.0).count();
            assert_eq!(rad.len(), expect);
            assert!(rad.windows(2).all(|w| w[0].dist <= w[1].dist));
        }
    }

    #[test]
    fn bounded_knn_from_a_neighbouring_query_is_exact() {
        let mut r = Rng::new(5);
        let pts: Vec<Point3> = (0..4000)
            .map(|_| {
                Point3::new(
                    r.range(-30.0, 30.0),
                    r.range(-30.0, 30.0),
                    r.range(0.0, 0.5),
                )
            })
            .collect();
        let tree = KdTree::new(&pts);
        let (mut a, mut b) = (Vec::new(), Vec::new());
        let mut prev: Option<(Point3, f32)> = None;
        let mut bounded = 0;
        for p in &pts {
            tree.knn_slots(p, 20, &mut a);
            let bound = prev.map_or(f32::INFINITY, |(pp, r2)| {
                let x = (r2.sqrt() + (p - pp).norm() as f32) * 1.0001 + 1e-6;
                x * x
            });
            tree.knn_slots_within(p, 20, bound, &mut b);
            assert_eq!(b.len(), 20, "the bound from a neighbour always holds 20");
            bounded += usize::from(bound.is_finite());
            let da: Vec<f32> = a.iter().map(|x| x.0).collect();
            let db: Vec<f32> = b.iter().map(|x| x.0).collect();
            assert_eq!(da, db);
            prev = Some((*p, a[19].0));
        }
        assert_eq!(bounded, pts.len() - 1);
        // A bound that is too tight returns fewer, never wrong ones.
        tree.knn_slots_within(&pts[0], 20, 1e-6, &mut b);
        assert!(b.len() < 20 && b.iter().all(|x| x.0 <= 1e-6));
    }

    #[test]
    fn large_trees_built_in_parallel_match_brute_force() {
        let mut r = Rng::new(12);
        let pts: Vec<Point3> = (0..50_000)
            .map(|_| {
                Point3::new(
                    r.range(-100.0, 100.0),
                    r.range(-60.0, 60.0),
                    r.range(0.0, 30.0),
                )
            })
            .collect();
        let tree = KdTree::new(&pts);
        for _ in 0..100 {
            let q = Point3::new(
                r.range(-110.0, 110.0),
                r.range(-70.0, 70.0),
                r.range(-5.0, 35.0),
            );
            let b = brute(&pts, &q);
            let k = tree.knn(&q, 20);
            for (a, e) in k.iter().zip(&b) {
                assert!((a.dist - e.1).abs() < 1e-9);
            }
        }
    }

    #[test]
    fn empty_tree_answers_nothing() {
        let t = KdTree::new(&[]);
        assert!(t.nearest(&Point3::origin()).is_none());
        assert!(t.knn(&Point3::origin(), 3).is_empty());
        assert!(t.radius(&Point3::origin(), 1.0).is_empty());
    }
}
