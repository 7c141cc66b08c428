//! The scan in the part frame at full resolution, and what segmentation and
//! deformation share: the views stitched by the prep stage's corrections,
//! the burr plane fitted to the picks (RANSAC, refined on the scan), the
//! prepared scan with its normals, the deformation template and the nominal
//! CAD indexed for closest-point queries.

use crate::planner::algorithms::burr_plane::{fit_burr_plane, BurrPlaneFit, PlaneFitParams};
use crate::planner::algorithms::nicp::Template;
use crate::planner::algorithms::prepared::Prepared;
use crate::planner::core::error::{Error, Result};
use crate::planner::geometry::cloud::PointCloud;
use crate::planner::geometry::math::{Iso3, Plane, Point3, Vec3};
use crate::planner::geometry::mesh::TriMesh;
use crate::planner::geometry::spatial::KdTree;

/// What the part-frame scan is made from: the job's scan (robot frame) and
/// its picks, the prep stage's view corrections (view, correction) and
/// prepared scan, the nominal CAD and the located pose.
pub struct PartScanSource<'a> {
    pub scan: &'a PointCloud,
    pub picks: &'a [Point3],
    pub corrections: &'a [(u32, Iso3)],
    pub prepared: &'a Prepared,
    pub cad: &'a TriMesh,
    pub t_robot_from_part: Iso3,
}

/// The scan in the part frame at full resolution, and what segmentation and
/// deformation share (built once per segment run).
pub struct PartScan {
    pub t_part_from_robot: Iso3,
    /// The whole scan, stitched by the prep stage's view corrections, in
    /// the part (CAD) frame; indices as in the inputs.
    pub scan: PointCloud,
    pub tree: KdTree,
    /// Each point's sensor position (part frame), where every view's is known.
    pub sensors: Option<Vec<Point3>>,
    /// The burr plane (part frame): RANSAC on the picks, refined on the scan.
    pub plane: BurrPlaneFit,
    /// The prepared (voxel) scan in the part frame, with normals: the data
    /// the template is deformed to (less its burr points).
    pub prepared: Vec<Point3>,
    pub prepared_normals: Vec<Vec3>,
    /// Which view each prepared point came from, where the scan has views.
    pub prepared_views: Option<Vec<u32>>,
    pub template: Template,
    /// The nominal CAD indexed for closest-point queries.
    pub cad_query: parry3d_f64::shape::TriMesh,
}

impl PartScan {
    pub fn plane_robot(&self) -> Plane {
        self.plane
            .plane
            .transformed(&self.t_part_from_robot.inverse())
    }
}

/// The whole scan stitched (the prep stage's per-view corrections applied)
/// and moved into the part frame.
fn stitched_part_scan(
    scan: &PointCloud,
    corrections: &[(u32, Iso3)],
    t_part_from_robot: &Iso3,
) -> PointCloud {
    let mut c = scan.clone();
    if let Some(views) = c.views.clone() {
        for &(view, correction) in corrections {
            if correction == Iso3::identity() {
                continue;
            }
            for (i, v) in views.iter().enumerate() {
                if *v == view {
                    c.points[i] = correction * c.points[i];
                }
            }
            if let Some(ns) = c.normals.as_mut() {
                for (i, v) in views.iter().enumerate() {
                    if *v == view {
                        ns[i] = correction.rotation * ns[i];
                    }
                }
            }
            for (v, s) in c.viewpoints.iter_mut() {
                if *v == view {
                    *s = correction * *s;
                }
            }
        }
    }
    c.transform(t_part_from_robot);
    c
}

/// Builds the shared part-frame data.
pub fn part_scan(
    located: &PartScanSource,
    template_spacing_mm: f64,
    graph_k: usize,
    seed: u64,
    band_half_width_mm: f64,
) -> Result<PartScan> {
    let t_part_from_robot = located.t_robot_from_part.inverse();
    let scan = stitched_part_scan(located.scan, located.corrections, &t_part_from_robot);
    let tree = KdTree::new(&scan.points);
    let sensors = scan.point_viewpoints();
    let picks: Vec<Point3> = located
        .picks
        .iter()
        .map(|p| t_part_from_robot * p)
        .collect();
    let up = t_part_from_robot.rotation * Vec3::z();
    let plane = fit_burr_plane(
        &picks,
        Some((&scan.points, &tree)),
        &PlaneFitParams {
            up: [up.x, up.y, up.z],
            max_lever_mm: band_half_width_mm,
            ..Default::default()
        },
    )?;
    if let Some(m) = plane.spread.problem() {
        return Err(Error::waiting(m));
    }
    // The registration's cloud and the sparse surface its outlier removal
    // took out (walls seen at a grazing angle): the part's walls are read
    // on both.
    let (kept, spared) = (&located.prepared.cloud, &located.prepared.spared);
    let prepared: Vec<Point3> = (kept.points.iter().chain(&spared.points))
        .map(|p| t_part_from_robot * p)
        .collect();
    let spared_normals = spared.normals.as_deref().unwrap_or(&[]);
    let prepared_normals: Vec<Vec3> = (located.prepared.frames.normals.iter())
        .chain(spared_normals)
        .map(|n| t_part_from_robot.rotation * n)
        .collect();
    let prepared_views = match (&kept.views, &spared.views) {
        (Some(a), Some(b)) => Some(a.iter().chain(b).copied().collect()),
        (Some(a), None) if spared.is_empty() => Some(a.clone()),
        _ => None,
    };
    let template = Template::from_mesh(located.cad, template_spacing_mm, graph_k, seed)?;
    let cad_query = located.cad.to_parry()?;
    Ok(PartScan {
        t_part_from_robot,
        scan,
        tree,
        sensors,
        plane,
        prepared,
        prepared_normals,
        prepared_views,
        template,
        cad_query,
    })
}

/// The prepared points farther than `radius_mm` from every burr point, their
/// normals and their indices in the prepared scan (degenerate normals
/// dropped).
pub fn non_burr_data(
    ps: &PartScan,
    burr: &[usize],
    radius_mm: f64,
) -> (Vec<Point3>, Vec<Vec3>, Vec<usize>) {
    let bp: Vec<Point3> = burr.iter().map(|&i| ps.scan.points[i]).collect();
    let bt = KdTree::new(&bp);
    use rayon::prelude::*;
    let keep: Vec<bool> = ps
        .prepared
        .par_iter()
        .zip(&ps.prepared_normals)
        .map(|(p, n)| n.norm_squared() > 0.0 && bt.nearest_within(p, radius_mm).is_none())
        .collect();
    let mut pts = Vec::new();
    let mut nrm = Vec::new();
    let mut idx = Vec::new();
    for (i, k) in keep.iter().enumerate() {
        if *k {
            pts.push(ps.prepared[i]);
            nrm.push(ps.prepared_normals[i]);
            idx.push(i);
        }
    }
    (pts, nrm, idx)
}
