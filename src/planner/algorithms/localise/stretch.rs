//! The pose of a part that is not its nominal size (issue 38). A rigid fit
//! of the nominal CAD to a part 2 % long lands where the scan's share of
//! each end pulls it: on part 42400 (306 mm, 2.3 % long) 10 mm off along its
//! length with an inlier RMSE of 1.4 mm; on weld shape 2 tilted 0.7°. The
//! drawing allows that size, and Kuss et al. (2016) match the scan to CAD
//! variants of the allowed dimensions for it. Here the variants are
//! continuous: a point-to-plane fit of the pose together with one uniform
//! strain along each toleranced dimension (the variant stretch of
//! [`crate::planner::algorithms::variants::Stretch`], anchored at the centre
//! of the dimension's extent), each strain kept within its tolerance. The
//! pose then handed on is that fit's stretched CAD placed by its own
//! least-squares rigid fit to the nominal (the part's best-fit placement,
//! the frame the tolerances bound the shape about): the stretch's
//! displacements are left to the deformation, centred, as the part's own
//! are.

use crate::planner::core::error::Result;
use crate::planner::geometry::math::{kabsch, Iso3, Point3, Vec3};
use crate::planner::geometry::spatial::KdTree;
use crate::planner::model::tolerance::ToleranceSpec;
use nalgebra::{DMatrix, DVector, Translation3, UnitQuaternion};
use rayon::prelude::*;
use serde::Serialize;

/// What the stretched fit found and did to the pose.
#[derive(Debug, Clone, Serialize)]
pub struct StretchFit {
    /// Per toleranced dimension: its name and the fitted strain, %.
    pub strain_pct: Vec<(String, f64)>,
    /// Dimensions whose strain ended at its tolerance.
    pub at_tolerance: Vec<String>,
    /// Point-to-plane RMS of the correspondences at the rigid pose and at
    /// the stretched fit, mm.
    pub rigid_rms_mm: f64,
    pub stretched_rms_mm: f64,
    pub correspondences: usize,
    pub iterations: usize,
    /// How far the pose handed on lies from the rigid one: its largest
    /// move of a CAD point, mm, and its turn, degrees.
    pub moved_mm: f64,
    pub turned_deg: f64,
}

/// The fit's limits: the correspondence gate and the robust kernel, mm,
/// and the normals' largest disagreement, degrees.
#[derive(Debug, Clone, Copy)]
pub struct StretchParams {
    pub max_correspondence_mm: f64,
    pub tukey_mm: f64,
    pub max_normal_angle_deg: f64,
}

const MAX_ITERATIONS: usize = 50;
/// At most this many scan points enter the fit (an even stride).
const MAX_POINTS: usize = 40_000;

struct Axis {
    dir: Vec3,
    centre: f64,
    lo: f64,
    hi: f64,
}

impl Axis {
    fn moved(&self, c: &Point3, s: f64) -> Vec3 {
        self.dir * (s * (self.dir.dot(&c.coords) - self.centre))
    }
}

fn stretched(cad: &[Point3], axes: &[Axis], s: &[f64]) -> Vec<Point3> {
    cad.par_iter()
        .map(|c| {
            axes.iter()
                .zip(s)
                .fold(*c, |q, (a, si)| q + a.moved(c, *si))
        })
        .collect()
}

/// One Gauss–Newton system: `(H, b, rms, count)` over the correspondences.
fn system(
    scan: &[(Point3, Vec3)],
    t: &Iso3,
    (cad, normals, moved_cad): (&[Point3], &[Vec3], &[Point3]),
    axes: &[Axis],
    p: &StretchParams,
) -> (DMatrix<f64>, DVector<f64>, f64, usize) {
    let tree = KdTree::new(moved_cad);
    let m = 6 + axes.len();
    let cos = p.max_normal_angle_deg.to_radians().cos();
    let rows: Vec<(Vec<f64>, f64, f64)> = scan
        .par_iter()
        .filter_map(|(q, nq)| {
            let x = t * q;
            let nb = tree.nearest(&x)?;
            if nb.dist > p.max_correspondence_mm {
                return None;
            }
            let n = normals[nb.index];
            if (t.rotation * nq).dot(&n).abs() < cos {
                return None;
            }
            let e = n.dot(&(x - moved_cad[nb.index]));
            let r = e / p.tukey_mm;
            if r.abs() >= 1.0 {
                return None;
            }
            let w = (1.0 - r * r).powi(2);
            let c = cad[nb.index];
            let xn = x.coords.cross(&n);
            let mut j = vec![xn.x, xn.y, xn.z, n.x, n.y, n.z];
            j.extend(
                axes.iter()
                    .map(|a| -n.dot(&a.dir) * (a.dir.dot(&c.coords) - a.centre)),
            );
            Some((j, e, w))
        })
        .collect();
    let mut h = DMatrix::zeros(m, m);
    let mut b = DVector::zeros(m);
    let (mut sq, mut ws) = (0.0, 0.0);
    for (j, e, w) in &rows {
        let jv = DVector::from_column_slice(j);
        h += &jv * jv.transpose() * *w;
        b += &jv * (*e * *w);
        sq += e * e * w;
        ws += w;
    }
    let rms = if ws > 0.0 { (sq / ws).sqrt() } else { f64::NAN };
    (h, b, rms, rows.len())
}

