//! The burr plane's checks: the picks against the fitted plane and the plane
//! against the flash.

use crate::planner::algorithms::step_outline;
use crate::planner::geometry::math::Point3;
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
    out.extend(flash_outline(i, cp));
    out
}

/// The flash against the outline the path follows: a flash grows out from
/// the outline the mould splits at, so most of it near the plane (but for
/// a hole's) lies outside the contact contour. A path along another
/// outline (the larger one of a step at the plane, with the flash lying on
/// the step's face inside it) has it inside. None for an open path or a
/// scan with no flash near the plane.
fn flash_outline(i: &ExportInput, cp: &CheckParams) -> Option<Check> {
    let (path, seg) = (i.path, i.segment);
    if !path.closed || path.contour.len() < 3 {
        return None;
    }
    let holes: Vec<&[Point3]> = (path.others.iter())
        .filter(|l| l.closed)
        .map(|l| l.points.as_slice())
        .collect();
    let burr: Vec<Point3> = (seg.burr_indices.iter())
        .filter_map(|&k| seg.part.scan.points.get(k).copied())
        .collect();
    let (share, n) = step_outline::flash_outside_path(&path.contour, &path.plane, &holes, &burr)?;
    let c = Check::new(
        "burr_plane.outline",
        "share of the flash near the plane (but for the holes') outside the contact contour",
        share,
        ">=",
        cp.min_flash_outside,
        "",
    );
    Some(if c.failed() {
        c.detail(format!(
            "{:.0} % of the {} flash points lie more than {:.1} mm inside the contour: the path follows another outline than the one the flash grows from (a face of the CAD at the plane, a step: the flash lies on it)",
            100.0 * (1.0 - share),
            n,
            step_outline::ROOT_MM
        ))
    } else {
        c
    })
}
