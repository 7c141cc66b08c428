//! Preprocessing (Zhou 2025 §2.1.1): voxel-grid downsampling to voxel
//! centroids, statistical outlier removal, and per-point normals and
//! covariances from the k nearest neighbours (PCA), oriented consistently.
//! All parallel with rayon and deterministic (output order does not depend on
//! the thread count).

use crate::planner::cloud::PointCloud;
use crate::planner::error::{Error, Result};
use crate::planner::knn_grid::{counting_sort, KnnGrid};
use crate::planner::math::{Point3, Vec3};
use crate::planner::spatial::KdTree;
use nalgebra::Matrix3;
use rayon::prelude::*;

/// Voxel-grid downsampling: one point per occupied voxel of edge `voxel_mm`,
/// at the centroid of the voxel's points (normals averaged and renormalised,
/// colours averaged, the view of the voxel's first point kept). The output is
/// ordered by voxel.
///
/// The points are first split into slabs along x (a counting sort of each
/// fixed-size chunk of the input, in parallel), then each slab is reduced on
/// its own with a small hash table that stays in cache: a hash table or a
/// sort over the whole cloud costs a cache miss per point. Each voxel's sums
/// run in point order, so the result does not depend on the thread count.
pub fn voxel_downsample(cloud: &PointCloud, voxel_mm: f64) -> Result<PointCloud> {
    if voxel_mm.is_nan() || voxel_mm <= 0.0 {
        return Err(Error::invalid(format!(
            "voxel size must be > 0 mm, got {voxel_mm}"
        )));
    }
    let Some(bb) = cloud.aabb() else {
        return Ok(PointCloud::default());
    };
    let inv = 1.0 / voxel_mm;
    let ext = bb.extent() * inv;
    if ext.max() >= (1u64 << 21) as f64 {
        return Err(Error::invalid(format!(
            "voxel {voxel_mm} mm is too small for a cloud {:.0} mm across (over 2 million voxels per axis)",
            bb.extent().max()
        )));
    }
    let nx = ext.x as u64 + 1;
    let mut shift = 0;
    while (nx - 1) >> shift >= VOXEL_SLABS {
        shift += 1;
    }
    let n_slabs = (((nx - 1) >> shift) + 1) as usize;
    let slab_of = |p: &Point3| ((((p.x - bb.min.x) * inv) as u64) >> shift) as usize;
    let key = |p: &Point3| {
        let q = (p - bb.min) * inv;
        ((q.x as u64) << 42) | ((q.y as u64) << 21) | (q.z as u64)
    };
    // Each chunk's points ordered by slab, in input order within a slab.
    let parts: Vec<SlabPart> = cloud
        .points
        .par_chunks(VOXEL_CHUNK)
        .enumerate()
        .map(|(c, ch)| {
            let slab: Vec<u32> = ch.iter().map(|p| slab_of(p) as u32).collect();
            let (starts, order) = counting_sort(&slab, n_slabs);
            let base = (c * VOXEL_CHUNK) as u32;
            let points = order.iter().map(|&j| (ch[j as usize], base + j)).collect();
            SlabPart { points, starts }
        })
        .collect();
    let normals_in = cloud.normals.as_deref();
    let colors_in = cloud.colors.as_deref();
    let slabs: Vec<Vec<VoxelSum>> = (0..n_slabs)
        .into_par_iter()
        .map(|s| {
            let mut table = VoxelTable::new();
            let mut acc: Vec<VoxelSum> = Vec::new();
            for &(p, i) in parts.iter().flat_map(|c| c.slab(s)) {
                let k = key(&p);
                let v = table.get_or_insert(k, acc.len() as u32) as usize;
                if v == acc.len() {
                    acc.push(VoxelSum {
                        key: k,
                        sum: Vec3::zeros(),
                        normal: Vec3::zeros(),
                        color: [0; 3],
                        count: 0,
                        first: i,
                    });
                }
                let a = &mut acc[v];
                a.sum += p.coords;
                a.count += 1;
                if let Some(ns) = normals_in {
                    let (n, first) = (ns[i as usize], ns[a.first as usize]);
                    a.normal += if n.dot(&first) < 0.0 { -n } else { n };
                }
                if let Some(cs) = colors_in {
                    for (sum, &c) in a.color.iter_mut().zip(&cs[i as usize]) {
                        *sum += c as u32;
                    }
                }
            }
            acc.sort_unstable_by_key(|a| a.key);
            acc
        })
        .collect();
    let voxels: Vec<&VoxelSum> = slabs.iter().flatten().collect();
    let points = voxels
        .iter()
        .map(|a| Point3::from(a.sum / a.count as f64))
        .collect();
    let normals = normals_in.map(|ns| {
        voxels
            .iter()
            .map(|a| {
                let first = ns[a.first as usize];
                a.normal.try_normalize(1e-12).unwrap_or(first)
            })
            .collect()
    });
    let colors = colors_in.map(|_| {
        voxels
            .iter()
            .map(|a| {
                let (s, n) = (a.color, a.count);
                [(s[0] / n) as u8, (s[1] / n) as u8, (s[2] / n) as u8]
            })
            .collect()
    });
    let views = cloud
        .views
        .as_ref()
        .map(|vs| voxels.iter().map(|a| vs[a.first as usize]).collect());
    Ok(PointCloud {
        points,
        normals,
        colors,
        views,
        viewpoints: cloud.viewpoints.clone(),
    })
}

