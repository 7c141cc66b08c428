//! The app as a person at a cell meets it in the first hour (issue 37),
//! in egui_kittest's headless harness with the wgpu renderer: picks that
//! leave the plane's tilt open wait for one across the part, Recent without
//! deleted files, a new job with no demo behind it, the arm out of the way.
#![cfg(feature = "gui")]

#[path = "common/app.rs"]
mod app;
use app::{cover, wait};

use deburr::app::DeburrApp;
use deburr::planner::synth;
use egui_kittest::kittest::Queryable;
use egui_kittest::Harness;

/// Issue 37: picks that leave the plane's tilt open (three along one side
/// of the part) make the segmentation wait, shown grey with what it waits
/// for, never red "failed"; the picks panel asks for a pick across the
/// part. Two picks on the far side fix the plane: the plan comes, its plane
/// that of the generator's picks.
#[test]
fn picks_along_one_side_wait_for_a_pick_across_the_part() {
    use deburr::app::state::StageState;
    use deburr::planner::core::progress::Stage;
    use deburr::planner::geometry::math::Point3;
    if !app::gpu_available() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let mut case = cover(5);
    let full: Vec<Point3> = case.job.picks();
    let (true_plane, _) = case.job.burr_plane().unwrap();
    // The two picks farthest apart, and one between them 3 mm to the side
    // (in the plane): nearly one line.
    let (mut a, mut b) = (0, 1);
    for i in 0..full.len() {
        for j in i + 1..full.len() {
            if (full[i] - full[j]).norm() > (full[a] - full[b]).norm() {
                (a, b) = (i, j);
            }
        }
    }
    let along = (full[b] - full[a]).normalize();
    let side = true_plane.normal.cross(&along).normalize();
    let mid = full[a] + (full[b] - full[a]) * 0.5 + side * 3.0;
    case.job.burr_plane_points = [full[a], full[b], mid]
        .iter()
        .map(|q| [q.x, q.y, q.z])
        .collect();
    synth::write_case(&case, dir.path(), "arc").unwrap();
    let mut h = app::app_on(dir.path().join("arc.deburr.toml"), [1300.0, 1000.0], None);
    let segment = |a: &DeburrApp| {
        a.run
            .stages
            .iter()
            .find(|s| s.0 == Stage::Segment)
            .map(|s| s.1.clone())
    };
    wait(&mut h, "the segmentation waiting", 600, |a| {
        !a.run.running && matches!(segment(a), Some(StageState::NeedsInput(_)))
    });
    let Some(StageState::NeedsInput(m)) = segment(h.state()) else {
        unreachable!()
    };
    assert!(m.contains("across the part"), "{m}");
    assert!(h.query_by_label_contains("failed").is_none(), "nothing red");
    assert!(h
        .query_by_label_contains("waiting: the picks lie nearly along one line")
        .is_some());
    assert!(h
        .query_by_label_contains("Waiting for a pick across the part")
        .is_some());
    assert!(h.state().results.plan.is_none());
    // Picks on the far side of the line.
    let far: Vec<Point3> = {
        let mut v: Vec<(f64, Point3)> = full
            .iter()
            .map(|q| ((q - full[a]).dot(&side).abs(), *q))
            .collect();
        v.sort_by(|x, y| y.0.total_cmp(&x.0));
        v.iter().take(2).map(|x| x.1).collect()
    };
    for q in far {
        h.state_mut()
            .handle(deburr::app::viewport::Event::AddPick(q));
    }
    wait(&mut h, "the plan", 600, |a| {
        !a.run.running && a.results.plan.is_some()
    });
    let f = match &h.state().doc.plane {
        Some(Ok(f)) => f.clone(),
        other => panic!("no plane: {other:?}"),
    };
    assert!(f.spread.fixes_tilt(), "{:?}", f.spread);
    let tilt = f.plane.normal.angle(&true_plane.normal).to_degrees();
    assert!(tilt < 1.0, "the plane is off the generator's by {tilt} deg");
}

