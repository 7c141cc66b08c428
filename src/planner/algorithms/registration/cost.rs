//! The per-point costs' normal equations and the Gauss–Newton step on SE(3).

use super::clouds::{Source, Target};
use super::local_params::LocalParams;
use crate::planner::geometry::math::{Iso3, Vec3};
use crate::planner::model::params::Cost;
use nalgebra::{Matrix3, Matrix6, Translation3, UnitQuaternion, Vector6};
use rayon::prelude::*;

pub(super) fn skew(v: &Vec3) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// exp of a twist `[ω, v]` as a rigid transform (first-order coupling is
/// enough for Gauss–Newton steps).
pub(super) fn exp_se3(d: &Vector6<f64>) -> Iso3 {
    let w = Vec3::new(d[0], d[1], d[2]);
    let v = Vec3::new(d[3], d[4], d[5]);
    Iso3::from_parts(Translation3::from(v), UnitQuaternion::from_scaled_axis(w))
}

/// Accumulates the Gauss–Newton system over fixed chunks so the sum (and so
/// the result) does not depend on the thread count.
pub(super) fn normal_equations(
    src: &Source,
    target: &Target,
    t: &Iso3,
    corr: &[(u32, u32, f64)],
    p: &LocalParams,
) -> (Matrix6<f64>, Vector6<f64>) {
    let r = t.rotation.to_rotation_matrix().into_inner();
    let parts: Vec<(Matrix6<f64>, Vector6<f64>)> = corr
        .par_chunks(2048)
        .map(|chunk| {
            let mut h = Matrix6::zeros();
            let mut b = Vector6::zeros();
            for &(si, ti, _) in chunk {
                let q = t * src.points[si as usize];
                let d = q - target.points[ti as usize];
                // d(q)/d(twist) = [-[q]x, I] (used by the point costs)
                let point_jacobian = || {
                    let mut j = nalgebra::Matrix3x6::zeros();
                    j.fixed_view_mut::<3, 3>(0, 0).copy_from(&-skew(&q.coords));
                    j.fixed_view_mut::<3, 3>(0, 3)
                        .copy_from(&Matrix3::identity());
                    j
                };
                match p.cost {
                    Cost::Icp => {
                        let w = p.kernel.weight(d.norm());
                        let j = point_jacobian();
                        h += j.transpose() * j * w;
                        b += j.transpose() * d * w;
                    }
                    Cost::Plane => {
                        let n = target.normals.map_or(Vec3::zeros(), |ns| ns[ti as usize]);
                        let e = n.dot(&d);
                        let w = p.kernel.weight(e.abs());
                        let jr = Vector6::new(
                            q.y * n.z - q.z * n.y,
                            q.z * n.x - q.x * n.z,
                            q.x * n.y - q.y * n.x,
                            n.x,
                            n.y,
                            n.z,
                        );
                        h += jr * jr.transpose() * w;
                        b += jr * (e * w);
                    }
                    Cost::Gicp => {
                        let ct = target
                            .covariances
                            .map_or(Matrix3::identity(), |c| c[ti as usize]);
                        let cs = src
                            .covariances
                            .map_or(Matrix3::identity(), |c| c[si as usize]);
                        let m = ct + r * cs * r.transpose();
                        let wm = m.try_inverse().unwrap_or_else(Matrix3::identity);
                        // The kernel acts on the Euclidean residual (mm) for
                        // every cost, so one scale fits all methods.
                        let w = p.kernel.weight(d.norm());
                        let j = point_jacobian();
                        let jw = j.transpose() * wm;
                        h += jw * j * w;
                        b += jw * d * w;
                    }
                }
            }
            (h, b)
        })
        .collect();
    parts
        .into_iter()
        .fold((Matrix6::zeros(), Vector6::zeros()), |(h, b), (h2, b2)| {
            (h + h2, b + b2)
        })
}
