//! The parameters of a local registration (the cost, the kernel, the
//! rejection and the termination).

use super::Kernel;
use crate::planner::model::params::Cost;
use serde::{Deserialize, Serialize};

/// Parameters of local registration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LocalParams {
    pub cost: Cost,
    pub kernel: Kernel,
    /// Keep only this share of the correspondences with the smallest
    /// distances (trimmed ICP); 1 keeps all.
    pub trim_fraction: f64,
    /// Correspondences farther than this are rejected, mm.
    pub max_correspondence_mm: f64,
    pub max_iterations: usize,
    /// Converged when fitness and RMSE change by less than this (relative)
    /// between iterations, or the step is below 1e-6 rad and 1e-5 mm. A
    /// negative value runs all `max_iterations` (for benchmarks).
    pub relative_tolerance: f64,
    /// Reject correspondences whose normals differ by more than this angle
    /// (needs source and target normals); 0 turns the check off. Partial
    /// overlaps need it: without it, points on a wall one side does not see
    /// pair with the nearest top-face points and bias the pose.
    pub max_normal_angle_deg: f64,
}

impl Default for LocalParams {
    fn default() -> Self {
        LocalParams {
            cost: Cost::Gicp,
            kernel: Kernel::None,
            trim_fraction: 1.0,
            max_correspondence_mm: 5.0,
            max_iterations: 50,
            relative_tolerance: 1e-6,
            max_normal_angle_deg: 0.0,
        }
    }
}