/// Issue 37: a Recent entry whose file was deleted. Gone at start: taken
/// off the list, and the menu says how many. Deleted while the app runs and
/// then chosen: the message says it no longer exists and was taken off the
/// list, in words (no "os error 2"), and the job that is open stays open
/// with its status (not "failed").
#[test]
fn recent_drops_a_deleted_job_file_and_says_so() {
    use deburr::app::action::Action;
    use deburr::app::state::UiSettings;
    if !app::gpu_available() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let case = cover(5);
    synth::write_case(&case, dir.path(), "a").unwrap();
    synth::write_case(&case, dir.path(), "b").unwrap();
    let (a, b) = (
        dir.path().join("a.deburr.toml"),
        dir.path().join("b.deburr.toml"),
    );
    let gone = dir.path().join("gone.deburr.toml");
    let config = dir.path().join("config");
    std::fs::create_dir(&config).unwrap();
    let s = UiSettings {
        recent: vec![b.clone(), gone.clone()],
        show_plots: true,
        point_px: 0.0,
        ..UiSettings::default()
    };
    std::fs::write(config.join("ui.json"), serde_json::to_string(&s).unwrap()).unwrap();
    let mut h = app::app_on(a.clone(), [1300.0, 1000.0], Some(config));
    wait(&mut h, "the plan", 600, |x| {
        !x.run.running && x.results.plan.is_some()
    });
    assert_eq!(h.state().view.recent_dropped, [gone]);
    assert!(!h
        .state()
        .view
        .settings
        .recent
        .contains(&dir.path().join("gone.deburr.toml")));
    // b deleted while the app runs, then chosen from Recent.
    std::fs::remove_file(&b).unwrap();
    let status = h.state().run.status.clone();
    h.state_mut().apply(Action::OpenJob(b.clone()));
    h.run_steps(2);
    let e = h.state().view.error.clone().unwrap_or_default();
    assert!(
        e.contains("no longer exists") && e.contains("taken off the Recent list"),
        "{e}"
    );
    assert!(!e.contains("os error"), "{e}");
    assert!(!h.state().view.settings.recent.contains(&b));
    assert_eq!(h.state().doc.job_path, a, "the open job stays open");
    assert_eq!(h.state().run.status, status);
    assert!(h.state().results.plan.is_some());
}

/// Issue 37: `deburr --cad F --scan S` opens the New job window with the
/// files and no job behind it: no demo loaded, nothing runs, no layers,
/// while the form is filled in. The job file goes in the folder the last
/// job was saved in (never beside the CAD without asking), and the folder
/// chosen is the next job's default. Every field has an accessible name.
#[test]
fn a_new_job_from_files_loads_no_demo_behind_it() {
    if !app::gpu_available() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let case = cover(5);
    let data = dir.path().join("data");
    synth::write_case(&case, &data, "n").unwrap();
    let job = deburr::planner::model::job::Job::load(&data.join("n.deburr.toml")).unwrap();
    let files = vec![job.cad.path.clone(), job.scans[0].path.clone()];
    // The settings name the folder the last job was saved in.
    let (config, projects) = (dir.path().join("config"), dir.path().join("projects"));
    std::fs::create_dir_all(&config).unwrap();
    std::fs::create_dir_all(&projects).unwrap();
    std::fs::write(
        config.join("ui.json"),
        serde_json::json!({ "last_job_folder": projects }).to_string(),
    )
    .unwrap();
    let cfg = Some(config.clone());
    let mut h = Harness::builder()
        .with_size([1280.0, 800.0])
        .wgpu()
        .build_eframe(move |cc| DeburrApp::with_files(cc, &files, cfg.clone()));
    h.run_steps(10);
    std::thread::sleep(std::time::Duration::from_millis(500));
    h.run_steps(5);
    let a = h.state();
    assert!(a.doc.job.is_none(), "no job loaded");
    assert!(!a.run.running, "nothing runs");
    assert!(a.view.layers.is_empty(), "no demo layers");
    assert!(a.results.inputs.is_none());
    let form = a.panels.new_job.as_ref().expect("the New job window");
    assert_eq!(form.cad, job.cad.path.display().to_string());
    assert!(form
        .scans
        .contains(&job.scans[0].path.display().to_string()));
    assert!(h.query_all_by_label_contains("New job").next().is_some());
    // The Save dialog's defaults: the job file in the last folder used,
    // not beside the CAD; "Save as…" is there.
    let stem = job
        .cad
        .path
        .file_stem()
        .unwrap()
        .to_string_lossy()
        .to_string();
    let expected = projects.join(format!("{stem}.deburr.toml"));
    assert_eq!(form.job_path, expected.display().to_string());
    assert!(h.query_by_label("Save as…").is_some());
    assert!(
        h.query_by_label("into the data folder").is_none(),
        "not asked"
    );
    // Into the data folder: asked (the line and the box), not written.
    let beside = data.join("beside.deburr.toml");
    h.state_mut().panels.new_job.as_mut().unwrap().job_path = beside.display().to_string();
    h.run_steps(2);
    assert!(h.query_by_label("into the data folder").is_some());
    h.get_by_label("Create job").click();
    h.run_steps(2);
    assert!(!beside.exists());
    // Back to the projects folder (in a new subfolder): written there,
    // opened, and remembered for the next new job.
    let sub = projects.join("lot 7");
    let chosen = sub.join("part.deburr.toml");
    h.state_mut().panels.new_job.as_mut().unwrap().job_path = chosen.display().to_string();
    h.run_steps(2);
    h.get_by_label("Create job").click();
    h.run_steps(3);
    assert!(
        chosen.is_file(),
        "{:?}",
        h.state().panels.new_job.as_ref().map(|f| &f.message)
    );
    assert_eq!(h.state().doc.job_path, chosen);
    let ui: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(config.join("ui.json")).unwrap()).unwrap();
    assert_eq!(ui["last_job_folder"], serde_json::json!(sub));
    h.state_mut()
        .open_files(std::slice::from_ref(&job.cad.path));
    h.run_steps(2);
    let next = h.state().panels.new_job.as_ref().unwrap().job_path.clone();
    assert_eq!(
        next,
        sub.join(format!("{stem}.deburr.toml"))
            .display()
            .to_string()
    );
}

