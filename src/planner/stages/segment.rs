//! Burr growth plane and burr segmentation (Zhou 2025 §2.1.1-2.1.2), and the
//! segment stage: segmentation and TC-NICP deformation alternate, so wall
//! points that the part's dimensional error puts millimetres from the
//! *nominal* CAD are judged against the deformed template instead.

use crate::planner::algorithms::burr_features::{self, BurrFeatures};
use crate::planner::algorithms::burr_plane::{fit_burr_plane, BurrPlaneFit, PlaneFitParams};
use crate::planner::algorithms::nicp::{self, Deformation, Field, Template};
use crate::planner::algorithms::views::ViewFit;
use crate::planner::core::error::{Error, Result};
use crate::planner::core::progress::{Progress, Stage};
use crate::planner::geometry::cloud::PointCloud;
use crate::planner::geometry::math::{Iso3, Plane, Point3, Vec3};
use crate::planner::geometry::mesh::TriMesh;
use crate::planner::geometry::spatial::KdTree;
use crate::planner::model::params::{DeformParams, SegmentParams};
use crate::planner::stages::inputs::Inputs;
use crate::planner::stages::prep::PrepOutput;
use crate::planner::stages::rigid::RigidOutput;
use serde::Serialize;
use std::sync::Arc;

/// What the stages after the rigid one start from: the outputs of the
/// stages before, borrowed.
#[derive(Clone, Copy)]
pub struct Located<'a> {
    pub inputs: &'a Inputs,
    pub prep: &'a PrepOutput,
    pub rigid: &'a RigidOutput,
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

/// One round of segmentation.
#[derive(Debug, Clone, Serialize)]
pub struct SegmentRound {
    /// What the band points were compared with: "nominal" or "tcnicp".
    pub against: String,
    pub band_points: usize,
    pub burr_points: usize,
    /// Band points whose label changed from the round before.
    pub changed: usize,
}

/// The segment stage's output.
pub struct SegmentOutput {
    pub part: Arc<PartScan>,
    /// The burr plane the path uses (part frame): the fitted plane turned
    /// parallel to the flash's flat faces (see [`refine_plane_on_flash`]).
    pub plane: Plane,
    pub plane_refinement: PlaneRefinement,
    /// The final round's features and criterion.
    pub features: BurrFeatures,
    pub score: Vec<f64>,
    /// Per band point.
    pub burr: Vec<bool>,
    /// Scan indices of the burr points, ascending.
    pub burr_indices: Vec<usize>,
    pub rounds: Vec<SegmentRound>,
    /// The template deformation the final round compared with (none when
    /// there was one round).
    pub template_deformation: Option<Arc<Deformation>>,
    /// Some node reached its admissible set's bound in some iteration of
    /// the rounds' TC-NICP fits. When none did, those fits were plain NICP
    /// fits too (the projection moved nothing).
    pub projection_acted: bool,
    /// The non-burr prepared points (part frame) the template deforms to.
    pub data_points: Vec<Point3>,
    pub data_normals: Vec<Vec3>,
    /// Their views, where the scan has views.
    pub data_views: Option<Vec<u32>>,
    /// The views placed on the tolerance model (`place_views`; from the
    /// first round's non-burr points): the later rounds compare the placed
    /// scan with a template deformed to the placed points, and TC-NICP and
    /// the hybrid deform to them.
    pub view_fit: Option<Arc<ViewFit>>,
    pub warnings: Vec<String>,
    pub seconds: f64,
}

/// What the flash did to the burr plane.
#[derive(Debug, Clone, Serialize)]
pub struct PlaneRefinement {
    pub applied: bool,
    /// Flash points on faces parallel to the plane that the fit used.
    pub flash_points: usize,
    /// Angle between the fitted and the refined normal, degrees.
    pub tilt_change_deg: f64,
    /// RMS distance of those points to their plane, mm.
    pub rms_mm: f64,
    pub note: String,
}

