//! The desktop app: a 3D viewport over the layer model, a side panel with
//! the layers, their colour modes and legends, the camera, and the
//! burr-plane picks. The job is loaded and run through every stage in a
//! background thread; each stage's result adds layers as it arrives.

pub mod scene;
pub mod viewport;

use crate::planner::burr::plane::{fit_burr_plane, BurrPlaneFit, PlaneFitParams};
use crate::planner::job::{Job, Method};
use crate::planner::math::Point3;
use crate::planner::pipeline::{Inputs, Pipeline, Progress, Stage, StageStatus};
use crate::planner::spatial::KdTree;
use crate::render::layers::{Layer, Legend};
use eframe::egui;
use std::path::PathBuf;
use std::sync::mpsc::{channel, Receiver};
use std::sync::Arc;
use viewport::Viewport;

/// What the background job reports.
enum Msg {
    Progress(String),
    Inputs(Arc<Inputs>),
    /// The prepared scan's points and normals (robot frame), voxel size.
    Prep(Vec<Point3>, Vec<crate::planner::math::Vec3>, f64),
    Rigid {
        t_robot_from_part: crate::planner::math::Iso3,
        fitness: f64,
        rmse_mm: f64,
        deviation: Vec<f32>,
    },
    /// Per scan point: B (NaN outside the band) and the label; B_thr.
    Segment {
        b: Vec<f32>,
        label: Vec<u32>,
        b_thr: f64,
        burr: usize,
        warnings: Vec<String>,
    },
    /// The deformed CADs' layers (NICP, TC-NICP) and a summary line each.
    Deform(Vec<Layer>, Vec<String>),
    /// The tolerance variants' ranking (variant and hybrid methods).
    Variants(Arc<crate::planner::variants::VariantOutput>),
    /// The scan's distance to the variant of this rank (1-based).
    /// ... and whether to show it (the operator picked that variant).
    VariantDeviation(usize, Vec<f32>, bool),
    /// The path, feed and burr-grid layers and the plan's summary lines.
    Path(Vec<Layer>, Vec<String>),
    Status(Vec<(Stage, StageStatus)>),
    Failed(String),
}

pub struct DeburrApp {
    job_path: PathBuf,
    rx: Receiver<Msg>,
    status: String,
    stages: Vec<(Stage, StageStatus)>,
    inputs: Option<Arc<Inputs>>,
    scan_tree: Option<Arc<KdTree>>,
    pub layers: Vec<Layer>,
    pub viewport: Viewport,
    pub picks: Vec<Point3>,
    plane: Option<Result<BurrPlaneFit, String>>,
    registration: Option<(f64, f64)>,
    /// Segmentation and deformation summaries for the panel.
    pub segment_summary: Vec<String>,
    pub deform_summary: Vec<String>,
    pub path_summary: Vec<String>,
    /// Which deformation the viewport shows.
    pub show_method: Method,
    /// The tolerance variants, ranked, and the one shown (0-based rank).
    pub variants: Option<Arc<crate::planner::variants::VariantOutput>>,
    pub selected_variant: Option<usize>,
    t_robot_from_part: Option<crate::planner::math::Iso3>,
    tx: std::sync::mpsc::Sender<Msg>,
    ctx: egui::Context,
    error: Option<String>,
}

