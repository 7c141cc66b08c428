//! The pipeline panel's parameter editors: one function per stage, each a
//! list of sliders / drag values with units and a tooltip that says what
//! the parameter does and which equation of which paper it is. Each returns
//! whether the operator changed something (the app then re-runs from that
//! stage).

use super::widgets::{flag, text};
pub use super::widgets::{int, num};
use crate::planner::model::method::Method;
use crate::planner::model::params::*;
use crate::planner::model::params::{Cost, VariantParams};
use eframe::egui;

pub fn prep(ui: &mut egui::Ui, p: &mut PrepParams) -> bool {
    let mut c = false;
    c |= num(
        ui,
        &mut p.voxel_mm,
        "voxel",
        "mm",
        0.2..=5.0,
        "Voxel edge of the downsampling to voxel centroids (Zhou 2025 §2.1.1).",
    );
    c |= int(
        ui,
        &mut p.outlier_k,
        "outlier k",
        0..=50,
        "Neighbours of the statistical outlier removal (0 turns it off).",
    );
    c |= num(ui, &mut p.outlier_std, "outlier std", "σ", 0.5..=5.0,
        "A point is an outlier when its mean neighbour distance exceeds the global mean by this many standard deviations.");
    c |= int(
        ui,
        &mut p.normal_k,
        "normal k",
        3..=50,
        "Neighbours of the PCA normals and covariances (oriented toward the sensor where known).",
    );
    c |= flag(ui, &mut p.stitch, "stitch views",
        "Refine the views' poses against each other (sequential point-to-plane ICP) when the scan has several views.");
    c |= num(
        ui,
        &mut p.stitch_max_correspondence_mm,
        "stitch limit",
        "mm",
        0.2..=10.0,
        "Correspondence limit of the stitching ICP.",
    );
    c |= num(
        ui,
        &mut p.cad_spacing_mm,
        "CAD spacing",
        "mm",
        0.2..=3.0,
        "Spacing of the reference cloud sampled on the CAD (area-uniform).",
    );
    c
}

pub fn rigid(ui: &mut egui::Ui, p: &mut RigidParams) -> bool {
    let mut c = false;
    c |= flag(ui, &mut p.global, "global (FPFH + RANSAC)",
        "Global registration before the local one (Zhou 2025 §2.1.1: FPFH features, RANSAC on their correspondences); without it the local method starts from the centroids' alignment.");
    ui.horizontal(|ui| {
        for (m, label, tip) in [
            (Cost::Icp, "ICP", "point-to-point ICP (Besl & McKay)"),
            (Cost::Plane, "point-to-plane", "point-to-plane ICP"),
            (
                Cost::Gicp,
                "GICP",
                "generalized ICP (Segal et al. 2009, as Kuss et al. 2016 use)",
            ),
        ] {
            if ui.radio(p.method == m, label).on_hover_text(tip).clicked() && p.method != m {
                p.method = m;
                c = true;
            }
        }
    });
    c |= int(
        ui,
        &mut p.max_iterations,
        "iterations",
        1..=200,
        "Most iterations of the local registration.",
    );
    c |= num(ui, &mut p.max_correspondence_mm, "correspondence limit", "mm", 0.5..=30.0,
        "Correspondence limit of the local registration. It must exceed the deformation the tolerances allow.");
    c |= num(ui, &mut p.tukey_mm, "Tukey scale", "mm", 0.0..=20.0,
        "Robust kernel scale (0: least squares): residuals beyond it get no weight, so flash does not pull the rigid fit.");
    c |= num(
        ui,
        &mut p.trim_fraction,
        "trim",
        "",
        0.1..=1.0,
        "Share of correspondences kept (trimmed ICP).",
    );
    c |= num(
        ui,
        &mut p.max_normal_angle_deg,
        "normal angle limit",
        "°",
        0.0..=90.0,
        "Reject scan/CAD pairs whose normals differ by more than this (0: off).",
    );
    c |= num(
        ui,
        &mut p.global_voxel_mm,
        "global voxel",
        "mm",
        0.5..=10.0,
        "Voxel of the clouds the global registration works on.",
    );
    c |= num(
        ui,
        &mut p.fpfh_radius_mm,
        "FPFH radius",
        "mm",
        2.0..=50.0,
        "Radius of the FPFH descriptors (Rusu et al. 2009).",
    );
    c |= num(
        ui,
        &mut p.ransac_distance_mm,
        "RANSAC distance",
        "mm",
        0.5..=20.0,
        "Inlier distance of the RANSAC on feature correspondences.",
    );
    c |= int(
        ui,
        &mut p.ransac_restarts,
        "RANSAC restarts",
        1..=8,
        "RANSAC runs per scale, each with its own seed (job seed + k).",
    );
    c
}