/// Points per chunk in [`voxel_downsample`]'s split (the chunk and its sorted
/// copy stay in cache).
const VOXEL_CHUNK: usize = 1 << 14;
/// Slabs along x in [`voxel_downsample`] (at most).
const VOXEL_SLABS: u64 = 64;

/// One chunk of the cloud ordered by slab: `points[starts[s]..starts[s + 1]]`
/// are the chunk's points in slab `s` with their indices, in input order.
struct SlabPart {
    points: Vec<(Point3, u32)>,
    starts: Vec<u32>,
}

impl SlabPart {
    fn slab(&self, s: usize) -> &[(Point3, u32)] {
        &self.points[self.starts[s] as usize..self.starts[s + 1] as usize]
    }
}

/// One occupied voxel's running sums.
struct VoxelSum {
    key: u64,
    sum: Vec3,
    /// Normals flipped to agree with the first point's.
    normal: Vec3,
    color: [u32; 3],
    count: u32,
    /// The voxel's first point (lowest index).
    first: u32,
}

/// Open-addressing (linear probing) map from a packed voxel key to the
/// voxel's index; grows at half load.
struct VoxelTable {
    slots: Vec<(u64, u32)>,
    len: usize,
    bits: u32,
}

impl VoxelTable {
    const EMPTY: u64 = u64::MAX;

    fn new() -> Self {
        let bits = 8;
        Self {
            slots: vec![(Self::EMPTY, 0); 1 << bits],
            len: 0,
            bits,
        }
    }

    /// The slot holding `key`, or the empty one where it would go.
    fn find(&self, key: u64) -> usize {
        let mask = self.slots.len() - 1;
        let mut s = (key.wrapping_mul(0x9E37_79B9_7F4A_7C15) >> (64 - self.bits)) as usize;
        while self.slots[s].0 != key && self.slots[s].0 != Self::EMPTY {
            s = (s + 1) & mask;
        }
        s
    }

    /// The index stored for `key`, or `value` after storing it.
    fn get_or_insert(&mut self, key: u64, value: u32) -> u32 {
        let s = self.find(key);
        if self.slots[s].0 == key {
            return self.slots[s].1;
        }
        self.slots[s] = (key, value);
        self.len += 1;
        if 2 * self.len > self.slots.len() {
            let old = std::mem::take(&mut self.slots);
            self.bits += 1;
            self.slots = vec![(Self::EMPTY, 0); 1 << self.bits];
            for (k, v) in old.into_iter().filter(|&(k, _)| k != Self::EMPTY) {
                let s = self.find(k);
                self.slots[s] = (k, v);
            }
        }
        value
    }
}

/// Statistical outlier removal: a point is an outlier when the mean distance
/// to its `k` nearest neighbours exceeds the global mean of that distance by
/// more than `std_ratio` standard deviations. Returns the indices kept.
pub fn statistical_outliers(cloud: &PointCloud, k: usize, std_ratio: f64) -> Result<Vec<usize>> {
    if k == 0 || cloud.len() <= k {
        return Err(Error::invalid(format!(
            "outlier removal needs more than k = {k} points, the cloud has {}",
            cloud.len()
        )));
    }
    let pts = &cloud.points;
    let grid = KnnGrid::new(pts, k + 1).ok_or_else(|| {
        Error::invalid(
            "outlier removal needs finite coordinates: the cloud has a NaN or infinite point, or spans more than 1e38 mm",
        )
    })?;
    let mean_d: Vec<f64> = grid.map_knn(k + 1, |i, nb| {
        let p = &pts[i];
        // Exact distances, in order (the f32 order but for near-ties), the
        // first being the point itself.
        let mut d: Vec<(f64, usize)> = nb
            .iter()
            .map(|&(_, slot)| {
                let j = grid.slot_index(slot as usize);
                ((pts[j] - p).norm(), j)
            })
            .collect();
        if d.windows(2).any(|w| w[0].0 > w[1].0) {
            d.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        }
        d.iter().skip(1).map(|x| x.0).sum::<f64>() / k as f64
    });
    let n = mean_d.len() as f64;
    let mu = mean_d.iter().sum::<f64>() / n;
    let sd = (mean_d.iter().map(|d| (d - mu).powi(2)).sum::<f64>() / n).sqrt();
    let thr = mu + std_ratio * sd;
    Ok((0..cloud.len()).filter(|&i| mean_d[i] <= thr).collect())
}

