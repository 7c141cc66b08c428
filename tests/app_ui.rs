//! The app in egui_kittest's headless harness with the wgpu renderer
//! (software adapter): it loads a generated job, layers toggle from their
//! checkboxes, and a Ctrl+click at the projected position of a known scan
//! point adds that point as a burr-plane pick and refits the plane.
#![cfg(feature = "gui")]

#[path = "common/app.rs"]
mod app;
use app::{cover, wait};

use deburr::app::DeburrApp;
use deburr::planner::core::progress::Progress;
use deburr::planner::synth::{self, PartKind, SynthParams};
use eframe::egui;
use egui_kittest::kittest::Queryable;
use egui_kittest::Harness;
use glam::Vec3;

#[test]
fn app_toggles_layers_and_picks_a_scan_point() {
    if !app::gpu_available() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let p = SynthParams {
        part: PartKind::Cover,
        seed: 7,
        scan_spacing_mm: 1.5,
        ..Default::default()
    };
    let mut case = synth::generate(&p, &Progress::none()).unwrap();
    // The variant method, so the panel lists the tolerance variants too.
    case.job.method = deburr::planner::model::method::Method::Variants;
    synth::write_case(&case, dir.path(), "ui").unwrap();
    let job = dir.path().join("ui.deburr.toml");
    let mut h = app::app_on(job.clone(), [1300.0, 1000.0], None);
    // No plot panel: it would take space from the view when the plan
    // arrives, moving the projection under the simulated drag.
    h.state_mut().view.settings.show_plots = false;
    // Wait for the inputs (the scan layer) to arrive from the background job.
    let t0 = std::time::Instant::now();
    while !h.state().view.layers.iter().any(|l| l.key == "scan") {
        assert!(t0.elapsed().as_secs() < 300, "the job did not load");
        std::thread::sleep(std::time::Duration::from_millis(50));
        h.step();
    }
    // Let the first run finish: its results change the panels' layout.
    let t0 = std::time::Instant::now();
    while h.state().run.running || h.state().results.plan.is_none() {
        assert!(t0.elapsed().as_secs() < 600, "the first run did not finish");
        std::thread::sleep(std::time::Duration::from_millis(50));
        h.step();
    }
    h.run_steps(3);
    let n_picks = h.state().doc.picks.len();
    assert_eq!(n_picks, case.job.burr_plane_points.len());

    // Toggle the scan off and on by its checkbox.
    let visible = |h: &Harness<DeburrApp>, key: &str| {
        h.state()
            .view
            .layers
            .iter()
            .find(|l| l.key == key)
            .map(|l| l.visible)
    };
    assert_eq!(visible(&h, "scan"), Some(true));
    h.get_by_label("Scan").click();
    h.run_steps(2);
    assert_eq!(visible(&h, "scan"), Some(false));
    h.get_by_label("Scan").click();
    h.run_steps(2);
    assert_eq!(visible(&h, "scan"), Some(true));
    h.get_by_label("Burr growth plane").click();
    h.run_steps(2);
    assert_eq!(visible(&h, "burr.plane"), Some(false));

    // The highest scan point (on the dome, nothing in front of it).
    let top = case
        .scan
        .points
        .iter()
        .max_by(|a, b| a.z.total_cmp(&b.z))
        .copied()
        .unwrap();
    app::ctrl_click(&mut h, &top);
    h.run_steps(2);
    let app = h.state();
    assert_eq!(app.doc.picks.len(), n_picks + 1, "the click added a pick");
    let got = app.doc.picks[n_picks];
    // The visible point nearest the cursor: the top point itself (f32 on
    // the GPU side, so to 1e-3 mm).
    assert!((got - top).norm() < 1e-3, "picked {got} for {top}");
    assert!(
        case.scan.points.iter().any(|q| (q - got).norm() < 1e-4),
        "the pick is a scan point"
    );
    // The picks layer shows it.
    let picks = app.view.layers.iter().find(|l| l.key == "picks").unwrap();
    assert_eq!(picks.geometry.len(), n_picks + 1);

    // The pick re-runs the job; let it settle (the panels' scroll bars
    // come and go with their contents), then take the view's geometry anew.
    wait(&mut h, "the re-run", 600, |a| !a.run.running);
    let (cam, rect, size) = {
        let v = &h.state().view.viewport;
        (v.camera, v.rect, v.size)
    };
    let (s, _) = cam
        .project(Vec3::new(top.x as f32, top.y as f32, top.z as f32), size)
        .expect("the top point is in view");
    let pos = rect.min + egui::vec2(s.x, s.y);
    // Drag its marker onto another visible scan point: the one the cursor
    // picks at the projection of the highest point 25 mm or more toward -X.
    let aim = case
        .scan
        .points
        .iter()
        .filter(|q| q.x < top.x - 25.0)
        .max_by(|a, b| a.z.total_cmp(&b.z))
        .copied()
        .unwrap();
    let (s2, _) = cam
        .project(Vec3::new(aim.x as f32, aim.y as f32, aim.z as f32), size)
        .unwrap();
    let to = rect.min + egui::vec2(s2.x, s2.y);
    let other = {
        let a = h.state();
        let (_, _, w) = deburr::app::viewport::pick_scan(&a.view.layers, &cam, size, s2, 8.0)
            .expect("a scan point there");
        deburr::planner::geometry::math::Point3::new(w.x as f64, w.y as f64, w.z as f64)
    };
    assert!((other - top).norm() > 20.0);
    h.drag_at(pos);
    h.step();
    h.hover_at(pos + egui::vec2(3.0, 0.0));
    h.step();
    h.hover_at(pos + (to - pos) * 0.5);
    h.step();
    h.hover_at(to);
    h.step();
    h.drop_at(to);
    h.run_steps(3);
    let moved = h.state().doc.picks[n_picks];
    assert!(
        (moved - other).norm() < 1e-3,
        "dragged to {moved}, wanted {other}"
    );
    assert!(
        h.state().view.viewport.camera == cam,
        "dragging a marker does not orbit"
    );
    // Orbiting draws a level of detail within the budget, and the whole
    // cloud once the camera stops (a step is 0.25 s of the harness's time).
    h.state_mut().view.viewport.lod_points = 500;
    h.run_steps(2);
    let all = h.state().view.viewport.drawn_points;
    assert!(all > 5000 && !h.state().view.viewport.drew_lod, "{all}");
    let empty = rect.min + egui::vec2(8.0, 8.0);
    h.drag_at(empty);
    h.step();
    for k in 1..4 {
        h.hover_at(empty + egui::vec2(12.0 * k as f32, 0.0));
        h.step();
    }
    let v = &h.state().view.viewport;
    assert!(v.drew_lod && v.camera != cam, "the drag orbits");
    assert!(
        v.drawn_points <= 520,
        "{} points while moving",
        v.drawn_points
    );
    h.drop_at(empty + egui::vec2(36.0, 0.0));
    h.run_steps(2);
    let v = &h.state().view.viewport;
    assert!(!v.drew_lod && v.drawn_points == all);
    h.state_mut().view.viewport.camera = cam;
    h.run_steps(2);

    // Delete it from the panel (scrolled into view first).
    h.get_all_by_label("delete").last().unwrap().scroll_to_me();
    h.run_steps(3);
    h.get_all_by_label("delete").last().unwrap().click();
    h.run_steps(2);
    assert_eq!(h.state().doc.picks.len(), n_picks);

    // Segmentation and deformation arrive: the scan gets its burr modes,
    // the deformed CADs their layers, and the radio switches between them.
    let t0 = std::time::Instant::now();
    while !h
        .state()
        .view
        .layers
        .iter()
        .any(|l| l.key == "deform.tcnicp.mesh")
    {
        assert!(
            t0.elapsed().as_secs() < 600,
            "the deformation did not arrive"
        );
        std::thread::sleep(std::time::Duration::from_millis(100));
        h.step();
    }
    h.run_steps(3);
    {
        let app = h.state();
        let scan = app.view.layers.iter().find(|l| l.key == "scan").unwrap();
        let mask = scan.modes.iter().find(|m| m.name == "burr mask").unwrap();
        let values = &mask.readout.as_ref().unwrap().0;
        let burr = values.iter().filter(|&&v| v == 2.0).count();
        assert!(burr > 100, "{burr} burr points");
        assert_eq!(scan.mode().unwrap().name, "burr mask");
        assert!(
            app.results.segment_summary[0].starts_with(&format!("Burr: {burr} of ")),
            "{:?}",
            app.results.segment_summary
        );
        assert!(scan.modes.iter().any(|m| m.name == "burr criterion B"));
    }
    // (After the re-run the pick's deletion started.)
    wait(&mut h, "the re-run", 600, |a| !a.run.running);
    assert_eq!(visible(&h, "deform.tcnicp.mesh"), Some(true));
    assert_eq!(visible(&h, "deform.nicp.mesh"), Some(false));
    h.get_by_label("NICP").scroll_to_me();
    h.run_steps(3);
    h.get_by_label("NICP").click();
    h.run_steps(2);
    assert_eq!(visible(&h, "deform.nicp.mesh"), Some(true));
    assert_eq!(visible(&h, "deform.tcnicp.mesh"), Some(false));
    assert_eq!(visible(&h, "deform.tcnicp.bound"), Some(false));
    h.get_by_label("TC-NICP").click();
    h.run_steps(2);
    assert_eq!(visible(&h, "deform.tcnicp.mesh"), Some(true));
    assert_eq!(visible(&h, "deform.nicp.mesh"), Some(false));

    // The variants: listed best first, the chosen one shown; selecting the
    // second shows it and its deviation map arrives.
    let t0 = std::time::Instant::now();
    while h.state().results.variants.is_none() {
        assert!(t0.elapsed().as_secs() < 300, "the variants did not arrive");
        std::thread::sleep(std::time::Duration::from_millis(100));
        h.step();
    }
    h.run_steps(2);
    assert_eq!(h.state().view.selected_variant, Some(0));
    assert_eq!(visible(&h, "variant.view"), Some(true));
    let second = {
        let v = h.state().results.variants.clone().unwrap();
        assert!(v.ranking.len() >= 2);
        assert!(v.ranking[0].score_mm <= v.ranking[1].score_mm);
        format!(
            "2. {}   {:.3} mm",
            v.ranking[1].variant.label(),
            v.ranking[1].score_mm
        )
    };
    h.get_by_label(&second).scroll_to_me();
    h.run_steps(3);
    h.get_by_label(&second).click();
    h.run_steps(2);
    assert_eq!(h.state().view.selected_variant, Some(1));
    let name = |h: &Harness<DeburrApp>| {
        h.state()
            .view
            .layers
            .iter()
            .find(|l| l.key == "variant.view")
            .map(|l| l.name.clone())
            .unwrap()
    };
    assert!(name(&h).starts_with("Variant 2: "), "{}", name(&h));
    let t0 = std::time::Instant::now();
    loop {
        let has = h
            .state()
            .view
            .layers
            .iter()
            .find(|l| l.key == "scan")
            .is_some_and(|l| l.modes.iter().any(|m| m.name == "distance to variant 2"));
        if has {
            break;
        }
        assert!(
            t0.elapsed().as_secs() < 120,
            "the deviation map did not arrive"
        );
        std::thread::sleep(std::time::Duration::from_millis(50));
        h.step();
    }

    // The plan arrives: the contact contour and TCP path by feed rate or
    // burr height, the burr grid, and the cycle time in the panel.
    let t0 = std::time::Instant::now();
    while h.state().results.path_summary.is_empty() {
        assert!(t0.elapsed().as_secs() < 300, "the path did not arrive");
        std::thread::sleep(std::time::Duration::from_millis(100));
        h.step();
    }
    h.run_steps(2);
    let app = h.state();
    for key in ["path.contact", "path.tcp", "path.axes", "heights.grid"] {
        assert!(
            app.view.layers.iter().any(|l| l.key == key),
            "no {key} layer"
        );
    }
    let contact = app
        .view
        .layers
        .iter()
        .find(|l| l.key == "path.contact")
        .unwrap();
    let names: Vec<&str> = contact.modes.iter().map(|m| m.name.as_str()).collect();
    assert_eq!(names, ["feed rate", "burr height"]);
    assert!(
        app.results
            .path_summary
            .iter()
            .any(|l| l.contains("% less")),
        "{:?}",
        app.results.path_summary
    );
}

