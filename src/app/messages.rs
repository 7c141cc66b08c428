//! The worker's messages, one method each: what the app keeps of a report.

use super::deburr_app::*;
use super::scene;
use super::state::StageState;
use super::worker::MethodRow;
use crate::planner::algorithms::variants::VariantOutput;
use crate::planner::core::progress::Stage;
use crate::planner::core::progress::Task;
use crate::planner::geometry::math::Iso3;
use crate::planner::geometry::math::{Point3, Vec3};
use crate::planner::geometry::spatial::KdTree;
use crate::planner::pipeline::{Plan, StageStatus};
use crate::planner::stages::deform::DeformOutput;
use crate::planner::stages::inputs::Inputs;
use crate::planner::stages::segment::SegmentOutput;
use crate::render::layers::Layer;
use std::sync::Arc;

impl DeburrApp {
    pub(super) fn on_progress(&mut self, stage: Task, f: f64, msg: String) {
        self.run.status = format!("{stage}: {msg} ({:.0} %)", f * 100.0);
        // Progress belongs to the stage the run is in (the
        // segmentation reports its TC-NICP rounds as "deform").
        if let Some(st) = self.run.running_stage {
            self.run
                .set_stage(st, StageState::Running(f, format!("{stage}: {msg}")));
        }
    }

    pub(super) fn on_running(&mut self, g: u64, stage: Stage) {
        if g == self.run.generation {
            self.run.running_stage = Some(stage);
            self.run
                .set_stage(stage, StageState::Running(0.0, String::new()));
        }
    }

    pub(super) fn on_status(&mut self, g: u64, st: Vec<(Stage, StageStatus)>) {
        if g != self.run.generation {
            return;
        }
        self.run.running_stage = None;
        for (stage, s) in st {
            let v = match s {
                StageStatus::Ran { seconds } => StageState::Ran(seconds),
                StageStatus::Cached => StageState::Cached,
                StageStatus::Failed { message } => StageState::Failed(message),
                StageStatus::Waiting { message } => StageState::NeedsInput(message),
                StageStatus::Skipped => StageState::Skipped,
            };
            // A cached stage keeps the time it took when it ran.
            let keep = matches!(
                (
                    &v,
                    self.run.stages.iter().find(|x| x.0 == stage).map(|x| &x.1)
                ),
                (StageState::Cached, Some(StageState::Ran(_)))
            );
            if !keep {
                self.run.set_stage(stage, v);
            }
        }
    }

    pub(super) fn on_done(&mut self, g: u64) {
        if g == self.run.generation {
            self.run.running = false;
            self.run.comparing = false;
            self.run.progress = None;
            self.run.running_stage = None;
            // A cancelled stage is out of date.
            for (_, st) in &mut self.run.stages {
                if matches!(st, StageState::Running(..)) {
                    *st = StageState::Stale;
                }
            }
            self.run.status = match self
                .run
                .stages
                .iter()
                .find(|s| matches!(s.1, StageState::Failed(_) | StageState::NeedsInput(_)))
            {
                Some((stage, StageState::Failed(m))) => {
                    format!("{} failed: {m}", stage.name())
                }
                Some((stage, StageState::NeedsInput(m))) => {
                    format!("{} waiting for you: {m}", stage.name())
                }
                _ => "ready".into(),
            };
        }
    }

    pub(super) fn on_inputs(&mut self, i: Arc<Inputs>) {
        self.results.scan_tree = Some(Arc::new(KdTree::new(&i.scan.points)));
        let first = self.results.inputs.is_none();
        self.view.set_layer(scene::scan_layer(&i));
        self.view.set_layer(scene::cad_nominal_layer(&i));
        if let Ok(m) = i.cad.to_parry() {
            let m = Arc::new(m);
            let placed = self
                .results
                .t_robot_from_part
                .unwrap_or_else(Iso3::identity);
            self.view.viewport.meshes = vec![
                ("cad.nominal".into(), m.clone(), Iso3::identity()),
                ("cad.placed".into(), m, placed),
            ];
        }
        self.results.inputs = Some(i);
        self.refit_plane();
        if first {
            self.view.viewport.fit(&self.view.layers);
        }
    }