/// Local surface frame of each point from the PCA of its neighbourhood.
#[derive(Debug, Clone)]
pub struct LocalFrames {
    /// Unit normals (direction of least variance).
    pub normals: Vec<Vec3>,
    /// Neighbourhood covariances, regularised for GICP (Segal et al. 2009):
    /// eigenvalues replaced by (1e-3, 1, 1) in the PCA frame, i.e. a plane.
    pub covariances: Vec<Matrix3<f64>>,
    /// Surface variation λ0 / (λ0 + λ1 + λ2) (0 on a plane, 1/3 isotropic).
    pub curvature: Vec<f64>,
    /// Distance from the point to its neighbours' centroid over their RMS
    /// spread: near 0 inside a surface, large at the rim of a scan where the
    /// neighbourhood is one-sided (and the normal biased).
    pub rim_score: Vec<f64>,
    /// Points whose neighbourhood was degenerate (too few, collinear).
    pub degenerate: usize,
}

/// How to orient normals consistently.
#[derive(Debug, Clone, Copy)]
pub enum Orientation<'a> {
    /// Toward a sensor position (scans).
    Toward(Point3),
    /// Toward each point's own sensor position (one per point: stitched
    /// views).
    TowardEach(&'a [Point3]),
    /// Away from a centre point (closed parts: outward).
    AwayFrom(Point3),
}

/// Symmetric 3x3 eigen-decomposition, eigenvalues ascending.
fn sym_eigen(c: &Matrix3<f64>) -> ([f64; 3], Matrix3<f64>) {
    let e = c.symmetric_eigen();
    let mut idx = [0usize, 1, 2];
    idx.sort_by(|&a, &b| e.eigenvalues[a].total_cmp(&e.eigenvalues[b]));
    let vals = [
        e.eigenvalues[idx[0]],
        e.eigenvalues[idx[1]],
        e.eigenvalues[idx[2]],
    ];
    let vecs = Matrix3::from_columns(&[
        e.eigenvectors.column(idx[0]).into_owned(),
        e.eigenvectors.column(idx[1]).into_owned(),
        e.eigenvectors.column(idx[2]).into_owned(),
    ]);
    (vals, vecs)
}

/// Eigenvalues (ascending) of a symmetric 3x3 (trigonometric closed form)
/// and the unit eigenvector of the smallest, from the cross products of the
/// rows of `C - λ0 I`. Falls back to the iterative solver when the smallest
/// eigenvalue is (nearly) repeated and the closed form is ill-conditioned.
fn smallest_eigen(c: &Matrix3<f64>) -> ([f64; 3], Vec3) {
    let p1 = c[(0, 1)].powi(2) + c[(0, 2)].powi(2) + c[(1, 2)].powi(2);
    let q = (c[(0, 0)] + c[(1, 1)] + c[(2, 2)]) / 3.0;
    let p2 = (c[(0, 0)] - q).powi(2) + (c[(1, 1)] - q).powi(2) + (c[(2, 2)] - q).powi(2) + 2.0 * p1;
    let p = (p2 / 6.0).sqrt();
    if p <= 1e-300 {
        return ([q; 3], Vec3::z());
    }
    let b = (c - Matrix3::identity() * q) / p;
    let r = (b.determinant() / 2.0).clamp(-1.0, 1.0);
    let phi = r.acos() / 3.0;
    let l2 = q + 2.0 * p * phi.cos();
    let l0 = q + 2.0 * p * (phi + 2.0 * std::f64::consts::FRAC_PI_3).cos();
    let l1 = 3.0 * q - l0 - l2;
    let m = c - Matrix3::identity() * l0;
    let (r0, r1, r2) = (
        m.row(0).transpose(),
        m.row(1).transpose(),
        m.row(2).transpose(),
    );
    let cands = [r0.cross(&r1), r0.cross(&r2), r1.cross(&r2)];
    let best = cands
        .iter()
        .max_by(|a, b| a.norm_squared().total_cmp(&b.norm_squared()))
        .copied()
        .unwrap_or_else(Vec3::z);
    let scale = (l2 - l0).abs().max(1e-300);
    if best.norm() < 1e-6 * scale * scale || (l1 - l0) < 1e-6 * scale {
        let (vals, vecs) = sym_eigen(c);
        return (vals, vecs.column(0).into_owned());
    }
    ([l0, l1, l2], best.normalize())
}