/// Flash grows in the mould's parting gap, so its flat faces are parallel
/// to the parting plane. Five clicks fix the plane's height well but its
/// tilt poorly (0.2 mm of click error over 100 mm is a tenth of a degree,
/// and the scan near the clicks adds little: the flash covers the wall
/// there). The burr points whose normals lie within 15° of the plane's
/// normal (the flash's top faces, thousands of points over the whole
/// contour) give the tilt: a least-squares plane, refitted once without its
/// 3-sigma outliers. The refined plane has that normal and passes through
/// the fitted plane at the picks' centroid. Fewer than 200 such points, or
/// ones that span less than half the picks' extent, leave the plane as
/// fitted.
pub fn refine_plane_on_flash(
    fitted: &Plane,
    picks: &[Point3],
    flash: &[(Point3, Vec3)],
) -> (Plane, PlaneRefinement) {
    let n0 = fitted.normal.into_inner();
    let cos = 15f64.to_radians().cos();
    let pts: Vec<Point3> = flash
        .iter()
        .filter(|(_, n)| n.dot(&n0).abs() >= cos)
        .map(|(p, _)| *p)
        .collect();
    let keep = |note: &str, k: usize| {
        (
            *fitted,
            PlaneRefinement {
                applied: false,
                flash_points: k,
                tilt_change_deg: 0.0,
                rms_mm: f64::NAN,
                note: note.into(),
            },
        )
    };
    if pts.len() < 200 || picks.len() < 3 {
        return keep(
            "too few flash points on faces parallel to the plane",
            pts.len(),
        );
    }
    let spread = |v: &[Point3]| {
        crate::planner::geometry::math::Aabb::from_points(v.iter()).map_or(0.0, |b| b.diagonal())
    };
    if spread(&pts) < 0.5 * spread(picks) {
        return keep(
            "the flash's flat faces span too little of the part",
            pts.len(),
        );
    }
    let Ok((mut pl, mut rms)) = Plane::fit(&pts) else {
        return keep("the flash points do not define a plane", pts.len());
    };
    let inliers: Vec<Point3> = pts
        .iter()
        .filter(|p| pl.signed_distance(p).abs() <= 3.0 * rms.max(1e-6))
        .copied()
        .collect();
    if let Ok((p2, r2)) = Plane::fit(&inliers) {
        pl = p2;
        rms = r2;
    }
    let mut n = pl.normal.into_inner();
    if n.dot(&n0) < 0.0 {
        n = -n;
    }
    let c = picks.iter().fold(Vec3::zeros(), |a, p| a + p.coords) / picks.len() as f64;
    let at = fitted.project(&Point3::from(c));
    let Ok(refined) = Plane::from_point_normal(&at, &n) else {
        return keep("degenerate normal", pts.len());
    };
    (
        refined,
        PlaneRefinement {
            applied: true,
            flash_points: inliers.len(),
            tilt_change_deg: n.angle(&n0).to_degrees(),
            rms_mm: rms,
            note: String::new(),
        },
    )
}

/// The whole scan stitched (the prep stage's per-view corrections applied)
/// and moved into the part frame.
fn stitched_part_scan(l: &Located, t_part_from_robot: &Iso3) -> PointCloud {
    let mut c = l.inputs.scan.clone();
    if let Some(views) = c.views.clone() {
        for r in &l.prep.views {
            if r.correction == Iso3::identity() {
                continue;
            }
            for (i, v) in views.iter().enumerate() {
                if *v == r.view {
                    c.points[i] = r.correction * c.points[i];
                }
            }
            if let Some(ns) = c.normals.as_mut() {
                for (i, v) in views.iter().enumerate() {
                    if *v == r.view {
                        ns[i] = r.correction.rotation * ns[i];
                    }
                }
            }
            for (v, s) in c.viewpoints.iter_mut() {
                if *v == r.view {
                    *s = r.correction * *s;
                }
            }
        }
    }
    c.transform(t_part_from_robot);
    c
}

