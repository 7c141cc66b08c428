//! Rigid registration, built from parts as in small_gicp: correspondence
//! search ([`KdTree`]), rejection (distance limit, trimming) and robust kernel
//! ([`Kernel`]), per-point cost ([`Cost`]: point-to-point, point-to-plane,
//! generalized ICP after Segal et al. 2009, which Kuss et al. 2016 use), a
//! Gauss–Newton solver on SE(3) and a termination rule. Every method returns
//! one [`RegistrationResult`]. Global registration (FPFH + RANSAC) is in
//! [`global`].

use super::clouds::{Source, Target};
use super::correspond::{correspond, trim, NO_HINT, TARGET_GRID_K};
use super::cost::{exp_se3, normal_equations};
use super::local_params::LocalParams;
use super::{IterStat, RegistrationResult};

use crate::planner::core::error::{Error, Result};
use crate::planner::core::progress::{Progress, Task};
use crate::planner::geometry::knn_grid::KnnGrid;
use crate::planner::geometry::math::{Iso3, Vec3};
use crate::planner::model::params::Cost;

/// Local registration of `source` onto `target` from `init`.
pub fn align(
    source: &Source,
    target: &Target,
    init: &Iso3,
    p: &LocalParams,
    progress: &Progress,
) -> Result<RegistrationResult> {
    check(source, target, p)?;
    let mut t = *init;
    let mut history = Vec::new();
    let mut converged = false;
    let n = source.points.len() as f64;
    let mut last: Option<(f64, f64)> = None;
    let mut iterations = 0;
    let mut hints = vec![NO_HINT; source.points.len()];
    // For the correspondences: the nearest within a few mm of where it
    // was, found from a uniform grid about twice as fast as from the tree
    // (the same point: see [`KnnGrid::nearest_capped`]).
    let own = match target.grid {
        Some(_) => None,
        None => KnnGrid::new(target.points, TARGET_GRID_K),
    };
    let grid = target.grid.or(own.as_ref());
    for it in 0..p.max_iterations {
        progress.check()?;
        let mut corr = correspond(
            source,
            &t,
            target,
            p.max_correspondence_mm,
            p.max_normal_angle_deg,
            &mut hints,
            grid,
        );
        if corr.len() < 3 {
            break;
        }
        let fitness = corr.len() as f64 / n;
        let rmse = (corr.iter().map(|c| c.2 * c.2).sum::<f64>() / corr.len() as f64).sqrt();
        trim(&mut corr, p.trim_fraction);
        let (h, b) = normal_equations(source, target, &t, &corr, p);
        let Some(delta) = h.cholesky().map(|c| -c.solve(&b)) else {
            history.push(IterStat {
                iteration: it,
                fitness,
                inlier_rmse_mm: rmse,
                correspondences: corr.len(),
                step_rot_deg: 0.0,
                step_trans_mm: 0.0,
            });
            break; // degenerate geometry: the system is singular
        };
        if !delta.iter().all(|v| v.is_finite()) {
            break;
        }
        t = exp_se3(&delta) * t;
        iterations = it + 1;
        let rot = Vec3::new(delta[0], delta[1], delta[2]).norm();
        let tr = Vec3::new(delta[3], delta[4], delta[5]).norm();
        history.push(IterStat {
            iteration: it,
            fitness,
            inlier_rmse_mm: rmse,
            correspondences: corr.len(),
            step_rot_deg: rot.to_degrees(),
            step_trans_mm: tr,
        });
        progress.report(
            Task::Register,
            it as f64 / p.max_iterations as f64,
            &format!("iteration {it}: rmse {rmse:.4} mm"),
        );
        if has_converged((rot, tr), last, (fitness, rmse), p.relative_tolerance) {
            converged = true;
            break;
        }
        last = Some((fitness, rmse));
    }
    let (fitness, rmse) = final_scores(source, &t, target, p, &mut hints, grid);
    if !t.to_homogeneous().iter().all(|v| v.is_finite()) {
        return Err(Error::invalid(
            "registration diverged (non-finite transform)",
        ));
    }
    Ok(RegistrationResult {
        t_target_from_source: t,
        converged,
        iterations,
        fitness,
        inlier_rmse_mm: rmse,
        history,
    })
}

