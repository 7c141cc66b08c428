//! The plan checks (issue 21): each fires on its constructed failure and
//! the plan is refused; the default cases pass every check; on the flange,
//! the tool never cuts into the real part.

use deburr::planner::core::progress::{Progress, Stage};
use deburr::planner::eval::metrics;
use deburr::planner::geometry::math::{Point3, Vec3};
use deburr::planner::io;
use deburr::planner::model::job::Job;
use deburr::planner::pipeline::{Pipeline, StageStatus};
use deburr::planner::synth::{self, GroundTruth, PartKind, SynthCase, SynthParams};
use std::path::{Path, PathBuf};

#[path = "common/trefoil.rs"]
mod trefoil;
use trefoil::trefoil_job;

fn case(part: PartKind, seed: u64, dir: &Path) -> (SynthCase, PathBuf) {
    let p = SynthParams {
        part,
        seed,
        ..Default::default()
    };
    let c = synth::generate(&p, &Progress::none()).unwrap();
    synth::write_case(&c, dir, "case").unwrap();
    (c, dir.join("case.deburr.toml"))
}

/// Runs the job through export; the failed checks' ids (empty: passed).
fn failed_checks(pl: &mut Pipeline, job: &Job) -> Vec<String> {
    let st = pl.run(job, Stage::Export, &Progress::none());
    if let Some((s, StageStatus::Failed { message })) = st
        .iter()
        .find(|(_, s)| matches!(s, StageStatus::Failed { .. }))
    {
        return vec![format!("stage {} failed: {message}", s.name())];
    }
    let g = &pl.export().unwrap().gate;
    let mut v: Vec<String> = g.failed_checks().map(|c| c.id.clone()).collect();
    if !g.findings.is_empty() {
        v.push(format!("{} findings", g.findings.len()));
    }
    assert_eq!(g.passed, v.is_empty(), "{v:?}");
    v
}

#[test]
fn the_flange_default_passes_and_the_tool_never_cuts_into_the_real_part() {
    let mut worst = (0.0f64, 0usize, f64::NEG_INFINITY);
    for seed in 1..=10 {
        let dir = tempfile::tempdir().unwrap();
        let (c, job_path) = case(PartKind::Flange, seed, dir.path());
        let job = Job::load(&job_path).unwrap();
        let mut pl = Pipeline::new();
        let failed = failed_checks(&mut pl, &job);
        assert!(failed.is_empty(), "seed {seed}: {failed:?}");
        let plan = pl.plan().unwrap();
        if seed == 1 {
            // The README counts the gate's checks as the gate does.
            let n = pl.export().unwrap().gate.checks.len();
            let readme = std::fs::read_to_string(
                std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("README.md"),
            )
            .unwrap();
            assert!(
                readme.contains(&format!("{n} plan checks"))
                    && readme.contains(&format!("its {n} checks"))
                    && !readme.contains(&format!("{} plan checks", n - 1)),
                "the README must count {n} plan checks"
            );
        }
        let reach = metrics::TruthReach::new(&c.truth, &c.real, &plan.path.params);
        let fit = metrics::tool_against_real(
            &plan.path,
            &c.truth,
            &c.real,
            &reach,
            plan.export.params.tool_length_mm,
        );
        assert_eq!(
            fit.tcp_crossings, 0,
            "seed {seed}: the TCP path crosses itself"
        );
        assert!(
            fit.max_penetration_mm <= 0.5,
            "seed {seed}: the tool enters the real part {:.3} mm",
            fit.max_penetration_mm
        );
        // The tool follows the wall and does not press into it.
        assert!(
            fit.median_overlap_mm <= 0.0,
            "seed {seed}: the tool presses {:.3} mm into the wall (median)",
            fit.median_overlap_mm
        );
        // The V notch is narrower than the file: bridged, and said so.
        assert!(!plan.path.unreachable.is_empty(), "seed {seed}");
        worst = (
            worst.0.max(fit.max_penetration_mm),
            worst.1.max(fit.tcp_crossings),
            worst.2.max(fit.median_overlap_mm),
        );
    }
    eprintln!(
        "flange 1-10: max penetration {:.3} mm, crossings {}, median overlap at most {:.3} mm",
        worst.0, worst.1, worst.2
    );
}

