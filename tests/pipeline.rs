//! The job file and the pipeline: validation, caching (a change re-runs
//! only the stages after it), determinism, cancel.

use deburr::planner::core::progress::{Progress, Stage};
use deburr::planner::model::job::Job;
use deburr::planner::pipeline::{first_changed_stage, Pipeline, StageStatus};
use deburr::planner::synth::{self, PartKind, SynthParams};
use std::path::{Path, PathBuf};

fn make_case(dir: &Path) -> PathBuf {
    let p = SynthParams {
        part: PartKind::Cover,
        seed: 3,
        scan_spacing_mm: 2.0,
        ..Default::default()
    };
    let c = synth::generate(&p, &Progress::none()).unwrap();
    synth::write_case(&c, dir, "cover").unwrap();
    dir.join("cover.deburr.toml")
}

#[test]
fn cache_reruns_only_what_changed() {
    let dir = tempfile::tempdir().unwrap();
    let job_path = make_case(dir.path());
    let mut job = Job::load(&job_path).unwrap();
    let mut pl = Pipeline::new();
    let r1 = pl.run(&job, Stage::Export, &Progress::none());
    assert!(
        matches!(r1[0], (Stage::Inputs, StageStatus::Ran { .. })),
        "{r1:?}"
    );
    assert!(
        matches!(r1[1], (Stage::Prep, StageStatus::Ran { .. })),
        "{r1:?}"
    );
    assert!(
        matches!(r1[2], (Stage::Rigid, StageStatus::Ran { .. })),
        "{r1:?}"
    );
    assert!(
        matches!(r1[3], (Stage::Segment, StageStatus::Ran { .. })),
        "{r1:?}"
    );
    assert!(
        matches!(r1[4], (Stage::Deform, StageStatus::Ran { .. })),
        "{r1:?}"
    );
    assert!(
        r1[5..]
            .iter()
            .all(|(_, s)| matches!(s, StageStatus::Ran { .. })),
        "{r1:?}"
    );
    // A 2 mm scan does not show the wall beside every contact point (the
    // flash hides it near the plane): the gate refuses for that, and for
    // nothing else.
    let gate = &pl.export().unwrap().gate;
    let failed: Vec<&str> = gate.failed_checks().map(|c| c.id.as_str()).collect();
    assert!(
        gate.findings.is_empty() && failed == ["path.on_scanned_wall"],
        "{}",
        gate.describe(10)
    );
    assert_eq!(r1.len(), Stage::ALL.len());
    // The located part is near where the generator put it (a coarse 2 mm
    // scan with flash and 3 % deformation: a sanity check, not the accuracy
    // targets, which tests/register.rs holds).
    let truth: deburr::planner::synth::GroundTruth =
        serde_json::from_slice(&std::fs::read(dir.path().join("ground_truth.json")).unwrap())
            .unwrap();
    let truth = deburr::planner::geometry::math::iso_from_rows(&truth.t_robot_from_part).unwrap();
    let located = pl.rigid().unwrap().t_robot_from_part;
    let e = truth.inverse() * located;
    assert!(
        e.rotation.angle().to_degrees() < 1.0 && e.translation.vector.norm() < 3.0,
        "rigid stage is {} deg / {} mm off",
        e.rotation.angle().to_degrees(),
        e.translation.vector.norm()
    );
    let first = pl.inputs().unwrap().clone();
    // Same job: everything cached.
    let r2 = pl.run(&job, Stage::Export, &Progress::none());
    assert_eq!(r2[0], (Stage::Inputs, StageStatus::Cached));
    assert_eq!(r2[2], (Stage::Rigid, StageStatus::Cached));
    // A rigid parameter re-runs rigid, not prep.
    job.params.rigid.tukey_mm = 3.0;
    let r3 = pl.run(&job, Stage::Export, &Progress::none());
    assert_eq!(r3[1], (Stage::Prep, StageStatus::Cached));
    assert!(
        matches!(r3[2], (Stage::Rigid, StageStatus::Ran { .. })),
        "{r3:?}"
    );
    // A later stage's parameter re-runs neither.
    job.params.segment.b_thr = 0.3;
    let r4 = pl.run(&job, Stage::Export, &Progress::none());
    assert_eq!(r4[2], (Stage::Rigid, StageStatus::Cached));
    assert!(
        matches!(r4[3], (Stage::Segment, StageStatus::Ran { .. })),
        "{r4:?}"
    );
    // A feed parameter re-runs feed and export; a height parameter heights too.
    job.params.feed.safety_factor = 0.6;
    let r = pl.run(&job, Stage::Export, &Progress::none());
    assert_eq!(r[5], (Stage::Path, StageStatus::Cached));
    assert_eq!(r[6], (Stage::Heights, StageStatus::Cached));
    assert!(
        matches!(r[7], (Stage::Feed, StageStatus::Ran { .. })),
        "{r:?}"
    );
    assert!(
        matches!(r[8], (Stage::Export, StageStatus::Ran { .. })),
        "{r:?}"
    );
    job.params.heights.cell_mm = 0.5;
    let r = pl.run(&job, Stage::Export, &Progress::none());
    assert_eq!(r[5], (Stage::Path, StageStatus::Cached));
    assert!(
        matches!(r[6], (Stage::Heights, StageStatus::Ran { .. })),
        "{r:?}"
    );
    // The method re-runs deform only.
    job.method = deburr::planner::model::method::Method::Nicp;
    let r5 = pl.run(&job, Stage::Export, &Progress::none());
    assert_eq!(r5[3], (Stage::Segment, StageStatus::Cached));
    assert!(
        matches!(r5[4], (Stage::Deform, StageStatus::Ran { .. })),
        "{r5:?}"
    );
    job.method = deburr::planner::model::method::Method::Hybrid;
    let r6 = pl.run(&job, Stage::Export, &Progress::none());
    assert_eq!(r6[3], (Stage::Segment, StageStatus::Cached));
    assert!(
        matches!(r6[4], (Stage::Deform, StageStatus::Ran { .. })),
        "{r6:?}"
    );
    let d = pl.deform().unwrap().clone();
    assert!(d.variants.is_some());
    assert_eq!(d.chosen().unwrap().fit.method, "hybrid");
    // A pick re-runs the segmentation and what follows, not the loading,
    // stitching or registration (the app's picks are part of the job).
    let before = job.clone();
    job.burr_plane_points[0][2] += 0.5;
    assert_eq!(first_changed_stage(&before, &job), Some(Stage::Segment));
    let r7 = pl.run(&job, Stage::Export, &Progress::none());
    assert_eq!(r7[0], (Stage::Inputs, StageStatus::Cached));
    assert_eq!(r7[2], (Stage::Rigid, StageStatus::Cached));
    assert!(
        matches!(r7[3], (Stage::Segment, StageStatus::Ran { .. })),
        "{r7:?}"
    );
    let i = pl.inputs().unwrap().clone();
    assert_eq!(i.picks, job.picks());
    assert_eq!(i.burr_plane, Some(job.burr_plane().unwrap().0));
    // Which stage an edit invalidates, as the app marks them stale.
    let mut e = job.clone();
    assert_eq!(first_changed_stage(&job, &e), None);
    e.params.feed.safety_factor = 0.5;
    assert_eq!(first_changed_stage(&job, &e), Some(Stage::Feed));
    e.params.deform.alpha = 2.0;
    assert_eq!(first_changed_stage(&job, &e), Some(Stage::Segment));
    e.params.prep.voxel_mm = 2.0;
    assert_eq!(first_changed_stage(&job, &e), Some(Stage::Prep));
    e.seed += 1;
    assert_eq!(first_changed_stage(&job, &e), Some(Stage::Inputs));
    // Changing what the inputs stage reads re-runs it.
    job.t_robot_from_scan[0][3] += 0.5;
    assert!(matches!(
        pl.run(&job, Stage::Inputs, &Progress::none())[0].1,
        StageStatus::Ran { .. }
    ));
    // Results are identical for the same job.
    let mut fresh = Pipeline::new();
    let job2 = Job::load(&job_path).unwrap();
    fresh.run(&job2, Stage::Rigid, &Progress::none());
    let again = fresh.inputs().unwrap().clone();
    assert_eq!(first.scan.points, again.scan.points);
    assert_eq!(first.cad, again.cad);
    assert_eq!(first.burr_plane, again.burr_plane);
    let mut third = Pipeline::new();
    third.run(&job2, Stage::Rigid, &Progress::none());
    assert_eq!(
        fresh.rigid().unwrap().t_robot_from_part,
        third.rigid().unwrap().t_robot_from_part,
        "same job, same pose"
    );
    // A run stopped at `inputs` reports only that stage.
    assert_eq!(fresh.run(&job2, Stage::Inputs, &Progress::none()).len(), 1);
}

