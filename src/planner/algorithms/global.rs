//! Global registration: FPFH descriptors (Rusu et al. 2009) and RANSAC over
//! feature correspondences with a mutual filter, edge-length and distance
//! checks and an early exit once the best hypothesis is confident. Seeded, so
//! the same job gives the same pose.

use crate::planner::core::error::{Error, Result};
use crate::planner::core::progress::{Progress, Task};
use crate::planner::core::rng::Rng;
use crate::planner::geometry::math::{kabsch, Iso3, Point3, Vec3};
use crate::planner::geometry::spatial::KdTree;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

pub const FPFH_BINS: usize = 33;
pub type Fpfh = [f32; FPFH_BINS];

/// FPFH of every point (`tree` indexes `points`; unit `normals`) from the
/// neighbours within `radius_mm`, capped at `max_nn` nearest.
pub fn fpfh(
    points: &[Point3],
    normals: &[Vec3],
    tree: &KdTree,
    radius_mm: f64,
    max_nn: usize,
) -> Result<Vec<Fpfh>> {
    if points.len() != normals.len() || points.len() < 4 {
        return Err(Error::invalid(format!(
            "FPFH needs >= 4 points with normals, got {} points / {} normals",
            points.len(),
            normals.len()
        )));
    }
    if radius_mm.is_nan() || radius_mm <= 0.0 || max_nn < 3 {
        return Err(Error::invalid("FPFH radius must be > 0 mm and max_nn >= 3"));
    }
    let neigh: Vec<Vec<(u32, f32)>> = points
        .par_iter()
        .map_init(
            || (Vec::new(), Vec::new()),
            |(scratch, nn), p| {
                tree.radius_into(p, radius_mm, scratch, nn);
                nn.truncate(max_nn + 1);
                nn.iter()
                    .filter(|n| n.dist > 0.0)
                    .map(|n| (n.index as u32, n.dist as f32))
                    .collect()
            },
        )
        .collect();
    let spfh: Vec<Fpfh> = (0..points.len())
        .into_par_iter()
        .map(|i| {
            let mut h = [0f32; FPFH_BINS];
            let nb = &neigh[i];
            if nb.is_empty() {
                return h;
            }
            let inc = 100.0 / nb.len() as f32;
            for &(j, _) in nb {
                let (a, f, t) = pair_features(
                    &points[i],
                    &normals[i],
                    &points[j as usize],
                    &normals[j as usize],
                );
                let bin = |v: f64, lo: f64, hi: f64| {
                    (((v - lo) / (hi - lo) * 11.0).floor() as i64).clamp(0, 10) as usize
                };
                h[bin(a, -1.0, 1.0)] += inc;
                h[11 + bin(f, -1.0, 1.0)] += inc;
                h[22 + bin(t, -std::f64::consts::PI, std::f64::consts::PI)] += inc;
            }
            h
        })
        .collect();
    // Each non-empty SPFH sums to 100 per angle (its 11 bins), so the
    // per-angle normaliser is 100 * sum of the weights 1/d of the
    // neighbours that have one.
    Ok((0..points.len())
        .into_par_iter()
        .map(|i| {
            let mut f = [0f32; FPFH_BINS];
            let mut wsum = 0f32;
            for &(j, d) in &neigh[i] {
                if neigh[j as usize].is_empty() {
                    continue;
                }
                let w = 1.0 / d;
                wsum += w;
                for (fk, sk) in f.iter_mut().zip(&spfh[j as usize]) {
                    *fk += sk * w;
                }
            }
            let scale = if wsum > 0.0 { 1.0 / wsum } else { 0.0 };
            for (fk, sk) in f.iter_mut().zip(&spfh[i]) {
                *fk = *fk * scale + sk;
            }
            f
        })
        .collect())
}

/// The Darboux-frame angles (alpha, phi, theta) of a point pair.
fn pair_features(p1: &Point3, n1: &Vec3, p2: &Point3, n2: &Vec3) -> (f64, f64, f64) {
    let mut dp = p2 - p1;
    let d = dp.norm();
    if d == 0.0 {
        return (0.0, 0.0, 0.0);
    }
    dp /= d;
    // Source is the point whose normal makes the smaller angle with the line.
    let (ns, nt, dp) = if n1.dot(&dp).abs() >= n2.dot(&dp).abs() {
        (n1, n2, dp)
    } else {
        (n2, n1, -dp)
    };
    let u = *ns;
    let v = u.cross(&dp);
    let vn = v.norm();
    if vn < 1e-12 {
        return (0.0, u.dot(&dp), 0.0);
    }
    let v = v / vn;
    let w = u.cross(&v);
    let alpha = v.dot(nt);
    let phi = u.dot(&dp);
    let theta = w.dot(nt).atan2(u.dot(nt));
    (alpha, phi, theta)
}

