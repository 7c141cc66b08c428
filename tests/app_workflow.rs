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
    let mut h = app::app_on(job.clone(), [1400.0, 900.0], cfg.clone());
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
    // (+0.3: at +0.6 the flash left unlabelled has the tool 0.46 mm into
    // the scanned part at one target with these picks, and the gate
    // refuses the export, as it should.)
    let burr0 = burr_in_mask(h.state());
    let b_thr0 = h.state().doc.job.as_ref().unwrap().params.segment.b_thr;
    h.get_by_role_and_label(Role::Slider, "B_thr")
        .set_value_accesskit(b_thr0 + 0.3);
    h.run_steps(1);
    {
        let a = h.state();
        assert!((a.doc.job.as_ref().unwrap().params.segment.b_thr - (b_thr0 + 0.3)).abs() < 1e-9);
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
        (h.state().doc.job.as_ref().unwrap().params.segment.b_thr - (b_thr0 + 0.3)).abs() < 1e-9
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
        app::ctrl_click(&mut h, q);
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

    // The arm: drawn at the program's first move; its joint plots; playback
    // moves it along the program, the selected target with it.
    let arm_at = |a: &DeburrApp| -> Option<[f32; 3]> {
        a.view
            .layers
            .iter()
            .find(|l| l.key == "robot.arm")
            .and_then(|l| l.geometry.positions().last().copied())
    };
    let first = arm_at(h.state()).expect("the arm is drawn with the plan");
    {
        let c = &h.state().results.plan.as_ref().unwrap().export.cell;
        assert!(c.failure.is_none() && !c.target_joints.is_empty());
    }
    h.get_by_label("Joints").click();
    h.run_steps(2);
    h.get_by_label("Play").click_accesskit();
    h.run_steps(30);
    {
        let a = h.state();
        let pb = &a.panels.robot.playback;
        assert!(pb.playing && pb.pos > 0, "playback did not move: {pb:?}");
        let order = &a.results.plan.as_ref().unwrap().export.cell.frame.order;
        assert_eq!(a.view.highlight, Some(order[pb.pos]));
        let now = arm_at(a).unwrap();
        assert!(now != first, "the arm did not move");
    }
    h.get_by_label("Pause").click_accesskit();
    h.run_steps(2);
    let paused = h.state().panels.robot.playback.clone();
    h.run_steps(5);
    assert!(!paused.playing && h.state().panels.robot.playback.pos == paused.pos);

    // Export from the dialog (Ctrl+E), into a folder typed in its field.
    let out = dir.path().join("app_export");
    h.key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::E);
    h.run_steps(2);
    assert!(h.state().panels.export.open);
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
        matches!(h.state().panels.export.message, Some(Ok(_))),
        "{:?}",
        h.state().panels.export.message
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
    assert!(h.state().panels.save_as.0.open);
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