impl DeburrApp {
    pub fn new(cc: &eframe::CreationContext<'_>, job_path: PathBuf) -> Self {
        if let Some(rs) = cc.wgpu_render_state.as_ref() {
            let r = crate::render::gpu::SceneRenderer::new(&rs.device, Some(rs.target_format));
            rs.renderer.write().callback_resources.insert(r);
        }
        let (tx, rx) = channel();
        let app_tx = tx.clone();
        let (ctx, path) = (cc.egui_ctx.clone(), job_path.clone());
        std::thread::spawn(move || {
            let send = |m: Msg| {
                let _ = tx.send(m);
                ctx.request_repaint();
            };
            let t2 = tx.clone();
            let c2 = ctx.clone();
            let progress = Progress::with_sink(move |stage, f, msg| {
                let _ = t2.send(Msg::Progress(format!(
                    "{stage}: {msg} ({:.0} %)",
                    f * 100.0
                )));
                c2.request_repaint();
            });
            let job = match Job::load(&path) {
                Ok(j) => j,
                Err(e) => return send(Msg::Failed(e.to_string())),
            };
            let mut pipe = Pipeline::default();
            let st = pipe.run(&job, Stage::Inputs, &progress);
            let Some((_, inputs)) = pipe.inputs.clone() else {
                return send(Msg::Status(st));
            };
            send(Msg::Inputs(inputs.clone()));
            let st = pipe.run(&job, Stage::Prep, &progress);
            if let Some((_, prep)) = pipe.prep.clone() {
                send(Msg::Prep(
                    prep.scan.cloud.points.clone(),
                    prep.scan.frames.normals.clone(),
                    job.params.prep.voxel_mm,
                ));
            } else {
                return send(Msg::Status(st));
            }
            let st = pipe.run(&job, Stage::Rigid, &progress);
            if let Some((_, rigid)) = pipe.rigid.clone() {
                let _ = tx.send(Msg::Progress("deviation map".into()));
                let dev = scene::deviation_to_cad(&inputs, &rigid.t_robot_from_part, 10.0);
                let (fitness, rmse_mm) = rigid
                    .result()
                    .map_or((0.0, 0.0), |r| (r.fitness, r.inlier_rmse_mm));
                send(Msg::Rigid {
                    t_robot_from_part: rigid.t_robot_from_part,
                    fitness,
                    rmse_mm,
                    deviation: dev,
                });
            } else {
                return send(Msg::Status(st));
            }
            let st = pipe.run(&job, Stage::Segment, &progress);
            let Some((_, seg)) = pipe.segment.clone() else {
                return send(Msg::Status(st));
            };
            let (b, label) = scene::burr_values(&seg);
            send(Msg::Segment {
                b,
                label,
                b_thr: job.params.segment.b_thr,
                burr: seg.burr_indices.len(),
                warnings: seg.warnings.clone(),
            });
            let st = pipe.run(&job, Stage::Deform, &progress);
            if let Some((_, d)) = pipe.deform.clone() {
                let ps = &d.segment.part;
                let t = ps.t_part_from_robot.inverse();
                let mut layers = Vec::new();
                let mut lines = Vec::new();
                for (m, key, label) in [
                    (Method::Nicp, "deform.nicp", "NICP"),
                    (Method::Tcnicp, "deform.tcnicp", "TC-NICP"),
                ] {
                    if let Some(r) = d.get(m) {
                        let mut ls = scene::deformed_layers(
                            key,
                            label,
                            r,
                            &inputs.cad,
                            &ps.template.nodes,
                            job.params.deform.template_spacing_mm,
                            &t,
                        );
                        if m == Method::Nicp {
                            ls.iter_mut().for_each(|l| l.visible = false);
                        }
                        layers.extend(ls);
                        let rep = &r.deformation.report;
                        lines.push(format!(
                            "{label}: point-cloud RMSE {:.3} mm, |v| max {:.2} mm, {} of {} nodes at their bound",
                            r.fit.pointcloud_rmse_mm, rep.max_displacement_mm, rep.projected_nodes, rep.nodes
                        ));
                    }
                }
                lines.extend(d.warnings.iter().cloned());
                send(Msg::Deform(layers, lines));
                if let Some(v) = &d.variants {
                    send(Msg::Variants(Arc::new(v.clone())));
                }
            } else {
                return send(Msg::Status(st));
            }
            let st = pipe.run(&job, Stage::Export, &progress);
            if let Some((_, e)) = pipe.export.clone() {
                send(Msg::Path(
                    scene::path_layers(&e),
                    crate::planner::export::summary_lines(&e),
                ));
            }
            send(Msg::Status(st));
        });
        DeburrApp {
            job_path,
            rx,
            status: "loading".into(),
            stages: Vec::new(),
            inputs: None,
            scan_tree: None,
            layers: Vec::new(),
            viewport: Viewport::default(),
            picks: Vec::new(),
            plane: None,
            registration: None,
            segment_summary: Vec::new(),
            deform_summary: Vec::new(),
            path_summary: Vec::new(),
            show_method: Method::Tcnicp,
            variants: None,
            selected_variant: None,
            t_robot_from_part: None,
            tx: app_tx,
            ctx: cc.egui_ctx.clone(),
            error: None,
        }
    }

