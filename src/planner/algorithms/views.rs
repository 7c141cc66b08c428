//! Each view's placement error, measured against the tolerance model.
//!
//! A multi-view scan whose views were stitched with errors shows the part
//! in pieces, each moved rigidly. Where such a piece asks for a shape the
//! tolerances do not allow, the deformation cannot be the explanation; the
//! view's placement can. Against the nominal alone a view's placement and
//! the part's dimensions are confounded (a view that sees one end of the
//! part moves with the length), so the views are placed on the tolerance
//! model's own shapes: the nominal stretched along each toleranced
//! dimension about the centre of its extent (the variants' stretch of
//! Kuss 2016, here with a continuous strain inside the band). One joint
//! least-squares fit of every view's rigid motion and the strains: the
//! strains are shared by all views, so each view's motion is pinned by its
//! data and the others' (the top of a part that every view sees, the walls
//! two views see), and a view that sees only one end of a dimension cannot
//! take that dimension with it.
//!
//! The motions are then taken relative to their weighted mean: a motion
//! shared by every view is where the part is, which the scan cannot tell
//! apart from the views (the located pose already holds the best estimate).

use crate::planner::core::error::{Error, Result};
use crate::planner::core::progress::{Progress, Stage};
use crate::planner::geometry::math::{Iso3, Point3, Vec3};
use crate::planner::geometry::spatial::KdTree;
use crate::planner::model::tolerance::ToleranceSpec;
use nalgebra::{DMatrix, DVector, Translation3, UnitQuaternion};
use rayon::prelude::*;
use serde::Serialize;

/// Views with fewer points than this keep their placement.
pub const MIN_VIEW_POINTS: usize = 50;
/// Whether [`place_views`] has views to place: two or more of
/// [`MIN_VIEW_POINTS`] or more (`views[i]` the view of point `i`).
pub fn placeable(views: &[u32]) -> bool {
    crate::planner::geometry::cloud::view_groups(views)
        .iter()
        .filter(|(_, idx)| idx.len() >= MIN_VIEW_POINTS)
        .count()
        >= 2
}

/// At most this many points of each view enter the fit (evenly strided).
const MAX_POINTS_PER_VIEW: usize = 6000;
/// Gauss-Newton iterations, at most.
const MAX_ITERATIONS: usize = 40;

/// One view's estimated placement error.
#[derive(Debug, Clone, Serialize)]
pub struct ViewCorrection {
    pub view: u32,
    /// Points of the view the fit used.
    pub points: usize,
    /// The correction (part frame) applied to the view's points.
    #[serde(rename = "T_correction")]
    pub correction: Iso3,
    pub rotation_deg: f64,
    /// The largest move it makes of the view's points, mm.
    pub max_move_mm: f64,
    /// RMS point-to-plane residual of the view's inliers after the fit, mm.
    pub residual_rms_mm: f64,
}

/// The fit's result.
#[derive(Debug, Clone, Serialize)]
pub struct ViewFit {
    pub views: Vec<ViewCorrection>,
    /// The strain `(w - w_nominal) / w_nominal` of each toleranced
    /// dimension at the fit, by name.
    pub strains: Vec<(String, f64)>,
    pub iterations: usize,
    /// Inliers (Tukey weight > 0) in the last iteration, of the points used.
    pub inliers: usize,
    pub used: usize,
}