/// Issue 37: the arm out of the way. After a plan the arm's layer is there
/// (with its entry in the layer list) but hidden and translucent; Fit
/// frames the part; "Fit cell" shows the arm and frames both, from farther.
#[test]
fn the_arm_is_hidden_in_the_part_view_and_fit_cell_shows_it() {
    if !app::gpu_available() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    synth::write_case(&cover(5), dir.path(), "arm").unwrap();
    let mut h = app::app_on(dir.path().join("arm.deburr.toml"), [1280.0, 800.0], None);
    wait(&mut h, "the plan and its arm", 600, |a| {
        !a.run.running
            && a.results.plan.is_some()
            && a.view.layers.iter().any(|l| l.key == "robot.arm")
    });
    let arm = |a: &DeburrApp| {
        a.view
            .layers
            .iter()
            .find(|l| l.key == "robot.arm")
            .cloned()
            .unwrap()
    };
    let l = arm(h.state());
    assert!(!l.visible && l.opacity < 1.0, "hidden and translucent");
    assert!(
        h.query_by_label_contains("Robot: ").is_some(),
        "its entry in the list"
    );
    h.get_by_label("Fit").scroll_to_me();
    h.run_steps(2);
    h.get_by_label("Fit").click();
    h.run_steps(2);
    let part_distance = h.state().view.viewport.camera.distance;
    h.get_by_label("Fit cell").click();
    h.run_steps(2);
    assert!(arm(h.state()).visible, "Fit cell shows the arm");
    let cell_distance = h.state().view.viewport.camera.distance;
    assert!(
        cell_distance > 2.0 * part_distance,
        "the cell framed from {cell_distance} mm, the part from {part_distance} mm"
    );
    // Fit frames the part again, the arm shown or not.
    h.get_by_label("Fit").click();
    h.run_steps(2);
    assert!((h.state().view.viewport.camera.distance - part_distance).abs() < 1e-3 * part_distance);
}

