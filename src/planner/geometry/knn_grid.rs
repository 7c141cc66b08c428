//! Exact k nearest neighbours of every point of a cloud, from a uniform
//! grid: the all-points k-NN that normals, covariances and outlier removal
//! need, without a tree.
//!
//! Points are sorted by cell (x fastest), so a row of cells along x is one
//! contiguous slice. A query searches the cube of half-width `R` around
//! itself, row by row, keeping what lies within `R`; when that holds at
//! least k points the k nearest are among them (every point within `R` is in
//! the cube), otherwise `R` doubles and it searches again. `R` starts from
//! the previous query's k-th distance plus the step between them (the k-th
//! distance is 1-Lipschitz), so a search rarely repeats. Cells are about the
//! typical k-th distance (sampled), so a cube spans two or three cells a
//! side. Coordinates are f32 relative to the
//! points' box centre, as in [`crate::planner::geometry::spatial::KdTree`], so the
//! squared distances (and their order) are the tree's.

use crate::planner::geometry::math::{Aabb, Point3, Vec3};
use crate::planner::geometry::spatial::widened;
use rayon::prelude::*;

pub struct KnnGrid {
    origin: Vec3,
    /// Grid corner, relative to `origin`.
    lo: [f32; 3],
    cell: f32,
    inv: f32,
    dims: [usize; 3],
    /// Slot range of each cell: `start[c]..start[c + 1]`.
    start: Vec<u32>,
    /// Slot-ordered coordinates relative to `origin`.
    coords: Vec<[f32; 3]>,
    /// Slot -> original index.
    order: Vec<u32>,
}

#[inline]
fn d2(a: &[f32; 3], b: &[f32; 3]) -> f32 {
    let (x, y, z) = (a[0] - b[0], a[1] - b[1], a[2] - b[2]);
    x * x + y * y + z * z
}

/// A stable counting sort of `keys` (each below `buckets`): the start of
/// each bucket's run (`buckets + 1` entries) and the indices in key order,
/// in input order within a bucket.
pub(crate) fn counting_sort(keys: &[u32], buckets: usize) -> (Vec<u32>, Vec<u32>) {
    let mut start = vec![0u32; buckets + 1];
    for &k in keys {
        start[k as usize + 1] += 1;
    }
    for c in 0..buckets {
        start[c + 1] += start[c];
    }
    let mut next = start.clone();
    let mut order = vec![0u32; keys.len()];
    for (i, &k) in keys.iter().enumerate() {
        let s = &mut next[k as usize];
        order[*s as usize] = i as u32;
        *s += 1;
    }
    (start, order)
}

/// The most cells a grid may have, for `n` points.
fn max_cells(n: usize) -> usize {
    16 * n + 4096
}

impl KnnGrid {
    /// A grid sized for `k`-NN queries on `points` (k >= 1). `None` when
    /// there are no points or a coordinate is not finite (NaN, infinite, or
    /// the cloud spans more than f32's range, about 1e38 mm).
    pub fn new(points: &[Point3], k: usize) -> Option<Self> {
        let b = Aabb::from_points(points)?;
        // (min/max skip NaN, so check every point.)
        if !points
            .par_iter()
            .all(|p| p.coords.iter().all(|c| c.is_finite()))
        {
            return None;
        }
        let origin = b.center().coords;
        let rel: Vec<[f32; 3]> = points
            .par_iter()
            .with_min_len(8192)
            .map(|p| {
                let d = p.coords - origin;
                [d.x as f32, d.y as f32, d.z as f32]
            })
            .collect();
        let ext = b.max - b.min;
        let (ext, n) = ([ext.x as f32, ext.y as f32, ext.z as f32], points.len());
        let big = ext[0].max(ext[1]).max(ext[2]);
        if !big.is_finite() {
            // Beyond f32's range (about 1e38 mm): no grid.
            return None;
        }
        // First guess: the spacing of points filling the box's volume (at
        // least the spacing of a surface's), then the sampled k-th distance.
        let vol = ext.iter().map(|e| e.max(big * 1e-3)).product::<f32>();
        let guess = (vol / n as f32).cbrt().max(big * 1e-4);
        let mut g = Self::with_cell(origin, &b, &rel, guess);
        let rk = g.typical_kth(k);
        if rk > 0.0 && rk.is_finite() {
            let want = rk;
            if !(0.6..=1.6).contains(&(want / g.cell)) {
                g = Self::with_cell(origin, &b, &rel, want);
            }
        }
        Some(g)
    }

