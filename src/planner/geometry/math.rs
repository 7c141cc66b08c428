//! Geometry primitives of the planner: f64 nalgebra types, mm everywhere.

use crate::planner::core::error::{Error, Result};
use nalgebra::{Matrix3, Unit};
use serde::{Deserialize, Serialize};

pub type Point3 = nalgebra::Point3<f64>;
pub type Vec3 = nalgebra::Vector3<f64>;
/// A rigid transform. Named by its frames: `world_from_cad`, `T_target_from_source`.
pub type Iso3 = nalgebra::Isometry3<f64>;

/// Axis-aligned bounding box.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Aabb {
    pub min: Point3,
    pub max: Point3,
}

impl Aabb {
    /// The box of a set of points, `None` if empty.
    pub fn from_points<'a>(points: impl IntoIterator<Item = &'a Point3>) -> Option<Aabb> {
        let mut it = points.into_iter();
        let first = *it.next()?;
        let mut b = Aabb {
            min: first,
            max: first,
        };
        for p in it {
            b.grow(p);
        }
        Some(b)
    }
    pub fn grow(&mut self, p: &Point3) {
        for k in 0..3 {
            self.min[k] = self.min[k].min(p[k]);
            self.max[k] = self.max[k].max(p[k]);
        }
    }

    /// [`Aabb::from_points`] of a slice, in parallel chunks for large ones.
    pub fn of_slice(points: &[Point3]) -> Option<Aabb> {
        use rayon::prelude::*;
        // Four independent running boxes per chunk, so the compares pipeline
        // (a single min/max chain is latency bound).
        fn of_chunk(ps: &[Point3]) -> Option<Aabb> {
            let first = *ps.first()?;
            let mut lo = [[first.x, first.y, first.z]; 4];
            let mut hi = lo;
            let mut quads = ps.chunks_exact(4);
            for q in &mut quads {
                for j in 0..4 {
                    let p = &q[j];
                    lo[j][0] = if p.x < lo[j][0] { p.x } else { lo[j][0] };
                    lo[j][1] = if p.y < lo[j][1] { p.y } else { lo[j][1] };
                    lo[j][2] = if p.z < lo[j][2] { p.z } else { lo[j][2] };
                    hi[j][0] = if p.x > hi[j][0] { p.x } else { hi[j][0] };
                    hi[j][1] = if p.y > hi[j][1] { p.y } else { hi[j][1] };
                    hi[j][2] = if p.z > hi[j][2] { p.z } else { hi[j][2] };
                }
            }
            let mut b = Aabb::from_points(quads.remainder()).unwrap_or(Aabb {
                min: first,
                max: first,
            });
            for j in 0..4 {
                b.grow(&Point3::from(lo[j]));
                b.grow(&Point3::from(hi[j]));
            }
            Some(b)
        }
        if points.len() < 65_536 {
            return of_chunk(points);
        }
        points
            .par_chunks(32_768)
            .filter_map(of_chunk)
            .reduce_with(|mut a, b| {
                a.grow(&b.min);
                a.grow(&b.max);
                a
            })
    }
    pub fn extent(&self) -> Vec3 {
        self.max - self.min
    }
    pub fn center(&self) -> Point3 {
        nalgebra::center(&self.min, &self.max)
    }
    pub fn diagonal(&self) -> f64 {
        self.extent().norm()
    }
}

/// A plane `normal · x + offset = 0` with a unit normal.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Plane {
    pub normal: Unit<Vec3>,
    pub offset: f64,
}

impl Plane {
    pub fn from_point_normal(p: &Point3, n: &Vec3) -> Result<Plane> {
        let normal = Unit::try_new(*n, 1e-12)
            .ok_or_else(|| Error::invalid("plane normal has zero length"))?;
        Ok(Plane {
            normal,
            offset: -normal.dot(&p.coords),
        })
    }
    pub fn signed_distance(&self, p: &Point3) -> f64 {
        self.normal.dot(&p.coords) + self.offset
    }
    pub fn project(&self, p: &Point3) -> Point3 {
        p - self.normal.into_inner() * self.signed_distance(p)
    }
    /// A point on the plane (the one closest to the origin).
    pub fn origin(&self) -> Point3 {
        Point3::from(-self.normal.into_inner() * self.offset)
    }
    pub fn flipped(&self) -> Plane {
        Plane {
            normal: -self.normal,
            offset: -self.offset,
        }
    }
    pub fn transformed(&self, t: &Iso3) -> Plane {
        let n = t.rotation * self.normal.into_inner();
        let p = t * self.origin();
        Plane {
            normal: Unit::new_normalize(n),
            offset: -n.dot(&p.coords) / n.norm(),
        }
    }