/// Builds the shared part-frame data.
pub fn part_scan(
    l: &Located,
    template_spacing_mm: f64,
    graph_k: usize,
    seed: u64,
) -> Result<PartScan> {
    let t_part_from_robot = l.rigid.t_robot_from_part.inverse();
    let scan = stitched_part_scan(l, &t_part_from_robot);
    let tree = KdTree::new(&scan.points);
    let sensors = scan.point_viewpoints();
    let picks: Vec<Point3> = l
        .inputs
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
            ..Default::default()
        },
    )?;
    let prepared: Vec<Point3> = l
        .prep
        .scan
        .cloud
        .points
        .iter()
        .map(|p| t_part_from_robot * p)
        .collect();
    let prepared_normals: Vec<Vec3> = l
        .prep
        .scan
        .frames
        .normals
        .iter()
        .map(|n| t_part_from_robot.rotation * n)
        .collect();
    let prepared_views = l.prep.scan.cloud.views.clone();
    let template = Template::from_mesh(&l.inputs.cad, template_spacing_mm, graph_k, seed)?;
    let cad_query = l.inputs.cad.to_parry()?;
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
fn non_burr_data(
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

/// The views placed on the tolerance model from the non-burr points
/// (`dpts`, `dnrm`, prepared indices `didx`), with the whole scan and the
/// band's normals placed; `None` where the scan has fewer than two views of
/// enough points, and, with a warning, where the fit fails.
#[allow(clippy::too_many_arguments, clippy::type_complexity)]
fn place_scan_views(
    l: &Located,
    ps: &PartScan,
    band: &[u32],
    band_normals: &[Vec3],
    dpts: &[Point3],
    dnrm: &[Vec3],
    didx: &[usize],
    warnings: &mut Vec<String>,
    progress: &Progress,
) -> Result<Option<(Arc<ViewFit>, Vec<Point3>, Vec<Vec3>)>> {
    let (Some(pviews), Some(sviews)) = (ps.prepared_views.as_deref(), ps.scan.views.as_deref())
    else {
        return Ok(None);
    };
    let views: Vec<u32> = didx.iter().map(|&i| pviews[i]).collect();
    if !crate::planner::algorithms::views::placeable(&views) {
        return Ok(None);
    }
    progress.report(
        Stage::Segment,
        0.3,
        "placing the views on the tolerance model",
    );
    let cad = &l.prep.cad;
    let fit = match crate::planner::algorithms::views::place_views(
        (&cad.cloud.points, &cad.frames.normals),
        &l.inputs.tolerances,
        dpts,
        dnrm,
        &views,
        progress,
    ) {
        Ok(f) => f,
        Err(Error::Cancelled) => return Err(Error::Cancelled),
        Err(e) => {
            warnings.push(format!(
                "the views could not be placed on the tolerance model ({e}); TC-NICP deforms to the scan as stitched"
            ));
            return Ok(None);
        }
    };
    let scan: Vec<Point3> = ps
        .scan
        .points
        .iter()
        .zip(sviews)
        .map(|(p, v)| fit.correction(*v) * p)
        .collect();
    let normals: Vec<Vec3> = band
        .iter()
        .zip(band_normals)
        .map(|(&i, n)| fit.correction(sviews[i as usize]).rotation * n)
        .collect();
    Ok(Some((Arc::new(fit), scan, normals)))
}

/// The placed scan and band normals where the views were placed, else the
/// scan's own.
#[allow(clippy::type_complexity)]
fn placed_or<'a>(
    placed: &'a Option<(Arc<ViewFit>, Vec<Point3>, Vec<Vec3>)>,
    scan: &'a [Point3],
    band_normals: &'a [Vec3],
) -> (&'a [Point3], &'a [Vec3]) {
    match placed {
        Some((_, p, n)) => (p, n),
        None => (scan, band_normals),
    }
}

/// What the segmentation's first round reads that does not depend on the
/// burr criterion (`w1`, `w2`, `B_thr`) or on the rounds: the scan in the
/// part frame with the fitted burr plane and the template, the band, its
/// normals and its features against the nominal CAD. The pipeline keeps it
/// between runs (see [`base_key`]), so an edit of the criterion re-runs only
/// the rounds.
pub struct SegmentBase {
    pub part: Arc<PartScan>,
    pub band: Vec<u32>,
    pub normals: Vec<Vec3>,
    /// The band's features against the nominal CAD (round 1).
    pub nominal: BurrFeatures,
    pub oriented: bool,
    pub warnings: Vec<String>,
}