/// The state rules of a job (issue 23): a re-run keeps each layer's
/// visibility, place and colour mode, also for layers it drops and brings
/// back; opening another job resets the export folder, the camera fit and
/// the temporary layers, and nothing of the first job's run reaches it.
#[test]
fn state_belongs_to_the_job_and_survives_reruns() {
    if !app::gpu_available() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let mut jobs = Vec::new();
    for (part, seed, name) in [(PartKind::Cover, 3, "a"), (PartKind::Flange, 4, "b")] {
        let p = SynthParams {
            part,
            seed,
            scan_spacing_mm: 1.5,
            ..Default::default()
        };
        let case = synth::generate(&p, &Progress::none()).unwrap();
        let d = dir.path().join(name);
        synth::write_case(&case, &d, name).unwrap();
        jobs.push(d.join(format!("{name}.deburr.toml")));
    }
    let mut h = app::app_on(jobs[0].clone(), [1300.0, 1000.0], None);
    let planned = |a: &DeburrApp| !a.run.running && a.results.plan.is_some();
    wait(&mut h, "the first job's plan", 600, planned);
    let keys = |h: &Harness<DeburrApp>| -> Vec<String> {
        h.state()
            .view
            .layers
            .iter()
            .map(|l| l.key.clone())
            .collect()
    };
    // The reference grid in the part's base plane is there, hidden, placed
    // with the CAD (10 mm lines over the 150 x 100 mm cover and a spacing more).
    let grid = h
        .state()
        .view
        .layers
        .iter()
        .find(|l| l.key == "grid.base")
        .unwrap();
    assert!(
        !grid.visible && grid.name.contains("10 mm"),
        "{}",
        grid.name
    );
    assert_eq!(
        grid.geometry.len(),
        19 + 13,
        "x -90..90, y -60..60 every 10 mm"
    );
    // Hide the burr plane; refitting it (a pick edit does) drops and adds
    // its layers again: still hidden, still in its place.
    let before = keys(&h);
    let at = before.iter().position(|k| k == "burr.plane").unwrap();
    h.state_mut().view.layers[at].visible = false;
    h.state_mut().refit_plane();
    h.run_steps(2);
    assert_eq!(keys(&h), before, "the layers keep their order");
    assert!(!h.state().view.layers[at].visible, "hidden stays hidden");
    // A colour mode chosen on the scan survives a re-run of the segmentation.
    let scan = before.iter().position(|k| k == "scan").unwrap();
    let modes = h.state().view.layers[scan].modes.len();
    assert!(modes > 1);
    let chosen = (h.state().view.layers[scan].active_mode + 1) % modes;
    h.state_mut().view.layers[scan].active_mode = chosen;
    let start = |h: &Harness<DeburrApp>| {
        let p = &h.state().results.plan.as_ref().unwrap().path;
        (p.contact_robot(0), p.contact.len())
    };
    let (first, n) = start(&h);
    if let Some(j) = h.state_mut().doc.job.as_mut() {
        j.params.segment.b_thr *= 1.05;
    }
    h.state_mut().submit();
    wait(&mut h, "the re-run", 600, planned);
    assert_eq!(h.state().view.layers[scan].active_mode, chosen);
    // The path starts where it did (nearest the first pick).
    let (again, m) = start(&h);
    assert!(
        (again - first).norm() < 0.5,
        "target 0 moved from {first} to {again} ({n} and {m} targets)"
    );
    assert!(!h.state().view.layers[at].visible);
    // A place chosen in a plot, and the export folder of this job.
    h.state_mut().set_highlight(Some(3));
    h.state_mut()
        .run_command(deburr::app::commands::Command::Export);
    h.run_steps(2);
    let first_dir = h.state().panels.export.dir.clone();
    // Saved with the job: its view (the hidden plane, the scan's colour
    // mode) comes back when the saved job is opened again.
    let saved = dir.path().join("a").join("again.deburr.toml");
    h.state_mut().save_job_as(&saved).unwrap();
    assert!(deburr::app::state::view_file(&saved).is_file());
    assert!(first_dir.contains("plan"), "{first_dir}");
    assert!(keys(&h).iter().any(|k| k == "highlight"));
    let cam_a = h.state().view.viewport.camera;

    // Another job: nothing of the first.
    h.state_mut().open_job(&jobs[1]);
    h.run_steps(1);
    assert!(h.state().panels.export.dir.is_empty());
    assert!(!h.state().panels.export.open);
    assert!(h.state().view.highlight.is_none());
    wait(&mut h, "the second job's plan", 600, planned);
    let ks = keys(&h);
    assert!(!ks.iter().any(|k| k == "highlight"), "{ks:?}");
    let b = h.state();
    assert!(b
        .view
        .layers
        .iter()
        .any(|l| l.key == "burr.plane" && l.visible));
    assert_eq!(b.doc.job_path, jobs[1]);
    let inputs = b.results.inputs.as_ref().unwrap();
    assert_eq!(
        inputs.scan.points.len(),
        b.view
            .layers
            .iter()
            .find(|l| l.key == "scan")
            .unwrap()
            .geometry
            .len(),
        "the scan shown is the second job's"
    );
    // The camera was fitted to the second part (another pivot).
    assert!(b.view.viewport.camera.pivot.distance(cam_a.pivot) > 1.0);
    h.state_mut()
        .run_command(deburr::app::commands::Command::Export);
    h.run_steps(1);
    let second_dir = h.state().panels.export.dir.clone();
    assert_ne!(first_dir, second_dir);
    assert!(second_dir.contains(&format!("{}b", std::path::MAIN_SEPARATOR)));
    // The first job again, from its saved file: as it was left.
    h.state_mut().open_job(&saved);
    wait(&mut h, "the saved job's plan", 600, planned);
    let again = h.state();
    let layer = |k: &str| again.view.layers.iter().find(|l| l.key == k).unwrap();
    assert!(!layer("burr.plane").visible, "hidden as saved");
    assert_eq!(
        layer("scan").active_mode,
        chosen,
        "the scan's mode as saved"
    );
    let order: Vec<&str> = again.view.layers.iter().map(|l| l.key.as_str()).collect();
    let pos = |k: &str| order.iter().position(|x| *x == k).unwrap();
    assert!(pos("scan") < pos("burr.plane") && pos("burr.plane") < pos("cad.placed"));
}