    /// Least-squares plane through points (PCA: the normal is the direction of
    /// least variance). Errors when there are fewer than 3 points or they are
    /// (nearly) collinear. Returns the plane and the RMS distance of the points.
    pub fn fit(points: &[Point3]) -> Result<(Plane, f64)> {
        if points.len() < 3 {
            return Err(Error::invalid(format!(
                "a plane needs at least 3 points, got {}",
                points.len()
            )));
        }
        let (c, cov) = centroid_and_covariance(points);
        let eig = cov.symmetric_eigen();
        let mut idx = [0usize, 1, 2];
        idx.sort_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
        let (l0, l1, l2) = (
            eig.eigenvalues[idx[0]],
            eig.eigenvalues[idx[1]],
            eig.eigenvalues[idx[2]],
        );
        // Collinear: the middle spread is tiny compared with the largest.
        if l2 <= 0.0 || l1 < 1e-6 * l2 {
            return Err(Error::invalid(
                "points are collinear (or coincide): they do not define a plane",
            ));
        }
        let n = eig.eigenvectors.column(idx[0]).into_owned();
        let plane = Plane::from_point_normal(&c, &n)?;
        Ok((plane, l0.max(0.0).sqrt()))
    }
}

/// Centroid and (population) covariance of a point set.
pub fn centroid_and_covariance(points: &[Point3]) -> (Point3, Matrix3<f64>) {
    let n = points.len().max(1) as f64;
    let c = points.iter().fold(Vec3::zeros(), |a, p| a + p.coords) / n;
    let mut cov = Matrix3::zeros();
    for p in points {
        let d = p.coords - c;
        cov += d * d.transpose();
    }
    (Point3::from(c), cov / n)
}

/// The principal axes of a point set: its centroid, the covariance's
/// eigenvalues (the spreads, largest first) and their eigenvectors, in the
/// same order. The one rule the rigid stage's near-symmetric turns and the
/// principal-axes hypotheses both use.
pub fn principal_frame(points: &[Point3]) -> (Point3, [f64; 3], [Vec3; 3]) {
    let (c, cov) = centroid_and_covariance(points);
    let eig = cov.symmetric_eigen();
    let mut order = [0usize, 1, 2];
    order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
    let vals = order.map(|k| eig.eigenvalues[k]);
    let axes = order.map(|k| eig.eigenvectors.column(k).into_owned());
    (c, vals, axes)
}

/// Weighted least-squares rigid transform `T` minimising `Σ w_i |T·src_i - dst_i|²`
/// (Kabsch / Umeyama without scale). Errors on empty or mismatched input.
pub fn kabsch(src: &[Point3], dst: &[Point3], weights: Option<&[f64]>) -> Result<Iso3> {
    if src.is_empty() || src.len() != dst.len() {
        return Err(Error::invalid(format!(
            "rigid fit needs matching non-empty point lists ({} vs {})",
            src.len(),
            dst.len()
        )));
    }
    let w = |i: usize| weights.map_or(1.0, |w| w[i]);
    let wsum: f64 = (0..src.len()).map(w).sum();
    if wsum <= 0.0 {
        return Err(Error::invalid("rigid fit: weights sum to zero"));
    }
    let cs = (0..src.len()).fold(Vec3::zeros(), |a, i| a + src[i].coords * w(i)) / wsum;
    let cd = (0..src.len()).fold(Vec3::zeros(), |a, i| a + dst[i].coords * w(i)) / wsum;
    let mut h = Matrix3::zeros();
    for i in 0..src.len() {
        h += (src[i].coords - cs) * (dst[i].coords - cd).transpose() * w(i);
    }
    let svd = h.svd(true, true);
    let (Some(u), Some(vt)) = (svd.u, svd.v_t) else {
        return Err(Error::invalid("rigid fit: SVD failed"));
    };
    let mut d = Matrix3::identity();
    if (vt.transpose() * u.transpose()).determinant() < 0.0 {
        d[(2, 2)] = -1.0;
    }
    let r = vt.transpose() * d * u.transpose();
    let rot = nalgebra::Rotation3::from_matrix_unchecked(r);
    let rq = nalgebra::UnitQuaternion::from_rotation_matrix(&rot);
    let t = cd - rq * cs;
    Ok(Iso3::from_parts(t.into(), rq))
}

