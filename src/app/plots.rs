//! Plots under the 3D view (egui_plot): burr height and feed rate along the
//! path (Zhou 2025 Fig. 7f), the variant ranking, the registration's
//! convergence, and the trajectory error against ground truth where the job
//! has it. Clicking the path plots marks that place in 3D.

use super::action::{Action, Shared};
use eframe::egui;
use egui_plot::{AxisHints, Bar, BarChart, HLine, Legend, Line, Plot, PlotPoints, VLine};

/// An x axis with its title and tick labels at least 32 px apart (egui_plot's
/// 60 px left a 300 px wide plot of a 485 mm path with only "0").
fn x_axis(label: &str) -> Vec<AxisHints<'static>> {
    vec![AxisHints::new_x()
        .label(label.to_string())
        .label_spacing(32.0..=48.0)]
}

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

/// The plots under the view, and which one is shown.
#[derive(Default)]
pub struct Plots {
    pub tab: PlotTab,
}

impl Plots {
    pub fn ui(&mut self, ui: &mut egui::Ui, s: &Shared) -> Vec<Action> {
        let r = s.results;
        let tab = &mut self.tab;
        if r.plan.is_none() {
            // The strip stays while there is no plan (it appearing with the
            // first plan made the view jump).
            ui.weak("The plots of the path (burr height, feed, joints), the registration and the error appear here when the plan is made.");
            return Vec::new();
        }
        // Short tabs that wrap: a row wider than the strip widened the
        // panel and cut off the right-hand plot at 1280 x 800.
        ui.horizontal_wrapped(|ui| {
            ui.selectable_value(tab, PlotTab::Path, "Height & feed")
                .on_hover_text("Burr height and feed rate along the path (Zhou 2025 Fig. 7f)");
            let has_joints = r
                .plan
                .as_ref()
                .is_some_and(|p| !p.export.cell.target_joints.is_empty());
            if has_joints {
                ui.selectable_value(tab, PlotTab::Joints, "Joints")
                    .on_hover_text("The arm's six joints along the path, with their limits");
            }
            if r.variants.is_some() {
                ui.selectable_value(tab, PlotTab::Variants, "Variants")
                    .on_hover_text("The tolerance variants ranked by their score");
            }
            ui.selectable_value(tab, PlotTab::Convergence, "Registration")
                .on_hover_text("The final local registration's convergence");
            if r.trajectory_errors.is_some() {
                ui.selectable_value(tab, PlotTab::Error, "Trajectory error")
                    .on_hover_text("The planned contact points against the true contour");
            }
        });
        let picked = match self.tab {
            PlotTab::Path => path_plots(ui, s).map(|i| Action::Highlight(Some(i))),
            PlotTab::Joints => joint_plots(ui, s).map(|i| Action::Highlight(Some(i))),
            PlotTab::Variants => variant_plot(ui, s).map(Action::SelectVariant),
            PlotTab::Convergence => {
                convergence_plot(ui, s);
                None
            }
            PlotTab::Error => {
                error_plot(ui, s);
                None
            }
        };
        picked.into_iter().collect()
    }
}

/// Burr height and feed along the path; returns the target clicked.
fn path_plots(ui: &mut egui::Ui, s: &Shared) -> Option<usize> {
    let plan = s.results.plan.as_ref()?;
    let path = &plan.path;
    let arc = &path.s_mm;
    let series =
        |v: &[f64]| -> PlotPoints<'static> { arc.iter().zip(v).map(|(x, y)| [*x, *y]).collect() };
    let link = egui::Id::unique("path plots");
    // Side by side, each the strip's full height (at least 200 px at
    // the default strip), each with its own y axis title.
    let h = (ui.available_height() - 4.0).max(120.0);
    let marker = s.view.highlight.and_then(|i| arc.get(i).copied());
    let mut clicked = None;
    let plots = [
        ("burr height", "mm", &plan.heights.height_mm),
        ("feed", "mm/s", &plan.feed.feed_mm_s),
    ];
    ui.columns(2, |cols| {
        for (k, (name, unit, values)) in plots.into_iter().enumerate() {
            // The y range from 0 to a little over the largest value (a flat
            // feed line got -100..100 from the automatic bounds).
            let top = values
                .iter()
                .copied()
                .filter(|v| v.is_finite())
                .fold(0.0, f64::max);
            let r = Plot::new(("path plot", k))
                .height(h)
                .include_y(0.0)
                .include_y(if top > 0.0 { top * 1.1 } else { 1.0 })
                .link_axis(link, [true, false])
                .link_cursor(link, [true, false])
                .custom_x_axes(x_axis("arc length along the path, mm"))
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
    clicked.and_then(|x| nearest(arc, x))
}

/// The six joints along the path (arc length), each with its limits
/// where they are near (within the curve's own span of it), the
/// selected target marked; a click selects a target.
fn joint_plots(ui: &mut egui::Ui, s: &Shared) -> Option<usize> {
    let plan = s.results.plan.as_ref()?;
    let c = &plan.export.cell;
    if c.target_joints.is_empty() {
        ui.label("No joints: the arm was not checked or refused the plan.");
        return None;
    }
    let arc = &plan.path.s_mm;
    let limits = c.robot.model.data().limits_deg;
    let link = egui::Id::unique("joint plots");
    let h = ((ui.available_height() - 8.0) / 2.0).max(90.0);
    let marker = s.view.highlight.and_then(|i| arc.get(i).copied());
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
                    .custom_x_axes(x_axis("arc length, mm"))
                    .y_axis_label(format!("A{}, ° ({lo}..{hi})", k + 1))
                    .allow_scroll(false)
                    .show(ui, |p| {
                        let pts: PlotPoints = arc.iter().zip(&v).map(|(x, y)| [*x, *y]).collect();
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
    clicked.and_then(|x| nearest(arc, x))
}

/// The variants' scores by rank; returns the rank clicked (0-based).
fn variant_plot(ui: &mut egui::Ui, s: &Shared) -> Option<usize> {
    let v = s.results.variants.as_ref()?;
    let bars: Vec<Bar> = v
        .ranking
        .iter()
        .enumerate()
        .map(|(k, s)| Bar::new((k + 1) as f64, s.score_mm).name(s.variant.label()))
        .collect();
    let r = Plot::new("variants plot")
        .custom_x_axes(x_axis("rank (1 = chosen)"))
        .y_axis_label("score, mm")
        .allow_scroll(false)
        .show(ui, |p| p.bar_chart(BarChart::new("score", bars).width(0.7)));
    let x = clicked_x(&r)?.round();
    (x >= 1.0 && (x as usize) <= v.ranking.len()).then(|| x as usize - 1)
}

fn convergence_plot(ui: &mut egui::Ui, s: &Shared) {
    let h = &s.results.rigid_history;
    if h.is_empty() {
        ui.label("No registration history yet.");
        return;
    }
    Plot::new("convergence plot")
        .legend(Legend::default())
        .custom_x_axes(x_axis("iteration of the final local fit"))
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

fn error_plot(ui: &mut egui::Ui, s: &Shared) {
    let Some(err) = &s.results.trajectory_errors else {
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
        .custom_x_axes(x_axis(&format!(
            "distance of the planned contact point to the true contour, mm (RMSE {rmse:.3} mm)"
        )))
        .y_axis_label("targets")
        .allow_scroll(false)
        .show(ui, |p| p.bar_chart(BarChart::new("trajectory error", bars)));
}