/// Fitness and inlier RMSE at the final pose `t` (0 RMSE without
/// correspondences).
fn final_scores(
    source: &Source,
    t: &Iso3,
    target: &Target,
    p: &LocalParams,
    hints: &mut [u32],
    grid: Option<&KnnGrid>,
) -> (f64, f64) {
    let corr = correspond(
        source,
        t,
        target,
        p.max_correspondence_mm,
        p.max_normal_angle_deg,
        hints,
        grid,
    );
    let fitness = corr.len() as f64 / source.points.len() as f64;
    let rmse = if corr.is_empty() {
        0.0
    } else {
        (corr.iter().map(|c| c.2 * c.2).sum::<f64>() / corr.len() as f64).sqrt()
    };
    (fitness, rmse)
}

/// The inputs and parameters of [`align`] checked.
fn check(source: &Source, target: &Target, p: &LocalParams) -> Result<()> {
    if source.points.len() < 3 || target.points.len() < 3 {
        return Err(Error::invalid(format!(
            "registration needs at least 3 points on each side (source {}, target {})",
            source.points.len(),
            target.points.len()
        )));
    }
    if p.cost == Cost::Plane && target.normals.is_none() {
        return Err(Error::invalid("point-to-plane ICP needs target normals"));
    }
    if p.cost == Cost::Gicp && (target.covariances.is_none() || source.covariances.is_none()) {
        return Err(Error::invalid("GICP needs source and target covariances"));
    }
    if !(p.max_correspondence_mm > 0.0 && p.trim_fraction > 0.0 && p.trim_fraction <= 1.0) {
        return Err(Error::invalid(
            "max_correspondence_mm must be > 0 and trim_fraction in (0, 1]",
        ));
    }
    Ok(())
}

