//! The export parameters' own check: RAPID identifiers, positive lengths
//! and speeds, the acceleration's percentages, the module's size.

use crate::planner::core::error::{Error, Result};
use crate::planner::model::params::ExportParams;

/// A RAPID identifier: a letter, then letters, digits or `_`, at most 32.
pub fn check_identifier(what: &str, s: &str) -> Result<()> {
    let ok = !s.is_empty()
        && s.len() <= 32
        && s.chars().next().is_some_and(|c| c.is_ascii_alphabetic())
        && s.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
    if ok {
        Ok(())
    } else {
        Err(Error::invalid(format!(
            "export parameters: {what} `{s}` is not a RAPID identifier (a letter, then letters, digits or _, at most 32 characters)"
        )))
    }
}

pub fn validate(p: &ExportParams) -> Result<()> {
    check_identifier("module_name", &p.module_name)?;
    check_identifier("tool_name", &p.tool_name)?;
    check_identifier("work_object", &p.work_object)?;
    check_identifier("zone", &p.zone)?;
    if p.module_name.len() > 28 {
        return Err(Error::invalid(
            "export parameters: module_name must leave room for a part number (at most 28 characters)",
        ));
    }
    for (w, s) in [
        ("spindle_signal", &p.spindle_signal),
        ("pressure_signal", &p.pressure_signal),
        ("tool_change_signal", &p.tool_change_signal),
        ("tool_change_done_signal", &p.tool_change_done_signal),
    ] {
        if !s.is_empty() {
            check_identifier(w, s)?;
        }
    }
    let pos = [
        ("tool_length_mm", p.tool_length_mm),
        ("tool_mass_kg", p.tool_mass_kg),
        ("approach_speed_mm_s", p.approach_speed_mm_s),
        ("max_step_mm", p.max_step_mm),
    ];
    for (w, v) in pos {
        if !(v.is_finite() && v > 0.0) {
            return Err(Error::invalid(format!(
                "export parameters: {w} must be > 0"
            )));
        }
    }
    for (w, v) in [
        ("travel_speed_mm_s", p.travel_speed_mm_s),
        ("safe_height_mm", p.safe_height_mm),
        ("lead_clear_mm", p.lead_clear_mm),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(Error::invalid(format!(
                "export parameters: {w} must be > 0"
            )));
        }
    }
    for (w, v, hi) in [
        ("tool_tilt_deg", p.tool_tilt_deg, 90.0),
        ("tool_roll_deg", p.tool_roll_deg, 180.0),
    ] {
        if !(v.is_finite() && (0.0..=hi).contains(&v)) {
            return Err(Error::invalid(format!(
                "export parameters: {w} = {v} must be within 0..{hi}°"
            )));
        }
    }
    for (w, v) in [("acc_pct", p.acc_pct), ("acc_ramp_pct", p.acc_ramp_pct)] {
        if !(v.is_finite() && (1.0..=100.0).contains(&v)) {
            return Err(Error::invalid(format!(
                "export parameters: {w} = {v} must be within 1..100 % (AccSet)"
            )));
        }
    }
    for (w, v) in [
        ("approach_mm", p.approach_mm),
        ("spindle_ramp_s", p.spindle_ramp_s),
        ("admissible_slack_mm", p.admissible_slack_mm),
    ] {
        if !(v.is_finite() && v >= 0.0) {
            return Err(Error::invalid(format!(
                "export parameters: {w} must be >= 0"
            )));
        }
    }
    if !p.pressure_value.is_finite() {
        return Err(Error::invalid(
            "export parameters: pressure_value must be finite",
        ));
    }
    if p.moves_per_routine < 10 || p.max_module_lines < 200 {
        return Err(Error::invalid(
            "export parameters: moves_per_routine >= 10 and max_module_lines >= 200",
        ));
    }
    Ok(())
}