/// Everything [`base`] reads of the job's parameters (it is given nothing
/// else, so the pipeline's key of this struct is exactly what it depends on,
/// besides the located scan and the picks).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BaseParams {
    pub band_half_width_mm: f64,
    pub normal_k: usize,
    pub max_correspondence_mm: f64,
    pub template_spacing_mm: f64,
    pub graph_k: usize,
    pub seed: u64,
}

impl BaseParams {
    pub fn of(sp: &SegmentParams, dp: &DeformParams, seed: u64) -> Self {
        BaseParams {
            band_half_width_mm: sp.band_half_width_mm,
            normal_k: sp.normal_k,
            max_correspondence_mm: sp.max_correspondence_mm,
            template_spacing_mm: dp.template_spacing_mm,
            graph_k: dp.graph_k,
            seed,
        }
    }
}

const BAD_PARAMS: &str =
    "segment: band half-width and correspondence limit must be > 0 mm, and w1, w2, B_thr finite";

/// Band half-width and correspondence limit finite and > 0 mm.
fn band_ok(band_half_width_mm: f64, max_correspondence_mm: f64) -> bool {
    [band_half_width_mm, max_correspondence_mm]
        .iter()
        .all(|v| v.is_finite() && *v > 0.0)
}

fn check_params(sp: &SegmentParams) -> Result<()> {
    let criterion_ok = [sp.w1, sp.w2, sp.b_thr].iter().all(|v| v.is_finite());
    if !criterion_ok || !band_ok(sp.band_half_width_mm, sp.max_correspondence_mm) {
        return Err(Error::invalid(BAD_PARAMS));
    }
    Ok(())
}

/// The scan in the part frame, the burr plane, the band, its normals and its
/// features against the nominal CAD.
pub fn base(l: &Located, sp: &BaseParams, progress: &Progress) -> Result<SegmentBase> {
    if !band_ok(sp.band_half_width_mm, sp.max_correspondence_mm) {
        return Err(Error::invalid(BAD_PARAMS));
    }
    progress.report(Stage::Segment, 0.0, "scan in the part frame, burr plane");
    let ps = Arc::new(part_scan(l, sp.template_spacing_mm, sp.graph_k, sp.seed)?);
    let mut warnings = Vec::new();
    let pl = &ps.plane.plane;
    let band = burr_features::band(&ps.scan.points, pl, sp.band_half_width_mm);
    if band.is_empty() {
        let nearest = ps
            .scan
            .points
            .iter()
            .map(|p| pl.signed_distance(p).abs())
            .fold(f64::INFINITY, f64::min);
        warnings.push(format!(
            "no scan points within ±{} mm of the burr plane (the nearest is {nearest:.1} mm from it): no burr found; check the picked points",
            sp.band_half_width_mm
        ));
    }
    progress.check()?;
    let centre = ps.scan.aabb().map_or_else(Point3::origin, |b| b.center());
    let normals = burr_features::band_normals(
        &ps.scan.points,
        &ps.tree,
        &band,
        sp.normal_k.max(3),
        ps.sensors.as_deref(),
        centre,
    )?;
    let oriented = ps.sensors.is_some();
    let cad = &l.inputs.cad;
    let nominal = burr_features::features(
        &ps.scan.points,
        &band,
        &normals,
        cad,
        pl,
        sp.band_half_width_mm,
        sp.max_correspondence_mm,
        oriented,
    )?;
    Ok(SegmentBase {
        part: ps,
        band,
        normals,
        nominal,
        oriented,
        warnings,
    })
}