/// Weighted mean of rigid motions: the normalised quaternion mean of their
/// rotations (signs aligned with the first) and the mean of where they take
/// `centre`. `None` when there is nothing to average.
pub fn mean_motion(motions: &[(Iso3, f64)], centre: &Point3) -> Option<Iso3> {
    let q0 = motions.first()?.0.rotation.into_inner();
    let mut qs = nalgebra::Quaternion::new(0.0, 0.0, 0.0, 0.0);
    let mut at = Vec3::zeros();
    let mut wsum = 0.0;
    for (t, w) in motions {
        let mut q = t.rotation.into_inner();
        if q.coords.dot(&q0.coords) < 0.0 {
            q = -q;
        }
        qs += q * *w;
        at += (t * centre).coords * *w;
        wsum += *w;
    }
    if !(wsum > 0.0 && qs.norm() > 0.0) {
        return None;
    }
    let rot = nalgebra::UnitQuaternion::from_quaternion(qs);
    Some(Iso3::from_parts(
        (at / wsum - rot * centre.coords).into(),
        rot,
    ))
}

/// Row-major 4x4 of a rigid transform (the form written to JSON and job files).
pub fn iso_to_rows(t: &Iso3) -> [[f64; 4]; 4] {
    let m = t.to_homogeneous();
    let mut rows = [[0.0; 4]; 4];
    for (r, row) in rows.iter_mut().enumerate() {
        for (c, v) in row.iter_mut().enumerate() {
            *v = m[(r, c)];
        }
    }
    rows
}

/// Parse a row-major 4x4; the rotation block must be orthonormal (within 1e-6)
/// and the last row `0 0 0 1`.
pub fn iso_from_rows(rows: &[[f64; 4]; 4]) -> Result<Iso3> {
    if rows.iter().flatten().any(|v| !v.is_finite()) {
        return Err(Error::invalid("transform has a non-finite entry"));
    }
    let r = Matrix3::from_fn(|i, j| rows[i][j]);
    let err = rotation_error(rows);
    let det = r.determinant();
    if det < 0.0 {
        return Err(Error::invalid(format!(
            "transform's 3x3 block is a reflection (determinant {det:.3}), not a rotation: one axis is mirrored (a sign flipped in a column)"
        )));
    }
    if err > ROTATION_TOLERANCE {
        // The element that looks wrong: in the row and the column whose
        // length is farthest from 1 (no iteration: a block far from any
        // rotation sends nalgebra's nearest-rotation search into a loop).
        let off = |v: f64| (v - 1.0).abs();
        let row = (0..3)
            .max_by(|&a, &b| off(r.row(a).norm()).total_cmp(&off(r.row(b).norm())))
            .unwrap_or(0);
        let col = (0..3)
            .max_by(|&a, &b| off(r.column(a).norm()).total_cmp(&off(r.column(b).norm())))
            .unwrap_or(0);
        return Err(Error::invalid(format!(
            "transform's 3x3 block is not a rotation: RᵀR differs from the identity by {err:.1e} (up to {ROTATION_TOLERANCE:.0e} is taken and re-orthonormalised); row {}, column {} ({}) looks wrong: that row and that column are the farthest from unit length",
            row + 1,
            col + 1,
            r[(row, col)]
        )));
    }
    if rows[3] != [0.0, 0.0, 0.0, 1.0] {
        return Err(Error::invalid("transform's last row must be 0 0 0 1"));
    }
    let rot = nalgebra::Rotation3::from_matrix(&r);
    let t = Vec3::new(rows[0][3], rows[1][3], rows[2][3]);
    Ok(Iso3::from_parts(
        t.into(),
        nalgebra::UnitQuaternion::from_rotation_matrix(&rot),
    ))
}

/// How far a transform's 3x3 block is from a rotation whose error is
/// taken and re-orthonormalised: 5 decimals (1e-5) pass, a wrong element
/// does not.
pub const ROTATION_TOLERANCE: f64 = 1e-3;

/// Below this a transform is a rotation as written (no note).
pub const ROTATION_EXACT: f64 = 1e-6;