/// The flange seed 3 job, its truth and a pipeline that ran it (cached for
/// the variations).
fn flange3(dir: &Path) -> (Job, GroundTruth, Pipeline) {
    let (c, job_path) = case(PartKind::Flange, 3, dir);
    let job = Job::load(&job_path).unwrap();
    let mut pl = Pipeline::new();
    assert!(failed_checks(&mut pl, &job).is_empty());
    (job, c.truth, pl)
}

#[test]
fn limits_and_a_far_off_burr_plane_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let (job, truth, mut pl) = flange3(dir.path());
    // Absolute limits (the export stage alone re-runs).
    let mut j = job.clone();
    j.params.feed.table_mm_mm_s[0][1] = 5000.0;
    j.params.feed.max_feed_mm_s = 5000.0;
    j.params.feed.accel_mm_s2 = 1e6;
    assert!(failed_checks(&mut pl, &j).contains(&"limits.feed".to_string()));
    let mut j = job.clone();
    j.params.export.tool_length_mm = 1e9;
    assert!(failed_checks(&mut pl, &j).contains(&"limits.tool_length".to_string()));
    let mut j = job.clone();
    j.params.export.approach_mm = 1e6;
    assert!(failed_checks(&mut pl, &j).contains(&"limits.approach".to_string()));
    // The scan (and the picks) 100 m away: the work object is out of reach.
    let mut j = job.clone();
    j.t_robot_from_scan[0][3] += 100_000.0;
    for p in &mut j.burr_plane_points {
        p[0] += 100_000.0;
    }
    assert!(failed_checks(&mut pl, &j).contains(&"limits.work_object".to_string()));
    // Picks 5 mm off the parting line, along the plane's normal.
    let n = Vec3::from(truth.burr_plane_normal_robot);
    let mut j = job.clone();
    for p in &mut j.burr_plane_points {
        let q = Point3::from(*p) + n * 5.0;
        *p = [q.x, q.y, q.z];
    }
    let f = failed_checks(&mut pl, &j);
    assert!(!f.is_empty(), "picks 5 mm off passed");
    // Picks on a side wall: two points of a straight stretch of the true
    // contour, lifted 3 to 9 mm along the plane's normal, span the wall's
    // vertical plane.
    let pts: Vec<Point3> = truth
        .contour_robot
        .iter()
        .map(|p| Point3::from(*p))
        .collect();
    let (pa, pb) = (pts[0], pts[6]);
    let mut j = job.clone();
    j.burr_plane_points = [
        (pa, 3.0),
        (pb, 3.0),
        (pa, 9.0),
        (pb, 9.0),
        (pa + (pb - pa) * 0.5, 6.0),
    ]
    .iter()
    .map(|(p, h)| {
        let q = p + n * *h;
        [q.x, q.y, q.z]
    })
    .collect();
    let f = failed_checks(&mut pl, &j);
    assert!(!f.is_empty(), "picks on a side wall passed");
    eprintln!("side wall: {f:?}");
    // B_thr far too high: flash stays in the data the part is fitted to.
    let mut j = job.clone();
    j.params.segment.b_thr = 3.5;
    let f = failed_checks(&mut pl, &j);
    assert!(!f.is_empty(), "B_thr 3.5 passed");
    eprintln!("B_thr 3.5: {f:?}");
    // The plane 0.05 mm below the flange's top face, parallel to it (7.95
    // mm above the parting line): the section is the face's outer edge,
    // where there is no flash. Cut where the plane lies in the part's
    // best-fit placement, the section is that edge and not a cut across
    // the face (the located pose's small tilt crossed it); the plan is
    // refused for what is true of it, the missing flash.
    let mut j = job.clone();
    for p in &mut j.burr_plane_points {
        let q = Point3::from(*p) + n * 7.95;
        *p = [q.x, q.y, q.z];
    }
    let f = failed_checks(&mut pl, &j);
    eprintln!("plane 0.05 mm from a parallel face: {f:?}");
    assert!(
        f.iter().any(|c| c == "burr_plane.flash"),
        "plane 0.05 mm from a parallel face: {f:?}"
    );
}