    fn layer_mut(&mut self, key: &str) -> Option<&mut Layer> {
        self.layers.iter_mut().find(|l| l.key == key)
    }

    fn set_layer(&mut self, mut l: Layer) {
        if let Some(old) = self.layers.iter_mut().find(|x| x.key == l.key) {
            l.version = old.version + 1;
            l.visible = old.visible;
            *old = l;
        } else {
            self.layers.push(l);
        }
    }

    fn poll(&mut self) {
        while let Ok(m) = self.rx.try_recv() {
            match m {
                Msg::Progress(s) => self.status = s,
                Msg::Inputs(i) => {
                    self.picks = i.picks.clone();
                    self.scan_tree = Some(Arc::new(KdTree::new(&i.scan.points)));
                    self.set_layer(scene::scan_layer(&i));
                    self.set_layer(scene::cad_nominal_layer(&i));
                    if let Ok(m) = i.cad.to_parry() {
                        let m = Arc::new(m);
                        self.viewport.meshes = vec![
                            (
                                "cad.nominal".into(),
                                m.clone(),
                                nalgebra::Isometry3::identity(),
                            ),
                            ("cad.placed".into(), m, nalgebra::Isometry3::identity()),
                        ];
                    }
                    self.inputs = Some(i);
                    self.refit_plane();
                    self.viewport.fit(&self.layers);
                    self.status = "inputs loaded; registering".into();
                }
                Msg::Prep(points, normals, voxel_mm) => {
                    self.set_layer(scene::normals_layer(&points, &normals, voxel_mm));
                }
                Msg::Rigid {
                    t_robot_from_part,
                    fitness,
                    rmse_mm,
                    deviation,
                } => {
                    if let Some(i) = self.inputs.clone() {
                        self.set_layer(scene::cad_placed_layer(&i, &t_robot_from_part));
                        for m in self
                            .viewport
                            .meshes
                            .iter_mut()
                            .filter(|m| m.0 == "cad.placed")
                        {
                            m.2 = t_robot_from_part;
                        }
                        if let Some(scan) = self.layer_mut("scan") {
                            scene::add_deviation_mode(scan, deviation);
                        }
                    }
                    self.registration = Some((fitness, rmse_mm));
                    self.t_robot_from_part = Some(t_robot_from_part);
                }
                Msg::Segment {
                    b,
                    label,
                    b_thr,
                    burr,
                    warnings,
                } => {
                    let band = label.iter().filter(|&&l| l > 0).count();
                    if let Some(scan) = self.layer_mut("scan") {
                        scene::add_burr_modes(scan, b, &label, b_thr);
                    }
                    self.segment_summary = vec![format!("Burr: {burr} of {band} band points")];
                    self.segment_summary.extend(warnings);
                }
                Msg::Deform(layers, lines) => {
                    for l in layers {
                        self.set_layer(l);
                    }
                    self.deform_summary = lines;
                }
                Msg::Path(layers, lines) => {
                    for l in layers {
                        self.set_layer(l);
                    }
                    self.path_summary = lines;
                }
                Msg::Variants(v) => {
                    self.variants = Some(v);
                    // The chosen one is shown; the scan keeps its colouring.
                    self.show_variant(0, false);
                }
                Msg::VariantDeviation(rank, dev, activate) => {
                    if let Some(scan) = self.layer_mut("scan") {
                        scene::add_distance_mode(
                            scan,
                            &format!("distance to variant {rank}"),
                            dev,
                            |n| n.starts_with("distance to variant"),
                            activate,
                        );
                    }
                }
                Msg::Status(st) => {
                    self.status = match st
                        .iter()
                        .find(|s| matches!(s.1, StageStatus::Failed { .. }))
                    {
                        Some((stage, StageStatus::Failed { message })) => {
                            format!("{stage:?} failed: {message}")
                        }
                        _ => "ready".into(),
                    };
                    self.stages = st;
                }
                Msg::Failed(e) => {
                    self.status = "failed".into();
                    self.error = Some(e);
                }
            }
        }
    }

