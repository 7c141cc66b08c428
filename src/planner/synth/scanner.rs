//! The simulated scanner: each view ray-cast against the real part and its
//! flash, with noise, a stitching error per view, and the flash points
//! marked.

use super::params::SynthParams;
use crate::planner::core::error::Result;
use crate::planner::core::progress::{Progress, Task};
use crate::planner::core::rng::Rng;
use crate::planner::geometry::cloud::PointCloud;
use crate::planner::geometry::math::{Iso3, Point3, Vec3};
use crate::planner::geometry::mesh::TriMesh;
use nalgebra::{Unit, UnitQuaternion};
use parry3d_f64::query::{Ray, RayCast};
use rayon::prelude::*;

/// Ray-casts each view against the real part and its flash: views from
/// 50-62° above the parting plane all round its normal `up`, the last
/// from nearly straight above.
#[allow(clippy::type_complexity)]
pub(super) fn scan(
    real: &TriMesh,
    flash: &TriMesh,
    bb: &crate::planner::geometry::math::Aabb,
    up: &Vec3,
    p: &SynthParams,
    t_robot_from_part: &Iso3,
    progress: &Progress,
) -> Result<(PointCloud, Vec<usize>, Vec<Iso3>)> {
    let part_q = real.to_parry()?;
    let flash_q = flash.to_parry()?;
    let center = bb.center();
    let radius = 0.5 * bb.diagonal() + 12.0;
    let dist = 450.0;
    let step = p.scan_spacing_mm / dist;
    let half_angle = (radius / dist).asin();
    let npx = (half_angle / step).ceil() as i64;
    let mut cloud = PointCloud {
        views: Some(Vec::new()),
        ..Default::default()
    };
    let mut flash_idx = Vec::new();
    let mut stitch = Vec::new();
    let mut rng = Rng::substream(p.seed, 0x5CA7);
    let az0 = rng.range(0.0, std::f64::consts::TAU);
    // The orbit's in-plane axes: x and y about z, as the families have.
    let (e1, e2) = if *up == Vec3::z() {
        (Vec3::x(), Vec3::y())
    } else {
        crate::planner::geometry::math::plane_basis(up)
    };
    for view in 0..p.views {
        progress.check()?;
        progress.report(
            Task::Synth,
            0.2 + 0.75 * view as f64 / p.views as f64,
            &format!("scanning view {} of {}", view + 1, p.views),
        );
        let top = view + 1 == p.views && p.views > 1;
        let (el, az) = if top {
            (85f64.to_radians(), az0)
        } else {
            let n = (p.views - usize::from(p.views > 1)).max(1);
            (
                rng.range(50.0, 62.0).to_radians(),
                az0 + std::f64::consts::TAU * view as f64 / n as f64 + rng.range(-0.15, 0.15),
            )
        };
        let cam = center
            + (e1 * (el.cos() * az.cos()) + e2 * (el.cos() * az.sin()) + up * el.sin()) * dist;
        let f = (center - cam).normalize();
        let r = f.cross(up).try_normalize(1e-9).unwrap_or_else(Vec3::x);
        let u = r.cross(&f);
        let view_rays = View {
            cam,
            f,
            r,
            u,
            npx,
            step,
            dist,
        };
        let rows = view_rays.cast(&part_q, &flash_q, p, view);
        // Stitching error of this view, about the part's centre in the robot frame.
        let axis = Unit::new_normalize(Vec3::new(rng.normal(), rng.normal(), rng.normal()));
        let rot = UnitQuaternion::from_axis_angle(&axis, p.stitch_deg.to_radians());
        let tdir = Vec3::new(rng.normal(), rng.normal(), rng.normal()).normalize();
        let c_robot = t_robot_from_part * center;
        let err = Iso3::from_parts(
            (c_robot.coords - rot * c_robot.coords + tdir * p.stitch_mm).into(),
            rot,
        );
        let t = err * t_robot_from_part;
        cloud.viewpoints.push((view as u32, t * cam));
        for (q, fl) in rows.into_iter().flatten() {
            if fl {
                flash_idx.push(cloud.points.len());
            }
            cloud.points.push(t * q);
            if let Some(v) = cloud.views.as_mut() {
                v.push(view as u32);
            }
        }
        stitch.push(err);
    }
    Ok((cloud, flash_idx, stitch))
}

