//! Burr growth plane and burr segmentation (Zhou 2025 §2.1.1-2.1.2), and the
//! segment stage: segmentation and TC-NICP deformation alternate, so wall
//! points that the part's dimensional error puts millimetres from the
//! *nominal* CAD are judged against the deformed template instead. The
//! parts are in `algorithms/`: the scan in the part frame ([`part_scan`]),
//! the burr features ([`burr_features`]), the views placed and the rounds'
//! fits ([`rounds`]), the plane refined on the flash ([`flash_plane`]).

use crate::planner::algorithms::burr_features::{self, BurrFeatures};
use crate::planner::algorithms::flash_plane::{flash_points, refine_plane_on_flash};
use crate::planner::algorithms::nicp::Deformation;
use crate::planner::algorithms::part_scan::{self, non_burr_data, PartScanSource};
use crate::planner::algorithms::rounds::{self, label, placed_or, PlacedScan};
use crate::planner::algorithms::views::ViewFit;
use crate::planner::core::error::{Error, Result};
use crate::planner::core::progress::{Progress, Stage};
use crate::planner::geometry::math::{Plane, Point3, Vec3};
use crate::planner::geometry::mesh::TriMesh;
use crate::planner::geometry::spatial::Sampling;
use crate::planner::model::params::{DeformParams, SegmentParams};
use crate::planner::stages::inputs::Inputs;
use crate::planner::stages::prep::PrepOutput;
use crate::planner::stages::rigid::RigidOutput;
use std::sync::Arc;

pub use crate::planner::algorithms::flash_plane::PlaneRefinement;
pub use crate::planner::algorithms::part_scan::PartScan;
pub use crate::planner::algorithms::rounds::{BaseParams, SegmentBase, SegmentRound};

/// What the stages after the rigid one start from: the outputs of the
/// stages before, borrowed.
#[derive(Clone, Copy)]
pub struct Located<'a> {
    pub inputs: &'a Inputs,
    pub prep: &'a PrepOutput,
    pub rigid: &'a RigidOutput,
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
    /// The scan's measured sampling (the prep stage's), where measured.
    pub sampling: Option<Sampling>,
    pub warnings: Vec<String>,
    pub seconds: f64,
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
    let corrections: Vec<_> = l
        .prep
        .views
        .iter()
        .map(|r| (r.view, r.correction))
        .collect();
    let source = PartScanSource {
        scan: &l.inputs.scan,
        picks: &l.inputs.picks,
        corrections: &corrections,
        prepared: &l.prep.scan,
        cad: &l.inputs.cad,
        t_robot_from_part: l.rigid.t_robot_from_part,
    };
    let ps = Arc::new(part_scan::part_scan(
        &source,
        sp.template_spacing_mm,
        sp.graph_k,
        sp.seed,
        sp.band_half_width_mm,
    )?);
    let pl = &ps.plane.plane;
    let band = burr_features::band(&ps.scan.points, pl, sp.band_half_width_mm);
    let warnings: Vec<String> =
        burr_features::empty_band(&band, &ps.scan.points, pl, sp.band_half_width_mm)
            .into_iter()
            .collect();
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
        sampling: l.prep.sampling,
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
    let r = run_rounds(l, b, sp, dp, exclude_mm, progress)?;
    output(l, b, sp, r, progress, t0)
}

/// What the rounds leave: every round's counts, the last TC-NICP fit of the
/// template, whether its projection acted, the views' placement, the
/// warnings, and the final round's features, mask, burr indices and
/// non-burr data (points, normals, prepared indices).
struct Rounds {
    rounds: Vec<SegmentRound>,
    template_deformation: Option<Arc<Deformation>>,
    projected: bool,
    placed: Option<PlacedScan>,
    warnings: Vec<String>,
    features: BurrFeatures,
    burr: Vec<bool>,
    burr_indices: Vec<usize>,
    data: (Vec<Point3>, Vec<Vec3>, Vec<usize>),
}