/// RANSAC parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RansacParams {
    /// A correspondence is an inlier when closer than this after the
    /// hypothesis, mm.
    pub distance_mm: f64,
    /// Edge-length check: sampled edges must agree to this ratio.
    pub edge_ratio: f64,
    pub max_iterations: usize,
    /// Hypotheses drawn before the confidence exit may stop the search: on
    /// near-symmetric parts a wrong pose can look confident early.
    pub min_iterations: usize,
    /// Stop when this confident that a better hypothesis is not left.
    pub confidence: f64,
    /// Keep only mutual nearest neighbours in feature space (when at least
    /// 30 remain).
    pub mutual: bool,
    pub seed: u64,
}

impl Default for RansacParams {
    fn default() -> Self {
        RansacParams {
            distance_mm: 3.0,
            edge_ratio: 0.9,
            max_iterations: 100_000,
            min_iterations: 0,
            confidence: 0.999,
            mutual: true,
            seed: 0,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GlobalResult {
    #[serde(rename = "T_target_from_source")]
    pub t_target_from_source: Iso3,
    /// Feature correspondences used, and how many agree with the pose.
    pub correspondences: usize,
    pub inliers: usize,
    pub iterations: usize,
    /// Share of source points within `distance_mm` of the target at the pose.
    pub fitness: f64,
    /// The best distinct hypotheses, best first (the first is the pose),
    /// with their fitness: local registration may try several.
    pub candidates: Vec<(Iso3, f64)>,
}

/// Feature correspondences source -> target (nearest FPFH), mutual-filtered.
///
/// Exact nearest neighbours in the 33-D feature space by blocks of a matrix
/// product (`|a - b|^2 = |a|^2 + |b|^2 - 2 a.b`, f32 GEMM): a k-d tree gains
/// little in 33 dimensions, and one pass over the pairs gives both the
/// forward (row) and the reverse (column) nearest neighbour for the mutual
/// filter. (f32 rounding can only swap neighbours whose distances tie to
/// ~1e-6 relative.)
pub fn feature_correspondences(fs: &[Fpfh], ft: &[Fpfh], mutual: bool) -> Vec<(u32, u32)> {
    if fs.is_empty() || ft.is_empty() {
        return Vec::new();
    }
    let (fwd, back) = nearest_features(fs, ft);
    let all: Vec<(u32, u32)> = fwd
        .iter()
        .enumerate()
        .map(|(i, &j)| (i as u32, j))
        .collect();
    if !mutual {
        return all;
    }
    let mutual_set: Vec<(u32, u32)> = all
        .iter()
        .filter(|&&(i, j)| back[j as usize] == i)
        .copied()
        .collect();
    if mutual_set.len() >= 30 {
        mutual_set
    } else {
        all
    }
}

/// For every source feature its nearest target, and for every target its
/// nearest source (ties: the lower index).
fn nearest_features(fs: &[Fpfh], ft: &[Fpfh]) -> (Vec<u32>, Vec<u32>) {
    use nalgebra::DMatrix;
    const ROWS: usize = 256;
    const COLS: usize = 2048;
    let norm = |f: &Fpfh| f.iter().map(|x| x * x).sum::<f32>();
    // Augmented so the product is the squared distance itself:
    // [s, |s|^2, 1] . [-2t, 1, |t|^2].
    const D: usize = FPFH_BINS + 2;
    let tm = DMatrix::<f32>::from_fn(D, ft.len(), |r, c| match r {
        r if r < FPFH_BINS => -2.0 * ft[c][r],
        r if r == FPFH_BINS => 1.0,
        _ => norm(&ft[c]),
    });
    type Block = (Vec<u32>, Vec<(f32, u32)>);
    let blocks: Vec<Block> = fs
        .par_chunks(ROWS)
        .enumerate()
        .map(|(b, chunk)| {
            let sm = DMatrix::<f32>::from_fn(chunk.len(), D, |r, c| match c {
                c if c < FPFH_BINS => chunk[r][c],
                c if c == FPFH_BINS => norm(&chunk[r]),
                _ => 1.0,
            });
            let nr = chunk.len();
            let mut rmin = vec![f32::INFINITY; nr];
            let mut rarg = vec![0u32; nr];
            let mut cols = vec![(f32::INFINITY, 0u32); ft.len()];
            let mut c0 = 0;
            while c0 < ft.len() {
                let nc = COLS.min(ft.len() - c0);
                let dot = &sm * tm.columns(c0, nc);
                for (c, col) in dot.as_slice().chunks_exact(nr).enumerate() {
                    let j = c0 + c;
                    // Row minima, branch-free (vectorises).
                    for ((m, a), &d) in rmin.iter_mut().zip(rarg.iter_mut()).zip(col) {
                        let better = d < *m;
                        *m = if better { d } else { *m };
                        *a = if better { j as u32 } else { *a };
                    }
                    // Column minimum: lane-wise minimum first, the index
                    // only when it improves (rare).
                    let mut lanes = [f32::INFINITY; 8];
                    let mut it = col.chunks_exact(8);
                    for ch in &mut it {
                        for (l, &d) in lanes.iter_mut().zip(ch) {
                            *l = if d < *l { d } else { *l };
                        }
                    }
                    let mut m = lanes
                        .iter()
                        .fold(f32::INFINITY, |a, &b| if b < a { b } else { a });
                    for &d in it.remainder() {
                        m = if d < m { d } else { m };
                    }
                    let cb = &mut cols[j];
                    if m < cb.0 {
                        if let Some(r) = col.iter().position(|&d| d == m) {
                            *cb = (m, (b * ROWS + r) as u32);
                        }
                    }
                }
                c0 += nc;
            }
            (rarg, cols)
        })
        .collect();
    let mut fwd: Vec<u32> = Vec::with_capacity(fs.len());
    let mut cols = vec![(f32::INFINITY, 0u32); ft.len()];
    for (rows, bc) in &blocks {
        fwd.extend(rows);
        for (acc, c) in cols.iter_mut().zip(bc) {
            if c.0 < acc.0 {
                *acc = *c;
            }
        }
    }
    (fwd, cols.into_iter().map(|c| c.1).collect())
}

/// RANSAC over feature correspondences. Hypotheses are drawn in batches,
/// each from its own seeded stream, and scored in parallel: deterministic.
pub fn ransac(
    src: &[Point3],
    dst: &[Point3],
    corr: &[(u32, u32)],
    target_tree: &KdTree,
    p: &RansacParams,
    progress: &Progress,
) -> Result<GlobalResult> {
    if corr.len() < 3 {
        return Err(Error::invalid(format!("global registration found {} feature correspondences; needs at least 3 (do the clouds overlap? are the normals sane?)", corr.len())));
    }
    let pairs = Pairs {
        src,
        dst,
        corr,
        d2: p.distance_mm * p.distance_mm,
    };
    let batch = 256;
    // The best hypotheses by correspondence inliers; the winner among them is
    // chosen by how much of the whole source cloud lands on the target
    // (feature inlier counts alone are noisy on coarse scans).
    const KEEP: usize = 32;
    let mut top: Vec<(usize, Iso3)> = Vec::new();
    let mut best: Option<(usize, Iso3)> = None;
    let mut needed = p.max_iterations;
    let mut done = 0;
    while done < needed.max(p.min_iterations).min(p.max_iterations) {
        progress.check()?;
        let base = done;
        let best_rate = best
            .as_ref()
            .map_or(0.0, |b: &(usize, Iso3)| b.0 as f64 / corr.len() as f64);
        let results: Vec<Option<(usize, Iso3)>> = (0..batch)
            .into_par_iter()
            .map(|k| pairs.hypothesis(p, (base + k) as u64, best_rate))
            .collect();
        for r in results.into_iter().flatten() {
            if best.as_ref().is_none_or(|b| r.0 > b.0) {
                best = Some(r);
            }
            if top.len() < KEEP || r.0 > top[top.len() - 1].0 {
                let at = top.partition_point(|t| t.0 >= r.0);
                top.insert(at, r);
                top.truncate(KEEP);
            }
        }
        done += batch;
        if let Some((n, _)) = best {
            let w = n as f64 / corr.len() as f64;
            let w3 = w * w * w;
            if w3 > 0.0 {
                let k = ((1.0 - p.confidence).ln() / (1.0 - w3).ln()).ceil();
                needed = if k.is_finite() {
                    (k as usize).max(batch)
                } else {
                    p.max_iterations
                };
            }
        }
        progress.report(
            Task::Global,
            done as f64 / needed.min(p.max_iterations) as f64,
            "RANSAC",
        );
    }
    if best.is_none() {
        return Err(Error::invalid("global registration found no consistent hypothesis (clouds do not overlap, or features do not match)"));
    }
    let scored = pairs.rescored(&top, target_tree, p.distance_mm);
    let candidates = distinct(&scored, p.distance_mm, src.len());
    let (fit, t) = scored[0];
    let inliers = pairs.inliers(&t);
    Ok(GlobalResult {
        t_target_from_source: t,
        correspondences: corr.len(),
        inliers,
        iterations: done,
        fitness: fit as f64 / src.len() as f64,
        candidates,
    })
}

/// The feature correspondences (source index, target index) between two
/// clouds and the squared inlier distance.
struct Pairs<'a> {
    src: &'a [Point3],
    dst: &'a [Point3],
    corr: &'a [(u32, u32)],
    d2: f64,
}

impl Pairs<'_> {
    /// Correspondences within the inlier distance under `t`.
    fn inliers(&self, t: &Iso3) -> usize {
        let (src, dst, d2) = (self.src, self.dst, self.d2);
        self.corr
            .iter()
            .filter(|&&(i, j)| (t * src[i as usize] - dst[j as usize]).norm_squared() < d2)
            .count()
    }

    /// Hypothesis `k` of the seed's stream: three correspondences with
    /// similar edges, their rigid fit if it holds on the sample and on a
    /// preemptive probe, and its inlier count.
    fn hypothesis(&self, p: &RansacParams, k: u64, best_rate: f64) -> Option<(usize, Iso3)> {
        let (src, dst, corr, d2) = (self.src, self.dst, self.corr, self.d2);
        let mut rng = Rng::substream(p.seed, k);
        let s: [usize; 3] = [
            rng.below(corr.len()),
            rng.below(corr.len()),
            rng.below(corr.len()),
        ];
        if s[0] == s[1] || s[1] == s[2] || s[0] == s[2] {
            return None;
        }
        let a: Vec<Point3> = s.iter().map(|&k| src[corr[k].0 as usize]).collect();
        let b: Vec<Point3> = s.iter().map(|&k| dst[corr[k].1 as usize]).collect();
        for (x, y) in [(0, 1), (1, 2), (0, 2)] {
            let (la, lb) = ((a[x] - a[y]).norm(), (b[x] - b[y]).norm());
            if la < p.edge_ratio * lb || lb < p.edge_ratio * la || la < p.distance_mm {
                return None;
            }
        }
        let t = kabsch(&a, &b, None).ok()?;
        // Distance check on the sample before scoring the whole set.
        if a.iter()
            .zip(&b)
            .any(|(x, y)| (t * x - y).norm_squared() > d2)
        {
            return None;
        }
        // Preemptive check on a fixed spread of 64 correspondences: a
        // hypothesis that scores under a third of the best's rate there is
        // dropped without the full count.
        let probe = (0..64)
            .filter(|&m| {
                let (i, j) = corr[m * corr.len() / 64];
                (t * src[i as usize] - dst[j as usize]).norm_squared() < d2
            })
            .count();
        if corr.len() >= 640 && (probe as f64) < best_rate * 64.0 / 3.0 {
            return None;
        }
        Some((self.inliers(&t), t))
    }

    /// `t0` refitted to its inliers (kept where the refit has fewer).
    fn refit(&self, t0: &Iso3) -> Iso3 {
        let (src, dst, d2) = (self.src, self.dst, self.d2);
        let inl: Vec<(u32, u32)> = self
            .corr
            .iter()
            .filter(|&&(i, j)| (t0 * src[i as usize] - dst[j as usize]).norm_squared() < d2)
            .copied()
            .collect();
        let a: Vec<Point3> = inl.iter().map(|c| src[c.0 as usize]).collect();
        let b: Vec<Point3> = inl.iter().map(|c| dst[c.1 as usize]).collect();
        let t = kabsch(&a, &b, None).unwrap_or(*t0);
        if self.inliers(&t) >= inl.len() {
            t
        } else {
            *t0
        }
    }

    /// The kept hypotheses refitted and scored by how many source points
    /// land within `distance_mm` of the target, best first.
    fn rescored(
        &self,
        top: &[(usize, Iso3)],
        target_tree: &KdTree,
        distance_mm: f64,
    ) -> Vec<(usize, Iso3)> {
        let cloud_fit = |t: &Iso3| {
            self.src
                .par_iter()
                .filter(|q| {
                    target_tree
                        .nearest(&(t * **q))
                        .is_some_and(|n| n.dist < distance_mm)
                })
                .count()
        };
        let mut scored: Vec<(usize, Iso3)> = top
            .iter()
            .map(|(_, t0)| {
                let t = self.refit(t0);
                (cloud_fit(&t), t)
            })
            .collect();
        scored.sort_by_key(|s| std::cmp::Reverse(s.0));
        scored
    }
}

/// Distinct candidates with their fitness: those within 2 degrees and 2
/// inlier distances of a better one dropped.
fn distinct(scored: &[(usize, Iso3)], distance_mm: f64, n_src: usize) -> Vec<(Iso3, f64)> {
    let mut candidates: Vec<(Iso3, f64)> = Vec::new();
    for (f, t) in scored {
        if candidates.iter().all(|(c, _)| {
            let e = c.inverse() * t;
            e.rotation.angle() > 2f64.to_radians()
                || e.translation.vector.norm() > 2.0 * distance_mm
        }) {
            candidates.push((*t, *f as f64 / n_src as f64));
        }
    }
    candidates
}

/// Hypotheses that need no features: the source's principal axes (through
/// its centroid) turned onto the target's, with every sign choice that
/// keeps a rotation (4), and, where two spreads are within 15 % of each
/// other (their axes are not told apart), the same with those two axes
/// swapped. A part of flat faces and fillets has no distinctive FPFH, but
/// its extent orders its axes. Each maps source to target.
pub fn principal_alignments(source: &[Point3], target: &[Point3]) -> Vec<Iso3> {
    if source.len() < 3 || target.len() < 3 {
        return Vec::new();
    }
    let frame = |pts: &[Point3]| {
        let (c, vals, axes) = crate::planner::geometry::math::principal_frame(pts);
        (c, vals.map(|v| v.max(0.0)), axes)
    };
    let (cs, vs, axs) = frame(source);
    let (ct, _, axt) = frame(target);
    let close = |a: f64, b: f64| a > 0.0 && b / a > 0.85;
    let mut perms = vec![[0usize, 1, 2]];
    if close(vs[0], vs[1]) {
        perms.push([1, 0, 2]);
    }
    if close(vs[1], vs[2]) {
        perms.push([0, 2, 1]);
    }
    let mut out = Vec::new();
    for perm in perms {
        let s = nalgebra::Matrix3::from_columns(&[axs[perm[0]], axs[perm[1]], axs[perm[2]]]);
        let t = nalgebra::Matrix3::from_columns(&axt);
        for (a, b) in [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)] {
            let mut d = nalgebra::Matrix3::from_diagonal(&Vec3::new(a, b, 1.0));
            let r = t * d * s.transpose();
            if r.determinant() < 0.0 {
                d[(2, 2)] = -1.0;
            }
            let r = t * d * s.transpose();
            let rot = nalgebra::Rotation3::from_matrix_unchecked(r);
            let q = nalgebra::UnitQuaternion::from_rotation_matrix(&rot);
            let tr = ct.coords - q * cs.coords;
            out.push(Iso3::from_parts(tr.into(), q));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn feature_matching_is_the_exact_nearest_neighbour() {
        let mut r = Rng::new(3);
        // Sizes that leave partial row and column blocks.
        let feat = |r: &mut Rng| {
            let mut f = [0f32; FPFH_BINS];
            for x in f.iter_mut() {
                *x = r.range(0.0, 60.0) as f32;
            }
            f
        };
        let fs: Vec<Fpfh> = (0..700).map(|_| feat(&mut r)).collect();
        let mut ft: Vec<Fpfh> = (0..2300).map(|_| feat(&mut r)).collect();
        // Some exact matches, so the mutual filter has work to do.
        for i in 0..100 {
            ft[i * 7] = fs[i * 3];
        }
        let brute = |q: &Fpfh, set: &[Fpfh]| {
            let d = |a: &Fpfh, b: &Fpfh| -> f64 {
                a.iter()
                    .zip(b)
                    .map(|(x, y)| (*x as f64 - *y as f64).powi(2))
                    .sum()
            };
            (0..set.len())
                .min_by(|&a, &b| d(q, &set[a]).total_cmp(&d(q, &set[b])))
                .unwrap_or(0) as u32
        };
        let (fwd, back) = nearest_features(&fs, &ft);
        for (i, q) in fs.iter().enumerate() {
            assert_eq!(fwd[i], brute(q, &ft), "source {i}");
        }
        for (j, q) in ft.iter().enumerate() {
            assert_eq!(back[j], brute(q, &fs), "target {j}");
        }
        let m = feature_correspondences(&fs, &ft, true);
        assert!(m.len() >= 100);
        for i in 0..100u32 {
            assert!(m.contains(&(i * 3, i * 7)));
        }
        assert!(m.iter().all(|&(i, j)| back[j as usize] == i));
        assert!(feature_correspondences(&[], &ft, true).is_empty());
    }
}