/// Bad files given to the app (issue 23): a broken job file opens an error
/// dialog naming it (the job open stays), dismissed with OK; a file that is
/// neither a mesh nor a scan is named in the New job window.
#[test]
fn bad_files_are_named_in_dialogs() {
    if !app::gpu_available() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let p = SynthParams {
        part: PartKind::Cover,
        seed: 2,
        scan_spacing_mm: 1.5,
        ..Default::default()
    };
    let case = synth::generate(&p, &Progress::none()).unwrap();
    synth::write_case(&case, dir.path(), "ok").unwrap();
    let job = dir.path().join("ok.deburr.toml");
    let mut h = app::app_on(job.clone(), [1300.0, 1000.0], None);
    h.run_steps(2);
    let broken = dir.path().join("broken.deburr.toml");
    std::fs::write(&broken, "seed = [").unwrap();
    h.state_mut().open_path(&broken);
    h.run_steps(2);
    let e = h.state().view.error.clone().expect("an error");
    assert!(e.contains("broken.deburr.toml"), "{e}");
    assert!(h.query_by_label("Error").is_some(), "the dialog");
    assert_eq!(h.state().doc.job_path, job, "the open job stays");
    h.get_by_label("OK").click();
    h.run_steps(2);
    assert!(h.state().view.error.is_none());
    assert!(h.query_by_label("Error").is_none());
    // Garbage named like a scan.
    let junk = dir.path().join("junk.ply");
    std::fs::write(&junk, b"this is not a point cloud\n").unwrap();
    h.state_mut().open_path(&junk);
    h.run_steps(2);
    let m = h
        .state()
        .panels
        .new_job
        .as_ref()
        .and_then(|f| f.message.clone())
        .expect("the New job window says why");
    assert!(m.contains("junk.ply"), "{m}");
    assert!(h.query_all_by_label_contains("junk.ply").next().is_some());
}