/// The rounds: label, then (but in the last) TC-NICP of the template to the
/// non-burr points; the views placed after the first round's labelling.
fn run_rounds(
    l: &Located,
    b: &SegmentBase,
    sp: &SegmentParams,
    dp: &DeformParams,
    exclude_mm: f64,
    progress: &Progress,
) -> Result<Rounds> {
    let ps = &b.part;
    let mut warnings = b.warnings.clone();
    let mut mesh: Option<TriMesh> = None;
    let mut rounds = Vec::new();
    let mut template_deformation: Option<Arc<Deformation>> = None;
    let mut projected = false;
    let mut prev: Option<Vec<bool>> = None;
    let rounds_n = sp.rounds.max(1);
    // The views placed on the tolerance model (from the first round's
    // non-burr points): the whole scan and the band's normals placed.
    let mut placed: Option<PlacedScan> = None;
    for r in 0..rounds_n {
        progress.check()?;
        progress.report(
            Stage::Segment,
            r as f64 / rounds_n as f64,
            &format!("segmentation round {} of {rounds_n}", r + 1),
        );
        let (f, mask, burr_indices) = label(b, placed.as_ref(), mesh.as_ref(), sp)?;
        rounds.push(SegmentRound {
            against: if r == 0 { "nominal" } else { "tcnicp" }.into(),
            band_points: b.band.len(),
            burr_points: burr_indices.len(),
            changed: prev
                .as_ref()
                .map_or(0, |p| p.iter().zip(&mask).filter(|(a, b)| a != b).count()),
        });
        let data = non_burr_data(ps, &burr_indices, exclude_mm);
        if r == 0 && dp.place_views {
            placed = place_views(l, b, &data, &mut warnings, progress)?;
        }
        if r + 1 == rounds_n {
            return Ok(Rounds {
                rounds,
                template_deformation,
                projected,
                placed,
                warnings,
                features: f,
                burr: mask,
                burr_indices,
                data,
            });
        }
        let init = template_deformation.as_ref().map(|d| &d.displacement[..]);
        let cad = &l.inputs.cad;
        let spec = (
            &l.inputs.tolerances,
            2.0 * b.sampling.map_or(0.0, |s| s.noise_mm),
        );
        let (d, m) = rounds::round_fit(cad, spec, ps, data, placed.as_ref(), init, dp, progress)?;
        projected |= d.history.iter().any(|h| h.projected > 0);
        mesh = Some(m);
        template_deformation = Some(Arc::new(d));
        prev = Some(mask);
    }
    Err(Error::invalid("segment: no round ran"))
}

/// The views placed on the tolerance model from the non-burr `data`.
fn place_views(
    l: &Located,
    b: &SegmentBase,
    (dpts, dnrm, didx): &(Vec<Point3>, Vec<Vec3>, Vec<usize>),
    warnings: &mut Vec<String>,
    progress: &Progress,
) -> Result<Option<PlacedScan>> {
    let cad = &l.prep.cad;
    rounds::place_scan_views(
        (&cad.cloud.points, &cad.frames.normals),
        &l.inputs.tolerances,
        &b.part,
        &b.band,
        &b.normals,
        dpts,
        dnrm,
        didx,
        warnings,
        progress,
    )
}

/// The stage's output from its rounds: the score, the plane refined on the
/// flash, the data's views.
fn output(
    l: &Located,
    b: &SegmentBase,
    sp: &SegmentParams,
    r: Rounds,
    progress: &Progress,
    t0: std::time::Instant,
) -> Result<SegmentOutput> {
    let (ps, band) = (b.part.clone(), &b.band);
    let mut warnings = r.warnings;
    if r.burr_indices.is_empty() && !band.is_empty() {
        warnings.push(format!(
            "no burr found: no band point has B > {} (the feed falls back to the table's top speed)",
            sp.b_thr
        ));
    }
    let score = r.features.score(sp.w1, sp.w2);
    let (scan_pts, band_normals) = placed_or(r.placed.as_ref(), &ps.scan.points, &b.normals);
    let picks: Vec<Point3> = l
        .inputs
        .picks
        .iter()
        .map(|q| ps.t_part_from_robot * q)
        .collect();
    let flash = flash_points(band, &r.burr, scan_pts, band_normals);
    let (plane, plane_refinement) = refine_plane_on_flash(&ps.plane.plane, &picks, &flash);
    let (data_points, data_normals, data_index) = r.data;
    let data_views = ps
        .prepared_views
        .as_ref()
        .map(|v| data_index.iter().map(|&i| v[i]).collect());
    progress.report(Stage::Segment, 1.0, "done");
    Ok(SegmentOutput {
        part: ps,
        plane,
        plane_refinement,
        features: r.features,
        score,
        burr: r.burr,
        burr_indices: r.burr_indices,
        rounds: r.rounds,
        template_deformation: r.template_deformation,
        projection_acted: r.projected,
        data_points,
        data_normals,
        data_views,
        view_fit: r.placed.map(|p| p.fit),
        sampling: b.sampling,
        warnings,
        seconds: t0.elapsed().as_secs_f64(),
    })
}