impl ViewFit {
    /// Points and normals moved by their views' corrections (`views[i]` the
    /// view of point `i`).
    pub fn place(
        &self,
        points: &[Point3],
        normals: &[Vec3],
        views: impl Iterator<Item = u32>,
    ) -> (Vec<Point3>, Vec<Vec3>) {
        points
            .iter()
            .zip(normals)
            .zip(views)
            .map(|((q, n), v)| {
                let t = self.correction(v);
                (t * q, t.rotation * n)
            })
            .unzip()
    }
    /// One line for the app and the CLI: how far the views were moved.
    pub fn summary(&self) -> String {
        let worst = self.views.iter().map(|v| v.max_move_mm).fold(0.0, f64::max);
        let strains: Vec<String> = self
            .strains
            .iter()
            .map(|(n, s)| format!("{n} {:+.2} %", 100.0 * s))
            .collect();
        format!(
            "{} views placed on the tolerance model (moved by up to {worst:.2} mm; strains {})",
            self.views.len(),
            if strains.is_empty() {
                "none".to_string()
            } else {
                strains.join(", ")
            }
        )
    }
    pub fn correction(&self, view: u32) -> Iso3 {
        self.views
            .iter()
            .find(|v| v.view == view)
            .map_or_else(Iso3::identity, |v| v.correction)
    }
}

fn tukey(e: f64, c: f64) -> f64 {
    if e >= c {
        0.0
    } else {
        let u = e / c;
        (1.0 - u * u) * (1.0 - u * u)
    }
}

/// Places every view of `points` (part frame; `views[i]` the view of point
/// `i`) on the tolerance model: the nominal `reference` (samples and
/// normals, part frame) stretched along `spec`'s dimensions. Needs two or
/// more views of [`MIN_VIEW_POINTS`] or more; views with fewer keep the identity.
pub fn place_views(
    reference: (&[Point3], &[Vec3]),
    spec: &ToleranceSpec,
    points: &[Point3],
    normals: &[Vec3],
    views: &[u32],
    progress: &Progress,
) -> Result<ViewFit> {
    let (rp, rn) = reference;
    if rp.is_empty() || rn.len() != rp.len() {
        return Err(Error::invalid(
            "view placement: the CAD reference cloud is empty or has no normals",
        ));
    }
    if views.len() != points.len() || normals.len() != points.len() {
        return Err(Error::invalid(format!(
            "view placement: {} points, {} normals, {} view labels",
            points.len(),
            normals.len(),
            views.len()
        )));
    }
    let groups = crate::planner::geometry::cloud::view_groups(views);
    let fitted = fitted_views(&groups)?;
    let model = Strains::of(spec);
    let (nd, nv) = (model.dims.len(), fitted.len());
    let np = 6 * nv + nd;
    // Nearest neighbours are searched in the nominal: a point q of the
    // stretched model's space maps back by the inverse stretch (the
    // dimensions are orthogonal, so the stretch is one affine map).
    let tree = KdTree::new(rp);
    let mut poses = vec![Iso3::identity(); nv];
    let mut k = vec![0.0; nd];
    let mut iterations = 0;
    let mut inliers = 0;
    let mut residuals = vec![(0.0, 0usize); nv];
    for it in 0..MAX_ITERATIONS {
        progress.check()?;
        iterations = it + 1;
        // Wide at first (views may be several mm off), then tight.
        let c = if it < 5 { 6.0 } else { 2.5 };
        let mut h = DMatrix::<f64>::zeros(np, np);
        let mut g = DVector::<f64>::zeros(np);
        inliers = 0;
        for (vi, (_, _, idx)) in fitted.iter().enumerate() {
            let rows = model.rows(&poses[vi], &k, (points, normals), idx, (rp, rn), &tree, c);
            residuals[vi] = accumulate(&mut h, &mut g, &rows, 6 * vi, 6 * nv);
            inliers += rows.len();
        }
        // A little damping keeps directions no data constrains (a strain no
        // view sees, a rotation about a symmetric face) where they are.
        let trace = (0..np).map(|i| h[(i, i)]).sum::<f64>() / np as f64;
        for i in 0..np {
            h[(i, i)] += 1e-6 * trace.max(1e-12);
        }
        let Some(step) = h.cholesky().map(|ch| ch.solve(&(-g))) else {
            return Err(Error::invalid(
                "view placement: the views' fit is singular (too few correspondences with the CAD)",
            ));
        };
        let largest = model.apply(&step, &mut poses, &mut k);
        progress.report(
            Stage::Deform,
            0.5,
            &format!("placing the views on the tolerance model: iteration {iterations}"),
        );
        if it >= 5 && largest < 1e-4 {
            break;
        }
    }
    Ok(ViewFit {
        views: relative_to_mean(points, &fitted, &poses, &residuals),
        strains: model
            .dims
            .iter()
            .zip(&k)
            .map(|((n, ..), s)| (n.clone(), *s))
            .collect(),
        iterations,
        inliers,
        used: fitted.iter().map(|(_, _, i)| i.len()).sum(),
    })
}