    /// Shows one method's deformation layers and hides the other's (each
    /// layer's checkbox still toggles it alone).
    pub fn show_deformation(&mut self, m: Method) {
        self.show_method = m;
        let (on, off) = match m {
            Method::Nicp => ("deform.nicp.", "deform.tcnicp."),
            _ => ("deform.tcnicp.", "deform.nicp."),
        };
        for l in &mut self.layers {
            if l.key.starts_with(off) {
                l.visible = false;
            } else if l.key.starts_with(on) && !l.key.ends_with(".arrows") {
                l.visible = true;
            }
        }
    }

    /// The operator selects the variant of rank `k` (0-based): it is shown
    /// over the scan, and the scan is coloured by its distance to it.
    pub fn select_variant(&mut self, k: usize) {
        self.show_variant(k, true);
    }

    /// Shows the variant of rank `k` over the scan and computes the scan's
    /// distance to it in the background (made the active colouring when
    /// `colour_scan`).
    fn show_variant(&mut self, k: usize, colour_scan: bool) {
        let (Some(v), Some(i), Some(t)) = (
            self.variants.clone(),
            self.inputs.clone(),
            self.t_robot_from_part,
        ) else {
            return;
        };
        let Some(s) = v.ranking.get(k) else {
            return;
        };
        self.selected_variant = Some(k);
        let mesh = scene::variant_mesh(&i.cad, s);
        self.set_layer(scene::variant_layer(&mesh, k + 1, &s.variant.label(), &t));
        if let Some(l) = self.layer_mut("variant.view") {
            l.visible = true;
        }
        let (tx, ctx) = (self.tx.clone(), self.ctx.clone());
        std::thread::spawn(move || {
            let dev = scene::deviation_to_mesh(&mesh, &i.scan.points, &t, 10.0);
            let _ = tx.send(Msg::VariantDeviation(k + 1, dev, colour_scan));
            ctx.request_repaint();
        });
    }

    /// Refits the burr plane from the picks and rebuilds its layers.
    pub fn refit_plane(&mut self) {
        let picks_layer = scene::picks_layer(&self.picks);
        self.set_layer(picks_layer);
        let Some(i) = self.inputs.clone() else {
            return;
        };
        let scan = self.scan_tree.as_ref().map(|t| (&i.scan.points[..], &**t));
        let fit = fit_burr_plane(&self.picks, scan, &PlaneFitParams::default());
        self.layers
            .retain(|l| l.key != "burr.plane" && l.key != "burr.normal");
        if let Ok(f) = &fit {
            let bb = i.scan.aabb();
            let (c, half) = bb.map_or((Point3::origin(), 100.0), |b| {
                (b.center(), 0.6 * b.extent().max())
            });
            for l in scene::plane_layers(f, c, half) {
                self.set_layer(l);
            }
        }
        self.plane = Some(fit.map_err(|e| e.to_string()));
    }

