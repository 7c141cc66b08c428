//! Helpers for the app's egui_kittest tests (GUI builds only).
use deburr::app::DeburrApp;
use egui_kittest::Harness;
use std::time::{Duration, Instant};

/// Whether a wgpu adapter is there; without one the test may only be
/// skipped on purpose (`DEBURR_SKIP_GPU_TESTS=1`), else it fails saying
/// what to install.
pub fn gpu_available() -> bool {
    if deburr::render::gpu::headless_device().is_ok() {
        return true;
    }
    assert!(
        std::env::var("DEBURR_SKIP_GPU_TESTS").is_ok_and(|v| v == "1"),
        "no wgpu adapter: apt install mesa-vulkan-drivers libvulkan1, or set DEBURR_SKIP_GPU_TESTS=1"
    );
    false
}

/// Steps the harness until `done` holds (the background job reports
/// through a channel the app polls every frame), then a few frames more.
pub fn wait(h: &mut Harness<DeburrApp>, what: &str, secs: u64, done: impl Fn(&DeburrApp) -> bool) {
    let t0 = Instant::now();
    while !done(h.state()) {
        assert!(
            t0.elapsed().as_secs() < secs,
            "{what} did not happen within {secs} s; status: {}",
            h.state().run.status
        );
        std::thread::sleep(Duration::from_millis(50));
        h.step();
    }
    h.run_steps(3);
}

/// The app on `job` in the harness with the wgpu renderer, its window
/// `size` points, settings kept in `config_dir` (none: not kept).
pub fn app_on(
    job: std::path::PathBuf,
    size: [f32; 2],
    config_dir: Option<std::path::PathBuf>,
) -> Harness<'static, DeburrApp> {
    Harness::builder()
        .with_size(size)
        .wgpu()
        .build_eframe(move |cc| DeburrApp::with_config(cc, job.clone(), config_dir.clone()))
}

/// The generated cover part (1.5 mm scan spacing) of `seed`.
#[allow(dead_code)]
pub fn cover(seed: u64) -> deburr::planner::synth::SynthCase {
    let p = deburr::planner::synth::SynthParams {
        part: deburr::planner::synth::PartKind::Cover,
        seed,
        scan_spacing_mm: 1.5,
        ..Default::default()
    };
    deburr::planner::synth::generate(&p, &deburr::planner::core::progress::Progress::none())
        .unwrap()
}

/// A Ctrl+click (a pick) at the screen position of world point `p`: the
/// pointer moved there, pressed and released, a frame each.
#[allow(dead_code)]
pub fn ctrl_click(h: &mut Harness<DeburrApp>, p: &deburr::planner::geometry::math::Point3) {
    use eframe::egui;
    let (cam, rect, size) = {
        let v = &h.state().view.viewport;
        (v.camera, v.rect, v.size)
    };
    let (s, _) = cam
        .project(glam::Vec3::new(p.x as f32, p.y as f32, p.z as f32), size)
        .expect("the point is in view");
    let pos = rect.min + egui::vec2(s.x, s.y);
    let ctrl = egui::Modifiers {
        ctrl: true,
        command: true,
        ..Default::default()
    };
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

/// The cover (seed 5) written to `dir` as `name`, the arm's base `front_mm`
/// behind its contour's centre along x (too close for the arm to take
/// it); the job file and the base as it stands.
#[allow(dead_code)]
pub fn cover_in_front(
    dir: &std::path::Path,
    name: &str,
    front_mm: f64,
) -> (std::path::PathBuf, [[f64; 4]; 4]) {
    let mut case = cover(5);
    case.job.params.checks.max_contact_to_scan_mm = 25.0;
    let c = &case.truth.contour_robot;
    let mean = |k: usize| c.iter().map(|p| p[k]).sum::<f64>() / c.len() as f64;
    case.job.robot.t_world_from_base[0][3] = mean(0) - front_mm;
    case.job.robot.t_world_from_base[1][3] = mean(1);
    deburr::planner::synth::write_case(&case, dir, name).unwrap();
    (
        dir.join(format!("{name}.deburr.toml")),
        case.job.robot.t_world_from_base,
    )
}