    fn with_cell(origin: Vec3, b: &Aabb, rel: &[[f32; 3]], cell: f32) -> Self {
        let lo = {
            let d = b.min.coords - origin;
            [d.x as f32, d.y as f32, d.z as f32]
        };
        let ext = b.max - b.min;
        let ext = [ext.x as f32, ext.y as f32, ext.z as f32];
        // At most 10^4 cells along the longest side before the cap on the
        // count (so their product cannot overflow).
        let big = ext[0].max(ext[1]).max(ext[2]);
        let mut cell = if cell > 0.0 && cell.is_finite() {
            cell.max(big * 1e-4)
        } else {
            1.0
        };
        let dims_for = |c: f32| ext.map(|e| ((e / c).floor() as usize + 1).max(1));
        let mut dims = dims_for(cell);
        while dims.iter().product::<usize>() > max_cells(rel.len()) {
            let over = dims.iter().product::<usize>() as f32 / max_cells(rel.len()) as f32;
            cell *= over.cbrt().max(1.01);
            dims = dims_for(cell);
        }
        let inv = 1.0 / cell;
        let ncells = dims[0] * dims[1] * dims[2];
        let key = |c: &[f32; 3]| {
            let i = |a: usize| (((c[a] - lo[a]) * inv) as usize).min(dims[a] - 1);
            (i(2) * dims[1] + i(1)) * dims[0] + i(0)
        };
        let keys: Vec<u32> = rel
            .par_iter()
            .with_min_len(8192)
            .map(|c| key(c) as u32)
            .collect();
        let (start, order) = counting_sort(&keys, ncells);
        let coords = order.iter().map(|&i| rel[i as usize]).collect();
        KnnGrid {
            origin,
            lo,
            cell,
            inv,
            dims,
            start,
            coords,
            order,
        }
    }

    /// The median k-th neighbour distance of a sample of the points.
    fn typical_kth(&self, k: usize) -> f32 {
        let n = self.coords.len();
        let k = k.clamp(1, n);
        let samples = 64.min(n);
        let mut buf = Vec::with_capacity(k + 1);
        let mut r: Vec<f32> = (0..samples)
            .map(|j| {
                let slot = j * n / samples;
                self.search(&self.coords[slot], k, self.cell, &mut buf);
                buf.last().map_or(0.0, |x| x.0.sqrt())
            })
            .collect();
        r.sort_unstable_by(f32::total_cmp);
        r[r.len() / 2]
    }

    pub fn len(&self) -> usize {
        self.coords.len()
    }
    pub fn is_empty(&self) -> bool {
        self.coords.is_empty()
    }
    /// The centre the f32 coordinates are relative to (the points' box
    /// centre, as the k-d tree's).
    pub fn origin(&self) -> Vec3 {
        self.origin
    }
    /// The point stored in a slot, relative to [`KnnGrid::origin`].
    pub fn slot_point(&self, slot: usize) -> [f32; 3] {
        self.coords[slot]
    }
    /// The cell edge (mm).
    pub fn cell(&self) -> f32 {
        self.cell
    }
    /// The original index of a slot.
    pub fn slot_index(&self, slot: usize) -> usize {
        self.order[slot] as usize
    }

    fn cell_of(&self, v: f32, a: usize) -> usize {
        // Saturating casts: below the grid is cell 0.
        (((v - self.lo[a]) * self.inv) as usize).min(self.dims[a] - 1)
    }