    fn side_panel(&mut self, ui: &mut egui::Ui) {
        ui.heading("deburr");
        ui.label(egui::RichText::new(self.job_path.display().to_string()).small());
        ui.horizontal_wrapped(|ui| {
            if !matches!(self.status.as_str(), "ready" | "failed") {
                ui.spinner();
            }
            ui.label(&self.status);
        });
        if let Some(e) = &self.error {
            ui.colored_label(egui::Color32::from_rgb(230, 90, 90), e);
        }
        if let Some((fit, rmse)) = self.registration {
            ui.label(format!(
                "Registration: fitness {:.1} %, inlier RMSE {rmse:.3} mm",
                fit * 100.0
            ));
        }
        for l in self.segment_summary.iter().chain(&self.deform_summary) {
            ui.label(l);
        }
        if !self.deform_summary.is_empty() {
            ui.horizontal(|ui| {
                ui.label("Deformation shown:");
                let before = self.show_method;
                ui.radio_value(&mut self.show_method, Method::Nicp, "NICP");
                ui.radio_value(&mut self.show_method, Method::Tcnicp, "TC-NICP");
                if self.show_method != before {
                    self.show_deformation(self.show_method);
                }
            });
        }
        if !self.path_summary.is_empty() {
            ui.separator();
            ui.strong("Tool path and feed");
            for l in &self.path_summary {
                ui.label(l);
            }
        }
        if let Some(v) = self.variants.clone() {
            ui.separator();
            ui.strong("Tolerance variants");
            for i in &v.influence {
                ui.label(
                    egui::RichText::new(format!(
                        "{}: moves the contour {:.2} mm{}",
                        i.dimension,
                        i.contour_shift_mm,
                        if i.varied { ", varied" } else { "" }
                    ))
                    .small(),
                );
            }
            ui.label("score: truncated RMS point-to-plane distance (lower is better)");
            let mut pick = None;
            egui::ScrollArea::vertical()
                .id_salt("variants")
                .max_height(180.0)
                .show(ui, |ui| {
                    for (k, s) in v.ranking.iter().enumerate() {
                        let text = format!(
                            "{}. {}   {:.3} mm",
                            k + 1,
                            s.variant.label(),
                            s.score_mm
                        );
                        let rich = if k == 0 {
                            egui::RichText::new(format!("{text}  (chosen)"))
                                .strong()
                                .color(egui::Color32::from_rgb(120, 210, 120))
                        } else {
                            egui::RichText::new(text).weak()
                        };
                        if ui
                            .selectable_label(self.selected_variant == Some(k), rich)
                            .on_hover_text(format!(
                                "mean {:.3} mm, RMS {:.3} mm, {:.1} % within the reporting distance",
                                s.mean_mm,
                                s.rms_mm,
                                100.0 * s.within
                            ))
                            .clicked()
                        {
                            pick = Some(k);
                        }
                    }
                });
            if let Some(k) = pick {
                self.select_variant(k);
            }
        }
        ui.separator();
        ui.strong("Layers");
        for l in &mut self.layers {
            ui.horizontal(|ui| {
                ui.checkbox(&mut l.visible, &l.name);
            });
            if l.visible && l.modes.len() > 1 {
                egui::ComboBox::from_id_salt(format!("mode {}", l.key))
                    .selected_text(l.modes[l.active_mode].name.clone())
                    .show_ui(ui, |ui| {
                        for (k, m) in l.modes.iter().enumerate() {
                            ui.selectable_value(&mut l.active_mode, k, &m.name);
                        }
                    });
            }
            if l.visible && matches!(&*l.geometry, crate::render::Geometry::Mesh { .. }) {
                ui.horizontal(|ui| {
                    ui.add(egui::Slider::new(&mut l.opacity, 0.05..=1.0).text("opacity"));
                    ui.checkbox(&mut l.wireframe, "wire");
                });
            }
            if l.visible {
                if let Some(m) = l.mode() {
                    legend(ui, &m.legend);
                }
            }
        }
        ui.separator();
        ui.strong("View");
        self.viewport.controls(ui, &self.layers);
        ui.separator();
        ui.strong("Picks for the burr growth plane");
        ui.label("Ctrl+click the scan to add a pick; drag a marker to move it.");
        let mut remove = None;
        for (k, p) in self.picks.iter().enumerate() {
            ui.horizontal(|ui| {
                let res = match &self.plane {
                    Some(Ok(f)) => format!(
                        "  {:+.2} mm",
                        f.pick_residuals_mm.get(k).copied().unwrap_or(0.0)
                    ),
                    _ => String::new(),
                };
                ui.label(format!(
                    "{}: ({:.1}, {:.1}, {:.1}){res}",
                    k + 1,
                    p.x,
                    p.y,
                    p.z
                ));
                if ui
                    .small_button("delete")
                    .on_hover_text("delete this pick")
                    .clicked()
                {
                    remove = Some(k);
                }
            });
        }
        if let Some(k) = remove {
            self.picks.remove(k);
            self.refit_plane();
        }
        match &self.plane {
            Some(Ok(f)) => {
                let n = f.plane.normal;
                ui.label(format!(
                    "normal ({:.4}, {:.4}, {:.4}), RMS {:.3} mm over {} picks + {} scan points",
                    n.x,
                    n.y,
                    n.z,
                    f.rms_mm,
                    f.pick_inliers.iter().filter(|&&b| b).count(),
                    f.scan_points
                ));
            }
            Some(Err(e)) => {
                ui.colored_label(egui::Color32::from_rgb(240, 170, 60), e);
            }
            None => {}
        }
    }
}