/// One point's normal, covariance, curvature and rim score.
#[derive(Clone, Copy)]
struct Frame {
    normal: Vec3,
    cov: Matrix3<f64>,
    curv: f64,
    rim: f64,
}

fn check_frames_input(points: &[Point3], k: usize, orient: &Orientation<'_>) -> Result<()> {
    if let Orientation::TowardEach(s) = orient {
        if s.len() != points.len() {
            return Err(Error::invalid(format!(
                "{} sensor positions for {} points",
                s.len(),
                points.len()
            )));
        }
    }
    if k < 3 {
        return Err(Error::invalid(format!(
            "normals need k >= 3 neighbours, got {k}"
        )));
    }
    if points.len() < 3 {
        return Err(Error::invalid(format!(
            "normals need at least 3 points, the cloud has {}",
            points.len()
        )));
    }
    Ok(())
}

/// The frame of point `i` (`p`) from its neighbours' coordinates relative
/// to `origin` (f32, closest first).
fn frame_of(
    i: usize,
    p: &Point3,
    origin: Vec3,
    neighbours: impl Iterator<Item = [f32; 3]>,
    orient: &Orientation<'_>,
) -> Frame {
    // One pass: mean and covariance from sums of offsets from the query
    // point (small numbers, no cancellation).
    let q = p.coords - origin;
    let mut s1 = [0.0f64; 3];
    // xx, xy, xz, yy, yz, zz: the products are symmetric, so the upper
    // triangle mirrored is the full sum exactly.
    let mut s2 = [0.0f64; 6];
    let mut count = 0usize;
    for c in neighbours {
        let d = [c[0] as f64 - q.x, c[1] as f64 - q.y, c[2] as f64 - q.z];
        for a in 0..3 {
            s1[a] += d[a];
        }
        s2[0] += d[0] * d[0];
        s2[1] += d[0] * d[1];
        s2[2] += d[0] * d[2];
        s2[3] += d[1] * d[1];
        s2[4] += d[1] * d[2];
        s2[5] += d[2] * d[2];
        count += 1;
    }
    let n = count.max(1) as f64;
    let s2 = Matrix3::new(
        s2[0], s2[1], s2[2], s2[1], s2[3], s2[4], s2[2], s2[4], s2[5],
    );
    let mean_off = Vec3::new(s1[0], s1[1], s1[2]) / n;
    let c = s2 / n - mean_off * mean_off.transpose();
    let mean = p.coords + mean_off;
    let (vals, n0) = smallest_eigen(&c);
    let sum = vals[0] + vals[1] + vals[2];
    let degenerate = sum.is_nan()
        || sum <= 0.0
        || vals[1] < 1e-6 * vals[2]
        || !vals.iter().all(|v| v.is_finite());
    let mut normal = n0;
    let dir = match orient {
        Orientation::Toward(s) => s - p,
        Orientation::TowardEach(s) => s[i] - p,
        Orientation::AwayFrom(c) => p - c,
    };
    if normal.dot(&dir) < 0.0 {
        normal = -normal;
    }
    let rim = if sum > 0.0 {
        (p.coords - mean).norm() / sum.sqrt()
    } else {
        0.0
    };
    if degenerate {
        return Frame {
            normal: Vec3::zeros(),
            cov: Matrix3::identity(),
            curv: 0.0,
            rim,
        };
    }
    // GICP's plane regularisation (small_gicp): eigenvalues (1e-3, 1, 1) in
    // the PCA frame, i.e. I - (1 - 1e-3) n n^T.
    Frame {
        normal,
        cov: Matrix3::identity() - normal * normal.transpose() * (1.0 - 1e-3),
        curv: vals[0].max(0.0) / sum,
        rim,
    }
}

