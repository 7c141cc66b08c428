//! Plots under the 3D view (egui_plot): burr height and feed rate along the
//! path (Zhou 2025 Fig. 7f), the variant ranking, the registration's
//! convergence, and the trajectory error against ground truth where the job
//! has it. Clicking the path plots marks that place in 3D.

use super::DeburrApp;
use eframe::egui;
use egui_plot::{Bar, BarChart, HLine, Legend, Line, Plot, PlotPoints, VLine};

/// Which plot the bottom panel shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PlotTab {
    #[default]
    Path,
    Joints,
    Variants,
    Convergence,
    Error,
}

/// Where along the x axis a plot was clicked.
fn clicked_x(r: &egui_plot::PlotResponse<()>) -> Option<f64> {
    let pos = r.response.interact_pointer_pos()?;
    r.response
        .clicked()
        .then(|| r.transform.value_from_position(pos).x)
}

/// The target whose arc length is nearest `x`.
fn nearest(s: &[f64], x: f64) -> Option<usize> {
    s.iter()
        .enumerate()
        .min_by(|a, b| (a.1 - x).abs().total_cmp(&(b.1 - x).abs()))
        .map(|(i, _)| i)
}

impl DeburrApp {
    pub(super) fn plots(&mut self, ui: &mut egui::Ui) {
        let tab_id = egui::Id::unique("plot tab");
        let mut tab: PlotTab = ui.data(|d| d.get_temp(tab_id)).unwrap_or_default();
        ui.horizontal(|ui| {
            ui.selectable_value(
                &mut tab,
                PlotTab::Path,
                "Burr height and feed along the path",
            );
            let has_joints = self
                .results
                .plan
                .as_ref()
                .is_some_and(|p| !p.export.cell.target_joints.is_empty());
            if has_joints {
                ui.selectable_value(&mut tab, PlotTab::Joints, "Joints along the path");
            }
            if self.results.variants.is_some() {
                ui.selectable_value(&mut tab, PlotTab::Variants, "Variant ranking");
            }
            ui.selectable_value(&mut tab, PlotTab::Convergence, "Registration convergence");
            if self.results.trajectory_errors.is_some() {
                ui.selectable_value(&mut tab, PlotTab::Error, "Trajectory error");
            }
        });
        ui.data_mut(|d| d.insert_temp(tab_id, tab));
        match tab {
            PlotTab::Path => self.path_plots(ui),
            PlotTab::Joints => self.joint_plots(ui),
            PlotTab::Variants => self.variant_plot(ui),
            PlotTab::Convergence => self.convergence_plot(ui),
            PlotTab::Error => self.error_plot(ui),
        }
    }

    fn path_plots(&mut self, ui: &mut egui::Ui) {
        let Some(plan) = self.results.plan.clone() else {
            return;
        };
        let path = &plan.path;
        let s = &path.s_mm;
        let series =
            |v: &[f64]| -> PlotPoints<'static> { s.iter().zip(v).map(|(x, y)| [*x, *y]).collect() };
        let link = egui::Id::unique("path plots");
        // Side by side, each the strip's full height (at least 200 px at
        // the default strip), each with its own y axis title.
        let h = (ui.available_height() - 4.0).max(120.0);
        let marker = self.view.highlight.and_then(|i| s.get(i).copied());
        let mut clicked = None;
        let plots = [
            ("burr height", "mm", &plan.heights.height_mm),
            ("feed", "mm/s", &plan.feed.feed_mm_s),
        ];
        ui.columns(2, |cols| {
            for (k, (name, unit, values)) in plots.into_iter().enumerate() {
                let r = Plot::new(("path plot", k))
                    .height(h)
                    .link_axis(link, [true, false])
                    .link_cursor(link, [true, false])
                    .x_axis_label("arc length along the path, mm")
                    .y_axis_label(format!("{name}, {unit}"))
                    .allow_scroll(false)
                    .show(&mut cols[k], |p| {
                        p.line(Line::new(name, series(values)));
                        if let Some(x) = marker {
                            p.vline(VLine::new("selected", x));
                        }
                    });
                clicked = clicked.or(clicked_x(&r));
            }
        });
        if let Some(x) = clicked {
            self.set_highlight(nearest(s, x));
        }
    }

