//! Burr segmentation and (TC-)NICP on generated parts, against the
//! generator's ground truth (flash points, true displacements).

use deburr::planner::core::progress::{Progress, Stage};
use deburr::planner::eval::metrics;
use deburr::planner::model::job::Job;
use deburr::planner::model::method::Method;
use deburr::planner::pipeline::{Pipeline, StageStatus};
use deburr::planner::stages::deform::DeformOutput;
use deburr::planner::stages::inputs::Inputs;
use deburr::planner::stages::rigid::RigidOutput;
use deburr::planner::stages::segment::SegmentOutput;
use deburr::planner::synth::{self, GroundTruth, PartKind, SynthParams};
use std::sync::Arc;

struct Case {
    truth: GroundTruth,
    job: Job,
    _dir: tempfile::TempDir,
}

fn case(p: SynthParams) -> Case {
    let c = synth::generate(&p, &Progress::none()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    synth::write_case(&c, dir.path(), "case").unwrap();
    let job = Job::load(&dir.path().join("case.deburr.toml")).unwrap();
    Case {
        truth: c.truth,
        job,
        _dir: dir,
    }
}

/// The outputs the tests read, up to the deformation.
struct Run {
    inputs: Arc<Inputs>,
    rigid: Arc<RigidOutput>,
    segment: Arc<SegmentOutput>,
    deform: Arc<DeformOutput>,
}

impl std::ops::Deref for Run {
    type Target = DeformOutput;
    fn deref(&self) -> &DeformOutput {
        &self.deform
    }
}

fn run(job: &Job) -> Run {
    let mut pl = Pipeline::new();
    let r = pl.run(job, Stage::Deform, &Progress::none());
    assert!(
        r.iter()
            .take(5)
            .all(|(_, s)| matches!(s, StageStatus::Ran { .. })),
        "{r:?}"
    );
    Run {
        inputs: pl.inputs().unwrap().clone(),
        rigid: pl.rigid().unwrap().clone(),
        segment: pl.segment().unwrap().clone(),
        deform: pl.deform().unwrap().clone(),
    }
}

fn seg_scores(d: &Run, truth: &GroundTruth) -> metrics::Segmentation {
    let s = metrics::segmentation(&d.segment.burr_indices, truth);
    eprintln!(
        "{:?} noise {} mm: precision {:.4}, recall {:.4} ({} burr points, {} flash points); rounds {:?}",
        truth.params.part,
        truth.params.noise_mm,
        s.precision,
        s.recall,
        s.predicted,
        s.actual,
        d.segment.rounds
    );
    s
}

/// Every TC-NICP node inside its admissible set (about the datum frame).
fn assert_admissible(d: &Run) {
    let tc = d.get(Method::Tcnicp).unwrap();
    let t = &d.segment.part.template;
    let spec = &d.inputs.tolerances;
    let def = &tc.deformation;
    let worst = t
        .nodes
        .iter()
        .zip(&def.displacement)
        .map(|(x, v)| {
            let local = def.datum.inverse_transform_point(&(x + v)) - x;
            spec.admissible(x).excess(&local)
        })
        .fold(0.0, f64::max);
    assert!(
        worst < 1e-6,
        "a node is {worst} mm outside its admissible set"
    );
}

fn displacement_errors(d: &Run, truth: &GroundTruth) -> [f64; 3] {
    let e = |m| {
        metrics::displacement_error(&d.inputs.cad, &d.segment, d.get(m).unwrap(), truth)
            .unwrap()
            .0
    };
    let out = [e(Method::Rigid), e(Method::Nicp), e(Method::Tcnicp)];
    for m in &d.methods {
        eprintln!(
            "  {}: point-cloud RMSE {:.3} mm, {} of {} nodes projected, |v| max {:.2} mean {:.2} mm, {} iterations, {:.2} s",
            m.fit.method,
            m.fit.pointcloud_rmse_mm,
            m.deformation.report.projected_nodes,
            m.deformation.report.nodes,
            m.deformation.report.max_displacement_mm,
            m.deformation.report.mean_displacement_mm,
            m.deformation.report.iterations,
            m.deformation.report.seconds
        );
    }
    eprintln!(
        "  displacement RMSE over the CAD vertices (robot frame): rigid {:.3}, NICP {:.3}, TC-NICP {:.3} mm",
        out[0], out[1], out[2]
    );
    out
}

#[test]
fn cover_at_default_noise_segments_and_deforms() {
    let c = case(SynthParams {
        part: PartKind::Cover,
        seed: 1,
        ..Default::default()
    });
    let d = run(&c.job);
    let s = seg_scores(&d, &c.truth);
    assert!(s.precision >= 0.95 && s.recall >= 0.95, "{s:?}");
    // Three rounds, and the later ones against the deformed template fix
    // what the nominal got wrong.
    assert_eq!(d.segment.rounds.len(), 3);
    assert!(d.segment.rounds[1].changed > 0);
    let [rigid, nicp, tc] = displacement_errors(&d, &c.truth);
    assert!(tc < 0.4 * rigid, "TC-NICP {tc} mm vs rigid {rigid} mm");
    assert!(nicp < 0.4 * rigid);
    assert_admissible(&d);
    // The point-cloud fit improves on the rigid one.
    let pc = |m| d.get(m).unwrap().fit.pointcloud_rmse_mm;
    assert!(pc(Method::Tcnicp) < 0.5 * pc(Method::Rigid));
    // The chosen method's mesh follows the job (TC-NICP by default).
    assert_eq!(d.selected, Method::Tcnicp);
}

#[test]
fn flange_at_default_noise_segments() {
    let c = case(SynthParams {
        part: PartKind::Flange,
        seed: 2,
        ..Default::default()
    });
    let d = run(&c.job);
    let s = seg_scores(&d, &c.truth);
    assert!(s.precision >= 0.95 && s.recall >= 0.95, "{s:?}");
    let [rigid, _, tc] = displacement_errors(&d, &c.truth);
    assert!(tc < 0.5 * rigid, "TC-NICP {tc} mm vs rigid {rigid} mm");
}

#[test]
fn segmentation_holds_at_sigma_0_1() {
    for (part, seed) in [(PartKind::Cover, 3), (PartKind::Flange, 4)] {
        let c = case(SynthParams {
            part,
            seed,
            noise_mm: 0.1,
            ..Default::default()
        });
        let d = run(&c.job);
        let s = seg_scores(&d, &c.truth);
        assert!(s.precision >= 0.9 && s.recall >= 0.9, "{part:?}: {s:?}");
    }
}

/// Views misplaced by 2 mm / 1° (the prep stage's stitching refinement
/// off, as when the views overlap too little to refine): beyond the 0.5 mm
/// profile tolerance in places. Plain NICP follows the stitching error;
/// the views are placed on the tolerance model, which finds their errors
/// relative to one another, and TC-NICP, deforming to the placed views,
/// is clearly better than NICP with its nodes admissible.
#[test]
fn stitching_error_beyond_the_tolerances_is_found_by_placing_the_views() {
    let c = case(SynthParams {
        part: PartKind::Cover,
        seed: 1,
        stitch_mm: 2.0,
        stitch_deg: 1.0,
        ..Default::default()
    });
    let mut job = c.job.clone();
    job.params.prep.stitch = false;
    let d = run(&job);
    let tc = d.get(Method::Tcnicp).unwrap();
    let fit = tc
        .deformation
        .report
        .view_placement
        .as_ref()
        .expect("TC-NICP placed the views");
    assert_eq!(fit.views.len(), 5, "{fit:?}");
    // The views' errors relative to one another: in the part frame, view v's
    // data is L⁻¹ E_v T x (L the located pose, T the true one, E_v the
    // stitching error); placed, C_v L⁻¹ E_v T should be one motion for
    // every view. Measured on the CAD's vertices.
    let l = d.rigid.t_robot_from_part;
    let t = deburr::planner::geometry::math::iso_from_rows(&c.truth.t_robot_from_part).unwrap();
    let errs: Vec<_> = c
        .truth
        .view_stitch_error
        .iter()
        .map(|e| l.inverse() * deburr::planner::geometry::math::iso_from_rows(e).unwrap() * t)
        .collect();
    let cad = &d.inputs.cad;
    let spread = |m: &dyn Fn(usize) -> deburr::planner::geometry::math::Iso3| {
        (1..errs.len())
            .flat_map(|v| cad.vertices.iter().map(move |x| (v, x)))
            .map(|(v, x)| (m(v) * x - m(0) * x).norm())
            .fold(0.0, f64::max)
    };
    let before = spread(&|v| errs[v]);
    let after = spread(&|v| fit.correction(v as u32) * errs[v]);
    eprintln!("views disagree by up to {before:.3} mm as scanned, {after:.3} mm placed");
    assert!(before > 3.0, "{before}");
    assert!(after < 0.25 * before, "{after} mm vs {before} mm");
    assert_admissible(&d);
    // Over every CAD vertex, the unseen bottom included (measured 2026-12-16:
    // rigid 2.72, NICP 1.12, TC-NICP 0.75 mm).
    let [rigid, nicp, tcn] = displacement_errors(&d, &c.truth);
    assert!(tcn < 0.85 * nicp, "TC-NICP {tcn} mm vs NICP {nicp} mm");
    assert!(tcn < rigid);
    // Measured: precision 0.96, recall 0.82 (0.97 / 0.97 at 2 mm and
    // 0.05° before the views were placed).
    let s = seg_scores(&d, &c.truth);
    assert!(s.precision >= 0.9 && s.recall >= 0.75, "{s:?}");
}

/// Issue 8's goal where the tool goes: with views misplaced by 2 mm / 1°
/// and the stitching refinement off, TC-NICP's trajectory RMSE against the
/// true contour is at most 0.7 x plain NICP's (cover, seed 1, the whole
/// pipeline as `deburr eval` runs it; measured 0.45 vs 1.12 mm).
#[test]
fn beyond_the_tolerances_tcnicp_trajectory_is_at_most_0_7_x_nicp() {
    use deburr::planner::eval::cases::{run_case, CaseSource, Condition};
    let c = Condition {
        stitch_mm: 2.0,
        stitch_refine: false,
        ..Default::default()
    };
    let r = run_case(
        &CaseSource::family(PartKind::Cover),
        1,
        &c,
        &Progress::none(),
    )
    .unwrap();
    let rmse = |m: &str| r.get(m).unwrap().trajectory_rmse_mm;
    let (tc, nicp) = (rmse("tcnicp"), rmse("nicp"));
    eprintln!("trajectory RMSE: TC-NICP {tc:.3} mm, NICP {nicp:.3} mm");
    assert!(tc <= 0.7 * nicp, "TC-NICP {tc} mm vs NICP {nicp} mm");
    assert!(r.get("tcnicp").unwrap().max_admissible_excess_mm <= 0.05);
}

#[test]
fn a_plane_off_the_part_or_an_empty_spec_is_reported_not_fatal() {
    let c = case(SynthParams {
        part: PartKind::Flange,
        seed: 5,
        scan_spacing_mm: 1.0,
        ..Default::default()
    });
    // The picks 200 mm above the part: no band points, no burr, a message;
    // the deformation still runs on every point.
    let mut job = c.job.clone();
    for p in &mut job.burr_plane_points {
        p[2] += 200.0;
    }
    let d = run(&job);
    assert!(d.segment.burr_indices.is_empty());
    assert!(
        d.segment
            .warnings
            .iter()
            .any(|w| w.contains("no scan points within")),
        "{:?}",
        d.segment.warnings
    );
    assert!(d.get(Method::Tcnicp).is_some());
    // A spec that allows nothing: TC-NICP keeps the template rigid.
    let mut job = c.job.clone();
    job.tolerances.dimensions.clear();
    job.tolerances.profile_mm = 0.0;
    let d = run(&job);
    assert!(d
        .warnings
        .iter()
        .any(|w| w.contains("allows no deformation")));
    let tc = &d.get(Method::Tcnicp).unwrap().deformation;
    let t = &d.segment.part.template;
    let worst = t
        .nodes
        .iter()
        .zip(&tc.displacement)
        .map(|(x, v)| (tc.datum * x - (x + v)).norm())
        .fold(0.0, f64::max);
    assert!(worst < 1e-9, "a node moved {worst} mm off the rigid motion");
}