/// The frames, in point order, as [`LocalFrames`]; an error when every
/// one is degenerate.
fn gather_frames(frames: Vec<Frame>) -> Result<LocalFrames> {
    type Parts = (Vec<Vec3>, (Vec<Matrix3<f64>>, (Vec<f64>, Vec<f64>)));
    let (normals, (covariances, (curvature, rim_score))): Parts = frames
        .par_iter()
        .with_min_len(4096)
        .map(|f| (f.normal, (f.cov, (f.curv, f.rim))))
        .unzip();
    let degenerate = normals.iter().filter(|n| n.norm_squared() == 0.0).count();
    if degenerate == frames.len() {
        return Err(Error::invalid(
            "every neighbourhood is degenerate (all points collinear or coincident): no normals",
        ));
    }
    Ok(LocalFrames {
        normals,
        covariances,
        curvature,
        rim_score,
        degenerate,
    })
}

/// Normals, covariances and curvature of every point from its `k` nearest
/// neighbours in the same cloud (itself included), oriented by `orient`.
/// The neighbours come from a [`KnnGrid`], which for all-points k-NN is
/// about twice as fast as k-d tree queries.
pub fn local_frames(points: &[Point3], k: usize, orient: Orientation<'_>) -> Result<LocalFrames> {
    check_frames_input(points, k, &orient)?;
    let grid = KnnGrid::new(points, k).ok_or_else(|| {
        Error::invalid(
            "normals need finite coordinates: the cloud has a NaN or infinite point, or spans more than 1e38 mm",
        )
    })?;
    let origin = grid.origin();
    let frames = grid.map_knn(k, |i, nb| {
        let nbs = nb.iter().map(|&(_, slot)| grid.slot_point(slot as usize));
        frame_of(i, &points[i], origin, nbs, &orient)
    });
    gather_frames(frames)
}

/// [`local_frames`] of `queries` from their `k` nearest among the points
/// `tree` indexes (which need not be the queries: the burr band's normals
/// come from the whole scan).
pub fn local_frames_in(
    queries: &[Point3],
    tree: &KdTree,
    k: usize,
    orient: Orientation<'_>,
) -> Result<LocalFrames> {
    check_frames_input(queries, k, &orient)?;
    let origin = tree.origin();
    let kk = k.min(tree.len());
    let frames: Vec<Frame> = queries
        .par_iter()
        .enumerate()
        .with_min_len(1024)
        .map_init(
            || (Vec::with_capacity(k + 1), None::<(Point3, f32)>),
            |(buf, prev), (i, p)| {
                // The previous query's k-th distance plus the step bounds
                // this one's (points come in spatially coherent order).
                let bound = prev.map_or(f32::INFINITY, |(pp, r2): (Point3, f32)| {
                    let r = (r2.sqrt() + (p - pp).norm() as f32) * 1.0001 + 1e-6;
                    r * r
                });
                tree.knn_slots_within(p, k, bound, buf);
                if buf.len() < kk {
                    tree.knn_slots(p, k, buf);
                }
                *prev = buf.last().map(|&(d, _)| (*p, d));
                let nbs = buf.iter().map(|&(_, slot)| tree.slot_point(slot));
                frame_of(i, p, origin, nbs, &orient)
            },
        )
        .collect();
    gather_frames(frames)
}

/// A preprocessed cloud, ready for registration.
#[derive(Debug, Clone)]
pub struct Prepared {
    pub cloud: PointCloud,
    pub frames: LocalFrames,
    /// Points in, after voxel downsampling, after outlier removal.
    pub counts: [usize; 3],
}