#[test]
fn another_object_and_a_turned_over_part_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let (job, truth, _) = flange3(dir.path());
    // The cover's CAD against the flange's scan: another object.
    let other = tempfile::tempdir().unwrap();
    let (_, cover_job) = case(PartKind::Cover, 3, other.path());
    let cover = Job::load(&cover_job).unwrap();
    let mut j = job.clone();
    j.cad = cover.cad.clone();
    j.tolerances = cover.tolerances.clone();
    let f = failed_checks(&mut Pipeline::new(), &j);
    assert!(
        f.iter()
            .any(|c| c.starts_with("localisation") || c.starts_with("stage")),
        "{f:?}"
    );
    // The scan turned over about its centre, local registration only: the
    // CAD is located upside down.
    let scan_path = Path::new(&job.scans[0].path);
    let scan_path = if scan_path.is_absolute() {
        scan_path.to_path_buf()
    } else {
        dir.path().join(scan_path)
    };
    let mut cloud = io::load_cloud(&scan_path, io::Units::Mm).unwrap().data;
    let c = cloud.aabb().unwrap().center();
    let flip = deburr::planner::geometry::math::Iso3::translation(c.x, c.y, c.z)
        * deburr::planner::geometry::math::Iso3::rotation(Vec3::x() * std::f64::consts::PI)
        * deburr::planner::geometry::math::Iso3::translation(-c.x, -c.y, -c.z);
    cloud.transform(&flip);
    let flipped = dir.path().join("flipped.ply");
    io::write_cloud_ply(&flipped, &cloud).unwrap();
    let mut j = job.clone();
    j.scans[0].path = flipped.clone();
    for p in &mut j.burr_plane_points {
        let q = flip * Point3::from(*p);
        *p = [q.x, q.y, q.z];
    }
    j.params.rigid.global = false;
    let mut pl = Pipeline::new();
    let f = failed_checks(&mut pl, &j);
    // Local registration alone locates it upside down; the turned-over pose
    // is scored, explains far more of the scan and replaces it. Either the
    // plan is refused, or it stands on the true pose and says so.
    let margin = pose_margin(&pl);
    eprintln!("turned over: {f:?}, {margin:?}");
    if f.is_empty() {
        let t_true =
            deburr::planner::geometry::math::iso_from_rows(&truth.t_robot_from_part).unwrap();
        let t = pl.plan().unwrap().rigid.t_robot_from_part;
        let err = (flip * t_true).inverse() * t;
        assert!(
            err.translation.vector.norm() < 1.0 && err.rotation.angle().to_degrees() < 1.0,
            "turned over: passed on a pose {:.2} mm, {:.2}° off",
            err.translation.vector.norm(),
            err.rotation.angle().to_degrees()
        );
        assert_eq!(margin.0, "marginal", "{margin:?}");
        assert!(margin.1.contains("replaced"), "{margin:?}");
    }
}

/// The pose-margin check's verdict and detail.
fn pose_margin(pl: &Pipeline) -> (String, String) {
    let g = &pl.export().unwrap().gate;
    let c = g
        .checks
        .iter()
        .find(|c| c.id == "localisation.pose_margin")
        .unwrap();
    (
        format!("{:?}", c.verdict).to_lowercase(),
        format!("{:.3}: {}", c.value, c.detail),
    )
}

/// A disc with three bosses 120° apart, one wider than its twins by
/// `wider_mm`, scanned turned 120° and located locally (the CAD's bosses
/// sit on the wrong ones): the failed checks, the pose-margin check and the
/// located pose's error (mm, degrees).
fn trefoil_turned(wider_mm: f64) -> (Vec<String>, (String, String), (f64, f64)) {
    let dir = tempfile::tempdir().unwrap();
    let (j, turn) = trefoil_job(wider_mm, dir.path());
    let mut pl = Pipeline::new();
    let f = failed_checks(&mut pl, &j);
    (f, pose_margin(&pl), pose_error(&pl, &turn))
}

/// The located pose's error against the true turn (mm, degrees).
fn pose_error(pl: &Pipeline, turn: &deburr::planner::geometry::math::Iso3) -> (f64, f64) {
    let err = turn.inverse() * pl.rigid().unwrap().t_robot_from_part;
    (
        err.translation.vector.norm(),
        err.rotation.angle().to_degrees(),
    )
}