    /// The loaded inputs' pins brought up to date (their content is the
    /// same: the views and results stay).
    pub(super) fn on_input_pins(&mut self, i: Arc<Inputs>) {
        if let Some(cur) = &self.results.inputs {
            if !Arc::ptr_eq(cur, &i) {
                self.results.inputs = Some(i);
            }
        }
    }

    pub(super) fn on_prep(&mut self, points: Vec<Point3>, normals: Vec<Vec3>, voxel_mm: f64) {
        self.view
            .set_layer(scene::normals_layer(&points, &normals, voxel_mm));
    }

    pub(super) fn on_rigid(
        &mut self,
        t_robot_from_part: Iso3,
        fitness: f64,
        rmse_mm: f64,
        deviation: Vec<f32>,
        history: Vec<(f64, f64)>,
    ) {
        if let Some(i) = self.results.inputs.clone() {
            self.view
                .set_layer(scene::cad_placed_layer(&i, &t_robot_from_part));
            if let Some(g) = scene::base_grid_layer(&i, &t_robot_from_part) {
                self.view.set_layer(g);
            }
            for m in self
                .view
                .viewport
                .meshes
                .iter_mut()
                .filter(|m| m.0 == "cad.placed")
            {
                m.2 = t_robot_from_part;
            }
            if let Some(scan) = self.view.layer_mut("scan") {
                scene::add_deviation_mode(scan, deviation);
            }
        }
        self.results.registration = Some((fitness, rmse_mm));
        self.results.rigid_history = history;
        self.results.t_robot_from_part = Some(t_robot_from_part);
        // The plane's section through the CAD, now that the CAD is placed.
        self.refit_plane();
    }

    pub(super) fn on_segment(&mut self, seg: Arc<SegmentOutput>, b: Vec<f32>, label: Vec<u32>) {
        let band = label.iter().filter(|&&l| l > 0).count();
        let b_thr = seg_b_thr(self.run.sent_job.as_ref());
        let prefer = self.view.saved_mode("scan");
        if let Some(scan) = self.view.layer_mut("scan") {
            scene::add_burr_modes(scan, b, &label, b_thr, prefer.as_deref());
        }
        self.view.remember();
        self.results.segment_summary = vec![format!(
            "Burr: {} of {band} band points",
            seg.burr_indices.len()
        )];
        self.results
            .segment_summary
            .extend(seg.warnings.iter().cloned());
        self.results.segment = Some(seg);
    }

    pub(super) fn on_deform(
        &mut self,
        d: Arc<DeformOutput>,
        layers: Vec<Layer>,
        lines: Vec<String>,
    ) {
        for l in layers {
            self.view.set_layer(l);
        }
        self.results.deform_summary = lines;
        self.results.deform = Some(d);
    }

    pub(super) fn on_variants(&mut self, v: Option<Arc<VariantOutput>>) {
        self.results.variants = v;
        if self.results.variants.is_some() {
            // The chosen one is shown; the scan keeps its colouring.
            self.show_variant(0, false);
        } else {
            self.view.selected_variant = None;
            self.view.remove_layers(|l| l.key == "variant.view");
        }
    }

    pub(super) fn on_variant_deviation(&mut self, rank: usize, dev: Vec<f32>, activate: bool) {
        if let Some(scan) = self.view.layer_mut("scan") {
            scene::add_distance_mode(
                scan,
                &format!("distance to variant {rank}"),
                dev,
                |n| n.starts_with("distance to variant"),
                activate,
            );
        }
    }

    pub(super) fn on_path(&mut self, plan: Plan, layers: Vec<Layer>, lines: Vec<String>) {
        for l in layers {
            self.view.set_layer(l);
        }
        self.results.path_summary = lines;
        self.results.trajectory_errors = self
            .results
            .truth
            .as_ref()
            .map(|t| crate::planner::eval::metrics::trajectory_error(&plan.path, t).errors);
        if self
            .view
            .highlight
            .is_some_and(|h| h >= plan.feed.feed_mm_s.len())
        {
            self.view.highlight = None;
        }
        self.results.plan = Some(plan);
        self.update_highlight();
    }

    pub(super) fn on_compare(&mut self, rows: Vec<MethodRow>, layers: Vec<Layer>) {
        self.view.remove_layers(|l| l.key.starts_with("compare."));
        for l in layers {
            self.view.set_layer(l);
        }
        self.results.comparison = Some(rows);
    }
}