/// The termination rule: a step under 1e-6 rad and 1e-5 mm, or fitness and
/// inlier RMSE both unchanged (relative to `tolerance`) since the last
/// iteration; a negative tolerance runs every iteration.
fn has_converged(
    (rot, tr): (f64, f64),
    last: Option<(f64, f64)>,
    (fitness, rmse): (f64, f64),
    tolerance: f64,
) -> bool {
    let small_step = rot < 1e-6 && tr < 1e-5;
    let stalled = last.is_some_and(|(f0, r0)| {
        (fitness - f0).abs() <= tolerance * f0.max(1e-12)
            && (rmse - r0).abs() <= tolerance * r0.max(1e-12)
    });
    tolerance >= 0.0 && (small_step || stalled)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planner::geometry::math::Point3;
    use crate::planner::geometry::mesh::TriMesh;
    use crate::planner::geometry::normals::{local_frames, Orientation};
    use crate::planner::geometry::spatial::KdTree;
    use crate::planner::synth::shapes;

    fn part_cloud(seed: u64) -> (Vec<Point3>, Vec<Vec3>) {
        let m: TriMesh = shapes::build_mesh(&shapes::shape(shapes::PartKind::Cover), 3.0).unwrap();
        let c = m.sample_uniform(8000, seed).unwrap();
        (c.points, c.normals.unwrap())
    }

    #[test]
    fn every_cost_recovers_a_known_transform() {
        let (tp, _) = part_cloud(1);
        let tree = KdTree::new(&tp);
        let tf = local_frames(&tp, 15, Orientation::AwayFrom(Point3::new(0.0, 0.0, 15.0))).unwrap();
        // Point-to-point gets the same samples (it slides on resampled
        // surfaces); plane and GICP get other samples of the same part.
        let (sp, _) = part_cloud(2);
        let truth = Iso3::new(Vec3::new(3.0, -2.0, 1.5), Vec3::new(0.02, -0.03, 0.05));
        let moved: Vec<Point3> = sp.iter().map(|p| truth.inverse() * p).collect();
        let sf = local_frames(&moved, 15, Orientation::AwayFrom(Point3::origin())).unwrap();
        let target = Target {
            points: &tp,
            tree: &tree,
            grid: None,
            normals: Some(&tf.normals),
            covariances: Some(&tf.covariances),
        };
        let same: Vec<Point3> = tp.iter().map(|p| truth.inverse() * p).collect();
        for cost in [Cost::Icp, Cost::Plane, Cost::Gicp] {
            let pts = if cost == Cost::Icp { &same } else { &moved };
            let source = Source {
                points: pts,
                normals: None,
                covariances: Some(&sf.covariances),
            };
            let p = LocalParams {
                cost,
                max_correspondence_mm: 10.0,
                max_iterations: 60,
                ..Default::default()
            };
            let r = align(&source, &target, &Iso3::identity(), &p, &Progress::none()).unwrap();
            let err = r.t_target_from_source * truth.inverse();
            let ang = err.rotation.angle().to_degrees();
            let tr = err.translation.vector.norm();
            assert!(
                ang < 0.05 && tr < 0.1,
                "{cost:?}: {ang} deg {tr} mm, {} it",
                r.iterations
            );
            assert!(
                r.fitness > 0.95 && r.inlier_rmse_mm < 1.5,
                "{cost:?}: fitness {} rmse {}",
                r.fitness,
                r.inlier_rmse_mm
            );
            assert!(!r.history.is_empty());
        }
    }

    #[test]
    fn degenerate_input_is_an_error_or_unconverged_never_nan() {
        let pts = vec![Point3::origin(), Point3::new(1.0, 0.0, 0.0)];
        let tree = KdTree::new(&pts);
        let t = Target {
            points: &pts,
            tree: &tree,
            grid: None,
            normals: None,
            covariances: None,
        };
        let s = Source {
            points: &pts,
            normals: None,
            covariances: None,
        };
        assert!(align(
            &s,
            &t,
            &Iso3::identity(),
            &LocalParams {
                cost: Cost::Icp,
                ..Default::default()
            },
            &Progress::none()
        )
        .is_err());
        // Far apart clouds: no correspondences, not converged, fitness 0.
        let a: Vec<Point3> = (0..100)
            .map(|i| Point3::new(i as f64, (i % 7) as f64, (i % 3) as f64))
            .collect();
        let b: Vec<Point3> = a.iter().map(|p| p + Vec3::new(1000.0, 0.0, 0.0)).collect();
        let tb = KdTree::new(&b);
        let t = Target {
            points: &b,
            tree: &tb,
            grid: None,
            normals: None,
            covariances: None,
        };
        let s = Source {
            points: &a,
            normals: None,
            covariances: None,
        };
        let r = align(
            &s,
            &t,
            &Iso3::identity(),
            &LocalParams {
                cost: Cost::Icp,
                ..Default::default()
            },
            &Progress::none(),
        )
        .unwrap();
        assert!(!r.converged && r.fitness == 0.0);
        // Collinear: the system is singular; the result is finite.
        let line: Vec<Point3> = (0..100).map(|i| Point3::new(i as f64, 0.0, 0.0)).collect();
        let tl = KdTree::new(&line);
        let t = Target {
            points: &line,
            tree: &tl,
            grid: None,
            normals: None,
            covariances: None,
        };
        let s = Source {
            points: &line,
            normals: None,
            covariances: None,
        };
        let r = align(
            &s,
            &t,
            &Iso3::identity(),
            &LocalParams {
                cost: Cost::Icp,
                ..Default::default()
            },
            &Progress::none(),
        )
        .unwrap();
        assert!(r
            .t_target_from_source
            .to_homogeneous()
            .iter()
            .all(|v| v.is_finite()));
    }
}
