//! The operator's workflow in egui_kittest's headless harness (wgpu on the
//! software adapter), on a generated cover: the B_thr slider recolours the
//! burr mask at once and the re-run follows; three Ctrl+clicks give a new
//! burr plane; the safety factor changes the cycle time; undo / redo; the
//! export dialog writes a program that passes `python3 -m rapidchecker`;
//! the job saved from the app, reloaded, gives the same plan as
//! `deburr plan` on that file (compared number by number).
#![cfg(feature = "gui")]

#[path = "common/app.rs"]
mod app;
use app::wait;

use deburr::app::{DeburrApp, StageState};
use deburr::planner::core::progress::Progress;
use deburr::planner::synth::{self, PartKind, SynthParams};
use eframe::egui;
use eframe::egui::accesskit::Role;
use egui_kittest::kittest::Queryable;
use egui_kittest::Harness;
use glam::Vec3;
use std::path::Path;

fn idle(a: &DeburrApp) -> bool {
    !a.run.running && a.results.plan.is_some()
}

fn burr_in_mask(a: &DeburrApp) -> usize {
    let scan = a.view.layers.iter().find(|l| l.key == "scan").unwrap();
    let mask = scan.modes.iter().find(|m| m.name == "burr mask").unwrap();
    mask.readout
        .as_ref()
        .unwrap()
        .0
        .iter()
        .filter(|&&v| v == 2.0)
        .count()
}

/// Every number of a trajectory.csv, row by row.
fn csv_numbers(text: &str) -> Vec<Vec<f64>> {
    text.lines()
        .skip(1)
        .filter(|l| !l.starts_with('#'))
        .map(|l| l.split(',').map(|v| v.parse::<f64>().unwrap()).collect())
        .collect()
}

fn rapidcheck(f: &Path) {
    let out = std::process::Command::new("python3")
        .args(["-m", "rapidchecker"])
        .arg(f)
        .output()
        .expect("python3 is needed for the RAPID grammar check");
    let text =
        String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr);
    assert!(
        !text.contains("No module named rapidchecker"),
        "rapidchecker is not installed: pip install rapidchecker"
    );
    assert!(
        out.status.success(),
        "{} fails the RAPID grammar check:\n{text}",
        f.display()
    );
}