/// A new user's first job (issue 23): a CAD mesh and a scan file dropped on
/// the window fill the New job form (units guessed and shown, a tolerance
/// table from the CAD's size, the job file in the projects folder; put
/// beside the CAD, it is written only once the operator agrees); the drawing's
/// tolerances come from a file, "Create job" writes the job and opens it;
/// without picks the segment stage says what is missing; picks on the
/// parting line give a plan, exported and passing the RAPID grammar check,
/// and the job saved from the app plans with `deburr plan` unchanged.
#[test]
fn a_new_job_from_a_cad_and_a_scan_file_to_an_exported_program() {
    if !app::gpu_available() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    // The default scan (0.5 mm): on a 1.5 mm one the wall check refuses
    // this part (the scan shows its wall beside the flash nowhere).
    let p = SynthParams {
        part: PartKind::Cover,
        seed: 11,
        ..Default::default()
    };
    let case = synth::generate(&p, &Progress::none()).unwrap();
    let data = dir.path().join("from_the_scanner");
    synth::write_case(&case, &data, "generated").unwrap();
    // Only what a user has: the mesh, the scan, the drawing's tolerances.
    let mine = dir.path().join("my part");
    std::fs::create_dir_all(&mine).unwrap();
    for f in ["cad.stl", "scan.ply", "tolerances.toml"] {
        std::fs::copy(data.join(f), mine.join(f)).unwrap();
    }
    let mut h = app::app_on(data.join("generated.deburr.toml"), [1400.0, 1000.0], None);
    wait(&mut h, "the first job", 600, idle);
    h.state_mut()
        .open_files(&[mine.join("scan.ply"), mine.join("cad.stl")]);
    h.run_steps(2);
    {
        let f = h
            .state()
            .panels
            .new_job
            .as_ref()
            .expect("the New job window");
        assert!(f.cad.ends_with("cad.stl"), "the mesh is the CAD: {}", f.cad);
        assert_eq!(f.scan_paths().len(), 1);
        assert!(f.scan_paths()[0].ends_with("scan.ply"));
        let info = f.cad_info.as_ref().unwrap().as_ref().unwrap();
        assert!(
            info.units_note.contains("guessed mm"),
            "{}",
            info.units_note
        );
        assert_eq!(f.tolerances.dimensions.len(), 3);
        // Not beside the CAD: in the projects folder.
        assert!(
            f.job_path.ends_with("deburr-projects/cad.deburr.toml"),
            "{}",
            f.job_path
        );
    }
    // The job file here, among the data: asked first.
    let job_path = mine.join("cad.deburr.toml");
    h.state_mut().panels.new_job.as_mut().unwrap().job_path = job_path.display().to_string();
    h.run_steps(2);
    // The units guess is on screen.
    assert!(h.query_all_by_label_contains("guessed mm").next().is_some());
    // The drawing's tolerances from their file, typed into its field.
    h.get_by_role_and_label(Role::TextInput, "Tolerances file")
        .focus();
    h.run_steps(1);
    h.get_by_role_and_label(Role::TextInput, "Tolerances file")
        .type_text(mine.join("tolerances.toml").to_str().unwrap());
    h.run_steps(1);
    h.get_all_by_label("Load").last().unwrap().click();
    h.run_steps(2);
    assert_eq!(
        h.state().panels.new_job.as_ref().unwrap().tolerances,
        case.spec,
        "{:?}",
        h.state().panels.new_job.as_ref().unwrap().message
    );
    h.get_by_label("Create job").click();
    h.run_steps(2);
    {
        let m = h.state().panels.new_job.as_ref().unwrap().message.clone();
        assert!(
            m.as_deref()
                .is_some_and(|m| m.contains("in the folder of the input")),
            "{m:?}"
        );
        assert!(!job_path.exists(), "not written without asking");
    }
    h.get_by_label("into the data folder").click();
    h.run_steps(1);
    h.get_by_label("Create job").click();
    h.run_steps(2);
    assert!(
        job_path.is_file(),
        "{:?}",
        h.state()
            .panels
            .new_job
            .as_ref()
            .and_then(|f| f.message.clone())
    );
    assert!(h.state().panels.new_job.is_none(), "the window closes");
    assert_eq!(h.state().doc.job_path, job_path);
    // No picks yet: the files load and show, the segment stage says why it waits.
    wait(&mut h, "the new job's inputs", 600, |a| {
        !a.run.running && a.results.inputs.is_some()
    });
    assert!(h.state().view.layers.iter().any(|l| l.key == "scan"));
    let seg = h
        .state()
        .run
        .stages
        .iter()
        .find(|s| s.0 == deburr::planner::core::progress::Stage::Segment)
        .map(|s| s.1.clone());
    assert!(
        matches!(&seg, Some(StageState::NeedsInput(m)) if m.contains("at least 3")),
        "{seg:?}"
    );
    // The picks, as Ctrl+clicks on the scan send them.
    for q in &case.job.burr_plane_points {
        let q = deburr::planner::geometry::math::Point3::new(q[0], q[1], q[2]);
        h.state_mut()
            .handle(deburr::app::viewport::Event::AddPick(q));
    }
    wait(&mut h, "the plan", 600, |a| {
        idle(a) && a.results.plan.is_some()
    });
    let plan = h.state().results.plan.clone().unwrap();
    assert!(plan.export.gate.passed, "{}", plan.export.gate.describe(10));
    // One cycle time everywhere: the panel's summary, the comparison's row
    // for the job's method and the program are the same figure.
    let (cycle, _) = plan.cycle_time();
    assert!(h
        .state()
        .results
        .path_summary
        .iter()
        .any(|l| l.contains(&format!("Path time {cycle:.1} s"))));
    h.state_mut().compare_methods();
    wait(&mut h, "the comparison", 600, |a| {
        idle(a) && a.results.comparison.is_some()
    });
    let rows = h.state().results.comparison.clone().unwrap();
    let row = rows
        .iter()
        .find(|r| r.method == deburr::planner::model::method::Method::Tcnicp)
        .unwrap();
    assert_eq!(row.cycle_time_s, cycle);
    let out = dir.path().join("export");
    let msg = h.state_mut().export_to(&out, false);
    assert!(msg.is_ok(), "{msg:?}");
    rapidcheck(&out.join("program.mod"));
    // Saved, the job is what the CLI plans.
    h.state_mut()
        .run_command(deburr::app::commands::Command::SaveJob);
    h.run_steps(1);
    let saved = deburr::planner::model::job::Job::load(&job_path).unwrap();
    assert_eq!(
        saved.burr_plane_points.len(),
        case.job.burr_plane_points.len()
    );
    let cli_out = dir.path().join("cli");
    let outcome = deburr::cli::plan(&job_path, &cli_out, false).unwrap();
    assert_eq!(outcome, deburr::cli::PlanOutcome::Written);
}
