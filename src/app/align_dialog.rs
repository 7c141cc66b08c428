//! Run → Align views: the operator's manual alignment of two scan files,
//! from pairs of corresponding points Ctrl+clicked on each.

use super::action::{Action, Shared};
use super::state::Alignment;
use super::style::WARN;
use crate::planner::geometry::math::rigid_from_pairs as align_pairs;
use eframe::egui;

/// The alignment window: the pairs picked so far, while it is open.
#[derive(Default)]
pub struct AlignDialog {
    pub alignment: Option<Alignment>,
}

impl AlignDialog {
    pub fn ui(&mut self, ctx: &egui::Context, s: &Shared) -> Vec<Action> {
        let mut out = Vec::new();
        let Some(a) = self.alignment.as_mut() else {
            return out;
        };
        if a.cad {
            let (apply, open) = cad_window(ctx, s, a);
            out.extend(apply);
            if !open {
                self.alignment = None;
            }
            return out;
        }
        let files: Vec<String> = s
            .results
            .inputs
            .as_ref()
            .map(|i| i.scan_files.iter().map(|f| f.path.clone()).collect())
            .unwrap_or_default();
        let mut open = true;
        let mut apply = false;
        egui::Window::new("Align views manually")
            .open(&mut open)
            .default_width(480.0)
            .show(ctx, |ui| {
                ui.label("Ctrl+click corresponding points: on the fixed view and on the moving one, in the same order (3 or more pairs). Apply moves the moving file's T_scan_from_view; stitching then starts from there.");
                if files.len() < 2 {
                    ui.colored_label(
                        WARN,
                        "the job has one scan file: manual alignment needs two (one per view)",
                    );
                }
                for (label, sel) in [("fixed", &mut a.fixed), ("moving", &mut a.moving)] {
                    egui::ComboBox::from_label(label)
                        .selected_text(files.get(*sel).cloned().unwrap_or_default())
                        .show_ui(ui, |ui| {
                            for (k, f) in files.iter().enumerate() {
                                ui.selectable_value(sel, k, f);
                            }
                        });
                }
                ui.label(format!(
                    "{} point(s) on the fixed view, {} on the moving one",
                    a.fixed_points.len(),
                    a.moving_points.len()
                ));
                match align_pairs(&a.moving_points, &a.fixed_points) {
                    Ok((_, rms)) => {
                        ui.label(format!("fit RMS {rms:.3} mm over {} pairs", a.fixed_points.len()));
                    }
                    Err(e) => {
                        ui.colored_label(WARN, e);
                    }
                }
                if let Some(m) = &a.message {
                    ui.colored_label(WARN, m);
                }
                ui.horizontal(|ui| {
                    if ui.button("Clear").clicked() {
                        a.fixed_points.clear();
                        a.moving_points.clear();
                    }
                    if ui
                        .add_enabled(a.fixed != a.moving, egui::Button::new("Apply"))
                        .clicked()
                    {
                        apply = true;
                    }
                });
            });
        if apply {
            out.push(Action::ApplyAlignment(a.clone()));
        }
        if !open {
            self.alignment = None;
        }
        out
    }
}

/// The CAD-to-scan window (`[params.rigid] point_pairs`): a point on the
/// CAD, then the same point on the scan, three pairs or more. What it asks
/// for (an action) and whether it stays open.
fn cad_window(
    ctx: &egui::Context,
    s: &Shared,
    a: &mut crate::app::state::Alignment,
) -> (Option<Action>, bool) {
    let in_job = s
        .doc
        .job
        .as_ref()
        .map_or(0, |j| j.params.rigid.point_pairs.len());
    let mut open = true;
    let mut out = None;
    egui::Window::new("Align CAD to scan by point pairs")
        .open(&mut open)
        .default_width(480.0)
        .show(ctx, |ui| {
            ui.label("For a part nothing else localises. Ctrl+click a point on the CAD (where the registration placed it, or the nominal CAD in its own frame), then the same point on the scan; 3 or more pairs, spread over the part. Apply stores them in the job; the pose starts from their fit and the registration refines it.");
            let next = if a.fixed_points.len() <= a.moving_points.len() {
                "next: a point on the CAD"
            } else {
                "next: the same point on the scan"
            };
            ui.label(format!(
                "{} point(s) on the CAD, {} on the scan — {next}",
                a.fixed_points.len(),
                a.moving_points.len()
            ));
            if a.fixed_points.len() == a.moving_points.len() {
                match align_pairs(&a.moving_points, &a.fixed_points) {
                    Ok((_, rms)) => {
                        ui.label(format!(
                            "fit RMS {rms:.2} mm over {} pairs (the CAD is nominal: the real part differs by its tolerances)",
                            a.fixed_points.len()
                        ));
                    }
                    Err(e) => {
                        ui.colored_label(WARN, e.replace("fixed view", "CAD").replace("moving one", "scan"));
                    }
                }
            }
            if let Some(m) = &a.message {
                ui.colored_label(WARN, m);
            }
            if in_job > 0 {
                ui.label(format!("the job holds {in_job} pair(s): the pose starts from them"));
            }
            ui.horizontal(|ui| {
                if ui.button("Clear").clicked() {
                    a.fixed_points.clear();
                    a.moving_points.clear();
                }
                if ui.button("Apply").clicked() {
                    out = Some(Action::ApplyAlignment(a.clone()));
                }
                if in_job > 0 && ui.button("Remove the job's pairs").clicked() {
                    out = Some(Action::ApplyAlignment(crate::app::state::Alignment {
                        cad: true,
                        ..Default::default()
                    }));
                }
            });
        });
    (out, open)
}