/// One view's rays: from the camera `cam` looking along `f` (`r`, `u` across
/// it), `2 npx + 1` rays each way `step` radians apart, reaching `2 dist`.
struct View {
    cam: Point3,
    f: Vec3,
    r: Vec3,
    u: Vec3,
    npx: i64,
    step: f64,
    dist: f64,
}

impl View {
    /// Each row's hits on the real part (`part_q`) or its flash (`flash_q`,
    /// when the case has flash), with noise, and whether each is flash;
    /// grazing surfaces (beyond 80 degrees) return nothing.
    fn cast(
        &self,
        part_q: &parry3d_f64::shape::TriMesh,
        flash_q: &parry3d_f64::shape::TriMesh,
        p: &SynthParams,
        view: usize,
    ) -> Vec<Vec<(Point3, bool)>> {
        let View {
            cam,
            f,
            r,
            u,
            npx,
            step,
            dist,
        } = *self;
        (-npx..=npx)
            .into_par_iter()
            .map(|i| {
                let mut out = Vec::new();
                let mut nrng = Rng::substream(p.seed ^ ((view as u64) << 40), (i + npx) as u64);
                for j in -npx..=npx {
                    let dir = (f + r * (i as f64 * step) + u * (j as f64 * step)).normalize();
                    let ray = Ray::new(cam, dir);
                    let hp = part_q.cast_local_ray_and_get_normal(&ray, 2.0 * dist, true);
                    let hf = if p.flash {
                        flash_q.cast_local_ray_and_get_normal(&ray, 2.0 * dist, true)
                    } else {
                        None
                    };
                    let (hit, is_flash) = match (hp, hf) {
                        (Some(a), Some(b)) if b.time_of_impact < a.time_of_impact => (b, true),
                        (Some(a), _) => (a, false),
                        (None, Some(b)) => (b, true),
                        (None, None) => continue,
                    };
                    // Grazing surfaces (beyond 80 degrees) return nothing.
                    if hit.normal.dot(&dir).abs() < 0.17 {
                        continue;
                    }
                    let noise = Vec3::new(nrng.normal(), nrng.normal(), nrng.normal()) * p.noise_mm;
                    out.push((cam + dir * hit.time_of_impact + noise, is_flash));
                }
                out
            })
            .collect()
    }
}

/// The real part and its flash (`real`, `flash`, part frame, placed at
/// `t_robot_from_part`) scanned from one more view: the scanner at `eye`
/// looking at `look_at` (robot frame, mm), a 40° field sampled `spacing_mm`
/// apart where it looks, with `p`'s noise and no stitching error. The
/// points in the robot frame (what a remedy's suggested view, scanned,
/// would give).
pub fn scan_from(
    real: &TriMesh,
    flash: &TriMesh,
    t_robot_from_part: &Iso3,
    (eye, look_at): (Point3, Point3),
    spacing_mm: f64,
    p: &SynthParams,
) -> Result<PointCloud> {
    let inv = t_robot_from_part.inverse();
    let (cam, at) = (inv * eye, inv * look_at);
    let dist = (at - cam).norm();
    if !(dist > 1.0 && spacing_mm > 0.0 && spacing_mm.is_finite()) {
        return Err(crate::planner::core::error::Error::invalid(
            "synth: a view needs its eye away from where it looks and a spacing > 0",
        ));
    }
    let f = (at - cam) / dist;
    let side = if f.z.abs() < 0.9 {
        Vec3::z()
    } else {
        Vec3::x()
    };
    let r = f.cross(&side).normalize();
    let u = r.cross(&f);
    let step = spacing_mm / dist;
    let npx = (20f64.to_radians() / step).ceil().min(2000.0) as i64;
    let view = View {
        cam,
        f,
        r,
        u,
        npx,
        step,
        dist,
    };
    let rows = view.cast(&real.to_parry()?, &flash.to_parry()?, p, 0x7E);
    Ok(PointCloud {
        points: rows
            .into_iter()
            .flatten()
            .map(|(q, _)| t_robot_from_part * q)
            .collect(),
        ..Default::default()
    })
}
