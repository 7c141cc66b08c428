//! The segmentation's rounds: what the first round reads that does not
//! depend on the burr criterion ([`SegmentBase`]), one round's labelling
//! ([`label`]), and what the rounds share with TC-NICP: the views placed on
//! the tolerance model from the non-burr points (the whole scan and the
//! band's normals placed), and one round's TC-NICP fit of the template to
//! the non-burr data, giving the deformed CAD the next round compares with.

use crate::planner::algorithms::beyond_wall;
use crate::planner::algorithms::burr_features::{self, BurrFeatures};
use crate::planner::algorithms::nicp::{self, Deformation, Field};
use crate::planner::algorithms::part_scan::PartScan;
use crate::planner::algorithms::views::ViewFit;
use crate::planner::core::error::{Error, Result};
use crate::planner::core::progress::{Progress, Stage};
use crate::planner::geometry::math::{Point3, Vec3};
use crate::planner::geometry::mesh::TriMesh;
use crate::planner::geometry::spatial::{KdTree, Sampling};
use crate::planner::model::params::{DeformParams, SegmentParams};
use crate::planner::model::tolerance::ToleranceSpec;
use serde::Serialize;
use std::sync::Arc;

/// The views' placement and the scan and band normals it moves.
pub struct PlacedScan {
    pub fit: Arc<ViewFit>,
    pub scan: Vec<Point3>,
    pub normals: Vec<Vec3>,
}

/// The placed scan and band normals where the views were placed, else the
/// scan's own.
pub fn placed_or<'a>(
    placed: Option<&'a PlacedScan>,
    scan: &'a [Point3],
    band_normals: &'a [Vec3],
) -> (&'a [Point3], &'a [Vec3]) {
    match placed {
        Some(p) => (&p.scan, &p.normals),
        None => (scan, band_normals),
    }
}

/// The views placed on the tolerance model from the non-burr points
/// (`dpts`, `dnrm`, prepared indices `didx`), with the whole scan and the
/// band's normals placed; `None` where the scan has fewer than two views of
/// enough points, and, with a warning, where the fit fails.
#[allow(clippy::too_many_arguments)]
pub fn place_scan_views(
    cad: (&[Point3], &[Vec3]),
    tolerances: &ToleranceSpec,
    ps: &PartScan,
    band: &[u32],
    band_normals: &[Vec3],
    dpts: &[Point3],
    dnrm: &[Vec3],
    didx: &[usize],
    warnings: &mut Vec<String>,
    progress: &Progress,
) -> Result<Option<PlacedScan>> {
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
    let fit = match crate::planner::algorithms::views::place_views(
        cad, tolerances, dpts, dnrm, &views, progress,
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
    Ok(Some(PlacedScan {
        fit: Arc::new(fit),
        scan,
        normals,
    }))
}

/// One round's TC-NICP of the template to the non-burr data (`points,
/// normals, prepared indices`, their uncertainty beside the tolerances; placed with their views where the views
/// were placed), continued from `init`: the deformation and the deformed CAD
/// the next round compares with. From round 2 on the points differ from
/// the round before's by the band points whose label changed, so the fit
/// continues from there.
#[allow(clippy::too_many_arguments)]
pub fn round_fit(
    cad: &TriMesh,
    (tolerances, uncertainty_mm): (&ToleranceSpec, f64),
    ps: &PartScan,
    (dpts, dnrm, didx): (Vec<Point3>, Vec<Vec3>, Vec<usize>),
    placed: Option<&PlacedScan>,
    init: Option<&[Vec3]>,
    dp: &DeformParams,
    progress: &Progress,
) -> Result<(Deformation, TriMesh)> {
    // The fits deform to the placed views.
    let (fpts, fnrm) = match (placed, ps.prepared_views.as_deref()) {
        (Some(pl), Some(pv)) => pl.fit.place(&dpts, &dnrm, didx.iter().map(|&i| pv[i])),
        _ => (dpts, dnrm),
    };
    let tree = KdTree::new(&fpts);
    let target = nicp::Target {
        points: &fpts,
        normals: &fnrm,
        tree: &tree,
        uncertainty_mm,
    };
    let spec = Some(tolerances);
    let d = nicp::fit(&ps.template, &target, dp, spec, init, progress)?;
    let field = Field::new(&ps.template.nodes, &d.displacement, dp.field_k)?;
    let mesh = field.deform_mesh(cad);
    Ok((d, mesh))
}

/// What the segmentation's first round reads that does not depend on the
/// burr criterion (`w1`, `w2`, `B_thr`) or on the rounds: the scan in the
/// part frame with the fitted burr plane and the template, the band, its
/// normals and its features against the nominal CAD. The pipeline keeps it
/// between runs (its key: the located scan, the picks and `BaseParams`), so an edit of the criterion re-runs only
/// the rounds.
pub struct SegmentBase {
    pub part: Arc<PartScan>,
    pub band: Vec<u32>,
    pub normals: Vec<Vec3>,
    /// The band's features against the nominal CAD (round 1).
    pub nominal: BurrFeatures,
    pub oriented: bool,
    /// The scan's measured sampling (how far flash must stand beyond the
    /// wall beside it to be told from the wall's own scatter).
    pub sampling: Option<Sampling>,
    pub warnings: Vec<String>,
}

/// One round's labelling: the burr features of the band against the
/// nominal (round 1, from the base) or the deformed CAD of the round before,
/// the burr mask (`B > B_thr`) and the burr points' prepared indices.
pub fn label(
    b: &SegmentBase,
    placed: Option<&PlacedScan>,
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
    let mut mask = f.mask(sp.w1, sp.w2, sp.b_thr);
    // The flash's end face that B keeps as part: beyond the wall beside it.
    let (spacing, scatter) = b
        .sampling
        .map_or((0.0, 0.0), |s| (s.spacing_mm, s.noise_mm));
    let band = beyond_wall::Band {
        points: scan_pts,
        band: &b.band,
        normals: band_normals,
        cad_normals: &f.cad_normal,
        burr: &mask,
    };
    let beyond = beyond_wall::beyond_wall(
        &band,
        &ps.plane.plane,
        beyond_wall::margin_mm(scatter),
        beyond_wall::along_mm(spacing),
    );
    for (m, x) in mask.iter_mut().zip(beyond) {
        *m |= x;
    }
    let burr_indices: Vec<usize> = b
        .band
        .iter()
        .zip(&mask)
        .filter(|(_, m)| **m)
        .map(|(&i, _)| i as usize)
        .collect();
    Ok((f, mask, burr_indices))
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