/// Issue 37: a check limit changed in the app (the export stage's "check
/// limits") refuses the plan; the Export window's "Write anyway…" asks
/// first, listing every failure; Cancel writes nothing; confirmed, the
/// program is written as `deburr plan --force` writes it, the failures at
/// its top and the changed limit in its header, and report.json says forced.
#[test]
fn a_refused_plan_is_written_only_after_a_confirmation_listing_its_failures() {
    if !app::gpu_available() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    // The 1.5 mm scan shows no wall beside some of the flash (as in
    // app_workflow): that limit raised in the job, so the plan passes.
    let mut case = cover(5);
    case.job.params.checks.max_contact_to_scan_mm = 25.0;
    synth::write_case(&case, dir.path(), "force").unwrap();
    let mut h = app::app_on(dir.path().join("force.deburr.toml"), [1280.0, 800.0], None);
    let idle = |a: &DeburrApp| !a.run.running && a.results.plan.is_some();
    wait(&mut h, "the first plan", 600, idle);
    let g = &h.state().results.plan.as_ref().unwrap().export.gate;
    assert!(g.passed, "{}", g.describe(10));
    h.get_by_label_contains("Export gate  —").click_accesskit();
    h.run_steps(2);
    h.get_by_label("check limits").click_accesskit();
    h.run_steps(2);
    h.get_by_role_and_label(eframe::egui::accesskit::Role::Slider, "max inlier RMSE")
        .set_value_accesskit(0.0);
    h.run_steps(2);
    wait(&mut h, "the re-run with the changed limit", 600, |a| {
        idle(a) && !a.results.plan.as_ref().unwrap().export.gate.passed
    });
    assert!(h.query_by_label_contains("2 limit(s) changed").is_some());
    let failed: Vec<String> = {
        let g = &h.state().results.plan.as_ref().unwrap().export.gate;
        g.failed_checks().map(|c| c.id.clone()).collect()
    };
    assert!(!failed.is_empty());
    let out = dir.path().join("forced");
    h.state_mut()
        .panels
        .export
        .show(&dir.path().join("force.deburr.toml"));
    h.state_mut().panels.export.dir = out.display().to_string();
    h.run_steps(2);
    h.get_by_label("Write anyway…").click();
    h.run_steps(2);
    assert!(h.query_by_label("Write a refused program?").is_some());
    for id in &failed {
        assert!(
            h.query_by_label_contains(&format!("FAILED [FAIL] {id}"))
                .is_some(),
            "{id} is listed"
        );
    }
    h.get_by_label("Cancel").click();
    h.run_steps(2);
    assert!(h.query_by_label("Write a refused program?").is_none());
    assert!(!out.join("program.mod").exists(), "Cancel writes nothing");
    h.get_by_label("Write anyway…").click();
    h.run_steps(2);
    h.get_by_label("Write the refused program").click();
    h.run_steps(2);
    let msg = h.state().panels.export.message.clone();
    assert!(
        matches!(&msg, Some(Ok(m)) if m.starts_with("FORCED")),
        "{msg:?}"
    );
    let program = std::fs::read_to_string(out.join("program.mod")).unwrap();
    let head: Vec<&str> = program.lines().take(3).collect();
    assert!(
        head.iter().any(|l| l.contains("WARNING: FORCED")),
        "{head:?}"
    );
    assert!(program.contains("check limit CHANGED: max_inlier_rmse_mm = 0.0 (default 1.5)"));
    for id in &failed {
        assert!(
            program.contains(&format!("FAILED [FAIL] {id}")),
            "{id} at the top"
        );
    }
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(report["forced"], true);
    let changed = report["gate"]["changed_limits"].as_array().unwrap();
    assert_eq!(changed.len(), 2, "{changed:?}");
    assert!(changed
        .iter()
        .any(|c| c.as_str().unwrap().starts_with("max_inlier_rmse_mm = 0.0")));
}

/// Issue 39, item 1: a plan refused because the arm cannot take the part
/// (its base 0.4 m behind the part's centre) shows its placement remedy in
/// the Export window; "Apply 1" moves the base in the job and plans again,
/// which passes; Undo takes the base back.
#[test]
fn a_placement_remedy_is_applied_by_its_button_and_undone() {
    if !app::gpu_available() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let (job, before) = app::cover_in_front(dir.path(), "reach", 400.0);
    let mut h = app::app_on(job.clone(), [1280.0, 800.0], None);
    let idle = |a: &DeburrApp| !a.run.running && a.results.plan.is_some();
    wait(&mut h, "the first plan", 600, idle);
    let g = &h.state().results.plan.as_ref().unwrap().export.gate;
    let failed: Vec<String> = g.failed_checks().map(|c| c.id.clone()).collect();
    assert_eq!(failed, ["robot.configuration"], "{}", g.describe(10));
    h.state_mut().panels.export.show(&job);
    h.run_steps(2);
    assert!(h.query_by_label("Ways forward").is_some());
    h.get_by_label("Apply 1").click();
    h.run_steps(2);
    wait(&mut h, "the plan with the base moved", 600, |a| {
        idle(a) && a.results.plan.as_ref().unwrap().export.gate.passed
    });
    let moved = h.state().doc.job.as_ref().unwrap().robot.t_world_from_base;
    assert_ne!(moved, before);
    let cell = &h.state().results.plan.as_ref().unwrap().export.cell;
    assert!(cell.min_wrist_deg >= 10.0, "|A5| >= {}", cell.min_wrist_deg);
    h.state_mut().undo();
    h.run_steps(2);
    assert_eq!(
        h.state().doc.job.as_ref().unwrap().robot.t_world_from_base,
        before
    );
}