/// A scan written over on disk after it was loaded is named in a banner
/// with a Reload button; Reload reads it again and the banner goes (issue
/// 36: nothing said the view and the plan were of a file that was no
/// longer there).
#[test]
fn a_scan_changed_on_disk_is_offered_for_reload() {
    if !app::gpu_available() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let case = cover(5);
    synth::write_case(&case, dir.path(), "w").unwrap();
    let job = dir.path().join("w.deburr.toml");
    let mut h = app::app_on(job.clone(), [1300.0, 1000.0], None);
    let planned = |a: &DeburrApp| !a.run.running && a.results.plan.is_some();
    wait(&mut h, "the plan", 600, planned);
    h.run_steps(3);
    assert!(h.state().panels.watch.changed.is_empty());
    assert!(h.query_by_label("Reload").is_none());
    // The scan rewritten (here: its modification time moved on).
    let scan = h.state().results.inputs.as_ref().unwrap().scan_files[0]
        .path
        .clone();
    let later = std::time::SystemTime::now() + std::time::Duration::from_secs(30);
    std::fs::File::options()
        .write(true)
        .open(&scan)
        .unwrap()
        .set_modified(later)
        .unwrap();
    wait(&mut h, "the changed-file banner", 60, |a| {
        !a.panels.watch.changed.is_empty()
    });
    assert_eq!(h.state().panels.watch.changed, [scan]);
    assert!(h
        .query_by_label_contains("changed on disk since it was loaded")
        .is_some());
    h.get_by_label("Reload").click();
    h.run_steps(2);
    assert!(h.state().run.running, "Reload re-runs the plan");
    wait(&mut h, "the plan of the file as it is", 600, planned);
    wait(&mut h, "the banner gone", 60, |a| {
        a.panels.watch.changed.is_empty()
    });
    assert!(h.query_by_label("Reload").is_none());
}
