//! Per-point normals and covariances from the k nearest neighbours (PCA),
//! oriented consistently; curvature and the rim score. Parallel with rayon
//! and deterministic.

use crate::planner::core::error::{Error, Result};
use crate::planner::geometry::knn_grid::KnnGrid;
use crate::planner::geometry::math::{Point3, Vec3};
use crate::planner::geometry::spatial::KdTree;
use nalgebra::Matrix3;
use rayon::prelude::*;

/// Rim score above which a point is at the rim of a scan (see [`LocalFrames::rim_score`]).
pub const RIM: f64 = 0.5;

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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planner::core::rng::Rng;
    use crate::planner::geometry::cloud::PointCloud;
    use crate::planner::geometry::outliers::statistical_outliers;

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
