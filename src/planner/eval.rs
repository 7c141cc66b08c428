//! Scores against a generated case's ground truth (the evaluation issue
//! builds `deburr eval` on these).

use crate::planner::deform::stage::{DeformOutput, MethodResult};
use crate::planner::error::Result;
use crate::planner::math::{iso_from_rows, Vec3};
use crate::planner::synth::GroundTruth;
use serde::Serialize;

/// Precision and recall of a burr segmentation against the generator's
/// flash points.
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct Segmentation {
    pub true_positives: usize,
    pub predicted: usize,
    pub actual: usize,
    pub precision: f64,
    pub recall: f64,
}

/// `burr` and the truth's flash indices are scan indices (ascending or not).
pub fn segmentation(burr: &[usize], truth: &GroundTruth) -> Segmentation {
    let mut is_flash = vec![
        false;
        truth
            .scan_points
            .max(1 + burr.iter().copied().max().unwrap_or(0))
    ];
    for &i in &truth.flash_point_indices {
        if i < is_flash.len() {
            is_flash[i] = true;
        }
    }
    let tp = burr.iter().filter(|&&i| is_flash[i]).count();
    let ratio = |a: usize, b: usize| if b == 0 { 1.0 } else { a as f64 / b as f64 };
    Segmentation {
        true_positives: tp,
        predicted: burr.len(),
        actual: truth.flash_point_indices.len(),
        precision: ratio(tp, burr.len()),
        recall: ratio(tp, truth.flash_point_indices.len()),
    }
}

/// Displacement error of a method over the nominal CAD's vertices, in the
/// robot frame, where it matters: `|T_est (x + V(x)) - T_true (x + d_true)|`
/// per vertex `x` (the located pose and the displacement together; for the
/// rigid method `V = 0`). Returns (RMS, max), mm.
pub fn displacement_error(
    out: &DeformOutput,
    m: &MethodResult,
    truth: &GroundTruth,
) -> Result<(f64, f64)> {
    let t_true = iso_from_rows(&truth.t_robot_from_part)?;
    let part = &out.segment.part;
    let t_est = part.t_part_from_robot.inverse();
    let cad = &part.located.inputs.cad;
    let mut sq = 0.0;
    let mut max: f64 = 0.0;
    for (x, d) in cad.vertices.iter().zip(&truth.displacement_mm) {
        let real = t_true * (x + Vec3::from(*d));
        let est = t_est * (x + m.field.at(x));
        let e = (real - est).norm();
        sq += e * e;
        max = max.max(e);
    }
    Ok(((sq / cad.vertices.len().max(1) as f64).sqrt(), max))
}
