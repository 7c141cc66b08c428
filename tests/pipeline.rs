//! The job file and the pipeline: validation, caching (a change re-runs
//! only the stages after it), determinism, cancel.

use deburr::planner::core::progress::{Progress, Stage};
use deburr::planner::model::job::Job;
use deburr::planner::pipeline::{first_changed_stage, Pipeline, StageStatus};
use deburr::planner::synth::{self, PartKind, SynthParams};
use std::path::{Path, PathBuf};

/// The pipeline's export checks against the export stage run afresh on
/// the same outputs and job.
fn same_checks_as_fresh(pl: &Pipeline, job: &Job) {
    use deburr::planner::stages::export::{self, ExportStageParams};
    let plan = pl.plan().unwrap();
    let fresh = export::run(
        &plan.export_input(),
        &ExportStageParams::of(job),
        &Progress::none(),
    )
    .unwrap();
    let json =
        |c: &[deburr::planner::stages::export::checks::Check]| serde_json::to_string(c).unwrap();
    assert_eq!(json(&plan.export.gate.checks), json(&fresh.gate.checks));
    assert_eq!(plan.export.gate.passed, fresh.gate.passed);
}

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
    // A 2 mm scan shows the wall beside every contact point once the
    // sparse wall the outlier removal would take out is read (it was
    // refused by `path.on_scanned_wall` before): the gate passes, and the
    // plan is right against the truth (checked below).
    let gate = &pl.export().unwrap().gate;
    let failed: Vec<&str> = gate.failed_checks().map(|c| c.id.as_str()).collect();
    assert!(
        gate.findings.is_empty() && failed.is_empty() && gate.passed,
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
    let te = deburr::planner::eval::metrics::trajectory_error(pl.path().unwrap(), &truth);
    assert!(
        te.followed_rmse_mm < 0.5 && te.coverage > 0.9,
        "{} mm, {} covered",
        te.followed_rmse_mm,
        te.coverage
    );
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
    // The export's checks that do not read the feeds were kept across the
    // feed edit: they are what a fresh export stage makes; a check limit's
    // edit makes them again.
    same_checks_as_fresh(&pl, &job);
    job.params.checks.max_tool_into_cad_mm = 0.01;
    pl.run(&job, Stage::Export, &Progress::none());
    same_checks_as_fresh(&pl, &job);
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

/// Issue 25's cases, each a clear error (or a result) before any work:
/// runaway size parameters, a million picks, an unwritable output folder,
/// scans in the wrong unit, a far outlier, PLY content named `.stl`, a
/// byte-order mark, a point that overflows once converted to mm.
#[test]
fn mistakes_are_named_before_the_work() {
    use deburr::planner::io::{self, Units};
    let dir = tempfile::tempdir().unwrap();
    let job_path = make_case(dir.path());
    let job = Job::load(&job_path).unwrap();
    let mut pl = Pipeline::new();
    // cad_spacing_mm = 0.001 asked for 1 TB and aborted; template 0.01 for 96 GB.
    for (edit, stage, name) in [
        (
            (|j: &mut Job| j.params.prep.cad_spacing_mm = 0.001) as fn(&mut Job),
            Stage::Prep,
            "cad_spacing_mm",
        ),
        (
            |j: &mut Job| j.params.deform.template_spacing_mm = 0.01,
            Stage::Segment,
            "template_spacing_mm",
        ),
    ] {
        let mut j = job.clone();
        edit(&mut j);
        let t0 = std::time::Instant::now();
        let r = pl.run(&j, Stage::Export, &Progress::none());
        let failed = r
            .iter()
            .find(|(_, s)| matches!(s, StageStatus::Failed { .. }));
        let Some((s, StageStatus::Failed { message })) = failed else {
            panic!("{name}: {r:?}");
        };
        assert_eq!(*s, stage);
        assert!(
            message.contains(name) && message.contains("use at least"),
            "{message}"
        );
        println!(
            "{name}: refused in {:.2} s: {message}",
            t0.elapsed().as_secs_f64()
        );
    }
    // A value out of its range (NaN, a zero count, 10^12 RANSAC
    // hypotheses that would run for hours) is refused at its stage before
    // any stage works, and by the CLI before any file is read.
    for (edit, stage, text) in [
        (
            (|j: &mut Job| j.params.prep.voxel_mm = f64::NAN) as fn(&mut Job),
            Stage::Prep,
            "params.prep.voxel_mm = NaN",
        ),
        (
            |j: &mut Job| j.params.rigid.ransac_max_iterations = 1_000_000_000_000,
            Stage::Rigid,
            "params.rigid.ransac_max_iterations = 1000000000000",
        ),
        (
            |j: &mut Job| j.params.feed.safety_factor = 0.0,
            Stage::Feed,
            "safety_factor",
        ),
    ] {
        let mut j = job.clone();
        edit(&mut j);
        let r = pl.run(&j, Stage::Export, &Progress::none());
        let ran: Vec<_> = r
            .iter()
            .filter(|(s, st)| *s > Stage::Inputs && matches!(st, StageStatus::Ran { .. }))
            .collect();
        assert!(ran.is_empty(), "{text}: {r:?}");
        let Some((s, StageStatus::Failed { message })) = r
            .iter()
            .find(|(_, s)| matches!(s, StageStatus::Failed { .. }))
        else {
            panic!("{text}: {r:?}");
        };
        assert_eq!(*s, stage);
        assert!(message.contains(text), "{message}");
        let path = dir.path().join("bad_param.deburr.toml");
        j.save_as(&path).unwrap();
        let e = deburr::cli::plan(&path, &dir.path().join("bad_out"), false)
            .unwrap_err()
            .to_string();
        assert!(e.contains(text) && e.contains("bad_param"), "{e}");
        assert!(!dir.path().join("bad_out").exists());
    }
    // 10^6 picks ran for minutes: refused when the job loads.
    let mut j = job.clone();
    j.burr_plane_points = vec![[0.0, 0.0, 0.0]; 1_000_000];
    let t0 = std::time::Instant::now();
    let e = j.validate().unwrap_err().to_string();
    assert!(
        e.contains("1000000 picks") && t0.elapsed().as_secs_f64() < 5.0,
        "{e}"
    );
    // An output folder under a file, or in a folder that cannot be written.
    let file = dir.path().join("a_file");
    std::fs::write(&file, "x").unwrap();
    let e = deburr::cli::plan(&job_path, &file.join("out"), false)
        .unwrap_err()
        .to_string();
    assert!(e.contains("is not a folder"), "{e}");
    let ro = dir.path().join("ro");
    std::fs::create_dir(&ro).unwrap();
    let mut perm = std::fs::metadata(&ro).unwrap().permissions();
    std::os::unix::fs::PermissionsExt::set_mode(&mut perm, 0o555);
    std::fs::set_permissions(&ro, perm).unwrap();
    // (root writes anywhere: the probe only fails for other users.)
    if std::fs::write(ro.join("probe"), "x").is_err() {
        let e = deburr::cli::plan(&job_path, &ro.join("out"), false)
            .unwrap_err()
            .to_string();
        assert!(e.contains("cannot write"), "{e}");
    }
    // The scan in metres declared mm, and in mm declared metres.
    let scan = io::load_cloud(&job.scans[0].path, Units::Mm).unwrap().data;
    for (scale, declared, fix) in [(0.001, "mm", "units = \"m\""), (1.0, "m", "units = \"mm\"")] {
        let mut c = scan.clone();
        c.scale(scale);
        let p = dir.path().join(format!("scan_{declared}.ply"));
        io::write_cloud_ply(&p, &c).unwrap();
        let mut j = job.clone();
        j.scans[0].path = p;
        j.scans[0].units = declared.parse().unwrap();
        let r = Pipeline::new().run(&j, Stage::Prep, &Progress::none());
        let StageStatus::Failed { message } = &r[0].1 else {
            panic!("{declared}: {r:?}");
        };
        assert!(message.contains(fix), "{message}");
    }
    // One outlier at 1e30: left out and named; the plan goes on.
    let mut c = scan.clone();
    c.points[7].x = 1e30;
    let p = dir.path().join("outlier.ply");
    io::write_cloud_ply(&p, &c).unwrap();
    let mut j = job.clone();
    j.scans[0].path = p;
    let mut pl2 = Pipeline::new();
    let r = pl2.run(&j, Stage::Rigid, &Progress::none());
    assert!(
        r.iter()
            .all(|(_, s)| !matches!(s, StageStatus::Failed { .. })),
        "{r:?}"
    );
    let notes = &pl2.inputs().unwrap().scan_files[0].notes;
    assert!(
        notes
            .iter()
            .any(|n| n.contains("1 point(s)") && n.contains("outliers")),
        "{notes:?}"
    );
    // PLY content named .stl is read as a PLY, and says so.
    let stl_named = dir.path().join("really_ply.stl");
    std::fs::copy(&job.cad.path, &stl_named).unwrap();
    let m = io::load_mesh(&stl_named, Units::Mm).unwrap();
    assert!(
        m.notes.iter().any(|n| n.contains("content is PLY")),
        "{:?}",
        m.notes
    );
    // A byte-order mark before a CSV and an ascii STL.
    let csv = dir.path().join("bom.csv");
    std::fs::write(&csv, b"\xEF\xBB\xBFx,y,z\n0,0,0\n100,0,0\n0,100,0\n").unwrap();
    let l = io::load_cloud(&csv, Units::Mm).unwrap();
    assert_eq!(l.data.len(), 3);
    assert!(l.notes.iter().any(|n| n.contains("byte-order mark")));
    let stl = dir.path().join("bom.stl");
    std::fs::write(
        &stl,
        b"\xEF\xBB\xBFsolid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 100 0 0\nvertex 0 100 0\nendloop\nendfacet\nendsolid t\n",
    )
    .unwrap();
    assert_eq!(
        io::load_mesh(&stl, Units::Mm).unwrap().data.triangles.len(),
        1
    );
    // Finite in the file, infinite in mm.
    let big = dir.path().join("big.csv");
    std::fs::write(&big, "0 0 0\n1 0 0\n1e306 0 0\n").unwrap();
    let e = io::load_cloud(&big, Units::M).unwrap_err().to_string();
    assert!(
        e.contains("big.csv") && e.contains("not finite once converted"),
        "{e}"
    );
}

/// A program is made from one known version of its inputs (issue 36): each
/// file is pinned (size, SHA-256, modification time) as it is read, and a
/// file rewritten in place afterwards is caught by `check_unchanged`, named.
/// Before, nothing recorded which content was used.
#[test]
fn an_input_rewritten_after_it_was_read_is_caught() {
    let dir = tempfile::tempdir().unwrap();
    let job = Job::load(&make_case(dir.path())).unwrap();
    let inputs = deburr::planner::stages::inputs::run_inputs(&job, &Progress::none()).unwrap();
    let scan = &inputs.scan_files[0];
    let (bytes, sha) = deburr::planner::io::sha256_file(&job.scans[0].path).unwrap();
    assert_eq!((scan.pin.bytes, &scan.pin.sha256), (bytes, &sha));
    assert!(scan
        .pin
        .modified_utc
        .as_deref()
        .is_some_and(|t| t.ends_with('Z')));
    inputs.check_unchanged().unwrap();
    // Rewritten in place, one 16 KB block changed, same size.
    let mut data = std::fs::read(&job.scans[0].path).unwrap();
    let (mid, n) = (data.len() / 2, data.len());
    for b in &mut data[mid..(mid + 16384).min(n)] {
        *b = b.wrapping_add(1);
    }
    std::fs::write(&job.scans[0].path, &data).unwrap();
    let e = inputs.check_unchanged().err().unwrap().to_string();
    assert!(
        e.contains("changed while it was being planned") && e.contains(&scan.path),
        "{e}"
    );
}
