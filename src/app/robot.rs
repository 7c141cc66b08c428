//! The arm in the app: drawn at the selected target (a plot click, the
//! playback), played back along the program at a multiple of its own
//! time, and its section in the side panel: the configuration the
//! planner chose or why it refused, the playback controls, the joints.

use super::action::{Action, Shared};
use super::plan_layers;
use super::state::Playback;
use super::style::{BAD, OK, WARN};
use crate::planner::pipeline::Plan;
use crate::render::layers::Layer;
use eframe::egui;

/// The robot section and the playback it owns.
#[derive(Default)]
pub struct RobotPanel {
    pub playback: Playback,
    /// The reach map asked for, and the plan's export it was made of.
    pub reach: Option<(usize, crate::planner::algorithms::placement::ReachMap)>,
}

/// The reach map's cell, mm.
const REACH_CELL_MM: f64 = 100.0;

/// Which plan's export a reach map was made of.
fn plan_key(plan: &Plan) -> usize {
    std::sync::Arc::as_ptr(&plan.export) as usize
}

impl RobotPanel {
    /// The arm's layer at the highlighted target (else the playback's);
    /// `None` where the arm is hidden or the plan has no joints.
    pub fn arm_layer(&self, plan: &Plan, highlight: Option<usize>) -> Option<Layer> {
        let c = &plan.export.cell;
        let order = &c.frame.order;
        if !self.playback.show_arm || c.target_joints.is_empty() || order.is_empty() {
            return None;
        }
        let pos = self.playback.pos.min(order.len() - 1);
        let i = highlight
            .filter(|&i| i < c.target_joints.len())
            .unwrap_or(order[pos]);
        Some(plan_layers::arm_layer(
            &c.robot,
            &c.target_joints[i],
            &crate::planner::algorithms::reach::tool_mount(
                plan.export.params.tool_length_mm,
                plan.export.params.tool_tilt_deg,
            ),
            false,
        ))
    }

    /// One frame of playback: the program's time moves on by the frame's
    /// time times the speed; returns the target the arm has reached
    /// (`None`: not playing).
    pub fn tick(&mut self, ctx: &egui::Context, plan: Option<&Plan>) -> Option<usize> {
        if !self.playback.playing {
            return None;
        }
        let Some(plan) = plan else {
            self.playback.playing = false;
            return None;
        };
        let c = &plan.export.cell;
        let order = &c.frame.order;
        let n = order.len();
        if n < 2 || c.target_joints.is_empty() {
            self.playback.playing = false;
            return None;
        }
        let dt = ctx.input(|i| i.stable_dt).clamp(0.0, 0.1) as f64;
        let ds = plan.path.segment_lengths();
        let feed = &plan.export.program_feed_mm_s;
        let pb = &mut self.playback;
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
        ctx.request_repaint();
        Some(order[pb.pos])
    }

    /// The reach map's layer, if one was made of this plan.
    pub fn reach_layer(&self, plan: &Plan) -> Option<Layer> {
        let (k, m) = self.reach.as_ref()?;
        (*k == plan_key(plan)).then(|| plan_layers::reach_map_layer(m))?
    }

    /// The reach map's controls: make it, and move the base to its best
    /// cell (an edit of the job, undoable).
    fn reach_ui(&mut self, ui: &mut egui::Ui, s: &Shared, plan: &Plan) -> Vec<Action> {
        let mut out = Vec::new();
        let key = plan_key(plan);
        if ui
            .button("Reach map")
            .on_hover_text("where the arm's base could stand: the floor round the program in 100 mm cells, each coloured by the worst margin from the singularities and joint limits where one configuration takes the whole program")
            .clicked()
        {
            let c = &plan.export.cell;
            let m = crate::planner::stages::export::cell::reach_map(
                &plan.export_input(),
                &plan.export,
                &c.robot,
                REACH_CELL_MM,
            );
            self.reach = m.map(|m| (key, m));
            out.push(Action::UpdateArm);
        }
        let Some((k, m)) = &self.reach else {
            return out;
        };
        if *k != key {
            ui.label("The reach map is of an earlier plan: make it again.");
            return out;
        }
        let one = m.cells.iter().filter(|c| c.margin_deg.is_some()).count();
        match m.best() {
            Some(b) => {
                let moved = (b.x_mm - m.base_mm[0]).hypot(b.y_mm - m.base_mm[1]);
                ui.add(
                    egui::Label::new(format!(
                        "Reach map: {one} floor cells take the program in one configuration; the nearest with the widest margin ({:.1}°) is x {:.0}, y {:.0} mm, {moved:.0} mm from the base",
                        b.margin_deg.unwrap_or(0.0),
                        b.x_mm,
                        b.y_mm
                    ))
                    .wrap(),
                );
                if ui
                    .button("Move the base there")
                    .on_hover_text(
                        "set robot.T_world_from_base to that cell (undoable) and plan again",
                    )
                    .clicked()
                {
                    if let Some(job) = s.doc.job.as_ref() {
                        let mut j = job.clone();
                        j.robot.t_world_from_base[0][3] = b.x_mm;
                        j.robot.t_world_from_base[1][3] = b.y_mm;
                        out.push(Action::EditJob(Box::new(j)));
                    }
                }
            }
            None => {
                ui.colored_label(
                    BAD,
                    format!(
                        "Reach map: none of its {} cells takes the program in one configuration",
                        m.cells.len()
                    ),
                );
            }
        }
        out
    }

    /// The side panel's robot section.
    pub fn ui(&mut self, ui: &mut egui::Ui, s: &Shared) -> Vec<Action> {
        ui.strong("Robot");
        let Some(plan) = &s.results.plan else {
            ui.label("The arm appears once a plan is made.");
            return Vec::new();
        };
        let c = &plan.export.cell;
        ui.label(format!(
            "{}: program time {:.1} s (path time {:.1} s + home, approach and retract {:.1} s)",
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
        let mut out = if c.checked {
            self.reach_ui(ui, s, plan)
        } else {
            Vec::new()
        };
        let order = &c.frame.order;
        if c.target_joints.is_empty() || order.is_empty() {
            return out;
        }
        let n = order.len();
        let before = self.playback.clone();
        let pb = &mut self.playback;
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
        if pb.pos != before.pos {
            out.push(Action::Highlight(Some(i)));
        } else if pb.show_arm != before.show_arm {
            out.push(Action::UpdateArm);
        }
        out
    }
}