pub fn segment(ui: &mut egui::Ui, p: &mut SegmentParams) -> bool {
    let mut c = false;
    c |= num(ui, &mut p.b_thr, "B_thr", "", 0.05..=5.0,
        "Threshold on the burr criterion B = w1·|p−q| + w2·(1 − n_p·n_q) (Zhou 2025 §2.1.2, eq. 1): band points with B above it are burr. The mask recolours at once; the deformation and the plan follow.");
    c |= num(
        ui,
        &mut p.w1,
        "w1",
        "1/mm",
        0.0..=5.0,
        "Weight w1 of the distance feature |p − q| in B (Zhou 2025 eq. 1).",
    );
    c |= num(
        ui,
        &mut p.w2,
        "w2",
        "",
        0.0..=10.0,
        "Weight w2 of the normal feature 1 − n_p·n_q in B (Zhou 2025 eq. 1).",
    );
    c |= num(ui, &mut p.band_half_width_mm, "band half-width", "mm", 0.5..=10.0,
        "Half-width of the band around the burr growth plane in which burr is looked for (Zhou 2025 §2.1.2).");
    c |= num(
        ui,
        &mut p.max_correspondence_mm,
        "match limit",
        "mm",
        1.0..=30.0,
        "Band points with no CAD point this close are left out (not burr).",
    );
    c |= int(ui, &mut p.rounds, "rounds", 1..=6,
        "Rounds of segment, then deform: the first against the nominal CAD, each later one against the TC-NICP template of the round before.");
    c |= int(
        ui,
        &mut p.normal_k,
        "normal k",
        3..=40,
        "Neighbours of the band's scan normals (full resolution).",
    );
    c
}

pub fn deform(ui: &mut egui::Ui, p: &mut DeformParams) -> bool {
    let mut c = false;
    c |= num(
        ui,
        &mut p.template_spacing_mm,
        "node spacing",
        "mm",
        1.0..=10.0,
        "Spacing of the template nodes sampled on the CAD (Zhou 2025 §2.2).",
    );
    c |= num(
        ui,
        &mut p.alpha,
        "α (data)",
        "",
        0.01..=10.0,
        "Data term weight α (Zhou 2025 eq. 3).",
    );
    c |= num(ui, &mut p.beta_start, "β start", "", 0.1..=200.0,
        "Stiffness β at the start of the stiff-to-soft schedule (Zhou 2025 eq. 4; Amberg et al. 2007).");
    c |= num(
        ui,
        &mut p.beta_end,
        "β end",
        "",
        0.01..=50.0,
        "Stiffness β at the end of the schedule.",
    );
    c |= int(
        ui,
        &mut p.stiffness_steps,
        "stiffness steps",
        1..=10,
        "Steps of the schedule (β falls geometrically). The later segmentation rounds, and the deform stage while no node is at its bound, continue from the fit before at β end only.",
    );
    c |= int(
        ui,
        &mut p.max_iterations,
        "iterations per step",
        1..=50,
        "Correspondence/solve rounds per stiffness step.",
    );
    c |= num(
        ui,
        &mut p.point_to_point,
        "μ point-to-point",
        "",
        0.0..=1.0,
        "Share μ of point-to-point in the data norm (1−μ)·n·n^T + μ·I; the rest is point-to-plane.",
    );
    c |= num(ui, &mut p.max_correspondence_mm, "correspondence limit", "mm", 0.5..=20.0,
        "Correspondences farther than this are rejected (must exceed the largest deformation the tolerances allow).");
    c |= num(ui, &mut p.max_tangential_mm, "tangential limit", "mm", 0.1..=10.0,
        "Correspondences whose closest point lies farther than this to the side of the node are rejected (the node is beyond the scanned area).");
    c |= int(ui, &mut p.field_k, "field k", 1..=32,
        "Nodes the displacement field V(x) interpolates by inverse distance weighting (Zhou 2025 eq. 7).");
    c |= flag(ui, &mut p.place_views, "place the views (TC-NICP)",
        "TC-NICP and the hybrid first place each view of a multi-view scan on the tolerance model (the nominal stretched within the dimensions' bands, one strain per dimension for all views), then deform to the views so placed: a view's stitching error is a rigid motion that no admissible shape explains. Plain NICP always deforms to the scan as stitched.");
    c
}