#[test]
fn cancel_stops_a_stage() {
    let dir = tempfile::tempdir().unwrap();
    let job = Job::load(&make_case(dir.path())).unwrap();
    let progress = Progress::none();
    progress.cancel();
    let r = Pipeline::new().run(&job, Stage::Export, &progress);
    assert!(
        matches!(&r[0].1, StageStatus::Failed { message } if message.contains("cancelled")),
        "{r:?}"
    );
    let p = SynthParams {
        scan_spacing_mm: 2.0,
        ..Default::default()
    };
    assert!(synth::generate(&p, &progress).is_err());
}

#[test]
fn bad_jobs_give_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let job_path = make_case(dir.path());
    let text = std::fs::read_to_string(&job_path).unwrap();
    let write = |name: &str, t: &str| {
        let p = dir.path().join(name);
        std::fs::write(&p, t).unwrap();
        p
    };
    let job = Job::load(&job_path).unwrap();
    let pts = |v: &[[f64; 3]]| {
        let mut j = job.clone();
        j.burr_plane_points = v.to_vec();
        j.burr_plane().unwrap_err().to_string()
    };
    assert!(pts(&job.burr_plane_points[..2]).contains("at least 3"));
    assert!(pts(&[
        [0.0, 0.0, 0.0],
        [1.0, 1.0, 1.0],
        [2.0, 2.0, 2.0],
        [3.0, 3.0, 3.0]
    ])
    .contains("collinear"));
    assert!(pts(&[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, f64::NAN, 0.0]]).contains("non-finite"));
    // A job still being set up (no picks yet) loads; planning it says what
    // is missing before any work, and writes nothing.
    let mut unpicked = job.clone();
    unpicked.burr_plane_points.clear();
    let unpicked_path = dir.path().join("unpicked.deburr.toml");
    unpicked.save_as(&unpicked_path).unwrap();
    assert!(Job::load(&unpicked_path)
        .unwrap()
        .burr_plane_points
        .is_empty());
    let out = dir.path().join("unpicked_out");
    let e = deburr::cli::plan(&unpicked_path, &out, false)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("unpicked.deburr.toml") && e.contains("at least 3") && e.contains("Ctrl-click"),
        "{e}"
    );
    assert!(!out.exists());
    let missing = write(
        "missing.deburr.toml",
        &text.replace("path = \"cad.ply\"", "path = \"nope.ply\""),
    );
    let e = Job::load(&missing).unwrap_err().to_string();
    assert!(
        e.contains("missing.deburr.toml") && e.contains("nope.ply") && e.contains("does not exist"),
        "{e}"
    );
    let typo = write(
        "typo.deburr.toml",
        &text.replace("[params.prep]\n", "[params.prep]\nvoxel_size = 2.0\n"),
    );
    let e = Job::load(&typo).unwrap_err().to_string();
    assert!(e.contains("voxel_size"), "{e}");
    let badtol = write(
        "tol.deburr.toml",
        &text.replacen("levels = 5", "levels = 1", 1),
    );
    assert!(Job::load(&badtol)
        .unwrap_err()
        .to_string()
        .contains("levels"));
    let rot = write(
        "rot.deburr.toml",
        &text.replacen(
            "T_robot_from_scan = [[1.0,",
            "T_robot_from_scan = [[2.0,",
            1,
        ),
    );
    assert!(Job::load(&rot)
        .unwrap_err()
        .to_string()
        .contains("not a rotation"));
    // A job written back is read back the same.
    let back = write("back.deburr.toml", &job.to_toml().unwrap());
    let reread = Job::load(&back).unwrap();
    assert_eq!(reread.params, job.params);
    assert_eq!(reread.tolerances, job.tolerances);
    assert_eq!(reread.burr_plane_points, job.burr_plane_points);
}

