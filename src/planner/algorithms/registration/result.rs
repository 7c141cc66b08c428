//! What every registration method returns, and the one rule for which of
//! two results is better.

use crate::planner::geometry::math::Iso3;
use serde::{Deserialize, Serialize};

/// One iteration, for the viewer's convergence plot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IterStat {
    pub iteration: usize,
    pub fitness: f64,
    pub inlier_rmse_mm: f64,
    pub correspondences: usize,
    pub step_rot_deg: f64,
    pub step_trans_mm: f64,
}

/// The outcome of any registration method.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RegistrationResult {
    /// Maps source points into the target frame.
    #[serde(rename = "T_target_from_source")]
    pub t_target_from_source: Iso3,
    pub converged: bool,
    pub iterations: usize,
    /// Share of source points with a correspondence within the limit.
    pub fitness: f64,
    /// RMS distance of those correspondences, mm.
    pub inlier_rmse_mm: f64,
    pub history: Vec<IterStat>,
}

impl RegistrationResult {
    /// Fitness and inlier RMSE of the last result of a run; a run without
    /// one scores (0, ∞).
    pub fn score(run: &[RegistrationResult]) -> (f64, f64) {
        run.last()
            .map_or((0.0, f64::INFINITY), |r| (r.fitness, r.inlier_rmse_mm))
    }
}

/// Whether a run scoring `a` (fitness, inlier RMSE mm) is better than one
/// scoring `b`: clearly fitter (by more than 0.01), or as fit within 0.01
/// and closer.
pub fn better_score(a: (f64, f64), b: (f64, f64)) -> bool {
    let ((f1, r1), (f0, r0)) = (a, b);
    f1 > f0 + 0.01 || (f1 > f0 - 0.01 && r1 < r0)
}