pub fn method(ui: &mut egui::Ui, m: &mut Method) -> bool {
    let before = *m;
    ui.horizontal_wrapped(|ui| {
        for (v, label, tip) in [
            (Method::Rigid, "Rigid", "rigid registration only (baseline)"),
            (Method::Nicp, "Plain NICP", "unconstrained non-rigid ICP (baseline)"),
            (Method::Tcnicp, "TC-NICP (Zhou 2025)", "tolerance-constrained NICP (Zhou 2025): displacements kept inside what the tolerances allow (τ)"),
            (Method::Variants, "Variants (Kuss 2016)", "tolerance variants w_i = w + t_l + (t_u − t_l)/(n−1)·(i−1) matched by GICP (Kuss 2016 eq. 1)"),
            (Method::Hybrid, "Hybrid", "the best variant, then TC-NICP on the residual deformation"),
        ] {
            ui.radio_value(m, v, label).on_hover_text(tip);
        }
    });
    *m != before
}

pub fn variants(ui: &mut egui::Ui, p: &mut VariantParams) -> bool {
    let mut c = false;
    c |= num(ui, &mut p.influence_threshold_mm, "influence threshold", "mm", 0.0..=2.0,
        "Dimensions whose tolerance band moves the contact contour by more than this are varied (Kuss 2016 §3).");
    c |= int(
        ui,
        &mut p.max_variants,
        "max variants",
        1..=500,
        "The most variants a run may make.",
    );
    c |= num(
        ui,
        &mut p.score_truncation_mm,
        "score truncation",
        "mm",
        0.1..=5.0,
        "Point distances are truncated here in the similarity score.",
    );
    c |= int(
        ui,
        &mut p.max_iterations,
        "GICP iterations",
        1..=100,
        "GICP iterations per variant.",
    );
    c
}

pub fn path(ui: &mut egui::Ui, p: &mut PathParams) -> bool {
    let mut c = false;
    c |= num(
        ui,
        &mut p.spacing_mm,
        "spacing",
        "mm",
        0.2..=5.0,
        "Spacing of the contact points along the contour.",
    );
    c |= num(
        ui,
        &mut p.tool_radius_mm,
        "tool radius r",
        "mm",
        0.5..=15.0,
        "Rotary file radius r: TCP = x' + r·n' + (offset − h/2)·a (Zhou 2025 §2.1.3).",
    );
    c |= num(
        ui,
        &mut p.contact_height_mm,
        "contact height h",
        "mm",
        0.5..=20.0,
        "Effective contact height h of the file.",
    );
    c |= num(
        ui,
        &mut p.axial_offset_mm,
        "axial offset",
        "mm",
        -10.0..=10.0,
        "Shift of the contact band's centre from the parting plane.",
    );
    c |= num(
        ui,
        &mut p.smoothing_max_dev_mm,
        "smoothing max dev",
        "mm",
        0.0..=0.5,
        "Largest deviation the cubic smoothing spline may introduce (Zhou 2025 §2.1.3).",
    );
    c |= num(
        ui,
        &mut p.wall_refine_max_mm,
        "wall refinement max",
        "mm",
        0.0..=2.0,
        "The contact contour moves out to the wall the scan shows above and below the flash, at most this far (0: off).",
    );
    c
}

pub fn heights(ui: &mut egui::Ui, p: &mut HeightParams) -> bool {
    let mut c = false;
    c |= num(
        ui,
        &mut p.cell_mm,
        "cell δ",
        "mm",
        0.1..=3.0,
        "Grid cell δ; dilation layer k is burr height k·δ (Zhou 2025 §2.1.4, the paper's 0.8 mm).",
    );
    c |= num(
        ui,
        &mut p.closing_mm,
        "closing",
        "mm",
        0.0..=5.0,
        "Half-width of the morphological closing that fills the gaps between scan points.",
    );
    c |= num(
        ui,
        &mut p.smooth_sigma_cells,
        "smoothing σ",
        "cells",
        0.0..=5.0,
        "Gaussian smoothing of the occupancy grid.",
    );
    c |= num(
        ui,
        &mut p.max_height_mm,
        "max height",
        "mm",
        1.0..=50.0,
        "Largest burr height considered.",
    );
    c
}