    /// The first and last cell along each axis of the cube of half-width
    /// `r` around `q` (widened a little so that f32 rounding cannot drop a
    /// cell).
    fn cube(&self, q: &[f32; 3], r: f32) -> ([usize; 3], [usize; 3]) {
        let w = r * 1.0001 + self.cell * 1e-4;
        let lo = [0, 1, 2].map(|a| self.cell_of(q[a] - w, a));
        let hi = [0, 1, 2].map(|a| self.cell_of(q[a] + w, a));
        (lo, hi)
    }

    /// The slot range of each row of cells (along x) of a cube.
    fn rows(
        &self,
        lo: [usize; 3],
        hi: [usize; 3],
    ) -> impl Iterator<Item = std::ops::Range<usize>> + '_ {
        let [nx, ny, _] = self.dims;
        (lo[2]..=hi[2]).flat_map(move |iz| {
            (lo[1]..=hi[1]).map(move |iy| {
                let row = (iz * ny + iy) * nx;
                self.start[row + lo[0]] as usize..self.start[row + hi[0] + 1] as usize
            })
        })
    }

    /// The `k` nearest of `q` (relative coordinates) as ascending (squared
    /// distance, slot), ties by slot, searching from half-width `r`.
    fn search(&self, q: &[f32; 3], k: usize, r: f32, best: &mut Vec<(f32, u32)>) {
        let mut keys = Vec::new();
        self.search_keys(q, k, &[r], &mut keys, best);
    }

    /// [`KnnGrid::search`] trying the radii `tries` in turn (then doubling
    /// the last), `keys` the scratch buffer.
    fn search_keys(
        &self,
        q: &[f32; 3],
        k: usize,
        tries: &[f32],
        keys: &mut Vec<u64>,
        best: &mut Vec<(f32, u32)>,
    ) {
        let k = k.min(self.coords.len());
        best.clear();
        if k == 0 {
            return;
        }
        let [nx, ny, nz] = self.dims;
        let mut r = tries
            .first()
            .copied()
            .unwrap_or(self.cell)
            .max(self.cell * 1e-3);
        let mut t = 0;
        loop {
            let r2 = r * r;
            // Widened a little so that f32 rounding cannot drop a cell.
            let (lo, hi) = self.cube(q, r);
            let whole = lo == [0; 3] && hi == [nx - 1, ny - 1, nz - 1];
            // Every slot of the cube lies between its first and last row.
            let first = self.start[(lo[2] * ny + lo[1]) * nx + lo[0]] as usize;
            let last = self.start[(hi[2] * ny + hi[1]) * nx + hi[0] + 1] as usize;
            if keys.len() < last - first {
                keys.resize(last - first, 0);
            }
            let mut m = 0;
            for rows in self.rows(lo, hi) {
                let a = rows.start;
                for (j, c) in self.coords[rows].iter().enumerate() {
                    let d = d2(c, q);
                    // Non-negative f32 order as their bits: one u64 sorts
                    // by distance, then slot.
                    keys[m] = (u64::from(d.to_bits()) << 32) | (a + j) as u64;
                    m += usize::from(d <= r2);
                }
            }
            // (An infinite radius takes every point: finite coordinates
            // make that at least k, but never loop on it.)
            if m >= k || r2 == f32::INFINITY {
                let k = k.min(m);
                let found = &mut keys[..m];
                if m > k && k > 0 {
                    found.select_nth_unstable(k - 1);
                }
                let found = &mut found[..k];
                found.sort_unstable();
                best.extend(
                    found
                        .iter()
                        .map(|&x| (f32::from_bits((x >> 32) as u32), x as u32)),
                );
                return;
            }
            // With every cell searched only the radius limits: lift it.
            t += 1;
            r = if whole {
                f32::INFINITY
            } else {
                tries.get(t).copied().unwrap_or(r * 2.0).max(r)
            };
        }
    }

    /// The original index of the nearest point to `q` no farther than `cap`
    /// (mm), as [`crate::planner::geometry::spatial::KdTree::nearest_capped`] finds
    /// it: the same f32 squared distances and bound, so the same point (but
    /// for exact f32 ties). `None` when nothing is within `cap`.
    pub fn nearest_capped(&self, q: &Point3, cap: f64) -> Option<usize> {
        if cap.is_nan() || cap < 0.0 {
            return None;
        }
        let d = q.coords - self.origin;
        let qq = [d.x as f32, d.y as f32, d.z as f32];
        let r = widened(d, cap);
        let mut best = (r * r) as f32;
        let mut slot = usize::MAX;
        let (lo, hi) = self.cube(&qq, r as f32);
        for rows in self.rows(lo, hi) {
            let a = rows.start;
            for (j, c) in self.coords[rows].iter().enumerate() {
                let dd = d2(c, &qq);
                if dd < best {
                    best = dd;
                    slot = a + j;
                }
            }
        }
        (slot != usize::MAX).then(|| self.order[slot] as usize)
    }

    /// For every point its `k` nearest (itself included) as ascending
    /// (squared f32 distance, slot), handed to `f` with the point's original
    /// index; the results come back in point order. The queries run in slot
    /// order (neighbouring queries in turn), in parallel over runs of slots.
    pub fn map_knn<T, F>(&self, k: usize, f: F) -> Vec<T>
    where
        T: Send + Sync + Clone,
        F: Fn(usize, &[(f32, u32)]) -> T + Sync,
    {
        let kk = k.min(self.coords.len());
        let by_slot: Vec<T> = (0..self.coords.len())
            .into_par_iter()
            .with_min_len(1024)
            .map_init(
                || {
                    (
                        Vec::with_capacity(kk + 1),
                        Vec::new(),
                        None::<([f32; 3], f32)>,
                    )
                },
                |(buf, keys, prev), s| {
                    let q = &self.coords[s];
                    let fresh = self.cell * 2.0;
                    // The previous query's k-th distance plus the step bounds
                    // this one's; a little over the previous k-th distance
                    // is tried first, as it nearly always suffices.
                    let tries = match *prev {
                        Some((p, r2)) => {
                            let step = d2(&p, q).sqrt();
                            let rk = r2.sqrt();
                            if step <= 2.0 * rk + self.cell {
                                [rk * 1.08 + step * 0.25, (rk + step) * 1.0001 + 1e-6]
                            } else {
                                [rk.max(fresh); 2]
                            }
                        }
                        None => [fresh; 2],
                    };
                    self.search_keys(q, kk, &tries, keys, buf);
                    *prev = buf.last().map(|&(d, _)| (*q, d));
                    f(self.order[s] as usize, buf)
                },
            )
            .collect();
        let mut slot_of = vec![0u32; self.order.len()];
        for (slot, &i) in (0u32..).zip(&self.order) {
            slot_of[i as usize] = slot;
        }
        slot_of
            .par_iter()
            .map(|&s| by_slot[s as usize].clone())
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planner::core::rng::Rng;

    fn check(pts: &[Point3], k: usize) {
        let g = KnnGrid::new(pts, k).unwrap();
        let kk = k.min(pts.len());
        let got = g.map_knn(k, |i, nb| (i, nb.to_vec()));
        assert_eq!(got.len(), pts.len());
        for (at, (i, nb)) in got.into_iter().enumerate() {
            // Back in point order, each point once.
            assert_eq!(at, i);
            assert_eq!(nb.len(), kk);
            let q = pts[i];
            let mut all: Vec<f64> = pts.iter().map(|p| (p - q).norm()).collect();
            all.sort_by(f64::total_cmp);
            for (j, &(d, s)) in nb.iter().enumerate() {
                let exact = (pts[g.slot_index(s as usize)] - q).norm();
                assert!((exact - (d as f64).sqrt()).abs() < 1e-3);
                assert!((exact - all[j]).abs() < 1e-3, "{j}: {exact} vs {}", all[j]);
            }
            assert!(nb.windows(2).all(|w| w[0].0 <= w[1].0));
        }
    }

    /// `n` uniform points in x, y within ±half, z in [0, half_z).
    fn box_points(r: &mut Rng, n: usize, [hx, hy, hz]: [f64; 3]) -> Vec<Point3> {
        (0..n)
            .map(|_| Point3::new(r.range(-hx, hx), r.range(-hy, hy), r.range(0.0, hz)))
            .collect()
    }

    #[test]
    fn matches_brute_force_on_surfaces_volumes_and_clusters() {
        let mut r = Rng::new(3);
        // A thin slab (as a scanned surface), with duplicates.
        let mut slab = box_points(&mut r, 3000, [50.0, 20.0, 0.3]);
        for i in 0..100 {
            slab.push(slab[i]);
        }
        check(&slab, 20);
        // A filled box.
        let vol = box_points(&mut r, 2000, [10.0, 10.0, 10.0]);
        check(&vol, 8);
        // Two far clusters, one smaller than k, and a lone outlier.
        let mut cl: Vec<Point3> = (0..500)
            .map(|_| Point3::new(r.range(0.0, 1.0), r.range(0.0, 1.0), 0.0))
            .collect();
        cl.extend((0..7).map(|_| Point3::new(r.range(900.0, 901.0), 0.0, 0.0)));
        cl.push(Point3::new(0.0, 0.0, 5000.0));
        check(&cl, 10);
        // Fewer points than k; all coincident; collinear.
        check(&slab[..5], 20);
        check(&vec![Point3::new(1.0, 2.0, 3.0); 30], 5);
        let line: Vec<Point3> = (0..200)
            .map(|i| Point3::new(i as f64 * 0.1, 0.0, 0.0))
            .collect();
        check(&line, 6);
        // Nearly coincident points in a wide cloud: the cells stay few.
        let mut tiny: Vec<Point3> = (0..300)
            .map(|i| Point3::new(1e-9 * i as f64, 0.0, 0.0))
            .collect();
        tiny.push(Point3::new(1e4, 1e4, 1e4));
        check(&tiny, 20);
    }

    #[test]
    fn capped_nearest_is_the_trees() {
        use crate::planner::geometry::spatial::KdTree;
        let mut r = Rng::new(8);
        let pts = box_points(&mut r, 5000, [40.0, 25.0, 1.0]);
        let g = KnnGrid::new(&pts, 16).unwrap();
        let tree = KdTree::new(&pts);
        let mut found = 0;
        for _ in 0..3000 {
            // Inside, beside and far outside the cloud; caps from 0 to
            // beyond the cloud.
            let q = Point3::new(
                r.range(-60.0, 60.0),
                r.range(-40.0, 40.0),
                r.range(-10.0, 10.0),
            );
            let cap = [0.0, 0.3, 1.0, 3.0, 500.0][r.below(5)];
            let a = g.nearest_capped(&q, cap);
            let b = tree.nearest_capped(&q, cap).map(|n| n.index);
            assert_eq!(a, b, "query {q:?} cap {cap}");
            found += usize::from(a.is_some());
        }
        assert!(found > 500, "{found}");
        assert!(g.nearest_capped(&pts[0], f64::NAN).is_none());
        assert_eq!(g.nearest_capped(&pts[9], 0.0), Some(9));
    }

    #[test]
    fn empty_or_non_finite_clouds_give_no_grid() {
        assert!(KnnGrid::new(&[], 5).is_none());
        assert!(KnnGrid::new(&[Point3::new(f64::NAN, 0.0, 0.0)], 5).is_none());
        let mut pts = vec![Point3::new(1.0, 2.0, 3.0); 10];
        pts[4].y = f64::NAN;
        assert!(KnnGrid::new(&pts, 5).is_none());
        pts[4].y = 1e300;
        assert!(KnnGrid::new(&pts, 5).is_none());
    }
}