/// Issue 39, choosing a pose: the trefoil whose pose the scan leaves
/// ambiguous (a boss 1.5 mm wider than its twins) is refused with a remedy
/// for each pose; the one the truth stands for, applied to the job, plans
/// on the true pose and the check says the operator chose it; the other
/// plans on the pose it names. A name no pose has is refused, naming those
/// there are.
#[test]
fn an_ambiguous_pose_is_settled_by_the_operators_choice_stored_in_the_job() {
    use deburr::planner::model::remedy::Action;
    let dir = tempfile::tempdir().unwrap();
    let (j, turn) = trefoil_job(1.5, dir.path());
    let mut pl = Pipeline::new();
    let f = failed_checks(&mut pl, &j);
    assert!(f.iter().any(|c| c == "localisation.pose_margin"), "{f:?}");
    let gate = &pl.export().unwrap().gate;
    let choices: Vec<_> = (gate.checks.iter())
        .find(|c| c.id == "localisation.pose_margin")
        .unwrap()
        .remedies
        .iter()
        .filter(|r| matches!(r.action, Action::ChoosePose { .. }))
        .cloned()
        .collect();
    assert_eq!(choices.len(), 2, "{choices:?}");
    let mut errors = Vec::new();
    for r in &choices {
        let mut chosen = j.clone();
        r.apply(&mut chosen).unwrap();
        let Action::ChoosePose { pose } = &r.action else {
            unreachable!()
        };
        assert_eq!(&chosen.params.rigid.choose_pose, pose);
        let mut pl = Pipeline::new();
        let f = failed_checks(&mut pl, &chosen);
        assert!(!f.iter().any(|c| c == "localisation.pose_margin"), "{f:?}");
        let m = pose_margin(&pl);
        assert!(m.1.contains("chosen by the operator"), "{m:?}");
        errors.push(pose_error(&pl, &turn));
    }
    // One choice is the truth, the other 120° off it.
    errors.sort_by(|a, b| a.1.total_cmp(&b.1));
    assert!(errors[0].0 < 1.0 && errors[0].1 < 1.0, "{errors:?}");
    assert!(errors[1].1 > 60.0, "{errors:?}");
    let mut bad = j.clone();
    bad.params.rigid.choose_pose = "upside down".into();
    let f = failed_checks(&mut Pipeline::new(), &bad);
    assert!(
        f.len() == 1 && f[0].contains("stage rigid failed") && f[0].contains("\"located\""),
        "{f:?}"
    );
}

/// Issue 39, align by point pairs: the trefoil the scan leaves ambiguous,
/// aligned by four pairs clicked 1 mm off (the CAD's points and the same
/// points on the scan, stored in the job and read back from its file): the
/// plan takes the pose the pairs show, the check names the pairs, and pairs
/// that show the 120°-turned pose give that one. Pairs on one line are
/// refused before any stage works, naming the key.
#[test]
fn point_pairs_clicked_on_the_cad_and_the_scan_settle_the_pose() {
    use deburr::planner::geometry::math::Iso3;
    use deburr::planner::model::params::PointPair;
    let dir = tempfile::tempdir().unwrap();
    let (j, turn) = trefoil_job(1.5, dir.path());
    let cad = [
        [0.0, 25.0, 20.0],
        [-21.65, -12.5, 20.0],
        [45.0, 0.0, 6.0],
        [0.0, -45.0, 6.0],
    ];
    let pairs = |t: &Iso3| -> Vec<PointPair> {
        (cad.iter().enumerate())
            .map(|(k, c)| {
                let s = t * Point3::new(c[0], c[1], c[2]);
                let e = if k % 2 == 0 { 0.7 } else { -0.7 };
                PointPair {
                    cad: *c,
                    scan: [s.x + e, s.y + e, s.z],
                }
            })
            .collect()
    };
    let other = turn * Iso3::rotation(Vec3::z() * 120f64.to_radians());
    let mut errors = Vec::new();
    for t in [turn, other] {
        let mut aligned = j.clone();
        aligned.params.rigid.point_pairs = pairs(&t);
        let path = dir.path().join("aligned.deburr.toml");
        aligned.save_as(&path).unwrap();
        let aligned = Job::load(&path).unwrap();
        assert_eq!(aligned.params.rigid.point_pairs.len(), 4);
        let mut pl = Pipeline::new();
        let f = failed_checks(&mut pl, &aligned);
        assert!(
            !f.iter()
                .any(|c| c.contains("pose_margin") || c.contains("stage")),
            "{f:?}"
        );
        let m = pose_margin(&pl);
        assert!(m.1.contains("aligned by 4 point pairs"), "{m:?}");
        let fit = pl.rigid().unwrap().point_pairs.unwrap();
        eprintln!("pairs: {fit:?}, pose error {:?}", pose_error(&pl, &t));
        assert!(
            fit.clicked_rms_mm < 1.5 && fit.refined_rms_mm < 2.0,
            "{fit:?}"
        );
        errors.push(pose_error(&pl, &turn));
    }
    assert!(errors[0].0 < 1.0 && errors[0].1 < 1.0, "{errors:?}");
    assert!(errors[1].1 > 60.0, "{errors:?}");
    let mut line = j.clone();
    line.params.rigid.point_pairs = (0..4)
        .map(|k| PointPair {
            cad: [10.0 * k as f64, 0.0, 6.0],
            scan: [10.0 * k as f64, 0.0, 6.0],
        })
        .collect();
    let f = failed_checks(&mut Pipeline::new(), &line);
    assert!(
        f.len() == 1 && f[0].contains("point_pairs") && f[0].contains("collinear"),
        "{f:?}"
    );
}