/// The segment stage: band, features against the nominal CAD, burr mask;
/// then `rounds - 1` times: TC-NICP of the template to the non-burr points
/// (the first from the nominal through the whole stiffness schedule, the
/// later ones continued from the round before, [`fit`]) and
/// segmentation again against the deformed CAD. The non-burr points are
/// the prepared (voxel) scan points farther than `exclude_mm` (the prep
/// voxel) from every burr point.
pub fn run(
    l: &Located,
    sp: &SegmentParams,
    dp: &DeformParams,
    exclude_mm: f64,
    seed: u64,
    progress: &Progress,
) -> Result<SegmentOutput> {
    let t0 = std::time::Instant::now();
    check_params(sp)?;
    let b = base(l, &BaseParams::of(sp, dp, seed), progress)?;
    run_from(l, &b, sp, dp, exclude_mm, progress, t0)
}

/// One round's labelling: the burr features of the band against the
/// nominal (round 1, from the base) or the deformed CAD of the round before,
/// the burr mask (`B > B_thr`) and the burr points' prepared indices.
fn label(
    b: &SegmentBase,
    placed: &Option<(Arc<ViewFit>, Vec<Point3>, Vec<Vec3>)>,
    mesh: Option<&TriMesh>,
    sp: &SegmentParams,
) -> Result<(BurrFeatures, Vec<bool>, Vec<usize>)> {
    let ps = &b.part;
    let (scan_pts, band_normals) = placed_or(placed, &ps.scan.points, &b.normals);
    let f = match mesh {
        None => b.nominal.clone(),
        Some(m) => burr_features::features(
            scan_pts,
            &b.band,
            band_normals,
            m,
            &ps.plane.plane,
            sp.band_half_width_mm,
            sp.max_correspondence_mm,
            b.oriented,
        )?,
    };
    let mask = f.mask(sp.w1, sp.w2, sp.b_thr);
    let burr_indices: Vec<usize> = b
        .band
        .iter()
        .zip(&mask)
        .filter(|(_, m)| **m)
        .map(|(&i, _)| i as usize)
        .collect();
    Ok((f, mask, burr_indices))
}

/// The segment stage's rounds on a [`base`] made with the same `sp`'s band,
/// normal and correspondence parameters and `dp`'s template ones; `t0` is
/// when the stage started (for its reported time).
pub fn run_from(
    l: &Located,
    b: &SegmentBase,
    sp: &SegmentParams,
    dp: &DeformParams,
    exclude_mm: f64,
    progress: &Progress,
    t0: std::time::Instant,
) -> Result<SegmentOutput> {
    check_params(sp)?;
    let ps = b.part.clone();
    let mut warnings = b.warnings.clone();
    let band = &b.band;
    let normals = &b.normals;
    let mut mesh: Option<TriMesh> = None;
    let mut rounds = Vec::new();
    let mut template_deformation: Option<Arc<Deformation>> = None;
    let mut projected = false;
    let mut prev: Option<Vec<bool>> = None;
    let rounds_n = sp.rounds.max(1);
    let mut out = None;
    // The views placed on the tolerance model (from the first round's
    // non-burr points): the whole scan and the band's normals placed.
    let mut placed: Option<(Arc<ViewFit>, Vec<Point3>, Vec<Vec3>)> = None;
    for r in 0..rounds_n {
        progress.check()?;
        progress.report(
            Stage::Segment,
            r as f64 / rounds_n as f64,
            &format!("segmentation round {} of {rounds_n}", r + 1),
        );
        let (f, mask, burr_indices) = label(b, &placed, mesh.as_ref(), sp)?;
        rounds.push(SegmentRound {
            against: if r == 0 { "nominal" } else { "tcnicp" }.into(),
            band_points: band.len(),
            burr_points: burr_indices.len(),
            changed: prev
                .as_ref()
                .map_or(0, |p| p.iter().zip(&mask).filter(|(a, b)| a != b).count()),
        });
        let (dpts, dnrm, didx) = non_burr_data(&ps, &burr_indices, exclude_mm);
        if r == 0 && dp.place_views {
            placed = place_scan_views(
                l,
                &ps,
                band,
                normals,
                &dpts,
                &dnrm,
                &didx,
                &mut warnings,
                progress,
            )?;
        }
        if r + 1 == rounds_n {
            out = Some((f, mask, burr_indices, dpts, dnrm, didx));
            break;
        }
        let data = (dpts, dnrm, didx);
        let init = template_deformation.as_ref().map(|d| &d.displacement[..]);
        let (d, m) = round_fit(l, &ps, data, &placed, init, dp, progress)?;
        projected |= d.history.iter().any(|h| h.projected > 0);
        mesh = Some(m);
        template_deformation = Some(Arc::new(d));
        prev = Some(mask);
    }
    let Some((features, burr, burr_indices, data_points, data_normals, data_index)) = out else {
        return Err(Error::invalid("segment: no round ran"));
    };
    if burr_indices.is_empty() && !band.is_empty() {
        warnings.push(format!(
            "no burr found: no band point has B > {} (the feed falls back to the table's top speed)",
            sp.b_thr
        ));
    }
    let score = features.score(sp.w1, sp.w2);
    let (scan_pts, band_normals) = placed_or(&placed, &ps.scan.points, normals);
    let (plane, plane_refinement) = plane_on_flash(l, &ps, band, &burr, scan_pts, band_normals);
    let data_views = ps
        .prepared_views
        .as_ref()
        .map(|v| data_index.iter().map(|&i| v[i]).collect());
    progress.report(Stage::Segment, 1.0, "done");
    Ok(SegmentOutput {
        part: ps,
        plane,
        plane_refinement,
        features,
        score,
        burr,
        burr_indices,
        rounds,
        template_deformation,
        projection_acted: projected,
        data_points,
        data_normals,
        data_views,
        view_fit: placed.map(|(f, ..)| f),
        warnings,
        seconds: t0.elapsed().as_secs_f64(),
    })
}

