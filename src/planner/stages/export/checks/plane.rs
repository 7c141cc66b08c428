//! The burr plane's checks: the picks against the fitted plane and the plane
//! against the flash.

use crate::planner::model::params::CheckParams;
use crate::planner::stages::export::checks::check::Check;
use crate::planner::stages::export::ExportInput;

pub fn burr_plane(i: &ExportInput, cp: &CheckParams) -> Vec<Check> {
    let seg = i.segment;
    let band = seg.features.band.len();
    let share = if band == 0 {
        0.0
    } else {
        seg.burr_indices.len() as f64 / band as f64
    };
    // The picks' RMS about the plane the segmentation fitted (what the
    // app's picks panel shows).
    let rms = seg.part.plane.pick_rms_mm;
    let mut out = vec![Check::new(
        "burr_plane.picks",
        "RMS of the picks about their plane",
        rms,
        "<=",
        cp.max_pick_rms_mm,
        "mm",
    )
    .detail(if rms > cp.max_pick_rms_mm {
        "the picked points do not lie on one plane: pick them on the parting line"
    } else {
        ""
    })];
    let c = Check::new(
        "burr_plane.flash",
        "share of the band's points labelled burr",
        share,
        ">=",
        cp.min_burr_share,
        "",
    );
    out.push(if c.failed() {
        c.detail(format!(
            "{} of {band} band points are burr: the plane is off the parting line (picks off it or on a wall), or B_thr is far too high",
            seg.burr_indices.len()
        ))
    } else {
        c
    });
    let path = i.path;
    let (closed, change, nominal_len) = match &path.nominal_loop {
        Some(l) if l.length_mm > 0.0 => (
            l.closed && path.closed,
            (path.length_mm - l.length_mm).abs() / l.length_mm,
            l.length_mm,
        ),
        _ => (false, f64::INFINITY, 0.0),
    };
    let mut c = Check::new(
        "burr_plane.section",
        "change of the contour's length against the nominal section's",
        if closed { change } else { f64::INFINITY },
        "<=",
        cp.max_section_length_change,
        "",
    );
    if !closed {
        c.detail = "the plane does not cut the CAD (or the adapted CAD) in one closed loop".into();
    } else if c.failed() {
        c.detail = format!(
            "the contour is {:.1} mm long, the nominal section {nominal_len:.1} mm: the adapted CAD's section is not the part's outline",
            path.length_mm
        );
    }
    out.push(c);
    out
}