/// A near-symmetric part located 120° off: with a boss 1.5 mm wider than
/// its twins the plan is refused as ambiguous or the true pose replaces the
/// located one (never the wrong pose passed); 3 mm wider, the scan clearly
/// prefers the true pose, it replaces the located one, and the check says
/// so. (The scan has no flash: `burr_plane.flash` fails too.)
#[test]
fn a_near_symmetric_mix_up_is_refused_or_corrected() {
    let (f, margin, err) = trefoil_turned(1.5);
    eprintln!("near-symmetric, 1.5 mm: {f:?}, {margin:?}, {err:?}");
    let corrected = err.0 < 1.0 && err.1 < 1.0 && margin.1.contains("replaced");
    assert!(
        f.iter().any(|c| c == "localisation.pose_margin") || corrected,
        "{f:?}, {margin:?}, {err:?}"
    );
    let (f, margin, err) = trefoil_turned(3.0);
    eprintln!("near-symmetric, 3 mm: {f:?}, {margin:?}, {err:?}");
    assert!(
        !f.iter().any(|c| c == "localisation.pose_margin"),
        "{f:?}, {margin:?}"
    );
    assert_eq!(margin.0, "marginal", "{margin:?}");
    assert!(margin.1.contains("replaced"), "{margin:?}");
    assert!(err.0 < 1.0 && err.1 < 1.0, "pose {err:?} off");
}

/// A plane on a step (issue 38): the ledge parted 0.05 mm *above* its
/// face, so the mould splits at the raised block's foot and the flash lies
/// on the ledge face. The CAD alone takes the larger outline, the ledge's
/// outer edge: a path 12 mm off the flash, which every other check passed
/// (the edge is a clean, seen wall) and the corpus exported. The flash
/// moves the path to the foot, and the gate reads it outside the path.
#[test]
fn a_plane_on_a_step_follows_the_outline_the_flash_grows_from() {
    let dir = tempfile::tempdir().unwrap();
    // The corpus's conditions (one merged scan).
    let p = SynthParams {
        part: PartKind::LedgeAbove,
        seed: 1,
        merged: true,
        ..Default::default()
    };
    let c = synth::generate(&p, &Progress::none()).unwrap();
    synth::write_case(&c, dir.path(), "case").unwrap();
    let job = Job::load(&dir.path().join("case.deburr.toml")).unwrap();
    let mut pl = Pipeline::new();
    let _ = failed_checks(&mut pl, &job);
    let path = pl.path().expect("the path stage ran");
    let step = path.step.as_ref().expect("a face of the CAD at the plane");
    assert!(step.by_flash, "{step:?}");
    assert!(
        path.warnings
            .iter()
            .any(|w| w.contains("the flash's, not the largest")),
        "{:?}",
        path.warnings
    );
    // Each contact point against the true contour (part frame).
    let truth: Vec<Point3> = c
        .truth
        .contour_part
        .iter()
        .map(|p| Point3::new(p[0], p[1], p[2]))
        .collect();
    let mut d: Vec<f64> = path
        .contact
        .iter()
        .map(|q| {
            truth
                .iter()
                .map(|t| (t - q).norm())
                .fold(f64::INFINITY, f64::min)
        })
        .collect();
    d.sort_by(f64::total_cmp);
    assert!(
        d[d.len() / 2] < 1.0,
        "median {:.2} mm from the true contour",
        d[d.len() / 2]
    );
    let gate = &pl.export().unwrap().gate;
    let outline = gate
        .checks
        .iter()
        .find(|k| k.id == "burr_plane.outline")
        .unwrap();
    assert!(outline.value > 0.9, "{outline:?}");
}
