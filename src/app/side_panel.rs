//! The side panel's own sections: the job and the run's status, the layer
//! list (visibility, colour mode, legend) and the burr-plane picks. The
//! view's controls and the robot section sit between them (the viewport
//! and [`super::robot::RobotPanel`] draw those).

use super::action::{Action, LayerStyle, Shared};
use super::commands::{self, Command};
use super::style::{BAD, WARN};
use crate::planner::algorithms::burr_plane::PlaneFitParams;
use crate::render::layers::Legend;
use eframe::egui;

/// The side panel's sections (no state of their own).
#[derive(Default)]
pub struct SidePanel;

impl SidePanel {
    /// The job file, the run's status (and Cancel), and the layers.
    pub fn top(&mut self, ui: &mut egui::Ui, s: &Shared) -> Vec<Action> {
        let mut out = Vec::new();
        ui.heading("deburr");
        ui.label(egui::RichText::new(s.doc.job_path.display().to_string()).small());
        // One line whatever the status says (the panels below keep their place).
        ui.horizontal(|ui| {
            if s.run.running {
                ui.spinner();
                if ui
                    .small_button("Cancel")
                    .on_hover_text(commands::tooltip(ui.ctx(), Command::Cancel))
                    .clicked()
                {
                    out.push(Action::Command(Command::Cancel));
                }
            }
            ui.add(egui::Label::new(&s.run.status).truncate())
                .on_hover_text(&s.run.status);
        });
        ui.separator();
        layers_section(ui, s, &mut out);
        out
    }

    /// The picks for the burr growth plane and the plane fitted to them.
    pub fn picks(&mut self, ui: &mut egui::Ui, s: &Shared) -> Vec<Action> {
        let mut out = Vec::new();
        ui.strong("Picks for the burr growth plane");
        ui.label("Ctrl+click the scan to add a pick; drag a marker to move it.");
        for (k, p) in s.doc.picks.iter().enumerate() {
            ui.horizontal(|ui| {
                let tol = PlaneFitParams::default().pick_distance_mm;
                let (res, off) = match &s.doc.plane {
                    Some(Ok(f)) => {
                        let d = f.pick_residuals_mm.get(k).copied().unwrap_or(0.0);
                        (format!("  {d:+.2} mm"), d.abs() > tol)
                    }
                    _ => (String::new(), false),
                };
                let text = format!("{}: ({:.1}, {:.1}, {:.1}){res}", k + 1, p.x, p.y, p.z);
                if off {
                    ui.colored_label(BAD, format!("{text} off"))
                        .on_hover_text(format!("farther than {tol} mm (the picks' tolerance) from the plane: move or delete it"));
                } else {
                    ui.label(text);
                }
                if ui
                    .small_button("delete")
                    .on_hover_text("delete this pick")
                    .clicked()
                {
                    out.push(Action::RemovePick(k));
                }
            });
        }
        match &s.doc.plane {
            Some(Ok(f)) => {
                let n = f.plane.normal;
                ui.label(format!(
                    "normal ({:.4}, {:.4}, {:.4}); pick RMS {:.3} mm over {} picks (the fit also used {} scan points that agree with them)",
                    n.x,
                    n.y,
                    n.z,
                    f.pick_rms_mm,
                    f.pick_inliers.iter().filter(|&&b| b).count(),
                    f.scan_points
                ));
                let sp = &f.spread;
                ui.label(format!(
                    "spread {:.0} mm along the line through the picks, {:.0} mm across it: tilt fixed to {:.1} deg",
                    2.0 * sp.along_mm,
                    2.0 * sp.across_mm,
                    sp.tilt_deg
                ));
                if let Some(m) = sp.problem() {
                    ui.colored_label(WARN, format!("Waiting for a pick across the part: {m}"));
                }
            }
            Some(Err(e)) => {
                ui.colored_label(WARN, e);
            }
            None => {}
        }
        out
    }
}

/// Each layer: its checkbox, colour mode, opacity and legend.
fn layers_section(ui: &mut egui::Ui, s: &Shared, out: &mut Vec<Action>) {
    ui.strong("Layers");
    for l in &s.view.layers {
        let mut st = LayerStyle::of(l);
        // In the panel's own (vertical) layout, so a long name wraps at the
        // panel's edge instead of widening every row below it.
        ui.checkbox(&mut st.visible, &l.name);
        if l.visible && l.modes.len() > 1 {
            egui::ComboBox::from_id_salt(format!("mode {}", l.key))
                .selected_text(l.modes[l.active_mode].name.clone())
                .show_ui(ui, |ui| {
                    for (i, m) in l.modes.iter().enumerate() {
                        ui.selectable_value(&mut st.active_mode, i, &m.name);
                    }
                });
        }
        if l.visible && matches!(&*l.geometry, crate::render::Geometry::Mesh { .. }) {
            ui.horizontal(|ui| {
                ui.add(egui::Slider::new(&mut st.opacity, 0.05..=1.0).text("opacity"));
                ui.checkbox(&mut st.wireframe, "wire");
            });
        }
        if l.visible {
            if let Some(m) = l.mode() {
                legend(ui, &m.legend);
            }
        }
        if st != LayerStyle::of(l) {
            out.push(Action::StyleLayer(l.key.clone(), st));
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