    /// The six joints along the path (arc length), each with its limits
    /// where they are near (within the curve's own span of it), the
    /// selected target marked; a click selects a target.
    fn joint_plots(&mut self, ui: &mut egui::Ui) {
        let Some(plan) = self.results.plan.clone() else {
            return;
        };
        let c = &plan.export.cell;
        if c.target_joints.is_empty() {
            ui.label("No joints: the arm was not checked or refused the plan.");
            return;
        }
        let s = &plan.path.s_mm;
        let limits = c.robot.model.data().limits_deg;
        let link = egui::Id::unique("joint plots");
        let h = ((ui.available_height() - 8.0) / 2.0).max(90.0);
        let marker = self.view.highlight.and_then(|i| s.get(i).copied());
        let mut clicked = None;
        for row in 0..2 {
            ui.columns(3, |cols| {
                for (col, ui) in cols.iter_mut().enumerate() {
                    let k = 3 * row + col;
                    let v: Vec<f64> = c.target_joints.iter().map(|j| j[k].to_degrees()).collect();
                    let (lo, hi) = limits[k];
                    let (min, max) = v
                        .iter()
                        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
                            (a.min(*x), b.max(*x))
                        });
                    let span = (max - min).max(20.0);
                    let r = Plot::new(("joint plot", k))
                        .height(h)
                        .link_axis(link, [true, false])
                        .link_cursor(link, [true, false])
                        .y_axis_label(format!("A{}, ° ({lo}..{hi})", k + 1))
                        .allow_scroll(false)
                        .show(ui, |p| {
                            let pts: PlotPoints = s.iter().zip(&v).map(|(x, y)| [*x, *y]).collect();
                            p.line(Line::new(format!("A{}", k + 1), pts));
                            for l in [lo, hi] {
                                if l >= min - span && l <= max + span {
                                    p.hline(
                                        HLine::new("limit", l)
                                            .color(egui::Color32::from_rgb(230, 90, 90)),
                                    );
                                }
                            }
                            if let Some(x) = marker {
                                p.vline(VLine::new("selected", x));
                            }
                        });
                    clicked = clicked.or(clicked_x(&r));
                }
            });
        }
        if let Some(x) = clicked {
            self.set_highlight(nearest(s, x));
        }
    }

    fn variant_plot(&mut self, ui: &mut egui::Ui) {
        let Some(v) = self.results.variants.clone() else {
            return;
        };
        let bars: Vec<Bar> = v
            .ranking
            .iter()
            .enumerate()
            .map(|(k, s)| Bar::new((k + 1) as f64, s.score_mm).name(s.variant.label()))
            .collect();
        let r = Plot::new("variants plot")
            .x_axis_label("rank (1 = chosen)")
            .y_axis_label("score, mm")
            .allow_scroll(false)
            .show(ui, |p| p.bar_chart(BarChart::new("score", bars).width(0.7)));
        if r.response.clicked() {
            if let Some(pos) = r.response.interact_pointer_pos() {
                let x = r.transform.value_from_position(pos).x.round();
                if x >= 1.0 && (x as usize) <= v.ranking.len() {
                    self.select_variant(x as usize - 1);
                }
            }
        }
    }

    fn convergence_plot(&self, ui: &mut egui::Ui) {
        let h = &self.results.rigid_history;
        if h.is_empty() {
            ui.label("No registration history yet.");
            return;
        }
        Plot::new("convergence plot")
            .legend(Legend::default())
            .x_axis_label("iteration of the final local fit")
            .y_axis_label("inlier RMSE, mm / fitness")
            .allow_scroll(false)
            .show(ui, |p| {
                let rmse: PlotPoints = h
                    .iter()
                    .enumerate()
                    .map(|(i, x)| [i as f64 + 1.0, x.1])
                    .collect();
                let fit: PlotPoints = h
                    .iter()
                    .enumerate()
                    .map(|(i, x)| [i as f64 + 1.0, x.0])
                    .collect();
                p.line(Line::new("inlier RMSE (mm)", rmse));
                p.line(Line::new("fitness (share of inliers)", fit));
            });
    }

    fn error_plot(&self, ui: &mut egui::Ui) {
        let Some(err) = &self.results.trajectory_errors else {
            return;
        };
        let max = err.iter().copied().fold(0.0, f64::max).max(1e-3);
        let bins = 30;
        let w = max / bins as f64;
        let mut counts = vec![0usize; bins];
        for e in err {
            counts[((e / w) as usize).min(bins - 1)] += 1;
        }
        let rmse = (err.iter().map(|e| e * e).sum::<f64>() / err.len().max(1) as f64).sqrt();
        let bars: Vec<Bar> = counts
            .iter()
            .enumerate()
            .map(|(k, &c)| Bar::new((k as f64 + 0.5) * w, c as f64).width(w * 0.9))
            .collect();
        Plot::new("error plot")
            .x_axis_label(format!(
                "distance of the planned contact point to the true contour, mm (RMSE {rmse:.3} mm)"
            ))
            .y_axis_label("targets")
            .allow_scroll(false)
            .show(ui, |p| p.bar_chart(BarChart::new("trajectory error", bars)));
    }
}
