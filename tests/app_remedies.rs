//! Issue 39 in the app, in egui_kittest's headless harness with the wgpu
//! renderer: a pose the scan leaves ambiguous chosen by its remedy's
//! button, and the part aligned by point pairs Ctrl+clicked on the CAD and
//! on the scan.
#![cfg(feature = "gui")]

#[path = "common/app.rs"]
mod app;
#[path = "common/trefoil.rs"]
mod trefoil;
use app::{ctrl_click, wait};

use deburr::app::action::Action;
use deburr::app::commands::Command;
use deburr::app::DeburrApp;
use deburr::planner::geometry::math::{Iso3, Point3};
use deburr::planner::model::remedy::Action as Remedy;
use egui_kittest::kittest::Queryable;
use egui_kittest::Harness;

fn idle(a: &DeburrApp) -> bool {
    !a.run.running && a.results.plan.is_some()
}

/// The app's job.
fn job_of<'a>(h: &'a Harness<'_, DeburrApp>) -> &'a deburr::planner::model::job::Job {
    h.state().doc.job.as_ref().unwrap()
}

/// The pose check's verdict and detail in the app's last plan.
fn pose_check(h: &Harness<DeburrApp>) -> (bool, String) {
    let g = &h.state().results.plan.as_ref().unwrap().export.gate;
    let c = g
        .checks
        .iter()
        .find(|c| c.id == "localisation.pose_margin")
        .unwrap();
    (c.failed(), c.detail.clone())
}

/// The located pose against the true one: (mm, degrees).
fn pose_error(h: &Harness<DeburrApp>, truth: &Iso3) -> (f64, f64) {
    let t = h
        .state()
        .results
        .plan
        .as_ref()
        .unwrap()
        .rigid
        .t_robot_from_part;
    let e = truth.inverse() * t;
    (e.translation.vector.norm(), e.rotation.angle().to_degrees())
}

/// The trefoil (one boss 1.5 mm wider than its twins) is refused as
/// ambiguous; the Export window's first remedy chooses a pose, stored in
/// the job, and the plan says the operator chose it; Undo takes it back.
/// Then Run → Align CAD to scan: the three boss tops Ctrl+clicked on the
/// CAD and the same three on the scan, applied, plan on the true pose.
#[test]
fn a_pose_is_chosen_by_its_button_and_aligned_by_clicked_pairs() {
    if !app::gpu_available() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let (j, turn) = trefoil::trefoil_job(1.5, dir.path());
    let job = dir.path().join("trefoil.deburr.toml");
    j.save_as(&job).unwrap();
    let mut h = app::app_on(job.clone(), [1280.0, 800.0], None);
    h.state_mut().view.settings.show_plots = false;
    wait(&mut h, "the first plan", 600, idle);
    assert!(pose_check(&h).0, "{:?}", pose_check(&h));
    let first = h
        .state()
        .results
        .plan
        .as_ref()
        .unwrap()
        .export
        .gate
        .remedies();
    let Some(Remedy::ChoosePose { pose }) = first.first().map(|r| r.action.clone()) else {
        panic!("remedy 1 chooses no pose: {first:?}");
    };
    h.state_mut().panels.export.show(&job);
    h.run_steps(2);
    h.get_by_label("Apply 1").click();
    h.run_steps(2);
    wait(&mut h, "the plan on the chosen pose", 600, |a| {
        idle(a)
            && !a
                .results
                .plan
                .as_ref()
                .unwrap()
                .export
                .gate
                .failed_checks()
                .any(|c| c.id == "localisation.pose_margin")
    });
    let stored = job_of(&h).params.rigid.choose_pose.clone();
    assert_eq!(stored, pose);
    assert!(
        pose_check(&h).1.contains("chosen by the operator"),
        "{:?}",
        pose_check(&h)
    );
    h.state_mut().undo();
    h.run_steps(2);
    assert!(job_of(&h).params.rigid.choose_pose.is_empty());
    wait(&mut h, "the plan after Undo", 600, idle);
    h.state_mut().panels.export = Default::default();

    // The boss tops, on the CAD (part frame) and on the scan.
    h.state_mut().apply(Action::Command(Command::AlignCad));
    h.run_steps(2);
    assert!(h
        .query_by_label("Align CAD to scan by point pairs")
        .is_some());
    let tops: Vec<Point3> = [90.0f64, 210.0, 330.0]
        .iter()
        .map(|d| {
            let a = d.to_radians();
            Point3::new(25.0 * a.cos(), 25.0 * a.sin(), 20.0)
        })
        .collect();
    // From above, where the boss tops are in sight.
    // (Zoomed out so the scan's 0.8 mm spacing is under the picker's 2 px
    // cells: nearer, a point seen through the gaps can be taken.)
    let cam = &mut h.state_mut().view.viewport.camera;
    cam.preset(deburr::render::camera::ViewPreset::Top);
    cam.distance *= 3.0;
    h.run_steps(2);
    // The CAD where the registration placed it (wherever that is).
    let placed = (h.state().view.viewport.meshes.iter())
        .find(|m| m.0 == "cad.placed")
        .expect("the placed CAD can be picked")
        .2;
    for c in &tops {
        for p in [placed * c, turn * c] {
            ctrl_click(&mut h, &p);
            h.run_steps(2);
        }
    }
    let a = h.state().panels.align.alignment.clone().unwrap();
    assert_eq!(
        (a.fixed_points.len(), a.moving_points.len()),
        (3, 3),
        "{a:?}"
    );
    for (got, c) in a.fixed_points.iter().zip(&tops) {
        assert!((got - c).norm() < 4.0, "CAD pick {got} for {c}");
    }
    for (got, c) in a.moving_points.iter().zip(&tops) {
        assert!(
            (got - turn * c).norm() < 4.0,
            "scan pick {got} for {}",
            turn * c
        );
    }
    h.get_by_label("Apply").click();
    h.run_steps(2);
    assert_eq!(job_of(&h).params.rigid.point_pairs.len(), 3);
    wait(&mut h, "the plan from the pairs", 600, |a| {
        idle(a) && a.results.plan.as_ref().unwrap().rigid.point_pairs.is_some()
    });
    eprintln!(
        "pairs: {:?}",
        h.state().results.plan.as_ref().unwrap().rigid.point_pairs
    );
    let (failed, detail) = pose_check(&h);
    assert!(
        !failed && detail.contains("aligned by 3 point pairs"),
        "{detail}"
    );
    let e = pose_error(&h, &turn);
    assert!(e.0 < 1.0 && e.1 < 1.0, "{e:?}");
}

