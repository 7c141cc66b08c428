//! Run → Compare: every method planned on the job, side by side (the
//! gate, the point-cloud RMSE, the path length, the cycle time and, on a
//! generated part, the trajectory error against its ground truth).

use super::action::Shared;
use super::worker::METHOD_COLOURS;
use eframe::egui;

/// The comparison window: open or not (the rows are the app's results).
#[derive(Default)]
pub struct CompareWindow {
    pub open: bool,
}

impl CompareWindow {
    pub fn ui(&mut self, ctx: &egui::Context, s: &Shared) {
        if !self.open {
            return;
        }
        let mut open = true;
        egui::Window::new("Method comparison")
            .open(&mut open)
            .default_width(620.0)
            .show(ctx, |ui| {
                if s.run.comparing {
                    ui.horizontal(|ui| {
                        ui.spinner();
                        ui.label(&s.run.status);
                    });
                }
                let Some(rows) = &s.results.comparison else {
                    ui.label("Planning with every method…");
                    return;
                };
                let truth = rows.iter().any(|r| r.trajectory.is_some());
                egui::Grid::new("compare grid").striped(true).show(ui, |ui| {
                    for h in ["method", "gate", "point-cloud RMSE", "path length", "path time", "saving"] {
                        ui.strong(h);
                    }
                    if truth {
                        for h in ["trajectory RMSE", "max", "coverage"] {
                            ui.strong(h);
                        }
                    }
                    ui.end_row();
                    for r in rows {
                        let rgb = METHOD_COLOURS
                            .iter()
                            .find(|c| c.0 == r.method)
                            .map_or([200; 3], |c| c.1);
                        ui.colored_label(
                            egui::Color32::from_rgb(rgb[0], rgb[1], rgb[2]),
                            r.method.name(),
                        );
                        if let Some(e) = &r.error {
                            ui.label(format!("failed: {e}"));
                            ui.end_row();
                            continue;
                        }
                        ui.label(if r.gate_passed { "passed" } else { "refused" });
                        ui.label(format!("{:.3} mm", r.pointcloud_rmse_mm));
                        ui.label(format!("{:.1} mm", r.length_mm));
                        ui.label(format!("{:.1} s", r.cycle_time_s));
                        ui.label(format!("{:.1} %", r.saving_pct));
                        if let Some((rmse, max, cov)) = r.trajectory {
                            ui.label(format!("{rmse:.3} mm"));
                            ui.label(format!("{max:.3} mm"));
                            ui.label(format!("{:.1} %", cov * 100.0));
                        }
                        ui.end_row();
                    }
                });
                if truth {
                    ui.label(
                        egui::RichText::new("trajectory: planned contact points (robot frame) against the true contour of this generated part (ground_truth.json)")
                            .small(),
                    );
                }
                ui.label(egui::RichText::new("Each method's path is a layer (\"Path by …\") in its colour.").small());
            });
        if !open {
            self.open = false;
        }
    }
}