/// One round's TC-NICP of the template to the non-burr data (`points,
/// normals, prepared indices`; placed with their views where the views
/// were placed), continued from `init`: the deformation and the deformed CAD
/// the next round compares with. From round 2 on the points differ from
/// the round before's by the band points whose label changed, so the fit
/// continues from there.
#[allow(clippy::type_complexity)]
fn round_fit(
    l: &Located,
    ps: &PartScan,
    (dpts, dnrm, didx): (Vec<Point3>, Vec<Vec3>, Vec<usize>),
    placed: &Option<(Arc<ViewFit>, Vec<Point3>, Vec<Vec3>)>,
    init: Option<&[Vec3]>,
    dp: &DeformParams,
    progress: &Progress,
) -> Result<(Deformation, TriMesh)> {
    // The fits deform to the placed views.
    let (fpts, fnrm) = match (placed, ps.prepared_views.as_deref()) {
        (Some((fit, ..)), Some(pv)) => fit.place(&dpts, &dnrm, didx.iter().map(|&i| pv[i])),
        _ => (dpts, dnrm),
    };
    let tree = KdTree::new(&fpts);
    let target = nicp::Target {
        points: &fpts,
        normals: &fnrm,
        tree: &tree,
    };
    let spec = Some(&l.inputs.tolerances);
    let d = nicp::fit(&ps.template, &target, dp, spec, init, progress)?;
    let field = Field::new(&ps.template.nodes, &d.displacement, dp.field_k)?;
    let mesh = field.deform_mesh(&l.inputs.cad);
    Ok((d, mesh))
}

/// The burr plane turned parallel to the flash's flat faces
/// ([`refine_plane_on_flash`]), from the picks and the band points labelled
/// burr (`scan_pts`, `band_normals`: placed where the views were).
fn plane_on_flash(
    l: &Located,
    ps: &PartScan,
    band: &[u32],
    burr: &[bool],
    scan_pts: &[Point3],
    band_normals: &[Vec3],
) -> (Plane, PlaneRefinement) {
    let picks: Vec<Point3> = l
        .inputs
        .picks
        .iter()
        .map(|q| ps.t_part_from_robot * q)
        .collect();
    let flash: Vec<(Point3, Vec3)> = band
        .iter()
        .zip(burr)
        .zip(band_normals)
        .filter(|((_, &b), _)| b)
        .map(|((&i, _), n)| (scan_pts[i as usize], *n))
        .collect();
    refine_plane_on_flash(&ps.plane.plane, &picks, &flash)
}