/// A view in the fit: its label, all its points, and at most
/// `MAX_POINTS_PER_VIEW` of them, evenly strided, for the fit.
type FittedView<'a> = (u32, &'a [usize], Vec<usize>);

/// The views that take part (`MIN_VIEW_POINTS` points or more); an error
/// where fewer than two do.
fn fitted_views(groups: &[(u32, Vec<usize>)]) -> Result<Vec<FittedView<'_>>> {
    let fitted: Vec<FittedView> = groups
        .iter()
        .filter(|(_, idx)| idx.len() >= MIN_VIEW_POINTS)
        .map(|(v, idx)| {
            let step = idx.len().div_ceil(MAX_POINTS_PER_VIEW);
            (*v, &idx[..], idx.iter().step_by(step).copied().collect())
        })
        .collect();
    if fitted.len() < 2 {
        return Err(Error::invalid(format!(
            "view placement needs two or more views of {MIN_VIEW_POINTS} points or more ({} of {} views have them)",
            fitted.len(),
            groups.len()
        )));
    }
    Ok(fitted)
}

/// One point's row: the Jacobian's pose part (ω, t) and strain part, the
/// residual and its weight.
type Row = (nalgebra::Vector6<f64>, Vec<f64>, f64, f64);

/// The nominal stretched along each toleranced dimension about its
/// extent's centre: per dimension its name, unit direction, centre and
/// strain band (lower, upper).
struct Strains {
    dims: Vec<(String, Vec3, f64, f64, f64)>,
}

impl Strains {
    fn of(spec: &ToleranceSpec) -> Self {
        let dims = spec
            .dimensions
            .iter()
            .map(|d| {
                (
                    d.name.clone(),
                    d.unit_direction(),
                    d.center_mm(),
                    d.lower_mm / d.nominal_mm,
                    d.upper_mm / d.nominal_mm,
                )
            })
            .collect();
        Strains { dims }
    }

    fn stretch(&self, k: &[f64], x: &Point3) -> Point3 {
        self.dims.iter().zip(k).fold(*x, |q, ((_, a, c, _, _), s)| {
            q + a * (s * (a.dot(&x.coords) - c))
        })
    }

    fn unstretch(&self, k: &[f64], q: &Point3) -> Point3 {
        self.dims.iter().zip(k).fold(*q, |p, ((_, a, c, _, _), s)| {
            let u = a.dot(&q.coords);
            // u' = u + s (u - c)  =>  u = (u' + s c) / (1 + s).
            p + a * ((u + s * c) / (1.0 + s) - u)
        })
    }

    fn stretch_normal(&self, k: &[f64], n: &Vec3) -> Vec3 {
        let m = self.dims.iter().zip(k).fold(*n, |m, ((_, a, _, _, _), s)| {
            m - a * (s / (1.0 + s) * a.dot(&m))
        });
        m.try_normalize(1e-12).unwrap_or(*n)
    }