/// Voxel downsampling, outlier removal, normals and covariances.
pub fn prepare(
    cloud: &PointCloud,
    voxel_mm: f64,
    outlier_k: usize,
    outlier_std: f64,
    normal_k: usize,
    orient: Orientation<'_>,
) -> Result<Prepared> {
    let down = voxel_downsample(cloud, voxel_mm)?;
    let n_down = down.len();
    let kept = if outlier_k > 0 && down.len() > outlier_k {
        statistical_outliers(&down, outlier_k, outlier_std)?
    } else {
        (0..down.len()).collect()
    };
    let mut c = down.select(&kept);
    // Toward the sensors where every view's is known, else `orient`.
    let sensors = c.point_viewpoints();
    let orient = sensors.as_deref().map_or(orient, Orientation::TowardEach);
    let frames = local_frames(&c.points, normal_k, orient)?;
    c.normals = Some(frames.normals.clone());
    Ok(Prepared {
        counts: [cloud.len(), n_down, c.len()],
        cloud: c,
        frames,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planner::rng::Rng;

    #[test]
    fn voxel_centroids_match_brute_force() {
        // Several chunks and slabs (two voxel layers per slab along x), with
        // normals, colours and views, against a map over the voxels.
        let mut r = Rng::new(5);
        let n = 3 * VOXEL_CHUNK + 123;
        let pts: Vec<Point3> = (0..n)
            .map(|_| Point3::new(r.range(0.0, 100.0), r.range(0.0, 10.0), r.range(0.0, 3.0)))
            .collect();
        let normals: Vec<Vec3> = (0..n)
            .map(|_| {
                let s = if r.uniform() < 0.3 { -1.0 } else { 1.0 };
                Vec3::new(0.2 * r.normal(), 0.2 * r.normal(), s).normalize()
            })
            .collect();
        let colors: Vec<[u8; 3]> = (0..n)
            .map(|_| [r.below(256) as u8, r.below(256) as u8, r.below(256) as u8])
            .collect();
        let views: Vec<u32> = (0..n).map(|_| r.below(4) as u32).collect();
        let mut c = PointCloud::from_points(pts.clone());
        c.normals = Some(normals.clone());
        c.colors = Some(colors.clone());
        c.views = Some(views.clone());
        let d = voxel_downsample(&c, 1.0).unwrap();
        type Sums = (Vec3, Vec3, [u32; 3], usize, usize);
        let mut map = std::collections::BTreeMap::<(i64, i64, i64), Sums>::new();
        let b = c.aabb().unwrap();
        for (i, p) in pts.iter().enumerate() {
            let q = p - b.min;
            let e = map
                .entry((q.x.floor() as i64, q.y.floor() as i64, q.z.floor() as i64))
                .or_insert((Vec3::zeros(), Vec3::zeros(), [0; 3], 0, i));
            e.0 += p.coords;
            let first = normals[e.4];
            e.1 += if normals[i].dot(&first) < 0.0 {
                -normals[i]
            } else {
                normals[i]
            };
            for (sum, &c) in e.2.iter_mut().zip(&colors[i]) {
                *sum += c as u32;
            }
            e.3 += 1;
        }
        // Ordered by voxel: the map's order.
        assert_eq!(d.len(), map.len());
        let (dn, dc, dv) = (d.normals.unwrap(), d.colors.unwrap(), d.views.unwrap());
        for (j, (s, ns, cs, n, first)) in map.values().enumerate() {
            assert!((d.points[j] - Point3::from(s / *n as f64)).norm() < 1e-12);
            assert!((dn[j] - ns.normalize()).norm() < 1e-12);
            let n = *n as u32;
            assert_eq!(
                dc[j],
                [(cs[0] / n) as u8, (cs[1] / n) as u8, (cs[2] / n) as u8]
            );
            assert_eq!(dv[j], views[*first]);
        }
        assert!(voxel_downsample(&c, 0.0).is_err());
        assert!(voxel_downsample(&c, f64::NAN).is_err());
        assert_eq!(
            voxel_downsample(&PointCloud::default(), 1.0).unwrap().len(),
            0
        );
    }

    #[test]
    fn closed_form_eigen_matches_iterative() {
        let mut r = Rng::new(9);
        for _ in 0..500 {
            let a = Matrix3::from_fn(|_, _| r.range(-1.0, 1.0));
            let mut c = a * a.transpose();
            if r.uniform() < 0.3 {
                // Flat neighbourhoods, as on a surface.
                let n = Vec3::new(r.normal(), r.normal(), r.normal()).normalize();
                c = Matrix3::identity() - n * n.transpose() * 0.999;
            }
            let (v1, n1) = smallest_eigen(&c);
            let (v2, e2) = sym_eigen(&c);
            for k in 0..3 {
                assert!(
                    (v1[k] - v2[k]).abs() < 1e-6 * v2[2].max(1.0),
                    "{v1:?} vs {v2:?}"
                );
            }
            let n2: Vec3 = e2.column(0).into_owned();
            if v2[1] - v2[0] > 1e-6 * v2[2] {
                assert!(n1.dot(&n2).abs() > 1.0 - 1e-9, "{n1} vs {n2}");
            }
        }
    }

    #[test]
    fn plane_normals_and_outliers() {
        let mut r = Rng::new(6);
        let mut pts: Vec<Point3> = (0..4000)
            .map(|_| Point3::new(r.range(0.0, 50.0), r.range(0.0, 50.0), 0.01 * r.normal()))
            .collect();
        pts.push(Point3::new(25.0, 25.0, 30.0));
        pts.push(Point3::new(-40.0, 10.0, 5.0));
        let c = PointCloud::from_points(pts);
        let kept = statistical_outliers(&c, 10, 2.0).unwrap();
        assert!(!kept.contains(&4000) && !kept.contains(&4001));
        assert!(kept.len() > 3900);
        let c = c.select(&kept);
        let sensor = Orientation::Toward(Point3::new(25.0, 25.0, 100.0));
        let f = local_frames(&c.points, 20, sensor).unwrap();
        for n in &f.normals {
            assert!(n.z > 0.99, "normal {n}");
        }
        // The grid's neighbours are the tree's: the same frames.
        let tree = KdTree::new(&c.points);
        let g = local_frames_in(&c.points, &tree, 20, sensor).unwrap();
        assert_eq!(f.normals, g.normals);
        assert_eq!(f.covariances, g.covariances);
        assert_eq!(f.curvature, g.curvature);
        assert_eq!(f.rim_score, g.rim_score);
        // Collinear points: degenerate, reported as an error.
        let line: Vec<Point3> = (0..50).map(|i| Point3::new(i as f64, 0.0, 0.0)).collect();
        let t = KdTree::new(&line);
        let away = Orientation::AwayFrom(Point3::origin());
        assert!(local_frames(&line, 10, away).is_err());
        assert!(local_frames_in(&line, &t, 10, away).is_err());
        let mut bad = c.points.clone();
        bad[7].x = f64::NAN;
        let e = local_frames(&bad, 20, sensor).unwrap_err().to_string();
        assert!(e.contains("NaN"), "{e}");
    }
}

/// Rim score above which a point is at the rim of a scan (see [`LocalFrames::rim_score`]).
pub const RIM: f64 = 0.5;

/// How one view moved when stitched to the views before it.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ViewResidual {
    pub view: u32,
    pub points: usize,
    /// Correction applied to the view's approximate pose (robot frame).
    #[serde(rename = "T_correction")]
    pub correction: crate::planner::math::Iso3,
    pub fitness: f64,
    pub rmse_mm: f64,
    pub converged: bool,
}

/// The prep stage's output: the scan (robot frame) and the CAD's reference
/// cloud (part frame), both with normals and covariances.
#[derive(Debug, Clone)]
pub struct PrepOutput {
    pub scan: Prepared,
    pub cad: Prepared,
    pub views: Vec<ViewResidual>,
}

/// A reference cloud on a mesh: area-uniform samples at `spacing_mm` with the
/// faces' outward normals and plane covariances (exact, no PCA needed).
pub fn mesh_reference(
    mesh: &crate::planner::mesh::TriMesh,
    spacing_mm: f64,
    seed: u64,
) -> Result<Prepared> {
    let c = mesh.sample_spacing(spacing_mm, seed)?;
    let normals = c.normals.clone().unwrap_or_default();
    let covariances = normals
        .iter()
        .map(|n| Matrix3::identity() - n * n.transpose() * (1.0 - 1e-3))
        .collect();
    let n = c.len();
    Ok(Prepared {
        counts: [n, n, n],
        frames: LocalFrames {
            normals,
            covariances,
            curvature: vec![0.0; n],
            rim_score: vec![0.0; n],
            degenerate: 0,
        },
        cloud: c,
    })
}

/// The prep stage: stitch the views (sequential point-to-plane ICP of each
/// view onto those before it), then voxel, outliers, normals; and sample the
/// CAD's reference cloud.
pub fn run(
    scan: &PointCloud,
    cad: &crate::planner::mesh::TriMesh,
    p: &crate::planner::params::PrepParams,
    seed: u64,
    progress: &crate::planner::pipeline::Progress,
) -> Result<PrepOutput> {
    use crate::planner::register::{align, Cost, Kernel, LocalParams, Source, Target};
    if scan.len() < 10 {
        return Err(Error::invalid(format!(
            "the scan has {} points; registration needs far more",
            scan.len()
        )));
    }
    let centre = scan
        .aabb()
        .map(|b| b.center())
        .unwrap_or_else(Point3::origin);
    let orient = Orientation::AwayFrom(centre);
    let views = scan.view_groups();
    let mut stitched = scan.clone();
    let mut report = Vec::new();
    if p.stitch && views.len() > 1 {
        let mut done: Vec<Point3> = Vec::new();
        for (k, (view, idx)) in views.iter().enumerate() {
            progress.check()?;
            progress.report(
                "prep",
                0.6 * k as f64 / views.len() as f64,
                &format!("stitching view {view}"),
            );
            let part = voxel_downsample(&scan.select(idx), p.voxel_mm)?;
            if k == 0 || part.len() < 10 {
                done.extend_from_slice(&part.points);
                report.push(ViewResidual {
                    view: *view,
                    points: idx.len(),
                    correction: crate::planner::math::Iso3::identity(),
                    fitness: 1.0,
                    rmse_mm: 0.0,
                    converged: true,
                });
                continue;
            }
            // Target: the views stitched so far, without their rims, whose
            // one-sided neighbourhoods give biased normals.
            let union = voxel_downsample(&PointCloud::from_points(done.clone()), p.voxel_mm)?;
            let uframes = local_frames(&union.points, p.normal_k, orient)?;
            let keep: Vec<usize> = (0..union.len())
                .filter(|&i| uframes.rim_score[i] < RIM)
                .collect();
            let target_down = union.select(&keep);
            let frames_normals: Vec<Vec3> = keep.iter().map(|&i| uframes.normals[i]).collect();
            let tree = KdTree::new(&target_down.points);
            let sframes = local_frames(&part.points, p.normal_k, orient)?;
            let target = Target {
                points: &target_down.points,
                tree: &tree,
                grid: None,
                normals: Some(&frames_normals),
                covariances: None,
            };
            let source = Source {
                points: &part.points,
                normals: Some(&sframes.normals),
                covariances: None,
            };
            let lp = LocalParams {
                cost: Cost::Plane,
                kernel: Kernel::Tukey {
                    c: p.stitch_max_correspondence_mm,
                },
                max_correspondence_mm: p.stitch_max_correspondence_mm,
                max_iterations: 30,
                max_normal_angle_deg: 30.0,
                ..Default::default()
            };
            let r = align(
                &source,
                &target,
                &crate::planner::math::Iso3::identity(),
                &lp,
                progress,
            )?;
            // Only accept a correction the overlap supports.
            let t = if r.fitness > 0.2 {
                r.t_target_source
            } else {
                crate::planner::math::Iso3::identity()
            };
            for &i in idx {
                stitched.points[i] = t * scan.points[i];
            }
            if let Some(ns) = stitched.normals.as_mut() {
                for &i in idx {
                    ns[i] = t.rotation * ns[i];
                }
            }
            for (v, s) in stitched.viewpoints.iter_mut() {
                if v == view {
                    *s = t * *s;
                }
            }
            done.extend(part.points.iter().map(|q| t * q));
            report.push(ViewResidual {
                view: *view,
                points: idx.len(),
                correction: t,
                fitness: r.fitness,
                rmse_mm: r.inlier_rmse_mm,
                converged: r.converged,
            });
        }
    }
    // Every view carries its own placement error and the sequential pass
    // put them all in the first view's frame, error included. The views'
    // mean placement is the better estimate of where the part is (the
    // errors average out): move the stitched scan by the inverse of the
    // corrections' weighted mean (rotation by the normalised quaternion
    // mean, translation at the scan's centre).
    if report.len() > 1 {
        let motions: Vec<_> = report
            .iter()
            .map(|r| (r.correction, r.points as f64))
            .collect();
        if let Some(mean) = crate::planner::math::mean_motion(&motions, &centre) {
            let inv = mean.inverse();
            for q in stitched.points.iter_mut() {
                *q = inv * *q;
            }
            if let Some(ns) = stitched.normals.as_mut() {
                for n in ns.iter_mut() {
                    *n = inv.rotation * *n;
                }
            }
            for (_, s) in stitched.viewpoints.iter_mut() {
                *s = inv * *s;
            }
            for r in report.iter_mut() {
                r.correction = inv * r.correction;
            }
        }
    }
    progress.report("prep", 0.7, "voxel grid, outliers, normals");
    let prepared = prepare(
        &stitched,
        p.voxel_mm,
        p.outlier_k,
        p.outlier_std,
        p.normal_k,
        orient,
    )?;
    progress.check()?;
    progress.report("prep", 0.9, "CAD reference cloud");
    let cad_ref = mesh_reference(cad, p.cad_spacing_mm, seed)?;
    progress.report("prep", 1.0, "done");
    Ok(PrepOutput {
        scan: prepared,
        cad: cad_ref,
        views: report,
    })
}
