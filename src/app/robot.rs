//! The arm in the app: drawn at the selected target (a plot click, the
//! playback), played back along the program at a multiple of its own
//! time, and its section in the side panel: the configuration the
//! planner chose or why it refused, the playback controls, the joints.

use super::panel::{BAD, OK, WARN};
use super::{plan_layers, DeburrApp};
use eframe::egui;

impl DeburrApp {
    /// The arm layer at the highlighted target (else the playback's).
    pub(super) fn update_arm(&mut self) {
        self.view.remove_layers(|l| l.key == "robot.arm");
        let Some(plan) = &self.results.plan else {
            return;
        };
        let c = &plan.export.cell;
        let order = &c.frame.order;
        if !self.view.playback.show_arm || c.target_joints.is_empty() || order.is_empty() {
            return;
        }
        let pos = self.view.playback.pos.min(order.len() - 1);
        let i = self
            .view
            .highlight
            .filter(|&i| i < c.target_joints.len())
            .unwrap_or(order[pos]);
        let l = plan_layers::arm_layer(
            &c.robot,
            &c.target_joints[i],
            plan.export.params.tool_length_mm,
            false,
        );
        self.view.set_layer(l);
    }

    /// One frame of playback: the program's time moves on by the frame's
    /// time times the speed; the arm goes to the target it has reached.
    pub(super) fn tick_playback(&mut self, ctx: &egui::Context) {
        if !self.view.playback.playing {
            return;
        }
        let Some(plan) = self.results.plan.clone() else {
            self.view.playback.playing = false;
            return;
        };
        let c = &plan.export.cell;
        let order = &c.frame.order;
        let n = order.len();
        if n < 2 || c.target_joints.is_empty() {
            self.view.playback.playing = false;
            return;
        }
        let dt = ctx.input(|i| i.stable_dt).clamp(0.0, 0.1) as f64;
        let ds = plan.path.segment_lengths();
        let feed = &plan.export.program_feed_mm_s;
        let pb = &mut self.view.playback;
        pb.pos = pb.pos.min(n - 1);
        pb.carry_s += dt * pb.speed as f64;
        for _ in 0..n {
            let i = order[pb.pos];
            let step = ds[i] / feed[i].max(0.1);
            if pb.carry_s < step {
                break;
            }
            pb.carry_s -= step;
            pb.pos = (pb.pos + 1) % n;
        }
        self.view.highlight = Some(order[pb.pos]);
        self.update_highlight();
        ctx.request_repaint();
    }

    /// The side panel's robot section.
    pub(super) fn robot_section(&mut self, ui: &mut egui::Ui) {
        ui.strong("Robot");
        let Some(plan) = self.results.plan.clone() else {
            ui.label("The arm appears once a plan is made.");
            return;
        };
        let c = &plan.export.cell;
        ui.label(format!(
            "{}: program {:.1} s (path {:.1} s, home, approach and retract {:.1} s)",
            c.arm, c.cycle_time_s, c.path_time_s, c.frame_time_s
        ));
        if !c.checked {
            ui.colored_label(
                WARN,
                "Reach and configuration not checked (robot.check = false)",
            );
        } else if let Some(f) = &c.failure {
            ui.add(
                egui::Label::new(egui::RichText::new(format!("Refused: {}", f.line())).color(BAD))
                    .wrap(),
            );
            if !c.faulty_targets.is_empty() {
                ui.colored_label(
                    BAD,
                    format!(
                        "{} target(s) no configuration takes (red in the view)",
                        c.faulty_targets.len()
                    ),
                );
            }
        } else {
            ui.colored_label(
                OK,
                format!(
                    "One configuration (cfx {}), no flip: |A5| ≥ {:.1}°, elbow ≥ {:.1}°, limits ≥ {:.1}° away",
                    c.cfx.unwrap_or(0),
                    c.min_wrist_deg,
                    c.min_elbow_deg,
                    c.min_limit_margin_deg
                ),
            );
        }
        let order = &c.frame.order;
        if c.target_joints.is_empty() || order.is_empty() {
            return;
        }
        let n = order.len();
        let before = self.view.playback.clone();
        let pb = &mut self.view.playback;
        pb.pos = pb.pos.min(n - 1);
        ui.horizontal(|ui| {
            let label = if pb.playing { "Pause" } else { "Play" };
            if ui
                .button(label)
                .on_hover_text("move the arm along the program")
                .clicked()
            {
                pb.playing = !pb.playing;
            }
            ui.add(egui::Slider::new(&mut pb.pos, 0..=n - 1).text("move"));
        });
        ui.add(
            egui::Slider::new(&mut pb.speed, 1.0..=100.0)
                .logarithmic(true)
                .text("× program time"),
        );
        ui.checkbox(&mut pb.show_arm, "Show the arm");
        let pos_changed = pb.pos != before.pos;
        let i = order[pb.pos];
        let j = c.target_joints[i];
        ui.label(format!(
            "target {} (s = {:.1} mm), confdata {:?}",
            i + 1,
            plan.path.s_mm[i],
            c.target_conf[i]
        ));
        ui.label(
            egui::RichText::new(
                (0..6)
                    .map(|k| format!("A{} {:.1}°", k + 1, j[k].to_degrees()))
                    .collect::<Vec<_>>()
                    .join("  "),
            )
            .small(),
        );
        if pos_changed {
            self.set_highlight(Some(i));
        } else if self.view.playback.show_arm != before.show_arm {
            self.update_arm();
        }
    }
}
