//! The plan checks' limits (`[params.checks]`), editable in the export
//! stage's section as the job file has them: each limit with its unit, what
//! it guards, and its default beside it where it was changed. The program's
//! header and report.json record every limit that differs from its default
//! (see [`crate::planner::stages::export::changed_limits`]).

use super::style::MARGINAL;
use super::widgets::num;
use crate::planner::model::params::CheckParams;
use eframe::egui;
use std::ops::RangeInclusive;

/// One limit: its field, label, unit, slider range and what it guards.
type Row = (
    fn(&mut CheckParams) -> &mut f64,
    &'static str,
    &'static str,
    RangeInclusive<f64>,
    &'static str,
);

const ROWS: [Row; 22] = [
    (|c| &mut c.min_fitness, "min fitness", "", 0.0..=1.0, "Localisation: the final registration's share of scan points with a CAD correspondence, at least this."),
    (|c| &mut c.max_inlier_rmse_mm, "max inlier RMSE", "mm", 0.0..=5.0, "Localisation: the final registration's inlier RMSE, at most this and the scan's scatter in quadrature."),
    (|c| &mut c.min_coverage, "min coverage", "", 0.0..=1.0, "Localisation: share of the CAD's surface a sensor sees (facing it, not hidden by the part) with a scan point near it, at least this."),
    (|c| &mut c.coverage_slack_mm, "coverage slack", "mm", 0.0..=10.0, "Localisation: a scan point counts for coverage within the tolerances plus this plus the scan's resolution."),
    (|c| &mut c.min_pose_share, "min pose share", "", 0.0..=1.0, "Localisation: of the points the pose and its strongest rival dispute, the pose explains at least this share."),
    (|c| &mut c.min_pose_margin, "min pose margin", "", 0.0..=0.2, "Localisation: the pose explains at least this share of all points more than its rival."),
    (|c| &mut c.max_unfixed_path_mm, "max unfixed path shift", "mm", 0.0..=10.0, "Localisation: along a motion the scan does not fix, the contact contour moves across its walls at most this over the part's size."),
    (|c| &mut c.max_pick_rms_mm, "max pick RMS", "mm", 0.0..=5.0, "Burr plane: the picks' RMS about their plane, at most this."),
    (|c| &mut c.min_burr_share, "min burr share", "", 0.0..=1.0, "Burr plane: share of the band's points labelled burr, at least this (a plane off the parting line cuts no flash)."),
    (|c| &mut c.min_flash_outside, "min flash outside", "", 0.0..=1.0, "Burr plane: share of the flash near the plane (but for the holes') outside the contact contour, at least this (a path along another outline than the one the flash grows from has it inside)."),
    (|c| &mut c.max_section_length_change, "max section length change", "", 0.0..=1.0, "Burr plane: the contact contour's length within this share of the nominal section's."),
    (|c| &mut c.section_slack_mm, "section slack", "mm", 0.0..=5.0, "Path: every contact point within the tolerances plus this of the nominal section."),
    (|c| &mut c.max_contact_to_scan_mm, "max contact to scan", "mm", 0.0..=10.0, "Path: every contact point within this of the scanned wall beside the flash."),
    (|c| &mut c.max_wall_gap_mm, "max wall gap", "mm", 0.0..=5.0, "Path: a contact point is at the scanned wall when the wall beside the flash lies within this of it."),
    (|c| &mut c.max_off_wall_share, "max share off wall", "", 0.0..=1.0, "Path: of the contact points that see the wall, at most this share farther than the gap from it."),
    (|c| &mut c.max_tool_into_cad_mm, "max tool into CAD", "mm", 0.0..=1.0, "Tool: the file's body enters the adapted CAD at most this."),
    (|c| &mut c.max_tool_into_scan_mm, "max tool into scan", "mm", 0.0..=5.0, "Tool: the file's body enters the scanned part at most this."),
    (|c| &mut c.max_share_at_bound, "max share at bound", "", 0.0..=1.0, "Deformation (TC-NICP): share of template nodes at their tolerance bound, at most this."),
    (|c| &mut c.max_feed_mm_s, "max feed", "mm/s", 1.0..=500.0, "Absolute limit: the fastest feed."),
    (|c| &mut c.max_tool_length_mm, "max tool length", "mm", 10.0..=1000.0, "Absolute limit: the tool length."),
    (|c| &mut c.max_approach_mm, "max approach", "mm", 1.0..=1000.0, "Absolute limit: the approach distance."),
    (|c| &mut c.max_workobject_distance_mm, "max path distance", "mm", 100.0..=10000.0, "Absolute limit: the path's farthest point from the robot base (the work object's origin may lie far off, where the CAD was drawn)."),
];

/// The limits' editor; returns whether one changed. A changed limit shows
/// its default in amber; "Defaults" puts every limit back.
pub fn checks(ui: &mut egui::Ui, c: &mut CheckParams) -> bool {
    let mut d = CheckParams::default();
    let mut changed = false;
    let n = crate::planner::stages::export::changed_limits(c).len();
    ui.horizontal_wrapped(|ui| {
        if n == 0 {
            ui.weak("every limit at its default");
        } else {
            ui.colored_label(
                MARGINAL,
                format!("{n} limit(s) changed; the program's header records them"),
            );
            if ui
                .button("Defaults")
                .on_hover_text("put every check limit back to its default")
                .clicked()
            {
                *c = CheckParams::default();
                changed = true;
            }
        }
    });
    for (field, label, unit, range, tip) in ROWS {
        let default = *field(&mut d);
        let v = field(c);
        changed |= num(ui, v, label, unit, range, tip);
        if (*v - default).abs() > 1e-12 {
            ui.colored_label(MARGINAL, format!("  changed (default {default} {unit})"));
        }
    }
    changed |= ui
        .checkbox(&mut c.require_converged, "require converged")
        .on_hover_text("Localisation: refuse a registration that stopped at its iteration limit (off: a warning).")
        .changed();
    changed
}