pub fn feed(ui: &mut egui::Ui, p: &mut FeedParams) -> bool {
    let mut c = false;
    c |= num(
        ui,
        &mut p.safety_factor,
        "safety factor α",
        "",
        0.05..=1.0,
        "Feed = α × the table's max feed for the burr depth (Zhou 2025 §2.1.4, Table 1).",
    );
    egui::Grid::new("feed table").num_columns(2).show(ui, |ui| {
        ui.label("burr depth");
        ui.label("max feed");
        ui.end_row();
        for row in p.table_mm_mm_s.iter_mut() {
            c |= ui
                .add(egui::DragValue::new(&mut row[0]).speed(0.05).suffix(" mm"))
                .on_hover_text("burr depth of this row of the measured table")
                .changed();
            c |= ui
                .add(
                    egui::DragValue::new(&mut row[1])
                        .speed(0.05)
                        .suffix(" mm/s"),
                )
                .on_hover_text("largest feed measured at that depth (Zhou 2025 Table 1)")
                .changed();
            ui.end_row();
        }
    });
    c |= num(
        ui,
        &mut p.min_feed_mm_s,
        "min feed",
        "mm/s",
        0.1..=10.0,
        "The feed is clamped to at least this.",
    );
    c |= num(
        ui,
        &mut p.max_feed_mm_s,
        "max feed",
        "mm/s",
        1.0..=100.0,
        "The feed is clamped to at most this.",
    );
    c |= num(
        ui,
        &mut p.accel_mm_s2,
        "acceleration",
        "mm/s²",
        1.0..=500.0,
        "Largest change of feed along the path: |d(v²)/ds| ≤ 2a.",
    );
    c
}

pub fn export(ui: &mut egui::Ui, p: &mut ExportParams) -> bool {
    let mut c = false;
    c |= text(
        ui,
        &mut p.module_name,
        "module",
        "RAPID module name (identifier, ≤ 32 characters).",
    );
    c |= text(ui, &mut p.tool_name, "tool", "tooldata name.");
    c |= text(
        ui,
        &mut p.work_object,
        "work object",
        "wobjdata name; its frame is the located part pose.",
    );
    c |= num(
        ui,
        &mut p.tool_length_mm,
        "tool length",
        "mm",
        10.0..=500.0,
        "TCP along the tool's axis (the flange's z unless the tool is tilted).",
    );
    c |= num(
        ui,
        &mut p.tool_tilt_deg,
        "tool tilt",
        "°",
        0.0..=90.0,
        "The tool's axis tilted from the flange's z about its y (an angled spindle).",
    );
    c |= num(
        ui,
        &mut p.tool_roll_deg,
        "tool roll",
        "± °",
        0.0..=180.0,
        "The program may turn the tool about its own axis by up to this either way, continuously, to keep one arm configuration away from the singularities and joint limits (0: never).",
    );
    c |= num(
        ui,
        &mut p.approach_mm,
        "approach",
        "mm",
        0.0..=100.0,
        "Approach and retract distance along the tool axis.",
    );
    c |= text(
        ui,
        &mut p.zone,
        "zone",
        "Zone of the path moves: fine, z0, z1, ...",
    );
    c |= text(
        ui,
        &mut p.spindle_signal,
        "spindle DO",
        "Spindle digital output (empty: none).",
    );
    c |= num(
        ui,
        &mut p.max_step_mm,
        "gate: max step",
        "mm",
        0.5..=20.0,
        "Export gate: largest TCP step between neighbouring targets.",
    );
    c |= flag(ui, &mut p.check_admissible, "gate: admissible set",
        "Export gate: every contact point must lie inside the admissible set of its nominal point (the drawing's tolerances).");
    c |= num(
        ui,
        &mut p.admissible_slack_mm,
        "gate: slack",
        "mm",
        0.0..=0.5,
        "Slack of the admissible-set check.",
    );
    c
}

/// The robot cell: the arm, where its base stands, home, the checks.
pub fn robot(ui: &mut egui::Ui, r: &mut crate::planner::model::robot::RobotCell) -> bool {
    use crate::planner::model::robot::RobotModel;
    let mut c = false;
    ui.horizontal_wrapped(|ui| {
        for m in RobotModel::ALL {
            c |= ui
                .radio_value(&mut r.model, m, m.data().name)
                .on_hover_text("the arm's kinematics, limits and speeds (public data, cited in model/robot.rs)")
                .changed();
        }
    });
    for (k, axis) in ["x", "y", "z"].iter().enumerate() {
        c |= num(
            ui,
            &mut r.t_world_from_base[k][3],
            &format!("base {axis}"),
            "mm",
            -3000.0..=3000.0,
            "Where the arm's base stands in the robot world frame (the frame the scans are calibrated to).",
        );
    }
    c |= flag(ui, &mut r.check, "check reach and configuration",
        "Refuse a plan the arm cannot follow in one configuration: out of reach, past a joint limit, near a singularity, a flip. Off: confdata [0, 0, 0, 0] and ConfL \\Off.");
    c |= num(
        ui,
        &mut r.min_wrist_deg,
        "min |A5|",
        "°",
        0.0..=45.0,
        "Refuse poses this close to the wrist singularity (A5 = 0).",
    );
    c |= num(
        ui,
        &mut r.min_elbow_deg,
        "min elbow",
        "°",
        0.0..=45.0,
        "Refuse poses with the elbow this close to stretched or folded.",
    );
    c
}
