//! The desktop app. For now a window that loads the job in the background and
//! shows what it loaded; the 3D viewer issue replaces the central panel.

use crate::planner::job::Job;
use crate::planner::pipeline::{run_inputs, Inputs, Progress};
use eframe::egui;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};

enum Load {
    Running(String),
    Done(Box<Inputs>),
    Failed(String),
}

pub struct DeburrApp {
    job_path: PathBuf,
    state: Arc<Mutex<Load>>,
}

impl DeburrApp {
    fn new(cc: &eframe::CreationContext<'_>, job_path: PathBuf) -> Self {
        let state = Arc::new(Mutex::new(Load::Running("starting".into())));
        let (st, ctx, path) = (state.clone(), cc.egui_ctx.clone(), job_path.clone());
        std::thread::spawn(move || {
            let st2 = st.clone();
            let ctx2 = ctx.clone();
            let progress = Progress::with_sink(move |stage, f, msg| {
                if let Ok(mut s) = st2.lock() {
                    *s = Load::Running(format!("{stage}: {msg} ({:.0} %)", f * 100.0));
                }
                ctx2.request_repaint();
            });
            let res = Job::load(&path).and_then(|job| run_inputs(&job, &progress));
            if let Ok(mut s) = st.lock() {
                *s = match res {
                    Ok(i) => Load::Done(Box::new(i)),
                    Err(e) => Load::Failed(e.to_string()),
                };
            }
            ctx.request_repaint();
        });
        DeburrApp { job_path, state }
    }
}

impl eframe::App for DeburrApp {
    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        egui::CentralPanel::default().show(ui, |ui| {
            ui.heading("deburr");
            ui.label(format!("Job: {}", self.job_path.display()));
            ui.separator();
            let Ok(state) = self.state.lock() else {
                return;
            };
            match &*state {
                Load::Running(msg) => {
                    ui.horizontal(|ui| {
                        ui.spinner();
                        ui.label(msg);
                    });
                }
                Load::Failed(msg) => {
                    ui.colored_label(egui::Color32::from_rgb(220, 80, 80), format!("Could not load the job: {msg}"));
                }
                Load::Done(i) => {
                    ui.label(format!(
                        "CAD: {} ({} vertices, {} triangles; units {}, {})",
                        i.cad_file.path,
                        i.cad.vertices.len(),
                        i.cad.triangles.len(),
                        i.cad_file.units,
                        i.cad_file.units_note
                    ));
                    for s in &i.scan_files {
                        ui.label(format!("Scan: {} ({} points, units {})", s.path, s.count, s.units));
                    }
                    let n = i.burr_plane.normal;
                    ui.label(format!(
                        "Burr plane from {} picks: normal ({:.3}, {:.3}, {:.3}), pick RMS {:.3} mm",
                        i.picks.len(),
                        n.x,
                        n.y,
                        n.z,
                        i.burr_plane_rms_mm
                    ));
                    ui.separator();
                    ui.label("The 3D viewer comes with the viewer issue; `deburr plan` runs the planner headless.");
                }
            }
        });
    }
}

/// Opens the app window on a job file.
pub fn run(job_path: PathBuf) -> anyhow::Result<()> {
    let options = eframe::NativeOptions {
        viewport: egui::ViewportBuilder::default()
            .with_inner_size([1280.0, 800.0])
            .with_title("deburr"),
        ..Default::default()
    };
    eframe::run_native(
        "deburr",
        options,
        Box::new(move |cc| Ok(Box::new(DeburrApp::new(cc, job_path)))),
    )
    .map_err(|e| anyhow::anyhow!("could not open the window: {e}"))
}