/// The largest entry of `RᵀR - I` of a transform's 3x3 block.
pub fn rotation_error(rows: &[[f64; 4]; 4]) -> f64 {
    let r = Matrix3::from_fn(|i, j| rows[i][j]);
    (r.transpose() * r - Matrix3::identity()).abs().max()
}

/// A note for a transform taken after re-orthonormalising (`None`: exact).
pub fn rotation_note(name: &str, rows: &[[f64; 4]; 4]) -> Option<String> {
    let e = rotation_error(rows);
    (e.is_finite() && e > ROTATION_EXACT && e <= ROTATION_TOLERANCE).then(|| {
        format!(
            "{name}: its 3x3 block is a rotation to {e:.1e} (rounded entries?); re-orthonormalised"
        )
    })
}

/// Two unit vectors orthogonal to `n` and each other (a frame in a plane).
pub fn plane_basis(n: &Vec3) -> (Vec3, Vec3) {
    let a = if n.x.abs() < 0.9 {
        Vec3::x()
    } else {
        Vec3::y()
    };
    let u = n.cross(&a).normalize();
    let v = n.cross(&u);
    (u, v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kabsch_recovers_known_transform_both_ways() {
        let t = Iso3::new(Vec3::new(10.0, -5.0, 3.0), Vec3::new(0.3, -0.2, 1.1));
        let src: Vec<Point3> = (0..50)
            .map(|i| {
                let f = i as f64;
                Point3::new(f.sin() * 40.0, (f * 0.7).cos() * 30.0, f * 0.5)
            })
            .collect();
        let dst: Vec<Point3> = src.iter().map(|p| t * p).collect();
        let est = kabsch(&src, &dst, None).unwrap();
        assert!((est.to_homogeneous() - t.to_homogeneous()).abs().max() < 1e-9);
        let inv = kabsch(&dst, &src, None).unwrap();
        assert!(
            (inv.to_homogeneous() - t.inverse().to_homogeneous())
                .abs()
                .max()
                < 1e-9
        );
        assert!(kabsch(&src[..2], &dst, None).is_err());
    }

    #[test]
    fn plane_fit_and_degenerate_cases() {
        let pts: Vec<Point3> = (0..20)
            .map(|i| {
                let (x, y) = ((i % 5) as f64 * 3.0, (i / 5) as f64 * 2.0);
                Point3::new(x, y, 0.5 * x - 0.25 * y + 7.0)
            })
            .collect();
        let (pl, rms) = Plane::fit(&pts).unwrap();
        assert!(rms < 1e-6);
        for p in &pts {
            assert!(pl.signed_distance(p).abs() < 1e-9);
        }
        let line: Vec<Point3> = (0..5)
            .map(|i| Point3::new(i as f64, 2.0 * i as f64, 0.0))
            .collect();
        assert!(Plane::fit(&line).is_err());
        assert!(Plane::fit(&pts[..2]).is_err());
    }

    #[test]
    fn rows_round_trip_and_reject_non_rotations() {
        let t = Iso3::new(Vec3::new(1.0, 2.0, 3.0), Vec3::new(0.1, 0.2, -0.3));
        let back = iso_from_rows(&iso_to_rows(&t)).unwrap();
        assert!((back.to_homogeneous() - t.to_homogeneous()).abs().max() < 1e-12);
        let mut bad = iso_to_rows(&t);
        bad[0][0] *= 2.0;
        assert!(iso_from_rows(&bad).is_err());
        let mut nan = iso_to_rows(&t);
        nan[1][3] = f64::NAN;
        assert!(iso_from_rows(&nan).is_err());
    }

    #[test]
    fn a_matrix_written_to_5_decimals_is_taken_and_a_wrong_element_named() {
        // Before: 5 decimals (error ~1e-5) were refused as "not a rotation"
        // with neither the error's size nor the element.
        let t = Iso3::new(Vec3::new(10.0, 20.0, 30.0), Vec3::new(0.4, -0.7, 1.3));
        let mut rows = iso_to_rows(&t);
        for r in rows.iter_mut().take(3) {
            for v in r.iter_mut().take(3) {
                *v = (*v * 1e5).round() / 1e5;
            }
        }
        let e = rotation_error(&rows);
        assert!(e > ROTATION_EXACT && e < ROTATION_TOLERANCE, "{e}");
        let back = iso_from_rows(&rows).unwrap();
        assert!((back.to_homogeneous() - t.to_homogeneous()).abs().max() < 1e-4);
        assert!(rotation_note("T_robot_from_scan", &rows)
            .unwrap()
            .contains("re-orthonormalised"));
        assert!(rotation_note("T", &iso_to_rows(&t)).is_none());
        // A typo in one element: its size and the element in the message.
        let mut typo = iso_to_rows(&t);
        typo[1][2] += 0.3;
        let m = iso_from_rows(&typo).err().unwrap().to_string();
        assert!(
            m.contains("row 2, column 3") && m.contains("differs"),
            "{m}"
        );
        let mut flip = iso_to_rows(&t);
        for r in flip.iter_mut().take(3) {
            r[0] = -r[0];
        }
        assert!(iso_from_rows(&flip)
            .err()
            .unwrap()
            .to_string()
            .contains("reflection"));
    }

    #[test]
    fn plane_transform() {
        let pl = Plane::from_point_normal(&Point3::new(0.0, 0.0, 5.0), &Vec3::z()).unwrap();
        let t = Iso3::new(Vec3::new(0.0, 0.0, 2.0), Vec3::new(0.0, 0.0, 0.7));
        let p2 = pl.transformed(&t);
        assert!(p2.signed_distance(&Point3::new(3.0, 4.0, 7.0)).abs() < 1e-12);
    }
}

/// The rigid transform taking `moving` onto `fixed` (pairs in order, as an
/// operator picks corresponding points in two views) and its RMS residual,
/// mm: at least 3 pairs, not collinear; the message says what is wrong.
pub fn rigid_from_pairs(
    moving: &[Point3],
    fixed: &[Point3],
) -> std::result::Result<(Iso3, f64), String> {
    let n = moving.len().min(fixed.len());
    if n < 3 {
        return Err(format!("need 3 or more pairs, have {n}"));
    }
    if moving.len() != fixed.len() {
        return Err(format!(
            "{} point(s) on the fixed view but {} on the moving one: pick them in pairs",
            fixed.len(),
            moving.len()
        ));
    }
    let spread = |p: &[Point3]| {
        let c = p
            .iter()
            .fold(nalgebra::Vector3::zeros(), |s, q| s + q.coords)
            / p.len() as f64;
        let mut cov = nalgebra::Matrix3::zeros();
        for q in p {
            let d = q.coords - c;
            cov += d * d.transpose();
        }
        let mut e: Vec<f64> = cov.symmetric_eigenvalues().iter().copied().collect();
        e.sort_by(|a, b| b.total_cmp(a));
        e
    };
    for (p, what) in [(moving, "moving"), (fixed, "fixed")] {
        let e = spread(p);
        if e[1] <= 1e-6 * e[0].max(1e-12) {
            return Err(format!(
                "the points on the {what} view are (nearly) collinear: pick them spread out"
            ));
        }
    }
    let t = kabsch(moving, fixed, None).map_err(|e| e.to_string())?;
    let rms = (moving
        .iter()
        .zip(fixed)
        .map(|(m, f)| (t * m - f).norm_squared())
        .sum::<f64>()
        / n as f64)
        .sqrt();
    Ok((t, rms))
}

#[cfg(test)]
mod pair_tests {
    use super::*;

    #[test]
    fn rigid_from_picked_pairs() {
        let t = Iso3::new(Vec3::new(5.0, -3.0, 2.0), Vec3::new(0.1, -0.2, 0.3));
        let moving = [
            Point3::new(0.0, 0.0, 0.0),
            Point3::new(100.0, 0.0, 0.0),
            Point3::new(0.0, 60.0, 0.0),
            Point3::new(30.0, 20.0, 40.0),
        ];
        let fixed: Vec<Point3> = moving.iter().map(|p| t * p).collect();
        let (got, rms) = rigid_from_pairs(&moving, &fixed).unwrap();
        assert!(rms < 1e-9);
        for p in &moving {
            assert!((got * p - t * p).norm() < 1e-9);
        }
        assert!(rigid_from_pairs(&moving[..2], &fixed[..2])
            .unwrap_err()
            .contains("3 or more"));
        assert!(rigid_from_pairs(&moving, &fixed[..3])
            .unwrap_err()
            .contains("in pairs"));
        let line: Vec<Point3> = (0..4).map(|k| Point3::new(k as f64, 0.0, 0.0)).collect();
        assert!(rigid_from_pairs(&line, &fixed)
            .unwrap_err()
            .contains("collinear"));
    }
}
