//! Preprocessing (Zhou 2025 §2.1.1): voxel-grid downsampling to voxel
//! centroids, statistical outlier removal, and per-point normals and
//! covariances from the k nearest neighbours (PCA), oriented consistently.
//! All parallel with rayon and deterministic (output order does not depend on
//! the thread count).

use crate::planner::algorithms::prepared::{mesh_reference, prepare, Prepared};
use crate::planner::core::error::{Error, Result};
use crate::planner::core::progress::Stage;
use crate::planner::geometry::cloud::PointCloud;
use crate::planner::geometry::math::{Point3, Vec3};
use crate::planner::geometry::normals::{local_frames, Orientation, RIM};
use crate::planner::geometry::spatial::{sampling, KdTree, Sampling};
use crate::planner::geometry::voxel::voxel_downsample;

/// How one view moved when stitched to the views before it.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ViewResidual {
    pub view: u32,
    pub points: usize,
    /// Correction applied to the view's approximate pose (robot frame).
    #[serde(rename = "T_correction")]
    pub correction: crate::planner::geometry::math::Iso3,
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
    /// The stitched scan's measured sampling (before the voxel grid).
    pub sampling: Option<Sampling>,
    /// The voxel used, mm: the job's, or the scan's spacing where that is
    /// coarser and `auto_scale` is on.
    pub voxel_mm: f64,
}

impl PrepOutput {
    /// How much sparser the scan is than the job's parameters assume (1 for
    /// a dense scan): the factor the rigid stage's lengths grow by.
    pub fn scale(&self, job_voxel_mm: f64) -> f64 {
        (self.voxel_mm / job_voxel_mm).max(1.0)
    }
}

/// The prep stage: stitch the views (sequential point-to-plane ICP of each
/// view onto those before it), then voxel, outliers, normals; and sample the
/// CAD's reference cloud.
pub fn run(
    scan: &PointCloud,
    cad: &crate::planner::geometry::mesh::TriMesh,
    p: &crate::planner::model::params::PrepParams,
    seed: u64,
    progress: &crate::planner::core::progress::Progress,
) -> Result<PrepOutput> {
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
    let (mut stitched, mut report) = if p.stitch {
        stitch_views(scan, p, orient, progress)?
    } else {
        (scan.clone(), Vec::new())
    };
    centre_on_views(&mut stitched, &mut report, &centre);
    progress.report(Stage::Prep, 0.7, "voxel grid, outliers, normals");
    let sampling = sampling(&stitched.points);
    let voxel_mm = match sampling {
        Some(s) if p.auto_scale && s.spacing_mm > p.voxel_mm => s.spacing_mm,
        _ => p.voxel_mm,
    };
    let prepared = prepare(
        &stitched,
        voxel_mm,
        p.outlier_k,
        p.outlier_std,
        p.normal_k,
        orient,
    )?;
    progress.check()?;
    progress.report(Stage::Prep, 0.9, "CAD reference cloud");
    let cad_ref = mesh_reference(cad, p.cad_spacing_mm, seed)?;
    progress.report(Stage::Prep, 1.0, "done");
    Ok(PrepOutput {
        scan: prepared,
        cad: cad_ref,
        views: report,
        sampling,
        voxel_mm,
    })
}

/// Sequential point-to-plane ICP of each view onto the views before it
/// (without their rims): the stitched scan and each view's correction.
fn stitch_views(
    scan: &PointCloud,
    p: &crate::planner::model::params::PrepParams,
    orient: Orientation<'_>,
    progress: &crate::planner::core::progress::Progress,
) -> Result<(PointCloud, Vec<ViewResidual>)> {
    let views = scan.view_groups();
    let mut stitched = scan.clone();
    let mut report = Vec::new();
    if views.len() > 1 {
        let mut done: Vec<Point3> = Vec::new();
        for (k, (view, idx)) in views.iter().enumerate() {
            progress.check()?;
            progress.report(
                Stage::Prep,
                0.6 * k as f64 / views.len() as f64,
                &format!("stitching view {view}"),
            );
            let part = voxel_downsample(&scan.select(idx), p.voxel_mm)?;
            if k == 0 || part.len() < 10 {
                done.extend_from_slice(&part.points);
                report.push(ViewResidual {
                    view: *view,
                    points: idx.len(),
                    correction: crate::planner::geometry::math::Iso3::identity(),
                    fitness: 1.0,
                    rmse_mm: 0.0,
                    converged: true,
                });
                continue;
            }
            let (t, r) = register_view(&part, &done, p, orient, progress)?;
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
    Ok((stitched, report))
}

/// One view (`part`, voxelled) registered point-to-plane onto the views
/// stitched so far (`done`): the correction, the identity where the overlap
/// does not support one (fitness 0.2 or less), and the registration.
fn register_view(
    part: &PointCloud,
    done: &[Point3],
    p: &crate::planner::model::params::PrepParams,
    orient: Orientation<'_>,
    progress: &crate::planner::core::progress::Progress,
) -> Result<(
    crate::planner::geometry::math::Iso3,
    crate::planner::algorithms::registration::RegistrationResult,
)> {
    use crate::planner::algorithms::registration::{align, Kernel, LocalParams, Source, Target};
    use crate::planner::model::params::Cost;
    // Target: the views stitched so far, without their rims, whose
    // one-sided neighbourhoods give biased normals.
    let union = voxel_downsample(&PointCloud::from_points(done.to_vec()), p.voxel_mm)?;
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
        &crate::planner::geometry::math::Iso3::identity(),
        &lp,
        progress,
    )?;
    // Only accept a correction the overlap supports.
    let t = if r.fitness > 0.2 {
        r.t_target_from_source
    } else {
        crate::planner::geometry::math::Iso3::identity()
    };
    Ok((t, r))
}

/// Every view carries its own placement error and the sequential pass put
/// them all in the first view's frame, error included. The views' mean
/// placement is the better estimate of where the part is (the errors
/// average out): moves the stitched scan by the inverse of the corrections'
/// weighted mean (rotation by the normalised quaternion mean, translation at
/// the scan's centre).
fn centre_on_views(stitched: &mut PointCloud, report: &mut [ViewResidual], centre: &Point3) {
    if report.len() > 1 {
        let motions: Vec<_> = report
            .iter()
            .map(|r| (r.correction, r.points as f64))
            .collect();
        if let Some(mean) = crate::planner::geometry::math::mean_motion(&motions, centre) {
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
}