    /// The point-to-plane rows of one view's points `idx` (moved by `pose`)
    /// against the stretched nominal, Tukey-weighted at `c` mm; normals more
    /// than 45° apart reject a pair.
    #[allow(clippy::too_many_arguments)]
    fn rows(
        &self,
        pose: &Iso3,
        k: &[f64],
        (points, normals): (&[Point3], &[Vec3]),
        idx: &[usize],
        (rp, rn): (&[Point3], &[Vec3]),
        tree: &KdTree,
        c: f64,
    ) -> Vec<Row> {
        let cos_max = 45f64.to_radians().cos();
        idx.par_iter()
            .with_min_len(256)
            .filter_map(|&i| {
                let q = pose * points[i];
                let nq = pose.rotation * normals[i];
                let nb = tree.nearest_within(&self.unstretch(k, &q), c)?;
                let x = rp[nb.index];
                let m = self.stretch(k, &x);
                let n = self.stretch_normal(k, &rn[nb.index]);
                if n.dot(&nq) < cos_max {
                    return None;
                }
                let r = n.dot(&(q - m));
                let w = tukey(r.abs(), c);
                if w <= 0.0 {
                    return None;
                }
                // d r / d (omega, t) of q' = exp(xi) q: (q x n, n).
                let qn = q.coords.cross(&n);
                let jp = nalgebra::Vector6::new(qn.x, qn.y, qn.z, n.x, n.y, n.z);
                // d r / d s_d = -n . a_d (a_d . x - c_d).
                let js: Vec<f64> = self
                    .dims
                    .iter()
                    .map(|(_, a, cd, _, _)| -n.dot(a) * (a.dot(&x.coords) - cd))
                    .collect();
                Some((jp, js, r, w))
            })
            .collect()
    }

    /// Applies a Gauss–Newton step to the views' poses and the strains
    /// (each kept inside its band); returns the step's size (mm, with
    /// rotations at 100 mm and strains times 100).
    fn apply(&self, step: &DVector<f64>, poses: &mut [Iso3], k: &mut [f64]) -> f64 {
        let nv = poses.len();
        let mut largest: f64 = 0.0;
        for (vi, pose) in poses.iter_mut().enumerate() {
            let o = 6 * vi;
            let w = Vec3::new(step[o], step[o + 1], step[o + 2]);
            let t = Vec3::new(step[o + 3], step[o + 4], step[o + 5]);
            let d = Iso3::from_parts(Translation3::from(t), UnitQuaternion::from_scaled_axis(w));
            *pose = d * *pose;
            largest = largest.max(t.norm() + w.norm() * 100.0);
        }
        for (d, (_, _, _, lo, hi)) in self.dims.iter().enumerate() {
            let s = (k[d] + step[6 * nv + d]).clamp(*lo, *hi);
            largest = largest.max((s - k[d]).abs() * 100.0);
            k[d] = s;
        }
        largest
    }
}

/// Adds one view's rows to the normal equations (its pose block at `o`,
/// the strains at `os`); returns the view's squared residual sum and row
/// count.
fn accumulate(
    h: &mut DMatrix<f64>,
    g: &mut DVector<f64>,
    rows: &[Row],
    o: usize,
    os: usize,
) -> (f64, usize) {
    let mut sq = 0.0;
    for (jp, js, r, w) in rows {
        for a in 0..6 {
            g[o + a] += w * jp[a] * r;
            for b in 0..6 {
                h[(o + a, o + b)] += w * jp[a] * jp[b];
            }
            for (d, s) in js.iter().enumerate() {
                h[(o + a, os + d)] += w * jp[a] * s;
                h[(os + d, o + a)] += w * jp[a] * s;
            }
        }
        for (d, s) in js.iter().enumerate() {
            g[os + d] += w * s * r;
            for (e, t) in js.iter().enumerate() {
                h[(os + d, os + e)] += w * s * t;
            }
        }
        sq += r * r;
    }
    (sq, rows.len())
}