/// Issue 39, item 5 in the app: a view remedy's scan (the button opens the
/// native file dialog, which the harness cannot click, so its action is
/// sent as the dialog's answer would send it) is added to the job as one
/// more view, its viewpoint the remedy's eye; the plan runs on every
/// file, and Undo takes the file out again. A rescan's file replaces them
/// all, and Undo brings them back.
#[test]
fn a_scan_from_the_suggested_view_is_added_and_undone() {
    use deburr::planner::geometry::cloud::PointCloud;
    use deburr::planner::model::remedy::Remedy as R;
    if !app::gpu_available() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let case = app::cover(5);
    deburr::planner::synth::write_case(&case, dir.path(), "views").unwrap();
    let job = dir.path().join("views.deburr.toml");
    // Another view of the same part: every third point of its scan.
    let pts: Vec<Point3> = case.scan.points.iter().step_by(3).copied().collect();
    let extra = dir.path().join("view_more.ply");
    deburr::planner::io::write_cloud_ply(&extra, &PointCloud::from_points(pts)).unwrap();
    let mut h = app::app_on(job.clone(), [1280.0, 800.0], None);
    h.state_mut().view.settings.show_plots = false;
    wait(&mut h, "the first plan", 600, idle);
    let files = |h: &Harness<DeburrApp>| job_of(h).scans.len();
    let n = files(&h);
    let r = R {
        check: "path.on_scanned_wall".into(),
        action: Remedy::AddView {
            eye_mm: [400.0, 0.0, 300.0],
            look_at_mm: [0.0, 0.0, 10.0],
            spacing_mm: 1.5,
        },
        words: "add a view from there".into(),
    };
    h.state_mut()
        .apply(Action::AddScan(Box::new(r), extra.clone()));
    h.run_steps(2);
    assert_eq!(files(&h), n + 1);
    wait(&mut h, "the plan with the added view", 600, |a| {
        idle(a)
            && a.results
                .inputs
                .as_ref()
                .is_some_and(|i| i.scan_files.len() == n + 1)
    });
    let vp = job_of(&h).scans[n].viewpoint_mm;
    assert!(
        vp.is_some(),
        "the added view's viewpoint is the remedy's eye"
    );
    h.state_mut().undo();
    h.run_steps(2);
    assert_eq!(files(&h), n);
    // A finer scan ("Replace the scan") replaces every file, and is planned;
    // Undo brings the old ones back.
    let finer = R {
        check: "tool.into_scan".into(),
        action: Remedy::Rescan {
            scatter_mm: 0.04,
            now_mm: 0.07,
        },
        words: "scan the part again".into(),
    };
    h.state_mut()
        .apply(Action::AddScan(Box::new(finer), extra.clone()));
    h.run_steps(2);
    assert_eq!(files(&h), 1);
    assert_eq!(job_of(&h).scans[0].path, extra);
    wait(&mut h, "the plan on the finer scan", 600, |a| {
        idle(a)
            && a.results
                .inputs
                .as_ref()
                .is_some_and(|i| i.scan_files.len() == 1)
    });
    h.state_mut().undo();
    h.run_steps(2);
    assert_eq!(files(&h), n);
}