/// The stretched fit from `t_part_from_robot` (the scan, robot frame, and
/// the CAD's cloud with its normals, part frame), and the pose to hand on
/// (`None`: the spec has no dimensions, or too few correspondences).
pub fn refine(
    scan: (&[Point3], &[Vec3]),
    cad: (&[Point3], &[Vec3]),
    t_part_from_robot: &Iso3,
    spec: &ToleranceSpec,
    p: &StretchParams,
) -> Result<Option<(Iso3, StretchFit)>> {
    let axes: Vec<Axis> = spec
        .dimensions
        .iter()
        .map(|d| Axis {
            dir: d.unit_direction(),
            centre: d.center_mm(),
            lo: d.lower_mm / d.nominal_mm,
            hi: d.upper_mm / d.nominal_mm,
        })
        .collect();
    let (cad_pts, cad_n) = cad;
    if axes.is_empty() || cad_pts.len() < 100 || scan.0.len() < 100 {
        return Ok(None);
    }
    let stride = scan.0.len().div_ceil(MAX_POINTS).max(1);
    let pairs: Vec<(Point3, Vec3)> = scan
        .0
        .iter()
        .zip(scan.1)
        .step_by(stride)
        .map(|(q, n)| (*q, *n))
        .collect();
    let mut t = *t_part_from_robot;
    let mut s = vec![0.0; axes.len()];
    let (mut first_rms, mut rms, mut count, mut iterations) = (f64::NAN, f64::NAN, 0, 0);
    for it in 0..MAX_ITERATIONS {
        let moved = stretched(cad_pts, &axes, &s);
        let (h, b, r, k) = system(&pairs, &t, (cad_pts, cad_n, &moved), &axes, p);
        if it == 0 {
            first_rms = r;
        }
        (rms, count, iterations) = (r, k, it + 1);
        if k < 100 {
            return Ok(None);
        }
        let damp = DMatrix::identity(h.nrows(), h.ncols()) * (1e-9 * h.trace().max(1.0));
        let Some(dx) = (h + damp).lu().solve(&(-b)) else {
            break;
        };
        let w = Vec3::new(dx[0], dx[1], dx[2]);
        let v = Vec3::new(dx[3], dx[4], dx[5]);
        t = Iso3::from_parts(Translation3::from(v), UnitQuaternion::from_scaled_axis(w)) * t;
        for (k, a) in axes.iter().enumerate() {
            s[k] = (s[k] + dx[6 + k]).clamp(a.lo, a.hi);
        }
        if w.norm().to_degrees() < 1e-4 && v.norm() < 1e-4 {
            break;
        }
    }
    // The stretched CAD's own best-fit placement, and the pose that puts
    // the CAD there.
    let moved = stretched(cad_pts, &axes, &s);
    let k = kabsch(cad_pts, &moved, None)?;
    let handed = k.inverse() * t;
    let change = handed * t_part_from_robot.inverse();
    let moved_mm = cad_pts
        .iter()
        .map(|c| (change.inverse() * c - c).norm())
        .fold(0.0, f64::max);
    let names = spec.dimensions.iter().map(|d| d.name.clone());
    let at_tolerance = names
        .clone()
        .zip(axes.iter().zip(&s))
        .filter(|(_, (a, si))| (**si - a.lo).abs() < 1e-9 || (**si - a.hi).abs() < 1e-9)
        .map(|(n, _)| n)
        .collect();
    Ok(Some((
        handed,
        StretchFit {
            strain_pct: names.zip(&s).map(|(n, si)| (n, si * 100.0)).collect(),
            at_tolerance,
            rigid_rms_mm: first_rms,
            stretched_rms_mm: rms,
            correspondences: count,
            iterations,
            moved_mm,
            turned_deg: change.rotation.angle().to_degrees(),
        },
    )))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planner::model::tolerance::Dimension;

    /// A box's faces sampled, with their outward normals.
    fn box_cloud(half: Vec3, step: f64) -> (Vec<Point3>, Vec<Vec3>) {
        let (mut p, mut n) = (Vec::new(), Vec::new());
        for axis in 0..3 {
            let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
            for sign in [-1.0, 1.0] {
                let ku = (2.0 * half[u] / step) as i64;
                let kv = (2.0 * half[v] / step) as i64;
                for i in 0..=ku {
                    for j in 0..=kv {
                        let mut q = Vec3::zeros();
                        q[axis] = sign * half[axis];
                        q[u] = -half[u] + i as f64 * step;
                        q[v] = -half[v] + j as f64 * step;
                        let mut nn = Vec3::zeros();
                        nn[axis] = sign;
                        p.push(Point3::from(q));
                        n.push(nn);
                    }
                }
            }
        }
        (p, n)
    }

    fn dim(name: &str, dir: [f64; 3], half: f64, tol: f64) -> Dimension {
        Dimension {
            name: name.into(),
            direction: dir,
            extent_mm: [-half, half],
            nominal_mm: 2.0 * half,
            lower_mm: -tol,
            upper_mm: tol,
            levels: 3,
        }
    }

    #[test]
    fn a_long_part_is_located_centred_with_its_strain() {
        // A 300 x 60 x 40 mm box, the real part 2 % long, its -x end seen
        // only across a strip: the rigid fit slides toward the end it sees
        // whole (the start); the stretched fit finds the 2 % and hands on
        // the centred pose.
        let half = Vec3::new(150.0, 30.0, 20.0);
        let (cad, cad_n) = box_cloud(half, 2.0);
        let real_half = Vec3::new(153.0, 30.0, 20.0);
        let (real, real_n) = box_cloud(real_half, 2.0);
        let truth = Iso3::from_parts(
            Translation3::new(500.0, -40.0, 80.0),
            UnitQuaternion::from_scaled_axis(Vec3::new(0.0, 0.0, 0.3)),
        );
        let (scan, scan_n): (Vec<Point3>, Vec<Vec3>) = real
            .iter()
            .zip(&real_n)
            // The -x end seen only across a strip of its face.
            .filter(|(q, _)| q.x > -152.9 || q.y.abs() < 8.0)
            .map(|(q, n)| (truth * q, truth.rotation * n))
            .unzip();
        // The rigid fit of the nominal to the seen part matches its +x end.
        let start = Iso3::from_parts(Translation3::new(-3.0, 0.0, 0.0), Default::default())
            * truth.inverse();
        let spec = ToleranceSpec {
            dimensions: vec![
                dim("length", [1.0, 0.0, 0.0], 150.0, 9.0),
                dim("width", [0.0, 1.0, 0.0], 30.0, 1.8),
                dim("height", [0.0, 0.0, 1.0], 20.0, 1.2),
            ],
            profile_mm: 0.5,
        };
        let p = StretchParams {
            max_correspondence_mm: 6.0,
            tukey_mm: 8.0,
            max_normal_angle_deg: 45.0,
        };
        let (pose, fit) = refine((&scan, &scan_n), (&cad, &cad_n), &start, &spec, &p)
            .unwrap()
            .unwrap();
        let err = pose * truth;
        assert!(err.translation.vector.norm() < 0.1, "{err:?} {fit:?}");
        assert!(err.rotation.angle().to_degrees() < 0.01, "{fit:?}");
        assert!((fit.strain_pct[0].1 - 2.0).abs() < 0.05, "{fit:?}");
        assert!(fit.strain_pct[1].1.abs() < 0.05 && fit.strain_pct[2].1.abs() < 0.05);
        assert!(
            fit.stretched_rms_mm < 0.05 && fit.rigid_rms_mm > 0.1,
            "{fit:?}"
        );
        assert!(fit.at_tolerance.is_empty());
        // A part longer than its drawing allows (±1.5 mm on 300 mm, 0.5 %):
        // the strain stops at the tolerance, and says so.
        let spec = ToleranceSpec {
            dimensions: vec![dim("length", [1.0, 0.0, 0.0], 150.0, 1.5)],
            profile_mm: 0.5,
        };
        let (_, fit) = refine((&scan, &scan_n), (&cad, &cad_n), &start, &spec, &p)
            .unwrap()
            .unwrap();
        assert!((fit.strain_pct[0].1 - 0.5).abs() < 1e-6, "{fit:?}");
        assert_eq!(fit.at_tolerance, vec!["length".to_string()]);
    }
}