/// Each view's correction relative to the views' mean placement (a motion
/// every view shares cannot be seen in the scan).
fn relative_to_mean(
    points: &[Point3],
    fitted: &[FittedView],
    poses: &[Iso3],
    residuals: &[(f64, usize)],
) -> Vec<ViewCorrection> {
    let centre = crate::planner::geometry::math::Aabb::of_slice(points)
        .map_or_else(Point3::origin, |b| b.center());
    let motions: Vec<(Iso3, f64)> = poses
        .iter()
        .zip(fitted)
        .map(|(t, (_, _, idx))| (*t, idx.len() as f64))
        .collect();
    let inv = crate::planner::geometry::math::mean_motion(&motions, &centre)
        .map_or_else(Iso3::identity, |m| m.inverse());
    fitted
        .iter()
        .zip(poses)
        .zip(residuals)
        .map(|(((v, all, idx), t), (sq, n))| {
            let corr = inv * t;
            let max_move_mm = all
                .iter()
                .map(|&i| (corr * points[i] - points[i]).norm())
                .fold(0.0, f64::max);
            ViewCorrection {
                view: *v,
                points: idx.len(),
                correction: corr,
                rotation_deg: corr.rotation.angle().to_degrees(),
                max_move_mm,
                residual_rms_mm: (sq / (*n).max(1) as f64).sqrt(),
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planner::core::rng::Rng;
    use crate::planner::model::tolerance::Dimension;

    /// A domed block (the dome's slope pins each view along the surface),
    /// 120 x 80 mm, walls 30 mm high, sampled every `h` mm: points and
    /// outward normals, each tagged with the face it lies on (0 top, 1 +x,
    /// 2 -x, 3 +y, 4 -y).
    fn domed_block(h: f64) -> Vec<(Point3, Vec3, usize)> {
        let (a, b, r) = (60.0, 40.0, 150.0);
        let top = |x: f64, y: f64| 30.0 - (x * x + y * y) / (2.0 * r);
        let mut out = Vec::new();
        let n = |lo: f64, hi: f64| ((hi - lo) / h).round() as usize;
        for i in 0..=n(-a, a) {
            for j in 0..=n(-b, b) {
                let (x, y) = (-a + i as f64 * h, -b + j as f64 * h);
                let nrm = Vec3::new(x / r, y / r, 1.0).normalize();
                out.push((Point3::new(x, y, top(x, y)), nrm, 0));
            }
        }
        // (face, normal, the wall's half-length along it)
        let walls = [
            (1, Vec3::x(), b),
            (2, -Vec3::x(), b),
            (3, Vec3::y(), a),
            (4, -Vec3::y(), a),
        ];
        for (face, nrm, half) in walls {
            for i in 0..=n(-half, half) {
                let t = -half + i as f64 * h;
                let (x, y) = if face <= 2 {
                    (nrm.x * a, t)
                } else {
                    (t, nrm.y * b)
                };
                for k in 0..n(0.0, top(x, y) - 1.0) {
                    out.push((Point3::new(x, y, k as f64 * h), nrm, face));
                }
            }
        }
        out
    }

    fn dim(name: &str, dir: [f64; 3], half: f64) -> Dimension {
        Dimension {
            name: name.into(),
            direction: dir,
            extent_mm: [-half, half],
            nominal_mm: 2.0 * half,
            lower_mm: -0.03 * 2.0 * half,
            upper_mm: 0.03 * 2.0 * half,
            levels: 5,
        }
    }

    /// Four oblique views, each seeing the top and two adjacent walls of a
    /// block 2 % long and 1 % narrow, each misplaced by a known 1.5 mm /
    /// 0.8°: the fit finds the strains and, relative to one another, the
    /// views' placements.
    #[test]
    fn views_misplaced_on_a_stretched_part_are_placed_back() {
        let reference = domed_block(1.0);
        let (rp, rn): (Vec<Point3>, Vec<Vec3>) = reference.iter().map(|(p, n, _)| (*p, *n)).unzip();
        let spec = ToleranceSpec {
            dimensions: vec![
                dim("length", [1.0, 0.0, 0.0], 60.0),
                dim("width", [0.0, 1.0, 0.0], 40.0),
            ],
            profile_mm: 0.5,
        };
        let (sx, sy) = (0.02, -0.01);
        let real = |p: &Point3| Point3::new(p.x * (1.0 + sx), p.y * (1.0 + sy), p.z);
        let real_n = |n: &Vec3| Vec3::new(n.x / (1.0 + sx), n.y / (1.0 + sy), n.z).normalize();
        // View k sees the top and walls (faces) k and k+1 round the part.
        let walls = [[1, 3], [3, 2], [2, 4], [4, 1]];
        let mut rng = Rng::new(7);
        let mut errors = Vec::new();
        let (mut pts, mut nrm, mut views) = (Vec::new(), Vec::new(), Vec::new());
        let data = domed_block(1.3);
        for (k, w) in walls.iter().enumerate() {
            let axis =
                nalgebra::Unit::new_normalize(Vec3::new(rng.normal(), rng.normal(), rng.normal()));
            let dir = Vec3::new(rng.normal(), rng.normal(), rng.normal()).normalize();
            let e = Iso3::from_parts(
                Translation3::from(dir * 1.5),
                UnitQuaternion::from_axis_angle(&axis, 0.8f64.to_radians()),
            );
            errors.push(e);
            for (p, n, f) in &data {
                if *f == 0 || w.contains(f) {
                    let noise = Vec3::new(rng.normal(), rng.normal(), rng.normal()) * 0.03;
                    pts.push(e * (real(p) + noise));
                    nrm.push(e.rotation * real_n(n));
                    views.push(k as u32);
                }
            }
        }
        let fit = place_views((&rp, &rn), &spec, &pts, &nrm, &views, &Progress::none()).unwrap();
        let strain = |name: &str| fit.strains.iter().find(|(n, _)| n == name).unwrap().1;
        assert!((strain("length") - sx).abs() < 1e-3, "{:?}", fit.strains);
        assert!((strain("width") - sy).abs() < 1e-3, "{:?}", fit.strains);
        // C_k E_k is the same motion for every view (the views agree with
        // one another); measured on the part's points.
        let g = fit.correction(0) * errors[0];
        let mut worst: f64 = 0.0;
        let mut applied: f64 = 0.0;
        for (k, e) in errors.iter().enumerate() {
            let ck = fit.correction(k as u32) * e;
            for p in rp.iter().step_by(50) {
                worst = worst.max((ck * p - g * p).norm());
                applied = applied.max((e * p - errors[0] * p).norm());
            }
        }
        assert!(applied > 2.0, "{applied}");
        assert!(
            worst < 0.05,
            "views disagree by {worst} mm after the fit (by {applied} before)"
        );
        // The mean correction is the identity (the views' mean placement kept).
        let motions: Vec<(Iso3, f64)> = fit
            .views
            .iter()
            .map(|v| (v.correction, v.points as f64))
            .collect();
        let centre = crate::planner::geometry::math::Aabb::of_slice(&pts)
            .unwrap()
            .center();
        let mean = crate::planner::geometry::math::mean_motion(&motions, &centre).unwrap();
        assert!(mean.translation.vector.norm() < 1e-6 && mean.rotation.angle() < 1e-8);
    }

    #[test]
    fn a_single_view_or_mismatched_labels_are_errors() {
        let reference = domed_block(2.0);
        let (rp, rn): (Vec<Point3>, Vec<Vec3>) = reference.iter().map(|(p, n, _)| (*p, *n)).unzip();
        let spec = ToleranceSpec::uniform(0.5);
        let views = vec![0u32; rp.len()];
        let e = place_views((&rp, &rn), &spec, &rp, &rn, &views, &Progress::none()).unwrap_err();
        assert!(e.to_string().contains("two or more views"), "{e}");
        let e =
            place_views((&rp, &rn), &spec, &rp, &rn, &views[1..], &Progress::none()).unwrap_err();
        assert!(e.to_string().contains("view labels"), "{e}");
    }
}