/// The reach map (issue 39, item 3): the cover with the arm's base 0.4 m
/// behind it is refused for reach; Robot → Reach map draws the floor
/// round the program coloured by the worst margin, names the best cell,
/// and "Move the base there" stores it in the job (undoable) and plans
/// again, which passes. With DEBURR_SHOTS set, screenshots at 1280 x 800
/// and 1920 x 1080 go there.
#[test]
fn the_reach_map_is_drawn_and_moves_the_base_to_its_best_cell() {
    if !app::gpu_available() {
        return;
    }
    for size in [[1280.0, 800.0], [1920.0, 1080.0]] {
        let dir = tempfile::tempdir().unwrap();
        let (job, before) = app::cover_in_front(dir.path(), "reach", 400.0);
        let mut h = app::app_on(job.clone(), size, None);
        wait(&mut h, "the first plan", 600, idle);
        assert!(!h.state().results.plan.as_ref().unwrap().export.gate.passed);
        // The Robot section lies below the side panel's fold: clicked
        // through accesskit (a user scrolls down to it).
        h.get_by_label("Reach map").click_accesskit();
        h.run_steps(3);
        let layer = h
            .state()
            .view
            .layers
            .iter()
            .find(|l| l.key == "robot.reach_map");
        let name = layer
            .map(|l| l.name.clone())
            .expect("the reach map's layer");
        assert!(name.starts_with("Reach map ("), "{name}");
        // Its long name wraps inside the side panel (330 px) rather than
        // widening it and cutting every line below at the panel's edge.
        let right = h.get_by_label(&name).rect().right();
        assert!(right <= 332.0, "the layer's name runs to x = {right}");
        let line = h.get_by_label_contains("Reach map: ").rect().right();
        assert!(line <= 332.0, "the reach map's line runs to x = {line}");
        let (_, m) = h.state().panels.robot.reach.clone().unwrap();
        let best = *m.best().expect("a cell that takes the program");

        assert!(m.cells.iter().any(|c| c.margin_deg.is_none()));
        if let Ok(d) = std::env::var("DEBURR_SHOTS") {
            h.state_mut().fit_cell();
            for _ in 0..30 {
                h.get_by_label("Move the base there").scroll_down();
                h.run_steps(1);
            }
            h.run_steps(3);
            let img = h.render().unwrap();
            img.save(std::path::Path::new(&d).join(format!("reach_map_{}.png", size[0])))
                .unwrap();
        }
        h.get_by_label("Move the base there").click_accesskit();
        h.run_steps(2);
        wait(&mut h, "the plan with the base moved", 600, |a| {
            idle(a) && a.results.plan.as_ref().unwrap().export.gate.passed
        });
        let moved = job_of(&h).robot.t_world_from_base;
        assert_eq!([moved[0][3], moved[1][3]], [best.x_mm, best.y_mm]);
        h.state_mut().undo();
        h.run_steps(2);
        assert_eq!(job_of(&h).robot.t_world_from_base, before);
    }
}