#[test]
fn planner_never_imports_gui_crates() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("src/planner");
    let mut stack = vec![root];
    let mut n = 0;
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
                continue;
            }
            let text = std::fs::read_to_string(&p).unwrap();
            for bad in ["egui", "eframe", "wgpu", "rfd::"] {
                for (i, line) in text.lines().enumerate() {
                    let code = line.split("//").next().unwrap_or("");
                    assert!(
                        !code.contains(bad),
                        "{}:{}: planner uses `{bad}`",
                        p.display(),
                        i + 1
                    );
                }
            }
            n += 1;
        }
    }
    assert!(n > 10);
}

#[test]
fn job_saved_elsewhere_loads_the_same_inputs() {
    let dir = tempfile::tempdir().unwrap();
    let job_path = make_case(dir.path());
    let mut job = Job::load(&job_path).unwrap();
    job.params.segment.b_thr = 1.25;
    job.burr_plane_points.pop();
    for target in [
        dir.path().join("a").join("b").join("moved.deburr.toml"),
        dir.path().join("same.deburr.toml"),
    ] {
        std::fs::create_dir_all(target.parent().unwrap()).unwrap();
        job.save_as(&target).unwrap();
        let text = std::fs::read_to_string(&target).unwrap();
        assert!(
            !text.contains(dir.path().to_str().unwrap()),
            "paths are relative:\n{text}"
        );
        let back = Job::load(&target).unwrap();
        assert_eq!(back.params, job.params);
        assert_eq!(back.burr_plane_points, job.burr_plane_points);
        assert_eq!(
            back.cad.path.canonicalize().unwrap(),
            job.cad.path.canonicalize().unwrap()
        );
        assert_eq!(
            back.scans[0].path.canonicalize().unwrap(),
            job.scans[0].path.canonicalize().unwrap()
        );
    }
}