#[test]
fn operator_workflow_tune_pick_export_save_reload() {
    if !app::gpu_available() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let config = tempfile::tempdir().unwrap();
    let p = SynthParams {
        part: PartKind::Cover,
        seed: 5,
        scan_spacing_mm: 1.5,
        ..Default::default()
    };
    let case = synth::generate(&p, &Progress::none()).unwrap();
    synth::write_case(&case, dir.path(), "wf").unwrap();
    let job = dir.path().join("wf.deburr.toml");
    // A 1.5 mm scan does not show the wall beside every contact point (the
    // flash hides it): this test is of the app, so that check is relaxed.
    let text = std::fs::read_to_string(&job).unwrap();
    assert!(text.contains("max_contact_to_scan_mm = 2.0"));
    std::fs::write(
        &job,
        text.replace(
            "max_contact_to_scan_mm = 2.0",
            "max_contact_to_scan_mm = 25.0",
        ),
    )
    .unwrap();
    let cfg = Some(config.path().to_path_buf());
    let mut h = Harness::builder()
        .with_size([1400.0, 900.0])
        .wgpu()
        .build_eframe(|cc| DeburrApp::with_config(cc, job.clone(), cfg.clone()));
    wait(&mut h, "the first plan", 600, idle);
    {
        let a = h.state();
        for (s, st) in &a.run.stages {
            assert!(
                matches!(st, StageState::Ran(_) | StageState::Cached),
                "{s:?}: {st:?}"
            );
        }
    }

    // B_thr: the mask recolours in the same frame; the re-run follows.
    let burr0 = burr_in_mask(h.state());
    let b_thr0 = h.state().doc.job.as_ref().unwrap().params.segment.b_thr;
    h.get_by_role_and_label(Role::Slider, "B_thr")
        .set_value_accesskit(b_thr0 + 0.6);
    h.run_steps(1);
    {
        let a = h.state();
        assert!((a.doc.job.as_ref().unwrap().params.segment.b_thr - (b_thr0 + 0.6)).abs() < 1e-9);
        let burr1 = burr_in_mask(a);
        assert!(
            burr1 < burr0,
            "a higher B_thr marks fewer burr points: {burr0} -> {burr1}"
        );
        assert!(
            a.results.segment_summary[0].contains("preview"),
            "{:?}",
            a.results.segment_summary
        );
        assert!(a.run.running, "the re-run started");
    }
    wait(&mut h, "the re-run after B_thr", 600, idle);
    {
        let a = h.state();
        let burr2 = burr_in_mask(a);
        assert!(burr2 < burr0, "{burr0} -> {burr2} after the re-run");
        assert!(a.results.segment_summary[0].starts_with(&format!("Burr: {burr2} of ")));
        // Prep and registration came from the cache.
        let st = |s| a.run.stages.iter().find(|x| x.0 == s).unwrap().1.clone();
        use deburr::planner::core::progress::Stage;
        assert!(matches!(st(Stage::Segment), StageState::Ran(_)));
        assert!(a.can_undo());
    }

    // Undo and redo the B_thr edit from the toolbar.
    h.get_by_label("Undo").click();
    h.run_steps(2);
    assert!((h.state().doc.job.as_ref().unwrap().params.segment.b_thr - b_thr0).abs() < 1e-9);
    h.get_by_label("Redo").click();
    h.run_steps(2);
    assert!(
        (h.state().doc.job.as_ref().unwrap().params.segment.b_thr - (b_thr0 + 0.6)).abs() < 1e-9
    );
    wait(&mut h, "the re-run after redo", 600, idle);

    // Three picks by Ctrl+click, seen from the top, on flash that lies in
    // the parting plane with nothing above it: the plane is refitted.
    let original = h.state().doc.job.as_ref().unwrap().picks();
    for _ in 0..3 * original.len() {
        if h.state().doc.picks.is_empty() {
            break;
        }
        h.get_all_by_label("delete").next().unwrap().scroll_to_me();
        h.run_steps(3);
        h.get_all_by_label("delete").next().unwrap().click();
        h.run_steps(2);
    }
    assert!(h.state().doc.picks.is_empty());
    let ctrl = egui::Modifiers {
        ctrl: true,
        command: true,
        ..Default::default()
    };
    let n = deburr::planner::geometry::math::Vec3::from(case.truth.burr_plane_normal_robot);
    let o = deburr::planner::geometry::math::Point3::from(case.truth.burr_plane_point_robot);
    let on_plane: Vec<deburr::planner::geometry::math::Point3> = case
        .scan
        .points
        .iter()
        .filter(|p| (*p - o).dot(&n).abs() < 0.3)
        .copied()
        .collect();
    // Those the cursor would pick as themselves in the current view.
    let visible: Vec<deburr::planner::geometry::math::Point3> = {
        let a = h.state();
        let v = &a.view.viewport;
        let step = (on_plane.len() / 300).max(1);
        on_plane
            .iter()
            .step_by(step)
            .filter(|q| {
                let Some((s, _)) = v
                    .camera
                    .project(Vec3::new(q.x as f32, q.y as f32, q.z as f32), v.size)
                else {
                    return false;
                };
                deburr::app::viewport::pick_scan(&a.view.layers, &v.camera, v.size, s, 8.0)
                    .is_some_and(|(_, _, w)| {
                        (w - Vec3::new(q.x as f32, q.y as f32, q.z as f32)).length() < 0.01
                    })
            })
            .copied()
            .collect()
    };
    let by = |f: &dyn Fn(&deburr::planner::geometry::math::Point3) -> f64| {
        *visible.iter().max_by(|a, b| f(a).total_cmp(&f(b))).unwrap()
    };
    let targets = [by(&|p| p.x), by(&|p| -p.x), by(&|p| p.y + 0.1 * p.x)];
    for q in targets.iter() {
        let (cam, rect, size) = {
            let v = &h.state().view.viewport;
            (v.camera, v.rect, v.size)
        };
        let (s, _) = cam
            .project(Vec3::new(q.x as f32, q.y as f32, q.z as f32), size)
            .expect("the pick is in view");
        let pos = rect.min + egui::vec2(s.x, s.y);
        h.hover_at(pos);
        h.step();
        for pressed in [true, false] {
            h.event_modifiers(
                egui::Event::PointerButton {
                    pos,
                    button: egui::PointerButton::Primary,
                    pressed,
                    modifiers: ctrl,
                },
                ctrl,
            );
            h.step();
        }
    }
    h.run_steps(2);
    {
        let a = h.state();
        assert_eq!(a.doc.picks.len(), 3, "three clicks, three picks");
        assert_eq!(a.doc.job.as_ref().unwrap().burr_plane_points.len(), 3);
        let fit = a
            .doc
            .plane
            .as_ref()
            .unwrap()
            .as_ref()
            .expect("the plane is fitted");
        let angle = fit.plane.normal.dot(&n).abs().min(1.0).acos().to_degrees();
        for (k, q) in a.doc.picks.iter().enumerate() {
            eprintln!(
                "pick {k}: {q} (aimed at {}), {:.3} mm off the true plane",
                targets[k],
                (q - o).dot(&n)
            );
        }
        assert!(
            angle < 1.0,
            "fitted plane {angle:.2} deg off the true parting plane"
        );
    }
    wait(&mut h, "the re-run after the picks", 600, idle);

    // The safety factor: the cycle time follows.
    let cycle = |a: &DeburrApp| a.results.plan.as_ref().unwrap().export.program_cycle_time_s;
    let c0 = cycle(h.state());
    h.get_by_role_and_label(Role::Slider, "safety factor α")
        .set_value_accesskit(0.5);
    h.run_steps(1);
    wait(&mut h, "the feed re-run", 120, |a| {
        idle(a) && a.results.plan.as_ref().unwrap().feed.params.safety_factor == 0.5
    });
    let c1 = cycle(h.state());
    assert!(
        c1 > c0 * 1.2,
        "slower feed, longer cycle: {c0:.1} s -> {c1:.1} s"
    );
    assert!(
        h.state()
            .results
            .path_summary
            .iter()
            .any(|l| l.contains(&format!("{c1:.1} s"))),
        "{:?}",
        h.state().results.path_summary
    );

    // Export from the dialog (Ctrl+E), into a folder typed in its field.
    let out = dir.path().join("app_export");
    h.key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::E);
    h.run_steps(2);
    assert!(h.state().view.show_export);
    let field = h.get_by_role_and_label(Role::TextInput, "Folder");
    field.focus();
    h.run_steps(1);
    h.key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::A);
    h.get_by_role_and_label(Role::TextInput, "Folder")
        .type_text(out.to_str().unwrap());
    h.run_steps(2);
    h.get_by_label("Write files").click();
    h.run_steps(2);
    assert!(
        matches!(h.state().view.export_message, Some(Ok(_))),
        "{:?}",
        h.state().view.export_message
    );
    let program = out.join("program.mod");
    assert!(program.is_file());
    rapidcheck(&program);

    // Save the job as a new file (paths relative to it) and reload it.
    let saved = dir.path().join("sub").join("tuned.deburr.toml");
    std::fs::create_dir_all(saved.parent().unwrap()).unwrap();
    h.key_press_modifiers(
        egui::Modifiers {
            shift: true,
            ..egui::Modifiers::COMMAND
        },
        egui::Key::S,
    );
    h.run_steps(2);
    assert!(h.state().view.show_save_as);
    h.get_by_role_and_label(Role::TextInput, "Job file").focus();
    h.run_steps(1);
    h.key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::A);
    h.get_by_role_and_label(Role::TextInput, "Job file")
        .type_text(saved.to_str().unwrap());
    h.run_steps(1);
    h.get_by_label("Save").click();
    h.run_steps(2);
    assert!(saved.is_file(), "{:?}", h.state().view.error);
    let text = std::fs::read_to_string(&saved).unwrap();
    assert!(text.contains("path = \"../cad.ply\""), "{text}");
    h.state_mut().open_job(&saved);
    wait(&mut h, "the plan of the reloaded job", 600, idle);
    let app_csv = h.state().results.plan.as_ref().unwrap().trajectory_csv();

    // deburr plan on the saved file: the same plan, number by number.
    let plan_dir = dir.path().join("cli_plan");
    let st = std::process::Command::new(env!("CARGO_BIN_EXE_deburr"))
        .arg("plan")
        .arg(&saved)
        .arg("--out")
        .arg(&plan_dir)
        .status()
        .unwrap();
    assert!(st.success());
    let cli_csv = std::fs::read_to_string(plan_dir.join("trajectory.csv")).unwrap();
    let (a, b) = (csv_numbers(&app_csv), csv_numbers(&cli_csv));
    assert_eq!(a.len(), b.len(), "same number of targets");
    let mut worst = 0f64;
    for (ra, rb) in a.iter().zip(&b) {
        for (x, y) in ra.iter().zip(rb) {
            worst = worst.max((x - y).abs());
        }
    }
    assert!(
        worst < 1e-9,
        "the app's plan and deburr plan's differ by {worst}"
    );
    // The file the app exported earlier is the same plan as the CLI's too.
    let exported = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
    assert_eq!(csv_numbers(&exported), b);

    // Settings are kept: the job is first in the recent list.
    let ui = std::fs::read_to_string(config.path().join("ui.json")).unwrap();
    assert!(ui.contains("tuned.deburr.toml"), "{ui}");
}