/// A legend: a colour bar with its range and unit, or swatches.
fn legend(ui: &mut egui::Ui, l: &Legend) {
    match l {
        Legend::None => {}
        Legend::Bar { map, range, unit } => {
            let (rect, _) = ui.allocate_exact_size(
                egui::vec2(ui.available_width().min(220.0), 12.0),
                egui::Sense::hover(),
            );
            let n = 48;
            for k in 0..n {
                let t = (k as f32 + 0.5) / n as f32;
                let c = map.eval_u8(t);
                let x0 = rect.left() + rect.width() * k as f32 / n as f32;
                let x1 = rect.left() + rect.width() * (k + 1) as f32 / n as f32;
                ui.painter().rect_filled(
                    egui::Rect::from_x_y_ranges(x0..=x1, rect.y_range()),
                    0.0,
                    egui::Color32::from_rgb(c[0], c[1], c[2]),
                );
            }
            ui.horizontal(|ui| {
                ui.label(egui::RichText::new(format!("{:.2} {unit}", range[0])).small());
                ui.label(
                    egui::RichText::new(format!("… {:.2} {unit} ({})", range[1], map.name()))
                        .small(),
                );
            });
        }
        Legend::Categories(c) => {
            ui.horizontal_wrapped(|ui| {
                for (rgb, label) in c {
                    let (r, _) =
                        ui.allocate_exact_size(egui::vec2(10.0, 10.0), egui::Sense::hover());
                    ui.painter().rect_filled(
                        r,
                        2.0,
                        egui::Color32::from_rgb(rgb[0], rgb[1], rgb[2]),
                    );
                    ui.label(egui::RichText::new(label).small());
                }
            });
        }
    }
}

impl eframe::App for DeburrApp {
    fn ui(&mut self, ui: &mut egui::Ui, frame: &mut eframe::Frame) {
        self.poll();
        egui::Panel::left("side")
            .default_size(330.0)
            .show(ui, |ui| {
                egui::ScrollArea::vertical().show(ui, |ui| self.side_panel(ui));
            });
        egui::CentralPanel::default().show(ui, |ui| {
            let ev = self.viewport.show(ui, frame, &self.layers);
            if let Some(e) = ev {
                self.handle(e);
            }
        });
    }
}

impl DeburrApp {
    fn handle(&mut self, e: viewport::Event) {
        match e {
            viewport::Event::AddPick(p) => {
                self.picks.push(p);
                self.refit_plane();
            }
            viewport::Event::MovePick(k, p) => {
                if let Some(q) = self.picks.get_mut(k) {
                    *q = p;
                    self.refit_plane();
                }
            }
        }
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
